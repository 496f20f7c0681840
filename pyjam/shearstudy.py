"""The paper's shear study (Figs. 7-11, 13) as resumable tasks over a store directory, and their aggregation.

A study is a set of shear runs keyed by (shape, alpha, N, seed, phi - phi_J,
dgamma, method, ftol). :func:`compute` makes what the store lacks, in
processes, and skips what is there:

1. *prepare* one packing per (shape, alpha, N, seed): :func:`pyjam.jam`,
   then :func:`pyjam.compress` to each requested ``phi - phi_J`` (each from
   the onset, so that a state does not depend on which others were asked
   for); the jammed state and the compressed ones are cached as pyjam HDF5
   files;
2. *shear* each rung with :func:`pyjam.shear_run`, checkpointed into its own
   :class:`~pyjam.ShearRun` file and resumed from it (an interrupted study
   continues where it stopped; a larger ``gamma_max`` extends finished runs).

``alpha = 1`` is ``shape="disk"`` (for ellipses and dimers alike). Dimer runs
record the Love stress as well (Fig. 13). The figure scripts in
``examples/fig*_*.py`` build task lists with :func:`tasks_for`, call
:func:`compute`, then plot from :func:`load_runs` / :func:`mean_curve`.
The ensemble engine can take the same task dicts (``kind="shear"``) and
call :func:`run_task` per task.
"""
from __future__ import annotations

import dataclasses
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

__all__ = ["Spec", "QUICK", "FULL", "tasks_for", "compute", "prepare", "run_task", "load_runs", "mean_curve",
           "run_path", "ALPHA_COLORS", "shape_of", "write_csv", "parse_args", "by_alpha", "color", "label",
           "ensemble_yield_stress", "thin", "CSV_EVERY"]

#: The paper's colours per aspect ratio (Figs. 7-10).
ALPHA_COLORS = {1.0: "black", 1.05: "red", 1.1: "green", 1.2: "blue", 1.3: "gold", 1.4: "darkviolet",
                1.5: "cyan"}


@dataclasses.dataclass(frozen=True)
class Spec:
    """Sizes and ranges of a study.

    ``n_ellipse`` is used for ellipses and disks, ``n_dimer`` for dimers
    (the paper: 480 and 240, equal numbers of disk sites).
    """
    n_ellipse: int
    n_dimer: int
    seeds: tuple
    alphas: tuple
    dphis: tuple
    gamma_max: float
    dgamma: float = 1e-3
    method: str = "fire"
    ftol: float = 1e-13

    def replace(self, **kw):
        return dataclasses.replace(self, **{k: v for k, v in kw.items() if v is not None})


#: Quick mode: small packings, few seeds, gamma to 0.5 (minutes on 2 cores).
QUICK = Spec(n_ellipse=48, n_dimer=48, seeds=(1, 2, 3), alphas=(1.0, 1.1, 1.3, 1.5), dphis=(1e-1, 1e-2, 1e-3),
             gamma_max=0.5)
#: The paper's study: N = 480 ellipses / 240 dimers, 7 aspect ratios, 3 compressions, gamma to 1, 10 seeds.
FULL = Spec(n_ellipse=480, n_dimer=240, seeds=tuple(range(1, 11)), alphas=(1.0, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5),
            dphis=(1e-1, 1e-2, 1e-3), gamma_max=1.0)


def shape_of(shape, alpha):
    """``"disk"`` at alpha = 1, else ``shape``."""
    return "disk" if float(alpha) == 1.0 else shape


def tasks_for(spec, shapes=("ellipse", "dimer"), alphas=None, dphis=None):
    """Task dicts for a spec: one per (shape, alpha, N, seed, dphi); alpha = 1 once, as disks."""
    out, seen = [], set()
    for shape in shapes:
        for alpha in (alphas or spec.alphas):
            s = shape_of(shape, alpha)
            n = spec.n_dimer if s == "dimer" else spec.n_ellipse
            for dphi in (dphis or spec.dphis):
                for seed in spec.seeds:
                    key = (s, float(alpha), n, seed, float(dphi))
                    if key in seen:
                        continue
                    seen.add(key)
                    out.append({"kind": "shear", "shape": s, "alpha": float(alpha), "n": int(n), "seed": int(seed),
                                "dphi": float(dphi), "dgamma": spec.dgamma, "gamma_max": spec.gamma_max,
                                "method": spec.method, "ftol": spec.ftol, "love": s == "dimer"})
    return out


def _tag(task):
    return f"{task['shape']}_a{task['alpha']:.3f}_n{task['n']}_s{task['seed']}"


