"""URDF collision bodies: capsules from every <collision> element, folded onto the moving frames
like the inertials, checked against the URDF's own collision meshes as pinocchio and coal see
them (containment, distances), and against hand-written primitives."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import erd_robots_dir, erd_urdf
from excite.collision import Environment, collision_model
from excite.dynamics.kinematics import forward_kinematics
from excite.robot import load_robot, load_urdf
from excite.robot.geometry import ALWAYS_NEAR, adjacent_pairs, point_segment_distance
from excite.robot.model import RobotModel

pin = pytest.importorskip("pinocchio")
coal = pytest.importorskip("coal")

PANDA_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
ARMS = {
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ()),
    "panda": ("panda_description/urdf/panda.urdf", PANDA_FINGERS),
}


def frames_of(model: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (n+1, 3, 3) and origins (n+1, 3) of frames 0..n."""
    rot, pos = forward_kinematics(model, q)
    return np.concatenate([np.eye(3)[None], rot]), np.concatenate([np.zeros((1, 3)), pos])


def world_capsules(
    model: RobotModel, q: np.ndarray
) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    rot, pos = frames_of(model, q)
    assert model.collision is not None
    return {
        c.name: (rot[c.frame] @ c.a + pos[c.frame], rot[c.frame] @ c.b + pos[c.frame], c.radius)
        for c in model.collision.capsules
    }


class PinocchioArm:
    """The URDF as pinocchio reads it, with its collision geometry loaded by coal."""

    def __init__(self, path: Path, model: RobotModel) -> None:
        root = erd_robots_dir()
        assert root is not None
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.geom = pin.buildGeomFromUrdf(
            self.model,
            str(path),
            pin.GeometryType.COLLISION,
            package_dirs=[str(root.parent.parent)],
        )
        self.gdata = pin.GeometryData(self.geom)
        self.index = [self.model.joints[self.model.getJointId(j)].idx_q for j in model.joint_names]

    def place(self, q: np.ndarray) -> None:
        full = pin.neutral(self.model)  # locked joints (the Panda's fingers) at 0
        full[self.index] = q
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata, full)

    def body(self, name: str) -> int:
        """Index of the geometry object of our body ``name`` ('link' or 'link[k]')."""
        link, _, k = name.partition("[")
        return self.geom.getGeometryId(f"{link}_{k.rstrip(']') or 0}")

    def vertices(self, i: int) -> np.ndarray:
        """The geometry object's vertices (or box corners) in the base frame, m."""
        obj = self.geom.geometryObjects[i]
        shape = obj.geometry
        if isinstance(shape, coal.Box):
            local = (np.array(list(np.ndindex(2, 2, 2))) * 2.0 - 1.0) * shape.halfSide
        else:
            local = np.asarray(shape.vertices())
        placement = self.gdata.oMg[i]
        return local @ placement.rotation.T + placement.translation

    def distance(self, i: int, j: int) -> float:
        request, result = coal.DistanceRequest(), coal.DistanceResult()
        shapes = self.geom.geometryObjects
        coal.distance(
            shapes[i].geometry,
            self.gdata.oMg[i],
            shapes[j].geometry,
            self.gdata.oMg[j],
            request,
            result,
        )
        return float(result.min_distance)


def load_arm(name: str) -> tuple[Path, RobotModel]:
    relpath, locked = ARMS[name]
    path = erd_urdf(relpath)
    return path, load_robot(path, lock_joints=locked)


def random_q(model: RobotModel, rng: np.random.Generator, count: int) -> np.ndarray:
    low = np.maximum(model.q_min, -np.pi)
    high = np.minimum(model.q_max, np.pi)
    return rng.uniform(low, high, (count, model.n_joints))


@pytest.mark.parametrize("name", sorted(ARMS))
def test_capsules_contain_the_urdf_collision_meshes(name: str):
    """Every vertex of every collision mesh (and box), placed by pinocchio, lies inside the
    capsule placed by our kinematics, at random configurations."""
    path, model = load_arm(name)
    arm = PinocchioArm(path, model)
    assert model.collision is not None
    names = model.collision.names
    assert len(names) == len(arm.geom.geometryObjects)  # one body per <collision> element
    for q in random_q(model, np.random.default_rng(7), 10):
        arm.place(q)
        for body, (a, b, radius) in world_capsules(model, q).items():
            points = arm.vertices(arm.body(body))
            inside = point_segment_distance(points, a, b)
            assert inside.max() <= radius + 1e-9, (name, body, inside.max() - radius)
            assert inside.max() >= radius - 1e-6, (
                name,
                body,
            )  # the capsule is tight: a vertex touches


