"""Fit a q0 -> amplitudes model on a data set and write it as a portable model file."""

from __future__ import annotations

import hashlib
import json
import warnings
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite import __version__
from excite.dataset.store import DatasetStore
from excite.exceptions import ExciteError, InvalidValueError
from excite.learning.modelfile import save_model_file
from excite.learning.models import MODELS
from excite.robot import load_robot
from excite.robot.model import RobotModel
from excite.trajectory.constraints import Limits
from excite.trajectory.fourier import TrajectorySpec

Array = NDArray[np.float64]


def input_joints(model: RobotModel) -> list[int]:
    """Joints whose start position can change Y_L's singular values: all but joint 1 when its
    axis is parallel to gravity (rotating it only turns the whole motion about gravity)."""
    first = 1 if model.first_axis_vertical else 0
    return list(range(first, model.n_joints))


def consistent_targets(
    model: RobotModel,
    spec: TrajectorySpec,
    limits: Limits,
    per_joint: bool,
    criterion: str,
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
    ``tolerance`` of the best f at that q0 and closest to the mean of the neighbours' targets.
    """
    from excite.design.objective import ExcitationObjective
    from excite.trajectory.constraints import joint_bounds
    from excite.trajectory.fourier import Amplitudes
    from excite.trajectory.projection import project

    x = q0[:, inputs]
    layout = model.n_joints if per_joint else None
    objective = ExcitationObjective(model, q0[0], spec, per_joint, criterion)  # type: ignore[arg-type]
    # each q0's neighbours (itself first), nearest first
    near = [np.argsort(np.einsum("md,md->m", x - row, x - row))[:neighbours] for row in x]
    feasible = []
    for i, cands in enumerate(amplitudes[n] for n in near):
        bounds = joint_bounds(model, q0[i], limits)
        xs = np.array(
            [
                project(
                    Amplitudes.from_vector(c, spec.n_harmonics, layout),
                    spec,
                    bounds,
                    "paper",
                    limits.zero_initial_acceleration,
                ).vector
                for c in cands
            ]
        )
        fs = objective.with_q0(q0[i]).values(xs)
        feasible.append(xs[fs <= (1.0 + tolerance) * min(fs.min(), f[i])])
    targets = amplitudes.copy()
    for _ in range(rounds):
        reference = targets.copy()
        for i, options in enumerate(feasible):
            local = reference[near[i]].mean(axis=0)
            targets[i] = options[np.argmin(np.einsum("md,md->m", options - local, options - local))]
    return targets


def dataset_id(store: DatasetStore, rows: int) -> str:
    """Content id of the training data: hash of the store's settings and the rows used."""
    text = json.dumps(
        {k: v for k, v in store.meta.items() if k != "excite_version"}, sort_keys=True
    )
    return hashlib.sha256(f"{text}|{rows}".encode()).hexdigest()[:16]


def train(
    store_path: str | Path,
    kind: str = "knn",
    out: str | Path | None = None,
    params: dict[str, Any] | None = None,
    n_train: int | None = None,
    candidates: int = 8,
    robot: RobotModel | None = None,
    smooth_targets: bool | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Fit model ``kind`` ('poly', 'gp', 'knn') on the first ``n_train`` solved instances (by
    index; default all) of a data set; write a model file to ``out`` if given.

    ``candidates``: for 'knn', how many neighbours the planner evaluates (1: plain nearest).
    ``smooth_targets``: fit to :func:`consistent_targets` instead of the raw designs (default:
    yes for the regressions 'poly' and 'gp', no for the 'knn' library). Returns (estimator,
    metadata).
    """
    if kind not in MODELS:
        raise InvalidValueError(f"unknown model {kind!r}; use one of {sorted(MODELS)}")
    with DatasetStore.open(store_path) as store:
        data = store.arrays(status="ok")
        meta_ds = store.meta
        if n_train is not None:
            keep = data["idx"] < n_train
            data = {k: v[keep] for k, v in data.items()}
        if len(data["idx"]) < 2:
            raise ExciteError(
                f"{store_path} has only {len(data['idx'])} solved instances to train on"
            )
        ds_id = dataset_id(store, len(data["idx"]))
    model = robot or load_robot(meta_ds["robot"])
    if model.content_hash != meta_ds["robot_hash"]:
        raise ExciteError(
            f"{store_path} was made for another robot model (hash {meta_ds['robot_hash']})"
        )
    inputs = input_joints(model)
    smooth = kind != "knn" if smooth_targets is None else smooth_targets
    targets = data["amplitudes"]
    if smooth:
        targets = consistent_targets(
            model,
            TrajectorySpec(**meta_ds["spec"]),
            Limits.from_dict(meta_ds["limits"]),
            bool(meta_ds["solver"]["per_joint"]),
            meta_ds["solver"]["criterion"],
            data["q0"],
            targets,
            data["f"],
            inputs,
        )
    estimator = MODELS[kind](**(params or {}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scikit-learn's GP convergence chatter
        estimator.fit(data["q0"][:, inputs], targets)
    meta = {
        "kind": kind,
        "params": estimator.get_params(),
        "robot": model.name,
        "robot_hash": model.content_hash,
        "spec": meta_ds["spec"],
        "limits": meta_ds["limits"],
        "solver": meta_ds["solver"],
        "per_joint": meta_ds["solver"]["per_joint"],
        "region": meta_ds["region"],
        "input_joints": inputs,
        "amplitude_columns": meta_ds["amplitude_columns"],
        "dataset_id": ds_id,
        "dataset_file": Path(store_path).name,
        "n_train": len(data["idx"]),
        "candidates": int(candidates) if kind == "knn" else 1,
        "targets": "consistent (near-optimal designs chosen to vary smoothly)"
        if smooth
        else "raw designs",
        "excite_version": __version__,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    if out is not None:
        save_model_file(out, meta, estimator.to_arrays())
    return estimator, meta
