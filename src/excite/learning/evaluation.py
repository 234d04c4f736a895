"""How good a planner is: its trajectories against the solver's designs on a data set."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array
from excite.dataset.settings import DatasetSettings
from excite.dataset.store import DatasetStore
from excite.exceptions import InvalidValueError, RobotMismatchError, ShapeError, SmallMotionWarning
from excite.excitation.objective import relative_f
from excite.learning.metadata import ModelMetadata
from excite.learning.planner import Planner
from excite.learning.training import problem_differences
from excite.robot.model import robot_mismatch
from excite.trajectory.constraints import is_feasible

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlannerEvaluation:
    """Per test q0: how much worse f(planned) is than f(optimal), ``ratio`` (f / f* for the
    paper's criterion; for a -log det criterion the inverse D-efficiency, see
    :func:`~excite.excitation.objective.relative_f`), wall-clock ``latency_s`` of ``plan``,
    whether the trajectory is ``feasible`` ((14)-(18) and the planner's dense check, torques
    evaluated at every point of the 20x grid) and its ``torque_ratio`` there (NaN: not checked),
    each (T,)."""

    ratio: Array
    latency_s: Array
    feasible: NDArray[np.bool_]
    torque_ratio: Array

    def summary(self) -> dict[str, Any]:
        """Medians, tails and counts as plain numbers."""
        r, lat = self.ratio, self.latency_s * 1e6
        return {
            "n": int(r.size),
            "ratio_median": float(np.median(r)),
            "ratio_p90": float(np.percentile(r, 90)),
            "ratio_max": float(r.max()),
            "feasible": int(self.feasible.sum()),
            "torque_ratio_max": (
                float(np.nanmax(self.torque_ratio))
                if np.isfinite(self.torque_ratio).any()
                else None
            ),
            "latency_p50_us": float(np.percentile(lat, 50)),
            "latency_p99_us": float(np.percentile(lat, 99)),
        }


def evaluate_planner(
    planner: Planner,
    q0: ArrayLike,
    f_optimal: ArrayLike,
    budget_ms: float | None = None,
) -> PlannerEvaluation:
    """Plan from each q0 (T, n) (or one, (n,)) and compare with the solver's f (T,)."""
    n = planner.robot.n_joints
    q0s = as_float_array(q0, "q0")
    q0s = q0s[None] if q0s.ndim == 1 else q0s
    if q0s.ndim != 2 or q0s.shape[1] != n:
        raise ShapeError(f"q0 must have shape (T, {n}) or ({n},), got {np.shape(q0)}")
    f_opt = np.atleast_1d(as_float_array(f_optimal, "f_optimal"))
    if f_opt.shape != (len(q0s),):
        raise ShapeError(f"f_optimal must have one value per q0 ({len(q0s)},), got {f_opt.shape}")
    ratios, latency, feasible, torque = [], [], [], []
    for q, fo in zip(q0s, f_opt, strict=True):
        with warnings.catch_warnings():  # a scaled plan is measured here, by its f
            warnings.simplefilter("ignore", SmallMotionWarning)
            t0 = time.perf_counter()
            traj = planner.plan(q, budget_ms=budget_ms)
            latency.append(time.perf_counter() - t0)
        check = planner.problem(q).check(traj.amplitudes.vector, exact=True)
        feasible.append(is_feasible(traj, planner.feasible.bounds(q)) and check.ok)
        torque.append(np.nan if check.torque_ratio is None else check.torque_ratio)
        ratios.append(float(relative_f(traj.f, fo, traj.criterion)))
    return PlannerEvaluation(
        np.array(ratios), np.array(latency), np.array(feasible, dtype=bool), np.array(torque)
    )


def evaluate_on_dataset(
    planner: Planner,
    data: str | Path | DatasetStore,
    from_index: int = 0,
    budget_ms: float | None = None,
) -> PlannerEvaluation:
    """:func:`evaluate_planner` on the solved instances of a data set with index >= from_index;
    the data set must pose the problem of the model's training data (robot, trajectory, limits
    and criterion: the stored designs' f is only comparable under the same constraints). The
    planner plans under the data set's collision settings (a data set made without collision
    avoidance holds starts in collision).

    Warns (UserWarning) where test instances are the model's own training instances (a data
    set with the settings of its training data, seed and region included, holds the same q0
    at each index: its first ``n_train`` solved ones were trained on) and where test starts
    lie outside the training region."""
    store = data if isinstance(data, DatasetStore) else DatasetStore.open(data)
    try:
        settings, rows, name = store.settings, store.arrays(), store.path.name
    finally:
        if store is not data:
            store.close()
    trained = planner.metadata
    if settings.robot_hash != planner.robot.content_hash:
        raise RobotMismatchError(robot_mismatch("the model", planner.robot, settings.robot))
    differ = problem_differences(trained.dataset, settings)
    if differ:
        raise InvalidValueError(
            f"{name} poses another problem than the model's training data{_of(trained)} (they "
            f"differ in {', '.join(differ)}): evaluate a model on a data set of the robot, "
            "trajectory, limits and criterion it was trained for"
        )
    limits = settings.limits
    planner = planner.with_limits(
        replace(
            planner.limits,
            collisions=limits.collisions,
            environment=limits.environment,
            payload_size=limits.payload_size,
        )
    )
    keep = rows["idx"] >= from_index
    if not keep.any():
        raise InvalidValueError(f"no solved instances with index >= {from_index} in the data set")
    _warn_of_training_data(planner, settings, rows["idx"], from_index, name)
    outside = sum(not planner.in_region(q) for q in rows["q0"][keep])
    if outside:
        warnings.warn(
            f"{outside} of the {int(keep.sum())} test starts of {name} lie outside the model's "
            "training region: there the evaluation measures extrapolation",
            stacklevel=2,
        )
    return evaluate_planner(planner, rows["q0"][keep], rows["f"][keep], budget_ms)


def _warn_of_training_data(
    planner: Planner, settings: DatasetSettings, idx: Array, from_index: int, name: str
) -> None:
    """A warning if test instances (solved, index >= from_index; ``idx``: every solved one's,
    ascending) are training instances of the planner's model: those of a data set with its
    training data's settings (the same q0 at each index) among its first n_train solved ones."""
    trained = planner.metadata
    if settings != trained.dataset:
        return
    seen = idx[: trained.n_train]
    overlap = int(np.sum(seen >= from_index))
    if overlap:
        warnings.warn(
            f"{overlap} of the {int(np.sum(idx >= from_index))} test designs of {name} are "
            f"training instances of the model (it was trained on the first {trained.n_train} "
            f"solved instances of a data set with these settings{_of(trained)}): this measures "
            f"the fit, not a test; test on unseen instances from index {int(seen.max()) + 1} "
            "(--from-index) on",
            stacklevel=3,
        )


def _of(trained: ModelMetadata) -> str:
    """' FILE': the file name of a model's training data, if recorded."""
    return f" {trained.dataset_file}" if trained.dataset_file else ""