@pytest.mark.parametrize("name", sorted(ARMS))
def test_capsule_distances_bound_the_mesh_distances(name: str):
    """At random configurations, each checked pair's capsule distance is <= the distance coal
    finds between the URDF's own collision meshes, and each body's capsule distance to the
    floor z = 0 is <= its mesh's (its lowest vertex)."""
    path, model = load_arm(name)
    arm = PinocchioArm(path, model)
    cm = collision_model(model, Environment(floor_z=0.0))
    checked = 0
    rng = np.random.default_rng(8)
    for q in random_q(model, rng, 25):
        arm.place(q)
        dist, _ = cm.distances(q, gradient=False)
        for (first, second), d in zip(cm.pairs, dist, strict=True):
            if second == "floor":
                mesh = float(arm.vertices(arm.body(first))[:, 2].min())
            else:
                mesh = arm.distance(arm.body(first), arm.body(second))
            assert d <= mesh + 1e-6, (name, q, first, second, d, mesh)
            checked += 1
    assert checked >= 25 * 10


@pytest.mark.parametrize("name", sorted(ARMS))
def test_allowed_pairs_are_those_no_motion_separates(name: str):
    """Over random configurations, each allowed pair that is not adjacent stays closer than
    ALWAYS_NEAR, and every checked self pair gets farther apart than that somewhere."""
    _, model = load_arm(name)
    geometry = model.collision
    assert geometry is not None
    extra = geometry.allowed - adjacent_pairs(geometry.capsules)
    assert extra  # these arms have such pairs (the UR wrists, the Panda's links 5 and 7)
    q = random_q(model, np.random.default_rng(9), 3000)
    bodies = world_capsules_batch(model, q)
    from excite.robot.geometry import segment_distance

    def gap(a: str, b: str) -> np.ndarray:
        (a1, b1, r1), (a2, b2, r2) = bodies[a], bodies[b]
        return segment_distance(a1, b1, a2, b2) - r1 - r2

    for pair in extra:
        assert gap(*pair).max() < ALWAYS_NEAR, pair
    cm = collision_model(model, Environment(floor_z=None))
    for pair in cm.pairs:
        assert gap(*pair).max() > ALWAYS_NEAR, pair


def world_capsules_batch(
    model: RobotModel, q: np.ndarray
) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    rot, pos = forward_kinematics(model, q)
    rot = np.concatenate([np.broadcast_to(np.eye(3), (len(q), 1, 3, 3)), rot], axis=1)
    pos = np.concatenate([np.zeros((len(q), 1, 3)), pos], axis=1)
    assert model.collision is not None
    return {
        c.name: (
            rot[:, c.frame] @ c.a + pos[:, c.frame],
            rot[:, c.frame] @ c.b + pos[:, c.frame],
            c.radius,
        )
        for c in model.collision.capsules
    }


def test_urdf_primitives_are_kept_as_they_are():
    """panda_collision.urdf describes the Panda with cylinders and spheres: each becomes the
    capsule of the same radius whose segment is the cylinder's axis (or the sphere's centre),
    as pinocchio places them."""
    path = erd_urdf("panda_description/urdf/panda_collision.urdf")
    model = load_robot(path, lock_joints=PANDA_FINGERS)
    arm = PinocchioArm(path, model)
    q = random_q(model, np.random.default_rng(10), 1)[0]
    arm.place(q)
    kinds = set()
    for body, (a, b, radius) in world_capsules(model, q).items():
        i = arm.body(body)
        shape, placement = arm.geom.geometryObjects[i].geometry, arm.gdata.oMg[i]
        kinds.add(type(shape).__name__)
        if isinstance(shape, coal.Sphere):
            np.testing.assert_allclose([a, b], [placement.translation] * 2, atol=1e-12)
            assert radius == pytest.approx(shape.radius)
        elif isinstance(shape, coal.Cylinder):
            axis = placement.rotation[:, 2] * shape.halfLength
            ends = sorted([placement.translation - axis, placement.translation + axis], key=tuple)
            np.testing.assert_allclose(sorted([a, b], key=tuple), ends, atol=1e-12)
            assert radius == pytest.approx(shape.radius)
    assert {"Sphere", "Cylinder"} <= kinds


# --- hand-written URDFs -------------------------------------------------------------------------

LINK = """<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01"
 ixy="0" ixz="0" iyz="0"/></inertial>{collisions}</link>"""
JOINT = """<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
 <origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10"
 velocity="1"/></joint>"""


def collision(shape: str, xyz: str = "0 0 0", rpy: str = "0 0 0") -> str:
    return f'<collision><origin xyz="{xyz}" rpy="{rpy}"/><geometry>{shape}</geometry></collision>'


