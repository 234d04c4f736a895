"""One check of a start configuration q0 (``excite.robot.check_q0``) and one exception for an
unusable one (``StartConfigurationError``): which joint, its index and value, and the limits it
broke, whichever entry point was called."""

from __future__ import annotations

import numpy as np
import pytest

from excite.exceptions import (
    ExciteError,
    InfeasibleLimitsError,
    InvalidValueError,
    ShapeError,
    StartConfigurationError,
)
from excite.robot import check_q0

Q0 = [0.1, -0.4, 0.3, 0.0, 0.2, 0.0]
OUTSIDE = [0.1, -0.4, 4.0, 0.0, 0.2, 0.0]  # joint 3 of the UR5e is limited to [-pi, pi]


def test_a_usable_q0_comes_back_as_floats(ur5e):
    q = check_q0(ur5e, [0, 1, 2, -1, 0.5, 3])  # integers too
    assert q.dtype == np.float64 and q.shape == (6,)
    np.testing.assert_array_equal(q, [0.0, 1.0, 2.0, -1.0, 0.5, 3.0])
    np.testing.assert_array_equal(check_q0(ur5e, ur5e.q_max), ur5e.q_max)  # limits included
    np.testing.assert_array_equal(check_q0(ur5e, Q0, region=(-0.5, 0.5)), Q0)


@pytest.mark.parametrize(
    "index, value",
    [(2, 4.0), (2, -3.2), (0, 7.0), (5, -2 * np.pi - 1e-9)],
    ids=["joint3-high", "joint3-low", "joint1-high", "joint6-just-below"],
)
def test_outside_the_limits_names_the_joint(ur5e, index, value):
    q0 = np.array(Q0)
    q0[index] = value
    with pytest.raises(StartConfigurationError) as info:
        check_q0(ur5e, q0)
    err = info.value
    assert err.joint == ur5e.joint_names[index] == f"joint{index + 1}"
    assert err.index == index and err.value == value
    assert (err.lower, err.upper) == (ur5e.q_min[index], ur5e.q_max[index])
    shown = str(err).split(" is outside")[0].removeprefix(f"q0[{index}] = ")
    assert f" is outside joint 'joint{index + 1}' limits" in str(err)
    assert float(shown) == pytest.approx(value, rel=1e-11)  # to the digits that show it past


def test_outside_the_start_region_names_the_joint_and_the_region(ur5e):
    q0 = np.array(Q0)
    q0[3] = 0.6
    with pytest.raises(StartConfigurationError, match=r"q0\[3\] = 0.6 .*start region") as info:
        check_q0(ur5e, q0, region=(-0.5, 0.5))
    err = info.value
    assert (err.joint, err.index, err.value, err.lower, err.upper) == ("joint4", 3, 0.6, -0.5, 0.5)
    # one (low, high) per joint: the first joint outside its own pair is named
    region = np.tile([-1.0, 1.0], (6, 1))
    region[1] = [-0.3, 0.3]
    with pytest.raises(StartConfigurationError) as info:
        check_q0(ur5e, q0, region=region)
    err = info.value
    assert (err.joint, err.index, err.value, err.lower, err.upper) == ("joint2", 1, -0.4, -0.3, 0.3)
    # the limits are checked first: outside both, the limits are what is reported
    with pytest.raises(StartConfigurationError, match="limits") as info:
        check_q0(ur5e, OUTSIDE, region=(-0.5, 0.5))
    assert info.value.upper == np.pi


