"""Compiled (numba, cached on disk) kernels of the excitation objective: amplitudes -> states
-> Y_L -> Gram eigenvalues, one call per evaluation, and the pull-back for its gradient."""

from __future__ import annotations

import numpy as np
from numba import njit

from excite._jit import EXACT
from excite._jit import FAST as _JIT
from excite.dynamics._kernels import (
    _crm,
    axis_rotation,
    payload_regressor_kernel,
    regressor_at_state,
    regressor_vjp_at_state,
    sines_cosines,
    tip_jacobian,
    tip_state,
)
from excite.excitation._eigh import eigh10, singular_values_squared10
from excite.trajectory._kernels import fourier_states


@njit(**_JIT)
def objective_kernel(place_r, place_p, axes, prismatic, a0_lin, x, gather, basis, q0, scale):  # type: ignore[no-untyped-def]
    """For solver variables x: Y (10, n, N) of the trajectory and the eigenvalues (10,),
    descending, of (D Y)(D Y)^T with D = diag(scale)."""
    q, dq, ddq = fourier_states(x, gather, basis, q0)
    y = payload_regressor_kernel(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq)
    return y, eigh10(_gram(y, scale))[0]


@njit(**_JIT)  # not inlined: one machine code, so the same bits, for every caller
def _gram(y, scale):  # type: ignore[no-untyped-def]
    """(D Y)(D Y)^T (10, 10) of Y (10, n, N). Plain loops, not BLAS: the same bits whatever
    the BLAS threading; 2 x 2 blocks of entries per pass over the columns, so that each load
    feeds two products (1.5x faster than one entry per pass)."""
    flat = y.reshape(10, -1)
    gram = np.empty((10, 10))
    for a in range(0, 10, 2):
        for b in range(a, 10, 2):
            s00, s01, s10, s11 = 0.0, 0.0, 0.0, 0.0
            for j in range(flat.shape[1]):
                x0, x1, z0, z1 = flat[a, j], flat[a + 1, j], flat[b, j], flat[b + 1, j]
                s00 += x0 * z0
                s01 += x0 * z1
                s10 += x1 * z0
                s11 += x1 * z1
            gram[a, b], gram[a, b + 1], gram[a + 1, b + 1] = s00, s01, s11
            gram[a + 1, b] = s10  # (for b == a the lower entry of the block: replaced below)
    for a in range(10):
        for b in range(a, 10):
            gram[a, b] = gram[b, a] = gram[a, b] * scale[a] * scale[b]
    return gram


@njit(**_JIT)
def objective_state_kernel(
    place_r, place_p, axes, prismatic, a0_lin, x, gather, basis, q0, scale, function
):  # type: ignore[no-untyped-def]
    """objective_kernel's outputs, the eigenvectors (10, 10) as columns, the forward pass the
    gradient needs again (dq, ddq (n, N) and tip_state's J, g, v_n, a_n, v_<k, for
    :func:`objective_vjp_state_kernel` and :func:`objective_reverse_kernel`) and f of the
    criterion ``function`` from the eigenvalues (values_from_eigenvalues)."""
    q, dq, ddq = fourier_states(x, gather, basis, q0)
    jac, grav, v, a, v_before = tip_state(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq)
    y = regressor_at_state(jac, v, a)
    lam, vec = eigh10(_gram(y, scale))
    f = values_from_eigenvalues(lam.reshape(1, 10), np.zeros(1, dtype=np.bool_), function, 0.0)
    return y, lam, vec, (dq, ddq, jac, grav, v, a, v_before), f[0]


@njit(**_JIT)
def objective_vjp_state_kernel(state, weight):  # type: ignore[no-untyped-def]
    """The gradients of <weight, Y> (weight (10, n, N)) with respect to q, dq, ddq, (n, N)
    each (payload_regressor_vjp_kernel), from objective_state_kernel's forward pass."""
    dq, ddq, jac, grav, v, a, v_before = state
    return regressor_vjp_at_state(jac, grav, v, a, v_before, dq, ddq, weight)


@njit(**_JIT)
def objective_gradient_kernel(
    place_r, place_p, axes, prismatic, a0_lin, x, gather, basis, q0, scale, function, min_ratio
):  # type: ignore[no-untyped-def]
    """The whole gradient in one call, by the Gram route: the eigenvalues (10,), descending, of
    objective_kernel, df/dx (n_variables,) of the criterion ``function`` (0: 'paper', 1: 'cond',
    2: 'logdet'; of the singular values sqrt(eigenvalues)) and True; or (eigenvalues, zeros,
    False) if the smallest eigenvalue is at most min_ratio times the largest (too
    ill-conditioned for this route). With W = D V diag(F'(s)/s) V^T D the gradient of f with
    respect to Y is W Y (two rank-one terms for 'paper' and 'cond'), pulled back through the
    regressor to q, dq, ddq, then to the coefficients by the basis (3, 2K, N) and summed into
    x by ``gather`` (n, 2K)."""
    q, dq, ddq = fourier_states(x, gather, basis, q0)
    jac, grav, v, a, v_before = tip_state(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq)
    y = regressor_at_state(jac, v, a)
    lam, vec = eigh10(_gram(y, scale))
    if not lam[9] > min_ratio * lam[0]:
        return lam, np.zeros(x.shape[0]), False
    state = (dq, ddq, jac, grav, v, a, v_before)
    grad = _gradient_from_forward(y, lam, vec, state, gather, basis, scale, function, x.shape[0])
    return lam, grad, True


@njit(**_JIT)
def objective_reverse_kernel(y, lam, vec, state, gather, basis, scale, function, n_variables):  # type: ignore[no-untyped-def]
    """df/dx (n_variables,) from objective_state_kernel's outputs at x (its Gram well
    conditioned): objective_gradient_kernel's reverse pass, for a forward pass made earlier."""
    return _gradient_from_forward(y, lam, vec, state, gather, basis, scale, function, n_variables)


