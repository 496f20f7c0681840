"""What the figure scripts (``examples/fig*.py``) share: the study grids, reading a result store, the
ensemble averages and fits, CSV output and the command line.

Every figure script is three steps, each one call here:

1. define its grid of tasks (:func:`shear_study`, :func:`response_grid`, or
   :func:`pyjam.ensemble.jam_tasks` directly);
2. run it into a store through the ensemble engine (:func:`run_into`:
   resumable, ``--workers``, ``--dask``; skipped with ``--plot-only``);
3. read the store (:func:`jam_table`, :func:`ladder_rows`, :func:`shear_runs`,
   which never write to it and are safe while another process writes) and
   plot with the averages below.

Averages over seeds are plain means with standard errors ``std(ddof=1) /
sqrt(count)`` (NaN for fewer than two values). The functions take plain
arrays or objects with ShearRun's attributes, so that they are tested on
synthetic data (``tests/test_figures.py``).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import warnings

import numpy as np

from .ensemble.task import jam_protocol

__all__ = ["ShearSpec", "SHEAR_QUICK", "SHEAR_FULL", "shear_study", "ResponseSpec", "RESPONSE_QUICK",
           "RESPONSE_FULL", "response_grid", "series", "series_of", "JAM_OPTIONS", "LADDER_OPTIONS", "out_path",
           "REL_FLOOR", "SCALING_WINDOW", "tagged", "local_slopes", "rung_means", "slope_rows", "pm", "markdown_table",
           "fit_markdown", "plot_local_slopes", "response_data", "write_response_outputs", "onset_markdown",
           "read_onset_reference", "figure_parser", "run_into", "records_by_key", "labels_of",
           "jam_table", "ladder_rows", "shear_runs", "by_alpha", "mean_sem", "mean_curve", "ensemble_yield_stress",
           "run_cost", "legend_or_note",
           "seed_matrix", "column_stats", "weighted_line", "power_fit", "thin", "write_csv", "ALPHA_COLORS", "color",
           "sheared_onset", "CSV_EVERY", "finish_args", "PAPER_RESPONSE", "response_fit_table", "amplitude_law",
           "print_fit_table", "response_main",
           "plot_response", "slope_guides", "add_response_args", "response_spec", "add_shear_args",
           "shear_spec", "MARKERS"]


# ==================================================================================================
# Grids
# ==================================================================================================
@dataclasses.dataclass(frozen=True)
class ShearSpec:
    """Sizes and ranges of the shear study (Figs. 7-11, 13).

    ``n_ellipse`` is used for ellipses and disks, ``n_dimer`` for dimers (the
    paper: 480 and 240, equal numbers of disk sites). ``chunk_steps`` steps
    of a run are stored at a time (resumable).
    """
    n_ellipse: int
    n_dimer: int
    seeds: tuple
    alphas: tuple
    dphis: tuple
    gamma_max: float
    dgamma: float = 1e-3
    method: str | None = None             # None: the shape's default (pyjam.policy.quasistatic_method)
    ftol: float = 1e-13
    chunk_steps: int = 100

    def replace(self, **kw):
        """A copy with the given fields replaced (None: kept)."""
        return dataclasses.replace(self, **{k: v for k, v in kw.items() if v is not None})

    def shear_params(self) -> dict:
        """The shear-task parameters that select this spec's runs in a store."""
        out = {"dgamma": self.dgamma, "gamma_max": self.gamma_max, "ftol": self.ftol, "chunk_steps": self.chunk_steps}
        if self.method is not None:
            out["method"] = self.method
        return out

    def label(self) -> str:
        return (f"ellipses N = {self.n_ellipse}, dimers N = {self.n_dimer}, {len(self.seeds)} seeds, "
                f"dgamma = {self.dgamma:g}")


#: Quick mode: small packings, few seeds, gamma to 0.5 (minutes on 2 cores).
SHEAR_QUICK = ShearSpec(n_ellipse=48, n_dimer=48, seeds=(1, 2, 3), alphas=(1.0, 1.1, 1.3, 1.5),
                        dphis=(1e-1, 1e-2, 1e-3), gamma_max=0.5)
#: The paper's study: N = 480 ellipses / 240 dimers, 7 aspect ratios, 3 compressions, gamma to 1, 10 seeds.
SHEAR_FULL = ShearSpec(n_ellipse=480, n_dimer=240, seeds=tuple(range(1, 11)),
                       alphas=(1.0, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5), dphis=(1e-1, 1e-2, 1e-3), gamma_max=1.0)


