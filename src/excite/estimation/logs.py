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
            arrays = _numbers(p, fh, len(header), header_line, _line_count(p), columns)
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
        raise LogError(f"{p}: the columns are not comma-separated ({header[0][:40]!r}...)")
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
    width: int,
    header_line: int,
    max_rows: int,
    columns: dict[str, list[int]],
) -> dict[str, Array]:
    """The data rows after the header as one array per quantity ((T, len(index)) for each
    entry of ``columns``), parsed ``BLOCK_ROWS`` lines at a time and checked to be finite."""
    out = {name: np.empty((max_rows, len(index))) for name, index in columns.items()}
    rows, line_number = 0, header_line
    while block := list(itertools.islice(fh, BLOCK_ROWS)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # a block of blank lines has no data
            try:
                values = np.loadtxt(block, delimiter=",", ndmin=2, quotechar='"')
            except ValueError:
                raise LogError(_bad_row(p, block, width, line_number)) from None
        if values.size and values.shape[1] != width:
            raise LogError(_bad_row(p, block, width, line_number))
        bad = ~np.isfinite(values)
        if bad.any():
            raise LogError(f"{p}: NaN or inf in data row {rows + int(np.argmax(bad.any(1))) + 1}")
        for name, index in columns.items():
            out[name][rows : rows + len(values)] = values[:, index]
        rows += len(values)
        line_number += len(block)
    return {name: array[:rows] for name, array in out.items()}


def _bad_row(p: Path, block: list[str], width: int, first_line: int) -> str:
    """The message for the first line of ``block`` that is not ``width`` numbers."""
    for k, line in enumerate(block, start=first_line + 1):
        if not line.strip() or line.startswith("#"):
            continue
        cells = next(csv.reader([line]))
        if len(cells) != width:
            return f"{p}: line {k} has {len(cells)} values, the header has {width}"
        for cell in cells:
            try:
                float(cell)
            except ValueError:
                return f"{p}: line {k}: non-numeric value {cell.strip()[:40]!r}"
    return f"{p}: unreadable rows after line {first_line}"


def _joint_log(p: Path, arrays: dict[str, Array], info: dict[str, str]) -> JointLog:
    """Check the sampling and make the JointLog (differentiating q if needed)."""
    t = arrays["t"][:, 0]
    if len(t) < MIN_SAMPLES:
        raise LogError(f"{p}: {len(t)} samples are too few (need at least {MIN_SAMPLES})")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise LogError(f"{p}: time is not strictly increasing (row {int(np.argmax(dt <= 0)) + 2})")
    if np.max(np.abs(dt - dt.mean())) > 0.01 * dt.mean():
        raise LogError(
            f"{p}: uneven sampling (dt from {dt.min():.4g} to {dt.max():.4g} s); resample it"
        )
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
