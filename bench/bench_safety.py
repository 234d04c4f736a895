"""What safety costs: Problem 1 on the UR5e with and without each safety constraint.

200 random q0 ~ U([-pi/4, pi/4]^6) (seed 2026), drawn one at a time and kept where the arm can
rest under the default limits (``build_problem(model, q0)`` raises an ``InvalidValueError``,
e.g. CollisionError or StartConfigurationError, where it cannot; redrawn until 200 are kept).
Each q0 is solved under five ``Limits``, one after the other, with the same 8 random starts
(``design(model, q0, limits=limits, solver=SolverSettings(starts=8), rng=i)``), each call timed
with time.perf_counter:

- default: ``Limits()``: ddq(0) = 0, torque limits with the rated 5 kg payload, collision
  avoidance (floor z = 0, 0.02 m clearance, self collisions, 0.1 m payload sphere);
- no clearance / no torque limits / no smooth start: the default less that one constraint;
- paper: ``Limits.paper()``, none of the three.

Per configuration: solve time (median, p90), f (median of the finite ones; a 'failed' design
has f = inf and is counted apart), the median over q0 of f / f(paper), designs with status
'ok'; for the default also the clearance kept (median, min) and max |tau| / tau_max (median).
The target: the median over q0 of time(default) / time(no clearance). One BLAS thread; one
untimed design per configuration first (warm-up).

    python bench/bench_safety.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict

import _common
import numpy as np
from threadpoolctl import threadpool_limits

from excite.exceptions import InvalidValueError
from excite.excitation import SolverSettings, build_problem, design, warm
from excite.robot import load_robot
from excite.trajectory import Limits

SEED = 2026
CONFIGS = {
    "default": Limits(),
    "no clearance": Limits(collisions=False),
    "no torque limits": Limits(torque_limits=False),
    "no smooth start": Limits(zero_initial_acceleration=False),
    "paper": Limits.paper(),
}


def floats(v: list) -> np.ndarray:
    """The values as floats, None as nan."""
    return np.array([np.nan if x is None else x for x in v], dtype=float)


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_safety", args, "numpy", "scipy", "numba")
    threadpool_limits(1)
    n_q0, starts = (6, 2) if args.quick else (200, 8)
    model, solver = load_robot("ur5e"), SolverSettings(starts=starts)
    rng, q0s, rejected = np.random.default_rng(SEED), [], 0
    while len(q0s) < n_q0:
        q0 = rng.uniform(-np.pi / 4, np.pi / 4, model.n_joints)
        try:
            build_problem(model, q0)
        except InvalidValueError:
            rejected += 1
            continue
        q0s.append(q0)
    warm()
    for limits in CONFIGS.values():
        design(model, q0s[0], limits=limits, solver=solver, rng=SEED)

    rows: dict[str, dict[str, list]] = {c: defaultdict(list) for c in CONFIGS}
    for i, q0 in enumerate(q0s):
        for name, limits in CONFIGS.items():
            t0 = time.perf_counter()
            res = design(model, q0, limits=limits, solver=solver, rng=i)
            row = rows[name]
            row["time_s"].append(time.perf_counter() - t0)
            row["f"].append(res.f)
            row["status"].append(res.status)
            row["min_clearance"].append(res.min_clearance)
            row["torque_ratio"].append(res.torque_ratio)
        times = ", ".join(f"{c} {rows[c]['time_s'][-1]:.3f}" for c in CONFIGS)
        print(f"[{i + 1}/{n_q0}] s: {times}; f default {rows['default']['f'][-1]:.4f}", flush=True)

    f_paper = floats(rows["paper"]["f"])
    configs = {}
    for name, row in rows.items():
        f, t = floats(row["f"]), floats(row["time_s"])
        both = np.isfinite(f) & np.isfinite(f_paper)
        configs[name] = {
            "time_s": _common.stats(t),
            "f_median": _common.pct(f, 50),
            "f_over_paper": _common.stats(np.where(both, f / f_paper, np.nan)),
            "n_ok": sum(s == "ok" for s in row["status"]),
            "n_failed": int(np.sum(~np.isfinite(f))),
        }
    default = rows["default"]
    clearance, torque = floats(default["min_clearance"]), floats(default["torque_ratio"])
    ratio = floats(default["time_s"]) / floats(rows["no clearance"]["time_s"])
    results = {
        "configs": configs,
        "clearance_time_ratio": _common.stats(ratio),
        "default_min_clearance_m": {
            "median": _common.pct(clearance, 50),
            "min": _common.pct(clearance, 0),
        },
        "default_torque_ratio_median": _common.pct(torque, 50),
        "per_q0": {
            "q0": [q.tolist() for q in q0s],
            **{c: dict(r) for c, r in rows.items()},
        },
    }
    for name, c in configs.items():
        print(
            f"{name}: time median {c['time_s']['median']:.3f} s, p90 {c['time_s']['p90']:.3f} s, "
            f"f median {c['f_median']:.4f}, f/f(paper) {c['f_over_paper']['median']:.4f}, "
            f"ok {c['n_ok']}/{n_q0}, failed {c['n_failed']}"
        )
    print(
        f"default: clearance median {results['default_min_clearance_m']['median']:.4f} m, "
        f"min {results['default_min_clearance_m']['min']:.4f} m; torque ratio median "
        f"{results['default_torque_ratio_median']:.3f}; time(default)/time(no clearance) "
        f"median {results['clearance_time_ratio']['median']:.2f}"
    )
    targets = [
        _common.target(
            "clearance costs at most 2x the solve time",
            results["clearance_time_ratio"]["median"],
            "<=",
            2.0,
            "median over q0 of time(default) / time(no clearance)",
        )
    ]
    setup = {"robot": "ur5e", "n_q0": n_q0, "n_rejected": rejected, "seed": SEED}
    setup |= {"solver": solver.to_dict(), "limits": {c: v.to_dict() for c, v in CONFIGS.items()}}
    return run.write(setup, results, targets)


if __name__ == "__main__":
    sys.exit(main())
