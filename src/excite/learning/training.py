"""Fit a q0 -> amplitudes model on a data set; the result is a model file's content."""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from excite._files import refuse_inputs
from excite.dataset.settings import DatasetSettings
from excite.dataset.store import DatasetStore
from excite.exceptions import ExciteError, InvalidValueError, ModelFileError, RobotMismatchError
from excite.excitation.objective import ExcitationObjective, relative_f
from excite.learning.metadata import ModelMetadata
from excite.learning.modelfile import load_model_file, save_model_file
from excite.learning.models import MODELS, AmplitudeModel
from excite.robot.model import RobotModel, robot_mismatch
from excite.trajectory.feasible_set import FeasibleSet

Array = NDArray[np.float64]
Data = str | Path | DatasetStore


@dataclass(frozen=True, eq=False)
class TrainedModel:
    """A fitted q0 -> amplitudes model with its metadata: what a model file holds."""

    estimator: AmplitudeModel
    metadata: ModelMetadata

    def save(self, path: str | Path) -> Path:
        """Write the portable model file (arrays and JSON, no pickle)."""
        return save_model_file(path, self.metadata.to_meta(), self.estimator.to_arrays())

    @classmethod
    def load(cls, path: str | Path) -> TrainedModel:
        """Read a model file written by :meth:`save`."""
        mf = load_model_file(path)
        metadata = ModelMetadata.from_meta(mf.meta)
        for name, arr in mf.arrays.items():
            if arr.dtype.kind not in "fiu" or not np.all(np.isfinite(arr)):
                raise ModelFileError(f"{path} is damaged: array {name!r} is not finite numbers")
        try:
            estimator = MODELS[metadata.kind].from_arrays(mf.arrays, metadata.params)
        except KeyError as err:
            raise ModelFileError(f"{path} is damaged: missing {err}") from err
        except (TypeError, ValueError, IndexError) as err:
            raise ModelFileError(f"{path} is damaged: {err}") from err
        return cls(estimator, metadata)


def input_joints(model: RobotModel) -> list[int]:
    """Joints whose start position can change Y_L's singular values: all but joint 1 when its
    axis is parallel to gravity (rotating it only turns the whole motion about gravity)."""
    first = 1 if model.first_axis_vertical else 0
    return list(range(first, model.n_joints))


def consistent_targets(
    model: RobotModel,
    settings: DatasetSettings,
    q0: Array,
    amplitudes: Array,
    f: Array,
    inputs: list[int],
    neighbours: int = 12,
    tolerance: float = 0.005,
    rounds: int = 2,
) -> Array:
    """Training targets that vary smoothly with q0, for the regression models.

    Problem 1 has families of near-equal optima, and the best of a few starts switches between
    them from one q0 to the next; a regressor fitted to such targets averages designs from
    different families into poor ones. Here each target is replaced by the design, among its
    own and its neighbours' (post-processed for its q0 by Remark 2), that is within
    ``tolerance`` of the best f at that q0 (by :func:`~excite.excitation.objective.relative_f`)
    and closest to the mean of the neighbours' targets.
    """
    x = q0[:, inputs]
    s = settings.solver
    feasible = FeasibleSet(model, settings.spec, settings.limits, s.per_joint)
    objective = ExcitationObjective(
        model, q0[0], settings.spec, s.per_joint, s.criterion, s.column_scale
    )
    # each q0's neighbours (itself first), nearest first
    near = [np.argsort(np.einsum("md,md->m", x - row, x - row))[:neighbours] for row in x]
    options = []
    for i, cands in enumerate(amplitudes[n] for n in near):
        xs = feasible.project(cands, feasible.bounds(q0[i]))
        fs = objective.with_q0(q0[i]).values(xs)
        near_best = relative_f(fs, min(fs.min(), f[i]), s.criterion) <= 1.0 + tolerance
        options.append(xs[near_best] if near_best.any() else xs[:1])  # else its own design
    targets = amplitudes.copy()
    for _ in range(rounds):
        reference = targets.copy()
        for i, choice in enumerate(options):
            local = reference[near[i]].mean(axis=0)
            targets[i] = choice[np.argmin(np.einsum("md,md->m", choice - local, choice - local))]
    return targets


