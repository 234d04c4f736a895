"""Online trajectory generation: q0 -> candidates -> Remark 2 -> scores -> best (-> correction).

A :class:`Planner` runs one pipeline per query, each step once: the learned model predicts
candidate amplitudes (a nearest-neighbour library yields k of them), the trajectory layer's
feasible set post-processes them for q0 (projection onto (17)-(18), uniform scaling to the
boundary of (14)-(16), paper Sec. IV.C), the design layer's objective scores them in one batched
call, and the best is kept. With a time budget the design layer's SLSQP correction then refines
it, keeping the best feasible point found in time ("prediction and correction").

Every returned trajectory is safe under the planner's limits (by default the model's motion
limits with the current safety settings: ddq(0) = 0 and the robot's torque limits with its
rated or declared maximum payload, and the clearance from the floor, the environment's boxes
and the arm itself, whatever the model was trained with). The candidates are screened in one
pass (the clearance at every 5th sample: most that fail, fail there), then checked on a grid 20
times denser than the samples (``ExcitationProblem.check``), best first, and failing ones are
dropped; the correction keeps the path constraints and its result is checked too. If none of
the nearest candidates passes, the next neighbours are looked at the same way, and each of the
nearest is scaled down towards q0 (which keeps the equalities) as far as the screen allows, then,
with per-joint amplitudes, each joint's motion is raised back in turn as far as the screen allows
(a joint that does not bring the arm near the obstacle keeps its whole motion), and the best of
them by f is scaled further until it passes the check; the better of the two by f is returned. A
q0 where the arm cannot even rest is refused.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array, as_rng, real_number
from excite.exceptions import (
    CollisionError,
    InfeasibleLimitsError,
    InvalidValueError,
    RobotMismatchError,
    SmallMotionWarning,
    StartConfigurationError,
)
from excite.excitation.objective import ExcitationObjective
from excite.excitation.problem import ExcitationProblem, SafetyCheck, path_constraints
from excite.excitation.solver import poor_excitation_note, refine, warm_refine
from excite.learning.training import TrainedModel
from excite.robot.model import RobotModel, robot_mismatch
from excite.trajectory.constraints import Bounds, Limits
from excite.trajectory.feasible_set import FeasibleSet
from excite.trajectory.fourier import FourierTrajectory

Array = NDArray[np.float64]
DEFAULT_MODEL = "ur5e-knn.excite"
SCREEN_STRIDE = 5  # the candidates' screen: every 5th sample
SCREEN_SLACK = 0.02  # margin the scale-down's first guess keeps at the samples (2 mm clearance)
GUESS_STEPS = 6  # regula falsi steps of the scale-down guesses
JOINT_STEPS = 3  # then each joint's, raising it back (per-joint amplitudes)
SMALL_MOTION = 0.5  # a plan scaled below this fraction of its motion is said to excite little
SCOUT = 4  # neighbours looked at, in n_candidates: with a budget, or when the nearest all fail
# Farther candidates checked at most, where the nearest scaled down set the bar: the one
# returned was the first better than that in 15 of 16 such plans (two models, 1000 starts; the
# 16th was the tenth checked, and 1.1 % better in f than the nearest scaled), and each failing
# check costs about a quarter of a millisecond.
FARTHER_TRIES = 2
START_DRAWS = 1000  # random_start: draws before giving up
WARM_BUDGET_MS = 5.0  # the warm-up plan's budget: long enough for a correction step
# The correction ends this many dense checks (their recent cost) before the budget, for the check
# of what it returns: a budget is kept, not overrun by that check.
CHECK_RESERVE = 1.5
_clock = time.perf_counter  # the planner's clock, s (a module attribute: tests drive it)


@dataclass(frozen=True, eq=False)
class PlannedTrajectory(FourierTrajectory):
    """A feasible exciting trajectory from the planner.

    in_training_region: q0 lies in the box the model was trained on. refined_steps: accepted
    correction steps. elapsed_s: planning time, the check included. method: how the amplitudes
    were obtained. check: the dense check it passed (its torque_ratio: an upper bound of max
    |tau| / tau_max on the dense grid, None if torques are not checked). joint_scales (n,): the
    factors each joint's motion of the best candidate was scaled down by when none passed (all 1:
    not needed), and ``scaled`` the smallest of them.
    """

    in_training_region: bool = True
    refined_steps: int = 0
    elapsed_s: float = 0.0
    method: str = ""
    check: SafetyCheck | None = field(default=None, repr=False)
    joint_scales: Array | None = field(default=None, repr=False)
    _objective: ExcitationObjective | None = field(default=None, repr=False)
    _problem: ExcitationProblem | None = field(default=None, repr=False)

    @property
    def scaled(self) -> float:
        """The smallest factor a joint's motion was scaled down by to pass the check (1: none)."""
        return 1.0 if self.joint_scales is None else float(np.min(self.joint_scales))

    @property
    def torque_ratio(self) -> float | None:
        """Upper bound of max |tau| / tau_max on the dense grid (None: torques not checked)."""
        return None if self.check is None else self.check.torque_ratio

    @cached_property
    def min_clearance(self) -> float | None:
        """The least distance (m) between the bodies kept apart, exactly on the dense grid
        (the check's own value is a lower bound); None if collisions are not checked."""
        if self._problem is None or self.check is None or self.check.clearance is None:
            return None if self.check is None else self.check.clearance
        return self._problem.check(self.amplitudes.vector, exact=True).clearance

    @cached_property
    def regressor_cond(self) -> float:
        """cond(Y_L) of the plain regressor at the samples (eq. 8's, whatever the criterion),
        computed when first read (plan() does not: latency)."""
        if self._objective is None:
            raise ValueError("no objective attached")
        return self._objective.regressor_cond(self.amplitudes.vector)

    @cached_property
    def excitation_note(self) -> str | None:
        """What to tell the user of a plan that hardly excites some payload parameters
        (:attr:`regressor_cond` above ``POOR_CONDITION``, as ``design`` warns; not with a
        prior), else None."""
        if self._problem is None:
            return None
        cure = (
            "per-joint amplitudes let the others move: plan with a model of per-joint designs "
            "(excite dataset --per-joint), as the shipped one is"
        )
        return poor_excitation_note(
            self._problem, self.amplitudes.vector, self.regressor_cond, cure
        )

    @property
    def criterion(self) -> str:
        """The criterion f is of ('paper': eq. 8; see :class:`ExcitationObjective`)."""
        return "paper" if self._objective is None else str(self._objective.criterion)

    @property
    def f_label(self) -> str:
        """'f = ...', naming the criterion unless it is the paper's (eq. 8)."""
        text = f"f = {self.f:.6g}"
        return text if self.criterion == "paper" else f"{text} (criterion '{self.criterion}')"

    @cached_property
    def f(self) -> float:
        """Criterion value (eq. 8) of this trajectory, exact SVD."""
        if self._objective is None:
            raise ValueError("no objective attached")
        return self._objective.report(self.amplitudes.vector).f

    def to_dict(self) -> dict[str, object]:
        """The plan as plain JSON-able values (``excite plan --json``)."""
        return {
            "q0": self.q0.tolist(),
            "f": self.f,
            "criterion": self.criterion,
            "method": self.method,
            "in_training_region": self.in_training_region,
            "latency_ms": self.elapsed_s * 1e3,
            "torque_ratio": self.torque_ratio,
            "min_clearance": self.min_clearance,
            "scaled": self.scaled,
            "regressor_cond": self.regressor_cond,
            "joint_scales": None if self.joint_scales is None else self.joint_scales.tolist(),
            "A": self.amplitudes.A.tolist(),
            "B": self.amplitudes.B.tolist(),
        }


