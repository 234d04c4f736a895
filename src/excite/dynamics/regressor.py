"""Payload regressor Y_L (Algorithm 2, eq. 6-7), the full-robot regressor and base parameters.

Algorithm 2 propagates [a_n] - crm(v_n)^T [v_n] back through the joints; that product equals
J^T ([a_n] - crm(v_n)^T [v_n]) with J the last frame's Jacobian (``kinematics``), which is what
is computed here, vectorised over samples. Rows are sample-major (eq. 7): rows j*n .. j*n+n-1
belong to sample j.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array, fraction_below_one
from excite.dynamics.kinematics import (
    finite_result,
    forward_kinematics,
    joint_states,
    tip_jacobian,
)
from excite.rigid_body.spatial import crm, cross_motion, inertia_matrix_product
from excite.robot import as_robot
from excite.robot.model import RobotModel

Array = NDArray[np.float64]

# E[m] = [e_m]: the paper's [x] is sum_m x_m E[m].
_BRACKET_BASIS = inertia_matrix_product(np.eye(6))  # (6, 6, 10)


def _tip_motion(jac: Array, grav: Array, dq: Array, ddq: Array) -> tuple[Array, Array, Array]:
    """v_n, a_n (..., 6) and the partial velocities v_{<k} (..., n, 6) from J, g."""
    cols = np.swapaxes(jac, -1, -2) * dq[..., None]  # J_k dq_k, (..., n, 6)
    v_before = np.cumsum(cols, axis=-2) - cols  # sum_{i<k} J_i dq_i
    v = cols.sum(axis=-2)
    a = np.einsum("...rk,...k->...r", jac, ddq) + grav + cross_motion(v_before, cols).sum(axis=-2)
    return v, a, v_before


def _wrench_regressor(a: Array, v: Array) -> Array:
    """[a] - crm(v)^T [v], (..., 6, 10): the wrench of body n is this times phi (eq. 13)."""
    return inertia_matrix_product(a) - np.swapaxes(crm(v), -1, -2) @ inertia_matrix_product(v)


def payload_regressor_samples(
    model: RobotModel, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike
) -> Array:
    """Per-sample payload regressor, (..., n, 10): tau_L(sample) = Y @ phi_L."""
    q, dq, ddq = joint_states(model, q, dq, ddq)
    jac, grav = tip_jacobian(model, q)
    v, a, _ = _tip_motion(jac, grav, dq, ddq)
    return np.swapaxes(jac, -1, -2) @ _wrench_regressor(a, v)


@lru_cache(maxsize=32)  # models are frozen; hashed by identity
def kernel_arrays(model: RobotModel) -> tuple[Array, Array, Array, NDArray[np.bool_], Array]:
    """The model arrays the compiled kernels take: placement rotations (n, 3, 3) and
    translations (n, 3), axes (n, 3), prismatic flags (n,), a0_lin = -gravity (3,)."""
    # Writable C-ordered copies: one array type for the kernels, whatever the model's flags.
    return (
        np.array(model.placements[:, :3, :3], order="C"),
        np.array(model.placements[:, :3, 3], order="C"),
        np.array(model.axes, order="C"),
        np.array(model.prismatic, order="C"),
        np.array(-model.gravity, order="C"),
    )


def payload_regressor(
    model: RobotModel, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, reference: bool = False
) -> Array:
    """Stacked payload regressor Y_L of eq. (7).

    q, dq, ddq: (N, n) or (B, N, n) joint positions (rad), velocities (rad/s), accelerations
    (rad/s^2). Returns (N*n, 10), or (B, N*n, 10) for a batch of B trajectories; columns in the
    phi order [Ixx Ixy Ixz Iyy Iyz Izz, m px, m py, m pz, m] (eq. 2), payload in frame n.
    ``reference=True`` uses the pure-numpy implementation instead of the compiled kernel.
    model: a RobotModel, or a built-in robot's name or a URDF path.
    """
    model = as_robot(model)
    if reference:
        y = payload_regressor_samples(model, q, dq, ddq)
    else:
        from excite._jit import ensure_warm
        from excite.dynamics._kernels import payload_regressor_kernel

        ensure_warm("excite.dynamics.regressor", payload_regressor_kernel)
        q, dq, ddq = joint_states(model, q, dq, ddq)
        batch, n = q.shape[:-1], model.n_joints
        flat = [np.array(x.reshape(-1, n).T, order="C") for x in (q, dq, ddq)]
        y = payload_regressor_kernel(*kernel_arrays(model), *flat).transpose(2, 1, 0)
        y = y.reshape(*batch, n, 10)
    y = finite_result(y, "Y_L", np.asarray(dq), np.asarray(ddq))
    if y.ndim < 3:
        return y
    return y.reshape(*y.shape[:-3], -1, 10)


def payload_regressor_vjp(
    model: RobotModel, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike, weight: ArrayLike
) -> tuple[Array, Array, Array]:
    """Gradient of <weight, Y(q, dq, ddq)> with respect to q, dq and ddq, each (..., n).

    weight: (..., n, 10), one block per sample (the per-sample layout of Y). This is the
    reverse-mode derivative used by the design objective's exact gradient; reference version.
    """
    q, dq, ddq = joint_states(model, q, dq, ddq)
    w = np.asarray(weight, dtype=float)
    jac, grav = tip_jacobian(model, q)
    v, a, v_before = _tip_motion(jac, grav, dq, ddq)
    wrench = _wrench_regressor(a, v)
    cols = np.swapaxes(jac, -1, -2)  # (..., n, 6)
    m = jac @ w  # (..., 6, 10)
    jac_bar = np.swapaxes(wrench @ np.swapaxes(w, -1, -2), -1, -2)  # (..., n, 6)
    a_bar = np.einsum("mrc,...rc->...m", _BRACKET_BASIS, m)
    crm_v = crm(v)
    # d/dv of -<crm(v)^T [v], M>: through [v] and through crm(v).
    v_bar = -np.einsum("mrc,...rc->...m", _BRACKET_BASIS, crm_v @ m)
    outer = inertia_matrix_product(v) @ np.swapaxes(m, -1, -2)  # (..., 6, 6)
    v_bar -= _crm_adjoint(outer)
    ddq_bar = np.einsum("...kr,...r->...k", cols, a_bar)
    jac_bar += a_bar[..., None, :] * ddq[..., None]
    # a += sum_k crm(v_<k) J_k dq_k
    crm_before_t = np.swapaxes(crm(v_before), -1, -2)  # (..., n, 6, 6)
    jac_bar += np.einsum("...kij,...j->...ki", crm_before_t, a_bar) * dq[..., None]
    dq_bar = np.einsum("...kr,...r->...k", cross_motion(v_before, cols), a_bar)
    e = -np.einsum("...kji,...j->...ki", crm(cols), a_bar) * dq[..., None]  # dJ/d v_<k
    e_after = np.cumsum(e[..., ::-1, :], axis=-2)[..., ::-1, :] - e  # sum_{k>i} e_k
    jac_bar += e_after * dq[..., None]
    dq_bar += np.einsum("...kr,...kr->...k", cols, e_after)
    # v = J dq
    jac_bar += v_bar[..., None, :] * dq[..., None]
    dq_bar += np.einsum("...kr,...r->...k", cols, v_bar)
    # J_i and g depend on q_k (k > i): dJ_i/dq_k = crm(J_i) J_k, dg/dq_k = crm(g) J_k.
    pulled = np.einsum("...kji,...kj->...ki", crm(cols), jac_bar)  # crm(J_i)^T Jbar_i
    pulled_before = np.cumsum(pulled, axis=-2) - pulled
    g_pulled = np.einsum("...ji,...j->...i", crm(grav), a_bar)
    q_bar = np.einsum("...kr,...kr->...k", cols, pulled_before + g_pulled[..., None, :])
    return q_bar, dq_bar, ddq_bar


def _crm_adjoint(b: Array) -> Array:
    """The 6-vector c with <crm(x), b> = x . c for b (..., 6, 6)."""

    def vee_asym(c: Array) -> Array:
        return np.stack(
            [c[..., 2, 1] - c[..., 1, 2], c[..., 0, 2] - c[..., 2, 0], c[..., 1, 0] - c[..., 0, 1]],
            axis=-1,
        )

    top = vee_asym(b[..., :3, :3]) + vee_asym(b[..., 3:, 3:])
    return np.concatenate([top, vee_asym(b[..., 3:, :3])], axis=-1)


def full_regressor(model: RobotModel, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike) -> Array:
    """Regressor of all link parameters, (N*n, 10n): tau = Y @ concat(phi_1..phi_n) (eq. 4).

    Column block i multiplies phi_i; q, dq, ddq have shape (N, n).
    """
    model = as_robot(model)
    q, dq, ddq = joint_states(model, q, dq, ddq)
    n = model.n_joints
    rot, pos = forward_kinematics(model, q)
    axis_world = np.einsum("...nij,nj->...ni", rot, model.axes)
    rev = ~model.prismatic
    blocks = []
    for body in range(n):
        r_t = np.swapaxes(rot[..., body, :, :], -1, -2)
        lever = pos[..., body : body + 1, :] - pos[..., : body + 1, :]
        ang = np.where(rev[: body + 1, None], axis_world[..., : body + 1, :], 0.0)
        lin = np.where(
            rev[: body + 1, None],
            np.cross(axis_world[..., : body + 1, :], lever),
            axis_world[..., : body + 1, :],
        )
        jac = np.zeros((*q.shape[:-1], 6, n))
        jac[..., :3, : body + 1] = r_t @ np.swapaxes(ang, -1, -2)
        jac[..., 3:, : body + 1] = r_t @ np.swapaxes(lin, -1, -2)
        grav = np.zeros((*q.shape[:-1], 6))
        grav[..., 3:] = np.einsum("...ij,j->...i", r_t, -model.gravity)
        v, a, _ = _tip_motion(jac, grav, dq, ddq)
        blocks.append(np.swapaxes(jac, -1, -2) @ _wrench_regressor(a, v))
    y = np.concatenate(blocks, axis=-1)
    return y.reshape(*y.shape[:-3], -1, 10 * n)


def base_parameters(y: ArrayLike, rtol: float = 1e-8) -> tuple[int, Array]:
    """Rank r and an orthonormal basis (p, r) of the identifiable parameter combinations of a
    stacked regressor y (M, p), by SVD: y @ phi depends on phi only through basis.T @ phi."""
    mat = as_float_array(y, "y", (None, None))
    tolerance = fraction_below_one(rtol, "rtol")
    _, sv, vt = np.linalg.svd(mat, full_matrices=False)
    rank = int(np.sum(sv > tolerance * sv[0])) if sv.size and sv[0] > 0 else 0
    return rank, vt[:rank].T


RANK_STATES = 64  # random states payload_rank stacks


def payload_rank(model: RobotModel) -> int:
    """The largest rank of Y_L any motion of ``model`` gives (at most 10), from its rows at
    :data:`RANK_STATES` random states (the rank of generic ones): below 10, some combinations
    of the payload's parameters never move a joint torque of this arm (e.g. a planar arm's), so
    no trajectory identifies all ten. Columns are normalised first (their units differ)."""
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (RANK_STATES, model.n_joints))
    dq, ddq = rng.standard_normal((2, RANK_STATES, model.n_joints))
    y = payload_regressor(model, q, dq, ddq)
    norms = np.linalg.norm(y, axis=0)
    return base_parameters(y[:, norms > 0] / norms[norms > 0], 1e-9)[0]


def warm() -> None:
    """Load (or compile) every regressor kernel signature the package uses, in a fixed order."""
    from excite.dynamics._kernels import payload_regressor_kernel, payload_regressor_vjp_kernel
    from excite.robot.builtin import ur5e

    args = kernel_arrays(ur5e())
    q = np.zeros((6, 4))
    payload_regressor_kernel(*args, q, q, q)
    payload_regressor_vjp_kernel(*args, q, q, q, np.zeros((10, 6, 4)))
