"""Quasistatic shear and the affine shear step (Schreck, Xu and O'Hern, Eqs. 2-3)."""
import math
import warnings

import numpy as np
import pytest

import pyjam
from pyjam.shear import shear_step
from pyjam.testing import contact_set, jammed_packing


def test_rotation_rule_is_the_affine_map_of_the_axis():
    """cot(theta') = cot(theta) + dgamma, on the branch continuous with theta; no NaN at 0, pi/2."""
    th = np.array([0.0, np.pi / 2, 0.3, 1.2, 2.5, -0.7, np.pi])
    p = pyjam.Packing("ellipse", 1.5, np.column_stack([np.arange(7) * 3.0 + 1, np.full(7, 2.0)]), th,
                      np.ones(7), 40.0)
    dg = 0.05
    pyjam.affine_shear(p, dg)
    assert np.all(np.isfinite(p.angles))
    assert p.angles[0] == 0.0 and p.angles[6] == pytest.approx(np.pi)
    assert p.angles[1] == pytest.approx(math.atan2(1.0, dg), rel=1e-15)
    generic = [2, 3, 4, 5]
    assert np.allclose(1 / np.tan(p.angles[generic]), 1 / np.tan(th[generic]) + dg, rtol=1e-13)
    assert np.all(np.abs(p.angles - th) < 0.05)                 # same branch
    assert p.strain == dg
    assert np.allclose(p.positions[:, 0], np.arange(7) * 3.0 + 1 + dg * 2.0)


def test_strain_is_kept_unwrapped_and_geometry_periodic():
    p = pyjam.random_packing("disk", 1.0, 30, 0.85, 2)
    e0 = p.energy()
    for _ in range(3):
        pyjam.affine_shear(p, 0.5)
    assert p.strain == 1.5
    # x -> x + 1.5 y with images shifted by 1.5 L: same energy as shifting by 0.5 (period 1)
    q = pyjam.random_packing("disk", 1.0, 30, 0.85, 2)
    pyjam.affine_shear(q, 0.5)
    pyjam.affine_shear(q, 1.0)
    assert q.energy() == pytest.approx(p.energy(), rel=1e-12)
    assert e0 > 0


@pytest.fixture(scope="module")
def compressed_ellipses():
    return pyjam.compress(jammed_packing("ellipse", 1.5, 48, 1), 1e-2)


@pytest.fixture(scope="module")
def sheared_dimers():
    """(records, packings) of dimers sheared to gamma = 0.03 in steps of 3e-3 (contacts change on the way)."""
    q = pyjam.compress(jammed_packing("dimer", 1.5, 48, 1), 1e-2)
    out = list(pyjam.quasistatic_shear(q, 3e-3, 0.03, keep_packings=True))
    return [r for r, _ in out], [p for _, p in out]


def test_initial_slope_of_stress_strain_is_the_shear_modulus(compressed_ellipses):
    q = compressed_ellipses
    g = pyjam.shear_modulus(q)
    # one-sided fit over [0, 4 dgamma]: its error is the curvature term, linear in dgamma
    # (measured 2.2e-3 at dgamma = 1e-5, 2.2e-4 at 1e-6)
    recs = list(pyjam.quasistatic_shear(q, 1e-6, 4e-6, ftol=1e-14))
    assert len(recs) == 5 and recs[0].gamma == 0.0
    gam = np.array([r.gamma for r in recs])
    sig = np.array([r.sigma_xy for r in recs])
    slope = np.polyfit(gam, sig, 1)[0]
    assert slope == pytest.approx(g, rel=1e-3)
    assert all(r.converged for r in recs)


def test_shear_records_are_physical(compressed_ellipses):
    recs = list(pyjam.quasistatic_shear(compressed_ellipses, 2e-3, 0.02))
    assert recs[0].f_r == 0.0
    assert all(r.pressure > 0 for r in recs)
    assert np.allclose([r.gamma for r in recs], np.arange(len(recs)) * 2e-3, atol=1e-15)
    # the stress grows from its residual value as the packing is sheared
    assert recs[-1].sigma_xy > recs[0].sigma_xy
    z0 = compressed_ellipses.contact_number()[0]
    assert recs[0].z == z0


