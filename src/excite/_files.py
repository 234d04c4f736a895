"""Atomic file output: write to a temporary file beside the target, then rename over it."""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from excite.exceptions import ExciteError


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder (created if needed); on success it replaces
    ``path`` in one rename, on any error it is removed and ``path`` is left as it was."""
    out = Path(path)
    blocker = file_in_the_way(out)
    if blocker is not None:
        raise ExciteError(f"cannot write {out}: {blocker} is a file, not a folder")
    if out.is_dir():
        raise ExciteError(f"cannot write {out}: it is a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
        os.close(fd)
    except OSError as err:
        raise ExciteError(f"cannot write {out}: {err.strerror or err}") from err
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, _mode_for(out))  # mkstemp makes 0600; keep what a plain open gives
        os.replace(tmp_path, out)
    except OSError as err:
        tmp_path.unlink(missing_ok=True)
        raise ExciteError(f"cannot write {out}: {err.strerror or err}") from err
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


@functools.cache
def _umask() -> int:
    umask = os.umask(0o022)  # reading it means setting it: once, and restored at once
    os.umask(umask)
    return umask


def _mode_for(out: Path) -> int:
    """The permissions of the file being replaced, or 0666 less the umask for a new one."""
    try:
        return out.stat().st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_umask()


# the suffixes of the formats excite (or a user next to it) reads and writes
KNOWN_SUFFIXES = frozenset(
    ".csv .txt .json .yaml .yml .html .htm .png .jpg .jpeg .pdf .svg .npz .npy .parquet .excite "
    ".sqlite .sqlite3 .db .urdf .srdf .xml .script".split()
)


def refuse_other_format(path: str | Path, what: str, own: tuple[str, ...]) -> None:
    """ExciteError if ``path`` ends in the suffix of another known format than the ``what``'s
    ``own`` ones (e.g. an SQLite data set named .csv): the name would lie about the content."""
    suffix = Path(path).suffix.lower()
    if suffix in KNOWN_SUFFIXES and suffix not in own:
        raise ExciteError(
            f"{path}: a {what} is not a {suffix} file; give a name ending in {' or '.join(own)}"
        )


def require_file(path: str | Path, what: str, error: type[ExciteError] = ExciteError) -> Path:
    """``path`` as a Path if it is a file; else ``error`` saying that the ``what`` (e.g. 'log
    file') is a folder or is not found."""
    p = Path(path)
    if p.is_dir():
        raise error(f"{what} {p} is a folder, not a file")
    if not p.is_file():
        raise error(f"{what} not found: {p}")
    return p


def file_in_the_way(out: Path) -> Path | None:
    """The nearest existing folder-to-be of ``out`` that is a file, if any."""
    for parent in out.parents:
        if parent.exists():
            return parent if not parent.is_dir() else None
    return None


def refuse_inputs(out: str | Path, *inputs: str | Path | None) -> None:
    """ExciteError if the output path ``out`` is one of a command's input files (writing it
    would destroy the input)."""
    target = Path(out)
    for source in inputs:
        if source is None:
            continue
        same = (
            target.exists() and Path(source).exists() and os.path.samefile(target, source)
        ) or target.resolve() == Path(source).resolve()
        if same:
            raise ExciteError(f"the output {target} is also an input; write it somewhere else")
