"""Your own arm, end to end, on the example-robot-data URDFs: the Franka Panda (fingers locked,
payload frame panda_link8), the UR10 (payload frame tool0) and the Kinova arm; every command
from the CLI, the model files working with the URDF gone, and a payload simulated in the tip
frame by an independent engine (pinocchio, reading the URDF itself) recovered in that frame."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from excite.cli import main
from excite.dataset import DatasetStore
from excite.estimation import DEMO_PAYLOAD, estimate_from_logs, payload_error, write_log
from excite.robot import load_robot

erd = pytest.importorskip("example_robot_data")
ROBOTS = Path(erd.getModelPath("ur_description/urdf/ur10_robot.urdf"))
FINGERS = "panda_finger_joint1,panda_finger_joint2"
ARMS = {
    "panda": (
        "panda_description/urdf/panda.urdf",
        ["--lock-joints", FINGERS, "--tip-link", "panda_link8"],
    ),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", ["--tip-link", "tool0"]),
    "kinova": ("kinova_description/robots/kinova.urdf", []),
}


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert code == 0, f"excite {' '.join(argv)} -> {code}: {err}"
    return out


def one_line_error(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    assert main(list(argv)) == 2
    _, err = capsys.readouterr()
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err.strip()


@pytest.mark.slow
@pytest.mark.parametrize("arm", sorted(ARMS))
def test_every_command_on_a_urdf_arm(arm, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    urdf_rel, options = ARMS[arm]
    shutil.copyfile(ROBOTS / urdf_rel, tmp_path / "arm.urdf")
    robot = ["--robot", "arm.urdf", *options]
    flags = dict(zip(options[::2], options[1::2], strict=True))
    locked = flags.get("--lock-joints", "").split(",") if "--lock-joints" in flags else ()
    model = load_robot("arm.urdf", tip_link=flags.get("--tip-link"), lock_joints=locked)
    run(
        capsys,
        "dataset",
        *robot,
        "-n",
        "40",
        "--starts",
        "4",
        "--workers",
        "2",
        "--out",
        "d.sqlite",
    )
    with DatasetStore.open("d.sqlite") as store:
        assert store.status_counts() == {"ok": 40}  # every instance solved
        q0 = store.arrays()["q0"][0]
        box = store.settings.box
    assert np.all(box[:, 0] >= model.q_min - 1e-12)  # the joint limits less the range ...
    assert np.all(box[:, 1] <= model.q_max + 1e-12)
    assert np.all(box[:, 1] - box[:, 0] <= 2 * np.pi + 1e-12)  # ... at most one turn of them
    for kind in ("poly", "gp", "knn"):
        run(capsys, "train", "d.sqlite", "--model", kind, "--out", f"{kind}.excite")
    (tmp_path / "arm.urdf").unlink()  # the data set and model files carry the robot
    q0_text = ",".join(f"{v:.6f}" for v in q0)
    for kind in ("poly", "gp", "knn"):
        plan = json.loads(
            run(capsys, "plan", "--model", f"{kind}.excite", "--q0", q0_text, "--json")
        )
        assert np.isfinite(plan["f"]) and plan["robot"] == model.name
    out = run(capsys, "evaluate", "--model", "knn.excite", "--data", "d.sqlite")
    assert "feasible: 40/40" in out
    run(capsys, "simulate", "--model", "knn.excite", "--q0", q0_text, "--out", "run.csv")
    shutil.copyfile(ROBOTS / urdf_rel, tmp_path / "arm.urdf")
    estimate = json.loads(run(capsys, "estimate", "--log", "run.csv", *robot, "--json"))
    assert abs(estimate["payload"]["mass"] - DEMO_PAYLOAD.mass) < 0.05 * DEMO_PAYLOAD.mass
    # without a robot, with another robot, or with a log of the wrong width: a clear refusal
    assert "--robot" in one_line_error(capsys, "estimate", "--log", "run.csv")
    wrong = one_line_error(capsys, "estimate", "--log", "run.csv", "--robot", "ur5e")
    assert "recorded with robot" in wrong or "the robot has 6" in wrong, wrong
    wrong = one_line_error(
        capsys, "plan", "--model", "knn.excite", "--q0", q0_text, "--robot", "ur5e"
    )
    assert "was made for robot" in wrong, wrong


def _pinocchio_arm(urdf: Path, tip: str, locked: list[str]):
    """The URDF read by pinocchio itself (locked joints at 0) and the tip frame's joint and
    placement in that joint's frame."""
    pin = pytest.importorskip("pinocchio")
    full = pin.buildModelFromUrdf(str(urdf))
    ids = [full.getJointId(name) for name in locked]
    model = pin.buildReducedModel(full, ids, pin.neutral(full)) if ids else full
    frame = model.frames[model.getFrameId(tip)]
    return pin, model, frame.parentJoint, frame.placement


@pytest.mark.parametrize(
    ("urdf_rel", "tip", "locked"),
    [
        ("ur_description/urdf/ur10_robot.urdf", "tool0", []),
        ("panda_description/urdf/panda.urdf", "panda_link8", FINGERS.split(",")),
    ],
    ids=["ur10-tool0", "panda-link8"],
)
def test_payload_in_the_tip_frame_matches_an_independent_engine(urdf_rel, tip, locked, tmp_path):
    """pinocchio simulates the arm with the payload attached in the tip frame; excite, loading
    the same URDF with that tip, recovers the payload in the tip frame."""
    urdf = ROBOTS / urdf_rel
    ours = load_robot(urdf, tip_link=tip, lock_joints=locked)
    pin, pm, joint, placement = _pinocchio_arm(urdf, tip, locked)
    assert pm.nq == ours.n_joints
    payload = DEMO_PAYLOAD
    loaded = pm.copy()
    inertia = pin.Inertia(payload.mass, payload.com, payload.inertia_com)
    loaded.inertias[joint] = loaded.inertias[joint] + placement.act(inertia)
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(ours.q_min, -2.0), np.minimum(ours.q_max, 2.0)
    t = np.arange(600) / 100.0
    base = rng.uniform(lo + 0.4, hi - 0.4)
    w = 2 * np.pi * rng.uniform(0.2, 0.6, ours.n_joints)
    phase = rng.uniform(0, 6, ours.n_joints)
    q = base + 0.35 * np.sin(np.outer(t, w) + phase)
    dq = 0.35 * w * np.cos(np.outer(t, w) + phase)
    ddq = -0.35 * w**2 * np.sin(np.outer(t, w) + phase)
    data, data_loaded = pm.createData(), loaded.createData()
    tau = np.array([pin.rnea(loaded, data_loaded, *s) for s in zip(q, dq, ddq, strict=True)])
    empty = np.array([pin.rnea(pm, data, *s) for s in zip(q, dq, ddq, strict=True)])
    write_log(tmp_path / "run.csv", t, q, tau, dq, ddq)
    write_log(tmp_path / "empty.csv", t, q, empty, dq, ddq)
    # with the baseline log (the link model cancels) and with excite's own link model
    for baseline in (tmp_path / "empty.csv", None):
        result = estimate_from_logs(ours, tmp_path / "run.csv", baseline, "lmi")
        err = payload_error(result.estimate.phi, payload.to_phi())
        assert err.mass_pct < 1e-3 and err.com_mm < 1e-3 and err.inertia_com_pct < 0.1, err
