"""Cross-check the dynamics against pinocchio on real URDF arms and on the built-in robots.

For each example-robot-data arm, pinocchio builds its own model from the same URDF (fixed
joints merged, locked joints removed with ``buildReducedModel``); its joints must be exactly
our chain. For the built-in robots (no URDF) pinocchio gets a model converted from ours
(``excite.testing.to_pinocchio``), which checks our recursions, not our data.

Compared, relative to the largest magnitude of the reference (the "scale"):
inverse dynamics vs ``pin.rnea``; the payload regressor vs the last 10 columns of
``pin.computeJointTorqueRegressor``; the full regressor block by block; and
``Y_L @ phi_L == tau(with payload) - tau(without)``.
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="pinocchio (pip package 'pin') is not installed")

from conftest import ArmSpec  # noqa: E402
from excite.dynamics import full_regressor, inverse_dynamics, payload_regressor  # noqa: E402
from excite.robot import load_robot  # noqa: E402
from excite.testing import PIN_TO_PAPER, pinocchio_inertia  # noqa: E402

RTOL = 1e-9
N_SAMPLES = 20


def rel_err(got: np.ndarray, ref: np.ndarray) -> float:
    """max |got - ref| / max |ref|."""
    got, ref = np.asarray(got), np.asarray(ref)
    assert got.shape == ref.shape, (got.shape, ref.shape)
    return float(np.max(np.abs(got - ref)) / max(float(np.max(np.abs(ref))), 1e-300))


def assert_rel(got: np.ndarray, ref: np.ndarray, what: str, rtol: float = RTOL) -> float:
    err = rel_err(got, ref)
    print(f"{what}: max relative deviation {err:.3e}")
    assert err <= rtol, f"{what}: max deviation {err:.3e} of the scale exceeds {rtol:g}"
    return err


# --------------------------------------------------------------------------- pinocchio helpers


def pin_model_from_urdf(spec: ArmSpec):
    """pinocchio's own model of the arm, the locked joints frozen at their values."""
    full = pin.buildModelFromUrdf(str(spec.path))
    if not spec.lock_joints:
        return full
    ref = pin.neutral(full)
    ids = []
    for name, value in spec.lock_joints.items():
        assert full.existJointName(name), name
        jid = full.getJointId(name)
        assert full.joints[jid].nq == 1, "only 1-dof joints are locked here"
        ref[full.joints[jid].idx_q] = value
        ids.append(jid)
    return pin.buildReducedModel(full, ids, ref)


