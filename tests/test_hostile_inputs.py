"""Careless or hostile input, from the command line: each case ends in a one-line error naming
the problem (exit code 2) or a correct result, never a traceback, a hang, a silently wrong
result or lost data. Plus the fault cases: kill -9 / SIGTERM of a data-set run, two writers,
damaged stores."""

from __future__ import annotations

import io
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import small_arm_urdf
from excite.cli import main
from excite.dataset import DatasetStore

Q0 = "0.1,-0.4,0.3,0,0.2,0"


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], *needles: str) -> str:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (argv, code, out, err)
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"excite {argv[0]}: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("hostile") / "d.sqlite"
    argv = ["dataset", "-n", "6", "--starts", "1", "--workers", "1", "--out", str(path)]
    assert main(argv) == 0
    return path


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("hostile-log") / "run.csv"
    assert main(["simulate", "--q0", Q0, "--rate", "100", "--out", str(path)]) == 0
    return path


def test_train_onto_its_own_data_set_is_refused_and_the_data_survives(store, tmp_path, capsys):
    copy = tmp_path / "d.sqlite"
    shutil.copyfile(store, copy)
    before = copy.read_bytes()
    one_line_error(capsys, ["train", str(copy), "--out", str(copy)], "also an input")
    assert copy.read_bytes() == before
    one_line_error(capsys, ["dataset", "export", str(copy), "--to", str(copy)], "also an input")


def _truncated(src: Path, dst: Path) -> None:
    shutil.copyfile(src, dst)
    with dst.open("r+b") as fh:
        fh.truncate(dst.stat().st_size - 1000)


def _flipped(src: Path, dst: Path) -> None:
    shutil.copyfile(src, dst)
    data = bytearray(dst.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64
    dst.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [_truncated, _flipped], ids=["truncated", "byte-flips"])
def test_a_damaged_store_is_neither_read_nor_resumed(store, tmp_path, capsys, damage):
    bad = tmp_path / "bad.sqlite"
    damage(store, bad)
    before = bad.read_bytes()
    one_line_error(capsys, ["dataset", "info", str(bad)], "damaged")
    one_line_error(capsys, ["train", str(bad), "--out", str(tmp_path / "m.excite")], "damaged")
    argv = ["dataset", "-n", "6", "--starts", "1", "--workers", "1", "--out", str(bad)]
    one_line_error(capsys, argv, "damaged")
    assert bad.read_bytes() == before  # nothing written to it
    assert not (tmp_path / "m.excite").exists()


