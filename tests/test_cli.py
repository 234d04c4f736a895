"""The ``excite`` command line: output of the commands and the error paths (exit code 2)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

import excite
from excite.cli import EXIT_USAGE, main

Q0 = "0.1,-0.4,0.3,0,0.2,0"


def _reject_constant(name: str) -> None:
    raise ValueError(f"non-standard JSON constant {name}")


def strict_json(text: str) -> dict:
    """json.loads that refuses NaN / Infinity (not JSON, RFC 8259)."""
    return json.loads(text, parse_constant=_reject_constant)


def run_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run main(argv), expect exit code 2 and a one-line message on stderr; return the line."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == EXIT_USAGE == 2
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("excite design: error: ")
    return lines[0]


@pytest.mark.slow
def test_version_subprocess():
    proc = subprocess.run(
        [sys.executable, "-m", "excite.cli", "--version"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"excite {excite.__version__}"
    assert proc.stderr == ""


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    out, _ = capsys.readouterr()
    assert "usage: excite" in out
    assert "design" in out and "robots" in out


def test_robots_lists_builtin_robots(capsys):
    assert main(["robots"]) == 0
    out, err = capsys.readouterr()
    assert "ur5e" in out
    assert "puma560" in out
    assert "default" in out
    assert err == ""


def test_regressor_command(capsys):
    assert main(["regressor", "--q0", Q0]) == 0
    out, _ = capsys.readouterr()
    assert "rank 10" in out
    assert "q(0) = q0: True, dq(0) = 0: True" in out


def test_design_json(capsys):
    assert main(["design", "--q0", Q0, "--starts", "2", "--json"]) == 0
    out, _ = capsys.readouterr()
    data = strict_json(out)
    for key in ("f", "cond", "sigma_min", "A", "B", "active_constraints", "peak"):
        assert key in data, key
    assert data["robot"] == "ur5e"
    assert data["q0"] == [0.1, -0.4, 0.3, 0.0, 0.2, 0.0]
    assert data["status"] == "ok"
    assert data["starts"] == 2
    assert np.isfinite(data["f"]) and data["f"] > 1
    assert data["f"] == pytest.approx(data["cond"] + 1 / data["sigma_min"], rel=1e-9)
    assert len(data["A"]) == len(data["B"]) == 3
    assert data["A"][0] >= 0
    assert isinstance(data["active_constraints"], list) and data["active_constraints"]
    for key in ("q_offset", "dq", "ddq"):
        assert len(data["peak"][key]) == 6
    # the peaks respect the bounds reported next to them
    for peak_key, bound_key in (("q_offset", "q_range"), ("dq", "dq_max"), ("ddq", "ddq_max")):
        peak, bound = np.array(data["peak"][peak_key]), np.array(data["bounds"][bound_key])
        assert np.all(peak <= bound + 1e-8)
    assert data["spec"] == {
        "omega_f": np.pi / 2,
        "n_harmonics": 3,
        "duration": 4.0,
        "n_samples": 100,
    }
    # deterministic: --seed 0 by default, the same design as the library gives
    from excite.robot import load_robot

    res = excite.design(load_robot("ur5e"), np.array([0.1, -0.4, 0.3, 0, 0.2, 0]), starts=2, rng=0)
    np.testing.assert_allclose(data["A"], res.amplitudes.A, rtol=0, atol=0)
    assert data["f"] == res.f
    assert data["active_constraints"] == list(res.active)
    assert data["peak"]["ddq"] == res.peak.ddq.tolist()


@pytest.mark.slow
def test_design_json_per_joint(capsys):
    assert main(["design", "--q0", Q0, "--starts", "1", "--per-joint", "--json"]) == 0
    data = strict_json(capsys.readouterr().out)
    assert np.array(data["A"]).shape == (6, 3)
    assert data["per_joint"] is True


def test_design_json_is_strict_json_for_unbounded_velocity(capsys):
    assert main(["design", "--robot", "puma560", "--q0", Q0, "--starts", "1", "--json"]) == 0
    data = strict_json(capsys.readouterr().out)
    assert data["bounds"]["dq_max"] == [None] * 6


def test_design_warns_of_a_poorly_excited_trajectory(capsys):
    """From just above the floor the shared-amplitude design hardly excites the payload: the
    warning is a line of the command's, with the cure."""
    assert main(["design", "--q0", "-2.32,0.09,-1.18,-0.99,1.99,-0.64", "--starts", "2"]) == 0
    out, err = capsys.readouterr()
    (line,) = [x for x in err.splitlines() if "cond(Y_L)" in x]
    assert line.startswith("excite design: warning: cond(Y_L) = 253") and "--per-joint" in line
    assert "Traceback" not in err and "status = ok" in out


def test_design_table_output(capsys):
    assert main(["design", "--q0", Q0, "--starts", "1"]) == 0
    out, _ = capsys.readouterr()
    assert "ur5e" in out
    assert "f = " in out and "status = ok" in out
    assert "active constraints:" in out
    for name in ("joint1", "joint6"):
        assert name in out
    # the numbers shown are the library's design (--seed 0 by default)
    from excite.robot import load_robot

    res = excite.design(load_robot("ur5e"), np.array([0.1, -0.4, 0.3, 0, 0.2, 0]), starts=1, rng=0)
    number = r"([-+]?\d+\.?\d*(?:e[-+]?\d+)?)"
    shown = re.search(rf"f = {number}\s+cond = {number}\s+sigma_min = {number}", out)
    assert shown, out
    f, cond, sigma_min = map(float, shown.groups())
    assert f == pytest.approx(res.f, rel=1e-5) and cond == pytest.approx(res.cond, rel=1e-5)
    assert sigma_min == pytest.approx(res.sigma_min, rel=1e-5)
    a_shown = re.search(rf"A = \[\s*{number}\s+{number}\s+{number}\s*\]", out)
    np.testing.assert_allclose([float(v) for v in a_shown.groups()], res.amplitudes.A, atol=5e-6)
    assert f"active constraints: {', '.join(res.active)}" in out
    # one row per joint with its peak |ddq| within the 4 rad/s^2 bound
    for joint, peak in zip(("joint1", "joint6"), res.peak.ddq[[0, 5]], strict=True):
        row = re.search(rf"{joint}\W+(?:{number}\W+){{5}}", out)
        assert row, joint
        cells = [float(v) for v in re.findall(number, row.group(0)[len(joint) :])]
        assert cells[4] == pytest.approx(peak, abs=5e-5) and cells[4] <= 4.0


