"""Serial chains from URDF files, parsed with yourdfpy, and their collision bodies.

Fixed joints are merged into their parent body, continuous joints become revolute joints
without position limits, and locked joints (e.g. a gripper) are frozen at a given position and
merged like fixed ones. Each moving joint's frame is its child link's frame, so the payload
frame of the result is the frame of the last moving joint's child link.

Every ``<collision>`` element of a link becomes one capsule on the frame its link is merged
into (:mod:`excite.robot.geometry`): a sphere or a ``<capsule radius length>`` as it is, a
cylinder as the capsule of the same radius and axis, a box as the capsule bounding its corners,
a mesh (``scale`` applied; ``package://`` and relative paths resolved as yourdfpy resolves the
URDF's references) as the capsule bounding its vertices, fitted with trimesh. A mesh that is
missing or unreadable leaves its link without that body, with one warning naming the links:
the dynamics need no meshes, and a URDF is often shared without them. Links named ``name`` get
bodies ``name`` (one element) or ``name[0]``, ``name[1]``, ... (several).
"""

from __future__ import annotations

import io
import logging
import math
import warnings
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
from numpy.typing import NDArray

from excite._files import require_file
from excite.exceptions import URDFError
from excite.rigid_body.inertia import InertialParameters
from excite.rigid_body.spatial import inertia_from_vector, rotation_about_axis, vector_from_inertia
from excite.robot.geometry import (
    Capsule,
    CollisionGeometry,
    bounding_capsule,
    default_allowed,
    rotation_from_rpy,
)
from excite.robot.model import RobotModel
from excite.robot.srdf import allowed_bodies

Array = NDArray[np.float64]
_MOVING = {"revolute", "continuous", "prismatic"}
MAX_LINK_MASS = 1e4  # kg


# numeric attributes yourdfpy reads, and how many numbers each takes
_NUMBERS: dict[str, dict[str, tuple[int, ...]]] = {
    "origin": {"xyz": (3,), "rpy": (3,)},
    "axis": {"xyz": (3,)},
    "limit": dict.fromkeys(("lower", "upper", "effort", "velocity"), (1,)),
    "mass": {"value": (1,)},
    "inertia": dict.fromkeys(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), (1,)),
    "dynamics": dict.fromkeys(("damping", "friction"), (1,)),
    "mimic": dict.fromkeys(("multiplier", "offset"), (1,)),
    "safety_controller": dict.fromkeys(
        ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"), (1,)
    ),
    "calibration": dict.fromkeys(("rising", "falling"), (1,)),
    "box": {"size": (3,)},
    "cylinder": dict.fromkeys(("radius", "length"), (1,)),
    "sphere": {"radius": (1,)},
    "mesh": {"scale": (1, 3)},
    "color": {"rgba": (4,)},
}
_REQUIRED = {"box", "cylinder", "sphere", "mass", "inertia"}  # their attributes must be given
_COMMAS = {"box", "mesh"}  # yourdfpy splits these on commas too


@contextmanager
def _quiet_yourdfpy() -> Iterator[None]:
    """yourdfpy's logger silenced (it logs every unresolved mesh twice; excite warns once)."""
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


def _run_xacro(path: Path, where: str) -> URDFError:
    base = path.name.split(".")[0]
    out = f"{base}.urdf" if f"{base}.urdf" != path.name else f"{base}_expanded.urdf"
    return URDFError(
        f"{path} is a xacro file (it has {where}), not a URDF: run xacro first "
        f"(xacro {path.name} > {out}) and load its output"
    )


