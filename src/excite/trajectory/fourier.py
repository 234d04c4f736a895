"""Fourier-series joint trajectories, eq. (9)-(11).

q_i(t) = q0_i + sum_k A_k sin(k w t) + B_k cos(k w t), with amplitudes shared by all joints (the
paper) or one set per joint. Samples are t_j = j * duration / n_samples, j = 0..N-1 (Table I:
100 samples at 25 Hz over one 4 s period).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array, frozen_float_array, real_number
from excite.exceptions import InvalidValueError, ShapeError

Array = NDArray[np.float64]
SAMPLES_PER_CYCLE = 10  # of the highest harmonic: below it a sampled motion is not drawn
MAX_RATE_HZ = 10_000.0  # the fastest rate a trajectory is streamed or logged at
MAX_ROWS = 1_000_000  # the most samples it is streamed or logged with
MAX_SAMPLES = 100_000  # design samples N (Table I: 100)
MAX_HARMONICS = 100  # harmonics K (Table I: 3)


def check_rate(rate_hz: float, spec: TrajectorySpec, span: float | None = None) -> int:
    """InvalidValueError unless ``rate_hz`` is a rate a trajectory of ``spec`` can be streamed
    or logged at, over ``span`` s (default: its duration): a number of Hz up to
    :data:`MAX_RATE_HZ`, at least ``spec.min_rate_hz``, giving at most :data:`MAX_ROWS` samples.
    Returns that count of samples, t = span included."""
    rate = real_number(rate_hz)
    if rate is None:
        raise InvalidValueError(f"rate must be a number of Hz, got {rate_hz!r}")
    if not np.isfinite(rate) or rate <= 0 or rate > MAX_RATE_HZ:
        raise InvalidValueError(
            f"rate must be positive, finite and at most {MAX_RATE_HZ:g} Hz, got {rate_hz} Hz"
        )
    if rate < spec.min_rate_hz:
        raise InvalidValueError(
            f"rate {rate:g} Hz is too low for this trajectory: at least {spec.min_rate_hz:g} Hz "
            f"({SAMPLES_PER_CYCLE} samples per cycle of its highest harmonic), e.g. the "
            "controller's own rate"
        )
    duration = spec.duration if span is None else span
    rows = int(np.floor(duration * rate + 1e-9)) + 1
    if rows > MAX_ROWS:
        raise InvalidValueError(
            f"rate {rate:g} Hz over {duration:g} s gives {rows} samples; at most {MAX_ROWS} "
            "are written, use a lower rate"
        )
    return rows


@dataclass(frozen=True)
class TrajectorySpec:
    """Design choices of eq. (9) and (7); defaults are Table I.

    omega_f: base frequency, rad/s. n_harmonics: K. duration: t_N, s. n_samples: N.
    """

    omega_f: float = np.pi / 2
    n_harmonics: int = 3
    duration: float = 4.0
    n_samples: int = 100

    def __post_init__(self) -> None:
        for name in ("omega_f", "duration"):
            value = getattr(self, name)
            number = real_number(value)
            if number is None or not np.isfinite(number) or number <= 0:
                raise InvalidValueError(f"{name} must be positive and finite, got {value!r}")
            object.__setattr__(self, name, number)
        for name, most in (("n_harmonics", MAX_HARMONICS), ("n_samples", MAX_SAMPLES)):
            value = getattr(self, name)
            number = real_number(value)
            if number is None or not number.is_integer() or not 1 <= number <= most:
                raise InvalidValueError(
                    f"{name} must be a positive integer up to {most}, got {value!r}"
                )
            object.__setattr__(self, name, int(number))
        cycles = self.n_harmonics * self.periods  # of the highest harmonic over the samples
        if self.n_samples <= 2 * cycles:
            raise InvalidValueError(
                f"{self.n_samples} samples cannot resolve harmonic {self.n_harmonics} over "
                f"{self.periods:.4g} period(s) ({cycles:.4g} cycles): give n_samples > "
                f"{2 * cycles:.4g}, fewer harmonics or a shorter duration"
            )

    @property
    def periods(self) -> float:
        """How many periods 2 pi / omega_f the duration spans (Table I: one)."""
        return self.duration * self.omega_f / (2 * np.pi)

    @property
    def min_rate_hz(self) -> float:
        """The lowest rate (Hz) that still draws the motion: :data:`SAMPLES_PER_CYCLE` samples
        per cycle of its highest harmonic, K omega_f / (2 pi) (Table I: 7.5 Hz)."""
        return SAMPLES_PER_CYCLE * self.n_harmonics * self.omega_f / (2 * np.pi)

    @property
    def whole_periods(self) -> bool:
        """Whether the trajectory is back at q0, at rest, at t = duration (eq. 9 is periodic)."""
        return abs(self.periods - round(self.periods)) <= 1e-9 and round(self.periods) >= 1

    @property
    def times(self) -> Array:
        """Sample times t_j = j * duration / N, shape (N,), s."""
        return np.arange(self.n_samples, dtype=float) * (self.duration / self.n_samples)

    @property
    def frequencies(self) -> Array:
        """Harmonic frequencies k * omega_f, shape (K,), rad/s."""
        return self.omega_f * np.arange(1, self.n_harmonics + 1, dtype=float)

    def basis(self, t: ArrayLike | None = None) -> Array:
        """Basis (3, T, 2K): [q - q0, dq, ddq] at times t = coefficients @ basis[d].T ...

        Row d of the result maps the stacked amplitudes [A_1..A_K, B_1..B_K] to the d-th time
        derivative (0: position offset, 1: velocity, 2: acceleration) at each time in ``t``
        (default: the sample times).
        """
        times = self.times if t is None else np.atleast_1d(np.asarray(t, dtype=float))
        w = self.frequencies
        arg = times[:, None] * w
        s, c = np.sin(arg), np.cos(arg)
        return np.stack(
            [
                np.concatenate([s, c], axis=1),
                np.concatenate([w * c, -w * s], axis=1),
                np.concatenate([-(w**2) * s, -(w**2) * c], axis=1),
            ]
        )

    def to_dict(self) -> dict[str, float | int]:
        return {
            "omega_f": self.omega_f,
            "n_harmonics": self.n_harmonics,
            "duration": self.duration,
            "n_samples": self.n_samples,
        }


@dataclass(frozen=True, eq=False)
class Amplitudes:
    """Fourier amplitudes A_k, B_k of eq. (9): shape (K,) each when shared by all joints,
    (n, K) each when per joint. rad (m for prismatic joints)."""

    A: Array
    B: Array

    def __post_init__(self) -> None:
        a = frozen_float_array(self.A, "A")
        b = frozen_float_array(self.B, "B")
        if a.shape != b.shape or a.ndim not in (1, 2) or a.shape[-1] == 0:
            raise ShapeError(
                f"A and B must both have shape (K,) or (n, K), got {a.shape} and {b.shape}"
            )
        object.__setattr__(self, "A", a)
        object.__setattr__(self, "B", b)

    @property
    def per_joint(self) -> bool:
        return self.A.ndim == 2

    @property
    def n_harmonics(self) -> int:
        return int(self.A.shape[-1])

    @property
    def vector(self) -> Array:
        """[A.ravel(), B.ravel()], shape (2K,) or (2nK,): the solver's variables."""
        return np.concatenate([self.A.ravel(), self.B.ravel()])

    @classmethod
    def from_vector(cls, x: ArrayLike, n_harmonics: int, n_joints: int | None = None) -> Amplitudes:
        """Inverse of :attr:`vector`; ``n_joints`` None means shared amplitudes."""
        v = np.asarray(x, dtype=float)
        shape = (n_harmonics,) if n_joints is None else (n_joints, n_harmonics)
        size = math.prod(shape)
        if v.shape != (2 * size,):
            raise ShapeError(f"amplitude vector must have shape ({2 * size},), got {v.shape}")
        return cls(v[:size].reshape(shape), v[size:].reshape(shape))

    def coefficients(self, n_joints: int) -> Array:
        """Stacked [A; B] per joint, shape (2K, n): q - q0 = basis[0] @ coefficients."""
        if self.per_joint:
            if self.A.shape[0] != n_joints:
                raise ShapeError(
                    f"per-joint amplitudes have {self.A.shape[0]} rows, robot has {n_joints} joints"
                )
            return np.concatenate([self.A, self.B], axis=1).T
        return np.repeat(np.concatenate([self.A, self.B])[:, None], n_joints, axis=1)

    def mirrored(self) -> Amplitudes:
        """The time-reversed twin (-A, B): same objective value (Y_L rows permute)."""
        return Amplitudes(-self.A, self.B)

    def canonical(self) -> Amplitudes:
        """The member of the mirror pair {(A, B), (-A, B)} whose A_1 >= 0 (first joint's row
        when per joint; ties broken by the next A_k): the branch learned models are trained on."""
        for value in self.A.ravel():
            if abs(value) > 1e-12:
                return self if value > 0 else self.mirrored()
        return self

    def __repr__(self) -> str:
        return f"Amplitudes(A={np.array2string(self.A, precision=4)}, B={np.array2string(self.B, precision=4)})"


