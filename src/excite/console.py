"""What the command line shows: rich tables and lines for robots, designs, data sets, plans,
estimates and the demo. Each function takes a ``rich`` console and a result object."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from excite.demo import DemoResult
    from excite.estimation.from_logs import LogEstimate
    from excite.estimation.uncertainty import PayloadUncertainty
    from excite.excitation.problem import ExcitationProblem
    from excite.excitation.solver import DesignResult
    from excite.learning.planner import PlannedTrajectory
    from excite.robot.model import RobotModel


def fmt(values: Any, precision: int = 5) -> str:
    """An array as numpy prints it, to ``precision`` digits."""
    return np.array2string(np.asarray(values), precision=precision)


def _table(title: str, columns: tuple[str, ...], justify: str = "left") -> Any:
    from rich.table import Table

    table = Table(title=title)
    for col in columns:
        table.add_column(col, justify=justify)  # type: ignore[arg-type]
    return table


def print_robots(console: Any, robots: dict[str, RobotModel], default: str) -> None:
    """One row per built-in robot."""
    columns = ("name", "joints", "payload frame", "rated payload", "joint-1 axis vertical", "hash")
    table = _table("Built-in robots (--robot NAME, or a path to a .urdf file)", columns)
    for name, model in robots.items():
        rated = model.rated_payload
        table.add_row(
            name + (" (default)" if name == default else ""),
            str(model.n_joints),
            "tool flange (DH frame n)",
            f"{rated:g} kg" if rated == rated else "unknown",
            str(model.first_axis_vertical),
            model.content_hash,
        )
    console.print(table)


def print_regressor(console: Any, problem: ExcitationProblem, x: Any) -> None:
    """Y_L of the trajectory with solver variables x at the problem's q0: shape, rank, build
    time, f, and the start conditions q(0) = q0, dq(0) = 0."""
    import time

    start = time.perf_counter()
    y = problem.objective.regressor(x)
    elapsed = time.perf_counter() - start
    report = problem.objective.report(x)
    amplitudes = problem.feasible.amplitudes(x)
    q, dq, _ = problem.trajectory(amplitudes).at(0.0)
    model, q0 = problem.objective.model, problem.q0
    console.print(
        f"[bold]{model!r}[/bold]\nsample trajectory: {amplitudes!r} from q0 = {fmt(q0, 4)}"
    )
    console.print(
        f"Y_L: shape {y.shape} (N = {problem.objective.spec.n_samples} samples x n = "
        f"{model.n_joints} joints, 10 payload parameters), rank {np.linalg.matrix_rank(y)}, "
        f"built in {elapsed * 1e6:.0f} us"
    )
    console.print(
        f"f = cond + 1/sigma_min = {report.f:.4g}  (cond {report.cond:.4g},"
        f" sigma_min {report.sigma_min:.4g})"
    )
    console.print(f"q(0) = q0: {np.allclose(q, q0)}, dq(0) = 0: {np.allclose(dq, 0.0)}")


def print_design(console: Any, model: RobotModel, result: DesignResult) -> None:
    """f, the amplitudes, the active constraints and the peak motion against the bounds."""
    amp, settings = result.amplitudes, "per-joint" if result.amplitudes.per_joint else "shared"
    criterion = result.problem.objective.criterion
    console.print(
        f"[bold]{model.name}[/bold] q0 = {fmt(result.trajectory.q0, 4)}  "
        f"({settings} amplitudes, {criterion})"
    )
    console.print(
        f"f = {result.f:.6g}   cond = {result.cond:.6g}   sigma_min = {result.sigma_min:.6g}"
        f"   status = {result.status}"
        + ("" if criterion == "paper" else f"   cond(Y_L) = {result.regressor_cond:.6g}")
    )
    console.print(
        f"{result.n_starts} starts, {result.n_local_optima} distinct local optima, "
        f"{result.iterations} iterations (best start), {result.elapsed:.3f} s"
    )
    console.print(f"A = {fmt(amp.A)}\nB = {fmt(amp.B)}")
    console.print("active constraints: " + (", ".join(result.active) or "none"))
    safety = result.problem.feasible.limits.safety(model)
    unchecked = result.problem.unchecked_pairs
    console.print(safety_line(safety, result.torque_ratio, result.min_clearance, unchecked))
    if result.scaled < 1.0:
        console.print(f"scaled down by {result.scaled:.4g} to pass the dense check")
    columns = ("joint", "|q-q0| max", "range", "|dq| max", "dq bound", "|ddq| max", "ddq bound")
    table = _table("peak motion on a 20x dense grid vs bounds", columns, "right")
    peak, bounds = result.peak, result.problem.bounds
    assert peak is not None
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


def safety_line(
    safety: dict[str, Any],
    torque_ratio: float | None,
    clearance: float | None = None,
    unchecked: Sequence[tuple[str, str]] = (),
) -> str:
    """One line: ddq(0), the worst torque ratio on the dense grid and the least distance
    ``clearance`` (m) between the bodies kept apart there, against the clearance required, and
    the ``unchecked`` pairs (never that far apart, see ``CollisionModel.never_clear``)."""
    start = "ddq(0) = 0" if safety["smooth_start"] else "ddq(0) free"
    if torque_ratio is None:
        torque = "torques not checked"
    else:
        torque = (
            f"worst torque {torque_ratio:.1%} of tau_max with {safety['torque_payload_kg']:g} kg"
        )
    required = safety.get("min_clearance_m")
    if required is None:
        room = "collisions not checked"
    else:
        floor = safety.get("floor_z_m")
        where = "no floor" if floor is None else f"floor z = {floor:g} m"
        boxes = safety.get("boxes", 0)
        where += f", {boxes} box{'es' if boxes != 1 else ''}" if boxes else ""
        least = "" if clearance is None else f"least distance {clearance * 1e3:.1f} mm, "
        if unchecked:
            from excite.collision.distance import pair_names

            where += f"; not between {pair_names(unchecked)}: never {required * 1e3:.0f} mm apart"
        room = f"{least}clearance {required * 1e3:.0f} mm kept ({where})"
        missing = safety.get("bodies_not_checked") or []
        if missing:
            room += (
                f", but NOT for {len(missing)} bodies without a collision body (their meshes "
                f"could not be read): {', '.join(missing)}"
            )
    return f"safety ({safety['setting']}): {start}, {torque}, {room}"


def progress_bar(console: Any) -> Any:
    """A rich progress bar for data-set generation (fields: failed, rate)."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]solving[/bold]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("failed {task.fields[failed]}"),
        TextColumn("{task.fields[rate]:.1f}/s"),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
    )


