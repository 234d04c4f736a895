"""Signal processing of logged joint positions: the motion's frequency band and zero-phase,
band-limited differentiation (dq, ddq from q when a log has no velocity columns).

A log that spans whole periods of a periodic trajectory (as excite's are) is differentiated
in the frequency domain, which is exact for a band-limited periodic motion (a period at a time
where the log is back at its start: a round trip's two halves); any other log with a
zero-phase Butterworth low-pass (scipy.signal.sosfiltfilt, padded over its transient) and
central differences, its ends left out where the filter's transient bends ddq. The cut-off
follows the motion's band edge, read from q's spectrum.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
SIGNAL_OVER_FLOOR = 100.0  # power ratio (20 dB) over the noise floor that counts as motion
DYNAMIC_RANGE = 1e-8  # power ratio to the strongest bin below which nothing counts
SPECTRAL_FACTOR = 3.0  # spectral cut-off / band edge of a periodic log
# A log that is not whole periods is low-passed at twice its band edge: found through a Hann
# window, that edge lies above the motion's last harmonic (the window's leakage), but a 4th-order
# filtfilt at the edge itself still took ~10 % off a harmonic at 0.75 of it (1.5 % of ddq).
BUTTERWORTH_FACTOR = 2.0
# ... and its first and last 2 / cut-off seconds are left out (at most a quarter of the log at
# each end): the filter's transient there bent ddq by up to 16 % of its peak (0.04 % after).
EDGE_CUTOFFS = 2.0
PERIODIC_TOL = 0.05  # |wrap-around jump| / largest step below which a log is periodic
MIN_PERIOD_SAMPLES = 16  # the fewest samples of a part of a periodic log differentiated alone


def band_edge(q: Array, step: float) -> float:
    """Highest frequency, Hz, of the motion q (T, n) sampled every ``step`` s: the last bin of
    q's spectrum that stands SIGNAL_OVER_FLOOR above the noise floor (the median of the upper
    half) and above DYNAMIC_RANGE times the strongest bin. A log that is not whole periods has
    its linear trend removed and a Hann window applied first, against spectral leakage. One
    joint at a time: the temporaries are the size of one column."""
    count = len(q)
    periodic = is_periodic(q)
    ramp = np.linspace(-1.0, 1.0, count)
    window = None if periodic else np.hanning(count)
    power = np.zeros(count // 2 + 1)
    for j in range(q.shape[1]):
        centred = q[:, j] - q[:, j].mean()
        if window is not None:
            centred = window * (centred - ramp * (ramp @ centred) / (ramp @ ramp))
        power += np.abs(np.fft.rfft(centred)) ** 2
    if power.max() <= 0:
        return 0.0
    floor = _median(power[len(power) // 2 :])
    above = np.flatnonzero(power > max(SIGNAL_OVER_FLOOR * floor, DYNAMIC_RANGE * power.max()))
    if not above.size:  # no bin stands above the noise: no motion (an arm at rest, its encoders)
        return 0.0
    return float(np.fft.rfftfreq(count, step)[above[-1]])


def _median(values: Array) -> float:
    """np.median of a 1-d array (np.median imports numpy.ma: ~20 ms of a fresh estimate)."""
    half = len(values) // 2
    if len(values) % 2:
        return float(np.partition(values, half)[half])
    low, high = np.partition(values, [half - 1, half])[half - 1 : half + 1]
    return 0.5 * float(low + high)


def is_periodic(q: Array) -> bool:
    """True when q (T, n) continues smoothly from its last sample to its first: the log spans
    whole periods."""
    steps = np.array([np.abs(np.diff(q[:, j])).max() for j in range(q.shape[1])])
    jump = np.abs(q[0] - (2 * q[-1] - q[-2]))
    return bool(np.all(jump <= PERIODIC_TOL * np.maximum(steps, 1e-12)))


def whole_periods(q: Array) -> int:
    """Into how many equal parts the periodic log q (T, n) splits, each back at its first
    sample where the next begins and itself whole periods (:func:`is_periodic`), the most
    such parts (1: none): a round trip's two halves, which are one motion and then the same
    backwards, each band-limited where the whole is not (its third derivative jumps where
    they meet)."""
    count = len(q)
    steps = np.array([np.abs(np.diff(q[:, j])).max() for j in range(q.shape[1])])
    tol = PERIODIC_TOL * np.maximum(steps, 1e-12)
    for parts in range(count // MIN_PERIOD_SAMPLES, 1, -1):
        if count % parts:
            continue
        size = count // parts
        starts = q[::size]
        if np.all(np.abs(starts - q[0]) <= tol) and all(
            is_periodic(q[k : k + size]) for k in range(0, count, size)
        ):
            return parts
    return 1


def differentiate(q: Array, step: float) -> tuple[Array, Array, Array, str, int]:
    """Low-passed q, dq and ddq (T, n) from positions q (T, n) sampled every ``step`` s, how
    ('spectral', 'butterworth' or 'constant'), and how many samples at each end are not to be
    used (the low-pass's edges; 0 for the others); one joint at a time, so that the
    temporaries are the size of one column."""
    nyquist = 0.5 / step
    edge = band_edge(q, step)
    if edge <= 0:
        return q.copy(), np.zeros_like(q), np.zeros_like(q), "constant", 0
    smooth, dq, ddq = np.empty_like(q), np.empty_like(q), np.empty_like(q)
    count = len(q)
    if is_periodic(q):
        size = count // whole_periods(q)
        for start in range(0, count, size):
            rows = slice(start, start + size)
            part = q[rows]
            omega = 2 * np.pi * np.fft.rfftfreq(size, step)
            part_edge = edge if size == count else band_edge(part, step)
            cutoff = min(SPECTRAL_FACTOR * part_edge, nyquist)
            keep = omega <= 2 * np.pi * cutoff
            for j in range(q.shape[1]):
                spectrum = np.fft.rfft(part[:, j]) * keep
                smooth[rows, j] = np.fft.irfft(spectrum, size)
                dq[rows, j] = np.fft.irfft(1j * omega * spectrum, size)
                ddq[rows, j] = np.fft.irfft(-(omega**2) * spectrum, size)
        return smooth, dq, ddq, "spectral", 0
    from scipy.signal import butter, sosfiltfilt  # here: importing scipy.signal takes ~1 s

    cutoff = min(BUTTERWORTH_FACTOR * edge, 0.8 * nyquist)
    sos = butter(4, cutoff, fs=1.0 / step, output="sos")
    pad = min(count - 1, round(3.0 / (cutoff * step)))  # the filter's transient, 3 / cut-off
    for j in range(q.shape[1]):
        smooth[:, j] = sosfiltfilt(sos, q[:, j], padlen=pad)
        dq[:, j] = np.gradient(smooth[:, j], step, edge_order=2)
        ddq[:, j] = np.gradient(dq[:, j], step, edge_order=2)
    trim = min(round(EDGE_CUTOFFS / (cutoff * step)), count // 4)
    return smooth, dq, ddq, "butterworth", trim
