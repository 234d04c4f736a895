"""Compiled (numba, cached on disk) signed distances of capsule pairs, capsule-floor and
capsule-box pairs over a batch of configurations, with their exact gradients.

A pair's signed distance is the distance between the two bodies, or minus the depth of their
penetration (the shortest translation that separates them). For a capsule it is that of its
segment less the radius; segment-segment: Ericson's closest points (Real-Time Collision
Detection, 2005, Sec. 5.1.9); segment-box: the exact minimum of the convex, piecewise-quadratic
squared distance along the segment when apart, and the separating-axis penetration depth
(box face normals and segment x box edge directions: the facet normals of their Minkowski
difference) when the segment enters the box. Each pair gives a unit normal n (from the second
body to the first) and a point p of the first body's segment, with the witness points
w1 = p - r1 n on the first body and w2 = w1 - d n on the second. The gradient is the envelope
theorem's n . (dp1/dq - dp2/dq) at the witness points, with dp/dq_k = z_k x (p - o_k) for a
revolute joint k (axis z_k through o_k) and z_k for a prismatic one.

Inputs: placement rotations (n, 3, 3) and translations (n, 3), axes (n, 3), prismatic (n,),
q (T, n); capsule frames (C,), endpoints a, b (C, 3) in their frames, radii (C,); pairs as
kind (P,) (0: capsule-capsule, 1: capsule-floor, 2: capsule-box), first (P,) a capsule, second
(P,) a capsule or a box; floor height; boxes' rotations (B, 3, 3), centres (B, 3), half sizes
(B, 3).

The distances alone (the checks, the screens, the solver's values) come from
``distance_values_kernel``, laid out samples innermost (q (n, T), distances (P, T)) so that its
loops compile to SIMD code; on it build the bound between samples of the dense check
(``interval_bounds_kernel``) and the scale search of the planner's fallback
(``clear_scales_kernel``, one scale for all joints or one per joint).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from excite._jit import EXACT as _JIT
from excite.dynamics._kernels import axis_rotation, next_frame

SELF, FLOOR, BOX = 0, 1, 2
_TINY = 1e-18  # squared length below which a segment is a point


@njit(inline="always", **_JIT)
def _clamp01(x):  # type: ignore[no-untyped-def]
    return min(max(x, 0.0), 1.0)


@njit(inline="always", **_JIT)
def _closest_params(p1, d1, p2, d2):  # type: ignore[no-untyped-def]
    """Parameters (s, t) in [0, 1] of the closest points p1 + s d1, p2 + t d2 (Ericson)."""
    r0, r1, r2 = p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    f = d2[0] * r0 + d2[1] * r1 + d2[2] * r2
    if a <= _TINY and e <= _TINY:
        return 0.0, 0.0
    if a <= _TINY:
        return 0.0, _clamp01(f / e)
    c = d1[0] * r0 + d1[1] * r1 + d1[2] * r2
    if e <= _TINY:
        return _clamp01(-c / a), 0.0
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    denom = a * e - b * b
    s = _clamp01((b * f - c * e) / denom) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        return _clamp01(-c / a), 0.0
    if t > 1.0:
        return _clamp01((b - c) / a), 1.0
    return s, t


@njit(inline="always", **_JIT)
def _excess(x, h):  # type: ignore[no-untyped-def]
    """How far x lies outside [-h, h] (signed; 0 inside), without branches."""
    return max(x - h, 0.0) + min(x + h, 0.0)


@njit(inline="always", **_JIT)
def _slope(t, a, d, h):  # type: ignore[no-untyped-def]
    """Half the derivative of the squared distance of a + t d to the box [-h, h] (continuous,
    piecewise linear and nondecreasing in t)."""
    out = 0.0
    for k in range(3):
        out += d[k] * _excess(a[k] + t * d[k], h[k])
    return out


@njit(**_JIT)
def _segment_box_apart(a, d, h):  # type: ignore[no-untyped-def]
    """t* in [0, 1] minimising the distance of a + t d to the box [-h, h]: the root of the
    piecewise-linear slope, bracketed by its breakpoints (and 0, 1), interpolated exactly."""
    lo, hi = 0.0, 1.0
    s_lo, s_hi = _slope(0.0, a, d, h), _slope(1.0, a, d, h)
    if s_lo >= 0.0:
        return 0.0
    if s_hi <= 0.0:
        return 1.0
    for k in range(3):
        if d[k] == 0.0:
            continue
        inverse = 1.0 / d[k]
        for sign in (-1.0, 1.0):
            t = (sign * h[k] - a[k]) * inverse
            inside = lo < t < hi
            s = _slope(t, a, d, h)
            left, right = inside and s <= 0.0, inside and s > 0.0
            lo, s_lo = (t, s) if left else (lo, s_lo)
            hi, s_hi = (t, s) if right else (hi, s_hi)
    return lo + (hi - lo) * (-s_lo) / (s_hi - s_lo)


@njit(**_JIT)
def _segment_box(a, b, h):  # type: ignore[no-untyped-def]
    """Signed distance of the segment [a, b] to the box [-h, h] (box coordinates), with the
    segment's witness point p and the unit normal n from the box to it: (d, p0..2, n0..2)."""
    d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
    t = _segment_box_apart(a, d, h)
    p = (a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2])
    g0, g1, g2 = _excess(p[0], h[0]), _excess(p[1], h[1]), _excess(p[2], h[2])
    gap = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    if gap > 0.0:
        return gap, p[0], p[1], p[2], g0 / gap, g1 / gap, g2 / gap
    # The segment enters the box: the least overlap over the separating axes.
    best, best_axis, bp, bn = np.inf, 0, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    length = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    for axis in range(6):
        if axis == 0:
            u = (1.0, 0.0, 0.0)
        elif axis == 1:
            u = (0.0, 1.0, 0.0)
        elif axis == 2:
            u = (0.0, 0.0, 1.0)
        else:  # e_k x d, k = axis - 3
            if axis == 3:
                u = (0.0, -d[2], d[1])
            elif axis == 4:
                u = (d[2], 0.0, -d[0])
            else:
                u = (-d[1], d[0], 0.0)
            norm = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
            if norm <= 1e-9 * length or norm == 0.0:
                continue
            u = (u[0] / norm, u[1] / norm, u[2] / norm)
        pa = u[0] * a[0] + u[1] * a[1] + u[2] * a[2]
        pb = u[0] * b[0] + u[1] * b[1] + u[2] * b[2]
        extent = abs(u[0]) * h[0] + abs(u[1]) * h[1] + abs(u[2]) * h[2]
        if extent - min(pa, pb) <= max(pa, pb) + extent:  # push the segment along +u
            depth, normal, point = extent - min(pa, pb), u, a if pa <= pb else b
        else:
            depth, normal, point = max(pa, pb) + extent, (-u[0], -u[1], -u[2]), b if pa <= pb else a
        if depth < best:
            best, best_axis, bn = depth, axis, normal
            bp = (point[0], point[1], point[2])
    if best_axis >= 3:  # edge against edge: the segment's point nearest the box's supporting edge
        k = best_axis - 3
        e0 = (np.copysign(h[0], bn[0]), np.copysign(h[1], bn[1]), np.copysign(h[2], bn[2]))
        e_lo = (-h[0] if k == 0 else e0[0], -h[1] if k == 1 else e0[1], -h[2] if k == 2 else e0[2])
        e_d = (
            2.0 * h[0] if k == 0 else 0.0,
            2.0 * h[1] if k == 1 else 0.0,
            2.0 * h[2] if k == 2 else 0.0,
        )
        lam, _ = _closest_params(a, d, e_lo, e_d)
        bp = (a[0] + lam * d[0], a[1] + lam * d[1], a[2] + lam * d[2])
    return -max(best, 0.0), bp[0], bp[1], bp[2], bn[0], bn[1], bn[2]


