r"""System-level energy, gradient and contacts, backed by the Fortran core.

The potential is the harmonic repulsion of O'Hern et al., PRE 68, 011306 (2003),

.. math:: V = \frac{\epsilon}{2} \sum_{\rm pairs} (1 - r_{ij}/\sigma_{ij})^2\,
          \Theta(1 - r_{ij}/\sigma_{ij}),\qquad \epsilon = 1,

between disks (``sigma = (b_i + b_j)/2``), between the monomers of distinct
rigid dimers, and between ellipses (``sigma`` from Perram-Wertheim).

:class:`EnergyModel` owns everything a repeated evaluation needs (the Verlet
pair list, its reference positions, scratch space), so that one call is a
single crossing into Fortran with no allocation there. It holds no global
state: models (and the packings that create them) can be pickled; the
workspace is rebuilt lazily after unpickling.
"""
from __future__ import annotations

import numpy as np

from . import _core
from ._validate import SHAPE_ID
from .geometry import DEFAULT_NEWTON_MAXIT, DEFAULT_NEWTON_TOL

_api = _core.pyjam_api
_NREC = int(_api.contact_record_size())
if _NREC != 11:  # pragma: no cover - guards the facade's literal dimension
    raise ImportError(f"pyjam._core contact record size {_NREC} != 11")

#: Default Verlet skin, in units of the small particles' minor axis.
DEFAULT_SKIN = 0.3


def wrap_strain(gamma: float) -> float:
    """Strain modulo 1 in [-1/2, 1/2): the Lees-Edwards geometry has period 1."""
    return float(gamma - np.floor(gamma + 0.5))


