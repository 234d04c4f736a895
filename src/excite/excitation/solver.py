"""The multi-start solver of Problem 1 and the time-budgeted correction the planner runs.

SciPy's SLSQP (Kraft 1988, driven by ``excite.excitation.sqp``) solves
:func:`~excite.excitation.problem.build_problem`'s instance from each start with the exact
gradient of the objective; the inequalities use a smoothed radius (see
``problem``), the path constraints (torque limits) their soft minima. The result is projected
once more, so that it satisfies (14)-(18) to machine precision, put on its canonical mirror
branch (A -> -A leaves f unchanged, time reversal), and checked on the dense grid (scaled down
towards q0 in the rare case it fails there).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._threads import on_one_blas_thread, one_blas_thread
from excite._validation import as_rng, require_type
from excite.dynamics.regressor import payload_rank
from excite.exceptions import BudgetExhausted, InvalidValueError, PoorExcitationWarning
from excite.excitation.objective import CRITERIA, WEIGHTED, Criterion
from excite.excitation.problem import ExcitationProblem, SafetyCheck, build_problem
from excite.excitation.sqp import slsqp
from excite.excitation.torque import TorqueLimit
from excite.robot import as_robot
from excite.robot.model import RobotModel
from excite.trajectory.constraints import Limits, PeakMotion, peak_motion
from excite.trajectory.fourier import Amplitudes, FourierTrajectory, TrajectorySpec

Array = NDArray[np.float64]
# cond(Y_L) above which a design is said to excite the payload poorly. Designs with room to move
# reach 4-50 on the built-in robots (8 starts); shared amplitudes from a start near the floor or
# a joint limit, where every joint's motion is as small as the tightest one's, reach 250-10^6.
POOR_CONDITION = 100.0


@dataclass(frozen=True)
class SolverSettings:
    """How Problem 1 is posed and solved.

    starts: random feasible starts. per_joint: one amplitude set per joint. criterion: 'paper'
    (eq. 8), 'cond' or 'logdet'. column_scale: optional (10,) weights on Y_L's columns.
    max_iterations: SLSQP iterations per start. tolerance: SLSQP's relative tolerance on f.
    """

    starts: int = 8
    per_joint: bool = False
    criterion: Criterion = "paper"
    column_scale: tuple[float, ...] | None = None
    max_iterations: int = 200
    tolerance: float = 1e-7

    def __post_init__(self) -> None:
        for name in ("starts", "max_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InvalidValueError(f"{name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        if not isinstance(self.per_joint, bool | np.bool_):
            raise InvalidValueError(f"per_joint must be True or False, got {self.per_joint!r}")
        object.__setattr__(self, "per_joint", bool(self.per_joint))
        if self.criterion not in CRITERIA:
            raise InvalidValueError(f"unknown criterion {self.criterion!r}; use one of {CRITERIA}")
        if not isinstance(self.tolerance, float | int) or not 0 < self.tolerance < 1:
            raise InvalidValueError(f"tolerance must be in (0, 1), got {self.tolerance!r}")
        if self.column_scale is not None:
            scale = tuple(float(v) for v in self.column_scale)
            if len(scale) != 10 or not all(np.isfinite(v) and v > 0 for v in scale):
                raise InvalidValueError(f"column_scale must be 10 positive numbers, got {scale}")
            object.__setattr__(self, "column_scale", scale)

    @classmethod
    def with_options(cls, base: SolverSettings | None, **options: Any) -> SolverSettings:
        """``base`` (default settings if None) with the named fields replaced."""
        require_type(base, (cls, type(None)), "solver")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise InvalidValueError(f"unknown solver option(s) {unknown}; use {sorted(known)}")
        return replace(base or cls(), **options)

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SolverSettings:
        return cls(**data)


@dataclass(frozen=True, eq=False)
class DesignResult:
    """Outcome of Problem 1 for one q0.

    amplitudes: best design (canonical branch). f, cond, sigma_min: criterion and Y_L's
    condition number and smallest singular value at the design (exact SVD). status: 'ok',
    'not_converged' (best start hit the iteration cap) or 'failed' (no start gave a full-rank
    Y_L). iterations: SLSQP iterations of the best start. n_starts: starts run. elapsed: s.
    start_f: best f of every start, for spotting local optima. active: names of the active
    constraints (14)-(16), with joint index when per joint, and path constraints. peak: true
    peak motion on a dense grid. problem: the instance solved (its bounds are the effective
    limits at q0). check: the dense check of the returned design. torque_ratio: its max |tau| /
    tau_max with the worst-case payload on the dense grid (None: torques not checked, and
    ``torque_note`` says why). min_clearance: the least distance (m) between any two bodies kept
    apart on the dense grid (None: collisions not checked). scaled: the factor the best design
    was scaled down by to pass the check (1: it passed as solved). regressor_cond: cond(Y_L) of
    the plain regressor (eq. 8's, whatever the criterion; above :data:`POOR_CONDITION` the
    design comes with a :class:`~excite.exceptions.PoorExcitationWarning`).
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
    problem: ExcitationProblem = field(repr=False)
    active: tuple[str, ...] = ()
    peak: PeakMotion | None = field(default=None, repr=False)
    torque_ratio: float | None = None
    check: SafetyCheck | None = field(default=None, repr=False)
    torque_note: str | None = None
    scaled: float = 1.0
    regressor_cond: float = np.nan

    @property
    def min_clearance(self) -> float | None:
        return None if self.check is None else self.check.clearance

    @property
    def n_local_optima(self) -> int:
        """Distinct f values among the converged starts (relative tolerance 1e-4)."""
        finite = np.sort(self.start_f[np.isfinite(self.start_f)])
        if finite.size == 0:
            return 0
        return int(1 + np.sum(np.diff(finite) > 1e-4 * finite[1:]))

    def to_dict(self) -> dict[str, Any]:
        """The result as plain JSON-able values (``excite design --json``)."""
        bounds, peak = self.problem.bounds, self.peak or peak_motion(self.trajectory)
        return {
            "q0": self.trajectory.q0.tolist(),
            "f": self.f,
            "cond": self.cond,
            "sigma_min": self.sigma_min,
            "status": self.status,
            "per_joint": self.amplitudes.per_joint,
            "A": self.amplitudes.A.tolist(),
            "B": self.amplitudes.B.tolist(),
            "active_constraints": list(self.active),
            "iterations": self.iterations,
            "starts": self.n_starts,
            "local_optima": self.n_local_optima,
            "elapsed_s": self.elapsed,
            "torque_ratio": self.torque_ratio,
            "min_clearance": self.min_clearance,
            "scaled": self.scaled,
            "regressor_cond": self.regressor_cond,
            "safety": self.problem.feasible.limits.safety(self.problem.objective.model),
            "peak": {k: getattr(peak, k).tolist() for k in ("q_offset", "dq", "ddq")},
            "bounds": {k: getattr(bounds, k).tolist() for k in ("q_range", "dq_max", "ddq_max")},
            "spec": self.trajectory.spec.to_dict(),
        }


