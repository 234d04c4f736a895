"""The settings a data set is made with, as one typed, versioned record.

:class:`DatasetSettings` is written into the store's ``meta`` table by :meth:`~DatasetSettings.
to_meta` and read back by :meth:`~DatasetSettings.from_meta`, nowhere else; model files carry
the same record. Two runs with equal settings produce the same rows, which is what makes
resuming a store safe.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_count, require_type
from excite.dataset.sampling import SAMPLERS, Sampler
from excite.exceptions import ExciteError, InvalidValueError, StoreError
from excite.excitation.solver import SolverSettings
from excite.robot.builtin import with_builtin_collision
from excite.robot.model import RobotModel
from excite.trajectory.constraints import Limits
from excite.trajectory.fourier import TrajectorySpec

Array = NDArray[np.float64]
PAPER_REGION = (-np.pi / 4, np.pi / 4)  # Table I: Q = [-pi/4, pi/4]^n


def amplitude_names(n_harmonics: int, n_joints: int | None) -> tuple[str, ...]:
    """A_k, B_k (shared) or A_<joint>_<k>, B_<joint>_<k> (per joint), in solver-vector order."""
    if n_joints is None:
        return (
            *(f"A_{k + 1}" for k in range(n_harmonics)),
            *(f"B_{k + 1}" for k in range(n_harmonics)),
        )
    return tuple(
        f"{ab}_{j + 1}_{k + 1}" for ab in "AB" for j in range(n_joints) for k in range(n_harmonics)
    )


def joint_limit_region(model: RobotModel, limits: Limits) -> Array:
    """The default start region Q, (n, 2) rad: per joint [lo + q-bar, hi - q-bar], so that every
    sampled q0 can host the trajectory's range; where that is wider than one turn (joints with
    wide or no limits), the turn of it nearest [-pi, pi]. Raises naming a joint whose range is
    too narrow for its q-bar."""
    n = model.n_joints
    q_range = np.broadcast_to(np.asarray(limits.q_range, dtype=float), (n,))
    low, high = model.q_min + q_range, model.q_max - q_range
    narrow = high <= low
    if narrow.any():
        i = int(np.argmax(narrow))
        unit = "m" if model.prismatic[i] else "rad"
        raise InvalidValueError(
            f"joint {model.joint_names[i]!r} has range [{model.q_min[i]:.4g}, "
            f"{model.q_max[i]:.4g}] {unit}, too narrow for a motion of +-{q_range[i]:.4g} {unit}: "
            "give a smaller q-range (it may be one value per joint) or a start region"
        )
    wide = high - low > 2 * np.pi
    centre = np.clip(0.0, low + np.pi, high - np.pi)  # the turn's centre: 0 where it can be
    low = np.where(wide, centre - np.pi, low)
    high = np.where(wide, centre + np.pi, high)
    return np.column_stack([low, high])


def check_region_in_limits(model: RobotModel, region: ArrayLike) -> None:
    """Raises InvalidValueError for a region that :func:`as_region` refuses, or naming the first
    joint whose start region, rad, reaches outside its joint limits: every q0 drawn there would
    be refused."""
    box = np.asarray(as_region(region, model.n_joints))
    outside = (box[:, 0] < model.q_min) | (box[:, 1] > model.q_max)
    if outside.any():
        i = int(np.argmax(outside))
        raise InvalidValueError(
            f"the start region of joint {model.joint_names[i]!r}, [{box[i, 0]:.6g}, "
            f"{box[i, 1]:.6g}] rad, reaches outside its limits [{model.q_min[i]:.6g}, "
            f"{model.q_max[i]:.6g}]: give a region inside them (or none: one from the limits)"
        )


def as_region(region: ArrayLike, n_joints: int) -> tuple[tuple[float, float], ...]:
    """A start region as n (low, high) pairs, rad, from one pair for all joints or one per
    joint; InvalidValueError unless every low < high, both finite."""
    try:
        box = np.asarray(region, dtype=float)
        box = np.broadcast_to(box, (n_joints, 2)) if box.shape in ((2,), (1, 2)) else box
    except (TypeError, ValueError) as err:
        raise InvalidValueError(f"region must be numbers, got {region!r}") from err
    if box.shape != (n_joints, 2):
        raise InvalidValueError(
            f"region must be (low, high) or one (low, high) per joint ({n_joints}), "
            f"got shape {box.shape}"
        )
    bad = ~(np.isfinite(box).all(axis=1) & (box[:, 0] < box[:, 1]))
    if bad.any():
        i = int(np.argmax(bad))
        raise InvalidValueError(
            f"region of joint {i + 1} must have low < high, got {box[i].tolist()}"
        )
    return tuple((float(lo), float(hi)) for lo, hi in box)


@dataclass(frozen=True, eq=False)
class DatasetSettings:
    """Everything that determines a data set's rows besides their count.

    robot: the robot model (stored in full, so that a data set or model file needs no URDF).
    spec, limits, solver: how each Problem 1 is posed and solved. seed: the data set's seed
    (instance i draws from (seed, i)). sampler: how q0 is drawn from ``region``, the start
    region: one (low, high) pair per joint, rad (default: from the joint limits, see
    :func:`joint_limit_region`).
    """

    robot: RobotModel
    spec: TrajectorySpec
    limits: Limits
    solver: SolverSettings
    seed: int
    sampler: Sampler = "uniform"
    region: ArrayLike | None = None

    def __post_init__(self) -> None:
        for name, kind in (
            ("robot", RobotModel),
            ("spec", TrajectorySpec),
            ("limits", Limits),
            ("solver", SolverSettings),
        ):
            require_type(getattr(self, name), kind, name)
        if self.sampler not in SAMPLERS:
            raise InvalidValueError(f"unknown sampler {self.sampler!r}; use one of {SAMPLERS}")
        region = joint_limit_region(self.robot, self.limits) if self.region is None else self.region
        object.__setattr__(self, "region", as_region(region, self.robot.n_joints))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, DatasetSettings) and self.to_meta() == other.to_meta()

    __hash__ = None  # type: ignore[assignment]  # holds arrays: not hashable

    @property
    def robot_hash(self) -> str:
        return self.robot.content_hash

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    @property
    def box(self) -> Array:
        """The start region as an array (n, 2), rad."""
        return np.array(self.region, dtype=float)

    @property
    def amplitude_columns(self) -> tuple[str, ...]:
        """The store's amplitude columns, in solver-vector order."""
        layout = self.n_joints if self.solver.per_joint else None
        return amplitude_names(self.spec.n_harmonics, layout)

    def to_meta(self) -> dict[str, Any]:
        """JSON-able entries of the store's (and a model file's) metadata; ``safety`` records
        what the limits' safety settings mean for this robot (``Limits.safety``), derived from
        the rest and ignored when read back."""
        return {
            "robot": self.robot.name,
            "robot_hash": self.robot_hash,
            "n_joints": self.n_joints,
            "joint_names": list(self.robot.joint_names),
            "payload_frame": self.robot.payload_frame,
            "robot_model": self.robot.to_dict(),
            "spec": self.spec.to_dict(),
            "limits": self.limits.to_dict(),
            "safety": self.limits.safety(self.robot),
            "solver": self.solver.to_dict(),
            "seed": self.seed,
            "sampler": self.sampler,
            "region": self.box.tolist(),
            "amplitude_columns": list(self.amplitude_columns),
        }

    @classmethod
    def from_meta(cls, meta: dict[str, Any]) -> DatasetSettings:
        """Inverse of :meth:`to_meta`; a missing or malformed entry raises StoreError."""
        try:
            # a built-in robot stored before it had collision bodies gets them back (same hash)
            robot = with_builtin_collision(RobotModel.from_dict(meta["robot_model"]))
            settings = cls(
                robot=robot,
                spec=TrajectorySpec(**meta["spec"]),
                limits=Limits.from_dict(meta["limits"]),
                solver=SolverSettings.from_dict(meta["solver"]),
                seed=as_count(meta["seed"], "seed"),
                sampler=meta["sampler"],
                region=meta["region"],
            )
        except (KeyError, TypeError, ValueError, ExciteError) as err:
            raise StoreError(f"data-set settings are damaged or incomplete: {err}") from err
        if robot.content_hash != meta.get("robot_hash"):
            raise StoreError(
                "data-set settings are damaged: the robot model does not match its hash"
            )
        if list(settings.amplitude_columns) != list(meta.get("amplitude_columns", [])):
            raise StoreError("data-set settings are damaged: amplitude columns do not match")
        return settings
