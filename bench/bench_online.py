"""Benchmark of online trajectory generation (paper Sec. IV.B-C, Fig. 1) on the UR5e data set.

The paper's protocol on ``data/ur5e-2000-seed0.sqlite`` (M = 2000 designs, 8 starts each, q0 in
Q = [-pi/4, pi/4]^6): train on idx < 1600, test on the 400 with idx >= 1600; 200 more q0
outside Q (uniform in [-2.5, 2.5]^6, joint 3 in [-3, 3], one of joints 2-6 outside Q, redrawn
where the arm cannot rest under the data set's limits: in collision, or over its torques). For each
model: training time; ``evaluate_planner`` on the test q0 (f(plan) / f(stored design),
feasibility) and outside Q (f(plan) / f* of the design solver with the data set's settings,
8 starts; feasibility); warm latency of ``predict`` (prediction + Remark 2,
no f) and ``plan`` over 2000 calls, five passes over the test q0, with the p99 over q0 of each
q0's median over the passes beside the p99 of all calls (a burst of stolen time on a shared
machine moves the one, a q0 that is slow every time the other); and ``plan(q0, budget_ms=10)``,
after every call of which a fixed numpy workload of about 5 ms runs as a control of the machine
(and the calls whose correction took a step are counted).
The design solver runs on the same test q0 (8 starts). For ours, also the first
``plan(q0, budget_ms=10)`` after ``Planner.load()`` in a fresh process against the same call
warm, on 8 test q0; and ours trained on the first M = 100, 200, 400, 800, 1600 designs (f / f*
on the test q0: what a larger library buys). One BLAS thread.

    python bench/bench_online.py [--data FILE] [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import _common
import numpy as np
from threadpoolctl import threadpool_limits

from excite.dataset import DatasetStore
from excite.exceptions import InvalidValueError
from excite.excitation import build_problem, design
from excite.learning import Planner, evaluate_planner, train
from excite.robot import load_robot
from excite.testing import q0_outside_box

BUDGET_MS = 10.0
FIRSTS = 8  # fresh processes timing the first plan after load
OVER = 1.2  # a budgeted call more than 20 % over the budget counts as over
BOX = np.pi / 4
OUTSIDE = np.array([2.5, 2.5, 3.0, 2.5, 2.5, 2.5])  # rad, joint 3's limits are +-pi
METHODS: dict[str, tuple[str, dict[str, Any]]] = {  # name: (what, train()'s options)
    "poly": ("cubic polynomial (paper), smoothed targets", {"kind": "poly"}),
    "gp": ("GP, isotropic SE + noise (paper), smoothed targets", {"kind": "gp"}),
    "gp-raw": ("GP on the raw designs", {"kind": "gp", "smooth_targets": False}),
    "gp-ard-raw": (
        "GP, ARD, raw designs",
        {"kind": "gp", "params": {"ard": True}, "smooth_targets": False},
    ),
    "knn-1": ("nearest neighbour", {"kind": "knn", "params": {"k": 1}, "candidates": 1}),
    "knn-8": ("ours: best of 8 nearest designs, scored by f", {"kind": "knn", "params": {"k": 8}}),
}


class FixedWork:
    """A deterministic numpy workload of about ``ms`` milliseconds, calibrated once."""

    def __init__(self, ms: float) -> None:
        self.a, self.reps = np.random.default_rng(0).normal(size=20_000), 20
        t0 = time.perf_counter()
        self()
        self.reps = max(1, round(ms * 1e-3 / ((time.perf_counter() - t0) / 20)))

    def __call__(self) -> None:
        for _ in range(self.reps):
            np.sum(np.sin(self.a))


class Controlled:
    """A planner for ``evaluate_planner`` that records, per call, the trajectory's own clock, the
    thread CPU time of the call and the time of the fixed workload run after it (ms), and its
    correction steps."""

    def __init__(self, planner: Planner) -> None:
        self.planner, self.feasible, self.work = planner, planner.feasible, FixedWork(5.0)
        self.problem = planner.problem  # evaluate_planner checks each plan with it
        self.calls: list[tuple[float, float, float, int]] = []

    def plan(self, q0: np.ndarray, budget_ms: float | None = None) -> Any:
        c0 = time.thread_time()
        traj = self.planner.plan(q0, budget_ms=budget_ms)
        cpu, t0 = time.thread_time() - c0, time.perf_counter()
        self.work()
        work_ms = (time.perf_counter() - t0) * 1e3
        self.calls.append((traj.elapsed_s * 1e3, cpu * 1e3, work_ms, traj.refined_steps))
        return traj


def latency_us(times_s: np.ndarray, n_queries: int) -> dict[str, float]:
    """p50 and p99 of all calls and the p99 over queries of each query's median over passes."""
    us, passes = times_s * 1e6, times_s.size // n_queries
    medians = np.median(us[: passes * n_queries].reshape(passes, n_queries), axis=0)
    return {
        "p50": _common.pct(us, 50),
        "p99": _common.pct(us, 99),
        "p99_medians": _common.pct(medians, 99),
    }


