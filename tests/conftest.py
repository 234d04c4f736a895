"""Shared fixtures: the built-in robots, example-robot-data URDF arms, a seeded generator, random
payloads, a converter from our :class:`~excite.robot.RobotModel` to a pinocchio model, and the
feasibility check every trajectory (designed or planned) must pass.

Nothing here imports pinocchio or MuJoCo at module level, so the rest of the suite runs
without them; tests that need them call ``pytest.importorskip``.
"""

from __future__ import annotations

import glob
import os
import site
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

_ERD_SUBDIR = os.path.join("cmeel.prefix", "share", "example-robot-data", "robots")


def _site_dirs() -> list[str]:
    dirs: list[str] = []
    try:
        dirs += site.getsitepackages()
    except AttributeError:  # some virtualenvs lack it
        pass
    try:
        dirs.append(site.getusersitepackages())
    except AttributeError:
        pass
    dirs += [p for p in sys.path if p.endswith("site-packages")]
    for prefix in {sys.prefix, sys.base_prefix}:
        dirs += glob.glob(os.path.join(prefix, "lib", "python3*", "site-packages"))
        dirs += glob.glob(os.path.join(prefix, "Lib", "site-packages"))
    return list(dict.fromkeys(dirs))


@cache
def erd_robots_dir() -> Path | None:
    """The example-robot-data ``robots`` folder (cmeel wheel layout), or None."""
    for base in _site_dirs():
        candidate = Path(base) / _ERD_SUBDIR
        if candidate.is_dir():
            return candidate
    for prefix in {sys.prefix, sys.base_prefix}:  # a conda / system install
        candidate = Path(prefix) / "share" / "example-robot-data" / "robots"
        if candidate.is_dir():
            return candidate
    return None


def erd_urdf(relpath: str) -> Path:
    """Path of an example-robot-data URDF (relative to its ``robots`` folder), or skip."""
    root = erd_robots_dir()
    if root is None:
        pytest.skip("example-robot-data not installed")
    path = root / relpath
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {relpath}")
    return path


@dataclass(frozen=True)
class ArmSpec:
    """One URDF arm: which file, which joints to lock (name -> value) and the expected chain."""

    name: str
    relpath: str
    n_joints: int
    lock_joints: Mapping[str, float] = field(default_factory=dict)
    tip_link: str | None = None

    @property
    def path(self) -> Path:
        return erd_urdf(self.relpath)

    def load(self) -> Any:
        from excite.robot import load_urdf

        model = load_urdf(self.path, tip_link=self.tip_link, lock_joints=dict(self.lock_joints))
        assert model.n_joints == self.n_joints, (self.name, model.joint_names)
        return model


# Chains, from the URDFs (grep '<joint'):
# - ur5 / ur10: world -fixed-> base_link -> 6 revolute joints -> wrist_3_link, with fixed ee_link
#   and tool0 merged into wrist_3_link (the payload frame is wrist_3_link's).
# - kinova (j2s6s200): 3 continuous + 3 revolute joints; its finger joints are already fixed in
#   this URDF, so they are merged into j2s6s200_link_6 and nothing needs locking (6 joints).
# - z1: 6 revolute joints, then gripperStator (fixed) and the revolute jointGripper, which must
#   be locked so that the chain ends at link06 (the gripper bodies are merged into it).
ARMS: tuple[ArmSpec, ...] = (
    ArmSpec("ur5", "ur_description/urdf/ur5_robot.urdf", 6),
    ArmSpec("ur10", "ur_description/urdf/ur10_robot.urdf", 6),
    ArmSpec("kinova", "kinova_description/robots/kinova.urdf", 6),
    ArmSpec("z1", "z1_description/urdf/z1.urdf", 6, lock_joints={"jointGripper": 0.0}),
)
ARM_IDS = [a.name for a in ARMS]


@pytest.fixture(params=ARMS, ids=ARM_IDS)
def arm(request: pytest.FixtureRequest) -> ArmSpec:
    """Each URDF arm in turn (skips when example-robot-data is missing)."""
    spec: ArmSpec = request.param
    erd_urdf(spec.relpath)
    return spec


@pytest.fixture
def arms() -> tuple[ArmSpec, ...]:
    """The list of URDF arms."""
    return ARMS


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def ur5e() -> Any:
    """The built-in UR5e (RobotModel is immutable, so one instance serves every test)."""
    from excite.robot import load_robot

    return load_robot("ur5e")


@pytest.fixture(scope="session")
def puma560() -> Any:
    from excite.robot import load_robot

    return load_robot("puma560")


