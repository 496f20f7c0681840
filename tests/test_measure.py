"""The Section-4 measurements (pyjam.measure) on synthetic curves, hand-made inputs and relaxed packings."""
import math

import numpy as np
import pytest

import pyjam
from pyjam import measure
from pyjam.testing import jammed_packing


def ar1(rng, n, rho, scale):
    """Stationary AR(1) noise with lag-1 correlation rho and standard deviation scale."""
    e = rng.normal(0.0, scale * math.sqrt(1 - rho * rho), n)
    x = np.empty(n)
    x[0] = rng.normal(0.0, scale)
    for k in range(1, n):
        x[k] = rho * x[k - 1] + e[k]
    return x


# -- yield stress --------------------------------------------------------------------------------

def test_yield_stress_recovers_a_known_plateau_with_a_calibrated_error():
    """Sigma = Sy (1 - exp(-gamma/0.05)) + correlated noise: the estimate is unbiased and its
    batch-means error matches the spread of the estimates over independent curves."""
    rng = np.random.default_rng(7)
    gamma = np.arange(1001) * 1e-3
    sy, rho, scale = 2.0e-3, 0.8, 2.0e-4
    est, err, inside = [], [], 0
    for _ in range(300):
        s = sy * (1 - np.exp(-gamma / 0.05)) + ar1(rng, gamma.size, rho, scale)
        y = measure.yield_stress(gamma, s)
        est.append(y.value)
        err.append(y.stderr)
        inside += abs(y.value - sy) <= 2 * y.stderr
        assert y.window[1] == 1.0 and 0.25 - 0.01 <= y.fraction <= 0.5
    est, err = np.array(est), np.array(err)
    # exact standard error of the mean of 500 AR(1) points with rho = 0.8
    n = 500
    k = np.arange(1, n)
    exact = scale * math.sqrt((1 + 2 * np.sum((1 - k / n) * rho ** k)) / n)
    assert abs(est.mean() - sy) < 4 * est.std() / math.sqrt(est.size)       # no bias
    assert 0.9 * exact <= est.std() <= 1.3 * exact           # windows of 250-500 points, mostly the longest
    assert np.median(err) == pytest.approx(est.std(), rel=0.25)             # the error is calibrated
    assert 0.85 <= inside / 300 <= 0.99                                     # ~95 % coverage of +-2 stderr


def test_white_noise_error_is_sigma_over_root_n():
    rng = np.random.default_rng(3)
    x = rng.normal(5.0, 1.0, 4000)
    mean, err, blocks = measure.batch_means_error(x, 16)
    assert mean == pytest.approx(x.mean())
    assert err == pytest.approx(1 / math.sqrt(4000), rel=0.4)
    assert blocks.size == 16


def test_a_curve_that_keeps_rising_is_not_a_plateau():
    rng = np.random.default_rng(1)
    gamma = np.arange(501) * 2e-3
    s = 1e-3 + 2e-3 * gamma + ar1(rng, gamma.size, 0.5, 2e-5)
    y = measure.yield_stress(gamma, s)
    assert not y.plateau and y.fraction == pytest.approx(0.25, abs=0.011)
    assert y.trend == pytest.approx(2e-3, rel=0.1)


def test_slow_approach_picks_a_shorter_window():
    """A plateau reached only in the last third: the window shrinks until the trend is gone."""
    rng = np.random.default_rng(11)
    gamma = np.arange(1001) * 1e-3
    s = np.where(gamma < 0.65, 1e-3 * gamma / 0.65, 1e-3) + ar1(rng, gamma.size, 0.5, 1e-6)
    y = measure.yield_stress(gamma, s)
    assert y.plateau and 0.65 - 1e-12 <= y.window[0] <= 0.68
    assert y.value == pytest.approx(1e-3, abs=3 * y.stderr)
    # the ramp's end is cut off: its bias would be many errors
    assert abs(np.mean(s[500:]) - 1e-3) > 10 * y.stderr


