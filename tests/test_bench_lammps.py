"""The LAMMPS side of benchmarks/bench_lammps.py (issue 17, item 5).

LAMMPS is an optional benchmark dependency (the ``bench`` extra), not part of the ``ci`` extra: the
tests that need it are skipped without it (``pytest.importorskip("lammps")``), i.e. in CI. The first
test runs without LAMMPS: the script must stop with an installation hint when it is missing.
"""
from __future__ import annotations

import importlib.util
import pathlib
import sys

import numpy as np
import pytest

BENCH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "bench_lammps.py"


def _bench():
    if not BENCH.exists():
        pytest.skip("benchmarks/bench_lammps.py is not in this tree")
    spec = importlib.util.spec_from_file_location("bench_lammps", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_missing_lammps_exits_with_an_installation_hint(monkeypatch):
    bench = _bench()
    monkeypatch.setitem(sys.modules, "lammps", None)     # "import lammps" raises ImportError
    with pytest.raises(SystemExit, match=r"pip install .*bench"):
        bench.load_lammps()


def test_harmonic_cut_reproduces_eq1():
    """k = eps / (2 sigma_ij^2) per type pair: LAMMPS's energy and forces equal pyjam's (both mixtures' pairs)."""
    pytest.importorskip("lammps")
    bench = _bench()
    lammps = bench.load_lammps()
    out = bench.check_equivalence(lammps, n=48, seed=3, phi=0.9)
    assert out["pairs"] > 20
    assert out["energy_rel_diff"] <= 1e-12
    assert out["force_rel_diff"] <= 1e-12


def test_lammps_protocol_reaches_the_band_force_balanced():
    """The LAMMPS-driven protocol ends in the band, force-balanced by pyjam's own gradient, and isostatic."""
    pytest.importorskip("lammps")
    bench = _bench()
    lammps = bench.load_lammps()
    opts = bench.jam_options(1e-12)
    r = bench.lammps_jam(lammps, 48, 1, opts)
    assert r["converged"], r["message"]
    assert opts.vtol <= r["v_per_n"] <= 2 * opts.vtol
    assert np.isclose(r["v_per_n_pyjam"], r["v_per_n"], rtol=1e-6)
    assert r["max_force_pyjam"] < opts.verify_ftol() * 1.01
    assert r["isostatic"]
    assert r["evaluations"] > r["iterations"] > 0
    assert 0.78 < r["phi_J"] < 0.88
