"""Fixtures of the file tests: one file of every kind pyjam writes, and of kinds it must never replace."""
import h5py
import numpy as np
import pytest

import pyjam
from pyjam import ensemble as ens


@pytest.fixture(scope="session")
def originals(tmp_path_factory):
    """``{name: bytes}`` of one file of each kind (made once) and the objects written: packing, run."""
    d = tmp_path_factory.mktemp("originals")
    ens.run(ens.jam_tasks("disk", [1.0], 12, [0, 1], vtol=1e-10), d / "store.h5", executor="serial")
    p = pyjam.load(d / "store.h5")[0]
    pyjam.save(d / "packings.h5", [p])
    q, _ = pyjam.minimize(pyjam.random_packing("disk", 1.0, 12, 0.9, 0), ftol=1e-10)
    run = pyjam.shear_run(q, 0.01, 0.03, modulus=False, ftol=1e-10, snapshot_every=1)
    run.save(d / "run.h5")
    with h5py.File(d / "foreign.h5", "w") as f:
        f["temperature"] = np.arange(3.0)
    (d / "notes.txt").write_text("my thesis, chapter 3\n")
    (d / "blob.bin").write_bytes(bytes(range(256)) * 8)
    files = {name: (d / name).read_bytes() for name in ("store.h5", "packings.h5", "run.h5", "foreign.h5",
                                                         "notes.txt", "blob.bin")}
    try:
        pyjam.save_gsd(d / "p.gsd", [p])
        files["p.gsd"] = (d / "p.gsd").read_bytes()
    except ImportError:
        pass
    return {"files": files, "packing": p, "run": run}


@pytest.fixture
def victims(tmp_path, originals):
    """Fresh copies of every file: ``{name: path}``."""
    out = {}
    for name, data in originals["files"].items():
        (tmp_path / name).write_bytes(data)
        out[name] = tmp_path / name
    return out


@pytest.fixture
def writers(originals):
    """One writer per kind of file: ``{kind: write(path, **kw)}``, each writing the fixture's objects."""
    p, run = originals["packing"], originals["run"]
    return {"packings": lambda path, **kw: pyjam.save(path, [p], **kw),
            "shear-run": lambda path, **kw: run.save(path, **kw),
            "gsd": lambda path, **kw: pyjam.save_gsd(path, [p], **kw)}
