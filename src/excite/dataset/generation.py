"""Training-data generation: sample q0, solve Problem 1 for each, store every result at once.

Work runs on a local process pool (default, all cores, numeric libraries pinned to one thread
per worker) or on a Dask distributed cluster; either way the client writes each finished
instance to the store in its own transaction, and a rerun of the same call resumes. Every
instance is a pure function of (settings, seed, index), so results do not depend on the executor
or the number of workers.
"""

from __future__ import annotations

import os
import signal
import socket
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_seed
from excite.dataset.sampling import Sampler, instance_rng, sample_q0
from excite.dataset.settings import DatasetSettings, check_region_in_limits
from excite.dataset.store import DatasetStore
from excite.exceptions import ExciteError, InvalidValueError, PoorExcitationWarning, StoreError
from excite.excitation.problem import build_problem, collision_checks
from excite.excitation.solver import SolverSettings, design, require_identifiable
from excite.robot import as_robot
from excite.robot.model import RobotModel
from excite.trajectory.constraints import Limits
from excite.trajectory.fourier import Amplitudes, TrajectorySpec

Array = NDArray[np.float64]
DASK_CHUNK = 4  # instances per Dask task
START_HEADROOM = 0.01  # m beyond the clearance a sampled start keeps at rest (at most)
START_PROBES = 1000  # configurations of the start region that measure each pair's room there
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


@dataclass(frozen=True)
class Task:
    """One instance to solve: everything a worker needs, picklable. initial: designs (solver
    vectors) to solve from instead of random starts (``polish``), moved to q0 by the worker."""

    index: int
    q0: Array
    model: RobotModel
    settings: DatasetSettings
    initial: tuple[Array, ...] | None = None


