"""``pyjam ladder`` and ``pyjam shear``: tasks on the jam packings of a store."""

import re

import numpy as np
import pytest

import pyjam.ensemble
from pyjam.cli import main

from cli_helpers import run_main  # noqa: E402  (tests/ is on sys.path)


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


@pytest.fixture
def store(disk_file, tmp_path):
    """A copy of the two-disk-packing store of `pyjam jam` (so that a test may write to it)."""
    import shutil
    path = tmp_path / "s.h5"
    shutil.copyfile(disk_file, path)
    return path


def _tasks(path):
    with pyjam.ensemble.Store(path) as s:
        return sorted((r.kind, r.status) for r in s.records())


@pytest.mark.parametrize("argv, match", [
    (["ladder", "--dphis", "1e-7:1e-1:1000000000"], "6,000,000,001 values, more than MAX_VALUES"),   # MemoryError
    (["ladder", "--dphis", "1e-3", "--ftol", "0"], "ftol must be positive"),          # were stored failures, exit 1
    (["ladder", "--dphis", "1e-3", "--ftol=-1"], "ftol must be positive"),
    (["ladder", "--dphis", "1e-3", "--ftol", "-1"], "ftol must be positive"),          # also without '='
    (["ladder", "--dphis", "1e9"], r"dphis must be in \(0, 1\)"),
    (["ladder", "--dphis", "0.5"], r"--dphis: phi_J \+ dphi = 1\.3\d* for the densest source"),
    (["ladder", "--dphis", "-1e-3"], r"dphis must be in \(0, 1\)"),                   # was "expected one argument"
    (["shear", "--dphi", "1e9"], r"dphis must be in \(0, 1\)"),
    (["shear", "--dphi", "-1e-3"], "dphi must be >= 0"),
    (["shear", "--method", "bogus"], "method must be one of"),
    (["shear", "--dgamma", "0.5", "--gamma-max", "0.1"], "less than half a step"),
    (["shear", "--gamma-max", "1e9"], "MAX_SHEAR_STEPS"),
    (["shear", "--dgamma", "1e-12"], "MAX_SHEAR_STEPS"),
    (["shear", "--dgamma", "-1e-3", "--gamma-max", "-1"], "gamma_max must be positive"),
])
def test_bad_values_exit_2_and_store_nothing(store, argv, match):
    before = _tasks(store)
    rc, out, err = run_main([argv[0], str(store), *argv[1:], "--serial", "-q"])
    assert rc == 2 and re.search(match, err), (rc, out, err)
    assert "Traceback" not in err and "expected one argument" not in err
    assert _tasks(store) == before == [("jam", "ok"), ("jam", "ok")]


def test_a_negative_strain_step_needs_no_equals_sign(store):
    rc, out, err = run_main(["shear", str(store), "--dphi", "1e-2", "--dgamma", "-1e-3", "--gamma-max", "0.002",
                             "--serial", "-q"])
    assert rc == 0, err
    with pyjam.ensemble.Store(store) as s:
        assert {r.params["dgamma"] for r in s.records(kind="shear")} == {-1e-3}


def test_shear_states_its_default_compression(store, capsys):
    with pytest.raises(SystemExit):
        main(["shear", "--help"])
    assert "(default 0: shear the onset packings as stored, at phi_J;" in " ".join(capsys.readouterr().out.split())
    rc, out, err = run_main(["shear", str(store), "--gamma-max", "0.002", "--serial", "-q"])
    assert rc == 0, err
    assert out.count("at dphi 0 (the onset packing): 2 steps") == 2
