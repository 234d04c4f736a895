"""The feasible set of Problem 1, (14)-(18), in the solver's variables, built once per robot.

A :class:`FeasibleSet` fixes the robot, the spec, the limits and the amplitude layout; per start
q0 it gives the bounds, and for any batch of amplitude vectors the projection of Remark 2. The
design solver, the dataset, the planner and evaluation all go through it, so a constraint is
written once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._jit import kernel_array
from excite._validation import require_type
from excite.exceptions import InvalidValueError
from excite.robot.model import RobotModel
from excite.trajectory.constraints import (
    Bounds,
    Limits,
    constraint_weights,
    equality_matrix,
    joint_bounds,
    static_bounds,
)
from excite.trajectory.fourier import Amplitudes, TrajectorySpec
from excite.trajectory.projection import (
    EqualityMethod,
    equality_projector,
    group_rhs,
    project_vectors,
)

Array = NDArray[np.float64]
CONSTRAINT_NAMES = ("range (14)", "velocity (15)", "acceleration (16)")


class FeasibleSet:
    """(14)-(18) for one robot, spec and limits, on x = [A (P), B (P)], P = K amplitude pairs
    shared by all joints or n K per joint (``per_joint``)."""

    def __init__(
        self,
        model: RobotModel,
        spec: TrajectorySpec | None = None,
        limits: Limits | None = None,
        per_joint: bool = False,
    ) -> None:
        self.model = require_type(model, RobotModel, "model")
        self.spec = require_type(spec, (TrajectorySpec, type(None)), "spec") or TrajectorySpec()
        self.limits = require_type(limits, (Limits, type(None)), "limits") or Limits()
        self.per_joint = bool(require_type(per_joint, (bool, np.bool_), "per_joint"))
        self.groups = model.n_joints if per_joint else 1
        self.pairs = self.groups * self.spec.n_harmonics
        self.n_variables = 2 * self.pairs
        self._static = static_bounds(model, self.limits)
        self._weights = kernel_array(constraint_weights(self.spec).T)  # (K, 3)
        zero_acc = self.limits.zero_initial_acceleration
        fixed, k = (3 if zero_acc else 2), self.spec.n_harmonics
        if 2 * k <= fixed:
            start = "q(0) = q0, dq(0) = 0" + (" and ddq(0) = 0" if zero_acc else "")
            raise InvalidValueError(
                f"{k} harmonic leaves no motion: {start} are {fixed} conditions on its {2 * k} "
                "amplitudes per joint; use at least 2 harmonics (Table I: 3)"
            )
        self._projectors = {
            m: equality_projector(self.spec, m, zero_acc) for m in ("paper", "euclidean")
        }

    @property
    def layout(self) -> int | None:
        """n for per-joint amplitudes, None for shared ones (``Amplitudes.from_vector``)."""
        return self.model.n_joints if self.per_joint else None

    def amplitudes(self, x: ArrayLike) -> Amplitudes:
        """The amplitudes of solver variables x (n_variables,)."""
        return Amplitudes.from_vector(x, self.spec.n_harmonics, self.layout)

    def bounds(self, q0: ArrayLike) -> Bounds:
        """The bounds for start q0 (n,), rad (see :func:`joint_bounds`)."""
        return joint_bounds(self.model, q0, self.limits, self._static)

    def project(
        self,
        x: ArrayLike,
        bounds: Bounds | None,
        method: EqualityMethod = "paper",
        allow_up: bool = True,
    ) -> Array:
        """Remark 2 for one vector x (n_variables,) or a batch (c, n_variables); bounds None:
        the projection onto (17)-(18) alone, unscaled."""
        xs = np.asarray(x, dtype=float)
        out = project_vectors(
            np.atleast_2d(xs),
            self._weights,
            self.groups,
            self._projectors[method],
            group_rhs(bounds, self.per_joint),
            allow_up,
        )
        return out[0] if xs.ndim == 1 else out

    def scale_joints(self, xs: ArrayLike, scales: ArrayLike) -> Array:
        """Each joint's amplitudes of xs (c, n_variables) times its scale (c, n): the motion
        q(t) - q0 of joint i times scales[:, i], which keeps (17)-(18) and, for scales in
        [0, 1], (14)-(16). Per-joint amplitudes only."""
        if not self.per_joint:
            raise InvalidValueError("per-joint scales need per-joint amplitudes")
        per_pair = np.repeat(np.asarray(scales, dtype=float), self.spec.n_harmonics, axis=-1)
        return np.asarray(xs, dtype=float) * np.concatenate([per_pair, per_pair], axis=-1)

    def radii(self, x: Array) -> Array:
        """True radii sqrt(A_k^2 + B_k^2) of the amplitude pairs, (P,)."""
        return np.hypot(x[: self.pairs], x[self.pairs :])

    def inequalities(self, bounds: Bounds) -> tuple[Array, Array, list[str]]:
        """(14)-(16) as ``rows @ radii(x) <= rhs``: rows (r, P), rhs (r,) and a name per row
        (with the joint when per joint); infinite bounds give no row."""
        k, weights = self.spec.n_harmonics, constraint_weights(self.spec)
        rhs_groups = group_rhs(bounds, self.per_joint)  # (groups, 3)
        rows, values, names = [], [], []
        for c, name in enumerate(CONSTRAINT_NAMES):
            for g in range(self.groups):
                if np.isfinite(rhs_groups[g, c]):
                    row = np.zeros(self.pairs)
                    row[g * k : (g + 1) * k] = weights[c]
                    rows.append(row)
                    values.append(rhs_groups[g, c])
                    names.append(name if self.groups == 1 else f"{name} joint {g + 1}")
        return np.array(rows).reshape(-1, self.pairs), np.array(values), names

    def equalities(self) -> Array:
        """(17)-(18) (and ddq(0) = 0 when the limits ask for it) as ``rows @ x = 0``,
        (m * groups, n_variables)."""
        one = equality_matrix(self.spec, self.limits.zero_initial_acceleration)  # on [A; B]
        k, p = self.spec.n_harmonics, self.pairs
        rows = []
        for g in range(self.groups):
            for row in one:
                full = np.zeros(2 * p)
                full[g * k : (g + 1) * k] = row[:k]
                full[p + g * k : p + (g + 1) * k] = row[k:]
                rows.append(full)
        return np.array(rows)
