"""GSD files and freud boxes: the Lees-Edwards box mapping, exact round trips, every exported field.

The mapping under test (``pyjam.interop``): pyjam's box [0, L)^2 at strain gamma is HOOMD's box
[L, L, 0, xy, 0, 0] with xy = gamma - floor(gamma + 1/2), positions shifted by -(L/2, L/2) and
wrapped into the sheared cell, orientation the quaternion (cos theta/2, 0, 0, sin theta/2).
"""
import dataclasses
import math

import numpy as np
import pytest

import pyjam
from pyjam.geometry import minimum_image
from pyjam.interop import (
    angles_from_quaternions,
    hoomd_box,
    hoomd_positions,
    load_gsd,
    orientation_quaternions,
    save_gsd,
    tilt_factor,
)

gsd_hoomd = pytest.importorskip("gsd.hoomd")
import gsd.fl  # noqa: E402  (after the importorskip)

SHAPES = [("ellipse", 1.5), ("dimer", 1.5), ("disk", 1.0)]
STRAINS = [0.0, 0.37, 1.3, -0.6, 0.5, -0.5, 2.75]


def _packing(shape, alpha, strain, n=12, phi=0.7, seed=3, unwrap=True):
    """A random packing with unwrapped positions (shifted by lattice vectors of the sheared box)."""
    p = pyjam.random_packing(shape, alpha, n, phi, seed)
    p.strain = strain
    if unwrap:
        rng = np.random.default_rng(seed)
        kx = rng.integers(-3, 4, p.n)
        ky = rng.integers(-3, 4, p.n)
        p.positions = p.positions + np.column_stack([kx * p.box + ky * strain * p.box, ky * p.box])
    p.info = {"seed": seed, "note": "test", "nested": {"a": [1, 2.5]}}
    return p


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
    p = _packing("disk", 1.0, strain, n=24, phi=0.6)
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
    p = _packing("ellipse", 1.5, strain)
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


# -- GSD: round trip and every field ---------------------------------------------------------------

def _assert_same_packing(q, p):
    assert q.shape == p.shape and q.alpha == p.alpha
    assert q.positions.dtype == np.float64 and q.positions.tobytes() == p.positions.tobytes()
    assert q.angles.tobytes() == p.angles.tobytes()
    assert np.asarray(q.sizes).tobytes() == np.asarray(p.sizes).tobytes()
    assert q.box == p.box and q.strain == p.strain
    assert (q.pw_tol, q.pw_maxit, q.skin) == (p.pw_tol, p.pw_maxit, p.skin)
    assert q.info == {k: v for k, v in p.info.items() if k != "history"}


@pytest.mark.parametrize("shape, alpha", SHAPES)
@pytest.mark.parametrize("strain", [0.37, 1.3])
def test_gsd_round_trip_is_bit_exact(tmp_path, shape, alpha, strain):
    p = _packing(shape, alpha, strain)
    p.positions[0] += 1e-13                          # last bits that float32 would lose
    p.angles[1] = -2.0 * math.pi + 1e-9              # an unwrapped angle
    p.pw_tol, p.skin = 3e-11, 0.25
    p.info["history"] = [{"step": 1}]                # not exported
    path = save_gsd(tmp_path / "p.gsd", p)
    (q,) = load_gsd(path)
    _assert_same_packing(q, p)
    assert "history" not in q.info
    assert q.energy() == p.energy()


