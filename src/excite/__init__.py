"""excite: exciting trajectories and payload identification for robot arms.

Public names are imported on first use (PEP 562), so that ``excite --version`` and other light
commands start fast; ``from excite import payload_regressor`` works as usual.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ExciteError": "excite.exceptions",
    "PoorExcitationWarning": "excite.exceptions",
    "SmallMotionWarning": "excite.exceptions",
    "RobotModel": "excite.robot",
    "load_robot": "excite.robot",
    "load_urdf": "excite.robot",
    "InertialParameters": "excite.rigid_body",
    "inverse_dynamics": "excite.dynamics",
    "payload_regressor": "excite.dynamics",
    "full_regressor": "excite.dynamics",
    "base_parameters": "excite.dynamics",
    "TrajectorySpec": "excite.trajectory",
    "FourierTrajectory": "excite.trajectory",
    "Amplitudes": "excite.trajectory",
    "Limits": "excite.trajectory",
    "design": "excite.excitation",
    "DesignResult": "excite.excitation",
    "SolverSettings": "excite.excitation",
    "build_problem": "excite.excitation",
    "generate": "excite.dataset",
    "DatasetStore": "excite.dataset",
    "train": "excite.learning",
    "Planner": "excite.learning",
    "simulate_torques": "excite.estimation",
    "NoiseModel": "excite.estimation",
    "estimate_payload": "excite.estimation",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def _version() -> str:
    """The installed distribution's version (importlib.metadata: ~40 ms, so only when asked)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("excite")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    if name in _EXPORTS:
        module = _EXPORTS[name]
        value = getattr(importlib.import_module(module), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'excite' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
