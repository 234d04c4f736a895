"""Payload estimators: least squares and physically consistent semidefinite programs.

Given the stacked load regressor Y_L (M, 10) and torques tau_L (M,), all estimators minimise
||W^(1/2) (Y_L phi - tau_L)||^2: 'ols' and 'wls' without constraints; 'sdp' (the paper) with
m >= 0 and the inertia about the frame origin PSD; 'lmi' with the pseudo-inertia PSD (physical
consistency, Wensing, Kim and Slotine, RA-L 2017), optionally with the payload inside an
ellipsoid (their bounding-ellipsoid LMI) or its COM inside a box. The SDPs are solved with
Clarabel on the 10 x 10 triangular factor of the least-squares problem, so their size does
not grow with the number of samples.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._validation import as_float_array, fraction_below_one
from excite.estimation.uncertainty import PayloadUncertainty, gaussian_samples, spread_from_samples
from excite.exceptions import EstimationError, InvalidValueError, ShapeError
from excite.rigid_body.inertia import InertialParameters, consistency_violations, pseudo_inertia
from excite.rigid_body.spatial import inertia_from_vector

Array = NDArray[np.float64]
Method = Literal["ols", "wls", "sdp", "lmi"]
METHODS: tuple[str, ...] = ("ols", "wls", "sdp", "lmi")
MIN_SEMI_AXIS = 1e-6  # m: a bounding ellipsoid thinner than this leaves the SDP ill-posed
MAX_MAGNITUDE = 1e9  # |Y_L| and |tau_L| beyond this are no arm's torques (N m, SI units)
# Clarabel's default 1e-8 gaps leave ~1e-4 relative error in phi on an objective scaled to 1
SOLVER_TOLERANCES = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-10}
SOLVED = {"Solved": "ok", "AlmostSolved": "optimal_inaccurate"}  # Clarabel's status: ours
SOLVER_STATUS = {"PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible"}
PHI_NAMES = ("Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz", "m*px", "m*py", "m*pz", "m")


@dataclass(frozen=True, eq=False)
class LeastSquares:
    """||W^(1/2) (Y phi - tau)||^2 over M rows, reduced to ||r phi - z||^2 + rss.

    r: (p, p) upper triangular, z: (p,), rss: the least residual sum of squares; the reduction
    (a QR factorisation taken block by block, TSQR) never holds more than one block of rows.
    """

    r: Array
    z: Array
    rss: float
    rows: int

    @classmethod
    def from_blocks(cls, blocks: Iterable[tuple[Array, Array]]) -> LeastSquares:
        """Reduce whitened row blocks (a (m_i, p), b (m_i,)) to the p x p problem."""
        acc: Array | None = None
        rows = 0
        for a, b in blocks:
            block = _r_factor(np.column_stack([a, b]))
            acc = block if acc is None else _householder_r(np.vstack([acc, block]))
            rows += len(b)
        if acc is None:
            raise ShapeError("no rows to estimate from")
        p = acc.shape[1] - 1
        full = np.zeros((p + 1, p + 1))
        full[: len(acc)] = acc[: p + 1]
        return cls(full[:p, :p], full[:p, p], float(full[p, p] ** 2), rows)

    def objective(self, phi: Array) -> float:
        """The weighted residual sum of squares at phi."""
        return float(np.sum((self.r @ phi - self.z) ** 2) + self.rss)


def _r_factor(m: Array) -> Array:
    """R of m = Q R, (min(rows, cols), cols), by Cholesky QR run twice (CholeskyQR2: as
    accurate as Householder QR up to cond ~1e7 and far faster on tall blocks); Householder QR
    when m is too ill-conditioned for it."""
    try:
        r1 = np.linalg.cholesky(m.T @ m).T
        q1 = m @ np.linalg.inv(r1)
        return np.linalg.cholesky(q1.T @ q1).T @ r1
    except np.linalg.LinAlgError:
        return _householder_r(m)


def _householder_r(m: Array) -> Array:
    return np.asarray(np.linalg.qr(m, mode="r"), dtype=float)


@dataclass(frozen=True, eq=False)
class PayloadEstimate:
    """Estimated payload.

    phi: (10,) in the paper's order (eq. 2), payload (last joint) frame. payload: the
    InertialParameters (None when the estimate has m <= 0). covariance: (10, 10), from the
    weighted information matrix scaled by ``chi2``, or from a bootstrap when a constraint is
    active (None when rank < 10). uncertainty: standard deviations and 95 % intervals of mass,
    COM and inertia about the COM. rank / cond: of the (weighted) regressor. identifiable:
    (10, rank) basis of the identifiable combinations when rank < 10. status: 'ok', or the
    solver's status. consistent: phi passes the physical checks. chi2: weighted residual sum of
    squares per degree of freedom (about 1 when the weights are the true 1/sigma^2).
    extra: further parameters estimated with phi (friction), (k,).
    """

    phi: Array
    payload: InertialParameters | None
    method: str
    rank: int
    cond: float
    status: str
    solve_time: float
    residual_rms: float
    covariance: Array | None = field(default=None, repr=False)
    identifiable: Array | None = field(default=None, repr=False)
    consistent: bool = False
    uncertainty: PayloadUncertainty | None = field(default=None, repr=False)
    chi2: float = float("nan")
    extra: Array = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def identified(self) -> dict[str, bool]:
        """Whether the data determine the mass, the COM and the inertia about the COM: each
        needs its entries of phi (m; m c and m; all ten) inside the span of the identifiable
        combinations (all of them when the rank is full)."""
        if self.identifiable is None:
            return dict.fromkeys(("mass", "com", "inertia_com"), True)
        inside = np.sum(self.identifiable**2, axis=1) > 1.0 - 1e-6  # |projection of e_j| = 1
        return {
            "mass": bool(inside[9]),
            "com": bool(inside[6:].all()),
            "inertia_com": bool(inside.all()),
        }

    def in_tool_frame(self, rotation: ArrayLike, translation: ArrayLike) -> InertialParameters:
        """The payload in a tool frame whose pose in the payload frame is (rotation, translation)."""
        if self.payload is None:
            raise EstimationError("the estimate has no positive mass; no COM to express")
        rot = np.asarray(rotation, dtype=float)
        trans = np.asarray(translation, dtype=float)
        return self.payload.transformed(rot.T, -rot.T @ trans)


def _weights_from_residuals(y: Array, tau: Array, n_joints: int) -> Array:
    """Per-row weights 1/sigma_j^2 with sigma_j the OLS residual std of joint j (two-step WLS)."""
    phi, *_ = np.linalg.lstsq(y, tau, rcond=None)
    res = (tau - y @ phi).reshape(-1, n_joints)
    var = np.maximum(res.var(axis=0), 1e-12 * max(float(np.mean(tau**2)), 1e-300))
    return np.tile(1.0 / var, len(res))


def check_rows(
    y: ArrayLike, tau: ArrayLike, columns: int = 10, n_joints: int | None = None
) -> tuple[Array, Array]:
    """Y (M, columns) and tau raveled to (M,), as float arrays checked for shape, NaN and
    absurd values.

    tau: (M,), or (N, n) per sample and joint (raveled row-major, like Y's rows). With
    ``n_joints`` a 2-D tau must be (M / n_joints, n_joints). Without it, n is tau's second
    axis; a transposed (n, N) tau then passes the shape check whenever n * N = M, so a 2-D tau
    with fewer rows than columns (fewer samples than joints) is refused as transposed: pass
    ``n_joints`` to give such a one. A square tau (N = n) cannot be told apart and is read as
    (N, n).
    """
    ymat = as_float_array(y, "Y_L")
    if ymat.ndim != 2 or ymat.shape[1] != columns:
        raise ShapeError(f"Y_L must have shape (M, {columns}), got {ymat.shape}")
    rows = ymat.shape[0]
    if n_joints is not None:
        n_joints = check_n_joints(n_joints, rows)
    arr = as_float_array(tau, "tau_L")
    if arr.ndim == 1 and arr.shape != (rows,):
        raise ShapeError(f"tau_L must have {rows} entries (rows of Y_L), got {arr.size}")
    if arr.ndim == 2:
        n = arr.shape[1] if n_joints is None else n_joints
        if n == 0 or rows % n or arr.shape != (rows // n, n):
            want = f"({rows} / n, n)" if n_joints is None else str((rows // n, n))
            raise ShapeError(
                f"tau_L must have shape (N, n_joints) = {want} for the {rows} rows of Y_L, "
                f"got {arr.shape}"
            )
        if n_joints is None and arr.shape[0] < arr.shape[1]:
            raise ShapeError(
                f"tau_L has shape {arr.shape}: fewer samples than joints, it looks like "
                "(n_joints, N); give (N, n_joints) (tau.T), or pass n_joints"
            )
    if arr.ndim not in (1, 2):
        raise ShapeError(f"tau_L must have shape (M,) or (N, n_joints), got {arr.shape}")
    rhs = arr.ravel()
    for name, a in (("Y_L", ymat), ("tau_L", rhs)):
        if a.size and np.abs(a).max() > MAX_MAGNITUDE:
            raise InvalidValueError(
                f"{name} holds values up to {np.abs(a).max():.3g}: not torques of an arm "
                "(check the units and the log)"
            )
    return ymat, rhs


def check_n_joints(n_joints: object, rows: int) -> int:
    """n_joints as a positive int that divides the rows of Y_L (N samples x n joints)."""
    if isinstance(n_joints, bool) or not isinstance(n_joints, int | np.integer) or n_joints < 1:
        raise InvalidValueError(f"n_joints must be a positive integer, got {n_joints!r}")
    if rows % n_joints:
        raise InvalidValueError(
            f"n_joints must divide the {rows} rows of Y_L (N samples x n joints), got {n_joints}"
        )
    return int(n_joints)


def check_rank_tol(rank_tol: object) -> float:
    """rank_tol as a float in [0, 1): singular values below rank_tol * the largest don't count."""
    return fraction_below_one(rank_tol, "rank_tol", " (relative to the largest singular value)")


def _pair(value: Any, name: str, form: str) -> tuple[Any, Any]:
    """``value`` as the pair it must be; ShapeError naming ``name`` otherwise."""
    try:
        first, second = value
    except (TypeError, ValueError):
        raise ShapeError(f"{name} must be a pair {form}, got {value!r}") from None
    return first, second


def check_ellipsoid(ellipsoid: object) -> tuple[Array, Array]:
    """(center (3,), semi-axes (3,)) m as float arrays, the semi-axes >= MIN_SEMI_AXIS."""
    center, axes = _pair(ellipsoid, "ellipsoid", "(center (3,), semi-axes (3,)) in m")
    c = as_float_array(center, "ellipsoid center", (3,))
    a = as_float_array(axes, "ellipsoid semi-axes", (3,))
    if np.any(a < MIN_SEMI_AXIS):
        raise InvalidValueError(
            f"ellipsoid semi-axes must be positive, at least {MIN_SEMI_AXIS:g} m, got {a.tolist()}"
        )
    return c, a


def check_com_box(com_box: object) -> tuple[Array, Array]:
    """(low (3,), high (3,)) m as float arrays, low < high on every axis."""
    low, high = _pair(com_box, "com_box", "(low (3,), high (3,)) in m")
    lo = as_float_array(low, "com_box low", (3,))
    hi = as_float_array(high, "com_box high", (3,))
    if np.any(lo >= hi):
        raise InvalidValueError(
            f"com_box low must be below high on every axis (m), got low {lo.tolist()}, "
            f"high {hi.tolist()}"
        )
    return lo, hi


def estimate_payload(
    y: ArrayLike,
    tau: ArrayLike,
    method: Method = "lmi",
    weights: ArrayLike | None = None,
    n_joints: int | None = None,
    ellipsoid: tuple[ArrayLike, ArrayLike] | None = None,
    com_box: tuple[ArrayLike, ArrayLike] | None = None,
    rank_tol: float = 1e-8,
) -> PayloadEstimate:
    """Estimate phi_L from Y_L (M, 10) and tau_L (M,) (eq. 6-7).

    weights: (M,) row weights (1/variance); for 'wls' without weights they come from the OLS
    residuals per joint (needs ``n_joints``); unweighted, the intervals come from the
    heteroscedasticity-consistent covariance (:func:`with_robust_covariance`). ellipsoid:
    (center (3,), semi-axes (3,)) m, the payload's mass must lie inside ('lmi' only).
    com_box: (low (3,), high (3,)) m for the COM. For noise-aware estimation from a log (the
    noise model fitted from the residuals) see :func:`excite.estimation.noise.estimate_noise_aware`.
    tau may also be (N, n_joints) (see :func:`check_rows`); n_joints then defaults to its
    columns. rank_tol: in [0, 1), relative to the largest singular value.
    """
    check_method(method, ellipsoid, com_box)
    check_rank_tol(rank_tol)
    ymat, rhs = check_rows(y, tau, n_joints=n_joints)
    if n_joints is None and np.ndim(tau) == 2:
        n_joints = int(np.shape(tau)[1])
    if method == "wls" and weights is None:
        if n_joints is None:
            raise InvalidValueError(
                "wls without weights needs n_joints to estimate per-joint noise"
            )
        weights = _weights_from_residuals(ymat, rhs, n_joints)
    w = np.ones(len(rhs)) if weights is None else as_float_array(weights, "weights", (len(rhs),))
    if np.any(w <= 0):
        raise InvalidValueError("weights must be positive")
    sw = np.sqrt(w)
    system = LeastSquares.from_blocks([(ymat * sw[:, None], rhs * sw)])
    est = solve(system, method, ellipsoid, com_box, rank_tol)
    res = rhs - ymat @ est.phi
    if weights is None:  # no noise model: intervals that do not assume one
        est = with_robust_covariance(est, system, [(ymat, res)])
    return replace(est, residual_rms=float(np.sqrt(np.mean(res**2))))


def check_method(
    method: str, ellipsoid: object | None = None, com_box: object | None = None
) -> None:
    """InvalidValueError for an unknown method or an option it does not take; ShapeError or
    InvalidValueError for a malformed ellipsoid or COM box."""
    if method not in METHODS:
        raise InvalidValueError(f"unknown method {method!r}; use one of {METHODS}")
    if ellipsoid is not None and method != "lmi":
        raise InvalidValueError("a bounding ellipsoid needs method='lmi'")
    if com_box is not None and method not in ("sdp", "lmi"):
        raise InvalidValueError("a COM box needs a constrained method ('sdp' or 'lmi')")
    if ellipsoid is not None:
        check_ellipsoid(ellipsoid)
    if com_box is not None:
        check_com_box(com_box)


def _rank(system: LeastSquares, rank_tol: float) -> tuple[int, float, Array | None]:
    """Rank and condition number of the weighted regressor, and the identifiable basis."""
    sv = np.linalg.svd(system.r, compute_uv=False)
    if sv.size == 0 or sv[0] == 0:
        raise EstimationError("Y_L is zero: the trajectory does not excite the payload at all")
    rank = int(np.sum(sv > rank_tol * sv[0]))
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if rank == len(sv):
        return rank, cond, None
    _, _, vt = np.linalg.svd(system.r[:, :10])
    weak = [PHI_NAMES[i] for i in np.argsort(-np.abs(vt[rank:]).sum(axis=0))[: 10 - rank]]
    warnings.warn(
        f"Y_L has rank {rank} < {len(sv)}: only {rank} combinations of the parameters are "
        f"identifiable; least determined: {', '.join(weak)}. The trajectory does not excite "
        "enough.",
        stacklevel=3,
    )
    return rank, cond, vt[:rank].T


def solve(
    system: LeastSquares,
    method: Method = "lmi",
    ellipsoid: tuple[ArrayLike, ArrayLike] | None = None,
    com_box: tuple[ArrayLike, ArrayLike] | None = None,
    rank_tol: float = 1e-8,
    bootstrap: int = 0,
    uncertainty: bool = True,
) -> PayloadEstimate:
    """The estimate of a reduced (whitened) problem whose first 10 unknowns are phi.

    The covariance is chi2 (R^T R)^-1, that of the unconstrained least-squares estimate. When
    the constraints of 'sdp'/'lmi' are active it still bounds the constrained estimate's
    spread: that estimate is the projection of the unconstrained one onto a convex set that
    holds the truth, in the metric R^T R, and a projection is non-expansive, so the intervals
    are conservative there. ``bootstrap`` > 0 replaces it, in that case, by the covariance of
    as many parametric resamples of the reduced problem, each solved with the constraints.
    ``uncertainty=False`` skips the intervals (inner iterations of FGLS). Warns when the
    constraints take (nearly) all the mass the data alone carry.
    """
    rank, cond, identifiable = _rank(system, check_rank_tol(rank_tol))
    p = len(system.z)
    start = time.perf_counter()
    free: Array = np.asarray(np.linalg.lstsq(system.r, system.z, rcond=None)[0], dtype=float)
    dof = max(system.rows - rank, 1)
    chi2 = system.objective(free) / dof
    if method in ("ols", "wls") or _feasible(free[:10], method, ellipsoid, com_box):
        x, status = free, "ok"  # the constrained optimum of a convex problem whose free one fits
    else:
        x, status = _solve_sdp(system.r, system.z, method, ellipsoid, com_box)
    elapsed = time.perf_counter() - start
    covariance: Array | None = None
    samples: Array | None = None
    if rank == p:
        covariance = np.asarray(chi2 * np.linalg.inv(system.r.T @ system.r), dtype=float)
    sigma = 0.0 if covariance is None else float(np.sqrt(covariance[9, 9]))
    _warn_if_mass_lost(float(free[9]), float(x[9]), sigma, ellipsoid, com_box)
    if covariance is not None:
        active = system.objective(x) - system.objective(free) > 1e-3 * chi2
        if method in ("sdp", "lmi") and active and bootstrap > 0:
            samples = _bootstrap(system, x, chi2, method, ellipsoid, com_box, bootstrap)
            covariance = np.asarray(np.cov(samples, rowvar=False), dtype=float)
    phi = x[:10]
    payload = InertialParameters.from_phi(phi, check=False) if phi[9] > 0 else None
    spread = None
    if uncertainty and payload is not None and covariance is not None:
        if samples is None:
            spread = _covariance_spread(phi, covariance)
        else:
            spread = spread_from_samples(phi, samples[:, :10], "bootstrap")
    return PayloadEstimate(
        phi=phi,
        payload=payload,
        method=method,
        rank=rank,
        cond=cond,
        status=status,
        solve_time=elapsed,
        residual_rms=float(np.sqrt(system.objective(x) / system.rows)),
        covariance=None if covariance is None else covariance[:10, :10],
        identifiable=identifiable,
        consistent=not consistency_violations(phi, tol=1e-6),
        uncertainty=spread,
        chi2=chi2,
        extra=x[10:],
    )


def _warn_if_mass_lost(
    free_mass: float, mass: float, sigma: float, ellipsoid: object, com_box: object
) -> None:
    """Warn when the constrained mass (kg) is below 1 % of the unconstrained one, which the data
    carry clearly (above 3 sigma, kg): the constraints contradict the data."""
    if not (free_mass > 3.0 * sigma and mass < 0.01 * free_mass):
        return
    given = [n for n, v in (("ellipsoid", ellipsoid), ("com_box", com_box)) if v is not None]
    hint = f"; is the {' / '.join(given)} in the payload frame, in m?" if given else ""
    warnings.warn(
        f"the constraints take the mass from {free_mass:.3g} kg (the data alone) to "
        f"{mass:.3g} kg: they contradict the data{hint}",
        stacklevel=4,
    )


def _covariance_spread(phi: Array, covariance: Array) -> PayloadUncertainty:
    """The intervals of phi (10,) from the covariance of the unknowns (>= 10, >= 10)."""
    return spread_from_samples(phi, gaussian_samples(phi, covariance[:10, :10]), "covariance")


def with_robust_covariance(
    est: PayloadEstimate, system: LeastSquares, residual_blocks: Iterable[tuple[Array, Array]]
) -> PayloadEstimate:
    """An unweighted estimate with the heteroscedasticity-consistent covariance (White's, HC3)
    instead of chi2 (R^T R)^-1, which holds only when every row has the same noise: joint
    torques' noise differs by joint and with the torque, and chi2 (R^T R)^-1 then gives the mass
    too narrow an interval and the inertia too wide ones. residual_blocks: the rows (m_i, p) of
    ``system`` and their residuals (m_i,) at the estimate, block by block. A bootstrap's
    covariance, or an estimate without intervals, is returned as it is."""
    if est.covariance is None or (
        est.uncertainty is not None and est.uncertainty.method != "covariance"
    ):
        return est
    bread = np.linalg.inv(system.r.T @ system.r)
    meat = np.zeros_like(bread)
    for a, e in residual_blocks:
        leverage = np.einsum("ij,jk,ik->i", a, bread, a)
        scaled = a * (e / (1.0 - np.minimum(leverage, 1.0 - 1e-12)))[:, None]
        meat += scaled.T @ scaled
    covariance = bread @ meat @ bread
    spread = None if est.uncertainty is None else _covariance_spread(est.phi, covariance)
    return replace(est, covariance=covariance[:10, :10], uncertainty=spread)


def _feasible(phi: Array, method: str, ellipsoid: object | None, com_box: object | None) -> bool:
    """phi strictly satisfies the method's constraints (only checked without options)."""
    if ellipsoid is not None or com_box is not None:
        return False
    if method == "lmi":
        return bool(np.linalg.eigvalsh(pseudo_inertia(phi))[0] > 0)
    return bool(phi[9] > 0 and np.linalg.eigvalsh(inertia_from_vector(phi[:6]))[0] > 0)


def _bootstrap(
    system: LeastSquares,
    x: Array,
    chi2: float,
    method: str,
    ellipsoid: tuple[ArrayLike, ArrayLike] | None,
    com_box: tuple[ArrayLike, ArrayLike] | None,
    count: int,
) -> Array:
    """Constrained estimates (count, p) of resampled problems z* = R x + sqrt(chi2) e."""
    rng = np.random.default_rng(0)
    base = system.r @ x
    out = np.empty((count, len(x)))
    for k in range(count):
        z = base + np.sqrt(chi2) * rng.standard_normal(len(x))
        out[k] = _solve_sdp(system.r, z, method, ellipsoid, com_box)[0]
    return out


def _svec(matrices: Array) -> Array:
    """Clarabel's PSD-triangle vector of symmetric matrices (k, d, d): (d(d+1)/2, k), the
    upper triangle column by column with the off-diagonal entries times sqrt(2)."""
    cols, rows = np.tril_indices(matrices.shape[-1])  # (row, col) = (0,0), (0,1), (1,1), ...
    weight = np.where(rows == cols, 1.0, np.sqrt(2.0))
    return (matrices[:, rows, cols] * weight).T


def _constraint_rows(
    method: str,
    ellipsoid: tuple[ArrayLike, ArrayLike] | None,
    com_box: tuple[ArrayLike, ArrayLike] | None,
) -> tuple[Array, int, list[int]]:
    """The method's constraints on phi (10,) as rows G (m, 10) with G phi in the cones: the
    linear ones (>= 0) first, then the PSD ones. Returns G, the number of linear rows and the
    sizes of the PSD matrices."""
    basis = np.eye(10)
    linear: list[Array] = []
    psd: list[Array] = []
    sizes: list[int] = []
    if method == "sdp":
        linear.append(basis[9][None, :])  # m >= 0
        psd.append(_svec(inertia_from_vector(basis[:, :6])))  # inertia about the origin PSD
        sizes.append(3)
    else:
        pseudo = pseudo_inertia(basis)  # (10, 4, 4): linear in phi
        psd.append(_svec(pseudo))
        sizes.append(4)
        if ellipsoid is not None:
            center, axes = check_ellipsoid(ellipsoid)
            inv_sq = np.diag((1.0 / axes) ** 2)
            big_q = np.block(
                [
                    [-inv_sq, (inv_sq @ center)[:, None]],
                    [(inv_sq @ center)[None, :], np.array([[1.0 - center @ inv_sq @ center]])],
                ]
            )
            linear.append(np.einsum("ij,kji->k", big_q, pseudo)[None, :])  # tr(Q J) >= 0
    if com_box is not None:
        low, high = check_com_box(com_box)
        for axis in range(3):  # m low <= m c <= m high
            linear.append(basis[6 + axis][None, :] - low[axis] * basis[9][None, :])
            linear.append(high[axis] * basis[9][None, :] - basis[6 + axis][None, :])
    rows = np.vstack(linear + psd) if linear else np.vstack(psd)
    return rows, len(linear), sizes


class CompressedColumns:
    """A dense matrix (m, n) in the compressed-sparse-column layout Clarabel reads (shape,
    indptr, indices, data, sorted and without duplicates), without scipy.sparse: its import
    alone (~0.5 s) would double a fresh ``excite estimate``."""

    has_canonical_format = True
    has_sorted_indices = True
    format = "csc"

    def __init__(self, dense: Array) -> None:
        columns = np.asarray(dense, dtype=float).T  # row-major over columns: CSC order
        nonzero = columns != 0
        self.shape = (columns.shape[1], columns.shape[0])
        self.indptr = np.concatenate([[0], np.cumsum(nonzero.sum(axis=1))]).astype(np.int64)
        self.indices = np.nonzero(nonzero)[1].astype(np.int64)
        self.data = columns[nonzero]
        self.nnz = int(self.data.size)


def _solve_sdp(
    r: Array,
    z: Array,
    method: str,
    ellipsoid: tuple[ArrayLike, ArrayLike] | None,
    com_box: tuple[ArrayLike, ArrayLike] | None,
) -> tuple[Array, str]:
    """min ||r x - z||^2 under the method's constraints on phi = x[:10]; r (p, p), z (p,).

    Solved by Clarabel as the conic QP min 1/2 x^T P x + q^T x s.t. G phi in the cones, with
    the objective scaled to about 1 and the columns of r to unit norm (Clarabel misreports
    well-posed weighted problems as infeasible when the objective is ~1e6).
    """
    import clarabel

    size = float(np.linalg.norm(z))
    if size > 0:
        r, z = r / size, z / size
    norms = np.linalg.norm(r, axis=0)  # column scaling for the solver, floored relative to the
    scale = np.maximum(norms, 1e-6 * norms.max())  # best column (unexcited ones stay bounded)
    rs = r / scale
    p = len(z)
    # A tiny ridge on the scaled variables (columns of rs have unit norm, so 1e-10 is relative)
    # makes the solution unique when Y_L is rank deficient; otherwise it changes nothing.
    hessian = 2.0 * (rs.T @ rs + 1e-10 * np.eye(p))
    rows, n_linear, psd_sizes = _constraint_rows(method, ellipsoid, com_box)
    a = np.zeros((len(rows), p))
    a[:, :10] = -rows / scale[:10]  # s = -A x = G phi, phi = x[:10] / scale[:10]
    cones = ([clarabel.NonnegativeConeT(n_linear)] if n_linear else []) + [
        clarabel.PSDTriangleConeT(d) for d in psd_sizes
    ]
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for name, value in SOLVER_TOLERANCES.items():
        setattr(settings, name, value)
    solver = clarabel.DefaultSolver(
        CompressedColumns(np.triu(hessian)),
        -2.0 * rs.T @ z,
        CompressedColumns(a),
        np.zeros(len(rows)),
        cones,
        settings,
    )
    solution = solver.solve()
    status = str(solution.status)
    if status not in SOLVED:
        raise EstimationError(f"the {method} problem is {SOLVER_STATUS.get(status, status)}")
    return np.asarray(solution.x) / scale, SOLVED[status]
