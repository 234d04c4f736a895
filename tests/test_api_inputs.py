"""Careless input to the Python API, as a sweep found it: a wrong kind of argument is an
InvalidTypeError naming it (it was an AttributeError from deep inside), a robot may be given by
name, states that overflow or do not match are refused, and the logs, limits and helpers take
what they document and refuse what they would misread."""

from __future__ import annotations

import numpy as np
import pytest

import excite
from excite.collision import Box, Environment
from excite.dynamics import full_regressor, inverse_dynamics, payload_regressor
from excite.estimation import NoiseModel, estimate_from_logs, simulate_log, simulate_torques
from excite.estimation.logs import read_log, write_log
from excite.exceptions import (
    InvalidTypeError,
    InvalidValueError,
    LogError,
    ShapeError,
)
from excite.excitation import SolverSettings, build_problem, design
from excite.learning import Planner, train
from excite.learning.evaluation import evaluate_planner
from excite.rigid_body import InertialParameters
from excite.trajectory import Amplitudes, Limits

Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
BOX = InertialParameters.box(2.0, [0.1, 0.08, 0.12], com=[0.01, -0.02, 0.06])


@pytest.fixture(scope="module")
def states(ur5e):
    t = np.arange(50) * 0.04
    q = Q0 + 0.2 * np.sin(np.outer(t, np.ones(6)))
    return q, 0.2 * np.cos(np.outer(t, np.ones(6))), -0.2 * np.sin(np.outer(t, np.ones(6)))


def test_a_robot_may_be_given_by_name(ur5e, states):
    np.testing.assert_array_equal(
        payload_regressor("ur5e", *states), payload_regressor(ur5e, *states)
    )
    np.testing.assert_array_equal(full_regressor("ur5e", *states), full_regressor(ur5e, *states))
    np.testing.assert_array_equal(
        inverse_dynamics("ur5e", *states), inverse_dynamics(ur5e, *states)
    )
    named = build_problem("ur5e", Q0)
    assert named.objective.model.content_hash == ur5e.content_hash


@pytest.mark.parametrize(
    "call, needle",
    [
        (
            lambda m: design(None, Q0),
            "model must be a RobotModel, a built-in robot's name or a URDF",
        ),
        (
            lambda m: design(m, Q0, spec={"n_samples": 50}),
            "spec must be a TrajectorySpec or None, got dict",
        ),
        (lambda m: design(m, Q0, spec={}), "spec must be a TrajectorySpec or None, got dict"),
        (lambda m: design(m, Q0, limits={}), "limits must be a Limits or None, got dict"),
        (lambda m: design(m, Q0, solver={}), "solver must be a SolverSettings or None, got dict"),
        (lambda m: design(m, Q0, initial=[np.zeros(6)]), "each initial start must be a Amplitudes"),
        (lambda m: simulate_torques(m, BOX.to_phi(), Q0, Q0 * 0, Q0 * 0), "payload must be a"),
        (lambda m: simulate_torques(m, BOX, Q0, Q0 * 0, Q0 * 0, noise="paper"), "noise must be a"),
        (lambda m: build_problem(m, Q0, per_joint="yes"), "per_joint must be a bool"),
    ],
    ids=[
        "model",
        "spec",
        "empty-spec",
        "limits",
        "solver",
        "initial",
        "payload",
        "noise",
        "per-joint",
    ],
)
def test_a_wrong_kind_of_argument_is_named(ur5e, call, needle):
    with pytest.raises(InvalidTypeError, match=needle):
        call(ur5e)


def test_solver_settings_take_a_bool_per_joint():
    with pytest.raises(InvalidValueError, match="per_joint must be True or False, got 'yes'"):
        SolverSettings(per_joint="yes")
    assert SolverSettings(per_joint=np.bool_(True)).per_joint is True


