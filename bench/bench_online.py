"""Benchmark of online trajectory generation (paper Sec. IV.B-C, Fig. 1) on the UR5e data set.

Protocol (the paper's): the M = 2000 solved instances of ``data/ur5e-2000-seed0.sqlite`` (Problem 1,
8 starts each, q0 ~ U([-pi/4, pi/4]^6)) are split by index: idx < 1600 train, idx >= 1600 test
(400). For each online method

    poly      cubic polynomial regression (56 monomials of joints 2..6)
    gp        one GP per amplitude, isotropic squared-exponential kernel + noise
    gp-ard    the same with one length scale per input (params={'ard': True})
    knn-1     plain nearest neighbour (candidates=1)
    knn-8     best of the 8 nearest stored designs by f (candidates=8, our default)

it measures
- training time (``excite.learning.train``, fit + model file), and the model file load time;
- on the 400 test q0: f(planned)/f(optimal) (optimal: the stored design) median / p90 / max of
  ``planner.plan(q0)``;
- feasibility: (14)-(18) to 1e-9 against ``joint_bounds(model, q0, Limits())`` AND the
  dense-grid peaks (``peak_motion``, 20x oversampled) of |q - q0|, |dq|, |ddq| within the bounds
  to 1e-9, on the 400 test q0 and on 200 q0 outside Q (joints 1,2,4,5,6 ~ U[-2.5, 2.5], joint 3
  ~ U[-3.0, 3.0] (its limits are +-pi), at least one of joints 2..6 outside [-pi/4, pi/4]);
- warm in-process latency per query (``time.perf_counter_ns`` around each call; ``--queries``
  calls cycling over the test q0 after a warm-up) of ``planner.predict(q0)`` (prediction +
  Remark 2 post-processing, no f) and of ``planner.plan(q0)``: p50 / p99. Note that plan() for
  knn-8 includes evaluating f for the 8 candidates, while for the other models f is computed
  lazily (on first access of ``traj.f``) and so is not in the plan() latency;
- ``planner.plan(q0, budget_ms=10)`` on the 400 test q0: ratio median / p90 / max, elapsed
  (``traj.elapsed_s``) p50 / p99 / max and the fraction over 12 ms (budget + 20 %), feasibility;
  after each of these calls a fixed numpy workload of ~5 ms runs as a control: the fraction of
  its runs over 1.2x its own median is this machine's share of such overruns;
- the design solver ``excite.design(model, q0, starts=8, rng=idx)`` on the test q0 (all 400, or
  ``--n-design``) in the same run: median / p90 seconds; the speed-up of each online method is
  design median / online p50 (paper Fig. 1).

BLAS threads are limited to ``--blas-threads`` (default 1) for the whole run with threadpoolctl:
on a shared 2-core machine a multi-threaded OpenBLAS makes the small dense algebra here (GP
fits, 10-column SVDs) 10-40x slower. The data set is copied to a temporary folder first (the
original is only read). The JSON records date, CPU, /proc/loadavg at start and end (and per
model), versions, git state, a hash of the excite sources at start and end, settings and all
results; timings are wall-clock on whatever else runs on the machine.

Run
---
    python bench/bench_online.py                      # full: ~10 min on 2 busy cores
    python bench/bench_online.py --quick              # 400 train / 100 test, no ARD: ~1 min
    python bench/bench_online.py --data data/ur5e-2000-seed0.sqlite --json bench/results/bench_online.json
"""

from __future__ import annotations

import argparse
import datetime as _dt
import gc
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from _machine import (
    git_state,
    loadavg,
    machine,
    pct,
    source_hash,
    versions,
    write_json,
)
from threadpoolctl import threadpool_info, threadpool_limits

import excite
from excite.dataset import DatasetStore
from excite.learning import Planner, train
from excite.robot import load_robot
from excite.trajectory import Limits, is_feasible, joint_bounds

ROOT = Path(__file__).resolve().parent.parent
FEAS_TOL = 1e-9
Q_BOX = np.pi / 4

# name -> (kind, params, candidates)
METHODS: dict[str, tuple[str, dict[str, Any], int]] = {
    "poly": ("poly", {}, 1),
    "gp": ("gp", {}, 1),
    "gp-ard": ("gp", {"ard": True}, 1),
    "knn-1": ("knn", {"k": 1}, 1),
    "knn-8": ("knn", {"k": 8}, 8),
}

