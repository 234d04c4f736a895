"""Benchmark of Problem 1 (excitation design) against a naive SciPy + pinocchio peer.

For random q0 ~ U([-pi/4, pi/4]^6) of the UR5e (seed 2026), both sides get the SAME 8 feasible
random starts (``build_problem(...).random_start(np.random.default_rng([seed, i]))``), the
paper's constraints (``Limits.paper()``: (14)-(18) only, which the peer implements) and the
same SLSQP settings (200 iterations, ftol 1e-7 on f / f(start)); the time per q0 is the wall
clock of all 8 starts, start generation excluded.

- ours: ``excite.excitation.design(model, q0, spec, limits, settings, initial=starts)``: exact
  gradients through the compiled regressor kernel;
- the peer: what one writes with the paper (or fmincon) in hand. f from a per-sample pinocchio
  loop (on our model, converted: the same function, checked to 1e-9) and an SVD; SciPy SLSQP
  with its default finite-difference gradients; (14)-(16) written with sqrt(A_k^2 + B_k^2)
  against the tightest joint's bound, (17)-(18) as equalities. A peer end point violating
  (14)-(18) by more than 1e-6 is discarded.

Also: distinct local optima among the starts, value_and_grad against value, and per-joint
amplitudes (8 own starts, rng [seed, i, 1]) against the shared design. One BLAS thread.

    python bench/bench_design.py [--quick] [--allow-dirty] [--out FILE]
"""

from __future__ import annotations

import sys
import time
import warnings
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import _common
import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from excite.excitation import SolverSettings, build_problem, design, warm
from excite.robot import load_robot
from excite.testing import pinocchio_payload_regressor, to_pinocchio
from excite.trajectory import Limits, TrajectorySpec

SEED = 2026
FEAS_TOL = 1e-6
PAPER_FMINCON_S = 10.0  # the paper's time per instance


class Peer:
    """The naive Problem 1 at one q0 with shared amplitudes x = [A, B]."""

    def __init__(self, pm, q0, bounds, spec: TrajectorySpec) -> None:
        self.pm, self.data, self.q0 = pm, pm.createData(), np.asarray(q0, dtype=float)
        self.w = spec.omega_f * np.arange(1, spec.n_harmonics + 1)
        t = np.arange(spec.n_samples) * (spec.duration / spec.n_samples)
        self.sin, self.cos = np.sin(np.outer(t, self.w)), np.cos(np.outer(t, self.w))
        self.weights = np.array([np.ones_like(self.w), self.w, self.w**2])
        limits = (bounds.q_range, bounds.dq_max, bounds.ddq_max)
        self.rhs = np.array([np.min(v) for v in limits])  # the tightest joint decides
        self.finite = np.isfinite(self.rhs)

    def f(self, x: np.ndarray) -> float:
        a, b = np.split(np.asarray(x, dtype=float), 2)
        w, ones = self.w, np.ones(self.q0.size)
        q = self.q0 + np.outer(self.sin @ a + self.cos @ b, ones)
        dq = np.outer(self.cos @ (w * a) - self.sin @ (w * b), ones)
        ddq = np.outer(-(self.sin @ (w**2 * a) + self.cos @ (w**2 * b)), ones)
        y = pinocchio_payload_regressor(self.pm, self.data, q, dq, ddq)
        s = np.linalg.svd(y, compute_uv=False)
        return 1e12 if s[-1] <= 1e-10 * s[0] else float(s[0] / s[-1] + 1.0 / s[-1])

    def slack(self, x: np.ndarray) -> np.ndarray:
        """Right-hand minus left-hand sides of (14)-(16) with a finite bound."""
        a, b = np.split(x, 2)
        return (self.rhs - self.weights @ np.sqrt(a**2 + b**2))[self.finite]

    def equalities(self, x: np.ndarray) -> np.ndarray:
        a, b = np.split(x, 2)
        return np.array([np.sum(b), np.arange(1, a.size + 1) @ a])  # (17), (18)

    def solve(self, starts, settings: SolverSettings) -> np.ndarray:
        """f at each start's end point (inf where it is infeasible)."""
        cons = [{"type": "ineq", "fun": self.slack}, {"type": "eq", "fun": self.equalities}]
        out = []
        for start in starts:
            scale = max(abs(self.f(start.vector)), 1.0)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                x = minimize(
                    lambda x, s=scale: self.f(x) / s,
                    start.vector,
                    method="SLSQP",
                    constraints=cons,
                    options={"maxiter": settings.max_iterations, "ftol": settings.tolerance},
                ).x
            violation = max(-self.slack(x).min(), np.abs(self.equalities(x)).max())
            out.append(self.f(x) if np.all(np.isfinite(x)) and violation <= FEAS_TOL else np.inf)
        return np.array(out)


def n_optima(start_f: np.ndarray) -> int:
    """Distinct f among the finite ends (relative 1e-4), as ``DesignResult.n_local_optima``."""
    f = np.sort(start_f[np.isfinite(start_f)])
    return int(1 + np.sum(np.diff(f) > 1e-4 * f[1:])) if f.size else 0


