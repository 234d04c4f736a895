"""Inertia-grade identification (issue 13): the noise-aware estimate's errors on the shipped
planner's trajectories, and the design criteria against each other on the same estimator.

UR5e, the 2 kg box of 0.10 x 0.08 x 0.12 m with its COM at (10, -20, 60) mm, paper noise (1 %
of |tau'| per sample and joint on the measured torque). 40 starts (``--quick``: 4) drawn by the
shipped planner (``Planner.random_start``, seed below: where the arm can rest under the safety
defaults, in the model's training region). From each q0 five trajectories:

- planned: ``Planner.load().plan(q0)`` (the shipped model, no budget);
- paper: ``design(model, q0, starts=2, rng=i, per_joint=True)``, the paper's criterion (eq. 8)
  with one amplitude set per joint;
- noise: the same with ``criterion="noise"`` (excite.excitation.weighting);
- friction: the same with ``criterion="friction"`` (excite.excitation.friction);
- shared: the paper's criterion with Table I's amplitudes shared by all joints.

Each is measured at Table I's 100 samples at 25 Hz and at 500 Hz over the same 4 s (2000
samples, q, dq and ddq given), 5 noise draws each (the same generator seeds for the three
trajectories), and estimated by the default noise-aware estimator (``estimate_noise_aware``:
the noise model a_j + b_j |tau| fitted from the residuals, three FGLS iterations, the
pseudo-inertia LMI). Errors by ``payload_error``; the medians over all q0 x draws. The solve
time is the wall time of each 500 Hz estimate (one BLAS thread). Coverage: the planned
trajectories of the first 25 q0 at 25 Hz, 40 draws each (1000 estimates, ``--quick``: 4 x 10):
how often each 95 % interval of the estimate (``est.uncertainty``: mass, the 3 COM components,
the 6 entries of the inertia about the COM) holds the truth; per quantity the mean over its
components, and the lowest component.

From logs (``simulate_log`` at 500 Hz, one period, ``estimate_from_logs`` as ``excite estimate``
runs it), the planned trajectories of the first 20 q0 (``--quick``: 2), 10 draws each: a clean
log (the reference); the same with viscous + Coulomb friction (2.0 .. 0.5 N m s/rad, 3.0 .. 1.0
N m over the joints) estimated with ``friction="viscous+coulomb"`` (goal: every median error
within 1.3x the clean log's, informative: one way the friction columns share the payload's
information) and without it (goal: flagged by the model check); the clean log estimated with
friction too (what the 12 friction unknowns cost where there is none); the same runs logged as
round trips (``simulate_log(round_trip=True)``: each period followed by the same motion
backwards, 4000 rows), clean and with friction estimated (goal: every median error within 1.3x
the clean round trip's) and positions only; the clean log
estimated with link masses 5 % off the robot's (goal: flagged); the clean log's positions only
(the estimator differentiates q; goal: inertia <= 3 %).

    python bench/bench_identification.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
import warnings
from pathlib import Path

import _common
import numpy as np
from threadpoolctl import threadpool_limits

from excite import Planner, design
from excite.dynamics import payload_regressor
from excite.estimation import (
    Friction,
    NoiseModel,
    estimate_from_logs,
    payload_error,
    read_log,
    simulate_log,
    simulate_torques,
    write_log,
)
from excite.estimation.noise import ArrayRows, estimate_noise_aware
from excite.rigid_body import InertialParameters, consistency_violations
from excite.robot import load_robot

SEED = 2026
DRAWS = 5
RATES = {"25 Hz (100 samples)": None, "500 Hz (2000 samples)": 500.0}
BOX = InertialParameters.box(2.0, [0.10, 0.08, 0.12], com=[0.01, -0.02, 0.06])
NOISE = NoiseModel("paper", 0.01)
METRICS = ("paper_pct", "mass_pct", "com_mm", "inertia_com_pct")
COVERAGE_Q0, COVERAGE_DRAWS = 25, 40
LOG_Q0, LOG_DRAWS, LOG_RATE = 20, 10, 500.0  # 200 logs per case: the medians
FRICTION = Friction(viscous=np.linspace(2.0, 0.5, 6), coulomb=np.linspace(3.0, 1.0, 6))
FLAG = "do not fit the model"  # the model check's warning
UPPER = np.triu_indices(3)  # the 6 entries of a symmetric 3 x 3
DESIGNS = {
    "paper": ("paper", True),
    "noise": ("noise", True),
    "friction": ("friction", True),
    "shared": ("paper", False),
}


def coverage(model, trajectories: list, draws: int, seed: int) -> dict:
    """Share of estimates whose 95 % intervals hold the truth, per quantity: mean and lowest
    over its components."""
    truth = {"mass": np.array([BOX.mass]), "com": BOX.com, "inertia_com": BOX.inertia_com[UPPER]}
    hits: dict[str, list] = {k: [] for k in truth}
    rng = np.random.default_rng(seed)
    for trajectory in trajectories:
        q, dq, ddq = trajectory.samples()
        y = payload_regressor(model, q, dq, ddq)
        for _ in range(draws):
            m = simulate_torques(model, BOX, q, dq, ddq, NOISE, rng)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est, _ = estimate_noise_aware(ArrayRows(y, m.load, np.abs(m.measured)))
            for name, value in truth.items():
                spread = getattr(est.uncertainty, name)
                low, high = (np.atleast_2d(a)[UPPER] if name == "inertia_com" else
                             np.atleast_1d(a) for a in (spread.low, spread.high))  # fmt: skip
                hits[name].append((low <= value) & (value <= high))
    rates = {k: np.mean(v, axis=0) for k, v in hits.items()}
    n = len(trajectories) * draws
    return {
        k: {"mean": float(r.mean()), "lowest": float(r.min()), "n": n} for k, r in rates.items()
    }


def errors(model, trajectory, rate, draw_seed: int) -> tuple[list[list[float]], list[float], int]:
    """[paper %, mass %, COM mm, inertia %] per draw, solve times (s), impossible estimates."""
    if rate is None:
        q, dq, ddq = trajectory.samples()
    else:
        _, q, dq, ddq = trajectory.resample(rate)
    y = payload_regressor(model, q, dq, ddq)
    rng = np.random.default_rng(draw_seed)
    rows, times, impossible = [], [], 0
    for _ in range(DRAWS):
        m = simulate_torques(model, BOX, q, dq, ddq, NOISE, rng)
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est, _ = estimate_noise_aware(ArrayRows(y, m.load, np.abs(m.measured)))
        times.append(time.perf_counter() - t0)
        impossible += bool(consistency_violations(est.phi, tol=1e-6))
        e = payload_error(est.phi, BOX.to_phi())
        rows.append([100 * e.paper, e.mass_pct, e.com_mm, e.inertia_com_pct])
    return rows, times, impossible


def from_logs(model, trajectories: list, draws: int, seed: int) -> dict:
    """Errors [paper %, mass %, COM mm, inertia %] per case, and how often the model check
    flagged each case, over the trajectories x draws."""
    heavier = dataclasses.replace(model, link_phi=model.link_phi * 1.05)
    cases = ("clean", "clean, friction modelled", "friction, modelled", "friction, not modelled",
             "link masses +5 %", "positions only", "round trip, clean",
             "round trip, friction, modelled", "round trip, positions only")  # fmt: skip
    found: dict[str, list] = {c: [] for c in cases}
    flagged = dict.fromkeys(cases, 0)
    with tempfile.TemporaryDirectory(prefix="bench_identification_") as tmp:
        k = 0
        for trajectory in trajectories:
            for _ in range(draws):
                k += 1
                clean, rough = (
                    simulate_log(model, trajectory, BOX, Path(tmp) / f"{name}{k}.csv", LOG_RATE,
                                 noise=NOISE, friction=f, rng=seed + k)
                    for name, f in (("c", None), ("f", FRICTION))
                )  # fmt: skip
                trip, trip_rough = (
                    simulate_log(model, trajectory, BOX, Path(tmp) / f"{name}{k}.csv", LOG_RATE,
                                 noise=NOISE, friction=f, rng=seed + k, round_trip=True)
                    for name, f in (("tc", None), ("tf", FRICTION))
                )  # fmt: skip
                trip_run = read_log(trip)
                trip_q = write_log(Path(tmp) / f"tq{k}.csv", trip_run.t, trip_run.q, trip_run.tau,
                                   info=trip_run.info)  # fmt: skip
                run = read_log(clean)
                only_q = write_log(Path(tmp) / f"q{k}.csv", run.t, run.q, run.tau, info=run.info)
                anonymous = write_log(Path(tmp) / f"a{k}.csv", run.t, run.q, run.tau, run.dq,
                                      run.ddq)  # fmt: skip
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    results = {
                        "clean": estimate_from_logs(model, clean),
                        "clean, friction modelled": estimate_from_logs(
                            model, clean, friction="viscous+coulomb"
                        ),
                        "friction, modelled": estimate_from_logs(
                            model, rough, friction="viscous+coulomb"
                        ),
                        "friction, not modelled": estimate_from_logs(model, rough),
                        "link masses +5 %": estimate_from_logs(heavier, anonymous),
                        "positions only": estimate_from_logs(model, only_q),
                        "round trip, clean": estimate_from_logs(model, trip),
                        "round trip, friction, modelled": estimate_from_logs(
                            model, trip_rough, friction="viscous+coulomb"
                        ),
                        "round trip, positions only": estimate_from_logs(model, trip_q),
                    }
                for case, r in results.items():
                    e = payload_error(r.estimate.phi, BOX.to_phi())
                    found[case].append([100 * e.paper, e.mass_pct, e.com_mm, e.inertia_com_pct])
                    flagged[case] += any(FLAG in w for w in r.warnings)
    n = len(trajectories) * draws
    return {
        case: {
            **{m: _common.pct(np.array(v)[:, j], 50) for j, m in enumerate(METRICS)},
            "flagged": flagged[case],
            "n": n,
        }
        for case, v in found.items()
    }


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_identification", args, "numpy", "scipy", "clarabel")
    threadpool_limits(1)
    n_q0 = 4 if args.quick else 40
    model = load_robot("ur5e")
    planner = Planner.load(robot=model)
    rng = np.random.default_rng(SEED)
    q0s = [planner.random_start(rng) for _ in range(n_q0)]
    kinds = ("planned", *DESIGNS)
    found = {k: {r: [] for r in RATES} for k in kinds}
    solve_s: list[float] = []
    impossible = 0
    design_s: dict[str, list[float]] = {k: [] for k in DESIGNS}
    planned: list = []
    for i, q0 in enumerate(q0s):
        trajectories = {"planned": planner.plan(q0)}
        for kind, (criterion, per_joint) in DESIGNS.items():
            t0 = time.perf_counter()
            trajectories[kind] = design(
                model, q0, starts=2, rng=i, criterion=criterion, per_joint=per_joint
            ).trajectory
            design_s[kind].append(time.perf_counter() - t0)
        for kind, trajectory in trajectories.items():
            for name, rate in RATES.items():
                rows, times, bad = errors(model, trajectory, rate, 1000 + i)
                found[kind][name].extend(rows)
                impossible += bad
                if rate is not None:
                    solve_s.extend(times)
        planned.append(trajectories["planned"])
        print(f"{i + 1}/{n_q0}", flush=True)
    cover_q0, cover_draws = (4, 10) if args.quick else (COVERAGE_Q0, COVERAGE_DRAWS)
    covered = coverage(model, planned[:cover_q0], cover_draws, SEED + 1)
    results: dict = {"errors": {}, "impossible": impossible, "n_q0": n_q0, "draws": DRAWS}
    results["coverage_95"] = covered
    log_q0 = 2 if args.quick else LOG_Q0
    logs = results["logs"] = from_logs(model, planned[:log_q0], LOG_DRAWS, SEED + 2)
    for kind in kinds:
        results["errors"][kind] = {}
        for name in RATES:
            a = np.array(found[kind][name])
            results["errors"][kind][name] = {
                m: {"median": _common.pct(a[:, j], 50), "p90": _common.pct(a[:, j], 90)}
                for j, m in enumerate(METRICS)
            }
    results["solve_s_500hz"] = _common.stats(solve_s)
    results["design_s"] = {k: _common.stats(v) for k, v in design_s.items()}
    results["noise_over_paper"] = {  # median of per-q0 ratios of the per-q0 medians
        name: {m: _ratio(found, name, j, n_q0) for j, m in enumerate(METRICS)} for name in RATES
    }
    low, high = (results["errors"]["planned"][n] for n in RATES)
    med = {m: low[m]["median"] for m in METRICS}
    targets = [
        _common.target(
            "planned, 25 Hz: paper metric / mass (%), COM (mm), inertia about the COM (%), medians",
            [med[m] for m in METRICS],
            "<=",
            [0.10, 0.1, 0.15, 6.0],
        ),
        _common.target(
            "planned, 500 Hz with q, dq, ddq: inertia about the COM (%), median",
            high["inertia_com_pct"]["median"],
            "<=",
            0.6,
        ),
        _common.target("physically impossible estimates", impossible, "==", 0),
        _common.target(
            "round-trip logs with friction, --friction: mass / COM / inertia median error over "
            "the clean round trip's",
            [
                logs["round trip, friction, modelled"][m] / logs["round trip, clean"][m]
                for m in METRICS[1:]
            ],
            "<=",
            [1.3] * 3,
            "one way (one period) "
            + " / ".join(
                f"{logs['friction, modelled'][m] / logs['clean'][m]:.3g}" for m in METRICS[1:]
            )
            + "; the round trip over the one-way clean log's "
            + " / ".join(
                f"{logs['round trip, friction, modelled'][m] / logs['clean'][m]:.3g}"
                for m in METRICS[1:]
            ),
        ),
        _common.target(
            "flagged by the model check: friction not modelled / link masses +5 % / clean "
            "(of each)",
            [logs[c]["flagged"] for c in ("friction, not modelled", "link masses +5 %", "clean")],
            "==",
            [logs["clean"]["n"], logs["clean"]["n"], 0],
        ),
        _common.target(
            "500 Hz log with q columns only: inertia about the COM (%), median",
            logs["positions only"]["inertia_com_pct"],
            "<=",
            3.0,
        ),
        _common.target(
            "95 % intervals: coverage of mass / COM / inertia about the COM (at least)",
            [c["mean"] for c in covered.values()],
            ">=",
            [0.92] * 3,
        ),
        _common.target(
            "95 % intervals: coverage of mass / COM / inertia about the COM (at most)",
            [c["mean"] for c in covered.values()],
            "<=",
            [0.98] * 3,
        ),
        _common.target(
            "solve time of 2000 samples (ms), median",
            1e3 * results["solve_s_500hz"]["median"],
            "<=",
            50,
        ),
    ]
    return run.write({"n_q0": n_q0, "draws": DRAWS, "seed": SEED}, results, targets)


def _ratio(found: dict, rate: str, j: int, n_q0: int) -> float:
    """Median over q0 of (noise design's median error) / (paper design's), metric j."""
    per = {k: np.array(found[k][rate])[:, j].reshape(n_q0, DRAWS) for k in ("noise", "paper")}
    return float(np.median(np.median(per["noise"], 1) / np.median(per["paper"], 1)))


if __name__ == "__main__":
    raise SystemExit(main())
