"""Pictures: particles drawn to scale (count them), force chains on both sides of a boundary,
colour modes, mode quivers, shear movies and the ``pyjam show`` options."""
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

import pyjam
from pyjam.geometry import minimum_image, particle_area
from pyjam.plot import animate_shear, contact_segments, dimer_outline, draw_displacements, draw_mode, draw_packing

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _collection(ax, gid):
    found = [c for c in ax.collections if c.get_gid() == gid]
    assert len(found) == 1, f"expected one {gid!r} collection, found {len(found)}"
    return found[0]


def _curve_points(path, per_segment=16):
    """Points on a (Bezier) path, including its curves, not only its control points."""
    t = np.linspace(0.0, 1.0, per_segment)
    return np.concatenate([bez(t) for bez, _ in path.iter_bezier()])


def _three_contacts(strain):
    """Seven unit disks in a box of 10: one contact inside, one across the x boundary and one
    across the top (Lees-Edwards: the bottom disk's image across the top is shifted by gamma L);
    one disk touches nothing."""
    L = 10.0
    x_top = 7.0
    x_bottom = (x_top + 0.2 - strain * L) % L     # image across the top at x_top + 0.2
    pos = [[5.0, 5.0], [5.9, 5.0],                # inside, distance 0.9
           [0.2, 2.0], [9.5, 2.0],                # across x, distance 0.7
           [x_top, 9.8], [x_bottom, 0.3],         # across the top, distance sqrt(0.29)
           [2.0, 7.0]]                            # alone
    return pyjam.Packing("disk", 1.0, pos, np.zeros(7), np.ones(7), L, strain)


def test_draw_packing_returns_its_axis_or_a_new_one():
    p = pyjam.random_packing("ellipse", 1.5, 12, 0.6, 0)
    fig, ax = plt.subplots()
    assert draw_packing(p, ax) is ax
    ax2 = draw_packing(p)
    assert ax2 is not ax and ax2.figure is not fig
    assert ax.get_xlim() == (0.0, p.box) and ax.get_ylim() == (0.0, p.box)


@pytest.mark.parametrize("shape, alpha", [("ellipse", 1.5), ("dimer", 1.5), ("dimer", 2.0), ("disk", 1.0)])
def test_one_patch_per_particle(shape, alpha):
    p = pyjam.random_packing(shape, alpha, 12, 0.5, 1)
    ax = draw_packing(p, images=False)
    pc = _collection(ax, "particles")
    assert len(pc.get_paths()) == p.n        # dimers: one outline each, not two circles


@pytest.mark.parametrize("strain, expected", [(0.0, 1 + 2 + 4), (0.37, 1 + 2 + 3)])
def test_images_across_edges_and_the_lees_edwards_top(strain, expected):
    L = 10.0
    # one disk in the middle, one on the left edge, one in the lower-left corner
    p = pyjam.Packing("disk", 1.0, [[5.0, 5.0], [0.2, 5.0], [0.3, 0.3]], np.zeros(3), np.ones(3), L, strain)
    ax = draw_packing(p)
    paths = _collection(ax, "particles").get_paths()
    centres = np.array([[path.get_extents().x0 + path.get_extents().x1,
                         path.get_extents().y0 + path.get_extents().y1] for path in paths]) / 2
    assert len(centres) == expected
    # the corner disk's image across the top sits at x + gamma L (Lees-Edwards), y + L
    top = [0.3 + (strain % 1.0) * L, 0.3 + L]
    assert np.min(np.hypot(*(centres - top).T)) < 1e-6


@pytest.mark.parametrize("alpha", [1.0, 1.2, 1.5, 2.0])
def test_dimer_outline_is_the_union_without_inner_arcs(alpha):
    b = 1.4
    path = dimer_outline(b, alpha)
    d = 0.5 * (alpha - 1) * b
    pts = _curve_points(path)
    r_plus = np.hypot(pts[:, 0] - d, pts[:, 1])
    r_minus = np.hypot(pts[:, 0] + d, pts[:, 1])
    # every point of the outline lies on one of the two monomer circles ...
    assert np.max(np.abs(np.minimum(np.abs(r_plus - b / 2), np.abs(r_minus - b / 2)))) < 2e-3 * b
    # ... and never inside the other monomer (an inner arc would go down to distance d)
    assert np.min(np.minimum(r_plus, r_minus)) > b / 2 * (1 - 2e-3)
    # the enclosed area is the dimer's area (two disks minus their lens)
    x, y = pts[:, 0], pts[:, 1]
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert area == pytest.approx(float(particle_area("dimer", alpha, b)), rel=2e-3)


