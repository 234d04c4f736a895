"""The excitation criterion of eq. (8) (and 'cond', 'logdet', 'noise') and its exact gradient."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from conftest import friction_blocks, marginal_information
from excite.dynamics import payload_regressor
from excite.exceptions import InvalidValueError, ShapeError
from excite.excitation import CRITERIA, ExcitationObjective
from excite.excitation.objective import RANK_TOL
from excite.robot import load_robot
from excite.trajectory import (
    Amplitudes,
    FourierTrajectory,
    Limits,
    TrajectorySpec,
    joint_bounds,
    project,
)

SPEC = TrajectorySpec()
K = SPEC.n_harmonics
COLUMN_SCALE = np.array([10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 3.0, 3.0, 3.0, 1.0])


@cache
def robot(name: str):
    return load_robot(name)


def random_q0(rng: np.random.Generator, name: str) -> np.ndarray:
    """A random start well inside both robots' limits (puma560's joint 2 starts at -pi/4)."""
    q0 = rng.uniform(-0.5, 0.5, 6)
    q0[1] = rng.uniform(0.0, 0.4)
    return q0


def feasible_x(
    name: str, q0: np.ndarray, per_joint: bool, rng: np.random.Generator, scale: float = 1.0
) -> np.ndarray:
    """Solver variables of a random feasible design (Remark 2), times ``scale``."""
    model = robot(name)
    bounds = joint_bounds(model, q0, Limits())
    k = np.arange(1, K + 1)
    shape = (6, K) if per_joint else (K,)
    raw = Amplitudes(rng.normal(size=shape) / k, rng.normal(size=shape) / k)
    amp = project(raw, SPEC, bounds, "euclidean")
    return amp.vector * scale


def central_difference(fun, x: np.ndarray, rel_step: float = 1e-4) -> np.ndarray:
    """Fourth-order central differences of fun at x, step rel_step * max|x|."""
    h = rel_step * np.max(np.abs(x))
    grad = np.empty_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        grad[i] = (-fun(x + 2 * e) + 8 * fun(x + e) - 8 * fun(x - e) + fun(x - 2 * e)) / (12 * h)
    return grad


def assert_grad_close(grad: np.ndarray, ref: np.ndarray, rtol: float = 1e-5) -> None:
    scale = np.max(np.abs(ref))
    assert scale > 0
    err = np.max(np.abs(grad - ref)) / scale
    assert err <= rtol, f"relative gradient error {err:.3g} > {rtol:g}"


# Points: (scale of the amplitudes, min cond, max cond). Scale 1: a random feasible design;
# the small scales give near-singular Y_L (cond 1e4 .. 1e8, Gram and SVD routes both used).
SHARED_POINTS = [(1.0, 1.0, 1e4), (0.02, 1e4, 1e8)]
PER_JOINT_POINTS = [(1.0, 1.0, 1e4), (0.005, 1e3, 1e8)]


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
@pytest.mark.parametrize("criterion", CRITERIA)
@pytest.mark.parametrize("scaled", [False, True], ids=["unscaled", "column_scale"])
def test_gradient_matches_finite_differences(name, per_joint, criterion, scaled):
    rng = np.random.default_rng([len(name), int(per_joint), CRITERIA.index(criterion), int(scaled)])
    model = robot(name)
    points = PER_JOINT_POINTS if per_joint else SHARED_POINTS
    n_checked = 0
    for _ in range(2):
        q0 = random_q0(rng, name)
        obj = ExcitationObjective(
            model,
            q0,
            SPEC,
            per_joint=per_joint,
            criterion=criterion,
            column_scale=COLUMN_SCALE if scaled else None,
        )
        for scale, cond_lo, cond_hi in points:
            x = feasible_x(name, q0, per_joint, rng, scale)
            rep = obj.report(x)
            assert rep.status == "ok"
            if not cond_lo <= rep.cond <= cond_hi:  # keep to the intended regime
                continue
            f, g = obj.value_and_grad(x)
            assert g.shape == (obj.n_variables,) == x.shape
            assert np.all(np.isfinite(g))
            assert f == pytest.approx(rep.f, rel=1e-6)
            # reference: differences of the exact-SVD value (report), which has no Gram noise;
            # 'noise' weights peak where a torque crosses zero, and 'friction''s Coulomb column
            # turns where a velocity does: a finer step
            step = 1e-5 if criterion in ("noise", "friction") else 1e-4
            ref = central_difference(lambda v, o=obj: o.report(v).f, x, step)
            assert_grad_close(g, ref)
            n_checked += 1
    assert n_checked >= 2


@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
def test_gradient_matches_differences_of_value(per_joint, rng):
    """Plain central differences of ``value`` itself, at well-conditioned points."""
    for name in ("ur5e", "puma560"):
        q0 = random_q0(rng, name)
        obj = ExcitationObjective(robot(name), q0, SPEC, per_joint=per_joint)
        x = feasible_x(name, q0, per_joint, rng)
        _, g = obj.value_and_grad(x)
        h = 1e-6 * np.max(np.abs(x))
        ref = np.array(
            [(obj.value(x + h * e) - obj.value(x - h * e)) / (2 * h) for e in np.eye(x.size)]
        )
        assert_grad_close(g, ref)


def _very_ill_conditioned_point():
    """puma560, shared amplitudes, criterion 'cond', cond(Y_L) of a few 1e9 (still 'ok')."""
    rng = np.random.default_rng(0)
    name = "puma560"
    q0 = np.array([0.1, 0.3, -0.2, 0.2, 0.3, -0.1])
    obj = ExcitationObjective(robot(name), q0, SPEC, criterion="cond")
    x = feasible_x(name, q0, False, rng, 3e-3)
    return obj, x


def test_very_ill_conditioned_point_is_in_range():
    obj, x = _very_ill_conditioned_point()
    rep = obj.report(x)
    assert rep.status == "ok"
    assert 3e8 <= rep.cond <= 1.0 / RANK_TOL


@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
@pytest.mark.parametrize("criterion", CRITERIA)
def test_values_of_a_batch_equal_value_row_by_row(per_joint, criterion, rng):
    """The batched kernel (one call for the planner's candidates) against value(), bitwise,
    with a rank-deficient row (inf) mixed in."""
    q0 = random_q0(rng, "ur5e")
    obj = ExcitationObjective(robot("ur5e"), q0, SPEC, per_joint, criterion)
    batch = np.array(
        [feasible_x("ur5e", q0, per_joint, rng) for _ in range(4)] + [np.zeros(obj.n_variables)]
    )
    expected = np.array([obj.value(x) for x in batch])
    np.testing.assert_array_equal(obj.values(batch), expected)
    assert np.isinf(expected[-1]) and np.all(np.isfinite(expected[:-1]))


def test_values_takes_the_accurate_route_for_a_very_ill_conditioned_row():
    """Still one compiled call: that row's singular values from QR, not the Gram."""
    obj, x_ill = _very_ill_conditioned_point()
    x_ok = feasible_x("puma560", obj.q0, False, np.random.default_rng(1))
    batch = np.array([x_ok, x_ill, x_ok])
    assert obj._eigenvalues(batch)[1].tolist() == [False, True, False]
    np.testing.assert_array_equal(obj.values(batch), [obj.value(x) for x in batch])
    np.testing.assert_allclose(obj.values(x_ill[None])[0], obj.report(x_ill).f, rtol=1e-9)


def test_gradient_accurate_at_very_ill_conditioned_point():
    obj, x = _very_ill_conditioned_point()
    _, g = obj.value_and_grad(x)
    ref = central_difference(lambda v: obj.report(v).f, x)
    assert_grad_close(g, ref)


# --------------------------------------------------------------------------------------------
# value vs report
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
# 'noise' weights rows over ~3 decades: its matrix is rarely in the Gram route's regime
# (its value against an SVD is in test_noise_criterion.py); 'friction' always takes an SVD
@pytest.mark.parametrize("criterion", [c for c in CRITERIA if c not in ("noise", "friction")])
def test_value_equals_report_away_from_the_gram_switch(name, per_joint, criterion, rng):
    """Well conditioned (Gram route) and cond >= 1e5 (SVD route): value == report().f."""
    model = robot(name)
    routes = set()
    for scale in (1.0, 0.3, 0.03, 0.01, 0.003, 1e-3, 3e-4):
        q0 = random_q0(rng, name)
        obj = ExcitationObjective(model, q0, SPEC, per_joint=per_joint, criterion=criterion)
        x = feasible_x(name, q0, per_joint, rng, scale)
        rep = obj.report(x)
        if rep.status != "ok" or 1e3 < rep.cond < 1e5:
            continue
        assert obj.value(x) == pytest.approx(rep.f, rel=1e-8)
        assert obj.value_and_grad(x)[0] == pytest.approx(rep.f, rel=1e-8)
        routes.add("gram" if rep.cond <= 1e3 else "svd")
    assert routes == {"gram", "svd"}


@cache
def _gram_band_points():
    """(objective, x) pairs on ur5e with cond(Y_L) in [1e4, 1e5): still the Gram route."""
    points = []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        q0 = random_q0(rng, "ur5e")
        for per_joint in (True, False):
            obj = ExcitationObjective(robot("ur5e"), q0, SPEC, per_joint=per_joint)
            base = feasible_x("ur5e", q0, per_joint, rng)
            for scale in np.geomspace(0.3, 1e-3, 31):
                if 1e4 <= obj.report(base * scale).cond < 1e5:
                    points.append((obj, base * scale))
    return tuple(points)


def test_value_close_to_report_near_the_gram_switch():
    points = _gram_band_points()
    assert len(points) >= 30
    err = max(abs(obj.value(x) / obj.report(x).f - 1.0) for obj, x in points)
    assert err <= 1e-6


def test_value_equals_report_near_the_gram_switch():
    points = _gram_band_points()
    err = max(abs(obj.value(x) / obj.report(x).f - 1.0) for obj, x in points)
    assert err <= 1e-8, f"worst relative difference {err:.2g} over {len(points)} points"


# --------------------------------------------------------------------------------------------
# Degenerate input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
@pytest.mark.parametrize("criterion", CRITERIA)
def test_zero_amplitudes_are_rank_deficient_without_nan(name, per_joint, criterion):
    q0 = np.array([0.1, 0.3, 0.3, 0.0, 0.2, 0.0])
    with np.errstate(all="raise"):  # no division warnings either
        obj = ExcitationObjective(robot(name), q0, SPEC, per_joint=per_joint, criterion=criterion)
        x = np.zeros(obj.n_variables)
        assert obj.value(x) == np.inf
        f, g = obj.value_and_grad(x)
        rep = obj.report(x)
    assert f == np.inf
    assert g.shape == (obj.n_variables,)
    np.testing.assert_array_equal(g, 0.0)
    assert rep.status == "rank_deficient"
    assert rep.f == np.inf and rep.cond == np.inf
    for value in (rep.sigma_min, rep.sigma_max):
        assert not np.isnan(value)


def test_objective_input_validation():
    model = robot("ur5e")
    with pytest.raises(InvalidValueError, match="unknown criterion 'trace'"):
        ExcitationObjective(model, np.zeros(6), criterion="trace")  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match=r"q0 must have shape \(6,\)"):
        ExcitationObjective(model, np.zeros(5))
    with pytest.raises(ShapeError, match=r"column_scale must have shape \(10,\)"):
        ExcitationObjective(model, np.zeros(6), column_scale=np.ones(9))
    obj = ExcitationObjective(model, np.zeros(6))
    assert obj.n_variables == 2 * K
    assert ExcitationObjective(model, np.zeros(6), per_joint=True).n_variables == 2 * K * 6
    with pytest.raises(ShapeError, match=r"x must have shape \(6,\)"):
        obj.value(np.zeros(7))
    with pytest.raises(InvalidValueError, match=r"x must be finite, got NaN or inf at \[1\]"):
        obj.value_and_grad(np.array([0.1, np.nan, 0, 0, 0, 0]))
    for bad in (np.zeros(10), -np.ones(10), np.full(10, np.inf)):
        with pytest.raises(InvalidValueError, match="column_scale must be finite and > 0"):
            ExcitationObjective(model, np.zeros(6), column_scale=bad)


