"""Portable, pickle-free model files: a NumPy .npz archive of plain arrays plus JSON metadata.

Loading uses ``np.load(allow_pickle=False)``, so a model file can never execute code. The
metadata names the model kind and hyperparameters, the robot (name and content hash), the
TrajectorySpec and Limits the training designs were solved with, the data set it was trained
on, the input joints, and the package version; :func:`load_model_file` refuses other formats,
newer versions and damaged files with a clear error.
"""

from __future__ import annotations

import json
import tokenize
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from excite._files import atomic_output, refuse_other_format, require_file
from excite._json import dumps
from excite.exceptions import ModelFileError

Array = NDArray[np.float64]
FORMAT = "excite-model"
FORMAT_VERSION = 2
SUFFIXES = (".excite",)  # a model file's name ends in it, or in no suffix known
MAX_BYTES = 256 * 2**20  # uncompressed content a model file may have (the shipped one: ~1 MB)


@dataclass(frozen=True)
class ModelFile:
    """Contents of a model file: ``meta`` (JSON-able dict) and ``arrays`` (name -> ndarray)."""

    meta: dict[str, Any]
    arrays: dict[str, Array]


def save_model_file(path: str | Path, meta: dict[str, Any], arrays: dict[str, Array]) -> Path:
    """Write ``meta`` (JSON-able) and ``arrays`` to a model file at ``path``."""
    out = Path(path)
    refuse_other_format(out, "model file", SUFFIXES)
    full = {"format": FORMAT, "format_version": FORMAT_VERSION, **meta}
    with atomic_output(out) as tmp, tmp.open("wb") as fh:  # a handle: numpy adds no '.npz'
        np.savez_compressed(
            fh,
            __meta__=np.array(dumps(full)),
            **{f"a_{k}": np.asarray(v) for k, v in arrays.items()},  # type: ignore[arg-type]
        )
    return out


def _check_archive(p: Path) -> None:
    """Refuse, before anything is decompressed, a file that is not a zip of .npy members or
    that would inflate past MAX_BYTES (a decompression bomb or an absurd declared size)."""
    if not zipfile.is_zipfile(p):
        raise ModelFileError(f"{p} is not a readable excite model file (not a NumPy .npz archive)")
    with zipfile.ZipFile(p) as archive:
        members = archive.infolist()
    total = sum(m.file_size for m in members)
    if total > MAX_BYTES or any(not m.filename.endswith(".npy") for m in members):
        raise ModelFileError(
            f"{p} is not a readable excite model file ({len(members)} members, {total / 2**20:.0f} MB "
            f"uncompressed; at most {MAX_BYTES // 2**20} MB of .npy arrays)"
        )


def load_model_file(path: str | Path) -> ModelFile:
    """Read a model file written by :func:`save_model_file`; ModelFileError if it is not one,
    is damaged, or has another format version."""
    p = require_file(path, "model file", ModelFileError)
    try:
        _check_archive(p)
        with np.load(p, allow_pickle=False) as data:
            meta = json.loads(str(data["__meta__"]))
            arrays = {k[2:]: np.array(data[k]) for k in data.files if k.startswith("a_")}
    except (  # every way a damaged archive shows up
        zipfile.BadZipFile,
        zlib.error,
        NotImplementedError,
        ValueError,
        KeyError,
        OSError,
        EOFError,
        json.JSONDecodeError,
        SyntaxError,  # a damaged .npy header: numpy parses it with ast.literal_eval
        tokenize.TokenError,
        TypeError,
    ) as err:
        raise ModelFileError(f"{p} is not a readable excite model file: {err}") from err
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelFileError(f"{p} is not an excite model file")
    version = meta.get("format_version")
    if not isinstance(version, int) or version != FORMAT_VERSION:
        hint = (
            "upgrade excite"
            if isinstance(version, int) and version > FORMAT_VERSION
            else ("train it again with this excite")
        )
        raise ModelFileError(
            f"{p} has model format version {version}; this excite reads version "
            f"{FORMAT_VERSION}: {hint}"
        )
    return ModelFile(meta, arrays)
