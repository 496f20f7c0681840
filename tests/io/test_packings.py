"""Packing files (pyjam.io.packings): ``pyjam.save`` / ``pyjam.load`` (HDF5, docs/file-format.md).

Round trips must be exact: positions, angles, sizes, box and strain bit for
bit (so the energy is identical), ``info`` (the user's metadata) and
``jam_result`` (phi_J, z_J, history, options) as written. Bad files of every kind must raise ValueError with a message
that says what is wrong; a missing file FileNotFoundError.
"""

import json
import os
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

import pyjam
from pyjam.io import FORMAT_NAME, FORMAT_VERSION

_cache = {}


def packings():
    """A jammed disk packing, a jammed dimer packing at strain 0.37, a random ellipse one at strain -1.25."""
    if not _cache:
        disk = pyjam.jam("disk", 1.0, 24, 1, 1e-12)
        dimer = pyjam.jam("dimer", 1.5, 24, 2, 1e-12)
        dimer.strain = 0.37
        ell = pyjam.random_packing("ellipse", 1.7, 30, 0.88, 5)
        ell.strain = -1.25  # unwrapped strain must survive as written
        ell.info = {"note": "random", "phi_J": None, "values": [1.5, 2.5], "nested": {"a": 1}}
        _cache["list"] = [disk, dimer, ell]
    return [p.copy() for p in _cache["list"]]


def assert_same_packing(a, b):
    assert (a.shape, a.alpha, a.n) == (b.shape, b.alpha, b.n)
    assert a.box == b.box
    assert a.strain == b.strain
    for name in ("positions", "angles", "sizes"):
        x, y = getattr(a, name), getattr(b, name)
        assert y.dtype == np.float64 and y.shape == x.shape
        np.testing.assert_array_equal(x, y)
    assert (a.pw_tol, a.pw_maxit, a.skin) == (b.pw_tol, b.pw_maxit, b.skin)
    assert a.energy() == b.energy()
    assert a.packing_fraction() == b.packing_fraction()
    assert a.info == b.info
    assert a.jam_result == b.jam_result


def write_real_file(path, n=None):
    ps = packings() if n is None else packings()[:n]
    pyjam.save(path, ps)
    return ps


def test_round_trip_several_packings(tmp_path):
    path = tmp_path / "p.h5"
    ps = packings()
    assert ps[1].strain == 0.37 and ps[2].strain == -1.25
    ret = pyjam.save(path, ps)
    assert os.fspath(ret) == os.fspath(path)
    back = pyjam.load(path)
    assert isinstance(back, list) and len(back) == 3
    for a, b in zip(ps, back):
        assert_same_packing(a, b)
    # the jamming record in detail
    d0, d1 = back[0].jam_result, back[1].jam_result
    for r_orig, r_back in ((ps[0].jam_result, d0), (ps[1].jam_result, d1)):
        for key in ("phi_J", "z_J", "n_contacts", "n_contacts_iso", "n_rattlers", "v_per_n", "converged",
                    "bracket", "steps", "seed"):
            assert getattr(r_back, key) == getattr(r_orig, key), key
        assert r_back.history == r_orig.history
        assert len(r_back.history) == r_orig.steps
        assert r_back.options.vtol == 1e-12
        assert r_back.options.method == "fire"
        assert r_back.ftol == r_orig.ftol
    assert back[2].jam_result is None
    # the contact network is the same state
    for a, b in zip(ps, back):
        sa, sb = a.contact_statistics(), b.contact_statistics()
        assert (sa["n_contacts"], sa["n_rattlers"], sa["z"]) == (sb["n_contacts"], sb["n_rattlers"], sb["z"])
    # no temporary file left behind by the atomic write
    assert sorted(os.listdir(tmp_path)) == ["p.h5"]


def test_single_packing_and_file_attrs(tmp_path):
    path = tmp_path / "one.h5"
    p = packings()[0]
    pyjam.save(path, p, attrs={"command": "pyjam jam -n 24", "params": {"x": [1, 2]}})
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == FORMAT_NAME == "pyjam"
        assert int(f.attrs["format_version"]) == FORMAT_VERSION == 2
        assert f.attrs["pyjam_version"] == pyjam.__version__
        assert "created" in f.attrs
        assert f.attrs["command"] == "pyjam jam -n 24"
        assert json.loads(f.attrs["params"]) == {"x": [1, 2]}
        g = f["packings/000000"]
        assert bool(g.attrs["complete"]) is True
        assert g.attrs["shape"] == "disk"
        assert g.attrs["phi_J"] == p.jam_result.phi_J
        assert g.attrs["packing_fraction"] == p.packing_fraction()
        assert int(g.attrs["n"]) == 24
    back = pyjam.load(path)
    assert len(back) == 1
    assert_same_packing(p, back[0])


