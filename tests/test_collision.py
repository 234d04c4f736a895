"""Signed distances and their gradients (excite.collision) against coal and finite differences,
the built-in arms' collision bodies, start checks, and the robot model's collision field."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from excite.collision import Box, Environment, check_start, collision_model, min_clearance
from excite.collision.distance import CollisionModel
from excite.dynamics.kinematics import forward_kinematics
from excite.exceptions import CollisionError, InvalidValueError, RobotModelError
from excite.robot import load_robot
from excite.robot.builtin import PUMA560_ALWAYS_NEAR, UR5E_ALWAYS_NEAR, with_builtin_collision
from excite.robot.geometry import (
    Capsule,
    CollisionGeometry,
    adjacent_pairs,
    always_near_pairs,
    rotation_from_rpy,
)
from excite.robot.model import RobotModel, robot_mismatch, with_payload_body

coal = pytest.importorskip("coal")

UR_HOME = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])
# Corke's named PUMA 560 poses: ready (arm straight up) and stretch (forearm out)
PUMA_POSES = (
    np.array([0.0, np.pi / 2, -np.pi / 2, 0, 0, 0]),
    np.array([0.0, 0, -np.pi / 2, 0, 0, 0]),
)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return rot * np.sign(np.linalg.det(rot))


def chain(rng: np.random.Generator, capsules: tuple[Capsule, ...]) -> RobotModel:
    """A random 4-joint arm (joint 3 prismatic) carrying ``capsules``, no pair allowed."""
    n = 4
    placements = np.tile(np.eye(4), (n, 1, 1))
    for i in range(n):
        placements[i, :3, :3] = random_rotation(rng)
        placements[i, :3, 3] = rng.normal(0.0, 0.3, 3)
    return RobotModel(
        name="chain",
        joint_names=tuple(f"j{i}" for i in range(n)),
        placements=placements,
        axes=rng.normal(size=(n, 3)),
        prismatic=np.array([False, False, True, False]),
        link_phi=np.zeros((n, 10)),
        q_min=-np.inf,
        q_max=np.inf,
        dq_max=np.inf,
        ddq_max=np.inf,
        tau_max=np.inf,
        collision=CollisionGeometry(capsules),
    )


def random_capsule(rng: np.random.Generator, name: str, frame: int) -> Capsule:
    a = rng.normal(0.0, 0.2, 3)
    b = a if rng.random() < 0.2 else a + rng.normal(0.0, 0.3, 3)  # some spheres
    return Capsule(name, frame, a, b, float(rng.uniform(0.02, 0.15)))


def world_ends(model: RobotModel, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Every body's segment in the base frame, from forward_kinematics (independent of the
    distance kernel's own kinematics)."""
    rot, pos = forward_kinematics(model, q)
    rot = np.concatenate([np.eye(3)[None], rot])
    pos = np.concatenate([np.zeros((1, 3)), pos])
    assert model.collision is not None
    return {
        c.name: (rot[c.frame] @ c.a + pos[c.frame], rot[c.frame] @ c.b + pos[c.frame], c.radius)
        for c in model.collision.capsules
    }


def coal_capsule(a: np.ndarray, b: np.ndarray, radius: float) -> tuple[object, object]:
    """A coal shape and pose for the capsule [a, b] of ``radius`` (a sphere if a == b)."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    if length < 1e-12:
        return coal.Sphere(radius), coal.Transform3s(np.eye(3), a)
    z = axis / length
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    return coal.Capsule(radius, length), coal.Transform3s(rot, 0.5 * (a + b))


def coal_distance(
    s1: object, t1: object, s2: object, t2: object
) -> tuple[float, np.ndarray, np.ndarray]:
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.enable_signed_distance = True
    request.gjk_tolerance = request.epa_tolerance = 1e-10
    coal.distance(s1, t1, s2, t2, request, result)
    return (
        result.min_distance,
        np.array(result.getNearestPoint1()),
        np.array(result.getNearestPoint2()),
    )


def check_witnesses(d: float, w: np.ndarray, ref: tuple[float, np.ndarray, np.ndarray]) -> None:
    """Our distance equals coal's, and so do the witness points (unique in general position)."""
    ref_d, p1, p2 = ref
    assert d == pytest.approx(ref_d, abs=1e-7)
    np.testing.assert_allclose(np.linalg.norm(w[0] - w[1]), abs(d), atol=1e-9)
    np.testing.assert_allclose(w[0], p1, atol=2e-5)
    np.testing.assert_allclose(w[1], p2, atol=2e-5)


