"""Tests of the Packing value type: areas and packing fraction, contact
statistics and rattlers, nematic order, reproducibility, input validation.

Conventions (docs/conventions.md): full axes, b = minor axis, a = alpha b; dimer
= two disks of diameter b with centres (alpha - 1) b apart; rattlers have
fewer than 3 contacts (each overlapping monomer pair of dimers counts) and are
removed recursively; z = 2 N_c / (N - N_r); N_c,iso = d_f N' - 1 - N_u.
"""

import numpy as np
import pytest

import pyjam

PI = np.pi


def disks(xy, box, d=1.0):
    xy = np.asarray(xy, dtype=float)
    return pyjam.Packing("disk", 1.0, xy, np.zeros(len(xy)), np.full(len(xy), d), box)


# --------------------------------------------------------------------------
# areas and packing fraction
# --------------------------------------------------------------------------

# docs/references.md, "Dimer areas": A / b^2 by numerical integration, 7 decimals.
DIMER_AREAS = [(1.0, 0.7853982), (1.1, 0.8852312), (1.2, 0.9840567), (1.4, 1.1744596),
               (1.5, 1.2637039), (1.6, 1.3471487), (1.8, 1.4890458), (2.0, 1.5707963)]


@pytest.mark.parametrize("alpha,area", DIMER_AREAS)
def test_dimer_area_reference_table(alpha, area):
    # rounded to 7 decimals: |error| <= 5e-8 on values >= 0.785
    np.testing.assert_allclose(pyjam.particle_area("dimer", alpha, 1.0), area, rtol=1e-7)
    # areas scale as b^2
    np.testing.assert_allclose(pyjam.particle_area("dimer", alpha, 1.4), 1.96 * area, rtol=1e-7)


def test_dimer_area_limits():
    # alpha = 1: one disk; alpha = 2: two tangent disks
    assert pyjam.particle_area("dimer", 1.0, 1.0) == PI / 4
    assert pyjam.particle_area("dimer", 2.0, 1.0) == PI / 2
    np.testing.assert_allclose(pyjam.particle_area("dimer", 1.0, 1.4), PI * 1.4**2 / 4, rtol=1e-15)
    np.testing.assert_allclose(pyjam.particle_area("dimer", 2.0, 1.4), PI * 1.4**2 / 2, rtol=1e-15)
    # strictly between, and increasing in alpha (the lens shrinks)
    alphas = np.linspace(1.0, 2.0, 41)
    areas = np.array([pyjam.particle_area("dimer", a, 1.0) for a in alphas])
    assert np.all(np.diff(areas) > 0)


def test_ellipse_and_disk_areas():
    for alpha in (1.0, 1.5, 3.0, 10.0):
        for b in (1.0, 1.4, 0.3):
            np.testing.assert_allclose(pyjam.particle_area("ellipse", alpha, b),
                                       PI * alpha * b * b / 4, rtol=1e-15)
    np.testing.assert_allclose(pyjam.particle_area("disk", 1.0, [1.0, 1.4]),
                               [PI / 4, PI * 1.96 / 4], rtol=1e-15)


@pytest.mark.parametrize("shape,alpha", [("ellipse", 2.5), ("dimer", 1.5), ("disk", 1.0)])
def test_packing_fraction_of_known_configuration(shape, alpha):
    sizes = np.array([1.0, 1.0, 1.4, 2.0])
    xy = np.array([[1.0, 1.0], [9.0, 1.0], [1.0, 9.0], [9.0, 9.0]])
    box = 17.5
    p = pyjam.Packing(shape, alpha, xy, np.zeros(4), sizes, box)
    if shape == "dimer":
        x = alpha - 1
        per_b2 = (PI / 2) * (1 - (np.arccos(x) - x * np.sqrt(alpha * (2 - alpha))) / PI)
        area = per_b2 * np.sum(sizes**2)
    else:
        area = PI * alpha * np.sum(sizes**2) / 4   # pi a b / 4 with a = alpha b
    np.testing.assert_allclose(p.packing_fraction(), area / box**2, rtol=1e-14)
    # independent of positions, orientations and strain
    p.positions += 3.3
    p.angles += 0.7
    p.strain = 0.4
    np.testing.assert_allclose(p.packing_fraction(), area / box**2, rtol=1e-14)


