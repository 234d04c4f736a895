"""Fourier trajectories (eq. 9-11), their constraints (14)-(18) and the projection of Remark 2."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import LIMITS_BEFORE_TORQUE_CONSTRAINTS
from excite.exceptions import (
    ExciteError,
    InfeasibleLimitsError,
    InvalidValueError,
    ShapeError,
)
from excite.trajectory import (
    Amplitudes,
    Bounds,
    FeasibleSet,
    FourierTrajectory,
    Limits,
    TrajectorySpec,
    constraint_violation,
    joint_bounds,
    peak_motion,
    project,
)
from excite.trajectory.constraints import (
    conservative_bounds_used,
    constraint_weights,
    equality_matrix,
)

SPEC = TrajectorySpec()
K = SPEC.n_harmonics
Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])


def random_amplitudes(
    rng: np.random.Generator, per_joint: bool = False, n: int = 6, k: int = K, scale: float = 0.3
) -> Amplitudes:
    shape = (n, k) if per_joint else (k,)
    return Amplitudes(rng.normal(0.0, scale, shape), rng.normal(0.0, scale, shape))


def wide_bounds(n: int = 6) -> Bounds:
    return Bounds(np.full(n, np.pi / 4), np.full(n, np.inf), np.full(n, 4.0))


# --------------------------------------------------------------------------------------------
# TrajectorySpec
# --------------------------------------------------------------------------------------------


def test_spec_defaults_are_table_one():
    assert SPEC.omega_f == np.pi / 2
    assert SPEC.n_harmonics == 3
    assert SPEC.duration == 4.0
    assert SPEC.n_samples == 100
    np.testing.assert_array_equal(SPEC.frequencies, np.pi / 2 * np.array([1.0, 2.0, 3.0]))


def test_spec_times_are_j_times_period_over_n_not_linspace():
    t = SPEC.times
    assert t.shape == (100,)
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(3.96, abs=1e-15)  # not 4.0: t_N is the start of the next period
    np.testing.assert_allclose(t, np.arange(100) * 4.0 / 100, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.diff(t), 0.04, rtol=0, atol=1e-14)
    # a custom spec follows the same rule
    t2 = TrajectorySpec(duration=2.0, n_samples=8).times
    np.testing.assert_allclose(t2, np.arange(8) * 0.25, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"omega_f": 0.0}, "omega_f must be positive"),
        ({"omega_f": -1.0}, "omega_f must be positive"),
        ({"omega_f": np.nan}, "omega_f must be positive"),
        ({"duration": np.inf}, "duration must be positive"),
        ({"n_harmonics": 0}, "n_harmonics must be a positive integer"),
        ({"n_harmonics": 2.5}, "n_harmonics must be a positive integer"),
        ({"n_samples": -3}, "n_samples must be a positive integer"),
        ({"n_harmonics": np.nan}, "n_harmonics must be a positive integer"),
        ({"n_harmonics": np.inf}, "n_harmonics must be a positive integer"),
        ({"n_harmonics": True}, "n_harmonics must be a positive integer"),
        ({"n_samples": 10**9}, "n_samples must be a positive integer up to 100000"),
        ({"n_harmonics": 10**6}, "n_harmonics must be a positive integer up to 100"),
        ({"omega_f": "1"}, "omega_f must be positive and finite, got '1'"),
        ({"omega_f": [1.0]}, "omega_f must be positive and finite"),
        ({"omega_f": 1e300}, "cannot resolve harmonic 3"),
        ({"n_harmonics": 60}, r"100 samples cannot resolve harmonic 60 over 1 period\(s\)"),
        ({"duration": 200.0}, "give n_samples > 300"),
    ],
)
def test_spec_rejects_bad_values(kwargs, match):
    """NaN harmonics were numpy's 'cannot convert float NaN to integer'; 200 harmonics on 100
    samples (aliased: Y_L of another motion) and 10^9 samples were accepted."""
    with pytest.raises(InvalidValueError, match=match):
        TrajectorySpec(**kwargs)


def test_spec_takes_numpy_numbers_as_python_ones():
    spec = TrajectorySpec(omega_f=np.float32(1.0), n_harmonics=np.int64(3), n_samples=50.0)
    assert type(spec.omega_f) is float and type(spec.n_harmonics) is int
    assert spec.n_samples == 50 and type(spec.n_samples) is int
    assert TrajectorySpec(duration=2.0, n_samples=7).n_samples == 7  # 7 > 2 x 3 x 0.5 cycles


@pytest.mark.parametrize(
    "rate, match",
    [
        ("500", "rate must be a number of Hz, got '500'"),
        (None, "rate must be a number of Hz"),
        (1e9, "at most 10000 Hz"),
        (0.5, r"too low for this trajectory: at least 7\.5 Hz"),
    ],
)
def test_resample_checks_its_rate_as_the_writers_do(rate, match):
    """resample(1e9) was numpy's MemoryError, 0.5 Hz (no longer drawing the motion) accepted."""
    trajectory = FourierTrajectory(
        TrajectorySpec(), np.zeros(2), Amplitudes([0.1, 0, 0], [-0.1, 0, 0])
    )
    with pytest.raises(InvalidValueError, match=match):
        trajectory.resample(rate)
    assert len(trajectory.resample(np.int64(25))[0]) == 101


