"""Compiled (numba, cached on disk) payload regressor Y_L and its reverse-mode derivative.

Same mathematics as ``regressor.py`` (the pure-numpy reference): Y_k = J_k^T [a] - (crm(v) J_k)^T [v]
per sample, with J the last frame's Jacobian, v, a its twist and spatial acceleration. Arrays are
laid out samples-last (structure of arrays) so that every inner loop runs over samples and
compiles to SIMD code. Model inputs: placement rotations (n, 3, 3), translations (n, 3), axes
(n, 3), prismatic (n,), a0_lin = -gravity (3,). States q, dq, ddq: (n, N).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from excite._jit import FAST as _JIT

# Cody-Waite split of pi/2 (fdlibm) and minimax polynomials on [-pi/4, pi/4] (Cephes): a sin/cos
# that LLVM can vectorise, unlike the libm call; accurate to ~1 ulp for |x| < 1e5.
_PIO2_HI = 1.57079632673412561417e00
_PIO2_LO = 6.07710050650619224932e-11
_TWO_OVER_PI = 0.636619772367581343076


@njit(inline="always", **_JIT)
def _sincos(x):  # type: ignore[no-untyped-def]
    k = np.rint(x * _TWO_OVER_PI)
    r = (x - k * _PIO2_HI) - k * _PIO2_LO
    z = r * r
    s = r + r * z * (
        -1.66666666666666307295e-1
        + z
        * (
            8.33333333332211858878e-3
            + z
            * (
                -1.98412698295895385996e-4
                + z
                * (
                    2.75573136213857245213e-6
                    + z * (-2.50507477628578072866e-8 + z * 1.58962301576546568060e-10)
                )
            )
        )
    )
    c = (
        1.0
        - 0.5 * z
        + z
        * z
        * (
            4.16666666666665929218e-2
            + z
            * (
                -1.38888888888730564116e-3
                + z
                * (
                    2.48015872888517045348e-5
                    + z
                    * (
                        -2.75573141792967388112e-7
                        + z * (2.08757008419747316778e-9 + z * -1.13585365213876817300e-11)
                    )
                )
            )
        )
    )
    quadrant = np.int64(k)
    swap = np.float64(quadrant & 1)  # branch-free quadrant selection keeps the loop vectorisable
    sign_s = 1.0 - 2.0 * np.float64((quadrant >> 1) & 1)
    sign_c = 1.0 - 2.0 * np.float64(((quadrant + 1) >> 1) & 1)
    return sign_s * (s + swap * (c - s)), sign_c * (c + swap * (s - c))


@njit(inline="always", **_JIT)
def sines_cosines(angle, trig, m):  # type: ignore[no-untyped-def]
    """trig[0, :m], trig[1, :m] = sin, cos of angle (:m), rad, in a loop of their own: fused
    into the loop that uses them, the polynomial and its quadrant selects crowd out the
    vector registers and that loop runs 3x slower."""
    for j in range(m):
        trig[0, j], trig[1, j] = _sincos(angle[j])


@njit(inline="always", **_JIT)
def _crm(x0, x1, x2, x3, x4, x5, y0, y1, y2, y3, y4, y5):  # type: ignore[no-untyped-def]
    """crm(x) y = [w x y_w, v x y_w + w x y_v] for twists x = [w, v], y."""
    return (
        x1 * y2 - x2 * y1,
        x2 * y0 - x0 * y2,
        x0 * y1 - x1 * y0,
        x4 * y2 - x5 * y1 + x1 * y5 - x2 * y4,
        x5 * y0 - x3 * y2 + x2 * y3 - x0 * y5,
        x3 * y1 - x4 * y0 + x0 * y4 - x1 * y3,
    )


@njit(inline="always", **_JIT)
def _crm_t(x0, x1, x2, x3, x4, x5, y0, y1, y2, y3, y4, y5):  # type: ignore[no-untyped-def]
    """crm(x)^T y = -[w x y_n + v x y_f, w x y_f] for twist x and wrench y."""
    return (
        -(x1 * y2 - x2 * y1 + x4 * y5 - x5 * y4),
        -(x2 * y0 - x0 * y2 + x5 * y3 - x3 * y5),
        -(x0 * y1 - x1 * y0 + x3 * y4 - x4 * y3),
        -(x1 * y5 - x2 * y4),
        -(x2 * y3 - x0 * y5),
        -(x0 * y4 - x1 * y3),
    )


@njit(inline="always", **_JIT)
def _six(x, k, j):  # type: ignore[no-untyped-def]
    """The 6-vector x[:, k, j] of a (6, n, N) array, as a tuple."""
    return x[0, k, j], x[1, k, j], x[2, k, j], x[3, k, j], x[4, k, j], x[5, k, j]


@njit(inline="always", **_JIT)
def _six_at(x, j):  # type: ignore[no-untyped-def]
    """The 6-vector x[:, j] of a (6, N) array, as a tuple."""
    return x[0, j], x[1, j], x[2, j], x[3, j], x[4, j], x[5, j]


@njit(inline="always", **_JIT)
def _row_at(x, k, j):  # type: ignore[no-untyped-def]
    """The 6-vector x[k, :, j] of an (n, 6, N) array, as a tuple."""
    return x[k, 0, j], x[k, 1, j], x[k, 2, j], x[k, 3, j], x[k, 4, j], x[k, 5, j]


@njit(inline="always", **_JIT)
def _dot6(x, y):  # type: ignore[no-untyped-def]
    return x[0] * y[0] + x[1] * y[1] + x[2] * y[2] + x[3] * y[3] + x[4] * y[4] + x[5] * y[5]


@njit(inline="always", **_JIT)
def _inertia_mul(w, k, j, x0, x1, x2, x3, x4, x5):  # type: ignore[no-untyped-def]
    """G(w) x with G the spatial inertia (eq. 12) of the 10-vector w[:, k, j]."""
    ixx, ixy, ixz, iyy, iyz, izz = _six(w, k, j)
    h0, h1, h2, m = w[6, k, j], w[7, k, j], w[8, k, j], w[9, k, j]
    return (
        ixx * x0 + ixy * x1 + ixz * x2 + h1 * x5 - h2 * x4,
        ixy * x0 + iyy * x1 + iyz * x2 + h2 * x3 - h0 * x5,
        ixz * x0 + iyz * x1 + izz * x2 + h0 * x4 - h1 * x3,
        x1 * h2 - x2 * h1 + m * x3,
        x2 * h0 - x0 * h2 + m * x4,
        x0 * h1 - x1 * h0 + m * x5,
    )


@njit(inline="always", **_JIT)
def axis_rotation(x, y, z, s, c):  # type: ignore[no-untyped-def]
    """The rotation by the angle of sine s and cosine c about the unit axis (x, y, z)
    (Rodrigues), row by row: (m00, m01, m02, m10, m11, m12, m20, m21, m22)."""
    v = 1.0 - c
    return (
        c + v * x * x, v * x * y - s * z, v * x * z + s * y,
        v * x * y + s * z, c + v * y * y, v * y * z - s * x,
        v * x * z - s * y, v * y * z + s * x, c + v * z * z,
    )  # fmt: skip


@njit(inline="always", **_JIT)
def next_frame(place_r, place_p, axes, prismatic, i, angle, rot, tmp, trig, pos, m):  # type: ignore[no-untyped-def]
    """Frame i's pose rot (3, 3, :m), pos (3, :m), base frame, moved on to frame i + 1 at
    joint i's positions angle (:m), in place (tmp (3, 3, :m), trig (2, :m): work). Every loop
    runs over the samples and reads one array while it writes another: inlined into a kernel
    whose arrays are its own, it vectorises."""
    ax0, ax1, ax2 = axes[i, 0], axes[i, 1], axes[i, 2]
    pp0, pp1, pp2 = place_p[i, 0], place_p[i, 1], place_p[i, 2]
    for r in range(3):
        for j in range(m):
            pos[r, j] += rot[r, 0, j] * pp0 + rot[r, 1, j] * pp1 + rot[r, 2, j] * pp2
        for c in range(3):
            pr0, pr1, pr2 = place_r[i, 0, c], place_r[i, 1, c], place_r[i, 2, c]
            for j in range(m):
                tmp[r, c, j] = rot[r, 0, j] * pr0 + rot[r, 1, j] * pr1 + rot[r, 2, j] * pr2
    if prismatic[i]:
        for r in range(3):
            for j in range(m):
                t0, t1, t2 = tmp[r, 0, j], tmp[r, 1, j], tmp[r, 2, j]
                rot[r, 0, j], rot[r, 1, j], rot[r, 2, j] = t0, t1, t2
                pos[r, j] += (t0 * ax0 + t1 * ax1 + t2 * ax2) * angle[j]
    else:
        sines_cosines(angle, trig, m)
        for j in range(m):
            s, cq = trig[0, j], trig[1, j]
            m00, m01, m02, m10, m11, m12, m20, m21, m22 = axis_rotation(ax0, ax1, ax2, s, cq)
            for r in range(3):
                a_, b_, c_ = tmp[r, 0, j], tmp[r, 1, j], tmp[r, 2, j]
                rot[r, 0, j] = a_ * m00 + b_ * m10 + c_ * m20
                rot[r, 1, j] = a_ * m01 + b_ * m11 + c_ * m21
                rot[r, 2, j] = a_ * m02 + b_ * m12 + c_ * m22


@njit(**_JIT)
def _frames(place_r, place_p, axes, prismatic, q):  # type: ignore[no-untyped-def]
    """Forward kinematics for states q (n, N): the last frame's rotation (3, 3, N) and origin
    (3, N), every joint frame's origin (n, 3, N) and axis (n, 3, N) in the base frame."""
    n, ns = q.shape
    rot = np.zeros((3, 3, ns))
    tmp = np.empty((3, 3, ns))
    pos = np.zeros((3, ns))
    trig = np.empty((2, ns))
    frame_pos = np.empty((n, 3, ns))
    axis_world = np.empty((n, 3, ns))
    for r in range(3):
        rot[r, r, :] = 1.0
    for i in range(n):
        next_frame(place_r, place_p, axes, prismatic, i, q[i], rot, tmp, trig, pos, ns)
        ax0, ax1, ax2 = axes[i, 0], axes[i, 1], axes[i, 2]
        for r in range(3):
            for j in range(ns):
                frame_pos[i, r, j] = pos[r, j]
                axis_world[i, r, j] = rot[r, 0, j] * ax0 + rot[r, 1, j] * ax1 + rot[r, 2, j] * ax2
    return rot, pos, frame_pos, axis_world