def _budget(budget_ms: float | None) -> float | None:
    if budget_ms is None:
        return None
    budget = real_number(budget_ms)
    if budget is None:
        raise InvalidValueError(f"budget_ms must be a number of milliseconds, got {budget_ms!r}")
    if not np.isfinite(budget) or budget <= 0:
        raise InvalidValueError(f"budget_ms must be positive and finite, got {budget_ms}")
    return budget


class Planner:
    """Generate exciting trajectories online from a trained model.

    Build with :meth:`load`; ``plan(q0)`` returns a :class:`PlannedTrajectory`. limits: the
    constraints every plan satisfies; default :func:`planner_limits` of the model's.
    """

    def __init__(
        self, trained: TrainedModel, robot: RobotModel | None = None, limits: Limits | None = None
    ) -> None:
        meta = trained.metadata
        settings = meta.dataset
        if robot is not None and robot.content_hash != settings.robot_hash:
            raise RobotMismatchError(robot_mismatch("the model", settings.robot, robot))
        if limits is not None and not isinstance(limits, Limits):
            raise InvalidValueError(f"limits must be a Limits, got {type(limits).__name__}")
        robot = settings.robot
        self.trained = trained
        self.metadata = meta
        self.estimator = trained.estimator
        self.robot = robot
        self.spec = settings.spec
        self.limits = planner_limits(settings.limits) if limits is None else limits
        self.torque_note = self.limits.torque_note(robot)
        self.inputs = np.asarray(meta.input_joints, dtype=int)
        self.region = settings.box  # (n, 2), rad
        self.n_candidates = meta.candidates
        solver = settings.solver
        self.feasible = FeasibleSet(robot, self.spec, self.limits, solver.per_joint)
        self.path = path_constraints(robot, self.spec, self.limits, solver.per_joint)
        self._objective = ExcitationObjective(
            robot,
            np.zeros(robot.n_joints),
            self.spec,
            solver.per_joint,
            solver.criterion,
            solver.column_scale,
        )
        self._check_s = 0.0  # a dense check's recent cost, s: its slowest, decaying
        self._warm()

    def _warm(self) -> None:
        """Load every kernel the pipeline uses now, so that the first plan() is as fast as the
        others."""
        ones = np.ones(self.robot.n_joints)
        bounds = Bounds(ones, ones, ones, self.limits.zero_initial_acceleration)
        x = self.feasible.project(np.linspace(1.0, 2.0, self.feasible.n_variables), bounds)
        self._objective.value_and_grad(x)
        self._objective.values(x[None])
        self.path.minima(x, np.zeros(self.robot.n_joints))
        self.estimator.candidates(np.zeros(len(self.inputs)), self.n_candidates)
        try:  # and every first-use cost of the pipeline (the correction's too) once
            q0 = self.random_start(0)
        except InfeasibleLimitsError:
            return
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SmallMotionWarning)
            plan = self.plan(q0, budget_ms=WARM_BUDGET_MS)
        warm_refine(self.problem(q0), plan.amplitudes.vector)

    @classmethod
    def load(
        cls,
        path: str | Path | None = None,
        robot: RobotModel | None = None,
        limits: Limits | None = None,
    ) -> Planner:
        """Planner from a model file (no path: the shipped default model for ur5e). The file
        holds its robot model; a ``robot`` given too must be the same (by content hash).
        limits: see :class:`Planner`."""
        if path is None:
            path = Path(str(resources.files("excite.learning") / "data" / DEFAULT_MODEL))
        if robot is not None and not isinstance(robot, RobotModel):
            raise InvalidValueError(
                f"robot must be a RobotModel (e.g. load_robot({robot!r})), got {type(robot).__name__}"
            )
        return cls(TrainedModel.load(path), robot, limits)

    def with_limits(self, limits: Limits) -> Planner:
        """This planner's model with other ``limits`` (itself if they are equal)."""
        return self if limits == self.limits else Planner(self.trained, None, limits)

    def problem(self, q0: ArrayLike, check_start: bool = True) -> ExcitationProblem:
        """Problem 1 at q0 (n,), rad, as the planner poses it; raises for an unusable q0 (with
        ``check_start``, also for one where the arm cannot rest)."""
        return ExcitationProblem.start_at(
            self._objective, self.feasible, q0, self.path, check_start
        )

    def random_start(self, rng: np.random.Generator | int | None = None) -> Array:
        """A start q0 (n,), rad, uniform in the training region and redrawn (at most 1000
        times) until the arm can rest there: clear of the floor, the boxes and itself, and
        holding the payload within its torque limits."""
        generator = as_rng(rng)
        low, high = self.region[:, 0], self.region[:, 1]
        for _ in range(START_DRAWS):
            q0 = generator.uniform(low, high)
            try:
                self.problem(q0)
            except (CollisionError, StartConfigurationError):
                continue
            return q0
        raise InfeasibleLimitsError(
            f"no start in the training region where the arm can rest, in {START_DRAWS} draws"
        )

    def in_region(self, q0: ArrayLike) -> bool:
        """Whether q0 (n,), rad, lies in the training region on the model's input joints, a
        revolute joint's angle taken modulo 2 pi (q and q + 2 pi pose the arm alike)."""
        return self._inside(as_float_array(q0, "q0", (self.robot.n_joints,)))

    def _inside(self, q: Array) -> bool:
        """in_region for a validated q (n,)."""
        low, width, turn = self._box
        offset = q[self.inputs] - low
        offset[turn] %= 2 * np.pi
        return bool(((offset >= 0) & (offset <= width)).all())

    @cached_property
    def _box(self) -> tuple[Array, Array, NDArray[np.bool_]]:
        """The training region on the input joints: its lower corner and widths (rad or m),
        and which of them are angles (revolute)."""
        box = self.region[self.inputs]
        return box[:, 0], box[:, 1] - box[:, 0], ~self.robot.prismatic[self.inputs]

    def predict(self, q0: ArrayLike) -> Array:
        """Post-processed amplitudes (solver layout) of the model's first candidate for q0,
        without evaluating f (fast path)."""
        problem = self.problem(q0)
        features = problem.q0[self.inputs]
        return problem.project(self.estimator.predict_one(features))

    def plan(
        self,
        q0: ArrayLike,
        budget_ms: float | None = None,
        refine_outside: bool = False,
        prior: ArrayLike | None = None,
    ) -> PlannedTrajectory:
        """An exciting trajectory from q0 (n,), rad, that passed the dense check of the
        planner's limits (see the module docstring).

        budget_ms: time for prediction plus correction steps, the checks included (None:
        prediction only; the f of a single prediction is then computed when first read).
        refine_outside: refine with a 20 ms budget when q0 is outside the training region and
        no budget is given. prior: the information (10, 10) of runs already made (see
        :func:`excite.estimation.prior_information`): the candidates are then scored, and
        corrected, on the combined information; give a budget, as the model was trained for a
        first run. Raises StartConfigurationError for a q0 where the arm cannot rest (e.g.
        hold its payload).
        """
        start = _clock()
        budget = _budget(budget_ms)
        problem = self.problem(q0, check_start=False)  # the rest check: only if all fail
        if prior is not None:
            problem = problem.with_prior(prior)
        q = problem.q0
        inside = self._inside(q)
        if budget is None and refine_outside and not inside:
            budget = 20.0
        deadline = None if budget is None else start + budget * 1e-3
        x_best, f_best, method, check, scales = self._choose(problem, start, budget)
        steps = 0
        if deadline is not None:
            until = deadline - CHECK_RESERVE * self._check_s  # then the check of the result
            x_refined, f_refined, steps = refine(problem, x_best, f_best, until, _clock)
            if steps:
                refined_check = self._check(problem, x_refined, complete=True)
                if refined_check.ok:
                    x_best, f_best, check = x_refined, f_refined, refined_check
                else:
                    steps = 0
            method += f" + {steps} correction steps"
        traj = PlannedTrajectory(
            self.spec,
            q,
            self.feasible.amplitudes(x_best),
            in_training_region=inside,
            refined_steps=steps,
            elapsed_s=_clock() - start,
            method=method,
            check=check,
            joint_scales=scales,
            _objective=problem.objective,
            _problem=problem,
        )
        if f_best is not None and np.isfinite(f_best):
            traj.__dict__["f"] = float(f_best)
        note = _small_motion_note(scales)
        if note is not None:
            warnings.warn(note, SmallMotionWarning, stacklevel=2)
        return traj

    def _choose(
        self, problem: ExcitationProblem, start: float, budget: float | None
    ) -> tuple[Array, float | None, str, SafetyCheck, Array | None]:
        """Predict, post-process, screen, score, check and keep the best candidate that passes
        the dense check: (x, f or None, method, its check, per-joint scale-down factors or None).

        Candidates are screened k at a time (:meth:`ExcitationProblem.screen`: most that fail,
        fail there) and only those passing are scored. With a budget, up to 4k neighbours are
        looked at (a better basin beats more correction steps), nearest first, for at most a
        third of the budget, and the checks stop at half of it. If none of the nearest k passes,
        all 4k are looked at, with or without a budget, and the nearest are scaled down too
        (:meth:`_fallback`): the better of the two by f is kept (a farther design at full
        amplitude, or a near one scaled down, per joint with per-joint amplitudes: either can
        excite more; the farther ones scoring worse than the scaled one are not checked, and at
        most :data:`FARTHER_TRIES` better ones), and a budget never ends worse than none."""
        features = problem.q0[self.inputs]
        chunk = self.n_candidates
        if chunk == 1:
            x = problem.project(self.estimator.predict_one(features))
            check = self._check(problem, x)
            method = f"{self.metadata.kind} prediction"
            if check.ok:
                return x, None, method, check, None
            return self._fallback(problem, x[None, :], method)
        count = chunk * (SCOUT if budget is not None else 1)
        xs = problem.project(self.estimator.candidates(features, count))
        fs = self._scores(problem, xs, 0, start + (budget or 0.0) * 1e-3 / 3)
        found, dropped = self._first_passing(problem, xs, fs, np.argsort(fs[:chunk], kind="stable"))
        if found is None:  # none of the nearest passes: all 4k neighbours, whatever the clock
            if len(xs) == chunk:  # the nearest are projected already: only the next ones
                further = self.estimator.candidates(features, SCOUT * chunk)[chunk:]
                xs = np.vstack([xs, problem.project(further)]) if len(further) else xs
            fs = np.concatenate([fs, self._scores(problem, xs, len(fs))])
            method = f"best of {chunk} neighbours (none passed; {len(fs)} looked at)"
            try:  # the nearest scaled down first: a farther one is checked only if it scores better
                nearest, refused = self._fallback(problem, xs[:chunk], method), None
            except InfeasibleLimitsError as error:  # unless a farther one passes
                nearest, refused = None, error
            bar = np.inf if nearest is None else nearest[1]
            beyond = chunk + np.argsort(fs[chunk:], kind="stable")
            tries = None if nearest is None else FARTHER_TRIES
            found, more = self._first_passing(problem, xs, fs, beyond, bar, tries=tries)
            dropped += more
            if found is None:
                if refused is not None:
                    raise refused
                assert nearest is not None
                return nearest
        elif budget is not None:  # the scouted ones scoring better, until half the budget
            beyond = chunk + np.argsort(fs[chunk:], kind="stable")
            until = start + budget * 1e-3 / 2
            better, more = self._first_passing(problem, xs, fs, beyond, fs[found[0]], until)
            found, dropped = better or found, dropped + more
        if found is None:  # with a budget, none of the scouted ones passed either
            method = f"best of {chunk} neighbours (none passed; {len(fs)} looked at)"
            return self._fallback(problem, xs[:chunk], method)
        i, check = found
        note = f", {dropped} unsafe dropped" if dropped else ""
        return xs[i], float(fs[i]), f"best of {len(fs)} neighbours{note}", check, None

    def _scores(
        self, problem: ExcitationProblem, xs: Array, first: int, until: float | None = None
    ) -> Array:
        """f of candidates xs[first:] (c, n_variables), screened ``n_candidates`` at a time and
        only those passing scored (inf: failed the screen), while the clock is before
        ``until`` (s; None: all; the first group always): (scored,)."""
        chunk = self.n_candidates if until is not None else len(xs)  # no clock: all at once
        fs = np.full(len(xs) - first, np.inf)
        seen = 0
        while first + seen < len(xs) and (seen == 0 or until is None or _clock() <= until):
            group = xs[first + seen : first + seen + chunk]
            part = seen + np.flatnonzero(problem.screen(group, SCREEN_STRIDE) >= 0)
            if part.size:
                fs[part] = problem.objective.values(xs[first + part])
            seen += chunk
        return fs[:seen]

    def _first_passing(
        self,
        problem: ExcitationProblem,
        xs: Array,
        fs: Array,
        order: NDArray[np.intp],
        bar: float = np.inf,
        until: float | None = None,
        tries: int | None = None,
    ) -> tuple[tuple[int, SafetyCheck] | None, int]:
        """The first candidate of ``order`` (indices into xs, fs; fs inf: failed the screen)
        that passes the dense check and, given a finite ``bar``, scores below it, while the
        clock is before ``until`` (s) and fewer than ``tries`` (None: any number) have failed:
        ((index, its check) or None, how many were unsafe)."""
        dropped = 0
        for i in order:
            if (bar < np.inf and fs[i] >= bar) or (until is not None and _clock() > until):
                break
            if tries is not None and dropped >= tries:
                break
            check = self._check(problem, xs[i]) if np.isfinite(fs[i]) else None
            if check is not None and check.ok:
                return (int(i), check), dropped
            dropped += 1
        return None, dropped

    def _check(self, problem: ExcitationProblem, x: Array, complete: bool = False) -> SafetyCheck:
        """problem.check(x), its cost kept (the slowest of the recent ones) for the budget."""
        begin = _clock()
        check = problem.check(x, complete=complete)
        self._check_s = max(_clock() - begin, 0.9 * self._check_s)
        return check

    def _fallback(
        self, problem: ExcitationProblem, xs: Array, method: str
    ) -> tuple[Array, float, str, SafetyCheck, Array]:
        """No candidate passed the check: each candidate xs (c, n_variables) scaled down
        towards q0 as far as the screen keeps :data:`SCREEN_SLACK` at every
        :data:`SCREEN_STRIDE`-th sample (or half of q0's own margin where q0 has less, see
        ``ClearanceLimit.screened_scales``), with per-joint amplitudes each joint's motion then
        raised back in turn as far as the screen allows, the best of them by f scaled further
        by dense checks until it passes; a q0 where the arm cannot rest, or no motion at all
        passing, is an error. Returns (x, f, method, its check, the per-joint
        factors (n,))."""
        n = self.robot.n_joints
        if self.feasible.per_joint:
            scales = problem.screened_scales(
                xs, SCREEN_SLACK, SCREEN_STRIDE, GUESS_STEPS, JOINT_STEPS
            )
            scaled = self.feasible.scale_joints(xs, scales)
        else:
            uniform = problem.screened_scales(xs, SCREEN_SLACK, SCREEN_STRIDE, GUESS_STEPS)
            scales, scaled = np.repeat(uniform[:, None], n, axis=1), uniform[:, None] * xs
        if scales.any():
            fs = problem.objective.values(scaled)
            best = int(np.argmin(fs))
        else:  # q0 itself fails the screen: the dense checks alone, on the first
            best, scales, scaled, fs = 0, np.ones((len(xs), n)), xs, None
        safe, check, factor = problem.make_safe(scaled[best])
        if factor == 0.0:  # a q0 where the arm cannot rest is refused as such
            problem.at(problem.q0)
            raise InfeasibleLimitsError(
                f"no safe trajectory from q0 = {np.round(problem.q0, 4).tolist()}: even the "
                "smallest fraction of the planned motion fails the dense check"
            )
        joint_scales = factor * scales[best]
        f = (
            fs[best]
            if fs is not None and factor == 1.0
            else problem.objective.values(safe[None])[0]
        )
        text = f"{method}, {_scaled_text(joint_scales)}"
        return safe, float(f), text, check, joint_scales


