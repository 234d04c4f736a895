"""Benchmark: how often a design hardly excites the payload, and whether it says so.

Random start configurations over each built-in robot's default data-set region (its joint
limits less the trajectory's range, ``excite.dataset.settings.joint_limit_region``; seed 2027),
kept where the arm can rest under the default limits (``build_problem`` raises where it cannot:
in collision, or unable to hold its rated payload): 50 on the UR5e, 30 on the Puma 560. Each is
designed twice under the default limits with 8 random starts (``rng=i``): with shared amplitudes
(the default) and per joint (``per_joint=True``), each call timed. Per design: cond(Y_L) of the
plain regressor (``DesignResult.regressor_cond``) and whether ``PoorExcitationWarning`` was
raised. Targets: the warning comes exactly with the designs above ``POOR_CONDITION``; and where
a shared design is poorly excited, the per-joint design the warning recommends is not. One BLAS
thread.

    python bench/bench_excitation.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import sys
import time
import warnings

import _common
import numpy as np
from threadpoolctl import threadpool_limits

from excite.dataset.settings import joint_limit_region
from excite.exceptions import InvalidValueError, PoorExcitationWarning
from excite.excitation import SolverSettings, build_problem, design, warm
from excite.excitation.solver import POOR_CONDITION
from excite.robot import RobotModel, load_robot
from excite.trajectory import Limits

SEED = 2027
ROBOTS = {"ur5e": 50, "puma560": 30}
KINDS = {"shared": False, "per joint": True}


def starts(model: RobotModel, count: int) -> list[np.ndarray]:
    """``count`` starts in the robot's default region where the arm can rest."""
    region = joint_limit_region(model, Limits())
    rng, out = np.random.default_rng(SEED), []
    while len(out) < count:
        q0 = rng.uniform(region[:, 0], region[:, 1])
        try:
            build_problem(model, q0)
        except InvalidValueError:
            continue
        out.append(q0)
    return out


def solved(model: RobotModel, q0: np.ndarray, per_joint: bool, i: int, starts: int) -> dict:
    """One design: its regressor cond, whether it warned, status and time (s)."""
    solver = SolverSettings(starts=starts, per_joint=per_joint)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PoorExcitationWarning)
        result = design(model, q0, solver=solver, rng=i)
    warned = any(issubclass(w.category, PoorExcitationWarning) for w in caught)
    return {
        "regressor_cond": result.regressor_cond,
        "warned": warned,
        "status": result.status,
        "time_s": time.perf_counter() - t0,
    }


def summary(rows: list[dict]) -> dict:
    cond = np.array([r["regressor_cond"] for r in rows])
    poor = cond > POOR_CONDITION
    return {
        "cond": _common.stats(cond),  # (of the finite ones; a failed design counts as poor)
        "n_poor": int(poor.sum()),
        "n_warned": int(sum(r["warned"] for r in rows)),
        "n_warning_mismatch": int(sum(r["warned"] != p for r, p in zip(rows, poor, strict=True))),
        "time_s": _common.stats(np.array([r["time_s"] for r in rows])),
    }


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_excitation", args, "numpy", "scipy", "numba")
    threadpool_limits(1)
    n_starts = 2 if args.quick else 8
    warm()
    results: dict = {"robots": {}}
    mismatches, cured_fails = 0, 0
    for name, count in ROBOTS.items():
        model = load_robot(name)
        q0s = starts(model, 4 if args.quick else count)
        solved(model, q0s[0], False, 0, n_starts)  # warm-up, untimed
        rows: dict[str, list[dict]] = {kind: [] for kind in KINDS}
        for i, q0 in enumerate(q0s):
            for kind, per_joint in KINDS.items():
                rows[kind].append(solved(model, q0, per_joint, i, n_starts))
            shared, joint = (rows[k][-1]["regressor_cond"] for k in KINDS)
            print(f"{name} [{i + 1}/{len(q0s)}] cond shared {shared:.4g}, per joint {joint:.4g}")
        kinds = {kind: summary(r) for kind, r in rows.items()}
        poor = [r["regressor_cond"] > POOR_CONDITION for r in rows["shared"]]
        after = [j["regressor_cond"] for j, p in zip(rows["per joint"], poor, strict=True) if p]
        cured = {
            "n": len(after),
            "cond_max": float(max(after)) if after else None,
            "n_still_poor": int(sum(c > POOR_CONDITION for c in after)),
        }
        mismatches += sum(k["n_warning_mismatch"] for k in kinds.values())
        cured_fails += cured["n_still_poor"]
        results["robots"][name] = {
            "n_q0": len(q0s),
            "kinds": kinds,
            "per_joint_where_shared_is_poor": cured,
            "per_q0": {"q0": [q.tolist() for q in q0s], **rows},
        }
        print(f"{name}: {kinds['shared']['n_poor']} of {len(q0s)} shared designs poorly excited")
    targets = [
        _common.target(
            "designs whose warning does not match cond(Y_L) > 100 (both kinds, both robots)",
            mismatches,
            "==",
            0,
            "PoorExcitationWarning raised exactly for the poorly conditioned designs",
        ),
        _common.target(
            "per-joint designs still poorly excited where the shared design is",
            cured_fails,
            "==",
            0,
            "the cure the warning names",
        ),
    ]
    setup = {"robots": ROBOTS, "seed": SEED, "starts": n_starts, "poor_condition": POOR_CONDITION}
    return run.write(setup, results, targets)


if __name__ == "__main__":
    sys.exit(main())
