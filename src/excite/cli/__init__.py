"""The ``excite`` command line: parse, call one library function, print (``excite.console``).
Errors from bad input end with a one-line message and exit code 2."""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from excite._files import file_in_the_way, refuse_inputs, refuse_other_format
from excite._json import dumps
from excite.cli.arguments import (
    DATASET_ACTIONS,
    dataset_options,
    demo_options,
    design_options,
    estimate_options,
    evaluate_options,
    limits_of,
    need,
    parse_floats,
    plan_options,
    regressor_options,
    reproduce_options,
    robot_of,
    safety_of,
    simulate_options,
    solver_settings,
    train_options,
)
from excite.exceptions import ArgumentError, ExciteError, UsageError

EXIT_USAGE = 2
AFTER_BUDGET_MS = (
    50.0  # plan --after without --budget-ms: correction steps on the combined information
)
Command = Callable[[argparse.Namespace], int]
Options = Callable[[argparse.ArgumentParser], None]
COMMANDS: dict[str, tuple[Command, Options | None]] = {}  # in the order of `excite --help`


def _console() -> Any:
    from rich.console import Console

    return Console()


def command(options: Options | None = None) -> Callable[[Command], Command]:
    """Register ``cmd_NAME`` as ``excite NAME``; its docstring's first line is its help."""

    def register(func: Command) -> Command:
        COMMANDS[func.__name__.removeprefix("cmd_")] = (func, options)
        return func

    return register


# -- options shared by several commands -------------------------------------------------------


# -- commands -----------------------------------------------------------------------------------


@command(demo_options)
def cmd_demo(args: argparse.Namespace) -> int:
    """the main job (on ur5e, or a model's robot): plan online, simulate a 2 kg payload, estimate"""
    from excite.console import print_demo
    from excite.demo import run_demo
    from excite.learning import Planner

    console = _console()
    planner = Planner.load(args.model, robot_of(args, "the model file"))
    with console.status("planning, simulating and estimating ..."):
        result = run_demo(args.q0, args.seed, method=args.method, out_dir=args.out, planner=planner)
    return print_demo(console, result)


@command(reproduce_options)
def cmd_reproduce(args: argparse.Namespace) -> int:
    """the paper's Section IV protocol with its figures and a report"""
    from excite.reproduce import Settings, reproduce

    if args.quick and args.n is not None:
        raise UsageError("--quick is a run of M = 40: give --quick or --n, not both")
    settings = (
        Settings.quick(args.robot, args.seed)
        if args.quick
        else Settings(robot=args.robot, n=args.n or 2000, seed=args.seed, workers=args.workers)
    )
    console = _console()
    start = time.perf_counter()
    results = reproduce(settings, args.out, data=args.data, log=console.print)
    ratios = ", ".join(f"{k} {v['median']:.4f}" for k, v in results["f_ratio"].items())
    console.print(f"done in {time.perf_counter() - start:.0f} s. f ratio (median): {ratios}")
    return 0


@command()
def cmd_robots(args: argparse.Namespace) -> int:
    """list the built-in robots"""
    from excite.console import print_robots
    from excite.robot import BUILTIN_ROBOTS, DEFAULT_ROBOT

    robots = {name: make() for name, make in BUILTIN_ROBOTS.items()}
    print_robots(_console(), robots, DEFAULT_ROBOT)
    return 0


@command(regressor_options)
def cmd_regressor(args: argparse.Namespace) -> int:
    """build Y_L for a sample trajectory and summarise it"""
    import numpy as np

    from excite.console import print_regressor
    from excite.excitation import build_problem

    model = robot_of(args)
    q0 = np.asarray(args.q0 if args.q0 is not None else np.zeros(model.n_joints))
    problem = build_problem(model, q0, limits=limits_of(args))
    print_regressor(
        _console(), problem, problem.project(np.array([0.3, -0.2, 0.1, 0.2, -0.1, -0.1]))
    )
    return 0


