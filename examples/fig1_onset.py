"""Fig. 1 of the paper: jamming onset phi_J and contact number z_J against aspect ratio, ellipses and dimers.

Grid: one jam task (:func:`pyjam.jam`, V/N in [vtol, 2 vtol], vtol = 1e-12) per
shape, aspect ratio and seed, run into a result store through the ensemble
engine (resumable: rerun the same command after an interruption; ``--workers``,
``--dask``), then plotted from the store. alpha = 1 is the shared limit of both
families and is run once, as ``shape="disk"`` (isostatic z = 4).

    python -P examples/fig1_onset.py                 # quick: N = 48, 4 seeds, alpha 1, 1.1, 1.5, 2 (~1 min)
    python -P examples/fig1_onset.py --full          # N = 480, 100 seeds, alpha 1, 1.002 ... 2 (days on 2 cores)
    python -P examples/fig1_onset.py --n 120 --seeds 0-7 --alphas 1,1.2,1.5 --workers 2
    python -P examples/fig1_onset.py --store fig1_N480.h5 --plot-only --tag N480 \
        --compare docs/results/fig1_onset_N480.csv --compare-label "5 seeds, earlier run"

The jam tasks are those of ``pyjam jam --shape S --alpha A,... -n N --seeds
SPEC -o STORE`` (vtol = 1e-12, FIRE), so a store made on the command line is
resumed by this script and the other way round. ``--plot-only`` reads a store as
it is (also one that another process is writing: readers never disturb the
writer) and computes nothing; it shows everything the store holds (or what
``--n`` / ``--alphas`` select).

Outputs in ``--out`` (default ``examples/out``): ``fig1_onset[_TAG].png`` (z_J
and phi_J against alpha; error bars: standard errors over seeds), ``.csv`` (one
row per shape, alpha and N: count, phi_J and z_J mean / sem / std, N_c /
N_c,iso, rattlers, rotational rattlers N_u, mean time per jam) and ``.md`` (a
markdown table, docs-ready: phi_J and z_J as mean ± standard error and the seed
count per shape and alpha). ``--compare CSV`` adds reference values (columns
``shape, alpha, phi_J[_mean], phi_J_sem, z_J[_mean], z_J_sem``, e.g. an earlier
run's CSV) and the difference in units of the combined standard error. The
paper gives its Fig. 1 only as a plot (no numbers in its text), and the
repository holds no digitized values of it, so there is no built-in paper column.
"""
from __future__ import annotations

import os

from pyjam import figures as F
from pyjam.ensemble import Store, jam_tasks

QUICK = {"n": 48, "seeds": "0-3", "alphas": (1.0, 1.1, 1.5, 2.0)}
FULL = {"n": 480, "seeds": "0-99", "alphas": (1.0, 1.002, 1.01, 1.05, 1.1, 1.2, 1.5, 2.0)}
COLUMNS = ["shape", "alpha", "n", "count", "failed", "phi_J_mean", "phi_J_sem", "phi_J_std", "z_J_mean", "z_J_sem",
           "z_J_std", "z_iso", "Nc_over_Nc_iso_mean", "Nc_over_Nc_iso_sem", "rattlers_mean", "N_u_mean",
           "wall_time_mean", "protocol"]


def grid(n, seeds, alphas, vtol):
    """Disks at alpha = 1, ellipses and dimers at every other alpha."""
    tasks = []
    for alpha in sorted(set(alphas)):
        shapes = ["disk"] if alpha == 1.0 else ["ellipse", "dimer"]
        tasks += jam_tasks(shapes, [alpha], n, seeds, vtol=vtol)
    return tasks


