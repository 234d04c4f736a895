"""A real arm's logs, misused: wrong units, signs, joint order, time stamps and file contents.
Each is a one-line excite error naming the column or joint and a likely cause, or a warning
saying what was assumed; never a traceback or a silently wrong estimate. Good, noisy logs
(friction, absolute or heavy noise, no noise model) pass every check."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from excite.estimation import (
    NoiseModel,
    estimate_from_logs,
    read_log,
    simulate_torques,
    write_log,
)
from excite.exceptions import InvalidValueError, LogError
from excite.rigid_body import InertialParameters

BOX = InertialParameters.box(2.0, [0.10, 0.08, 0.12], com=[0.01, -0.02, 0.06])
RATE = 100.0  # Hz
PERIOD = 10.0  # s: the motion repeats, so a log of positions only is differentiated exactly


def _multisine(t):
    """(t, q, dq, ddq) of a multi-sine of period PERIOD at times t (T,), within the ur5e's
    limits and exciting enough to identify the payload."""
    q0 = np.array([0.1, -1.2, 1.0, -1.2, 0.3, 0.0])
    amplitude = 0.5 * np.array([0.8, 0.4, 0.6, 0.9, 0.8, 1.0])[:, None]
    harmonics = np.array([[1, 3], [2, 3], [1, 4], [2, 5], [3, 1], [4, 2]])
    w = 2 * np.pi / PERIOD * harmonics
    arg = t[:, None, None] * w + 0.7 * np.arange(12).reshape(6, 2)  # (T, 6, 2)
    q = q0 + (amplitude * np.sin(arg)).sum(axis=2)
    dq = (amplitude * w * np.cos(arg)).sum(axis=2)
    ddq = -(amplitude * w**2 * np.sin(arg)).sum(axis=2)
    return t, q, dq, ddq


@pytest.fixture(scope="module")
def motion():
    """(t, q, dq, ddq), (1000,) and (1000, 6): one period at RATE."""
    return _multisine(np.arange(round(PERIOD * RATE)) / RATE)


PAPER = NoiseModel("paper", 0.01)


def _log(tmp_path, ur5e, motion, name="run.csv", noise=PAPER, seed=0, **kw):
    """A simulated log of ``motion`` with BOX; ``kw`` replaces any of t, q, dq, ddq, tau (dq
    and ddq None: a log of positions only)."""
    t, q, dq, ddq = motion
    cols = {"t": t, "q": q, "dq": dq, "ddq": ddq}
    cols["tau"] = simulate_torques(ur5e, BOX, q, dq, ddq, noise, rng=seed).measured
    cols.update(kw)
    return write_log(tmp_path / name, **cols)


def _tau(ur5e, motion, seed=0):
    """The torques (T, n), N m, of a noisy run of ``motion`` with BOX."""
    _, q, dq, ddq = motion
    return simulate_torques(ur5e, BOX, q, dq, ddq, PAPER, rng=seed).measured


# -- good logs pass -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("noise", "kwargs"),
    [
        (NoiseModel("paper", 0.03), {}),
        (NoiseModel("paper", 0.01), {"noise": "none"}),  # an unweighted fit sees the wrist little
        (NoiseModel("absolute", 0.3), {}),
        (NoiseModel("load", 0.05), {}),
    ],
    ids=["paper-3%", "unweighted", "absolute", "load"],
)
@pytest.mark.parametrize("positions_only", [False, True], ids=["dq", "q-only"])
def test_a_good_noisy_log_passes_the_checks(tmp_path, ur5e, motion, noise, kwargs, positions_only):
    extra = {"dq": None, "ddq": None} if positions_only else {}
    log = _log(tmp_path, ur5e, motion, noise=noise, seed=3, **extra)
    result = estimate_from_logs(ur5e, log, **kwargs)
    assert result.estimate.payload.mass == pytest.approx(2.0, rel=0.05)


def test_unmodelled_friction_is_no_unit_error(tmp_path, ur5e, motion):
    dq = motion[2]
    tau = _tau(ur5e, motion) + 0.8 * dq + 1.5 * np.tanh(dq / 0.01)  # N m s/rad, N m
    result = estimate_from_logs(ur5e, _log(tmp_path, ur5e, motion, tau=tau))
    assert any("do not fit the model" in w for w in result.warnings)  # said, not refused


# -- torque units, signs and order ------------------------------------------------------------


@pytest.mark.parametrize(
    ("factor", "needle"),
    [
        (1e-3, r"the torques are 0.00(1|09\d*) times those of the link model of ur5e .*kN m"),
        ([0.12, 0.08, 0.1, 0.15, 0.2, 0.18], r"the torques are 0.\d+ times .*motor currents"),
        (
            [1, 1, 0.1, 1, 1, 1],
            r"tau3 is 0.(1|09\d*) times the torque fitted for it .*motor current",
        ),
        ([1, -1, 1, 1, 1, 1], r"tau2 is -(1|0.9\d*) times .*signs"),
        ([1, 1, 1, -1, 1, 1], r"tau4 is -(1|0.9\d*) times .*signs"),
        ([1, 1, 1, 0.01, 1, 1], r"tau4 is 0.0(1|09\d*) times .*before the gear"),
    ],
    ids=["kNm", "currents", "one-gain", "sign-j2", "sign-j4", "gear"],
)
def test_torques_on_another_scale_or_sign_are_refused(tmp_path, ur5e, motion, factor, needle):
    tau = _tau(ur5e, motion) * np.asarray(factor)
    for extra in ({}, {"dq": None, "ddq": None}):
        log = _log(tmp_path, ur5e, motion, tau=tau, **extra)
        with pytest.raises(LogError, match=needle) as info:
            estimate_from_logs(ur5e, log)
        assert "\n" not in str(info.value)


def test_torques_in_mNm_are_refused_by_the_torque_limits(tmp_path, ur5e, motion):
    log = _log(tmp_path, ur5e, motion, tau=_tau(ur5e, motion) * 1e3)
    with pytest.raises(LogError, match=r"tau\d reaches .* torque limit .*mN m"):
        estimate_from_logs(ur5e, log)


def test_a_torque_glitch_over_the_limit_is_named(tmp_path, ur5e, motion):
    tau = _tau(ur5e, motion)
    tau[300, 1] = 1e4
    with pytest.raises(LogError, match=r"tau2 reaches 1e\+04.*a glitch in 1 of 1000 samples"):
        estimate_from_logs(ur5e, _log(tmp_path, ur5e, motion, tau=tau))


def test_joints_in_another_order_are_refused(tmp_path, ur5e, motion):
    tau = _tau(ur5e, motion)[:, [0, 2, 1, 3, 4, 5]]
    with pytest.raises(
        LogError,
        match=r"tau2 is 1 times the torque fitted for joint 3, tau3 is (1|0.99\d) times .*joint 2 .*joint order",
    ):
        estimate_from_logs(ur5e, _log(tmp_path, ur5e, motion, tau=tau))


def test_a_baseline_in_other_units_is_refused(tmp_path, ur5e, motion):
    t, q, dq, ddq = motion
    empty = InertialParameters.point_mass(0.0, [0.0, 0.0, 0.0])
    base_tau = simulate_torques(ur5e, empty, q, dq, ddq, PAPER, rng=1)
    base = write_log(tmp_path / "base.csv", t, q, base_tau.measured * 1e-3, dq, ddq)
    with pytest.raises(
        LogError, match=r"the torques are (99\d|1e\+03) times those of the baseline log"
    ):
        estimate_from_logs(ur5e, _log(tmp_path, ur5e, motion), baseline=base)


def test_both_logs_in_mn_m_on_an_arm_without_limits_or_rated_payload_warn(tmp_path, ur5e, motion):
    """A baseline cancels the scale of the torques, and without torque limits or a rated payload
    nothing else tells their unit: logs in mN m gave a 2000 kg payload without a word. An
    estimate heavier than the arm itself is said to be implausible, naming the units."""
    from dataclasses import replace

    arm = replace(ur5e, tau_max=np.full(6, np.inf), rated_payload=float("nan"))
    t, q, dq, ddq = motion
    empty = InertialParameters.point_mass(0.0, [0.0, 0.0, 0.0])
    base_tau = simulate_torques(arm, empty, q, dq, ddq, PAPER, rng=1).measured
    base = write_log(tmp_path / "base.csv", t, q, base_tau * 1e3, dq, ddq)
    run = _log(tmp_path, arm, motion, tau=_tau(arm, motion) * 1e3)
    result = estimate_from_logs(arm, run, baseline=base)
    assert result.estimate.payload.mass == pytest.approx(2000.0, rel=0.05)
    assert any("more than the arm's own 17.7 kg" in w and "mN m" in w for w in result.warnings)
    good = estimate_from_logs(arm, _log(tmp_path, arm, motion, name="good.csv"))
    assert not any("arm's own" in w for w in good.warnings)


def test_one_joint_in_degrees_within_its_limits_is_refused(tmp_path, ur5e, motion):
    """Joint 1 moving +-2 degrees about 0, logged in degrees: inside the limits and slow
    enough for the velocity check; its torque, 60 times too small for the motion logged,
    tells."""
    t, q, dq, ddq = (x.copy() for x in motion)
    q[:, 0] = 0.05 * (q[:, 0] - q[:, 0].mean())
    dq[:, 0] *= 0.05
    ddq[:, 0] *= 0.05
    tau = simulate_torques(ur5e, BOX, q, dq, ddq, PAPER, rng=0).measured
    q[:, 0] = np.degrees(q[:, 0])
    log = write_log(tmp_path / "deg.csv", t, q, tau)
    with pytest.raises(LogError, match=r"tau1 is 0.0\d+ times .*in rad .*not degrees"):
        estimate_from_logs(ur5e, log)


def test_positions_over_a_wrong_time_scale_are_refused(tmp_path, ur5e, motion):
    """A log of positions only whose t runs at twice the samples' rate: the derivatives are
    off, which only the torques can tell."""
    t = motion[0]
    log = _log(tmp_path, ur5e, motion, t=2 * t, dq=None, ddq=None)
    with pytest.raises(LogError, match=r"times the torque fitted.*t's rate"):
        estimate_from_logs(ur5e, log)


# -- time ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(("factor", "unit"), [(1e6, "us"), (1e9, "ns")])
def test_time_in_us_or_ns_is_named(tmp_path, ur5e, motion, factor, unit):
    log = _log(tmp_path, ur5e, motion, t=motion[0] * factor)
    with pytest.raises(LogError, match=rf"is t in {unit} \(100 Hz\)"):
        estimate_from_logs(ur5e, log)


def test_unix_time_with_too_few_digits_is_named(tmp_path, ur5e, motion):
    path = _log(tmp_path, ur5e, motion, t=motion[0] + 1.7e9)  # 12 digits: 0.01 s resolution
    text = path.read_text().splitlines()
    rounded = [f"{float(line.split(',', 1)[0]):.10g},{line.split(',', 1)[1]}" for line in text[1:]]
    path.write_text("\n".join([text[0], *rounded]) + "\n")  # as a logger writing 10 digits
    with pytest.raises(LogError, match=r"t repeats at row \d+ .*too few digits"):
        read_log(path)


def test_a_gap_says_where_samples_were_dropped(tmp_path, ur5e, motion):
    keep = np.r_[0:400, 500:1000]  # 1 s dropped
    t, q, dq, ddq = (x[keep] for x in motion)
    log = write_log(tmp_path / "gap.csv", t, q, _tau(ur5e, motion)[keep], dq, ddq)
    with pytest.raises(LogError, match=r"a gap of 1.01 s after row 400 .*separate logs"):
        read_log(log)


def test_time_stamps_rounded_to_ms_are_taken_as_evenly_spaced(tmp_path, ur5e):
    """300 Hz samples stamped in whole ms (steps of 3 and 4 ms): a warning, the even grid, the
    payload."""
    rate = 300.0
    t, q, dq, ddq = _multisine(np.arange(round(PERIOD * rate)) / rate)
    tau = simulate_torques(ur5e, BOX, q, dq, ddq, PAPER, rng=0).measured
    log = write_log(tmp_path / "ms.csv", np.round(t, 3), q, tau, dq, ddq)
    with pytest.warns(
        UserWarning, match=r"time stamps jitter by up to 10% .* evenly spaced at 300 Hz"
    ):
        run = read_log(log)
    np.testing.assert_allclose(np.diff(run.t), 1 / rate, rtol=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # recorded in the result, not re-raised
        result = estimate_from_logs(ur5e, log)
    assert any("jitter" in w for w in result.warnings)
    assert result.estimate.payload.mass == pytest.approx(2.0, rel=0.01)


# -- file contents ------------------------------------------------------------------------------


@pytest.mark.parametrize("column", ["q3", "tau2"])
@pytest.mark.parametrize("positions_only", [False, True], ids=["dq", "q-only"])
def test_a_huge_value_is_named_not_a_numpy_error(tmp_path, ur5e, motion, column, positions_only):
    path = _log(tmp_path, ur5e, motion, **({"dq": None, "ddq": None} if positions_only else {}))
    lines = path.read_text().splitlines()
    k = lines[0].split(",").index(column)
    cells = lines[301].split(",")
    cells[k] = "1e300"
    lines[301] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=rf"{column} is 1e\+300 in data row 301, beyond"):
        estimate_from_logs(ur5e, path)


def test_a_nan_names_its_column(tmp_path, ur5e, motion):
    q = motion[1].copy()
    path = _log(tmp_path, ur5e, motion, q=q)
    lines = path.read_text().splitlines()
    cells = lines[8].split(",")
    cells[5] = "nan"
    lines[8] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=r"NaN or inf in data row 8 \(column q5\)"):
        read_log(path)


def test_an_arm_at_rest_with_encoder_noise_is_estimated_as_far_as_it_can_be(tmp_path, ur5e):
    """Positions only, the arm still, its encoders' noise the only motion: no frequency stands
    above the noise, so no derivative (it was an IndexError)."""
    t = np.arange(1000) / RATE
    q = np.tile([0.1, -1.2, 1.0, -1.2, 0.3, 0.0], (len(t), 1))
    still = np.zeros_like(q)
    tau = simulate_torques(ur5e, BOX, q, still, still, PAPER, rng=0).measured
    noisy = q + np.random.default_rng(1).normal(0.0, 1e-5, q.shape)
    result = estimate_from_logs(ur5e, write_log(tmp_path / "still.csv", t, noisy, tau))
    assert result.log.info["differentiated"] == "constant"
    assert any("does not excite enough" in w for w in result.warnings)


def test_unknown_columns_may_hold_text(tmp_path, ur5e, motion):
    path = _log(tmp_path, ur5e, motion)
    lines = path.read_text().splitlines()
    lines = [lines[0] + ",mode,stamp"] + [f"{ln},RUNNING,2024-05-01 12:00" for ln in lines[1:]]
    path.write_text("\n".join(lines) + "\n")
    assert estimate_from_logs(ur5e, path).estimate.payload.mass == pytest.approx(2.0, rel=0.01)
    lines[5] = lines[5].replace(",RUNNING", ",RUNNING,extra")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="line 6 has 28 values, the header has 27"):
        read_log(path)


def test_a_bad_value_names_its_column(tmp_path, ur5e, motion):
    path = _log(tmp_path, ur5e, motion)
    lines = path.read_text().splitlines()
    cells = lines[3].split(",")
    cells[20] = ""
    lines[3] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="line 4: an empty value in column tau2"):
        read_log(path)


def test_a_header_without_rows_says_so(tmp_path):
    path = tmp_path / "header.csv"
    path.write_text("t,q1,tau1\n")
    with pytest.raises(LogError, match="has no data rows after its header"):
        read_log(path)


def test_decimal_commas_are_named(tmp_path, ur5e, motion):
    path = _log(tmp_path, ur5e, motion)
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], *(ln.replace(".", ",") for ln in lines[1:]), ""]))
    with pytest.raises(LogError, match=r"line 2 has \d+ values.*decimal commas"):
        read_log(path)
    path.write_text("\n".join(ln.replace(",", ";") for ln in lines) + "\n")
    with pytest.raises(LogError, match=r"not comma-separated.*'\.' as the decimal point"):
        read_log(path)


# -- several logs -------------------------------------------------------------------------------


def test_the_same_run_written_again_is_refused(tmp_path, ur5e, motion):
    """Other digits, no velocities, or shifted in time: still one run, not two."""
    t, q, dq, ddq = motion
    tau = _tau(ur5e, motion)
    log = write_log(tmp_path / "run.csv", t, q, tau, dq, ddq)
    copies = [
        write_log(tmp_path / "again.csv", t, q, np.round(tau, 9), dq, ddq),
        write_log(tmp_path / "positions.csv", t, q, tau),
        write_log(tmp_path / "later.csv", t + 60.0, q, tau, dq, ddq),
    ]
    for copy in copies:
        with pytest.raises(InvalidValueError, match=rf"{copy.name} holds the torques of .*once"):
            estimate_from_logs(ur5e, [log, copy])
    other = write_log(tmp_path / "other.csv", t, q, _tau(ur5e, motion, seed=5), dq, ddq)
    assert len(estimate_from_logs(ur5e, [log, other]).logs) == 2
