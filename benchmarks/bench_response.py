"""Benchmarks of the linear response: error of G against run time, and cost against N.

Run from the repository root with the installed (editable) package::

    python -P benchmarks/bench_response.py --quick    # a few minutes
    python -P benchmarks/bench_response.py            # more states, more repeats

Tables go to stdout and to ``benchmarks/results/response.md``; everything
(every measurement, the states used, load average) to
``benchmarks/results/response.json``. Timings are medians over repeats of
wall time (``time.perf_counter``) with the CPU time (``time.process_time``)
beside it; other jobs may share the machine, so the load average at start and
end is recorded. Everything runs in one process with one BLAS thread
(``--blas-threads`` keeps the library default).

States
------
Packings from ``pyjam.jam(shape, alpha, 48, seed=1)`` compressed along one
ladder (:func:`pyjam.compression_ladder`, the rungs listed per state), with
the rattlers deleted (a new Packing of the non-rattlers, same box), so that
the closed-form reference and ``hessian`` (which deletes rattlers itself)
see the same system. The
smallest contact overlap ``h_min`` of each state is listed: the FD stencil
must not open or close a contact, so steps above ~h_min are invalid.

Reference G
-----------
Disks and dimers: the closed-form Hessian, mixed strain derivative and
d2E/dgamma2 of ``pyjam.testing`` (independent of finite
differences). Ellipses (no closed form here): the strain method with
strain_step = 1e-7, 4 steps each way, ftol = 1e-14, cross-checked against the
Hessian method at step 1e-8 (the difference is printed).

What is measured
----------------
(a) Hessian method: relative error of G against the FD step (1e-4 ... 1e-10,
    and the default rule ``min(1e-6, 1e-2 h_min b_min)`` floored at 1e-10),
    and the time per G (hessian + eigendecomposition).
(b) Strain method: relative error of G against strain_step (1e-4 ... 1e-8)
    and the relaxation ftol (1e-12, 1e-13, 1e-14), time per G.
(c) Time of ``hessian``, ``shear_modulus(method="hessian")`` and ``modes``
    against N in {48, 120, 240, 480} for disks, dimers and ellipses
    (alpha = 1.5) at phi = 0.92 (disks 0.88): a random packing relaxed with
    FIRE (ftol 1e-12), well above onset, so no jamming run is needed; the
    cost does not depend on how the state was made.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

if __name__ == "__main__" and "--blas-threads" not in " ".join(sys.argv):
    # one BLAS thread: the machine is shared, and OpenBLAS threads spinning against other
    # jobs made eigh times vary tenfold (measured: 0.003-0.07 s for the same 96x96 problem)
    for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_v, "1")

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

import pyjam  # noqa: E402
from pyjam import compression as R  # noqa: E402
from pyjam.minimize import minimize  # noqa: E402

from pyjam.testing import closed_form_shear_modulus as closed_form_G, without_rattlers  # noqa: E402

RESULTS = os.path.join(HERE, "results")
FD_STEPS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
STRAIN_STEPS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
FTOLS = [1e-12, 1e-13, 1e-14]

QUICK_STATES = [("disk", 1.0, 1, 1e-2), ("dimer", 1.5, 1, 1e-5), ("dimer", 1.5, 1, 1e-2),
                ("ellipse", 1.01, 1, 1e-4), ("ellipse", 1.5, 1, 1e-4)]
FULL_STATES = QUICK_STATES + [("disk", 1.0, 1, 1e-5), ("dimer", 1.5, 1, 1e-4), ("ellipse", 1.5, 1, 1e-2),
                              ("ellipse", 1.002, 1, 1e-4), ("ellipse", 2.0, 1, 1e-3)]
LADDER = [1e-5, 1e-4, 1e-3, 1e-2]
SIZES = [48, 120, 240, 480]


def _load():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover
        return None


_mins = {}


def timed(fn, repeats):
    """(result of the last call, median wall, median cpu); the minimum wall goes to _mins[fn]."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    _mins["last"] = float(np.min(walls))
    return out, float(np.median(walls)), float(np.median(cpus))


_states = {}


def state(shape, alpha, seed, dphi):
    key = (shape, alpha, seed)
    if key not in _states:
        p = pyjam.jam(shape, alpha, 48, seed)
        _states[key] = dict(R.compression_ladder(p, LADDER))
    lad = _states[key]
    d = min(lad, key=lambda x: abs(math.log(x / dphi)))
    return without_rattlers(lad[d])


def reference(q):
    if q.shape in ("disk", "dimer"):
        return closed_form_G(q), "closed form"
    return pyjam.shear_modulus(q, "strain", strain_step=1e-7, ftol=1e-14), "strain 1e-7, ftol 1e-14"


