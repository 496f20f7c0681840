"""The exact sparse Hessian (pyjam_hessian / pyjam.hessian): derivatives, zero modes, response.

Oracles
-------
* Central differences of the analytic gradient (``EnergyModel.energy_gradient``), with the
  step rule of the finite-difference Hessian (:func:`pyjam.hessian.fd_step`: half the smallest
  overlap or gap, so no contact opens or closes inside the stencil).
* For single pairs at extreme shapes, the Perram-Wertheim energy in 50-digit arithmetic
  (mpmath), differentiated numerically: independent of every double-precision formula.
* The closed-form disk and dimer pair Hessians (:func:`pyjam.testing.closed_form_response`).
* Differences along the affine shear (Eqs. 2-3, ``pyjam.affine_shear``) and the affine
  compression ``r -> s r`` (box and centres scaled, orientations fixed) for Xi, d2E/dgamma2
  and their compression analogues; the strain route for G.
* Exact counting: two translations; one more zero mode per rotational rattler of dimers
  (rotation about the centre of the one monomer that carries all the contacts).
"""
import math
import warnings

import numpy as np
import pytest
import scipy.optimize
import scipy.sparse as sp

import pyjam
import pyjam.hessian as _hessian_module  # noqa: F401  (pyjam.hessian is also the function)
from pyjam.errors import ConvergenceError, ConvergenceWarning
from pyjam.geometry import squared_distance_ratios
from pyjam.minimize import minimize
from pyjam.testing import closed_form_response

Hm = __import__("sys").modules["pyjam.hessian"]
_api = pyjam._core.pyjam_api
_states = {}


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def relaxed(shape, alpha, phi, seed, n=48):
    """A force-balanced state above jamming: random start at phi, FIRE to max force 1e-13."""
    key = (shape, alpha, phi, seed, n)
    if key not in _states:
        q, res = minimize(pyjam.random_packing(shape, alpha, n, phi, seed), "fire", ftol=1e-13)
        assert res.converged
        _states[key] = q
    return _states[key].copy()


def coo_dense(p):
    """(H dense, xi, xi_c, e_gg, e_ss) from EnergyModel.hessian_coo, all particles, no checks."""
    rows, cols, vals, xi, xi_c, e_gg, e_ss = p.model().hessian_coo(p.coordinates())
    m = p.n * p.dof_per_particle
    return sp.coo_array((vals, (rows, cols)), shape=(m, m)).toarray(), xi, xi_c, e_gg, e_ss


def fd_hessian(p, step):
    """Central differences of the analytic gradient, one column per coordinate."""
    model, q0, rl = p.model(), p.coordinates(), np.ones(p.n)
    m = q0.size
    H = np.empty((m, m))
    for k in range(m):
        qp, qm = q0.copy().ravel(), q0.copy().ravel()
        qp[k] += step
        qm[k] -= step
        H[:, k] = (model.energy_gradient(qp.reshape(q0.shape), rl)[1].ravel()
                   - model.energy_gradient(qm.reshape(q0.shape), rl)[1].ravel()) / (2 * step)
    return H


