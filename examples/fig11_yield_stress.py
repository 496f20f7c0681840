"""Fig. 11 of the paper: the yield stress Sigma^y against aspect ratio at phi - phi_J = 1e-1, 1e-2 and 1e-3.

Sigma^y of one run is the mean shear stress (virial) over its plateau
window: the end of the run, starting between the last half and the last
quarter of the strain range where the MSER rule cuts off any remaining
rise; unjammed states are left out (pyjam.measure.yield_stress). Points
are means over seeds with their standard error; the table also gives the
typical within-run (batch-means) error and how many runs reached a plateau
without a significant trend, and what each point cost (median seconds per
step, CPU hours summed over its runs).

    python -P examples/fig11_yield_stress.py           # quick (shared store)
    python -P examples/fig11_yield_stress.py --full

Writes ``fig11_yield_stress.png`` and ``.csv`` to ``--out``.
"""
from __future__ import annotations


from pyjam import figures as F
from pyjam.ensemble import Store


def fig11(runs, spec, out, dphis, tag=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, len(dphis), figsize=(4 * len(dphis), 3.8))
    rows = []
    for ax, dphi, letter in zip(axs, dphis, "abc"):
        for shape, marker in (("ellipse", "o"), ("dimer", "s")):
            pts = []
            for alpha, rs in F.by_alpha(runs, shape, dphi):
                y = F.ensemble_yield_stress(rs)
                unj = sum(r.unjammed_fraction for r in rs) / len(rs)
                cost = F.run_cost(rs)
                pts.append((alpha, y["value"], y["stderr"]))
                if shape == "ellipse" or alpha != 1.0:
                    rows.append((shape if alpha != 1 else "disk", alpha, dphi, len(rs), y["value"], y["stderr"],
                                 y["within"], y["plateau"], y["skipped"], unj, cost["s_per_step"],
                                 cost["cpu_s"] / 3600))
            if pts:
                a_, v, e = zip(*pts)
                ax.errorbar(a_, v, yerr=e, fmt=marker + "-", mfc="none" if shape == "ellipse" else None, ms=5,
                            capsize=2, label=shape + "s", color="k" if shape == "ellipse" else "C3")
        ax.set_title(rf"({letter}) $\phi - \phi_J = {dphi:g}$", fontsize=9)
        ax.set_xlabel(r"$\alpha$")
        ax.set_ylim(bottom=0)
    axs[0].set_ylabel(r"$\Sigma^y$ ($\epsilon/b^2$)")
    axs[0].legend(fontsize=8)
    fig.suptitle(spec.label(), fontsize=9)
    fig.tight_layout()
    fig.savefig(F.tagged(out, "fig11_yield_stress", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig11_yield_stress", "csv", tag),
                 ["shape", "alpha", "dphi", "runs", "sigma_y", "sigma_y_sem", "within_run_err", "runs_with_plateau",
                  "runs_skipped", "unjammed_fraction", "s_per_step_median", "cpu_hours"], rows)
    return rows


def main(argv=None):
    ap = F.figure_parser(__doc__, "shear")
    F.add_shear_args(ap)
    args = F.finish_args(ap.parse_args(argv))
    spec = F.shear_spec(args)

    F.run_into(F.shear_study(spec), args, "fig11 shear runs")
    with Store(args.store) as s:
        runs, counts = F.shear_runs(s, spec)
    rows = fig11(runs, spec, args.out, spec.dphis, tag=args.tag)
    print("shape    alpha  dphi    runs  Sigma^y              within-run  plateau  skipped  unjammed  s/step  CPU h")
    for r in rows:
        print(f"{r[0]:7s} {r[1]:5g}  {r[2]:<6g}  {r[3]:3d}   {r[4]:.3e} +- {r[5]:.1e}  {r[6]:.1e}     {r[7]:3d}      "
              f"{r[8]:3d}    {r[9]:.2f}      {r[10]:.3f}   {r[11]:.2f}")
    print(f"runs: {counts}; wrote {F.out_path(args, 'fig11_yield_stress', 'png')} and its CSV")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
