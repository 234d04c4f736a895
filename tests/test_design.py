"""Problem 1: the multi-start design of exciting trajectories."""

from __future__ import annotations

import importlib
import json
import warnings
from functools import cache

import numpy as np
import pytest

import excite
from conftest import assert_feasible, collision_free_draw
from excite._json import dumps
from excite.exceptions import (
    InfeasibleLimitsError,
    InvalidValueError,
    ShapeError,
    StartConfigurationError,
)
from excite.excitation import (
    DesignResult,
    ExcitationObjective,
    SolverSettings,
    build_problem,
    design,
)
from excite.robot import load_robot
from excite.trajectory import (
    Amplitudes,
    FourierTrajectory,
    Limits,
    TrajectorySpec,
    peak_torque_ratio,
)

SPEC = TrajectorySpec()
K = SPEC.n_harmonics
SEEDS = (0, 1, 2)


@cache
def ur5e():
    return load_robot("ur5e")


@cache
def q0_of(seed: int) -> np.ndarray:
    """A start in the paper's box where the arm is clear of the floor and itself."""
    rng = np.random.default_rng(1000 + seed)
    return collision_free_draw(ur5e(), lambda: rng.uniform(-np.pi / 4, np.pi / 4, 6))


@cache
def shared_result(seed: int) -> DesignResult:
    return design(ur5e(), q0_of(seed), starts=3, rng=seed)


@cache
def per_joint_result() -> DesignResult:
    return design(ur5e(), q0_of(0), starts=2, rng=0, per_joint=True)


def assert_feasible_design(res: DesignResult, q0: np.ndarray, limits: Limits) -> None:
    """(14)-(18) to 1e-8 (see conftest.assert_feasible), and the result's own peak is the same
    dense-grid computation."""
    bounds, peak = assert_feasible(ur5e(), res.trajectory, q0, limits, tol=1e-8, rest_tol=1e-8)
    assert bounds.zero_initial_acceleration == limits.zero_initial_acceleration
    assert res.peak is not None
    np.testing.assert_allclose(res.peak.q_offset, peak.q_offset, atol=1e-15)
    np.testing.assert_allclose(res.peak.dq, peak.dq, atol=1e-15)
    np.testing.assert_allclose(res.peak.ddq, peak.ddq, atol=1e-15)
    # the bounds solved against are the effective limits at q0
    np.testing.assert_array_equal(res.problem.bounds.stacked(), bounds.stacked())


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_design_is_feasible(seed):
    res = shared_result(seed)
    assert res.status == "ok"
    assert res.n_starts == 3
    assert not res.amplitudes.per_joint and res.amplitudes.A.shape == (K,)
    assert np.isfinite(res.f) and res.f > 1.0
    assert_feasible_design(res, q0_of(seed), Limits())
    np.testing.assert_array_equal(res.trajectory.q0, q0_of(seed))
    np.testing.assert_array_equal(res.trajectory.amplitudes.vector, res.amplitudes.vector)