@command(design_options)
def cmd_design(args: argparse.Namespace) -> int:
    """solve Problem 1 for one start configuration"""
    from excite.console import print_design
    from excite.excitation import design
    from excite.trajectory import TrajectorySpec

    model = robot_of(args)
    q0 = need(args.q0, "design needs --q0 with one value per joint")
    spec = TrajectorySpec(n_harmonics=args.harmonics)
    limits = limits_of(args)
    settings = solver_settings(args)
    prior = _prior(args, model, spec.n_samples, settings.criterion)
    result = design(model, q0, spec, limits, settings, args.seed, prior=prior)
    if result.torque_note:
        print(f"excite design: note: {result.torque_note}", file=sys.stderr)
    if result.status == "not_converged":
        print(
            f"excite design: note: the best start stopped at the iteration cap "
            f"({settings.max_iterations}): the design keeps every limit, but f may improve with "
            "more --starts or --max-iterations",
            file=sys.stderr,
        )
    if args.json:
        print(dumps({"robot": model.name, **result.to_dict()}, indent=2))
    else:
        print_design(_console(), model, result)
    if args.plot:
        from excite.plots import plot_trajectory

        title = f"{model.name}: f = {result.f:.4g}"
        plot_trajectory(
            result.trajectory, result.problem.bounds, args.plot, title, model.joint_names,
            robot=model, limits=limits,
        )  # fmt: skip
        print(f"wrote {args.plot}", file=sys.stderr if args.json else sys.stdout)
    if args.view:
        _write_view(
            args.view, model, result.trajectory, limits, f"{model.name}: f = {result.f:.4g}"
        )
        print(f"wrote {args.view}", file=sys.stderr if args.json else sys.stdout)
    return 1 if result.status == "failed" else 0  # design() warned why


@command(dataset_options)
def cmd_dataset(args: argparse.Namespace) -> int:
    """solve Problem 1 for many q0 into a crash-safe store; 'dataset info FILE', 'dataset
    export FILE --to OUT', 'dataset polish FILE --out OUT'"""
    from excite.dataset import DatasetStore

    if args.action is not None and args.action not in DATASET_ACTIONS:
        raise UsageError(
            f"unknown action {args.action!r}: use {', '.join(DATASET_ACTIONS)}, or no action to "
            "solve a data set"
        )
    if args.action is None and args.file is not None:
        raise UsageError(
            f"unexpected argument {args.file!r}; did you mean 'dataset info {args.file}'?"
        )
    if args.action is None:
        return _dataset_generate(args)
    if args.action == "polish":
        return _dataset_polish(args, need(args.file, "dataset polish needs a FILE"))
    with DatasetStore.open(need(args.file, f"dataset {args.action} needs a FILE")) as store:
        if args.action == "export":
            print(f"wrote {store.export(need(args.to, 'dataset export needs --to OUT'))}")
        else:
            from excite.console import print_dataset_info

            print_dataset_info(_console(), args.file, store)
    return 0


def _dataset_generate(args: argparse.Namespace) -> int:
    from excite.dataset import generate
    from excite.dataset.generation import check_resume, check_run_size, run_settings

    out = need(args.out, "dataset needs --out FILE.sqlite")
    check_run_size(args.n, args.workers)  # before the banner and the progress bar
    solver = solver_settings(args)
    model = robot_of(args)
    limits = limits_of(args)
    settings = run_settings(model, args.seed, None, limits, solver, args.sampler, args.region)
    held, todo = check_resume(out, settings, args.n)  # an existing --out: before any output too
    if held > args.n and todo == 0:
        print(f"{out} already holds {held} instances (asked for {args.n}): nothing to do")
        return 0
    note = limits.torque_note(model)
    if note:
        print(f"excite dataset: note: {note}", file=sys.stderr)
    console = _console()
    console.print(
        f"{model.name}: {args.n} instances, seed {args.seed}, {args.starts} starts each, "
        f"{_where(args)} -> {out}"
    )
    start = time.perf_counter()
    store = _with_progress(
        console, out, args.n,
        lambda progress: generate(
            model, args.n, out, args.seed, limits=limits, region=args.region,
            solver=solver, sampler=args.sampler, workers=args.workers,
            scheduler=args.scheduler, progress=progress,
        ),
    )  # fmt: skip
    if store is None:
        return 130
    from excite.console import poor_designs_note

    with store:
        counts = ", ".join(f"{k} {v}" for k, v in sorted(store.status_counts().items()))
        note = poor_designs_note(store.arrays()["regressor_cond"])
    console.print(f"done in {time.perf_counter() - start:.1f} s: {counts}")
    if held > args.n:
        console.print(f"{out} holds {held} instances, more than the {args.n} asked for")
    if note is not None:
        console.print(note)
    if "not_converged" in counts:
        console.print(
            "designs that stopped at the iteration cap keep every limit but are not trained on "
            "(status 'ok' only): more --starts or --max-iterations"
        )
    return 0


