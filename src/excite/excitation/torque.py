"""The torque limit of Problem 1 as a path constraint: |tau_i(t)| <= tau_max_i for the arm with
each payload of the worst-case model (``trajectory.constraints.torque_payloads``).

Torques come from a compiled recursive Newton-Euler pass (Featherstone, "Rigid Body Dynamics
Algorithms", Springer 2008, Ch. 5) for all payload variants at once, and their gradient from its
reverse-mode derivative (``excite.excitation._kernels``). The dense check evaluates the torques
exactly at the N samples; when the trajectory is periodic over its duration, they are smooth
periodic functions whose spectrum has died out long before N / 2 (measured: below 1e-15 of
tau_max at harmonic 48 for Table I), and the sampled spectrum bounds them between the samples
(:func:`_dense_peaks`), or interpolates them onto the dense grid where that bound is not
enough. If the sampled spectrum's upper quarter is not negligible, or the motion is not
periodic, every point of the dense grid is evaluated.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from excite._jit import ensure_warm, kernel_array
from excite.dynamics.inverse import motion_subspaces
from excite.dynamics.regressor import kernel_arrays
from excite.excitation import _kernels
from excite.excitation.path import VJP, PathConstraint, StateAdjoint, TimeGrid
from excite.robot.model import RobotModel
from excite.trajectory.constraints import torque_payloads

Array = NDArray[np.float64]
TAIL_TOL = 1e-6  # of tau_max: sampled spectrum above N/4 below this: interpolate the check


class TorqueLimit(PathConstraint):
    """|tau_i(t)| / tau_max_i <= 1 for every joint with a finite effort limit and every payload
    of ``torque_payloads(mass, radius)``: margins 1 -+ tau / tau_max, (T, 2 C L) for C payload
    variants and L limited joints."""

    name = "torque"

    def __init__(self, model: RobotModel, mass: float, radius: float) -> None:
        ensure_warm("excite.excitation.torque", _kernels.arm_torques_kernel)
        self.model = model
        self.payloads = kernel_array(torque_payloads(mass, radius))
        self._args = (
            *kernel_arrays(model),
            kernel_array(motion_subspaces(model)),
            kernel_array(model.link_phi, dtype=float),
        )
        self._reverse_args = self._args[5:]  # what the reverse pass needs besides the forward's
        self.limited = kernel_array(np.flatnonzero(np.isfinite(model.tau_max)), np.int64)
        self._inverse = kernel_array(1.0 / np.asarray(model.tau_max)[self.limited])
        self._abs_limit = np.where(np.isfinite(model.tau_max), model.tau_max, np.inf)  # (n,)
        self._still = np.zeros((model.n_joints, 1))  # dq = ddq = 0 at rest, kernel layout

    def torques(self, q: Array, dq: Array, ddq: Array) -> Array:
        """Joint torques (C, T, n), N m, at states (T, n) for each payload variant."""
        flat = [kernel_array(s.T) for s in (q, dq, ddq)]
        tau = _kernels.arm_torques_kernel(*self._args, self.payloads, *flat)
        return np.asarray(tau).transpose(0, 2, 1)

    def _margins(self, tau: Array) -> Array:
        """(C, n, T) torques -> margins (T, 2 C L)."""
        return _kernels.torque_margins_kernel(tau, self.limited, self._inverse)  # type: ignore[no-any-return]

    def values(self, q: Array, dq: Array, ddq: Array) -> Array:
        flat = [kernel_array(s.T) for s in (q, dq, ddq)]
        return self._margins(_kernels.arm_torques_kernel(*self._args, self.payloads, *flat))

    def values_and_vjp(self, q: Array, dq: Array, ddq: Array) -> tuple[Array, VJP]:
        """The margins, and their VJP from the same forward pass (kept)."""
        flat = [kernel_array(s.T) for s in (q, dq, ddq)]
        tau, state = _kernels.arm_torques_state_kernel(*self._args, self.payloads, *flat)
        g = self._margins(tau)
        count, n = self.payloads.shape[0], self.model.n_joints

        def vjp(w: Array) -> StateAdjoint:
            weight = _kernels.torque_margin_weights_kernel(
                kernel_array(w), self.limited, self._inverse, count, n
            )
            q_bar, dq_bar, ddq_bar = _kernels.arm_torques_reverse_kernel(
                *self._reverse_args, self.payloads, *flat[1:], state, weight
            )
            return q_bar.T, dq_bar.T, ddq_bar.T

        return g, vjp

    def minimum(self, grid: TimeGrid, x: Array, q0: Array, exact: bool = False) -> float:
        """The smallest margin 1 - |tau| / tau_max on ``grid``, or (unless ``exact``) a lower
        bound of it from the samples (see the module docstring)."""
        if self.limited.size == 0:
            return 1.0
        spec = grid.spec
        if exact or grid.oversample == 1 or not spec.whole_periods:
            return float(np.min(self.values(*grid.states(x, q0))))
        tau = _kernels.arm_torques_kernel(
            *self._args, self.payloads, *grid.samples.joint_states(x, q0)
        )  # (C, n, N)
        series = (tau[:, self.limited] * self._inverse[:, None]).reshape(-1, spec.n_samples)
        peak = _dense_peaks(series, grid.oversample, 2 * np.pi / spec.duration, spec.duration)
        if peak is None:
            return float(np.min(self.values(*grid.states(x, q0))))
        return float(1.0 - peak)

    def worst_at_rest(self, q0: Array) -> tuple[float, int, float]:
        """At rest in q0 (n,): the largest |tau| / tau_max over the payload variants, the joint
        (index) and the payload mass (kg) where it occurs."""
        zero = np.zeros((1, q0.size))
        tau = np.abs(self.torques(q0[None, :], zero, zero)[:, 0])  # (C, n)
        ratio = tau[:, self.limited] * self._inverse
        c, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        return float(ratio[c, i]), int(self.limited[i]), float(self.payloads[c, 9])

    def at_rest(self, q0: Array) -> tuple[str, int | None] | None:
        if self.limited.size == 0:
            return None
        rest, still = kernel_array(q0[:, None]), self._still
        tau = _kernels.arm_torques_kernel(*self._args, self.payloads, rest, still, still)
        if (np.abs(tau[:, :, 0]) <= self._abs_limit).all():
            return None  # holds every payload variant (the common case, one compiled call)
        ratio, joint, mass = self.worst_at_rest(q0)
        if ratio <= 1.0:
            return None
        load = f"the {mass:g} kg payload" if mass > 0 else "itself"
        tau = ratio * self.model.tau_max[joint]
        return (
            f"the arm cannot hold {load} at rest in q0: joint "
            f"{self.model.joint_names[joint]!r} needs {tau:.4g} N m, more than its "
            f"limit of {self.model.tau_max[joint]:.4g} N m",
            joint,
        )


@lru_cache(maxsize=8)
def _real_dft(n: int) -> Array:
    """[cos | sin] (n, 2 (n // 2 + 1)): samples (S, n) times it give the real and imaginary
    parts (up to sign) of their rfft."""
    angle = 2.0 * np.pi * np.outer(np.arange(n), np.arange(n // 2 + 1)) / n
    return kernel_array(np.hstack([np.cos(angle), np.sin(angle)]))


@lru_cache(maxsize=8)
def _curvature_weights(n: int, omega: float, duration: float) -> Array:
    """(n // 2 + 1,): (k omega)^2 (Delta t / 2)^2 / 2 per harmonic k of n samples over
    ``duration`` (s), for _dense_peaks' bound of the dip between samples."""
    step = duration / n
    return kernel_array((np.arange(n // 2 + 1) * omega) ** 2 * (0.125 * step**2))


def _dense_peaks(series: Array, oversample: int, omega: float, duration: float) -> float | None:
    """An upper bound of max |f| on the grid ``oversample`` times denser than the N samples
    (S, N) of S smooth periodic functions of base frequency omega (rad/s), from their sampled
    spectrum; None if its upper quarter is not negligible (then evaluate the grid).

    Between samples Delta t apart, max |f| <= max_j |f(t_j)| + (Delta t / 2)^2 / 2 max |f''|,
    and max |f''| <= sum_k (k omega)^2 |c_k|; functions for which that is not enough are
    interpolated onto the grid (zero-padded FFT). The sampled spectrum's upper quarter (a bound
    of what the samples cannot see) is added to all."""
    n = series.shape[1]
    half = n // 2 + 1
    bound, tail = _kernels.spectral_bounds_kernel(
        kernel_array(series), series @ _real_dft(n), _curvature_weights(n, omega, duration), n // 4
    )
    if tail > TAIL_TOL:
        return None
    bound += tail
    close = bound > 1.0
    if not close.any():
        return float(bound.max())
    size = oversample * n
    padded = np.zeros((int(close.sum()), size // 2 + 1), dtype=complex)
    padded[:, :half] = np.fft.rfft(series[close], axis=1)
    if n % 2 == 0:
        padded[:, n // 2] *= 0.5  # the Nyquist term of n samples: half at +n/2, half at -n/2
    dense = float(np.abs(np.fft.irfft(padded, size, axis=1)).max()) * oversample
    return max(float(bound[~close].max(initial=0.0)), dense + tail)


def warm() -> None:
    """Load (or compile) the torque kernels' signatures."""
    from excite.robot.builtin import ur5e

    model = ur5e()
    args = (
        *kernel_arrays(model),
        kernel_array(motion_subspaces(model)),
        kernel_array(model.link_phi, dtype=float),
    )
    q = np.zeros((model.n_joints, 4))
    payloads = np.zeros((3, 10))
    _kernels.arm_torques_kernel(*args, payloads, q, q, q)
    weight = np.zeros((3, model.n_joints, 4))
    _, state = _kernels.arm_torques_state_kernel(*args, payloads, q, q, q)
    _kernels.arm_torques_reverse_kernel(*args[5:], payloads, q, q, state, weight)
    _kernels.torque_margins_kernel(np.zeros((3, model.n_joints, 4)), np.arange(2), np.ones(2))
    _kernels.torque_margin_weights_kernel(np.zeros((4, 12)), np.arange(2), np.ones(2), 3, 6)
    _kernels.spectral_bounds_kernel(np.zeros((2, 4)), np.zeros((2, 6)), np.zeros(3), 1)
