"""Identify until identified: the information of runs already made (an estimate), the next
trajectory designed for the combined information, and estimates from several runs together."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import excite
from excite.cli import main
from excite.estimation import (
    NoiseModel,
    estimate_from_logs,
    prior_information,
    simulate_log,
)
from excite.exceptions import (
    EstimationError,
    InvalidValueError,
    RobotMismatchError,
    ShapeError,
)
from excite.excitation import ExcitationObjective
from excite.rigid_body import InertialParameters

BOX = InertialParameters.box(2.0, [0.10, 0.08, 0.12], com=[0.01, -0.02, 0.06])
Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
X = np.array([0.3, -0.15, 0.0, 0.1, -0.05, -0.05])


@pytest.fixture(scope="module")
def trajectories(ur5e):
    limits = excite.Limits(collisions=False)
    first = excite.design(ur5e, Q0, limits=limits, starts=2, rng=0).trajectory
    second = excite.design(
        ur5e, np.array([-0.3, -0.5, 0.5, -0.2, 0.3, -0.4]), limits=limits, starts=2, rng=1
    ).trajectory
    return first, second


def _prior(rng):
    a = rng.normal(size=(10, 10))
    return 0.3 * a @ a.T


def test_the_prior_adds_to_the_information_and_its_gradient_is_exact(ur5e, rng):
    objective = ExcitationObjective(ur5e, Q0)
    prior = _prior(rng)
    combined = objective.with_prior(prior)
    y = objective.regressor(X)
    sv = np.sqrt(np.linalg.eigvalsh(y.T @ y + prior))[::-1]
    expected = sv[0] / sv[-1] + 1.0 / sv[-1]
    np.testing.assert_allclose(combined.value(X), expected, rtol=1e-10)
    np.testing.assert_allclose(combined.report(X).f, expected, rtol=1e-10)
    np.testing.assert_allclose(combined.values(np.stack([X, 2 * X]))[0], expected, rtol=1e-10)
    assert combined.report(X).sigma_min > objective.report(X).sigma_min  # more information
    f, grad = combined.value_and_grad(X)
    assert f == pytest.approx(expected, rel=1e-10)
    h = 1e-6
    numeric = [(combined.value(X + h * e) - combined.value(X - h * e)) / (2 * h) for e in np.eye(6)]
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-5 * np.abs(grad).max())
    assert objective.with_prior(None).value(X) == objective.value(X)
    assert combined.with_q0(np.zeros(6)).prior is not None  # a new start keeps the prior


@pytest.mark.parametrize(
    ("prior", "error", "match"),
    [
        (np.eye(9), ShapeError, r"\(10, 10\)"),
        (np.full((10, 10), np.nan), ShapeError, "finite"),
        (np.triu(np.ones((10, 10))), InvalidValueError, "symmetric"),
        (-np.eye(10), InvalidValueError, "positive semidefinite"),
    ],
)
def test_a_bad_prior_is_refused(ur5e, prior, error, match):
    with pytest.raises(error, match=match):
        ExcitationObjective(ur5e, Q0).with_prior(prior)


@pytest.mark.slow
def test_runs_estimated_together_know_more_and_give_the_prior(tmp_path, ur5e, trajectories):
    first, second = trajectories
    noise = NoiseModel("paper", 0.01)
    log1 = simulate_log(ur5e, first, BOX, tmp_path / "a.csv", 25.0, noise=noise, rng=1)
    log2 = simulate_log(ur5e, second, BOX, tmp_path / "b.csv", 25.0, noise=noise, rng=2)
    one, two = estimate_from_logs(ur5e, log1), estimate_from_logs(ur5e, [log1, log2])
    assert two.samples == 200 and len(two.logs) == 2 and two.log.path == log1
    assert np.all(np.diag(two.estimate.covariance) < np.diag(one.estimate.covariance))
    assert "(2 runs)" in two.source and two.to_dict()["info"]["logs"] == [str(log1), str(log2)]
    # the prior: (N' / N) rms^2 Sigma^-1, from the object, its dict or its JSON file
    info = one.to_dict()["info"]
    expected = (
        100 / info["samples"] * info["residual_rms"] ** 2 * np.linalg.inv(one.estimate.covariance)
    )
    np.testing.assert_allclose(prior_information(one, 100, ur5e), expected, rtol=1e-8)
    weighted = prior_information(
        one, 100, ur5e, weighted=True
    )  # criterion 'noise': (N'/N) Sigma^-1
    np.testing.assert_allclose(weighted, expected / info["residual_rms"] ** 2, rtol=1e-8)
    path = tmp_path / "est.json"
    path.write_text(json.dumps(one.to_dict()))
    np.testing.assert_allclose(prior_information(path, 100), expected, rtol=1e-8)
    with pytest.raises(RobotMismatchError, match="puma560"):
        prior_information(path, 100, excite.robot.load_robot("puma560"))
    # with the first run's information, the second's weakest direction is better known
    prior = prior_information(one, first.spec.n_samples, ur5e)
    objective = ExcitationObjective(ur5e, second.q0).with_prior(prior)
    x = second.amplitudes.vector
    assert objective.report(x).sigma_min > objective.with_prior(None).report(x).sigma_min
    with pytest.raises(InvalidValueError, match="one baseline log per log"):
        estimate_from_logs(ur5e, [log1, log2], baseline=[log1])
    with pytest.raises(InvalidValueError, match="at least one log"):
        estimate_from_logs(ur5e, [])
    with pytest.raises(InvalidValueError, match="is given twice"):
        estimate_from_logs(ur5e, [log1, tmp_path / "." / "a.csv"])
    copy = tmp_path / "copy-of-a.csv"  # the same run under another name
    copy.write_bytes(Path(log1).read_bytes())
    with pytest.raises(InvalidValueError, match=r"copy-of-a\.csv holds the same bytes as"):
        estimate_from_logs(ur5e, [log1, log2, copy])


def test_a_prior_from_a_damaged_or_foreign_file_is_one_line(tmp_path, ur5e):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InvalidValueError, match="is not the JSON of 'excite estimate --json'"):
        prior_information(bad, 100)
    bad.write_text(json.dumps({"payload": {}}))
    with pytest.raises(InvalidValueError, match="has 'info'"):
        prior_information(bad, 100)
    bad.write_text(json.dumps({"info": {"covariance": None, "samples": 10}}))
    with pytest.raises(EstimationError, match="rank deficient"):
        prior_information(bad, 100)
    bad.write_text(json.dumps({"info": {"covariance": [[1.0]], "samples": 10, "residual_rms": 1}}))
    with pytest.raises(InvalidValueError, match=r"\(10, 10\)"):
        prior_information(bad, 100)
    bad.write_text(json.dumps({"info": {"covariance": [[1, 2], [3]], "samples": 10}}))
    with pytest.raises(InvalidValueError, match=r"\(10, 10\) matrix of numbers"):
        prior_information(bad, 100)
    bad.write_text(json.dumps({"info": {"covariance": np.eye(10).tolist(), "samples": 10}}))
    with pytest.raises(InvalidValueError, match="has no 'residual_rms'"):
        prior_information(bad, 100)
    with pytest.raises(InvalidValueError, match="estimate file not found"):
        prior_information(tmp_path / "missing.json", 100)
    info = {"covariance": np.eye(10).tolist(), "samples": 10, "residual_rms": 1.0}
    bad.write_text(json.dumps({"info": {**info, "robot": "puma560"}}))
    with pytest.raises(InvalidValueError, match="does not say which robot made it"):
        prior_information(bad, 100, ur5e)  # a robot named but no hash: not taken on trust
    bad.write_text(json.dumps({"info": {**info, "samples": 10.5}}))
    with pytest.raises(InvalidValueError, match="samples must be a positive count"):
        prior_information(bad, 100)


@pytest.mark.slow
def test_cli_plan_and_design_after_an_estimate(tmp_path, capsys, ur5e, trajectories):
    first, _ = trajectories
    log = simulate_log(ur5e, first, BOX, tmp_path / "a.csv", 25.0, rng=3)
    assert main(["estimate", "--log", str(log), "--robot", "ur5e", "--json"]) == 0
    est = tmp_path / "est.json"
    est.write_text(capsys.readouterr().out)
    q0 = "0.2,-0.3,0.4,0.1,-0.2,0.3"
    assert main(["plan", "--q0", q0, "--after", str(est), "--json"]) == 0
    out, err = capsys.readouterr()
    planned = json.loads(out)
    assert "correction steps" in planned["method"]  # a budget by default after an estimate
    assert f"information of the runs behind {est} (100 samples)" in err  # said, f differs
    assert "not comparable with a first run's" in err and "flagged" not in err
    flagged = json.loads(est.read_text())
    flagged["info"]["warnings"] = ["the torques do not fit the model: ...: do not trust this"]
    distrusted = tmp_path / "flagged.json"
    distrusted.write_text(json.dumps(flagged))
    assert main(["plan", "--q0", q0, "--after", str(distrusted), "--json"]) == 0
    err = capsys.readouterr().err
    assert "warning: " in err and "was flagged by its model check (the torques do not fit" in err
    assert main(["plan", "--q0", q0, "--after", str(tmp_path)]) == 2
    assert "is a folder, not a file" in capsys.readouterr().err
    code = main(
        ["design", "--q0", q0, "--after", str(est), "--starts", "2", "--no-collisions", "--json"]
    )
    assert code == 0
    designed = json.loads(capsys.readouterr().out)
    plain = excite.design(
        ur5e,
        np.array([0.2, -0.3, 0.4, 0.1, -0.2, 0.3]),
        starts=2,
        rng=0,
        limits=excite.Limits(collisions=False),
    )
    assert designed["f"] != plain.f  # f of the combined information
    second = tmp_path / "b.csv"
    code = main(["simulate", "--q0", q0, "--rate", "25", "--out", str(second), "--seed", "4"])
    assert code == 0
    capsys.readouterr()
    assert main(["estimate", "--log", str(log), "--log", str(second), "--robot", "ur5e",
                 "--json"]) == 0  # fmt: skip
    both = json.loads(capsys.readouterr().out)
    assert both["info"]["samples"] == 200 and len(both["info"]["logs"]) == 2
    assert main(["plan", "--q0", q0, "--after", str(log)]) == 2
    assert "is not the JSON of 'excite estimate --json'" in capsys.readouterr().err
