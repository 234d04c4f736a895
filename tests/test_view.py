"""The 3-D view (``excite.view``): the file's content checked against an independent forward
kinematics (pinocchio), and the page as a person sees it, opened in real headless Chromium with
the network blocked (skipped, with the reason, where no Chromium is installed)."""

from __future__ import annotations

import base64
import json
import re
from dataclasses import replace
from functools import cache
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from excite.exceptions import ExciteError, InvalidValueError, ShapeError
from excite.robot import load_robot
from excite.robot.geometry import Capsule, CollisionGeometry
from excite.trajectory import Amplitudes, FourierTrajectory, TrajectorySpec
from excite.view import ClearanceMarker, find_browser, screenshot_view, write_view

Q0 = np.array([0.1, -1.2, 1.1, -1.4, -1.5, 0.3])
BODIES = (
    Capsule("pedestal", 0, [0.0, 0.0, -0.05], [0.0, 0.0, 0.05], 0.08),
    Capsule("upper arm", 2, [0.0, 0.0, 0.12], [-0.425, 0.0, 0.12], 0.06),
    Capsule("forearm", 3, [0.0, 0.0, 0.0], [-0.392, 0.0, 0.0], 0.05),
    Capsule("tool", 6, [0.0, 0.0, 0.03], [0.0, 0.0, 0.03], 0.05),  # a sphere
)


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur5e")


@pytest.fixture(scope="module")
def trajectory() -> FourierTrajectory:
    """Large per-joint motion (q(0) = q0, dq(0) = 0), so that the arm moves visibly."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 0.5, (6, 3)), rng.normal(0, 0.5, (6, 3))
    a -= (a @ [1.0, 2.0, 3.0])[:, None] / 6.0  # (18)
    b -= b.mean(axis=1, keepdims=True)  # (17)
    return FourierTrajectory(TrajectorySpec(), Q0, Amplitudes(a, b))


def _decode(value) -> np.ndarray:
    """A plotly array: a JSON list or (plotly >= 6) a base64 typed array."""
    if isinstance(value, dict):
        return np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.dtype(value["dtype"]))
    return np.asarray(value)


def _page(path: Path) -> tuple[list, dict, list, dict, str]:
    """Traces, layout and frames passed to plotly.js, the page's info block, and its text."""
    text = path.read_text(encoding="utf-8")
    decoder = json.JSONDecoder()
    at = text.index("Plotly.newPlot(") + len("Plotly.newPlot(")
    values = []
    for _ in range(3):  # the div id, the traces, the layout
        while text[at] in " \n\t,":
            at += 1
        value, at = decoder.raw_decode(text, at)
        values.append(value)
    at = text.index("[", text.index("Plotly.addFrames("))
    frames, _ = decoder.raw_decode(text, at)
    info_at = text.index('id="excite-view-info">') + len('id="excite-view-info">')
    info, _ = decoder.raw_decode(text, info_at)
    return values[1], values[2], frames, info, text


