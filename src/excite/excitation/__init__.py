"""Problem 1: the excitation objective (eq. 8) with exact gradients, the problem instance with
its path constraints (torque limits; the dense check), the multi-start solver and the planner's
time-budgeted correction."""

from excite.excitation.objective import CRITERIA, ExcitationObjective, ObjectiveReport, warm
from excite.excitation.path import PathConstraint, PathSet, StateConstraint
from excite.excitation.problem import (
    ExcitationProblem,
    SafetyCheck,
    build_problem,
    path_constraints,
)
from excite.excitation.solver import DesignResult, SolverSettings, design, refine

__all__ = [
    "CRITERIA",
    "DesignResult",
    "ExcitationObjective",
    "ExcitationProblem",
    "ObjectiveReport",
    "PathConstraint",
    "PathSet",
    "SafetyCheck",
    "SolverSettings",
    "StateConstraint",
    "build_problem",
    "design",
    "path_constraints",
    "refine",
    "warm",
]
