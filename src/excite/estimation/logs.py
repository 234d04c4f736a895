"""Recorded joint logs: a CSV with a header row ``t, q1..qn, [dq1..dqn, ddq1..ddqn,] tau1..taun``,
optionally after comment lines ``# key: value`` (excite writes the robot, its hash and the
payload frame there, so that a log can be checked against the robot it is estimated with).

Times in s (strictly increasing, evenly spaced), positions in rad, velocities in rad/s,
accelerations in rad/s^2, torques in N m; one row per controller sample. When dq and ddq are
absent they are obtained by band-limited, zero-phase differentiation of q
(:func:`excite.estimation.signals.differentiate`), which also removes measurement noise above
the motion's band.
"""

from __future__ import annotations

import csv
import itertools
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np
from numpy.typing import NDArray

from excite._files import atomic_output, refuse_other_format, require_file
from excite._validation import as_float_array
from excite.estimation.signals import differentiate
from excite.exceptions import InvalidValueError, LogError

Array = NDArray[np.float64]
MIN_SAMPLES = 20
# |q|, |dq|, |ddq| or |tau| beyond this is no measurement of a robot in rad, rad/s, rad/s^2 or
# N m (a logger's fill value, a glitch or other units), and its squares would swamp the fit
MAX_MAGNITUDE = 1e6
EVEN = 0.01  # |dt - mean dt| / mean dt up to which a log is evenly sampled as it is
# time stamps within this fraction of a step of an even grid are a controller's even samples
# stamped by another clock (or rounded): taken as the grid, with a warning
MAX_JITTER = 0.2
GAP = 1.9  # a step over this many times the median is a gap (samples dropped)
SUFFIXES = (".csv", ".txt")  # a written log's name ends in one, or in no suffix known
BLOCK_ROWS = 65536  # lines parsed at a time


@dataclass(frozen=True, eq=False)
class JointLog:
    """A recorded run: t (T,), q, dq, ddq, tau (T, n); ``differentiated`` if dq, ddq were derived."""

    path: Path
    t: Array
    q: Array
    dq: Array
    ddq: Array
    tau: Array
    differentiated: bool
    info: dict[str, str] = field(default_factory=dict)

    @property
    def n_joints(self) -> int:
        return int(self.q.shape[1])


def _columns(header: list[str], prefix: str) -> list[int]:
    found = {}
    for i, name in enumerate(header):
        name = name.strip().lower()
        if name.startswith(prefix) and name[len(prefix) :].isdigit():
            found[int(name[len(prefix) :])] = i
    return (
        [found[j] for j in sorted(found)]
        if found and sorted(found) == list(range(1, len(found) + 1))
        else []
    )


def read_log(path: str | Path, n_joints: int | None = None) -> JointLog:
    """Read and check a joint log; ``n_joints`` (if given) must match its columns.

    The file is parsed in blocks of rows straight into the arrays of t, q, tau (and dq, ddq),
    so memory stays near the size of those numbers (8 bytes each), whatever the file's length;
    differentiation works one joint at a time.
    """
    if n_joints is not None and (
        isinstance(n_joints, bool) or not isinstance(n_joints, int | np.integer) or n_joints < 1
    ):
        raise InvalidValueError(f"n_joints must be a positive integer, got {n_joints!r}")
    p = require_file(path, "log file", LogError)
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            info, header, header_line = _preamble(p, fh)
            columns = _header_columns(p, header, n_joints)
            arrays = _numbers(p, fh, header, header_line, _line_count(p), columns)
    except UnicodeDecodeError as err:
        raise LogError(f"{p} is not a text CSV file (byte {err.start} is not UTF-8)") from err
    return _joint_log(p, arrays, info)


def _preamble(p: Path, fh: TextIO) -> tuple[dict[str, str], list[str], int]:
    """The ``# key: value`` lines, the header's column names and the header's line number."""
    info: dict[str, str] = {}
    number = 0
    for line in fh:
        number += 1
        if line.startswith("#"):
            key, _, value = line[1:].partition(":")
            if value.strip():
                info[key.strip()] = value.strip()
        elif line.strip():
            return info, [h.strip().lower() for h in next(csv.reader([line]))], number
    raise LogError(f"{p} has no header row (t, q1..qn, [dq.., ddq..,] tau1..taun)")


