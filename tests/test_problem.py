"""Problem 1 as an instance (``excite.excitation.build_problem`` / ``ExcitationProblem``) and the
planner's time-budgeted correction (``excite.excitation.refine``).

The instance's SLSQP rows must say what the constraints (14)-(18) say (``constraint_violation``
and ``FeasibleSet.inequalities`` / ``equalities``), with jacobians that match finite differences;
what it hands back (``finalise``, ``random_start``) must be feasible, and ``at(q0)`` must be the
problem a fresh ``build_problem`` poses. The path constraints (``excite.excitation.path``): the
torque row is the soft minimum of margins computed independently (numpy inverse dynamics), a
position-only constraint plugs in as a ``StateConstraint``, both with exact gradients; the dense
check and the scale-down fallback."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from excite.dynamics import forward_kinematics, inverse_dynamics, tip_jacobian
from excite.exceptions import StartConfigurationError
from excite.excitation import ExcitationProblem, build_problem, refine
from excite.excitation.path import RHO, PathSet, StateConstraint, soft_min
from excite.excitation.problem import RADIUS_EPS, path_constraints
from excite.trajectory import (
    Amplitudes,
    Limits,
    TrajectorySpec,
    constraint_violation,
    peak_torque_ratio,
    torque_payloads,
)

Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
# shared / per-joint amplitudes; the paper's constraints, or the defaults: ddq(0) = 0 (an extra
# equality per group) and the torque limits (a path row); a velocity bound
LAYOUTS = [
    pytest.param(False, Limits.paper(), id="shared-paper"),
    pytest.param(True, replace(Limits.paper(), dq_max=1.5), id="per_joint-paper"),
    pytest.param(False, Limits(), id="shared"),
    pytest.param(True, Limits(dq_max=2.0, collisions=False), id="per_joint"),
]


def row_blocks(problem: ExcitationProblem) -> list[dict]:
    """problem.constraints as blocks {fun, jac}: the equalities, (14)-(16), then one per path
    constraint."""
    meq = problem.n_equalities
    n_ineq = problem.feasible.inequalities(problem.bounds)[0].shape[0]
    ends = [0, meq, meq + n_ineq, *(meq + n_ineq + 1 + np.arange(len(problem.path)))]
    return [
        {
            "fun": lambda x, lo=lo, hi=hi: problem.constraints(x)[lo:hi],
            "jac": lambda x, lo=lo, hi=hi: problem.constraint_jacobian(x)[lo:hi],
        }
        for lo, hi in itertools.pairwise(ends)
    ]


def rows_of(problem: ExcitationProblem) -> tuple[dict, dict]:
    eq, ineq, *path = row_blocks(problem)
    limits = problem.feasible.limits
    assert len(path) == len(problem.path) == limits.torque_limits + limits.collisions
    return eq, ineq


def central_jacobian(fun, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((fun(x + e) - fun(x - e)) / (2 * h))
    return np.array(cols).T


def points(problem: ExcitationProblem, seed: int) -> list[np.ndarray]:
    """Infeasible raw points, a feasible one and one with a harmonic switched off."""
    rng = np.random.default_rng(seed)
    raw = [rng.normal(0.0, 0.3, problem.n_variables) for _ in range(3)]
    feasible = problem.random_start(rng).vector
    off = feasible.copy()
    off[0] = off[problem.feasible.pairs] = 0.0  # A_1 = B_1 = 0: the smoothed radius stays smooth
    return [*raw, feasible, off]


@pytest.fixture(scope="module")
def problems(ur5e) -> dict[str, ExcitationProblem]:
    return {
        p.id: build_problem(ur5e, Q0, limits=p.values[1], per_joint=p.values[0]) for p in LAYOUTS
    }


@pytest.mark.parametrize("per_joint, limits", LAYOUTS)
def test_slsqp_rows_are_the_feasible_set_rows(problems, per_joint, limits, request):
    problem = problems[request.node.callspec.id]
    feasible = problem.feasible
    eq, ineq = rows_of(problem)
    rows, rhs, names = feasible.inequalities(problem.bounds)
    groups = 6 if per_joint else 1
    n_rows = 3 * groups  # (14)-(16) per group: the UR5e's own velocity limit bounds (15)
    assert rows.shape == (n_rows, feasible.pairs) and len(names) == n_rows
    equalities = feasible.equalities()
    assert equalities.shape == (
        (3 if limits.zero_initial_acceleration else 2) * groups,
        feasible.n_variables,
    )
    for x in points(problem, 1):
        np.testing.assert_allclose(eq["fun"](x), equalities @ x, rtol=1e-14, atol=1e-14)
        np.testing.assert_array_equal(eq["jac"](x), equalities)
        # the smoothed radius rho = sqrt(r^2 + eps^2): within eps of the true one
        g = ineq["fun"](x)
        exact = rhs - rows @ feasible.radii(x)
        gap = exact - g  # rho >= r, so g <= exact (to rounding)
        assert np.all(gap >= -1e-14) and np.all(gap <= rows.sum(axis=1) * RADIUS_EPS + 1e-14)


@pytest.mark.parametrize("per_joint, limits", LAYOUTS)
def test_slsqp_rows_agree_with_constraint_violation(problems, per_joint, limits, request):
    problem = problems[request.node.callspec.id]
    eq, ineq = rows_of(problem)
    for x in points(problem, 2):
        amp = problem.feasible.amplitudes(x)
        violation = constraint_violation(amp, TrajectorySpec(), problem.bounds)
        rows_say = max(-float(np.min(ineq["fun"](x))), float(np.max(np.abs(eq["fun"](x)))))
        assert rows_say == pytest.approx(violation, rel=1e-9, abs=1e-8)
        assert problem.violation(amp) == violation


@pytest.mark.parametrize("per_joint, limits", LAYOUTS)
def test_slsqp_jacobians_match_finite_differences(problems, per_joint, limits, request):
    problem = problems[request.node.callspec.id]
    eq, ineq = rows_of(problem)
    path = row_blocks(problem)[2:]
    for x in points(problem, 3):
        for rows in (eq, ineq, *path):
            np.testing.assert_allclose(
                rows["jac"](x), central_jacobian(rows["fun"], x), rtol=1e-6, atol=1e-7
            )
        f, grad = problem.fun(x)
        if f < 1e12:  # a full-rank Y_L: the objective's exact gradient (test_objective checks it)
            assert f == pytest.approx(problem.objective.value(x), rel=1e-12)
            assert grad.shape == x.shape


def test_rank_deficient_point_gives_big_and_zero_gradient(problems):
    problem = problems["shared"]
    f, grad = problem.fun(np.zeros(problem.n_variables))  # no motion: Y_L has rank < 10
    assert f == 1e12
    np.testing.assert_array_equal(grad, 0.0)


def test_no_velocity_row_without_a_velocity_bound(ur5e):
    problem = build_problem(ur5e, Q0, limits=Limits(use_robot_limits=False))
    _, rhs, names = problem.feasible.inequalities(problem.bounds)
    assert names == ["range (14)", "acceleration (16)"]
    np.testing.assert_allclose(rhs, [np.pi / 4, 4.0])


@pytest.mark.parametrize("per_joint, limits", LAYOUTS)
def test_finalise_is_feasible_and_canonical(problems, per_joint, limits, request):
    problem = problems[request.node.callspec.id]
    rng = np.random.default_rng(4)
    for scale in (1e-3, 0.3, 10.0):
        for _ in range(4):
            x = rng.normal(0.0, scale, problem.n_variables)
            done = problem.finalise(x)
            assert isinstance(done, Amplitudes) and done.per_joint == per_joint
            assert problem.violation(done) <= 1e-12
            first = done.A.flat[0]
            assert first >= 0
            # the mirror image (A -> -A) finalises to the same canonical point
            mirrored = problem.feasible.amplitudes(x).mirrored().vector
            np.testing.assert_allclose(problem.finalise(mirrored).vector, done.vector, atol=1e-15)
            # an orthogonal projection, then a scale-down only: never longer than x
            assert np.linalg.norm(done.vector) <= np.linalg.norm(x) * (1 + 1e-12)
    # a feasible point comes back unchanged (up to the mirror branch)
    start = problem.random_start(rng)
    np.testing.assert_allclose(
        problem.finalise(start.vector).vector, start.canonical().vector, atol=1e-14
    )


@pytest.mark.parametrize("per_joint, limits", LAYOUTS)
def test_random_start_is_feasible_and_deterministic_per_seed(problems, per_joint, limits, request):
    problem = problems[request.node.callspec.id]
    a = [problem.random_start(np.random.default_rng(7)) for _ in range(2)]
    np.testing.assert_array_equal(a[0].vector, a[1].vector)
    other = problem.random_start(np.random.default_rng(8))
    assert not np.array_equal(other.vector, a[0].vector)
    generator = np.random.default_rng(9)  # a generator is consumed: successive starts differ
    first, second = problem.random_start(generator), problem.random_start(generator)
    assert not np.array_equal(first.vector, second.vector)
    for start in (a[0], other, first, second):
        assert start.per_joint == per_joint
        assert problem.violation(start) <= 1e-12
        assert np.isfinite(problem.objective.value(start.vector))  # excites: full-rank Y_L
        # scaled onto the boundary of (14)-(16) (Remark 2), or down to within random_start's
        # 0.02 of a path constraint's
        path = problem.path.soft_values(start.vector, problem.q0) if len(problem.path) else [1.0]
        assert len(problem.active(start.vector)) >= 1 or min(path) <= 0.02


def test_at_equals_a_freshly_built_problem(ur5e):
    limits = Limits(dq_max=1.5, collisions=False)  # q1 folds the wrist onto the upper arm
    base = build_problem(ur5e, Q0, limits=limits, per_joint=True, criterion="logdet")
    q1 = np.array([-0.3, 0.2, 2.9, 0.1, -0.5, 1.0])  # joint 3 near its limit: a tighter range
    moved, fresh = (
        base.at(q1),
        build_problem(ur5e, q1, limits=limits, per_joint=True, criterion="logdet"),
    )
    np.testing.assert_array_equal(moved.q0, q1)
    np.testing.assert_array_equal(moved.bounds.stacked(), fresh.bounds.stacked())
    assert moved.bounds.q_range[2] == pytest.approx(np.pi - 2.9)
    assert moved.n_variables == fresh.n_variables == 36
    np.testing.assert_array_equal(base.q0, Q0)  # the original is left alone
    rng = np.random.default_rng(5)
    x = fresh.random_start(rng).vector
    assert moved.objective.value(x) == fresh.objective.value(x)
    np.testing.assert_array_equal(moved.fun(x)[1], fresh.fun(x)[1])
    np.testing.assert_array_equal(moved.constraints(x), fresh.constraints(x))
    np.testing.assert_array_equal(moved.project(x * 3), fresh.project(x * 3))
    assert moved.active(x) == fresh.active(x)


def test_build_problem_refuses_an_unusable_q0(ur5e):
    from excite.exceptions import StartConfigurationError

    with pytest.raises(StartConfigurationError, match="joint3"):
        build_problem(ur5e, [0.0, 0.0, 4.0, 0.0, 0.0, 0.0])
    with pytest.raises(StartConfigurationError, match="joint3"):
        build_problem(ur5e, Q0).at([0.0, 0.0, 4.0, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------ refine


class FakeClock:
    """A clock that advances ``step`` s per reading."""

    def __init__(self, step: float) -> None:
        self.now, self.step, self.reads = 0.0, step, 0

    def __call__(self) -> float:
        self.reads += 1
        self.now += self.step
        return self.now


@pytest.fixture(scope="module")
def start(problems) -> tuple[ExcitationProblem, np.ndarray, float]:
    problem = problems["shared"]
    x = problem.random_start(np.random.default_rng(3)).vector
    return problem, x, problem.objective.value(x)


@pytest.mark.slow
def test_refine_improves_and_stays_feasible(start):
    problem, x, f0 = start
    clock = FakeClock(1e-6)  # 1 us per reading: 1000 s is a budget that never runs out
    best, f, steps = refine(problem, x, f0, deadline=1000.0, clock=clock)
    assert steps >= 1 and f < f0 * (1 - 1e-3)
    assert f == pytest.approx(problem.objective.value(best), rel=1e-12)
    assert problem.violation(problem.feasible.amplitudes(best)) <= 1e-12
    # f0 not given: refine computes it, same outcome
    again, f_again, steps_again = refine(problem, x, None, deadline=1000.0, clock=FakeClock(1e-6))
    np.testing.assert_array_equal(again, best)
    assert (f_again, steps_again) == (f, steps)


def test_refine_improves_a_negative_criterion(problems):
    """A -log det criterion is negative: refine minimises it all the same (it had divided f by
    f0, which turned the minimisation into a maximisation and left every plan unrefined)."""
    from excite.excitation.solver import SolverSettings, _solve_from

    problem = problems["shared"].with_criterion("logdet")
    start = problem.random_start(np.random.default_rng(3))
    x, f0 = start.vector, problem.objective.value(start.vector)
    assert f0 < 0
    best, f, steps = refine(problem, x, f0, deadline=1000.0, clock=FakeClock(1e-6))
    # without a deadline: as far down as the design solver from the same start (-74.7 here; the
    # sign error had ended at -69.2)
    assert steps >= 1 and f < _solve_from(problem, start, SolverSettings())[0] + 0.1
    assert f == pytest.approx(problem.objective.value(best), rel=1e-12)
    assert problem.violation(problem.feasible.amplitudes(best)) <= 1e-12


@pytest.mark.parametrize("budget", [1e-4, 1e-3, 3e-3])
def test_refine_is_never_worse_and_keeps_its_deadline(start, budget):
    problem, x, f0 = start
    clock = FakeClock(1e-5)
    best, f, _ = refine(problem, x, f0, deadline=budget, clock=clock)
    assert f <= f0
    assert problem.violation(problem.feasible.amplitudes(best)) <= 1e-12
    # readings are 10 us apart: at most one evaluation (two readings) past the deadline
    assert clock.now <= budget + 3e-5


def test_refine_with_a_passed_deadline_returns_x_unchanged(start):
    problem, x, f0 = start
    clock = FakeClock(1e-6)
    clock.now = 5.0
    best, f, steps = refine(problem, x, f0, deadline=1.0, clock=clock)
    assert best is x and f == f0 and steps == 0
    best, f, steps = refine(problem, x, None, deadline=1.0, clock=clock)
    assert best is x and f == f0 and steps == 0


def test_refine_of_a_rank_deficient_start_returns_it(start):
    problem, _, _ = start
    x = np.zeros(problem.n_variables)
    best, f, steps = refine(problem, x, None, deadline=1000.0, clock=FakeClock(1e-6))
    assert best is x and not np.isfinite(f) and steps == 0


# ------------------------------------------------------------------------------ path constraints


def reference_margins(model, states, limits) -> np.ndarray:
    """1 -+ tau / tau_max for the payloads of ``torque_payloads`` by numpy inverse dynamics."""
    out = []
    for phi in torque_payloads(limits.payload_mass(model), limits.payload_radius):
        loaded = model.link_phi.copy()
        loaded[-1] += phi
        ratio = inverse_dynamics(model, *states, link_phi=loaded) / model.tau_max
        out += [1.0 - ratio, 1.0 + ratio]
    return np.concatenate(out, axis=1)


@pytest.mark.parametrize("per_joint", [False, True])
def test_torque_row_is_the_soft_minimum_of_independent_margins(ur5e, per_joint):
    limits = Limits(max_payload=8.0, collisions=False)  # the torque row alone
    problem = build_problem(ur5e, Q0, limits=limits, per_joint=per_joint)
    row = row_blocks(problem)[2]
    for x in points(problem, 6):
        states = problem.trajectory(problem.feasible.amplitudes(x)).samples()
        g = reference_margins(ur5e, states, limits)
        ks = row["fun"](x)
        assert ks.shape == (1,)
        assert ks[0] == pytest.approx(soft_min(g)[0], rel=1e-10, abs=1e-10)
        # conservative: never above the smallest margin, at most log(count) / RHO below it
        assert g.min() - np.log(g.size) / RHO <= ks[0] <= g.min()
        np.testing.assert_allclose(
            row["jac"](x), central_jacobian(row["fun"], x), rtol=1e-6, atol=1e-7
        )


def test_a_position_constraint_plugs_in_with_its_gradient(ur5e):
    """A clearance-like constraint: the flange at most 0.1 m below where it starts (z = 0.27 m),
    from distances (T, 1) and their gradients (T, 1, n) w.r.t. q."""

    def height(q, gradient):
        rot, pos = forward_kinematics(ur5e, q)
        if not gradient:
            return pos[:, -1, 2:3], None
        jac, _ = tip_jacobian(ur5e, q)
        world = rot[:, -1] @ jac[:, 3:]  # (T, 3, n): the flange's linear velocity in the base
        return pos[:, -1, 2:3], world[:, 2:3, :]

    floor = StateConstraint("floor", height, margin=0.17, scale=0.1)
    feasible = build_problem(ur5e, Q0, limits=Limits.paper()).feasible
    path = PathSet([floor], feasible.spec, ur5e.n_joints, False)
    problem = build_problem(ur5e, Q0, limits=Limits.paper(), path=path)
    assert path.names == ("floor",)
    row = row_blocks(problem)[2]
    for x in points(problem, 7):
        q = problem.trajectory(problem.feasible.amplitudes(x)).samples()[0]
        expected = (forward_kinematics(ur5e, q)[1][:, -1, 2] - 0.17) / 0.1
        assert row["fun"](x)[0] == pytest.approx(soft_min(expected)[0], rel=1e-12)
        np.testing.assert_allclose(
            row["jac"](x), central_jacobian(row["fun"], x), rtol=1e-6, atol=1e-7
        )
    x = problem.random_start(np.random.default_rng(0)).vector
    check = problem.check(x)
    dense_q = problem.trajectory(problem.feasible.amplitudes(x)).at(path.check_grid.t)[0]
    low = (forward_kinematics(ur5e, dense_q)[1][:, -1, 2].min() - 0.17) / 0.1
    assert check.minima == {"floor": pytest.approx(low, rel=1e-12)}
    assert check.torque_ratio is None and check.ok == (low >= 0)


@pytest.mark.slow
@pytest.mark.parametrize("mass", [5.0, 9.0])
def test_dense_check_of_the_torques_against_numpy_inverse_dynamics(ur5e, mass):
    """The check's torque ratio: exact on the 20x grid with exact=True, and the fast bound
    from the samples' spectrum never below it and within 0.5 % of it."""
    limits = Limits(max_payload=mass, collisions=False)  # random motions: only torques here
    problem = build_problem(ur5e, Q0, limits=limits)
    rng = np.random.default_rng(11)
    for _ in range(6):
        x = problem.random_start(rng).vector * rng.uniform(0.5, 1.5)
        reference = peak_torque_ratio(
            ur5e, problem.trajectory(problem.feasible.amplitudes(x)), limits
        )
        exact, fast = problem.check(x, exact=True), problem.check(x)
        assert exact.torque_ratio == pytest.approx(reference, rel=1e-12)
        assert reference <= fast.torque_ratio <= reference + 5e-3
        assert fast.ok == (fast.torque_ratio <= 1 and fast.motion.max() <= 1 + 1e-9)
        assert exact.ddq0 <= 1e-12  # the default limits: ddq(0) = 0