def test_dimers_are_drawn_at_their_position_and_angle():
    p = pyjam.Packing("dimer", 1.5, [[3.0, 4.0]] * 1 + [[6.0, 6.0]], [0.6, -1.0], [1.0, 1.4], 10.0)
    paths = _collection(draw_packing(p, images=False), "particles").get_paths()
    for i, path in enumerate(paths):
        b, d = p.sizes[i], 0.5 * (p.alpha - 1) * p.sizes[i]
        u = np.array([math.cos(p.angles[i]), math.sin(p.angles[i])])
        pts = _curve_points(path) - p.positions[i]
        far = pts[np.argmax(np.hypot(pts[:, 0], pts[:, 1]))]
        assert np.hypot(*far) == pytest.approx(d + b / 2, rel=1e-3)      # the tip, on the axis
        assert abs(abs(far @ u) - (d + b / 2)) < 1e-2 * b


@pytest.mark.parametrize("theta", [0.7, -0.4, 2.0])
def test_ellipse_angle_is_in_radians(theta):
    """matplotlib's Ellipse takes degrees: passing theta in radians as degrees would fail here."""
    a, b = 3.0, 1.0
    p = pyjam.Packing("ellipse", 3.0, [[5.0, 5.0], [1.0, 1.0]], [theta, 0.0], [1.0, 1.0], 10.0)
    path = _collection(draw_packing(p, images=False), "particles").get_paths()[0]
    pts = _curve_points(path) - [5.0, 5.0]
    u = np.array([math.cos(theta), math.sin(theta)])
    v = np.array([-math.sin(theta), math.cos(theta)])
    # every drawn point satisfies the ellipse equation in the body frame
    np.testing.assert_allclose((pts @ u / (a / 2)) ** 2 + (pts @ v / (b / 2)) ** 2, 1.0, atol=2e-3)
    far = pts[np.argmax(np.hypot(pts[:, 0], pts[:, 1]))]
    assert abs(far @ u) == pytest.approx(a / 2, rel=1e-3)


@pytest.mark.parametrize("strain", [0.0, 0.37, 1.3])
def test_contacts_across_boundaries_are_drawn_on_both_sides(strain):
    p = _three_contacts(strain)
    c = p.contacts()
    assert len(c) == 3
    segs, idx = contact_segments(p, c)
    assert len(segs) == 3 + 2                # the two boundary contacts twice
    assert sorted(np.bincount(idx).tolist()) == [1, 2, 2]
    w = p.wrapped_positions()
    for (start, end), k in zip(segs, idx):
        # each segment starts at a drawn centre and is the contact's minimum-image separation
        i, j = c.i[k], c.j[k]
        if np.allclose(start, w[j]):
            np.testing.assert_allclose(end - start, c.rij[k], atol=1e-12)
        else:
            np.testing.assert_allclose(start, w[i], atol=1e-12)
            np.testing.assert_allclose(end - start, -c.rij[k], atol=1e-12)
    # the contact across the top: one segment leaves the box upward from the top disk, one
    # leaves downward from the bottom disk
    k_top = next(k for k in range(3) if {c.i[k], c.j[k]} == {4, 5})
    ends = segs[idx == k_top][:, 1]
    assert sorted(np.sign(ends[:, 1] - 5.0).tolist()) == [-1.0, 1.0]
    assert np.sum((ends[:, 1] > p.box) | (ends[:, 1] < 0)) == 2
    # what draw_packing adds: the same segments
    ax = draw_packing(p, contacts=True)
    assert len(_collection(ax, "contacts").get_segments()) == 5


def test_force_chains_have_widths_proportional_to_the_force():
    p = _three_contacts(0.37)
    c = p.contacts()
    ax = draw_packing(p, forces=True, force_width=5.0)
    lc = _collection(ax, "forces")
    assert not [col for col in ax.collections if col.get_gid() == "contacts"]
    segs = lc.get_segments()
    widths = np.asarray(lc.get_linewidths())
    assert len(segs) == 5 and len(widths) == 5
    f = np.hypot(c.force[:, 0], c.force[:, 1])
    _, idx = contact_segments(p, c)
    np.testing.assert_allclose(widths, 5.0 * f[idx] / f.max(), rtol=1e-12)
    assert widths.max() == pytest.approx(5.0)


