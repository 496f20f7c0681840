"""pyjam.figures.stats: the averages, errors and fits of the figure scripts on synthetic data."""

import math
import types

import numpy as np
import pytest

from pyjam import figures as F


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


def _closed_form_line(x, y, w):
    """The weighted least-squares line written out (the formula figures used before numpy.polyfit)."""
    W = np.sum(w)
    xm, ym = np.sum(w * x) / W, np.sum(w * y) / W
    sxx = np.sum(w * (x - xm) ** 2)
    b = np.sum(w * (x - xm) * (y - ym)) / sxx
    a = ym - b * xm
    s2 = np.sum(w * (y - a - b * x) ** 2) / (len(x) - 2)
    return b, a, math.sqrt(s2 / sxx), math.sqrt(s2 * (1 / W + xm ** 2 / sxx))


def test_weighted_line_is_the_weighted_least_squares_formula():
    """numpy.polyfit(w=sqrt(w), cov=True) gives the closed-form weighted line and its scaled errors."""
    rng = np.random.default_rng(11)
    for n in (3, 5, 12):
        x, y, w = rng.normal(size=n), rng.normal(size=n), rng.uniform(0.1, 10, n)
        assert F.weighted_line(x, y, w) == pytest.approx(_closed_form_line(x, y, w), rel=1e-10, abs=1e-12)
    b, a, se_b, se_a = F.weighted_line([0.0, 1.0], [1.0, 3.0], [1.0, 4.0])      # two points: the line, no error
    assert (b, a) == pytest.approx((2.0, 1.0)) and math.isnan(se_b) and math.isnan(se_a)


def _resampled_spread(dphis, M, window, n_boot, seed):
    """A bootstrap over seeds written out: the spread (ddof 1) of beta over resamples of the rows of M."""
    rng = np.random.default_rng(seed)
    betas = []
    for _ in range(n_boot):
        f = F.power_fit(dphis, M[rng.integers(0, M.shape[0], M.shape[0])], window, n_boot=0)
        if f is not None:
            betas.append(f["beta"])
    return float(np.std(betas, ddof=1))


def test_the_bootstrap_resamples_the_seeds():
    """power_fit's error (scipy.stats.bootstrap over the seeds) is the spread of the fit over resampled seeds:
    it agrees with an independent loop within the bootstrap's own statistical error (an estimated standard
    deviation from B resamples has a relative error of about 1 / sqrt(2 B): 2.2 % each at B = 1000)."""
    rng = np.random.default_rng(5)
    dphis = np.logspace(-4, -1, 7)
    M = 0.3 * dphis ** 0.8 * np.exp(rng.normal(0, 0.3, (20, dphis.size)) + rng.normal(0, 0.2, (20, 1)))
    f = F.power_fit(dphis, M, (1e-4, 1e-1), n_boot=1000, seed=1)
    loop = _resampled_spread(dphis, M, (1e-4, 1e-1), 1000, seed=2)
    assert f["n_boot"] == 1000 and f["beta_boot"] == pytest.approx(loop, rel=0.12)     # 4 combined errors
    np.testing.assert_equal(F.power_fit(dphis, M, (1e-4, 1e-1), n_boot=1000, seed=1), f)   # a seed fixes it
    other = F.power_fit(dphis, M, (1e-4, 1e-1), n_boot=1000, seed=3)
    assert other["beta_boot"] != f["beta_boot"] and other["beta_boot"] == pytest.approx(f["beta_boot"], rel=0.12)


def test_resamples_without_a_fit_are_left_out():
    """One seed carries the positive mean: resamples without it have no fit (negative means) and do not count,
    about (4/5)^5 = 33 % of them."""
    dphis = np.array([1e-3, 1e-2, 1e-1])
    M = np.vstack([dphis ** 0.5 * [1.0, 1.1, 0.9]] + [-0.01 * dphis * k for k in (1, 2, 3, 4)])
    f = F.power_fit(dphis, M, (1e-3, 1e-1), n_boot=400, seed=4)
    assert f is not None and 200 < f["n_boot"] < 340 and np.isfinite(f["beta_boot"])
    one = F.power_fit(dphis, M[:1], (1e-3, 1e-1), n_boot=50)                           # one seed: no spread
    assert one["n_boot"] == 0 and math.isnan(one["beta_boot"])
