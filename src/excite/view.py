"""A self-contained, interactive 3-D view of a trajectory (one HTML file, no network needed).

The arm's collision bodies (capsules; a sphere is a capsule with a == b) move along one period
of the trajectory, with the floor plane, obstacle boxes and the point of minimum clearance; a
play/pause button and a time slider drive the animation. plotly.js is inlined in the file, so
it opens offline. ``#frame=K`` at the end of the file's URL opens it at animation frame K.
"""

from __future__ import annotations

import html
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_count, as_float_array
from excite.exceptions import ExciteError, InvalidValueError, ShapeError

if TYPE_CHECKING:
    from excite.collision import Environment
    from excite.robot.model import RobotModel
    from excite.trajectory.fourier import FourierTrajectory

Array = NDArray[np.float64]
DIV_ID = "excite-view"
_AROUND, _LATITUDES = 14, 3  # capsule mesh: vertices around the axis, rings per half sphere
_PALETTE = (  # Tableau 10 without its red (the clearance marker) and grey (the floor)
    "#4e79a7", "#f28e2b", "#59a14f", "#b07aa1", "#76b7b2", "#edc948", "#ff9da7", "#9c755f",
)  # fmt: skip


class CapsuleLike(Protocol):
    """What the view reads of a collision body (``excite.robot.geometry.Capsule``): endpoints
    a, b (3,) in m in the coordinates of ``frame`` (0 = base, i = joint frame i), radius m."""

    @property
    def name(self) -> str: ...
    @property
    def frame(self) -> int: ...
    @property
    def a(self) -> ArrayLike: ...
    @property
    def b(self) -> ArrayLike: ...
    @property
    def radius(self) -> float: ...


@dataclass(frozen=True)
class ClearanceMarker:
    """The closest approach to mark: ``distance`` m (negative: penetration), witness points
    ``a`` and ``b`` (3,) in the base frame in m, the two bodies' ``names`` and the time ``t`` s."""

    distance: float
    a: ArrayLike
    b: ArrayLike
    names: tuple[str, str] = ("", "")
    t: float | None = None


@dataclass(frozen=True)
class _Segments:
    """Capsules as world-frame segments over the frame times: ends (T, B, 2, 3) m, radii (B,)."""

    names: tuple[str, ...]
    ends: Array
    radii: Array


def write_view(
    path: str | Path,
    robot: RobotModel,
    trajectory: FourierTrajectory,
    *,
    bodies: Sequence[CapsuleLike] | None = None,
    floor_z: float | None = 0.0,
    boxes: Sequence[Any] = (),
    min_clearance: ClearanceMarker | None = None,
    frames: int = 60,
    title: str = "",
) -> Path:
    """Write the animated 3-D view of ``trajectory`` on ``robot`` to ``path`` (.html).

    bodies: collision capsules (default: ``robot.collision``'s; without any, the arm is drawn
    as thick segments between consecutive joint-frame origins and a sphere at the tip).
    floor_z: height of the floor plane in the base frame, m (None: no floor).
    boxes: obstacles with ``position`` (3,) m, ``rpy`` (3,) rad and full ``size`` (3,) m.
    frames: animation frames over one period, at t_k = k * duration / frames.
    """
    from excite._files import atomic_output

    out = _html_path(path)
    if trajectory.n_joints != robot.n_joints:
        raise ShapeError(
            f"the trajectory has {trajectory.n_joints} joints, robot {robot.name!r} has "
            f"{robot.n_joints}"
        )
    n_frames = _frame_count(frames)
    floor = None if floor_z is None else float(as_float_array(floor_z, "floor_z", ()))
    times = np.linspace(0.0, trajectory.spec.duration, n_frames, endpoint=False)
    q = trajectory.at(times)[0]
    chosen = bodies if bodies is not None else _robot_bodies(robot)
    segments = _segments(robot, q, chosen) if chosen else _skeleton(robot, q)
    corners = {
        str(getattr(box, "name", "") or f"box{k + 1}"): _box_corners(box, k)
        for k, box in enumerate(boxes)
    }
    if len(corners) != len(boxes):
        raise InvalidValueError(f"box names must be unique, got {[b.name for b in boxes]}")
    marker = _checked_marker(min_clearance)
    fig = _figure(segments, times, floor, corners, marker, _title(title, robot, marker))
    page = _document(fig, _info(robot, segments, times, floor, list(corners), marker))
    with atomic_output(out) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return out


