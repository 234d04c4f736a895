"""The command line's argument grammar: the option groups several commands share (the robot,
the limits, the solver), the per-command options, and their translation into library objects."""

from __future__ import annotations

import argparse
import math
import warnings
from typing import Any

from excite.exceptions import UsageError


def number(text: str) -> float:
    """float(text), but ValueError for '1_0' too, which float() reads as 10: in a number typed
    on a command line, a typo."""
    if "_" in text:
        raise ValueError(f"not a number: {text!r}")
    return float(text)


def finite_float(text: str) -> float:
    """A float option: NaN and infinity are refused here, before anything runs."""
    try:
        value = number(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """A seed or an index option: a non-negative integer, refused here otherwise."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {text!r}")
    return value


def parse_floats(text: str) -> list[float]:
    fields = text.replace(" ", "").split(",")
    if fields and fields[-1] == "":  # a trailing comma
        fields.pop()
    if "" in fields:
        raise argparse.ArgumentTypeError(f"an empty value between commas in {text!r}")
    try:
        return [number(v) for v in fields]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from err


def need(value: Any, message: str) -> Any:
    if value is None:
        raise UsageError(message)
    return value


def add_robot(p: argparse.ArgumentParser, default: str | None = "ur5e", help_: str = "") -> None:
    p.add_argument("--robot", default=default, help=help_ or "built-in name or URDF path (ur5e)")
    p.add_argument("--tip-link", help="URDF: the payload frame's link, e.g. tool0 or a flange")
    p.add_argument("--base-link", help="URDF: the chain's base link (default: the root)")
    p.add_argument(
        "--lock-joints",
        type=parse_locks,
        default={},
        metavar="NAME[=VALUE],...",
        help="URDF: joints to freeze (rad or m, default 0), e.g. gripper fingers",
    )
    p.add_argument(
        "--srdf", help="URDF: an SRDF whose disable_collisions pairs are not checked (MoveIt's)"
    )
    p.add_argument(
        "--tau-max",
        type=parse_per_joint,
        help="joint torque limits, N m: one value or one per joint, instead of the robot's "
        "(a URDF without efforts, the built-in puma560)",
    )


def parse_locks(text: str) -> dict[str, float]:
    out = {}
    for item in filter(None, (v.strip() for v in text.split(","))):
        name, _, value = item.partition("=")
        try:
            out[name.strip()] = number(value) if value else 0.0
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"expected NAME[=VALUE],..., got {item!r}") from err
    return out


def robot_of(args: argparse.Namespace, what: str = "") -> Any:
    """The robot of --robot/--tip-link/--base-link/--lock-joints/--srdf/--tau-max (None when no
    --robot and ``what`` names a file that stores its robot)."""
    from excite.robot import load_robot

    tau_max = getattr(args, "tau_max", None)
    if args.robot is None:
        if args.tip_link or args.base_link or args.lock_joints or args.srdf or tau_max is not None:
            raise UsageError(
                "--tip-link, --base-link, --lock-joints, --srdf and --tau-max need --robot"
            )
        if not what:
            raise UsageError("give the robot with --robot NAME|PATH.urdf")
        return None
    model = load_robot(args.robot, args.base_link, args.tip_link, args.lock_joints, args.srdf)
    return model if tau_max is None else model.with_torque_limits(tau_max)


def parse_per_joint(text: str) -> float | list[float]:
    values = parse_floats(text)
    if not values:
        raise argparse.ArgumentTypeError(f"expected a number or one per joint, got {text!r}")
    return values[0] if len(values) == 1 else values


def add_limits(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--q-range",
        type=parse_per_joint,
        default=0.7853981633974483,
        help="q-bar, rad: one value or one per joint (pi/4)",
    )
    p.add_argument(
        "--dq-max",
        type=parse_per_joint,
        default=float("inf"),
        help="velocity bound, rad/s: one value or one per joint (robot's limits)",
    )
    p.add_argument(
        "--ddq-max",
        type=parse_per_joint,
        default=4.0,
        help="acceleration bound, rad/s^2: one value or one per joint (4)",
    )
    add_safety(p)


def add_safety(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--max-payload",
        type=finite_float,
        metavar="KG",
        help="the heaviest payload the torque limits must hold (default: the robot's rated one)",
    )
    p.add_argument(
        "--paper",
        action="store_true",
        help="the paper's exact constraints (Table I): ddq(0) free, no torque limits, "
        "no collision avoidance",
    )
    p.add_argument(
        "--env",
        metavar="FILE",
        help="environment file (.json, .yaml): floor_z, clearance and boxes (pose and size); "
        "it replaces a model's own environment",
    )
    p.add_argument(
        "--floor",
        type=finite_float,
        metavar="Z",
        help="floor height in the base frame, m (0; over the --env file's)",
    )
    p.add_argument("--no-floor", action="store_true", help="no floor plane (over the --env file)")
    p.add_argument(
        "--clearance",
        type=finite_float,
        metavar="M",
        help="distance every body keeps, m (0.02; over the --env file's)",
    )
    p.add_argument(
        "--payload-size",
        type=finite_float,
        metavar="M",
        help="diameter of the tool/payload sphere at the flange, m (0.1; 0: none)",
    )
    p.add_argument(
        "--no-collisions", action="store_true", help="do not avoid the floor, boxes or the arm"
    )


_COLLISION_FLAGS = ("env", "floor", "no_floor", "clearance", "payload_size")


def safety_of(args: argparse.Namespace, limits: Any) -> Any:
    """``limits`` with the safety options: --paper (ddq(0) free, no torque limits, no collision
    avoidance), --max-payload, and the collision options (--env, --floor, --no-floor,
    --clearance, --payload-size; --no-collisions)."""
    from dataclasses import replace

    given = [
        f"--{f.replace('_', '-')}"
        for f in _COLLISION_FLAGS
        if getattr(args, f) is not None and getattr(args, f) is not False
    ]
    off = "--paper" if args.paper else "--no-collisions" if args.no_collisions else None
    if off and given:
        raise UsageError(f"{given[0]} sets collision avoidance, which {off} switches off")
    if args.floor is not None and args.no_floor:
        raise UsageError("--floor and --no-floor contradict each other")
    if args.paper:
        if args.max_payload is not None:
            raise UsageError("--max-payload sets the torque limits, which --paper switches off")
        return replace(
            limits, zero_initial_acceleration=False, torque_limits=False, collisions=False
        )
    if args.max_payload is not None:
        limits = replace(limits, max_payload=args.max_payload)
    if args.no_collisions:
        return replace(limits, collisions=False)
    return replace(limits, collisions=True, **_collision_settings(args, limits))


def _collision_settings(args: argparse.Namespace, limits: Any) -> dict[str, Any]:
    """The environment and payload size the collision options give (the file first, then the
    single options over it); what is not given stays as in ``limits``."""
    from dataclasses import replace

    from excite.collision import Environment, load_environment

    env = limits.environment if args.env is None else load_environment(args.env)
    if args.env is not None and limits.environment not in (env, Environment()):
        warnings.warn(
            f"the environment of {args.env} replaces the one of the model (floor z = "
            f"{limits.environment.floor_z} m, {len(limits.environment.boxes)} box(es))",
            stacklevel=2,
        )
    if args.no_floor:
        env = replace(env, floor_z=None)
    elif args.floor is not None:
        env = replace(env, floor_z=args.floor)
    if args.clearance is not None:
        if args.clearance < 0:
            raise UsageError(f"--clearance must be >= 0 m, got {args.clearance:g}")
        env = replace(env, clearance=args.clearance)
    out: dict[str, Any] = {"environment": env}
    if args.payload_size is not None:
        if args.payload_size < 0:
            raise UsageError(f"--payload-size must be >= 0 m, got {args.payload_size:g}")
        out["payload_size"] = args.payload_size
    return out


def limits_of(args: argparse.Namespace) -> Any:
    from excite.trajectory import Limits

    limits = Limits(q_range=args.q_range, dq_max=args.dq_max, ddq_max=args.ddq_max)
    return safety_of(args, limits)


def add_q0(p: argparse.ArgumentParser, robot: bool = False) -> None:
    p.add_argument("--q0", type=parse_floats, help="start configuration, comma-separated rad")
    if robot:
        add_robot(p)


CRITERIA = ("paper", "cond", "logdet", "noise", "friction")


def add_solver(p: argparse.ArgumentParser) -> None:
    p.add_argument("--starts", type=int, default=8, help="random feasible starts per q0 (8)")
    p.add_argument(
        "--max-iterations", type=int, default=200, help="SLSQP iterations per start (200)"
    )
    p.add_argument("--per-joint", action="store_true", help="one amplitude set per joint")
    p.add_argument(
        "--criterion",
        default="paper",
        choices=CRITERIA,  # excite.excitation.CRITERIA (not imported: ~1 s of start-up)
        help="paper: cond + 1/sigma_min of Y_L (eq. 8); cond; logdet: -log det Y_L^T Y_L; "
        "noise: -log det of Y_L weighted by the expected torque noise (1 %% of |tau'|) and "
        "scaled to a nominal payload, as the noise-aware estimator sees it (about 2x slower); "
        "friction: the same for an estimate that identifies joint friction too "
        "(estimate --friction)",
    )
    p.add_argument("--seed", type=non_negative_int, default=0)


def add_method(p: argparse.ArgumentParser) -> None:
    p.add_argument("--method", default="lmi", choices=("ols", "wls", "sdp", "lmi"))


def solver_settings(args: argparse.Namespace) -> Any:
    from excite.excitation import SolverSettings

    return SolverSettings(
        starts=args.starts,
        per_joint=args.per_joint,
        criterion=args.criterion,
        max_iterations=args.max_iterations,
    )


def regressor_options(p: argparse.ArgumentParser) -> None:
    add_q0(p, robot=True)
    add_limits(p)  # the start's checks: a small arm needs a smaller payload sphere, say


def demo_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--q0", type=parse_floats, help="start configuration (default: random in Q)")
    p.add_argument("--seed", type=non_negative_int, default=0)
    add_method(p)
    p.add_argument("--out", default="excite-demo", help="folder for the figures (excite-demo)")
    p.add_argument("--model", help="plan with this model file, for its robot (default: ur5e's)")
    add_robot(p, None, "if given: must be the model's robot (the model file stores it)")


def reproduce_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="ur5e", help="built-in robot (ur5e)")
    p.add_argument("--n", type=int, default=None, help="M, start configurations (2000)")
    p.add_argument("--seed", type=non_negative_int, default=0)
    p.add_argument("--quick", action="store_true", help="a small run (M = 40) for a smoke test")
    p.add_argument("--data", help="reuse this data set instead of out/dataset-*.sqlite")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", default="results", help="output folder (results)")


def design_options(p: argparse.ArgumentParser) -> None:
    add_q0(p, robot=True)
    add_solver(p)
    p.add_argument("--harmonics", type=int, default=3, help="K (default 3, Table I)")
    add_limits(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.add_argument("--plot", metavar="PNG", help="draw q, dq, ddq, torques with limits (PNG)")
    p.add_argument("--view", metavar="HTML", help="write a 3-D view of the motion (offline HTML)")
    add_after(p)


def add_after(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--after",
        metavar="JSON",
        help="an estimate of runs already made ('excite estimate --json'): design the next run "
        "for the combined information (plan: with a 50 ms budget unless --budget-ms), then "
        "estimate from all the logs together (--log first.csv --log next.csv)",
    )


DATASET_ACTIONS = ("info", "export", "polish")


def dataset_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(  # no choices=: an unknown option's value would be read as the action
        "action",  # and named instead of the option (checked by cmd_dataset)
        nargs="?",
        metavar="{" + ",".join(DATASET_ACTIONS) + "}",
        help="inspect or export a data set, or polish it: re-solve each design from its "
        "neighbours' designs into --out, keeping the better",
    )
    p.add_argument("file", nargs="?", help="data-set file for info/export/polish")
    p.add_argument(
        "--neighbours",
        type=int,
        default=4,
        help="polish: neighbours' designs each design is re-solved from (4)",
    )
    add_robot(p)
    p.add_argument("-n", type=int, default=2000, help="number of start configurations (2000)")
    p.add_argument("--out", help="SQLite store to create or resume")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (all cores)")
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786")
    add_solver(p)
    p.add_argument("--sampler", default="uniform", choices=("uniform", "sobol", "lhs"))
    p.add_argument(
        "--region",
        type=parse_region,
        metavar="LO,HI[;LO,HI...]|paper",
        help="start region, rad: one box for all joints or one per joint, or 'paper' "
        "for Table I's [-pi/4, pi/4] (default: the joint limits less the q-range)",
    )
    add_limits(p)
    p.add_argument("--to", help="export target (.npz, .csv, .parquet)")


def parse_region(text: str) -> Any:
    if text.strip().lower() == "paper":
        from excite.dataset import PAPER_REGION

        return PAPER_REGION
    boxes = [parse_floats(part) for part in text.split(";") if part.strip()]
    if not boxes or any(len(b) != 2 for b in boxes):
        raise argparse.ArgumentTypeError(f"expected LO,HI or LO,HI;LO,HI;... rad, got {text!r}")
    return boxes[0] if len(boxes) == 1 else boxes


def train_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "data",
        nargs="+",
        help="data-set file (.sqlite) from 'excite dataset'; several of one problem (other "
        "regions or seeds) make one model",
    )
    p.add_argument("--model", default="knn", choices=("poly", "gp", "knn"))
    p.add_argument("--out", required=True, help="model file to write (.excite)")
    p.add_argument("--n-train", type=int, default=None, help="train on instances with index < N")
    p.add_argument("--candidates", type=int, default=8, help="knn: neighbours evaluated online (8)")
    p.add_argument("--ard", action="store_true", help="gp: one length scale per input")
    p.add_argument("--raw-targets", action="store_true", help="poly/gp: fit the raw designs")
    add_robot(p, None, "if given: must be the data set's robot (the data set stores it)")


ROUND_TRIP_HELP = (
    "each period followed by the same motion backwards (twice as long): estimated with "
    "--friction, friction then takes none of the payload's information"
)


def plan_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", help="model file (default: the shipped ur5e model)")
    add_q0(p)
    p.add_argument("--budget-ms", type=finite_float, help="refine with solver steps for this long")
    p.add_argument("--refine-outside", action="store_true", help="refine when q0 is outside Q")
    p.add_argument(
        "--out",
        help="write the trajectory at --rate: .csv, .json, .yaml (ROS 2 "
        "JointTrajectory) or .script (URScript servoj, UR arms)",
    )
    p.add_argument(
        "--rate", type=finite_float, default=500.0, help="controller rate for --out, Hz (500)"
    )
    p.add_argument("--round-trip", action="store_true", help=ROUND_TRIP_HELP)
    add_safety(p)
    p.add_argument("--plot", metavar="PNG", help="draw q, dq, ddq, torques with limits")
    p.add_argument("--view", metavar="HTML", help="write a 3-D view of the motion (offline HTML)")
    p.add_argument("--json", action="store_true")
    add_robot(p, None, "if given: must be the model's robot (the model file stores it)")
    add_after(p)


def evaluate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", help="model file (default: the shipped ur5e model)")
    p.add_argument("--data", required=True, help="data set with the optimal designs")
    p.add_argument(
        "--from-index", type=non_negative_int, default=0, help="test on instances with index >= N"
    )
    p.add_argument("--budget-ms", type=finite_float, default=None)
    add_robot(p, None, "if given: must be the model's robot (the model file stores it)")


def simulate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", help="model file to plan with (default: the shipped ur5e model)")
    add_q0(p)
    p.add_argument(
        "--payload",
        type=parse_floats,
        metavar="M[,CX,CY,CZ[,SX,SY,SZ]]",
        help="payload mass kg, COM m and box size m in the payload frame "
        "(default: the demo's 2 kg box); 0 for a run without payload",
    )
    p.add_argument(
        "--noise",
        default="paper:0.01",
        metavar="KIND:LEVEL",
        help="paper:REL (of |tau'|), load:REL, absolute:N_M[,...] or none",
    )
    p.add_argument(
        "--friction",
        type=parse_floats,
        metavar="VISCOUS[,COULOMB]",
        help="joint friction, N m s/rad and N m (default none)",
    )
    p.add_argument("--rate", type=finite_float, default=500.0, help="log rate, Hz (500)")
    p.add_argument("--periods", type=int, default=1, help="periods of the trajectory (1)")
    p.add_argument("--round-trip", action="store_true", help=ROUND_TRIP_HELP)
    p.add_argument("--seed", type=non_negative_int, default=0)
    p.add_argument("--out", required=True, help="CSV log to write")
    add_robot(p, None, "if given: must be the model's robot (the model file stores it)")


def estimate_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--log",
        required=True,
        action="append",
        help="CSV log of the run with the payload; repeat it to estimate from several runs "
        "together (e.g. one planned with --after)",
    )
    p.add_argument(
        "--baseline",
        action="append",
        help="CSV log of the same trajectory without payload (one per --log)",
    )
    add_robot(p, None, "the robot that made the log: built-in name or URDF path (required)")
    add_method(p)
    p.add_argument(
        "--tool-frame",
        type=parse_floats,
        help="x,y,z,roll,pitch,yaw of a tool frame in the payload frame (m, rad)",
    )
    p.add_argument(
        "--q-tolerance", type=finite_float, default=0.01, help="max |q - q_baseline|, rad"
    )
    p.add_argument(
        "--noise",
        default="fit",
        help="torque noise model weighting the rows: 'fit' (a + b |tau| per joint, fitted from "
        "the residuals; default), 'none' (unweighted), 'rel:0.01', 'abs:0.5' or "
        "'abs:0.5,0.5,...' (N m), or both joined by '+'",
    )
    p.add_argument(
        "--validate",
        metavar="CSV",
        help="a log of another run with the same payload: check that the estimate predicts its "
        "torques (link-model mode)",
    )
    p.add_argument(
        "--friction",
        nargs="?",
        const="viscous+coulomb",
        default="none",
        choices=("none", "viscous+coulomb", "viscous+coulomb+offset"),
        help="also estimate joint friction (viscous and Coulomb; '+offset' adds a torque offset) "
        "with the payload; link-model mode only (it cancels against a baseline log)",
    )
    p.add_argument(
        "--format",
        default="table",
        choices=("table", "json", "ur", "franka", "kuka"),
        help="a table, JSON, or the payload as UR/Franka/KUKA controllers take it",
    )
    p.add_argument("--json", action="store_true", help="same as --format json")
    p.add_argument("--strict", action="store_true", help="exit 1 when any warning was given")