def test_basis_derivatives_match_finite_differences():
    spec = TrajectorySpec(omega_f=1.3, n_harmonics=4, duration=3.0, n_samples=50)
    t = np.linspace(0.0, 3.0, 37)
    h = 1e-5
    b = spec.basis(t)
    assert b.shape == (3, t.size, 2 * spec.n_harmonics)
    bp, bm = spec.basis(t + h), spec.basis(t - h)
    d1 = (bp[0] - bm[0]) / (2 * h)
    d2 = (bp[1] - bm[1]) / (2 * h)
    np.testing.assert_allclose(b[1], d1, rtol=0, atol=1e-7 * np.abs(b[1]).max())
    np.testing.assert_allclose(b[2], d2, rtol=0, atol=1e-7 * np.abs(b[2]).max())
    # second derivative of the position row, directly
    d2q = (bp[0] - 2 * b[0] + bm[0]) / h**2
    np.testing.assert_allclose(b[2], d2q, rtol=0, atol=1e-3 * np.abs(b[2]).max())


def test_basis_default_times_and_columns():
    b = SPEC.basis()
    assert b.shape == (3, SPEC.n_samples, 2 * K)
    w = SPEC.frequencies
    t = SPEC.times
    np.testing.assert_allclose(b[0][:, :K], np.sin(np.outer(t, w)), atol=1e-15)
    np.testing.assert_allclose(b[0][:, K:], np.cos(np.outer(t, w)), atol=1e-15)


# --------------------------------------------------------------------------------------------
# Amplitudes
# --------------------------------------------------------------------------------------------


def test_amplitudes_shape_mismatch_raises():
    with pytest.raises(ShapeError, match="A and B must both have shape"):
        Amplitudes(np.zeros(3), np.zeros(4))
    with pytest.raises(ShapeError, match="A and B must both have shape"):
        Amplitudes(np.zeros((6, 3)), np.zeros(3))
    with pytest.raises(ShapeError, match="A and B must both have shape"):
        Amplitudes(np.zeros((2, 2, 2)), np.zeros((2, 2, 2)))
    with pytest.raises(ShapeError, match="A and B must both have shape"):
        Amplitudes(np.zeros(0), np.zeros(0))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_amplitudes_nonfinite_raises(bad):
    with pytest.raises(InvalidValueError, match="A contains NaN or inf"):
        Amplitudes(np.array([0.1, bad, 0.0]), np.zeros(3))
    with pytest.raises(InvalidValueError, match="B contains NaN or inf"):
        Amplitudes(np.zeros(3), np.array([0.1, 0.0, bad]))


def test_amplitudes_non_numeric_raises():
    with pytest.raises(InvalidValueError, match="must be numeric"):
        Amplitudes(["a", "b", "c"], np.zeros(3))


def test_amplitudes_are_read_only_and_vector_round_trips(rng):
    amp = random_amplitudes(rng, per_joint=True)
    with pytest.raises(ValueError):
        amp.A[0, 0] = 1.0
    back = Amplitudes.from_vector(amp.vector, K, 6)
    np.testing.assert_array_equal(back.A, amp.A)
    np.testing.assert_array_equal(back.B, amp.B)
    shared = random_amplitudes(rng)
    back = Amplitudes.from_vector(shared.vector, K)
    np.testing.assert_array_equal(back.A, shared.A)
    assert not back.per_joint and amp.per_joint
    with pytest.raises(ShapeError, match=r"amplitude vector must have shape \(36,\)"):
        Amplitudes.from_vector(np.zeros(6), K, 6)


def test_coefficients_layout_and_row_check(rng):
    shared = random_amplitudes(rng)
    coef = shared.coefficients(6)
    assert coef.shape == (2 * K, 6)
    np.testing.assert_array_equal(coef[:, 3], np.concatenate([shared.A, shared.B]))
    pj = random_amplitudes(rng, per_joint=True, n=5)
    with pytest.raises(ShapeError, match="per-joint amplitudes have 5 rows, robot has 6 joints"):
        pj.coefficients(6)


