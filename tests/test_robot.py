"""Built-in robots, URDF loading and the model's validation."""

from __future__ import annotations

import numpy as np
import pytest

from excite.exceptions import RobotModelError, URDFError
from excite.rigid_body.spatial import inertia_from_vector
from excite.robot import BUILTIN_ROBOTS, RobotModel, load_robot, load_urdf
from excite.robot.builtin import UR5E_INERTIA_ROS, ur5e_inertia_dh

TWO_LINK_URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0" rpy="0 0 0.3"/><mass value="{mass}"/>
    <inertia ixx="0.01" ixy="{ixy}" ixz="0" iyy="0.03" iyz="0" izz="0.03"/></inertial></link>
  <link name="tool"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="finger"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.3"/><axis xyz="{axis}"/><limit lower="-2" upper="2" effort="10" velocity="3"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0" rpy="1.5707963 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="j_tool" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.3 0 0"/></joint>
  <joint name="j_finger" type="prismatic"><parent link="tool"/><child link="finger"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="1" velocity="0.1"/></joint>
</robot>
"""


def write_urdf(tmp_path, mass="2.0", ixy="0", axis="0 0 1", text=None):
    path = tmp_path / "arm.urdf"
    path.write_text(
        text if text is not None else TWO_LINK_URDF.format(mass=mass, ixy=ixy, axis=axis)
    )
    return path


def test_builtin_robots_load_and_list():
    assert set(BUILTIN_ROBOTS) == {"ur5e", "puma560"}
    for name in BUILTIN_ROBOTS:
        model = load_robot(name)
        assert isinstance(model, RobotModel) and model.n_joints == 6
        assert model.name == name and len(set(model.joint_names)) == 6
        assert model.first_axis_vertical
        assert model.placements.shape == (6, 4, 4) and model.link_phi.shape == (6, 10)
        assert np.all(model.q_min < model.q_max) and np.all(model.ddq_max > 0)
        # links 2..6 have mass (puma560's link 1 turns about gravity: its mass is left out)
        assert np.all(model.link_phi[:, 9] >= 0) and np.all(model.link_phi[1:, 9] > 0)
        np.testing.assert_allclose(np.linalg.norm(model.axes, axis=1), 1.0, rtol=1e-12)
        np.testing.assert_allclose(model.gravity, [0.0, 0.0, -9.81])
        assert load_robot(name).content_hash == model.content_hash  # same robot, same hash


def test_ur5e_pins_published_values():
    model = load_robot("ur5e")
    assert model.link_phi[:, 9] == pytest.approx([3.761, 8.058, 2.846, 1.37, 1.3, 0.365])
    assert model.tau_max.tolist() == [150, 150, 150, 28, 28, 28]
    assert model.dq_max == pytest.approx(np.full(6, np.pi))
    # Flange: with q = 0 the UR5e's tool flange sits at x = -(0.425 + 0.3922), y = -(0.1333 + 0.0996)
    from excite.dynamics import forward_kinematics

    _rot, pos = forward_kinematics(model, np.zeros(6))
    assert pos[-1] == pytest.approx([-0.8172, -0.2329, 0.1625 - 0.0997], abs=1e-12)


def test_ur5e_inertia_rotated_from_ros_frames():
    dh = ur5e_inertia_dh()
    ros = UR5E_INERTIA_ROS
    # Links 1 and 4: (x, y, z)_ros = (x, -z, y)_dh, so I_dh[y, y] = I_ros[z, z], I_dh[z, z] = I_ros[y, y].
    for i in (0, 3):
        assert dh[i][1, 1] == pytest.approx(ros[i][2, 2])
        assert dh[i][2, 2] == pytest.approx(ros[i][1, 1])
        assert dh[i][1, 2] == pytest.approx(-ros[i][1, 2])
    # Link 5: (x, y, z)_ros = (x, z, -y)_dh.
    assert dh[4][1, 1] == pytest.approx(ros[4][2, 2])
    assert dh[4][0, 1] == pytest.approx(-ros[4][0, 2])
    for i in (1, 2, 5):
        np.testing.assert_allclose(dh[i], ros[i])
    for i in range(6):  # a rotation keeps the principal moments
        np.testing.assert_allclose(
            np.linalg.eigvalsh(dh[i]), np.linalg.eigvalsh(ros[i]), rtol=1e-12
        )


def test_puma_limits_in_radians():
    model = load_robot("puma560")
    assert model.q_min[1] == pytest.approx(np.deg2rad(-45))
    assert model.q_max[5] == pytest.approx(np.deg2rad(266))


def test_load_robot_unknown_name():
    with pytest.raises(RobotModelError, match="unknown robot 'ur99'"):
        load_robot("ur99")


def test_urdf_merges_fixed_locks_and_converts(tmp_path):
    path = write_urdf(tmp_path)
    with pytest.raises(  # moving joints below the tip must be locked: all named at once
        URDFError, match=r"moving joints \['j2', 'j_finger'\] lie beyond the tip link 'l1'"
    ) as err:
        load_urdf(path, tip_link="l1")
    assert "--lock-joints j2,j_finger" in str(err.value)
    assert load_urdf(path, tip_link="l1", lock_joints=["j2", "j_finger"]).n_joints == 1
    model = load_urdf(path, lock_joints=["j_finger"])
    assert model.joint_names == ("j1", "j2")
    assert model.q_min[1] == -np.inf and model.q_max[0] == 2.0
    assert model.dq_max[0] == 3.0 and model.tau_max[0] == 10.0
    # Link 2 absorbs the fixed tool: mass 2 + 0.5, first moment about frame 2's origin.
    assert model.link_phi[1, 9] == pytest.approx(2.5)
    assert model.link_phi[1, 6:9] == pytest.approx([2.0 * 0.2 + 0.5 * 0.3, 0.0, 0.5 * 0.05])
    # The COM frame rotated by rpy (0, 0, 0.3): the inertia about the COM turns with it.
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    expected = rot @ np.diag([0.01, 0.03, 0.03]) @ rot.T
    phi2 = model.link_phi[1]
    inertia_origin = inertia_from_vector(phi2[:6])
    tool = 0.5 * ((0.3**2 + 0.05**2) * np.eye(3) - np.outer([0.3, 0, 0.05], [0.3, 0, 0.05]))
    tool += 0.001 * np.eye(3)
    link = 2.0 * (0.2**2 * np.eye(3) - np.outer([0.2, 0, 0], [0.2, 0, 0])) + expected
    np.testing.assert_allclose(inertia_origin, link + tool, atol=1e-12)
    three = load_urdf(path)
    assert three.joint_names == ("j1", "j2", "j_finger") and three.prismatic.tolist() == [
        False,
        False,
        True,
    ]
    tip = load_urdf(path, tip_link="l2", lock_joints={"j_finger": 0.02})
    assert tip.n_joints == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass": "-1"}, "invalid mass|negative mass"),
        ({"ixy": "0.5"}, "not positive semidefinite"),
        ({"axis": "0 0 0"}, "zero-length axis"),
    ],
)
def test_urdf_bad_inertial_or_axis(tmp_path, kwargs, match):
    with pytest.raises(URDFError, match=match):
        load_urdf(write_urdf(tmp_path, **kwargs), lock_joints=["j_finger"])


def test_locked_joints_are_held_where_they_can_be(tmp_path):
    """A locked joint's position is finite and within its limits (a continuous joint: any)."""
    path = write_urdf(tmp_path)
    with pytest.raises(URDFError, match=r"locked joint 'j_finger' at 5 is outside its limits"):
        load_urdf(path, lock_joints={"j_finger": 5.0})
    with pytest.raises(URDFError, match="locked joint 'j1' must be at a finite position"):
        load_urdf(path, lock_joints={"j1": float("nan"), "j_finger": 0.0})
    assert load_urdf(path, tip_link="l1", lock_joints={"j2": 40.0, "j_finger": 0.0}).n_joints == 1
    assert load_urdf(path, lock_joints="j_finger").joint_names == ("j1", "j2")  # one name


