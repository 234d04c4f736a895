"""Hand-written URDFs with mistakes: each ends in a one-line error or one warning that names the
problem and the CLI option or step that fixes it, never a deep traceback or a silent misread."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import numpy as np
import pytest

from excite.cli import main
from excite.exceptions import URDFError
from excite.robot import load_urdf

LIMIT = 'lower="-3" upper="3" effort="100" velocity="2"'
Q0 = "0,0,0,0,0,0"


def arm(limit: str = LIMIT, origin2: str = "0 0 0.2", links: str = "", joints: str = "") -> str:
    """A six-joint arm base_link -> link1 ... link6 (j1..j6), plus extra links and joints."""
    body = "".join(
        f'<link name="link{i}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        for i in range(1, 7)
    )
    body += "".join(
        f'<joint name="j{i}" type="revolute"><parent link="{"base_link" if i == 1 else f"link{i - 1}"}"/>'
        f'<child link="link{i}"/><origin xyz="{origin2 if i == 2 else "0 0 0.2"}"/>'
        f'<axis xyz="0 {i % 2} {1 - i % 2}"/><limit {limit}/></joint>'
        for i in range(1, 7)
    )
    return f'<?xml version="1.0"?>\n<robot name="arm"><link name="base_link"/>{body}{links}{joints}</robot>'


def write(tmp_path: Path, text: str, name: str = "arm.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def one_line_error(capsys: pytest.CaptureFixture[str], path: Path, *needles: str) -> str:
    """``excite design`` on the URDF fails with one line holding every needle."""
    assert main(["design", "--robot", str(path), "--q0", Q0]) == 2
    _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 1, err
    assert lines[0].startswith("excite design: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def load_warnings(path: Path, **kwargs) -> tuple[object, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = load_urdf(path, **kwargs)
    return model, [str(w.message) for w in caught]


CAMERA = (
    '<link name="cam"/><link name="cam_head"/>',
    '<joint name="cam_mount_joint" type="fixed"><parent link="link2"/><child link="cam"/></joint>'
    '<joint name="cam_pan" type="revolute"><parent link="cam"/><child link="cam_head"/>'
    f'<axis xyz="0 0 1"/><limit {LIMIT}/></joint>',
)


def test_a_duplicated_link_or_joint_is_refused(tmp_path, capsys):
    heavy = '<link name="link3"><inertial><mass value="5"/></inertial></link>'
    one_line_error(capsys, write(tmp_path, arm(links=heavy)), "link 'link3' more than once")
    twin = '<joint name="j3" type="fixed"><parent link="link6"/><child link="x"/></joint>'
    path = write(tmp_path, arm(links='<link name="x"/>', joints=twin))
    one_line_error(capsys, path, "joint 'j3' more than once")
    # a <transmission>'s <joint name=...> is no second joint
    transmission = '<transmission name="t"><joint name="j3"/><actuator name="m3"/></transmission>'
    assert load_urdf(write(tmp_path, arm(joints=transmission))).n_joints == 6


def test_missing_position_or_velocity_limits_give_one_warning_each(tmp_path):
    model, said = load_warnings(write(tmp_path, arm(limit='effort="100" velocity="2"')))
    assert len(said) == 1, said
    assert "joints ['j1', 'j2', 'j3', 'j4', 'j5', 'j6'] have a <limit> without lower=" in said[0]
    assert "--q-range" in said[0] and np.all(np.isinf(model.q_max))
    model, said = load_warnings(write(tmp_path, arm(limit='lower="-3" upper="3" effort="100"')))
    assert len(said) == 1 and "without velocity=" in said[0] and "--dq-max" in said[0], said
    assert np.all(np.isinf(model.dq_max))


def test_a_zero_effort_or_velocity_says_which_and_what_follows(tmp_path):
    model, said = load_warnings(
        write(tmp_path, arm(limit='lower="-3" upper="3" effort="0" velocity="2"'))
    )
    assert len(said) == 1, said
    assert said[0].startswith("joints ['j1', 'j2', 'j3', 'j4', 'j5', 'j6'] give effort=0")
    assert "torque check is off" in said[0] and "--dq-max" not in said[0]
    assert np.all(np.isinf(model.tau_max)) and np.all(model.dq_max == 2)
    model, said = load_warnings(
        write(tmp_path, arm(limit='lower="-3" upper="3" effort="9" velocity="0"'))
    )
    assert len(said) == 1 and "give velocity=0" in said[0] and "--dq-max" in said[0], said
    assert np.all(np.isinf(model.dq_max)) and np.all(model.tau_max == 9)


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        (
            arm(limit='lower="-3" upper="3" effort="1" velocity="nan"'),
            ["<limit velocity='nan'>", "NaN (not a number)"],
        ),
        (
            arm(limit='lower="-3" upper="3" effort="1" velocity="fast"'),
            ["joint 'j1' <limit velocity='fast'>: needs a number"],
        ),
        (arm(origin2="0 0.3"), ["joint 'j2' <origin xyz='0 0.3'>: needs 3 numbers"]),
        (
            arm().replace('<origin xyz="0 0 0.1"/>', '<origin xyz="0 0.1"/>', 1),
            ["link 'link1' <inertial><origin xyz='0 0.1'>"],
        ),
        (
            arm(
                links='<link name="v"><visual><geometry><box size="1 1"/></geometry></visual></link>'
            ),
            ["link 'v' <visual><geometry><box size='1 1'>: needs 3"],
        ),
        (arm(origin2="0 0 ${L}"), ["xacro file", "<origin xyz='0 0 ${L}'>", "run xacro first"]),
        (
            arm().replace(
                'name="arm">',
                'name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:property name="L" value="1"/>',
            ),
            ["<xacro:property>", "run xacro first"],
        ),
        (
            arm().replace('name="arm">', 'name="arm"><xacro:property name="L" value="1"/>'),
            ["run xacro first"],
        ),
    ],
    ids=[
        "nan-velocity",
        "word-velocity",
        "two-number-origin",
        "inertial-origin",
        "visual-box",
        "xacro-expression",
        "xacro-tag",
        "xacro-unbound-prefix",
    ],
)
def test_a_malformed_number_names_its_element(tmp_path, capsys, text, needles):
    one_line_error(capsys, write(tmp_path, text), *needles)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("<config><a/></config>", "root element is <config>, not <robot name=...>"),
        ("<sdf version='1.6'><model name='m'><link name='a'/></model></sdf>", "an SDF file"),
        (arm().replace('<robot name="arm">', "<robot>"), "<robot> without a name"),
    ],
    ids=["config", "sdf", "nameless-robot"],
)
def test_a_file_that_is_no_urdf_names_its_root(tmp_path, capsys, text, needle):
    one_line_error(capsys, write(tmp_path, text), needle)


def test_a_branch_after_a_fixed_joint_names_its_moving_joints(tmp_path, capsys):
    path = write(tmp_path, arm(links=CAMERA[0], joints=CAMERA[1]))
    line = one_line_error(capsys, path, "['cam_pan'] (after fixed 'cam_mount_joint')")
    assert "--lock-joints cam_pan " in line
    assert load_urdf(path, lock_joints=["cam_pan"]).joint_names == tuple(
        f"j{i}" for i in range(1, 7)
    )


def test_joints_beyond_the_tip_link_are_said_to_be_beyond_it(tmp_path):
    path = write(tmp_path, arm())
    with pytest.raises(URDFError, match=r"\['j5', 'j6'\].*lie beyond the tip link 'link4'") as err:
        load_urdf(path, tip_link="link4")
    assert "--lock-joints j5,j6" in str(err.value)
    assert load_urdf(path, tip_link="link4", lock_joints=["j5", "j6"]).n_joints == 4


def test_an_off_axis_tip_points_to_the_tool_frame_option(tmp_path):
    tcp = (
        '<joint name="tcp_joint" type="fixed"><parent link="link6"/><child link="tcp"/>'
        '<origin xyz="0.05 0 0.1"/></joint>'
    )
    path = write(tmp_path, arm(links='<link name="tcp"/>', joints=tcp))
    with pytest.raises(URDFError, match=r"50\.0 mm off") as err:
        load_urdf(path, tip_link="tcp")
    assert "excite estimate --tool-frame" in str(err.value) and "tool_frame" in str(err.value)


def test_two_root_links_point_to_the_base_link_option(tmp_path, capsys):
    one_line_error(
        capsys, write(tmp_path, arm(links='<link name="other"/>')), "--base-link (base_link=)"
    )


def test_a_missing_mesh_gives_only_excites_warning(tmp_path, caplog):
    mesh = '<geometry><mesh filename="package://gone/m.stl"/></geometry>'
    shown = f'<link name="shown"><visual>{mesh}</visual><collision>{mesh}</collision></link>'
    mount = '<joint name="m" type="fixed"><parent link="link6"/><child link="shown"/></joint>'
    logger = logging.getLogger("yourdfpy")
    before = logger.level
    with pytest.warns(UserWarning, match="1 collision mesh.*shown: package://gone/m.stl not found"):
        load_urdf(write(tmp_path, arm(links=shown, joints=mount)))
    assert not [r for r in caplog.records if r.name.startswith("yourdfpy")], caplog.records
    assert logger.level == before


@pytest.mark.parametrize(
    "old, new, needle",
    [
        ('<mass value="1"/>', "<mass/>", "link 'link1' <inertial><mass> needs value="),
        ('<inertia ixx="0.01" iyy', "<inertia iyy", "link 'link1' <inertial><inertia> needs ixx="),
    ],
    ids=["mass", "inertia"],
)
def test_a_mass_or_inertia_without_its_values_is_refused(tmp_path, capsys, old, new, needle):
    """yourdfpy read a bare <mass/> as 0 kg and a missing ixx as 1 kg m^2, without a word."""
    one_line_error(capsys, write(tmp_path, arm().replace(old, new, 1)), needle)


def test_a_urdf_given_as_the_srdf_is_refused(tmp_path, capsys):
    urdf = write(tmp_path, arm())
    argv = ["design", "--robot", str(urdf), "--srdf", str(urdf), "--q0", Q0]
    assert main(argv) == 2
    assert "is a URDF (it defines links or joints), not an SRDF" in capsys.readouterr().err


def test_joints_without_a_limit_give_one_warning(tmp_path):
    """It came once per joint: six lines for an arm without <limit> tags."""
    _, said = load_warnings(write(tmp_path, arm().replace(f"<limit {LIMIT}/>", "")))
    assert said == [
        "joints ['j1', 'j2', 'j3', 'j4', 'j5', 'j6'] have no <limit>: read as unlimited in "
        "position, velocity and effort; give the real ones in the URDF (or --q-range, --dq-max)"
    ]