@njit(**_JIT)
def _any_normal(d1, d2):  # type: ignore[no-untyped-def]
    """A unit vector for two segments that touch: across both, else across the first."""
    c = (
        d1[1] * d2[2] - d1[2] * d2[1],
        d1[2] * d2[0] - d1[0] * d2[2],
        d1[0] * d2[1] - d1[1] * d2[0],
    )
    norm = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    if norm > 1e-12:
        return c[0] / norm, c[1] / norm, c[2] / norm
    base = (1.0, 0.0, 0.0) if abs(d1[0]) <= abs(d1[2]) else (0.0, 0.0, 1.0)
    c = (
        d1[1] * base[2] - d1[2] * base[1],
        d1[2] * base[0] - d1[0] * base[2],
        d1[0] * base[1] - d1[1] * base[0],
    )
    norm = np.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    if norm > 1e-12:
        return c[0] / norm, c[1] / norm, c[2] / norm
    return 0.0, 0.0, 1.0


@njit(**_JIT)
def _frames(place_r, place_p, axes, prismatic, q, rot, pos, zax):  # type: ignore[no-untyped-def]
    """Poses of frames 0..n in the base frame, rot (n+1, 3, 3) and pos (n+1, 3), and the
    joint axes zax (n, 3) in the base frame, for one configuration q (n,); in place."""
    n = q.shape[0]
    for r in range(3):
        pos[0, r] = 0.0
        for c in range(3):
            rot[0, r, c] = 1.0 if r == c else 0.0
    for i in range(n):
        x, y, z = axes[i, 0], axes[i, 1], axes[i, 2]
        if prismatic[i]:
            m = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        else:
            m00, m01, m02, m10, m11, m12, m20, m21, m22 = axis_rotation(
                x, y, z, np.sin(q[i]), np.cos(q[i])
            )
            m = ((m00, m01, m02), (m10, m11, m12), (m20, m21, m22))
        for r in range(3):
            pos[i + 1, r] = pos[i, r] + (
                rot[i, r, 0] * place_p[i, 0]
                + rot[i, r, 1] * place_p[i, 1]
                + rot[i, r, 2] * place_p[i, 2]
            )
            t0 = (
                rot[i, r, 0] * place_r[i, 0, 0]
                + rot[i, r, 1] * place_r[i, 1, 0]
                + rot[i, r, 2] * place_r[i, 2, 0]
            )
            t1 = (
                rot[i, r, 0] * place_r[i, 0, 1]
                + rot[i, r, 1] * place_r[i, 1, 1]
                + rot[i, r, 2] * place_r[i, 2, 1]
            )
            t2 = (
                rot[i, r, 0] * place_r[i, 0, 2]
                + rot[i, r, 1] * place_r[i, 1, 2]
                + rot[i, r, 2] * place_r[i, 2, 2]
            )
            for c in range(3):
                rot[i + 1, r, c] = t0 * m[0][c] + t1 * m[1][c] + t2 * m[2][c]
            zax[i, r] = rot[i + 1, r, 0] * x + rot[i + 1, r, 1] * y + rot[i + 1, r, 2] * z
            if prismatic[i]:
                pos[i + 1, r] += zax[i, r] * q[i]


