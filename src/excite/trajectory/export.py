"""Trajectories as files a robot stack reads, at a controller rate.

Formats, chosen by the file's suffix (any case):

- ``.csv``: header ``t,q1..qn,dq1..dqn,ddq1..ddqn`` (s, rad, rad/s, rad/s^2), one row per
  sample. When a robot or payload frame is given, the header is preceded by the comment line
  ``# excite trajectory: robot ROBOT, payload frame FRAME, rate RATE Hz, N joints (NAME1, ...)``
  (read it with ``numpy.loadtxt(path, delimiter=",", comments="#", skiprows=2)``; without
  either, the file starts with the header, as earlier versions wrote it).
- ``.json``: the same arrays (``t``, ``q``, ``dq``, ``ddq``) with ``rate_hz``, ``joint_names``,
  ``robot``, ``payload_frame``, ``q0``, the amplitudes ``A``, ``B`` and ``omega_f``.
- ``.yaml`` / ``.yml``: a ROS 2 ``trajectory_msgs/msg/JointTrajectory`` message (the comment
  line above, then ``header``, ``joint_names`` and ``points`` with positions, velocities,
  accelerations, an empty effort and ``time_from_start`` {sec, nanosec}), e.g. for
  ``ros2 topic pub --once /joint_trajectory_controller/joint_trajectory
  trajectory_msgs/msg/JointTrajectory "$(cat traj.yaml)"``.
- ``.script``: a URScript program for a 6-joint UR arm that moves to q0 with ``movej`` and
  streams the positions with ``servoj`` at the controller period (500 Hz e-Series, 125 Hz CB3).

Every number except the URScript's is written with the shortest digits that read back to the
same float, so :func:`read_trajectory` returns exactly ``trajectory.resample(rate_hz)``.
"""

from __future__ import annotations

import json
import re
import warnings
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite._files import atomic_output
from excite._json import dumps
from excite.exceptions import InvalidValueError
from excite.trajectory.fourier import FourierTrajectory, check_rate

Array = NDArray[np.float64]

FORMATS = (".csv", ".json", ".yaml", ".yml", ".script")
READ_FORMATS = (".csv", ".json", ".yaml", ".yml")
#: UR controller rates a URScript servoj stream can run at: e-Series 500 Hz, CB3 125 Hz
UR_RATES_HZ = (500.0, 125.0)

_SUFFIX_TEXT = (
    "a trajectory file must end in .csv or .json, or in .yaml/.yml (ROS 2 JointTrajectory) "
    "or .script (URScript)"
)
_COMMENT = re.compile(
    r"^# excite trajectory: robot (?P<robot>.*?), payload frame (?P<frame>.*), "
    r"rate (?P<rate>\S+) Hz, (?P<n>\d+) joints(?: \((?P<names>.*)\))?$"
)


def _plain(x: float) -> str:
    """A rate as text: ``500`` for whole numbers, else the shortest repr."""
    return str(int(x)) if float(x).is_integer() else repr(float(x))


def _shown(text: str) -> str:
    return text if text else "''"


def _unshown(text: str) -> str:
    return "" if text == "''" else text


def describe(robot: str, payload_frame: str, rate_hz: float, joint_names: tuple[str, ...]) -> str:
    """The one-line description every export starts with (without the leading ``# ``)."""
    return (
        f"excite trajectory: robot {_shown(robot)}, payload frame {_shown(payload_frame)}, "
        f"rate {_plain(rate_hz)} Hz, {len(joint_names)} joints ({', '.join(joint_names)})"
    )


def _parse_comment(line: str, path: Path) -> dict[str, Any]:
    match = _COMMENT.match(line.rstrip("\r\n"))
    if match is None:
        raise InvalidValueError(f"{path}: the first line is not an excite trajectory comment")
    n = int(match["n"])
    names = tuple(match["names"].split(", ")) if match["names"] else ()
    return {
        "robot": _unshown(match["robot"]),
        "payload_frame": _unshown(match["frame"]),
        "joint_names": names if len(names) == n else (),
        "rate_hz": float(match["rate"]),
        "n_joints": n,
    }


def _ros_times(n: int, rate_hz: float) -> list[tuple[int, int]]:
    """(sec, nanosec) of t_i = i / rate_hz, i = 0..n-1, rounded to the nearest nanosecond
    from the exact ratio (exact whenever t_i is a whole number of nanoseconds)."""
    rate = Fraction(rate_hz)
    p, q = rate.numerator, rate.denominator  # rate = p / q, so t_i = i q / p
    out = []
    for i in range(n):
        total = (2 * i * q * 10**9 + p) // (2 * p)
        out.append(divmod(total, 10**9))
    return out


