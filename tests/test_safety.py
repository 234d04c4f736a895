"""Safe to run on a real arm (issue #14, items 4-6): smooth start and stop and torque limits by
default, the paper's constraints as one named setting, and a planner that checks every plan.

Every returned trajectory (design and plan) is checked here independently: ddq(0) = ddq(t_N) = 0,
the limits (14)-(16) on a 20x dense grid (``conftest.assert_feasible``), and the joint torques of
the arm with each worst-case payload on the 20x grid by pinocchio's RNEA, which shares no code
with excite's kernels, within tau_max. Robots: the UR5e (rated 5 kg), the PUMA 560 (no published
effort limits: torques unchecked, and said so) and example-robot-data's UR10 URDF (no rated
payload: ``max_payload`` declared, 10 kg as Universal Robots rates it).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import assert_feasible, erd_urdf, restable_q0
from excite._json import dumps
from excite.cli import main
from excite.dataset import DatasetStore, generate
from excite.exceptions import RobotModelError, StartConfigurationError
from excite.excitation import SolverSettings, design
from excite.learning import Planner, train
from excite.learning.planner import GUESS_STEPS, SCREEN_SLACK, SCREEN_STRIDE
from excite.robot import load_robot
from excite.trajectory import FourierTrajectory, Limits, torque_payloads

Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
Q0_TEXT = "0.1,-0.4,0.3,0,0.2,0"
# the model shipped until collision avoidance: 2000 designs under the paper's constraints
PAPER_MODEL = Path(__file__).parent / "data" / "ur5e-knn-paper-2000.excite"
UR10_PAYLOAD = 10.0  # kg, the UR10's rated payload (not in the URDF)
# The paper's setting reproduces what excite computed before the safety defaults (values of
# commit 222dd11, the last one before them): the same design and the same plans, to the bit
# until the objective's own eigensolver and fused gradient (session 9) changed the last bits of
# f and of the solver's path; now to 1e-12 relative in f and 1e-10 in the amplitudes.
BEFORE = {
    "design": [8.646670937410349, 0.4560068269843317, -0.22187290270026508,
               -0.0040870071946005285, 0.16302951618992725, -0.16215563048573362,
               -0.0008738857041936354],
    "plan": [8.479423225773436, 0.3692187622751932, -0.18460938195061438,
             5.420118653024193e-10, -0.23176304893046046, 0.23176304851447738,
             4.15983056845418e-10],
    "plan_outside": [8.16927209472961, 0.4888864400276821, -0.24444319986151758,
                     -1.343488231849992e-08, -0.1336205861242584, 0.1336205891567579,
                     -3.032499507844767e-09],
}  # fmt: skip


def pinocchio_torque_ratio(model: Any, trajectory: FourierTrajectory, limits: Limits) -> float:
    """max |tau_i| / tau_max_i on the 20x grid over the payloads of ``torque_payloads``, by
    pinocchio's RNEA (0 kg when ``limits`` checks no torques on ``model``)."""
    pin = pytest.importorskip("pinocchio")
    from excite.testing import pinocchio_inertia, to_pinocchio

    spec = trajectory.spec
    t = np.arange(20 * spec.n_samples) * (spec.duration / (20 * spec.n_samples))
    q, dq, ddq = trajectory.at(t)
    mass = limits.payload_mass(model) or 0.0
    worst = 0.0
    for phi in torque_payloads(mass, limits.payload_radius):
        pm = to_pinocchio(model)
        pm.inertias[model.n_joints] = pinocchio_inertia(model.link_phi[-1] + phi)
        data = pm.createData()
        tau = np.array([pin.rnea(pm, data, q[j], dq[j], ddq[j]) for j in range(len(t))])
        worst = max(worst, float(np.max(np.abs(tau) / model.tau_max)))
    return worst


