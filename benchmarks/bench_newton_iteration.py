"""One Newton iteration at N = 480: the sparse factorizations measured, old against new in one run (issue 17 item 2).

Run from the repository root with the installed (editable) package::

    python -P benchmarks/bench_newton_iteration.py [--repeats 7] [--parts abc] [--old-rev fab9b09]

Tables go to stdout and ``benchmarks/results/newton_iteration.md``, every number to
``newton_iteration.json``. One BLAS thread; medians over repeats.

States (made here from seeds, cached in ``--cache``): ``pyjam.jam(shape, alpha, 480, seed=1,
vtol=1e-12, method=M)`` (M = "newton" for ellipses, "fire" otherwise) and that jam compressed by
``pyjam.compress(p, 1e-3, method="newton")``; disks, ellipses alpha 1.5, dimers alpha 1.5.

(a) The factorizations, on the same matrices: Newton's matrix at the state (the exact Hessian in
    the minimizer's scaled coordinates plus ``1e-8 max(diag H)`` I), on the contact pattern and
    on the Verlet pair-list pattern: SuperLU (scipy, symmetric mode, MMD, diagonal pivots), qdldl
    (fresh, numeric ``update``, and ``factors()``, the only way to its pivots), cholespy (fresh
    only; no inertia), CHOLMOD (scikit-sparse: no wheel installs here, so not measured) and
    pyjam.linalg (fresh = order + symbolic + numeric; numeric only); fill of L; solves.
    qdldl and cholespy are benchmark-only imports (``pip install qdldl cholespy``).
(b) One Newton iteration, old against new in the same run: ``pyjam.minimize(method="newton",
    ftol=1e-14)`` from the jammed states compressed affinely by dphi, with the Newton module of
    ``--old-rev`` (loaded from git) and the current one interleaved; wall time outside the FIRE
    bursts per Newton iteration (Hessian + factorizations + solves + line-search evaluations),
    and for the new code the time inside the compiled calls, the rest being Python.
(c) FIRE fallbacks on real runs (a jam of 480 ellipses with method="newton"; shear steps of 480
    ellipses at dphi 1e-2 and 1e-3 and of 480 dimers at 1e-2, dgamma 1e-3, ``--shear-steps``):
    relaxations, bursts, FIRE steps and (new code) why each burst was called, old and new.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import types
import warnings

if __name__ == "__main__":
    for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

import pyjam  # noqa: E402
import pyjam.energy  # noqa: E402
import pyjam.linalg  # noqa: E402
import pyjam.newton  # noqa: E402
from pyjam.minimize import rotation_lengths  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
warnings.simplefilter("ignore", pyjam.ConvergenceWarning)
SHAPES = (("disk", 1.0, "fire"), ("ellipse", 1.5, "newton"), ("dimer", 1.5, "fire"))
#: the clock of every timing: this process's CPU time (one thread: the BLAS threads are pinned to 1), so
#: that the other jobs on the shared machine do not enter; ``--wall`` for wall time
clock = time.process_time


def med(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        ts.append(clock() - t0)
    return float(np.median(ts))


def states(cache, shape, alpha, method):
    path = os.path.join(cache, f"{shape}_{alpha}_480_seed1_jam_{method}.h5")
    if not os.path.exists(path):
        p = pyjam.jam(shape, alpha, 480, seed=1, vtol=1e-12, method=method)
        q = pyjam.compress(p, 1e-3, method="newton")
        os.makedirs(cache, exist_ok=True)
        pyjam.save(path, [p, q], attrs={"made_by": "benchmarks/bench_newton_iteration.py"})
    return pyjam.load(path)


def newton_matrix(p):
    """(H_s + 1e-8 max diag I) in the minimizer's scaled coordinates (scipy CSC), and the pair list."""
    model = p.model()
    rl = rotation_lengths(p) if p.rotational else np.ones(p.n)
    q = np.ascontiguousarray(p.coordinates(rl))
    raw = np.ascontiguousarray(p.coordinates())
    rows, cols, vals, *_ = model.hessian_coo(raw)
    s = np.ones(q.shape)
    if p.rotational:
        s[:, 2] = 1.0 / rl
    s = s.ravel()
    m = q.size
    H = sp.csc_array((vals * s[rows] * s[cols], (rows, cols)), shape=(m, m))
    H = ((H + H.T) * 0.5).tocsc()
    mu = 1e-8 * float(np.max(np.abs(H.diagonal())))
    A = (H + mu * sp.eye_array(m, format="csc")).tocsc()
    A.sort_indices()
    pr = model._pairs[:model.n_pairs].astype(np.int64)
    if p.shape == "dimer":
        pr = (pr + 1) // 2
    return A, pr[:, 0] - 1, pr[:, 1] - 1