def solve_task(task: Task) -> dict[str, Any]:
    """Solve one instance; errors become a row with status 'error: ...', never an exception."""
    start = time.perf_counter()
    row: dict[str, Any] = {"idx": task.index, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    row.update({f"q0_{i + 1}": float(v) for i, v in enumerate(task.q0)})
    s = task.settings
    try:
        starts: dict[str, Any] = (
            {"rng": instance_rng(s.seed, task.index)}
            if task.initial is None
            else {"initial": _moved_to(task.model, task.q0, s, task.initial), "presolve": False}
        )
        with warnings.catch_warnings():  # a worker's warning would break the progress bar
            warnings.simplefilter("ignore", PoorExcitationWarning)  # (regressor_cond is stored)
            result = design(task.model, task.q0, s.spec, s.limits, s.solver, **starts)
    except Exception as err:  # recorded in the store, not raised: one bad q0 must not stop a run
        if _interrupted(err):  # Ctrl-C inside a numba kernel arrives wrapped in a SystemError
            raise KeyboardInterrupt from err
        row.update(status=f"error: {type(err).__name__}: {err}", time_s=time.perf_counter() - start)
        return row
    row.update(dict(zip(s.amplitude_columns, result.amplitudes.vector.tolist(), strict=True)))
    row.update(
        f=result.f,
        cond=result.cond,
        sigma_min=result.sigma_min,
        status=result.status,
        iterations=result.iterations,
        torque_ratio=result.torque_ratio,
        min_clearance=result.min_clearance,
        regressor_cond=result.regressor_cond,
        time_s=time.perf_counter() - start,
    )
    return row


def _moved_to(
    model: RobotModel, q0: Array, settings: DatasetSettings, designs: tuple[Array, ...]
) -> list[Amplitudes]:
    """Designs (solver vectors, made at other starts) as starts at q0: Remark 2 (the equalities
    at q0, scaled to the boundary of (14)-(16)), then scaled down into the path constraints."""
    s = settings.solver
    problem = build_problem(
        model, q0, settings.spec, settings.limits, s.per_joint, s.criterion, s.column_scale
    )
    moved = [problem.within_path(problem.project(x), 0.02) for x in designs]
    return [problem.feasible.amplitudes(x) for x in moved]


def _interrupted(err: BaseException) -> bool:
    """Whether a KeyboardInterrupt is anywhere in the exception's cause/context chain."""
    seen: BaseException | None = err
    while seen is not None:
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = seen.__cause__ or seen.__context__
    return False


@dataclass
class Progress:
    """Counts passed to the progress callback after each finished instance."""

    total: int
    done: int
    failed: int
    skipped: int
    elapsed: float

    @property
    def rate(self) -> float:
        """Instances per second solved in this run."""
        new = self.done - self.skipped
        return new / self.elapsed if self.elapsed > 0 else 0.0


def _pin_threads() -> None:
    """One thread for every numeric library in this (worker) process."""
    from threadpoolctl import threadpool_limits

    for var in _THREAD_VARS:
        os.environ[var] = "1"
    threadpool_limits(1)


def _die_with(parent: int) -> None:
    """Make this worker end when the parent process ends, however it ends (kill -9 included):
    Linux's parent-death signal, and a watchdog thread wherever that is not available."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, signal.SIGKILL) == 0 and os.getppid() == parent:  # PR_SET_PDEATHSIG
            return
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="excite-parent-watch").start()


def _init_worker(parent: int) -> None:
    """Pool worker set-up: one numeric thread, Ctrl-C and SIGTERM left to the parent (which
    stops the run cleanly) instead of a traceback from every worker, and an end with the
    parent."""
    from excite.excitation import warm

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with(parent)
    _pin_threads()
    warm()


@contextmanager
def _spawn_settings() -> Iterator[None]:
    """While pool workers start: one numeric thread in their environment (read before numpy
    loads there), and SIGINT ignored, a disposition they inherit, so that a Ctrl-C to the
    process group cannot hit a worker still starting up; both restored afterwards."""
    saved = {v: os.environ.get(v) for v in _THREAD_VARS}
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    main = threading.current_thread() is threading.main_thread()
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        yield
    finally:
        if main:
            signal.signal(signal.SIGINT, handler)
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


def _local_results(tasks: list[Task], workers: int) -> Iterator[dict[str, Any]]:
    """Solve tasks on a process pool, yielding rows as they finish (at most 2 per worker queued)."""
    if workers == 1:  # in this process: one BLAS thread while solving, restored afterwards
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            for task in tasks:
                yield solve_task(task)
        return
    import multiprocessing

    pool = ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )
    pending: set[Future[dict[str, Any]]] = set()
    queue = iter(tasks)
    try:
        with _spawn_settings():  # the first 2 * workers submissions start every worker
            for task in queue:
                pending.add(pool.submit(solve_task, task))
                if len(pending) >= 2 * workers:
                    break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(solve_task, nxt))
    finally:  # the workers' current solves are of no use any more: end them now
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5)


# Worker event-loop callbacks that wake up often enough to slow the solves: each wake-up takes
# the GIL from the solving thread. None: stop it (the statistical profiler, which samples every
# thread's stack every 10 ms); a number: its new period in ms. Measured on a lone worker, the
# 20 ms "tick" alone costs these short, Python-heavy solves about 30 %.
_QUIET_CALLBACKS_MS: dict[str, float | None] = {
    "profile": None,
    "profile-cycle": None,
    "tick": 1000.0,
    "memory_monitor": 1000.0,
}


def _prepare_dask_worker(dask_worker: Any) -> dict[str, tuple[float, bool]]:
    """One numeric thread, and quiet event-loop callbacks (``_QUIET_CALLBACKS_MS``) while this
    run uses the worker. Returns what was changed (period in ms, running) for the restore."""
    _pin_threads()
    callbacks = getattr(dask_worker, "periodic_callbacks", {})
    saved = {}
    for key, period in _QUIET_CALLBACKS_MS.items():
        callback = callbacks.get(key)
        if callback is None:
            continue
        saved[key] = (float(callback.callback_time), bool(callback.is_running()))
        if period is None:
            callback.stop()
        else:
            callback.callback_time = period
    return saved


def _restore_dask_worker(dask_worker: Any, saved: dict[str, tuple[float, bool]]) -> None:
    """Undo :func:`_prepare_dask_worker`'s callback changes once the run is over."""
    callbacks = getattr(dask_worker, "periodic_callbacks", {})
    for key, (period, running) in saved.items():
        callback = callbacks.get(key)
        if callback is None:
            continue
        callback.callback_time = period
        if running and not callback.is_running():
            callback.start()


def solve_tasks(tasks: list[Task]) -> list[dict[str, Any]]:
    """:func:`solve_task` for each of a few tasks: one Dask task, one round trip."""
    return [solve_task(task) for task in tasks]


def connect(address: str, timeout_s: float = 10.0) -> Any:
    """A ``distributed.Client`` of the scheduler at ``address``, or a one-line ExciteError when
    it is no Dask scheduler address or none answers within ``timeout_s``."""
    from distributed import Client

    if not isinstance(address, str) or ("://" not in address and ":" not in address):
        raise InvalidValueError(f"not a Dask scheduler address: {address!r} (e.g. tcp://host:8786)")
    # A port that accepts but never completes Dask's handshake can outlast Client's own timeout:
    # connect in a helper thread and give up on it after the timeout.
    result: dict[str, Any] = {}

    def attempt() -> None:
        try:
            result["client"] = Client(address, timeout=timeout_s)
        except Exception as err:  # reported below, in the caller's thread
            result["error"] = err

    thread = threading.Thread(target=attempt, daemon=True, name="excite-dask-connect")
    thread.start()
    thread.join(timeout_s + 2.0)
    if "client" in result:
        return result["client"]
    why = result.get("error")
    detail = f" ({type(why).__name__}: {why})" if why is not None else ""
    raise ExciteError(f"no Dask scheduler answered at {address} within {timeout_s:g} s{detail}")


def _dask_results(tasks: list[Task], scheduler: Any) -> Iterator[dict[str, Any]]:
    """Solve tasks on a Dask cluster (address string or Client), yielding rows as they finish.

    Instances travel ``DASK_CHUNK`` to a Dask task: a solve (~0.1 s) is shorter than Dask's
    per-task overhead likes, and on a small machine the scheduler's share of the cores is taken
    from the workers."""
    from distributed import Client, as_completed

    client = scheduler if isinstance(scheduler, Client) else connect(scheduler)
    saved: dict[str, Any] = {}
    try:
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        saved = client.run(_prepare_dask_worker)
        chunks = (tasks[i : i + DASK_CHUNK] for i in range(0, len(tasks), DASK_CHUNK))
        window = [client.submit(solve_tasks, c, pure=False) for c in islice(chunks, 2 * n_workers)]
        results = as_completed(window)
        for future in results:
            yield from future.result()
            nxt = next(chunks, None)
            if nxt is not None:
                results.add(client.submit(solve_tasks, nxt, pure=False))
    finally:  # also after Ctrl-C or an early close: leave the workers as they were
        for address, changes in saved.items():
            client.run(_restore_dask_worker, workers=[address], on_error="ignore", saved=changes)
        if client is not scheduler:
            client.close()


def check_run_size(n: Any, workers: Any) -> None:
    """InvalidValueError unless n (instances) and workers (None: all cores) are positive
    integers (``generate`` checks them; a caller can check before it prints anything)."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise InvalidValueError(f"n must be a positive integer, got {n!r}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise InvalidValueError(f"workers must be a positive integer, got {workers!r}")


def generate(
    model: RobotModel,
    n: int,
    store: str | Path,
    rng: int | np.random.Generator = 0,
    spec: TrajectorySpec | None = None,
    limits: Limits | None = None,
    solver: SolverSettings | None = None,
    sampler: Sampler = "uniform",
    region: ArrayLike | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    progress: Callable[[Progress], None] | None = None,
) -> DatasetStore:
    """Solve Problem 1 for n start configurations and store every result in ``store`` (SQLite).

    q0 is sampled with ``sampler`` in the start region: one (low, high) pair for all joints (the
    paper: (-pi/4, pi/4), ``PAPER_REGION``) or one per joint, rad; default: from the joint
    limits, leaving room for the motion (``joint_limit_region``). rng: the data set's integer
    seed (or a Generator a seed is drawn from).
    ``workers``: local processes (default: all cores); ``scheduler``: a Dask scheduler address
    ('tcp://host:8786') or ``distributed.Client`` to run on instead. An existing store with the
    same settings is resumed (finished instances are skipped); one with other settings, or a
    polish (:func:`~excite.dataset.polish`), is refused. Returns the open store.
    """
    check_run_size(n, workers)
    model = as_robot(model)
    settings = run_settings(model, rng, spec, limits, solver, sampler, region)
    check_resume(store, settings, n)
    keep = usable_start(settings)  # refuses a region with no room to move, before any file
    with open_run(store, settings, n, scheduler) as (db, client):
        _refuse_polish(db)  # (made since the check above)
        if n > int(db.meta.get("n_requested", 0)):  # a uniform data set may grow on resume
            db.set_meta("n_requested", int(n))
        _solve_into(db, model, settings, int(n), workers, client, progress, keep)
    return db


def run_settings(
    model: RobotModel,
    rng: int | np.random.Generator = 0,
    spec: TrajectorySpec | None = None,
    limits: Limits | None = None,
    solver: SolverSettings | None = None,
    sampler: Sampler = "uniform",
    region: ArrayLike | None = None,
) -> DatasetSettings:
    """The settings of a :func:`generate` run (its arguments, defaults filled in), checked:
    a robot whose payload the designs can identify, a region inside the joint limits."""
    settings = DatasetSettings(
        model,
        spec=TrajectorySpec() if spec is None else spec,
        limits=Limits() if limits is None else limits,
        solver=SolverSettings() if solver is None else solver,
        seed=as_seed(rng),
        sampler=sampler,
        region=region,
    )
    require_identifiable(settings.robot)
    if region is not None:
        check_region_in_limits(settings.robot, settings.box)
    return settings


def check_resume(store: str | Path, settings: DatasetSettings, n: int) -> tuple[int, int]:
    """Refuse an existing ``store`` that a :func:`generate` run of ``settings`` and ``n``
    cannot resume (StoreError: made with other settings, or a polish); a caller can check
    before it prints anything. Returns how many instances the store holds and how many of
    the n asked for are left to solve ((0, n) for a new store)."""
    path = Path(store)
    if not path.exists():
        return 0, int(n)
    with DatasetStore.open(path) as db:
        _refuse_polish(db)
        db.check_settings(settings, n)
        done = sum(1 for i in db.done_indices() if i < n)
        return db.count(), int(n) - done


def _refuse_polish(db: DatasetStore) -> None:
    """StoreError for a polish (its rows are re-solved designs: new rows from random starts
    would mix unpolished designs into it)."""
    origin = db.polished_from
    if origin is None:
        return
    source = origin.get("source") or "its source"
    raise StoreError(
        f"{db.path} is a polish of {source} (made by 'excite dataset polish'): solving instances "
        f"into it would add unpolished designs; solve them into {source} and polish that into a "
        f"new file ('excite dataset polish {source} --out FILE'), or give another --out"
    )


@contextmanager
def open_run(
    store: str | Path, settings: DatasetSettings, n_requested: int, scheduler: Any
) -> Iterator[tuple[DatasetStore, Any]]:
    """The store of a run, created or resumed (``DatasetStore.create_or_resume``), and the Dask
    client of ``scheduler`` (an address is connected here and closed after). The store is left
    open for the caller; on Ctrl-C or a worker crash it is closed (what is stored stays) and the
    error goes on."""
    client = connect(scheduler) if isinstance(scheduler, str) else scheduler
    try:
        db = DatasetStore.create_or_resume(store, settings, n_requested)
        try:
            yield db, client
        except BaseException:  # what is stored stays; release the file
            db.close()
            raise
    finally:
        if client is not scheduler:
            client.close()


def usable_start(settings: DatasetSettings) -> Callable[[Array], NDArray[np.bool_]] | None:
    """The start filter of a data set: q0 (m, n) -> whether every pair its limits keep apart
    is, at rest there, the clearance plus :data:`START_HEADROOM` apart, or plus half the room
    the pair has anywhere in the start region where that is less (None: collisions are not
    checked). From a start just clear of an obstacle hardly any motion is allowed (with shared
    amplitudes every joint moves both ways), so its design fails rank-deficient and teaches a
    model nothing; the planner still plans from such starts. The room is measured on
    :data:`START_PROBES` configurations of the region; if none of them passes, the region is
    refused, naming the pair that blocks most often."""
    collision = collision_checks(settings.robot, settings.limits)
    if collision is None:
        return None
    box = settings.box
    probes = np.random.default_rng(0).uniform(box[:, 0], box[:, 1], (START_PROBES, len(box)))
    distances = collision.distances(probes, False)[0]  # (probes, P)
    room = distances.max(axis=0, initial=-np.inf) - collision.clearance
    required = collision.clearance + np.clip(0.5 * room, 0.0, START_HEADROOM)
    blocked = distances < required
    if len(required) and blocked.any(axis=1).all():
        p = int(np.argmax(blocked.sum(axis=0)))
        first, second = collision.pairs[p]
        raise InvalidValueError(
            f"no start in the region has room to move: {first!r} and {second!r} are closer than "
            f"{1e3 * required[p]:.3g} mm (the clearance {1e3 * collision.clearance:.3g} mm and "
            f"some headroom) in {blocked[:, p].mean():.0%} of {START_PROBES} starts drawn there; "
            "give a smaller clearance or payload size (--clearance, --payload-size), another "
            "region, or no collision checks"
        )

    def keep(q: Array) -> NDArray[np.bool_]:
        return np.asarray(np.all(collision.distances(q, False)[0] >= required, axis=-1))

    return keep


def _solve_into(
    db: DatasetStore,
    model: RobotModel,
    settings: DatasetSettings,
    n: int,
    workers: int | None,
    scheduler: Any,
    progress: Callable[[Progress], None] | None,
    keep: Callable[[Array], NDArray[np.bool_]] | None,
) -> None:
    """Solve the instances of ``db`` below index n that are not done yet, writing each at once;
    keep: the start filter (:func:`usable_start`)."""
    box = settings.box
    q0 = sample_q0(n, box[:, 0], box[:, 1], settings.seed, settings.sampler, keep)
    done = db.done_indices()
    todo = [Task(i, q0[i], model, settings) for i in range(n) if i not in done]
    skipped = sum(1 for i in done if i < n)
    failed = sum(
        c for s, c in db.status_counts().items() if s != "ok" and not s.startswith("error:")
    )
    state = Progress(total=n, done=skipped, failed=failed, skipped=skipped, elapsed=0.0)
    run_tasks(db, todo, state, workers, scheduler, progress)


def run_tasks(
    db: DatasetStore,
    todo: list[Task],
    state: Progress,
    workers: int | None,
    scheduler: Any,
    progress: Callable[[Progress], None] | None,
    keep: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
) -> None:
    """Solve ``todo`` on the local pool (``workers``, default all cores) or a Dask
    ``scheduler``, writing each row at once (``keep(row)``: the row to write instead, if
    given) and counting it in ``state``."""
    start = time.perf_counter()
    if progress:
        progress(state)
    if scheduler is not None:
        rows = _dask_results(todo, scheduler)
    else:
        rows = _local_results(todo, workers or os.cpu_count() or 1)
    try:
        for row in rows:
            row = row if keep is None else keep(row)
            db.write(row)
            state.done += 1
            state.failed += row["status"] != "ok"
            state.elapsed = time.perf_counter() - start
            if progress:
                progress(state)
    finally:
        close = getattr(rows, "close", None)
        if close:
            close()
