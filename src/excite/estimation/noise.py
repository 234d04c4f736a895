"""Noise-aware estimation: a heteroscedastic torque-noise model per joint and feasible
generalised least squares (FGLS) with the estimator's constraints in the loop.

The noise of joint j at sample t is modelled as sigma_j(t) = absolute_j + relative_j * s_j(t),
N m, where s_j(t) is the torque the sensor saw: |tau'_j(t)| for a log with the payload (the
paper's noise is 1 % of |tau'|), sqrt(tau'_j^2 + tau_base,j^2) when a baseline log's noise counts
too. Either it is given (``TorqueNoise.parse("rel:0.01")``) or it is fitted: estimate, regress
|residual| on [1, s] per joint (E|e| = sqrt(2/pi) sigma for Gaussian e), re-weight the rows by
1/sigma^2, estimate again, a few times.

When joint friction is estimated with the payload, the friction (and offset) torque of the
current estimate is taken out of tau' first: the noise is taken to scale with the rigid bodies'
torque (as in ``simulate_log``, where friction is a deterministic addition). Otherwise a wrist
whose measured torque is mostly friction gets a noise model far too coarse.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Iterator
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
    with_robust_covariance,
)
from excite.exceptions import InvalidValueError

Array = NDArray[np.float64]
MEAN_ABS = float(np.sqrt(2.0 / np.pi))  # E|e| / sigma for a Gaussian e
MAX_RELATIVE = 10.0  # a relative noise level above 1000 % of the torque is not a noise model
MAX_ABSOLUTE = 1e5  # N m: nor is an absolute one above this
FLOOR = 1e-3  # sigma is kept above this fraction of the joint's mean sigma
SCALE_SPREAD = 0.01  # a joint's torque scale varying less (std / rms) fits sigma = a alone
BLOCK = 16384  # samples per block of regressor rows
FIT_TOLERANCE = 1e-2  # FGLS stops once no joint's fitted sigma (at its mean scale) moves more
FIT_ITERATIONS = 10  # ... or after this many re-fits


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

    def sigma(self, scale: Array, mean_scale: Array | None = None) -> Array:
        """Standard deviations (T, n), N m, at torque scales s (T, n), kept above FLOOR times
        each joint's mean sigma (a purely relative model would otherwise give a sample at zero
        torque infinite weight). mean_scale: (n,) the mean s over all samples when ``scale`` is
        a block of them (default: ``scale``'s own mean)."""
        mean = scale.mean(axis=0) if mean_scale is None else mean_scale
        floor = np.maximum(FLOOR * (self.absolute + self.relative * mean), 1e-12)
        return np.maximum(self.absolute + self.relative * scale, floor)

    @classmethod
    def parse(cls, text: str, n_joints: int) -> TorqueNoise:
        """'rel:0.01' (1 % of the torque), 'abs:0.5' or 'abs:0.5,0.4,...' (N m per joint), or
        both joined by '+', e.g. 'rel:0.01+abs:0.05'."""
        absolute, relative = np.zeros(n_joints), np.zeros(n_joints)
        seen: set[str] = set()
        for part in str(text).split("+"):
            kind, _, values = part.strip().partition(":")
            if kind in seen:
                raise InvalidValueError(f"noise {text!r}: give rel and abs at most once each")
            seen.add(kind)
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
            most, unit = (MAX_RELATIVE, "") if kind == "rel" else (MAX_ABSOLUTE, " N m")
            if np.any(numbers > most):
                raise InvalidValueError(
                    f"noise {text!r}: {kind} levels above {most:g}{unit} are not a torque noise"
                )
            target = relative if kind == "rel" else absolute
            target += numbers
        if not np.any(absolute + relative > 0):
            raise InvalidValueError(f"noise {text!r} is zero: give a positive level")
        zero = np.flatnonzero(absolute + relative == 0)
        if zero.size:
            raise InvalidValueError(
                f"noise {text!r} is zero on joint(s) {(zero + 1).tolist()}: a joint without noise "
                "would get infinite weight; give every joint a positive level"
            )
        return cls(absolute, relative)

    @classmethod
    def fit(cls, residual: Array, scale: Array, previous: TorqueNoise | None = None) -> TorqueNoise:
        """Fit a, b >= 0 per joint to |residual| ~ sqrt(2/pi) (a + b s), each (T, n), weighted
        by the previous model's 1/sigma^2."""
        return cls.fit_blocks([(residual, scale)], scale.mean(axis=0), previous)

    @classmethod
    def fit_blocks(
        cls,
        blocks: Iterable[tuple[Array, Array]],
        mean_scale: Array,
        previous: TorqueNoise | None = None,
    ) -> TorqueNoise:
        """:meth:`fit` over (residual, scale) blocks of samples, (m_i, n) each, accumulating the
        line fit's sums; mean_scale: (n,) the mean scale over all blocks (for sigma's floor)."""
        sums: Array | None = None
        for residual, scale in blocks:
            w = np.ones_like(scale) if previous is None else previous.sigma(scale, mean_scale) ** -2
            r = np.abs(residual) / MEAN_ABS
            terms = (w, w * scale, w * scale * scale, w * r, w * scale * r, w * r * r)
            block = np.stack([term.sum(axis=0) for term in terms])
            sums = block if sums is None else sums + block
        if sums is None:
            raise InvalidValueError("no samples to fit a noise model to")
        absolute, relative = np.array(
            [_nonnegative_line(*sums[:, j]) for j in range(sums.shape[1])]
        ).T
        return cls(absolute, relative, fitted=True)

    def to_dict(self) -> dict[str, Any]:
        return {
            "absolute": self.absolute.tolist(),
            "relative": self.relative.tolist(),
            "fitted": self.fitted,
        }


def _nonnegative_line(
    sw: float, sws: float, swss: float, swr: float, swsr: float, swrr: float
) -> tuple[float, float]:
    """min sum w (r - a - b s)^2 over a, b >= 0, from the sums of w, w s, w s^2, w r, w s r and
    w r^2; a alone where the scale s varies too little to tell the two apart (a static log's
    joint holding no load: b = r / s there would be huge)."""
    det = sw * swss - sws**2  # sw swss times the scale's relative (weighted) variance
    only_a = (max(swr / sw, 0.0), 0.0)
    if det <= SCALE_SPREAD**2 * sw * swss:  # a scale that hardly varies cannot tell b from a
        return only_a
    a = (swss * swr - sws * swsr) / det
    b = (sw * swsr - sws * swr) / det
    if a >= 0 and b >= 0:
        return float(a), float(b)
    only_b = (0.0, max(swsr / swss, 0.0) if swss > 0 else 0.0)

    def cost(ab: tuple[float, float]) -> float:  # sum w (r - a - b s)^2, expanded
        a, b = ab
        return swrr - 2 * a * swr - 2 * b * swsr + a * a * sw + 2 * a * b * sws + b * b * swss

    return min(only_a, only_b, key=cost)


def _scored_pairs(
    rows: RegressorRows, x: Array, noise: TorqueNoise | None, mean: Array, cost: list[float]
) -> Iterator[tuple[Array, Array]]:
    """(tau_L - Y x, torque scale) block by block, for a re-fit of the noise model; on the way,
    adds to ``cost`` -log of the Gaussian likelihood of x under ``noise`` (if given), up to a
    constant: the sum of log sigma + residual^2 / (2 sigma^2) over all rows."""
    for samples, res, y in _residual_blocks(rows, x, None, BLOCK):
        scale = rows.torque_scale(samples, x, y)
        if noise is not None:
            sigma = noise.sigma(scale, mean)
            cost[0] += float(np.sum(np.log(sigma) + 0.5 * (res / sigma) ** 2))
        yield res, scale


def _settled(previous: TorqueNoise, model: TorqueNoise, mean: Array) -> bool:
    """No joint's sigma at its mean torque scale moved by more than FIT_TOLERANCE."""
    before, after = (m.sigma(mean[None, :], mean)[0] for m in (previous, model))
    return bool(np.all(np.abs(after - before) <= FIT_TOLERANCE * before))


class RegressorRows(Protocol):
    """Rows of a payload problem, sample-major (row t*n + j is joint j at sample t), made a
    block of samples at a time."""

    @property
    def tau(self) -> Array:
        """(T, n) load torques tau_L, N m."""

    @property
    def columns(self) -> int:
        """p: the unknowns per row, phi's 10 first."""

    def torque_scale(
        self, samples: slice, x: Array | None = None, regressor: Array | None = None
    ) -> Array:
        """(len, n) torque scale s of the noise model at these samples, N m; x: an estimate
        (p,) at which the scale is the fitted torque, if the rows know it; regressor: these
        samples' rows, if the caller has them (else they are made again)."""
        ...

    def regressor(self, samples: slice) -> Array:
        """The regressor rows (len * n, p) of these samples; the first 10 columns are Y_L."""
        ...


@dataclass(frozen=True, eq=False)
class ArrayRows:
    """RegressorRows of an in-memory Y (T*n, p) and tau_L, scale (T, n)."""

    y: Array
    tau: Array
    scale: Array

    @property
    def columns(self) -> int:
        return int(self.y.shape[1])

    def torque_scale(
        self, samples: slice, x: Array | None = None, regressor: Array | None = None
    ) -> Array:
        return self.scale[samples]

    def regressor(self, samples: slice) -> Array:
        n = self.tau.shape[1]
        start, stop, _ = samples.indices(len(self.tau))
        return self.y[start * n : stop * n]


def _slices(rows: RegressorRows, block: int) -> Iterator[slice]:
    count = len(rows.tau)
    return (slice(start, min(start + block, count)) for start in range(0, count, block))


def mean_scale(rows: RegressorRows, block: int = BLOCK, x: Array | None = None) -> Array:
    """(n,) the mean torque scale over all samples (at estimate x, see ``torque_scale``)."""
    total = sum(rows.torque_scale(samples, x).sum(axis=0) for samples in _slices(rows, block))
    return np.asarray(total, dtype=float) / len(rows.tau)


def _residual_blocks(
    rows: RegressorRows, x: Array, noise: TorqueNoise | None, block: int
) -> Iterator[tuple[slice, Array, Array]]:
    """(samples, tau_L - Y x, Y) block by block, the residual divided by the noise model's
    sigma if given."""
    n = rows.tau.shape[1]
    mean = None if noise is None else mean_scale(rows, block, x)
    for samples in _slices(rows, block):
        y = rows.regressor(samples)
        res = rows.tau[samples] - (y @ x).reshape(-1, n)
        if noise is not None:
            res = res / noise.sigma(rows.torque_scale(samples, x, y), mean)
        yield samples, res, y


def residuals(
    rows: RegressorRows, x: Array, noise: TorqueNoise | None = None, block: int = BLOCK
) -> Array:
    """tau_L - Y x, (T, n); whitened (divided by sigma) when ``noise`` is given."""
    out = np.empty_like(rows.tau)
    for samples, res, _ in _residual_blocks(rows, x, noise, block):
        out[samples] = res
    return out


def residual_rms(rows: RegressorRows, x: Array, block: int = BLOCK) -> float:
    """RMS of tau_L - Y x over all rows, N m, summed block by block."""
    total = sum(float(np.sum(res**2)) for _, res, _ in _residual_blocks(rows, x, None, block))
    return float(np.sqrt(total / rows.tau.size))


def weighted_system(
    rows: RegressorRows,
    noise: TorqueNoise | None,
    block: int = BLOCK,
    mean: Array | None = None,
    x: Array | None = None,
) -> LeastSquares:
    """The reduced problem of the rows whitened by the noise model's sigma (None: unweighted),
    one block of rows at a time; mean: the rows' :func:`mean_scale`, if known; x: the estimate
    at which the torque scale is taken (see ``RegressorRows.torque_scale``)."""
    if noise is not None and mean is None:
        mean = mean_scale(rows, block, x)

    def whitened() -> Iterator[tuple[Array, Array]]:
        for samples in _slices(rows, block):
            y = rows.regressor(samples)
            if noise is None:
                yield y, rows.tau[samples].ravel()
            else:
                inv = (1.0 / noise.sigma(rows.torque_scale(samples, x, y), mean)).ravel()
                yield y * inv[:, None], rows.tau[samples].ravel() * inv

    return LeastSquares.from_blocks(whitened())


def _fit_step(
    system: LeastSquares,
    method: Method,
    ellipsoid: tuple[ArrayLike, ArrayLike] | None,
    com_box: tuple[ArrayLike, ArrayLike] | None,
) -> PayloadEstimate:
    """One solve of the noise fit's loop, without intervals. Its warnings (a rank-deficient
    Y_L) are left to the final solve, which raises them once, unless this solve fails: they
    then come with the error, which they may explain."""
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            return solve(system, method, ellipsoid, com_box, uncertainty=False)
    except Exception:
        for w in caught:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        raise


def estimate_noise_aware(
    rows: RegressorRows,
    method: Method = "lmi",
    noise: TorqueNoise | None = None,
    iterations: int = FIT_ITERATIONS,
    ellipsoid: tuple[ArrayLike, ArrayLike] | None = None,
    com_box: tuple[ArrayLike, ArrayLike] | None = None,
    weighted: bool = True,
) -> tuple[PayloadEstimate, TorqueNoise | None]:
    """FGLS: the estimate with rows weighted by 1/sigma^2 of ``noise``, or of a noise model
    fitted from the residuals when ``noise`` is None: re-fitted, the method's constraints in the
    loop, until no joint's sigma at its mean torque scale moves by more than
    :data:`FIT_TOLERANCE` (relative), at most ``iterations`` times (100 samples take 4-6, 2000
    take 3). ``weighted=False``: plain (unweighted) least squares, its intervals from the
    heteroscedasticity-consistent covariance (``with_robust_covariance``).

    Returns the estimate (residual_rms unweighted, N m) and the noise model used.
    """
    check_method(method, ellipsoid, com_box)
    x: Array | None = None  # the estimate at which the torque scale is the fitted torque
    mean = mean_scale(rows)  # one pass over |tau|, shared by the weighted systems at this x
    if not weighted:
        model = None
    elif noise is not None:  # weights from the torque of a first estimate (and friction out)
        model = noise
        est = _fit_step(weighted_system(rows, model, mean=mean), method, ellipsoid, com_box)
        x = np.concatenate([est.phi, est.extra])
        mean = mean_scale(rows, x=x)
    else:
        model = None
        tried = []  # (-log likelihood, noise model, x, mean) of the iterates
        for _ in range(iterations):
            previous: TorqueNoise | None = model
            system = weighted_system(rows, model, mean=mean, x=x)
            est = _fit_step(system, method, ellipsoid, com_box)
            x = np.concatenate([est.phi, est.extra])
            mean = mean_scale(rows, x=x)
            cost = [0.0]  # -log likelihood of (x, model), from the re-fit's residual pass
            refit = TorqueNoise.fit_blocks(_scored_pairs(rows, x, model, mean, cost), mean, model)
            if model is not None:
                tried.append((cost[0], model, x, mean))
            model = refit
            if previous is not None and _settled(previous, model, mean):
                break
        else:  # not settled (a misfit model can make the re-fits cycle): the likeliest iterate
            if tried:
                _, model, x, mean = min(tried, key=lambda t: t[0])
    system = weighted_system(rows, model, mean=mean, x=x)
    est = solve(system, method, ellipsoid, com_box)
    x = np.concatenate([est.phi, est.extra])
    if model is None:  # unweighted: intervals that do not assume equal noise on every row
        blocks = ((y, res.ravel()) for _, res, y in _residual_blocks(rows, x, None, BLOCK))
        est = with_robust_covariance(est, system, blocks)
    return replace(est, residual_rms=residual_rms(rows, x)), model
