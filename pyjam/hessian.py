r"""Exact sparse Hessian, linear shear modulus and vibrational modes of relaxed packings.

The Hessian ``H = d^2 V / dq dq`` of the harmonic energy in the generalized
coordinates ``q = (x_i, y_i[, theta_i])`` (raw angles, radians; disks have no
angle) is assembled **analytically** in the Fortran core (``pyjam_hessian``),
pair by pair over the Verlet list, as a ``scipy.sparse`` CSR array: O(N) time
and memory. For ellipses the second derivatives of the Perram-Wertheim contact
function include the implicit dependence of the optimal lambda (implicit
function theorem: ``d2F*/dp dp' = F_pp' - F_p,lambda F_lambda,p' / F_lambda,lambda``;
the envelope theorem covers first derivatives only); dimers go through the
rigid-body chain rule of their monomers. ``method="fd"`` keeps the earlier
central differences of the analytic gradient (dense, O(N^2)) for cross-checks.

With the Hessian come the mixed derivatives along two affine paths:

* simple shear (the paper's Eqs. 2-3: centres ``x -> x + gamma y``, orientations
  ``cot theta -> cot theta + gamma``, Lees-Edwards images shifted by
  ``gamma L``): ``Xi = d(grad_q V)/d gamma`` and ``E_gg = d^2E/d gamma^2``;
* compression ``r -> s r`` of box and centres at fixed orientations (``s < 1``
  compresses; ``phi ~ s^-2``): ``Xi_c = d(grad_q V)/d ln s`` and
  ``E_ss = d^2E/d(ln s)^2``.

The linear (non-affine) shear modulus of a packing at force balance is

.. math:: G = L^{-2}\left(E_{\gamma\gamma} - \Xi^T H^+ \Xi\right),

computed by a sparse LDL^T solve (:mod:`pyjam.linalg`) with the zero modes
pinned: the x, y of one particle (``Xi`` is orthogonal to the two global
translations, so pinning them changes nothing else), the angle of every
rotational rattler of dimers (a dimer whose contacts all sit on one monomer
rotates freely about that monomer's centre: ``2 + N_u`` zero modes), and
every coordinate whose row is identically zero (angles at ``alpha = 1``
exactly). The same factorization gives the inertia of the pinned Hessian
(Sylvester), so negative eigenvalues are counted for free.

Rattlers (recursively, fewer than ``rattler_threshold`` contacts) are deleted
together with their contacts before anything is computed, so that the matrix
holds only the contact network (measured in ``benchmarks/bench_hessian.py``:
kept rattlers add 2-3 exact zero modes each, and a rattler's contact stiffens its
neighbour with the full ``1/sigma^2`` however small its force).

Units: lengths in b (the small particles' minor axis), energies in eps; H in
eps/b^2 (xy-xy), eps/b (xy-theta), eps (theta-theta); G in eps/b^2.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import linalg, shapes
from .errors import check_on_failure, report_failure
from .geometry import minimum_image, squared_distance_ratios

__all__ = ["DENSE_LIMIT", "DENSE_MAX", "Hessian", "Modes", "fd_step", "hessian", "modes", "moments_of_inertia",
           "shear_modulus"]

#: ``modes(..., k)`` uses dense ``eigh`` up to this many coordinates (N d_f; e.g. N = 666
#: ellipses or 1000 disks) and sparse shift-invert ``eigsh`` above.
DENSE_LIMIT = 2000
#: ``modes(..., k=None)`` (the full spectrum, dense) is refused above this many coordinates
#: (the dense matrix alone would take more than 1 GiB).
DENSE_MAX = 12000

#: Default smallest admissible contact overlap (1 - r/sigma): below it, whether the contact
#: exists is decided by rounding (each overlap carries an absolute error of ~1e-16).
OVERLAP_FLOOR = 1e-13
#: Default largest admissible residual force, relative to the mean contact force.
FORCE_TOL = 1e-4


@dataclasses.dataclass
class Hessian:
    """Hessian of the energy in the coordinates of the non-rattlers, with the affine-path derivatives.

    Coordinate layout: row/column ``dof * k + c`` is coordinate ``c`` (0 = x,
    1 = y, 2 = theta in radians, the last only for dimers and ellipses) of
    particle ``particles[k]`` of the packing that was analysed.

    Attributes
    ----------
    matrix : scipy.sparse.csr_array, shape (M, M), M = dof * len(particles)
        ``d^2 V / dq dq``, exactly symmetric. Dense copy: ``matrix.toarray()``.
    xi : ndarray (M,)
        ``d (grad_q V) / d gamma`` along the affine simple shear (the paper's Eqs. 2-3).
    e_gg : float
        ``d^2 E / d gamma^2`` along that path (includes ``grad_theta V . d^2theta/dgamma^2``).
    particles : ndarray of int
        The kept (non-rattler) particles, indices into the original packing.
    dof : int
        Coordinates per particle (2 disks, 3 otherwise).
    xi_compression : ndarray (M,)
        ``d (grad_q V) / d ln s`` along the affine compression ``r -> s r`` (fixed orientations).
    e_ss : float
        ``d^2 E / d (ln s)^2`` along that path.
    method : {"analytic", "fd"}
    packing : Packing
        The packing the matrix refers to (rattlers deleted; same box and strain).
    rotational_rattlers : ndarray of int
        Positions k (into ``particles``) of dimers whose contacts all sit on one monomer.
    fd_step_used : float or None
        The finite-difference step of ``method="fd"`` (None for "analytic").
    """
    matrix: sp.csr_array
    xi: np.ndarray
    e_gg: float
    particles: np.ndarray
    dof: int
    xi_compression: np.ndarray
    e_ss: float
    method: str
    packing: object
    rotational_rattlers: np.ndarray
    fd_step_used: float | None = None

    @property
    def n_coordinates(self) -> int:
        """Number of coordinates (rows of ``matrix``)."""
        return self.matrix.shape[0]

    def index(self, particle, coordinate):
        """Row of ``coordinate`` (0 x, 1 y, 2 theta) of ``particle`` (an index into the ORIGINAL packing)."""
        k = np.searchsorted(self.particles, particle)
        if not (0 <= coordinate < self.dof) or k >= len(self.particles) or self.particles[k] != particle:
            raise ValueError(f"particle {particle} (coordinate {coordinate}) is not in this Hessian")
        return int(self.dof * k + coordinate)

    @property
    def step(self) -> float:
        """The finite-difference step used (``method="fd"``), or for ``"analytic"`` the step the
        fd rule (:func:`fd_step`) gives for this state: the one a cross-check should use.
        Computed on first access (O(N^2) NumPy pair scan)."""
        if self.fd_step_used is None:
            self.fd_step_used = fd_step(self.packing)
        return self.fd_step_used


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _min_gap(p, chunk=2048):
    """Smallest relative gap r/sigma - 1 over non-overlapping nearby pairs (inf if none)."""
    a, b = p.major_axes, np.asarray(p.sizes)
    best = np.inf
    for start in range(0, p.n, chunk):
        rows = np.arange(start, min(start + chunk, p.n))
        i, j = np.nonzero(rows[:, None] < np.arange(p.n)[None, :])
        i = rows[i]
        d = minimum_image(p.positions[i] - p.positions[j], p.box, p.strain)
        near = np.hypot(d[:, 0], d[:, 1]) < 0.5 * (a[i] + a[j]) + 1e-9
        i, j, d = i[near], j[near], d[near]
        if not len(i):
            continue
        ratio = np.sqrt(squared_distance_ratios(p.shape, d, p.angles[i], p.angles[j], a[i], b[i], a[j], b[j]))
        gaps = ratio[ratio >= 1.0] - 1.0
        if gaps.size:
            best = min(best, float(gaps.min()))
    return best


def fd_step(packing):
    """Central-difference step that keeps the contact network inside the stencil.

    ``0.5 * min(smallest contact overlap, smallest relative gap) * smallest size``,
    clipped to [1e-9, 1e-6]: no contact opens or closes within +-step, and the
    rounding error (about 4e-14 / step relative in G) stays as small as that allows.
    """
    c = packing.contacts()
    hmin = float(c.overlap.min()) if len(c) else 1.0
    lim = min(hmin, _min_gap(packing))
    return float(np.clip(0.5 * lim * float(np.min(packing.sizes)), 1e-9, 1e-6))


def _dE_dgamma(p):
    """dE/dgamma along the affine shear path (asymmetric virial + rotation-rule torque term)."""
    c = p.contacts()
    s = -float(np.sum(c.force[:, 0] * c.rij[:, 1]))
    if p.rotational:
        g = p.gradient()
        s += float(np.sum(g[:, 2] * (-np.sin(p.angles) ** 2)))
    return s


def _dE_dlns(p):
    """dE/d ln s along the affine compression r -> s r (fixed orientations): minus the virial trace."""
    c = p.contacts()
    return -float(np.sum(c.force * c.rij))


def _scaled(p, s):
    q = p.copy()
    q.box = q.box * s
    q.positions = q.positions * s
    return q


def _translations(nkeep, d):
    """Orthonormal global translations (M, 2) in the Hessian's layout."""
    t = np.zeros((nkeep * d, 2))
    t[0::d, 0] = 1.0
    t[1::d, 1] = 1.0
    return t / math.sqrt(nkeep)


def _check_state(p, c, on_failure, overlap_floor, force_tol, where):
    """Report (warn or raise) states for which the linear response is not meaningful."""
    if len(c) and float(c.overlap.min()) < overlap_floor:
        # (the force criterion below is meaningless then: the contact forces are at round-off too)
        report_failure(f"{where}: the smallest contact overlap 1 - r/sigma = {float(c.overlap.min()):.3g} is below "
                       f"overlap_floor = {overlap_floor:g}: whether that contact exists is decided by round-off, and "
                       f"so is the Hessian (the packing is at, not above, jamming); compress it further",
                       on_failure, stacklevel=4)
    elif len(c):
        fscale = p.mean_contact_force()
        res = p.max_generalized_force()
        if res > force_tol * fscale:
            report_failure(f"{where}: the packing is not at force balance: largest generalized force "
                           f"(Packing.max_generalized_force) {res:.3g} = {res / fscale:.3g} x the mean contact force "
                           f"(force_tol = {force_tol:g}); the linear response assumes an energy minimum: relax it "
                           f"first", on_failure, stacklevel=4)


# --------------------------------------------------------------------------
# the Hessian
# --------------------------------------------------------------------------

def hessian(packing, method="analytic", *, step=None, rattler_threshold=3, include_rattlers=False,
            on_failure="warn", overlap_floor=OVERLAP_FLOOR, force_tol=FORCE_TOL):
    """Hessian, mixed strain derivatives and d^2E along the affine shear and compression paths.

    Parameters
    ----------
    packing : Packing
        Should be relaxed (force balance) with a contact network.
    method : {"analytic", "fd"}
        "analytic" (default): exact, sparse, O(N) (Fortran, ``EnergyModel.hessian_coo``).
        "fd": central differences of the analytic gradient, one column per
        coordinate (dense, O(N^2); kept for cross-checks), returned as CSR too.
    step : float, optional
        Finite-difference step (``method="fd"`` only); default :func:`fd_step`.
    rattler_threshold : int
        Rattlers (recursively, fewer contacts than this) are deleted with their contacts.
    include_rattlers : bool
        Keep every particle (and every contact) instead: rattlers then add zero modes.
    on_failure : {"warn", "raise"}
        What to do (:func:`pyjam.errors.report_failure`) when the answer would not be
        meaningful: no contact network, a contact overlap below ``overlap_floor`` (its
        existence decided by round-off), or a residual force above ``force_tol`` times
        the mean contact force. With "warn" the result is still returned (for no contact
        network: an empty Hessian, M = 0).

    Returns
    -------
    Hessian
    """
    check_on_failure(on_failure)
    if method not in ("analytic", "fd"):
        raise ValueError(f"method must be 'analytic' or 'fd', got {method!r}")
    if step is not None and method != "fd":
        raise ValueError("step is the finite-difference step of method='fd'; the analytic Hessian has none")
    stats = packing.contact_statistics(rattler_threshold)
    keep = np.arange(packing.n) if include_rattlers else np.flatnonzero(~stats["rattlers"])
    d = packing.dof_per_particle
    if keep.size < 2 or stats["n_contacts"] == 0:
        report_failure("hessian: the packing has no contact network (every particle is a rattler): it is not "
                       "jammed; its Hessian is empty and its shear modulus zero", on_failure)
        z = np.zeros(0)
        return Hessian(sp.csr_array((0, 0)), z, 0.0, np.zeros(0, dtype=int), d, z.copy(), 0.0, method,
                       packing.copy(), np.zeros(0, dtype=int))
    p = packing.subset(keep)
    c = p.contacts()
    _check_state(p, c, on_failure, overlap_floor, force_tol, "hessian")
    rot = np.zeros(0, dtype=int)
    if p.shape == "dimer":
        rot = np.flatnonzero(stats["rotational_rattlers"][keep])
    if method == "analytic":
        H, xi, xi_c, e_gg, e_ss = _analytic(p)
        return Hessian(H, xi, e_gg, keep, d, xi_c, e_ss, "analytic", p, rot)
    if step is None:
        step = fd_step(p)
    H, xi, xi_c, e_gg, e_ss = _finite_differences(p, float(step))
    return Hessian(H, xi, e_gg, keep, d, xi_c, e_ss, "fd", p, rot, float(step))


def _analytic(p):
    rows, cols, vals, xi, xi_c, e_gg, e_ss = p.model().hessian_coo(p.coordinates())
    m = p.n * p.dof_per_particle
    H = sp.coo_array((vals, (rows, cols)), shape=(m, m)).tocsr()
    # scipy sums duplicates in an order that is not mirror-symmetric (the two
    # triangles differ by ~1 ulp): symmetrize to make H exactly symmetric
    H = ((H + H.T) * 0.5).tocsr()
    H.sum_duplicates()
    return H, xi, xi_c, e_gg, e_ss


def _finite_differences(p, step):
    d = p.dof_per_particle
    model = p.model()
    q0 = p.coordinates()
    rl = np.ones(p.n)
    m = p.n * d
    H = np.empty((m, m))
    col = 0
    for i in range(p.n):
        for k in range(d):
            qp = q0.copy()
            qp[i, k] += step
            gp = model.energy_gradient(qp, rl)[1].ravel()
            qm = q0.copy()
            qm[i, k] -= step
            gm = model.energy_gradient(qm, rl)[1].ravel()
            H[:, col] = (gp - gm) / (2 * step)
            col += 1
    H = 0.5 * (H + H.T)
    sp_, sm = p.copy().affine_shear(step), p.copy().affine_shear(-step)
    xi = (sp_.gradient()[:, :d].ravel() - sm.gradient()[:, :d].ravel()) / (2 * step)
    e_gg = (_dE_dgamma(sp_) - _dE_dgamma(sm)) / (2 * step)
    cp, cm = _scaled(p, math.exp(step)), _scaled(p, math.exp(-step))
    xi_c = (cp.gradient()[:, :d].ravel() - cm.gradient()[:, :d].ravel()) / (2 * step)
    e_ss = (_dE_dlns(cp) - _dE_dlns(cm)) / (2 * step)
    return sp.csr_array(H), xi, xi_c, e_gg, e_ss


# --------------------------------------------------------------------------
# shear modulus
# --------------------------------------------------------------------------

def _pins(h):
    """Coordinates to pin: x, y of one particle, theta of each rotational rattler, zero rows."""
    rownorm = np.asarray(abs(h.matrix).sum(axis=1)).ravel()
    pins = [np.array([0, 1]), np.flatnonzero(rownorm == 0.0)]
    if h.dof == 3:
        pins.append(h.dof * np.asarray(h.rotational_rattlers, dtype=int) + 2)
    return np.unique(np.concatenate(pins).astype(int))


def _factorize_pinned(H, pins, dof, scale):
    """LDL^T (:func:`pyjam.linalg.factorize`, blocks of ``dof``) of H with the coordinates ``pins`` pinned.

    A pinned coordinate's row and column are replaced by ``scale`` on the diagonal (a positive
    pivot, so the inertia is that of the free block ``H_ff``; a right-hand side that is zero there
    gives the solve of ``H_ff`` on the free coordinates), which keeps the particle blocks for the
    block factorization. Negative pivots are counted below ``-1e-12 scale``."""
    keep = np.ones(H.shape[0])
    keep[pins] = 0.0
    d = sp.diags_array(keep)
    a = d @ H @ d + sp.diags_array((1.0 - keep) * scale)
    return linalg.factorize(a, block=dof, neg_tol=1e-12 * scale)


def _relaxation_solve(h, on_failure):
    """u = H_ff^-1 Xi_f with the zero modes pinned; returns (Xi^T H^+ Xi, pins, n_negative, lu)."""
    H = h.matrix
    pins = _pins(h)
    free = np.setdiff1d(np.arange(H.shape[0]), pins)
    Hff = H[free][:, free]
    xi_f = h.xi[free]
    scale = float(np.max(np.abs(H.diagonal())))
    lu = _factorize_pinned(H, pins, h.dof, max(scale, 1e-300))
    if lu.n_negative is None:       # a zero pivot: a zero mode that is not pinned
        report_failure(f"shear_modulus: the Hessian with {len(pins)} pinned coordinates (translations, "
                       f"rotational rattlers, zero rows) is still singular (a zero pivot in its LDL^T): the "
                       f"packing has a floppy mode; G from MINRES (a least-squares solve) is not reliable",
                       on_failure, stacklevel=4)
        u, _ = spla.minres(Hff, xi_f, rtol=1e-12, maxiter=20 * len(free))
        return float(xi_f @ u), pins, None, None
    rhs = np.zeros(H.shape[0])
    rhs[free] = xi_f
    u = lu.solve(rhs)[free]
    resid = float(np.max(np.abs(Hff @ u - xi_f)))
    if not np.all(np.isfinite(u)) or resid > 1e-6 * max(float(np.max(np.abs(xi_f))), 1e-300):
        report_failure(f"shear_modulus: the pinned Hessian is numerically singular (solve residual {resid:.3g}): "
                       f"a floppy mode that is not pinned; G is not reliable", on_failure, stacklevel=4)
    return float(xi_f @ u), pins, lu.n_negative, lu


def shear_modulus(packing, method="hessian", *, hessian_method=None, step=None, strain_step=1e-6, n_steps=4,
                  ftol=1e-14, return_details=False, rattler_threshold=3, on_failure="warn",
                  dense_limit=DENSE_LIMIT, relax_method="newton"):
    """Linear shear modulus G (units eps / b^2) of a relaxed packing.

    Parameters
    ----------
    method : {"hessian", "strain"}
        "hessian": ``G = (E_gg - Xi^T H^+ Xi) / L^2`` (module docstring), by a sparse
        LDL^T solve with the zero modes pinned. "strain": apply ``n_steps`` affine shear
        steps of ``strain_step`` in each direction with full relaxation (``relax_method``,
        ``ftol``) after each, and take the slope of Sigma_xy against gamma at gamma = 0 (a
        quadratic fit, i.e. the derivative extrapolated to zero strain).
    hessian_method : {"analytic", "fd"}, optional
        How the Hessian is obtained (default "analytic"; giving a finite-difference
        ``step`` selects "fd").
    step : float, optional
        Finite-difference step of ``hessian_method="fd"``.
    on_failure : {"warn", "raise"}
        Unmeaningful states (see :func:`hessian`), a singular pinned Hessian (an
        unpinned floppy mode) or a negative eigenvalue (not a minimum) are reported.
    return_details : bool
        Also return a dict: "hessian": affine part ``E_gg / L^2``, relaxation part,
        number of pinned zero modes "n_zero_modes", "n_negative" (negative eigenvalues
        of the pinned Hessian, exact from the LU's pivots), "eigenvalues" (the full
        spectrum of H if it has at most ``dense_limit`` coordinates, else the lowest
        ``n_zero_modes + 6`` by shift-invert), "step" (the fd step, None if analytic).
        "strain": the stress-strain points and the fit.
    relax_method : str
        Relaxation of the strain route (any :func:`pyjam.minimize` method; default
        "newton": at N = 480, dphi = 1e-2 it gives the same G as FIRE, 16x faster
        for ellipses and 6.5x for dimers, ``benchmarks/bench_newton.py`` part (c)).
    """
    if method == "hessian":
        check_on_failure(on_failure)
        if hessian_method is None:
            hessian_method = "fd" if step is not None else "analytic"
        h = hessian(packing, hessian_method, step=step, rattler_threshold=rattler_threshold,
                    on_failure=on_failure)
        L2 = packing.box ** 2
        if h.n_coordinates == 0:
            g = 0.0
            det = {"affine": 0.0, "relaxation": 0.0, "n_zero_modes": 0, "n_negative": 0, "step": None,
                   "eigenvalues": np.zeros(0)}
            return (g, det) if return_details else g
        relax, pins, nneg, _ = _relaxation_solve(h, on_failure)
        if nneg:
            report_failure(f"shear_modulus: the Hessian has {nneg} negative eigenvalue(s): the packing is not at an "
                           f"energy minimum (an unstable state), so G is not its linear response", on_failure,
                           stacklevel=3)
        g = (h.e_gg - relax) / L2
        if not return_details:
            return g
        if h.n_coordinates <= dense_limit:
            w = np.linalg.eigvalsh(h.matrix.toarray())
        else:
            w = _lowest_sparse(h.matrix, None, min(len(pins) + 6, h.n_coordinates - 2), block=h.dof)[0]
        if nneg is None:
            wmax = float(np.max(np.abs(w)))
            nneg = int(np.sum(w < -1e-10 * wmax))
        return g, {"affine": h.e_gg / L2, "relaxation": relax / L2, "n_zero_modes": len(pins),
                   "n_negative": int(nneg), "step": h.fd_step_used, "eigenvalues": w}
    if method == "strain":
        from .shear.step import quasistatic_shear
        gam, sig = [0.0], [float(packing.stress()[0, 1])]
        for sgn in (1.0, -1.0):
            for rec in list(quasistatic_shear(packing, sgn * strain_step, n_steps * strain_step, ftol=ftol,
                                              method=relax_method))[1:]:
                if not rec.converged:
                    raise RuntimeError(f"relaxation at strain {rec.gamma:g} failed to converge")
                gam.append(rec.gamma)
                sig.append(rec.sigma_xy)
        gam, sig = np.array(gam), np.array(sig)
        coef = np.polyfit(gam, sig, 2)
        g = float(coef[1])
        if return_details:
            return g, {"gamma": gam, "sigma_xy": sig, "fit": coef}
        return g
    raise ValueError(f"method must be 'hessian' or 'strain', got {method!r}")


# --------------------------------------------------------------------------
# modes
# --------------------------------------------------------------------------

def moments_of_inertia(packing):
    """Mass (area, unit areal density) and moment of inertia about the centre per particle.

    See :func:`pyjam.shapes.moments_of_inertia` (ellipse ``m (a^2 + b^2) / 16``,
    disk ``m b^2 / 8``, dimer: the union of its two disks, exactly).
    """
    return shapes.moments_of_inertia(packing.shape, packing.alpha, packing.sizes)


@dataclasses.dataclass
class Modes:
    """Vibrational modes: ``H e = omega^2 M e`` with M = diag(m, m, I) per kept particle.

    Attributes
    ----------
    eigenvalues : ndarray (k,)
        omega^2 in increasing order (units eps / (mass b^2)); the lowest two are ~0
        (translations), then one per rotational rattler of dimers.
    eigenvectors : ndarray (M, k)
        Columns, M-orthonormal (e^T M e = 1), coordinates ordered as in :class:`Hessian`.
    particles : ndarray of int
        Non-rattlers.
    dof : int
    solver : {"dense", "shift-invert"}
    """
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    particles: np.ndarray
    dof: int
    solver: str = "dense"

    def count_soft(self, threshold):
        """Number of modes with 0 < omega^2 < threshold (translations excluded)."""
        w = self.eigenvalues[2:]
        return int(np.sum(w < threshold))


def _mass_diagonal(packing, h, mass_weighted):
    if not mass_weighted:
        return np.ones(h.n_coordinates)
    m, inertia = moments_of_inertia(packing)
    cols = [m, m] + ([inertia] if h.dof == 3 else [])
    return np.column_stack(cols)[h.particles].ravel()


def _lowest_sparse(H, mdiag, k, sigma_rel=1e-8, block=1):
    """The k eigenpairs of H e = w M e nearest sigma = -sigma_rel * max(diag H / M) (shift-invert;
    ``H - sigma M`` factorized by :func:`pyjam.linalg.factorize` in blocks of ``block``)."""
    n = H.shape[0]
    md = np.ones(n) if mdiag is None else mdiag
    scale = float(np.max(H.diagonal() / md))
    sigma = -sigma_rel * scale
    shifted = sp.csc_array(H - sigma * sp.diags_array(md))
    lu = linalg.factorize(shifted, block=block)
    opinv = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    Mop = None if mdiag is None else sp.diags_array(md).tocsr()
    w, v = spla.eigsh(H, k=k, M=Mop, sigma=sigma, which="LM", OPinv=opinv, tol=0.0,
                      v0=np.ones(n) / math.sqrt(n))
    order = np.argsort(w)
    return w[order], v[:, order]


def modes(packing, k=None, *, hessian_method=None, step=None, mass_weighted=True, dense_limit=DENSE_LIMIT,
          rattler_threshold=3, on_failure="warn"):
    """Eigenvalues and eigenvectors of the (mass-weighted) Hessian of the non-rattlers.

    Parameters
    ----------
    k : int, optional
        Number of lowest modes. None: all of them (dense; refused above
        ``DENSE_MAX`` coordinates).
    hessian_method, step
        As in :func:`shear_modulus` (default: analytic).
    mass_weighted : bool
        Solve ``H e = omega^2 M e``, M = diag(m, m, I) (:func:`moments_of_inertia`);
        otherwise ``H e = w e``.
    dense_limit : int
        Up to this many coordinates (default :data:`DENSE_LIMIT` = 2000) dense
        ``scipy.linalg.eigh``; above, the lowest k by sparse shift-invert
        (``scipy.sparse.linalg.eigsh``, sigma slightly below 0, the shifted matrix
        factorized by :func:`pyjam.linalg.factorize`).
    """
    if hessian_method is None:
        hessian_method = "fd" if step is not None else "analytic"
    h = hessian(packing, hessian_method, step=step, rattler_threshold=rattler_threshold, on_failure=on_failure)
    M = h.n_coordinates
    if k is not None:
        if isinstance(k, bool) or int(k) != k or not 1 <= k:
            raise ValueError(f"k must be a positive integer, got {k!r}")
        k = min(int(k), M)
    elif M > DENSE_MAX:
        raise ValueError(f"modes(k=None) asks for all {M} modes densely (more than DENSE_MAX = {DENSE_MAX} "
                         f"coordinates); pass k for the lowest k by sparse shift-invert")
    mdiag = _mass_diagonal(packing, h, mass_weighted)
    if M == 0:
        return Modes(np.zeros(0), np.zeros((0, 0)), h.particles, h.dof)
    if k is None or M <= dense_limit or k >= M - 1:
        s = 1.0 / np.sqrt(mdiag)
        Hs = h.matrix.toarray() * s[:, None] * s[None, :]
        if k is None:
            w, v = scipy.linalg.eigh(Hs)
        else:
            w, v = scipy.linalg.eigh(Hs, subset_by_index=[0, k - 1])
        return Modes(w, v * s[:, None], h.particles, h.dof, "dense")
    w, v = _lowest_sparse(h.matrix, mdiag if mass_weighted else None, k, block=h.dof)
    # M-orthonormal columns (ARPACK's are to its tolerance; make it exact)
    v = v / np.sqrt(np.sum(v * v * mdiag[:, None], axis=0))[None, :]
    return Modes(w, v, h.particles, h.dof, "shift-invert")