@pytest.mark.parametrize("phi", [0.05, 0.2, 0.5, 0.84, 0.9, 0.99])
@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.3), ("ellipse", 2.5)])
def test_random_packing_hits_phi(shape, alpha, phi):
    p = pyjam.random_packing(shape, alpha, 30, phi, seed=4)
    np.testing.assert_allclose(p.packing_fraction(), phi, rtol=1e-14)
    assert p.strain == 0.0
    assert np.all((p.positions >= 0) & (p.positions < p.box))


def test_bidisperse_sizes():
    for n in (3, 30, 120, 1920):
        s = pyjam.bidisperse_sizes(n)
        assert s.shape == (n,)
        assert np.sum(s == 1.0) == 2 * n // 3 and np.sum(s == 1.4) == n // 3
    p = pyjam.random_packing("ellipse", 1.5, 30, 0.5, seed=0)
    np.testing.assert_array_equal(np.sort(p.sizes), np.sort(pyjam.bidisperse_sizes(30)))
    np.testing.assert_allclose(p.major_axes, 1.5 * p.sizes, rtol=1e-15)
    # explicit sizes lift the divisibility rule
    q = pyjam.random_packing("disk", 1.0, 31, 0.5, seed=0, sizes=np.linspace(1, 2, 31))
    np.testing.assert_array_equal(q.sizes, np.linspace(1, 2, 31))


# --------------------------------------------------------------------------
# contact statistics
# --------------------------------------------------------------------------

def triangular_lattice(nx=7, ny=8, spacing=0.98):
    """Staggered rows of nx disks (diameter 1) in a square box of side nx * spacing.

    Row spacing L / ny = 0.8575 makes the diagonal neighbours 0.988 apart: all
    six neighbours overlap, the next shell (>= 1.70) does not.
    """
    box = nx * spacing
    dy = box / ny
    xy = [((ix + 0.5 * (iy % 2)) * spacing, iy * dy) for iy in range(ny) for ix in range(nx)]
    return disks(xy, box)


def test_compressed_triangular_lattice_has_z_six():
    p = triangular_lattice()
    s = p.contact_statistics()
    assert p.n == 56
    assert s["n_rattlers"] == 0 and not s["rattlers"].any()
    assert s["n_contacts"] == 3 * p.n
    assert s["z"] == 6.0
    assert p.contact_number() == (6.0, 0)
    assert s["dof"] == 2 and s["z_iso"] == 4.0
    assert s["n_contacts_iso"] == 2 * p.n - 1
    assert s["n_rotational_rattlers"] == 0
    counts = np.bincount(np.concatenate([p.contacts().i, p.contacts().j]), minlength=p.n)
    assert np.all(counts == 6)


def flower_with_chain():
    """A central disk C with a ring of 6 (each touching C and its 2 ring neighbours),
    a disk P touching ring disks R0, R1 and a disk X, X touching only P, and an
    isolated disk far away. Diameter 1; touching pairs are 0.98 apart.
    """
    s = 0.98
    c = np.array([10.0, 10.0])
    ring = [c + s * np.array([np.cos(k * PI / 3), np.sin(k * PI / 3)]) for k in range(6)]
    p_ = ring[0] + ring[1] - c                    # rhombus: 0.98 from R0 and R1, 1.70 from C
    x_ = p_ + s * (p_ - c) / np.linalg.norm(p_ - c)
    far = c + np.array([5.0, 5.0])
    xy = np.array([c] + ring + [p_, x_, far])
    return disks(xy, 20.0)   # indices: 0 C, 1..6 ring, 7 P, 8 X, 9 isolated


