"""The main job end to end: examples, `excite demo` and `excite reproduce --quick`."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import pytest

from excite.cli import main

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_examples_run(script, capsys):
    runpy.run_path(str(script), run_name="__main__")
    assert capsys.readouterr().out.strip()


def test_demo_prints_table_and_writes_figures(tmp_path, capsys):
    assert main(["demo", "--seed", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "true vs estimated" in out and "relative error" in out
    for name in ("trajectory.png", "estimate.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_demo_accuracy():
    from excite.demo import run_demo

    result = run_demo(seed=3)
    assert result.trajectory.in_training_region
    assert result.relative_error < 0.05
    assert result.estimate.consistent
    assert abs(result.estimate.payload.mass - 2.0) < 0.1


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
