"""Tests of the harmonic contact energy, its gradient, contacts and stress.

Model (docs/conventions.md): ``V = (1/2) sum_pairs (1 - r_ij/sigma_ij)^2`` for
``r_ij < sigma_ij``, ``eps = 1``; disks ``sigma = (b_i + b_j)/2``; dimers
every monomer against every monomer (monomers at ``r +- d u``,
``d = b (alpha - 1)/2``); ellipses ``sigma`` from Perram-Wertheim.
``r_ij = r_i - r_j`` is the Lees-Edwards minimum image: at strain gamma the
image of (x, y) across the top boundary is (x + gamma L, y + L).
``Packing.gradient()`` is (N, 3): dV/dx, dV/dy, dV/dtheta.

Tolerances: "rounding" checks use a few hundred ulp of the natural scale of
the quantity (max |gradient|, sum of |F||r|); finite differences use
h = 1e-6, whose error (eps V / h + h^2 V''') is ~1e-9 of max |grad|.
"""

import itertools
import pickle

import numpy as np
import pytest

import pyjam
from pyjam.energy import EnergyModel

from geometry_oracle import contact_distance_minkowski

# --------------------------------------------------------------------------
# configurations and helpers
# --------------------------------------------------------------------------

STRAINS = [0.37, 1.3]
SHAPE_ALPHAS = (
    [("disk", 1.0)]
    + [("dimer", a) for a in (1.0, 1.002, 1.5, 2.0)]
    + [("ellipse", a) for a in (1.0, 1.0 + 1e-9, 1.002, 1.01, 1.5, 2.0, 3.0)]
)
# a representative subset for the (more numerous) exact-symmetry tests
SYMMETRY_CASES = [("disk", 1.0), ("dimer", 1.0), ("dimer", 1.5), ("dimer", 2.0),
                  ("ellipse", 1.0), ("ellipse", 1.01), ("ellipse", 1.5), ("ellipse", 3.0)]

FD_STEP = 1e-6
FD_RTOL = 1e-7          # of max |grad|; measured error ~1e-9
ROUND_RTOL = 1e-12      # exact identities, relative to the natural scale
# Perram-Wertheim Newton tolerance used where a test checks an exact symmetry of
# the *model* rather than the solver (see test_default_pw_tol_gives_converged_gradient).
TIGHT_PW_TOL = 1e-14


def case_id(case):
    shape, alpha = case
    return f"{shape}-{alpha!r}"


def dense(shape, alpha, strain=0.37, seed=7, n=30, phi=0.9, **kw):
    """Random packing with many deep and shallow overlaps (2:1 mixture of b = 1, 1.4)."""
    p = pyjam.random_packing(shape, alpha, n, phi, seed, **kw)
    p.strain = strain
    return p


def exact_kw(shape):
    """Packing kwargs for exact-symmetry tests: a converged PW solve for ellipses."""
    return {"pw_tol": TIGHT_PW_TOL} if shape == "ellipse" else {}


def fd_gradient(p, h=FD_STEP):
    """Central-difference gradient (N, 3) of p.energy() in x, y and theta."""
    g = np.zeros((p.n, 3))
    for i in range(p.n):
        for k in range(3):
            arr, idx = (p.positions, (i, k)) if k < 2 else (p.angles, (i,))
            x0 = arr[idx]
            arr[idx] = x0 + h
            ep = p.energy()
            arr[idx] = x0 - h
            em = p.energy()
            arr[idx] = x0
            g[i, k] = (ep - em) / (2.0 * h)
    return g


def le_min_image(d, box, strain):
    """NumPy Lees-Edwards minimum image of separations d (..., 2)."""
    d = np.array(d, dtype=float)
    ny = np.round(d[..., 1] / box)
    d[..., 1] -= ny * box
    d[..., 0] -= ny * strain * box
    d[..., 0] -= np.round(d[..., 0] / box) * box
    return d


def harmonic(r, sigma):
    h = np.where(r < sigma, 1.0 - r / sigma, 0.0)
    return 0.5 * h * h


def disk_energy_numpy(pos, b, box, strain):
    """All-pairs disk energy, no neighbour list (rows in chunks to bound memory)."""
    n = len(b)
    total = 0.0
    for start in range(0, n, 256):
        rows = np.arange(start, min(start + 256, n))
        d = le_min_image(pos[rows, None, :] - pos[None, :, :], box, strain)
        r = np.sqrt(np.sum(d * d, axis=-1))
        sig = 0.5 * (b[rows, None] + b[None, :])
        upper = np.arange(n)[None, :] > rows[:, None]
        total += float(np.sum(harmonic(r, sig)[upper]))
    return total


def dimer_energy_numpy(pos, ang, b, alpha, box, strain):
    """All-pairs dimer energy, min image taken on each monomer-monomer separation."""
    d = 0.5 * b * (alpha - 1.0)
    u = np.column_stack([np.cos(ang), np.sin(ang)])
    total = 0.0
    for si, sj in itertools.product((1.0, -1.0), repeat=2):
        mi = pos + si * d[:, None] * u
        mj = pos + sj * d[:, None] * u
        sep = le_min_image(mi[:, None, :] - mj[None, :, :], box, strain)
        r = np.sqrt(np.sum(sep * sep, axis=-1))
        sig = 0.5 * (b[:, None] + b[None, :])
        total += float(np.sum(np.triu(harmonic(r, sig), k=1)))
    return total


def accumulate(p, c):
    """Per-particle (Fx, Fy, torque) summed from the contact records."""
    out = np.zeros((p.n, 3))
    for col, comp in ((0, c.force[:, 0]), (1, c.force[:, 1])):
        np.add.at(out[:, col], c.i, comp)
        np.add.at(out[:, col], c.j, -comp)
    np.add.at(out[:, 2], c.i, c.torque_i)
    np.add.at(out[:, 2], c.j, c.torque_j)
    return out


def affine_energy(p, dgamma):
    """V after x_i -> x_i + dgamma y_i, strain -> strain + dgamma, orientations fixed."""
    q = p.copy()
    q.positions[:, 0] += dgamma * q.positions[:, 1]
    q.strain = p.strain + dgamma
    return q.energy()


def pair(shape, alpha, ri, rj, ti=0.0, tj=0.0, bi=1.0, bj=1.0, box=40.0, strain=0.0, **kw):
    return pyjam.Packing(shape, alpha, [ri, rj], [ti, tj], [bi, bj], box, strain, **kw)


# --------------------------------------------------------------------------
# gradient = d energy
# --------------------------------------------------------------------------

@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("case", SHAPE_ALPHAS, ids=case_id)
def test_gradient_matches_central_differences(case, strain):
    shape, alpha = case
    p = dense(shape, alpha, strain)
    g = p.gradient()
    gmax = np.max(np.abs(g))
    # fail-capable: a dense packing has O(1) forces in x and y ...
    assert gmax > 0.1
    assert np.max(np.abs(g[:, 0])) > 0.1 * gmax and np.max(np.abs(g[:, 1])) > 0.1 * gmax
    # ... and torques exactly when the particle is anisotropic
    if shape == "disk" or alpha == 1.0:
        assert np.all(g[:, 2] == 0.0)
    else:
        assert np.max(np.abs(g[:, 2])) > 1e-3 * (alpha - 1.0) * gmax
    np.testing.assert_allclose(g, fd_gradient(p), rtol=0, atol=FD_RTOL * gmax)


