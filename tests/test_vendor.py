"""Payload values in the form robot controllers take them (``excite.estimation.vendor``): UR
``set_target_payload``, Franka ``setLoad``, KUKA ``LOAD_DATA``; hand-computed cases, the frames
the numbers are in, round trips to phi and the pasted text."""

from __future__ import annotations

import itertools
import re

import numpy as np
import pytest

from excite.estimation import vendor
from excite.estimation.vendor import (
    FORMATS,
    format_payload,
    from_franka,
    from_kuka,
    from_ur,
    principal_axes,
    to_franka,
    to_kuka,
    to_ur,
)
from excite.exceptions import InvalidValueError, PhysicalConsistencyError, ShapeError
from excite.rigid_body import InertialParameters

COM = [0.01, -0.02, 0.06]


def rot_x(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def kuka_rotation(a, b, c):
    """KUKA A, B, C (deg): about Z, then the new Y, then the new X."""
    return rot_z(a) @ rot_y(b) @ rot_x(c)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def random_payload(rng):
    """Random mass and COM; principal moments from positive second moments (so the triangle
    inequality holds), turned by a random rotation."""
    second = rng.uniform(1e-4, 5e-3, 3)  # integral of x_i^2 dm
    moments = second.sum() - second
    rot = random_rotation(rng)
    return InertialParameters(
        rng.uniform(0.1, 10.0), rng.normal(scale=0.1, size=3), rot @ np.diag(moments) @ rot.T
    )


def box(mass=2.0, size=(0.1, 0.2, 0.3), rotation=None, com=COM):
    body = InertialParameters.box(mass, size)
    rot = np.eye(3) if rotation is None else rotation
    return InertialParameters(mass, np.array(com, dtype=float), rot @ body.inertia_com @ rot.T)


def box_moments(mass=2.0, size=(0.1, 0.2, 0.3)):
    a, b, c = size
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


# ------------------------------------------------------------------------------ UR


def test_ur_point_mass_is_mass_cog_and_zero_inertia():
    ur = to_ur(InertialParameters.point_mass(2.0, COM))
    assert ur["mass"] == 2.0 and ur["cog"] == COM and ur["inertia"] == [0.0] * 6
    assert ur["script"] == (
        "set_target_payload(2.0, [0.01, -0.02, 0.06], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0])"
    )
    assert all(type(v) is float for v in [ur["mass"], *ur["cog"], *ur["inertia"]])


def test_ur_inertia_order_is_diagonal_then_xy_xz_yz():
    inertia = np.array([[0.04, -0.001, 0.002], [-0.001, 0.05, -0.003], [0.002, -0.003, 0.06]])
    ur = to_ur(InertialParameters(1.5, COM, inertia))
    assert ur["inertia"] == [0.04, 0.05, 0.06, -0.001, 0.002, -0.003]
    assert ur["script"] == (
        "set_target_payload(1.5, [0.01, -0.02, 0.06], [0.04, 0.05, 0.06, -0.001, 0.002, -0.003])"
    )


def test_ur_inertia_is_about_the_cog_not_the_flange_origin():
    body = box()
    phi = body.to_phi()
    ur = to_ur(body)
    np.testing.assert_array_equal(ur["inertia"], [*box_moments(), 0.0, 0.0, 0.0])
    # phi's inertia is about the flange origin: the CoG one plus m (|c|^2 1 - c c^T), by hand
    m, (x, y, z) = 2.0, COM
    about_origin = [
        ur["inertia"][0] + m * (y * y + z * z),  # Ixx
        ur["inertia"][3] - m * x * y,  # Ixy
        ur["inertia"][4] - m * x * z,  # Ixz
        ur["inertia"][1] + m * (x * x + z * z),  # Iyy
        ur["inertia"][5] - m * y * z,  # Iyz
        ur["inertia"][2] + m * (x * x + y * y),  # Izz
    ]
    np.testing.assert_allclose(phi[:6], about_origin, rtol=1e-14)
    assert abs(phi[0] - ur["inertia"][0]) > 1e-3  # the two differ: the frame matters
    np.testing.assert_array_equal(ur["cog"], phi[6:9] / phi[9])


# ------------------------------------------------------------------------------ Franka


def test_franka_point_mass():
    fr = to_franka(InertialParameters.point_mass(2.0, COM))
    assert fr == {"load_mass": 2.0, "F_x_Cload": COM, "load_inertia": [0.0] * 9}


def test_franka_inertia_is_column_major_about_the_com():
    ixx, iyy, izz, ixy, ixz, iyz = 0.04, 0.05, 0.06, -0.001, 0.002, -0.003
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    fr = to_franka(InertialParameters(1.5, COM, inertia))
    # column j is [I_xj, I_yj, I_zj]: every off-diagonal different, so each position is checked
    assert fr["load_inertia"] == [ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz]
    assert fr["F_x_Cload"] == COM and fr["load_mass"] == 1.5
    back = from_franka(fr)
    np.testing.assert_array_equal(back.inertia_com, inertia)
    # a 9-vector that is not a symmetric matrix is refused, not silently transposed
    asym = [ixx, ixy, ixz, 0.007, iyy, iyz, ixz, iyz, izz]
    with pytest.raises(PhysicalConsistencyError, match="symmetric"):
        from_franka({**fr, "load_inertia": asym})


def test_franka_text():
    body = InertialParameters(1.5, COM, np.diag([0.04, 0.05, 0.06]))
    assert format_payload(body, "franka") == (
        "robot.setLoad(1.5, {{0.01, -0.02, 0.06}}, "
        "{{0.04, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 0.06}});"
    )


# ------------------------------------------------------------------------------ KUKA


def test_kuka_axis_aligned_box_has_zero_angles_and_its_diagonal():
    kuka = to_kuka(box())
    assert (kuka["M"], kuka["X"], kuka["Y"], kuka["Z"]) == (2.0, 10.0, -20.0, 60.0)
    assert (kuka["A"], kuka["B"], kuka["C"]) == (0.0, 0.0, 0.0)
    np.testing.assert_allclose([kuka["JX"], kuka["JY"], kuka["JZ"]], box_moments(), rtol=1e-14)


@pytest.mark.parametrize(
    "angles", [(30.0, -20.0, 10.0), (-40.0, 15.0, 35.0), (5.0, 0.0, 0.0), (0.0, 0.0, -25.0)]
)
@pytest.mark.parametrize("size", [(0.1, 0.2, 0.3), (0.3, 0.05, 0.12)])
def test_kuka_rotated_box_gives_back_the_angles_and_moments(angles, size):
    body = box(size=size, rotation=kuka_rotation(*angles))
    kuka = to_kuka(body)
    np.testing.assert_allclose([kuka["A"], kuka["B"], kuka["C"]], angles, atol=1e-9)
    np.testing.assert_allclose(
        [kuka["JX"], kuka["JY"], kuka["JZ"]], box_moments(size=size), rtol=1e-12
    )
    np.testing.assert_allclose([kuka["X"], kuka["Y"], kuka["Z"]], [10.0, -20.0, 60.0])


def test_kuka_large_rotation_picks_the_equivalent_axes_closest_to_the_flange():
    """A box turned 120 deg about z is the same body as one turned 30 deg with its x and y
    moments swapped; the smaller turn is reported."""
    size = (0.1, 0.2, 0.3)
    kuka = to_kuka(box(size=size, rotation=rot_z(120.0)))
    np.testing.assert_allclose([kuka["A"], kuka["B"], kuka["C"]], [30.0, 0.0, 0.0], atol=1e-9)
    jxx, jyy, jzz = box_moments(size=size)
    np.testing.assert_allclose([kuka["JX"], kuka["JY"], kuka["JZ"]], [jyy, jxx, jzz], rtol=1e-12)


def test_kuka_half_way_tie_goes_to_the_positive_angle():
    kuka = to_kuka(box(rotation=rot_z(45.0)))
    np.testing.assert_allclose([kuka["A"], kuka["B"], kuka["C"]], [45.0, 0.0, 0.0], atol=1e-7)


@pytest.mark.slow
def test_kuka_principal_frame_is_the_closest_of_the_24_choices(rng):
    perms = vendor._SIGNED_PERMUTATIONS
    assert len(perms) == 24 and len({p.tobytes() for p in perms}) == 24
    for _ in range(200):
        body = random_payload(rng)
        rot, moments = principal_axes(body.inertia_com)
        assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(
            rot @ np.diag(moments) @ rot.T, body.inertia_com, rtol=0, atol=1e-14
        )
        assert all(np.trace(rot) >= np.trace(rot @ p) - 1e-12 for p in perms)
        kuka = to_kuka(body)
        assert abs(kuka["B"]) < 63.0  # far from the gimbal lock at 90
        assert all(abs(kuka[k]) <= 180.0 for k in "ABC")
        np.testing.assert_allclose(
            kuka_rotation(kuka["A"], kuka["B"], kuka["C"]), rot, rtol=0, atol=1e-12
        )


def test_kuka_cylinder_tilted_about_x():
    """Two equal moments: the axes in their plane are free; the closest frame is taken."""
    m, r, h = 3.0, 0.04, 0.2
    moments = np.array([m * (3 * r * r + h * h) / 12, m * (3 * r * r + h * h) / 12, m * r * r / 2])
    upright = InertialParameters(m, COM, np.diag(moments))
    spun = upright.transformed(rot_z(40.0), [0.0, 0.0, 0.0])  # about its own axis: no change
    tilted = InertialParameters(m, COM, rot_x(20.0) @ np.diag(moments) @ rot_x(20.0).T)
    for body, angles in ((upright, (0, 0, 0)), (spun, (0, 0, 0)), (tilted, (0, 0, 20))):
        kuka = to_kuka(body)
        np.testing.assert_allclose([kuka["A"], kuka["B"], kuka["C"]], angles, atol=1e-9)
        np.testing.assert_allclose([kuka["JX"], kuka["JY"], kuka["JZ"]], moments, rtol=1e-12)


def test_kuka_point_mass_and_sphere():
    for body in (
        InertialParameters.point_mass(2.0, COM),
        InertialParameters(2.0, COM, np.eye(3) * 0.4 * 2.0 * 0.05**2),
    ):
        kuka = to_kuka(body)
        assert (kuka["A"], kuka["B"], kuka["C"]) == (0.0, 0.0, 0.0)
        np.testing.assert_allclose(
            [kuka["JX"], kuka["JY"], kuka["JZ"]], np.diag(body.inertia_com), rtol=1e-14
        )


def test_kuka_text():
    body = box(size=(0.1, 0.2, 0.3))
    j = box_moments()
    kuka = to_kuka(body)
    jx, jy, jz = (vendor._num(kuka[k]) for k in ("JX", "JY", "JZ"))
    assert float(jx) == pytest.approx(j[0], rel=1e-14)
    assert format_payload(body, "kuka") == (
        f"{{M 2.0, CM {{X 10.0, Y -20.0, Z 60.0, A 0.0, B 0.0, C 0.0}}, J {{X {jx}, Y {jy}, Z {jz}}}}}"
    )
    tiny = InertialParameters(0.5, [1e-5, 0.0, 0.0], np.diag([1e-7, 2e-7, 2.5e-7]))
    text = format_payload(tiny, "kuka")
    assert "e-" not in text and "X 0.01," in text and "Z 0.00000025}" in text


# ------------------------------------------------------------------------------ round trips


@pytest.mark.parametrize(
    "to, back", [(to_ur, from_ur), (to_franka, from_franka), (to_kuka, from_kuka)]
)
@pytest.mark.slow
def test_round_trip_to_phi(rng, to, back):
    for _ in range(300):
        body = random_payload(rng)
        phi = body.to_phi()
        again = back(to(body)).to_phi()
        np.testing.assert_allclose(again, phi, rtol=1e-12, atol=1e-12 * np.abs(phi).max())


def test_round_trip_through_the_pasted_numbers(rng):
    """The text's numbers are exact: reading them back gives the dict's floats."""
    for _ in range(50):
        body = random_payload(rng)
        ur_text = format_payload(body, "ur")
        inner = ur_text[len("set_target_payload(") : -1]
        mass, rest = inner.split(", ", 1)
        cog, inertia = rest[1:-1].split("], [")
        parsed = {
            "mass": float(mass),
            "cog": [float(v) for v in cog.split(", ")],
            "inertia": [float(v) for v in inertia.split(", ")],
        }
        assert parsed == {k: v for k, v in to_ur(body).items() if k != "script"}
        kuka_text = format_payload(body, "kuka")
        numbers = [float(v) for v in re.findall(r"[A-Z] (-?[0-9.]+)", kuka_text)]
        kuka = to_kuka(body)
        assert numbers == [kuka[k] for k in ("M", "X", "Y", "Z", "A", "B", "C", "JX", "JY", "JZ")]


def test_kuka_round_trip_of_the_dict_itself(rng):
    for _ in range(50):
        kuka = to_kuka(random_payload(rng))
        again = to_kuka(from_kuka(kuka))
        for key, value in kuka.items():
            assert again[key] == pytest.approx(value, rel=1e-9, abs=1e-9)


# ------------------------------------------------------------------------------ errors


def test_format_payload_formats_and_unknown_format():
    body = box()
    assert FORMATS == ("ur", "franka", "kuka")
    for fmt in FORMATS:
        text = format_payload(body, fmt)
        assert text and "\n" not in text
    with pytest.raises(InvalidValueError, match="unknown payload format 'abb'") as info:
        format_payload(body, "abb")
    assert "ur, franka, kuka" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("to", [to_ur, to_franka, to_kuka])
def test_unphysical_payloads_are_refused(to):
    with pytest.raises(PhysicalConsistencyError, match="mass must be >= 0"):
        InertialParameters(-1.0, COM, np.eye(3) * 1e-3)  # no such payload can be made
    with pytest.raises(PhysicalConsistencyError, match="positive mass"):
        to(InertialParameters(0.0, COM, np.eye(3) * 1e-3))
    with pytest.raises(PhysicalConsistencyError, match="positive semidefinite"):
        to(InertialParameters(1.0, COM, np.diag([1e-3, 1e-3, -1e-3])))
    with pytest.raises(InvalidValueError, match="InertialParameters"):
        to(np.arange(10.0))


@pytest.mark.parametrize(
    "back, data, missing",
    [
        (from_ur, {"mass": 1.0, "cog": COM}, "inertia"),
        (from_franka, {"load_mass": 1.0, "load_inertia": [0.0] * 9}, "F_x_Cload"),
        (from_kuka, {"M": 1.0, "X": 0, "Y": 0, "Z": 0, "A": 0, "B": 0, "C": 0}, "JX, JY, JZ"),
    ],
)
def test_missing_keys_are_named(back, data, missing):
    with pytest.raises(InvalidValueError, match=f"missing {missing}$"):
        back(data)


def test_from_vendor_refuses_bad_mass_and_shapes():
    with pytest.raises(PhysicalConsistencyError, match="UR mass must be positive"):
        from_ur({"mass": 0.0, "cog": COM, "inertia": [0.0] * 6})
    with pytest.raises(ShapeError, match=r"UR inertia must have shape \(6,\)"):
        from_ur({"mass": 1.0, "cog": COM, "inertia": [0.0] * 9})
    with pytest.raises(InvalidValueError, match="NaN"):
        from_kuka(
            dict(zip("M X Y Z A B C JX JY JZ".split(), [1.0, np.nan, *[0.0] * 8], strict=True))
        )


def test_signed_permutations_are_the_rotation_group_of_the_cube():
    mats = vendor._SIGNED_PERMUTATIONS
    keys = {m.tobytes() for m in mats}
    for a, b in itertools.product(mats, repeat=2):  # closed under products
        assert (a @ b).tobytes() in keys or (a @ b + 0.0).tobytes() in keys
