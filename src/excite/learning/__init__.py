"""Learning q0 -> optimal amplitudes (paper Sec. III.B) and the online planner."""

from excite.learning.modelfile import ModelFileError, load_model_file, save_model_file
from excite.learning.models import MODELS, CubicPolynomial, GaussianProcess, NearestNeighbours
from excite.learning.planner import PlannedTrajectory, Planner
from excite.learning.training import input_joints, train

__all__ = [
    "MODELS",
    "CubicPolynomial",
    "GaussianProcess",
    "ModelFileError",
    "NearestNeighbours",
    "PlannedTrajectory",
    "Planner",
    "input_joints",
    "load_model_file",
    "save_model_file",
    "train",
]
