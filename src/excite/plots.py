"""Figures a user looks at: trajectories with their limits (matplotlib, no display needed)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from excite.exceptions import ShapeError

if TYPE_CHECKING:
    from excite.rigid_body.inertia import InertialParameters
    from excite.robot.model import RobotModel
    from excite.trajectory.constraints import Bounds, Limits
    from excite.trajectory.fourier import FourierTrajectory

Array = NDArray[np.float64]


def plot_trajectory(
    trajectory: FourierTrajectory,
    bounds: Bounds | None,
    path: str | Path,
    title: str = "",
    joint_names: tuple[str, ...] | None = None,
    *,
    robot: RobotModel | None = None,
    payload: InertialParameters | None = None,
    limits: Limits | None = None,
) -> Path:
    """Write q, dq, ddq (and, given ``robot``, the joint torques) over one period to ``path``:
    one column per joint, the dense motion (20 points per sample interval) with the samples
    t_j marked, the bounds of Problem 1 (eq. 14-16) and the robot's limits, each labelled.

    bounds: the right-hand sides of (14)-(16) for this q0 (None: not drawn).
    robot: the arm, for its limits and the torques tau (N m) of eq. (1) with ``payload`` (default:
    the payload mass the torque limit of ``limits`` was checked with, else the robot's rated
    one, as a point mass on the tip z axis at ``limits.payload_radius`` (0.1 m); none if
    neither is known).
    """
    plt = _pyplot()

    if robot is not None and robot.n_joints != trajectory.n_joints:
        raise ShapeError(
            f"the trajectory has {trajectory.n_joints} joints, robot {robot.name!r} has "
            f"{robot.n_joints}"
        )
    spec = trajectory.spec
    t = np.linspace(0.0, spec.duration, 20 * spec.n_samples + 1)
    dense = list(trajectory.at(t))
    samples = list(trajectory.samples())
    n = trajectory.n_joints
    names = joint_names or (robot.joint_names if robot else tuple(f"q{i + 1}" for i in range(n)))
    rows = _rows(trajectory, bounds, robot)
    torque_note = ""
    if robot is not None:
        payload, torque_note = _torque_payload(robot, payload, limits)
        dense += _torques(robot, dense, payload)
        samples += _torques(robot, samples, payload)[:1]
    width, height = 2.3 * n + 1.2, 2.0 * len(rows) + 1.4
    fig, axes = plt.subplots(len(rows), n, figsize=(width, height), sharex=True, squeeze=False)
    # a fixed layout: constrained_layout takes seconds for this many panels
    fig.subplots_adjust(
        left=1.0 / width, right=1 - 0.15 / width, top=1 - 0.55 / height, bottom=0.95 / height,
        wspace=0.3, hspace=0.28,
    )  # fmt: skip
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for r, row in enumerate(rows):
        for i in range(n):
            ax = axes[r, i]
            c = colors[i % len(colors)]
            if r == 3 and robot is not None:
                ax.plot(t, dense[4][:, i], color="0.6", lw=0.9)  # arm alone
                ax.set_title(_peak_text(dense[3][:, i], robot.tau_max[i]), fontsize=8, pad=3)
            ax.plot(t, dense[r][:, i], color=c, lw=1.5)
            ax.plot(spec.times, samples[r][:, i], ".", color=c, ms=2.5)
            _limit_lines(ax, row, i, dense[r][:, i])
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=8)
            if r == 0:
                ax.set_title(names[i], fontsize=10, color=c)
        axes[r, 0].set_ylabel(row.label + (torque_note if r == 3 else ""), fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]", fontsize=9)
    fig.legend(
        handles=_legend_handles(rows, robot is not None),
        loc="lower center",
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    fig.suptitle(title or "Exciting trajectory")
    return _save(fig, path, 110)


@dataclass(frozen=True)
class _Row:
    """One quantity of the trajectory figure: its axis label, the centre and half-width of the
    Problem 1 bound per joint (None: no bound) and the robot's limits (lower, upper) per joint."""

    label: str
    centre: Array
    bound: Array | None
    robot_lo: Array | None
    robot_hi: Array | None


