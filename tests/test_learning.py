"""Learning q0 -> amplitudes and the online planner (``excite.learning``, ``excite train | plan |
evaluate``).

- the three regressors against scikit-learn's estimator checks (``parametrize_with_checks``; the
  checks that fail by design are listed in ``EXPECTED_FAILED_CHECKS`` with the reason) and a
  curated contract subset; what each model must fit; to_arrays / from_arrays and predict_one;
- which joints are model inputs (joint 1 dropped only when its axis is vertical);
- the portable model file: round trip, and refusal of another robot, a newer format, damaged,
  missing and pickled files, all as ModelFileError;
- the planner's promise: every trajectory satisfies (14)-(18) and its dense-grid peaks stay inside
  the bounds, for 200 q0 inside Q and 100 outside, for every model kind; a time budget never makes
  f worse; the shipped default model; input errors;
- the CLI commands around it.

Nothing here reads the committed-or-not ``data/ur5e-table1.sqlite``: a 40-instance data set (2
solver starts each, ~2-5 s) is generated once per module; models are trained on its first 32.
"""

from __future__ import annotations

import dataclasses
import json
import re
import struct
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.spatial
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import parametrize_with_checks
from threadpoolctl import threadpool_limits

from conftest import assert_feasible, rest_check
from excite._json import dumps
from excite.cli import main
from excite.dataset import PAPER_REGION, DatasetStore, generate
from excite.dataset.settings import joint_limit_region
from excite.dynamics import payload_regressor
from excite.exceptions import (
    InfeasibleLimitsError,
    InvalidValueError,
    ModelFileError,
    RobotMismatchError,
    ShapeError,
    SmallMotionWarning,
)
from excite.excitation import ExcitationObjective, SolverSettings
from excite.learning import (
    CubicPolynomial,
    GaussianProcess,
    NearestNeighbours,
    Planner,
    evaluate_on_dataset,
    input_joints,
    load_model_file,
    save_model_file,
    train,
)
from excite.robot import load_robot
from excite.testing import q0_outside_box
from excite.trajectory import (
    Amplitudes,
    Limits,
    TrajectorySpec,
    constraint_violation,
    joint_bounds,
    peak_torque_ratio,
)

N_DATA = 40
N_TRAIN = 32
KINDS = ("poly", "gp", "knn")
Q_BOX = np.pi / 4
TOL = 1e-9
Q0 = [0.1, -0.4, 0.3, 0.0, 0.2, 0.0]
Q0_TEXT = "0.1,-0.4,0.3,0,0.2,0"  # starts with a digit: argparse takes '-0.1,...' for an option
# The mechanics of learning and planning, on data and planners without collision avoidance
# (with it, most starts of the paper's box are refused or scaled: test_safety, test_clearance)
LIMITS = Limits(collisions=False)


# ------------------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    """Small dense algebra (GP fits, 40 x 40 Cholesky) is 10-40x slower with a multi-threaded
    OpenBLAS on a busy 2-core machine; one thread keeps this module fast and its timing stable."""
    with threadpool_limits(limits=1):
        yield


@pytest.fixture(scope="module")
def data_path(tmp_path_factory, ur5e) -> Path:
    path = tmp_path_factory.mktemp("learning") / "d.sqlite"
    store = generate(
        ur5e, n=N_DATA, store=path, rng=0, solver=SolverSettings(starts=2), region=PAPER_REGION,
        workers=1, limits=LIMITS,
    )  # fmt: skip
    counts = store.status_counts()
    store.close()
    assert counts == {"ok": N_DATA}, counts
    return path


@pytest.fixture(scope="module")
def data(data_path) -> dict[str, np.ndarray]:
    with DatasetStore.open(data_path) as store:
        return store.arrays()


@pytest.fixture(scope="module")
def model_files(data_path) -> dict[str, Path]:
    """One model file per kind, trained on the first N_TRAIN instances (knn: best of 8)."""
    out = {}
    for kind in KINDS:
        path = data_path.parent / f"{kind}.excite"
        train(data_path, kind, out=path, n_train=N_TRAIN, candidates=8)
        out[kind] = path
    return out


@pytest.fixture(scope="module")
def planners(model_files) -> dict[str, Planner]:
    return {kind: Planner.load(path, limits=LIMITS) for kind, path in model_files.items()}


@pytest.fixture(scope="module")
def default_planner() -> Planner:
    return Planner.load()


# ------------------------------------------------------------------------------ helpers


def smooth_data(
    n: int, d: int = 5, outputs: int = 2, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, size=(n, d))
    y = np.column_stack([np.sin(x @ rng.normal(size=d)) + 0.1 * o for o in range(outputs)])
    return x, y


def check_feasible(planner: Planner, traj: Any, q0: np.ndarray, torques: bool = True) -> None:
    """(14)-(18) to TOL against joint_bounds(.., Limits()), dense-grid peaks inside the bounds,
    q(0) = q0 and dq(0) = 0 to 1e-12, positions inside the joint limits; ddq(0) = 0 and (with
    ``torques``) the torques on the 20x grid within the limits by numpy inverse dynamics, below
    the bound the planner's check reported."""
    assert_feasible(planner.robot, traj, q0, Limits(), tol=TOL, rest_tol=1e-12)
    np.testing.assert_allclose(traj.at(0.0)[2], 0.0, atol=1e-12)
    assert traj.check is not None and traj.check.ok
    if torques:
        ratio = peak_torque_ratio(planner.robot, traj, planner.limits)
        assert ratio <= traj.torque_ratio <= 1.0, (q0, ratio, traj.torque_ratio)


def exact_f(planner: Planner, q0: np.ndarray, x: np.ndarray) -> float:
    """f of amplitudes x at q0 from a fresh objective (exact SVD), independent of the planner."""
    return ExcitationObjective(planner.robot, q0, planner.spec).report(x).f


def q0_inside(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-Q_BOX, Q_BOX, size=(n, 6))


def q0_outside(n: int, seed: int) -> np.ndarray:
    """Uniform in [-2.5, 2.5]^6 (inside the UR5e's limits: +-2 pi, joint 3 +-pi) with at least
    one model input (joints 2..6) outside Q."""
    rng = np.random.default_rng(seed)
    return q0_outside_box(n, rng, Q_BOX, np.full(6, -2.5), np.full(6, 2.5))


def rewrite_npz(
    src: Path,
    dst: Path,
    meta_update: dict[str, Any] | None = None,
    drop: tuple[str, ...] = (),
    add: dict[str, np.ndarray] | None = None,
) -> None:
    """Copy a model file (npz: '__meta__' JSON string + 'a_*' arrays), changing it."""
    with np.load(src, allow_pickle=False) as z:
        meta = json.loads(str(z["__meta__"]))
        arrays = {k: np.array(z[k]) for k in z.files if k != "__meta__" and k not in drop}
    meta.update(meta_update or {})
    arrays.update(add or {})
    with dst.open("wb") as fh:
        np.savez_compressed(fh, __meta__=np.array(json.dumps(meta)), **arrays)


def run_cli(capsys, *parts: Any) -> tuple[int, str, str]:
    """main() of the arguments: each str part split at white space, any other part (a Path, a
    number) one argument; (exit code, stdout, stderr)."""
    argv = [a for p in parts for a in (p.split() if isinstance(p, str) else [str(p)])]
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------------------ scikit-learn contract

# The one check that fails by design (verified with scikit-learn 1.9):
# - check_fit2d_predict1d: predict accepts a 1-d x of n_features_in_ values as one sample (a
#   convenience for a single q0), where scikit-learn wants a "Reshape your data" ValueError.
EXPECTED_FAILED_CHECKS = {
    "check_fit2d_predict1d": "predict accepts a 1-d x as a single sample by design",
}


def _expected_failed(estimator: Any) -> dict[str, str]:
    return dict(EXPECTED_FAILED_CHECKS)


@parametrize_with_checks(
    [CubicPolynomial(), GaussianProcess(), NearestNeighbours()],
    expected_failed_checks=_expected_failed,
)
@pytest.mark.slow
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