def assert_feasible(
    model: Any,
    trajectory: Any,
    q0: Any,
    limits: Any = None,
    tol: float = 1e-9,
    rest_tol: float = 1e-12,
) -> tuple[Any, Any]:
    """``trajectory`` starts from ``q0`` and satisfies (14)-(18) to ``tol`` against
    ``joint_bounds(model, q0, limits)``; its true peaks on a dense grid stay inside those bounds,
    it starts at rest in q0 (to ``rest_tol``) and its positions stay inside the joint limits.
    Returns (bounds, peak motion)."""
    from excite.trajectory import Limits, constraint_violation, joint_bounds, peak_motion

    np.testing.assert_array_equal(trajectory.q0, q0)
    bounds = joint_bounds(model, q0, limits or Limits())
    violation = constraint_violation(trajectory.amplitudes, trajectory.spec, bounds)
    assert violation <= tol, (q0, violation)
    peak = peak_motion(trajectory)
    assert np.all(peak.q_offset <= bounds.q_range + tol), (q0, peak.q_offset, bounds.q_range)
    assert np.all(peak.dq <= bounds.dq_max + tol), (q0, peak.dq, bounds.dq_max)
    assert np.all(peak.ddq <= bounds.ddq_max + tol), (q0, peak.ddq, bounds.ddq_max)
    q, dq, _ = trajectory.at(0.0)
    np.testing.assert_allclose(q, q0, rtol=0, atol=rest_tol)
    np.testing.assert_allclose(dq, 0.0, rtol=0, atol=rest_tol)
    q_dense = trajectory.at(np.linspace(0.0, trajectory.spec.duration, 2001))[0]
    assert np.all(q_dense >= model.q_min - 1e-12) and np.all(q_dense <= model.q_max + 1e-12)
    return bounds, peak


def random_states(rng: np.random.Generator, n_samples: int, n: int) -> tuple[np.ndarray, ...]:
    """Random (q, dq, ddq), each (n_samples, n): q ~ N(0, 1.5), dq ~ N(0, 1), ddq ~ N(0, 2)."""
    q = rng.normal(0.0, 1.5, size=(n_samples, n))
    dq = rng.normal(0.0, 1.0, size=(n_samples, n))
    ddq = rng.normal(0.0, 2.0, size=(n_samples, n))
    return q, dq, ddq


def random_payload(rng: np.random.Generator) -> Any:
    """A random physically consistent payload: a solid box of random size, mass and COM,
    rotated at random (its principal moments then satisfy the triangle inequality)."""
    from excite.rigid_body import InertialParameters
    from excite.rigid_body.inertia import consistency_violations

    mass = float(rng.uniform(0.2, 5.0))
    size = rng.uniform(0.02, 0.3, size=3)
    com = rng.normal(0.0, 0.08, size=3)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(rot) < 0:
        rot[:, 0] = -rot[:, 0]
    box = InertialParameters.box(mass, size)
    payload = box.transformed(rot, com)
    assert not consistency_violations(payload.to_phi()), payload
    return payload


@pytest.fixture
def make_states():
    return random_states


@pytest.fixture
def make_payload():
    return random_payload


@pytest.fixture
def to_pinocchio():
    """The converter :func:`excite.testing.to_pinocchio` (as a fixture, so tests need no import)."""
    from excite.testing import to_pinocchio

    return to_pinocchio


# Limits as data sets and model files recorded them before torque limits were a constraint
# (format 2; the shipped model among them).
LIMITS_BEFORE_TORQUE_CONSTRAINTS = {
    "q_range": np.pi / 4,
    "dq_max": None,
    "ddq_max": 4.0,
    "use_robot_limits": True,
    "zero_initial_acceleration": False,
    "torque_payload_mass": None,
    "torque_payload_radius": 0.1,
}


def rest_check(model: Any, limits: Any = None) -> Any:
    """q0 -> whether the arm can rest in q0 under ``limits`` (default: the defaults): clear of
    the floor and itself, and holding its payload; one Problem 1 set-up shared by every call."""
    from excite.exceptions import InvalidValueError
    from excite.excitation import ExcitationObjective
    from excite.excitation.problem import ExcitationProblem, path_constraints
    from excite.trajectory import Limits, TrajectorySpec
    from excite.trajectory.feasible_set import FeasibleSet

    feasible = FeasibleSet(model, TrajectorySpec(), limits or Limits(), False)
    path = path_constraints(model, feasible.spec, feasible.limits, False)
    objective = ExcitationObjective(model, np.zeros(model.n_joints), feasible.spec)

    def ok(q0: Any) -> bool:
        try:
            ExcitationProblem.start_at(objective, feasible, q0, path)
        except InvalidValueError:  # CollisionError, StartConfigurationError
            return False
        return True

    return ok


