"""The arm's surroundings: a floor plane, boxes, and the safety margin kept from them.

Everything is in the robot's base frame (m, rad). The floor is the plane z = ``floor_z`` with
everything below it solid; by default the base's mounting plane z = 0. A box has a pose (centre
``position`` and orientation ``rpy``: roll, pitch, yaw in the URDF convention, R = Rz(yaw)
Ry(pitch) Rx(roll)) and a full ``size``. An environment file (JSON or YAML) holds the same
fields as :meth:`Environment.to_dict`::

    floor_z: 0.0          # m, z of the floor in the base frame; null: no floor (default 0.0)
    clearance: 0.02       # m, the margin every body keeps (default 0.02)
    boxes:                # default none
      - name: table       # optional (default box1, box2, ...)
        size: [1.2, 0.8, 0.05]      # full size x, y, z, m (each > 0)
        position: [0.6, 0.0, -0.1]  # centre, m (default 0 0 0)
        rpy: [0.0, 0.0, 0.3]        # rad (default 0 0 0)
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite.exceptions import InvalidValueError
from excite.robot.geometry import DEFAULT_CLEARANCE, rotation_from_rpy

Array = NDArray[np.float64]
FLOOR = "floor"
_ENV_KEYS = ("floor_z", "clearance", "boxes")
_BOX_KEYS = ("name", "size", "position", "rpy")


def _triple(value: Any, what: str, positive: bool = False) -> tuple[float, float, float]:
    """Three finite floats (each > 0 if ``positive``), or a one-line InvalidValueError."""
    kind = "positive numbers" if positive else "finite numbers"
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 3:
        raise InvalidValueError(f"{what} must be 3 {kind}, got {value!r}")
    if any(isinstance(v, bool) or not isinstance(v, int | float | np.number) for v in value):
        raise InvalidValueError(f"{what} must be 3 {kind}, got {value!r}")
    out = tuple(float(v) for v in value)
    if not all(np.isfinite(out)) or (positive and min(out) <= 0):
        raise InvalidValueError(f"{what} must be 3 {kind}, got {list(out)}")
    return out  # type: ignore[return-value]  # three entries, checked above


def _scalar(value: Any, what: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise InvalidValueError(f"{what} must be a number ({unit}), got {value!r}")
    if not np.isfinite(value):
        raise InvalidValueError(f"{what} must be finite, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Box:
    """A solid box: full ``size`` (3,) m, centre ``position`` (3,) m and orientation ``rpy``
    (3,) rad in the base frame; ``name`` names it in messages (default: set by the
    :class:`Environment`, box1, box2, ...)."""

    size: tuple[float, float, float]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""

    def __post_init__(self) -> None:
        label = f"box {self.name!r}" if self.name else "box"
        object.__setattr__(self, "size", _triple(self.size, f"{label} size (m)", positive=True))
        object.__setattr__(self, "position", _triple(self.position, f"{label} position (m)"))
        object.__setattr__(self, "rpy", _triple(self.rpy, f"{label} rpy (rad)"))
        if not isinstance(self.name, str):
            raise InvalidValueError(f"a box name must be text, got {self.name!r}")

    @property
    def rotation(self) -> Array:
        """Orientation (3, 3): box axes in the base frame."""
        return rotation_from_rpy(self.rpy)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (the environment file's box entry)."""
        return {
            "name": self.name,
            "size": list(self.size),
            "position": list(self.position),
            "rpy": list(self.rpy),
        }

    @classmethod
    def from_dict(cls, data: Any, what: str = "box") -> Box:
        """A box from an environment file's entry; one-line InvalidValueError naming ``what``."""
        if not isinstance(data, Mapping):
            raise InvalidValueError(
                f"{what} must be a mapping with {list(_BOX_KEYS)}, got {data!r}"
            )
        unknown = sorted(set(map(str, data)) - set(_BOX_KEYS))
        if unknown:
            raise InvalidValueError(
                f"{what} has unknown keys {unknown}; expected {list(_BOX_KEYS)}"
            )
        if "size" not in data:
            raise InvalidValueError(f"{what} needs a size: [x, y, z] in m")
        name = data.get("name", "")
        if not isinstance(name, str):
            raise InvalidValueError(f"{what} name must be text, got {name!r}")
        label = f"{what} ({name!r})" if name else what
        return cls(
            size=_triple(data["size"], f"{label} size (m)", positive=True),
            position=_triple(data.get("position", (0.0, 0.0, 0.0)), f"{label} position (m)"),
            rpy=_triple(data.get("rpy", (0.0, 0.0, 0.0)), f"{label} rpy (rad)"),
            name=name,
        )


