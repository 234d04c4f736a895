"""Our RobotModel as a pinocchio model, for the benchmarks' pinocchio peers."""

from __future__ import annotations

from typing import Any

import numpy as np


def pinocchio_model(model: Any) -> Any:
    """A ``pin.Model`` with the same joints (RX/RY/RZ, PX/PY/PZ or the unaligned variants),
    placements, link inertias and gravity; joint i of the result (1-based) is our joint i-1."""
    import pinocchio as pin

    pm = pin.Model()
    pm.name = model.name
    parent = 0
    basis = np.eye(3)
    for i in range(model.n_joints):
        axis = np.asarray(model.axes[i], dtype=float)
        aligned = [k for k in range(3) if np.allclose(axis, basis[k], atol=1e-15)]
        if model.prismatic[i]:
            joint = (
                [pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ][aligned[0]]()
                if aligned
                else pin.JointModelPrismaticUnaligned(axis)
            )
        else:
            joint = (
                [pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ][aligned[0]]()
                if aligned
                else pin.JointModelRevoluteUnaligned(axis)
            )
        rot, trans = model.placements[i, :3, :3], model.placements[i, :3, 3]
        placement = pin.SE3(np.array(rot), np.array(trans))
        jid = pm.addJoint(parent, joint, placement, model.joint_names[i])
        phi = np.asarray(model.link_phi[i], dtype=float)
        mass = float(phi[9])
        lever = phi[6:9] / mass if mass > 0 else np.zeros(3)
        i_origin = phi[[0, 1, 2, 1, 3, 4, 2, 4, 5]].reshape(3, 3)
        i_com = i_origin - mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))
        pm.appendBodyToJoint(jid, pin.Inertia(mass, lever, i_com), pin.SE3.Identity())
        parent = jid
    pm.gravity = pin.Motion(np.asarray(model.gravity, dtype=float), np.zeros(3))
    return pm