@pytest.mark.parametrize("shape, alpha", SHAPES)
@pytest.mark.parametrize("precision", ["single", "double"])
def test_every_exported_field_reads_back_with_gsd_hoomd(tmp_path, shape, alpha, precision):
    p = _packing(shape, alpha, 1.3, n=12)
    p.sizes  # noqa: B018
    path = tmp_path / "p.gsd"
    save_gsd(path, [p], forces=True, precision=precision)
    ftype = np.float32 if precision == "single" else np.float64
    with gsd.fl.open(str(path), "r") as f:
        names = set(f.find_matching_chunk_names(""))
    pyjam_logs = {"log/pyjam/" + k for k in ("shape", "alpha", "box", "strain", "pw_tol", "pw_maxit",
                                             "skin", "info_json")}
    particle_logs = {"log/particles/pyjam/" + k for k in ("positions", "angles", "sizes")}
    hoomd = {"configuration/dimensions", "configuration/box", "particles/N", "particles/types",
             "particles/typeid", "particles/position", "particles/type_shapes", "particles/image"}
    if shape != "disk":             # disks: all orientations are the identity, gsd's default, not written
        hoomd.add("particles/orientation")
    forces = {"log/particles/net_force", "log/particles/net_torque"}
    expected = hoomd | pyjam_logs | particle_logs | forces | ({"particles/diameter"} if shape != "dimer" else set())
    assert names == expected
    with gsd_hoomd.open(str(path), "r") as traj:
        assert len(traj) == 1
        fr = traj[0]
    L = p.box
    sizes = np.asarray(p.sizes)
    # configuration
    assert fr.configuration.dimensions == 2
    # (gsd stores the box in single precision, also with precision="double")
    np.testing.assert_array_equal(fr.configuration.box, np.float32([L, L, 0, tilt_factor(1.3), 0, 0]))
    assert fr.configuration.step == 0
    # types by size, with their shapes (semi-axes for ellipsoids)
    assert fr.particles.N == p.n
    assert fr.particles.types == ["small", "large"]
    np.testing.assert_array_equal(fr.particles.typeid, (sizes == 1.4).astype(np.uint32))
    for b, spec in zip((1.0, 1.4), fr.particles.type_shapes):
        if shape == "ellipse":
            assert spec == {"type": "Ellipsoid", "a": 0.5 * alpha * b, "b": 0.5 * b, "c": 0.125 * b}
        elif shape == "dimer":
            d = 0.5 * (alpha - 1) * b
            assert spec == {"type": "SphereUnion", "centers": [[d, 0.0, 0.0], [-d, 0.0, 0.0]], "diameters": [b, b]}
        else:
            assert spec == {"type": "Sphere", "diameter": b}
    # positions, images, orientations, diameters
    pos, image = hoomd_positions(p)
    assert fr.particles.position.dtype == ftype
    np.testing.assert_array_equal(fr.particles.position, pos.astype(ftype))
    np.testing.assert_array_equal(fr.particles.image, image)
    np.testing.assert_array_equal(fr.particles.orientation, orientation_quaternions(p.angles).astype(ftype))
    if shape != "dimer":
        np.testing.assert_array_equal(fr.particles.diameter, sizes.astype(ftype))
    # net force and torque
    g = p.gradient()
    np.testing.assert_array_equal(fr.log["particles/net_force"], np.column_stack([-g[:, :2], np.zeros(p.n)]))
    np.testing.assert_array_equal(fr.log["particles/net_torque"], np.column_stack([np.zeros((p.n, 2)), -g[:, 2]]))
    # pyjam's exact copy
    assert fr.log["particles/pyjam/positions"].tobytes() == p.positions.tobytes()
    assert fr.log["particles/pyjam/angles"].tobytes() == p.angles.tobytes()
    assert fr.log["particles/pyjam/sizes"].tobytes() == sizes.tobytes()
    assert fr.log["pyjam/box"].tolist() == [L] and fr.log["pyjam/strain"].tolist() == [1.3]
    assert fr.log["pyjam/alpha"].tolist() == [alpha]
    assert bytes(fr.log["pyjam/shape"]).decode() == shape
    assert fr.log["pyjam/pw_tol"].tolist() == [p.pw_tol]
    assert fr.log["pyjam/pw_maxit"].tolist() == [p.pw_maxit]
    assert fr.log["pyjam/skin"].tolist() == [p.skin]
    import json
    assert json.loads(bytes(fr.log["pyjam/info_json"]).decode()) == p.info


def test_polydisperse_sizes_get_one_type_each(tmp_path):
    p = pyjam.random_packing("disk", 1.0, 5, 0.5, 0, sizes=[1.0, 1.2, 1.0, 0.9, 1.2])
    save_gsd(tmp_path / "p.gsd", p)
    with gsd_hoomd.open(str(tmp_path / "p.gsd")) as traj:
        fr = traj[0]
    assert fr.particles.types == ["b=0.9", "b=1.0", "b=1.2"]
    np.testing.assert_array_equal(fr.particles.typeid, [1, 2, 1, 0, 2])
    assert [s["diameter"] for s in fr.particles.type_shapes] == [0.9, 1.0, 1.2]


