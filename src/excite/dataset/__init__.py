"""Training data: sampling q0, parallel or distributed Problem 1 solves, a crash-safe store."""

from excite.dataset.generation import Progress, generate, solve_task
from excite.dataset.polishing import polish
from excite.dataset.sampling import SAMPLERS, instance_rng, sample_q0
from excite.dataset.settings import (
    PAPER_REGION,
    DatasetSettings,
    amplitude_names,
    joint_limit_region,
)
from excite.dataset.store import DatasetStore

__all__ = [
    "PAPER_REGION",
    "SAMPLERS",
    "DatasetSettings",
    "DatasetStore",
    "Progress",
    "amplitude_names",
    "generate",
    "instance_rng",
    "joint_limit_region",
    "polish",
    "sample_q0",
    "solve_task",
]
