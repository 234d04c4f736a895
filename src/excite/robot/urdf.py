"""Serial chains from URDF files, parsed with yourdfpy (meshes are never loaded).

Fixed joints are merged into their parent body, continuous joints become revolute joints
without position limits, and locked joints (e.g. a gripper) are frozen at a given position and
merged like fixed ones. Each moving joint's frame is its child link's frame, so the payload
frame of the result is the frame of the last moving joint's child link.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
from numpy.typing import NDArray

from excite.dynamics.inertia import InertialParameters
from excite.dynamics.spatial import rotation_about_axis
from excite.exceptions import URDFError
from excite.robot.model import RobotModel

Array = NDArray[np.float64]
_MOVING = {"revolute", "continuous", "prismatic"}


def _parse(path: Path) -> Any:
    import yourdfpy  # heavy (trimesh); imported only when a URDF is read

    if not path.is_file():
        raise URDFError(f"URDF file not found: {path}")
    try:  # yourdfpy silently recovers from broken XML: insist on well-formed input first
        ElementTree.parse(path)
    except ElementTree.ParseError as err:
        raise URDFError(f"cannot parse URDF {path}: malformed XML ({err})") from err
    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as err:  # yourdfpy/lxml raise many types for malformed files
        raise URDFError(f"cannot parse URDF {path}: {err}") from err
    if urdf.robot is None or not urdf.robot.links:
        raise URDFError(f"URDF {path} defines no links")
    return urdf.robot


def _joint_motion(joint: Any, value: float) -> Array:
    """Homogeneous transform of a joint's motion at position ``value``."""
    out = np.eye(4)
    if joint.type == "fixed" or value == 0.0:
        return out
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    axis = axis / np.linalg.norm(axis)
    if joint.type == "prismatic":
        out[:3, 3] = axis * value
    else:
        out[:3, :3] = rotation_about_axis(axis, np.asarray(value))
    return out


def _link_phi(link: Any, pose: Array) -> Array:
    """phi (10,) of a URDF link's inertial, expressed in the frame where the link sits at ``pose``."""
    inertial = link.inertial
    if inertial is None or inertial.mass is None:
        return np.zeros(10)
    mass = float(inertial.mass)
    if not np.isfinite(mass) or mass < 0:
        raise URDFError(f"link {link.name!r} has invalid mass {mass}")
    origin = inertial.origin if inertial.origin is not None else np.eye(4)
    inertia = np.asarray(
        inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)), float
    )
    if not np.allclose(inertia, inertia.T):
        raise URDFError(f"link {link.name!r} has a non-symmetric inertia")
    if np.linalg.eigvalsh(inertia)[0] < -1e-12 * max(1.0, np.abs(inertia).max()):
        raise URDFError(f"link {link.name!r} has an inertia that is not positive semidefinite")
    frame = pose @ origin
    body = InertialParameters(mass, frame[:3, 3], frame[:3, :3] @ inertia @ frame[:3, :3].T)
    return body.to_phi()


