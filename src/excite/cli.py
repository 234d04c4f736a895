"""The ``excite`` command line: parse, call the library, print or plot. Errors from bad input
end with a one-line message and exit code 2."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from excite import __version__
from excite._json import dumps

EXIT_USAGE = 2


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from err


def _console() -> Any:
    from rich.console import Console

    return Console()


def cmd_robots(args: argparse.Namespace) -> int:
    from rich.table import Table

    from excite.robot import BUILTIN_ROBOTS, DEFAULT_ROBOT

    table = Table(title="Built-in robots (--robot NAME, or a path to a .urdf file)")
    for col in (
        "name",
        "joints",
        "payload frame",
        "rated payload",
        "joint-1 axis vertical",
        "hash",
    ):
        table.add_column(col)
    for name, make in BUILTIN_ROBOTS.items():
        model = make()
        table.add_row(
            name + (" (default)" if name == DEFAULT_ROBOT else ""),
            str(model.n_joints),
            "tool flange (DH frame n)",
            f"{model.rated_payload:g} kg"
            if model.rated_payload == model.rated_payload
            else "unknown",
            str(model.first_axis_vertical),
            model.content_hash,
        )
    _console().print(table)
    return 0


def cmd_regressor(args: argparse.Namespace) -> int:
    import numpy as np

    from excite.design.objective import ExcitationObjective
    from excite.dynamics.regressor import base_parameters
    from excite.robot import load_robot
    from excite.trajectory import Amplitudes, FourierTrajectory, TrajectorySpec, joint_bounds
    from excite.trajectory.constraints import Limits
    from excite.trajectory.projection import project

    model = load_robot(args.robot)
    q0 = np.asarray(args.q0 if args.q0 is not None else np.zeros(model.n_joints))
    spec = TrajectorySpec()
    bounds = joint_bounds(model, q0, Limits())
    amp = project(Amplitudes(np.array([0.3, -0.2, 0.1]), np.array([0.2, -0.1, -0.1])), spec, bounds)
    objective = ExcitationObjective(model, q0, spec)
    start = time.perf_counter()
    y = objective.regressor(amp.vector)
    elapsed = time.perf_counter() - start
    report = objective.report(amp.vector)
    rank, _ = base_parameters(y)
    traj = FourierTrajectory(spec, q0, amp)
    console = _console()
    console.print(f"[bold]{model!r}[/bold]")
    console.print(f"sample trajectory: {amp!r} from q0 = {np.round(q0, 4).tolist()}")
    console.print(
        f"Y_L: shape {y.shape} (N = {spec.n_samples} samples x n = {model.n_joints} joints,"
        f" 10 payload parameters), rank {rank}, built in {elapsed * 1e6:.0f} us"
    )
    console.print(
        f"f = cond + 1/sigma_min = {report.f:.4g}  (cond {report.cond:.4g},"
        f" sigma_min {report.sigma_min:.4g})"
    )
    console.print(
        f"q(0) = q0: {np.allclose(traj.at(0.0)[0], q0)}, dq(0) = 0: "
        f"{np.allclose(traj.at(0.0)[1], 0.0)}"
    )
    return 0


def cmd_design(args: argparse.Namespace) -> int:
    import numpy as np

    from excite.design import design
    from excite.robot import load_robot
    from excite.trajectory import Limits, TrajectorySpec, joint_bounds

    model = load_robot(args.robot)
    if args.q0 is None:
        raise _usage("design needs --q0 with one value per joint")
    limits = Limits(
        q_range=args.q_range,
        dq_max=args.dq_max,
        ddq_max=args.ddq_max,
        zero_initial_acceleration=args.zero_initial_acceleration,
        torque_payload_mass=args.torque_payload,
    )
    spec = TrajectorySpec(n_harmonics=args.harmonics)
    bounds = joint_bounds(model, args.q0, limits)
    result = design(
        model,
        args.q0,
        spec,
        limits,
        starts=args.starts,
        rng=args.seed,
        per_joint=args.per_joint,
        criterion=args.criterion,
    )
    peak = result.peak
    assert peak is not None
    if args.json:
        out = {
            "robot": model.name,
            "q0": list(args.q0),
            "f": result.f,
            "cond": result.cond,
            "sigma_min": result.sigma_min,
            "status": result.status,
            "per_joint": args.per_joint,
            "A": result.amplitudes.A.tolist(),
            "B": result.amplitudes.B.tolist(),
            "active_constraints": list(result.active),
            "iterations": result.iterations,
            "starts": result.n_starts,
            "local_optima": result.n_local_optima,
            "elapsed_s": result.elapsed,
            "peak": {
                "q_offset": peak.q_offset.tolist(),
                "dq": peak.dq.tolist(),
                "ddq": peak.ddq.tolist(),
            },
            "bounds": {
                "q_range": bounds.q_range.tolist(),
                "dq_max": bounds.dq_max.tolist(),
                "ddq_max": bounds.ddq_max.tolist(),
            },
            "spec": spec.to_dict(),
        }
        print(dumps(out, indent=2))
    else:
        from rich.table import Table

        console = _console()
        console.print(
            f"[bold]{model.name}[/bold] q0 = {np.round(args.q0, 4).tolist()}  "
            f"({'per-joint' if args.per_joint else 'shared'} amplitudes, {args.criterion})"
        )
        console.print(
            f"f = {result.f:.6g}   cond = {result.cond:.6g}   sigma_min = {result.sigma_min:.6g}"
            f"   status = {result.status}"
        )
        console.print(
            f"{result.n_starts} starts, {result.n_local_optima} distinct local optima, "
            f"{result.iterations} iterations (best start), {result.elapsed:.3f} s"
        )
        console.print(f"A = {np.array2string(result.amplitudes.A, precision=5)}")
        console.print(f"B = {np.array2string(result.amplitudes.B, precision=5)}")
        console.print("active constraints: " + (", ".join(result.active) or "none"))
        table = Table(title="peak motion on a 20x dense grid vs bounds")
        for col in (
            "joint",
            "|q-q0| max",
            "range",
            "|dq| max",
            "dq bound",
            "|ddq| max",
            "ddq bound",
        ):
            table.add_column(col, justify="right")
        for i, name in enumerate(model.joint_names):
            table.add_row(
                name,
                f"{peak.q_offset[i]:.4f}",
                f"{bounds.q_range[i]:.4f}",
                f"{peak.dq[i]:.4f}",
                f"{bounds.dq_max[i]:.4g}",
                f"{peak.ddq[i]:.4f}",
                f"{bounds.ddq_max[i]:.4g}",
            )
        console.print(table)
    if args.plot:
        from excite.plots import plot_trajectory

        path = plot_trajectory(
            result.trajectory,
            bounds,
            args.plot,
            f"{model.name}: f = {result.f:.4g}",
            model.joint_names,
        )
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    if result.status == "failed":
        print("excite design: no start gave a full-rank Y_L (status failed)", file=sys.stderr)
        return 1
    return 0


def cmd_dataset(args: argparse.Namespace) -> int:
    if args.action == "info":
        return _dataset_info(args)
    if args.action == "export":
        return _dataset_export(args)
    if args.file is not None:
        raise _usage(
            f"unexpected argument {args.file!r}; did you mean 'excite dataset info {args.file}'?"
        )
    return _dataset_generate(args)


def _dataset_generate(args: argparse.Namespace) -> int:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    from excite.dataset import SolverSettings, generate
    from excite.robot import load_robot
    from excite.trajectory import Limits, TrajectorySpec

    if args.out is None:
        raise _usage("dataset needs --out FILE.sqlite")
    model = load_robot(args.robot)
    solver = SolverSettings(starts=args.starts, per_joint=args.per_joint, criterion=args.criterion)
    console = _console()
    bar = Progress(
        TextColumn("[bold]solving[/bold]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("failed {task.fields[failed]}"),
        TextColumn("{task.fields[rate]:.1f}/s"),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )
    task_id = bar.add_task("solve", total=args.n, failed=0, rate=0.0)

    def report(p: Any) -> None:
        bar.update(task_id, completed=p.done, failed=p.failed, rate=p.rate)

    where = (
        f"Dask scheduler {args.scheduler}"
        if args.scheduler
        else f"{args.workers or 'all'} local worker(s)"
    )
    console.print(
        f"{model.name}: {args.n} instances, seed {args.seed}, {args.starts} starts each, "
        f"{where} -> {args.out}"
    )
    start = time.perf_counter()
    try:
        with bar:
            store = generate(
                model,
                args.n,
                args.out,
                seed=args.seed,
                spec=TrajectorySpec(),
                limits=Limits(),
                solver=solver,
                sampler=args.sampler,
                workers=args.workers,
                scheduler=args.scheduler,
                progress=report,
            )
    except KeyboardInterrupt:
        from pathlib import Path

        from excite.dataset import DatasetStore

        done = 0
        if Path(args.out).is_file():
            with DatasetStore.open(args.out) as partial:
                done = partial.count()
        console.print(
            f"[yellow]interrupted[/yellow]: {done} of {args.n} instances are safely stored "
            f"in {args.out}; run the same command again to resume"
        )
        return 130
    counts = store.status_counts()
    store.close()
    console.print(
        f"done in {time.perf_counter() - start:.1f} s: "
        + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    )
    return 0


def _dataset_info(args: argparse.Namespace) -> int:
    import numpy as np

    from excite.dataset import DatasetStore

    if args.file is None:
        raise _usage("dataset info needs a FILE")
    with DatasetStore.open(args.file) as store:
        meta, counts = store.meta, store.status_counts()
        ok = store.arrays()
    console = _console()
    console.print(
        f"[bold]{args.file}[/bold]: robot {meta['robot']} (hash {meta['robot_hash']}), "
        f"{sum(counts.values())} of {meta['n_requested']} instances stored"
    )
    console.print("status: " + (", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"))
    console.print(f"spec {meta['spec']}, limits {meta['limits']}")
    console.print(
        f"solver {meta['solver']}, seed {meta['seed']}, sampler {meta['sampler']}, "
        f"region {meta['region']}, excite {meta['excite_version']}"
    )
    if ok["f"].size:
        f = ok["f"]
        console.print(
            f"f: min {f.min():.4g}, median {np.median(f):.4g}, p90 {np.percentile(f, 90):.4g}, "
            f"max {f.max():.4g}; solve time median {np.median(ok['time_s']):.3f} s"
        )
    return 0


def _dataset_export(args: argparse.Namespace) -> int:
    from excite.dataset import DatasetStore

    if args.file is None or args.to is None:
        raise _usage("dataset export needs a FILE and --to OUT.npz|.csv|.parquet")
    with DatasetStore.open(args.file) as store:
        path = store.export(args.to)
    print(f"wrote {path}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from excite.learning import train

    params: dict[str, Any] = {}
    if args.model == "gp" and args.ard:
        params["ard"] = True
    if args.model == "knn":
        params["k"] = args.candidates
    start = time.perf_counter()
    _, meta = train(
        args.data,
        args.model,
        args.out,
        params=params,
        n_train=args.n_train,
        candidates=args.candidates,
        smooth_targets=False if args.raw_targets else None,
    )
    print(
        f"trained {args.model} on {meta['n_train']} designs of {meta['robot']} (inputs: joints "
        f"{[i + 1 for i in meta['input_joints']]}) in {time.perf_counter() - start:.1f} s -> {args.out}"
    )
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    import numpy as np

    from excite.learning import Planner
    from excite.trajectory import joint_bounds

    planner = Planner.load(args.model)
    if args.q0 is None:
        raise _usage("plan needs --q0 with one value per joint")
    planner.plan(args.q0)  # warm caches so the reported latency is the online one
    traj = planner.plan(args.q0, budget_ms=args.budget_ms, refine_outside=args.refine_outside)
    bounds = joint_bounds(planner.robot, args.q0, planner.limits)
    if args.out:
        _write_trajectory(traj, args.out, args.rate, planner.robot.joint_names)
    if args.plot:
        from excite.plots import plot_trajectory

        plot_trajectory(
            traj,
            bounds,
            args.plot,
            f"{planner.robot.name}: f = {traj.f:.4g} ({traj.method})",
            planner.robot.joint_names,
        )
    info = {
        "robot": planner.robot.name,
        "q0": list(args.q0),
        "f": traj.f,
        "method": traj.method,
        "in_training_region": traj.in_training_region,
        "latency_ms": traj.elapsed_s * 1e3,
        "A": traj.amplitudes.A.tolist(),
        "B": traj.amplitudes.B.tolist(),
    }
    if args.json:
        print(dumps(info, indent=2))
    else:
        console = _console()
        console.print(
            f"[bold]{planner.robot.name}[/bold] q0 = {np.round(traj.q0, 4).tolist()}: "
            f"f = {traj.f:.6g} in {traj.elapsed_s * 1e3:.3f} ms ({traj.method})"
        )
        if not traj.in_training_region:
            console.print(
                "[yellow]q0 is outside the training region: the trajectory is feasible "
                "but may be far from optimal (use --budget-ms or --refine-outside)[/yellow]"
            )
        console.print(f"A = {np.array2string(traj.amplitudes.A, precision=5)}")
        console.print(f"B = {np.array2string(traj.amplitudes.B, precision=5)}")
        for what in (args.out, args.plot):
            if what:
                console.print(f"wrote {what}")
    return 0


def _write_trajectory(traj: Any, path: str, rate: float, names: tuple[str, ...]) -> None:
    import numpy as np

    t, q, dq, ddq = traj.resample(rate)
    if path.endswith(".json"):
        with open(path, "w") as fh:
            fh.write(
                dumps(
                    {
                        "rate_hz": rate,
                        "joint_names": list(names),
                        "t": t.tolist(),
                        "q": q.tolist(),
                        "dq": dq.tolist(),
                        "ddq": ddq.tolist(),
                        "q0": traj.q0.tolist(),
                        "A": traj.amplitudes.A.tolist(),
                        "B": traj.amplitudes.B.tolist(),
                        "omega_f": traj.spec.omega_f,
                    },
                )
            )
    elif path.endswith(".csv"):
        n = len(names)
        header = [
            "t",
            *(f"q{i + 1}" for i in range(n)),
            *(f"dq{i + 1}" for i in range(n)),
            *(f"ddq{i + 1}" for i in range(n)),
        ]
        np.savetxt(
            path,
            np.column_stack([t, q, dq, ddq]),
            delimiter=",",
            header=",".join(header),
            comments="",
            fmt="%.10g",
        )
    else:
        raise _usage(f"--out must end in .csv or .json, got {path!r}")


def cmd_evaluate(args: argparse.Namespace) -> int:
    import numpy as np

    from excite.dataset import DatasetStore
    from excite.learning import Planner
    from excite.trajectory import is_feasible, joint_bounds

    planner = Planner.load(args.model)
    with DatasetStore.open(args.data) as store:
        data = store.arrays()
    keep = data["idx"] >= args.from_index
    q0s, f_opt = data["q0"][keep], data["f"][keep]
    if len(q0s) == 0:
        raise _usage(f"no solved instances with index >= {args.from_index} in {args.data}")
    ratios, latency, feasible = [], [], 0
    for q0, fo in zip(q0s, f_opt, strict=True):
        t0 = time.perf_counter()
        traj = planner.plan(q0, budget_ms=args.budget_ms)
        latency.append(time.perf_counter() - t0)
        bounds = joint_bounds(planner.robot, q0, planner.limits)
        feasible += is_feasible(traj, bounds, planner.limits.zero_initial_acceleration)
        ratios.append(traj.f / fo)
    r, lat = np.array(ratios), np.array(latency) * 1e6
    print(f"{planner.meta['kind']} model on {len(r)} test designs of {args.data}:")
    print(
        f"  f(planned)/f(optimal): median {np.median(r):.4f}, p90 {np.percentile(r, 90):.4f}, "
        f"max {r.max():.4f}"
    )
    print(f"  feasible: {feasible}/{len(r)} ({100 * feasible / len(r):.1f}%)")
    print(f"  latency: p50 {np.percentile(lat, 50):.0f} us, p99 {np.percentile(lat, 99):.0f} us")
    return 0


def _rotation_rpy(roll: float, pitch: float, yaw: float) -> Any:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix()


def cmd_estimate(args: argparse.Namespace) -> int:
    import warnings

    import numpy as np

    from excite.dynamics import inverse_dynamics, payload_regressor
    from excite.estimation import estimate_payload, read_log
    from excite.exceptions import InvalidValueError
    from excite.robot import load_robot

    model = load_robot(args.robot)
    log = read_log(args.log, model.n_joints)
    if args.baseline:
        base = read_log(args.baseline, model.n_joints)
        if base.t.shape != log.t.shape or np.max(np.abs(base.t - log.t)) > 1e-6:
            raise InvalidValueError(
                "the baseline log must have the same time stamps as the payload log"
            )
        if np.max(np.abs(base.q - log.q)) > args.q_tolerance:
            raise InvalidValueError(
                f"the baseline log follows another trajectory "
                f"(max |q - q_baseline| = {np.max(np.abs(base.q - log.q)):.3g} rad)"
            )
        tau_load = log.tau - base.tau
        source = f"baseline log {args.baseline}"
    else:
        tau_load = log.tau - inverse_dynamics(model, log.q, log.dq, log.ddq)
        source = f"link model of {model.name}"
    y = payload_regressor(model, log.q, log.dq, log.ddq)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            est = estimate_payload(y, tau_load.ravel(), args.method, n_joints=model.n_joints)
        finally:  # the rank warning explains a solver failure: show it either way
            for w in caught:
                print(f"excite estimate: warning: {w.message}", file=sys.stderr)
    if est.payload is None:
        print(
            "excite estimate: error: the estimate has no positive mass; the log does not identify "
            "the payload (try --method lmi)",
            file=sys.stderr,
        )
        return 1
    frames = {"payload": est.payload}
    if args.tool_frame:
        if len(args.tool_frame) != 6:
            raise _usage("--tool-frame takes x,y,z,roll,pitch,yaw (m, rad)")
        rot = _rotation_rpy(*args.tool_frame[3:])
        frames["tool"] = est.in_tool_frame(rot, args.tool_frame[:3])
    out = {
        name: {
            "mass": body.mass,
            "com": body.com.tolist(),
            "inertia_com": body.inertia_com.tolist(),
        }
        for name, body in frames.items()
    }
    out["info"] = {
        "method": est.method,
        "rank": est.rank,
        "cond": est.cond,
        "status": est.status,
        "consistent": est.consistent,
        "samples": len(log.t),
        "torque_source": source,
        "differentiated": log.differentiated,
        "residual_rms": est.residual_rms,
    }
    if args.json:
        print(dumps(out, indent=2))
        return 0
    from rich.table import Table

    table = Table(
        title=f"payload estimate ({est.method}, rank {est.rank}, cond {est.cond:.3g}, "
        f"{len(log.t)} samples, tau_L from the {source})"
    )
    table.add_column("frame")
    table.add_column("mass [kg]", justify="right")
    table.add_column("COM [m]", justify="right")
    table.add_column("inertia about COM [kg m²] (xx yy zz | xy xz yz)", justify="right")
    for name, body in frames.items():
        i = body.inertia_com
        table.add_row(
            name,
            f"{body.mass:.4f}",
            np.array2string(body.com, precision=4),
            f"{i[0, 0]:.3e} {i[1, 1]:.3e} {i[2, 2]:.3e} | {i[0, 1]:.2e} {i[0, 2]:.2e} {i[1, 2]:.2e}",
        )
    _console().print(table)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    import numpy as np
    from rich.table import Table

    from excite.demo import run_demo

    console = _console()
    with console.status("planning, simulating and estimating ..."):
        result = run_demo(args.q0, seed=args.seed, method=args.method, out_dir=args.out)
    traj, est, true = result.trajectory, result.estimate, result.payload
    console.print(f"[bold]excite demo[/bold] on ur5e from q0 = {np.round(traj.q0, 3).tolist()} rad")
    console.print(
        f"1. trajectory planned online in [bold]{result.latency_s * 1e6:.0f} us[/bold] "
        f"({traj.method}): f = cond + 1/sigma_min = {traj.f:.4g}"
    )
    console.print(
        f"2. simulated {true.mass:g} kg payload, noise 1% of |tau'| on {traj.spec.n_samples} "
        f"samples at {traj.spec.n_samples / traj.spec.duration:g} Hz"
    )
    console.print(
        f"3. {est.method} estimate in {est.solve_time * 1e3:.1f} ms (rank {est.rank}, "
        f"physically consistent: {est.consistent})"
    )
    table = Table(title="payload: true vs estimated (last joint frame)")
    for col in ("quantity", "true", "estimated", "error"):
        table.add_column(col, justify="right")
    hat = est.payload
    if hat is None:
        console.print("[red]the estimate has no positive mass[/red]")
        return 1
    table.add_row(
        "mass [kg]",
        f"{true.mass:.4f}",
        f"{hat.mass:.4f}",
        f"{100 * (hat.mass - true.mass) / true.mass:+.2f} %",
    )
    for i, axis in enumerate("xyz"):
        table.add_row(
            f"COM {axis} [mm]",
            f"{1e3 * true.com[i]:.2f}",
            f"{1e3 * hat.com[i]:.2f}",
            f"{1e3 * (hat.com[i] - true.com[i]):+.2f} mm",
        )
    for (i, j), name in zip(
        ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)),
        ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"),
        strict=True,
    ):
        table.add_row(
            f"{name} about COM [kg m²]",
            f"{true.inertia_com[i, j]:.2e}",
            f"{hat.inertia_com[i, j]:.2e}",
            f"{hat.inertia_com[i, j] - true.inertia_com[i, j]:+.1e}",
        )
    console.print(table)
    console.print(
        f"relative error ||phi_hat - phi|| / ||phi|| = [bold]{100 * result.relative_error:.2f} %"
        "[/bold] (paper metric)"
    )
    for path in result.figures:
        console.print(f"wrote {path}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from excite.reproduce import Settings, reproduce

    settings = (
        Settings.quick(args.robot, args.seed)
        if args.quick
        else Settings(robot=args.robot, n=args.n, seed=args.seed, workers=args.workers)
    )
    console = _console()
    start = time.perf_counter()
    results = reproduce(settings, args.out, data=args.data, log=console.print)
    ratio = results["f_ratio"]
    console.print(
        f"done in {time.perf_counter() - start:.0f} s. f ratio (median): "
        + ", ".join(f"{k} {v['median']:.4f}" for k, v in ratio.items())
    )
    return 0


class _UsageError(Exception):
    pass


def _usage(message: str) -> _UsageError:
    return _UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="excite",
        description="Exciting trajectories and payload identification for robot arms.",
    )
    parser.add_argument("--version", action="version", version=f"excite {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def add(
        name: str, func: Callable[[argparse.Namespace], int], help_: str
    ) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(func=func)
        return p

    p = add(
        "demo", cmd_demo, "the main job on ur5e: plan online, simulate a 2 kg payload, estimate it"
    )
    p.add_argument("--q0", type=_floats, help="start configuration (default: random in Q)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--method", default="lmi", choices=("ols", "wls", "sdp", "lmi"))
    p.add_argument("--out", default="excite-demo", help="folder for the figures (excite-demo)")

    p = add(
        "reproduce", cmd_reproduce, "the paper's Section IV protocol with its figures and a report"
    )
    p.add_argument("--robot", default="ur5e")
    p.add_argument("--n", type=int, default=2000, help="M, start configurations (2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="a small run (M = 40) for a smoke test")
    p.add_argument("--data", help="reuse this data set instead of out/dataset-*.sqlite")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", default="results", help="output folder (results)")

    add("robots", cmd_robots, "list the built-in robots")
    p = add("regressor", cmd_regressor, "build Y_L for a sample trajectory and summarise it")
    p.add_argument("--robot", default="ur5e", help="built-in name or URDF path (default ur5e)")
    p.add_argument("--q0", type=_floats, help="start configuration, comma-separated rad")

    p = add("design", cmd_design, "solve Problem 1 for one start configuration")
    p.add_argument("--robot", default="ur5e", help="built-in name or URDF path (default ur5e)")
    p.add_argument("--q0", type=_floats, help="start configuration, comma-separated rad")
    p.add_argument("--per-joint", action="store_true", help="one amplitude set per joint")
    p.add_argument("--criterion", default="paper", choices=("paper", "cond", "logdet"))
    p.add_argument("--starts", type=int, default=8, help="random feasible starts (default 8)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--harmonics", type=int, default=3, help="K (default 3, Table I)")
    p.add_argument("--q-range", type=float, default=0.7853981633974483, help="q-bar, rad (pi/4)")
    p.add_argument("--dq-max", type=float, default=float("inf"), help="velocity bound, rad/s")
    p.add_argument("--ddq-max", type=float, default=4.0, help="acceleration bound, rad/s^2 (4)")
    p.add_argument("--zero-initial-acceleration", action="store_true", help="also ddq(0) = 0")
    p.add_argument(
        "--torque-payload",
        type=float,
        default=None,
        help="check torque limits with this worst-case payload mass, kg",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.add_argument("--plot", metavar="PNG", help="draw q, dq, ddq with limits to this file")

    p = add(
        "dataset",
        cmd_dataset,
        "solve Problem 1 for many q0 into a crash-safe store; "
        "'dataset info FILE', 'dataset export FILE --to OUT'",
    )
    p.add_argument(
        "action", nargs="?", choices=("info", "export"), help="inspect or export a store"
    )
    p.add_argument("file", nargs="?", help="data-set file for info/export")
    p.add_argument("--robot", default="ur5e", help="built-in name or URDF path (default ur5e)")
    p.add_argument("-n", type=int, default=2000, help="number of start configurations (2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="SQLite store to create or resume")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (all cores)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--starts", type=int, default=8, help="solver starts per instance (8)")
    p.add_argument("--per-joint", action="store_true", help="one amplitude set per joint")
    p.add_argument("--criterion", default="paper", choices=("paper", "cond", "logdet"))
    p.add_argument("--sampler", default="uniform", choices=("uniform", "sobol", "lhs"))
    p.add_argument("--to", help="export target (.npz, .csv, .parquet)")

    p = add("train", cmd_train, "learn q0 -> amplitudes from a data set")
    p.add_argument("data", help="data-set file (.sqlite) from 'excite dataset'")
    p.add_argument("--model", default="knn", choices=("poly", "gp", "knn"))
    p.add_argument("--out", required=True, help="model file to write (.excite)")
    p.add_argument("--n-train", type=int, default=None, help="train on instances with index < N")
    p.add_argument("--candidates", type=int, default=8, help="knn: neighbours evaluated online (8)")
    p.add_argument("--ard", action="store_true", help="gp: one length scale per input")
    p.add_argument(
        "--raw-targets",
        action="store_true",
        help="poly/gp: fit the raw designs, not the smoothed near-optimal ones",
    )

    p = add("plan", cmd_plan, "generate an exciting trajectory online from a trained model")
    p.add_argument("--model", default=None, help="model file (default: the shipped ur5e model)")
    p.add_argument("--q0", type=_floats, help="start configuration, comma-separated rad")
    p.add_argument(
        "--budget-ms", type=float, default=None, help="refine with solver steps for this long"
    )
    p.add_argument("--refine-outside", action="store_true", help="refine when q0 is outside Q")
    p.add_argument("--out", help="write the trajectory at --rate to .csv or .json")
    p.add_argument("--rate", type=float, default=500.0, help="controller rate for --out, Hz (500)")
    p.add_argument("--plot", metavar="PNG", help="draw q, dq, ddq with limits")
    p.add_argument("--json", action="store_true")

    p = add("evaluate", cmd_evaluate, "compare a model's trajectories with solved designs")
    p.add_argument("--model", default=None, help="model file (default: the shipped ur5e model)")
    p.add_argument("--data", required=True, help="data set with the optimal designs")
    p.add_argument("--from-index", type=int, default=0, help="test on instances with index >= N")
    p.add_argument("--budget-ms", type=float, default=None)

    p = add(
        "estimate",
        cmd_estimate,
        "estimate a payload from a logged run (CSV: t, q1..qn, [dq1..dqn, ddq1..ddqn,] tau1..taun)",
    )
    p.add_argument("--log", required=True, help="CSV log of the run with the payload")
    p.add_argument("--baseline", help="CSV log of the same trajectory without payload")
    p.add_argument(
        "--robot", default="ur5e", help="robot whose link model gives tau without payload"
    )
    p.add_argument("--method", default="lmi", choices=("ols", "wls", "sdp", "lmi"))
    p.add_argument(
        "--tool-frame",
        type=_floats,
        help="x,y,z,roll,pitch,yaw of a tool frame in the "
        "payload frame (m, rad): also report the payload there",
    )
    p.add_argument("--q-tolerance", type=float, default=0.01, help="max |q - q_baseline|, rad")
    p.add_argument("--json", action="store_true")
    return parser


def _join_negative_values(argv: list[str]) -> list[str]:
    """'--q0 -0.1,0.2' -> '--q0=-0.1,0.2': argparse would read '-0.1,0.2' as an option."""
    out: list[str] = []
    for arg in argv:
        if (
            out
            and out[-1] in _LIST_OPTIONS
            and arg[:1] == "-"
            and (arg[1:2].isdigit() or arg[1:2] == ".")
        ):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


_LIST_OPTIONS = ("--q0", "--tool-frame")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(list(sys.argv[1:] if argv is None else argv)))
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    from excite.exceptions import ExciteError

    try:
        return int(args.func(args))
    except (ExciteError, _UsageError) as err:
        print(f"excite {args.command}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"excite {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. head: not an error
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
