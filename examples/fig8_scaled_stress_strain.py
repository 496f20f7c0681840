"""Fig. 8 of the paper: the stress-strain curves of Fig. 7 scaled, Sigma/Sigma^y against gamma G/Sigma^y,
with G_int / G (inset of panel a).

G is the mean over seeds of the start states' linear shear modulus (Hessian
route), Sigma^y the mean over seeds of each run's plateau estimate
(pyjam.measure.yield_stress). G_int is the secant modulus of the mean curve up
to the yield stress, (Sigma^y - Sigma_xy(0)) / gamma_y with gamma_y its first
crossing of Sigma^y (pyjam.measure.secant_modulus): the mean slope of the
scaled curve below 1. The spread of G_int / G over seeds (each run's curve
against its own G and Sigma^y) is reported too.

Same grid and store as Fig. 7 (the shared shear study; whichever script runs
first computes the runs, the others only plot).

    python -P examples/fig8_scaled_stress_strain.py           # quick (shared store with Fig. 7)
    python -P examples/fig8_scaled_stress_strain.py --full

Writes ``fig8_scaled_stress_strain.png`` and ``fig8_g_int.csv`` to ``--out``.
"""
from __future__ import annotations


import numpy as np

from pyjam import figures as F
from pyjam.ensemble import Store
from pyjam.measure import combine_runs, scaled_curve, secant_modulus

DPHI = 1e-1


def scaling(rs):
    """G, Sigma^y (+- error), G_int/G of the mean curve, and the per-run G_int/G (mean, sem)."""
    g = float(np.nanmean([r.modulus for r in rs]))
    ys = F.ensemble_yield_stress(rs)
    sy, sy_err = ys["value"], ys["stderr"]
    gam, mean, _, _ = F.mean_curve(rs, "sigma_xy")
    if not (np.isfinite(sy) and sy > 0 and np.isfinite(g) and g > 0):      # runs too short for Sigma^y, or G <= 0
        return {"G": g, "sigma_y": sy, "sigma_y_err": sy_err, "G_int_over_G": np.nan, "gamma_y": np.nan,
                "per_run": np.nan, "per_run_err": np.nan, "curve": None}
    g_int, gamma_y = secant_modulus(gam, mean, sy)
    per_run = []
    for r in rs:
        if np.isfinite(r.modulus) and r.modulus > 0 and r.jammed.sum() > 100:
            per_run.append(secant_modulus(r.gamma, r.sigma_xy, r.yield_stress().value)[0] / r.modulus)
    pr, pr_err, _ = combine_runs(per_run)
    return {"G": g, "sigma_y": sy, "sigma_y_err": sy_err, "G_int_over_G": g_int / g, "gamma_y": gamma_y,
            "per_run": pr, "per_run_err": pr_err, "curve": (gam, mean)}


def fig8(runs, spec, out, dphi=DPHI, tag=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    rows = []
    inset = axs[0].inset_axes([0.55, 0.12, 0.4, 0.35])
    for ax, shape, name in zip(axs, ("ellipse", "dimer"), ("(a) ellipses", "(b) dimers")):
        for alpha, rs in F.by_alpha(runs, shape, dphi):
            s = scaling(rs)
            if s["curve"] is not None:
                x, y = scaled_curve(*s["curve"], s["G"], s["sigma_y"])
                ax.plot(x, y, color=F.color(alpha), lw=1.2, label=f"{alpha:g}")
            if shape == "ellipse" or alpha != 1.0:          # disks once
                rows.append((shape if alpha != 1 else "disk", alpha, len(rs), s["G"], s["sigma_y"], s["sigma_y_err"],
                             s["gamma_y"], s["G_int_over_G"], s["per_run"], s["per_run_err"]))
            if shape == "ellipse":
                inset.errorbar([alpha], [s["G_int_over_G"]], yerr=[s["per_run_err"]], fmt="o", mfc="none",
                               color=F.color(alpha) or "k")
        ax.axhline(1.0, color="0.6", lw=0.6)
        ax.set_xlim(0, 6)
        ax.set_title(name)
        ax.set_xlabel(r"$\gamma G / \Sigma^y$")
        F.legend_or_note(ax, title=r"$\alpha$", fontsize=8, loc="lower right" if shape == "dimer" else "upper left")
    inset.set_xlabel(r"$\alpha$", fontsize=7)
    inset.set_ylabel(r"$G_{int}/G$", fontsize=7)
    inset.tick_params(labelsize=6)
    axs[0].set_ylabel(r"$\Sigma_{xy} / \Sigma^y$")
    fig.suptitle(rf"$\phi - \phi_J = {dphi:g}$; {spec.label()}", fontsize=9)
    fig.tight_layout()
    fig.savefig(F.tagged(out, "fig8_scaled_stress_strain", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig8_g_int", "csv", tag),
                 ["shape", "alpha", "runs", "G", "sigma_y", "sigma_y_err", "gamma_y", "G_int_over_G_mean_curve",
                  "G_int_over_G_per_run", "G_int_over_G_per_run_sem"], rows)
    return rows


def main(argv=None):
    ap = F.figure_parser(__doc__, "shear")
    F.add_shear_args(ap)
    args = F.finish_args(ap.parse_args(argv))
    spec = F.shear_spec(args)
    F.run_into(F.shear_study(spec, dphis=(DPHI,)), args, "fig8 shear runs")
    with Store(args.store) as s:
        runs, counts = F.shear_runs(s, spec, dphi=DPHI)
    rows = fig8(runs, spec, args.out, tag=args.tag)
    print("shape    alpha   G          Sigma^y      gamma_y   G_int/G (mean curve)  per run")
    for r in rows:
        print(f"{r[0]:7s} {r[1]:5g}  {r[3]:.3e}  {r[4]:.3e}  {r[6]:.4f}    {r[7]:.3f}               "
              f"{r[8]:.3f} +- {r[9]:.3f}")
    print(f"runs: {counts}; wrote {F.out_path(args, 'fig8_scaled_stress_strain', 'png')} and its CSV")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
