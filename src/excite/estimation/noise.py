"""Noise-aware estimation: a heteroscedastic torque-noise model per joint and feasible
generalised least squares (FGLS) with the estimator's constraints in the loop.

The noise of joint j at sample t is modelled as sigma_j(t) = absolute_j + relative_j * s_j(t),
N m, where s_j(t) is the torque the sensor saw: |tau'_j(t)| for a log with the payload (the
paper's noise is 1 % of |tau'|), sqrt(tau'_j^2 + tau_base,j^2) when a baseline log's noise counts
too. Either it is given (``TorqueNoise.parse("rel:0.01")``) or it is fitted: estimate, regress
|residual| on [1, s] per joint (E|e| = sqrt(2/pi) sigma for Gaussian e), re-weight the rows by
1/sigma^2, estimate again, a few times.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array
from excite.estimation.estimators import (
    LeastSquares,
    Method,
    PayloadEstimate,
    check_method,
    solve,
)
from excite.exceptions import InvalidValueError

Array = NDArray[np.float64]
MEAN_ABS = float(np.sqrt(2.0 / np.pi))  # E|e| / sigma for a Gaussian e
FLOOR = 1e-3  # sigma is kept above this fraction of the joint's mean sigma
BLOCK = 16384  # samples per block of regressor rows


@dataclass(frozen=True, eq=False)
class TorqueNoise:
    """sigma_j(t) = absolute_j + relative_j * s_j(t), N m; absolute, relative: (n,);
    ``fitted``: estimated from the residuals rather than given."""

    absolute: Array
    relative: Array
    fitted: bool = False

    def __post_init__(self) -> None:
        for name in ("absolute", "relative"):
            value = as_float_array(getattr(self, name), name)
            if value.ndim != 1 or np.any(value < 0):
                raise InvalidValueError(f"noise {name} must be >= 0, one per joint")
            object.__setattr__(self, name, value)

    def sigma(self, scale: Array) -> Array:
        """Standard deviations (T, n), N m, at torque scales s (T, n), kept above FLOOR times
        each joint's mean (a purely relative model would otherwise give a sample at zero
        torque infinite weight)."""
        sigma = self.absolute + self.relative * scale
        return np.maximum(sigma, np.maximum(FLOOR * sigma.mean(axis=0), 1e-12))

    @classmethod
    def parse(cls, text: str, n_joints: int) -> TorqueNoise:
        """'rel:0.01' (1 % of the torque), 'abs:0.5' or 'abs:0.5,0.4,...' (N m per joint), or
        both joined by '+', e.g. 'rel:0.01+abs:0.05'."""
        absolute, relative = np.zeros(n_joints), np.zeros(n_joints)
        for part in str(text).split("+"):
            kind, _, values = part.strip().partition(":")
            try:
                numbers = np.array([float(v) for v in values.split(",")])
            except ValueError:
                numbers = np.array([])
            if kind not in ("rel", "abs") or numbers.size not in (1, n_joints):
                raise InvalidValueError(
                    f"noise {text!r}: use rel:R, abs:A or abs:A1,...,A{n_joints} (N m), "
                    "joined by '+'"
                )
            if not np.all(np.isfinite(numbers)) or np.any(numbers < 0):
                raise InvalidValueError(f"noise {text!r}: levels must be finite and >= 0")
            target = relative if kind == "rel" else absolute
            target += numbers
        if not np.any(absolute + relative > 0):
            raise InvalidValueError(f"noise {text!r} is zero: give a positive level")
        return cls(absolute, relative)

    @classmethod
    def fit(cls, residual: Array, scale: Array, previous: TorqueNoise | None = None) -> TorqueNoise:
        """Fit a, b >= 0 per joint to |residual| ~ sqrt(2/pi) (a + b s), each (T, n), weighted
        by the previous model's 1/sigma^2."""
        n = residual.shape[1]
        weight = np.ones_like(scale) if previous is None else previous.sigma(scale) ** -2
        absolute, relative = np.zeros(n), np.zeros(n)
        for j in range(n):
            w, s, r = weight[:, j], scale[:, j], np.abs(residual[:, j]) / MEAN_ABS
            absolute[j], relative[j] = _nonnegative_line(w, s, r)
        return cls(absolute, relative, fitted=True)

    def to_dict(self) -> dict[str, Any]:
        return {
            "absolute": self.absolute.tolist(),
            "relative": self.relative.tolist(),
            "fitted": self.fitted,
        }


