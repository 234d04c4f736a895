"""The paper's Section IV protocol, end to end, with its four figures and a Markdown report.

Sample M start configurations in Q, solve Problem 1 for each (reusing a matching data set),
train the paper's cubic polynomial and GP and our best-of-k nearest-neighbour library on the
first 80 %, then on the rest compare design-solver and online times (Fig. 1), objective values
(Fig. 2) and payload-estimation accuracy for the 2 kg payload and the doubled one (Fig. 3-4).
Everything runs under the paper's exact constraints (``Limits.paper()``: ddq(0) free, no torque
limits), not excite's safer defaults.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite._files import atomic_output
from excite._json import dumps
from excite._provenance import machine, versions
from excite._validation import as_rng
from excite.dataset.generation import generate
from excite.dataset.settings import PAPER_REGION
from excite.dataset.store import DatasetStore
from excite.dynamics.regressor import payload_regressor
from excite.estimation.accuracy import relative_error
from excite.estimation.estimators import estimate_payload
from excite.estimation.simulate import DEMO_PAYLOAD, NoiseModel, simulate_torques
from excite.exceptions import InvalidValueError, SmallMotionWarning
from excite.excitation.solver import SolverSettings
from excite.learning.planner import Planner
from excite.learning.training import train
from excite.rigid_body.inertia import InertialParameters
from excite.robot import load_robot
from excite.robot.model import RobotModel
from excite.trajectory.constraints import Limits
from excite.trajectory.fourier import Amplitudes, FourierTrajectory

Array = NDArray[np.float64]
MODELS = {"polynomial": ("poly", {}), "GP": ("gp", {}), "ours (best of 8 NN)": ("knn", {"k": 8})}
OPTIMAL = "optimal (solver)"


@dataclass(frozen=True)
class Settings:
    """The protocol's size: M start configurations, solver starts, noise draws per trajectory."""

    robot: str = "ur5e"
    n: int = 2000
    seed: int = 0
    starts: int = 8
    reps: int = 10
    train_fraction: float = 0.8
    workers: int | None = None

    def __post_init__(self) -> None:
        n_train = round(self.train_fraction * self.n)
        if n_train < 2 or self.n - n_train < 1:
            raise InvalidValueError(
                f"the protocol needs n >= 3 start configurations ({self.train_fraction:.0%} to "
                f"train on, the rest to test), got {self.n}"
            )

    @classmethod
    def quick(cls, robot: str = "ur5e", seed: int = 0) -> Settings:
        return cls(robot=robot, n=40, seed=seed, starts=2, reps=2)


def _stats(values: Array) -> dict[str, float]:
    v = np.asarray(values, float)
    return {
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "max": float(v.max()),
    }


def _check_reused(path: Path, n: int) -> None:
    """A data set given to reuse must exist and hold n start configurations (its first n are
    used; it is not grown); the settings are checked when it is opened."""
    if not path.is_file():
        raise InvalidValueError(f"--data {path}: no such data set (leave --data out to make one)")
    with DatasetStore.open(path) as store:
        held = int(store.meta.get("n_requested", 0))
    if n > held:
        raise InvalidValueError(
            f"--data {path} holds {held} start configurations, fewer than n = {n}: give --n "
            f"{held} or less (a reused data set is not grown)"
        )


def _train_planners(
    settings: Settings, model: RobotModel, store_path: Path, out_dir: Path, n_train: int
) -> tuple[dict[str, Planner], dict[str, float]]:
    """The paper's two regressions and our library, trained on the first n_train designs."""
    planners, train_time = {}, {}
    for name, (kind, params) in MODELS.items():
        t1 = time.perf_counter()
        path = out_dir / "models" / f"{model.name}-{kind}.excite"
        k = int(params.get("k", 1))
        train(store_path, kind, path, params=params, n_train=n_train, candidates=k, robot=model)
        train_time[name] = time.perf_counter() - t1
        planners[name] = Planner.load(path, robot=model, limits=Limits.paper())
    return planners, train_time


