"""HOOMD's conventions and freud boxes: the Lees-Edwards box mapping (the GSD files: tests/io/test_gsd.py).

The mapping under test (``pyjam.interop``): pyjam's box [0, L)^2 at strain gamma is HOOMD's box
[L, L, 0, xy, 0, 0] with xy = gamma - floor(gamma + 1/2), positions shifted by -(L/2, L/2) and
wrapped into the sheared cell, orientation the quaternion (cos theta/2, 0, 0, sin theta/2).
"""
import math

import numpy as np
import pytest

import pyjam
from pyjam.geometry import minimum_image
from pyjam.interop import angles_from_quaternions, hoomd_box, hoomd_positions, orientation_quaternions, tilt_factor

from interop_helpers import unwrapped_packing  # noqa: E402  (tests/ is on sys.path)

SHAPES = [("ellipse", 1.5), ("dimer", 1.5), ("disk", 1.0)]
STRAINS = [0.0, 0.37, 1.3, -0.6, 0.5, -0.5, 2.75]


def _rotate(q, v):
    """Rotate vector v by the unit quaternion q = (w, x, y, z): q v q* (HOOMD's convention)."""
    w, r = q[0], np.asarray(q[1:])
    return v + 2 * w * np.cross(r, v) + 2 * np.cross(r, np.cross(r, v))


# -- the mapping ------------------------------------------------------------------------------------

@pytest.mark.parametrize("theta", [0.0, 1e-12, -1e-12, 1e-7, math.pi / 2, math.pi / 2 - 1e-9, math.pi / 2 + 1e-9,
                                   math.pi - 1e-9, math.pi, -math.pi, -math.pi / 2, -0.3, -2.5, 4.0, 7.5])
def test_quaternion_is_a_rotation_by_theta_about_z(theta):
    q = orientation_quaternions(np.array([theta]))[0]
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    assert q[1] == 0.0 and q[2] == 0.0
    # it maps the body x axis (the major axis) onto (cos theta, sin theta, 0)
    np.testing.assert_allclose(_rotate(q, np.array([1.0, 0.0, 0.0])), [np.cos(theta), np.sin(theta), 0.0],
                               atol=2e-16 * (1 + abs(theta)) + 1e-16)
    back = angles_from_quaternions(q[None, :])[0]
    assert -math.pi < back <= math.pi
    k = round((theta - back) / (2 * math.pi))
    if k == 0:                                          # no wrap: exact to relative rounding
        assert back == pytest.approx(theta, rel=4e-16, abs=1e-300)
    assert back + 2 * math.pi * k == pytest.approx(theta, abs=4e-16 * (1 + abs(theta)))
    # -q is the same rotation: the same angle, up to a turn (absolute rounding of 2 pi)
    back = angles_from_quaternions(-q[None, :])[0]
    assert -math.pi < back <= math.pi
    k = round((theta - back) / (2 * math.pi))
    assert back + 2 * math.pi * k == pytest.approx(theta, abs=4e-16 * (2 * math.pi + abs(theta)))


def test_quaternions_round_trip_in_float32_to_float32_precision():
    theta = np.linspace(-math.pi, math.pi, 101)
    back = angles_from_quaternions(orientation_quaternions(theta).astype(np.float32))
    d = np.angle(np.exp(1j * (back - theta)))
    assert np.max(np.abs(d)) < 5e-7


def test_quaternions_not_about_z_are_refused():
    with pytest.raises(ValueError, match="rotations about z"):
        angles_from_quaternions([[0.5, 0.5, 0.5, 0.5]])
    with pytest.raises(ValueError, match="shape"):
        angles_from_quaternions([1.0, 0.0, 0.0])


@pytest.mark.parametrize("strain, xy", [(0.0, 0.0), (0.37, 0.37), (1.3, 0.3), (-0.6, 0.4), (0.5, -0.5),
                                        (-0.5, -0.5), (2.75, -0.25)])