def rel_max(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def two_particles(shape, alpha, b_i, b_j, theta_i, theta_j, direction, overlap, strain=0.0):
    """Two particles whose centre separation r_ij points along ``direction`` (radians), placed
    so that the most overlapping pair (monomer pair for dimers) has 1 - r/sigma = ``overlap``.
    The pair straddles the top/bottom boundary, so the Lees-Edwards shift enters."""
    e = np.array([math.cos(direction), math.sin(direction)])
    a_i, a_j = alpha * b_i, alpha * b_j

    def excess(t):
        one = np.ones(1)
        ratio = squared_distance_ratios(shape, (t * e)[None, :], theta_i * one, theta_j * one, a_i * one, b_i * one,
                                        a_j * one, b_j * one)
        return math.sqrt(float(ratio.min())) - (1.0 - overlap)

    t = scipy.optimize.brentq(excess, 1e-3 * b_i, 0.5 * (a_i + a_j) * 1.001, xtol=1e-15, rtol=1e-15)
    box = 4.0 * max(a_i, a_j) + 4.0
    ri = np.array([0.37 * box, 0.1 * b_i])
    rj = ri - t * e
    if rj[1] < 0:           # represent j by its image across the bottom: (x + gamma L, y + L)
        rj += [strain * box, box]
    return pyjam.Packing(shape, alpha, np.array([ri, rj]), [theta_i, theta_j], [b_i, b_j], box, strain)


def assert_matches_fd(p, rtol):
    H, *_ = coo_dense(p)
    Hf = fd_hessian(p, Hm.fd_step(p))
    assert np.max(np.abs(H)) > 0
    assert rel_max(H, Hf) < rtol, rel_max(H, Hf)
    return H


# --------------------------------------------------------------------------
# single pairs against central differences
# --------------------------------------------------------------------------

# Measured against central differences (fd_step rule): 1.3e-10 ... 2.6e-9 of max|H| over these cases
# (the largest near contact, where the step is 5e-7: rounding of the gradient differences).
PAIR_RTOL = 2e-7
PAIRS = [
    # shape, alpha, b_i, b_j, theta_i, theta_j, direction, overlap, strain
    ("disk", 1.0, 1.0, 1.0, 0.0, 0.0, 0.3, 1e-2, 0.0),
    ("disk", 1.0, 1.0, 1.4, 0.0, 0.0, 2.0, 1e-6, 0.37),                  # near contact
    ("disk", 1.0, 1.0, 10.0, 0.0, 0.0, -1.1, 0.4, 1.3),                  # deep, very different sizes
    ("ellipse", 1.0, 1.0, 1.4, 0.3, 1.2, 0.7, 1e-3, 0.37),               # alpha exactly 1
    ("ellipse", 1.0 + 1e-9, 1.0, 1.0, 0.3, 1.9, 0.7, 1e-3, 0.0),
    ("ellipse", 1.002, 1.4, 1.0, 2.0, 0.1, -0.4, 1e-3, 1.3),
    ("ellipse", 1.5, 1.0, 1.4, 0.4, 0.4, 0.4 + math.pi / 2, 1e-2, 0.37),   # parallel, side by side
    ("ellipse", 1.5, 1.0, 1.0, 0.4, 0.4, 0.4, 1e-2, 0.0),                # parallel, end to end
    ("ellipse", 1.5, 1.4, 1.0, 0.0, math.pi / 2, 0.0, 1e-2, 0.0),        # perpendicular (T), axis-aligned
    ("ellipse", 1.5, 1.0, 1.4, 0.3, 1.0, 2.2, 1e-6, 1.3),                # near contact
    ("ellipse", 1.5, 1.0, 1.4, 0.3, 1.0, 2.2, 0.6, 0.37),                # deep overlap
    ("ellipse", 3.0, 1.0, 1.4, 0.2, 2.5, 1.0, 1e-3, 0.37),
    ("ellipse", 3.0, 1.0, 8.0, 1.2, 0.1, -2.0, 5e-2, 0.0),               # very different sizes
    ("dimer", 1.0, 1.0, 1.4, 0.3, 1.2, 0.8, 1e-2, 0.37),                 # alpha 1: coincident monomers
    ("dimer", 1.5, 1.0, 1.4, 0.3, 1.2, 0.8, 1e-6, 1.3),
    ("dimer", 1.5, 1.0, 1.0, 0.5, 0.5, 0.5, 0.3, 0.0),                   # end to end, deep
    ("dimer", 2.0, 1.4, 1.0, 0.1, 1.7, 2.9, 1e-2, 0.37),
    ("dimer", 2.0, 1.0, 1.0, 0.0, 0.0, math.pi / 2, 0.5, 0.0),           # parallel, all four monomer pairs
]


@pytest.mark.parametrize("shape,alpha,b_i,b_j,theta_i,theta_j,direction,overlap,strain", PAIRS)
def test_pair_hessian_matches_central_differences(shape, alpha, b_i, b_j, theta_i, theta_j, direction,
                                                  overlap, strain):
    p = two_particles(shape, alpha, b_i, b_j, theta_i, theta_j, direction, overlap, strain)
    c = p.contacts()
    assert len(c) >= 1 and float(c.overlap.max()) == pytest.approx(overlap, rel=1e-6)
    H = assert_matches_fd(p, PAIR_RTOL)
    np.testing.assert_array_equal(H, H.T)
    d = p.dof_per_particle
    # Newton's third law: the (i,j) translation block is minus the (i,i) one
    np.testing.assert_allclose(H[:2, d:d + 2], -H[:2, :2], rtol=0, atol=1e-15 * np.max(np.abs(H)))
    t = np.zeros((2 * d, 2))
    t[0::d, 0] = t[1::d, 1] = 1.0
    assert np.max(np.abs(H @ t)) < 1e-13 * np.max(np.abs(H))
    if shape != "disk" and alpha == 1.0:
        # orientations do not enter at alpha = 1: theta rows vanish exactly
        assert np.all(H[2::3] == 0.0)


# --------------------------------------------------------------------------
# single ellipse pairs against 50-digit arithmetic
# --------------------------------------------------------------------------

def _pw_energy_mp(mp, p, a_i, b_i, a_j, b_j):
    rx, ry, ti, tj = p

    def shape_matrix(t, a, b):
        u = mp.matrix([[mp.cos(t)], [mp.sin(t)]])
        v = mp.matrix([[-mp.sin(t)], [mp.cos(t)]])
        return (mp.mpf(a) / 2) ** 2 * u * u.T + (mp.mpf(b) / 2) ** 2 * v * v.T

    A, B, r = shape_matrix(ti, a_i, b_i), shape_matrix(tj, a_j, b_j), mp.matrix([[rx], [ry]])

    def w(lam):
        return mp.inverse((1 - lam) * A + lam * B) * r

    def dF(lam):          # (1 - 2 lam) r^T M^-1 r - lam (1 - lam) w^T (B - A) w, decreasing in lam
        x = w(lam)
        return (1 - 2 * lam) * (r.T * x)[0] - lam * (1 - lam) * (x.T * (B - A) * x)[0]

    lam = mp.findroot(dF, (mp.mpf("1e-30"), 1 - mp.mpf("1e-30")), solver="illinois", verify=False,
                       maxsteps=400)
    f = lam * (1 - lam) * (r.T * w(lam))[0]
    return (1 - mp.sqrt(f)) ** 2 / 2


@pytest.mark.parametrize("alpha,b_j,theta_j,direction,overlap", [
    (100.0, 1.0, 1.4, 0.9, 1e-3),          # needles: nothing may cancel at alpha = 100
    (1.0 + 1e-9, 1.4, 2.0, 0.4, 1e-3),     # one part in 1e9 from a disk
    (1.5, 30.0, 0.7, -2.2, 1e-2),          # size ratio 30 (lambda* near 0 or 1)
])
def test_ellipse_pair_hessian_against_high_precision(alpha, b_j, theta_j, direction, overlap):
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 50
    p = two_particles("ellipse", alpha, 1.0, b_j, 0.3, theta_j, direction, overlap)
    H, *_ = coo_dense(p)
    rij = pyjam.geometry.minimum_image(p.positions[0] - p.positions[1], p.box, p.strain)
    p0 = [mp.mpf(float(rij[0])), mp.mpf(float(rij[1])), mp.mpf(0.3), mp.mpf(theta_j)]
    args = (alpha, 1.0, alpha * b_j, b_j)
    eps = mp.mpf("1e-15")
    K = np.zeros((4, 4))
    for k in range(4):
        for m in range(k, 4):
            def v(sk, sm, k=k, m=m):
                q = list(p0)
                q[k] += sk * eps
                q[m] += sm * eps
                return _pw_energy_mp(mp, q, *args)
            K[k, m] = K[m, k] = float((v(1, 1) - v(1, -1) - v(-1, 1) + v(-1, -1)) / (4 * eps * eps))
    # pair coordinates (r_x, r_y, theta_i, theta_j) -> the 6 x 6 particle Hessian
    J = np.zeros((4, 6))
    J[0, 0], J[1, 1], J[2, 2], J[0, 3], J[1, 4], J[3, 5] = 1, 1, 1, -1, -1, 1
    ref = J.T @ K @ J
    # measured: 2.8e-15 (alpha 100), 1.9e-16 (1 + 1e-9), 8.0e-16 (size ratio 30) of max|H|
    assert rel_max(H, ref) < 1e-12


# --------------------------------------------------------------------------
# whole packings against central differences and the closed forms
# --------------------------------------------------------------------------

@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("ellipse", 1.0), ("ellipse", 1.002), ("ellipse", 1.5),
                                         ("ellipse", 3.0), ("dimer", 1.0), ("dimer", 1.5), ("dimer", 2.0)])