def test_append_mode(tmp_path):
    path = tmp_path / "a.h5"
    ps = packings()
    pyjam.save(path, ps[0])
    with h5py.File(path, "r") as f:
        created = f.attrs["created"]
    pyjam.save(path, ps[1:], mode="a")
    back = pyjam.load(path)
    assert len(back) == 3
    for a, b in zip(ps, back):
        assert_same_packing(a, b)
    pyjam.save(path, ps[2], mode="a")
    assert len(pyjam.load(path)) == 4
    assert_same_packing(ps[2], pyjam.load(path, index=3))
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "pyjam" and f.attrs["created"] == created
        assert sorted(f["packings"].keys()) == ["000000", "000001", "000002", "000003"]
    # mode "w" replaces
    pyjam.save(path, ps[1])
    assert len(pyjam.load(path)) == 1
    # "a" on a new path creates a pyjam file
    new = tmp_path / "new.h5"
    pyjam.save(new, ps[:2], mode="a")
    assert len(pyjam.load(new)) == 2


def test_index(tmp_path):
    path = tmp_path / "i.h5"
    ps = write_real_file(path)
    for k in range(3):
        b = pyjam.load(path, index=k)
        assert isinstance(b, pyjam.Packing)
        assert_same_packing(ps[k], b)
    for bad in (3, 10, -1):
        with pytest.raises(ValueError, match="out of range"):
            pyjam.load(path, index=bad)


def test_nonexistent_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file") as exc:
        pyjam.load(tmp_path / "missing.h5")
    assert "missing.h5" in str(exc.value)          # says what is missing and where, not only the path


def test_index_must_be_an_integer(tmp_path):
    path = tmp_path / "i.h5"
    write_real_file(path)
    for bad in (1.7, 1.0, "1", True):
        with pytest.raises(ValueError, match="index must be an integer"):
            pyjam.load(path, index=bad)
    assert pyjam.load(path, index=np.int64(1)).n == packings()[1].n


def test_corrupt_file(tmp_path):
    path = tmp_path / "junk.h5"
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 8192, dtype=np.uint8).tobytes())
    with pytest.raises(ValueError, match="not an HDF5 file"):
        pyjam.load(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.h5"
    path.write_bytes(b"")
    with pytest.raises(ValueError, match="HDF5"):
        pyjam.load(path)


def test_truncated_file(tmp_path):
    full = tmp_path / "full.h5"
    write_real_file(full)
    data = full.read_bytes()
    assert len(data) > 4096
    cut = tmp_path / "cut.h5"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="corrupt|truncated") as exc:
        pyjam.load(cut)
    assert "cut.h5" in str(exc.value)


def test_foreign_hdf5_file(tmp_path):
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("temperature", data=np.arange(10.0))
        f.attrs["format"] = "somebody-else"
    with pytest.raises(ValueError, match="not a pyjam file"):
        pyjam.load(path)
    # a 'packings' group alone does not make a pyjam file either
    path2 = tmp_path / "foreign2.h5"
    with h5py.File(path2, "w") as f:
        f.create_group("packings")
    with pytest.raises(ValueError, match="not a pyjam file"):
        pyjam.load(path2)
    # nor may append mode write into a foreign file
    with pytest.raises(ValueError, match="not a pyjam file"):
        pyjam.save(path, packings()[0], mode="a")


def test_newer_format_version_refused(tmp_path):
    path = tmp_path / "v99.h5"
    write_real_file(path, 1)
    with h5py.File(path, "a") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(ValueError, match="format_version"):
        pyjam.load(path)


def test_incomplete_group(tmp_path):
    path = tmp_path / "inc.h5"
    ps = write_real_file(path, 2)
    with h5py.File(path, "a") as f:
        f["packings/000001"].attrs["complete"] = False
    # strict: the first damaged group raises, naming it
    with pytest.raises(ValueError, match="incomplete") as exc:
        pyjam.load(path, strict=True)
    assert "000001" in str(exc.value)
    # asked for by index: raises whatever strict says
    with pytest.raises(ValueError, match="incomplete"):
        pyjam.load(path, index=1)
    # default: the good packings are loaded and the damaged group is named in a warning
    with pytest.warns(pyjam.io.BadGroupWarning, match="000001.*incomplete"):
        back = pyjam.load(path)
    assert len(back) == 1
    assert_same_packing(ps[0], back[0])


