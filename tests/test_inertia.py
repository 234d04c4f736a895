"""Inertial parameters <-> phi (eq. 2), payload attachment (eq. 3), frames and consistency."""

from __future__ import annotations

import numpy as np
import pytest

from excite.exceptions import PhysicalConsistencyError
from excite.rigid_body import (
    InertialParameters,
    check_physical_consistency,
    consistency_violations,
    pseudo_inertia,
)
from excite.rigid_body.spatial import inertia_matrix_product, spatial_inertia
from excite.robot import load_robot


def random_body(rng):
    a = rng.normal(size=(3, 3))
    rot, _ = np.linalg.qr(a)
    box = InertialParameters.box(rng.uniform(0.5, 5), rng.uniform(0.05, 0.4, 3))
    return InertialParameters(
        box.mass, rng.normal(scale=0.1, size=3), rot @ box.inertia_com @ rot.T
    )


def test_phi_order_and_round_trip():
    body = InertialParameters(2.0, [0.1, 0.2, 0.3], np.diag([0.01, 0.02, 0.03]))
    phi = body.to_phi()
    # Steiner: I_origin = I_com + m (|c|^2 1 - c c^T)
    assert phi[0] == pytest.approx(0.01 + 2.0 * (0.2**2 + 0.3**2))  # Ixx
    assert phi[1] == pytest.approx(-2.0 * 0.1 * 0.2)  # Ixy
    assert phi[2] == pytest.approx(-2.0 * 0.1 * 0.3)  # Ixz
    assert phi[3] == pytest.approx(0.02 + 2.0 * (0.1**2 + 0.3**2))  # Iyy
    assert phi[6:] == pytest.approx([0.2, 0.4, 0.6, 2.0])
    back = InertialParameters.from_phi(phi)
    np.testing.assert_allclose(back.com, body.com)
    np.testing.assert_allclose(back.inertia_com, body.inertia_com, atol=1e-15)


def test_bracket_map_matches_spatial_inertia(rng):
    for _ in range(5):
        phi = random_body(rng).to_phi()
        x = rng.normal(size=6)
        np.testing.assert_allclose(
            spatial_inertia(phi) @ x, inertia_matrix_product(x) @ phi, atol=1e-14
        )


def test_payload_attachment_is_eq3(rng):
    model = load_robot("ur5e")
    payload = random_body(rng)
    loaded = model.with_payload(payload)
    m_n, p_n = model.link_phi[-1, 9], model.link_phi[-1, 6:9] / model.link_phi[-1, 9]
    m_new = loaded.link_phi[-1, 9]
    assert m_new == pytest.approx(m_n + payload.mass)
    np.testing.assert_allclose(
        loaded.link_phi[-1, 6:9] / m_new,
        (m_n * p_n + payload.mass * payload.com) / (m_n + payload.mass),
    )
    np.testing.assert_allclose(
        loaded.link_phi[-1, :6], model.link_phi[-1, :6] + payload.to_phi()[:6]
    )
    np.testing.assert_array_equal(loaded.link_phi[:-1], model.link_phi[:-1])


def test_tool_frame_transform(rng):
    body = random_body(rng)
    angle = 0.7
    rot = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    trans = np.array([0.0, 0.0, 0.12])
    moved = body.transformed(rot, trans)
    np.testing.assert_allclose(moved.com, rot @ body.com + trans)
    back = moved.transformed(rot.T, -rot.T @ trans)
    np.testing.assert_allclose(back.inertia_com, body.inertia_com, atol=1e-15)
    with pytest.raises(PhysicalConsistencyError, match="proper rotation"):
        body.transformed(np.diag([1.0, 1.0, -1.0]), trans)


def test_consistency_checks():
    good = InertialParameters.box(1.0, [0.1, 0.2, 0.3]).to_phi()
    assert consistency_violations(good) == []
    assert np.linalg.eigvalsh(pseudo_inertia(good))[0] > 0
    check_physical_consistency(good)
    negative = good.copy()
    negative[9] = -1.0
    assert consistency_violations(negative) == ["mass must be positive"]
    # A rod's moments (0, 1, 1) are on the triangle boundary; (0.1, 0.1, 1) violate it.
    bad = InertialParameters.unchecked(1.0, np.zeros(3), np.diag([0.1, 0.1, 1.0])).to_phi()
    problems = consistency_violations(bad)
    assert "principal moments must satisfy the triangle inequality" in problems
    assert "pseudo-inertia must be positive semidefinite" in problems
    with pytest.raises(PhysicalConsistencyError, match="payload is not physically consistent"):
        check_physical_consistency(bad, "payload")
    with pytest.raises(PhysicalConsistencyError, match="symmetric"):
        InertialParameters(1.0, np.zeros(3), np.array([[1, 0.1, 0], [0, 1, 0], [0, 0, 1.0]]))


def test_a_body_no_rigid_body_can_have_is_refused_on_construction():
    """Negative mass, a non-PSD inertia or moments that violate the triangle inequality are a
    PhysicalConsistencyError naming the problem; ``unchecked`` (estimates, published data)
    keeps them, and ``consistency_violations`` names them."""
    with pytest.raises(PhysicalConsistencyError, match="not positive semidefinite"):
        InertialParameters(1.0, np.zeros(3), np.diag([0.1, 0.2, -0.01]))
    with pytest.raises(PhysicalConsistencyError, match="triangle inequality"):
        InertialParameters(1.0, np.zeros(3), np.diag([0.1, 0.1, 0.25]))
    rot, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    with pytest.raises(PhysicalConsistencyError, match="triangle inequality"):
        InertialParameters(1.0, np.zeros(3), rot @ np.diag([0.1, 0.1, 0.25]) @ rot.T)
    rod = InertialParameters(1.0, np.zeros(3), np.diag([0.0, 0.1, 0.1]))  # on the boundary
    assert rod.mass == 1.0
    odd = InertialParameters.unchecked(1.0, np.zeros(3), np.diag([0.1, 0.1, 0.25]))
    assert "principal moments must satisfy the triangle inequality" in consistency_violations(
        odd.to_phi()
    )
    with pytest.raises(PhysicalConsistencyError, match="triangle inequality"):
        InertialParameters.from_phi(odd.to_phi())
    assert InertialParameters.from_phi(odd.to_phi(), check=False).mass == 1.0
    with pytest.raises(PhysicalConsistencyError, match="mass must be >= 0"):
        InertialParameters.unchecked(-1.0, np.zeros(3), np.eye(3))
