"""Compiled (numba, cached on disk) pieces of the online path.

``se_exponents`` and ``weighted_sums`` are the two halves of a Gaussian-process prediction
around one ``np.exp`` (numpy's SIMD exp; numba's would call libm per element), and
``remark2_batch`` is the planner's post-processing (Remark 2) for a batch of amplitude vectors.
The loops are laid out so that they vectorise without fastmath; only the GP's weighted sums
allow reassociation.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def se_exponents(x, x_train_t, inv_sq, half_norms):  # type: ignore[no-untyped-def]
    """Exponents -sum_i (x_i - x_mi)^2 / (2 l_oi^2) of the squared-exponential kernel for every
    output o and training input m: (O, M).

    x (d,); x_train_t (d, M): the training inputs, transposed; inv_sq (d, O): 1 / l^2 per input
    and output; half_norms (O, M): the training inputs' sum_i x_mi^2 / (2 l_oi^2)."""
    d, m_count = x_train_t.shape
    outputs = inv_sq.shape[1]
    out = np.empty((outputs, m_count))
    for o in range(outputs):  # = x_m . (x / l^2) - |x_m|^2 / (2 l^2) - |x|^2 / (2 l^2)
        c = 0.0
        for i in range(d):
            c -= 0.5 * x[i] * x[i] * inv_sq[i, o]
        for m in range(m_count):
            out[o, m] = c - half_norms[o, m]
        for i in range(d):
            w = x[i] * inv_sq[i, o]
            for m in range(m_count):
                out[o, m] += x_train_t[i, m] * w
    return out


# Reassociation lets the sums run as SIMD partial sums (3x faster); the order is fixed by the
# compiled code, so a given installation always gives the same bits.
@njit(cache=True, nogil=True, error_model="numpy", fastmath={"reassoc", "contract"})
def weighted_sums(weights, k, offset):  # type: ignore[no-untyped-def]
    """offset[o] + sum_m weights[o, m] k[o, m] per output: (O,). weights, k: (O, M)."""
    outputs, m_count = k.shape
    out = np.empty(outputs)
    for o in range(outputs):
        acc = offset[o]
        for m in range(m_count):
            acc += weights[o, m] * k[o, m]
        out[o] = acc
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def remark2_batch(x, groups, projector, kk, weights, rhs, zero_acc):  # type: ignore[no-untyped-def]
    """Remark 2 for a batch of solver-layout amplitude vectors x (c, 2 g K): projection onto
    (17)-(18), then one uniform scale per vector to the boundary of (14)-(16). Returns (c, 2 g K).

    groups: g amplitude sets (1 shared, or n per joint); projector (2K, 2K): the orthogonal
    projector onto (17)-(18) with ddq(0) = 0, used when ``zero_acc``; otherwise the paper's
    mean subtraction with kk = (1..K). weights (K, 3): per-harmonic weights of (14)-(16); rhs
    (g, 3): their right-hand sides."""
    count, nv = x.shape
    k = kk.shape[0]
    out = np.empty((count, nv))
    sum_k = 0.0
    for h in range(k):
        sum_k += kk[h]
    ab = np.empty(2 * k)
    for c in range(count):
        for g in range(groups):
            for h in range(k):
                ab[h] = x[c, g * k + h]
                ab[k + h] = x[c, groups * k + g * k + h]
            if zero_acc:
                for j in range(2 * k):
                    acc = 0.0
                    for i in range(2 * k):
                        acc += ab[i] * projector[i, j]
                    out[c, g * k + j if j < k else groups * k + g * k + j - k] = acc
            else:
                a_dot = 0.0
                b_sum = 0.0
                for h in range(k):
                    a_dot += ab[h] * kk[h]
                    b_sum += ab[k + h]
                for h in range(k):
                    out[c, g * k + h] = ab[h] - a_dot / sum_k
                    out[c, groups * k + g * k + h] = ab[k + h] - b_sum / k
        scale = np.inf
        for g in range(groups):
            for j in range(3):
                used = 0.0
                for h in range(k):
                    a = out[c, g * k + h]
                    b = out[c, groups * k + g * k + h]
                    used += np.sqrt(a * a + b * b) * weights[h, j]
                if used > 0.0:
                    scale = min(scale, rhs[g, j] / used)
        if scale < np.inf:
            for i in range(nv):
                out[c, i] *= scale
    return out
