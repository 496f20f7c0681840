"""Every figure script (examples/fig*.py) on tiny stores: their figure functions, CSV and markdown outputs.

The scripts are loaded from examples/ by path (they are not a package and none imports another). The numbers
they write are checked against values read straight from the store's task records.
"""

import math

import numpy as np
import pytest

from pyjam import ensemble as ens
from pyjam import figures as F

from figures_helpers import RESP_ARGS, SHEAR_ARGS, csv_rows, run_plot_only, script  # noqa: E402


def test_fig11_yield_stress_is_the_mean_of_the_runs_plateaus(shear_study_store):
    from pyjam.measure import yield_stress
    store, out, steps = shear_study_store
    rows = csv_rows(out / "fig11_yield_stress.csv")
    assert len(rows) == 9
    for row in rows:
        runs = steps[(row["shape"], float(row["alpha"]), float(row["dphi"]))]
        assert int(row["runs"]) == len(runs) == 2
        ys = [yield_stress(st["gamma"], st["sigma_xy"], st["jammed"]).value for _, st, _ in runs
              if st["jammed"][len(st["jammed"]) // 2:].sum() >= 16]
        if len(ys) == 2:
            assert float(row["sigma_y"]) == pytest.approx(np.mean(ys), rel=1e-5)
            assert float(row["sigma_y_sem"]) == pytest.approx(np.std(ys, ddof=1) / math.sqrt(2), rel=1e-4)
        t = np.concatenate([np.asarray(st["wall_time"], dtype=float) for _, st, _ in runs])
        t = t[np.isfinite(t)]                     # the cost of the point: the relaxations' own clock, step by step
        assert t.size == sum(len(st["gamma"]) for _, st, _ in runs) and (t > 0).all()   # the start too
        assert float(row["cpu_hours"]) == pytest.approx(t.sum() / 3600, rel=1e-5)
        assert float(row["s_per_step_median"]) == pytest.approx(np.median(t), rel=1e-5)
    big = [float(r["sigma_y"]) for r in rows if float(r["dphi"]) == 0.1]
    assert all(np.isfinite(big))                # at dphi = 0.1 every state stays jammed (the sign is noise at N = 12)
    assert sum(len(steps[k]) == 2 for k in steps) == 9


def test_fig7_mean_curves_are_seed_means(shear_study_store):
    store, out, steps = shear_study_store
    assert run_plot_only("fig7_stress_strain", store, out) == 0
    rows = csv_rows(out / "fig7_stress_strain.csv")
    assert {(r["shape"], float(r["alpha"])) for r in rows} == {("disk", 1.0), ("ellipse", 1.5), ("dimer", 1.5)}
    for r in rows:
        runs = steps[(r["shape"], float(r["alpha"]), 0.1)]
        k = int(round(float(r["gamma"]) / 1e-3))
        vals = [st["sigma_xy"][k] for _, st, _ in runs]
        assert float(r["sigma_xy_mean"]) == pytest.approx(np.mean(vals), rel=1e-5, abs=1e-12)
        assert float(r["sigma_xy_sem"]) == pytest.approx(np.std(vals, ddof=1) / math.sqrt(2), rel=1e-4, abs=1e-12)


@pytest.mark.parametrize("name, stem", [("fig7_stress_strain", "fig7_stress_strain"),
                                         ("fig8_scaled_stress_strain", "fig8_g_int"),
                                         ("fig9_stress_strain_near_jamming", "fig9_stress_strain"),
                                         ("fig11_yield_stress", "fig11_yield_stress"),
                                         ("fig13_love_virial", "fig13_love_virial")])
def test_shear_scripts_name_their_files_with_the_tag(shear_study_store, tmp_path, name, stem):
    """``--tag N480`` writes ``STEM_N480.csv`` / ``.png`` with the same rows as the untagged call."""
    store, _, _ = shear_study_store
    plain, tagged = tmp_path / "plain", tmp_path / "tagged"
    assert run_plot_only(name, store, plain) == 0
    assert run_plot_only(name, store, tagged, "--tag", "N480") == 0
    assert not (tagged / f"{stem}.csv").exists()
    assert (tagged / f"{stem}_N480.csv").read_text() == (plain / f"{stem}.csv").read_text()
    assert any(p.name.endswith("_N480.png") for p in tagged.iterdir())
    assert not any(p.suffix == ".png" and not p.stem.endswith("_N480") for p in tagged.iterdir())


def test_fig8_reports_the_runs_modulus_and_scales_by_the_yield_stress(shear_study_store):
    store, out, steps = shear_study_store
    assert run_plot_only("fig8_scaled_stress_strain", store, out) == 0
    rows = {(r["shape"], float(r["alpha"])): r for r in csv_rows(out / "fig8_g_int.csv")}
    for (shape, alpha), r in rows.items():
        runs = steps[(shape, alpha, 0.1)]
        assert float(r["G"]) == pytest.approx(np.mean([g for *_, g in runs]), rel=1e-5)
    fig11 = {(r["shape"], float(r["alpha"])): float(r["sigma_y"]) for r in csv_rows(out / "fig11_yield_stress.csv")
             if float(r["dphi"]) == 0.1}
    for key, r in rows.items():                         # the same Sigma^y as Fig. 11 at this compression
        assert float(r["sigma_y"]) == pytest.approx(fig11[key], rel=1e-5)
        assert np.isfinite(float(r["G_int_over_G_mean_curve"])) == (float(r["sigma_y"]) > 0)


def test_fig9_unjammed_fraction_and_fig9_finite_size(shear_study_store):
    store, out, steps = shear_study_store
    assert run_plot_only("fig9_stress_strain_near_jamming", store, out) == 0
    for r in csv_rows(out / "fig9_stress_strain.csv"):
        runs = steps[(r["shape"], float(r["alpha"]), 1e-3)]
        k = int(round(float(r["gamma"]) / 1e-3))
        assert float(r["unjammed_fraction"]) == pytest.approx(1 - np.mean([st["jammed"][k] for _, st, _ in runs]))
    assert script("fig9_finite_size").main(["--store", str(store), "--out", str(out), "--plot-only", "--sizes", "12",
                                             *SHEAR_ARGS]) == 0
    [row] = csv_rows(out / "fig9_finite_size.csv")
    runs = steps[("dimer", 1.5, 1e-3)]
    assert (int(row["n"]), int(row["runs"])) == (12, 2)
    jam = np.mean([st["jammed"].astype(float) for _, st, _ in runs], axis=0)
    assert float(row["unjammed_fraction_all"]) == pytest.approx(1 - jam.mean(), rel=1e-5, abs=1e-12)
    assert int(row["runs_ever_unjammed"]) == sum(bool((~st["jammed"]).any()) for _, st, _ in runs)


def test_fig10_contact_changes_and_fig13_stresses(shear_study_store):
    store, out, steps = shear_study_store
    assert script("fig10_contact_changes").main(["--store", str(store), "--out", str(out), "--plot-only",
                                                  "--dphi", "0.01", *SHEAR_ARGS]) == 0
    rows = csv_rows(out / "fig10_contact_changes.csv")
    assert rows
    for r in rows:
        runs = steps[(r["shape"], float(r["alpha"]), 1e-2)]
        k = int(round(float(r["gamma"]) / 1e-3))
        jammed = [st["f_r"][k] for _, st, _ in runs if st["jammed"][k]]        # f_r over jammed states only
        if jammed:
            assert float(r["f_r_pair"]) == pytest.approx(np.mean(jammed), abs=1e-6)
        else:
            assert math.isnan(float(r["f_r_pair"]))
        assert float(r["nematic_S"]) == pytest.approx(np.mean([st["nematic"][k] for _, st, _ in runs]), rel=1e-5)
    assert run_plot_only("fig13_love_virial", store, out) == 0
    rows = csv_rows(out / "fig13_love_virial.csv")
    runs = steps[("dimer", 1.5, 1e-3)]
    assert rows and {r["alpha"] for r in rows} == {"1.5"}
    for r in rows:
        k = int(round(float(r["gamma"]) / 1e-3))
        v, lv, m = (float(r[c]) for c in ("sigma_xy_virial", "sigma_xy_love", "sigma_xy_monomer_pairs"))
        assert lv == pytest.approx(v, rel=1e-5, abs=1e-12)                        # Love = virial (shared points)
        jammed = [st["sigma_xy_monomer"][k] for _, st, _ in runs if st["jammed"][k]]     # jammed states only
        assert m == pytest.approx(np.mean(jammed), rel=1e-5, abs=1e-12) if jammed else math.isnan(m)


def test_fig1_table_and_reference_differences(shear_study_store, tmp_path):
    """fig1 --plot-only on any store with jam tasks: the markdown table holds mean +- sem per shape and alpha,
    and --compare gives (ours - ref) / sqrt(sem^2 + sem_ref^2)."""
    store, _, _ = shear_study_store
    with ens.Store(store) as s:
        phi = {}
        for r in s.records(kind="jam", status="ok"):
            phi.setdefault(r.params["shape"], []).append(r.values["phi_J"])
    ref = tmp_path / "ref.csv"
    ref.write_text("shape,alpha,phi_J,phi_J_sem,z_J\nellipse,1.5,0.85,0.001,5.0\ndisk,1,0.80,,\n")
    rows = script("fig1_onset").main(["--store", str(store), "--out", str(tmp_path), "--plot-only", "--tag", "t",
                                       "--compare", str(ref), "-q"])
    assert {r["shape"] for r in rows} == {"disk", "ellipse", "dimer"}
    md = (tmp_path / "fig1_onset_t.md").read_text().splitlines()
    table = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[1:-1]] for ln in md if ln.startswith("| ")
             and not ln.startswith("| shape")}
    for shape in ("disk", "ellipse", "dimer"):
        m, sem = np.mean(phi[shape]), np.std(phi[shape], ddof=1) / math.sqrt(len(phi[shape]))
        assert table[shape][3] == str(len(phi[shape]))
        assert table[shape][5] == f"{m:.5f} ± {sem:.5f}"
    m, sem = np.mean(phi["ellipse"]), np.std(phi["ellipse"], ddof=1) / math.sqrt(2)
    assert table["ellipse"][8] == f"{(m - 0.85) / math.hypot(sem, 0.001):+.1f}"
    m, sem = np.mean(phi["disk"]), np.std(phi["disk"], ddof=1) / math.sqrt(2)
    assert table["disk"][8] == f"{(m - 0.80) / sem:+.1f}"                # no reference error: ours alone
    assert table["dimer"][7:] == ["-", "-", "-", "-"]
    assert (tmp_path / "fig1_onset_t.png").stat().st_size > 10_000