@pytest.fixture(scope="module")
def shear_run():
    """Four relaxed states of a short quasistatic shear run of 12 ellipses: (record, packing) pairs."""
    p = pyjam.random_packing("ellipse", 1.3, 12, 0.9, 5)
    p, _ = pyjam.minimize(p, ftol=1e-10)
    return list(pyjam.quasistatic_shear(p, dgamma=0.02, gamma_max=0.06, ftol=1e-10, keep_packings=True))


def test_shear_run_is_a_multi_frame_trajectory(tmp_path, shear_run):
    assert len(shear_run) == 4
    path = save_gsd(tmp_path / "run.gsd", shear_run, forces=True)
    with gsd_hoomd.open(path) as traj:
        assert len(traj) == 4
        for k, (rec, p) in enumerate(shear_run):
            fr = traj[k]
            assert fr.configuration.step == k
            assert fr.configuration.box[3] == np.float32(tilt_factor(p.strain))
            np.testing.assert_array_equal(fr.particles.position, hoomd_positions(p)[0].astype(np.float32))
            assert fr.log["pyjam/strain"][0] == p.strain
            assert bytes(fr.log["pyjam/record_type"]).decode() == "ShearRecord"
            for fld in dataclasses.fields(rec):
                v = getattr(rec, fld.name)
                if isinstance(v, str):            # stop, message: NUL-terminated UTF-8 bytes
                    assert bytes(fr.log[f"pyjam/record_text/{fld.name}"]).decode() == v + "\0"
                else:
                    assert fr.log[f"pyjam/record/{fld.name}"][0] == v
            assert (rec.stop == "") if k == 0 else (rec.stop == "force" and rec.message)
    strains = [p.strain for _, p in shear_run]
    assert strains[0] == 0.0 and strains[-1] == pytest.approx(0.06)
    back = load_gsd(path, records=True)
    for (rec, p), (rec2, q) in zip(shear_run, back):
        assert rec2 == rec
        _assert_same_packing(q, p)
    # the pairs go out again unchanged
    path2 = save_gsd(tmp_path / "run2.gsd", back)
    assert [q.positions.tobytes() for q in load_gsd(path2)] == [p.positions.tobytes() for _, p in shear_run]


def test_plain_list_of_packings_and_frames_without_records(tmp_path, shear_run):
    ps = [p for _, p in shear_run]
    path = save_gsd(tmp_path / "ps.gsd", ps)
    back = load_gsd(path, records=True)
    assert [r for r, _ in back] == [None] * 4
    for (_, q), p in zip(back, ps):
        _assert_same_packing(q, p)


def test_records_alone_are_refused_with_a_hint(tmp_path, shear_run):
    with pytest.raises(ValueError, match="keep_packings=True"):
        save_gsd(tmp_path / "x.gsd", [rec for rec, _ in shear_run])
    with pytest.raises(ValueError, match="empty"):
        save_gsd(tmp_path / "x.gsd", [])
    with pytest.raises(ValueError, match="packings_or_run"):
        save_gsd(tmp_path / "x.gsd", 3.0)
    @dataclasses.dataclass
    class Note:
        words: list
    with pytest.raises(ValueError, match="'words' of Note is a list"):
        save_gsd(tmp_path / "x.gsd", [(Note(["hi"]), shear_run[0][1])])
    bad = shear_run[0][1].copy()
    bad.positions[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"packings_or_run\[1\] has NaN"):
        save_gsd(tmp_path / "x.gsd", [shear_run[0][1], bad])
    with pytest.raises(ValueError, match="precision"):
        save_gsd(tmp_path / "x.gsd", shear_run[0][1], precision="half")
    with pytest.raises(ValueError, match="directory"):
        save_gsd(tmp_path, shear_run[0][1])
    with pytest.raises(ValueError, match="does not exist"):
        save_gsd(tmp_path / "nope" / "x.gsd", shear_run[0][1])
    assert not (tmp_path / "x.gsd").exists()
    assert list(tmp_path.iterdir()) == []           # no temporary file left behind


