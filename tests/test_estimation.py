"""Payload estimation (paper Sec. IV.C): simulated torques, the four estimators, logs and the CLI.

The payload's phi_L = [Ixx Ixy Ixz Iyy Iyz Izz, m px, m py, m pz, m] (inertia about the last
joint frame's origin, in that frame) is estimated from Y_L phi_L = tau_L = tau' - tau (eq. 6-7).
The reference set-up is the paper's: the UR5e on its optimal trajectory (100 samples at 25 Hz),
noise std = 1 % of |tau'| per sample and joint on the measured tau', 10 repetitions, accuracy
||phi_hat - phi|| / ||phi||.
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import excite
from conftest import random_payload
from excite._json import dumps
from excite.cli import main
from excite.dynamics import inverse_dynamics, payload_regressor
from excite.estimation import (
    METHODS,
    LogEstimate,
    NoiseModel,
    estimate_from_logs,
    estimate_payload,
    payload_error,
    read_log,
    relative_error,
    simulate_log,
    simulate_torques,
    write_log,
)
from excite.estimation.estimators import PHI_NAMES, CompressedColumns
from excite.estimation.signals import whole_periods
from excite.exceptions import EstimationError, InvalidValueError, LogError, ShapeError
from excite.rigid_body import InertialParameters, consistency_violations, pseudo_inertia

Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
N_REPS = 10  # the paper's repetitions
PSD_NAME = "pseudo-inertia must be positive semidefinite"


def box_payload(mass: float, size, com, rpy=(0.0, 0.0, 0.0)) -> InertialParameters:
    """A solid box of ``mass`` (kg) and edges ``size`` (m), rotated by ``rpy`` about its COM,
    with its COM at ``com`` (m) in the payload frame."""
    rot = Rotation.from_euler("xyz", rpy).as_matrix()
    return InertialParameters.box(mass, size).transformed(rot, np.asarray(com, dtype=float))


PAYLOAD_2KG = box_payload(2.0, (0.08, 0.10, 0.12), (0.01, -0.02, 0.06), (0.3, -0.2, 0.5))
PAYLOAD_4KG = box_payload(4.0, (0.15, 0.10, 0.20), (-0.03, 0.02, 0.09), (-0.4, 0.1, 1.0))
EMPTY = InertialParameters.point_mass(0.0, (0.0, 0.0, 0.0))


# -- shared set-up ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def optimal(ur5e):
    """The optimal trajectory from Q0 (Problem 1, seeded; no floor: estimation is tested here,
    with the paper's figures)."""
    result = excite.design(ur5e, Q0, limits=excite.Limits(collisions=False), rng=0)
    assert result.status == "ok"
    return result.trajectory


@pytest.fixture(scope="module")
def states(optimal):
    """(q, dq, ddq), each (100, 6): the paper's 100 samples at 25 Hz."""
    return optimal.samples()


@pytest.fixture(scope="module")
def y_l(ur5e, states):
    return payload_regressor(ur5e, *states)


def load_torque(model, payload, states, noise, seed):
    """tau_L (N*n,) of one noisy draw."""
    return simulate_torques(model, payload, *states, noise, rng=seed).load.ravel()


def only_last_joint_moves(n_samples: int = 100, rate: float = 25.0):
    """(t, q, dq, ddq): joints 1-5 fixed at a generic pose, joint 6 a sine (does not excite)."""
    t = np.arange(n_samples) / rate
    q = np.tile([0.2, -1.2, 1.0, 0.3, 0.5, 0.0], (n_samples, 1))
    dq, ddq = np.zeros_like(q), np.zeros_like(q)
    w, a = np.pi / 2, 0.8
    q[:, 5] += a * np.sin(w * t)
    dq[:, 5] = a * w * np.cos(w * t)
    ddq[:, 5] = -a * w * w * np.sin(w * t)
    return t, q, dq, ddq


def inertia_about_origin(phi) -> np.ndarray:
    return np.asarray(phi)[[0, 1, 2, 1, 3, 4, 2, 4, 5]].reshape(3, 3)


def assert_sdp_feasible(phi) -> None:
    """The paper's constraints: m >= 0 and the inertia about the frame origin PSD (to solver
    precision)."""
    inertia = inertia_about_origin(phi)
    eig = np.linalg.eigvalsh(inertia)
    assert phi[9] >= -1e-9, phi
    assert eig[0] >= -1e-8 * max(eig[-1], 1e-12), eig


# -- noise-free recovery ----------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_noise_free_recovers_payload(method, ur5e, states, y_l):
    rng = np.random.default_rng(7)
    payloads = [PAYLOAD_2KG, PAYLOAD_4KG, *(random_payload(rng) for _ in range(3))]
    for payload in payloads:
        phi = payload.to_phi()
        tau = load_torque(ur5e, payload, states, NoiseModel("none"), None)
        np.testing.assert_allclose(tau, y_l @ phi, rtol=1e-9, atol=1e-9 * np.abs(tau).max())
        est = estimate_payload(y_l, tau, method, n_joints=6)
        assert est.rank == 10 and est.identifiable is None
        assert est.status == "ok"
        assert relative_error(est.phi, phi) <= 1e-6, (method, payload)
        assert est.payload is not None
        assert est.payload.mass == pytest.approx(payload.mass, rel=1e-6)
        assert est.consistent


def test_relative_error_is_the_paper_metric():
    phi = PAYLOAD_2KG.to_phi()
    delta = np.zeros(10)
    delta[9] = 0.01 * np.linalg.norm(phi)
    assert relative_error(phi + delta, phi) == pytest.approx(0.01)
    assert relative_error(phi, phi) == 0.0


# -- paper noise ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper_noise_estimates(ur5e, states, y_l):
    """{method: [PayloadEstimate] * 10}: 2 kg payload, 1 % of |tau'|, the same 10 draws."""
    out: dict[str, list] = {m: [] for m in METHODS}
    for seed in range(N_REPS):
        tau = load_torque(ur5e, PAYLOAD_2KG, states, NoiseModel("paper", 0.01), seed)
        for method in METHODS:
            out[method].append(estimate_payload(y_l, tau, method, n_joints=6))
    return out


@pytest.mark.parametrize("method", METHODS)
def test_paper_noise_median_error(method, paper_noise_estimates):
    errors = [relative_error(e.phi, PAYLOAD_2KG.to_phi()) for e in paper_noise_estimates[method]]
    print(f"{method}: median {np.median(errors):.4f}, max {np.max(errors):.4f}")
    assert np.median(errors) <= 0.015
    assert all(e.status == "ok" for e in paper_noise_estimates[method])


def test_constrained_estimators_are_consistent_with_paper_noise(paper_noise_estimates):
    for est in paper_noise_estimates["sdp"]:
        assert_sdp_feasible(est.phi)
    for est in paper_noise_estimates["lmi"]:
        assert PSD_NAME not in consistency_violations(est.phi, tol=1e-6)
        assert est.consistent  # a 2 kg box is well inside the feasible set


def test_wls_not_worse_than_ols(paper_noise_estimates):
    phi = PAYLOAD_2KG.to_phi()
    ols = np.median([relative_error(e.phi, phi) for e in paper_noise_estimates["ols"]])
    wls = np.median([relative_error(e.phi, phi) for e in paper_noise_estimates["wls"]])
    print(f"median relative error: ols {ols:.4f}, wls {wls:.4f}")
    assert wls <= ols


def test_hard_case_tiny_payload_heavy_noise(ur5e, states, y_l):
    """0.05 kg with 5 % noise: OLS returns physically impossible payloads, the constrained
    estimators never do."""
    tiny = box_payload(0.05, (0.03, 0.03, 0.03), (0.0, 0.0, 0.03))
    ols_bad = lmi_bad = 0
    for seed in range(N_REPS):
        tau = load_torque(ur5e, tiny, states, NoiseModel("paper", 0.05), seed)
        ols = estimate_payload(y_l, tau, "ols")
        sdp = estimate_payload(y_l, tau, "sdp")
        lmi = estimate_payload(y_l, tau, "lmi")
        ols_bad += bool(consistency_violations(ols.phi, tol=1e-6))
        lmi_bad += PSD_NAME in consistency_violations(lmi.phi, tol=1e-6)
        assert_sdp_feasible(sdp.phi)
        if seed == 0:  # the same draw: OLS impossible, LMI not
            assert consistency_violations(ols.phi, tol=1e-6) and not ols.consistent
            assert np.linalg.eigvalsh(pseudo_inertia(ols.phi))[0] < 0
            # PSD to the solver's accuracy, relative to the matrix's norm (its estimated mass
            # can be near 0 here, far below the pseudo-inertia's largest eigenvalue)
            eig = np.linalg.eigvalsh(pseudo_inertia(lmi.phi))
            assert eig[0] >= -1e-9 * eig[-1]
    assert ols_bad >= N_REPS // 2
    assert lmi_bad == 0


# -- ellipsoid / COM box ----------------------------------------------------------------------


def test_ellipsoid_keeps_com_inside(ur5e, states, y_l):
    """An ellipsoid that excludes the true COM (|c| = 6.4 cm, ellipsoid radius 4 cm around the
    origin): the estimate's whole mass, hence its COM, stays inside."""
    center, axes = np.zeros(3), np.full(3, 0.04)
    assert np.sum(((PAYLOAD_2KG.com - center) / axes) ** 2) > 1.5
    for seed in range(3):
        tau = load_torque(ur5e, PAYLOAD_2KG, states, NoiseModel("paper", 0.01), seed)
        est = estimate_payload(y_l, tau, "lmi", ellipsoid=(center, axes))
        assert est.payload is not None
        assert np.sum(((est.payload.com - center) / axes) ** 2) <= 1.0 + 1e-6
        assert PSD_NAME not in consistency_violations(est.phi, tol=1e-6)
    # an ellipsoid around the truth costs nothing
    tau = load_torque(ur5e, PAYLOAD_2KG, states, NoiseModel("paper", 0.01), 0)
    free = estimate_payload(y_l, tau, "lmi")
    bounded = estimate_payload(y_l, tau, "lmi", ellipsoid=(PAYLOAD_2KG.com, np.full(3, 0.2)))
    np.testing.assert_allclose(bounded.phi, free.phi, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("method", ["sdp", "lmi"])
def test_com_box_keeps_com_inside(method, ur5e, states, y_l):
    low, high = np.array([-0.05, -0.05, 0.0]), np.array([0.05, 0.05, 0.04])  # true z: 0.06
    assert PAYLOAD_2KG.com[2] > high[2]
    for seed in range(3):
        tau = load_torque(ur5e, PAYLOAD_2KG, states, NoiseModel("paper", 0.01), seed)
        est = estimate_payload(y_l, tau, method, com_box=(low, high))
        assert est.payload is not None
        assert np.all(est.payload.com >= low - 1e-6) and np.all(est.payload.com <= high + 1e-6)
        assert est.payload.com[2] == pytest.approx(high[2], abs=1e-4)  # the bound is active


# -- covariance -------------------------------------------------------------------------------


@pytest.mark.slow
def test_ols_covariance_is_calibrated(ur5e, states, y_l):
    """With 'absolute' (homoscedastic) noise the OLS covariance sigma^2 (Y^T Y)^-1 predicts the
    spread of phi_hat: z-scores over many draws have unit standard deviation."""
    phi = PAYLOAD_2KG.to_phi()
    z = []
    for seed in range(200):
        tau = load_torque(ur5e, PAYLOAD_2KG, states, NoiseModel("absolute", 0.05), seed)
        est = estimate_payload(y_l, tau, "ols")
        assert est.covariance.shape == (10, 10)
        z.append((est.phi - phi) / np.sqrt(np.diag(est.covariance)))
    cov = est.covariance
    np.testing.assert_allclose(cov, cov.T, rtol=1e-10, atol=1e-14)
    assert np.linalg.eigvalsh(cov)[0] > 0
    spread = np.std(z, axis=0)
    print("z-score std per parameter:", np.round(spread, 3))
    assert np.all((spread >= 0.7) & (spread <= 1.3)), spread
    assert np.all(np.abs(np.mean(z, axis=0)) < 0.3)  # unbiased


def test_every_method_reports_a_covariance_and_intervals(paper_noise_estimates):
    for method in ("wls", "sdp", "lmi"):
        est = paper_noise_estimates[method][0]
        assert est.covariance.shape == (10, 10)
        assert np.all(np.linalg.eigvalsh(est.covariance) > 0)
        spread = est.uncertainty
        assert spread.mass.low < est.payload.mass < spread.mass.high
        assert spread.com.std.shape == (3,) and spread.inertia_com.std.shape == (3, 3)


# -- rank deficiency and input errors ---------------------------------------------------------


def _rank_deficient_problem(ur5e):
    _, q, dq, ddq = only_last_joint_moves()
    y = payload_regressor(ur5e, q, dq, ddq)
    tau = load_torque(ur5e, PAYLOAD_2KG, (q, dq, ddq), NoiseModel("none"), None)
    return y, tau


@pytest.mark.parametrize("method", ["ols", "wls", "sdp", "lmi"])
def test_rank_deficient_trajectory_warns(method, ur5e):
    """Only joint 6 moves: the payload spins about its z axis, so Ixx, Ixy, Iyy never act."""
    y, tau = _rank_deficient_problem(ur5e)
    with pytest.warns(UserWarning, match="rank") as record:
        est = estimate_payload(y, tau, method, n_joints=6)
    assert est.rank < 10
    message = next(str(w.message) for w in record if "rank" in str(w.message))
    named = set(message.split("least determined: ")[1].split(".")[0].split(", "))
    assert named == {"Ixx", "Ixy", "Iyy"}, message
    assert est.identifiable.shape == (10, est.rank)
    unseen = [PHI_NAMES.index(n) for n in ("Ixx", "Ixy", "Iyy")]
    assert np.abs(est.identifiable[unseen]).max() < 1e-6
    assert est.covariance is None
    # what is identifiable is recovered (noise-free)
    proj = est.identifiable.T
    np.testing.assert_allclose(proj @ est.phi, proj @ PAYLOAD_2KG.to_phi(), rtol=1e-5, atol=1e-6)


def test_shape_and_value_errors(y_l):
    tau = y_l @ PAYLOAD_2KG.to_phi()
    with pytest.raises(ShapeError, match="Y_L"):
        estimate_payload(y_l[:, :9], tau, "ols")
    with pytest.raises(ShapeError, match="Y_L"):
        estimate_payload(y_l.ravel(), tau, "ols")
    with pytest.raises(ShapeError, match="tau_L"):
        estimate_payload(y_l, tau[:-1], "ols")
    with pytest.raises(ShapeError, match="tau_L"):
        estimate_payload(y_l, np.append(tau, 0.0), "lmi")
    bad_y = y_l.copy()
    bad_y[3, 4] = np.nan
    with pytest.raises(InvalidValueError, match="Y_L contains NaN"):  # not a ShapeError
        estimate_payload(bad_y, tau, "ols")
    bad_tau = tau.copy()
    bad_tau[0] = np.inf
    with pytest.raises(InvalidValueError, match="tau_L contains NaN"):
        estimate_payload(y_l, bad_tau, "sdp")
    with pytest.raises(InvalidValueError, match="unknown method"):
        estimate_payload(y_l, tau, "ridge")
    with pytest.raises(InvalidValueError, match="n_joints"):
        estimate_payload(y_l, tau, "wls")
    with pytest.raises(ShapeError, match="weights"):
        estimate_payload(y_l, tau, "wls", weights=np.ones(5))
    with pytest.raises(InvalidValueError, match="positive"):
        estimate_payload(y_l, tau, "wls", weights=-np.ones(len(tau)))


def test_tau_may_be_given_per_joint(ur5e, states, y_l):
    meas = simulate_torques(ur5e, PAYLOAD_2KG, *states, NoiseModel("none"))
    est = estimate_payload(y_l, meas.load, "ols")  # (N, n) is raveled row-major like Y_L
    assert relative_error(est.phi, PAYLOAD_2KG.to_phi()) <= 1e-9


# -- noise models -----------------------------------------------------------------------------


def _draws(model, states, noise, n_draws, payload=PAYLOAD_2KG):
    out = [simulate_torques(model, payload, *states, noise, rng=s) for s in range(n_draws)]
    return out[0], np.array([m.measured - m.true for m in out])


@pytest.mark.slow
def test_paper_noise_scales_with_true_torque(ur5e, states):
    first, noise = _draws(ur5e, states, NoiseModel("paper", 0.01), 300)
    spread = noise.std(axis=0)  # (N, n): per sample and joint
    expected = 0.01 * np.abs(first.true)
    big = expected > 0.05 * expected.max()
    ratio = spread[big] / expected[big]
    assert np.median(np.abs(ratio - 1.0)) < 0.06
    assert np.corrcoef(spread.ravel(), expected.ravel())[0, 1] > 0.99
    np.testing.assert_allclose(np.std(noise / np.abs(first.true)), 0.01, rtol=0.03)


@pytest.mark.slow
def test_load_noise_only_perturbs_tau_l(ur5e, states):
    first, noise = _draws(ur5e, states, NoiseModel("load", 0.02), 300)
    tau_l = first.true - first.links
    big = np.abs(tau_l) > 0.05 * np.abs(tau_l).max()
    ratio = noise.std(axis=0)[big] / (0.02 * np.abs(tau_l[big]))
    assert np.median(np.abs(ratio - 1.0)) < 0.06
    exact = simulate_torques(ur5e, PAYLOAD_2KG, *states, NoiseModel("none"))
    np.testing.assert_array_equal(first.links, exact.links)
    np.testing.assert_array_equal(first.true, exact.true)
    # without a payload there is nothing to perturb
    empty = simulate_torques(ur5e, EMPTY, *states, NoiseModel("load", 0.5), rng=0)
    np.testing.assert_allclose(empty.measured, empty.links, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_absolute_noise_per_joint(ur5e, states):
    level = np.array([0.1, 0.2, 0.3, 0.05, 0.02, 0.01])
    _, noise = _draws(ur5e, states, NoiseModel("absolute", level), 100)
    per_joint = noise.reshape(-1, 6).std(axis=0)
    np.testing.assert_allclose(per_joint, level, rtol=0.05)
    _, noise = _draws(ur5e, states, NoiseModel("absolute", 0.1), 50)
    np.testing.assert_allclose(noise.reshape(-1, 6).std(axis=0), 0.1, rtol=0.05)


def test_measurement_parts(ur5e, states, y_l):
    meas = simulate_torques(ur5e, PAYLOAD_2KG, *states, NoiseModel("paper", 0.01), rng=3)
    np.testing.assert_array_equal(meas.load, meas.measured - meas.links)
    np.testing.assert_allclose(
        (meas.true - meas.links).ravel(),
        y_l @ PAYLOAD_2KG.to_phi(),
        rtol=1e-9,
        atol=1e-9 * np.abs(meas.true).max(),
    )
    exact = simulate_torques(ur5e, PAYLOAD_2KG, *states, NoiseModel("none"), rng=3)
    np.testing.assert_array_equal(exact.measured, exact.true)
    assert exact.measured is not exact.true
    assert meas.measured.shape == meas.true.shape == meas.links.shape == (100, 6)


def test_noise_is_seeded(ur5e, states):
    noise = NoiseModel("paper", 0.01)
    a = simulate_torques(ur5e, PAYLOAD_2KG, *states, noise, rng=11).measured
    b = simulate_torques(ur5e, PAYLOAD_2KG, *states, noise, rng=11).measured
    c = simulate_torques(ur5e, PAYLOAD_2KG, *states, noise, rng=12).measured
    d = simulate_torques(ur5e, PAYLOAD_2KG, *states, noise, rng=np.random.default_rng(11)).measured
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, d)
    assert not np.allclose(a, c)
    gen = np.random.default_rng(5)  # a Generator is consumed: successive draws differ
    e = simulate_torques(ur5e, PAYLOAD_2KG, *states, noise, rng=gen).measured
    f = simulate_torques(ur5e, PAYLOAD_2KG, *states, noise, rng=gen).measured
    assert not np.allclose(e, f)


def test_noise_model_validation():
    with pytest.raises(InvalidValueError, match="unknown noise model"):
        NoiseModel("gaussian", 0.01)
    with pytest.raises(InvalidValueError, match=">= 0"):
        NoiseModel("paper", -0.01)
    with pytest.raises(InvalidValueError, match=">= 0"):
        NoiseModel("absolute", np.array([0.1, -0.1]))
    assert NoiseModel() == NoiseModel("paper", 0.01)  # the paper's default


# -- tool frame -------------------------------------------------------------------------------


def test_tool_frame_round_trip(ur5e, states, y_l):
    tau = load_torque(ur5e, PAYLOAD_2KG, states, NoiseModel("none"), None)
    est = estimate_payload(y_l, tau, "lmi")
    rot = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    trans = np.array([0.02, -0.01, 0.1])
    tool = est.in_tool_frame(rot, trans)
    np.testing.assert_allclose(tool.com, rot.T @ (est.payload.com - trans), atol=1e-12)
    back = tool.transformed(rot, trans)
    assert back.mass == pytest.approx(est.payload.mass, rel=1e-12)
    np.testing.assert_allclose(back.com, est.payload.com, atol=1e-12)
    np.testing.assert_allclose(back.inertia_com, est.payload.inertia_com, atol=1e-12)
    np.testing.assert_allclose(back.to_phi(), est.phi, rtol=1e-9, atol=1e-12)
    # the inertia about the COM keeps its principal moments
    np.testing.assert_allclose(
        np.linalg.eigvalsh(tool.inertia_com),
        np.linalg.eigvalsh(est.payload.inertia_com),
        atol=1e-12,
    )


def test_tool_frame_needs_positive_mass(ur5e, states, y_l):
    tau = -load_torque(ur5e, PAYLOAD_2KG, states, NoiseModel("none"), None)  # mass -2 kg
    est = estimate_payload(y_l, tau, "ols")
    assert est.phi[9] < 0 and est.payload is None and not est.consistent
    with pytest.raises(EstimationError, match="positive mass"):
        est.in_tool_frame(np.eye(3), np.zeros(3))


# -- logs -------------------------------------------------------------------------------------


def test_log_round_trip_with_derivatives(tmp_path, optimal, ur5e):
    t, q, dq, ddq = optimal.resample(100.0)
    tau = simulate_torques(ur5e, PAYLOAD_2KG, q, dq, ddq, NoiseModel("paper", 0.01), rng=0).measured
    path = write_log(tmp_path / "run.csv", t, q, tau, dq, ddq)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:2] == ["t", "q1"] and header[7] == "dq1" and header[13] == "ddq1"
    assert header[-1] == "tau6" and len(header) == 1 + 4 * 6
    log = read_log(path, n_joints=6)
    assert not log.differentiated and log.n_joints == 6 and log.path == path
    for got, ref in ((log.t, t), (log.q, q), (log.dq, dq), (log.ddq, ddq), (log.tau, tau)):
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12)


