"""Fig. 6 of the paper: contact number z - z_J against phi - phi_J for ellipses and dimers (Eq. 5).

Same grid and store as ``fig5_shear_modulus.py`` (and as ``pyjam jam`` followed
by ``pyjam ladder``: the ladders record z at every rung; whichever runs first
computes them, the others only plot). z is ``2 N_c / (N - N_r)`` after
recursive rattler removal, z_J each packing's own value at onset. At N = 48 one
contact changes z by 2/N' ~ 0.04, so z - z_J is 0 for most seeds below dphi ~
1e-3 (ellipses); means are taken as they are, only positive means are drawn
and fitted.

``--plot-only`` computes nothing and plots every series the store holds
(``--shape`` selects one shape); it only reads, so it is fine while another
process writes the store.

Fits: <z - z_J> = z0 dphi^beta over the scaling window (``--fit``, default
1e-3,1e-2), weights 1 / (relative standard error)^2 (floored at
``--rel-floor``), bootstrap over seeds; also z0 at the paper's exponent
(ellipses: beta = 1 and z0 = 6.3 (alpha - 1)^-0.35). Local slopes
d log <z - z_J> / d log dphi between adjacent rungs.

    python -P examples/fig6_contact_number.py            # quick (same options as fig5)
    python -P examples/fig6_contact_number.py --full
    python -P examples/fig6_contact_number.py --store fig56_dimers_N240.h5 --plot-only --tag dimers_N240

Writes to ``--out``: ``fig6_contact_number[_TAG].png``, ``fig6_fits[_TAG].csv``
and ``.md``, ``fig6_means[_TAG].csv`` (z - z_J per rung over seeds),
``fig6_slopes[_TAG].csv``.
"""
from __future__ import annotations

import numpy as np

from pyjam import figures as F


def fig6(rows, series, fits, window, path, title, slope_step=1):
    """z - z_J against dphi with the fits; local slopes; the ellipse collapse (z - z_J)(alpha - 1)^0.35 / dphi."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ellipses = [a for s, a, _ in series if s == "ellipse"]
    fig, axes = plt.subplots(1, 3 if ellipses else 2, figsize=(17 if ellipses else 12, 5))
    ax = axes[0]
    F.plot_response(ax, rows, "dz", series=series, fits=fits)
    xs = np.logspace(-7, -1, 20)
    for a in ellipses:
        ax.plot(xs, 6.3 * xs / (a - 1) ** 0.35, ":", color="gray", lw=0.7)
    ax.axvspan(window[0], window[1], color="gray", alpha=0.12, lw=0)
    F.slope_guides(ax, 1e-3, 1e-2)
    ax.set_ylabel(r"$z - z_J$")
    ax.set_ylim(1e-4, 10)
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    ax.set_title("z - z_J: mean +- sem (open: ellipses, filled: dimers);\nthick: fits over the shaded window"
                 + ("; dotted: the paper's 6.3 dphi/(alpha-1)^0.35" if ellipses else ""), fontsize=7)
    ax = axes[1]
    F.plot_local_slopes(ax, rows, "dz", series=series, window=window, step=slope_step)
    ax.set_ylabel(r"$d\log\langle z - z_J\rangle / d\log(\phi-\phi_J)$")
    ax.set_title(f"local slopes between rungs {slope_step} apart (paper: 1 ellipses, 0.5 dimers and disks)",
                 fontsize=7)
    if ellipses:
        ax = axes[2]
        F.plot_response(ax, rows, "dz", collapse=0.35, series=series)
        ax.axhline(6.3, color="gray", ls="-.", lw=1)
        ax.set_ylabel(r"$(z - z_J)\,(\alpha-1)^{0.35} / (\phi-\phi_J)$")
        ax.set_title("ellipse collapse (paper: 6.3 at small dphi)", fontsize=8)
        ax.legend(fontsize=6, loc="lower left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    return F.response_main(argv, __doc__, quantity="dz", stem="fig6", picture="fig6_contact_number", draw=fig6,
                           amp="z0", exponent=0.35, paper_amp=6.3, heading="Contact number z - z_J (Eq. 5)",
                           note="; one contact = 2/N'")


if __name__ == "__main__":
    main()