def test_tilt_is_the_strain_wrapped_into_half_open_unit_interval(strain, xy):
    assert tilt_factor(strain) == pytest.approx(xy, abs=1e-15)
    assert -0.5 <= tilt_factor(strain) < 0.5
    assert float(strain - tilt_factor(strain)).is_integer()
    with pytest.raises(ValueError, match="strain"):
        tilt_factor(float("nan"))


@pytest.mark.parametrize("strain", STRAINS)
def test_image_across_the_top_lands_where_pyjams_minimum_image_puts_it(strain):
    p = unwrapped_packing("disk", 1.0, strain, n=24, phi=0.6)
    L = p.box
    box = hoomd_box(p)
    assert box.tolist() == [L, L, 0.0, tilt_factor(strain), 0.0, 0.0]
    pos, _ = hoomd_positions(p)
    a1, a2 = np.array([L, 0.0]), np.array([box[3] * L, L])
    wrapped = p.wrapped_positions()
    for j in range(p.n):
        # HOOMD's image across the top, back in pyjam's frame ...
        top = pos[j, :2] + a2 + 0.5 * L
        # ... is pyjam's image across the top (x shifted by +gamma L), up to a whole box in x
        pyjam_top = wrapped[j] + np.array([strain * L, L])
        dx = (top[0] - pyjam_top[0]) / L
        assert top[1] == pytest.approx(pyjam_top[1], abs=1e-12 * L)
        assert abs(dx - round(dx)) < 1e-12
    # every pair: pyjam's Lees-Edwards minimum image d is an image of the pair in HOOMD's lattice,
    # r_i - r_j - d = s_x a1 + s_y a2 with integer s; for i near the bottom and j near the top,
    # s_y = -1: the HOOMD image of i across the top, r_i + a2 (+ s_x a1), lies at -d from r_j,
    # where pyjam's minimum image puts it
    i, j = np.triu_indices(p.n, 1)
    d_pyjam = minimum_image(p.positions[i] - p.positions[j], L, strain)
    h = np.column_stack([a1, a2])
    s = np.linalg.solve(h, (pos[i, :2] - pos[j, :2] - d_pyjam).T).T
    np.testing.assert_allclose(s, np.round(s), atol=1e-12)
    across_top = (wrapped[i, 1] - wrapped[j, 1]) < -0.5 * L       # i near the bottom, j near the top
    assert across_top.sum() > 5
    np.testing.assert_array_equal(np.round(s[across_top, 1]), -1.0)
    across_bottom = (wrapped[i, 1] - wrapped[j, 1]) > 0.5 * L
    assert across_bottom.sum() > 5
    np.testing.assert_array_equal(np.round(s[across_bottom, 1]), 1.0)
    # particle 1 just above the bottom edge at x1: its image across the top is at x1 + gamma L,
    # so it touches particle 0 just below the top edge at x1 + gamma L - 0.3
    x1 = (1.0 - strain * L + 0.3) % L
    q = pyjam.Packing("disk", 1.0, [[1.0, L - 0.2], [x1, 0.1]], [0, 0], [1, 1], L, strain)
    d = minimum_image(q.positions[1] - q.positions[0], L, strain)
    np.testing.assert_allclose(d, [0.3, 0.3], atol=1e-12 * L)
    qpos, _ = hoomd_positions(q)
    dq = qpos[1, :2] - qpos[0, :2]
    sq = np.linalg.solve(np.column_stack([a1, a2]), dq - [0.3, 0.3])
    np.testing.assert_allclose(sq, np.round(sq), atol=1e-12)