def test_canonical_has_nonnegative_first_a_and_mirrored_flips_a_only(rng):
    for _ in range(20):
        amp = random_amplitudes(rng)
        mir = amp.mirrored()
        np.testing.assert_array_equal(mir.A, -amp.A)
        np.testing.assert_array_equal(mir.B, amp.B)
        for a in (amp, mir):
            c = a.canonical()
            assert c.A[0] >= 0
            np.testing.assert_array_equal(np.abs(c.A), np.abs(amp.A))
            np.testing.assert_array_equal(c.B, amp.B)
        # both members of the mirror pair map to the same canonical representative
        np.testing.assert_array_equal(amp.canonical().A, mir.canonical().A)
    # per joint: decided by the first joint's A_1
    pj = random_amplitudes(rng, per_joint=True)
    neg = Amplitudes(-np.abs(pj.A), pj.B)
    c = neg.canonical()
    assert c.A[0, 0] > 0
    np.testing.assert_array_equal(c.A, np.abs(pj.A))
    np.testing.assert_array_equal(c.B, pj.B)
    # ties broken by the next A_k
    tie = Amplitudes(np.array([0.0, -0.2, 0.1]), np.array([0.1, 0.0, -0.1]))
    np.testing.assert_array_equal(tie.canonical().A, [0.0, 0.2, -0.1])


# --------------------------------------------------------------------------------------------
# FourierTrajectory, eq. (9)-(11)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("per_joint", [False, True])
def test_at_matches_equations_9_to_11(rng, per_joint):
    amp = random_amplitudes(rng, per_joint=per_joint)
    traj = FourierTrajectory(SPEC, Q0, amp)
    t = rng.uniform(0.0, 4.0, 25)
    q, dq, ddq = traj.at(t)
    assert q.shape == dq.shape == ddq.shape == (25, 6)
    a = np.broadcast_to(amp.A, (6, K))
    b = np.broadcast_to(amp.B, (6, K))
    w = SPEC.frequencies
    arg = t[:, None, None] * w  # (T, 1, K)
    q_ref = Q0 + np.sum(a * np.sin(arg) + b * np.cos(arg), axis=-1)
    dq_ref = np.sum(w * (a * np.cos(arg) - b * np.sin(arg)), axis=-1)
    ddq_ref = np.sum(-(w**2) * (a * np.sin(arg) + b * np.cos(arg)), axis=-1)
    np.testing.assert_allclose(q, q_ref, atol=1e-13)
    np.testing.assert_allclose(dq, dq_ref, atol=1e-13)
    np.testing.assert_allclose(ddq, ddq_ref, atol=1e-13)


