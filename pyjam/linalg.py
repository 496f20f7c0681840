r"""Sparse symmetric LDL^T with the inertia: the one factorization of pyjam.

A symmetric matrix of ``nb x nb`` blocks (``nb`` = the coordinates per
particle: the Hessian's particle blocks; ``nb = 1`` for any matrix) is
factorized as ``P (A + shift I) P^T = L D L^T`` by the Fortran core
(``fsrc/pyjam_ldl.f90``: T. A. Davis's up-looking LDL algorithm, by block
rows), without pivoting. ``L`` is unit lower triangular, ``D`` block diagonal,
and each block of ``D`` is factorized once more, so that the number of
negative pivots is the number of negative eigenvalues of ``A + shift I``
(Sylvester's law of inertia) and the pivot's row of ``L^-T`` is a direction
of negative curvature (:meth:`LDL.negative_direction`).

The fill-reducing order ``P`` is a minimum degree order of the block graph
(:func:`minimum_degree_order`), and the symbolic analysis (elimination tree, column counts of
``L``) is done once per pattern (:class:`BlockPattern`): every numeric
factorization on the same pattern (:meth:`LDL.factor`) reuses it and its
workspace. Why a block factorization of our own, and not SuperLU, qdldl,
cholespy or CHOLMOD (measured on the Hessians of N = 480 particles near
jamming: ``benchmarks/results/newton_iteration.md``): only this one gives the
inertia and a negative-curvature direction with the symbolic analysis reused
and without a Python-level copy of the factor, and its block kernels are
several times faster per nonzero than a scalar up-looking factorization.

Storage (1-based, as the core takes it): the upper block triangle of
``P A P^T`` by block columns: column ``k`` holds the block rows
``ai[ap[k] - 1 : ap[k + 1] - 1]`` (ascending, the diagonal last); values
``ax[:, :, s]`` (Fortran-ordered ``(nb, nb, nnzb)``) with the coordinates of
the block row as rows. Block ``k`` of the permuted matrix is block
``perm[k]`` of the original one.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import _core

__all__ = ["BlockPattern", "LDL", "factorize", "minimum_degree_order", "ORDER_BITSET_MAX"]

_api = _core.pyjam_api


def _check(info, what):
    if int(info) != 0:
        text = bytes(_api.status_message(int(info))).decode("ascii").strip()
        raise RuntimeError(f"pyjam core ({what}) returned status {int(info)}: {text}; this is a bug")


#: up to this many nodes the order is the core's exact minimum degree (bit sets of n^2 / 8 bytes); above,
#: SuperLU's multiple minimum degree (through scipy)
ORDER_BITSET_MAX = 20000


def minimum_degree_order(n, i, j):
    """A fill-reducing order of the graph on ``n`` nodes with edges ``(i, j)`` (0-based).

    Up to :data:`ORDER_BITSET_MAX` nodes the core's minimum degree
    (``pyjam_ldl::minimum_degree``: the elimination graph as bit sets, ties to
    the lowest index, deterministic); above, SuperLU's multiple minimum degree
    on ``A^T + A`` of the graph's Laplacian plus the identity. Returns ``perm``:
    position ``k`` of the order holds node ``perm[k]``.
    """
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    keep = i != j
    i, j = i[keep], j[keep]
    if n <= 2 or i.size == 0:
        return np.arange(n)
    if n <= ORDER_BITSET_MAX:
        words = (n + 63) // 64
        edges = np.ascontiguousarray(np.stack([i, j]) + 1, dtype=np.int32)
        perm, info = _api.ldl_order(edges, np.zeros((words, n), dtype=np.int64, order="F"),
                                    np.zeros(2 * n, dtype=np.int32))
        _check(info, "ldl_order")
        return perm.astype(np.int64) - 1
    g = sp.csc_array((np.ones(2 * i.size), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n))
    g.sum_duplicates()
    g.data[:] = -1.0
    deg = -np.asarray(g.sum(axis=0)).ravel()
    lap = (g + sp.diags_array(deg + 1.0)).tocsc()
    lu = spla.splu(lap, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return np.argsort(lu.perm_c)


class BlockPattern:
    """The block pattern of a symmetric matrix, its fill-reducing order and symbolic analysis.

    Parameters
    ----------
    n : int
        Number of blocks (particles).
    nb : int
        Block size (1, 2 or 3).
    i, j : array of int
        The off-diagonal nonzero blocks (0-based block indices; either triangle,
        duplicates allowed). The diagonal blocks are always in the pattern.
    perm : array of int, optional
        The order (position -> block); default :func:`minimum_degree_order`.

    Attributes
    ----------
    perm, iperm : ndarray of int32
        The order and its inverse, 1-based as the core takes them.
    ap, ai : ndarray of int32
        Block column pointers and block rows of the upper triangle of the
        permuted matrix (1-based).
    nnzb, nnzl : int
        Blocks stored in the pattern and in ``L``.
    edges : int
        Distinct off-diagonal blocks of the upper triangle.
    """

    def __init__(self, n, nb, i, j, perm=None):
        if nb not in (1, 2, 3):
            raise ValueError(f"nb must be 1, 2 or 3, got {nb!r}")
        self.n, self.nb = int(n), int(nb)
        i = np.asarray(i, dtype=np.int64).ravel()
        j = np.asarray(j, dtype=np.int64).ravel()
        if i.shape != j.shape or (i.size and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n)):
            raise ValueError("i, j must be equal-length arrays of block indices in [0, n)")
        perm = minimum_degree_order(self.n, i, j) if perm is None else np.asarray(perm, dtype=np.int64)
        iperm = np.empty(self.n, dtype=np.int64)
        iperm[perm] = np.arange(self.n)
        pi, pj = iperm[i], iperm[j]
        lo, hi = np.minimum(pi, pj), np.maximum(pi, pj)
        keep = lo != hi
        key = np.unique(np.concatenate([hi[keep] * self.n + lo[keep], np.arange(self.n) * (self.n + 1)]))
        cols, rows = np.divmod(key, self.n)       # sorted by column, then row: the diagonal last
        self.edges = int(key.size - self.n)
        self.nnzb = int(key.size)
        self.ap = np.ascontiguousarray(np.searchsorted(cols, np.arange(self.n + 1)) + 1, dtype=np.int32)
        self.ai = np.ascontiguousarray(rows + 1, dtype=np.int32)
        self.perm = np.ascontiguousarray(perm + 1, dtype=np.int32)
        self.iperm = np.ascontiguousarray(iperm + 1, dtype=np.int32)
        self._key = key
        parent, lp, info = _api.ldl_analyse(self.ap, self.ai, np.zeros(2 * self.n, dtype=np.int32))
        _check(info, "ldl_analyse")
        self.parent = np.ascontiguousarray(parent, dtype=np.int32)
        self.lp = np.ascontiguousarray(lp, dtype=np.int32)
        self.nnzl = int(self.lp[-1] - 1)

    def slots(self, bi, bj):
        """0-based storage slot of the blocks (bi, bj) (original block indices; -1 if absent)."""
        pi = self.iperm[np.asarray(bi)] - 1
        pj = self.iperm[np.asarray(bj)] - 1
        key = np.maximum(pi, pj).astype(np.int64) * self.n + np.minimum(pi, pj)
        s = np.searchsorted(self._key, key)
        s = np.minimum(s, self._key.size - 1)
        return np.where(self._key[s] == key, s, -1)

    @property
    def diagonal_slots(self):
        """0-based slot of each permuted block column's diagonal block."""
        return self.ap[1:] - 2

    def zeros(self):
        """A value array for this pattern, ``(nb, nb, nnzb)``, Fortran-ordered."""
        return np.zeros((self.nb, self.nb, self.nnzb), order="F")

    def to_sparse(self, ax):
        """The symmetric matrix of the values ``ax`` on this pattern, in the original order (scipy CSR)."""
        nb, n = self.nb, self.n
        cols, rows = np.divmod(self._key, n)                       # permuted block (row <= col)
        perm = self.perm.astype(np.int64) - 1
        br, bc = perm[rows], perm[cols]
        c1, c2 = np.meshgrid(np.arange(nb), np.arange(nb), indexing="ij")
        r = (nb * br[:, None, None] + c1[None]).ravel()
        c = (nb * bc[:, None, None] + c2[None]).ravel()
        v = np.asarray(ax).transpose(2, 0, 1).ravel()
        off = np.repeat(rows != cols, nb * nb)
        rr = np.concatenate([r, c[off]])
        cc = np.concatenate([c, r[off]])
        vv = np.concatenate([v, v[off]])
        return sp.csr_array((vv, (rr, cc)), shape=(n * nb, n * nb))

    def values_of(self, a):
        """The blocks of the symmetric scipy matrix ``a`` (``n nb`` square) on this pattern.

        Raises ValueError if ``a`` has a nonzero outside the pattern.
        """
        a = sp.coo_array(a)
        nb = self.nb
        r, c, v = a.row.astype(np.int64), a.col.astype(np.int64), a.data
        br, bc = r // nb, c // nb
        pr, pc = self.iperm[br] - 1, self.iperm[bc] - 1
        up = pr <= pc                  # the upper triangle of the permuted matrix (and the diagonal blocks)
        r, c, v, br, bc = r[up], c[up], v[up], br[up], bc[up]
        s = self.slots(br, bc)
        if np.any(s < 0):
            raise ValueError("the matrix has nonzero blocks outside the pattern")
        ax = self.zeros()
        np.add.at(ax, (r % nb, c % nb, s), v)
        return ax


