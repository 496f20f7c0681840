"""The figure scripts' command line and running: the options every script takes, the response and shear
options, running a grid into the store (:func:`run_into`), and the whole command line of the response
scripts (Figs. 5 and 6, :func:`response_main`).

Every figure script is three steps, each one call of :mod:`pyjam.figures`:

1. define its grid of tasks (:func:`~pyjam.figures.study.shear_study`,
   :func:`~pyjam.figures.study.response_grid`, or :func:`pyjam.ensemble.jam_tasks` directly);
2. run it into a store through the ensemble engine (:func:`run_into`: resumable,
   ``--workers``, ``--dask``; skipped with ``--plot-only``);
3. read the store (:mod:`pyjam.figures.study`) and plot with the averages of :mod:`pyjam.figures.stats`.
"""
from __future__ import annotations

import argparse
import os

from ..ensemble import Progress, Store, run
from .stats import REL_FLOOR, SCALING_WINDOW, amplitude_law, series_of
from .study import RESPONSE_FULL, RESPONSE_QUICK, SHEAR_FULL, SHEAR_QUICK, ladder_rows, response_grid, series
from .tables import fit_markdown, print_fit_table, tagged, write_response_outputs

__all__ = ["figure_parser", "out_path", "finish_args", "run_into", "add_response_args", "response_spec",
           "response_data", "response_main", "add_shear_args", "shear_spec"]