def view_trajectory(
    path: str | Path,
    robot: RobotModel,
    trajectory: FourierTrajectory,
    environment: Environment | None = None,
    *,
    frames: int = 60,
    title: str = "",
) -> Path:
    """Write the 3-D view of ``trajectory`` with ``robot``'s collision bodies in ``environment``
    (default: the floor z = 0), marking the minimum clearance on a grid 20 times denser than
    the samples (see :func:`clearance_marker`). What ``excite design/plan --view`` write."""
    from excite.collision import Environment

    _html_path(path)  # before the clearance is computed
    env = Environment() if environment is None else environment
    return write_view(
        path, robot, trajectory, floor_z=env.floor_z, boxes=env.boxes,
        min_clearance=clearance_marker(robot, trajectory, env), frames=frames, title=title,
    )  # fmt: skip


def clearance_marker(
    robot: RobotModel,
    trajectory: FourierTrajectory,
    environment: Environment | None = None,
    oversample: int = 20,
) -> ClearanceMarker | None:
    """The closest approach of ``robot``'s collision bodies to each other (pairs not allowed)
    and to ``environment`` along one period, on a grid ``oversample`` times denser than the
    samples; None if the robot has no collision bodies (nothing to check)."""
    from excite.collision import min_clearance

    spec = trajectory.spec
    count = spec.n_samples * _whole(oversample, "oversample")
    times = np.linspace(0.0, spec.duration, count, endpoint=False)
    found = min_clearance(robot, environment, trajectory.at(times)[0])
    if found.pair is None or found.points is None:
        return None
    a, b = found.points
    return ClearanceMarker(found.distance, a, b, found.pair, float(times[found.sample]))


def _html_path(path: str | Path) -> Path:
    out = Path(path)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InvalidValueError(f"cannot write a 3-D view to {out}: use a .html file name")
    return out


def _frame_count(frames: object) -> int:
    count = _whole(frames, "frames")
    if not 2 <= count <= 1000:
        raise InvalidValueError(f"frames must be between 2 and 1000, got {count}")
    return count


def _robot_bodies(robot: RobotModel) -> tuple[CapsuleLike, ...]:
    """The capsules of ``robot.collision`` (a CollisionGeometry or a sequence), or none."""
    collision = getattr(robot, "collision", None)
    if collision is None:
        return ()
    return tuple(getattr(collision, "capsules", collision))


def _segments(robot: RobotModel, q: Array, bodies: Sequence[CapsuleLike]) -> _Segments:
    """World-frame ends of each capsule at every configuration q (T, n)."""
    from excite.dynamics.kinematics import forward_kinematics

    rot, pos = forward_kinematics(robot, q)
    t = q.shape[0]
    rot = np.concatenate([np.broadcast_to(np.eye(3), (t, 1, 3, 3)), rot], axis=1)
    pos = np.concatenate([np.zeros((t, 1, 3)), pos], axis=1)
    names, ends, radii = [], [], []
    for body in bodies:
        name = str(body.name)
        frame = body.frame
        if isinstance(frame, bool) or not isinstance(frame, int | np.integer):
            raise InvalidValueError(f"body {name!r}: frame must be an integer, got {frame!r}")
        if not 0 <= frame <= robot.n_joints:
            raise InvalidValueError(
                f"body {name!r}: frame {frame} is not one of 0..{robot.n_joints}"
            )
        radius = float(as_float_array(body.radius, f"body {name!r} radius", ()))
        if radius <= 0:
            raise InvalidValueError(f"body {name!r}: radius must be > 0 m, got {radius}")
        local = np.stack(
            [
                as_float_array(body.a, f"body {name!r} a", (3,)),
                as_float_array(body.b, f"body {name!r} b", (3,)),
            ]
        )
        ends.append(np.einsum("tij,ej->tei", rot[:, frame], local) + pos[:, frame, None, :])
        names.append(name)
        radii.append(radius)
    return _Segments(tuple(names), np.stack(ends, axis=1), np.array(radii))