@njit(inline="always", **_JIT)
def _pull(grad, t, p, lo, hi, sign, n0, n1, n2, point, prismatic, zax, mom):  # type: ignore[no-untyped-def]
    """grad[t, p, k] = sign * n . dpoint/dq_k for joints lo <= k < hi: for a revolute joint
    n . (z x (point - o)) = z . (point x n) + n . (o x z), the moment o x z taken from mom."""
    c0 = point[1] * n2 - point[2] * n1
    c1 = point[2] * n0 - point[0] * n2
    c2 = point[0] * n1 - point[1] * n0
    for k in range(lo, hi):
        z0, z1, z2 = zax[k, 0], zax[k, 1], zax[k, 2]
        if prismatic[k]:
            grad[t, p, k] = sign * (n0 * z0 + n1 * z1 + n2 * z2)
        else:
            moment = n0 * mom[k, 0] + n1 * mom[k, 1] + n2 * mom[k, 2]
            grad[t, p, k] = sign * (z0 * c0 + z1 * c1 + z2 * c2 + moment)


@njit(**_JIT)
def distance_kernel(  # type: ignore[no-untyped-def]
    place_r, place_p, axes, prismatic, q,
    frame, cap_a, cap_b, radius,
    kind, first, second,
    floor_z, box_r, box_p, box_h,
    want_grad, want_points, dist, grad, points,
):  # fmt: skip
    """Signed distances dist (T, P), m; if want_grad their gradients grad (T, P, n) m/rad (or
    m/m), zero for the joints that move neither body; if want_points the witness points
    points (T, P, 2, 3), m, base frame. Outputs are filled in place."""
    n_samples, n = q.shape
    n_caps, n_pairs = frame.shape[0], kind.shape[0]
    rot = np.empty((n + 1, 3, 3))
    pos = np.empty((n + 1, 3))
    zax = np.empty((n, 3))
    mom = np.empty((n, 3))
    ends = np.empty((n_caps, 2, 3))
    local = np.empty((2, 3))
    for t in range(n_samples):
        _frames(place_r, place_p, axes, prismatic, q[t], rot, pos, zax)
        for k in range(n):  # moments o_k x z_k of the joint axes
            o0, o1, o2 = pos[k + 1, 0], pos[k + 1, 1], pos[k + 1, 2]
            mom[k, 0] = o1 * zax[k, 2] - o2 * zax[k, 1]
            mom[k, 1] = o2 * zax[k, 0] - o0 * zax[k, 2]
            mom[k, 2] = o0 * zax[k, 1] - o1 * zax[k, 0]
        for c in range(n_caps):
            f = frame[c]
            for r in range(3):
                ends[c, 0, r] = (
                    pos[f, r]
                    + rot[f, r, 0] * cap_a[c, 0]
                    + rot[f, r, 1] * cap_a[c, 1]
                    + rot[f, r, 2] * cap_a[c, 2]
                )
                ends[c, 1, r] = (
                    pos[f, r]
                    + rot[f, r, 0] * cap_b[c, 0]
                    + rot[f, r, 1] * cap_b[c, 1]
                    + rot[f, r, 2] * cap_b[c, 2]
                )
        for p in range(n_pairs):
            i = first[p]
            a1, b1 = ends[i, 0], ends[i, 1]
            d1 = (b1[0] - a1[0], b1[1] - a1[1], b1[2] - a1[2])
            other_frame, other_r, j = 0, 0.0, 0
            if kind[p] == SELF:
                j = second[p]
                a2, b2 = ends[j, 0], ends[j, 1]
                d2 = (b2[0] - a2[0], b2[1] - a2[1], b2[2] - a2[2])
                s, u = _closest_params(a1, d1, a2, d2)
                w = (a1[0] + s * d1[0], a1[1] + s * d1[1], a1[2] + s * d1[2])
                v = (a2[0] + u * d2[0], a2[1] + u * d2[1], a2[2] + u * d2[2])
                g = (w[0] - v[0], w[1] - v[1], w[2] - v[2])
                gap = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
                if gap > 1e-12:
                    n0, n1, n2 = g[0] / gap, g[1] / gap, g[2] / gap
                else:
                    n0, n1, n2 = _any_normal(d1, d2)
                other_frame, other_r = frame[j], radius[j]
            elif kind[p] == FLOOR:
                w = (a1[0], a1[1], a1[2]) if a1[2] <= b1[2] else (b1[0], b1[1], b1[2])
                v = w
                gap = w[2] - floor_z
                n0, n1, n2 = 0.0, 0.0, 1.0
            else:
                j = second[p]
                for e in range(2):  # endpoints into box coordinates: R^T (x - c)
                    for r in range(3):
                        local[e, r] = (
                            box_r[j, 0, r] * (ends[i, e, 0] - box_p[j, 0])
                            + box_r[j, 1, r] * (ends[i, e, 1] - box_p[j, 1])
                            + box_r[j, 2, r] * (ends[i, e, 2] - box_p[j, 2])
                        )
                gap, x0, x1, x2, m0, m1, m2 = _segment_box(local[0], local[1], box_h[j])
                w = (
                    box_p[j, 0] + box_r[j, 0, 0] * x0 + box_r[j, 0, 1] * x1 + box_r[j, 0, 2] * x2,
                    box_p[j, 1] + box_r[j, 1, 0] * x0 + box_r[j, 1, 1] * x1 + box_r[j, 1, 2] * x2,
                    box_p[j, 2] + box_r[j, 2, 0] * x0 + box_r[j, 2, 1] * x1 + box_r[j, 2, 2] * x2,
                )
                n0 = box_r[j, 0, 0] * m0 + box_r[j, 0, 1] * m1 + box_r[j, 0, 2] * m2
                n1 = box_r[j, 1, 0] * m0 + box_r[j, 1, 1] * m1 + box_r[j, 1, 2] * m2
                n2 = box_r[j, 2, 0] * m0 + box_r[j, 2, 1] * m1 + box_r[j, 2, 2] * m2
                v = w
            sd = gap - radius[i] - other_r
            dist[t, p] = sd
            if want_points:
                nn = (n0, n1, n2)
                for r in range(3):
                    points[t, p, 0, r] = w[r] - radius[i] * nn[r]
                    points[t, p, 1, r] = w[r] - (radius[i] + sd) * nn[r]
            if want_grad:
                fi = frame[i]
                for k in range(n):
                    grad[t, p, k] = 0.0
                if kind[p] == SELF and other_frame > fi:
                    _pull(grad, t, p, fi, other_frame, -1.0, n0, n1, n2, v, prismatic, zax, mom)
                else:
                    _pull(grad, t, p, other_frame, fi, 1.0, n0, n1, n2, w, prismatic, zax, mom)


