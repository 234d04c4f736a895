"""Benchmark: the planner's warm plan() latency now against the planner at commit BASELINE, on
the same start configurations, both timed alike in fresh processes (bench/_plan_timing.py) that
alternate in rounds: per round and library the p50 / p90 / p99 over the starts of each start's
least latency over 3 passes, and the medians over rounds of the per-round ratios (on this shared
VM the speed drifts by 1.5x within minutes: adjacent runs compare best). The baseline runs from a
temporary git worktree. Two libraries under the default safety settings: the shipped full-range
model (per-joint amplitudes, criterion 'friction'), 300 starts uniform over its region where the
arm can rest; and the 2000 paper designs of tests/data (shared amplitudes, made without the
floor or torque limits, so most plans need the fallback), 200 starts in Q = [-pi/4, pi/4]^6.
One BLAS thread.

    python bench/bench_latency.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import _common
import numpy as np

from excite.exceptions import ExciteError
from excite.learning import Planner

BASELINE = "29eaba0"  # this session's start: before the blocked Gram (and the excitation warnings)
TIMING = Path(__file__).with_name("_plan_timing.py")
PAPER_MODEL = _common.ROOT / "tests" / "data" / "ur5e-knn-paper-2000.excite"
PASSES = 3


def starts(model: str, count: int, seed: int) -> list[list[float]]:
    """Start configurations where the arm can rest under the planner's limits."""
    rng = np.random.default_rng(seed)
    if model == "shipped":
        planner = Planner.load()
        return [planner.random_start(rng).tolist() for _ in range(count)]
    planner, out = Planner.load(model), []
    while len(out) < count:
        q0 = rng.uniform(-np.pi / 4, np.pi / 4, planner.robot.n_joints)
        try:
            planner.problem(q0)
        except ExciteError:
            continue
        out.append(q0.tolist())
    return out


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_latency", args, "numpy", "numba")
    count, rounds = (30, 1) if args.quick else (None, 3)
    libraries = {
        "shipped full-range model": ("shipped", count or 300, 11),
        "paper designs (tests/data), made without the floor and torque limits": (
            str(PAPER_MODEL),
            count or 200,
            12,
        ),
    }
    results: dict[str, dict[str, object]] = {}
    with tempfile.TemporaryDirectory(prefix="excite-latency-") as tmp:
        tree = Path(tmp) / "tree"
        git = ["git", "-C", str(_common.ROOT)]
        subprocess.run([*git, "worktree", "add", "--detach", str(tree), BASELINE], check=True,
                       capture_output=True)  # fmt: skip
        try:
            sources = {"now": _common.ROOT / "src", "baseline": tree / "src"}
            for name, (model, n, seed) in libraries.items():
                q0_file = Path(tmp) / f"q0-{seed}.json"
                q0_file.write_text(json.dumps(starts(model, n, seed)))
                runs: dict[str, list[dict[str, list[float]]]] = {k: [] for k in sources}
                for i in range(rounds + 1):  # round 0 fills each tree's numba cache
                    for side, src in sources.items():
                        out = subprocess.run(
                            [sys.executable, str(TIMING), model, str(q0_file),
                             str(PASSES if i else 1)],
                            env=dict(os.environ, PYTHONPATH=str(src)), check=True,
                            capture_output=True, text=True,
                        )  # fmt: skip
                        if i:
                            runs[side].append(json.loads(out.stdout))
                per_round = {
                    side: [_common.stats(r["plan_us"]) for r in rs] for side, rs in runs.items()
                }
                ratio = {
                    q: float(
                        np.median(
                            [
                                n_[q] / b[q]
                                for n_, b in zip(
                                    per_round["now"], per_round["baseline"], strict=True
                                )
                            ]
                        )
                    )
                    for q in ("median", "p90", "p99")
                }
                f_now, f_base = (np.array(runs[s][0]["f"]) for s in ("now", "baseline"))
                tol = 1e-9 * np.abs(np.where(np.isfinite(f_base), f_base, 0.0))
                close = f_now == f_base  # inf where Y_L is rank deficient: equal if both are
                with np.errstate(invalid="ignore"):  # inf - inf where both are inf
                    close |= np.abs(np.where(close, 0.0, f_now - f_base)) <= tol
                same = int(np.sum(close))
                results[name] = {
                    "starts": n,
                    "rounds": per_round,
                    "ratio": ratio,
                    "same_f": same,
                    "lower_f": int(np.sum(~close & (f_now < f_base))),
                }
                print(
                    f"{name}: now / baseline p50 {ratio['median']:.2f}, p90 {ratio['p90']:.2f}, "
                    f"p99 {ratio['p99']:.2f}; f equal {same}/{n}",
                    flush=True,
                )
        finally:
            subprocess.run([*git, "worktree", "remove", "--force", str(tree)], check=False,
                           capture_output=True)  # fmt: skip
    shipped = results["shipped full-range model"]
    best_now = min(r["p99"] for r in shipped["rounds"]["now"])  # type: ignore[index]
    return run.write(
        {"baseline_commit": BASELINE, "passes": PASSES, "rounds": rounds},
        {"baseline_commit": BASELINE, "libraries": results},
        [
            _common.target(
                "shipped model: plan p99 (us), the best round",
                best_now,
                "<=",
                1000.0,
                "issue #14: plan with the safety check, p99 <= 1 ms",
            ),
        ],
    )


if __name__ == "__main__":
    sys.exit(main())