def _where(args: argparse.Namespace) -> str:
    """Where a data-set run solves: its local workers or its Dask scheduler."""
    local = f"{args.workers or 'all'} local worker(s)"
    return f"Dask scheduler {args.scheduler}" if args.scheduler else local


def _with_progress(console: Any, out: str, total: int | None, run: Callable[..., Any]) -> Any:
    """``run(progress)`` (a data-set run writing ``out``) under a progress bar of ``total``
    instances (None: as the run reports it); on Ctrl-C, says how many are stored and returns
    None."""
    from excite.console import progress_bar
    from excite.dataset import DatasetStore

    bar = progress_bar(console)
    task = bar.add_task("solve", total=total, failed=0, rate=0.0)

    def show(p: Any) -> None:
        bar.update(task, total=p.total, completed=p.done, failed=p.failed, rate=p.rate)

    try:
        with bar:
            return run(show)
    except KeyboardInterrupt:
        done = 0
        if Path(out).is_file():
            with DatasetStore.open(out) as partial:
                done = partial.count()
        of = "" if total is None else f" of {total}"
        console.print(
            f"[yellow]interrupted[/yellow]: {done}{of} instances are safely stored in {out}; "
            "run the same command again to resume"
        )
        return None


def _dataset_polish(args: argparse.Namespace, source: str) -> int:
    import numpy as np

    from excite.dataset import DatasetStore, polish
    from excite.dataset.polishing import improved

    out = need(args.out, "dataset polish needs --out FILE.sqlite")
    if args.neighbours < 1:
        raise UsageError(f"--neighbours must be a positive integer, got {args.neighbours}")
    console = _console()
    console.print(
        f"{source}: each design re-solved from itself and {args.neighbours} neighbours' "
        f"designs, {_where(args)} -> {out}"
    )
    start = time.perf_counter()
    store = _with_progress(
        console, out, None,
        lambda progress: polish(
            source, out, args.neighbours, args.workers, args.scheduler, progress=progress
        ),
    )  # fmt: skip
    if store is None:
        return 130
    with store, DatasetStore.open(source) as before:
        old, new = before.arrays()["f"], store.arrays()["f"]
    better = int(np.sum(improved(new, old))) if len(old) == len(new) else 0
    console.print(
        f"done in {time.perf_counter() - start:.1f} s: {better} of {len(new)} designs improved, "
        f"f median {np.median(old):.6g} -> {np.median(new):.6g}"
    )
    return 0


@command(train_options)
def cmd_train(args: argparse.Namespace) -> int:
    """learn q0 -> amplitudes from a data set"""
    from excite.learning import train

    if args.ard and args.model != "gp":
        raise UsageError(f"--ard applies to --model gp, not {args.model}")
    if args.raw_targets and args.model == "knn":
        raise UsageError("--raw-targets applies to poly and gp: knn stores the designs as they are")
    params: dict[str, Any] = {"ard": True} if args.ard else {}
    if args.model == "knn":
        params["k"] = args.candidates
    start = time.perf_counter()
    smooth = False if args.raw_targets else None
    robot = robot_of(args, "the data set")
    data = args.data[0] if len(args.data) == 1 else args.data
    trained = train(
        data, args.model, args.out, params, args.n_train, args.candidates, robot, smooth
    )
    meta = trained.metadata
    print(
        f"trained {args.model} on {meta.n_train} designs of {meta.dataset.robot.name} (inputs: joints "
        f"{[i + 1 for i in meta.input_joints]}) in {time.perf_counter() - start:.1f} s -> {args.out}"
    )
    return 0


def _write_view(path: str, robot: Any, trajectory: Any, limits: Any, title: str) -> None:
    """The 3-D view of ``trajectory`` with the bodies and environment ``limits`` check (the
    payload sphere included)."""
    from excite.robot.model import with_payload_body
    from excite.view import view_trajectory

    bodies = with_payload_body(robot, limits.payload_size) if limits.collisions else robot
    env = limits.environment if limits.collisions else None
    view_trajectory(path, bodies, trajectory, env, title=title)