def test_a_read_only_store_is_readable(store, tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    path = folder / "d.sqlite"
    shutil.copyfile(store, path)
    path.chmod(0o444)
    folder.chmod(0o555)
    try:
        assert main(["dataset", "info", str(path)]) == 0
        assert "6 of 6 instances stored" in capsys.readouterr().out
        assert main(["train", str(path), "--out", str(tmp_path / "m.excite")]) == 0
    finally:
        folder.chmod(0o755)


def test_a_second_writer_is_told_who_holds_the_store(store, tmp_path, capsys):
    path = tmp_path / "d.sqlite"
    shutil.copyfile(store, path)
    holder = DatasetStore.create_or_resume(path, DatasetStore.open(path).settings, 6)
    try:
        argv = ["dataset", "-n", "6", "--starts", "1", "--workers", "1", "--out", str(path)]
        one_line_error(capsys, argv, "being written by another excite process", str(os.getpid()))
    finally:
        holder.close()
    assert main(argv) == 0  # free again once the first writer is done


def _bomb(path: Path) -> None:
    """A zip whose member would inflate to ~1 GB (zeros compress ~1000:1)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        with archive.open("a_x_train.npy", "w", force_zip64=True) as member:
            chunk = b"\0" * 2**24
            for _ in range(64):
                member.write(chunk)


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"plain text, not a model\n", "not a readable excite model file"),
        (b"\x89PNG\r\n\x1a\n" + b"\0" * 64, "not a readable excite model file"),
        pytest.param(None, "uncompressed", marks=pytest.mark.slow),  # builds a 1 GiB bomb: ~8 s
    ],
    ids=["text", "png", "decompression-bomb"],
)
def test_a_file_that_is_no_model_is_refused_before_it_is_inflated(
    tmp_path, capsys, content, needle
):
    path = tmp_path / "m.excite"
    if content is None:
        _bomb(path)
    else:
        path.write_bytes(content)
    start = time.perf_counter()
    one_line_error(capsys, ["plan", "--model", str(path), "--q0", Q0], needle)
    assert time.perf_counter() - start < 5.0


def _rewritten(log: Path, path: Path, change) -> Path:
    lines = log.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    header = lines[len(comments)]
    data = np.loadtxt(io.StringIO("\n".join(lines[len(comments) + 1 :])), delimiter=",")
    change(data)
    np.savetxt(path, data, delimiter=",", header=header, comments="")
    return path


def _in_ms(d):
    d[:, 0] *= 1000.0


def _in_degrees(d):
    d[:, 1:19] = np.degrees(d[:, 1:19])


def _q_in_degrees_only(d):
    d[:, 1:7] = np.degrees(d[:, 1:7]) / 20.0  # stays inside the limits, but is not rad


@pytest.mark.parametrize(
    ("change", "needle"),
    [(_in_ms, "t in ms"), (_in_degrees, "degrees"), (_q_in_degrees_only, "derivative of q")],
    ids=["ms", "degrees", "q-not-rad"],
)
def test_a_log_in_the_wrong_units_is_refused(log, tmp_path, capsys, change, needle):
    bad = _rewritten(log, tmp_path / "bad.csv", change)
    one_line_error(capsys, ["estimate", "--log", str(bad), "--robot", "ur5e"], needle)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (b"\xff\xfe\x00binary\x00\x01", "not a text CSV"),
        (b"t,q1\n", "needs columns"),
        (b"", "no header"),
        (b"t;q1;q2\n0;1;2\n", "not comma-separated"),
    ],
    ids=["binary", "header-only", "empty", "semicolons"],
)
def test_a_broken_log_is_a_one_line_error(tmp_path, capsys, text, needle):
    path = tmp_path / "bad.csv"
    path.write_bytes(text)
    one_line_error(capsys, ["estimate", "--log", str(path), "--robot", "ur5e"], needle)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["dataset", "-n", "2", "--seed", "-1", "--out", "x.sqlite"], "non-negative integer"),
        (["design", "--q0", Q0, "--seed", "-1"], "--seed: must be a non-negative integer"),
        (["demo", "--seed", "-1"], "--seed: must be a non-negative integer"),
        (["reproduce", "--quick", "--seed", "1.5"], "--seed: not an integer"),
        (["reproduce", "--n", "2", "--out", "r"], "needs n >= 3 start configurations"),
        (["design", "--q0", Q0, "--harmonics", "1"], "1 harmonic leaves no motion"),
        (
            ["simulate", "--q0", Q0, "--rate", "0.1", "--out", "s.csv"],
            "too low for this trajectory",
        ),
        (["plan", "--q0", Q0, "--rate", "1.5", "--out", "p.csv"], "at least 7.5 Hz"),
        (["design", "--q0", Q0, "--harmonics", "1", "--paper"], "at least 2 harmonics"),
        (["reproduce", "--quick", "--n", "3", "--out", "r"], "give --quick or --n, not both"),
        (["reproduce", "--data", "typo.sqlite", "--out", "r"], "--data typo.sqlite: no such"),
        (["simulate", "--q0", Q0, "--seed", "-3", "--out", "s.csv"], "non-negative integer"),
        (["simulate", "--q0", Q0, "--friction", "1,2,3", "--out", "s.csv"], "VISCOUS[,COULOMB]"),
        (["simulate", "--q0", Q0, "--friction", "-1", "--out", "s.csv"], "must be finite and >= 0"),
        (["dataset", "-n", "2", "--starts", "0", "--out", "x.sqlite"], "starts must be"),
        (["dataset", "-n", "0", "--out", "x.sqlite"], "n must be a positive integer"),
        (["dataset", "-n", "2", "--scheduler", "nonsense", "--out", "x.sqlite"], "not a Dask"),
        (["design", "--q0", Q0, "--starts", "0"], "starts must be"),
        (["design", "--q0", "0,0,0"], "shape (6,)"),
        (["design", "--q0", "0,,0.5,0,0.4,0"], "an empty value between commas"),
        (["evaluate", "--data", "d.sqlite", "--from-index", "-5"], "must be a non-negative"),
        (["train", "d.sqlite", "--model", "knn", "--ard", "--out", "m.excite"], "--ard applies"),
        (["design", "--q0", "0,0,9,0,0,0"], "outside joint 'joint3' limits"),
        (["design", "--q0", "nan,0,0,0,0,0"], "NaN"),
        (["plan", "--q0", Q0, "--budget-ms", "-5"], "budget_ms must be positive"),
        (["plan", "--q0", Q0, "--budget-ms", "nan"], "--budget-ms: must be a finite number"),
        (["plan", "--q0", Q0, "--out", "t.csv", "--rate", "1e9"], "rate"),
        (["plan", "--q0", Q0, "--out", "t.xlsx"], "must end in"),
        (["plan", "--q0", Q0, "--plot", "plot.txt"], "cannot draw"),
        (["train", "missing.sqlite", "--out", "m.excite"], "not found"),
        (["estimate", "--log", "missing.csv", "--robot", "ur5e"], "not found"),
        (["design", "--robot", "nope.urdf", "--q0", Q0], "not found"),
        (
            ["dataset", "-n", "2", "--out", "x.csv"],
            "not a .csv file; give a name ending in .sqlite",
        ),
        (["train", "d.sqlite", "--out", "m.json"], "a model file is not a .json file"),
        (["simulate", "--q0", Q0, "--out", "s.json"], "a log (CSV) is not a .json file"),
        (["simulate", "--q0", Q0, "--noise", "none:1", "--out", "s.csv"], "none takes no level"),
        (["simulate", "--q0", Q0, "--payload", "1,0,0,0,-0.1,0.1,0.1", "--out", "s.csv"], ">= 0 m"),
        (["dataset", "-n", "2", "--region", "1,0", "--out", "x.sqlite"], "must have low < high"),
        (["dataset", "-n", "2", "--region", "-9,9", "--out", "x.sqlite"], "reaches outside its"),
        (["design", "--q0", Q0, "--paper", "-1"], "--paper: ignored explicit argument '-1'"),
    ],
)
@pytest.mark.slow
def test_bad_arguments_are_one_line_errors(tmp_path, monkeypatch, capsys, argv, needle):
    monkeypatch.chdir(tmp_path)
    one_line_error(capsys, argv, needle)
    assert not (tmp_path / "x.sqlite").exists()


def _excite_processes() -> list[str]:
    out = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True).stdout
    return [
        ln
        for ln in out.splitlines()
        if "excite" in ln and "ps -eo" not in ln and "pytest" not in ln
    ]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["kill-9", "sigterm"])
def test_a_killed_run_leaves_no_process_and_keeps_what_it_stored(tmp_path, sig):
    path = tmp_path / "k.sqlite"
    argv = [sys.executable, "-m", "excite.cli", "dataset", "-n", "400", "--starts", "2"]
    argv += ["--workers", "2", "--out", str(path)]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait until rows are being stored
        time.sleep(1.0)
        if path.is_file():
            try:
                with DatasetStore.open(path) as store:
                    if store.count() >= 4:
                        break
            except Exception:
                pass
    os.kill(proc.pid, sig)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 5
    while _excite_processes() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _excite_processes() == []
    if sig == signal.SIGTERM:
        assert proc.returncode == 130 and "Traceback" not in proc.stderr.read()
    with DatasetStore.open(path) as store:  # intact, no duplicates, resumable
        rows = store.arrays(status=None)
        assert len(set(rows["idx"])) == len(rows["idx"]) >= 4


def _urdf(inertia: str = 'ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"',
          mass: str = "1.0", limit: str = 'lower="-3" upper="3" velocity="2" effort="50"',
          extra: str = "", origin: str = "0 0 0.1") -> str:  # fmt: skip
    """A two-joint arm whose second link and joints are configurable."""
    return f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><mass value="1.0"/><origin xyz="0 0 0.1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="{mass}"/><origin xyz="0 0 0.1"/>
    <inertia {inertia}/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit {limit}/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="{origin}"/><axis xyz="0 1 0"/><limit {limit}/>{extra}</joint>
</robot>"""


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"inertia": 'ixx="0.01" iyy="0.01" izz="0.05" ixy="0" ixz="0" iyz="0"'}, "triangle"),
        ({"mass": "1e9"}, "invalid mass"),
        ({"limit": 'lower="-3" upper="3" velocity="-3" effort="50"'}, "below 0"),
        ({"extra": '<mimic joint="j1" multiplier="1"/>'}, "mimics"),
        ({"origin": "0 nan 0.1"}, "'j2' has a NaN"),
    ],
    ids=["triangle-inequality", "1e9-kg-link", "negative-velocity-limit", "mimic", "nan-origin"],
)
def test_a_physically_impossible_urdf_is_refused(tmp_path, capsys, kwargs, needle):
    path = tmp_path / "arm.urdf"
    path.write_text(_urdf(**kwargs))
    one_line_error(capsys, ["design", "--robot", str(path), "--q0", "0,0"], needle)