class LDL:
    """Numeric LDL^T factorizations on one :class:`BlockPattern` (its analysis and workspace reused).

    After :meth:`factor`: ``n_negative`` (negative pivots; None if a pivot
    was zero, then nothing else is valid), ``zero_pivot`` (the block column
    of that pivot, 0-based, or None), ``shift``.
    """

    def __init__(self, pattern: BlockPattern):
        self.pattern = p = pattern
        nb, n = p.nb, p.n
        self._li = np.zeros(max(p.nnzl, 1), dtype=np.int32)
        self._lx = np.zeros((nb, nb, max(p.nnzl, 1)), order="F")
        self._dl = np.zeros((nb, nb, n), order="F")
        self._dpiv = np.zeros((nb, n), order="F")
        self._y = np.zeros((nb, nb, n), order="F")
        self._yv = np.zeros((nb, n), order="F")
        self._iwork = np.zeros(3 * n, dtype=np.int32)
        self.n_negative: int | None = None
        self.zero_pivot: int | None = None
        self.shift = 0.0
        self.factorizations = 0

    def factor(self, ax, shift=0.0, neg_tol=0.0):
        """Factorize ``A + shift I`` (``ax``: the pattern's values, Fortran-ordered (nb, nb, nnzb)).

        Returns the number of negative pivots (below ``-neg_tol``), or None if a
        pivot is zero (exactly singular or NaN).
        """
        p = self.pattern
        li, lx = self._factor_arrays()
        nneg, zpiv, info = _api.ldl_factor(p.ap, p.ai, ax, float(shift), float(neg_tol), p.parent, p.lp, li, lx,
                                           self._dl, self._dpiv, self._y, self._iwork)
        _check(info, "ldl_factor")
        self.factorizations += 1
        self.shift = float(shift)
        if zpiv:
            self.n_negative, self.zero_pivot = None, int(zpiv) - 1
            return None
        self.n_negative, self.zero_pivot = int(nneg), None
        return self.n_negative

    def _factor_arrays(self):
        return self._li, self._lx            # room for max(nnzl, 1) blocks (f2py takes no empty arrays)

    def solve(self, b):
        """``(A + shift I)^-1 b`` for ``b`` of ``n nb`` entries (returned flat)."""
        p = self.pattern
        if self.n_negative is None:
            raise ValueError("no valid factorization (a zero pivot, or factor() not called)")
        li, lx = self._factor_arrays()
        bb = np.asarray(b, dtype=np.float64).reshape(p.n, p.nb).T
        x, info = _api.ldl_solve(p.perm, p.lp, li, lx, self._dl, self._dpiv, bb, self._yv)
        _check(info, "ldl_solve")
        return x.T.ravel()

    def negative_direction(self):
        """``(v, pivot)``: ``v^T (A + shift I) v = pivot``, the most negative scalar pivot.

        ``v`` (flat, ``n nb``) is zero if no pivot is negative.
        """
        p = self.pattern
        if self.n_negative is None:
            raise ValueError("no valid factorization (a zero pivot, or factor() not called)")
        li, lx = self._factor_arrays()
        v, pivot, info = _api.ldl_direction(p.perm, p.lp, li, lx, self._dl, self._dpiv, self._yv)
        _check(info, "ldl_direction")
        return v.T.ravel(), float(pivot)

    def matvec(self, ax, x, shift=0.0):
        """``(A + shift I) x`` for the values ``ax`` on this pattern (x flat, ``n nb``)."""
        p = self.pattern
        xx = np.asarray(x, dtype=np.float64).reshape(p.n, p.nb).T
        y, info = _api.ldl_matvec(p.perm, p.ap, p.ai, ax, float(shift), xx)
        _check(info, "ldl_matvec")
        return y.T.ravel()


def factorize(a, block=1, shift=0.0, neg_tol=0.0):
    """LDL^T of ``A + shift I`` for a symmetric scipy sparse matrix ``a``.

    Parameters
    ----------
    a : scipy.sparse array, shape (m, m), symmetric (both triangles stored)
    block : int
        Block size ``nb`` (1, 2, 3; ``m`` a multiple of it): the coordinates per
        particle of a Hessian, 1 for any matrix.
    shift, neg_tol : float
        See :meth:`LDL.factor`.

    Returns
    -------
    LDL
        With ``n_negative`` (None if a pivot is zero), ``solve``,
        ``negative_direction``.
    """
    a = sp.coo_array(a)
    m = a.shape[0]
    if a.shape != (m, m) or block not in (1, 2, 3) or m % block:
        raise ValueError(f"a must be square with a size divisible by block = {block!r}, got {a.shape}")
    n = m // block
    if n == 0:
        raise ValueError("a is empty")
    pattern = BlockPattern(n, block, a.row // block, a.col // block)
    f = LDL(pattern)
    f.factor(pattern.values_of(a), shift, neg_tol)
    return f
