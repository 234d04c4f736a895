"""Allowed collision pairs from an SRDF, MoveIt's semantic robot description.

Its ``<disable_collisions link1="a" link2="b" reason="..."/>`` entries name the link pairs a
planner never checks: adjacent, never in collision, or in collision by default (bodies whose
meshes overlap where they are joined). The capsules that bound the meshes are fatter than the
meshes, so a pair the SRDF knows to be harmless (the Panda's link2 and link4 in its ready pose)
can be closer than the clearance; with ``--srdf`` excite allows those pairs as MoveIt does.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

from excite._files import require_file
from excite.exceptions import URDFError
from excite.robot.geometry import Capsule, Pair


def disabled_links(path: str | Path) -> set[tuple[str, str]]:
    """The link pairs (sorted names) of an SRDF's ``disable_collisions`` entries."""
    p = require_file(path, "SRDF", URDFError)
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as err:
        raise URDFError(f"cannot parse SRDF {p}: {err}") from None
    if root.find("link") is not None or root.find("joint") is not None:
        raise URDFError(f"{p} is a URDF (it defines links or joints), not an SRDF")
    pairs = set()
    for entry in root.iter("disable_collisions"):
        a, b = entry.get("link1"), entry.get("link2")
        if not a or not b:
            raise URDFError(f"SRDF {p}: a disable_collisions entry without link1 and link2")
        pairs.add((min(a, b), max(a, b)))
    return pairs


def allowed_bodies(
    path: str | Path, links: Iterable[str], capsules: Iterable[Capsule]
) -> set[Pair]:
    """The capsule pairs the SRDF at ``path`` allows: every capsule of one link of a disabled
    pair with every capsule of the other (a link's capsules are named ``link`` or
    ``link[k]``). ``links``: the URDF's link names; a pair naming another link is refused (the
    SRDF of another robot, or a typo)."""
    known = set(links)
    pairs = disabled_links(path)
    unknown = sorted({name for pair in pairs for name in pair} - known)
    if unknown:
        raise URDFError(f"SRDF {path} names links the URDF does not have: {unknown[:5]}")
    by_link: dict[str, list[str]] = {}
    for capsule in capsules:
        by_link.setdefault(capsule.name.split("[")[0], []).append(capsule.name)
    return {
        (min(x, y), max(x, y))
        for a, b in pairs
        for x in by_link.get(a, [])
        for y in by_link.get(b, [])
        if x != y
    }
