"""pyjam.figures.study: the study grids and the read-only queries of a store."""

import math

import numpy as np
import pytest

import pyjam
from pyjam import ensemble as ens
from pyjam import figures as F


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A tiny shear study and one response ladder in one store."""
    path = tmp_path_factory.mktemp("fig") / "s.h5"
    spec = F.ShearSpec(n_ellipse=12, n_dimer=12, seeds=(1, 2), alphas=(1.0, 1.5), dphis=(1e-2,), gamma_max=0.004,
                       chunk_steps=2)
    tasks = F.shear_study(spec)
    jams = [t for t in tasks if t.kind == "jam"]
    tasks += ens.ladder_tasks(jams, [1e-3, 1e-2])
    s = ens.run(tasks, path, executor="serial")
    assert s.failed == 0
    return path, spec, jams


def test_jam_table_against_the_stored_values(study):
    path, spec, jams = study
    with ens.Store(path) as s:
        rows = F.jam_table(s)
        phi = {(r.params["shape"], r.params["seed"]): r.values["phi_J"] for r in s.records(kind="jam")}
    assert [(r["shape"], r["alpha"], r["count"], r["seeds"]) for r in rows] == \
        [("dimer", 1.5, 2, [1, 2]), ("disk", 1.0, 2, [1, 2]), ("ellipse", 1.5, 2, [1, 2])]
    for r in rows:
        vals = [phi[(r["shape"], 1)], phi[(r["shape"], 2)]]
        assert r["phi_J_mean"] == pytest.approx(np.mean(vals), rel=1e-15)
        assert r["phi_J_sem"] == pytest.approx(np.std(vals, ddof=1) / math.sqrt(2), rel=1e-12)
        assert r["z_iso"] == (4.0 if r["shape"] == "disk" else 6.0) and 0 < r["Nc_over_Nc_iso_mean"] <= 1.01
    with ens.Store(path) as s:
        assert [r["shape"] for r in F.jam_table(s, shape="disk")] == ["disk"]


def test_ladder_rows_and_shear_runs_carry_their_labels(study):
    path, spec, _ = study
    with ens.Store(path) as s:
        rows = F.ladder_rows(s, dphis=[1e-3, 1e-2])
        runs, counts = F.shear_runs(s, spec)
        only = F.shear_runs(s, spec, shape="dimer")[0]
        other = F.shear_runs(s, spec.replace(gamma_max=0.5))[0]
    assert len(rows) == 12 and {r["dphi"] for r in rows} == {1e-3, 1e-2}
    assert all(r["dz"] == r["z"] - r["z_J"] for r in rows)
    assert counts == {"ok": 6, "failed": 0, "unfinished": 0} and other == {}
    assert sorted(runs) == [("dimer", 1.5, 12, 1e-2), ("disk", 1.0, 12, 1e-2), ("ellipse", 1.5, 12, 1e-2)]
    assert list(only) == [("dimer", 1.5, 12, 1e-2)]
    for (shape, alpha, n, dphi), rs in runs.items():
        assert [r.seed for r in rs] == [1, 2]
        assert all(r.complete and (r.shape, r.alpha, r.n) == (shape, alpha, n) for r in rs)
        assert all(r.dphi == pytest.approx(dphi, rel=1e-6) for r in rs)
    assert [a for a, _ in F.by_alpha(runs, "dimer", 1e-2)] == [1.0, 1.5]      # disks belong to both families


def test_shear_runs_of_the_default_method_leave_explicit_methods_out(study, tmp_path):
    """A spec without a method selects the runs made with the shape's default, not e.g. fig9's CG runs."""
    import shutil
    path, spec, _ = study
    copy = tmp_path / "s.h5"
    shutil.copyfile(path, copy)
    with ens.Store(copy) as s:
        comp = [r.key for r in s.records(kind="ladder") if r.params["dphis"] == [1e-2]
                and s.labels(r)["shape"] == "dimer"]
    cg = ens.shear_tasks([f"{k}/rung_000" for k in comp], **dict(spec.shear_params(), method="cg"))
    assert ens.run(cg, copy, executor="serial").done == 2
    with ens.Store(copy) as s:
        default, counts = F.shear_runs(s, spec)
        explicit, _ = F.shear_runs(s, spec.replace(method="cg"))
    assert counts["ok"] == 6 and sum(map(len, default.values())) == 6
    assert list(explicit) == [("dimer", 1.5, 12, 1e-2)] and all(r.params["method"] == "cg"
                                                                for r in explicit[("dimer", 1.5, 12, 1e-2)])
    assert all(r.params["method"] == "fire" for r in default[("dimer", 1.5, 12, 1e-2)])   # the dimers' default


def test_sheared_onset_is_a_task_function(study):
    path, spec, _ = study
    with ens.Store(path) as s:
        shear = next(s.records(kind="shear", status="ok"))
        final = shear.packing("final")
    out = F.sheared_onset(final, seed=1)
    q = pyjam.jam(final.shape, final.alpha, final.n, 1, packing=final, phi0=final.packing_fraction())
    assert out["phi_J"] == q.jam_result.phi_J and out["strain"] == final.strain


def test_a_failed_ladder_keeps_its_rungs_before_the_failure(cli_response_store):
    store, _ = cli_response_store
    with ens.Store(store) as s:
        rows = F.ladder_rows(s, dphis=[1e-3, 1e-2])
        assert next(s.records(kind="ladder", status="failed")).values["converged"][0] == False  # noqa: E712
    assert rows and all(not r["valid"] and not r["ladder_ok"] for r in rows)
    dphis, seeds, M = F.seed_matrix(rows, "dimer", 1.5, "G")
    assert np.isnan(M).all()
    table = F.response_fit_table(rows, "G", (1e-3, 1e-2), n_boot=5)
    assert table[0]["lost_rungs"] == M.size and table[0]["n_points"] == 0


def test_jams_of_different_protocols_are_never_averaged_together(tmp_path):
    path = tmp_path / "p.h5"
    tasks = ens.jam_tasks("disk", [1.0], 12, "0-1") + ens.jam_tasks("disk", [1.0], 12, "0-2", vtol=1e-10)
    assert ens.run(tasks, path, executor="serial").failed == 0
    with ens.Store(path) as s:
        rows = F.jam_table(s)
        by_vtol = {}
        for r in s.records(kind="jam"):
            by_vtol.setdefault(r.params["vtol"], []).append(r.values["phi_J"])
    assert [(r["protocol"], r["count"]) for r in rows] == [("method=fire vtol=1e-10", 3), ("method=fire vtol=1e-12", 2)]
    for r, vtol in zip(rows, (1e-10, 1e-12)):
        assert r["phi_J_mean"] == pytest.approx(np.mean(by_vtol[vtol]), rel=1e-15)
    md = F.onset_markdown(rows)
    assert "| protocol |" in md and "| disk | 1 | 12 | method=fire vtol=1e-10 | 3 | 0 |" in md
    assert "protocol" not in F.onset_markdown(rows[:1])


def test_contact_change_is_exactly_zero_for_equal_contact_numbers():
    """z and z_J are multiples of 2/N' computed along different paths: round-off is not a contact."""
    n_prime = 480
    z_j = 2 * 1341 / n_prime
    z_same = (1341 * 2.0) / n_prime * (1 + 2e-16)          # the same contact count, another rounding
    assert F.contact_change(z_same, z_j) == 0.0
    assert F.contact_change(z_j + 2 / n_prime, z_j) == pytest.approx(2 / n_prime, rel=1e-12)
    assert F.contact_change(z_j - 2 / n_prime, z_j) == pytest.approx(-2 / n_prime, rel=1e-12)