@pytest.mark.parametrize("shape, alpha", SHAPES)
def test_files_of_other_programs_are_read_from_hoomds_fields(tmp_path, shape, alpha):
    """A frame without pyjam's chunks (as HOOMD or OVITO would write it) gives back the same packing
    at the precision of the file: the mapping read backwards."""
    p = _packing(shape, alpha, 1.3, n=12)
    save_gsd(tmp_path / "p.gsd", p, precision="double")
    with gsd_hoomd.open(str(tmp_path / "p.gsd")) as traj:
        fr = traj[0]
    fr.log = {}
    with gsd_hoomd.open(str(tmp_path / "foreign.gsd"), "w", precision="double") as traj:
        traj.append(fr)
    (q,) = load_gsd(tmp_path / "foreign.gsd")
    L32 = float(np.float32(p.box))
    assert q.shape == shape and q.alpha == pytest.approx(alpha, rel=1e-12)
    assert q.box == L32 and q.strain == pytest.approx(0.3, abs=1e-7)
    np.testing.assert_allclose(q.sizes, p.sizes, rtol=1e-15)
    d = minimum_image(q.positions - p.positions, p.box, p.strain)
    assert np.max(np.abs(d)) < 1e-5 * p.box                   # float32 box
    if shape != "disk":
        assert np.max(np.abs(np.sin(q.angles - p.angles))) < 1e-12     # same axis (head-tail symmetric)
    assert q.energy() == pytest.approx(p.energy(), rel=1e-4, abs=1e-9)


def test_long_axis_along_body_y_and_foreign_errors(tmp_path):
    fr = gsd_hoomd.Frame()
    fr.configuration.box = [6.0, 6.0, 0.0, 0.1, 0.0, 0.0]
    fr.particles.N = 2
    fr.particles.types = ["A"]
    fr.particles.typeid = [0, 0]
    fr.particles.position = [[0.0, 0.0, 0.0], [1.5, 1.0, 0.0]]
    fr.particles.orientation = [orientation_quaternions(0.2), orientation_quaternions(-1.0)]
    fr.particles.type_shapes = [{"type": "Ellipsoid", "a": 0.5, "b": 1.0, "c": 0.1}]
    with gsd_hoomd.open(str(tmp_path / "e.gsd"), "w") as traj:
        traj.append(fr)
    (q,) = load_gsd(tmp_path / "e.gsd")
    assert q.shape == "ellipse" and q.alpha == 2.0 and q.sizes.tolist() == [1.0, 1.0]
    np.testing.assert_allclose(q.angles, [0.2 + math.pi / 2, -1.0 + math.pi / 2], atol=1e-6)
    np.testing.assert_allclose(q.positions, [[3.0, 3.0], [4.5, 4.0]], atol=1e-6)
    for change, match in [(lambda f: setattr(f.configuration, "box", [6, 6, 6, 0, 0, 0]), "2D"),
                          (lambda f: setattr(f.configuration, "box", [6, 7, 0, 0, 0, 0]), "square"),
                          (lambda f: setattr(f.particles, "type_shapes", [{"type": "Polygon"}]), "type_shapes"),
                          (lambda f: setattr(f.particles, "type_shapes", [{}]), "type_shapes")]:
        g = gsd_hoomd.Frame()
        g.configuration.box = fr.configuration.box
        g.configuration.dimensions = 2 if match != "2D" else 3
        for k in ("N", "types", "typeid", "position", "orientation", "type_shapes"):
            setattr(g.particles, k, getattr(fr.particles, k))
        change(g)
        with gsd_hoomd.open(str(tmp_path / "bad.gsd"), "w") as traj:
            traj.append(g)
        with pytest.raises(ValueError, match=match):
            load_gsd(tmp_path / "bad.gsd")
    junk = tmp_path / "junk.gsd"
    junk.write_bytes(b"not a gsd file" * 10)
    with pytest.raises(ValueError, match="cannot be read"):
        load_gsd(junk)
    with pytest.raises(FileNotFoundError):
        load_gsd(tmp_path / "missing.gsd")


# -- the command line -------------------------------------------------------------------------------

