"""Benchmarks of the Newton relaxation and the predictor-corrector ladder (issue 8, items 3-4).

Run from the repository root with the installed (editable) package::

    python -P benchmarks/bench_newton.py [--repeats 3] [--jam-seeds 3]

Tables go to stdout and ``benchmarks/results/newton.md``, every number to
``newton.json``. Wall times are medians over repeats, speed ratios are taken in
the same run; one BLAS thread. States are made here from seeds (jam, then
compression), cached in ``--cache`` (default pyjam-bench-newton in the system's temporary directory).

(a) ``minimize(method="newton")`` against FIRE from the same start: the jammed
    N = 480 ellipse packing (alpha 1.5, vtol 1e-12) compressed affinely by dphi,
    dphi = 1e-6 ... 1e-1; both to ftol = 1e-14 (FIRE's cap 100 N + 1e5 steps).
(b) Which matrix: exact Hessian, Gauss-Newton, shifted Hessian where indefinite,
    exact Hessian on the rattlers, on jammed and unjammed starts.
(c) Quasistatic shear steps (dgamma 1e-3, shear_run) at dphi = 1e-2, N = 480 ellipses and dimers,
    FIRE and Newton interleaved; the strain route of G relaxed by each.
(d) ``jam``: disks N = 480, vtol = 1e-16, FIRE-only against method="newton" (phi_J, z_J,
    wall time per seed); ellipses alpha 1.5, N = 480, vtol = 1e-12.
(e) Knobs against run time: Newton ftol, stall_window, the ladder's resolution.
(f) Force floors of scipy CG / L-BFGS-B (V itself and the trapezoid objective) and Newton, N = 120.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
import warnings

if __name__ == "__main__":
    for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

import pyjam  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
warnings.simplefilter("ignore", pyjam.ConvergenceWarning)


def median_time(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, float(np.median(ts))


def cached(cache, name, make):
    path = os.path.join(cache, name + ".h5")
    if os.path.exists(path):
        return pyjam.load(path)
    ps = make()
    os.makedirs(cache, exist_ok=True)
    pyjam.save(path, ps, attrs={"made_by": "benchmarks/bench_newton.py"})
    return pyjam.load(path)


def jammed(cache, shape, alpha, n, seed, vtol=1e-12):
    return cached(cache, f"{shape}_{alpha}_{n}_seed{seed}_vtol{vtol:g}",
                  lambda: [pyjam.jam(shape, alpha, n, seed, vtol)])[0]


def compressed(p, dphi):
    q = p.copy()
    q.rescale_to(p.jam_result.phi_J + dphi)
    return q


def part_a(p, dphis, repeats):
    out = []
    for dphi in dphis:
        start = compressed(p, dphi)
        (qn, rn), tn = median_time(lambda: pyjam.minimize(start, "newton", ftol=1e-14), repeats)
        (qf, rf), tf = median_time(lambda: pyjam.minimize(start, "fire", ftol=1e-14), 1)
        dx = qn.positions - qf.positions
        dx -= dx.mean(axis=0)
        out.append({"dphi": dphi, "t_newton": tn, "t_fire": tf, "ratio": tf / tn,
                    "newton_force": qn.max_generalized_force(), "fire_force": qf.max_generalized_force(),
                    "newton_converged": rn.converged, "fire_converged": rf.converged,
                    "newton_iterations": rn.newton_iterations, "newton_total_iterations": rn.iterations,
                    "fallback": rn.fallback, "fire_steps": rf.iterations,
                    "max_dx_newton_fire": float(np.abs(dx).max())})
        print(f"  (a) dphi {dphi:g}: newton {tn:.3f}s ({rn.newton_iterations} it, F {out[-1]['newton_force']:.1e}) "
              f"fire {tf:.2f}s ({rf.iterations} steps, F {out[-1]['fire_force']:.1e}) ratio {tf / tn:.1f}", flush=True)
    return out


def part_b(p, repeats):
    variants = {"full (default)": {}, "gauss-newton": {"matrix": "gauss-newton"},
                "shift where indefinite": {"indefinite": "shift"}, "Hessian on rattlers": {"rattlers": "hessian"}}
    out = []
    for dphi in (2e-6, 2e-3, -3e-6, -1e-5):
        start = compressed(p, dphi)
        for name, kw in variants.items():
            (q, r), t = median_time(lambda: pyjam.minimize(start, "newton", ftol=1e-14, etol=1e-16,
                                                           newton_params=dict(kw, fire_burst=None) if kw else None),
                                    repeats)
            out.append({"dphi": dphi, "variant": name, "t": t, "converged": r.converged, "stop": r.stop,
                        "newton_iterations": r.newton_iterations, "iterations": r.iterations,
                        "fallback": r.fallback, "force": q.max_generalized_force(), "v_per_n": q.energy_per_particle()})
            print(f"  (b) dphi {dphi:g} {name}: {t:.3f}s {r.stop} {r.newton_iterations} it fallback {r.fallback}",
                  flush=True)
    return out


def part_c(states, repeats, steps=15):
    """Quasistatic shear steps through shear_run (dgamma 1e-3, ftol 1e-13), FIRE and Newton interleaved."""
    out = []
    for label, q in states:
        times = {"fire": [], "newton": []}
        runs = {}
        for _ in range(max(1, repeats // 2)):
            for m in ("fire", "newton"):
                run = pyjam.shear_run(q, 1e-3, steps * 1e-3, method=m, modulus=False)
                times[m] += list(run.wall_time[1:])
                runs[m] = run
        tn, tf = float(np.median(times["newton"])), float(np.median(times["fire"]))
        sf, sn = runs["fire"].sigma_xy, runs["newton"].sigma_xy
        g = {}
        for m in ("fire", "newton"):
            t0 = time.perf_counter()
            g[m] = (pyjam.shear_modulus(q, "strain", relax_method=m), time.perf_counter() - t0)
        g_h = pyjam.shear_modulus(q)
        out.append({"state": label, "steps": steps, "t_newton": tn, "t_fire": tf, "ratio": tf / tn,
                    "sigma_xy_max_rel_diff": float(np.max(np.abs(sf - sn)) / np.max(np.abs(sf))),
                    "g_hessian": g_h, "g_strain_fire": g["fire"][0], "t_strain_fire": g["fire"][1],
                    "g_strain_newton": g["newton"][0], "t_strain_newton": g["newton"][1]})
        print(f"  (c) {label}: step newton {tn * 1e3:.0f} ms fire {tf * 1e3:.0f} ms ratio {tf / tn:.2f}; "
              f"strain-route G fire {g['fire'][1]:.2f}s newton {g['newton'][1]:.2f}s", flush=True)
    return out


def part_d(seeds):
    out = []
    for shape, alpha, vtol, ss in (("disk", 1.0, 1e-16, seeds), ("ellipse", 1.5, 1e-12, seeds[:1])):
        for seed in ss:
            row = {"shape": shape, "alpha": alpha, "vtol": vtol, "seed": seed}
            p_hist = {}
            for method in ("fire", "newton"):
                t0 = time.perf_counter()
                p = pyjam.jam(shape, alpha, 480, seed, vtol, method=method)
                p_hist[method] = p.jam_result.history
                row[method] = {"t": time.perf_counter() - t0, "phi_J": p.jam_result.phi_J, "z_J": p.jam_result.z_J,
                               "converged": p.jam_result.converged, "evaluations": p.jam_result.evaluations}
            row["ratio"] = row["fire"]["t"] / row["newton"]["t"]
            for method in ("fire", "newton"):
                h = p_hist[method]
                row[method]["t_unjammed_steps"] = sum(x["wall_time"] for x in h if x["v_per_n"] < vtol)
                row[method]["t_jammed_steps"] = sum(x["wall_time"] for x in h if x["v_per_n"] >= vtol)
            out.append(row)
            print(f"  (d) {shape} seed {seed}: fire {row['fire']['t']:.2f}s newton {row['newton']['t']:.2f}s "
                  f"ratio {row['ratio']:.2f}; phi_J {row['fire']['phi_J']:.6f} / {row['newton']['phi_J']:.6f}",
                  flush=True)
    return out


def jam_statistics(rows):
    """Mean and standard error of phi_J, z_J and wall time per shape and method (part d)."""
    out = {}
    for shape in sorted({r["shape"] for r in rows}):
        rs = [r for r in rows if r["shape"] == shape]
        d = {"seeds": len(rs)}
        for m in ("fire", "newton"):
            for k in ("phi_J", "z_J", "t", "t_unjammed_steps", "t_jammed_steps"):
                v = np.array([r[m][k] for r in rs], dtype=float)
                d[f"{m}_{k}_mean"] = float(v.mean())
                d[f"{m}_{k}_sem"] = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")
        d["ratio_of_total_times"] = d["fire_t_mean"] / d["newton_t_mean"]
        out[shape] = d
    return out


def part_e(p, repeats):
    out = {"ftol": [], "stall_window": [], "resolution": []}
    start = compressed(p, 1e-5)
    ref, _ = pyjam.minimize(start, "newton", ftol=1e-14)
    for ftol in (1e-8, 1e-10, 1e-12, 1e-14):
        (q, r), t = median_time(lambda: pyjam.minimize(start, "newton", ftol=ftol), repeats)
        dx = q.positions - ref.positions
        dx -= dx.mean(axis=0)
        out["ftol"].append({"ftol": ftol, "t": t, "max_dx_vs_1e-14": float(np.abs(dx).max()),
                            "newton_iterations": r.newton_iterations})
    start = compressed(p, -1e-5)
    for w in (4, 10, 30):
        (q, r), t = median_time(lambda: pyjam.minimize(start, "newton", ftol=1e-14, etol=1e-16,
                                                       newton_params={"stall_window": w}), repeats)
        out["stall_window"].append({"stall_window": w, "t": t, "stop": r.stop, "fallback": r.fallback,
                                    "newton_iterations": r.newton_iterations,
                                    "fire_steps": r.iterations - r.newton_iterations})
    disk = pyjam.jam("disk", 1.0, 60, 1)
    for res in (0.2, 0.05, 0.01):
        t0 = time.perf_counter()
        rungs = list(pyjam.compression_ladder(disk, [2e-4, 4e-4, 6e-4], method="newton", resolution=res))
        t = time.perf_counter() - t0
        end = next((q.compression_result.branch_end for _, q in rungs if q.compression_result.branch_end), None)
        out["resolution"].append({"resolution": res, "t": t, "branch_end": end,
                                  "substeps": sum(q.compression_result.substeps for _, q in rungs)})
    print("  (e) done", flush=True)
    return out


def part_f(cache):
    """Force floors of CG / L-BFGS-B (V itself and the trapezoid objective) and Newton, N = 120."""
    out = []
    for shape, alpha in (("ellipse", 1.5), ("dimer", 1.5), ("disk", 1.0)):
        j = jammed(cache, shape, alpha, 120, 1)
        for dphi in (1e-6, 1e-3):
            p, _ = pyjam.minimize(compressed(j, dphi), "fire", ftol=1e-6)
            for method, objective in (("cg", "energy"), ("cg", "trapezoid"), ("lbfgs", "energy"),
                                      ("lbfgs", "trapezoid"), ("newton", None)):
                kw = {"objective": objective} if objective else {}
                t0 = time.perf_counter()
                q, r = pyjam.minimize(p, method, ftol=1e-16, max_steps=20000, **kw)
                out.append({"shape": shape, "dphi": dphi, "method": method, "objective": objective,
                            "force": r.max_generalized_force, "stop": r.stop, "iterations": r.iterations,
                            "t": time.perf_counter() - t0})
                print(f"  (f) {shape} dphi {dphi:g} {method} {objective}: floor {r.max_generalized_force:.1e} "
                      f"({r.stop}, {r.iterations} it)", flush=True)
    return out


def fmt_md(res):
    L = ["# pyjam Newton relaxation benchmark", "",
         f"{res['date']}, {res['platform']}, load average {res['load_start']:.2f} -> {res['load_end']:.2f}; "
         f"command `{res['command']}`; medians of {res['repeats']} repeats (wall time), ratios from the same run.", "",
         "## (a) minimize: Newton vs FIRE from the same start (N = 480 ellipses alpha 1.5, jam state compressed "
         "affinely by dphi, ftol = 1e-14)", "",
         "| dphi | Newton (s) | iterations | fallback | max gen. force | FIRE (s) | FIRE steps | FIRE force | "
         "FIRE / Newton | max dx Newton-FIRE |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["a"]:
        L.append(f"| {r['dphi']:g} | {r['t_newton']:.3f} | {r['newton_iterations']} | {r['fallback']} | "
                 f"{r['newton_force']:.1e} | {r['t_fire']:.2f} | {r['fire_steps']} | {r['fire_force']:.1e} | "
                 f"**{r['ratio']:.0f}** | {r['max_dx_newton_fire']:.1e} |")
    L += ["", "## (b) which matrix (same states; ftol 1e-14, etol 1e-16)", "",
          "| dphi | variant | time (s) | stop | Newton it. | all it. | fallback | force | V/N |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in res["b"]:
        L.append(f"| {r['dphi']:g} | {r['variant']} | {r['t']:.3f} | {r['stop']} | {r['newton_iterations']} | "
                 f"{r['iterations']} | {r['fallback']} | {r['force']:.1e} | {r['v_per_n']:.2e} |")
    L += ["", "## (c) quasistatic shear at dphi = 1e-2, N = 480 (dgamma = 1e-3, ftol 1e-13, shear_run, "
          "median step; methods interleaved) and the strain route of G", "",
          "| state | Newton step (s) | FIRE step (s) | FIRE / Newton | Sigma_xy max rel. diff | G strain FIRE (s) | "
          "G strain Newton (s) | G: Hessian / strain FIRE / strain Newton |", "|---|---|---|---|---|---|---|---|"]
    for r in res["c"]:
        L.append(f"| {r['state']} | {r['t_newton']:.3f} | {r['t_fire']:.3f} | **{r['ratio']:.2f}** | "
                 f"{r['sigma_xy_max_rel_diff']:.1e} | {r['t_strain_fire']:.2f} | {r['t_strain_newton']:.2f} | "
                 f"{r['g_hessian']:.6e} / {r['g_strain_fire']:.6e} / {r['g_strain_newton']:.6e} |")
    L += ["", "## (d) jam, N = 480: FIRE-only vs method='newton' (same seeds, same protocol)", "",
          "| shape | vtol | seed | FIRE (s) | Newton (s) | FIRE / Newton | phi_J FIRE | phi_J Newton | z_J FIRE | "
          "z_J Newton |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["d"]:
        L.append(f"| {r['shape']} | {r['vtol']:g} | {r['seed']} | {r['fire']['t']:.2f} | {r['newton']['t']:.2f} | "
                 f"{r['ratio']:.2f} | {r['fire']['phi_J']:.6f} | {r['newton']['phi_J']:.6f} | {r['fire']['z_J']:.4f} | "
                 f"{r['newton']['z_J']:.4f} |")
    if res["d"]:
        L += ["", "Means +- standard errors over the seeds; time split into the relaxations that ended unjammed "
              "(V/N < vtol) and jammed:", "",
              "| shape | seeds | method | phi_J | z_J | total (s) | unjammed steps (s) | jammed steps (s) |",
              "|---|---|---|---|---|---|---|---|"]
        for shape, d in jam_statistics(res["d"]).items():
            for m in ("fire", "newton"):
                L.append(f"| {shape} | {d['seeds']} | {m} | {d[m + '_phi_J_mean']:.5f} +- {d[m + '_phi_J_sem']:.5f} | "
                         f"{d[m + '_z_J_mean']:.3f} +- {d[m + '_z_J_sem']:.3f} | {d[m + '_t_mean']:.2f} | "
                         f"{d[m + '_t_unjammed_steps_mean']:.2f} | {d[m + '_t_jammed_steps_mean']:.2f} |")
            L.append(f"| {shape} | | FIRE / Newton | | | **{d['ratio_of_total_times']:.2f}** | | |")
    e = res["e"]
    L += ["", "## (e) knobs against run time", "", "Newton ftol (start: dphi = 1e-5; error against ftol = 1e-14):", "",
          "| ftol | time (s) | iterations | max dx |", "|---|---|---|---|"]
    L += [f"| {r['ftol']:g} | {r['t']:.3f} | {r['newton_iterations']} | {r['max_dx_vs_1e-14']:.1e} |"
          for r in e["ftol"]]
    L += ["", "stall_window (the FIRE-fallback threshold; start: dphi = -1e-5, a decompression to below onset):", "",
          "| stall_window | time (s) | stop | Newton it. | FIRE steps |", "|---|---|---|---|---|"]
    L += [f"| {r['stall_window']} | {r['t']:.3f} | {r['stop']} | {r['newton_iterations']} | {r['fire_steps']} |"
          for r in e["stall_window"]]
    L += ["", "ladder resolution (60 disks, seed 1, rungs 2e-4, 4e-4, 6e-4; the 5 % FIRE path unjams at 5.63e-4):", "",
          "| resolution | time (s) | substeps | branch end |", "|---|---|---|---|"]
    for r in e["resolution"]:
        b = r["branch_end"]
        be = "none" if b is None else f"{b['reason']} in ({b['dphi_lo']:.4g}, {b['dphi_hi']:.4g}]"
        L.append(f"| {r['resolution']:g} | {r['t']:.2f} | {r['substeps']} | {be} |")
    L += ["", "## (f) force floors (ftol = 1e-16, 2e4 iterations; N = 120 seed 1 jammed at vtol 1e-12, compressed "
          "by dphi, pre-relaxed by FIRE to 1e-6)", "",
          "| shape | dphi | method | objective | floor | stop | iterations | time (s) |",
          "|---|---|---|---|---|---|---|---|"]
    L += [f"| {r['shape']} | {r['dphi']:g} | {r['method']} | {r['objective'] or ''} | {r['force']:.1e} | {r['stop']} | "
          f"{r['iterations']} | {r['t']:.2f} |" for r in res["f"]]
    L.append("")
    return "\n".join(L)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--jam-seeds", type=int, default=3)
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "pyjam-bench-newton"))
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    ap.add_argument("--parts", default="abcdef")
    args = ap.parse_args()
    res = {"date": time.strftime("%Y-%m-%d %H:%M"), "platform": platform.platform(), "repeats": args.repeats,
           "load_start": os.getloadavg()[0],
           "command": "python -P benchmarks/bench_newton.py " + " ".join(sys.argv[1:])}
    old = os.path.join(args.out, "newton.json")
    if os.path.exists(old):            # parts not run now keep their earlier numbers
        with open(old) as f:
            prev = json.load(f)
        res.update({k: v for k, v in prev.items() if k in "abcdef" and k not in args.parts})
        res["earlier_parts"] = {k: prev.get("date") for k in "abcdef" if k not in args.parts and k in prev}
    ell = jammed(args.cache, "ellipse", 1.5, 480, 1)
    for k in "abcdef":
        res.setdefault(k, [] if k != "e" else {"ftol": [], "stall_window": [], "resolution": []})
    if "a" in args.parts:
        res["a"] = part_a(ell, [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1], args.repeats)
    if "b" in args.parts:
        res["b"] = part_b(ell, args.repeats)
    if "c" in args.parts:
        dim = jammed(args.cache, "dimer", 1.5, 480, 1)
        states = []
        for label, p in (("ellipses 1.5", ell), ("dimers 1.5", dim)):
            q = cached(args.cache, f"{label.split()[0]}_480_dphi1e-2",
                       lambda p=p: [pyjam.compress(p, 1e-2)])[0]
            states.append((label, q))
        res["c"] = part_c(states, args.repeats)
    if "d" in args.parts:
        res["d"] = part_d(list(range(1, args.jam_seeds + 1)))
    if "e" in args.parts:
        res["e"] = part_e(ell, args.repeats)
    if "f" in args.parts:
        res["f"] = part_f(args.cache)
    res["load_end"] = os.getloadavg()[0]
    os.makedirs(args.out, exist_ok=True)
    md = fmt_md(res)
    with open(os.path.join(args.out, "newton.md"), "w") as f:
        f.write(md)
    with open(os.path.join(args.out, "newton.json"), "w") as f:
        json.dump(res, f, indent=1, default=float)
    print(md)


if __name__ == "__main__":
    main()
