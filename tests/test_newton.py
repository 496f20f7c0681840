"""``pyjam.minimize(method="newton")`` and the predictor-corrector compression ladder.

What is checked, on small packings (N <= 60):

* the force rule holds on the returned state, recomputed from the packing itself
  (``Packing.max_generalized_force``), for disks, dimers, ellipses at alpha = 1.5,
  1.002 and 1 + 1e-9, and the state is a minimum (no negative Hessian eigenvalue);
* Newton and FIRE reach the same state from a start inside one basin (a relaxed
  packing displaced by 1e-4), to 1e-10 in positions once the global translation
  is removed;
* a force-balanced saddle (a compressed square lattice of equal disks: every force
  vanishes by symmetry, the sliding of rows has curvature ``-f/r``) is left along
  its negative direction and reported; FIRE stays on it;
* a state far from any minimum (uniform random disks at phi = 0.9, contacts
  opening and closing at every step) makes Newton stall: FIRE takes over and
  the result says so;
* a rattler pressed into one neighbour is pushed out of contact;
* the ladder's rung equals a fine quasistatic path (5 % steps, FIRE to 1e-14),
  and the ladder locates the end of the branch of the issue's example (60 disks,
  seed 1, whose 5 % path unjams at dphi = 5.6e-4);
* determinism and the validation of every knob.
"""
import warnings

import numpy as np
import pytest

import pyjam
from pyjam.testing import find_seed, jammed_packing


def relaxed_start(shape, alpha, n=36, phi=0.9, seed=2, method="fire"):
    """A random packing relaxed to 1e-13: a jammed minimum well above onset.

    (FIRE does not reach 1e-13 at alpha = 1 + 1e-9 in 1e5 steps: the rotations are
    nearly free; Newton does, so the force-rule test relaxes its start by Newton.)"""
    p = pyjam.random_packing(shape, alpha, n, phi, seed)
    q, r = pyjam.minimize(p, method, ftol=1e-13)
    assert r.converged
    return q


def displaced(p, size=1e-4, seed=0):
    rng = np.random.default_rng(seed)
    q = p.copy()
    q.positions = q.positions + size * rng.standard_normal(q.positions.shape)
    if q.rotational:
        q.angles = q.angles + size * rng.standard_normal(q.n)
    return q


def lowest_eigenvalue_without_zero_modes(p):
    """Lowest eigenvalue of the exact Hessian of the non-rattlers, translations removed."""
    h = pyjam.hessian(p, on_failure="raise")
    w = np.linalg.eigvalsh(h.matrix.toarray())
    return w[2] if w.size > 2 else np.inf, w


CASES = [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5), ("ellipse", 1.002), ("ellipse", 1.0 + 1e-9)]


@pytest.mark.parametrize("shape, alpha", CASES)
def test_force_rule_met_on_the_returned_state_and_it_is_a_minimum(shape, alpha):
    start = displaced(relaxed_start(shape, alpha, method="newton"), 1e-3)
    q, r = pyjam.minimize(start, "newton", ftol=1e-14)
    assert r.converged and r.stop == "force", r.message
    assert r.method == "newton" and r.newton_iterations >= 1 and r.stable is True
    # recomputed on the packing, not taken from the minimizer
    assert q.max_generalized_force() < 1e-14
    assert r.max_generalized_force == pytest.approx(q.max_generalized_force(), rel=1e-6)
    assert "Newton iterations" in r.message
    lam, w = lowest_eigenvalue_without_zero_modes(q)
    assert w[0] > -1e-10 * w[-1]


