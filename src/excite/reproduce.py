"""The paper's Section IV protocol, end to end, with its four figures and a Markdown report.

Sample M start configurations in Q, solve Problem 1 for each (reusing a matching data set),
train the paper's cubic polynomial and GP and our best-of-k nearest-neighbour library on the
first 80 %, then on the rest compare design-solver and online times (Fig. 1), objective values
(Fig. 2) and payload-estimation accuracy for the 2 kg payload and the doubled one (Fig. 3-4).
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite._json import dumps
from excite.dataset.generate import SolverSettings, generate
from excite.dataset.store import DatasetStore
from excite.dynamics.inertia import InertialParameters
from excite.dynamics.regressor import payload_regressor
from excite.estimation.estimators import estimate_payload, relative_error
from excite.estimation.simulate import NoiseModel, simulate_torques
from excite.learning.planner import Planner
from excite.learning.training import train
from excite.robot import load_robot
from excite.trajectory.fourier import Amplitudes, FourierTrajectory

Array = NDArray[np.float64]
PAYLOAD = InertialParameters.box(2.0, [0.08, 0.06, 0.10], com=[0.01, -0.02, 0.06])
MODELS = {"polynomial": ("poly", {}), "GP": ("gp", {}), "ours (best of 8 NN)": ("knn", {"k": 8})}


@dataclass(frozen=True)
class Settings:
    robot: str = "ur5e"
    n: int = 2000
    seed: int = 0
    starts: int = 8
    reps: int = 10
    train_fraction: float = 0.8
    workers: int | None = None

    @classmethod
    def quick(cls, robot: str = "ur5e", seed: int = 0) -> Settings:
        return cls(robot=robot, n=40, seed=seed, starts=2, reps=2)


def _machine() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(
                (ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), cpu
            )
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def _versions() -> dict[str, str]:
    from importlib.metadata import version

    return {p: version(p) for p in ("excite", "numpy", "scipy", "numba", "scikit-learn", "cvxpy")}


def _stats(values: Array) -> dict[str, float]:
    v = np.asarray(values, float)
    return {
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "max": float(v.max()),
    }


def reproduce(
    settings: Settings,
    out: str | Path,
    data: str | Path | None = None,
    log: Callable[[str], None] = lambda s: None,
) -> dict[str, Any]:
    """Run the protocol; write figures, ``report.md`` and ``results.json`` to ``out``."""
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = load_robot(settings.robot)
    store_path = (
        Path(data)
        if data
        else out_dir / f"dataset-{model.name}-n{settings.n}-seed{settings.seed}.sqlite"
    )
    log(f"1/4 solving Problem 1 for {settings.n} start configurations -> {store_path}")
    t0 = time.perf_counter()
    generate(
        model,
        settings.n,
        store_path,
        seed=settings.seed,
        solver=SolverSettings(starts=settings.starts),
        workers=settings.workers,
    ).close()
    with DatasetStore.open(store_path) as store:
        arrays = store.arrays()
    n_train = round(settings.train_fraction * settings.n)
    test = arrays["idx"] >= n_train
    q0_test, f_opt, amp_opt = arrays["q0"][test], arrays["f"][test], arrays["amplitudes"][test]
    solver_time = arrays["time_s"][test]
    log(
        f"    {len(arrays['idx'])} solved in {time.perf_counter() - t0:.0f} s; "
        f"train on idx < {n_train}, test on {int(test.sum())}"
    )

    log("2/4 training the models")
    planners: dict[str, Planner] = {}
    train_time: dict[str, float] = {}
    for name, (kind, params) in MODELS.items():
        t1 = time.perf_counter()
        path = out_dir / "models" / f"{model.name}-{kind}.excite"
        train(
            store_path,
            kind,
            path,
            params=params,
            n_train=n_train,
            candidates=params.get("k", 1),
            robot=model,
        )
        train_time[name] = time.perf_counter() - t1
        planners[name] = Planner.load(path, robot=model)
        log(f"    {name}: {train_time[name]:.1f} s")

    log("3/4 planning the test trajectories online")
    spec = next(iter(planners.values())).spec
    trajectories: dict[str, list[FourierTrajectory]] = {
        "optimal (solver)": [
            FourierTrajectory(spec, q, Amplitudes.from_vector(a, spec.n_harmonics))
            for q, a in zip(q0_test, amp_opt, strict=True)
        ]
    }
    online_time: dict[str, Array] = {}
    f_values: dict[str, Array] = {"optimal (solver)": f_opt}
    for name, planner in planners.items():
        times, fs, trajs = [], [], []  # type: list[float], list[float], list[FourierTrajectory]
        for q in q0_test:
            planner.plan(q)
            traj = planner.plan(q)
            times.append(traj.elapsed_s)
            fs.append(traj.f)
            trajs.append(traj)
        online_time[name], f_values[name], trajectories[name] = np.array(times), np.array(fs), trajs

    log(
        f"4/4 estimating the payload ({settings.reps} noise draws per trajectory, SDP of the paper)"
    )
    rng = np.random.default_rng(settings.seed)
    doubled = InertialParameters(2 * PAYLOAD.mass, PAYLOAD.com, 2 * PAYLOAD.inertia_com)
    accuracy: dict[str, dict[str, Array]] = {"2 kg": {}, "4 kg (doubled)": {}}
    noise = NoiseModel("paper", 0.01)
    for label, payload in (("2 kg", PAYLOAD), ("4 kg (doubled)", doubled)):
        phi = payload.to_phi()
        for name, runs in trajectories.items():
            errs = []
            for run in runs:
                q, dq, ddq = run.samples()
                y = payload_regressor(model, q, dq, ddq)
                err = 0.0
                for _ in range(settings.reps):
                    tau = simulate_torques(model, payload, q, dq, ddq, noise, rng).load.ravel()
                    err += relative_error(estimate_payload(y, tau, "sdp").phi, phi)
                errs.append(err / settings.reps)
            accuracy[label][name] = np.array(errs)

    from excite.plots import box_plot

    fig_time = {"design solver": solver_time, **online_time}
    figures = [
        box_plot(
            fig_time,
            out_dir / "fig1_computation_time.png",
            "Fig. 1: computation time per q0",
            "time [s]",
            log=True,
        ),
        box_plot(
            f_values,
            out_dir / "fig2_objective.png",
            "Fig. 2: objective f = cond + 1/sigma_min",
            "f",
        ),
        box_plot(
            {k: 100 * v for k, v in accuracy["2 kg"].items()},
            out_dir / "fig3_estimation.png",
            "Fig. 3: estimation accuracy, 2 kg payload",
            "||phi_hat - phi|| / ||phi|| [%]",
        ),
        box_plot(
            {k: 100 * v for k, v in accuracy["4 kg (doubled)"].items()},
            out_dir / "fig4_estimation_doubled.png",
            "Fig. 4: estimation accuracy, doubled payload",
            "||phi_hat - phi|| / ||phi|| [%]",
        ),
    ]
    results = {
        "settings": settings.__dict__
        | {
            "n_train": n_train,
            "n_test": int(test.sum()),
            "spec": spec.to_dict(),
            "payload_mass": PAYLOAD.mass,
        },
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": _machine(),
        "versions": _versions(),
        "dataset": str(store_path),
        "time_s": {k: _stats(v) for k, v in fig_time.items()},
        "train_time_s": train_time,
        "f": {k: _stats(v) for k, v in f_values.items()},
        "f_ratio": {k: _stats(v / f_opt) for k, v in f_values.items() if k != "optimal (solver)"},
        "estimation_error": {
            lab: {k: _stats(v) for k, v in d.items()} for lab, d in accuracy.items()
        },
        "figures": [str(p.name) for p in figures],
    }
    (out_dir / "results.json").write_text(dumps(results, indent=2))
    (out_dir / "report.md").write_text(_report(results))
    log(f"wrote {out_dir / 'report.md'} and {len(figures)} figures")
    return results


def _report(r: dict[str, Any]) -> str:
    s, m = r["settings"], r["machine"]
    lines = [
        f"# Reproduction of the paper's Section IV ({s['robot']})",
        "",
        f"{r['date']}, excite {r['versions']['excite']}, {m['cpu']} ({m['cores']} cores), Python {m['python']}.",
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