def print_dataset_info(console: Any, path: str, store: Any) -> None:
    """A data set's robot, counts, settings and f statistics."""
    meta, counts, ok = store.meta, store.status_counts(), store.arrays()
    console.print(
        f"[bold]{path}[/bold]: robot {meta['robot']} (hash {meta['robot_hash']}), "
        f"{sum(counts.values())} of {meta['n_requested']} instances stored"
    )
    console.print("status: " + (", ".join(f"{k} {v}" for k, v in sorted(counts.items())) or "none"))
    origin = store.polished_from
    if origin is not None:  # its designs are re-solved ones, not random-start solves
        of = f" of {origin['source']}" if origin.get("source") else ""
        by = f", {origin['neighbours']} neighbours" if origin.get("neighbours") else ""
        console.print(f"a polish{of} (excite dataset polish{by})")
    console.print(f"spec {meta['spec']}, limits {meta['limits']}")
    if "safety" in meta:
        console.print(f"safety {meta['safety']}")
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
        note = poor_designs_note(ok["regressor_cond"])
        if note is not None:
            console.print(note)


def poor_designs_note(regressor_cond: np.ndarray) -> str | None:
    """cond(Y_L) of a data set's designs (M,) (NaN: not stored) in one line: its median and how
    many hardly excite the payload (above POOR_CONDITION); None if none is stored."""
    from excite.excitation.solver import POOR_CONDITION

    cond = regressor_cond[~np.isnan(regressor_cond)]  # (inf: rank deficient, poor)
    if cond.size == 0:
        return None
    poor = int(np.sum(cond > POOR_CONDITION))
    text = (
        f"cond(Y_L): median {np.median(cond):.4g}, {poor} of {cond.size} above {POOR_CONDITION:g}"
    )
    if poor:
        text += (
            " (these hardly excite some payload parameters; where shared amplitudes are limited "
            "by the floor or a joint limit, --per-joint designs do better)"
        )
    return text