def shear_study(spec, shapes=("ellipse", "dimer"), alphas=None, dphis=None, jam=None, **options) -> list:
    """The tasks of (part of) a shear study: jam -> compress to phi_J + dphi -> shear_run.

    Dimer runs record the Love stress too (Fig. 13). ``options``: further
    :func:`pyjam.ensemble.shear_tasks` options (e.g. ``minimize={"rule": "energy"}``).
    The jams are those of ``pyjam jam`` (:data:`JAM_OPTIONS`) and the runs those of ``pyjam shear``
    (``--love`` for dimers), so the tasks have the command line's keys; ``jam``: other jam options.
    """
    from .ensemble import shear_study_tasks
    return shear_study_tasks(list(shapes), list(alphas or spec.alphas), {"ellipse": spec.n_ellipse,
                                                                       "dimer": spec.n_dimer},
                             list(spec.seeds), list(dphis or spec.dphis), jam=JAM_OPTIONS if jam is None else jam,
                             **dict(spec.shear_params(), **options))


@dataclasses.dataclass(frozen=True)
class ResponseSpec:
    """The linear-response study (Figs. 5 and 6): jam, then one compression ladder per packing.

    The tasks are those of the command line (``pyjam jam --seeds 0-K ... -o STORE``, then
    ``pyjam ladder STORE --dphis LO:HI:PER``): jam with ``vtol = 1e-12, method = "fire"``,
    ladders with ``ftol = 1e-13``, seeds ``0 .. seeds - 1``; so a script and the command line
    share (and resume) one store. ``dphi = (lo, hi, per_decade)`` gives the rungs exactly as
    :func:`pyjam.ensemble.parse_floats` does ``"LO:HI:PER"``. ``fit``: the window of the power-law
    fits (both G and z - z_J; the scaling window [1e-3, 1e-2] by default, issue 8).
    """
    n_ellipse: int
    n_dimer: int
    seeds: int
    alphas_ellipse: tuple
    alphas_dimer: tuple
    dphi: tuple = (1e-5, 1e-1, 2)          # lo, hi, points per decade
    fit: tuple = (1e-3, 1e-2)              # fit window of G and of z - z_J

    def replace(self, **kw):
        return dataclasses.replace(self, **{k: v for k, v in kw.items() if v is not None})

    def dphis(self) -> list:
        from .ensemble import parse_floats
        lo, hi, per = self.dphi
        return parse_floats(f"{lo!r}:{hi!r}:{int(per)}")


_ALPHAS = (1.0, 1.002, 1.01, 1.05, 1.1, 1.5, 2.0)
#: Quick mode: N = 48, 8 seeds, 7 aspect ratios, dphi 1e-5 ... 1e-1 at 2 per decade (about 2 min on 2 cores).
RESPONSE_QUICK = ResponseSpec(48, 48, 8, _ALPHAS, _ALPHAS)
#: The paper's sizes: ellipses N = 480, dimers N = 240, 100 seeds, dphi 1e-7 ... 1e-1 at 4 per decade
#: (the default rungs of ``pyjam ladder``).
RESPONSE_FULL = ResponseSpec(480, 240, 100, _ALPHAS, _ALPHAS, dphi=(1e-7, 1e-1, 4))
#: Jam options of the figure grids: those of ``pyjam jam`` (so that the task keys are the same).
JAM_OPTIONS = {"vtol": 1e-12, "method": "fire"}
#: Ladder options of the response grid: those of ``pyjam ladder``.
LADDER_OPTIONS = {"ftol": 1e-13}


def series(spec) -> list:
    """``[(shape, alpha, N)]`` of a response spec; alpha = 1 of either family is one disk series (ellipse N)."""
    out = []
    if 1.0 in spec.alphas_ellipse or 1.0 in spec.alphas_dimer:
        out.append(("disk", 1.0, spec.n_ellipse))
    out += [("ellipse", a, spec.n_ellipse) for a in spec.alphas_ellipse if a != 1.0]
    out += [("dimer", a, spec.n_dimer) for a in spec.alphas_dimer if a != 1.0]
    return out


def series_of(rows) -> list:
    """``[(shape, alpha, N)]`` present in ladder rows: disks, ellipses, dimers, each by alpha then N."""
    order = {"disk": 0, "ellipse": 1, "dimer": 2}
    return sorted({(r["shape"], float(r["alpha"]), int(r["n"])) for r in rows},
                  key=lambda t: (order.get(t[0], 3), t[1], t[2]))


def response_grid(spec) -> list:
    """Jam tasks (seeds 0 .. seeds - 1) and one ladder per packing through ``spec.dphis()``.

    The same tasks (and keys) as ``pyjam jam`` / ``pyjam ladder`` with their defaults.
    """
    from .ensemble import jam_tasks, ladder_tasks
    jams = []
    for shape, alpha, n in series(spec):
        jams += jam_tasks(shape, [alpha], n, range(spec.seeds), **JAM_OPTIONS)
    return jams + ladder_tasks(jams, spec.dphis(), **LADDER_OPTIONS)


# ==================================================================================================
# Command line and running
# ==================================================================================================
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


