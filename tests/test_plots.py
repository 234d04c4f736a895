"""The trajectory figure (``excite.plots.plot_trajectory``): one column per joint, the limits
drawn and labelled, and a torque row checked against pinocchio's inverse dynamics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from excite import plots
from excite.exceptions import ShapeError
from excite.rigid_body import InertialParameters
from excite.robot import load_robot
from excite.trajectory import Amplitudes, FourierTrajectory, TrajectorySpec
from excite.trajectory.constraints import Bounds, Limits

Q0 = np.array([0.1, -1.2, 1.1, -1.4, -1.5, 0.3])
BOUND_COLOR = "#b22222"


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur5e")


@pytest.fixture(scope="module")
def shared() -> FourierTrajectory:
    """Amplitudes shared by all joints: dq and ddq of every joint are the same curve."""
    a, b = np.array([0.3, -0.3, 0.1]), np.array([0.2, -0.1, -0.1])
    return FourierTrajectory(TrajectorySpec(), Q0, Amplitudes(a, b))


@pytest.fixture(scope="module")
def bounds() -> Bounds:
    return Bounds(
        q_range=np.full(6, np.pi / 4), dq_max=np.array([1.5, 1.5, 1.5, 2.0, 2.0, 2.0]),
        ddq_max=np.full(6, 4.0),
    )  # fmt: skip


def _draw(*args, **kwargs):
    """plot_trajectory's figure (inspected after it is written) and the file."""
    drawn = []
    save = plots._save

    def keep(fig, path, dpi):
        drawn.append(fig)
        return save(fig, path, dpi)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(plots, "_save", keep)
        path = plots.plot_trajectory(*args, **kwargs)
    (fig,) = drawn
    return fig, path


PAYLOAD = InertialParameters.box(3.0, [0.1, 0.08, 0.12], com=[0.02, -0.01, 0.07])


@pytest.fixture(scope="module")
def figure(robot, shared, bounds, tmp_path_factory):
    """The full figure: bounds, robot limits and torques with a 3 kg payload."""
    path = tmp_path_factory.mktemp("plots") / "t.png"
    return _draw(shared, bounds, path, robot=robot, payload=PAYLOAD)


def _grid(fig, rows: int = 4) -> np.ndarray:
    return np.array(fig.axes[: rows * 6]).reshape(rows, 6)


def _curves(ax) -> list:
    """The lines that are not horizontal limit lines (axhline: x data [0, 1] in axes units)."""
    return [line for line in ax.get_lines() if list(line.get_xdata()) != [0, 1]]


def _levels(ax, color: str, ls: str) -> list[float]:
    """y of the horizontal lines of one colour and line style."""
    from matplotlib.colors import to_hex

    return sorted(
        float(line.get_ydata()[0])
        for line in ax.get_lines()
        if list(line.get_xdata()) == [0, 1]
        and to_hex(line.get_color()) == to_hex(color)
        and line.get_linestyle() == ls
    )


def _rnea(robot, q, dq, ddq, payload=None) -> np.ndarray:
    """Joint torques (T, n) from pinocchio, the payload added to the last body."""
    pin = pytest.importorskip("pinocchio")
    from excite.testing import pinocchio_inertia, to_pinocchio

    model = to_pinocchio(robot)
    if payload is not None:
        model.inertias[robot.n_joints] = model.inertias[robot.n_joints] + pinocchio_inertia(
            payload.to_phi()
        )
    data = model.createData()
    return np.array([pin.rnea(model, data, *x) for x in zip(q, dq, ddq, strict=True)])


def test_the_torque_row_is_pinocchio_with_the_payload(robot, shared, figure):
    fig, path = figure
    assert path.read_bytes().startswith(b"\x89PNG")
    axes = _grid(fig)
    t = _curves(axes[3, 0])[0].get_xdata()
    q, dq, ddq = shared.at(t)
    loaded, alone = _rnea(robot, q, dq, ddq, PAYLOAD), _rnea(robot, q, dq, ddq)
    for i in range(6):
        arm, with_payload, _samples = _curves(axes[3, i])
        np.testing.assert_allclose(with_payload.get_ydata(), loaded[:, i], atol=1e-8)
        np.testing.assert_allclose(arm.get_ydata(), alone[:, i], atol=1e-8)
        # the robot's torque limits, and the peak ratio in the panel's title
        assert _levels(axes[3, i], "k", "-") == [-robot.tau_max[i], robot.tau_max[i]]
        peak = np.max(np.abs(loaded[:, i]))
        assert f"{peak / robot.tau_max[i]:.0%} of tau_max" in axes[3, i].get_title()
    assert "3 kg payload" in axes[3, 0].get_ylabel() and "tau [N m]" in axes[3, 0].get_ylabel()


@pytest.mark.slow
def test_the_rated_payload_is_the_default(robot, shared, bounds, tmp_path):
    axes = _grid(_draw(shared, bounds, tmp_path / "t.png", robot=robot)[0])
    assert "5 kg (rated)" in axes[3, 0].get_ylabel()
    t = _curves(axes[3, 1])[0].get_xdata()
    rated = InertialParameters.point_mass(5.0, [0.0, 0.0, 0.1])
    expected = _rnea(robot, *shared.at(t), rated)[:, 1]
    np.testing.assert_allclose(_curves(axes[3, 1])[1].get_ydata(), expected, atol=1e-8)