def test_unjammed_states_are_left_out_of_the_yield_stress():
    rng = np.random.default_rng(5)
    gamma = np.arange(1001) * 1e-3
    s = 1e-3 + ar1(rng, gamma.size, 0.5, 1e-5)
    jammed = np.ones(gamma.size, dtype=bool)
    jammed[850:950] = False
    s_unjammed = s.copy()
    s_unjammed[850:950] = 0.0                               # Sigma = 0 plateau of an unjammed stretch
    y = measure.yield_stress(gamma, s_unjammed, jammed)
    ref = np.mean(s[y.window[0] <= gamma][jammed[y.window[0] <= gamma]])
    assert y.value == pytest.approx(ref, rel=1e-12)
    assert y.n_unjammed == np.count_nonzero(~jammed[y.window[0] <= gamma])
    assert y.n_points + y.n_unjammed == np.count_nonzero(gamma >= y.window[0])
    naive = measure.yield_stress(gamma, s_unjammed)
    assert naive.value < y.value - 10 * y.stderr            # including them would bias Sigma^y low


def test_yield_stress_rejects_bad_input():
    with pytest.raises(ValueError, match="gamma and sigma"):
        measure.yield_stress(np.arange(10.0), np.arange(9.0))
    with pytest.raises(ValueError, match="min_fraction"):
        measure.yield_stress(np.arange(100.0), np.ones(100), max_fraction=1.5)



def test_too_few_jammed_points_give_an_undefined_estimate_not_an_error():
    """A run near jamming that is unjammed most of the time (the README's example at N = 120 raised
    ValueError "too few jammed points"): no estimate, said in the result; combine_runs skips it."""
    jammed = np.zeros(100, dtype=bool)
    jammed[::10] = True                                   # 5 jammed points in the last half, 16 needed
    y = measure.yield_stress(np.arange(100.0), np.ones(100), jammed)
    assert not y.defined and math.isnan(y.value) and math.isnan(y.stderr) and not y.plateau
    assert "too few jammed points" in y.message and "5 in the last 0.5" in y.message and "need >= 16" in y.message
    assert (y.n_points, y.n_unjammed) == (5, 45)
    good = measure.yield_stress(np.arange(100.0), np.ones(100))
    assert good.defined and good.message == "" and good.value == 1.0
    assert measure.combine_runs([y, good, good])[0::2] == (1.0, 2)


def test_combine_runs():
    m, e, n = measure.combine_runs([1.0, 2.0, 3.0, float("nan")])
    assert (m, n) == (2.0, 3) and e == pytest.approx(1 / math.sqrt(3))
    assert math.isnan(measure.combine_runs([1.0])[1])


# -- Fig. 8: scaled curves and G_int ---------------------------------------------------------------

def test_secant_modulus_of_a_stiffening_curve():
    """Sigma = G gamma (1 + gamma / g1): G_int = Sy / gamma_y with gamma_y the root of Sigma = Sy."""
    G, g1, sy = 0.05, 0.02, 2e-3
    gamma = np.linspace(0, 0.2, 20001)
    s = G * gamma * (1 + gamma / g1)
    gy = (-1 + math.sqrt(1 + 4 * sy / (G * g1))) / (2 / g1)
    g_int, gamma_y = measure.secant_modulus(gamma, s, sy)
    assert gamma_y == pytest.approx(gy, rel=1e-6)
    assert g_int == pytest.approx(sy / gy, rel=1e-6)
    assert g_int / G > 1                                     # stiffening: mean slope above the initial one
    x, y = measure.scaled_curve(gamma, s, G, sy)
    k = np.searchsorted(y, 1.0)
    assert x[k] == pytest.approx(gy * G / sy, rel=1e-3)      # the scaled curve reaches 1 at gamma_y G / Sy


def test_secant_modulus_of_a_linear_curve_is_the_modulus_and_subtracts_residual_stress():
    gamma = np.linspace(0, 0.1, 101)
    s = 1e-4 + 0.03 * gamma
    g_int, gy = measure.secant_modulus(gamma, s, 1.5e-3)
    assert g_int == pytest.approx(0.03, rel=1e-12)
    assert gy == pytest.approx((1.5e-3 - 1e-4) / 0.03, rel=1e-12)
    assert all(math.isnan(v) for v in measure.secant_modulus(gamma, s, 1.0))          # never reaches it
    assert all(math.isnan(v) for v in measure.secant_modulus(gamma, s, 1e-4))         # starts there
    with pytest.raises(ValueError, match="sigma_y"):
        measure.scaled_curve(gamma, s, 0.03, 0.0)


