"""Benchmark: memory and time of `excite estimate` on long logs (a 200 MB log is estimated in
<= 3x its size in memory, in a time linear in its length).

UR5e, the shipped planner's trajectory from a random start where the arm can rest
(``Planner.random_start``, seed below), ``DEMO_PAYLOAD`` (2 kg), paper noise (1 % of |tau'|
per sample and joint), sampled at 500 Hz over whole periods: t = arange(count) / 500. Two
formats of ``write_log``: positions only (t, q, tau: the estimator differentiates q) at about
40 and 200 MB, and with velocities (t, q, dq, ddq, tau) at about 200 MB (``--quick``: 4 and
20 MB); a log of one period (4 s, the issue's "500 Hz log") gives the fixed part (interpreter,
imports, kernels) and the end-to-end goal (<= 1 s, median of 5 fresh processes). Each log is
estimated by ``excite estimate --log PATH --robot ur5e --json`` in a fresh process, timed by
wall clock and measured by its own peak RSS (``os.wait4``); it must exit with 0 and give the
mass within 1 % of 2 kg. The processes may write bytecode (an installed package has its .pyc
files; this machine's PYTHONDONTWRITEBYTECODE is dropped for them). The one-period log runs once
first to warm the caches (not counted), then 5 times, the others twice (``--quick``: once); wall
and CPU time are the fastest run's, peak RSS the largest.

    python bench/bench_logs.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import _common
import numpy as np

from excite import Planner
from excite.estimation import NoiseModel, simulate_torques, write_log
from excite.estimation.simulate import DEMO_PAYLOAD
from excite.robot import RobotModel, load_robot
from excite.trajectory import FourierTrajectory

SEED = 2026
RATE_HZ = 500.0
NOISE = NoiseModel("paper", 0.01)
MASS_TOLERANCE = 0.01  # relative
CHUNK_PERIODS = 25  # periods simulated at a time
TINY_PERIODS = 1
TINY = "one period (4 s, 2000 rows)"
TINY_RUNS = 5
START_UP_GOAL_S = 1.0  # a fresh `excite estimate` of the 4 s log at 500 Hz
MB = 1e6
# Run argv[2:] (its stdout and stderr are the launcher's), wait for it, and write its wall time,
# CPU time, peak RSS and exit code to argv[1] as JSON.
LAUNCHER = """
import json, os, subprocess, sys, time
t0 = time.perf_counter()
proc = subprocess.Popen(sys.argv[2:])
_, status, usage = os.wait4(proc.pid, 0)
wall = time.perf_counter() - t0
proc.returncode = code = os.waitstatus_to_exitcode(status)
report = {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime, "exit_code": code,
          "peak_rss_mb": usage.ru_maxrss * 1024 / 1e6}  # ru_maxrss: KiB on Linux
with open(sys.argv[1], "w") as fh:
    json.dump(report, fh)
"""


def command() -> list[str]:
    """The `excite` entry point of this interpreter's environment (no shell shim in between)."""
    exe = Path(sys.executable).with_name("excite")
    found = str(exe) if exe.is_file() else shutil.which("excite")
    if found is None:
        raise SystemExit("bench_logs: no `excite` command found (`python -m excite` does not run)")
    return [found]


