"""The main job end to end: examples, `excite demo` and `excite reproduce --quick`.

Each example is run as a script (``runpy``); what it printed is parsed, and the objects it left in
its namespace are checked against independent expectations (the trajectory's constraints, the
simulated payload, shapes from the paper's Table I)."""

from __future__ import annotations

import json
import re
import runpy
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import assert_feasible
from excite.cli import main
from excite.dynamics import payload_regressor
from excite.estimation import payload_error, relative_error
from excite.estimation.simulate import DEMO_PAYLOAD
from excite.learning import Planner
from excite.trajectory import Limits

EXAMPLES = Path(__file__).parent.parent / "examples"
NUMBER = r"[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?"


def run_example(name: str, capsys: pytest.CaptureFixture[str]) -> tuple[dict[str, Any], str]:
    """Run examples/<name> as __main__: (its global namespace, what it printed)."""
    namespace = runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    return namespace, capsys.readouterr().out


def printed(pattern: str, text: str) -> tuple[float, ...]:
    """The numbers captured by ``pattern`` (groups written as {n}) in ``text``."""
    match = re.search(pattern.format(n=f"({NUMBER})"), text)
    assert match, (pattern, text)
    return tuple(float(g) for g in match.groups())


def test_every_example_is_tested():
    tested = {"01_design.py", "02_dataset_and_training.py", "03_plan_and_estimate.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


@pytest.mark.slow
def test_example_01_design(capsys, ur5e):
    ns, out = run_example("01_design.py", capsys)
    result, q0 = ns["result"], ns["q0"]
    assert result.status == "ok" and result.n_starts == 8
    assert np.isfinite(result.f) and result.f > 1.0
    assert result.f == pytest.approx(result.cond + 1.0 / result.sigma_min, rel=1e-12)
    assert_feasible(ur5e, result.trajectory, q0, Limits(), tol=1e-8, rest_tol=1e-8)
    # Table I: 100 samples of 6 joints, Y_L (600, 10) of full rank
    assert ns["q"].shape == ns["dq"].shape == ns["ddq"].shape == (100, 6)
    assert ns["y"].shape == (600, 10) and np.linalg.matrix_rank(ns["y"]) == 10
    np.testing.assert_array_equal(ns["y"], payload_regressor(ur5e, ns["q"], ns["dq"], ns["ddq"]))
    sv = np.linalg.svd(ns["y"], compute_uv=False)
    assert result.sigma_min == pytest.approx(sv[-1], rel=1e-9)
    assert result.cond == pytest.approx(sv[0] / sv[-1], rel=1e-9)
    # what it printed is what it computed
    f, cond, sigma_min = printed(r"f = {n}, cond = {n}, sigma_min = {n},", out)
    assert f == pytest.approx(result.f, abs=5e-5) and cond == pytest.approx(result.cond, abs=5e-5)
    assert sigma_min == pytest.approx(result.sigma_min, abs=5e-4)
    (peak,) = printed(r"peak \|ddq\| on a dense grid: {n} rad/s\^2", out)
    assert peak == pytest.approx(result.peak.ddq.max(), abs=5e-4)
    assert peak <= 4.0 + 1e-3  # Table I: |ddq| <= 4 rad/s^2
    assert "Y_L (600, 10)" in out


@pytest.mark.slow
def test_example_02_dataset_and_training(capsys, ur5e):
    ns, out = run_example("02_dataset_and_training.py", capsys)
    assert "solved: {'ok': 24}" in out  # all 24 instances solved
    planner, trajectory = ns["planner"], ns["trajectory"]
    assert planner.metadata.kind == "poly" and planner.metadata.n_train == 24
    assert planner.metadata.dataset.solver.starts == 2
    q0 = np.array([0.2, -0.3, 0.1, 0.4, -0.2, 0.0])
    assert_feasible(ur5e, trajectory, q0)
    assert trajectory.in_training_region and np.isfinite(trajectory.f) and trajectory.f > 1.0
    latency_us, f = printed(r"planned in {n} us, f = {n}", out)
    assert f == pytest.approx(trajectory.f, abs=5e-4)
    assert latency_us == pytest.approx(trajectory.elapsed_s * 1e6, abs=0.5)
    assert 0 < latency_us < 1e5


@pytest.mark.slow
def test_example_03_plan_and_estimate(capsys, ur5e):
    ns, out = run_example("03_plan_and_estimate.py", capsys)
    payload, estimate, trajectory = ns["payload"], ns["estimate"], ns["trajectory"]
    np.testing.assert_array_equal(payload.to_phi(), DEMO_PAYLOAD.to_phi())  # the 2 kg demo box
    assert_feasible(ur5e, trajectory, np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0]))
    assert "correction steps" in trajectory.method  # budget_ms=10
    assert estimate.consistent and estimate.rank == 10
    assert abs(estimate.payload.mass - 2.0) <= 0.02 * 2.0
    # this start is near the floor, which the plan keeps 20 mm away (less motion): the COM
    # comes out some mm off (this draw 11 mm; 4.6 mm median over 40 draws), within 3 standard
    # deviations of the estimate's own uncertainty on every axis
    spread = estimate.uncertainty.com
    assert np.all(np.abs(estimate.payload.com - DEMO_PAYLOAD.com) <= 3.0 * spread.std)
    assert np.all(spread.std <= 0.01)  # m: an interval worth having
    error = relative_error(estimate.phi, DEMO_PAYLOAD.to_phi())
    assert error < 0.05
    f, mass = printed(r"f = {n}; estimated mass {n} kg", out)
    assert f == pytest.approx(trajectory.f, abs=5e-4)
    assert mass == pytest.approx(estimate.payload.mass, abs=5e-4)
    (percent,) = printed(r"relative error {n} %, consistent: True", out)
    assert percent == pytest.approx(100 * error, abs=5e-3)
    # 500 Hz over one 4 s period, both ends included
    assert ns["t"].shape == (2001,) and ns["q_ctrl"].shape == (2001, 6)
    assert "controller samples: (2001, 6)" in out


