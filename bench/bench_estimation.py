"""Benchmark of payload estimation (paper Sec. IV.C, Fig. 4) on optimal, predicted and random
trajectories of the UR5e.

Test q0: the 400 with idx >= 1600 of ``data/ur5e-2000-seed0.sqlite``; their stored designs are
the optimal trajectories. Predicted: ``Planner.plan(q0)`` of our library model (best of 8
nearest) and of the cubic polynomial, both trained here on idx < 1600. Random: one feasible
random design per q0 (``build_problem(...).random_start``, rng [seed, i]; like every design it
is scaled to the boundary of (14)-(16)). Payloads: ``DEMO_PAYLOAD`` (2 kg box) and its double
(mass and inertia doubled, same COM: phi doubles, Fig. 4).

Per q0, trajectory and payload, 10 draws of the paper's noise (1 % of |tau'| per sample and
joint, on the measured tau') with common random numbers: draw r of q0 i and payload p is the
same for every trajectory (``simulate_torques`` with rng [seed, i, p, r]). Every estimator runs
on the same draw: OLS and WLS on all q0, the SDPs (Clarabel) on the first 100. Errors
by ``payload_error``; "impossible" = not physically consistent (``PayloadEstimate.consistent``:
pseudo-inertia PSD). Also a noise-free check, and the baseline-log variant on the optimal
trajectories: tau_L = tau' minus a second noisy log without the payload (no link model).

    python bench/bench_estimation.py [--data FILE] [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import itertools
import sys
import tempfile
import warnings
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import _common
import numpy as np

from excite.dataset import DatasetStore
from excite.dynamics import payload_regressor
from excite.estimation import METHODS, NoiseModel, estimate_payload, payload_error, simulate_torques
from excite.estimation.simulate import DEMO_PAYLOAD
from excite.exceptions import EstimationError
from excite.excitation import build_problem
from excite.learning import Planner, train
from excite.rigid_body import InertialParameters
from excite.robot import load_robot
from excite.trajectory import Amplitudes, FourierTrajectory

SEED = 2026
NOISE = NoiseModel("paper", 0.01)
EMPTY = InertialParameters.point_mass(0.0, (0.0, 0.0, 0.0))
DOUBLED = InertialParameters(2 * DEMO_PAYLOAD.mass, DEMO_PAYLOAD.com, 2 * DEMO_PAYLOAD.inertia_com)
PAYLOADS = {"2 kg": DEMO_PAYLOAD, "4 kg (doubled)": DOUBLED}
PREDICTED = {"ours": ("knn", 8), "polynomial": ("poly", 1)}  # name: (kind, candidates)
FIELDS = ("paper", "mass_pct", "com_mm", "inertia_com_pct", "solve_s", "impossible")


def evaluate(y: np.ndarray, tau: np.ndarray, method: str, payload: InertialParameters) -> list:
    """The FIELDS of one estimate (all nan if the solver failed)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = estimate_payload(y, tau.ravel(), method, n_joints=tau.shape[1])
    except EstimationError:
        return [np.nan] * len(FIELDS)
    e = payload_error(est.phi, payload.to_phi())
    return [e.paper, e.mass_pct, e.com_mm, e.inertia_com_pct, est.solve_time, not est.consistent]


def summary(draws: list[list]) -> dict[str, float]:
    v = np.array(draws, dtype=float)
    ok = np.isfinite(v[:, 4])
    med = {f"{f}_median": _common.pct(v[:, k], 50) for k, f in enumerate(FIELDS[:4])}
    return med | {
        "paper_p90": _common.pct(v[:, 0], 90),
        "solve_ms_median": 1e3 * _common.pct(v[:, 4], 50),
        "impossible_pct": 100 * float(np.mean(v[ok, 5])) if ok.any() else float("nan"),
        "n": len(v),
        "failed": int(np.sum(~ok)),
    }


