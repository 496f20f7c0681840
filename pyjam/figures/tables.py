"""The figures' text outputs: CSV files, markdown tables, ``value ± error`` cells and the printed fit tables.

Nothing here computes a statistic (:mod:`pyjam.figures.stats` does) or draws.
"""
from __future__ import annotations

import csv
import math
import os

import numpy as np

from .stats import REL_FLOOR, in_sigma, response_fit_table, rung_means, slope_rows

__all__ = ["CSV_EVERY", "thin", "write_csv", "tagged", "pm", "markdown_table", "fit_markdown", "onset_markdown",
           "read_onset_reference", "print_fit_table", "write_response_outputs"]


#: Curves go to CSV every CSV_EVERY-th step (the stored runs keep every step).
CSV_EVERY = 5


def thin(*arrays, every=None):
    """Every ``every``-th entry (default :data:`CSV_EVERY`) of each array, for CSV output."""
    k = CSV_EVERY if every is None else int(every)
    return [np.asarray(a)[::k] for a in arrays]


def write_csv(path, header, rows):
    """A CSV file: ``header`` then ``rows`` (sequences or dicts keyed by the header); floats with 6 digits."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            if isinstance(row, dict):
                row = [row.get(h, "") for h in header]
            w.writerow([f"{v:.6g}" if isinstance(v, (float, np.floating)) else v for v in row])
    return path


def tagged(out, name, ext, tag=""):
    """``OUT/NAME[_TAG].EXT`` (``tag`` empty: no suffix)."""
    return os.path.join(out, f"{name}{'_' + tag if tag else ''}.{ext}")


def pm(value, err, digits=3, decimals=None) -> str:
    """``"value ± err"``: ``digits`` significant digits, or ``decimals`` fixed decimals for both (``-``: missing)."""
    if value is None or not np.isfinite(value):
        return "-"
    fmt = f".{decimals}f" if decimals is not None else f".{digits}g"
    if err is None or not np.isfinite(err):
        return f"{value:{fmt}}"
    return f"{value:{fmt}} ± {err:{fmt if decimals is not None else '.2g'}}"


def markdown_table(header, rows) -> str:
    """A GitHub-flavoured markdown table of string cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def fit_markdown(table, amp_name) -> str:
    """The fits of :func:`response_fit_table` as a markdown table (errors: bootstrap over seeds)."""
    if not table:
        return "(nothing to fit)\n"
    q = "G" if table[0]["quantity"] == "G" else "z - z_J"
    head = (f"Fits <{q}> = {amp_name} dphi^beta over dphi in [{table[0]['fit_lo']:g}, {table[0]['fit_hi']:g}] "
            "(weights 1 / relative error^2; errors: bootstrap over seeds, LSQ error in brackets)\n\n")
    rows = [[r["shape"], f"{r['alpha']:g}", r["n"], r["seeds"], r["n_points"],
             pm(r["beta"], r["beta_err"]) + (f" ({r['beta_se']:.2g})" if np.isfinite(r["beta_se"]) else ""),
             f"{r['beta_paper']:g}", pm(r["amp"], r["amp_err"]), pm(r["amp_at_paper_beta"], r["amp_at_paper_beta_err"]),
             pm(r["amp_paper"], None), r["lost_rungs"]] for r in table]
    return head + markdown_table(["shape", "alpha", "N", "seeds", "rungs in window", "beta", "paper beta", amp_name,
                                  f"{amp_name} at paper beta", f"paper {amp_name}", "lost rungs"], rows)


def read_onset_reference(path) -> dict:
    """Reference values of the jamming onset from a CSV file, for :func:`onset_markdown`.

    Columns: ``shape``, ``alpha``, and any of ``phi_J`` (or ``phi_J_mean``),
    ``phi_J_sem``, ``z_J`` (or ``z_J_mean``), ``z_J_sem``; optionally ``n``
    and ``source`` (provenance). A CSV written by ``examples/fig1_onset.py``
    is such a file. Returns ``{(shape, alpha): {"phi_J", "phi_J_sem", "z_J",
    "z_J_sem", "n", "source"}}`` (NaN where a column is missing or empty).
    """
    def num(row, *names):
        for k in names:
            v = (row.get(k) or "").strip()
            if v:
                return float(v)
        return math.nan
    out = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            if not row.get("shape") or not row.get("alpha"):
                raise ValueError(f"{path}: every row needs shape and alpha, got {row}")
            out[(row["shape"].strip(), float(row["alpha"]))] = {
                "phi_J": num(row, "phi_J", "phi_J_mean"), "phi_J_sem": num(row, "phi_J_sem"),
                "z_J": num(row, "z_J", "z_J_mean"), "z_J_sem": num(row, "z_J_sem"), "n": num(row, "n"),
                "source": (row.get("source") or "").strip()}
    return out