@pytest.mark.parametrize("strain", [0.37, 1.3])
def test_packing_hessian_matches_central_differences(shape, alpha, strain):
    """Unrelaxed random packings (deep and shallow overlaps, both sizes) under Lees-Edwards strain.
    Measured: 1.3e-10 ... 5.5e-10 of max|H|; asymmetry <= 3e-17 of max|H| before symmetrization."""
    p = pyjam.random_packing(shape, alpha, 24, 0.8, 7)
    p.strain = strain
    assert len(p.contacts()) > 10
    H = assert_matches_fd(p, 2e-7)
    assert np.max(np.abs(H - H.T)) <= 1e-15 * np.max(np.abs(H))


@pytest.mark.parametrize("shape,alpha,phi,seed", [("disk", 1.0, 0.86, 2), ("dimer", 1.5, 0.88, 1),
                                                  ("dimer", 2.0, 0.84, 1)])
def test_hessian_equals_closed_form_pair_hessians(shape, alpha, phi, seed):
    """Disks and dimers: the Fortran Hessian, Xi and d2E/dgamma2 equal the closed forms of
    pyjam.testing.closed_form_response to rounding (measured: H <= 3.4e-16 of max|H|, Xi <= 5.4e-16, E_gg 2.2e-16)."""
    q = relaxed(shape, alpha, phi, seed)
    h = pyjam.hessian(q)
    H, xi, e_gg = closed_form_response(q, h.particles)
    assert isinstance(h.matrix, sp.csr_array) and h.method == "analytic"
    assert rel_max(h.matrix.toarray(), H) < 1e-12
    assert rel_max(h.xi, xi) < 1e-12
    assert h.e_gg == pytest.approx(e_gg, rel=1e-12)


