"""pyjam.io.shear_runs: the shear-run file (``ShearRun.save`` / ``ShearRun.load``) as a flat dict on disk.

The run's content (``to_dict`` / ``from_dict``) is tested with the run in tests/test_shear_run.py.
"""
import subprocess
import sys

import h5py
import numpy as np
import pytest

import pyjam
from pyjam.io.shear_runs import load_shear_run, save_shear_run


def _same(a, b):
    for k in a.steps:
        assert np.array_equal(a.steps[k], b.steps[k], equal_nan=True), k
    assert a.params == b.params and a.start.positions.tobytes() == b.start.positions.tobytes()
    assert a.final.positions.tobytes() == b.final.positions.tobytes()
    for k in a.snapshots or {}:
        assert np.array_equal(a.snapshots[k], b.snapshots[k]), k


def test_the_file_is_the_runs_dict_with_a_checksum(tmp_path, originals):
    run = originals["run"]
    path = run.save(tmp_path / "run.h5")
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "pyjam-shear-run" and int(f.attrs["format_version"]) == 2
        assert f.attrs["checksum"].startswith("sha256:") and f.attrs["pyjam_version"] == run.pyjam_version
        assert "steps/gamma" in f and f["params"].attrs["json"]
    d = load_shear_run(path)
    assert set(d) == set(run.to_dict())
    _same(run, pyjam.ShearRun.load(path))


@pytest.mark.parametrize("where", ["steps/sigma_xy", "start/positions", "snapshots/positions", "summary/modulus",
                                   "params/json"])
def test_a_changed_value_is_refused(tmp_path, originals, where):
    """Defect 4 (shear-run files): a changed value loaded silently."""
    path = originals["run"].save(tmp_path / "run.h5")
    with h5py.File(path, "r+") as f:
        group, _, name = where.rpartition("/")
        if name in f[group]:
            d = f[where]
            d[(0,) * d.ndim] = d[(0,) * d.ndim] + 1e-9
        elif name == "json":
            f[group].attrs[name] = f[group].attrs[name].replace("0.01", "0.010000000000000002", 1)
        else:
            f[group].attrs[name] = 1.0
    with pytest.raises(ValueError, match="do not match their checksum"):
        pyjam.ShearRun.load(path)


def test_files_written_before_the_checksum_still_load(tmp_path, originals):
    path = originals["run"].save(tmp_path / "run.h5")
    with h5py.File(path, "r+") as f:
        del f.attrs["checksum"]
    _same(originals["run"], pyjam.ShearRun.load(path))


def test_foreign_newer_and_other_pyjam_files_are_refused(victims):
    with pytest.raises(ValueError, match="not a pyjam shear-run file .it is a pyjam packing file"):
        pyjam.ShearRun.load(victims["packings.h5"])
    with pytest.raises(ValueError, match="not a pyjam shear-run file .it is an HDF5 file with format None"):
        pyjam.ShearRun.load(victims["foreign.h5"])
    with pytest.raises(ValueError, match="not an HDF5 file"):
        pyjam.ShearRun.load(victims["notes.txt"])
    with h5py.File(victims["run.h5"], "r+") as f:
        f.attrs["format_version"] = 3
    with pytest.raises(ValueError, match="unsupported pyjam shear-run file format_version 3"):
        pyjam.ShearRun.load(victims["run.h5"])


def test_values_a_file_cannot_hold_are_named(tmp_path):
    with pytest.raises(ValueError, match="'params/x' = None"):
        save_shear_run(tmp_path / "r.h5", {"params/x": None}, pyjam_version="0")
    with pytest.raises(ValueError, match="'steps/seed'.*int64"):
        save_shear_run(tmp_path / "r.h5", {"steps/seed": 2 ** 64}, pyjam_version="0")
    assert not list(tmp_path.iterdir())


def test_a_file_held_open_by_another_process_is_read(tmp_path, originals):
    """ShearRun.load opened files with HDF5 locking on: a file another program holds open could not be read."""
    path = originals["run"].save(tmp_path / "run.h5")
    code = "import h5py, sys; f = h5py.File(sys.argv[1], 'a'); print('open', flush=True); sys.stdin.readline()"
    holder = subprocess.Popen([sys.executable, "-c", code, str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "open"
        _same(originals["run"], pyjam.ShearRun.load(path))
    finally:
        holder.communicate("\n", timeout=60)
