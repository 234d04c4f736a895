"""MuJoCo models of URDF arms for the reference tests: geometry stripped, locked joints fixed,
damping, friction, armature and stiffness zeroed, constraints and contacts off, an optional
payload as a fixed link on the tip (see tests/test_reference_mujoco.py for why)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

TINY_MASS = 1e-9  # kg, only used if MuJoCo rejects a massless moving link
PAYLOAD_LINK = "excite_payload"


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def mujoco_urdf(path, lock_joints=None, payload=None, tip_joint=None, tiny_mass_links=()) -> str:
    """The URDF text MuJoCo loads: geometry stripped, locked joints fixed, optional payload."""
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for joint in root.iter("joint"):  # <joint> under <transmission> has no type: skip those
        name = joint.get("name")
        if joint.get("type") and name in (lock_joints or {}):
            if float(lock_joints[name]) != 0.0:
                raise NotImplementedError("MuJoCo locking is only done at 0 here")
            joint.set("type", "fixed")
            for child in list(joint):
                if child.tag in ("limit", "dynamics", "axis", "mimic", "safety_controller"):
                    joint.remove(child)
    links = {link.get("name"): link for link in root.findall("link")}
    for name in tiny_mass_links:
        link = links[name]
        for element in link.findall("inertial"):
            link.remove(element)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "mass", value=repr(TINY_MASS))
        ET.SubElement(
            inertial,
            "inertia",
            ixx=repr(TINY_MASS * 1e-3),
            iyy=repr(TINY_MASS * 1e-3),
            izz=repr(TINY_MASS * 1e-3),
            ixy="0",
            ixz="0",
            iyz="0",
        )
    if payload is not None:
        tip = next(j for j in root.findall("joint") if j.get("name") == tip_joint)
        tip_link = tip.find("child").get("link")
        link = ET.SubElement(root, "link", name=PAYLOAD_LINK)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_fmt(payload.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(float(payload.mass)))
        i = payload.inertia_com
        ET.SubElement(
            inertial,
            "inertia",
            **{
                key: repr(float(i[r, c]))
                for key, (r, c) in {
                    "ixx": (0, 0),
                    "ixy": (0, 1),
                    "ixz": (0, 2),
                    "iyy": (1, 1),
                    "iyz": (1, 2),
                    "izz": (2, 2),
                }.items()
            },
        )
        joint = ET.SubElement(root, "joint", name=PAYLOAD_LINK + "_joint", type="fixed")
        ET.SubElement(joint, "parent", link=tip_link)
        ET.SubElement(joint, "child", link=PAYLOAD_LINK)
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    for element in root.findall("mujoco"):
        root.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(
        extension, "compiler", discardvisual="true", fusestatic="false", balanceinertia="false"
    )
    return ET.tostring(root, encoding="unicode")


def _massless_moving_links(path, lock_joints) -> list[str]:
    root = ET.parse(path).getroot()
    moving_children = {
        j.find("child").get("link")
        for j in root.findall("joint")
        if j.get("type") in ("revolute", "continuous", "prismatic")
        and j.get("name") not in (lock_joints or {})
    }
    out = []
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        if link.get("name") in moving_children and (mass is None or float(mass.get("value")) <= 0):
            out.append(link.get("name"))
    return out


def load_mujoco(spec, payload=None, tip_joint=None):
    """(MjModel, tiny-mass links used). Falls back to tiny masses only if MuJoCo insists."""
    tiny: list[str] = []
    try:
        mm = mujoco.MjModel.from_xml_string(
            mujoco_urdf(spec.path, spec.lock_joints, payload, tip_joint)
        )
    except ValueError as err:
        if "mass" not in str(err):
            raise
        tiny = _massless_moving_links(spec.path, spec.lock_joints)
        mm = mujoco.MjModel.from_xml_string(
            mujoco_urdf(spec.path, spec.lock_joints, payload, tip_joint, tiny)
        )
    mm.dof_damping[:] = 0.0
    mm.dof_frictionloss[:] = 0.0
    mm.dof_armature[:] = 0.0
    mm.jnt_stiffness[:] = 0.0
    mm.opt.gravity[:] = [0.0, 0.0, -9.81]
    mm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    mm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return mm, tiny


def dof_index(model, mm) -> np.ndarray:
    """MuJoCo dof (= qpos, all hinges) address of each of our joints, by name; asserts the
    MuJoCo model's moving joints are exactly our chain."""
    names = [mm.joint(k).name for k in range(mm.njnt)]
    assert sorted(names) == sorted(model.joint_names), (names, model.joint_names)
    assert mm.nv == model.n_joints and mm.nq == model.n_joints
    ids = [names.index(name) for name in model.joint_names]
    assert all(mm.jnt_type[k] == mujoco.mjtJoint.mjJNT_HINGE for k in ids)
    assert np.array_equal(mm.jnt_qposadr[ids], mm.jnt_dofadr[ids])
    return np.array(mm.jnt_dofadr[ids])


def mj_inverse(mm, idx, q, dq, ddq) -> np.ndarray:
    data = mujoco.MjData(mm)
    out = np.empty_like(q)
    for j in range(q.shape[0]):
        data.qpos[:] = 0.0
        data.qvel[:] = 0.0
        data.qacc[:] = 0.0
        data.qpos[idx], data.qvel[idx], data.qacc[idx] = q[j], dq[j], ddq[j]
        mujoco.mj_inverse(mm, data)
        out[j] = data.qfrc_inverse[idx]
    return out