def assert_clear(model: Any, trajectory: FourierTrajectory, limits: Limits) -> float | None:
    """Every pair ``limits`` keep apart is at least the clearance apart at every point of the
    20x grid (exact distances; ``test_collision`` checks them against coal, ``test_clearance``
    checks designs and plans against the URDF meshes); returns the least distance, m."""
    from excite.excitation.problem import collision_checks

    checks = collision_checks(model, limits)
    if checks is None:
        return None
    spec = trajectory.spec
    t = np.arange(20 * spec.n_samples) * (spec.duration / (20 * spec.n_samples))
    least = float(np.min(checks.distances(trajectory.at(t)[0], False)[0]))
    assert least >= checks.clearance - 1e-9, (trajectory.q0, least)
    return least


def assert_safe(model: Any, trajectory: FourierTrajectory, limits: Limits, reported: Any) -> float:
    """The independent checks of every returned trajectory; returns pinocchio's torque ratio."""
    assert_feasible(model, trajectory, trajectory.q0, limits, tol=1e-8, rest_tol=1e-12)
    assert_clear(model, trajectory, limits)
    for t in (0.0, trajectory.spec.duration):  # a smooth start and stop
        np.testing.assert_allclose(trajectory.at(t)[2], 0.0, atol=1e-12)
    ratio = pinocchio_torque_ratio(model, trajectory, limits)
    if limits.payload_mass(model) is None:
        assert reported is None
    else:
        assert ratio <= 1.0 and ratio <= reported + 1e-9, (trajectory.q0, ratio, reported)
    return ratio


@pytest.fixture(scope="module")
def ur10() -> Any:
    return load_robot(erd_urdf("ur_description/urdf/ur10_robot.urdf"))


def robots(ur5e: Any, puma560: Any, ur10: Any) -> list[tuple[Any, Limits]]:
    return [(ur5e, Limits()), (puma560, Limits()), (ur10, Limits(max_payload=UR10_PAYLOAD))]


# ------------------------------------------------------------------------------ design


def _designs_are_safe(ur5e, puma560, ur10, count: int) -> None:
    for seed, (model, limits) in enumerate(robots(ur5e, puma560, ur10)):
        ratios = []
        for i, q0 in enumerate(restable_q0(model, count, seed=seed, limits=limits)):
            res = design(model, q0, limits=limits, starts=2, rng=i)
            assert res.status in ("ok", "not_converged") and res.check.ok
            ratios.append(assert_safe(model, res.trajectory, limits, res.torque_ratio))
            if res.torque_ratio is not None:  # the exact dense-grid ratio, not a bound
                assert res.torque_ratio == pytest.approx(ratios[-1], rel=1e-9)
        if model.name == "puma560":
            assert res.torque_ratio is None and "no effort limits" in res.torque_note


@pytest.mark.slow
def test_designs_are_safe_by_default(ur5e, puma560, ur10):
    _designs_are_safe(ur5e, puma560, ur10, 3)


@pytest.mark.slow
def test_designs_are_safe_by_default_over_many_q0(ur5e, puma560, ur10):
    _designs_are_safe(ur5e, puma560, ur10, 25)


def test_a_heavy_payload_makes_the_torque_limit_active(ur10):
    """The UR10 with 2.5 times its rated payload: torques bind, and stay within the limits."""
    limits = Limits(max_payload=25.0)
    q0 = restable_q0(ur10, 1, seed=4, limits=limits)[0]
    res = design(ur10, q0, limits=limits, starts=2, rng=0)
    ratio = assert_safe(ur10, res.trajectory, limits, res.torque_ratio)
    assert ratio >= 0.95 and "torque" in res.active


def test_a_urdf_arm_without_a_payload_says_torques_are_not_checked(ur10):
    res = design(ur10, restable_q0(ur10, 1, seed=5)[0], starts=1, rng=0)
    assert res.torque_ratio is None
    assert res.torque_note == (
        "torques are not checked: robot 'ur10' has no rated payload; give its maximum payload "
        "(--max-payload KG)"
    )
    np.testing.assert_allclose(res.trajectory.at(0.0)[2], 0.0, atol=1e-12)  # still smooth


# ------------------------------------------------------------------------------ the paper setting


