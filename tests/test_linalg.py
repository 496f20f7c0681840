"""pyjam.linalg: the sparse block LDL^T with the inertia (the one factorization of pyjam).

Checked against dense linear algebra on random symmetric block-sparse matrices (block sizes
1, 2, 3, definite and indefinite): the number of negative pivots is the number of negative
eigenvalues, solves have a small residual, the negative-curvature direction has
``v^T A v`` = the most negative pivot, a numeric refactorization on a kept analysis equals a
fresh factorization bit for bit, and patterns and values are validated.
"""
import numpy as np
import pytest
import scipy.sparse as sp

from pyjam import linalg


def random_symmetric(n, nb, seed, shift=0.0):
    """A random symmetric matrix of n x n blocks of nb, a few blocks per column, both triangles stored."""
    rng = np.random.default_rng(seed)
    i = rng.integers(0, n, 3 * n)
    j = rng.integers(0, n, 3 * n)
    a = np.zeros((n * nb, n * nb))
    for bi, bj in zip(i, j):
        blk = rng.standard_normal((nb, nb))
        a[nb * bi:nb * bi + nb, nb * bj:nb * bj + nb] += blk
        a[nb * bj:nb * bj + nb, nb * bi:nb * bi + nb] += blk.T
    a += np.diag(shift + rng.standard_normal(n * nb))
    return 0.5 * (a + a.T)


@pytest.mark.parametrize("nb", [1, 2, 3])
@pytest.mark.parametrize("shift", [0.0, 6.0])
def test_inertia_solve_and_negative_direction_match_dense_algebra(nb, shift):
    a = random_symmetric(60, nb, seed=nb, shift=shift)
    w = np.linalg.eigvalsh(a)
    f = linalg.factorize(sp.csr_array(a), block=nb)
    assert f.n_negative == int(np.sum(w < 0))
    b = np.random.default_rng(0).standard_normal(a.shape[0])
    x = f.solve(b)
    assert np.max(np.abs(a @ x - b)) < 1e-8 * np.max(np.abs(a)) * np.max(np.abs(x))
    v, pivot = f.negative_direction()
    if f.n_negative:
        assert pivot < 0 and v @ a @ v == pytest.approx(pivot, rel=1e-8)
    else:
        assert pivot > 0 and not v.any()
    # a shift is the same as adding it to the matrix
    g = linalg.factorize(sp.csr_array(a), block=nb, shift=2.5)
    assert g.n_negative == int(np.sum(w < -2.5))
    np.testing.assert_allclose(g.solve(b), np.linalg.solve(a + 2.5 * np.eye(a.shape[0]), b), rtol=1e-6, atol=1e-8)


def test_refactorization_on_a_kept_analysis_equals_a_fresh_factorization():
    a1 = random_symmetric(50, 3, seed=7, shift=8.0)
    a2 = a1 * 1.3 + np.diag(np.linspace(0.1, 0.2, a1.shape[0]))
    pattern = linalg.BlockPattern(50, 3, np.nonzero(a1)[0] // 3, np.nonzero(a1)[1] // 3)
    kept = linalg.LDL(pattern)
    kept.factor(pattern.values_of(sp.coo_array(a1)))
    kept.factor(pattern.values_of(sp.coo_array(a2)))
    fresh = linalg.factorize(sp.coo_array(a2), block=3)
    b = np.arange(a1.shape[0], dtype=float)
    np.testing.assert_array_equal(kept.solve(b), fresh.solve(b))
    assert kept.n_negative == fresh.n_negative
    np.testing.assert_array_equal(kept.negative_direction()[0], fresh.negative_direction()[0])


def test_a_zero_pivot_is_reported_not_solved():
    a = np.diag([1.0, 0.0, 2.0, 3.0])
    f = linalg.factorize(sp.csr_array(a), block=1)
    assert f.n_negative is None and f.zero_pivot is not None
    with pytest.raises(ValueError, match="no valid factorization"):
        f.solve(np.ones(4))


def test_patterns_and_values_are_validated():
    with pytest.raises(ValueError, match="nb must be 1, 2 or 3"):
        linalg.BlockPattern(4, 4, [], [])
    with pytest.raises(ValueError, match="block indices"):
        linalg.BlockPattern(4, 2, [0, 4], [1, 2])
    p = linalg.BlockPattern(4, 1, [0], [1])
    with pytest.raises(ValueError, match="outside the pattern"):
        p.values_of(sp.coo_array(np.ones((4, 4))))
    with pytest.raises(ValueError, match="divisible by block"):
        linalg.factorize(sp.eye_array(5), block=2)


def test_to_sparse_inverts_values_of():
    a = random_symmetric(30, 2, seed=3)
    p = linalg.BlockPattern(30, 2, np.nonzero(a)[0] // 2, np.nonzero(a)[1] // 2)
    np.testing.assert_array_equal(p.to_sparse(p.values_of(sp.coo_array(a))).toarray(), a)


def test_minimum_degree_order_reduces_fill_on_a_grid():
    """A 2D periodic grid graph (like a contact network): the order fills less than the natural one."""
    k = 16
    idx = np.arange(k * k).reshape(k, k)
    i = np.concatenate([idx.ravel(), idx.ravel()])
    j = np.concatenate([np.roll(idx, 1, 0).ravel(), np.roll(idx, 1, 1).ravel()])
    mmd = linalg.BlockPattern(k * k, 2, i, j)
    natural = linalg.BlockPattern(k * k, 2, i, j, perm=np.arange(k * k))
    assert sorted(mmd.perm - 1) == list(range(k * k))
    assert mmd.nnzl < 0.6 * natural.nnzl