@njit(inline="always", **_JIT)
def tip_jacobian(rot, pos, frame_pos, axis_world, prismatic):  # type: ignore[no-untyped-def]
    """J (6, n, N) of the last frame, in that frame, from _frames' last rotation (3, 3, N) and
    origin (3, N) and every joint frame's origin and axis (n, 3, N), base frame."""
    n, _, ns = frame_pos.shape
    jac = np.empty((6, n, ns))
    for i in range(n):
        if prismatic[i]:  # branch outside the sample loop, which then vectorises
            for j in range(ns):
                w0, w1, w2 = axis_world[i, 0, j], axis_world[i, 1, j], axis_world[i, 2, j]
                for r in range(3):
                    jac[r, i, j] = 0.0
                    jac[3 + r, i, j] = rot[0, r, j] * w0 + rot[1, r, j] * w1 + rot[2, r, j] * w2
        else:
            for j in range(ns):
                w0, w1, w2 = axis_world[i, 0, j], axis_world[i, 1, j], axis_world[i, 2, j]
                d0 = pos[0, j] - frame_pos[i, 0, j]
                d1 = pos[1, j] - frame_pos[i, 1, j]
                d2 = pos[2, j] - frame_pos[i, 2, j]
                l0, l1, l2 = w1 * d2 - w2 * d1, w2 * d0 - w0 * d2, w0 * d1 - w1 * d0
                for r in range(3):
                    jac[r, i, j] = rot[0, r, j] * w0 + rot[1, r, j] * w1 + rot[2, r, j] * w2
                    jac[3 + r, i, j] = rot[0, r, j] * l0 + rot[1, r, j] * l1 + rot[2, r, j] * l2
    return jac


