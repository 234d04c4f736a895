"""The clearance path constraint: the arm's collision bodies (and the payload's) keep the
environment's clearance from the floor, the boxes and each other along the whole trajectory.

Margins are g = (d - clearance) / CLEARANCE_SCALE for every checked pair's signed distance d
(m), with exact gradients from ``excite.collision``. The dense check does not need every pair at
every one of its 2000 points: a pair's distance changes at most as fast as one body moves relative
to the other, at most sum_i |dq_i| R_i over the joints between them (R_i: how far the moving
body's points can be from joint i; ``CollisionModel.rate_bounds``). So the distances are
computed at the samples (a trajectory that already fails there is done with), and the dense
grid is evaluated only for the pairs and sample intervals this bound cannot clear
(:meth:`ClearanceLimit.minimum`). :meth:`ClearanceLimit.screen` evaluates many candidates at
a few samples in one pass, to drop the failing ones before their checks, and
:meth:`ClearanceLimit.screened_scales` scales failing ones down to where that screen passes, in
one compiled call for all of them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from excite.collision.distance import CollisionModel, check_start
from excite.excitation.path import REST_SHARE, VJP, PathConstraint, StateAdjoint, TimeGrid

Array = NDArray[np.float64]
CLEARANCE_SCALE = 0.1  # m: a distance this much above the clearance counts as far (g = 1)
# The soft minimum lies at most log(count) / rho below the least margin: 5x the default
# sharpness keeps that within 0.2 mm per e-fold of near-equal distances (0.9 mm for a start at
# rest: 100 equal samples), so that starts just clear of an obstacle stay feasible.
CLEARANCE_RHO = 500.0
# The solver keeps this much more than the clearance at its samples, for the dips between them
# that the dense check sees (which checks the clearance itself): fewer designs scaled down.
SAMPLE_SLACK = 0.002  # m
SUBSETS_KEPT = 256  # pair subsets of the dense check kept for reuse
WEIGHT_FLOOR = 1e-15  # relative soft-min weight below which a pair at a grid point gets no gradient


class ClearanceLimit(PathConstraint):
    """Signed distance >= clearance for every pair ``collision`` checks, at every time."""

    name = "clearance"
    rho = CLEARANCE_RHO
    scale = CLEARANCE_SCALE
    screening = -1  # before the torques: it fails most often, and cheaply (at the samples)

    def __init__(self, collision: CollisionModel) -> None:
        self.collision = collision
        self.margin = collision.clearance
        self._rates = collision.rate_bounds  # (P, n)
        self._solver_margin = self.margin + SAMPLE_SLACK
        self._subsets: dict[bytes, CollisionModel] = {}

    def values(self, q: Array, dq: Array, ddq: Array) -> Array:
        """The solver's margins: distances above clearance + :data:`SAMPLE_SLACK`."""
        return (self.collision.distances(q, False)[0] - self._solver_margin) / self.scale

    def values_and_vjp(self, q: Array, dq: Array, ddq: Array) -> tuple[Array, VJP]:
        """The solver's margins, and a VJP that computes distance gradients only for the pairs
        and at the grid points where the weights matter (the soft minimum's weights vanish a few
        mm above the least distance: most pairs, and most points of a trajectory, need none)."""
        d = self.collision.pair_distances(q.T).T  # (the solver's states: finite)

        def vjp(w: Array) -> StateAdjoint:
            counted = w > WEIGHT_FLOOR * np.max(w)
            rows, pairs = np.flatnonzero(counted.any(axis=1)), np.flatnonzero(counted.any(axis=0))
            grad = np.asarray(self._subset(pairs).distances(q[rows], True)[1])  # (rows, pairs, n)
            q_bar = np.zeros_like(q)
            q_bar[rows] = (w[np.ix_(rows, pairs)][:, None, :] @ grad)[:, 0] / self.scale
            return q_bar, None, None

        return (d - self._solver_margin) / self.scale, vjp

    def rest_margin(self, q0: Array) -> float:
        return float((np.min(self.collision.distances(q0, False)[0]) - self.margin) / self.scale)

    def at_rest(self, q0: Array) -> tuple[str, int | None] | None:
        """Raises :class:`~excite.exceptions.CollisionError` naming the two bodies if q0 (n,)
        is already closer than the clearance; None otherwise (one compiled call when clear)."""
        if np.min(self.collision.pair_distances(q0[:, None]), initial=np.inf) < self.margin:
            check_start(self.collision.robot, self.collision.environment, q0)
        return None

    def minimum(self, grid: TimeGrid, x: Array, q0: Array, exact: bool = False) -> float:
        """The least margin of the clearance itself (no slack) on ``grid``: exact, or (see the
        module docstring) a lower bound of it from the samples and the rate bounds when that
        passes, and the samples' least margin when that already fails (the grid's is at most
        that): the sign is always the exact one."""
        if exact or grid.oversample == 1:
            d, _ = self.collision.distances(grid.states(x, q0)[0], False)
            return float((np.min(d) - self.margin) / self.scale)
        q, dq, _ = grid.samples.joint_states(x, q0)  # (n, N) each
        d = self.collision.pair_distances(q)  # (P, N)
        accel = grid.peak_bounds(x)[2]  # (n,) >= |ddq| at every time
        step = grid.spec.duration / grid.spec.n_samples
        least, bound, pairs, intervals = self.collision.interval_bounds(
            d, np.abs(dq), accel, step, self.margin
        )
        if least < self.margin:  # fails at the samples already (the grid's least is lower)
            return (least - self.margin) / self.scale
        if intervals.any():  # the pairs left on the dense grid's points of those intervals
            points = np.flatnonzero(intervals)[:, None] * grid.oversample + np.arange(
                grid.oversample + 1
            )
            c = grid.coefficients(x)  # (2K, n)
            q = q0 + grid.basis[0][points.ravel() % grid.t.size] @ c
            dense = self._subset(np.flatnonzero(pairs)).pair_distances(q.T)
            bound = min(bound, float(np.min(dense)))
        return (bound - self.margin) / self.scale

    def screen(self, grid: TimeGrid, xs: Array, q0: Array, stride: int) -> Array:
        """The least margin of the clearance itself (c,) at every ``stride``-th point of
        ``grid``, for solver variables xs (c, n_variables): every candidate in one pass."""
        q = grid.positions(xs, q0, stride)  # (c, n, T')
        d = self.collision.pair_distances(q.transpose(1, 0, 2).reshape(q.shape[1], -1))
        least = d.reshape(d.shape[0], len(xs), -1).min(axis=(0, 2))  # (P, c, T') -> (c,)
        return (least - self.margin) / self.scale

    def screened_scales(
        self,
        grid: TimeGrid,
        xs: Array,
        q0: Array,
        stride: int,
        slack: float,
        steps: int,
        joint_steps: int = 0,
    ) -> Array:
        """The largest s (c,) at which s x keeps the clearance + ``slack`` (margin units) at
        every ``stride``-th point of ``grid``, for solver variables xs (c, n_variables), or
        per-joint scales (c, n) with ``joint_steps`` > 0: one compiled call
        (``CollisionModel.clear_scales``). Where q0 itself keeps less than that slack, half of
        what it keeps (:data:`REST_SHARE`): the scales are then small but not all 0."""
        motion = grid.positions(xs, np.zeros(grid.n_joints), stride)
        target = self.margin + slack * self.scale
        rest = float(np.min(self.collision.pair_distances(q0[:, None]), initial=np.inf))
        if self.margin < rest < target:
            target = self.margin + REST_SHARE * (rest - self.margin)
        return self.collision.clear_scales(q0, motion, target, steps, joint_steps)

    def _subset(self, pairs: NDArray[np.intp]) -> CollisionModel:
        """The collision model of the pairs with indices ``pairs`` (kept for reuse)."""
        key = pairs.tobytes()
        found = self._subsets.get(key)
        if found is None:
            if len(self._subsets) >= SUBSETS_KEPT:
                self._subsets.clear()
            found = self._subsets[key] = self.collision.subset(pairs)
        return found