def test_a_revolute_joint_without_limits_is_read_as_unlimited_with_a_warning(tmp_path):
    from excite.robot import load_urdf

    path = tmp_path / "arm.urdf"
    path.write_text(_urdf().replace('<limit lower="-3" upper="3" velocity="2" effort="50"/>', ""))
    with pytest.warns(
        UserWarning, match=r"joints \['j1', 'j2'\] have no <limit>: read as unlimited"
    ):
        model = load_urdf(path)
    assert np.all(np.isinf(model.q_max)) and np.all(np.isinf(model.tau_max))


def test_a_zero_velocity_limit_is_read_as_none_with_a_warning(tmp_path):
    from excite.robot import load_urdf

    path = tmp_path / "arm.urdf"
    path.write_text(_urdf(limit='lower="-3" upper="3" velocity="0" effort="50"'))
    with pytest.warns(UserWarning, match="velocity=0: read as no limit"):
        model = load_urdf(path)
    assert np.all(np.isinf(model.dq_max))


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda arrays: arrays.update(a_x_train=np.full((3, 5), np.nan)), "not finite numbers"),
        (lambda arrays: arrays.update(a_y_train=np.array([["a"] * 6] * 3)), "not finite numbers"),
    ],
    ids=["nan-inputs", "string-targets"],
)
def test_a_model_file_with_bad_arrays_is_refused(tmp_path, capsys, change, needle):
    from importlib import resources

    shipped = Path(str(resources.files("excite.learning") / "data" / "ur5e-knn.excite"))
    with np.load(shipped, allow_pickle=False) as z:
        arrays = {k: np.array(z[k]) for k in z.files}
    change(arrays)
    path = tmp_path / "m.excite"
    with path.open("wb") as fh:
        np.savez_compressed(fh, **arrays)
    one_line_error(capsys, ["plan", "--model", str(path), "--q0", Q0], needle)


