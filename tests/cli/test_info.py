"""``pyjam info``: a store or a packing file summarized."""

import subprocess
import sys

import numpy as np
import pytest

import pyjam
import pyjam.ensemble
import pyjam.io
from pyjam.cli import main


def test_info_summarizes_a_store_by_shape_and_alpha(disk_file, capsys):
    assert main(["info", str(disk_file)]) == 0
    out = capsys.readouterr().out
    assert f"{disk_file}: result store, 2 task(s), jam 2; 0 failed" in out
    ps = pyjam.load(disk_file)
    phis = np.array([p.jam_result.phi_J for p in ps])
    zs = np.array([p.jam_result.z_J for p in ps])
    row = [ln.split() for ln in out.splitlines() if ln.split()[:1] == ["disk"]]
    assert len(row) == 1
    shape, alpha, n, ok, failed, phi, phi_sem, z, z_sem, *protocol = row[0]
    assert (alpha, n, ok, failed) == ("1", "24", "2", "0")
    assert "vtol=1e-12" in protocol
    assert float(phi) == pytest.approx(phis.mean(), abs=5e-7)
    assert float(phi_sem) == pytest.approx(phis.std(ddof=1) / np.sqrt(2), abs=5e-7)
    assert float(z) == pytest.approx(zs.mean(), abs=5e-5)
    assert float(z_sem) == pytest.approx(zs.std(ddof=1) / np.sqrt(2), abs=5e-5)


def test_info_never_averages_jams_of_different_protocols(tmp_path, capsys):
    """Two vtols for the same shape, alpha and N are two ensembles: two rows, each its own mean."""
    path = tmp_path / "two.h5"
    for vtol in ("1e-12", "1e-10"):
        assert main(["jam", "--shape", "disk", "-n", "24", "--seeds", "1-2", "--vtol", vtol, "-o", str(path),
                     "--quiet"]) == 0
    capsys.readouterr()
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    rows = [ln.split() for ln in out.splitlines() if ln.split()[:1] == ["disk"]]
    assert len(rows) == 2
    by_vtol = {next(t for t in r[9:] if t.startswith("vtol=")): r for r in rows}
    assert set(by_vtol) == {"vtol=1e-12", "vtol=1e-10"}
    with pyjam.ensemble.Store(path) as st:
        for tag, row in by_vtol.items():
            phis = [r.values["phi_J"] for r in st.records(kind="jam") if f"vtol={r.params['vtol']:g}" == tag]
            assert row[3] == "2" and float(row[5]) == pytest.approx(np.mean(phis), abs=5e-7)


def test_info_prints_packings_of_a_packing_file(disk_file, tmp_path, capsys):
    path = tmp_path / "plain.h5"
    ps = pyjam.load(disk_file)
    pyjam.save(path, ps)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "2 packing(s)" in out
    for k, p in enumerate(ps):
        assert f"[{k}] disk" in out
        assert f"phi_J={p.jam_result.phi_J:.7f}" in out
        assert f"z_J={p.jam_result.z_J:.4f}" in out
        assert f"seed={k + 1}" in out


def test_missing_and_foreign_files(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope.h5")]) == 2
    assert "error" in capsys.readouterr().err
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all" * 100)
    assert main(["info", str(junk)]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["show", str(junk), "-o", str(tmp_path / "x.png")]) == 2
    assert "error" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_info_into_a_closed_pipe_ends_quietly(tmp_path):
    big = tmp_path / "many.h5"              # ~130 kB of `pyjam info` lines: more than a pipe holds
    pyjam.save(big, [pyjam.random_packing("disk", 1.0, 24, 0.5, 0)] * 1200, history=False)
    r = subprocess.run(f"'{sys.executable}' -m pyjam info '{big}' | head -1", shell=True,
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.stdout == f"{big}: 1200 packing(s)\n"
    assert "Traceback" not in r.stderr and "BrokenPipeError" not in r.stderr, r.stderr