def print_plan(
    console: Any, robot: str, traj: PlannedTrajectory, safety: dict[str, Any] | None = None
) -> None:
    """f, latency, method and amplitudes of a planned trajectory, and its safety (``safety``:
    ``Limits.safety`` of the planner's limits)."""
    console.print(
        f"[bold]{robot}[/bold] q0 = {fmt(traj.q0, 4)}: "
        f"{traj.f_label}, cond(Y_L) = {traj.regressor_cond:.4g}, in "
        f"{traj.elapsed_s * 1e3:.3f} ms ({traj.method})"
    )
    if not traj.in_training_region:
        console.print(
            "[yellow]q0 is outside the training region: the trajectory is feasible "
            "but may be far from optimal (use --budget-ms or --refine-outside)[/yellow]"
        )
    console.print(f"A = {fmt(traj.amplitudes.A)}\nB = {fmt(traj.amplitudes.B)}")
    if safety is not None:
        unchecked = traj._problem.unchecked_pairs if traj._problem is not None else ()
        console.print(safety_line(safety, traj.torque_ratio, traj.min_clearance, unchecked))


NOT_IDENTIFIED = "not identified"  # a quantity the log's motion does not determine


def print_estimate(console: Any, result: LogEstimate) -> None:
    """The payload per frame: mass, COM, inertia about the COM (those the log's motion does not
    determine, see ``PayloadEstimate.identified``, as :data:`NOT_IDENTIFIED`)."""
    est = result.estimate
    title = (
        f"payload estimate ({est.method}, rank {est.rank}, cond {est.cond:.3g}, "
        f"{result.samples} samples, tau_L from the {result.source})"
    )
    columns = ("mass (kg)", "COM (m)", "inertia about COM, kg m² (xx yy zz | xy xz yz)")
    table = _table(title, ("frame",))
    for col in columns:
        table.add_column(col, justify="right")
    known = est.identified
    for name, body in result.frames.items():
        i = body.inertia_com
        table.add_row(
            name,
            f"{body.mass:.4f}" if known["mass"] else NOT_IDENTIFIED,
            fmt(body.com, 4) if known["com"] else NOT_IDENTIFIED,
            f"{i[0, 0]:.3e} {i[1, 1]:.3e} {i[2, 2]:.3e} | {i[0, 1]:.2e} {i[0, 2]:.2e} {i[1, 2]:.2e}"
            if known["inertia_com"]
            else NOT_IDENTIFIED,
        )
    console.print(table)
    if est.uncertainty is not None:
        console.print(uncertainty_table(est.uncertainty))
    units = {"viscous": "N m s/rad", "coulomb": "N m", "offset": "N m"}
    for kind, values in result.friction.items():  # estimated with the payload (--friction)
        console.print(f"friction, {kind} ({units.get(kind, '')}): {fmt(np.asarray(values), 4)}")
    noise = result.noise
    if noise is not None:
        kind = "fitted" if noise.fitted else "given"
        console.print(
            f"noise model ({kind}): sigma = a + b |tau|, a = {fmt(noise.absolute, 3)} N m, "
            f"b = {fmt(noise.relative, 3)}; chi2/dof {est.chi2:.3g}"
        )
    check = result.validation
    if check is not None:
        explained = (
            f"{100 * check['explained']:.2f} % of tau_L explained"
            if check["explained"] >= 0
            else "none of tau_L explained (the residual is larger than tau_L)"
        )
        console.print(
            f"validation on {check['log']}: residual {check['residual_rms']:.3g} N m rms, "
            f"{check['chi2']:.3g} x the noise variance, {explained}"
        )