def _plan_all(
    planners: dict[str, Planner], q0_test: Array
) -> tuple[dict[str, list[FourierTrajectory]], dict[str, Array], dict[str, Array]]:
    """Every planner's (warm) trajectory for every test q0, its latency (s) and f."""
    trajectories: dict[str, list[FourierTrajectory]] = {}
    times, fs = {}, {}
    for name, planner in planners.items():
        runs = []
        for q in q0_test:
            with warnings.catch_warnings():  # a scaled plan is measured here, by its f
                warnings.simplefilter("ignore", SmallMotionWarning)
                planner.plan(q)
                runs.append(planner.plan(q))
        trajectories[name] = list(runs)
        times[name] = np.array([r.elapsed_s for r in runs])
        fs[name] = np.array([r.f for r in runs])
    return trajectories, times, fs


def _estimation_errors(
    model: RobotModel,
    runs: list[FourierTrajectory],
    payload: InertialParameters,
    reps: int,
    rng: Any,
) -> Array:
    """Mean paper-metric error of the paper's SDP over ``reps`` noise draws per trajectory."""
    noise, phi, errs = NoiseModel("paper", 0.01), payload.to_phi(), []
    for run in runs:
        q, dq, ddq = run.samples()
        y = payload_regressor(model, q, dq, ddq)
        err = 0.0
        for _ in range(reps):
            tau = simulate_torques(model, payload, q, dq, ddq, noise, rng).load.ravel()
            err += relative_error(estimate_payload(y, tau, "sdp").phi, phi)
        errs.append(err / reps)
    return np.array(errs)


def _figures(
    out_dir: Path, times: dict[str, Array], fs: dict[str, Array], accuracy: dict[str, Any]
) -> list[Path]:
    from excite.plots import box_plot

    metric = "||phi_hat - phi|| / ||phi|| [%]"
    return [
        box_plot(
            times,
            out_dir / "fig1_computation_time.png",
            "Fig. 1: computation time per q0",
            "time [s]",
            log=True,
        ),
        box_plot(
            fs, out_dir / "fig2_objective.png", "Fig. 2: objective f = cond + 1/sigma_min", "f"
        ),
        box_plot(
            {k: 100 * v for k, v in accuracy["2 kg"].items()},
            out_dir / "fig3_estimation.png",
            "Fig. 3: estimation accuracy, 2 kg payload",
            metric,
        ),
        box_plot(
            {k: 100 * v for k, v in accuracy["4 kg (doubled)"].items()},
            out_dir / "fig4_estimation_doubled.png",
            "Fig. 4: estimation accuracy, doubled payload",
            metric,
        ),
    ]


def _provenance_block() -> dict[str, Any]:
    """When, where and with which versions the results were made."""
    return {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": machine(),
        "versions": versions("numpy", "scipy", "numba", "scikit-learn", "clarabel"),
    }