def test_missing_dataset(tmp_path):
    path = tmp_path / "miss.h5"
    write_real_file(path, 1)
    with h5py.File(path, "a") as f:
        del f["packings/000000/positions"]
    with pytest.raises(ValueError, match="positions"):
        pyjam.load(path, strict=True)
    with pytest.warns(pyjam.io.BadGroupWarning, match="000000.*positions"):
        assert pyjam.load(path) == []


def test_invalid_data_in_group(tmp_path):
    path = tmp_path / "nan.h5"
    write_real_file(path, 1)
    with h5py.File(path, "a") as f:
        f["packings/000000/positions"][0, 0] = np.nan
    with pytest.raises(ValueError, match="000000"):
        pyjam.load(path, strict=True)
    with pytest.raises(ValueError, match="000000"):
        pyjam.load(path, index=0)


def test_one_bad_group_does_not_make_the_file_unloadable(tmp_path):
    """Issue 7, defect 5: three packings, the middle one damaged -> the two others load, the bad one is named."""
    path = tmp_path / "mixed.h5"
    ps = write_real_file(path)
    with h5py.File(path, "a") as f:
        f["packings/000001/info_json"][()] = "{not json"
    with pytest.warns(pyjam.io.BadGroupWarning) as rec:
        back = pyjam.load(path)
    assert len(back) == 2
    assert_same_packing(ps[0], back[0])
    assert_same_packing(ps[2], back[1])
    msg = str(rec[0].message)
    assert "000001" in msg and "000000" not in msg and "000002" not in msg
    assert pyjam.load(path, index=2).n == ps[2].n


def test_save_rejects_bad_arguments(tmp_path):
    p = packings()[0]
    with pytest.raises(ValueError, match="Packing"):
        pyjam.save(tmp_path / "x.h5", [p, "not a packing"])
    with pytest.raises(ValueError, match="mode"):
        pyjam.save(tmp_path / "x.h5", p, mode="r+")
    assert not (tmp_path / "x.h5").exists()


def test_history_can_be_left_out(tmp_path):
    p = pyjam.jam("disk", 1.0, 24, 1, 1e-12)
    full, small = tmp_path / "full.h5", tmp_path / "small.h5"
    pyjam.save(full, [p])
    pyjam.save(small, [p], history=False)
    q = pyjam.load(small)[0]
    assert q.jam_result.history is None and q.jam_result.phi_J == p.jam_result.phi_J
    assert pyjam.load(full)[0].jam_result.history == p.jam_result.history
    assert small.stat().st_size < full.stat().st_size


