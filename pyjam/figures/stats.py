"""The statistics of the figures: means and standard errors over seeds, mean curves of shear runs, power-law
fits with bootstrap errors, local slopes, and the linear-response tables of Figs. 5 and 6.

Averages over seeds are plain means with standard errors ``std(ddof=1) /
sqrt(count)`` (NaN for fewer than two values). Fits are weighted least squares
(:func:`numpy.polyfit` with weights and its covariance); their errors over
seeds come from :func:`scipy.stats.bootstrap` (resampling the seeds). The
functions take plain arrays, ladder rows (dicts) or objects with ShearRun's
attributes, so that they are tested on synthetic data (``tests/figures/test_stats.py``).
Nothing here reads a store or draws.
"""
from __future__ import annotations

import inspect
import math
import warnings

import numpy as np

from ..measure import combine_runs, yield_stress

__all__ = ["mean_sem", "column_stats", "seed_matrix", "series_of", "mean_curve", "ensemble_yield_stress", "run_cost",
           "weighted_line", "REL_FLOOR", "power_fit", "local_slopes", "in_sigma", "PAPER_RESPONSE", "SCALING_WINDOW",
           "rung_means", "slope_rows", "response_fit_table", "amplitude_law"]


# ==================================================================================================
# Means and standard errors over seeds
# ==================================================================================================
def mean_sem(x):
    """``(mean, sem, std, count)`` of the finite values of ``x`` (NaN where undefined)."""
    x = np.asarray([v for v in x if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(x.mean())
    if n == 1:
        return m, math.nan, math.nan, 1
    s = float(x.std(ddof=1))
    return m, s / math.sqrt(n), s, n


def column_stats(M):
    """Mean, standard error and count over the rows of ``M`` (seeds), column by column, ignoring NaN."""
    M = np.asarray(M, dtype=float)
    cnt = np.sum(np.isfinite(M), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(M, axis=0)
        sd = np.nanstd(M, axis=0, ddof=1)
    sem = np.where(cnt > 1, sd / np.sqrt(np.maximum(cnt, 1)), np.nan)
    return mean, sem, cnt


def seed_matrix(rows, shape, alpha, quantity):
    """``(dphis, seeds, M)`` with ``M[seed, dphi]`` = quantity of the valid rungs (NaN elsewhere)."""
    rs = [r for r in rows if r["shape"] == shape and r["alpha"] == alpha]
    dphis = sorted({r["dphi"] for r in rs})
    seeds = sorted({int(r["seed"]) for r in rs})
    M = np.full((len(seeds), len(dphis)), np.nan)
    for r in rs:
        if r["valid"]:
            M[seeds.index(int(r["seed"])), dphis.index(r["dphi"])] = r[quantity]
    return np.array(dphis), seeds, M


def series_of(rows) -> list:
    """``[(shape, alpha, N)]`` present in ladder rows: disks, ellipses, dimers, each by alpha then N."""
    order = {"disk": 0, "ellipse": 1, "dimer": 2}
    return sorted({(r["shape"], float(r["alpha"]), int(r["n"])) for r in rows},
                  key=lambda t: (order.get(t[0], 3), t[1], t[2]))


def in_sigma(value, sem, ref, ref_sem):
    """(value - ref) / sqrt(sem^2 + ref_sem^2) (ref_sem NaN: sem alone; NaN when undefined)."""
    if not (np.isfinite(value) and np.isfinite(ref) and np.isfinite(sem)):
        return math.nan
    s = math.hypot(sem, ref_sem) if np.isfinite(ref_sem) else sem
    return (value - ref) / s if s > 0 else math.nan


# ==================================================================================================
# Shear runs
# ==================================================================================================
def mean_curve(runs, field="sigma_xy", jammed_only=False):
    """Mean and standard error over runs, step by step: ``(gamma, mean, sem, count)``.

    Runs are cut to the shortest. With ``jammed_only`` the unjammed states are
    left out of each step's average (``count`` says how many remain; NaN where none).
    """
    m = min(len(r.gamma) for r in runs)
    gamma = np.asarray(runs[0].gamma[:m], dtype=float)
    vals = np.stack([np.asarray(r.steps[field][:m], dtype=float) for r in runs])
    if jammed_only:
        vals = np.where(np.stack([np.asarray(r.jammed[:m], dtype=bool) for r in runs]), vals, np.nan)
    mean, sem, count = column_stats(vals)
    return gamma, mean, sem, count


def ensemble_yield_stress(runs, stress="sigma_xy", **kwargs) -> dict:
    """Sigma^y over runs: mean and standard error of the per-run plateau means (:func:`pyjam.measure.yield_stress`).

    Returns ``value``, ``stderr`` (over runs), ``runs`` used, ``plateau`` (how
    many of them had no significant trend in their window), ``skipped`` (runs
    with too few jammed states in the window), ``within`` (mean of the
    per-run batch-means errors).
    """
    ys, skipped = [], 0
    for r in runs:
        try:
            ys.append(yield_stress(r.gamma, r.steps[stress], r.jammed, **kwargs))
        except ValueError:
            skipped += 1
    value, err, n = combine_runs(ys)
    return {"value": value, "stderr": err, "runs": n, "plateau": sum(bool(y.plateau) for y in ys),
            "skipped": skipped, "within": float(np.mean([y.stderr for y in ys])) if ys else math.nan}


def run_cost(runs) -> dict:
    """What a point of a shear study cost: ``cpu_s`` (seconds of one core, summed over the runs) and
    ``s_per_step`` (the median over every record of the runs).

    Uses the ``wall_time`` a :class:`pyjam.ShearRun` records per row: the start's (its relaxation and G)
    and each step's (affine move, relaxation, measurements); NaN entries are ignored. The jam and the
    compression that made the start are not included.
    """
    t = np.concatenate([np.asarray(r.steps["wall_time"], dtype=float) for r in runs]) if runs else np.array([])
    t = t[np.isfinite(t)]
    return {"cpu_s": float(t.sum()), "s_per_step": float(np.median(t)) if t.size else math.nan}


# ==================================================================================================
# Fits
# ==================================================================================================
def weighted_line(x, y, w):
    """Weighted least-squares line ``y = a + b x`` with weights ``w`` (1 / variance): ``(b, a, se_b, se_a)``.

    :func:`numpy.polyfit` with ``w = sqrt(w)`` (it weights residuals, not squared ones) and
    ``cov=True`` (the covariance scaled by chi^2 / (n - 2)); the errors are NaN for two points.
    """
    x, y, w = (np.asarray(v, dtype=float) for v in (x, y, w))
    if len(x) > 2:
        (b, a), cov = np.polyfit(x, y, 1, w=np.sqrt(w), cov=True)
        return float(b), float(a), math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])
    b, a = np.polyfit(x, y, 1, w=np.sqrt(w))
    return float(b), float(a), math.nan, math.nan


#: Smallest relative error a fit weight uses (``w = 1 / max(rel, REL_FLOOR)^2``): a point whose seeds
#: happen to agree (or a single one) cannot take all the weight.
REL_FLOOR = 0.02


def _fit_mean(dphis, M, window, beta_fixed=None, rel_floor=REL_FLOOR):
    mean, sem, cnt = column_stats(M)
    sel = (dphis >= window[0] * (1 - 1e-9)) & (dphis <= window[1] * (1 + 1e-9)) & (mean > 0) & (cnt > 0)
    if sel.sum() < 2:
        return None
    x, y = np.log(dphis[sel]), np.log(mean[sel])
    rel = np.where(np.isfinite(sem[sel]) & (sem[sel] > 0), sem[sel] / mean[sel], np.nan)
    fill = np.nanmedian(rel) if np.any(np.isfinite(rel)) else 1.0
    rel = np.where(np.isfinite(rel), rel, fill)
    w = 1.0 / np.maximum(rel, rel_floor) ** 2
    b, a, se_b, se_a = weighted_line(x, y, w)
    out = {"beta": b, "log_amp": a, "beta_se": se_b, "log_amp_se": se_a, "n_points": int(sel.sum())}
    if beta_fixed is not None:
        out["log_amp_fixed"] = float(np.sum(w * (y - beta_fixed * x)) / np.sum(w))
    return out


def _bootstrap_std(n_rows, statistic, n_boot, seed):
    """Standard deviations (ddof 1) of ``statistic(rows)`` over ``n_boot`` resamples of the rows ``0 .. n_rows - 1``
    with replacement (:func:`scipy.stats.bootstrap`), and how many resamples gave finite values; a
    resample without a fit (``statistic`` NaN) is left out of the spread of that value."""
    from scipy.stats import bootstrap
    k = len(statistic(np.arange(n_rows)))
    if n_boot < 2 or n_rows < 2:
        return np.full(k, math.nan), 0
    rng = np.random.default_rng(seed)
    given = {"rng": rng} if "rng" in inspect.signature(bootstrap).parameters else {"random_state": rng}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")              # the unused percentile interval of resamples without a fit
        res = bootstrap((np.arange(n_rows),), statistic, n_resamples=int(n_boot), vectorized=False,
                        method="percentile", **given)
    dist = np.asarray(res.bootstrap_distribution, dtype=float).reshape(k, -1)
    finite = np.isfinite(dist)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        std = np.where(finite.sum(axis=1) > 1, np.nanstd(dist, axis=1, ddof=1), math.nan)
    return std, int(finite[0].sum())


def power_fit(dphis, M, window, beta_fixed=None, n_boot=500, seed=12345, rel_floor=REL_FLOOR):
    """Fit ``<Q> = A dphi^beta`` to the seed means over ``window``; errors by a bootstrap over seeds.

    ``M[seed, k]`` holds Q at ``dphis[k]`` (NaN: missing). The fit is a
    weighted least-squares line of log <Q> against log dphi through the
    points of the window with a positive mean, weighted by 1 / (relative
    standard error)^2, the relative error floored at ``rel_floor``
    (:data:`REL_FLOOR`). Returns None (fewer than two points) or a dict:
    ``beta``, ``log_amp`` (ln A), their LSQ errors ``beta_se``,
    ``log_amp_se``, ``n_points``; with ``beta_fixed`` also ``log_amp_fixed``
    (ln A at that exponent); the bootstrap standard deviations ``beta_boot``,
    ``log_amp_boot``, ``log_amp_fixed_boot`` over ``n_boot`` resamples of the seeds
    (:func:`scipy.stats.bootstrap`, generator seeded by ``seed``; ``n_boot`` in the result:
    the resamples that had a fit).
    """
    dphis = np.asarray(dphis, dtype=float)
    M = np.asarray(M, dtype=float)
    best = _fit_mean(dphis, M, window, beta_fixed, rel_floor)
    if best is None:
        return None

    def fit(rows):
        f = _fit_mean(dphis, M[rows], window, beta_fixed, rel_floor)
        return np.full(3, math.nan) if f is None else np.array([f["beta"], f["log_amp"],
                                                                f.get("log_amp_fixed", math.nan)])
    std, n_ok = _bootstrap_std(M.shape[0], fit, n_boot, seed)
    best["beta_boot"], best["log_amp_boot"], best["log_amp_fixed_boot"] = (float(v) for v in std)
    best["n_boot"] = n_ok
    return best


def local_slopes(dphis, mean, sem=None, step=1):
    """Local exponents ``d log y / d log dphi`` between adjacent rungs of a mean curve.

    ``step``: between rungs ``k`` and ``k + step`` (1: adjacent rungs; larger
    steps average the noise over a wider range). Only pairs with finite,
    positive means are used.
    Returns ``(dphi_lo, dphi_hi, slope, slope_err)`` arrays; ``slope_err``
    propagates the standard errors of both means (independent):
    ``sqrt((s1/y1)^2 + (s2/y2)^2) / ln(dphi_hi / dphi_lo)`` (NaN without ``sem``).
    """
    x = np.asarray(dphis, dtype=float)
    y = np.asarray(mean, dtype=float)
    e = np.full_like(y, np.nan) if sem is None else np.asarray(sem, dtype=float)
    step = int(step)
    if step < 1:
        raise ValueError(f"step must be a positive integer, got {step}")
    ok = np.isfinite(y) & (y > 0)
    pair = ok[:-step] & ok[step:] if len(y) > step else np.zeros(0, bool)
    i = np.flatnonzero(pair)
    j = i + step
    lx = np.log(x[j] / x[i])
    slope = np.log(y[j] / y[i]) / lx
    err = np.sqrt((e[i] / y[i]) ** 2 + (e[j] / y[j]) ** 2) / lx
    return x[i], x[j], slope, err


# ==================================================================================================
# The linear-response tables of Figs. 5 and 6
# ==================================================================================================
#: The paper's Eqs. 4-5 (Figs. 5-6): exponent beta and amplitude law per shape; dimers and disks:
#: beta = 0.5 with an amplitude "weakly alpha-dependent" (no law).
PAPER_RESPONSE = {"G": {"ellipse": (1.0, lambda a: 0.6 * (a - 1) ** -0.44), "dimer": (0.5, None),
                        "disk": (0.5, None)},
                  "dz": {"ellipse": (1.0, lambda a: 6.3 * (a - 1) ** -0.35), "dimer": (0.5, None),
                         "disk": (0.5, None)}}


#: The scaling window of the fits (issue 8: past dphi ~ 1e-2 the curves cross over).
SCALING_WINDOW = (1e-3, 1e-2)


def rung_means(rows, quantity, series=None) -> list:
    """Per series and rung: ``quantity`` averaged over the seeds whose rung is valid.

    One dict per (shape, alpha, N, dphi): ``count`` (seeds), ``mean``, ``sem``, ``std``,
    ``lost`` (seeds of the series without a valid value at this rung).
    ``series`` defaults to :func:`series_of` the rows.
    """
    out = []
    for shape, alpha, n in (series_of(rows) if series is None else series):
        dphis, seeds, M = seed_matrix([r for r in rows if r["n"] == n], shape, alpha, quantity)
        if M.size == 0:
            continue
        mean, sem, cnt = column_stats(M)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sd = np.nanstd(M, axis=0, ddof=1)
        for k, d in enumerate(dphis):
            out.append({"shape": shape, "alpha": alpha, "n": n, "dphi": float(d), "quantity": quantity,
                        "count": int(cnt[k]), "mean": float(mean[k]), "sem": float(sem[k]),
                        "std": float(sd[k]) if cnt[k] > 1 else math.nan, "lost": len(seeds) - int(cnt[k])})
    return out


def slope_rows(rows, quantity, series=None, step=1) -> list:
    """Local slopes (:func:`local_slopes`, rungs ``step`` apart) of the seed means of ``quantity``, per series.

    One dict per adjacent pair of rungs: ``shape, alpha, n, dphi_lo, dphi_hi,
    dphi_mid`` (geometric mean), ``slope``, ``slope_err``.
    """
    out = []
    for shape, alpha, n in (series_of(rows) if series is None else series):
        dphis, _, M = seed_matrix([r for r in rows if r["n"] == n], shape, alpha, quantity)
        if M.size == 0:
            continue
        mean, sem, _ = column_stats(M)
        for lo, hi, b, e in zip(*local_slopes(dphis, mean, sem, step)):
            out.append({"shape": shape, "alpha": alpha, "n": n, "quantity": quantity, "dphi_lo": float(lo),
                        "dphi_hi": float(hi), "dphi_mid": float(math.sqrt(lo * hi)), "slope": float(b),
                        "slope_err": float(e)})
    return out


def response_fit_table(rows, quantity, window=SCALING_WINDOW, series=None, n_boot=500,
                       rel_floor=REL_FLOOR) -> list:
    """One dict per series: ``<quantity> = A dphi^beta`` fitted over ``window`` (:func:`power_fit`).

    ``quantity``: ``"G"`` or ``"dz"`` (z - z_J). ``series``: ``[(shape, alpha,
    N)]`` (default: :func:`series_of` the rows). Also A at the paper's beta
    (``amp_at_paper_beta``), the paper's amplitude (``amp_paper``, ellipses),
    the fraction of negative G, the seeds, and the rungs lost to unjamming or
    to a failed relaxation (``lost_rungs``, over all rungs).
    Errors: ``*_err`` bootstrap over seeds, ``*_se`` least squares.
    """
    window = (float(window[0]), float(window[1]))
    if not (0 < window[0] < window[1]):
        raise ValueError(f"window must be (lo, hi) with 0 < lo < hi, got {window}")
    table = []
    for shape, alpha, n in (series_of(rows) if series is None else series):
        dphis, seeds, M = seed_matrix([r for r in rows if r["n"] == n], shape, alpha, quantity)
        if M.size == 0:
            continue
        beta_paper, amp_law = PAPER_RESPONSE[quantity][shape]
        f = power_fit(dphis, M, window, beta_fixed=beta_paper, n_boot=n_boot, rel_floor=rel_floor)
        valid = M[np.isfinite(M)]
        row = {"shape": shape, "alpha": alpha, "n": n, "seeds": len(seeds), "quantity": quantity,
               "fit_lo": window[0], "fit_hi": window[1], "lost_rungs": int(np.sum(np.isnan(M))),
               "frac_negative": float(np.mean(valid < 0)) if quantity == "G" and valid.size else math.nan,
               "beta_paper": beta_paper, "amp_paper": amp_law(alpha) if amp_law else math.nan}
        if f is None:
            row.update(beta=math.nan, beta_err=math.nan, beta_se=math.nan, amp=math.nan, amp_err=math.nan,
                       amp_se=math.nan, amp_at_paper_beta=math.nan, amp_at_paper_beta_err=math.nan, n_points=0)
        else:
            amp = math.exp(f["log_amp"])
            row.update(beta=f["beta"], beta_err=f["beta_boot"], beta_se=f["beta_se"],
                       amp=amp, amp_err=amp * f["log_amp_boot"], amp_se=amp * f["log_amp_se"],
                       amp_at_paper_beta=math.exp(f["log_amp_fixed"]),
                       amp_at_paper_beta_err=math.exp(f["log_amp_fixed"]) * f["log_amp_fixed_boot"],
                       n_points=f["n_points"])
        table.append(row)
    return table


def amplitude_law(table, collapse_exp):
    """Across ellipse aspect ratios: fit A(at the paper's beta) ~ (alpha - 1)^-x; adds ``collapse`` to each row.

    ``collapse = A (alpha - 1)^collapse_exp`` (ellipses; the paper: a constant).
    Returns ``{exponent, exponent_se, prefactor, n_alpha}`` or None (fewer than two alphas).
    """
    rs = [r for r in table if r["shape"] == "ellipse" and np.isfinite(r["amp_at_paper_beta"])
          and r["amp_at_paper_beta"] > 0]
    for r in table:
        r["collapse"] = (r["amp_at_paper_beta"] * (r["alpha"] - 1) ** collapse_exp
                         if r["shape"] == "ellipse" else math.nan)
    if len(rs) < 2:
        return None
    x = np.log([r["alpha"] - 1 for r in rs])
    y = np.log([r["amp_at_paper_beta"] for r in rs])
    rel = np.array([max(r["amp_at_paper_beta_err"] / r["amp_at_paper_beta"], 0.02)
                    if np.isfinite(r["amp_at_paper_beta_err"]) else 0.5 for r in rs])
    b, a, se_b, _ = weighted_line(x, y, 1 / rel ** 2)
    return {"exponent": -b, "exponent_se": se_b, "prefactor": math.exp(a), "n_alpha": len(rs)}