# -- the value path, samples innermost ------------------------------------------------------------

BLOCK = 128  # configurations per block of the value kernel: its arrays stay in the L1/L2 cache
_SEGMENTS, _FIRST_POINT, _SECOND_POINT, _POINTS = 0, 1, 2, 3  # a self pair's shapes


@njit(**_JIT)
def _ends_block(frame_index, frame, cap_a, cap_b, needed, rot, pos, m, ends):  # type: ignore[no-untyped-def]
    """ends[c, :, :, :m] (end, coordinate, configuration) of the ``needed`` capsules c (C,) on
    frame ``frame_index``, whose poses are rot (3, 3, :m) and pos (3, :m)."""
    for c in range(frame.shape[0]):
        if frame[c] != frame_index or not needed[c]:
            continue
        for e in range(2):
            e0, e1, e2 = (
                (cap_a[c, 0], cap_a[c, 1], cap_a[c, 2])
                if e == 0
                else (cap_b[c, 0], cap_b[c, 1], cap_b[c, 2])
            )
            for r in range(3):
                for j in range(m):
                    ends[c, e, r, j] = pos[r, j] + (
                        rot[r, 0, j] * e0 + rot[r, 1, j] * e1 + rot[r, 2, j] * e2
                    )


@njit(**_JIT)
def _capsule_ends_block(
    place_r, place_p, axes, prismatic, q, start, m, frame, cap_a, cap_b, needed, ends
):  # type: ignore[no-untyped-def]
    """The ``needed`` capsules' ends (C, 2, 3, :m), base frame, at the configurations q[:, start
    : start + m] (q (n, T)): forward kinematics one frame at a time (``next_frame``), up to the
    last frame a needed capsule is on, in work arrays allocated here, joint positions copied in
    too (so that LLVM knows they do not overlap, and vectorises)."""
    n = 0
    for c in range(frame.shape[0]):
        if needed[c]:
            n = max(n, frame[c])
    rot, tmp, pos = np.empty((3, 3, m)), np.empty((3, 3, m)), np.empty((3, m))
    angle, trig = np.empty(m), np.empty((2, m))
    for r in range(3):
        for j in range(m):
            pos[r, j] = 0.0
        for c in range(3):
            one = 1.0 if r == c else 0.0
            for j in range(m):
                rot[r, c, j] = one
    _ends_block(0, frame, cap_a, cap_b, needed, rot, pos, m, ends)
    for i in range(n):
        for j in range(m):
            angle[j] = q[i, start + j]
        next_frame(place_r, place_p, axes, prismatic, i, angle, rot, tmp, trig, pos, m)
        _ends_block(i + 1, frame, cap_a, cap_b, needed, rot, pos, m, ends)


