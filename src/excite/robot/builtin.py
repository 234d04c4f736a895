"""Built-in robots, written from their published parameters.

UR5e: Universal Robots' standard DH parameters and masses ("DH parameters for calculations of
kinematics and dynamics", UR support article), inertia tensors from UR's ROS 2 description
(``Universal_Robots_ROS2_Description``, ``config/ur5e/physical_parameters.yaml``), rotated from
that description's link axes into the DH axes; limits from the UR5e user manual (the same
description's ``joint_limits.yaml``). PUMA 560: Corke and Armstrong-Helouvry, "A search for consensus among
model parameters reported for the PUMA 560 robot", ICRA 1994.

A DH table becomes this package's frames (joint frame on the joint axis, see ``model``) by
taking frame i = DH frame i-1 rotated by q_i about its z axis; the last frame is slid along
the last axis onto DH frame n (the tool flange), so the payload frame is the flange frame.
In frame i, link i runs from the origin (on joint i's axis) to (a_i, 0, d_i), where joint i+1's
axis crosses it.

Collision bodies (capsules, :mod:`excite.robot.geometry`) follow the same link lengths. UR5e:
the lateral offsets of the upper arm (0.138 m along joint 2's axis) and of the forearm
(0.007 m) and the measured housing radii (shoulder and elbow 0.060 m, upper arm 0.054, forearm
0.040, wrists 0.045, base 0.06) of UR's ROS 2 description (``physical_parameters.yaml``), each
radius made 5 mm larger, the base 0.075 m (its footprint is 149 mm across). PUMA 560: envelopes
of the arm's outline around the same DH lengths, generous (the links are castings). A capsule
symmetric about a joint axis is the same set in the two frames that axis joins; it is put on
the one that keeps the allowed pairs few.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from excite.exceptions import RobotModelError
from excite.rigid_body.inertia import InertialParameters
from excite.robot.geometry import Capsule, CollisionGeometry, adjacent_pairs
from excite.robot.model import RobotModel

Array = NDArray[np.float64]


def _dh_frame(d: float, a: float, alpha: float) -> Array:
    """Tz(d) Tx(a) Rx(alpha): the fixed part of a standard DH transform."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array([[1, 0, 0, a], [0, ca, -sa, 0], [0, sa, ca, d], [0, 0, 0, 1.0]])


def robot_from_dh(
    name: str,
    dh: Array,
    links: list[InertialParameters],
    q_limits: Array,
    dq_max: Array | float = np.inf,
    tau_max: Array | float = np.inf,
    rated_payload: float = float("nan"),
    collision: CollisionGeometry | None = None,
) -> RobotModel:
    """Build a revolute arm from standard DH rows ``(d, a, alpha)`` (n, 3) and link inertial
    parameters given in the DH link frames (link i in DH frame i); ``collision`` in this
    package's frames (see the module docstring)."""
    n = len(dh)
    if dh[-1, 1] != 0 or dh[-1, 2] != 0:
        raise RobotModelError("the last DH row must have a = alpha = 0 to place the flange frame")
    fixed = [_dh_frame(*row) for row in dh]
    placements = [np.eye(4), *fixed[:-1]]
    placements[-1] = placements[-1] @ _dh_frame(dh[-1, 0], 0.0, 0.0)
    # DH frame i seen from this package's frame i: F_i for i < n, identity for the flange.
    dh_in_frame = [*fixed[:-1], np.eye(4)]
    phi = [
        link.transformed(t[:3, :3], t[:3, 3]).to_phi()
        for link, t in zip(links, dh_in_frame, strict=True)
    ]
    return RobotModel(
        name=name,
        joint_names=tuple(f"joint{i + 1}" for i in range(n)),
        placements=np.array(placements),
        axes=np.tile([0.0, 0.0, 1.0], (n, 1)),
        prismatic=np.zeros(n, dtype=bool),
        link_phi=np.array(phi),
        q_min=q_limits[:, 0],
        q_max=q_limits[:, 1],
        dq_max=np.broadcast_to(dq_max, (n,)),
        ddq_max=np.full(n, np.inf),
        tau_max=np.broadcast_to(tau_max, (n,)),
        rated_payload=rated_payload,
        payload_frame="tool flange (DH frame n)",
        source={"builtin": name},
        collision=collision,
    )


def _sym(ixx: float, ixy: float, ixz: float, iyy: float, iyz: float, izz: float) -> Array:
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


