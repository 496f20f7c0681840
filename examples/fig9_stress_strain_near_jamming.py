"""Fig. 9 of the paper: shear stress against strain close to jamming, phi - phi_J = 1e-3, with the plastic
plateau of dimers and its end gamma_p.

Top: the mean over seeds of Sigma_xy (solid: all states, as the paper
plots; dotted: jammed states only), insets at small strain. Bottom: the
fraction of runs whose state is unjammed (no contact network or zero
pressure) at each strain: small packings this close to jamming unjam under
shear and re-jam (see fig9_finite_size.py). gamma_p is the second breakpoint
of a three-piece linear fit of the jammed-only mean curve up to its first
crossing of Sigma^y (pyjam.measure.plastic_plateau), reported when the
middle piece is flat.

    python -P examples/fig9_stress_strain_near_jamming.py          # quick (shared store)
    python -P examples/fig9_stress_strain_near_jamming.py --full

Writes ``fig9_stress_strain.png``, ``fig9_stress_strain.csv`` and ``fig9_gamma_p.csv`` to ``--out``.
"""
from __future__ import annotations


import numpy as np

from pyjam import figures as F
from pyjam.ensemble import Store
from pyjam.measure import plastic_plateau

DPHI = 1e-3


def fig9(runs, spec, out, dphi=DPHI, small=0.1, tag=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(2, 2, figsize=(11, 6.2), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    rows, prow = [], []
    for col, shape, name in zip((0, 1), ("ellipse", "dimer"), ("(a) ellipses", "(b) dimers")):
        ax, axu = axs[0, col], axs[1, col]
        ins = ax.inset_axes([0.08, 0.55, 0.38, 0.4])
        for alpha, rs in F.by_alpha(runs, shape, dphi):
            c = F.color(alpha)
            g, m, e, _ = F.mean_curve(rs, "sigma_xy")
            _, mj, _, cnt = F.mean_curve(rs, "sigma_xy", jammed_only=True)
            _, unj, _, _ = F.mean_curve(rs, "jammed")
            unj = 1 - unj
            ax.plot(g, m, color=c, lw=1.2, label=f"{alpha:g}")
            ax.plot(g, mj, color=c, lw=0.8, ls=":")
            k = g <= small
            ins.plot(g[k], m[k], color=c, lw=1)
            axu.plot(g, unj, color=c, lw=1)
            rows += [(shape if alpha != 1 else "disk", alpha, len(rs), gi, mi, ei, mji, ui)
                     for gi, mi, ei, mji, ui in zip(*F.thin(g, m, e, mj, unj))]
            if alpha != 1.0:
                ys = F.ensemble_yield_stress(rs)
                sy, sy_err = ys["value"], ys["stderr"]
                ok = np.isfinite(mj)
                try:
                    pp = plastic_plateau(g[ok], mj[ok], sy)
                except ValueError:
                    pp = None
                if pp is not None and pp.plateau and shape == "dimer":
                    ax.axvline(pp.gamma_p, color=c, lw=0.6, ls="--")
                prow.append((shape, alpha, len(rs), sy, sy_err, np.nan if pp is None else pp.gamma_p,
                             np.nan if pp is None else pp.gamma_e, np.nan if pp is None else pp.slopes[1],
                             np.nan if pp is None else pp.slopes[2], float(np.mean(unj))))
        ax.set_title(name)
        ins.tick_params(labelsize=6)
        F.legend_or_note(ax, title=r"$\alpha$", fontsize=8, loc="lower right")
        axu.set_xlabel(r"$\gamma$")
        axu.set_ylim(-0.02, 1.02)
    axs[0, 0].set_ylabel(r"$\Sigma_{xy}$ ($\epsilon/b^2$)")
    axs[1, 0].set_ylabel("unjammed\nfraction")
    fig.suptitle(rf"$\phi - \phi_J = {dphi:g}$; {spec.label()}; dotted: jammed states only", fontsize=9)
    fig.tight_layout()
    fig.savefig(F.tagged(out, "fig9_stress_strain", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig9_stress_strain", "csv", tag),
                 ["shape", "alpha", "runs", "gamma", "sigma_xy_mean", "sigma_xy_sem", "sigma_xy_mean_jammed",
                  "unjammed_fraction"], rows)
    F.write_csv(F.tagged(out, "fig9_gamma_p", "csv", tag),
                 ["shape", "alpha", "runs", "sigma_y", "sigma_y_err", "gamma_p", "gamma_e", "plateau_slope",
                  "rise_slope", "unjammed_fraction"], prow)
    return prow


def main(argv=None):
    ap = F.figure_parser(__doc__, "shear")
    F.add_shear_args(ap)
    args = F.finish_args(ap.parse_args(argv))
    spec = F.shear_spec(args)

    F.run_into(F.shear_study(spec, dphis=(DPHI,)), args, "fig9 shear runs")
    with Store(args.store) as s:
        runs, counts = F.shear_runs(s, spec, dphi=DPHI)
    prow = fig9(runs, spec, args.out, tag=args.tag)
    print("shape    alpha  Sigma^y             gamma_p   gamma_e   plateau slope  unjammed")
    for r in prow:
        print(f"{r[0]:7s} {r[1]:5g}  {r[3]:.3e} +- {r[4]:.1e}  {r[5]:.4f}    {r[6]:.4f}    {r[7]:+.2e}      "
              f"{r[9]:.2f}")
    print(f"runs: {counts}; wrote {F.out_path(args, 'fig9_stress_strain', 'png')} and its CSV")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