# The targets.
TARGET = {
    "poly_median": 1.06,
    "gp_median": 1.03,
    "best_median": 1.005,
    "best_max": 1.03,
    "best_p99_us": 1000.0,
    "predict_p50_us": 50.0,
    "predict_p99_us": 200.0,
    "budget_max_ratio": 1.01,
    "budget_overrun": 1.2,
}


# ------------------------------------------------------------------------------ environment


# ------------------------------------------------------------------------------ measurements


def stats(values: Any, qs: tuple[float, ...] = (50, 90)) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    out = {f"p{int(q)}" if q != 50 else "median": pct(v, q) for q in qs}
    out["max"] = float(np.max(v)) if v.size else float("nan")
    out["n_nonfinite"] = int(np.sum(~np.isfinite(v)))
    return out


def feasible(model: Any, traj: Any, q0: np.ndarray) -> bool:
    """(14)-(18) and the dense-grid peaks against joint_bounds(model, q0, Limits()), and a start
    at rest at q0."""
    q, dq, _ = traj.at(0.0)
    return bool(
        is_feasible(traj, joint_bounds(model, q0, Limits()), tol=FEAS_TOL)
        and np.all(np.abs(q - q0) <= 1e-12)
        and np.all(np.abs(dq) <= 1e-12)
    )


