"""Fig. 6 of the paper: contact number z - z_J against phi - phi_J for ellipses and dimers (Eq. 5).

Same grid and store as ``fig5_shear_modulus.py`` (the ladders record z at every
rung; whichever of the two scripts runs first computes them, the other only
plots). z is ``2 N_c / (N - N_r)`` after recursive rattler removal, z_J each
packing's own value at onset. At N = 48 one contact changes z by 2/N' ~ 0.04,
so z - z_J is 0 for most seeds below dphi ~ 1e-3 (ellipses); means are taken
as they are, only positive means are drawn and fitted.

Fits: <z - z_J> = z0 dphi^beta over the fit window (1e-3 ... 1e-1 quick,
1e-4 ... 1e-2 with ``--full``; bootstrap over seeds); for ellipses also z0 at
the paper's beta = 1 against its z0 = 6.3 (alpha - 1)^-0.35, and the collapse
(z - z_J)(alpha - 1)^0.35 / dphi.

    python -P examples/fig6_contact_number.py            # quick (same options as fig5)
    python -P examples/fig6_contact_number.py --full

Writes ``fig6_contact_number.png`` and ``fig6_fits.csv`` to ``--out``.
"""
from __future__ import annotations

import os

import numpy as np

from pyjam import figures as F
from pyjam.ensemble import Store


def fig6(rows, spec, path):
    """z - z_J against dphi (left) and the ellipse collapse (z - z_J)(alpha - 1)^0.35 / dphi (right)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    ax = axes[0]
    F.plot_response(ax, rows, spec, "dz")
    xs = np.logspace(-5, -1, 20)
    for a in spec.alphas_ellipse:
        if a != 1.0:
            ax.plot(xs, 6.3 * xs / (a - 1) ** 0.35, ":", color="gray", lw=0.7)
    F.slope_guides(ax, 1e-3, 1e-2)
    ax.set_ylabel(r"$z - z_J$")
    ax.set_ylim(1e-4, 10)
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    ax.set_title("z - z_J (open: ellipses, filled: dimers; dotted: the paper's 6.3 dphi/(alpha-1)^0.35)", fontsize=8)
    ax = axes[1]
    F.plot_response(ax, rows, spec, "dz", collapse=0.35)
    ax.axhline(6.3, color="gray", ls="-.", lw=1)
    ax.set_ylabel(r"$(z - z_J)\,(\alpha-1)^{0.35} / (\phi-\phi_J)$")
    ax.set_title("ellipse collapse (paper: 6.3 at small dphi)", fontsize=8)
    ax.legend(fontsize=6, loc="lower left")
    fig.suptitle(f"Fig. 6: ellipses N = {spec.n_ellipse}, dimers N = {spec.n_dimer}, {spec.seeds} seeds "
                 "(mean +- sem; only positive means drawn; one contact = 2/N')", fontsize=10)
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
    table = F.response_fit_table(rows, spec, "dz", args.bootstrap)
    law = F.amplitude_law(table, 0.35)
    csv_path = F.write_csv(os.path.join(args.out, "fig6_fits.csv"), list(table[0]), table)
    png = os.path.join(args.out, "fig6_contact_number.png")
    fig6(rows, spec, png)
    F.print_fit_table(table, "Contact number z - z_J (Eq. 5)", "z0")
    ell = [r for r in table if r["shape"] == "ellipse"]
    if ell:
        print("ellipses, z0 at beta = 1 times (alpha-1)^0.35 (paper: 6.3): "
              + ", ".join(f"alpha {r['alpha']:g}: {r['collapse']:.3g}" for r in ell))
    if law:
        print(f"ellipses, z0(beta = 1) ~ (alpha-1)^-x over {law['n_alpha']} alphas: x = {law['exponent']:.3f} +- "
              f"{law['exponent_se']:.3f} (paper 0.35), prefactor {law['prefactor']:.3g}")
    print("paper: ellipses beta = 1, z0 = 6.3 (alpha-1)^-0.35; dimers and disks beta = 0.5.")
    print(f"wrote {png}, {csv_path}")
    return table


if __name__ == "__main__":
    main()