ESTIMATORS = [CubicPolynomial(degree=2, alpha=1e-6), GaussianProcess(), NearestNeighbours(k=3)]
EST_IDS = ["poly", "gp", "knn"]


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=EST_IDS)
def test_params_clone_and_fit_returns_self(estimator):
    params = estimator.get_params()
    copy = clone(estimator)
    assert copy is not estimator and copy.get_params() == params
    assert type(estimator)().set_params(**params).get_params() == params
    x, y = smooth_data(30)
    assert copy.fit(x, y) is copy
    assert copy.n_features_in_ == 5 and copy.n_outputs_ == 2
    assert clone(copy).get_params() == params
    with pytest.raises(NotFittedError):
        clone(copy).predict(x)


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=EST_IDS)
def test_not_fitted_wrong_features_nan(estimator):
    x, y = smooth_data(30)
    est = clone(estimator)
    with pytest.raises(NotFittedError):
        est.predict(x)
    with pytest.raises(NotFittedError):
        est.to_arrays()
    est.fit(x, y)
    with pytest.raises(ValueError, match=r"4 features.*expecting 5"):
        est.predict(x[:, :4])
    with pytest.raises(ValueError, match="features"):
        est.predict(np.zeros(6))
    bad = x.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        est.predict(bad)
    with pytest.raises(ValueError):
        clone(estimator).fit(bad, y)
    with pytest.raises(ValueError):
        clone(estimator).fit(x, y[:-1])


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=EST_IDS)
def test_predictions_are_deterministic(estimator):
    x, y = smooth_data(30)
    xt, _ = smooth_data(10, seed=1)
    a = clone(estimator).fit(x, y)
    b = clone(estimator).fit(x, y)
    np.testing.assert_array_equal(a.predict(xt), a.predict(xt))
    np.testing.assert_array_equal(a.predict(xt), b.predict(xt))


# ------------------------------------------------------------------------------ what each model fits