def _vertices(trace: dict) -> np.ndarray:
    return np.stack([_decode(trace[c]).astype(float) for c in "xyz"], axis=1)


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    t = np.clip((points - a) @ d / max(d @ d, 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


@cache
def _pinocchio(robot):
    from excite.testing import to_pinocchio

    model = to_pinocchio(robot)
    return model, model.createData()


def _pin_poses(robot, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(rotation, origin) of frames 0..n from pinocchio's forward kinematics."""
    pin = pytest.importorskip("pinocchio")
    model, data = _pinocchio(robot)
    pin.forwardKinematics(model, data, q)
    return [(np.eye(3), np.zeros(3))] + [
        (data.oMi[i].rotation.copy(), data.oMi[i].translation.copy())
        for i in range(1, robot.n_joints + 1)
    ]


@pytest.mark.slow
def test_the_file_animates_each_body_where_pinocchio_puts_it(robot, trajectory, tmp_path):
    path = write_view(tmp_path / "v.html", robot, trajectory, bodies=BODIES, frames=12)
    traces, layout, frames, info, _ = _page(path)
    names = [c.name for c in BODIES]
    assert [t["name"] for t in traces[: len(BODIES)]] == names
    assert info["frames"] == 12 and info["bodies"] == names
    assert [f["name"] for f in frames] == [str(k) for k in range(12)]
    assert len(layout["sliders"][0]["steps"]) == 12
    times = np.arange(12) * trajectory.spec.duration / 12
    np.testing.assert_allclose(info["times"], times, atol=1e-6)
    q = trajectory.at(times)[0]
    for k in (0, 5, 11):
        poses = _pin_poses(robot, q[k])
        assert frames[k]["traces"] == list(range(len(BODIES)))
        for body, trace in zip(BODIES, frames[k]["data"], strict=True):
            rot, origin = poses[body.frame]
            a, b = rot @ body.a + origin, rot @ body.b + origin
            v = _vertices(trace)
            # every vertex on the capsule's surface (4-decimal, float32 coordinates) ...
            np.testing.assert_allclose(_segment_distance(v, a, b), body.radius, atol=2e-4)
            # ... and the mesh reaches both caps
            axis = (b - a) / np.linalg.norm(b - a) if body.a @ body.a != body.b @ body.b else None
            if axis is not None:
                along = (v - a) @ axis
                assert along.min() == pytest.approx(-body.radius, abs=2e-4)
                assert along.max() == pytest.approx(np.linalg.norm(b - a) + body.radius, abs=2e-4)
    moved = _vertices(frames[5]["data"][1]) - _vertices(frames[0]["data"][1])
    assert np.abs(moved).max() > 0.05  # the upper arm moves by more than 5 cm


def test_without_bodies_the_arm_is_segments_between_joint_origins(robot, trajectory, tmp_path):
    bare = replace(robot, collision=None)
    path = write_view(tmp_path / "v.html", bare, trajectory, frames=4)
    _, _, frames, info, _ = _page(path)
    assert info["bodies"][-1].startswith("tip")
    q = trajectory.at(np.array(info["times"]))[0]
    poses = _pin_poses(bare, q[2])
    origins = np.array([p for _, p in poses])
    drawn = [t for t in frames[2]["data"]]
    assert len(drawn) == len(info["bodies"])
    radius = None
    for trace, name in zip(drawn, info["bodies"], strict=True):
        v = _vertices(trace)
        if name.startswith("tip"):
            d = np.linalg.norm(v - origins[-1], axis=1)
        else:
            i = 0 if name == "base" else int(name.split()[-1])
            d = _segment_distance(v, origins[i], origins[i + 1])
            radius = radius or float(d.mean())
        assert np.ptp(d) < 3e-4  # a capsule around that segment (or a sphere at the tip)
    assert 0.005 <= radius <= 0.06
    # every joint origin is covered: it lies within some drawn body's radius
    covered = np.min(
        [np.linalg.norm(origins[:, None] - _vertices(t)[None], axis=2).min(axis=1) for t in drawn],
        axis=0,
    )
    assert np.all(covered <= 2.5 * radius)


def test_robot_collision_bodies_are_the_default(robot, trajectory, tmp_path):
    geometry = CollisionGeometry(BODIES[:2])
    path = write_view(tmp_path / "v.html", replace(robot, collision=geometry), trajectory, frames=3)
    assert _page(path)[3]["bodies"] == ["pedestal", "upper arm"]


def test_floor_boxes_and_the_clearance_marker(robot, trajectory, tmp_path):
    from scipy.spatial.transform import Rotation

    # what the view reads of an excite.collision.Box
    box = SimpleNamespace(
        size=(0.4, 0.3, 0.2), position=(0.5, -0.2, 0.1), rpy=(0.3, -0.2, 0.9), name="crate"
    )
    marker = ClearanceMarker(0.031, [0.4, -0.1, 0.25], [0.42, -0.1, 0.2], ("forearm", "crate"), 1.5)
    path = write_view(
        tmp_path / "v.html", robot, trajectory, bodies=BODIES, floor_z=-0.1, boxes=[box],
        min_clearance=marker, frames=5,
    )  # fmt: skip
    traces, layout, _, info, _ = _page(path)
    by_name = {t["name"]: t for t in traces}
    floor = _vertices(by_name["floor z = -0.1 m"])
    np.testing.assert_allclose(floor[:, 2], -0.1)
    # the floor spans the arm's reach
    assert floor[:, 0].min() < -0.3 and floor[:, 0].max() > 0.5
    corners = _vertices(by_name["crate"])
    rot = Rotation.from_euler("xyz", box.rpy).as_matrix()  # extrinsic x-y-z: Rz Ry Rx
    local = (corners - box.position) @ rot
    np.testing.assert_allclose(
        np.sort(np.abs(local), axis=0), np.full((8, 3), 0.5 * np.array(box.size)), atol=1e-4
    )
    label = "minimum clearance 31 mm: forearm and crate at t = 1.50 s"
    mark = by_name["least clearance (31 mm)"]
    np.testing.assert_allclose(_vertices(mark), [marker.a, marker.b], atol=1e-9)
    assert label in layout["title"]["text"]
    assert info["min_clearance"]["distance"] == 0.031
    assert info["min_clearance"]["names"] == ["forearm", "crate"]
    assert info["boxes"] == ["crate"] and info["floor_z"] == -0.1


@pytest.mark.slow
def test_the_clearance_marker_is_the_lowest_point_over_the_floor(robot, trajectory, tmp_path):
    from itertools import combinations

    from excite.collision import Environment
    from excite.view import clearance_marker, view_trajectory

    everything = frozenset((a.name, b.name) for a, b in combinations(BODIES, 2))
    arm = replace(robot, collision=CollisionGeometry(BODIES, everything))  # no self pairs
    env = Environment(floor_z=-0.3)
    marker = clearance_marker(arm, trajectory, env)
    # independently: the lowest capsule end on a 20x grid (pinocchio), less its radius
    times = np.arange(2000) * trajectory.spec.duration / 2000
    q = trajectory.at(times)[0]
    lowest = []
    for k in range(len(times)):
        poses = _pin_poses(arm, q[k])
        lowest.append(
            [min((r @ c.a + p)[2], (r @ c.b + p)[2]) - c.radius for c in BODIES[1:]
             for r, p in [poses[c.frame]]]
        )  # fmt: skip
    lowest = np.array(lowest) + 0.3  # (T, bodies): height above the floor
    k, body = np.unravel_index(np.argmin(lowest), lowest.shape)
    assert marker.distance == pytest.approx(lowest[k, body], abs=1e-9)
    assert marker.names == (BODIES[1 + body].name, "floor")
    assert marker.t == pytest.approx(times[k])
    assert marker.b[2] == pytest.approx(-0.3) and marker.a[2] - marker.b[2] == pytest.approx(
        marker.distance
    )
    info = _page(view_trajectory(tmp_path / "v.html", arm, trajectory, env, frames=4))[3]
    assert info["bodies"] == [c.name for c in BODIES] and info["floor_z"] == -0.3
    assert info["min_clearance"]["distance"] == pytest.approx(marker.distance)
    assert clearance_marker(replace(robot, collision=None), trajectory, env) is None


def test_a_penetration_is_called_a_collision(robot, trajectory, tmp_path):
    marker = ClearanceMarker(
        -0.0123, [0.3, 0.0, -0.0123], [0.3, 0.0, 0.0], ("wrist_3", "floor"), 1.0
    )
    path = write_view(tmp_path / "v.html", robot, trajectory, min_clearance=marker, frames=2)
    title = _page(path)[1]["title"]["text"]
    assert "collision: wrist_3 and floor penetrate by 12 mm at t = 1.00 s" in title


@pytest.mark.slow
def test_the_file_is_self_contained(robot, trajectory, tmp_path):
    path = write_view(tmp_path / "v.html", robot, trajectory, bodies=BODIES)
    text = path.read_text(encoding="utf-8")
    tags = re.findall(r"<script\b[^>]*>", text, flags=re.I)
    assert len(tags) >= 3 and not [t for t in tags if re.search(r"\bsrc\s*=", t, flags=re.I)]
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "", text, flags=re.I | re.S)
    assert not re.search(r"https?:|//", markup, flags=re.I), markup  # no link, image, style
    assert "plotly.js v" in text  # the library itself is in the file
    size = path.stat().st_size
    assert 4e6 < size < 8e6, size  # plotly.js (about 4.7 MB) + 60 frames of meshes
    assert _page(path)[3]["frames"] == 60  # the default


def test_no_controls_missing(robot, trajectory, tmp_path):
    _, layout, _, _, text = _page(write_view(tmp_path / "v.html", robot, trajectory, frames=6))
    labels = [b["label"] for b in layout["updatemenus"][0]["buttons"]]
    assert labels == ["▶ play", "❚❚ pause"]
    assert layout["updatemenus"][0]["buttons"][0]["args"][0] is None  # play: all frames
    steps = layout["sliders"][0]["steps"]
    assert [s["args"][0] for s in steps] == [[str(k)] for k in range(6)]
    assert "Plotly.animate('excite-view', null)" not in text  # does not start by itself


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"frames": 1}, InvalidValueError, "frames must be between 2 and 1000"),
        ({"frames": 2.5}, InvalidValueError, "frames must be a whole number"),
        ({"floor_z": float("nan")}, InvalidValueError, "floor_z contains NaN"),
        ({"bodies": [Capsule("hand", 7, [0, 0, 0], [0, 0, 0.1], 0.05)]}, InvalidValueError,
         "body 'hand': frame 7 is not one of 0..6"),
        ({"boxes": [object()]}, InvalidValueError, "box 0 needs position, rpy and size"),
        ({"min_clearance": ClearanceMarker(0.1, [0, 0], [0, 0, 0])}, ShapeError,
         r"min_clearance a must have shape \(3,\)"),
    ],
)  # fmt: skip
def test_bad_arguments_are_one_line_errors(robot, trajectory, tmp_path, kwargs, error, match):
    path = tmp_path / "v.html"
    with pytest.raises(error, match=match) as info:
        write_view(path, robot, trajectory, **kwargs)
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_wrong_suffix_and_wrong_robot(robot, trajectory, tmp_path):
    with pytest.raises(InvalidValueError, match=r"use a \.html file name"):
        write_view(tmp_path / "v.png", robot, trajectory)
    with pytest.raises(ShapeError, match="the trajectory has 7 joints, robot 'ur5e' has 6"):
        write_view(tmp_path / "v.html", robot, _seven_joints())
    assert list(tmp_path.iterdir()) == []


