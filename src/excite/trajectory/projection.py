"""Bringing amplitudes back into the constraint set (Remark 2), batched and compiled.

Step 1 enforces the equalities (17)-(18) (and ddq(0) = 0 where asked), a linear map of each
joint's [A; B]: the paper subtracts (weighted) means, the Euclidean alternative is the
orthogonal projection. Step 2 scales all amplitudes by one factor so that the tightest of
(14)-(16) is active (down if violated, up if strictly inside: paper Sec. IV.C). Both steps run in
one compiled kernel for any batch of solver-layout vectors; everything here goes through it.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from excite._jit import kernel_array
from excite.exceptions import InvalidValueError
from excite.trajectory.constraints import Bounds, constraint_weights, equality_matrix
from excite.trajectory.fourier import Amplitudes, TrajectorySpec

Array = NDArray[np.float64]
EqualityMethod = Literal["paper", "euclidean"]


def equality_projector(
    spec: TrajectorySpec, method: EqualityMethod = "paper", zero_initial_acceleration: bool = False
) -> Array:
    """M (2K, 2K) such that ``[A, B] @ M`` satisfies (17)-(18) for one joint's amplitudes.

    ``paper``: A_k - sum(k A_k) / sum(k), B_k - mean(B) (Remark 2, step 1). ``euclidean``: the
    nearest point in the 2-norm. With ``zero_initial_acceleration`` the Euclidean projection
    onto all three equalities is used whatever the method.
    """
    if method not in ("paper", "euclidean"):
        raise InvalidValueError(f"unknown projection method {method!r}; use 'paper' or 'euclidean'")
    k = spec.n_harmonics
    if zero_initial_acceleration or method == "euclidean":
        e = equality_matrix(spec, zero_initial_acceleration)
        return kernel_array(np.eye(2 * k) - e.T @ np.linalg.solve(e @ e.T, e))
    kk = np.arange(1, k + 1, dtype=float)
    out = np.zeros((2 * k, 2 * k))
    out[:k, :k] = np.eye(k) - np.outer(kk, np.ones(k)) / kk.sum()
    out[k:, k:] = np.eye(k) - 1.0 / k
    return out


def group_rhs(bounds: Bounds | None, per_joint: bool) -> Array:
    """Right-hand sides of (14)-(16) per amplitude group, (groups, 3): per joint, or the
    tightest over the joints for shared amplitudes; no bounds: no scaling (inf)."""
    if bounds is None:
        return np.full((1, 3), np.inf)
    if per_joint:
        return kernel_array(bounds.stacked().T)
    return np.array([[bounds.q_range.min(), bounds.dq_max.min(), bounds.ddq_max.min()]])


def project_vectors(
    xs: Array,
    weights: Array,
    groups: int,
    projector: Array,
    rhs: Array,
    allow_up: bool = True,
) -> Array:
    """Remark 2 on solver-layout amplitude vectors xs (c, 2 g K) with g ``groups``: each group's
    [A; B] times ``projector`` (:func:`equality_projector`), then one uniform scale per vector
    to the boundary of (14)-(16) with per-harmonic ``weights`` (K, 3) (``constraint_weights(spec)
    .T``, C-ordered) and right-hand sides ``rhs`` (g or 1, 3). Returns (c, 2 g K)."""
    from excite.trajectory._kernels import remark2_batch

    rows = rhs if rhs.shape[0] == groups else np.broadcast_to(rhs, (groups, 3))
    return remark2_batch(  # type: ignore[no-any-return]
        kernel_array(xs, dtype=float),
        groups,
        projector,
        weights,
        kernel_array(rows, dtype=float),
        allow_up,
    )


def project(
    amplitudes: Amplitudes,
    spec: TrajectorySpec,
    bounds: Bounds | None,
    method: EqualityMethod = "paper",
    allow_up: bool = True,
    zero_initial_acceleration: bool | None = None,
) -> Amplitudes:
    """Remark 2: the equalities (17)-(18) (with ddq(0) = 0 when ``bounds`` asks for it), then
    uniform scaling to the boundary of (14)-(16) (only down unless ``allow_up``). Without
    ``bounds`` only the equalities, with ddq(0) = 0 if ``zero_initial_acceleration``."""
    zero_acc = (
        bool(zero_initial_acceleration)
        if zero_initial_acceleration is not None or bounds is None
        else bounds.zero_initial_acceleration
    )
    groups = amplitudes.A.shape[0] if amplitudes.per_joint else 1
    if amplitudes.per_joint and bounds is not None and bounds.q_range.size != groups:
        raise InvalidValueError(
            f"per-joint amplitudes have {groups} rows, the bounds have {bounds.q_range.size} joints"
        )
    out = project_vectors(
        amplitudes.vector[None, :],
        kernel_array(constraint_weights(spec).T),
        groups,
        equality_projector(spec, method, zero_acc),
        group_rhs(bounds, amplitudes.per_joint),
        allow_up,
    )[0]
    return Amplitudes.from_vector(out, spec.n_harmonics, groups if amplitudes.per_joint else None)
