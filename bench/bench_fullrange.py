"""Planning from anywhere (issue #15): libraries of the paper's box Q against the full range.

UR5e under the default safety settings, one amplitude set per joint, criterion ``friction``
(the shipped model's). Test starts where the arm can rest, drawn apart from any data set's
(seed 2028): "full" uniform over the usable joint range (the data sets' default region: each
joint's limits less q-bar, one turn of a wider range) and "inside" in Q = [-pi/4, pi/4]^6. f* is
the design solver's with 8 starts (``rng=i``) under the planner's limits. Models, each a
best-of-8 library: the 600 designs in Q the model shipped before was made of (``--in-q``),
the first M designs of the full-range data set

    excite dataset --robot ur5e -n 4000 --seed 0 --per-joint --criterion friction --starts 2 \\
        --out data/ur5e-safe-pj-friction-full-seed0.sqlite

for each M of the sizes below, the largest of those with the 600 in Q (``excite train IN_Q
FULL``), and the same two data sets polished (``excite dataset polish``: each design re-solved
from its own and its 4 nearest neighbours' designs, keeping the better; ``--polished``,
``--polished-in-q``), the shipped model. The criterion is -log det of the information left
about phi, so the quality of a plan is its D-efficiency against the solver's,
exp((f* - f) / 10): the geometric mean over the 10 parameters of the information kept (1: as
good as the solver; the standard deviations grow by about 1 / sqrt of it). Per model and test
set: the efficiency (median, p10, min), the plans scaled down to pass the check, the plans
failing the exact check (``evaluate_planner``), and the
warm ``plan`` latency over every test start (p50, p99). One BLAS thread.

    python bench/bench_fullrange.py [--data FILE] [--in-q FILE] [--polished FILE]
        [--polished-in-q FILE] [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import sqlite3
import tempfile
import time
from pathlib import Path
from typing import Any

import _common
import numpy as np
from threadpoolctl import threadpool_limits

from excite.dataset import DatasetStore
from excite.excitation import design
from excite.learning import Planner, evaluate_planner, train

DATA = _common.ROOT / "data" / "ur5e-safe-pj-friction-full-seed0.sqlite"
SEED = 2028
PARAMETERS = 10  # phi's: the efficiency is per parameter
SIZES = (1000, 2000, 4000)
IN_Q = _common.ROOT / "data" / "ur5e-safe-pj-friction-600-seed0.sqlite"
IN_Q_ONLY = "600 designs in Q (shipped before)"
UNION = "full range, M = {m}, and the 600 in Q"
POLISHED = "the same two, each design polished (shipped now)"
STARTS = 8  # the solver's f*


def copy(source: Path, target: Path) -> None:
    """A consistent copy of a data set that may still be growing (a WAL-mode SQLite file: a
    plain file copy can miss the log), read only."""
    with sqlite3.connect(f"file:{source}?mode=ro", uri=True) as src, sqlite3.connect(target) as dst:
        src.backup(dst)


def _polished(data: Path) -> Path:
    """Where ``excite dataset polish`` writes a polish of ``data`` in run_all.sh."""
    return data.with_name(f"{data.stem}-polished.sqlite")


def efficiency(f: np.ndarray, f_star: np.ndarray) -> np.ndarray:
    """D-efficiency of criterion values f against the solver's f* (-log det): (T,)."""
    return np.exp((f_star - f) / PARAMETERS)


def summary(eff: np.ndarray) -> dict[str, float]:
    return {
        "median": _common.pct(eff, 50),
        "p10": _common.pct(eff, 10),
        "min": _common.pct(eff, 0),
        "max": _common.pct(eff, 100),
    }


def starts(planner: Planner, n: int, rng: np.random.Generator) -> np.ndarray:
    """n starts where the arm can rest, uniform in the planner's training region: (n, 6)."""
    return np.array([planner.random_start(rng) for _ in range(n)])


def solver_f(planner: Planner, q0s: np.ndarray, first: int) -> tuple[np.ndarray, list[float]]:
    """f* of each start (8-start design under the planner's limits), and the solve times."""
    settings = planner.metadata.dataset
    fs, seconds = [], []
    for i, q0 in enumerate(q0s):
        t0 = time.perf_counter()
        result = design(
            planner.robot,
            q0,
            settings.spec,
            planner.limits,
            settings.solver,
            rng=first + i,
            starts=STARTS,
        )
        seconds.append(time.perf_counter() - t0)
        fs.append(result.f)
    return np.array(fs), seconds


