"""Training-data generation (``excite.dataset`` and ``excite dataset``): stored columns and
feasibility, reproducibility across executors and worker counts, resume, crash safety (kill -9
and Ctrl-C), Dask, refusal of foreign or mismatched stores, export, ``info`` and failed instances.

Every solve uses 2 starts (about 25 ms an instance on the UR5e) and small n; processes are only
spawned where the test is about them (a 2-worker pool, a 2-worker Dask LocalCluster, the CLI).
"""

from __future__ import annotations

import csv
import dataclasses
import importlib
import json
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import excite
from conftest import LIMITS_BEFORE_TORQUE_CONSTRAINTS
from excite.cli import main
from excite.dataset import (
    DatasetSettings,
    DatasetStore,
    Progress,
    generate,
    joint_limit_region,
    polish,
    sample_q0,
)
from excite.dataset.generation import Task, solve_task, usable_start
from excite.dynamics import payload_regressor
from excite.exceptions import ExciteError, InvalidValueError, StoreError
from excite.excitation import SolverSettings, build_problem
from excite.robot import load_robot
from excite.trajectory import (
    Amplitudes,
    FourierTrajectory,
    Limits,
    TrajectorySpec,
    constraint_violation,
    joint_bounds,
    peak_torque_ratio,
)

SOLVER = SolverSettings(starts=2)
N_REF = 10  # reference data set: seed 0, n = 10, in-process (workers=1)
N_CLI = 30  # kill -9 / Ctrl-C data set: seed 3, n = 30
REGION = np.pi / 4
# numeric results that must not depend on executor, worker count or resume (time_s does)
RESULT_KEYS = ("idx", "q0", "amplitudes", "f", "cond", "sigma_min", "iterations", "status")
HOST = socket.gethostname()


# ------------------------------------------------------------------------------ helpers


def assert_same_results(
    a: dict[str, np.ndarray], b: dict[str, np.ndarray], rows: Any = slice(None)
) -> None:
    """Bitwise-equal results; ``rows`` selects from ``b`` (a prefix or an index array)."""
    for key in RESULT_KEYS:
        assert np.array_equal(a[key], b[key][rows]), key


def read_rows(path: Path) -> dict[int, tuple[Any, ...]]:
    """All rows of table ``instances`` by idx, read-only; {} while the file or table is not there
    yet or the database is locked."""
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=0.2)
    except sqlite3.Error:
        return {}
    try:
        return {int(r[0]): tuple(r) for r in db.execute("SELECT * FROM instances ORDER BY idx")}
    except sqlite3.Error:  # missing table, 'database is locked', file being created
        return {}
    finally:
        db.close()


def cli_command(out: Path, n: int = N_CLI, seed: int = 3, workers: int = 1) -> list[str]:
    args = f"dataset --robot ur5e -n {n} --starts 2 --workers {workers} --seed {seed} --out".split()
    return [sys.executable, "-m", "excite.cli", *args, str(out)]


def start_cli_and_wait_for_rows(out: Path, rows: int, workers: int = 1) -> subprocess.Popen[str]:
    """Start the CLI in its own process group; return once ``rows`` instances are stored.
    It starts with SIGINT at its default, as from a terminal, also where this process ignores
    it (a shell's background job): a child would inherit that, and Python then never raises
    KeyboardInterrupt."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(
            cli_command(out, workers=workers),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + 90
    while len(read_rows(out)) < rows:
        if proc.poll() is not None:
            stdout, stderr = proc.communicate()
            pytest.fail(f"CLI ended (rc {proc.returncode}) before {rows} rows:\n{stdout}\n{stderr}")
        if time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            pytest.fail(f"fewer than {rows} rows after 90 s")
        time.sleep(0.005)
    return proc


def generate_recorded(
    model: Any, n: int, path: Path, rng: int, **kwargs: Any
) -> tuple[DatasetStore, list[Progress]]:
    """generate(model, n, path, rng=rng, solver=SOLVER, workers=1, **kwargs) and a copy of every
    progress report it made."""
    calls: list[Progress] = []
    store = generate(
        model,
        n,
        path,
        rng=rng,
        progress=lambda p: calls.append(dataclasses.replace(p)),
        **{"solver": SOLVER, "workers": 1, **kwargs},
    )
    return store, calls


def fail_design_at(monkeypatch: pytest.MonkeyPatch, index: int, fail: Any) -> np.ndarray:
    """Make generation's design() call ``fail()`` (which raises) for the q0 of instance ``index``
    of a seed-0 run; return that q0."""
    import excite.dataset.generation as generation

    real_design = generation.design
    low, high = joint_limit_region(load_robot("ur5e"), Limits()).T  # the default region
    bad_q0 = sample_q0(index + 1, low, high, 0)[index]

    def design(model_: Any, q0: np.ndarray, *args: Any, **kwargs: Any) -> Any:
        if np.array_equal(q0, bad_q0):
            fail()
        return real_design(model_, q0, *args, **kwargs)

    monkeypatch.setattr(generation, "design", design)
    return bad_q0


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """main(argv) must exit 2 with exactly one line on stderr and no traceback."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("excite dataset: error: ")
    return lines[0]


def flat(text: str) -> str:
    """Rich wraps long lines at 80 columns when not on a terminal: join everything back up."""
    return " ".join(text.split())


# ------------------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module", autouse=True)
def _restore_thread_settings():
    """generate(workers=1) solves in the calling process on one BLAS thread; it once left the
    caller pinned (and OMP_NUM_THREADS & co. set). Restore both after this module regardless,
    so later test files are unaffected."""
    saved_env = {
        v: os.environ.get(v)
        for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
    }
    try:
        from threadpoolctl import ThreadpoolController

        saved_pools = [(lib, lib.num_threads) for lib in ThreadpoolController().lib_controllers]
    except ImportError:
        saved_pools = []
    yield
    for var, value in saved_env.items():
        if value is None:
            os.environ.pop(var, None)
        else:
            os.environ[var] = value
    for lib, n in saved_pools:
        lib.set_num_threads(n)


@pytest.fixture(scope="module")
def model():
    return load_robot("ur5e")