def assert_before(values: list[float], key: str) -> None:
    """f and the amplitudes as BEFORE[key], to rounding."""
    assert values[0] == pytest.approx(BEFORE[key][0], rel=1e-12, abs=0)
    np.testing.assert_allclose(values[1:], BEFORE[key][1:], rtol=0, atol=1e-10)


def test_the_paper_setting_reproduces_the_behaviour_before_the_safety_defaults(ur5e):
    res = design(ur5e, Q0, limits=Limits.paper(), starts=2, rng=0)
    assert_before([res.f, *res.amplitudes.vector], "design")
    assert res.torque_ratio is None and res.check.minima == {}
    planner = Planner.load(PAPER_MODEL, limits=Limits.paper())
    for key, q0 in (("plan", Q0), ("plan_outside", [0.3, -1.2, 1.4, -1.8, -1.6, 0.2])):
        traj = planner.plan(q0)
        assert_before([traj.f, *traj.amplitudes.vector], key)
    # the defaults give another design: ddq(0) = 0 costs a little f
    safe = design(ur5e, Q0, starts=2, rng=0)
    assert safe.f > res.f and np.max(np.abs(res.trajectory.at(0.0)[2])) > 1.0


@pytest.mark.slow
def test_reproduce_runs_under_the_paper_setting(tmp_path, monkeypatch):
    """excite reproduce: its data set and its planners use Limits.paper()."""
    import excite.reproduce as reproduce

    seen = []
    real_generate, real_load = reproduce.generate, reproduce.Planner.load
    monkeypatch.setattr(
        reproduce, "generate", lambda *a, **k: seen.append(k["limits"]) or real_generate(*a, **k)
    )
    monkeypatch.setattr(
        reproduce.Planner,
        "load",
        lambda *a, **k: seen.append(k["limits"]) or real_load(*a, **k),
    )
    settings = replace(reproduce.Settings.quick(), n=16, reps=1, starts=1)
    reproduce.reproduce(settings, tmp_path)
    assert len(seen) == 4 and all(limits == Limits.paper() for limits in seen)


# ------------------------------------------------------------------------------ the planner


def _plans_are_safe(planner: Planner, q0s: np.ndarray, budget_ms: float | None = None) -> None:
    model = planner.robot
    for q0 in q0s:
        traj = planner.plan(q0, budget_ms=budget_ms)
        assert traj.check is not None and traj.check.ok
        assert_safe(model, traj, planner.limits, traj.torque_ratio)


@pytest.mark.slow
def test_the_shipped_model_plans_under_the_current_safety_settings(ur5e):
    """Trained with the default safety settings, and planning under them; the model shipped
    before, trained under the paper's constraints, plans under them all the same."""
    planner = Planner.load()
    assert planner.metadata.dataset.limits == planner.limits == Limits()
    _plans_are_safe(planner, restable_q0(ur5e, 15, seed=31))
    old = Planner.load(PAPER_MODEL)
    assert not old.metadata.dataset.limits.zero_initial_acceleration
    assert not old.metadata.dataset.limits.collisions and old.limits == Limits()
    _plans_are_safe(old, restable_q0(ur5e, 5, seed=34))


@pytest.mark.slow
def test_the_shipped_model_plans_safely_over_many_q0(ur5e):
    planner = Planner.load()
    _plans_are_safe(planner, restable_q0(ur5e, 200, seed=32))
    _plans_are_safe(planner, restable_q0(ur5e, 20, seed=33), budget_ms=10)


@pytest.fixture(scope="module")
def trained(tmp_path_factory, puma560, ur10) -> dict[str, Planner]:
    """A small knn model per robot (12 designs with the default limits)."""
    out = {}
    for model, limits in ((puma560, Limits()), (ur10, Limits(max_payload=UR10_PAYLOAD))):
        path = tmp_path_factory.mktemp("safety") / f"{model.name}.sqlite"
        generate(
            model, 12, path, rng=0, limits=limits, solver=SolverSettings(starts=1), workers=1
        ).close()
        out[model.name] = Planner(train(path, "knn", params={"k": 4}, candidates=4))
    return out


