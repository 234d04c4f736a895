"""Problem 1: minimise the excitation criterion over the amplitudes from several feasible starts.

The non-smooth constraints (14)-(16), sum_k w_k sqrt(A_k^2 + B_k^2) <= bound, are written in
epigraph form with one radius variable per harmonic (and joint): r_k^2 >= A_k^2 + B_k^2, r_k >= 0,
sum_k w_k r_k <= bound, which is smooth everywhere (also at r_k = 0). SciPy's SLSQP (Kraft 1988)
then solves each start with the exact gradient of ``objective``. The result is projected once
more, so that it satisfies (14)-(18) to machine precision, and put on its canonical mirror
branch (A -> -A leaves f unchanged, time reversal).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from excite._threads import on_one_blas_thread
from excite.design.objective import Criterion, ExcitationObjective
from excite.exceptions import InvalidValueError
from excite.robot.model import RobotModel
from excite.trajectory.constraints import (
    Bounds,
    Limits,
    PeakMotion,
    constraint_violation,
    constraint_weights,
    equality_matrix,
    joint_bounds,
    peak_motion,
    peak_torque_ratio,
)
from excite.trajectory.fourier import Amplitudes, FourierTrajectory, TrajectorySpec
from excite.trajectory.projection import project, scale_to_boundary

Array = NDArray[np.float64]
_BIG = 1e12  # objective reported to SLSQP for a rank-deficient regressor


@dataclass(frozen=True, eq=False)
class DesignResult:
    """Outcome of Problem 1 for one q0.

    amplitudes: best design (canonical branch). f, cond, sigma_min: criterion and Y_L's
    condition number and smallest singular value at the design (exact SVD). status: 'ok',
    'not_converged' (best start hit the iteration cap) or 'failed' (no start gave a full-rank
    Y_L). iterations: SLSQP iterations of the best start. n_starts: starts run. elapsed: s.
    start_f: best f of every start, for spotting local optima. active: names of the active
    constraints (14)-(16), with joint index when per joint. peak: true peak motion on a dense grid.
    """

    amplitudes: Amplitudes
    f: float
    cond: float
    sigma_min: float
    status: str
    iterations: int
    n_starts: int
    elapsed: float
    trajectory: FourierTrajectory
    start_f: Array = field(repr=False)
    active: tuple[str, ...] = ()
    peak: PeakMotion | None = field(default=None, repr=False)
    torque_ratio: float | None = None

    @property
    def n_local_optima(self) -> int:
        """Distinct f values among the converged starts (relative tolerance 1e-4)."""
        finite = np.sort(self.start_f[np.isfinite(self.start_f)])
        if finite.size == 0:
            return 0
        return int(1 + np.sum(np.diff(finite) > 1e-4 * finite[1:]))


class _SlsqpProblem:
    """SLSQP form of Problem 1 on x = [A (P), B (P)], P = K or n K amplitude pairs.

    Inequalities (14)-(16) use the smoothed radius rho_k = sqrt(A_k^2 + B_k^2 + eps^2): smooth
    everywhere, never below the true radius (so never looser than the paper's constraint), and
    with a gradient that does not vanish when one harmonic is switched off (an epigraph form
    r_k^2 >= A_k^2 + B_k^2 does, and stalls SLSQP there).
    """

    EPS = 1e-9  # rad

    def __init__(self, objective: ExcitationObjective, bounds: Bounds, limits: Limits) -> None:
        spec = objective.spec
        n, k = objective.model.n_joints, spec.n_harmonics
        self.objective = objective
        self.groups = n if objective.per_joint else 1
        self.pairs = self.groups * k
        weights = constraint_weights(spec)  # (3, K)
        stacked = bounds.stacked()
        rhs = stacked if objective.per_joint else stacked.min(axis=1, keepdims=True)
        rows, values, names = [], [], []
        for c, name in enumerate(("range (14)", "velocity (15)", "acceleration (16)")):
            for g in range(self.groups):
                if np.isfinite(rhs[c, g]):
                    row = np.zeros(self.pairs)
                    row[g * k : (g + 1) * k] = weights[c]
                    rows.append(row)
                    values.append(rhs[c, g])
                    names.append(name if self.groups == 1 else f"{name} joint {g + 1}")
        self.lin_rows, self.lin_rhs, self.lin_names = np.array(rows), np.array(values), names
        eq_one = equality_matrix(spec, limits.zero_initial_acceleration)  # (m, 2K) on [A; B]
        p = self.pairs
        eq_rows = []
        for g in range(self.groups):
            for row in eq_one:
                full = np.zeros(2 * p)
                full[g * k : (g + 1) * k] = row[:k]
                full[p + g * k : p + (g + 1) * k] = row[k:]
                eq_rows.append(full)
        self.eq = np.array(eq_rows)

    def radii(self, x: Array) -> Array:
        """True radii sqrt(A_k^2 + B_k^2), (P,)."""
        return np.hypot(x[: self.pairs], x[self.pairs :])

    def constraints(self) -> list[dict[str, object]]:
        p, eps2 = self.pairs, self.EPS**2

        def ineq(x: Array) -> Array:
            rho = np.sqrt(x[:p] ** 2 + x[p:] ** 2 + eps2)
            return self.lin_rhs - self.lin_rows @ rho

        def ineq_jac(x: Array) -> Array:
            rho = np.sqrt(x[:p] ** 2 + x[p:] ** 2 + eps2)
            return -np.hstack([self.lin_rows * (x[:p] / rho), self.lin_rows * (x[p:] / rho)])

        return [
            {"type": "eq", "fun": lambda x: self.eq @ x, "jac": lambda x: self.eq},
            {"type": "ineq", "fun": ineq, "jac": ineq_jac},
        ]

    def fun(self, x: Array) -> tuple[float, Array]:
        f, g = self.objective.value_and_grad(x)
        if not np.isfinite(f):
            return _BIG, np.zeros_like(x)
        return f, g


def random_start(
    objective: ExcitationObjective, bounds: Bounds, limits: Limits, rng: np.random.Generator
) -> Amplitudes:
    """A random feasible design: Gaussian amplitudes decaying with k, projected (Remark 2)."""
    spec = objective.spec
    k = np.arange(1, spec.n_harmonics + 1)
    shape = (
        (objective.model.n_joints, spec.n_harmonics) if objective.per_joint else (spec.n_harmonics,)
    )
    raw = Amplitudes(rng.normal(size=shape) / k, rng.normal(size=shape) / k)
    return project(raw, spec, bounds, "euclidean", limits.zero_initial_acceleration)


def _finalise(
    objective: ExcitationObjective, amplitudes: Amplitudes, bounds: Bounds, limits: Limits
) -> Amplitudes:
    """Exact equalities (Euclidean projection), then scale down if any inequality is exceeded."""
    fixed = project(
        amplitudes,
        objective.spec,
        bounds,
        "euclidean",
        limits.zero_initial_acceleration,
        allow_up=False,
    )
    return fixed.canonical()


def _torque_safe(
    model: RobotModel, trajectory: FourierTrajectory, limits: Limits
) -> FourierTrajectory:
    """Scale the motion down (bisection) until the worst-case payload torques are within limits."""
    if limits.torque_payload_mass is None or not np.all(np.isfinite(model.tau_max)):
        return trajectory

    def scaled(s: float) -> FourierTrajectory:
        amp = trajectory.amplitudes
        return FourierTrajectory(trajectory.spec, trajectory.q0, Amplitudes(amp.A * s, amp.B * s))

    if peak_torque_ratio(model, trajectory, limits) <= 1.0:
        return trajectory
    if peak_torque_ratio(model, scaled(0.0), limits) > 1.0:
        warnings.warn(
            "torque limits are exceeded by gravity alone at q0; motion left unscaled", stacklevel=3
        )
        return trajectory
    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak_torque_ratio(model, scaled(mid), limits) <= 1.0 else (lo, mid)
    return scaled(lo)


def _solve_starts(
    objective: ExcitationObjective,
    problem: _SlsqpProblem,
    start_list: list[Amplitudes],
    bounds: Bounds,
    limits: Limits,
    layout: int | None,
    max_iterations: int,
    tolerance: float,
) -> tuple[tuple[float, Amplitudes, int, bool] | None, Array]:
    """SLSQP from every start; the best (f, amplitudes, iterations, hit the cap) and all f."""
    spec = objective.spec
    best: tuple[float, Amplitudes, int, bool] | None = None
    start_f = np.full(len(start_list), np.inf)
    for i, given in enumerate(start_list):
        start = _finalise(objective, given, bounds, limits)  # explicit starts may be off by a hair
        f0 = objective.value(start.vector)
        if not np.isfinite(f0):
            continue
        scale = max(abs(f0), 1.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sol = minimize(
                lambda x, s=scale: tuple(v / s for v in problem.fun(x)),
                start.vector,
                jac=True,
                method="SLSQP",
                constraints=problem.constraints(),
                options={"maxiter": max_iterations, "ftol": tolerance},
            )
        candidate = _finalise(
            objective, Amplitudes.from_vector(sol.x, spec.n_harmonics, layout), bounds, limits
        )
        f = objective.value(candidate.vector)
        if not np.isfinite(f) or f > f0:  # keep the (feasible) start if SLSQP made it worse
            candidate, f = start, f0
        start_f[i] = f
        if best is None or f < best[0]:
            best = (f, candidate, int(sol.nit), bool(sol.status == 9))
    return best, start_f


@on_one_blas_thread  # same bits in every process, whatever its BLAS threading
def design(
    model: RobotModel,
    q0: ArrayLike,
    spec: TrajectorySpec | None = None,
    limits: Limits | None = None,
    starts: int | Sequence[Amplitudes] = 8,
    rng: np.random.Generator | int | None = None,
    per_joint: bool = False,
    criterion: Criterion = "paper",
    column_scale: ArrayLike | None = None,
    max_iterations: int = 200,
    tolerance: float = 1e-7,
) -> DesignResult:
    """Solve Problem 1 for start configuration q0 (n,), rad.

    starts: number of random feasible starts, or explicit start amplitudes. rng: a Generator or
    seed (same seed, same result). per_joint: one amplitude set per joint. tolerance: SLSQP's
    relative stopping tolerance on f. Returns the best design over all starts.
    """
    t_start = time.perf_counter()
    if isinstance(starts, int) and starts < 1:
        raise InvalidValueError(f"starts must be at least 1, got {starts}")
    spec = spec or TrajectorySpec()
    limits = limits or Limits()
    bounds = joint_bounds(model, q0, limits)
    q0_arr = np.asarray(q0, dtype=float)
    objective = ExcitationObjective(model, q0_arr, spec, per_joint, criterion, column_scale)
    problem = _SlsqpProblem(objective, bounds, limits)
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    start_list = (
        [random_start(objective, bounds, limits, generator) for _ in range(starts)]
        if isinstance(starts, int)
        else list(starts)
    )
    layout = model.n_joints if per_joint else None
    best, start_f = _solve_starts(
        objective, problem, start_list, bounds, limits, layout, max_iterations, tolerance
    )
    if best is None:
        amplitudes = (
            start_list[0]
            if start_list
            else Amplitudes(np.zeros(spec.n_harmonics), np.zeros(spec.n_harmonics))
        )
        best = (np.inf, amplitudes, 0, False)
    _, amplitudes, iterations, hit_cap = best
    trajectory = _torque_safe(model, FourierTrajectory(spec, q0_arr, amplitudes), limits)
    amplitudes = trajectory.amplitudes
    report = objective.report(amplitudes.vector)
    status = "failed" if report.status != "ok" else ("not_converged" if hit_cap else "ok")
    used = problem.lin_rows @ problem.radii(amplitudes.vector)
    active = tuple(
        name
        for name, u, r in zip(problem.lin_names, used, problem.lin_rhs, strict=True)
        if u >= r * (1 - 1e-6)
    )
    assert constraint_violation(amplitudes, spec, bounds, limits.zero_initial_acceleration) <= 1e-8
    return DesignResult(
        amplitudes=amplitudes,
        f=report.f,
        cond=report.cond,
        sigma_min=report.sigma_min,
        status=status,
        iterations=iterations,
        n_starts=len(start_list),
        elapsed=time.perf_counter() - t_start,
        trajectory=trajectory,
        start_f=start_f,
        active=active,
        peak=peak_motion(trajectory),
        torque_ratio=None
        if limits.torque_payload_mass is None
        else peak_torque_ratio(model, trajectory, limits),
    )


__all__ = ["DesignResult", "design", "random_start", "scale_to_boundary"]
