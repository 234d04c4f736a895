"""Path constraints of Problem 1: g(q(t), dq(t), ddq(t)) >= 0 along the whole trajectory.

A :class:`PathConstraint` gives its margins g (T, P) at the states of a time grid, dimensionless
(0 on the limit, about 1 far from it), and the vector-Jacobian product of g with respect to the
states. The solver sees each constraint as one smooth row: the Kreisselmeier-Steinhauser soft
minimum KS(g) = min g - log(sum exp(-rho (g - min g))) / rho over the grid, which is never above
min g (so KS >= 0 is conservative), with its exact gradient pulled back through the Fourier map
(eq. 9-11). Before a trajectory is returned, :meth:`PathSet.check` evaluates every constraint on
a grid 20 times denser than the samples. The torque limit (``excitation.torque``) and the
clearance (``excitation.clearance``) are such constraints; a :class:`StateConstraint` turns any
function of the positions with its gradient into one.

Kreisselmeier and Steinhauser, "Systematic control design by optimizing a vector performance
index", IFAC 1979.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from excite._jit import kernel_array
from excite.excitation._kernels import soft_min_kernel
from excite.trajectory._kernels import fourier_states, state_gather
from excite.trajectory.fourier import TrajectorySpec

Array = NDArray[np.float64]
StateAdjoint = tuple[Array | None, Array | None, Array | None]
VJP = Callable[[Array], StateAdjoint]
RHO = 100.0  # soft-min sharpness on dimensionless margins: at most log(count) / RHO below min g
CHECK_OVERSAMPLE = 20  # the dense check's grid: 20 points per sample interval
# Where q0 itself is close to a constraint's limit, a motion may use up at most this share of
# q0's own margin (Problem 1's lowered rows, the planner's scale-down target): small, not none.
REST_SHARE = 0.5


class TimeGrid:
    """A time grid over one trajectory, ``oversample`` points per sample interval (T = N *
    oversample), with the Fourier basis there and the map between solver variables x and the
    states (eq. 9-11), for shared or per-joint amplitudes of n joints."""

    def __init__(self, spec: TrajectorySpec, n_joints: int, per_joint: bool, oversample: int):
        self.spec, self.n_joints, self.per_joint = spec, n_joints, per_joint
        self.oversample = int(oversample)
        size = spec.n_samples * self.oversample
        self.t = np.arange(size) * (spec.duration / size)
        self.basis = spec.basis(self.t)  # (3, T, 2K)
        self._stacked_t = kernel_array(self.basis.reshape(3 * size, -1).T)  # (2K, 3T)
        self._basis_t = kernel_array(self.basis.transpose(0, 2, 1))  # (3, 2K, T)
        self._gather = state_gather(n_joints, spec.n_harmonics, per_joint)
        w = spec.frequencies
        self._radius_weights = np.stack([np.ones_like(w), w, w**2])  # (3, K): 1, k w, (k w)^2
        self._last_states: tuple[bytes, tuple[Array, Array, Array]] | None = None

    @cached_property
    def samples(self) -> TimeGrid:
        """The grid of the N samples themselves (oversample 1), same spec and layout."""
        if self.oversample == 1:
            return self
        return TimeGrid(self.spec, self.n_joints, self.per_joint, 1)

    def coefficients(self, x: Array) -> Array:
        """[A; B] per joint, (2K, n), of solver variables x."""
        n, k = self.n_joints, self.spec.n_harmonics
        if not self.per_joint:
            return np.repeat(np.asarray(x, dtype=float)[:, None], n, axis=1)
        return np.concatenate([x[: n * k].reshape(n, k), x[n * k :].reshape(n, k)], axis=1).T

    def states(self, x: Array, q0: Array) -> tuple[Array, Array, Array]:
        """q (rad), dq (rad/s), ddq (rad/s^2) on the grid, each (T, n): views of
        :meth:`joint_states`' arrays (do not write to them)."""
        q, dq, ddq = self.joint_states(x, q0)
        return q.T, dq.T, ddq.T

    def positions(self, xs: Array, q0: Array, stride: int = 1) -> Array:
        """q (rad) at every ``stride``-th grid point for a batch of solver variables xs
        (c, n_variables), joint-major: (c, n, T / stride)."""
        basis = self._basis_t[0][:, ::stride]  # (2K, T')
        n, k = self.n_joints, self.spec.n_harmonics
        if not self.per_joint:
            motion = xs @ basis  # (c, T'): every joint alike
            return q0[:, None] + motion[:, None, :]
        coef = np.concatenate(
            [xs[:, : n * k].reshape(-1, n, k), xs[:, n * k :].reshape(-1, n, k)], 2
        )  # (c, n, 2K)
        return q0[:, None] + coef @ basis

    def joint_states(self, x: Array, q0: Array) -> tuple[Array, Array, Array]:
        """q, dq, ddq on the grid in the kernels' layout, each (n, T), C-ordered (one compiled
        call; the last x and q0's are kept, as the dense check's constraints each ask for them:
        do not write to them)."""
        xv = kernel_array(x, float)
        key = xv.tobytes() + np.asarray(q0, dtype=float).tobytes()
        last = self._last_states
        if last is not None and last[0] == key:
            return last[1]
        states = fourier_states(xv, self._gather, self._basis_t, q0)
        self._last_states = (key, states)
        return states  # type: ignore[no-any-return]

    def peaks(self, x: Array) -> tuple[Array, Array]:
        """max over the grid of |q - q0|, |dq|, |ddq| per joint, (3, n), and ddq(0) (n,)
        (shared amplitudes: one motion, evaluated once)."""
        c = self.coefficients(x).T if self.per_joint else np.asarray(x, dtype=float)[None, :]
        motion = (c @ self._stacked_t).reshape(len(c), 3, -1)
        peak, start = np.maximum(motion.max(axis=2), -motion.min(axis=2)).T, motion[:, 2, 0]
        if self.per_joint:
            return peak, start
        return np.repeat(peak, self.n_joints, axis=1), np.repeat(start, self.n_joints)

    def peak_bounds(self, x: Array) -> Array:
        """Upper bounds (3, n) of max |q - q0|, |dq|, |ddq| over all times, per joint: each
        harmonic's radius sqrt(A_k^2 + B_k^2) times 1, k w, (k w)^2, summed (the left-hand
        sides of (14)-(16); q - q0 is a sum of harmonics, eq. 9)."""
        half = x.size // 2
        radii = np.hypot(x[:half], x[half:]).reshape(-1, self.spec.n_harmonics)  # (groups, K)
        used = self._radius_weights @ radii.T  # (3, groups)
        return used if self.per_joint else np.repeat(used, self.n_joints, axis=1)

    def start_acceleration(self, x: Array) -> Array:
        """ddq(0) (n,), rad/s^2, exactly: -sum_k (k w)^2 B_k per joint."""
        return self.basis[2][0] @ self.coefficients(x)

    def pullback(self, adjoint: StateAdjoint) -> Array:
        """The gradient with respect to x (n_variables,) of a function of the grid states whose
        gradients with respect to q, dq, ddq (each (T, n), or None for zero) are ``adjoint``."""
        k = self.spec.n_harmonics
        grad = np.zeros((2 * k, self.n_joints))
        for basis_t, bar in zip(self._basis_t, adjoint, strict=True):
            if bar is not None:
                grad += basis_t @ bar
        if self.per_joint:
            return np.concatenate([grad[:k].T.ravel(), grad[k:].T.ravel()])
        return np.asarray(grad.sum(axis=1))