def test_rattlers_removed_recursively():
    p = flower_with_chain()
    c = p.contacts()
    counts = np.bincount(np.concatenate([c.i, c.j]), minlength=p.n)
    np.testing.assert_array_equal(counts, [6, 4, 4, 3, 3, 3, 3, 3, 1, 0])
    s = p.contact_statistics()
    # X (1 contact) and the isolated disk go first; then P is left with 2
    np.testing.assert_array_equal(np.flatnonzero(s["rattlers"]), [7, 8, 9])
    assert s["n_rattlers"] == 3
    assert s["n_contacts"] == 12          # 6 spokes + 6 ring bonds
    np.testing.assert_allclose(s["z"], 2 * 12 / 7, rtol=1e-15)
    assert p.contact_number() == (s["z"], 3)


def test_rattler_threshold_parameter():
    p = flower_with_chain()
    s0 = p.contact_statistics(rattler_threshold=0)
    assert s0["n_rattlers"] == 0 and s0["n_contacts"] == len(p.contacts()) == 15
    s1 = p.contact_statistics(rattler_threshold=1)
    np.testing.assert_array_equal(np.flatnonzero(s1["rattlers"]), [9])
    s2 = p.contact_statistics(rattler_threshold=2)   # X goes; P keeps 2 contacts
    np.testing.assert_array_equal(np.flatnonzero(s2["rattlers"]), [8, 9])
    assert s2["n_contacts"] == 14
    s4 = p.contact_statistics(rattler_threshold=4)   # the ring goes, then R0, R1, then C
    assert s4["n_rattlers"] == p.n and s4["n_contacts"] == 0 and s4["z"] == 0.0


def test_isolated_particle_is_rattler():
    p = disks([[2.0, 2.0], [7.0, 7.0], [2.0, 7.0]], 10.0)
    s = p.contact_statistics()
    assert s["n_rattlers"] == 3 and s["n_contacts"] == 0 and s["z"] == 0.0


def dimer_column_with_side_dimer():
    """Five alpha = 2 dimers (b = 1, horizontal) stacked 0.98 apart, periodic in y
    (box 4.9): each column dimer touches its two neighbours monomer to monomer
    (++ and --: 4 contacts). A sixth horizontal dimer T pokes its left monomer
    (k = 1, at -d u) 0.1 to the right of a column dimer's right monomer, touching
    three column dimers with that monomer only.
    """
    col = [(0.0, 0.98 * k) for k in range(5)]
    t = (0.5 + 0.1 + 0.5, 0.98)
    xy = np.array(col + [t])
    return pyjam.Packing("dimer", 2.0, xy, np.zeros(6), np.ones(6), 4.9)


def test_dimer_rotational_rattler():
    p = dimer_column_with_side_dimer()
    c = p.contacts()
    on_t = (c.i == 5) | (c.j == 5)
    assert np.sum(on_t) == 3 and len(c) == 13
    k_t = np.where(c.i[on_t] == 5, c.k_i[on_t], c.k_j[on_t])
    assert np.all(k_t == 1)                  # all on T's -d u monomer
    s = p.contact_statistics()
    assert s["n_rattlers"] == 0              # T has 3 contacts: not a rattler
    assert s["n_rotational_rattlers"] == 1
    np.testing.assert_array_equal(np.flatnonzero(s["rotational_rattlers"]), [5])
    assert s["dof"] == 3 and s["z_iso"] == 6.0
    assert s["n_contacts_iso"] == 3 * 6 - 1 - 1
    np.testing.assert_allclose(s["z"], 2 * 13 / 6, rtol=1e-15)
    # without T nobody is a rotational rattler (every column dimer uses both monomers)
    q = pyjam.Packing("dimer", 2.0, p.positions[:5], np.zeros(5), np.ones(5), 4.9)
    sq = q.contact_statistics()
    assert sq["n_rotational_rattlers"] == 0 and sq["n_contacts"] == 10 and sq["n_rattlers"] == 0


