"""Collision geometry of a serial arm: capsules fixed to its frames, and the pairs never checked.

A capsule is the set of points within ``radius`` of the segment [a, b]; a sphere is a capsule
with a == b. Its endpoints are given in the coordinates of frame ``frame``: 0 is the fixed base
frame, i = 1..n is joint frame i (see :mod:`excite.robot.model`), whose pose in the base frame
is entry i - 1 of ``excite.dynamics.kinematics.forward_kinematics(model, q)``. Units: m.

Allowed pairs are never checked for self-collision. By default (:func:`default_allowed`) they
are the bodies on the same or on adjacent frames (they meet at the joint between them), and the
pairs that stay closer than :data:`ALWAYS_NEAR` in every configuration of the joints between
them, so that no trajectory could keep them apart: :func:`always_near_pairs` finds those on a
grid over those joints' ranges (how the arm is built, e.g. the UR wrists' housings, which lie in
planes 0.0997 m apart).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite.exceptions import RobotModelError
from excite.rigid_body.spatial import rotation_about_axis

Array = NDArray[np.float64]
Pair = tuple[str, str]

DEFAULT_CLEARANCE = 0.02  # m: the default safety margin between bodies (also the environment's)
# m: a pair never farther apart than this (1.5 x the default clearance) is allowed by default:
# no motion could give it the clearance, so the bodies are structural neighbours
ALWAYS_NEAR = 1.5 * DEFAULT_CLEARANCE
DEFAULT_PAYLOAD_SIZE = 0.1  # m: diameter of the default payload sphere
PAYLOAD_BODY = "payload"
_GRID = {2: 36, 3: 16}  # grid points per joint for pairs 2 or 3 frames apart (farther: never)


def _vector(value: Any, what: str) -> Array:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise RobotModelError(f"{what} must be 3 numbers, got {value!r}") from err
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise RobotModelError(f"{what} must be 3 finite numbers, got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Capsule:
    """Points within ``radius`` (m) of the segment [a, b] (each (3,), m, in frame ``frame``
    coordinates; 0 = base, i = joint frame i). A sphere has a == b."""

    name: str
    frame: int
    a: Array
    b: Array
    radius: float

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise RobotModelError(f"a collision body needs a non-empty name, got {self.name!r}")
        frame = self.frame
        if isinstance(frame, bool) or not isinstance(frame, int | np.integer) or frame < 0:
            raise RobotModelError(
                f"body {self.name!r}: frame must be a whole number >= 0, got {frame!r}"
            )
        radius = self.radius
        if isinstance(radius, bool) or not isinstance(radius, int | float | np.floating):
            raise RobotModelError(f"body {self.name!r}: radius must be a number, got {radius!r}")
        if not (np.isfinite(radius) and radius > 0):
            raise RobotModelError(f"body {self.name!r}: radius must be > 0 m, got {radius!r}")
        object.__setattr__(self, "frame", int(frame))
        object.__setattr__(self, "radius", float(radius))
        object.__setattr__(self, "a", _vector(self.a, f"body {self.name!r}: a"))
        object.__setattr__(self, "b", _vector(self.b, f"body {self.name!r}: b"))

    def moved(self, rotation: Array, translation: Array, frame: int | None = None) -> Capsule:
        """This capsule with endpoints ``rotation @ p + translation`` (into another frame)."""
        a, b = (rotation @ p + translation for p in (self.a, self.b))
        return Capsule(self.name, self.frame if frame is None else frame, a, b, self.radius)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form; see :meth:`from_dict`."""
        return {
            "name": self.name,
            "frame": self.frame,
            "a": [float(v) for v in self.a],
            "b": [float(v) for v in self.b],
            "radius": self.radius,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Capsule:
        """The capsule :meth:`to_dict` wrote; RobotModelError if an entry is missing or bad."""
        try:
            return cls(data["name"], data["frame"], data["a"], data["b"], data["radius"])
        except (KeyError, TypeError) as err:
            raise RobotModelError(f"a stored collision body is incomplete: {err!r}") from err


def _pair(a: str, b: str) -> Pair:
    return (a, b) if a <= b else (b, a)


@dataclass(frozen=True, eq=False)
class CollisionGeometry:
    """The collision bodies of an arm and the unordered pairs of body names never checked for
    self-collision (``allowed``, stored as sorted name tuples)."""

    capsules: tuple[Capsule, ...] = ()
    allowed: frozenset[Pair] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        capsules = tuple(self.capsules)
        for capsule in capsules:
            if not isinstance(capsule, Capsule):
                raise RobotModelError(f"collision bodies must be Capsules, got {capsule!r}")
        names = [c.name for c in capsules]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise RobotModelError(f"collision body names must be unique; repeated: {twice}")
        pairs = set()
        for entry in self.allowed:
            if isinstance(entry, str) or len(entry) != 2 or entry[0] == entry[1]:
                raise RobotModelError(f"an allowed pair names two bodies, got {entry!r}")
            unknown = [n for n in entry if n not in names]
            if unknown:
                raise RobotModelError(f"allowed pair {tuple(entry)} names unknown bodies {unknown}")
            pairs.add(_pair(*entry))
        object.__setattr__(self, "capsules", capsules)
        object.__setattr__(self, "allowed", frozenset(pairs))

    @property
    def names(self) -> tuple[str, ...]:
        """The body names, in order."""
        return tuple(c.name for c in self.capsules)

    def allows(self, a: str, b: str) -> bool:
        """True if the pair (a, b) is never checked for self-collision."""
        return _pair(a, b) in self.allowed

    def check_frames(self, n_joints: int) -> None:
        """RobotModelError if a body sits on a frame the arm does not have (0..n_joints)."""
        for c in self.capsules:
            if c.frame > n_joints:
                raise RobotModelError(
                    f"body {c.name!r} is on frame {c.frame}, but the arm has frames 0..{n_joints}"
                )

    def with_capsule(self, capsule: Capsule, allowed: Iterable[Pair] = ()) -> CollisionGeometry:
        """This geometry with ``capsule`` added (replacing a body of the same name and its
        allowed pairs) and the pairs ``allowed`` added."""
        rest = self.without(capsule.name)
        return CollisionGeometry(
            (*rest.capsules, capsule), rest.allowed | {_pair(*p) for p in allowed}
        )

    def without(self, name: str) -> CollisionGeometry:
        """This geometry without the body ``name`` (if it has one) and its allowed pairs."""
        return CollisionGeometry(
            tuple(c for c in self.capsules if c.name != name),
            frozenset(p for p in self.allowed if name not in p),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form; see :meth:`from_dict`."""
        return {
            "capsules": [c.to_dict() for c in self.capsules],
            "allowed": [list(p) for p in sorted(self.allowed)],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CollisionGeometry:
        """The geometry :meth:`to_dict` wrote; RobotModelError if it is incomplete or bad."""
        try:
            capsules = tuple(Capsule.from_dict(c) for c in data["capsules"])
            allowed = frozenset(tuple(str(n) for n in p) for p in data["allowed"])
        except (KeyError, TypeError, AttributeError) as err:
            raise RobotModelError(f"stored collision geometry is incomplete: {err!r}") from err
        return cls(capsules, allowed)  # type: ignore[arg-type]  # pair lengths checked there


def rotation_from_rpy(rpy: ArrayLike) -> Array:
    """Rotation (3, 3) from roll, pitch, yaw (rad) in the URDF convention: Rz(y) Ry(p) Rx(r)."""
    r, p, y = np.asarray(rpy, dtype=float)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def bounding_capsule(points: ArrayLike, name: str, frame: int) -> Capsule:
    """A capsule that contains every point of ``points`` (m, shape (N, 3)), hence their convex
    hull: for each principal axis of the points, the axis line through the centre of their
    extent across it, the smallest radius and then the shortest segment on that line that hold
    them all; of the three, the capsule of least volume. The radius is finally the largest
    distance of a point to the segment (plus 1 nm), so containment is exact."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise RobotModelError(f"body {name!r}: need finite points (N, 3) to bound, got {pts.shape}")
    centred = pts - pts.mean(axis=0)
    axes = np.linalg.eigh(centred.T @ centred)[1].T[::-1]  # principal axes, largest first
    best: tuple[float, Array, Array, float] | None = None
    for k in range(3):
        u, v, w = axes[k], axes[(k + 1) % 3], axes[(k + 2) % 3]
        across = np.stack([centred @ v, centred @ w], axis=1)
        mid = 0.5 * (across.max(axis=0) + across.min(axis=0))
        rho = np.linalg.norm(across - mid, axis=1)
        radius = float(rho.max())
        t = centred @ u
        slack = np.sqrt(np.maximum(radius**2 - rho**2, 0.0))
        lo, hi = float(np.min(t + slack)), float(np.max(t - slack))
        if lo > hi:  # every point within radius of one point of the axis
            lo = hi = 0.5 * (lo + hi)
        base = pts.mean(axis=0) + mid[0] * v + mid[1] * w
        a, b = base + lo * u, base + hi * u
        radius = float(point_segment_distance(pts, a, b).max()) + 1e-9
        volume = np.pi * radius**2 * (hi - lo) + 4.0 / 3.0 * np.pi * radius**3
        if best is None or volume < best[0]:
            best = (volume, a, b, radius)
    _, a, b, radius = best  # type: ignore[misc]  # set in the first pass
    return Capsule(name, frame, a, b, radius)


def point_segment_distance(points: Array, a: Array, b: Array) -> Array:
    """Distances (N,) of points (N, 3) to the segment [a, b] (each (3,)), m."""
    d = b - a
    length2 = float(d @ d)
    t = np.zeros(len(points)) if length2 == 0 else np.clip((points - a) @ d / length2, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


def segment_distance(p1: Array, q1: Array, p2: Array, q2: Array) -> Array:
    """Distance between segments [p1, q1] and [p2, q2] (each (..., 3)), m, shape (...): the
    closest points of Ericson, Real-Time Collision Detection (2005), Sec. 5.1.9, vectorised."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = np.sum(d1 * d1, -1), np.sum(d2 * d2, -1)
    b, c, f = np.sum(d1 * d2, -1), np.sum(d1 * r, -1), np.sum(d2 * r, -1)
    long_a, long_e = a > 1e-18, e > 1e-18
    safe_a, safe_e = np.where(long_a, a, 1.0), np.where(long_e, e, 1.0)
    denom = a * e - b * b
    skew = denom > 1e-12 * a * e  # not parallel
    s = np.where(skew, np.clip((b * f - c * e) / np.where(skew, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / safe_e
    s = np.where(t < 0, -c / safe_a, np.where(t > 1, (b - c) / safe_a, s))
    s, t = np.clip(s, 0.0, 1.0), np.clip(t, 0.0, 1.0)
    both = long_a & long_e
    s = np.where(both, s, np.where(long_a, np.clip(-c / safe_a, 0.0, 1.0), 0.0))
    t = np.where(both, t, np.where(long_e, np.clip(f / safe_e, 0.0, 1.0), 0.0))
    gap = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.linalg.norm(gap, axis=-1)


def adjacent_pairs(capsules: Iterable[Capsule]) -> set[Pair]:
    """Pairs of bodies on the same frame or on adjacent frames (|i - j| <= 1)."""
    return {
        _pair(c.name, d.name)
        for c, d in itertools.combinations(tuple(capsules), 2)
        if abs(c.frame - d.frame) <= 1
    }


def _relative_poses(
    placements: Array, axes: Array, prismatic: NDArray[np.bool_], grids: list[Array], first: int
) -> tuple[Array, Array]:
    """Rotations (G, 3, 3) and origins (G, 3) of frame first + len(grids) in frame ``first``,
    for every combination of the joint values on the grids of joints first+1, ..."""
    values = np.array(list(itertools.product(*grids)))  # (G, k)
    rot = np.broadcast_to(np.eye(3), (len(values), 3, 3))
    pos = np.zeros((len(values), 3))
    for step in range(len(grids)):
        joint = first + step  # 0-based index of joint first + step + 1
        q = values[:, step]
        place_r, place_p = placements[joint, :3, :3], placements[joint, :3, 3]
        pos = pos + rot @ place_p
        rot = rot @ place_r
        if prismatic[joint]:
            pos = pos + np.einsum("gij,j->gi", rot, axes[joint]) * q[:, None]
        else:
            rot = rot @ rotation_about_axis(axes[joint], q)
    return rot, pos


def _joint_grid(low: float, high: float, prismatic: bool, count: int) -> Array:
    if prismatic:
        low, high = max(low, -0.5), min(high, 0.5)
    elif high - low >= 2 * np.pi:
        return np.linspace(-np.pi, np.pi, count, endpoint=False)
    return np.linspace(low, high, count)


def always_near_pairs(
    capsules: Iterable[Capsule],
    placements: Array,
    axes: Array,
    prismatic: NDArray[np.bool_],
    q_min: Array,
    q_max: Array,
    threshold: float = ALWAYS_NEAR,
    only: str | None = None,
) -> set[Pair]:
    """Pairs of bodies 2 or 3 frames apart whose signed distance stays below ``threshold`` (m)
    on a grid over the ranges of the joints between them (revolute joints without limits: a
    full turn; prismatic: at most +-0.5 m), i.e. that no motion separates. ``only``: just the
    pairs with that body. The arm's arrays are those of :class:`~excite.robot.RobotModel`."""
    candidates = [
        (c, d) if c.frame < d.frame else (d, c)
        for c, d in itertools.combinations(tuple(capsules), 2)
        if abs(c.frame - d.frame) in _GRID and (only is None or only in (c.name, d.name))
    ]
    poses: dict[tuple[int, int, int], tuple[Array, Array]] = {}
    for coarse in (True, False):  # a coarse grid rules most pairs out at once
        near = []
        for low, high in candidates:
            count = 5 if coarse else _GRID[high.frame - low.frame]
            key = (low.frame, high.frame, count)
            if key not in poses:
                grids = [
                    _joint_grid(q_min[j], q_max[j], bool(prismatic[j]), count)
                    for j in range(low.frame, high.frame)
                ]
                poses[key] = _relative_poses(placements, axes, prismatic, grids, low.frame)
            rot, pos = poses[key]
            a2, b2 = (rot @ p + pos for p in (high.a, high.b))
            gap = segment_distance(low.a, low.b, a2, b2) - low.radius - high.radius
            if float(gap.max()) < threshold:
                near.append((low, high))
        candidates = near
    return {_pair(low.name, high.name) for low, high in candidates}


def default_allowed(
    capsules: Iterable[Capsule],
    placements: Array,
    axes: Array,
    prismatic: NDArray[np.bool_],
    q_min: Array,
    q_max: Array,
    only: str | None = None,
) -> set[Pair]:
    """The default allowed pairs: same or adjacent frames, and :func:`always_near_pairs`
    (``only``: just the pairs with that body)."""
    bodies = tuple(capsules)
    adjacent = {p for p in adjacent_pairs(bodies) if only is None or only in p}
    return adjacent | always_near_pairs(
        bodies, placements, axes, prismatic, q_min, q_max, only=only
    )


def payload_body(frame: int, size: float = DEFAULT_PAYLOAD_SIZE) -> Capsule:
    """The tool/payload body: a sphere of diameter ``size`` (m) centred on frame ``frame``'s
    origin (the payload frame)."""
    if isinstance(size, bool) or not isinstance(size, int | float | np.floating) or not size > 0:
        raise RobotModelError(f"payload size must be a diameter > 0 m, got {size!r}")
    return Capsule(PAYLOAD_BODY, frame, np.zeros(3), np.zeros(3), 0.5 * float(size))