@pytest.fixture(scope="module")
def reference(model, tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    """ur5e, n = 10, seed 0, 2 starts, in this process; the store is closed again."""
    path = tmp_path_factory.mktemp("ref") / "ref.sqlite"
    store = generate(model, N_REF, path, rng=0, solver=SOLVER, workers=1)
    try:
        arrays = store.arrays(status=None)
    finally:
        store.close()
    return path, arrays


@pytest.fixture(scope="module")
def reference_seed3(model, tmp_path_factory) -> dict[str, np.ndarray]:
    """An uninterrupted run of what the CLI tests run: n = 30, seed 3, 2 starts."""
    path = tmp_path_factory.mktemp("ref3") / "ref3.sqlite"
    with generate(model, N_CLI, path, rng=3, solver=SOLVER, workers=1) as store:
        return store.arrays(status=None)


@pytest.fixture
def ref_copy(reference, tmp_path) -> Path:
    path = tmp_path / "copy.sqlite"
    shutil.copyfile(reference[0], path)
    return path


# ------------------------------------------------------------------------------ stored rows


def test_every_instance_is_stored_with_all_columns(model, reference):
    path, arrays = reference
    db = sqlite3.connect(path)
    columns = [r[1] for r in db.execute("PRAGMA table_info(instances)")]
    db.close()
    q0_cols = [f"q0_{i}" for i in range(1, 7)]
    amp_cols = ["A_1", "A_2", "A_3", "B_1", "B_2", "B_3"]
    for col in (
        *q0_cols,
        *amp_cols,
        "f",
        "cond",
        "sigma_min",
        "status",
        "iterations",
        "time_s",
        "torque_ratio",
        "worker",
    ):
        assert col in columns, col
    assert arrays["idx"].tolist() == list(range(N_REF))
    assert set(arrays["status"]) == {"ok"}
    assert arrays["q0"].shape == (N_REF, 6) and arrays["amplitudes"].shape == (N_REF, 6)
    assert np.all(np.isfinite(arrays["f"]))
    assert np.all(arrays["cond"] >= 1.0) and np.all(arrays["sigma_min"] > 0.0)
    np.testing.assert_allclose(arrays["f"], arrays["cond"] + 1.0 / arrays["sigma_min"], rtol=1e-12)
    assert np.all(arrays["iterations"] >= 1) and np.all(arrays["time_s"] > 0.0)
    box = joint_limit_region(model, Limits())  # the default region: limits less the q-range
    assert np.all((arrays["q0"] >= box[:, 0]) & (arrays["q0"] <= box[:, 1]))
    assert np.max(np.abs(arrays["q0"])) > REGION  # wider than the paper's box
    # workers=1 solves in the calling process
    assert set(arrays["worker"]) == {f"{HOST}:{os.getpid()}"}


@pytest.mark.slow
def test_a_finished_data_set_is_one_file_that_readers_leave_alone(reference):
    """The writer's close folds the write-ahead log back into the file: a finished data set is
    one file, to copy as it is, and reading it leaves no -wal or -shm file beside it."""
    path = reference[0]
    with DatasetStore.open(path) as store:
        assert len(store.arrays()["idx"]) == N_REF
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]
    db = sqlite3.connect(f"{path.as_uri()}?mode=ro", uri=True)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    db.close()


def test_each_instance_stores_its_worst_torque_ratio(model, reference):
    """The default limits: ddq(0) = 0 and the torques with the rated 5 kg within tau_max; the
    stored ratio is the one numpy inverse dynamics finds on the 20x grid."""
    _, arrays = reference
    assert np.all(arrays["torque_ratio"] <= 1.0) and np.all(arrays["torque_ratio"] > 0.1)
    for q0, x, ratio in zip(
        arrays["q0"], arrays["amplitudes"], arrays["torque_ratio"], strict=True
    ):
        traj = FourierTrajectory(TrajectorySpec(), q0, Amplitudes.from_vector(x, 3))
        assert ratio == pytest.approx(peak_torque_ratio(model, traj, Limits()), rel=1e-9)
        np.testing.assert_allclose(traj.at(0.0)[2], 0.0, atol=1e-12)


def test_stored_amplitudes_satisfy_the_constraints(model, reference):
    _, arrays = reference
    for q0, x in zip(arrays["q0"], arrays["amplitudes"], strict=True):
        amp = Amplitudes.from_vector(x, 3)
        assert (
            constraint_violation(amp, TrajectorySpec(), joint_bounds(model, q0, Limits())) <= 1e-8
        )
        assert np.any(x != 0.0)


def test_in_process_run_leaves_the_callers_thread_settings_alone(model, tmp_path, monkeypatch):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")

    def pools() -> list[tuple[str, int]]:
        return [
            (lib["internal_api"], lib["num_threads"]) for lib in threadpoolctl.threadpool_info()
        ]

    with threadpoolctl.threadpool_limits(2):  # a known state, whatever earlier tests left
        before = pools()
        generate(model, 1, tmp_path / "one.sqlite", rng=0, solver=SOLVER, workers=1).close()
        assert pools() == before
    assert os.environ["OMP_NUM_THREADS"] == os.environ["OPENBLAS_NUM_THREADS"] == "2"


def test_meta_records_the_settings(model, reference):
    with DatasetStore.open(reference[0]) as store:
        meta = store.meta
        assert store.count() == N_REF and store.status_counts() == {"ok": N_REF}
    assert meta["format"] == "excite-dataset" and meta["format_version"] == 5
    settings = store.settings
    assert settings == DatasetSettings.from_meta(meta)
    assert settings.solver == SOLVER and settings.spec == TrajectorySpec() and settings.seed == 0
    assert meta["robot"] == "ur5e" and meta["robot_hash"] == model.content_hash
    assert meta["seed"] == 0 and meta["sampler"] == "uniform" and meta["n_requested"] == N_REF
    assert meta["solver"] == SOLVER.to_dict()
    assert meta["spec"] == TrajectorySpec().to_dict()
    assert Limits.from_dict(meta["limits"]) == Limits()  # the safety settings, and their meaning:
    assert meta["safety"] == {
        "setting": "default",
        "smooth_start": True,
        "torque_payload_kg": 5.0,
        "payload_radius_m": 0.1,
        "min_clearance_m": 0.02,
        "floor_z_m": 0.0,
        "boxes": 0,
        "payload_size_m": 0.1,
        "note": None,
    }
    assert meta["amplitude_columns"] == ["A_1", "A_2", "A_3", "B_1", "B_2", "B_3"]
    np.testing.assert_allclose(meta["region"], joint_limit_region(model, Limits()))
    assert settings.robot.content_hash == model.content_hash  # the robot travels with the data


# ------------------------------------------------------------------------------ reproducibility


@pytest.mark.slow
def test_two_local_workers_give_bitwise_the_same_rows(model, reference, tmp_path):
    with generate(model, N_REF, tmp_path / "w2.sqlite", rng=0, solver=SOLVER, workers=2) as store:
        arrays = store.arrays(status=None)
    assert_same_results(arrays, reference[1])
    workers = set(arrays["worker"])
    assert f"{HOST}:{os.getpid()}" not in workers  # solved in the pool, not here
    assert 1 <= len(workers) <= 2


@pytest.mark.slow
def test_uniform_q0_is_a_prefix_of_a_larger_run(model, reference, tmp_path):
    low, high = joint_limit_region(model, Limits()).T
    np.testing.assert_array_equal(sample_q0(4, low, high, 0), sample_q0(6, low, high, 0)[:4])
    with generate(model, 4, tmp_path / "n4.sqlite", rng=0, solver=SOLVER, workers=1) as store:
        arrays = store.arrays(status=None)
    assert_same_results(arrays, reference[1], slice(0, 4))
    assert not np.array_equal(sample_q0(4, low, high, 1), sample_q0(4, low, high, 0))