def _yaml_float(x: float) -> str:
    """repr of a float, with a '.0' in a bare exponent form (1e-05 -> 1.0e-05) so that YAML 1.1
    readers (PyYAML) take it as a float too."""
    text = repr(float(x))
    if "e" in text and "." not in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


def _yaml_list(values: Array) -> str:
    return "[" + ", ".join(_yaml_float(v) for v in values.tolist()) + "]"


def _yaml_name(name: str) -> str:
    return "'" + name.replace("'", "''") + "'"


def _yaml_text(
    description: str, joint_names: tuple[str, ...], rate_hz: float, q: Array, dq: Array, ddq: Array
) -> str:
    lines = [
        f"# {description}",
        "# trajectory_msgs/msg/JointTrajectory: positions rad, velocities rad/s, "
        "accelerations rad/s^2",
        "header: {stamp: {sec: 0, nanosec: 0}, frame_id: ''}",
        f"joint_names: [{', '.join(_yaml_name(n) for n in joint_names)}]",
        "points:",
    ]
    for i, (sec, nsec) in enumerate(_ros_times(len(q), rate_hz)):
        lines += [
            f"- positions: {_yaml_list(q[i])}",
            f"  velocities: {_yaml_list(dq[i])}",
            f"  accelerations: {_yaml_list(ddq[i])}",
            "  effort: []",
            f"  time_from_start: {{sec: {sec}, nanosec: {nsec}}}",
        ]
    return "\n".join(lines) + "\n"


def _ur_float(x: float) -> str:
    """Fixed-point shortest digits (URScript has no exponent notation)."""
    return np.format_float_positional(float(x) + 0.0, unique=True, trim="0")


def _ur_list(values: Array) -> str:
    return "[" + ", ".join(_ur_float(v) for v in values.tolist()) + "]"


def _script_text(description: str, rate_hz: float, q: Array) -> str:
    dt = _ur_float(1.0 / rate_hz)
    lines = [
        f"# {description}",
        f"# moves to q0, then servoj every {dt} s; positions in rad, UR joint order",
        "def excite_trajectory():",
        f"  movej({_ur_list(q[0])}, a=0.5, v=0.5)",
    ]
    lines += [f"  servoj({_ur_list(row)}, t={dt}, lookahead_time=0.1, gain=300)" for row in q[1:]]
    lines += ["  stopj(2.0)", "end", "excite_trajectory()"]
    return "\n".join(lines) + "\n"


def _check_script(trajectory: FourierTrajectory, rate_hz: float) -> None:
    if trajectory.n_joints != 6:
        raise InvalidValueError(
            f"a URScript (.script) trajectory drives a 6-joint UR arm; this one has "
            f"{trajectory.n_joints} joints"
        )
    if float(rate_hz) not in UR_RATES_HZ:
        raise InvalidValueError(
            "a URScript (.script) trajectory streams servoj at the UR controller rate: use "
            f"rate 500 Hz (e-Series) or 125 Hz (CB3), got {rate_hz} Hz"
        )
    periods = trajectory.spec.duration * float(rate_hz)
    if abs(periods - round(periods)) > 1e-9:
        raise InvalidValueError(
            f"a URScript trajectory must end at rest: duration {trajectory.spec.duration:g} s x "
            f"{rate_hz} Hz is not a whole number of controller periods"
        )


def _check_label(value: str, name: str) -> str:
    if not isinstance(value, str) or any(c in value for c in "\r\n"):
        raise InvalidValueError(f"{name} must be a one-line string, got {value!r}")
    return value


