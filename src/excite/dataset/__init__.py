"""Training data: sampling q0, parallel or distributed Problem 1 solves, a crash-safe store."""

from excite.dataset.generate import Progress, SolverSettings, generate, solve_task
from excite.dataset.sampling import SAMPLERS, instance_rng, sample_q0
from excite.dataset.store import DatasetStore, StoreError

__all__ = [
    "SAMPLERS",
    "DatasetStore",
    "Progress",
    "SolverSettings",
    "StoreError",
    "generate",
    "instance_rng",
    "sample_q0",
    "solve_task",
]