@pytest.mark.slow
@pytest.mark.parametrize("sampler", ["sobol", "lhs"])
def test_sobol_and_lhs_stay_in_the_region_and_are_reproducible(model, sampler, tmp_path):
    low, high = np.full(6, -REGION), np.full(6, REGION)
    q = sample_q0(64, low, high, 7, sampler)
    assert q.shape == (64, 6)
    assert np.all(q >= low) and np.all(q <= high)
    np.testing.assert_array_equal(q, sample_q0(64, low, high, 7, sampler))
    assert not np.array_equal(q, sample_q0(64, low, high, 8, sampler))
    if sampler == "lhs":  # one point in each of the 64 strata of every coordinate
        strata = np.floor((q - low) / (high - low) * 64).astype(int)
        assert all(sorted(strata[:, j]) == list(range(64)) for j in range(6))
    path = tmp_path / f"{sampler}.sqlite"
    region = (-REGION, REGION)
    with generate(
        model, 4, path, 7, solver=SOLVER, sampler=sampler, region=region, workers=1
    ) as store:
        arrays = store.arrays(status=None)
        assert store.meta["sampler"] == sampler
    keep = usable_start(DatasetSettings.from_meta(store.meta))  # starts in collision: redrawn
    np.testing.assert_array_equal(arrays["q0"], sample_q0(4, low, high, 7, sampler, keep))
    # these samplers depend on n, so a store is only resumed with the same n
    with pytest.raises(StoreError, match="other settings"):
        generate(model, 8, path, 7, solver=SOLVER, sampler=sampler, region=region, workers=1)


# ------------------------------------------------------------------------------ resume


@pytest.mark.slow
def test_resume_solves_only_the_missing_instances(model, reference, tmp_path):
    path = tmp_path / "resume.sqlite"
    with generate(model, 6, path, rng=0, solver=SOLVER, workers=1) as store:
        first = store.arrays(status=None)
    store, calls = generate_recorded(model, N_REF, path, 0)
    with store:
        final = store.arrays(status=None)
        assert store.count() == N_REF
    assert (calls[0].done, calls[0].skipped, calls[0].total) == (6, 6, N_REF)
    assert len(calls) == 1 + 4  # the start, then one call per newly solved instance
    assert [c.done for c in calls] == [6, 7, 8, 9, 10]
    assert all(c.skipped == 6 and c.failed == 0 for c in calls)
    assert calls[-1].rate > 0.0
    # the first 6 rows were not touched (time_s would differ if they had been solved again)
    assert np.array_equal(final["time_s"][:6], first["time_s"])
    assert_same_results(final, reference[1])
    # resuming a complete store solves nothing
    store, calls = generate_recorded(model, N_REF, path, 0)
    store.close()
    assert [(c.done, c.skipped) for c in calls] == [(N_REF, N_REF)]


def test_resume_with_larger_n_updates_n_requested(model, tmp_path, capsys):
    path = tmp_path / "grow.sqlite"
    generate(model, 2, path, rng=0, solver=SOLVER, workers=1).close()
    with generate(model, 3, path, rng=0, solver=SOLVER, workers=1) as store:
        assert store.meta["n_requested"] == 3
    with DatasetStore.open(path) as store:
        assert store.meta["n_requested"] == 3
    assert main(["dataset", "info", str(path)]) == 0
    assert "3 of 3 instances stored" in flat(capsys.readouterr().out)
    # a smaller n later does not shrink it (the rows are still there)
    generate(model, 2, path, rng=0, solver=SOLVER, workers=1).close()
    with DatasetStore.open(path) as store:
        assert store.meta["n_requested"] == 3 and store.count() == 3


# ------------------------------------------------------------------------------ crash safety