def restable_q0(model: Any, n: int, seed: int, limits: Any = None) -> np.ndarray:
    """n start configurations (n, dof) across the usable joint range (the data sets' default
    region: the joint limits less the q-range, within +-pi) where the arm can rest under
    ``limits`` (see :func:`rest_check`)."""
    from excite.dataset import joint_limit_region
    from excite.trajectory import Limits

    limits = limits or Limits()
    box = joint_limit_region(model, limits)
    rng, ok = np.random.default_rng(seed), rest_check(model, limits)
    out: list[np.ndarray] = []
    while len(out) < n:
        q0 = rng.uniform(box[:, 0], box[:, 1])
        if ok(q0):
            out.append(q0)
    return np.array(out)


def collision_free_draw(model: Any, draw: Any, limits: Any = None) -> np.ndarray:
    """The first of ``draw()``'s start configurations where the arm can rest (see
    :func:`rest_check`)."""
    ok = rest_check(model, limits)
    for _ in range(1000):
        q0 = np.asarray(draw(), dtype=float)
        if ok(q0):
            return q0
    raise AssertionError("no collision-free start in 1000 draws")


def mid_range_design(
    model: Any, seed: int, per_joint: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """q0 in the middle of the joint ranges and a random feasible x there (no collision or torque
    limits), for criterion checks on any robot."""
    from excite.excitation import build_problem
    from excite.trajectory import Limits

    low, high = np.asarray(model.q_min, float), np.asarray(model.q_max, float)
    bounded = np.isfinite(low) & np.isfinite(high)
    q0 = np.zeros(model.n_joints)
    q0[bounded] = 0.5 * (low[bounded] + high[bounded])
    limits = Limits(collisions=False, torque_limits=False)
    problem = build_problem(model, q0, limits=limits, per_joint=per_joint)
    return q0, problem.random_start(np.random.default_rng(seed)).vector


def friction_blocks(objective: Any, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An independent reference for criterion 'friction': the weighted, scaled Y_L (N n, 10) of
    a weighted objective at x and its friction columns (N n, 2 n), rows as in ``regressor``:
    joint i's columns dq_i and tanh(dq_i / SMOOTHING), weighted, in joint i's rows."""
    from excite.excitation.friction import SMOOTHING

    w = objective.weights(x)
    y = objective.regressor(x) * w[:, None] * objective.weighting.scale
    velocity = objective._states(x)[1]  # (n, N)
    n = velocity.shape[0]
    columns = np.zeros((y.shape[0], 2 * n))
    for i in range(n):
        columns[i::n, 2 * i] = velocity[i]
        columns[i::n, 2 * i + 1] = np.tanh(velocity[i] / SMOOTHING)
    return y, columns * w[:, None]


def marginal_information(y: np.ndarray, friction: np.ndarray) -> np.ndarray:
    """phi's information with friction estimated too: the inverse of phi's block of the inverse
    of the full information (dropping friction columns that are zero: a joint at rest)."""
    friction = friction[:, np.abs(friction).max(axis=0) > 0]
    full = np.hstack([y, friction])
    return np.asarray(np.linalg.inv(np.linalg.inv(full.T @ full)[:10, :10]))


def small_arm_urdf(path: Path, link: float = 0.0083) -> Path:
    """A 6-joint arm of ``link`` m links (axes z y y x y z, 3 mm cylinders): a 5 cm arm by
    default, as a URDF file at ``path``."""
    inertial = (
        f'<inertial><origin xyz="0 0 {link / 2}"/><mass value="0.02"/><inertia ixx="1.5e-7" '
        'iyy="1.5e-7" izz="1.5e-7" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    body = (
        f'<collision><origin xyz="0 0 {link / 2}"/><geometry><cylinder radius="0.003" '
        f'length="{link}"/></geometry></collision>'
    )
    parts = [f'<robot name="small"><link name="l0">{inertial}</link>']
    for i, axis in enumerate(("0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "0 0 1"), 1):
        parts.append(
            f'<link name="l{i}">{inertial}{body}</link><joint name="j{i}" type="revolute">'
            f'<parent link="l{i - 1}"/><child link="l{i}"/><origin xyz="0 0 {link}"/>'
            f'<axis xyz="{axis}"/><limit lower="-3" upper="3" effort="100" velocity="2"/></joint>'
        )
    path.write_text("".join(parts) + "</robot>")
    return path