def test_an_arm_with_every_joint_locked_says_so(tmp_path):
    with pytest.raises(URDFError, match="no moving joints below 'base': all of them locked"):
        load_urdf(write_urdf(tmp_path), lock_joints=["j1", "j2", "j_finger"])


def test_the_fixed_base_inertia_is_not_checked(tmp_path):
    """The root link's inertia never enters the dynamics (a quadruped's dummy root has moments
    that violate the triangle inequality): it is not refused."""
    text = TWO_LINK_URDF.format(mass="2.0", ixy="0", axis="0 0 1").replace(
        '<link name="base"/>',
        '<link name="base"><inertial><mass value="0.001"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="3e-6"/></inertial></link>',
    )
    assert load_urdf(write_urdf(tmp_path, text=text), lock_joints=["j_finger"]).n_joints == 2


def test_urdf_missing_malformed_and_unknown(tmp_path):
    with pytest.raises(URDFError, match="not found"):
        load_urdf(tmp_path / "missing.urdf")
    with pytest.raises(URDFError, match="cannot parse"):
        load_urdf(write_urdf(tmp_path, text="<robot name='x'><link name='a'></robot"))
    path = write_urdf(tmp_path)
    with pytest.raises(URDFError, match="unknown tip_link 'nope'"):
        load_urdf(path, tip_link="nope")
    with pytest.raises(URDFError, match="cannot lock unknown joints"):
        load_urdf(path, lock_joints=["nope"])