def timed(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, float]:
    """fn's result and its wall time, s."""
    t0 = time.perf_counter()
    return fn(*args, **kwargs), time.perf_counter() - t0


def main() -> int:
    args = _common.parser(__doc__).parse_args()
    run = _common.Run("bench_design", args, "numpy", "scipy", "numba", "pin")
    threadpool_limits(1)
    n_q0, n_per_joint = (3, 2) if args.quick else (50, 50)
    model, spec, solver = load_robot("ur5e"), TrajectorySpec(), SolverSettings()
    limits = Limits.paper()  # the constraints the peer implements
    pm = to_pinocchio(model)
    q0s = np.random.default_rng(SEED).uniform(-np.pi / 4, np.pi / 4, (50, model.n_joints))[:n_q0]
    warm()
    problem = build_problem(model, q0s[0], spec, limits)
    x = problem.random_start(np.random.default_rng(SEED + 1)).vector
    check = abs(Peer(pm, q0s[0], problem.bounds, spec).f(x) / problem.objective.report(x).f - 1)
    if not check < 1e-9:
        sys.exit(f"the peer does not compute our f (relative difference {check:.1e})")
    value_us, grad_us = (
        float(np.median(_common.call_times(fn, [x], 3000))) * 1e6
        for fn in (problem.objective.value, problem.objective.value_and_grad)
    )

    rows: dict[str, list[float]] = defaultdict(list)
    for i, q0 in enumerate(q0s):
        problem = build_problem(model, q0, spec, limits)
        rng = np.random.default_rng([SEED, i])
        starts = [problem.random_start(rng) for _ in range(solver.starts)]
        ours, t_ours = timed(design, model, q0, spec, limits, solver, initial=starts)
        peer_f, t_peer = timed(Peer(pm, q0, problem.bounds, spec).solve, starts, solver)
        row = {
            "time_ours_s": t_ours,
            "time_peer_s": t_peer,
            "f_ours": ours.f,
            "f_peer": peer_f.min(),
        }
        row |= {"optima_ours": ours.n_local_optima, "optima_peer": n_optima(peer_f)}
        if i < n_per_joint:
            pj_rng = np.random.default_rng([SEED, i, 1])
            pj, row["time_pj_s"] = timed(
                design, model, q0, spec, limits, replace(solver, per_joint=True), rng=pj_rng
            )
            row["f_per_joint"] = pj.f
        for k, v in row.items():
            rows[k].append(v)
        rows["peer_discarded"].append(int(np.sum(~np.isfinite(peer_f))))
        print(
            f"[{i + 1}/{n_q0}] ours {t_ours:.3f} s, peer {t_peer:.2f} s, f {ours.f:.4f}", flush=True
        )

    r = {k: np.array(v, dtype=float) for k, v in rows.items()}
    ratio = r["f_ours"] / r["f_peer"]  # a peer without a feasible end has f = inf: ratio 0
    stats = {k: _common.stats(r[k]) for k in ("time_ours_s", "time_peer_s", "time_pj_s")}
    results = stats | {
        "optima_ours": _common.stats(r["optima_ours"]),
        "optima_peer": _common.stats(r["optima_peer"]),
        "speedup": _common.stats(r["time_peer_s"] / r["time_ours_s"]),
        "f_ratio": _common.stats(ratio),
        "n_ours_better": int(np.sum(ratio < 0.999)),
        "n_peer_better": int(np.sum(ratio > 1.001)),
        "peer_discarded": int(r["peer_discarded"].sum()),
        "value_us": value_us,
        "value_and_grad_us": grad_us,
        "grad_over_value": grad_us / value_us,
        "per_joint_f_ratio": _common.stats(r["f_per_joint"] / r["f_ours"][: len(r["f_per_joint"])]),
        "vs_paper_fmincon": PAPER_FMINCON_S / stats["time_ours_s"]["median"],
        "identical_function_rel_diff": check,
        "per_q0": {k: v.tolist() for k, v in r.items()},
    }
    t = _common.target
    targets = [
        t(
            "speed-up over the peer, median of per-q0 ratios",
            results["speedup"]["median"],
            ">=",
            10,
        ),
        t("f ours / peer, median (to 1e-6)", results["f_ratio"]["median"], "<=", 1 + 1e-6),
        t(
            "time per q0, 8 starts, median (s; issue: about 0.1 s)",
            stats["time_ours_s"]["median"],
            "<=",
            0.1,
        ),
        t("objective + gradient / objective alone", grad_us / value_us, "<=", 3),
    ]
    setup = {"robot": "ur5e", "n_q0": n_q0, "n_per_joint": min(n_q0, n_per_joint), "seed": SEED}
    setup |= {"solver": solver.to_dict(), "spec": spec.to_dict(), "limits": limits.to_dict()}
    return run.write(setup, results, targets)


if __name__ == "__main__":
    sys.exit(main())
