"""Contact number z - z_J against phi - phi_J for ellipses and dimers (the paper's Fig. 6, Eq. 5).

Same packings and ladders as ``fig5_shear_modulus.py`` (this script imports
it, and reuses its cached ``response_raw_<tag>.csv`` when the settings
match; otherwise it computes the data, which also serves fig5). z is
``2 N_c / (N - N_r)`` after recursive rattler removal; z_J is each packing's
own value at onset (``jam_result.z_J``), phi_J likewise. At N = 48 one contact
changes z by 2/N' ~ 0.04, so z - z_J is 0 for most seeds below dphi ~ 1e-3
(ellipses) and can be -0.04 when a contact opens; means are taken as they
are, only positive means are drawn and fitted.

Fits: <z - z_J> = z0 dphi^beta over the fit window (bootstrap over seeds;
default 1e-3 ... 1e-1 in quick mode and 1e-4 ... 1e-2 with --full, where the
mean is resolved: the paper's law gives less than one contact per packing at
N = 48 below dphi ~ 1e-3);
for ellipses also z0 at the paper's beta = 1 against the paper's
z0 = 6.3 (alpha - 1)^-0.35, and the collapse (z - z_J)(alpha - 1)^0.35 / dphi.

    python -P examples/fig6_contact_number.py            # quick (same options as fig5)
    python -P examples/fig6_contact_number.py --full

Outputs: ``fig6_contact_number.png``, ``fig6_fits.csv``.
"""
from __future__ import annotations

import argparse
import os
import sys

# One BLAS thread per process (set before numpy loads OpenBLAS): with 2 workers on 2 cores,
# multithreaded eigh oversubscribes the machine (measured 10-25x slower modes/eigh at N = 480).
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))   # python -P does not add it

import fig5_shear_modulus as f5  # noqa: E402


def plot_fig6(rows, cfg, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    ax = axes[0]
    f5.plot_family(ax, rows, cfg, "dz")
    xs = np.logspace(-5, -1, 20)
    for a in cfg["alphas_ellipse"]:
        if a != 1.0:
            ax.plot(xs, 6.3 * xs / (a - 1) ** 0.35, ":", color="gray", lw=0.7)
    f5.slope_guides(ax, 1e-3, 1e-2)
    ax.set_ylabel(r"$z - z_J$")
    ax.set_ylim(1e-4, 10)
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    ax.set_title("z - z_J (open: ellipses, filled: dimers; dotted: the paper's 6.3 dphi/(alpha-1)^0.35)", fontsize=8)
    ax = axes[1]
    f5.plot_family(ax, rows, cfg, "dz", collapse=0.35)
    ax.axhline(6.3, color="gray", ls="-.", lw=1)
    ax.set_ylabel(r"$(z - z_J)\,(\alpha-1)^{0.35} / (\phi-\phi_J)$")
    ax.set_title("ellipse collapse (paper: 6.3 at small dphi)", fontsize=8)
    ax.legend(fontsize=6, loc="lower left")
    fig.suptitle(f"Fig. 6: ellipses N = {cfg['n_ellipse']}, dimers N = {cfg['n_dimer']}, {cfg['seeds']} seeds "
                 f"(mean +- sem; only positive means drawn; one contact = 2/N')", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    f5.add_arguments(ap)
    args = ap.parse_args(argv)
    cfg = f5.resolve(args)
    print(f"fig6_contact_number: {cfg}", flush=True)
    rows = f5.collect(cfg, args.workers, args.out, args.recompute)
    table = f5.fit_table(rows, cfg, "dz", args.bootstrap)
    law = f5.amplitude_law(table, 0.35)
    csv_path = os.path.join(args.out, "fig6_fits.csv")
    f5.write_table(table, csv_path)
    png = os.path.join(args.out, "fig6_contact_number.png")
    plot_fig6(rows, cfg, png)
    f5.print_table(table, "Contact number z - z_J (Eq. 5)", "z0")
    f5.print_collapse(table, law, "z0", 0.35, 6.3)
    print("paper: ellipses beta = 1, z0 = 6.3 (alpha-1)^-0.35 (+-0.1 in the exponent); dimers and disks "
          "beta = 0.5.")
    print(f"wrote {png}, {csv_path}")
    return table


if __name__ == "__main__":
    main()
