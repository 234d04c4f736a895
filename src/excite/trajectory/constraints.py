"""Motion limits of Problem 1: (14) range, (15) velocity, (16) acceleration, (17)-(18) start.

The inequalities bound |A_k sin + B_k cos| by r_k = sqrt(A_k^2 + B_k^2), so they are
conservative; ``peak_motion`` reports the true peaks on a dense time grid. Beyond the paper, by
default: q0 +- range inside the robot's position limits, the robot's velocity and acceleration
limits, ddq(0) = 0 (a smooth start and stop), and the robot's torque limits for a worst-case
payload, and a clearance from the floor, the environment's boxes and the arm itself (both path
constraints of Problem 1, see ``excite.excitation``). ``Limits.paper()`` is Table I exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite.collision.environment import Environment
from excite.exceptions import InvalidValueError, ShapeError
from excite.rigid_body.inertia import InertialParameters
from excite.robot.geometry import DEFAULT_PAYLOAD_SIZE
from excite.robot.model import RobotModel, check_q0, start_error
from excite.trajectory.fourier import Amplitudes, FourierTrajectory, TrajectorySpec

Array = NDArray[np.float64]
MIN_RANGE = 1e-6  # rad: less room than this to a joint limit cannot excite anything


@dataclass(frozen=True, eq=False)
class Limits:
    """Motion limits; scalars apply to every joint, arrays give one value per joint.

    q_range: q-bar of (14), max |q(t) - q0|, rad. dq_max: q-dot-bar of (15), rad/s (inf: none).
    ddq_max: q-ddot-bar of (16), rad/s^2. Defaults are Table I (pi/4, none, 4 rad/s^2).
    use_robot_limits: also keep q0 +- motion inside the robot's position limits and respect its
    velocity and acceleration limits. zero_initial_acceleration: add ddq(0) = 0 (hence
    ddq(t_N) = 0): a smooth start and stop (default). torque_limits: keep the joint torques
    within the robot's effort limits tau_max along the trajectory (default) for every payload
    of the worst-case model (:func:`torque_payloads`) of mass ``max_payload`` (kg; None: the
    robot's rated payload; torques go unchecked when neither is known) at ``payload_radius``
    (m) along the last frame's z axis. collisions: keep every collision body of the robot, and
    the payload (a sphere of diameter ``payload_size``, m, at the payload frame's origin; 0: none),
    ``environment.clearance`` away from the floor and boxes of ``environment`` and from the
    bodies of the arm it may hit (default). :meth:`paper` gives the paper's exact Table I
    constraints.
    """

    q_range: float | Array = np.pi / 4
    dq_max: float | Array = np.inf
    ddq_max: float | Array = 4.0
    use_robot_limits: bool = True
    zero_initial_acceleration: bool = True
    torque_limits: bool = True
    max_payload: float | None = None
    payload_radius: float = 0.1
    collisions: bool = True
    environment: Environment = field(default_factory=Environment)
    payload_size: float = DEFAULT_PAYLOAD_SIZE

    def __post_init__(self) -> None:
        for name in ("q_range", "dq_max", "ddq_max"):
            raw = getattr(self, name)
            try:
                value = np.array(raw, dtype=float)  # a copy: frozen below
            except (TypeError, ValueError):
                value = np.array([np.nan])
            if isinstance(raw, str | bytes | bool) or value.size == 0:
                value = np.array([np.nan])
            if value.ndim > 1 or np.any(np.isnan(value)) or np.any(value <= 0):
                raise InvalidValueError(
                    f"{name} must be positive (scalar or one per joint), got {raw!r}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value if value.ndim else float(value))
        for name in (
            "use_robot_limits",
            "zero_initial_acceleration",
            "torque_limits",
            "collisions",
        ):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise InvalidValueError(
                    f"{name} must be True or False, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, bool(getattr(self, name)))
        mass = self.max_payload
        if mass is not None and (isinstance(mass, bool) or not _finite_at_least(mass, 0.0)):
            raise InvalidValueError(f"max_payload must be a mass >= 0 kg, got {mass!r}")
        if isinstance(self.payload_radius, bool) or not _finite_at_least(self.payload_radius, 0.0):
            raise InvalidValueError(f"payload_radius must be >= 0 m, got {self.payload_radius!r}")
        object.__setattr__(self, "payload_radius", float(self.payload_radius))
        if isinstance(self.payload_size, bool) or not _finite_at_least(self.payload_size, 0.0):
            raise InvalidValueError(f"payload_size must be >= 0 m, got {self.payload_size!r}")
        object.__setattr__(self, "payload_size", float(self.payload_size))
        if not isinstance(self.environment, Environment):
            raise InvalidValueError(
                f"environment must be an Environment, got {type(self.environment).__name__}"
            )
        if mass is not None:
            object.__setattr__(self, "max_payload", float(mass))

    @classmethod
    def paper(cls) -> Limits:
        """The paper's exact constraints (Table I, (14)-(18)): no ddq(0) = 0, no torque limits,
        no collision avoidance."""
        return cls(zero_initial_acceleration=False, torque_limits=False, collisions=False)

    @property
    def setting(self) -> str:
        """'default' (smooth start, torque limits, collision avoidance with the default floor and
        clearance), 'paper' (:meth:`paper`) or 'custom'."""
        if self == Limits():
            return "default"
        return "paper" if self == Limits.paper() else "custom"

    def payload_mass(self, model: RobotModel) -> float | None:
        """The payload mass (kg) torques are checked with for ``model``; None when they are not
        checked (switched off, no finite effort limit, or no payload given or rated)."""
        if not self.torque_limits or not np.any(np.isfinite(model.tau_max)):
            return None
        if self.max_payload is not None:
            return self.max_payload
        rated = float(model.rated_payload)
        return rated if np.isfinite(rated) else None

    def torque_note(self, model: RobotModel) -> str | None:
        """One line saying why torques are not checked for ``model``, or None if they are."""
        if self.payload_mass(model) is not None or not self.torque_limits:
            return None
        if not np.any(np.isfinite(model.tau_max)):
            return (
                f"torques are not checked: robot {model.name!r} has no effort limits; give them "
                "(--tau-max N m, one value or one per joint)"
            )
        return (
            f"torques are not checked: robot {model.name!r} has no rated payload; "
            "give its maximum payload (--max-payload KG)"
        )

    def safety(self, model: RobotModel) -> dict[str, Any]:
        """The safety settings as they apply to ``model``, JSON-able: the named setting, whether
        ddq(0) = 0, the payload mass torques are checked with (None: not checked, ``note``
        says why), its radius, the clearance kept (m; None: collisions not checked), the floor's
        height (None: no floor), the number of boxes, the payload body's size and the bodies left
        unchecked (their meshes could not be read when the robot was loaded)."""
        env = self.environment
        unread = list(model.source.get("bodies_not_read", [])) if self.collisions else []
        return {
            "setting": self.setting,
            "smooth_start": self.zero_initial_acceleration,
            "torque_payload_kg": self.payload_mass(model),
            "payload_radius_m": self.payload_radius,
            "min_clearance_m": env.clearance if self.collisions else None,
            "floor_z_m": env.floor_z if self.collisions else None,
            "boxes": len(env.boxes) if self.collisions else 0,
            "payload_size_m": self.payload_size if self.collisions else None,
            "note": self.torque_note(model),
            **({"bodies_not_checked": unread} if unread else {}),  # meshes that were not read
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Limits:
        """Inverse of :meth:`to_dict`; null bounds (JSON has no inf) mean no bound. Records of
        earlier versions (``torque_payload_mass``; no ``collisions``: made before collisions
        were avoided) read as what they meant."""

        def dec(v: Any) -> Any:
            if v is None:
                return np.inf
            if isinstance(v, list):
                return np.array([np.inf if x is None else x for x in v], dtype=float)
            return v

        bounds = {k: dec(data[k]) for k in ("q_range", "dq_max", "ddq_max") if k in data}
        rest = {k: v for k, v in data.items() if k not in bounds}
        if "torque_payload_mass" in rest:  # before torque limits were a constraint
            mass = rest.pop("torque_payload_mass")
            rest.setdefault("torque_limits", mass is not None)
            rest.setdefault("max_payload", mass)
            rest.setdefault("payload_radius", rest.pop("torque_payload_radius", 0.1))
            rest.setdefault("zero_initial_acceleration", False)
        rest.setdefault("collisions", False)
        if "environment" in rest:
            rest["environment"] = Environment.from_dict(rest["environment"], "limits environment")
        return cls(**bounds, **rest)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Limits) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # holds arrays: not hashable

    def to_dict(self) -> dict[str, object]:
        def enc(v: float | Array) -> object:
            return np.asarray(v).tolist()

        return {
            "q_range": enc(self.q_range),
            "dq_max": enc(self.dq_max),
            "ddq_max": enc(self.ddq_max),
            "use_robot_limits": self.use_robot_limits,
            "zero_initial_acceleration": self.zero_initial_acceleration,
            "torque_limits": self.torque_limits,
            "max_payload": self.max_payload,
            "payload_radius": self.payload_radius,
            "collisions": self.collisions,
            "environment": self.environment.to_dict(),
            "payload_size": self.payload_size,
        }


def _finite_at_least(value: Any, low: float) -> bool:
    return isinstance(value, int | float | np.floating | np.integer) and bool(
        np.isfinite(value) and value >= low
    )


def torque_payloads(mass: float, radius: float) -> Array:
    """The worst-case payload model of the torque limit, (3, 10) phi rows (eq. 2): the bare arm,
    and a point mass of ``mass`` (kg) at the last frame's origin and at ``radius`` (m) along its
    z axis. Torques are affine in the payload's mass and first moment, so the worst of these
    bounds every point mass up to ``mass`` on that segment of the tool axis (up to its small
    m r^2 moment of inertia)."""
    rows = [np.zeros(10)]
    for offset in (0.0, radius):
        rows.append(InertialParameters.point_mass(mass, [0.0, 0.0, offset]).to_phi())
    return np.array(rows)


@dataclass(frozen=True)
class Bounds:
    """Constraints of Problem 1 for one start q0: the right-hand sides of (14)-(16) per joint,
    each (n,), and whether ddq(0) = 0 joins the equalities (17)-(18)."""

    q_range: Array
    dq_max: Array
    ddq_max: Array
    zero_initial_acceleration: bool = False

    def stacked(self) -> Array:
        """(3, n): rows (14), (15), (16) (read-only)."""
        return self._stacked

    @cached_property
    def _stacked(self) -> Array:
        rows = np.stack([self.q_range, self.dq_max, self.ddq_max])
        rows.setflags(write=False)
        return rows


def static_bounds(model: RobotModel, limits: Limits) -> Array:
    """The q0-independent part of the bounds (14)-(16), (3, n): the limits' values per joint,
    tightened by the robot's velocity and acceleration limits when ``limits.use_robot_limits``."""
    n = model.n_joints
    rows = []
    for name in ("q_range", "dq_max", "ddq_max"):
        arr = np.asarray(getattr(limits, name), dtype=float)
        if arr.ndim == 1 and arr.shape != (n,):
            option = f"--{name.replace('_', '-')}"
            raise ShapeError(
                f"limits.{name} ({option}) must be one value or one per joint ({n}), got {arr.size}"
            )
        rows.append(np.broadcast_to(arr, (n,)))
    out = np.array(rows)
    if limits.use_robot_limits:
        out[1] = np.minimum(out[1], model.dq_max)
        out[2] = np.minimum(out[2], model.ddq_max)
    return out


def joint_bounds(
    model: RobotModel, q0: ArrayLike, limits: Limits, static: Array | None = None
) -> Bounds:
    """Effective bounds of Problem 1 for a start q0 (n,), rad: the limits' values, tightened by
    the robot's limits when ``limits.use_robot_limits`` (q0 +- range inside the joint limits).
    ``static``: :func:`static_bounds` of (model, limits), if already known. Raises if q0 is
    unusable or a joint has no room to move."""
    q = check_q0(model, q0)
    q_range, dq_max, ddq_max = static_bounds(model, limits) if static is None else static
    if limits.use_robot_limits:
        q_range = np.minimum(q_range, np.minimum(q - model.q_min, model.q_max - q))
    if q_range.min() <= MIN_RANGE:
        i = int(np.argmin(q_range))
        raise start_error(
            model,
            q,
            i,
            f"joint {model.joint_names[i]!r} has no room to move from q0[{i}] = {q[i]:.4g} "
            f"within its limits [{model.q_min[i]:.4g}, {model.q_max[i]:.4g}]",
        )
    return Bounds(q_range, dq_max, ddq_max, limits.zero_initial_acceleration)


def constraint_weights(spec: TrajectorySpec) -> Array:
    """(3, K) weights of r_k in (14), (15), (16): 1, k w, (k w)^2."""
    w = spec.frequencies
    return np.stack([np.ones_like(w), w, w**2])


def equality_matrix(spec: TrajectorySpec, zero_initial_acceleration: bool = False) -> Array:
    """E (m, 2K) with E @ [A; B] = 0 encoding (17) sum B_k = 0 and (18) sum k A_k = 0, and
    optionally sum (k w)^2 B_k = 0 (ddq(0) = 0), for one joint's amplitudes."""
    k = np.arange(1, spec.n_harmonics + 1, dtype=float)
    zeros = np.zeros_like(k)
    rows = [np.concatenate([zeros, np.ones_like(k)]), np.concatenate([k, zeros])]
    if zero_initial_acceleration:
        rows.append(np.concatenate([zeros, k**2]))
    return np.array(rows)


def conservative_bounds_used(amplitudes: Amplitudes, spec: TrajectorySpec, n_joints: int) -> Array:
    """Left-hand sides of (14)-(16) per joint, (3, n): sum_k w_k sqrt(A_k^2 + B_k^2)."""
    coef = amplitudes.coefficients(n_joints)
    k = spec.n_harmonics
    radius = np.hypot(coef[:k], coef[k:])  # (K, n)
    return constraint_weights(spec) @ radius


def constraint_violation(amplitudes: Amplitudes, spec: TrajectorySpec, bounds: Bounds) -> float:
    """Largest violation of (14)-(18) (rad, rad/s or rad/s^2); <= 0 means feasible."""
    n = bounds.q_range.size
    used = conservative_bounds_used(amplitudes, spec, n)
    ineq = float(np.max(used - bounds.stacked()))
    coef = amplitudes.coefficients(n)
    eq_rows = equality_matrix(spec, bounds.zero_initial_acceleration)
    return max(ineq, float(np.max(np.abs(eq_rows @ coef))))


@dataclass(frozen=True)
class PeakMotion:
    """True peaks over one period on a dense grid, each (n,): |q - q0| (rad), |dq|, |ddq|."""

    q_offset: Array
    dq: Array
    ddq: Array


def peak_motion(trajectory: FourierTrajectory, oversample: int = 20) -> PeakMotion:
    """Peaks of |q - q0|, |dq|, |ddq| on a grid ``oversample`` times denser than the samples."""
    spec = trajectory.spec
    t = np.arange(spec.n_samples * oversample) * (spec.duration / (spec.n_samples * oversample))
    q, dq, ddq = trajectory.at(t)
    return PeakMotion(
        np.max(np.abs(q - trajectory.q0), axis=0),
        np.max(np.abs(dq), axis=0),
        np.max(np.abs(ddq), axis=0),
    )


def peak_torque_ratio(
    model: RobotModel, trajectory: FourierTrajectory, limits: Limits, oversample: int = 20
) -> float:
    """max over t, i and the payloads of ``torque_payloads`` of |tau_i(t)| / tau_max_i on a grid
    ``oversample`` times denser than the samples, by Algorithm 1 in numpy (a reference: the
    solver and the planner use compiled kernels); payload 0 kg when ``limits`` checks none."""
    from excite.dynamics.inverse import inverse_dynamics

    mass = limits.payload_mass(model) or 0.0
    spec = trajectory.spec
    t = np.arange(spec.n_samples * oversample) * (spec.duration / (spec.n_samples * oversample))
    states = trajectory.at(t)
    worst = 0.0
    for phi in torque_payloads(mass, limits.payload_radius):
        loaded = model.link_phi.copy()
        loaded[-1] += phi
        tau = inverse_dynamics(model, *states, link_phi=loaded)
        worst = max(worst, float(np.max(np.abs(tau) / model.tau_max)))
    return worst


def is_feasible(trajectory: FourierTrajectory, bounds: Bounds, tol: float = 1e-9) -> bool:
    """(14)-(18) hold to ``tol`` and the true peaks of |q - q0|, |dq|, |ddq| on the dense grid
    are within the bounds: what every planned or designed trajectory must satisfy."""
    if constraint_violation(trajectory.amplitudes, trajectory.spec, bounds) > tol:
        return False
    peak = peak_motion(trajectory)
    return bool(
        np.all(peak.q_offset <= bounds.q_range + tol)
        and np.all(peak.dq <= bounds.dq_max + tol)
        and np.all(peak.ddq <= bounds.ddq_max + tol)
    )
