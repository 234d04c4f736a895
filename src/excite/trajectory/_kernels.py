"""Compiled (numba, cached on disk) kernels of the trajectory layer: Fourier states (eq. 9-11)
and Remark 2 for a batch of amplitude vectors."""

from __future__ import annotations

import numpy as np
from numba import njit

from excite._jit import EXACT
from excite._jit import FAST as _JIT


def state_gather(n_joints: int, n_harmonics: int, per_joint: bool) -> np.ndarray:
    """fourier_states' ``gather`` (n, 2K): the index in solver variables x of each joint's
    coefficients [A_1..A_K, B_1..B_K] (shared amplitudes: the same row for every joint)."""
    n, k = n_joints, n_harmonics
    if not per_joint:
        return np.tile(np.arange(2 * k), (n, 1))
    index = np.arange(n)[:, None] * k + np.arange(k)
    return np.concatenate([index, index + n * k], axis=1)


@njit(**_JIT)
def fourier_states(x, gather, basis, q0):  # type: ignore[no-untyped-def]
    """q, dq, ddq (n, N) of eq. (9)-(11): coefficients x[gather] (n, 2K) times basis (3, 2K, N),
    plus q0 (n,) on the positions. A joint whose coefficients are those of an earlier joint
    (shared amplitudes) reuses its sums."""
    n, m = gather.shape
    ns = basis.shape[2]
    q = np.empty((n, ns))
    dq = np.empty((n, ns))
    ddq = np.empty((n, ns))
    for i in range(n):
        same = -1
        for e in range(i):
            if same < 0:
                equal = True
                for c in range(m):
                    equal = equal and gather[e, c] == gather[i, c]
                if equal:
                    same = e
        if same >= 0:
            for j in range(ns):
                q[i, j] = q[same, j]
                dq[i, j] = dq[same, j]
                ddq[i, j] = ddq[same, j]
            continue
        for j in range(ns):
            q[i, j] = 0.0
            dq[i, j] = 0.0
            ddq[i, j] = 0.0
        for c in range(m):
            w = x[gather[i, c]]
            for j in range(ns):
                q[i, j] += w * basis[0, c, j]
                dq[i, j] += w * basis[1, c, j]
                ddq[i, j] += w * basis[2, c, j]
    for i in range(n):
        for j in range(ns):
            q[i, j] += q0[i]
    return q, dq, ddq


@njit(**EXACT)
def remark2_batch(x, groups, projector, weights, rhs, allow_up):  # type: ignore[no-untyped-def]
    """Remark 2 for a batch of solver-layout amplitude vectors x (c, 2 g K): each group's
    [A; B] (2K,) times ``projector`` (2K, 2K) (the equalities (17)-(18)), then one uniform scale
    per vector that puts the tightest of (14)-(16) on its boundary (only down unless
    ``allow_up``). groups: g amplitude sets (1 shared, or n per joint); weights (K, 3):
    per-harmonic weights of (14)-(16); rhs (g, 3): their right-hand sides. Returns (c, 2 g K)."""
    count, nv = x.shape
    k = weights.shape[0]
    out = np.empty((count, nv))
    ab = np.empty(2 * k)
    for c in range(count):
        for g in range(groups):
            for h in range(k):
                ab[h] = x[c, g * k + h]
                ab[k + h] = x[c, groups * k + g * k + h]
            for j in range(2 * k):
                acc = 0.0
                for i in range(2 * k):
                    acc += ab[i] * projector[i, j]
                out[c, g * k + j if j < k else groups * k + g * k + j - k] = acc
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
        if not allow_up:
            scale = min(scale, 1.0)
        if scale < np.inf:
            for i in range(nv):
                out[c, i] *= scale
    return out


def warm() -> None:
    """Compile (or load from the cache) the trajectory kernels' signatures."""
    x = np.zeros(6)
    fourier_states(x, np.tile(np.arange(6), (6, 1)), np.zeros((3, 6, 4)), np.zeros(6))
    remark2_batch(np.zeros((1, 6)), 1, np.eye(6), np.ones((3, 3)), np.ones((1, 3)), True)