@pytest.mark.slow
def test_plans_of_other_arms_are_safe(trained, puma560, ur10):
    for name, model in (("puma560", puma560), ("ur10", ur10)):
        planner = trained[name]
        assert planner.limits.payload_mass(model) == (UR10_PAYLOAD if name == "ur10" else None)
        _plans_are_safe(planner, restable_q0(model, 10, seed=41, limits=planner.limits))


@pytest.mark.slow
def test_where_the_nearest_all_fail_the_better_of_a_farther_one_and_the_nearest_scaled(ur5e):
    """The shipped planner from starts in its region: where none of the 8 nearest designs
    passes the dense check, it returns the better by f of the next 24 at full amplitude and the
    nearest scaled down, each joint's motion by its own factor. What it returns is safe, never
    worse than the nearest scaled down, and excites much more than scaling every joint alike
    (what it returned before); with a budget it is never worse."""
    planner = Planner.load()
    rng = np.random.default_rng(5)
    gains, farther = [], 0
    for _ in range(200):
        q0 = planner.random_start(rng)
        traj = planner.plan(q0)
        if "none passed" not in traj.method and not traj.method.startswith("best of 32"):
            continue
        farther += traj.method.startswith("best of 32")
        problem = planner.problem(q0)
        nearest = problem.project(planner.estimator.candidates(problem.q0[planner.inputs], 8))
        assert not any(problem.check(x, exact=True).ok for x in nearest)
        assert problem.check(traj.amplitudes.vector, exact=True).ok
        assert_safe(ur5e, traj, planner.limits, traj.torque_ratio)
        _, f_scaled, _, _, joint_scales = planner._fallback(problem, nearest, "")
        assert traj.f <= f_scaled + 1e-9 * abs(f_scaled) and joint_scales.min() < 1.0
        uniform = problem.screened_scales(nearest, SCREEN_SLACK, SCREEN_STRIDE, GUESS_STEPS)
        best = np.argmin(problem.objective.values(uniform[:, None] * nearest))
        alike = problem.make_safe(uniform[best] * nearest[best])[0]
        gains.append(problem.objective.value(alike) - f_scaled)
        budget = planner.plan(q0, budget_ms=5)
        assert budget.f <= traj.f + 1e-9 * abs(traj.f) and budget.check.ok
    assert len(gains) >= 10 and farther >= 1, (len(gains), farther)
    # -log det: e^5 = 150 times the information, 1.65x per parameter
    assert np.median(gains) > 5.0 and np.mean(np.array(gains) > 0) >= 0.9, gains


@pytest.mark.filterwarnings("ignore::excite.exceptions.SmallMotionWarning")
def test_a_start_just_clear_of_the_floor_still_plans_a_motion(ur5e):
    """From a start closer to the clearance than the scale-down's slack (2 mm at the screen's
    samples) the nearest are scaled to keep half of the start's own margin instead, each joint
    by its own factor: the returned plan is safe and excites far more than the nearest design
    scaled down alike until it passes (what such a start got before: almost no motion)."""
    planner = Planner.load()
    rng = np.random.default_rng(4)
    gains = []
    while len(gains) < 4:
        q0 = planner.random_start(rng)
        problem = planner.problem(q0)
        rest = problem.screen(np.zeros((1, problem.n_variables)))[0]
        if not 0 < rest < SCREEN_SLACK:
            continue
        traj = planner.plan(q0)
        assert problem.check(traj.amplitudes.vector, exact=True).ok
        assert_safe(ur5e, traj, planner.limits, traj.torque_ratio)
        nearest = problem.project(planner.estimator.candidates(problem.q0[planner.inputs], 8))
        alike = problem.make_safe(nearest[0])[0]
        gains.append(problem.objective.value(alike) - traj.f)
    assert min(gains) > 0 and np.median(gains) > 5.0, gains