def test_fig4_snapshots_from_its_store(tmp_path):
    packings = script("fig4_snapshots").main(["--store", str(tmp_path / "j.h5"), "--out", str(tmp_path), "--n", "12",
                                               "--serial", "-q"])
    assert [p.shape for p in packings] == ["dimer", "ellipse"]
    with ens.Store(tmp_path / "j.h5") as s:
        stored = {r.params["shape"]: r.values["phi_J"] for r in s.records(kind="jam")}
    assert [p.jam_result.phi_J for p in packings] == [stored["dimer"], stored["ellipse"]]
    again = script("fig4_snapshots").main(["--store", str(tmp_path / "j.h5"), "--out", str(tmp_path), "--n", "12",
                                            "--plot-only"])
    assert [p.positions.tobytes() for p in again] == [p.positions.tobytes() for p in packings]


def test_fig5_fig6_scripts_share_the_command_lines_tasks(cli_response_store, capsys):
    """The scripts' grid has the keys of `pyjam jam` + `pyjam ladder`: running fig5 on that store computes nothing."""
    store, d = cli_response_store
    capsys.readouterr()
    script("fig5_shear_modulus").main(["--store", str(store), "--out", str(d), "--serial", *RESP_ARGS])
    assert "fig5/6 ladders: 0 task(s) run, 12 already in" in capsys.readouterr().out