def pin_configuration(pm, q: np.ndarray) -> np.ndarray:
    """pinocchio's q vector for our joint angles (continuous joints are [cos, sin])."""
    out = np.zeros(pm.nq)
    for k in range(1, pm.njoints):
        joint = pm.joints[k]
        angle = q[joint.idx_v]
        if joint.nq == 2:  # JointModelRUB*: unbounded revolute
            out[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            assert joint.nq == 1
            out[joint.idx_q] = angle
    return out


def pin_rnea(pm, q, dq, ddq) -> np.ndarray:
    data = pm.createData()
    return np.array(
        [
            pin.rnea(pm, data, pin_configuration(pm, qj), vj, aj).copy()
            for qj, vj, aj in zip(q, dq, ddq, strict=True)
        ]
    )


def pin_regressors(pm, q, dq, ddq) -> np.ndarray:
    """Per-sample joint torque regressor, (N, n, 10 n), columns reordered per block to the paper."""
    data = pm.createData()
    n = pm.nv
    out = []
    for qj, vj, aj in zip(q, dq, ddq, strict=True):
        y = pin.computeJointTorqueRegressor(pm, data, pin_configuration(pm, qj), vj, aj)
        y = np.asarray(y).reshape(n, n, 10)[:, :, PIN_TO_PAPER]
        out.append(y.reshape(n, 10 * n))
    return np.array(out)


def with_pin_payload(pm, payload):
    """Copy of pinocchio model ``pm`` with ``payload`` added to its last body."""
    pm2 = pm.copy()
    last = pm2.njoints - 1
    pm2.inertias[last] = pm2.inertias[last] + pin.Inertia(
        float(payload.mass), np.array(payload.com), np.array(payload.inertia_com)
    )
    return pm2


def assert_same_chain(model, pm) -> None:
    names = tuple(pm.names[k] for k in range(1, pm.njoints))
    assert names == model.joint_names, (names, model.joint_names)
    assert pm.nv == model.n_joints
    assert all(pm.joints[k].nv == 1 for k in range(1, pm.njoints))
    # a serial chain: joint k's parent is joint k-1
    assert [pm.parents[k] for k in range(1, pm.njoints)] == list(range(pm.njoints - 1))
    np.testing.assert_allclose(pm.gravity.linear, model.gravity, rtol=0, atol=1e-15)
    np.testing.assert_allclose(pm.gravity.angular, 0.0, atol=0)


# --------------------------------------------------------------------------- URDF arms


@pytest.fixture
def arm_models(arm):
    model = arm.load()
    pm = pin_model_from_urdf(arm)
    assert_same_chain(model, pm)
    return model, pm


def test_chain_matches_pinocchio(arm_models):
    model, pm = arm_models
    # the kinematics too: the last joint's placement at q = 0 coincides
    data = pm.createData()
    pin.forwardKinematics(pm, data, pin_configuration(pm, np.zeros(model.n_joints)))
    total = np.eye(4)
    for placement in model.placements:
        total = total @ placement
    np.testing.assert_allclose(data.oMi[pm.njoints - 1].homogeneous, total, atol=1e-12)


def test_inverse_dynamics_matches_rnea(arm_models, rng, make_states, make_payload):
    model, pm = arm_models
    q, dq, ddq = make_states(rng, N_SAMPLES, model.n_joints)
    assert_rel(inverse_dynamics(model, q, dq, ddq), pin_rnea(pm, q, dq, ddq), f"{model.name} rnea")
    payload = make_payload(rng)
    assert_rel(
        inverse_dynamics(model.with_payload(payload), q, dq, ddq),
        pin_rnea(with_pin_payload(pm, payload), q, dq, ddq),
        f"{model.name} rnea with payload",
    )


@pytest.mark.parametrize("reference", [False, True], ids=["kernel", "numpy"])
def test_payload_regressor_matches(arm_models, rng, make_states, reference):
    model, pm = arm_models
    n = model.n_joints
    q, dq, ddq = make_states(rng, N_SAMPLES, n)
    expected = pin_regressors(pm, q, dq, ddq)[:, :, -10:].reshape(N_SAMPLES * n, 10)
    got = payload_regressor(model, q, dq, ddq, reference=reference)
    assert got.shape == (N_SAMPLES * n, 10)
    path = "numpy" if reference else "kernel"
    assert_rel(got, expected, f"{model.name} payload regressor ({path})")


def test_full_regressor_matches(arm_models, rng, make_states):
    model, pm = arm_models
    n = model.n_joints
    q, dq, ddq = make_states(rng, N_SAMPLES, n)
    expected = pin_regressors(pm, q, dq, ddq).reshape(N_SAMPLES * n, 10 * n)
    got = full_regressor(model, q, dq, ddq)
    assert_rel(got, expected, f"{model.name} full regressor")
    # and it reproduces the torques with our link parameters
    assert_rel(
        got @ model.link_phi.reshape(-1),
        inverse_dynamics(model, q, dq, ddq).reshape(-1),
        f"{model.name} full regressor @ phi",
    )


def test_payload_regressor_predicts_payload_torque(arm_models, rng, make_states, make_payload):
    model, pm = arm_models
    n = model.n_joints
    q, dq, ddq = make_states(rng, N_SAMPLES, n)
    for _ in range(3):
        payload = make_payload(rng)
        loaded = inverse_dynamics(model.with_payload(payload), q, dq, ddq)
        diff = (loaded - inverse_dynamics(model, q, dq, ddq)).reshape(-1)
        y = payload_regressor(model, q, dq, ddq)
        scale = np.max(np.abs(loaded))  # relative to the torques, not to their difference
        err = np.max(np.abs(y @ payload.to_phi() - diff)) / scale
        print(f"{model.name} Y_L phi_L vs tau' - tau: max relative deviation {err:.3e}")
        assert err <= RTOL
        # the same against pinocchio's torques
        pin_diff = (
            pin_rnea(with_pin_payload(pm, payload), q, dq, ddq) - pin_rnea(pm, q, dq, ddq)
        ).reshape(-1)
        assert np.max(np.abs(y @ payload.to_phi() - pin_diff)) / scale <= RTOL


@pytest.mark.slow
def test_locked_joint_at_nonzero_value(rng, make_states, arms):
    """z1 with the gripper frozen half open: the merged gripper inertia moves with the lock."""
    z1 = next(a for a in arms if a.name == "z1")
    spec = ArmSpec("z1-open", z1.relpath, 6, lock_joints={"jointGripper": -0.5})
    model = spec.load()
    pm = pin_model_from_urdf(spec)
    assert_same_chain(model, pm)
    q, dq, ddq = make_states(rng, N_SAMPLES, 6)
    assert_rel(inverse_dynamics(model, q, dq, ddq), pin_rnea(pm, q, dq, ddq), "z1 open rnea")
    closed = z1.load()
    assert not np.allclose(closed.link_phi[-1], model.link_phi[-1])


# --------------------------------------------------------------------------- built-in robots


@pytest.fixture(params=["ur5e", "puma560"])
def builtin_models(request, to_pinocchio):
    model = load_robot(request.param)
    pm = to_pinocchio(model)
    assert_same_chain(model, pm)
    return model, pm


def test_converter_inertia_round_trip(builtin_models):
    model, pm = builtin_models
    for k in range(model.n_joints):
        phi_pin = pm.inertias[k + 1].toDynamicParameters()[PIN_TO_PAPER]
        np.testing.assert_allclose(phi_pin, model.link_phi[k], rtol=0, atol=1e-12)


def test_builtin_matches_pinocchio(builtin_models, rng, make_states, make_payload):
    model, pm = builtin_models
    n = model.n_joints
    q, dq, ddq = make_states(rng, N_SAMPLES, n)
    assert_rel(inverse_dynamics(model, q, dq, ddq), pin_rnea(pm, q, dq, ddq), f"{model.name} rnea")
    regs = pin_regressors(pm, q, dq, ddq)
    for reference in (False, True):
        assert_rel(
            payload_regressor(model, q, dq, ddq, reference=reference),
            regs[:, :, -10:].reshape(-1, 10),
            f"{model.name} payload regressor",
        )
    assert_rel(
        full_regressor(model, q, dq, ddq), regs.reshape(-1, 10 * n), f"{model.name} full regressor"
    )
    payload = make_payload(rng)
    pm_loaded = pm.copy()
    pm_loaded.inertias[n] = pm_loaded.inertias[n] + pinocchio_inertia(payload.to_phi())
    assert_rel(
        inverse_dynamics(model.with_payload(payload), q, dq, ddq),
        pin_rnea(pm_loaded, q, dq, ddq),
        f"{model.name} rnea with payload",
    )
