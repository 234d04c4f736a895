"""Payload estimation: simulated or logged torques, least squares and physically consistent SDPs."""

from excite.estimation.estimators import (
    METHODS,
    EstimationError,
    PayloadEstimate,
    estimate_payload,
    relative_error,
)
from excite.estimation.logs import JointLog, LogError, read_log, write_log
from excite.estimation.simulate import NoiseModel, TorqueMeasurement, simulate_torques

__all__ = [
    "METHODS",
    "EstimationError",
    "JointLog",
    "LogError",
    "NoiseModel",
    "PayloadEstimate",
    "TorqueMeasurement",
    "estimate_payload",
    "read_log",
    "relative_error",
    "simulate_torques",
    "write_log",
]