class PathConstraint(ABC):
    """g(q(t), dq(t), ddq(t)) >= 0 at every time t: margins (T, P), dimensionless (0 on the
    limit, of order 1 far from it), for states (T, n) each."""

    name: str = "path"
    rho: float = RHO  # the soft minimum's sharpness on this constraint's margins
    screening: int = 0  # order in a check that stops at the first failure (lowest first)

    @abstractmethod
    def values(self, q: Array, dq: Array, ddq: Array) -> Array:
        """The margins g (T, P) at states q, dq, ddq (T, n) each."""

    @abstractmethod
    def values_and_vjp(self, q: Array, dq: Array, ddq: Array) -> tuple[Array, VJP]:
        """The margins g (T, P) and the function w (T, P) -> gradients of sum(w * g) with
        respect to q, dq, ddq (each (T, n), None where g does not depend on it)."""

    def minimum(self, grid: TimeGrid, x: Array, q0: Array, exact: bool = False) -> float:
        """The smallest margin on ``grid`` for solver variables x and start q0 (the check);
        a constraint may return a lower bound of it, cheaper to get, unless ``exact``."""
        return float(np.min(self.values(*grid.states(x, q0))))

    def screen(self, grid: TimeGrid, xs: Array, q0: Array, stride: int) -> Array | None:
        """For a batch of solver variables xs (c, n_variables): the least margin (c,) at every
        ``stride``-th point of ``grid`` (an upper bound of the check's: < 0 fails it for sure),
        if this constraint has a screen much cheaper than its check; else None."""
        return None

    def screened_scales(
        self,
        grid: TimeGrid,
        xs: Array,
        q0: Array,
        stride: int,
        slack: float,
        steps: int,
        joint_steps: int = 0,
    ) -> Array | None:
        """For a batch of solver variables xs (c, n_variables): the largest s (c,) in [0, 1]
        at which s x keeps ``slack`` (margin units) in :meth:`screen`, within a few per cent
        (``steps`` steps of a regula falsi), 0 where q0 itself does not; None without a
        screen. joint_steps > 0: per-joint scales of each joint's motion (c, n) instead, each
        joint's raised from that one in turn by that many steps (see
        ``CollisionModel.clear_scales``)."""
        return None

    def rest_margin(self, q0: Array) -> float:
        """The smallest margin at rest in q0 (n,), as the check measures it."""
        zero = np.zeros((1, q0.size))
        return float(np.min(self.values(q0[None, :], zero, zero)))

    def at_rest(self, q0: Array) -> tuple[str, int | None] | None:
        """Why the constraint fails at rest in q0 (n,) (a message, and the joint index it names
        or None), or None if it holds there: no trajectory from q0 could satisfy it."""
        zero = np.zeros((1, q0.size))
        low = float(np.min(self.values(q0[None, :], zero, zero)))
        return None if low >= 0 else (f"the {self.name} constraint fails at rest in q0", None)