@command(plan_options)
def cmd_plan(args: argparse.Namespace) -> int:
    """generate an exciting trajectory online from a trained model"""
    from excite.console import print_plan
    from excite.learning import Planner
    from excite.trajectory.export import write_trajectory

    for written in (args.out, args.plot, args.view):
        if written:
            refuse_inputs(written, args.model)
    planner = Planner.load(args.model, robot_of(args, "the model file"))
    planner = planner.with_limits(safety_of(args, planner.limits))
    _safety_notes("plan", planner)
    q0 = need(args.q0, "plan needs --q0 with one value per joint")
    if args.round_trip and not args.out:
        raise UsageError("--round-trip is how --out writes the trajectory: give --out FILE too")
    criterion = planner.metadata.dataset.solver.criterion
    prior = _prior(args, planner.robot, planner.spec.n_samples, criterion)
    budget = AFTER_BUDGET_MS if prior is not None and args.budget_ms is None else args.budget_ms
    traj = planner.plan(q0, budget_ms=budget, refine_outside=args.refine_outside, prior=prior)
    if traj.excitation_note is not None:
        from excite.exceptions import PoorExcitationWarning

        warnings.warn(traj.excitation_note, PoorExcitationWarning, stacklevel=1)
    robot = planner.robot
    if args.out:
        write_trajectory(
            traj, args.out, args.rate, robot.joint_names,
            robot=robot.name, payload_frame=robot.payload_frame, round_trip=args.round_trip,
        )  # fmt: skip
    if args.plot:
        from excite.plots import plot_trajectory

        title = f"{robot.name}: {traj.f_label} ({traj.method})"
        plot_trajectory(
            traj, planner.feasible.bounds(q0), args.plot, title, robot.joint_names,
            robot=robot, limits=planner.limits,
        )  # fmt: skip
    if args.view:
        title = f"{robot.name}: {traj.f_label} ({traj.method})"
        _write_view(args.view, robot, traj, planner.limits, title)
    if args.json:
        print(dumps({"robot": robot.name, **traj.to_dict()}, indent=2))
        return 0
    console = _console()
    print_plan(console, robot.name, traj, planner.limits.safety(robot))
    for written in (args.out, args.plot, args.view):
        if written:
            console.print(f"wrote {written}")
    return 0


@command(evaluate_options)
def cmd_evaluate(args: argparse.Namespace) -> int:
    """compare a model's trajectories with solved designs"""
    from excite.learning import Planner, evaluate_on_dataset

    planner = Planner.load(args.model, robot_of(args, "the model file"))
    _safety_notes("evaluate", planner)
    s = evaluate_on_dataset(planner, args.data, args.from_index, args.budget_ms).summary()
    print(f"{planner.metadata.kind} model on {s['n']} test designs of {args.data}:")
    from excite.excitation.objective import LOG_DET

    criterion = planner.metadata.dataset.solver.criterion
    what = (
        f"information optimal/planned per parameter, exp((f - f*) / 10), criterion {criterion!r}"
        if criterion in LOG_DET
        else "f(planned)/f(optimal)"
    )
    print(
        f"  {what}: median {s['ratio_median']:.4f}, p90 {s['ratio_p90']:.4f}, "
        f"max {s['ratio_max']:.4f}"
    )
    print(f"  feasible: {s['feasible']}/{s['n']} ({100 * s['feasible'] / s['n']:.1f}%)")
    if s["torque_ratio_max"] is not None:
        print(f"  worst torque ratio: {s['torque_ratio_max']:.1%} of tau_max")
    print(f"  latency: p50 {s['latency_p50_us']:.0f} us, p99 {s['latency_p99_us']:.0f} us")
    return 0


def _safety_notes(command: str, planner: Any) -> None:
    """The notes on a planner's torque check and on safety settings its model lacks."""
    from excite.learning.planner import added_safety

    trained = planner.metadata.dataset.limits
    for note in (planner.torque_note, added_safety(trained, planner.limits)):
        if note:
            print(f"excite {command}: note: {note}", file=sys.stderr)


