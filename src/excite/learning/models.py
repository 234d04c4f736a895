"""q0 -> amplitudes regressors (paper Sec. III.B, IV.B) following the scikit-learn contract.

``CubicPolynomial`` is the paper's linear regression on all monomials up to degree 3 (56 for
5 inputs); ``GaussianProcess`` is its independent GP per amplitude with a squared-exponential
kernel plus noise, hyperparameters by maximum marginal likelihood (scikit-learn fits them); with
``ard=True`` each input gets its own length scale. ``NearestNeighbours`` keeps the solved designs
as a library and returns the k nearest ones as candidates (the planner keeps the best by f).
Every model also exposes ``to_arrays`` / ``from_arrays`` for the portable model file and the
:class:`AmplitudeModel` protocol the planner uses online: ``predict_one`` and ``candidates``,
numpy or compiled code only (no scikit-learn call per query). ``fit`` and ``from_arrays``
compute every cache the online path reads, so a refit model equals a freshly fitted one.
"""

from __future__ import annotations

from itertools import combinations_with_replacement
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted, validate_data

from excite._jit import kernel_array

Array = NDArray[np.float64]


@runtime_checkable
class AmplitudeModel(Protocol):
    """What the planner needs of a fitted q0 -> amplitudes model."""

    n_features_in_: int
    n_outputs_: int

    def predict_one(self, x: Array) -> Array:
        """One validated input (d,) -> outputs (O,)."""
        ...

    def candidates(self, x: Array, k: int) -> Array:
        """Up to k candidate outputs (c, O) for one validated input (d,), best guess first."""
        ...

    def to_arrays(self) -> dict[str, Array]:
        """The fitted state as named arrays, for the model file."""
        ...


class _MultiOutput:
    """Multi-output estimators (one target per amplitude): the shared ``fit`` validates the data
    and hands (x (M, d), targets (M, O)) to the model's ``_fit``."""

    def fit(self, X: ArrayLike, y: ArrayLike) -> Any:
        """Fit the model; every cache the online path reads is computed here.

        Parameters
        ----------
        X : array_like, shape (M, d)
            Inputs (start-configuration joints, rad).
        y : array_like, shape (M, O)
            Targets (amplitudes in solver-vector order).

        Returns
        -------
        self
            The fitted estimator.
        """
        x, targets = validate_data(self, X, y, multi_output=True, y_numeric=True)
        self._fit(x, np.asarray(targets, dtype=float).reshape(len(x), -1))
        return self

    def _fit(self, x: Array, targets: Array) -> None:
        raise NotImplementedError

    def predict_one(self, x: Array) -> Array:
        raise NotImplementedError

    def candidates(self, x: Array, k: int = 1) -> Array:
        """The prediction as the single candidate, (1, O) (a library overrides this)."""
        return self.predict_one(x)[None, :]

    _ARRAYS: tuple[str, ...] = ()  # the fitted attributes (without the trailing _) a file holds

    def to_arrays(self) -> dict[str, Array]:
        """The fitted state as named arrays, for the portable model file."""
        check_is_fitted(self)
        return {key: np.asarray(getattr(self, key + "_")) for key in self._ARRAYS}

    @classmethod
    def from_arrays(cls, arrays: dict[str, Array], params: dict[str, Any]) -> Any:
        """The model :meth:`to_arrays` describes, with hyperparameters ``params``; every online
        cache is recomputed. KeyError names a missing array."""
        est = cls(**params)
        for key in cls._ARRAYS:
            setattr(est, key + "_", arrays[key])
        est._restore()
        return est

    def _restore(self) -> None:
        raise NotImplementedError

    def __sklearn_tags__(self):  # type: ignore[no-untyped-def]
        tags = super().__sklearn_tags__()  # type: ignore[misc]
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = False
        return tags