def onset_markdown(rows, reference=None, reference_label="reference") -> str:
    """The jamming-onset table (rows of :func:`jam_table`) as markdown, optionally against reference values.

    Columns: shape, alpha, N, seeds (converged) and failures, phi_J and z_J as
    mean ± standard error; with ``reference`` (:func:`read_onset_reference`)
    the reference values next to them and the difference in units of the
    standard error, ``(ours - ref) / sqrt(sem^2 + sem_ref^2)`` (the
    reference's error is left out where it has none).
    """
    several = len({r.get("protocol", "") for r in rows}) > 1
    head = ["shape", "alpha", "N"] + (["protocol"] if several else []) + ["seeds", "failed", "phi_J", "z_J"]
    if reference:
        head += [f"phi_J ({reference_label})", "Δphi_J / σ", f"z_J ({reference_label})", "Δz_J / σ"]
    body = []
    order = {"disk": 0, "ellipse": 1, "dimer": 2}
    for r in sorted(rows, key=lambda r: (order.get(r["shape"], 3), r["alpha"], r["n"], r.get("protocol", ""))):
        line = [r["shape"], f"{r['alpha']:g}", r["n"]] + ([r.get("protocol", "")] if several else []) + [
                r["count"], r["failed"],
                pm(r["phi_J_mean"], r["phi_J_sem"], decimals=5), pm(r["z_J_mean"], r["z_J_sem"], decimals=4)]
        if reference:
            ref = reference.get((r["shape"], float(r["alpha"])))
            if ref is None:
                line += ["-", "-", "-", "-"]
            else:
                dphi = in_sigma(r["phi_J_mean"], r["phi_J_sem"], ref["phi_J"], ref["phi_J_sem"])
                dz = in_sigma(r["z_J_mean"], r["z_J_sem"], ref["z_J"], ref["z_J_sem"])
                line += [pm(ref["phi_J"], ref["phi_J_sem"], decimals=5), f"{dphi:+.1f}" if np.isfinite(dphi) else "-",
                         pm(ref["z_J"], ref["z_J_sem"], decimals=4), f"{dz:+.1f}" if np.isfinite(dz) else "-"]
        body.append(line)
    return markdown_table(head, body)


def print_fit_table(table, title, amp_name):
    """The table of :func:`response_fit_table` on stdout."""
    if not table:
        print(f"{title}: nothing to fit")
        return
    print(f"\n{title}: fit <Q> = A dphi^beta over dphi in [{table[0]['fit_lo']:g}, {table[0]['fit_hi']:g}] "
          "(errors: bootstrap over seeds; se = LSQ standard error)")
    g = table[0]["quantity"] == "G"
    hdr = (f"{'shape':7s} {'alpha':>6s} {'N':>4s} {'seeds':>5s} {'pts':>3s} {'beta':>14s} {'se':>5s} "
           f"{'paper':>5s} {amp_name:>17s} {amp_name + '(paper beta)':>20s} {'paper ' + amp_name:>9s}"
           + (f" {'G<0':>5s}" if g else "") + f" {'lost':>4s}")
    print(hdr + "\n" + "-" * len(hdr))
    for r in table:
        print(f"{r['shape']:7s} {r['alpha']:6.3f} {r['n']:4d} {r['seeds']:5d} {r['n_points']:3d} "
              f"{r['beta']:6.3f}+-{r['beta_err']:6.3f} {r['beta_se']:5.2f} {r['beta_paper']:5.2f} "
              f"{r['amp']:8.3g}+-{r['amp_err']:<7.2g} {r['amp_at_paper_beta']:10.3g}+-"
              f"{r['amp_at_paper_beta_err']:<8.2g} {r['amp_paper']:9.3g}"
              + (f" {r['frac_negative']:5.2f}" if g else "") + f" {r['lost_rungs']:4d}")


def write_response_outputs(rows, series_, quantity, window, out_dir, stem, tag="", n_boot=500,
                           rel_floor=REL_FLOOR, slope_step=1):
    """The tables of a response figure, written as CSV to ``out_dir``: ``STEM_fits[_TAG].csv`` (the fits),
    ``STEM_means[_TAG].csv`` (:func:`rung_means`), ``STEM_slopes[_TAG].csv`` (:func:`slope_rows`).

    Returns ``(fits, means, slopes, paths)``.
    """
    fits = response_fit_table(rows, quantity, window, series_, n_boot=n_boot, rel_floor=rel_floor)
    means = rung_means(rows, quantity, series_)
    slopes = slope_rows(rows, quantity, series_, slope_step)
    suffix = f"_{tag}" if tag else ""
    paths = {}
    if fits:
        paths["fits"] = write_csv(os.path.join(out_dir, f"{stem}_fits{suffix}.csv"), list(fits[0]), fits)
    if means:
        paths["means"] = write_csv(os.path.join(out_dir, f"{stem}_means{suffix}.csv"), list(means[0]), means)
    if slopes:
        paths["slopes"] = write_csv(os.path.join(out_dir, f"{stem}_slopes{suffix}.csv"), list(slopes[0]), slopes)
    return fits, means, slopes, paths