# --------------------------------------------------------------------------------------------
# Invariances
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
@pytest.mark.parametrize("criterion", CRITERIA)
def test_time_reversal_symmetry(name, per_joint, criterion, rng):
    """(A, B) -> (-A, B) is q(t) -> q(-t): Y_L's rows permute, f is unchanged."""
    model = robot(name)
    for _ in range(3):
        q0 = random_q0(rng, name)
        obj = ExcitationObjective(model, q0, SPEC, per_joint=per_joint, criterion=criterion)
        x = feasible_x(name, q0, per_joint, rng)
        amp = obj.amplitudes(x)
        mirrored = amp.mirrored().vector
        f = obj.value(x)
        assert np.isfinite(f)
        assert obj.value(mirrored) == pytest.approx(f, rel=1e-9, abs=1e-9)
        assert obj.report(mirrored).f == pytest.approx(obj.report(x).f, rel=1e-9, abs=1e-9)
        # the mirror is a different point: the check is not vacuous
        assert np.max(np.abs(mirrored - x)) > 1e-3
        # the gradient mirrors too: d f/d A flips sign, d f/d B stays
        _, g = obj.value_and_grad(x)
        _, gm = obj.value_and_grad(mirrored)
        half = x.size // 2
        np.testing.assert_allclose(gm[:half], -g[:half], rtol=1e-6, atol=1e-6 * np.abs(g).max())
        np.testing.assert_allclose(gm[half:], g[half:], rtol=1e-6, atol=1e-6 * np.abs(g).max())