def with_pattern(A, nd, i, j):
    """A on the block pattern of the pairs (i, j) (explicit zeros kept)."""
    n = A.shape[0] // nd
    pat = pyjam.linalg.BlockPattern(n, nd, i, j, perm=np.arange(n))
    B = pat.to_sparse(pat.zeros()).tocsc()
    B.data[:] = 0.0
    C = A.tocoo()
    B = B.tolil()
    B[C.row, C.col] = C.data
    B = B.tocsc()
    B.sort_indices()
    return B


def part_a(cache, repeats):
    try:
        import qdldl
    except ImportError:
        qdldl = None
    try:
        import cholespy
    except ImportError:
        cholespy = None
    rows = []
    for shape, alpha, method in SHAPES:
        for label, p in zip(("jam", "dphi 1e-3"), states(cache, shape, alpha, method)):
            A, pi, pj = newton_matrix(p)
            nd = p.dof_per_particle
            c = p.contacts()
            for pname, (ei, ej) in (("contacts", (c.i, c.j)), ("pair list", (pi, pj))):
                M = A if pname == "contacts" else with_pattern(A, nd, ei, ej)
                m = M.shape[0]
                b = np.random.default_rng(0).standard_normal(m)
                row = {"shape": shape, "state": label, "pattern": pname, "m": m, "nnz_upper": int(sp.triu(M).nnz)}

                def fresh():
                    return pyjam.linalg.LDL(pyjam.linalg.BlockPattern(p.n, nd, ei, ej))
                f = fresh()
                ax = f.pattern.values_of(M)
                row["pyjam_fresh"] = med(lambda: fresh().factor(ax), repeats)
                row["pyjam_numeric"] = med(lambda: f.factor(ax), repeats)
                f.factor(ax)
                row["pyjam_solve"] = med(lambda: f.solve(b), repeats)
                row["pyjam_order"] = med(lambda: pyjam.linalg.minimum_degree_order(p.n, ei, ej), repeats)
                pat = f.pattern
                row["pyjam_nnzL"] = int(pat.nnzl * nd * nd + p.n * nd * (nd - 1) // 2)
                row["pyjam_nneg"] = f.n_negative

                def slu():
                    return spla.splu(M, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                     options={"SymmetricMode": True})
                row["superlu_fresh"] = med(slu, repeats)
                lu = slu()
                row["superlu_solve"] = med(lambda: lu.solve(b), repeats)
                row["superlu_nnzLU"] = int(lu.L.nnz + lu.U.nnz)
                if qdldl is not None:
                    row["qdldl_fresh"] = med(lambda: qdldl.Solver(M), repeats)
                    s = qdldl.Solver(M)
                    row["qdldl_update"] = med(lambda: s.update(M), repeats)
                    row["qdldl_factors"] = med(lambda: s.factors(), repeats)
                    row["qdldl_solve"] = med(lambda: s.solve(b), repeats)
                    L, d, _ = s.factors()
                    row["qdldl_nnzL"] = int(L.nnz)
                    row["qdldl_nneg"] = int(np.sum(d < 0))
                if cholespy is not None:
                    ii, jj = M.indptr.astype(np.int32), M.indices.astype(np.int32)
                    x = M.data.copy()
                    row["cholespy_fresh"] = med(lambda: cholespy.CholeskySolverD(m, ii, jj, x,
                                                                                cholespy.MatrixType.CSC), repeats)
                rows.append(row)
                print(f"  (a) {shape} {label} {pname}: pyjam fresh {row['pyjam_fresh'] * 1e3:.2f} ms numeric "
                      f"{row['pyjam_numeric'] * 1e3:.3f} ms (L {row['pyjam_nnzL']}); SuperLU "
                      f"{row['superlu_fresh'] * 1e3:.2f} ms; qdldl update "
                      f"{row.get('qdldl_update', np.nan) * 1e3:.2f} ms",
                      flush=True)
    return rows


def old_newton(rev):
    """The Newton module of git revision ``rev`` (it imports numpy and scipy only)."""
    src = subprocess.run(["git", "-C", ROOT, "show", f"{rev}:pyjam/newton.py"], check=True, capture_output=True,
                         text=True).stdout
    mod = types.ModuleType(f"newton_{rev}")
    sys.modules[mod.__name__] = mod            # (dataclasses look their module up)
    exec(compile(src, f"{rev}:pyjam/newton.py", "exec"), mod.__dict__)
    return mod


class _Timed:
    """A proxy of the core's f2py module that sums the time spent inside its calls."""

    def __init__(self, api):
        self._api, self.t, self.calls = api, 0.0, 0

    def __getattr__(self, name):
        fn = getattr(self._api, name)

        def timed(*a, **k):
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                self.t += clock() - t0
                self.calls += 1
        return timed


def run_relax(relax, start, record, acc):
    """pyjam.minimize(start, "newton") with Newton's relax replaced by ``relax``; times outside FIRE.

    ``acc["fire"]`` accumulates the time in FIRE bursts (read by the iteration marks)."""
    real = pyjam.newton.relax

    def timed(model, q, rl, *, fire, **kw):
        f0 = acc["fire"]

        def fire2(*a):
            t0 = clock()
            try:
                return fire(*a)
            finally:
                acc["fire"] += clock() - t0
        t0 = clock()
        out = relax(model, q, rl, fire=fire2, **kw)
        record.update(total=clock() - t0, fire=acc["fire"] - f0, newton_iterations=out.newton_iterations,
                      factorizations=out.factorizations, fire_steps=out.fire_iterations, stop=out.stop,
                      patterns=getattr(out, "patterns", None))
        return out
    pyjam.newton.relax = timed
    try:
        q, r = pyjam.minimize(start, "newton", ftol=1e-14)
    finally:
        pyjam.newton.relax = real
    return q, r


def marked(fn, marks, acc, proxy=None):
    """``fn`` that appends (time, FIRE time, pattern time, compiled time so far) at each call: one call
    per iteration."""
    def wrapper(*a, **k):
        marks.append((clock(), acc["fire"], acc["build"], proxy.t if proxy is not None else 0.0))
        return fn(*a, **k)
    return wrapper


def intervals(marks, python=False):
    """The iteration times between consecutive marks, less FIRE and pattern building within them (or,
    with ``python``, less the time inside the compiled calls too: the Python of the iteration)."""
    out = []
    for (t0, f0, b0, c0), (t1, f1, b1, c1) in zip(marks[:-1], marks[1:]):
        if f1 == f0 and b1 == b0:          # no FIRE burst, no pattern built in between
            out.append((t1 - t0) - ((c1 - c0) if python else 0.0))
    return out


def part_b(cache, repeats, rev):
    old = old_newton(rev)
    rows = []
    for shape, alpha, method in SHAPES:
        jam = states(cache, shape, alpha, method)[0]
        for dphi in (1e-5, 1e-3):
            start = jam.copy()
            start.rescale_to(jam.jam_result.phi_J + dphi)
            per = {"old": [], "new": []}
            inside, steady, builds, recs = [], [], [], {}
            its = {"old": [], "new": []}
            py_its = []
            for _ in range(repeats):
                for name, relax in (("old", old.relax), ("new", pyjam.newton.relax)):
                    rec, marks = {}, []
                    acc = {"fire": 0.0, "build": 0.0}
                    proxy = _Timed(pyjam.energy._api)
                    build = pyjam.newton._Matrices._build
                    assemble = pyjam.newton._Matrices.assemble
                    old_hessian = old._hessian

                    def timed_build(self, *a, build=build, acc=acc):
                        t0 = clock()
                        try:
                            return build(self, *a)
                        finally:
                            acc["build"] += clock() - t0
                    if name == "new":
                        pyjam.energy._api = pyjam.linalg._api = proxy
                        pyjam.newton._Matrices._build = timed_build
                        pyjam.newton._Matrices.assemble = marked(assemble, marks, acc, proxy)
                    else:
                        old._hessian = marked(old_hessian, marks, acc)
                    try:
                        q, r = run_relax(relax, start, rec, acc)
                    finally:
                        pyjam.energy._api = pyjam.linalg._api = proxy._api
                        pyjam.newton._Matrices._build = build
                        pyjam.newton._Matrices.assemble = assemble
                        old._hessian = old_hessian
                    it = max(rec["newton_iterations"], 1)
                    per[name].append((rec["total"] - rec["fire"]) / it)
                    its[name] += intervals(marks)
                    if name == "new":
                        py_its += intervals(marks, python=True)
                    if name == "new":
                        # the FIRE bursts run inside the proxy too: count only the Newton part
                        inside.append(max(proxy.t - rec["fire"], 0.0) / it)
                        steady.append((rec["total"] - rec["fire"] - acc["build"]) / it)
                        builds.append(acc["build"])
                    recs[name] = (rec, r, q)
            row = {"shape": shape, "dphi": dphi}
            for name in ("old", "new"):
                rec, r, q = recs[name]
                row[name] = {"per_iteration": float(np.median(per[name])),
                             "newton_iterations": rec["newton_iterations"],
                             "per_iteration_runs": [float(x) for x in per[name]],
                             "factorizations": rec["factorizations"], "fire_steps": rec["fire_steps"],
                             "stop": rec["stop"], "force": r.max_generalized_force, "energy": q.energy(),
                             "patterns": rec["patterns"], "total": rec["total"],
                             "median_iteration": float(np.median(its[name])) if its[name] else float("nan")}
            row["new"]["compiled_per_iteration"] = float(np.median(inside))
            row["new"]["per_iteration_without_patterns"] = float(np.median(steady))
            row["new"]["python_median_iteration"] = float(np.median(py_its)) if py_its else float("nan")
            row["new"]["pattern_time"] = float(np.median(builds))
            row["new"]["python_per_iteration"] = row["new"]["per_iteration"] - row["new"]["compiled_per_iteration"]
            row["ratio"] = row["old"]["per_iteration"] / row["new"]["per_iteration"]
            row["ratio_median_iteration"] = row["old"]["median_iteration"] / row["new"]["median_iteration"]
            row["ratio_total"] = row["old"]["total"] / row["new"]["total"]
            qo, qn = recs["old"][2], recs["new"][2]
            dx = qo.positions - qn.positions
            dx -= dx.mean(axis=0)
            row["max_dx_old_new"] = float(np.max(np.abs(dx)))
            row["energy_rel_diff"] = abs(qo.energy() - qn.energy()) / max(qo.energy(), 1e-300)
            rows.append(row)
            print(f"  (b) {shape} dphi {dphi:g}: median iteration old {row['old']['median_iteration'] * 1e3:.2f} ms, "
                  f"new {row['new']['median_iteration'] * 1e3:.3f} ms; "
                  f"old {row['old']['per_iteration'] * 1e3:.2f} ms/it "
                  f"({row['old']['newton_iterations']} it), new {row['new']['per_iteration'] * 1e3:.2f} ms/it "
                  f"({row['new']['newton_iterations']} it; Python {row['new']['python_per_iteration'] * 1e6:.0f} us); "
                  f"ratio {row['ratio']:.2f}", flush=True)
    return rows


def census(relax, fn):
    """Run ``fn()`` with Newton's relax replaced by ``relax``; every relaxation's outcome recorded."""
    real = pyjam.newton.relax
    outs = []

    def rec(*a, **k):
        out = relax(*a, **k)
        outs.append(out)
        return out
    pyjam.newton.relax = rec
    t0 = clock()
    try:
        fn()
    finally:
        pyjam.newton.relax = real
    return outs, clock() - t0


def part_c(cache, rev, steps):
    """What ends in a FIRE fallback, and why: real jams and shear steps, old and new Newton."""
    old = old_newton(rev)
    ell = states(cache, "ellipse", 1.5, "newton")
    dim = states(cache, "dimer", 1.5, "fire")
    ell2 = cached_state(cache, "ellipse_1.5_480_seed1_dphi1e-2", lambda: pyjam.compress(ell[0], 1e-2, method="newton"))
    dim2 = cached_state(cache, "dimer_1.5_480_seed1_dphi1e-2", lambda: pyjam.compress(dim[0], 1e-2, method="newton"))
    cases = [
        ("jam ellipses 1.5 (method=newton)",
         lambda: pyjam.jam("ellipse", 1.5, 480, seed=1, vtol=1e-12, method="newton")),
        ("shear ellipses 1.5, dphi 1e-2", lambda: pyjam.shear_run(ell2, 1e-3, steps * 1e-3, method="newton",
                                                                  modulus=False)),
        ("shear ellipses 1.5, dphi 1e-3", lambda: pyjam.shear_run(ell[1], 1e-3, steps * 1e-3, method="newton",
                                                                  modulus=False)),
        ("shear dimers 1.5, dphi 1e-2", lambda: pyjam.shear_run(dim2, 1e-3, steps * 1e-3, method="newton",
                                                                modulus=False)),
    ]
    rows = []
    for label, fn in cases:
        row = {"case": label}
        for name, relax in (("old", old.relax), ("new", pyjam.newton.relax)):
            outs, t = census(relax, fn)
            reasons = {}
            for o in outs:
                for r in getattr(o, "fallback_reasons", []):
                    reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
            row[name] = {"relaxations": len(outs), "with_fallback": sum(o.fallbacks > 0 for o in outs),
                         "bursts": sum(o.fallbacks for o in outs), "fire_steps": sum(o.fire_iterations for o in outs),
                         "newton_iterations": sum(o.newton_iterations for o in outs),
                         "evaluations": sum(o.evaluations for o in outs), "time": t, "reasons": reasons,
                         "details": [r for o in outs for r in getattr(o, "fallback_reasons", [])][:200]}
            print(f"  (c) {label} {name}: {row[name]['relaxations']} relaxations, {row[name]['with_fallback']} with a "
                  f"fallback ({row[name]['bursts']} bursts, {row[name]['fire_steps']} FIRE steps), "
                  f"{row[name]['evaluations']} evaluations, {t:.1f} s; reasons {reasons}", flush=True)
        rows.append(row)
    return rows


def cached_state(cache, name, make):
    path = os.path.join(cache, name + ".h5")
    if not os.path.exists(path):
        pyjam.save(path, [make()], attrs={"made_by": "benchmarks/bench_newton_iteration.py"})
    return pyjam.load(path)[0]


def fmt_md(res):
    L = ["# One Newton iteration at N = 480: factorizations and old vs new", "",
         f"{res['date']}, {res['platform']}, load average {res['load_start']:.2f} -> {res['load_end']:.2f}; "
         f"command `{res['command']}`; medians of {res['repeats']} repeats; clock: {res.get('clock', 'wall')}.", ""]
    for k, d in res.get("earlier_parts", {}).items():
        L += [f"Part ({k}) from an earlier run ({d}, `{res['earlier_commands'].get(k)}`).", ""]
    if res.get("a"):
        L += ["## (a) factorizations of Newton's matrix (scaled Hessian + 1e-8 max diag I), times in ms", "",
              "nnz(L): scalar entries below the diagonal (pyjam: blocks x nb^2 + the diagonal blocks' lower "
              "parts); SuperLU: L + U. Inertia: pyjam and qdldl (through `factors()`, which copies L into "
              "scipy); SuperLU only in symmetric mode with diagonal pivots; cholespy none (Cholesky fails on "
              "an indefinite matrix). CHOLMOD (scikit-sparse): no wheel installs on this machine (`pip install "
              "--only-binary=:all: scikit-sparse`: no matching distribution), not measured.", "",
              "| shape | state | pattern | m | nnz(A) upper | pyjam fresh | pyjam numeric | pyjam solve | "
              "order | nnz(L) pyjam | SuperLU fresh | SuperLU solve | L+U SuperLU | qdldl fresh | qdldl update | "
              "qdldl factors() | qdldl solve | nnz(L) qdldl | cholespy fresh |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]

        def ms(r, k):
            v = r.get(k)
            return "n/a" if v is None else f"{v * 1e3:.3f}"
        for r in res["a"]:
            L.append(f"| {r['shape']} | {r['state']} | {r['pattern']} | {r['m']} | {r['nnz_upper']} | "
                     f"{ms(r, 'pyjam_fresh')} | **{ms(r, 'pyjam_numeric')}** | {ms(r, 'pyjam_solve')} | "
                     f"{ms(r, 'pyjam_order')} | {r['pyjam_nnzL']} | {ms(r, 'superlu_fresh')} | "
                     f"{ms(r, 'superlu_solve')} | {r['superlu_nnzLU']} | {ms(r, 'qdldl_fresh')} | "
                     f"{ms(r, 'qdldl_update')} | {ms(r, 'qdldl_factors')} | {ms(r, 'qdldl_solve')} | "
                     f"{r.get('qdldl_nnzL', 'n/a')} | {ms(r, 'cholespy_fresh')} |")
    if res.get("b"):
        L += ["", f"## (b) one Newton iteration, old (`{res['old_rev']}`) against new in one run", "",
              "`pyjam.minimize(start, 'newton', ftol=1e-14)` from the jam state compressed affinely by dphi. "
              "**Median iteration**: the median over all iterations of all repeats of the time from one "
              "Hessian assembly to the next (the factorizations, solves and line-search evaluations of one "
              "iteration; intervals with a FIRE burst left out, pattern building subtracted). Mean: the "
              "relaxation's time outside the FIRE bursts divided by its Newton iterations (pattern building, "
              "the final stability check and every rejected trial included). Python: that mean less the "
              "time inside the compiled calls (the energy, the Hessian assembly, factorizations, solves, "
              "products). Python of the median iteration: the same intervals less the time inside the compiled "
              "calls (f2py's argument handling counts as compiled). Total: the whole relaxation, FIRE bursts "
              "included.", "",
              "| shape | dphi | median it. old (ms) | median it. new (ms) | old / new | mean old | mean new | "
              "Python us/it (new; mean / median it.) | old it. (fact.) | new it. (fact.) | FIRE steps old / new | "
              "patterns (ms) | "
              "total old / new (ms) | max dx old-new | energy rel. diff |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in res["b"]:
            o, n = r["old"], r["new"]
            L.append(f"| {r['shape']} | {r['dphi']:g} | {o['median_iteration'] * 1e3:.2f} | "
                     f"**{n['median_iteration'] * 1e3:.3f}** | **{r['ratio_median_iteration']:.1f}** | "
                     f"{o['per_iteration'] * 1e3:.2f} | {n['per_iteration'] * 1e3:.3f} | "
                     f"{n['python_per_iteration'] * 1e6:.0f} / "
                     f"{n.get('python_median_iteration', float('nan')) * 1e6:.0f} | "
                     f"{o['newton_iterations']} ({o['factorizations']}) | "
                     f"{n['newton_iterations']} ({n['factorizations']}) | {o['fire_steps']} / {n['fire_steps']} | "
                     f"{n['patterns']} ({n['pattern_time'] * 1e3:.1f}) | {o['total'] * 1e3:.0f} / "
                     f"{n['total'] * 1e3:.0f} | {r['max_dx_old_new']:.1e} | {r['energy_rel_diff']:.1e} |")
    if res.get("c"):
        L += ["", f"## (c) FIRE fallbacks on real runs, old (`{res['old_rev']}`) against new", "",
              "Every Newton relaxation of the run; a fallback is a FIRE burst (reasons, new code only: 'stall' = "
              "neither the force nor V halved within stall_window iterations, 'no_step' = every trial step of "
              "an iteration rejected). Time: CPU time of the whole run.", "",
              "| case | code | relaxations | with a fallback | bursts | FIRE steps | Newton it. | evaluations | "
              "time (s) | reasons |", "|---|---|---|---|---|---|---|---|---|---|"]
        for r in res["c"]:
            for name in ("old", "new"):
                o = r[name]
                L.append(f"| {r['case']} | {name} | {o['relaxations']} | {o['with_fallback']} | {o['bursts']} | "
                         f"{o['fire_steps']} | {o['newton_iterations']} | {o['evaluations']} | {o['time']:.1f} | "
                         f"{', '.join(f'{k} {v}' for k, v in sorted(o['reasons'].items()))} |")
    L.append("")
    return "\n".join(L)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--parts", default="ab")
    ap.add_argument("--old-rev", default="fab9b09")
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "pyjam-bench-newton"))
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    ap.add_argument("--shear-steps", type=int, default=30)
    ap.add_argument("--wall", action="store_true", help="wall time instead of this process's CPU time")
    args = ap.parse_args()
    global clock
    clock = time.perf_counter if args.wall else time.process_time
    res = {"date": time.strftime("%Y-%m-%d %H:%M"), "platform": platform.platform(), "repeats": args.repeats,
           "load_start": os.getloadavg()[0], "old_rev": args.old_rev,
           "clock": "wall" if args.wall else "process CPU time",
           "command": "python -P benchmarks/bench_newton_iteration.py " + " ".join(sys.argv[1:])}
    prev = os.path.join(args.out, "newton_iteration.json")
    if os.path.exists(prev):             # parts not run now keep their earlier numbers
        with open(prev) as f:
            earlier = json.load(f)
        res.update({k: v for k, v in earlier.items() if k in "abc" and k not in args.parts})
        kept = [k for k in "abc" if k not in args.parts and k in earlier]
        res["earlier_parts"] = {k: earlier.get("earlier_parts", {}).get(k, earlier.get("date")) for k in kept}
        res["earlier_commands"] = {k: earlier.get("earlier_commands", {}).get(k, earlier.get("command"))
                                   for k in kept}
    if "a" in args.parts:
        res["a"] = part_a(args.cache, args.repeats)
    if "b" in args.parts:
        res["b"] = part_b(args.cache, args.repeats, args.old_rev)
    if "c" in args.parts:
        res["c"] = part_c(args.cache, args.old_rev, args.shear_steps)
    res["load_end"] = os.getloadavg()[0]
    os.makedirs(args.out, exist_ok=True)
    md = fmt_md(res)
    with open(os.path.join(args.out, "newton_iteration.md"), "w") as f:
        f.write(md)
    with open(os.path.join(args.out, "newton_iteration.json"), "w") as f:
        json.dump(res, f, indent=1, default=float)
    print(md)


if __name__ == "__main__":
    main()