def test_log_differentiated_spectrally_over_whole_periods(tmp_path, optimal):
    """No dq/ddq columns, one whole period at 500 Hz: exact in the frequency domain."""
    t, q, dq, ddq = (x[:-1] for x in optimal.resample(500.0))  # t_N is t_0 again: drop it
    path = write_log(tmp_path / "run.csv", t, q, np.zeros_like(q))
    assert len(path.read_text().splitlines()[0].split(",")) == 1 + 2 * 6
    log = read_log(path)
    assert log.differentiated and log.n_joints == 6 and log.info["differentiated"] == "spectral"
    np.testing.assert_allclose(log.q, q, atol=1e-9)
    assert np.abs(log.dq - dq).max() < 1e-6 * np.abs(dq).max()
    assert np.abs(log.ddq - ddq).max() < 1e-6 * np.abs(ddq).max()


def test_a_round_trip_log_is_differentiated_a_half_at_a_time(tmp_path, optimal):
    """Positions only of a round trip (the motion, then the same backwards): periodic as a
    whole but not band-limited (its third derivative jumps where the halves meet), each half
    is, and is differentiated alone: exact again. Three whole periods one way split too."""
    t, q, dq, ddq = (x[:-1] for x in optimal.resample(500.0, round_trip=True))
    log = read_log(write_log(tmp_path / "trip.csv", t, q, np.zeros_like(q)))
    assert log.info["differentiated"] == "spectral"
    assert np.abs(log.dq - dq).max() < 1e-6 * np.abs(dq).max()
    assert np.abs(log.ddq - ddq).max() < 1e-6 * np.abs(ddq).max()
    assert whole_periods(q) == 2
    three = np.arange(3 * 2000) / 500.0
    assert whole_periods(optimal.at(three)[0]) == 3 and whole_periods(q[:2000]) == 1