@pytest.mark.slow
def test_capsule_pairs_match_coal():
    """Capsule-capsule and sphere pairs, apart and overlapping, at random poses of a random
    chain: signed distance and witness points equal coal's (GJK/EPA)."""
    rng = np.random.default_rng(1)
    signs = []
    for trial in range(60):
        caps = (random_capsule(rng, "A", 1), random_capsule(rng, "B", 4))
        model = chain(rng, caps)
        env = Environment(floor_z=None)
        cm = collision_model(model, env)
        assert cm.pairs == (("A", "B"),)
        q = rng.normal(0.0, 1.5, (5, 4))
        dist, points = cm.witness_points(q)
        for t in range(len(q)):
            ends = world_ends(model, q[t])
            ref = coal_distance(*coal_capsule(*ends["A"]), *coal_capsule(*ends["B"]))
            check_witnesses(dist[t, 0], points[t, 0], ref)
            signs.append(np.sign(dist[t, 0]))
        del trial
    assert -1 in signs and 1 in signs  # both regimes were tested


def test_capsule_floor_matches_coal_halfspace():
    rng = np.random.default_rng(2)
    seen_negative = False
    for _ in range(30):
        model = chain(rng, (random_capsule(rng, "A", 3),))
        floor_z = float(rng.uniform(-0.3, 0.3))
        cm = collision_model(model, Environment(floor_z=floor_z))
        assert cm.pairs == (("A", "floor"),)
        q = rng.normal(0.0, 1.5, (5, 4))
        dist, points = cm.witness_points(q)
        plane = coal.Halfspace(np.array([0.0, 0.0, 1.0]), floor_z)
        for t in range(len(q)):
            shape, pose = coal_capsule(*world_ends(model, q[t])["A"])
            ref_d, p1, _ = coal_distance(shape, pose, plane, coal.Transform3s())
            assert dist[t, 0] == pytest.approx(ref_d, abs=1e-9)
            np.testing.assert_allclose(points[t, 0, 0], p1, atol=1e-9)
            assert points[t, 0, 1, 2] == pytest.approx(floor_z)
            seen_negative |= dist[t, 0] < 0
    assert seen_negative


@pytest.mark.parametrize("inside", [False, True], ids=["apart-or-touching", "penetrating"])
def test_capsule_box_matches_coal(inside: bool):
    """Exact segment-box distance (apart) and penetration depth (inside), random box poses:
    equal to coal's GJK/EPA, and so are the witness points."""
    rng = np.random.default_rng(3 + inside)
    signs = []
    for _ in range(40):
        model = chain(rng, (random_capsule(rng, "A", 2),))
        q = rng.normal(0.0, 1.5, 4)
        a, b, radius = world_ends(model, q)["A"]
        size = rng.uniform(0.05, 0.6, 3)
        centre = 0.5 * (a + b) + (rng.normal(0.0, 0.05, 3) if inside else rng.normal(0.0, 0.4, 3))
        box = Box(tuple(size), tuple(centre), tuple(rng.uniform(-np.pi, np.pi, 3)), "crate")
        cm = collision_model(model, Environment(floor_z=None, boxes=(box,)))
        assert cm.pairs == (("A", "crate"),)
        dist, points = cm.witness_points(q)
        shape, pose = coal_capsule(a, b, radius)
        ref = coal_distance(shape, pose, coal.Box(*size), coal.Transform3s(box.rotation, centre))
        check_witnesses(dist[0], points[0], ref)
        signs.append(np.sign(dist[0]))
    assert (-1 in signs) if inside else (1 in signs)


