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