@pytest.mark.parametrize("alpha", [1.5, 2.0, 3.0])
def test_default_pw_tol_gives_converged_gradient(alpha):
    """The PW solve at the default tolerance must give the gradient to rounding.

    The docs promise quadratic convergence (remaining lambda error ~ tol^2),
    so the default tol = 1e-10 must agree with a much tighter solve to ~1e-15;
    the gradient is first order in the lambda error.
    """
    p = dense("ellipse", alpha, 0.37, seed=5)
    q = dense("ellipse", alpha, 0.37, seed=5, pw_tol=TIGHT_PW_TOL)
    gq = q.gradient()
    assert q.model().stats[2] == 0  # no tight solve hit maxit
    np.testing.assert_allclose(p.energy(), q.energy(), rtol=1e-14)
    np.testing.assert_allclose(p.gradient(), gq, rtol=0, atol=ROUND_RTOL * np.max(np.abs(gq)))


# --------------------------------------------------------------------------
# symmetries: Newton's third law, translations, periodic images, head-tail,
# relabelling
# --------------------------------------------------------------------------

@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_newtons_third_law(case):
    p = dense(*case)
    g = p.gradient()
    scale = np.sum(np.abs(g[:, :2]))
    assert scale > 1.0
    np.testing.assert_allclose(g[:, :2].sum(axis=0), 0.0, rtol=0, atol=ROUND_RTOL * scale)


@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_translation_invariance(case, rng):
    shape, alpha = case
    p = dense(shape, alpha, **exact_kw(shape))
    e, g = p.energy(), p.gradient()
    q = p.copy()
    q.positions += rng.uniform(-3.0, 3.0, size=2) * p.box
    np.testing.assert_allclose(q.energy(), e, rtol=ROUND_RTOL)
    np.testing.assert_allclose(q.gradient(), g, rtol=0, atol=ROUND_RTOL * np.max(np.abs(g)))


def busiest_particle(p):
    c = p.contacts()
    return int(np.argmax(np.bincount(np.concatenate([c.i, c.j]), minlength=p.n)))


@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_lees_edwards_images(case, strain):
    """(x, y) and (x + gamma L, y + L), (x + L, y) are the same particle; (x, y + L) is not."""
    shape, alpha = case
    p = dense(shape, alpha, strain, **exact_kw(shape))
    e, g = p.energy(), p.gradient()
    atol = ROUND_RTOL * np.max(np.abs(g))
    k = busiest_particle(p)
    L = p.box
    for shift in [(L, 0.0), (-2 * L, 0.0), (strain * L, L), (-strain * L, -L),
                  (3 * strain * L + 2 * L, 3 * L)]:
        q = p.copy()
        q.positions[k] += shift
        np.testing.assert_allclose(q.energy(), e, rtol=ROUND_RTOL, err_msg=str(shift))
        np.testing.assert_allclose(q.gradient(), g, rtol=0, atol=atol, err_msg=str(shift))
    # a plain vertical shift puts the particle gamma L away from its image
    q = p.copy()
    q.positions[k] += (0.0, L)
    assert abs(q.energy() - e) > 1e-4 * e
    assert np.max(np.abs(q.gradient() - g)) > 1e-2 * np.max(np.abs(g))


@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_vertical_image_at_integer_strain(case):
    shape, alpha = case
    p = dense(shape, alpha, 2.0, **exact_kw(shape))
    e, g = p.energy(), p.gradient()
    q = p.copy()
    q.positions[busiest_particle(p)] += (0.0, p.box)
    np.testing.assert_allclose(q.energy(), e, rtol=ROUND_RTOL)
    np.testing.assert_allclose(q.gradient(), g, rtol=0, atol=ROUND_RTOL * np.max(np.abs(g)))


@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_strain_has_period_one(case):
    shape, alpha = case
    p = dense(shape, alpha, 0.37, **exact_kw(shape))
    e, g = p.energy(), p.gradient()
    for strain in (1.37, -0.63, 3.37):
        q = p.copy()
        q.strain = strain
        assert q.strain == strain  # reported unwrapped
        np.testing.assert_allclose(q.energy(), e, rtol=ROUND_RTOL)
        np.testing.assert_allclose(q.gradient(), g, rtol=0, atol=ROUND_RTOL * np.max(np.abs(g)))
    # and the strain does matter
    q = p.copy()
    q.strain = 0.5
    assert abs(q.energy() - e) > 1e-4 * e


@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_head_tail_symmetry(case, rng):
    """theta and theta + pi are the same state (for one particle or several)."""
    shape, alpha = case
    p = dense(shape, alpha, **exact_kw(shape))
    e, g = p.energy(), p.gradient()
    atol = ROUND_RTOL * np.max(np.abs(g))
    for flip in ([busiest_particle(p)], rng.choice(p.n, 10, replace=False), np.arange(p.n)):
        q = p.copy()
        q.angles[flip] += rng.choice([np.pi, -np.pi, 3 * np.pi], size=len(flip))
        np.testing.assert_allclose(q.energy(), e, rtol=ROUND_RTOL)
        np.testing.assert_allclose(q.gradient(), g, rtol=0, atol=atol)


@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_relabelling_permutes_gradient(case, rng):
    shape, alpha = case
    p = dense(shape, alpha, **exact_kw(shape))
    e, g = p.energy(), p.gradient()
    perm = rng.permutation(p.n)
    q = pyjam.Packing(shape, alpha, p.positions[perm], p.angles[perm], p.sizes[perm],
                      p.box, p.strain, **exact_kw(shape))
    np.testing.assert_allclose(q.energy(), e, rtol=ROUND_RTOL)
    np.testing.assert_allclose(q.gradient(), g[perm], rtol=0, atol=ROUND_RTOL * np.max(np.abs(g)))


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.6), ("ellipse", 1.8)])
def test_pair_energy_is_rotation_invariant(shape, alpha, rng):
    """A rigid rotation of an isolated pair (centres and axes) leaves V unchanged.

    This is the symmetry behind the torque identity below.
    """
    kw = exact_kw(shape)
    for _ in range(5):
        ti, tj = rng.uniform(0, np.pi, 2)
        rij = rng.uniform(0.2, 0.5) * alpha * np.array([np.cos(ti + 0.4), np.sin(ti + 0.4)])
        centre = np.array([20.0, 20.0])
        p = pair(shape, alpha, centre + 0.5 * rij, centre - 0.5 * rij, ti, tj, 1.0, 1.4, **kw)
        e = p.energy()
        assert e > 1e-4
        phi = rng.uniform(-np.pi, np.pi)
        rot = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
        q = pair(shape, alpha, centre + 0.5 * rot @ rij, centre - 0.5 * rot @ rij,
                 ti + phi, tj + phi, 1.0, 1.4, **kw)
        np.testing.assert_allclose(q.energy(), e, rtol=ROUND_RTOL)


# --------------------------------------------------------------------------
# contacts: torque identity, per-contact reconstruction, stress
# --------------------------------------------------------------------------

@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_torque_identity(case):
    """sum_i dV/dtheta_i = sum_contacts (r_x F_y - r_y F_x), F the force on i, r = r_ij.

    Sign from rotation invariance of each pair term V(r_ij, theta_i, theta_j):
    d/dphi V(R_phi r, theta_i + phi, theta_j + phi) = 0 gives
    dV/dtheta_i + dV/dtheta_j = -(dV/dr) . (z x r) = F . (-r_y, r_x).
    """
    p = dense(*case)
    c = p.contacts()
    g = p.gradient()
    cross = c.rij[:, 0] * c.force[:, 1] - c.rij[:, 1] * c.force[:, 0]
    scale = np.sum(np.linalg.norm(c.rij, axis=1) * np.linalg.norm(c.force, axis=1))
    assert scale > 1.0
    shape, alpha = case
    if shape == "disk" or alpha == 1.0:
        # central forces: no torque on any particle and no antisymmetric virial
        np.testing.assert_allclose(np.sum(cross), 0.0, rtol=0, atol=ROUND_RTOL * scale)
    else:
        assert abs(np.sum(g[:, 2])) > 1e-3 * (alpha - 1.0) * scale  # the identity is not 0 = 0
    np.testing.assert_allclose(np.sum(g[:, 2]), np.sum(cross), rtol=1e-10, atol=ROUND_RTOL * scale)