def test_analytic_and_fd_methods_agree():
    q = relaxed("ellipse", 1.5, 0.92, 1)
    ha, hf = pyjam.hessian(q), pyjam.hessian(q, "fd")
    assert hf.method == "fd" and hf.step == hf.fd_step_used > 0
    assert ha.step == pytest.approx(hf.step)          # the fd rule, evaluated on demand
    np.testing.assert_array_equal(ha.particles, hf.particles)
    # measured: H 6.7e-10, Xi 5.2e-9, E_gg 5.8e-12, Xi_c 2.6e-9, E_ss 2.5e-12 (the fd rounding)
    assert rel_max(ha.matrix.toarray(), hf.matrix.toarray()) < 1e-7
    assert rel_max(ha.xi, hf.xi) < 1e-6
    assert rel_max(ha.xi_compression, hf.xi_compression) < 1e-6
    assert ha.e_gg == pytest.approx(hf.e_gg, rel=1e-6)
    assert ha.e_ss == pytest.approx(hf.e_ss, rel=1e-6)


def test_sparse_layout_and_exact_symmetry():
    q = relaxed("ellipse", 1.5, 0.92, 2)
    h = pyjam.hessian(q)
    H = h.matrix
    assert (H != H.T).nnz == 0
    c = q.contacts()
    pairs = {(min(i, j), max(i, j)) for i, j in zip(c.i, c.j)}
    # O(N) storage: one 3 x 3 block per particle and two per contacting pair
    assert H.nnz <= 9 * (len(h.particles) + 2 * len(pairs))
    assert h.index(int(h.particles[3]), 2) == 3 * 3 + 2
    with pytest.raises(ValueError, match="not in this Hessian"):
        h.index(10 ** 6, 0)


# --------------------------------------------------------------------------
# affine paths: shear (Eqs. 2-3) and compression
# --------------------------------------------------------------------------

def _scaled(p, s):
    q = p.copy()
    q.box = q.box * s
    q.positions = q.positions * s
    return q


@pytest.mark.parametrize("shape,alpha,strain", [("disk", 1.0, 0.37), ("ellipse", 1.5, 1.3), ("ellipse", 3.0, 0.0),
                                                ("dimer", 1.5, 0.37), ("dimer", 2.0, 1.3)])
