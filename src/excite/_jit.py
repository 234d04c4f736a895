"""Numba settings shared by every layer's compiled kernels, and their explicit warm-up.

With fastmath, code compiled in a process can differ in the last bits from the same kernels
loaded from numba's on-disk cache, and what a process ends up running can depend on the order in
which it first meets its kernels. So that every process (parent, pool and Dask workers) runs the
same machine code, the first compilation after installation happens in a child process, which
writes the cache, and every process then loads all of a layer's kernels in one fixed order (its
``warm()``) before it uses any of them. Importing a kernel module compiles nothing:
:func:`ensure_warm` runs on first use.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from typing import Any

import llvmlite.binding as llvm
import numpy as np
from numpy.typing import ArrayLike, NDArray

# nogil: the kernels touch no Python objects; releasing the GIL spares the other threads of a
# Dask worker (its event loop) from stalling the solve.
FAST = {"cache": True, "fastmath": True, "error_model": "numpy", "nogil": True}
EXACT = {"cache": True, "error_model": "numpy", "nogil": True}
_CHILD = "EXCITE_KERNEL_WARMUP"
# LLVM's loop vectoriser gives up on a loop that needs more than 8 run-time checks that its
# arrays do not overlap, one per pair of rows read and written: a kernel's sample loop over
# (6, N) twists reads and writes dozens of rows, so the RNEA's loops stayed scalar. Allowing up
# to 1024 checks (a few hundred instructions before a loop of 100-2000 samples) vectorises them:
# 1.3-1.5x on the torque kernels, the same results to the bit where the loops have no sums.
# Set before any kernel compiles, in every process (the warm-up child imports this module).
MEMORY_CHECKS = 1024
for _option in ("runtime-memory-check-threshold", "vectorize-memory-check-threshold"):
    llvm.set_option("excite", f"-{_option}={MEMORY_CHECKS}")
_warmed: set[str] = set()  # kernel modules this process has warmed (or is warming)


def kernel_array(value: ArrayLike, dtype: Any = None) -> NDArray[Any]:
    """A fresh, writable, C-ordered copy for a kernel argument: one array type whatever the
    input's flags (a frozen model array is read-only here, writable once unpickled in a worker;
    a transposed slice may or may not be contiguous), so no second specialisation compiles."""
    return np.array(value, dtype=dtype, order="C")


def _cache_is_cold(kernel: Any) -> bool:
    try:
        index = kernel._cache._cache_file._index_path
    except AttributeError:  # numba internals moved: no warm-up, nothing breaks
        return False
    return not os.path.exists(index)


def ensure_warm(module: str, probe: Any) -> None:
    """Once per process, before ``module``'s kernels are used: if ``probe`` (one of them) has no
    on-disk cache yet, compile the module's kernels in a child process, which writes the cache;
    then load them all here with the module's ``warm()``."""
    if module in _warmed:
        return
    _warmed.add(module)  # first, so that warm() itself does not come back here
    if os.environ.get(_CHILD) != "1" and _cache_is_cold(probe):
        subprocess.run(
            [sys.executable, "-c", f"import {module} as k; k.warm()"],
            env={**os.environ, _CHILD: "1"},
            check=False,
            capture_output=True,
        )
    importlib.import_module(module).warm()