@njit(**_JIT)
def tip_state(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq):  # type: ignore[no-untyped-def]
    """J (6, n, N), g (6, N), v_n (6, N), a_n (6, N) and v_<k (n, 6, N) for states (n, N)."""
    n, ns = q.shape
    rot, pos, frame_pos, axis_world = _frames(place_r, place_p, axes, prismatic, q)
    jac = tip_jacobian(rot, pos, frame_pos, axis_world, prismatic)
    grav = np.zeros((6, ns))
    for r in range(3):
        for j in range(ns):
            grav[3 + r, j] = (
                rot[0, r, j] * a0_lin[0] + rot[1, r, j] * a0_lin[1] + rot[2, r, j] * a0_lin[2]
            )
    v = np.zeros((6, ns))
    a = grav.copy()
    v_before = np.empty((n, 6, ns))
    for k in range(n):
        for j in range(ns):
            d = dq[k, j]
            c0, c1, c2 = jac[0, k, j] * d, jac[1, k, j] * d, jac[2, k, j] * d
            c3, c4, c5 = jac[3, k, j] * d, jac[4, k, j] * d, jac[5, k, j] * d
            cr = _crm(v[0, j], v[1, j], v[2, j], v[3, j], v[4, j], v[5, j], c0, c1, c2, c3, c4, c5)
            dd = ddq[k, j]
            for r in range(6):
                v_before[k, r, j] = v[r, j]
                a[r, j] += jac[r, k, j] * dd + cr[r]
            v[0, j] += c0
            v[1, j] += c1
            v[2, j] += c2
            v[3, j] += c3
            v[4, j] += c4
            v[5, j] += c5
    return jac, grav, v, a, v_before