@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
@pytest.mark.parametrize("criterion", CRITERIA)
def test_first_joint_vertical_q0_0_does_not_matter(per_joint, criterion, rng):
    model = robot("ur5e")
    assert model.first_axis_vertical
    q0 = random_q0(rng, "ur5e")
    x = feasible_x("ur5e", q0, per_joint, rng)
    f = ExcitationObjective(model, q0, SPEC, per_joint=per_joint, criterion=criterion).value(x)
    for q1 in (-2.5, -0.7, 1.1, 3.0):
        other = q0.copy()
        other[0] = q1
        obj1 = ExcitationObjective(model, other, SPEC, per_joint=per_joint, criterion=criterion)
        f1 = obj1.value(x)
        assert f1 == pytest.approx(f, rel=1e-9, abs=1e-9)
    # but the other joints do matter (the check can fail)
    other = q0.copy()
    other[1] += 0.5
    f2 = ExcitationObjective(model, other, SPEC, per_joint=per_joint, criterion=criterion).value(x)
    assert abs(f2 - f) > 1e-6 * abs(f)


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
def test_regressor_matches_payload_regressor_of_the_trajectory(name, per_joint, rng):
    model = robot(name)
    q0 = random_q0(rng, name)
    obj = ExcitationObjective(model, q0, SPEC, per_joint=per_joint)
    x = feasible_x(name, q0, per_joint, rng)
    traj = FourierTrajectory(SPEC, q0, obj.amplitudes(x))
    y = obj.regressor(x)
    ref = payload_regressor(model, *traj.samples())
    assert y.shape == ref.shape == (SPEC.n_samples * 6, 10)
    np.testing.assert_allclose(y, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    # and against the pure-numpy reference implementation
    ref_np = payload_regressor(model, *traj.samples(), reference=True)
    np.testing.assert_allclose(y, ref_np, rtol=1e-9, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("criterion", CRITERIA)
def test_report_values_match_the_svd(criterion, rng):
    model = robot("ur5e")
    q0 = random_q0(rng, "ur5e")
    obj = ExcitationObjective(model, q0, SPEC, criterion=criterion, column_scale=COLUMN_SCALE)
    x = feasible_x("ur5e", q0, False, rng)
    matrix = obj.regressor(x) * COLUMN_SCALE
    if criterion in ("noise", "friction"):
        matrix = matrix * obj.weights(x)[:, None] * obj.weighting.scale
    sv = np.linalg.svd(matrix, compute_uv=False)
    rtol = 1e-12
    if criterion == "friction":  # phi's information left: the inverse of its covariance block
        _, friction = friction_blocks(obj, x)  # the columns; phi's are matrix, column-scaled too
        sv = np.sqrt(np.linalg.eigvalsh(marginal_information(matrix, friction)))[::-1]
        rtol = 1e-8  # through two inverses
    rep = obj.report(x)
    expected = {
        "paper": sv[0] / sv[-1] + 1 / sv[-1],
        "cond": sv[0] / sv[-1],
        "logdet": -2 * np.sum(np.log(sv)),
        "noise": -2 * np.sum(np.log(sv)),
        "friction": -2 * np.sum(np.log(sv)),
    }[criterion]
    assert rep.status == "ok"
    assert rep.f == pytest.approx(expected, rel=rtol)
    assert rep.cond == pytest.approx(sv[0] / sv[-1], rel=rtol)
    assert rep.sigma_min == pytest.approx(sv[-1], rel=rtol)
    assert rep.sigma_max == pytest.approx(sv[0], rel=rtol)
    # column scaling changes the value (the option is not ignored)
    plain = ExcitationObjective(model, q0, SPEC, criterion=criterion)
    assert abs(plain.value(x) - obj.value(x)) > 1e-6 * abs(obj.value(x))


@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
@pytest.mark.parametrize("criterion", CRITERIA)
def test_the_one_call_gradient_gives_the_value_of_value_to_the_bit(criterion, per_joint, rng):
    """value_and_grad's fused kernel and value's kernel share the forward pass and the
    eigensolver (the weighted criteria: value_and_grad takes value's f): the same f, so the
    solver never sees two values at one point."""
    for name in ("ur5e", "puma560"):
        q0 = random_q0(rng, name)
        obj = ExcitationObjective(robot(name), q0, SPEC, per_joint, criterion)
        for _ in range(3):
            x = feasible_x(name, q0, per_joint, rng)
            assert obj.value_and_grad(x)[0] == obj.value(x)


def test_shared_amplitudes_give_the_states_of_equal_per_joint_ones_to_the_bit(rng):
    """The kernel computes the shared sums once and copies them to every joint: the same bits
    as computing them per joint."""
    q0 = random_q0(rng, "ur5e")
    shared = ExcitationObjective(robot("ur5e"), q0, SPEC)
    per_joint = ExcitationObjective(robot("ur5e"), q0, SPEC, per_joint=True)
    x = feasible_x("ur5e", q0, False, rng)
    amp = shared.amplitudes(x)
    x_joint = Amplitudes(np.tile(amp.A, (6, 1)), np.tile(amp.B, (6, 1))).vector
    for a, b in zip(shared._states(x), per_joint._states(x_joint), strict=True):
        np.testing.assert_array_equal(a, b)
    assert shared.value(x) == per_joint.value(x_joint)


@pytest.mark.parametrize("criterion", CRITERIA)
@pytest.mark.parametrize("name", ["ur5e", "puma560"])
def test_amplitudes_too_large_for_a_finite_regressor_are_refused_by_name(name, criterion):
    obj = ExcitationObjective(robot(name), np.zeros(6), SPEC, criterion=criterion)
    x = np.full(obj.n_variables, 1e200)
    for call in (obj.value, obj.value_and_grad, lambda v: obj.values(v[None])):
        with pytest.raises(InvalidValueError, match="not finite at these amplitudes"):
            call(x)


@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
@pytest.mark.parametrize("criterion", ["noise", "friction"])
def test_the_weighted_gradient_kernel_is_the_general_routes_gradient(criterion, per_joint, rng):
    """The weighted criteria's compiled gradient (Gram route of S, the torques' and the friction
    columns' pull-backs in one call) against the general route it replaced (numpy, the SVD of
    P W Y): equal to rounding, where finite differences only reach ~1e-6; and the same from
    value_then_gradient, the solver's entry."""
    from excite.excitation.objective import _criterion

    for name in ("ur5e", "puma560"):
        q0 = random_q0(rng, name)
        obj = ExcitationObjective(robot(name), q0, SPEC, per_joint, criterion)
        for _ in range(2):
            x = feasible_x(name, q0, per_joint, rng)
            _, grad = obj.value_and_grad(x)
            forward = obj._evaluate(x, keep_state=True)
            reference = obj._gradient(forward, _criterion("logdet", forward.sv)[1])
            np.testing.assert_allclose(grad, reference, rtol=0, atol=1e-9 * np.abs(reference).max())
            f, later = obj.value_then_gradient(x)
            assert f == obj.value(x)
            np.testing.assert_array_equal(later(), grad)