@command(simulate_options)
def cmd_simulate(args: argparse.Namespace) -> int:
    """write a simulated log (CSV) of a planned trajectory with a payload, noise and friction"""
    from excite.estimation import DEMO_PAYLOAD, Friction, NoiseModel, simulate_log
    from excite.learning import Planner
    from excite.rigid_body import InertialParameters

    refuse_inputs(args.out, args.model)
    planner = Planner.load(args.model, robot_of(args, "the model file"))
    traj = planner.plan(need(args.q0, "simulate needs --q0 with one value per joint"))
    values = args.payload if args.payload is not None else None
    if values is None:
        payload = DEMO_PAYLOAD
    elif len(values) in (1, 4, 7):
        com = values[1:4] if len(values) > 1 else [0.0, 0.0, 0.0]
        payload = InertialParameters.box(values[0], values[4:7] or [0.0, 0.0, 0.0], com)
    else:
        raise UsageError("--payload takes M, or M,CX,CY,CZ, or M,CX,CY,CZ,SX,SY,SZ")
    kind, colon, text = args.noise.partition(":")
    if kind == "none" and colon:
        raise UsageError(f"--noise none takes no level, got {args.noise!r}")
    levels = parse_floats(text) if text else [0.0]
    noise = NoiseModel(kind, levels[0] if len(levels) == 1 else levels)  # type: ignore[arg-type]
    if args.friction is not None and not 1 <= len(args.friction) <= 2:
        raise UsageError(f"--friction takes VISCOUS[,COULOMB], got {len(args.friction)} values")
    friction = Friction(*args.friction) if args.friction else None
    path = simulate_log(
        planner.robot, traj, payload, args.out, args.rate, args.periods, noise, friction,
        args.seed, round_trip=args.round_trip,
    )  # fmt: skip
    trip = " there and back" if args.round_trip else ""
    print(
        f"wrote {path}: {planner.robot.name}, {args.periods} period(s){trip} at {args.rate:g} Hz, "
        f"payload {payload.mass:g} kg in frame {planner.robot.payload_frame}, noise {args.noise}"
    )
    return 0


def _prior(args: argparse.Namespace, model: Any, samples: int, criterion: str) -> Any:
    """The information of the runs behind ``--after`` on a design grid of ``samples``, in the
    units of ``criterion``, or None."""
    if not args.after:
        return None
    from excite.estimation import prior_information
    from excite.estimation.information import estimate_info
    from excite.excitation.objective import WEIGHTED

    info = estimate_info(args.after)  # the file read once
    prior = prior_information({"info": info}, samples, model, weighted=criterion in WEIGHTED)
    print(
        f"excite {args.command}: note: designed for the information of the runs behind "
        f"{args.after} ({info.get('samples')} samples) and this one together: f is of the "
        "combined information, not comparable with a first run's",
        file=sys.stderr,
    )
    distrusted = [w for w in info.get("warnings") or [] if "do not trust" in w]
    if distrusted:
        warnings.warn(
            f"{args.after} was flagged by its model check ({distrusted[0].split(':')[0]}): the "
            "information it adds may be wrong; estimate from a run whose check passes first",
            stacklevel=2,
        )
    return prior


QUANTITY_NAMES = {"mass": "mass", "com": "COM", "inertia_com": "inertia"}


@command(estimate_options)
def cmd_estimate(args: argparse.Namespace) -> int:
    """estimate a payload from a logged run (CSV: t, q1..qn, [dq1..dqn, ddq1..ddqn,] tau1..taun)"""
    from excite.console import print_estimate
    from excite.estimation import estimate_from_logs

    model = robot_of(args)
    result = estimate_from_logs(
        model,
        args.log,
        args.baseline,
        args.method,
        args.tool_frame,
        args.q_tolerance,
        noise=args.noise,
        friction=args.friction,
        validate=args.validate,
    )
    for message in result.warnings:
        print(f"excite estimate: warning: {message}", file=sys.stderr)
    fmt = "json" if args.json else args.format
    if fmt == "json":
        print(dumps(result.to_dict(), indent=2))
    elif fmt == "table":
        print_estimate(_console(), result)
    else:
        from excite.estimation.vendor import format_payload

        unknown = [
            QUANTITY_NAMES[q] for q, known in result.estimate.identified.items() if not known
        ]
        spread = result.estimate.uncertainty
        if result.estimate.payload is None or (spread is not None and spread.no_payload):
            raise ExciteError(
                f"no payload detected in this log (its mass's interval includes 0): no {fmt} "
                "payload written"
            )
        if unknown:
            raise ExciteError(
                f"this log does not identify the payload's {' and '.join(unknown)}: no {fmt} "
                "payload written (--format table shows what it does identify; log a run of a "
                "planned trajectory)"
            )
        print(format_payload(result.frames["tool" if "tool" in result.frames else "payload"], fmt))
    return 1 if args.strict and result.warnings else 0


