"""Fig. 5 of the paper: shear modulus G against phi - phi_J for ellipses and dimers (Eq. 4).

Grid (shared with ``fig6_contact_number.py``, same store): for every shape,
aspect ratio alpha and seed a jam task (:func:`pyjam.jam`, vtol = 1e-12) and a
ladder task that compresses the onset packing along ONE ladder
(:func:`pyjam.compression_ladder`, each rung from the previous one, FIRE to a
largest generalized force of 1e-13) to phi_J + dphi for dphi = 1e-5 ... 1e-1
(2 per decade), recording at every rung the linear shear modulus G (Hessian
route), z, pressure and V/N. Everything runs through the ensemble engine into
a result store (resumable, ``--workers``, ``--dask``); the figure is plotted from
the store. alpha = 1 is computed once, as disks, and drawn in both families.

Averages are plain means over seeds (G included when negative: at small N a
sizeable fraction of fixed-box packings is unstable to shear, Dagois-Bohy et al.,
PRL 109, 095703 (2012)); error bars are standard errors. A rung that unjammed
on compression (``jammed`` False) and every later rung of that seed are left
out (counted as "lost"). Fits (:func:`pyjam.figures.power_fit`): weighted least
squares of log <G> against log dphi over the fit window (1e-4 ... 1e-2 quick,
1e-5 ... 1e-3 with ``--full``), errors by a bootstrap over seeds; for ellipses
also the amplitude at the paper's beta = 1 against its G0 = 0.6 (alpha - 1)^-0.44,
and the collapse G (alpha - 1)^0.44 / dphi.

    python -P examples/fig5_shear_modulus.py            # quick: N = 48, 8 seeds, 7 alphas (~2 min on 2 cores)
    python -P examples/fig5_shear_modulus.py --full     # ellipses N = 480, dimers N = 240, 100 seeds (days)
    python -P examples/fig5_shear_modulus.py --seeds 8 --alphas-ellipse 1.1,1.5 --alphas-dimer 1.5

Writes ``fig5_shear_modulus.png`` and ``fig5_fits.csv`` to ``--out``.
"""
from __future__ import annotations

import os

import numpy as np

from pyjam import figures as F
from pyjam.ensemble import Store


def fig5(rows, spec, path):
    """G against dphi (left) and the ellipse collapse G (alpha - 1)^0.44 / dphi (right)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    ax = axes[0]
    F.plot_response(ax, rows, spec, "G")
    xs = np.logspace(-5, -1, 20)
    for a in spec.alphas_ellipse:
        if a != 1.0:
            ax.plot(xs, 0.6 * xs / (a - 1) ** 0.44, ":", color="gray", lw=0.7)
    F.slope_guides(ax, 1e-3, 1e-3)
    ax.set_ylabel(r"$G$ ($\epsilon / b^2$)")
    ax.set_ylim(1e-6, 1)
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    ax.set_title("G (open: ellipses, filled: dimers; dotted: the paper's 0.6 dphi/(alpha-1)^0.44)", fontsize=8)
    ax = axes[1]
    F.plot_response(ax, rows, spec, "G", collapse=0.44)
    ax.axhline(0.6, color="gray", ls="-.", lw=1)
    ax.set_ylabel(r"$G\,(\alpha-1)^{0.44} / (\phi-\phi_J)$")
    ax.set_title("ellipse collapse (paper: 0.6 at small dphi)", fontsize=8)
    ax.legend(fontsize=6, loc="lower left")
    fig.suptitle(f"Fig. 5: ellipses N = {spec.n_ellipse}, dimers N = {spec.n_dimer}, {spec.seeds} seeds "
                 "(mean +- sem; only positive means drawn)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = F.figure_parser(__doc__, "response")
    F.add_response_args(ap)
    args = F.finish_args(ap.parse_args(argv))
    spec = F.response_spec(args)
    F.run_into(F.response_grid(spec), args, "fig5/6 ladders")
    with Store(args.store) as s:
        rows = F.ladder_rows(s, dphis=spec.dphis())
    table = F.response_fit_table(rows, spec, "G", args.bootstrap)
    law = F.amplitude_law(table, 0.44)
    csv_path = F.write_csv(os.path.join(args.out, "fig5_fits.csv"), list(table[0]), table)
    png = os.path.join(args.out, "fig5_shear_modulus.png")
    fig5(rows, spec, png)
    F.print_fit_table(table, "Shear modulus G (Eq. 4)", "G0")
    ell = [r for r in table if r["shape"] == "ellipse"]
    if ell:
        print("ellipses, G0 at beta = 1 times (alpha-1)^0.44 (paper: 0.6): "
              + ", ".join(f"alpha {r['alpha']:g}: {r['collapse']:.3g}" for r in ell))
    if law:
        print(f"ellipses, G0(beta = 1) ~ (alpha-1)^-x over {law['n_alpha']} alphas: x = {law['exponent']:.3f} +- "
              f"{law['exponent_se']:.3f} (paper 0.44), prefactor {law['prefactor']:.3g}")
    print("paper: ellipses beta = 1, G0 = 0.6 (alpha-1)^-0.44; dimers and disks beta = 0.5.")
    print(f"wrote {png}, {csv_path}")
    return table


if __name__ == "__main__":
    main()
