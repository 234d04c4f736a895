"""Safe by an independent check: designs and plans from 1000 random collision-free starts.

For the built-in UR5e and example-robot-data's UR10 URDF, on a floor at z = 0 with one box (the
tests' crate, 0.3 x 0.3 x 0.4 m at (0.45, 0.35, 0.2)), 0.02 m clearance, the default safety
settings (ddq(0) = 0, torque limits: the UR5e's rated 5 kg, 10 kg declared for the UR10): 1000
start configurations drawn across the usable joint range (the data sets' default region) and
kept where the arm can rest (seed 2027). From each: ``design`` (2 random starts) and ``plan``
(the UR5e: the shipped model; the UR10: a 40-design library made here), and every returned
trajectory is checked by code that shares nothing with excite's kernels, the tests' own
(``tests/``): the limits (14)-(16) and ddq(0) = 0 on the 20x grid, the joint torques by
pinocchio's RNEA on the 20x grid, and the least distance by coal (pinocchio places the bodies:
the UR5e's capsules; the UR10's own collision meshes, which the capsules contain) at every
200th point of the 20x grid and the 11 points around excite's least distance.

    python bench/bench_coal.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import _common
import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(_common.ROOT / "tests"))  # the tests' independent checks

from conftest import assert_feasible, erd_urdf, restable_q0
from excite.dataset import generate
from excite.excitation import SolverSettings, design
from excite.learning import Planner, train
from excite.robot import load_robot
from test_clearance import TABLE, CoalScene, dense_q
from test_safety import pinocchio_torque_ratio

SEED = 2027
CLEARANCE = 0.02  # m, TABLE's
STRIDE, AROUND = 200, 5  # coal at every 200th point of the 20x grid, and +-5 around the least
UR10_PAYLOAD, UR10_LIBRARY = 10.0, 40


def verdict(model: Any, scene: CoalScene, trajectory: Any, limits: Any) -> dict[str, Any]:
    """The independent checks of one returned trajectory."""
    try:
        assert_feasible(model, trajectory, trajectory.q0, limits, tol=1e-8, rest_tol=1e-12)
        limits_ok = True
    except AssertionError:
        limits_ok = False
    ddq0 = float(np.max(np.abs(trajectory.at(0.0)[2])))
    torque = pinocchio_torque_ratio(model, trajectory, limits)
    q = dense_q(trajectory)
    d, _ = scene.checks.distances(q, False)
    worst = int(np.argmin(np.min(d, axis=1)))
    points = np.union1d(np.arange(0, len(q), STRIDE), np.arange(worst - AROUND, worst + AROUND + 1))
    least, pair = scene.least_distance(q[points % len(q)])
    safe = limits_ok and ddq0 <= 1e-12 and torque <= 1.0 + 1e-9 and least >= CLEARANCE - 1e-6
    return {"safe": safe, "coal_m": least, "pair": pair, "torque": torque, "limits": limits_ok}


def summary(rows: list[dict[str, Any]], seconds: list[float]) -> dict[str, Any]:
    coal = np.array([r["coal_m"] for r in rows])
    unsafe = [r for r in rows if not r["safe"]]
    return {
        "n": len(rows),
        "n_unsafe": len(unsafe),
        "unsafe": [{k: v for k, v in r.items() if k != "safe"} for r in unsafe[:5]],
        "coal_least_m": float(coal.min()),
        "coal_median_m": float(np.median(coal)),
        "torque_max": float(max(r["torque"] for r in rows)),
        "time_s": _common.stats(seconds),
    }


def bench_robot(name: str, n: int, tmp: Path) -> dict[str, Any]:
    """Designs and plans of one robot from n starts, each checked."""
    if name == "ur5e":
        model, limits, urdf = load_robot("ur5e"), TABLE, None
        shipped = Planner.load()
        planner = shipped.with_limits(replace(shipped.limits, environment=TABLE.environment))
    else:
        urdf = erd_urdf("ur_description/urdf/ur10_robot.urdf")
        model, limits = load_robot(urdf), replace(TABLE, max_payload=UR10_PAYLOAD)
        store = generate(
            model, UR10_LIBRARY, tmp / "ur10.sqlite", rng=0, limits=limits,
            solver=SolverSettings(starts=2), workers=1,
        )  # fmt: skip
        store.close()
        planner = Planner(train(tmp / "ur10.sqlite", "knn", params={"k": 8}, candidates=8))
    scene = CoalScene(model, limits, urdf=urdf)
    out: dict[str, Any] = {}
    rows: dict[str, list] = {"design": [], "plan": []}
    times: dict[str, list] = {"design": [], "plan": []}
    for i, q0 in enumerate(restable_q0(model, n, seed=SEED, limits=limits)):
        t0 = time.perf_counter()
        result = design(model, q0, limits=limits, solver=SolverSettings(starts=2), rng=i)
        t1 = time.perf_counter()
        planned = planner.plan(q0)
        t2 = time.perf_counter()
        times["design"].append(t1 - t0)
        times["plan"].append(t2 - t1)
        rows["design"].append(verdict(model, scene, result.trajectory, limits))
        rows["plan"].append(verdict(model, scene, planned, planner.limits))
        if (i + 1) % 100 == 0:
            print(f"{name}: {i + 1}/{n}", flush=True)
    for kind in rows:
        out[kind] = summary(rows[kind], times[kind])
    out["geometry"] = "URDF collision meshes" if urdf else "excite's capsules"
    return out


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_coal", args, "numpy", "scipy", "numba", "pin", "coal")
    threadpool_limits(1)
    n = 20 if args.quick else 1000
    with tempfile.TemporaryDirectory(prefix="bench_coal_") as tmp:
        robots = {name: bench_robot(name, n, Path(tmp)) for name in ("ur5e", "ur10")}
    setup = {"n": n, "seed": SEED, "clearance_m": CLEARANCE, "stride": STRIDE, "around": AROUND}
    setup |= {"ur10_payload_kg": UR10_PAYLOAD, "ur10_library": UR10_LIBRARY, "design_starts": 2}
    targets = [
        _common.target(
            f"{name} {kind}: trajectories failing an independent check (of {r[kind]['n']})",
            r[kind]["n_unsafe"],
            "==",
            0,
            f"least coal distance {1e3 * r[kind]['coal_least_m']:.1f} mm ({r['geometry']}), "
            f"max |tau| / tau_max {r[kind]['torque_max']:.3f}",
        )
        for name, r in robots.items()
        for kind in ("design", "plan")
    ]
    return run.write(setup, {"robots": robots}, targets)


if __name__ == "__main__":
    sys.exit(main())