@pytest.mark.parametrize("shape, alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)])
def test_newton_and_fire_reach_the_same_minimum_from_inside_one_basin(shape, alpha):
    base = relaxed_start(shape, alpha)
    start = displaced(base, 1e-4, seed=5)
    qn, rn = pyjam.minimize(start, "newton", ftol=1e-14)
    qf, rf = pyjam.minimize(start, "fire", ftol=3e-14)
    assert rn.converged and rf.converged
    assert rn.fallback is None
    assert rn.newton_iterations < 20 and rf.iterations > 10 * rn.newton_iterations
    dx = qn.positions - qf.positions
    dx -= dx.mean(axis=0)                              # the global translation is free
    assert np.max(np.abs(dx)) < 1e-10
    if qn.rotational:
        dth = (qn.angles - qf.angles + 0.5 * np.pi) % np.pi - 0.5 * np.pi
        assert np.max(np.abs(dth)) < 1e-9
    assert qn.energy() == pytest.approx(qf.energy(), rel=1e-12)


DEGENERATE = [("ellipse", 1.0 + 1e-9), ("ellipse", 1.002), ("dimer", 2.0), ("dimer", 1.002)]


def _same_minimum(qn, qf, angles=True):
    dx = qn.positions - qf.positions
    dx -= dx.mean(axis=0)                              # the global translation is free
    assert np.max(np.abs(dx)) < 1e-8
    if angles and qn.rotational:
        dth = (qn.angles - qf.angles + 0.5 * np.pi) % np.pi - 0.5 * np.pi
        assert np.max(np.abs(dth)) < 1e-8
    assert qn.energy() == pytest.approx(qf.energy(), rel=1e-12)


@pytest.mark.parametrize("shape, alpha", DEGENERATE)
def test_newton_and_fire_reach_the_same_minimum_on_stiff_and_degenerate_shapes(shape, alpha):
    """Near-circular ellipses (the angle is almost free), dimers at alpha 2 (touching monomers) and 1.002."""
    base = relaxed_start(shape, alpha, method="newton")
    start = displaced(base, 1e-5, seed=5)
    qn, rn = pyjam.minimize(start, "newton", ftol=1e-14)
    qf, rf = pyjam.minimize(start, "fire", ftol=1e-13, max_steps=400000)
    assert rn.converged and rn.stable is True
    assert rf.converged, rf.message
    # at alpha = 1 + 1e-9 the angles move the energy by ~1e-18: they are not determined
    _same_minimum(qn, qf, angles=alpha > 1.001)


def test_newton_and_fire_reach_the_same_minimum_with_rattlers_and_near_unjamming():
    """A packing at the jamming onset (V/N ~ 1e-12) with rattlers, displaced by 1e-7."""
    _, p = find_seed(lambda s: jammed_packing("disk", 1.0, 48, s),
                     lambda p: p.contact_statistics()["rattlers"].any())
    start = displaced(p, 1e-7, seed=3)
    qn, rn = pyjam.minimize(start, "newton", ftol=1e-14)
    qf, rf = pyjam.minimize(start, "fire", ftol=1e-14, max_steps=400000)
    assert rn.converged and rf.converged
    keep = ~p.contact_statistics()["rattlers"]         # a free rattler sits anywhere in its cage
    _same_minimum(qn.subset(np.flatnonzero(keep)), qf.subset(np.flatnonzero(keep)))
    assert qn.energy() == pytest.approx(qf.energy(), rel=1e-12)


def _step(mats, q, g, mu):
    hb = mats.assemble(q)
    assert mats.factor(hb["hx"], mu) == 0
    return mats.ldl.solve(g.ravel()), hb


def _dense_scaled_hessian(model, q, rl):
    raw = q.copy()
    if q.shape[1] == 3:
        raw[:, 2] = q[:, 2] / rl
    rows, cols, vals, *_ = model.hessian_coo(raw)
    H = np.zeros((q.size, q.size))
    np.add.at(H, (rows, cols), vals)
    s = np.ones(q.shape)
    if q.shape[1] == 3:
        s[:, 2] = 1.0 / rl
    s = s.ravel()
    return H * s[:, None] * s[None, :]


def test_cached_factorization_gives_the_same_step_as_a_fresh_one():
    from pyjam.newton import _Matrices
    base = relaxed_start("ellipse", 1.5)
    rl = np.full(base.n, 0.7)
    q1 = np.ascontiguousarray(displaced(base, 1e-5, seed=1).coordinates())
    q2 = np.ascontiguousarray(displaced(base, 1e-5, seed=2).coordinates())
    q1[:, 2] *= rl
    q2[:, 2] *= rl
    model = base.model()
    assert _contacts(model, q1, rl) == _contacts(model, q2, rl)
    g1 = model.energy_gradient(q1, rl)[1]
    g2 = model.energy_gradient(q2, rl)[1]
    cached = _Matrices(model, rl, 3)
    _step(cached, q1, g1, 1e-6)
    d_cached, _ = _step(cached, q2, g2, 1e-6)
    assert cached.patterns == 1 and cached.assemblies == 3      # the first call found every contact missing
    fresh = _Matrices(base.model(), rl, 3)
    d_fresh, _ = _step(fresh, q2, g2, 1e-6)
    np.testing.assert_array_equal(d_cached, d_fresh)
    H = _dense_scaled_hessian(model, q2, rl)
    np.testing.assert_allclose(d_cached, np.linalg.solve(H + 1e-6 * np.eye(H.shape[0]), g2.ravel()),
                               rtol=1e-7, atol=1e-9 * np.max(np.abs(d_cached)))


def _contacts(model, q, rl):
    c = model.contacts(q, rl)
    return {(int(a), int(b)) for a, b in zip(np.minimum(c["i"], c["j"]), np.maximum(c["i"], c["j"]))}


def test_pattern_cache_is_rebuilt_when_a_contact_closes_and_kept_when_one_opens():
    """A contact that closes is not in the cached pattern: the pattern is rebuilt (else its block would be
    missing from the matrix); one that opens keeps its (now zero) block. Both give the exact Hessian and
    the step of a fresh factorization."""
    from pyjam.newton import _Matrices
    p = relaxed_start("disk", 1.0)
    model = p.model()
    rl = np.ones(p.n)
    q0 = np.ascontiguousarray(p.coordinates())
    before = _contacts(model, q0, rl)
    d = pyjam.space.minimum_image(p.positions[:, None, :] - p.positions[None, :, :], p.box, p.strain)
    r = np.hypot(d[..., 0], d[..., 1])
    sig = 0.5 * (p.sizes[:, None] + p.sizes[None, :])
    gap = r / sig - 1.0
    # close: the nearest non-contacting pair, moved into a 1e-3 overlap
    cand = [(gap[a, b], a, b) for a in range(p.n) for b in range(a + 1, p.n) if (a, b) not in before]
    _, a, b = min(cand)
    q_close = q0.copy()
    u = d[a, b] / r[a, b]
    q_close[a] -= (r[a, b] - sig[a, b] * (1 - 1e-3)) * u
    assert (a, b) in _contacts(model, q_close, rl) - before
    # open: a contact pulled apart by twice its overlap, with no new contact made
    for (a2, b2) in sorted(before):
        q_open = q0.copy()
        u = d[a2, b2] / r[a2, b2]
        q_open[a2] += 2.0 * (sig[a2, b2] - r[a2, b2]) * u + 1e-9 * u
        after = _contacts(model, q_open, rl)
        if (a2, b2) not in after and after <= before:
            break
    else:
        raise AssertionError("no contact could be opened alone")
    for q, rebuilt in ((q_close, True), (q_open, False)):
        mats = _Matrices(model, rl, 0)
        g0 = model.energy_gradient(q0, rl)[1]
        _step(mats, q0, g0, 1e-4)
        patterns = mats.patterns
        g = model.energy_gradient(q, rl)[1]
        d_cached, hb = _step(mats, q, g, 1e-4)
        assert mats.patterns == patterns + (1 if rebuilt else 0)
        H = _dense_scaled_hessian(model, q, rl)
        np.testing.assert_allclose(mats.pattern.to_sparse(hb["hx"]).toarray(), H, rtol=0,
                                   atol=1e-14 * np.max(np.abs(H)))
        fresh = _Matrices(p.model(), rl, 0)
        d_fresh, _ = _step(fresh, q, g, 1e-4)
        np.testing.assert_allclose(d_cached, d_fresh, rtol=1e-9, atol=1e-12 * np.max(np.abs(d_fresh)))


def square_lattice(k=6, spacing=0.99):
    """k x k equal disks (diameter 1) on a square lattice compressed by 1 %: a force-balanced saddle."""
    xy = np.array([[spacing * (i + 0.5), spacing * (j + 0.5)] for i in range(k) for j in range(k)])
    return pyjam.Packing("disk", 1.0, xy, np.zeros(k * k), np.ones(k * k), spacing * k)


def test_a_force_balanced_saddle_is_left_and_reported():
    p = square_lattice()
    assert p.max_generalized_force() < 1e-13 and p.energy_per_particle() > 1e-5
    h = p.model().hessian_coo(p.coordinates())
    import scipy.sparse as sp
    H = sp.coo_array((h[2], (h[0], h[1])), shape=(2 * p.n, 2 * p.n)).toarray()
    assert np.linalg.eigvalsh(H)[0] < -1e-3             # sliding rows lower the energy
    q, r = pyjam.minimize(p, "newton", ftol=1e-12)
    assert r.converged and r.negative_curvature_steps >= 1 and r.stable is True
    assert "negative-curvature" in r.message
    assert q.energy() < 1e-3 * p.energy()
    assert q.max_generalized_force() < 1e-12
    # FIRE, which sees only forces, stays on the saddle
    qf, rf = pyjam.minimize(p, "fire", ftol=1e-12)
    assert rf.iterations == 0 and qf.energy() == p.energy()


def test_a_state_far_from_any_minimum_falls_back_to_fire_and_says_so():
    p = pyjam.random_packing("disk", 1.0, 48, 0.9, 3)
    q, r = pyjam.minimize(p, "newton", ftol=1e-12)
    assert r.converged and r.stop == "force"
    assert r.fallback == "fire"
    assert "FIRE fallback" in r.message and "Newton stalled" in r.message
    assert r.iterations > r.newton_iterations                 # the FIRE steps count
    assert q.max_generalized_force() < 1e-12


def test_fire_bursts_respect_the_step_cap():
    p = pyjam.random_packing("disk", 1.0, 48, 0.9, 3)
    q, r = pyjam.minimize(p, "newton", ftol=1e-12, max_steps=40,
                          newton_params={"stall_window": 2, "fire_burst": 5})
    assert r.iterations <= 40
    assert not r.converged and r.stop == "max_steps" and "force" in r.message


def test_a_rattler_pressed_into_a_neighbour_is_pushed_out():
    def free_rattlers(p):
        c = p.contacts()
        counts = np.bincount(np.concatenate([c.i, c.j]), minlength=p.n)
        return np.flatnonzero(p.contact_statistics().rattlers & (counts == 0))

    _, p = find_seed(lambda s: jammed_packing("disk", 1.0, 48, s), lambda p: free_rattlers(p).size > 0)
    p = p.copy()
    k = int(free_rattlers(p)[0])
    # move it toward its nearest neighbour until they overlap by 1e-3
    d = pyjam.space.minimum_image(p.positions - p.positions[k], p.box, p.strain)
    r = np.hypot(d[:, 0], d[:, 1])
    r[k] = np.inf
    j = int(np.argmin(r))
    sigma = 0.5 * (p.sizes[k] + p.sizes[j])
    u = d[j] / r[j]
    p.positions[k] = p.positions[k] + (r[j] - sigma * (1 - 1e-3)) * u
    c = p.contacts()
    assert np.any((c.i == k) | (c.j == k))
    q, res = pyjam.minimize(p, "newton", ftol=1e-14)
    assert res.converged
    c = q.contacts()
    mine = (c.i == k) | (c.j == k)
    assert not np.any(mine) or np.all(c.overlap[mine] < 1e-13)
    assert q.max_generalized_force() < 1e-14


def test_unjammed_state_reaches_zero_energy():
    p = pyjam.random_packing("ellipse", 1.5, 36, 0.6, 4)
    q, r = pyjam.minimize(p, "newton", etol=1e-16)
    assert r.converged and r.stop == "energy_below" and q.energy_per_particle() < 1e-16


def test_reproducible_bit_for_bit():
    start = displaced(relaxed_start("ellipse", 1.5), 1e-3)
    q1, r1 = pyjam.minimize(start, "newton", ftol=1e-14)
    q2, r2 = pyjam.minimize(start, "newton", ftol=1e-14)
    np.testing.assert_array_equal(q1.positions, q2.positions)
    np.testing.assert_array_equal(q1.angles, q2.angles)
    assert (r1.iterations, r1.evaluations, r1.newton_iterations) == (r2.iterations, r2.evaluations,
                                                                      r2.newton_iterations)


@pytest.mark.parametrize("params, name", [
    ({"matrix": "dense"}, "matrix"), ({"theta_start": 0.0}, "theta_start"), ({"max_step": -1.0}, "max_step"),
    ({"mu_floor": 1.0}, "mu_floor"), ({"stall_window": 1}, "stall_window"), ({"fire_burst": 0}, "fire_burst"),
    ({"max_escapes": -1}, "max_escapes"), ({"check_stability": 1}, "check_stability"),
    ({"indefinite": "ignore"}, "indefinite"), ({"rattlers": "pin"}, "rattlers"), ({"bogus": 1}, "bogus"),
    ({"backtrack": -1}, "backtrack"), ({"curvature": "yes"}, "curvature"), ({"stall_decrease": 1.0}, "stall_decrease"),
    ({"stall_decrease": 0.0}, "stall_decrease"),
])
def test_newton_params_are_validated_by_name(params, name):
    with pytest.raises(ValueError, match=name):
        pyjam.minimize(relaxed_start("disk", 1.0), "newton", newton_params=params)


def test_energy_rule_refused_with_newton():
    with pytest.raises(ValueError, match="rule"):
        pyjam.minimize(relaxed_start("disk", 1.0), "newton", rule="energy")


def test_gauss_newton_matrix_is_exact_for_disks():
    """J^T J = H - sum h d2h: for disks the stress term is -(h/(sigma r))(I - e e^T) per contact."""
    import scipy.sparse as sp
    from pyjam.linalg import BlockPattern
    p = relaxed_start("disk", 1.0)
    m = p.model()
    q = np.ascontiguousarray(p.coordinates())
    c = p.contacts()
    pattern = BlockPattern(p.n, 2, c.i, c.j)
    hb = m.hessian_blocks(q, np.ones(p.n), pattern)
    assert hb["missing"] == 0
    G = pattern.to_sparse(hb["gx"]).toarray()
    rows, cols, vals, *_ = m.hessian_coo(q)
    H = sp.coo_array((vals, (rows, cols)), shape=G.shape).toarray()
    c = p.contacts()
    sig = 0.5 * (p.sizes[c.i] + p.sizes[c.j])
    r = np.hypot(c.rij[:, 0], c.rij[:, 1])
    e = c.rij / r[:, None]
    S = np.zeros_like(H)
    for k in range(len(c)):
        blk = -(c.overlap[k] / (sig[k] * r[k])) * (np.eye(2) - np.outer(e[k], e[k]))
        a, b = 2 * c.i[k], 2 * c.j[k]
        S[a:a + 2, a:a + 2] += blk
        S[b:b + 2, b:b + 2] += blk
        S[a:a + 2, b:b + 2] -= blk
        S[b:b + 2, a:a + 2] -= blk
    np.testing.assert_allclose(G + S, H, atol=1e-12 * np.max(np.abs(H)))


# --------------------------------------------------------------------------
# the ladder along the quasistatic branch
# --------------------------------------------------------------------------

def fine_path(p, dphi, ratio=1.05, ftol=1e-14, method="fire"):
    """Quasistatic compression by 5 % steps of the excess, relaxed to 1e-14 after each (no predictor)."""
    phi0 = p.jam_result.phi_J
    x = p.copy()
    cur = 1e-7
    x.rescale_to(phi0 + cur)
    x, _ = pyjam.minimize(x, method, ftol=ftol, copy=False)
    while cur < dphi * (1 - 1e-12):
        cur = min(dphi, cur * ratio)
        x.rescale_to(phi0 + cur)
        x, r = pyjam.minimize(x, method, ftol=ftol, copy=False)
        assert r.converged
    return x


@pytest.mark.parametrize("shape, alpha, method", [("disk", 1.0, "fire"), ("ellipse", 1.5, "newton")])
def test_ladder_rung_equals_a_fine_quasistatic_path(shape, alpha, method):
    """(The ellipses' 5 % path is relaxed by plain Newton without predictor: FIRE to 1e-14 near onset
    takes ~45 s there.)"""
    p = jammed_packing(shape, alpha, 48, 2)
    dphi = 1e-3
    rungs = dict(pyjam.compression_ladder(p, [1e-5, dphi], method="newton"))
    q = rungs[dphi]
    rec = q.compression_result
    assert rec.converged and rec.jammed and rec.quasistatic and rec.branch_end is None
    assert rec.substeps >= 1
    ref = fine_path(p, dphi, method=method)
    dx = q.positions - ref.positions
    dx -= dx.mean(axis=0)
    assert np.max(np.abs(dx)) < 1e-8
    assert q.energy() == pytest.approx(ref.energy(), rel=1e-9)


def test_ladder_locates_the_end_of_the_branch():
    """The issue's example: 60 disks, seed 1; its 5 % path loses the contact network at dphi = 5.6e-4."""
    p = pyjam.jam("disk", 1.0, 60, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pyjam.ConvergenceWarning)
        out = list(pyjam.compression_ladder(p, [2e-4, 4e-4, 6e-4], method="newton"))
    recs = [q.compression_result for _, q in out]
    assert recs[0].quasistatic and recs[1].quasistatic
    end = recs[2].branch_end
    assert end is not None and not recs[2].quasistatic
    assert end["reason"] in ("jump", "unstable", "unjammed")
    assert 4e-4 < end["dphi_lo"] < end["dphi_hi"] <= 6e-4
    assert end["dphi_hi"] - end["dphi_lo"] <= 0.05 * end["dphi_hi"] + 1e-15
    assert recs[2].contact_events                         # which contacts opened / closed, and where
    ev = recs[2].contact_events[0]
    assert ev["kind"] in ("opened", "closed") and ev["dphi_lo"] < ev["dphi_hi"]
    # the record survives a file round trip
    back = pyjam.CompressionResult.from_dict(recs[2].to_dict())
    assert back == recs[2]


def test_ladder_refuses_a_bad_resolution():
    p = jammed_packing("disk", 1.0, 48, 1)
    for bad in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="resolution"):
            pyjam.compression_ladder(p, [1e-3], method="newton", resolution=bad)