class StateConstraint(PathConstraint):
    """A path constraint of the positions only, e.g. the clearance: ``function(q, gradient)``
    maps q (T, n) to values d (T, P) and, if ``gradient``, dd/dq (T, P, n) (else None), like
    ``excite.collision.CollisionModel.distances``; the constraint is d >= margin, as margins
    g = (d - margin) / scale (scale > 0: the size of d that counts as far from the limit)."""

    def __init__(
        self,
        name: str,
        function: Callable[[Array, bool], tuple[Array, Array | None]],
        margin: float = 0.0,
        scale: float = 1.0,
    ) -> None:
        self.name, self.function = name, function
        self.margin, self.scale = float(margin), float(scale)

    def values(self, q: Array, dq: Array, ddq: Array) -> Array:
        return (self.function(q, False)[0] - self.margin) / self.scale

    def values_and_vjp(self, q: Array, dq: Array, ddq: Array) -> tuple[Array, VJP]:
        d, grad = self.function(q, True)
        jacobian = np.asarray(grad, dtype=float)  # (T, P, n)

        def vjp(w: Array) -> StateAdjoint:
            return np.einsum("tp,tpn->tn", w, jacobian) / self.scale, None, None

        return (d - self.margin) / self.scale, vjp


def soft_min(g: Array, rho: float = RHO) -> tuple[float, Array]:
    """KS(g) <= min g and its gradient dKS/dg (weights >= 0 summing to 1), g of any shape,
    in one compiled pass."""
    values = kernel_array(g, float)
    ks, weight = soft_min_kernel(values.reshape(-1, values.shape[-1] if values.ndim else 1), rho)
    return float(ks), weight.reshape(values.shape)