def _check_predict(est: BaseEstimator, x: ArrayLike) -> Array:
    check_is_fitted(est)
    arr = np.asarray(x, dtype=float)
    one = arr.ndim == 1
    arr = np.atleast_2d(arr)
    if arr.shape[1] != est.n_features_in_:
        raise ValueError(
            f"X has {arr.shape[1]} features, but {type(est).__name__} is expecting "
            f"{est.n_features_in_} features as input"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("Input X contains NaN or infinity.")
    return arr[0] if one else arr


class CubicPolynomial(_MultiOutput, RegressorMixin, BaseEstimator):
    """Least squares on all monomials of the inputs up to ``degree`` (paper: 3), with a tiny
    ridge ``alpha`` for conditioning; inputs are standardised first."""

    def __init__(self, degree: int = 3, alpha: float = 1e-9) -> None:
        self.degree = degree
        self.alpha = alpha

    def _features(self, x: Array) -> Array:
        z = (x - self.x_mean_) / self.x_scale_
        return np.prod(z[..., None, :] ** self.powers_, axis=-1)

    def _set_factors(self) -> None:
        """factors_ (terms, degree): indices into [1, z_1..z_d] whose products are the
        monomials, for :meth:`predict_one`."""
        rows = []
        for powers in self.powers_.astype(int):
            idx = [i + 1 for i, p in enumerate(powers) for _ in range(p)]
            rows.append(idx + [0] * (max(self.degree, 1) - len(idx)))
        self.factors_ = np.array(rows, dtype=np.intp).reshape(len(rows), max(self.degree, 1))

    def _fit(self, x: Array, targets: Array) -> None:
        """Ridge-regularised least squares on the monomials of the standardised inputs."""
        d = x.shape[1]
        terms = [
            np.bincount(c, minlength=d)
            for r in range(self.degree + 1)
            for c in combinations_with_replacement(range(d), r)
        ]
        self.powers_ = np.array(terms, dtype=float)
        self.x_mean_ = x.mean(axis=0)
        self.x_scale_ = np.where(x.std(axis=0) > 0, x.std(axis=0), 1.0)
        phi = self._features(x)
        gram = phi.T @ phi + self.alpha * len(x) * np.eye(phi.shape[1])
        self.coef_ = np.linalg.solve(gram, phi.T @ targets)
        self.n_outputs_ = targets.shape[1]
        self._set_factors()

    def predict(self, X: ArrayLike) -> Array:
        """Predicted outputs, shape (M, O) for X (M, d), or (O,) for one input (d,)."""
        x = _check_predict(self, X)
        return self._features(x) @ self.coef_

    def predict_one(self, x: Array) -> Array:
        """Online path: one validated input (d,) -> outputs (O,), plain numpy."""
        z = np.concatenate([[1.0], (x - self.x_mean_) / self.x_scale_])
        return np.prod(z[self.factors_], axis=1) @ self.coef_

    _ARRAYS = ("powers", "x_mean", "x_scale", "coef")

    def _restore(self) -> None:
        self.n_features_in_, self.n_outputs_ = self.powers_.shape[1], self.coef_.shape[1]
        self._set_factors()


class GaussianProcess(_MultiOutput, RegressorMixin, BaseEstimator):
    """One GP per output: y = GP(x) + noise, kernel alpha exp(-|x1 - x2|^2 / (2 l^2)) (paper IV.B.2).

    Hyperparameters (signal variance, length scale(s), noise) maximise the marginal likelihood,
    fitted with scikit-learn; ``ard`` gives each input its own length scale. Outputs are
    standardised.
    """

    def __init__(self, ard: bool = False, n_restarts: int = 0, random_state: int = 0) -> None:
        self.ard = ard
        self.n_restarts = n_restarts
        self.random_state = random_state

    def _fit(self, x: Array, targets: Array) -> None:
        """One GP per standardised output, hyperparameters by maximum marginal likelihood."""
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        d, outputs = x.shape[1], targets.shape[1]
        self.y_mean_ = targets.mean(axis=0)
        self.y_scale_ = np.where(targets.std(axis=0) > 0, targets.std(axis=0), 1.0)
        standard = (targets - self.y_mean_) / self.y_scale_
        scales, signal, noise, alpha = [], [], [], []
        for o in range(outputs):
            kernel = ConstantKernel(1.0, (1e-3, 1e3)) * RBF(
                np.ones(d) if self.ard else 1.0, (1e-2, 1e2)
            ) + WhiteKernel(1e-2, (1e-8, 1.0))
            gp = GaussianProcessRegressor(
                kernel,
                normalize_y=False,
                n_restarts_optimizer=self.n_restarts,
                random_state=self.random_state,
            ).fit(x, standard[:, o])
            k = gp.kernel_
            scales.append(np.broadcast_to(k.k1.k2.length_scale, (d,)))
            signal.append(k.k1.k1.constant_value)
            noise.append(k.k2.noise_level)
            alpha.append(gp.alpha_)
        self.x_train_ = x
        self.length_scales_ = np.array(scales)  # (outputs, d)
        self.signal_ = np.array(signal)
        self.noise_ = np.array(noise)
        self.alpha_ = np.array(alpha).T  # (M, outputs)
        self.n_outputs_ = outputs
        self._set_online_terms()

    def predict(self, X: ArrayLike) -> Array:
        """Posterior mean, shape (M, O) for X (M, d), or (O,) for one input (d,)."""
        x = _check_predict(self, X)
        z = np.atleast_2d(x)
        out = np.empty((len(z), self.n_outputs_))
        for o in range(self.n_outputs_):
            diff = (z[:, None, :] - self.x_train_[None]) / self.length_scales_[o]
            k = self.signal_[o] * np.exp(-0.5 * np.einsum("qmd,qmd->qm", diff, diff))
            out[:, o] = k @ self.alpha_[:, o]
        out = out * self.y_scale_ + self.y_mean_
        return out[0] if x.ndim == 1 else out

    def _set_online_terms(self) -> None:
        """online_terms_, C-contiguous: the training inputs transposed (d, M), 1 / l^2 per input
        and output (d, O), the training inputs' scaled squared norms / 2 (O, M) and the dual
        coefficients times signal variance and output scale (O, M)."""
        inv_sq = (1.0 / self.length_scales_**2).T
        self.online_terms_ = tuple(
            kernel_array(a, dtype=float)
            for a in (
                self.x_train_.T,
                inv_sq,
                (0.5 * (self.x_train_**2) @ inv_sq).T,
                (self.alpha_ * self.signal_ * self.y_scale_).T,
            )
        )

    def predict_one(self, x: Array) -> Array:
        """Online path: one validated input (d,) -> outputs (O,); two compiled loops around
        numpy's vectorised exp, no scikit-learn."""
        from excite.learning._kernels import se_exponents, weighted_sums

        x_train_t, inv_sq, half_norms, weights = self.online_terms_
        k = se_exponents(kernel_array(x, dtype=float), x_train_t, inv_sq, half_norms)
        np.exp(k, out=k)
        return weighted_sums(weights, k, self.y_mean_)

    _ARRAYS = ("x_train", "length_scales", "signal", "noise", "alpha", "y_mean", "y_scale")

    def _restore(self) -> None:
        self.n_features_in_, self.n_outputs_ = self.x_train_.shape[1], self.alpha_.shape[1]
        self._set_online_terms()


class NearestNeighbours(_MultiOutput, RegressorMixin, BaseEstimator):
    """A library of solved designs: ``predict`` returns the nearest neighbour's amplitudes,
    ``candidates`` the k nearest, found in a k-d tree (built by scipy's cKDTree, walked by a compiled search: O(log M)
    per query, ~2 us).
    period: None for the Euclidean distance in the inputs, or a period (e.g. 2 pi for joint
    angles, rad) in every input: the distance on the torus, so q and q + 2 pi are the same."""

    def __init__(self, k: int = 8, period: float | None = None) -> None:
        self.k = k
        self.period = period

    def _fit(self, x: Array, targets: Array) -> None:
        """Store the designs and index them."""
        self.x_train_ = x
        self.y_train_ = targets
        self.n_outputs_ = targets.shape[1]
        self._index()

    def _index(self) -> None:
        """Build the k-d tree (scipy's cKDTree) and keep its nodes as arrays for the compiled
        walk (``_kernels.tree_nearest``): boxes, children, point ranges."""
        from scipy.spatial import cKDTree

        period = self.period
        if period is not None and not (np.isfinite(period) and period > 0):
            raise ValueError(f"period must be positive and finite, or None, got {period!r}")
        points = kernel_array(self._wrap(self.x_train_))
        tree = cKDTree(points, boxsize=period)
        nodes, children = [tree.tree], []
        for node in nodes:  # breadth first: the list grows while it is walked
            if node.lesser is None:
                children.append((-1, -1))
            else:
                children.append((len(nodes), len(nodes) + 1))
                nodes += [node.lesser, node.greater]
        order = np.asarray(tree.indices, dtype=np.intp)
        ranges = np.array([(n.start_idx, n.end_idx) for n in nodes], dtype=np.intp)
        lo, hi = np.zeros((len(nodes), points.shape[1])), np.zeros((len(nodes), points.shape[1]))
        for j, (start, end) in enumerate(ranges):
            if end > start:
                inside = points[order[start:end]]
                lo[j], hi[j] = inside.min(axis=0), inside.max(axis=0)
        self._tree = (points, order, lo, hi, np.array(children, dtype=np.intp), ranges)

    def _wrap(self, x: Array) -> Array:
        """x into [0, period) in every input (the tree's torus)."""
        if self.period is None:
            return x
        wrapped = np.mod(x, self.period)
        return np.where(wrapped >= self.period, 0.0, wrapped)  # mod can round up to period

    def _nearest(self, z: Array, k: int) -> NDArray[np.intp]:
        """Indices of the k <= M nearest designs of each finite input z (m, d), nearest first:
        (m, k)."""
        from excite.learning._kernels import tree_nearest

        index = tree_nearest(*self._tree, kernel_array(self._wrap(z)), k, self.period or 0.0)
        return np.asarray(index, dtype=np.intp)

    def predict_one(self, x: Array) -> Array:
        """Online path: one validated input (d,) -> the nearest design (O,)."""
        return self.y_train_[self._nearest(x[None, :], 1)[0, 0]]

    def candidates(self, x: ArrayLike, k: int | None = None) -> Array:
        """The k nearest stored designs (k, outputs) for one input x (d,), nearest first."""
        if not hasattr(self, "x_train_"):
            raise NotFittedError("NearestNeighbours is not fitted yet; call fit first")
        z = np.asarray(x, dtype=float)
        if z.shape != (self.n_features_in_,) or not np.all(np.isfinite(z)):
            raise ValueError(
                f"x must be finite with shape ({self.n_features_in_},), got shape {z.shape}"
            )
        k = min(k or self.k, len(self.x_train_))
        return self.y_train_[self._nearest(z[None, :], k)[0]]

    def predict(self, X: ArrayLike) -> Array:
        """Nearest designs, shape (M, O) for X (M, d), or (O,) for one input (d,)."""
        x = _check_predict(self, X)
        out = self.y_train_[self._nearest(np.atleast_2d(x), 1)[:, 0]]
        return out[0] if x.ndim == 1 else out

    _ARRAYS = ("x_train", "y_train")

    def _restore(self) -> None:
        self.n_features_in_, self.n_outputs_ = self.x_train_.shape[1], self.y_train_.shape[1]
        self._index()


MODELS: dict[str, type[CubicPolynomial | GaussianProcess | NearestNeighbours]] = {
    "poly": CubicPolynomial,
    "gp": GaussianProcess,
    "knn": NearestNeighbours,
}