@njit(**_JIT)
def _self_block(ends, i, k, shape, a, e, radii, dist, p, start, m):  # type: ignore[no-untyped-def]
    """dist[p, start : start + m] of capsules i and k from their ends (C, 2, 3, :m): Ericson's
    closest points as in ``_closest_params``, its branches as selects (the shape, which of the
    segments is a point, is fixed per pair), so that the loop vectorises. a, e: the squared
    lengths of the segments (rigid: the same at every configuration)."""
    inv_a = 1.0 / a if shape == _SEGMENTS or shape == _SECOND_POINT else 0.0
    inv_e = 1.0 / e if shape == _SEGMENTS or shape == _FIRST_POINT else 0.0
    for j in range(m):
        p1x, p1y, p1z = ends[i, 0, 0, j], ends[i, 0, 1, j], ends[i, 0, 2, j]
        p2x, p2y, p2z = ends[k, 0, 0, j], ends[k, 0, 1, j], ends[k, 0, 2, j]
        d1x, d1y, d1z = ends[i, 1, 0, j] - p1x, ends[i, 1, 1, j] - p1y, ends[i, 1, 2, j] - p1z
        d2x, d2y, d2z = ends[k, 1, 0, j] - p2x, ends[k, 1, 1, j] - p2y, ends[k, 1, 2, j] - p2z
        r0, r1, r2 = p1x - p2x, p1y - p2y, p1z - p2z
        f = d2x * r0 + d2y * r1 + d2z * r2
        c = d1x * r0 + d1y * r1 + d1z * r2
        if shape == _POINTS:
            s, t = 0.0, 0.0
        elif shape == _FIRST_POINT:
            s, t = 0.0, _clamp01(f * inv_e)
        elif shape == _SECOND_POINT:
            s, t = _clamp01(-c * inv_a), 0.0
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            free = _clamp01((b * f - c * e) / denom)
            s = free if denom > 1e-12 * a * e else 0.0
            t = (b * s + f) * inv_e
            low, high = _clamp01(-c * inv_a), _clamp01((b - c) * inv_a)
            s = low if t < 0.0 else (high if t > 1.0 else s)
            t = _clamp01(t)
        g0 = r0 + s * d1x - t * d2x
        g1 = r1 + s * d1y - t * d2y
        g2 = r2 + s * d1z - t * d2z
        dist[p, start + j] = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2) - radii


@njit(inline="always", **_JIT)
def _box_slope(t, a0, a1, a2, d0, d1, d2, h0, h1, h2):  # type: ignore[no-untyped-def]
    """``_slope`` with scalar arguments: half the derivative of the squared distance of
    a + t d to the box [-h, h] at t."""
    return (
        d0 * _excess(a0 + t * d0, h0)
        + d1 * _excess(a1 + t * d1, h1)
        + d2 * _excess(a2 + t * d2, h2)
    )


@njit(inline="always", **_JIT)
def _bracket(t, s, lo, s_lo, hi, s_hi):  # type: ignore[no-untyped-def]
    """The bracket [lo, hi] of the slope's root narrowed by a breakpoint t with slope s (none
    if t is not inside (0, 1), e.g. inf or NaN for an axis the segment does not cross): as
    selects, so that the loop around it vectorises."""
    inside = (t > 0.0) & (t < 1.0)
    left = inside & (s <= 0.0) & (t > lo)
    right = inside & (s > 0.0) & (t < hi)
    return (t if left else lo), (s if left else s_lo), (t if right else hi), (s if right else s_hi)


