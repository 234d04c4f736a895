"""What every benchmark records about the machine and the code it ran on."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from pathlib import Path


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
