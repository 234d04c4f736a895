"""Excitation trajectories: Fourier parameterisation (eq. 9-11), constraints (14)-(18), the
projection of Remark 2 and the feasible set of Problem 1 built from them."""

from excite.robot.model import check_q0
from excite.trajectory.constraints import (
    Bounds,
    Limits,
    PeakMotion,
    constraint_violation,
    is_feasible,
    joint_bounds,
    peak_motion,
    peak_torque_ratio,
    torque_payloads,
)
from excite.trajectory.feasible_set import FeasibleSet
from excite.trajectory.fourier import Amplitudes, FourierTrajectory, TrajectorySpec
from excite.trajectory.projection import project

__all__ = [
    "Amplitudes",
    "Bounds",
    "FeasibleSet",
    "FourierTrajectory",
    "Limits",
    "PeakMotion",
    "TrajectorySpec",
    "check_q0",
    "constraint_violation",
    "is_feasible",
    "joint_bounds",
    "peak_motion",
    "peak_torque_ratio",
    "project",
    "torque_payloads",
]