@pytest.mark.parametrize("name, quantity, stem", [("fig5_shear_modulus", "G", "fig5"),
                                                  ("fig6_contact_number", "dz", "fig6")])
def test_fig5_fig6_means_slopes_and_fits_from_the_stored_rungs(cli_response_store, name, quantity, stem):
    store, d = cli_response_store
    fits = script(name).main(["--store", str(store), "--out", str(d), "--plot-only", "--tag", "t",
                               "--fit", "1e-3,1e-1", *RESP_ARGS])
    M = {}                                                  # (shape, seed) -> {dphi: value}, valid rungs only
    with ens.Store(store) as s:
        for r in s.records(kind="ladder", status="ok"):
            src = s.record(r.source)
            v, good = r.values, True
            for k, dphi in enumerate(v["dphi"]):
                good = good and bool(v["jammed"][k]) and bool(v["converged"][k])
                if good:
                    q = v["G"][k] if quantity == "G" else v["z"][k] - src.values["z_J"]
                    M.setdefault(src.params["shape"], {}).setdefault(float(dphi), []).append(float(q))
    means = {(r["shape"], f"{float(r['dphi']):.5g}"): r for r in csv_rows(d / f"{stem}_means_t.csv")}
    for shape, by_dphi in M.items():
        for dphi, vals in by_dphi.items():
            row = means[(shape, f"{dphi:.5g}")]
            assert int(row["count"]) == len(vals)
            assert float(row["mean"]) == pytest.approx(np.mean(vals), rel=1e-5, abs=1e-12)
    for row in csv_rows(d / f"{stem}_slopes_t.csv"):                       # adjacent rungs, from the means
        exact = {f"{d_:.5g}": np.mean(v) for d_, v in M[row["shape"]].items()}
        lo, hi = (exact[f"{float(row[c]):.5g}"] for c in ("dphi_lo", "dphi_hi"))
        assert float(row["slope"]) == pytest.approx(math.log(hi / lo) / math.log(float(row["dphi_hi"]) /
                                                                          float(row["dphi_lo"])), rel=1e-4)
    for f in fits:                                                     # an independent weighted fit (numpy)
        vals = M[f["shape"]]
        x = np.array(sorted(d_ for d_ in vals if 1e-3 * (1 - 1e-9) <= d_ <= 1e-1 * (1 + 1e-9)))
        mean = np.array([np.mean(vals[d_]) for d_ in x])
        sem = np.array([np.std(vals[d_], ddof=1) / math.sqrt(len(vals[d_])) if len(vals[d_]) > 1 else np.nan
                        for d_ in x])
        keep = mean > 0
        rel = sem[keep] / mean[keep]
        rel = np.where(np.isfinite(rel) & (rel > 0), rel, np.nanmedian(rel))
        beta, lna = np.polyfit(np.log(x[keep]), np.log(mean[keep]), 1, w=1 / np.maximum(rel, F.REL_FLOOR))
        assert f["n_points"] == keep.sum() and f["beta"] == pytest.approx(beta, rel=1e-9)
        assert f["amp"] == pytest.approx(math.exp(lna), rel=1e-9)
    md = (d / f"{stem}_fits_t.md").read_text()
    assert md.count("| dimer | 1.5 |") == 1 and md.count("| ellipse | 1.5 |") == 1
    assert (d / f"{stem}_{'shear_modulus' if stem == 'fig5' else 'contact_number'}_t.png").stat().st_size > 10_000