def test_log_differentiated_with_a_zero_phase_low_pass(tmp_path, optimal):
    """A log that is not whole periods (0.3 of one), with 1e-5 rad of encoder noise: a
    Butterworth filtfilt and central differences, its ends (the filter's edges) left out. (A
    log this short has a coarse spectrum and a high band edge: ddq's error is the noise let
    through at twice that edge.)"""
    t, q, dq, ddq = optimal.resample(500.0)
    part = slice(0, int(0.3 * len(t)))
    noisy = q[part] + 1e-5 * np.random.default_rng(0).standard_normal(q[part].shape)
    log = read_log(write_log(tmp_path / "part.csv", t[part], noisy, np.zeros_like(noisy)))
    assert log.info["differentiated"].startswith("butterworth (the first and last")
    kept = np.searchsorted(t, log.t)  # the rows left, at their own times
    np.testing.assert_array_equal(t[kept], log.t)
    assert 0 < kept[0] and kept[-1] < part.stop - 1 and len(kept) >= part.stop // 2
    err_dq = np.abs(log.dq - dq[kept]).max() / np.abs(dq).max()
    err_ddq = np.abs(log.ddq - ddq[kept]).max() / np.abs(ddq).max()
    print(f"low-pass differentiation relative error: dq {err_dq:.2e}, ddq {err_ddq:.2e}")
    assert err_dq < 2e-3
    assert err_ddq < 5e-2