def _skeleton(robot: RobotModel, q: Array) -> _Segments:
    """The arm as segments between consecutive joint-frame origins (T, n) plus a tip sphere."""
    from excite.dynamics.kinematics import forward_kinematics

    _, pos = forward_kinematics(robot, q)
    origins = np.concatenate([np.zeros((q.shape[0], 1, 3)), pos], axis=1)
    reach = float(np.sum(np.linalg.norm(robot.placements[:, :3, 3], axis=1)))
    radius = float(np.clip(0.035 * reach, 0.005, 0.06))
    names, ends = [], []
    for i in range(robot.n_joints):
        seg = origins[:, i : i + 2]
        if np.max(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1)) > 1e-3:
            names.append("base" if i == 0 else f"link {i}")
            ends.append(seg)
    names.append(f"tip ({robot.payload_frame})")
    ends.append(np.repeat(origins[:, -1:], 2, axis=1))
    radii = np.full(len(names), radius)
    radii[-1] = 1.3 * radius
    return _Segments(tuple(names), np.stack(ends, axis=1), radii)


def _capsule_faces() -> Array:
    """Triangles (F, 3) of the capsule mesh made by :func:`_capsule_vertices`."""
    rings = 2 * _LATITUDES
    faces = []
    for k in range(_AROUND):
        nxt = (k + 1) % _AROUND
        faces.append((0, 1 + nxt, 1 + k))
        for r in range(rings - 1):
            lo, hi = 1 + r * _AROUND, 1 + (r + 1) * _AROUND
            faces += [(lo + k, lo + nxt, hi + nxt), (lo + k, hi + nxt, hi + k)]
        last = 1 + (rings - 1) * _AROUND
        faces.append((1 + rings * _AROUND, last + k, last + nxt))
    return np.array(faces)