def _check_numbers(element: ElementTree.Element, owner: str, inside: str) -> None:
    """Refuse a numeric attribute below ``element`` that is not the right count of numbers
    (``<collision>`` elements are checked where their capsules are made)."""
    for child in element:
        if child.tag == "collision":
            continue
        for attr, counts in _NUMBERS.get(child.tag, {}).items():
            text = child.get(attr)
            shown = f"{owner} {inside}<{child.tag} {attr}='{text}'>"
            if text is None:
                if child.tag in _REQUIRED:
                    raise URDFError(f"{owner} {inside}<{child.tag}> needs {attr}=")
                continue
            parts = (text.replace(",", " ") if child.tag in _COMMAS else text).split()
            try:
                values = [float(part) for part in parts]
            except ValueError:
                values = []
            if len(values) not in counts:
                need = "a number" if counts == (1,) else f"{' or '.join(map(str, counts))} numbers"
                raise URDFError(f"{shown}: needs {need}")
            if any(math.isnan(v) for v in values):
                raise URDFError(
                    f"{owner} has a NaN (not a number) in {inside}<{child.tag} {attr}='{text}'>; "
                    "give a real value"
                )
        _check_numbers(child, owner, f"{inside}<{child.tag}>")


def _check_elements(path: Path, root: ElementTree.Element) -> None:
    """Refuse what yourdfpy would misread or report only deep inside: another root element,
    xacro markup, missing or duplicated names, joints without ends, malformed numbers."""
    if root.tag != "robot" or not root.get("name"):
        what = f"<{root.tag}>" if root.tag != "robot" else "<robot> without a name"
        sdf = " (an SDF file: convert it to URDF first)" if root.tag == "sdf" else ""
        raise URDFError(
            f"{path} is not a URDF: its root element is {what}, not <robot name=...>{sdf}"
        )
    for element in root.iter():
        if element.tag.startswith("{") and "xacro" in element.tag:
            raise _run_xacro(path, f"<xacro:{element.tag.split('}')[1]}>")
        for attr, text in element.attrib.items():
            if "${" in text or "$(" in text:
                raise _run_xacro(path, f"<{element.tag} {attr}='{text}'>")
    for kind in ("link", "joint"):
        names = [e.get("name", "") for e in root.findall(kind)]
        if not all(names):
            raise URDFError(f"URDF {path} has a <{kind}> without a name: give each {kind} one")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise URDFError(
                f"URDF {path} defines {kind} {', '.join(map(repr, twice))} more than once (the "
                f"last would silently replace the others): rename or remove the extra {kind}s"
            )
    for joint in root.findall("joint"):
        name = joint.get("name")
        if not joint.get("type"):
            raise URDFError(f"joint {name!r} has no type= (revolute, continuous, prismatic, fixed)")
        for end in ("parent", "child"):
            linked = joint.find(end)
            if linked is None or not linked.get("link"):
                raise URDFError(f"joint {name!r} has no <{end} link=...>")
    for owner in [*root.findall("link"), *root.findall("joint"), *root.findall("material")]:
        _check_numbers(owner, f"{owner.tag} {owner.get('name')!r}", "")


