"""The ``pyjam`` command line as a whole: the parser, help, version and exit codes."""

import os

import pytest

import pyjam
import pyjam.ensemble
import pyjam.io
from pyjam.cli import main

from cli_helpers import pyjam_subprocess, run_main  # noqa: E402  (tests/ is on sys.path)


def test_argparse_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["jam", "--shape", "square"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_version_subprocess(tmp_path):
    r = pyjam_subprocess(["--version"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"pyjam {pyjam.__version__}"


def test_bare_pyjam_prints_help_and_runs_nothing(monkeypatch, tmp_path):
    """It used to run a full default jam (120 ellipses) into a new file of the current directory."""
    started = []
    monkeypatch.setattr(pyjam.protocol, "jam", lambda *a, **k: started.append(a))
    monkeypatch.chdir(tmp_path)
    rc, out, err = run_main([])
    assert rc == 0 and out.startswith("usage: pyjam") and "{jam,ladder,shear,info,show,export,random}" in out
    assert started == [] and os.listdir(tmp_path) == []


def test_the_dask_help_points_to_the_slurm_recipe(capsys):
    for cmd in ("jam", "ladder", "shear"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "see docs/ensembles.md for SLURM" in text and "file-format.md" not in text


def test_negative_numbers_are_values(tmp_path):
    """argparse takes `-1e-3` for an option unless written `--opt=-1e-3`; every command accepts it now."""
    from pyjam.cli import build_parser
    ap = build_parser()
    assert ap.parse_args(["shear", "s.h5", "--dphi", "-1e-3"]).dphi == "-1e-3"
    assert ap.parse_args(["ladder", "s.h5", "--ftol", "-1", "--dphis", "-.5E+2"]).dphis == "-.5E+2"
    assert ap.parse_args(["random", "--phi", "-0.5"]).phi == -0.5
    with pytest.raises(SystemExit):
        ap.parse_args(["shear", "s.h5", "--dphi", "-x"])                  # not a number: an unknown option