def test_a_position_only_log_of_part_periods_is_not_blamed_on_the_model(tmp_path, ur5e, optimal):
    """4.5 periods of t, q, tau (no velocities): the filter's edges once bent ddq by 16 % and
    the model check then blamed the robot model; now ddq is within 0.1 % of the truth on every
    row kept, the check is quiet and the COM is within 0.15 mm (0.34 mm with the low-pass at
    the band edge itself, 0.04 mm from the same rows with their velocities)."""
    full = simulate_log(ur5e, optimal, PAYLOAD_2KG, tmp_path / "five.csv", 500.0, periods=5,
                        noise=NoiseModel("paper", 0.01), rng=4)  # fmt: skip
    run = read_log(full)
    rows = slice(0, int(0.9 * len(run.t)))
    part = write_log(tmp_path / "part.csv", run.t[rows], run.q[rows], run.tau[rows], info=run.info)
    result = estimate_from_logs(ur5e, part)
    kept = np.searchsorted(run.t, result.log.t)
    assert np.abs(result.log.ddq - run.ddq[kept]).max() < 1e-3 * np.abs(run.ddq).max()
    assert not result.warnings, result.warnings
    assert payload_error(result.estimate.phi, PAYLOAD_2KG.to_phi()).com_mm < 0.15


def test_a_position_only_log_pairs_with_a_baseline_logged_with_velocities(tmp_path, ur5e, optimal):
    """The position-only log loses its low-pass's edges, the baseline keeps every row: the
    two are paired on the time stamps they share, not refused for differing ones."""
    runs = {}
    for name, payload in (("run", PAYLOAD_2KG), ("empty", EMPTY)):
        path = simulate_log(ur5e, optimal, payload, tmp_path / f"{name}.csv", 500.0, periods=5,
                            noise=NoiseModel("paper", 0.01), rng=7)  # fmt: skip
        runs[name] = read_log(path)
    rows = slice(0, int(0.9 * len(runs["run"].t)))
    run, empty = runs["run"], runs["empty"]
    part = write_log(tmp_path / "q.csv", run.t[rows], run.q[rows], run.tau[rows], info=run.info)
    base = write_log(tmp_path / "b.csv", empty.t[rows], empty.q[rows], empty.tau[rows],
                     empty.dq[rows], empty.ddq[rows], info=empty.info)  # fmt: skip
    result = estimate_from_logs(ur5e, part, base)
    assert len(result.log.t) < rows.stop and result.log.t[0] > 0  # the common rows
    error = payload_error(result.estimate.phi, PAYLOAD_2KG.to_phi())
    assert error.mass_pct < 0.5 and error.com_mm < 1.0