@pytest.mark.parametrize("seed", SEEDS)
def test_design_improves_on_random_starts(seed):
    res = shared_result(seed)
    model, q0 = ur5e(), q0_of(seed)
    assert res.start_f.shape == (3,)
    assert np.all(np.isfinite(res.start_f))
    assert res.f <= np.min(res.start_f) * (1 + 1e-9)
    # the random starts themselves (same seed, same generator draws as design uses)
    problem = build_problem(model, q0, SPEC)
    objective = problem.objective
    generator = np.random.default_rng(seed)
    starts = [problem.random_start(generator) for _ in range(3)]
    f_starts = np.array([objective.value(s.vector) for s in starts])
    assert np.all(np.isfinite(f_starts))
    assert np.all(res.start_f <= f_starts * (1 + 1e-9))  # every start got no worse
    assert res.f < np.min(f_starts) * (1 - 1e-3)  # and the best one really improved
    # f, cond, sigma_min are those of the exact SVD at the design
    rep = objective.report(res.amplitudes.vector)
    assert res.f == pytest.approx(rep.f, rel=1e-12)
    assert res.cond == pytest.approx(rep.cond, rel=1e-12)
    assert res.sigma_min == pytest.approx(rep.sigma_min, rel=1e-12)
    assert res.f == pytest.approx(res.cond + 1.0 / res.sigma_min, rel=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_design_result_is_canonical_and_on_the_boundary(seed):
    res = shared_result(seed)
    assert res.amplitudes.A[0] >= 0
    # at an optimum some inequality is active (the criterion improves with larger motion)
    assert len(res.active) >= 1
    limits = {"range (14)", "velocity (15)", "acceleration (16)", "torque", "clearance"}
    assert set(res.active) <= limits


def test_same_seed_same_result():
    a = design(ur5e(), q0_of(0), starts=3, rng=0)
    b = shared_result(0)
    np.testing.assert_array_equal(a.amplitudes.A, b.amplitudes.A)
    np.testing.assert_array_equal(a.amplitudes.B, b.amplitudes.B)
    assert a.f == b.f
    np.testing.assert_array_equal(a.start_f, b.start_f)
    # a Generator seeded alike gives the same result too
    c = design(ur5e(), q0_of(0), starts=3, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(c.amplitudes.vector, b.amplitudes.vector)


def test_different_seed_different_starts():
    a = design(ur5e(), q0_of(0), starts=2, rng=11)
    b = design(ur5e(), q0_of(0), starts=2, rng=12)
    assert not np.array_equal(a.start_f, b.start_f)


@pytest.mark.slow
def test_per_joint_design():
    res = per_joint_result()
    assert res.amplitudes.per_joint
    assert res.amplitudes.A.shape == res.amplitudes.B.shape == (6, K)
    assert res.n_starts == 2
    assert np.isfinite(res.f) and res.f > 1.0
    assert res.status in ("ok", "not_converged")
    assert_feasible_design(res, q0_of(0), Limits())
    assert res.amplitudes.A[0, 0] >= 0  # canonical branch: first joint's A_1
    for name in set(res.active) - {"torque", "clearance"}:  # the path constraints: whole arm
        assert "joint" in name  # per-joint constraint names carry the joint index
    # more freedom than shared amplitudes: no worse than the shared design from the same q0
    assert res.f <= shared_result(0).f * (1 + 1e-6)


def test_torque_limits_hold_by_default_and_are_reported():
    q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
    res = design(ur5e(), q0, starts=2, rng=0)
    assert res.torque_ratio is not None and res.torque_note is None
    assert res.torque_ratio <= 1.0
    # the ratio is the exact one on the 20x grid (numpy inverse dynamics, 5 kg rated payload)
    ratio = peak_torque_ratio(ur5e(), res.trajectory, Limits())
    assert res.torque_ratio == pytest.approx(ratio, rel=1e-12)
    assert res.check is not None and res.check.ok and res.scaled == 1.0
    assert_feasible_design(res, q0, Limits())
    # the paper's setting checks no torques and reports no ratio
    assert design(ur5e(), q0, limits=Limits.paper(), starts=2, rng=0).torque_ratio is None


def test_torque_limits_are_a_constraint_of_problem_1():
    """A heavy declared payload: the paper's design exceeds the torque limits, the default one
    puts them on its boundary (the soft minimum is conservative: within a few %), at a cost."""
    q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
    limits = Limits(max_payload=10.0)
    free = design(ur5e(), q0, limits=Limits.paper(), starts=2, rng=0)
    assert peak_torque_ratio(ur5e(), free.trajectory, limits) > 1.02  # the limit has work to do
    res = design(ur5e(), q0, limits=limits, starts=2, rng=0)
    assert res.torque_ratio is not None and 0.95 <= res.torque_ratio <= 1.0
    assert peak_torque_ratio(ur5e(), res.trajectory, limits) <= 1.0
    assert "torque" in res.active and res.status == "ok"
    assert res.f >= free.f * (1 - 1e-9)
    assert_feasible_design(res, q0, limits)


def test_a_payload_too_heavy_to_hold_at_q0_is_refused():
    q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
    with pytest.raises(StartConfigurationError, match="cannot hold the 50 kg payload at rest"):
        design(ur5e(), q0, limits=Limits(max_payload=50.0), starts=1, rng=0)


PLANAR = """<?xml version="1.0"?>
<robot name="planar3">
  <link name="base"/>
  {links}
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="2.8" effort="50" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="2.8" effort="50" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="2.8" effort="50" velocity="2"/></joint>
</robot>"""
LINK = """<link name="{name}"><inertial><origin xyz="0.1 0 0"/><mass value="1.0"/>
  <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>"""


def test_an_arm_that_can_never_identify_ten_parameters_is_refused_up_front(tmp_path):
    """Three parallel axes move the payload in a plane: Y_L has rank 4 whatever the motion
    (Izz, m px, m pz, m about the axes' direction), so design and dataset say so before any
    solve instead of failing every start."""
    from excite.dataset import generate
    from excite.dynamics import payload_rank

    links = "\n  ".join(LINK.format(name=f"l{i}") for i in (1, 2, 3))
    urdf = tmp_path / "planar3.urdf"
    urdf.write_text(PLANAR.format(links=links))
    arm = load_robot(urdf)
    assert payload_rank(arm) == 4 and payload_rank(ur5e()) == 10
    with pytest.raises(InvalidValueError, match="Y_L has rank 4 of 10 whatever the motion"):
        design(arm, np.zeros(3), starts=1, rng=0)
    with pytest.raises(InvalidValueError, match="rank 4 of 10"):
        generate(arm, 2, tmp_path / "never.sqlite", workers=1)
    assert not (tmp_path / "never.sqlite").exists()


def test_a_failed_design_says_which_joint_left_no_room_to_move():
    """A payload the arm can only just hold at q0 (99.5 % of a joint's torque limit at rest)
    leaves no full-rank motion: the reason names that joint and its share of the limit."""
    from excite.excitation.solver import failure_reason
    from excite.excitation.torque import TorqueLimit

    q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
    model = ur5e()
    ratios = []
    for mass in (0.0, 1.0):  # the rest torque ratio is affine in the payload mass
        problem = build_problem(model, q0, limits=Limits(max_payload=mass))
        torque = next(c for c in problem.path.constraints if isinstance(c, TorqueLimit))
        ratios.append(torque.worst_at_rest(q0))
    (r0, joint, _), (r1, _, _) = ratios
    mass = (0.995 - r0) / (r1 - r0)
    limits = Limits(max_payload=mass)
    result = design(model, q0, limits=limits, starts=1, rng=0)
    reason = failure_reason(result.problem)
    assert result.status == "failed" or result.torque_ratio > 0.99
    assert f"joint {model.joint_names[joint]!r} already needs 99.5% of its torque limit" in reason
    assert failure_reason(build_problem(model, q0, limits=Limits())).startswith("no start gave")


def test_a_failed_design_warns_why():
    """A design with no full-rank Y_L returned status 'failed' and f = inf without a word,
    while a merely poor one warned."""
    q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
    with pytest.warns(excite.PoorExcitationWarning, match=r"\(status 'failed'\)") as caught:
        result = design(ur5e(), q0, limits=Limits(ddq_max=1e-6), starts=1, rng=0)
    assert result.status == "failed" and len(caught) == 1
    assert str(caught[0].message).startswith("no start gave a full-rank Y_L")


def test_smooth_start_and_stop_by_default():
    q0 = q0_of(1)
    res = shared_result(1)
    for t in (0.0, SPEC.duration):  # at rest with zero acceleration, at both ends
        q, dq, ddq = res.trajectory.at(t)
        np.testing.assert_allclose(q, q0, atol=1e-12)
        np.testing.assert_allclose(dq, 0.0, atol=1e-12)
        np.testing.assert_allclose(ddq, 0.0, atol=1e-12)
    assert_feasible_design(res, q0, Limits())
    # the paper's setting leaves ddq(0) free, and it is generally not zero
    paper = design(ur5e(), q0, limits=Limits.paper(), starts=3, rng=1)
    assert np.max(np.abs(paper.trajectory.at(0.0)[2])) > 1e-3
    assert_feasible_design(paper, q0, Limits.paper())
    assert res.f >= paper.f * (1 - 1e-6)  # one more equality never helps f


@pytest.mark.slow
def test_explicit_starts():
    model, q0 = ur5e(), q0_of(2)
    problem = build_problem(model, q0, SPEC)
    objective = problem.objective
    gen = np.random.default_rng(5)
    starts = [problem.random_start(gen) for _ in range(2)]
    res = design(model, q0, initial=starts)
    assert res.n_starts == 2
    f0 = [objective.value(s.vector) for s in starts]
    assert res.f <= min(f0) * (1 + 1e-9)
    assert_feasible_design(res, q0, Limits())
    # a single explicit start is deterministic and independent of rng
    one = design(model, q0, initial=starts[:1], rng=123)
    two = design(model, q0, initial=starts[:1], rng=456)
    np.testing.assert_array_equal(one.amplitudes.vector, two.amplitudes.vector)
    assert one.n_starts == 1


@pytest.mark.slow
def test_top_level_design_is_the_function():
    res = excite.design(ur5e(), q0_of(0), starts=2)
    assert isinstance(res, excite.DesignResult)
    assert res.status == "ok" and res.n_starts == 2 and res.start_f.shape == (2,)
    assert np.isfinite(res.f) and res.f > 1.0
    assert res.f == pytest.approx(res.cond + 1.0 / res.sigma_min, rel=1e-12)
    assert_feasible_design(res, q0_of(0), Limits())
    # it forwards to design(): same arguments, same result
    same = excite.design(ur5e(), q0_of(0), starts=2, rng=3)
    np.testing.assert_array_equal(
        same.amplitudes.vector, design(ur5e(), q0_of(0), starts=2, rng=3).amplitudes.vector
    )
    assert excite.design is design
    importlib.import_module("excite.excitation")  # importing the package keeps the function
    assert excite.design is design


def test_design_criteria_and_tighter_limits():
    q0 = q0_of(0)
    limits = Limits(q_range=0.3, dq_max=1.0, ddq_max=2.0)
    res = design(ur5e(), q0, limits=limits, starts=2, rng=0, criterion="logdet")
    assert np.isfinite(res.f)
    assert_feasible_design(res, q0, limits)
    obj = ExcitationObjective(ur5e(), q0, SPEC, criterion="logdet")
    assert res.f == pytest.approx(obj.report(res.amplitudes.vector).f, rel=1e-12)


def test_design_bad_input():
    with pytest.raises(ShapeError, match="q0 must have shape"):
        design(ur5e(), np.zeros(5), starts=1)
    q0 = np.zeros(6)
    q0[2] = 4.0
    with pytest.raises(InfeasibleLimitsError, match="joint3"):
        design(ur5e(), q0, starts=1)


def test_start_that_cannot_improve_is_kept():
    """A start SLSQP cannot improve must come back (canonical), not something worse."""
    model, q0 = ur5e(), q0_of(0)
    best = shared_result(0).amplitudes
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = design(model, q0, initial=[best.mirrored()])
    assert res.f <= shared_result(0).f * (1 + 1e-9)
    assert res.amplitudes.A[0] >= 0
    traj = FourierTrajectory(SPEC, q0, res.amplitudes)
    np.testing.assert_allclose(traj.at(0.0)[0], q0, atol=1e-8)
    assert isinstance(res.amplitudes, Amplitudes)
    # the mirror image of an optimum is that optimum: SLSQP ends where it started (canonical)
    assert res.f == pytest.approx(shared_result(0).f, rel=1e-9)
    np.testing.assert_allclose(res.amplitudes.vector, best.vector, rtol=0, atol=1e-9)
    assert res.n_starts == 1 and res.start_f[0] == pytest.approx(res.f, rel=1e-12)


# ------------------------------------------------------------------------------ SolverSettings


BAD_SOLVER_SETTINGS = [
    ({"starts": 0}, "starts must be a positive integer, got 0"),
    ({"starts": 2.5}, "starts must be a positive integer, got 2.5"),
    ({"starts": True}, "starts must be a positive integer, got True"),
    ({"starts": "8"}, "starts must be a positive integer"),
    ({"max_iterations": 0}, "max_iterations must be a positive integer"),
    ({"tolerance": float("nan")}, r"tolerance must be in \(0, 1\), got nan"),
    ({"tolerance": 0.0}, r"tolerance must be in \(0, 1\)"),
    ({"tolerance": 1.0}, r"tolerance must be in \(0, 1\)"),
    ({"tolerance": "1e-7"}, r"tolerance must be in \(0, 1\)"),
    ({"criterion": "bogus"}, "unknown criterion 'bogus'; use one of"),
]


@pytest.mark.parametrize(
    "kwargs, match",
    BAD_SOLVER_SETTINGS,
    ids=[",".join(f"{k}={v!r}" for k, v in kwargs.items()) for kwargs, _ in BAD_SOLVER_SETTINGS],
)
def test_solver_settings_are_validated(kwargs, match):
    with pytest.raises(InvalidValueError, match=match):
        SolverSettings(**kwargs)
    with pytest.raises(InvalidValueError, match=match):  # and through design's keywords
        design(ur5e(), q0_of(0), **kwargs)


def test_solver_settings_normalise_and_round_trip():
    s = SolverSettings(starts=np.int64(3), column_scale=np.arange(1.0, 11.0))
    assert type(s.starts) is int and s.starts == 3
    assert s.column_scale == tuple(float(v) for v in range(1, 11))  # hashable, JSON-able
    assert SolverSettings.from_dict(s.to_dict()) == s
    assert s.to_dict() == {
        "starts": 3,
        "per_joint": False,
        "criterion": "paper",
        "column_scale": s.column_scale,
        "max_iterations": 200,
        "tolerance": 1e-7,
    }
    assert SolverSettings() == SolverSettings(starts=8, criterion="paper")


def test_with_options_replaces_fields_and_names_an_unknown_option():
    base = SolverSettings(starts=3, criterion="cond")
    got = SolverSettings.with_options(base, per_joint=True, starts=2)
    assert got == SolverSettings(starts=2, per_joint=True, criterion="cond")
    assert base.starts == 3 and not base.per_joint  # frozen, not modified
    assert SolverSettings.with_options(None) == SolverSettings()
    assert SolverSettings.with_options(None, starts=1) == SolverSettings(starts=1)
    with pytest.raises(InvalidValueError, match=r"unknown solver option\(s\) \['bogus'\]") as info:
        SolverSettings.with_options(None, bogus=1)
    assert "starts" in str(info.value)  # the message lists the valid options
    with pytest.raises(InvalidValueError, match="bogus"):
        design(ur5e(), q0_of(0), bogus=1)
    with pytest.raises(InvalidValueError, match="starts must be a positive integer"):
        SolverSettings.with_options(base, starts=0)  # the replaced value is validated too


@pytest.mark.slow
def test_design_keywords_equal_solver_settings_bitwise():
    by_keyword = design(ur5e(), q0_of(1), starts=2, rng=5)
    by_settings = design(ur5e(), q0_of(1), solver=SolverSettings(starts=2), rng=5)
    np.testing.assert_array_equal(by_keyword.amplitudes.vector, by_settings.amplitudes.vector)
    np.testing.assert_array_equal(by_keyword.start_f, by_settings.start_f)
    assert (by_keyword.f, by_keyword.iterations) == (by_settings.f, by_settings.iterations)
    # a keyword overrides that one field of the settings given
    mixed = design(
        ur5e(), q0_of(1), solver=SolverSettings(starts=5, criterion="paper"), starts=2, rng=5
    )
    np.testing.assert_array_equal(mixed.amplitudes.vector, by_keyword.amplitudes.vector)


def test_a_nan_column_scale_is_an_invalid_value():
    with pytest.raises(InvalidValueError, match="column_scale"):
        design(ur5e(), q0_of(0), starts=1, rng=0, column_scale=[np.nan] * 10)


# ------------------------------------------------------------------------------ DesignResult.to_dict


@pytest.mark.parametrize("robot", ["ur5e", "puma560"])
def test_design_result_to_dict_is_json_with_the_results_values(robot):
    model = load_robot(robot)
    q0 = np.array({"ur5e": [0.1, -1.0, 1.2, 0.0, 0.2, 0.0]}.get(robot, [0.1, 0.2, 0.3, 0, 0.2, 0]))
    res = design(model, q0, starts=2, rng=0)
    text = dumps(res.to_dict())
    data = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} is not JSON"))
    assert data["q0"] == q0.tolist()
    assert (data["f"], data["cond"], data["sigma_min"]) == (res.f, res.cond, res.sigma_min)
    assert data["status"] == res.status == "ok"
    assert data["per_joint"] is False
    assert data["A"] == res.amplitudes.A.tolist() and data["B"] == res.amplitudes.B.tolist()
    assert data["active_constraints"] == list(res.active) and data["active_constraints"]
    assert data["iterations"] == res.iterations and data["starts"] == res.n_starts == 2
    assert data["local_optima"] == res.n_local_optima and 1 <= data["local_optima"] <= 2
    assert data["elapsed_s"] == res.elapsed > 0
    # the UR5e's torques are checked with its rated 5 kg; the PUMA 560 has no effort limits
    assert data["torque_ratio"] == res.torque_ratio
    assert (data["torque_ratio"] is None) == (robot == "puma560")
    assert data["min_clearance"] == res.check.clearance >= 0.02 and data["scaled"] == 1.0
    assert data["safety"] == res.problem.feasible.limits.safety(model)
    assert data["safety"]["setting"] == "default" and data["safety"]["smooth_start"]
    assert data["safety"]["torque_payload_kg"] == (5.0 if robot == "ur5e" else None)
    for key in ("q_offset", "dq", "ddq"):
        assert data["peak"][key] == getattr(res.peak, key).tolist()
    bounds = res.problem.bounds
    for key in ("q_range", "ddq_max"):
        assert data["bounds"][key] == getattr(bounds, key).tolist()
    # JSON has no inf: an unbounded velocity (puma560 has no velocity limits) is null
    expected_dq = [None if np.isinf(v) else v for v in bounds.dq_max]
    assert data["bounds"]["dq_max"] == expected_dq
    assert (None in expected_dq) == (robot == "puma560")
    assert data["spec"] == SPEC.to_dict()


def test_a_duration_of_part_periods_warns_that_the_trajectory_stops_in_motion():
    """eq. (9) is periodic in 2 pi / omega_f: a duration of part periods does not end at q0."""
    spec = TrajectorySpec(omega_f=1.0)
    assert spec.periods == pytest.approx(4.0 / (2 * np.pi)) and not spec.whole_periods
    assert TrajectorySpec().whole_periods and TrajectorySpec(duration=8.0).whole_periods
    with pytest.warns(UserWarning, match="spans 0.6366 periods of omega_f: the trajectory"):
        design(ur5e(), np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0]), spec=spec, starts=1, rng=0)