# v_ros = R v_dh for the UR ROS 2 link frames (read off physical_parameters.yaml's COM comments):
# links 1 and 4: (x, y, z)_ros = (x, -z, y)_dh; link 5: (x, y, z)_ros = (x, z, -y)_dh; others
# identical.
UR_ROS_FROM_DH: dict[int, Array] = {
    0: np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    3: np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),
    4: np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
}

UR5E_DH = np.array(
    [
        [0.1625, 0.0, np.pi / 2],
        [0.0, -0.425, 0.0],
        [0.0, -0.3922, 0.0],
        [0.1333, 0.0, np.pi / 2],
        [0.0997, 0.0, -np.pi / 2],
        [0.0996, 0.0, 0.0],
    ]
)
UR5E_MASS = np.array([3.761, 8.058, 2.846, 1.37, 1.3, 0.365])
UR5E_COM_DH = np.array(
    [
        [0.0, -0.02561, 0.00193],
        [0.2125, 0.0, 0.11336],
        [0.15, 0.0, 0.0265],
        [0.0, -0.0018, 0.01634],
        [0.0, 0.0018, 0.01634],
        [0.0, 0.0, -0.001159],
    ]
)
UR5E_INERTIA_ROS = np.array(
    [
        _sym(0.00700210, 0.00000073, -0.00001053, 0.00648091, 0.00049994, 0.00657286),
        _sym(0.01505885, -0.00005400, 0.00000563, 0.33388086, -0.00000181, 0.33247207),
        _sym(0.00399632, -0.00001365, 0.00137272, 0.07879254, -0.00000660, 0.07848510),
        _sym(0.00165491, -0.00000282, -0.00000438, 0.00135962, 0.00010157, 0.00126279),
        _sym(0.00135617, -0.00000274, 0.00000444, 0.00127827, -0.00005048, 0.00096614),
        _sym(0.00018694, 0.00000006, -0.00000017, 0.00018908, -0.00000092, 0.00025756),
    ]
)


def ur5e_inertia_dh() -> Array:
    """UR5e link inertias about the COM in the DH link frames, (6, 3, 3): I_dh = R^T I_ros R."""
    out = []
    for i, inertia in enumerate(UR5E_INERTIA_ROS):
        rot = UR_ROS_FROM_DH.get(i, np.eye(3))
        out.append(rot.T @ inertia @ rot)
    return np.array(out)


_Point = tuple[float, float, float]


def _bodies(
    rows: Sequence[tuple[str, int, _Point, _Point, float]], always_near: tuple[tuple[str, str], ...]
) -> CollisionGeometry:
    capsules = tuple(
        Capsule(name, frame, np.array(a), np.array(b), r) for name, frame, a, b, r in rows
    )
    return CollisionGeometry(capsules, frozenset(adjacent_pairs(capsules)) | set(always_near))


# In frame i (see the module docstring). Joint 2's axis is -y in frame 1, the lateral z of
# frames 2-4 points to the side of the upper arm, and the wrist bodies lie along their own axes.
UR5E_BODIES = [
    ("base", 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.09), 0.075),
    ("shoulder", 1, (0.0, 0.0, 0.1625), (0.0, -0.138, 0.1625), 0.065),
    ("upper_arm", 2, (0.0, 0.0, 0.138), (-0.425, 0.0, 0.138), 0.059),
    ("elbow", 3, (0.0, 0.0, 0.007), (0.0, 0.0, 0.138), 0.065),
    ("forearm", 3, (0.0, 0.0, 0.007), (-0.3922, 0.0, 0.007), 0.045),
    ("wrist_1", 4, (0.0, 0.0, 0.007), (0.0, 0.0, 0.1333), 0.05),
    ("wrist_2", 5, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0997), 0.05),
    ("wrist_3", 6, (0.0, 0.0, -0.0996), (0.0, 0.0, -0.045), 0.05),
]
# wrist_1 (frame 4) lies in a plane through joint 5's axis and wrist_3 (frame 6) in the
# parallel plane d5 = 0.0997 m away, closer than their radii and the clearance in every pose;
# the upper arm swings past the base 0.138 m off its axis, 4-22 mm from its capsule.
UR5E_ALWAYS_NEAR = (("wrist_1", "wrist_3"), ("base", "upper_arm"))


def ur5e_collision() -> CollisionGeometry:
    """The UR5e's collision bodies (without the payload) and its allowed pairs."""
    return _bodies(UR5E_BODIES, UR5E_ALWAYS_NEAR)


