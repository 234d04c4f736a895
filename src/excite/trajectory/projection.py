"""Bringing amplitudes back into the constraint set (Remark 2).

Step 1 enforces the equalities (17)-(18): the paper subtracts (weighted) means; the Euclidean
alternative is the minimum-norm correction. Step 2 scales all amplitudes by one factor so that
the tightest of (14)-(16) is active (down if violated, up if strictly inside: paper Sec. IV.C).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from excite.exceptions import InvalidValueError
from excite.trajectory.constraints import Bounds, conservative_bounds_used, equality_matrix
from excite.trajectory.fourier import Amplitudes, TrajectorySpec

Array = NDArray[np.float64]
EqualityMethod = Literal["paper", "euclidean"]


def project_equalities(
    amplitudes: Amplitudes,
    spec: TrajectorySpec,
    method: EqualityMethod = "paper",
    zero_initial_acceleration: bool = False,
) -> Amplitudes:
    """Amplitudes satisfying (17) sum B_k = 0 and (18) sum k A_k = 0 (per joint).

    ``paper``: A_k - sum(k A_k) / sum(k), B_k - mean(B) (Remark 2, step 1). ``euclidean``: the
    nearest point in the 2-norm. With ``zero_initial_acceleration`` the Euclidean projection
    onto all three equalities is used whatever the method.
    """
    if method not in ("paper", "euclidean"):
        raise InvalidValueError(f"unknown projection method {method!r}; use 'paper' or 'euclidean'")
    k = np.arange(1, spec.n_harmonics + 1, dtype=float)
    a, b = np.asarray(amplitudes.A), np.asarray(amplitudes.B)
    if zero_initial_acceleration or method == "euclidean":
        e = equality_matrix(spec, zero_initial_acceleration)
        x = np.concatenate([a, b], axis=-1)  # (..., 2K)
        x = x - (x @ e.T) @ np.linalg.solve(e @ e.T, e)
        return Amplitudes(x[..., : spec.n_harmonics], x[..., spec.n_harmonics :])
    a_new = a - (a @ k)[..., None] / k.sum()
    b_new = b - b.mean(axis=-1, keepdims=True)
    return Amplitudes(a_new, b_new)


def boundary_scale(amplitudes: Amplitudes, spec: TrajectorySpec, bounds: Bounds) -> float:
    """Largest factor s with s * amplitudes inside (14)-(16); inf for zero amplitudes."""
    used = conservative_bounds_used(amplitudes, spec, bounds.q_range.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(used > 0, bounds.stacked() / used, np.inf)
    return float(np.min(ratios))


def scale_to_boundary(
    amplitudes: Amplitudes, spec: TrajectorySpec, bounds: Bounds, allow_up: bool = True
) -> Amplitudes:
    """Scale uniformly so that the tightest of (14)-(16) holds with equality (Remark 2, step 2).

    ``allow_up=False`` only scales down. Zero amplitudes are returned unchanged.
    """
    s = boundary_scale(amplitudes, spec, bounds)
    if not np.isfinite(s) or (s >= 1.0 and not allow_up):
        return amplitudes
    return Amplitudes(amplitudes.A * s, amplitudes.B * s)


def project(
    amplitudes: Amplitudes,
    spec: TrajectorySpec,
    bounds: Bounds,
    method: EqualityMethod = "paper",
    zero_initial_acceleration: bool = False,
    allow_up: bool = True,
) -> Amplitudes:
    """Remark 2: equalities (17)-(18), then uniform scaling to the boundary of (14)-(16)."""
    eq = project_equalities(amplitudes, spec, method, zero_initial_acceleration)
    return scale_to_boundary(eq, spec, bounds, allow_up)
