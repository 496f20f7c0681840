"""Shear stress, contact changes and nematic order under quasistatic shear (the paper's Figs. 7, 9, 10).

For each shape and aspect ratio: jam a packing, compress it to phi_J + dphi,
then shear it quasistatically (Lees-Edwards, the Eq. 3 rotation rule, full
relaxation after every strain step) and record Sigma_xy, f_r (fraction of
contacts not present at gamma = 0) and the nematic order S against gamma.
Runs are distributed over processes (``--workers``).

Run from the repository root::

    python -P examples/fig7_stress_strain.py              # quick: N = 48, 2 seeds, gamma to 0.2
    python -P examples/fig7_stress_strain.py --full       # N = 480 ellipses / 240 dimers, gamma to 1
    python -P examples/fig7_stress_strain.py --dphi 1e-3  # the paper's Fig. 9

Writes ``fig7_stress_strain.png`` and ``fig7_stress_strain.csv`` to ``--out``.
"""
from __future__ import annotations

import argparse
import csv
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def _run(task):
    shape, alpha, n, seed, dphi, dgamma, gamma_max = task
    import pyjam
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = pyjam.jam(shape, alpha, n, seed, 1e-12)
        q = pyjam.compress(p, dphi)
    recs = list(pyjam.quasistatic_shear(q, dgamma, gamma_max))
    return task, [(r.gamma, r.sigma_xy, r.f_r, r.nematic, r.z, r.converged) for r in recs]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--n-ellipse", type=int, default=None)
    ap.add_argument("--n-dimer", type=int, default=None)
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--alphas", type=str, default=None, help="comma-separated (1 -> disks)")
    ap.add_argument("--dphi", type=float, default=1e-1)
    ap.add_argument("--dgamma", type=float, default=1e-3)
    ap.add_argument("--gamma-max", type=float, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=str, default="examples/out")
    a = ap.parse_args(argv)
    ne = a.n_ellipse or (480 if a.full else 48)
    nd = a.n_dimer or (240 if a.full else 48)
    seeds = a.seeds or (20 if a.full else 2)
    gmax = a.gamma_max or (1.0 if a.full else 0.2)
    alphas = [float(x) for x in a.alphas.split(",")] if a.alphas else (
        [1.0, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5] if a.full else [1.0, 1.1, 1.5])
    tasks = []
    for alpha in alphas:
        shapes = [("disk", ne)] if alpha == 1.0 else [("ellipse", ne), ("dimer", nd)]
        for shape, n in shapes:
            tasks += [(shape, alpha, n, s, a.dphi, a.dgamma, gmax) for s in range(1, seeds + 1)]
    os.makedirs(a.out, exist_ok=True)
    t0 = time.perf_counter()
    results = {}
    with ProcessPoolExecutor(a.workers) as ex:
        for k, (task, rows) in enumerate(ex.map(_run, tasks)):
            results.setdefault(task[:3], []).append(np.array(rows, dtype=float))
            print(f"  [{k + 1:3d}/{len(tasks)}] {task[0]:7s} alpha={task[1]:<5g} N={task[2]} seed={task[3]}  "
                  f"Sigma_xy(end) = {rows[-1][1]:.3e}  f_r(end) = {rows[-1][2]:.3f}  "
                  f"unconverged steps = {sum(1 for r in rows if not r[5])}", flush=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(2, 3, figsize=(15, 8), sharex=True)
    with open(os.path.join(a.out, "fig7_stress_strain.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["shape", "alpha", "n", "gamma", "sigma_xy_mean", "sigma_xy_sem", "f_r_mean", "nematic_mean",
                    "z_mean", "runs"])
        for (shape, alpha, n), runs in sorted(results.items()):
            arr = np.stack(runs)                       # runs x steps x fields
            mean = arr.mean(axis=0)
            sem = arr.std(axis=0, ddof=1) / np.sqrt(len(runs)) if len(runs) > 1 else np.zeros_like(mean)
            for row, e in zip(mean, sem):
                w.writerow([shape, alpha, n, f"{row[0]:.6g}", f"{row[1]:.6e}", f"{e[1]:.3e}", f"{row[2]:.5f}",
                            f"{row[3]:.5f}", f"{row[4]:.5f}", len(runs)])
            rows = [0] if shape in ("ellipse", "disk") else [1]
            if shape == "disk":
                rows = [0, 1]
            for r in rows:
                lab = f"{shape} {alpha:g}"
                axs[r, 0].plot(mean[:, 0], mean[:, 1], label=lab)
                axs[r, 1].plot(mean[:, 0], mean[:, 2], label=lab)
                axs[r, 2].plot(mean[:, 0], mean[:, 3], label=lab)
    for r, name in enumerate(["ellipses", "dimers"]):
        axs[r, 0].set_ylabel(f"{name}: $\\Sigma_{{xy}}$ ($\\epsilon/b^2$)")
        axs[r, 1].set_ylabel("$f_r$")
        axs[r, 2].set_ylabel("nematic order S")
        for c in range(3):
            axs[r, c].legend(fontsize=7)
    for c in range(3):
        axs[1, c].set_xlabel("$\\gamma$")
    fig.suptitle(f"quasistatic shear at phi - phi_J = {a.dphi:g}, dgamma = {a.dgamma:g} "
                 f"(ellipses N = {ne}, dimers N = {nd}, {seeds} seeds)")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "fig7_stress_strain.png"), dpi=120)
    print(f"{len(tasks)} runs in {time.perf_counter() - t0:.1f} s; wrote {a.out}/fig7_stress_strain.png, .csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
