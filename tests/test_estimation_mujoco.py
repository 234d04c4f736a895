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
must recover the payload. The MuJoCo model comes from tests/mujoco_models.py.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

mujoco = pytest.importorskip("mujoco", reason="MuJoCo (pip package 'mujoco') is not installed")

import excite  # noqa: E402
from conftest import erd_urdf  # noqa: E402
from excite.cli import main  # noqa: E402
from excite.dynamics import inverse_dynamics, payload_regressor  # noqa: E402
from excite.estimation import (  # noqa: E402
    estimate_from_logs,
    estimate_payload,
    payload_error,
    relative_error,
    write_log,
)
from excite.rigid_body import InertialParameters  # noqa: E402
from excite.robot import load_urdf  # noqa: E402
from mujoco_models import PAYLOAD_LINK, dof_index, load_mujoco, mj_inverse  # noqa: E402

UR5 = "ur_description/urdf/ur5_robot.urdf"
TIP_LINK = "wrist_3_link"
Q0 = np.array([0.3, -1.2, 1.1, -1.4, -1.5, 0.4])
RATE_HZ = 100.0
PAYLOAD = InertialParameters.box(2.0, (0.08, 0.10, 0.12)).transformed(
    Rotation.from_euler("xyz", [0.3, -0.2, 0.5]).as_matrix(), np.array([0.01, -0.02, 0.06])
)


@pytest.fixture(scope="module")
def setup():
    path = erd_urdf(UR5)
    model = load_urdf(path)
    assert model.joint_names[-1] == "wrist_3_joint"
    mm, _ = load_mujoco(
        SimpleNamespace(path=path, lock_joints={}), PAYLOAD, tip_joint="wrist_3_joint"
    )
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
    est = InertialParameters(
        result["payload"]["mass"],
        np.array(result["payload"]["com"]),
        np.array(result["payload"]["inertia_com"]),
    )
    err_phi = relative_error(est.to_phi(), PAYLOAD.to_phi())
    err_mass = abs(est.mass - PAYLOAD.mass) / PAYLOAD.mass
    err_com = np.linalg.norm(est.com - PAYLOAD.com)
    print(
        f"MuJoCo UR5, 1 % noise, {len(t)} samples: phi error {err_phi:.4f}, "
        f"mass error {100 * err_mass:.2f} %, COM error {1000 * err_com:.2f} mm"
    )
    assert result["info"]["rank"] == 10 and result["info"]["consistent"]
    assert result["info"]["samples"] == len(t)
    assert err_phi <= 0.03
    assert err_mass <= 0.02


def test_friction_from_mujoco_damping_is_estimated_and_flagged_when_ignored(setup, tmp_path):
    """MuJoCo's joint damping (viscous friction, N m s/rad) in the measured torques: estimated
    with --friction, and reported by the model check when left out."""
    path, model, (t, q, dq, ddq), _ = setup
    mm, _ = load_mujoco(SimpleNamespace(path=path, lock_joints={}), PAYLOAD, "wrist_3_joint")
    damping = np.array([3.0, 3.0, 2.0, 1.0, 1.0, 0.5])
    idx = dof_index(model, mm)
    mm.dof_damping[idx] = damping
    tau = mj_inverse(mm, idx, q, dq, ddq)
    rng = np.random.default_rng(7)
    measured = tau + 0.01 * np.abs(tau) * rng.standard_normal(tau.shape)
    log = write_log(tmp_path / "damped.csv", t, q, measured, dq, ddq)
    ignored = estimate_from_logs(model, log)
    assert any("do not fit the model" in w for w in ignored.warnings), ignored.warnings
    modelled = estimate_from_logs(model, log, friction="viscous+coulomb")
    np.testing.assert_allclose(modelled.friction["viscous"], damping, rtol=0.1, atol=0.05)
    np.testing.assert_allclose(modelled.friction["coulomb"], 0.0, atol=0.05)
    err = payload_error(modelled.estimate.phi, PAYLOAD.to_phi())
    assert err.mass_pct < 1.0 and err.com_mm < 1.0, err
    assert not any("do not fit" in w for w in modelled.warnings), modelled.warnings
