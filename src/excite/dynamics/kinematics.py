"""Forward kinematics and the last body's Jacobian, batched over samples (pure numpy).

``tip_jacobian`` returns J, the Jacobian of the last joint frame's twist ``[omega, v]``
expressed in that frame, and g, the gravity term X_{n<-0} a_0 of Algorithm 1's initial
condition a_0 = [0, -gravity]. Every payload quantity in this package derives from them:
v_n = J dq and a_n = J ddq + sum_{i<k} crm(J_i) J_k dq_i dq_k + g (the spatial acceleration).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_batch
from excite.exceptions import InvalidValueError, ShapeError
from excite.rigid_body.spatial import rotation_about_axis
from excite.robot.model import RobotModel

Array = NDArray[np.float64]


def joint_states(
    model: RobotModel, q: ArrayLike, dq: ArrayLike, ddq: ArrayLike
) -> tuple[Array, Array, Array]:
    """q, dq, ddq as finite float arrays (..., n) of one shape (broadcast), or ShapeError naming
    the three shapes."""
    n = model.n_joints
    arrays = [as_batch(x, name, n) for x, name in ((q, "q"), (dq, "dq"), (ddq, "ddq"))]
    try:
        return tuple(np.broadcast_arrays(*arrays))  # type: ignore[return-value]
    except ValueError as err:
        shapes = ", ".join(
            f"{name} {a.shape}" for name, a in zip(("q", "dq", "ddq"), arrays, strict=True)
        )
        raise ShapeError(f"q, dq and ddq must have the same number of samples: {shapes}") from err


def finite_result(result: Array, what: str, dq: Array, ddq: Array) -> Array:
    """``result`` if it is finite, else InvalidValueError: states too large to compute ``what``
    from (overflow), with the largest |dq| and |ddq|."""
    if not np.isfinite(result).all():
        raise InvalidValueError(
            f"{what} overflows at these states (|dq| up to {np.abs(dq).max():.3g}, |ddq| up to "
            f"{np.abs(ddq).max():.3g}): give physical velocities (rad/s) and accelerations "
            "(rad/s^2)"
        )
    return result


def joint_transforms(model: RobotModel, q: Array) -> tuple[Array, Array]:
    """Rotation (..., n, 3, 3) and translation (..., n, 3) of T_{i-1,i}(q_i) for every joint."""
    axes = model.axes
    rot = np.broadcast_to(model.placements[:, :3, :3], (*q.shape, 3, 3)).copy()
    trans = np.broadcast_to(model.placements[:, :3, 3], (*q.shape, 3)).copy()
    revolute = ~model.prismatic
    if np.any(revolute):
        rot[..., revolute, :, :] = rot[..., revolute, :, :] @ rotation_about_axis(
            axes[revolute], q[..., revolute]
        )
    if np.any(model.prismatic):
        p = model.prismatic
        trans[..., p, :] += np.einsum(
            "...ij,...j->...i", rot[..., p, :, :], axes[p] * q[..., p, None]
        )
    return rot, trans


def forward_kinematics(model: RobotModel, q: Array) -> tuple[Array, Array]:
    """Poses of all joint frames in the base frame for q (..., n), rad or m.

    Returns rotations (..., n, 3, 3) and origins (..., n, 3) in m.
    """
    q = as_batch(q, "q", model.n_joints)
    rel_rot, rel_trans = joint_transforms(model, q)
    rot = np.empty_like(rel_rot)
    pos = np.empty_like(rel_trans)
    r_prev = np.broadcast_to(np.eye(3), (*q.shape[:-1], 3, 3))
    p_prev = np.zeros((*q.shape[:-1], 3))
    for i in range(model.n_joints):
        pos[..., i, :] = p_prev + np.einsum("...ij,...j->...i", r_prev, rel_trans[..., i, :])
        rot[..., i, :, :] = r_prev @ rel_rot[..., i, :, :]
        r_prev, p_prev = rot[..., i, :, :], pos[..., i, :]
    return rot, pos


def tip_jacobian(model: RobotModel, q: Array) -> tuple[Array, Array]:
    """Last-frame Jacobian J (..., 6, n) and gravity twist g (..., 6), both in frame n."""
    rot, pos = forward_kinematics(model, q)
    r_tip_t = np.swapaxes(rot[..., -1, :, :], -1, -2)
    axis_world = np.einsum("...nij,nj->...ni", rot, model.axes)  # (..., n, 3)
    lever = pos[..., -1:, :] - pos  # origin n seen from each joint origin
    jac = np.zeros((*q.shape[:-1], 6, model.n_joints))
    rev = ~model.prismatic
    ang = np.where(rev[:, None], axis_world, 0.0)
    lin = np.where(rev[:, None], np.cross(axis_world, lever), axis_world)
    jac[..., :3, :] = r_tip_t @ np.swapaxes(ang, -1, -2)
    jac[..., 3:, :] = r_tip_t @ np.swapaxes(lin, -1, -2)
    grav = np.zeros((*q.shape[:-1], 6))
    grav[..., 3:] = np.einsum("...ij,j->...i", r_tip_t, -model.gravity)
    return jac, grav
