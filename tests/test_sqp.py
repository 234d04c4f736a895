"""The SLSQP driver (excite.excitation.sqp) against scipy.optimize.minimize, and Problem 1's
split functions (evaluate at every point, gradients at accepted ones) against the plain ones."""

from __future__ import annotations

import numpy as np
import pytest

from excite.excitation import build_problem, sqp
from excite.excitation.objective import ExcitationObjective
from excite.trajectory import Limits

Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
SETTINGS = [
    pytest.param(False, Limits.paper(), "paper", id="shared-paper"),
    pytest.param(True, Limits(collisions=False), "paper", id="per_joint-torques"),
    pytest.param(False, Limits(), "friction", id="shared-safety-friction"),
]


@pytest.mark.parametrize("per_joint, limits, criterion", SETTINGS)
def test_driver_gives_minimize_s_iterates_to_the_bit(ur5e, per_joint, limits, criterion):
    problem = build_problem(ur5e, Q0, limits=limits, per_joint=per_joint, criterion=criterion)
    rng = np.random.default_rng(3)
    for _ in range(2):
        x0 = problem.finalise(problem.random_start(rng).vector).vector
        scale = max(abs(problem.objective.value(x0)), 1.0)
        seen_ours, seen_theirs = [], []
        meq = problem.n_equalities
        reference = problem.sqp(scale)  # through scipy.optimize.minimize, each asked for apart
        theirs = sqp._with_minimize(
            reference.evaluate, reference.gradient, x0, meq, 200, 1e-7, seen_theirs.append
        )
        functions = problem.sqp(scale)
        ours = sqp.slsqp(
            functions.evaluate, functions.gradient, x0, meq, 200, 1e-7, seen_ours.append
        )
        np.testing.assert_array_equal(ours.x, theirs.x)
        assert ours.f == theirs.f and ours.iterations == theirs.iterations > 2
        assert ours.status == theirs.status
        np.testing.assert_array_equal(np.array(seen_ours), np.array(seen_theirs))


def test_driver_on_older_scipy_runs_minimize_with_the_same_result(ur5e, monkeypatch):
    problem = build_problem(ur5e, Q0, limits=Limits(collisions=False))
    x0 = problem.finalise(problem.random_start(np.random.default_rng(4)).vector).vector
    functions = problem.sqp(10.0)
    args = (functions.evaluate, functions.gradient, x0, problem.n_equalities, 200, 1e-7)
    direct = sqp.slsqp(*args)
    monkeypatch.setattr(sqp, "_iteration", None)
    calls = {"evaluate": 0, "gradient": 0}

    def counted(name, fn):
        def run(x):
            calls[name] += 1
            return fn(x)

        return run

    fallback = sqp.slsqp(
        counted("evaluate", functions.evaluate), counted("gradient", functions.gradient), *args[2:]
    )
    np.testing.assert_array_equal(fallback.x, direct.x)
    assert (fallback.f, fallback.iterations, fallback.status) == (
        direct.f,
        direct.iterations,
        direct.status,
    )
    # one evaluation per point and gradients at fewer of them (minimize asks for f and each
    # constraint apart)
    assert 0 < calls["gradient"] < calls["evaluate"]


@pytest.mark.parametrize("per_joint, limits, criterion", SETTINGS)
def test_split_functions_are_the_plain_ones(ur5e, per_joint, limits, criterion):
    problem = build_problem(ur5e, Q0, limits=limits, per_joint=per_joint, criterion=criterion)
    functions = problem.sqp(7.0)
    rng = np.random.default_rng(5)
    points = [problem.random_start(rng).vector for _ in range(2)]
    points.append(rng.normal(0.0, 0.2, problem.n_variables))  # infeasible
    for x in points:
        f, c = functions.evaluate(x)
        g, jacobian = functions.gradient(x)
        f_plain, g_plain = problem.fun(x)
        assert f == f_plain / 7.0
        np.testing.assert_allclose(g, g_plain / 7.0, rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(c, problem.constraints(x))
        np.testing.assert_allclose(jacobian, problem.constraint_jacobian(x), rtol=1e-12, atol=1e-14)
    other = points[0] * 0.5  # a gradient at a point not evaluated last: evaluated first
    np.testing.assert_allclose(
        functions.gradient(other)[0], problem.fun(other)[1] / 7.0, rtol=1e-12
    )


@pytest.mark.parametrize("criterion", ["paper", "cond", "logdet", "noise", "friction"])
def test_value_then_gradient_is_value_and_grad(ur5e, criterion):
    objective = ExcitationObjective(ur5e, Q0, criterion=criterion)
    x = np.array([0.3, -0.15, 0.02, 0.1, -0.05, -0.05])
    f, gradient = objective.value_then_gradient(x)
    f_both, g_both = objective.value_and_grad(x)
    assert f == f_both == pytest.approx(objective.value(x), rel=1e-12)
    np.testing.assert_allclose(gradient(), g_both, rtol=1e-12, atol=1e-14)
    rank_one = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]) * 0  # no motion: Y_L rank deficient
    f0, zero = objective.value_then_gradient(rank_one)
    assert f0 == np.inf and not zero().any()
