"""Cross-check inverse dynamics and the payload regressor against MuJoCo's ``mj_inverse``.

Each example-robot-data arm is loaded into MuJoCo from the same URDF, with ``<visual>`` and
``<collision>`` elements removed (no meshes are needed, no contacts exist), locked joints turned
into fixed joints, and a ``<mujoco><compiler .../></mujoco>`` block so that MuJoCo keeps every
link as its own body (``fusestatic="false"``) and uses the URDF inertias unchanged
(``balanceinertia="false"``). Joint damping, friction loss, armature and stiffness are zeroed and
constraints disabled, so ``qfrc_inverse = M(q) ddq + c(q, dq) + g(q)``: the rigid-body torque
our ``inverse_dynamics`` computes. MuJoCo orders its dofs by its body tree, so joints are mapped
by name.

Massless links: MuJoCo refuses a *moving* body with (near) zero mass and no massive
descendant. None of these arms has one (their massless links -- world, ee_link, tool0 -- are
welded), so the models load unchanged and agreement is to rounding (about 1e-15 of the torque
scale). Should a future URDF have one, :func:`load_mujoco` gives such links a tiny mass
(``TINY_MASS``) in the MuJoCo model only and the tolerance is loosened by the torque that mass can
cause; see ``tolerance``.

A payload is added as an extra URDF link on a fixed joint at the last moving joint's child link
(our payload frame), carrying the payload's inertial; then MuJoCo's ``tau' - tau`` must equal
``Y_L @ phi_L``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="MuJoCo (pip package 'mujoco') is not installed")

from excite.dynamics import inverse_dynamics, payload_regressor  # noqa: E402

RTOL = 1e-6
N_SAMPLES = 20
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
        ET.SubElement(inertial, "inertia", ixx=repr(TINY_MASS * 1e-3), iyy=repr(TINY_MASS * 1e-3),
                      izz=repr(TINY_MASS * 1e-3), ixy="0", ixz="0", iyz="0")
    if payload is not None:
        tip = next(j for j in root.findall("joint") if j.get("name") == tip_joint)
        tip_link = tip.find("child").get("link")
        link = ET.SubElement(root, "link", name=PAYLOAD_LINK)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_fmt(payload.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(float(payload.mass)))
        i = payload.inertia_com
        ET.SubElement(inertial, "inertia", **{
            key: repr(float(i[r, c])) for key, (r, c) in
            {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2),
             "izz": (2, 2)}.items()})
        joint = ET.SubElement(root, "joint", name=PAYLOAD_LINK + "_joint", type="fixed")
        ET.SubElement(joint, "parent", link=tip_link)
        ET.SubElement(joint, "child", link=PAYLOAD_LINK)
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    for element in root.findall("mujoco"):
        root.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", discardvisual="true", fusestatic="false",
                  balanceinertia="false")
    return ET.tostring(root, encoding="unicode")


def _massless_moving_links(path, lock_joints) -> list[str]:
    root = ET.parse(path).getroot()
    moving_children = {j.find("child").get("link") for j in root.findall("joint")
                        if j.get("type") in ("revolute", "continuous", "prismatic")
                        and j.get("name") not in (lock_joints or {})}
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
            mujoco_urdf(spec.path, spec.lock_joints, payload, tip_joint))
    except ValueError as err:
        if "mass" not in str(err):
            raise
        tiny = _massless_moving_links(spec.path, spec.lock_joints)
        mm = mujoco.MjModel.from_xml_string(
            mujoco_urdf(spec.path, spec.lock_joints, payload, tip_joint, tiny))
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


def tolerance(tiny_links, q_scale: float, torque_scale: float) -> float:
    """Relative tolerance: RTOL, plus, if tiny masses were added, the torque they can cause
    (TINY_MASS * (g + accelerations) * 1 m lever per link), relative to the torque scale."""
    extra = len(tiny_links) * TINY_MASS * (9.81 + 10.0 * q_scale**2) * 1.0
    return RTOL + extra / torque_scale


def rel_err(got, ref) -> float:
    return float(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))


@pytest.fixture
def mujoco_arm(arm):
    model = arm.load()
    mm, tiny = load_mujoco(arm)
    return arm, model, mm, tiny


def test_mujoco_model_is_our_chain(mujoco_arm):
    _, model, mm, _ = mujoco_arm
    dof_index(model, mm)
    # the moving mass matches too: MuJoCo keeps every link as its own body, we merge them
    moving = mm.body_subtreemass[mm.jnt_bodyid[mm.dof_jntid[dof_index(model, mm)[0]]]]
    assert np.isclose(moving, model.link_phi[:, 9].sum(), rtol=1e-12)


def test_inverse_dynamics_matches_mj_inverse(mujoco_arm, rng, make_states):
    _, model, mm, tiny = mujoco_arm
    idx = dof_index(model, mm)
    q, dq, ddq = make_states(rng, N_SAMPLES, model.n_joints)
    ref = mj_inverse(mm, idx, q, dq, ddq)
    ours = inverse_dynamics(model, q, dq, ddq)
    err = rel_err(ours, ref)
    print(f"{model.name}: max |tau - mj_inverse| / max|tau| = {err:.3e}")
    assert err <= tolerance(tiny, 2.0, np.max(np.abs(ref)))


def test_payload_torque_matches_mj_inverse(mujoco_arm, rng, make_states, make_payload):
    arm, model, mm, tiny = mujoco_arm
    idx = dof_index(model, mm)
    q, dq, ddq = make_states(rng, N_SAMPLES, model.n_joints)
    base = mj_inverse(mm, idx, q, dq, ddq)
    y = payload_regressor(model, q, dq, ddq)
    for _ in range(3):
        payload = make_payload(rng)
        mm_loaded, tiny_loaded = load_mujoco(arm, payload, tip_joint=model.joint_names[-1])
        assert tiny_loaded == tiny
        loaded = mj_inverse(mm_loaded, dof_index(model, mm_loaded), q, dq, ddq)
        tol = tolerance(tiny, 2.0, np.max(np.abs(loaded)))
        ours_loaded = inverse_dynamics(model.with_payload(payload), q, dq, ddq)
        err_tau = rel_err(ours_loaded, loaded)
        err_y = float(np.max(np.abs((y @ payload.to_phi()).reshape(loaded.shape) - (loaded - base)))
                      / np.max(np.abs(loaded)))
        print(f"{model.name}: payload tau {err_tau:.3e}, Y_L phi_L vs MuJoCo tau'-tau {err_y:.3e}")
        assert err_tau <= tol
        assert err_y <= tol


def test_massless_moving_link_fallback(tmp_path, arms, rng, make_states):
    """A UR5 whose wrist_3_link (and so the whole last body) is massless: MuJoCo rejects it,
    load_mujoco gives it TINY_MASS, and we still agree within the loosened tolerance."""
    from types import SimpleNamespace

    from excite.robot import load_urdf

    ur5 = next(a for a in arms if a.name == "ur5")
    root = ET.parse(ur5.path).getroot()
    for link in root.findall("link"):
        if link.get("name") == "wrist_3_link":
            for element in link.findall("inertial"):
                link.remove(element)
    path = tmp_path / "ur5_massless_wrist3.urdf"
    ET.ElementTree(root).write(path)
    model = load_urdf(path)
    assert model.link_phi[-1, 9] == 0.0
    mm, tiny = load_mujoco(SimpleNamespace(path=path, lock_joints={}))
    assert tiny == ["wrist_3_link"]
    idx = dof_index(model, mm)
    q, dq, ddq = make_states(rng, N_SAMPLES, model.n_joints)
    ref = mj_inverse(mm, idx, q, dq, ddq)
    err = rel_err(inverse_dynamics(model, q, dq, ddq), ref)
    print(f"ur5 massless wrist_3 (tiny mass {TINY_MASS:g} kg in MuJoCo): {err:.3e}")
    assert err <= tolerance(tiny, 2.0, np.max(np.abs(ref)))
