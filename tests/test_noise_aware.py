"""Noise-aware identification: the fitted heteroscedastic noise model (FGLS), the reduced least
squares, uncertainty and its calibration, friction, the model checks and streaming logs."""

from __future__ import annotations

import dataclasses
import json
import tracemalloc

import numpy as np
import pytest

import excite
from conftest import small_arm_urdf
from excite.dynamics import inverse_dynamics, payload_regressor
from excite.estimation import (
    Friction,
    NoiseModel,
    estimate_from_logs,
    estimate_payload,
    payload_error,
    read_log,
    simulate_log,
    simulate_torques,
    write_log,
)
from excite.estimation.checks import STRUCTURE_LIMIT, residual_structure
from excite.estimation.estimators import LeastSquares, solve
from excite.estimation.noise import (
    FIT_ITERATIONS,
    FIT_TOLERANCE,
    ArrayRows,
    TorqueNoise,
    estimate_noise_aware,
    weighted_system,
)
from excite.exceptions import InvalidValueError
from excite.rigid_body import InertialParameters, consistency_violations
from excite.trajectory import Amplitudes, FourierTrajectory, TrajectorySpec

BOX = InertialParameters.box(2.0, [0.10, 0.08, 0.12], com=[0.01, -0.02, 0.06])
NONE = InertialParameters.point_mass(0.0, [0.0, 0.0, 0.0])  # a run without payload


@pytest.fixture(scope="module")
def trajectory(ur5e):
    """A design with the safety defaults but no floor: this one's wrist sweeps below the mounting
    plane, and estimation, not clearance, is tested here."""
    limits = excite.Limits(collisions=False)
    return excite.design(
        ur5e, np.array([0.2, -0.3, 0.4, 0.1, -0.2, 0.3]), limits=limits, starts=2, rng=0
    ).trajectory


def _rows(ur5e, trajectory, rate, rng, payload=BOX):
    t = np.arange(round(trajectory.spec.duration * rate)) / rate
    q, dq, ddq = trajectory.at(t)
    m = simulate_torques(ur5e, payload, q, dq, ddq, NoiseModel("paper", 0.01), rng)
    return ArrayRows(payload_regressor(ur5e, q, dq, ddq), m.load, np.abs(m.measured))


# -- the noise model ---------------------------------------------------------------------------