def latency_us(
    fn: Any, queries: np.ndarray, n: int, warmup: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """Per-call wall time and thread CPU time (us) of fn(q) for n calls cycling over queries,
    after a warm-up. Wall is the figure; CPU time (same calls) shows how much of a slow call was
    the process being descheduled on a busy machine rather than work."""
    for i in range(min(warmup, n)):
        fn(queries[i % len(queries)])
    wall = np.empty(n, dtype=np.int64)
    cpu = np.empty(n, dtype=np.int64)
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    for i in range(n):
        q = queries[i % len(queries)]
        c0 = cpu_clock()
        t0 = clock()
        fn(q)
        t1 = clock()
        cpu[i] = cpu_clock() - c0
        wall[i] = t1 - t0
    return wall / 1e3, cpu / 1e3


def summary_us(wall: np.ndarray, cpu: np.ndarray, n_queries: int) -> dict[str, float]:
    """p50 / p99 / max of all calls, and the p99 over queries of each query's median time over
    the passes (calls i, i + n_queries, ...): a call slowed by the machine (a burst of stolen
    time) does not move a per-query median, a query that is slow every time does."""
    passes = wall.size // n_queries
    per_query = np.median(wall[: passes * n_queries].reshape(passes, n_queries), axis=0)
    return {
        "p50": pct(wall, 50),
        "p99": pct(wall, 99),
        "max": float(wall.max()),
        "n": int(wall.size),
        "passes": int(passes),
        "p99_of_query_medians": pct(per_query, 99) if passes >= 3 else float("nan"),
        "cpu_p50": pct(cpu, 50),
        "cpu_p99": pct(cpu, 99),
    }


class FixedWork:
    """A deterministic numpy workload of about ``ms`` milliseconds (calibrated once): timed next
    to every budgeted plan() call, it shows how often this machine alone stretches a fixed
    amount of work by more than 20 % (the budget target's margin)."""

    def __init__(self, ms: float) -> None:
        self._a = np.random.default_rng(0).normal(size=20_000)
        self._reps = 1
        t0 = time.perf_counter()
        for _ in range(20):
            self()
        per_rep = (time.perf_counter() - t0) / 20
        self._reps = max(1, round(ms * 1e-3 / per_rep))

    def __call__(self) -> float:
        total = 0.0
        for _ in range(self._reps):
            total += float(np.sum(np.sin(self._a)))
        return total


def control_stats(ms: np.ndarray) -> dict[str, float]:
    """The fixed workload's times: median, p99, max (ms) and how many calls took over 1.2x the
    median."""
    med = float(np.median(ms))
    return {
        "median_ms": med,
        "p99_ms": pct(ms, 99),
        "max_ms": float(ms.max()),
        "n_over_1.2x": int(np.sum(ms > 1.2 * med)),
        "frac_over_1.2x": float(np.mean(ms > 1.2 * med)),
    }


def outside_q0(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rows: list[np.ndarray] = []
    while len(rows) < n:
        q = rng.uniform(-2.5, 2.5, size=6)
        q[2] = rng.uniform(-3.0, 3.0)
        if np.any(np.abs(q[1:]) > Q_BOX):
            rows.append(q)
    return np.array(rows)


def bench_method(
    name: str,
    store: Path,
    workdir: Path,
    n_train: int,
    test: dict[str, np.ndarray],
    outside: np.ndarray,
    args: argparse.Namespace,
) -> dict[str, Any]:
    kind, params, candidates = METHODS[name]
    model_path = workdir / f"{name}.excite"
    load0 = loadavg()
    t0 = time.perf_counter()
    _, meta = train(
        store, kind, out=model_path, params=params, n_train=n_train, candidates=candidates
    )
    train_s = time.perf_counter() - t0
    assert meta["n_train"] == n_train, meta["n_train"]
    t0 = time.perf_counter()
    planner = Planner.load(model_path)
    load_s = time.perf_counter() - t0
    model = planner.robot
    q0s, f_opt = test["q0"], test["f"]

    # quality and feasibility of plan(q0), test set
    ratios, feas_test, inside_flags = [], 0, 0
    for q0, fo in zip(q0s, f_opt, strict=True):
        traj = planner.plan(q0)
        ratios.append(traj.f / fo)
        feas_test += feasible(model, traj, q0)
        inside_flags += traj.in_training_region
    ratios = np.array(ratios)

    # feasibility outside Q
    feas_out, f_out, flagged_out = 0, [], 0
    for q0 in outside:
        traj = planner.plan(q0)
        feas_out += feasible(model, traj, q0)
        f_out.append(traj.f)
        flagged_out += not traj.in_training_region

    # warm latency
    gc.collect()
    lat_predict = latency_us(planner.predict, q0s, args.queries)
    lat_plan = latency_us(planner.plan, q0s, args.queries)
    lat_plan_f = latency_us(lambda q: planner.plan(q).f, q0s, min(args.queries, 1000))

    # plan with a 10 ms budget
    b_ratio, b_elapsed, b_cpu, b_feas, b_steps, control_ms = [], [], [], 0, [], []
    budget = args.budget_ms
    control = FixedWork(budget / 2)
    for q0, fo in zip(q0s, f_opt, strict=True):
        c1 = time.thread_time()
        traj = planner.plan(q0, budget_ms=budget)
        b_cpu.append(time.thread_time() - c1)
        t1 = time.perf_counter()
        control()
        control_ms.append((time.perf_counter() - t1) * 1e3)
        b_elapsed.append(traj.elapsed_s)
        b_ratio.append(traj.f / fo)
        b_feas += feasible(model, traj, q0)
        b_steps.append(traj.refined_steps)
    b_elapsed_ms = np.array(b_elapsed) * 1e3
    b_cpu_ms = np.array(b_cpu) * 1e3
    over = budget * TARGET["budget_overrun"]

    n_test, n_out = len(q0s), len(outside)
    return {
        "kind": kind,
        "params": params,
        "candidates": candidates,
        "n_train": n_train,
        "train_s": train_s,
        "load_s": load_s,
        "model_file_bytes": model_path.stat().st_size,
        "loadavg_start": load0,
        "loadavg_end": loadavg(),
        "ratio": stats(ratios, (50, 90, 99)),
        "ratio_below_1": int(np.sum(ratios < 1)),
        "feasible_test": feas_test,
        "n_test": n_test,
        "in_training_region_test": inside_flags,
        "feasible_outside": feas_out,
        "n_outside": n_out,
        "flagged_outside": flagged_out,
        "f_outside": stats(f_out),
        "predict_us": summary_us(*lat_predict, len(q0s)),
        "plan_us": summary_us(*lat_plan, len(q0s)),
        "plan_with_f_us": summary_us(*lat_plan_f, len(q0s)),
        "budget": {
            "budget_ms": budget,
            "ratio": stats(b_ratio, (50, 90, 99)),
            "elapsed_ms": {
                "p50": pct(b_elapsed_ms, 50),
                "p99": pct(b_elapsed_ms, 99),
                "max": float(b_elapsed_ms.max()),
            },
            "cpu_ms": {
                "p50": pct(b_cpu_ms, 50),
                "p99": pct(b_cpu_ms, 99),
                "max": float(b_cpu_ms.max()),
            },
            "n_cpu_over": int(np.sum(b_cpu_ms > budget * TARGET["budget_overrun"])),
            "frac_over_ms": over,
            "frac_over": float(np.mean(b_elapsed_ms > over)),
            "n_over": int(np.sum(b_elapsed_ms > over)),
            "feasible": b_feas,
            "steps_median": float(np.median(b_steps)),
            "ratio_improved_vs_plain": float(np.mean(np.array(b_ratio) < ratios - 1e-12)),
            "control": control_stats(np.array(control_ms)),
        },
        "per_query": {
            "ratio": ratios.tolist(),
            "budget_ratio": list(map(float, b_ratio)),
            "budget_elapsed_ms": b_elapsed_ms.tolist(),
        },
    }


def bench_design(test: dict[str, np.ndarray], n: int) -> dict[str, Any]:
    model = load_robot("ur5e")
    excite.design(model, test["q0"][0], starts=1, rng=0)  # compile / warm
    times, ratios = [], []
    for q0, idx, fo in zip(test["q0"][:n], test["idx"][:n], test["f"][:n], strict=True):
        t0 = time.perf_counter()
        res = excite.design(model, q0, starts=8, rng=int(idx))
        times.append(time.perf_counter() - t0)
        ratios.append(res.f / fo)
    return {
        "n": len(times),
        "seconds": stats(times),
        "f_over_stored": stats(ratios),
        "loadavg_end": loadavg(),
        "times_s": times,
    }


# ------------------------------------------------------------------------------ report


def figures(results: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    feas = all(
        r["feasible_test"] == r["n_test"]
        and r["feasible_outside"] == r["n_outside"]
        and r["budget"]["feasible"] == r["n_test"]
        for r in results.values()
    )
    out["feasibility_100pct_everywhere"] = feas
    if "poly" in results:
        out["poly_median<=1.06"] = results["poly"]["ratio"]["median"] <= TARGET["poly_median"]
    for g in ("gp", "gp-ard"):
        if g in results:
            out[f"{g}_median<=1.03"] = results[g]["ratio"]["median"] <= TARGET["gp_median"]
    for tail in ("p99", "p99_of_query_medians"):  # all calls; per-query medians of 5 passes
        suffix = "" if tail == "p99" else "_(query_medians)"
        fast = {k: r for k, r in results.items() if r["plan_us"][tail] <= TARGET["best_p99_us"]}
        best = min(fast, key=lambda k: fast[k]["ratio"]["median"]) if fast else None
        out["best_online_method" + suffix] = best
        out["best_median<=1.005_max<=1.03_at_p99<=1ms" + suffix] = best is not None and (
            fast[best]["ratio"]["median"] <= TARGET["best_median"]
            and fast[best]["ratio"]["max"] <= TARGET["best_max"]
        )
    for k in ("poly", "gp", "gp-ard"):
        if k in results:
            p = results[k]["predict_us"]
            out[f"{k}_predict_p50<=50us_p99<=200us"] = (
                p["p50"] <= TARGET["predict_p50_us"] and p["p99"] <= TARGET["predict_p99_us"]
            )
            out[f"{k}_predict_p50<=50us_p99<=200us_(query_medians)"] = (
                p["p50"] <= TARGET["predict_p50_us"]
                and p["p99_of_query_medians"] <= TARGET["predict_p99_us"]
            )
    for k, r in results.items():
        b = r["budget"]
        out[f"{k}_budget10_max<=1.01_never_over_12ms"] = (
            b["ratio"]["max"] <= TARGET["budget_max_ratio"] and b["n_over"] == 0
        )
    return out


def print_tables(results: dict[str, Any], design: dict[str, Any], figs: dict[str, Any]) -> None:
    d_med = design["seconds"]["median"]
    print("\n### Quality, feasibility, latency (plan without budget)\n")
    print(
        "| method | train s | f/f* median | p90 | max | feasible test | feasible outside Q "
        "| predict p50 / p99 / p99 of query medians us | plan p50 / p99 / p99 of query medians us "
        "| plan+f p50 / p99 us | speed-up plan | speed-up predict |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for k, r in results.items():
        q, p, pl, pf = r["ratio"], r["predict_us"], r["plan_us"], r["plan_with_f_us"]
        print(
            f"| {k} | {r['train_s']:.1f} | {q['median']:.4f} | {q['p90']:.4f} | {q['max']:.4f} | "
            f"{r['feasible_test']}/{r['n_test']} | {r['feasible_outside']}/{r['n_outside']} | "
            f"{p['p50']:.0f} / {p['p99']:.0f} / {p['p99_of_query_medians']:.0f} | "
            f"{pl['p50']:.0f} / {pl['p99']:.0f} / {pl['p99_of_query_medians']:.0f} | "
            f"{pf['p50']:.0f} / {pf['p99']:.0f} | "
            f"{d_med / (pl['p50'] * 1e-6):,.0f}x | {d_med / (p['p50'] * 1e-6):,.0f}x |"
        )
    print("\n### plan(q0, budget_ms=10)\n")
    print(
        "| method | f/f* median | p90 | max | elapsed p50 / p99 / max ms | over 12 ms | CPU ms "
        "p99 / max (over 12) | feasible | steps median | speed-up | fixed work: over 1.2x median |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for k, r in results.items():
        b = r["budget"]
        q, e = b["ratio"], b["elapsed_ms"]
        print(
            f"| {k} | {q['median']:.4f} | {q['p90']:.4f} | {q['max']:.4f} | "
            f"{e['p50']:.2f} / {e['p99']:.2f} / {e['max']:.2f} | {100 * b['frac_over']:.1f}% "
            f"({b['n_over']}) | {b['cpu_ms']['p99']:.2f} / {b['cpu_ms']['max']:.2f} ({b['n_cpu_over']}) | "
            f"{b['feasible']}/{r['n_test']} | {b['steps_median']:.0f} | "
            f"{d_med / (e['p50'] * 1e-3):,.0f}x | {100 * b['control']['frac_over_1.2x']:.1f}% "
            f"({b['control']['n_over_1.2x']}; max {b['control']['max_ms']:.1f} ms for a "
            f"{b['control']['median_ms']:.1f} ms median) |"
        )
    s = design["seconds"]
    print(
        f"\nDesign solver excite.design(starts=8) on {design['n']} test q0: median {s['median']:.3f} s, "
        f"p90 {s['p90']:.3f} s (f / stored f: median {design['f_over_stored']['median']:.4f})."
    )
    print(
        "\nLatency CPU time (thread_time, same calls) p50 / p99 us: "
        + "; ".join(
            f"{k} predict {r['predict_us']['cpu_p50']:.0f} / {r['predict_us']['cpu_p99']:.0f}, plan "
            f"{r['plan_us']['cpu_p50']:.0f} / {r['plan_us']['cpu_p99']:.0f}"
            for k, r in results.items()
        )
    )
    print("\n### Targets\n")
    for k, v in figs.items():
        print(f"- {k}: {v}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--data", default=str(ROOT / "data" / "ur5e-2000-seed0.sqlite"))
    parser.add_argument(
        "--json",
        default=None,
        help="output (default bench/results/bench_online.json, "
        "bench_online_quick.json with --quick)",
    )
    parser.add_argument("--quick", action="store_true", help="400 train / 100 test, no GP ARD")
    parser.add_argument("--n-train", type=int, default=None, help="train on idx < N (1600)")
    parser.add_argument(
        "--n-test", type=int, default=None, help="test on the first N with idx >= 1600"
    )
    parser.add_argument("--split", type=int, default=1600, help="first test index (1600)")
    parser.add_argument("--n-outside", type=int, default=200)
    parser.add_argument(
        "--n-design", type=int, default=None, help="design solves timed (all test q0)"
    )
    parser.add_argument("--queries", type=int, default=2000, help="latency calls per method")
    parser.add_argument("--budget-ms", type=float, default=10.0)
    parser.add_argument(
        "--methods", default=None, help="comma-separated subset of " + ",".join(METHODS)
    )
    parser.add_argument("--blas-threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=2027, help="seed of the outside-Q q0")
    args = parser.parse_args(argv)

    n_train = args.n_train or (400 if args.quick else args.split)
    n_test = args.n_test or (100 if args.quick else 400)
    methods = (
        args.methods.split(",")
        if args.methods
        else [m for m in METHODS if not (args.quick and m == "gp-ard")]
    )
    json_path = Path(
        args.json
        or ROOT
        / "bench"
        / "results"
        / ("bench_online_quick.json" if args.quick else "bench_online.json")
    )

    load_start, src_start, t_start = loadavg(), source_hash(), time.perf_counter()
    git_start = git_state()
    with (
        tempfile.TemporaryDirectory(prefix="bench_online_") as tmp,
        threadpool_limits(limits=args.blas_threads),
    ):
        workdir = Path(tmp)
        store = workdir / Path(args.data).name
        shutil.copyfile(args.data, store)  # the original is only read
        with DatasetStore.open(store) as db:
            data = db.arrays()
            ds_meta = db.meta
        assert n_train <= args.split, "training rows must come before the test split"
        test_mask = data["idx"] >= args.split
        test = {k: v[test_mask][:n_test] for k, v in data.items()}
        print(
            f"{store.name}: {len(data['idx'])} solved; train idx < {n_train} "
            f"({int(np.sum(data['idx'] < n_train))}), test {len(test['idx'])} "
            f"(idx {test['idx'][0]}..{test['idx'][-1]}); BLAS threads {args.blas_threads}; "
            f"load {load_start}",
            flush=True,
        )
        outside = outside_q0(args.n_outside, args.seed)
        blas = [
            {
                k: v
                for k, v in i.items()
                if k in ("internal_api", "version", "num_threads", "filepath")
            }
            for i in threadpool_info()
        ]

        t0 = time.perf_counter()
        n_design = min(args.n_design or len(test["idx"]), len(test["idx"]))
        design = bench_design(test, n_design)
        print(
            f"design: {design['n']} solves, median {design['seconds']['median']:.3f} s "
            f"({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )

        results: dict[str, Any] = {}
        for name in methods:
            t0 = time.perf_counter()
            results[name] = r = bench_method(name, store, workdir, n_train, test, outside, args)
            print(
                f"{name}: train {r['train_s']:.1f} s, median {r['ratio']['median']:.4f}, "
                f"max {r['ratio']['max']:.4f}, predict p50 {r['predict_us']['p50']:.0f} us, "
                f"plan p99 {r['plan_us']['p99']:.0f} us, budget max {r['budget']['ratio']['max']:.4f} "
                f"({time.perf_counter() - t0:.0f} s, load {loadavg()})",
                flush=True,
            )

    figs = figures(results)
    d_med = design["seconds"]["median"]
    speedup = {
        k: {
            "plan": d_med / (r["plan_us"]["p50"] * 1e-6),
            "predict": d_med / (r["predict_us"]["p50"] * 1e-6),
            "plan_budget": d_med / (r["budget"]["elapsed_ms"]["p50"] * 1e-3),
        }
        for k, r in results.items()
    }
    print_tables(results, design, figs)

    out = {
        "benchmark": "bench_online",
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "wall_s": time.perf_counter() - t_start,
        "machine": {**machine(load_start), "blas_during_run": blas},
        "versions": versions("numpy", "scipy", "numba", "scikit-learn"),
        "git": {"start": git_start, "end": git_state()},
        "excite_path": str(Path(excite.__file__).resolve().parent),
        "source_hash": {"start": src_start, "end": source_hash()},
        "settings": {
            "data": str(args.data),
            "dataset_meta": ds_meta,
            "quick": args.quick,
            "n_train": n_train,
            "split_index": args.split,
            "n_test": len(test["idx"]),
            "n_outside": args.n_outside,
            "outside_sampler": "joints U[-2.5,2.5], joint 3 U[-3,3], "
            "at least one of joints 2..6 outside [-pi/4, pi/4]",
            "outside_seed": args.seed,
            "queries": args.queries,
            "budget_ms": args.budget_ms,
            "blas_threads": args.blas_threads,
            "feasibility": "constraint_violation <= 1e-9 vs joint_bounds(ur5e, q0, Limits()) and "
            "peak_motion (20x grid) within bounds + 1e-9, q(0)=q0 and dq(0)=0 to 1e-12",
            "latency": "time.perf_counter_ns per call, warm (200 warm-up calls), cycling over test q0",
            "plan_latency_note": "knn-8 plan() includes f of its 8 candidates; poly/gp/knn-1 "
            "plan() does not evaluate f (lazy)",
            "design": f"excite.design(ur5e, q0, starts=8, rng=idx) on the first {design['n']} test q0",
            "methods": {k: METHODS[k] for k in methods},
            "targets": TARGET,
        },
        "design": design,
        "results": results,
        "speedup_vs_design_median": speedup,
        "figures": figs,
    }
    write_json(json_path, out, indent=1)
    print(f"\nwrote {json_path} ({out['wall_s']:.0f} s)")
    if out["source_hash"]["start"] != out["source_hash"]["end"]:
        print("WARNING: the excite sources changed during the run; results may mix versions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