def _parse(path: Path) -> tuple[Any, dict[str, list[ElementTree.Element]]]:
    """The robot as yourdfpy reads it, and each link's ``<collision>`` elements (read here:
    yourdfpy knows no capsules, so it gets the file without them)."""
    import yourdfpy  # heavy (trimesh); imported only when a URDF is read

    require_file(path, "URDF file", URDFError)
    try:  # yourdfpy silently recovers from broken XML: insist on well-formed input first
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as err:
        if b"xacro:" in path.read_bytes():
            raise _run_xacro(path, "xacro: tags") from err
        raise URDFError(f"cannot parse URDF {path}: malformed XML ({err})") from err
    _check_elements(path, root)
    collisions: dict[str, list[ElementTree.Element]] = {}
    for link in root.findall("link"):
        for element in link.findall("collision"):
            collisions.setdefault(str(link.get("name")), []).append(element)
            link.remove(element)
    try:
        with _quiet_yourdfpy():
            urdf = yourdfpy.URDF.load(
                io.BytesIO(ElementTree.tostring(root)),
                build_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
    except Exception as err:  # yourdfpy/lxml raise many types for malformed files
        raise URDFError(f"cannot parse URDF {path}: {err}") from err
    if urdf.robot is None or not urdf.robot.links:
        raise URDFError(f"URDF {path} defines no links")
    return urdf.robot, collisions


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
    if not np.isfinite(mass) or mass < 0 or mass > MAX_LINK_MASS:
        raise URDFError(
            f"link {link.name!r} has invalid mass {mass:g} kg "
            f"(a link of an arm has 0..{MAX_LINK_MASS:g})"
        )
    origin = inertial.origin if inertial.origin is not None else np.eye(4)
    inertia = np.asarray(
        inertial.inertia if inertial.inertia is not None else np.zeros((3, 3)), float
    )
    if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(inertia))):
        raise URDFError(f"link {link.name!r} has a NaN or inf in its inertial origin or inertia")
    if not np.allclose(inertia, inertia.T):
        raise URDFError(f"link {link.name!r} has a non-symmetric inertia")
    moments = np.linalg.eigvalsh(inertia)
    tol = 1e-9 * max(float(np.abs(moments).max()), 1e-12)
    if moments[0] < -tol:
        raise URDFError(f"link {link.name!r} has an inertia that is not positive semidefinite")
    if moments[0] + moments[1] < moments[2] - tol:
        raise URDFError(
            f"link {link.name!r} has principal moments {np.round(moments, 9).tolist()} that "
            "violate the triangle inequality (no rigid body has them)"
        )
    frame = pose @ origin
    body = InertialParameters(mass, frame[:3, 3], frame[:3, :3] @ inertia @ frame[:3, :3].T)
    return body.to_phi()