def reproduce(
    settings: Settings,
    out: str | Path,
    data: str | Path | None = None,
    log: Callable[[str], None] = lambda s: None,
) -> dict[str, Any]:
    """Run the protocol; write figures, ``report.md`` and ``results.json`` to ``out``."""
    out_dir = Path(out)
    model = load_robot(settings.robot)
    name = f"dataset-{model.name}-n{settings.n}-seed{settings.seed}.sqlite"
    store_path = Path(data) if data else out_dir / name
    if data:
        _check_reused(store_path, settings.n)
    log(f"1/4 solving Problem 1 for {settings.n} start configurations -> {store_path}")
    t0 = time.perf_counter()
    solver = SolverSettings(starts=settings.starts)
    generate(
        model, settings.n, store_path, settings.seed, limits=Limits.paper(), solver=solver,
        region=PAPER_REGION, workers=settings.workers,
    ).close()  # fmt: skip
    with DatasetStore.open(store_path) as store:
        arrays = store.arrays()
    n_train = round(settings.train_fraction * settings.n)
    test = (arrays["idx"] >= n_train) & (arrays["idx"] < settings.n)  # a reused set may hold more
    q0_test, f_opt, amp_opt = arrays["q0"][test], arrays["f"][test], arrays["amplitudes"][test]
    log(
        f"    {len(arrays['idx'])} solved in {time.perf_counter() - t0:.0f} s; "
        f"train on idx < {n_train}, test on {int(test.sum())}"
    )
    log("2/4 training the models")
    planners, train_time = _train_planners(settings, model, store_path, out_dir, n_train)
    log("3/4 planning the test trajectories online")
    spec = next(iter(planners.values())).spec
    trajectories, online_time, f_planned = _plan_all(planners, q0_test)
    trajectories = {
        OPTIMAL: [
            FourierTrajectory(spec, q, Amplitudes.from_vector(a, spec.n_harmonics))
            for q, a in zip(q0_test, amp_opt, strict=True)
        ],
        **trajectories,
    }
    log(
        f"4/4 estimating the payload ({settings.reps} noise draws per trajectory, SDP of the paper)"
    )
    rng = as_rng(settings.seed, "seed")
    doubled = InertialParameters(
        2 * DEMO_PAYLOAD.mass, DEMO_PAYLOAD.com, 2 * DEMO_PAYLOAD.inertia_com
    )
    accuracy = {
        label: {
            k: _estimation_errors(model, runs, payload, settings.reps, rng)
            for k, runs in trajectories.items()
        }
        for label, payload in (("2 kg", DEMO_PAYLOAD), ("4 kg (doubled)", doubled))
    }
    fig_time = {"design solver": arrays["time_s"][test], **online_time}
    f_values = {OPTIMAL: f_opt, **f_planned}
    figures = _figures(out_dir, fig_time, f_values, accuracy)
    results = {
        "settings": settings.__dict__
        | {"n_train": n_train, "n_test": int(test.sum()), "spec": spec.to_dict(),
           "payload_mass": DEMO_PAYLOAD.mass},
        **_provenance_block(), "dataset": str(store_path),
        "time_s": {k: _stats(v) for k, v in fig_time.items()}, "train_time_s": train_time,
        "f": {k: _stats(v) for k, v in f_values.items()},
        "f_ratio": {k: _stats(v / f_opt) for k, v in f_planned.items()},
        "estimation_error": {
            lab: {k: _stats(v) for k, v in d.items()} for lab, d in accuracy.items()
        },
        "figures": [str(p.name) for p in figures],
    }  # fmt: skip
    for filename, text in (
        ("results.json", dumps(results, indent=2)),
        ("report.md", _report(results)),
    ):
        with atomic_output(out_dir / filename) as tmp:
            tmp.write_text(text)
    log(f"wrote {out_dir / 'report.md'} and {len(figures)} figures")
    return results


def _report(r: dict[str, Any]) -> str:
    s, m = r["settings"], r["machine"]
    lines = [
        f"# Reproduction of the paper's Section IV ({s['robot']})",
        "",
        f"{r['date']}, excite {r['versions']['excite']}, {m['cpu']} ({m['n_cpus']} cores), "
        f"Python {r['versions']['python']}.",
        f"M = {s['n']} start configurations from Q = [-pi/4, pi/4]^n (seed {s['seed']}), Problem 1 with "
        f"{s['starts']} starts each; train on the first {s['n_train']}, test on {s['n_test']}. Table I "
        f"trajectory settings {s['spec']}. Estimation: SDP (m >= 0, inertia PSD), noise 1% of |tau'|, "
        f"{s['reps']} draws per trajectory, {s['payload_mass']:g} kg payload and its double.",
        "",
        "## Computation time per q0 (Fig. 1)",
        "",
        "| method | median | p90 | max |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {k} | {v['median'] * 1e3:.3f} ms | {v['p90'] * 1e3:.3f} ms | {v['max'] * 1e3:.3f} ms |"
        for k, v in r["time_s"].items()
    ]
    lines += [
        "",
        "## Objective f (Fig. 2) and ratio to the solver's optimum",
        "",
        "| method | f median | f p90 | ratio median | ratio p90 | ratio max |",
        "|---|---|---|---|---|---|",
    ]
    for k, v in r["f"].items():
        ratio = r["f_ratio"].get(k)
        tail = (
            f"{ratio['median']:.4f} | {ratio['p90']:.4f} | {ratio['max']:.4f}"
            if ratio
            else "1 | 1 | 1"
        )
        lines.append(f"| {k} | {v['median']:.3f} | {v['p90']:.3f} | {tail} |")
    for label, fig in (("2 kg", "3"), ("4 kg (doubled)", "4")):
        lines += [
            "",
            f"## Estimation accuracy, {label} payload (Fig. {fig})",
            "",
            "| trajectory | median | p90 | max |",
            "|---|---|---|---|",
        ]
        lines += [
            f"| {k} | {100 * v['median']:.3f} % | {100 * v['p90']:.3f} % | {100 * v['max']:.3f} % |"
            for k, v in r["estimation_error"][label].items()
        ]
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in r["figures"]] + [""]
    return "\n".join(lines)