def _scaled_text(joint_scales: Array) -> str:
    """How a plan was scaled down to pass the check, e.g. 'scaled by 0.5 to pass the check' or
    'joints 2, 3 scaled by 0.47, 0.2 to pass the check' (joints numbered from 1)."""
    if np.all(joint_scales == joint_scales[0]):
        return f"scaled by {joint_scales[0]:.3g} to pass the check"
    joints, factors = _joint_factors(joint_scales, 1.0, 3)
    return f"{joints} scaled by {factors} to pass the check"


def _small_motion_note(joint_scales: ArrayLike | None) -> str | None:
    """What to tell the user of a plan scaled down per joint by ``joint_scales`` (n,) below
    SMALL_MOTION of its motion (None if not): e.g. 'the motion of joints 4, 5 was scaled down
    to 0.31, 0.2 of the planned one to pass the check: ...'."""
    if joint_scales is None:
        return None
    scales = np.asarray(joint_scales, dtype=float)
    if scales.min() >= SMALL_MOTION:
        return None
    if np.all(scales == scales[0]):
        which = f"the motion was scaled down to {scales[0]:.2g}"
    else:
        joints, factors = _joint_factors(scales, SMALL_MOTION, 2)
        which = f"the motion of {joints} was scaled down to {factors}"
    return (
        f"{which} of the planned one to pass the check: it may excite the payload little; start "
        "elsewhere (further from the floor and obstacles) or give a time budget (budget_ms, "
        "--budget-ms)"
    )