class Recording:
    """The states and measured torques of one run of ``trajectory``, made period by period up
    to the longest log asked for; every log is a prefix of it."""

    def __init__(self, model: RobotModel, trajectory: FourierTrajectory) -> None:
        self.model, self.trajectory = model, trajectory
        self.per_period = round(trajectory.spec.duration * RATE_HZ)
        self.rng = np.random.default_rng(SEED)
        self.parts: list[tuple[np.ndarray, ...]] = []
        self.periods = 0

    def arrays(self, periods: int) -> tuple[np.ndarray, ...]:
        """t (T,), q, dq, ddq, tau (T, n) of the first ``periods`` periods."""
        while self.periods < periods:
            k = min(CHUNK_PERIODS, periods - self.periods)
            start = self.periods * self.per_period
            t = np.arange(start, start + k * self.per_period) / RATE_HZ
            q, dq, ddq = self.trajectory.at(t)
            tau = simulate_torques(self.model, DEMO_PAYLOAD, q, dq, ddq, NOISE, self.rng).measured
            self.parts.append((t, q, dq, ddq, tau))
            self.periods += k
        count, parts, rows = periods * self.per_period, [], 0
        for part in self.parts:
            if rows >= count:
                break
            parts.append(part)
            rows += len(part[0])
        return tuple(np.concatenate(a)[:count] for a in zip(*parts, strict=True))

    def write(self, path: Path, periods: int, velocities: bool) -> Path:
        t, q, dq, ddq, tau = self.arrays(periods)
        info = {"robot": self.model.name, "robot_hash": self.model.content_hash}
        if velocities:
            return write_log(path, t, q, tau, dq, ddq, info=info)
        return write_log(path, t, q, tau, info=info)


def make_log(
    recording: Recording, path: Path, target_bytes: float, velocities: bool
) -> tuple[int, int]:
    """Write the log of whole periods with at least ``target_bytes``: (periods, bytes)."""
    probe = recording.write(path, 1, velocities).stat().st_size
    periods = max(1, math.ceil(1.02 * target_bytes / probe))  # later times have more digits
    while True:
        size = recording.write(path, periods, velocities).stat().st_size
        if size >= target_bytes:
            return periods, size
        periods = math.ceil(periods * 1.01 * target_bytes / size)


def estimate(exe: list[str], path: Path, tmp: Path) -> dict:
    """One `excite estimate` of ``path`` in a fresh process: wall and CPU time, peak RSS, exit
    code, the estimated mass and the warnings it printed.

    A small launcher process starts it and waits for it (``os.wait4``): a process forked or
    vforked straight from this one would count this process's own peak RSS (the arrays the logs
    were made from) in its ru_maxrss, as Linux carries the parent's high-water mark over fork
    and exec."""
    out, err, report = tmp / "estimate.out", tmp / "estimate.err", tmp / "estimate.json"
    cmd = [*exe, "estimate", "--log", str(path), "--robot", "ur5e", "--json"]
    with out.open("wb") as fo, err.open("wb") as fe:
        launcher = [sys.executable, "-I", "-S", "-c", LAUNCHER, str(report), *cmd]
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        subprocess.run(launcher, stdout=fo, stderr=fe, check=True, env=env)
    measured = json.loads(report.read_text())
    code = measured["exit_code"]
    stderr = err.read_text(errors="replace").strip()
    try:
        mass = float(json.loads(out.read_text())["payload"]["mass"])
    except (ValueError, KeyError, TypeError):
        mass = float("nan")
    ok = code == 0 and abs(mass / DEMO_PAYLOAD.mass - 1) <= MASS_TOLERANCE
    if not ok:
        print(f"  FAILED: exit code {code}, mass {mass}\n{stderr[-2000:]}", flush=True)
    return measured | {
        "mass": mass,
        "ok": ok,
        "stderr": stderr[-2000:] if not ok else "",
        "warnings": [line for line in stderr.splitlines() if "warning:" in line],
    }


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_logs", args, "numpy", "scipy")
    small, big, reps = (4, 20, 1) if args.quick else (40, 200, 2)
    logs = {  # name: (with velocities, target MB; None: the one-period log)
        TINY: (False, None),
        f"positions only, {small} MB": (False, small),
        f"positions only, {big} MB": (False, big),
        f"with velocities, {big} MB": (True, big),
    }
    model = load_robot("ur5e")
    planner = Planner.load(robot=model)
    q0 = planner.random_start(np.random.default_rng(SEED))
    trajectory = planner.plan(q0)
    states = Recording(model, trajectory)
    exe = command()
    results: dict = {"logs": {}}
    with tempfile.TemporaryDirectory(prefix="bench_logs_") as tmp_dir:
        tmp = Path(tmp_dir)
        for k, (name, (velocities, target_mb)) in enumerate(logs.items()):
            path = tmp / f"log{k}.csv"
            if target_mb is None:
                periods = TINY_PERIODS
                size = states.write(path, periods, velocities).stat().st_size
                estimate(exe, path, tmp)  # warm-up: caches, page cache
            else:
                periods, size = make_log(states, path, target_mb * MB, velocities)
            rows = periods * states.per_period
            print(f"{name}: {size / MB:.1f} MB, {rows} rows, {periods} periods", flush=True)
            runs = [estimate(exe, path, tmp) for _ in range(reps if target_mb else TINY_RUNS)]
            for r in runs:
                print(f"  {r['wall_s']:.2f} s, peak RSS {r['peak_rss_mb']:.0f} MB", flush=True)
            path.unlink()
            results["logs"][name] = {
                "velocities": velocities,
                "periods": periods,
                "rows": rows,
                "file_mb": size / MB,
                "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
                "peak_over_file": max(r["peak_rss_mb"] for r in runs) / (size / MB),
                "wall_s": min(r["wall_s"] for r in runs),  # the least disturbed by other load
                "cpu_s": min(r["cpu_s"] for r in runs),
                "ok": all(r["ok"] for r in runs),
                "runs": runs,
            }
    tiny = results["logs"][TINY]
    tiny["wall_median_s"] = float(np.median([r["wall_s"] for r in tiny["runs"]]))
    for entry in results["logs"].values():  # the length-dependent part, start-up subtracted
        extra_rows = entry["rows"] - tiny["rows"]
        net = (entry["wall_s"] - tiny["wall_s"]) / extra_rows if extra_rows else float("nan")
        entry["s_per_million_rows"] = 1e6 * net
        extra_mb = entry["peak_rss_mb"] - tiny["peak_rss_mb"]
        entry["extra_rss_over_file"] = extra_mb / entry["file_mb"]
    settings = {
        "robot": "ur5e",
        "q0": q0.tolist(),
        "seed": SEED,
        "rate_hz": RATE_HZ,
        "noise": NOISE.__dict__,
        "payload_mass": DEMO_PAYLOAD.mass,
        "sizes_mb": [small, big],
        "reps": reps,
        "command": [Path(exe[0]).name, "estimate", "--log", "PATH", "--robot", "ur5e", "--json"],
    }
    return run.write(settings, results, targets(results["logs"], small, big))