@dataclass
class _Tree:
    """A URDF's kinematic tree with the locked joints marked."""

    path: Path
    joints: dict[str, Any]
    links: dict[str, Any]
    locked: dict[str, float]
    children: dict[str, list[Any]] = field(default_factory=dict)
    parent_joint: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def build(cls, path: Path, robot: Any, locked: dict[str, float]) -> _Tree:
        tree = cls(
            path, {j.name: j for j in robot.joints}, {k.name: k for k in robot.links}, locked
        )
        unknown = sorted(set(locked) - set(tree.joints))
        if unknown:
            raise URDFError(f"cannot lock unknown joints {unknown} in {path}")
        for name, value in locked.items():
            joint, limit = tree.joints[name], tree.joints[name].limit
            if not np.isfinite(value):
                raise URDFError(f"locked joint {name!r} must be at a finite position, got {value}")
            if joint.type != "continuous" and limit is not None and limit.lower < limit.upper:
                if not limit.lower <= value <= limit.upper:
                    raise URDFError(
                        f"locked joint {name!r} at {value:g} is outside its limits "
                        f"[{limit.lower:g}, {limit.upper:g}]"
                    )
        tree.children = {name: [] for name in tree.links}
        for j in robot.joints:
            if j.parent not in tree.links or j.child not in tree.links:
                raise URDFError(
                    f"joint {j.name!r} connects unknown links {j.parent!r} -> {j.child!r}"
                )
            if j.type not in _MOVING | {"fixed"}:
                raise URDFError(
                    f"joint {j.name!r} has unsupported type {j.type!r} (serial arms only)"
                )
            if j.child in tree.parent_joint:
                raise URDFError(f"link {j.child!r} has two parent joints: not a tree")
            tree.children[j.parent].append(j)
            tree.parent_joint[j.child] = j
        return tree

    def moves(self, joint: Any) -> bool:
        return joint.type in _MOVING and joint.name not in self.locked

    def motion_below(self, link: str) -> list[str]:
        """Names of the moving joints anywhere below ``link``."""
        found = []
        for j in self.children[link]:
            if self.moves(j):
                found.append(j.name)
            found += self.motion_below(j.child)
        return found

    def root(self) -> str:
        roots = [name for name in self.links if name not in self.parent_joint]
        if len(roots) != 1:
            raise URDFError(
                f"URDF {self.path} has {len(roots)} root links {roots}: name the arm's base "
                "with --base-link (base_link=)"
            )
        return roots[0]

    def end_of_motion(self, base_link: str) -> str:
        """The tip of the only chain of moving joints below ``base_link``."""
        tip = base_link
        while True:
            branches = [
                j for j in self.children[tip] if self.moves(j) or self.motion_below(j.child)
            ]
            if not branches:
                return tip
            if len(branches) > 1:
                motion = {j.name: self.motion_below(j.child) for j in branches}
                for j in branches:
                    if self.moves(j):
                        motion[j.name].insert(0, j.name)
                keep = max(motion, key=lambda name: len(motion[name]))
                others = [n for name, names in motion.items() if name != keep for n in names]
                said = " and ".join(
                    f"{motion[j.name]}" + ("" if self.moves(j) else f" (after fixed {j.name!r})")
                    for j in branches
                )
                raise URDFError(
                    f"not a serial chain: link {tip!r} branches into the moving joints {said}; "
                    "name the tip link (--tip-link) or lock all branches but one (e.g. "
                    f"--lock-joints {','.join(others)} keeps the branch of {motion[keep][0]!r})"
                )
            tip = branches[0].child

    def chain(self, base_link: str, tip_link: str) -> list[Any]:
        """The joints from ``base_link`` down to ``tip_link``, in order."""
        joints: list[Any] = []
        link = tip_link
        while link != base_link:
            if link not in self.parent_joint:
                raise URDFError(f"tip_link {tip_link!r} is not below base_link {base_link!r}")
            joints.append(self.parent_joint[link])
            link = self.parent_joint[link].parent
        return joints[::-1]

    def offset(self, joint: Any) -> Array:
        """Origin times the (locked or zero) motion of a joint that does not move."""
        origin = joint.origin if joint.origin is not None else np.eye(4)
        return origin @ _joint_motion(joint, self.locked.get(joint.name, 0.0))

    def bodies(
        self, base_link: str, chain: list[Any]
    ) -> tuple[list[Array], Array, Array, dict[str, tuple[int, Array]]]:
        """Placements (one 4x4 per moving joint), link_phi (n, 10): every link rigidly
        attached to moving joint k's child merged into body k, in that child's frame, the
        pose (4, 4) of the chain's last link in the last body's frame, and for every merged
        link its body (0 = base, k = moving joint k) and pose (4, 4) in that body's frame."""
        body_of: dict[str, int] = {base_link: 0}
        pose: dict[str, Array] = {base_link: np.eye(4)}
        placements: list[Array] = []
        for j in chain:
            if j.origin is not None and not np.all(np.isfinite(j.origin)):
                raise URDFError(f"joint {j.name!r} has a NaN or inf in its origin")
            if self.moves(j):
                origin = j.origin if j.origin is not None else np.eye(4)
                placements.append(pose[j.parent] @ origin)
                body_of[j.child], pose[j.child] = len(placements), np.eye(4)
            else:
                body_of[j.child], pose[j.child] = body_of[j.parent], pose[j.parent] @ self.offset(j)
        on_chain = {base_link} | {j.child for j in chain}
        tip = chain[-1].child
        side = sorted(
            name
            for link in on_chain - {tip}
            for j in self.children[link]
            if j.child not in on_chain
            for name in ([j.name] if self.moves(j) else []) + self.motion_below(j.child)
        )
        beyond = sorted(self.motion_below(tip))
        if side:
            also = f", and {beyond} lie beyond the tip link {tip!r}" if beyond else ""
            raise URDFError(
                f"not a serial chain: moving joints {side} branch off the chain from "
                f"{base_link!r} to {tip!r}{also}; lock them all (--lock-joints "
                f"{','.join(side + beyond)}) or choose another tip link (--tip-link)"
            )
        if beyond:
            raise URDFError(
                f"moving joints {beyond} lie beyond the tip link {tip!r} and would move the "
                f"payload's body; lock them (--lock-joints {','.join(beyond)}, each at 0 or "
                "NAME=VALUE) or choose a tip link beyond them (--tip-link)"
            )
        phi = np.zeros((len(placements) + 1, 10))
        order = [base_link] + [j.child for j in chain]  # then the side links, breadth first
        for link in order:  # the fixed base's links (body 0) never move: left unvalidated
            if body_of[link] > 0:
                phi[body_of[link]] += _link_phi(self.links[link], pose[link])
            for j in self.children[link]:
                if j.child in on_chain:
                    continue
                body_of[j.child], pose[j.child] = body_of[link], pose[link] @ self.offset(j)
                order.append(j.child)
        attached = {link: (body_of[link], pose[link]) for link in order}
        return placements, phi[1:], pose[chain[-1].child], attached