def test_urdf_non_serial_tree(tmp_path):
    text = """<robot name="y"><link name="b"/><link name="l"/><link name="r"/>
      <joint name="jl" type="revolute"><parent link="b"/><child link="l"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="jr" type="revolute"><parent link="b"/><child link="r"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    path = write_urdf(tmp_path, text=text)
    with pytest.raises(URDFError, match="not a serial chain"):
        load_urdf(path)
    with pytest.raises(URDFError, match=r"moving joints \['jr'\] branch off"):
        load_urdf(path, tip_link="l")
    assert load_urdf(path, tip_link="l", lock_joints=["jr"]).joint_names == ("jl",)


def test_model_validation_messages():
    good = load_robot("ur5e")
    kwargs = {f: getattr(good, f) for f in good.__dataclass_fields__}
    bad_phi = np.array(good.link_phi)
    bad_phi[2, 9] = -1.0
    with pytest.raises(RobotModelError, match="negative mass"):
        RobotModel(**{**kwargs, "link_phi": bad_phi})
    bad_axes = np.array(good.axes)
    bad_axes[1] = 0.0
    with pytest.raises(RobotModelError, match="zero-length axis"):
        RobotModel(**{**kwargs, "axes": bad_axes})
    with pytest.raises(RobotModelError, match="placements must have shape"):
        RobotModel(**{**kwargs, "placements": np.eye(4)})


def test_content_hash_tracks_dynamics():
    a, b = load_robot("ur5e"), load_robot("ur5e")
    assert a.content_hash == b.content_hash
    from excite.rigid_body import InertialParameters

    heavier = a.with_payload(InertialParameters.point_mass(1.0, [0, 0, 0.1]))
    assert heavier.content_hash != a.content_hash
    assert a.content_hash != load_robot("puma560").content_hash


@pytest.mark.parametrize("name", ["q_min", "q_max", "dq_max", "ddq_max", "tau_max"])
def test_every_limit_takes_one_value_or_one_per_joint(name):
    """Any joint limit of a model (with_torque_limits, a hand-built or replaced model) given
    with another count is a RobotModelError naming it, not numpy's broadcast error; one value
    is every joint's."""
    from dataclasses import replace

    model = load_robot("puma560")
    with pytest.raises(RobotModelError, match=f"{name} needs one value or one per joint \\(6"):
        replace(model, **{name: [1.0, 2.0]})
    value = -1.0 if name == "q_min" else 1.0
    assert np.array_equal(getattr(replace(model, **{name: value}), name), np.full(6, value))