@njit(inline="always", **_JIT)
def _bracket_left(x0, x1, x2, x3, x4, x5, y0, y1, y2, y3, y4, y5):  # type: ignore[no-untyped-def]
    """x^T [y] (10,) for 6-vectors x, y, with [.] the paper's map (spatial.inertia_matrix_product)."""
    return (
        x0 * y0,
        x0 * y1 + x1 * y0,
        x0 * y2 + x2 * y0,
        x1 * y1,
        x1 * y2 + x2 * y1,
        x2 * y2,
        -x1 * y5 + x2 * y4 + x4 * y2 - x5 * y1,
        x0 * y5 - x2 * y3 - x3 * y2 + x5 * y0,
        -x0 * y4 + x1 * y3 + x3 * y1 - x4 * y0,
        x3 * y3 + x4 * y4 + x5 * y5,
    )


@njit(**_JIT)
def payload_regressor_kernel(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq):  # type: ignore[no-untyped-def]
    """Y (10, n, N) for states (n, N): Y[:, :, j].T is sample j's block of Y_L."""
    jac, _, v, a, _ = tip_state(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq)
    return regressor_at_state(jac, v, a)


@njit(inline="always", **_JIT)
def regressor_at_state(jac, v, a):  # type: ignore[no-untyped-def]
    """Y (10, n, N) from tip_state's J (6, n, N), v_n and a_n (6, N)."""
    _, n, ns = jac.shape
    out = np.empty((10, n, ns))
    for k in range(n):
        for j in range(ns):
            x0, x1, x2, x3, x4, x5 = _six(jac, k, j)
            v0, v1, v2, v3, v4, v5 = v[0, j], v[1, j], v[2, j], v[3, j], v[4, j], v[5, j]
            u = _crm(v0, v1, v2, v3, v4, v5, x0, x1, x2, x3, x4, x5)
            ya = _bracket_left(
                x0, x1, x2, x3, x4, x5, a[0, j], a[1, j], a[2, j], a[3, j], a[4, j], a[5, j]
            )
            yv = _bracket_left(u[0], u[1], u[2], u[3], u[4], u[5], v0, v1, v2, v3, v4, v5)
            for c in range(10):
                out[c, k, j] = ya[c] - yv[c]
    return out


@njit(**_JIT)
def payload_regressor_vjp_kernel(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq, weight):  # type: ignore[no-untyped-def]
    """Gradients of <weight, Y> w.r.t. q, dq, ddq, each (n, N); weight is (10, n, N) like Y.

    With G_k the spatial inertia of weight[k], <w_k, Y_k> = J_k^T G_k a - (crm(v) J_k)^T G_k v;
    reverse mode through a, v (and their dependence on J, dq, ddq), then J_i(q), g(q) with
    dJ_i/dq_k = crm(J_i) J_k for i < k and dg/dq_k = crm(g) J_k.
    """
    jac, grav, v, a, v_before = tip_state(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq)
    return regressor_vjp_at_state(jac, grav, v, a, v_before, dq, ddq, weight)