def run_path(store, task):
    """File of a task's ShearRun in the store."""
    extra = "" if (task["method"], task["ftol"]) == ("fire", 1e-13) else f"_{task['method']}_f{task['ftol']:.0e}"
    return os.path.join(store, "runs", f"{_tag(task)}_dphi{task['dphi']:.0e}_dg{task['dgamma']:.0e}{extra}.h5")


def _rung_path(store, task, dphi):
    return os.path.join(store, "packings", f"{_tag(task)}_dphi{dphi:.0e}.h5")


def prepare(store, task, dphis):
    """Jam one packing and compress it through ``dphis`` (cached); returns the rung files."""
    import pyjam
    paths = {d: _rung_path(store, task, d) for d in dphis}
    if all(os.path.exists(p) for p in paths.values()):
        return paths
    os.makedirs(os.path.join(store, "packings"), exist_ok=True)
    jam_path = os.path.join(store, "packings", f"{_tag(task)}_jammed.h5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if os.path.exists(jam_path):
            p = pyjam.load(jam_path, index=0)
        else:
            p = pyjam.jam(task["shape"], task["alpha"], task["n"], task["seed"])
            pyjam.save(jam_path, p, history=False)
        for dphi in sorted(dphis):
            if not os.path.exists(paths[dphi]):
                # each compression from the onset on its own: a rung does not depend on which others were asked
                pyjam.save(paths[dphi], pyjam.compress(p, dphi), history=False)
    return paths


def run_task(store, task, progress=None):
    """Shear one task's packing (resuming its file); returns the ShearRun."""
    import pyjam
    path = run_path(store, task)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    start = pyjam.load(prepare(store, task, [task["dphi"]])[task["dphi"]], index=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pyjam.ConvergenceWarning)   # recorded in run.converged
        return pyjam.shear_run(start, task["dgamma"], task["gamma_max"], method=task["method"], ftol=task["ftol"],
                               love=task["love"], checkpoint=path, checkpoint_every=50, resume=True,
                               progress=progress)


def _prepare_group(args):
    store, task, dphis = args
    t0 = time.perf_counter()
    prepare(store, task, dphis)
    return task, time.perf_counter() - t0


def _shear_one(args):
    store, task = args
    t0 = time.perf_counter()
    run = run_task(store, task)
    return task, time.perf_counter() - t0, int(np.count_nonzero(~run.converged)), run.unjammed_fraction


def _is_done(store, task):
    import pyjam
    path = run_path(store, task)
    if not os.path.exists(path):
        return False
    try:
        run = pyjam.ShearRun.load(path)
    except ValueError:
        return False
    return run.n_done >= int(round(task["gamma_max"] / abs(task["dgamma"])))


def compute(store, tasks, workers=2, log=print):
    """Make every task's run that the store lacks (jam, compress, shear), in ``workers`` processes."""
    todo = [t for t in tasks if not _is_done(store, t)]
    log(f"{len(tasks) - len(todo)} of {len(tasks)} runs already in {store}")
    if not todo:
        return
    groups = {}
    for t in tasks:
        groups.setdefault(_tag(t), (t, set()))[1].add(t["dphi"])
    need = [(store, t, sorted(d)) for t, d in groups.values()
            if not all(os.path.exists(_rung_path(store, t, x)) for x in d)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max(1, int(workers))) as ex:
        for k, (t, dt) in enumerate(ex.map(_prepare_group, need)):
            log(f"  prepared [{k + 1}/{len(need)}] {_tag(t)} in {dt:.1f} s")
        # longest first: ellipses, small dphi
        todo.sort(key=lambda t: (t["shape"] != "ellipse", t["dphi"], -t["alpha"]))
        for k, (t, dt, nbad, unj) in enumerate(ex.map(_shear_one, [(store, t) for t in todo])):
            log(f"  sheared [{k + 1}/{len(todo)}] {_tag(t)} dphi={t['dphi']:g}: {dt:.1f} s, "
                f"unconverged steps {nbad}, unjammed fraction {unj:.2f}")
    log(f"computed {len(todo)} runs in {time.perf_counter() - t0:.0f} s")


def load_runs(store, tasks):
    """``{(shape, alpha, n, dphi): [ShearRun, ...]}`` for the tasks whose runs are in the store.

    Runs longer than a task's ``gamma_max`` have their per-step arrays cut to
    it; ``run.final`` stays the last stored state (``run.final.strain`` says where).
    """
    import pyjam
    out = {}
    for t in tasks:
        path = run_path(store, t)
        if not os.path.exists(path):
            continue
        run = pyjam.ShearRun.load(path)
        m = int(round(t["gamma_max"] / abs(t["dgamma"]))) + 1
        if len(run) > m:
            run.steps = {k: v[:m] for k, v in run.steps.items()}
        out.setdefault((t["shape"], t["alpha"], t["n"], t["dphi"]), []).append(run)
    return out


def mean_curve(runs, field="sigma_xy", jammed_only=False):
    """Mean and standard error over runs, step by step: ``(gamma, mean, sem, count)``.

    Runs are cut to the shortest. With ``jammed_only`` the unjammed states are
    left out of each step's average (``count`` says how many remain; NaN where none).
    """
    m = min(len(r) for r in runs)
    gamma = runs[0].gamma[:m]
    vals = np.stack([np.asarray(r.steps[field][:m], dtype=float) for r in runs])
    if jammed_only:
        vals = np.where(np.stack([r.jammed[:m] for r in runs]), vals, np.nan)
    count = np.sum(np.isfinite(vals), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(vals, axis=0)
        sem = np.nanstd(vals, axis=0, ddof=1) / np.sqrt(count) if len(runs) > 1 else np.full(m, np.nan)
    return gamma, mean, sem, count


#: Curves go to CSV every CSV_EVERY-th step (the stored runs keep every step).
CSV_EVERY = 5


def thin(*arrays, every=None):
    """Every ``every``-th entry (default :data:`CSV_EVERY`) of each array, for CSV output."""
    k = CSV_EVERY if every is None else int(every)
    return [np.asarray(a)[::k] for a in arrays]


def write_csv(path, header, rows):
    """A small CSV writer (numbers with 6 significant digits)."""
    import csv
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, (float, np.floating)) else v for v in row])


