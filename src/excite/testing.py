"""Helpers for independent checks, shared by the tests and the benchmarks: our RobotModel as a
pinocchio model and its payload regressor (pinocchio is imported on use; it is a test
dependency), and start configurations outside a training box."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite.robot.model import RobotModel

Array = NDArray[np.float64]
# pinocchio's per-body order [m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] -> the paper's
# [Ixx Ixy Ixz Iyy Iyz Izz, mcx, mcy, mcz, m] (both about the joint frame origin).
PIN_TO_PAPER = np.array([4, 5, 7, 6, 8, 9, 1, 2, 3, 0])


def pinocchio_inertia(phi: Array) -> Any:
    """``pin.Inertia`` of a paper-order phi (10,): lever c = h/m and
    I_com = I_origin - m(|c|^2 I - c c^T) (entries at rounding level: zero)."""
    import pinocchio as pin

    phi = np.asarray(phi, dtype=float)
    mass = float(phi[9])
    lever = phi[6:9] / mass if mass > 0 else np.zeros(3)
    i_origin = phi[[0, 1, 2, 1, 3, 4, 2, 4, 5]].reshape(3, 3)
    i_com = i_origin - mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))
    # a point mass: I_com is zero up to the rounding of that difference, which pinocchio would
    # refuse as a negative inertia
    rounding = 1e-12 * max(1.0, float(np.abs(i_origin).max()))
    i_com[np.abs(i_com) < rounding] = 0.0
    return pin.Inertia(mass, lever, i_com)


def _pinocchio_joint(axis: Array, prismatic: bool) -> Any:
    import pinocchio as pin

    aligned = [k for k in range(3) if np.allclose(axis, np.eye(3)[k], atol=1e-15)]
    if prismatic:
        if aligned:
            return [pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ][aligned[0]]()
        return pin.JointModelPrismaticUnaligned(axis)
    if aligned:
        return [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ][aligned[0]]()
    return pin.JointModelRevoluteUnaligned(axis)


def to_pinocchio(model: RobotModel) -> Any:
    """A ``pin.Model`` of our RobotModel: one joint per joint (RX/RY/RZ, PX/PY/PZ or the
    unaligned variants), placements from ``model.placements``, link inertias from
    ``model.link_phi`` and the model's gravity. Joint i of the result (1-based) is our joint i-1."""
    import pinocchio as pin

    pm = pin.Model()
    pm.name = model.name
    parent = 0
    for i in range(model.n_joints):
        joint = _pinocchio_joint(np.asarray(model.axes[i], dtype=float), bool(model.prismatic[i]))
        rot, trans = model.placements[i, :3, :3], model.placements[i, :3, 3]
        jid = pm.addJoint(
            parent, joint, pin.SE3(np.array(rot), np.array(trans)), model.joint_names[i]
        )
        pm.appendBodyToJoint(jid, pinocchio_inertia(model.link_phi[i]), pin.SE3.Identity())
        parent = jid
    pm.gravity = pin.Motion(np.asarray(model.gravity, dtype=float), np.zeros(3))
    return pm


def pinocchio_payload_regressor(pm: Any, data: Any, q: Array, dq: Array, ddq: Array) -> Array:
    """Y_L (N*n, 10) of a :func:`to_pinocchio` model ``pm`` (with its ``data``) at states (N, n)
    (rad, rad/s, rad/s^2), by a per-sample loop of ``pin.computeJointTorqueRegressor``: the last
    body's 10 columns in the paper's order, rows sample-major as ``payload_regressor``'s."""
    import pinocchio as pin

    n = q.shape[1]
    out = np.empty((q.shape[0] * n, 10))
    for j in range(q.shape[0]):
        y = pin.computeJointTorqueRegressor(pm, data, q[j], dq[j], ddq[j])
        out[j * n : (j + 1) * n] = y[:, -10:]
    return out[:, PIN_TO_PAPER]


def q0_outside_box(
    n: int,
    rng: np.random.Generator,
    box: float,
    low: Array,
    high: Array,
    inputs: slice | list[int] = slice(1, None),
) -> Array:
    """n start configurations (n, d) uniform in [low, high] (d,) rad, each with at least one of
    the ``inputs`` joints outside [-box, box]."""
    rows: list[Array] = []
    while len(rows) < n:
        q = rng.uniform(low, high)
        if np.any(np.abs(q[inputs]) > box):
            rows.append(q)
    return np.array(rows)
