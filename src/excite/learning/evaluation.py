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
from excite.dataset.store import DatasetStore
from excite.exceptions import InvalidValueError, RobotMismatchError, ShapeError, SmallMotionWarning
from excite.excitation.objective import relative_f
from excite.learning.planner import Planner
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
    the data set must be for the planner's robot. The planner plans under the data set's
    collision settings (the stored designs' f is only comparable under the same constraints,
    and a data set made without collision avoidance holds starts in collision)."""
    store = data if isinstance(data, DatasetStore) else DatasetStore.open(data)
    try:
        settings, rows = store.settings, store.arrays()
    finally:
        if store is not data:
            store.close()
    if settings.robot_hash != planner.robot.content_hash:
        raise RobotMismatchError(robot_mismatch("the model", planner.robot, settings.robot))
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
    return evaluate_planner(planner, rows["q0"][keep], rows["f"][keep], budget_ms)