def _rows(
    trajectory: FourierTrajectory, bounds: Bounds | None, robot: RobotModel | None
) -> list[_Row]:
    """q, dq, ddq (and tau with a robot): what each row shows and the limits drawn in it."""
    n = trajectory.n_joints
    zero = np.zeros(n)
    rows = [
        _Row(
            "q [rad]",
            trajectory.q0,
            None if bounds is None else bounds.q_range,
            None if robot is None else robot.q_min,
            None if robot is None else robot.q_max,
        ),
        _Row(
            "dq [rad/s]",
            zero,
            None if bounds is None else bounds.dq_max,
            None if robot is None else -robot.dq_max,
            None if robot is None else robot.dq_max,
        ),
        _Row(
            "ddq [rad/s²]",
            zero,
            None if bounds is None else bounds.ddq_max,
            None if robot is None else -robot.ddq_max,
            None if robot is None else robot.ddq_max,
        ),
    ]
    if robot is not None:
        rows.append(_Row("tau [N m]", zero, None, -robot.tau_max, robot.tau_max))
    return rows


_BOUND_STYLE: dict[str, Any] = {"color": "#b22222", "ls": "--", "lw": 1.0}
_ROBOT_STYLE: dict[str, Any] = {"color": "k", "ls": "-", "lw": 1.2}


def _limit_lines(ax: Any, row: _Row, i: int, values: Array) -> None:
    """The robot's limits (solid) and the bound of Problem 1 (dashed on top, shaded beyond) of
    joint i; the y range shows the motion and the bound, and a robot limit only where it is
    close (torques: always, the limit is the point of that row)."""
    edges = []
    if row.bound is not None and np.isfinite(row.bound[i]):
        edges = [row.centre[i] - row.bound[i], row.centre[i] + row.bound[i]]
    robot_lines = [
        float(x[i]) for x in (row.robot_lo, row.robot_hi) if x is not None and np.isfinite(x[i])
    ]
    shown = [float(values.min()), float(values.max()), *edges]
    if row.bound is None:
        shown += robot_lines
    lo, hi = min(shown), max(shown)
    pad = 0.12 * max(hi - lo, 1e-9)
    ax.set_ylim(lo - pad, hi + pad)  # fixed: lines outside it are not drawn
    for limit in robot_lines:
        ax.axhline(limit, **_ROBOT_STYLE)
    for edge, far in zip(edges, (lo - pad, hi + pad), strict=False):
        ax.axhline(edge, **_BOUND_STYLE)
        ax.axhspan(edge, far, color=_BOUND_STYLE["color"], alpha=0.07, lw=0)
    if row.label.startswith("q "):
        ax.axhline(row.centre[i], color="0.5", ls=":", lw=0.9)


def _legend_handles(rows: list[_Row], torques: bool) -> list[Any]:
    """What each line style means."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color="C0", lw=1.5, label="trajectory (one colour per joint)"),
        Line2D([], [], color="C0", ls="", marker=".", label="samples t_j of Y_L"),
        Line2D([], [], color="0.5", ls=":", label="q0, the start"),
    ]
    if any(row.bound is not None for row in rows):
        handles.append(
            Line2D(
                [],
                [],
                **_BOUND_STYLE,
                label="bound of Problem 1 for this q0: (14) q0 ± q_range, "
                "(15) |dq| ≤ dq_max, (16) |ddq| ≤ ddq_max",
            )
        )
    if any(row.robot_hi is not None for row in rows):
        handles.append(
            Line2D(
                [],
                [],
                **_ROBOT_STYLE,
                label="robot limit: joint range, velocity, "
                "acceleration, torque tau_max (where in view)",
            )
        )
    if torques:
        handles.append(Line2D([], [], color="0.6", lw=0.9, label="tau of the arm alone"))
    return handles


def _peak_text(tau: Array, tau_max: float) -> str:
    peak = float(np.max(np.abs(tau)))
    if not np.isfinite(tau_max):
        return f"peak {peak:.3g} N m (no tau_max known)"
    return f"peak {peak:.3g} N m = {peak / tau_max:.0%} of tau_max"


def _torque_payload(
    robot: RobotModel, payload: InertialParameters | None, limits: Limits | None
) -> tuple[InertialParameters | None, str]:
    """The payload of the torque row and its description for the row label."""
    from excite.rigid_body.inertia import InertialParameters

    if payload is not None:
        return payload, f"\nwith {payload.mass:g} kg payload"
    checked = None if limits is None else limits.payload_mass(robot)
    radius = 0.1 if limits is None else limits.payload_radius
    if checked is not None and checked > 0:
        mass = checked
        how = "rated" if limits is not None and limits.max_payload is None else "declared"
    elif np.isfinite(robot.rated_payload) and robot.rated_payload > 0:
        mass, how = float(robot.rated_payload), "rated"
    else:
        return None, "\nno payload (none rated or declared)"
    point = InertialParameters.point_mass(mass, [0.0, 0.0, radius])
    return point, f"\nwith {mass:g} kg ({how})\nat {radius:g} m on tip z"


def _torques(
    robot: RobotModel, states: list[Array], payload: InertialParameters | None
) -> list[Array]:
    """Joint torques (T, n) N m with ``payload`` in the tip frame, and of the arm alone:
    inverse dynamics (Alg. 1) plus the payload's wrench, tau = tau_arm + Y_L phi (eq. 3, 7)."""
    from excite.dynamics.inverse import inverse_dynamics
    from excite.dynamics.regressor import payload_regressor_samples

    q, dq, ddq = states[:3]
    arm = inverse_dynamics(robot, q, dq, ddq)
    if payload is None:
        return [arm, arm]
    return [arm + payload_regressor_samples(robot, q, dq, ddq) @ payload.to_phi(), arm]