def _joint_factors(joint_scales: ArrayLike, below: float, digits: int) -> tuple[str, str]:
    """The joints whose scale-down factor is below ``below`` and those factors to ``digits``
    significant digits, as text: e.g. ('joints 2, 3', '0.47, 0.2') (joints numbered from 1)."""
    scales = np.asarray(joint_scales, dtype=float)
    low = np.flatnonzero(scales < below)
    names = ", ".join(str(i + 1) for i in low)
    factors = ", ".join(f"{scales[i]:.{digits}g}" for i in low)
    return f"joint{'s' if len(low) > 1 else ''} {names}", factors


def planner_limits(trained: Limits) -> Limits:
    """The limits a planner enforces by default for a model trained with ``trained``: its motion
    limits (14)-(16), payload settings and environment, with the current safety defaults
    (ddq(0) = 0, torque limits, collision avoidance) switched on, whatever the model was trained
    with."""
    defaults = Limits()
    return replace(
        trained,
        zero_initial_acceleration=defaults.zero_initial_acceleration,
        torque_limits=defaults.torque_limits,
        collisions=defaults.collisions,
    )


def added_safety(trained: Limits, enforced: Limits) -> str | None:
    """A note when a planner enforces safety settings its model was not trained with (e.g. a
    model of the paper's designs, planned with the safety defaults): its plans are then checked
    and scaled down for them, and f falls short of what the model was trained for."""
    added = [
        name
        for name, flag in (
            ("collision avoidance", "collisions"),
            ("torque limits", "torque_limits"),
            ("ddq(0) = 0", "zero_initial_acceleration"),
        )
        if getattr(enforced, flag) and not getattr(trained, flag)
    ]
    if not added:
        return None
    return (
        f"the model was trained without {', '.join(added)} (e.g. --paper), which its plans keep "
        "here: they are checked and scaled down for them, at a cost in f; plan with the model's "
        "own settings (--paper) for the plans it was trained for"
    )
