"""Recursive Newton-Euler inverse dynamics (Algorithm 1), batched over samples.

Featherstone, "Rigid Body Dynamics Algorithms", Springer 2008, Ch. 5, in the paper's
conventions: twists [omega, v], wrenches [n, f], body frames on the joint axes, and
a_0 = [0, -gravity] so that gravity enters as a base acceleration.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array
from excite.dynamics.kinematics import finite_result, joint_states, joint_transforms
from excite.rigid_body.spatial import cross_motion, spatial_inertia
from excite.robot import as_robot
from excite.robot.model import RobotModel

Array = NDArray[np.float64]


def _cross_force(v: Array, f: Array) -> Array:
    """crf(v) f = -crm(v)^T f for twist v and wrench f (..., 6)."""
    w, lin = v[..., :3], v[..., 3:]
    fn, ff = f[..., :3], f[..., 3:]
    return np.concatenate([np.cross(w, fn) + np.cross(lin, ff), np.cross(w, ff)], axis=-1)


def _to_child(rt: Array, p: Array, x: Array) -> Array:
    """A motion vector x = [w, v] (..., 6) of frame i-1 in frame i, whose origin is at p (..., 3)
    and whose axes are rt^T (rt: (..., 3, 3), frame i-1 in frame i)."""
    w, lin = x[..., :3], x[..., 3:]
    return np.concatenate(
        [
            np.einsum("...ij,...j->...i", rt, w),
            np.einsum("...ij,...j->...i", rt, lin + np.cross(w, p)),
        ],
        axis=-1,
    )


def motion_subspaces(model: RobotModel) -> Array:
    """Joint motion subspaces S_i (n, 6) in their own frames."""
    s = np.zeros((model.n_joints, 6))
    s[~model.prismatic, :3] = model.axes[~model.prismatic]
    s[model.prismatic, 3:] = model.axes[model.prismatic]
    return s


def inverse_dynamics(
    model: RobotModel,
    q: ArrayLike,
    dq: ArrayLike,
    ddq: ArrayLike,
    link_phi: ArrayLike | None = None,
) -> Array:
    """Joint torques tau (..., n) in N m (N for prismatic joints) of eq. (1) without friction.

    q, dq, ddq: positions (rad), velocities (rad/s), accelerations (rad/s^2), shape (..., n).
    link_phi: (n, 10) inertial parameters to use instead of the model's (e.g. with a payload).
    model: a RobotModel, or a built-in robot's name or a URDF path.
    """
    model = as_robot(model)
    n = model.n_joints
    q, dq, ddq = joint_states(model, q, dq, ddq)
    phi = model.link_phi if link_phi is None else as_float_array(link_phi, "link_phi", (n, 10))
    inertia = spatial_inertia(phi)  # (n, 6, 6)
    rot, trans = joint_transforms(model, q)
    s = motion_subspaces(model)
    batch = q.shape[:-1]
    v = np.zeros((*batch, 6))
    a = np.zeros((*batch, 6))
    a[..., 3:] = -model.gravity
    forces = []
    for i in range(n):
        rt = np.swapaxes(rot[..., i, :, :], -1, -2)
        p = trans[..., i, :]
        v = _to_child(rt, p, v) + s[i] * dq[..., i, None]  # Ad_i: frame i-1 -> frame i
        a = (
            _to_child(rt, p, a)
            + s[i] * ddq[..., i, None]
            + cross_motion(v, s[i] * dq[..., i, None])
        )
        gv = np.einsum("ij,...j->...i", inertia[i], v)
        forces.append(np.einsum("ij,...j->...i", inertia[i], a) + _cross_force(v, gv))
    tau = np.empty_like(q)
    for i in range(n - 1, -1, -1):
        f = forces[i]
        tau[..., i] = f @ s[i]
        if i > 0:
            r = rot[..., i, :, :]
            ff = np.einsum("...ij,...j->...i", r, f[..., 3:])
            fn = np.einsum("...ij,...j->...i", r, f[..., :3]) + np.cross(trans[..., i, :], ff)
            forces[i - 1] = forces[i - 1] + np.concatenate([fn, ff], axis=-1)
    return finite_result(tau, "the torque", dq, ddq)
