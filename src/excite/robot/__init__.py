"""Robot models: the frozen description, built-in robots and URDF loading."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

from excite.exceptions import InvalidTypeError, RobotModelError
from excite.robot.builtin import BUILTIN_ROBOTS, DEFAULT_ROBOT
from excite.robot.model import RobotModel, check_q0
from excite.robot.urdf import load_urdf


def load_robot(
    name_or_path: str | Path = DEFAULT_ROBOT,
    base_link: str | None = None,
    tip_link: str | None = None,
    lock_joints: Iterable[str] | Mapping[str, float] = (),
    srdf: str | Path | None = None,
) -> RobotModel:
    """A built-in robot by name (see :data:`BUILTIN_ROBOTS`) or a robot loaded from a URDF path
    (then ``base_link``, ``tip_link``, ``lock_joints`` and ``srdf`` are those of
    :func:`load_urdf`)."""
    key = str(name_or_path)
    if key.lower() in BUILTIN_ROBOTS:
        if base_link or tip_link or lock_joints or srdf:
            raise RobotModelError(
                f"{key!r} is a built-in robot: base/tip links, locked joints and an SRDF apply "
                "to URDF files"
            )
        return BUILTIN_ROBOTS[key.lower()]()
    if key.lower().endswith(".urdf") or Path(key).exists():
        return load_urdf(key, base_link, tip_link, lock_joints, srdf=srdf)
    raise RobotModelError(
        f"unknown robot {key!r}: use one of {sorted(BUILTIN_ROBOTS)} or a path to a .urdf file"
    )


def as_robot(robot: RobotModel | str | Path, name: str = "model") -> RobotModel:
    """``robot`` itself, or the robot :func:`load_robot` gives for a built-in name or a URDF
    path; InvalidTypeError for anything else (named ``name``)."""
    if isinstance(robot, RobotModel):
        return robot
    if isinstance(robot, str | Path):
        return load_robot(robot)
    raise InvalidTypeError(
        f"{name} must be a RobotModel, a built-in robot's name or a URDF path, got "
        f"{type(robot).__name__}"
    )


__all__ = [
    "BUILTIN_ROBOTS",
    "DEFAULT_ROBOT",
    "RobotModel",
    "as_robot",
    "check_q0",
    "load_robot",
    "load_urdf",
]