def test_segment_crossing_a_box_edge():
    """A thin capsule through a box near an edge: the depth is along an edge cross direction
    (not a face normal), as coal finds."""
    box = Box((0.4, 0.4, 0.4), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "cube")
    a, b = np.array([0.17, 0.3, -0.2]), np.array([0.3, 0.17, 0.2])  # cuts the x-y edge
    model = RobotModel(
        name="one",
        joint_names=("j",),
        placements=np.eye(4)[None],
        axes=[[0.0, 0.0, 1.0]],
        prismatic=[False],
        link_phi=np.zeros((1, 10)),
        q_min=-np.inf,
        q_max=np.inf,
        dq_max=np.inf,
        ddq_max=np.inf,
        tau_max=np.inf,
        collision=CollisionGeometry((Capsule("rod", 1, a, b, 0.01),)),
    )
    cm = collision_model(model, Environment(floor_z=None, boxes=(box,)))
    dist, points = cm.witness_points(np.zeros(1))
    shape, pose = coal_capsule(a, b, 0.01)
    ref = coal_distance(shape, pose, coal.Box(0.4, 0.4, 0.4), coal.Transform3s())
    check_witnesses(dist[0], points[0], ref)
    normal = (points[0, 0] - points[0, 1]) / dist[0]
    assert abs(normal[0]) > 0.5 and abs(normal[1]) > 0.5  # diagonal: an edge direction


def random_scene_model(model: RobotModel, boxes: tuple[Box, ...]) -> CollisionModel | None:
    """The collision model of a random chain on a floor at z = -0.1 with ``boxes``, or None
    where a body is through the floor or a box in every configuration (refused as such)."""
    with warnings.catch_warnings():  # a pair that never gets clear is left out, and said so
        warnings.simplefilter("ignore")
        try:
            return collision_model(model, Environment(floor_z=-0.1, boxes=boxes, clearance=0.0))
        except InvalidValueError as err:
            assert "placed through the arm" in str(err)
            return None


def test_gradients_match_finite_differences():
    """d(d)/dq of every pair kind (self, floor, box; apart and penetrating; revolute and
    prismatic joints) equals central finite differences."""
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(10):
        caps = tuple(
            random_capsule(rng, name, frame)
            for name, frame in zip("ABCD", (0, 1, 3, 4), strict=True)
        )
        model = chain(rng, caps)
        boxes = (
            Box(tuple(rng.uniform(0.2, 0.8, 3)), tuple(rng.normal(0, 0.3, 3)), (0.3, -0.2, 1.0)),
        )
        cm = random_scene_model(model, boxes)
        if cm is None:
            continue
        checked += 1
        q = rng.normal(0.0, 1.5, (6, 4))
        dist, grad = cm.distances(q)
        assert grad is not None and grad.shape == (6, len(cm.pairs), 4)
        step = 1e-6
        for k in range(4):
            dq = np.zeros(4)
            dq[k] = step
            fd = (cm.distances(q + dq, False)[0] - cm.distances(q - dq, False)[0]) / (2 * step)
            np.testing.assert_allclose(grad[..., k], fd, atol=2e-6, err_msg=f"joint {k}")
        assert np.any(dist < 0) and np.any(dist > 0)
        # a body is moved only by the joints before its frame: frame 0 ('A') vs the box is not
        # even a pair, and 'B' (frame 1) vs the floor depends on joint 1 alone
        if ("B", "floor") in cm.pairs:
            i = cm.pairs.index(("B", "floor"))
            np.testing.assert_array_equal(grad[:, i, 1:], 0.0)
    assert checked >= 5


@pytest.mark.parametrize("count", [1, 127, 128, 129, 300])
def test_distances_alone_equal_the_full_kernels(count: int):
    """The distances without gradients come from a samples-innermost kernel of their own
    (blocks of configurations): equal to the full kernel's (checked against coal above) for
    every pair kind (capsules, spheres, floor, boxes apart and penetrating), revolute and
    prismatic joints, and batches that end inside a block."""
    rng = np.random.default_rng(11 + count)
    checked = 0
    for _ in range(10):
        caps = tuple(
            random_capsule(rng, name, frame)
            for name, frame in zip("ABCDE", (0, 1, 2, 3, 4), strict=True)
        )
        model = chain(rng, caps)
        boxes = (
            Box(tuple(rng.uniform(0.2, 0.8, 3)), tuple(rng.normal(0, 0.3, 3)), (0.3, -0.2, 1.0)),
        )
        cm = random_scene_model(model, boxes)
        if cm is None:
            continue
        checked += 1
        q = rng.normal(0.0, 1.5, (count, 4))
        alone, none = cm.distances(q, gradient=False)
        full, _ = cm.distances(q, gradient=True)
        assert none is None and alone.shape == full.shape == (count, len(cm.pairs))
        np.testing.assert_allclose(alone, full, rtol=0, atol=1e-12)
        np.testing.assert_allclose(alone, cm.witness_points(q)[0], rtol=0, atol=1e-12)
        if count > 100:
            assert np.any(full < 0) and np.any(full > 0)
    assert checked >= 3