def test_rattlers_are_not_rotational_rattlers():
    # an isolated pair tip to tip: one contact each, on one monomer, but rattlers
    p = pyjam.Packing("dimer", 1.5, [[5.0, 5.0], [6.4, 5.0]], [0.0, 0.0], [1.0, 1.0], 20.0)
    s = p.contact_statistics()
    assert s["n_rattlers"] == 2 and s["n_rotational_rattlers"] == 0
    s1 = p.contact_statistics(rattler_threshold=1)
    assert s1["n_rattlers"] == 0 and s1["n_rotational_rattlers"] == 2


def test_other_shapes_have_no_rotational_rattlers():
    for shape, alpha in (("ellipse", 1.5), ("disk", 1.0)):
        p = pyjam.random_packing(shape, alpha, 30, 0.9, seed=2)
        s = p.contact_statistics()
        assert s["n_rotational_rattlers"] == 0 and not s["rotational_rattlers"].any()
        assert s["dof"] == p.dof_per_particle


# --------------------------------------------------------------------------
# nematic order
# --------------------------------------------------------------------------

def test_nematic_order():
    rng = np.random.default_rng(3)
    n = 3000
    xy = rng.uniform(0, 200, (n, 2))
    sizes = np.ones(n)

    def S(angles):
        return pyjam.Packing("ellipse", 2.0, xy, angles, sizes, 200.0).nematic_order()

    np.testing.assert_allclose(S(np.full(n, 0.83)), 1.0, rtol=1e-14)
    # head-tail symmetry: theta and theta + pi are the same direction
    mixed = 0.83 + PI * rng.integers(-3, 4, n)
    np.testing.assert_allclose(S(mixed), 1.0, rtol=1e-12)
    # perpendicular halves cancel
    np.testing.assert_allclose(S(np.where(np.arange(n) % 2 == 0, 0.2, 0.2 + PI / 2)), 0.0, atol=1e-12)
    # isotropic: |mean exp(2i theta)| ~ sqrt(pi / (4 n)) = 0.016
    assert S(rng.uniform(0, PI, n)) < 0.06
    # a known intermediate value: <cos 2(theta - theta0)> for a uniform spread of +-w
    w = 0.4
    np.testing.assert_allclose(S(0.83 + w * ((2 * np.arange(n) + 1) / n - 1)), np.sin(2 * w) / (2 * w), rtol=1e-6)
    # disks have no orientation
    assert pyjam.Packing("disk", 1.0, xy, np.zeros(n), sizes, 200.0).nematic_order() == 0.0


# --------------------------------------------------------------------------
# reproducibility
# --------------------------------------------------------------------------