def _write_csv(path: Path, header: list[str], rows) -> Path:
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def _header(n: int, derivatives: bool = False, drop: str | None = None) -> list[str]:
    cols = ["t", *(f"q{i}" for i in range(1, n + 1))]
    if derivatives:
        cols += [*(f"dq{i}" for i in range(1, n + 1)), *(f"ddq{i}" for i in range(1, n + 1))]
    cols += [f"tau{i}" for i in range(1, n + 1)]
    return [c for c in cols if drop is None or not c.startswith(drop)]


def _rows(header: list[str], n_rows: int = 50, dt: float = 0.01) -> np.ndarray:
    data = np.random.default_rng(0).normal(size=(n_rows, len(header)))
    if "t" in header:
        data[:, header.index("t")] = np.arange(n_rows) * dt
    return data


def _bad_log(tmp_path: Path, case: str) -> tuple[Path, dict]:
    """(path, read_log kwargs) of a log that is wrong in the way ``case`` names."""
    path = tmp_path / f"{case}.csv"
    kwargs: dict = {}
    if case == "missing_file":
        return tmp_path / "nope.csv", kwargs
    if case == "no_t":
        header = ["time", *_header(6)[1:]]
        _write_csv(path, header, _rows(header))
    elif case == "no_tau":
        header = _header(6, drop="tau")
        _write_csv(path, header, _rows(header))
    elif case == "nan_row":
        header = _header(6)
        rows = _rows(header)
        rows[7, 3] = np.nan
        _write_csv(path, header, rows)
    elif case == "non_monotonic":
        header = _header(6)
        rows = _rows(header)
        rows[[10, 11], 0] = rows[[11, 10], 0]
        _write_csv(path, header, rows)
    elif case == "uneven":
        header = _header(6)
        rows = _rows(header)
        rows[25:, 0] += 0.005
        _write_csv(path, header, rows)
    elif case == "joint_count":
        header = _header(5)
        _write_csv(path, header, _rows(header))
        kwargs["n_joints"] = 6
    elif case == "too_few":
        header = _header(6)
        _write_csv(path, header, _rows(header, n_rows=5))
    elif case == "dq_without_ddq":
        header = [c for c in _header(6, derivatives=True) if not c.startswith("ddq")]
        _write_csv(path, header, _rows(header))
    elif case == "empty":
        path.write_text("")
    elif case == "non_numeric":
        header = _header(6)
        _write_csv(path, header, _rows(header))
        text = path.read_text().splitlines()
        text[5] = text[5].replace(text[5].split(",")[2], "abc", 1)
        path.write_text("\n".join(text) + "\n")
    else:  # pragma: no cover
        raise AssertionError(case)
    return path, kwargs


LOG_ERRORS = {
    "missing_file": "not found",
    "no_t": "missing time column 't'",
    "no_tau": "tau1..taun",
    "nan_row": "NaN or inf in data row 8",
    "non_monotonic": "not strictly increasing",
    "uneven": "uneven sampling",
    "joint_count": "has 5 joints, the robot has 6",
    "too_few": "too few",
    "dq_without_ddq": "give both dq1..dq6 and ddq1..ddq6",
    "empty": "empty",
    "non_numeric": "non-numeric",
}


@pytest.mark.parametrize("case", sorted(LOG_ERRORS))
def test_read_log_errors(tmp_path, case):
    path, kwargs = _bad_log(tmp_path, case)
    with pytest.raises(LogError, match=LOG_ERRORS[case]) as info:
        read_log(path, **kwargs)
    assert "\n" not in str(info.value)
    if case != "missing_file":
        assert path.name in str(info.value)