# -- a design that hardly excites the payload says so -------------------------------------------

# Starts where a shared-amplitude design is poorly conditioned (2 starts, rng 0): the UR5e just
# above the floor (cond 253, the clearance active; per joint 5.1) and the Puma 560 with joint 4
# near its lower limit (cond 1.1e3, the range active; per joint 5.2).
NEAR_THE_FLOOR = np.array([-2.32, 0.09, -1.18, -0.99, 1.99, -0.64])
NEAR_A_LIMIT = np.array([1.83, 0.76, -0.92, -1.79, 0.88, 0.23])


def plain_condition(result: DesignResult) -> float:
    """cond of Y_L from the pure-numpy regressor at the design's samples (eq. 7)."""
    q, dq, ddq = result.trajectory.samples()
    y = excite.payload_regressor(result.problem.objective.model, q, dq, ddq, reference=True)
    return float(np.linalg.cond(y))


@pytest.mark.parametrize(
    ("robot", "q0", "limited"),
    [("ur5e", NEAR_THE_FLOOR, "clearance"), ("puma560", NEAR_A_LIMIT, "range (14)")],
)
def test_a_poorly_excited_design_warns_and_names_what_limits_it(robot, q0, limited):
    model = load_robot(robot)
    with pytest.warns(excite.PoorExcitationWarning) as caught:
        shared = design(model, q0, starts=2, rng=0)
    message = str(caught[0].message)
    assert shared.regressor_cond > 100 and f"cond(Y_L) = {shared.regressor_cond:.3g}" in message
    assert shared.regressor_cond == pytest.approx(plain_condition(shared), rel=1e-8)
    assert limited in shared.active and f"limited by {limited}" in message
    assert "per-joint amplitudes" in message and shared.status == "ok"
    with warnings.catch_warnings():  # per joint, the joints with room move: well excited
        warnings.simplefilter("error", excite.PoorExcitationWarning)
        per_joint = design(model, q0, starts=2, rng=0, per_joint=True)
    assert per_joint.regressor_cond < 20 < shared.regressor_cond / 5
    assert per_joint.to_dict()["regressor_cond"] == per_joint.regressor_cond


def test_a_well_excited_design_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", excite.PoorExcitationWarning)
        result = design(ur5e(), [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0], starts=2, rng=0)
    assert result.regressor_cond < 20
    assert result.regressor_cond == pytest.approx(result.cond, rel=1e-10)  # 'paper': the same


def test_a_design_for_a_next_run_does_not_warn_about_its_own_regressor():
    """With a prior the next run excites what the runs made left uncertain: its Y_L alone
    need not be well conditioned."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(10, 10))
    with warnings.catch_warnings():
        warnings.simplefilter("error", excite.PoorExcitationWarning)
        result = design(ur5e(), NEAR_THE_FLOOR, starts=2, rng=0, prior=0.3 * a @ a.T)
    assert result.regressor_cond > 100
