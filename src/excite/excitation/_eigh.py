"""Compiled eigen-decomposition of a symmetric 10 x 10 matrix (the objective's Gram matrix), and
the accurate squared singular values of a tall matrix of 10 columns (the objective's Y_L).

Householder tridiagonalisation, then implicit QR steps with Wilkinson shifts (Golub & Van Loan,
Matrix Computations, 8.3). Written for the fixed size, so that its loops have known trip counts:
3x faster than LAPACK's dsyevd through numba at this size, with the same backward error (a few
ulp of the largest eigenvalue), and the same bits whatever the BLAS threading.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from excite._jit import EXACT, FAST

_N = 10
_EPS = 2.220446049250313e-16
_MAX_STEPS = 30 * _N  # QR steps; about 1.3 per eigenvalue are needed


@njit(**EXACT)
def eigh10(g):  # type: ignore[no-untyped-def]
    """Eigenvalues (10,), descending, and the eigenvectors as the columns of (10, 10) of the
    symmetric g (10, 10); NaN throughout if g is not finite (tested on the bits: the fastmath
    code may assume finite numbers, and inlining carries that assumption into this test).
    Always both: the eigenvalues alone, compiled apart, could differ in the last bit."""
    bits = g.view(np.uint64)  # integer tests: no floating-point flag can fold them away
    for i in range(_N):
        for k in range(_N):
            if (bits[i, k] >> np.uint64(52)) & np.uint64(0x7FF) == np.uint64(0x7FF):
                return np.full(_N, np.nan), np.full((_N, _N), np.nan)
    return _eigh10(g)


@njit(**FAST)
def _eigh10(g):  # type: ignore[no-untyped-def]
    a = g.copy()
    q = np.zeros((_N, _N))
    for i in range(_N):
        q[i, i] = 1.0
    d, e = _tridiagonalise(a, q)
    _qr_steps(d, e, q)
    lam = np.empty(_N)
    vec = np.empty((_N, _N))
    used = np.zeros(_N, dtype=np.bool_)
    for i in range(_N):  # selection sort, descending
        best = -1
        for k in range(_N):
            if not used[k] and (best < 0 or d[k] > d[best]):
                best = k
        used[best] = True
        lam[i] = d[best]
        for r in range(_N):
            vec[r, i] = q[r, best]
    return lam, vec


@njit(inline="always", **FAST)
def _tridiagonalise(a, q):  # type: ignore[no-untyped-def]
    """a = Q T Q^T in place: returns T's diagonal and sub-diagonal (e[k] = T[k+1, k]) and
    overwrites q (identity on entry) by Q = H_1 ... H_8."""
    d = np.empty(_N)
    e = np.zeros(_N)
    v = np.empty(_N)
    p = np.empty(_N)
    for k in range(_N - 2):
        norm2 = 0.0
        for i in range(k + 1, _N):
            norm2 += a[i, k] * a[i, k]
        if norm2 == 0.0:
            continue  # column already reduced: e[k] = 0
        x0 = a[k + 1, k]
        alpha = -np.sqrt(norm2) if x0 >= 0.0 else np.sqrt(norm2)  # no cancellation in v
        for i in range(k + 1, _N):
            v[i] = a[i, k]
        v[k + 1] -= alpha
        beta = 1.0 / (norm2 - alpha * x0)  # H = I - beta v v^T, beta = 2 / |v|^2
        vp = 0.0
        for i in range(k + 1, _N):
            acc = 0.0
            for j in range(k + 1, _N):
                acc += a[i, j] * v[j]
            p[i] = beta * acc
            vp += v[i] * p[i]
        half = 0.5 * beta * vp
        for i in range(k + 1, _N):
            p[i] -= half * v[i]
        for i in range(k + 1, _N):  # H A H = A - v p^T - p v^T on the trailing block
            for j in range(k + 1, _N):
                a[i, j] -= v[i] * p[j] + p[i] * v[j]
        e[k] = alpha
        for i in range(_N):
            acc = 0.0
            for j in range(k + 1, _N):
                acc += q[i, j] * v[j]
            acc *= beta
            for j in range(k + 1, _N):
                q[i, j] -= acc * v[j]
    for i in range(_N):
        d[i] = a[i, i]
    e[_N - 2] = a[_N - 1, _N - 2]
    return d, e


@njit(inline="always", **FAST)
def _qr_steps(d, e, q):  # type: ignore[no-untyped-def]
    """Diagonalise the tridiagonal (d, e) in place by implicit shifted QR steps, the rotations
    applied to q's columns."""
    hi = _N - 1
    steps = 0
    while hi > 0 and steps < _MAX_STEPS:
        for i in range(hi):
            if abs(e[i]) <= _EPS * (abs(d[i]) + abs(d[i + 1])):
                e[i] = 0.0
        if e[hi - 1] == 0.0:
            hi -= 1
            continue
        lo = hi - 1
        while lo > 0 and e[lo - 1] != 0.0:
            lo -= 1
        steps += 1
        delta = 0.5 * (d[hi - 1] - d[hi])  # Wilkinson shift from the trailing 2 x 2
        b = e[hi - 1]
        root = np.sqrt(delta * delta + b * b)
        mu = d[hi] - b * b / (delta + root if delta >= 0.0 else delta - root)
        x, z = d[lo] - mu, e[lo]
        for k in range(lo, hi):  # chase the bulge down the block
            r = np.sqrt(x * x + z * z)
            c, s = (1.0, 0.0) if r == 0.0 else (x / r, z / r)
            if k > lo:
                e[k - 1] = r
            dk, ek, dk1 = d[k], e[k], d[k + 1]
            d[k] = c * c * dk + 2.0 * c * s * ek + s * s * dk1
            d[k + 1] = s * s * dk - 2.0 * c * s * ek + c * c * dk1
            e[k] = c * s * (dk1 - dk) + (c * c - s * s) * ek
            if k + 1 < hi:
                z = s * e[k + 1]
                e[k + 1] = c * e[k + 1]
                x = e[k]
            for i in range(_N):
                qk, qk1 = q[i, k], q[i, k + 1]
                q[i, k] = c * qk + s * qk1
                q[i, k + 1] = c * qk1 - s * qk


