"""Files excite writes: trajectories for a controller (``excite.trajectory.export``), the atomic
write underneath every output file (``excite._files.atomic_output``) and figures
(``excite.plots``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from excite._files import atomic_output
from excite.exceptions import ExciteError, InvalidValueError
from excite.trajectory import Amplitudes, FourierTrajectory, TrajectorySpec
from excite.trajectory import export as export_module
from excite.trajectory.export import write_trajectory

Q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
NAMES = tuple(f"joint{i}" for i in range(1, 7))
OLD = "an earlier trajectory\n"


@pytest.fixture(scope="module")
def trajectory() -> FourierTrajectory:
    """A feasible-looking trajectory (q(0) = q0, dq(0) = 0) with per-joint amplitudes."""
    rng = np.random.default_rng(0)
    a, b = rng.normal(0, 0.1, (6, 3)), rng.normal(0, 0.1, (6, 3))
    a -= (a @ [1.0, 2.0, 3.0])[:, None] / 6.0  # (18): sum_k k A_k = 0
    b -= b.mean(axis=1, keepdims=True)  # (17): sum_k B_k = 0
    return FourierTrajectory(TrajectorySpec(), Q0, Amplitudes(a, b))


def leftovers(folder: Path, keep: set[str]) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


@pytest.mark.parametrize("rate", [25.0, 100.0, 500.0])
def test_csv_parses_back_to_the_resampled_motion(trajectory, tmp_path, rate):
    out = write_trajectory(trajectory, tmp_path / "traj.csv", rate, NAMES)
    assert out == tmp_path / "traj.csv"
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["t", *(f"{v}{i}" for v in ("q", "dq", "ddq") for i in range(1, 7))]
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    t, q, dq, ddq = trajectory.resample(rate)
    assert table.shape == (round(4.0 * rate) + 1, 19)
    np.testing.assert_allclose(table, np.column_stack([t, q, dq, ddq]), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(table[0, 1:7], Q0, atol=1e-12)  # starts at rest in q0
    np.testing.assert_allclose(table[0, 7:13], 0.0, atol=1e-12)
    assert leftovers(tmp_path, {"traj.csv"}) == []


def test_json_parses_back_exactly(trajectory, tmp_path):
    out = write_trajectory(trajectory, tmp_path / "traj.JSON", 100.0, NAMES)  # suffix: any case
    data = json.loads(out.read_text())
    t, q, dq, ddq = trajectory.resample(100.0)
    assert data["rate_hz"] == 100.0 and data["joint_names"] == list(NAMES)
    for key, value in (("t", t), ("q", q), ("dq", dq), ("ddq", ddq)):
        np.testing.assert_array_equal(np.array(data[key]), value)  # floats round-trip in JSON
    np.testing.assert_array_equal(data["q0"], Q0)
    np.testing.assert_array_equal(data["A"], trajectory.amplitudes.A)
    np.testing.assert_array_equal(data["B"], trajectory.amplitudes.B)
    assert data["omega_f"] == trajectory.spec.omega_f


@pytest.mark.parametrize("name", ["traj.txt", "traj", "traj.csv.gz", "traj.jsonl"])
def test_other_suffixes_are_refused_before_anything_is_written(trajectory, tmp_path, name):
    with pytest.raises(InvalidValueError, match=r"must end in \.csv or \.json"):
        write_trajectory(trajectory, tmp_path / name, 100.0, NAMES)
    assert leftovers(tmp_path, set()) == []


def test_bad_joint_names_or_rate_are_refused(trajectory, tmp_path):
    with pytest.raises(InvalidValueError, match="5 joint names for a trajectory of 6 joints"):
        write_trajectory(trajectory, tmp_path / "t.csv", 100.0, NAMES[:5])
    with pytest.raises(InvalidValueError, match="rate must be positive"):
        write_trajectory(trajectory, tmp_path / "t.csv", 0.0, NAMES)
    assert leftovers(tmp_path, set()) == []


def test_a_round_trip_file_holds_the_motion_then_the_same_backwards(trajectory, tmp_path):
    path = write_trajectory(trajectory, tmp_path / "trip.json", 100.0, NAMES, round_trip=True)
    saved = json.loads(path.read_text())
    q = np.array(saved["q"])
    assert saved["round_trip"] is True and len(saved["t"]) == 2 * 400 + 1
    np.testing.assert_allclose(q[400:][::-1], q[:401], atol=1e-12)  # back the way it came
    np.testing.assert_allclose(np.array(saved["dq"])[800], 0.0, atol=1e-12)


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_an_existing_file_is_replaced_on_success(trajectory, tmp_path, suffix):
    path = tmp_path / f"traj{suffix}"
    path.write_text(OLD)
    write_trajectory(trajectory, path, 25.0, NAMES)
    assert path.read_text() != OLD and len(path.read_text().splitlines()) >= 1
    assert leftovers(tmp_path, {path.name}) == []


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_a_failed_resample_leaves_the_old_file(trajectory, tmp_path, monkeypatch, suffix):
    path = tmp_path / f"traj{suffix}"
    path.write_text(OLD)

    def broken(self, rate, round_trip=False):
        raise RuntimeError("resample failed")

    monkeypatch.setattr(FourierTrajectory, "resample", broken)
    with pytest.raises(RuntimeError, match="resample failed"):
        write_trajectory(trajectory, path, 100.0, NAMES)
    assert path.read_text() == OLD
    assert leftovers(tmp_path, {path.name}) == []


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_a_write_that_fails_halfway_leaves_the_old_file(trajectory, tmp_path, monkeypatch, suffix):
    """The failure comes after part of the new content reached the temporary file."""
    path = tmp_path / f"traj{suffix}"
    path.write_text(OLD)

    def half_written(target, *args, **kwargs):
        Path(target).write_text("t,q1\n0.0,")
        raise OSError(28, "No space left on device")

    def failing_dumps(*args, **kwargs):
        (tmp,) = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
        half_written(tmp)

    if suffix == ".csv":
        monkeypatch.setattr(np, "savetxt", half_written)
    else:
        monkeypatch.setattr(export_module, "dumps", failing_dumps)
    # an OSError inside the write is reported as ExciteError 'cannot write <path>: <reason>'
    with pytest.raises(ExciteError, match=f"cannot write .*{path.name}: No space left on device"):
        write_trajectory(trajectory, path, 100.0, NAMES)
    assert path.read_text() == OLD
    assert leftovers(tmp_path, {path.name}) == []


# ------------------------------------------------------------------------------ atomic_output


def test_atomic_output_keeps_the_usual_permissions(tmp_path):
    """A new file gets 0666 less the umask (not mkstemp's 0600); a replaced one keeps its mode."""
    umask = os.umask(0o022)
    os.umask(umask)
    new = tmp_path / "new.txt"
    with atomic_output(new) as tmp:
        tmp.write_text("x")
    assert new.stat().st_mode & 0o777 == 0o666 & ~umask
    os.chmod(new, 0o640)
    with atomic_output(new) as tmp:
        tmp.write_text("y")
    assert new.stat().st_mode & 0o777 == 0o640 and new.read_text() == "y"


def test_atomic_output_replaces_the_file_in_one_rename(tmp_path):
    target = tmp_path / "sub" / "dir" / "out.txt"  # missing folders are created
    with atomic_output(target) as tmp:
        assert tmp.parent == target.parent and tmp != target
        assert tmp.name.startswith(".out.txt.") and tmp.name.endswith(".tmp")
        assert tmp.exists() and not target.exists()
        tmp.write_text("new")
    assert target.read_text() == "new" and not tmp.exists()
    with atomic_output(target) as tmp:
        tmp.write_text("newer")
        assert target.read_text() == "new"  # the old content until the block ends
    assert target.read_text() == "newer"
    assert leftovers(target.parent, {"out.txt"}) == []


@pytest.mark.parametrize("error", [ValueError("bad value"), KeyboardInterrupt()])
def test_atomic_output_keeps_the_old_file_when_the_block_raises(tmp_path, error):
    target = tmp_path / "out.txt"
    target.write_text(OLD)
    with pytest.raises(type(error)):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise error
    assert target.read_text() == OLD
    assert leftovers(tmp_path, {"out.txt"}) == []
    # and with no file before, none after
    with pytest.raises(type(error)):
        with atomic_output(tmp_path / "new.txt"):
            raise error
    assert leftovers(tmp_path, {"out.txt"}) == []


def test_atomic_output_into_an_unwritable_place_is_an_excite_error(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(ExciteError, match=f"cannot write {blocker / 'out.txt'}"):
        with atomic_output(blocker / "out.txt"):
            pytest.fail("the block must not run")
    with pytest.raises(ExciteError, match="cannot write"):
        with atomic_output(blocker / "deeper" / "out.txt"):
            pytest.fail("the block must not run")
    assert leftovers(tmp_path, {"a-file"}) == [] and blocker.read_text() == "not a folder"


def test_atomic_output_onto_a_folder_is_an_excite_error(tmp_path):
    folder = tmp_path / "out.txt"
    folder.mkdir()
    with pytest.raises(ExciteError, match="cannot write"):
        with atomic_output(folder) as tmp:
            tmp.write_text("x")
    assert folder.is_dir() and leftovers(tmp_path, {"out.txt"}) == []


# ------------------------------------------------------------------------------ figures


def _figures(trajectory: FourierTrajectory, path: Path) -> dict[str, object]:
    from excite import plots

    t = trajectory.spec.times
    tau = np.ones((t.size, 6))
    phi = np.arange(1.0, 11.0)
    return {
        "plot_trajectory": lambda: plots.plot_trajectory(trajectory, None, path),
        "plot_estimate": lambda: plots.plot_estimate(t, tau, tau, phi, phi, path),
        "box_plot": lambda: plots.box_plot({"a": np.arange(5.0)}, path, "title", "y"),
    }


@pytest.mark.slow
@pytest.mark.parametrize("name", ["out.txt", "out.csv", "out", "out.json"])
@pytest.mark.parametrize("figure", ["plot_trajectory", "plot_estimate", "box_plot"])
def test_figures_refuse_a_non_image_suffix(trajectory, tmp_path, name, figure):
    import matplotlib.pyplot as plt

    path = tmp_path / name
    with pytest.raises(
        InvalidValueError, match=r"use a file name matplotlib writes, e\.g\. \.png, \.pdf or \.svg"
    ) as info:
        _figures(trajectory, path)[figure]()
    assert str(path) in str(info.value)
    assert info.value.__cause__ is None and info.value.__context__ is None  # not matplotlib's
    assert leftovers(tmp_path, set()) == []
    assert plt.get_fignums() == []  # the figure was closed


@pytest.mark.parametrize(
    "suffix, magic", [(".png", b"\x89PNG\r\n\x1a\n"), (".pdf", b"%PDF"), (".svg", b"<?xml")]
)
@pytest.mark.slow
def test_figures_write_the_format_of_the_suffix(trajectory, tmp_path, suffix, magic):
    path = tmp_path / f"out{suffix}"
    assert _figures(trajectory, path)["box_plot"]() == path
    assert path.read_bytes().startswith(magic)
    assert leftovers(tmp_path, {path.name}) == []


@pytest.mark.slow
def test_cli_plot_to_a_non_image_suffix_is_one_line(tmp_path, capsys):
    from excite.cli import main

    path = tmp_path / "d.txt"
    code = main(["design", "--q0", "0.1,-0.4,0.3,0,0.2,0", "--starts", "1", "--plot", str(path)])
    out, err = capsys.readouterr()
    assert code == 2
    assert "Traceback" not in out + err
    lines = err.strip().splitlines()
    assert (
        len(lines) == 1 and "use a file name matplotlib writes, e.g. .png, .pdf or .svg" in lines[0]
    ), err
    assert leftovers(tmp_path, set()) == []
