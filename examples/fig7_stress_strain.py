"""Fig. 7 of the paper: shear stress against strain at phi - phi_J = 1e-1, ellipses (a) and dimers (b).

Grid (the shared shear study, :func:`pyjam.figures.shear_study`): per shape,
aspect ratio and seed a jam task, a compression to phi_J + dphi and a
:func:`pyjam.shear_run` (Lees-Edwards, the Eq. 3 rotation rule, FIRE to a largest
generalized force of 1e-13 after every step of dgamma = 1e-3), all through the
ensemble engine into one store shared by the shear figures (resumable chunk by
chunk; a second call only plots). The curves are means over seeds of the virial
Sigma_xy (particle centres, Eq. 20: for dimers the correct rigid-body stress,
equal to the Love form); the dashed line is the yield stress of dimers at
alpha = 1.3 (plateau mean, pyjam.measure.yield_stress).

    python -P examples/fig7_stress_strain.py           # quick: N = 48, 3 seeds, gamma to 0.5
    python -P examples/fig7_stress_strain.py --full    # N = 480 ellipses / 240 dimers, 10 seeds, gamma to 1

Writes ``fig7_stress_strain.png`` and ``.csv`` to ``--out``.
"""
from __future__ import annotations


import numpy as np

from pyjam import figures as F
from pyjam.ensemble import Store

DPHI = 1e-1


def fig7(runs, spec, out, dphi=DPHI, tag=""):
    """Sigma_xy(gamma) per shape and alpha; the mean curves to CSV."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    rows = []
    for ax, shape, name in zip(axs, ("ellipse", "dimer"), ("(a) ellipses", "(b) dimers")):
        for alpha, rs in F.by_alpha(runs, shape, dphi):
            g, m, e, _ = F.mean_curve(rs, "sigma_xy")
            ax.plot(g, m, color=F.color(alpha), lw=1.2, label=f"{alpha:g}")
            label = shape if alpha != 1 else "disk"
            rows += [(label, alpha, len(rs), gi, mi, ei) for gi, mi, ei in zip(*F.thin(g, m, e))]
            if shape == "dimer" and abs(alpha - 1.3) < 1e-9:
                ax.axhline(F.ensemble_yield_stress(rs)["value"], color=F.color(alpha), ls="--", lw=1)
        ax.set_title(name)
        ax.set_xlabel(r"$\gamma$")
        F.legend_or_note(ax, title=r"$\alpha$", fontsize=8)
    axs[0].set_ylabel(r"$\Sigma_{xy}$ ($\epsilon/b^2$)")
    fig.suptitle(rf"$\phi - \phi_J = {dphi:g}$; {spec.label()}", fontsize=9)
    fig.tight_layout()
    fig.savefig(F.tagged(out, "fig7_stress_strain", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig7_stress_strain", "csv", tag),
                ["shape", "alpha", "runs", "gamma", "sigma_xy_mean", "sigma_xy_sem"], rows)
    return rows


def main(argv=None):
    ap = F.figure_parser(__doc__, "shear")
    F.add_shear_args(ap)
    args = F.finish_args(ap.parse_args(argv))
    spec = F.shear_spec(args)
    F.run_into(F.shear_study(spec, dphis=(DPHI,)), args, "fig7 shear runs")
    with Store(args.store) as s:
        runs, counts = F.shear_runs(s, spec, dphi=DPHI)
    fig7(runs, spec, args.out, tag=args.tag)
    for (shape, alpha, n, _), rs in sorted(runs.items()):
        y = F.ensemble_yield_stress(rs)
        print(f"{shape:7s} alpha={alpha:<5g} N={n}: Sigma^y = {y['value']:.4e} +- {y['stderr']:.1e} ({y['runs']} runs, "
              f"plateau in {y['plateau']}); G = {np.nanmean([r.modulus for r in rs]):.4e}")
    print(f"runs: {counts}; wrote {F.out_path(args, 'fig7_stress_strain', 'png')} and its CSV")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