@njit(inline="always", **_JIT)
def _gradient_from_forward(y, lam, vec, state, gather, basis, scale, function, n_variables):  # type: ignore[no-untyped-def]
    """objective_gradient_kernel's reverse pass (see there) from its forward pass: Y (10, n, N),
    the Gram's eigenvalues and vectors, and tip_state's outputs with dq, ddq."""
    dq, ddq, jac, grav, v, a, v_before = state
    grad = np.zeros(n_variables)
    sv = np.sqrt(lam)
    ratio = np.zeros(10)  # F'(s) / s, of objective._criterion's derivative
    if function == 2:
        for i in range(10):
            ratio[i] = -2.0 / lam[i]
    else:
        ratio[0] = 1.0 / (sv[9] * sv[0])
        top = sv[0] + 1.0 if function == 0 else sv[0]
        ratio[9] = -top / (lam[9] * sv[9])
    n, ns = dq.shape
    flat = y.reshape(10, -1)
    weight = np.zeros((10, n * ns))
    if function == 2:  # W Y with W = D V diag(ratio) V^T D (10, 10)
        w = np.empty((10, 10))
        for r in range(10):
            for c in range(10):
                acc = 0.0
                for i in range(10):
                    acc += vec[r, i] * ratio[i] * vec[c, i]
                w[r, c] = scale[r] * acc * scale[c]
        for r in range(10):
            for c in range(10):
                wrc = w[r, c]
                for j in range(n * ns):
                    weight[r, j] += wrc * flat[c, j]
    else:  # 'paper', 'cond': F'(s) / s is nonzero for sigma_max and sigma_min alone, and
        # W Y = sum_i ratio_i (D v_i) (D v_i)^T Y is two rank-one terms
        u = np.empty(10)
        p = np.empty(n * ns)
        for i in (0, 9):
            for r in range(10):
                u[r] = scale[r] * vec[r, i]
            for j in range(n * ns):
                p[j] = 0.0
            for c in range(10):
                uc = u[c]
                for j in range(n * ns):
                    p[j] += uc * flat[c, j]
            for r in range(10):
                wr = ratio[i] * u[r]
                for j in range(n * ns):
                    weight[r, j] += wr * p[j]
    bars = regressor_vjp_at_state(jac, grav, v, a, v_before, dq, ddq, weight.reshape(10, n, ns))
    for i in range(n):
        for c in range(gather.shape[1]):
            acc = 0.0
            for d in range(3):
                bar = bars[d]
                for j in range(ns):
                    acc += bar[i, j] * basis[d, c, j]
            grad[gather[i, c]] += acc
    return grad


@njit(**_JIT)
def objective_eigenvalues_kernel(
    place_r, place_p, axes, prismatic, a0_lin, xs, gather, basis, q0, scale, gram_min
):  # type: ignore[no-untyped-def]
    """The eigenvalues (descending) of objective_kernel for each row of xs (c, n_variables):
    (c, 10), and (c,) where they are the accurate squared singular values instead (the Gram's
    lambda_min / lambda_max below ``gram_min``). One call for a batch of candidates."""
    out = np.empty((xs.shape[0], 10))
    accurate = np.zeros(xs.shape[0], dtype=np.bool_)
    for c in range(xs.shape[0]):
        x = xs[c].copy()  # the 1-d C array type objective_kernel is compiled for
        y, out[c] = objective_kernel(
            place_r, place_p, axes, prismatic, a0_lin, x, gather, basis, q0, scale
        )
        if not out[c, 9] > gram_min * out[c, 0]:
            out[c] = singular_values_squared10(y, scale)
            accurate[c] = True
    return out, accurate