def figure_parser(doc, default_store):
    """The options every figure script takes; the script adds its own.

    ``--full``, ``--store PATH`` (default ``examples/out/<default_store>_{quick,full}.h5``),
    ``--plot-only`` (plot what the store holds; never writes to it), ``--workers K``,
    ``--dask ADDRESS``, ``--serial``, ``--out DIR``, ``-q``.
    """
    ap = argparse.ArgumentParser(description=doc.strip().split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true", help="the paper's sizes and ranges (hours to days on 2 cores)")
    ap.add_argument("--store", default=None,
                    help=f"result store (default examples/out/{default_store}_quick.h5, or _full.h5 with --full); "
                         "rerunning resumes it")
    ap.add_argument("--plot-only", action="store_true",
                    help="compute nothing: plot what the store holds now (read-only, fine while another process "
                         "writes it)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--dask", default=None, help="'local' or a scheduler address (see docs/ensembles.md)")
    ap.add_argument("--serial", action="store_true", help="run in this process (debugging)")
    ap.add_argument("--out", default=os.path.join("examples", "out"), help="directory of the PNG and CSV files")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    ap.add_argument("--tag", default="", help="suffix of the output file names (e.g. N480 -> fig1_onset_N480.png)")
    ap.set_defaults(default_store=default_store)
    return ap


def out_path(args, name, ext):
    """``OUT/NAME[_TAG].EXT`` of the command line's ``--out`` and ``--tag``."""
    return tagged(args.out, name, ext, args.tag)


def finish_args(args):
    """Fill the defaults that depend on other options (the store path); make the output directory."""
    if args.store is None:
        args.store = os.path.join("examples", "out", f"{args.default_store}_{'full' if args.full else 'quick'}.h5")
    os.makedirs(args.out, exist_ok=True)
    if not args.plot_only:
        d = os.path.dirname(os.path.abspath(args.store))
        os.makedirs(d, exist_ok=True)
    return args


def run_into(tasks, args, label):
    """Run ``tasks`` into ``args.store`` through the engine (nothing with ``--plot-only``); returns the summary."""
    if args.plot_only:
        if not os.path.exists(args.store):
            raise SystemExit(f"{args.store}: no such store (run without --plot-only to compute it)")
        print(f"{label}: plotting what {args.store} holds (--plot-only: nothing computed)", flush=True)
        return None
    executor = "serial" if args.serial else (args.dask if args.dask else None)
    summary = run(tasks, args.store, executor=executor, workers=None if args.serial else args.workers,
                  progress=Progress(label, quiet=args.quiet))
    print(f"{label}: {summary.done} task(s) run, {summary.skipped} already in {args.store}, {summary.failed} failed"
          + (f", {len(summary.blocked)} not run (source failed)" if summary.blocked else "")
          + f" ({summary.wall_time:.0f} s)", flush=True)
    return summary


def add_response_args(ap):
    """The options of the response scripts (figs. 5, 6) that change the grid or the fits."""
    ap.add_argument("--n-ellipse", type=int, help="ellipses (and disks) N")
    ap.add_argument("--n-dimer", type=int)
    ap.add_argument("--seeds", type=int, help="number of seeds (0 .. seeds - 1)")
    ap.add_argument("--alphas-ellipse", help="comma-separated; 1 -> disks")
    ap.add_argument("--alphas-dimer", help="comma-separated; 1 -> disks")
    ap.add_argument("--fit", help=f"fit window lo,hi in dphi (default {SCALING_WINDOW[0]:g},{SCALING_WINDOW[1]:g})")
    ap.add_argument("--rel-floor", type=float, default=REL_FLOOR,
                    help=f"smallest relative error in the fit weights (default {REL_FLOOR:g})")
    ap.add_argument("--bootstrap", type=int, default=500, help="bootstrap resamples of the fits")
    ap.add_argument("--slope-step", type=int, default=1,
                    help="local slopes between rungs this many apart (default 1: adjacent rungs)")
    ap.add_argument("--shape", help="with --plot-only: only this shape (default: every series in the store)")
    ap.add_argument("--min-seeds", type=int, default=2,
                    help="with --plot-only: leave out series with fewer seeds (default 2: one seed has no error)")


def response_spec(args):
    """The :class:`ResponseSpec` of the command line (quick or ``--full``, with overrides)."""
    base = RESPONSE_FULL if args.full else RESPONSE_QUICK

    def floats(t):
        return tuple(float(x) for x in t.split(",")) if t else None
    fit = floats(args.fit)
    if fit is not None and len(fit) != 2:
        raise SystemExit(f"--fit needs lo,hi, got {args.fit!r}")
    return base.replace(n_ellipse=args.n_ellipse, n_dimer=args.n_dimer, seeds=args.seeds,
                        alphas_ellipse=floats(args.alphas_ellipse), alphas_dimer=floats(args.alphas_dimer),
                        fit=fit)


def response_data(args, spec):
    """Run the response grid into the store (unless ``--plot-only``) and read its ladder rows back.

    Returns ``(rows, series)``: with ``--plot-only`` every series the store
    holds (ladders of two or more rungs; ``--shape`` selects one shape; series
    with fewer than ``--min-seeds`` seeds are left out), else the spec's series
    and rungs.
    """
    run_into(response_grid(spec), args, "fig5/6 ladders")
    with Store(args.store) as s:
        if args.plot_only:
            rows = ladder_rows(s, min_rungs=2, **({"shape": args.shape} if args.shape else {}))
        else:
            rows = ladder_rows(s, dphis=spec.dphis())
    if args.plot_only:
        seeds = {}
        for r in rows:
            seeds.setdefault((r["shape"], float(r["alpha"]), int(r["n"])), set()).add(r["seed"])
        keep = {k for k, v in seeds.items() if len(v) >= getattr(args, "min_seeds", 1)}
        rows = [r for r in rows if (r["shape"], float(r["alpha"]), int(r["n"])) in keep]
        return rows, series_of(rows)
    have = set(series_of(rows))
    return rows, [t for t in series(spec) if t in have]


def response_main(argv, doc, *, quantity, stem, picture, draw, amp, exponent, paper_amp, heading, note=""):
    """The whole command line of a response figure script (Figs. 5 and 6): compute into the store unless
    ``--plot-only``, fit, write the tables, draw with ``draw(rows, series, fits, window, png, title,
    slope_step=...)`` and print the fits; returns the fit rows.

    ``quantity``: ``"G"`` or ``"dz"``; ``stem``: ``"fig5"``; ``picture``: the PNG's name
    (``"fig5_shear_modulus"``); ``amp``: the amplitude's name (``"G0"``); ``exponent`` and
    ``paper_amp``: the paper's ellipse amplitude law ``paper_amp (alpha - 1)^-exponent``;
    ``heading``: the printed table's title; ``note``: extra words in the plot's title.
    """
    ap = figure_parser(doc, "response")
    add_response_args(ap)
    args = finish_args(ap.parse_args(argv))
    spec = response_spec(args)
    rows, series_ = response_data(args, spec)
    if not rows:
        raise SystemExit(f"{args.store} holds no ladder of a jam packing")
    fits, _, _, paths = write_response_outputs(rows, series_, quantity, spec.fit, args.out, stem, args.tag,
                                               n_boot=args.bootstrap, rel_floor=args.rel_floor,
                                               slope_step=args.slope_step)
    law = amplitude_law(fits, exponent)
    md = out_path(args, f"{stem}_fits", "md")
    with open(md, "w") as fh:
        fh.write(fit_markdown(fits, amp))
    png = out_path(args, picture, "png")
    seeds = sorted({f["seeds"] for f in fits})
    ns = sorted({n for _, _, n in series_})
    title = (f"Fig. {stem[3:]}: N = {', '.join(map(str, ns))}, {seeds[0]}-{seeds[-1]} seeds per series "
             f"(mean +- sem; only positive means drawn{note})")
    draw(rows, series_, fits, spec.fit, png, title, slope_step=args.slope_step)
    print_fit_table(fits, heading, amp)
    ell = [r for r in fits if r["shape"] == "ellipse"]
    if ell:
        print(f"ellipses, {amp} at beta = 1 times (alpha-1)^{exponent:g} (paper: {paper_amp:g}): "
              + ", ".join(f"alpha {r['alpha']:g}: {r['collapse']:.3g}" for r in ell))
    if law:
        print(f"ellipses, {amp}(beta = 1) ~ (alpha-1)^-x over {law['n_alpha']} alphas: x = {law['exponent']:.3f} +- "
              f"{law['exponent_se']:.3f} (paper {exponent:g}), prefactor {law['prefactor']:.3g}")
    print(f"paper: ellipses beta = 1, {amp} = {paper_amp:g} (alpha-1)^-{exponent:g}; dimers and disks beta = 0.5.")
    print("wrote " + ", ".join([png, md] + list(paths.values())))
    return fits


def add_shear_args(ap):
    """The options of the shear scripts (figs. 7-11, 13) that change the grid."""
    ap.add_argument("--n-ellipse", type=int, help="ellipses (and disks) N")
    ap.add_argument("--n-dimer", type=int, help="dimers N")
    ap.add_argument("--seeds", type=int, help="number of seeds (1 .. seeds)")
    ap.add_argument("--alphas", help="comma-separated aspect ratios (1 -> disks)")
    ap.add_argument("--gamma-max", type=float, help="total strain")
    ap.add_argument("--dgamma", type=float, help="strain step")


def shear_spec(args, **defaults):
    """The :class:`ShearSpec` of the command line (quick or ``--full``, ``defaults``, then the overrides)."""
    base = (SHEAR_FULL if args.full else SHEAR_QUICK).replace(**defaults)
    return base.replace(n_ellipse=args.n_ellipse, n_dimer=args.n_dimer, gamma_max=args.gamma_max,
                        dgamma=args.dgamma, seeds=tuple(range(1, args.seeds + 1)) if args.seeds else None,
                        alphas=tuple(float(x) for x in args.alphas.split(",")) if args.alphas else None)
