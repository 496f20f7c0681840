"""pyjam.figures: the averages, errors and fits of the figure scripts on synthetic data, and reading a store."""
import math
import types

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


def test_sheared_onset_is_a_task_function(study):
    path, spec, _ = study
    with ens.Store(path) as s:
        shear = next(s.records(kind="shear", status="ok"))
        final = shear.packing("final")
    out = F.sheared_onset(final, seed=1)
    q = pyjam.jam(final.shape, final.alpha, final.n, 1, packing=final, phi0=final.packing_fraction())
    assert out["phi_J"] == q.jam_result.phi_J and out["strain"] == final.strain
