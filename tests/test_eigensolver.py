"""The objective's own 10 x 10 symmetric eigensolver against LAPACK (numpy), on the matrices
the objective meets (Gram matrices of graded columns, up to the SVD route's threshold) and on
the hard cases of the method: repeated, zero and negative eigenvalues, an already diagonal or
tridiagonal matrix. And its accurate squared singular values of a tall 10-column matrix, for
the Gram's that are too ill-conditioned, against LAPACK's SVD."""

from __future__ import annotations

import numpy as np
import pytest

from excite.excitation._eigh import eigh10, singular_values_squared10


def gram(rng: np.random.Generator, decades: float, mix: bool) -> np.ndarray:
    """Y^T Y of a random (600, 10) Y whose column norms span ``decades`` decades."""
    y = rng.normal(size=(600, 10)) * np.logspace(0, -decades, 10)
    if mix:  # columns no longer orthogonal: the eigenvectors are not the axes
        y = y @ rng.normal(size=(10, 10))
    return y.T @ y


def special(rng: np.random.Generator) -> list[np.ndarray]:
    q, _ = np.linalg.qr(rng.normal(size=(10, 10)))
    tri = np.diag(rng.normal(size=10)) + np.diag(np.ones(9), 1) + np.diag(np.ones(9), -1)
    return [
        np.zeros((10, 10)),
        np.eye(10),
        np.diag(rng.normal(size=10)),  # already diagonal, unsorted, some negative
        tri,  # already tridiagonal
        q @ np.diag([3.0, 3.0, 3.0, 1.0, 1.0, 0.0, 0.0, -1.0, -1.0, -1.0]) @ q.T,  # repeated
        np.ones((10, 10)),  # rank one
        q @ np.diag(np.logspace(0, -14, 10)) @ q.T,  # beyond the objective's range
    ]


def check(g: np.ndarray) -> None:
    lam, vec = eigh10(g)
    expected = np.linalg.eigvalsh(g)[::-1]
    size = max(np.abs(expected).max(), 1e-300)
    assert np.all(np.diff(lam) <= 0), "not descending"
    np.testing.assert_allclose(lam, expected, rtol=0, atol=2e-14 * size)
    np.testing.assert_allclose(vec.T @ vec, np.eye(10), rtol=0, atol=1e-13)
    np.testing.assert_allclose(vec.T @ g @ vec, np.diag(lam), rtol=0, atol=2e-14 * size)


@pytest.mark.parametrize("mix", [False, True], ids=["graded", "mixed"])
def test_gram_matrices_of_graded_columns(mix):
    rng = np.random.default_rng(7)
    for _ in range(200):
        check(gram(rng, rng.uniform(0.0, 4.0), mix))


def test_hard_cases():
    for g in special(np.random.default_rng(3)):
        check(g)


def test_small_eigenvalues_of_a_well_conditioned_gram_are_accurate_relatively():
    """Where the objective takes the Gram route (sigma_min / sigma_max > 3e-4), the smallest
    eigenvalue, which f divides by, is good to far better than the route's 1e-9 budget."""
    rng = np.random.default_rng(11)
    for _ in range(100):
        u, _ = np.linalg.qr(rng.normal(size=(600, 10)))
        v, _ = np.linalg.qr(rng.normal(size=(10, 10)))
        sv = np.logspace(0, np.log10(3e-4), 10)
        y = (u * sv) @ v.T
        lam = eigh10(y.T @ y)[0]
        np.testing.assert_allclose(np.sqrt(lam), sv, rtol=1e-8)


def test_a_matrix_with_nan_ends_and_reports_nan():
    g = np.eye(10)
    g[3, 4] = g[4, 3] = np.nan
    lam, _ = eigh10(g)
    assert np.isnan(lam).any()


def tall(rng: np.random.Generator, cond: float) -> np.ndarray:
    """A random (600, 10) matrix with singular values from 1 down to 1/cond, mixed columns."""
    u, _ = np.linalg.qr(rng.normal(size=(600, 10)))
    v, _ = np.linalg.qr(rng.normal(size=(10, 10)))
    return (u * np.logspace(0, -np.log10(cond), 10)) @ v.T


@pytest.mark.parametrize("cond", [1.0, 1e4, 1e8, 1e11])
def test_accurate_singular_values_match_lapack_where_the_gram_loses_them(cond):
    """Absolute error a few ulp of sigma_max at any conditioning (the Gram's eigenvalues lose
    sigma_max / sigma_min times more): in the objective's layout, rows (10, n, N), columns
    scaled."""
    rng = np.random.default_rng(int(np.log10(cond)))
    z = tall(rng, cond)
    scale = rng.uniform(0.5, 2.0, 10)
    y = np.ascontiguousarray(z.T).reshape(10, 6, 100)
    got = np.sqrt(singular_values_squared10(y, scale))
    expected = np.linalg.svd(z * scale, compute_uv=False)
    assert np.all(np.diff(got) <= 0), "not descending"
    assert np.max(np.abs(got - expected)) <= 1e-14 * expected[0]
    if cond >= 1e8:  # the Gram route would be off by far more in sigma_min
        gram_min = np.sqrt(max(np.linalg.eigvalsh((z * scale).T @ (z * scale))[0], 0.0))
        assert abs(got[-1] - expected[-1]) < 0.01 * abs(gram_min - expected[-1])


def test_accurate_singular_values_of_rank_deficient_and_short_matrices():
    rng = np.random.default_rng(5)
    y = rng.normal(size=(10, 6, 100))
    y[3] = 0.0  # a parameter no row sees
    got = singular_values_squared10(y, np.ones(10))
    assert got[-1] == 0.0 and got[-2] > 1.0
    short = rng.normal(size=(10, 1, 4))  # fewer rows than columns: rank 4
    got = singular_values_squared10(short, np.ones(10))
    expected = np.linalg.svd(short.reshape(10, 4).T, compute_uv=False) ** 2
    np.testing.assert_allclose(got[:4], expected, rtol=1e-12)
    assert np.all(got[4:] <= 1e-28 * got[0])