# -- gamma_p -------------------------------------------------------------------------------------

def plastic_curve(gamma, ge=0.01, gp=0.1, g1=0.5, s_pl=1e-4, s_y=5e-4, smooth=0.0):
    """Linear rise to s_pl at ge, flat to gp, linear rise to s_y at g1, flat after."""
    if smooth == 0:
        return np.interp(gamma, [0, ge, gp, g1, 10], [0, s_pl, s_pl, s_y, s_y])
    # the same corners rounded by softplus over a strain `smooth`
    def ramp(x):
        return smooth * np.logaddexp(0, x / smooth)
    return (s_pl / ge * (ramp(gamma) - ramp(gamma - ge)) + (s_y - s_pl) / (g1 - gp)
            * (ramp(gamma - gp) - ramp(gamma - g1)))


@pytest.mark.parametrize("smooth,noise,tol", [(0.0, 0.0, 2e-3), (0.0, 5e-6, 6e-3), (0.01, 2e-6, 0.02)])
def test_plastic_plateau_end_is_found(smooth, noise, tol):
    rng = np.random.default_rng(2)
    gamma = np.arange(801) * 1e-3
    s = plastic_curve(gamma, smooth=smooth) + rng.normal(0, noise, gamma.size)
    pp = measure.plastic_plateau(gamma, s, 5e-4 * 0.98)
    assert pp.plateau
    assert pp.gamma_p == pytest.approx(0.1, abs=tol)
    assert pp.gamma_e == pytest.approx(0.01, abs=max(tol, 3e-3))
    assert pp.slopes[1] == pytest.approx(0.0, abs=2e-4)
    assert pp.sigma_plateau == pytest.approx(1e-4, rel=0.1)


def test_a_linear_rise_to_yield_has_no_plastic_plateau():
    """Ellipse-like: stress roughly linear up to the yield stress, then flat."""
    gamma = np.arange(801) * 1e-3
    s = np.minimum(gamma * 4e-3, 8e-4) * (1 + 0.1 * np.sin(gamma * 40))
    pp = measure.plastic_plateau(gamma, s, 8e-4 * 0.98)
    assert not pp.plateau and math.isnan(pp.gamma_p)


# -- stress drops ---------------------------------------------------------------------------------

def test_stress_drops_of_a_sawtooth():
    rng = np.random.default_rng(4)
    n = 2000
    gamma = np.arange(n) * 1e-3
    inc = np.full(n - 1, 1e-6) + rng.normal(0, 1e-7, n - 1)       # loading G dgamma with noise
    where = np.sort(rng.choice(np.arange(10, n - 10, 20), 25, replace=False))     # >= 20 steps apart
    sizes = rng.uniform(2e-6, 2e-5, 25)
    inc[where] = -sizes                                             # one-step drops
    inc[where[:5] + 1] = -1e-6                                      # five drops last two steps
    s = np.concatenate([[0.0], np.cumsum(inc)])
    d = measure.stress_drops(s, gamma)
    assert d.count == 25
    expect = sizes.copy()
    expect[:5] += 1e-6
    assert np.allclose(d.sizes, expect, rtol=1e-9)
    assert np.array_equal(d.start, where) and np.array_equal(d.stop[:5] - d.start[:5], [2] * 5)
    assert d.noise == pytest.approx(1e-7, rel=0.15)
    assert d.rate == pytest.approx(25 / 1.999, rel=1e-9)
    # an unjammed stretch is skipped: drops touching it are not counted
    jam = np.ones(n, dtype=bool)
    jam[where[-1] + 1] = False                                     # a one-step drop
    assert measure.stress_drops(s, gamma, jam).count == 24


def test_a_smooth_curve_has_no_stress_drops():
    gamma = np.linspace(0, 1, 1001)
    assert measure.stress_drops(2e-3 * np.tanh(gamma / 0.1), gamma).count == 0