def uncertainty_table(spread: PayloadUncertainty) -> Any:
    """Value, standard deviation and 95 % interval of mass, COM (mm) and inertia about the COM."""
    table = _table(
        f"uncertainty (payload frame; inertia about the COM; from the {spread.method})",
        ("quantity", "value", "std", "95 % interval", "identified"),
    )
    rows: list[tuple[str, Any, list[tuple[int, ...]], float]] = [
        ("mass, kg", spread.mass, [()], 1.0)
    ]
    rows += [(f"COM {a}, mm", spread.com, [(k,)], 1e3) for k, a in enumerate("xyz")]
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    rows += [(f"I{'xyz'[i]}{'xyz'[j]}, kg m²", spread.inertia_com, [(i, j)], 1.0) for i, j in pairs]
    for label, part, (index,), unit in rows:
        value, std = part.value[index] * unit, part.std[index] * unit
        low, high = part.low[index] * unit, part.high[index] * unit
        table.add_row(
            label,
            f"{value:.4g}",
            f"{std:.2g}",
            f"{low:.4g} .. {high:.4g}",
            "yes" if part.identified else "[red]no[/red]",
        )
    return table


def print_demo(console: Any, result: DemoResult) -> int:
    """The demo's story and its true-vs-estimated table; the exit code."""
    traj, est, true = result.trajectory, result.estimate, result.payload
    robot = result.robot
    console.print(
        f"[bold]excite demo[/bold] on {robot.name} from q0 = {np.round(traj.q0, 3).tolist()} rad"
    )
    console.print(
        f"1. trajectory planned online in [bold]{result.latency_s * 1e6:.0f} us[/bold] "
        f"({traj.method}): {traj.f_label}, cond(Y_L) = {traj.regressor_cond:.4g}"
    )
    console.print(
        f"2. simulated {true.mass:g} kg payload, noise 1% of |tau'| on {traj.spec.n_samples} "
        f"samples at {traj.spec.n_samples / traj.spec.duration:g} Hz"
    )
    console.print(
        f"3. {est.method} estimate in {est.solve_time * 1e3:.1f} ms (rank {est.rank}, "
        f"physically consistent: {est.consistent})"
    )
    hat = est.payload
    if hat is None:
        console.print("[red]the estimate has no positive mass[/red]")
        return 1
    spread = est.uncertainty
    table = _table(
        f"payload: true vs estimated (in {robot.payload_frame}; inertia about the COM)",
        ("quantity", "true", "estimated", "95 % interval", "error"),
        "right",
    )
    interval = lambda part, index, unit, f=".4g": (  # noqa: E731
        f"{part.low[index] * unit:{f}} .. {part.high[index] * unit:{f}}"
    )  # fmt: skip
    error = 100 * (hat.mass - true.mass) / true.mass
    mass_range = interval(spread.mass, (), 1.0) if spread else "-"
    table.add_row("mass (kg)", f"{true.mass:.4f}", f"{hat.mass:.4f}", mass_range, f"{error:+.2f} %")
    for i, axis in enumerate("xyz"):
        t, h = 1e3 * true.com[i], 1e3 * hat.com[i]
        com_range = interval(spread.com, (i,), 1e3) if spread else "-"
        table.add_row(f"COM {axis} (mm)", f"{t:.2f}", f"{h:.2f}", com_range, f"{h - t:+.2f} mm")
    for (i, j), name in zip(
        ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)),
        ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"),
        strict=True,
    ):
        t, h = true.inertia_com[i, j], hat.inertia_com[i, j]
        i_range = interval(spread.inertia_com, (i, j), 1.0, ".2e") if spread else "-"
        table.add_row(f"{name} (kg m²)", f"{t:.2e}", f"{h:.2e}", i_range, f"{h - t:+.1e}")
    console.print(table)
    from excite.estimation.accuracy import payload_error

    err = payload_error(est.phi, true.to_phi())
    console.print(
        f"errors: mass [bold]{err.mass_pct:.2f} %[/bold], COM [bold]{err.com_mm:.2f} mm[/bold], "
        f"inertia about the COM [bold]{err.inertia_com_pct:.1f} %[/bold]; "
        f"||phi_hat - phi|| / ||phi|| = {100 * result.relative_error:.2f} % (the paper's metric, "
        "dominated by the mass)"
    )
    if spread is not None and spread.not_identified:
        console.print(
            f"[yellow]not identified at this noise level: {', '.join(spread.not_identified)}"
        )
    for path in result.figures:
        console.print(f"wrote {path}")
    return 0