def _nonnegative_line(w: Array, s: Array, r: Array) -> tuple[float, float]:
    """min sum w (r - a - b s)^2 over a, b >= 0."""
    sw, sws, swss = w.sum(), (w * s).sum(), (w * s * s).sum()
    swr, swsr = (w * r).sum(), (w * s * r).sum()
    det = sw * swss - sws**2
    if det > 1e-12 * max(sw * swss, 1e-300):
        a = (swss * swr - sws * swsr) / det
        b = (sw * swsr - sws * swr) / det
        if a >= 0 and b >= 0:
            return float(a), float(b)
    only_a = (max(swr / sw, 0.0), 0.0)
    only_b = (0.0, max(swsr / swss, 0.0) if swss > 0 else 0.0)
    cost = lambda ab: float((w * (r - ab[0] - ab[1] * s) ** 2).sum())  # noqa: E731
    return min(only_a, only_b, key=cost)


class RegressorRows(Protocol):
    """Rows of a payload problem, sample-major (row t*n + j is joint j at sample t)."""

    @property
    def tau(self) -> Array:
        """(T, n) load torques tau_L, N m."""

    @property
    def scale(self) -> Array:
        """(T, n) torque scale s of the noise model, N m."""

    def regressor(self, samples: slice) -> Array:
        """The regressor rows (len * n, p) of these samples; the first 10 columns are Y_L."""
        ...


@dataclass(frozen=True, eq=False)
class ArrayRows:
    """RegressorRows of an in-memory Y (T*n, p) and tau_L, scale (T, n)."""

    y: Array
    tau: Array
    scale: Array

    def regressor(self, samples: slice) -> Array:
        n = self.tau.shape[1]
        start, stop, _ = samples.indices(len(self.tau))
        return self.y[start * n : stop * n]


def _blocks(rows: RegressorRows, block: int) -> Iterator[tuple[slice, Array]]:
    for start in range(0, len(rows.tau), block):
        samples = slice(start, min(start + block, len(rows.tau)))
        yield samples, rows.regressor(samples)


def residuals(rows: RegressorRows, x: Array, block: int = BLOCK) -> Array:
    """tau_L - Y x, (T, n)."""
    out = np.empty_like(rows.tau)
    for samples, y in _blocks(rows, block):
        out[samples] = rows.tau[samples] - (y @ x).reshape(-1, rows.tau.shape[1])
    return out


def weighted_system(rows: RegressorRows, sigma: Array | None, block: int = BLOCK) -> LeastSquares:
    """The reduced problem of the rows whitened by sigma (T, n) (None: unweighted)."""

    def whitened() -> Iterator[tuple[Array, Array]]:
        for samples, y in _blocks(rows, block):
            inv = 1.0 if sigma is None else (1.0 / sigma[samples]).ravel()
            yield y * np.reshape(inv, (-1, 1)), rows.tau[samples].ravel() * inv

    return LeastSquares.from_blocks(whitened())


def estimate_noise_aware(
    rows: RegressorRows,
    method: Method = "lmi",
    noise: TorqueNoise | None = None,
    iterations: int = 3,
    ellipsoid: tuple[ArrayLike, ArrayLike] | None = None,
    com_box: tuple[ArrayLike, ArrayLike] | None = None,
    weighted: bool = True,
) -> tuple[PayloadEstimate, TorqueNoise | None]:
    """FGLS: the estimate with rows weighted by 1/sigma^2 of ``noise``, or of a noise model
    fitted from the residuals (``iterations`` re-fits, the method's constraints in the loop)
    when ``noise`` is None. ``weighted=False``: plain (unweighted) least squares.

    Returns the estimate (residual_rms unweighted, N m) and the noise model used.
    """
    check_method(method, ellipsoid, com_box)
    if not weighted:
        model = None
    elif noise is not None:
        model = noise
    else:
        model = None
        for _ in range(iterations):
            sigma: Array | None = None if model is None else model.sigma(rows.scale)
            est = solve(weighted_system(rows, sigma), method, ellipsoid, com_box, uncertainty=False)
            x = np.concatenate([est.phi, est.extra])
            model = TorqueNoise.fit(residuals(rows, x), rows.scale, model)
    sigma = None if model is None else model.sigma(rows.scale)
    est = solve(weighted_system(rows, sigma), method, ellipsoid, com_box)
    res = residuals(rows, np.concatenate([est.phi, est.extra]))
    return replace(est, residual_rms=float(np.sqrt(np.mean(res**2)))), model