def _fold_tip(
    placements: list[Array], axes: Array, phi: Array, tip_pose: Array, tip: str, joint: Any
) -> None:
    """Make the tip link's frame the last joint frame, in place: the fixed transform T from
    the last moving joint's child to the tip joins the last placement (T_{n-1,n}(q) =
    placement T motion(R^T axis, q)), the axis is re-expressed, and the last body's inertial
    parameters move into the tip frame. A revolute joint needs the tip's origin on its axis."""
    rot, offset = tip_pose[:3, :3], tip_pose[:3, 3]
    axis = axes[-1] / np.linalg.norm(axes[-1])
    off_axis = offset - (offset @ axis) * axis
    if joint.type != "prismatic" and np.linalg.norm(off_axis) > 1e-9:
        raise URDFError(
            f"tip_link {tip!r} is {1e3 * np.linalg.norm(off_axis):.1f} mm off the axis of the "
            f"last joint {joint.name!r}; choose a tip link on that axis (e.g. the flange) and give "
            "the tool's offset to the estimate (excite estimate --tool-frame, or the tool_frame "
            "argument of estimate_from_logs)"
        )
    placements[-1] = placements[-1] @ tip_pose
    axes[-1] = rot.T @ axes[-1]
    body = phi[-1]
    if body[9] > 0:
        params = InertialParameters.from_phi(body)
        phi[-1] = params.transformed(rot.T, -rot.T @ offset).to_phi()
    elif np.any(body[:6]):  # massless but with inertia: rotate it (no COM to move)
        inertia = rot.T @ inertia_from_vector(body[:6]) @ rot
        phi[-1] = np.concatenate([vector_from_inertia(inertia), np.zeros(4)])


def _limit(joint: Any, attr: str, default: float) -> float:
    value = getattr(joint.limit, attr, None) if joint.limit is not None else None
    return default if value is None else float(value)


def _joints(template: str, names: list[str]) -> str:
    """``template`` filled in for one joint or several."""
    one = len(names) == 1
    return template.format(
        joints=f"joint {names[0]!r}" if one else f"joints {names}",
        has="has" if one else "have",
        gives="gives" if one else "give",
        them="it" if one else "them",
    )