@njit(**EXACT)  # the same bits inlined into a kernel or called from Python
def singular_values_squared10(y, scale):  # type: ignore[no-untyped-def]
    """The squared singular values (10,), descending, of the M x 10 matrix whose columns are
    the rows of y (10, ...) times ``scale`` (10,): the eigenvalues of its Gram, but accurate
    to a few ulp of the largest singular value (the Gram's eigenvalues lose sigma_max /
    sigma_min times more). Householder QR of the columns (Golub & Van Loan, 5.2), then
    one-sided Jacobi on R (8.6.3)."""
    a = y.reshape(_N, -1) * scale.reshape(_N, 1)  # a copy: row k is column k
    m = a.shape[1]
    r = np.zeros((_N, _N))  # row j: column j of R
    for k in range(min(_N, m)):
        norm2 = 0.0
        for t in range(k, m):
            norm2 += a[k, t] * a[k, t]
        if norm2 == 0.0:
            continue  # R[k, k] = 0 and the reflection is the identity
        x0 = a[k, k]
        alpha = -np.sqrt(norm2) if x0 >= 0.0 else np.sqrt(norm2)
        v = a[k, k:].copy()  # H = I - beta v v^T (a copy: the row loops below vectorise)
        v[0] -= alpha
        beta = 1.0 / (norm2 - alpha * x0)
        r[k, k] = alpha
        for j in range(k + 1, _N):
            row = a[j, k:]
            acc = 0.0
            for t in range(m - k):
                acc += v[t] * row[t]
            acc *= beta
            for t in range(m - k):
                row[t] -= acc * v[t]
            r[j, k] = row[0]
    for _ in range(_MAX_STEPS):  # sweeps of one-sided Jacobi rotations on R's columns
        rotated = False
        for p in range(_N - 1):
            for q in range(p + 1, _N):
                alpha, beta, gamma = 0.0, 0.0, 0.0
                for i in range(_N):
                    alpha += r[p, i] * r[p, i]
                    beta += r[q, i] * r[q, i]
                    gamma += r[p, i] * r[q, i]
                if abs(gamma) <= _EPS * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for i in range(_N):
                    rp, rq = r[p, i], r[q, i]
                    r[p, i] = c * rp - s * rq
                    r[q, i] = s * rp + c * rq
        if not rotated:
            break
    out = np.empty(_N)
    for j in range(_N):
        acc = 0.0
        for i in range(_N):
            acc += r[j, i] * r[j, i]
        out[j] = acc
    return -np.sort(-out)
