"""Model checks on the residual of an estimate: does what is left look like noise?

Measurement noise is (nearly) white: spread over all frequencies up to the Nyquist rate. What a
wrong link model, a wrong robot or unmodelled friction leaves is a function of the motion, so its
energy sits at the motion's frequencies. :func:`residual_structure` compares, per joint, the
residual's energy inside the motion's band with what white noise of the out-of-band level would
put there; the excess is the structured part.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from excite.estimation.signals import band_edge

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
STRUCTURE_LIMIT = 1.0  # structured RMS / noise RMS above which the model is said not to fit
BAND_FACTOR = 4.0  # torques (products and sines of q, dq, ddq) reach this many times q's band
MIN_OUT_OF_BAND = 0.2  # fraction of the spectrum that must lie outside the band to check
# a joint's torque scale (measured / fitted) outside this range is no model error but units, a
# sign, a motor current or another joint ...
GAIN_RANGE = (0.5, 2.0)
GAIN_EXPLAINS = 3.0  # ... when scaling by it lowers the joint's residual RMS this many times
# ... and the joint's misfit is this many times what the fitted torque's own uncertainty (that
# of the estimate) would leave: not a joint the fit barely sees (an unweighted fit's wrist)
GAIN_SIGNIFICANT = 10.0


def residual_structure(residual: Array, q: Array, step: float) -> Array:
    """Per joint (n,), the RMS of the residual's part at the motion's frequencies in excess of
    white noise, over the noise's RMS; NaN where the log's rate leaves too little spectrum above
    the band to tell (then nothing is checked).

    residual: (T, n), best whitened (divided by the noise model's sigma). q: (T, n), rad.
    """
    freqs = np.fft.rfftfreq(len(q), step)
    inside = freqs <= BAND_FACTOR * band_edge(q, step)
    if np.mean(~inside) < MIN_OUT_OF_BAND:
        return np.full(residual.shape[1], np.nan)
    density, excess = np.empty(residual.shape[1]), np.empty(residual.shape[1])
    for j in range(residual.shape[1]):  # one joint at a time: temporaries of one column
        power = np.abs(np.fft.rfft(residual[:, j])) ** 2
        density[j] = power[~inside].mean()  # white noise: the same in every bin
        excess[j] = max(power[inside].sum() - density[j] * inside.sum(), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.sqrt(excess / (density * len(freqs)))
    return np.where(density > 0, ratio, np.where(excess > 0, np.inf, 0.0))


def torque_gains(tau: Array, residual: Array) -> tuple[Array, Array, Array]:
    """Per measured joint i (n,): the joint j whose fitted torque (tau - residual), times a gain
    g, best matches tau_i (i itself unless another's, scaled, fits GAIN_EXPLAINS times closer:
    joints in another order), g, and by how many times that lowers the residual's RMS below
    i's own at gain 1 (>= 1; inf where it leaves none). tau, residual: (T, n), N m. A fitted
    torque of 0 matches nothing (g = 1)."""
    n = tau.shape[1]
    cross, power = np.empty((n, n)), np.empty(n)  # tau_i . fitted_j, |fitted_j|^2
    for j in range(n):  # one joint at a time: temporaries of one column
        fitted = tau[:, j] - residual[:, j]
        cross[:, j], power[j] = tau.T @ fitted, fitted @ fitted
    energy = np.sum(tau**2, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        left = np.where(power > 0, energy[:, None] - cross**2 / power, energy[:, None])
    rows = np.arange(n)
    best = np.argmin(left, axis=1)  # another joint's only where it fits much closer than i's
    match = np.where(left[rows, best] * GAIN_EXPLAINS**2 < left[rows, rows], best, rows)
    safe = np.where(power > 0, power, 1.0)
    gain = np.where(power[match] > 0, cross[rows, match] / safe[match], 1.0)
    before, after = np.sum(residual**2, axis=0), np.maximum(left[rows, match], 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(before > 0, np.sqrt(before / after), 1.0)
    return match, gain, ratio


def off_gain(
    gain: Array, ratio: Array, significance: Array | float = np.inf, moved: Mask | bool = False
) -> Mask:
    """Where (a boolean per joint) a gain from :func:`torque_gains` is outside GAIN_RANGE, or
    ``moved`` (its torque is another joint's), and it explains the residual (GAIN_EXPLAINS)
    beyond the fit's own uncertainty: ``significance``, the residual's energy over that the
    estimate's covariance predicts (GAIN_SIGNIFICANT)."""
    low, high = GAIN_RANGE
    outside = (gain < low) | (gain > high) | np.asarray(moved, dtype=bool)
    explains = (ratio > GAIN_EXPLAINS) & (np.asarray(significance) > GAIN_SIGNIFICANT)
    return np.asarray(outside & explains, dtype=bool)
