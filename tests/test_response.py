"""Linear response of relaxed packings: Hessian, shear modulus, modes, compression.

Oracles
-------
* A closed-form Hessian for DISKS and rigid DIMERS
  (:func:`pyjam.testing.closed_form_response`, derivation in its module
  docstring), built in numpy from ``Packing.contacts()`` and independent of the
  finite differences of ``pyjam.hessian``; along the affine shear path
  of Schreck, Xu and O'Hern's Eqs. 2-3 it also gives ``Xi = d(grad V)/d gamma``,
  ``d2E/dgamma2`` and hence a closed-form G.
* Exact counting (docs/references.md, "Isostatic counting"): disks have exactly two zero modes (the global
  translations) once rattlers are removed; a dimer whose contacts all sit on
  one monomer ("rotational rattler") adds one exact zero mode; hypostatic
  ellipse packings have ``N_c,iso - N_c`` quartic modes whose quadratic
  stiffness vanishes at onset and grows linearly with phi - phi_J (Schreck et
  al. 2012; the mechanism of the paper's beta = 1).
* The Schur complement: with the strain gamma as an extra coordinate, G < 0
  exactly when the extended Hessian [[H, Xi], [Xi^T, d2E/dgamma2]] has a
  negative eigenvalue while H itself does not (stable at fixed box, unstable
  to shear; Dagois-Bohy et al., PRL 109, 095703 (2012)). Such packings are
  common at N = 48 (measured: 12-50 % of disk packings at dphi 1e-5..1e-2).

Tolerances are stated per test with the measured value they leave margin to.
States that need a property (a rattler without contacts, a sign of G, a
rotational rattler, a ladder that unjams) are the first seed that has it
(:func:`pyjam.testing.find_seed`), or are constructed, never one pinned FIRE
trajectory. Small packings (N = 48, one N = 240 ensemble) keep the file under
a minute.
"""

import math
import warnings

import numpy as np
import pytest

import pyjam
from pyjam import compression as R
from pyjam.hessian import moments_of_inertia
from pyjam.minimize import minimize, rotation_lengths
from pyjam.testing import (closed_form_response, closed_form_shear_modulus, find_seed, jammed_packing,
                           translation_modes, without_rattlers)

N = 48
LADDER = tuple(np.logspace(-5, -1, 9))      # 1e-5 ... 1e-1, 2 per decade
_jam_cache, _ladder_cache = {}, {}


# --------------------------------------------------------------------------
# cached packings
# --------------------------------------------------------------------------

def jammed(shape, alpha, seed, n=N):
    """A converged jam (cached by pyjam.testing; warnings are errors there)."""
    return jammed_packing(shape, alpha, n, seed)


def ladder(shape, alpha, seed, dphis=LADDER, n=N):
    """{dphi: Packing} along one compression ladder (states depend on the rungs asked for).

    A rung that unjams is kept (``compression_result.jammed`` says so); its warning is not repeated here.
    """
    key = (shape, alpha, seed, n, tuple(dphis))
    if key not in _ladder_cache:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", pyjam.ConvergenceWarning)
            _ladder_cache[key] = dict(R.compression_ladder(jammed(shape, alpha, seed, n), list(dphis)))
    return _ladder_cache[key]


def rung(shape, alpha, seed, dphi, dphis=LADDER, n=N):
    lad = ladder(shape, alpha, seed, dphis, n)
    key = min(lad, key=lambda d: abs(math.log(d / dphi)))
    assert abs(key / dphi - 1) < 1e-9
    return lad[key]