@pytest.mark.slow
def test_with_shared_amplitudes_too_the_better_of_a_farther_one_and_the_nearest_scaled(ur5e):
    """Shared amplitudes scale every joint alike; still, where none of the 8 nearest passes and
    a farther one does, the nearest scaled down are often better (paper criterion: f median
    0.94 of the farther one's): the better of the two is returned."""
    planner = Planner.load(PAPER_MODEL)
    assert not planner.feasible.per_joint
    ratios, rng = [], np.random.default_rng(71)
    for _ in range(400):
        q0 = planner.random_start(rng)
        traj = planner.plan(q0)
        if "none passed" not in traj.method and not traj.method.startswith("best of 32"):
            continue
        problem = planner.problem(q0)
        assert problem.check(traj.amplitudes.vector, exact=True).ok
        nearest = problem.project(planner.estimator.candidates(problem.q0[planner.inputs], 8))
        _, f_scaled, _, _, scales = planner._fallback(problem, nearest, "")
        assert np.all(scales == scales[0])  # every joint alike
        assert traj.f <= f_scaled * (1 + 1e-9)
        ratios.append(f_scaled / traj.f)
    returned_scaled = sum(r == pytest.approx(1.0, rel=1e-9) for r in ratios)
    assert len(ratios) >= 10 and 0 < returned_scaled < len(ratios), ratios


@pytest.mark.slow
def test_unsafe_candidates_are_dropped_and_a_failing_best_is_scaled_down(ur5e):
    """With 10 kg declared, many of the shipped model's candidates exceed the torque limits:
    the best is dropped for the next one if that passes, else scaled down onto the limit."""
    old = Planner.load(PAPER_MODEL)  # the torques alone: no clearance to keep here
    planner = old.with_limits(replace(old.limits, max_payload=10.0, collisions=False))
    dropped_q0 = [-0.658, 0.084, 0.736, -0.046, -0.298, 0.56]  # found among 300 random q0
    traj = planner.plan(dropped_q0)
    assert traj.method == "best of 8 neighbours, 1 unsafe dropped" and traj.scaled == 1.0
    problem = planner.problem(dropped_q0)
    xs = problem.project(planner.estimator.candidates(problem.q0[planner.inputs], 8))
    best = xs[np.argmin(problem.objective.values(xs))]
    assert not problem.check(best, exact=True).ok  # it really was unsafe
    assert_safe(ur5e, traj, planner.limits, traj.torque_ratio)
    scaled = 0
    for q0 in restable_q0(ur5e, 40, seed=51, limits=planner.limits):
        traj = planner.plan(q0)
        if traj.scaled < 1.0:
            scaled += 1
            assert "to pass the check" in traj.method and traj.scaled > 0
            assert traj.check.torque_ratio >= 0.99  # scaled onto the limit, not far below it
        assert_safe(ur5e, traj, planner.limits, traj.torque_ratio)
    assert scaled >= 5


@pytest.mark.slow
def test_the_budgeted_correction_keeps_the_torque_limits(ur5e):
    planner = Planner.load().with_limits(replace(Planner.load().limits, max_payload=10.0))
    for q0 in restable_q0(ur5e, 6, seed=52, limits=planner.limits):
        plain, refined = planner.plan(q0), planner.plan(q0, budget_ms=30)
        assert_safe(ur5e, refined, planner.limits, refined.torque_ratio)
        assert refined.f <= plain.f + 1e-9 * abs(plain.f)  # f < 0 under criterion 'friction'


def ratio_at_rest(model, q0: np.ndarray, mass: float) -> float:
    """The worst joint's |tau| / tau_max at rest in q0 with a payload of ``mass`` (kg)."""
    from excite.excitation.torque import TorqueLimit

    return TorqueLimit(model, mass, Limits().payload_radius).worst_at_rest(q0)[0]


def assert_designs_near_the_torque_limit(model, q0: np.ndarray, mass: float) -> None:
    """With ``mass`` loading a joint to 97 % at rest in q0: the torque row's soft minimum at
    rest is below 0, and yet the design is 'ok', passes the dense check and stays within the
    limit."""
    from excite.excitation import build_problem

    limits = Limits(max_payload=mass, collisions=False)
    problem = build_problem(model, q0, limits=limits)
    assert problem.path.soft_values(np.zeros(problem.n_variables), q0)[0] < 0.0
    result = design(model, q0, limits=limits, starts=2, rng=0)
    assert result.status == "ok" and np.isfinite(result.f) and result.check.ok
    assert 0.97 < result.check.torque_ratio <= 1.0