@njit(inline="always", **_JIT)
def regressor_vjp_at_state(jac, grav, v, a, v_before, dq, ddq, weight):  # type: ignore[no-untyped-def]
    """payload_regressor_vjp_kernel from tip_state's outputs (the forward pass done once).

    Each sample loop stores to one or two arrays and reads a few: few enough for LLVM's
    run-time alias checks, so that every one of them vectorises."""
    n, ns = dq.shape
    jac_bar = np.empty((6, n, ns))
    a_bar = np.zeros((6, ns))
    v_bar = np.zeros((6, ns))
    for k in range(n):
        for j in range(ns):  # d<w_k, Y_k>/dJ_k through [a] and crm(v)
            x0, x1, x2, x3, x4, x5 = _six(jac, k, j)
            v0, v1, v2, v3, v4, v5 = v[0, j], v[1, j], v[2, j], v[3, j], v[4, j], v[5, j]
            ga = _inertia_mul(weight, k, j, a[0, j], a[1, j], a[2, j], a[3, j], a[4, j], a[5, j])
            gv = _inertia_mul(weight, k, j, v0, v1, v2, v3, v4, v5)
            cv = _crm_t(v0, v1, v2, v3, v4, v5, gv[0], gv[1], gv[2], gv[3], gv[4], gv[5])
            for r in range(6):
                jac_bar[r, k, j] = ga[r] - cv[r]
        for j in range(ns):  # ... and d/da, d/dv
            x0, x1, x2, x3, x4, x5 = _six(jac, k, j)
            v0, v1, v2, v3, v4, v5 = v[0, j], v[1, j], v[2, j], v[3, j], v[4, j], v[5, j]
            gv = _inertia_mul(weight, k, j, v0, v1, v2, v3, v4, v5)
            gx = _inertia_mul(weight, k, j, x0, x1, x2, x3, x4, x5)
            u = _crm(v0, v1, v2, v3, v4, v5, x0, x1, x2, x3, x4, x5)
            gu = _inertia_mul(weight, k, j, u[0], u[1], u[2], u[3], u[4], u[5])
            cx = _crm_t(x0, x1, x2, x3, x4, x5, gv[0], gv[1], gv[2], gv[3], gv[4], gv[5])
            for r in range(6):
                a_bar[r, j] += gx[r]
                v_bar[r, j] += cx[r] - gu[r]
    q_bar = np.empty((n, ns))
    dq_bar = np.empty((n, ns))
    ddq_bar = np.empty((n, ns))
    e = np.empty((6, n, ns))
    for k in range(n):  # a += J_k ddq_k + crm(v_<k) J_k dq_k ; v += J_k dq_k
        for j in range(ns):
            ddq_bar[k, j] = _dot6(_six(jac, k, j), _six_at(a_bar, j))
        for j in range(ns):
            x0, x1, x2, x3, x4, x5 = _six(jac, k, j)
            p0, p1, p2, p3, p4, p5 = _row_at(v_before, k, j)
            pj = _crm(p0, p1, p2, p3, p4, p5, x0, x1, x2, x3, x4, x5)
            dq_bar[k, j] = _dot6(pj, _six_at(a_bar, j)) + _dot6(
                (x0, x1, x2, x3, x4, x5), _six_at(v_bar, j)
            )
        for j in range(ns):
            b0, b1, b2, b3, b4, b5 = _six_at(a_bar, j)
            p0, p1, p2, p3, p4, p5 = _row_at(v_before, k, j)
            pt = _crm_t(p0, p1, p2, p3, p4, p5, b0, b1, b2, b3, b4, b5)
            d, dd = dq[k, j], ddq[k, j]
            for r in range(6):
                jac_bar[r, k, j] += a_bar[r, j] * dd + (pt[r] + v_bar[r, j]) * d
        for j in range(ns):
            x0, x1, x2, x3, x4, x5 = _six(jac, k, j)
            b0, b1, b2, b3, b4, b5 = _six_at(a_bar, j)
            ek = _crm_t(x0, x1, x2, x3, x4, x5, b0, b1, b2, b3, b4, b5)
            d = dq[k, j]
            for r in range(6):
                e[r, k, j] = -ek[r] * d
    # e_k is the gradient w.r.t. v_<k = sum_{i<k} J_i dq_i: accumulate from the tip down.
    acc = np.zeros((6, ns))
    for i in range(n - 1, -1, -1):
        for j in range(ns):
            dq_bar[i, j] += _dot6(_six(jac, i, j), _six_at(acc, j))
        for j in range(ns):
            d = dq[i, j]
            for r in range(6):
                jac_bar[r, i, j] += acc[r, j] * d
        for j in range(ns):
            for r in range(6):
                acc[r, j] += e[r, i, j]
    # q enters through J_i (dJ_i/dq_k = crm(J_i) J_k, i < k) and g (dg/dq_k = crm(g) J_k).
    for j in range(ns):
        g0, g1, g2, g3, g4, g5 = _six_at(grav, j)
        b0, b1, b2, b3, b4, b5 = _six_at(a_bar, j)
        cg = _crm_t(g0, g1, g2, g3, g4, g5, b0, b1, b2, b3, b4, b5)
        for r in range(6):
            acc[r, j] = cg[r]
    for k in range(n):
        for j in range(ns):
            q_bar[k, j] = _dot6(_six(jac, k, j), _six_at(acc, j))
        for j in range(ns):
            x0, x1, x2, x3, x4, x5 = _six(jac, k, j)
            g0, g1, g2, g3, g4, g5 = _six(jac_bar, k, j)
            cj = _crm_t(x0, x1, x2, x3, x4, x5, g0, g1, g2, g3, g4, g5)
            for r in range(6):
                acc[r, j] += cj[r]
    return q_bar, dq_bar, ddq_bar