@njit(**_JIT)
def objective_values_kernel(
    place_r, place_p, axes, prismatic, a0_lin, xs, gather, basis, q0, scale, gram_min, function,
    rank_tol,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """f (c,) of the criterion ``function`` (see criterion_values) for each row of xs (c,
    n_variables), from objective_eigenvalues_kernel (values_from_eigenvalues), and the
    eigenvalues (c, 10): a batch of values in one call."""
    lam, accurate = objective_eigenvalues_kernel(
        place_r, place_p, axes, prismatic, a0_lin, xs, gather, basis, q0, scale, gram_min
    )
    return values_from_eigenvalues(lam, accurate, function, rank_tol), lam


@njit(**EXACT)  # the same bits from every caller, Python's included
def criterion_values(sv, function):  # type: ignore[no-untyped-def]
    """The criterion ``function`` (0: 'paper', cond + 1/sigma_min; 1: 'cond'; 2: 'logdet', -2 sum
    log sigma) of the singular values sv (c, r), each row descending: (c,)."""
    count, r = sv.shape
    out = np.empty(count)
    for c in range(count):
        s_max, s_min = sv[c, 0], sv[c, r - 1]
        if function == 2:
            acc = 0.0
            for i in range(r):
                acc += np.log(sv[c, i])
            out[c] = -2.0 * acc
        elif function == 1:
            out[c] = s_max / s_min
        else:
            out[c] = s_max / s_min + 1.0 / s_min
    return out


@njit(**EXACT)
def values_from_eigenvalues(lam, accurate, function, rank_tol):  # type: ignore[no-untyped-def]
    """f (c,) of the criterion ``function`` from the eigenvalues lam (c, 10), descending, of the
    eigenvalue kernels (``accurate`` (c,): they are the squared singular values, the Gram being
    ill-conditioned), inf where those fall below rank_tol * sigma_max. (Whether lam is finite
    is for the caller to check: called from a fastmath kernel, a test here may be folded away.)"""
    count, r = lam.shape
    sv = np.empty((count, r))
    for c in range(count):
        for i in range(r):
            sv[c, i] = np.sqrt(max(lam[c, i], 0.0))
    out = criterion_values(sv, function)
    for c in range(count):
        if accurate[c] and not sv[c, r - 1] > rank_tol * sv[c, 0]:
            out[c] = np.inf
    return out


@njit(**_JIT)
def weighted_eigenvalues_kernel(
    place_r, place_p, axes, prismatic, a0_lin, subspace, link_phi, payload_phi, floor_sq,
    relative, smoothing, xs, gather, basis, q0, scale, gram_min,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """The weighted criteria for each row of xs (c, n_variables): the eigenvalues (c, 10),
    descending, of (D W Y)(D W Y)^T, W the row weights (row_weights) of the arm's torques tau'
    carrying payload_phi (1, 10) (criterion 'noise', excite.excitation.weighting); with a
    ``smoothing`` > 0 (rad/s), of S = (D P W Y)(D P W Y)^T, each joint's friction columns
    w dq, w tanh(dq / smoothing) projected out of its rows (criterion 'friction',
    excite.excitation.friction). And (c,): where they are the accurate squared singular values
    of D P W Y instead (the Gram's lambda_min / lambda_max below ``gram_min``)."""
    out = np.empty((xs.shape[0], 10))
    accurate = np.zeros(xs.shape[0], dtype=np.bool_)
    n = q0.shape[0]
    for c in range(xs.shape[0]):
        x = xs[c].copy()
        q, dq, ddq = fourier_states(x, gather, basis, q0)
        rot, pos = _link_frames(place_r, place_p, axes, prismatic, q)  # one pass for both:
        v, a = _link_motion(rot, pos, subspace, a0_lin, dq, ddq)  # the tip's motion for Y_L,
        wrench = _joint_wrenches(rot, pos, link_phi, payload_phi, v, a)  # the torques for w
        y = regressor_at_state(_tip_jacobian(rot, pos, axes, prismatic), v[n - 1], a[n - 1])
        w = row_weights(_joint_torques(subspace, wrench)[0], floor_sq, relative)[0]
        y = y * w
        if smoothing > 0.0:
            y = _without_friction(y, w, dq, smoothing)
        out[c] = eigh10(_gram(y, scale))[0]
        if not out[c, 9] > gram_min * out[c, 0]:
            out[c] = singular_values_squared10(y, scale)
            accurate[c] = True
    return out, accurate


@njit(**_JIT)
def weighted_gradient_kernel(
    place_r, place_p, axes, prismatic, a0_lin, subspace, link_phi, payload_phi, floor_sq,
    relative, smoothing, x, gather, basis, q0, scale, min_ratio,
):  # type: ignore[no-untyped-def]  # fmt: skip
    """The weighted criteria's gradient in one call, by the Gram route: the eigenvalues (10,),
    descending, of S = Z^T Z with Z = P W Y D (weighted_eigenvalues_kernel's matrix), df/dx
    (n_variables,) of f = -log det S and True; or (eigenvalues, zeros, False) where the smallest
    is at most min_ratio times the largest (the caller then takes the SVD route).

    With M = D S^-1 D, G = -2 M (P W Y) (10, n, N) is dF/d(P W Y) and, P being a projector,
    dF/d(W Y) too. Joint i's friction columns A_i = w (dq, tanh(dq / smoothing)) (N, 2) take
    dF/dA_i = -(G_i b_i) C_i, with b_i = (W Y)_i^T A_i and C_i = (A_i^T A_i)^-1 (as in
    excite.excitation.friction). G reaches Y as w G and the weights w(tau') as sum_r G_r Y_r
    plus A's dependence on w, then the torques' reverse pass; A's dependence on dq adds to
    dq's. smoothing 0: no friction columns (criterion 'noise')."""
    q, dq, ddq = fourier_states(x, gather, basis, q0)
    jac, grav, v, a, v_before = tip_state(place_r, place_p, axes, prismatic, a0_lin, q, dq, ddq)
    y = regressor_at_state(jac, v, a)
    tau, torque_state = arm_torques_state_kernel(
        place_r, place_p, axes, prismatic, a0_lin, subspace, link_phi, payload_phi, q, dq, ddq
    )
    w, dw = row_weights(tau[0], floor_sq, relative)
    n, ns = dq.shape
    u = np.empty((10, n, ns))  # W Y, then P W Y
    for r in range(10):
        for i in range(n):
            for j in range(ns):
                u[r, i, j] = w[i, j] * y[r, i, j]
    friction = smoothing > 0.0
    if friction:
        cols, inverse, slope = friction_columns_kernel(w, dq, smoothing)
    else:
        cols, inverse, slope = np.zeros((n, ns, 2)), np.zeros((n, 2, 2)), np.zeros((n, ns, 2))
    b = np.zeros((n, 10, 2))  # (W Y)_i^T A_i
    if friction:
        for i in range(n):
            c00, c01, c11 = inverse[i, 0, 0], inverse[i, 0, 1], inverse[i, 1, 1]
            for r in range(10):
                b0, b1 = 0.0, 0.0
                for j in range(ns):
                    b0 += cols[i, j, 0] * u[r, i, j]
                    b1 += cols[i, j, 1] * u[r, i, j]
                b[i, r, 0], b[i, r, 1] = b0, b1
                k0, k1 = c00 * b0 + c01 * b1, c01 * b0 + c11 * b1
                for j in range(ns):
                    u[r, i, j] -= cols[i, j, 0] * k0 + cols[i, j, 1] * k1
    lam, vec = eigh10(_gram(u, scale))
    if not lam[9] > min_ratio * lam[0]:
        return lam, np.zeros(x.shape[0]), False
    m = np.empty((10, 10))  # D S^-1 D
    for r in range(10):
        for c in range(10):
            acc = 0.0
            for k in range(10):
                acc += vec[r, k] * vec[c, k] / lam[k]
            m[r, c] = scale[r] * acc * scale[c]
    g = np.zeros((10, n, ns))  # dF/d(W Y), unscaled
    for r in range(10):
        for c in range(10):
            mrc = -2.0 * m[r, c]
            for i in range(n):
                for j in range(ns):
                    g[r, i, j] += mrc * u[c, i, j]
    w_bar = np.zeros((n, ns))  # dF/dw
    dq_extra = np.zeros((n, ns))  # dF/d(dq) through the friction columns
    y_bar = np.empty((10, n, ns))  # dF/dY
    for r in range(10):  # (every inner loop over the samples: contiguous, in SIMD)
        for i in range(n):
            for j in range(ns):
                w_bar[i, j] += g[r, i, j] * y[r, i, j]
                y_bar[r, i, j] = g[r, i, j] * w[i, j]
    if friction:
        t0 = np.zeros(ns)
        t1 = np.zeros(ns)
        for i in range(n):
            t0[:] = 0.0
            t1[:] = 0.0
            for r in range(10):
                b0, b1 = b[i, r, 0], b[i, r, 1]
                for j in range(ns):
                    t0[j] += g[r, i, j] * b0
                    t1[j] += g[r, i, j] * b1
            c00, c01, c11 = inverse[i, 0, 0], inverse[i, 0, 1], inverse[i, 1, 1]
            for j in range(ns):
                a_bar0 = -(t0[j] * c00 + t1[j] * c01)  # dF/dA_i, row j
                a_bar1 = -(t0[j] * c01 + t1[j] * c11)
                wij = w[i, j]
                w_bar[i, j] += (a_bar0 * cols[i, j, 0] + a_bar1 * cols[i, j, 1]) / wij
                dq_extra[i, j] = (a_bar0 * slope[i, j, 0] + a_bar1 * slope[i, j, 1]) * wij
    tau_bar = np.empty((1, n, ns))
    for i in range(n):
        for j in range(ns):
            tau_bar[0, i, j] = w_bar[i, j] * dw[i, j]
    through_w = arm_torques_reverse_kernel(
        subspace, link_phi, payload_phi, dq, ddq, torque_state, tau_bar
    )
    through_y = regressor_vjp_at_state(jac, grav, v, a, v_before, dq, ddq, y_bar)
    grad = np.zeros(x.shape[0])
    for d in range(3):
        bar = through_y[d] + through_w[d]
        if d == 1:
            bar += dq_extra
        for i in range(n):
            for c in range(gather.shape[1]):
                acc = 0.0
                for j in range(ns):
                    acc += bar[i, j] * basis[d, c, j]
                grad[gather[i, c]] += acc
    return lam, grad, True


@njit(**_JIT)
def _tip_jacobian(rot, pos, axes, prismatic):  # type: ignore[no-untyped-def]
    """The last frame's Jacobian J (6, n, N), in that frame, from the link frames of
    _link_frames (rot (n, 3, 3, N), pos (n, 3, N)): tip_state's J without a second pass of
    sines and cosines. A joint's axis is the same in its frame before and after its motion."""
    n, _, _, ns = rot.shape
    world = np.zeros((3, 3, ns))  # frame i's axes in the base frame
    tmp = np.empty((3, 3, ns))
    origin = np.zeros((3, ns))
    frame_pos = np.empty((n, 3, ns))
    axis_world = np.empty((n, 3, ns))
    for r in range(3):
        for j in range(ns):
            world[r, r, j] = 1.0
    for i in range(n):
        ri, pi = rot[i], pos[i]
        for r in range(3):
            for j in range(ns):
                origin[r, j] += (
                    world[r, 0, j] * pi[0, j] + world[r, 1, j] * pi[1, j]
                    + world[r, 2, j] * pi[2, j]
                )  # fmt: skip
                frame_pos[i, r, j] = origin[r, j]
            for c in range(3):
                for j in range(ns):
                    tmp[r, c, j] = (
                        world[r, 0, j] * ri[0, c, j] + world[r, 1, j] * ri[1, c, j]
                        + world[r, 2, j] * ri[2, c, j]
                    )  # fmt: skip
        ax0, ax1, ax2 = axes[i, 0], axes[i, 1], axes[i, 2]
        for r in range(3):
            for j in range(ns):
                world[r, 0, j] = tmp[r, 0, j]
                world[r, 1, j] = tmp[r, 1, j]
                world[r, 2, j] = tmp[r, 2, j]
                axis_world[i, r, j] = tmp[r, 0, j] * ax0 + tmp[r, 1, j] * ax1 + tmp[r, 2, j] * ax2
    return tip_jacobian(world, origin, frame_pos, axis_world, prismatic)


@njit(inline="always", **_JIT)
def _pinv2(g00, g01, g11):  # type: ignore[no-untyped-def]
    """The pseudo-inverse (c00, c01, c11) of the Gram [[g00, g01], [g01, g11]] of two columns:
    its inverse, G / trace(G)^2 where the columns are parallel to 1e-12 (rank 1), 0 for none."""
    det = g00 * g11 - g01 * g01
    trace = g00 + g11
    if det > 1e-12 * g00 * g11:  # (A^T A)^-1
        return g11 / det, -g01 / det, g00 / det
    if trace > 0.0:  # rank 1: pinv(G) = G / trace(G)^2
        return g00 / trace**2, g01 / trace**2, g11 / trace**2
    return 0.0, 0.0, 0.0


@njit(**EXACT)
def friction_columns_kernel(w, dq, smoothing):  # type: ignore[no-untyped-def]
    """For noise weights w and velocities dq (n, N) each: each joint's friction columns
    a = (w dq, w tanh(dq / smoothing)) (n, N, 2), their Grams' pseudo-inverses (n, 2, 2)
    (as in _without_friction) and da/d(dq) / w (n, N, 2)."""
    n, ns = dq.shape
    a = np.empty((n, ns, 2))
    slope = np.empty((n, ns, 2))
    c = np.empty((n, 2, 2))
    for i in range(n):
        g00, g01, g11 = 0.0, 0.0, 0.0
        for j in range(ns):
            coulomb = np.tanh(dq[i, j] / smoothing)
            a0, a1 = w[i, j] * dq[i, j], w[i, j] * coulomb
            a[i, j, 0], a[i, j, 1] = a0, a1
            slope[i, j, 0], slope[i, j, 1] = 1.0, (1.0 - coulomb * coulomb) / smoothing
            g00 += a0 * a0
            g01 += a0 * a1
            g11 += a1 * a1
        c00, c01, c11 = _pinv2(g00, g01, g11)
        c[i, 0, 0], c[i, 0, 1], c[i, 1, 0], c[i, 1, 1] = c00, c01, c01, c11
    return a, c, slope


@njit(**_JIT)
def _without_friction(y, w, dq, smoothing):  # type: ignore[no-untyped-def]
    """P_i y (10, n, N) for each joint i's rows: y less its least-squares fit by the friction
    columns a = (w dq, w tanh(dq / smoothing)) (N, 2) of those rows; a column pair of rank 1
    or 0 is handled as the pseudo-inverse does."""
    _, n, ns = y.shape
    out = np.empty_like(y)
    a0 = np.empty(ns)
    a1 = np.empty(ns)
    for i in range(n):
        for j in range(ns):
            a0[j] = w[i, j] * dq[i, j]
            e = np.exp(-2.0 * abs(dq[i, j] / smoothing))  # tanh by exp: 3x faster, in SIMD
            a1[j] = w[i, j] * np.copysign((1.0 - e) / (1.0 + e), dq[i, j])
        g00, g01, g11 = 0.0, 0.0, 0.0
        for j in range(ns):
            g00 += a0[j] * a0[j]
            g01 += a0[j] * a1[j]
            g11 += a1[j] * a1[j]
        c00, c01, c11 = _pinv2(g00, g01, g11)
        for r in range(10):
            b0, b1 = 0.0, 0.0
            for j in range(ns):
                b0 += a0[j] * y[r, i, j]
                b1 += a1[j] * y[r, i, j]
            k0, k1 = c00 * b0 + c01 * b1, c01 * b0 + c11 * b1
            for j in range(ns):
                out[r, i, j] = y[r, i, j] - a0[j] * k0 - a1[j] * k1
    return out


@njit(**EXACT)  # exact: the same bits inlined into a kernel or called from Python
def row_weights(tau, floor_sq, relative):  # type: ignore[no-untyped-def]
    """Criterion 'noise''s row weights w = 1/sigma and dw/dtau' (n, N) at the arm's torques tau'
    (n, N): sigma = sqrt(floor_sq + (relative tau')^2), floor_sq (n, 1)."""
    b_tau = relative * tau
    sigma_sq = floor_sq + b_tau * b_tau
    w = 1.0 / np.sqrt(sigma_sq)
    return w, -relative * b_tau * w / sigma_sq


# -- joint torques of the arm with payload variants (Featherstone's RNEA) and their adjoint ------


@njit(inline="always", **_JIT)
def _row(x, i):  # type: ignore[no-untyped-def]
    """x[i, :6] as a tuple."""
    return x[i, 0], x[i, 1], x[i, 2], x[i, 3], x[i, 4], x[i, 5]


@njit(inline="always", **_JIT)
def _col(x, j):  # type: ignore[no-untyped-def]
    """x[:6, j] of a (6, N) array as a tuple."""
    return x[0, j], x[1, j], x[2, j], x[3, j], x[4, j], x[5, j]


@njit(inline="always", **_JIT)
def _at(x, i, j):  # type: ignore[no-untyped-def]
    """x[i, :6, j] of an (n, 6, N) array as a tuple."""
    return x[i, 0, j], x[i, 1, j], x[i, 2, j], x[i, 3, j], x[i, 4, j], x[i, 5, j]


@njit(inline="always", **_JIT)
def _inertia_times(phi, x0, x1, x2, x3, x4, x5):  # type: ignore[no-untyped-def]
    """G(phi) x: the spatial inertia (eq. 12) of phi (10,) times the twist x."""
    ixx, ixy, ixz, iyy, iyz, izz = phi[0], phi[1], phi[2], phi[3], phi[4], phi[5]
    h0, h1, h2, m = phi[6], phi[7], phi[8], phi[9]
    return (
        ixx * x0 + ixy * x1 + ixz * x2 + h1 * x5 - h2 * x4,
        ixy * x0 + iyy * x1 + iyz * x2 + h2 * x3 - h0 * x5,
        ixz * x0 + iyz * x1 + izz * x2 + h0 * x4 - h1 * x3,
        x1 * h2 - x2 * h1 + m * x3,
        x2 * h0 - x0 * h2 + m * x4,
        x0 * h1 - x1 * h0 + m * x5,
    )


@njit(inline="always", **_JIT)
def _to_child(r, p, j, x0, x1, x2, x3, x4, x5):  # type: ignore[no-untyped-def]
    """X x: a twist of frame i-1 in frame i, whose axes are the columns of r[:, :, j] and whose
    origin is p[:, j] (both in frame i-1)."""
    l0 = x3 + x1 * p[2, j] - x2 * p[1, j]
    l1 = x4 + x2 * p[0, j] - x0 * p[2, j]
    l2 = x5 + x0 * p[1, j] - x1 * p[0, j]
    return (
        r[0, 0, j] * x0 + r[1, 0, j] * x1 + r[2, 0, j] * x2,
        r[0, 1, j] * x0 + r[1, 1, j] * x1 + r[2, 1, j] * x2,
        r[0, 2, j] * x0 + r[1, 2, j] * x1 + r[2, 2, j] * x2,
        r[0, 0, j] * l0 + r[1, 0, j] * l1 + r[2, 0, j] * l2,
        r[0, 1, j] * l0 + r[1, 1, j] * l1 + r[2, 1, j] * l2,
        r[0, 2, j] * l0 + r[1, 2, j] * l1 + r[2, 2, j] * l2,
    )


@njit(inline="always", **_JIT)
def _to_parent(r, p, j, y0, y1, y2, y3, y4, y5):  # type: ignore[no-untyped-def]
    """X^T y: a wrench (or a twist's adjoint) of frame i in frame i-1 (see ``_to_child``)."""
    f0 = r[0, 0, j] * y3 + r[0, 1, j] * y4 + r[0, 2, j] * y5
    f1 = r[1, 0, j] * y3 + r[1, 1, j] * y4 + r[1, 2, j] * y5
    f2 = r[2, 0, j] * y3 + r[2, 1, j] * y4 + r[2, 2, j] * y5
    return (
        r[0, 0, j] * y0 + r[0, 1, j] * y1 + r[0, 2, j] * y2 + p[1, j] * f2 - p[2, j] * f1,
        r[1, 0, j] * y0 + r[1, 1, j] * y1 + r[1, 2, j] * y2 + p[2, j] * f0 - p[0, j] * f2,
        r[2, 0, j] * y0 + r[2, 1, j] * y1 + r[2, 2, j] * y2 + p[0, j] * f1 - p[1, j] * f0,
        f0,
        f1,
        f2,
    )


@njit(inline="always", **_JIT)
def _crf(x0, x1, x2, x3, x4, x5, y0, y1, y2, y3, y4, y5):  # type: ignore[no-untyped-def]
    """crf(x) y = -crm(x)^T y = [w x y_n + v x y_f, w x y_f] for a twist x and a wrench y."""
    return (
        x1 * y2 - x2 * y1 + x4 * y5 - x5 * y4,
        x2 * y0 - x0 * y2 + x5 * y3 - x3 * y5,
        x0 * y1 - x1 * y0 + x3 * y4 - x4 * y3,
        x1 * y5 - x2 * y4,
        x2 * y3 - x0 * y5,
        x0 * y4 - x1 * y3,
    )


@njit(**_JIT)
def _link_frames(place_r, place_p, axes, prismatic, q):  # type: ignore[no-untyped-def]
    """Per joint i and sample: rotation (n, 3, 3, N), columns frame i's axes in frame i-1, and
    origin (n, 3, N) of frame i in frame i-1, for states q (n, N)."""
    n, ns = q.shape
    rot = np.empty((n, 3, 3, ns))
    pos = np.empty((n, 3, ns))
    trig = np.empty((2, ns))
    for i in range(n):
        ax0, ax1, ax2 = axes[i, 0], axes[i, 1], axes[i, 2]
        if prismatic[i]:
            for r in range(3):
                along = place_r[i, r, 0] * ax0 + place_r[i, r, 1] * ax1 + place_r[i, r, 2] * ax2
                for j in range(ns):
                    pos[i, r, j] = place_p[i, r] + along * q[i, j]
                    for c in range(3):
                        rot[i, r, c, j] = place_r[i, r, c]
            continue
        for r in range(3):
            for j in range(ns):
                pos[i, r, j] = place_p[i, r]
        sines_cosines(q[i], trig, ns)
        for j in range(ns):
            s, cq = trig[0, j], trig[1, j]
            m00, m01, m02, m10, m11, m12, m20, m21, m22 = axis_rotation(ax0, ax1, ax2, s, cq)
            for r in range(3):
                a_, b_, c_ = place_r[i, r, 0], place_r[i, r, 1], place_r[i, r, 2]
                rot[i, r, 0, j] = a_ * m00 + b_ * m10 + c_ * m20
                rot[i, r, 1, j] = a_ * m01 + b_ * m11 + c_ * m21
                rot[i, r, 2, j] = a_ * m02 + b_ * m12 + c_ * m22
    return rot, pos


@njit(**_JIT)
def _link_motion(rot, pos, subspace, a0_lin, dq, ddq):  # type: ignore[no-untyped-def]
    """Twists v and spatial accelerations a (n, 6, N) of every link in its own frame, gravity
    as a base acceleration [0, a0_lin] (RNEA forward pass); subspace: S_i (n, 6). Each link's
    sample loop writes work arrays of its own, apart from the parent's it reads: it vectorises."""
    n, ns = dq.shape
    v = np.empty((n, 6, ns))
    a = np.empty((n, 6, ns))
    vp = np.zeros((6, ns))
    ap = np.zeros((6, ns))
    for r in range(3):
        for j in range(ns):
            ap[3 + r, j] = a0_lin[r]
    for i in range(n):
        s0, s1, s2, s3, s4, s5 = _row(subspace, i)
        r, p = rot[i], pos[i]
        vi = np.empty((6, ns))
        ai = np.empty((6, ns))
        for j in range(ns):  # v_i = X_i v_{i-1} + S_i dq_i
            d = dq[i, j]
            x = _to_child(r, p, j, vp[0, j], vp[1, j], vp[2, j], vp[3, j], vp[4, j], vp[5, j])
            vi[0, j], vi[1, j], vi[2, j] = x[0] + s0 * d, x[1] + s1 * d, x[2] + s2 * d
            vi[3, j], vi[4, j], vi[5, j] = x[3] + s3 * d, x[4] + s4 * d, x[5] + s5 * d
        for j in range(ns):  # a_i = X_i a_{i-1} + S_i ddq_i + crm(v_i) S_i dq_i
            d, dd = dq[i, j], ddq[i, j]
            y = _to_child(r, p, j, ap[0, j], ap[1, j], ap[2, j], ap[3, j], ap[4, j], ap[5, j])
            v0, v1, v2, v3, v4, v5 = _col(vi, j)
            c = _crm(v0, v1, v2, v3, v4, v5, s0 * d, s1 * d, s2 * d, s3 * d, s4 * d, s5 * d)
            ai[0, j] = y[0] + s0 * dd + c[0]
            ai[1, j] = y[1] + s1 * dd + c[1]
            ai[2, j] = y[2] + s2 * dd + c[2]
            ai[3, j] = y[3] + s3 * dd + c[3]
            ai[4, j] = y[4] + s4 * dd + c[4]
            ai[5, j] = y[5] + s5 * dd + c[5]
        for r_ in range(6):
            for j in range(ns):
                v[i, r_, j] = vi[r_, j]
                a[i, r_, j] = ai[r_, j]
        vp, ap = vi, ai
    return v, a


@njit(inline="always", **_JIT)
def _body_wrench(phi, v, a, i, j):  # type: ignore[no-untyped-def]
    """G a + crf(v) G v of link i at sample j (v, a: (n, 6, N))."""
    v0, v1, v2, v3, v4, v5 = v[i, 0, j], v[i, 1, j], v[i, 2, j], v[i, 3, j], v[i, 4, j], v[i, 5, j]
    ga = _inertia_times(phi, a[i, 0, j], a[i, 1, j], a[i, 2, j], a[i, 3, j], a[i, 4, j], a[i, 5, j])
    h = _inertia_times(phi, v0, v1, v2, v3, v4, v5)
    c = _crf(v0, v1, v2, v3, v4, v5, h[0], h[1], h[2], h[3], h[4], h[5])
    return ga[0] + c[0], ga[1] + c[1], ga[2] + c[2], ga[3] + c[3], ga[4] + c[4], ga[5] + c[5]


@njit(**_JIT)
def _joint_wrenches(rot, pos, link_phi, payload_phi, v, a):  # type: ignore[no-untyped-def]
    """Wrench F (C, n, 6, N) each joint transmits to its link, for C variants of the arm whose
    last link carries payload_phi[c] (10,) on top of link_phi[n-1] (RNEA backward pass)."""
    n, _, ns = v.shape
    count = payload_phi.shape[0]
    out = np.empty((count, n, 6, ns))
    last = np.empty(10)
    for c in range(count):
        for k in range(10):
            last[k] = link_phi[n - 1, k] + payload_phi[c, k]
        for j in range(ns):
            w = _body_wrench(last, v, a, n - 1, j)
            for r in range(6):
                out[c, n - 1, r, j] = w[r]
        for i in range(n - 2, -1, -1):
            phi, rc, pc, fc = link_phi[i], rot[i + 1], pos[i + 1], out[c, i + 1]
            for j in range(ns):
                w = _body_wrench(phi, v, a, i, j)
                t = _to_parent(rc, pc, j, fc[0, j], fc[1, j], fc[2, j], fc[3, j], fc[4, j], fc[5, j])  # fmt: skip
                for r in range(6):
                    out[c, i, r, j] = w[r] + t[r]
    return out


@njit(inline="always", **_JIT)
def _joint_torques(subspace, wrench):  # type: ignore[no-untyped-def]
    """tau (C, n, N) = S_i^T f_i: each joint's motion subspace (n, 6) on its wrenches (C, n, 6, N)."""
    count, n, _, ns = wrench.shape
    tau = np.empty((count, n, ns))
    for c in range(count):
        for i in range(n):
            for j in range(ns):
                acc = 0.0
                for r in range(6):
                    acc += subspace[i, r] * wrench[c, i, r, j]
                tau[c, i, j] = acc
    return tau


@njit(**_JIT)
def arm_torques_kernel(
    place_r, place_p, axes, prismatic, a0_lin, subspace, link_phi, payload_phi, q, dq, ddq
):  # type: ignore[no-untyped-def]
    """Joint torques tau (C, n, N) for states (n, N) of the arm carrying each of C payloads
    payload_phi (C, 10) in its last frame (a zero row: the bare arm)."""
    rot, pos = _link_frames(place_r, place_p, axes, prismatic, q)
    v, a = _link_motion(rot, pos, subspace, a0_lin, dq, ddq)
    wrench = _joint_wrenches(rot, pos, link_phi, payload_phi, v, a)
    tau = _joint_torques(subspace, wrench)
    return tau


@njit(inline="always", **_JIT)
def _body_wrench_adjoint(phi, v, i, j, g, a_bar, v_bar):  # type: ignore[no-untyped-def]
    """Add the pull-back of the adjoint g[:, j] of link i's wrench G a + crf(v) G v to a_bar and
    v_bar (6, N): G g, and -crf(g) G v - G crm(v) g."""
    v0, v1, v2, v3, v4, v5 = v[i, 0, j], v[i, 1, j], v[i, 2, j], v[i, 3, j], v[i, 4, j], v[i, 5, j]
    g0, g1, g2, g3, g4, g5 = g[0, j], g[1, j], g[2, j], g[3, j], g[4, j], g[5, j]
    gg = _inertia_times(phi, g0, g1, g2, g3, g4, g5)
    h = _inertia_times(phi, v0, v1, v2, v3, v4, v5)
    c1 = _crf(g0, g1, g2, g3, g4, g5, h[0], h[1], h[2], h[3], h[4], h[5])
    m = _crm(v0, v1, v2, v3, v4, v5, g0, g1, g2, g3, g4, g5)
    c2 = _inertia_times(phi, m[0], m[1], m[2], m[3], m[4], m[5])
    for r in range(6):
        a_bar[r, j] += gg[r]
        v_bar[r, j] -= c1[r] + c2[r]


@njit(**_JIT)
def _wrench_adjoints(rot, pos, subspace, wrench, weight):  # type: ignore[no-untyped-def]
    """Reverse of the RNEA backward pass for the loss sum(weight * tau), weight (C, n, N): the
    adjoints of the links' body wrenches, (n, 6, N) summed over the C variants with the last
    link's kept per variant (C, 6, N), and the part of the q gradient from the transforms."""
    count, n, _, ns = wrench.shape
    q_bar = np.zeros((n, ns))
    g = np.zeros((n, 6, ns))
    g_last = np.empty((count, 6, ns))
    for c in range(count):
        fbar = np.empty((6, ns))
        for r in range(6):
            for j in range(ns):
                fbar[r, j] = subspace[0, r] * weight[c, 0, j]
        for i in range(n):
            s0, s1, s2, s3, s4, s5 = _row(subspace, i)
            if i > 0:  # F_{i-1} += X_i^T F_i: F-bar_i += X_i F-bar_{i-1}, q_i through X_i
                rc, pc, fw = rot[i], pos[i], wrench[c, i]
                for j in range(ns):
                    f0, f1, f2, f3, f4, f5 = _col(fbar, j)
                    y = _to_child(rc, pc, j, f0, f1, f2, f3, f4, f5)
                    cs = _crm(s0, s1, s2, s3, s4, s5, y[0], y[1], y[2], y[3], y[4], y[5])
                    q_bar[i, j] -= (
                        cs[0] * fw[0, j] + cs[1] * fw[1, j] + cs[2] * fw[2, j]
                        + cs[3] * fw[3, j] + cs[4] * fw[4, j] + cs[5] * fw[5, j]
                    )  # fmt: skip
                    w = weight[c, i, j]
                    fbar[0, j], fbar[1, j], fbar[2, j] = y[0] + s0 * w, y[1] + s1 * w, y[2] + s2 * w
                    fbar[3, j], fbar[4, j], fbar[5, j] = y[3] + s3 * w, y[4] + s4 * w, y[5] + s5 * w
            if i == n - 1:
                g_last[c] = fbar
            else:
                g[i] += fbar
    return g, g_last, q_bar


@njit(**_JIT)
def arm_torques_state_kernel(
    place_r, place_p, axes, prismatic, a0_lin, subspace, link_phi, payload_phi, q, dq, ddq
):  # type: ignore[no-untyped-def]
    """arm_torques_kernel's tau (C, n, N), and the forward pass it came from (the link frames,
    their motion and the joint wrenches) for arm_torques_reverse_kernel."""
    rot, pos = _link_frames(place_r, place_p, axes, prismatic, q)
    v, a = _link_motion(rot, pos, subspace, a0_lin, dq, ddq)
    wrench = _joint_wrenches(rot, pos, link_phi, payload_phi, v, a)
    return _joint_torques(subspace, wrench), (rot, pos, v, a, wrench)


@njit(**_JIT)
def arm_torques_reverse_kernel(subspace, link_phi, payload_phi, dq, ddq, state, weight):  # type: ignore[no-untyped-def]
    """The gradients of sum(weight * tau) (weight (C, n, N)) with respect to q, dq and ddq,
    each (n, N), from the forward pass ``state`` of arm_torques_state_kernel at dq, ddq: reverse
    mode through both RNEA passes (d(X_i y)/dq_i = -crm(S_i) X_i y for either joint type)."""
    rot, pos, v, a, wrench = state
    count, n, _, ns = wrench.shape
    g, g_last, q_bar = _wrench_adjoints(rot, pos, subspace, wrench, weight)
    dq_bar = np.zeros((n, ns))
    ddq_bar = np.empty((n, ns))
    a_bar = np.zeros((6, ns))
    v_bar = np.zeros((6, ns))
    last = np.empty(10)
    for i in range(n - 1, -1, -1):
        if i == n - 1:
            for c in range(count):
                for k in range(10):
                    last[k] = link_phi[n - 1, k] + payload_phi[c, k]
                gc = g_last[c]
                for j in range(ns):
                    _body_wrench_adjoint(last, v, i, j, gc, a_bar, v_bar)
        else:
            phi, gi = link_phi[i], g[i]
            for j in range(ns):
                _body_wrench_adjoint(phi, v, i, j, gi, a_bar, v_bar)
        s0, s1, s2, s3, s4, s5 = _row(subspace, i)
        rc, pc = rot[i], pos[i]
        for j in range(ns):
            d, dd = dq[i, j], ddq[i, j]
            v0, v1, v2, v3, v4, v5 = _at(v, i, j)
            b0, b1, b2, b3, b4, b5 = _col(a_bar, j)
            # a_i = X_i a_{i-1} + S dd + crm(v_i) S d
            ddq_bar[i, j] = s0 * b0 + s1 * b1 + s2 * b2 + s3 * b3 + s4 * b4 + s5 * b5
            cv = _crm(v0, v1, v2, v3, v4, v5, s0, s1, s2, s3, s4, s5)
            dq_bar[i, j] += cv[0] * b0 + cv[1] * b1 + cv[2] * b2 + cv[3] * b3 + cv[4] * b4 + cv[5] * b5  # fmt: skip
            cf = _crf(s0, s1, s2, s3, s4, s5, b0, b1, b2, b3, b4, b5)
            for r in range(6):
                v_bar[r, j] += d * cf[r]
            ua = _crm(
                s0, s1, s2, s3, s4, s5,
                a[i, 0, j] - s0 * dd - d * cv[0], a[i, 1, j] - s1 * dd - d * cv[1],
                a[i, 2, j] - s2 * dd - d * cv[2], a[i, 3, j] - s3 * dd - d * cv[3],
                a[i, 4, j] - s4 * dd - d * cv[4], a[i, 5, j] - s5 * dd - d * cv[5],
            )  # fmt: skip
            q_bar[i, j] -= ua[0] * b0 + ua[1] * b1 + ua[2] * b2 + ua[3] * b3 + ua[4] * b4 + ua[5] * b5  # fmt: skip
            t = _to_parent(rc, pc, j, b0, b1, b2, b3, b4, b5)
            for r in range(6):
                a_bar[r, j] = t[r]
            # v_i = X_i v_{i-1} + S d
            e0, e1, e2, e3, e4, e5 = _col(v_bar, j)
            dq_bar[i, j] += s0 * e0 + s1 * e1 + s2 * e2 + s3 * e3 + s4 * e4 + s5 * e5
            uv = _crm(
                s0, s1, s2, s3, s4, s5,
                v0 - s0 * d, v1 - s1 * d, v2 - s2 * d, v3 - s3 * d, v4 - s4 * d, v5 - s5 * d,
            )  # fmt: skip
            q_bar[i, j] -= uv[0] * e0 + uv[1] * e1 + uv[2] * e2 + uv[3] * e3 + uv[4] * e4 + uv[5] * e5  # fmt: skip
            t = _to_parent(rc, pc, j, e0, e1, e2, e3, e4, e5)
            for r in range(6):
                v_bar[r, j] = t[r]
    return q_bar, dq_bar, ddq_bar


@njit(**EXACT)  # the same bits as 1 -+ tau / tau_max in numpy
def torque_margins_kernel(tau, limited, inverse):  # type: ignore[no-untyped-def]
    """The torque limit's margins (T, 2 C L) for torques tau (C, n, T) at the L joints
    ``limited`` (L,), whose 1 / tau_max is ``inverse`` (L,): columns 1 - tau / tau_max for each
    variant and limited joint (variant-major), then 1 + tau / tau_max in the same order."""
    count, _, ns = tau.shape
    size = limited.shape[0]
    half = count * size
    g = np.empty((ns, 2 * half))
    for c in range(count):
        for k in range(size):
            i, scale, column = limited[k], inverse[k], c * size + k
            for t in range(ns):
                ratio = tau[c, i, t] * scale
                g[t, column] = 1.0 - ratio
                g[t, half + column] = 1.0 + ratio
    return g


@njit(**EXACT)  # the same bits as numpy's
def torque_margin_weights_kernel(w, limited, inverse, count, n):  # type: ignore[no-untyped-def]
    """The adjoint of torque_margins_kernel: for weights w (T, 2 C L) on the margins, the
    weights (C, n, T) on the torques of sum(w * margins) (-w / tau_max on 1 - tau / tau_max,
    +w / tau_max on 1 + tau / tau_max; 0 for joints without a limit)."""
    ns = w.shape[0]
    size = limited.shape[0]
    half = count * size
    out = np.zeros((count, n, ns))
    for c in range(count):
        for k in range(size):
            i, scale, column = limited[k], inverse[k], c * size + k
            for t in range(ns):
                out[c, i, t] = (w[t, half + column] - w[t, column]) * scale
    return out


@njit(**EXACT)  # a bound of a safety check: no reassociation
def spectral_bounds_kernel(series, parts, weights, quarter):  # type: ignore[no-untyped-def]
    """For S sampled periodic functions series (S, N) and their real DFT parts (S, 2H) (times
    ``torque._real_dft``): max_j |f(t_j)| + sum_k weights[k] |c_k| (S,), with |c_k| the
    amplitude of harmonic k, and the largest over the functions of sum_{k >= quarter} |c_k|
    (what the samples cannot see)."""
    count, n = series.shape
    half = parts.shape[1] // 2
    bounds = np.empty(count)
    tail = 0.0
    for r in range(count):
        peak = 0.0
        for j in range(n):
            peak = max(peak, abs(series[r, j]))
        curvature, above = 0.0, 0.0
        for k in range(half):
            amplitude = np.hypot(parts[r, k], parts[r, half + k]) * (2.0 / n)
            curvature += amplitude * weights[k]
            if k >= quarter:
                above += amplitude
        tail = max(tail, above)
        bounds[r] = peak + curvature
    return bounds, tail


# Terms exp(-z) of the soft minimum below exp(-40) = 4e-18 of its largest (1) are skipped: most of
# a trajectory's margins are far above the least one, and libm's exp is slow where it underflows.
# KS moves by less than count * 4e-18 / rho, far below the solver's tolerance.
_NEGLIGIBLE = 40.0


@njit(**EXACT)
def soft_min_kernel(g, rho):  # type: ignore[no-untyped-def]
    """KS(g) = min g - log(sum exp(-rho (g - min g))) / rho of g (T, P), and its gradient
    dKS/dg (T, P) (weights >= 0 summing to 1)."""
    rows, cols = g.shape
    low = np.inf
    for t in range(rows):
        for p in range(cols):
            low = min(low, g[t, p])
    weight = np.zeros((rows, cols))
    total = 0.0
    for t in range(rows):
        for p in range(cols):
            z = rho * (g[t, p] - low)
            if z < _NEGLIGIBLE:
                weight[t, p] = np.exp(-z)
                total += weight[t, p]
    for t in range(rows):
        for p in range(cols):
            weight[t, p] /= total
    return low - np.log(total) / rho, weight


@njit(**EXACT)
def linear_rows_kernel(x, equalities, rows, rhs, eps, path):  # type: ignore[no-untyped-def]
    """Problem 1's constraint rows at x (2p,) = [A; B]: equalities @ x (E,), then (14)-(16) as
    rhs - rows @ rho (R,) with the smoothed radius rho_k = sqrt(A_k^2 + B_k^2 + eps^2) (rows
    (R, p)), then the path constraints' values ``path`` (G,): (E + R + G,)."""
    n_eq, n_rows, pairs = equalities.shape[0], rows.shape[0], rows.shape[1]
    out = np.empty(n_eq + n_rows + path.size)
    for r in range(n_eq):
        acc = 0.0
        for i in range(x.size):
            acc += equalities[r, i] * x[i]
        out[r] = acc
    rho = np.empty(pairs)
    for k in range(pairs):
        rho[k] = np.sqrt(x[k] * x[k] + x[pairs + k] * x[pairs + k] + eps * eps)
    for r in range(n_rows):
        acc = 0.0
        for k in range(pairs):
            acc += rows[r, k] * rho[k]
        out[n_eq + r] = rhs[r] - acc
    for g in range(path.size):
        out[n_eq + n_rows + g] = path[g]
    return out


@njit(**EXACT)
def linear_jacobian_kernel(x, equalities, rows, eps, path):  # type: ignore[no-untyped-def]
    """d linear_rows_kernel / dx, (E + R + G, 2p), given the path rows' gradients ``path``
    (G, 2p)."""
    n_eq, n_rows, pairs = equalities.shape[0], rows.shape[0], rows.shape[1]
    out = np.empty((n_eq + n_rows + path.shape[0], x.size))
    out[:n_eq] = equalities
    for k in range(pairs):
        rho = np.sqrt(x[k] * x[k] + x[pairs + k] * x[pairs + k] + eps * eps)
        da, db = -x[k] / rho, -x[pairs + k] / rho
        for r in range(n_rows):
            out[n_eq + r, k] = rows[r, k] * da
            out[n_eq + r, pairs + k] = rows[r, k] * db
    out[n_eq + n_rows :] = path
    return out