def test_a_start_near_the_torque_limit_at_rest_gets_a_design(ur5e):
    """The arm stretched out holding a payload at 97 % of a joint's torque limit: at rest the
    torque row's soft minimum was below 0, so no motion at all was feasible and the design
    failed; now the motion may use up half of the 3 % left, and the design passes the dense
    check within the limit."""
    from scipy.optimize import brentq

    q0 = np.array([0.0, -0.3, 0.3, -1.57, -1.57, 0.0])
    mass = brentq(lambda m: ratio_at_rest(ur5e, q0, m) - 0.97, 5.0, 10.0)
    assert_designs_near_the_torque_limit(ur5e, q0, mass)


@pytest.mark.parametrize("arm", ["ur5e", "ur10"])
def test_any_arm_at_97_percent_of_a_torque_limit_at_rest_gets_a_design(arm, ur5e, ur10):
    """The class of the case above: a random resting posture of each arm (with effort limits)
    and the payload mass that loads its worst joint to 97 % at rest."""
    from scipy.optimize import brentq

    model = {"ur5e": ur5e, "ur10": ur10}[arm]
    q0 = restable_q0(model, 1, seed=4, limits=Limits(collisions=False))[0]
    low, high = 0.0, 1.0
    while ratio_at_rest(model, q0, high) < 0.97:  # torques are affine in the mass: it grows
        low, high = high, 2.0 * high
    mass = brentq(lambda m: ratio_at_rest(model, q0, m) - 0.97, low, high)
    assert_designs_near_the_torque_limit(model, q0, mass)