@pytest.mark.parametrize("shape,alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 2.0)])
def test_random_packing_is_reproducible(shape, alpha):
    a = pyjam.random_packing(shape, alpha, 60, 0.7, seed=123)
    b = pyjam.random_packing(shape, alpha, 60, 0.7, seed=123)
    c = pyjam.random_packing(shape, alpha, 60, 0.7, seed=124)
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.angles.tobytes() == b.angles.tobytes()
    assert a.sizes.tobytes() == b.sizes.tobytes() and a.box == b.box
    assert a.energy() == b.energy()
    assert not np.any(a.positions == c.positions)
    if shape != "disk":
        assert not np.any(a.angles == c.angles)
        assert np.all((a.angles >= 0) & (a.angles < PI))
    assert a.energy() != c.energy()
    # a Generator is accepted and consumed like the seed
    g = pyjam.random_packing(shape, alpha, 60, 0.7, seed=np.random.default_rng(123))
    assert g.positions.tobytes() == a.positions.tobytes()


# --------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------

XY = [[1.0, 1.0], [5.0, 5.0], [2.0, 8.0]]


def make(**over):
    kw = dict(shape="ellipse", alpha=1.5, positions=XY, angles=[0.0, 0.1, 0.2],
              sizes=[1.0, 1.0, 1.4], box=10.0)
    kw.update(over)
    return pyjam.Packing(kw.pop("shape"), kw.pop("alpha"), kw.pop("positions"), kw.pop("angles"),
                         kw.pop("sizes"), kw.pop("box"), **kw)


def test_valid_input_builds():
    p = make()
    assert p.n == 3
    # the three ellipses are far apart (nearest centres 4.1 apart, longest axis 2.1): no energy at all
    assert p.energy() == 0.0 and len(p.contacts()) == 0
    # two disks of diameter 1 at distance 0.9: V = (1 - 0.9)^2 / 2 exactly as the model says
    q = disks([[1.0, 1.0], [1.9, 1.0], [5.0, 5.0]], 10.0)
    assert q.energy() == pytest.approx(0.5 * 0.1 ** 2, rel=1e-12)


@pytest.mark.parametrize("n", [31, 32, 100])
def test_n_not_divisible_by_three(n):
    with pytest.raises(ValueError, match=r"\bn\b.*divisible by 3"):
        pyjam.random_packing("disk", 1.0, n, 0.5, seed=0)
    with pytest.raises(ValueError, match=r"\bn\b"):
        pyjam.bidisperse_sizes(n)


@pytest.mark.parametrize("n", [2.0, "30", True, 0])
def test_n_not_a_valid_integer(n):
    with pytest.raises(ValueError, match=r"\bn\b"):
        pyjam.random_packing("disk", 1.0, n, 0.5, seed=0)


@pytest.mark.parametrize("shape,alpha", [
    ("ellipse", 0.99), ("dimer", 0.5), ("disk", 0.9),       # alpha < 1
    ("dimer", 2.0 + 1e-12), ("dimer", 3.0),                 # dimers at most 2
    ("disk", 1.5), ("disk", 1.0 + 1e-15),                   # disks exactly 1
    ("ellipse", float("nan")), ("ellipse", float("inf")), ("ellipse", "big"),
])
def test_bad_alpha(shape, alpha):
    with pytest.raises(ValueError, match="alpha"):
        make(shape=shape, alpha=alpha)
    with pytest.raises(ValueError, match="alpha"):
        pyjam.random_packing(shape, alpha, 30, 0.5, seed=0)
    with pytest.raises(ValueError, match="alpha"):
        pyjam.particle_area(shape, alpha, 1.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_positions(bad):
    xy = np.array(XY)
    xy[1, 0] = bad
    with pytest.raises(ValueError, match="positions"):
        make(positions=xy)


def test_nonfinite_angles():
    with pytest.raises(ValueError, match="angles"):
        make(angles=[0.0, np.nan, 0.0])


@pytest.mark.parametrize("over,name", [
    (dict(positions=[[1.0, 1.0, 0.0], [5.0, 5.0, 0.0], [2.0, 8.0, 0.0]]), "positions"),
    (dict(positions=[1.0, 2.0, 3.0]), "positions"),
    (dict(angles=[0.0, 0.1]), "angles"),
    (dict(angles=[[0.0, 0.1, 0.2]]), "angles"),
    (dict(sizes=[1.0, 1.0]), "sizes"),
    (dict(sizes=[1.0, 1.0, 1.4, 1.4]), "sizes"),
    (dict(sizes=[[1.0], [1.0], [1.4]]), "sizes"),
])
def test_wrong_array_shapes(over, name):
    with pytest.raises(ValueError, match=name):
        make(**over)


@pytest.mark.parametrize("sizes", [[1.0, -1.0, 1.4], [1.0, 0.0, 1.4], [1.0, np.nan, 1.4]])
def test_bad_sizes(sizes):
    with pytest.raises(ValueError, match="sizes"):
        make(sizes=sizes)
    with pytest.raises(ValueError, match="sizes"):
        pyjam.random_packing("disk", 1.0, 3, 0.5, seed=0, sizes=sizes)


@pytest.mark.parametrize("phi", [0.0, 1.0, -0.1, 1.5, np.nan, np.inf, "dense"])
def test_bad_phi(phi):
    with pytest.raises(ValueError, match="phi"):
        pyjam.random_packing("disk", 1.0, 30, phi, seed=0)


@pytest.mark.parametrize("shape", ["ellipses", "Disk", "sphere", "", None, 3])
def test_unknown_shape(shape):
    with pytest.raises(ValueError, match="shape"):
        make(shape=shape)
    with pytest.raises(ValueError, match="shape"):
        pyjam.random_packing(shape, 1.0, 30, 0.5, seed=0)


def test_box_too_small():
    # the largest particle is 1.5 * 1.4 = 2.1 long: the box must exceed 4.2
    with pytest.raises(ValueError, match="box"):
        make(box=4.19)
    make(box=4.21)
    for box in (0.0, -10.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="box"):
            make(box=box)
    p = make()
    with pytest.raises(ValueError, match="box"):
        p.box = -1.0
    with pytest.raises(ValueError, match="box"):
        p.box = 4.0        # too small, refused at once (before any energy evaluation)
    assert p.box == 10.0
    p.energy()
    with pytest.raises(ValueError, match="box"):
        p.box = 4.0        # ... and after one
    assert p.box == 10.0
    with pytest.raises(ValueError, match="box"):
        p.model().box = 4.0   # too small for the minimum image
    with pytest.raises(ValueError, match="box"):
        pyjam.random_packing("ellipse", 3.0, 3, 0.9, seed=0)   # a tiny box for 3 long ellipses


@pytest.mark.parametrize("strain", [np.nan, np.inf, -np.inf, "sheared"])
def test_bad_strain(strain):
    with pytest.raises(ValueError, match="strain"):
        make(strain=strain)
    p = make(strain=0.2)
    with pytest.raises(ValueError, match="strain"):
        p.strain = strain
    assert p.strain == 0.2   # a refused value leaves the state unchanged


@pytest.mark.parametrize("threshold", [-1, -3, 1.5, True, "3"])
def test_bad_rattler_threshold(threshold):
    p = flower_with_chain()
    with pytest.raises(ValueError, match="rattler_threshold"):
        p.contact_statistics(rattler_threshold=threshold)
    with pytest.raises(ValueError, match="rattler_threshold"):
        p.contact_number(rattler_threshold=threshold)


def test_too_few_particles():
    with pytest.raises(ValueError, match="positions"):
        pyjam.Packing("disk", 1.0, [[1.0, 1.0]], [0.0], [1.0], 10.0)


def test_nan_set_after_construction_is_refused():
    p = pyjam.random_packing("ellipse", 1.5, 30, 0.8, 0)
    p.positions[3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        p.energy()
    q = pyjam.random_packing("dimer", 1.5, 30, 0.8, 0)
    q.angles[0] = np.inf
    with pytest.raises(ValueError, match="NaN or infinite"):
        pyjam.minimize(q)


# --------------------------------------------------------------------------
# issue 7: coordinates far outside the box, complex input, typed statistics
# --------------------------------------------------------------------------

def grid_packing(strain):
    """30 disks on a 1/64 grid in a box of side 8 (few significant bits: image shifts are exact)."""
    rng = np.random.default_rng(17)
    xy = rng.integers(0, 512, size=(30, 2)) / 64.0
    return pyjam.Packing("disk", 1.0, xy, np.zeros(30), pyjam.bidisperse_sizes(30), 8.0, strain)


@pytest.mark.parametrize("cells", [1, -3, 2 ** 33, -(2 ** 33)])
@pytest.mark.parametrize("strain", [0.0, 0.375, -1.25])
def test_lees_edwards_images_far_away_are_the_same_particle(cells, strain):
    """(x + k gamma L + m L, y + k L) is the particle at (x, y), however large k and m: the energy,
    gradient and contacts are bit for bit those of the packing in the box. Coordinates near 2^31 L
    used to overflow the core's cell index and kill the interpreter."""
    p = grid_packing(strain)
    assert p.energy() > 0.0
    q = p.copy()
    L = p.box
    moved = [0, 7, 29]
    shift = np.array([cells * strain * L + 5 * cells * L, cells * L])
    q.positions = q.positions.copy()
    q.positions[moved] += shift
    assert np.array_equal(q.positions[moved] - shift, p.positions[moved])   # the shift itself is exact
    assert q.energy() == p.energy()
    np.testing.assert_array_equal(q.gradient(), p.gradient())
    cp, cq = p.contacts(), q.contacts()
    np.testing.assert_array_equal(cq.i, cp.i)
    np.testing.assert_array_equal(cq.rij, cp.rij)
    np.testing.assert_array_equal(q.wrapped_positions(), p.positions)
    # the wrong Lees-Edwards sign would move the image by 2 k gamma L (not a lattice vector)
    if strain % 1.0 not in (0.0, 0.5) and abs(cells) < 2 ** 30:
        r = p.copy()
        r.positions = r.positions.copy()
        r.positions[moved] += np.array([-cells * strain * L, cells * L])
        assert r.energy() != p.energy()


def test_coordinates_at_1e10_box_lengths_give_finite_results():
    p = pyjam.random_packing("disk", 1.0, 30, 0.9, 3)
    q = p.copy()
    q.positions = q.positions.copy()
    q.positions[0, 0] += 1.31e10          # the reported crash
    q.positions[1] += 1e12
    assert np.isfinite(q.energy())
    assert len(q.contacts()) > 0 and np.all(np.isfinite(q.gradient()))
    w = q.wrapped_positions()
    assert np.all((w >= 0.0) & (w < q.box))
    # particles 2.. are untouched: their mutual contacts are the same
    far = {0, 1}
    key = lambda c: {(i, j) for i, j in zip(c.i.tolist(), c.j.tolist()) if i not in far and j not in far}  # noqa: E731
    assert key(q.contacts()) == key(p.contacts())


def test_positions_inside_or_near_the_box_reach_the_core_unchanged():
    """Only particles farther than one box length from the cell are wrapped: a minimizer's drift
    across the boundary keeps its bits, so runs are reproducible exactly as before."""
    p = pyjam.random_packing("ellipse", 1.5, 30, 0.85, 4)
    p.strain = 0.3
    pos = p.positions.copy()
    pos[:5] += np.array([0.99, -0.99]) * p.box
    p.positions = pos
    np.testing.assert_array_equal(p.coordinates()[:, :2], pos)
    pos[0, 1] = 2.5 * p.box
    p.positions = pos
    c = p.coordinates()
    np.testing.assert_array_equal(c[1:, :2], pos[1:])
    assert 0.0 <= c[0, 1] < p.box and 0.0 <= c[0, 0] < p.box


@pytest.mark.parametrize("name", ["positions", "angles", "sizes"])
def test_complex_and_boolean_arrays_are_refused(name):
    base = {"positions": np.array(XY), "angles": np.array([0.0, 0.1, 0.2]), "sizes": np.array([1.0, 1.0, 1.4])}
    for bad in (base[name] + 0j, base[name] > 0):
        with pytest.raises(ValueError, match=name):
            make(**{name: bad})


def test_complex_positions_set_after_construction_are_refused():
    p = make()
    p.positions = p.positions + 1j
    with pytest.raises(ValueError, match="positions must be a real array"):
        p.energy()


@pytest.mark.parametrize("b", [-1.0, 0.0, np.nan, [1.0, -1.4], "1", 1 + 0j])
def test_particle_area_refuses_bad_sizes(b):
    """particle_area(b=-1) used to return a positive area."""
    for shape, alpha in (("disk", 1.0), ("ellipse", 1.5), ("dimer", 1.5)):
        with pytest.raises(ValueError, match=r"\bb\b"):
            pyjam.particle_area(shape, alpha, b)


@pytest.mark.parametrize("seed", [-1, 1.5, "x", None, True, [1, 2]])
def test_bad_seed_is_refused_by_name(seed):
    """A bad seed used to give numpy's 'expected non-negative integer' or a TypeError."""
    with pytest.raises(ValueError, match="seed"):
        pyjam.random_packing("disk", 1.0, 30, 0.5, seed)


@pytest.mark.parametrize("kwargs, name", [
    ({"pw_maxit": 2.5}, "pw_maxit"), ({"pw_maxit": 0}, "pw_maxit"), ({"skin": -1.0}, "skin"),
    ({"pw_tol": "a"}, "pw_tol"), ({"info": [1, 2]}, "info"), ({"jam_result": {}}, "jam_result"),
])
def test_bad_packing_options(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make(**kwargs)


def test_contact_statistics_is_typed_and_indexable():
    p = flower_with_chain()
    s = p.contact_statistics()
    assert isinstance(s, pyjam.ContactStatistics)
    assert s.n_contacts == s["n_contacts"] == 12 and s.n_prime == p.n - 3
    assert set(s) >= {"n_contacts", "n_rattlers", "rattlers", "z", "dof", "z_iso", "n_contacts_iso",
                      "n_rotational_rattlers", "rotational_rattlers"}
    assert dict(s)["z"] == s.z
    with pytest.raises(KeyError):
        s["nope"]
    d = s.to_dict()
    assert d["rattlers"] == [7, 8, 9]
    back = pyjam.ContactStatistics.from_dict(d)
    assert back == s
    np.testing.assert_array_equal(back.rattlers, s.rattlers)


def test_force_balance_check():
    """max_generalized_force is the quantity the minimizer's force rule tests; an unrelaxed packing
    is not at force balance, a relaxed one is."""
    for shape, alpha in (("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)):
        p = pyjam.random_packing(shape, alpha, 30, 0.9, 2)
        assert not p.is_force_balanced()
        assert p.max_generalized_force() > 1e-3 * p.mean_contact_force() > 0
        q, res = pyjam.minimize(p, ftol=1e-13)
        assert res.converged
        assert q.max_generalized_force() == pytest.approx(res.max_generalized_force, rel=1e-12)
        assert q.max_generalized_force() < 1e-13
        assert q.is_force_balanced() and q.is_force_balanced(rtol=1e-8)
    # no overlaps at all: trivially balanced
    assert make().is_force_balanced()
    with pytest.raises(ValueError, match="rtol"):
        make().is_force_balanced(rtol=0)


def test_subset_keeps_box_and_strain():
    p = pyjam.random_packing("dimer", 1.5, 30, 0.8, 1)
    p.strain = 0.2
    q = p.subset([0, 3, 5])
    assert (q.n, q.box, q.strain, q.shape, q.alpha) == (3, p.box, 0.2, "dimer", 1.5)
    np.testing.assert_array_equal(q.positions, p.positions[[0, 3, 5]])
    mask = np.zeros(p.n, dtype=bool)
    mask[[1, 2]] = True
    np.testing.assert_array_equal(p.subset(mask).sizes, p.sizes[[1, 2]])


@pytest.mark.parametrize("make", [
    lambda **kw: pyjam.random_packing("ellipse", 1.5, 12, 0.3, 1, **kw),
    lambda **kw: pyjam.energy.EnergyModel("ellipse", np.full(3, 1.5), np.ones(3), 10.0, **kw),
])
def test_former_pw_keyword_names_warn_and_still_work(make):
    """newton_tol / newton_maxit were renamed pw_tol / pw_maxit (the contact solve, not the minimizer)."""
    with pytest.warns(DeprecationWarning, match="pw_tol"):
        obj = make(newton_tol=3e-11)
    assert obj.pw_tol == 3e-11
    with pytest.warns(DeprecationWarning, match="pw_maxit"):
        assert obj.newton_maxit == obj.pw_maxit
    with pytest.raises(ValueError, match="pw_tol only"):
        make(newton_tol=3e-11, pw_tol=1e-10)
    with pytest.raises(TypeError, match="unexpected keyword"):
        make(newton_tolerance=1.0)


def test_jam_accepts_the_former_pw_keyword_with_a_warning():
    with pytest.warns(DeprecationWarning, match="pw_tol"):
        p = pyjam.jam("ellipse", 1.5, 12, seed=1, vtol=1e-6, newton_tol=2e-10)
    assert p.pw_tol == 2e-10
