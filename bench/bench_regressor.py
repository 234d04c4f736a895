"""Benchmark: the payload regressor Y_L and f = cond(Y_L) + 1/sigma_min(Y_L) against a
per-sample pinocchio loop, and start-up times.

UR5e, Table I trajectory (N = 100 samples at 25 Hz over 4 s, the shared amplitudes below), Y_L
600 x 10. pinocchio runs on our model converted (excite.testing.to_pinocchio), so every path
computes the same Y_L and f (checked). Also: the first payload_regressor call in a fresh process
with an empty and then a filled numba cache, and `excite --version`. And the design objective
and its gradient against the core as it was at commit BASELINE (issue #15's "today's kernel"),
both timed alike in fresh processes (bench/_objective_timing.py), alternating in seven rounds:
the median over rounds of the per-round ratio (on this shared VM the speed drifts by 1.5x within
minutes: adjacent runs compare best), and each side's best median; the baseline runs from a
temporary git worktree. And the weighted criterion of the shipped model ('friction', per-joint
amplitudes, the shipped model's plan from the same start): its value and its gradient,
compiled, against the numpy route the compiled gradient replaced, in the same run.

    python bench/bench_regressor.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common
import numpy as np

from excite.dynamics import payload_regressor
from excite.excitation import ExcitationObjective
from excite.learning import Planner
from excite.robot import load_robot
from excite.testing import pinocchio_payload_regressor, to_pinocchio
from excite.trajectory import Amplitudes, FourierTrajectory, TrajectorySpec

BASELINE = "24125ec"  # the last commit before the faster core (issue #15, item 1)
TIMING = Path(__file__).with_name("_objective_timing.py")
Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
AMPLITUDES = Amplitudes(np.array([0.2, -0.1, 0.0]), np.array([0.1, -0.05, -0.05]))
FIRST_CALL = (
    "import time;t=time.perf_counter();import numpy as np;"
    "from excite.robot import load_robot;from excite.dynamics import payload_regressor;"
    "q=np.zeros((100,6));payload_regressor(load_robot(),q,q,q);print(time.perf_counter()-t)"
)


def svd_f(y: np.ndarray) -> float:
    s = np.linalg.svd(y, compute_uv=False)
    return float(s[0] / s[-1] + 1.0 / s[-1])


def numpy_route(objective: ExcitationObjective, x: np.ndarray) -> tuple[float, np.ndarray]:
    """f and df/dx by the general route: the forward pass, the SVD and the reverse pass in
    numpy (what value_and_grad ran for the weighted criteria before their compiled kernel)."""
    f, gradient = objective._value_then_gradient(x)
    return f, gradient()


def wall_s(command: list[str], env: dict[str, str] | None = None) -> tuple[float, str]:
    """Wall time of a command (s) and the last word of its output; raises if it fails."""
    t0 = time.perf_counter()
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return time.perf_counter() - t0, done.stdout.split()[-1]


def core_against_baseline(calls: int, min_s: float, rounds: int = 7) -> dict[str, object]:
    """The objective's value and gradient per call (us) now and at BASELINE, each the best of
    ``rounds`` fresh-process medians, the rounds alternating; the speed-ups are medians of the
    per-round ratios."""
    root = _common.ROOT
    point = [json.dumps(Q0.tolist()), json.dumps(AMPLITUDES.vector.tolist())]
    with tempfile.TemporaryDirectory(prefix="excite-baseline-") as tmp:
        tree = Path(tmp) / "tree"
        git = ["git", "-C", str(root)]
        subprocess.run([*git, "worktree", "add", "--detach", str(tree), BASELINE], check=True,
                       capture_output=True)  # fmt: skip
        try:
            sources = {"now": root / "src", "baseline": tree / "src"}
            runs: dict[str, list[dict[str, float]]] = {k: [] for k in sources}
            for i in range(rounds + 1):  # round 0 fills each tree's numba cache: not counted
                for name, src in sources.items():
                    env = dict(os.environ, PYTHONPATH=str(src))
                    out = subprocess.run(
                        [sys.executable, str(TIMING), str(calls if i else 20),
                         str(min_s if i else 0), *point],
                        env=env, check=True, capture_output=True, text=True,
                    )  # fmt: skip
                    if i:
                        runs[name].append(json.loads(out.stdout))
        finally:
            subprocess.run([*git, "worktree", "remove", "--force", str(tree)], check=False,
                           capture_output=True)  # fmt: skip
    best = {
        name: {k: min(r[k] for r in rs) for k in ("value_us", "gradient_us")}
        for name, rs in runs.items()
    }
    speedup = {
        f"{k.removesuffix('_us')}_speedup": float(
            np.median([b[k] / n[k] for b, n in zip(runs["baseline"], runs["now"], strict=True)])
        )
        for k in ("value_us", "gradient_us")
    }
    return {
        "baseline_commit": BASELINE,
        **best,
        "f": {name: rs[0]["f"] for name, rs in runs.items()},
        **speedup,
        "rounds": runs,
    }


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_regressor", args, "numpy", "numba", "pin")
    calls, min_s = (300, 0.2) if args.quick else (2000, 2.0)
    model = load_robot("ur5e")
    q, dq, ddq = FourierTrajectory(TrajectorySpec(), Q0, AMPLITUDES).samples()
    objective = ExcitationObjective(model, Q0)
    x = AMPLITUDES.vector
    friction = ExcitationObjective(model, Q0, per_joint=True, criterion="friction")
    x_joints = Planner.load().predict(Q0)  # the shipped model's plan: S well conditioned
    pm = to_pinocchio(model)
    data = pm.createData()

    paths = {
        "design_objective": lambda: objective.value(x),
        "design_gradient": lambda: objective.value_and_grad(x),
        "payload_regressor": lambda: payload_regressor(model, q, dq, ddq),
        "payload_regressor+svd": lambda: svd_f(payload_regressor(model, q, dq, ddq)),
        "reference+svd": lambda: svd_f(payload_regressor(model, q, dq, ddq, reference=True)),
        "pinocchio": lambda: pinocchio_payload_regressor(pm, data, q, dq, ddq),
        "pinocchio+svd": lambda: svd_f(pinocchio_payload_regressor(pm, data, q, dq, ddq)),
        "friction_objective": lambda: friction.value(x_joints),
        "friction_gradient": lambda: friction.value_and_grad(x_joints),
        "friction_gradient_numpy": lambda: numpy_route(friction, x_joints),
    }
    y = paths["payload_regressor"]()
    y_diff = max(
        float(np.max(np.abs(other - y)))
        for other in (paths["pinocchio"](), payload_regressor(model, q, dq, ddq, reference=True))
    )
    f = {k: paths[k]() for k in paths if k == "design_objective" or k.endswith("+svd")}
    f_diff = max(abs(v / f["pinocchio+svd"] - 1) for v in f.values())
    print(f"max |Y - Y_other| = {y_diff:.2e}, f relative difference {f_diff:.2e}", flush=True)
    compiled, numpy_grad = paths["friction_gradient"]()[1], numpy_route(friction, x_joints)[1]
    friction_diff = float(np.max(np.abs(compiled - numpy_grad)) / np.max(np.abs(numpy_grad)))
    print(f"'friction' gradient: compiled against numpy, {friction_diff:.2e} relative", flush=True)

    timings = {}
    for name, fn in paths.items():
        t = _common.call_times(lambda _, fn=fn: fn(), [None], calls, min_s) * 1e6
        timings[name] = {
            "median_us": _common.pct(t, 50),
            "p90_us": _common.pct(t, 90),
            "calls": t.size,
        }
        print(f"  {name:<22} median {timings[name]['median_us']:8.1f} us", flush=True)
    core = core_against_baseline(calls, min_s)
    print(
        f"  against {BASELINE}: value {core['value_speedup']:.2f}x, "
        f"gradient {core['gradient_speedup']:.2f}x faster",
        flush=True,
    )
    with tempfile.TemporaryDirectory(prefix="excite-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)  # the first run fills the empty cache
        first = [float(wall_s([sys.executable, "-c", FIRST_CALL], env)[1]) for _ in range(2)]
    exe = shutil.which("excite")
    version = float(np.median([wall_s([exe, "--version"])[0] for _ in range(3)])) if exe else None
    startup = {"cold_cache_s": first[0], "warm_cache_s": first[1], "version_command_s": version}
    settings = {"robot": "ur5e", "q0": Q0.tolist(), "A": AMPLITUDES.A.tolist(), "calls": calls}
    agree = max(y_diff, f_diff)
    value_us = timings["design_objective"]["median_us"]
    gradient_over_value = timings["design_gradient"]["median_us"] / value_us
    loop_over_objective = timings["pinocchio+svd"]["median_us"] / value_us
    friction_us = {k: timings[f"friction_{k}"]["median_us"] for k in ("objective", "gradient")}
    weighted = {
        "gradient_over_value": friction_us["gradient"] / friction_us["objective"],
        "speedup_over_numpy": timings["friction_gradient_numpy"]["median_us"]
        / friction_us["gradient"],
        "max_rel_diff": friction_diff,
    }
    return run.write(
        settings | {"B": AMPLITUDES.B.tolist(), "min_s": min_s, "spec": TrajectorySpec().to_dict()},
        {
            "timings": timings,
            "max_abs_diff_y": y_diff,
            "f_rel_diff": f_diff,
            "startup": startup,
            "core": core,
            "gradient_over_value": gradient_over_value,
            "weighted": weighted,
        },
        [
            _common.target(
                "every path: max |Y - Y_pinocchio| and f relative difference", agree, "<=", 1e-9
            ),
            _common.target(
                "design objective (us), median",
                timings["design_objective"]["median_us"],
                "<=",
                12.0,
                "issue #15: Table I on the UR5e, one core",
            ),
            _common.target(
                "design objective: speed-up over the pinocchio loop + SVD (Y_L + f)",
                loop_over_objective,
                ">=",
                29.0,
                "12 us on the issue's machine, where 37 us was 9.4x that loop",
            ),
            _common.target("objective + gradient / objective", gradient_over_value, "<=", 2.5),
            _common.target(
                "criterion 'friction': compiled gradient against the numpy route, max relative "
                "difference",
                friction_diff,
                "<=",
                1e-9,
            ),
        ],
    )


if __name__ == "__main__":
    sys.exit(main())
