"""Problem 1 for one start configuration: variables, objective (eq. 8), constraints (14)-(18)
and the path constraints (``excite.excitation.path``: by default the torque limits).

:func:`build_problem` returns the instance that the multi-start solver and the planner's
correction both solve, and that tests check directly. The inequalities use the smoothed radius
rho_k = sqrt(A_k^2 + B_k^2 + eps^2) in ``sum_k w_k rho_k <= bound``: smooth everywhere, never below
the true radius (so never looser than the paper's constraint), and with a gradient that does not
vanish when a harmonic is switched off (an epigraph form r_k^2 >= A_k^2 + B_k^2 does, and stalls
SLSQP there). Each path constraint is one more inequality, its soft minimum over a time grid
(lowered where q0 is so close to the limit that resting there would fail it: the motion may
then use up half of q0's own margin, :attr:`ExcitationProblem.path_floor`).
:meth:`ExcitationProblem.check` is the check every returned trajectory passes: all of them on a
grid 20 times denser than the samples, and ddq(0) = 0 where asked; :meth:`ExcitationProblem.
make_safe` scales a design that fails it down towards q0 (which keeps the equalities) until it
passes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._jit import kernel_array
from excite.collision.distance import CollisionModel, collision_model
from excite.exceptions import InvalidValueError, StartConfigurationError
from excite.excitation import _kernels
from excite.excitation.clearance import ClearanceLimit
from excite.excitation.objective import Criterion, ExcitationObjective
from excite.excitation.path import REST_SHARE, PathConstraint, PathSet
from excite.excitation.torque import TorqueLimit
from excite.robot import as_robot
from excite.robot.model import RobotModel, with_payload_body
from excite.trajectory.constraints import Bounds, Limits, constraint_violation
from excite.trajectory.feasible_set import FeasibleSet
from excite.trajectory.fourier import Amplitudes, FourierTrajectory, TrajectorySpec

Array = NDArray[np.float64]
RADIUS_EPS = 1e-9  # rad, smoothing of the radius in (14)-(16)
BIG = 1e12  # objective reported to SLSQP for a rank-deficient regressor
CHECK_TOL = 1e-9  # slack of the dense check's (14)-(16) (relative) and ddq(0) = 0 (rad/s^2)
SCALE_STEPS = 16  # the scale-down fallback stops within 2^-16 of the largest passing scale,
MARGIN_TARGET = 3e-3  # or at a passing one with a margin below this (0.3 % of tau_max)


@dataclass(frozen=True)
class SafetyCheck:
    """What the dense check found for one trajectory (grid 20x the samples).

    motion: the largest peak |q - q0|, |dq|, |ddq| over the joints relative to its bound of
    (14)-(16), (3,). ddq0: max |ddq(0)|, rad/s^2 (0 required when the limits ask for it).
    minima: the smallest margin of each path constraint (>= 0 required). torque_ratio: max
    |tau| / tau_max with the worst-case payload (None: torques not checked). ok: all passed.
    clearance: the least distance between the bodies kept apart, m (None: collisions not
    checked). Checks with ``exact=False`` give bounds: the motion and the torque ratio from
    above, the clearance from below.
    """

    motion: Array
    ddq0: float
    minima: dict[str, float]
    torque_ratio: float | None
    ok: bool
    clearance: float | None = None

    @property
    def margin(self) -> float:
        """The smallest path-constraint margin (1 if none); -inf if another part failed."""
        if not self.ok and all(v >= 0.0 for v in self.minima.values()):
            return -np.inf
        return min(self.minima.values(), default=1.0)


def path_constraints(
    model: RobotModel, spec: TrajectorySpec, limits: Limits, per_joint: bool
) -> PathSet:
    """The path constraints ``limits`` ask for on ``model``: the torque limit when a payload
    mass is known (see :meth:`Limits.payload_mass`), and the clearance (``limits.collisions``)
    of the robot's collision bodies and the payload body from the environment and each other.
    Each is one more row of Problem 1 and one more item of the dense check; any
    :class:`~excite.excitation.path.PathConstraint` joins them here."""
    constraints: list[PathConstraint] = []
    mass = limits.payload_mass(model)
    if mass is not None:
        constraints.append(TorqueLimit(model, mass, limits.payload_radius))
    collision = collision_checks(model, limits)
    if collision is not None:
        constraints.append(ClearanceLimit(collision))
    return PathSet(constraints, spec, model.n_joints, per_joint)


def collision_checks(model: RobotModel, limits: Limits) -> CollisionModel | None:
    """The pairs ``limits`` keep apart on ``model`` (its collision bodies and the payload body
    in ``limits.environment``), or None when collisions are not checked or nothing can collide."""
    if not limits.collisions:
        return None
    collision = collision_model(with_payload_body(model, limits.payload_size), limits.environment)
    return collision if collision.pairs else None


@dataclass(frozen=True, eq=False)
class ExcitationProblem:
    """Problem 1 at one q0: minimise ``objective`` over x (n_variables,) subject to the
    feasible set's constraints with ``bounds`` and the ``path`` constraints."""

    objective: ExcitationObjective
    feasible: FeasibleSet
    bounds: Bounds
    path: PathSet

    @cached_property
    def _rows(self) -> tuple[Array, Array, list[str]]:
        """(14)-(16) as rows (only the solver needs them; the online path does not)."""
        return self.feasible.inequalities(self.bounds)

    @property
    def q0(self) -> Array:
        return self.objective.q0

    @property
    def n_variables(self) -> int:
        return self.feasible.n_variables

    @classmethod
    def start_at(
        cls,
        objective: ExcitationObjective,
        feasible: FeasibleSet,
        q0: ArrayLike,
        path: PathSet | None = None,
        check_start: bool = True,
    ) -> ExcitationProblem:
        """The problem of ``objective``, ``feasible`` and ``path`` (built once; default: what
        the feasible set's limits ask for) from start q0 (n,), rad. Raises for an unusable q0,
        and (``check_start``) for one where a path constraint fails at rest (e.g. the arm cannot
        hold the payload there)."""
        bounds = feasible.bounds(q0)  # checks q0 first
        if path is None:
            path = path_constraints(
                feasible.model, feasible.spec, feasible.limits, feasible.per_joint
            )
        problem = cls(objective.with_q0(q0), feasible, bounds, path)
        if check_start:
            problem._check_start()
        return problem

    def at(self, q0: ArrayLike) -> ExcitationProblem:
        """The same problem from another start q0 (n,), sharing the set-up."""
        return self.start_at(self.objective, self.feasible, q0, self.path)

    def with_criterion(self, criterion: Criterion) -> ExcitationProblem:
        """The same problem under another criterion (same variables, constraints, prior)."""
        return replace(self, objective=self.objective.with_criterion(criterion))

    def with_prior(self, information: ArrayLike | None) -> ExcitationProblem:
        """The same problem for the next run after runs already made: the criterion of the
        combined information (see :meth:`ExcitationObjective.with_prior`)."""
        return replace(self, objective=self.objective.with_prior(information))

    def _check_start(self) -> None:
        """StartConfigurationError naming the constraint (and joint) that fails at rest in q0."""
        for constraint in self.path.constraints:
            problem = constraint.at_rest(self.q0)
            if problem is not None:
                message, index = problem
                joint = None if index is None else self.objective.model.joint_names[index]
                value = None if index is None else float(self.q0[index])
                raise StartConfigurationError(message, joint=joint, index=index, value=value)

    def fun(self, x: Array) -> tuple[float, Array]:
        """f and its gradient for SLSQP; a rank-deficient Y_L gives (BIG, 0)."""
        f, g = self.objective.value_and_grad(x)
        if not np.isfinite(f):
            return BIG, np.zeros_like(x)
        return f, g

    @property
    def n_equalities(self) -> int:
        """How many of :meth:`constraints` are equalities: (17)-(18), and ddq(0) = 0 if asked."""
        return int(self._kernel_rows[0].shape[0])

    def constraints(self, x: Array) -> Array:
        """Problem 1's constraint rows at x for SLSQP, (m,): the equalities (17)-(18) (= 0, the
        first :attr:`n_equalities`), then (14)-(16) with the smoothed radius and each path
        constraint's soft minimum over the solver's grid (>= 0)."""
        x = kernel_array(x, float)
        return self._linear_rows(x, self.soft_values(x))

    def constraint_jacobian(self, x: Array) -> Array:
        """d :meth:`constraints` / dx, (m, n_variables)."""
        x = kernel_array(x, float)
        return self._linear_jacobian(x, self._soft_values_and_pullback(x)[1]())

    def sqp(self, scale: float = 1.0) -> SQPFunctions:
        """f / scale and :meth:`constraints` with their gradients, split for ``sqp.slsqp``."""
        return SQPFunctions(self, scale)

    def _linear_rows(self, x: Array, path: Array) -> Array:
        """:meth:`constraints` at x, given the path constraints' values (G,)."""
        eq, rows, rhs = self._kernel_rows
        return _kernels.linear_rows_kernel(x, eq, rows, rhs, RADIUS_EPS, path)  # type: ignore[no-any-return]

    def _linear_jacobian(self, x: Array, path: Array) -> Array:
        """:meth:`constraint_jacobian` at x, given the path constraints' rows (G, n_variables)."""
        eq, rows, _ = self._kernel_rows
        return _kernels.linear_jacobian_kernel(x, eq, rows, RADIUS_EPS, path)  # type: ignore[no-any-return]

    @cached_property
    def _kernel_rows(self) -> tuple[Array, Array, Array]:
        """The equalities (E, n_variables) and (14)-(16)'s rows (R, p) and right-hand sides
        (R,), as the constraint kernels take them."""
        rows, rhs, _ = self._rows
        return tuple(kernel_array(a, float) for a in (self.feasible.equalities(), rows, rhs))  # type: ignore[return-value]

    def soft_values(self, x: Array) -> Array:
        """Problem 1's path-constraint rows at x (G,): each constraint's soft minimum on the
        solver's grid (``PathSet.soft_values``), less :attr:`path_floor`; >= 0 is feasible."""
        return self.path.soft_values(x, self.q0) - self.path_floor

    def _soft_values_and_pullback(self, x: Array) -> tuple[Array, Callable[[], Array]]:
        """:meth:`soft_values` at x, and the function that gives their Jacobian (G,
        n_variables) from the same forward pass (``PathSet.soft_values_and_pullback``)."""
        values, pullback = self.path.soft_values_and_pullback(x, self.q0)
        return values - self.path_floor, pullback

    @cached_property
    def path_floor(self) -> Array:
        """(G,): 0 for each path constraint, but where q0 is so close to its limit that the
        soft minimum at rest falls below :data:`~excite.excitation.path.REST_SHARE` of q0's own
        margin (the tool just above the table after a pick, a joint near its torque limit:
        the solver's sample slack and the soft minimum's own offset exceed what q0 keeps, and
        no motion at all would be feasible): that soft minimum less this share, so that the
        motion may use up at most this share of the margin (and resting in q0 stays
        feasible)."""
        if not len(self.path):
            return np.empty(0)
        rest = self.path.soft_values(np.zeros(self.n_variables), self.q0)
        room = np.maximum(np.array(list(self.path.rest_minima(self.q0).values())), 0.0)
        return np.minimum(rest - REST_SHARE * room, 0.0)

    @property
    def unchecked_pairs(self) -> tuple[tuple[str, str], ...]:
        """The pairs of bodies the clearance is not kept between, as no configuration brings
        them that far apart (``CollisionModel.never_clear``; a box beside the mount)."""
        for constraint in self.path.constraints:
            if isinstance(constraint, ClearanceLimit):
                return constraint.collision.never_clear
        return ()

    def path_satisfied(self, x: Array, tol: float = 1e-7) -> bool:
        """Whether every path-constraint row (:meth:`soft_values`) is >= -tol."""
        return not len(self.path) or bool(np.all(self.soft_values(x) >= -tol))

    def project(self, x: ArrayLike, allow_up: bool = True) -> Array:
        """Remark 2 (the paper's equality step) for one x or a batch (c, n_variables)."""
        return self.feasible.project(x, self.bounds, "paper", allow_up)

    def finalise(self, x: ArrayLike) -> Amplitudes:
        """Exact equalities (Euclidean projection), then scaled down if an inequality is
        exceeded, on the canonical mirror branch: a solver result ready to return."""
        fixed = self.feasible.project(x, self.bounds, "euclidean", allow_up=False)
        return self.feasible.amplitudes(fixed).canonical()

    def random_start(self, rng: np.random.Generator) -> Amplitudes:
        """A random feasible design: Gaussian amplitudes decaying with k, projected (Remark 2),
        scaled down until the path constraints hold on the solver's grid."""
        k = np.arange(1, self.objective.spec.n_harmonics + 1)
        shape = (self.feasible.groups, k.size) if self.feasible.per_joint else (k.size,)
        raw = Amplitudes(rng.normal(size=shape) / k, rng.normal(size=shape) / k)
        x = self.feasible.project(raw.vector, self.bounds, "euclidean")
        return self.feasible.amplitudes(self.within_path(x, 0.02))

    def within_path(
        self, x: Array, target: float = 1e-3, stop: Callable[[], bool] | None = None
    ) -> Array:
        """x scaled down (towards q0) until the path constraints' soft minima on the solver's
        grid are >= 0, within ``target`` of it (regula falsi); x itself if they hold. stop:
        when it returns True, the search ends at the largest passing scale found so far."""
        if not len(self.path):
            return x
        scale = self._largest_scale(
            lambda c: float(np.min(self.soft_values(c * x))), 12, target, stop=stop
        )
        return x * scale

    @staticmethod
    def _largest_scale(
        margin: Callable[[float], float],
        steps: int,
        target: float = 1e-3,
        ends: tuple[float, float] | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> float:
        """A scale s in [0, 1] with margin(s) >= 0, near the largest one: 1 if margin(1) >= 0,
        else a safeguarded search for margin(s) = 0 from s = 0 (the parabola through the last
        three points where it has a root in the bracket, else the secant) until a passing s has
        a margin below ``target`` or the bracket is 2^-steps wide (at most 2 steps evaluations),
        or ``stop()`` is True before a step; 0 if margin(0) < 0. ends: (margin(0), margin(1)) if
        known."""
        low_m, high_m = ends if ends is not None else (np.nan, margin(1.0))
        if high_m >= 0.0:
            return 1.0
        low_m = margin(0.0) if np.isnan(low_m) else low_m
        if low_m < 0.0:
            return 0.0
        points = [(0.0, low_m), (1.0, high_m)]
        low, high = 0.0, 1.0
        for _ in range(2 * steps):
            width = high - low
            if width <= 2.0**-steps or (stop is not None and stop()):
                break
            s = _next_scale(points[-3:], low, high, low_m, high_m)
            s = min(max(s, low + 1e-3 * width), high - 1e-3 * width)
            m = margin(s)
            points.append((s, m))
            if m >= 0.0:
                low, low_m = s, m
                if m <= target:
                    break
            else:
                high, high_m = s, m
        return low

    def check(self, x: ArrayLike, exact: bool = False, complete: bool = True) -> SafetyCheck:
        """The dense check of solver variables x: (14)-(16) on the 20x grid, ddq(0) = 0 where
        the limits ask for it, and every path constraint there (see :class:`SafetyCheck`):
        each evaluated at every grid point if ``exact``, else possibly bounded (the motion: by
        the left-hand sides of (14)-(16), which bound it at every time; the torques:
        from their samples' spectrum, see ``excitation.torque``; the clearance: from its
        samples, ``excitation.clearance``). complete=False stops at the first part that fails
        (a verdict for a candidate to drop: its minima then hold the constraints evaluated)."""
        xv = np.asarray(x, dtype=float)
        grid, limit = self.path.check_grid, self.bounds.stacked()
        motion = np.max(grid.peak_bounds(xv) / limit, axis=1)  # bounds of every time's peaks
        ddq_start = grid.start_acceleration(xv)
        if exact or not np.all(motion <= 1.0 + CHECK_TOL):  # the grid itself may still pass
            peaks, ddq_start = grid.peaks(xv)
            motion = np.max(peaks / limit, axis=1)
        ddq0 = float(np.max(np.abs(ddq_start)))
        smooth_start = ddq0 <= CHECK_TOL  # rad/s^2: the projections give ~1e-16
        ok = bool(
            np.all(motion <= 1.0 + CHECK_TOL)
            and (smooth_start or not self.bounds.zero_initial_acceleration)
        )
        if ok or complete:
            minima = self.path.minima(xv, self.q0, exact=exact, complete=complete)
        else:
            minima = {}
        ok = ok and all(v >= 0.0 for v in minima.values())
        ratio = 1.0 - minima["torque"] if "torque" in minima else None
        return SafetyCheck(motion, ddq0, minima, ratio, ok, self._clearance(minima))

    def screen(self, xs: ArrayLike, stride: int = 1) -> Array:
        """A cheap verdict on candidates xs (c, n_variables) before their checks: the least
        path-constraint margin (c,) at every ``stride``-th sample of the constraints that have
        a screen (the clearance), an upper bound of what :meth:`check` finds (< 0: it fails for
        sure); inf where none has one."""
        return self.path.screen(np.atleast_2d(np.asarray(xs, dtype=float)), self.q0, stride)

    def screened_scales(
        self, xs: ArrayLike, slack: float, stride: int = 1, steps: int = 6, joint_steps: int = 0
    ) -> Array:
        """For candidates xs (c, n_variables): the largest s (c,) in [0, 1] at which s x keeps
        ``slack`` (margin units) at every ``stride``-th sample of :meth:`screen`, within a few
        per cent (``steps`` steps of the Illinois regula falsi for all candidates at once,
        keeping a passing end): a cheap guess of what :meth:`make_safe` finds. 0 where q0
        itself does not keep it. joint_steps > 0 (per-joint amplitudes only): per-joint scales
        (c, n) instead, each joint's raised from that one in turn, the first joint first, by
        that many steps (:meth:`FeasibleSet.scale_joints` applies them)."""
        x = np.atleast_2d(np.asarray(xs, dtype=float))
        if joint_steps > 0 and not self.feasible.per_joint:
            raise InvalidValueError("per-joint scales need per-joint amplitudes")
        return self.path.screened_scales(x, self.q0, slack, stride, steps, joint_steps)

    def _clearance(self, minima: dict[str, float]) -> float | None:
        """The clearance (m) of the clearance constraint's margin in ``minima``, if posed."""
        for constraint in self.path.constraints:
            if isinstance(constraint, ClearanceLimit) and constraint.name in minima:
                return constraint.margin + constraint.scale * minima[constraint.name]
        return None

    def make_safe(
        self,
        x: ArrayLike,
        exact: bool = False,
        report: SafetyCheck | None = None,
    ) -> tuple[Array, SafetyCheck, float]:
        """x if it passes :meth:`check` (``report``: its complete check, if known), else s x
        with the largest s in [0, 1) that passes (regula falsi; scaling keeps the equalities,
        and shrinks the motion and ddq(0): if only path constraints failed, only they are
        evaluated on the way): (x, its check, s)."""
        xv = np.asarray(x, dtype=float)
        report = report or self.check(xv, exact)
        if report.ok:
            return xv, report, 1.0
        if report.margin == -np.inf:  # not only path constraints: check each scale in full
            scale = self._largest_scale(
                lambda c: self.check(c * xv, exact).margin, SCALE_STEPS, MARGIN_TARGET
            )
            return xv * scale, self.check(xv * scale, exact), scale
        seen: dict[float, dict[str, float]] = {0.0: self.path.rest_minima(self.q0)}

        def margin(c: float) -> float:
            seen[c] = self.path.minima(c * xv, self.q0, exact=exact)
            return min(seen[c].values())

        ends = (min(seen[0.0].values()), report.margin)
        scale = self._largest_scale(margin, SCALE_STEPS, MARGIN_TARGET, ends)
        minima = seen[scale]
        ratio = 1.0 - minima["torque"] if "torque" in minima else None
        ok = all(v >= 0.0 for v in minima.values())
        clearance = self._clearance(minima)
        check = SafetyCheck(
            report.motion * scale, report.ddq0 * scale, minima, ratio, ok, clearance
        )
        return xv * scale, check, scale

    def active(self, x: Array, rtol: float = 1e-6) -> tuple[str, ...]:
        """Names of the constraints (14)-(16) active at x, and of the path constraints whose
        soft minimum is within 1e-3 of zero."""
        rows, rhs, names = self._rows
        used = rows @ self.feasible.radii(x)
        out = [n for n, u, r in zip(names, used, rhs, strict=True) if u >= r * (1 - rtol)]
        if len(self.path):
            soft = self.soft_values(np.asarray(x, float))
            out += [n for n, v in zip(self.path.names, soft, strict=True) if v <= 1e-3]
        return tuple(out)

    def violation(self, amplitudes: Amplitudes) -> float:
        """Largest violation of (14)-(18); <= 0 means feasible."""
        return constraint_violation(amplitudes, self.objective.spec, self.bounds)

    def trajectory(self, amplitudes: Amplitudes) -> FourierTrajectory:
        return FourierTrajectory(self.objective.spec, self.q0, amplitudes)


def _next_scale(
    points: list[tuple[float, float]], low: float, high: float, low_m: float, high_m: float
) -> float:
    """The next trial scale in (low, high): a root there of the parabola through ``points`` (3
    of them), else of the secant through the bracket (its midpoint if high_m is -inf)."""
    if not np.isfinite(high_m):
        return 0.5 * (low + high)
    if len(points) == 3 and all(np.isfinite(m) for _, m in points):
        inside = [r for r in _parabola_roots(points) if low < r < high]
        if inside:
            return min(inside)
    return low - low_m * (high - low) / (high_m - low_m)


def _parabola_roots(points: list[tuple[float, float]]) -> list[float]:
    """The real roots of the parabola through three points (s, m) (Newton's divided
    differences, then the quadratic formula in its cancellation-free form); [] if two share an
    s or it has none."""
    (x0, m0), (x1, m1), (x2, m2) = points
    if x0 == x1 or x1 == x2 or x0 == x2:
        return []
    d01, d12 = (m1 - m0) / (x1 - x0), (m2 - m1) / (x2 - x1)
    a = (d12 - d01) / (x2 - x0)
    b, c = d01 - a * (x0 + x1), m0 - d01 * x0 + a * x0 * x1  # m(s) = a s^2 + b s + c
    if a == 0.0:
        return [] if b == 0.0 else [-c / b]
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return []
    q = -0.5 * (b + np.copysign(np.sqrt(disc), b))
    return [q / a] if q == 0.0 else [q / a, c / q]


def build_problem(
    model: RobotModel,
    q0: ArrayLike,
    spec: TrajectorySpec | None = None,
    limits: Limits | None = None,
    per_joint: bool = False,
    criterion: Criterion = "paper",
    column_scale: ArrayLike | None = None,
    path: PathSet | None = None,
) -> ExcitationProblem:
    """Problem 1 for start q0 (n,), rad: objective (eq. 8, or ``criterion``) over shared or
    per-joint amplitudes, constraints (14)-(18) from ``limits`` and the path constraints
    (default: those ``limits`` ask for, :func:`path_constraints`). Raises for an unusable q0."""
    feasible = FeasibleSet(as_robot(model), spec, limits, per_joint)
    feasible.bounds(q0)  # the q0 errors first
    objective = ExcitationObjective(
        feasible.model, q0, feasible.spec, per_joint, criterion, column_scale
    )
    return ExcitationProblem.start_at(objective, feasible, q0, path)


class SQPFunctions:
    """Problem 1 as ``sqp.slsqp`` asks for it: :meth:`evaluate` gives f / scale (BIG where Y_L
    is rank deficient) and the constraint rows at a point, keeping the forward passes;
    :meth:`gradient` their gradients there from those passes (only at accepted points)."""

    def __init__(self, problem: ExcitationProblem, scale: float) -> None:
        self.problem, self.scale = problem, float(scale)
        self._x: Array | None = None  # the point evaluated last, and its reverse passes
        self._objective: Callable[[], Array] | None = None
        self._path: Callable[[], Array] | None = None

    def evaluate(self, x: Array) -> tuple[float, Array]:
        problem = self.problem
        f, self._objective = problem.objective.value_then_gradient(x)
        path, self._path = problem._soft_values_and_pullback(x)
        self._x = x.copy()
        value = f / self.scale if math.isfinite(f) else BIG / self.scale
        return value, problem._linear_rows(self._x, path)

    def gradient(self, x: Array) -> tuple[Array, Array]:
        if self._x is None or x.tobytes() != self._x.tobytes():  # (bitwise: cheaper)
            self.evaluate(x)
        assert self._x is not None and self._objective is not None and self._path is not None
        gradient = self._objective() / self.scale
        return gradient, self.problem._linear_jacobian(self._x, self._path())