def _capsule_vertices(ends: Array, radius: float) -> Array:
    """Mesh vertices (T, V, 3) of the capsule with world ends (T, 2, 3) and ``radius`` m:
    a pole, rings of the half sphere around end a, then around end b, and b's pole."""
    axis = ends[:, 1] - ends[:, 0]
    length = np.linalg.norm(axis, axis=-1, keepdims=True)
    u = np.where(length > 1e-12, axis / np.maximum(length, 1e-12), [0.0, 0.0, 1.0])
    helper = np.where(np.abs(u[:, :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(u, e1)
    phi = 2 * np.pi * np.arange(_AROUND) / _AROUND
    theta = np.pi / 2 * np.arange(1, _LATITUDES + 1) / _LATITUDES  # from the pole to the equator
    ring = np.cos(phi)[:, None] * e1[:, None] + np.sin(phi)[:, None] * e2[:, None]  # (T, A, 3)
    parts = [ends[:, 0, None] - radius * u[:, None]]
    for end, sign, angles in ((0, -1.0, theta), (1, 1.0, theta[::-1])):
        for th in angles:
            parts.append(
                ends[:, end, None] + radius * (np.sin(th) * ring + sign * np.cos(th) * u[:, None])
            )
    parts.append(ends[:, 1, None] + radius * u[:, None])
    return np.concatenate(parts, axis=1)


def _box_corners(box: Any, k: int) -> Array:
    """The 8 corners (8, 3) m of an obstacle box with ``position``, ``rpy`` and ``size``."""
    from excite.robot.geometry import rotation_from_rpy

    try:
        position, rpy, size = box.position, box.rpy, box.size
    except AttributeError as err:
        raise InvalidValueError(f"box {k} needs position, rpy and size: {err}") from None
    p = as_float_array(position, f"box {k} position", (3,))
    angles = as_float_array(rpy, f"box {k} rpy", (3,))
    half = as_float_array(size, f"box {k} size", (3,)) / 2
    if np.any(half <= 0):
        raise InvalidValueError(f"box {k}: every size must be > 0 m, got {2 * half}")
    rot = rotation_from_rpy(angles)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return p + (signs * half) @ rot.T


def _checked_marker(marker: ClearanceMarker | None) -> ClearanceMarker | None:
    if marker is None:
        return None
    return ClearanceMarker(
        float(as_float_array(marker.distance, "min_clearance distance", ())),
        as_float_array(marker.a, "min_clearance a", (3,)),
        as_float_array(marker.b, "min_clearance b", (3,)),
        (str(marker.names[0]), str(marker.names[1])),
        None if marker.t is None else float(as_float_array(marker.t, "min_clearance t", ())),
    )


def _marker_text(marker: ClearanceMarker) -> str:
    pair = " and ".join(n for n in marker.names if n)
    when = "" if marker.t is None else f" at t = {marker.t:.2f} s"
    mm = 1000 * marker.distance
    if mm < 0:
        return f"collision: {pair or 'bodies'} penetrate by {-mm:.0f} mm{when}"
    return f"minimum clearance {mm:.0f} mm{': ' + pair if pair else ''}{when}"


def _title(title: str, robot: RobotModel, marker: ClearanceMarker | None) -> str:
    text = html.escape(title or f"{robot.name}: collision model along the trajectory")
    return text if marker is None else f"{text}<br><sup>{html.escape(_marker_text(marker))}</sup>"


def _mesh(vertices: Array, faces: Array, **style: Any) -> Any:
    import plotly.graph_objects as go

    x, y, z = (np.round(vertices[:, d], 4).astype(np.float32) for d in range(3))
    return go.Mesh3d(x=x, y=y, z=z, i=faces[:, 0], j=faces[:, 1], k=faces[:, 2], **style)


def _static_traces(
    floor: float | None,
    extent: Array,
    corners: dict[str, Array],
    marker: ClearanceMarker | None,
) -> list[Any]:
    """Floor plane, boxes and the clearance marker: what does not move."""
    import plotly.graph_objects as go

    traces = []
    if floor is not None:
        (x0, y0), (x1, y1) = extent[0, :2], extent[1, :2]
        quad = np.array([[x0, y0, floor], [x1, y0, floor], [x1, y1, floor], [x0, y1, floor]])
        traces.append(
            _mesh(
                quad,
                np.array([[0, 1, 2], [0, 2, 3]]),
                name=f"floor z = {floor:g} m",
                color="#9a9a9a",
                opacity=0.35,
                hoverinfo="name",
                showlegend=True,
            )
        )
    box_faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    for name, c in corners.items():
        traces.append(
            _mesh(
                c,
                box_faces,
                name=name,
                color="#8c564b",
                opacity=0.45,
                flatshading=True,
                hoverinfo="name",
                showlegend=True,
            )
        )
    if marker is not None:
        pts = np.stack([np.asarray(marker.a), np.asarray(marker.b)])
        traces.append(
            go.Scatter3d(
                x=pts[:, 0],
                y=pts[:, 1],
                z=pts[:, 2],
                mode="lines+markers",
                name=f"{'collision' if marker.distance < 0 else 'least clearance'} "
                f"({1000 * marker.distance:.0f} mm)",
                line={"color": "#d62728", "width": 6},
                marker={"color": "#d62728", "size": 5, "symbol": "diamond"},
                hoverinfo="name",
            )
        )
    return traces


def _extent(segments: _Segments, floor: float | None, corners: dict[str, Array]) -> Array:
    """Lower and upper corners (2, 3) m of everything drawn, with a margin."""
    pts = [segments.ends.reshape(-1, 3) - segments.radii.max()]
    pts.append(segments.ends.reshape(-1, 3) + segments.radii.max())
    pts += corners.values()
    allpts = np.concatenate(pts)
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    if floor is not None:
        lo[2], hi[2] = min(lo[2], floor), max(hi[2], floor)
    margin = 0.1 * float(np.max(hi - lo)) + 0.05
    return np.stack([lo - margin, hi + margin])


def _figure(
    segments: _Segments,
    times: Array,
    floor: float | None,
    corners: dict[str, Array],
    marker: ClearanceMarker | None,
    title: str,
) -> Any:
    """The plotly figure: moving capsules first (the frames restyle those traces), then the rest."""
    import plotly.graph_objects as go

    faces = _capsule_faces()
    meshes = [
        _capsule_vertices(segments.ends[:, b], float(segments.radii[b]))
        for b in range(len(segments.names))
    ]
    styles = [
        {
            "name": name,
            "color": _PALETTE[b % len(_PALETTE)],
            "flatshading": False,
            "hoverinfo": "name",
            "showlegend": True,
            "lighting": {"ambient": 0.55, "diffuse": 0.8},
        }
        for b, name in enumerate(segments.names)
    ]
    moving = list(range(len(meshes)))
    frames = [
        go.Frame(
            name=str(k),
            data=[
                _mesh(mesh[k], faces, **style) for mesh, style in zip(meshes, styles, strict=True)
            ],
            traces=moving,
        )
        for k in range(times.size)
    ]
    extent = _extent(segments, floor, corners)
    data = [_mesh(mesh[0], faces, **style) for mesh, style in zip(meshes, styles, strict=True)]
    data += _static_traces(floor, extent, corners, marker)
    fig = go.Figure(data=data, frames=frames)
    fig.update_layout(_layout(extent, times, title))
    return fig


def _layout(extent: Array, times: Array, title: str) -> dict[str, Any]:
    """Fixed, true-scale axes (the camera does not jump between frames) and the controls."""
    size = extent[1] - extent[0]
    # one fixed tick spacing for all axes (plotly's own would change from frame to frame)
    wanted = float(np.max(size)) / 12
    step = next((s for s in (0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0) if s >= wanted), wanted)
    axes = {
        f"{c}axis": {
            "range": [float(extent[0, d]), float(extent[1, d])], "title": f"{c} [m]",
            "tickmode": "linear", "tick0": 0.0, "dtick": step,
        }
        for d, c in enumerate("xyz")
    }  # fmt: skip
    return {
        "title": {"text": title, "x": 0.02},
        "template": "plotly_white",
        "margin": {"l": 0, "r": 0, "t": 60, "b": 0},
        "legend": {"x": 0.0, "y": 0.92, "bgcolor": "rgba(255,255,255,0.6)"},
        "scene": {
            **axes,
            "aspectmode": "manual",
            "aspectratio": dict(zip("xyz", (size / size.max()).tolist(), strict=True)),
            "camera": {"eye": {"x": 1.05, "y": -1.05, "z": 0.6}, "center": {"z": -0.12}},
            "domain": {"x": [0.15, 1.0], "y": [0.16, 1.0]},  # clear of the legend and controls
        },
        **_controls(times),
    }


def _controls(times: Array) -> dict[str, Any]:
    """The play/pause buttons (real time: one frame per frame interval) and the time slider."""
    now = {"frame": {"duration": 0, "redraw": True}, "mode": "immediate",
           "transition": {"duration": 0}}  # fmt: skip
    play = {**now, "frame": {"duration": 1000.0 * float(times[1] - times[0]), "redraw": True},
            "fromcurrent": True}  # fmt: skip
    pause = {**now, "frame": {"duration": 0, "redraw": False}}
    buttons = [
        {"label": "▶ play", "method": "animate", "args": [None, play]},
        {"label": "❚❚ pause", "method": "animate", "args": [[None], pause]},
    ]
    steps = [
        {"method": "animate", "label": f"{t:.2f}", "args": [[str(k)], now]}
        for k, t in enumerate(times)
    ]
    return {
        "updatemenus": [
            {"type": "buttons", "direction": "left", "x": 0.02, "y": 0.02, "xanchor": "left",
             "yanchor": "bottom", "pad": {"r": 10, "t": 10}, "buttons": buttons}
        ],
        "sliders": [
            {"active": 0, "steps": steps, "x": 0.2, "len": 0.78, "y": 0.02, "yanchor": "bottom",
             "currentvalue": {"prefix": "t = ", "suffix": " s"}, "pad": {"t": 10}}
        ],
    }  # fmt: skip


def _info(
    robot: RobotModel,
    segments: _Segments,
    times: Array,
    floor: float | None,
    box_names: list[str],
    marker: ClearanceMarker | None,
) -> dict[str, Any]:
    """What the file shows, as JSON in the page (for tools and tests)."""
    return {
        "robot": robot.name,
        "frames": int(times.size),
        "times": np.round(times, 6).tolist(),
        "bodies": list(segments.names),
        "floor_z": floor,
        "boxes": box_names,
        "min_clearance": None
        if marker is None
        else {
            "distance": marker.distance,
            "names": list(marker.names),
            "t": marker.t,
            "a": np.asarray(marker.a).tolist(),
            "b": np.asarray(marker.b).tolist(),
        },
    }


# Reads '#frame=K' from the URL (also on later changes) and shows frame K at once; records the
# frame shown in <body data-frame="K">.
_JUMP_SCRIPT = """
var gd = document.getElementById('{plot_id}');
function exciteJump() {
  var m = /frame=(\\d+)/.exec(window.location.hash);
  if (!m) { document.body.dataset.frame = '0'; return; }
  var k = Math.min(parseInt(m[1], 10), gd._transitionData._frames.length - 1);
  Plotly.animate(gd, [String(k)], {mode: 'immediate', transition: {duration: 0},
                                   frame: {duration: 0, redraw: true}})
    .then(function () { document.body.dataset.frame = String(k); });
}
window.addEventListener('hashchange', exciteJump);
exciteJump();
"""


def _document(fig: Any, info: dict[str, Any]) -> str:
    """The whole page: plotly.js inlined, the figure, the info block and the jump script."""
    page = fig.to_html(
        include_plotlyjs=True,
        full_html=False,
        auto_play=False,
        div_id=DIV_ID,
        default_width="100%",
        default_height="100%",
        post_script=_JUMP_SCRIPT,
        config={"responsive": True, "displaylogo": False},
    )
    payload = json.dumps(info).replace("</", "<\\/")
    name = html.escape(str(info["robot"]))
    return (
        '<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8">\n'
        f"<title>excite: {name} trajectory</title>\n"
        "<style>html, body {margin: 0; height: 100%; overflow: hidden;}</style>\n</head>\n"
        f'<body>\n<script type="application/json" id="excite-view-info">{payload}</script>\n'
        f"{page}\n</body>\n</html>\n"
    )


BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_browser() -> str | None:
    """Path of a Chromium-family browser on PATH (Debian's package: ``chromium``), or None."""
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot_view(
    html_path: str | Path,
    png_path: str | Path,
    *,
    frame: int = 0,
    size: tuple[int, int] = (1000, 750),
    browser: str | None = None,
    timeout_s: float = 120.0,
) -> Path:
    """Open the view file ``html_path`` at animation frame ``frame`` in headless Chromium with
    the network blocked (no name resolves, a dead proxy) and save what it shows, ``size`` =
    (width, height) px, to ``png_path``. ExciteError if no browser is found or it fails."""
    import subprocess
    import tempfile

    from excite._files import atomic_output

    exe = browser or find_browser()
    if exe is None:
        raise ExciteError(f"no Chromium found on PATH (tried {', '.join(BROWSERS)})")
    page = Path(html_path).resolve()
    if not page.is_file():
        raise ExciteError(f"no view file {page}")
    width, height = (_whole(v, "size") for v in size)
    with tempfile.TemporaryDirectory() as profile, atomic_output(png_path) as tmp:
        shot = Path(profile) / "screenshot.png"  # Chromium takes the format from the suffix
        command = [
            exe, "--headless", "--disable-gpu", "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader", "--hide-scrollbars", "--no-first-run",
            "--no-default-browser-check", "--disable-extensions", "--disable-sync",
            "--disable-background-networking", "--disable-component-update",
            "--disable-dev-shm-usage", "--host-resolver-rules=MAP * ~NOTFOUND",
            "--proxy-server=127.0.0.1:9", f"--user-data-dir={profile}",
            f"--window-size={width},{height}", "--virtual-time-budget=10000",
            f"--screenshot={shot}", f"{page.as_uri()}#frame={_whole(frame, 'frame')}",
        ]  # fmt: skip
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            command.insert(1, "--no-sandbox")  # Chromium refuses to sandbox as root
        try:
            run = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s)
        except (OSError, subprocess.TimeoutExpired) as err:
            raise ExciteError(f"{exe} could not take the screenshot: {err}") from None
        if run.returncode != 0 or not shot.is_file() or shot.stat().st_size == 0:
            last = (run.stderr.strip().splitlines() or ["no output"])[-1]
            raise ExciteError(f"{exe} failed (exit {run.returncode}): {last}")
        shutil.copyfile(shot, tmp)
    return Path(png_path)


def _whole(value: object, name: str) -> int:
    """``value`` as a whole number >= 0; InvalidValueError naming ``name`` otherwise."""
    try:
        count = as_count(value, name)
    except ValueError as err:
        raise InvalidValueError(str(err)) from None
    if count < 0:
        raise InvalidValueError(f"{name} must be >= 0, got {count}")
    return count
