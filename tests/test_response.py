"""Linear response of relaxed packings: Hessian, shear modulus, modes, compression.

Oracles
-------
* A closed-form Hessian for DISKS and rigid DIMERS, derived here and built in
  numpy from ``Packing.contacts()`` (independent of the finite differences of
  ``pyjam.response.hessian``). Pair energy ``V = (1/2)(1 - r/sigma)^2`` of a
  contact separation ``rho``:
  ``dV/drho = -(h/sigma) e`` and
  ``d2V/drho drho = e e^T / sigma^2 - h / (sigma r) (I - e e^T)``,
  ``h = 1 - r/sigma``, ``e = rho / r``. For dimers ``rho`` joins monomer sites
  ``r_k = r + s d u(theta)`` (``s = +1`` for monomer 0, ``-1`` for monomer 1,
  ``d = b (alpha - 1)/2``, ``u = (cos, sin)``), so ``d rho / d theta_i =
  s_i d_i u'_i`` and ``d2 rho / d theta_i^2 = -s_i d_i u_i`` (rigid-body chain
  rule). Along the affine shear path of the seed's Eqs. 2-3 (centres
  ``x -> x + gamma y``, ``theta' = -sin^2 theta``, ``theta'' = 2 sin^3 theta
  cos theta``) the same algebra gives ``Xi = d(grad V)/d gamma`` and
  ``d2E/dgamma2``, hence a closed-form G.
* Exact counting (REFERENCE.md): disks have exactly two zero modes (the global
  translations) once rattlers are removed; a dimer whose contacts all sit on
  one monomer ("rotational rattler") adds one exact zero mode; hypostatic
  ellipse packings have ``N_c,iso - N_c`` quartic modes whose quadratic
  stiffness vanishes at onset and grows linearly with phi - phi_J (Schreck et
  al. 2012; the mechanism of the seed's beta = 1).
* The Schur complement: with the strain gamma as an extra coordinate, G < 0
  exactly when the extended Hessian [[H, Xi], [Xi^T, d2E/dgamma2]] has a
  negative eigenvalue while H itself does not (stable at fixed box, unstable
  to shear; Dagois-Bohy et al., PRL 109, 095703 (2012)). Such packings are
  common at N = 48 (measured: 12-50 % of disk packings at dphi 1e-5..1e-2).

Tolerances are stated per test with the measured value they leave margin to.
Small packings (N = 48, one N = 240 ensemble) keep the file under a minute.
"""

import math
import warnings

import numpy as np
import pytest

import pyjam
from pyjam import response as R
from pyjam.minimize import minimize, rotation_lengths

N = 48
LADDER = tuple(np.logspace(-5, -1, 9))      # 1e-5 ... 1e-1, 2 per decade
_jam_cache, _ladder_cache = {}, {}


# --------------------------------------------------------------------------
# cached packings
# --------------------------------------------------------------------------

def jammed(shape, alpha, seed, n=N):
    key = (shape, alpha, seed, n)
    if key not in _jam_cache:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            p = pyjam.jam(shape, alpha, n, seed)
        assert p.info["converged"], p.info["message"]
        _jam_cache[key] = p
    return _jam_cache[key]


def ladder(shape, alpha, seed, dphis=LADDER, n=N):
    """{dphi: Packing} along one compression ladder (states depend on the rungs asked for)."""
    key = (shape, alpha, seed, n, tuple(dphis))
    if key not in _ladder_cache:
        _ladder_cache[key] = dict(R.compression_ladder(jammed(shape, alpha, seed, n), list(dphis)))
    return _ladder_cache[key]


def rung(shape, alpha, seed, dphi, dphis=LADDER, n=N):
    lad = ladder(shape, alpha, seed, dphis, n)
    key = min(lad, key=lambda d: abs(math.log(d / dphi)))
    assert abs(key / dphi - 1) < 1e-9
    return lad[key]


def without_rattlers(q):
    """The same packing with the rattlers deleted (their coordinates and contacts)."""
    keep = np.flatnonzero(~q.contact_statistics()["rattlers"])
    return pyjam.Packing(q.shape, q.alpha, q.positions[keep], q.angles[keep], q.sizes[keep], q.box,
                         q.strain)