def test_the_motion_part_of_the_check_is_bounded_by_the_radii_and_exact_on_request(ur5e):
    """The fast check bounds each joint's peak |q - q0|, |dq|, |ddq| by the left-hand sides of
    (14)-(16) (never below the dense grid's peaks) and evaluates the grid where that bound is
    over a limit: the verdicts of both checks agree; ddq(0) is exact either way."""
    problem = build_problem(ur5e, Q0, per_joint=True, limits=Limits(collisions=False))
    rng = np.random.default_rng(12)
    for factor in (0.5, 1.0, 1.02, 1.5):
        x = problem.random_start(rng).vector * factor
        fast, exact = problem.check(x), problem.check(x, exact=True)
        peaks = problem.path.check_grid.peaks(x)[0] / problem.bounds.stacked()
        assert np.all(fast.motion >= exact.motion - 1e-15)
        np.testing.assert_allclose(exact.motion, peaks.max(axis=1), rtol=1e-14)
        assert fast.ddq0 == pytest.approx(exact.ddq0, abs=1e-12)
        if not fast.motion.max() <= 1 + 1e-9:  # the grid decides
            np.testing.assert_array_equal(fast.motion, exact.motion)
        assert fast.ok == exact.ok or fast.torque_ratio > 1 - 5e-3