@pytest.mark.parametrize("strain", STRAINS)
def test_positions_lie_in_hoomds_cell_and_images_restore_pyjams_positions(strain):
    p = unwrapped_packing("ellipse", 1.5, strain)
    L = p.box
    xy = tilt_factor(strain)
    pos, image = hoomd_positions(p)
    assert pos.shape == (p.n, 3) and image.dtype == np.int32
    assert np.all(pos[:, 2] == 0) and np.all(image[:, 2] == 0)
    fy = pos[:, 1] / L + 0.5
    fx = (pos[:, 0] - xy * pos[:, 1]) / L + 0.5
    assert np.all((fx >= 0) & (fx < 1) & (fy >= 0) & (fy < 1))
    assert np.any(image[:, :2] != 0)                 # the fixture is unwrapped
    back = pos[:, :2] + image[:, :1] * np.array([L, 0.0]) + image[:, 1:2] * np.array([xy * L, L]) + 0.5 * L
    np.testing.assert_allclose(back, p.positions, atol=1e-12 * L * 10)


# -- freud ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("strain", [0.0, 0.37, 1.3, -0.6])
def test_freud_box_has_pyjams_images(strain):
    freud = pytest.importorskip("freud")
    from pyjam.interop import freud_box
    p = unwrapped_packing("disk", 1.0, strain, n=30, phi=0.6)
    box = freud_box(p)
    assert isinstance(box, freud.box.Box) and box.is2D
    # freud keeps its box in single precision
    assert (box.Lx, box.Ly, box.Lz) == (np.float32(p.box), np.float32(p.box), 0.0)
    assert box.xy == np.float32(tilt_factor(strain)) and box.xz == 0 and box.yz == 0
    rng = np.random.default_rng(1)
    d = rng.uniform(-3 * p.box, 3 * p.box, size=(200, 2))
    wrapped = box.wrap(np.column_stack([d, np.zeros(200)]))[:, :2].astype(float)
    ours = minimum_image(d, p.box, strain)
    # freud wraps into its (sheared) cell, pyjam takes the Lees-Edwards minimum image: the same
    # point of the lattice a1 = (L, 0), a2 = (xy L, L) ...
    h = np.array([[p.box, tilt_factor(strain) * p.box], [0.0, p.box]])
    s = np.linalg.solve(h, (wrapped - ours).T).T
    np.testing.assert_allclose(s, np.round(s), atol=1e-5)
    # ... and the same vector at contact range
    near = np.hypot(ours[:, 0], ours[:, 1]) < 0.25 * p.box
    assert near.sum() > 5
    np.testing.assert_allclose(wrapped[near], ours[near], atol=1e-6 * p.box)


@pytest.mark.parametrize("strain", [0.0, 0.37, 1.3])
def test_freud_neighbour_query_finds_the_disk_contacts(strain):
    freud = pytest.importorskip("freud")
    from pyjam.interop import freud_box
    p = pyjam.random_packing("disk", 1.0, 60, 0.86, 11)
    p.strain = strain
    c = p.contacts()
    ours = set(zip(c.i.tolist(), c.j.tolist()))
    assert len(ours) > 30
    # freud works in single precision: the test needs pairs clear of the contact threshold
    i, j = np.triu_indices(p.n, 1)
    d = minimum_image(p.positions[i] - p.positions[j], p.box, strain)
    gap = np.hypot(d[:, 0], d[:, 1]) / (0.5 * (np.asarray(p.sizes)[i] + np.asarray(p.sizes)[j])) - 1
    assert np.min(np.abs(gap)) > 1e-5
    # some contacts reach through the top/bottom boundary (the Lees-Edwards one)
    y = p.wrapped_positions()[:, 1]
    assert np.any(np.abs(y[c.i] - y[c.j]) > 0.5 * p.box)
    pos, _ = hoomd_positions(p)
    b = np.asarray(p.sizes)
    nl = freud.locality.AABBQuery(freud_box(p), pos).query(
        pos, {"r_max": float(b.max()), "exclude_ii": True}).toNeighborList()
    qi, pj, dist = nl.query_point_indices, nl.point_indices, nl.distances
    touch = dist < 0.5 * (b[qi] + b[pj])
    theirs = {(int(min(a, e)), int(max(a, e))) for a, e in zip(qi[touch], pj[touch])}
    assert theirs == ours
