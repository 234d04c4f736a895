"""Rigid-body dynamics of serial arms: kinematics, Algorithm 1 and Algorithm 2."""

from excite.dynamics.inverse import inverse_dynamics
from excite.dynamics.kinematics import forward_kinematics, tip_jacobian
from excite.dynamics.regressor import (
    base_parameters,
    full_regressor,
    payload_rank,
    payload_regressor,
    payload_regressor_vjp,
)

__all__ = [
    "base_parameters",
    "forward_kinematics",
    "full_regressor",
    "inverse_dynamics",
    "payload_rank",
    "payload_regressor",
    "payload_regressor_vjp",
    "tip_jacobian",
]