@njit(**_JIT)
def _box_block(ends, i, rot, centre, h, radius, dist, p, start, m):  # type: ignore[no-untyped-def]
    """dist[p, start : start + m] of capsule i and the box (rotation rot (3, 3), centre (3,),
    half sizes h (3,)) from the capsule's ends (C, 2, 3, :m): the closest point of the segment
    as in ``_segment_box_apart`` (the root of the nondecreasing, piecewise-linear slope between
    its bracketing breakpoints, found with selects: order does not matter), vectorised; where
    the segment enters the box, the penetration depth one configuration at a time
    (``_segment_box``)."""
    local = np.empty((2, 3, m))
    for e in range(2):  # endpoints into box coordinates: R^T (x - c)
        for r in range(3):
            for j in range(m):
                local[e, r, j] = (
                    rot[0, r] * (ends[i, e, 0, j] - centre[0])
                    + rot[1, r] * (ends[i, e, 1, j] - centre[1])
                    + rot[2, r] * (ends[i, e, 2, j] - centre[2])
                )
    gap = np.empty(m)
    h0, h1, h2 = h[0], h[1], h[2]
    for j in range(m):
        a0, a1, a2 = local[0, 0, j], local[0, 1, j], local[0, 2, j]
        d0, d1, d2 = local[1, 0, j] - a0, local[1, 1, j] - a1, local[1, 2, j] - a2
        s_lo = _box_slope(0.0, a0, a1, a2, d0, d1, d2, h0, h1, h2)
        s_hi = _box_slope(1.0, a0, a1, a2, d0, d1, d2, h0, h1, h2)
        lo, hi, low_s, high_s = 0.0, 1.0, s_lo, s_hi
        for t in (
            (-h0 - a0) / d0, (h0 - a0) / d0, (-h1 - a1) / d1,
            (h1 - a1) / d1, (-h2 - a2) / d2, (h2 - a2) / d2,
        ):  # fmt: skip
            s = _box_slope(t, a0, a1, a2, d0, d1, d2, h0, h1, h2)
            lo, low_s, hi, high_s = _bracket(t, s, lo, low_s, hi, high_s)
        root = lo + (hi - lo) * (-low_s) / (high_s - low_s)
        t = 0.0 if s_lo >= 0.0 else (1.0 if s_hi <= 0.0 else root)
        g0 = _excess(a0 + t * d0, h0)
        g1 = _excess(a1 + t * d1, h1)
        g2 = _excess(a2 + t * d2, h2)
        gap[j] = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    for j in range(m):
        if gap[j] > 0.0:
            dist[p, start + j] = gap[j] - radius
        else:  # the segment enters the box
            dist[p, start + j] = _segment_box(local[0, :, j], local[1, :, j], h)[0] - radius


@njit(**_JIT)
def distance_values_kernel(  # type: ignore[no-untyped-def]
    place_r, place_p, axes, prismatic, q,
    frame, cap_a, cap_b, radius,
    kind, first, second,
    floor_z, box_r, box_p, box_h,
    dist,
):  # fmt: skip
    """distance_kernel's signed distances alone, dist (P, T), m, for configurations q (n, T),
    samples innermost: blocks of :data:`BLOCK` configurations, each step a loop over the block
    that compiles to SIMD code (but a box's penetration depth)."""
    count = q.shape[1]
    n_caps, n_pairs = frame.shape[0], kind.shape[0]
    length2 = np.empty(n_caps)  # squared segment lengths
    for c in range(n_caps):
        dx, dy, dz = cap_b[c, 0] - cap_a[c, 0], cap_b[c, 1] - cap_a[c, 1], cap_b[c, 2] - cap_a[c, 2]
        length2[c] = dx * dx + dy * dy + dz * dz
    needed = np.zeros(n_caps, dtype=np.bool_)  # the capsules of these pairs: no others' ends
    for p in range(n_pairs):
        needed[first[p]] = True
        if kind[p] == SELF:
            needed[second[p]] = True
    ends = np.empty((n_caps, 2, 3, BLOCK))
    for start in range(0, count, BLOCK):
        m = min(BLOCK, count - start)
        _capsule_ends_block(
            place_r, place_p, axes, prismatic, q, start, m, frame, cap_a, cap_b, needed, ends
        )
        for p in range(n_pairs):
            i = first[p]
            if kind[p] == SELF:
                k = second[p]
                a, e = length2[i], length2[k]
                shape = (_FIRST_POINT if a <= _TINY else 0) + (_SECOND_POINT if e <= _TINY else 0)
                _self_block(ends, i, k, shape, a, e, radius[i] + radius[k], dist, p, start, m)
            elif kind[p] == FLOOR:
                lift = floor_z + radius[i]
                for j in range(m):
                    dist[p, start + j] = min(ends[i, 0, 2, j], ends[i, 1, 2, j]) - lift
            else:
                k = second[p]
                _box_block(ends, i, box_r[k], box_p[k], box_h[k], radius[i], dist, p, start, m)


