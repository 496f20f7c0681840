"""pyjam.figures: the averages, errors and fits of the figure scripts on synthetic data, and reading a store."""
import csv
import importlib.util
import math
import pathlib
import types
import warnings

import numpy as np
import pytest

import pyjam
from pyjam import ensemble as ens
from pyjam import figures as F


# -- means and standard errors ----------------------------------------------------------------------

def test_mean_sem_of_known_numbers():
    m, sem, sd, n = F.mean_sem([1.0, 2.0, 3.0, 4.0, None, float("nan")])
    assert (m, n) == (2.5, 4)
    assert sd == pytest.approx(math.sqrt(5 / 3), rel=1e-15) and sem == pytest.approx(sd / 2, rel=1e-15)
    assert F.mean_sem([7.0])[:2] == (7.0, F.mean_sem([7.0])[1]) and math.isnan(F.mean_sem([7.0])[1])
    assert F.mean_sem([])[3] == 0 and math.isnan(F.mean_sem([])[0])


def test_standard_error_is_calibrated():
    """Over many synthetic ensembles the sem is the spread of the means (and +-2 sem covers ~95 %)."""
    rng = np.random.default_rng(3)
    means, sems = [], []
    for _ in range(2000):
        m, s, _, _ = F.mean_sem(rng.normal(1.0, 0.3, 10))
        means.append(m)
        sems.append(s)
    assert np.std(means) == pytest.approx(0.3 / math.sqrt(10), rel=0.05)
    assert np.mean(sems) == pytest.approx(0.3 / math.sqrt(10), rel=0.05)
    cover = np.mean(np.abs(np.array(means) - 1.0) < 2 * np.array(sems))
    assert 0.90 < cover < 0.97                     # t distribution with 9 dof: 92.3 %


def _run(gamma, sigma, jammed=None, **extra):
    """An object with the ShearRun attributes the averages read."""
    jammed = np.ones(len(gamma), bool) if jammed is None else np.asarray(jammed)
    steps = {"gamma": np.asarray(gamma), "sigma_xy": np.asarray(sigma), "jammed": jammed, **extra}
    return types.SimpleNamespace(gamma=steps["gamma"], jammed=jammed, steps=steps)


def test_mean_curve_step_by_step_and_jammed_only():
    g = np.linspace(0, 1, 5)
    a = _run(g, [0.0, 1.0, 2.0, 3.0, 4.0])
    b = _run(g, [0.0, 3.0, 4.0, 5.0, 6.0], jammed=[True, True, False, True, True])
    c = _run(g[:4], [0.0, 2.0, 6.0, 7.0])                       # shorter: the curves are cut to it
    gam, mean, sem, cnt = F.mean_curve([a, b, c])
    assert np.array_equal(gam, g[:4]) and np.allclose(mean, [0, 2, 4, 5]) and list(cnt) == [3, 3, 3, 3]
    assert sem[1] == pytest.approx(1 / math.sqrt(3)) and sem[0] == 0
    _, mean, sem, cnt = F.mean_curve([a, b, c], jammed_only=True)
    assert list(cnt) == [3, 3, 2, 3] and mean[2] == 4.0 and sem[2] == pytest.approx(math.sqrt(8) / math.sqrt(2))
    _, mean, sem, cnt = F.mean_curve([a])
    assert np.allclose(mean, [0, 1, 2, 3, 4]) and np.isnan(sem).all()


def test_ensemble_yield_stress_on_plateaus_of_known_height():
    """Runs whose stress rises to plateaus of heights h_k: Sigma^y is their mean, the error their sem."""
    rng = np.random.default_rng(5)
    g = np.arange(501) * 1e-3
    heights = [1.0, 1.2, 0.9, 1.1]
    runs = [_run(g, h * (1 - np.exp(-g / 0.02)) + rng.normal(0, 1e-4, g.size)) for h in heights]
    y = F.ensemble_yield_stress(runs)
    assert y["runs"] == 4 and y["skipped"] == 0 and y["plateau"] == 4
    assert y["value"] == pytest.approx(np.mean(heights), abs=1e-4)
    assert y["stderr"] == pytest.approx(np.std(heights, ddof=1) / 2, rel=1e-2)
    assert y["within"] < 1e-4
    unjammed = _run(g, np.zeros_like(g), jammed=np.zeros(g.size, bool))
    assert F.ensemble_yield_stress(runs + [unjammed])["skipped"] == 1


# -- seed matrices and power-law fits ---------------------------------------------------------------