def test_a_log_without_motion_has_zero_derivatives(tmp_path):
    t = np.arange(50) * 0.01
    q = np.tile([0.1, -0.2, 0.3, 0.0, 0.5, 0.0], (50, 1))
    log = read_log(write_log(tmp_path / "still.csv", t, q, np.ones_like(q)))
    assert np.all(log.dq == 0) and np.all(log.ddq == 0) and np.all(log.q == q)


# -- CLI --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def run_100hz(optimal):
    """The optimal trajectory streamed at 100 Hz (401 samples)."""
    return optimal.resample(100.0)


def _simulated_log(path, model, payload, run, seed, noise=0.01, derivatives=True):
    t, q, dq, ddq = run
    tau = simulate_torques(
        model, payload, q, dq, ddq, NoiseModel("paper", noise), rng=seed
    ).measured
    return write_log(path, t, q, tau, dq if derivatives else None, ddq if derivatives else None)


def _robot_unless_given(argv: list[str]) -> list[str]:
    return [] if "--robot" in argv else ["--robot", "ur5e"]


def _estimate_json(capsys, argv) -> dict:
    code = main(["estimate", *argv, *_robot_unless_given(argv), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def _estimate_error(capsys, argv, code=2) -> str:
    got = main(["estimate", *argv, *_robot_unless_given(argv)])
    out, err = capsys.readouterr()
    assert got == code
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("excite estimate: error: ")
    return lines[0]


def test_cli_estimate_with_link_model(tmp_path, capsys, ur5e, run_100hz):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=1)
    out = _estimate_json(capsys, ["--log", str(log), "--robot", "ur5e"])
    assert set(out) == {"payload", "uncertainty", "info"}
    mass, com = out["payload"]["mass"], np.array(out["payload"]["com"])
    spread = out["uncertainty"]
    assert spread["mass"]["low"] < 2.0 < spread["mass"]["high"]
    assert spread["mass"]["identified"] and spread["com"]["identified"]
    assert out["info"]["noise"]["fitted"] and out["info"]["not_identified"] == []
    assert abs(mass - 2.0) <= 0.03 * 2.0
    assert np.linalg.norm(com - PAYLOAD_2KG.com) <= 0.005
    assert np.array(out["payload"]["inertia_com"]).shape == (3, 3)
    info = out["info"]
    assert info["method"] == "lmi" and info["rank"] == 10 and info["consistent"]
    assert info["samples"] == 401 and not info["differentiated"]
    assert "link model" in info["torque_source"]


def test_cli_estimate_with_baseline(tmp_path, capsys, ur5e, run_100hz):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=2)
    base = _simulated_log(tmp_path / "empty.csv", ur5e, EMPTY, run_100hz, seed=3)
    out = _estimate_json(capsys, ["--log", str(log), "--baseline", str(base)])
    assert abs(out["payload"]["mass"] - 2.0) <= 0.03 * 2.0
    assert "baseline" in out["info"]["torque_source"]
    for method in ("ols", "wls", "sdp"):
        out = _estimate_json(
            capsys, ["--log", str(log), "--baseline", str(base), "--method", method]
        )
        assert abs(out["payload"]["mass"] - 2.0) <= 0.03 * 2.0, method
        assert out["info"]["method"] == method


def test_cli_estimate_differentiates_positions(tmp_path, capsys, ur5e, optimal):
    run = optimal.resample(500.0)
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run, seed=4, derivatives=False)
    out = _estimate_json(capsys, ["--log", str(log)])
    assert out["info"]["differentiated"]
    assert abs(out["payload"]["mass"] - 2.0) <= 0.03 * 2.0


def test_cli_estimate_tool_frame(tmp_path, capsys, ur5e, run_100hz):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=5)
    frame = [0.0, 0.0, 0.05, 0.0, 0.0, np.pi / 2]
    out = _estimate_json(capsys, ["--log", str(log), "--tool-frame", ",".join(map(str, frame))])
    assert set(out) == {"payload", "tool", "uncertainty", "info"}
    rot = Rotation.from_euler("xyz", frame[3:]).as_matrix()
    payload_com = np.array(out["payload"]["com"])
    np.testing.assert_allclose(out["tool"]["com"], rot.T @ (payload_com - frame[:3]), atol=1e-9)
    assert out["tool"]["mass"] == pytest.approx(out["payload"]["mass"])
    # and the table output: one row per frame with the JSON's mass and COM
    argv = ["estimate", "--log", str(log), "--robot", "ur5e"]
    assert main([*argv, "--tool-frame", ",".join(map(str, frame))]) == 0
    text, _ = capsys.readouterr()
    assert "payload estimate (lmi, rank 10" in text
    number = r"([-+]?\d+\.\d+)"
    for name in ("payload", "tool"):
        row = re.search(rf"{name}\W+{number}\W+\[\s*{number}\s+{number}\s+{number}\s*\]", text)
        assert row, (name, text)
        assert float(row.group(1)) == pytest.approx(out[name]["mass"], abs=5e-5)
        np.testing.assert_allclose(
            [float(g) for g in row.groups()[1:]], out[name]["com"], atol=5e-5
        )


@pytest.mark.parametrize("case", ["missing_file", "nan_row", "joint_count", "uneven", "no_tau"])
def test_cli_estimate_bad_logs_exit_2(tmp_path, capsys, case):
    path, _ = _bad_log(tmp_path, case)
    line = _estimate_error(capsys, ["--log", str(path), "--robot", "ur5e"])
    assert LOG_ERRORS[case] in line


def test_cli_estimate_bad_baseline_and_tool_frame(tmp_path, capsys, ur5e, run_100hz, optimal):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=6)
    other = _simulated_log(tmp_path / "other.csv", ur5e, EMPTY, optimal.resample(50.0), seed=7)
    line = _estimate_error(capsys, ["--log", str(log), "--baseline", str(other)])
    assert "same time stamps" in line
    t, q, dq, ddq = run_100hz
    moved = write_log(tmp_path / "moved.csv", t, q + 0.1, np.zeros_like(q), dq, ddq)
    line = _estimate_error(capsys, ["--log", str(log), "--baseline", str(moved)])
    assert "another trajectory" in line
    line = _estimate_error(capsys, ["--log", str(log), "--tool-frame", "0,0,0.1"])
    assert "tool frame takes x,y,z,roll,pitch,yaw" in line


def _non_exciting_log(tmp_path, ur5e):
    t, q, dq, ddq = only_last_joint_moves(400, 100.0)
    tau = simulate_torques(ur5e, PAYLOAD_2KG, q, dq, ddq, NoiseModel("paper", 0.01), rng=0).measured
    return write_log(tmp_path / "j6.csv", t, q, tau, dq, ddq)