def _joint_arrays(moving: list[Any]) -> dict[str, Any]:
    """Axes, prismatic flags and limits of the moving joints (continuous: no position limits;
    a missing velocity, effort or position limit, or a velocity or effort limit of 0, means
    none is given: one warning per kind names the joints)."""
    axes = []
    for j in moving:
        axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
        if not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
            raise URDFError(f"joint {j.name!r} has a zero-length axis")
        axes.append(axis)
    bounded = [j.type != "continuous" for j in moving]
    velocity = [_limit(j, "velocity", np.inf) for j in moving]
    effort = [_limit(j, "effort", np.inf) for j in moving]
    torque_off = "the torque check is off for {them} (there is no option for torque limits"
    problems: dict[str, list[str]] = {
        "{joints} {has} no <limit>: read as unlimited in position, velocity and effort; give "
        "the real ones in the URDF (or --q-range, --dq-max)": [],
        "{joints} {has} a <limit> without lower= or upper=: read as unlimited in position (the "
        "URDF spec's default 0 would lock {them}); give the real limits in the URDF (or bound "
        "the motion with --q-range)": [],
        "{joints} {has} a <limit> without velocity= (the URDF spec requires it): read as "
        "unlimited in velocity; give the real limit in the URDF or with --dq-max": [],
        "{joints} {has} a <limit> without effort= (the URDF spec requires it): read as "
        f"unlimited in torque, so {torque_off}: give effort= in the URDF)": [],
        "{joints} {gives} velocity=0: read as no limit, so the velocity is unlimited; give "
        "the real limit in the URDF or with --dq-max": [],
        "{joints} {gives} effort=0: read as no limit, so "
        f"{torque_off}: give the real effort= in the URDF)": [],
    }
    no_limit, no_range, no_velocity, no_effort, zero_velocity, zero_effort = problems.values()
    for j, v, e in zip(moving, velocity, effort, strict=True):
        if getattr(j, "mimic", None) is not None:
            raise URDFError(
                f"joint {j.name!r} mimics {j.mimic.joint!r}: coupled joints are not supported; "
                "lock it (--lock-joints) or remove the mimic tag"
            )
        if not (v >= 0 and e >= 0):  # False for NaN too
            raise URDFError(f"joint {j.name!r} has a velocity ({v}) or effort ({e}) limit below 0")
        if j.type in ("revolute", "prismatic") and getattr(j, "limit", None) is None:
            no_limit.append(j.name)
            continue
        if j.limit is None:
            continue
        if j.type != "continuous" and (j.limit.lower is None or j.limit.upper is None):
            no_range.append(j.name)
        if j.limit.velocity is None:
            no_velocity.append(j.name)
        elif v == 0:
            zero_velocity.append(j.name)
        if j.limit.effort is None:
            no_effort.append(j.name)
        elif e == 0:
            zero_effort.append(j.name)
    for problem, names in problems.items():
        if names:
            warnings.warn(_joints(problem, names), stacklevel=3)
    lower = [
        _limit(j, "lower", -np.inf) if b else -np.inf for j, b in zip(moving, bounded, strict=True)
    ]
    upper = [
        _limit(j, "upper", np.inf) if b else np.inf for j, b in zip(moving, bounded, strict=True)
    ]
    return {
        "axes": np.array(axes),
        "prismatic": np.array([j.type == "prismatic" for j in moving]),
        "q_min": np.array(lower),
        "q_max": np.array(upper),
        "dq_max": np.array([v if v > 0 else np.inf for v in velocity]),
        "ddq_max": np.full(len(moving), np.inf),
        "tau_max": np.array([e if e > 0 else np.inf for e in effort]),
    }


def _number(element: ElementTree.Element, attr: str, what: str) -> float:
    try:
        value = float(str(element.get(attr)))
    except ValueError as err:
        raise URDFError(f"{what}: {attr} must be a number, got {element.get(attr)!r}") from err
    if not (np.isfinite(value) and value > 0):
        raise URDFError(f"{what}: {attr} must be > 0, got {value:g}")
    return value


def _numbers(text: str | None, what: str, default: str) -> Array:
    try:
        values = np.array((text or default).replace(",", " ").split(), dtype=float)
    except ValueError as err:
        raise URDFError(f"{what} must be numbers, got {text!r}") from err
    if values.size == 1:
        values = np.repeat(values, 3)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise URDFError(f"{what} must be 3 finite numbers, got {text!r}")
    return values