def main() -> int:
    p = _common.parser(__doc__)
    p.add_argument("--data", type=Path, default=_common.DATA, help="the data set (%(default)s)")
    args = p.parse_args()
    run = _common.Run("bench_estimation", args, "numpy", "scipy", "clarabel")
    size, n_q0, n_sdp, reps, n_exact = (200, 6, 3, 2, 2) if args.quick else (2000, 400, 100, 10, 5)
    split = size * 4 // 5
    model = load_robot("ur5e")
    with DatasetStore.open(args.data) as db:
        rows, settings = db.arrays(), db.settings
    keep = (rows["idx"] >= split) & (rows["idx"] < size)
    q0s, designs = rows["q0"][keep][:n_q0], rows["amplitudes"][keep][:n_q0]
    spec, k = settings.spec, settings.spec.n_harmonics
    optimal = [Amplitudes.from_vector(a, k) for a in designs]
    trajectories = {
        "optimal": [FourierTrajectory(spec, *a) for a in zip(q0s, optimal, strict=True)]
    }
    with tempfile.TemporaryDirectory(prefix="bench_estimation_") as tmp:
        for name, (kind, candidates) in PREDICTED.items():
            path = Path(tmp) / f"{kind}.excite"
            train(args.data, kind, path, n_train=split, candidates=candidates, robot=model)
            planner = Planner.load(path, robot=model)
            trajectories[name] = [planner.plan(q0) for q0 in q0s]
    problem = build_problem(model, q0s[0], spec, settings.limits)
    trajectories["random"] = [
        FourierTrajectory(spec, q0, problem.at(q0).random_start(np.random.default_rng([SEED, i])))
        for i, q0 in enumerate(q0s)
    ]

    exact: dict[str, float] = defaultdict(float)
    errors: dict[tuple[str, str, str], list] = defaultdict(list)
    for i in range(n_q0):
        methods = METHODS if i < n_sdp else ("ols", "wls")
        for kind, trajs in trajectories.items():
            states = trajs[i].samples()
            y = payload_regressor(model, *states)
            for p, (p_name, payload) in enumerate(PAYLOADS.items()):
                if i < n_exact:
                    tau = simulate_torques(model, payload, *states, NoiseModel("none")).load
                    for method in METHODS:  # a failed solve counts as inf
                        err = evaluate(y, tau, method, payload)[0]
                        exact[method] = max(exact[method], np.inf if np.isnan(err) else err)
                for r in range(reps):
                    rng = np.random.default_rng([SEED, i, p, r])
                    m = simulate_torques(model, payload, *states, NOISE, rng)
                    logs = {kind: m.load}
                    if kind == "optimal":
                        rng_empty = np.random.default_rng([SEED, i, p, r, 1])
                        empty = simulate_torques(model, EMPTY, *states, NOISE, rng_empty)
                        logs["baseline log"] = m.measured - empty.measured
                    for label, tau in logs.items():
                        for method in methods:
                            errors[p_name, label, method].append(evaluate(y, tau, method, payload))
        print(f"q0 {i + 1}/{n_q0}", file=sys.stderr, flush=True)

    table: dict = defaultdict(lambda: defaultdict(dict))
    for (p_name, label, method), draws in errors.items():
        table[p_name][label][method] = summary(draws)
    pooled = {
        method: summary([d for (_, _, m), ds in errors.items() if m == method for d in ds])
        for method in METHODS
    }
    results = {"errors": table, "pooled": pooled, "noise_free_max": dict(exact)}
    setup = {"data": str(args.data), "split": split, "size": size, "n_q0": n_q0, "n_q0_sdp": n_sdp}
    setup |= {"reps": reps, "n_noise_free": n_exact, "seed": SEED, "noise": NOISE.__dict__}
    setup |= {
        "payloads": {k: v.to_phi().tolist() for k, v in PAYLOADS.items()},
        "predicted": PREDICTED,
    }
    return run.write(setup, results, targets(results))


def targets(results: dict) -> list[dict]:
    """The issue's targets, each over both payloads and every estimator."""
    e, pooled, t = results["errors"], results["pooled"], _common.target

    def worst(name: str, fn: Callable, kinds: list, op: str, bound: float, ratio: bool = False):
        """A target on fn (max or min) of the median error (%), or of its ratio to the optimal
        trajectories', over payloads, ``kinds`` and estimators; the note says where."""

        def value(key: tuple[str, str, str]) -> float:
            v, optimal = e[key[0]][key[1]][key[2]]["paper_median"], e[key[0]]["optimal"][key[2]]
            return v / optimal["paper_median"] if ratio else 100 * v

        key = fn(itertools.product(PAYLOADS, kinds, METHODS), key=value)
        return t(name, value(key), op, bound, f"{fn.__name__}: {', '.join(key)}")

    lmi, exact = pooled["lmi"], max(results["noise_free_max"].values())
    impossible = ", ".join(f"{m} {s['impossible_pct']:.1f} %" for m, s in pooled.items())
    return [
        t("noise-free: largest relative error of any estimator", exact, "<=", 1e-6),
        worst(
            "paper noise, optimal/predicted: median error (%)",
            max,
            ["optimal", *PREDICTED],
            "<=",
            1.5,
        ),
        worst(
            "predicted / optimal: ratio of the median errors", max, [*PREDICTED], "<=", 1.1, True
        ),
        worst("random / optimal: ratio of the median errors", min, ["random"], ">=", 1.5, True),
        t(
            "lmi: physically impossible estimates (%) / solver failures",
            [lmi["impossible_pct"], lmi["failed"]],
            "==",
            [0, 0],
            f"{lmi['n']} estimates; impossible: {impossible}",
        ),
        t("sdp: median solve time (ms)", pooled["sdp"]["solve_ms_median"], "<=", 50),
        worst("baseline log (no link model): median error (%)", max, ["baseline log"], "<=", 2),
    ]


if __name__ == "__main__":
    sys.exit(main())
