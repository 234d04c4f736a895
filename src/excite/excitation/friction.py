"""The ``'friction'`` design criterion: criterion ``'noise'`` for an estimate that identifies
each joint's viscous and Coulomb friction alongside the payload (``excite estimate
--friction``).

With friction estimated too, the rows of joint i gain two columns, w_i dq_i and
w_i tanh(dq_i / s) (w: the noise weights of ``excitation.weighting``), and what is left to
identify phi is the Schur complement of those columns in the information,

    S = sum_i Y_i^T P_i Y_i,   P_i = I - A_i (A_i^T A_i)^-1 A_i^T,

with Y_i (N, 10) joint i's rows of the weighted, column-scaled Y_L and A_i (N, 2) its friction
columns: phi's information with the friction it is confused with taken out. The criterion is
-log det S. A trajectory good for ``'noise'`` can be poor for it: a payload moment whose torque
on a wrist looks like that joint's viscous friction is lost when friction is estimated. The
gradient is exact: dF/dY_i = -2 P_i Y_i S^-1 and dF/dA_i = 2 P_i Y_i S^-1 Y_i^T A_i
(A_i^T A_i)^-1. S and its singular values come from P_i Y_i, not from the difference of two
Grams, which loses every digit when S is nearly singular.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from excite._jit import kernel_array
from excite.excitation._kernels import friction_columns_kernel

Array = NDArray[np.float64]
# rad/s: the Coulomb column's smoothing in the criterion. The estimator's is sharper (0.01,
# excite.estimation.from_logs.FRICTION_SMOOTHING); a sharper one here only makes the criterion
# jump where a sample's velocity crosses zero, without changing the information it measures.
SMOOTHING = 0.05


@dataclass(frozen=True, eq=False)
class FrictionColumns:
    """The friction columns A (n, N, 2) of each joint's rows at one trajectory (weighted by the
    rows' noise weights), their Gram inverses C (n, 2, 2) and dA/d(dq) / w (n, N, 2)."""

    a: Array
    c: Array
    slope: Array

    @classmethod
    def at(cls, w: Array, dq: Array) -> FrictionColumns:
        """The columns at noise weights w and velocities dq (n, N) each, in one compiled
        loop (a joint at rest has no columns: C 0 there)."""
        return cls(*friction_columns_kernel(kernel_array(w), kernel_array(dq), SMOOTHING))

    def projected(self, y: Array) -> Array:
        """Z (n, N, 10): each joint's rows of the weighted, column-scaled Y_L as y (10, n, N)
        with its friction columns projected out, P_i Y_i; S = Z^T Z, accurate (unlike the
        difference of two Grams) also when S is nearly singular."""
        yt = y.transpose(1, 2, 0)  # (n, N, 10): Y_i
        return np.asarray(yt - self.a @ (self.c @ (self.a.transpose(0, 2, 1) @ yt)))

    def gradients(self, y: Array, z_inverse: Array) -> tuple[Array, Array]:
        """dF/dy (10, n, N) and dF/dA (n, N, 2) of F = -log det S at y (10, n, N), from
        ``z_inverse`` = Z S^-1 (n, N, 10)."""
        grad_y = -2.0 * z_inverse  # (n, N, 10)
        cross = y.transpose(1, 0, 2) @ self.a  # Y_i^T A_i (n, 10, 2)
        grad_a = -grad_y @ cross @ self.c
        return grad_y.transpose(2, 0, 1), grad_a