def train_and_test_inputs(
    seed: int, n: int, n_test: int, d: int, test_box: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """n training inputs uniform in [-1, 1]^d and n_test test inputs in [-test_box, test_box]^d."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, size=(n, d)), rng.uniform(-test_box, test_box, size=(n_test, d))


def test_poly_is_exact_on_a_cubic_polynomial():
    x, xt = train_and_test_inputs(3, 200, 50, 5)

    def target(z: np.ndarray) -> np.ndarray:
        a, b, c, d, e = z.T
        return np.column_stack(
            [1 + 2 * a - b * c + 0.5 * d**3 - a * b * e, e**2 * c - 3 * b + 0.25]
        )

    est = CubicPolynomial().fit(x, target(x))
    assert est.powers_.shape == (56, 5)  # all monomials of degree <= 3 in 5 inputs
    np.testing.assert_allclose(est.predict(xt), target(xt), rtol=0, atol=1e-6)


def test_gp_interpolates_a_smooth_function():
    x, xt = train_and_test_inputs(4, 40, 100, 2, test_box=0.9)

    def target(z: np.ndarray) -> np.ndarray:
        return np.column_stack(
            [np.sin(2 * z[:, 0]) * np.cos(z[:, 1]), np.cos(1.5 * z[:, 1]) + 0.3 * z[:, 0]]
        )

    for ard in (False, True):
        est = GaussianProcess(ard=ard).fit(x, target(x))
        assert est.length_scales_.shape == (2, 2)
        if not ard:
            assert np.all(est.length_scales_[:, 0] == est.length_scales_[:, 1])
        np.testing.assert_allclose(est.predict(x), target(x), rtol=0, atol=1e-3)
        np.testing.assert_allclose(est.predict(xt), target(xt), rtol=0, atol=2e-2)


def test_knn_returns_the_nearest_training_target_and_sorted_candidates():
    x, y = smooth_data(50)
    est = NearestNeighbours(k=4).fit(x, y)
    np.testing.assert_array_equal(est.predict(x), y)
    rng = np.random.default_rng(5)
    for _ in range(20):
        z = rng.uniform(-1, 1, size=5)
        order = np.argsort(((x - z) ** 2).sum(axis=1))
        np.testing.assert_array_equal(est.predict(z[None])[0], y[order[0]])
        np.testing.assert_array_equal(est.predict_one(z), y[order[0]])
        np.testing.assert_array_equal(est.candidates(z), y[order[:4]])
        for k in (1, 7):
            cand = est.candidates(z, k)
            assert cand.shape == (k, 2)
            np.testing.assert_array_equal(cand, y[order[:k]])  # nearest first
    assert est.candidates(x[0], 500).shape == (50, 2)  # k > M: all of them


def test_knn_on_the_torus_finds_the_nearest_angles_and_survives_the_file(tmp_path):
    """period=2 pi: the distance of angles (q and q + 2 pi alike), against brute force; the
    tree is rebuilt from the arrays, so a loaded model answers the same."""
    rng = np.random.default_rng(6)
    x, y = rng.uniform(-2 * np.pi, 2 * np.pi, (300, 5)), rng.normal(size=(300, 3))
    est = NearestNeighbours(k=6, period=2 * np.pi).fit(x, y)
    again = NearestNeighbours.from_arrays(est.to_arrays(), est.get_params())
    for _ in range(20):
        z = rng.uniform(-2 * np.pi, 2 * np.pi, 5)
        gap = np.abs(np.mod(x - z + np.pi, 2 * np.pi) - np.pi)
        order = np.argsort((gap**2).sum(axis=1))
        for model in (est, again):
            np.testing.assert_array_equal(model.candidates(z), y[order[:6]])
            np.testing.assert_array_equal(model.candidates(z + 2 * np.pi), y[order[:6]])
            np.testing.assert_array_equal(model.predict_one(z - 2 * np.pi), y[order[0]])
    with pytest.raises(ValueError, match="period must be positive"):
        NearestNeighbours(period=0.0).fit(x, y)


@pytest.mark.parametrize("period", [None, 2 * np.pi])
def test_knn_walks_a_deep_tree_as_brute_force_does_ties_included(period):
    """The compiled walk of the k-d tree (thousands of nodes) finds the k nearest of brute
    force, equal distances broken by the lower index (duplicated designs), at the distances
    of scipy's own query; a NaN input is refused, not answered."""
    rng = np.random.default_rng(7)
    x = rng.uniform(-4.0, 4.0, (20_000, 5))
    x[10_000:10_040] = x[:40]  # duplicates: ties at every distance
    y = np.arange(len(x), dtype=float)[:, None]
    est = NearestNeighbours(k=8, period=period).fit(x, y)
    wrapped = est._wrap(x)
    z = np.vstack([x[:40] + rng.normal(0, 0.02, (40, 5)), rng.uniform(-7, 7, (60, 5))])
    got = est._nearest(z, 8)
    distances = scipy.spatial.cKDTree(wrapped, boxsize=period).query(est._wrap(z), k=8)[0]
    for row, found, far in zip(z, got, distances, strict=True):
        gap = np.abs(wrapped - est._wrap(row))
        if period is not None:
            gap = np.minimum(gap, period - gap)
        squared = (gap**2).sum(axis=1)
        order = np.argsort(squared, kind="stable")
        np.testing.assert_array_equal(found, order[:8])
        np.testing.assert_allclose(np.sqrt(squared[found]), far, rtol=1e-12)  # scipy's too
        np.testing.assert_array_equal(est.candidates(row)[:, 0], order[:8])
    with pytest.raises(ValueError, match="finite"):
        est.candidates(np.full(5, np.nan))


def test_trained_libraries_measure_joint_angles_on_the_circle(model_files):
    trained = Planner.load(model_files["knn"]).metadata
    assert trained.params["period"] == pytest.approx(2 * np.pi)


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=EST_IDS)
def test_to_from_arrays_and_predict_one(estimator, tmp_path):
    x, y = smooth_data(40)
    xt, _ = smooth_data(15, seed=2)
    est = clone(estimator).fit(x, y)
    again = type(est).from_arrays(est.to_arrays(), est.get_params())
    np.testing.assert_array_equal(again.predict(xt), est.predict(xt))
    assert again.get_params() == est.get_params()
    # through the file format too (npz, no pickle)
    path = save_model_file(tmp_path / "m.excite", {"kind": "x"}, est.to_arrays())
    loaded = type(est).from_arrays(load_model_file(path).arrays, est.get_params())
    np.testing.assert_array_equal(loaded.predict(xt), est.predict(xt))
    for z in np.vstack([xt, x[:3]]):  # also at training points (the GP's online form cancels there)
        np.testing.assert_allclose(
            est.predict_one(z), est.predict(z[None])[0], rtol=1e-10, atol=1e-12
        )
        np.testing.assert_allclose(est.predict_one(z), est.predict(z), rtol=1e-10, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("estimator", ESTIMATORS, ids=EST_IDS)
def test_refit_with_other_sizes_equals_a_fresh_fit(estimator):
    """Fit on A, refit on B with other input and output sizes: the online path (predict_one,
    candidates) must read B's caches, not stale ones of A, and equal a model fitted on B only;
    the same after from_arrays(to_arrays())."""
    xa, ya = smooth_data(30, d=5, outputs=2, seed=0)
    xb, yb = smooth_data(25, d=3, outputs=4, seed=1)
    xt, _ = smooth_data(8, d=3, seed=2)
    est = clone(estimator).fit(xa, ya)
    est.predict_one(xa[0]), est.candidates(xa[0], 3)  # A's online caches are in use
    assert est.fit(xb, yb) is est
    assert (est.n_features_in_, est.n_outputs_) == (3, 4)
    fresh = clone(estimator).fit(xb, yb)
    loaded = type(est).from_arrays(est.to_arrays(), est.get_params())
    for z in np.vstack([xt, xb[:2]]):
        expected = fresh.predict(z)
        assert expected.shape == (4,)
        for model in (est, loaded):
            np.testing.assert_allclose(model.predict(z), expected, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(model.predict_one(z), expected, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(
                model.candidates(z, 3), fresh.candidates(z, 3), rtol=1e-10, atol=1e-12
            )
    with pytest.raises(ValueError, match=r"5 features.*expecting 3"):
        est.predict(xa[:2])  # A's input size is refused now


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=EST_IDS)
def test_candidates_shapes(estimator):
    x, y = smooth_data(6, outputs=3)
    est = clone(estimator).fit(x, y)
    z = x[0] + 0.01
    for k in (1, 2, 5, 6, 50):
        cand = est.candidates(z, k)
        if isinstance(est, NearestNeighbours):  # the k nearest designs, at most all 6
            assert cand.shape == (min(k, 6), 3)
            order = np.argsort(((x - z) ** 2).sum(axis=1))
            np.testing.assert_array_equal(cand, y[order[: min(k, 6)]])
        else:  # a regressor has one candidate: its prediction
            assert cand.shape == (1, 3)
            np.testing.assert_allclose(cand[0], est.predict(z), rtol=1e-10, atol=1e-12)
    default = est.candidates(z)
    assert default.shape == ((3, 3) if isinstance(est, NearestNeighbours) else (1, 3))  # k=3


def test_degree_zero_polynomial_predicts_the_mean():
    x, y = smooth_data(30)
    est = CubicPolynomial(degree=0, alpha=0.0).fit(x, y)
    np.testing.assert_allclose(est.predict(x[:3]), np.tile(y.mean(axis=0), (3, 1)), rtol=1e-12)
    np.testing.assert_allclose(est.predict_one(x[0]), y.mean(axis=0), rtol=1e-12)


@pytest.mark.slow
def test_gp_online_prediction_matches_scikit_learn():
    """predict_one (compiled loops around numpy's exp) against scikit-learn's own prediction
    with the fitted hyperparameters."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

    x, y = smooth_data(60, outputs=3)
    xt, _ = smooth_data(20, seed=7)
    for ard in (False, True):
        est = GaussianProcess(ard=ard).fit(x, y)
        for o in range(3):
            kernel = ConstantKernel(est.signal_[o]) * RBF(est.length_scales_[o]) + WhiteKernel(
                est.noise_[o]
            )
            gp = GaussianProcessRegressor(kernel, optimizer=None).fit(
                x, (y[:, o] - est.y_mean_[o]) / est.y_scale_[o]
            )
            expected = gp.predict(xt) * est.y_scale_[o] + est.y_mean_[o]
            got = np.array([est.predict_one(z)[o] for z in xt])
            np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


# ------------------------------------------------------------------------------ input joints


def test_input_joints_drop_a_vertical_first_axis(ur5e):
    assert ur5e.first_axis_vertical
    assert input_joints(ur5e) == [1, 2, 3, 4, 5]


def test_input_joints_keep_a_tilted_first_axis(ur5e):
    placements = np.array(ur5e.placements)
    c, s = np.cos(0.3), np.sin(0.3)
    placements[0, :3, :3] = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ placements[0, :3, :3]
    tilted = dataclasses.replace(ur5e, placements=placements)
    assert not tilted.first_axis_vertical
    assert tilted.content_hash != ur5e.content_hash
    assert input_joints(tilted) == [0, 1, 2, 3, 4, 5]


# ------------------------------------------------------------------------------ model files


@pytest.mark.parametrize("kind", KINDS)
def test_train_save_load_round_trip(kind, data_path, data, model_files, planners, ur5e):
    trained = train(data_path, kind, n_train=N_TRAIN)
    est, meta = trained.estimator, trained.metadata
    planner = planners[kind]
    assert planner.robot.name == "ur5e"
    saved = {
        k: v for k, v in planner.metadata.to_meta().items() if k not in ("created", "candidates")
    }
    assert saved == {k: v for k, v in meta.to_meta().items() if k not in ("created", "candidates")}
    assert meta.n_train == N_TRAIN
    assert meta.input_joints == (1, 2, 3, 4, 5)
    assert meta.dataset.robot_hash == ur5e.content_hash
    assert meta.dataset.region == ((-Q_BOX, Q_BOX),) * 6
    assert planner.metadata.candidates == (8 if kind == "knn" else 1)
    features = data["q0"][:, 1:]
    np.testing.assert_array_equal(planner.estimator.predict(features), est.predict(features))
    if kind == "knn":  # the training targets themselves
        np.testing.assert_array_equal(
            planner.estimator.predict(features[:N_TRAIN]), data["amplitudes"][:N_TRAIN]
        )


@pytest.mark.slow
def test_several_data_sets_of_one_problem_make_one_library(data_path, ur5e, tmp_path, capsys):
    """Data sets drawn in other regions or with other seeds (e.g. on several machines) train one
    model on all their designs, whose region is their hull; another problem is refused."""
    other = tmp_path / "other.sqlite"
    settings = SolverSettings(starts=2)
    generate(
        ur5e, 4, other, 7, solver=settings, region=(0.8, 1.2), workers=1, limits=LIMITS
    ).close()
    path = tmp_path / "both.excite"
    train([data_path, other], kind="knn", out=path)
    planner = Planner.load(path)
    assert planner.metadata.n_train == N_DATA + 4
    assert planner.metadata.dataset_file == f"{data_path.name} + other.sqlite"
    np.testing.assert_array_equal(planner.region, [[-np.pi / 4, 1.2]] * 6)
    with DatasetStore.open(other) as store:
        rows = store.arrays()
    near = planner.estimator.candidates(rows["q0"][0][planner.inputs], 1)[0]
    np.testing.assert_array_equal(near, rows["amplitudes"][0])  # its designs are in the library
    assert train([data_path], kind="knn").metadata.n_train == N_DATA  # a list of one: as one
    with pytest.raises(InvalidValueError, match="the same data set is given twice"):
        train([data_path, data_path])
    with pytest.raises(InvalidValueError, match="n_train applies to one data set"):
        train([data_path, other], n_train=10)
    per_joint = tmp_path / "per-joint.sqlite"
    pj = SolverSettings(starts=1, per_joint=True)
    generate(
        ur5e, 2, per_joint, 0, solver=pj, region=PAPER_REGION, workers=1, limits=LIMITS
    ).close()
    with pytest.raises(
        InvalidValueError, match=r"per-joint.sqlite poses another problem.*per_joint"
    ):
        train([data_path, per_joint])
    with pytest.raises(InvalidValueError, match="no data set"):
        train([])
    code, out, _ = run_cli(capsys, "train", data_path, other, "--out", tmp_path / "cli.excite")
    assert code == 0 and f"trained knn on {N_DATA + 4} designs" in out
    code, _, err = run_cli(capsys, "train", data_path, per_joint, "--out", tmp_path / "x.excite")
    assert code == 2 and "poses another problem" in err and "Traceback" not in err


def test_model_file_for_another_robot_is_refused(model_files):
    with pytest.raises(RobotMismatchError, match=r"'ur5e'.*'puma560'"):
        Planner.load(model_files["poly"], robot=load_robot("puma560"))


def test_newer_format_version_is_refused(model_files, tmp_path):
    path = tmp_path / "v99.excite"
    rewrite_npz(model_files["poly"], path, {"format_version": 99})
    with pytest.raises(ModelFileError, match=r"version 99.*upgrade excite"):
        Planner.load(path)
    rewrite_npz(model_files["poly"], path, {"format": "something-else"})
    with pytest.raises(ModelFileError, match="not an excite model file"):
        load_model_file(path)


def test_missing_array_or_unknown_kind_is_refused(model_files, tmp_path):
    path = tmp_path / "m.excite"
    rewrite_npz(model_files["gp"], path, drop=("a_alpha",))
    with pytest.raises(ModelFileError, match="damaged: missing 'alpha'"):
        Planner.load(path)
    rewrite_npz(model_files["gp"], path, {"kind": "forest"})
    with pytest.raises(ModelFileError, match="unknown model 'forest'"):
        Planner.load(path)


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        Planner.load(tmp_path / "nope.excite")
    with pytest.raises(ModelFileError, match="is a folder, not a file"):
        load_model_file(tmp_path)


def _corrupt(src: bytes, how: str) -> bytes:
    rng = np.random.default_rng(7)
    if how == "empty":
        return b""
    if how == "truncated-half":
        return src[: len(src) // 2]
    if how == "truncated-tail":
        return src[:-10]
    if how == "random-bytes":
        return rng.integers(0, 256, size=len(src), dtype=np.uint8).tobytes()
    if how == "text":
        return b"this is not a model file\n" * 20
    raise AssertionError(how)


@pytest.mark.parametrize(
    "how", ["empty", "truncated-half", "truncated-tail", "random-bytes", "text"]
)
def test_damaged_file_is_refused(model_files, tmp_path, how):
    path = tmp_path / "bad.excite"
    path.write_bytes(_corrupt(model_files["knn"].read_bytes(), how))
    with pytest.raises(ModelFileError, match="is not a readable excite model file"):
        Planner.load(path)


def test_npz_without_meta_or_with_bad_json_is_refused(tmp_path):
    path = tmp_path / "plain.excite"
    with path.open("wb") as fh:
        np.savez(fh, x=np.arange(3.0))
    with pytest.raises(ModelFileError, match="not a readable excite model file"):
        load_model_file(path)
    with path.open("wb") as fh:
        np.savez(fh, __meta__=np.array("{not json"))
    with pytest.raises(ModelFileError, match="not a readable excite model file"):
        load_model_file(path)


def _reference_file(tmp_path: Path) -> tuple[Path, bytes, zipfile.ZipInfo]:
    """A model file with fixed content (so its compressed bytes do not depend on training)."""
    x = np.linspace(0.0, 1.0, 600).reshape(120, 5)
    path = save_model_file(
        tmp_path / "ref.excite",
        {"kind": "knn", "params": {"k": 1}},
        {"x_train": x, "y_train": np.cos(x @ np.ones((5, 6)))},
    )
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("a_x_train.npy")
    return path, path.read_bytes(), info


def _member_data_offset(raw: bytes, info: zipfile.ZipInfo) -> int:
    off = info.header_offset
    name_len, extra_len = struct.unpack("<HH", raw[off + 26 : off + 30])
    return off + 30 + name_len + extra_len


def test_flipped_bytes_fail_the_crc(model_files, tmp_path):
    # an uncompressed (stored) archive: any flipped data byte is caught by the CRC-32
    path = tmp_path / "stored.excite"
    with np.load(model_files["knn"], allow_pickle=False) as z:
        arrays = {k: np.array(z[k]) for k in z.files}
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    Planner.load(path)  # intact: loads
    raw = path.read_bytes()
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("a_y_train.npy")
    assert info.compress_type == zipfile.ZIP_STORED
    bad = bytearray(raw)
    at = _member_data_offset(raw, info) + info.compress_size // 2
    bad[at] ^= 0xFF
    path.write_bytes(bytes(bad))
    with pytest.raises(ModelFileError, match=r"not a readable excite model file.*CRC"):
        Planner.load(path)


# zlib.error (a damaged deflate stream) and NotImplementedError (a damaged zip header naming an
# unknown compression method) used to escape load_model_file; about 40 % of random byte flips in
# a model file hit one of them.
def test_damaged_deflate_stream_is_refused(tmp_path):
    path, raw, info = _reference_file(tmp_path)
    bad = bytearray(raw)
    bad[_member_data_offset(raw, info)] = 0xFF  # deflate block type 3: reserved, invalid
    path.write_bytes(bytes(bad))
    with pytest.raises(ModelFileError, match="not a readable excite model file"):
        load_model_file(path)


def test_damaged_compression_method_is_refused(tmp_path):
    path, raw, _ = _reference_file(tmp_path)
    first = raw.find(b"PK\x01\x02")  # the first central-directory entry
    assert first > 0
    bad = bytearray(raw)
    bad[first + 10 : first + 12] = struct.pack("<H", 99)  # its compression method := 99 (unknown)
    path.write_bytes(bytes(bad))
    with pytest.raises(ModelFileError, match="not a readable excite model file"):
        load_model_file(path)


def test_random_byte_flips_give_model_file_error_or_an_intact_load(model_files, tmp_path):
    raw = model_files["poly"].read_bytes()
    rng = np.random.default_rng(8)
    path = tmp_path / "flipped.excite"
    refused = 0
    for _ in range(200):
        bad = bytearray(raw)
        for at in rng.integers(0, len(raw), size=rng.integers(1, 20)):
            bad[at] = rng.integers(0, 256)
        path.write_bytes(bytes(bad))
        try:
            Planner.load(path)
        except ModelFileError:
            refused += 1
    assert refused > 150  # nearly every flip is detected; none raises anything else


def test_loading_never_unpickles(model_files, tmp_path, monkeypatch):
    # a file holding an object array (which only pickle could load) is refused ...
    path = tmp_path / "obj.excite"
    rewrite_npz(
        model_files["knn"], path, add={"a_x_train": np.array([{"evil": 1}, None], dtype=object)}
    )
    with pytest.raises(ModelFileError, match="not a readable excite model file"):
        Planner.load(path)
    # ... and every np.load call made while loading refuses pickles
    calls: list[dict[str, Any]] = []
    real_load = np.load

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(kwargs)
        return real_load(*args, **kwargs)

    monkeypatch.setattr(np, "load", spy)
    Planner.load(model_files["knn"])
    with pytest.raises(ModelFileError):
        Planner.load(path)
    assert calls and all(c.get("allow_pickle") is False for c in calls), calls


# ------------------------------------------------------------------------------ planner feasibility


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_planner_is_always_feasible(kind, planners):
    planner = planners[kind]
    assert planner.limits.to_dict() == LIMITS.to_dict()
    inside, outside = q0_inside(100, seed=11), q0_outside(50, seed=12)
    for i, q0 in enumerate(np.vstack([inside, outside])):
        traj = planner.plan(q0)
        check_feasible(planner, traj, q0)
        assert traj.in_training_region == (i < len(inside)), q0
        assert traj.refined_steps == 0
        assert np.isfinite(traj.f) and traj.f > 1
        if kind != "knn":  # plan = predict + Remark 2 (knn: best of 8 instead of the nearest),
            # scaled down when that fails the dense check
            scales = np.ones(6) if traj.joint_scales is None else traj.joint_scales
            if planner.feasible.per_joint:  # each joint's motion by its own factor
                expected = planner.feasible.scale_joints(planner.predict(q0), scales)
            else:
                assert np.all(scales == scales[0])
                expected = planner.predict(q0) * scales[0]
            np.testing.assert_allclose(expected, traj.amplitudes.vector, rtol=1e-12, atol=0)
            assert (traj.scaled < 1.0) == ("to pass the check" in traj.method)
        # the budget path: never worse than the plain prediction, feasible too
        f_plain = exact_f(planner, q0, traj.amplitudes.vector)
        assert traj.f == pytest.approx(f_plain, rel=1e-9)
        refined = planner.plan(q0, budget_ms=5)
        check_feasible(planner, refined, q0)
        assert refined.in_training_region == traj.in_training_region
        f_refined = exact_f(planner, q0, refined.amplitudes.vector)
        assert refined.f == pytest.approx(f_refined, rel=1e-9)
        assert f_refined <= f_plain * (1 + 1e-9), (q0, f_refined, f_plain)
        assert "correction steps" in refined.method


def test_joint_one_is_not_an_input_for_the_training_region(planners):
    q0 = np.array([2.0, 0.1, -0.2, 0.3, 0.0, 0.5])  # only joint 1 outside Q
    for planner in planners.values():
        traj = planner.plan(q0)
        assert traj.in_training_region
        check_feasible(planner, traj, q0)
        assert not planner.plan(q0 + np.array([0, 1.0, 0, 0, 0, 0])).in_training_region


def test_knn_keeps_the_best_safe_candidate(planners, data):
    planner = planners["knn"]
    for q0 in q0_inside(10, seed=13):
        traj = planner.plan(q0)
        assert traj.method.startswith("best of 8 neighbours")
        cands = planner.estimator.candidates(q0[1:], 8)
        problem = planner.problem(q0)
        xs = [problem.project(c) for c in cands]
        fs = [exact_f(planner, q0, x) for x, c in zip(xs, cands, strict=True)]
        safe = [f for f, x in zip(fs, xs, strict=True) if problem.check(x, exact=True).ok]
        assert traj.f == pytest.approx(min(safe), rel=1e-9)


def test_plan_result_trajectory_helpers(planners):
    traj = planners["gp"].plan(np.array(Q0))
    q, dq, ddq = traj.samples()
    assert q.shape == dq.shape == ddq.shape == (100, 6)
    t, q, dq, ddq = traj.resample(100)
    assert t.shape == (401,) and q.shape == (401, 6)
    np.testing.assert_allclose(q[-1], Q0, atol=1e-12)  # periodic: back at q0 after 4 s
    assert traj.elapsed_s > 0 and traj.method == "gp prediction"
    assert traj.criterion == "paper" and traj.f_label == f"f = {traj.f:.6g}"


@pytest.mark.parametrize("check_ms", [0.0, 1.5])
def test_budget_is_kept_on_a_clock_driven_by_the_evaluations(planners, monkeypatch, check_ms):
    """On a fake clock that moves only when f (or f and its gradient) is evaluated, 0.4 ms per
    trajectory, and (second case) when a trajectory is checked, 1.5 ms each, plan(budget_ms=10)
    never ends past the budget: the planner reads the clock before every evaluation, and ends
    the correction early enough for the check of its result. (On real clocks this machine adds
    its own stalls: see BENCHMARKS.md.)"""
    import excite.learning.planner as planner_module
    from excite.excitation.problem import ExcitationProblem

    now = [0.0]
    cost = 0.4e-3
    monkeypatch.setattr(planner_module, "_clock", lambda: now[0])

    def costly(method, per_row=False, seconds=cost):
        def wrapped(self, x, *args, **kwargs):
            now[0] += seconds * (len(x) if per_row else 1)
            return method(self, x, *args, **kwargs)

        return wrapped

    monkeypatch.setattr(ExcitationObjective, "value", costly(ExcitationObjective.value))
    monkeypatch.setattr(ExcitationObjective, "values", costly(ExcitationObjective.values, True))
    monkeypatch.setattr(ExcitationProblem, "fun", costly(ExcitationProblem.fun))
    check = costly(ExcitationProblem.check, seconds=check_ms * 1e-3)
    monkeypatch.setattr(ExcitationProblem, "check", check)
    used, steps = [], 0
    for kind, planner in planners.items():
        for q0 in q0_inside(5, seed=11):
            now[0] = 0.0
            traj = planner.plan(q0, budget_ms=10)
            assert now[0] <= 10e-3 + 1e-12, (kind, now[0], traj.method)
            assert traj.elapsed_s == now[0]
            used.append(now[0])
            steps += traj.refined_steps
    assert max(used) >= 8e-3 and steps > 0  # the budget was spent on corrections, not skipped


def test_refine_outside_uses_a_budget(planners):
    q0 = q0_outside(1, seed=14)[0]
    traj = planners["poly"].plan(q0, refine_outside=True)
    assert not traj.in_training_region and "correction steps" in traj.method
    check_feasible(planners["poly"], traj, q0)
    assert (
        "correction" not in planners["poly"].plan(q0_inside(1, 15)[0], refine_outside=True).method
    )


# ------------------------------------------------------------------------------ shipped default model


@pytest.mark.slow
def test_default_model_loads_and_plans_feasibly(default_planner, ur5e):
    assert default_planner.robot.name == "ur5e"
    assert default_planner.robot.content_hash == ur5e.content_hash
    assert default_planner.metadata.kind in KINDS
    solver = default_planner.metadata.dataset.solver  # designed for identification (its README)
    assert solver.per_joint and solver.criterion == "friction"
    label = default_planner.plan(default_planner.random_start(0)).f_label  # f < 0: say what
    limits = default_planner.metadata.dataset.limits
    np.testing.assert_allclose(default_planner.region, joint_limit_region(ur5e, limits))
    assert label.startswith("f = -") and label.endswith("(criterion 'friction')")
    ok = rest_check(ur5e)  # the shipped model avoids collisions: starts clear of them
    for q0 in [q for q in np.vstack([q0_inside(60, seed=21), q0_outside(40, seed=22)]) if ok(q)]:
        traj = default_planner.plan(q0)
        check_feasible(default_planner, traj, q0)
        assert np.isfinite(traj.f)
        # the shipped model covers the whole usable range (joint 3 to +-(pi - q-bar))
        assert traj.in_training_region == bool(abs(q0[2]) <= np.pi - Q_BOX)
        x = default_planner.predict(q0)
        assert (
            constraint_violation(
                default_planner.feasible.amplitudes(x),
                default_planner.spec,
                joint_bounds(ur5e, q0, Limits()),
            )
            <= TOL
        )


@pytest.mark.parametrize(
    "q0, error, match",
    [
        (np.zeros(5), ShapeError, r"shape \(6,\).*got \(5,\)"),
        (np.zeros((1, 6)), ShapeError, r"shape \(6,\).*got \(1, 6\)"),
        ([0.0, 0.0, np.nan, 0.0, 0.0, 0.0], InvalidValueError, "NaN"),
        ([0.0, 0.0, np.inf, 0.0, 0.0, 0.0], InvalidValueError, "NaN or inf"),
        ("abc", InvalidValueError, "numeric"),
        (
            [0.0, 0.0, 3.2, 0.0, 0.0, 0.0],
            InfeasibleLimitsError,
            r"q0\[2\] = 3.2 is outside joint 'joint3'",
        ),
        (
            [7.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            InfeasibleLimitsError,
            r"q0\[0\] = 7 is outside joint 'joint1'",
        ),
        ([0.0, 0.0, np.pi, 0.0, 0.0, 0.0], InfeasibleLimitsError, "no room to move"),
    ],
    ids=["short", "2d", "nan", "inf", "text", "joint3-limit", "joint1-limit", "at-limit"],
)
def test_bad_q0_raises_clear_errors(default_planner, q0, error, match):
    with pytest.raises(error, match=match):
        default_planner.plan(q0)
    with pytest.raises(error, match=match):
        default_planner.predict(q0)


# ------------------------------------------------------------------------------ evaluation


@pytest.mark.slow
def test_evaluate_on_dataset_is_plan_against_the_stored_designs(planners, data_path, data):
    planner = planners["knn"]
    result = evaluate_on_dataset(planner, data_path, from_index=N_TRAIN)
    test_q0, test_f = data["q0"][N_TRAIN:], data["f"][N_TRAIN:]
    assert data["idx"][N_TRAIN:].tolist() == list(range(N_TRAIN, N_DATA))
    ratio = np.array([planner.plan(q0).f / f for q0, f in zip(test_q0, test_f, strict=True)])
    np.testing.assert_array_equal(result.ratio, ratio)  # plan() without a budget is deterministic
    assert np.all(ratio > 0.5) and np.all(ratio < 2.0)  # near the solver's f, either side
    assert result.feasible.dtype == bool and result.feasible.tolist() == [True] * len(ratio)
    assert result.latency_s.shape == ratio.shape and np.all(result.latency_s > 0)
    torque = [peak_torque_ratio(planner.robot, planner.plan(q0), planner.limits) for q0 in test_q0]
    np.testing.assert_allclose(result.torque_ratio, torque, rtol=1e-12)  # exact, 20x grid
    assert np.all(result.torque_ratio <= 1.0)
    summary = result.summary()
    latency_us = result.latency_s * 1e6
    assert summary == {
        "n": N_DATA - N_TRAIN,
        "ratio_median": float(np.median(ratio)),
        "ratio_p90": float(np.percentile(ratio, 90)),
        "ratio_max": float(ratio.max()),
        "feasible": N_DATA - N_TRAIN,
        "torque_ratio_max": float(result.torque_ratio.max()),
        "latency_p50_us": float(np.percentile(latency_us, 50)),
        "latency_p99_us": float(np.percentile(latency_us, 99)),
    }
    assert json.loads(dumps(summary)) == summary
    # an open store gives the same and is left open; from_index=0 takes every design
    with DatasetStore.open(data_path) as store:
        again = evaluate_on_dataset(planner, store, from_index=N_TRAIN)
        assert evaluate_on_dataset(planner, store).ratio.shape == (N_DATA,)
        assert store.count() == N_DATA
    np.testing.assert_array_equal(again.ratio, ratio)


def test_evaluate_on_dataset_with_a_budget_is_never_worse(planners, data_path):
    planner = planners["poly"]
    plain = evaluate_on_dataset(planner, data_path, from_index=N_DATA - 3)
    refined = evaluate_on_dataset(planner, data_path, from_index=N_DATA - 3, budget_ms=5)
    assert refined.ratio.shape == (3,) and refined.feasible.all()
    assert np.all(refined.ratio <= plain.ratio * (1 + 1e-9))
    with pytest.raises(InvalidValueError, match=f"no solved instances with index >= {N_DATA}"):
        evaluate_on_dataset(planner, data_path, from_index=N_DATA)


def test_relative_f_is_a_ratio_above_one_when_worse_for_every_criterion():
    from excite.excitation.objective import relative_f

    assert relative_f(3.0, 2.0, "paper") == pytest.approx(1.5)
    assert relative_f(2.0, 2.0, "cond") == 1.0
    # -log det criteria are negative: the inverse D-efficiency, information per parameter
    worse = -140.0 + 10 * np.log(1.25)
    for criterion in ("logdet", "noise", "friction"):
        assert relative_f(worse, -140.0, criterion) == pytest.approx(1.25)
        assert relative_f(-141.0, -140.0, criterion) < 1.0  # better than the reference
    np.testing.assert_allclose(relative_f([-140.0, worse], -140.0, "friction"), [1.0, 1.25])
    with pytest.raises(InvalidValueError, match="unknown criterion 'det'"):
        relative_f(1.0, 1.0, "det")


@pytest.mark.slow
def test_regressions_and_evaluation_on_a_negative_criterion(ur5e, tmp_path):
    """A data set under criterion 'friction' (f = -log det < 0): smoothing the targets had
    compared f with 1.005 f_best, which no design meets when f < 0 (train crashed), and
    evaluate's ratio f / f* was below 1 for a worse plan."""
    path = tmp_path / "friction.sqlite"
    solver = SolverSettings(starts=1, per_joint=True, criterion="friction")
    generate(ur5e, 8, path, 0, solver=solver, region=PAPER_REGION, workers=1, limits=LIMITS).close()
    for kind in ("poly", "gp"):
        train(path, kind=kind, out=tmp_path / f"{kind}.excite")
        planner = Planner.load(tmp_path / f"{kind}.excite")
        assert np.all(np.isfinite(evaluate_on_dataset(planner, path).ratio))
    train(path, kind="knn", out=tmp_path / "knn.excite")
    library = Planner.load(tmp_path / "knn.excite")
    result = evaluate_on_dataset(library, path)
    # its own design is a candidate at distance 0: no plan is worse (an inverted ratio, f / f*,
    # would be above 1 for a better plan); a neighbour's design may do better than a 1-start one
    assert np.all(result.ratio <= 1.0 + 1e-9) and np.all(result.ratio > 0.5)
    with DatasetStore.open(path) as store:
        rows = store.arrays()
    same = library.with_limits(dataclasses.replace(library.limits, collisions=False))
    f = np.array([same.plan(q0).f for q0 in rows["q0"]])
    np.testing.assert_allclose(result.ratio, np.exp((f - rows["f"]) / 10), rtol=1e-12)


def test_evaluate_on_a_data_set_of_another_robot_is_refused(planners, puma560, tmp_path):
    path = tmp_path / "puma560.sqlite"
    generate(puma560, 3, path, 0, solver=SolverSettings(starts=1), workers=1).close()
    with pytest.raises(RobotMismatchError, match=r"'ur5e'.*'puma560'|'puma560'.*'ur5e'"):
        evaluate_on_dataset(planners["poly"], path)


def test_evaluate_on_a_data_set_of_another_problem_is_refused(
    planners, model_files, ur5e, tmp_path, capsys
):
    """Other limits: the stored designs' f is not comparable with the plans' (evaluate took
    it without a word); the refusal names what differs, as train's of mixed data sets does."""
    path = tmp_path / "faster.sqlite"
    faster = Limits(collisions=False, ddq_max=3.0)
    generate(ur5e, 2, path, 0, solver=SolverSettings(starts=1), region=PAPER_REGION,
             workers=1, limits=faster).close()  # fmt: skip
    message = r"faster.sqlite poses another problem than the model's training data d.sqlite"
    with pytest.raises(InvalidValueError, match=message + r" \(they differ in limits\)"):
        evaluate_on_dataset(planners["knn"], path)
    code, _, err = run_cli(capsys, "evaluate --model", model_files["knn"], "--data", path)
    last = err.strip().splitlines()[-1]  # after the note on the model's collision settings
    assert code == 2 and last.startswith("excite evaluate: error: ") and re.search(message, last)


def test_evaluate_warns_of_training_instances_and_of_starts_outside_the_region(
    planners, model_files, data_path, ur5e, tmp_path, capsys
):
    """The model was trained on the first N_TRAIN instances of d.sqlite: a test from index
    N_TRAIN - 1 holds one of them (a warning, also from the CLI), one from N_TRAIN none; a
    data set of the same problem in a wider region holds starts the model extrapolates to."""
    planner = planners["knn"]
    with pytest.warns(UserWarning, match=rf"1 of the {N_DATA - N_TRAIN + 1} test designs of "
                      rf"d.sqlite are training instances.* from index {N_TRAIN}"):  # fmt: skip
        evaluate_on_dataset(planner, data_path, from_index=N_TRAIN - 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        evaluate_on_dataset(planner, data_path, from_index=N_TRAIN)
    code, _, err = run_cli(
        capsys, "evaluate --model", model_files["knn"], "--data", data_path,
        "--from-index", N_TRAIN - 1,
    )  # fmt: skip
    assert code == 0 and "excite evaluate: warning: 1 of the" in err, err
    wide = tmp_path / "wide.sqlite"
    generate(ur5e, 3, wide, 0, solver=SolverSettings(starts=1), region=(-1.2, 1.2),
             workers=1, limits=LIMITS).close()  # fmt: skip
    with DatasetStore.open(wide) as store:
        outside = sum(not planner.in_region(q) for q in store.arrays()["q0"])
    assert outside > 0
    with pytest.warns(UserWarning, match=f"{outside} of the 3 test starts of wide.sqlite lie "
                      "outside the model's training region") as seen:  # fmt: skip
        evaluate_on_dataset(planner, wide)
    assert not any("training instances" in str(w.message) for w in seen)


# ------------------------------------------------------------------------------ CLI


def test_cli_train_writes_a_model_file(capsys, data_path, tmp_path):
    out = tmp_path / "cli-gp.excite"
    code, text, err = run_cli(
        capsys, "train", data_path, "--model gp --ard --n-train", N_TRAIN, "--out", out
    )
    assert code == 0, err
    assert f"trained gp on {N_TRAIN} designs of ur5e" in text and "joints [2, 3, 4, 5, 6]" in text
    planner = Planner.load(out)
    assert planner.metadata.params["ard"] is True
    assert planner.estimator.length_scales_.shape == (6, 5)
    out_knn = tmp_path / "cli-knn.excite"
    assert run_cli(capsys, "train", data_path, "--candidates 3 --out", out_knn)[0] == 0
    assert Planner.load(out_knn).n_candidates == 3


def test_cli_plan_csv(capsys, model_files, tmp_path):
    csv_path = tmp_path / "traj.csv"
    code, text, err = run_cli(
        capsys,
        "plan --model",
        model_files["poly"],
        "--q0",
        Q0_TEXT,
        "--out",
        csv_path,
        "--rate 100",
    )
    assert code == 0, err
    assert f"wrote {csv_path}" in text
    # the plan printed and written is the library's plan
    plan = Planner.load(model_files["poly"]).plan(Q0)
    f_printed = float(re.search(r"f = ([0-9.]+)", text).group(1))
    assert f_printed == pytest.approx(plan.f, rel=1e-5)
    t, q, dq, ddq = plan.resample(100.0)
    np.testing.assert_allclose(
        np.loadtxt(csv_path, delimiter=",", comments="#", skiprows=2),
        np.column_stack([t, q, dq, ddq]),
        rtol=1e-9,
        atol=1e-15,
    )
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("# excite trajectory: robot ur5e, payload frame tool flange")
    header = lines[1].split(",")
    assert header == [
        "t",
        *(f"q{i}" for i in range(1, 7)),
        *(f"dq{i}" for i in range(1, 7)),
        *(f"ddq{i}" for i in range(1, 7)),
    ]
    table = np.loadtxt(csv_path, delimiter=",", skiprows=2)
    assert table.shape == (401, 19)  # t = 0, 0.01, ..., 4.0 s
    np.testing.assert_allclose(table[:, 0], np.arange(401) / 100, atol=1e-12)
    np.testing.assert_allclose(table[0, 1:7], Q0, atol=1e-9)
    np.testing.assert_allclose(table[-1, 1:7], Q0, atol=1e-8)
    np.testing.assert_allclose(table[0, 7:13], 0.0, atol=1e-9)
    assert np.all(np.abs(table[:, 13:]) <= 4.0 + 1e-8)


@pytest.mark.slow
def test_cli_plan_json_out_plot_and_json_output(capsys, model_files, tmp_path):
    json_path, png = tmp_path / "traj.json", tmp_path / "traj.png"
    code, text, err = run_cli(
        capsys,
        "plan --model",
        model_files["knn"],
        f"--q0={Q0_TEXT} --out",
        json_path,
        "--plot",
        png,
        "--json",
    )
    assert code == 0, err
    info = json.loads(text)
    assert info["robot"] == "ur5e" and info["q0"] == Q0
    assert np.isfinite(info["f"]) and info["f"] > 1
    assert info["method"].startswith("best of 8 neighbours")  # and maybe scaled to be safe
    assert info["in_training_region"] is True
    assert info["latency_ms"] > 0 and len(info["A"]) == len(info["B"]) == 3
    saved = json.loads(json_path.read_text())
    assert saved["rate_hz"] == 500 and len(saved["t"]) == 2001
    assert np.array(saved["q"]).shape == (2001, 6)
    assert saved["A"] == info["A"] and saved["joint_names"][0] == "joint1"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


SCALED_Q0 = "0.03,-0.95,1.33,2.29,-2.22,0.11"  # no design passes here at full amplitude


def test_plan_warns_when_the_motion_was_scaled_down():
    """The API says it too, as a warning a caller can filter (SmallMotionWarning); loading the
    planner (whose warm-up plans once) and a plan at full motion say nothing."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", SmallMotionWarning)
        planner = Planner.load()
        planner.plan(np.zeros(6) + np.array([0.0, -1.2, 1.0, -1.4, -1.5, 0.0]))
    q0 = np.array([float(v) for v in SCALED_Q0.split(",")])
    with pytest.warns(SmallMotionWarning, match=r"the motion of joints? [0-9, ]+ was scaled down"):
        traj = planner.plan(q0)
    assert traj.scaled < 0.5


def test_cli_plan_says_when_the_motion_was_scaled_down(capsys):
    """A plan scaled far down to pass the check is safe but may excite little: said, beside the
    method's 'scaled by', naming the joints scaled down (from this start the wrist's joints 4
    and 5; the others keep their whole motion)."""
    code, text, err = run_cli(capsys, f"plan --q0 {SCALED_Q0}")
    assert code == 0
    flat = " ".join(text.split())
    found = re.search(r"joints? ([0-9, ]+) scaled by ([0-9., ]+) to pass", flat)
    joints, factors = found[1].split(", "), [float(f) for f in found[2].split(", ")]
    small = [(j, f) for j, f in zip(joints, factors, strict=True) if f < 0.5]
    assert small and len(joints) < 6  # some joints keep their whole motion
    names, values = ", ".join(j for j, _ in small), ", ".join(f"{f:.2g}" for _, f in small)
    plural = "s" if len(small) > 1 else ""
    said = " ".join(err.split())  # a warning: on stderr, as the command's line
    assert (
        f"excite plan: warning: the motion of joint{plural} {names} was scaled down to {values} of"
        in said
    )
    code, text, _ = run_cli(capsys, f"plan --q0 {SCALED_Q0} --json")
    info = json.loads(text)
    assert len(info["joint_scales"]) == 6 and info["scaled"] == min(info["joint_scales"])
    assert sorted(float(f"{f:.3g}") for f in info["joint_scales"] if f < 1) == sorted(factors)
    code, text, _ = run_cli(capsys, "plan --q0 0.1,-0.4,0.3,0,0.2,0 --json")
    info = json.loads(text)
    assert code == 0 and info["scaled"] == 1.0 and info["joint_scales"] is None


@pytest.mark.parametrize("n_train", [0, 1, -1, 2.5, True])
def test_an_unusable_n_train_is_refused_by_name(data_path, n_train):
    """--n-train 0 read 'has only 0 solved instances', -1 the same: the cut-off was the cause."""
    with pytest.raises(InvalidValueError, match=r"n_train \(--n-train\) must be an integer"):
        train(data_path, "knn", n_train=n_train)


def test_an_n_train_beyond_the_data_set_warns(data_path):
    """It trained on all instances without a word, leaving none to test on."""
    with pytest.warns(UserWarning, match=f"n_train = 100, but d.sqlite holds {N_DATA} instances"):
        trained = train(data_path, "knn", n_train=100)
    assert trained.metadata.n_train == N_DATA


NEAR_THE_FLOOR = "-2.32,0.09,-1.18,-0.99,1.99,-0.64"  # see test_design
PAPER_LIBRARY = Path(__file__).parent / "data" / "ur5e-knn-paper-2000.excite"


def test_a_plan_that_hardly_excites_the_payload_says_so(capsys):
    """Shared amplitudes near the floor (the paper's library, scaled far down to keep the
    clearance) hardly excite some parameters: plan --json gives cond(Y_L), the command warns
    with the cure; the shipped model's per-joint plan from the same start is well excited."""
    q0 = np.array([float(v) for v in NEAR_THE_FLOOR.split(",")])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SmallMotionWarning)
        shared = Planner.load(PAPER_LIBRARY).plan(q0)
        per_joint = Planner.load().plan(q0)
    q, dq, ddq = shared.samples()
    y = payload_regressor(shared._objective.model, q, dq, ddq, reference=True)
    assert shared.regressor_cond == pytest.approx(np.linalg.cond(y), rel=1e-8)
    assert shared.regressor_cond > 1000 and "per-joint designs" in shared.excitation_note
    assert per_joint.regressor_cond < 20 and per_joint.excitation_note is None
    code, text, err = run_cli(capsys, f"plan --model {PAPER_LIBRARY} --q0 {NEAR_THE_FLOOR} --json")
    assert code == 0 and json.loads(text)["regressor_cond"] == pytest.approx(shared.regressor_cond)
    (line,) = [x for x in err.splitlines() if "cond(Y_L)" in x]
    assert line.startswith("excite plan: warning: cond(Y_L) = ")
    code, text, err = run_cli(capsys, f"plan --q0 {NEAR_THE_FLOOR}")
    assert code == 0 and "cond(Y_L)" not in err and "cond(Y_L) = " in text


def test_cli_plan_default_model_and_budget(capsys):
    # joint 3 beyond the region's 3 pi / 4 (the shipped model covers the rest of the range)
    code, text, err = run_cli(capsys, "plan --q0 0.1,-1.5,2.45,-1,0.2,0 --budget-ms 5 --json")
    assert code == 0, err
    info = json.loads(text)
    assert info["in_training_region"] is False and info["criterion"] == "friction"
    assert "correction steps" in info["method"]
    q0 = np.array([0.1, -1.5, 2.45, -1.0, 0.2, 0.0])
    assert info["q0"] == q0.tolist()
    amplitudes = Amplitudes(np.array(info["A"]), np.array(info["B"]))
    ur5e = load_robot("ur5e")
    assert (
        constraint_violation(amplitudes, TrajectorySpec(), joint_bounds(ur5e, q0, Limits())) <= TOL
    )
    # the f reported is the f of the amplitudes reported (under the model's criterion), and no
    # worse than the plain prediction
    planner = Planner.load()
    assert info["f"] == pytest.approx(
        planner.problem(q0).objective.report(amplitudes.vector).f, rel=1e-9
    )
    plain = planner.plan(q0).f
    assert info["f"] <= plain + 1e-9 * abs(plain)


def test_cli_evaluate(capsys, model_files, data_path):
    code, text, err = run_cli(
        capsys, "evaluate --model", model_files["gp"], "--data", data_path, "--from-index", N_TRAIN
    )
    assert code == 0, err
    assert f"on {N_DATA - N_TRAIN} test designs" in text
    for word in ("median", "p90", "max", "latency", "p50", "p99"):
        assert word in text, word
    assert f"feasible: {N_DATA - N_TRAIN}/{N_DATA - N_TRAIN} (100.0%)" in text
    worst = float(re.search(r"worst torque ratio: ([0-9.]+)% of tau_max", text).group(1))
    assert 0 < worst <= 100.0
    # the ratios printed are those of evaluate_on_dataset (latencies differ run to run)
    summary = evaluate_on_dataset(Planner.load(model_files["gp"]), data_path, N_TRAIN).summary()
    for name in ("median", "p90", "max"):
        printed = float(re.search(rf"{name} ([0-9.]+)", text).group(1))
        assert printed == pytest.approx(summary[f"ratio_{name}"], abs=5e-5), name


@pytest.mark.parametrize(
    "argv, message",
    [
        (["plan", "--model", "/nonexistent/m.excite", "--q0", Q0_TEXT], "model file not found"),
        (["plan", "--q0", "0.1,0.2,0.3"], r"shape \(6,\)"),
        (["plan", "--q0", "0,0,3.5,0,0,0"], "outside joint 'joint3'"),
        (["plan", "--q0", Q0_TEXT, "--out", "traj.txt"], "must end in .csv or .json"),
        (["plan"], "needs --q0"),
        (
            ["evaluate", "--model", "/nonexistent/m.excite", "--data", "x.sqlite"],
            "model file not found",
        ),
        (["train", "/nonexistent/d.sqlite", "--out", "m.excite"], "not found"),
    ],
)
def test_cli_errors_exit_2(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert "Traceback" not in err
    line = err.strip().splitlines()
    assert len(line) == 1 and line[0].startswith(f"excite {argv[0]}: error: "), err
    assert re.search(message, line[0]), line[0]


def test_cli_damaged_model_file_exits_2(capsys, model_files, tmp_path):
    bad = tmp_path / "bad.excite"
    bad.write_bytes(model_files["poly"].read_bytes()[:100])
    code, _, err = run_cli(capsys, "plan --model", bad, "--q0", Q0_TEXT)
    assert code == 2 and "not a readable excite model file" in err


def test_loading_a_planner_pays_the_first_use_costs_of_its_pipeline(default_planner):
    """Planner.load() runs one budgeted plan, so the first plan() a user makes finds the BLAS
    controller (threadpoolctl's library scan, ~50 ms) built and the correction's code loaded
    (bench_online measures the first call's latency against a warm one)."""
    from excite import _threads

    assert _threads._controller.cache_info().currsize == 1


def test_the_training_region_takes_revolute_angles_modulo_a_turn():
    """q and q + 2 pi pose the arm alike: a start a turn away from the region is inside it
    (the shipped model's region is [-pi, pi] on joints 2, 4, 5, 6 and [-3 pi/4, 3 pi/4] on
    joint 3)."""
    planner = Planner.load()
    q0 = np.array([0.1, -0.4, 0.3, 0.0, 0.2, 0.0])
    assert planner.in_region(q0)
    assert planner.in_region(q0 + np.array([0, 2 * np.pi, 2 * np.pi, -2 * np.pi, 0, 2 * np.pi]))
    assert not planner.in_region(q0 + np.array([0, 0, 2.2, 0, 0, 0]))
    assert not planner.in_region(q0 + np.array([0, 0, 2.2 + 2 * np.pi, 0, 0, 0]))


def test_a_polynomial_on_too_few_designs_warns(data_path):
    """A cubic in 5 inputs has 56 terms: 40 designs left the fit to the ridge, without a word."""
    with pytest.warns(
        UserWarning, match=f"{N_DATA} designs underdetermine the 56 terms of a degree-3"
    ):
        train(data_path, "poly")


def test_plan_says_when_it_adds_safety_the_model_was_not_trained_with(capsys):
    """A model of the paper's designs, planned with the safety defaults, was scaled down to
    f = 558134 against 7.85 with no word of why; with --paper it plans as it was trained."""
    q0 = "0.1,-0.4,0.3,0,0.2,0"
    code, _, err = run_cli(capsys, f"plan --model {PAPER_LIBRARY} --q0 {q0}")
    assert (
        code == 0
        and "the model was trained without collision avoidance, torque limits, ddq(0) = 0"
        in " ".join(err.split())
    )
    code, _, err = run_cli(capsys, f"plan --model {PAPER_LIBRARY} --q0 {q0} --paper")
    assert code == 0 and "trained without" not in err
    code, _, err = run_cli(capsys, f"plan --q0 {q0}")  # the shipped model: trained safe
    assert code == 0 and "trained without" not in err
