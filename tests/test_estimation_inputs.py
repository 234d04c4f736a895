"""Bad input to the estimators, the accuracy metric and the prior information: one-line excite
errors naming the argument (or a warning where the input is valid but contradicts the data)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from excite.dynamics import payload_regressor
from excite.estimation import (
    NoiseModel,
    estimate_payload,
    payload_error,
    prior_information,
    relative_error,
    simulate_torques,
)
from excite.exceptions import EstimationError, InvalidValueError, ShapeError
from excite.rigid_body import InertialParameters

PAYLOAD = InertialParameters.box(2.0, [0.10, 0.08, 0.12], com=[0.01, -0.02, 0.06])
N = 60


@pytest.fixture(scope="module")
def problem(ur5e):
    """Y_L (N*6, 10) and the noise-free load torques (N, 6) of a generic multi-sine motion."""
    t = np.arange(N) / 25.0
    q = 0.5 * np.sin(np.outer(t, [1.0, 1.3, 0.7, 1.9, 2.3, 1.1]) + np.arange(6))
    dq = np.gradient(q, t, axis=0)
    ddq = np.gradient(dq, t, axis=0)
    y = payload_regressor(ur5e, q, dq, ddq)
    return y, simulate_torques(ur5e, PAYLOAD, q, dq, ddq, NoiseModel("none")).load


# -- 1. the torques' shape --------------------------------------------------------------------


def test_per_joint_torques_are_used_and_a_transposed_one_is_refused(problem):
    y, load = problem
    assert estimate_payload(y, load, "ols").phi[9] == pytest.approx(2.0)
    # n_joints defaults to the columns of a 2-D tau: 'wls' needs no more
    assert estimate_payload(y, load, "wls").phi[9] == pytest.approx(2.0)
    with pytest.raises(ShapeError, match=r"tau_L has shape \(6, 60\).*\(n_joints, N\)"):
        estimate_payload(y, load.T, "ols")
    with pytest.raises(ShapeError, match=r"tau_L must have shape .*\(60, 6\).*got \(6, 60\)"):
        estimate_payload(y, load.T, "ols", n_joints=6)
    with pytest.raises(ShapeError, match=r"tau_L must have shape .*\(120, 3\).*got \(60, 6\)"):
        estimate_payload(y, load, "ols", n_joints=3)
    with pytest.raises(ShapeError, match=r"tau_L must have shape .*got \(59, 6\)"):
        estimate_payload(y, load[:-1], "ols")
    with pytest.raises(ShapeError, match=r"tau_L must have shape \(M,\) or \(N, n_joints\)"):
        estimate_payload(y, load[None], "ols")


# -- 2. n_joints ------------------------------------------------------------------------------


@pytest.mark.parametrize("n_joints", [7, 0, -1, True, 2.5, "6"])
def test_bad_n_joints_is_a_clear_error(problem, n_joints):
    y, load = problem
    with pytest.raises(InvalidValueError, match="n_joints must"):
        estimate_payload(y, load.ravel(), "wls", n_joints=n_joints)


# -- 3. rank_tol ------------------------------------------------------------------------------


@pytest.mark.parametrize("rank_tol", [np.nan, np.inf, 1.0, -1.0, True, "1e-8"])
def test_bad_rank_tol_is_a_clear_error(problem, rank_tol):
    y, load = problem
    with pytest.raises(InvalidValueError, match=r"rank_tol must be a number in \[0, 1\)"):
        estimate_payload(y, load, "ols", rank_tol=rank_tol)


def test_rank_tol_zero_is_allowed(problem):
    y, load = problem
    assert estimate_payload(y, load, "ols", rank_tol=0.0).rank == 10


# -- 4. COM box and ellipsoid -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("com_box", "error", "needle"),
    [
        (([1, 1, 1], [-1, -1, -1]), InvalidValueError, "com_box low must be below high"),
        (([0, 0, 0], [0.1, 0.1, 0]), InvalidValueError, "com_box low must be below high"),
        (([np.nan, 0, 0], [1, 1, 1]), InvalidValueError, "com_box low contains NaN"),
        (([0, 0], [1, 1, 1]), ShapeError, r"com_box low must have shape \(3,\)"),
        (np.zeros(3), ShapeError, "com_box must be a pair"),
    ],
)
@pytest.mark.parametrize("method", ["sdp", "lmi"])
def test_bad_com_box_is_a_clear_error(problem, method, com_box, error, needle):
    y, load = problem
    with pytest.raises(error, match=needle):
        estimate_payload(y, load, method, com_box=com_box)


@pytest.mark.parametrize("method", ["sdp", "lmi"])
def test_a_com_box_that_takes_all_the_mass_warns(problem, method):
    y, load = problem
    with pytest.warns(UserWarning, match="constraints take the mass from 2 kg.*com_box"):
        est = estimate_payload(y, load, method, com_box=([5, 5, 5], [6, 6, 6]))
    assert est.phi[9] < 1e-6
    with warnings.catch_warnings():  # a box around the truth: no warning
        warnings.simplefilter("error")
        est = estimate_payload(y, load, method, com_box=(-0.1 * np.ones(3), 0.1 * np.ones(3)))
    assert est.phi[9] == pytest.approx(2.0, rel=1e-6)


@pytest.mark.parametrize(
    ("ellipsoid", "error", "needle"),
    [
        (([0, 0, 0], [0, 1, 1]), InvalidValueError, "semi-axes must be positive"),
        (([0, 0, 0], [-1, 1, 1]), InvalidValueError, "semi-axes must be positive"),
        (([0, 0, 0], [1e-9, 1, 1]), InvalidValueError, "at least 1e-06 m"),
        (([np.nan, 0, 0], [1, 1, 1]), InvalidValueError, "ellipsoid center contains NaN"),
        (([0, 0], [1, 1, 1]), ShapeError, r"ellipsoid center must have shape \(3,\)"),
        (([0, 0, 0], [1, 1]), ShapeError, r"ellipsoid semi-axes must have shape \(3,\)"),
        ((1.0,), ShapeError, "ellipsoid must be a pair"),
    ],
)
def test_bad_ellipsoid_is_a_clear_error(problem, ellipsoid, error, needle):
    y, load = problem
    with pytest.raises(error, match=needle):
        estimate_payload(y, load, "lmi", ellipsoid=ellipsoid)


def test_a_huge_ellipsoid_costs_nothing(problem):
    y, load = problem
    with warnings.catch_warnings():  # no overflow on 1 / semi-axes^2
        warnings.simplefilter("error")
        est = estimate_payload(y, load, "lmi", ellipsoid=(np.zeros(3), np.full(3, 1e200)))
    assert est.phi[9] == pytest.approx(2.0, rel=1e-6)


# -- 5. relative_error ------------------------------------------------------------------------


def test_relative_error_needs_two_phis_and_a_nonzero_truth():
    phi = PAYLOAD.to_phi()
    with pytest.raises(ShapeError, match=r"phi_true must have shape \(10,\)"):
        relative_error(phi, [1.0])
    with pytest.raises(ShapeError, match=r"phi_hat must have shape \(10,\)"):
        relative_error(np.ones((3, 10)), np.ones(10))
    with pytest.raises(InvalidValueError, match="phi_true contains NaN"):
        relative_error(phi, np.full(10, np.nan))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidValueError, match="phi_true is zero"):
            relative_error(phi, np.zeros(10))
    assert relative_error(1.01 * phi, phi) == pytest.approx(0.01)
    assert payload_error(phi, phi).paper == 0.0


# -- 6. prior_information ---------------------------------------------------------------------


def _estimate(covariance) -> dict:
    return {"info": {"covariance": covariance, "samples": 100, "residual_rms": 2.0}}


@pytest.mark.parametrize("samples", [np.nan, np.inf, 1.5, True, "100", 0, -3])
def test_prior_samples_must_be_a_positive_integer(samples):
    with pytest.raises(InvalidValueError, match=r"samples .*must be a positive integer"):
        prior_information(_estimate(np.eye(10).tolist()), samples)


def test_prior_of_a_valid_covariance():
    prior = prior_information(_estimate(np.eye(10).tolist()), np.int64(50))
    np.testing.assert_allclose(prior, 50 / 100 * 4.0 * np.eye(10))


@pytest.mark.parametrize(
    ("covariance", "error", "needle"),
    [
        (-np.eye(10), InvalidValueError, "covariance is not positive semidefinite"),
        (np.diag([1.0] * 9 + [-1e-3]), InvalidValueError, "covariance is not positive semi"),
        (np.triu(np.ones((10, 10))), InvalidValueError, "covariance is not symmetric"),
        (np.full((10, 10), np.nan), InvalidValueError, "covariance holds NaN or inf"),
        (np.diag([1.0] * 9 + [np.inf]), InvalidValueError, "covariance holds NaN or inf"),
        (np.zeros((10, 10)), EstimationError, "covariance is singular"),
    ],
)
def test_prior_refuses_a_covariance_that_is_not_one(covariance, error, needle):
    with pytest.raises(error, match=needle):
        prior_information(_estimate(covariance), 100)