class PathSet:
    """The path constraints of one Problem 1 set-up (robot, spec, limits, amplitude layout),
    built once and shared by every start q0: each is one soft-min row for the solver (on a grid
    ``solver_oversample`` times the samples) and is checked on the dense grid."""

    def __init__(
        self,
        constraints: Sequence[PathConstraint],
        spec: TrajectorySpec,
        n_joints: int,
        per_joint: bool,
        solver_oversample: int = 1,
    ) -> None:
        self.constraints = tuple(constraints)
        self.names = tuple(c.name for c in self.constraints)
        self._screening_order = sorted(self.constraints, key=lambda c: c.screening)
        self.solver_grid = TimeGrid(spec, n_joints, per_joint, solver_oversample)
        self.check_grid = TimeGrid(spec, n_joints, per_joint, CHECK_OVERSAMPLE)

    def __len__(self) -> int:
        return len(self.constraints)

    def soft_values(self, x: Array, q0: Array) -> Array:
        """KS of each constraint on the solver grid, (G,): >= 0 means satisfied there."""
        if not self.constraints:
            return np.empty(0)
        states = self.solver_grid.states(x, q0)
        return np.array([soft_min(c.values(*states), c.rho)[0] for c in self.constraints])

    def soft_values_and_pullback(self, x: Array, q0: Array) -> tuple[Array, Callable[[], Array]]:
        """KS of each constraint (G,), and a function that gives their exact gradient with
        respect to x, (G, n_variables), from the same forward pass (the costly part of it, the
        reverse passes, only when called)."""
        if not self.constraints:
            return np.empty(0), lambda: np.empty((0, x.size))
        grid = self.solver_grid
        states = grid.states(x, q0)
        values, weighted = [], []
        for constraint in self.constraints:
            g, vjp = constraint.values_and_vjp(*states)
            ks, weight = soft_min(g, constraint.rho)
            values.append(ks)
            weighted.append((vjp, weight))

        def jacobian() -> Array:
            rows = [grid.pullback(vjp(weight)) for vjp, weight in weighted]
            return np.array(rows).reshape(len(rows), x.size)

        return np.array(values), jacobian

    def screen(self, xs: Array, q0: Array, stride: int = 1) -> Array:
        """The least margin (c,) over the constraints that have a screen
        (:meth:`PathConstraint.screen`) at every ``stride``-th sample, for solver variables xs
        (c, n_variables); inf where none has one."""
        least = np.full(len(xs), np.inf)
        for c in self.constraints:
            found = c.screen(self.solver_grid.samples, xs, q0, stride)
            if found is not None:
                least = np.minimum(least, found)
        return least

    def screened_scales(
        self,
        xs: Array,
        q0: Array,
        slack: float,
        stride: int = 1,
        steps: int = 6,
        joint_steps: int = 0,
    ) -> Array:
        """The largest scales (c,) at which the candidates xs (c, n_variables) keep ``slack``
        in every screen (:meth:`PathConstraint.screened_scales`; the least over the
        constraints that have one, 1 where none has); per-joint ones (c, n) with
        ``joint_steps`` > 0."""
        least = np.ones((len(xs), q0.size) if joint_steps > 0 else len(xs))
        for c in self.constraints:
            found = c.screened_scales(
                self.solver_grid.samples, xs, q0, stride, slack, steps, joint_steps
            )
            if found is not None:
                least = np.minimum(least, found)
        return least

    def rest_minima(self, q0: Array) -> dict[str, float]:
        """The margin of each constraint at rest in q0 (n,): what no motion at all gives."""
        return {c.name: c.rest_margin(q0) for c in self.constraints}

    def minima(
        self, x: Array, q0: Array, dense: bool = True, exact: bool = False, complete: bool = True
    ) -> dict[str, float]:
        """The smallest margin of each constraint on the dense grid (or the solver's): exact,
        or a lower bound where a constraint has a cheaper one (see PathConstraint.minimum).
        complete=False: only up to the first one that fails, in their screening order."""
        grid = self.check_grid if dense else self.solver_grid
        if complete:
            return {c.name: c.minimum(grid, x, q0, exact) for c in self.constraints}
        out = {}
        for c in self._screening_order:
            out[c.name] = c.minimum(grid, x, q0, exact)
            if out[c.name] < 0.0:
                break
        return out