def _header_columns(p: Path, header: list[str], n_joints: int | None) -> dict[str, list[int]]:
    """Column indices of t, q, dq, ddq and tau, checked against each other and ``n_joints``
    (dq and ddq only when the log has them)."""
    if len(header) == 1 and any(sep in header[0] for sep in ";\t"):
        raise LogError(
            f"{p}: the columns are not comma-separated ({header[0][:40]!r}...): write ',' "
            "between values and '.' as the decimal point"
        )
    names = [name.strip().lower() for name in header]
    twice = sorted({name for name in names if names.count(name) > 1 and name})
    if twice:
        raise LogError(f"{p}: column(s) {', '.join(twice)} appear more than once in the header")
    if "t" not in header:
        raise LogError(
            f"{p}: missing time column 't' (header must be t, q1..qn, [dq.., ddq..,] tau1..taun)"
        )
    cols = {pre: _columns(header, pre) for pre in ("q", "dq", "ddq", "tau")}
    cols["t"] = [header.index("t")]
    qi, dqi, ddqi, taui = cols["q"], cols["dq"], cols["ddq"], cols["tau"]
    if not qi or not taui:
        raise LogError(f"{p}: needs columns q1..qn and tau1..taun, found {','.join(header)}")
    if len(qi) != len(taui):
        raise LogError(f"{p}: {len(qi)} position columns but {len(taui)} torque columns")
    n = len(qi)
    if n_joints is not None and n != n_joints:
        raise LogError(f"{p} has {n} joints, the robot has {n_joints}")
    if bool(dqi) != bool(ddqi) or (dqi and len(dqi) != n):
        raise LogError(f"{p}: give both dq1..dq{n} and ddq1..ddq{n}, or neither")
    return {name: index for name, index in cols.items() if index}


def _line_count(p: Path) -> int:
    """Number of line breaks in the file (an upper bound on its data rows), read in 1 MB blocks."""
    count = 0
    with p.open("rb") as raw:
        while block := raw.read(1 << 20):
            count += block.count(b"\n")
    return count + 1


