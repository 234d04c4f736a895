"""Make the README's figures (docs/demo_trajectory.png, docs/demo_estimate.png) from a warm
`excite demo` run, and docs/view.png, the 3-D view of the README's `excite design` example as
headless Chromium shows it (`apt-get install chromium`): python docs/make_figures.py"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from excite.demo import run_demo
from excite.excitation import design
from excite.learning import Planner
from excite.robot import load_robot
from excite.robot.model import with_payload_body
from excite.view import clearance_marker, find_browser, screenshot_view, view_trajectory

DOCS = Path(__file__).resolve().parent
Q0 = [0.1, -0.4, 0.3, 0.0, 0.2, 0.0]
FRAMES = 60


def demo_figures() -> None:
    planner = Planner.load()  # loads and warms every kernel: the plan shown is a warm one
    run_demo(Q0, planner=planner)  # a first run, so that the figures show the online latency
    with tempfile.TemporaryDirectory() as tmp:
        result = run_demo(Q0, planner=planner, out_dir=tmp)
        for name in ("trajectory", "estimate"):
            shutil.copyfile(Path(tmp) / f"{name}.png", DOCS / f"demo_{name}.png")
    print(f"planned in {result.latency_s * 1e6:.0f} us; wrote docs/demo_*.png")


def view_figure() -> None:
    """docs/view.png: the view at the time of the least clearance, cropped to the page."""
    from PIL import Image

    if find_browser() is None:
        print("no Chromium found: docs/view.png not made (apt-get install chromium)")
        return
    robot = load_robot("ur5e")
    result = design(robot, Q0, rng=0)
    robot = with_payload_body(robot)  # the bodies design keeps apart: the payload sphere too
    marker = clearance_marker(robot, result.trajectory)
    t = 0.0 if marker is None or marker.t is None else marker.t
    frame = round(t / result.trajectory.spec.duration * FRAMES) % FRAMES
    with tempfile.TemporaryDirectory() as tmp:
        page = view_trajectory(
            Path(tmp) / "view.html", robot, result.trajectory, frames=FRAMES,
            title=f"excite design --q0 {','.join(f'{v:g}' for v in Q0)} --view view.html",
        )  # fmt: skip
        size = page.stat().st_size
        shot = screenshot_view(page, Path(tmp) / "view.png", frame=frame, size=(1000, 750))
        image = Image.open(shot).convert("RGB")
        used = np.nonzero((np.asarray(image) < 250).any(axis=(1, 2)))[0]
        image.crop((0, 0, image.width, int(used.max()) + 12)).save(DOCS / "view.png")
    print(f"wrote docs/view.png (frame {frame}, the view file was {size / 1e6:.1f} MB)")


if __name__ == "__main__":
    demo_figures()
    view_figure()