def test_dimer_contacts_are_drawn_between_the_touching_monomers():
    p = pyjam.random_packing("dimer", 1.5, 24, 0.9, 4, overlap_free=False)
    p.strain = 0.37
    c = p.contacts()
    segs, idx = contact_segments(p, c)
    w = p.wrapped_positions()
    crosses = np.any(np.abs(w[c.i] - (w[c.j] + c.rij)) > 1e-9 * p.box, axis=1)
    assert crosses.any() and len(segs) == len(c) + crosses.sum()
    d = 0.5 * (p.major_axes - np.asarray(p.sizes))
    u = np.column_stack([np.cos(p.angles), np.sin(p.angles)]) * d[:, None]
    monomers = np.concatenate([w + u, w - u])
    for (start, end), k in zip(segs, idx):
        assert np.min(np.hypot(*(monomers - start).T)) < 1e-9          # starts at a monomer centre
        # and spans the overlapping monomer pair: shorter than sigma = (b_i + b_j) / 2
        sigma = 0.5 * (p.sizes[c.i[k]] + p.sizes[c.j[k]])
        assert np.hypot(*(end - start)) == pytest.approx(sigma * (1 - c.overlap[k]), rel=1e-9)


def test_colour_by_contact_number_counts_each_particles_contacts():
    p = pyjam.random_packing("disk", 1.0, 30, 0.85, 7)
    pc = _collection(draw_packing(p, color="contacts", images=False, colorbar=True), "particles")
    # an independent count: pairs closer than the sum of the radii
    i, j = np.triu_indices(p.n, 1)
    d = minimum_image(p.positions[i] - p.positions[j], p.box, p.strain)
    touch = np.hypot(d[:, 0], d[:, 1]) < 0.5 * (p.sizes[i] + p.sizes[j])
    z = np.bincount(i[touch], minlength=p.n) + np.bincount(j[touch], minlength=p.n)
    np.testing.assert_array_equal(pc.get_array(), z)
    assert len(set(z.tolist())) > 2


def test_colour_by_orientation_is_cyclic_in_theta_mod_pi():
    p = pyjam.random_packing("ellipse", 2.0, 18, 0.5, 2)
    p.angles = p.angles + np.pi * np.arange(p.n) - 4 * np.pi        # same states, unwrapped angles
    pc = _collection(draw_packing(p, color="orientation", images=False), "particles")
    vals = np.asarray(pc.get_array())
    np.testing.assert_allclose(vals, np.mod(p.angles, np.pi), atol=1e-12)
    assert np.all((vals >= 0) & (vals < np.pi))
    cmap, norm = pc.get_cmap(), pc.norm
    np.testing.assert_allclose(cmap(norm(0.0)), cmap(norm(np.pi)), atol=0.02)   # theta and theta + pi agree


def test_colour_by_nematic_alignment_averages_to_the_order_parameter():
    p = pyjam.random_packing("dimer", 1.5, 24, 0.5, 3)
    p.angles = 0.3 + 0.5 * np.sin(np.arange(p.n))                   # partly aligned
    vals = np.asarray(_collection(draw_packing(p, color="nematic", images=False), "particles").get_array())
    assert np.all(np.abs(vals) <= 1)
    assert np.mean(vals) == pytest.approx(p.nematic_order(), abs=1e-12)


def test_colour_errors_name_the_parameter():
    disks = pyjam.random_packing("disk", 1.0, 12, 0.5, 0)
    for color in ("orientation", "nematic"):
        with pytest.raises(ValueError, match="disks"):
            draw_packing(disks, color=color)
    with pytest.raises(ValueError, match="color"):
        draw_packing(disks, color="rainbow")
    with pytest.raises(ValueError, match="color"):
        draw_packing(disks, color=np.ones(5))
    vals = np.arange(12.0)
    vals[3] = np.nan
    pc = _collection(draw_packing(disks, color=vals, images=False), "particles")
    assert np.ma.is_masked(pc.get_array()) and pc.get_array().mask[3]


@pytest.fixture(scope="module")
def jammed_disks():
    """12 disks relaxed well above jamming (a contact network, no rattler-free guarantee)."""
    p = pyjam.random_packing("disk", 1.0, 12, 0.95, 1)
    p, res = pyjam.minimize(p, ftol=1e-12)
    assert res.converged
    return p


def test_displacement_quiver_draws_one_arrow_per_listed_particle():
    p = pyjam.random_packing("ellipse", 1.5, 12, 0.6, 5)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(5, 3))
    idx = np.array([0, 2, 3, 7, 11])
    ax = draw_displacements(p, u, idx, length=2.0, images=False)
    q = _collection(ax, "displacements")
    assert q.N == 5
    np.testing.assert_allclose(np.column_stack([q.U, q.V]), u[:, :2])
    np.testing.assert_allclose(q.get_offsets(), p.wrapped_positions()[idx])
    # the longest arrow is `length` small diameters long in data units
    assert q.scale == pytest.approx(np.max(np.hypot(u[:, 0], u[:, 1])) / 2.0)
    assert q.scale_units == "xy" and q.angles == "xy"
    # rotation: listed particles coloured by dtheta, the others grey (masked)
    vals = _collection(ax, "particles").get_array()
    np.testing.assert_allclose(vals[idx], u[:, 2])
    assert vals.mask.sum() == p.n - 5
    for bad, match in [((np.ones((5, 4)), idx), "shape"), ((np.ones((4, 2)), idx), "rows"),
                       ((np.ones((5, 2)), idx + 20), "indices"), ((np.full((5, 2), np.nan), idx), "NaN")]:
        with pytest.raises(ValueError, match=match):
            draw_displacements(p, *bad)


