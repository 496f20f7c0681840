"""Python overhead per minimizer evaluation: FIRE (loop in Fortran) against scipy's CG / L-BFGS-B.

For each shape (disks, dimers and ellipses at alpha = 1.5) and N, a random packing at
phi = 0.88 is pre-relaxed by FIRE to a largest generalized force of 1e-6 (far above
jamming, so no minimizer stops early). Then, with medians over ``--repeats``:

bare
    One ``EnergyModel.energy_gradient`` call (the Fortran evaluation through f2py).
fire, cg, lbfgs
    The marginal wall time per evaluation of ``pyjam.minimize``: the difference of a run
    capped at ``--steps`` iterations and one capped at 20, divided by the difference of
    their evaluation counts. Set-up costs (copy, pair list, rotation lengths, the final
    verdict) cancel.

``overhead = marginal - bare`` is what each method adds per evaluation outside the
Fortran energy: for FIRE the Fortran integrator, for CG / L-BFGS-B scipy's Python
iteration and line search and pyjam's objective wrapper (the trapezoid objective, the
callback's convergence check).

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_overhead.py            # N = 120, 480, 1920
    python benchmarks/bench_overhead.py --quick                           # N = 480 only, 3 repeats

Writes ``benchmarks/results/overhead.json`` and ``overhead.md`` (``*_quick`` with --quick).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import pyjam
from pyjam.minimize import rotation_lengths

RESULTS = Path(__file__).resolve().parent / "results"
SHAPES = [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)]


def bare_eval_us(packing, repeats):
    """Median wall time of one Fortran energy + gradient call, in microseconds."""
    rl = rotation_lengths(packing, "auto") if packing.rotational else np.ones(packing.n)
    model = packing.model()
    q = np.ascontiguousarray(packing.coordinates(rl), dtype=np.float64)
    model.energy_gradient(q, rl)
    samples = []
    for _ in range(repeats):
        k = 200
        t = time.perf_counter()
        for _ in range(k):
            model.energy_gradient(q, rl)
        samples.append((time.perf_counter() - t) / k * 1e6)
    return float(np.median(samples))


def marginal_eval_us(packing, method, steps, repeats):
    """Median marginal wall time per evaluation of minimize(method), and evaluations per iteration."""
    per_eval, per_iter = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        _, r1 = pyjam.minimize(packing, method, ftol=1e-30, max_steps=20)
        t1 = time.perf_counter() - t
        t = time.perf_counter()
        _, r2 = pyjam.minimize(packing, method, ftol=1e-30, max_steps=steps)
        t2 = time.perf_counter() - t
        de = r2.evaluations - r1.evaluations
        di = r2.iterations - r1.iterations
        if de <= 0 or di <= 0:
            raise RuntimeError(f"{method} stopped early ({r2.stop}): choose a start farther from a minimum")
        per_eval.append((t2 - t1) / de * 1e6)
        per_iter.append(de / di)
    return float(np.median(per_eval)), float(np.median(per_iter))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", default="120,480,1920", help="particle numbers (comma separated)")
    ap.add_argument("--steps", type=int, default=400, help="iteration cap of the long run")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="N = 480, 3 repeats")
    args = ap.parse_args(argv)
    ns = [480] if args.quick else [int(s) for s in args.n.split(",")]
    repeats = 3 if args.quick else args.repeats
    load0 = os.getloadavg()[0]
    rows = []
    for n in ns:
        for shape, alpha in SHAPES:
            p = pyjam.random_packing(shape, alpha, n, phi=0.88, seed=1)
            p, res = pyjam.minimize(p, "fire", ftol=1e-6)
            bare = bare_eval_us(p, repeats)
            row = {"shape": shape, "alpha": alpha, "n": n, "bare_us": bare}
            for method in ("fire", "cg", "lbfgs"):
                us, ev_per_it = marginal_eval_us(p, method, args.steps, repeats)
                row[f"{method}_us"] = us
                row[f"{method}_overhead_us"] = us - bare
                row[f"{method}_evals_per_iteration"] = ev_per_it
            rows.append(row)
            print(f"{shape:8s} N={n:5d} bare {bare:7.1f} us | " + " | ".join(
                f"{m} {row[m + '_us']:7.1f} (+{row[m + '_overhead_us']:6.1f})" for m in ("fire", "cg", "lbfgs")),
                flush=True)
    env = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "pyjam_version": pyjam.__version__,
           "numpy": np.__version__, "python": platform.python_version(), "platform": platform.platform(),
           "load_average_start": load0, "load_average_end": os.getloadavg()[0],
           "command": "python benchmarks/bench_overhead.py" + (" --quick" if args.quick else ""),
           "steps": args.steps, "repeats": repeats}
    suffix = "_quick" if args.quick else ""
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"overhead{suffix}.json").write_text(json.dumps({"environment": env, "rows": rows}, indent=1))
    lines = ["# Python overhead per minimizer evaluation (`benchmarks/bench_overhead.py`)", "",
             f"{env['date']}, {env['platform']}, pyjam {env['pyjam_version']}, load average "
             f"{env['load_average_start']:.2f} -> {env['load_average_end']:.2f}; command `{env['command']}`; "
             f"medians of {repeats} repeats, marginal time per evaluation between runs capped at 20 and "
             f"{args.steps} iterations (set-up cancels). Random packings at phi = 0.88, pre-relaxed by FIRE to 1e-6.",
             "", "| shape | N | Fortran energy+gradient (us) | FIRE us/eval (overhead) | CG us/eval (overhead) | "
             "L-BFGS-B us/eval (overhead) | evals/iteration CG, L-BFGS-B |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['shape']} | {r['n']} | {r['bare_us']:.1f} | "
                     f"{r['fire_us']:.1f} ({r['fire_overhead_us']:+.1f}) "
                     f"| {r['cg_us']:.1f} ({r['cg_overhead_us']:+.1f}) | {r['lbfgs_us']:.1f} "
                     f"({r['lbfgs_overhead_us']:+.1f}) | {r['cg_evals_per_iteration']:.2f}, "
                     f"{r['lbfgs_evals_per_iteration']:.2f} |")
    lines += ["", "Overhead = marginal time per evaluation minus the bare Fortran call: what the method adds outside "
              "the energy (FIRE: its Fortran integrator; CG / L-BFGS-B: scipy's Python iteration and line search, "
              "pyjam's objective wrapper and callback)."]
    (RESULTS / f"overhead{suffix}.md").write_text("\n".join(lines) + "\n")
    print("wrote", RESULTS / f"overhead{suffix}.md")


if __name__ == "__main__":
    main()
