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
from mujoco_models import TINY_MASS, dof_index, load_mujoco, mj_inverse  # noqa: E402

RTOL = 1e-6
N_SAMPLES = 20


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
        err_y = float(
            np.max(np.abs((y @ payload.to_phi()).reshape(loaded.shape) - (loaded - base)))
            / np.max(np.abs(loaded))
        )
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
