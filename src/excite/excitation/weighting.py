"""The noise weighting of the ``'noise'`` design criterion: Y_L as the estimator sees it.

The estimator weights each torque sample by the noise it expects there, sigma_j(t) = a_j +
b_j |tau'_j(t)| (``excite.estimation.noise``): under the paper's noise (1 % of |tau'|) a UR5e's
shoulder samples are ~200x noisier than its wrist samples, yet the paper's criterion counts
every row of Y_L alike. The design criterion ``'noise'`` takes the criterion of

    diag(w) Y_L D,   w_j(t) = 1 / sigma_j(t),   sigma_j(t) = sqrt(a_j^2 + (b tau'_j(t))^2),

with tau' the arm's torques carrying a nominal payload along the trajectory (the smooth
sqrt(a^2 + (b tau)^2) in place of a + b |tau|, so the criterion has a gradient everywhere) and
D the parameter scales of a payload of that mass and size (the footnote-1 column scaling):
the information of the parameters' *relative* errors, inertia included, at that noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite._jit import ensure_warm, kernel_array
from excite.dynamics.inverse import motion_subspaces
from excite.dynamics.regressor import kernel_arrays
from excite.excitation import _kernels
from excite.rigid_body.inertia import InertialParameters
from excite.robot.model import RobotModel

Array = NDArray[np.float64]
RELATIVE_NOISE = 0.01  # b: the paper's 1 % of |tau'|
FLOOR = 1e-3  # a_j / (b tau_max_j): the noise floor, relative to the joint's effort limit
FLOOR_UNLIMITED = 0.01  # a_j / b, N m, for a joint without a finite effort limit (a UR5e
# wrist's floor is 0.028 N m / b: weights stay below ~1e4 where a torque crosses zero)
NOMINAL_SIZE = 0.1  # m: the nominal payload's size (its column scales: m, m r, m r^2, r = size/2)


@dataclass(frozen=True)
class NoiseWeighting:
    """Row weights 1/sigma_j(t) and column scales of the ``'noise'`` criterion.

    floor: a_j (n,), N m; relative: b; payload: the nominal payload's phi (10,), carried in the
    torques tau'; scale: the column scales D (10,) in phi order.
    """

    floor: Array
    relative: float
    payload: Array
    scale: Array

    @classmethod
    def for_model(cls, model: RobotModel) -> NoiseWeighting:
        """The weighting for ``model``: the paper's relative noise, a floor of FLOOR of each
        effort limit (FLOOR_UNLIMITED N m for a joint without one, times b), and a nominal
        payload of half the rated payload (1 kg if not rated), a solid cube of NOMINAL_SIZE
        sitting on the flange (its centre half that along z)."""
        tau_max = np.asarray(model.tau_max, dtype=float)
        floor = RELATIVE_NOISE * np.where(np.isfinite(tau_max), FLOOR * tau_max, FLOOR_UNLIMITED)
        rated = float(model.rated_payload)
        mass = 0.5 * rated if np.isfinite(rated) and rated > 0 else 1.0
        side = NOMINAL_SIZE
        payload = InertialParameters.box(mass, [side] * 3, [0.0, 0.0, 0.5 * side]).to_phi()
        r = 0.5 * side
        scale = np.array([mass * r * r] * 6 + [mass * r] * 3 + [mass])
        return cls(floor, RELATIVE_NOISE, payload, scale)


class RowWeights:
    """w = 1/sigma (n, N) along a trajectory and the pull-back of dF/dw to the states."""

    def __init__(self, model: RobotModel, weighting: NoiseWeighting) -> None:
        ensure_warm("excite.excitation.torque", _kernels.arm_torques_kernel)
        self.weighting = weighting
        self._args = (
            *kernel_arrays(model),
            kernel_array(motion_subspaces(model)),
            kernel_array(model.link_phi, dtype=float),
            kernel_array(weighting.payload[None, :]),
        )
        self._reverse_args = self._args[5:]  # what the reverse pass needs besides the forward's
        self._floor_sq = kernel_array(weighting.floor[:, None] ** 2)

    def weights(self, q: Array, dq: Array, ddq: Array) -> tuple[Array, Array, tuple[Array, ...]]:
        """w (n, N) at states (n, N) each, dw/dtau' (n, N), and the torques' forward pass
        there (for :meth:`pull_back`)."""
        tau, state = _kernels.arm_torques_state_kernel(*self._args, q, dq, ddq)
        w, dw = _kernels.row_weights(tau[0], self._floor_sq, self.weighting.relative)
        return w, dw, state

    def eigenvalues(
        self,
        xs: Array,
        gather: Array,
        basis: Array,
        q0: Array,
        scale: Array,
        friction_smoothing: float = 0.0,
        gram_min: float = 0.0,
    ) -> tuple[Array, NDArray[np.bool_]]:
        """The eigenvalues (c, 10), descending, of the Gram of the weighted Y_L with columns
        scaled by ``scale`` (10,), for each row of solver variables xs (c, n_variables) of an
        objective's ``gather``, ``basis`` and ``q0``: one compiled call for a batch. With a
        ``friction_smoothing`` > 0 (rad/s), of criterion 'friction''s S instead. And (c,):
        where they are the accurate squared singular values of the weighted Y_L instead, as
        the Gram's lambda_min / lambda_max is below ``gram_min``."""
        return _kernels.weighted_eigenvalues_kernel(  # type: ignore[no-any-return]
            *self._criterion_args(friction_smoothing), xs, gather, basis, q0, scale,
            float(gram_min),
        )  # fmt: skip

    def gradient(
        self,
        x: Array,
        gather: Array,
        basis: Array,
        q0: Array,
        scale: Array,
        friction_smoothing: float = 0.0,
        gram_min: float = 0.0,
    ) -> tuple[Array, Array, bool]:
        """For solver variables x (n_variables,) of an objective's ``gather``, ``basis`` and
        ``q0``: the eigenvalues (10,) of :meth:`eigenvalues`' matrix, the gradient (n_variables,)
        of -log det of it and True, in one compiled call; (eigenvalues, zeros, False) where
        its lambda_min / lambda_max is at most ``gram_min`` (too ill-conditioned for the
        kernel's Gram route)."""
        return _kernels.weighted_gradient_kernel(  # type: ignore[no-any-return]
            *self._criterion_args(friction_smoothing), x, gather, basis, q0, scale,
            float(gram_min),
        )  # fmt: skip

    def _criterion_args(self, friction_smoothing: float) -> tuple[Any, ...]:
        """The weighted criteria kernels' leading arguments: the arm, its payload, the noise
        model and the friction columns' smoothing (0: none)."""
        return (*self._args, self._floor_sq, self.weighting.relative, float(friction_smoothing))

    def pull_back(
        self, dq: Array, ddq: Array, state: tuple[Array, ...], tau_bar: Array
    ) -> tuple[Array, Array, Array]:
        """The gradients of sum(tau_bar * tau') (tau_bar (n, N)) with respect to q, dq, ddq,
        from the forward pass ``state`` of :meth:`weights` at those states."""
        return _kernels.arm_torques_reverse_kernel(  # type: ignore[no-any-return]
            *self._reverse_args, dq, ddq, state, kernel_array(tau_bar[None])
        )
