"""Independent end-to-end check of payload estimation: MuJoCo measures, excite estimates.

MuJoCo simulates the UR5 of example-robot-data (``ur_description/urdf/ur5_robot.urdf``)
carrying a payload: the URDF is loaded with ``<visual>``/``<collision>`` stripped, a
``<mujoco><compiler fusestatic="false" balanceinertia="false"/></mujoco>`` block (every link its
own body, inertias unchanged), and the payload added as a link on a fixed joint under
``wrist_3_link`` (our payload frame, see ``excite.robot.load_urdf``) with the payload's mass, COM
and inertia. Damping, friction loss, armature and stiffness are zeroed and constraints and
contacts disabled, so ``mj_inverse`` gives the rigid-body torques tau' = M ddq + c + g.

Our side only knows the bare robot: ``excite.robot.load_urdf`` of the same file. A trajectory
is planned for it (``excite.design``), MuJoCo's tau' along it gets the paper's noise (1 % of
|tau'| per sample and joint) and is written as a CSV log, and ``excite estimate --robot <urdf>``
must recover the payload. The approach follows tests/test_reference_mujoco.py.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

mujoco = pytest.importorskip("mujoco", reason="MuJoCo (pip package 'mujoco') is not installed")

import excite  # noqa: E402
from conftest import erd_urdf  # noqa: E402
from excite.cli import main  # noqa: E402
from excite.dynamics import InertialParameters, inverse_dynamics, payload_regressor  # noqa: E402
from excite.estimation import estimate_payload, relative_error, write_log  # noqa: E402
from excite.robot import load_urdf  # noqa: E402

UR5 = "ur_description/urdf/ur5_robot.urdf"
TIP_LINK = "wrist_3_link"
PAYLOAD_LINK = "excite_payload"
Q0 = np.array([0.3, -1.2, 1.1, -1.4, -1.5, 0.4])
RATE_HZ = 100.0
PAYLOAD = InertialParameters.box(2.0, (0.08, 0.10, 0.12)).transformed(
    Rotation.from_euler("xyz", [0.3, -0.2, 0.5]).as_matrix(), np.array([0.01, -0.02, 0.06]))


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def mujoco_xml(path, payload: InertialParameters | None) -> str:
    """The URDF MuJoCo loads: geometry stripped, the payload as a fixed child of wrist_3_link."""
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    if payload is not None:
        link = ET.SubElement(root, "link", name=PAYLOAD_LINK)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_fmt(payload.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(float(payload.mass)))
        i = payload.inertia_com
        ET.SubElement(inertial, "inertia", ixx=repr(float(i[0, 0])), ixy=repr(float(i[0, 1])),
                      ixz=repr(float(i[0, 2])), iyy=repr(float(i[1, 1])),
                      iyz=repr(float(i[1, 2])), izz=repr(float(i[2, 2])))
        joint = ET.SubElement(root, "joint", name=PAYLOAD_LINK + "_joint", type="fixed")
        ET.SubElement(joint, "parent", link=TIP_LINK)
        ET.SubElement(joint, "child", link=PAYLOAD_LINK)
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    for element in root.findall("mujoco"):
        root.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", discardvisual="true", fusestatic="false",
                  balanceinertia="false")
    return ET.tostring(root, encoding="unicode")


def load_mujoco(path, payload, gravity):
    mm = mujoco.MjModel.from_xml_string(mujoco_xml(path, payload))
    mm.dof_damping[:] = 0.0
    mm.dof_frictionloss[:] = 0.0
    mm.dof_armature[:] = 0.0
    mm.jnt_stiffness[:] = 0.0
    mm.opt.gravity[:] = gravity
    mm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    mm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return mm


def dof_index(model, mm) -> np.ndarray:
    """MuJoCo dof address of each of our joints, by name (MuJoCo orders by its body tree)."""
    names = [mm.joint(k).name for k in range(mm.njnt)]
    assert sorted(names) == sorted(model.joint_names), names
    assert mm.nv == mm.nq == model.n_joints
    ids = [names.index(name) for name in model.joint_names]
    return np.array(mm.jnt_dofadr[ids])


def mj_inverse(mm, idx, q, dq, ddq) -> np.ndarray:
    """tau' (T, n) from mujoco.mj_inverse, one sample at a time (qpos, qvel, qacc set)."""
    data = mujoco.MjData(mm)
    out = np.empty_like(q)
    for j in range(q.shape[0]):
        data.qpos[idx], data.qvel[idx], data.qacc[idx] = q[j], dq[j], ddq[j]
        mujoco.mj_inverse(mm, data)
        out[j] = data.qfrc_inverse[idx]
    return out


@pytest.fixture(scope="module")
def setup():
    path = erd_urdf(UR5)
    model = load_urdf(path)
    assert model.joint_names[-1] == "wrist_3_joint"
    mm = load_mujoco(path, PAYLOAD, np.asarray(model.gravity, dtype=float))
    # MuJoCo's payload body hangs off wrist_3_link with the payload's mass
    body = mm.body(PAYLOAD_LINK)
    assert mm.body(int(body.parentid[0])).name == TIP_LINK
    assert float(body.mass[0]) == pytest.approx(PAYLOAD.mass)
    result = excite.design(model, Q0, rng=0)
    assert result.status == "ok"
    t, q, dq, ddq = result.trajectory.resample(RATE_HZ)
    tau_true = mj_inverse(mm, dof_index(model, mm), q, dq, ddq)
    return path, model, (t, q, dq, ddq), tau_true


def test_mujoco_torques_are_explained_by_the_payload_regressor(setup):
    """Noise-free: MuJoCo's tau' minus our link model is Y_L phi_L, and every estimator
    recovers phi_L."""
    _, model, (_, q, dq, ddq), tau_true = setup
    tau_l = tau_true - inverse_dynamics(model, q, dq, ddq)
    y = payload_regressor(model, q, dq, ddq)
    phi = PAYLOAD.to_phi()
    scale = np.abs(tau_true).max()
    assert np.abs(y @ phi - tau_l.ravel()).max() <= 1e-8 * scale
    for method in ("ols", "lmi"):
        est = estimate_payload(y, tau_l.ravel(), method)
        assert relative_error(est.phi, phi) <= 1e-6, method


def test_cli_estimates_mujoco_payload(setup, tmp_path, capsys):
    path, _, (t, q, dq, ddq), tau_true = setup
    rng = np.random.default_rng(2026)
    tau_measured = tau_true + 0.01 * np.abs(tau_true) * rng.standard_normal(tau_true.shape)
    log = write_log(tmp_path / "ur5_payload.csv", t, q, tau_measured, dq, ddq)
    code = main(["estimate", "--log", str(log), "--robot", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    result = json.loads(out)
    est = InertialParameters(result["payload"]["mass"], np.array(result["payload"]["com"]),
                             np.array(result["payload"]["inertia_com"]))
    err_phi = relative_error(est.to_phi(), PAYLOAD.to_phi())
    err_mass = abs(est.mass - PAYLOAD.mass) / PAYLOAD.mass
    err_com = np.linalg.norm(est.com - PAYLOAD.com)
    print(f"MuJoCo UR5, 1 % noise, {len(t)} samples: phi error {err_phi:.4f}, "
          f"mass error {100 * err_mass:.2f} %, COM error {1000 * err_com:.2f} mm")
    assert result["info"]["rank"] == 10 and result["info"]["consistent"]
    assert result["info"]["samples"] == len(t)
    assert err_phi <= 0.03
    assert err_mass <= 0.02
