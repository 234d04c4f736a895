"""Exceptions raised by excite. Every error a user can cause derives from ExciteError."""

from __future__ import annotations


class ExciteError(Exception):
    """Root of all errors raised by excite on bad input or failed work."""


class ShapeError(ExciteError, ValueError):
    """An array argument has the wrong shape."""


class InvalidValueError(ExciteError, ValueError):
    """An argument holds NaN, inf, or a value outside its allowed range."""


class RobotModelError(ExciteError, ValueError):
    """A robot description is malformed or physically impossible."""


class URDFError(RobotModelError):
    """A URDF file is missing, malformed or not a serial chain."""


class PhysicalConsistencyError(ExciteError, ValueError):
    """Inertial parameters violate physics (negative mass, inertia not PSD, ...)."""


class InfeasibleLimitsError(ExciteError, ValueError):
    """Motion limits leave no room to move (e.g. q0 at or beyond a joint limit)."""