# --------------------------------------------------------------------------
# closed-form response of disks and dimers
# --------------------------------------------------------------------------

def closed_form_response(p, keep=None):
    """(H, Xi, e_gg) in closed form for disks or dimers, rows/columns of the ``keep`` particles.

    Coordinates per particle: (x, y) for disks, (x, y, theta) for dimers, as in
    :class:`pyjam.response.Hessian`. All contacts are summed (particles not in
    ``keep`` are held fixed, as in the finite-difference Hessian).
    """
    if p.shape not in ("disk", "dimer"):
        raise ValueError("closed form only for disks and dimers")
    c = p.contacts()
    dof = p.dof_per_particle
    n = p.n
    i, j = c.i, c.j
    b = np.asarray(p.sizes)
    sig = 0.5 * (b[i] + b[j])
    rij = c.rij
    if p.shape == "dimer":
        d = 0.5 * b * (p.alpha - 1.0)
        th = p.angles
        u = np.column_stack([np.cos(th), np.sin(th)])
        up = np.column_stack([-np.sin(th), np.cos(th)])
        th1 = -np.sin(th) ** 2                        # d theta / d gamma (affine rule)
        th2 = 2.0 * np.sin(th) ** 3 * np.cos(th)      # d2 theta / d gamma2
        si = np.where(c.k_i == 0, 1.0, -1.0) * d[i]
        sj = np.where(c.k_j == 0, 1.0, -1.0) * d[j]
        rho = rij + si[:, None] * u[i] - sj[:, None] * u[j]
    else:
        rho = rij.copy()
    r = np.linalg.norm(rho, axis=1)
    e = rho / r[:, None]
    h = 1.0 - r / sig
    np.testing.assert_allclose(h, c.overlap, rtol=1e-9, atol=1e-15)   # same contacts, same sites
    eye = np.eye(2)
    ee = e[:, :, None] * e[:, None, :]
    K = ee / sig[:, None, None] ** 2 - (h / (sig * r))[:, None, None] * (eye - ee)
    gv = -(h / sig)[:, None] * e                        # dV/drho
    nc = len(c)
    Ji = np.zeros((nc, 2, dof))
    Jj = np.zeros((nc, 2, dof))
    Ji[:, :, :2] = eye
    Jj[:, :, :2] = -eye
    rg = np.column_stack([rij[:, 1], np.zeros(nc)])     # d rij / d gamma (affine, Lees-Edwards)
    if p.shape == "dimer":
        Ji[:, :, 2] = si[:, None] * up[i]
        Jj[:, :, 2] = -sj[:, None] * up[j]
        rg = rg + si[:, None] * up[i] * th1[i, None] - sj[:, None] * up[j] * th1[j, None]
        rgg = (si[:, None] * (-u[i] * th1[i, None] ** 2 + up[i] * th2[i, None])
               - sj[:, None] * (-u[j] * th1[j, None] ** 2 + up[j] * th2[j, None]))
    H = np.zeros((n * dof, n * dof))
    xi = np.zeros(n * dof)
    KJi = np.einsum("kab,kbc->kac", K, Ji)
    KJj = np.einsum("kab,kbc->kac", K, Jj)
    Krg = np.einsum("kab,kb->ka", K, rg)
    e_gg = float(np.sum(rg * Krg))
    for k in range(nc):
        a, bb = dof * i[k], dof * j[k]
        H[a:a + dof, a:a + dof] += Ji[k].T @ KJi[k]
        H[bb:bb + dof, bb:bb + dof] += Jj[k].T @ KJj[k]
        H[a:a + dof, bb:bb + dof] += Ji[k].T @ KJj[k]
        H[bb:bb + dof, a:a + dof] += Jj[k].T @ KJi[k]
        xi[a:a + dof] += Ji[k].T @ Krg[k]
        xi[bb:bb + dof] += Jj[k].T @ Krg[k]
        if p.shape == "dimer":
            # d2 rho / d theta^2 and d(J)/d gamma terms, contracted with dV/drho
            H[a + 2, a + 2] += gv[k] @ (-si[k] * u[i[k]])
            H[bb + 2, bb + 2] += gv[k] @ (sj[k] * u[j[k]])
            xi[a + 2] += gv[k] @ (-si[k] * u[i[k]] * th1[i[k]])
            xi[bb + 2] += gv[k] @ (sj[k] * u[j[k]] * th1[j[k]])
    if p.shape == "dimer":
        e_gg += float(np.sum(gv * rgg))
    if keep is None:
        keep = np.arange(n)
    idx = (dof * np.asarray(keep)[:, None] + np.arange(dof)).ravel()
    return H[np.ix_(idx, idx)], xi[idx], e_gg