@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_contacts_reconstruct_gradient(case, strain):
    """Forces and torques summed over contacts (several per dimer pair) = -gradient."""
    p = dense(*case, strain=strain)
    c = p.contacts()
    g = p.gradient()
    np.testing.assert_allclose(accumulate(p, c), -g, rtol=0, atol=ROUND_RTOL * np.max(np.abs(g)))
    # records are well formed
    assert np.all(c.i < c.j)
    assert np.all((c.overlap > 0) & (c.overlap <= 1))
    np.testing.assert_allclose(p.energy(), 0.5 * np.sum(c.overlap**2), rtol=ROUND_RTOL)
    np.testing.assert_allclose(c.rij, le_min_image(p.positions[c.i] - p.positions[c.j], p.box, strain),
                               rtol=0, atol=1e-13 * p.box)
    if case[0] == "dimer":
        assert set(np.unique(c.k_i)) <= {0, 1} and set(np.unique(c.k_j)) <= {0, 1}
        _, counts = np.unique(np.column_stack([c.i, c.j]), axis=0, return_counts=True)
        assert counts.max() > 1  # dense dimers: several monomer contacts per pair
        assert len(np.unique(np.column_stack([c.i, c.j, c.k_i, c.k_j]), axis=0)) == len(c)
    else:
        assert np.all(c.k_i == -1) and np.all(c.k_j == -1)


@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_nonsymmetric_virial_is_strain_derivative(case, strain):
    """-(1/L^2) sum F_x r_y = (1/L^2) dV/dgamma (affine centres, fixed axes), any configuration.

    The symmetrized stress then satisfies
    L^2 Sigma_xy = dV/dgamma - (1/2) sum_i dV/dtheta_i (torque identity),
    which is the convention's L^-2 dV/dgamma at torque balance.
    """
    p = dense(*case, strain=strain)
    L2 = p.box**2
    c = p.contacts()
    fxry = c.force[:, 0] * c.rij[:, 1]
    scale = np.sum(np.abs(fxry))
    dv = (affine_energy(p, FD_STEP) - affine_energy(p, -FD_STEP)) / (2 * FD_STEP)
    np.testing.assert_allclose(-np.sum(fxry), dv, rtol=0, atol=FD_RTOL * scale)
    s = p.stress()
    np.testing.assert_array_equal(s, s.T)
    g = p.gradient()
    np.testing.assert_allclose(L2 * s[0, 1], dv - 0.5 * np.sum(g[:, 2]), rtol=0, atol=FD_RTOL * scale)
    if case[0] == "disk" or case[1] == 1.0:
        np.testing.assert_allclose(L2 * s[0, 1], dv, rtol=0, atol=FD_RTOL * scale)


@pytest.mark.parametrize("strain", STRAINS)
@pytest.mark.parametrize("case", SYMMETRY_CASES, ids=case_id)
def test_love_equals_virial(case, strain):
    """Both particles use one contact point, so p_i - p_j = -r_ij and the two stresses agree."""
    p = dense(*case, strain=strain)
    c = p.contacts(points=True)
    rnorm = np.linalg.norm(c.rij, axis=1)
    np.testing.assert_allclose(c.p_i - c.p_j, -c.rij, rtol=0, atol=4e-15 * np.max(rnorm))
    sv, sl = p.stress("virial"), p.stress("love")
    np.testing.assert_allclose(sl, sv, rtol=0, atol=1e-12 * np.max(np.abs(sv)))
    assert np.max(np.abs(sv)) > 1e-3
    # the contact points lie between the centres (inside both particles' reach)
    assert np.all(np.linalg.norm(c.p_i, axis=1) <= 0.5 * p.major_axes[c.i] * (1 + 1e-12))
    assert np.all(np.linalg.norm(c.p_j, axis=1) <= 0.5 * p.major_axes[c.j] * (1 + 1e-12))
    with pytest.raises(ValueError, match="kind"):
        p.stress("cauchy")


def test_disk_contact_point_on_centre_line():
    """For disks the contact point is at b_i/2 * (r/sigma) from i towards j."""
    p = dense("disk", 1.0)
    c = p.contacts(points=True)
    b = p.sizes
    r = np.linalg.norm(c.rij, axis=1)
    sigma = 0.5 * (b[c.i] + b[c.j])
    expect_i = -(0.5 * b[c.i] * r / sigma)[:, None] * c.rij / r[:, None]
    expect_j = (0.5 * b[c.j] * r / sigma)[:, None] * c.rij / r[:, None]
    np.testing.assert_allclose(c.p_i, expect_i, rtol=0, atol=1e-15 * p.box)
    np.testing.assert_allclose(c.p_j, expect_j, rtol=0, atol=1e-15 * p.box)
    assert c.p_j is not None and p.contacts().p_i is None


# --------------------------------------------------------------------------
# energy values
# --------------------------------------------------------------------------

def test_two_disks_exact_energy():
    p = pair("disk", 1.0, (5.0, 5.0), (6.0, 5.0), bi=1.0, bj=1.4)
    expect = 0.5 * (1.0 - 1.0 / 1.2) ** 2
    np.testing.assert_allclose(p.energy(), expect, rtol=1e-14)
    # force on i pushes it away from j (-x), |dV/dr| = h / sigma
    g = p.gradient()
    np.testing.assert_allclose(g[0], [(1.0 - 1.0 / 1.2) / 1.2, 0.0, 0.0], rtol=1e-14, atol=0)
    np.testing.assert_allclose(g[1], -g[0], rtol=0, atol=0)


@pytest.mark.parametrize("sep,theta_j,sigma", [
    ((1.4, 0.0), 0.0, 1.5),               # tip to tip: a
    ((0.0, 0.9), 0.0, 1.0),               # side by side: b
    ((1.1, 0.0), np.pi / 2, 1.25),        # T: (a_i + b_j)/2
    ((-1.4, 0.0), np.pi, 1.5),            # head-tail equivalent of tip to tip
])
def test_two_ellipses_exact_energy(sep, theta_j, sigma):
    p = pair("ellipse", 1.5, (5.0, 5.0), (5.0 + sep[0], 5.0 + sep[1]), 0.0, theta_j)
    r = np.hypot(*sep)
    np.testing.assert_allclose(p.energy(), 0.5 * (1.0 - r / sigma) ** 2, rtol=1e-12)
    # symmetric configurations: no torque
    np.testing.assert_allclose(p.gradient()[:, 2], 0.0, rtol=0, atol=1e-15)


def test_ellipse_packing_energy_matches_minkowski_oracle():
    """Whole-packing energy with sigma from the independent Minkowski construction."""
    p = dense("ellipse", 1.7, 0.37, seed=3, n=12, phi=0.8)
    a, b = p.major_axes, p.sizes
    total = 0.0
    for i, j in itertools.combinations(range(p.n), 2):
        rij = le_min_image(p.positions[i] - p.positions[j], p.box, p.strain)
        r = np.hypot(*rij)
        if r >= 0.5 * (a[i] + a[j]):
            continue
        sig = contact_distance_minkowski(rij, p.angles[i], p.angles[j], a[i], b[i], a[j], b[j])
        total += float(harmonic(r, sig))
    assert total > 0.1
    np.testing.assert_allclose(p.energy(), total, rtol=1e-11)