def fig1(rows, path, title):
    """Two panels, z_J and phi_J against alpha; the disk point (alpha = 1) shared by both families."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    disk = [r for r in rows if r["shape"] == "disk"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    style = {"ellipse": dict(marker="o", color="#1f77b4", mfc="none", label="ellipses"),
             "dimer": dict(marker="s", color="#d62728", mfc="none", label="dimers")}
    for key, ax, ylab in (("z_J", axes[0], r"$z_J$"), ("phi_J", axes[1], r"$\phi_J$")):
        for shape in ("ellipse", "dimer"):
            # the disk point is drawn on its own: alpha -> 1 is a singular limit (z_J jumps from 4 to ~6 for dimers)
            rs = sorted([r for r in rows if r["shape"] == shape], key=lambda r: r["alpha"])
            if not rs:
                continue
            ax.errorbar([r["alpha"] for r in rs], [r[f"{key}_mean"] for r in rs],
                        yerr=[r[f"{key}_sem"] for r in rs], ls="-", lw=1, ms=6, capsize=2, **style[shape])
        if disk:
            ax.plot([1.0], [disk[0][f"{key}_mean"]], marker="D", color="k", ls="none", ms=6, label="disks (alpha = 1)")
        ax.set_xlabel(r"aspect ratio $\alpha$")
        ax.set_ylabel(ylab)
    for z in (4.0, 6.0):
        axes[0].axhline(z, ls="--", color="gray", lw=1)
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def store_label(path):
    return os.path.basename(path)


def main(argv=None):
    ap = F.figure_parser(__doc__, "fig1")
    ap.add_argument("--n", type=int, help="particles (divisible by 3)")
    ap.add_argument("--seeds", help="seeds, e.g. 0-99 or 0,3,7")
    ap.add_argument("--alphas", help="comma-separated aspect ratios (1 -> disks)")
    ap.add_argument("--vtol", type=float, default=1e-12)
    ap.add_argument("--compare", help="CSV of reference values (shape, alpha, phi_J, phi_J_sem, z_J, z_J_sem)")
    ap.add_argument("--compare-label", default="reference", help="name of the reference in the table")
    args = F.finish_args(ap.parse_args(argv))
    base = FULL if args.full else QUICK
    alphas = tuple(float(a) for a in args.alphas.split(",")) if args.alphas else base["alphas"]
    n = args.n or base["n"]
    if not args.plot_only:
        F.run_into(grid(n, args.seeds or base["seeds"], alphas, args.vtol), args, f"fig1 N={n}")
    else:
        F.run_into([], args, "fig1")
    # plot-only: everything the store holds (or what --n / --alphas select); else the grid's points
    match = {"n": args.n} if args.plot_only else {"n": n}
    with Store(args.store) as s:
        rows = [r for r in F.jam_table(s, **match)
                if (args.plot_only and not args.alphas) or r["alpha"] in alphas]
    if not rows:
        raise SystemExit(f"{args.store} holds no jam task" + (f" with N = {match['n']}" if match["n"] else ""))
    csv_path = F.write_csv(F.out_path(args, "fig1_onset", "csv"), COLUMNS, rows)
    png = F.out_path(args, "fig1_onset", "png")
    md = F.out_path(args, "fig1_onset", "md")
    reference = F.read_onset_reference(args.compare) if args.compare else None
    with open(md, "w") as fh:
        fh.write(f"Jamming onset, {store_label(args.store)} (mean ± standard error over the converged seeds; "
                 "alpha = 1: disks; z_J after rattler removal)\n\n")
        fh.write(F.onset_markdown(rows, reference, args.compare_label))
    ns = sorted({r["n"] for r in rows})
    counts = sorted({r["count"] for r in rows})
    fig1(rows, png, f"Jamming onset, N = {', '.join(map(str, ns))}, {counts[0]}-{counts[-1]} seeds per point, "
                    f"V/N in [vtol, 2 vtol] (error bars: standard errors)")
    print("\nJamming onset (alpha = 1: disks; z_J after rattler removal; mean +- sem over converged seeds)")
    hdr = (f"{'shape':8s} {'alpha':>6s} {'N':>4s} {'ok':>4s} {'fail':>4s} {'phi_J':>19s} {'z_J':>15s} "
           f"{'Nc/Nc_iso':>9s} {'N_r':>6s} {'N_u':>6s} {'t/jam':>7s}")
    print(hdr + "\n" + "-" * len(hdr))
    for r in rows:
        print(f"{r['shape']:8s} {r['alpha']:6g} {r['n']:4d} {r['count']:4d} {r['failed']:4d} "
              f"{r['phi_J_mean']:9.5f}+-{r['phi_J_sem']:8.5f} {r['z_J_mean']:6.3f}+-{r['z_J_sem']:6.3f} "
              f"{r['Nc_over_Nc_iso_mean']:9.4f} {r['rattlers_mean']:6.2f} {r['N_u_mean']:6.2f} "
              f"{r['wall_time_mean']:6.1f}s")
    print(f"wrote {png}, {csv_path}, {md}")
    return rows


if __name__ == "__main__":
    main()
