"""SLSQP (Kraft, "A software package for sequential quadratic programming", DFVLR-FB 88-28,
1988) for Problem 1, driven directly.

SciPy's ``minimize(method="SLSQP")`` runs its compiled SLSQP iteration in a Python loop that
asks, at each step, either for f and the constraints (a trial point of the line search) or for
their gradients (an accepted point). :func:`slsqp` runs that same loop over the same compiled
iteration (SciPy >= 1.16; ``minimize`` itself on older SciPy), minus ``minimize``'s wrappers per
call, which cost about a quarter of Problem 1's time, and with the functions split as the
iteration asks: ``evaluate`` at every point, ``gradient`` only at the accepted ones, from the
forward pass ``evaluate`` kept (half of the points are trial points that are not accepted).
Given the same functions, the iterates are those of ``minimize``, to the bit (tested).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

try:  # SciPy >= 1.16: the C iteration that minimize(method="SLSQP") drives
    from scipy.optimize._slsqplib import slsqp as _iteration
except ImportError:  # older SciPy: minimize itself (same method, its own wrappers)
    _iteration = None

Array = NDArray[np.float64]
Evaluate = Callable[[Array], tuple[float, Array]]
Gradient = Callable[[Array], tuple[Array, Array]]
Callback = Callable[[Array], None]


@dataclass(frozen=True)
class SQPResult:
    """x: the last iterate (n,); f: its value; iterations: major iterations; status: SLSQP's
    exit mode (0: converged, 9: iteration limit; see ``scipy.optimize.minimize``)."""

    x: Array
    f: float
    iterations: int
    status: int


def slsqp(
    evaluate: Evaluate,
    gradient: Gradient,
    x0: Array,
    n_equalities: int,
    max_iterations: int,
    tolerance: float,
    callback: Callback | None = None,
) -> SQPResult:
    """Minimise f subject to c_i(x) = 0 (the first ``n_equalities`` rows) and c_i(x) >= 0 (the
    others) from x0 (n,). evaluate(x) -> (f, c (m,)); gradient(x) -> (df/dx (n,), dc/dx (m, n)),
    always called at the x evaluate last saw. callback(x) after each major iteration (it may
    raise to stop). tolerance: SLSQP's ``ftol``."""
    if _iteration is None:
        return _with_minimize(
            evaluate, gradient, x0, n_equalities, max_iterations, tolerance, callback
        )
    x = np.array(x0, dtype=float)  # SLSQP moves x in place
    n = x.size
    fx, d = evaluate(x)
    g, jacobian = gradient(x)
    m = d.size
    meq = n_equalities
    state: dict[str, float] = {
        "acc": tolerance, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0, "h3": 0.0,
        "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * tolerance, "exact": 0, "inconsistent": 0,
        "reset": 0, "iter": 0, "itermax": int(max_iterations), "line": 0, "m": m, "meq": meq,
        "mode": 0, "n": n,
    }  # fmt: skip
    # the work space minimize allocates: SLSQP, LSQ, LSEI, LDP and NNLS together
    size = n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n + 35 * n
    size += meq * meq + 28 + (2 * n * (n + 1) if m == meq else 0)
    work = np.zeros(max(size, 1))
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    multipliers = np.zeros(max(1, m + 2 * n + 2))
    lower = np.full(n, np.nan)  # no bounds
    upper = np.full(n, np.nan)
    c = np.zeros((max(1, m), n), order="F")
    c[:m] = jacobian
    values = np.zeros(max(1, m))
    values[:m] = d
    previous = 0
    while True:
        _iteration(state, fx, g, c, values, x, multipliers, lower, upper, work, indices)
        mode = int(state["mode"])
        if mode == 1:
            fx, values[:m] = evaluate(x)
        elif mode == -1:
            g, c[:m] = gradient(x)
        if callback is not None and state["iter"] > previous:
            callback(x.copy())
        if abs(mode) != 1:
            break
        previous = int(state["iter"])
    return SQPResult(x, float(fx), int(state["iter"]), mode)


def _with_minimize(
    evaluate: Evaluate,
    gradient: Gradient,
    x0: Array,
    n_equalities: int,
    max_iterations: int,
    tolerance: float,
    callback: Callback | None,
) -> SQPResult:
    """slsqp through ``scipy.optimize.minimize`` (SciPy < 1.16): the same iteration, which
    calls f and each constraint apart; evaluate runs once per point, gradient at the last."""
    last: dict[str, object] = {}

    def at(x: Array) -> tuple[float, Array]:
        key = x.tobytes()
        if last.get("key") != key:
            last["key"], last["value"], last["gradient"] = key, evaluate(x), None
        return last["value"]  # type: ignore[return-value]

    def slopes(x: Array) -> tuple[Array, Array]:
        at(x)
        if last["gradient"] is None:
            last["gradient"] = gradient(x)
        return last["gradient"]  # type: ignore[return-value]

    meq = n_equalities
    constraints = [
        {"type": "eq", "fun": lambda x: at(x)[1][:meq], "jac": lambda x: slopes(x)[1][:meq]},
        {"type": "ineq", "fun": lambda x: at(x)[1][meq:], "jac": lambda x: slopes(x)[1][meq:]},
    ]
    sol = minimize(
        lambda x: at(x)[0],
        np.array(x0, dtype=float),
        jac=lambda x: slopes(x)[0],
        method="SLSQP",
        constraints=constraints,
        callback=callback,
        options={"maxiter": max_iterations, "ftol": tolerance},
    )
    return SQPResult(sol.x, float(sol.fun), int(sol.nit), int(sol.status))
