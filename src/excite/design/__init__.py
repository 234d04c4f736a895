"""Problem 1: the excitation objective (eq. 8) with exact gradients and the multi-start solver.

``excite.design`` is this module and also callable: ``excite.design(model, q0)`` runs
:func:`excite.design.solver.design`, as the public API promises.
"""

import sys
import types
from typing import Any

from excite.design.objective import CRITERIA, ExcitationObjective, ObjectiveReport
from excite.design.solver import DesignResult, design, random_start


class _CallableModule(types.ModuleType):
    def __call__(self, *args: Any, **kwargs: Any) -> DesignResult:
        return design(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

__all__ = [
    "CRITERIA",
    "DesignResult",
    "ExcitationObjective",
    "ObjectiveReport",
    "design",
    "random_start",
]