def test_draw_mode_takes_a_modes_object_and_an_index(jammed_disks):
    m = pyjam.modes(jammed_disks)
    k = 3
    ax = draw_mode(jammed_disks, m, k)
    q = _collection(ax, "displacements")
    assert q.N == len(m.particles)
    vec = np.asarray(m.eigenvectors)[:, k].reshape(-1, m.dof)
    np.testing.assert_allclose(np.column_stack([q.U, q.V]), vec[:, :2])
    np.testing.assert_allclose(q.get_offsets(), jammed_disks.wrapped_positions()[m.particles])
    assert "mode 3" in ax.get_title()
    with pytest.raises(ValueError, match="index"):
        draw_mode(jammed_disks, m, len(m.eigenvalues))
    with pytest.raises(ValueError, match="index"):
        draw_mode(jammed_disks, m, 1.5)


@pytest.fixture(scope="module")
def shear_frames(jammed_disks):
    return list(pyjam.quasistatic_shear(jammed_disks, dgamma=0.01, gamma_max=0.03, ftol=1e-10,
                                        keep_packings=True))


def test_shear_movie_is_a_gif_with_one_frame_per_state(tmp_path, shear_frames):
    from PIL import Image
    path = tmp_path / "shear.gif"
    anim = animate_shear(shear_frames, path, fps=5, dpi=30, size=3, forces=True)
    assert anim is not None
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(shear_frames) == 4
    # plain packings work too
    animate_shear([p for _, p in shear_frames], tmp_path / "plain.gif", dpi=20, size=2)
    with Image.open(tmp_path / "plain.gif") as im:
        assert im.n_frames == 4


def test_shear_movie_errors(tmp_path, shear_frames):
    from matplotlib import animation
    with pytest.raises(ValueError, match="gif"):
        animate_shear(shear_frames, tmp_path / "x.avi")
    with pytest.raises(ValueError, match="does not exist"):
        animate_shear(shear_frames, tmp_path / "no" / "x.gif")
    with pytest.raises(ValueError, match="keep_packings"):
        animate_shear([r for r, _ in shear_frames], tmp_path / "x.gif")
    if not animation.writers.is_available("ffmpeg"):
        with pytest.raises(ValueError, match="ffmpeg"):
            animate_shear(shear_frames, tmp_path / "x.mp4")
    assert not any(tmp_path.iterdir())


# -- pyjam show ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def dimer_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("show") / "run.d"
    d.mkdir()
    path = d / "dimers"                               # no suffix, a dot in the directory name
    ps = [pyjam.random_packing("dimer", 1.5, 24, 0.85, s) for s in (0, 1)]
    pyjam.save(path, ps)
    return path


def test_show_writes_its_png_next_to_the_file(dimer_file, capsys):
    from pyjam.cli import main
    assert main(["show", str(dimer_file), "--index", "1", "--dpi", "30"]) == 0
    out = dimer_file.parent / "dimers-1.png"
    assert f"wrote {out}" in capsys.readouterr().out
    assert out.read_bytes()[:8] == PNG_MAGIC
    assert not (dimer_file.parent.parent / "run-1.png").exists()


@pytest.mark.parametrize("color", ["size", "contacts", "orientation", "nematic"])
def test_show_forces_and_colours(dimer_file, tmp_path, color, monkeypatch):
    import pyjam.plot
    from pyjam import cli
    seen = {}
    real = pyjam.plot.draw_packing

    def spy(p, ax=None, **kw):
        seen.update(kw)
        return real(p, ax, **kw)
    monkeypatch.setattr(pyjam.plot, "draw_packing", spy)
    png = tmp_path / f"{color}.png"
    assert cli.main(["show", str(dimer_file), "--forces", "--color", color, "-o", str(png), "--dpi", "30"]) == 0
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert seen["forces"] is True and seen["color"] == color


def test_show_rejects_an_unknown_colour(dimer_file, tmp_path):
    from pyjam.cli import main
    with pytest.raises(SystemExit):
        main(["show", str(dimer_file), "--color", "rainbow", "-o", str(tmp_path / "x.png")])