@pytest.mark.slow
def test_kill_9_loses_nothing_and_resume_completes(reference_seed3, tmp_path):
    out = tmp_path / "killed.sqlite"
    proc = start_cli_and_wait_for_rows(out, 5)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    before = read_rows(out)
    assert 5 <= len(before) < N_CLI, "the run finished before the kill; nothing was tested"

    done = subprocess.run(cli_command(out), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    after = read_rows(out)
    assert all(after[i] == row for i, row in before.items())  # none lost, none changed
    db = sqlite3.connect(out)
    try:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert db.execute("SELECT COUNT(*), COUNT(DISTINCT idx) FROM instances").fetchone() == (
            N_CLI,
            N_CLI,
        )
    finally:
        db.close()
    with DatasetStore.open(out) as store:
        arrays = store.arrays(status=None)
    assert arrays["idx"].tolist() == list(range(N_CLI))
    assert_same_results(arrays, reference_seed3)
    # the resumed rows came from another process than the killed one
    killed = {row[-1] for row in before.values()}
    assert len(killed) == 1
    assert killed.isdisjoint(
        w for i, w in zip(arrays["idx"], arrays["worker"], strict=True) if i not in before
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "workers", [1, 2], ids=["1 worker, SIGINT to the CLI", "2 workers, SIGINT to the group"]
)
def test_ctrl_c_exits_130_and_the_store_is_resumable(model, reference_seed3, tmp_path, workers):
    out = tmp_path / "interrupted.sqlite"
    proc = start_cli_and_wait_for_rows(out, 3, workers)
    before = read_rows(out)
    if workers == 1:
        os.kill(proc.pid, signal.SIGINT)
    else:  # what a terminal does: the pool workers get it too
        os.killpg(proc.pid, signal.SIGINT)
    try:
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    # (a Ctrl-C landing inside a numba kernel once came out as 'error: SystemError' rows and an
    # exit code 0; see test_interrupt_inside_a_numba_kernel_stops_the_run)
    assert "error:" not in stdout, stdout
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stdout + stderr
    assert "Traceback" not in stdout + stderr
    after = read_rows(out)
    assert len(after) < N_CLI, "the run finished before the interrupt; nothing was tested"
    assert all(after[i] == row for i, row in before.items())
    assert f"{len(after)} of {N_CLI} instances are safely stored" in flat(stdout + stderr)
    with DatasetStore.open(out) as store:
        partial = store.arrays(status=None)
    assert_same_results(partial, reference_seed3, partial["idx"])
    # resume (same settings as the CLI: default spec, limits, solver with 2 starts)
    store, calls = generate_recorded(model, N_CLI, out, 3)
    with store:
        final = store.arrays(status=None)
    assert calls[0].skipped == len(after) and calls[-1].done == N_CLI
    assert_same_results(final, reference_seed3)


def test_interrupt_inside_a_numba_kernel_stops_the_run(model, tmp_path, monkeypatch):
    """A Ctrl-C that lands while a numba kernel runs surfaces as SystemError ('CPUDispatcher(...)
    returned a result with an exception set', __cause__ KeyboardInterrupt): about 1 in 7
    interrupts around design() (SIGALRM + a raising handler), and about 1 in 5 CLI Ctrl-C runs.
    solve_task once recorded it as an 'error: SystemError' row and went on (interrupt swallowed,
    a bogus failed row stored for good). Made deterministic here: design() for instance 2 raises
    SystemError from KeyboardInterrupt; the run must stop with KeyboardInterrupt, no error row."""

    def interrupted() -> None:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as err:
            raise SystemError(
                "CPUDispatcher(<function payload_regressor_vjp_kernel>) returned a result "
                "with an exception set"
            ) from err

    fail_design_at(monkeypatch, 2, interrupted)
    path = tmp_path / "ki.sqlite"
    with pytest.raises(KeyboardInterrupt):
        generate(model, 4, path, rng=0, solver=SOLVER, workers=1).close()
    with DatasetStore.open(path) as store:
        assert store.status_counts() == {"ok": 2}


# ------------------------------------------------------------------------------ Dask


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
    cluster = client = None
    try:
        cluster = distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        client = distributed.Client(cluster)
        client.wait_for_workers(2, timeout=60)
        yield client
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


@pytest.fixture(scope="module")
def dask_run(model, dask_client, tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    """n = 8 (more than the 2-per-worker submit window) via the Client, seed 0."""
    path = tmp_path_factory.mktemp("dask") / "dask.sqlite"
    with generate(model, 8, path, rng=0, solver=SOLVER, scheduler=dask_client) as store:
        return path, store.arrays(status=None)


@pytest.mark.slow
def test_dask_rows_equal_the_local_pool_rows(model, reference, dask_client, dask_run):
    path, arrays = dask_run
    assert len(arrays["idx"]) >= 1 and np.all(arrays["idx"] < 8)
    assert_same_results(arrays, reference[1], arrays["idx"])  # bitwise
    pids = dask_client.run(os.getpid).values()
    assert set(arrays["worker"]) <= {f"{HOST}:{pid}" for pid in pids}
    # a rerun on the cluster completes the store (whatever the first run left out)
    with generate(model, 8, path, rng=0, solver=SOLVER, scheduler=dask_client) as store:
        assert_same_results(store.arrays(status=None), reference[1], slice(0, 8))


@pytest.mark.slow
def test_dask_run_stores_every_instance(dask_run):
    # the first submit window once used zip(queue, range(2 * n_workers)), which swallowed
    # task 2 * n_workers (idx 4 here); fixed with islice in 211d6a0
    assert dask_run[1]["idx"].tolist() == list(range(8))


@pytest.mark.slow
@pytest.mark.parametrize("chunk", [1, 2, 3])
def test_dask_chunks_of_any_size_give_every_row_once(
    model, reference, dask_client, tmp_path, monkeypatch, chunk
):
    # N_REF = 10 in chunks of 1 or 2 is more than the submit window (2 per worker) holds; 3
    # leaves a short last chunk
    # the module (excite.dataset.generation is the function)
    monkeypatch.setattr(importlib.import_module("excite.dataset.generation"), "DASK_CHUNK", chunk)
    path = tmp_path / f"chunk{chunk}.sqlite"
    with generate(model, N_REF, path, rng=0, solver=SOLVER, scheduler=dask_client) as store:
        arrays = store.arrays(status=None)
    assert arrays["idx"].tolist() == list(range(N_REF))
    assert_same_results(arrays, reference[1], slice(0, N_REF))


def _callback_state(dask_worker) -> dict[str, tuple[float, bool]]:
    callbacks = dask_worker.periodic_callbacks
    return {k: (callbacks[k].callback_time, callbacks[k].is_running()) for k in ("tick", "profile")}


@pytest.mark.slow
def test_dask_workers_are_quiet_during_a_run_and_restored_after(model, dask_client, tmp_path):
    before = dask_client.run(_callback_state)
    during = []

    def progress(p):
        if p.done == 2:
            during.append(dask_client.run(_callback_state))

    generate(
        model,
        3,
        tmp_path / "q.sqlite",
        rng=0,
        solver=SOLVER,
        scheduler=dask_client,
        progress=progress,
    ).close()
    assert during and all(
        state["tick"][0] == 1000.0 and not state["profile"][1] for state in during[0].values()
    )
    assert dask_client.run(_callback_state) == before
    assert all(state["profile"][1] for state in before.values())


@pytest.mark.slow
def test_dask_scheduler_address(model, reference, dask_client, tmp_path):
    address = dask_client.scheduler.address
    with generate(
        model, 4, tmp_path / "addr.sqlite", rng=0, solver=SOLVER, scheduler=address
    ) as store:
        arrays = store.arrays(status=None)
    assert_same_results(arrays, reference[1], slice(0, 4))
    pids = dask_client.run(os.getpid).values()
    assert set(arrays["worker"]) <= {f"{HOST}:{pid}" for pid in pids}


@pytest.mark.slow
def test_dask_workers_are_restored_after_an_interrupted_run(model, dask_client, tmp_path):
    before = dask_client.run(_callback_state)

    def progress(p):
        if p.done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate(
            model,
            12,
            tmp_path / "i.sqlite",
            rng=0,
            solver=SOLVER,
            scheduler=dask_client,
            progress=progress,
        )
    assert dask_client.run(_callback_state) == before


# ------------------------------------------------------------------------------ refusal


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"solver": SolverSettings(starts=3)}, "solver.starts: file has 2, run has 3"),
        ({"rng": 1}, "seed: file has 0, run has 1"),
        ({"robot": "puma560"}, "it was made for robot 'ur5e' (hash"),
        ({"spec": TrajectorySpec(n_harmonics=4)}, "spec.n_harmonics: file has 3, run has 4"),
        ({"limits": Limits(ddq_max=3.0)}, "limits.ddq_max: file has 4.0, run has 3.0"),
    ],
    ids=["starts", "seed", "robot", "spec", "limits"],
)
def test_store_with_other_settings_is_refused(model, ref_copy, change, key):
    """The error names each setting that differs, nested ones by their own key, with both
    values (and for another robot what differs in it)."""
    kwargs: dict[str, Any] = {"rng": 0, "solver": SOLVER, "workers": 1, **change}
    robot = load_robot(kwargs.pop("robot")) if "robot" in kwargs else model
    with pytest.raises(StoreError, match="other settings") as err:
        generate(robot, N_REF, ref_copy, **kwargs)
    assert key in str(err.value), str(err.value)
    with DatasetStore.open(ref_copy) as store:  # untouched
        assert store.count() == N_REF and store.meta["seed"] == 0


def test_cli_refuses_other_settings(ref_copy, capsys):
    line = one_line_error(
        capsys,
        [
            "dataset",
            "-n",
            "10",
            "--starts",
            "3",
            "--seed",
            "0",
            "--workers",
            "1",
            "--out",
            str(ref_copy),
        ],
    )
    assert "other settings" in line


def test_cli_refuses_other_settings_before_any_banner_or_progress_bar(ref_copy, capsys):
    """The store's settings are checked first: no banner, no (empty) progress bar, exit 2."""
    argv = f"dataset -n 10 --starts 3 --seed 0 --workers 1 --out {ref_copy}".split()
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert out == "", out  # neither 'ur5e: 10 instances, ...' nor a bar
    assert err.startswith("excite dataset: error: ") and "other settings" in err
    assert len(err.strip().splitlines()) == 1, err
    with DatasetStore.open(ref_copy) as store:  # untouched
        assert store.count() == N_REF