def targets(logs: dict, small: int, big: int) -> list[dict]:
    t = _common.target
    small_log, big_log = logs[f"positions only, {small} MB"], logs[f"positions only, {big} MB"]
    velocities, tiny = logs[f"with velocities, {big} MB"], logs[TINY]
    failed = [name for name, entry in logs.items() if not entry["ok"]]

    def memory(what: str, entry: dict) -> dict:
        note = f"{entry['peak_rss_mb']:.0f} MB peak for {entry['file_mb']:.1f} MB"
        name = f"{big} MB {what}: peak RSS <= 3x the file size"
        return t(name, entry["peak_over_file"], "<=", 3, note)

    rates = big_log["s_per_million_rows"], small_log["s_per_million_rows"]
    ratio = rates[0] / rates[1] if min(rates) > 0 else float("nan")  # noise above the signal
    return [
        t(
            "a fresh `excite estimate` of one 4 s period at 500 Hz, end to end (s), median",
            tiny["wall_median_s"],
            "<=",
            START_UP_GOAL_S,
            f"{len(tiny['runs'])} runs, fastest {tiny['wall_s']:.2f} s",
        ),
        memory("position-only log", big_log),
        memory("log with velocities", velocities),
        t(
            f"time linear in length: wall per row, {big} MB / {small} MB position-only log",
            ratio,
            "<=",
            1.3,
            f"{rates[0]:.1f} / {rates[1]:.1f} s per million rows, the one-period log's wall time and "
            "rows subtracted" + ("; one is not positive: no ratio" if math.isnan(ratio) else ""),
        ),
        t(
            "every log: exit code 0 and mass within 1 % of 2 kg (failed logs)",
            len(failed),
            "==",
            0,
            ", ".join(failed),
        ),
    ]


if __name__ == "__main__":
    sys.exit(main())
