"""Compiled (numba, cached on disk) online prediction: the Gaussian process's, and the nearest
neighbours' search in a k-d tree built by scipy's cKDTree (its own query costs ~50 us of call
overhead for one point, whatever the library's size; this walks the same tree in ~2 us).

``se_exponents`` and ``weighted_sums`` are the two halves of a prediction around one ``np.exp``
(numpy's SIMD exp; numba's would call libm per element). The loops are laid out so that they
vectorise without fastmath; only the weighted sums allow reassociation.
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
def _circular(delta, period):  # type: ignore[no-untyped-def]
    """|delta| on a circle of ``period`` (0: on the line)."""
    d = abs(delta)
    if period > 0.0 and period - d < d:
        return period - d
    return d


@njit(cache=True, nogil=True, error_model="numpy")
def _box_distance(z, lo, hi, period):  # type: ignore[no-untyped-def]
    """Squared distance from z (d,) to the box [lo, hi] (d,) (on the torus of ``period``, 0:
    Euclidean): a lower bound of the distance to every point in it."""
    total = 0.0
    for i in range(z.size):
        if z[i] < lo[i]:
            d = min(_circular(lo[i] - z[i], period), _circular(z[i] - hi[i], period))
        elif z[i] > hi[i]:
            d = min(_circular(z[i] - hi[i], period), _circular(lo[i] - z[i], period))
        else:
            d = 0.0
        total += d * d
    return total


@njit(cache=True, nogil=True, error_model="numpy")
def tree_nearest(points, order, lo, hi, children, ranges, z, k, period):  # type: ignore[no-untyped-def]
    """Indices (m, k) of the k nearest points (M, d) to each row of z (m, d), nearest first
    (equal distances: the lower index first), by a depth-first walk of a k-d tree: node j holds
    points[order[ranges[j, 0]:ranges[j, 1]]] inside the box [lo[j], hi[j]]; its children are
    children[j] (-1: a leaf); node 0 is the root. period > 0: distances on the torus of that
    period in every coordinate (points and z in [0, period)); 0: Euclidean."""
    m_count, d = z.shape
    out = np.empty((m_count, k), dtype=np.intp)
    stack = np.empty(children.shape[0] + 1, dtype=np.intp)
    bounds = np.empty(children.shape[0] + 1)
    best_d = np.empty(k)
    for m in range(m_count):
        q = z[m]
        best_d[:] = np.inf
        out[m, :] = -1
        stack[0], bounds[0], top = 0, 0.0, 1
        while top > 0:
            top -= 1
            node, bound = stack[top], bounds[top]
            if bound > best_d[k - 1]:
                continue
            if children[node, 0] < 0:
                for p in range(ranges[node, 0], ranges[node, 1]):
                    index = order[p]
                    dist = 0.0
                    for i in range(d):
                        delta = _circular(points[index, i] - q[i], period)
                        dist += delta * delta
                    slot = k
                    while slot > 0 and (
                        dist < best_d[slot - 1]
                        or (dist == best_d[slot - 1] and index < out[m, slot - 1])
                    ):
                        slot -= 1
                    if slot < k:
                        for s in range(k - 1, slot, -1):
                            best_d[s], out[m, s] = best_d[s - 1], out[m, s - 1]
                        best_d[slot], out[m, slot] = dist, index
                continue
            near, far = children[node, 0], children[node, 1]
            near_bound = _box_distance(q, lo[near], hi[near], period)
            far_bound = _box_distance(q, lo[far], hi[far], period)
            if far_bound < near_bound:
                near, far, near_bound, far_bound = far, near, far_bound, near_bound
            stack[top], bounds[top] = far, far_bound  # the nearer child on top: walked first
            stack[top + 1], bounds[top + 1] = near, near_bound
            top += 2
    return out


def warm() -> None:
    """Compile (or load from the cache) the prediction kernels and every kernel below them."""
    from excite.excitation import warm as warm_objective

    warm_objective()
    x = np.zeros(2)
    k = se_exponents(x, np.zeros((2, 3)), np.ones((2, 1)), np.zeros((1, 3)))
    weighted_sums(np.zeros((1, 3)), k, np.zeros(1))
    leaf = np.array([[-1, -1]], dtype=np.intp)
    box = np.zeros((1, 2))
    tree_nearest(box, np.zeros(1, dtype=np.intp), box, box, leaf, np.array([[0, 1]]), box, 1, 0.0)