# -- scipy's CG / L-BFGS-B with the trapezoid objective ------------------------------------------------------------

@pytest.mark.parametrize("method", ["cg", "lbfgs"])
def test_trapezoid_objective_reaches_forces_the_energy_objective_cannot(method):
    """Near jamming V's round-off stops scipy's line searches at forces ~1e-11; the energy integrated from the
    gradient (re-zeroed at each restart) goes on to 1e-13 and below."""
    j = jammed_packing("disk", 1.0, 48, 1)
    p = j.copy()
    p.rescale_to(j.jam_result.phi_J + 1e-6)
    p, r0 = pyjam.minimize(p, "fire", ftol=1e-6)
    q_e, r_e = pyjam.minimize(p, method, ftol=1e-13, objective="energy")
    q_t, r_t = pyjam.minimize(p, method, ftol=1e-13)
    assert r_t.converged and r_t.stop == "force"
    assert q_t.max_generalized_force() < 1e-13
    assert not r_e.converged and r_e.stop == "line_search"
    assert q_e.max_generalized_force() > 1e-13
    # the same minimum (one basin): positions agree once the global translation is removed
    dx = q_t.positions - q_e.positions
    dx -= dx.mean(axis=0)
    assert np.abs(dx).max() < 1e-5


def test_trapezoid_objective_keeps_the_energy_rule_on_v():
    p = relaxed_start("ellipse", 1.5, n=24, phi=0.88)
    p = displaced(p, 1e-3)
    for objective in ("trapezoid", "energy"):
        q, r = pyjam.minimize(p, "lbfgs", rule="energy", objective=objective)
        assert r.converged and r.stop == "energy_change"