def test_interval_bounds_follow_the_rate_bound(ur5e):
    """CollisionModel.interval_bounds: between configurations j and j+1 (the last wrapping to
    the first), min(d_j, d_j+1, (d_j + d_j+1 - h R_p . v_j) / 2) with v_j the joints' speed
    bound over the interval; the pairs and intervals below the margin flagged, the least bound
    above it and the least distance returned."""
    cm = collision_model(ur5e)
    rng = np.random.default_rng(8)
    n_pairs, count, step, margin = len(cm.pairs), 50, 0.04, 0.02
    for _ in range(5):
        d = rng.uniform(0.015, 0.4, (n_pairs, count))
        speed, accel = rng.uniform(0.0, 0.5, (6, count)), rng.uniform(0.0, 1.0, 6)
        least, bound, pairs, intervals = cm.interval_bounds(d, speed, accel, step, margin)
        v = 0.5 * (speed + np.roll(speed, -1, axis=1) + step * accel[:, None])  # (n, N)
        following = np.roll(d, -1, axis=1)
        low = np.minimum(
            np.minimum(d, following), 0.5 * (d + following - step * cm.rate_bounds @ v)
        )
        below = low < margin
        assert least == d.min()
        assert bound == pytest.approx(low[~below].min(), rel=1e-14)
        np.testing.assert_array_equal(pairs, below.any(axis=1))
        np.testing.assert_array_equal(intervals, below.any(axis=0))
        assert below.any() and not below.all()


def test_batch_shapes_and_input_errors(ur5e):
    cm = collision_model(ur5e)
    n_pairs = len(cm.pairs)
    d, g = cm.distances(np.zeros((2, 3, 6)))
    assert d.shape == (2, 3, n_pairs) and g is not None and g.shape == (2, 3, n_pairs, 6)
    d1, none = cm.distances(np.zeros(6), gradient=False)
    assert d1.shape == (n_pairs,) and none is None
    np.testing.assert_allclose(d1, d[0, 0], rtol=0, atol=1e-12)  # another kernel: rounding
    with pytest.raises(Exception, match=r"q must have shape \(\.\.\., 6\)"):
        cm.distances(np.zeros(5))
    with pytest.raises(InvalidValueError, match="NaN or inf"):
        cm.distances(np.full(6, np.nan))


# --- the built-in arms -------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
def test_builtin_allowed_pairs_are_adjacent_or_always_near(name: str):
    """The documented always-near pairs are exactly those no motion separates (the grid
    search finds them and no other), and every other pair is checked."""
    model = load_robot(name)
    geometry = model.collision
    assert geometry is not None
    documented = {
        tuple(sorted(p)) for p in {"ur5e": UR5E_ALWAYS_NEAR, "puma560": PUMA560_ALWAYS_NEAR}[name]
    }
    arrays = (model.placements, model.axes, model.prismatic, model.q_min, model.q_max)
    assert always_near_pairs(geometry.capsules, *arrays) == documented
    assert geometry.allowed == frozenset(adjacent_pairs(geometry.capsules) | documented)


@pytest.mark.parametrize("name", ["ur5e", "puma560"])
def test_builtin_arm_upright_is_collision_free(name: str):
    """q = 0 and the UR home pose (the PUMA's ready and stretch poses) are free of self- and
    floor collisions (with the payload sphere too); the UR home keeps the default clearance."""
    model = with_payload_body(load_robot(name))
    for q in (np.zeros(6), *((UR_HOME,) if name == "ur5e" else PUMA_POSES)):
        found = min_clearance(model, Environment(), q)
        assert found.distance > 0, (name, q, found)
    if name == "ur5e":
        assert check_start(model, Environment(), UR_HOME).distance >= 0.02


