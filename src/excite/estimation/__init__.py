"""Payload estimation: simulated or logged torques, least squares and physically consistent SDPs."""

from excite.estimation.accuracy import PayloadError, payload_error, relative_error
from excite.estimation.estimators import METHODS, PayloadEstimate, estimate_payload
from excite.estimation.from_logs import LogEstimate, estimate_from_logs
from excite.estimation.information import prior_information
from excite.estimation.logs import JointLog, read_log, write_log
from excite.estimation.simulate import (
    DEMO_PAYLOAD,
    Friction,
    NoiseModel,
    TorqueMeasurement,
    simulate_log,
    simulate_torques,
)

__all__ = [
    "DEMO_PAYLOAD",
    "METHODS",
    "Friction",
    "JointLog",
    "LogEstimate",
    "NoiseModel",
    "PayloadError",
    "PayloadEstimate",
    "TorqueMeasurement",
    "estimate_from_logs",
    "estimate_payload",
    "payload_error",
    "prior_information",
    "read_log",
    "relative_error",
    "simulate_log",
    "simulate_torques",
    "write_log",
]
