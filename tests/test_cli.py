"""Tests of the ``pyjam`` command line, run in-process through ``pyjam.cli.main``.

(The no-argument default, 120 ellipses at alpha = 1.5, takes seconds and is not run.)
"""

import io as _io
import re
import subprocess
import sys

import numpy as np
import pytest

import pyjam
from pyjam.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_main(argv):
    """main(argv) with stdout and stderr captured: (rc, stdout, stderr)."""
    mp = pytest.MonkeyPatch()
    out, err = _io.StringIO(), _io.StringIO()
    mp.setattr(sys, "stdout", out)
    mp.setattr(sys, "stderr", err)
    try:
        rc = main(argv)
    finally:
        mp.undo()
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def jam_file(tmp_path_factory):
    """`pyjam jam --shape disk -n 24 --seed 1 --count 2 -o FILE --quiet`: (path, rc, stdout, stderr)."""
    path = tmp_path_factory.mktemp("cli") / "disks.h5"
    rc, out, err = run_main(["jam", "--shape", "disk", "-n", "24", "--seed", "1", "--count", "2",
                             "-o", str(path), "--quiet"])
    return path, rc, out, err


@pytest.fixture(scope="module")
def disk_file(tmp_path_factory):
    """The same with an explicit ``--alpha 1`` (input for the ``info`` and ``show`` tests)."""
    path = tmp_path_factory.mktemp("cli") / "disks-a1.h5"
    rc, out, err = run_main(["jam", "--shape", "disk", "--alpha", "1", "-n", "24", "--seed", "1", "--count", "2",
                             "-o", str(path), "--quiet"])
    assert rc == 0, out + err
    return path


def test_jam_writes_file_and_reports(jam_file):
    path, rc, out, err = jam_file
    assert rc == 0, out + err
    assert err == ""  # --quiet: no progress bar
    lines = [ln for ln in out.splitlines() if ln.startswith("seed ")]
    assert [ln.split(":")[0] for ln in lines] == ["seed 1", "seed 2"]
    for ln in lines:
        assert "phi_J = " in ln and "z_J = " in ln
        assert "NOT CONVERGED" not in ln
    assert "mean over 2" in out
    assert f"wrote {path}" in out
    ps = pyjam.load(path)
    assert len(ps) == 2
    for seed, (p, ln) in enumerate(zip(ps, lines), start=1):
        assert p.shape == "disk" and p.n == 24
        assert p.jam_result.seed == seed and p.jam_result.converged is True
        phi = float(re.search(r"phi_J = ([0-9.]+)", ln).group(1))
        z = float(re.search(r"z_J = ([0-9.]+)", ln).group(1))
        assert phi == pytest.approx(p.jam_result.phi_J, abs=5e-8)
        assert z == pytest.approx(p.jam_result.z_J, abs=5e-5)
        # the printed isostatic comparison matches the stored counts
        assert f"N_c = {p.jam_result.n_contacts} (isostatic {p.jam_result.n_contacts_iso})" in ln
    # the CLI runs the library protocol: same packing as jam() with the same seed
    direct = pyjam.jam("disk", 1.0, 24, 1, 1e-12)
    np.testing.assert_array_equal(direct.positions, ps[0].positions)


def test_jam_with_explicit_alpha(disk_file):
    ps = pyjam.load(disk_file)
    assert len(ps) == 2
    assert [p.jam_result.seed for p in ps] == [1, 2]
    assert all(p.jam_result.converged and p.shape == "disk" and p.n == 24 for p in ps)


def test_info_prints_packings(disk_file, capsys):
    path = disk_file
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "2 packing(s)" in out
    ps = pyjam.load(path)
    for k, p in enumerate(ps):
        assert f"[{k}] disk" in out
        assert f"phi_J={p.jam_result.phi_J:.7f}" in out
        assert f"z_J={p.jam_result.z_J:.4f}" in out
        assert f"seed={k + 1}" in out


def test_show_writes_png(disk_file, tmp_path, capsys):
    path = disk_file
    png = tmp_path / "out.png"
    assert main(["show", str(path), "-o", str(png), "--contacts", "--index", "1", "--dpi", "40"]) == 0
    assert f"wrote {png}" in capsys.readouterr().out
    data = png.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 1000


@pytest.mark.parametrize("argv, match", [
    (["jam", "--shape", "ellipse", "--alpha", "0.5", "-n", "24", "--quiet"], "alpha"),
    (["jam", "-n", "25", "--quiet"], "divisible by 3"),
    (["jam", "--shape", "disk", "--alpha", "1", "-n", "25", "--quiet"], "divisible by 3"),
    (["jam", "--shape", "dimer", "--alpha", "2.5", "-n", "24", "--quiet"], "alpha"),
    (["jam", "--shape", "disk", "--alpha", "1", "-n", "24", "--vtol", "-1", "--quiet"], "vtol"),
])
def test_bad_input_exit_code_2(argv, match, tmp_path, capsys):
    out_file = tmp_path / "never.h5"
    rc = main(argv + ["-o", str(out_file)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "error" in err and re.search(match, err)
    assert not out_file.exists()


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


def test_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["jam", "--shape", "square"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_version_subprocess():
    r = subprocess.run([sys.executable, "-P", "-m", "pyjam", "--version"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"pyjam {pyjam.__version__}"