def write_arm(folder: Path, shapes: dict[str, str]) -> Path:
    """base -j1-> l1 -j2-> l2 -fixed-> tool, plus l1 -lock-> finger (a revolute to lock);
    ``shapes``: collision elements per link."""
    links = "".join(
        LINK.format(name=n, collisions=shapes.get(n, ""))
        for n in ("base", "l1", "l2", "tool", "finger")
    )
    joints = "".join(
        JOINT.format(name=n, kind=k, parent=p, child=c, xyz=x, rpy=r)
        for n, k, p, c, x, r in (
            ("j1", "revolute", "base", "l1", "0 0 0.1", "0 0 0"),
            ("j2", "revolute", "l1", "l2", "0.3 0 0", "1.5707963 0 0"),
            ("tip", "fixed", "l2", "tool", "0 0 0.15", "0 0 0.7"),
            ("grip", "revolute", "l1", "finger", "0.1 0.05 0", "0 0 0"),
        )
    )
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "arm.urdf"
    path.write_text(f'<?xml version="1.0"?><robot name="arm">{links}{joints}</robot>')
    return path


def unit_cube_stl(path: Path) -> None:
    trimesh = pytest.importorskip("trimesh")
    path.parent.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(str(path))


def test_handwritten_primitives_meshes_and_folding(tmp_path: Path):
    """A capsule and a sphere as they are, a box and a scaled mesh (relative and package://
    paths) bounded, bodies of fixed and locked links folded onto the moving frames, and the
    tip fold: the bodies' places in the base frame do not depend on where the chain ends."""
    pkg = tmp_path / "mypkg"
    unit_cube_stl(pkg / "meshes" / "cube.stl")
    shapes = {
        "base": collision('<box size="0.2 0.1 0.05"/>'),
        "l1": collision('<capsule radius="0.05" length="0.2"/>', "0.15 0 0", "0 1.5707963 0"),
        "l2": collision('<mesh filename="../meshes/cube.stl" scale="0.1 0.2 0.5"/>', "0 0 0.05")
        + collision('<mesh filename="package://mypkg/meshes/cube.stl"/>', "0 0 0.3"),
        "tool": collision('<sphere radius="0.04"/>', "0 0 0.02"),
        "finger": collision('<cylinder radius="0.01" length="0.08"/>'),
    }
    path = write_arm(pkg / "urdf", shapes)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every mesh is found: no warning
        model = load_urdf(path, lock_joints={"grip": 0.5})
        at_tool = load_urdf(path, lock_joints={"grip": 0.5}, tip_link="tool")
    assert model.collision is not None and at_tool.collision is not None
    by_name = {c.name: c for c in model.collision.capsules}
    assert sorted(by_name) == ["base", "finger", "l1", "l2[0]", "l2[1]", "tool"]
    assert [by_name[n].frame for n in ("base", "l1", "finger", "l2[0]", "tool")] == [0, 1, 1, 2, 2]
    cap = by_name["l1"]  # the capsule along x (its z turned by pitch pi/2), centre 0.15 m out
    np.testing.assert_allclose(sorted([cap.a[0], cap.b[0]]), [0.05, 0.25], atol=1e-7)
    np.testing.assert_allclose(cap.a[1:], 0.0, atol=1e-7)
    assert cap.radius == 0.05
    box = by_name["base"]  # along the box's long x side, radius half its cross-section diagonal
    assert box.radius == pytest.approx(np.hypot(0.05, 0.025), abs=1e-8)
    np.testing.assert_allclose(sorted([box.a[0], box.b[0]]), [-0.1, 0.1], atol=1e-8)
    mesh = by_name["l2[0]"]  # the cube scaled to 0.1 x 0.2 x 0.5: along z
    assert mesh.radius == pytest.approx(np.hypot(0.05, 0.1), abs=1e-8)
    np.testing.assert_allclose(sorted([mesh.a[2], mesh.b[2]]), [-0.2, 0.3], atol=1e-8)
    assert by_name["l2[1]"].radius == pytest.approx(np.sqrt(0.5), abs=1e-8)  # package:// cube
    finger = by_name["finger"]  # on l1, turned by the locked 0.5 rad about z, 0.1, 0.05 out
    np.testing.assert_allclose(0.5 * (finger.a + finger.b), [0.1, 0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(abs(finger.a[2] - finger.b[2]), 0.08, atol=1e-12)
    tool = by_name["tool"]  # the fixed tool link: 0.15 + 0.02 along l2's z
    np.testing.assert_allclose(tool.a, [0.0, 0.0, 0.17], atol=1e-12)
    for q in np.random.default_rng(11).uniform(-2, 2, (4, 2)):
        here, there = world_capsules(model, q), world_capsules(at_tool, q)
        for body in here:
            np.testing.assert_allclose(here[body][:2], there[body][:2], atol=1e-12)


def test_a_missing_mesh_warns_and_leaves_that_link_without_a_body(tmp_path: Path):
    shapes = {
        "l1": collision('<mesh filename="meshes/gone.stl"/>'),
        "l2": collision('<sphere radius="0.05"/>'),
    }
    path = write_arm(tmp_path, shapes)
    with pytest.warns(
        UserWarning,
        match=r"1 collision mesh\(es\) could not be read.*l1: meshes/gone.stl not found",
    ):
        model = load_urdf(path, lock_joints=["grip"])
    assert model.collision is not None and model.collision.names == ("l2",)
    # the robot remembers it (model and data-set files carry it), and the safety line says so
    from excite.console import safety_line
    from excite.robot.model import RobotModel
    from excite.trajectory import Limits

    again = RobotModel.from_dict(model.to_dict())
    assert again.source["bodies_not_read"] == ["l1"]
    safety = Limits().safety(again)
    assert safety["bodies_not_checked"] == ["l1"]
    assert "NOT for 1 bodies without a collision body" in safety_line(safety, None, 0.03)
    assert "bodies_not_checked" not in Limits().safety(load_robot("ur5e"))  # as it was


@pytest.mark.parametrize(
    ("shape", "message"),
    [
        ('<sphere radius="-1"/>', "radius must be > 0"),
        ('<sphere radius="x"/>', "radius must be a number"),
        ('<box size="0.1 0.2"/>', "size must be 3 finite numbers"),
        ('<cone radius="0.1"/>', "unknown geometry <cone>"),
        ("", "has no geometry"),
    ],
)
def test_bad_collision_elements_are_one_line_errors(tmp_path: Path, shape: str, message: str):
    from excite.exceptions import URDFError

    path = write_arm(tmp_path, {"l1": collision(shape)})
    with pytest.raises(URDFError, match=message) as info:
        load_urdf(path, lock_joints=["grip"])
    assert "\n" not in str(info.value) and "'l1'" in str(info.value)


def test_an_srdf_allows_the_pairs_moveit_never_checks(tmp_path: Path):
    """The Panda's ready pose brings the capsules of link2 and link4 13 mm together (capsules
    bound the meshes generously): refused as a start without its SRDF, accepted with it, whose
    disable_collisions entries allow that pair (and every capsule of a multi-element link)."""
    from excite.collision import check_start
    from excite.exceptions import CollisionError, URDFError

    urdf = erd_urdf("panda_description/urdf/panda.urdf")
    srdf = urdf.parent.parent / "srdf" / "panda.srdf"
    if not srdf.is_file():
        pytest.skip("example-robot-data has no panda.srdf")
    options = {
        "tip_link": "panda_link8",
        "lock_joints": ["panda_finger_joint1", "panda_finger_joint2"],
    }
    ready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    plain = load_urdf(urdf, **options)
    with pytest.raises(CollisionError, match="'panda_link2' and 'panda_link4'"):
        check_start(plain, None, ready)
    moveit = load_urdf(urdf, **options, srdf=srdf)
    assert check_start(moveit, None, ready).distance >= 0.02
    assert moveit.collision.allows("panda_link2", "panda_link4")
    assert moveit.collision.allows("panda_hand", "panda_link5")
    assert not moveit.collision.allows("panda_link1", "panda_link7")  # not in the SRDF
    assert moveit.collision.allowed > plain.collision.allowed
    other = tmp_path / "other.srdf"
    other.write_text('<robot name="x"><disable_collisions link1="a" link2="panda_link1"/></robot>')
    with pytest.raises(URDFError, match=r"names links the URDF does not have: \['a'\]"):
        load_urdf(urdf, **options, srdf=other)
    other.write_text("<robot")
    with pytest.raises(URDFError, match="cannot parse SRDF"):
        load_urdf(urdf, **options, srdf=other)


def test_a_urdf_through_a_symbolic_link_keeps_its_meshes(tmp_path: Path):
    """package:// meshes are found from the URDF's real folder: opened through a link to its
    robots folder, the Panda keeps every collision body (it lost all nine, silently but for a
    warning, and collision checks went with them)."""
    urdf = erd_urdf("panda_description/urdf/panda.urdf")
    robots = urdf.parent.parent.parent
    (tmp_path / "robots").symlink_to(robots, target_is_directory=True)
    linked = tmp_path / "robots" / urdf.relative_to(robots)
    options = {
        "tip_link": "panda_link8",
        "lock_joints": ["panda_finger_joint1", "panda_finger_joint2"],
    }
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        through = load_urdf(linked, **options)
    direct = load_urdf(urdf, **options)
    assert [c.name for c in through.collision.capsules] == [
        c.name for c in direct.collision.capsules
    ]
    assert len(direct.collision.capsules) >= 9
