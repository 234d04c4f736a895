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

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._jit import ensure_warm, kernel_array
from excite._validation import as_batch
from excite.collision.environment import FLOOR, Environment
from excite.exceptions import CollisionError, InvalidValueError
from excite.robot.geometry import ALWAYS_NEAR, PAYLOAD_BODY, always_near_pairs
from excite.robot.model import RobotModel, check_q0

Array = NDArray[np.float64]
_SELF, _FLOOR, _BOX = 0, 1, 2  # pair kinds, as in _kernels
NEVER_CLEAR_SAMPLES = 2000  # random configurations that look for a pair's room
CONSTANT_DISTANCE = 1e-6  # m: a pair whose distance varies less over them keeps it always
SCALE_GUARD = 0.25  # clear_scales' secant steps land at least this fraction of the bracket inside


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
    a robot body, 'floor' or a box name. never_clear: the pairs left unchecked because no
    configuration brings them the clearance apart (a warning names them); pairs at a constant
    distance above it are left out too, silently."""

    robot: RobotModel
    environment: Environment
    pairs: tuple[tuple[str, str], ...]
    _arrays: tuple[Any, ...] = field(repr=False)
    never_clear: tuple[tuple[str, str], ...] = ()

    @property
    def clearance(self) -> float:
        """The margin (m) every distance must keep: the environment's clearance."""
        return self.environment.clearance

    def _run(self, q: ArrayLike, grad: bool, points: bool) -> tuple[Array, Array, Array, tuple]:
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

    def pair_distances(self, joints: Array) -> Array:
        """Signed distances (P, T), m, pair-major, for finite configurations joints (n, T),
        rad or m, joint-major (no checks: the caller's own arrays; see :meth:`distances`)."""
        from excite.collision._kernels import distance_values_kernel

        ensure_warm("excite.collision.distance", distance_values_kernel)
        out = np.empty((len(self.pairs), joints.shape[1]))
        distance_values_kernel(*self._arrays[:4], kernel_array(joints), *self._arrays[4:], out)
        return out

    def interval_bounds(
        self, dist: Array, speed: Array, accel: Array, step: float, margin: float
    ) -> tuple[float, float, NDArray[np.bool_], NDArray[np.bool_]]:
        """For distances dist (P, N), m, at N configurations of a periodic motion h = ``step``
        seconds apart, with joint speeds |dq| (n, N) there and bounds accel (n,) of |ddq|: the
        least of dist, the least lower bound between the configurations (from
        :attr:`rate_bounds`) at or above ``margin``, and the pairs (P,) and intervals (N,) where
        the bound falls below it, to be evaluated densely (``_kernels.interval_bounds_kernel``)."""
        from excite.collision._kernels import interval_bounds_kernel

        ensure_warm("excite.collision.distance", interval_bounds_kernel)
        pairs = np.empty(dist.shape[0], dtype=np.bool_)
        intervals = np.empty(dist.shape[1], dtype=np.bool_)
        least, bound = interval_bounds_kernel(
            kernel_array(dist), kernel_array(speed), kernel_array(accel), float(step),
            self.rate_bounds, float(margin), pairs, intervals,
        )  # fmt: skip
        return least, bound, pairs, intervals

    def clear_scales(
        self, q0: Array, motion: Array, target: float, steps: int, joint_steps: int = 0
    ) -> Array:
        """For the motions q0 (n,) + s motion[c] (motion (C, n, T), rad or m): the largest s
        (C,) in [0, 1] that keeps every distance >= target (m) at all T configurations, within
        a few per cent after 6 ``steps`` of a safeguarded regula falsi (Illinois), all
        candidates in one compiled call; 0 for all if q0 itself does not keep it. With
        ``joint_steps`` > 0, per-joint scales (C, n) instead: from that one, each joint's raised
        in turn (the first joint first, by that many steps) while the others are held."""
        from excite.collision._kernels import clear_scales_kernel

        ensure_warm("excite.collision.distance", clear_scales_kernel)
        a = self._arrays
        scales = clear_scales_kernel(
            *a,
            kernel_array(q0),
            kernel_array(motion),
            self._moves,
            float(target),
            int(steps),
            int(joint_steps),
            SCALE_GUARD,
        )
        return scales if joint_steps > 0 else scales[:, 0]  # type: ignore[no-any-return]

    def subset(self, pairs: ArrayLike) -> CollisionModel:
        """The same checks for the pairs with indices ``pairs`` only, in that order."""
        index = np.asarray(pairs, dtype=np.int64).reshape(-1)
        a = self._arrays
        chosen = tuple(kernel_array(a[k][index]) for k in (8, 9, 10))  # kind, first, second
        names = tuple(self.pairs[int(i)] for i in index)
        return CollisionModel(
            self.robot, self.environment, names, (*a[:8], *chosen, *a[11:]), self.never_clear
        )

    @cached_property
    def _moves(self) -> NDArray[np.bool_]:
        """(P, n): whether joint i moves pair p's bodies relative to each other (its rate
        bound is not 0), as clear_scales_kernel takes it."""
        return kernel_array(self.rate_bounds > 0.0, dtype=np.bool_)

    @cached_property
    def rate_bounds(self) -> Array:
        """(P, n): |d/dt d_p| <= rate_bounds @ |dq| for every pair p at every configuration, in
        m per rad (m per m for a prismatic joint). A joint changes a pair's distance only by
        moving one body relative to the other: for a self pair, the joints between their frames
        (moving the farther body), for the floor or a box, every joint before the body's frame.
        A revolute joint i moves a point at most |dq_i| times its distance from the joint, which
        is at most the joint offsets after it plus the body's farthest point and radius."""
        a = self._arrays
        n = self.robot.n_joints
        frame, cap_a, cap_b, radius, kind, first, second = a[4:11]
        offsets = np.linalg.norm(a[1], axis=1)  # (n,): joint i + 1's origin from joint i's
        extent = np.maximum(np.linalg.norm(cap_a, axis=1), np.linalg.norm(cap_b, axis=1))
        extent = extent + radius
        out = np.zeros((len(kind), n))
        for p in range(len(kind)):
            body, base = int(first[p]), 0
            if kind[p] == _SELF:
                body, near = int(first[p]), int(second[p])
                if frame[near] > frame[body]:
                    body, near = near, body
                base = int(frame[near])
            f = int(frame[body])
            for i in range(base, f):  # joint i lies between frames i and i + 1
                reach = float(np.sum(offsets[i + 1 : f])) + float(extent[body])
                out[p, i] = 1.0 if self.robot.prismatic[i] else reach
        return out

    def distances(self, q: ArrayLike, gradient: bool = True) -> tuple[Array, Array | None]:
        """Signed distances d (..., P), m, of every pair for configurations q (..., n), rad or
        m, and (if ``gradient``) d(d)/dq (..., P, n), m/rad; else None."""
        n_pairs, n = len(self.pairs), self.robot.n_joints
        if not gradient:  # the distances alone: the samples-innermost kernel
            arr = as_batch(q, "q", n)
            dist = self.pair_distances(arr.reshape(-1, n).T).T
            return dist.reshape(*arr.shape[:-1], n_pairs), None
        dist, g, _, batch = self._run(q, True, False)
        return dist.reshape(*batch, n_pairs), g.reshape(*batch, n_pairs, n)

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
    """(kind, first, second, name, name) of every checked pair, in order: self, floor, boxes.
    A clearance above the geometry's ALWAYS_NEAR also allows the pairs no motion brings that
    far apart (they could never keep it)."""
    geometry = robot.collision
    if geometry is None:
        return []
    caps = geometry.capsules
    never_apart: set[tuple[str, str]] = set()
    if environment.clearance > ALWAYS_NEAR:
        arrays = (robot.placements, robot.axes, robot.prismatic, robot.q_min, robot.q_max)
        never_apart = always_near_pairs(caps, *arrays, threshold=environment.clearance)
    out = [
        (_SELF, i, j, a.name, b.name)
        for i, a in enumerate(caps)
        for j, b in enumerate(caps)
        if i < j
        and not geometry.allows(a.name, b.name)
        and tuple(sorted((a.name, b.name))) not in never_apart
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
    full = CollisionModel(robot, env, tuple((p[3], p[4]) for p in pairs), arrays)
    never, steady = _unchecked(full)
    if not (never | steady).any():
        return full
    unkept = tuple(pair for pair, skip in zip(full.pairs, never, strict=True) if skip)
    if unkept:
        names = pair_names(unkept)
        warnings.warn(
            f"robot {robot.name!r}: not checked, as no motion in the joint ranges brings them "
            f"{1e3 * env.clearance:.0f} mm apart (their collision bodies): {names}",
            stacklevel=2,
        )
    return replace(full.subset(np.flatnonzero(~(never | steady))), never_clear=unkept)


def pair_names(pairs: Sequence[tuple[str, str]]) -> str:
    """Pairs of body names (as ``CollisionModel.pairs``) for a message: "upper_arm and the
    floor, shoulder and 'crate'"."""
    return ", ".join(f"{a} and {'the floor' if b == FLOOR else repr(b)}" for a, b in pairs)


def _unchecked(
    model: CollisionModel, samples: int = NEVER_CLEAR_SAMPLES
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which pairs (P,) to leave unchecked, from their distances at ``samples`` random
    configurations in the joint ranges (+-pi where a joint has none): never the clearance apart
    (a floor or box pair next to the mount, e.g. an upper arm beside the base, or a pair at a
    constant distance below it), and the pairs at a constant distance above it (no motion
    changes them, and they would be every report's least distance). Raises InvalidValueError
    for a floor or box inside a body in every configuration (an environment placed through the
    arm), and for a box never the clearance apart from a body and inside it in some (beside the
    mount, in the way of a body turning about the first joint): leaving either pair unchecked
    would let a motion drive the body into it without a word."""
    robot, none = model.robot, np.zeros(len(model.pairs), dtype=bool)
    if not model.pairs:
        return none, none
    low = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    high = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    q = np.random.default_rng(0).uniform(low, high, (samples, robot.n_joints))
    d, _ = model.distances(q, False)
    nearest, farthest = d.min(axis=0), d.max(axis=0)
    boxes = {x.name for x in model.environment.boxes}
    env_pair = np.array([b == FLOOR or b in boxes for _, b in model.pairs], dtype=bool)
    inside = env_pair & (farthest < 0.0)
    if inside.any():
        i = int(np.argmax(inside))
        body, obstacle = model.pairs[i]
        what = "the floor" if obstacle == FLOOR else f"box {obstacle!r}"
        cure = (
            "the payload sphere at the flange is too large for this arm: give a smaller "
            "--payload-size (payload_size=, m; 0: none), or check the floor height and box poses"
            if body == PAYLOAD_BODY
            else "the environment is placed through the arm; check its floor height and box "
            "poses (base frame, m)"
        )
        raise InvalidValueError(
            f"{what} cuts through {body!r} in every configuration of the joint ranges (at best "
            f"{-1e3 * farthest[i]:.0f} mm inside): {cure}"
        )
    constant = farthest - nearest <= CONSTANT_DISTANCE
    never = (env_pair | constant) & (farthest < model.clearance)
    # a box so near a body that, unchecked, the body could be driven into it (the floor under
    # the mount is left unchecked by design: the bodies beyond reach it first)
    box_pair = np.array([b in boxes for _, b in model.pairs], dtype=bool)
    touching = never & box_pair & (nearest < 0.0)
    if touching.any():
        i = int(np.argmax(touching))
        body, obstacle = model.pairs[i]
        raise InvalidValueError(
            f"box {obstacle!r} is within the {1e3 * model.clearance:.0f} mm clearance of {body!r} in every "
            f"configuration of the joint ranges and cuts into it in some (up to "
            f"{-1e3 * nearest[i]:.0f} mm): it can be neither kept clear nor left unchecked; move "
            "it away from the arm (base frame, m) or give a smaller --clearance"
        )
    return never, constant & ~never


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
        f"{1e3 * model.clearance:.0f} mm (--clearance); start elsewhere",
        bodies=(a, b),
        distance=found.distance,
        clearance=model.clearance,
    )


def warm() -> None:
    """Load (or compile) the distance kernels' signatures, in a fixed order."""
    from excite.collision._kernels import distance_kernel, distance_values_kernel
    from excite.collision.environment import Box
    from excite.robot.builtin import ur5e

    model = collision_model(ur5e(), Environment(boxes=(Box((0.1, 0.1, 0.1), (0.5, 0.0, 0.0)),)))
    q = np.zeros((2, 6))
    n_pairs = len(model.pairs)
    dist, grad = np.empty((2, n_pairs)), np.empty((2, n_pairs, 6))
    points = np.empty((2, n_pairs, 2, 3))
    distance_kernel(*model._arrays[:4], q, *model._arrays[4:], True, True, dist, grad, points)
    distance_values_kernel(*model._arrays[:4], q.T.copy(), *model._arrays[4:], dist.T.copy())
    model.interval_bounds(dist.T.copy(), q.T.copy(), np.zeros(6), 0.04, 0.02)
    model.clear_scales(np.zeros(6), np.ones((2, 6, 3)), 0.02, 2, 1)