def test_cli_on_a_store_holding_more_than_asked_says_so(ref_copy, capsys):
    """-n 4 on a store of 10: nothing to solve, said plainly (not just 'ok 10'), exit 0."""
    code = main(f"dataset -n 4 --starts 2 --seed 0 --workers 1 --out {ref_copy}".split())
    out, err = capsys.readouterr()
    assert code == 0, (out, err)
    assert f"{ref_copy} already holds {N_REF} instances (asked for 4): nothing to do" in out
    assert "done in" not in out and err == ""
    with DatasetStore.open(ref_copy) as store:
        assert store.count() == N_REF and store.meta["n_requested"] == N_REF


def _as_polish(path: Path, source: str = "ref.sqlite") -> None:
    """Mark a data set as a polish of ``source``, as ``polish`` does when it creates one."""
    with DatasetStore.open(path, writable=True) as store:
        store.set_meta("polished_from", {"source": source, "neighbours": 2})


def test_a_polish_is_not_resumed_by_dataset_and_info_says_what_it_polishes(model, ref_copy, capsys):
    """New rows from random starts would mix unpolished designs into a polish: refused (by
    the library and by the CLI), naming the polish command; info says
    what the store is a polish of."""
    _as_polish(ref_copy)
    with pytest.raises(StoreError, match=r"is a polish of ref\.sqlite") as err:
        generate(model, N_REF + 2, ref_copy, rng=0, solver=SOLVER, workers=1)
    assert "'excite dataset polish ref.sqlite --out FILE'" in str(err.value)
    argv = f"dataset -n {N_REF + 2} --starts 2 --seed 0 --workers 1 --out {ref_copy}".split()
    line = one_line_error(capsys, argv)
    assert f"{ref_copy} is a polish of ref.sqlite" in line and "excite dataset polish" in line
    with DatasetStore.open(ref_copy) as store:  # untouched
        assert store.count() == N_REF
    assert main(["dataset", "info", str(ref_copy)]) == 0
    out = flat(capsys.readouterr().out)
    assert "a polish of ref.sqlite (excite dataset polish, 2 neighbours)" in out, out


def _random_bytes(path: Path, good: Path) -> None:
    path.write_bytes(np.random.default_rng(0).bytes(8192))


def _other_sqlite(path: Path, good: Path) -> None:
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE things (x INTEGER)")
    db.commit()
    db.close()


def _other_format_version(path: Path, good: Path) -> None:
    shutil.copyfile(good, path)
    db = sqlite3.connect(path)
    db.execute("UPDATE meta SET value = ? WHERE key = 'format_version'", (json.dumps(99),))
    db.commit()
    db.close()


def _other_format(path: Path, good: Path) -> None:
    shutil.copyfile(good, path)
    db = sqlite3.connect(path)
    db.execute("UPDATE meta SET value = ? WHERE key = 'format'", (json.dumps("something-else"),))
    db.commit()
    db.close()


def _empty_file(path: Path, good: Path) -> None:
    path.write_bytes(b"")


def _missing(path: Path, good: Path) -> None:
    pass


BAD_FILES = [
    (_random_bytes, "not a readable data-set file|not an excite data set"),
    (_empty_file, "not an excite data set"),
    (_other_sqlite, "not an excite data set"),
    (_other_format_version, "made by another version of excite .data-set format version 99"),
    (_other_format, "not an excite data set"),
    (_missing, "not found"),
]


@pytest.mark.parametrize(("make", "message"), BAD_FILES, ids=[m.__name__[1:] for m, _ in BAD_FILES])
def test_corrupt_or_foreign_file_is_refused(model, reference, tmp_path, capsys, make, message):
    bad = tmp_path / "bad.sqlite"
    make(bad, reference[0])
    with pytest.raises(StoreError, match=message):
        DatasetStore.open(bad)
    if bad.exists():  # generate() must not write into it either
        with pytest.raises(StoreError, match=message):
            generate(model, 2, bad, rng=0, solver=SOLVER, workers=1)
    line = one_line_error(capsys, ["dataset", "info", str(bad)])
    assert re.search(message, line) and str(bad) in line


@pytest.mark.slow
def test_cli_info_on_a_corrupt_file_subprocess(tmp_path):
    bad = tmp_path / "garbage.sqlite"
    _random_bytes(bad, bad)
    proc = subprocess.run(
        [sys.executable, "-m", "excite.cli", "dataset", "info", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert re.search("not a readable data-set file|not an excite data set", lines[0])


def test_foreign_meta_table_is_refused(tmp_path):
    # json.loads of the meta values was unguarded: JSONDecodeError and a CLI traceback
    bad = tmp_path / "foreign.sqlite"
    db = sqlite3.connect(bad)
    db.execute("CREATE TABLE meta (key TEXT, value TEXT)")
    db.execute("INSERT INTO meta VALUES ('format', 'plain text')")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match="not an excite data set"):
        DatasetStore.open(bad)


def test_opening_a_foreign_database_leaves_it_unchanged(tmp_path, capsys):
    # PRAGMA journal_mode=WAL was once set before the file was known to be ours, so even
    # 'dataset info' switched a foreign SQLite database to WAL mode for good (and made a
    # 0-byte file a 4096-byte database)
    other = tmp_path / "other.db"
    _other_sqlite(other, other)
    empty = tmp_path / "empty.bin"
    _empty_file(empty, empty)
    for path in (other, empty):
        with pytest.raises(StoreError):
            DatasetStore.open(path)
        one_line_error(capsys, ["dataset", "info", str(path)])
    db = sqlite3.connect(other)
    try:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    finally:
        db.close()
    assert empty.stat().st_size == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.bin", "other.db"]


# ------------------------------------------------------------------------------ export, info


def test_export_npz(reference, tmp_path):
    path, arrays = reference
    with DatasetStore.open(path) as store:
        out = store.export(tmp_path / "data.npz")
        meta = store.meta
    with np.load(out, allow_pickle=False) as data:
        for key in (
            "q0",
            "amplitudes",
            "meta",
            "idx",
            "f",
            "cond",
            "sigma_min",
            "status",
            "worker",
        ):
            assert key in data.files, key
        for key in RESULT_KEYS:
            np.testing.assert_array_equal(data[key], arrays[key])
        assert json.loads(str(data["meta"])) == meta


def test_export_csv(reference, tmp_path):
    path, arrays = reference
    with DatasetStore.open(path) as store:
        out = store.export(tmp_path / "data.csv")
    with out.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0].keys())
    assert header[:7] == ["idx", "q0_1", "q0_2", "q0_3", "q0_4", "q0_5", "q0_6"]
    assert {"A_1", "B_3", "f", "cond", "sigma_min", "status", "worker"} <= set(header)
    assert len(rows) == N_REF
    np.testing.assert_array_equal([float(r["f"]) for r in rows], arrays["f"])  # repr round-trips
    np.testing.assert_array_equal(
        [[float(r[f"q0_{j}"]) for j in range(1, 7)] for r in rows], arrays["q0"]
    )