def test_two_dimers_exact_energies():
    # side by side at 0.9: monomer pairs ++ and -- at 0.9, +- at sqrt(0.5^2 + 0.9^2) > 1
    p = pair("dimer", 1.5, (5.0, 5.0), (5.0, 5.9))
    np.testing.assert_allclose(p.energy(), 2 * 0.5 * 0.1**2, rtol=1e-13)
    assert len(p.contacts()) == 2
    # tip to tip at 1.4: the facing monomers at 0.9
    p = pair("dimer", 1.5, (5.0, 5.0), (6.4, 5.0))
    np.testing.assert_allclose(p.energy(), 0.5 * 0.1**2, rtol=1e-13)
    c = p.contacts()
    assert len(c) == 1 and (c.k_i[0], c.k_j[0]) == (0, 1)  # i's +d u monomer meets j's -d u
    # crossed (T): only the monomer of j nearest i, at 0.95 from i's +d u monomer
    p = pair("dimer", 2.0, (5.0, 5.0), (5.0 + 1.45, 5.0 + 0.5), 0.0, np.pi / 2)
    np.testing.assert_allclose(p.energy(), 0.5 * 0.05**2, rtol=1e-12)


def test_dimer_energy_matches_numpy_reference(rng):
    """Fortran vs a slow NumPy reference (each monomer pair, its own minimum image)."""
    for trial in range(200):
        alpha = rng.choice([1.0, 2.0]) if trial < 10 else rng.uniform(1.0, 2.0)
        b = rng.choice([1.0, 1.4], size=2)
        box = 5.0 * alpha * 1.4
        strain = rng.uniform(-2.0, 2.0)
        # centres near a boundary so that images matter
        ri = rng.uniform(-0.5, 0.5, 2) + rng.choice([0.0, box], size=2)
        psi = rng.uniform(0, 2 * np.pi)
        rij = rng.uniform(0.0, 0.5 * alpha * (b[0] + b[1])) * np.array([np.cos(psi), np.sin(psi)])
        pos = np.array([ri, ri - rij])
        ang = rng.uniform(-np.pi, np.pi, 2)
        p = pyjam.Packing("dimer", alpha, pos, ang, b, box, strain)
        ref = dimer_energy_numpy(pos, ang, b, alpha, box, strain)
        np.testing.assert_allclose(p.energy(), ref, rtol=1e-13, atol=1e-300)
    # and a whole dense packing
    p = dense("dimer", 1.37, 1.3)
    ref = dimer_energy_numpy(p.positions, p.angles, p.sizes, 1.37, p.box, 1.3)
    np.testing.assert_allclose(p.energy(), ref, rtol=1e-13)


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 3.0)])
def test_no_overlap_zero_energy_and_gradient(shape, alpha):
    # square lattice with spacing just above the largest particle length
    n_side = 6
    spacing = alpha * 1.4 * (1 + 1e-12)
    xy = np.array([(i, j) for i in range(n_side) for j in range(n_side)], float) * spacing + 0.1
    sizes = np.where(np.arange(n_side**2) % 3 == 0, 1.4, 1.0)
    p = pyjam.Packing(shape, alpha, xy, np.zeros(n_side**2), sizes, n_side * spacing, 0.21)
    assert p.energy() == 0.0
    assert np.all(p.gradient() == 0.0)
    assert len(p.contacts()) == 0
    assert np.all(p.stress() == 0.0)


# --------------------------------------------------------------------------
# limits alpha -> 1
# --------------------------------------------------------------------------

@pytest.mark.parametrize("strain", STRAINS)
def test_ellipses_at_alpha_one_are_disks(strain):
    d = dense("disk", 1.0, strain)
    e = dense("ellipse", 1.0, strain)
    np.testing.assert_array_equal(e.positions, d.positions)  # same configuration
    gd, ge = d.gradient(), e.gradient()
    np.testing.assert_allclose(e.energy(), d.energy(), rtol=1e-13)
    np.testing.assert_allclose(ge[:, :2], gd[:, :2], rtol=0, atol=1e-13 * np.max(np.abs(gd)))
    assert np.all(ge[:, 2] == 0.0)
    # alpha = 1 + 1e-9: within ~1e-8 of the disks
    e9 = dense("ellipse", 1.0 + 1e-9, strain)
    np.testing.assert_allclose(e9.energy(), d.energy(), rtol=1e-8)
    np.testing.assert_allclose(e9.gradient()[:, :2], gd[:, :2], rtol=0, atol=1e-8 * np.max(np.abs(gd)))
    assert np.max(np.abs(e9.gradient()[:, 2])) < 1e-8


@pytest.mark.parametrize("strain", STRAINS)
def test_dimers_at_alpha_one_are_four_coincident_disks(strain):
    """At alpha = 1 a dimer is two coincident disks, and V counts every monomer pair.

    So a dimer pair is 4 coincident disk pairs: V_dimer = 4 V_disk, gradient
    4x, no torque, 4 contacts per overlapping pair. This is the continuous
    limit alpha -> 1+ of the dimer model (checked at alpha = 1 + 1e-12), not
    the single-disk model.
    """
    d = dense("disk", 1.0, strain)
    m = dense("dimer", 1.0, strain)
    gd, gm = d.gradient(), m.gradient()
    np.testing.assert_allclose(m.energy(), 4.0 * d.energy(), rtol=1e-13)
    np.testing.assert_allclose(gm[:, :2], 4.0 * gd[:, :2], rtol=0, atol=1e-13 * np.max(np.abs(gm)))
    assert np.all(gm[:, 2] == 0.0)
    assert len(m.contacts()) == 4 * len(d.contacts())
    np.testing.assert_allclose(m.packing_fraction(), d.packing_fraction(), rtol=1e-15)
    m12 = dense("dimer", 1.0 + 1e-12, strain)
    np.testing.assert_allclose(m12.energy(), m.energy(), rtol=1e-10)


# --------------------------------------------------------------------------
# pair list, pickling, re-entrancy
# --------------------------------------------------------------------------

def test_large_packing_matches_all_pairs_and_survives_moves(rng):
    p = pyjam.random_packing("disk", 1.0, 1920, 0.88, seed=11)
    p.strain = 0.23
    e = p.energy()
    np.testing.assert_allclose(e, disk_energy_numpy(p.positions, p.sizes, p.box, 0.23), rtol=1e-12)
    builds = p.model().n_builds
    # move every particle by much more than the skin, in random directions
    p.positions += rng.normal(scale=0.5, size=p.positions.shape)
    p.strain = 0.61
    e2 = p.energy()
    assert p.model().n_builds > builds
    assert abs(e2 - e) > 1e-3 * e
    np.testing.assert_allclose(e2, disk_energy_numpy(p.positions, p.sizes, p.box, 0.61), rtol=1e-12)
    # a small move within the skin keeps the list and is still exact
    builds = p.model().n_builds
    p.positions[:5] += 0.01
    np.testing.assert_allclose(p.energy(), disk_energy_numpy(p.positions, p.sizes, p.box, 0.61),
                               rtol=1e-12)
    assert p.model().n_builds == builds


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 2.0)])
def test_pickle_round_trip(shape, alpha):
    p = dense(shape, alpha, 1.3)
    e, g = p.energy(), p.gradient()
    q = pickle.loads(pickle.dumps(p))
    assert q.energy() == e
    np.testing.assert_array_equal(q.gradient(), g)
    assert q.strain == 1.3 and q.box == p.box and q.shape == shape and q.alpha == alpha
    # unpickling a never-evaluated packing works too
    r = pickle.loads(pickle.dumps(dense(shape, alpha, 1.3)))
    assert r.energy() == e


