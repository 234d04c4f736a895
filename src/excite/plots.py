"""Figures a user looks at: trajectories with their limits (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from excite.trajectory.constraints import Bounds
    from excite.trajectory.fourier import FourierTrajectory


def plot_trajectory(trajectory: FourierTrajectory, bounds: Bounds | None, path: str | Path,
                    title: str = "", joint_names: tuple[str, ...] | None = None) -> Path:
    """Write q, dq, ddq over one period (dense grid, samples marked) with the limits to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = trajectory.spec
    t = np.linspace(0.0, spec.duration, 20 * spec.n_samples + 1)
    dense = trajectory.at(t)
    samples = trajectory.samples()
    names = joint_names or tuple(f"q{i + 1}" for i in range(trajectory.n_joints))
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    labels = ("q [rad]", "dq [rad/s]", "ddq [rad/s²]")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for d, ax in enumerate(axes):
        for i in range(trajectory.n_joints):
            c = colors[i % len(colors)]
            ax.plot(t, dense[d][:, i], color=c, lw=1.4, label=names[i])
            ax.plot(spec.times, samples[d][:, i], ".", color=c, ms=2.5)
            if bounds is not None:
                if d == 0:
                    for sign in (-1, 1):
                        ax.axhline(trajectory.q0[i] + sign * bounds.q_range[i], color=c, ls=":", lw=0.8)
                else:
                    limit = (bounds.dq_max if d == 1 else bounds.ddq_max)[i]
                    if np.isfinite(limit):
                        for sign in (-1, 1):
                            ax.axhline(sign * limit, color="k" if np.allclose(
                                bounds.stacked()[d], limit) else c, ls="--", lw=0.8)
        ax.set_ylabel(labels[d])
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=min(6, trajectory.n_joints), fontsize=8, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or "Exciting trajectory (dotted: q0 ± range, dashed: limits)")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