@dataclass(frozen=True)
class Environment:
    """The floor (plane z = ``floor_z`` m in the base frame, solid below; None: none), solid
    ``boxes``, and ``clearance``, the margin (m, >= 0) every collision body keeps from them and
    from every other body it may hit."""

    floor_z: float | None = 0.0
    boxes: tuple[Box, ...] = ()
    clearance: float = DEFAULT_CLEARANCE

    def __post_init__(self) -> None:
        if self.floor_z is not None:
            object.__setattr__(self, "floor_z", _scalar(self.floor_z, "floor_z", "m"))
        clearance = _scalar(self.clearance, "clearance", "m")
        if clearance < 0:
            raise InvalidValueError(f"clearance must be >= 0 m, got {clearance:g}")
        object.__setattr__(self, "clearance", clearance)
        boxes = (self.boxes,) if isinstance(self.boxes, Box) else tuple(self.boxes)
        for box in boxes:
            if not isinstance(box, Box):
                raise InvalidValueError(f"boxes must be Box objects, got {box!r}")
        named = tuple(b if b.name else replace(b, name=f"box{k + 1}") for k, b in enumerate(boxes))
        names = [b.name for b in named]
        twice = sorted({n for n in names if names.count(n) > 1 or n == FLOOR})
        if twice:
            raise InvalidValueError(
                f"box names must be unique and not {FLOOR!r}; repeated: {twice}"
            )
        object.__setattr__(self, "boxes", named)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form: the environment file's content (see the module docstring)."""
        return {
            "floor_z": self.floor_z,
            "clearance": self.clearance,
            "boxes": [b.to_dict() for b in self.boxes],
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "environment") -> Environment:
        """The environment of a file's content; one-line InvalidValueError naming ``source``."""
        if not isinstance(data, Mapping):
            raise InvalidValueError(
                f"{source} must be a mapping with keys {list(_ENV_KEYS)}, got {type(data).__name__}"
            )
        unknown = sorted(set(map(str, data)) - set(_ENV_KEYS))
        if unknown:
            raise InvalidValueError(
                f"{source} has unknown keys {unknown}; expected {list(_ENV_KEYS)}"
            )
        boxes = data.get("boxes")
        boxes = [] if boxes is None else boxes  # 'boxes:' with nothing after it: none
        if not isinstance(boxes, list | tuple):
            raise InvalidValueError(f"{source}: boxes must be a list, got {boxes!r}")
        try:
            return cls(
                floor_z=data.get("floor_z", 0.0),
                clearance=data.get("clearance", DEFAULT_CLEARANCE),
                boxes=tuple(Box.from_dict(b, f"boxes[{k}]") for k, b in enumerate(boxes)),
            )
        except InvalidValueError as err:
            raise InvalidValueError(f"{source}: {err}") from err


def load_environment(path: str | Path) -> Environment:
    """An environment from a JSON (.json) or YAML (.yaml, .yml) file (schema: the module
    docstring); a one-line InvalidValueError for a missing, unreadable or invalid file."""
    file = Path(path)
    suffix = file.suffix.lower()
    if suffix not in (".json", ".yaml", ".yml"):
        raise InvalidValueError(f"an environment file must end in .json, .yaml or .yml, got {file}")
    try:
        text = file.read_text(encoding="utf-8-sig")  # a byte-order mark is not an error
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else err
        raise InvalidValueError(f"cannot read environment file {file}: {reason}") from err
    try:
        if suffix == ".json":
            data = json.loads(text)
        else:
            data = _yaml_load(text)
    except (ValueError, ImportError) as err:  # json.JSONDecodeError is a ValueError
        raise InvalidValueError(f"cannot parse environment file {file}: {_one_line(err)}") from err
    except Exception as err:  # yaml.YAMLError and its many subclasses
        raise InvalidValueError(f"cannot parse environment file {file}: {_one_line(err)}") from err
    return Environment.from_dict({} if data is None else data, f"environment file {file}")


# YAML 1.2's floats: PyYAML (YAML 1.1) reads 5e-3 or 1e300, without a dot, as text
_YAML_FLOAT = r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?$"


def _yaml_load(text: str) -> Any:
    """YAML's safe load, numbers such as 5e-3 read as numbers."""
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        pass

    Loader.add_implicit_resolver(
        "tag:yaml.org,2002:float", re.compile(_YAML_FLOAT), list("-+0123456789.")
    )
    return yaml.load(text, Loader=Loader)


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())