class EnergyModel:
    """Energy and gradient of N particles of one shape in a Lees-Edwards box.

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    a, b : ndarray, shape (N,)
        FULL major and minor axes (dimers: total length and monomer diameter;
        disks: a = b = diameter).
    box : float
        Side L of the square periodic box (origin at the lower-left corner).
    strain : float
        Accumulated Lees-Edwards strain gamma (unwrapped; only gamma mod 1
        enters the geometry).
    newton_tol, newton_maxit : float, int
        Perram-Wertheim Newton knobs (ellipses only).
    skin : float
        Verlet-list skin. Reduced automatically if the box is small; a box
        smaller than twice the largest particle is refused.
    """

    def __init__(self, shape, a, b, box, strain=0.0, *, newton_tol=DEFAULT_NEWTON_TOL,
                 newton_maxit=DEFAULT_NEWTON_MAXIT, skin=DEFAULT_SKIN):
        self.shape = shape
        self.shape_id = SHAPE_ID[shape]
        self.nd = 2 if shape == "disk" else 3
        self.a = np.ascontiguousarray(a, dtype=float)
        self.b = np.ascontiguousarray(b, dtype=float)
        self.n = self.a.shape[0]
        self.newton_tol = float(newton_tol)
        self.newton_maxit = int(newton_maxit)
        self._skin_request = float(skin)
        self._box = None
        self.box = box
        self.strain = strain
        self._alloc()

    # -- state -----------------------------------------------------------
    @property
    def box(self) -> float:
        return self._box

    @box.setter
    def box(self, value):
        value = float(value)
        emax = float(np.max(self.a))
        if not emax < 0.5 * value:
            raise ValueError(
                f"box = {value:.6g} is too small for the minimum-image convention: it must exceed "
                f"twice the largest particle length ({2 * emax:.6g})")
        if value != self._box:
            self._box = value
            # keep r_c = e_max + skin below L/2 so that every pair has one image
            self.skin = min(self._skin_request, 0.999 * (0.5 * value - emax))
            self.invalidate()

    @property
    def strain(self) -> float:
        return self._strain

    @strain.setter
    def strain(self, value):
        self._strain = float(value)
        self.g = wrap_strain(self._strain)

    def invalidate(self):
        """Force a rebuild of the pair list at the next call."""
        if hasattr(self, "_state"):
            self._state[0] = -1

    def _alloc(self, maxp=None):
        n = self.n
        if maxp is None:
            sites = 2 * n if self.shape == "dimer" else n
            ext = float(np.mean(self.b if self.shape == "dimer" else self.a)) + self.skin
            density = sites / self.box**2
            maxp = int(1.5 * 0.5 * sites * np.pi * ext**2 * density) + 4 * sites + 64
        self._maxp = int(maxp)
        self.n_sites = 2 * n if self.shape == "dimer" else n
        self._ref = np.zeros((self.n_sites, 2))
        self._gref = np.zeros(1)
        self._pairs = np.zeros((self._maxp, 2), dtype=np.int32)
        self._state = np.array([-1, 0, 0], dtype=np.int32)
        self._work = np.zeros((3 * n, 2))
        self._maxc = 3 * n + 64
        self.stats = np.zeros(3, dtype=np.int32)

    def __getstate__(self):
        d = self.__dict__.copy()
        for k in ("_ref", "_gref", "_pairs", "_state", "_work"):
            d.pop(k, None)
        d["_maxp"] = self._maxp
        return d

    def __setstate__(self, d):
        maxp = d.pop("_maxp")
        self.__dict__.update(d)
        self._alloc(maxp)

    @property
    def n_builds(self) -> int:
        """Number of pair-list builds so far."""
        return int(self._state[1])

    @property
    def n_pairs(self) -> int:
        """Current number of listed pairs (-1 if the list is stale)."""
        return int(self._state[0])

    # -- evaluation ------------------------------------------------------
    def energy_gradient(self, q, rot_len):
        """Total energy and gradient.

        Parameters
        ----------
        q : ndarray, shape (N, nd), C-contiguous float64
            ``x, y`` (and for nd = 3, ``rot_len * theta``) per particle.
        rot_len : ndarray, shape (N,)
            Length per particle that scales the angle (1 for raw angles).

        Returns
        -------
        energy : float
        grad : ndarray, shape (N, nd)
            ``dV/dx, dV/dy`` and ``dV/dtheta / rot_len``.
        """
        while True:
            e, grad, info = _api.energy_gradient(
                self.shape_id, q.T, rot_len, self.a, self.b, self._box, self.g, self.skin,
                self.newton_tol, self.newton_maxit, self._ref.T, self._gref, self._pairs.T,
                self._state, self._work.T, self.stats)
            if info == 0:
                return float(e), grad.T
            self._grow_pairs()

    def _grow_pairs(self):
        need = int(self._state[2])
        self._pairs = np.zeros((int(1.25 * need) + 64, 2), dtype=np.int32)
        self._maxp = self._pairs.shape[0]
        self._state[0] = -1

    def contacts(self, q, rot_len, points=False):
        """Contact records: dict of arrays (see :meth:`pyjam.Packing.contacts`)."""
        while True:
            nc, cint, creal, info = _api.contacts(
                self.shape_id, q.T, rot_len, self.a, self.b, self._box, self.g, self.skin,
                self.newton_tol, self.newton_maxit, self._ref.T, self._gref, self._pairs.T,
                self._state, self._work.T, int(bool(points)), self._maxc)
            if info == 0:
                break
            if info == 1:
                self._grow_pairs()
            else:
                self._maxc = int(1.25 * nc) + 64
        cint = cint[:, :nc]
        creal = creal[:, :nc]
        out = {
            "i": cint[0] - 1, "j": cint[1] - 1, "k_i": cint[2].copy(), "k_j": cint[3].copy(),
            "force": np.ascontiguousarray(creal[0:2].T),
            "rij": np.ascontiguousarray(creal[2:4].T),
            "overlap": creal[4].copy(),
            "torque_i": creal[5].copy(), "torque_j": creal[6].copy(),
        }
        if points:
            out["p_i"] = np.ascontiguousarray(creal[7:9].T)
            out["p_j"] = np.ascontiguousarray(creal[9:11].T)
        return out

    def hessian_coo(self, q):
        """Exact Hessian (COO triplets) and affine strain derivatives, raw angles (rot_len = 1).

        One energy call refreshes the pair list and the cos/sin/site scratch
        for ``q``, then one Fortran pass (``pyjam_hessian``) assembles the pair
        blocks; nothing runs in Python per pair.

        Parameters
        ----------
        q : ndarray, shape (N, nd), C-contiguous float64
            ``x, y`` (and for nd = 3 the raw angle ``theta``) per particle.

        Returns
        -------
        rows, cols : ndarray of int32
            0-based coordinate indices ``nd * i + c`` (c = 0, 1 for x, y; 2 for theta).
            Duplicates are to be summed (``scipy.sparse.coo_array(...).tocsr()`` does).
        vals : ndarray of float64
            ``d2V / dq_row dq_col`` (units eps / b^2, eps / b, eps).
        xi : ndarray, shape (N * nd,)
            ``d (grad_q V) / d gamma`` along the affine shear of the paper's Eqs. 2-3.
        xi_c : ndarray, shape (N * nd,)
            ``d (grad_q V) / d ln s`` along the affine compression ``r -> s r`` at
            fixed orientations (s < 1 compresses).
        e_gg, e_ss : float
            ``d2E / d gamma^2`` and ``d2E / d (ln s)^2`` along the same paths.
        """
        import warnings

        from .errors import ConvergenceWarning
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (self.n, self.nd):
            raise ValueError(f"q must have shape ({self.n}, {self.nd}), got {q.shape}")
        self.energy_gradient(q, np.ones(self.n))   # current pair list and scratch for q
        npairs = int(self._state[0])
        size = 4 * self.nd ** 2 * max(npairs, 1)   # every listed pair overlapping: never too small
        rows = np.empty(size, dtype=np.int32)
        cols = np.empty(size, dtype=np.int32)
        vals = np.empty(size)
        nnz, xi, xi_c, e_gg, e_ss, nsing, nfail, info = _api.hessian_coo(
            self.shape_id, q.T, self.a, self.b, self._box, self.g, self.newton_tol, self.newton_maxit,
            npairs, self._pairs.T, self._work.T, rows, cols, vals)
        if info != 0:
            raise ValueError(f"hessian_coo: invalid input (Fortran info = {info}: see pyjam_api::hessian_coo)")
        if nsing:
            raise ValueError(f"hessian_coo: {nsing} overlapping pair(s) with coincident centres: the Hessian "
                             f"is undefined there")
        if nfail:
            warnings.warn(f"hessian_coo: {nfail} Perram-Wertheim solve(s) did not meet newton_tol = "
                          f"{self.newton_tol:g} in {self.newton_maxit} updates", ConvergenceWarning, stacklevel=2)
        return (rows[:nnz], cols[:nnz], vals[:nnz], xi.T.ravel(), xi_c.T.ravel(), float(e_gg), float(e_ss))