def test_states_that_overflow_or_do_not_match_are_refused(ur5e, states):
    q, dq, ddq = states
    with pytest.raises(
        InvalidValueError, match=r"Y_L overflows at these states \(\|dq\| up to 2e\+200"
    ):
        payload_regressor(ur5e, q, dq * 1e201, ddq)
    with pytest.raises(InvalidValueError, match="the torque overflows"):
        inverse_dynamics(ur5e, q, dq * 1e201, ddq)
    with pytest.raises(InvalidValueError, match="overflows"):
        simulate_torques(ur5e, BOX, q, dq * 1e201, ddq, NoiseModel("none"))
    with pytest.raises(ShapeError, match=r"same number of samples: q \(50, 6\), dq \(20, 6\)"):
        inverse_dynamics(ur5e, q, dq[:20], ddq)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"dq_max": "fast"}, "dq_max must be positive (scalar or one per joint), got 'fast'"),
        ({"q_range": "0.5"}, "q_range must be positive (scalar or one per joint), got '0.5'"),
        ({"q_range": []}, "q_range must be positive"),
        ({"ddq_max": True}, "ddq_max must be positive"),
    ],
)
def test_limits_refuse_what_they_would_misread(kwargs, needle):
    with pytest.raises(InvalidValueError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        Limits(**kwargs)


def test_a_log_with_a_column_twice_or_a_multi_line_note_is_refused(tmp_path, states):
    q = states[0]
    t = np.arange(len(q)) * 0.04
    path = write_log(tmp_path / "a.csv", t, q, q)
    lines = path.read_text().splitlines()
    lines[0] = lines[0].replace("q2", "q1")  # two q1 columns: the last one won
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="column\\(s\\) q1 appear more than once"):
        read_log(path)
    with pytest.raises(InvalidValueError, match="must be one line"):
        write_log(tmp_path / "b.csv", t, q, q, info={"robot": "ur5e\nt,q1"})
    assert not (tmp_path / "b.csv").exists()
    with pytest.raises(InvalidValueError, match="n_joints must be a positive integer, got '6'"):
        read_log(write_log(tmp_path / "c.csv", t, q, q), n_joints="6")


def test_numpy_numbers_are_numbers(ur5e, tmp_path):
    planner = Planner.load()
    plan = planner.plan(Q0, budget_ms=np.int64(5))
    assert np.isfinite(plan.f)
    log = simulate_log(ur5e, plan, BOX, tmp_path / "run.csv", np.int64(50), rng=0)
    result = estimate_from_logs(ur5e, log, q_tolerance=np.float32(0.01))
    assert abs(result.estimate.phi[-1] - 2.0) < 0.05


def test_evaluate_planner_checks_its_shapes():
    planner = Planner.load()
    with pytest.raises(
        ShapeError, match=r"f_optimal must have one value per q0 \(2,\), got \(1,\)"
    ):
        evaluate_planner(planner, [Q0, Q0], [1.0])
    with pytest.raises(ShapeError, match=r"q0 must have shape \(T, 6\) or \(6,\), got \(3,\)"):
        evaluate_planner(planner, Q0[:3], [1.0])
    one = evaluate_planner(planner, Q0, [planner.plan(Q0).f])  # one q0, as plan takes it
    assert one.ratio.shape == (1,) and one.ratio[0] == pytest.approx(1.0)


def test_train_names_an_unknown_parameter_before_reading_anything(tmp_path):
    with pytest.raises(InvalidValueError, match=r"unknown 'knn' model params \['bogus'\]; use \["):
        train(tmp_path / "never.sqlite", "knn", params={"bogus": 1})


def test_an_environment_takes_one_box_as_a_box():
    box = Box(size=[0.2, 0.2, 0.2], position=[0.5, 0.0, 0.1])
    assert Environment(boxes=box).boxes == Environment(boxes=[box]).boxes


def test_amplitudes_are_the_start_type_design_takes(ur5e):
    start = Amplitudes([0.05, 0.0, 0.0], [-0.05, 0.0, 0.0])
    result = design(ur5e, Q0, initial=[start], presolve=False)
    assert result.n_starts == 1 and excite.PoorExcitationWarning is not None


def test_complex_input_is_refused_not_cut_to_its_real_part(ur5e):
    """numpy dropped the imaginary part of a complex q0 with a ComplexWarning only."""
    with pytest.raises(InvalidValueError, match="q0 must be real, got complex values"):
        design(ur5e, Q0 + 0.1j, starts=1)
    with pytest.raises(InvalidValueError, match="must be real"):
        payload_regressor(ur5e, Q0 + 0j, Q0, Q0)


@pytest.mark.parametrize(
    "y, rtol, needle",
    [
        (np.full((12, 10), np.nan), 1e-8, "y contains NaN or inf"),
        (np.ones(10), 1e-8, r"y must have shape \(N, N\), got \(10,\)"),
        ("Y", 1e-8, "y must be numeric"),
        (np.ones((12, 10)), np.nan, r"rtol must be a number in \[0, 1\), got nan"),
        (np.ones((12, 10)), 1.0, r"rtol must be a number in \[0, 1\)"),
    ],
)
def test_base_parameters_refuses_what_its_svd_would_choke_on(y, rtol, needle):
    """NaN was numpy's 'SVD did not converge', rtol = nan a silent rank 0."""
    from excite.dynamics import base_parameters

    with (
        pytest.raises(InvalidValueError, match=needle)
        if "shape" not in needle
        else pytest.raises(ShapeError, match=needle)
    ):
        base_parameters(y, rtol)