def test_ur5e_bodies_match_its_published_dimensions(ur5e):
    """The UR5e capsules follow the DH lengths: at q = 0 the arm lies along -x at the shoulder
    height d1, the upper arm 0.138 m to the side, and the flange (payload) at d1 - d5."""
    model = with_payload_body(ur5e)
    ends = world_ends(model, np.zeros(6))
    np.testing.assert_allclose(ends["upper_arm"][1], [-0.425, -0.138, 0.1625], atol=1e-12)
    np.testing.assert_allclose(ends["forearm"][1], [-0.8172, -0.007, 0.1625], atol=1e-12)
    np.testing.assert_allclose(ends["payload"][0], [-0.8172, -0.2329, 0.1625 - 0.0997], atol=1e-12)
    assert ends["payload"][2] == 0.05  # the default 0.1 m diameter


def test_folding_into_the_floor_is_detected(ur5e):
    """The upper arm lowered 60 degrees below horizontal puts the forearm and wrist under the
    mounting plane: detected, negative, against the floor."""
    q = np.array([0.0, np.pi / 3, 0.0, 0.0, 0.0, 0.0])
    found = min_clearance(ur5e, Environment(), q)
    assert found.distance < -0.2 and found.pair is not None and found.pair[1] == "floor"
    assert found.points is not None and found.points[1, 2] == 0.0
    assert found.points[0, 2] == pytest.approx(found.distance)
    # over a batch, the worst sample is found
    batch = np.stack([UR_HOME, q, UR_HOME])
    assert min_clearance(ur5e, None, batch).sample == 1


def test_self_collision_is_detected(ur5e):
    """The elbow folded shut drives the wrist into the upper arm or shoulder (a self pair)."""
    q = np.array([0.0, -np.pi / 2, 3.0, 0.0, 0.0, 0.0])
    found = min_clearance(ur5e, Environment(floor_z=None), q)
    assert found.distance < 0 and found.pair is not None
    assert "floor" not in found.pair and not ur5e.collision.allows(*found.pair)