def _seven_joints() -> FourierTrajectory:
    return FourierTrajectory(TrajectorySpec(), np.zeros(7), Amplitudes(np.zeros(3), np.zeros(3)))


def test_the_file_is_written_atomically(robot, trajectory, tmp_path, monkeypatch):
    path = tmp_path / "v.html"
    path.write_text("the old view")

    def broken(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Path, "write_text", broken)
    with pytest.raises(ExciteError, match="No space left on device"):
        write_view(path, robot, trajectory, frames=3)
    monkeypatch.undo()
    assert path.read_text() == "the old view"
    assert [p.name for p in tmp_path.iterdir()] == ["v.html"]  # no temporary file left


@pytest.mark.slow
def test_cli_design_and_plan_write_the_view(tmp_path, capsys):
    from excite.cli import main

    design = tmp_path / "design.html"
    q0 = "0.1,-0.4,0.3,0,0.2,0"
    assert main(["design", "--q0", q0, "--starts", "1", "--view", str(design)]) == 0
    assert f"wrote {design}" in capsys.readouterr().out
    planned = tmp_path / "plan.html"
    assert main(["plan", "--q0", q0, "--view", str(planned)]) == 0
    assert f"wrote {planned}" in capsys.readouterr().out
    for path in (design, planned):
        assert _page(path)[3]["frames"] == 60
    info = _page(design)[3]  # the built-in UR5e's capsules and the payload, over the floor z = 0
    assert info["bodies"] == [*load_robot("ur5e").collision.names, "payload"]
    assert info["floor_z"] == 0.0 and info["min_clearance"]["names"][0] in info["bodies"]
    assert main(["plan", "--q0", q0, "--view", str(tmp_path / "v.txt")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "use a .html file name" in err


# ---------------------------------------------------------------------- in a real browser

BROWSER = find_browser()
needs_browser = pytest.mark.skipif(
    BROWSER is None, reason="no Chromium on PATH (Debian: apt-get install chromium; .ci/run does)"
)


SCENE_BOTTOM = 0.7  # of the screenshot's height: below are the controls (and the window's edge)


def _arm_mask(png: Path) -> np.ndarray:
    """Pixels of saturated colour (the bodies' palette; floor, axes, text and background are
    grey or nearly so), outside the title, the legend's column and the controls' strip."""
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB")).astype(int)
    # colourful and bright: not the (anti-aliased) dark slate text of the axes
    saturated = (rgb.max(axis=2) - rgb.min(axis=2) > 45) & (rgb.max(axis=2) > 130)
    h, w = saturated.shape
    saturated[: int(0.1 * h)] = False  # the title
    saturated[:, : int(0.15 * w)] = False  # the legend (its colour swatches)
    saturated[int(SCENE_BOTTOM * h) :] = False  # the play button and the slider
    return saturated


def _offline(browser: str, folder: Path) -> str:
    """``browser`` in a network namespace of its own (no network at all) where ``unshare -n``
    works (root, or user namespaces); else ``browser`` itself (screenshot_view blocks name
    resolution and sets a dead proxy either way)."""
    import shutil
    import subprocess

    unshare = shutil.which("unshare")
    if unshare is None or subprocess.run([unshare, "-n", "true"], capture_output=True).returncode:
        return browser
    wrapper = folder / "offline-chromium"
    wrapper.write_text(f'#!/bin/sh\nexec {unshare} -n {browser} "$@"\n')
    wrapper.chmod(0o755)
    return str(wrapper)


@pytest.mark.slow
@needs_browser
def test_a_person_sees_the_arm_move(robot, trajectory, tmp_path):
    path = write_view(tmp_path / "v.html", robot, trajectory, bodies=BODIES, frames=20)
    browser = _offline(BROWSER, tmp_path)
    shots = [
        screenshot_view(path, tmp_path / f"frame{k}.png", frame=k, browser=browser) for k in (0, 10)
    ]
    masks = [_arm_mask(p) for p in shots]
    sizes = [int(m.sum()) for m in masks]
    assert min(sizes) > 1500, sizes  # the arm is drawn (measured: about 2600 pixels)
    changed = masks[0] ^ masks[1]
    assert changed.sum() > 0.3 * min(sizes), (changed.sum(), sizes)  # ... and has moved
    from PIL import Image

    a, b = (np.asarray(Image.open(p).convert("RGB")).astype(int) for p in shots)
    differs = (np.abs(a - b).max(axis=2) > 40)[: int(SCENE_BOTTOM * a.shape[0])]
    # what changed in the scene is where the arm is or was (its box, 10 px more): nothing
    # else moved, and that box is a small part of the picture
    rows, cols = np.nonzero(masks[0] | masks[1])
    box = np.zeros_like(differs)
    box[max(rows.min() - 10, 0) : rows.max() + 11, max(cols.min() - 10, 0) : cols.max() + 11] = True
    assert box.mean() < 0.25
    assert (differs & ~box).sum() < 0.02 * differs.sum(), (differs & ~box).sum()


@pytest.mark.slow
def test_screenshot_errors_are_one_line(robot, trajectory, tmp_path):
    with pytest.raises(ExciteError, match="no view file"):
        screenshot_view(tmp_path / "missing.html", tmp_path / "x.png", browser="chromium")
    page = write_view(tmp_path / "v.html", robot, trajectory, frames=2)
    with pytest.raises(ExciteError, match="/nonexistent/chromium could not take the screenshot"):
        screenshot_view(page, tmp_path / "x.png", browser="/nonexistent/chromium")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.html"]
