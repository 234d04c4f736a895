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
STRUCTURE_LIMIT = 1.0  # structured RMS / noise RMS above which the model is said not to fit
BAND_FACTOR = 4.0  # torques (products and sines of q, dq, ddq) reach this many times q's band
MIN_OUT_OF_BAND = 0.2  # fraction of the spectrum that must lie outside the band to check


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