@pytest.mark.parametrize("which", ["ellipses", "dimers"])
def test_f_r_is_the_fraction_of_new_contacts(which, compressed_ellipses, sheared_dimers):
    """f_r against a brute-force count: contacts by particle (and monomer) pair from an all-pairs
    NumPy search at each recorded state, compared with the unsheared state's."""
    if which == "dimers":
        recs, states = sheared_dimers
    else:
        out = list(pyjam.quasistatic_shear(compressed_ellipses, 4e-3, 0.02, keep_packings=True))
        recs, states = [r for r, _ in out], [p for _, p in out]
    start = contact_set(states[0])
    assert len(start) == len(states[0].contacts())
    pairs0 = {(i, j) for i, j, _, _ in start}
    seen_new = False
    for rec, p in zip(recs, states):
        now = contact_set(p)
        pairs = {(i, j) for i, j, _, _ in now}
        assert rec.f_r == pytest.approx(len(pairs - pairs0) / len(pairs), rel=1e-15, abs=0)
        assert rec.f_r_monomer == pytest.approx(len(now - start) / len(now), rel=1e-15, abs=0)
        if which == "ellipses":
            assert rec.f_r_monomer == rec.f_r
        seen_new |= len(now - start) > 0
    assert seen_new                          # contacts did change along the run


def test_love_and_virial_stress_agree_on_sheared_states(compressed_ellipses, sheared_dimers):
    """Both particles of a contact use one effective contact point, so the forms agree at any strain."""
    runs = {
        "ellipses": [p for _, p in pyjam.quasistatic_shear(compressed_ellipses, 5e-3, 0.02, keep_packings=True)],
        "dimers": sheared_dimers[1],
    }
    for states in runs.values():
        assert states[-1].strain > 0.019
        for p in states:
            virial, love = p.stress("virial"), p.stress("love")
            np.testing.assert_allclose(love, virial, rtol=1e-10, atol=1e-14 * np.abs(virial).max())
    # and the records of a run with love=True carry both, equal step by step; without it, no Love stress
    v = list(pyjam.quasistatic_shear(compressed_ellipses, 5e-3, 0.02))
    lv = list(pyjam.quasistatic_shear(compressed_ellipses, 5e-3, 0.02, love=True))
    for a, b in zip(v, lv):
        assert a.sigma_xy_love is None and b.sigma_xy == a.sigma_xy
        assert b.sigma_xy_love == pytest.approx(a.sigma_xy, rel=1e-10, abs=1e-16)


def test_the_stress_keyword_is_deprecated_for_love(compressed_ellipses):
    """stress="love" made sigma_xy the Love form; now every record has the virial sigma_xy and asks
    for the Love form as sigma_xy_love (love=True), which stress="love" still sets, with a warning."""
    with pytest.warns(DeprecationWarning, match="sigma_xy_love"):
        lv = list(pyjam.quasistatic_shear(compressed_ellipses, 5e-3, 0.01, stress="love"))
    assert all(r.sigma_xy_love is not None for r in lv)
    with pytest.warns(DeprecationWarning):
        assert all(r.sigma_xy_love is None for r in pyjam.quasistatic_shear(compressed_ellipses, 5e-3, 0.01,
                                                                            stress="virial"))


@pytest.mark.parametrize("kwargs, name", [
    ({"dgamma": 0.0}, "dgamma"), ({"dgamma": "a"}, "dgamma"), ({"dgamma": float("nan")}, "dgamma"),
    ({"gamma_max": -1.0}, "gamma_max"), ({"gamma_max": "a"}, "gamma_max"), ({"gamma_max": float("inf")}, "gamma_max"),
    ({"stress": "x"}, "stress"), ({"ftol": "abc"}, "ftol"), ({"ftol": 0.0}, "ftol"), ({"method": "sgd"}, "method"),
    ({"max_steps": 0}, "max_steps"), ({"progress": 1}, "progress"), ({"keep_packings": "yes"}, "keep_packings"),
    ({"on_failure": "ignore"}, "on_failure"),
])
def test_bad_arguments_are_refused_by_name(compressed_ellipses, kwargs, name):
    """gamma_max='a' used to give a numpy ufunc error; errors now come at the call, not the first step."""
    args = {"dgamma": 1e-3, "gamma_max": 1e-3, **kwargs}
    with pytest.raises(ValueError, match=name):
        pyjam.quasistatic_shear(compressed_ellipses, **args)