# -- contacts and nematic order ---------------------------------------------------------------------

def test_changed_fraction_by_particle_and_by_monomer_pair():
    n = 10
    # at gamma = 0: pairs (0,1) [monomers (0,0) and (1,0)], (2,3) [(0,1)]
    c0p = measure.contact_codes([0, 1, 2], [1, 0, 3], n)
    c0m = measure.contact_codes([0, 1, 2], [1, 0, 3], n, [0, 0, 0], [0, 1, 1])
    assert c0p.size == 2 and c0m.size == 3                # (1,0) with k (0,1) is (0,1) with k (1,0)
    # at gamma: (0,1) on monomers (0,0) and (0,1); (2,3) on (1,1); new pair (4,5)
    cp = measure.contact_codes([0, 0, 3, 4], [1, 1, 2, 5], n)
    cm = measure.contact_codes([0, 0, 3, 4], [1, 1, 2, 5], n, [0, 0, 1, 0], [0, 1, 1, 0])
    assert measure.changed_fraction(c0p, cp) == pytest.approx(1 / 3)          # (4,5) only
    # monomer pairs at gamma: (0,1|0,0) kept, (0,1|0,1) new, (2,3|1,1) new, (4,5|0,0) new
    assert measure.changed_fraction(c0m, cm) == pytest.approx(3 / 4)
    assert math.isnan(measure.changed_fraction(c0p, np.zeros(0)))
    with pytest.raises(ValueError, match="monomer"):
        measure.contact_codes([0], [1], n, [-1], [-1])


def test_nematic_order_is_the_largest_eigenvalue_of_Q_and_the_best_director(rng):
    for spread in (0.2, 1.0, 5.0):
        th = 0.7 + spread * rng.normal(size=200) + np.pi * rng.integers(0, 2, 200)   # head-tail symmetric
        s, th0 = measure.nematic_order(th)
        u = np.column_stack([np.cos(th), np.sin(th)])
        q = 2 * np.einsum("ka,kb->ab", u, u) / th.size - np.eye(2)
        assert s == pytest.approx(np.linalg.eigvalsh(q)[-1], rel=1e-12, abs=1e-14)
        grid = np.linspace(-np.pi / 2, np.pi / 2, 20001)
        avg = np.cos(2 * (th[None, :] - grid[:, None])).mean(axis=1)
        assert s == pytest.approx(avg.max(), rel=1e-6)
        assert np.cos(2 * (th - th0)).mean() == pytest.approx(s, rel=1e-12)
    assert measure.nematic_order(np.full(5, 0.3)) == pytest.approx((1.0, 0.3))


# -- stress on hand-made contact lists -------------------------------------------------------------

def test_virial_and_love_on_a_hand_made_contact():
    # one contact along x: force +f on i, r_ij = (r, 0); a second along y
    f = np.array([[0.2, 0.0], [0.0, 0.1]])
    r = np.array([[0.9, 0.0], [0.0, 1.1]])
    box = 3.0
    sv = measure.virial_stress(f, r, box)
    assert np.allclose(sv, [[-0.18 / 9, 0], [0, -0.11 / 9]])
    # contact points shared by both particles: p_i - p_j = -r_ij
    pi = -0.4 * r
    pj = 0.6 * r
    assert np.allclose(measure.love_stress(f, pi, pj, box), sv, rtol=1e-15)
    # a tilted pair gives a shear stress
    f = np.array([[0.1, 0.1]])
    r = np.array([[1.0, 1.0]])
    assert measure.virial_stress(f, r, 2.0)[0, 1] == pytest.approx(-0.1 / 4)


def test_monomer_offsets_convention():
    o = measure.monomer_offsets([0.0, np.pi / 2], [0, 1], [0.25, 0.5])
    assert np.allclose(o, [[0.25, 0.0], [0.0, -0.5]])


def test_is_jammed():
    assert measure.is_jammed(10, 1e-4, 1e-11)
    assert not measure.is_jammed(10, 1e-13, 1e-11)
    assert not measure.is_jammed(0, 1e-4, 1e-11)