def test_a_start_where_the_arm_cannot_rest_is_refused(ur5e):
    planner = Planner.load().with_limits(replace(Planner.load().limits, max_payload=30.0))
    with pytest.raises(StartConfigurationError, match="cannot hold the 30 kg payload at rest"):
        planner.plan([0.0, -0.3, 0.3, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------ CLI


def run(capsys, *argv: Any) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_cli_design_defaults_paper_and_max_payload(capsys):
    code, out, err = run(capsys, "design", "--q0", Q0_TEXT, "--starts", "1")
    assert code == 0 and err == ""
    assert "safety (default): ddq(0) = 0, worst torque " in out and "of tau_max with 5 kg" in out
    code, out, _ = run(capsys, "design", "--q0", Q0_TEXT, "--starts", "1", "--json")
    data = json.loads(out)
    assert data["safety"]["setting"] == "default" and 0 < data["torque_ratio"] <= 1
    code, out, _ = run(capsys, "design", "--q0", Q0_TEXT, "--starts", "1", "--json", "--paper")
    paper = json.loads(out)
    assert paper["safety"]["setting"] == "paper" and paper["torque_ratio"] is None
    code, out, _ = run(
        capsys, "design", "--q0", Q0_TEXT, "--starts", "1", "--json", "--max-payload", "8"
    )
    heavy = json.loads(out)
    assert heavy["safety"]["torque_payload_kg"] == 8.0 and heavy["torque_ratio"] <= 1.0


@pytest.mark.slow
def test_cli_design_of_a_urdf_arm_notes_unchecked_torques(capsys, ur10):
    path = erd_urdf("ur_description/urdf/ur10_robot.urdf")
    q0 = ",".join(f"{v:.4f}" for v in restable_q0(ur10, 1, seed=5)[0])
    code, out, err = run(capsys, "design", "--robot", path, f"--q0={q0}", "--starts", "1")
    assert code == 0 and "torques not checked" in out
    notes = [ln for ln in err.strip().splitlines() if not ln.startswith("excite design: warning:")]
    assert notes == [
        "excite design: note: torques are not checked: robot 'ur10' has no rated payload; give "
        "its maximum payload (--max-payload KG)"
    ]
    code, out, err = run(
        capsys, "design", "--robot", path, f"--q0={q0}", "--starts", "1", "--max-payload", "10"
    )
    assert code == 0 and "note:" not in err and "with 10 kg" in out


def test_cli_plan_reports_the_torque_ratio_and_takes_the_safety_options(capsys):
    code, out, err = run(capsys, "plan", "--q0", Q0_TEXT)
    assert code == 0 and err == "" and "safety (default): ddq(0) = 0, worst torque" in out
    code, out, _ = run(capsys, "plan", "--q0", Q0_TEXT, "--json")
    data = json.loads(out)
    assert 0 < data["torque_ratio"] <= 1 and data["min_clearance"] >= 0.02
    code, out, _ = run(capsys, "plan", "--q0", Q0_TEXT, "--json", "--paper", "--model", PAPER_MODEL)
    paper = json.loads(out)
    assert paper["torque_ratio"] is None
    assert_before([paper["f"], *paper["A"], *paper["B"]], "plan")
    code, out, _ = run(capsys, "plan", "--q0", Q0_TEXT, "--json", "--max-payload", "9")
    assert json.loads(out)["torque_ratio"] <= 1.0


def test_cli_dataset_records_the_safety_settings(capsys, tmp_path):
    out_path = tmp_path / "d.sqlite"
    argv = ["dataset", "-n", "2", "--starts", "1", "--workers", "1", "--out", out_path]
    code, _, err = run(capsys, *argv, "--paper")
    assert code == 0 and err == ""
    with DatasetStore.open(out_path) as store:
        assert store.settings.limits == Limits.paper()
        assert store.meta["safety"]["setting"] == "paper"
        assert np.all(np.isnan(store.arrays()["torque_ratio"]))
    code, out, _ = run(capsys, "dataset", "info", out_path)
    assert code == 0 and "'setting': 'paper'" in out
    code, _, err = run(capsys, "dataset", "-n", "2", "--robot", "puma560", "--starts", "1",
                       "--workers", "1", "--out", tmp_path / "p.sqlite")  # fmt: skip
    assert code == 0
    assert "note: torques are not checked: robot 'puma560' has no effort limits" in err
    assert "--tau-max" in err
    assert dumps(Limits().safety(load_robot("puma560")))  # JSON-able


def test_torque_limits_given_for_an_arm_without_them_are_kept(capsys, tmp_path):
    """The PUMA 560 publishes no effort limits, so its torques could never be checked: --tau-max
    (RobotModel.with_torque_limits) gives them, one value or one per joint, and the design keeps
    them (with the payload of --max-payload) as it keeps the UR5e's own."""
    puma = load_robot("puma560")
    limited = puma.with_torque_limits([97.6, 186.4, 89.4, 24.2, 20.1, 21.3])
    assert limited.content_hash != puma.content_hash and np.isinf(puma.tau_max).all()
    assert np.array_equal(puma.with_torque_limits(50.0).tau_max, np.full(6, 50.0))
    for bad, message in (([1.0, 2.0], "one value or one per joint"), (-1.0, "positive")):
        with pytest.raises(RobotModelError, match=message):
            puma.with_torque_limits(bad)
    res = design(limited, np.zeros(6), limits=Limits(max_payload=2.0), starts=1, rng=0)
    assert res.torque_ratio is not None and 0.0 < res.torque_ratio <= 1.0
    assert res.torque_note is None
    code, out, err = run(capsys, "design", "--robot", "puma560", "--tau-max",
                         "97.6,186.4,89.4,24.2,20.1,21.3", "--max-payload", "2", "--q0",
                         "0,0,0,0,0,0", "--starts", "1")  # fmt: skip
    assert code == 0 and "of tau_max with 2 kg" in out and "not checked" not in err
    code, _, err = run(capsys, "plan", "--tau-max", "50", "--q0", "0,0,0,0,0,0")
    assert code == 2 and "--tau-max need --robot" in err