def test_unconverged_relaxation_follows_the_failure_policy(compressed_ellipses):
    # FIRE with a cap of 1 step (and 10 on the retry) cannot relax a step: Newton could, in 10 iterations
    with pytest.warns(pyjam.ConvergenceWarning, match="did not converge"):
        recs = list(pyjam.quasistatic_shear(compressed_ellipses, 1e-3, 2e-3, method="fire", max_steps=1))
    assert recs[0].converged and not recs[1].converged and len(recs) == 3   # the run goes on
    assert "retry with a step cap of 10" in recs[1].message
    with pytest.raises(pyjam.ConvergenceError, match="gamma = 0.001"):
        list(pyjam.quasistatic_shear(compressed_ellipses, 1e-3, 2e-3, method="fire", max_steps=1,
                                     on_failure="raise"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert all(r.converged for r in pyjam.quasistatic_shear(compressed_ellipses, 1e-3, 2e-3))


def test_shear_step_is_one_step_of_the_generator(compressed_ellipses):
    """shear_step = the affine map and one relaxation; the generator is made of it (bit for bit)."""
    p = compressed_ellipses
    q, res = pyjam.shear.shear_step(p, 2e-3)
    assert res.converged and res.stop == "force" and q.strain == p.strain + 2e-3
    assert p.strain == compressed_ellipses.strain                      # copy=True leaves the start alone
    (rec0, _), (rec1, q1) = list(pyjam.quasistatic_shear(p, 2e-3, 2e-3, keep_packings=True))
    assert np.array_equal(q1.positions, q.positions) and np.array_equal(q1.angles, q.angles)
    assert (rec0.stop, rec0.message) == ("", "") and rec1.stop == "force" and rec1.message == res.message
    assert rec1.evaluations == res.evaluations
    with pytest.raises(ValueError, match="dgamma"):
        pyjam.shear.shear_step(p, 0.0)


def test_the_start_record_can_be_left_out(compressed_ellipses):
    """include_start=False yields the sheared states only, the same ones."""
    a = list(pyjam.quasistatic_shear(compressed_ellipses, 3e-3, 9e-3))
    b = list(pyjam.quasistatic_shear(compressed_ellipses, 3e-3, 9e-3, include_start=False))
    assert len(a) == 4 and b == a[1:]


def test_minimize_options_reach_every_relaxation(compressed_ellipses):
    """rule="energy" (the paper's CG rule) passes through; the record says which rule stopped each step."""
    p = compressed_ellipses
    recs = list(pyjam.quasistatic_shear(p, 1e-3, 3e-3, method="cg", rule="energy", include_start=False))
    assert all(r.converged and r.stop in ("energy_change", "energy_below") for r in recs)
    q = p.copy()                                       # the same by hand
    for r in recs:
        pyjam.affine_shear(q, 1e-3)
        q, m = pyjam.minimize(q, "cg", ftol=1e-13, rule="energy", copy=False)
        assert (m.stop, m.evaluations) == (r.stop, r.evaluations)
        assert q.stress()[0, 1] == r.sigma_xy
    with pytest.raises(ValueError, match="rule='energy' needs method='cg'"):
        pyjam.quasistatic_shear(p, 1e-3, 3e-3, rule="energy")
    with pytest.raises(ValueError, match="unknown minimize option 'tolerance'"):
        pyjam.quasistatic_shear(p, 1e-3, 3e-3, tolerance=1)
    with pytest.raises(ValueError, match="'copy' is a parameter of the shear function"):
        pyjam.quasistatic_shear(p, 1e-3, 3e-3, copy=False)


@pytest.mark.parametrize("method", ["fire", "newton"])
def test_a_shear_step_that_hits_its_step_cap_is_retried_with_ten_times_it(method):
    """A state near unjamming can descend very slowly (480 disks at phi - phi_J = 1e-3: one step of 1000
    stopped at FIRE's cap of 148,000 with a largest force of 3.8e-12, and the whole run was lost). The step
    retries once with 10x the cap, as the jam protocol and the ladders do, and converges."""
    p = jammed_packing("ellipse", 1.5, 24, 1)
    p.rescale_to(p.jam_result.phi_J + 1e-2)
    p, _ = pyjam.minimize(p, method, ftol=1e-13)
    _, full = shear_step(p, 0.05, method=method)       # a large step: many relaxation steps
    assert full.converged
    cap = max(full.iterations // 4, 1)
    q, r = shear_step(p, 0.05, method=method, max_steps=cap)
    assert r.converged, r.message
    assert r.iterations > cap and "retry" in r.message
    assert r.max_generalized_force < 1e-13
    assert q.strain == pytest.approx(p.strain + 0.05, abs=1e-15)
