"""The main job end to end on one start configuration: plan online, simulate, estimate."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_rng
from excite.dynamics.regressor import payload_regressor
from excite.estimation.accuracy import relative_error
from excite.estimation.estimators import PayloadEstimate
from excite.estimation.noise import ArrayRows, estimate_noise_aware
from excite.estimation.simulate import DEMO_PAYLOAD, NoiseModel, simulate_torques
from excite.exceptions import InvalidValueError
from excite.learning.planner import PlannedTrajectory, Planner
from excite.rigid_body.inertia import InertialParameters
from excite.robot.model import RobotModel

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class DemoResult:
    """What ``excite demo`` shows: the trajectory, its planning latency, the estimate."""

    robot: RobotModel
    trajectory: PlannedTrajectory
    latency_s: float
    payload: InertialParameters
    estimate: PayloadEstimate
    relative_error: float
    figures: tuple[Path, ...]


def run_demo(
    q0: ArrayLike | None = None,
    seed: int = 0,
    payload: InertialParameters = DEMO_PAYLOAD,
    noise: NoiseModel | None = None,
    method: str = "lmi",
    out_dir: str | Path | None = None,
    planner: Planner | None = None,
) -> DemoResult:
    """Plan an exciting trajectory for q0 (default: a random start in the training region
    where the arm can rest, :meth:`Planner.random_start`) with
    ``planner`` (default: the shipped ur5e model), simulate the arm carrying ``payload`` with the paper's noise (1% of
    |tau'|), estimate the payload, and write two figures to ``out_dir`` if given."""
    if out_dir is not None and Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise InvalidValueError(f"{out_dir} is a file: give a folder for the demo's figures")
    planner = planner or Planner.load()
    rng = as_rng(seed, "seed")
    if q0 is None:
        q0 = planner.random_start(rng)
    q0 = np.asarray(q0, dtype=float)
    traj = planner.plan(q0)
    latency = traj.elapsed_s
    q, dq, ddq = traj.samples()
    measured = simulate_torques(
        planner.robot, payload, q, dq, ddq, noise or NoiseModel("paper", 0.01), rng
    )
    y = payload_regressor(planner.robot, q, dq, ddq)
    rows = ArrayRows(y, measured.load, np.abs(measured.measured))  # noise model fitted (FGLS)
    est, _ = estimate_noise_aware(rows, method)  # type: ignore[arg-type]
    figures: tuple[Path, ...] = ()
    if out_dir is not None:
        from excite.plots import plot_estimate, plot_trajectory

        out = Path(out_dir)
        bounds = planner.feasible.bounds(q0)
        figures = (
            plot_trajectory(
                traj,
                bounds,
                out / "trajectory.png",
                f"{planner.robot.name}: planned in {latency * 1e6:.0f} us, {traj.f_label}",
                planner.robot.joint_names,
                robot=planner.robot,
                payload=payload,
            ),
            plot_estimate(
                traj.spec.times,
                measured.load,
                (y @ est.phi).reshape(measured.load.shape),
                payload.to_phi(),
                est.phi,
                out / "estimate.png",
                f"{est.method} estimate of a {payload.mass:g} kg payload, "
                f"error {100 * relative_error(est.phi, payload.to_phi()):.2f}%",
            ),
        )
    return DemoResult(
        planner.robot,
        traj,
        latency,
        payload,
        est,
        relative_error(est.phi, payload.to_phi()),
        figures,
    )