def test_make_safe_scales_a_failing_design_down_until_it_passes(ur5e):
    limits = Limits(max_payload=9.0)
    problem = build_problem(ur5e, Q0, limits=limits)
    x = problem.random_start(np.random.default_rng(2)).vector * 3.0  # far beyond every limit
    assert not problem.check(x).ok
    safe, check, scale = problem.make_safe(x)
    assert 0 < scale < 1 and check.ok
    np.testing.assert_allclose(safe, scale * x)
    assert problem.violation(problem.feasible.amplitudes(safe)) <= 1e-12  # equalities kept
    ratio = peak_torque_ratio(ur5e, problem.trajectory(problem.feasible.amplitudes(safe)), limits)
    assert 0.99 <= ratio <= 1.0 or check.motion.max() == pytest.approx(1.0, abs=1e-3)
    same, again, one = problem.make_safe(safe)  # a passing design comes back as it is
    assert one == 1.0 and again.ok and same is not None


def test_a_start_where_the_arm_cannot_hold_the_payload_is_refused(ur5e, puma560):
    q0 = np.array([0.0, -0.3, 0.3, 0.0, 0.0, 0.0])  # the arm stretched out sideways
    with pytest.raises(StartConfigurationError, match="cannot hold the 30 kg payload") as err:
        build_problem(ur5e, q0, limits=Limits(max_payload=30.0))
    assert err.value.joint == "joint2" and err.value.index == 1
    assert "N m, more than its limit of 150 N m" in str(err.value)
    build_problem(ur5e, q0, limits=Limits(max_payload=30.0, torque_limits=False))  # not checked
    # a robot without effort limits: no torque row at all (only the clearance)
    assert path_constraints(puma560, TrajectorySpec(), Limits(), False).names == ("clearance",)