def test_xi_and_second_derivatives_along_the_affine_paths(shape, alpha, strain):
    """Xi, d2E/dgamma2, Xi_c, d2E/d(ln s)^2 against differences along the paths themselves.
    dE/dgamma and dE/dln s (virial forms) are first checked against differences of E.
    Measured: Xi 5.9e-10 ... 2.0e-9, E_gg 5e-11 ... 1.5e-9, Xi_c 1.8e-10 ... 5.3e-10, E_ss 3.6e-11 ... 6.6e-11;
    dE/dgamma and dE/dln s against energy differences 4e-13 ... 1.4e-7 (rounding of E, ~1e-16 E / step)."""
    p = pyjam.random_packing(shape, alpha, 24, 0.8, 11)
    p.strain = strain
    _, xi, xi_c, e_gg, e_ss = coo_dense(p)
    d = p.dof_per_particle
    hs = Hm.fd_step(p)
    sp_, sm = pyjam.affine_shear(p.copy(), hs), pyjam.affine_shear(p.copy(), -hs)
    # energy differences carry a rounding error of ~ 1e-16 E / step
    e_abs = 20 * 2.2e-16 * p.energy() / hs
    assert Hm._dE_dgamma(p) == pytest.approx((sp_.energy() - sm.energy()) / (2 * hs), rel=1e-7, abs=e_abs)
    xi_fd = (sp_.gradient()[:, :d].ravel() - sm.gradient()[:, :d].ravel()) / (2 * hs)
    assert rel_max(xi, xi_fd) < 1e-6
    assert e_gg == pytest.approx((Hm._dE_dgamma(sp_) - Hm._dE_dgamma(sm)) / (2 * hs), rel=1e-6)
    cp, cm = _scaled(p, math.exp(hs)), _scaled(p, math.exp(-hs))
    assert Hm._dE_dlns(p) == pytest.approx((cp.energy() - cm.energy()) / (2 * hs), rel=1e-7, abs=e_abs)
    xic_fd = (cp.gradient()[:, :d].ravel() - cm.gradient()[:, :d].ravel()) / (2 * hs)
    assert rel_max(xi_c, xic_fd) < 1e-6
    assert e_ss == pytest.approx((Hm._dE_dlns(cp) - Hm._dE_dlns(cm)) / (2 * hs), rel=1e-6)
    # both Xi are orthogonal to the translations (every pair adds +-)
    for v in (xi, xi_c):
        assert abs(v[0::d].sum()) < 1e-12 * np.abs(v).max() and abs(v[1::d].sum()) < 1e-12 * np.abs(v).max()


# --------------------------------------------------------------------------
# zero modes
# --------------------------------------------------------------------------

@pytest.mark.parametrize("shape,alpha,phi,seed", [("disk", 1.0, 0.86, 2), ("ellipse", 1.5, 0.92, 1),
                                                  ("dimer", 1.5, 0.88, 2)])
def test_two_translation_zero_modes(shape, alpha, phi, seed):
    q = relaxed(shape, alpha, phi, seed)
    h = pyjam.hessian(q)
    t = Hm._translations(len(h.particles), h.dof)
    wmax = float(np.abs(h.matrix.toarray()).max())
    assert np.max(np.abs(h.matrix @ t)) < 1e-13 * wmax
    st = q.contact_statistics()
    w = pyjam.modes(q).eigenvalues
    nzero = int(np.sum(np.abs(w) < 1e-10 * w.max()))
    assert nzero == 2 + st["n_rotational_rattlers"]
    assert w[nzero] > 1e-6 * w.max()


