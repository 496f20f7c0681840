"""Shear benchmarks: time per step at N = 480, and the error of Sigma^y and G_int/G against run time.

Parts (``--parts``, default all):

step
    Median wall time per shear step (dgamma = 1e-3, ``--steps`` steps) of
    ``pyjam.shear_run`` at ``--n-step`` (480) particles, ``phi - phi_J = 1e-2``,
    ellipses and dimers at alpha = 1.5, with ``--method`` (default FIRE). In the
    same run and interleaved, the same steps through one continuous
    ``quasistatic_shear`` generator (pair list kept across steps, records only):
    the ratio is the cost of shear_run's fresh pair list per step and its
    measurements. Also the projected cost of one ``--full`` point (1000 steps x
    10 seeds) at this compression, and, interleaved too, the step route that
    shear_run used before ``pyjam.shear.shear_step`` (a one-step generator with
    its own records of the step's start and end, then the measurements): the
    ratio is what the single measurement per step saves.
dgamma, ftol
    At ``--n-error`` (48) particles, ``--seeds`` seeds, phi - phi_J = 1e-2,
    gamma to ``--gamma-max`` (0.5): Sigma^y (per run: plateau mean) and G_int/G
    (of the ensemble-mean curve, and per run) for dgamma in 1e-3, 3e-4, 1e-4
    (ftol 1e-13) and for ftol in 1e-10 ... 1e-14 (dgamma 1e-3), with the total
    run time. Errors are against the finest setting, per run (same start
    state) and for the ensemble means. The runs are tasks of the ensemble
    engine in the result store ``--store`` (resumed on a second call).

    OPENBLAS_NUM_THREADS=1 python -P benchmarks/bench_shear.py                  # everything
    python -P benchmarks/bench_shear.py --parts step --method fire --steps 30

Writes ``benchmarks/results/shear.json`` (merged with earlier parts) and ``shear.md``.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
import warnings

import numpy as np

import pyjam
from pyjam import ensemble as ens
from pyjam import figures as F
from pyjam.measure import combine_runs, secant_modulus
from pyjam.minimize import rotation_lengths
from pyjam.shear import quasistatic_shear, shear_step
from pyjam.shear.run import _codes0, _measure

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")


def _prepared(store, shape, alpha, n, seed, dphi, workers=1):
    """The packing at phi_J + dphi (a jam and a compress task in the store)."""
    jam = ens.jam_tasks(shape, [alpha], n, [seed])
    comp = ens.compress_tasks(jam, [dphi])
    ens.run(jam + comp, store, workers=workers)
    with ens.Store(store) as s:
        return s.record(comp[0].key).packing("rung_000")


def _generator_step(p, codes0, rl):
    """One step as shear_run took it before shear_step: a one-step generator (start and end records), measured."""
    gen = quasistatic_shear(p, 1e-3, 1e-3, keep_packings=True)
    next(gen)
    _, q = next(gen)
    gen.close()
    _measure(q, codes0, False, 3, 1e-11, rl)
    return q


def _step_route(p, codes0, rl):
    q, _ = shear_step(p, 1e-3)
    _measure(q, codes0, False, 3, 1e-11, rl)
    return q


def part_step(a, out):
    res = {}
    for shape in ("ellipse", "dimer"):
        t0 = time.perf_counter()
        p = _prepared(a.store, shape, 1.5, a.n_step, 1, 1e-2, a.workers)
        prep = time.perf_counter() - t0
        fresh, direct, cont, evals, old_route, new_route = [], [], [], [], [], []
        q = p
        codes0, rl = _codes0(p), rotation_lengths(p)
        for _rep in range(2):
            # (a) shear_run: fresh model per step, the generator's own records, all measurements
            run = pyjam.shear_run(q, 1e-3, a.steps * 1e-3, method=a.method, modulus=False)
            fresh += list(run.wall_time[1:])
            evals += list(run.evaluations[1:])
            # (b) the bare step with a fresh model each time (copy, affine move, relaxation), no measurement
            r = q.copy()
            for _ in range(a.steps):
                t = time.perf_counter()
                r = r.copy()
                pyjam.affine_shear(r, 1e-3)
                pyjam.minimize(r, a.method, ftol=1e-13, copy=False)
                direct.append(time.perf_counter() - t)
            # (c) the bare step with one model kept across steps (the pair list rebuilt only when needed)
            r = q.copy()
            for _ in range(a.steps):
                t = time.perf_counter()
                pyjam.affine_shear(r, 1e-3)
                pyjam.minimize(r, a.method, ftol=1e-13, copy=False)
                cont.append(time.perf_counter() - t)
            # (d) the step route before shear_step against shear_run's step now, interleaved
            r_old = r_new = q
            for _ in range(a.steps):
                t = time.perf_counter()
                r_old = _generator_step(r_old, codes0, rl)
                old_route.append(time.perf_counter() - t)
                t = time.perf_counter()
                r_new = _step_route(r_new, codes0, rl)
                new_route.append(time.perf_counter() - t)
            q = run.final
        t = time.perf_counter()
        g = pyjam.shear_modulus(p)
        t_mod = time.perf_counter() - t
        med, mdir, mcon = statistics.median(fresh), statistics.median(direct), statistics.median(cont)
        res[shape] = {"n": a.n_step, "alpha": 1.5, "dphi": 1e-2, "method": a.method, "steps": len(fresh),
                      "median_step_s": med, "median_step_bare_fresh_s": mdir, "median_step_bare_kept_s": mcon,
                      "ratio_run_over_bare_kept": med / mcon, "ratio_fresh_over_kept": mdir / mcon,
                      "median_evaluations": float(np.median(evals)),
                      "us_per_evaluation": 1e6 * med / float(np.median(evals)),
                      "modulus_s": t_mod, "prepare_s": prep, "G": g,
                      "median_step_generator_route_s": statistics.median(old_route),
                      "median_step_shear_step_route_s": statistics.median(new_route),
                      "ratio_generator_over_shear_step": statistics.median(old_route) / statistics.median(new_route),
                      "full_point_cpu_h": med * 1000 * 10 / 3600}
        print(f"[step] {shape}: shear_run {med * 1e3:.1f} ms/step ({np.median(evals):.0f} evaluations); bare step "
              f"fresh model {mdir * 1e3:.1f} ms, kept model {mcon * 1e3:.1f} ms; G {t_mod:.2f} s; --full point "
              f"~{res[shape]['full_point_cpu_h']:.1f} CPU h; old generator route / shear_step route "
              f"{res[shape]['ratio_generator_over_shear_step']:.3f}", flush=True)
    out["step"] = res


def _error_study(a, label, settings):
    rows = []
    for shape in ("ellipse", "dimer"):
        per = {}
        for dg, ftol in settings:
            spec = F.ShearSpec(n_ellipse=a.n_error, n_dimer=a.n_error, seeds=tuple(range(1, a.seeds + 1)),
                               alphas=(1.5,), dphis=(1e-2,), gamma_max=a.gamma_max, dgamma=dg, ftol=ftol)
            s = ens.run(F.shear_study(spec, shapes=(shape,), love=False), a.store, workers=a.workers,
                        progress=ens.Progress(f"[{label}] {shape} dgamma={dg:g} ftol={ftol:g}"))
            print(f"[{label}] {s.done} task(s) run, {s.skipped} stored", flush=True)
            with ens.Store(a.store) as st:
                (runs,) = F.shear_runs(st, spec, shape=shape)[0].values()
            ys = [r.yield_stress() for r in runs]
            gam, mean, _, _ = F.mean_curve(runs, "sigma_xy")
            sy = combine_runs(ys)
            g = float(np.nanmean([r.modulus for r in runs]))
            gi = secant_modulus(gam, mean, sy[0])[0] / g
            gi_run = [secant_modulus(r.gamma, r.sigma_xy, y.value)[0] / r.modulus for r, y in zip(runs, ys)]
            per[(dg, ftol)] = {"sigma_y": [y.value for y in ys], "sigma_y_mean": sy[0], "sigma_y_sem": sy[1],
                               "g_int": gi, "g_int_runs": gi_run,
                               "cpu_s": float(sum(r.wall_time.sum() for r in runs)),
                               "evaluations": int(sum(r.evaluations.sum() for r in runs)),
                               "unconverged": int(sum((~r.converged).sum() for r in runs))}
        ref = per[settings[-1]]
        for (dg, ftol), v in per.items():
            d_run = np.abs(np.array(v["sigma_y"]) - np.array(ref["sigma_y"])) / np.abs(ref["sigma_y_mean"])
            dgi = np.abs(np.array(v["g_int_runs"]) - np.array(ref["g_int_runs"]))
            rows.append({"shape": shape, "dgamma": dg, "ftol": ftol, "sigma_y": v["sigma_y_mean"],
                         "sigma_y_sem": v["sigma_y_sem"],
                         "sigma_y_err_mean": abs(v["sigma_y_mean"] - ref["sigma_y_mean"]) / abs(ref["sigma_y_mean"]),
                         "sigma_y_err_per_run_median": float(np.median(d_run)),
                         "g_int_over_g": v["g_int"], "g_int_err_mean_curve": abs(v["g_int"] - ref["g_int"]),
                         "g_int_err_per_run_median": (float(np.nanmedian(dgi)) if np.isfinite(dgi).any()
                                                      else float("nan")),
                         "cpu_s": v["cpu_s"],
                         "evaluations": v["evaluations"], "unconverged": v["unconverged"]})
            print(f"[{label}] {shape} dgamma={dg:g} ftol={ftol:g}: Sigma^y {v['sigma_y_mean']:.4e} +- "
                  f"{v['sigma_y_sem']:.1e} (per-run rel. error vs ref {np.median(d_run):.3f}), G_int/G "
                  f"{v['g_int']:.3f}; {v['cpu_s']:.0f} s", flush=True)
    return rows


def part_dgamma(a, out):
    out["dgamma"] = {"n": a.n_error, "seeds": a.seeds, "gamma_max": a.gamma_max,
                     "rows": _error_study(a, "dgamma", [(1e-3, 1e-13), (3e-4, 1e-13), (1e-4, 1e-13)])}


def part_ftol(a, out):
    out["ftol"] = {"n": a.n_error, "seeds": a.seeds, "gamma_max": a.gamma_max,
                   "rows": _error_study(a, "ftol", [(1e-3, f) for f in (1e-10, 1e-11, 1e-12, 1e-13, 1e-14)])}


def write_md(data, path):
    lines = ["# Shear benchmarks (`benchmarks/bench_shear.py`)", "",
             f"Machine: {data.get('machine', '?')}; shared with other jobs (timings are medians, ratios taken in "
             "one run). Commands: see the script's docstring.", ""]
    if "step" in data:
        lines += ["## Time per shear step, phi - phi_J = 1e-2, alpha = 1.5, dgamma = 1e-3", "",
                  "| shape | N | method | steps | shear_run s/step | evaluations/step | us/evaluation | bare step, "
                  "fresh model | bare step, kept model | shear_run / kept | fresh / kept | G (Hessian) s | "
                  "one --full point (1000 steps x 10 seeds) | old generator route / shear_step route |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for shape, r in data["step"].items():
            lines.append(f"| {shape} | {r['n']} | {r['method']} | {r['steps']} | {r['median_step_s']:.3f} | "
                         f"{r['median_evaluations']:.0f} | {r['us_per_evaluation']:.0f} | "
                         f"{r['median_step_bare_fresh_s']:.3f} | {r['median_step_bare_kept_s']:.3f} | "
                         f"{r['ratio_run_over_bare_kept']:.3f} | {r['ratio_fresh_over_kept']:.3f} | "
                         f"{r['modulus_s']:.2f} | {r['full_point_cpu_h']:.1f} CPU h | "
                         + (f"{r['ratio_generator_over_shear_step']:.3f} |" if "ratio_generator_over_shear_step" in r
                            else "- |"))
        lines += ["", "Medians over the steps, all variants interleaved in one run from the same start states. "
                  "Bare step = copy (fresh model) or not, affine move, FIRE relaxation; shear_run adds its "
                  "measurements of each relaxed state (once per step since pyjam.shear.shear_step; the last column "
                  "compares, interleaved, the route before it: a one-step generator with records of the step's start "
                  "and end, then the measurements). "
                  "fresh / kept is the price of a fresh pair list per step (bit-exact resumability); "
                  "shear_run / kept the price of everything it adds.", ""]
    for part, title in (("dgamma", "strain step dgamma (ftol 1e-13)"), ("ftol", "relaxation tolerance ftol "
                                                                              "(dgamma 1e-3)")):
        if part not in data:
            continue
        d = data[part]
        lines += [f"## Error against run time: {title}", "",
                  f"N = {d['n']}, alpha = 1.5, phi - phi_J = 1e-2, {d['seeds']} seeds, gamma to {d['gamma_max']}. "
                  "Reference: the last row of each shape. Per-run errors compare runs from the same start state; "
                  "after the first rearrangement the trajectories separate, so these are of the size of the "
                  "sample-to-sample spread unless the setting biases the result. CPU s is the sum of the steps' "
                  "wall times on a machine shared with other jobs (noisy); evaluations are the reliable cost.", "",
                  "| shape | dgamma | ftol | Sigma^y (mean +- sem) | rel. error of the mean | per-run rel. error "
                  "(median) | G_int/G (mean curve) | its error | per-run G_int/G error (median) | CPU s | "
                  "evaluations | unconverged steps |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in d["rows"]:
            lines.append(f"| {r['shape']} | {r['dgamma']:g} | {r['ftol']:g} | {r['sigma_y']:.4e} +- "
                         f"{r['sigma_y_sem']:.1e} | {r['sigma_y_err_mean']:.3f} | {r['sigma_y_err_per_run_median']:.3f}"
                         f" | {r['g_int_over_g']:.3f} | {r['g_int_err_mean_curve']:.3f} | "
                         f"{r['g_int_err_per_run_median']:.3f} | {r['cpu_s']:.0f} | {r['evaluations']} | "
                         f"{r['unconverged']} |")
        lines.append("")
    with open(path, "w") as fh:
        fh.write("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--parts", default="step,dgamma,ftol")
    ap.add_argument("--method", default="fire")
    ap.add_argument("--n-step", type=int, default=480)
    ap.add_argument("--steps", type=int, default=25)
    ap.add_argument("--n-error", type=int, default=48)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--gamma-max", type=float, default=0.5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--store", default=os.path.join("examples", "out", "bench_shear.h5"))
    a = ap.parse_args(argv)
    os.makedirs(RESULTS, exist_ok=True)
    jpath = os.path.join(RESULTS, "shear.json")
    data = json.load(open(jpath)) if os.path.exists(jpath) else {}
    data["machine"] = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, pyjam {pyjam.__version__}"
    warnings.simplefilter("ignore", RuntimeWarning)
    for part in a.parts.split(","):
        {"step": part_step, "dgamma": part_dgamma, "ftol": part_ftol}[part](a, data)
        with open(jpath, "w") as fh:
            json.dump(data, fh, indent=1)
        write_md(data, os.path.join(RESULTS, "shear.md"))
    print(f"wrote {jpath} and shear.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