def dataset_id(store: DatasetStore, rows: int) -> str:
    """Content id of the training data: hash of the store's settings and the rows used (and,
    for a polished data set, of what it was polished from)."""
    text = json.dumps(store.settings.to_meta(), sort_keys=True)
    polished = store.polished_from
    if polished is not None:
        text += "|polished " + json.dumps(polished, sort_keys=True)
    return hashlib.sha256(f"{text}|{rows}".encode()).hexdigest()[:16]


def _problem_of(settings: DatasetSettings) -> dict[str, Any]:
    """What data sets merged into one library must share: the problem each design solves (the
    region, seed, sampler and the solver's start count may differ)."""
    meta = settings.to_meta()
    solver = meta["solver"]
    return {
        "robot_hash": meta["robot_hash"],
        "spec": meta["spec"],
        "limits": meta["limits"],
        "solver.per_joint": solver["per_joint"],
        "solver.criterion": solver["criterion"],
        "solver.column_scale": solver["column_scale"],
    }


def problem_differences(a: DatasetSettings, b: DatasetSettings) -> list[str]:
    """The entries of :func:`_problem_of` in which the problems of two data sets differ (none:
    their designs solve the same problem)."""
    was, now = _problem_of(a), _problem_of(b)
    return [k for k in was if was[k] != now[k]]


def _merged_rows(
    data: Sequence[Data], n_train: int | None
) -> tuple[dict[str, Array], DatasetSettings, str, str]:
    """The solved rows of several data sets of one problem, as one: the first's settings with
    the hull of their regions, a content id of them all and their names joined by ' + '."""
    if n_train is not None:
        raise InvalidValueError("n_train applies to one data set; give each data set its size")
    parts = [_training_rows(d, None) for d in data]
    first = parts[0][1]
    for _, settings, _, name in parts[1:]:
        differ = problem_differences(first, settings)
        if differ:
            raise InvalidValueError(
                f"{name} poses another problem than {parts[0][3]} (they differ in "
                f"{', '.join(differ)}): only data sets of the same robot, trajectory, limits and criterion "
                "make one library"
            )
    ids = [part[2] for part in parts]
    if len(set(ids)) < len(ids):
        raise InvalidValueError("the same data set is given twice")
    rows = {k: np.concatenate([part[0][k] for part in parts]) for k in parts[0][0]}
    boxes = np.stack([part[1].box for part in parts])
    hull = np.column_stack([boxes[:, :, 0].min(axis=0), boxes[:, :, 1].max(axis=0)])
    merged_id = hashlib.sha256("|".join(ids).encode()).hexdigest()[:16]
    return rows, replace(first, region=hull), merged_id, " + ".join(part[3] for part in parts)


def _training_rows(
    data: Data, n_train: int | None
) -> tuple[dict[str, Array], DatasetSettings, str, str]:
    """The solved rows (index < n_train), the data set's settings, its content id and name."""
    store = data if isinstance(data, DatasetStore) else DatasetStore.open(data)
    try:
        rows = store.arrays(status="ok")
        if n_train is not None and store.count() < n_train:
            warnings.warn(
                f"n_train = {n_train}, but {store.path.name} holds {store.count()} instances: "
                "the model is trained on all of them (and no index is left to test on)",
                stacklevel=3,
            )
        if n_train is not None:
            keep = rows["idx"] < n_train
            rows = {k: v[keep] for k, v in rows.items()}
        if len(rows["idx"]) < 2:
            below = "" if n_train is None else f" with an index below n_train = {n_train}"
            raise ExciteError(
                f"{store.path} has only {len(rows['idx'])} solved instances{below} to train on"
            )
        return rows, store.settings, dataset_id(store, len(rows["idx"])), store.path.name
    finally:
        if store is not data:
            store.close()