def test_noise_model_text_forms():
    rel = TorqueNoise.parse("rel:0.01", 6)
    assert np.all(rel.relative == 0.01) and np.all(rel.absolute == 0) and not rel.fitted
    both = TorqueNoise.parse("rel:0.02+abs:0.1,0.2,0.3,0.4,0.5,0.6", 6)
    np.testing.assert_allclose(both.absolute, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    np.testing.assert_allclose(both.sigma(np.full((1, 6), 10.0)), [[0.3, 0.4, 0.5, 0.6, 0.7, 0.8]])
    for bad in ("rel", "rel:x", "abs:1,2", "gauss:0.1", "rel:-0.1", "abs:0", "rel:nan"):
        with pytest.raises(InvalidValueError, match="noise"):
            TorqueNoise.parse(bad, 6)
    # levels whose weights underflow (the estimators failed deep in numpy), a kind given twice
    # (it was summed silently), a joint left without noise (infinite weight)
    for bad, why in (
        ("rel:1e300", "rel levels above 10 are not a torque noise"),
        ("rel:0.01+abs:1e160", "abs levels above 100000 N m"),
        ("rel:0.01+rel:0.02", "at most once each"),
        ("abs:0,0,0,0,0,0.1", r"zero on joint\(s\) \[1, 2, 3, 4, 5\]"),
    ):
        with pytest.raises(InvalidValueError, match=why):
            TorqueNoise.parse(bad, 6)
    assert np.all(TorqueNoise.parse("rel:10+abs:1e5", 6).absolute == 1e5)  # the largest levels


def test_noise_model_fit_recovers_a_heteroscedastic_model():
    rng = np.random.default_rng(0)
    scale = rng.uniform(0, 50, (20000, 3))
    a, b = np.array([0.05, 0.2, 0.0]), np.array([0.01, 0.0, 0.02])
    residual = (a + b * scale) * rng.standard_normal(scale.shape)
    model = TorqueNoise.fit(residual, scale)
    model = TorqueNoise.fit(residual, scale, model)  # re-weighted by the first fit
    assert model.fitted
    np.testing.assert_allclose(model.relative, b, atol=0.0015)
    np.testing.assert_allclose(model.absolute[:2], a[:2], rtol=0.15)
    assert model.absolute[2] < 0.02  # a floor only


# -- the reduced problem -----------------------------------------------------------------------


def test_blockwise_reduction_is_the_least_squares_problem():
    rng = np.random.default_rng(1)
    a = rng.standard_normal((3001, 10)) * np.logspace(0, -5, 10)
    b = a @ rng.standard_normal(10) + rng.standard_normal(3001)
    blocks = [(a[i : i + 700], b[i : i + 700]) for i in range(0, 3001, 700)]
    system = LeastSquares.from_blocks(blocks)
    x = np.linalg.lstsq(a, b, rcond=None)[0]
    np.testing.assert_allclose(np.linalg.lstsq(system.r, system.z, rcond=None)[0], x, rtol=1e-9)
    np.testing.assert_allclose(system.rss, np.sum((a @ x - b) ** 2), rtol=1e-10)
    np.testing.assert_allclose(system.r.T @ system.r, a.T @ a, rtol=1e-9, atol=1e-9)
    assert system.rows == 3001


# -- FGLS accuracy ------------------------------------------------------------------------------


def test_fitted_noise_model_beats_unweighted_and_nears_the_true_model(ur5e, trajectory):
    """25 Hz, paper noise: median over draws of the inertia-about-COM error."""
    rng = np.random.default_rng(2)
    errors = {"plain": [], "fitted": [], "true": []}
    true_noise = TorqueNoise.parse("rel:0.01", 6)
    for _ in range(8):
        rows = _rows(ur5e, trajectory, 25.0, rng)
        plain = estimate_payload(rows.y, rows.tau.ravel(), "lmi")
        fitted, model = estimate_noise_aware(rows, "lmi")
        given, _ = estimate_noise_aware(rows, "lmi", true_noise)
        for key, est in (("plain", plain), ("fitted", fitted), ("true", given)):
            errors[key].append(payload_error(est.phi, BOX.to_phi()).inertia_com_pct)
        assert model.fitted and np.all(np.abs(model.relative - 0.01) < 0.004)
    med = {k: float(np.median(v)) for k, v in errors.items()}
    print("inertia about the COM, median %:", med)
    assert med["fitted"] < 0.5 * med["plain"]
    assert med["fitted"] < 1.6 * med["true"]


def test_fgls_refits_until_the_noise_model_settles(ur5e, trajectory):
    """The default stops once a re-fit moves no joint's sigma by more than FIT_TOLERANCE: one
    more re-fit from there changes little, and the estimate is that of a long fixed loop."""
    rows = _rows(ur5e, trajectory, 25.0, np.random.default_rng(5))
    est, model = estimate_noise_aware(rows, "lmi")
    long, long_model = estimate_noise_aware(rows, "lmi", iterations=30)
    scale = np.abs(rows.scale).mean(axis=0)[None, :]
    np.testing.assert_allclose(model.sigma(scale), long_model.sigma(scale), rtol=3 * FIT_TOLERANCE)
    np.testing.assert_allclose(est.phi, long.phi, rtol=0.05, atol=1e-4)
    counts = []
    for limit in range(1, 12):
        _, m = estimate_noise_aware(rows, "lmi", iterations=limit)
        counts.append(m.sigma(scale).tobytes())
    assert model.sigma(scale).tobytes() == counts[-1]  # the default stopped before 11
    assert 2 <= counts.index(counts[-1]) + 1 < FIT_ITERATIONS  # the re-fits it made


@pytest.mark.slow
def test_intervals_cover_the_truth(ur5e, trajectory):
    """95 % intervals of mass and COM (each component) cover the truth about 95 % of the time."""
    rng = np.random.default_rng(3)
    hits = []
    for _ in range(60):
        est, _ = estimate_noise_aware(_rows(ur5e, trajectory, 25.0, rng), "lmi")
        u = est.uncertainty
        inside = [u.mass.low <= BOX.mass <= u.mass.high]
        inside += list((u.com.low <= BOX.com) & (BOX.com <= u.com.high))
        hits.append(inside)
    rate = np.mean(hits, axis=0)
    print("coverage (mass, com x, y, z):", rate)
    assert np.all(rate >= 0.85) and np.mean(rate) >= 0.9


@pytest.mark.slow
def test_unweighted_intervals_hold_under_noise_that_differs_by_joint(ur5e, trajectory):
    """Unweighted least squares (``--noise none``, ``estimate_payload`` without weights) under
    the paper's noise (1 % of each joint's torque): the heteroscedasticity-consistent intervals
    hold the truth about 95 % of the time; chi2 (R^T R)^-1, which assumes one noise level for
    every row, held the mass 71 % of the time."""
    rng = np.random.default_rng(8)
    hits, classic = [], []
    for _ in range(150):
        rows = _rows(ur5e, trajectory, 25.0, rng)
        for est in (
            estimate_noise_aware(rows, "ols", weighted=False)[0],
            estimate_payload(rows.y, rows.tau.ravel(), "ols"),
        ):
            u = est.uncertainty
            hits.append(
                [
                    u.mass.low <= BOX.mass <= u.mass.high,
                    *((u.com.low <= BOX.com) & (BOX.com <= u.com.high)),
                ]
            )
        system = LeastSquares.from_blocks([(rows.y, rows.tau.ravel())])
        naive = solve(system, "ols")
        spread = 1.96 * np.sqrt(naive.covariance[9, 9])
        classic.append(abs(naive.phi[9] - BOX.mass) <= spread)
    rate = np.mean(hits, axis=0)
    print("coverage (mass, com x, y, z):", rate, "classic mass:", np.mean(classic))
    assert np.all((rate >= 0.9) & (rate <= 0.99)), rate
    assert np.mean(classic) < 0.85  # what it replaced


def test_a_bootstrap_replaces_the_covariance_when_the_constraint_binds(ur5e, trajectory):
    """A point mass (pseudo-inertia on its boundary) under heavy noise: the unconstrained
    optimum is infeasible, and bootstrap=N gives the covariance of N constrained resamples."""
    point = InertialParameters.point_mass(1.0, [0.0, 0.0, 0.05])
    rng = np.random.default_rng(4)
    rows = _rows(ur5e, trajectory, 25.0, rng, payload=point)
    system = weighted_system(rows, TorqueNoise.parse("rel:0.01", 6))
    free = np.linalg.lstsq(system.r, system.z, rcond=None)[0]
    assert consistency_violations(free)  # the free optimum is not physical: the LMI binds
    analytic = solve(system, "lmi")
    boot = solve(system, "lmi", bootstrap=40)
    assert (analytic.uncertainty.method, boot.uncertainty.method) == ("covariance", "bootstrap")
    np.testing.assert_allclose(boot.phi, analytic.phi)
    assert boot.covariance.shape == (10, 10)
    # a projection onto the constraints never spreads the estimate more than the unconstrained
    # one, in the information metric R^T R (so the covariance intervals are conservative)
    spread = lambda cov: np.trace(system.r @ cov @ system.r.T)  # noqa: E731
    assert spread(boot.covariance) <= 1.1 * spread(analytic.covariance)


# -- from logs: rates, differentiation, friction, model checks ---------------------------------


def _log(tmp_path, ur5e, trajectory, name, rate, seed, **kwargs):
    return simulate_log(ur5e, trajectory, BOX, tmp_path / name, rate, rng=seed, **kwargs)


def test_a_500hz_log_identifies_the_inertia(tmp_path, ur5e, trajectory):
    full = estimate_from_logs(ur5e, _log(tmp_path, ur5e, trajectory, "a.csv", 500.0, 5))
    err = payload_error(full.estimate.phi, BOX.to_phi())
    assert err.inertia_com_pct < 3.0 and err.com_mm < 0.1 and full.warnings == ()
    run = read_log(tmp_path / "a.csv")
    only_q = write_log(tmp_path / "q.csv", run.t, run.q, run.tau, info=run.info)
    est = estimate_from_logs(ur5e, only_q)
    assert est.log.info["differentiated"] == "spectral"
    assert (
        payload_error(est.estimate.phi, BOX.to_phi()).inertia_com_pct < 2 * err.inertia_com_pct + 1
    )


@pytest.mark.slow
def test_friction_is_estimated_with_the_payload(tmp_path, ur5e, trajectory):
    friction = Friction(viscous=np.linspace(2.0, 0.5, 6), coulomb=np.linspace(3.0, 1.0, 6))
    clean = estimate_from_logs(ur5e, _log(tmp_path, ur5e, trajectory, "c.csv", 500.0, 6))
    log = _log(tmp_path, ur5e, trajectory, "f.csv", 500.0, 6, friction=friction)
    ignored = estimate_from_logs(ur5e, log)
    assert any("do not fit the model" in w for w in ignored.warnings), ignored.warnings
    modelled = estimate_from_logs(ur5e, log, friction="viscous+coulomb")
    assert not any("do not fit" in w for w in modelled.warnings), modelled.warnings
    np.testing.assert_allclose(modelled.friction["viscous"], friction.viscous, rtol=0.05)
    np.testing.assert_allclose(modelled.friction["coulomb"], friction.coulomb, rtol=0.05)
    base, with_f = (payload_error(e.estimate.phi, BOX.to_phi()) for e in (clean, modelled))
    # one draw; 12 more unknowns cost some accuracy (their ratio to the clean log's errors is
    # measured over many draws in bench_identification.py)
    assert with_f.mass_pct <= 0.1 and with_f.com_mm <= 0.05
    # the noise model scales with the rigid bodies' torque, not the friction's: the wrist's
    # samples keep their weight (with |tau'| as the scale the inertia error was 9x the clean one)
    assert with_f.inertia_com_pct <= 2 * base.inertia_com_pct + 0.05
    with pytest.raises(InvalidValueError, match="cancels"):
        estimate_from_logs(ur5e, log, baseline=log, friction="viscous+coulomb")


def test_a_round_trip_leaves_friction_none_of_the_payloads_information(ur5e, trajectory):
    """The motion backwards passes the same states with the velocities negated: Y_L (even in dq)
    repeats while the friction columns (odd in dq) change sign, so over a round trip they are
    orthogonal to Y_L under any weights even in time, e.g. the noise model's 1 / (b |tau'|)."""
    t = np.arange(2 * round(trajectory.spec.duration * 500.0)) / 500.0
    q, dq, ddq = trajectory.round_trip_at(t)
    y = payload_regressor(ur5e, q, dq, ddq).reshape(len(t), 6, 10)
    tau = simulate_torques(ur5e, BOX, q, dq, ddq, NoiseModel("none")).measured
    w = 1.0 / (0.01 * np.abs(tau) + 1e-6)  # (T, n)
    for terms in (dq, np.tanh(dq / 0.01)):
        cross = np.einsum("tj,tjc->jc", w**2 * terms, y)  # (n, 10): A_j^T W^2 Y_j
        size = np.sqrt(np.einsum("tj,tj->j", w**2 * terms, terms))[:, None] * np.sqrt(
            np.einsum("tj,tjc,tjc->jc", w**2, y, y)
        )
        assert np.max(np.abs(cross) / size.max(axis=1, keepdims=True)) < 1e-9


def test_friction_estimated_from_a_round_trip_costs_the_payload_nothing(tmp_path, ur5e, trajectory):
    """The same noise draws, a round-trip log with friction estimated with --friction against
    the clean round trip estimated without: the same payload to a small part of its spread."""
    friction = Friction(viscous=np.linspace(2.0, 0.5, 6), coulomb=np.linspace(3.0, 1.0, 6))
    logs = [
        _log(tmp_path, ur5e, trajectory, name, 500.0, 8, round_trip=True, friction=f)
        for name, f in (("clean.csv", None), ("rough.csv", friction))
    ]
    assert len(read_log(logs[0]).t) == 2 * round(trajectory.spec.duration * 500.0)
    clean = estimate_from_logs(ur5e, logs[0])
    modelled = estimate_from_logs(ur5e, logs[1], friction="viscous+coulomb")
    np.testing.assert_allclose(modelled.friction["viscous"], friction.viscous, rtol=0.05)
    spread = np.sqrt(np.diag(clean.estimate.covariance))
    assert np.max(np.abs(modelled.estimate.phi - clean.estimate.phi) / spread) < 0.2
    one_way = _log(tmp_path, ur5e, trajectory, "one.csv", 500.0, 8, periods=2, friction=friction)
    forward = estimate_from_logs(ur5e, one_way, friction="viscous+coulomb")  # as many rows
    wide, narrow = (np.sqrt(np.diag(r.estimate.covariance))[:10] for r in (forward, modelled))
    assert np.median(wide / narrow) > 1.2  # one way, the friction takes information


def test_a_wrong_link_model_is_reported(tmp_path, ur5e, trajectory):
    """Link masses 5 % off the robot that made the log: flagged, not a confident number."""
    run = read_log(_log(tmp_path, ur5e, trajectory, "r.csv", 125.0, 7))
    log = write_log(tmp_path / "anon.csv", run.t, run.q, run.tau, run.dq, run.ddq)  # no robot
    heavier = dataclasses.replace(ur5e, link_phi=ur5e.link_phi * 1.05)
    result = estimate_from_logs(heavier, log)
    assert any("do not fit the model" in w for w in result.warnings), result.warnings
    assert np.nanmax(result.structure) > STRUCTURE_LIMIT
    right = estimate_from_logs(ur5e, log)
    assert np.nanmax(right.structure) < STRUCTURE_LIMIT and right.warnings == ()


def test_white_noise_has_no_structure():
    rng = np.random.default_rng(8)
    t = np.arange(2000) * 0.002
    q = np.sin(2 * np.pi * 0.25 * t)[:, None] * np.ones((1, 3))
    assert np.all(residual_structure(rng.standard_normal((2000, 3)), q, 0.002) < 0.5)
    smooth = np.sin(2 * np.pi * 0.5 * t)[:, None] + 0.3 * rng.standard_normal((2000, 3))
    assert np.all(residual_structure(smooth, q, 0.002) > STRUCTURE_LIMIT)


def test_a_weak_run_says_what_is_not_identified(tmp_path, ur5e, trajectory):
    """A tenth of the motion under 20x the noise: the mass is still known, the inertia not."""
    amps = trajectory.amplitudes
    weak = dataclasses.replace(
        trajectory, amplitudes=dataclasses.replace(amps, A=0.1 * amps.A, B=0.1 * amps.B)
    )
    log = simulate_log(
        ur5e, weak, BOX, tmp_path / "w.csv", 25.0, noise=NoiseModel("paper", 0.2), rng=9
    )
    result = estimate_from_logs(ur5e, log)
    assert "inertia_com" in result.estimate.uncertainty.not_identified
    assert any("inertia about the centre of mass is not identified" in w for w in result.warnings)


# -- streaming ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_long_log_is_read_and_estimated_in_bounded_memory(tmp_path, ur5e, trajectory):
    """30 periods at 1 kHz (120k samples, ~40 MB of CSV): the peak of Python allocations while
    reading and estimating stays under 3x the file's size."""
    log = _log(tmp_path, ur5e, trajectory, "long.csv", 1000.0, 10, periods=30)
    size = log.stat().st_size
    tracemalloc.start()
    result = estimate_from_logs(ur5e, log)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(f"log {size / 1e6:.1f} MB, peak {peak / 1e6:.1f} MB ({peak / size:.2f}x)")
    assert peak < 3 * size
    assert payload_error(result.estimate.phi, BOX.to_phi()).mass_pct < 0.05


@pytest.mark.slow
def test_memory_grows_with_a_position_only_log_by_less_than_twice_its_size(
    tmp_path, ur5e, trajectory, monkeypatch
):
    """A log of t, q, tau only (q differentiated): between 8 and 24 periods at 1 kHz the peak of
    Python allocations grows by at most 1.8x the file's growth (the arrays kept: t, q, dq, ddq,
    tau, tau_L; one residual at a time; everything else a block or a column), so that a 200 MB
    log stays within 3x its size with the interpreter's own ~250 MB."""
    t = np.arange(round(24 * trajectory.spec.duration * 1000.0)) / 1000.0
    q, dq, ddq = trajectory.at(t)
    tau = simulate_torques(ur5e, BOX, q, dq, ddq, NoiseModel("paper", 0.01), 3).measured
    info = {"robot": ur5e.name, "robot_hash": ur5e.content_hash}
    monkeypatch.setattr("excite.estimation.from_logs.KEPT_BYTES", 0)  # as for a long log
    sizes, peaks = [], []
    for count in (len(t) // 3, len(t)):
        log = write_log(tmp_path / f"{count}.csv", t[:count], q[:count], tau[:count], info=info)
        tracemalloc.start()
        result = estimate_from_logs(ur5e, log)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        sizes.append(log.stat().st_size)
        assert result.log.differentiated
        assert payload_error(result.estimate.phi, BOX.to_phi()).mass_pct < 0.1
    growth = (peaks[1] - peaks[0]) / (sizes[1] - sizes[0])
    print(f"sizes {sizes}, peaks {peaks}: {growth:.2f}x the file's growth")
    assert growth < 1.8


def test_validation_on_another_run(tmp_path, ur5e, trajectory):
    log = _log(tmp_path, ur5e, trajectory, "v1.csv", 125.0, 11)
    same = _log(tmp_path, ur5e, trajectory, "v2.csv", 125.0, 12)
    other = simulate_log(
        ur5e,
        trajectory,
        InertialParameters.point_mass(3.0, [0, 0, 0.1]),
        tmp_path / "v3.csv",
        125.0,
        rng=13,
    )
    good = estimate_from_logs(ur5e, log, validate=same)
    assert good.validation["chi2"] < 1.5 and good.validation["explained"] > 0.99
    assert good.warnings == ()
    bad = estimate_from_logs(ur5e, log, validate=other)
    assert bad.validation["chi2"] > 10
    assert any("does not predict v3.csv" in w for w in bad.warnings)
    assert bad.to_dict()["validation"]["log"] == str(other)
    with pytest.raises(InvalidValueError, match="drop --baseline"):
        estimate_from_logs(ur5e, log, baseline=same, validate=same)
    empty = simulate_log(ur5e, trajectory, NONE, tmp_path / "v4.csv", 125.0, rng=14)
    worse = estimate_from_logs(ur5e, log, validate=empty)  # its tau_L: noise alone
    assert worse.validation["explained"] < 0 and worse.warnings


def test_cli_says_a_validation_explained_nothing(tmp_path, ur5e, trajectory, capsys):
    """A run without payload as the validation log printed '-95887.07 % of tau_L explained'."""
    from excite.cli import main

    log = _log(tmp_path, ur5e, trajectory, "e1.csv", 125.0, 16)
    empty = simulate_log(ur5e, trajectory, NONE, tmp_path / "e2.csv", 125.0, rng=17)
    assert main(["estimate", "--log", str(log), "--robot", "ur5e", "--validate", str(empty)]) == 0
    out, err = capsys.readouterr()
    out = " ".join(out.split())  # the console wraps its lines
    assert "none of tau_L explained (the residual is larger than tau_L)" in out
    assert "% of tau_L" not in out and "does not predict e2.csv" in err


def test_cli_noise_friction_and_validate(tmp_path, ur5e, trajectory, capsys):
    import json

    from excite.cli import main

    log = _log(tmp_path, ur5e, trajectory, "c1.csv", 125.0, 14)
    same = _log(tmp_path, ur5e, trajectory, "c2.csv", 125.0, 15)
    argv = ["estimate", "--log", str(log), "--robot", "ur5e"]
    assert main([*argv, "--noise", "rel:0.01", "--validate", str(same), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["info"]["noise"] == {"absolute": [0.0] * 6, "relative": [0.01] * 6, "fitted": False}
    assert out["validation"]["chi2"] < 1.5
    assert main([*argv, "--friction", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["friction"]) == {"viscous", "coulomb"} and len(out["friction"]["viscous"]) == 6
    assert main([*argv]) == 0  # the table, with the uncertainty and the noise model
    text = capsys.readouterr().out
    assert "95 % interval" in text and "noise model (fitted)" in text
    assert main([*argv, "--noise", "rel:-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "noise 'rel:-1'" in err[0]


def test_cli_round_trip_plan_simulate_and_estimate(tmp_path, capsys):
    """`plan --out --round-trip` writes the motion there and back; `simulate --round-trip` logs
    it with friction and `estimate --friction` identifies both; --round-trip alone is refused."""
    from excite.cli import main

    q0 = "0.1,-1.2,1.1,-1.3,-1.4,0.2"
    out = tmp_path / "trip.csv"
    assert main(["plan", "--q0", q0, "--out", str(out), "--round-trip", "--rate", "125"]) == 0
    rows = np.loadtxt(out, delimiter=",", skiprows=2)
    assert len(rows) == 2 * 500 + 1 and rows[-1, 0] == pytest.approx(8.0)
    np.testing.assert_allclose(rows[500:, 1:7][::-1], rows[:501, 1:7], atol=1e-12)
    assert main(["plan", "--q0", q0, "--round-trip"]) == 2
    assert "give --out FILE too" in capsys.readouterr().err
    log = tmp_path / "log.csv"
    argv = ["simulate", "--q0", q0, "--friction", "1.0,2.0", "--round-trip", "--out", str(log)]
    assert main(argv) == 0
    assert "1 period(s) there and back at 500 Hz" in capsys.readouterr().out
    assert main(["estimate", "--log", str(log), "--robot", "ur5e", "--friction", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(found["friction"]["viscous"], 1.0, rtol=0.1)
    np.testing.assert_allclose(found["friction"]["coulomb"], 2.0, rtol=0.1)
    assert main(["estimate", "--log", str(log), "--robot", "ur5e", "--friction"]) == 0
    table = " ".join(capsys.readouterr().out.split())  # the table showed no friction at all
    assert "friction, viscous (N m s/rad): [" in table and "friction, coulomb (N m): [" in table


def test_no_controller_payload_from_a_run_without_payload(tmp_path, ur5e, trajectory, capsys):
    """--format kuka printed an undefined COM and a negative inertia for a run without payload."""
    from excite.cli import main

    empty = simulate_log(ur5e, trajectory, NONE, tmp_path / "empty.csv", 125.0, rng=23)
    for fmt in ("ur", "franka", "kuka"):
        argv = ["estimate", "--log", str(empty), "--robot", "ur5e", "--format", fmt]
        assert main(argv) == 2
        out, err = capsys.readouterr()
        assert out == "" and "no payload detected in this log" in err and f"no {fmt} payload" in err


def test_the_noise_scale_leaves_out_the_estimated_friction(tmp_path, ur5e, trajectory):
    """With an estimate, sigma scales with the fitted rigid bodies' torque, tau' less the
    residual and the friction: at the true parameters, the noise-free |tau| of arm and payload
    (the measured torque would favour the samples whose noise lowers it)."""
    from excite.estimation.from_logs import LogRows

    friction = Friction(viscous=np.linspace(2.0, 0.5, 6), coulomb=np.linspace(3.0, 1.0, 6))
    log = read_log(_log(tmp_path, ur5e, trajectory, "s.csv", 125.0, 3, friction=friction))
    load = log.tau - inverse_dynamics(ur5e, log.q, log.dq, log.ddq)
    rows = LogRows(ur5e, log, load, "viscous+coulomb")
    x = np.concatenate([BOX.to_phi(), friction.viscous, friction.coulomb])
    every = slice(0, len(log.t))
    np.testing.assert_allclose(rows.torque_scale(every), np.abs(log.tau))
    rigid = np.abs(inverse_dynamics(ur5e.with_payload(BOX), log.q, log.dq, log.ddq))
    np.testing.assert_allclose(rows.torque_scale(every, x), rigid, rtol=1e-9, atol=1e-9)
    plain = LogRows(ur5e, log, load)  # no friction estimated: the same rigid torque
    np.testing.assert_allclose(plain.torque_scale(every, BOX.to_phi()), rigid, rtol=1e-9, atol=1e-9)


# -- logs that carry no payload signal -------------------------------------------------------


def test_a_baseline_that_is_its_own_log_is_refused(tmp_path, ur5e, trajectory):
    """The load torque would be zero everywhere and the estimate garbage marked identified:
    the same file, a byte copy, or the same torques rewritten are refused as such."""
    log = _log(tmp_path, ur5e, trajectory, "run.csv", 100.0, 1)
    copy = tmp_path / "copy.csv"
    copy.write_bytes(log.read_bytes())
    run = read_log(log)
    rewritten = write_log(tmp_path / "rewritten.csv", run.t, run.q, run.tau, info={"x": "1"})
    for baseline in (log, copy):
        with pytest.raises(InvalidValueError, match=r"is the log .* itself"):
            estimate_from_logs(ur5e, log, baseline=baseline)
    with pytest.raises(InvalidValueError, match="holds the same torques as the log"):
        estimate_from_logs(ur5e, log, baseline=rewritten)


def test_a_run_without_a_payload_says_none_is_detected(tmp_path, ur5e, trajectory):
    """An empty gripper: the mass is bounded about 0 (linear in phi, it has an interval even
    where the COM has none), and the warning says no payload, not 'a longer run is needed'."""
    nothing = InertialParameters.box(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])  # as --payload 0
    empty = [
        simulate_log(ur5e, trajectory, nothing, tmp_path / f"e{k}.csv", 100.0, rng=k)
        for k in (1, 2)
    ]
    result = estimate_from_logs(ur5e, empty[1], baseline=empty[0])
    mass = result.estimate.uncertainty.mass
    assert result.estimate.uncertainty.no_payload and np.isfinite(mass.std) and mass.std < 0.01
    assert mass.low <= 0.0 <= mass.high
    said = " ".join(result.warnings)
    assert "no payload detected" in said and "not identified" not in said
    loaded = estimate_from_logs(ur5e, _log(tmp_path, ur5e, trajectory, "box.csv", 100.0, 3))
    assert not loaded.estimate.uncertainty.no_payload
    assert "no payload" not in " ".join(loaded.warnings)


def test_a_log_that_does_not_excite_warns_of_its_rank_once(tmp_path, ur5e, trajectory):
    """The noise fit solves several times; each solve of a rank-deficient Y_L warned, and the
    user read the same warning five times, its parameters listed in another order each time."""
    run = read_log(_log(tmp_path, ur5e, trajectory, "run.csv", 100.0, 1))
    still = np.broadcast_to(run.q[:1], run.q.shape)
    zero = np.zeros_like(run.q)
    static = write_log(tmp_path / "static.csv", run.t, still, run.tau, zero, zero, info=run.info)
    result = estimate_from_logs(ur5e, static)
    assert sum("has rank" in w for w in result.warnings) == 1


def test_an_unknown_noise_option_of_estimate_names_fit_and_none_too(tmp_path, ur5e, trajectory):
    """estimate's --noise also takes 'fit' (its default) and 'none': its error said only rel/abs."""
    log = _log(tmp_path, ur5e, trajectory, "run.csv", 100.0, 1)
    for bad in ("foo", "fit+rel:0.01"):
        with pytest.raises(InvalidValueError, match=r"use rel:R, .*or 'fit' .* or 'none'"):
            estimate_from_logs(ur5e, log, noise=bad)


def test_a_static_log_says_what_it_does_not_identify(tmp_path, ur5e, capsys):
    """A log of the arm standing still printed a full payload table (inertia 7.35 kg m^2 about
    the COM for a 2 kg box) and a noise model with b = 1.5e13 on the joint that holds no load;
    the table now says 'not identified', --format ur refuses, and b stays a noise level."""
    from excite.cli import main

    t = np.arange(400) / 100.0
    q = np.tile([0.1, -0.4, 0.3, 0.0, 0.2, 0.0], (len(t), 1))
    tau = simulate_torques(ur5e, BOX, q, 0 * q, 0 * q, NoiseModel("absolute", 0.01), 3).measured
    info = {"robot": ur5e.name, "robot_hash": ur5e.content_hash}
    log = write_log(tmp_path / "still.csv", t, q, tau, info=info)
    result = estimate_from_logs(ur5e, log)
    assert result.estimate.rank < 10 and not result.estimate.identified["inertia_com"]
    assert not result.estimate.identified["com"]
    assert np.all(result.noise.relative <= 1.0)  # b = r / |tau| near a zero torque: no more
    argv = ["estimate", "--log", str(log), "--robot", "ur5e"]
    assert main(argv) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert out.count("not identified") == 2  # the COM and the inertia
    assert main([*argv, "--format", "ur"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith(
        "no ur payload written (--format table shows what it does identify; "
        "log a run of a planned trajectory)"
    )
    assert "the payload's COM and inertia" in err[-1]
    assert main([*argv, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)["info"]
    assert info["identified"] == {"mass": result.estimate.identified["mass"], "com": False,
                                  "inertia_com": False}  # fmt: skip


def test_a_full_rank_estimate_identifies_everything(tmp_path, ur5e, trajectory):
    result = estimate_from_logs(ur5e, _log(tmp_path, ur5e, trajectory, "full.csv", 125.0, 21))
    assert result.estimate.identified == {"mass": True, "com": True, "inertia_com": True}


def test_a_noise_free_log_is_not_said_to_misfit(tmp_path):
    """On a 5 cm arm the residual of a noise-free log is the solver's tolerance (1e-9 N m), which
    the structure test read as a misfit ('the residual follows the motion ... on j1 (580x) ...
    do not trust this estimate') of an estimate exact to 1e-5."""
    from excite.robot import load_urdf

    arm = load_urdf(small_arm_urdf(tmp_path / "small.urdf"))
    trajectory = FourierTrajectory(
        TrajectorySpec(), np.full(6, 0.3), Amplitudes([0.3, -0.2, 0.1], [-0.2, 0.1, 0.1])
    )
    payload = InertialParameters.point_mass(0.01, [0.0, 0.0, 0.002])
    log = simulate_log(arm, trajectory, payload, tmp_path / "exact.csv", 500.0,
                       noise=NoiseModel("none"))  # fmt: skip
    result = estimate_from_logs(arm, log)
    assert payload_error(result.estimate.phi, payload.to_phi()).mass_pct < 1e-3
    assert not any("follows the motion" in w for w in result.warnings), result.warnings