def outside_starts(robot: Any, settings: Any, n: int, rng: np.random.Generator) -> np.ndarray:
    """n start configurations outside Q where the arm can rest under the data set's limits (a
    start in collision or over its torques is refused by Problem 1, hence by the planner)."""
    keep: list[np.ndarray] = []
    while len(keep) < n:
        for q0 in q0_outside_box(n, rng, BOX, -OUTSIDE, OUTSIDE):
            try:
                build_problem(robot, q0, settings.spec, settings.limits)
            except InvalidValueError:  # CollisionError, StartConfigurationError
                continue
            keep.append(q0)
    return np.array(keep[:n])


FIRST_CALL = """
import json, sys, time
import numpy as np
from threadpoolctl import threadpool_limits
threadpool_limits(1)
from excite.learning import Planner
planner = Planner.load(sys.argv[1])
q0 = np.array(json.loads(sys.argv[2]))
out = []
for _ in range(4):
    traj = planner.plan(q0, budget_ms=float(sys.argv[3]))
    out.append([traj.elapsed_s * 1e3, traj.refined_steps])
print(json.dumps(out))
"""


def first_calls(model: Path, q0s: np.ndarray) -> dict[str, Any]:
    """plan(q0, budget_ms=10) first after Planner.load() in a fresh process, then three times
    again: the first call's latency over the median of the others, and the correction steps of
    both, per q0."""
    rows = []
    for q0 in q0s:
        args = [
            sys.executable,
            "-c",
            FIRST_CALL,
            str(model),
            json.dumps(q0.tolist()),
            str(BUDGET_MS),
        ]
        calls = np.array(
            json.loads(subprocess.run(args, check=True, capture_output=True, text=True).stdout)
        )
        rows.append([calls[0, 0] / np.median(calls[1:, 0]), calls[0, 1], np.median(calls[1:, 1])])
    ratio, first_steps, warm_steps = np.array(rows).T
    return {
        "latency_ratio": _common.stats(ratio),
        "steps_first": first_steps.tolist(),
        "steps_warm": warm_steps.tolist(),
    }


def quality_vs_size(store: Path, sizes: tuple[int, ...], test: dict) -> list[dict[str, Any]]:
    """Ours (best of 8 neighbours) trained on the first M designs, for each M of ``sizes``: f /
    f* on the test q0, and how many plans were scaled down to pass the check."""
    rows = []
    for m in sizes:
        path = store.with_name(f"knn-8-m{m}.excite")
        train(store, out=path, n_train=m, **METHODS["knn-8"][1])
        planner = Planner.load(path)
        plans = [planner.plan(q0) for q0 in test["q0"]]
        ratio = np.array([p.f for p in plans]) / test["f"]
        scaled = sum(p.scaled < 1.0 for p in plans)
        rows.append({"m": m, "ratio": _common.stats(ratio), "n_scaled": int(scaled)})
        print(f"M = {m}: f/f* median {np.median(ratio):.4f}", flush=True)
    return rows