def closed_form_G(p):
    return closed_form_shear_modulus(p)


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
    h = pyjam.hessian(q)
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
    8-19 % of max|H|, and translations were no longer zero modes). The state: the first
    seed whose disk packing at dphi = 1e-3 has a rattler without contacts."""
    def contactless_rattlers(q):
        st = q.contact_statistics()
        c = q.contacts()
        touching = np.zeros(q.n, dtype=bool)
        touching[c.i] = touching[c.j] = True
        return np.flatnonzero(st.rattlers & ~touching)

    seed, base = find_seed(lambda s: rung("disk", 1.0, s, 1e-3),
                           lambda q: q.compression_result.jammed and contactless_rattlers(q).size > 0)
    q = base.copy()
    r = int(contactless_rattlers(q)[0])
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
    assert len(q.contacts()) == len(base.contacts())   # no new contact
    assert q.contact_statistics().rattlers[r]
    h = pyjam.hessian(q)
    H, _, _ = closed_form_response(q, h.particles)
    t = translation_modes(len(h.particles), 2)
    assert np.max(np.abs(h.matrix @ t)) < HESS_RTOL * np.max(np.abs(H))
    assert rel_max(h.matrix, H) < HESS_RTOL


@pytest.mark.parametrize("shape,alpha,seed,dphi", [
    ("disk", 1.0, 1, 1e-3), ("dimer", 1.5, 1, 1e-4), ("ellipse", 1.5, 1, 1e-4), ("ellipse", 1.5, 1, 1e-2),
])
def test_hessian_structure(shape, alpha, seed, dphi):
    """Symmetry (of the raw, unsymmetrized FD Jacobian), translations, and the disk layout."""
    dphis = (1e-4, 1e-2) if shape == "ellipse" else LADDER
    q = rung(shape, alpha, seed, dphi, dphis)
    h = pyjam.hessian(q)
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
    t = translation_modes(len(keep), d)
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
    g_h, det = pyjam.shear_modulus(q, return_details=True)
    g_s = pyjam.shear_modulus(q, "strain")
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
    err_default = abs(pyjam.shear_modulus(q) / g_ref - 1)
    err_tiny = abs(pyjam.shear_modulus(q, step=1e-9) / g_ref - 1)
    assert err_default < 1e-5
    assert err_default < err_tiny


def test_strain_method_step_must_stay_inside_the_contact_network():
    """Dimers alpha = 1.5, seed 5, dphi = 1e-3 (a G < 0 state): the default strain_step = 1e-6
    (4 steps each way) crosses a contact change and gives G = -4.054e-3; strain_step = 1e-7
    gives -4.45472e-3, the closed form -4.45473e-3 (1 of 36 dimer states at N = 48 checked)."""
    q = without_rattlers(rung("dimer", 1.5, 5, 1e-3))
    g_c = closed_form_G(q)
    assert pyjam.shear_modulus(q) == pytest.approx(g_c, rel=G_RTOL)
    assert pyjam.shear_modulus(q, "strain", strain_step=1e-7) == pytest.approx(g_c, rel=1e-4)


STRAIN_PROBE = 2e-6


def _relaxed_energies(q, hs=STRAIN_PROBE):
    """Relaxed energies and contact sets at strain -hs, 0, +hs (affine step, then FIRE to ftol 1e-14)."""
    e, nets = [], []
    for gam in (-hs, 0.0, hs):
        r = q.copy()
        r.affine_shear(gam)
        r, res = minimize(r, "fire", ftol=1e-14)
        assert res.converged
        c = r.contacts()
        e.append(r.energy())
        nets.append(set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist())))
    return e, nets


def _state_with_sign_of_G(shape, alpha, sign):
    """The first seed whose relaxed packing at dphi = 1e-3 has G of the given sign (closed form, |G| > 1e-4)
    and keeps its contact network over the strain probe (linear response holds only inside one network:
    dimers seed 5 opens a contact within 2e-6 and its energy difference is 4 % off).

    Returns (packing without rattlers, relaxed energies at -hs, 0, +hs).
    """
    def make(seed):
        q = rung(shape, alpha, seed, 1e-3)
        if not (q.compression_result.jammed and sign * closed_form_G(q) > 1e-4):
            return None
        q = without_rattlers(q)
        e, nets = _relaxed_energies(q)
        return (q, e) if nets[0] == nets[1] == nets[2] else None

    return find_seed(make, lambda state: state is not None)[1]


# Measured |g_e / G - 1| at hs = 2e-6 over seeds 1-8 with an unchanged contact network (disks and
# dimers, both signs, |G| 3.6e-4 ... 3e-2): 2.4e-8 ... 2.7e-5.
G_ENERGY_RTOL = 2e-4


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5)])
def test_sign_of_G_is_shear_stability(shape, alpha, sign):
    """G < 0 <=> the (q, gamma) Hessian has a negative eigenvalue while H is positive semidefinite.

    Both signs occur at N = 48 and dphi = 1e-3 (measured over seeds 1-4: disks G = 4.4e-3,
    1.8e-2, 3.6e-4, -7.0e-3; dimers 3.9e-3, 1.4e-2, 1.4e-2, -9.3e-4); the states are the
    first seeds with each sign, so the test does not rest on one FIRE trajectory.
    """
    q, e = _state_with_sign_of_G(shape, alpha, sign)
    h = pyjam.hessian(q)
    d = h.dof
    g, det = pyjam.shear_modulus(q, return_details=True)
    assert np.sign(g) == sign
    wmax = np.max(np.abs(det["eigenvalues"]))
    assert det["eigenvalues"][0] > -1e-9 * wmax          # stable at fixed box
    t = translation_modes(len(h.particles), d)
    P = np.eye(len(h.xi)) - t @ t.T
    ext = np.block([[P @ h.matrix @ P, (P @ h.xi)[:, None]], [(P @ h.xi)[None, :], np.array([[h.e_gg]])]])
    wx = np.linalg.eigvalsh(ext)[0]
    if sign > 0:
        assert wx > -1e-9 * wmax
    else:
        assert wx < -1e-7 * wmax
    # relaxed energy E(gamma): its second difference is L^2 G (a third, stress-free method)
    g_e = (e[0] - 2 * e[1] + e[2]) / STRAIN_PROBE ** 2 / q.box ** 2
    assert g_e == pytest.approx(g, rel=G_ENERGY_RTOL)


# --------------------------------------------------------------------------
# modes
# --------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [1, 2])
def test_modes_disks_two_translations(seed):
    q = rung("disk", 1.0, seed, 1e-3)
    m = pyjam.modes(q)
    w = m.eigenvalues
    wmax = w.max()
    # exactly two ~zero (measured |w| < 1e-12 wmax), the rest clearly positive (> 1e-4 wmax)
    assert np.sum(np.abs(w) < 1e-8 * wmax) == 2
    assert np.all(w[2:] > 1e-5 * wmax)
    assert m.count_soft(1e-8 * wmax) == 0
    # M-orthonormal eigenvectors of H e = w M e
    mass, inertia = moments_of_inertia(q)
    M = np.repeat(mass[m.particles], 2)
    V = m.eigenvectors
    np.testing.assert_allclose(V.T @ (M[:, None] * V), np.eye(len(w)), atol=1e-10)
    H = pyjam.hessian(q).matrix
    assert np.max(np.abs(H @ V - (M[:, None] * V) * w)) < 1e-9 * wmax * M.max()


def test_modes_dimers_rotational_rattlers_are_zero_modes():
    """Dimers: zero modes = 2 translations + one per rotational rattler (N_u). The states: the
    rungs 1e-5, 1e-3, 1e-2 of the first seed that has a rotational rattler on one of them."""
    def rungs(seed):
        return [rung("dimer", 1.5, seed, dphi) for dphi in (1e-5, 1e-3, 1e-2)]

    _, states = find_seed(rungs, lambda qs: any(q.contact_statistics().n_rotational_rattlers > 0 for q in qs))
    nus = []
    for q in states:
        st = q.contact_statistics()
        m = pyjam.modes(q)
        w = m.eigenvalues
        nzero = int(np.sum(np.abs(w) < 1e-9 * w.max()))
        nus.append(st["n_rotational_rattlers"])
        assert np.all(w[nzero:] > 1e-6 * w.max())       # the rest clearly positive
        assert nzero == 2 + st["n_rotational_rattlers"]
        mass, inertia = moments_of_inertia(q)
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
    missing = p.jam_result.n_contacts_iso - p.jam_result.n_contacts
    assert missing > 0
    lad = ladder("ellipse", 1.5, 1, (1e-5, 1e-3))
    soft, bulk = [], []
    for q in (p, lad[1e-5], lad[1e-3]):
        st = q.contact_statistics()
        assert st["n_contacts_iso"] - st["n_contacts"] == missing     # no contact gained yet
        w = pyjam.modes(q).eigenvalues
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
    missing = p.jam_result.n_contacts_iso - p.jam_result.n_contacts
    w = pyjam.modes(p).eigenvalues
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
        assert q.packing_fraction() == pytest.approx(p.jam_result.phi_J + 1e-3, rel=1e-12)
        rec = q.compression_result
        assert rec.dphi == 1e-3 and rec.phi_J_reference == p.jam_result.phi_J
        assert rec.jammed and rec.converged and rec.message == "" and rec.evaluations > 0
        assert q.jam_result is p.jam_result        # the onset the rung descends from
        g = q.gradient()
        assert np.hypot(g[:, 0], g[:, 1]).max() < 1e-13
        if q.rotational:
            assert np.max(np.abs(g[:, 2]) / rotation_lengths(q)) < 1e-13
        assert q.energy_per_particle() > p.jam_result.v_per_n


def test_ladder_increasing_and_contacts_grow():
    zs = []
    for seed in (1, 2):
        out = list(R.compression_ladder(jammed("disk", 1.0, seed), [1e-2, 1e-4, 1e-1, 1e-3]))
        ds = [d for d, _ in out]
        assert ds == sorted(ds) == [1e-4, 1e-3, 1e-2, 1e-1]
        zj = jammed("disk", 1.0, seed).jam_result.z_J
        for d, q in out:
            assert q.packing_fraction() == pytest.approx(q.compression_result.phi_J_reference + d, rel=1e-12)
        zs.append([q.contact_statistics()["z"] - zj for _, q in out])
    zs = np.array(zs)
    # a contact may open (2/N' = 0.04), never many; clearly more contacts at 1e-1
    assert zs.min() >= -2.0 / N - 1e-12
    assert np.all(zs[:, -1] > 0.5)


def _unjammed_start():
    """Disks at phi = 0.5 placed without overlaps: no contact network, and compression keeps it so."""
    p = pyjam.random_packing("disk", 1.0, 48, 0.5, 7, overlap_free=True)
    assert p.energy() == 0.0
    return p


def test_ladder_reports_an_unjammed_rung():
    """A rung without a contact network is yielded flagged, after a ConvergenceWarning (on_failure='warn')."""
    p = _unjammed_start()
    with pytest.warns(pyjam.ConvergenceWarning, match="unjammed at dphi") as record:
        out = list(R.compression_ladder(p, [1e-3, 2e-3], phi_j=0.5))
    assert [str(w.message).split("dphi = ")[1][:5] for w in record] == ["0.001", "0.002"]
    assert [d for d, _ in out] == [1e-3, 2e-3]
    for d, q in out:
        rec = q.compression_result
        assert rec.converged and not rec.jammed and "unjammed" in rec.message
        assert rec.dphi == d and rec.phi_J_reference == 0.5
        assert q.packing_fraction() == pytest.approx(0.5 + d, rel=1e-12)
        assert q.contact_statistics().n_contacts == 0


def test_ladder_raises_on_an_unjammed_rung_when_asked():
    with pytest.raises(pyjam.ConvergenceError, match="unjammed at dphi = 0.001"):
        list(R.compression_ladder(_unjammed_start(), [1e-3, 2e-3], phi_j=0.5, on_failure="raise"))


def test_ladder_stops_at_an_unconverged_minimization():
    p = jammed("disk", 1.0, 1)
    with pytest.warns(pyjam.ConvergenceWarning, match="did not converge"):
        out = list(R.compression_ladder(p, [1e-3, 1e-2], max_steps=1))
    assert len(out) == 1                                   # the ladder ends at the failed rung
    rec = out[0][1].compression_result
    assert not rec.converged and not rec.jammed and "did not converge" in rec.message
    with pytest.raises(pyjam.ConvergenceError, match="did not converge"):
        list(R.compression_ladder(p, [1e-3, 1e-2], max_steps=1, on_failure="raise"))


@pytest.mark.parametrize("method", ["fire", "newton"])
def test_ladder_retries_a_relaxation_that_hits_its_step_cap(method):
    """A relaxation that stops at its cap is continued once with 10x the cap before the ladder gives up
    (rearrangements under compression can need several times the default cap); the rung then
    equals a relaxation with the larger cap from the start, and its evaluations count both attempts."""
    p = jammed("ellipse", 1.5, 1)
    phi_j = p.jam_result.phi_J
    (_, start), = R.compression_ladder(p, [1e-7], method=method)
    one_step = dict(phi_j=phi_j, method=method, max_ratio=1e6)   # 1e-7 -> 1e-2 in one relaxation
    q0 = start.copy()
    q0.rescale_to(phi_j + 1e-2)
    _, single = pyjam.minimize(q0, method, ftol=1e-13)
    cap = max(single.iterations // 4, 1)                   # one attempt is not enough, ten times it is
    _, short = pyjam.minimize(q0, method, ftol=1e-13, max_steps=cap)
    assert single.converged and not short.converged
    with warnings.catch_warnings():
        warnings.simplefilter("error", pyjam.ConvergenceWarning)
        (dphi, q), = R.compression_ladder(start, [1e-2], max_steps=cap, **one_step)
    rec = q.compression_result
    assert rec.converged and rec.jammed
    assert q.packing_fraction() == pytest.approx(phi_j + 1e-2, abs=1e-12)
    assert rec.evaluations > short.evaluations
    # and a cap too small even for ten times is still reported, naming the retry
    with pytest.warns(pyjam.ConvergenceWarning, match="retry with 10x the step cap"):
        (_, q1), = R.compression_ladder(start, [1e-2], max_steps=1, **one_step)
    assert not q1.compression_result.converged

def test_ladder_never_returns_an_unjammed_packing_silently():
    """Small disk packings can unjam under compression (V = 0, all rattlers) and jam again further up
    (measured at N = 48: seed 3 between dphi 1e-3 and 3.2e-3; the same with FIRE dt_max 0.02, CG,
    L-BFGS and 1.05x steps: the landscape). On the first seed whose ladder does, every rung with V = 0
    must carry jammed = False, with a warning."""
    def run(seed):
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            out = list(R.compression_ladder(jammed("disk", 1.0, seed), list(LADDER)))
        return out, [x for x in w if issubclass(x.category, pyjam.ConvergenceWarning)]

    _, (out, warns) = find_seed(run, lambda r: any(not q.compression_result.jammed for _, q in r[0]))
    unjammed = [d for d, q in out if not q.compression_result.jammed]
    assert len(warns) == len(unjammed) > 0
    for _, q in out:
        assert q.compression_result.converged
        assert q.compression_result.jammed == (q.energy_per_particle() > 1e-20 and q.pressure() > 0)


@pytest.mark.parametrize("kwargs, name", [
    ({"max_ratio": 1.0}, "max_ratio"), ({"max_ratio": 0.5}, "max_ratio"), ({"max_ratio": float("nan")}, "max_ratio"),
    ({"max_ratio": "2"}, "max_ratio"), ({"ftol": 0.0}, "ftol"), ({"ftol": "abc"}, "ftol"),
    ({"method": "sgd"}, "method"), ({"max_steps": 0}, "max_steps"), ({"max_steps": 2.5}, "max_steps"),
    ({"phi_j": float("nan")}, "phi_j"), ({"phi_j": -0.1}, "phi_j"), ({"on_failure": "ignore"}, "on_failure"),
    ({"dphis": []}, "dphis"), ({"dphis": [1e-3, -1e-3]}, "dphis"), ({"dphis": [float("inf")]}, "dphis"),
    ({"dphis": ["a"]}, "dphis"), ({"dphis": [0.5]}, "dphi"),
])
def test_ladder_refuses_bad_arguments_at_once(kwargs, name):
    """Each refused before any computation (max_ratio <= 1 used to loop forever)."""
    p = jammed("disk", 1.0, 1)
    kw = dict({"dphis": [1e-3]}, **kwargs)
    with pytest.raises(ValueError, match=name):
        R.compression_ladder(p, kw.pop("dphis"), **kw)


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
        g.append([pyjam.shear_modulus(without_rattlers(lad[d])) for d in dphis])
    mean = np.mean(g, axis=0)
    assert np.all(mean > 0)
    beta = np.polyfit(np.log(dphis), np.log(mean), 1)[0]
    assert 0.3 < beta < 0.75, (beta, g)
