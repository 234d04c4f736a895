"""Online trajectory generation: q0 -> predicted amplitudes -> Remark 2 -> (refined) trajectory.

A :class:`Planner` evaluates a stored model with plain numpy, projects the prediction onto
(17)-(18) and scales it to the boundary of (14)-(16) for the given q0 (paper Sec. IV.C), so every
returned trajectory is feasible. Nearest-neighbour models yield k candidates and keep the one
with the lowest f. With a time budget the planner then refines by projected-gradient steps with
the exact gradient, keeping the best feasible point found in time ("prediction and correction").
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._threads import one_blas_thread
from excite._validation import as_float_array
from excite.design.objective import ExcitationObjective
from excite.exceptions import InfeasibleLimitsError, InvalidValueError, ShapeError
from excite.learning.modelfile import ModelFileError, load_model_file
from excite.learning.models import MODELS
from excite.robot import load_robot
from excite.robot.model import RobotModel
from excite.trajectory.constraints import MIN_RANGE, Limits, constraint_weights, equality_matrix
from excite.trajectory.fourier import Amplitudes, FourierTrajectory, TrajectorySpec

Array = NDArray[np.float64]
DEFAULT_MODEL = "ur5e-knn.excite"
_clock = time.perf_counter  # the planner's clock, s (a module attribute: tests drive it)


@dataclass(frozen=True, eq=False)
class PlannedTrajectory(FourierTrajectory):
    """A feasible exciting trajectory from the planner.

    in_training_region: q0 lies in the box the model was trained on. refined_steps: accepted
    correction steps. elapsed_s: planning time. method: how the amplitudes were obtained.
    """

    in_training_region: bool = True
    refined_steps: int = 0
    elapsed_s: float = 0.0
    method: str = ""
    _f: float | None = field(default=None, repr=False)
    _objective: ExcitationObjective | None = field(default=None, repr=False)

    @cached_property
    def f(self) -> float:
        """Criterion value (eq. 8) of this trajectory, exact SVD."""
        if self._objective is None:
            raise ValueError("no objective attached")
        return self._objective.report(self.amplitudes.vector).f


class Planner:
    """Generate exciting trajectories online from a trained model file.

    Build with :meth:`load`; ``plan(q0)`` returns a :class:`PlannedTrajectory`.
    """

    def __init__(self, meta: dict[str, Any], estimator: Any, robot: RobotModel) -> None:
        if robot.content_hash != meta["robot_hash"]:
            raise ModelFileError(
                f"model was trained for robot {meta['robot']!r} (hash {meta['robot_hash']}), "
                f"not {robot.name!r} (hash {robot.content_hash})"
            )
        self.meta = meta
        self.estimator = estimator
        self.robot = robot
        self.spec = TrajectorySpec(**meta["spec"])
        self.limits = Limits.from_dict(meta["limits"])
        self.per_joint = bool(meta["per_joint"])
        self.inputs = np.asarray(meta["input_joints"], dtype=int)
        self.region = tuple(meta["region"])
        self.n_candidates = int(meta.get("candidates", 1))
        self._objective = ExcitationObjective(
            robot, np.zeros(robot.n_joints), self.spec, self.per_joint, meta["solver"]["criterion"]
        )
        n, k = robot.n_joints, self.spec.n_harmonics
        self._groups = n if self.per_joint else 1
        self._kk = np.arange(1, k + 1, dtype=float)
        self._weights_t = np.ascontiguousarray(constraint_weights(self.spec).T)  # (K, 3)
        eq = equality_matrix(self.spec, self.limits.zero_initial_acceleration)
        self._eq_projector = np.eye(2 * k) - eq.T @ np.linalg.solve(eq @ eq.T, eq)
        self._static = [
            np.broadcast_to(np.asarray(v, float), (n,))
            for v in (self.limits.q_range, self.limits.dq_max, self.limits.ddq_max)
        ]
        if self.limits.use_robot_limits:
            self._static[1] = np.minimum(self._static[1], robot.dq_max)
            self._static[2] = np.minimum(self._static[2], robot.ddq_max)
        # Load the compiled kernels now, so that the first plan() is as fast as the others.
        x = self.postprocess(
            np.linspace(1.0, 2.0, self._objective.n_variables), np.stack(self._static)
        )
        self._objective.value_and_grad(x)
        self._objective.values(x[None])
        self.estimator.predict_one(np.zeros(len(self.inputs)))

    @classmethod
    def load(cls, path: str | Path | None = None, robot: RobotModel | None = None) -> Planner:
        """Planner from a model file; no path: the shipped default model for ur5e. ``robot``
        defaults to the built-in robot the model names (pass the model for URDF robots)."""
        if path is None:
            path = Path(str(resources.files("excite.learning") / "data" / DEFAULT_MODEL))
        mf = load_model_file(path)
        meta = mf.meta
        kind = meta.get("kind")
        if kind not in MODELS:
            raise ModelFileError(f"{path}: unknown model kind {kind!r}")
        try:
            estimator = MODELS[kind].from_arrays(mf.arrays, meta["params"])
        except KeyError as err:
            raise ModelFileError(f"{path} is damaged: missing {err}") from err
        if robot is None:
            robot = load_robot(meta["robot"])
        return cls(meta, estimator, robot)

    # -- online path -------------------------------------------------------------------------
    def _bounds(self, q0: Array) -> Array:
        """(3, n) effective bounds of (14)-(16) at q0 (the lean version of joint_bounds)."""
        q_range = self._static[0]
        if self.limits.use_robot_limits:
            q_range = np.minimum(q_range, np.minimum(q0 - self.robot.q_min, self.robot.q_max - q0))
        if q_range.min() <= MIN_RANGE:
            i = int(np.argmin(q_range))
            raise InfeasibleLimitsError(
                f"joint {self.robot.joint_names[i]!r} has no room to move from q0[{i}] = {q0[i]:.4g}"
            )
        return np.stack([q_range, self._static[1], self._static[2]])

    def _rhs(self, bounds: Array) -> Array:
        """Right-hand sides of (14)-(16) per amplitude group, (groups, 3)."""
        return bounds.T if self.per_joint else bounds.min(axis=1)[None, :]

    def postprocess(self, x: Array, bounds: Array) -> Array:
        """Remark 2 on solver-layout amplitudes x: projection onto (17)-(18) (the paper's mean
        subtraction, or the orthogonal projection when ddq(0) = 0 is required), then uniform
        scaling to the boundary of (14)-(16). bounds: (3, n) from the q0 at hand."""
        return self.postprocess_batch(x[None, :], bounds)[0]

    def postprocess_batch(self, xs: Array, bounds: Array) -> Array:
        """:meth:`postprocess` for a batch xs (c, n_variables), in one compiled call."""
        from excite.learning._kernels import remark2_batch

        return remark2_batch(  # type: ignore[no-any-return]
            np.ascontiguousarray(xs, dtype=float),
            self._groups,
            self._eq_projector,
            self._kk,
            self._weights_t,
            np.ascontiguousarray(self._rhs(bounds)),
            self.limits.zero_initial_acceleration,
        )

    def _check(self, q0: ArrayLike) -> Array:
        try:
            q = np.asarray(q0, dtype=float)
        except (TypeError, ValueError) as err:
            raise InvalidValueError(f"q0 must be numeric, got {q0!r}") from err
        n = self.robot.n_joints
        if q.shape != (n,):
            raise ShapeError(
                f"q0 must have shape ({n},) for robot {self.robot.name!r}, got {q.shape}"
            )
        inside = (q >= self.robot.q_min) & (q <= self.robot.q_max)  # False for NaN
        if not inside.all():
            as_float_array(q, "q0")  # names NaN or inf
            i = int(np.argmin(inside))
            raise InfeasibleLimitsError(
                f"q0[{i}] = {q[i]:.4g} is outside joint {self.robot.joint_names[i]!r} "
                f"limits [{self.robot.q_min[i]:.4g}, {self.robot.q_max[i]:.4g}]"
            )
        return q

    def predict(self, q0: ArrayLike) -> Array:
        """Post-processed amplitudes (solver layout) for q0, without evaluating f (fast path)."""
        q = self._check(q0)
        bounds = self._bounds(q)
        return self.postprocess(self.estimator.predict_one(q[self.inputs]), bounds)

    def plan(
        self, q0: ArrayLike, budget_ms: float | None = None, refine_outside: bool = False
    ) -> PlannedTrajectory:
        """A feasible exciting trajectory from q0 (n,), rad.

        budget_ms: time for prediction plus correction steps (None: prediction only; the f of
        the result is then computed when first read). refine_outside: refine with a 20 ms
        budget when q0 is outside the training region and no budget is given.
        """
        start = _clock()
        q = self._check(q0)
        bounds = self._bounds(q)
        lo, hi = self.region
        inside = bool(np.all((q[self.inputs] >= lo) & (q[self.inputs] <= hi)))
        if budget_ms is None and refine_outside and not inside:
            budget_ms = 20.0
        deadline = None if budget_ms is None else start + budget_ms * 1e-3
        objective = self._objective.with_q0(q)
        features = q[self.inputs]
        f_best: float | None = None
        if self.n_candidates > 1 and hasattr(self.estimator, "candidates"):
            # With time to spare, look at up to 4k neighbours (a better basin beats more steps),
            # nearest first, k at a time, for at most a third of the budget.
            chunk = self.n_candidates
            count = chunk * (4 if deadline is not None else 1)
            scout_until = start + (budget_ms or 0.0) * 1e-3 / 3
            xs = self.postprocess_batch(self.estimator.candidates(features, count), bounds)
            fs = objective.values(xs[:chunk])
            while len(fs) < len(xs) and _clock() <= scout_until:
                fs = np.concatenate([fs, objective.values(xs[len(fs) : len(fs) + chunk])])
            best = int(np.argmin(fs))
            x_best, f_best = xs[best], float(fs[best])
            method = f"best of {len(fs)} neighbours"
        else:
            x_best = self.postprocess(self.estimator.predict_one(features), bounds)
            method = f"{self.meta['kind']} prediction"
        steps = 0
        if deadline is not None:
            x_best, f_best, steps = self._refine(objective, x_best, f_best, bounds, deadline)
            method += f" + {steps} correction steps"
        amp = Amplitudes.from_vector(
            x_best, self.spec.n_harmonics, self.robot.n_joints if self.per_joint else None
        )
        traj = PlannedTrajectory(
            self.spec,
            q,
            amp,
            in_training_region=inside,
            refined_steps=steps,
            elapsed_s=_clock() - start,
            method=method,
            _objective=objective,
        )
        if f_best is not None and np.isfinite(f_best):
            traj.__dict__["f"] = float(f_best)
        return traj

    def _refine(
        self,
        objective: ExcitationObjective,
        x: Array,
        f0: float | None,
        bounds: Array,
        deadline: float,
    ) -> tuple[Array, float, int]:
        """SLSQP iterations of Problem 1 from x until ``deadline``; each iterate is
        post-processed back into the constraint set and the best feasible point seen is returned
        with its f and the number of improving iterations (f0: f at x, if known). The clock is
        checked before every objective evaluation, so the overrun is at most one evaluation."""
        from scipy.optimize import minimize

        from excite.design.solver import _SlsqpProblem
        from excite.trajectory.constraints import Bounds

        if f0 is None:
            f0 = objective.value(x)
        if not np.isfinite(f0):
            return x, f0, 0
        problem = _SlsqpProblem(objective, Bounds(*bounds), self.limits)
        best_f, best_x, improved = f0, x, 0
        cost = [0.0]  # slowest objective evaluation so far, s

        def fun(z: Array) -> tuple[float, Array]:
            start = _clock()
            if start + 2.0 * cost[0] > deadline:
                raise _OutOfTime
            f, g = problem.fun(z)
            cost[0] = max(cost[0], _clock() - start)
            return f / f0, g / f0

        def callback(zk: Array) -> None:
            nonlocal best_f, best_x, improved
            if _clock() + cost[0] > deadline:
                raise _OutOfTime
            candidate = self.postprocess(zk, bounds)
            f = objective.value(candidate)
            if f < best_f:
                best_f, best_x, improved = f, candidate, improved + 1

        try:
            with warnings.catch_warnings(), one_blas_thread():
                warnings.simplefilter("ignore", RuntimeWarning)
                minimize(
                    fun,
                    x,
                    jac=True,
                    method="SLSQP",
                    constraints=problem.constraints(),
                    callback=callback,
                    options={"maxiter": 100, "ftol": 1e-9},
                )
        except _OutOfTime:
            pass
        return best_x, best_f, improved


class _OutOfTime(Exception):
    """Raised inside the correction loop when the time budget is spent."""