@pytest.mark.slow
def test_the_torque_row_carries_the_payload_the_limits_checked(robot, shared, bounds, tmp_path):
    """design/plan --max-payload 3 checked the torques with 3 kg at the limits' radius: the
    plot shows those, not the rated 5 kg (nor 'none rated' on a URDF arm without a rating)."""
    limits = Limits(max_payload=3.0, payload_radius=0.2)
    unrated = dataclasses.replace(robot, rated_payload=np.inf)
    for arm in (robot, unrated):
        axes = _grid(_draw(shared, bounds, tmp_path / "t.png", robot=arm, limits=limits)[0])
        assert "3 kg (declared)" in axes[3, 0].get_ylabel() and "0.2 m" in axes[3, 0].get_ylabel()
        t = _curves(axes[3, 1])[0].get_xdata()
        declared = InertialParameters.point_mass(3.0, [0.0, 0.0, 0.2])
        expected = _rnea(arm, *shared.at(t), declared)[:, 1]
        np.testing.assert_allclose(_curves(axes[3, 1])[1].get_ydata(), expected, atol=1e-8)
    axes = _grid(_draw(shared, bounds, tmp_path / "t.png", robot=unrated, limits=Limits())[0])
    assert "no payload (none rated or declared)" in axes[3, 0].get_ylabel()


def test_limits_are_drawn_and_labelled(shared, bounds, figure):
    fig, _ = figure
    axes = _grid(fig)
    for i in range(6):
        q_lines = _levels(axes[0, i], BOUND_COLOR, "--")
        np.testing.assert_allclose(q_lines, [Q0[i] - np.pi / 4, Q0[i] + np.pi / 4])  # (14)
        assert _levels(axes[1, i], BOUND_COLOR, "--") == [-bounds.dq_max[i], bounds.dq_max[i]]
        assert _levels(axes[2, i], BOUND_COLOR, "--") == [-4.0, 4.0]  # (16)
        # the robot's velocity limit (pi rad/s) is drawn; it lies outside the view of the bound
        assert _levels(axes[1, i], "k", "-") == [-np.pi, np.pi]
        assert axes[1, i].get_ylim()[1] < np.pi  # ... so it is not what the panel shows
    legend = " / ".join(text.get_text() for text in fig.legends[0].get_texts())
    for words in ("bound of Problem 1", "(14) q0 ± q_range", "(15) |dq| ≤ dq_max",
                  "(16) |ddq| ≤ ddq_max", "robot limit", "tau_max", "q0, the start",
                  "samples t_j", "arm alone"):  # fmt: skip
        assert words in legend, words
    assert [ax.get_ylabel().split("\n")[0] for ax in axes[:, 0]] == [
        "q [rad]", "dq [rad/s]", "ddq [rad/s²]", "tau [N m]",
    ]  # fmt: skip


def test_each_joint_has_its_own_panel_even_when_curves_coincide(robot, figure):
    axes = _grid(figure[0])
    assert [ax.get_title() for ax in axes[0]] == list(robot.joint_names)
    colors = {_curves(ax)[0].get_color() for ax in axes[1]}
    assert len(colors) == 6  # one colour per joint, the same in every row
    for i in range(6):
        dense, _ = _curves(axes[1, i])
        np.testing.assert_allclose(dense.get_ydata(), _curves(axes[1, 0])[0].get_ydata())
        assert dense.get_color() == _curves(axes[0, i])[0].get_color()


@pytest.mark.slow
def test_without_a_robot_and_bounds_only_the_motion(shared, tmp_path):
    fig, _ = _draw(shared, None, tmp_path / "t.png")
    assert len(fig.axes) == 3 * 6  # no torque row
    for ax in fig.axes:
        assert _levels(ax, BOUND_COLOR, "--") == [] and _levels(ax, "k", "-") == []
    legend = " / ".join(text.get_text() for text in fig.legends[0].get_texts())
    assert "bound" not in legend and "robot limit" not in legend


@pytest.mark.slow
def test_unknown_torque_limits_are_said(shared, tmp_path):
    axes = _grid(_draw(shared, None, tmp_path / "t.png", robot=load_robot("puma560"))[0])
    assert "no tau_max known" in axes[3, 0].get_title()
    assert "no payload" in axes[3, 0].get_ylabel()


def test_a_trajectory_for_another_arm_is_refused(robot, tmp_path):
    seven = FourierTrajectory(TrajectorySpec(), np.zeros(7), Amplitudes(np.zeros(3), np.zeros(3)))
    with pytest.raises(ShapeError, match="the trajectory has 7 joints, robot 'ur5e' has 6"):
        plots.plot_trajectory(seven, None, tmp_path / "t.png", robot=robot)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_the_figure_is_written_atomically(robot, shared, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    path = tmp_path / "t.png"
    path.write_bytes(b"the old figure")

    def broken(self, fname, **kwargs):
        with open(fname, "wb") as out:
            out.write(b"half a PNG")
        raise RuntimeError("the disk went away")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="the disk went away"):
        plots.plot_trajectory(shared, None, path, robot=robot)
    assert path.read_bytes() == b"the old figure"
    assert [p.name for p in tmp_path.iterdir()] == ["t.png"]  # no temporary file left
