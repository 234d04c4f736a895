"""Signed distances between an arm's collision bodies and from them to its environment, with
their exact gradients, over a time grid of configurations.

:func:`collision_model` builds, once per robot and environment, the list of checked pairs: every
pair of bodies the robot's geometry does not allow, and every moving body against the floor and
each box (bodies on the base frame are mounted there and never checked against the environment,
nor against the floor the bodies of frame 1 when joint 1 cannot change their height). Its
:meth:`CollisionModel.distances` evaluates them all for q (T, n) in one compiled pass (see
``_kernels``): d (T, P), negative for penetration, and d(d)/dq (T, P, n). A trajectory is safe
where every d stays >= the environment's clearance.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._jit import kernel_array
from excite._validation import as_batch
from excite.collision.environment import FLOOR, Environment
from excite.exceptions import CollisionError
from excite.robot.model import RobotModel, check_q0

Array = NDArray[np.float64]
_SELF, _FLOOR, _BOX = 0, 1, 2  # pair kinds, as in _kernels


@dataclass(frozen=True, eq=False)
class Clearance:
    """The least signed distance over the samples and pairs of a check: ``distance`` (m,
    negative = penetration), the ``sample`` index where it occurs, the ``pair`` of body names
    and the witness ``points`` (2, 3) on them (m, base frame). With no pairs to check:
    distance inf, sample 0, pair and points None."""

    distance: float
    sample: int
    pair: tuple[str, str] | None
    points: Array | None


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """The pairs checked for ``robot`` in ``environment`` (build it with
    :func:`collision_model`). ``pairs``: (P,) pairs of body names, the robot's body first, then
    a robot body, 'floor' or a box name."""

    robot: RobotModel
    environment: Environment
    pairs: tuple[tuple[str, str], ...]
    _arrays: tuple[Any, ...] = field(repr=False)

    @property
    def clearance(self) -> float:
        """The margin (m) every distance must keep: the environment's clearance."""
        return self.environment.clearance

    def _run(self, q: ArrayLike, grad: bool, points: bool) -> tuple[Array, Array, Array, tuple]:
        from excite._jit import ensure_warm
        from excite.collision._kernels import distance_kernel

        ensure_warm("excite.collision.distance", distance_kernel)
        n, n_pairs = self.robot.n_joints, len(self.pairs)
        arr = as_batch(q, "q", n)
        batch = arr.shape[:-1]
        flat = kernel_array(arr.reshape(-1, n))
        count = len(flat)
        dist = np.empty((count, n_pairs))
        g = np.empty((count, n_pairs, n) if grad else (1, 1, n))
        w = np.empty((count, n_pairs, 2, 3) if points else (1, 1, 2, 3))
        distance_kernel(*self._arrays[:4], flat, *self._arrays[4:], grad, points, dist, g, w)
        return dist, g, w, batch

    def distances(self, q: ArrayLike, gradient: bool = True) -> tuple[Array, Array | None]:
        """Signed distances d (..., P), m, of every pair for configurations q (..., n), rad or
        m, and (if ``gradient``) d(d)/dq (..., P, n), m/rad; else None."""
        dist, g, _, batch = self._run(q, gradient, False)
        n_pairs, n = len(self.pairs), self.robot.n_joints
        grad = g.reshape(*batch, n_pairs, n) if gradient else None
        return dist.reshape(*batch, n_pairs), grad

    def witness_points(self, q: ArrayLike) -> tuple[Array, Array]:
        """Signed distances d (..., P), m, and the witness points (..., P, 2, 3), m, base frame:
        on the pair's first body and on its second; their difference is d times the unit
        normal from the second body to the first."""
        dist, _, w, batch = self._run(q, False, True)
        n_pairs = len(self.pairs)
        return dist.reshape(*batch, n_pairs), w.reshape(*batch, n_pairs, 2, 3)

    def min_clearance(self, q: ArrayLike) -> Clearance:
        """The least signed distance over the samples of q (T, n) or (n,) and all pairs."""
        arr = as_batch(q, "q", self.robot.n_joints).reshape(-1, self.robot.n_joints)
        if not self.pairs or len(arr) == 0:
            return Clearance(float("inf"), 0, None, None)
        dist, _ = self.distances(arr, gradient=False)
        sample, pair = np.unravel_index(int(np.argmin(dist)), dist.shape)
        _, points = self.witness_points(arr[sample])
        return Clearance(
            float(dist[sample, pair]), int(sample), self.pairs[pair], points[pair].copy()
        )


def _floor_invariant(robot: RobotModel) -> bool:
    """True if joint 1 never changes the height of what it carries (revolute about a vertical
    axis, or prismatic along a horizontal one)."""
    axis = robot.placements[0, :3, :3] @ robot.axes[0]
    if robot.prismatic[0]:
        return bool(abs(axis[2]) < 1e-12)
    return bool(abs(abs(axis[2]) - 1.0) < 1e-12)