def test_objective_is_validated():
    p = pyjam.random_packing("disk", 1.0, 12, 0.5, 1)
    with pytest.raises(ValueError, match="objective"):
        pyjam.minimize(p, "cg", objective="surrogate")


# -- where Newton is the default --------------------------------------------------------------------------------------

def test_quasistatic_method_by_shape():
    from pyjam.policy import QUASISTATIC_METHODS, quasistatic_method
    assert quasistatic_method("ellipse") == "newton"
    assert quasistatic_method("dimer") == "fire" and quasistatic_method("disk") == "fire"
    assert set(QUASISTATIC_METHODS) == {"ellipse", "dimer", "disk"}
    with pytest.raises(ValueError, match="shape"):
        quasistatic_method("square")


@pytest.mark.parametrize("shape, expected", [("ellipse", "newton"), ("dimer", "fire")])
def test_shear_run_relaxes_by_the_shape_default_and_records_it(shape, expected):
    p = relaxed_start(shape, 1.5, n=24, phi=0.9)
    run = pyjam.shear_run(p, 1e-3, 3e-3, modulus=False)
    assert run.params["method"] == expected
    assert bool(np.all(run.converged))
    # the explicit method gives the same stresses (one basin per small step)
    other = pyjam.shear_run(p, 1e-3, 3e-3, modulus=False, method="fire" if expected == "newton" else "newton")
    np.testing.assert_allclose(run.sigma_xy, other.sigma_xy, rtol=1e-6, atol=1e-12)


def test_quasistatic_shear_default_method_follows_the_shape():
    p = relaxed_start("ellipse", 1.5, n=24, phi=0.9)
    recs = list(pyjam.quasistatic_shear(p, 1e-3, 2e-3))
    ref = list(pyjam.quasistatic_shear(p, 1e-3, 2e-3, method="newton"))
    assert [r.sigma_xy for r in recs] == [r.sigma_xy for r in ref]


def test_strain_route_relaxes_by_newton_and_agrees_with_the_hessian():
    p = relaxed_start("ellipse", 1.5, n=24, phi=0.9, method="newton")
    g_h = pyjam.shear_modulus(p)
    g_n = pyjam.shear_modulus(p, "strain")
    g_f = pyjam.shear_modulus(p, "strain", relax_method="fire")
    assert abs(g_n / g_h - 1) < 1e-4
    assert abs(g_n / g_f - 1) < 1e-4