def bench_method(name: str, store: Path, split: int, test: dict, outside: dict, calls: int):
    """Train one model on idx < split, then every measurement of the module docstring."""
    (what, options), t0 = METHODS[name], time.perf_counter()
    train(store, out=store.with_name(f"{name}.excite"), n_train=split, **options)
    train_s, planner = time.perf_counter() - t0, Planner.load(store.with_name(f"{name}.excite"))
    plain = evaluate_planner(planner, test["q0"], test["f"])
    out = evaluate_planner(planner, outside["q0"], outside["f"])
    predict, plan = (
        _common.call_times(fn, test["q0"], calls, warmup=200)
        for fn in (planner.predict, planner.plan)
    )
    control = Controlled(planner)
    budget = evaluate_planner(control, test["q0"], test["f"], budget_ms=BUDGET_MS)
    elapsed, cpu, work, steps = np.array(control.calls).T
    return {
        "what": what,
        "train_s": train_s,
        "ratio": _common.stats(plain.ratio),
        "ratio_outside": _common.stats(out.ratio[np.isfinite(outside["f"])]),  # solved ones
        "feasible_test": int(plain.feasible.sum()),
        "n_test": len(test["q0"]),
        "feasible_outside": int(out.feasible.sum()),
        "n_outside": len(outside["q0"]),
        "n_infeasible": int(
            np.sum(~plain.feasible) + np.sum(~out.feasible) + np.sum(~budget.feasible)
        ),
        "predict_us": latency_us(predict, len(test["q0"])),
        "plan_us": latency_us(plan, len(test["q0"])),
        "budget": {
            "ratio": _common.stats(budget.ratio),
            "feasible": int(budget.feasible.sum()),
            "elapsed_ms": _common.stats(elapsed),
            "n_over": int(np.sum(elapsed > OVER * BUDGET_MS)),
            "n_cpu_over": int(np.sum(cpu > OVER * BUDGET_MS)),
            "work_max_ms": float(work.max()),
            "work_frac_over": float(np.mean(work > OVER * np.median(work))),
            "n_corrected": int(np.sum(steps > 0)),
        },
    }