def test_interleaved_packings_are_independent():
    """No global state: two live packings evaluated alternately give fresh-object answers."""
    a = dense("ellipse", 1.5, 0.37, seed=1)
    b = dense("ellipse", 2.0, 1.3, seed=2, n=60)
    c = dense("dimer", 1.5, 0.1, seed=3)
    fresh = lambda p: (p.copy().energy(), p.copy().gradient())  # noqa: E731
    for _step in range(4):
        for p in (a, b, c):
            e, g = p.energy(), p.gradient()
            e0, g0 = fresh(p)
            assert e == e0
            np.testing.assert_array_equal(g, g0)
        a.positions += 0.4          # beyond the skin: a rebuilds its list
        b.positions[3] += 0.05      # within the skin
        c.strain += 0.2


# --------------------------------------------------------------------------
# extreme cases
# --------------------------------------------------------------------------

def test_very_different_sizes():
    """b = 1 against b = 100 (alpha = 2): energy from the contact distance, gradient by FD."""
    ti, tj = 0.3, 1.1
    rij = np.array([-50.2, 3.0])
    sig = contact_distance_minkowski(rij, ti, tj, 2.0, 1.0, 200.0, 100.0)
    r = np.hypot(*rij)
    # centres near the origin keep the position ulp (and so the FD error) small
    p = pair("ellipse", 2.0, (0.0, 0.0), -rij, ti, tj, 1.0, 100.0, box=500.0)
    e = p.energy()
    assert 1e-4 < e < 0.5
    np.testing.assert_allclose(e, 0.5 * (1 - r / sig) ** 2, rtol=1e-10)
    g = p.gradient()
    np.testing.assert_allclose(g, fd_gradient(p), rtol=0, atol=FD_RTOL * np.max(np.abs(g)))
    np.testing.assert_allclose(g[0, :2], -g[1, :2], rtol=0, atol=1e-15)


@pytest.mark.parametrize("shape,alpha,ti,tj,direction", [
    ("disk", 1.0, 0.0, 0.0, (1.0, 0.0)),
    ("dimer", 1.5, 0.0, 0.0, (1.0, 0.0)),
    ("ellipse", 1.5, 0.3, 1.1, (np.cos(0.7), np.sin(0.7))),
])
def test_near_zero_overlap(shape, alpha, ti, tj, direction):
    """Separation sigma (1 - 1e-10): V = 0.5 (1e-10)^2 to the rounding of r (~1e-16 / 1e-10)."""
    u = np.array(direction)
    if shape == "disk":
        sigma, sigma_mono = 1.2, 1.2
    elif shape == "dimer":   # tip to tip: centres a_i/2 + a_j/2 - ... ; monomers sigma 1.2 apart
        sigma, sigma_mono = 1.2 + 0.25 + 0.35, 1.2
    else:
        sigma = float(pyjam.contact_distance(u, ti, tj, 1.5, 1.0, 2.1, 1.4))
    h = 1e-10
    sep = sigma - h * (sigma_mono if shape != "ellipse" else sigma)
    p = pair(shape, alpha, sep * u, (0.0, 0.0), ti, tj, 1.0, 1.4)
    e = p.energy()
    np.testing.assert_allclose(e, 0.5 * h * h, rtol=1e-4)
    g = p.gradient()
    assert np.all(np.isfinite(g))
    if shape != "ellipse":
        # |dV/dr| = h / sigma_monomer along u, pushing i away from j
        np.testing.assert_allclose(g[0, :2], -h / sigma_mono * u, rtol=1e-4, atol=1e-25)
    # consistent with the energy: step well inside the overlap, energy is quadratic there
    step = 1e-12
    q = p.copy()
    q.positions[0] += step * u
    ep = q.energy()
    q.positions[0] -= 2 * step * u
    em = q.energy()
    np.testing.assert_allclose((ep - em) / (2 * step), g[0, :2] @ u, rtol=1e-3)
    # slightly apart: exactly nothing
    q = pair(shape, alpha, (sigma + 1e-10) * u, (0.0, 0.0), ti, tj, 1.0, 1.4)
    assert q.energy() == 0.0 and np.all(q.gradient() == 0.0)


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)])
def test_deep_overlap(shape, alpha):
    """Centres 1e-3 sigma apart: finite, FD-consistent gradient."""
    u = np.array([np.cos(0.4), np.sin(0.4)])
    p = pair(shape, alpha, (10.0, 10.0) + 1.2e-3 * u, (10.0, 10.0), 0.2, 1.0, 1.0, 1.4)
    e, g = p.energy(), p.gradient()
    assert np.all(np.isfinite(g)) and np.isfinite(e)
    if shape == "disk":
        np.testing.assert_allclose(e, 0.5 * (1 - 1e-3) ** 2, rtol=1e-13)
    if shape == "dimer":
        ref = dimer_energy_numpy(p.positions, p.angles, p.sizes, alpha, p.box, 0.0)
        np.testing.assert_allclose(e, ref, rtol=1e-13)
    np.testing.assert_allclose(g, fd_gradient(p, h=1e-7), rtol=0, atol=1e-6 * np.max(np.abs(g)))


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5), ("ellipse", 1.0)])
def test_coincident_centres(shape, alpha):
    """r_ij = 0: full overlap, V = 1/2 per (monomer) pair at zero distance, no NaN."""
    p = pair(shape, alpha, (10.0, 10.0), (10.0, 10.0), 0.3, 1.2, 1.0, 1.4)
    e, g = p.energy(), p.gradient()
    c = p.contacts(points=True)
    assert np.isfinite(e) and np.all(np.isfinite(g))
    assert np.all(np.isfinite(c.force)) and np.all(np.isfinite(c.p_i)) and np.all(np.isfinite(c.p_j))
    assert np.all(np.isfinite(p.stress()))
    if shape == "dimer":
        ref = dimer_energy_numpy(p.positions, p.angles, p.sizes, alpha, p.box, 0.0)
        np.testing.assert_allclose(e, ref, rtol=1e-13)
    else:
        assert e == 0.5
        # by symmetry the (sub)gradient chosen at r = 0 is zero
        np.testing.assert_array_equal(g[:, :2], 0.0)
    np.testing.assert_allclose(g[0, :2], -g[1, :2], rtol=0, atol=1e-15)


# --------------------------------------------------------------------------
# the tests run against the built package
# --------------------------------------------------------------------------

def test_tests_import_the_built_package():
    """pyjam comes with its compiled core (an import of the un-built source tree fails in
    pyjam/__init__.py); in CI (a regular install, PYJAM_CI_INSTALLED=1) it is the
    installed copy, not the repository's pyjam/ directory."""
    import importlib.machinery
    import os
    from pathlib import Path
    assert pyjam._core.__file__.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))
    if os.environ.get("PYJAM_CI_INSTALLED"):
        source = Path(__file__).resolve().parents[1] / "pyjam"
        assert Path(pyjam.__file__).resolve().parent != source, pyjam.__file__


