"""Trajectory files for robot stacks (``excite.trajectory.export``): the robot and payload frame
in every file, ROS 2 JointTrajectory YAML, URScript, rate limits, ``read_trajectory`` and
atomic writes. Each format is also read by an independent parser (numpy, json, PyYAML)."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from excite.exceptions import ExciteError, InvalidValueError
from excite.trajectory import Amplitudes, FourierTrajectory, TrajectorySpec
from excite.trajectory import export as export_module
from excite.trajectory.export import FORMATS, read_trajectory, write_trajectory

Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
LABELS = {"robot": "ur5e", "payload_frame": "tool0"}
OLD = "an earlier trajectory\n"


def shared(q0=Q0, spec=None) -> FourierTrajectory:
    """Shared amplitudes (3,) that start at rest: sum_k k A_k = 0 and sum_k B_k = 0."""
    a = np.array([0.12, -0.03, -0.02])  # 0.12 - 0.06 - 0.06 = 0
    b = np.array([0.05, 0.04, -0.09])
    return FourierTrajectory(spec or TrajectorySpec(), np.asarray(q0, float), Amplitudes(a, b))


@pytest.fixture(scope="module")
def trajectory() -> FourierTrajectory:
    return shared()


def leftovers(folder: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


def one_line(err: pytest.ExceptionInfo) -> str:
    text = str(err.value)
    assert "\n" not in text and text
    return text


# ------------------------------------------------------------------------------ CSV


@pytest.mark.parametrize("rate", [25.0, 100.0, 500.0])
def test_csv_names_robot_and_frame_and_parses_back_exactly(trajectory, tmp_path, rate):
    path = write_trajectory(trajectory, tmp_path / "traj.csv", rate, NAMES, **LABELS)
    lines = path.read_text().splitlines()
    assert lines[0] == (
        f"# excite trajectory: robot ur5e, payload frame tool0, rate {int(rate)} Hz, 6 joints "
        f"({', '.join(NAMES)})"
    )
    assert lines[1] == ",".join(
        ["t", *(f"{v}{i}" for v in ("q", "dq", "ddq") for i in range(1, 7))]
    )
    t, q, dq, ddq = trajectory.resample(rate)
    table = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)  # independent reader
    np.testing.assert_array_equal(table, np.column_stack([t, q, dq, ddq]))  # exact digits
    t2, q2, dq2, ddq2, info = read_trajectory(path)
    for got, want in ((t2, t), (q2, q), (dq2, dq), (ddq2, ddq)):
        np.testing.assert_array_equal(got, want)
    assert info == {**LABELS, "joint_names": NAMES, "rate_hz": rate}
    assert leftovers(tmp_path, {"traj.csv"}) == []


def test_csv_without_labels_keeps_the_plain_header(trajectory, tmp_path):
    path = write_trajectory(trajectory, tmp_path / "traj.csv", 100.0, NAMES)
    assert path.read_text().startswith("t,q1,q2,")
    *arrays, info = read_trajectory(path)
    for got, want in zip(arrays, trajectory.resample(100.0), strict=True):
        np.testing.assert_array_equal(got, want)
    assert info == {"robot": "", "payload_frame": "", "joint_names": (), "rate_hz": 100.0}


def test_csv_with_only_a_payload_frame(trajectory, tmp_path):
    path = write_trajectory(trajectory, tmp_path / "t.csv", 125, NAMES, payload_frame="flange")
    assert path.read_text().startswith("# excite trajectory: robot '', payload frame flange,")
    assert read_trajectory(path)[4]["robot"] == ""


# ------------------------------------------------------------------------------ JSON


def test_json_names_robot_and_frame_and_parses_back_exactly(trajectory, tmp_path):
    path = write_trajectory(trajectory, tmp_path / "traj.json", 500.0, NAMES, **LABELS)
    with path.open() as fh:
        data = json.load(fh)  # independent reader
    assert data["robot"] == "ur5e" and data["payload_frame"] == "tool0"
    assert data["rate_hz"] == 500.0 and data["joint_names"] == list(NAMES)
    resampled = trajectory.resample(500.0)
    for key, want in zip(("t", "q", "dq", "ddq"), resampled, strict=True):
        np.testing.assert_array_equal(np.array(data[key]), want)
    *arrays, info = read_trajectory(path)
    for got, want in zip(arrays, resampled, strict=True):
        np.testing.assert_array_equal(got, want)
    assert info == {**LABELS, "joint_names": NAMES, "rate_hz": 500.0}


# ------------------------------------------------------------------------------ YAML


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".YAML"])
def test_yaml_is_a_ros2_joint_trajectory(trajectory, tmp_path, suffix):
    path = write_trajectory(trajectory, tmp_path / f"traj{suffix}", 500.0, NAMES, **LABELS)
    text = path.read_text()
    assert text.startswith(
        "# excite trajectory: robot ur5e, payload frame tool0, rate 500 Hz, 6 joints ("
    )
    t, q, dq, ddq = trajectory.resample(500.0)
    yaml = pytest.importorskip("yaml")
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # the C one when built: faster
    msg = yaml.load(text, Loader=loader)  # independent reader (safe)
    assert set(msg) == {"header", "joint_names", "points"}
    assert msg["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert msg["joint_names"] == list(NAMES)
    assert len(msg["points"]) == len(t) == 2001
    for i, point in enumerate(msg["points"]):
        assert set(point) == {
            "positions",
            "velocities",
            "accelerations",
            "effort",
            "time_from_start",
        }
        assert point["positions"] == q[i].tolist()  # floats round-trip exactly
        assert point["velocities"] == dq[i].tolist()
        assert point["accelerations"] == ddq[i].tolist()
        assert point["effort"] == []
        assert point["time_from_start"] == {"sec": i // 500, "nanosec": (i % 500) * 2_000_000}
    *arrays, info = read_trajectory(path)  # our own reader
    for got, want in zip(arrays, (t, q, dq, ddq), strict=True):
        np.testing.assert_array_equal(got, want)
    assert info == {**LABELS, "joint_names": NAMES, "rate_hz": 500.0}


@pytest.mark.parametrize("rate", [500.0, 125.0, 100.0, 30.0, 7.5])
def test_yaml_time_from_start_is_whole_nanoseconds_of_t(tmp_path, rate):
    path = write_trajectory(shared(), tmp_path / "t.yaml", rate, NAMES)
    times = [
        (int(s), int(ns))
        for s, ns in re.findall(
            r"time_from_start: \{sec: (\d+), nanosec: (\d+)\}", path.read_text()
        )
    ]
    t = shared().resample(rate)[0]
    assert len(times) == len(t)
    for i, (sec, nanosec) in enumerate(times):
        assert 0 <= nanosec < 10**9
        # nearest whole nanosecond to the exact i / rate (e.g. 1/30 s -> 33333333 ns)
        assert sec * 10**9 + nanosec == round(i * 10**9 / rate)
        assert abs(sec + nanosec * 1e-9 - t[i]) <= 0.5e-9 + 1e-15
    if rate == 30.0:
        assert times[1] == (0, 33_333_333) and times[2] == (0, 66_666_667)


def test_yaml_numbers_are_yaml_floats(tmp_path):
    """Tiny values (1e-05, not 1.0e-05) must not read back as strings in YAML 1.1."""
    assert export_module._yaml_float(1e-05) == "1.0e-05"
    assert export_module._yaml_float(1.5e-20) == "1.5e-20"
    assert export_module._yaml_float(-0.25) == "-0.25"
    yaml = pytest.importorskip("yaml")
    for x in (1e-05, 1.5e-20, 1e22, -3e-300, 0.1, 5e-324):
        assert yaml.safe_load(export_module._yaml_float(x)) == x


def test_yaml_reader_agrees_with_pyyaml_on_odd_joint_names(tmp_path):
    names = ("j'1", "j 2", "j:3", "j#4", "[j5]", "j6")
    path = write_trajectory(shared(), tmp_path / "t.yml", 25.0, names, robot="arm, left")
    yaml = pytest.importorskip("yaml")
    assert yaml.safe_load(path.read_text())["joint_names"] == list(names)
    info = read_trajectory(path)[4]
    assert info["joint_names"] == names and info["robot"] == "arm, left"


# ------------------------------------------------------------------------------ URScript


@pytest.mark.parametrize("rate", [500.0, 125.0])
def test_urscript_moves_to_q0_then_streams_servoj(trajectory, tmp_path, rate):
    path = write_trajectory(trajectory, tmp_path / "traj.script", rate, NAMES, **LABELS)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# excite trajectory: robot ur5e, payload frame tool0, rate ")
    code = [line for line in lines if not line.startswith("#")]
    assert code[0] == "def excite_trajectory():"
    assert code[1] == "  movej([0.1, -0.4, 0.3, 0.0, 0.2, 0.0], a=0.5, v=0.5)"
    assert code[-3:] == ["  stopj(2.0)", "end", "excite_trajectory()"]
    servo = code[2:-3]
    t, q, _, _ = trajectory.resample(rate)
    assert len(servo) == len(t) - 1 == round(4.0 * rate)  # one per period after q0
    pattern = re.compile(r"^  servoj\(\[([^\]]*)\], t=([0-9.]+), lookahead_time=0\.1, gain=300\)$")
    dt = 1.0 / rate
    for i, line in enumerate(servo, start=1):
        match = pattern.match(line)
        assert match, line
        assert float(match[2]) == dt and "e" not in match[1]  # fixed-point, as URScript reads
        np.testing.assert_array_equal([float(v) for v in match[1].split(", ")], q[i])
    assert f"t={'0.002' if rate == 500 else '0.008'}," in servo[0]
    np.testing.assert_allclose([float(v) for v in pattern.match(servo[-1])[1].split(", ")], Q0)


def test_urscript_for_an_arm_not_named_as_a_ur_warns(trajectory, tmp_path):
    with pytest.warns(UserWarning, match="robot 'puma560' is not named as a UR arm"):
        write_trajectory(trajectory, tmp_path / "t.script", 500.0, NAMES, robot="puma560")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_trajectory(trajectory, tmp_path / "t.script", 500.0, NAMES, robot="UR10e")


@pytest.mark.slow
def test_urscript_of_a_planned_trajectory(tmp_path):
    from excite.learning import Planner

    planner = Planner.load()
    plan = planner.plan(Q0)
    robot = planner.robot

    def write(name: str) -> Path:
        frame = robot.payload_frame
        return write_trajectory(
            plan, tmp_path / name, 500, robot.joint_names, robot=robot.name, payload_frame=frame
        )

    path = write("plan.script")
    text = path.read_text()
    assert text.count("servoj(") == 2000
    assert text.splitlines()[0].startswith(
        "# excite trajectory: robot ur5e, payload frame tool flange (DH frame n), rate 500 Hz"
    )
    info = read_trajectory(write("p.csv"))[4]
    assert info["payload_frame"] == "tool flange (DH frame n)" and info["robot"] == "ur5e"


@pytest.mark.parametrize("rate", [250.0, 1000.0, 100.0, 499.0])
def test_urscript_needs_a_ur_controller_rate(trajectory, tmp_path, rate):
    with pytest.raises(InvalidValueError) as err:
        write_trajectory(trajectory, tmp_path / "t.script", rate, NAMES)
    text = one_line(err)
    assert "500 Hz (e-Series) or 125 Hz (CB3)" in text and str(rate) in text
    assert leftovers(tmp_path, set()) == []


def test_urscript_needs_six_joints(tmp_path):
    five = shared(Q0[:5])
    with pytest.raises(InvalidValueError, match="6-joint UR arm; this one has 5 joints") as err:
        write_trajectory(five, tmp_path / "t.script", 500.0, NAMES[:5])
    one_line(err)
    write_trajectory(five, tmp_path / "t.csv", 500.0, NAMES[:5])  # other formats are fine
    assert leftovers(tmp_path, {"t.csv"}) == []


def test_urscript_must_end_on_a_controller_period(tmp_path):
    odd = shared(spec=TrajectorySpec(duration=4.001))
    with pytest.raises(InvalidValueError, match="whole number of controller periods") as err:
        write_trajectory(odd, tmp_path / "t.script", 125.0, NAMES)
    one_line(err)


# ------------------------------------------------------------------------------ refusals


@pytest.mark.parametrize("name", ["traj.txt", "traj", "traj.csv.gz", "traj.urscript", "t.ros"])
def test_unknown_suffix_lists_the_accepted_ones(trajectory, tmp_path, name):
    with pytest.raises(InvalidValueError) as err:
        write_trajectory(trajectory, tmp_path / name, 100.0, NAMES)
    text = one_line(err)
    for suffix in FORMATS:
        assert suffix in text
    assert repr(str(tmp_path / name)) in text
    assert leftovers(tmp_path, set()) == []


@pytest.mark.parametrize("rate", [0.0, -500.0, float("nan"), float("inf"), 10_000.5, 1e9])
def test_bad_rates_are_refused(trajectory, tmp_path, rate):
    with pytest.raises(InvalidValueError, match="rate must be positive, finite and at most 10000"):
        write_trajectory(trajectory, tmp_path / "t.csv", rate, NAMES)
    assert leftovers(tmp_path, set()) == []


@pytest.mark.parametrize("rate", [1e-9, 0.1, 1.5, 7.49])
def test_rates_too_low_to_draw_the_motion_are_refused(trajectory, tmp_path, rate):
    """Below 10 samples per cycle of the highest harmonic (Table I: 7.5 Hz) a file is a few
    points of the motion (0.1 Hz had written one sample at t = 0)."""
    assert trajectory.spec.min_rate_hz == pytest.approx(7.5)
    with pytest.raises(InvalidValueError, match=r"too low for this trajectory: at least 7\.5 Hz"):
        write_trajectory(trajectory, tmp_path / "t.csv", rate, NAMES)
    assert leftovers(tmp_path, set()) == []
    write_trajectory(trajectory, tmp_path / "t.csv", 7.5, NAMES)  # the lowest is written


def test_too_many_samples_are_refused(tmp_path):
    long = shared(spec=TrajectorySpec(duration=200.0, n_samples=400))
    with pytest.raises(InvalidValueError, match="gives 2000001 samples; at most 1000000") as err:
        write_trajectory(long, tmp_path / "t.json", 10_000.0, NAMES)
    one_line(err)
    assert leftovers(tmp_path, set()) == []


@pytest.mark.parametrize(
    "labels", [{"robot": "ur5e\nrm -rf"}, {"payload_frame": "tool0\r"}, {"robot": 5}]
)
def test_labels_must_be_one_line_strings(trajectory, tmp_path, labels):
    with pytest.raises(InvalidValueError, match="must be a one-line string"):
        write_trajectory(trajectory, tmp_path / "t.yaml", 100.0, NAMES, **labels)


def test_read_refuses_other_files(tmp_path, trajectory):
    def written(name: str, text: str) -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    good = write_trajectory(trajectory, tmp_path / "g.yaml", 25.0, NAMES).read_text()
    script = write_trajectory(trajectory, tmp_path / "t.script", 500.0, NAMES)
    cases = [
        (script, r"reads \.csv, \.json, \.yaml or \.yml"),
        (written("bad.yaml", "points: []\n"), "not an excite trajectory"),
        (
            written("effort.yaml", good.replace("  effort: []", "  effort: [1.0]", 1)),
            r"line \d+: expected effort",
        ),
        (written("bad.csv", "t,q1,dq1\n0,1,2\n"), "header is not"),
        (tmp_path / "missing.json", "cannot read"),
    ]
    for path, match in cases:
        with pytest.raises(InvalidValueError, match=match):
            read_trajectory(path)


# ------------------------------------------------------------------------------ atomic writes


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".script", ".json"])
def test_a_write_that_fails_halfway_leaves_the_old_file(trajectory, tmp_path, monkeypatch, suffix):
    path = tmp_path / f"traj{suffix}"
    path.write_text(OLD)
    original = Path.write_text

    def half_written(self, data, *args, **kwargs):
        original(self, data[: len(data) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_text", half_written)
    with pytest.raises(ExciteError, match=f"cannot write .*{path.name}: No space left on device"):
        write_trajectory(trajectory, path, 500.0, NAMES, **LABELS)
    monkeypatch.undo()
    assert path.read_text() == OLD
    assert leftovers(tmp_path, {path.name}) == []


@pytest.mark.parametrize("suffix", [".yaml", ".script", ".csv"])
def test_a_failed_formatting_leaves_the_old_file(trajectory, tmp_path, monkeypatch, suffix):
    path = tmp_path / f"traj{suffix}"
    path.write_text(OLD)

    def broken(*args, **kwargs):
        raise RuntimeError("formatting failed")

    for name in ("_yaml_list", "_ur_list"):
        monkeypatch.setattr(export_module, name, broken)
    monkeypatch.setattr(np, "savetxt", broken)
    with pytest.raises(RuntimeError, match="formatting failed"):
        write_trajectory(trajectory, path, 500.0, NAMES, **LABELS)
    assert path.read_text() == OLD
    assert leftovers(tmp_path, {path.name}) == []


@pytest.mark.parametrize("suffix", [".yaml", ".script", ".csv", ".json"])
def test_a_refused_write_leaves_the_old_file(trajectory, tmp_path, suffix):
    path = tmp_path / f"traj{suffix}"
    path.write_text(OLD)
    with pytest.raises(InvalidValueError):
        write_trajectory(trajectory, path, 20_000.0, NAMES)
    assert path.read_text() == OLD
    assert leftovers(tmp_path, {path.name}) == []