@pytest.mark.parametrize(
    "q0, match, index",
    [
        (np.zeros(5), r"q0 must have shape \(6,\) for robot 'ur5e', got \(5,\)", None),
        (np.zeros((1, 6)), r"got \(1, 6\)", None),
        (3.0, r"got \(\)", None),
        ([0.0, np.nan, 0.0, 0.0, 0.0, 0.0], r"NaN or inf \(q0\[1\] = nan, joint 'joint2'\)", 1),
        ([0.0, 0.0, 0.0, 0.0, -np.inf, 0.0], r"q0\[4\] = -inf, joint 'joint5'", 4),
        ("abc", "q0 must be numeric, got 'abc'", None),
        ([0.0, "x", 0.0, 0.0, 0.0, 0.0], "must be numeric", None),
        ([None] * 6, "NaN", 0),  # None converts to nan
    ],
    ids=["short", "2d", "scalar", "nan", "inf", "text", "text-entry", "none"],
)
def test_malformed_q0_is_the_same_exception(ur5e, q0, match, index):
    with pytest.raises(StartConfigurationError, match=match) as info:
        check_q0(ur5e, q0)
    err = info.value
    assert err.index == index
    if index is None:
        assert (err.joint, err.value, err.lower, err.upper) == (None, None, None, None)
    else:
        assert err.joint == ur5e.joint_names[index] and not np.isfinite(err.value)
        assert (err.lower, err.upper) == (ur5e.q_min[index], ur5e.q_max[index])
    # catchable as what each case is, and as the library's root error
    for base in (ShapeError, InvalidValueError, InfeasibleLimitsError, ExciteError, ValueError):
        assert isinstance(err, base)


def test_a_region_of_the_wrong_shape_is_a_shape_error(ur5e):
    with pytest.raises(ShapeError, match="region"):
        check_q0(ur5e, Q0, region=[-1.0, 0.0, 1.0])


# ------------------------------------------------------------------------------ every entry point


ENTRY_POINTS = (
    "check_q0",
    "joint_bounds",
    "FeasibleSet.bounds",
    "build_problem",
    "design",
    "Planner.plan",
    "Planner.predict",
)


@pytest.fixture(scope="module")
def entry_points(ur5e):
    """Each public function that takes a q0, by name."""
    from excite.excitation import build_problem, design
    from excite.learning import Planner
    from excite.trajectory import FeasibleSet, Limits, joint_bounds

    planner = Planner.load()
    return {
        "check_q0": lambda q0: check_q0(ur5e, q0),
        "joint_bounds": lambda q0: joint_bounds(ur5e, q0, Limits()),
        "FeasibleSet.bounds": FeasibleSet(ur5e).bounds,
        "build_problem": lambda q0: build_problem(ur5e, q0),
        "design": lambda q0: design(ur5e, q0, starts=1, rng=0),
        "Planner.plan": planner.plan,
        "Planner.predict": planner.predict,
    }


@pytest.mark.parametrize("entry", ENTRY_POINTS)
@pytest.mark.parametrize(
    "q0, attributes",
    [
        (OUTSIDE, ("joint3", 2, 4.0, -np.pi, np.pi)),
        ([0.0, 0.0, 0.0, 0.0, 0.0, np.nan], ("joint6", 5, None, -2 * np.pi, 2 * np.pi)),
        (np.zeros(7), (None, None, None, None, None)),
        ("0.1,0.2", (None, None, None, None, None)),
    ],
    ids=["outside", "nan", "shape", "text"],
)
def test_every_entry_point_raises_start_configuration_error(entry_points, entry, q0, attributes):
    with pytest.raises(StartConfigurationError) as info:
        entry_points[entry](q0)
    err = info.value
    joint, index, value, lower, upper = attributes
    assert (err.joint, err.index, err.lower, err.upper) == (joint, index, lower, upper), str(err)
    if value is not None:
        assert err.value == value
    if joint is not None:
        assert f"'{joint}'" in str(err)


def test_entry_points_cover_the_list(entry_points):
    assert tuple(entry_points) == ENTRY_POINTS


def test_a_start_on_the_limit_is_inside_but_has_no_room_to_move(ur5e, entry_points):
    q0 = [0.0, 0.0, np.pi, 0.0, 0.0, 0.0]
    np.testing.assert_array_equal(check_q0(ur5e, q0), q0)
    for name in ENTRY_POINTS[1:]:
        with pytest.raises(InfeasibleLimitsError, match="joint 'joint3' has no room to move"):
            entry_points[name](q0)