# --------------------------------------------------------------------------
# finite but far coordinates (issue 7, defect 1): the core must neither crash
# nor return garbage. Far from the primary box (beyond about 2^20 box lengths)
# the core maps positions into it exactly (fmod) and evaluates there; the
# reference below applies the same Lees-Edwards wrap in NumPy.
# --------------------------------------------------------------------------

def le_wrap_numpy(pos, box, strain):
    """Positions mapped into [0, L)^2 by the Lees-Edwards lattice, exact remainders."""
    g = strain - np.floor(strain + 0.5)
    x, y = pos[:, 0], pos[:, 1]
    yw = np.mod(y, box)
    xs = np.mod(x, box) - np.mod((y - yw) * g, box)
    return np.column_stack([np.mod(xs, box), yw])


def model_of(p):
    return EnergyModel(p.shape, p.major_axes, p.sizes, p.box, p.strain)


def far_case(shape, alpha, offset, axis, strain, seed=3):
    """A dense packing and the same one moved far away along ``axis`` (0, 1 or both)."""
    p = dense(shape, alpha, strain, seed=seed)
    q = p.coordinates().copy()
    rng = np.random.default_rng(seed)
    if offset >= 1e100:
        # no float near 1e300 is within a box length of another: spread the
        # particles over [offset, 1.05 offset), whose remainders are pseudo-random
        for ax in axis:
            q[:, ax] = offset * (1.0 + rng.uniform(0.0, 0.05, p.n))
    else:
        for ax in axis:
            q[:, ax] += offset
    return p, q


def test_far_coordinate_does_not_kill_the_interpreter(tmp_path):
    """The issue's reproduction (N = 30 disks, one x moved by 1.31e10 box units) in a subprocess
    (run outside the source tree, which `python -c` would otherwise put first on sys.path)."""
    import subprocess
    import sys
    code = (
        "import numpy as np, pyjam\n"
        "from pyjam.energy import EnergyModel\n"
        "p = pyjam.random_packing('disk', 1.0, 30, 0.9, 7)\n"
        "m = EnergyModel('disk', p.major_axes, p.sizes, p.box)\n"
        "for dx in (1.28e10, 1.31e10, 1e12, 1e300, -1e300):\n"
        "    q = p.coordinates().copy(); q[0, 0] += dx\n"
        "    e, g = m.energy_gradient(q, np.ones(30))\n"
        "    c = m.contacts(q, np.ones(30), points=True)\n"
        "    assert np.isfinite(e) and np.all(np.isfinite(g)), dx\n"
        "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stderr[-2000:])


FAR_CASES = [(1.31e10, (0,), 0.37), (-1e12, (0,), 0.37), (1e12, (1,), 0.0), (1e12, (0, 1), 1.0),
             (3e15, (0, 1), 0.0), (1e300, (0,), 0.37), (-1e300, (0, 1), 0.0), (1.7e308, (0, 1), 0.0)]


@pytest.mark.parametrize("offset, axis, strain", FAR_CASES)
@pytest.mark.parametrize("case", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)], ids=case_id)
def test_far_coordinates_equal_wrapped_ones(case, offset, axis, strain):
    shape, alpha = case
    p, q = far_case(shape, alpha, offset, axis, strain)
    m = model_of(p)
    rl = np.ones(p.n)
    e, g = m.energy_gradient(q, rl)
    c = m.contacts(q, rl, points=True)
    qw = q.copy()
    qw[:, :2] = le_wrap_numpy(q[:, :2], p.box, strain)
    assert np.all((qw[:, :2] >= 0) & (qw[:, :2] <= p.box))
    ew, gw = model_of(p).energy_gradient(qw, rl)
    cw = model_of(p).contacts(qw, rl, points=True)
    assert ew > 0.1  # a dense configuration: the comparison can fail
    np.testing.assert_allclose(e, ew, rtol=1e-13)
    np.testing.assert_allclose(g, gw, rtol=0, atol=1e-13 * np.max(np.abs(gw)))
    assert len(c["i"]) == len(cw["i"])
    for k in ("i", "j", "k_i", "k_j"):
        np.testing.assert_array_equal(c[k], cw[k])
    for k in ("force", "rij", "overlap", "torque_i", "torque_j", "p_i", "p_j"):
        np.testing.assert_allclose(c[k], cw[k], rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(cw[k]))))


def test_far_packing_matches_all_pairs_reference():
    """N = 1920 disks spread over [1e12, 2e12)^2: the cell list misses no pair."""
    p = pyjam.random_packing("disk", 1.0, 1920, 0.88, seed=11)
    rng = np.random.default_rng(5)
    q = 1e12 * (1.0 + rng.uniform(0.0, 1.0, size=(p.n, 2)))
    e, _ = model_of(p).energy_gradient(q, np.ones(p.n))
    ref = disk_energy_numpy(le_wrap_numpy(q, p.box, 0.0), p.sizes, p.box, 0.0)
    assert ref > 1.0
    np.testing.assert_allclose(e, ref, rtol=1e-12)


def test_moving_far_and_back_keeps_the_list_exact():
    """Far, near, far: the pair list is rebuilt as needed and every energy is exact."""
    p = dense("ellipse", 1.5, 0.37)
    m = model_of(p)
    rl = np.ones(p.n)
    q0 = p.coordinates().copy()
    e0 = m.energy_gradient(q0, rl)[0]
    for off in (1e12, 0.0, 1e300, 0.0, -1e10):
        q = q0.copy()
        q[:, 0] += off
        qw = q.copy()
        qw[:, :2] = le_wrap_numpy(q[:, :2], p.box, 0.37)
        np.testing.assert_allclose(m.energy_gradient(q, rl)[0], model_of(p).energy_gradient(qw, rl)[0],
                                   rtol=1e-13)
    np.testing.assert_allclose(m.energy_gradient(q0, rl)[0], e0, rtol=1e-15)


# --------------------------------------------------------------------------
# the guarded facade (issue 7, defect 3): every argument validated, documented
# negative status codes, the Python side maps each to an exception
# --------------------------------------------------------------------------

from pyjam import _core  # noqa: E402
from pyjam import energy as energy_mod  # noqa: E402

API = _core.pyjam_api


def raw_workspace(shape, n, maxp=4000):
    """Correctly sized workspace arrays for n particles, from the core's own sizes."""
    sid = {"disk": 0, "dimer": 1, "ellipse": 2}[shape]
    nsites, nwork, nstate, nstats, nrec, info = API.workspace_sizes(sid, n)
    assert info == 0 and nrec == 11
    return dict(ref=np.zeros((2, nsites), order="F"), g_ref=np.zeros(1),
                pairs=np.zeros((2, maxp), dtype=np.int32, order="F"),
                state=np.array([-1, 0, 0], dtype=np.int64), work=np.zeros((2, nwork), order="F"),
                stats=np.zeros(nstats, dtype=np.int64))


def raw_args(p, **over):
    """Arguments of pyjam_api.energy_gradient for packing p, with overrides."""
    shape = p.shape
    nd = 2 if shape == "disk" else 3
    args = dict(shape_id={"disk": 0, "dimer": 1, "ellipse": 2}[shape],
                q=np.asfortranarray(p.coordinates().T), rot_len=np.ones(p.n), a=p.major_axes.copy(),
                b=p.sizes.copy(), box=p.box, g=0.0, skin=0.3, tol=1e-10, maxit=60)
    args.update(raw_workspace(shape, p.n))
    args.update(over)
    assert args["q"].shape[0] == nd or "q" in over
    return args


FIRE_OK = dict(ftol=1e-12, etol=0.0, max_steps=10, dt_max=0.5, n_min=5, f_inc=1.1, f_dec=0.5,
               alpha_start=0.1, f_alpha=0.99, fire_state=np.array([0.05, 0.1, 0.0]))

