"""Simulated torque measurements for payload identification (paper Sec. IV.C, eq. 5-6).

tau' is the full inverse dynamics of the links plus the payload (eq. 3, 5), tau the known links
alone (eq. 4); tau_L = tau' - tau is what Y_L phi_L explains (eq. 6). Noise models: 'paper'
(zero mean, std = rel * |tau'| per sample and joint, on the measured tau'), 'load' (std =
rel * |tau_L|, on tau_L only) and 'absolute' (std per joint, N m, on tau').
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_rng, require_type
from excite.dynamics.inverse import inverse_dynamics
from excite.estimation.logs import write_log
from excite.exceptions import InvalidValueError
from excite.rigid_body.inertia import InertialParameters
from excite.robot import as_robot
from excite.robot.model import RobotModel
from excite.trajectory.fourier import FourierTrajectory, check_rate

Array = NDArray[np.float64]
# The payload of the demo, the reproduction and the benchmarks: a 2 kg box of 0.08 x 0.06 x 0.10 m
# with its COM at (10, -20, 60) mm in the payload frame.
DEMO_PAYLOAD = InertialParameters.box(2.0, [0.08, 0.06, 0.10], com=[0.01, -0.02, 0.06])
NoiseKind = Literal["paper", "load", "absolute", "none"]


@dataclass(frozen=True)
class NoiseModel:
    """Measurement noise: kind and level (relative for 'paper'/'load', N m per joint for
    'absolute', scalar or (n,))."""

    kind: NoiseKind = "paper"
    level: float | Array = 0.01

    def __post_init__(self) -> None:
        if self.kind not in ("paper", "load", "absolute", "none"):
            raise InvalidValueError(
                f"unknown noise model {self.kind!r}; use paper, load, absolute or none"
            )
        level = np.asarray(self.level, dtype=float)
        if level.ndim > 1 or not np.all(np.isfinite(level)) or np.any(level < 0):
            raise InvalidValueError(
                f"noise level must be finite and >= 0 (one value, or one per joint), got {self.level}"
            )


@dataclass(frozen=True)
class TorqueMeasurement:
    """Torques along a trajectory, each (N, n), N m: measured tau' (with noise), true tau' and the
    known-link model tau, and tau_L = measured tau' - tau (eq. 6)."""

    measured: Array
    true: Array
    links: Array

    @property
    def load(self) -> Array:
        return self.measured - self.links


def simulate_torques(
    model: RobotModel,
    payload: InertialParameters,
    q: ArrayLike,
    dq: ArrayLike,
    ddq: ArrayLike,
    noise: NoiseModel | None = None,
    rng: np.random.Generator | int | None = None,
) -> TorqueMeasurement:
    """Torques of ``model`` carrying ``payload`` (in the last joint frame) at states (N, n).
    noise: the measurement noise; None is the paper's, 1 % of |tau'| (``NoiseModel("none")``:
    none)."""
    model = as_robot(model)
    require_type(payload, InertialParameters, "payload")
    noise = require_type(noise, (NoiseModel, type(None)), "noise") or NoiseModel()
    gen = as_rng(rng)
    links = inverse_dynamics(model, q, dq, ddq)
    true = inverse_dynamics(model.with_payload(payload), q, dq, ddq)
    level = np.asarray(noise.level, dtype=float)
    if level.size not in (1, model.n_joints):
        raise InvalidValueError(
            f"the noise takes one level or {model.n_joints} (one per joint), got {level.size}"
        )
    if noise.kind == "none":
        return TorqueMeasurement(true.copy(), true, links)
    if noise.kind == "paper":
        std = level * np.abs(true)
    elif noise.kind == "load":
        std = level * np.abs(true - links)
    else:
        std = np.broadcast_to(level, true.shape)
    return TorqueMeasurement(true + std * gen.standard_normal(true.shape), true, links)


@dataclass(frozen=True)
class Friction:
    """Joint friction tau_f = viscous * dq + coulomb * tanh(dq / smoothing), per joint or for
    all (N m s/rad, N m, rad/s), added to the measured torques of a simulated log."""

    viscous: float | Array = 0.0
    coulomb: float | Array = 0.0
    smoothing: float = 0.01

    def __post_init__(self) -> None:
        for name in ("viscous", "coulomb"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim > 1 or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise InvalidValueError(
                    f"{name} friction must be finite and >= 0 (one value, or one per joint): "
                    f"friction below zero would push the joints, got {getattr(self, name)!r}"
                )
        if not (np.isfinite(self.smoothing) and self.smoothing > 0):
            raise InvalidValueError(f"friction smoothing must be > 0 rad/s, got {self.smoothing!r}")

    def torque(self, dq: Array) -> Array:
        """Friction torques (..., n), N m, at velocities dq (..., n), rad/s."""
        return np.asarray(self.viscous) * dq + np.asarray(self.coulomb) * np.tanh(
            dq / self.smoothing
        )


def simulate_log(
    model: RobotModel,
    trajectory: FourierTrajectory,
    payload: InertialParameters,
    path: str | Path,
    rate_hz: float,
    periods: int = 1,
    noise: NoiseModel | None = None,
    friction: Friction | None = None,
    rng: np.random.Generator | int | None = None,
    round_trip: bool = False,
) -> Path:
    """Write the log (CSV, see ``logs``) a controller would record running ``trajectory`` for
    ``periods`` periods at ``rate_hz`` with ``payload`` (in the payload frame) on ``model``:
    t, q, dq, ddq and the measured torques tau' (noise, then friction; noise None is the paper's,
    1 % of |tau'|: ``NoiseModel("none")`` for none); the robot, its hash and the payload frame
    go in its comment lines. round_trip: each period followed by the same motion backwards
    (``FourierTrajectory.round_trip_at``; twice the rows)."""
    model = as_robot(model)
    require_type(trajectory, FourierTrajectory, "trajectory")
    require_type(friction, (Friction, type(None)), "friction")
    if isinstance(periods, bool) or not isinstance(periods, int | np.integer) or periods < 1:
        raise InvalidValueError(f"periods must be a positive integer, got {periods!r}")
    span = periods * trajectory.spec.duration * (2 if round_trip else 1)
    check_rate(rate_hz, trajectory.spec, span)
    count = round(span * rate_hz)  # a period's end is the next one's start
    t = np.arange(count) / float(rate_hz)
    q, dq, ddq = trajectory.round_trip_at(t) if round_trip else trajectory.at(t)
    tau = simulate_torques(model, payload, q, dq, ddq, noise, rng).measured
    if friction is not None:
        tau = tau + friction.torque(dq)
    info = {
        "robot": model.name,
        "robot_hash": model.content_hash,
        "payload_frame": model.payload_frame,
        "simulated": f"payload {payload.mass:g} kg, noise {noise or NoiseModel()}, "
        f"friction {friction}" + (", round trip" if round_trip else ""),
    }
    return write_log(path, t, q, tau, dq, ddq, info)
