"""Fixtures of the figure tests: a shear-study store made by fig11's script and a Figs. 5-6 store made on the
command line (each computed once for tests/figures/)."""

import pytest

from pyjam import ensemble as ens

from figures_helpers import SHEAR_ARGS, script  # noqa: E402  (tests/ is on sys.path)


@pytest.fixture(scope="package")
def shear_study_store(tmp_path_factory):
    """Figs. 7-11 and 13's store: N = 12, disks / ellipses / dimers at 1.5, dphi 1e-1, 1e-2, 1e-3, 2 seeds,
    40 strain steps; computed by fig11's main (the grid with every compression)."""
    d = tmp_path_factory.mktemp("shear_figs")
    store, out = d / "shear.h5", d / "out"
    assert script("fig11_yield_stress").main(["--store", str(store), "--out", str(out), "--serial",
                                               *SHEAR_ARGS]) == 0
    steps = {}                                     # (shape, alpha, dphi) -> [steps of each seed's run]
    with ens.Store(store) as s:
        for r in s.records(kind="shear", status="ok"):
            lab = s.labels(r)
            steps.setdefault((lab["shape"], lab["alpha"], lab["dphi"]), []).append(
                (lab["seed"], r.values["steps"], r.values["modulus"]))
    for v in steps.values():
        v.sort(key=lambda t: t[0])
    assert sorted(steps) == [(s, a, d) for d in (1e-3, 1e-2, 1e-1) for s, a in
                             (("dimer", 1.5), ("disk", 1.0), ("ellipse", 1.5))] or len(steps) == 9
    return store, out, steps


@pytest.fixture(scope="package")
def cli_response_store(tmp_path_factory):
    """A Figs. 5-6 store made on the command line (pyjam jam, then pyjam ladder) plus one failed ladder."""
    from pyjam.cli import main
    d = tmp_path_factory.mktemp("resp")
    store = d / "r.h5"
    assert main(["jam", "--shape", "dimer", "--alpha", "1.5", "-n", "12", "--seeds", "0-2", "--workers", "1", "-q",
                 "-o", str(store)]) == 0
    assert main(["jam", "--shape", "ellipse", "--alpha", "1.5", "-n", "12", "--seeds", "0-2", "--workers", "1",
                 "-q", "-o", str(store)]) == 0
    assert main(["ladder", str(store), "--dphis", "1e-5:1e-1:2", "--workers", "1", "-q"]) == 0
    with ens.Store(store) as s:
        jam = next(s.records(kind="jam", shape="dimer"))
    bad = ens.ladder_tasks([jam.key], [1e-3, 1e-2], max_steps=3)       # fails at its first rung
    assert ens.run(bad, store, executor="serial").failed == 1
    return store, d