def test_absurd_or_zero_regressors_are_clear_errors():
    from excite.estimation import estimate_payload
    from excite.exceptions import EstimationError, InvalidValueError

    y = np.random.default_rng(0).normal(size=(60, 10))
    tau = y @ np.arange(1.0, 11.0)
    tau[5] = 1e300  # a 1e300 cell once reached the SDP solver and panicked there
    for method in ("ols", "sdp", "lmi"):
        with pytest.raises(InvalidValueError, match="not torques of an arm"):
            estimate_payload(y, tau, method)
        with pytest.raises(EstimationError, match="Y_L is zero"):
            estimate_payload(np.zeros((60, 10)), np.zeros(60), method)


def test_a_negative_seed_is_a_clear_error_in_every_api_that_takes_one():
    """numpy refuses negative seeds deep inside default_rng; the API says which argument."""
    from excite.demo import run_demo
    from excite.estimation.simulate import simulate_torques
    from excite.exceptions import InvalidValueError
    from excite.learning import Planner
    from excite.rigid_body import InertialParameters
    from excite.robot import load_robot

    model = load_robot("ur5e")
    states = [np.zeros((3, 6))] * 3
    payload = InertialParameters.point_mass(1.0, [0.0, 0.0, 0.05])
    with pytest.raises(InvalidValueError, match="non-negative integer seed"):
        simulate_torques(model, payload, *states, rng=-1)
    with pytest.raises(InvalidValueError, match="non-negative integer seed"):
        Planner.load().random_start(-1)
    with pytest.raises(InvalidValueError, match="seed must be"):
        run_demo(seed=-1)