def bench_model(planner: Planner, tests: dict[str, dict[str, np.ndarray]]) -> dict[str, Any]:
    """Quality, safety and latency of one planner on every test set."""
    out: dict[str, Any] = {}
    for name, test in tests.items():
        plans = [planner.plan(q0) for q0 in test["q0"]]
        f = np.array([p.f for p in plans])
        safe = evaluate_planner(planner, test["q0"], test["f"])
        out[name] = {
            "efficiency": summary(efficiency(f, test["f"])),
            "f_minus_f_star": _common.stats(f - test["f"]),
            "n": len(plans),
            "n_scaled": int(sum(p.scaled < 1.0 for p in plans)),
            "n_unsafe": int(np.sum(~safe.feasible)),
            "n_in_region": int(sum(p.in_training_region for p in plans)),
        }
    every = np.vstack([t["q0"] for t in tests.values()])
    times = _common.call_times(planner.plan, list(every), 5 * len(every), warmup=20)
    out["plan_us"] = {"p50": _common.pct(times * 1e6, 50), "p99": _common.pct(times * 1e6, 99)}
    return out


def main() -> int:
    p = _common.parser(__doc__)
    p.add_argument("--data", type=Path, default=DATA, help="the full-range data set (%(default)s)")
    p.add_argument("--in-q", type=Path, default=IN_Q, help="the data set in Q (%(default)s)")
    p.add_argument("--polished", type=Path, help="the full-range data set polished (DATA-polished)")
    p.add_argument("--polished-in-q", type=Path, help="the one in Q polished (IN_Q-polished)")
    args = p.parse_args()
    args.polished = args.polished or _polished(args.data)
    args.polished_in_q = args.polished_in_q or _polished(args.in_q)
    run = _common.Run("bench_fullrange", args, "numpy", "scipy", "numba")
    threadpool_limits(1)
    n_full, n_inside = (6, 3) if args.quick else (150, 50)
    rng = np.random.default_rng(SEED)
    with tempfile.TemporaryDirectory(prefix="bench_fullrange_") as tmp:
        store, in_q = Path(tmp) / args.data.name, Path(tmp) / args.in_q.name
        copy(args.data, store)
        copy(args.in_q, in_q)
        polished = [Path(tmp) / f"polished-{k}.sqlite" for k in ("full", "in-q")]
        for source, target in zip((args.polished, args.polished_in_q), polished, strict=True):
            copy(source, target)
        with DatasetStore.open(store) as db:
            settings, stored = db.settings, int(np.sum(db.arrays()["status"] == "ok"))
        sizes = (min(100, stored),) if args.quick else tuple(m for m in SIZES if m <= stored)

        def library(data: Any, name: str, n_train: int | None = None) -> Planner:
            path = Path(tmp) / f"{name}.excite"
            train(data, out=path, kind="knn", n_train=n_train)
            return Planner.load(path)

        models = {IN_Q_ONLY: library(in_q, "in-q")}
        models |= {f"full range, M = {m}": library(store, f"full-{m}", m) for m in sizes}
        models[UNION.format(m=sizes[-1])] = library([in_q, store], "union")
        models[POLISHED] = library(polished[::-1], "polished")
        widest = models[f"full range, M = {sizes[-1]}"]
        tests = {"full": {"q0": starts(widest, n_full, rng)}}
        tests["inside"] = {"q0": starts(models[IN_Q_ONLY], n_inside, rng)}
        solve_s: list[float] = []
        first = 0
        for test in tests.values():
            test["f"], seconds = solver_f(widest, test["q0"], first)
            first += len(test["q0"])
            solve_s += seconds
        results = {name: bench_model(planner, tests) for name, planner in models.items()}
    setup = {
        "data": str(args.data),
        "polished": [str(args.polished), str(args.polished_in_q)],
        "dataset": settings.to_meta(),
        "stored": stored,
        "sizes": list(sizes),
        "tests": {k: len(v["q0"]) for k, v in tests.items()},
        "seed": SEED,
        "solver_starts": STARTS,
        "blas_threads": 1,
    }
    out = {"solver_s": _common.stats(solve_s), "models": results}
    return run.write(setup, out, targets(results, sizes))


def targets(results: dict[str, Any], sizes: tuple[int, ...]) -> list[dict[str, Any]]:
    """What the issue asks of plans over the full range, for the shipped library."""
    t, best = _common.target, results[POLISHED]
    unsafe = sum(r[k]["n_unsafe"] for r in results.values() for k in ("full", "inside"))
    full = best["full"]["efficiency"]
    return [
        t("plans failing the exact check (every model, both test sets)", unsafe, "==", 0),
        t(
            "full range, the shipped library (polished, with the 600 in Q): D-efficiency median / min",
            [round(full["median"], 4), round(full["min"], 4)],
            ">=",
            [0.997, 0.97],
            "the issue's f/f* <= 1.003 / 1.03 read as information kept per parameter",
        ),
        t(
            "full range, the shipped library (polished, with the 600 in Q): plan p50 / p99 (us)",
            [round(best["plan_us"]["p50"]), round(best["plan_us"]["p99"])],
            "<=",
            [150, 500],
        ),
    ]


if __name__ == "__main__":
    raise SystemExit(main())
