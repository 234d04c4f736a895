"""Every exception excite raises. Each error a user can cause derives from ExciteError."""

from __future__ import annotations


class ExciteError(Exception):
    """Root of all errors raised by excite on bad input or failed work."""


class ShapeError(ExciteError, ValueError):
    """An array argument has the wrong shape."""


class InvalidValueError(ExciteError, ValueError):
    """An argument holds NaN, inf, or a value outside its allowed range."""


class InvalidTypeError(ExciteError, TypeError):
    """An argument is of the wrong kind (e.g. a dict where a TrajectorySpec belongs)."""


class RobotModelError(ExciteError, ValueError):
    """A robot description is malformed or physically impossible."""


class URDFError(RobotModelError):
    """A URDF file is missing, malformed or not a serial chain."""


class RobotMismatchError(ExciteError):
    """A data set, model file or log was made for another robot than the one given."""


class PhysicalConsistencyError(ExciteError, ValueError):
    """Inertial parameters violate physics (negative mass, inertia not PSD, ...)."""


class InfeasibleLimitsError(ExciteError, ValueError):
    """Motion limits leave no room to move (e.g. q0 at or beyond a joint limit)."""


class StartConfigurationError(InfeasibleLimitsError, ShapeError, InvalidValueError):
    """A start configuration q0 is unusable: wrong shape, NaN, or outside a joint's limits or
    the start region. ``joint`` (name), ``index``, ``value``, ``lower`` and ``upper`` say which
    joint and why (None where they do not apply, e.g. for a wrong shape)."""

    def __init__(
        self,
        message: str,
        joint: str | None = None,
        index: int | None = None,
        value: float | None = None,
        lower: float | None = None,
        upper: float | None = None,
    ) -> None:
        super().__init__(message)
        self.joint, self.index, self.value = joint, index, value
        self.lower, self.upper = lower, upper


class StoreError(ExciteError):
    """A data-set file is corrupt, foreign, from another format version, or has other settings."""


class ModelFileError(ExciteError):
    """A model file is damaged, foreign, from another format version, or made for another spec."""


class EstimationError(ExciteError):
    """The estimation problem cannot be solved (bad shapes, solver failure)."""


class LogError(ExciteError):
    """A joint log is missing columns, has bad values, or uneven or non-monotonic time."""


class UsageError(ExciteError):
    """A command line that parses but cannot run (a missing option, a wrong combination)."""


class ArgumentError(UsageError):
    """A command line that does not parse; ``prog`` is the (sub)command, e.g. 'excite plan'."""

    def __init__(self, prog: str, message: str) -> None:
        super().__init__(message)
        self.prog = prog


class BudgetExhausted(Exception):
    """Raised inside the planner's correction loop when its time budget is spent."""


class CollisionError(InvalidValueError):
    """A configuration (e.g. a start q0) brings two bodies closer than the clearance, or into
    each other: ``bodies`` names them, ``distance`` is their signed distance (m, negative for
    penetration) and ``clearance`` the margin they had to keep (m)."""

    def __init__(
        self,
        message: str,
        bodies: tuple[str, str] | None = None,
        distance: float | None = None,
        clearance: float | None = None,
    ) -> None:
        super().__init__(message)
        self.bodies, self.distance, self.clearance = bodies, distance, clearance


class PoorExcitationWarning(UserWarning):
    """A design's or plan's Y_L is poorly conditioned (cond above
    ``excite.excitation.solver.POOR_CONDITION``): the trajectory is safe, but some payload
    parameters will be poorly identified from it."""


class SmallMotionWarning(UserWarning):
    """A plan was scaled far down to pass its safety check: safe, but it may excite the payload
    little (``PlannedTrajectory.joint_scales`` says by how much, per joint)."""