def _pair_list(robot: RobotModel, environment: Environment) -> list[tuple[int, int, int, str, str]]:
    """(kind, first, second, name, name) of every checked pair, in order: self, floor, boxes."""
    geometry = robot.collision
    if geometry is None:
        return []
    caps = geometry.capsules
    out = [
        (_SELF, i, j, a.name, b.name)
        for i, a in enumerate(caps)
        for j, b in enumerate(caps)
        if i < j and not geometry.allows(a.name, b.name)
    ]
    if environment.floor_z is not None:
        skip_first = _floor_invariant(robot)
        out += [
            (_FLOOR, i, 0, c.name, FLOOR)
            for i, c in enumerate(caps)
            if c.frame >= 1 and not (c.frame == 1 and skip_first)
        ]
    out += [
        (_BOX, i, k, c.name, box.name)
        for k, box in enumerate(environment.boxes)
        for i, c in enumerate(caps)
        if c.frame >= 1
    ]
    return out


@lru_cache(maxsize=32)  # robots are frozen and hashed by identity, environments by value
def collision_model(robot: RobotModel, environment: Environment | None = None) -> CollisionModel:
    """The pairs to check for ``robot`` (its collision geometry; none if it has none) in
    ``environment`` (default: the floor z = 0 and the default clearance), ready to evaluate."""
    from excite.dynamics.regressor import kernel_arrays

    env = Environment() if environment is None else environment
    if not isinstance(robot, RobotModel):
        raise TypeError(f"robot must be a RobotModel, got {type(robot).__name__}")
    if not isinstance(env, Environment):
        raise TypeError(f"environment must be an Environment, got {type(env).__name__}")
    caps = robot.collision.capsules if robot.collision is not None else ()
    pairs = _pair_list(robot, env)
    index = np.array([p[:3] for p in pairs], dtype=np.int64).reshape(-1, 3)
    boxes = env.boxes
    arrays = (
        *kernel_arrays(robot)[:4],
        np.array([c.frame for c in caps], dtype=np.int64),
        np.array([c.a for c in caps], dtype=float).reshape(-1, 3),
        np.array([c.b for c in caps], dtype=float).reshape(-1, 3),
        np.array([c.radius for c in caps], dtype=float),
        kernel_array(index[:, 0]),
        kernel_array(index[:, 1]),
        kernel_array(index[:, 2]),
        0.0 if env.floor_z is None else float(env.floor_z),
        np.array([b.rotation for b in boxes], dtype=float).reshape(-1, 3, 3),
        np.array([b.position for b in boxes], dtype=float).reshape(-1, 3),
        0.5 * np.array([b.size for b in boxes], dtype=float).reshape(-1, 3),
    )
    return CollisionModel(robot, env, tuple((p[3], p[4]) for p in pairs), arrays)


def min_clearance(robot: RobotModel, environment: Environment | None, q: ArrayLike) -> Clearance:
    """The least signed distance (m) over the samples of q (T, n) or (n,), rad or m, and every
    checked pair of ``robot`` in ``environment`` (None: the default), with the sample, the pair
    and the witness points (for printing and for a 3-D view)."""
    return collision_model(robot, environment).min_clearance(q)


def check_start(robot: RobotModel, environment: Environment | None, q0: ArrayLike) -> Clearance:
    """The clearance of start configuration q0 (n,), rad or m, or a :class:`CollisionError`
    naming the two bodies if they are closer than the environment's clearance (or penetrate).
    q0 itself is checked first (:func:`~excite.robot.check_q0`)."""
    q = check_q0(robot, q0)
    model = collision_model(robot, environment)
    found = model.min_clearance(q)
    if found.pair is None or found.distance >= model.clearance:
        return found
    a, b = found.pair
    mm = 1e3 * found.distance
    how = f"penetrate by {-mm:.1f} mm" if mm < 0 else f"are {mm:.1f} mm apart"
    raise CollisionError(
        f"q0 is in collision: {a!r} and {b!r} {how}, closer than the clearance "
        f"{1e3 * model.clearance:.0f} mm",
        bodies=(a, b),
        distance=found.distance,
        clearance=model.clearance,
    )


def warm() -> None:
    """Load (or compile) the distance kernel's signature, in a fixed order."""
    from excite.collision._kernels import distance_kernel
    from excite.collision.environment import Box
    from excite.robot.builtin import ur5e

    model = collision_model(ur5e(), Environment(boxes=(Box((0.1, 0.1, 0.1), (0.5, 0.0, 0.0)),)))
    q = np.zeros((2, 6))
    n_pairs = len(model.pairs)
    dist, grad = np.empty((2, n_pairs)), np.empty((2, n_pairs, 6))
    points = np.empty((2, n_pairs, 2, 3))
    distance_kernel(*model._arrays[:4], q, *model._arrays[4:], True, True, dist, grad, points)
