"""Tests of the ``pyjam`` command line, run in-process through ``pyjam.cli.main``.

(The no-argument default, 120 ellipses at alpha = 1.5, takes seconds and is not run.)
"""

import io as _io
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

import pyjam
import pyjam.io
import pyjam.ensemble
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
    lines = sorted(ln for ln in out.splitlines() if ln.startswith("seed "))
    assert [ln.split(":")[0] for ln in lines] == ["seed 1", "seed 2"]
    for ln in lines:
        assert "phi_J = " in ln and "z_J = " in ln
        assert "NOT CONVERGED" not in ln
    assert "disk alpha=1 N=24: mean over 2: phi_J = " in out
    assert f"{path}: 2 task(s) run, 0 already stored, 0 failed" in out
    assert pyjam.io.file_kind(path) == "store"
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


def pyjam_subprocess(args, cwd, **kw):
    """``python -m pyjam ARGS`` from a temporary directory (so that the source tree is not on sys.path)."""
    return subprocess.run([sys.executable, "-m", "pyjam", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd, **kw)


def test_version_subprocess(tmp_path):
    r = pyjam_subprocess(["--version"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"pyjam {pyjam.__version__}"


# --------------------------------------------------------------------------------------------------
# Issue 7, defect 5 and issue 9 item 3
# --------------------------------------------------------------------------------------------------
def test_count_zero_is_an_error(tmp_path, capsys):
    out_file = tmp_path / "none.h5"
    with pytest.raises(SystemExit) as exc:
        main(["jam", "--shape", "disk", "-n", "24", "--count", "0", "-o", str(out_file), "-q"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--count must be >= 1" in err and "wrote" not in err
    assert not out_file.exists()


@pytest.mark.parametrize("where, match", [("missing-dir/x.h5", "does not exist"), (".", "is a directory")])
def test_bad_output_path_refused_before_computing(where, match, tmp_path, monkeypatch):
    target = tmp_path / where
    started = []
    monkeypatch.setattr(pyjam.protocol, "jam", lambda *a, **k: started.append(a))     # what a jam task calls
    rc, out, err = run_main(["jam", "-n", "480", "--seeds", "0-9", "-o", str(target), "--serial"])
    assert rc == 2
    assert match in err and str(target) in err
    assert ".part" not in err and "Traceback" not in err and "IsADirectoryError" not in err
    assert started == []                          # before any computing


def test_existing_non_store_file_is_not_overwritten(tmp_path):
    path = tmp_path / "precious.h5"
    path.write_text("not yours")
    for extra in ([], ["--fresh"]):
        rc, out, err = run_main(["jam", "--shape", "disk", "-n", "24", "-o", str(path), "--serial", "-q", *extra])
        assert rc == 2 and "refusing to overwrite" in err
    assert path.read_text() == "not yours"


def test_results_on_stdout_progress_on_stderr_without_escape_codes(tmp_path):
    r = pyjam_subprocess(["jam", "--shape", "disk", "-n", "24", "--seeds", "0-2", "--workers", "2", "-o", "s.h5"],
                         tmp_path)
    assert r.returncode == 0, r.stderr
    results = [ln for ln in r.stdout.splitlines() if ln.startswith("seed ")]
    assert sorted(ln.split(":")[0] for ln in results) == ["seed 0", "seed 1", "seed 2"]
    assert "phi_J" not in r.stderr.replace("phi ", "")        # no result line among the progress lines
    assert "\r" not in r.stderr and "\x1b" not in r.stderr
    progress = r.stderr.splitlines()
    assert progress[0] == "jam disk N=24: 3 task(s), 0 already in the store, 3 to run"
    assert sum(ln.startswith("[") and "ETA" in ln for ln in progress) == 3
    # the same command again resumes: nothing to run
    r2 = pyjam_subprocess(["jam", "--shape", "disk", "-n", "24", "--seeds", "0-2", "-o", "s.h5"], tmp_path)
    assert r2.returncode == 0 and "0 task(s) run, 3 already stored" in r2.stdout
    assert "mean over 3" in r2.stdout


def test_seeds_spec_and_its_errors(tmp_path, capsys):
    path = tmp_path / "s.h5"
    rc, out, err = run_main(["jam", "--shape", "disk", "-n", "24", "--seeds", "3,1", "-o", str(path), "--serial",
                             "-q"])
    assert rc == 0, err
    assert sorted(p.jam_result.seed for p in pyjam.load(path)) == [1, 3]
    rc, out, err = run_main(["jam", "--shape", "disk", "-n", "24", "--seed", "1", "--count", "3", "-o", str(path),
                             "--serial", "-q"])
    assert rc == 0 and "1 task(s) run, 2 already stored" in out       # seeds 1, 2, 3: only 2 is new
    for spec, match in (("5-2", "reversed"), ("a", "'a'"), ("1,1", "repeated"), ("-3", "non-negative")):
        rc, out, err = run_main(["jam", "--shape", "disk", "-n", "24", "--seeds", spec, "-o", str(path), "-q"])
        assert rc == 2 and re.search(match, err), err
    rc, out, err = run_main(["jam", "--seeds", "0-3", "--count", "2", "-o", str(path), "-q"])
    assert rc == 2 and "not both" in err


def test_several_alphas_in_one_store(tmp_path):
    path = tmp_path / "a.h5"
    rc, out, err = run_main(["jam", "--shape", "dimer", "--alpha", "1.2,2", "-n", "24", "--seeds", "0", "-o",
                             str(path), "--serial", "-q"])
    assert rc == 0, err
    assert sorted(ln.split(":")[0] for ln in out.splitlines() if "seed" in ln.split(":")[0]) == \
        ["alpha 1.2 seed 0", "alpha 2 seed 0"]
    assert sorted(p.alpha for p in pyjam.load(path)) == [1.2, 2.0]


def test_ladder_and_shear_commands(disk_file, tmp_path, capsys):
    path = tmp_path / "work.h5"
    import shutil
    shutil.copyfile(disk_file, path)
    rc, out, err = run_main(["ladder", str(path), "--dphis", "1e-4,1e-2", "--serial", "-q"])
    assert rc == 0, err
    assert out.count("ladder of disk alpha=1 N=24 seed=") == 2 and "2 task(s) run" in out
    rc, out, err = run_main(["shear", str(path), "--dphi", "1e-3", "--gamma-max", "0.004", "--dgamma", "1e-3",
                             "--chunk-steps", "3", "--serial", "-q"])
    assert rc == 0, err
    assert out.count("at dphi 0.001: 4 steps") == 2 and "4 task(s) run" in out     # 2 compressions, 2 runs
    from pyjam import ensemble as ens
    with ens.Store(path) as s:
        lad = [r for r in s.records(kind="ladder") if len(r.params["dphis"]) == 2]
        comp = [r for r in s.records(kind="ladder") if r.params["dphis"] == [1e-3]]
        sh = list(s.records(kind="shear"))
        runs = [r.shear_run() for r in sh]
        starts = {r.key: r.packing("rung_000") for r in comp}
    assert len(lad) == 2 and len(comp) == 2 and len(sh) == 2
    assert all(list(r.values["dphi"]) == [1e-4, 1e-2] and r.values["G"].shape == (2,) for r in lad)
    assert all(r.values["stress"].shape == (2, 2, 2) for r in lad)
    # every option the computation used is recorded, defaults included
    assert all(r.values["options"]["ftol"] == 1e-13 and r.values["options"]["max_ratio"] == 2.0 for r in lad)
    for r, run in zip(sh, runs):                 # each run starts from its compressed state, the whole run stored
        assert run.complete and run.gamma.shape == (5,) and run.params["dgamma"] == 1e-3
        assert run.params["method"] == "fire" and run.params["ftol"] == 1e-13 and run.params["p_min"] == 100 * 1e-13
        assert run.dphi == pytest.approx(1e-3, rel=1e-6)
        assert np.array_equal(run.start.positions, starts[r.source.split("/")[0]].positions)
    rc, out, err = run_main(["ladder", str(path), "--dphis", "1e-4,1e-2", "--serial", "-q"])
    assert rc == 0 and "0 task(s) run, 2 already stored" in out
    rc, out, err = run_main(["ladder", str(path), "--dphis", "1e-4,1e-2", "--method", "newton", "--serial", "-q"])
    assert rc == 0 and "2 task(s) run, 0 already stored" in out, err         # another method: other tasks
    with ens.Store(path) as s:
        newton = [r for r in s.records(kind="ladder", method="newton")]
    assert len(newton) == 2 and all(r.values["options"]["method"] == "newton" and r.ok for r in newton)
    rc, out, err = run_main(["ladder", str(tmp_path / "nope.h5")])
    assert rc == 2 and "no such file" in err


def test_n_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["jam", "--help"])
    out = capsys.readouterr().out
    assert re.search(r"-n N\s+number of particles", out)


def test_info_into_a_closed_pipe_ends_quietly(tmp_path):
    big = tmp_path / "many.h5"              # ~130 kB of `pyjam info` lines: more than a pipe holds
    pyjam.save(big, [pyjam.random_packing("disk", 1.0, 24, 0.5, 0)] * 1200, history=False)
    r = subprocess.run(f"'{sys.executable}' -m pyjam info '{big}' | head -1", shell=True,
                       capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.stdout == f"{big}: 1200 packing(s)\n"
    assert "Traceback" not in r.stderr and "BrokenPipeError" not in r.stderr, r.stderr


def _sigint_default():
    """In the child before exec: SIGINT to its default, so Python installs its KeyboardInterrupt handler even
    when the tests run as a background job of a non-interactive shell (which starts them with SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_stops_cleanly_and_the_rerun_resumes(tmp_path):
    cmd = [sys.executable, "-m", "pyjam", "jam", "--shape", "disk", "-n", "48", "--seeds", "0-199",
           "--workers", "2", "-o", "c.h5"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_sigint_default)
    while True:                                  # wait until some results are in
        line = p.stdout.readline()
        assert line, p.stderr.read()
        if line.startswith("seed "):
            break
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "interrupted" in err and "rerun the same command to resume" in err
    n_done = len(pyjam.load(tmp_path / "c.h5"))
    assert 1 <= n_done < 200
    assert not [n for n in os.listdir(tmp_path) if n != "c.h5"]       # no journal, lock or temporary left