def test_rotational_rattlers_add_one_zero_mode_each():
    """Dimers alpha = 1.5 (random start at phi = 0.88, seed 1, relaxed): N_u = 2 dimers carry all
    their contacts on one monomer. Each gives an exact zero mode, the rotation about that monomer's
    centre (delta theta = 1, delta r = -s d u'); with them 2 + N_u zero modes."""
    q = relaxed("dimer", 1.5, 0.88, 1)
    st = q.contact_statistics()
    assert st["n_rattlers"] == 0 and st["n_rotational_rattlers"] == 2
    h = pyjam.hessian(q)
    H = h.matrix
    c = q.contacts()
    d = 0.5 * (q.major_axes - q.sizes)
    for k in np.flatnonzero(st["rotational_rattlers"]):
        used = set(c.k_i[c.i == k]) | set(c.k_j[c.j == k])
        assert len(used) == 1
        s = 1.0 if used.pop() == 0 else -1.0
        e = np.zeros(H.shape[0])
        th = q.angles[k]
        e[3 * k: 3 * k + 3] = [s * d[k] * math.sin(th), -s * d[k] * math.cos(th), 1.0]
        assert np.max(np.abs(H @ e)) < 1e-12 * np.abs(H).max()
        assert k in h.particles[h.rotational_rattlers]
    w = pyjam.modes(q).eigenvalues
    assert int(np.sum(np.abs(w) < 1e-10 * w.max())) == 4
    # the sparse route pins them and still gives the linear response
    g, det = pyjam.shear_modulus(q, return_details=True)
    assert det["n_zero_modes"] == 4 and det["n_negative"] == 0
    H_cf, xi_cf, e_gg_cf = closed_form_response(q, h.particles)
    wd, vd = np.linalg.eigh(H_cf)
    ok = wd > 1e-10 * wd.max()
    g_pinv = (e_gg_cf - float(np.sum((vd[:, ok].T @ xi_cf) ** 2 / wd[ok]))) / q.box ** 2
    assert g == pytest.approx(g_pinv, rel=1e-9)        # measured 5.1e-13


# --------------------------------------------------------------------------
# shear modulus and modes
# --------------------------------------------------------------------------

@pytest.mark.parametrize("shape,alpha,phi,seed", [("ellipse", 1.5, 0.92, 3), ("dimer", 1.5, 0.88, 2),
                                                  ("disk", 1.0, 0.86, 3)])
def test_shear_modulus_hessian_route_equals_strain_route(shape, alpha, phi, seed):
    """Sparse-solve G against quasistatic shear (+-4 relaxed steps of 1e-7, quadratic fit).
    Measured relative differences: strain route 4.8e-7 ... 2.6e-6, hessian_method="fd" 1.1e-10 ... 4.2e-8."""
    q = relaxed(shape, alpha, phi, seed)
    g_h, det = pyjam.shear_modulus(q, return_details=True)
    assert det["n_negative"] == 0 and det["step"] is None
    g_s = pyjam.shear_modulus(q, "strain", strain_step=1e-7)
    assert g_h == pytest.approx(g_s, rel=1e-5)
    assert g_h == pytest.approx(pyjam.shear_modulus(q, hessian_method="fd"), rel=1e-5)


def test_modes_dense_and_sparse_agree():
    q = relaxed("ellipse", 1.5, 0.92, 1)
    k = 12
    md = pyjam.modes(q, k)
    ms = pyjam.modes(q, k, dense_limit=0)
    assert md.solver == "dense" and ms.solver == "shift-invert"
    full = pyjam.modes(q).eigenvalues
    wmax = full.max()
    np.testing.assert_allclose(md.eigenvalues, full[:k], rtol=0, atol=1e-12 * wmax)
    # measured agreement 3.7e-15 of the largest eigenvalue
    np.testing.assert_allclose(ms.eigenvalues, md.eigenvalues, rtol=0, atol=1e-11 * wmax)
    mass, inertia = Hm.moments_of_inertia(q)
    M = np.column_stack([mass, mass, inertia])[ms.particles].ravel()
    np.testing.assert_allclose(ms.eigenvectors.T @ (M[:, None] * ms.eigenvectors), np.eye(k), atol=1e-9)
    # non-degenerate modes (beyond the translations): the same vectors up to sign
    overlap = np.abs(np.sum(ms.eigenvectors[:, 2:] * M[:, None] * md.eigenvectors[:, 2:], axis=0))
    np.testing.assert_allclose(overlap, 1.0, atol=1e-6)


# --------------------------------------------------------------------------
# states without a meaningful linear response, and bad input
# --------------------------------------------------------------------------

def test_unjammed_state_is_reported():
    p = pyjam.random_packing("disk", 1.0, 30, 0.3, 1, overlap_free=True)
    assert len(p.contacts()) == 0
    with pytest.raises(ConvergenceError, match="no contact network"):
        pyjam.hessian(p, on_failure="raise")
    with pytest.warns(ConvergenceWarning, match="no contact network"):
        g = pyjam.shear_modulus(p)
    assert g == 0.0


