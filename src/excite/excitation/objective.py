"""The excitation criterion of eq. (8) and alternatives, with exact gradients.

f(Y_L) = cond(Y_L) + 1/sigma_min(Y_L) is a function of the singular values. For any such
F(sigma), dF = sum_i F'(sigma_i) u_i^T dY v_i (singular-value perturbation), i.e. the gradient
with respect to Y is W = Y V diag(F'(sigma)/sigma) V^T. Its pull-back to q, dq, ddq is one
reverse pass through Algorithm 2 (``dynamics._kernels.payload_regressor_vjp_kernel``) and, since the states are
linear in the amplitudes (eq. 9-11), one product with the Fourier basis: the gradient costs
little more than the value.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from excite._jit import ensure_warm, kernel_array
from excite.dynamics.regressor import kernel_arrays
from excite.exceptions import InvalidValueError, ShapeError
from excite.excitation import _kernels
from excite.excitation.friction import SMOOTHING, FrictionColumns
from excite.excitation.weighting import NoiseWeighting, RowWeights
from excite.robot.model import RobotModel
from excite.trajectory._kernels import fourier_states, state_gather
from excite.trajectory.fourier import Amplitudes, TrajectorySpec

Array = NDArray[np.float64]
Criterion = Literal["paper", "cond", "logdet", "noise", "friction"]
CRITERIA: tuple[str, ...] = ("paper", "cond", "logdet", "noise", "friction")
WEIGHTED = ("noise", "friction")  # the criteria of the noise-weighted Y_L
LOG_DET = ("logdet", *WEIGHTED)  # f = -log det: negative, compared by differences
PARAMETERS = 10  # phi's: a -log det criterion's information is per parameter
# 'noise' is this function of the singular values of the noise-weighted, column-scaled Y_L
# (excite.excitation.weighting): D-optimality of the weighted estimator's information (eq. 8 and
# A-optimality of the same matrix predicted no smaller errors; bench/bench_identification.py
# measures it against eq. 8). 'friction' is the same of the information left about phi when each
# joint's friction is estimated with it (excite.excitation.friction).
NOISE_FUNCTION = "logdet"
# Below this ratio sigma_min/sigma_max the Gram route (eigenvalues of Y^T Y) loses more than
# ~1e-9 relative accuracy: use an SVD of Y instead (and U diag(F') V^T for the gradient).
_GRAM_RATIO = 3e-4
_GRAM_MIN = _GRAM_RATIO**2  # the same bound on lambda_min / lambda_max of the Gram
RANK_TOL = 1e-10  # sigma_min/sigma_max below which Y_L counts as rank deficient


@dataclass(frozen=True)
class ObjectiveReport:
    """Criterion value f and the singular values behind it (status 'ok' or 'rank_deficient')."""

    f: float
    cond: float
    sigma_min: float
    sigma_max: float
    status: str


def relative_f(f: ArrayLike, reference: ArrayLike, criterion: str) -> Array:
    """How much worse criterion values f are than ``reference`` (broadcast), as a ratio that is 1
    when equal and above 1 when worse: f / reference for 'paper' and 'cond' (positive), and for
    the -log det criteria exp((f - reference) / 10), the inverse D-efficiency (the reference's
    information per parameter over f's; standard deviations grow by about its square root)."""
    if criterion not in CRITERIA:
        raise InvalidValueError(f"unknown criterion {criterion!r}; use one of {CRITERIA}")
    f, reference = np.asarray(f, dtype=float), np.asarray(reference, dtype=float)
    if criterion in LOG_DET:
        return np.exp((f - reference) / PARAMETERS)
    return f / reference


_FUNCTIONS = ("paper", "cond", "logdet")  # the criterion functions' codes in the kernels


def _criterion_value(name: str, sv: Array) -> Array:
    """Criterion function ``name`` ('paper', 'cond' or 'logdet') at singular values sv (..., r),
    descending along the last axis: (...). The compiled kernels' arithmetic, so that every
    route gives the same bits."""
    if name not in _FUNCTIONS:
        raise InvalidValueError(f"unknown criterion {name!r}; use one of {CRITERIA}")
    values = np.asarray(sv, dtype=float)
    flat = kernel_array(values.reshape(-1, values.shape[-1]))
    return _kernels.criterion_values(flat, _FUNCTIONS.index(name)).reshape(values.shape[:-1])  # type: ignore[no-any-return]


def _criterion(name: str, sv: Array) -> tuple[float, Array]:
    """Value and derivative dF/dsigma of criterion ``name`` at singular values sv (descending)."""
    value = float(_criterion_value(name, sv))
    s_max, s_min = sv[0], sv[-1]
    if name == "logdet":
        return value, -2.0 / sv
    d = np.zeros_like(sv)
    d[0] = 1.0 / s_min
    d[-1] = -(s_max + 1.0) / s_min**2 if name == "paper" else -s_max / s_min**2
    return value, d


def _finite(lam: Array, x: Array) -> Array:
    """lam, the Gram matrix's eigenvalues at x, if finite (NaN if Y_L was not)."""
    if not math.isfinite(lam.sum()):  # (a sum of finite ones may overflow: far too large too)
        raise InvalidValueError(
            f"the regressor is not finite at these amplitudes (largest |x| = "
            f"{np.abs(x).max():.3g}): far too large for any trajectory of this robot"
        )
    return lam


@dataclass(frozen=True, eq=False)
class _Forward:
    """One evaluation at x: Y (10, n, N) (row-weighted for 'noise' and 'friction'), the singular
    values (descending), right singular vectors (10, 10) and, from the SVD route only, left
    singular vectors (n N, 10) of the (scaled) Y_L, whether it is rank deficient; the kernel's
    forward pass for the reverse one (``keep_state``), for the weighted criteria the states
    (q, dq, ddq) with the row weights w and dw/dtau' (n, N) and the torques' forward pass
    (``RowWeights.weights``), and for 'friction' the friction
    columns (the singular values are then the square roots of eig(S))."""

    y: Array
    sv: Array
    vec: Array | None
    left: Array | None
    deficient: bool
    state: tuple[Array, ...] | None = None
    rows: tuple[tuple[Array, Array, Array], Array, Array, tuple[Array, ...]] | None = None
    friction: FrictionColumns | None = None


class ExcitationObjective:
    """f(amplitudes) for one start q0: build once, evaluate many times.

    model: the robot. q0: start configuration q(0), shape (n,), rad (eq. 9). per_joint: one
    amplitude set per joint (x has 2nK entries) instead of shared ones (2K). criterion: 'paper'
    (eq. 8), 'cond', 'logdet' (-log det Y^T Y, D-optimality), 'noise' (-log det of the
    noise-weighted, column-scaled Y_L the estimator sees: :mod:`excite.excitation.weighting`) or
    'friction' (the same for an estimate that identifies joint friction too:
    :mod:`excite.excitation.friction`).
    column_scale: optional (10,) weights applied to Y_L's columns first (the paper's footnote
    1). With a ``prior`` (see :meth:`with_prior`) the criterion is taken of
    sqrt(eig(Y^T Y + prior)) instead of the singular values of Y_L.
    """

    def __init__(
        self,
        model: RobotModel,
        q0: ArrayLike,
        spec: TrajectorySpec | None = None,
        per_joint: bool = False,
        criterion: Criterion = "paper",
        column_scale: ArrayLike | None = None,
    ) -> None:
        if criterion not in CRITERIA:
            raise InvalidValueError(f"unknown criterion {criterion!r}; use one of {CRITERIA}")
        self.model = model
        self.spec = spec or TrajectorySpec()
        self.q0 = np.array(q0, dtype=float, order="C")
        if self.q0.shape != (model.n_joints,):
            raise ShapeError(f"q0 must have shape ({model.n_joints},), got {self.q0.shape}")
        self.per_joint = per_joint
        self.criterion = criterion
        self._function = NOISE_FUNCTION if criterion in WEIGHTED else criterion  # of the sv
        self._function_code = _FUNCTIONS.index(self._function)
        self.column_scale = None if column_scale is None else np.asarray(column_scale, dtype=float)
        if self.column_scale is not None and self.column_scale.shape != (10,):
            raise ShapeError(f"column_scale must have shape (10,), got {self.column_scale.shape}")
        if self.column_scale is not None and not (
            np.all(np.isfinite(self.column_scale)) and np.all(self.column_scale > 0)
        ):
            raise InvalidValueError(
                f"column_scale must be finite and > 0 (one weight per column), got "
                f"{self.column_scale.tolist()}"
            )
        self.prior: Array | None = None
        ensure_warm("excite.excitation.objective", _kernels.objective_kernel)
        self._kernel_args = kernel_arrays(model)
        self._scale = np.ones(10) if self.column_scale is None else self.column_scale
        self.weighting = NoiseWeighting.for_model(model) if criterion in WEIGHTED else None
        self._friction = criterion == "friction"
        self._smoothing = SMOOTHING if self._friction else 0.0  # the kernels' friction switch
        self._rows = None if self.weighting is None else RowWeights(model, self.weighting)
        if self.weighting is not None:
            self._scale = self._scale * self.weighting.scale
        self._basis_t = kernel_array(self.spec.basis().transpose(0, 2, 1))  # (3, 2K, N)
        n, k = model.n_joints, self.spec.n_harmonics
        self.n_variables = 2 * k * (n if per_joint else 1)
        self._gather = state_gather(n, k, per_joint)  # x -> per-joint coefficients (n, 2K)

    def with_q0(self, q0: ArrayLike) -> ExcitationObjective:
        """The same objective for another start configuration q0 (n,), sharing the set-up."""
        other = object.__new__(ExcitationObjective)
        other.__dict__.update(self.__dict__)
        other.q0 = np.array(q0, dtype=float, order="C")
        if other.q0.shape != (self.model.n_joints,):
            raise ShapeError(f"q0 must have shape ({self.model.n_joints},), got {other.q0.shape}")
        return other

    def with_criterion(self, criterion: Criterion) -> ExcitationObjective:
        """The same objective (start, samples, column_scale, prior) under another criterion."""
        other = ExcitationObjective(
            self.model, self.q0, self.spec, self.per_joint, criterion, self.column_scale
        )
        if self.prior is None:
            return other
        return other.with_prior(self.prior / np.outer(self._scale, self._scale))

    def with_prior(self, information: ArrayLike | None) -> ExcitationObjective:
        """The same objective for the next run after runs already made: the criterion of the
        combined information Y_L^T Y_L + ``information`` (10, 10, symmetric positive
        semidefinite, phi order, in the units of Y_L^T Y_L on this objective's samples, of the
        row-weighted Y_L for criterion 'noise'; see :func:`excite.estimation.prior_information`).
        None: no prior."""
        other = object.__new__(ExcitationObjective)
        other.__dict__.update(self.__dict__)
        if information is None:
            other.prior = None
            return other
        prior = np.array(information, dtype=float)
        if prior.shape != (10, 10) or not np.all(np.isfinite(prior)):
            raise ShapeError(
                f"the prior information must be a finite (10, 10) matrix, got {prior.shape}"
            )
        if not np.allclose(prior, prior.T, rtol=1e-8, atol=1e-12 * np.abs(prior).max()):
            raise InvalidValueError("the prior information must be symmetric")
        prior = 0.5 * (prior + prior.T)
        if np.linalg.eigvalsh(prior)[0] < -1e-9 * max(np.abs(prior).max(), 1e-300):
            raise InvalidValueError("the prior information must be positive semidefinite")
        other.prior = self._scale[:, None] * prior * self._scale  # in the scaled columns
        return other

    def amplitudes(self, x: ArrayLike) -> Amplitudes:
        """The amplitudes of solver variables x (n_variables,)."""
        return Amplitudes.from_vector(
            x, self.spec.n_harmonics, self.model.n_joints if self.per_joint else None
        )

    def _check(self, x: ArrayLike) -> Array:
        # A fresh, writable, C-ordered copy: the kernels then see one array type (a read-only
        # view from SLSQP would compile a second specialisation, with other rounding).
        xv = np.array(x, dtype=float, order="C")
        if xv.shape != (self.n_variables,):
            raise ShapeError(f"x must have shape ({self.n_variables},), got {xv.shape}")
        if not math.isfinite(xv.sum()):
            raise InvalidValueError(
                f"x must be finite, got NaN or inf at {np.flatnonzero(~np.isfinite(xv)).tolist()}"
            )
        return xv

    def _evaluate(self, x: Array, keep_state: bool = False) -> _Forward:
        """The forward pass at x (see :class:`_Forward`); ``keep_state`` keeps what the
        gradient's reverse pass needs."""
        args = self._args(x)
        state, rows = None, None
        if keep_state:
            y, lam, vec, state, _ = _kernels.objective_state_kernel(*args, self._function_code)
        else:
            y, lam = _kernels.objective_kernel(*args)
            vec = None
        _finite(lam, x)
        friction = None
        if self._rows is not None:
            states = self._states(x)
            w, dw, torques = self._rows.weights(*states)
            rows = (states, w, dw, torques)
            y = y * w
            if self._friction:
                friction = FrictionColumns.at(w, states[1])
                if self.prior is None:  # the singular values of P Y: S = (P Y)^T (P Y)
                    z = friction.projected(y * self._scale[:, None, None]).reshape(-1, 10)
                    u, sv, vt = np.linalg.svd(z, full_matrices=False)
                    deficient = bool(sv[-1] <= RANK_TOL * sv[0])
                    return _Forward(y, sv, vt.T, u, deficient, state, rows, friction)
            else:
                lam, vec = np.linalg.eigh(self._information(y, None))
                lam, vec = lam[::-1], vec[:, ::-1]
        if self.prior is not None:  # the combined information: never rank deficient
            lam, vec = np.linalg.eigh(self._information(y, friction) + self.prior)
            lam, vec = np.maximum(lam[::-1], 1e-300), vec[:, ::-1]
            return _Forward(y, np.sqrt(lam), vec, None, False, state, rows, friction)
        if lam[-1] > _GRAM_MIN * lam[0]:
            return _Forward(y, np.sqrt(lam), vec, None, False, state, rows)
        flat = y.reshape(10, -1) * self._scale[:, None]
        u, sv, vt = np.linalg.svd(flat.T, full_matrices=False)
        return _Forward(y, sv, vt.T, u, bool(sv[-1] <= RANK_TOL * sv[0]), state, rows)

    def _information(self, y: Array, friction: FrictionColumns | None) -> Array:
        """The information (10, 10) about phi (scaled columns) of Y as y (10, n, N): its Gram, or
        for criterion 'friction' what is left of it with friction estimated too."""
        scaled = y * self._scale[:, None, None]
        if friction is not None:
            z = friction.projected(scaled).reshape(-1, 10)
            return np.asarray(z.T @ z)
        flat = scaled.reshape(10, -1)
        return np.asarray(flat @ flat.T)

    @property
    def _plain(self) -> bool:
        """No row weights and no prior: the compiled kernels give f and its gradient alone."""
        return self._rows is None and self.prior is None

    @property
    def _weighted_plain(self) -> bool:
        """A weighted criterion and no prior: its gradient kernel applies (``RowWeights``)."""
        return self._rows is not None and self.prior is None

    def _args(self, x: Array) -> tuple[NDArray[Any], ...]:
        """The objective kernels' arguments for solver variables x (n_variables,), or a batch
        (m, n_variables) for the eigenvalues kernel."""
        return (*self._kernel_args, x, self._gather, self._basis_t, self.q0, self._scale)

    def _eigenvalues(self, xs: Array) -> tuple[Array, NDArray[np.bool_]]:
        """The eigenvalues (c, 10) of the Gram (weighted criteria: of the weighted one, for
        'friction' of S) for xs (c, n_variables) in one compiled call, and (c,) where they are
        the accurate squared singular values instead, the Gram being too ill-conditioned."""
        if self._rows is None:
            return _kernels.objective_eigenvalues_kernel(*self._args(xs), _GRAM_MIN)  # type: ignore[no-any-return]
        return self._rows.eigenvalues(
            xs, self._gather, self._basis_t, self.q0, self._scale, self._smoothing, _GRAM_MIN
        )

    def _from_eigenvalues(self, xs: Array) -> Array:
        """f (c,) for xs (c, n_variables) from :meth:`_eigenvalues`, in compiled code (the
        plain criteria in the same call); inf if rank deficient."""
        if self._rows is None:
            f, lam = _kernels.objective_values_kernel(
                *self._args(xs), _GRAM_MIN, self._function_code, RANK_TOL
            )
        else:
            lam, accurate = self._eigenvalues(xs)
            f = _kernels.values_from_eigenvalues(lam, accurate, self._function_code, RANK_TOL)
        _finite(lam, xs)
        return f  # type: ignore[no-any-return]

    def _states(self, x: Array) -> tuple[Array, Array, Array]:
        """q, dq, ddq (n, N) at the samples."""
        return fourier_states(x, self._gather, self._basis_t, self.q0)  # type: ignore[no-any-return]

    def regressor(self, x: ArrayLike) -> Array:
        """Y_L (N*n, 10) of the trajectory with solver variables x, rows sample-major (eq. 7)."""
        xv = self._check(x)
        y = _kernels.objective_kernel(*self._args(xv))[0]
        return y.transpose(2, 1, 0).reshape(-1, 10)

    def regressor_cond(self, x: ArrayLike) -> float:
        """cond(Y_L) of the plain regressor at x (unweighted and unscaled, eq. 8's, whatever
        the criterion); inf if Y_L is rank deficient."""
        sv = np.linalg.svd(self.regressor(x), compute_uv=False)
        return float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf

    def weights(self, x: ArrayLike) -> Array | None:
        """The row weights 1/sigma (N*n,) of criterion 'noise' at x (rows as in
        :meth:`regressor`), 1/N m; None for the other criteria."""
        if self._rows is None:
            return None
        return self._rows.weights(*self._states(self._check(x)))[0].T.ravel()

    def report(self, x: ArrayLike) -> ObjectiveReport:
        """f, cond, sigma_min, sigma_max from an exact SVD of the (scaled, weighted) Y_L
        (slower; for results)."""
        if self._friction:  # S's singular values: the forward pass's own (exact) ones
            sv = self._evaluate(self._check(x)).sv
        else:
            y = self.regressor(x) * self._scale
            weights = self.weights(x)
            if weights is not None:
                y = y * weights[:, None]
            if self.prior is None:
                sv = np.asarray(np.linalg.svd(y, compute_uv=False), dtype=float)
            else:
                lam = np.linalg.eigvalsh(y.T @ y + self.prior)[::-1]
                sv = np.sqrt(np.maximum(lam, 0.0))
        if sv[0] == 0 or sv[-1] <= RANK_TOL * sv[0]:
            return ObjectiveReport(np.inf, np.inf, float(sv[-1]), float(sv[0]), "rank_deficient")
        f = _criterion_value(self._function, sv)
        return ObjectiveReport(float(f), float(sv[0] / sv[-1]), float(sv[-1]), float(sv[0]), "ok")

    def value(self, x: ArrayLike) -> float:
        """f at solver variables x; inf if Y_L is rank deficient."""
        xv = self._check(x)
        if self.prior is None:
            return float(self._from_eigenvalues(xv[None])[0])
        fw = self._evaluate(xv)
        return np.inf if fw.deficient else float(_criterion_value(self._function, fw.sv))

    def values(self, xs: ArrayLike) -> Array:
        """f for a batch of solver variables xs (m, n_variables): (m,), in one compiled call."""
        x = np.array(xs, dtype=float, order="C", ndmin=2)
        if x.ndim != 2 or x.shape[1] != self.n_variables or not np.isfinite(x.sum()):
            raise ShapeError(
                f"xs must be finite with shape (m, {self.n_variables}), got {np.shape(xs)}"
            )
        if self.prior is not None:
            return np.array([self.value(row) for row in x])
        return self._from_eigenvalues(x)

    def value_and_grad(self, x: ArrayLike) -> tuple[float, Array]:
        """f and df/dx (n_variables,) at x; (inf, zeros) if Y_L is rank deficient."""
        xv = self._check(x)
        if self._plain:  # one compiled call, if well conditioned
            lam, grad, done = _kernels.objective_gradient_kernel(
                *self._args(xv), self._function_code, _GRAM_MIN
            )
            if done:  # (fastmath may take a NaN for well conditioned: tested here)
                _finite(lam, xv)
                return float(_criterion_value(self._function, np.sqrt(lam))), grad
        f, gradient = (
            self._weighted_value_then_gradient(xv)
            if self._weighted_plain
            else self._value_then_gradient(xv)
        )
        return f, gradient()

    def value_then_gradient(self, x: ArrayLike) -> tuple[float, Callable[[], Array]]:
        """f at x, and a function that gives df/dx (n_variables,) there from the same forward
        pass, for a solver that needs the gradient at some of the points it evaluates only (an
        SQP line search); (inf, zeros) if Y_L is rank deficient."""
        xv = self._check(x)
        if self._plain:
            code = self._function_code
            y, lam, vec, state, f = _kernels.objective_state_kernel(*self._args(xv), code)
            _finite(lam, xv)
            if lam[9] > _GRAM_MIN * lam[0]:  # the Gram route (the gradient kernel's test)
                gather, basis, scale = self._gather, self._basis_t, self._scale
                return float(f), lambda: _kernels.objective_reverse_kernel(
                    y, lam, vec, state, gather, basis, scale, code, xv.size
                )
        if self._weighted_plain:
            return self._weighted_value_then_gradient(xv)
        return self._value_then_gradient(xv)

    def _weighted_value_then_gradient(self, xv: Array) -> tuple[float, Callable[[], Array]]:
        """value_then_gradient for a weighted criterion without a prior: f of :meth:`value`
        (the same bits), the gradient from one compiled call (:meth:`RowWeights.gradient`),
        or the general route where S is too ill-conditioned for its Gram route."""
        f = float(self._from_eigenvalues(xv[None])[0])
        if not np.isfinite(f):
            return f, lambda: np.zeros(self.n_variables)
        return f, lambda: self._weighted_gradient(xv)

    def _weighted_gradient(self, xv: Array) -> Array:
        """df/dx (n_variables,) of a weighted criterion without a prior at xv (see
        :meth:`_weighted_value_then_gradient`)."""
        assert self._rows is not None
        lam, grad, done = self._rows.gradient(
            xv, self._gather, self._basis_t, self.q0, self._scale, self._smoothing, _GRAM_MIN
        )
        if done:
            _finite(lam, xv)
            return grad  # type: ignore[no-any-return]
        return self._value_then_gradient(xv)[1]()

    def _value_then_gradient(self, xv: Array) -> tuple[float, Callable[[], Array]]:
        """value_then_gradient by the general route: the forward pass kept, the reverse one
        through numpy (row weights, friction columns, a prior or the SVD route)."""
        fw = self._evaluate(xv, keep_state=True)
        if fw.deficient:
            return np.inf, lambda: np.zeros(self.n_variables)
        f, dsv = _criterion(self._function, fw.sv)
        return float(f), lambda: self._gradient(fw, dsv)

    def _gradient(self, fw: _Forward, dsv: Array) -> Array:
        """df/dx (n_variables,) from the forward pass ``fw`` and dF/dsigma ``dsv`` there."""
        y, sv, vec, left = fw.y, fw.sv, fw.vec, fw.left
        assert vec is not None  # the forward pass with keep_state has the vectors
        if left is None:  # dF/dY = Y V diag(F'/sigma) V^T, transposed to the (10, n N) layout
            weight_cols = self._scale[:, None] * ((vec * (dsv / sv)) @ vec.T) * self._scale
            weight = (weight_cols @ y.reshape(10, -1)).reshape(y.shape)
        else:  # dF/dY = U diag(F') V^T: accurate also when sigma_min is tiny
            weight = (self._scale[:, None] * ((vec * dsv) @ left.T)).reshape(y.shape)
        if fw.rows is None:
            bars = _kernels.objective_vjp_state_kernel(fw.state, weight)
        elif fw.friction is not None:
            bars = self._friction_bars(fw)
        else:
            bars = self._weighted_bars(fw, weight)
        grad_coef = sum(
            bar @ basis.T for bar, basis in zip(bars, self._basis_t, strict=True)
        )  # (n, 2K)
        k = self.spec.n_harmonics
        if self.per_joint:
            return np.concatenate([grad_coef[:, :k].ravel(), grad_coef[:, k:].ravel()])
        return np.asarray(grad_coef.sum(axis=0))

    def _weighted_bars(
        self, fw: _Forward, weight: Array, w_bar: Array | None = None
    ) -> tuple[Array, ...]:
        """dF/d(q, dq, ddq) (n, N each) for the weighted criteria, from dF/d(w Y) = ``weight``
        (10, n, N) at the forward pass ``fw``: through Y itself and through the weights w(tau')
        (plus ``w_bar`` (n, N), dF/dw through other terms)."""
        assert self._rows is not None and fw.rows is not None
        states, w, dw, torques = fw.rows
        bars = _kernels.objective_vjp_state_kernel(fw.state, kernel_array(weight * w))
        through_y = np.einsum("cjt,cjt->jt", weight, fw.y) / w  # sum_c weight * Y
        w_bar = through_y if w_bar is None else through_y + w_bar
        through_w = self._rows.pull_back(states[1], states[2], torques, w_bar * dw)
        return tuple(a + b for a, b in zip(bars, through_w, strict=True))

    def _friction_bars(self, fw: _Forward) -> tuple[Array, ...]:
        """dF/d(q, dq, ddq) (n, N each) for criterion 'friction' at the forward pass ``fw``:
        through Y, the weights and the friction columns (functions of w and dq)."""
        assert fw.friction is not None and fw.rows is not None and fw.vec is not None
        columns, w, vec, sv = fw.friction, fw.rows[1], fw.vec, fw.sv
        scaled = fw.y * self._scale[:, None, None]
        if fw.left is not None:  # Z S^-1 = U diag(1/s) V^T
            z_inverse = ((fw.left / sv) @ vec.T).reshape(*w.shape, 10)
        else:  # with a prior: Z (S + prior)^-1
            z_inverse = columns.projected(scaled) @ ((vec / sv**2) @ vec.T)
        grad_y, grad_a = columns.gradients(scaled, z_inverse)
        weight = grad_y * self._scale[:, None, None]  # dF/d(w Y), Y unscaled
        w_bar = np.einsum("itk,itk->it", grad_a, columns.a) / w  # A = w a(dq)
        q_bar, dq_bar, ddq_bar = self._weighted_bars(fw, weight, w_bar)
        dq_bar = dq_bar + np.einsum("itk,itk->it", grad_a, columns.slope) * w
        return q_bar, dq_bar, ddq_bar


def warm() -> None:
    """Load (or compile) every kernel signature the objective uses, and the trajectory and
    regressor kernels below it, in a fixed order (see ``excite._jit``)."""
    from excite.dynamics.regressor import warm as warm_regressor
    from excite.excitation.path import soft_min
    from excite.excitation.torque import warm as warm_torque
    from excite.robot.builtin import ur5e
    from excite.trajectory._kernels import warm as warm_trajectory

    warm_regressor()
    warm_trajectory()
    model = ur5e()
    objective = ExcitationObjective(model, np.zeros(model.n_joints))
    x = np.array([0.3, -0.15, 0.0, 0.1, -0.05, -0.05])
    objective.value(x)
    objective.values(np.stack([x, 2 * x]))
    objective.value_and_grad(x)
    objective.value_then_gradient(x)[1]()
    objective.regressor(x)
    warm_torque()
    soft_min(np.ones((2, 3)))
    rows = (x, np.ones((1, 6)), np.ones((1, 3)))  # Problem 1's linear rows (problem.py)
    _kernels.linear_rows_kernel(*rows, np.ones(1), 1e-9, np.zeros(1))
    _kernels.linear_jacobian_kernel(*rows, 1e-9, np.zeros((1, 6)))
    weighted = ExcitationObjective(model, np.zeros(model.n_joints), criterion="noise")
    weighted.value(x)
    weighted.values(np.stack([x, 2 * x]))
    weighted.value_and_grad(x)
    friction = weighted.with_criterion("friction")
    friction.value(x)
    friction.values(np.stack([x, 2 * x]))
