"""A full disk, simulated: each command runs in a child process whose file-size limit
(RLIMIT_FSIZE, with SIGXFSZ ignored so that a write fails with EFBIG as on a full disk) is below
what it must write. Every one must end with a one-line error and exit code 2, leave an existing
output byte for byte as it was, and leave no temporary file behind; a data set interrupted that
way keeps its stored rows and is completed by a resume, without duplicates."""

from __future__ import annotations

import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from excite.cli import main
from excite.dataset import DatasetStore

Q0 = "0.1,-0.4,0.3,0,0.2,0"
EXCITE = [sys.executable, "-m", "excite.cli"]


def _limited(limit_bytes: int):
    def setup() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return setup


def run_on_a_full_disk(argv: list[str], limit_bytes: int) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*EXCITE, *argv],
        capture_output=True,
        text=True,
        preexec_fn=_limited(limit_bytes),
        timeout=300,
    )


def assert_one_line_error(proc: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def no_temporaries(folder: Path) -> None:
    assert [p.name for p in folder.iterdir() if p.name.endswith(".tmp")] == []


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("faults") / "d.sqlite"
    argv = ["dataset", "-n", "6", "--starts", "1", "--workers", "1", "--out", str(path)]
    assert main(argv) == 0
    return path


@pytest.mark.slow
def test_a_model_write_that_fails_keeps_the_old_model(store, tmp_path):
    model = tmp_path / "m.excite"
    assert main(["train", str(store), "--model", "knn", "--out", str(model)]) == 0
    before = model.read_bytes()
    proc = run_on_a_full_disk(["train", str(store), "--model", "gp", "--out", str(model)], 4096)
    assert_one_line_error(proc, "cannot write", str(model))
    assert model.read_bytes() == before
    no_temporaries(tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize(
    "option, name",
    [("--out", "run.csv"), ("--plot", "plot.png")],
    ids=["log", "plot"],
)
def test_simulate_outputs_that_fail_leave_nothing_half_written(tmp_path, option, name):
    target = tmp_path / name
    target.write_bytes(b"previous contents")
    argv = ["simulate", "--q0", Q0, "--rate", "500", "--out", str(tmp_path / "run.csv")]
    if option == "--plot":
        argv = ["plan", "--q0", Q0, "--plot", str(target)]
    proc = run_on_a_full_disk(argv, 2048)
    assert_one_line_error(proc, "cannot write", name)
    assert target.read_bytes() == b"previous contents"
    no_temporaries(tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["trajectory", "data-set export"])
def test_an_export_that_fails_leaves_nothing(store, tmp_path, kind):
    out = tmp_path / ("traj.csv" if kind == "trajectory" else "rows.csv")
    argv = ["plan", "--q0", Q0, "--out", str(out)]
    if kind != "trajectory":
        argv = ["dataset", "export", str(store), "--to", str(out)]
    proc = run_on_a_full_disk(argv, 64)
    assert_one_line_error(proc, "cannot write", out.name)
    assert not out.exists()
    no_temporaries(tmp_path)


@pytest.mark.slow
def test_a_data_set_run_out_of_disk_keeps_its_rows_and_resumes(store, tmp_path):
    path = tmp_path / "full.sqlite"
    shutil.copyfile(store, path)
    size = path.stat().st_size
    argv = ["dataset", "-n", "40", "--starts", "1", "--workers", "1", "--out", str(path)]
    proc = run_on_a_full_disk(argv, size + 8192)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    with DatasetStore.open(path) as partial:
        stored = partial.arrays(status=None)["idx"]
    assert len(set(stored)) == len(stored) >= 6
    assert main(argv) == 0  # the resume completes it
    with DatasetStore.open(path) as done:
        idx = done.arrays(status=None)["idx"]
    assert sorted(idx) == list(range(40))
