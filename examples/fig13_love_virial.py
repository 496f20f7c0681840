"""Fig. 13 of the paper: Love against virial shear stress of dimers at phi - phi_J = 1e-3, alpha = 1.1 and 1.5,
with the third candidate, the virial summed over monomer pairs.

Three definitions, all from the same relaxed states:
  V  virial over particle centres (Eq. 20): the stress of rigid dimers (at
     force and torque balance, L^-2 dV/dgamma); every other figure uses it;
  L  Love (Eq. 21) with the contact point on the line of the two monomer
     centres (dividing it in the ratio of the diameters): one point for both
     particles, so p_ij - p_ji = -r_ij and L = V to rounding;
  M  the virial over monomer pairs (branch vectors between monomer centres),
     which leaves out the stress carried by the rigid bond inside each dimer
     (pyjam.measure.monomer_virial_stress, bond_tension_stress). The paper's
     Fig. 13 "V" differs from its "L" as M differs from V here, so it is most
     likely this sum.

    python -P examples/fig13_love_virial.py           # quick (shared store)
    python -P examples/fig13_love_virial.py --full

Writes ``fig13_love_virial.png`` and ``.csv`` to ``--out``.
"""
from __future__ import annotations


import numpy as np

from pyjam import figures as F
from pyjam.ensemble import Store

DPHI = 1e-3
ALPHAS = (1.1, 1.5)


def fig13(runs, spec, out, dphi=DPHI, tag=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    rows, summary = [], []
    for alpha, rs in F.by_alpha(runs, "dimer", dphi):
        if alpha not in ALPHAS:
            continue
        c = "red" if alpha == 1.1 else "blue"
        g, v, _, _ = F.mean_curve(rs, "sigma_xy", jammed_only=True)
        _, lo, _, _ = F.mean_curve(rs, "sigma_xy_love", jammed_only=True)
        _, m, _, _ = F.mean_curve(rs, "sigma_xy_monomer", jammed_only=True)
        ax.plot(g, v, color=c, lw=1.4, label=rf"V (centres), $\alpha$ = {alpha:g}")
        ax.plot(g, lo, color=c, lw=0.8, ls="--", label=rf"L (Love), $\alpha$ = {alpha:g}")
        ax.plot(g, m, color=c, lw=1.0, ls=":", label=rf"M (monomer pairs), $\alpha$ = {alpha:g}")
        rows += [(alpha, len(rs), gi, a, b, cc) for gi, a, b, cc in zip(*F.thin(g, v, lo, m))]
        yv = F.ensemble_yield_stress(rs, "sigma_xy")
        ym = F.ensemble_yield_stress(rs, "sigma_xy_monomer")
        small = (g > 0) & (g < 0.2) & np.isfinite(v)
        love_dev = max(float(np.nanmax(np.abs(np.stack([r.sigma_xy_love - r.sigma_xy for r in rs])))), 0.0)
        summary.append((alpha, len(rs), yv["value"], ym["value"], ym["value"] / yv["value"],
                        float(np.mean(m[small]) / np.mean(v[small])) if small.any() else np.nan, love_dev))
    ax.set_xlabel(r"$\gamma$")
    ax.set_ylabel(r"$\Sigma_{xy}$ ($\epsilon/b^2$)")
    ax.legend(fontsize=7)
    ax.set_title(rf"dimers, $\phi - \phi_J = {dphi:g}$, N = {spec.n_dimer}, {len(spec.seeds)} seeds "
                 "(jammed states)", fontsize=9)
    fig.tight_layout()
    fig.savefig(F.tagged(out, "fig13_love_virial", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig13_love_virial", "csv", tag),
                 ["alpha", "runs", "gamma", "sigma_xy_virial", "sigma_xy_love", "sigma_xy_monomer_pairs"], rows)
    return summary


def main(argv=None):
    ap = F.figure_parser(__doc__, "shear")
    F.add_shear_args(ap)
    args = F.finish_args(ap.parse_args(argv))
    spec = F.shear_spec(args)

    F.run_into(F.shear_study(spec, shapes=("dimer",), alphas=ALPHAS, dphis=(DPHI,)), args, "fig13 shear runs")
    with Store(args.store) as s:
        runs, counts = F.shear_runs(s, spec, shape="dimer", dphi=DPHI)
    summary = fig13(runs, spec, args.out, tag=args.tag)
    print("alpha  runs  Sigma^y (V)   Sigma^y (M)   M/V plateau  M/V gamma<0.2  max|L - V|")
    for s in summary:
        print(f"{s[0]:5g}  {s[1]:3d}   {s[2]:.3e}     {s[3]:.3e}     {s[4]:.3f}        {s[5]:.3f}          {s[6]:.1e}")
    print(f"runs: {counts}; wrote {F.out_path(args, 'fig13_love_virial', 'png')} and its CSV")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