def test_refine_keeps_the_torque_limits(ur5e):
    limits = Limits(max_payload=9.0)
    problem = build_problem(ur5e, Q0, limits=limits)
    x = problem.random_start(np.random.default_rng(3)).vector
    assert problem.path_satisfied(x, 0.0)
    best, f, steps = refine(problem, x, None, deadline=1000.0, clock=FakeClock(1e-6))
    assert steps >= 1 and f < problem.objective.value(x)
    assert problem.path_satisfied(best, 0.0)


def prismatic_arm(ur5e):
    """The UR5e with joint 3 prismatic along a tilted axis: the kernels' prismatic paths."""
    from excite.robot import RobotModel

    kwargs = {f: getattr(ur5e, f) for f in ur5e.__dataclass_fields__}
    prismatic = np.zeros(6, dtype=bool)
    prismatic[2] = True
    axes = np.array(ur5e.axes)
    axes[2] = [0.3, 0.0, 1.0]
    return RobotModel(**{**kwargs, "name": "ur5e-p", "prismatic": prismatic, "axes": axes})


@pytest.mark.parametrize("arm", ["ur5e", "puma560", "prismatic"])
def test_torque_kernels_against_pinocchio_and_finite_differences(arm, ur5e, puma560, to_pinocchio):
    """The compiled RNEA for all payload variants equals pinocchio's rnea, and its reverse-mode
    derivative (the torque row's gradient) equals central differences of it."""
    pin = pytest.importorskip("pinocchio")
    from excite.excitation import _kernels
    from excite.excitation.torque import TorqueLimit
    from excite.testing import pinocchio_inertia

    model = {"ur5e": ur5e, "puma560": puma560}.get(arm) or prismatic_arm(ur5e)
    limit = TorqueLimit(model, 4.0, 0.15)
    rng = np.random.default_rng(21)
    q, dq, ddq = (rng.normal(0.0, s, (9, 6)) for s in (1.5, 1.0, 2.0))
    tau = limit.torques(q, dq, ddq)  # (C, T, n)
    assert tau.shape == (3, 9, 6)
    for c, phi in enumerate(limit.payloads):
        pm = to_pinocchio(model)
        pm.inertias[6] = pinocchio_inertia(model.link_phi[-1] + phi)
        data = pm.createData()
        expected = np.array([pin.rnea(pm, data, q[j], dq[j], ddq[j]) for j in range(9)])
        np.testing.assert_allclose(tau[c], expected, rtol=1e-11, atol=1e-10)
    weight = rng.normal(size=(3, 6, 9))
    flat = [np.ascontiguousarray(s.T) for s in (q, dq, ddq)]
    _, state = _kernels.arm_torques_state_kernel(*limit._args, limit.payloads, *flat)
    bars = _kernels.arm_torques_reverse_kernel(
        *limit._args[5:], limit.payloads, *flat[1:], state, weight
    )

    def loss(states):
        return float(np.sum(weight * limit.torques(*states).transpose(0, 2, 1)))

    h = 1e-6
    for which, bar in enumerate(bars):  # q, dq, ddq
        fd = np.zeros((6, 9))
        for i in range(6):
            for j in range(9):
                plus, minus = [list(map(np.copy, (q, dq, ddq))) for _ in range(2)]
                plus[which][j, i] += h
                minus[which][j, i] -= h
                fd[i, j] = (loss(plus) - loss(minus)) / (2 * h)
        np.testing.assert_allclose(bar, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_within_path_ends_its_search_when_told_on_a_passing_scale(ur5e, monkeypatch):
    """refine() scales each SQP iterate into the path constraints and stops that search at its
    deadline (the callback is not a timed evaluation): with ``stop``, the regula falsi ends
    after the evaluations it had made, on a scale that passes and is no larger than the full
    search's."""
    problem = build_problem(ur5e, [0.0, -1.2, 1.0, -0.5, 0.3, 0.0])  # the safety defaults
    x = 4.0 * problem.random_start(np.random.default_rng(4)).vector  # far outside the path
    calls = [0]
    soft_values = PathSet.soft_values

    def counted(self, *args):
        calls[0] += 1
        return soft_values(self, *args)

    monkeypatch.setattr(PathSet, "soft_values", counted)
    full = problem.within_path(x)
    full_calls, calls[0] = calls[0], 0
    assert full_calls > 4
    assert np.all(problem.within_path(x, stop=lambda: True) == 0.0)  # only s = 1 and s = 0 seen
    assert calls[0] == 2
    calls[0] = 0
    part = problem.within_path(x, stop=lambda: calls[0] >= 4)
    assert calls[0] == 4
    scale = np.linalg.norm(part) / np.linalg.norm(x)
    assert 0.0 < scale <= np.linalg.norm(full) / np.linalg.norm(x) + 1e-12
    assert np.all(soft_values(problem.path, part, problem.q0) >= 0.0)
