"""Single-particle facts (``pyjam.shapes``): areas and moments of inertia against quadrature, sites, lengths.

Oracle: both shapes are star-shaped about their centre, with the radial
function ``R(phi)`` known in closed form (ellipse: ``1 / sqrt(cos^2/A^2 +
sin^2/B^2)`` with semi-axes A, B; dimer: the farther exit of the ray from the
two disks, ``d |cos phi| + sqrt(R^2 - d^2 sin^2 phi)``). Then area =
``int R^2 / 2 dphi`` and polar moment = ``int R^4 / 4 dphi``, integrated by
Gauss-Legendre on the smooth half-turn (-pi/2, pi/2): accurate to rounding and
sharing nothing with the closed forms under test.
"""
import math

import numpy as np
import pytest

import pyjam
from pyjam.hessian import moments_of_inertia
from pyjam import shapes

NODES, WEIGHTS = np.polynomial.legendre.leggauss(1000)
PHI = 0.5 * np.pi * NODES                # (-pi/2, pi/2)
W = 0.5 * np.pi * WEIGHTS


def radial(shape, alpha, b):
    if shape == "dimer":
        r, d = 0.5 * b, 0.5 * b * (alpha - 1.0)
        return d * np.abs(np.cos(PHI)) + np.sqrt(r * r - (d * np.sin(PHI)) ** 2)
    a_semi, b_semi = 0.5 * alpha * b, 0.5 * b
    return 1.0 / np.sqrt((np.cos(PHI) / a_semi) ** 2 + (np.sin(PHI) / b_semi) ** 2)


def quadrature(shape, alpha, b):
    """(area, polar moment of inertia about the centre), unit areal density; both halves by symmetry."""
    rr = radial(shape, alpha, b)
    return 2.0 * math.fsum(W * rr ** 2 / 2), 2.0 * math.fsum(W * rr ** 4 / 4)


CASES = [("disk", 1.0), ("ellipse", 1.0), ("ellipse", 1.002), ("ellipse", 1.5), ("ellipse", 3.0),
         ("ellipse", 10.0), ("dimer", 1.0), ("dimer", 1.1), ("dimer", 1.5), ("dimer", 1.9), ("dimer", 2.0)]


@pytest.mark.parametrize("shape,alpha", CASES)
@pytest.mark.parametrize("b", [1.0, 1.4, 0.3])
def test_area_and_inertia_match_quadrature(shape, alpha, b):
    area, inertia = quadrature(shape, alpha, b)
    m, i = shapes.moments_of_inertia(shape, alpha, b)
    # quadrature rounding: 1e-13 for the alpha = 10 needle, 1e-15 otherwise
    assert shapes.particle_area(shape, alpha, b) == pytest.approx(area, rel=1e-12)
    assert m == pytest.approx(area, rel=1e-12)
    assert i == pytest.approx(inertia, rel=1e-12)


def test_inertia_closed_forms_and_limits():
    # ellipse: m (a^2 + b^2) / 16 with full axes; disk: m b^2 / 8
    m, i = shapes.moments_of_inertia("ellipse", 2.0, 1.0)
    assert i == pytest.approx(m * (4.0 + 1.0) / 16.0, rel=1e-15)
    m, i = shapes.moments_of_inertia("disk", 1.0, 1.4)
    assert i == pytest.approx(m * 1.96 / 8.0, rel=1e-15)
    # dimer at alpha = 1 is one disk; at alpha = 2 two tangent disks at +-b/2
    m1, i1 = shapes.moments_of_inertia("dimer", 1.0, 1.0)
    assert (m1, i1) == pytest.approx((np.pi / 4, np.pi / 32), rel=1e-14)
    m2, i2 = shapes.moments_of_inertia("dimer", 2.0, 1.0)
    assert (m2, i2) == pytest.approx((np.pi / 2, 2 * (np.pi / 4) * (1 / 8 + 1 / 4)), rel=1e-14)
    # vectorized over sizes, scaling as b^2 and b^4
    m, i = shapes.moments_of_inertia("dimer", 1.5, np.array([1.0, 2.0]))
    np.testing.assert_allclose(m[1] / m[0], 4.0, rtol=1e-14)
    np.testing.assert_allclose(i[1] / i[0], 16.0, rtol=1e-14)


def test_response_moments_of_inertia_delegate_to_shapes():
    p = pyjam.random_packing("dimer", 1.5, 30, 0.5, 1)
    m, i = moments_of_inertia(p)
    m2, i2 = shapes.moments_of_inertia("dimer", 1.5, p.sizes)
    np.testing.assert_array_equal(m, m2)
    np.testing.assert_array_equal(i, i2)


def test_sites_offsets_and_lengths():
    assert [shapes.dof(s) for s in ("disk", "ellipse", "dimer")] == [2, 3, 3]
    assert [shapes.sites_per_particle(s) for s in ("disk", "ellipse", "dimer")] == [1, 1, 2]
    b = np.array([1.0, 1.4])
    np.testing.assert_allclose(shapes.monomer_offsets("dimer", 1.5, b), 0.25 * b, rtol=1e-15)
    np.testing.assert_array_equal(shapes.monomer_offsets("ellipse", 1.5, b), 0.0)
    pos = np.array([[1.0, 2.0], [3.0, 4.0]])
    th = np.array([0.0, np.pi / 2])
    s = shapes.site_positions("dimer", 1.5, pos, th, b)
    assert s.shape == (2, 2, 2)
    np.testing.assert_allclose(s[0], [[1.25, 2.0], [0.75, 2.0]], atol=1e-15)     # monomer 0 at +d u
    np.testing.assert_allclose(s[1], [[3.0, 4.35], [3.0, 3.65]], atol=1e-15)
    assert shapes.site_positions("ellipse", 1.5, pos, th, b).shape == (2, 1, 2)
    # total length a = alpha b; dimers: two disks of b with centres (alpha - 1) b apart
    np.testing.assert_allclose(2 * shapes.monomer_offsets("dimer", 1.5, b) + b,
                               shapes.circumscribed_length("dimer", 1.5, b))
    assert shapes.minimum_box_side("ellipse", 1.5, b) == pytest.approx(2 * 1.5 * 1.4)
    np.testing.assert_allclose(shapes.rotation_lengths("ellipse", 1.5, b), 0.25 * b, rtol=1e-15)
    np.testing.assert_allclose(shapes.rotation_lengths("ellipse", 1.0, b), 0.01 * b, rtol=1e-15)   # the floor


def test_rotation_lengths_are_what_the_minimizer_uses():
    from pyjam.minimize import rotation_lengths
    for shape, alpha in (("ellipse", 1.002), ("ellipse", 2.0), ("dimer", 1.5)):
        p = pyjam.random_packing(shape, alpha, 30, 0.5, 1)
        np.testing.assert_array_equal(rotation_lengths(p), shapes.rotation_lengths(shape, alpha, p.sizes))
        np.testing.assert_array_equal(p.rotation_lengths(), rotation_lengths(p))


@pytest.mark.parametrize("fn", [shapes.particle_area, shapes.moments_of_inertia, shapes.rotation_lengths,
                                shapes.circumscribed_length, shapes.monomer_offsets])
def test_bad_arguments(fn):
    with pytest.raises(ValueError, match="shape"):
        fn("square", 1.0, 1.0)
    with pytest.raises(ValueError, match="alpha"):
        fn("dimer", 2.5, 1.0)
    for b in (-1.0, 0.0, np.inf, "1"):
        with pytest.raises(ValueError, match=r"\bb\b"):
            fn("ellipse", 1.5, b)