CODES = {  # the facade's documented codes (fsrc/pyjam_api.f90)
    "pairs_full": 1, "shape_id": -1, "nd": -2, "ref": -4, "pairs": -5, "work": -6, "state": -7,
    "stats": -8, "maxit": -9, "tol": -10, "box": -11, "q": -12, "rot_len": -13, "axes": -14,
    "box_small": -15, "skin": -16, "strain": -17,
}


def bad_energy_calls(p):
    """(code, overrides) for each invalid argument of energy_gradient, for packing p."""
    n = p.n
    ws = raw_workspace(p.shape, n)
    q_nan = np.asfortranarray(p.coordinates().T).copy(order="F")
    q_nan[0, 3] = np.nan
    a_bad = p.major_axes.copy()
    a_bad[2] = 0.5 * p.sizes[2]
    return [
        ("shape_id", dict(shape_id=7)),
        ("shape_id", dict(shape_id=-1)),
        ("nd", dict(shape_id=1 if p.shape == "disk" else 0)),
        ("ref", dict(ref=np.zeros((2, ws["ref"].shape[1] - 1), order="F"))),
        ("ref", dict(ref=np.zeros((2, ws["ref"].shape[1] + 5), order="F"))),
        ("work", dict(work=np.zeros((2, ws["work"].shape[1] - 1), order="F"))),
        ("work", dict(work=np.zeros((2, 3 * ws["work"].shape[1]), order="F"))),
        ("state", dict(state=np.array([-1, 0], dtype=np.int64))),
        ("state", dict(state=np.array([10**9, 0, 0], dtype=np.int64))),
        ("stats", dict(stats=np.zeros(5, dtype=np.int64))),
        ("maxit", dict(maxit=0)),
        ("tol", dict(tol=0.0)),
        ("tol", dict(tol=float("nan"))),
        ("box", dict(box=float("inf"))),
        ("box", dict(box=float("nan"))),
        ("q", dict(q=q_nan)),
        ("rot_len", dict(rot_len=np.zeros(n))),
        ("axes", dict(a=a_bad)),
        ("axes", dict(b=np.full(n, np.nan))),
        ("box_small", dict(box=1.9 * float(np.max(p.major_axes)))),
        ("skin", dict(skin=-0.1)),
        ("skin", dict(skin=float("nan"))),
        ("strain", dict(g=0.7)),
        ("strain", dict(g=float("nan"))),
    ]


@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)])
def test_facade_refuses_every_invalid_argument(shape, alpha):
    """Each invalid argument gives its own negative code, V = 0, grad = 0, and no write."""
    p = dense(shape, alpha)
    e, _, info = API.energy_gradient(**raw_args(p))
    assert info == 0 and e > 0.1
    for name, over in bad_energy_calls(p):
        args = raw_args(p, **over)
        state0 = args["state"].copy()
        e, grad, info = API.energy_gradient(**args)
        assert info == CODES[name], (name, over, info)
        assert e == 0.0 and np.all(grad == 0.0)
        np.testing.assert_array_equal(args["state"], state0)   # nothing built
        assert energy_mod.status_message(info) != "unknown status code"
        # contacts (no stats argument) and fire run the same checks
        if name != "stats":
            c_args = {k: v for k, v in args.items() if k != "stats"}
            assert API.contacts(**c_args, want_points=1, maxc=100)[-1] == CODES[name], name
        q0 = args["q"].copy()
        out = API.fire(**args, v=np.zeros_like(args["q"], order="F"), **FIRE_OK)
        assert out[-1] == CODES[name], name
        np.testing.assert_array_equal(args["q"], q0)


@pytest.mark.parametrize("over, code", [
    (dict(ftol=0.0), -20), (dict(ftol=float("nan")), -20), (dict(etol=-1.0), -21),
    (dict(max_steps=-1), -22), (dict(dt_max=float("nan")), -23), (dict(n_min=-1), -24),
    (dict(f_inc=0.9), -25), (dict(f_dec=1.0), -26), (dict(alpha_start=1.5), -27),
    (dict(f_alpha=0.0), -28), (dict(fire_state=np.array([float("nan"), 0.1, 0.0])), -29),
    (dict(fire_state=np.array([0.05, 0.1, 2.5])), -29), (dict(fire_state=np.array([0.9, 0.1, 0.0])), -29),
])
def test_facade_refuses_invalid_fire_arguments(over, code):
    p = dense("ellipse", 1.5)
    args = raw_args(p)
    q0 = args["q"].copy()
    fire_args = dict(FIRE_OK, **over)
    out = API.fire(**args, v=np.zeros_like(args["q"], order="F"), **fire_args)
    assert out[-1] == code
    np.testing.assert_array_equal(args["q"], q0)
    v = np.zeros_like(args["q"], order="F")
    v[0, 0] = np.nan
    assert API.fire(**args, v=v, **FIRE_OK)[-1] == -30


def test_facade_reports_a_full_pair_list_without_writing_past_it():
    p = dense("disk", 1.0)
    args = raw_args(p, pairs=np.zeros((2, 3), dtype=np.int32, order="F"))
    e, grad, info = API.energy_gradient(**args)
    assert info == CODES["pairs_full"]
    assert args["state"][0] == -1 and args["state"][2] > 3   # pairs needed
    assert e == 0.0 and np.all(grad == 0.0)


def test_status_messages_are_documented():
    for code in list(CODES.values()) + [0, 2] + list(range(-30, -19)) + list(range(-44, -39)):
        text = energy_mod.status_message(code)
        assert text and text != "unknown status code", code
    for code in (3, 99, -19, -31, -45, -1000):
        assert energy_mod.status_message(code) == "unknown status code"


class FakeCore:
    """Stands in for pyjam_api: returns a fixed status from every call."""

    def __init__(self, real, info):
        self.real, self.info, self.calls = real, info, 0

    def __getattr__(self, name):
        return getattr(self.real, name)

    def energy_gradient(self, *args):
        self.calls += 1
        q = args[1]
        return 0.0, np.zeros(q.shape, order="F"), self.info


@pytest.mark.parametrize("info, exc", [(7, RuntimeError), (-99, RuntimeError), (-12, ValueError),
                                       (1, RuntimeError)])
def test_unexpected_status_raises_and_never_loops(monkeypatch, info, exc):
    """Only status 1 means "grow the pair list" (and only once per call); nothing loops."""
    p = dense("disk", 1.0)
    m = model_of(p)
    fake = FakeCore(API, info)
    monkeypatch.setattr(energy_mod, "_api", fake)
    with pytest.raises(exc):
        m.energy_gradient(p.coordinates(), np.ones(p.n))
    assert fake.calls <= 3


def test_energy_model_refuses_nan_coordinates_by_name():
    p = dense("ellipse", 1.5)
    m = model_of(p)
    q = p.coordinates().copy()
    q[4, 2] = np.inf
    with pytest.raises(ValueError, match="q contains NaN or infinite"):
        m.energy_gradient(q, np.ones(p.n))
    with pytest.raises(ValueError, match="q contains NaN or infinite"):
        m.contacts(q, np.ones(p.n))
    with pytest.raises(ValueError, match="shape"):
        m.energy_gradient(q[:-1], np.ones(p.n - 1))


