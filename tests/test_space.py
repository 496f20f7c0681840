"""The periodic box (``pyjam.space``): Lees-Edwards minimum image, wrapping, affine shear, rescaling.

Convention (docs/conventions.md): at strain gamma the image of (x, y) across the
top boundary is (x + gamma L, y + L); separations are r_i - r_j. The oracles
here are a brute-force search over images and the Fortran core's own minimum
image (the contact records' ``rij``), which were written independently.
"""
import math

import numpy as np
import pytest

import pyjam
from pyjam import space

L = 7.3


def images(d, box, strain, reach=3):
    """Every image d - (k gamma L + m L, k L) for |k|, |m| <= reach, shape [..., M, 2]."""
    ks, ms = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1), indexing="ij")
    ks, ms = ks.ravel(), ms.ravel()
    shift = np.stack([ks * strain * box + ms * box, ks * box], axis=-1)
    return np.asarray(d)[..., None, :] - shift


def test_wrap_strain_has_period_one():
    for g, w in [(0.0, 0.0), (0.3, 0.3), (0.5, -0.5), (-0.5, -0.5), (1.3, 0.3), (-1.25, -0.25), (7.75, -0.25)]:
        assert space.wrap_strain(g) == pytest.approx(w, abs=1e-15)
    assert space.wrap_strain(0.49999) == pytest.approx(0.49999)


@pytest.mark.parametrize("strain", [0.0, 0.1, 0.37, -0.45, 1.3, 2.5])
def test_minimum_image_is_the_shortest_lees_edwards_image(strain):
    """For separations whose shortest image is below L/2 (every interacting pair: the box exceeds twice
    the longest particle), the minimum image is that image, found by brute force over images."""
    rng = np.random.default_rng(5)
    d = rng.uniform(-3 * L, 3 * L, size=(4000, 2))
    cand = images(d, L, strain)
    lengths = np.hypot(cand[..., 0], cand[..., 1])
    best = cand[np.arange(len(d)), np.argmin(lengths, axis=1)]
    ok = np.min(lengths, axis=1) < 0.5 * L
    assert ok.sum() > 500
    out = space.minimum_image(d, L, strain)
    np.testing.assert_allclose(out[ok], best[ok], rtol=0, atol=1e-12 * L)
    # always an image of d, whatever its length
    diff = d - out
    k = np.round(diff[:, 1] / L)
    np.testing.assert_allclose(diff[:, 1], k * L, atol=1e-12 * L)
    m = (diff[:, 0] - k * strain * L) / L
    np.testing.assert_allclose(m, np.round(m), atol=1e-11)
    # geometry's name is the same function
    np.testing.assert_array_equal(pyjam.geometry.minimum_image(d, L, strain), out)


@pytest.mark.parametrize("strain", [0.23, -0.4, 1.77])
def test_minimum_image_matches_the_core(strain):
    """The Fortran contact records' rij are minimum images of r_i - r_j: NumPy and Fortran agree."""
    p = pyjam.random_packing("ellipse", 1.5, 60, 0.88, 3)
    p.strain = strain
    pos = p.positions.copy()
    pos[::3] += np.array([2.0, -1.0]) * p.box           # unwrapped copies, a few cells away
    p.positions = pos
    c = p.contacts()
    assert len(c) > 30
    mine = space.minimum_image(p.positions[c.i] - p.positions[c.j], p.box, p.strain)
    np.testing.assert_allclose(mine, c.rij, rtol=0, atol=1e-12 * p.box)


@pytest.mark.parametrize("strain", [0.0, 0.375, 0.83, -1.6])
def test_wrap_positions_gives_an_image_in_the_primary_cell(strain):
    rng = np.random.default_rng(8)
    pos = rng.uniform(-4 * L, 5 * L, size=(3000, 2))
    w = space.wrap_positions(pos, L, strain)
    assert np.all((w >= 0.0) & (w < L))
    diff = pos - w
    k = np.round(diff[:, 1] / L)
    np.testing.assert_allclose(diff[:, 1], k * L, atol=1e-12 * L)
    m = (diff[:, 0] - k * strain * L) / L          # x moved by k gamma L + m L, m an integer
    np.testing.assert_allclose(m, np.round(m), atol=1e-11)
    # a second wrap changes nothing, bit for bit
    np.testing.assert_array_equal(space.wrap_positions(w, L, strain), w)


def test_wrap_positions_is_exact_inside_and_at_the_edges():
    rng = np.random.default_rng(9)
    inside = rng.uniform(0.0, L, size=(1000, 2))
    inside[0] = [np.nextafter(L, 0.0), np.nextafter(L, 0.0)]
    inside[1] = [0.0, 0.0]
    np.testing.assert_array_equal(space.wrap_positions(inside, L, 0.61), inside)
    edge = np.array([[-1e-300, -1e-18], [L, L], [-L, 2 * L]])
    w = space.wrap_positions(edge, L, 0.25)
    assert np.all((w >= 0.0) & (w < L))