@dataclass(frozen=True, eq=False)
class FourierTrajectory:
    """A joint trajectory of eq. (9): start q0 (n,), amplitudes and the spec's frequencies."""

    spec: TrajectorySpec
    q0: Array
    amplitudes: Amplitudes

    def __post_init__(self) -> None:
        q0 = frozen_float_array(self.q0, "q0")
        if q0.ndim != 1:
            raise ShapeError(f"q0 must have shape (n,), got {q0.shape}")
        if self.amplitudes.n_harmonics != self.spec.n_harmonics:
            raise ShapeError(
                f"amplitudes have K={self.amplitudes.n_harmonics}, spec has K={self.spec.n_harmonics}"
            )
        self.amplitudes.coefficients(q0.size)  # validates the per-joint row count
        object.__setattr__(self, "q0", q0)

    @property
    def n_joints(self) -> int:
        return int(self.q0.size)

    def at(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """q (rad), dq (rad/s), ddq (rad/s^2) at times t (s): each (T, n), or (n,) for scalar t."""
        t_arr = as_float_array(t, "t")
        basis = self.spec.basis(t_arr.ravel())
        coef = self.amplitudes.coefficients(self.n_joints)
        q, dq, ddq = self.q0 + basis[0] @ coef, basis[1] @ coef, basis[2] @ coef
        if t_arr.ndim == 0:
            return q[0], dq[0], ddq[0]
        return q, dq, ddq

    def reversed(self) -> FourierTrajectory:
        """The same motion backwards in time, q(-t): amplitudes (-A, B) (Amplitudes.mirrored).
        It starts and ends at rest in q0 like this one and passes the same positions with the
        same accelerations and the velocities negated: the same clearance, limits and
        rigid-body torques, and the same information about the payload. Friction, odd in the
        velocity, changes sign: a log of both (:meth:`round_trip_at`) keeps the payload's
        information whole when friction is estimated with it."""
        return FourierTrajectory(self.spec, self.q0, self.amplitudes.mirrored())

    def round_trip_at(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """q, dq, ddq (T, n) at times t (T,), s, of the round trip: this motion, then the same
        backwards (:meth:`reversed`), repeating every twice the duration. It is as smooth as
        the motion where the two meet (at rest in q0), so a controller runs it as one."""
        period = self.spec.duration
        phase = np.mod(as_float_array(t, "t").ravel(), 2.0 * period)
        back = phase >= period  # backwards: this motion at 2 period - phase, dq negated
        q, dq, ddq = self.at(np.where(back, 2.0 * period - phase, phase))
        dq[back] = -dq[back]
        return q, dq, ddq

    def samples(self) -> tuple[Array, Array, Array]:
        """States at the spec's N sample times, each (N, n)."""
        return self.at(self.spec.times)

    def resample(
        self, rate_hz: float, round_trip: bool = False
    ) -> tuple[Array, Array, Array, Array]:
        """Times t_i = i / rate_hz <= duration (T,) and q, dq, ddq (T, n): the motion as a
        controller streams it; t = duration (back at rest in q0) is included when it falls on
        the grid, i.e. when duration * rate_hz is a whole number. round_trip: the motion and
        then the same backwards (:meth:`round_trip_at`), t up to twice the duration."""
        span = self.spec.duration * (2.0 if round_trip else 1.0)
        rows = check_rate(rate_hz, self.spec, span)
        t = np.arange(rows) / float(rate_hz)
        q, dq, ddq = self.round_trip_at(t) if round_trip else self.at(t)
        return t, q, dq, ddq