def test_seed_matrix_keeps_valid_rungs_only():
    rows = [{"shape": "ellipse", "alpha": 1.5, "seed": s, "dphi": d, "G": s * d, "valid": not (s == 2 and d == 0.1)}
            for s in (1, 2) for d in (0.01, 0.1)]
    dphis, seeds, M = F.seed_matrix(rows, "ellipse", 1.5, "G")
    assert list(dphis) == [0.01, 0.1] and seeds == [1, 2]
    assert M[0].tolist() == [0.01, 0.1] and M[1, 0] == 0.02 and np.isnan(M[1, 1])
    mean, sem, cnt = F.column_stats(M)
    assert mean.tolist() == [0.015, 0.1] and list(cnt) == [2, 1] and np.isnan(sem[1])


def test_weighted_line_recovers_an_exact_line_and_its_errors():
    x = np.linspace(0, 1, 8)
    b, a, se_b, se_a = F.weighted_line(x, 2.0 - 3.0 * x, np.ones(8))
    assert (b, a) == pytest.approx((-3.0, 2.0), abs=1e-13) and se_b < 1e-12
    rng = np.random.default_rng(1)
    slopes, errs = [], []
    for _ in range(500):
        b, _, se, _ = F.weighted_line(x, 2.0 - 3.0 * x + rng.normal(0, 0.1, 8), np.full(8, 100.0))
        slopes.append(b)
        errs.append(se)
    assert np.std(slopes) == pytest.approx(np.mean(errs), rel=0.1)         # the LSQ error is the real spread


def test_power_fit_recovers_exponent_and_amplitude():
    """<Q> = A dphi^beta with multiplicative noise per seed: beta, A and their bootstrap errors."""
    rng = np.random.default_rng(7)
    dphis = np.logspace(-5, -1, 9)
    beta, amp = 0.5, 0.3
    M = amp * dphis ** beta * np.exp(rng.normal(0, 0.1, (40, dphis.size)))
    f = F.power_fit(dphis, M, (1e-4, 1e-2), beta_fixed=1.0, n_boot=200)
    assert f["n_points"] == 5 and f["n_boot"] == 200
    assert abs(f["beta"] - beta) < 3 * f["beta_boot"] and f["beta_boot"] < 0.02
    assert abs(math.exp(f["log_amp"]) - amp) < 3 * amp * f["log_amp_boot"] + 0.01 * amp
    assert f["beta_boot"] == pytest.approx(f["beta_se"], rel=1.0)           # same order
    # at a fixed exponent the amplitude is the weighted mean of log Q - beta log dphi
    g = F.power_fit(dphis, np.tile(2.0 * dphis, (3, 1)), (1e-5, 1e-1), beta_fixed=1.0, n_boot=10)
    assert g["beta"] == pytest.approx(1.0, abs=1e-12) and math.exp(g["log_amp_fixed"]) == pytest.approx(2.0)
    # too few positive points: no fit
    assert F.power_fit(dphis, -M, (1e-4, 1e-2)) is None


def test_response_fit_table_and_amplitude_law_on_synthetic_rows():
    """Ellipses with G = 0.6 (alpha-1)^-0.44 dphi exactly: the table finds beta = 1, the paper's amplitudes,
    and the amplitude law its exponent 0.44; lost rungs are counted."""
    spec = F.ResponseSpec(48, 48, 3, (1.1, 1.5, 2.0), (), dphi=(1e-4, 1e-2, 2))
    rows = []
    for _, alpha, n in F.series(spec):
        for seed in (1, 2, 3):
            for d in spec.dphis():
                rows.append({"shape": "ellipse", "alpha": alpha, "n": n, "seed": seed, "dphi": d,
                             "G": 0.6 * (alpha - 1) ** -0.44 * d, "valid": not (seed == 3 and d == spec.dphis()[-1])})
    assert F.series_of(rows) == F.series(spec)
    table = F.response_fit_table(rows, "G", (1e-4, 1e-2), n_boot=20)
    assert [r["alpha"] for r in table] == [1.1, 1.5, 2.0]
    for r in table:
        assert r["beta"] == pytest.approx(1.0, abs=1e-12) and r["lost_rungs"] == 1 and r["frac_negative"] == 0
        assert r["amp_at_paper_beta"] == pytest.approx(r["amp_paper"], rel=1e-12)
    law = F.amplitude_law(table, 0.44)
    assert law["exponent"] == pytest.approx(0.44, abs=1e-10) and law["prefactor"] == pytest.approx(0.6, rel=1e-10)
    assert all(r["collapse"] == pytest.approx(0.6, rel=1e-12) for r in table)