def test_a_negative_q_tolerance_is_refused_not_blamed_on_the_baseline(tmp_path):
    from excite.estimation import estimate_from_logs
    from excite.exceptions import InvalidValueError
    from excite.robot import load_robot

    with pytest.raises(InvalidValueError, match="q_tolerance must be a positive angle"):
        estimate_from_logs(
            load_robot("ur5e"), tmp_path / "a.csv", tmp_path / "b.csv", q_tolerance=-1
        )


def test_a_log_of_another_tip_link_says_which_to_give(tmp_path, capsys):
    """Same robot name, other hash: when the log names another payload frame, the error says
    to give that tip link (the usual cause: --tip-link forgotten)."""
    from excite.estimation import write_log

    t = np.arange(50) * 0.01
    q = np.zeros((50, 6))
    info = {"robot": "ur5e", "robot_hash": "0123456789abcdef", "payload_frame": "tool0"}
    write_log(tmp_path / "run.csv", t, q, q, info=info)
    one_line_error(
        capsys, ["estimate", "--log", str(tmp_path / "run.csv"), "--robot", "ur5e"],
        "recorded with robot 'ur5e'", "give --tip-link tool0",
    )  # fmt: skip


def test_a_warning_is_a_line_of_the_command_not_a_python_warning(tmp_path, capsys):
    path = tmp_path / "arm.urdf"
    path.write_text(_urdf().replace('<limit lower="-3" upper="3" velocity="2" effort="50"/>', ""))
    assert main(["design", "--robot", str(path), "--q0", "0,0"]) == 2  # two joints: rank < 10
    err = capsys.readouterr().err
    assert "excite design: warning: joints ['j1', 'j2'] have no <limit>" in err
    assert "UserWarning" not in err and ".py:" not in err
    assert (
        err.strip().splitlines()[-1].startswith("excite design: error: robot 'arm': Y_L has rank")
    )


def test_a_start_just_past_a_limit_is_shown_with_the_digits_that_show_it():
    from excite.exceptions import StartConfigurationError
    from excite.robot import check_q0, load_robot

    model = load_robot("ur5e")
    q0 = np.zeros(6)
    q0[2] = model.q_max[2] + 1e-7
    with pytest.raises(StartConfigurationError) as err:
        check_q0(model, q0)
    shown = re.search(
        r"q0\[2\] = (\S+) is outside joint 'joint3' limits \[\S+, (\S+)\]", str(err.value)
    )
    assert shown and float(shown[1]) > float(shown[2]), str(err.value)


