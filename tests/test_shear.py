"""Quasistatic shear and the affine shear step (the seed's Eqs. 2-3)."""
import math

import numpy as np
import pytest

import pyjam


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
    p = pyjam.jam("ellipse", 1.5, 48, 1, 1e-12)
    return pyjam.compress(p, 1e-2)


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
    assert all(0.0 <= r.f_r <= 1.0 for r in recs)
    assert all(r.pressure > 0 for r in recs)
    assert np.allclose([r.gamma for r in recs], np.arange(len(recs)) * 2e-3, atol=1e-15)
    # the stress grows from its residual value as the packing is sheared
    assert recs[-1].sigma_xy > recs[0].sigma_xy
    z0 = compressed_ellipses.contact_number()[0]
    assert recs[0].z == z0


def test_love_stress_option_and_errors(compressed_ellipses):
    v = next(pyjam.quasistatic_shear(compressed_ellipses, 1e-3, 1e-3))
    l_ = next(pyjam.quasistatic_shear(compressed_ellipses, 1e-3, 1e-3, stress="love"))
    assert l_.sigma_xy == pytest.approx(v.sigma_xy, rel=1e-10, abs=1e-16)
    for kw, name in [({"dgamma": 0.0}, "dgamma"), ({"gamma_max": -1.0}, "gamma_max"),
                     ({"stress": "x"}, "stress")]:
        args = {"dgamma": 1e-3, "gamma_max": 1e-3, **kw}
        with pytest.raises(ValueError, match=name):
            next(pyjam.quasistatic_shear(compressed_ellipses, **args))