def _old_keyed_study(spec):
    """The tasks of a shear study as stores made before 2026-12 keyed them: the parameters as given, not
    resolved (jams with vtol only, ladders with dphis and keep_packings, runs with what the grid was given,
    the relaxation options under their old name ``minimize``)."""
    out = []
    for seed in spec.seeds:
        jam = ens.Task("jam", {"shape": "ellipse", "alpha": 1.5, "n": spec.n_ellipse, "seed": seed, "vtol": 1e-12})
        comp = ens.Task("ladder", {"dphis": [spec.dphis[0]], "keep_packings": True}, jam.key)
        run = ens.Task("shear", {"dgamma": spec.dgamma, "gamma_max": spec.gamma_max, "ftol": spec.ftol,
                                 "chunk_steps": spec.chunk_steps, "love": False, "minimize": {}},
                       comp.key + "/rung_000")
        out += [jam, comp, run]
    return out


def test_a_store_keyed_the_old_way_is_read_like_a_new_one(tmp_path):
    """Keys are now made from resolved parameters, so the tasks of an older store have other keys than the same
    tasks made today (a grid run on it computes them again, under the new keys). Its records still list and
    load, the figures read them like new ones, and a computation stored under both keys counts once."""
    spec = F.ShearSpec(n_ellipse=12, n_dimer=12, seeds=(1, 2), alphas=(1.5,), dphis=(0.1,), gamma_max=0.004)
    old, new = _old_keyed_study(spec), F.shear_study(spec, shapes=("ellipse",))
    assert not {t.key for t in new} & {t.key for t in old}
    store = tmp_path / "old.h5"
    assert ens.run(old, store, executor="serial").done == 6
    with ens.Store(store) as s:                             # the old store alone: listed, loaded, read
        assert not s.damaged and len(s) == 6
        runs, counts = F.shear_runs(s, spec)
        rows = F.jam_table(s)
        assert all(r.packing().n == 12 for r in s.records(kind="jam"))
    assert counts["ok"] == 2 and [r.seed for r in runs[("ellipse", 1.5, 12, 0.1)]] == [1, 2]
    assert [(r["protocol"], r["count"]) for r in rows] == [("method=fire vtol=1e-12", 2)]
    assert ens.run(new, store, executor="serial").done == 6  # the same grid today: computed again, new keys
    with ens.Store(store) as s:
        both, counts = F.shear_runs(s, spec)
        rows_both = F.jam_table(s)
        assert len(list(s.records(kind="shear", status="ok"))) == 4
    assert counts["ok"] == 2 and [r.seed for r in both[("ellipse", 1.5, 12, 0.1)]] == [1, 2]
    assert [(r["protocol"], r["count"], r["seeds"]) for r in rows_both] == [("method=fire vtol=1e-12", 2, [1, 2])]
    assert rows_both[0]["phi_J_mean"] == rows[0]["phi_J_mean"]   # the same computations: the same numbers
    for a, b in zip(runs[("ellipse", 1.5, 12, 0.1)], both[("ellipse", 1.5, 12, 0.1)]):
        assert a.steps["sigma_xy"].tobytes() == b.steps["sigma_xy"].tobytes()


def test_ladder_rows_count_a_ladder_stored_under_two_keys_once(tmp_path):
    jams = ens.jam_tasks("disk", [1.0], 12, "0-1")
    old_jam = ens.Task("jam", {"shape": "disk", "alpha": 1.0, "n": 12, "seed": 0, "vtol": 1e-12})
    old = [old_jam, ens.Task("ladder", {"dphis": [1e-3, 1e-2]}, old_jam.key)]
    store = tmp_path / "l.h5"
    ens.run(jams + ens.ladder_tasks(jams, [1e-3, 1e-2]) + old, store, executor="serial")
    with ens.Store(store) as s:
        rows = F.ladder_rows(s, dphis=[1e-3, 1e-2])
        assert len(list(s.records(kind="ladder"))) == 3
        assert F.resolved(s.record(old[1].key)) == ens.resolve_params("ladder", {"dphis": [1e-3, 1e-2]})
    assert sorted((r["seed"], r["dphi"]) for r in rows) == [(0, 1e-3), (0, 1e-2), (1, 1e-3), (1, 1e-2)]
