"""Jamming onset against aspect ratio for ellipses and dimers (the paper's Fig. 1).

For every aspect ratio alpha and every seed, a static packing at jamming
onset is generated with :func:`pyjam.jam` (compress/decompress protocol,
V/N in [vtol, 2 vtol], vtol = 1e-12 as in the paper), and the packing fraction
phi_J and contact number z_J (rattlers removed) are averaged over seeds.

alpha = 1 is the shared limit of both families: an ellipse or a dimer of
aspect ratio 1 is a disk, but it would still carry a (free) rotational degree
of freedom. The alpha = 1 point is therefore generated ONCE with
``shape="disk"`` (2 degrees of freedom per particle, isostatic z = 4) and drawn
in both families' curves.

Run from the repository root (editable install)::

    python -P examples/fig1_onset.py                 # quick: N=48, 4 seeds, alpha in {1, 1.1, 1.5, 2}
    python -P examples/fig1_onset.py --full          # N=480, 100 seeds, 10 alphas (hours)
    python -P examples/fig1_onset.py --n 120 --seeds 8 --alphas 1,1.2,1.5 --workers 2

Outputs (in ``--out``, default ``examples/out``): ``fig1_onset.png`` (two
panels: z_J and phi_J against alpha; dimers squares, ellipses circles, the
disk point at alpha = 1 shared; dashed lines at z = 4 and z = 6),
``fig1_onset.csv`` (one row per shape and alpha: mean / std / sem of phi_J
and z_J over seeds, mean rattlers, fraction converged, mean wall time) and
``fig1_packings.h5`` (every packing, via :func:`pyjam.save`). A table is
printed at the end. Seeds run in parallel (``--workers``, default 2).
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

QUICK = {"n": 48, "seeds": 4, "alphas": [1.0, 1.1, 1.5, 2.0]}
FULL = {"n": 480, "seeds": 100, "alphas": [1.0, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.8, 2.0]}




def _jam_task(task):
    shape, alpha, n, seed, vtol = task
    import pyjam
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # an unconverged run is recorded in jam_result.converged and counted in the table
            warnings.simplefilter("ignore", RuntimeWarning)
            p = pyjam.jam(shape, alpha, n, seed, vtol)
    except Exception as exc:  # noqa: BLE001 - a crash of one run is recorded, not fatal
        return task, None, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0
    return task, p, None, p.jam_result.wall_time


def _stats(x):
    x = np.asarray(x, dtype=float)
    m = float(np.mean(x)) if x.size else math.nan
    s = float(np.std(x, ddof=1)) if x.size > 1 else math.nan
    return m, s, (s / math.sqrt(x.size) if x.size > 1 else math.nan)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--full", action="store_true", help="N=480, 100 seeds, 10 aspect ratios")
    ap.add_argument("--n", type=int, default=None, help="particles (divisible by 3)")
    ap.add_argument("--seeds", type=int, default=None, help="number of seeds (0 .. seeds-1)")
    ap.add_argument("--alphas", type=str, default=None, help="comma-separated aspect ratios; 1 -> disks")
    ap.add_argument("--vtol", type=float, default=1e-12)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=str, default="examples/out")
    a = ap.parse_args(argv)
    base = FULL if a.full else QUICK
    a.n = a.n if a.n is not None else base["n"]
    a.seeds = a.seeds if a.seeds is not None else base["seeds"]
    a.alphas = ([float(s) for s in a.alphas.split(",") if s.strip()] if a.alphas else list(base["alphas"]))
    return a


def main(argv=None):
    args = parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    import pyjam
    series = []                                           # (shape, alpha)
    for alpha in sorted(set(args.alphas)):
        if alpha == 1.0:
            series.append(("disk", 1.0))
        else:
            series += [("ellipse", alpha), ("dimer", alpha)]
    tasks = [(shape, alpha, args.n, seed, args.vtol) for shape, alpha in series for seed in range(args.seeds)]
    # longest first (ellipses, large alpha) for a better load balance
    cost = {"ellipse": 3.0, "dimer": 1.0, "disk": 0.5}
    tasks.sort(key=lambda t: -cost[t[0]] * t[1])
    print(f"fig1_onset: N = {args.n}, {args.seeds} seeds, alpha = {sorted(set(args.alphas))}, "
          f"vtol = {args.vtol:g}, {len(tasks)} packings on {args.workers} workers", flush=True)
    t0 = time.perf_counter()
    results, errors, times = {}, {}, {}
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for k, (task, p, err, wt) in enumerate(ex.map(_jam_task, tasks)):
            times[task] = wt
            if p is None:
                errors[task] = err
                print(f"  [{k + 1:4d}/{len(tasks)}] {task[0]:7s} alpha={task[1]:<5g} seed={task[3]:<3d} "
                      f"ERROR {err}", flush=True)
                continue
            results[task] = p
            r = p.jam_result
            print(f"  [{k + 1:4d}/{len(tasks)}] {task[0]:7s} alpha={task[1]:<5g} seed={task[3]:<3d} "
                  f"phi_J={r.phi_J:.5f} z_J={r.z_J:.3f} Nr={r.n_rattlers:<3d} "
                  f"conv={r.converged} {r.wall_time:.1f}s", flush=True)
    elapsed = time.perf_counter() - t0

    rows = []
    for shape, alpha in series:
        keys = [(shape, alpha, args.n, s, args.vtol) for s in range(args.seeds)]
        ps = [results[t] for t in keys if t in results]
        ok = [p for p in ps if p.jam_result.converged]
        phi = _stats([p.jam_result.phi_J for p in ok])
        z = _stats([p.jam_result.z_J for p in ok])
        nc_ratio = [p.jam_result.n_contacts / p.jam_result.n_contacts_iso for p in ok
                    if p.jam_result.n_contacts_iso > 0]
        rows.append({
            "shape": shape, "alpha": alpha, "n": args.n, "seeds": len(keys), "n_converged": len(ok),
            "n_errors": sum(t in errors for t in keys),
            "phi_J_mean": phi[0], "phi_J_std": phi[1], "phi_J_sem": phi[2],
            "z_J_mean": z[0], "z_J_std": z[1], "z_J_sem": z[2],
            "z_iso": 4.0 if shape == "disk" else 6.0,
            "Nc_over_Nciso_mean": float(np.mean(nc_ratio)) if nc_ratio else math.nan,
            "rattlers_mean": float(np.mean([p.jam_result.n_rattlers for p in ok])) if ok else math.nan,
            "rot_rattlers_mean": (float(np.mean([p.jam_result.n_rotational_rattlers for p in ok])) if ok
                                  else math.nan),
            "frac_converged": len(ok) / len(keys),
            "wall_time_mean": float(np.mean([times[t] for t in keys])),
        })

    csv_path = os.path.join(args.out, "fig1_onset.csv")
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.8g}" if isinstance(v, float) else v) for k, v in r.items()})

    h5_path = os.path.join(args.out, "fig1_packings.h5")
    pyjam.save(h5_path, [results[t] for t in sorted(results)],
               attrs={"command": " ".join(sys.argv), "script": "examples/fig1_onset.py"})

    png_path = os.path.join(args.out, "fig1_onset.png")
    plot(rows, png_path, args)

    print()
    print(f"Jamming onset, N = {args.n}, vtol = {args.vtol:g} (alpha = 1: shape='disk', shared limit; "
          f"z_J after rattler removal; mean +- sem over converged seeds)")
    hdr = (f"{'shape':8s} {'alpha':>5s} {'ok':>7s} {'phi_J':>18s} {'std':>7s} {'z_J':>14s} {'std':>6s} "
           f"{'Nc/Nc_iso':>9s} {'N_r':>5s} {'N_u':>5s} {'t/run':>7s}")
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['shape']:8s} {r['alpha']:5.2f} {r['n_converged']:3d}/{r['seeds']:<3d} "
              f"{r['phi_J_mean']:9.5f}+-{r['phi_J_sem']:7.5f} {r['phi_J_std']:7.5f} "
              f"{r['z_J_mean']:6.3f}+-{r['z_J_sem']:6.3f} {r['z_J_std']:6.3f} "
              f"{r['Nc_over_Nciso_mean']:9.4f} {r['rattlers_mean']:5.2f} {r['rot_rattlers_mean']:5.2f} "
              f"{r['wall_time_mean']:6.2f}s")
    if errors:
        print(f"\n{len(errors)} run(s) raised instead of returning a packing (counted as not converged):")
        for t, e in sorted(errors.items()):
            print(f"  {t[0]} alpha={t[1]:g} N={t[2]} seed={t[3]}: {e}")
    print(f"\n{len(tasks)} packings in {elapsed:.1f} s on {args.workers} workers")
    print(f"wrote {png_path}, {csv_path}, {h5_path}")
    return rows


def plot(rows, path, args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    disk = [r for r in rows if r["shape"] == "disk"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    style = {"ellipse": dict(marker="o", color="#1f77b4", mfc="none", label="ellipses"),
             "dimer": dict(marker="s", color="#d62728", mfc="none", label="dimers")}
    for key, ax, ylab in (("z_J", axes[0], r"$z_J$"), ("phi_J", axes[1], r"$\phi_J$")):
        for shape in ("ellipse", "dimer"):
            rs = sorted(disk + [r for r in rows if r["shape"] == shape], key=lambda r: r["alpha"])
            if len(rs) == len(disk):
                continue
            x = [r["alpha"] for r in rs]
            y = [r[f"{key}_mean"] for r in rs]
            e = [r[f"{key}_std"] for r in rs]
            ax.errorbar(x, y, yerr=e, ls="-", lw=1, ms=6, capsize=2, **style[shape])
            for r in rs:                    # flag points where some seeds failed
                if r["n_converged"] < r["seeds"]:
                    ax.annotate(f"{r['n_converged']}/{r['seeds']} ok", (r["alpha"], r[f"{key}_mean"]),
                                textcoords="offset points", xytext=(4, -12), fontsize=7,
                                color=style[shape]["color"])
        if disk:
            ax.plot([1.0], [disk[0][f"{key}_mean"]], marker="D", color="k", ls="none", ms=6,
                    label="disks (alpha = 1)")
        ax.set_xlabel(r"aspect ratio $\alpha$")
        ax.set_ylabel(ylab)
    axes[0].axhline(6.0, ls="--", color="gray", lw=1)
    axes[0].axhline(4.0, ls="--", color="gray", lw=1)
    axes[0].text(axes[0].get_xlim()[1], 6.0, " z=6", va="center", ha="left", fontsize=8, color="gray")
    axes[0].text(axes[0].get_xlim()[1], 4.0, " z=4", va="center", ha="left", fontsize=8, color="gray")
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Jamming onset: N = {args.n}, {args.seeds} seeds, V/N in [{args.vtol:g}, {2 * args.vtol:g}] "
                 f"(error bars: std over seeds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