def write_trajectory(
    trajectory: FourierTrajectory,
    path: str | Path,
    rate_hz: float,
    joint_names: tuple[str, ...],
    *,
    robot: str = "",
    payload_frame: str = "",
    round_trip: bool = False,
) -> Path:
    """Write the motion sampled at ``rate_hz`` (see ``FourierTrajectory.resample``) to ``path``;
    with ``round_trip``, followed by the same motion backwards (twice as long: friction then
    takes none of the payload's information, see ``FourierTrajectory.reversed``).

    The format follows the suffix: ``.csv``, ``.json``, ``.yaml``/``.yml`` (ROS 2
    JointTrajectory) or ``.script`` (URScript; 6 joints, rate 500 or 125 Hz); see the module
    docstring. ``joint_names``: the robot's joint names, in trajectory order. ``robot`` and
    ``payload_frame`` (e.g. ``RobotModel.name`` and ``RobotModel.payload_frame``) are recorded
    in the file. ``rate_hz``: positive, at most 10 kHz and at most 10^6 samples. Written
    atomically: on any error an existing file is left as it was.
    """
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise InvalidValueError(f"{_SUFFIX_TEXT}, got {str(out)!r}")
    joint_names = tuple(joint_names)
    if len(joint_names) != trajectory.n_joints:
        raise InvalidValueError(
            f"{len(joint_names)} joint names for a trajectory of {trajectory.n_joints} joints"
        )
    for joint in joint_names:
        _check_label(joint, "a joint name")
    _check_label(robot, "robot")
    _check_label(payload_frame, "payload_frame")
    check_rate(rate_hz, trajectory.spec)
    if suffix == ".script":
        _check_script(trajectory, rate_hz)
        if robot and not re.match(r"ur\d", robot.lower()):
            warnings.warn(
                f"a URScript (.script) trajectory runs on a UR controller, and robot {robot!r} "
                "is not named as a UR arm: check that its joints are the UR's, in order",
                stacklevel=2,
            )
    t, q, dq, ddq = trajectory.resample(rate_hz, round_trip)
    description = describe(robot, payload_frame, rate_hz, joint_names)
    with atomic_output(out) as tmp:
        if suffix == ".json":
            tmp.write_text(
                dumps(
                    {
                        "rate_hz": rate_hz,
                        "robot": robot,
                        "payload_frame": payload_frame,
                        "joint_names": list(joint_names),
                        "t": t.tolist(),
                        "q": q.tolist(),
                        "dq": dq.tolist(),
                        "ddq": ddq.tolist(),
                        "q0": trajectory.q0.tolist(),
                        "A": trajectory.amplitudes.A.tolist(),
                        "B": trajectory.amplitudes.B.tolist(),
                        "omega_f": trajectory.spec.omega_f,
                        "round_trip": round_trip,
                    }
                )
            )
        elif suffix in (".yaml", ".yml"):
            tmp.write_text(_yaml_text(description, joint_names, rate_hz, q, dq, ddq))
        elif suffix == ".script":
            tmp.write_text(_script_text(description, rate_hz, q))
        else:
            n = trajectory.n_joints
            header = ",".join(["t", *(f"{v}{i + 1}" for v in ("q", "dq", "ddq") for i in range(n))])
            if robot or payload_frame:
                header = f"# {description}\n{header}"
            np.savetxt(  # '%s' of a float64: its shortest round-trip digits
                tmp,
                np.column_stack([t, q, dq, ddq]),
                delimiter=",",
                header=header,
                comments="",
                fmt="%s",
            )
    return out


# ------------------------------------------------------------------------------ reading


def _bad(path: Path, why: str) -> InvalidValueError:
    return InvalidValueError(f"{path} is not an excite trajectory file: {why}")


def _info(robot: str, frame: str, names: tuple[str, ...], rate: float) -> dict[str, Any]:
    return {"robot": robot, "payload_frame": frame, "joint_names": names, "rate_hz": rate}


def _rate_from_times(t: Array) -> float:
    if t.size < 2:
        return float("nan")
    return float(f"{(t.size - 1) / (t[-1] - t[0]):.9g}")


def _read_csv(path: Path, text: str) -> tuple[Array, Array, Array, Array, dict[str, Any]]:
    lines = text.splitlines()
    meta: dict[str, Any] | None = None
    skip = 0
    if lines and lines[0].startswith("#"):
        meta = _parse_comment(lines[0], path)
        skip = 1
    if len(lines) <= skip:
        raise _bad(path, "no header")
    header = lines[skip].split(",")
    n, rest = divmod(len(header) - 1, 3)
    want = ["t", *(f"{v}{i + 1}" for v in ("q", "dq", "ddq") for i in range(n))]
    if rest or n == 0 or header != want:
        raise _bad(path, "the header is not t,q1..qn,dq1..dqn,ddq1..ddqn")
    try:
        table = np.loadtxt(path, delimiter=",", comments="#", skiprows=skip + 1, ndmin=2)
    except ValueError as err:
        raise _bad(path, str(err)) from None
    if table.shape[1] != 1 + 3 * n:
        raise _bad(path, f"rows have {table.shape[1]} values, the header {1 + 3 * n}")
    t, q, dq, ddq = (
        table[:, 0],
        table[:, 1 : 1 + n],
        table[:, 1 + n : 1 + 2 * n],
        table[:, 1 + 2 * n :],
    )
    if meta is None:
        info = _info("", "", (), _rate_from_times(t))
    else:
        if meta["n_joints"] != n:
            raise _bad(path, f"the comment says {meta['n_joints']} joints, the header {n}")
        info = _info(meta["robot"], meta["payload_frame"], meta["joint_names"], meta["rate_hz"])
    return t, q, dq, ddq, info