@njit(**_JIT)
def interval_bounds_kernel(dist, speed, accel, step, rates, margin, dense_pairs, dense_intervals):  # type: ignore[no-untyped-def]
    """Lower bounds of every pair's distance between consecutive configurations of a periodic
    motion: dist (P, N), m, at N configurations t = 0, h, .., (N-1) h (h = ``step``, s; the
    last interval wraps to the first), |dq| (n, N) there and accel (n,) >= |ddq| everywhere.
    In interval j a joint moves at most v_i = (|dq_i(t_j)| + |dq_i(t_j+1)| + h accel_i) / 2, so
    pair p's distance changes at most at speed rates[p] . v (``CollisionModel.rate_bounds``) and
    stays above min(d_j, d_j+1, (d_j + d_j+1 - h rates[p] . v) / 2). Marks the pairs (P,) and
    intervals (N,) whose bound falls below ``margin`` (dense_pairs, dense_intervals, in place)
    and returns (the least distance at the configurations, the least bound at or above
    ``margin``, inf if none)."""
    n_pairs, count = dist.shape
    n = speed.shape[0]
    least, bound = np.inf, np.inf
    dense_pairs[:] = False
    dense_intervals[:] = False
    v = np.empty(n)
    for j in range(count):
        following = j + 1 if j + 1 < count else 0
        for i in range(n):
            v[i] = 0.5 * (speed[i, j] + speed[i, following] + step * accel[i])
        for p in range(n_pairs):
            here, there = dist[p, j], dist[p, following]
            least = min(least, here)
            rate = 0.0
            for i in range(n):
                rate += rates[p, i] * v[i]
            low = min(min(here, there), 0.5 * (here + there - step * rate))
            if low < margin:
                dense_pairs[p] = True
                dense_intervals[j] = True
            else:
                bound = min(bound, low)
    return least, bound


@njit(**_JIT)
def _distances_at_scales(  # type: ignore[no-untyped-def]
    place_r, place_p, axes, prismatic,
    frame, cap_a, cap_b, radius, kind, first, second, floor_z, box_r, box_p, box_h,
    q0, motion, which, scales,
):  # fmt: skip
    """The distances (P, a T), m, of the pairs kind, first, second (P,) over the motions
    q0 + scales[a] * motion[c] (motion (C, n, T), each joint i's row times scales[a, i]) for the
    candidates c = which[a] at the per-joint scales ``scales`` (a, n), candidate-major."""
    count, n, size = which.size, motion.shape[1], motion.shape[2]
    joints = np.empty((n, count * size))
    for a in range(count):
        c = which[a]
        for i in range(n):
            s = scales[a, i]
            for j in range(size):
                joints[i, a * size + j] = q0[i] + s * motion[c, i, j]
    dist = np.empty((kind.shape[0], count * size))
    distance_values_kernel(
        place_r, place_p, axes, prismatic, joints,
        frame, cap_a, cap_b, radius, kind, first, second, floor_z, box_r, box_p, box_h, dist,
    )  # fmt: skip
    return dist


@njit(**_JIT)
def _least(dist, rows, count):  # type: ignore[no-untyped-def]
    """The least of dist[rows] (dist (P, count T), candidate-major) per candidate: (count,)."""
    size = dist.shape[1] // count
    least = np.full(count, np.inf)
    for a in range(count):
        for p in rows:
            for j in range(size):
                least[a] = min(least[a], dist[p, a * size + j])
    return least


