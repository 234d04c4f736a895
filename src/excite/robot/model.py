"""The frozen description of a serial arm that every other layer reads.

Frames follow the paper (Sec. III.A): frame i sits on joint i's axis and moves with link i;
frame 0 is the fixed base. Joint i's transform is ``T_{i-1,i}(q_i) = placement_i @ motion(axis_i,
q_i)``, a rotation about (revolute) or translation along (prismatic) ``axis_i`` given in frame i,
the URDF convention. The payload lives in frame n, the last joint frame.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite.exceptions import RobotModelError, StartConfigurationError
from excite.robot.geometry import (
    DEFAULT_PAYLOAD_SIZE,
    PAYLOAD_BODY,
    CollisionGeometry,
    default_allowed,
    payload_body,
)

if TYPE_CHECKING:
    from excite.rigid_body.inertia import InertialParameters

Array = NDArray[np.float64]


def _frozen(value: ArrayLike, shape: tuple[int, ...], name: str, dtype: type = float) -> NDArray:
    arr: NDArray[Any] = np.array(value, dtype=dtype)
    if arr.shape != shape:
        raise RobotModelError(f"{name} must have shape {shape}, got {arr.shape}")
    if dtype is float and np.any(np.isnan(arr)):
        raise RobotModelError(f"{name} contains NaN")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A serial manipulator with n joints (SI units: m, kg, kg m^2, rad).

    Attributes:
        name: robot name.
        joint_names: n names.
        placements: (n, 4, 4) fixed transform from frame i-1 to joint frame i at q_i = 0.
        axes: (n, 3) unit joint axes in frame i.
        prismatic: (n,) bool, True for prismatic joints.
        link_phi: (n, 10) link inertial parameters phi_i in the paper's order (eq. 2).
        q_min, q_max: (n,) position limits, rad or m (+-inf if none).
        dq_max, ddq_max, tau_max: (n,) velocity, acceleration, torque limits (inf if unknown).
        gravity: (3,) gravitational acceleration in the base frame, m/s^2.
        rated_payload: rated payload mass, kg (nan if unknown).
        payload_frame: name of frame n, in which the payload is identified (the tip link).
        source: how the model was made (JSON-able; e.g. the URDF path and options), kept for
            the record: it does not change the content hash.
        collision: the collision bodies (capsules on frames 0..n) and the pairs never checked,
            or None if unknown; not part of the content hash (it does not change the dynamics).
    """

    name: str
    joint_names: tuple[str, ...]
    placements: Array
    axes: Array
    prismatic: NDArray[np.bool_]
    link_phi: Array
    q_min: Array
    q_max: Array
    dq_max: Array
    ddq_max: Array
    tau_max: Array
    gravity: Array = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    rated_payload: float = float("nan")
    payload_frame: str = "last joint frame"
    source: dict[str, Any] = field(default_factory=dict)
    collision: CollisionGeometry | None = None

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        if n == 0:
            raise RobotModelError(f"robot {self.name!r} has no moving joints")
        set_ = object.__setattr__
        set_(self, "joint_names", tuple(str(j) for j in self.joint_names))
        set_(self, "placements", _frozen(self.placements, (n, 4, 4), "placements"))
        set_(self, "prismatic", _frozen(self.prismatic, (n,), "prismatic", bool))
        for name in ("q_min", "q_max", "dq_max", "ddq_max", "tau_max"):
            values = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if values.ndim != 1 or values.size not in (1, n):
                raise RobotModelError(
                    f"{name} needs one value or one per joint ({n} for robot {self.name!r}), "
                    f"got {values.size}"
                )
            set_(self, name, _frozen(np.broadcast_to(values, (n,)), (n,), name))
        set_(self, "gravity", _frozen(self.gravity, (3,), "gravity"))
        axes = np.array(self.axes, dtype=float)
        if axes.shape != (n, 3):
            raise RobotModelError(f"axes must have shape ({n}, 3), got {axes.shape}")
        norms = np.linalg.norm(axes, axis=1)
        if np.any(~np.isfinite(norms)) or np.any(norms < 1e-12):
            bad = self.joint_names[int(np.argmin(np.nan_to_num(norms)))]
            raise RobotModelError(f"joint {bad!r} has a zero-length axis")
        set_(self, "axes", _frozen(axes / norms[:, None], (n, 3), "axes"))
        set_(self, "link_phi", _frozen(self.link_phi, (n, 10), "link_phi"))
        rot = self.placements[:, :3, :3]
        if not np.allclose(rot @ np.swapaxes(rot, 1, 2), np.eye(3), atol=1e-6):
            raise RobotModelError("placements must hold proper rotations")
        for i, phi in enumerate(self.link_phi):
            _check_link(self.joint_names[i], phi)
        if np.any(self.q_min > self.q_max):
            bad = self.joint_names[int(np.argmax(self.q_min > self.q_max))]
            raise RobotModelError(f"joint {bad!r} has q_min > q_max")
        for name in ("dq_max", "ddq_max", "tau_max"):
            if np.any(getattr(self, name) <= 0):
                raise RobotModelError(f"{name} must be positive")
        if self.collision is not None:
            if not isinstance(self.collision, CollisionGeometry):
                raise RobotModelError(
                    f"collision must be a CollisionGeometry or None, got {self.collision!r}"
                )
            self.collision.check_frames(n)

    @property
    def n_joints(self) -> int:
        """Number of moving joints n."""
        return len(self.joint_names)

    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of everything that changes the dynamics or the limits (16 hex digits)."""
        h = hashlib.sha256()
        for arr in (
            self.placements,
            self.axes,
            self.prismatic,
            self.link_phi,
            self.q_min,
            self.q_max,
            self.dq_max,
            self.ddq_max,
            self.tau_max,
            self.gravity,
        ):
            h.update(np.ascontiguousarray(arr, dtype=float).round(12).tobytes())
        return h.hexdigest()[:16]

    @cached_property
    def first_axis_vertical(self) -> bool:
        """True if joint 1 is revolute about an axis parallel to gravity (then q0[0] does not
        change Y_L's singular values, paper Sec. IV.B)."""
        if self.prismatic[0] or not np.any(self.gravity):
            return False
        axis_base = self.placements[0, :3, :3] @ self.axes[0]
        g = self.gravity / np.linalg.norm(self.gravity)
        return bool(abs(abs(axis_base @ g) - 1.0) < 1e-9)

    def with_torque_limits(self, tau_max: ArrayLike) -> RobotModel:
        """This robot with joint torque limits ``tau_max`` (N m; one value for every joint or one
        per joint, inf: none) instead of its own (e.g. of a URDF without efforts); checked as
        every limit of a model."""
        return replace(self, tau_max=np.asarray(tau_max, dtype=float))

    def with_payload(self, payload: InertialParameters) -> RobotModel:
        """This robot with ``payload`` (given in the last joint frame) added to link n (eq. 3)."""
        phi = np.array(self.link_phi)
        phi[-1] += payload.to_phi()
        return replace(self, link_phi=phi)

    def to_dict(self) -> dict[str, Any]:
        """Everything the model holds as JSON-able values (+-inf as 'inf' / '-inf'); see
        :meth:`from_dict`."""
        out: dict[str, Any] = {"name": self.name, "joint_names": list(self.joint_names)}
        out.update({key: _json_floats(getattr(self, key)) for key in _FLOAT_FIELDS})
        out["prismatic"] = [bool(p) for p in self.prismatic]
        out.update(
            rated_payload=None if np.isnan(self.rated_payload) else float(self.rated_payload),
            payload_frame=self.payload_frame,
            source=dict(self.source),
            collision=None if self.collision is None else self.collision.to_dict(),
            content_hash=self.content_hash,
        )
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RobotModel:
        """The model :meth:`to_dict` wrote; RobotModelError if an entry is missing or malformed,
        or if the content no longer matches the hash recorded with it."""
        try:
            arrays: dict[str, Any] = {k: _from_json_floats(data[k], k) for k in _FLOAT_FIELDS}
            arrays["prismatic"] = np.asarray([bool(p) for p in data["prismatic"]], dtype=bool)
            rated = data.get("rated_payload")
            collision = data.get("collision")
            model = cls(
                name=str(data["name"]),
                joint_names=tuple(str(j) for j in data["joint_names"]),
                rated_payload=float("nan") if rated is None else float(rated),
                payload_frame=str(data.get("payload_frame", "last joint frame")),
                source=dict(data.get("source", {})),
                collision=None if collision is None else CollisionGeometry.from_dict(collision),
                **arrays,
            )
        except (KeyError, TypeError, ValueError) as err:
            raise RobotModelError(f"stored robot model is damaged or incomplete: {err!r}") from err
        recorded = data.get("content_hash")
        if recorded is not None and recorded != model.content_hash:
            raise RobotModelError(
                f"stored robot model {model.name!r} does not match its recorded hash {recorded}"
            )
        return model

    def __repr__(self) -> str:
        kinds = "".join("P" if p else "R" for p in self.prismatic)
        return (
            f"RobotModel({self.name!r}, {self.n_joints} joints {kinds}, hash {self.content_hash})"
        )


_FLOAT_FIELDS = (
    "placements",
    "axes",
    "link_phi",
    "q_min",
    "q_max",
    "dq_max",
    "ddq_max",
    "tau_max",
    "gravity",
)


def _json_floats(arr: NDArray[Any]) -> Any:
    """Nested lists of floats for JSON (which has no inf): +-inf become 'inf' / '-inf'."""
    values = np.asarray(arr, dtype=float)
    flat = ["inf" if v == np.inf else "-inf" if v == -np.inf else float(v) for v in values.ravel()]
    return np.array(flat, dtype=object).reshape(values.shape).tolist()


def _from_json_floats(value: Any, name: str) -> Array:
    """Inverse of :func:`_json_floats`; ValueError naming the entry for anything else."""
    arr = np.asarray(value, dtype=object)
    try:
        return np.vectorize(float, otypes=[float])(arr) if arr.size else arr.astype(float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} holds a non-number: {err}") from err


def _check_link(joint: str, phi: Array) -> None:
    mass = phi[9]
    if mass < 0:
        raise RobotModelError(f"link of joint {joint!r} has negative mass {mass:g} kg")
    if mass == 0 and np.any(phi[6:9] != 0):
        raise RobotModelError(f"link of joint {joint!r} has zero mass but a first moment")
    ixx, ixy, ixz, iyy, iyz, izz = phi[:6]
    moments = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    if moments[0] < -1e-9 * max(1.0, float(np.max(np.abs(moments)))):
        raise RobotModelError(
            f"link of joint {joint!r} has an inertia that is not positive semidefinite"
        )


def check_q0(model: RobotModel, q0: ArrayLike, region: ArrayLike | None = None) -> Array:
    """q0 as a float array (n,), rad or m, or a :class:`StartConfigurationError` naming the
    problem: not numeric, wrong length, NaN or inf, outside a joint's limits, or (when
    ``region`` (n, 2) or (2,) is given) outside the start region [low, high] per joint."""
    if np.iscomplexobj(q0):  # numpy would drop the imaginary part with a mere warning
        raise StartConfigurationError("q0 must be real, got complex values")
    try:
        q = np.asarray(q0, dtype=float)
    except (TypeError, ValueError) as err:
        raise StartConfigurationError(f"q0 must be numeric, got {q0!r}") from err
    n = model.n_joints
    if q.shape != (n,):
        raise StartConfigurationError(
            f"q0 must have shape ({n},) for robot {model.name!r}, got {q.shape}"
        )
    if region is None and (q >= model.q_min).all() and (q <= model.q_max).all():
        return q  # the common case, checked in two comparisons (NaN fails them)
    if not np.all(np.isfinite(q)):
        i = int(np.argmin(np.isfinite(q)))
        message = f"q0 contains NaN or inf (q0[{i}] = {q[i]}, joint {model.joint_names[i]!r})"
        raise start_error(model, q, i, message)
    checks = [("limits", model.q_min, model.q_max)]
    if region is not None:
        try:
            box = np.broadcast_to(np.asarray(region, dtype=float), (n, 2))
        except ValueError as err:
            raise StartConfigurationError(
                f"region must be (low, high) or one (low, high) per joint ({n}), "
                f"got shape {np.shape(region)}"
            ) from err
        checks.append(("start region", box[:, 0], box[:, 1]))
    for what, low, high in checks:
        inside = (q >= low) & (q <= high)
        if not inside.all():
            i = int(np.argmin(inside))
            value, lo, hi = (float(v) for v in (q[i], low[i], high[i]))
            digits = ".4g" if f"{value:.4g}" not in (f"{lo:.4g}", f"{hi:.4g}") else ".12g"
            message = (  # as many digits as it takes to see the value is past the bound
                f"q0[{i}] = {value:{digits}} is outside joint {model.joint_names[i]!r} {what} "
                f"[{lo:{digits}}, {hi:{digits}}]"
            )
            raise start_error(model, q, i, message, (low[i], high[i]))
    return q


def start_error(
    model: RobotModel,
    q0: Array,
    index: int,
    message: str,
    bounds: tuple[float, float] | None = None,
) -> StartConfigurationError:
    """The error for joint ``index`` of start q0, carrying its name, value and the bounds it
    broke (default: the joint limits)."""
    lower, upper = (model.q_min[index], model.q_max[index]) if bounds is None else bounds
    return StartConfigurationError(
        message,
        joint=model.joint_names[index],
        index=index,
        value=float(q0[index]),
        lower=float(lower),
        upper=float(upper),
    )


def robot_mismatch(what: str, expected: RobotModel, given: RobotModel) -> str:
    """A message saying that ``what`` was made for ``expected``, not ``given``, and what
    differs (joints, link inertias, limits, gravity, kinematics)."""
    if expected.n_joints != given.n_joints:
        differs = f"{expected.n_joints} joints vs {given.n_joints}"
    else:
        fields = [
            name
            for name in ("placements", "axes", "prismatic", "link_phi", "q_min", "q_max",
                         "dq_max", "ddq_max", "tau_max", "gravity")
            if not np.array_equal(getattr(expected, name), getattr(given, name))
        ]  # fmt: skip
        differs = "differs in " + ", ".join(fields) if fields else "same content"
    return (
        f"{what} was made for robot {expected.name!r} (hash {expected.content_hash}), not "
        f"{given.name!r} (hash {given.content_hash}): {differs}"
    )


def with_payload_body(model: RobotModel, payload_size: float = DEFAULT_PAYLOAD_SIZE) -> RobotModel:
    """``model`` with the tool/payload collision body: a sphere of diameter ``payload_size``
    (m) at the payload frame's origin, named 'payload' (replacing any before it), with its
    default allowed pairs; ``payload_size`` 0 removes it. A model without collision geometry
    gets just that body."""
    geometry = model.collision or CollisionGeometry()
    size = payload_size
    if isinstance(size, int | float) and not isinstance(size, bool) and size == 0:
        return replace(model, collision=geometry.without(PAYLOAD_BODY))
    body = payload_body(model.n_joints, size)
    bodies = (*geometry.without(PAYLOAD_BODY).capsules, body)
    arrays = (model.placements, model.axes, model.prismatic, model.q_min, model.q_max)
    allowed = default_allowed(bodies, *arrays, only=PAYLOAD_BODY)
    return replace(model, collision=geometry.with_capsule(body, allowed))
