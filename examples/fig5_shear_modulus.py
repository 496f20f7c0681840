"""Shear modulus G against phi - phi_J for ellipses and dimers (the paper's Fig. 5, Eq. 4).

For every shape, aspect ratio alpha and seed, a packing at jamming onset is
made with :func:`pyjam.jam` (vtol = 1e-12) and compressed along ONE ladder
(:func:`pyjam.compression_ladder`: each rung starts from the previous one,
FIRE to a max generalized force of 1e-13 after every step) to
``phi_J + dphi`` for ``dphi`` = 1e-5 ... 1e-1 (2 per decade). At every rung we
record the linear shear modulus G (Hessian method; ``hessian`` deletes the
rattlers itself), the contact number z (rattlers removed recursively),
pressure, V/N and the packing's own onset values phi_J, z_J (``jam_result``). The
data of the paper's Fig. 6 (z - z_J) come from the same runs; see
``fig6_contact_number.py``, which imports this module.

alpha = 1 is computed once with ``shape="disk"`` and drawn in both families.

Ensemble averages are plain means over seeds (G included when negative: at
small N a sizeable fraction of fixed-box packings is unstable to shear,
Dagois-Bohy et al., PRL 109, 095703 (2012)); error bars are standard errors.
Fits: weighted least squares of log <G> against log dphi over the fit window
(default 1e-4 ... 1e-2 in quick mode, 1e-5 ... 1e-3 with --full; only points
with a positive mean; weights 1/(relative sem)^2, floored at 2 %), uncertainties from a bootstrap over seeds (500
resamples); the LSQ standard error is printed too. For ellipses the
amplitude with beta fixed to the paper's value 1 is also reported, with the
paper's G0 = 0.6 (alpha - 1)^-0.44, and the collapse G (alpha - 1)^0.44 / dphi
is drawn (the paper's dot-dashed lines are the constant 0.6).

Lost rungs
----------
``compression_ladder`` can return an unjammed packing (V = 0) after a
compression-induced rearrangement (measured for disks at N = 48 and 240; the
ladder flags it with ``compression_result.jammed = False``). Such a rung and every later
rung of that seed are discarded (phi_J no longer describes them) and counted
in the table ("lost").

Run from the repository root (editable install)::

    python -P examples/fig5_shear_modulus.py            # quick: N=48, 8 seeds, 7 alphas (~2 min)
    python -P examples/fig5_shear_modulus.py --full     # ellipses N=480, dimers N=240, 100 seeds (days)
    python -P examples/fig5_shear_modulus.py --seeds 8 --alphas-ellipse 1.1,1.5 --alphas-dimer 1.5

Outputs (``--out``, default ``examples/out``): ``response_raw_<tag>.csv``
(one row per packing and rung; reused by fig5/fig6 when the settings match,
``--recompute`` to redo), ``fig5_shear_modulus.png`` (G vs dphi, and the
ellipse collapse), ``fig5_fits.csv`` (fitted exponents and amplitudes).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

# One BLAS thread per process (set before numpy loads OpenBLAS): with 2 workers on 2 cores,
# multithreaded eigh oversubscribes the machine (measured 10-25x slower modes/eigh at N = 480).
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np

QUICK = {"n_ellipse": 48, "n_dimer": 48, "seeds": 8,
         "alphas_ellipse": [1.0, 1.002, 1.01, 1.05, 1.1, 1.5, 2.0],
         "alphas_dimer": [1.0, 1.002, 1.01, 1.05, 1.1, 1.5, 2.0],
         "dphi": [1e-5, 1e-1, 2], "fit": [1e-4, 1e-2], "fit_dz": [1e-3, 1e-1]}
FULL = {"n_ellipse": 480, "n_dimer": 240, "seeds": 100,
        "alphas_ellipse": [1.0, 1.002, 1.01, 1.05, 1.1, 1.5, 2.0],
        "alphas_dimer": [1.0, 1.002, 1.01, 1.05, 1.1, 1.5, 2.0],
        "dphi": [1e-5, 1e-1, 2], "fit": [1e-5, 1e-3], "fit_dz": [1e-4, 1e-2]}
VTOL = 1e-12
UNJAMMED_VPN = 1e-20          # V/N below this after a compression step: the packing unjammed

#: The paper's Eqs. 4-5 and Figs. 5-6 (beta, amplitude law); dimers: beta = 0.5, G0 "weakly alpha-dependent".
PAPER = {"G": {"ellipse": (1.0, lambda a: 0.6 * (a - 1) ** -0.44), "dimer": (0.5, None), "disk": (0.5, None)},
        "dz": {"ellipse": (1.0, lambda a: 6.3 * (a - 1) ** -0.35), "dimer": (0.5, None), "disk": (0.5, None)}}

FIELDS = ["shape", "alpha", "n", "seed", "dphi", "phi", "phi_J", "z_J", "z", "dz", "G", "G_affine",
          "n_zero_modes", "n_negative", "pressure", "v_per_n", "n_rattlers", "n_contacts", "n_contacts_iso",
          "n_rot_rattlers", "valid", "note", "t_task"]




def dphi_grid(spec):
    lo, hi, per_decade = spec
    k = int(round(per_decade * math.log10(hi / lo)))
    return [float(x) for x in np.logspace(math.log10(lo), math.log10(hi), k + 1)]


def response_task(task):
    """Jam one packing and measure G, z along one compression ladder. Returns a list of rows."""
    shape, alpha, n, seed, dphis = task
    import pyjam
    from pyjam import response as R
    t0 = time.perf_counter()
    base = {"shape": shape, "alpha": alpha, "n": n, "seed": seed}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            p = pyjam.jam(shape, alpha, n, seed, VTOL)
        except Exception as exc:  # noqa: BLE001 - recorded, not fatal
            return [dict(base, dphi=d, valid=0, note=f"jam raised {type(exc).__name__}: {exc}") for d in dphis]
    onset = p.jam_result
    if not onset.converged:
        return [dict(base, dphi=d, valid=0, note="jam not converged") for d in dphis]
    rows, lost = [], None
    try:
        for dphi, q in R.compression_ladder(p, dphis):
            row = dict(base, dphi=dphi, phi=q.packing_fraction(), phi_J=onset.phi_J, z_J=onset.z_J,
                       v_per_n=q.energy_per_particle(), pressure=q.pressure())
            st = q.contact_statistics()
            row.update(n_rattlers=st["n_rattlers"], n_contacts=st["n_contacts"],
                       n_contacts_iso=st["n_contacts_iso"], n_rot_rattlers=st["n_rotational_rattlers"])
            if lost is None and (row["v_per_n"] < UNJAMMED_VPN or n - st["n_rattlers"] < 3):
                lost = dphi
            if lost is not None:
                rows.append(dict(row, valid=0, note=f"unjammed at dphi={lost:.3g}"))
                continue
            g, det = R.shear_modulus(q, return_details=True)
            row.update(z=st["z"], dz=st["z"] - onset.z_J, G=g, G_affine=det["affine"],
                       n_zero_modes=det["n_zero_modes"], n_negative=det["n_negative"], valid=1, note="")
            rows.append(row)
    except Exception as exc:  # noqa: BLE001
        done = {r["dphi"] for r in rows}
        rows += [dict(base, dphi=d, valid=0, note=f"ladder raised {type(exc).__name__}: {exc}")
                 for d in dphis if d not in done]
    t = time.perf_counter() - t0
    for r in rows:
        r["t_task"] = t
    return rows


# --------------------------------------------------------------------------
# data collection with a CSV cache shared by fig5 and fig6
# --------------------------------------------------------------------------

def add_arguments(ap):
    ap.add_argument("--full", action="store_true", help="ellipses N=480, dimers N=240, 100 seeds, 7 alphas")
    ap.add_argument("--n-ellipse", type=int, default=None, help="ellipses (and disks) N")
    ap.add_argument("--n-dimer", type=int, default=None)
    ap.add_argument("--seeds", type=int, default=None, help="number of seeds (1 .. seeds)")
    ap.add_argument("--alphas-ellipse", type=str, default=None, help="comma-separated; 1 -> disks")
    ap.add_argument("--alphas-dimer", type=str, default=None, help="comma-separated; 1 -> disks")
    ap.add_argument("--fit", type=str, default=None,
                    help="fit window lo,hi in dphi (default G: 1e-4,1e-2 quick, 1e-5,1e-3 full; "
                         "z - z_J: 1e-3,1e-1 quick, 1e-4,1e-2 full, where one contact, 2/N', is resolved)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=str, default="examples/out")
    ap.add_argument("--recompute", action="store_true", help="ignore a cached raw CSV")
    ap.add_argument("--bootstrap", type=int, default=500)


def resolve(a):
    base = FULL if a.full else QUICK
    floats = lambda s: [float(x) for x in s.split(",") if x.strip()]  # noqa: E731
    cfg = {
        "n_ellipse": a.n_ellipse or base["n_ellipse"], "n_dimer": a.n_dimer or base["n_dimer"],
        "seeds": a.seeds or base["seeds"],
        "alphas_ellipse": floats(a.alphas_ellipse) if a.alphas_ellipse else list(base["alphas_ellipse"]),
        "alphas_dimer": floats(a.alphas_dimer) if a.alphas_dimer else list(base["alphas_dimer"]),
        "dphi": base["dphi"], "fit": floats(a.fit) if a.fit else list(base["fit"]),
        "fit_dz": floats(a.fit) if a.fit else list(base["fit_dz"]),
    }
    cfg["tag"] = "full" if a.full else "quick"
    return cfg


def series_of(cfg):
    """[(shape, alpha, N)]; alpha = 1 of either family becomes the shared disk series (ellipse N)."""
    out = []
    if 1.0 in cfg["alphas_ellipse"] or 1.0 in cfg["alphas_dimer"]:
        out.append(("disk", 1.0, cfg["n_ellipse"]))
    out += [("ellipse", a, cfg["n_ellipse"]) for a in cfg["alphas_ellipse"] if a != 1.0]
    out += [("dimer", a, cfg["n_dimer"]) for a in cfg["alphas_dimer"] if a != 1.0]
    return out


def _cache_key(cfg):
    return json.dumps({k: cfg[k] for k in ("n_ellipse", "n_dimer", "seeds", "alphas_ellipse", "alphas_dimer",
                                           "dphi")}, sort_keys=True)


def _read_raw(path):
    with open(path) as f:
        first = f.readline()
        if not first.startswith("# "):
            return None, []
        key = first[2:].strip()
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in FIELDS:
            v = r.get(k, "")
            if k in ("shape", "note"):
                continue
            r[k] = float(v) if v not in ("", None) else math.nan
    return key, rows


def collect(cfg, workers=2, out="examples/out", recompute=False):
    """Rows of all (shape, alpha, seed, dphi); computed once, cached in ``response_raw_<tag>.csv``."""
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, f"response_raw_{cfg['tag']}.csv")
    key = _cache_key(cfg)
    if os.path.exists(path) and not recompute:
        k, rows = _read_raw(path)
        if k == key:
            print(f"using cached data {path} ({len(rows)} rows; --recompute to redo)", flush=True)
            return rows
    dphis = dphi_grid(cfg["dphi"])
    tasks = [(shape, alpha, n, seed, dphis) for shape, alpha, n in series_of(cfg)
             for seed in range(1, cfg["seeds"] + 1)]
    cost = {"ellipse": 4.0, "dimer": 1.0, "disk": 0.5}
    tasks.sort(key=lambda t: -cost[t[0]] * t[1] * t[2] ** 1.5)          # longest first
    print(f"computing {len(tasks)} ladders ({len(dphis)} rungs each) on {workers} workers", flush=True)
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for k, rs in enumerate(ex.map(response_task, tasks)):
            rows += rs
            r0 = rs[0]
            nv = sum(r.get("valid", 0) for r in rs)
            print(f"  [{k + 1:3d}/{len(tasks)}] {r0['shape']:7s} alpha={r0['alpha']:<6g} N={r0['n']:<4d} "
                  f"seed={r0['seed']:<3d} valid rungs {nv}/{len(rs)} {rs[-1].get('t_task', math.nan):6.1f}s"
                  + (f"  ({next((r['note'] for r in rs if r.get('note')), '')})" if nv < len(rs) else ""),
                  flush=True)
    print(f"{len(tasks)} ladders in {time.perf_counter() - t0:.1f} s", flush=True)
    with open(path, "w", newline="") as f:
        f.write("# " + key + "\n")
        w = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.10g}" if isinstance(r.get(k), float) else r.get(k, "")) for k in FIELDS})
    return _read_raw(path)[1]


# --------------------------------------------------------------------------
# ensembles and fits
# --------------------------------------------------------------------------

def matrix(rows, shape, alpha, quantity):
    """(dphis, seeds, M) with M[seed, dphi] = quantity (NaN where invalid)."""
    rs = [r for r in rows if r["shape"] == shape and r["alpha"] == alpha]
    dphis = sorted({r["dphi"] for r in rs})
    seeds = sorted({int(r["seed"]) for r in rs})
    M = np.full((len(seeds), len(dphis)), np.nan)
    for r in rs:
        if r["valid"] == 1:
            M[seeds.index(int(r["seed"])), dphis.index(r["dphi"])] = r[quantity]
    return np.array(dphis), seeds, M


def ensemble(M):
    """Mean and standard error over seeds (columns), ignoring NaN."""
    cnt = np.sum(~np.isnan(M), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(M, axis=0)
        sd = np.nanstd(M, axis=0, ddof=1)
    sem = np.where(cnt > 1, sd / np.sqrt(np.maximum(cnt, 1)), np.nan)
    return mean, sem, cnt


def _wls(x, y, w):
    """Weighted straight-line fit y = a + b x; returns (b, a, se_b, se_a)."""
    W = np.sum(w)
    xm, ym = np.sum(w * x) / W, np.sum(w * y) / W
    sxx = np.sum(w * (x - xm) ** 2)
    b = np.sum(w * (x - xm) * (y - ym)) / sxx
    a = ym - b * xm
    res = y - a - b * x
    dof = max(len(x) - 2, 1)
    s2 = np.sum(w * res ** 2) / dof
    se_b = math.sqrt(s2 / sxx) if len(x) > 2 else math.nan
    se_a = math.sqrt(s2 * (1 / W + xm ** 2 / sxx)) if len(x) > 2 else math.nan
    return b, a, se_b, se_a


def _fit_mean(dphis, M, window, beta_fixed=None):
    mean, sem, cnt = ensemble(M)
    sel = (dphis >= window[0] * (1 - 1e-9)) & (dphis <= window[1] * (1 + 1e-9)) & (mean > 0) & (cnt > 0)
    if sel.sum() < 2:
        return None
    x, y = np.log(dphis[sel]), np.log(mean[sel])
    rel = np.where(np.isfinite(sem[sel]) & (sem[sel] > 0), sem[sel] / mean[sel], np.nan)
    fill = np.nanmedian(rel) if np.any(np.isfinite(rel)) else 1.0
    rel = np.where(np.isfinite(rel), rel, fill)
    w = 1.0 / np.maximum(rel, 0.02) ** 2               # floor: no point dominates
    b, a, se_b, se_a = _wls(x, y, w)
    out = {"beta": b, "log_amp": a, "beta_se": se_b, "log_amp_se": se_a, "n_points": int(sel.sum())}
    if beta_fixed is not None:
        out["log_amp_fixed"] = float(np.sum(w * (y - beta_fixed * x)) / np.sum(w))
    return out


def fit_power(dphis, M, window, beta_fixed=None, n_boot=500, seed=12345):
    """Fit <Q> = A dphi^beta over the window; bootstrap over seeds (rows of M)."""
    best = _fit_mean(dphis, M, window, beta_fixed)
    if best is None:
        return None
    rng = np.random.default_rng(seed)
    bs = []
    for _ in range(n_boot):
        idx = rng.integers(0, M.shape[0], M.shape[0])
        f = _fit_mean(dphis, M[idx], window, beta_fixed)
        if f is not None:
            bs.append((f["beta"], f["log_amp"], f.get("log_amp_fixed", math.nan)))
    bs = np.array(bs) if bs else np.full((1, 3), np.nan)
    best["beta_boot"] = float(np.nanstd(bs[:, 0])) if len(bs) > 1 else math.nan
    best["log_amp_boot"] = float(np.nanstd(bs[:, 1])) if len(bs) > 1 else math.nan
    best["log_amp_fixed_boot"] = float(np.nanstd(bs[:, 2])) if len(bs) > 1 else math.nan
    best["n_boot"] = len(bs)
    return best


def fit_table(rows, cfg, quantity, n_boot=500):
    """One dict per (shape, alpha): fitted beta, amplitude (and at the paper's beta) with errors."""
    key = "G" if quantity == "G" else "dz"
    window = cfg["fit"] if quantity == "G" else cfg["fit_dz"]
    table = []
    for shape, alpha, n in series_of(cfg):
        dphis, seeds, M = matrix(rows, shape, alpha, quantity)
        if M.size == 0:
            continue
        beta_seed, amp_law = PAPER[key][shape]
        f = fit_power(dphis, M, window, beta_fixed=beta_seed, n_boot=n_boot)
        mean, sem, cnt = ensemble(M)
        Gneg = np.nanmean(M < 0) if quantity == "G" else math.nan
        lost = int(np.sum(np.isnan(M)))
        row = {"shape": shape, "alpha": alpha, "n": n, "seeds": len(seeds), "quantity": quantity,
               "fit_lo": window[0], "fit_hi": window[1], "lost_rungs": lost,
               "frac_negative": float(Gneg) if quantity == "G" else math.nan,
               "beta_seed": beta_seed, "amp_seed": amp_law(alpha) if amp_law else math.nan}
        if f is None:
            row.update(beta=math.nan, beta_err=math.nan, beta_se=math.nan, amp=math.nan, amp_err=math.nan,
                       amp_at_seed_beta=math.nan, amp_at_seed_beta_err=math.nan, n_points=0)
        else:
            row.update(beta=f["beta"], beta_err=f["beta_boot"], beta_se=f["beta_se"],
                       amp=math.exp(f["log_amp"]), amp_err=math.exp(f["log_amp"]) * f["log_amp_boot"],
                       amp_at_seed_beta=math.exp(f["log_amp_fixed"]),
                       amp_at_seed_beta_err=math.exp(f["log_amp_fixed"]) * f["log_amp_fixed_boot"],
                       n_points=f["n_points"])
        table.append(row)
    return table


def amplitude_law(table, collapse_exp):
    """Across ellipse aspect ratios: fit A(beta = the paper's) ~ (alpha - 1)^-x; and the collapse values."""
    rs = [r for r in table if r["shape"] == "ellipse" and np.isfinite(r["amp_at_seed_beta"])
          and r["amp_at_seed_beta"] > 0]
    for r in table:
        r["collapse"] = (r["amp_at_seed_beta"] * (r["alpha"] - 1) ** collapse_exp
                         if r["shape"] == "ellipse" else math.nan)
    if len(rs) < 2:
        return None
    x = np.log([r["alpha"] - 1 for r in rs])
    y = np.log([r["amp_at_seed_beta"] for r in rs])
    rel = np.array([max(r["amp_at_seed_beta_err"] / r["amp_at_seed_beta"], 0.02)
                    if np.isfinite(r["amp_at_seed_beta_err"]) else 0.5 for r in rs])
    b, a, se_b, se_a = _wls(x, y, 1 / rel ** 2)
    return {"exponent": -b, "exponent_se": se_b, "prefactor": math.exp(a), "n_alpha": len(rs)}


def write_table(table, path):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        for r in table:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def print_table(table, label, amp_name):
    print()
    print(f"{label}: fit <Q> = A dphi^beta over dphi in [{table[0]['fit_lo']:g}, {table[0]['fit_hi']:g}] "
          f"(errors: bootstrap over seeds; se = LSQ standard error)")
    hdr = (f"{'shape':7s} {'alpha':>6s} {'N':>4s} {'seeds':>5s} {'pts':>3s} {'beta':>14s} {'se':>5s} "
           f"{'paper beta':>10s} {amp_name:>17s} {amp_name + '(paper beta)':>20s} {'paper ' + amp_name:>9s}"
           + (f" {'G<0':>5s}" if table[0]["quantity"] == "G" else "") + f" {'lost':>4s}")
    print(hdr)
    print("-" * len(hdr))
    for r in table:
        print(f"{r['shape']:7s} {r['alpha']:6.3f} {r['n']:4d} {r['seeds']:5d} {r['n_points']:3d} "
              f"{r['beta']:6.3f}+-{r['beta_err']:6.3f} {r['beta_se']:5.2f} {r['beta_seed']:9.2f} "
              f"{r['amp']:8.3g}+-{r['amp_err']:<7.2g} {r['amp_at_seed_beta']:10.3g}+-{r['amp_at_seed_beta_err']:<8.2g}"
              f" {r['amp_seed']:9.3g}"
              + (f" {r['frac_negative']:5.2f}" if r["quantity"] == "G" else "") + f" {r['lost_rungs']:4d}")


def print_collapse(table, law, amp_name, x_paper, c_paper):
    rs = [r for r in table if r["shape"] == "ellipse"]
    if not rs:
        return
    print(f"ellipses, {amp_name} at the paper's beta = 1 times (alpha-1)^{x_paper} (paper: {c_paper}): "
          + ", ".join(f"alpha {r['alpha']:g}: {r['collapse']:.3g}" for r in rs))
    if law:
        print(f"ellipses, {amp_name}(beta = 1) ~ (alpha-1)^-x over {law['n_alpha']} alphas: x = "
              f"{law['exponent']:.3f} +- {law['exponent_se']:.3f} (paper {x_paper}), prefactor {law['prefactor']:.3g}")


# --------------------------------------------------------------------------
# plotting
# --------------------------------------------------------------------------

MARKERS = {1.0: "o", 1.002: "s", 1.01: "D", 1.05: "^", 1.1: "<", 1.5: "v", 2.0: ">"}


def plot_family(ax, rows, cfg, quantity, collapse=None):
    """Ellipses open, dimers filled, disks (alpha = 1) black circles; mean +- sem."""
    import matplotlib.pyplot as plt
    cmap = plt.get_cmap("viridis")
    alist = sorted({a for _, a, _ in series_of(cfg)})
    for shape, alpha, _n in series_of(cfg):
        dphis, seeds, M = matrix(rows, shape, alpha, quantity)
        mean, sem, cnt = ensemble(M)
        ok = mean > 0
        if collapse is not None:
            if shape != "ellipse":
                continue
            f = (alpha - 1) ** collapse / dphis
            mean, sem = mean * f, sem * f
        color = "k" if shape == "disk" else cmap(alist.index(alpha) / max(len(alist) - 1, 1))
        mk = MARKERS.get(alpha, "o")
        ax.errorbar(dphis[ok], mean[ok], yerr=np.where(np.isfinite(sem[ok]), np.minimum(sem[ok], 0.95 * mean[ok]), 0),
                    marker=mk, ms=5, lw=0.8, capsize=2, color=color,
                    mfc=color if shape in ("dimer", "disk") else "none",
                    ls="-" if shape == "ellipse" else "--",
                    label=f"{shape} {alpha:g}" if shape != "disk" else "disks (alpha = 1)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\phi - \phi_J$")


def slope_guides(ax, x0, y0):
    xs = np.array([1e-5, 1e-1])
    ax.plot(xs, y0 * (xs / x0), "k-", lw=0.8, alpha=0.6)
    ax.plot(xs, y0 * (xs / x0) ** 0.5, "k--", lw=0.8, alpha=0.6)
    ax.text(xs[1], y0 * (xs[1] / x0), "slope 1 ", fontsize=7, va="bottom", ha="right")
    ax.text(xs[1], y0 * (xs[1] / x0) ** 0.5, "slope 0.5 ", fontsize=7, va="bottom", ha="right")


def plot_fig5(rows, cfg, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    ax = axes[0]
    plot_family(ax, rows, cfg, "G")
    xs = np.logspace(-5, -1, 20)
    for a in cfg["alphas_ellipse"]:
        if a != 1.0:
            ax.plot(xs, 0.6 * xs / (a - 1) ** 0.44, ":", color="gray", lw=0.7)
    slope_guides(ax, 1e-3, 1e-3)
    ax.set_ylabel(r"$G$ ($\epsilon / b^2$)")
    ax.set_ylim(1e-6, 1)
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    ax.set_title("G (open: ellipses, filled: dimers; dotted: the paper's 0.6 dphi/(alpha-1)^0.44)", fontsize=8)
    ax = axes[1]
    plot_family(ax, rows, cfg, "G", collapse=0.44)
    ax.axhline(0.6, color="gray", ls="-.", lw=1)
    ax.set_ylabel(r"$G\,(\alpha-1)^{0.44} / (\phi-\phi_J)$")
    ax.set_title("ellipse collapse (paper: 0.6 at small dphi)", fontsize=8)
    ax.legend(fontsize=6, loc="lower left")
    fig.suptitle(f"Fig. 5: ellipses N = {cfg['n_ellipse']}, dimers N = {cfg['n_dimer']}, {cfg['seeds']} seeds "
                 f"(mean +- sem; only positive means drawn)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_arguments(ap)
    args = ap.parse_args(argv)
    cfg = resolve(args)
    print(f"fig5_shear_modulus: {cfg}", flush=True)
    rows = collect(cfg, args.workers, args.out, args.recompute)
    table = fit_table(rows, cfg, "G", args.bootstrap)
    law = amplitude_law(table, 0.44)
    csv_path = os.path.join(args.out, "fig5_fits.csv")
    write_table(table, csv_path)
    png = os.path.join(args.out, "fig5_shear_modulus.png")
    plot_fig5(rows, cfg, png)
    print_table(table, "Shear modulus G (Eq. 4)", "G0")
    print_collapse(table, law, "G0", 0.44, 0.6)
    print("paper: ellipses beta = 1, G0 = 0.6 (alpha-1)^-0.44 (+-0.03 in the exponent); dimers and disks "
          "beta = 0.5, G0 weakly alpha-dependent.")
    print(f"wrote {png}, {csv_path}")
    return table


if __name__ == "__main__":
    main()