def modulus_from(H, xi, e_gg, L, dof, zero_tol=1e-9):
    """G = (e_gg - Xi^T H^+ Xi) / L^2 with translations and (near-)zero modes dropped."""
    t = R._translations(H.shape[0] // dof, dof)
    xi = xi - t @ (t.T @ xi)
    w, v = np.linalg.eigh(H)
    ok = w > zero_tol * np.abs(w).max()
    return (e_gg - float(np.sum((v[:, ok].T @ xi) ** 2 / w[ok]))) / L ** 2


def closed_form_G(p):
    q = without_rattlers(p)
    H, xi, e_gg = closed_form_response(q)
    return modulus_from(H, xi, e_gg, q.box, q.dof_per_particle)


def rel_max(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --------------------------------------------------------------------------
# Hessian against the closed form
# --------------------------------------------------------------------------

# States measured free of near-touching rattlers (see test_fd_hessian_with_rattler_touching_within_step).
# Measured FD error (default step) in max|H|: disks 3e-10 ... 6e-8, dimers 4e-10 ... 3e-8;
# Xi <= 2e-7, d2E/dgamma2 <= 4e-9. At dphi = 1e-5 it grows to 2e-7 ... 1.2e-6 (rounding:
# coordinates ~ L ~ 8 carry 2e-15 absolute error, divided by the step ~ 1e-10 ... 1e-9
# that the default rule picks there), so those states are not used here.
HESS_RTOL = 1e-6


@pytest.mark.parametrize("shape,alpha,seed,dphi", [
    ("disk", 1.0, 1, 1e-4), ("disk", 1.0, 1, 1e-2), ("disk", 1.0, 2, 1e-3), ("disk", 1.0, 1, 1e-1),
    ("dimer", 1.5, 1, 1e-3), ("dimer", 1.5, 1, 1e-2), ("dimer", 1.1, 2, 1e-2), ("dimer", 2.0, 1, 1e-3),
])
def test_fd_hessian_matches_closed_form(shape, alpha, seed, dphi):
    q = rung(shape, alpha, seed, dphi)
    h = R.hessian(q)
    H, xi, e_gg = closed_form_response(q, h.particles)
    assert h.dof == q.dof_per_particle
    assert h.matrix.shape == H.shape
    assert rel_max(h.matrix, H) < HESS_RTOL
    # the mixed strain derivative and d2E/dgamma2 (same FD step): measured <= 2e-7, 4e-9
    assert np.max(np.abs(h.xi - xi)) < 1e-6 * np.max(np.abs(xi))
    assert h.e_gg == pytest.approx(e_gg, rel=1e-6)


def test_fd_hessian_with_rattler_touching_within_step():
    """A rattler resting 1e-9 sigma from a kept particle must not stiffen the Hessian
    (it did before hessian() deleted rattlers: 4 of 70 disk Hessians at N=48 were off by
    8-19 % of max|H|, and translations were no longer zero modes)."""
    q = rung("disk", 1.0, 1, 1e-3).copy()      # one rattler, no contacts on it
    st = q.contact_statistics()
    (r,) = np.flatnonzero(st["rattlers"])
    x, L, b = q.positions, q.box, q.sizes
    dv = x[r] - x
    dv -= np.round(dv / L) * L
    dist = np.hypot(dv[:, 0], dv[:, 1])
    sig = 0.5 * (b[r] + b)
    gap = dist / sig - 1
    gap[r] = np.inf
    k = int(np.argmin(gap))
    # slide the rattler toward its nearest neighbour until the gap is 1e-9 sigma
    unit = dv[k] / dist[k]
    pos = q.positions.copy()
    pos[r] -= (dist[k] - sig[k] * (1 + 1e-9)) * unit
    q.positions = pos
    assert len(q.contacts()) == len(rung("disk", 1.0, 1, 1e-3).contacts())   # no new contact
    h = R.hessian(q)
    H, _, _ = closed_form_response(q, h.particles)
    t = R._translations(len(h.particles), 2)
    assert np.max(np.abs(h.matrix @ t)) < HESS_RTOL * np.max(np.abs(H))
    assert rel_max(h.matrix, H) < HESS_RTOL


@pytest.mark.parametrize("shape,alpha,seed,dphi", [
    ("disk", 1.0, 1, 1e-3), ("dimer", 1.5, 1, 1e-4), ("ellipse", 1.5, 1, 1e-4), ("ellipse", 1.5, 1, 1e-2),
])
def test_hessian_structure(shape, alpha, seed, dphi):
    """Symmetry (of the raw, unsymmetrized FD Jacobian), translations, and the disk layout."""
    dphis = (1e-4, 1e-2) if shape == "ellipse" else LADDER
    q = rung(shape, alpha, seed, dphi, dphis)
    h = R.hessian(q)
    H = h.matrix.toarray()          # a scipy.sparse CSR array since the analytic Hessian
    d = q.dof_per_particle
    keep = h.particles
    assert H.shape == (d * len(keep),) * 2 and h.xi.shape == (d * len(keep),)
    if shape == "disk":
        assert h.dof == 2                  # no rotational block at all
    np.testing.assert_array_equal(H, H.T)
    # raw FD Jacobian of the analytic gradient, columns of 6 particles: its asymmetry
    # tests that the gradient is the gradient of one energy (ellipses: PW envelope).
    # Measured: 1e-9 ... 3e-8 of max|H|.
    model, q0, rl = q.model(), q.coordinates(), np.ones(q.n)
    pos = {int(pi): k for k, pi in enumerate(keep)}
    for pi in keep[:: max(1, len(keep) // 6)][:6]:
        for c in range(d):
            qp, qm = q0.copy(), q0.copy()
            qp[pi, c] += h.step
            qm[pi, c] -= h.step
            col = (model.energy_gradient(qp, rl)[1][keep] - model.energy_gradient(qm, rl)[1][keep]).ravel()
            col /= 2 * h.step
            row_index = d * pos[int(pi)] + c
            assert np.max(np.abs(col - H[row_index])) < 1e-6 * np.max(np.abs(H))
    # global translations are zero modes (measured <= 1e-9 of max|H|)
    t = R._translations(len(keep), d)
    assert np.max(np.abs(H @ t)) < 1e-7 * np.max(np.abs(H))


# --------------------------------------------------------------------------
# shear modulus
# --------------------------------------------------------------------------

# Measured |G_hessian / G_strain - 1|: disks 2.9e-8 (1e-2), 9.3e-7 (1e-4); ellipses
# alpha = 1.5: 2.1e-7 (1e-2), 8.5e-6 (1e-4); dimers alpha = 1.5: 2.6e-8 (1e-2), 3.6e-7 (1e-3).
# Against the closed form: 3e-9 ... 1.1e-6. Where the smallest contact overlap is tiny the default FD step is
# rounding-limited (see test_default_fd_step_is_rounding_limited).
G_RTOL = 1e-4


@pytest.mark.parametrize("shape,alpha,seed,dphi", [
    ("disk", 1.0, 1, 1e-4), ("disk", 1.0, 1, 1e-2),
    ("ellipse", 1.5, 1, 1e-2),
    ("dimer", 1.5, 1, 1e-3), ("dimer", 1.5, 1, 1e-2),
])
def test_shear_modulus_methods_agree(shape, alpha, seed, dphi):
    dphis = (1e-4, 1e-2) if shape == "ellipse" else LADDER
    q = rung(shape, alpha, seed, dphi, dphis)
    g_h, det = R.shear_modulus(q, return_details=True)
    g_s = R.shear_modulus(q, "strain")
    assert det["n_negative"] == 0
    assert g_h == pytest.approx(g_s, rel=G_RTOL)
    if shape != "ellipse":
        # closed form (measured agreement 3e-9 ... 1.1e-6)
        assert g_h == pytest.approx(closed_form_G(q), rel=G_RTOL)


def test_default_fd_step_is_not_rounding_limited():
    """Dimers alpha = 1.5, seed 1, dphi = 1e-5: smallest contact overlap 2.3e-8. The old
    default step (1e-2 x smallest overlap = 2.3e-10) put G off by 1.3e-4; the current one
    (0.5 x min(overlap, gap) x b_min = 1.1e-8) by about 4e-6."""
    q = rung("dimer", 1.5, 1, 1e-5)
    g_ref = closed_form_G(q)
    # measured: default step 1.1e-8 -> 2.3e-6; step 1e-9 (rounding-limited) -> 4.8e-5
    err_default = abs(R.shear_modulus(q) / g_ref - 1)
    err_tiny = abs(R.shear_modulus(q, step=1e-9) / g_ref - 1)
    assert err_default < 1e-5
    assert err_default < err_tiny


def test_strain_method_step_must_stay_inside_the_contact_network():
    """Dimers alpha = 1.5, seed 5, dphi = 1e-3 (a G < 0 state): the default strain_step = 1e-6
    (4 steps each way) crosses a contact change and gives G = -4.054e-3; strain_step = 1e-7
    gives -4.45472e-3, the closed form -4.45473e-3 (1 of 36 dimer states at N = 48 checked)."""
    q = without_rattlers(rung("dimer", 1.5, 5, 1e-3))
    g_c = closed_form_G(q)
    assert R.shear_modulus(q) == pytest.approx(g_c, rel=G_RTOL)
    assert R.shear_modulus(q, "strain", strain_step=1e-7) == pytest.approx(g_c, rel=1e-4)


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5)])
def test_sign_of_G_is_shear_stability(shape, alpha):
    """G < 0 <=> the (q, gamma) Hessian has a negative eigenvalue while H is positive semidefinite.

    Over seeds 1-4 at dphi = 1e-3 (measured: disks G = 4.4e-3, 1.8e-2, 3.6e-4, -7.0e-3;
    dimers 3.9e-3, 1.4e-2, 1.4e-2, -9.3e-4), both signs occur.
    """
    signs = set()
    for seed in (1, 2, 3, 4):
        q = without_rattlers(rung(shape, alpha, seed, 1e-3))
        h = R.hessian(q)
        d = h.dof
        g, det = R.shear_modulus(q, return_details=True)
        wmax = np.max(np.abs(det["eigenvalues"]))
        assert det["eigenvalues"][0] > -1e-9 * wmax          # stable at fixed box
        t = R._translations(len(h.particles), d)
        P = np.eye(len(h.xi)) - t @ t.T
        ext = np.block([[P @ h.matrix @ P, (P @ h.xi)[:, None]], [(P @ h.xi)[None, :], np.array([[h.e_gg]])]])
        wx = np.linalg.eigvalsh(ext)[0]
        if g > 1e-6:
            assert wx > -1e-9 * wmax
        elif g < -1e-6:
            assert wx < -1e-7 * wmax
        signs.add(np.sign(g))
        # relaxed energy E(gamma): its second difference is L^2 G (third, stress-free method)
        hs = 2e-6
        e = []
        for gam in (-hs, 0.0, hs):
            r = q.copy()
            R.affine_shear(r, gam)
            r, res = minimize(r, "fire", ftol=1e-14)
            assert res.converged
            e.append(r.energy())
        g_e = (e[0] - 2 * e[1] + e[2]) / hs ** 2 / q.box ** 2
        assert g_e == pytest.approx(g, rel=2e-2, abs=2e-5)    # measured rel 1e-6 ... 1e-3
    assert signs == {-1.0, 1.0}


# --------------------------------------------------------------------------
# modes
# --------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [1, 2])
def test_modes_disks_two_translations(seed):
    q = rung("disk", 1.0, seed, 1e-3)
    m = R.modes(q)
    w = m.eigenvalues
    wmax = w.max()
    # exactly two ~zero (measured |w| < 1e-12 wmax), the rest clearly positive (> 1e-4 wmax)
    assert np.sum(np.abs(w) < 1e-8 * wmax) == 2
    assert np.all(w[2:] > 1e-5 * wmax)
    assert m.count_soft(1e-8 * wmax) == 0
    # M-orthonormal eigenvectors of H e = w M e
    mass, inertia = R.moments_of_inertia(q)
    M = np.repeat(mass[m.particles], 2)
    V = m.eigenvectors
    np.testing.assert_allclose(V.T @ (M[:, None] * V), np.eye(len(w)), atol=1e-10)
    H = R.hessian(q).matrix
    assert np.max(np.abs(H @ V - (M[:, None] * V) * w)) < 1e-9 * wmax * M.max()


def test_modes_dimers_rotational_rattlers_are_zero_modes():
    """Dimers: zero modes = 2 translations + one per rotational rattler (N_u)."""
    nus = []
    for dphi in (1e-5, 1e-3, 1e-2):
        q = rung("dimer", 1.5, 1, dphi)
        st = q.contact_statistics()
        m = R.modes(q)
        w = m.eigenvalues
        nzero = int(np.sum(np.abs(w) < 1e-9 * w.max()))
        nus.append(st["n_rotational_rattlers"])
        assert np.all(w[nzero:] > 1e-6 * w.max())       # the rest clearly positive
        assert nzero == 2 + st["n_rotational_rattlers"]
        mass, inertia = R.moments_of_inertia(q)
        M = np.column_stack([mass, mass, inertia])[m.particles].ravel()
        V = m.eigenvectors
        np.testing.assert_allclose(V.T @ (M[:, None] * V), np.eye(len(w)), atol=1e-10)
    assert max(nus) > 0


def test_ellipse_quartic_modes_count_and_linear_stiffening():
    """Hypostatic ellipses (alpha = 1.5, seed 1: N_c = 133, N_c,iso = 143): exactly
    N_c,iso - N_c eigenvalues sit far below the bulk at onset and grow linearly with dphi
    (measured: gap x2700 at onset, x480 at 1e-5; slope 0.97 from 1e-5 to 1e-3; bulk
    edge 6.4e-4 -> 7.0e-4 of max)."""
    p = jammed("ellipse", 1.5, 1)
    missing = p.info["n_contacts_iso"] - p.info["n_contacts"]
    assert missing > 0
    lad = ladder("ellipse", 1.5, 1, (1e-5, 1e-3))
    soft, bulk = [], []
    for q in (p, lad[1e-5], lad[1e-3]):
        st = q.contact_statistics()
        assert st["n_contacts_iso"] - st["n_contacts"] == missing     # no contact gained yet
        w = R.modes(q).eigenvalues
        w = w[2:] / w.max()                                         # translations dropped
        gaps = w[1:missing + 5] / w[:missing + 4]
        assert int(np.argmax(gaps)) + 1 == missing
        soft.append(np.median(w[:missing]))
        bulk.append(w[missing])
    assert bulk[0] / soft[0] > 100 and bulk[1] / soft[1] > 100
    slope = math.log(soft[2] / soft[1]) / math.log(1e-3 / 1e-5)
    assert 0.85 < slope < 1.15
    assert 0.67 < bulk[2] / bulk[0] < 1.5


@pytest.mark.parametrize("alpha,seed", [(1.01, 1), (2.0, 2)])
def test_ellipse_soft_modes_at_onset_equal_missing_contacts(alpha, seed):
    """At onset, the number of eigenvalues below the largest gap of the low spectrum equals
    N_c,iso - N_c. Measured at N = 48 for alpha in {1.01, 1.1, 1.5, 2} x seeds 1-3: exact in
    12 of 12, gap ratios 235 ... 2677 (alpha 1.01 seed 1: 40 modes; alpha 2 seed 2: 5)."""
    p = jammed("ellipse", alpha, seed)
    missing = p.info["n_contacts_iso"] - p.info["n_contacts"]
    w = R.modes(p).eigenvalues
    w = w[2:] / w.max()
    gaps = w[1:2 * missing + 20] / w[:2 * missing + 19]
    assert int(np.argmax(gaps)) + 1 == missing
    assert gaps.max() > 100


# --------------------------------------------------------------------------
# compression
# --------------------------------------------------------------------------

def test_compress_reaches_phi_and_is_force_balanced():
    for shape, alpha in (("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)):
        p = jammed(shape, alpha, 1)
        q = R.compress(p, 1e-3)
        assert q.packing_fraction() == pytest.approx(p.info["phi_J"] + 1e-3, rel=1e-12)
        assert q.info["dphi"] == 1e-3 and q.info["phi_J_reference"] == p.info["phi_J"]
        g = q.gradient()
        assert np.hypot(g[:, 0], g[:, 1]).max() < 1e-13
        if q.rotational:
            assert np.max(np.abs(g[:, 2]) / rotation_lengths(q)) < 1e-13
        assert q.energy_per_particle() > p.info["v_per_n"]


def test_ladder_increasing_and_contacts_grow():
    zs = []
    for seed in (1, 2):
        out = list(R.compression_ladder(jammed("disk", 1.0, seed), [1e-2, 1e-4, 1e-1, 1e-3]))
        ds = [d for d, _ in out]
        assert ds == sorted(ds) == [1e-4, 1e-3, 1e-2, 1e-1]
        zj = jammed("disk", 1.0, seed).info["z_J"]
        for d, q in out:
            assert q.packing_fraction() == pytest.approx(q.info["phi_J_reference"] + d, rel=1e-12)
        zs.append([q.contact_statistics()["z"] - zj for _, q in out])
    zs = np.array(zs)
    # a contact may open (2/N' = 0.04), never many; clearly more contacts at 1e-1
    assert zs.min() >= -2.0 / N - 1e-12
    assert np.all(zs[:, -1] > 0.5)


def test_ladder_never_returns_unjammed_packing_silently():
    """Disks N=48 seed 3 unjam between dphi 1e-3 and 3.2e-3 (V = 0, all rattlers) and re-jam
    at 3.2e-2 (the same with FIRE dt_max 0.02, CG, L-BFGS and 1.05x steps: the landscape);
    the ladder must say so."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        out = list(R.compression_ladder(jammed("disk", 1.0, 3), list(LADDER)))
    flagged = any(issubclass(x.category, RuntimeWarning) for x in w)
    for _, q in out:
        assert q.energy_per_particle() > 1e-20 or (flagged and q.info["jammed"] is False)
    assert flagged


# --------------------------------------------------------------------------
# scaling (statistical)
# --------------------------------------------------------------------------

def test_disk_shear_modulus_square_root_scaling():
    """G ~ dphi^beta, beta ~ 0.5, for disks: N = 240, 3 seeds, dphi 1e-2 ... 1e-1.

    At N = 48 this check is not meaningful: 12-50 % of the packings have G < 0 at
    dphi <= 1e-2 (shear-unstable at fixed box) and the finite-size plateau
    (dphi N^2 < 1) covers dphi < 4e-4; 3-seed fits of the mean gave beta from
    -0.09 to 0.89 or a negative mean. At N = 240 three 3-seed subsets gave 0.50,
    0.54, 0.62 (8-seed mean: 0.56). Accept 0.3 < beta < 0.75. Rattlers are removed
    before the Hessian (test_fd_hessian_with_rattler_touching_within_step).
    """
    dphis = (1e-2, 10 ** -1.5, 1e-1)
    g = []
    for seed in (4, 5, 6):
        lad = ladder("disk", 1.0, seed, dphis, n=240)
        g.append([R.shear_modulus(without_rattlers(lad[d])) for d in dphis])
    mean = np.mean(g, axis=0)
    assert np.all(mean > 0)
    beta = np.polyfit(np.log(dphis), np.log(mean), 1)[0]
    assert 0.3 < beta < 0.75, (beta, g)
