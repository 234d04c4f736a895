"""What every benchmark shares: what it records about the machine and the code it ran on
(CPU, load, package versions, git state, source hash), percentiles, and strict JSON output."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from excite._json import dumps


def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo where there is one)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def loadavg() -> list[float] | None:
    """1, 5 and 15 minute load averages, or None where the OS has none."""
    try:
        return [float(v) for v in os.getloadavg()]
    except OSError:
        return None


def machine(loadavg_start: list[float] | None) -> dict[str, object]:
    """The machine block of a benchmark's JSON: CPU, cores, platform, load at start and end."""
    return {
        "cpu": cpu_model(),
        "n_cpus": os.cpu_count(),
        "platform": platform.platform(),
        "loadavg_start": loadavg_start,
        "loadavg_end": loadavg(),
    }


def git_state() -> dict[str, object]:
    """The commit the benchmark ran on, and whether tracked files had local changes."""
    root = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return {"commit": rev or None, "tracked_changes": bool(dirty)}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "tracked_changes": None}


def source_hash() -> str:
    """SHA-256 (16 hex) of the excite package's .py files: compared at the start and end of a
    run to catch sources edited while it ran."""
    import excite

    h = hashlib.sha256()
    pkg = Path(excite.__file__).resolve().parent
    for f in sorted(pkg.rglob("*.py")):
        h.update(str(f.relative_to(pkg)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def versions(*distributions: str) -> dict[str, str | None]:
    """Python's, excite's and the named distributions' versions (None: not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in ("excite", *distributions):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def pct(values: Any, q: float) -> float:
    """q-th percentile of the finite values (nan if there are none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if v.size else float("nan")


def write_json(path: Path, result: dict[str, Any], indent: int = 2) -> None:
    """Write a benchmark's results as strict JSON (inf and nan as null)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(result, indent=indent) + "\n")