def test_overlaps_at_round_off_are_reported():
    """Dimers alpha = 1.5 from phi = 0.88, seed 3, relaxed: V/N = 4e-26, smallest overlap 1e-14:
    at, not above, jamming."""
    q = relaxed("dimer", 1.5, 0.88, 3)
    assert float(q.contacts().overlap.min()) < 1e-13
    with pytest.raises(ConvergenceError, match="round-off"):
        pyjam.hessian(q, on_failure="raise")
    with pytest.warns(ConvergenceWarning, match="round-off"):
        pyjam.modes(q)


def test_force_unbalanced_state_is_reported():
    p = pyjam.random_packing("ellipse", 1.5, 24, 0.9, 1)
    with pytest.raises(ConvergenceError, match="not at force balance"):
        pyjam.shear_modulus(p, on_failure="raise")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        pyjam.hessian(relaxed("ellipse", 1.5, 0.92, 1))       # a relaxed state passes quietly


def test_unstable_state_is_reported():
    """A row of disks compressed along x: force balanced by symmetry, but buckling
    (negative transverse stiffness -h / (sigma r) per contact)."""
    n, L = 6, 5.7
    p = pyjam.Packing("disk", 1.0, np.column_stack([np.arange(n) * L / n + 0.3, np.full(n, 2.0)]),
                      np.zeros(n), np.ones(n), L)
    assert np.max(np.abs(p.gradient())) < 1e-14
    w = pyjam.modes(p, rattler_threshold=2).eigenvalues
    assert w[0] < -1e-3 * w.max()
    with pytest.raises(ConvergenceError, match="negative eigenvalue"):
        pyjam.shear_modulus(p, rattler_threshold=2, on_failure="raise")
    with pytest.warns(ConvergenceWarning, match="negative eigenvalue"):
        _, det = pyjam.shear_modulus(p, rattler_threshold=2, return_details=True)
    assert det["n_negative"] == int(np.sum(np.linalg.eigvalsh(pyjam.hessian(p, rattler_threshold=2)
                                                              .matrix.toarray()) < -1e-10))


def test_bad_arguments():
    q = relaxed("disk", 1.0, 0.86, 2)
    with pytest.raises(ValueError, match="method"):
        pyjam.hessian(q, "exact")
    with pytest.raises(ValueError, match="step"):
        pyjam.hessian(q, step=1e-8)
    with pytest.raises(ValueError, match="on_failure"):
        pyjam.hessian(q, on_failure="ignore")
    with pytest.raises(ValueError, match="k must be"):
        pyjam.modes(q, 0)
    with pytest.raises(ValueError, match="q must have shape"):
        q.model().hessian_coo(np.zeros((3, 2)))


def _facade_args(shape="ellipse", n_pairs_slots=16, **over):
    """Arguments of pyjam_api.hessian_coo for two overlapping particles, workspace sized by the core."""
    sid = {"disk": 0, "dimer": 1, "ellipse": 2}[shape]
    nd = 2 if shape == "disk" else 3
    nsites, nwork, nstate, nstats, nrec, info = _api.workspace_sizes(sid, 2)
    assert info == 0
    q = np.array([[3.0, 3.0, 0.3], [3.9, 3.2, 1.0]])[:, :nd].T.copy(order="F")
    args = dict(shape_id=sid, q=q, a=np.array([1.5, 1.5]) if shape != "disk" else np.ones(2), b=np.ones(2),
                box=10.0, g=0.0, skin=0.3, tol=1e-12, maxit=60, ref=np.zeros((2, nsites), order="F"),
                g_ref=np.zeros(1), pairs=np.zeros((2, n_pairs_slots), dtype=np.int32, order="F"),
                state=np.array([-1, 0, 0], dtype=np.int64), work=np.zeros((2, nwork), order="F"))
    args.update(over)
    maxnnz = 4 * nd * nd * args["pairs"].shape[1]
    args.update(rows=np.empty(maxnnz, np.int32), cols=np.empty(maxnnz, np.int32), vals=np.empty(maxnnz))
    return args