def test_check_start_names_the_bodies(ur5e):
    q0 = np.array([0.0, np.pi / 3, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(
        CollisionError, match=r"q0 is in collision: '\w+' and 'floor' penetrate by"
    ) as info:
        check_start(ur5e, Environment(), q0)
    err = info.value
    assert isinstance(err, InvalidValueError) and "\n" not in str(err)
    assert err.bodies is not None and err.bodies[1] == "floor" and err.distance < 0
    assert err.clearance == 0.02
    # closer than the clearance but not touching: 'apart', with the distance in mm; the
    # wrist 3 body ends 0.188 m to the side at the UR home, 0.05 m thick: 12.1 mm from the shelf
    shelf = (Box((0.2, 0.2, 0.2), (0.0, -0.35, 1.08), name="shelf"),)
    found = min_clearance(ur5e, Environment(boxes=shelf), UR_HOME)
    assert found.pair == ("wrist_3", "shelf") and found.distance == pytest.approx(
        0.25 - 0.1333 - 0.0996 + 0.045 - 0.05
    )
    with pytest.raises(CollisionError, match=r"'wrist_3' and 'shelf' are 12.1 mm apart"):
        check_start(ur5e, Environment(boxes=shelf), UR_HOME)
    assert check_start(ur5e, Environment(boxes=shelf, clearance=0.01), UR_HOME).pair == found.pair


def test_boxes_and_floor_options(ur5e):
    """No floor: no floor pairs; the base (frame 0) is never checked against the environment;
    the shoulder (frame 1, turning about the vertical) is checked against boxes only."""
    env = Environment(floor_z=None, boxes=(Box((0.1, 0.1, 0.1), (1.0, 0.0, 0.0)),))
    pairs = collision_model(ur5e, env).pairs
    assert not [p for p in pairs if p[1] == "floor"]
    assert ("shoulder", "box1") in pairs and ("base", "box1") not in pairs
    pairs = collision_model(ur5e, Environment()).pairs
    assert ("shoulder", "floor") not in pairs and ("upper_arm", "floor") in pairs


def test_a_robot_without_geometry_has_nothing_to_check(ur5e):
    from dataclasses import replace

    bare = replace(ur5e, collision=None)
    assert collision_model(bare).pairs == ()
    found = min_clearance(bare, None, np.zeros(6))
    assert found.distance == np.inf and found.pair is None


# --- the robot model's collision field ----------------------------------------------------------


def test_collision_geometry_round_trips_and_stays_out_of_the_hash(ur5e):
    model = with_payload_body(ur5e, 0.2)
    back = RobotModel.from_dict(model.to_dict())
    assert back.collision is not None and model.collision is not None
    assert back.collision.to_dict() == model.collision.to_dict()
    assert back.content_hash == ur5e.content_hash == model.content_hash
    assert "same content" in robot_mismatch("x", ur5e, model)
    assert model.collision.names[-1] == "payload"
    assert model.collision.capsules[-1].radius == 0.1
    assert with_payload_body(model, 0).collision.to_dict() == ur5e.collision.to_dict()
    # a dict without the field (stored before it existed) loads with collision None
    data = ur5e.to_dict()
    del data["collision"]
    assert RobotModel.from_dict(data).collision is None


def test_existing_hashes_are_unchanged(ur5e, puma560):
    """The content hash ignores the collision bodies: the built-in robots keep the hashes
    they had (and the shipped UR5e model file still matches the built-in UR5e)."""
    from excite.learning import Planner

    assert ur5e.content_hash == "a5a76d85a457ca1c"  # as before the collision field
    assert puma560.content_hash == "59edf1ce7ec275c8"
    planner = Planner.load()
    assert planner.robot.content_hash == ur5e.content_hash
    assert "same content" in robot_mismatch("the shipped model", planner.robot, ur5e)
    # written before the collision field: the built-in bodies are put back on reading
    assert planner.robot.collision is not None
    stored = dataclasses.replace(planner.robot, collision=None)
    restored = with_builtin_collision(stored)
    assert restored.collision is not None and ur5e.collision is not None
    assert restored.collision.to_dict() == ur5e.collision.to_dict()
    assert with_builtin_collision(ur5e) is ur5e
    from dataclasses import replace

    other = replace(stored, collision=None, tau_max=stored.tau_max * 2)  # not the built-in UR5e
    assert with_builtin_collision(other) is other


def test_payload_body_gets_default_allowed_pairs(ur5e):
    model = with_payload_body(ur5e)
    geometry = model.collision
    assert geometry is not None
    assert geometry.allows("payload", "wrist_3") and geometry.allows("payload", "wrist_2")
    assert not geometry.allows("payload", "wrist_1")  # the tool can hit wrist 1
    assert ("wrist_1", "payload") in collision_model(model).pairs
    with pytest.raises(RobotModelError, match="payload size must be a diameter > 0"):
        with_payload_body(ur5e, -0.1)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Capsule("", 0, (0, 0, 0), (0, 0, 0), 0.1), "non-empty name"),
        (lambda: Capsule("a", -1, (0, 0, 0), (0, 0, 0), 0.1), "frame must be a whole number"),
        (lambda: Capsule("a", 0, (0, 0, np.nan), (0, 0, 0), 0.1), "a must be 3 finite numbers"),
        (lambda: Capsule("a", 0, (0, 0), (0, 0, 0), 0.1), "a must be 3 finite numbers"),
        (lambda: Capsule("a", 0, (0, 0, 0), (0, 0, 0), 0.0), "radius must be > 0"),
        (lambda: Capsule("a", 0, (0, 0, 0), (0, 0, 0), np.inf), "radius must be > 0"),
        (
            lambda: CollisionGeometry((Capsule("a", 0, (0, 0, 0), (0, 0, 0), 0.1),) * 2),
            r"names must be unique; repeated: \['a'\]",
        ),
        (
            lambda: CollisionGeometry(
                (Capsule("a", 0, (0, 0, 0), (0, 0, 0), 0.1),), frozenset({("a", "b")})
            ),
            "names unknown bodies",
        ),
    ],
)
def test_geometry_validation(make, message):
    with pytest.raises(RobotModelError, match=message):
        make()