def _solve_from(
    problem: ExcitationProblem, start: Amplitudes, settings: SolverSettings
) -> tuple[float, Amplitudes, int, bool]:
    """SLSQP from one start: (f, amplitudes, iterations, hit the cap); the (feasible) start
    itself when SLSQP made it worse; f = inf when the start's Y_L is rank deficient."""
    start = problem.finalise(start.vector)  # explicit starts may be off by a hair
    f0 = problem.objective.value(start.vector)
    if not np.isfinite(f0):
        return np.inf, start, 0, False
    functions = problem.sqp(max(abs(f0), 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sol = slsqp(
            functions.evaluate,
            functions.gradient,
            start.vector,
            problem.n_equalities,
            settings.max_iterations,
            settings.tolerance,
        )
    candidate = problem.finalise(sol.x)
    f = problem.objective.value(candidate.vector)
    if not np.isfinite(f) or f > f0 or not problem.path_satisfied(candidate.vector):
        candidate, f = start, f0
    return f, candidate, sol.iterations, sol.status == 9


@on_one_blas_thread  # same bits in every process, whatever its BLAS threading
def design(
    model: RobotModel,
    q0: ArrayLike,
    spec: TrajectorySpec | None = None,
    limits: Limits | None = None,
    solver: SolverSettings | None = None,
    rng: np.random.Generator | int | None = None,
    initial: Sequence[Amplitudes] | None = None,
    prior: ArrayLike | None = None,
    presolve: bool = True,
    **options: Any,
) -> DesignResult:
    """Solve Problem 1 for start configuration q0 (n,), rad.

    solver: the :class:`SolverSettings`; keyword ``options`` override single fields of it
    (``design(model, q0, starts=2, per_joint=True)``). rng: a Generator or seed for the random
    starts (same seed, same result). initial: explicit start amplitudes instead of random ones.
    Criterion 'noise' (and 'friction') solves from the paper criterion's optimum of each start
    (its own landscape has more poor local optima), so it takes about twice as long;
    ``presolve=False`` solves from the starts as they are (e.g. designs of the same criterion).
    prior: the information (10, 10) of runs already made: the next run's trajectory is then
    designed for the combined information (see :func:`excite.estimation.prior_information`).
    Returns the best design over all starts.
    """
    t_start = time.perf_counter()
    model = as_robot(model)
    settings = SolverSettings.with_options(solver, **options)
    require_identifiable(model)
    require_type(spec, (TrajectorySpec, type(None)), "spec")
    if spec is not None and not spec.whole_periods:
        warnings.warn(
            f"the duration {spec.duration:g} s spans {spec.periods:.4g} periods of omega_f: the "
            "trajectory does not end back at q0 at rest (it stops in motion); make duration a "
            "whole number of periods 2 pi / omega_f",
            stacklevel=3,  # the caller of design, past its one-BLAS-thread wrapper
        )
    limits = Limits() if limits is None else limits
    problem = build_problem(
        model, q0, spec, limits, settings.per_joint, settings.criterion, settings.column_scale
    ).with_prior(prior)
    generator = as_rng(rng)
    starts = (
        [problem.random_start(generator) for _ in range(settings.starts)]
        if initial is None
        else list(initial)
    )
    if not starts:
        raise InvalidValueError("initial must hold at least one start")
    for start in starts:
        require_type(start, Amplitudes, "each initial start")
    if settings.criterion in WEIGHTED and presolve:  # rougher: from the paper criterion's optima
        paper = problem.with_criterion("paper")
        starts = [_solve_from(paper, start, settings)[1] for start in starts]
    runs = [_solve_from(problem, start, settings) for start in starts]
    start_f = np.array([r[0] for r in runs])
    _, best, iterations, hit_cap = runs[int(np.argmin(start_f))]
    x, check, scaled = problem.make_safe(best.vector, exact=True)
    amplitudes = problem.feasible.amplitudes(x)
    trajectory = problem.trajectory(amplitudes)
    report = problem.objective.report(amplitudes.vector)
    status = "failed" if report.status != "ok" else ("not_converged" if hit_cap else "ok")
    assert problem.violation(amplitudes) <= 1e-8 and check.ok
    vector = amplitudes.vector
    regressor_cond = problem.objective.regressor_cond(vector)
    note = (
        f"{failure_reason(problem)} (status 'failed')"
        if status == "failed"
        else poor_excitation_note(problem, vector, regressor_cond)
    )
    if note is not None:
        warnings.warn(note, PoorExcitationWarning, stacklevel=3)  # past the BLAS wrapper
    return DesignResult(
        amplitudes=amplitudes,
        f=report.f,
        cond=report.cond,
        sigma_min=report.sigma_min,
        status=status,
        iterations=iterations,
        n_starts=len(starts),
        elapsed=time.perf_counter() - t_start,
        trajectory=trajectory,
        start_f=start_f,
        problem=problem,
        active=problem.active(amplitudes.vector),
        peak=peak_motion(trajectory),
        torque_ratio=check.torque_ratio,
        check=check,
        torque_note=limits.torque_note(model),
        scaled=scaled,
        regressor_cond=regressor_cond,
    )


PER_JOINT_CURE = (
    "per-joint amplitudes (per_joint=True, --per-joint) let the others move (about 10x the solve "
    "time, with the default 8 starts)"
)


def poor_excitation_note(
    problem: ExcitationProblem, x: Array, cond: float, cure: str = PER_JOINT_CURE
) -> str | None:
    """What to tell the user of a design x (n_variables,) of ``problem`` whose Y_L has the
    condition number ``cond`` (None below :data:`POOR_CONDITION`, and for a problem with a
    prior: a next run's Y_L alone need not be well conditioned): how poor it is, what limits
    its motion, and what to try (for shared amplitudes, ``cure``: how to get per-joint ones)."""
    if cond <= POOR_CONDITION or problem.objective.prior is not None:
        return None
    text = (
        f"cond(Y_L) = {cond:.3g}: the trajectory excites some payload parameters far less than "
        f"others (well-excited designs stay below about 50), so they will be poorly identified"
    )
    active = problem.active(x)
    if active:
        text += f"; its motion is limited by {', '.join(active)}"
    if problem.feasible.per_joint:
        return text + "; start further from the joint limits, the floor and obstacles"
    shared = "with shared amplitudes every joint moves as little as the most constrained one"
    return f"{text}; {shared}: {cure}"


GRADIENT_STEP = 0.05  # refine's first projected-gradient step, as a fraction of |x|
STALL = 0.01  # refine's projected-gradient steps end once the step is this fraction of the first
PATH_TARGET = 0.01  # how near the path constraints' boundary a scaled step may end (margin units)
REST_ROOM = 0.02  # a path constraint's margin at rest below which it leaves no room to move


def require_identifiable(model: RobotModel) -> None:
    """Raises InvalidValueError if no motion of ``model`` gives a full-rank Y_L
    (:func:`~excite.dynamics.regressor.payload_rank` < 10): Problem 1 has no solution there."""
    rank = payload_rank(model)
    if rank < 10:
        raise InvalidValueError(
            f"robot {model.name!r}: Y_L has rank {rank} of 10 whatever the motion: its "
            f"{model.n_joints} joints cannot tell some of the payload's parameters apart (as a "
            "planar arm's cannot), so no trajectory identifies all ten"
        )


def failure_reason(problem: ExcitationProblem) -> str:
    """Why no start of ``problem`` gave a full-rank Y_L, in one sentence: a path constraint
    nearly used up at rest in q0 (a joint's torque, the clearance), or the motion the limits
    leave there."""
    q0 = problem.q0
    for constraint in problem.path.constraints:
        margin = constraint.rest_margin(q0)
        if margin >= REST_ROOM:
            continue
        if isinstance(constraint, TorqueLimit):
            ratio, joint, mass = constraint.worst_at_rest(q0)
            load = f"with the {mass:g} kg payload" if mass > 0 else "without a payload"
            return (
                f"at rest in q0 joint {constraint.model.joint_names[joint]!r} already needs "
                f"{ratio:.1%} of its torque limit {load}: no room to move; declare a lighter "
                "payload (--max-payload) or start elsewhere"
            )
        return (
            f"at rest in q0 the {constraint.name} constraint is nearly used up (margin "
            f"{margin:.2g}): no room to move; start elsewhere"
        )
    return "no start gave a full-rank Y_L: the limits at this q0 leave too little motion"


def refine(
    problem: ExcitationProblem,
    x: Array,
    f0: float | None,
    deadline: float,
    clock: Callable[[], float] = time.perf_counter,
) -> tuple[Array, float, int]:
    """Correction steps of ``problem`` from x until ``deadline`` (``clock`` seconds): the best
    point found, its f and the number of improving steps (f0: f at x, if known).

    Projected-gradient steps come first, each one gradient, a Remark 2 projection and, where a
    path constraint fails on the solver's grid, a scaling into it: a few of them fit in a few
    milliseconds, where one SLSQP iteration (its line search, the path constraints' Jacobian)
    often does not. Once they stall (the step shrunk to :data:`STALL` of the first), SLSQP
    iterates from the best point for the time left. The clock is checked before every
    evaluation, so the overrun is at most one of them.
    """
    if f0 is None:
        f0 = problem.objective.value(x)
    if not np.isfinite(f0):
        return x, f0, 0
    x, f0, steps, cost = _gradient_steps(problem, x, f0, deadline, clock)
    if clock() + 2.0 * cost > deadline:
        return x, f0, steps
    x, f0, more = _slsqp_steps(problem, x, f0, deadline, clock, cost)
    return x, f0, steps + more


def warm_refine(problem: ExcitationProblem, x: Array) -> None:
    """Pay :func:`refine`'s first-use costs now (SciPy's SLSQP set-up, ~15 ms once per process),
    so that a budget does not: an SLSQP run from x whose deadline has passed."""
    _slsqp_steps(problem, x, problem.objective.value(x), -np.inf, time.perf_counter, 0.0)


def _gradient_steps(
    problem: ExcitationProblem,
    x: Array,
    f0: float,
    deadline: float,
    clock: Callable[[], float],
) -> tuple[Array, float, int, float]:
    """Steps along the gradient projected onto (17)-(18), each projected (Remark 2: onto the
    equalities, scaled to the boundary of (14)-(16)) and scaled into the path constraints,
    accepted if f falls (the step then grows by 1.5, else shrinks by 0.3), until the deadline
    or a stall: (best x, its f, accepted steps, the slowest step's time in s)."""
    best_x, best_f, improved, cost = x, f0, 0, 0.0
    direction, step, first = None, 0.0, 0.0
    while True:
        start = clock()
        if start + cost > deadline:
            break
        if direction is None:  # the gradient's Euclidean projection onto (17)-(18), unscaled
            gradient = problem.fun(best_x)[1]
            direction = -problem.feasible.project(gradient, None, "euclidean")
            norm = float(np.linalg.norm(direction))
            if not np.isfinite(norm) or norm == 0.0:
                break
            if first == 0.0:
                first = step = GRADIENT_STEP * float(np.linalg.norm(best_x)) / norm
        trial = problem.within_path(
            problem.project(best_x + step * direction), PATH_TARGET, lambda: clock() > deadline
        )
        f = problem.objective.value(trial)
        cost = max(cost, clock() - start)
        if f < best_f:
            best_x, best_f, improved = trial, f, improved + 1
            step, direction = 1.5 * step, None
        else:
            step *= 0.3
            if step < STALL * first:
                break
    return best_x, best_f, improved, cost


def _slsqp_steps(
    problem: ExcitationProblem,
    x: Array,
    f0: float,
    deadline: float,
    clock: Callable[[], float],
    cost_s: float,
) -> tuple[Array, float, int]:
    """SLSQP iterations from x until the deadline, each iterate brought back into the
    constraint set (Remark 2, then scaled into the path constraints): (best x, its f, the
    improving iterations). cost_s: the slowest evaluation so far, s."""
    best_f, best_x, improved = f0, x, 0
    functions = problem.sqp(max(abs(f0), 1.0))  # positive: a -log det criterion's f is negative
    cost = [cost_s]  # slowest evaluation so far, s

    def timed(fn: Callable[[Array], Any]) -> Callable[[Array], Any]:
        def run(z: Array) -> Any:
            start = clock()
            if start + 2.0 * cost[0] > deadline:
                raise BudgetExhausted
            out = fn(z)
            cost[0] = max(cost[0], clock() - start)
            return out

        return run

    def callback(zk: Array) -> None:
        nonlocal best_f, best_x, improved
        if clock() + cost[0] > deadline:
            raise BudgetExhausted
        # SQP iterates may lie outside: scaled in, the search ending at the deadline
        candidate = problem.within_path(problem.project(zk), stop=lambda: clock() > deadline)
        f = problem.objective.value(candidate)
        if f < best_f:
            best_f, best_x, improved = f, candidate, improved + 1

    try:
        with warnings.catch_warnings(), one_blas_thread():
            warnings.simplefilter("ignore", RuntimeWarning)
            slsqp(
                timed(functions.evaluate),
                timed(functions.gradient),
                x,
                problem.n_equalities,
                100,
                1e-9,
                callback,
            )
    except BudgetExhausted:
        pass
    return best_x, best_f, improved
