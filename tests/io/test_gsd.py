"""GSD files (pyjam.io.gsd): exact round trips, every exported field, shear-run trajectories, other programs' files.

The mapping itself (box, tilt, positions, orientations) is tested in tests/test_interop.py.
"""
import dataclasses
import math

import numpy as np
import pytest

import pyjam
from pyjam.geometry import minimum_image
from pyjam.interop import hoomd_positions, orientation_quaternions, tilt_factor
from pyjam.io.gsd import load_gsd, save_gsd

from interop_helpers import assert_same_packing, unwrapped_packing  # noqa: E402  (tests/ is on sys.path)

gsd_hoomd = pytest.importorskip("gsd.hoomd")
import gsd.fl  # noqa: E402  (after the importorskip)

SHAPES = [("ellipse", 1.5), ("dimer", 1.5), ("disk", 1.0)]


# -- GSD: round trip and every field ---------------------------------------------------------------

@pytest.mark.parametrize("shape, alpha", SHAPES)
@pytest.mark.parametrize("strain", [0.37, 1.3])
def test_gsd_round_trip_is_bit_exact(tmp_path, shape, alpha, strain):
    p = unwrapped_packing(shape, alpha, strain)
    p.positions[0] += 1e-13                          # last bits that float32 would lose
    p.angles[1] = -2.0 * math.pi + 1e-9              # an unwrapped angle
    p.pw_tol, p.skin = 3e-11, 0.25
    p.info["history"] = [{"step": 1}]                # not exported
    path = save_gsd(tmp_path / "p.gsd", p)
    (q,) = load_gsd(path)
    assert_same_packing(q, p)
    assert "history" not in q.info
    assert q.energy() == p.energy()


@pytest.mark.parametrize("shape, alpha", SHAPES)
@pytest.mark.parametrize("precision", ["single", "double"])
def test_every_exported_field_reads_back_with_gsd_hoomd(tmp_path, shape, alpha, precision):
    p = unwrapped_packing(shape, alpha, 1.3, n=12)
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
        assert_same_packing(q, p)
    # the pairs go out again unchanged
    path2 = save_gsd(tmp_path / "run2.gsd", back)
    assert [q.positions.tobytes() for q in load_gsd(path2)] == [p.positions.tobytes() for _, p in shear_run]


def test_plain_list_of_packings_and_frames_without_records(tmp_path, shear_run):
    ps = [p for _, p in shear_run]
    path = save_gsd(tmp_path / "ps.gsd", ps)
    back = load_gsd(path, records=True)
    assert [r for r, _ in back] == [None] * 4
    for (_, q), p in zip(back, ps):
        assert_same_packing(q, p)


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
    p = unwrapped_packing(shape, alpha, 1.3, n=12)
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

def test_cli_export_writes_one_frame_perunwrapped_packing(tmp_path, capsys):
    from pyjam.cli import main
    ps = [unwrapped_packing("dimer", 1.4, s, seed=k) for k, s in enumerate((0.0, 0.37, 1.3))]
    h5 = tmp_path / "run.d" / "dimers"
    h5.parent.mkdir()
    pyjam.save(h5, ps)
    assert main(["export", str(h5), "--forces"]) == 0
    out = tmp_path / "run.d" / "dimers.gsd"
    assert f"wrote {out}" in capsys.readouterr().out
    back = load_gsd(out)
    assert len(back) == 3
    for q, p in zip(back, ps):
        assert_same_packing(q, p)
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
        assert_same_packing(q, onset[key])

    assert main(["export", str(store), "-o", str(out), "--shape", "ellipse", "--seeds", "1"]) == 0
    [q] = load_gsd(out)
    assert_same_packing(q, onset[("ellipse", 1)])
    assert main(["export", str(store), "-o", str(out), "--kind", "ladder"]) == 0
    back = load_gsd(out)
    assert len(back) == 2 and back[1].packing_fraction() > back[0].packing_fraction()
    for q, p in zip(back, rungs):
        assert_same_packing(q, p)
    shear_key = shear[0].key
    assert main(["export", str(store), "-o", str(out), "--task", shear_key]) == 0
    movie = load_gsd(out, records=True)
    assert len(movie) == len(run.snapshots["step"]) == 4                        # start + 3 steps
    assert [p.strain for _, p in movie] == pytest.approx([0.0, 2e-3, 4e-3, 6e-3], abs=1e-15)
    assert_same_packing(movie[-1][1], run.final)
    capsys.readouterr()
    assert main(["export", str(store), "-o", str(out), "--shape", "disk"]) == 2
    assert "no stored packing of a successful 'jam' task with {'shape': 'disk'}" in capsys.readouterr().err
    assert main(["export", str(store), "-o", str(out), "--task", "nosuchkey"]) == 2
    h5 = tmp_path / "p.h5"
    pyjam.save(h5, [onset[("dimer", 0)]])
    assert main(["export", str(h5), "-o", str(out), "--seeds", "0"]) == 2
    assert "select from a result store" in capsys.readouterr().err