def test_thin_and_csv(tmp_path):
    a, b = F.thin(np.arange(12), np.arange(12.0) / 2, every=5)
    assert a.tolist() == [0, 5, 10] and b.tolist() == [0.0, 2.5, 5.0]
    path = F.write_csv(tmp_path / "x.csv", ["shape", "v", "k"], [("disk", 1 / 3, 2), {"shape": "dimer", "v": 2.0}])
    assert path.read_text().splitlines() == ["shape,v,k", "disk,0.333333,2", "dimer,2,"]


# -- reading a store -----------------------------------------------------------------------------------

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


# -- every figure script on a tiny store (their figure functions, CSV and markdown outputs) ------------
#
# The scripts are loaded from examples/ by path (they are not a package and none imports another). The
# numbers they write are checked against values read straight from the store's task records.

EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"
SHEAR_ARGS = ["--n-ellipse", "12", "--n-dimer", "12", "--seeds", "2", "--alphas", "1,1.5", "--gamma-max", "0.04",
              "-q"]


def _script(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def shear_study_store(tmp_path_factory):
    """Figs. 7-11 and 13's store: N = 12, disks / ellipses / dimers at 1.5, dphi 1e-1, 1e-2, 1e-3, 2 seeds,
    40 strain steps; computed by fig11's main (the grid with every compression)."""
    d = tmp_path_factory.mktemp("shear_figs")
    store, out = d / "shear.h5", d / "out"
    assert _script("fig11_yield_stress").main(["--store", str(store), "--out", str(out), "--serial",
                                               *SHEAR_ARGS]) == 0
    steps = {}                                     # (shape, alpha, dphi) -> [steps of each seed's run]
    with ens.Store(store) as s:
        for r in s.records(kind="shear", status="ok"):
            lab = s.labels(r)
            steps.setdefault((lab["shape"], lab["alpha"], lab["dphi"]), []).append(
                (lab["seed"], r.values["steps"], r.values["summary"]["modulus"]))
    for v in steps.values():
        v.sort(key=lambda t: t[0])
    assert sorted(steps) == [(s, a, d) for d in (1e-3, 1e-2, 1e-1) for s, a in
                             (("dimer", 1.5), ("disk", 1.0), ("ellipse", 1.5))] or len(steps) == 9
    return store, out, steps


def _run_plot_only(name, store, out, *extra):
    return _script(name).main(["--store", str(store), "--out", str(out), "--plot-only", *SHEAR_ARGS, *extra])


def test_fig11_yield_stress_is_the_mean_of_the_runs_plateaus(shear_study_store):
    from pyjam.measure import yield_stress
    store, out, steps = shear_study_store
    rows = _csv(out / "fig11_yield_stress.csv")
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
    assert _run_plot_only("fig7_stress_strain", store, out) == 0
    rows = _csv(out / "fig7_stress_strain.csv")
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
    assert _run_plot_only(name, store, plain) == 0
    assert _run_plot_only(name, store, tagged, "--tag", "N480") == 0
    assert not (tagged / f"{stem}.csv").exists()
    assert (tagged / f"{stem}_N480.csv").read_text() == (plain / f"{stem}.csv").read_text()
    assert any(p.name.endswith("_N480.png") for p in tagged.iterdir())
    assert not any(p.suffix == ".png" and not p.stem.endswith("_N480") for p in tagged.iterdir())


def test_fig8_reports_the_runs_modulus_and_scales_by_the_yield_stress(shear_study_store):
    store, out, steps = shear_study_store
    assert _run_plot_only("fig8_scaled_stress_strain", store, out) == 0
    rows = {(r["shape"], float(r["alpha"])): r for r in _csv(out / "fig8_g_int.csv")}
    for (shape, alpha), r in rows.items():
        runs = steps[(shape, alpha, 0.1)]
        assert float(r["G"]) == pytest.approx(np.mean([g for *_, g in runs]), rel=1e-5)
    fig11 = {(r["shape"], float(r["alpha"])): float(r["sigma_y"]) for r in _csv(out / "fig11_yield_stress.csv")
             if float(r["dphi"]) == 0.1}
    for key, r in rows.items():                         # the same Sigma^y as Fig. 11 at this compression
        assert float(r["sigma_y"]) == pytest.approx(fig11[key], rel=1e-5)
        assert np.isfinite(float(r["G_int_over_G_mean_curve"])) == (float(r["sigma_y"]) > 0)


def test_fig9_unjammed_fraction_and_fig9_finite_size(shear_study_store):
    store, out, steps = shear_study_store
    assert _run_plot_only("fig9_stress_strain_near_jamming", store, out) == 0
    for r in _csv(out / "fig9_stress_strain.csv"):
        runs = steps[(r["shape"], float(r["alpha"]), 1e-3)]
        k = int(round(float(r["gamma"]) / 1e-3))
        assert float(r["unjammed_fraction"]) == pytest.approx(1 - np.mean([st["jammed"][k] for _, st, _ in runs]))
    assert _script("fig9_finite_size").main(["--store", str(store), "--out", str(out), "--plot-only", "--sizes", "12",
                                             *SHEAR_ARGS]) == 0
    [row] = _csv(out / "fig9_finite_size.csv")
    runs = steps[("dimer", 1.5, 1e-3)]
    assert (int(row["n"]), int(row["runs"])) == (12, 2)
    jam = np.mean([st["jammed"].astype(float) for _, st, _ in runs], axis=0)
    assert float(row["unjammed_fraction_all"]) == pytest.approx(1 - jam.mean(), rel=1e-5, abs=1e-12)
    assert int(row["runs_ever_unjammed"]) == sum(bool((~st["jammed"]).any()) for _, st, _ in runs)


def test_fig10_contact_changes_and_fig13_stresses(shear_study_store):
    store, out, steps = shear_study_store
    assert _script("fig10_contact_changes").main(["--store", str(store), "--out", str(out), "--plot-only",
                                                  "--dphi", "0.01", *SHEAR_ARGS]) == 0
    rows = _csv(out / "fig10_contact_changes.csv")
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
    assert _run_plot_only("fig13_love_virial", store, out) == 0
    rows = _csv(out / "fig13_love_virial.csv")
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
    rows = _script("fig1_onset").main(["--store", str(store), "--out", str(tmp_path), "--plot-only", "--tag", "t",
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
    packings = _script("fig4_snapshots").main(["--store", str(tmp_path / "j.h5"), "--out", str(tmp_path), "--n", "12",
                                               "--serial", "-q"])
    assert [p.shape for p in packings] == ["dimer", "ellipse"]
    with ens.Store(tmp_path / "j.h5") as s:
        stored = {r.params["shape"]: r.values["phi_J"] for r in s.records(kind="jam")}
    assert [p.jam_result.phi_J for p in packings] == [stored["dimer"], stored["ellipse"]]
    again = _script("fig4_snapshots").main(["--store", str(tmp_path / "j.h5"), "--out", str(tmp_path), "--n", "12",
                                            "--plot-only"])
    assert [p.positions.tobytes() for p in again] == [p.positions.tobytes() for p in packings]


@pytest.fixture(scope="module")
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


RESP_ARGS = ["--n-ellipse", "12", "--n-dimer", "12", "--seeds", "3", "--alphas-ellipse", "1.5", "--alphas-dimer",
             "1.5", "--bootstrap", "20", "-q"]


def test_fig5_fig6_scripts_share_the_command_lines_tasks(cli_response_store, capsys):
    """The scripts' grid has the keys of `pyjam jam` + `pyjam ladder`: running fig5 on that store computes nothing."""
    store, d = cli_response_store
    capsys.readouterr()
    _script("fig5_shear_modulus").main(["--store", str(store), "--out", str(d), "--serial", *RESP_ARGS])
    assert "fig5/6 ladders: 0 task(s) run, 12 already in" in capsys.readouterr().out


@pytest.mark.parametrize("name, quantity, stem", [("fig5_shear_modulus", "G", "fig5"),
                                                  ("fig6_contact_number", "dz", "fig6")])
def test_fig5_fig6_means_slopes_and_fits_from_the_stored_rungs(cli_response_store, name, quantity, stem):
    store, d = cli_response_store
    fits = _script(name).main(["--store", str(store), "--out", str(d), "--plot-only", "--tag", "t",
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
    means = {(r["shape"], f"{float(r['dphi']):.5g}"): r for r in _csv(d / f"{stem}_means_t.csv")}
    for shape, by_dphi in M.items():
        for dphi, vals in by_dphi.items():
            row = means[(shape, f"{dphi:.5g}")]
            assert int(row["count"]) == len(vals)
            assert float(row["mean"]) == pytest.approx(np.mean(vals), rel=1e-5, abs=1e-12)
    for row in _csv(d / f"{stem}_slopes_t.csv"):                       # adjacent rungs, from the means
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
    fits = _script("fig5_shear_modulus").main([*args, "--min-seeds", "3"])
    assert sorted((f["shape"], f["seeds"]) for f in fits) == [("dimer", 3), ("ellipse", 3)]
    with pytest.raises(SystemExit, match="holds no ladder"):
        _script("fig5_shear_modulus").main([*args, "--min-seeds", "4"])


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


def test_local_slopes_of_a_broken_power_law():
    x = np.logspace(-4, 0, 9)
    y = np.where(x < 1e-2, x ** 0.5, 1e-1 * (x / 1e-2))                  # slope 1/2, then 1
    sem = 0.1 * y
    lo, hi, b, e = F.local_slopes(x, y, sem)
    assert np.allclose(b, [0.5] * 4 + [1.0] * 4, atol=1e-12) and np.array_equal(lo, x[:-1])
    assert np.allclose(e, math.sqrt(2) * 0.1 / math.log(10 ** 0.5))
    y2 = y.copy()
    y2[3] = -1.0                                                           # non-positive means are skipped
    assert len(F.local_slopes(x, y2)[2]) == 6
    lo, hi, b, _ = F.local_slopes(x, y, step=2)
    assert np.allclose(b[:3], 0.5) and np.allclose(b[-3:], 1.0) and np.array_equal(hi, x[2:])


def test_jams_of_different_protocols_are_never_averaged_together(tmp_path):
    path = tmp_path / "p.h5"
    tasks = ens.jam_tasks("disk", [1.0], 12, "0-1") + ens.jam_tasks("disk", [1.0], 12, "0-2", vtol=1e-10)
    assert ens.run(tasks, path, executor="serial").failed == 0
    with ens.Store(path) as s:
        rows = F.jam_table(s)
        by_vtol = {}
        for r in s.records(kind="jam"):
            by_vtol.setdefault(r.params["vtol"], []).append(r.values["phi_J"])
    assert [(r["protocol"], r["count"]) for r in rows] == [("vtol=1e-10", 3), ("vtol=1e-12", 2)]
    for r, vtol in zip(rows, (1e-10, 1e-12)):
        assert r["phi_J_mean"] == pytest.approx(np.mean(by_vtol[vtol]), rel=1e-15)
    md = F.onset_markdown(rows)
    assert "| protocol |" in md and "| disk | 1 | 12 | vtol=1e-10 | 3 | 0 |" in md
    assert "protocol" not in F.onset_markdown(rows[:1])


def test_contact_change_is_exactly_zero_for_equal_contact_numbers():
    """z and z_J are multiples of 2/N' computed along different paths: round-off is not a contact."""
    n_prime = 480
    z_j = 2 * 1341 / n_prime
    z_same = (1341 * 2.0) / n_prime * (1 + 2e-16)          # the same contact count, another rounding
    assert F._contact_change(z_same, z_j) == 0.0
    assert F._contact_change(z_j + 2 / n_prime, z_j) == pytest.approx(2 / n_prime, rel=1e-12)
    assert F._contact_change(z_j - 2 / n_prime, z_j) == pytest.approx(-2 / n_prime, rel=1e-12)


def test_an_empty_panel_says_so_instead_of_an_empty_legend():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2)
    a.plot([0, 1], [0, 1], label="1.5")
    with warnings.catch_warnings():
        warnings.simplefilter("error")                     # matplotlib warns on a legend without labels
        assert isinstance(F.legend_or_note(a, title="alpha"), matplotlib.legend.Legend)
        note = F.legend_or_note(b)
    assert isinstance(note, matplotlib.text.Text) and note.get_text() == "no runs in the store"
    assert b.get_legend() is None
    plt.close(fig)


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
    assert _script("fig7_stress_strain").main(args) == 0
    out = capsys.readouterr().out
    assert "fig7 shear runs: 0 task(s) run, 18 already in" in out
    assert "runs: {'ok': 6, 'failed': 0, 'unfinished': 0}" in out


def test_the_same_run_under_two_keys_counts_once(tmp_path):
    """Runs keyed the old way (jams without their method, love = False spelled out) and the new way are
    the same computations: shear_runs counts each once."""
    spec = F.ShearSpec(n_ellipse=12, n_dimer=12, seeds=(1, 2), alphas=(1.5,), dphis=(0.1,), gamma_max=0.004)
    new = F.shear_study(spec, shapes=("ellipse",))
    old = ens.shear_study_tasks(["ellipse"], [1.5], 12, [1, 2], [0.1], love=False, jam={"vtol": 1e-12},
                                **spec.shear_params())
    assert not {t.key for t in new} & {t.key for t in old}
    store = tmp_path / "two.h5"
    ens.run(new + old, store, executor="serial")
    with ens.Store(store) as s:
        runs, counts = F.shear_runs(s, spec)
        all_shear = list(s.records(kind="shear", status="ok"))
    assert len(all_shear) == 4
    assert counts["ok"] == 2 and [r.seed for r in runs[("ellipse", 1.5, 12, 0.1)]] == [1, 2]
