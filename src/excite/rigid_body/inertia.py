"""Inertial parameters of a rigid body and the paper's 10-vector phi (eq. 2-3).

phi = [Ixx Ixy Ixz Iyy Iyz Izz, m px, m py, m pz, m] with the inertia taken about the origin
of the body's joint frame and expressed in that frame (eq. 2). Physical consistency follows
Wensing, Kim and Slotine, "Linear matrix inequalities for physically consistent inertial
parameter identification", IEEE RA-L 2017 (pseudo-inertia PSD).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array, frozen_float_array
from excite.exceptions import PhysicalConsistencyError
from excite.rigid_body.spatial import inertia_from_vector, vector_from_inertia

Array = NDArray[np.float64]


def _steiner(mass: float | Array, com: Array) -> Array:
    """Parallel-axis term m (|c|^2 I - c c^T), shape (..., 3, 3)."""
    c = np.asarray(com)
    outer = c[..., :, None] * c[..., None, :]
    sq = np.einsum("...i,...i->...", c, c)[..., None, None]
    return np.asarray(mass)[..., None, None] * (sq * np.eye(3) - outer)


MOMENT_TOL = 1e-9  # relative to the largest principal moment: rounding, not physics


@dataclass(frozen=True, eq=False)
class InertialParameters:
    """A rigid body's mass (kg), centre of mass (m, shape (3,)) and inertia about the COM
    (kg m^2, shape (3, 3)), all expressed in one frame (for a payload: the last joint frame).

    Checked on construction: finite values, m >= 0, a symmetric inertia that is positive
    semidefinite with principal moments satisfying the triangle inequality (as every rigid
    body's do). :meth:`unchecked` skips the last two, for estimates and published data that
    may violate them."""

    mass: float
    com: Array
    inertia_com: Array

    def __post_init__(self) -> None:
        self._set_checked(physical=True)

    def _set_checked(self, physical: bool) -> None:
        mass = float(as_float_array(self.mass, "mass", ()))
        if mass < 0:
            raise PhysicalConsistencyError(f"mass must be >= 0 kg, got {mass:g}")
        com = frozen_float_array(self.com, "com", (3,))
        inertia = frozen_float_array(self.inertia_com, "inertia_com", (3, 3))
        if not np.allclose(inertia, inertia.T, rtol=1e-9, atol=1e-12):
            raise PhysicalConsistencyError("inertia_com must be symmetric")
        if physical:
            _check_moments(inertia)
        for field, value in (("mass", mass), ("com", com), ("inertia_com", inertia)):
            object.__setattr__(self, field, value)

    @classmethod
    def unchecked(cls, mass: float, com: ArrayLike, inertia_com: ArrayLike) -> InertialParameters:
        """The body without the positive-semidefinite and triangle-inequality checks: for
        estimates (ordinary least squares may violate them; ``consistency_violations`` says
        how) and published parameters that do."""
        body = object.__new__(cls)
        for field, value in (("mass", mass), ("com", com), ("inertia_com", inertia_com)):
            object.__setattr__(body, field, value)
        body._set_checked(physical=False)
        return body

    @classmethod
    def from_phi(cls, phi: ArrayLike, check: bool = True) -> InertialParameters:
        """Inverse of :meth:`to_phi`; phi (10,) in the paper's order (eq. 2). Needs m > 0;
        ``check=False``: see :meth:`unchecked`."""
        p = as_float_array(phi, "phi", (10,))
        mass = p[9]
        if mass <= 0.0:
            raise PhysicalConsistencyError(f"phi has mass {mass:g} kg; a COM needs m > 0")
        com = p[6:9] / mass
        inertia_com = inertia_from_vector(p[:6]) - _steiner(mass, com)
        return cls(mass, com, inertia_com) if check else cls.unchecked(mass, com, inertia_com)

    @classmethod
    def point_mass(cls, mass: float, com: ArrayLike) -> InertialParameters:
        """A point mass (kg) at ``com`` (m, shape (3,))."""
        return cls(mass, np.asarray(com, dtype=float), np.zeros((3, 3)))

    @classmethod
    def box(
        cls, mass: float, size: ArrayLike, com: ArrayLike = (0.0, 0.0, 0.0)
    ) -> InertialParameters:
        """A solid box of ``mass`` (kg) and edge lengths ``size`` (m, (3,)), axes aligned."""
        a, b, c = as_float_array(size, "size", (3,))
        if min(a, b, c) < 0:
            raise PhysicalConsistencyError(f"box size must be >= 0 m, got {[a, b, c]}")
        diag = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
        return cls(mass, np.asarray(com, dtype=float), np.diag(diag))

    def to_phi(self) -> Array:
        """phi (10,): inertia about the frame origin, first moments, mass (eq. 2)."""
        inertia_origin = self.inertia_com + _steiner(self.mass, self.com)
        return np.concatenate(
            [vector_from_inertia(inertia_origin), self.mass * self.com, [self.mass]]
        )

    def transformed(self, rotation: ArrayLike, translation: ArrayLike) -> InertialParameters:
        """Express the body in a parent frame: ``x_parent = rotation @ x_self + translation``.

        Use it to move a payload given in a tool frame into the last joint frame, with the
        tool frame's pose (rotation (3, 3), translation (3,) m) in the joint frame.
        """
        rot = as_float_array(rotation, "rotation", (3, 3))
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            raise PhysicalConsistencyError("rotation must be a proper rotation matrix")
        trans = as_float_array(translation, "translation", (3,))
        # a rigid motion keeps whatever consistency the body has: no new check
        return InertialParameters.unchecked(
            self.mass, rot @ self.com + trans, rot @ self.inertia_com @ rot.T
        )

    def __repr__(self) -> str:
        com = np.array2string(self.com, precision=4)
        diag = np.array2string(np.diag(self.inertia_com), precision=5)
        return (
            f"InertialParameters(mass={self.mass:.4g} kg, com={com} m, diag(I_com)={diag} kg m^2)"
        )


def _check_moments(inertia: Array) -> None:
    """PhysicalConsistencyError unless the inertia (3, 3) is positive semidefinite and its
    principal moments satisfy the triangle inequality (within MOMENT_TOL)."""
    moments = np.linalg.eigvalsh(inertia)
    tol = MOMENT_TOL * max(float(np.abs(moments).max()), 1e-12)
    if moments[0] < -tol:
        raise PhysicalConsistencyError(
            f"inertia_com is not positive semidefinite (principal moments {moments.tolist()} "
            "kg m^2)"
        )
    if moments[0] + moments[1] < moments[2] - tol:
        raise PhysicalConsistencyError(
            f"inertia_com's principal moments {moments.tolist()} kg m^2 violate the triangle "
            "inequality (j1 + j2 >= j3): no rigid body has them"
        )


def pseudo_inertia(phi: ArrayLike) -> Array:
    """4x4 pseudo-inertia matrix [[Sigma, h], [h^T, m]] of phi (..., 10) (Wensing et al. 2017)."""
    p = np.asarray(phi, dtype=float)
    inertia = inertia_from_vector(p[..., :6])
    trace = np.trace(inertia, axis1=-2, axis2=-1)[..., None, None]
    out = np.zeros((*p.shape[:-1], 4, 4))
    out[..., :3, :3] = 0.5 * trace * np.eye(3) - inertia
    out[..., :3, 3] = p[..., 6:9]
    out[..., 3, :3] = p[..., 6:9]
    out[..., 3, 3] = p[..., 9]
    return out


def consistency_violations(phi: ArrayLike, tol: float = 1e-9) -> list[str]:
    """Names of the physical-consistency conditions that phi (10,) violates; empty if none.

    Checked: m > 0; inertia about the COM positive semidefinite; triangle inequalities of its
    principal moments; pseudo-inertia positive semidefinite. ``tol`` is relative to the
    largest principal moment (or the mass for the pseudo-inertia).
    """
    p = as_float_array(phi, "phi", (10,))
    mass = p[9]
    if mass <= 0.0:
        return ["mass must be positive"]
    problems = []
    body = InertialParameters.from_phi(p, check=False)
    moments = np.linalg.eigvalsh(body.inertia_com)
    # Relative to the body's inertia about the frame origin too, so that a near-point mass
    # (moments ~ 0) on the boundary is not flagged for rounding errors.
    scale = max(float(np.max(np.abs(moments))), float(np.trace(inertia_from_vector(p[:6]))), 1e-300)
    if moments[0] < -tol * scale:
        problems.append("inertia about the COM must be positive semidefinite")
    j1, j2, j3 = moments
    if j1 + j2 < j3 - tol * scale:
        problems.append("principal moments must satisfy the triangle inequality")
    eig = np.linalg.eigvalsh(pseudo_inertia(p))
    if eig[0] < -tol * max(float(np.max(np.abs(eig))), 1e-300):
        problems.append("pseudo-inertia must be positive semidefinite")
    return problems


def check_physical_consistency(phi: ArrayLike, name: str = "phi", tol: float = 1e-9) -> Array:
    """Return phi (10,) as an array if it is physically consistent, else raise naming why."""
    problems = consistency_violations(phi, tol)
    if problems:
        raise PhysicalConsistencyError(
            f"{name} is not physically consistent: " + "; ".join(problems)
        )
    return np.asarray(phi, dtype=float)
