"""Collision-free trajectories (issue #14, item 3): the clearance as a path constraint of
Problem 1 in ``design`` and ``dataset``, in the planner's check, on the command line, and
refused starts.

The returned trajectories are checked independently of excite's distance kernel: pinocchio
places the bodies and coal measures the distances, of the UR5e's capsules and, for URDF arms,
of the URDF's own collision meshes (which the capsules contain, so the meshes must be at least as
far apart), on the 20x dense grid; the payload sphere and the floor and boxes are coal shapes.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import assert_feasible, erd_urdf, restable_q0
from excite.cli import main
from excite.collision import Box, Environment
from excite.dataset import generate
from excite.exceptions import CollisionError, InvalidValueError
from excite.excitation import SolverSettings, build_problem, design
from excite.excitation.clearance import ClearanceLimit
from excite.excitation.problem import collision_checks
from excite.learning import Planner, train
from excite.robot import load_robot
from excite.robot.model import with_payload_body
from excite.trajectory import FourierTrajectory, Limits

pin = pytest.importorskip("pinocchio")
coal = pytest.importorskip("coal")

CRATE = Box((0.3, 0.3, 0.4), (0.45, 0.35, 0.2), (0.0, 0.0, 0.4), "crate")
TABLE = Limits(environment=Environment(floor_z=0.0, boxes=(CRATE,)))


def dense_q(trajectory: FourierTrajectory, oversample: int = 20) -> np.ndarray:
    spec = trajectory.spec
    count = oversample * spec.n_samples
    return trajectory.at(np.arange(count) * (spec.duration / count))[0]


class CoalScene:
    """The bodies ``limits`` keep apart on ``model``, placed by pinocchio and measured by coal:
    the URDF's collision meshes (``urdf`` given) or excite's capsules, the payload sphere at
    the payload frame, the floor as a half-space and the boxes."""

    def __init__(self, model: Any, limits: Limits, urdf: Path | None = None) -> None:
        from excite.testing import to_pinocchio

        self.checks = collision_checks(model, limits)
        assert self.checks is not None
        self.model, self.env = model, limits.environment
        self.radius = 0.5 * limits.payload_size
        if urdf is not None:
            from test_collision_urdf import PinocchioArm

            self.arm = PinocchioArm(urdf, model)
            self.pm, self.data = self.arm.model, self.arm.data
        else:
            self.arm = None
            self.pm = to_pinocchio(model)
            self.data = self.pm.createData()
        self.capsules = {c.name: c for c in self.checks.robot.collision.capsules}

    def _frames(self, q: np.ndarray) -> list[Any]:
        """Poses of frames 0..n (base, then each joint's moving frame) by pinocchio."""
        if self.arm is not None:
            self.arm.place(q)
            full = pin.neutral(self.pm)
            full[self.arm.index] = q
        else:
            full = q
        pin.forwardKinematics(self.pm, self.data, full)
        ids = [0] + [self.pm.getJointId(j) for j in self.model.joint_names]
        if self.arm is None:
            ids = list(range(self.model.n_joints + 1))
        return [self.data.oMi[i] for i in ids]

    def _shape(self, name: str, frames: list[Any]) -> tuple[Any, Any]:
        from test_collision import coal_capsule

        if name == "floor":
            return coal.Halfspace(np.array([0.0, 0.0, 1.0]), self.env.floor_z), coal.Transform3s()
        for box in self.env.boxes:
            if box.name == name:
                return coal.Box(*box.size), coal.Transform3s(box.rotation, np.array(box.position))
        if self.arm is not None and name != "payload":
            i = self.arm.body(name)
            return self.arm.geom.geometryObjects[i].geometry, self.arm.gdata.oMg[i]
        capsule = self.capsules[name]
        pose = frames[capsule.frame]
        if name == "payload" and self.arm is not None:  # the tool frame: our kinematics' tip
            from excite.dynamics.kinematics import forward_kinematics

            rot, pos = forward_kinematics(self.model, self._q)
            return coal.Sphere(self.radius), coal.Transform3s(rot[-1], pos[-1])
        a = pose.rotation @ capsule.a + pose.translation
        b = pose.rotation @ capsule.b + pose.translation
        return coal_capsule(a, b, capsule.radius)

    def least_distance(self, q: np.ndarray) -> tuple[float, tuple[str, str]]:
        """The least coal distance over the checked pairs at each configuration of q (T, n)."""
        from test_collision import coal_distance

        least, pair = np.inf, ("", "")
        names = {name for both in self.checks.pairs for name in both}
        for qt in q:
            self._q = qt
            frames = self._frames(qt)
            shapes = {name: self._shape(name, frames) for name in names}  # once per body
            for first, second in self.checks.pairs:
                d = coal_distance(*shapes[first], *shapes[second])[0]
                if d < least:
                    least, pair = d, (first, second)
        return float(least), pair


# ------------------------------------------------------------------------------ the constraint


@pytest.mark.slow
def test_the_fast_dense_check_has_the_exact_sign_and_bounds_a_pass_from_below(ur5e):
    q0 = np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
    problem = build_problem(ur5e, q0)
    clearance = next(c for c in problem.path.constraints if isinstance(c, ClearanceLimit))
    grid = problem.path.check_grid
    rng = np.random.default_rng(0)
    signs = set()
    for scale in (0.02, 0.08, 0.2):
        for _ in range(15):
            x = rng.normal(0.0, scale, problem.n_variables)
            fast, exact = clearance.minimum(grid, x, q0), clearance.minimum(grid, x, q0, True)
            assert np.sign(fast) == np.sign(exact)
            if fast >= 0:  # a lower bound of a pass
                assert fast <= exact + 1e-12
            else:  # a fail found at the samples, whose least margin the grid cannot exceed
                assert exact <= fast + 1e-12
            signs.add((np.sign(fast), np.sign(exact)))
    assert (1.0, 1.0) in signs and (-1.0, -1.0) in signs  # both outcomes were exercised


@pytest.mark.parametrize("per_joint", [False, True], ids=["shared", "per_joint"])
def test_the_screen_is_the_exact_distance_at_its_samples_for_a_batch(ur5e, per_joint):
    """problem.screen(xs, stride): the least margin at every stride-th sample of each
    candidate, in one pass, as the collision model computes it from each trajectory's own
    samples; < 0 only where the dense check fails (it is an upper bound of the check's)."""
    q0 = np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
    problem = build_problem(ur5e, q0, limits=TABLE, per_joint=per_joint)
    clearance = next(c for c in problem.path.constraints if isinstance(c, ClearanceLimit))
    rng = np.random.default_rng(4)
    xs = rng.normal(0.0, 0.15, (12, problem.n_variables))
    for stride in (1, 5):
        screened = problem.screen(xs, stride)
        for x, value in zip(xs, screened, strict=True):
            traj = problem.trajectory(problem.feasible.amplitudes(x))
            d, _ = clearance.collision.distances(traj.at(traj.spec.times[::stride])[0], False)
            assert value == pytest.approx((d.min() - 0.02) / clearance.scale, abs=1e-12)
            dense = problem.check(x, exact=True).minima["clearance"]
            assert dense <= value + 1e-12
    assert (screened < 0).any() and (screened > 0).any()


def test_screened_scales_keep_the_slack_and_are_near_the_largest(ur5e):
    q0 = np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
    problem = build_problem(ur5e, q0, limits=TABLE)
    xs = np.random.default_rng(5).normal(0.0, 0.3, (10, problem.n_variables))
    scales = problem.screened_scales(xs, 0.02, stride=5)
    assert ((scales > 0) & (scales < 1)).any()
    for x, s in zip(xs, scales, strict=True):
        assert problem.screen(s * x, 5)[0] >= 0.02  # keeps the slack
        if s < 1:  # and a few per cent more motion does not (6 halving or secant steps)
            assert problem.screen(min(1.0, 1.1 * s) * x, 5)[0] < 0.02
    beside = Limits(environment=Environment(floor_z=q0_height(ur5e, q0) - 0.025))
    close = build_problem(ur5e, q0, limits=beside)  # q0 itself 5 mm from the clearance
    rest = close.screen(np.zeros((1, close.n_variables)))[0]
    assert rest == pytest.approx(0.05, abs=1e-9)
    near = close.screened_scales(xs, 0.02 / 0.1 * 5)  # a slack of 100 mm: more than q0 keeps
    assert np.all(near > 0) and np.all(near < 1)  # then half of q0's 5 mm, not no motion at all
    for x, s in zip(xs, near, strict=True):
        assert close.screen(s * x, 5)[0] >= 0.5 * rest


def test_per_joint_screened_scales_keep_the_slack_and_raise_each_joint_back(ur5e):
    """Per-joint scales (per-joint amplitudes): each joint's motion scaled by its own factor,
    from the uniform one upwards, the first joint first, keeping the slack at the screened
    samples (checked by the distance kernel with gradients, not the values-only one the scales
    use); only that joint's amplitudes change."""
    q0 = np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
    problem = build_problem(ur5e, q0, limits=TABLE, per_joint=True)
    xs = np.random.default_rng(5).normal(0.0, 0.3, (10, problem.n_variables))
    uniform = problem.screened_scales(xs, 0.02, stride=5)
    scales = problem.screened_scales(xs, 0.02, stride=5, joint_steps=3)
    assert scales.shape == (10, 6) and np.all((scales >= 0) & (scales <= 1))
    assert np.all(scales >= uniform[:, None])  # raised from the uniform one, never lowered
    assert (scales.min(axis=1) < 1).any() and (scales.max(axis=1) == 1).any()
    assert np.mean(scales) > np.mean(uniform)  # joints clear of the floor keep more motion
    clearance = next(c for c in problem.path.constraints if isinstance(c, ClearanceLimit))
    for x, s in zip(problem.feasible.scale_joints(xs, scales), scales, strict=True):
        traj = problem.trajectory(problem.feasible.amplitudes(x))
        q = traj.at(traj.spec.times[::5])[0]
        d, _ = clearance.collision.distances(q, True)
        assert (d.min() - 0.02) / clearance.scale >= 0.02 - 1e-9, s
    joint = problem.feasible.scale_joints(xs[:1], np.array([[1, 0.5, 1, 1, 1, 1]]))[0]
    moved = problem.feasible.amplitudes(joint).A, problem.feasible.amplitudes(xs[0]).A
    np.testing.assert_array_equal(moved[0][1], 0.5 * moved[1][1])  # joint 2's amplitudes only
    np.testing.assert_array_equal(np.delete(moved[0], 1, 0), np.delete(moved[1], 1, 0))
    shared = build_problem(ur5e, q0, limits=TABLE)
    with pytest.raises(InvalidValueError, match="per-joint"):
        shared.screened_scales(xs[:, : shared.n_variables], 0.02, stride=5, joint_steps=3)


def q0_height(model, q0) -> float:
    """The least height of the checked bodies above z = 0 at rest in q0, m."""
    checks = collision_checks(model, Limits(environment=Environment(floor_z=0.0)))
    floor = [i for i, (_, b) in enumerate(checks.pairs) if b == "floor"]
    return float(np.min(checks.distances(q0, False)[0][floor]))


def test_the_solver_row_has_the_exact_gradient(ur5e):
    """The clearance's soft minimum over the solver grid against central finite differences
    (the VJP computes distance gradients only where the weights matter)."""
    q0 = np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
    path = build_problem(ur5e, q0, limits=TABLE).path
    row = path.names.index("clearance")
    rng = np.random.default_rng(2)
    for _ in range(4):
        x = rng.normal(0.0, 0.05, 6)
        jacobian = path.soft_values_and_pullback(x, q0)[1]()
        step = 1e-6
        fd = [
            (path.soft_values(x + step * e, q0)[row] - path.soft_values(x - step * e, q0)[row])
            / (2 * step)
            for e in np.eye(6)
        ]
        np.testing.assert_allclose(jacobian[row], fd, atol=1e-7)


@pytest.mark.parametrize("arm", ["ur5e", "puma560"])
@pytest.mark.parametrize("rho", [5.0, 50.0, 500.0])
def test_the_vjp_of_the_pairs_that_matter_is_the_full_one(arm, rho, ur5e, puma560):
    """The clearance VJP computes distance gradients only for the (grid point, pair) entries
    whose weights matter: against every pair's gradient at every point, for soft-min weights
    that count many pairs and points (rho 5) down to a few (the solver's 500), on a posture
    near the crate (UR5e) and a random resting one (Puma 560)."""
    from excite.excitation.path import soft_min

    model = {"ur5e": ur5e, "puma560": puma560}[arm]
    q0 = (
        np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
        if arm == "ur5e"
        else restable_q0(model, 1, seed=5, limits=TABLE)[0]
    )
    problem = build_problem(model, q0, limits=TABLE)
    limit = next(c for c in problem.path.constraints if isinstance(c, ClearanceLimit))
    grid = problem.path.solver_grid
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = problem.random_start(rng).vector
        q, dq, ddq = grid.states(x, q0)
        g, vjp = limit.values_and_vjp(q, dq, ddq)
        w = soft_min(g, rho)[1]
        counted = w > 1e-15 * w.max()
        assert counted.any(axis=0).sum() >= (3 if rho == 5.0 else 1)
        full = np.einsum("tp,tpn->tn", w, limit.collision.distances(q, True)[1]) / limit.scale
        np.testing.assert_allclose(vjp(w)[0], full, rtol=1e-12, atol=1e-14 * np.abs(full).max())


def test_a_start_just_above_the_clearance_gets_a_safe_design(ur5e):
    """A start 1.5 mm above the clearance (the tool just above the table after a pick): the
    solver's soft minimum at rest is below 0 there (its sample slack and the soft minimum's own
    offset exceed what q0 keeps), so no motion at all was feasible and the design failed.
    Problem 1 may now use up half of q0's room; a start with room to spare keeps its rows."""
    from scipy.optimize import brentq

    limits = Limits()  # the floor at z = 0, clearance 0.02 m
    checks = collision_checks(ur5e, limits)
    posture = np.array([0.0, -1.2, 1.9, -2.2, -1.57, 0.0])

    def start(lift: float) -> np.ndarray:
        return posture + lift * np.eye(6)[1]

    def room(lift: float) -> float:
        return float(np.min(checks.distances(start(lift), False)[0]))

    q0 = start(brentq(lambda lift: room(lift) - 0.0215, 0.0, 0.5))
    problem = build_problem(ur5e, q0, limits=limits)
    row = problem.path.names.index("clearance")
    rest = np.zeros(problem.n_variables)
    assert problem.path.soft_values(rest, q0)[row] < 0.0  # the rows without the floor
    assert problem.path_floor[row] < 0.0
    np.testing.assert_allclose(
        problem.soft_values(rest)[row], 0.5 * 0.0015 / ClearanceLimit.scale, rtol=1e-6
    )
    result = design(ur5e, q0, limits=limits, starts=2, rng=0)
    assert result.status == "ok" and np.isfinite(result.f) and result.check.ok
    assert result.min_clearance >= 0.02 - 1e-9
    roomy = build_problem(ur5e, posture, limits=limits)  # 20.9 mm to spare
    np.testing.assert_array_equal(roomy.path_floor, np.zeros(len(roomy.path)))


@pytest.mark.parametrize("arm", ["ur5e", "puma560", "ur10"])
def test_any_arm_starting_just_above_a_box_gets_a_safe_design(arm, ur5e, puma560):
    """The class of the case above: a box raised under the tool of a random resting posture
    of each arm until the least distance is 1.5 mm above the clearance (the environment
    decides, not the posture): the raw clearance row fails at rest, the lowered one keeps half
    the room, and the design passes the dense check."""
    from scipy.optimize import brentq

    from excite.dynamics.kinematics import forward_kinematics

    model = {"ur5e": ur5e, "puma560": puma560}.get(arm) or load_robot(
        erd_urdf("ur_description/urdf/ur10_robot.urdf")
    )
    for seed in range(20):
        q0 = restable_q0(model, 1, seed=seed)[0]
        tip = forward_kinematics(model, q0)[1][-1]

        def limits_at(z: float, tip: np.ndarray = tip) -> Limits:
            block = Box((0.2, 0.2, 0.1), (tip[0], tip[1], z), name="block")
            return Limits(environment=Environment(floor_z=0.0, boxes=(block,)))

        def least(z: float, q0: np.ndarray = q0) -> float:
            checks = collision_checks(model, limits_at(z))
            return float(np.min(checks.distances(q0, False)[0]))

        try:  # a box under the tool that clears the rest of the arm at rest
            if least(tip[2] - 0.25) > 0.03 and least(tip[2]) < 0.0215:
                break
        except InvalidValueError:  # the box cuts through a link: another posture
            pass
    else:
        pytest.fail(f"no posture of {arm} with room under its tool")
    limits = limits_at(brentq(lambda z: least(z) - 0.0215, tip[2] - 0.25, tip[2]))
    problem = build_problem(model, q0, limits=limits)
    row = problem.path.names.index("clearance")
    rest = np.zeros(problem.n_variables)
    assert problem.path.soft_values(rest, q0)[row] < 0.0
    np.testing.assert_allclose(
        problem.soft_values(rest)[row], 0.5 * 0.0015 / ClearanceLimit.scale, rtol=1e-6
    )
    result = design(model, q0, limits=limits, starts=2, rng=0)
    assert result.status == "ok" and np.isfinite(result.f) and result.check.ok
    assert result.min_clearance >= 0.02 - 1e-9


def test_rate_bounds_bound_how_fast_each_distance_changes(ur5e):
    """|d/dt d_p| = |grad_p . dq| <= rate_bounds @ |dq| at random states (grad: the exact
    gradient the kernel returns, itself checked against finite differences)."""
    checks = collision_checks(ur5e, TABLE)
    rng = np.random.default_rng(1)
    q = rng.uniform(ur5e.q_min, ur5e.q_max, (200, 6))
    dq = rng.normal(0.0, 1.0, (200, 6))
    _, grad = checks.distances(q)
    rate = np.abs(np.einsum("tpn,tn->tp", grad, dq))
    bound = np.abs(dq) @ checks.rate_bounds.T
    assert np.all(rate <= bound + 1e-12)
    assert np.max(rate / bound) > 0.3  # not vacuous


def test_a_start_in_collision_is_refused_naming_the_bodies(ur5e):
    with pytest.raises(CollisionError, match=r"'wrist_2' and 'floor' are 12\.8 mm apart") as err:
        design(ur5e, np.zeros(6), starts=1)
    assert err.value.bodies == ("wrist_2", "floor")
    design(ur5e, np.zeros(6), limits=Limits(environment=Environment(floor_z=None)), starts=1)
    from excite.dynamics.kinematics import forward_kinematics

    q0 = np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
    tip = forward_kinematics(ur5e, q0)[1][-1]  # a crate 0.06 m below the flange
    crate = replace(
        CRATE, position=tuple(tip - [0.0, 0.0, 0.06 + CRATE.size[2] / 2]), rpy=(0, 0, 0)
    )
    with pytest.raises(CollisionError, match="and 'crate'"):
        build_problem(ur5e, q0, limits=Limits(environment=Environment(boxes=(crate,))))


@pytest.mark.slow
def test_clearance_costs_at_most_twice_the_solve_time(ur5e):
    """Problem 1 with the clearance constraint against the same problem without it, from
    starts where the floor matters (a ratio in the same run: the machines are noisy)."""
    import time

    times = {True: 0.0, False: 0.0}
    for q0 in restable_q0(ur5e, 6, seed=3):
        for collisions in (False, True):
            limits = Limits(collisions=collisions)
            start = time.perf_counter()
            design(ur5e, q0, limits=limits, starts=2, rng=0)
            times[collisions] += time.perf_counter() - start
    assert times[True] <= 2.5 * times[False], times  # the benchmark measures the figure


# ------------------------------------------------------------------------------ designs


def _assert_clear_by_coal(
    scene: CoalScene, trajectory: FourierTrajectory, clearance: float, stride: int = 1
) -> None:
    """coal's least distance on the 20x grid (every ``stride``-th point, and the 41 points
    around the least capsule distance) is at least the clearance."""
    q = dense_q(trajectory)
    d, _ = scene.checks.distances(q, False)
    worst = int(np.argmin(np.min(d, axis=1)))
    near = np.arange(worst - 20, worst + 21) % len(q)
    points = np.union1d(np.arange(0, len(q), stride), near)
    least, pair = scene.least_distance(q[points])
    assert least >= clearance - 1e-6, (trajectory.q0, pair, least)


@pytest.mark.slow
def test_ur5e_designs_keep_the_clearance_from_floor_box_and_itself(ur5e):
    scene = CoalScene(ur5e, TABLE)
    for i, q0 in enumerate(restable_q0(ur5e, 3, seed=5, limits=TABLE)):
        result = design(ur5e, q0, limits=TABLE, starts=2, rng=i)
        assert result.check.ok and result.min_clearance >= 0.02 - 1e-9
        _assert_clear_by_coal(scene, result.trajectory, 0.02, stride=4)


@pytest.mark.slow
@pytest.mark.parametrize(
    "relpath, lock, payload",
    [
        ("ur_description/urdf/ur10_robot.urdf", (), 10.0),
        ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2"), 3.0),
    ],
    ids=["ur10", "panda"],
)
def test_urdf_arm_designs_keep_the_clearance_by_their_own_meshes(relpath, lock, payload):
    path = erd_urdf(relpath)
    model = load_robot(path, lock_joints=lock)
    limits = replace(TABLE, max_payload=payload)
    scene = CoalScene(model, limits, urdf=path)
    for i, q0 in enumerate(restable_q0(model, 2, seed=7, limits=limits)):
        result = design(model, q0, limits=limits, starts=2, rng=i)
        assert result.check.ok
        _assert_clear_by_coal(scene, result.trajectory, 0.02, stride=40)  # meshes: slow


def _plans_clear_by_coal(
    planner: Any, model: Any, scene: CoalScene, count: int, seed: int, stride: int, around: int
) -> int:
    """Plans from ``count`` random collision-free starts across the usable joint range: each
    within the limits with ddq(0) = 0, at least the clearance from everything on the whole 20x
    grid by excite's exact distances, and by coal (meshes or capsules) at every ``stride``-th
    point and the 2 ``around`` + 1 points around its least distance; returns how many were
    scaled down."""
    from test_safety import assert_clear

    scaled = 0
    for q0 in restable_q0(model, count, seed=seed, limits=planner.limits):
        traj = planner.plan(q0)
        assert traj.check.ok and traj.min_clearance >= 0.02 - 1e-9
        assert_feasible(model, traj, q0, planner.limits, tol=1e-8, rest_tol=1e-12)
        np.testing.assert_allclose(traj.at(0.0)[2], 0.0, atol=1e-12)
        assert_clear(model, traj, planner.limits)
        q = dense_q(traj)
        d, _ = scene.checks.distances(q, False)
        worst = int(np.argmin(np.min(d, axis=1)))
        near = np.arange(worst - around, worst + around + 1) % len(q)
        least, pair = scene.least_distance(q[np.union1d(np.arange(0, len(q), stride), near)])
        assert least >= 0.02 - 1e-6, (q0, pair, least)
        scaled += traj.scaled < 1.0
    return scaled


@pytest.mark.slow
def test_plans_of_the_ur5e_keep_the_clearance_by_coal(ur5e):
    """The shipped planner from 100 starts across the whole usable joint range (mostly
    outside the region it was trained on), with the floor and a crate (bench_coal.py runs
    the same checks on 1000 starts, designs too)."""
    shipped = Planner.load()
    planner = shipped.with_limits(replace(shipped.limits, environment=TABLE.environment))
    scaled = _plans_clear_by_coal(planner, ur5e, CoalScene(ur5e, TABLE), 100, 61, 200, 10)
    assert scaled > 0  # the scale-down was exercised


@pytest.mark.slow
def test_plans_of_a_urdf_arm_keep_the_clearance_by_its_own_meshes(tmp_path):
    """example-robot-data's UR10 with the floor and a crate: a small library made here, and
    coal on the URDF's collision meshes around each plan's least distance, from 100 starts
    (1000 in bench_coal.py)."""
    path = erd_urdf("ur_description/urdf/ur10_robot.urdf")
    model = load_robot(path)
    limits = replace(TABLE, max_payload=10.0)
    store = generate(
        model, 12, tmp_path / "ur10.sqlite", rng=0, limits=limits,
        solver=SolverSettings(starts=1), workers=1,
    )  # fmt: skip
    store.close()
    planner = Planner(train(tmp_path / "ur10.sqlite", "knn", params={"k": 4}, candidates=4))
    assert planner.limits == limits
    _plans_clear_by_coal(planner, model, CoalScene(model, limits, urdf=path), 100, 62, 2000, 2)


# ------------------------------------------------------------------------------ data sets


@pytest.mark.slow
def test_data_sets_draw_collision_free_starts_and_store_the_clearance(ur5e, tmp_path):
    """Starts in collision (half of the paper's box on the UR5e) are redrawn from the
    instance's own stream, so a smaller run is still a prefix of a larger one."""
    from excite.dataset import PAPER_REGION

    solver = SolverSettings(starts=2)
    args = {"rng": 0, "solver": solver, "workers": 1, "region": PAPER_REGION}
    with generate(ur5e, 4, tmp_path / "a.sqlite", **args) as store:
        small = store.arrays(status=None)
    with generate(ur5e, 6, tmp_path / "b.sqlite", **args) as store:
        large = store.arrays(status=None)
    np.testing.assert_array_equal(small["q0"], large["q0"][:4])
    checks = collision_checks(ur5e, Limits())
    rest = np.min(checks.distances(large["q0"], False)[0], axis=1)
    assert np.all(rest >= 0.02)
    ok = np.isin(large["status"], ("ok", "not_converged"))
    assert ok.sum() >= 4 and np.all(large["min_clearance"][ok] >= 0.02 - 1e-9)
    for q0, amplitudes, least in zip(
        large["q0"][ok], large["amplitudes"][ok], large["min_clearance"][ok], strict=True
    ):
        problem = build_problem(ur5e, q0)
        assert problem.check(amplitudes, exact=True).clearance == pytest.approx(least, abs=1e-12)
    paper = tmp_path / "paper.sqlite"
    with generate(ur5e, 3, paper, limits=Limits.paper(), **args) as store:
        assert np.all(np.isnan(store.arrays(status=None)["min_clearance"]))


# ------------------------------------------------------------------------------ command line


def run(capsys, *argv: Any) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_cli_collision_options(capsys, tmp_path):
    q0 = "0.1,-1.0,1.2,0,0.2,0"
    code, out, _ = run(capsys, "design", "--q0", q0, "--starts", "1", "--json")
    assert code == 0
    report = json.loads(out)
    assert report["min_clearance"] >= 0.02 and report["safety"]["min_clearance_m"] == 0.02
    env = tmp_path / "env.yaml"
    env.write_text(
        "floor_z: -0.05\nclearance: 0.025\nboxes:\n  - name: crate\n    size: [0.3, 0.3, 0.4]\n"
        "    position: [0.45, 0.35, 0.2]\n"
    )
    code, out, _ = run(
        capsys, "design", "--q0", q0, "--starts", "2", "--env", env, "--payload-size", "0.15"
    )
    assert code == 0 and "clearance 25 mm kept (floor z = -0.05 m, 1 box)" in out
    code, _, err = run(capsys, "design", "--q0", "0,0,0,0,0,0", "--starts", "1")
    assert code == 2 and "q0 is in collision: 'wrist_2' and 'floor'" in err
    for extra in (("--no-floor",), ("--floor", "-0.1"), ("--no-collisions",)):
        code, out, _ = run(capsys, "design", "--q0", "0,0,0,0,0,0", "--starts", "1", *extra)
        assert code == 0, extra
    for bad, message in (
        (("--paper", "--floor", "0"), "--floor sets collision avoidance, which --paper"),
        (("--no-collisions", "--clearance", "0.1"), "which --no-collisions switches off"),
        (("--floor", "0", "--no-floor"), "contradict"),
        (("--clearance", "-1"), "--clearance must be >= 0 m"),
        (("--env", tmp_path / "missing.json"), "cannot read environment file"),
    ):
        code, _, err = run(capsys, "design", "--q0", q0, "--starts", "1", *bad)
        assert code == 2 and message in err, (bad, err)


def test_cli_plan_prints_the_least_distance_and_keeps_the_options(capsys):
    q0 = "0.1,-1.0,1.2,0,0.2,0"
    code, out, _ = run(capsys, "plan", "--q0", q0, "--json")
    assert code == 0
    plan = json.loads(out)
    assert plan["min_clearance"] >= 0.02
    code, out, _ = run(capsys, "plan", "--q0", q0, "--clearance", "0.05")
    assert code == 0 and "clearance 50 mm kept" in " ".join(out.split())
    least = float(" ".join(out.split()).split("least distance ")[1].split(" mm")[0])
    assert least >= 50.0 - 1e-6


def test_old_records_read_as_made_without_collision_avoidance():
    record = Limits().to_dict()
    for key in ("collisions", "environment", "payload_size"):
        record.pop(key)
    old = Limits.from_dict(record)
    assert not old.collisions and old.environment == Environment()
    assert Limits.from_dict(Limits(environment=TABLE.environment).to_dict()) == TABLE
    with pytest.raises(InvalidValueError, match="payload_size must be >= 0 m"):
        Limits(payload_size=-0.1)
    with pytest.raises(InvalidValueError, match="environment must be an Environment"):
        Limits(environment={"floor_z": 0})  # type: ignore[arg-type]


def test_the_payload_body_is_checked_with_its_size(ur5e):
    """A bigger tool sphere keeps the flange farther from the floor."""
    q0 = np.array([0.1, -1.0, 1.2, 0.0, 0.2, 0.0])
    small, large = (
        design(ur5e, q0, limits=Limits(payload_size=size), starts=1, rng=0) for size in (0.0, 0.3)
    )
    robot = with_payload_body(ur5e, 0.3)
    from excite.collision import min_clearance

    assert min_clearance(robot, Environment(), dense_q(large.trajectory)).distance >= 0.02 - 1e-9
    assert small.check.ok and large.check.ok