def ur5e() -> RobotModel:
    """Universal Robots UR5e, the default robot."""
    links = [
        InertialParameters(m, c, inertia)
        for m, c, inertia in zip(UR5E_MASS, UR5E_COM_DH, ur5e_inertia_dh(), strict=True)
    ]
    q_lim = np.tile([-2 * np.pi, 2 * np.pi], (6, 1))
    q_lim[2] = [-np.pi, np.pi]  # elbow: +-pi in practice
    return robot_from_dh(
        "ur5e",
        UR5E_DH,
        links,
        q_lim,
        dq_max=np.pi,
        tau_max=np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0]),
        rated_payload=5.0,
        collision=ur5e_collision(),
    )


PUMA560_DH = np.array(
    [
        [0.672, 0.0, np.pi / 2],
        [0.0, 0.4318, 0.0],
        [0.15005, 0.0203, -np.pi / 2],
        [0.4318, 0.0, np.pi / 2],
        [0.0, 0.0, -np.pi / 2],
        [0.0, 0.0, 0.0],
    ]
)
PUMA560_MASS = np.array([0.0, 17.4, 4.8, 0.82, 0.34, 0.09])
PUMA560_COM = np.array(
    [
        [0.0, 0.0, 0.0],
        [-0.3638, 0.006, 0.2275],
        [-0.0203, -0.0141, 0.070],
        [0.0, 0.019, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.032],
    ]
)
PUMA560_INERTIA_DIAG = np.array(
    [
        [0.0, 0.35, 0.0],
        [0.13, 0.524, 0.539],
        [0.066, 0.086, 0.0125],
        [1.8e-3, 1.3e-3, 1.8e-3],
        [0.3e-3, 0.4e-3, 0.3e-3],
        [0.15e-3, 0.15e-3, 0.04e-3],
    ]
)
PUMA560_Q_LIMITS_DEG = np.array(
    [[-160, 160], [-45, 225], [-225, 45], [-110, 170], [-100, 100], [-266, 266]], dtype=float
)


# Frame 4 = the forearm's own axis (joint 4): +y in frame 3 through (a3, 0, d3); the wrist
# centre is d4 along it, where frames 5 and 6 (the flange: d6 = 0 in this table) sit.
PUMA560_BODIES = [
    ("base", 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.45), 0.1),
    ("shoulder", 1, (0.0, 0.12, 0.672), (0.0, -0.12, 0.672), 0.12),
    ("upper_arm", 2, (0.0, 0.0, 0.0), (0.4318, 0.0, 0.0), 0.1),
    ("elbow", 3, (0.0, 0.0, 0.0), (0.0, 0.0, 0.15005), 0.09),
    ("forearm", 3, (0.0203, -0.05, 0.15005), (0.0203, 0.36, 0.15005), 0.07),
    ("wrist", 5, (0.0, 0.0, -0.04), (0.0, 0.0, 0.04), 0.05),
    ("flange", 6, (0.0, 0.0, 0.0), (0.0, 0.0, 0.056), 0.04),
]
# The wrist housing sits in the forearm's fork, the flange starts at the wrist centre, and the
# upper arm turns just above the pedestal.
PUMA560_ALWAYS_NEAR = (("forearm", "wrist"), ("flange", "forearm"), ("base", "upper_arm"))


def puma560_collision() -> CollisionGeometry:
    """The PUMA 560's collision bodies (without the payload) and its allowed pairs."""
    return _bodies(PUMA560_BODIES, PUMA560_ALWAYS_NEAR)


def puma560() -> RobotModel:
    """Unimation PUMA 560, the classic benchmark arm (no published velocity/torque limits)."""
    links = [  # as published: link 3's moments violate the triangle inequality
        InertialParameters.unchecked(m, c, np.diag(d))
        for m, c, d in zip(PUMA560_MASS, PUMA560_COM, PUMA560_INERTIA_DIAG, strict=True)
    ]
    return robot_from_dh(
        "puma560",
        PUMA560_DH,
        links,
        np.deg2rad(PUMA560_Q_LIMITS_DEG),
        collision=puma560_collision(),
    )


BUILTIN_ROBOTS: dict[str, Callable[[], RobotModel]] = {"ur5e": ur5e, "puma560": puma560}
DEFAULT_ROBOT = "ur5e"


def with_builtin_collision(model: RobotModel) -> RobotModel:
    """``model`` with its built-in robot's collision bodies if it is a built-in robot stored
    without them (a model file or data set written before they existed: same content hash),
    else ``model`` itself."""
    maker = BUILTIN_ROBOTS.get(str(model.source.get("builtin", "")))
    if model.collision is not None or maker is None:
        return model
    builtin = maker()
    if builtin.content_hash != model.content_hash:
        return model
    return replace(model, collision=builtin.collision)