def _element_pose(element: ElementTree.Element, what: str) -> Array:
    """The 4x4 pose of a ``<collision>``'s ``<origin xyz rpy>`` (identity if none)."""
    out = np.eye(4)
    origin = element.find("origin")
    if origin is not None:
        out[:3, :3] = rotation_from_rpy(_numbers(origin.get("rpy"), f"{what} rpy", "0 0 0"))
        out[:3, 3] = _numbers(origin.get("xyz"), f"{what} xyz", "0 0 0")
    return out


def _mesh_points(path: Path, shape: ElementTree.Element, what: str) -> Array | str:
    """Vertices (N, 3) of a mesh element, scaled, or why they cannot be read."""
    import trimesh  # with yourdfpy; imported only for meshes
    from yourdfpy import filename_handler_magic

    name = shape.get("filename")
    if not name:
        raise URDFError(f"{what}: a mesh needs a filename")
    # the file's real folder first: package:// is found by walking up from it, which a path
    # through a symbolic link to the folder would not reach
    folders = dict.fromkeys([path.resolve().parent, path.parent])
    for folder in folders:
        resolved = Path(filename_handler_magic(name, dir=str(folder)))
        if resolved.is_file():
            break
    else:
        return f"{name} not found"
    try:
        mesh = trimesh.load(str(resolved), force="mesh")
        points = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
    except Exception as err:  # trimesh raises many types for unreadable files
        return f"cannot read {resolved.name} ({type(err).__name__}: {err})"
    if points.ndim != 2 or points.shape[1:] != (3,) or len(points) == 0:
        return f"{resolved.name} has no vertices"
    return points * _numbers(shape.get("scale"), f"{what} scale", "1 1 1")


def _element_capsule(
    path: Path, element: ElementTree.Element, name: str, frame: int, pose: Array
) -> Capsule | str:
    """The capsule of one ``<collision>`` element on ``frame``, its link at ``pose`` there, or
    why a mesh cannot be read."""
    what = f"collision body {name!r}"
    geometry = element.find("geometry")
    shape = geometry[0] if geometry is not None and len(geometry) else None
    if shape is None:
        raise URDFError(f"{what} has no geometry")
    at = pose @ _element_pose(element, what)
    rot, trans = at[:3, :3], at[:3, 3]
    if shape.tag == "sphere":
        radius = _number(shape, "radius", what)
        return Capsule(name, frame, trans, trans, radius)
    if shape.tag in ("cylinder", "capsule"):
        radius, half = _number(shape, "radius", what), 0.5 * _number(shape, "length", what)
        axis = rot[:, 2] * half
        return Capsule(name, frame, trans - axis, trans + axis, radius)
    if shape.tag == "box":
        size = _numbers(shape.get("size"), f"{what} size", "")
        if not np.all(size > 0):
            raise URDFError(f"{what}: box size must be > 0, got {size.tolist()}")
        corners = np.array(list(np.ndindex(2, 2, 2)), dtype=float) - 0.5
        return bounding_capsule(corners * size @ rot.T + trans, name, frame)
    if shape.tag == "mesh":
        points = _mesh_points(path, shape, what)
        if isinstance(points, str):
            return points
        return bounding_capsule(points @ rot.T + trans, name, frame)
    raise URDFError(f"{what} has unknown geometry <{shape.tag}>")


def _capsules(
    path: Path,
    collisions: dict[str, list[ElementTree.Element]],
    attached: dict[str, tuple[int, Array]],
) -> tuple[list[Capsule], list[str]]:
    """A capsule for every ``<collision>`` of the merged links, on their bodies' frames, and the
    bodies whose meshes cannot be read (one warning names them)."""
    capsules, unread = [], []
    for link, (frame, pose) in attached.items():
        elements = collisions.get(link, [])
        for k, element in enumerate(elements):
            name = link if len(elements) == 1 else f"{link}[{k}]"
            capsule = _element_capsule(path, element, name, frame, pose)
            if isinstance(capsule, str):
                unread.append((name, capsule))
            else:
                capsules.append(capsule)
    if unread:
        warnings.warn(
            f"URDF {path.name}: {len(unread)} collision mesh(es) could not be read, so these "
            "links have no collision body and are not checked: "
            + "; ".join(f"{name}: {why}" for name, why in unread),
            stacklevel=3,
        )
    return capsules, [name for name, _ in unread]


