"""The public API: every exported name resolves, and light commands start fast."""

from __future__ import annotations

import subprocess
import sys

import excite


def test_every_export_resolves():
    for name in excite.__all__:
        assert getattr(excite, name) is not None, name


def test_design_is_callable_and_a_module():
    import excite.design

    assert callable(excite.design)
    assert excite.design.DesignResult is not None


def test_import_is_lazy():
    """`import excite` must not pull numba, scipy or the learning stack (fast --version)."""
    code = "import sys, excite; print(sorted(m for m in ('numba', 'scipy', 'sklearn', 'cvxpy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
