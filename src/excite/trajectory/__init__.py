"""Excitation trajectories: Fourier parameterisation (eq. 9-11), constraints (14-18) and the
projection of Remark 2."""

from excite.trajectory.constraints import (
    Bounds,
    Limits,
    PeakMotion,
    check_q0,
    constraint_violation,
    is_feasible,
    joint_bounds,
    peak_motion,
    peak_torque_ratio,
)
from excite.trajectory.fourier import Amplitudes, FourierTrajectory, TrajectorySpec
from excite.trajectory.projection import project, project_equalities, scale_to_boundary

__all__ = [
    "Amplitudes",
    "Bounds",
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
    "project_equalities",
    "scale_to_boundary",
]