@pytest.mark.parametrize("method", ["ols", "wls", "sdp"])
def test_cli_non_exciting_log_warns_about_rank(tmp_path, capsys, ur5e, method):
    log = _non_exciting_log(tmp_path, ur5e)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code = main(
            ["estimate", "--log", str(log), "--robot", "ur5e", "--method", method, "--json"]
        )
    out, err = capsys.readouterr()
    assert code == 0
    assert "Traceback" not in err
    assert any("warning" in line and "rank 7 < 10" in line for line in err.splitlines()), err
    assert json.loads(out)["info"]["rank"] == 7


def test_cli_non_exciting_log_default_method_warns(tmp_path, capsys, ur5e):
    log = _non_exciting_log(tmp_path, ur5e)
    assert main(["estimate", "--log", str(log), "--robot", "ur5e"]) == 0  # lmi still estimates
    _, err = capsys.readouterr()
    warnings_shown = [line for line in err.splitlines() if "warning" in line]
    assert any("rank 7 < 10" in line for line in warnings_shown), err
    assert "Traceback" not in err


# -- estimate_from_logs: what `excite estimate` runs ------------------------------------------


def test_estimate_from_a_log_with_the_link_model(tmp_path, ur5e, run_100hz):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=1)
    result = estimate_from_logs(ur5e, log)
    est = result.estimate
    assert isinstance(result, LogEstimate) and result.source == "link model of ur5e"
    assert est.method == "lmi" and est.rank == 10 and est.consistent
    assert abs(est.payload.mass - 2.0) <= 0.03 * 2.0
    assert np.linalg.norm(est.payload.com - PAYLOAD_2KG.com) <= 0.005
    # independently: tau_L = tau' - tau(links) from the log, then the estimator, unweighted
    # and with the rows weighted by a given noise model (1 % of |tau'|)
    run = read_log(log, 6)
    y = payload_regressor(ur5e, run.q, run.dq, run.ddq)
    tau_load = run.tau - inverse_dynamics(ur5e, run.q, run.dq, run.ddq)
    plain = estimate_from_logs(ur5e, log, noise="none").estimate
    np.testing.assert_allclose(
        plain.phi, estimate_payload(y, tau_load.ravel(), "lmi").phi, rtol=1e-6
    )
    given = estimate_from_logs(ur5e, log, noise="rel:0.01").estimate

    def weights(scale):  # 1 / sigma^2 of 1 % of the scale, with the documented floor
        sigma = 0.01 * scale
        return np.maximum(sigma, 1e-3 * sigma.mean(axis=0)).ravel() ** -2

    first = estimate_payload(y, tau_load.ravel(), "lmi", weights=weights(np.abs(run.tau)))
    fitted = np.abs(run.tau - tau_load + (y @ first.phi).reshape(run.tau.shape))
    expected = estimate_payload(y, tau_load.ravel(), "lmi", weights=weights(fitted))
    np.testing.assert_allclose(given.phi, expected.phi, rtol=1e-5)  # weights of the fitted tau
    # the fitted noise model is close to the true one, and its estimate better than unweighted
    assert np.allclose(result.noise.relative, 0.01, rtol=0.3)
    truth = PAYLOAD_2KG.to_phi()
    assert (
        payload_error(est.phi, truth).inertia_com_pct
        < payload_error(plain.phi, truth).inertia_com_pct
    )
    assert list(result.frames) == ["payload"] and result.frames["payload"] is est.payload
    assert result.warnings == ()
    # to_dict: plain JSON, the estimate's own values
    data = json.loads(dumps(result.to_dict()))
    assert set(data) == {"payload", "uncertainty", "info"}
    assert data["uncertainty"]["mass"]["std"] == est.uncertainty.mass.std.tolist()
    assert data["payload"]["mass"] == est.payload.mass
    assert data["payload"]["com"] == est.payload.com.tolist()
    assert data["payload"]["inertia_com"] == est.payload.inertia_com.tolist()
    info = data["info"]
    assert (info["method"], info["rank"], info["status"]) == ("lmi", 10, est.status)
    assert info["consistent"] is True and info["samples"] == 401 and not info["differentiated"]
    assert info["torque_source"] == "link model of ur5e" and info["warnings"] == []
    assert info["cond"] == est.cond and info["residual_rms"] == est.residual_rms


@pytest.mark.parametrize("method", ["ols", "sdp"])
def test_estimate_from_a_log_and_a_baseline(tmp_path, ur5e, run_100hz, method):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=2)
    base = _simulated_log(tmp_path / "empty.csv", ur5e, EMPTY, run_100hz, seed=3)
    result = estimate_from_logs(ur5e, log, baseline=base, method=method, noise="none")
    assert result.source == f"baseline log {base}" and result.estimate.method == method
    assert abs(result.estimate.payload.mass - 2.0) <= 0.03 * 2.0
    # the link model cancels: tau_L = tau'(log) - tau(baseline)
    run, empty = read_log(log, 6), read_log(base, 6)
    y = payload_regressor(ur5e, run.q, run.dq, run.ddq)
    expected = estimate_payload(y, (run.tau - empty.tau).ravel(), method)
    np.testing.assert_allclose(result.estimate.phi, expected.phi, rtol=1e-6, atol=1e-9)
    assert result.to_dict()["info"]["torque_source"] == f"baseline log {base}"


def test_estimate_from_logs_q_tolerance(tmp_path, ur5e, run_100hz):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=2)
    t, q, dq, ddq = run_100hz
    tau = simulate_torques(ur5e, EMPTY, q, dq, ddq, NoiseModel("none")).measured
    shifted = write_log(tmp_path / "shifted.csv", t, q + 0.005, tau, dq, ddq)  # 5 mrad off
    assert estimate_from_logs(ur5e, log, baseline=shifted).estimate.rank == 10  # 10 mrad default
    with pytest.raises(
        InvalidValueError, match=r"another trajectory \(max \|q - q_baseline\| = 0.005"
    ):
        estimate_from_logs(ur5e, log, baseline=shifted, q_tolerance=0.001)
    later = write_log(tmp_path / "later.csv", t + 0.5, q, tau, dq, ddq)  # 0.5 s later
    with pytest.raises(InvalidValueError, match="same time stamps"):
        estimate_from_logs(ur5e, log, baseline=later)