def load_urdf(
    path: str | Path,
    base_link: str | None = None,
    tip_link: str | None = None,
    lock_joints: Iterable[str] | Mapping[str, float] = (),
    name: str | None = None,
    srdf: str | Path | None = None,
) -> RobotModel:
    """Load the serial chain from ``base_link`` (default: the root) to ``tip_link``.

    ``tip_link`` defaults to the end of the only chain of moving joints; ``lock_joints`` names
    joints to freeze (at 0, or at the value a mapping gives, rad or m) and merge into their
    parent body. The model's ``collision`` holds a capsule for each ``<collision>`` element
    of the merged links and the default allowed pairs (see the module docstring), and those
    of an SRDF's ``disable_collisions`` entries if ``srdf`` names one
    (:mod:`excite.robot.srdf`). Raises
    :class:`URDFError` for a missing or malformed file, a tree that is not a serial chain, an
    unknown link or joint, impossible inertial data or a malformed collision element.
    """
    path = Path(path)
    robot, collisions = _parse(path)
    if isinstance(lock_joints, str):  # one name, not its characters
        lock_joints = [lock_joints]
    locked = (
        dict(lock_joints) if isinstance(lock_joints, Mapping) else dict.fromkeys(lock_joints, 0.0)
    )
    tree = _Tree.build(path, robot, locked)
    base_link = base_link or tree.root()
    for what, link_name in (("base_link", base_link), ("tip_link", tip_link)):
        if link_name is not None and link_name not in tree.links:
            raise URDFError(f"unknown {what} {link_name!r}; links are {sorted(tree.links)}")
    chain = tree.chain(base_link, tip_link or tree.end_of_motion(base_link))
    moving = [j for j in chain if tree.moves(j)]
    if not moving:
        where = (
            f"between {base_link!r} and {chain[-1].child!r}" if chain else f"below {base_link!r}"
        )
        raise URDFError(f"no moving joints {where}: all of them locked or fixed")
    placements, phi, tip_pose, attached = tree.bodies(base_link, chain)
    arrays = _joint_arrays(moving)
    tip = chain[-1].child
    with _quiet_yourdfpy():  # its mesh resolver logs every mesh it cannot find
        capsules, unread = _capsules(path, collisions, attached)
    if not np.allclose(tip_pose, np.eye(4), rtol=0, atol=1e-12):
        _fold_tip(placements, arrays["axes"], phi, tip_pose, tip, moving[-1])
        rot_t = tip_pose[:3, :3].T  # last-frame bodies into the tip's frame
        capsules = [
            c.moved(rot_t, -rot_t @ tip_pose[:3, 3]) if c.frame == len(moving) else c
            for c in capsules
        ]
    axes = arrays["axes"] / np.linalg.norm(arrays["axes"], axis=1, keepdims=True)
    allowed = default_allowed(
        capsules, np.array(placements), axes, arrays["prismatic"], arrays["q_min"], arrays["q_max"]
    )
    if srdf is not None:
        allowed |= allowed_bodies(srdf, tree.links, capsules)
    return RobotModel(
        name=name or robot.name or path.stem,
        joint_names=tuple(j.name for j in moving),
        placements=np.array(placements),
        link_phi=phi,
        payload_frame=tip,
        source={
            "urdf": str(path.resolve()),
            "base_link": base_link,
            "tip_link": tip,
            "lock_joints": locked,
            **({} if srdf is None else {"srdf": str(Path(srdf).resolve())}),
            **({"bodies_not_read": unread} if unread else {}),
        },
        collision=CollisionGeometry(tuple(capsules), frozenset(allowed)),
        **arrays,
    )