@pytest.mark.parametrize("per_joint", [False, True])
def test_at_velocity_and_acceleration_are_time_derivatives(rng, per_joint):
    traj = FourierTrajectory(SPEC, Q0, random_amplitudes(rng, per_joint=per_joint))
    t = np.linspace(0.05, 3.95, 41)
    h = 1e-5
    _, dq, ddq = traj.at(t)
    qp, dqp, _ = traj.at(t + h)
    qm, dqm, _ = traj.at(t - h)
    np.testing.assert_allclose(dq, (qp - qm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(ddq, (dqp - dqm) / (2 * h), atol=1e-8)


def test_at_scalar_time_and_samples(rng):
    traj = FourierTrajectory(SPEC, Q0, random_amplitudes(rng))
    q, dq, ddq = traj.at(1.234)
    assert q.shape == dq.shape == ddq.shape == (6,)
    qs = traj.samples()[0]
    assert qs.shape == (100, 6)
    q_ref, _, _ = traj.at(SPEC.times)
    np.testing.assert_array_equal(qs, q_ref)
    # periodic: one period later the state repeats
    np.testing.assert_allclose(traj.at(1.234 + 4.0)[0], q, atol=1e-12)
    np.testing.assert_allclose(traj.at(1.234 + 4.0)[1], dq, atol=1e-12)


def test_q_at_zero_before_projection_is_q0_plus_sum_b(rng):
    amp = random_amplitudes(rng)
    q, dq, _ = FourierTrajectory(SPEC, Q0, amp).at(0.0)
    np.testing.assert_allclose(q, Q0 + amp.B.sum(), atol=1e-14)
    np.testing.assert_allclose(dq, np.sum(SPEC.frequencies * amp.A), atol=1e-14)
    assert abs(amp.B.sum()) > 1e-3  # the test would be vacuous otherwise
    pj = random_amplitudes(rng, per_joint=True)
    q, _, _ = FourierTrajectory(SPEC, Q0, pj).at(0.0)
    np.testing.assert_allclose(q, Q0 + pj.B.sum(axis=1), atol=1e-14)


def test_trajectory_validation(rng):
    amp = random_amplitudes(rng)
    with pytest.raises(ShapeError, match="q0 must have shape"):
        FourierTrajectory(SPEC, np.zeros((2, 3)), amp)
    with pytest.raises(InvalidValueError, match="q0 contains NaN"):
        FourierTrajectory(SPEC, np.array([0.0, np.nan, 0, 0, 0, 0]), amp)
    with pytest.raises(ShapeError, match="amplitudes have K=3, spec has K=4"):
        FourierTrajectory(TrajectorySpec(n_harmonics=4), Q0, amp)
    with pytest.raises(ShapeError, match="per-joint amplitudes have 5 rows"):
        FourierTrajectory(SPEC, Q0, random_amplitudes(rng, per_joint=True, n=5))
    with pytest.raises(InvalidValueError, match="t contains NaN"):
        FourierTrajectory(SPEC, Q0, amp).at(np.nan)


@pytest.mark.parametrize("rate", [25.0, 100.0, 12.5, 500.0])
def test_resample_spacing_and_end(rng, ur5e, rate):
    amp = project(random_amplitudes(rng), SPEC, joint_bounds(ur5e, Q0, Limits()))
    traj = FourierTrajectory(SPEC, Q0, amp)
    t, q, dq, ddq = traj.resample(rate)
    n = round(4.0 * rate)
    assert t.shape == (n + 1,)
    assert q.shape == dq.shape == ddq.shape == (n + 1, 6)
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(SPEC.duration, abs=1e-12)
    np.testing.assert_allclose(np.diff(t), 1.0 / rate, rtol=1e-12)
    # the stream ends back at rest in q0
    np.testing.assert_allclose(q[-1], Q0, atol=1e-12)
    np.testing.assert_allclose(dq[-1], 0.0, atol=1e-12)
    np.testing.assert_allclose(q, traj.at(t)[0], atol=0)


def test_reversed_is_the_motion_backwards_and_a_round_trip_is_seamless(rng, ur5e):
    amp = project(random_amplitudes(rng, per_joint=True), SPEC, joint_bounds(ur5e, Q0, Limits()))
    traj = FourierTrajectory(SPEC, Q0, amp)
    back = traj.reversed()
    t = np.linspace(0.0, SPEC.duration, 37)
    q, dq, ddq = traj.at(SPEC.duration - t)
    qb, dqb, ddqb = back.at(t)
    np.testing.assert_allclose(qb, q, atol=1e-12)
    np.testing.assert_allclose(dqb, -dq, atol=1e-12)
    np.testing.assert_allclose(ddqb, ddq, atol=1e-12)
    times, q, dq, ddq = traj.resample(500.0, round_trip=True)
    assert times.shape == (4001,) and times[-1] == pytest.approx(2 * SPEC.duration, abs=1e-12)
    np.testing.assert_allclose(q[:2000], traj.at(times[:2000])[0], atol=0)
    np.testing.assert_allclose(q[2000:], back.at(times[2000:] - SPEC.duration)[0], atol=1e-12)
    for x in (q, dq, ddq):  # no jump where the two meet, and back at rest in q0 at the end
        assert np.max(np.abs(np.diff(x[1995:2005], axis=0))) <= 1.01 * np.max(
            np.abs(np.diff(x, axis=0))
        )
    np.testing.assert_allclose(q[-1], Q0, atol=1e-12)
    np.testing.assert_allclose(dq[-1], 0.0, atol=1e-12)


@pytest.mark.parametrize("rate", [0.0, -5.0, np.nan, np.inf])
def test_resample_rejects_bad_rate(rng, rate):
    traj = FourierTrajectory(SPEC, Q0, random_amplitudes(rng))
    with pytest.raises(InvalidValueError, match="rate must be positive"):
        traj.resample(rate)


# --------------------------------------------------------------------------------------------
# Projection (Remark 2)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["paper", "euclidean"])
@pytest.mark.parametrize("per_joint", [False, True])
def test_projection_gives_q0_and_rest_at_t0(rng, ur5e, method, per_joint):
    bounds = joint_bounds(ur5e, Q0, Limits())
    for _ in range(5):
        raw = random_amplitudes(rng, per_joint=per_joint)
        amp = project(raw, SPEC, bounds, method=method)
        q, dq, _ = FourierTrajectory(SPEC, Q0, amp).at(0.0)
        np.testing.assert_allclose(q, Q0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dq, 0.0, rtol=0, atol=1e-12)
        assert constraint_violation(amp, SPEC, bounds) <= 1e-12
        # the raw amplitudes did not already satisfy (17)-(18)
        q_raw, dq_raw, _ = FourierTrajectory(SPEC, Q0, raw).at(0.0)
        assert np.max(np.abs(q_raw - Q0)) + np.max(np.abs(dq_raw)) > 1e-3


@pytest.mark.parametrize("method", ["paper", "euclidean"])
@pytest.mark.parametrize("per_joint", [False, True])
def test_projection_with_zero_initial_acceleration(rng, ur5e, method, per_joint):
    bounds = joint_bounds(ur5e, Q0, Limits(zero_initial_acceleration=True))
    for _ in range(5):
        amp = project(random_amplitudes(rng, per_joint=per_joint), SPEC, bounds, method=method)
        q, dq, ddq = FourierTrajectory(SPEC, Q0, amp).at(0.0)
        np.testing.assert_allclose(q, Q0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dq, 0.0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ddq, 0.0, rtol=0, atol=1e-12)
        assert bounds.zero_initial_acceleration
        assert constraint_violation(amp, SPEC, bounds) <= 1e-12


@pytest.mark.parametrize("per_joint", [False, True])
def test_paper_projection_is_the_formula_of_remark_2(rng, per_joint):
    k = np.arange(1, K + 1, dtype=float)
    for _ in range(5):
        raw = random_amplitudes(rng, per_joint=per_joint)
        got = project(raw, SPEC, None, "paper")
        a, b = raw.A, raw.B
        a_ref = a - (a @ k)[..., None] / k.sum()
        b_ref = b - b.mean(axis=-1, keepdims=True)
        np.testing.assert_allclose(got.A, a_ref, atol=1e-15)
        np.testing.assert_allclose(got.B, b_ref, atol=1e-15)
    # with a spec of K = 5 too (sum k = 15)
    spec5 = TrajectorySpec(n_harmonics=5)
    raw = random_amplitudes(rng, k=5)
    got = project(raw, spec5, None, "paper")
    np.testing.assert_allclose(got.A, raw.A - np.dot(raw.A, np.arange(1, 6)) / 15.0, atol=1e-15)
    np.testing.assert_allclose(got.B, raw.B - raw.B.mean(), atol=1e-15)


@pytest.mark.parametrize("zia", [False, True])
@pytest.mark.parametrize("per_joint", [False, True])
def test_euclidean_projection_is_minimum_norm_and_idempotent(rng, zia, per_joint):
    e = equality_matrix(SPEC, zia)
    for _ in range(10):
        raw = random_amplitudes(rng, per_joint=per_joint)
        euc = project(raw, SPEC, None, "euclidean", zero_initial_acceleration=zia)
        x_raw = np.concatenate([raw.A, raw.B], axis=-1)
        x_euc = np.concatenate([euc.A, euc.B], axis=-1)
        np.testing.assert_allclose(x_euc @ e.T, 0.0, atol=1e-13)
        # optimality: the correction is orthogonal to the feasible subspace (lies in row(E))
        corr = np.atleast_2d(x_raw - x_euc)
        resid = corr - (corr @ np.linalg.pinv(e)) @ e
        np.testing.assert_allclose(resid, 0.0, atol=1e-13)
        if not zia:
            pap = project(raw, SPEC, None, "paper")
            x_pap = np.concatenate([pap.A, pap.B], axis=-1)
            n_euc = np.linalg.norm(x_raw - x_euc, axis=-1)
            n_pap = np.linalg.norm(x_raw - x_pap, axis=-1)
            assert np.all(n_euc <= n_pap + 1e-14)
        # idempotent, and leaves a feasible point alone
        twice = project(euc, SPEC, None, "euclidean", zero_initial_acceleration=zia)
        np.testing.assert_allclose(twice.A, euc.A, atol=1e-14)
        np.testing.assert_allclose(twice.B, euc.B, atol=1e-14)
    # strictly smaller for at least a typical point: the paper's correction is not orthogonal
    raw = Amplitudes(np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    euc = project(raw, SPEC, None, "euclidean")
    pap = project(raw, SPEC, None, "paper")
    assert np.linalg.norm(raw.vector - euc.vector) < np.linalg.norm(raw.vector - pap.vector) - 1e-6


def test_paper_projection_is_idempotent(rng):
    once = project(random_amplitudes(rng), SPEC, None, "paper")
    twice = project(once, SPEC, None, "paper")
    np.testing.assert_allclose(twice.vector, once.vector, atol=1e-15)


def test_unknown_projection_method_is_an_excite_error(rng):
    with pytest.raises(ExciteError, match="unknown projection method"):
        project(random_amplitudes(rng), SPEC, None, "bogus")  # type: ignore[arg-type]


def test_unknown_projection_method_raises_value_error(rng):
    with pytest.raises(ValueError, match="unknown projection method 'bogus'"):
        project(random_amplitudes(rng), SPEC, None, "bogus")  # type: ignore[arg-type]


@pytest.mark.parametrize("factor", [0.01, 1.0, 50.0])
@pytest.mark.parametrize("per_joint", [False, True])
def test_projection_scaling_makes_tightest_constraint_active(rng, ur5e, factor, per_joint):
    paper = Limits(dq_max=2.0, zero_initial_acceleration=False)  # (17)-(18) only: shape kept
    bounds = joint_bounds(ur5e, Q0, paper)
    raw = project(random_amplitudes(rng, per_joint=per_joint, scale=factor), SPEC, None)
    before = conservative_bounds_used(raw, SPEC, 6) / bounds.stacked()
    scaled = project(raw, SPEC, bounds)
    after = conservative_bounds_used(scaled, SPEC, 6) / bounds.stacked()
    assert np.max(after) == pytest.approx(1.0, abs=1e-12)
    # one uniform factor: the shape of the motion is kept
    s = np.max(after) / np.max(before)
    np.testing.assert_allclose(scaled.A, s * raw.A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(scaled.B, s * raw.B, rtol=1e-12, atol=1e-15)
    if factor == 0.01:
        assert np.max(before) < 1 and s > 1  # scaled up
    if factor == 50.0:
        assert np.max(before) > 1 and s < 1  # scaled down


def test_projection_scaling_allow_up_false_and_zero_amplitudes(rng, ur5e):
    bounds = joint_bounds(ur5e, Q0, Limits.paper())
    small = project(random_amplitudes(rng, scale=1e-3), SPEC, None)
    kept = project(small, SPEC, bounds, allow_up=False)
    np.testing.assert_allclose(kept.vector, small.vector, rtol=0, atol=1e-16)
    big = project(random_amplitudes(rng, scale=10.0), SPEC, None)
    down = project(big, SPEC, bounds, allow_up=False)
    ratio = conservative_bounds_used(down, SPEC, 6) / bounds.stacked()
    assert np.max(ratio) == pytest.approx(1.0, abs=1e-12)
    zero = Amplitudes(np.zeros(K), np.zeros(K))
    out = project(zero, SPEC, bounds)
    np.testing.assert_array_equal(out.vector, 0.0)
    assert np.all(np.isfinite(out.vector))


def test_projection_uses_the_range_bound_when_it_is_tightest(rng, ur5e):
    # a tiny q range makes (14) the active constraint, a tiny acceleration bound makes (16) active
    cases = ((Limits(q_range=0.01), 0), (Limits(ddq_max=0.05), 2), (Limits(dq_max=0.02), 1))
    for limits, row in cases:
        bounds = joint_bounds(ur5e, Q0, limits)
        amp = project(random_amplitudes(rng), SPEC, bounds)
        ratio = conservative_bounds_used(amp, SPEC, 6) / bounds.stacked()
        assert np.max(ratio[row]) == pytest.approx(1.0, abs=1e-12)


# --------------------------------------------------------------------------------------------
# Conservative bounds vs true peaks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("per_joint", [False, True])
def test_peak_motion_within_conservative_bounds(rng, ur5e, per_joint):
    limits = Limits(dq_max=1.5)
    for trial in range(10):
        q0 = rng.uniform(-np.pi / 4, np.pi / 4, 6)
        bounds = joint_bounds(ur5e, q0, limits)
        raw = random_amplitudes(rng, per_joint=per_joint)
        amp = project(raw, SPEC, bounds, method="euclidean" if trial % 2 else "paper")
        traj = FourierTrajectory(SPEC, q0, amp)
        peak = peak_motion(traj)
        used = conservative_bounds_used(amp, SPEC, 6)
        tol = 1e-12
        # true peaks <= the conservative left-hand sides of (14)-(16) <= the bounds
        assert np.all(peak.q_offset <= used[0] + tol)
        assert np.all(peak.dq <= used[1] + tol)
        assert np.all(peak.ddq <= used[2] + tol)
        assert np.all(peak.q_offset <= bounds.q_range + tol)
        assert np.all(peak.dq <= bounds.dq_max + tol)
        assert np.all(peak.ddq <= bounds.ddq_max + tol)
        # and the dense grid really is denser than the samples and finds the motion
        q, dq, _ = traj.samples()
        assert np.all(np.max(np.abs(q - q0), axis=0) <= peak.q_offset + 1e-15)
        assert np.all(np.max(np.abs(dq), axis=0) <= peak.dq + 1e-15)
        assert np.all(peak.ddq > 0)


def test_peak_motion_exact_for_single_harmonic():
    # one harmonic: |A sin + B cos| peaks at exactly sqrt(A^2 + B^2), so the bound is tight
    amp = Amplitudes(np.array([0.3, 0.0, 0.0]), np.array([0.4, 0.0, 0.0]))
    peak = peak_motion(FourierTrajectory(SPEC, Q0, amp), oversample=200)
    w = SPEC.omega_f
    np.testing.assert_allclose(peak.q_offset, 0.5, rtol=1e-5)
    np.testing.assert_allclose(peak.dq, 0.5 * w, rtol=1e-5)
    np.testing.assert_allclose(peak.ddq, 0.5 * w**2, rtol=1e-5)


def test_constraint_violation_detects_each_constraint(ur5e):
    bounds = joint_bounds(ur5e, Q0, Limits.paper())
    ok = project(Amplitudes(np.array([0.2, -0.1, 0.0]), np.array([0.1, 0.05, -0.15])), SPEC, bounds)
    assert constraint_violation(ok, SPEC, bounds) <= 1e-12
    too_big = Amplitudes(ok.A * 1.1, ok.B * 1.1)
    assert constraint_violation(too_big, SPEC, bounds) > 1e-3
    moved = Amplitudes(ok.A * 0.5, ok.B * 0.5 + np.array([0.01, 0.0, 0.0]))  # violates (17) only
    assert constraint_violation(moved, SPEC, bounds) == pytest.approx(0.01, abs=1e-12)
    turned = Amplitudes(ok.A * 0.5 + np.array([0.01, 0.0, 0.0]), ok.B * 0.5)  # violates (18) only
    assert constraint_violation(turned, SPEC, bounds) == pytest.approx(0.01, abs=1e-12)
    # ddq(0) = 0 is only checked when asked for
    assert constraint_violation(ok, SPEC, replace(bounds, zero_initial_acceleration=True)) > 1e-4


# --------------------------------------------------------------------------------------------
# Limits and joint_bounds
# --------------------------------------------------------------------------------------------


def test_limits_defaults_are_table_one_with_a_smooth_start_and_torque_limits(ur5e, puma560):
    lim = Limits()
    assert lim.q_range == pytest.approx(np.pi / 4)
    assert lim.dq_max == np.inf
    assert lim.ddq_max == 4.0
    assert lim.use_robot_limits and lim.zero_initial_acceleration and lim.torque_limits
    assert lim.max_payload is None and lim.payload_radius == 0.1
    assert lim.setting == "default"
    assert lim.payload_mass(ur5e) == 5.0 and lim.torque_note(ur5e) is None  # rated payload
    assert Limits(max_payload=2.5).payload_mass(ur5e) == 2.5
    assert Limits(max_payload=2.5).setting == "custom"
    # no effort limits (the PUMA 560's are not published): not checked, and the note says so
    assert lim.payload_mass(puma560) is None
    assert "no effort limits" in lim.torque_note(puma560)
    paper = Limits.paper()
    assert paper.setting == "paper" and not paper.zero_initial_acceleration
    assert not paper.torque_limits and paper.payload_mass(ur5e) is None
    assert paper.torque_note(ur5e) is None  # switched off on purpose: no note
    assert Limits.from_dict(paper.to_dict()) == paper
    assert Limits.from_dict(lim.to_dict()) == lim


def test_limits_of_an_earlier_version_read_as_what_they_meant(ur5e):
    """Data sets and model files made before torque limits were a constraint (the shipped
    model among them) record 'torque_payload_mass'; they read as the paper setting, or as
    torque limits with that mass."""
    old = LIMITS_BEFORE_TORQUE_CONSTRAINTS
    assert Limits.from_dict(old) == Limits.paper()
    heavy = Limits.from_dict({**old, "torque_payload_mass": 3.0, "torque_payload_radius": 0.2})
    assert heavy.torque_limits and heavy.max_payload == 3.0 and heavy.payload_radius == 0.2
    assert heavy.payload_mass(ur5e) == 3.0 and not heavy.zero_initial_acceleration


@pytest.mark.parametrize(
    "kwargs",
    [
        {"q_range": 0.0},
        {"q_range": -0.1},
        {"dq_max": 0.0},
        {"ddq_max": -4.0},
        {"ddq_max": np.nan},
        {"q_range": [0.1, 0.2, -0.1, 0.1, 0.1, 0.1]},
        {"q_range": np.ones((2, 3))},
    ],
)
def test_limits_reject_nonpositive_values(kwargs):
    name = next(iter(kwargs))
    with pytest.raises(InvalidValueError, match=f"{name} must be positive"):
        Limits(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"max_payload": -1.0}, "max_payload must be a mass >= 0 kg"),
        ({"max_payload": np.nan}, "max_payload must be a mass >= 0 kg"),
        ({"max_payload": True}, "max_payload must be a mass >= 0 kg"),
        ({"payload_radius": -0.1}, "payload_radius must be >= 0 m"),
        ({"torque_limits": "yes"}, "torque_limits must be True or False"),
    ],
)
def test_limits_reject_bad_safety_settings(kwargs, match):
    with pytest.raises(InvalidValueError, match=match):
        Limits(**kwargs)


def test_joint_bounds_uses_limits_and_robot_limits(ur5e):
    b = joint_bounds(ur5e, Q0, Limits())
    np.testing.assert_allclose(b.q_range, np.pi / 4)
    np.testing.assert_allclose(b.dq_max, ur5e.dq_max)  # pi rad/s from the robot, limits has none
    np.testing.assert_allclose(b.ddq_max, 4.0)
    b = joint_bounds(ur5e, Q0, Limits(use_robot_limits=False))
    assert np.all(np.isinf(b.dq_max))
    per = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    b = joint_bounds(ur5e, Q0, Limits(q_range=per, ddq_max=2.0 * per))
    np.testing.assert_allclose(b.q_range, per)
    np.testing.assert_allclose(b.ddq_max, 2.0 * per)
    assert b.stacked().shape == (3, 6)


def test_joint_bounds_near_a_limit_tightens_range(ur5e):
    q0 = Q0.copy()
    q0[2] = np.pi - 0.3  # elbow (joint 3) limit is pi
    b = joint_bounds(ur5e, q0, Limits())
    assert b.q_range[2] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(np.delete(b.q_range, 2), np.pi / 4)
    q0[2] = -np.pi + 0.05
    assert joint_bounds(ur5e, q0, Limits()).q_range[2] == pytest.approx(0.05, abs=1e-12)
    # without robot limits the range is not tightened
    free = joint_bounds(ur5e, q0, Limits(use_robot_limits=False))
    assert free.q_range[2] == pytest.approx(np.pi / 4)


def test_joint_bounds_q0_outside_limits_names_the_joint(ur5e):
    q0 = Q0.copy()
    q0[2] = 4.0
    match = r"q0\[2\] = 4 is outside joint 'joint3' limits"
    with pytest.raises(InfeasibleLimitsError, match=match):
        joint_bounds(ur5e, q0, Limits())
    q0 = Q0.copy()
    q0[2] = np.pi  # on the limit: no room to move
    with pytest.raises(InfeasibleLimitsError, match="joint 'joint3' has no room to move"):
        joint_bounds(ur5e, q0, Limits())


def test_joint_bounds_bad_q0(ur5e):
    with pytest.raises(ShapeError, match=r"q0 must have shape \(6,\)"):
        joint_bounds(ur5e, np.zeros(5), Limits())
    with pytest.raises(ShapeError, match="q0 must have shape"):
        joint_bounds(ur5e, np.zeros((6, 1)), Limits())
    with pytest.raises(InvalidValueError, match="q0 contains NaN"):
        joint_bounds(ur5e, np.array([0.0, np.nan, 0, 0, 0, 0]), Limits())
    with pytest.raises(
        ShapeError, match=r"limits.q_range \(--q-range\) must be one value or one per joint \(6\)"
    ):
        joint_bounds(ur5e, Q0, Limits(q_range=np.ones(4)))


def _remark2_reference(x, spec, groups, bounds, method, allow_up):
    """Remark 2 in plain numpy, written from the formulas: per group, the paper's (weighted) mean
    subtraction or the orthogonal projection onto E [A; B] = 0, then one factor for all."""
    k = spec.n_harmonics
    p = groups * k
    a, b = x[:p].reshape(groups, k), x[p:].reshape(groups, k)
    if method == "euclidean" or bounds.zero_initial_acceleration:
        e = equality_matrix(spec, bounds.zero_initial_acceleration)
        ab = np.concatenate([a, b], axis=1)
        ab = ab - (ab @ e.T) @ np.linalg.solve(e @ e.T, e)
        a, b = ab[:, :k], ab[:, k:]
    else:
        kk = np.arange(1, k + 1)
        a = a - (a @ kk)[:, None] / kk.sum()
        b = b - b.mean(axis=1, keepdims=True)
    used = constraint_weights(spec) @ np.hypot(a, b).T  # (3, groups)
    stacked = bounds.stacked()
    rhs = stacked if groups > 1 else stacked.min(axis=1, keepdims=True)
    scale = np.min(rhs / used)
    if not allow_up:
        scale = min(scale, 1.0)
    return scale * np.concatenate([a.ravel(), b.ravel()])


@pytest.mark.parametrize("per_joint", [False, True])
@pytest.mark.parametrize("zero_acc", [False, True])
@pytest.mark.parametrize("method", ["paper", "euclidean"])
@pytest.mark.parametrize("allow_up", [False, True])
def test_batched_projection_matches_the_formulas(ur5e, per_joint, zero_acc, method, allow_up):
    """The one compiled Remark 2 (FeasibleSet.project, used by the solver, the dataset and the
    planner) against the formulas in numpy, on a batch."""
    limits = Limits(zero_initial_acceleration=zero_acc, dq_max=1.5)
    feasible = FeasibleSet(ur5e, SPEC, limits, per_joint)
    bounds = feasible.bounds(Q0)
    groups = 6 if per_joint else 1
    xs = (
        np.random.default_rng(8).normal(size=(7, 2 * K * groups))
        * np.geomspace(0.01, 10, 7)[:, None]
    )
    got = feasible.project(xs, bounds, method, allow_up)
    for x, g in zip(xs, got, strict=True):
        want = _remark2_reference(x, SPEC, groups, bounds, method, allow_up)
        np.testing.assert_allclose(g, want, rtol=1e-12, atol=1e-15)
        assert constraint_violation(feasible.amplitudes(g), SPEC, bounds) <= 1e-12
    np.testing.assert_array_equal(feasible.project(xs[0], bounds, method, allow_up), got[0])


def test_feasible_set_rows_are_the_constraints(ur5e):
    """The SLSQP rows of (14)-(16) and (17)-(18) say the same as constraint_violation."""
    feasible = FeasibleSet(ur5e, SPEC, Limits(zero_initial_acceleration=True), per_joint=True)
    bounds = feasible.bounds(Q0)
    x = feasible.project(np.random.default_rng(3).normal(size=feasible.n_variables), bounds)
    rows, rhs, names = feasible.inequalities(bounds)
    assert len(names) == rows.shape[0] == 18 and names[0] == "range (14) joint 1"
    used = rows @ feasible.radii(x)
    assert np.max(used - rhs) == pytest.approx(0.0, abs=1e-12)  # scaled onto the boundary
    np.testing.assert_allclose(feasible.equalities() @ x, 0.0, atol=1e-13)
    assert feasible.equalities().shape == (18, feasible.n_variables)