# -- the parser ---------------------------------------------------------------------------------
class _Version(argparse.Action):
    """``--version``: the version is looked up only when asked for (it costs every command
    ~40 ms of importlib.metadata otherwise)."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit")

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        from excite import __version__

        print(f"excite {__version__}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="excite",
        description="Exciting trajectories and payload identification for robot arms.",
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (func, options) in COMMANDS.items():
        help_ = " ".join((func.__doc__ or "").split())
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(func=func)
        if options is not None:
            options(p)
    return parser


def _join_negative_values(argv: list[str]) -> list[str]:
    """'--q0 -0.1,0.2' -> '--q0=-0.1,0.2' for every long option (--region, --floor, --payload,
    ...): argparse would read '-0.1,0.2' as an option (a flag given one says so)."""
    out: list[str] = []
    for arg in argv:
        negative = arg[:1] == "-" and (arg[1:2].isdigit() or arg[1:2] == ".")
        if out and out[-1].startswith("--") and out[-1] != "--" and "=" not in out[-1] and negative:
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt  # SIGTERM stops a command like Ctrl-C: cleanly, nothing lost


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad argument is one line (``excite CMD: error: ...``), like every other
    error, instead of the usage text and an exit from deep inside argparse."""

    def error(self, message: str) -> NoReturn:
        raise ArgumentError(self.prog, message)


def _warning_line(command: str) -> Any:
    """A ``warnings.showwarning`` that writes ``excite COMMAND: warning: message`` to stderr
    (no file, line or category: they name excite's code, not the user's input)."""

    def show(message: Warning | str, *_: Any, **__: Any) -> None:
        print(f"excite {command}: warning: {message}", file=sys.stderr)

    return show


FOLDER_OUT = ("demo", "reproduce")  # the commands whose --out is a folder


OUT_FORMATS = ("dataset", "train", "simulate")  # the commands whose --out has one format


def _out_format(command: str) -> tuple[str, tuple[str, ...]]:
    """What the --out of a command in OUT_FORMATS is, and its suffixes."""
    if command == "dataset":
        from excite.dataset import store

        return "data set (SQLite)", store.SUFFIXES
    if command == "train":
        from excite.learning import modelfile

        return "model file", modelfile.SUFFIXES
    from excite.estimation import logs

    return "log (CSV)", logs.SUFFIXES


def _refuse_bad_outputs(args: argparse.Namespace) -> None:
    """An output file given as an existing folder, or under a file, is refused before any work
    (it was found only when writing, after the solve)."""
    for name in ("out", "plot", "view"):
        value = getattr(args, name, None)
        if not isinstance(value, str):
            continue
        blocker = file_in_the_way(Path(value))
        if blocker is not None:
            raise UsageError(f"--{name} {value}: {blocker} is a file, not a folder")
        if name == "out" and args.command in OUT_FORMATS and not Path(value).exists():
            refuse_other_format(value, *_out_format(args.command))
        if name != "out" or args.command not in FOLDER_OUT:
            if Path(value).is_dir():
                raise UsageError(f"--{name} {value} is a folder: give a file name")
        elif Path(value).is_file():
            raise UsageError(f"--out {value} is a file: give a folder")


def main(argv: Sequence[str] | None = None) -> int:
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    parser = build_parser()
    try:
        args = parser.parse_args(
            _join_negative_values(list(sys.argv[1:] if argv is None else argv))
        )
    except ArgumentError as err:
        print(f"{err.prog}: error: {err} (see {err.prog} --help)", file=sys.stderr)
        return EXIT_USAGE
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        _refuse_bad_outputs(args)
        with warnings.catch_warnings():  # a warning is a line of the command's, not Python's
            warnings.showwarning = _warning_line(args.command)
            return int(args.func(args))
    except ExciteError as err:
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