# -- command lines and plots shared by the figure scripts ---------------------------------------------

def parse_args(doc, argv=None, extra=None):
    """Arguments common to the figure scripts: returns ``(spec, args)``.

    ``--full`` selects :data:`FULL`, else :data:`QUICK`; ``--n-ellipse``,
    ``--n-dimer``, ``--seeds`` (a count), ``--alphas``, ``--gamma-max``,
    ``--dgamma`` override it. ``--store`` (the run cache, default
    ``examples/out/shear_store`` or ``..._full``), ``--out`` (figures),
    ``--workers``. ``extra(parser)`` may add script options.
    """
    import argparse
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--full", action="store_true", help="the paper's sizes and ranges (hours to days on 2 cores)")
    ap.add_argument("--n-ellipse", type=int)
    ap.add_argument("--n-dimer", type=int)
    ap.add_argument("--seeds", type=int, help="number of seeds (1..k)")
    ap.add_argument("--alphas", type=str, help="comma-separated aspect ratios (1 -> disks)")
    ap.add_argument("--gamma-max", type=float)
    ap.add_argument("--dgamma", type=float)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--store", type=str, default=None)
    ap.add_argument("--out", type=str, default="examples/out")
    if extra is not None:
        extra(ap)
    a = ap.parse_args(argv)
    base = FULL if a.full else QUICK
    spec = base.replace(n_ellipse=a.n_ellipse, n_dimer=a.n_dimer, gamma_max=a.gamma_max, dgamma=a.dgamma,
                        seeds=tuple(range(1, a.seeds + 1)) if a.seeds else None,
                        alphas=tuple(float(x) for x in a.alphas.split(",")) if a.alphas else None)
    if a.store is None:
        a.store = os.path.join("examples", "out", "shear_store_full" if a.full else "shear_store")
    os.makedirs(a.out, exist_ok=True)
    return spec, a


def by_alpha(runs, shape, dphi):
    """``[(alpha, [ShearRun, ...]), ...]`` sorted by alpha, for one shape (disks count as alpha = 1 of both)."""
    out = []
    for (s, alpha, _, d), rs in runs.items():
        if d == dphi and (s == shape or s == "disk"):
            out.append((alpha, rs))
    return sorted(out, key=lambda t: t[0])


def color(alpha):
    return ALPHA_COLORS.get(round(float(alpha), 3), None)


def label(spec):
    return (f"ellipses N = {spec.n_ellipse}, dimers N = {spec.n_dimer}, {len(spec.seeds)} seeds, "
            f"dgamma = {spec.dgamma:g}")


def ensemble_yield_stress(runs, stress="sigma_xy", **kwargs):
    """Sigma^y over runs: mean and standard error of the per-run plateau means.

    Returns a dict: ``value``, ``stderr`` (over runs), ``runs`` used,
    ``plateau`` (how many of them had no significant trend in their window),
    ``skipped`` (runs with too few jammed states in the window), ``within``
    (the mean of the per-run batch-means errors).
    """
    from .measure import combine_runs
    ys, skipped = [], 0
    for r in runs:
        try:
            ys.append(r.yield_stress(stress, **kwargs))
        except ValueError:
            skipped += 1
    value, err, n = combine_runs(ys)
    return {"value": value, "stderr": err, "runs": n, "plateau": sum(y.plateau for y in ys), "skipped": skipped,
            "within": float(np.mean([y.stderr for y in ys])) if ys else float("nan")}
