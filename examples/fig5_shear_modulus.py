"""Fig. 5 of the paper: shear modulus G against phi - phi_J for ellipses and dimers (Eq. 4).

Grid (shared with ``fig6_contact_number.py``, same store, and the same tasks as
``pyjam jam --seeds 0-K ...`` followed by ``pyjam ladder STORE``): for every
shape, aspect ratio alpha and seed a jam task (:func:`pyjam.jam`, vtol =
1e-12) and a ladder task that compresses the onset packing along ONE ladder
(:func:`pyjam.compression_ladder`, each rung from the previous one, force rule
1e-13) to phi_J + dphi (quick: 1e-5 ... 1e-1, 2 per decade; ``--full``: 1e-7 ...
1e-1, 4 per decade, the default rungs of ``pyjam ladder``), recording at every
rung the linear shear modulus G (Hessian route), z, pressure and V/N.
Everything runs through the ensemble engine into a result store (resumable,
``--workers``, ``--dask``); the figure is plotted from the store. alpha = 1 is
computed once, as disks.

``--plot-only`` computes nothing and plots every series the store holds (for
example one made by ``pyjam jam`` and ``pyjam ladder``; ``--shape`` selects one
shape); it only reads, so it is fine while another process writes the store.

Averages per rung are plain means over the seeds (G included when negative: at
small N a sizeable fraction of fixed-box packings is unstable to shear,
Dagois-Bohy et al., PRL 109, 095703 (2012)); error bars are standard errors. A
rung that unjammed on compression (or whose relaxation failed) and every later
rung of that seed are left out ("lost rungs"). Fits
(:func:`pyjam.figures.power_fit`): weighted least squares of log <G> against
log dphi over the scaling window (``--fit``, default 1e-3,1e-2), weights 1 /
(relative standard error)^2 (floored at ``--rel-floor``), errors by a bootstrap
over seeds; also the amplitude at the paper's exponent (ellipses: beta = 1 and
G0 = 0.6 (alpha - 1)^-0.44). Local slopes d log <G> / d log dphi between
adjacent rungs show where the power law holds.

    python -P examples/fig5_shear_modulus.py            # quick: N = 48, 8 seeds, 7 alphas (~2 min on 2 cores)
    python -P examples/fig5_shear_modulus.py --full     # ellipses N = 480, dimers N = 240, 100 seeds (days)
    python -P examples/fig5_shear_modulus.py --store fig56_dimers_N240.h5 --plot-only --tag dimers_N240

Writes to ``--out``: ``fig5_shear_modulus[_TAG].png`` (G with the fits; local
slopes; the ellipse collapse when there are ellipses), ``fig5_fits[_TAG].csv``
and ``.md`` (amplitude and exponent with errors per series),
``fig5_means[_TAG].csv`` (G per rung over seeds), ``fig5_slopes[_TAG].csv``.
"""
from __future__ import annotations

import numpy as np

from pyjam import figures as F


def fig5(rows, series, fits, window, path, title, slope_step=1):
    """G against dphi with the fits over ``window``; local slopes; the ellipse collapse G (alpha-1)^0.44 / dphi."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ellipses = [a for s, a, _ in series if s == "ellipse"]
    fig, axes = plt.subplots(1, 3 if ellipses else 2, figsize=(17 if ellipses else 12, 5))
    ax = axes[0]
    F.plot_response(ax, rows, "G", series=series, fits=fits)
    xs = np.logspace(-7, -1, 20)
    for a in ellipses:
        ax.plot(xs, 0.6 * xs / (a - 1) ** 0.44, ":", color="gray", lw=0.7)
    ax.axvspan(window[0], window[1], color="gray", alpha=0.12, lw=0)
    F.slope_guides(ax, 1e-3, 1e-3)
    ax.set_ylabel(r"$G$ ($\epsilon / b^2$)")
    ax.set_ylim(1e-7, 1)
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    ax.set_title("G: mean +- sem (open: ellipses, filled: dimers);\nthick: fits over the shaded window"
                 + ("; dotted: the paper's 0.6 dphi/(alpha-1)^0.44" if ellipses else ""), fontsize=7)
    ax = axes[1]
    F.plot_local_slopes(ax, rows, "G", series=series, window=window, step=slope_step)
    ax.set_ylabel(r"$d\log\langle G\rangle / d\log(\phi-\phi_J)$")
    ax.set_title(f"local slopes between rungs {slope_step} apart (paper: 1 ellipses, 0.5 dimers and disks)",
                 fontsize=7)
    if ellipses:
        ax = axes[2]
        F.plot_response(ax, rows, "G", collapse=0.44, series=series)
        ax.axhline(0.6, color="gray", ls="-.", lw=1)
        ax.set_ylabel(r"$G\,(\alpha-1)^{0.44} / (\phi-\phi_J)$")
        ax.set_title("ellipse collapse (paper: 0.6 at small dphi)", fontsize=8)
        ax.legend(fontsize=6, loc="lower left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    return F.response_main(argv, __doc__, quantity="G", stem="fig5", picture="fig5_shear_modulus", draw=fig5,
                           amp="G0", exponent=0.44, paper_amp=0.6, heading="Shear modulus G (Eq. 4)")


if __name__ == "__main__":
    main()