@pytest.mark.slow
def test_demo_prints_table_and_writes_figures(tmp_path, capsys):
    from excite.demo import run_demo

    assert main(["demo", "--seed", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "true vs estimated" in out and "95 % interval" in out and "the paper's metric" in out
    for name in ("trajectory.png", "estimate.png"):
        data = (tmp_path / name).read_bytes()
        assert len(data) > 10_000 and data[:8] == b"\x89PNG\r\n\x1a\n"
    # the printed numbers are those of the same run through the library
    result = run_demo(seed=1)
    q0 = printed(r"from q0 = \[{n}, {n}, {n}, {n}, {n}, {n}\] rad", out)
    np.testing.assert_allclose(q0, result.trajectory.q0, atol=5e-4)
    np.testing.assert_allclose(  # the first draw in the region where the arm can rest
        q0, Planner.load().random_start(np.random.default_rng(1)), atol=5e-4
    )
    f, cond = printed(r"f = {n} \(criterion 'friction'\), cond\(Y_L\) = {n}", " ".join(out.split()))
    assert f == pytest.approx(result.trajectory.f, rel=5e-6, abs=5e-5)  # printed to 6 digits
    assert cond == pytest.approx(result.trajectory.regressor_cond, rel=5e-4)  # the shipped
    assert "cond + 1/sigma_min" not in out  # model's criterion is not the paper's
    true_mass, mass = printed(r"\bmass\b[^\d\n]*{n}\W+{n}", out)
    assert true_mass == 2.0 and mass == pytest.approx(result.estimate.payload.mass, abs=5e-5)
    flat = " ".join(out.split())
    (percent,) = printed(r"\|\|phi\|\| = {n} %", flat)
    assert percent == pytest.approx(100 * result.relative_error, abs=5e-3)
    mass_pct, com_mm, inertia_pct = printed(
        r"errors: mass {n} %, COM {n} mm, inertia about the COM {n} %", flat
    )
    err = payload_error(result.estimate.phi, result.payload.to_phi())
    assert (mass_pct, com_mm) == (
        pytest.approx(err.mass_pct, abs=5e-3),
        pytest.approx(err.com_mm, abs=5e-3),
    )
    assert inertia_pct == pytest.approx(err.inertia_com_pct, abs=0.05)
    low, high = printed(r"mass \(kg\)[^\d\n]*[\d.]+\W+[\d.]+\W+{n} \.\. {n}", out)
    assert low < result.estimate.payload.mass < high
    assert result.relative_error < 0.05


def test_demo_accuracy():
    from excite.demo import run_demo

    result = run_demo(seed=3)
    assert result.trajectory.in_training_region
    assert result.relative_error < 0.05
    assert result.estimate.consistent
    assert abs(result.estimate.payload.mass - 2.0) < 0.1


@pytest.mark.slow
def test_reproduce_quick(tmp_path, capsys):
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["settings"]["n_test"] == 8
    for fig in results["figures"]:
        assert (tmp_path / fig).stat().st_size > 5_000
    report = (tmp_path / "report.md").read_text()
    assert "Fig. 1" in report and "ours (best of 8 NN)" in report
    ratios = results["f_ratio"]
    assert ratios["ours (best of 8 NN)"]["median"] < 1.1
    for label in ("2 kg", "4 kg (doubled)"):
        assert results["estimation_error"][label]["optimal (solver)"]["median"] < 0.05
    # A second run reuses the finished data set instead of solving again.
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 0
    assert "40 solved" in capsys.readouterr().out