def test_export_parquet(reference, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow is not installed")
    path, arrays = reference
    with DatasetStore.open(path) as store:
        out = store.export(tmp_path / "data.parquet")
        meta = store.meta
    table = pq.read_table(out)
    assert table.num_rows == N_REF
    assert table.column_names[:2] == ["idx", "q0_1"] and "f" in table.column_names
    np.testing.assert_array_equal(table.column("f").to_numpy(), arrays["f"])
    assert json.loads(table.schema.metadata[b"excite"]) == meta


def test_export_via_cli_and_unknown_format(reference, tmp_path, capsys):
    out = tmp_path / "cli.csv"
    assert main(["dataset", "export", str(reference[0]), "--to", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert out.read_text().splitlines()[0].startswith("idx,q0_1,")
    assert len(out.read_text().splitlines()) == 1 + N_REF
    line = one_line_error(
        capsys, ["dataset", "export", str(reference[0]), "--to", str(tmp_path / "x.xlsx")]
    )
    assert "unknown export format" in line


def test_info_prints_counts_settings_and_f_statistics(reference, capsys):
    path, arrays = reference
    assert main(["dataset", "info", str(path)]) == 0
    out = flat(capsys.readouterr().out)
    assert f"{N_REF} of {N_REF} instances stored" in out
    assert f"ok {N_REF}" in out
    assert "robot ur5e" in out and "seed 0" in out and "sampler uniform" in out
    assert "'starts': 2" in out and "'n_harmonics': 3" in out
    f = arrays["f"]
    assert f"f: min {f.min():.4g}, median {np.median(f):.4g}," in out
    assert f"max {f.max():.4g};" in out
    cond = arrays["regressor_cond"]
    poor = int(np.sum(cond > 100))
    assert f"cond(Y_L): median {np.median(cond):.4g}, {poor} of {N_REF} above 100" in out


def test_each_row_stores_the_cond_of_its_plain_regressor(model, reference):
    """regressor_cond: cond(Y_L) of the design's samples by the pure-numpy regressor."""
    path, arrays = reference
    with DatasetStore.open(path) as store:
        spec, per_joint = store.settings.spec, store.settings.solver.per_joint
    rows = zip(arrays["q0"], arrays["amplitudes"], arrays["regressor_cond"], strict=True)
    for q0, x, cond in rows:
        amplitudes = Amplitudes.from_vector(x, spec.n_harmonics, 6 if per_joint else None)
        q, dq, ddq = FourierTrajectory(spec, q0, amplitudes).samples()
        y = payload_regressor(model, q, dq, ddq, reference=True)
        assert cond == pytest.approx(np.linalg.cond(y), rel=1e-8)


# ------------------------------------------------------------------------------ failures


def test_solve_task_records_an_error_instead_of_raising(model, tmp_path):
    settings = DatasetSettings(model, spec=TrajectorySpec(), limits=Limits(), solver=SOLVER, seed=0)
    task = Task(index=0, q0=np.full(6, 10.0), model=model, settings=settings)
    row = solve_task(task)
    assert row["status"].startswith("error:")
    assert row["idx"] == 0 and row["q0_1"] == 10.0 and row["time_s"] >= 0.0
    assert "f" not in row
    # and such a row can be stored: NaN results, kept in arrays(status=None)
    with DatasetStore.create_or_resume(tmp_path / "err.sqlite", settings, 1) as store:
        store.write(row)
        assert store.count() == 1 and store.arrays()["idx"].size == 0
        arrays = store.arrays(status=None)
    assert np.isnan(arrays["f"][0]) and arrays["status"][0] == row["status"]


def test_a_worker_stores_a_poorly_excited_design_without_warning(model):
    """A worker's warnings would break the progress bar: the design near the floor (cond(Y_L)
    253, see test_design) is stored, its cond with it, and nothing is printed."""
    settings = DatasetSettings(model, spec=TrajectorySpec(), limits=Limits(), solver=SOLVER, seed=0)
    q0 = np.array([-2.32, 0.09, -1.18, -0.99, 1.99, -0.64])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        row = solve_task(Task(index=0, q0=q0, model=model, settings=settings))
    assert row["status"] == "ok" and row["cond"] > 100


@pytest.mark.slow
def test_a_failing_instance_is_stored_and_counted(model, reference, tmp_path, monkeypatch):
    def boom() -> None:
        raise RuntimeError("boom")

    bad_q0 = fail_design_at(monkeypatch, 2, boom)
    store, calls = generate_recorded(model, 4, tmp_path / "fail.sqlite", 0)
    with store:
        counts = store.status_counts()
        everything = store.arrays(status=None)
        ok = store.arrays()
    assert counts == {"ok": 3, "error: RuntimeError: boom": 1}
    assert (calls[-1].done, calls[-1].failed) == (4, 1)
    assert everything["idx"].tolist() == [0, 1, 2, 3]
    assert np.isnan(everything["f"][2]) and np.all(np.isnan(everything["amplitudes"][2]))
    np.testing.assert_array_equal(everything["q0"][2], bad_q0)
    assert ok["idx"].tolist() == [0, 1, 3]
    assert_same_results(ok, reference[1], [0, 1, 3])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n": 0}, "n must be a positive integer"),
        ({"n": 2.5}, "n must be a positive integer"),
        ({"workers": 0}, "workers must be a positive integer"),
        ({"sampler": "halton"}, "unknown sampler"),
        ({"rng": -1}, "non-negative integer seed"),
        ({"rng": "seed"}, "non-negative integer seed"),
    ],
)
def test_invalid_arguments(model, tmp_path, kwargs, match):
    args: dict[str, Any] = {"n": 2, "rng": 0, "solver": SOLVER, "workers": 1, **kwargs}
    with pytest.raises(InvalidValueError, match=match):
        generate(model, store=tmp_path / "x.sqlite", **args)
    assert not (tmp_path / "x.sqlite").exists()


def _as_version_2(path: Path) -> None:
    """Make a store look like one written before format 3: no torque_ratio, min_clearance or
    regressor_cond column, the limits recorded the old way, no safety entry."""
    db = sqlite3.connect(path)
    for column in ("torque_ratio", "min_clearance", "regressor_cond"):
        db.execute(f"ALTER TABLE instances DROP COLUMN {column}")
    old_limits = LIMITS_BEFORE_TORQUE_CONSTRAINTS
    with db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'format_version'", (json.dumps(2),))
        db.execute("UPDATE meta SET value = ? WHERE key = 'limits'", (json.dumps(old_limits),))
        db.execute("DELETE FROM meta WHERE key = 'safety'")
    db.close()


@pytest.mark.slow
def test_a_version_3_store_is_read_and_resumed_in_its_own_layout(model, tmp_path):
    """Format 3: torque ratios but no min_clearance (or regressor_cond) column, limits without collisions (made
    before collisions were avoided): read as such, resumed with those settings only."""
    path = tmp_path / "v3.sqlite"
    limits = Limits(collisions=False)
    generate(model, 2, path, rng=0, limits=limits, solver=SOLVER, workers=1).close()
    db = sqlite3.connect(path)
    db.execute("ALTER TABLE instances DROP COLUMN min_clearance")
    db.execute("ALTER TABLE instances DROP COLUMN regressor_cond")
    record = {k: v for k, v in limits.to_dict().items() if k not in ("collisions", "environment")}
    record.pop("payload_size")
    with db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'format_version'", (json.dumps(3),))
        db.execute("UPDATE meta SET value = ? WHERE key = 'limits'", (json.dumps(record),))
    db.close()
    with DatasetStore.open(path) as store:
        assert store.meta["format_version"] == 3 and store.settings.limits == limits
        old = store.arrays()
        assert np.all(np.isnan(old["min_clearance"])) and np.all(old["torque_ratio"] > 0)
    generate(model, 3, path, rng=0, limits=limits, solver=SOLVER, workers=1).close()
    with DatasetStore.open(path) as store:
        assert store.count() == 3 and store.meta["format_version"] == 3
    with pytest.raises(StoreError, match="other settings"):  # the defaults avoid collisions
        generate(model, 3, path, rng=0, solver=SOLVER, workers=1)


def test_a_version_4_store_is_read_and_resumed_in_its_own_layout(model, ref_copy):
    """Format 4: no regressor_cond column: read as NaN (and dataset info leaves its line out),
    resumed in its own layout."""
    db = sqlite3.connect(ref_copy)
    db.execute("ALTER TABLE instances DROP COLUMN regressor_cond")
    with db:
        db.execute("UPDATE meta SET value = ? WHERE key = 'format_version'", (json.dumps(4),))
    db.close()
    with DatasetStore.open(ref_copy) as store:
        assert store.meta["format_version"] == 4
        assert np.all(np.isnan(store.arrays()["regressor_cond"]))
    generate(model, N_REF + 1, ref_copy, rng=0, solver=SOLVER, workers=1).close()
    with DatasetStore.open(ref_copy) as store:
        assert store.count() == N_REF + 1 and store.meta["format_version"] == 4
        assert np.all(np.isnan(store.arrays()["regressor_cond"]))


def test_a_version_2_store_is_read_and_resumed_in_its_own_layout(model, tmp_path):
    path = tmp_path / "v2.sqlite"
    paper = Limits.paper()
    generate(model, 2, path, rng=0, limits=paper, solver=SOLVER, workers=1).close()
    with DatasetStore.open(path) as store:
        assert np.all(np.isnan(store.arrays()["torque_ratio"]))  # the paper: not checked
        before = store.arrays()
    _as_version_2(path)
    with DatasetStore.open(path) as store:
        assert store.meta["format_version"] == 2 and store.settings.limits == paper
        old = store.arrays()
        assert np.all(np.isnan(old["torque_ratio"]))
        np.testing.assert_array_equal(old["amplitudes"], before["amplitudes"])
    # the same (paper) settings resume it; its rows keep the old layout
    generate(model, 3, path, rng=0, limits=paper, solver=SOLVER, workers=1).close()
    with DatasetStore.open(path) as store:
        assert store.count() == 3 and store.meta["format_version"] == 2
    with pytest.raises(StoreError, match="other settings"):  # the defaults are other settings
        generate(model, 3, path, rng=0, solver=SOLVER, workers=1)


def test_the_default_region_is_the_limits_less_the_motion_and_one_turn_of_wider_ranges(model):
    """A range above pi (limits [3.3, 6.0]) is kept whole, not cut at pi and called too narrow;
    one wider than a turn (UR's +-2 pi, continuous joints) gives the turn nearest [-pi, pi]."""
    q_min, q_max = model.q_min.copy(), model.q_max.copy()
    q_min[:3], q_max[:3] = [3.3, -np.inf, 1.0], [6.0, np.inf, 9.0]
    arm = dataclasses.replace(model, q_min=q_min, q_max=q_max)
    box = joint_limit_region(arm, Limits())
    bar = np.pi / 4
    np.testing.assert_allclose(box[0], [3.3 + bar, 6.0 - bar])
    np.testing.assert_allclose(box[1], [-np.pi, np.pi])
    np.testing.assert_allclose(box[2], [1.0 + bar, 1.0 + bar + 2 * np.pi])  # nearest [-pi, pi]
    np.testing.assert_allclose(box[3], [-np.pi, np.pi])  # UR's +-2 pi
    assert np.all(box[:, 1] - box[:, 0] <= 2 * np.pi + 1e-12)


def test_a_region_outside_the_joint_limits_or_without_room_is_refused_before_any_file(
    model, tmp_path
):
    """Every q0 drawn outside a joint's limits, or where no start keeps the clearance with some
    headroom, would fail one by one: the data set is refused up front, naming the joint or the
    pair, and no store is made."""
    path = tmp_path / "never.sqlite"
    with pytest.raises(InvalidValueError, match=r"region of joint 'joint3', \[0, 5\] rad"):
        generate(model, 2, path, region=(0.0, 5.0), solver=SOLVER, workers=1)
    env = dataclasses.replace(Limits().environment, clearance=0.15)  # the elbow 0.16 m up
    level = [(-0.1, 0.1)] * 6  # the arm stretched out level: the elbow always near the floor
    with (
        pytest.warns(UserWarning, match="not checked"),  # the upper arm can never clear it
        pytest.raises(InvalidValueError, match="no start in the region has room to move: '"),
    ):
        generate(model, 2, path, limits=Limits(environment=env), region=level, solver=SOLVER)
    assert not path.exists()
    env = dataclasses.replace(Limits().environment, floor_z=0.3)  # through the upper arm
    with pytest.raises(InvalidValueError, match="the floor cuts through 'upper_arm'"):
        generate(model, 2, path, limits=Limits(environment=env), solver=SOLVER)
    assert not path.exists()


def test_a_start_keeps_the_headroom_each_pair_can_have_in_the_region(model):
    """The UR5e's wrist 1 and the payload sphere are never more than ~41 mm apart: with a 35 mm
    clearance a fixed 10 mm of headroom (45 mm) would refuse every start; half the pair's room
    is asked instead, so starts pass, each keeping the clearance."""
    env = dataclasses.replace(Limits().environment, clearance=0.035)
    settings = DatasetSettings(model, TrajectorySpec(), Limits(environment=env), SOLVER, 0)
    keep = usable_start(settings)
    box = settings.box
    q = np.random.default_rng(3).uniform(box[:, 0], box[:, 1], (400, 6))
    kept = keep(q)
    assert 0.05 < kept.mean() < 1.0
    from excite.excitation.problem import collision_checks

    checks = collision_checks(model, settings.limits)
    distances = checks.distances(q, False)[0]
    pair = checks.pairs.index(("wrist_1", "payload"))
    assert distances[:, pair].max() < 0.045  # the fixed headroom could never be met
    assert np.all(distances[kept] >= 0.035)


# ------------------------------------------------------------------------------ polish


def test_polish_re_solves_each_design_from_its_neighbours_and_keeps_the_better(
    reference, model, tmp_path
):
    """Every design re-solved from itself and its 3 nearest neighbours' designs: never worse,
    some better, each still feasible and safe at its own start; the rest of each row and the
    settings are the source's; a rerun resumes (nothing to do) and gives the same rows."""
    path, before = reference
    out = tmp_path / "polished.sqlite"
    seen: list[Progress] = []
    with polish(path, out, neighbours=3, workers=1, progress=seen.append) as store:
        after = store.arrays(status=None)
        assert store.meta["polished_from"] == {"source": str(path), "neighbours": 3}
        with DatasetStore.open(path) as source:
            assert store.settings.to_meta() == source.settings.to_meta()
    ok = before["status"] == "ok"
    assert ok.sum() >= 8 and seen[-1].done == seen[-1].total == ok.sum()
    for key in ("idx", "q0", "status"):
        np.testing.assert_array_equal(after[key], before[key])
    assert np.all(after["f"][ok] <= before["f"][ok])
    better = after["f"][ok] < before["f"][ok]
    assert better.any(), after["f"][ok] - before["f"][ok]
    same = ~better
    np.testing.assert_array_equal(after["amplitudes"][ok][same], before["amplitudes"][ok][same])
    settings = store.settings
    for q0, x, f in zip(after["q0"][ok], after["amplitudes"][ok], after["f"][ok], strict=True):
        problem = build_problem(model, q0, settings.spec, settings.limits)
        assert problem.check(x, exact=True).ok
        assert problem.violation(problem.feasible.amplitudes(x)) <= 1e-8
        assert problem.objective.report(x).f == pytest.approx(f, rel=1e-9)
    seen.clear()
    with polish(path, out, neighbours=3, workers=1, progress=seen.append) as again:
        assert_same_results(after, again.arrays(status=None))
    assert seen[-1].skipped == seen[-1].total  # resumed: nothing left to solve


def test_polish_refuses_what_it_cannot_do(reference, ref_copy, tmp_path):
    path, _ = reference
    with pytest.raises(InvalidValueError, match="neighbours must be a positive integer"):
        polish(path, tmp_path / "a.sqlite", neighbours=0)
    with pytest.raises(ExciteError, match="is also an input"):
        polish(path, path)  # would overwrite its own source
    with pytest.raises(StoreError, match="is not a polish"):
        polish(path, ref_copy, workers=1)  # a data set of its own, with the same settings
    one = tmp_path / "one.sqlite"
    generate(load_robot("ur5e"), 1, one, rng=0, solver=SOLVER, workers=1).close()
    with pytest.raises(InvalidValueError, match="at least 2"):
        polish(one, tmp_path / "b.sqlite")


def test_cli_dataset_polish(reference, tmp_path, capsys):
    path, before = reference
    out = tmp_path / "cli.sqlite"
    code = main(
        ["dataset", "polish", str(path), "--out", str(out), "--neighbours", "2", "--workers", "1"]
    )
    text = capsys.readouterr().out
    assert code == 0 and "designs improved" in text, text
    with DatasetStore.open(out) as store:
        assert store.meta["polished_from"]["neighbours"] == 2
        assert np.all(store.arrays()["f"] <= before["f"][before["status"] == "ok"])
    assert main(["dataset", "polish", str(path)]) == 2  # no --out
    bad = ["dataset", "polish", str(path), "--out", str(tmp_path / "x.sqlite"), "--neighbours", "0"]
    assert main(bad) == 2 and "--neighbours must be a positive integer" in capsys.readouterr().err
    assert not (tmp_path / "x.sqlite").exists()


def test_polish_counts_and_keeps_only_designs_improved_beyond_rounding(
    reference, tmp_path, capsys, monkeypatch
):
    """A re-solve that returns the same design, f changed in its last bit, is no improvement
    (it was counted as one, and replaced the design); one better by 1e-6 is."""
    import excite.dataset.generation as generation
    from excite.dataset.polishing import improved

    assert improved([1 - 1e-12, 0.9, -2 - 1e-12, -2.1], [1, 1, -2, -2]).tolist() == [
        False, True, False, True,
    ]  # fmt: skip
    path, before = reference
    with DatasetStore.open(path) as source:
        rows = {int(r[0]): dict(zip(source.columns.all, r, strict=True)) for r in source.rows()}
    ok = [i for i, row in rows.items() if row["status"] == "ok"]

    def same_design(task: Task) -> dict[str, Any]:
        row = {**rows[task.index], "worker": "re-solved"}
        row["f"] = float(np.nextafter(row["f"], -np.inf))  # the same design, rounded otherwise
        if task.index == ok[0]:
            row["f"] -= 1e-6 * abs(row["f"])  # better
        return row

    monkeypatch.setattr(generation, "solve_task", same_design)
    out = tmp_path / "same.sqlite"
    code = main(["dataset", "polish", str(path), "--out", str(out), "--workers", "1"])
    text = flat(capsys.readouterr().out)
    assert code == 0 and f"1 of {len(ok)} designs improved" in text, text
    with DatasetStore.open(out) as store:
        after = store.arrays()
    assert (after["worker"] == "re-solved").tolist() == [i == ok[0] for i in after["idx"]]
    np.testing.assert_array_equal(after["f"][1:], before["f"][before["status"] == "ok"][1:])


def test_polish_neighbours_compare_angles_on_the_circle_and_prismatic_joints_as_they_are():
    """pi - 0.01 and -pi + 0.01 rad are 0.02 rad apart; 3.13 m and -3.13 m are not."""
    from excite.dataset.polishing import _neighbours

    q0 = np.array([[0.0, np.pi - 0.01], [0.0, -np.pi + 0.01], [0.0, 2.0]])
    revolute = _neighbours(q0, np.array([False, False]), 1)
    assert revolute[:, 0].tolist() == [1, 0, 0]
    prismatic = _neighbours(q0, np.array([False, True]), 1)  # joint 2 in m
    assert prismatic[:, 0].tolist() == [2, 2, 0]
    both = _neighbours(q0, np.array([False, False]), 2)
    assert not np.any(both == np.arange(3)[:, None])  # never itself


def test_a_weighted_criterion_polishes_from_its_own_designs(model):
    """Criterion 'friction', per joint (the shipped model's): with presolve=False a design's
    own amplitudes are solved from as they are, so the polished design is never worse (the
    paper criterion's pre-solve would first move it to another optimum)."""
    q0 = np.array([0.2, -0.9, 1.1, -0.4, 0.6, 0.1])
    solver = SolverSettings(starts=1, per_joint=True, criterion="friction")
    first = excite.design(model, q0, solver=solver, rng=0)
    again = excite.design(model, q0, solver=solver, initial=[first.amplitudes], presolve=False)
    assert again.f <= first.f + 1e-9 * abs(first.f)
    assert again.iterations < first.iterations