def test_write_log_takes_lists_and_refuses_what_read_log_would(tmp_path):
    from excite.estimation import read_log, write_log
    from excite.exceptions import InvalidValueError, ShapeError

    t = [0.01 * k for k in range(30)]
    log = read_log(write_log(tmp_path / "a.csv", t, [[0.1, 0.2]] * 30, [[1.0, 2.0]] * 30))
    assert log.q.shape == (30, 2) and log.info["differentiated"] == "constant"
    with pytest.raises(ShapeError, match="q must have shape"):
        write_log(tmp_path / "b.csv", t, [[0.1, 0.2]] * 29, [[1.0, 2.0]] * 30)
    with pytest.raises(InvalidValueError, match="tau contains NaN"):
        write_log(tmp_path / "b.csv", t, [[0.1, 0.2]] * 30, [[1.0, np.nan]] * 30)
    with pytest.raises(InvalidValueError, match="both dq and ddq"):
        write_log(tmp_path / "b.csv", t, [[0.1, 0.2]] * 30, [[1.0, 2.0]] * 30, dq=[[0, 0]] * 30)
    assert not (tmp_path / "b.csv").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["design", "--q0", Q0, "--plot", "{dir}"],
        ["plan", "--q0", Q0, "--view", "{dir}"],
        ["simulate", "--q0", Q0, "--out", "{dir}"],
        ["dataset", "-n", "2", "--out", "{dir}"],
    ],
    ids=["design-plot", "plan-view", "simulate-out", "dataset-out"],
)
def test_an_output_file_that_is_a_folder_is_refused_before_any_work(tmp_path, capsys, argv):
    """Found only when writing, after the solve, it had printed the result and then failed."""
    argv = [a.replace("{dir}", str(tmp_path)) for a in argv]
    one_line_error(capsys, argv, "is a folder: give a file name")
    assert list(tmp_path.iterdir()) == []  # nothing written into it


@pytest.mark.parametrize(
    "argv",
    [
        ["design", "--q0", Q0, "--plot", "{file}/p.png"],
        ["plan", "--q0", Q0, "--out", "{file}/sub/t.csv"],
        ["simulate", "--q0", Q0, "--out", "{file}/s.csv"],
        ["dataset", "-n", "2", "--out", "{file}/d.sqlite"],
        ["demo", "--out", "{file}/figures"],
    ],
    ids=["design-plot", "plan-out", "simulate-out", "dataset-out", "demo-out"],
)
def test_an_output_under_a_file_is_refused_before_any_work(tmp_path, capsys, argv):
    """mkdir's bare 'File exists' named neither the option nor the file in the way."""
    blocker = tmp_path / "p.jpg"
    blocker.write_text("x")
    argv = [a.replace("{file}", str(blocker)) for a in argv]
    one_line_error(capsys, argv, f"{blocker} is a file, not a folder")
    assert list(tmp_path.iterdir()) == [blocker] and blocker.read_text() == "x"


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["plan", "--q0", Q0, "--model", "{dir}"], "model file {dir} is a folder, not a file"),
        (["estimate", "--robot", "ur5e", "--log", "{dir}"], "log file {dir} is a folder"),
        (["design", "--robot", "{dir}", "--q0", Q0], "URDF file {dir} is a folder"),
        (["dataset", "info", "{dir}"], "data-set file {dir} is a folder"),
    ],
    ids=["model", "log", "urdf", "dataset"],
)
def test_a_folder_given_as_an_input_file_is_named_as_a_folder(tmp_path, capsys, argv, needle):
    """It said 'not found' of a folder that is there."""
    argv = [a.replace("{dir}", str(tmp_path)) for a in argv]
    one_line_error(capsys, argv, needle.replace("{dir}", str(tmp_path)))