def test_wrap_positions_far_away_exact_for_representable_shifts():
    """Shifts by 2^40 cells of a box of side 8 with strain 1/4 are exact: the wrap recovers the bits."""
    pos = np.array([[3.125, 5.5], [0.015625, 7.984375]])
    k = 2.0 ** 40
    far = pos + np.array([k * 0.25 * 8.0 - 3 * k * 8.0, k * 8.0])
    np.testing.assert_array_equal(space.wrap_positions(far, 8.0, 0.25), pos)
    np.testing.assert_array_equal(space.wrap_positions(-far + 2 * pos, 8.0, 0.25), pos)


def test_wrap_far_positions_leaves_near_particles_alone():
    rng = np.random.default_rng(10)
    pos = rng.uniform(-L, 2 * L, size=(500, 2))
    np.testing.assert_array_equal(space.wrap_far_positions(pos, L, 0.3), pos)
    pos[7] = [1e10 * L, 3.0]
    pos[9] = [2.0, -2.5 * L]
    out = space.wrap_far_positions(pos, L, 0.3)
    mask = np.ones(len(pos), dtype=bool)
    mask[[7, 9]] = False
    np.testing.assert_array_equal(out[mask], pos[mask])
    assert np.all((out[[7, 9]] >= 0) & (out[[7, 9]] < L))


def test_affine_shear_of_positions_and_axes():
    """x -> x + dgamma y; the axis direction (cos, sin) maps to (cos + dgamma sin, sin), normalized."""
    rng = np.random.default_rng(11)
    pos = rng.uniform(0, L, (200, 2))
    th = rng.uniform(-4, 4, 200)
    for dg in (1e-3, -0.2, 0.7):
        new = space.shear_positions(pos, dg)
        np.testing.assert_array_equal(new[:, 1], pos[:, 1])
        np.testing.assert_allclose(new[:, 0], pos[:, 0] + dg * pos[:, 1], rtol=1e-15)
        t = space.shear_angles(th, dg)
        mapped = np.column_stack([np.cos(th) + dg * np.sin(th), np.sin(th)])
        mapped /= np.hypot(mapped[:, 0], mapped[:, 1])[:, None]
        u = np.column_stack([np.cos(t), np.sin(t)])
        # same axis (up to head-tail), on the branch nearest the old angle
        np.testing.assert_allclose(np.abs(np.sum(u * mapped, axis=1)), 1.0, rtol=1e-12)
        assert np.all(np.abs(t - th) < math.pi / 2)
    assert np.all(np.isfinite(space.shear_angles([0.0, np.pi / 2, np.pi], 0.1)))


def test_packing_affine_shear_and_rescale_use_space():
    p = pyjam.random_packing("dimer", 1.5, 30, 0.6, 2)
    q = p.copy().affine_shear(0.05)
    np.testing.assert_array_equal(q.positions, space.shear_positions(p.positions, 0.05))
    np.testing.assert_array_equal(q.angles, space.shear_angles(p.angles, 0.05))
    assert q.strain == 0.05
    r = pyjam.affine_shear(p.copy(), 0.05)
    np.testing.assert_array_equal(r.positions, q.positions)
    s = space.rescale_factor(p.packing_fraction(), 0.7)
    t = p.copy().rescale_to(0.7)
    assert t.box == p.box * s
    np.testing.assert_array_equal(t.positions, p.positions * s)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.3, float("nan"), "x"])
def test_rescale_factor_refuses_bad_phi(bad):
    with pytest.raises(ValueError, match="phi"):
        space.rescale_factor(0.5, bad)


def test_box_value_type():
    b = pyjam.Box(L, 0.3)
    assert b.area == L * L and b.wrapped_strain == pytest.approx(0.3)
    assert pyjam.Box.from_dict(b.to_dict()) == b
    d = np.array([[5.0, 6.0]])
    np.testing.assert_array_equal(b.minimum_image(d), space.minimum_image(d, L, 0.3))
    np.testing.assert_array_equal(b.wrap(d + 3 * L), space.wrap_positions(d + 3 * L, L, 0.3))
    assert b.sheared(0.2).strain == pytest.approx(0.5) and b.scaled(2.0).side == 2 * L
    for bad in (0.0, -1.0, float("inf"), "big"):
        with pytest.raises(ValueError, match="side"):
            pyjam.Box(bad)
    with pytest.raises(ValueError, match="strain"):
        pyjam.Box(L, float("nan"))


def _imports(module):
    """Names of the pyjam modules a pyjam source file imports (relative imports, any depth)."""
    import ast
    import pathlib
    tree = ast.parse(pathlib.Path(module.__file__).read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                out.add(node.module.split(".")[0])
            else:
                out.update(a.name for a in node.names)
    return out


def test_array_level_modules_and_measurements_keep_the_import_graph_acyclic():
    """space and shapes know nothing above them; the measurements do not reach into the protocol."""
    from pyjam import compression, shapes, shear
    assert _imports(space) <= {"_validate"}
    assert _imports(shapes) <= {"_validate"}
    assert "protocol" not in _imports(compression) and "protocol" not in _imports(shear)
