"""Compiled kernels: one machine code in every process.

With fastmath, a kernel compiled in a process can round differently from the same kernel loaded
from numba's cache (``excite._jit``), so the workers of a data-set run must meet exactly the
signatures the warm-up loaded. These tests fail when a code path hands a kernel an array of
another type (read-only, non-contiguous) and so compiles a second specialisation, and when
freezing a value object turns the caller's own array read-only (which caused exactly that).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from excite.rigid_body import InertialParameters
from excite.trajectory import Amplitudes, FourierTrajectory, Limits, TrajectorySpec

EXERCISE = textwrap.dedent(
    """
    import importlib, tempfile
    import numpy as np
    from numba.core.registry import CPUDispatcher
    from excite.collision.distance import warm as warm_distance
    from excite.excitation import warm as warm_design

    MODULES = ("excite.dynamics._kernels", "excite.excitation._kernels",
               "excite.trajectory._kernels", "excite.collision._kernels")

    def signatures():
        found = {}
        for name in MODULES:
            for attr, f in vars(importlib.import_module(name)).items():
                if isinstance(f, CPUDispatcher):
                    found[f.py_func.__qualname__] = sorted(map(str, f.signatures))
        return found

    warm_design()
    warm_distance()
    before = signatures()

    from excite.dataset import generate
    from excite.estimation import simulate_torques
    from excite.rigid_body import InertialParameters
    from excite.excitation import SolverSettings
    from excite.robot import load_robot
    from excite.collision import Environment, collision_model
    model = load_robot("ur5e")
    with generate(model, 2, tempfile.mkdtemp() + "/d.sqlite", rng=0,
                  solver=SolverSettings(starts=2), workers=1) as store:
        rows = store.arrays(status=None)
    from excite.excitation import design
    import pickle
    unpickled = pickle.loads(pickle.dumps(model))  # writable arrays, as in a pool worker
    for arm in (model, unpickled):
        result = design(arm, arm.q_min * 0.1, solver=SolverSettings(starts=1), rng=1)
        states = result.trajectory.samples()
        collision_model(arm, Environment()).distances(states[0])
        simulate_torques(arm, InertialParameters.box(1.0, (0.1, 0.1, 0.1)), *states)
    print(repr(signatures() == before))
    for name, sigs in signatures().items():
        if sigs != before.get(name):
            print(name, before.get(name), sigs)
    """
)


@pytest.mark.slow
def test_designs_meet_only_the_warmed_kernel_signatures():
    out = subprocess.run(
        [sys.executable, "-c", EXERCISE], capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.splitlines()[0] == "True", out.stdout


def test_value_objects_freeze_copies_not_the_callers_arrays():
    q0, a, b = np.zeros(6), np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.1, 0.0])
    com, inertia = np.zeros(3), np.eye(3) * 1e-3
    q_range = np.full(6, 3.0)
    trajectory = FourierTrajectory(TrajectorySpec(), q0, Amplitudes(a, b))
    InertialParameters(1.0, com, inertia)
    Limits(q_range=q_range)
    for arr in (q0, a, b, com, inertia, q_range):
        assert arr.flags.writeable
    assert not trajectory.q0.flags.writeable and not trajectory.amplitudes.A.flags.writeable
    q0[0] = 1.0  # the trajectory keeps its own copy
    assert trajectory.q0[0] == 0.0