@njit(**_JIT)
def _raise_scales(  # type: ignore[no-untyped-def]
    place_r, place_p, axes, prismatic,
    frame, cap_a, cap_b, radius, kind, first, second, floor_z, box_r, box_p, box_h,
    q0, motion, moves, scales, joint, low_m, target, steps, guard,
):  # fmt: skip
    """Raise each candidate's scale of joint ``joint`` (of every joint alike if ``joint`` < 0)
    from its value in ``scales`` (C, n), a passing end whose margin (least distance - target)
    is low_m (C,), towards 1 while every distance of q0 + scales * motion stays >= target (m):
    ``steps`` Illinois steps on the bracket [value, 1] for all unfinished candidates at once
    (each trial at least ``guard`` of its bracket inside it), keeping a passing end. scales and
    low_m are updated in place. moves (P, n): whether joint i moves pair p's bodies relative to
    each other; the pairs that joint ``joint`` does not move keep their distances while it is
    raised, so after the first trial only the others are computed again."""
    geometry = (place_r, place_p, axes, prismatic, frame, cap_a, cap_b, radius)
    env = (floor_z, box_r, box_p, box_h)
    count = scales.shape[0]
    column = max(joint, 0)
    low, high = scales[:, column].copy(), np.ones(count)
    which = np.flatnonzero(low < 1.0)
    if which.size == 0:
        return
    every = np.arange(kind.shape[0])
    changed, still = every, every[:0]
    if joint >= 0:
        changed = np.flatnonzero(moves[:, joint])
        still = np.flatnonzero(~moves[:, joint])
    trial_scales = _with_value(scales, which, joint, np.ones(which.size))
    dist = _distances_at_scales(
        *geometry, kind, first, second, *env, q0, motion, which, trial_scales
    )
    fixed = np.full(count, np.inf)  # the least distance of the pairs the joint does not move
    fixed[which] = _least(dist, still, which.size)
    high_m = np.full(count, -np.inf)
    high_m[which] = np.minimum(_least(dist, changed, which.size), fixed[which]) - target
    for c in which:
        if high_m[c] >= 0.0:
            low[c], low_m[c] = 1.0, high_m[c]
    moved = (kind[changed], first[changed], second[changed])
    kept = np.zeros(count)  # +1: the last step moved the low end, -1: the high end
    for _ in range(steps):
        which = np.flatnonzero(low < high)
        if which.size == 0:
            break
        trial = np.empty(which.size)
        for a in range(which.size):
            c = which[a]
            width = high[c] - low[c]
            s = low[c] + width * low_m[c] / (low_m[c] - high_m[c])
            trial[a] = min(max(s, low[c] + guard * width), high[c] - guard * width)
        trial_scales = _with_value(scales, which, joint, trial)
        dist = _distances_at_scales(*geometry, *moved, *env, q0, motion, which, trial_scales)
        least = np.minimum(_least(dist, np.arange(changed.size), which.size), fixed[which])
        margin = least - target
        for a in range(which.size):
            c = which[a]
            if margin[a] >= 0.0:
                if kept[c] > 0:
                    high_m[c] *= 0.5  # Illinois: an end kept twice counts half
                low[c], low_m[c], kept[c] = trial[a], margin[a], 1.0
            else:
                if kept[c] < 0:
                    low_m[c] *= 0.5
                high[c], high_m[c], kept[c] = trial[a], margin[a], -1.0
    for c in range(count):
        if joint < 0:
            scales[c, :] = low[c]
        else:
            scales[c, joint] = low[c]


@njit(**_JIT)
def _with_value(scales, which, joint, values):  # type: ignore[no-untyped-def]
    """scales[which] (a, n) with joint ``joint`` (every joint if < 0) set to values (a,)."""
    out = scales[which].copy()
    for a in range(which.size):
        if joint < 0:
            out[a, :] = values[a]
        else:
            out[a, joint] = values[a]
    return out


@njit(**_JIT)
def clear_scales_kernel(  # type: ignore[no-untyped-def]
    place_r, place_p, axes, prismatic,
    frame, cap_a, cap_b, radius, kind, first, second, floor_z, box_r, box_p, box_h,
    q0, motion, moves, target, steps, joint_steps, guard,
):  # fmt: skip
    """For the motions q0 + s motion[c] (motion (C, n, T)): per-joint scales s (C, n) in
    [0, 1] keeping every distance >= target (m) at all T configurations. First one scale for
    all joints, the largest by ``steps`` Illinois steps from the bracket [0, 1]; then, if
    ``joint_steps`` > 0, each joint's in turn (the first joint first) raised towards 1 by
    ``joint_steps`` steps, the others held: a joint that does not bring the arm near an
    obstacle keeps its whole motion. 1 where s = 1 passes, 0 for all if q0 itself does not.
    moves (P, n): whether joint i moves pair p's bodies relative to each other."""
    args = (place_r, place_p, axes, prismatic, frame, cap_a, cap_b, radius, kind, first, second)
    env = (floor_z, box_r, box_p, box_h)
    count, n = motion.shape[0], motion.shape[1]
    scales = np.zeros((count, n))
    at_rest = _distances_at_scales(*args, *env, q0, motion[:1], np.zeros(1, np.int64), scales[:1])
    rest = _least(at_rest, np.arange(kind.shape[0]), 1)
    if rest[0] < target:
        return scales
    low_m = np.full(count, rest[0] - target)
    _raise_scales(*args, *env, q0, motion, moves, scales, -1, low_m, target, steps, guard)
    if joint_steps > 0:
        for i in range(n):
            _raise_scales(
                *args, *env, q0, motion, moves, scales, i, low_m, target, joint_steps, guard
            )
    return scales