def test_plastic_plateau_refuses_curves_of_unequal_lengths():
    """Was an IndexError from the boolean mask; now a ValueError naming gamma and sigma."""
    with pytest.raises(ValueError, match="gamma and sigma must be 1-D of equal length"):
        measure.plastic_plateau(np.arange(20.0), np.arange(19.0))
    with pytest.raises(ValueError, match="gamma and sigma"):
        measure.plastic_plateau(np.arange(20.0).reshape(4, 5), np.arange(20.0).reshape(4, 5))


# -- one definition per quantity of a relaxed state ------------------------------------------------

def test_f_r_is_nan_without_contacts_and_counts_both_pairs():
    """changed_fraction: |C \\ C0| / |C|, NaN for an empty C (not 0, which would read as "nothing changed");
    contact_changes: by particle pair and by monomer pair (several monomer contacts of a dimer pair are one
    particle pair); for particles without monomers (k = -1) the two are one count."""
    assert math.isnan(measure.changed_fraction(np.array([1, 2]), np.array([], dtype=np.int64)))
    assert measure.changed_fraction(np.array([], dtype=np.int64), np.array([5, 7])) == 1.0

    class C:                                              # a duck-typed contact list
        def __init__(self, i, j, k_i, k_j):
            self.i, self.j, self.k_i, self.k_j = map(np.array, (i, j, k_i, k_j))
    ref = measure.contact_reference(C([0, 0, 1], [1, 1, 2], [0, 1, 0], [0, 0, 1]), 4)
    assert ref[0].size == 2 and ref[1].size == 3
    # one new monomer contact of an old pair (0, 1), one new pair (2, 3)
    now = C([0, 0, 0, 2], [1, 1, 1, 3], [0, 1, 1, 0], [0, 0, 1, 0])
    assert measure.contact_changes(ref, now, 4) == (1 / 2, 2 / 4)
    no = C([], [], [], [])
    assert all(math.isnan(x) for x in measure.contact_changes(ref, no, 4))
    plain = C([0, 2], [1, 3], [-1, -1], [-1, -1])
    r = measure.contact_reference(plain, 4)
    assert r[0] is r[1]
    assert measure.contact_changes(r, C([0, 1], [1, 3], [-1, -1], [-1, -1]), 4) == (0.5, 0.5)


def test_nematic_order_of_a_packing_is_nan_for_disks():
    """S and theta_0 of a disk packing are undefined (a disk's angle is a dummy 0): NaN, not 0 (isotropic)
    or 1 (what nematic_order of the dummy angles would say)."""
    disks = pyjam.random_packing("disk", 1.0, 12, 0.5, 1)
    assert all(math.isnan(x) for x in measure.packing_nematic_order(disks))
    assert measure.nematic_order(disks.angles) == (1.0, 0.0)
    ell = pyjam.random_packing("ellipse", 1.5, 12, 0.5, 1)
    assert measure.packing_nematic_order(ell) == measure.nematic_order(ell.angles)


def test_pressure_is_minus_half_the_trace():
    s = np.array([[-3.0, 0.5], [0.5, -1.0]])
    assert measure.pressure(s) == 2.0
    p = pyjam.random_packing("ellipse", 1.5, 12, 0.9, 2)
    assert measure.pressure(p.stress()) == p.pressure()


@pytest.fixture(scope="module")
def balanced_dimers():
    """Relaxed dimer packings (force and torque balance to 1e-13) at alpha 1.1, 1.5, 2.0: at phi_J + 1e-2
    and sheared by 0.02 from there (a state with shear stress)."""
    out = []
    for alpha in (1.1, 1.5, 2.0):
        p = pyjam.compress(jammed_packing("dimer", alpha, 24, 1), 1e-2)
        q, res = pyjam.shear.shear_step(p, 0.02)
        assert res.converged
        out += [p, q]
    return out