def test_cli_export_writes_one_frame_per_packing(tmp_path, capsys):
    from pyjam.cli import main
    ps = [_packing("dimer", 1.4, s, seed=k) for k, s in enumerate((0.0, 0.37, 1.3))]
    h5 = tmp_path / "run.d" / "dimers"
    h5.parent.mkdir()
    pyjam.save(h5, ps)
    assert main(["export", str(h5), "--forces"]) == 0
    out = tmp_path / "run.d" / "dimers.gsd"
    assert f"wrote {out}" in capsys.readouterr().out
    back = load_gsd(out)
    assert len(back) == 3
    for q, p in zip(back, ps):
        _assert_same_packing(q, p)
    with gsd_hoomd.open(str(out)) as traj:
        assert "particles/net_force" in traj[2].log
    assert main(["export", str(h5), "-o", str(tmp_path / "x.gsd")]) == 0
    assert len(load_gsd(tmp_path / "x.gsd")) == 3
    assert main(["export", str(tmp_path / "missing.h5"), "-o", str(tmp_path / "y.gsd")]) == 2
    assert main(["export", str(h5), "-o", str(tmp_path / "no" / "y.gsd")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_export_of_a_store_selects_its_packings(tmp_path, capsys):
    """`pyjam export STORE`: one frame per onset packing by shape, alpha, N, seed; --shape/--seeds filter;
    --kind ladder the kept rungs; --task a shear run's snapshots as a trajectory. Read back with gsd.hoomd."""
    from pyjam import ensemble as ens
    from pyjam.cli import main
    store = tmp_path / "s.h5"
    jams = ens.jam_tasks("dimer", [1.5], 12, "0-1") + ens.jam_tasks("ellipse", [1.2], 12, "0-1")
    ladders = ens.ladder_tasks(jams[:1], [1e-3, 1e-2], keep_packings=True)
    shear = ens.shear_tasks(jams[2:3], dgamma=2e-3, gamma_max=6e-3, snapshot_every=1, chunk_steps=None)
    assert ens.run(jams + ladders + shear, store, executor="serial").failed == 0
    with ens.Store(store) as s:
        onset = {(r.params["shape"], r.params["seed"]): r.packing() for r in s.records(kind="jam")}
        rungs = [next(s.records(kind="ladder")).packing(f"rung_{k:03d}") for k in (0, 1)]
        run = next(s.records(kind="shear")).shear_run()
    order = [("dimer", 0), ("dimer", 1), ("ellipse", 0), ("ellipse", 1)]      # shape, alpha, N, seed

    out = tmp_path / "all.gsd"
    assert main(["export", str(store), "-o", str(out)]) == 0
    assert "(4 frame(s))" in capsys.readouterr().out
    with gsd_hoomd.open(str(out)) as traj:
        assert len(traj) == 4
        for frame, key in zip(traj, order):
            p = onset[key]
            assert frame.particles.N == p.n
            assert frame.configuration.box[0] == pytest.approx(p.box, rel=1e-6)
            assert np.allclose(frame.particles.position[:, :2], hoomd_positions(p)[0][:, :2], atol=1e-5 * p.box)
            assert np.array_equal(frame.log["particles/pyjam/positions"], p.positions)     # the exact copy
    for q, key in zip(load_gsd(out), order):
        _assert_same_packing(q, onset[key])

    assert main(["export", str(store), "-o", str(out), "--shape", "ellipse", "--seeds", "1"]) == 0
    [q] = load_gsd(out)
    _assert_same_packing(q, onset[("ellipse", 1)])
    assert main(["export", str(store), "-o", str(out), "--kind", "ladder"]) == 0
    back = load_gsd(out)
    assert len(back) == 2 and back[1].packing_fraction() > back[0].packing_fraction()
    for q, p in zip(back, rungs):
        _assert_same_packing(q, p)
    shear_key = shear[0].key
    assert main(["export", str(store), "-o", str(out), "--task", shear_key]) == 0
    movie = load_gsd(out, records=True)
    assert len(movie) == len(run.snapshots["step"]) == 4                        # start + 3 steps
    assert [p.strain for _, p in movie] == pytest.approx([0.0, 2e-3, 4e-3, 6e-3], abs=1e-15)
    _assert_same_packing(movie[-1][1], run.final)
    capsys.readouterr()
    assert main(["export", str(store), "-o", str(out), "--shape", "disk"]) == 2
    assert "no stored packing of a successful 'jam' task with {'shape': 'disk'}" in capsys.readouterr().err
    assert main(["export", str(store), "-o", str(out), "--task", "nosuchkey"]) == 2
    h5 = tmp_path / "p.h5"
    pyjam.save(h5, [onset[("dimer", 0)]])
    assert main(["export", str(h5), "-o", str(out), "--seeds", "0"]) == 2
    assert "select from a result store" in capsys.readouterr().err


# -- freud ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("strain", [0.0, 0.37, 1.3, -0.6])
def test_freud_box_has_pyjams_images(strain):
    freud = pytest.importorskip("freud")
    from pyjam.interop import freud_box
    p = _packing("disk", 1.0, strain, n=30, phi=0.6)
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