def test_estimate_from_logs_in_a_tool_frame(tmp_path, ur5e, run_100hz):
    log = _simulated_log(tmp_path / "run.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=5)
    frame = [0.01, -0.02, 0.05, 0.1, -0.2, np.pi / 2]
    result = estimate_from_logs(ur5e, log, tool_frame=frame)
    payload, tool = result.frames["payload"], result.frames["tool"]
    rot = Rotation.from_euler("xyz", frame[3:]).as_matrix()
    np.testing.assert_allclose(tool.com, rot.T @ (payload.com - frame[:3]), atol=1e-12)
    np.testing.assert_allclose(tool.inertia_com, rot.T @ payload.inertia_com @ rot, atol=1e-12)
    assert tool.mass == payload.mass
    data = result.to_dict()
    assert set(data) == {"payload", "tool", "uncertainty", "info"}
    assert data["tool"]["com"] == tool.com.tolist()
    for bad in ([0.0, 0.0, 0.1], [0.0, 0.0, 0.0, 0.0, 0.0, np.nan]):
        with pytest.raises(InvalidValueError, match="tool frame takes x,y,z,roll,pitch,yaw"):
            estimate_from_logs(ur5e, log, tool_frame=bad)


def test_estimate_from_a_non_exciting_log_records_the_rank_warning(tmp_path, ur5e):
    log = _non_exciting_log(tmp_path, ur5e)
    result = estimate_from_logs(ur5e, log, method="ols")
    assert result.estimate.rank == 7
    assert any("rank 7 < 10" in w for w in result.warnings), result.warnings
    assert result.to_dict()["info"]["warnings"] == list(result.warnings)


def test_estimate_from_logs_errors(tmp_path, ur5e, run_100hz):
    with pytest.raises(LogError, match="not found"):
        estimate_from_logs(ur5e, tmp_path / "missing.csv")
    # a payload of negative mass (a log taken without it, the baseline with it): no estimate
    log = _simulated_log(tmp_path / "run.csv", ur5e, EMPTY, run_100hz, seed=6, noise=0.0)
    base = _simulated_log(tmp_path / "base.csv", ur5e, PAYLOAD_2KG, run_100hz, seed=7, noise=0.0)
    with pytest.raises(EstimationError, match="no positive mass"):
        estimate_from_logs(ur5e, log, baseline=base, method="ols")


# -- payload_error ----------------------------------------------------------------------------


def test_payload_error_against_a_hand_computed_case():
    true = InertialParameters(2.0, [0.1, 0.0, 0.0], np.diag([0.01, 0.02, 0.03]))
    hat = InertialParameters(2.1, [0.1, 0.003, 0.004], np.diag([0.011, 0.02, 0.03]))
    err = payload_error(hat.to_phi(), true.to_phi())
    assert err.mass_pct == pytest.approx(5.0, rel=1e-12)  # 0.1 kg of 2 kg
    assert err.com_mm == pytest.approx(5.0, rel=1e-9)  # the (3, 4) mm offset
    assert err.inertia_com_pct == pytest.approx(100 * 0.001 / np.sqrt(0.0014), rel=1e-9)
    # the paper's metric, from phi written out by hand (eq. 2, Steiner about the origin)
    phi_true = np.array([0.01, 0.0, 0.0, 0.02 + 2.0 * 0.01, 0.0, 0.03 + 2.0 * 0.01, 0.2, 0, 0, 2.0])
    c = np.array([0.1, 0.003, 0.004])
    i_hat = np.diag([0.011, 0.02, 0.03]) + 2.1 * (c @ c * np.eye(3) - np.outer(c, c))
    phi_hat = np.array([*i_hat[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]], *(2.1 * c), 2.1])
    np.testing.assert_allclose(true.to_phi(), phi_true, atol=1e-15)
    np.testing.assert_allclose(hat.to_phi(), phi_hat, atol=1e-15)
    expected = np.linalg.norm(phi_hat - phi_true) / np.linalg.norm(phi_true)
    assert err.paper == pytest.approx(expected, rel=1e-12)
    assert err.to_dict() == {
        "paper": err.paper,
        "mass_pct": err.mass_pct,
        "com_mm": err.com_mm,
        "inertia_com_pct": err.inertia_com_pct,
    }
    exact = payload_error(true.to_phi(), true.to_phi())
    assert exact.to_dict() == {"paper": 0.0, "mass_pct": 0.0, "com_mm": 0.0, "inertia_com_pct": 0.0}


def test_payload_error_without_a_positive_mass_and_bad_shapes():
    true = PAYLOAD_2KG.to_phi()
    negative = -true
    err = payload_error(negative, true)
    assert err.paper == pytest.approx(2.0)  # ||-phi - phi|| / ||phi||
    assert err.mass_pct == pytest.approx(200.0)  # -2 kg against 2 kg
    assert np.isinf(err.com_mm) and np.isinf(err.inertia_com_pct)  # no COM to compare
    assert payload_error(np.zeros(10), true).mass_pct == pytest.approx(100.0)
    with pytest.raises(ShapeError, match=r"phi_hat must have shape \(10,\)"):
        payload_error(true[:9], true)
    with pytest.raises(InvalidValueError, match="phi_true contains NaN"):
        payload_error(true, np.full(10, np.nan))


def test_compressed_columns_equal_scipy_sparse_csc(rng):
    """The SDP's matrices reach Clarabel in the layout scipy.sparse.csc_matrix gives."""
    from scipy import sparse

    for shape in ((10, 10), (7, 12), (1, 3)):
        dense = rng.normal(size=shape) * (rng.random(shape) < 0.4)
        ours, theirs = CompressedColumns(dense), sparse.csc_matrix(dense)
        theirs.sort_indices()
        assert ours.shape == theirs.shape and ours.nnz == theirs.nnz
        np.testing.assert_array_equal(ours.indptr, theirs.indptr)
        np.testing.assert_array_equal(ours.indices, theirs.indices)
        np.testing.assert_array_equal(ours.data, theirs.data)


def test_an_lmi_estimate_imports_no_scipy_sparse():
    """A fresh `excite estimate` pays for what it imports: scipy.sparse alone took ~0.5 s."""
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from excite.estimation import estimate_payload\n"
        "rng = np.random.default_rng(0)\n"
        "y = rng.normal(size=(60, 10))\n"
        "phi = np.array([1e-3, 0, 0, 1e-3, 0, 1e-3, 0, 0, 0, 1.0])\n"
        "est = estimate_payload(y, y @ phi + rng.normal(size=60), method='lmi')\n"
        "assert est.status in ('ok', 'optimal_inaccurate'), est.status\n"
        "print('clarabel' in sys.modules, 'scipy.sparse' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True False"  # the SDP was solved, without scipy.sparse


def test_the_band_edges_median_equals_numpys(rng):
    from excite.estimation.signals import _median

    for n in (1, 2, 3, 4, 11, 500, 501):
        values = rng.random(n)
        assert _median(values) == np.median(values)