def rel(a, b):
    return abs(a - b) / abs(b)


def part_a(states, repeats):
    out = []
    for shape, alpha, seed, dphi in states:
        q = state(shape, alpha, seed, dphi)
        g_ref, ref_kind = reference(q)
        hmin = float(q.contacts().overlap.min())
        rec = {"shape": shape, "alpha": alpha, "seed": seed, "dphi": dphi, "n": q.n, "h_min": hmin,
               "G_ref": g_ref, "reference": ref_kind, "rows": []}
        if shape == "ellipse":
            rec["G_hessian_1e-8"] = pyjam.shear_modulus(q, step=1e-8)
        for step in [None] + FD_STEPS:
            (g, det), wall, cpu = timed(
                lambda: pyjam.shear_modulus(q, hessian_method="fd", step=step, return_details=True), repeats)
            rec["rows"].append({"step": det["step"] if step is None else step, "default": step is None,
                                "G": g, "rel_err": rel(g, g_ref), "wall": wall, "cpu": cpu,
                                "n_zero_modes": det["n_zero_modes"], "n_negative": det["n_negative"]})
        out.append(rec)
        print(f"  (a) {shape} {alpha} dphi={dphi:g} done", flush=True)
    return out


def part_b(states, repeats):
    out = []
    for shape, alpha, seed, dphi in states:
        q = state(shape, alpha, seed, dphi)
        g_ref, ref_kind = reference(q)
        rec = {"shape": shape, "alpha": alpha, "seed": seed, "dphi": dphi, "n": q.n, "G_ref": g_ref,
               "reference": ref_kind, "rows": []}
        for ftol in FTOLS:
            for ss in STRAIN_STEPS:
                try:
                    g, wall, cpu = timed(lambda: pyjam.shear_modulus(q, "strain", strain_step=ss, ftol=ftol), repeats)
                    err = rel(g, g_ref)
                except RuntimeError as exc:
                    g, wall, cpu, err = math.nan, math.nan, math.nan, math.nan
                    print(f"    strain step {ss:g} ftol {ftol:g}: {exc}", flush=True)
                rec["rows"].append({"strain_step": ss, "ftol": ftol, "G": g, "rel_err": err, "wall": wall,
                                    "cpu": cpu})
        out.append(rec)
        print(f"  (b) {shape} {alpha} dphi={dphi:g} done", flush=True)
    return out