@pytest.mark.slow
def test_design_plot_writes_png(capsys, tmp_path):
    path = tmp_path / "sub" / "out.png"
    assert main(["design", "--q0", Q0, "--starts", "1", "--json", "--plot", str(path)]) == 0
    out, err = capsys.readouterr()
    strict_json(out)  # the message about the file goes to stderr, the JSON stays clean
    assert f"wrote {path}" in err
    data = path.read_bytes()
    assert len(data) > 1000
    assert data[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--q0", "0.1,0.2,0.3"], r"q0 must have shape \(6,\)"),
        (["--q0", "0.1,-0.4,0.3,0,0.2,0,0.5"], r"q0 must have shape \(6,\)"),
        (["--q0", "nan,-0.4,0.3,0,0.2,0"], "q0 contains NaN"),
        (["--q0", "0.1,-0.4,4,0,0.2,0"], r"q0\[2\] = 4 is outside joint 'joint3' limits"),
        (["--q0", Q0, "--q-range", "0"], "q_range must be positive"),
        (["--q0", Q0, "--q-range=-0.5"], "q_range must be positive"),
        (["--q0", Q0, "--ddq-max=-1"], "ddq_max must be positive"),
        (["--q0", Q0, "--dq-max", "0"], "dq_max must be positive"),
        (["--q0", Q0, "--harmonics", "0"], "n_harmonics must be a positive integer"),
        (["--q0", Q0, "--max-payload=-2"], "max_payload must be a mass >= 0 kg"),
        (["--q0", Q0, "--max-payload", "50"], "cannot hold the 50 kg payload at rest in q0"),
        (["--q0", Q0, "--paper", "--max-payload", "3"], "--max-payload sets the torque limits"),
        (["--q0", "0.1,-0.4,3.141592653589793,0,0.2,0"], "no room to move"),
        (["--robot", "kuka_unknown", "--q0", Q0], "unknown robot 'kuka_unknown'"),
        (["--q0", Q0], None),
    ],
)
def test_design_errors_exit_2_with_one_line(capsys, argv, match):
    if match is None:  # a valid call, as a control: the error cases fail for their own reason
        assert main(["design", *argv, "--starts", "1"]) == 0
        return
    line = run_error(capsys, ["design", *argv, "--starts", "1"])
    assert re.search(match, line), line


@pytest.mark.slow
def test_design_nonexistent_urdf(capsys, tmp_path):
    missing = tmp_path / "no_such_robot.urdf"
    line = run_error(capsys, ["design", "--robot", str(missing), "--q0", Q0])
    assert "URDF file not found" in line
    assert str(missing) in line


def test_design_without_q0(capsys):
    line = run_error(capsys, ["design"])
    assert "needs --q0" in line


def test_design_unparsable_q0_is_a_one_line_error(capsys):
    line = run_error(capsys, ["design", "--q0", "0.1,abc"])
    assert "argument --q0: expected comma-separated numbers" in line
    assert main(["plan", "--budget-ms", "soon"]) == 2  # a bad type, a missing value alike
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["design", "--no-such-option"]) == 2
    assert "unrecognized arguments: --no-such-option" in capsys.readouterr().err


def test_an_unknown_option_of_dataset_is_named_not_the_value_after_it(capsys, tmp_path):
    """'--harmonics 3' (a design option) read '3' as the action: 'invalid choice: 3'."""
    out = str(tmp_path / "y.sqlite")
    code = main(["dataset", "-n", "6", "--harmonics", "3", "--out", out])
    err = capsys.readouterr().err
    assert code == 2 and "unrecognized arguments: --harmonics" in err and "choice" not in err
    code = main(["dataset", "infoo", out])
    err = capsys.readouterr().err
    assert code == 2 and "unknown action 'infoo': use info, export, polish" in err
    assert not (tmp_path / "y.sqlite").exists()


@pytest.mark.parametrize(
    ("option", "named"),
    [
        (["-n", "-3"], "n must be"),
        (["--workers", "0"], "workers must"),
        (["--starts", "0"], "starts"),
    ],
)
def test_a_bad_dataset_size_is_refused_before_the_banner(capsys, tmp_path, option, named):
    """dataset -n -3 printed the run's banner and a '0/-3' progress bar before its error."""
    out = tmp_path / "d.sqlite"
    code = main(["dataset", "-n", "3", *option, "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert code != 0 and stdout == "" and named in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_number_with_an_underscore_is_refused(capsys):
    """float() reads '1_0' as 10: in a list of joint values, a typo."""
    line = run_error(capsys, ["design", "--q0", "0.1,-0.4,0.3,0,0.2,1_0"])
    assert "expected comma-separated numbers" in line
    line = run_error(capsys, ["design", "--q0", Q0, "--clearance", "1_0"])  # any number option
    assert "--clearance: not a number: '1_0'" in line
