"""What every benchmark shares: its options, the git state it ran on, timing, targets, and the
one results layout that bench/report.py reads:

    {"benchmark", "command", "commit", "dirty", "date", "machine", "versions", "settings",
     "results", "targets": [{"name", "goal", "value", "met", "note"}]}

A run from a working tree with changes (tracked, or untracked and not ignored; bench/results/
does not count) is refused with exit code 2 unless ``--allow-dirty`` is given, and the file
then says ``"dirty": true``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import operator
import shlex
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from excite._json import dumps
from excite._provenance import loadavg, machine, versions

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data" / "ur5e-2000-seed0.sqlite"  # made by bench/run_all.sh
OPS = {"<=": operator.le, ">=": operator.ge, "==": operator.eq}


def git_state() -> tuple[str | None, bool]:
    """HEAD's commit and whether the working tree differs from it outside bench/results/."""
    try:
        head, status = (
            subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True, check=True).stdout
            for a in (
                ["rev-parse", "HEAD"],
                ["status", "--porcelain", "--", ".", ":!bench/results"],
            )
        )
        return head.strip(), bool(status.strip())
    except (OSError, subprocess.SubprocessError):
        return None, True


def parser(doc: str) -> argparse.ArgumentParser:
    """The options every benchmark takes; ``doc`` is the script's docstring."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--quick", action="store_true", help="small sizes: checks the script works")
    p.add_argument("--allow-dirty", action="store_true", help="run from a tree with changes")
    p.add_argument("--out", type=Path, help="results file (bench/results/NAME[.dev].json)")
    return p


class Run:
    """One benchmark run: refuses a dirty tree at the start; ``write`` saves the results."""

    def __init__(self, name: str, args: argparse.Namespace, *distributions: str) -> None:
        self.name, self.args, self.distributions = name, args, distributions
        self.t0, self.load = time.perf_counter(), loadavg()
        self.date = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        self.command = shlex.join(["python", f"bench/{Path(sys.argv[0]).name}", *sys.argv[1:]])
        self.git = git_state()
        self._refuse(self.git[1], "has changes")
        # Imported here, and looked up: bench_regressor's timing script imports this module
        # into the trees of older commits too, which predate the warnings.
        import excite.exceptions as errors

        for name in ("SmallMotionWarning", "PoorExcitationWarning"):  # measured instead
            category = getattr(errors, name, None)
            if category is not None:
                warnings.simplefilter("ignore", category)
        print(f"{self.command}: commit {self.git[0]}, load {self.load}", flush=True)

    def _refuse(self, dirty: bool, what: str) -> None:
        if dirty and not self.args.allow_dirty:
            print(
                f"{self.name}: the working tree {what} (git status outside bench/results/); "
                "commit first, or pass --allow-dirty to record a dirty run",
                file=sys.stderr,
            )
            sys.exit(2)

    def write(self, settings: dict[str, Any], results: dict[str, Any], targets: list[dict]) -> int:
        """Write the results file (refused if the tree changed during the run); returns 0."""
        changed = git_state() != self.git
        self._refuse(changed, "changed during the run")
        suffix = ".dev.json" if self.args.quick else ".json"
        path = self.args.out or ROOT / "bench" / "results" / f"{self.name}{suffix}"
        doc = {
            "benchmark": self.name,
            "command": self.command,
            "commit": self.git[0],
            "dirty": self.git[1] or changed,
            "date": self.date,
            "machine": machine(self.load),
            "versions": versions(*self.distributions),
            "settings": {"quick": self.args.quick, **settings},
            "results": {"wall_s": time.perf_counter() - self.t0, **results},
            "targets": targets,
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(dumps(doc, indent=1) + "\n")
        for t in targets:
            print(f"  {'met' if t['met'] else 'NOT MET'}: {t['name']} {t['goal']} ({t['value']})")
        print(f"wrote {path}")
        return 0


def target(name: str, value: Any, op: str, bound: Any, note: str = "") -> dict[str, Any]:
    """One target of the issue, met when ``value op bound`` (op '<=', '>=' or '=='; lists
    element by element; nan never meets it)."""
    values, bounds = (value, bound) if isinstance(value, list) else ([value], [bound])
    met = all(OPS[op](v, b) for v, b in zip(values, bounds, strict=True))
    goal = f"{op} " + " / ".join(map(str, bounds))
    return {"name": name, "goal": goal, "value": value, "met": bool(met), "note": note}


def pct(values: Any, q: float) -> float:
    """q-th percentile of the finite values (nan if there are none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if v.size else float("nan")


def stats(values: Any) -> dict[str, float]:
    """Median, p90, p99, min and max of the finite values."""
    out = {"median": pct(values, 50), "p90": pct(values, 90), "p99": pct(values, 99)}
    return out | {"min": pct(values, 0), "max": pct(values, 100)}


def call_times(
    fn: Callable[[Any], object], inputs: Sequence[Any], n: int, min_s: float = 0.0, warmup: int = 20
) -> np.ndarray:
    """Wall time (s) of each call fn(inputs[i % len(inputs)]), i = 0, 1, ..., after ``warmup``
    calls, until at least n calls and min_s seconds are done: (calls,)."""
    for i in range(warmup):
        fn(inputs[i % len(inputs)])
    times: list[float] = []
    end = time.perf_counter() + min_s
    while len(times) < n or time.perf_counter() < end:
        x = inputs[len(times) % len(inputs)]
        t0 = time.perf_counter()
        fn(x)
        times.append(time.perf_counter() - t0)
    return np.array(times)