def plot_estimate(
    t: np.ndarray,
    tau_load: np.ndarray,
    tau_fit: np.ndarray,
    phi_true: np.ndarray,
    phi_hat: np.ndarray,
    path: str | Path,
    title: str = "",
) -> Path:
    """Write measured vs fitted load torques per joint and true vs estimated phi to ``path``."""
    plt = _pyplot()

    n = tau_load.shape[1]
    fig = plt.figure(figsize=(11, 7), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, height_ratios=[1.3, 1])
    ax = fig.add_subplot(grid[0, :])
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i in range(n):
        c = colors[i % len(colors)]
        ax.plot(t, tau_load[:, i], ".", color=c, ms=3, alpha=0.6)
        ax.plot(t, tau_fit[:, i], "-", color=c, lw=1.2, label=f"joint {i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tau_L [N m]")
    ax.set_title("load torques: measured (dots) and Y_L @ phi_hat (lines)")
    ax.legend(ncol=n, fontsize=8)
    ax.grid(alpha=0.3)
    names = ["Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz", "m px", "m py", "m pz", "m"]
    for j, (sl, label) in enumerate(
        (
            (slice(0, 6), "inertia about the frame origin [kg m²]"),
            (slice(6, 10), "first moments [kg m], mass [kg]"),
        )
    ):
        ax2 = fig.add_subplot(grid[1, j])
        idx = np.arange(sl.stop - sl.start)
        ax2.bar(idx - 0.2, phi_true[sl], 0.4, label="true")
        ax2.bar(idx + 0.2, phi_hat[sl], 0.4, label="estimated")
        ax2.set_xticks(idx, names[sl])
        ax2.set_title(label, fontsize=10)
        ax2.grid(alpha=0.3, axis="y")
        ax2.legend(fontsize=8)
    fig.suptitle(title or "payload estimate")
    return _save(fig, path, 110)


def box_plot(
    groups: dict[str, np.ndarray], path: str | Path, title: str, ylabel: str, log: bool = False
) -> Path:
    """A box plot of each named group of values (the paper's Fig. 1-4 style)."""
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    labels = list(groups)
    ax.boxplot([np.asarray(groups[k], float) for k in labels], tick_labels=labels, showfliers=True)
    if log:
        ax.set_yscale("log")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path, 110)


def _pyplot() -> Any:
    """matplotlib.pyplot on the file-only Agg backend (no display needed), imported on use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str | Path, dpi: int) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix) and release it."""
    from excite._files import atomic_output
    from excite.exceptions import InvalidValueError

    out = Path(path)
    fmt = out.suffix[1:].lower()
    plt = _pyplot()
    try:
        if fmt not in fig.canvas.get_supported_filetypes():
            raise InvalidValueError(
                f"cannot draw {out}: use a file name matplotlib writes, e.g. .png, .pdf or .svg"
            )
        with atomic_output(out) as tmp:
            fig.savefig(tmp, dpi=dpi, format=fmt)
    finally:
        plt.close(fig)
    return out