def test_mirrored_love_sum_is_the_monomer_pair_sum_at_balance(balanced_dimers):
    """docs/shear.md: the Love sum with Appendix D's printed offset d (cos theta, -sin theta) exceeds the
    monomer-pair sum by (1/L^2) sym sum_i 2 d_i f_i u_i (x) u~_i at force and torque balance, whose xy part
    is 0 (u_x u~_y + u_y u~_x = 0) and whose xx part cancels the bond stress (Sigma~_xx = Sigma^V_xx).
    Checked on relaxed states (residual forces < 1e-13); off balance the identity fails."""
    for p in balanced_dimers:
        assert p.max_generalized_force() < 1e-13
        sl, sm, sv = measure.mirrored_love_stress(p), measure.monomer_virial_stress(p), p.stress()
        scale = np.abs(sv).max()
        assert abs(sl[0, 1] - sm[0, 1]) < 1e-9 * scale           # measured <= 2e-15 / 3e-4
        assert abs(sl[0, 0] - sv[0, 0]) < 1e-9 * scale
        assert abs(sm[0, 1] - sv[0, 1]) > 1e-3 * abs(sv[0, 1])  # the monomer sum is not the virial
        # the excess over the monomer sum, from the per-dimer monomer forces: 2 d f u (x) u~
        bond = measure.bond_tension_stress(p)                    # -(2/L^2) sum d f u (x) u
        c = p.contacts()
        f0 = np.zeros((p.n, 2))
        np.add.at(f0, c.i[c.k_i == 0], c.force[c.k_i == 0])
        np.add.at(f0, c.j[c.k_j == 0], -c.force[c.k_j == 0])
        u = np.column_stack([np.cos(p.angles), np.sin(p.angles)])
        um = np.column_stack([np.cos(p.angles), -np.sin(p.angles)])
        d = 0.5 * (p.major_axes - p.sizes)
        t = 2 * np.einsum("i,ia,ib->ab", d * np.sum(f0 * u, axis=1), u, um) / p.box ** 2
        assert np.allclose(sl - sm, 0.5 * (t + t.T), rtol=1e-8, atol=1e-9 * scale)
        assert np.allclose(sl[0, 0] - sm[0, 0], -bond[0, 0], rtol=1e-8, atol=1e-9 * scale)
    q = pyjam.random_packing("dimer", 1.5, 24, 0.9, 3)                 # overlapping, far from balance
    sl, sm = measure.mirrored_love_stress(q), measure.monomer_virial_stress(q)
    assert abs(sl[0, 1] - sm[0, 1]) > 1e-2 * abs(sm[0, 1])
    with pytest.raises(ValueError, match="dimers"):
        measure.mirrored_love_stress(pyjam.random_packing("ellipse", 1.5, 12, 0.8, 0))


def test_mirrored_love_sum_by_hand_on_one_contact():
    """Two dimers, one monomer contact: the branch vector is o~_i - o~_j - m (a hand computation)."""
    d, th = 0.25, np.array([0.3, 1.4])
    u = np.column_stack([np.cos(th), np.sin(th)])
    ri = np.array([5.0, 5.0])
    rj = ri + d * u[0] + 0.9 * np.array([math.cos(1.2), math.sin(1.2)]) + d * u[1]    # monomer 1 of j touches 0 of i
    p = pyjam.Packing("dimer", 1.5, np.array([ri, rj]), th, np.ones(2), 20.0)
    c = p.contacts()
    assert len(c) == 1 and (c.k_i[0], c.k_j[0]) == (0, 1) and c.overlap[0] == pytest.approx(0.1, rel=1e-12)
    s_i, s_j = (1 if c.k_i[0] == 0 else -1), (1 if c.k_j[0] == 0 else -1)
    o = lambda s, t: s * d * np.array([math.cos(t), math.sin(t)])          # noqa: E731
    om = lambda s, t: s * d * np.array([math.cos(t), -math.sin(t)])        # noqa: E731
    m = c.rij[0] + o(s_i, th[c.i[0]]) - o(s_j, th[c.j[0]])
    branch = om(s_i, th[c.i[0]]) - om(s_j, th[c.j[0]]) - m
    f = c.force[0]
    expected = 0.5 * (np.outer(f, branch) + np.outer(branch, f)) / 400.0
    np.testing.assert_allclose(measure.mirrored_love_stress(p), expected, rtol=1e-13, atol=0)