def _read_json(path: Path, text: str) -> tuple[Array, Array, Array, Array, dict[str, Any]]:
    try:
        data = json.loads(text)
        arrays = [np.asarray(data[k], dtype=float) for k in ("t", "q", "dq", "ddq")]
        names = tuple(str(n) for n in data["joint_names"])
        rate = float(data["rate_hz"])
    except (ValueError, KeyError, TypeError) as err:
        raise _bad(path, f"{type(err).__name__}: {err}") from None
    t, q, dq, ddq = arrays
    if t.ndim != 1 or any(a.shape != (t.size, len(names)) for a in (q, dq, ddq)):
        raise _bad(path, "t, q, dq, ddq do not have matching shapes")
    info = _info(str(data.get("robot", "")), str(data.get("payload_frame", "")), names, rate)
    return t, q, dq, ddq, info


_NAME = re.compile(r"'((?:[^']|'')*)'")
_TIME = re.compile(r"^  time_from_start: \{sec: (\d+), nanosec: (\d+)\}$")


def _yaml_values(line: str, key: str, path: Path, number: int) -> list[float]:
    prefix = f"{key}: ["
    if not line.startswith(prefix) or not line.endswith("]"):
        raise _bad(path, f"line {number}: expected {key.strip(' -')}: [...]")
    body = line[len(prefix) : -1]
    try:
        return [float(v) for v in body.split(", ")] if body else []
    except ValueError:
        raise _bad(path, f"line {number}: not a list of numbers") from None


def _read_yaml(path: Path, text: str) -> tuple[Array, Array, Array, Array, dict[str, Any]]:
    lines = text.splitlines()
    if not lines:
        raise _bad(path, "empty file")
    meta = _parse_comment(lines[0], path)
    body = [(i + 1, line) for i, line in enumerate(lines) if line and not line.startswith("#")]
    if len(body) < 3 or not body[1][1].startswith("joint_names: [") or body[2][1] != "points:":
        raise _bad(path, "expected header, joint_names and points")
    names = tuple(m.replace("''", "'") for m in _NAME.findall(body[1][1][len("joint_names: ") :]))
    points = body[3:]
    if len(points) % 5:
        raise _bad(path, "each point must have positions, velocities, accelerations, effort, time")
    columns: list[list[list[float]]] = [[], [], []]
    times = []
    keys = ("- positions", "  velocities", "  accelerations")
    for start in range(0, len(points), 5):
        chunk = points[start : start + 5]
        for d, key in enumerate(keys):
            columns[d].append(_yaml_values(chunk[d][1], key, path, chunk[d][0]))
        if chunk[3][1] != "  effort: []":
            raise _bad(path, f"line {chunk[3][0]}: expected effort: []")
        match = _TIME.match(chunk[4][1])
        if match is None:
            raise _bad(path, f"line {chunk[4][0]}: expected time_from_start: {{sec, nanosec}}")
        times.append(int(match[1]) * 10**9 + int(match[2]))
    n = len(names)
    try:
        q, dq, ddq = (np.array(c, dtype=float).reshape(len(times), n) for c in columns)
    except ValueError:
        raise _bad(path, f"points do not all have {n} values") from None
    t = np.array(times, dtype=float) / 1e9
    info = _info(meta["robot"], meta["payload_frame"], names, meta["rate_hz"])
    return t, q, dq, ddq, info


def read_trajectory(path: str | Path) -> tuple[Array, Array, Array, Array, dict[str, Any]]:
    """Read a .csv, .json or .yaml/.yml file written by :func:`write_trajectory`.

    Returns ``(t, q, dq, ddq, info)``: t (T,) s, q, dq, ddq (T, n) rad, rad/s, rad/s^2, and
    ``info`` with ``robot``, ``payload_frame`` ('' when not recorded), ``joint_names`` (a
    tuple; empty when not recorded) and ``rate_hz`` (for a CSV without the comment line,
    inferred from t to 9 significant digits). A YAML file's t is its time_from_start (whole
    nanoseconds).
    """
    src = Path(path)
    suffix = src.suffix.lower()
    if suffix not in READ_FORMATS:
        raise InvalidValueError(
            f"read_trajectory reads .csv, .json, .yaml or .yml files, got {str(src)!r}"
        )
    try:
        text = src.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise InvalidValueError(f"cannot read {src}: {err}") from None
    if suffix == ".csv":
        return _read_csv(src, text)
    if suffix == ".json":
        return _read_json(src, text)
    return _read_yaml(src, text)