def part_c(sizes, repeats):
    out = []
    for shape, alpha, phi in (("disk", 1.0, 0.88), ("dimer", 1.5, 0.92), ("ellipse", 1.5, 0.92)):
        for n in sizes:
            p = pyjam.random_packing(shape, alpha, n, phi, seed=1)
            w0 = time.perf_counter()
            p, res = minimize(p, "fire", ftol=1e-12)
            t_relax = time.perf_counter() - w0
            reps = repeats if n <= 240 else max(3, repeats // 2)
            _, th, ch = timed(lambda: pyjam.hessian(p), reps)
            th_min = _mins["last"]
            _, tg, cg = timed(lambda: pyjam.shear_modulus(p), reps)
            tg_min = _mins["last"]
            m, tm, cm = timed(lambda: pyjam.modes(p), reps)
            tm_min = _mins["last"]
            dof = len(m.eigenvalues)
            out.append({"shape": shape, "alpha": alpha, "n": n, "phi": phi, "dof": dof,
                        "relax_converged": res.converged, "t_relax": t_relax,
                        "hessian_wall": th, "hessian_cpu": ch, "hessian_min": th_min, "G_wall": tg, "G_cpu": cg,
                        "G_min": tg_min, "modes_wall": tm, "modes_cpu": cm, "modes_min": tm_min, "repeats": reps})
            print(f"  (c) {shape} N={n}: hessian {th:.3f}s, G {tg:.3f}s, modes {tm:.3f}s", flush=True)
    return out


def fmt_md(res):
    L = [f"# pyjam linear-response benchmark ({res['mode']})", "",
         f"{res['date']}, {res['platform']}, load average {res['load_start']} -> {res['load_end']}. "
         "Times: median wall (cpu) seconds. States: N = 48, seed 1, rattlers deleted.", ""]
    if res.get("a"):
        L += ["## (a) Hessian method: |G / G_ref - 1| against the FD step, time per G", ""]
        hdr = ("| state | h_min | G_ref (reference) | default step | " + " | ".join(f"{s:g}" for s in FD_STEPS)
               + " | time/G |")
        L += [hdr, "|" + "---|" * (5 + len(FD_STEPS))]
        for r in res["a"]:
            d = r["rows"][0]
            errs = " | ".join(f"{x['rel_err']:.1e}" for x in r["rows"][1:])
            L.append(f"| {r['shape']} {r['alpha']:g}, dphi {r['dphi']:g} | {r['h_min']:.1e} | "
                     f"{r['G_ref']:.6e} ({r['reference']}) | {d['step']:.1e}: {d['rel_err']:.1e} | {errs} | "
                     f"{d['wall']:.3f} ({d['cpu']:.3f}) |")
        ell = [r for r in res["a"] if "G_hessian_1e-8" in r]
        if ell:
            L += ["", "Ellipse references (strain method) against the Hessian method at step 1e-8: "
                  + "; ".join(f"{r['shape']} {r['alpha']:g} dphi {r['dphi']:g}: "
                              f"{rel(r['G_hessian_1e-8'], r['G_ref']):.1e}" for r in ell)]
        L.append("")
    if res.get("b"):
        L += ["## (b) Strain method: |G / G_ref - 1| against strain_step (rows: ftol), time per G", ""]
        hdr = "| state | ftol | " + " | ".join(f"{s:g}" for s in STRAIN_STEPS) + " | time/G at each step |"
        L += [hdr, "|" + "---|" * (3 + len(STRAIN_STEPS))]
        for r in res["b"]:
            for ftol in FTOLS:
                rows = [x for x in r["rows"] if x["ftol"] == ftol]
                errs = " | ".join(f"{x['rel_err']:.1e}" for x in rows)
                ts = ", ".join(f"{x['wall']:.2f}" for x in rows)
                L.append(f"| {r['shape']} {r['alpha']:g}, dphi {r['dphi']:g} | {ftol:g} | {errs} | {ts} |")
        L.append("")
    if res.get("c"):
        L += ["## (c) Cost against N (relaxed random packings above onset)", "",
              f"Median wall (cpu) [min] seconds; BLAS threads: {res.get('blas_threads')}.", "",
              "| shape | N | dof | hessian | shear_modulus | modes |", "|---|---|---|---|---|---|"]
        for r in res["c"]:
            L.append(f"| {r['shape']} {r['alpha']:g} | {r['n']} | {r['dof']} | {r['hessian_wall']:.3f} "
                     f"({r['hessian_cpu']:.3f}) [{r['hessian_min']:.3f}] | {r['G_wall']:.3f} ({r['G_cpu']:.3f}) "
                     f"[{r['G_min']:.3f}] | {r['modes_wall']:.3f} ({r['modes_cpu']:.3f}) [{r['modes_min']:.3f}] |")
        # scaling exponents from the two largest sizes
        L += [""]
        for shape in ("disk", "dimer", "ellipse"):
            rs = [r for r in res["c"] if r["shape"] == shape]
            if len(rs) >= 2:
                a, b = rs[-2], rs[-1]
                k = math.log(b["hessian_wall"] / a["hessian_wall"]) / math.log(b["n"] / a["n"])
                km = math.log(b["modes_wall"] / a["modes_wall"]) / math.log(b["n"] / a["n"])
                L.append(f"- {shape}: time ~ N^{k:.2f} (hessian), N^{km:.2f} (modes) between N = {a['n']} "
                         f"and {b['n']}")
        L.append("")
    return "\n".join(L)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--parts", default="a,b,c")
    ap.add_argument("--out", default=RESULTS)
    ap.add_argument("--blas-threads", action="store_true", help="keep the BLAS default thread count")
    a = ap.parse_args(argv)
    parts = set(a.parts.split(","))
    states = QUICK_STATES if a.quick else FULL_STATES
    repeats = 3 if a.quick else 5
    res = {"mode": "quick" if a.quick else "full", "date": time.strftime("%Y-%m-%d %H:%M"),
           "platform": f"{platform.machine()} {os.cpu_count()} cpus, python {platform.python_version()}, "
                       f"pyjam {pyjam.__version__}",
           "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
           "load_start": _load(), "fd_steps": FD_STEPS, "strain_steps": STRAIN_STEPS, "ftols": FTOLS}
    t0 = time.perf_counter()
    if "a" in parts:
        res["a"] = part_a(states, repeats)
    if "b" in parts:
        res["b"] = part_b(states, 1 if a.quick else 3)
    if "c" in parts:
        res["c"] = part_c(SIZES, repeats)
    res["load_end"] = _load()
    res["total_wall"] = time.perf_counter() - t0
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "response.json"), "w") as f:
        json.dump(res, f, indent=1, default=float)
    md = fmt_md(res)
    with open(os.path.join(a.out, "response.md"), "w") as f:
        f.write(md)
    print()
    print(md)
    print(f"total {res['total_wall']:.0f} s; wrote {a.out}/response.json, response.md")


if __name__ == "__main__":
    main()