def main() -> int:
    p = _common.parser(__doc__)
    p.add_argument("--data", type=Path, default=_common.DATA, help="the data set (%(default)s)")
    args = p.parse_args()
    run = _common.Run("bench_online", args, "numpy", "scipy", "numba", "scikit-learn")
    threadpool_limits(1)
    size, n_outside, calls = (200, 20, 200) if args.quick else (2000, 200, 2000)
    split = size * 4 // 5
    with tempfile.TemporaryDirectory(prefix="bench_online_") as tmp:
        store = Path(tmp) / args.data.name
        shutil.copyfile(args.data, store)  # the original is only read
        with DatasetStore.open(store) as db:
            rows, settings = db.arrays(), db.settings
        if not np.allclose(np.reshape(settings.region, (-1, 2)), [-BOX, BOX]):
            sys.exit(f"{args.data} is not sampled in Q = [-pi/4, pi/4]^n: {settings.region}")
        keep = (rows["idx"] >= split) & (rows["idx"] < size)
        test = {k: v[keep] for k, v in rows.items()}
        robot, solver_s = load_robot("ur5e"), []
        outside = {"q0": outside_starts(robot, settings, n_outside, np.random.default_rng(2027))}
        for q0, idx in zip(test["q0"], test["idx"], strict=True):
            t0 = time.perf_counter()
            design(robot, q0, settings.spec, settings.limits, settings.solver, rng=int(idx))
            solver_s.append(time.perf_counter() - t0)
        outside["f"] = np.array(  # f* outside Q: the same solver, seeds past the data set's
            [
                design(robot, q0, settings.spec, settings.limits, settings.solver, rng=size + i).f
                for i, q0 in enumerate(outside["q0"])
            ]
        )
        design_s, methods = _common.stats(solver_s), {}
        sizes = tuple(m for m in (100, 200, 400, 800, 1600) if m <= split) or (split,)
        by_size = quality_vs_size(store, sizes, test)
        for name in METHODS:
            methods[name] = m = bench_method(name, store, split, test, outside, calls)
            if name == "knn-8":
                m["first_call"] = first_calls(
                    store.with_name(f"{name}.excite"), test["q0"][:FIRSTS]
                )
            m["speedup_plan"] = design_s["median"] / (m["plan_us"]["p50"] * 1e-6)
            print(f"{name}: f/f* median {m['ratio']['median']:.4f}", flush=True)
    setup = {"data": str(args.data), "dataset": settings.to_meta(), "split": split, "size": size}
    unsolved = int(np.sum(~np.isfinite(outside["f"])))  # no f* there: left out of the f ratios
    setup |= {"outside": {"high": OUTSIDE.tolist(), "n": n_outside, "seed": 2027}, "calls": calls}
    setup["outside"]["n_unsolved"] = unsolved
    setup |= {"budget_ms": BUDGET_MS, "fixed_work_ms": 5.0, "blas_threads": 1, "methods": METHODS}
    results = {"design_s": design_s, "methods": methods, "quality_vs_size": by_size}
    return run.write(setup, results, targets(methods))


def targets(ms: dict[str, Any]) -> list[dict[str, Any]]:
    """The issue's targets."""
    t, poly, gp, ours = _common.target, ms["poly"], ms["gp"], ms["knn-8"]
    bad = sum(m["n_infeasible"] for m in ms.values())
    r, lat = ours["ratio"], ours["plan_us"]
    over = ", ".join(f"{k} {m['budget']['n_over']}" for k, m in ms.items())
    work = ", ".join(f"{k} {100 * m['budget']['work_frac_over']:.1f} %" for k, m in ms.items())
    return [
        t("infeasible trajectories (test, outside Q, with the budget; every model)", bad, "==", 0),
        t("polynomial: f/f* median", poly["ratio"]["median"], "<=", 1.06),
        t("GP: f/f* median", gp["ratio"]["median"], "<=", 1.03),
        t(
            "ours: f/f* median / max, plan p99 (us)",
            [r["median"], r["max"], lat["p99"]],
            "<=",
            [1.005, 1.03, 1000],
            f"p99 over per-q0 medians {lat['p99_medians']:.0f} us",
        ),
        *(
            t(
                f"{name}: predict p50 / p99 (us)",
                [p["p50"], p["p99"]],
                "<=",
                [50, 200],
                f"p99 over per-q0 medians {p['p99_medians']:.0f} us",
            )
            for name, p in (("polynomial", poly["predict_us"]), ("GP", gp["predict_us"]))
        ),
        t("ours, plan(budget_ms=10): f/f* max", ours["budget"]["ratio"]["max"], "<=", 1.01),
        t(
            "ours: first plan(budget_ms=10) after load / warm one, latency (median over q0)",
            ours["first_call"]["latency_ratio"]["median"],
            "<=",
            1.2,
            "correction steps first / warm: "
            + ", ".join(
                f"{a:.0f}/{b:.0f}"
                for a, b in zip(
                    ours["first_call"]["steps_first"], ours["first_call"]["steps_warm"], strict=True
                )
            ),
        ),
        t(
            "plan(budget_ms=10): calls more than 20 % over the budget (every model)",
            sum(m["budget"]["n_over"] for m in ms.values()),
            "==",
            0,
            f"per model {over}; the fixed workload more than 20 % over its median: {work}",
        ),
    ]


if __name__ == "__main__":
    sys.exit(main())