def train(
    data: Data | Sequence[Data],
    kind: str = "knn",
    out: str | Path | None = None,
    params: dict[str, Any] | None = None,
    n_train: int | None = None,
    candidates: int = 8,
    robot: RobotModel | None = None,
    smooth_targets: bool | None = None,
) -> TrainedModel:
    """Fit model ``kind`` ('poly', 'gp', 'knn') on the first ``n_train`` solved instances (by
    index; default all) of a data set (path or open store); write a model file to ``out``.

    data may also be several data sets of one problem (robot, trajectory, limits, criterion
    and amplitude layout) drawn in other regions or with other seeds, e.g. made on several
    machines: the model is fitted on all their designs, and its training region is the hull
    of theirs (n_train: not with several).

    candidates: for 'knn', how many neighbours the planner evaluates (1: plain nearest); its
    distance is the angles' (period 2 pi) unless an input joint is prismatic or ``params``
    say otherwise.
    robot: if given, must be the data set's robot (the data set stores its model in full, so
    no URDF is needed). smooth_targets: fit to
    :func:`consistent_targets` instead of the raw designs (default: yes for the regressions
    'poly' and 'gp', no for the 'knn' library).
    """
    if kind not in MODELS:
        raise InvalidValueError(f"unknown model {kind!r}; use one of {sorted(MODELS)}")
    if n_train is not None and (
        isinstance(n_train, bool) or not isinstance(n_train, int) or n_train < 2
    ):
        raise InvalidValueError(
            f"n_train (--n-train) must be an integer of at least 2 (the instances with index "
            f"below it train the model), got {n_train!r}"
        )
    if isinstance(candidates, bool) or not isinstance(candidates, int) or candidates < 1:
        raise InvalidValueError(f"candidates must be a positive integer, got {candidates!r}")
    known = MODELS[kind]().get_params()
    unknown = sorted(set(params or {}) - set(known))
    if unknown:
        raise InvalidValueError(f"unknown {kind!r} model params {unknown}; use {sorted(known)}")
    several = isinstance(data, Sequence) and not isinstance(data, str)
    sources = list(cast("Sequence[Data]", data)) if several else [cast("Data", data)]
    if not sources:
        raise InvalidValueError("no data set to train on")
    if out is not None:
        refuse_inputs(out, *(d.path if isinstance(d, DatasetStore) else d for d in sources))
    if len(sources) > 1:
        rows, settings, ds_id, ds_file = _merged_rows(sources, n_train)
    else:
        rows, settings, ds_id, ds_file = _training_rows(sources[0], n_train)
    model = settings.robot
    if robot is not None and robot.content_hash != model.content_hash:
        raise RobotMismatchError(robot_mismatch("the data set", model, robot))
    inputs = input_joints(model)
    smooth = kind != "knn" if smooth_targets is None else smooth_targets
    targets = rows["amplitudes"]
    if smooth:
        targets = consistent_targets(model, settings, rows["q0"], targets, rows["f"], inputs)
    params = dict(params or {})
    if kind == "knn" and not np.any(model.prismatic[inputs]):
        params.setdefault("period", 2 * np.pi)  # joint angles: q and q + 2 pi are alike
    estimator = MODELS[kind](**params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scikit-learn's GP convergence chatter
        estimator.fit(rows["q0"][:, inputs], targets)
    terms = len(getattr(estimator, "powers_", ()))  # a polynomial's monomials
    if len(rows["idx"]) < terms:
        warnings.warn(
            f"{len(rows['idx'])} designs underdetermine the {terms} terms of a degree-"
            f"{estimator.get_params()['degree']} polynomial in {len(inputs)} inputs (only its "
            f"ridge picks the fit): give at least {terms} designs, or use model 'knn'",
            stacklevel=2,
        )
    from excite import __version__

    metadata = ModelMetadata(
        kind=kind,
        params=estimator.get_params(),
        dataset=settings,
        input_joints=tuple(inputs),
        n_train=len(rows["idx"]),
        candidates=int(candidates) if kind == "knn" else 1,
        targets="consistent" if smooth else "raw",
        dataset_id=ds_id,
        dataset_file=ds_file,
        excite_version=__version__,
        created=datetime.now(UTC).isoformat(timespec="seconds"),
    )
    trained = TrainedModel(estimator, metadata)
    if out is not None:
        trained.save(out)
    return trained