def test_plot_only_leaves_out_series_with_too_few_seeds(cli_response_store):
    """--min-seeds: a series of fewer seeds than asked (e.g. one seed of an extra alpha) is not plotted or fitted."""
    store, d = cli_response_store
    args = ["--store", str(store), "--out", str(d), "--plot-only", "--tag", "m", "--bootstrap", "5", "-q"]
    fits = script("fig5_shear_modulus").main([*args, "--min-seeds", "3"])
    assert sorted((f["shape"], f["seeds"]) for f in fits) == [("dimer", 3), ("ellipse", 3)]
    with pytest.raises(SystemExit, match="holds no ladder"):
        script("fig5_shear_modulus").main([*args, "--min-seeds", "4"])


def test_shear_scripts_share_the_command_lines_tasks(tmp_path, capsys):
    """`pyjam jam` + `pyjam shear` (--love for dimers) make the tasks of the shear scripts: fig7 on that
    store computes nothing and plots the command line's runs."""
    from pyjam.cli import main
    store = tmp_path / "s.h5"
    for shape, alpha in (("disk", "1"), ("ellipse", "1.5"), ("dimer", "1.5")):
        assert main(["jam", "--shape", shape, "--alpha", alpha, "-n", "12", "--seeds", "1-2", "--serial", "-q",
                     "-o", str(store)]) == 0
        assert main(["shear", str(store), "--shape", shape, "--dphi", "0.1", "--gamma-max", "0.004", "--serial",
                     "-q", *(["--love"] if shape == "dimer" else [])]) == 0
    capsys.readouterr()
    args = ["--store", str(store), "--out", str(tmp_path), "--serial", "--n-ellipse", "12", "--n-dimer", "12",
            "--seeds", "2", "--alphas", "1,1.5", "--gamma-max", "0.004", "-q"]
    assert script("fig7_stress_strain").main(args) == 0
    out = capsys.readouterr().out
    assert "fig7 shear runs: 0 task(s) run, 18 already in" in out
    assert "runs: {'ok': 6, 'failed': 0, 'unfinished': 0}" in out