def test_a_body_on_a_missing_frame_is_refused(ur5e):
    from dataclasses import replace

    geometry = CollisionGeometry((Capsule("far", 7, (0, 0, 0), (0, 0, 0), 0.1),))
    with pytest.raises(RobotModelError, match=r"frame 7, but the arm has frames 0\.\.6"):
        replace(ur5e, collision=geometry)


def test_rotation_from_rpy_is_the_urdf_convention():
    r, p, y = 0.3, -0.7, 1.9
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    np.testing.assert_allclose(rotation_from_rpy([r, p, y]), rz @ ry @ rx, atol=1e-15)


def test_the_shipped_model_plans_with_the_built_in_collision_bodies():
    """Its file predates collision bodies; the stored UR5e (same content hash) gets them back."""
    from excite.learning import Planner
    from excite.robot import load_robot

    robot = Planner.load().robot
    builtin = load_robot("ur5e")
    assert robot.content_hash == builtin.content_hash
    assert robot.collision is not None
    assert [c.name for c in robot.collision.capsules] == [
        c.name for c in builtin.collision.capsules
    ]


def test_an_environment_through_the_arm_is_refused_and_steady_pairs_are_not_checked(ur5e):
    """A floor above the arm or a box around it cuts through a body in every configuration:
    refused as such (it had been left unchecked, with plans reported as keeping the clearance).
    Pairs at a constant distance (the UR5e's forearm and wrist 2 capsules, always 31.3 mm apart)
    are not checked: no motion changes them, and they were every report's least distance."""
    for env, what in (
        (Environment(floor_z=2.0), "the floor cuts through"),
        (Environment(boxes=(Box((10.0, 10.0, 10.0), (0.0, 0.0, 0.0), name="room"),)), "'room'"),
    ):
        with pytest.raises(InvalidValueError, match=f"{what}.*placed through the arm"):
            collision_model(ur5e, env)
    cm = collision_model(ur5e)
    assert ("forearm", "wrist_2") not in cm.pairs and ("shoulder", "elbow") not in cm.pairs
    assert cm.never_clear == ()
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (500, 6))
    d, _ = cm.distances(q, False)
    assert np.all(d.max(axis=0) - d.min(axis=0) > 1e-3)  # every checked pair moves


def test_a_box_beside_the_mount_that_a_body_can_turn_into_is_refused(ur5e):
    """A box 5 mm from the UR5e's base column is never 20 mm from the shoulder, whose capsule
    sweeps up to 123 mm into it as joint 1 turns: it had been left unchecked (one warning at
    build time), and a design passed the shoulder 14.6 mm from it while its report said the
    20 mm were kept. Refused, naming the box, the body and the cures; a box a little farther
    out is checked as any other."""
    near = Box((0.2, 0.3, 0.3), (0.18, 0.0, 0.15), name="cabinet")
    with pytest.raises(InvalidValueError, match=r"box 'cabinet' is within the 20 mm clearance of "
                       r"'shoulder'.*cuts into it.*--clearance"):  # fmt: skip
        collision_model(ur5e, Environment(boxes=(near,)))
    farther = Box((0.2, 0.3, 0.1), (0.2, 0.0, 0.15), name="cabinet")
    cm = collision_model(ur5e, Environment(boxes=(farther,)))
    assert ("shoulder", "cabinet") in cm.pairs and cm.never_clear == ()


def test_the_safety_line_names_the_pairs_it_does_not_keep_apart():
    """Pairs never the clearance apart (a floor beside the mount) are left unchecked: the
    line that says the clearance was kept says where it was not."""
    from excite.console import safety_line

    safety = {"setting": "default", "smooth_start": True, "torque_payload_kg": None,
              "min_clearance_m": 0.02, "floor_z_m": 0.0, "boxes": 1}  # fmt: skip
    line = safety_line(safety, None, 0.021, (("upper_arm_link", "floor"), ("shoulder", "crate")))
    assert "clearance 20 mm kept (floor z = 0 m, 1 box; not between upper_arm_link and the " in line
    assert "shoulder and 'crate': never 20 mm apart)" in line
    assert "not between" not in safety_line(safety, None, 0.021)