@pytest.mark.parametrize("kwargs, match", [
    (dict(shape="square"), "shape"),
    (dict(a=[1.0, np.nan, 1.0]), "a contains NaN"),
    (dict(b=[1.0, 1.0]), "b must have shape"),
    (dict(a=[1.0, 0.5, 1.0]), "a must be >= b"),
    (dict(b=[1.0, 0.0, 1.0], a=[1.0, 1.0, 1.0]), "b must be positive"),
    (dict(box=0.0), "box"),
    (dict(box=float("nan")), "box"),
    (dict(box=1.5), "box = 1.5 is too small"),
    (dict(strain=float("inf")), "strain"),
    (dict(pw_tol=0.0), "pw_tol"),
    (dict(pw_maxit=0), "pw_maxit"),
    (dict(pw_maxit=2.5), "pw_maxit"),
    (dict(skin=-1.0), "skin"),
    (dict(pair_capacity=0), "pair_capacity"),
    (dict(pair_margin=-0.5), "pair_margin"),
])
def test_energy_model_validates_its_arguments(kwargs, match):
    base = dict(shape="disk", a=[1.0, 1.0, 1.0], b=[1.0, 1.0, 1.0], box=10.0)
    base.update(kwargs)
    shape, a, b, box = base.pop("shape"), base.pop("a"), base.pop("b"), base.pop("box")
    with pytest.raises(ValueError, match=match):
        EnergyModel(shape, a, b, box, **base)


# --------------------------------------------------------------------------
# sizes that do not fit (issue 7, defect 2): refused up front, 64-bit counters
# --------------------------------------------------------------------------

def test_counters_are_64_bit():
    p = dense("ellipse", 1.5)
    m = model_of(p)
    m.energy_gradient(p.coordinates(), np.ones(p.n))
    assert m.stats.dtype == np.int64 and m.stats[1] > 0


@pytest.mark.parametrize("shape", ["disk", "dimer", "ellipse"])
def test_a_system_beyond_32_bit_indices_is_refused_by_n(shape):
    with pytest.raises(ValueError, match=r"n = 3000000000 .* too large"):
        energy_mod.check_size(shape, 3_000_000_000)


def test_a_system_beyond_the_memory_is_refused_before_allocating(monkeypatch):
    monkeypatch.setattr(energy_mod, "_available_bytes", lambda: 64 * 2**30)
    need = energy_mod.check_size("ellipse", 30_000_000)           # pyjam jam -n 30000000 fits
    assert 2**30 < need < 64 * 2**30
    with pytest.raises(ValueError, match=r"n = 300000000 ellipses needs about .* GiB"):
        energy_mod.check_size("ellipse", 300_000_000)
    monkeypatch.setattr(energy_mod, "_available_bytes", lambda: 10**5)
    with pytest.raises(ValueError, match=r"n = 1000 disks needs about"):
        EnergyModel("disk", np.ones(1000), np.ones(1000), 100.0)
    for bad in (0, -5, 2.5, True):
        with pytest.raises(ValueError, match="n must"):
            energy_mod.check_size("disk", bad)


@pytest.mark.parametrize("kwargs, match", [
    (dict(tol=0.0), "tol"), (dict(tol=-1e-10), "tol"), (dict(tol=float("nan")), "tol"),
    (dict(maxit=0), "maxit"), (dict(maxit=-3), "maxit"), (dict(maxit=2.5), "maxit"),
])
def test_contact_distance_refuses_bad_newton_knobs(kwargs, match):
    """tol <= 0, NaN, maxit <= 0 only warned before (maxit = 0 gave sigma 3e-4 off)."""
    with pytest.raises(ValueError, match=match):
        pyjam.contact_distance([1.3, 0.4], 0.1, 0.7, 1.5, 1.0, 2.1, 1.4, **kwargs)


def test_contact_distance_axes_out_of_range_are_refused_not_nan():
    """a_i = 1e300 against b_i = 1 gave NaN silently; a pair of size 1e300 is fine."""
    with pytest.raises(ValueError, match="within a factor 2\\^100"):
        pyjam.contact_distance([[1.3, 0.4], [1.0, 0.0]], 0.1, 0.7, [1.5, 1e300], 1.0, 2.1, 1.4)
    s = pyjam.contact_distance([1.3e300, 0.4e300], 0.1, 0.7, 1.5e300, 1.0e300, 2.1e300, 1.4e300)
    s1 = pyjam.contact_distance([1.3, 0.4], 0.1, 0.7, 1.5, 1.0, 2.1, 1.4)
    np.testing.assert_allclose(s / 1e300, s1, rtol=1e-14)
    s = pyjam.contact_distance([1.3e-200, 0.4e-200], 0.1, 0.7, 1.5, 1.0, 2.1, 1.4)   # only r's direction matters
    np.testing.assert_allclose(s, s1, rtol=1e-14)
    # the facade's own checks, for a direct caller
    one = np.ones(1)
    r = np.asfortranarray([[1.3], [0.4]])
    *_, bad, info = API.contact_distance(r, 0.1 * one, 0.7 * one, 1e300 * one, one, 2.1 * one, 1.4 * one,
                                         1e-10, 60)
    assert (bad, info) == (1, -44)
    *_, bad, info = API.contact_distance(r, 0.1 * one, 0.7 * one, 1.5 * one, one, 2.1 * one, 1.4 * one, 0.0, 60)
    assert (bad, info) == (0, -10)
    *_, bad, info = API.contact_distance(np.zeros((2, 1), order="F"), one, one, one, one, one, one, 1e-10, 60)
    assert (bad, info) == (1, -41)


def test_the_strain_is_wrapped_by_pyjam_space():
    """One definition of gamma mod 1 (pyjam.space.wrap_strain), kept importable from pyjam.energy,
    and the one the model's geometry uses."""
    from pyjam import space
    assert energy_mod.wrap_strain is space.wrap_strain
    for gamma in (0.0, 0.37, 0.5, -0.5, 1.3, -7.75, 1e6 + 0.25):
        m = EnergyModel("disk", np.ones(3), np.ones(3), 10.0, strain=gamma)
        assert m.g == space.wrap_strain(gamma) and -0.5 <= m.g < 0.5


@pytest.mark.parametrize("make", [
    lambda n: pyjam.random_packing("ellipse", 1.5, n, 0.5, 0),
    lambda n: pyjam.jam("ellipse", 1.5, n, 0),
    lambda n: pyjam.jam("dimer", 1.5, n, 0),
])
def test_jam_and_random_packing_refuse_a_huge_n_before_allocating(make, monkeypatch):
    """n = 3e9 is refused by check_size (32-bit indices) before the size mixture, positions or
    workspace of n particles exist: nothing of size n may be allocated first."""
    import pyjam.packing as packing_mod

    def no_mixture(n):
        raise AssertionError(f"bidisperse_sizes({n}) called before the size check")

    monkeypatch.setattr(packing_mod, "bidisperse_sizes", no_mixture)
    monkeypatch.setattr(pyjam.protocol, "bidisperse_sizes", no_mixture)
    with pytest.raises(ValueError, match=r"n = 3000000000 .* too large"):
        make(3_000_000_000)


def test_jam_and_random_packing_refuse_what_memory_cannot_hold(monkeypatch):
    """A size within the 32-bit limits but beyond the memory available is refused by name too."""
    monkeypatch.setattr(energy_mod, "_available_bytes", lambda: 2**20)
    with pytest.raises(ValueError, match=r"n = 30000 ellipses needs about .* GiB"):
        pyjam.random_packing("ellipse", 1.5, 30_000, 0.5, 0)
    with pytest.raises(ValueError, match=r"n = 30000 dimers needs about .* GiB"):
        pyjam.jam("dimer", 1.5, 30_000, 0)