def test_healthy_file_held_open_by_another_process(tmp_path):
    """A file that another process holds open for writing (HDF5 lock) is read, not called corrupt."""
    path = tmp_path / "held.h5"
    ps = write_real_file(path, 1)
    code = ("import h5py, sys, time; f = h5py.File(sys.argv[1], 'a'); print('open', flush=True); "
            "sys.stdin.readline()")
    holder = subprocess.Popen([sys.executable, "-c", code, str(path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "open"
        back = pyjam.load(path)
        assert len(back) == 1
        assert_same_packing(ps[0], back[0])
    finally:
        holder.communicate("\n", timeout=30)


def test_save_to_a_directory_or_missing_directory(tmp_path):
    p = packings()[0]
    with pytest.raises(ValueError, match="is a directory"):
        pyjam.save(tmp_path, p)
    missing = tmp_path / "no" / "such" / "dir" / "x.h5"
    with pytest.raises(ValueError, match="does not exist") as exc:
        pyjam.save(missing, p)
    assert "x.h5" in str(exc.value) and ".part" not in str(exc.value)


def test_append_replaces_the_file_atomically(tmp_path):
    """save(mode="a") never writes into the existing file: a reader holding it keeps a consistent old view."""
    path = tmp_path / "a.h5"
    ps = packings()
    pyjam.save(path, ps[0])
    inode = os.stat(path).st_ino
    with h5py.File(path, "r", locking=False) as reader:
        pyjam.save(path, ps[1:], mode="a")
        assert sorted(reader["packings"].keys()) == ["000000"]     # the old file, untouched
    assert os.stat(path).st_ino != inode
    assert len(pyjam.load(path)) == 3
    assert sorted(os.listdir(tmp_path)) == ["a.h5"]


_SAVER = """
import sys, pyjam
p = pyjam.random_packing("ellipse", 1.5, 3000, 0.85, 1)
print("ready", flush=True)
while True:
    pyjam.save(sys.argv[1], [p] * 8, history=False)
    print("saved", flush=True)
"""


def test_kill_during_save_leaves_no_stale_temporary(tmp_path):
    """Issue 7, defect 5: kill -9 during a replace left hidden .part files forever; now the next save removes them."""
    path = tmp_path / "big.h5"
    rng = np.random.default_rng(7)
    left = 0
    for _ in range(4):
        proc = subprocess.Popen([sys.executable, "-c", _SAVER, str(path)], stdout=subprocess.PIPE, text=True,
                                cwd=tmp_path)
        assert proc.stdout.readline().strip() == "ready"
        assert proc.stdout.readline().strip() == "saved"     # one save done: timing the next one
        t0 = time.monotonic()
        assert proc.stdout.readline().strip() == "saved"
        one_save = time.monotonic() - t0
        time.sleep(rng.uniform(0.0, 1.0) * one_save)       # a random moment of the save after (pace, not clock)
        proc.kill()
        proc.wait()
        temps = [n for n in os.listdir(tmp_path) if n.endswith(".part")]
        left += len(temps)
        for n in temps:
            assert n.startswith(".big.h5.pyjam-")       # recognisably the temporary of big.h5
        if path.exists():                               # never a half-written file under the real name
            assert len(pyjam.load(path)) == 8
    assert left > 0, "no kill landed inside a save: the test did not exercise anything"
    pyjam.save(path, packings()[0])
    assert sorted(os.listdir(tmp_path)) == ["big.h5"]


def test_format_version_1_files_with_the_former_pw_names_still_load(tmp_path):
    """Version 1 stored the Perram-Wertheim knobs as newton_tol / newton_maxit."""
    path = tmp_path / "v1.h5"
    ps = write_real_file(path)
    ps[2].pw_tol = 3e-11
    pyjam.save(path, ps)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = 1
        for g in f["packings"].values():
            del g.attrs["checksum"]                     # version 1 had none
            for new, old in (("pw_tol", "newton_tol"), ("pw_maxit", "newton_maxit")):
                g.attrs[old] = g.attrs[new]
                del g.attrs[new]
    for a, b in zip(ps, pyjam.load(path)):
        assert_same_packing(a, b)


def test_one_changed_float_is_detected_by_the_checksum(tmp_path):
    """Defect 4: one float changed in a stored positions dataset loaded silently (V/N recorded 1e-12, energy 0.22)."""
    path = tmp_path / "p.h5"
    ps = write_real_file(path)
    for name, change in (("positions", lambda d: d.__setitem__((0, 0), d[0, 0] + 1e-3)),
                         ("angles", lambda d: d.__setitem__(0, np.nextafter(d[0], 10.0))),
                         ("sizes", lambda d: d.__setitem__(1, 1.4))):
        write_real_file(path)
        with h5py.File(path, "r+") as f:
            change(f[f"packings/000001/{name}"])
        with pytest.raises(ValueError, match="000001.*do not match their checksum") as exc:
            pyjam.load(path, strict=True)
        assert str(path) in str(exc.value)
        with pytest.raises(ValueError, match="checksum"):
            pyjam.load(path, index=1)
        with pytest.warns(pyjam.io.BadGroupWarning, match="000001.*checksum"):
            back = pyjam.load(path)
        assert len(back) == 2
        assert_same_packing(ps[2], back[1])
    write_real_file(path)
    with h5py.File(path, "r+") as f:                     # an attribute the packing is made of
        f["packings/000000"].attrs["box"] = f["packings/000000"].attrs["box"] * (1 + 1e-15)
    with pytest.raises(ValueError, match="checksum"):
        pyjam.load(path, index=0)


def test_files_written_before_the_checksum_still_load(tmp_path):
    path = tmp_path / "old.h5"
    ps = write_real_file(path)
    with h5py.File(path, "r+") as f:
        for g in f["packings"].values():
            del g.attrs["checksum"]
    for a, b in zip(ps, pyjam.load(path, strict=True)):
        assert_same_packing(a, b)


def test_a_seed_beyond_int64_is_kept(tmp_path):
    """Defect 5: a seed >= 2^64 made the writer crash (TypeError) after the jam had run."""
    import dataclasses
    p = packings()[0]
    p.jam_result = dataclasses.replace(p.jam_result, seed=2 ** 64 + 1)
    pyjam.save(tmp_path / "p.h5", [p])
    (q,) = pyjam.load(tmp_path / "p.h5", strict=True)
    assert q.jam_result.seed == 2 ** 64 + 1 and q.jam_result == p.jam_result
    with h5py.File(tmp_path / "p.h5", "r") as f:
        assert "seed" not in f["packings/000000"].attrs and "phi_J" in f["packings/000000"].attrs

