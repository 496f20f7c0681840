"""``pyjam jam``: packings at jamming onset into a store, run in-process through ``pyjam.cli.main``."""

import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

import pyjam
import pyjam.ensemble
import pyjam.io
from pyjam.cli import main

from cli_helpers import pyjam_subprocess, run_main, sigint_default  # noqa: E402  (tests/ is on sys.path)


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


def test_n_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["jam", "--help"])
    out = capsys.readouterr().out
    assert re.search(r"-n N\s+number of particles", out)


def test_ctrl_c_stops_cleanly_and_the_rerun_resumes(tmp_path):
    cmd = [sys.executable, "-m", "pyjam", "jam", "--shape", "disk", "-n", "48", "--seeds", "0-199",
           "--workers", "2", "-o", "c.h5"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=sigint_default)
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


@pytest.mark.parametrize("argv, match", [
    (["--seeds", "0-1000000000"], "1,000,000,001 seeds, more than MAX_SEEDS"),     # grew to 11.5 GB first
    (["--seed", "0", "--count", "1000000000"], "more than MAX_SEEDS"),
    (["--alpha", "1e9"], r"n = 12 is too small for a periodic box"),               # each was a stored failure, exit 1
    (["--alpha", "1e308"], r"alpha = 1e\+308 is too large"),                       # stored as "cannot convert NaN"
    (["-n", "3"], r"n = 3 is too small for a periodic box"),
    (["--vtol", "1"], "vtol must be in"),
])
def test_bad_values_are_refused_before_anything_runs(argv, match, tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(pyjam.protocol, "jam", lambda *a, **k: started.append(a))     # what a jam task calls
    out_file = tmp_path / "never.h5"
    rc, out, err = run_main(["jam", "-n", "12", *argv, "-o", str(out_file), "--serial", "-q"])
    assert rc == 2 and re.search(match, err), err
    assert "Traceback" not in err and started == [] and not out_file.exists()


def test_a_single_packing_summary_says_it_has_no_error_bar(tmp_path):
    rc, out, err = run_main(["jam", "--shape", "disk", "-n", "12", "-o", str(tmp_path / "one.h5"), "--serial", "-q"])
    assert rc == 0, err
    line = next(ln for ln in out.splitlines() if ln.startswith("disk alpha=1 N=12: mean over 1"))
    assert "nan" not in line and line.count("(one packing: no error bar)") == 2
    rc, out, err = run_main(["info", str(tmp_path / "one.h5")])
    row = next(ln.split() for ln in out.splitlines() if ln.split()[:1] == ["disk"])
    assert rc == 0 and "nan" not in out and row[6] == "-" and row[8] == "-"          # the two sem columns


def test_an_unreachable_dask_scheduler_is_refused_at_once_and_leaves_no_store(tmp_path):
    """A refused port took 30 s before the error (Dask retries), and the failed connection left an empty store."""
    pytest.importorskip("dask.distributed")
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rc, out, err = run_main(["jam", "--shape", "disk", "-n", "12", "--dask", f"tcp://127.0.0.1:{port}", "-q",
                             "-o", str(tmp_path / "d.h5")])
    assert rc == 2 and "connection refused" in err and "Traceback" not in err
    assert os.listdir(tmp_path) == []


def test_dask_wait_is_checked(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["jam", "--dask-wait", "-5", "-o", str(tmp_path / "x.h5")])
    assert exc.value.code == 2