def tagged(out, name, ext, tag=""):
    """``OUT/NAME[_TAG].EXT`` (``tag`` empty: no suffix)."""
    return os.path.join(out, f"{name}{'_' + tag if tag else ''}.{ext}")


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
    from .ensemble import Progress, run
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


# ==================================================================================================
# Reading a store (read-only; never disturbs a writer)
# ==================================================================================================
def records_by_key(store) -> dict:
    """``{key: Record}`` of every readable task of an open :class:`pyjam.ensemble.Store`."""
    return {r.key: r for r in store.records()}


def labels_of(recs, rec) -> dict:
    """The parameters that say what a task is about, gathered along its chain of sources.

    A jam task gives ``shape, alpha, n, seed``; a one-rung ladder (a
    compression) gives ``dphi``; the task's own parameters come last.
    """
    chain = []
    r = rec
    while r is not None:
        chain.append(r)
        r = recs.get(r.source.split("/")[0]) if r.source else None
    out = {}
    for r in reversed(chain):
        if r.kind == "jam":
            out.update({k: r.params[k] for k in ("shape", "alpha", "n", "seed")})
        elif r.kind == "ladder" and len(r.params["dphis"]) == 1 and r is not rec:
            out["dphi"] = r.params["dphis"][0]
        elif r is rec:
            out.update({k: v for k, v in r.params.items() if isinstance(v, (int, float, str, bool))})
    return out


def _matches(labels, match):
    return all(labels.get(k) == v for k, v in match.items() if v is not None)


