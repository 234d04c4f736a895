"""Algorithm 1 and 2: properties that hold for any robot, checked on the built-ins and a URDF
arm with a prismatic joint (independent references are in test_reference_*.py)."""

from __future__ import annotations

import numpy as np
import pytest

from excite.dynamics import (
    base_parameters,
    full_regressor,
    inverse_dynamics,
    payload_regressor,
    payload_regressor_vjp,
)
from excite.exceptions import InvalidValueError, ShapeError
from excite.rigid_body import InertialParameters
from excite.robot import RobotModel, load_robot


def with_prismatic() -> RobotModel:
    """ur5e with joint 3 made prismatic along a tilted axis: exercises the prismatic paths."""
    base = load_robot("ur5e")
    kwargs = {f: getattr(base, f) for f in base.__dataclass_fields__}
    prismatic = np.zeros(6, dtype=bool)
    prismatic[2] = True
    axes = np.array(base.axes)
    axes[2] = [0.3, 0.0, 1.0]
    return RobotModel(**{**kwargs, "name": "ur5e-p", "prismatic": prismatic, "axes": axes})


ROBOTS = {
    "ur5e": lambda: load_robot("ur5e"),
    "puma560": lambda: load_robot("puma560"),
    "prismatic": with_prismatic,
}


def random_payload(rng):
    """A solid box of random mass, size and COM, rotated at random."""
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    box = InertialParameters.box(rng.uniform(0.5, 5), rng.uniform(0.05, 0.4, 3))
    return InertialParameters(
        box.mass, rng.normal(scale=0.1, size=3), rot @ box.inertia_com @ rot.T
    )


@pytest.mark.parametrize("name", ROBOTS)
def test_regressor_times_phi_is_torque_difference(name, rng):
    model = ROBOTS[name]()
    q, dq, ddq = rng.normal(size=(3, 40, 6))
    q[:5] *= 1e-3  # near the zero configuration (singular for the UR5e wrist)
    for _ in range(3):
        payload = random_payload(rng)
        tau_l = inverse_dynamics(model.with_payload(payload), q, dq, ddq) - inverse_dynamics(
            model, q, dq, ddq
        )
        y = payload_regressor(model, q, dq, ddq)
        scale = np.abs(tau_l).max()
        assert np.abs(y @ payload.to_phi() - tau_l.ravel()).max() <= 1e-9 * scale


@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_equals_reference_and_batches(name, rng):
    model = ROBOTS[name]()
    q, dq, ddq = rng.normal(size=(3, 4, 25, 6))
    fast = payload_regressor(model, q, dq, ddq)
    ref = payload_regressor(model, q, dq, ddq, reference=True)
    assert fast.shape == (4, 150, 10)
    np.testing.assert_allclose(fast, ref, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(fast[2], payload_regressor(model, q[2], dq[2], ddq[2]), atol=1e-13)
    # eq. (7): rows j*n .. j*n+n-1 are sample j
    single = payload_regressor(model, q[0, 7], dq[0, 7], ddq[0, 7])
    np.testing.assert_allclose(fast[0, 7 * 6 : 8 * 6], single, atol=1e-13)


@pytest.mark.parametrize("name", ROBOTS)
def test_full_regressor_reproduces_torques(name, rng):
    model = ROBOTS[name]()
    q, dq, ddq = rng.normal(size=(3, 10, 6))
    y = full_regressor(model, q, dq, ddq)
    assert y.shape == (60, 60)
    np.testing.assert_allclose(
        y @ model.link_phi.ravel(), inverse_dynamics(model, q, dq, ddq).ravel(), atol=1e-10
    )
    np.testing.assert_allclose(y[:, -10:], payload_regressor(model, q, dq, ddq), atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_vjp_matches_finite_differences(name, rng):
    from excite.dynamics import _kernels
    from excite.dynamics.regressor import kernel_arrays

    model = ROBOTS[name]()
    q, dq, ddq = rng.normal(size=(3, 6, 6))
    w = rng.normal(size=(6, 6, 10))

    def s(q_, dq_, ddq_):
        return float(np.sum(w * payload_regressor(model, q_, dq_, ddq_).reshape(6, 6, 10)))

    bars = payload_regressor_vjp(model, q, dq, ddq, w)
    fast = _kernels.payload_regressor_vjp_kernel(
        *kernel_arrays(model), q.T.copy(), dq.T.copy(), ddq.T.copy(), w.transpose(2, 1, 0).copy()
    )
    eps = 1e-6
    for which, bar in enumerate(bars):
        np.testing.assert_allclose(fast[which].T, bar, atol=1e-11 * np.abs(bar).max())
        for j in range(6):
            for k in range(6):
                states = [q.copy(), dq.copy(), ddq.copy()]
                states[which][j, k] += eps
                up = s(*states)
                states[which][j, k] -= 2 * eps
                fd = (up - s(*states)) / (2 * eps)
                assert fd == pytest.approx(bar[j, k], rel=1e-6, abs=1e-6 * np.abs(bar).max())


def test_base_parameters_rank():
    model = load_robot("ur5e")
    rng = np.random.default_rng(3)
    q, dq, ddq = rng.normal(size=(3, 50, 6))
    rank, basis = base_parameters(payload_regressor(model, q, dq, ddq))
    assert rank == 10 and basis.shape == (10, 10)
    # A single joint moving: far fewer payload combinations are identifiable.
    q1 = np.zeros((50, 6))
    q1[:, 5] = np.linspace(0, 2, 50)
    rank1, basis1 = base_parameters(
        payload_regressor(model, q1, np.zeros_like(q1), np.zeros_like(q1))
    )
    assert rank1 < 10 and basis1.shape == (10, rank1)


def test_first_joint_vertical_leaves_singular_values(rng):
    model = load_robot("ur5e")
    q, dq, ddq = rng.normal(size=(3, 30, 6))
    sv = np.linalg.svd(payload_regressor(model, q, dq, ddq), compute_uv=False)
    q_turned = q.copy()
    q_turned[:, 0] += 1.234
    sv2 = np.linalg.svd(payload_regressor(model, q_turned, dq, ddq), compute_uv=False)
    np.testing.assert_allclose(sv, sv2, rtol=1e-10)


def test_shape_errors_are_clear():
    model = load_robot("ur5e")
    with pytest.raises(ShapeError, match=r"q must have shape \(\.\.\., 6\)"):
        payload_regressor(model, np.zeros((10, 5)), np.zeros((10, 5)), np.zeros((10, 5)))
    with pytest.raises(Exception, match="NaN"):
        inverse_dynamics(model, np.full(6, np.nan), np.zeros(6), np.zeros(6))
    zero = np.zeros(6)
    with pytest.raises(ShapeError, match=r"link_phi must have shape \(6, 10\)"):
        inverse_dynamics(model, zero, zero, zero, link_phi=np.zeros((5, 10)))
    with pytest.raises(InvalidValueError, match="link_phi contains NaN"):
        inverse_dynamics(model, zero, zero, zero, link_phi=np.full((6, 10), np.nan))