def test_fortran_facade_validates_its_input():
    """The facade's codes are those of energy_gradient (pyjam_status), each refused before anything is
    computed; only 1 (pair list full) asks for a retry. The old work(2, 3n) layout is refused for disks
    and ellipses (it was read past the end of their scratch)."""
    import pyjam.energy as energy_mod

    def call(shape="ellipse", **over):
        args = _facade_args(shape, **over)
        state0 = args["state"].copy()
        nnz, xi, xi_c, e_gg, e_ss, nsing, nfail, info = _api.hessian_coo(**args)
        if info != 0:   # nothing computed, nothing built
            assert nnz == 0 and np.all(xi == 0) and np.all(xi_c == 0) and e_gg == 0 and e_ss == 0
            if info < 0:
                np.testing.assert_array_equal(args["state"], state0)
        return info, nnz, args

    for shape in ("disk", "dimer", "ellipse"):
        info, nnz, _ = call(shape)
        nd = 2 if shape == "disk" else 3
        assert info == 0 and nnz > 0 and nnz % (4 * nd * nd) == 0   # whole pair blocks
    q_nan = _facade_args()["q"].copy(order="F")
    q_nan[0, 1] = np.nan
    cases = [
        (dict(shape_id=3), -1), (dict(shape_id=0), -2),                         # disks have nd = 2
        (dict(ref=np.zeros((2, 3), order="F")), -4),
        (dict(work=np.zeros((2, 6), order="F")), -6),                           # the old 3n layout
        (dict(state=np.array([17, 0, 0], dtype=np.int64)), -7),                # beyond the list
        (dict(maxit=0), -9), (dict(tol=0.0), -10), (dict(tol=float("nan")), -10),
        (dict(box=float("inf")), -11), (dict(q=q_nan), -12),
        (dict(a=np.array([0.5, 1.5])), -14),                                   # a < b
        (dict(b=np.array([1.0, -1.0]), a=np.array([1.5, 1.5])), -14),
        (dict(box=2.9), -15), (dict(skin=-0.1), -16), (dict(g=0.7), -17),
    ]
    for over, code in cases:
        info, _, _ = call(**over)
        assert info == code, (over, info, code)
        assert energy_mod.status_message(info) != "unknown status code"
    assert call("disk", work=np.zeros((2, 6), order="F"))[0] == -6
    # too small COO buffers: refused up front (no partial fill, no retry code)
    args = _facade_args()
    for k in ("rows", "cols", "vals"):
        args[k] = args[k][:-1].copy()
    out = _api.hessian_coo(**args)
    assert out[-1] == -50 and out[0] == 0
    assert "4 nd^2 maxp" in energy_mod.status_message(-50)
    # a one-slot pair list that the pair does not fit: status 1 and the pairs needed
    info, _, args = call(pairs=np.zeros((2, 1), dtype=np.int32, order="F"), q=np.array(
        [[3.0, 3.0, 0.3], [3.9, 3.2, 1.0], [5.0, 3.0, 0.0]]).T.copy(order="F"), a=np.full(3, 1.5),
        b=np.ones(3), ref=np.zeros((2, 3), order="F"), work=np.zeros((2, 6), order="F"))
    assert info == 1 and args["state"][0] == -1 and args["state"][2] > 1


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)])
def test_far_coordinates_give_the_hessian_of_their_image(shape, alpha):
    """Centres 2^33 box lengths away, given to the model directly (Packing.coordinates() would wrap
    them first): the core wraps them into the box (exact remainders) before the pair list, the gradient
    and the Hessian see them, so the Hessian is that of the wrapped image, bit for bit."""
    p = relaxed(shape, alpha, 0.9, 3)
    assert p.strain == 0.0
    q = p.coordinates()
    far = q.copy()
    far[:, 0] += 2.0**33 * p.box
    far[:, 1] -= 2.0**33 * p.box
    assert np.max(np.abs(far[:, :2])) > 2.0**20 * p.box          # the core's far path
    image = far.copy()
    image[:, :2] = np.mod(far[:, :2], p.box)                      # exact remainders, as the core's wrap
    model = p.model()
    hf = model.hessian_coo(far)
    hw = model.hessian_coo(image)
    assert hf[0].size > 0
    for x, y in zip(hf, hw):
        np.testing.assert_array_equal(x, y)
    # the gradient sees the same image
    rl = np.ones(p.n)
    np.testing.assert_array_equal(model.energy_gradient(far, rl)[1], model.energy_gradient(image, rl)[1])
    # and the image is the state itself, up to the rounding of the far coordinates (ulp 1e-5)
    m = p.n * p.dof_per_particle
    H_image = sp.coo_array((hw[2], (hw[0], hw[1])), shape=(m, m)).toarray()
    assert rel_max(H_image, coo_dense(p)[0]) < 1e-3