def test_a_store_of_an_earlier_version_keeps_its_name_when_resumed(store, tmp_path):
    """The suffix check is for new files: an existing store under any name still resumes."""
    old = tmp_path / "d.csv"
    shutil.copy(store, old)
    argv = ["dataset", "-n", "6", "--starts", "1", "--workers", "1", "--out", str(old)]
    assert main(argv) == 0
    with DatasetStore.open(old) as resumed:
        assert resumed.count() == 6


def test_demo_out_that_is_a_file_is_refused_before_planning(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    one_line_error(capsys, ["demo", "--out", str(tmp_path / "afile")], "is a file: give a folder")
    argv = ["reproduce", "--quick", "--out", str(tmp_path / "afile")]  # it failed at its 1st write
    one_line_error(capsys, argv, "is a file: give a folder")


def test_reproduce_reuses_a_data_set_without_growing_it(tmp_path, capsys):
    """--data is reused, never grown: a set with fewer start configurations than --n is refused
    (it had been solved on to n, changing the user's file)."""
    from excite.dataset import PAPER_REGION, generate
    from excite.excitation import SolverSettings
    from excite.robot import load_robot
    from excite.trajectory import Limits

    path = tmp_path / "small.sqlite"
    solver = SolverSettings(starts=1)
    generate(load_robot("ur5e"), 3, path, 0, limits=Limits.paper(), solver=solver, region=PAPER_REGION,
             workers=1).close()  # fmt: skip
    before = path.read_bytes()
    argv = ["reproduce", "--data", str(path), "--n", "5", "--out", str(tmp_path / "r")]
    one_line_error(capsys, argv, "holds 3 start configurations, fewer than n = 5", "--n 3")
    assert path.read_bytes() == before


def test_a_negative_value_is_read_as_the_value_of_any_long_option():
    """'--region -1,1' and '--floor -0.5' were read as unknown options (only --q0 and
    --tool-frame were joined)."""
    from excite.cli import _join_negative_values, build_parser

    argv = ["dataset", "--region", "-1,1", "--floor", "-0.5", "-n", "-3", "--out", "x.sqlite"]
    args = build_parser().parse_args(_join_negative_values(argv))
    assert args.region == [-1.0, 1.0] and args.floor == -0.5 and args.n == -3
    assert _join_negative_values(["plan", "--", "-1"]) == ["plan", "--", "-1"]


def test_a_small_arm_is_told_about_the_payload_sphere_and_the_clearance(tmp_path, capsys):
    """On a 5 cm arm the default 0.1 m payload sphere always cuts the floor: the error blamed
    'the environment placed through the arm'; `regressor` had no option to get past it."""
    urdf = str(small_arm_urdf(tmp_path / "small.urdf"))
    q0 = "0.3,0.3,0.3,0.3,0.3,0.3"
    line = one_line_error(capsys, ["design", "--robot", urdf, "--q0", q0], "'payload'")
    assert "give a smaller --payload-size" in line and "placed through the arm" not in line
    one_line_error(capsys, ["regressor", "--robot", urdf, "--q0", q0], "--payload-size")
    small = ["--payload-size", "0.005"]
    assert main(["design", "--robot", urdf, "--q0", q0, *small]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after a note on unchecked pairs
    assert last.startswith("excite design: error: q0 is in collision") and "(--clearance)" in last
    argv = ["regressor", "--robot", urdf, "--q0", q0, *small, "--clearance", "0.001"]
    assert main(argv) == 0 and "rank 10" in capsys.readouterr().out


def test_a_design_at_the_iteration_cap_says_what_to_do(capsys):
    argv = ["design", "--q0", Q0, "--starts", "1", "--max-iterations", "1"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "status = not_converged" in out
    assert "stopped at the iteration cap (1)" in err and "--max-iterations" in err