def load_urdf(
    path: str | Path,
    base_link: str | None = None,
    tip_link: str | None = None,
    lock_joints: Iterable[str] | Mapping[str, float] = (),
    name: str | None = None,
) -> RobotModel:
    """Load the serial chain from ``base_link`` (default: the root) to ``tip_link``.

    ``tip_link`` defaults to the end of the only chain of moving joints; ``lock_joints`` names
    joints to freeze (at 0, or at the value a mapping gives, rad or m) and merge into their
    parent body. Raises :class:`URDFError` for a missing or malformed file, a tree that is not
    a serial chain, an unknown link or joint, or impossible inertial data.
    """
    path = Path(path)
    robot = _parse(path)
    locked = (
        dict(lock_joints) if isinstance(lock_joints, Mapping) else dict.fromkeys(lock_joints, 0.0)
    )
    joints = {j.name: j for j in robot.joints}
    links = {link.name: link for link in robot.links}
    unknown = sorted(set(locked) - set(joints))
    if unknown:
        raise URDFError(f"cannot lock unknown joints {unknown} in {path}")
    children: dict[str, list[Any]] = {name: [] for name in links}
    parent_joint: dict[str, Any] = {}
    for j in robot.joints:
        if j.parent not in links or j.child not in links:
            raise URDFError(f"joint {j.name!r} connects unknown links {j.parent!r} -> {j.child!r}")
        if j.type not in _MOVING | {"fixed"}:
            raise URDFError(f"joint {j.name!r} has unsupported type {j.type!r} (serial arms only)")
        if j.child in parent_joint:
            raise URDFError(f"link {j.child!r} has two parent joints: not a tree")
        children[j.parent].append(j)
        parent_joint[j.child] = j

    def moves(j: Any) -> bool:
        return j.type in _MOVING and j.name not in locked

    roots = [name for name in links if name not in parent_joint]
    if base_link is None:
        if len(roots) != 1:
            raise URDFError(f"URDF {path} has {len(roots)} root links {roots}; pass base_link")
        base_link = roots[0]
    for what, link_name in (("base_link", base_link), ("tip_link", tip_link)):
        if link_name is not None and link_name not in links:
            raise URDFError(f"unknown {what} {link_name!r}; links are {sorted(links)}")

    def subtree_has_motion(link_name: str) -> list[str]:
        found = []
        for j in children[link_name]:
            if moves(j):
                found.append(j.name)
            found += subtree_has_motion(j.child)
        return found

    if tip_link is None:
        tip_link = base_link
        while True:
            branches = [j for j in children[tip_link] if moves(j) or subtree_has_motion(j.child)]
            if not branches:
                break
            if len(branches) > 1:
                names = [j.name for j in branches]
                raise URDFError(
                    f"not a serial chain: link {tip_link!r} branches into joints {names}; "
                    "pass tip_link or lock_joints"
                )
            tip_link = branches[0].child

    chain: list[Any] = []
    link_name = tip_link
    while link_name != base_link:
        if link_name not in parent_joint:
            raise URDFError(f"tip_link {tip_link!r} is not below base_link {base_link!r}")
        chain.append(parent_joint[link_name])
        link_name = parent_joint[link_name].parent
    chain.reverse()
    chain_links = {base_link} | {j.child for j in chain}
    moving = [j for j in chain if moves(j)]
    if not moving:
        raise URDFError(f"no moving joints between {base_link!r} and {tip_link!r}")

    # Body k (0 = base) collects every link rigidly attached to the child of moving joint k.
    body_of: dict[str, int] = {base_link: 0}
    pose_in_body: dict[str, Array] = {base_link: np.eye(4)}
    placements: list[Array] = []
    for j in chain:
        parent_pose = pose_in_body[j.parent]
        origin = j.origin if j.origin is not None else np.eye(4)
        if moves(j):
            placements.append(parent_pose @ origin)
            body_of[j.child], pose_in_body[j.child] = len(placements), np.eye(4)
        else:
            body_of[j.child] = body_of[j.parent]
            pose_in_body[j.child] = parent_pose @ origin @ _joint_motion(j, locked.get(j.name, 0.0))

    phi = np.zeros((len(moving) + 1, 10))

    def absorb(link_name: str) -> None:
        body = body_of[link_name]
        phi[body] += _link_phi(links[link_name], pose_in_body[link_name])
        for j in children[link_name]:
            if j.child in chain_links:
                continue
            if moves(j):
                raise URDFError(
                    f"not a serial chain: joint {j.name!r} branches off link {link_name!r}; "
                    "lock it or choose another tip_link"
                )
            origin = j.origin if j.origin is not None else np.eye(4)
            body_of[j.child] = body
            pose_in_body[j.child] = (
                pose_in_body[link_name] @ origin @ _joint_motion(j, locked.get(j.name, 0.0))
            )
            absorb(j.child)

    for link_name in [base_link] + [j.child for j in chain]:
        absorb(link_name)

    def limit(j: Any, attr: str, default: float) -> float:
        value = getattr(j.limit, attr, None) if j.limit is not None else None
        return default if value is None else float(value)

    axes = []
    for j in moving:
        axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        if not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
            raise URDFError(f"joint {j.name!r} has a zero-length axis")
        axes.append(axis)
    bounded = [j.type != "continuous" for j in moving]
    velocity = [limit(j, "velocity", np.inf) for j in moving]
    effort = [limit(j, "effort", np.inf) for j in moving]
    return RobotModel(
        name=name or robot.name or path.stem,
        joint_names=tuple(j.name for j in moving),
        placements=np.array(placements),
        axes=np.array(axes),
        prismatic=np.array([j.type == "prismatic" for j in moving]),
        link_phi=phi[1:],
        q_min=np.array(
            [
                limit(j, "lower", -np.inf) if b else -np.inf
                for j, b in zip(moving, bounded, strict=True)
            ]
        ),
        q_max=np.array(
            [
                limit(j, "upper", np.inf) if b else np.inf
                for j, b in zip(moving, bounded, strict=True)
            ]
        ),
        dq_max=np.array([v if v > 0 else np.inf for v in velocity]),
        ddq_max=np.full(len(moving), np.inf),
        tau_max=np.array([e if e > 0 else np.inf for e in effort]),
    )