def mean_sem(x):
    """``(mean, sem, std, count)`` of the finite values of ``x`` (NaN where undefined)."""
    x = np.asarray([v for v in x if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(x.mean())
    if n == 1:
        return m, math.nan, math.nan, 1
    s = float(x.std(ddof=1))
    return m, s / math.sqrt(n), s, n


def jam_table(store, **match) -> list:
    """One row per (shape, alpha, N) of the jam tasks: the ensemble at jamming onset (Fig. 1).

    Columns: ``shape, alpha, n, count`` (converged packings), ``failed``,
    ``phi_J_mean, phi_J_sem, phi_J_std``, ``z_J_mean, z_J_sem, z_J_std``,
    ``Nc_over_Nc_iso_mean, Nc_over_Nc_iso_sem`` (contacts after rattler removal
    over the isostatic count, per packing), ``rattlers_mean``, ``N_u_mean``
    (rotational rattlers), ``seeds`` (sorted), ``wall_time_mean`` (s per jam),
    ``protocol`` (the other jam parameters, e.g. ``method=fire vtol=1e-12``: jams
    made with different parameters are different rows, never averaged together).
    Reads the task values only (no packing), so it is quick on a large store.
    """
    groups = {}
    for r in store.records(kind="jam"):
        if not _matches(r.params, match):
            continue
        protocol = jam_protocol(r.params)
        groups.setdefault((r.params["shape"], float(r.params["alpha"]), int(r.params["n"]), protocol), []).append(r)
    rows = []
    for (shape, alpha, n, protocol), rs in sorted(groups.items()):
        ok = [r for r in rs if r.ok]
        v = [r.values for r in ok]
        phi = mean_sem(x["phi_J"] for x in v)
        z = mean_sem(x["z_J"] for x in v)
        nc = mean_sem(x["n_contacts"] / x["n_contacts_iso"] for x in v if x.get("n_contacts_iso"))
        rows.append({"shape": shape, "alpha": alpha, "n": n, "count": len(ok),
                     "failed": sum(r.status == "failed" for r in rs),
                     "phi_J_mean": phi[0], "phi_J_sem": phi[1], "phi_J_std": phi[2],
                     "z_J_mean": z[0], "z_J_sem": z[1], "z_J_std": z[2],
                     "z_iso": 4.0 if shape == "disk" else 6.0,
                     "Nc_over_Nc_iso_mean": nc[0], "Nc_over_Nc_iso_sem": nc[1],
                     "rattlers_mean": mean_sem(x["n_rattlers"] for x in v)[0],
                     "N_u_mean": mean_sem(x.get("n_rotational_rattlers") for x in v)[0] if shape != "disk"
                     else math.nan,
                     "seeds": sorted(int(r.params["seed"]) for r in ok),
                     "wall_time_mean": mean_sem(r.provenance.get("wall_time") for r in ok)[0],
                     "protocol": protocol})
    return rows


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


def _in_sigma(value, sem, ref, ref_sem):
    """(value - ref) / sqrt(sem^2 + ref_sem^2) (ref_sem NaN: sem alone)."""
    if not (np.isfinite(value) and np.isfinite(ref) and np.isfinite(sem)):
        return math.nan
    s = math.hypot(sem, ref_sem) if np.isfinite(ref_sem) else sem
    return (value - ref) / s if s > 0 else math.nan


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
                dphi = _in_sigma(r["phi_J_mean"], r["phi_J_sem"], ref["phi_J"], ref["phi_J_sem"])
                dz = _in_sigma(r["z_J_mean"], r["z_J_sem"], ref["z_J"], ref["z_J_sem"])
                line += [pm(ref["phi_J"], ref["phi_J_sem"], decimals=5), f"{dphi:+.1f}" if np.isfinite(dphi) else "-",
                         pm(ref["z_J"], ref["z_J_sem"], decimals=4), f"{dz:+.1f}" if np.isfinite(dz) else "-"]
        body.append(line)
    return markdown_table(head, body)


def _contact_change(z, z_j):
    """z - z_J; a difference below 1e-9 is round-off of two equal contact numbers (both are multiples of
    2 / N', computed along different paths) and is returned as exactly 0 (else a mean of such zeros is a
    positive 1e-17 that a log plot draws)."""
    dz = z - z_j
    return 0.0 if abs(dz) < 1e-9 else dz


def ladder_rows(store, dphis=None, min_rungs=1, **match) -> list:
    """One row per rung of the ladder tasks of jam packings, with the packing's onset values.

    ``dphis``: only ladders through exactly these compressions; ``min_rungs``:
    only ladders of at least that many rungs (2 leaves out the one-rung
    compressions of a shear study). ``match``: jam parameters (``shape``,
    ``alpha``, ``n``, ...). Columns: ``shape, alpha, n, seed, dphi, phi, phi_J,
    z_J, z, dz`` (``z - z_J``), ``G``, ``pressure, energy_per_particle,
    n_rattlers, jammed, valid``. ``valid``: this rung and every earlier one
    jammed and converged (a rung that unjammed on compression and everything
    after it no longer belongs to phi_J). A *failed* ladder (one whose
    relaxation did not converge at some rung; it stops there) contributes its
    rungs before the failure; the rungs it never reached are missing.
    """
    recs = records_by_key(store)
    want = None if dphis is None else [float(d) for d in dphis]
    rows = []
    for r in recs.values():
        if r.kind != "ladder" or r.status not in ("ok", "failed") or len(r.params["dphis"]) < min_rungs \
                or (want is not None and r.params["dphis"] != want):
            continue
        src = recs.get((r.source or "").split("/")[0])
        if src is None or src.kind != "jam" or not _matches(src.params, match):
            continue
        v, onset = r.values, src.values
        if "dphi" not in v or "phi_J" not in onset:          # a ladder that failed before its first rung
            continue
        good = True
        for k in range(len(v["dphi"])):
            good = good and bool(v["jammed"][k]) and bool(v["converged"][k])
            rows.append({"shape": src.params["shape"], "alpha": float(src.params["alpha"]), "n": src.params["n"],
                         "seed": src.params["seed"], "dphi": float(v["dphi"][k]), "phi": float(v["phi"][k]),
                         "phi_J": onset["phi_J"], "z_J": onset["z_J"], "z": float(v["z"][k]),
                         "dz": _contact_change(float(v["z"][k]), onset["z_J"]), "G": float(v["G"][k]),
                         "pressure": float(v["pressure"][k]), "energy_per_particle": float(v["energy_per_particle"][k]),
                         "n_rattlers": int(v["n_rattlers"][k]), "jammed": bool(v["jammed"][k]), "valid": good,
                         "ladder_ok": r.ok})
    rows.sort(key=lambda x: (x["shape"], x["alpha"], x["n"], x["seed"], x["dphi"]))
    return rows


def shear_runs(store, spec=None, **match):
    """``({(shape, alpha, n, dphi): [ShearRun, ...]}, counts)`` of the finished shear runs of a store.

    ``spec`` (a :class:`ShearSpec`) selects its runs (dgamma, gamma_max,
    method, ftol, chunk_steps; ``spec.method = None``: only the runs made
    with the shape's default method, not those with an explicit one); ``match``: further labels (``shape``,
    ``alpha``, ``n``, ``dphi``, ``seed``, ``method``, ...). Runs longer than
    ``spec.gamma_max`` are not included (they are other tasks). ``counts``:
    ``{"ok", "failed", "unfinished"}`` over the selected runs; runs whose
    relaxations did not all converge are failed tasks and are left out. The same run stored under
    two keys (the same labels apart from ``love``: e.g. a store begun before the figure scripts keyed
    their jams and runs as ``pyjam jam`` / ``pyjam shear`` do) counts once.
    """
    recs = records_by_key(store)
    want = dict(spec.shear_params() if spec is not None else {}, **match)
    out, counts = {}, {"ok": 0, "failed": 0, "unfinished": 0}
    seen = set()
    for r in sorted(recs.values(), key=lambda rec: rec.key):
        if r.kind != "shear":
            continue
        lab = labels_of(recs, r)
        if not _matches(lab, want):
            continue
        if spec is not None and "method" not in match and lab.get("method") != spec.method:
            continue                     # spec.method None: the runs with the shape's default method only
        if r.status != "ok":
            counts["failed" if r.status == "failed" else "unfinished"] += 1
            continue
        ident = tuple(sorted((k, v) for k, v in lab.items() if k != "love"))
        if ident in seen:
            continue
        seen.add(ident)
        counts["ok"] += 1
        run = r.shear_run()
        run.seed = lab.get("seed")
        out.setdefault((lab.get("shape", run.shape), float(lab.get("alpha", run.alpha)), int(lab.get("n", run.n)),
                        float(lab.get("dphi", math.nan))), []).append(run)
    for v in out.values():
        v.sort(key=lambda run: -1 if run.seed is None else run.seed)
    return out, counts


def by_alpha(runs, shape, dphi) -> list:
    """``[(alpha, [ShearRun, ...]), ...]`` sorted by alpha, for one shape (disks count as alpha = 1 of both)."""
    out = [(alpha, rs) for (s, alpha, _, d), rs in runs.items() if d == dphi and (s == shape or s == "disk")]
    return sorted(out, key=lambda t: t[0])


# ==================================================================================================
# Averages and fits
# ==================================================================================================
def mean_curve(runs, field="sigma_xy", jammed_only=False):
    """Mean and standard error over runs, step by step: ``(gamma, mean, sem, count)``.

    Runs are cut to the shortest. With ``jammed_only`` the unjammed states are
    left out of each step's average (``count`` says how many remain; NaN where none).
    """
    m = min(len(r.gamma) for r in runs)
    gamma = np.asarray(runs[0].gamma[:m], dtype=float)
    vals = np.stack([np.asarray(r.steps[field][:m], dtype=float) for r in runs])
    if jammed_only:
        vals = np.where(np.stack([np.asarray(r.jammed[:m], dtype=bool) for r in runs]), vals, np.nan)
    mean, sem, count = column_stats(vals)
    return gamma, mean, sem, count


def ensemble_yield_stress(runs, stress="sigma_xy", **kwargs) -> dict:
    """Sigma^y over runs: mean and standard error of the per-run plateau means (:func:`pyjam.measure.yield_stress`).

    Returns ``value``, ``stderr`` (over runs), ``runs`` used, ``plateau`` (how
    many of them had no significant trend in their window), ``skipped`` (runs
    with too few jammed states in the window), ``within`` (mean of the
    per-run batch-means errors).
    """
    from .measure import combine_runs, yield_stress
    ys, skipped = [], 0
    for r in runs:
        try:
            ys.append(yield_stress(r.gamma, r.steps[stress], r.jammed, **kwargs))
        except ValueError:
            skipped += 1
    value, err, n = combine_runs(ys)
    return {"value": value, "stderr": err, "runs": n, "plateau": sum(bool(y.plateau) for y in ys),
            "skipped": skipped, "within": float(np.mean([y.stderr for y in ys])) if ys else math.nan}


def run_cost(runs) -> dict:
    """What a point of a shear study cost: ``cpu_s`` (seconds of one core, summed over the runs) and
    ``s_per_step`` (the median over every record of the runs).

    Uses the ``wall_time`` a :class:`pyjam.ShearRun` records per row: the start's (its relaxation and G)
    and each step's (affine move, relaxation, measurements); NaN entries are ignored. The jam and the
    compression that made the start are not included.
    """
    t = np.concatenate([np.asarray(r.steps["wall_time"], dtype=float) for r in runs]) if runs else np.array([])
    t = t[np.isfinite(t)]
    return {"cpu_s": float(t.sum()), "s_per_step": float(np.median(t)) if t.size else math.nan}


def seed_matrix(rows, shape, alpha, quantity):
    """``(dphis, seeds, M)`` with ``M[seed, dphi]`` = quantity of the valid rungs (NaN elsewhere)."""
    rs = [r for r in rows if r["shape"] == shape and r["alpha"] == alpha]
    dphis = sorted({r["dphi"] for r in rs})
    seeds = sorted({int(r["seed"]) for r in rs})
    M = np.full((len(seeds), len(dphis)), np.nan)
    for r in rs:
        if r["valid"]:
            M[seeds.index(int(r["seed"])), dphis.index(r["dphi"])] = r[quantity]
    return np.array(dphis), seeds, M


def column_stats(M):
    """Mean, standard error and count over the rows of ``M`` (seeds), column by column, ignoring NaN."""
    M = np.asarray(M, dtype=float)
    cnt = np.sum(np.isfinite(M), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(M, axis=0)
        sd = np.nanstd(M, axis=0, ddof=1)
    sem = np.where(cnt > 1, sd / np.sqrt(np.maximum(cnt, 1)), np.nan)
    return mean, sem, cnt


def weighted_line(x, y, w):
    """Weighted least-squares line ``y = a + b x``: ``(b, a, se_b, se_a)`` (errors NaN for 2 points)."""
    x, y, w = (np.asarray(v, dtype=float) for v in (x, y, w))
    W = np.sum(w)
    xm, ym = np.sum(w * x) / W, np.sum(w * y) / W
    sxx = np.sum(w * (x - xm) ** 2)
    b = np.sum(w * (x - xm) * (y - ym)) / sxx
    a = ym - b * xm
    res = y - a - b * x
    dof = max(len(x) - 2, 1)
    s2 = np.sum(w * res ** 2) / dof
    se_b = math.sqrt(s2 / sxx) if len(x) > 2 else math.nan
    se_a = math.sqrt(s2 * (1 / W + xm ** 2 / sxx)) if len(x) > 2 else math.nan
    return float(b), float(a), se_b, se_a


#: Smallest relative error a fit weight uses (``w = 1 / max(rel, REL_FLOOR)^2``): a point whose seeds
#: happen to agree (or a single one) cannot take all the weight.
REL_FLOOR = 0.02


def _fit_mean(dphis, M, window, beta_fixed=None, rel_floor=REL_FLOOR):
    mean, sem, cnt = column_stats(M)
    sel = (dphis >= window[0] * (1 - 1e-9)) & (dphis <= window[1] * (1 + 1e-9)) & (mean > 0) & (cnt > 0)
    if sel.sum() < 2:
        return None
    x, y = np.log(dphis[sel]), np.log(mean[sel])
    rel = np.where(np.isfinite(sem[sel]) & (sem[sel] > 0), sem[sel] / mean[sel], np.nan)
    fill = np.nanmedian(rel) if np.any(np.isfinite(rel)) else 1.0
    rel = np.where(np.isfinite(rel), rel, fill)
    w = 1.0 / np.maximum(rel, rel_floor) ** 2
    b, a, se_b, se_a = weighted_line(x, y, w)
    out = {"beta": b, "log_amp": a, "beta_se": se_b, "log_amp_se": se_a, "n_points": int(sel.sum())}
    if beta_fixed is not None:
        out["log_amp_fixed"] = float(np.sum(w * (y - beta_fixed * x)) / np.sum(w))
    return out


def power_fit(dphis, M, window, beta_fixed=None, n_boot=500, seed=12345, rel_floor=REL_FLOOR):
    """Fit ``<Q> = A dphi^beta`` to the seed means over ``window``; errors by a bootstrap over seeds.

    ``M[seed, k]`` holds Q at ``dphis[k]`` (NaN: missing). The fit is a
    weighted least-squares line of log <Q> against log dphi through the
    points of the window with a positive mean, weighted by 1 / (relative
    standard error)^2, the relative error floored at ``rel_floor``
    (:data:`REL_FLOOR`). Returns None (fewer than two points) or a dict:
    ``beta``, ``log_amp`` (ln A), their LSQ errors ``beta_se``,
    ``log_amp_se``, ``n_points``; with ``beta_fixed`` also ``log_amp_fixed``
    (ln A at that exponent); the bootstrap standard deviations ``beta_boot``,
    ``log_amp_boot``, ``log_amp_fixed_boot`` over ``n_boot`` resamples of the seeds.
    """
    dphis = np.asarray(dphis, dtype=float)
    M = np.asarray(M, dtype=float)
    best = _fit_mean(dphis, M, window, beta_fixed, rel_floor)
    if best is None:
        return None
    rng = np.random.default_rng(seed)
    bs = []
    for _ in range(n_boot):
        f = _fit_mean(dphis, M[rng.integers(0, M.shape[0], M.shape[0])], window, beta_fixed, rel_floor)
        if f is not None:
            bs.append((f["beta"], f["log_amp"], f.get("log_amp_fixed", math.nan)))
    bs = np.array(bs) if bs else np.full((1, 3), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        best["beta_boot"] = float(np.nanstd(bs[:, 0])) if len(bs) > 1 else math.nan
        best["log_amp_boot"] = float(np.nanstd(bs[:, 1])) if len(bs) > 1 else math.nan
        best["log_amp_fixed_boot"] = float(np.nanstd(bs[:, 2])) if len(bs) > 1 else math.nan
    best["n_boot"] = len(bs)
    return best


def local_slopes(dphis, mean, sem=None, step=1):
    """Local exponents ``d log y / d log dphi`` between adjacent rungs of a mean curve.

    ``step``: between rungs ``k`` and ``k + step`` (1: adjacent rungs; larger
    steps average the noise over a wider range). Only pairs with finite,
    positive means are used.
    Returns ``(dphi_lo, dphi_hi, slope, slope_err)`` arrays; ``slope_err``
    propagates the standard errors of both means (independent):
    ``sqrt((s1/y1)^2 + (s2/y2)^2) / ln(dphi_hi / dphi_lo)`` (NaN without ``sem``).
    """
    x = np.asarray(dphis, dtype=float)
    y = np.asarray(mean, dtype=float)
    e = np.full_like(y, np.nan) if sem is None else np.asarray(sem, dtype=float)
    step = int(step)
    if step < 1:
        raise ValueError(f"step must be a positive integer, got {step}")
    ok = np.isfinite(y) & (y > 0)
    pair = ok[:-step] & ok[step:] if len(y) > step else np.zeros(0, bool)
    i = np.flatnonzero(pair)
    j = i + step
    lx = np.log(x[j] / x[i])
    slope = np.log(y[j] / y[i]) / lx
    err = np.sqrt((e[i] / y[i]) ** 2 + (e[j] / y[j]) ** 2) / lx
    return x[i], x[j], slope, err


# ==================================================================================================
# Output and styles
# ==================================================================================================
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


#: The paper's colours per aspect ratio (Figs. 7-10).
ALPHA_COLORS = {1.0: "black", 1.05: "red", 1.1: "green", 1.2: "blue", 1.3: "gold", 1.4: "darkviolet",
                1.5: "cyan"}


def legend_or_note(ax, note="no runs in the store", **kwargs):
    """A legend if the panel has labelled curves, else ``note`` in its middle (a partial study, e.g. a
    shape or compression not computed yet, leaves a panel empty: say so rather than draw a blank)."""
    if ax.get_legend_handles_labels()[0]:
        return ax.legend(**kwargs)
    return ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.4")


def color(alpha):
    """The paper's colour of an aspect ratio (None if it has none)."""
    return ALPHA_COLORS.get(round(float(alpha), 3), None)


# ==================================================================================================
# Task functions (importable by workers: ``pyjam.ensemble.call_tasks``)
# ==================================================================================================
def sheared_onset(packing, seed=0):
    """Jamming onset of a (sheared) configuration: :func:`pyjam.jam` started from it at its own phi.

    Returns ``phi_J``, ``z_J``, ``converged``, ``strain`` (of the configuration).
    """
    from .protocol import jam
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q = jam(packing.shape, packing.alpha, packing.n, int(seed), packing=packing, phi0=packing.packing_fraction())
    r = q.jam_result
    return {"phi_J": float(r.phi_J), "z_J": float(r.z_J), "converged": bool(r.converged),
            "strain": float(packing.strain)}


# ==================================================================================================
# The linear-response fits of Figs. 5 and 6
# ==================================================================================================
#: The paper's Eqs. 4-5 (Figs. 5-6): exponent beta and amplitude law per shape; dimers and disks:
#: beta = 0.5 with an amplitude "weakly alpha-dependent" (no law).
PAPER_RESPONSE = {"G": {"ellipse": (1.0, lambda a: 0.6 * (a - 1) ** -0.44), "dimer": (0.5, None),
                        "disk": (0.5, None)},
                  "dz": {"ellipse": (1.0, lambda a: 6.3 * (a - 1) ** -0.35), "dimer": (0.5, None),
                         "disk": (0.5, None)}}


#: The scaling window of the fits (issue 8: past dphi ~ 1e-2 the curves cross over).
SCALING_WINDOW = (1e-3, 1e-2)


def rung_means(rows, quantity, series=None) -> list:
    """Per series and rung: ``quantity`` averaged over the seeds whose rung is valid.

    One dict per (shape, alpha, N, dphi): ``count`` (seeds), ``mean``, ``sem``, ``std``,
    ``lost`` (seeds of the series without a valid value at this rung).
    ``series`` defaults to :func:`series_of` the rows.
    """
    out = []
    for shape, alpha, n in (series_of(rows) if series is None else series):
        dphis, seeds, M = seed_matrix([r for r in rows if r["n"] == n], shape, alpha, quantity)
        if M.size == 0:
            continue
        mean, sem, cnt = column_stats(M)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sd = np.nanstd(M, axis=0, ddof=1)
        for k, d in enumerate(dphis):
            out.append({"shape": shape, "alpha": alpha, "n": n, "dphi": float(d), "quantity": quantity,
                        "count": int(cnt[k]), "mean": float(mean[k]), "sem": float(sem[k]),
                        "std": float(sd[k]) if cnt[k] > 1 else math.nan, "lost": len(seeds) - int(cnt[k])})
    return out


def slope_rows(rows, quantity, series=None, step=1) -> list:
    """Local slopes (:func:`local_slopes`, rungs ``step`` apart) of the seed means of ``quantity``, per series.

    One dict per adjacent pair of rungs: ``shape, alpha, n, dphi_lo, dphi_hi,
    dphi_mid`` (geometric mean), ``slope``, ``slope_err``.
    """
    out = []
    for shape, alpha, n in (series_of(rows) if series is None else series):
        dphis, _, M = seed_matrix([r for r in rows if r["n"] == n], shape, alpha, quantity)
        if M.size == 0:
            continue
        mean, sem, _ = column_stats(M)
        for lo, hi, b, e in zip(*local_slopes(dphis, mean, sem, step)):
            out.append({"shape": shape, "alpha": alpha, "n": n, "quantity": quantity, "dphi_lo": float(lo),
                        "dphi_hi": float(hi), "dphi_mid": float(math.sqrt(lo * hi)), "slope": float(b),
                        "slope_err": float(e)})
    return out


def response_fit_table(rows, quantity, window=SCALING_WINDOW, series=None, n_boot=500,
                       rel_floor=REL_FLOOR) -> list:
    """One dict per series: ``<quantity> = A dphi^beta`` fitted over ``window`` (:func:`power_fit`).

    ``quantity``: ``"G"`` or ``"dz"`` (z - z_J). ``series``: ``[(shape, alpha,
    N)]`` (default: :func:`series_of` the rows). Also A at the paper's beta
    (``amp_at_paper_beta``), the paper's amplitude (``amp_paper``, ellipses),
    the fraction of negative G, the seeds, and the rungs lost to unjamming or
    to a failed relaxation (``lost_rungs``, over all rungs).
    Errors: ``*_err`` bootstrap over seeds, ``*_se`` least squares.
    """
    window = (float(window[0]), float(window[1]))
    if not (0 < window[0] < window[1]):
        raise ValueError(f"window must be (lo, hi) with 0 < lo < hi, got {window}")
    table = []
    for shape, alpha, n in (series_of(rows) if series is None else series):
        dphis, seeds, M = seed_matrix([r for r in rows if r["n"] == n], shape, alpha, quantity)
        if M.size == 0:
            continue
        beta_paper, amp_law = PAPER_RESPONSE[quantity][shape]
        f = power_fit(dphis, M, window, beta_fixed=beta_paper, n_boot=n_boot, rel_floor=rel_floor)
        valid = M[np.isfinite(M)]
        row = {"shape": shape, "alpha": alpha, "n": n, "seeds": len(seeds), "quantity": quantity,
               "fit_lo": window[0], "fit_hi": window[1], "lost_rungs": int(np.sum(np.isnan(M))),
               "frac_negative": float(np.mean(valid < 0)) if quantity == "G" and valid.size else math.nan,
               "beta_paper": beta_paper, "amp_paper": amp_law(alpha) if amp_law else math.nan}
        if f is None:
            row.update(beta=math.nan, beta_err=math.nan, beta_se=math.nan, amp=math.nan, amp_err=math.nan,
                       amp_se=math.nan, amp_at_paper_beta=math.nan, amp_at_paper_beta_err=math.nan, n_points=0)
        else:
            amp = math.exp(f["log_amp"])
            row.update(beta=f["beta"], beta_err=f["beta_boot"], beta_se=f["beta_se"],
                       amp=amp, amp_err=amp * f["log_amp_boot"], amp_se=amp * f["log_amp_se"],
                       amp_at_paper_beta=math.exp(f["log_amp_fixed"]),
                       amp_at_paper_beta_err=math.exp(f["log_amp_fixed"]) * f["log_amp_fixed_boot"],
                       n_points=f["n_points"])
        table.append(row)
    return table


def amplitude_law(table, collapse_exp):
    """Across ellipse aspect ratios: fit A(at the paper's beta) ~ (alpha - 1)^-x; adds ``collapse`` to each row.

    ``collapse = A (alpha - 1)^collapse_exp`` (ellipses; the paper: a constant).
    Returns ``{exponent, exponent_se, prefactor, n_alpha}`` or None (fewer than two alphas).
    """
    rs = [r for r in table if r["shape"] == "ellipse" and np.isfinite(r["amp_at_paper_beta"])
          and r["amp_at_paper_beta"] > 0]
    for r in table:
        r["collapse"] = (r["amp_at_paper_beta"] * (r["alpha"] - 1) ** collapse_exp
                         if r["shape"] == "ellipse" else math.nan)
    if len(rs) < 2:
        return None
    x = np.log([r["alpha"] - 1 for r in rs])
    y = np.log([r["amp_at_paper_beta"] for r in rs])
    rel = np.array([max(r["amp_at_paper_beta_err"] / r["amp_at_paper_beta"], 0.02)
                    if np.isfinite(r["amp_at_paper_beta_err"]) else 0.5 for r in rs])
    b, a, se_b, _ = weighted_line(x, y, 1 / rel ** 2)
    return {"exponent": -b, "exponent_se": se_b, "prefactor": math.exp(a), "n_alpha": len(rs)}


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


#: Markers of the response figures per aspect ratio.
MARKERS = {1.0: "o", 1.002: "s", 1.01: "D", 1.05: "^", 1.1: "<", 1.5: "v", 2.0: ">"}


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
    from .ensemble import Store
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