def _numbers(
    p: Path,
    fh: TextIO,
    header: list[str],
    header_line: int,
    max_rows: int,
    columns: dict[str, list[int]],
) -> dict[str, Array]:
    """The data rows after the header as one array per quantity ((T, len(index)) for each
    entry of ``columns``), parsed ``BLOCK_ROWS`` lines at a time and checked to be finite and
    below MAX_MAGNITUDE (t excepted); columns not in ``columns`` are not parsed (they may hold
    anything, text too), but every row must have as many values as the header."""
    width = len(header)
    used = sorted({i for index in columns.values() for i in index})
    at = {name: [used.index(i) for i in index] for name, index in columns.items()}
    sized = np.array([i != columns["t"][0] for i in used])  # the columns MAX_MAGNITUDE bounds
    out = {name: np.empty((max_rows, len(index))) for name, index in columns.items()}
    rows, line_number = 0, header_line
    while block := list(itertools.islice(fh, BLOCK_ROWS)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # a block of blank lines has no data
            try:
                values = np.loadtxt(block, delimiter=",", ndmin=2, quotechar='"', usecols=used)
            except ValueError:
                message = _bad_row(p, block, header, set(used), line_number)
                raise LogError(
                    message or f"{p}: unreadable rows after line {line_number}"
                ) from None
        if sum(line.count(",") for line in block) != (width - 1) * len(values):
            message = _bad_row(p, block, header, set(used), line_number)  # or quoted commas
            if message:
                raise LogError(message)
        if values.size:
            bad = ~np.isfinite(values) | (sized & (np.abs(values) > MAX_MAGNITUDE))
            if bad.any():
                row, col = np.argwhere(bad)[0]
                name, value = header[used[col]], values[row, col]
                raise LogError(
                    f"{p}: NaN or inf in data row {rows + row + 1} (column {name})"
                    if not np.isfinite(value)
                    else f"{p}: {name} is {value:.3g} in data row {rows + row + 1}, beyond "
                    f"{MAX_MAGNITUDE:g}: no measurement in rad, rad/s, rad/s^2 or N m (a "
                    "logger's fill value or a glitch, or other units?)"
                )
            for name, index in at.items():
                out[name][rows : rows + len(values)] = values[:, index]
        rows += len(values)
        line_number += len(block)
    return {name: array[:rows] for name, array in out.items()}


def _bad_row(
    p: Path, block: list[str], header: list[str], used: set[int], first_line: int
) -> str | None:
    """The message for the first line of ``block`` that is not as many values as ``header``
    with a number in each ``used`` column, or None if there is none."""
    width = len(header)
    for k, line in enumerate(block, start=first_line + 1):
        if not line.strip() or line.startswith("#"):
            continue
        cells = next(csv.reader([line]))
        if len(cells) != width:
            hint = (
                " (decimal commas? the decimal point must be '.')"
                if len(cells) > width and "." not in line
                else ""
            )
            return f"{p}: line {k} has {len(cells)} values, the header has {width}{hint}"
        for i in sorted(used):
            try:
                float(cells[i])
            except ValueError:
                cell = cells[i].strip()
                what = f"non-numeric value {cell[:40]!r}" if cell else "an empty value"
                return f"{p}: line {k}: {what} in column {header[i]}"
    return None


def _joint_log(p: Path, arrays: dict[str, Array], info: dict[str, str]) -> JointLog:
    """Check the sampling and make the JointLog (differentiating q if needed)."""
    t = arrays["t"][:, 0]
    if len(t) == 0:
        raise LogError(f"{p} has no data rows after its header")
    if len(t) < MIN_SAMPLES:
        raise LogError(f"{p}: {len(t)} samples are too few (need at least {MIN_SAMPLES})")
    t = _even_times(p, t)
    dt = np.diff(t)
    q, tau = arrays["q"], arrays["tau"]
    if "dq" in arrays:
        return JointLog(p, t, q, arrays["dq"], arrays["ddq"], tau, False, info)
    step = float(dt.mean())
    del arrays  # then the raw positions are freed as soon as they are differentiated
    q, dq, ddq, how, trim = differentiate(q, step)
    if trim:  # the low-pass's edges: left out
        kept = slice(trim, len(t) - trim)
        t, q, dq, ddq, tau = t[kept], q[kept], dq[kept], ddq[kept], tau[kept]
        how += f" (the first and last {trim * step:.3g} s left out: the filter's edges)"
    return JointLog(p, t, q, dq, ddq, tau, True, {**info, "differentiated": how})


def _even_times(p: Path, t: Array) -> Array:
    """The time stamps t (T,), s, checked to be strictly increasing and evenly spaced: as they
    are when every step is within EVEN of the mean; the even grid fitted to them, with a
    warning, when they lie within MAX_JITTER of a step of it; otherwise LogError saying where
    the log has a gap (dropped samples) or that it is unevenly sampled."""
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        positive = dt[dt > 0]
        digits = positive.size and abs(t[k]) > 1e6 * float(np.median(positive))
        raise LogError(
            f"{p}: time is not strictly increasing: t {'repeats' if dt[k] == 0 else 'goes back'}"
            f" at row {k + 2} (t = {t[k + 1]:.15g})"
            + (
                "; written with too few digits for its size (a Unix time?): write more "
                "digits, or the time since the run's start"
                if digits
                else ""
            )
        )
    if np.max(np.abs(dt - dt.mean())) <= EVEN * dt.mean():
        return t
    index = np.arange(len(t), dtype=float)
    slope, offset = np.polyfit(index, t - t[0], 1)
    grid = t[0] + offset + slope * index
    jitter = float(np.max(np.abs(t - grid))) / slope
    if jitter <= MAX_JITTER:
        warnings.warn(
            f"{p}: the time stamps jitter by up to {jitter:.0%} of a step (dt from "
            f"{dt.min():.4g} to {dt.max():.4g} s): taken as evenly spaced at {1 / slope:.6g} Hz "
            "(a controller's samples stamped by another clock, or rounded); resample the log "
            "if its samples are not evenly spaced",
            stacklevel=4,
        )
        return grid
    step = float(np.median(dt))
    gaps = np.flatnonzero(dt > GAP * step)
    if gaps.size:
        g = int(gaps[0])
        more = f" (and {gaps.size - 1} more)" if gaps.size > 1 else ""
        raise LogError(
            f"{p}: uneven sampling: a gap of {dt[g]:.4g} s after row {g + 1} (t = {t[g]:.6g}), "
            f"{dt[g] / step:.3g} times the step {step:.4g} s{more}: samples dropped? Split the "
            "log at its gaps and give the parts as separate logs"
        )
    raise LogError(
        f"{p}: uneven sampling (dt from {dt.min():.4g} to {dt.max():.4g} s, up to "
        f"{jitter:.0%} of a step off an even grid); resample it onto an even grid"
    )


def write_log(
    path: str | Path,
    t: Array,
    q: Array,
    tau: Array,
    dq: Array | None = None,
    ddq: Array | None = None,
    info: dict[str, str] | None = None,
) -> Path:
    """Write a log in the format :func:`read_log` reads (atomically), with ``info`` as
    ``# key: value`` lines before the header: t (T,), s; q, tau and optionally dq, ddq (T, n)
    (array-likes; finite)."""
    refuse_other_format(path, "log (CSV)", SUFFIXES)
    for key, value in (info or {}).items():
        if any(c in f"{key}{value}" for c in "\r\n") or ":" in str(key):
            raise InvalidValueError(
                f"info {key!r}: {value!r} must be one line, and its key without ':'"
            )
    if (dq is None) != (ddq is None):
        raise InvalidValueError("give both dq and ddq, or neither")
    t = as_float_array(t, "t", (None,))
    q = as_float_array(q, "q", (len(t), None))
    n = q.shape[1]
    tau = as_float_array(tau, "tau", (len(t), n))
    if dq is not None and ddq is not None:
        dq, ddq = as_float_array(dq, "dq", (len(t), n)), as_float_array(ddq, "ddq", (len(t), n))
    cols = [t[:, None], q] + ([dq, ddq] if dq is not None and ddq is not None else []) + [tau]
    header = ["t", *(f"q{i + 1}" for i in range(n))]
    if dq is not None and ddq is not None:
        header += [*(f"dq{i + 1}" for i in range(n)), *(f"ddq{i + 1}" for i in range(n))]
    header += [f"tau{i + 1}" for i in range(n)]
    out = Path(path)
    lines = [f"# {k}: {v}" for k, v in (info or {}).items()] + [",".join(header)]
    with atomic_output(out) as tmp:
        np.savetxt(
            tmp, np.column_stack(cols), delimiter=",", header="\n".join(lines), comments="",
            fmt="%.12g",
        )  # fmt: skip
    return out
