"""The figures' drawing: the paper's colours and markers, the response panels of Figs. 5-6, slope guides, and
an honest empty panel. matplotlib is imported inside the functions (``import pyjam.figures`` stays light).
"""
from __future__ import annotations

import math

import numpy as np

from .stats import column_stats, seed_matrix, series_of, slope_rows

__all__ = ["ALPHA_COLORS", "color", "MARKERS", "legend_or_note", "plot_response", "plot_local_slopes",
           "slope_guides"]


#: The paper's colours per aspect ratio (Figs. 7-10).
ALPHA_COLORS = {1.0: "black", 1.05: "red", 1.1: "green", 1.2: "blue", 1.3: "gold", 1.4: "darkviolet",
                1.5: "cyan"}


def color(alpha):
    """The paper's colour of an aspect ratio (None if it has none)."""
    return ALPHA_COLORS.get(round(float(alpha), 3), None)


#: Markers of the response figures per aspect ratio.
MARKERS = {1.0: "o", 1.002: "s", 1.01: "D", 1.05: "^", 1.1: "<", 1.5: "v", 2.0: ">"}


def legend_or_note(ax, note="no runs in the store", **kwargs):
    """A legend if the panel has labelled curves, else ``note`` in its middle (a partial study, e.g. a
    shape or compression not computed yet, leaves a panel empty: say so rather than draw a blank)."""
    if ax.get_legend_handles_labels()[0]:
        return ax.legend(**kwargs)
    return ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.4")


def _series_color(series, shape, alpha):
    import matplotlib.pyplot as plt
    if shape == "disk":
        return "k"
    alist = sorted({a for _, a, _ in series})
    return plt.get_cmap("viridis")(alist.index(alpha) / max(len(alist) - 1, 1))


def plot_response(ax, rows, quantity, collapse=None, series=None, fits=None):
    """Mean +- sem of ``quantity`` against dphi per series (ellipses open, dimers filled, disks black).

    With ``collapse`` (an exponent x): ellipses only, ``Q (alpha - 1)^x / dphi``.
    ``fits``: rows of :func:`response_fit_table`, drawn over their windows.
    """
    series = series_of(rows) if series is None else series
    fit_of = {(f["shape"], f["alpha"], f["n"]): f for f in (fits or [])}
    for shape, alpha, n in series:
        dphis, _, M = seed_matrix([r for r in rows if r["n"] == n], shape, alpha, quantity)
        if M.size == 0:
            continue
        mean, sem, _ = column_stats(M)
        ok = mean > 0
        if collapse is not None:
            if shape != "ellipse":
                continue
            f = (alpha - 1) ** collapse / dphis
            mean, sem = mean * f, sem * f
        c = _series_color(series, shape, alpha)
        ax.errorbar(dphis[ok], mean[ok], yerr=np.where(np.isfinite(sem[ok]), np.minimum(sem[ok], 0.95 * mean[ok]), 0),
                    marker=MARKERS.get(alpha, "o"), ms=5, lw=0.8, capsize=2, color=c,
                    mfc=c if shape in ("dimer", "disk") else "none", ls="-" if shape == "ellipse" else "--",
                    label=f"{shape} {alpha:g}" if shape != "disk" else "disks (alpha = 1)")
        fit = fit_of.get((shape, alpha, n))
        if collapse is None and fit is not None and np.isfinite(fit["beta"]):
            xs = np.logspace(math.log10(fit["fit_lo"]), math.log10(fit["fit_hi"]), 10)
            ax.plot(xs, fit["amp"] * xs ** fit["beta"], "-", color=c, lw=2.5, alpha=0.35)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\phi - \phi_J$")


def plot_local_slopes(ax, rows, quantity, series=None, window=None, step=1):
    """Local slopes d log <Q> / d log dphi between rungs ``step`` apart (at their geometric mean), +- error."""
    series = series_of(rows) if series is None else series
    sl = slope_rows(rows, quantity, series, step)
    for shape, alpha, n in series:
        rs = [r for r in sl if (r["shape"], r["alpha"], r["n"]) == (shape, alpha, n)]
        if not rs:
            continue
        c = _series_color(series, shape, alpha)
        ax.errorbar([r["dphi_mid"] for r in rs], [r["slope"] for r in rs],
                    yerr=[min(r["slope_err"], 2.0) if np.isfinite(r["slope_err"]) else 0 for r in rs],
                    marker=MARKERS.get(alpha, "o"), ms=4, lw=0.8, capsize=2, color=c,
                    mfc=c if shape in ("dimer", "disk") else "none", ls="-" if shape == "ellipse" else "--",
                    label=f"{shape} {alpha:g}" if shape != "disk" else "disks (alpha = 1)")
    for y in (0.5, 1.0):
        ax.axhline(y, color="gray", lw=0.8, ls=":")
    if window is not None:
        ax.axvspan(window[0], window[1], color="gray", alpha=0.12, lw=0)
    ax.set_xscale("log")
    ax.set_ylim(-0.5, 2.0)
    ax.set_xlabel(r"$\phi - \phi_J$")


def slope_guides(ax, x0, y0):
    """Lines of slope 1 and 1/2 through (x0, y0) on log axes."""
    xs = np.array([1e-7, 1e-1])
    ax.plot(xs, y0 * (xs / x0), "k-", lw=0.8, alpha=0.6)
    ax.plot(xs, y0 * (xs / x0) ** 0.5, "k--", lw=0.8, alpha=0.6)
    ax.text(xs[1], y0 * (xs[1] / x0), "slope 1 ", fontsize=7, va="bottom", ha="right")
    ax.text(xs[1], y0 * (xs[1] / x0) ** 0.5, "slope 0.5 ", fontsize=7, va="bottom", ha="right")
