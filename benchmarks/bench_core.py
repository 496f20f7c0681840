"""Benchmarks of pyjam's Fortran core: energy+gradient cost, call overheads,
and the accuracy/cost trade-off of the Perram-Wertheim Newton tolerance.

Run with the package installed (regular or editable); a script's own
directory, not the working directory, goes first on sys.path, so the source
tree does not shadow the installed package (any Python >= 3.10)::

    python benchmarks/bench_core.py            # full run, ~2-4 minutes
    python benchmarks/bench_core.py --quick    # smoke run, a few seconds

Readable tables go to stdout; everything is also saved as JSON
(``benchmarks/results/core.json``, or ``core_quick.json`` with ``--quick``)
together with a plot of the tolerance table
(``benchmarks/results/pw_newton_tol.png``, ``..._quick.png``).

What is measured
----------------
1. Time per ``EnergyModel.energy_gradient`` call for disks (alpha 1), rigid
   dimers and ellipses (alpha 1.5) at phi = 0.88, N = 120 ... 7680, for the
   random initial configuration of ``pyjam.random_packing`` (many deep
   overlaps) and for a relaxed-ish one (a few hundred steepest-descent steps
   from it). Reported: median and min per call, per particle, per listed
   (candidate) pair, Newton updates per PW solve, and the scaling with N;
   PASS/MISS against the targets (N=480 ellipses <= 150 us, N=480 dimers
   <= 30 us, per-particle time at N=7680 within 1.5x of that at N=480 / 120).
2. The f2py call overhead: a trivial call (``contact_record_size``) and
   ``energy_gradient`` for two far-apart particles (no listed pairs), through
   the EnergyModel wrapper and through the raw f2py function.
3. The Python overhead of ``Packing.energy()`` + ``Packing.gradient()``
   against one raw model call (each Packing method builds the coordinate
   array and makes its own energy_gradient call).
4. The Perram-Wertheim Newton tolerance: for each tol, on a batch of random
   ellipse pairs (random orientations and directions, alpha in
   {1.002, 1.5, 3}, size ratio 1 or 1.4): the relative error of sigma and of
   d sigma / d theta_i against an independent extended-precision reference
   (bisection on dF/dlambda of the matrix form of F in numpy longdouble,
   itself checked against mpmath on a subset) and against tol = 1e-15; the
   lambda error; Newton updates; time per pair of contact_distance; and the
   time per energy+gradient call of N=480 ellipses at that tol.

Timings use time.perf_counter; every number is the MEDIAN (and min) over
several samples, each sample averaging many back-to-back calls, because the
benchmark machines are small and noisy. Cases that are compared with each
other (the N of one shape, the tolerances, raw vs wrapped calls) are sampled
interleaved, round-robin, so that a burst of outside load hits them alike.
The ``cpu/wall`` column (process CPU time over wall time, median) flags
samples taken while the process was descheduled: well below 1 means the
machine was busy and the wall times are inflated. PASS/MISS verdicts use the
medians; the verdict on the mins is printed next to them. Load averages,
the git commit and the locally modified files are recorded in the JSON.

tol = 0 is refused everywhere (the core returns an error status): the
iteration could then only stop when an update is exactly zero. An earlier
run with tol = 0: 16.7 updates per pair, 2 of 100,000 pairs hit maxit.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import pyjam
from pyjam.geometry import DEFAULT_PW_MAXIT, DEFAULT_PW_TOL

_api = pyjam._core.pyjam_api

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS = HERE / "results"

SHAPES = (("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5))
PHI = 0.88
TOLS = [1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14]
REF_TOL = 1e-15
PW_MAXIT = 60
PW_ALPHAS = (1.002, 1.5, 3.0)
PW_SIZE_RATIOS = (1.0, 1.4)

# Targets (section 1).
TARGET_US = {("ellipse", 480): 150.0, ("dimer", 480): 30.0}
TARGET_LINEAR = 1.5


# ---------------------------------------------------------------------------
# timing and printing helpers
# ---------------------------------------------------------------------------
def _calibrate(fn, target):
    """Number of back-to-back calls of ``fn`` that last about ``target`` seconds."""
    inner = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        dt = time.perf_counter() - t0
        if dt >= 0.1 * target or inner >= 1 << 24:
            break
        inner *= 4
    return int(math.ceil(inner * target / max(dt, 1e-9)))


def bench_set(cases, *, target=0.1, samples=9, min_inner=1, warmup=3):
    """Per-call times of several zero-argument callables, measured interleaved.

    Each of ``samples`` rounds times one sample of every case in turn (a
    sample = ``inner`` back-to-back calls lasting about ``target`` s), so that
    a burst of load from other processes hits all cases alike and ratios
    between them stay meaningful. Returns {name: {median, min, max, ...}}
    in seconds per call.
    """
    inner = {}
    for k, fn in cases.items():
        for _ in range(warmup):
            fn()
        inner[k] = max(min_inner, _calibrate(fn, target))
    times = {k: [] for k in cases}
    cpu = {k: [] for k in cases}
    for _ in range(samples):
        for k, fn in cases.items():
            n = inner[k]
            c0 = time.process_time()
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            t1 = time.perf_counter()
            c1 = time.process_time()
            times[k].append((t1 - t0) / n)
            cpu[k].append((c1 - c0) / n)
    out = {}
    for k, t in times.items():
        t = np.array(t)
        c = np.array(cpu[k])
        # cpu/wall < 1: the process was descheduled (other load on the machine)
        out[k] = {"median": float(np.median(t)), "min": float(t.min()), "max": float(t.max()),
                  "cpu_median": float(np.median(c)), "cpu_over_wall": float(np.median(c / t)),
                  "inner": int(inner[k]), "samples": int(samples)}
    return out


def bench(fn, *args, **kw):
    """Per-call time of ``fn(*args)`` (see :func:`bench_set`)."""
    return bench_set({"fn": lambda: fn(*args)}, **kw)["fn"]


def table(headers, rows, title=None):
    """Print a right-aligned plain-text table."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    w = [max(len(r[k]) for r in cells) for k in range(len(headers))]
    if title:
        print(f"\n{title}")
    line = "  ".join(h.rjust(w[k]) for k, h in enumerate(cells[0]))
    print(line)
    print("-" * len(line))
    for r in cells[1:]:
        print("  ".join(c.rjust(w[k]) for k, c in enumerate(r)))


def fmt_tol(t):
    return "0" if t == 0 else f"{t:.0e}"


def fmt_err(x):
    return "0" if x == 0 else f"{x:.1e}"


def verdict(ok):
    return "PASS" if ok else "MISS"


# ---------------------------------------------------------------------------
# environment
# ---------------------------------------------------------------------------
def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_state():
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO,
                               capture_output=True, text=True, timeout=10).stdout.split("\n")
        return {"commit": rev, "modified_files": [d[3:] for d in dirty if d.strip()]}
    except (OSError, subprocess.SubprocessError):
        return None


def build_options():
    """Meson options of the editable build, if found (best effort)."""
    out = {}
    for f in sorted(REPO.glob("build/*/meson-info/intro-buildoptions.json")):
        try:
            opts = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        out[f.parent.parent.name] = {o["name"]: o["value"] for o in opts
                                     if o["name"] in ("buildtype", "optimization", "debug", "native")}
    return out


def environment(args):
    try:
        import mpmath
        mp_version = mpmath.__version__
    except ImportError:
        mp_version = None
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "pyjam_version": pyjam.__version__,
        "pyjam_core": getattr(pyjam._core, "__file__", None),
        "numpy_version": np.__version__,
        "mpmath_version": mp_version,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "loadavg_start": list(os.getloadavg()),
        "git": git_state(),
        "build_options": build_options(),
        "quick": bool(args.quick),
        "default_pw_tol": DEFAULT_PW_TOL,
        "default_pw_maxit": DEFAULT_PW_MAXIT,
    }


# ---------------------------------------------------------------------------
# 1. energy + gradient scaling
# ---------------------------------------------------------------------------
def relax(m, q, rl, steps):
    """Adaptive steepest descent: removes the deep overlaps of a random start."""
    e, g = m.energy_gradient(q, rl)
    dt = 0.1
    for _ in range(steps):
        qn = q - dt * g
        en, gn = m.energy_gradient(qn, rl)
        if en <= e:
            q, e, g = qn, en, gn
            dt = min(1.2 * dt, 1.0)
        else:
            dt *= 0.5
    return np.ascontiguousarray(q), e


class Counted:
    """``m.energy_gradient(q, rl)`` as a zero-argument callable that counts its
    calls and, over the timing, the Newton statistics and pair-list rebuilds."""

    def __init__(self, m, q, rl):
        self.m, self.q, self.rl = m, q, rl
        m.energy_gradient(q, rl)  # build the list
        self.calls = 0
        self.stats0 = np.array(getattr(m, "stats", np.zeros(3)), copy=True)
        self.builds0 = m.n_builds

    def __call__(self):
        self.calls += 1
        return self.m.energy_gradient(self.q, self.rl)

    def summary(self):
        ds = np.asarray(getattr(self.m, "stats", self.stats0)) - self.stats0
        return {"newton_per_solve": float(ds[0] / ds[1]) if ds[1] else None,
                "solves_per_call": float(ds[1] / max(self.calls, 1)),
                "failed_solves": int(ds[2]), "rebuilds_while_timing": self.m.n_builds - self.builds0}


def section_scaling(cfg):
    rows, res = [], []
    states = ("random", "relaxed") if cfg["relax_steps"] else ("random",)
    for shape, alpha in SHAPES:
        cases, meta = {}, {}
        for n in cfg["ns"]:
            rl = np.ones(n)
            for state in states:
                p = pyjam.random_packing(shape, alpha, n, PHI, cfg["seed"])
                m = p.model()
                q = np.ascontiguousarray(p.coordinates())
                e0 = m.energy_gradient(q, rl)[0]
                e1 = e0
                if state == "relaxed":
                    q, e1 = relax(m, q, rl, cfg["relax_steps"])
                    m.invalidate()  # fresh list around the relaxed positions
                cases[(n, state)] = Counted(m, q, rl)
                meta[(n, state)] = (e0 / n, e1 / n)
        # all N and both configurations of one shape interleaved
        times = bench_set(cases, target=cfg["target"], samples=cfg["samples"], min_inner=cfg["min_inner"])
        for key, c in cases.items():
            n, state = key
            t = {**times[key], **c.summary()}
            npairs = c.m.n_pairs
            r = {"shape": shape, "alpha": alpha, "n": n, "phi": PHI, "state": state,
                 "energy_per_particle": meta[key][1], "n_pairs": npairs,
                 "us_median": t["median"] * 1e6, "us_min": t["min"] * 1e6,
                 "ns_per_particle": t["median"] / n * 1e9,
                 "ns_per_pair": t["median"] / max(npairs, 1) * 1e9, "timing": t}
            if state == "relaxed":
                r["energy_per_particle_before_relax"] = meta[key][0]
            res.append(r)
            rows.append([shape, f"{alpha:g}", n, state, f"{r['energy_per_particle']:.2e}", npairs,
                         f"{r['us_median']:.1f}", f"{r['us_min']:.1f}",
                         f"{r['ns_per_particle']:.1f}", f"{r['ns_per_pair']:.1f}",
                         "-" if t["newton_per_solve"] is None else f"{t['newton_per_solve']:.2f}",
                         t["rebuilds_while_timing"], f"{t['cpu_over_wall']:.2f}"])
    table(["shape", "alpha", "N", "config", "E/N", "pairs", "med us", "min us", "ns/part",
           "ns/pair", "newton/solve", "rebuilds", "cpu/wall"], rows,
          title=f"1. energy_gradient per call, phi = {PHI} (median / min over samples; 'relaxed' = "
                f"{cfg['relax_steps']} steepest-descent steps)")

    # scaling and targets
    nmax = max(cfg["ns"])
    srows, checks, scaling = [], [], []
    for shape, _alpha in SHAPES:
        for state in ("random", "relaxed"):
            t = {r["n"]: r["us_median"] for r in res if r["shape"] == shape and r["state"] == state}
            tmin = {r["n"]: r["us_min"] for r in res if r["shape"] == shape and r["state"] == state}
            if not t:
                continue
            row = [shape, state]
            rec = {"shape": shape, "state": state}
            for nb in (120, 480):
                if nb in t and nmax in t and nmax > nb:
                    ratio = t[nmax] / t[nb]
                    lin = ratio / (nmax / nb)
                    rec[f"t{nmax}_over_t{nb}"] = ratio
                    rec[f"linearity_vs_{nb}"] = lin
                    row += [f"{ratio:.1f} (vs {nmax // nb})", f"{lin:.2f}"]
                    if state == "random":
                        lmin = (tmin[nmax] / tmin[nb]) / (nmax / nb)
                        rec[f"linearity_vs_{nb}_from_min"] = lmin
                        checks.append({"target": f"{shape}: (t({nmax})/{nmax})/(t({nb})/{nb}) <= {TARGET_LINEAR}",
                                       "value": lin, "value_min": lmin, "limit": TARGET_LINEAR,
                                       "pass": lin <= TARGET_LINEAR, "pass_min": lmin <= TARGET_LINEAR})
                else:
                    row += ["-", "-"]
            srows.append(row)
            scaling.append(rec)
    table(["shape", "config", f"t{nmax}/t120", "lin vs 120", f"t{nmax}/t480", "lin vs 480"], srows,
          title=f"1b. scaling with N (lin = per-particle time at N={nmax} over that at the smaller N; 1 = linear)")
    for (shape, n), lim in TARGET_US.items():
        r = [r for r in res if r["shape"] == shape and r["n"] == n and r["state"] == "random"]
        if r:
            v, vmin = r[0]["us_median"], r[0]["us_min"]
            checks.insert(0, {"target": f"N={n} {shape} alpha=1.5 phi={PHI}: <= {lim:g} us/call",
                              "value": v, "value_min": vmin, "limit": lim, "pass": v <= lim,
                              "pass_min": vmin <= lim})
    return res, scaling, checks


# ---------------------------------------------------------------------------
# 2. f2py overhead, 3. Packing overhead
# ---------------------------------------------------------------------------
def raw_call(m, q, rl):
    """A zero-argument callable making exactly the f2py call that
    ``m.energy_gradient(q, rl)`` makes, without the EnergyModel wrapper.

    The arguments are captured by spying on ``pyjam.energy._api`` during one
    real call, so this does not depend on the facade's signature.
    """
    import pyjam.energy as energy_mod
    real, seen = energy_mod._api, {}

    class Spy:
        def __getattr__(self, name):
            f = getattr(real, name)
            if name != "energy_gradient":
                return f

            def spy(*a, **k):
                seen.setdefault("call", (a, k))
                return f(*a, **k)
            return spy

    energy_mod._api = Spy()
    try:
        m.energy_gradient(q, rl)
    finally:
        energy_mod._api = real
    a, k = seen["call"]
    f = real.energy_gradient
    return lambda: f(*a, **k)


def section_overhead(cfg):
    kw = dict(target=cfg["target"] / 3, samples=cfg["samples"])
    cases, labels = {}, {}
    cases["python_noop_lambda"] = lambda: None
    labels["python_noop_lambda"] = "python no-op lambda (loop baseline)"
    cases["contact_record_size"] = _api.contact_record_size
    labels["contact_record_size"] = "_api.contact_record_size()"
    for shape, alpha in SHAPES:
        p = pyjam.Packing(shape, alpha, [[1.0, 1.0], [7.0, 7.0]], [0.3, 1.2], [1.0, 1.4], 14.0)
        m = p.model()
        q = np.ascontiguousarray(p.coordinates())
        rl = np.ones(2)
        m.energy_gradient(q, rl)
        assert m.n_pairs == 0, m.n_pairs
        cases[f"model_energy_gradient_n2_{shape}"] = lambda m=m, q=q, rl=rl: m.energy_gradient(q, rl)
        labels[f"model_energy_gradient_n2_{shape}"] = f"EnergyModel.energy_gradient, N=2 {shape}"
        cases[f"raw_energy_gradient_n2_{shape}"] = raw_call(m, q, rl)
        labels[f"raw_energy_gradient_n2_{shape}"] = f"_api.energy_gradient (raw f2py), N=2 {shape}"
    r1 = np.array([[1.3, 0.4]])
    one = np.ones(1)
    r1t = np.ascontiguousarray(r1.T)
    cases["contact_distance_public_1pair"] = lambda: pyjam.contact_distance(r1, 0.1, 0.7, 1.5, 1.0, 2.1, 1.4)
    labels["contact_distance_public_1pair"] = "pyjam.contact_distance, 1 pair"
    cases["contact_distance_raw_1pair"] = lambda: _api.contact_distance(
        r1t, 0.1 * one, 0.7 * one, 1.5 * one, one, 2.1 * one, 1.4 * one, DEFAULT_PW_TOL, DEFAULT_PW_MAXIT)
    labels["contact_distance_raw_1pair"] = "_api.contact_distance (raw f2py), 1 pair (incl. 6 tiny array ops)"
    res = bench_set(cases, **kw)
    rows = [[labels[k], f"{t['median'] * 1e9:.0f}", f"{t['min'] * 1e9:.0f}"] for k, t in res.items()]
    table(["call", "median ns", "min ns"], rows, title="2. call overheads (no pairs: no work done in Fortran)")

    # 3. Packing.energy() + Packing.gradient() vs the model call
    prows, pres = [], []
    for shape, alpha in SHAPES:
        for n in [n for n in cfg["ns"] if n <= 480]:
            p = pyjam.random_packing(shape, alpha, n, PHI, cfg["seed"])
            m = p.model()
            q = np.ascontiguousarray(p.coordinates())
            rl = np.ones(n)
            m.energy_gradient(q, rl)
            t = bench_set({"raw": raw_call(m, q, rl),
                           "model": lambda: m.energy_gradient(q, rl),
                           "packing": lambda: (p.energy(), p.gradient())},
                          target=cfg["target"], samples=cfg["samples"])
            t_raw, t_mod, t_pk = (t[k]["median"] for k in ("raw", "model", "packing"))
            over = 0.5 * t_pk - t_mod
            rec = {"shape": shape, "n": n, "us_raw_f2py": t_raw * 1e6, "us_model": t_mod * 1e6,
                   "us_packing_energy_plus_gradient": t_pk * 1e6,
                   "ratio_packing_pair_over_model": t_pk / t_mod,
                   "us_overhead_per_packing_call": over * 1e6,
                   "us_overhead_model_wrapper": (t_mod - t_raw) * 1e6, "timing": t}
            pres.append(rec)
            prows.append([shape, n, f"{t_raw * 1e6:.1f}", f"{t_mod * 1e6:.1f}", f"{t_pk * 1e6:.1f}",
                          f"{t_pk / t_mod:.2f}", f"{over * 1e6:.1f}", f"{(t_mod - t_raw) * 1e6:.2f}"])
    table(["shape", "N", "raw f2py us", "model us", "E()+G() us", "ratio", "ovh/Packing call us",
           "model wrapper us"], prows,
          title="3. Packing.energy() + Packing.gradient() vs one EnergyModel.energy_gradient call, medians\n"
                "   (E()+G() makes two model calls; 'ovh/Packing call' = (E()+G())/2 - model)")
    return res, pres


# ---------------------------------------------------------------------------
# 4. Perram-Wertheim Newton tolerance
# ---------------------------------------------------------------------------
def random_pairs(m, rng):
    """Random ellipse pairs: orientations, directions, alpha, size ratio."""
    alpha = rng.choice(PW_ALPHAS, size=m)
    ratio = rng.choice(PW_SIZE_RATIOS, size=m)
    big_i = rng.random(m) < 0.5
    bi = np.where(big_i, ratio, 1.0)
    bj = np.where(big_i, 1.0, ratio)
    phi = rng.uniform(0.0, 2.0 * np.pi, m)
    rad = rng.uniform(0.5, 3.0, m)
    r = np.stack([rad * np.cos(phi), rad * np.sin(phi)], axis=1)
    return {"r": r, "ti": rng.uniform(0.0, 2.0 * np.pi, m), "tj": rng.uniform(0.0, 2.0 * np.pi, m),
            "ai": alpha * bi, "bi": bi, "aj": alpha * bj, "bj": bj, "alpha": alpha, "ratio": ratio}


def _shape_matrix(t, a, b, cos, sin):
    """A = (a/2)^2 u u^T + (b/2)^2 v v^T, u = (cos t, sin t), v = (-sin t, cos t)."""
    c, s = cos(t), sin(t)
    a2, b2 = a * a / 4, b * b / 4
    return (a2 * c * c + b2 * s * s, (a2 - b2) * c * s, a2 * s * s + b2 * c * c), (c, s), a2, b2


def reference_longdouble(pr, iters=72):
    """sigma, lambda and d sigma/d theta_i in numpy longdouble (80-bit on x86).

    F(l) = l (1-l) r^T M^-1 r, M = (1-l) A + l B is strictly concave; its
    maximizer is the root of F'(l) = (1-2l) r.w - l(1-l) w^T (B-A) w,
    w = M^-1 r, found by plain bisection on (0, 1) (F'(0) > 0 > F'(1)).
    Written from the matrix form, independent of the Fortran's N/D algebra.
    """
    L = np.longdouble
    rx, ry = pr["r"][:, 0].astype(L), pr["r"][:, 1].astype(L)
    (A11, A12, A22), (ci, si), ai2, bi2 = _shape_matrix(pr["ti"].astype(L), pr["ai"].astype(L),
                                                        pr["bi"].astype(L), np.cos, np.sin)
    (B11, B12, B22), _, _, _ = _shape_matrix(pr["tj"].astype(L), pr["aj"].astype(L),
                                             pr["bj"].astype(L), np.cos, np.sin)

    def w_of(lam):
        om = 1 - lam
        m11, m12, m22 = om * A11 + lam * B11, om * A12 + lam * B12, om * A22 + lam * B22
        det = m11 * m22 - m12 * m12
        return (m22 * rx - m12 * ry) / det, (m11 * ry - m12 * rx) / det

    lo = np.zeros(rx.shape, dtype=L)
    hi = np.ones(rx.shape, dtype=L)
    D11, D12, D22 = B11 - A11, B12 - A12, B22 - A22
    for _ in range(iters):
        mid = (lo + hi) / 2
        wx, wy = w_of(mid)
        fp = (1 - 2 * mid) * (rx * wx + ry * wy) - mid * (1 - mid) * (
            D11 * wx * wx + 2 * D12 * wx * wy + D22 * wy * wy)
        pos = fp > 0
        lo = np.where(pos, mid, lo)
        hi = np.where(pos, hi, mid)
    lam = (lo + hi) / 2
    wx, wy = w_of(lam)
    f = lam * (1 - lam) * (rx * wx + ry * wy)
    rr = np.sqrt(rx * rx + ry * ry)
    s = np.sqrt(f)
    sigma = rr / s
    # envelope theorem: dF/dti = -l (1-l)^2 w^T dA/dti w, dA/dt = (a2-b2)(u v^T + v u^T)
    wu = wx * ci + wy * si
    wv = -wx * si + wy * ci
    dfdti = -2 * lam * (1 - lam) ** 2 * (ai2 - bi2) * wu * wv
    dsdti = -rr / (2 * s ** 3) * dfdti
    return {"sigma": sigma, "lam": lam, "dsdti": dsdti}


def reference_mpmath(pr, idx, dps=40):
    """sigma and d sigma / d theta_i (by numerical differentiation) with mpmath."""
    import mpmath as mp
    mp.mp.dps = dps
    out_s, out_d = [], []

    def sigma_of(rx, ry, ti, ai, bi, tj, aj, bj):
        (A11, A12, A22), _, _, _ = _shape_matrix(ti, ai, bi, mp.cos, mp.sin)
        (B11, B12, B22), _, _, _ = _shape_matrix(tj, aj, bj, mp.cos, mp.sin)

        def w_of(lam):
            om = 1 - lam
            m11, m12, m22 = om * A11 + lam * B11, om * A12 + lam * B12, om * A22 + lam * B22
            det = m11 * m22 - m12 * m12
            return (m22 * rx - m12 * ry) / det, (m11 * ry - m12 * rx) / det

        def fp(lam):
            wx, wy = w_of(lam)
            return (1 - 2 * lam) * (rx * wx + ry * wy) - lam * (1 - lam) * (
                (B11 - A11) * wx * wx + 2 * (B12 - A12) * wx * wy + (B22 - A22) * wy * wy)

        lam = mp.findroot(fp, (mp.mpf(0), mp.mpf(1)), solver="anderson")
        wx, wy = w_of(lam)
        return mp.sqrt(rx * rx + ry * ry) / mp.sqrt(lam * (1 - lam) * (rx * wx + ry * wy))

    for k in idx:
        args = [mp.mpf(float(x)) for x in (pr["r"][k, 0], pr["r"][k, 1], pr["ti"][k], pr["ai"][k],
                                           pr["bi"][k], pr["tj"][k], pr["aj"][k], pr["bj"][k])]
        out_s.append(sigma_of(*args))
        out_d.append(mp.diff(lambda t: sigma_of(args[0], args[1], t, *args[3:]), args[2]))
    return out_s, out_d


def pw_raw(pr, tol, maxit=PW_MAXIT):
    """sigma, lam, iters, dsdr, dsdti, dsdtj from one raw facade call (status checked)."""
    *out, bad, info = _api.contact_distance(pr["rT"], pr["ti"], pr["tj"], pr["ai"], pr["bi"], pr["aj"],
                                            pr["bj"], float(tol), int(maxit))
    if info != 0:
        raise RuntimeError(f"contact_distance status {info} (pair {bad})")
    return out


def rel(x, ref):
    return np.abs(np.asarray(x, dtype=np.longdouble) - ref) / np.abs(ref)


def section_tolerance(cfg):
    rng = np.random.default_rng(cfg["seed"] + 12345)
    m = cfg["pw_pairs"]
    pr = random_pairs(m, rng)
    pr["rT"] = np.ascontiguousarray(pr["r"].T)
    tols = sorted(set(TOLS) | {DEFAULT_PW_TOL}, key=lambda t: -t if t > 0 else 1.0)

    t0 = time.perf_counter()
    ld = reference_longdouble(pr)
    t_ld = time.perf_counter() - t0
    check = {"longdouble_eps": float(np.finfo(np.longdouble).eps), "seconds_longdouble": t_ld}
    try:
        import mpmath  # noqa: F401
        idx = rng.choice(m, size=cfg["mp_pairs"], replace=False)
        ms, md = reference_mpmath(pr, idx)
        es = max(float(abs((mpmath.mpf(str(ld["sigma"][k])) - s) / s)) for k, s in zip(idx, ms))
        ed = max(float(abs((mpmath.mpf(str(ld["dsdti"][k])) - d) / d)) for k, d in zip(idx, md) if d != 0)
        check.update({"mp_pairs": int(len(idx)), "mp_dps": 40,
                      "max_rel_diff_sigma_longdouble_vs_mpmath": es,
                      "max_rel_diff_dsdti_longdouble_vs_mpmath_diff": ed})
        print(f"\n4. reference check: longdouble vs mpmath (dps 40, {len(idx)} pairs): "
              f"max rel diff sigma {es:.1e}, dsigma/dtheta_i {ed:.1e} (mpmath.diff)")
    except ImportError:
        print("\n4. mpmath not installed: longdouble reference not cross-checked")
    print(f"   longdouble bisection reference for {m} pairs took {t_ld:.2f} s")

    ref = pw_raw(pr, REF_TOL)
    s_ref, _, _, _, dti_ref, _ = ref
    # gradient errors only where d sigma / d theta_i is not ~0 (alignment, alpha ~ 1)
    gmask = np.abs(np.asarray(ld["dsdti"], dtype=float)) > 1e-6 * np.asarray(ld["sigma"], dtype=float)

    # N=480 ellipse packing for the energy timing at each tol
    pk = pyjam.random_packing("ellipse", 1.5, 480, PHI, cfg["seed"])
    q480 = np.ascontiguousarray(pk.coordinates())
    rl480 = np.ones(480)

    def model_at(tol):
        return pyjam.random_packing("ellipse", 1.5, 480, PHI, cfg["seed"], pw_tol=tol).model()

    e_ref, g_ref = model_at(REF_TOL).energy_gradient(q480, rl480)

    # timings, each kind interleaved over all tolerances
    cases_raw = {tol: (lambda tol=tol: pw_raw(pr, tol)) for tol in tols}

    def public(tol):
        return pyjam.contact_distance(pr["r"], pr["ti"], pr["tj"], pr["ai"], pr["bi"], pr["aj"], pr["bj"],
                                      tol=tol, maxit=PW_MAXIT)

    cases_pub = {tol: (lambda tol=tol: public(tol)) for tol in tols}
    cases_eg = {tol: Counted(model_at(tol), q480, rl480) for tol in tols}
    pkw = dict(target=cfg["pw_target"], samples=cfg["samples"])
    t_raw_all = bench_set(cases_raw, **pkw)
    t_pub_all = bench_set(cases_pub, **pkw)
    t_eg_all = bench_set(cases_eg, target=cfg["target"], samples=cfg["samples"], min_inner=cfg["min_inner"])

    rows, res = [], []
    for tol in tols:
        sig, lam, it, _, dti, _ = pw_raw(pr, tol)
        e_s = rel(sig, ld["sigma"])
        e_s15 = np.abs(sig - s_ref) / s_ref
        e_l = np.abs(np.asarray(lam, dtype=np.longdouble) - ld["lam"])
        e_g = rel(dti[gmask], ld["dsdti"][gmask])
        e_g15 = np.abs(dti[gmask] - dti_ref[gmask]) / np.abs(dti_ref[gmask])
        t_raw, t_pub = t_raw_all[tol], t_pub_all[tol]
        te = {**t_eg_all[tol], **cases_eg[tol].summary()}
        e, g = cases_eg[tol]()
        per_alpha = {}
        for al in PW_ALPHAS:
            k = pr["alpha"] == al
            kg = k[gmask]
            per_alpha[str(al)] = {"max_rel_err_sigma": float(e_s[k].max()),
                                  "median_rel_err_sigma": float(np.median(e_s[k])),
                                  "max_rel_err_dsdti": float(e_g[kg].max()) if kg.any() else None,
                                  "mean_iters": float(np.minimum(it[k], PW_MAXIT).mean())}
        rec = {"tol": tol, "is_default": tol == DEFAULT_PW_TOL,
               "mean_iters": float(np.minimum(it, PW_MAXIT).mean()), "max_iters": int(it.max()),
               "frac_not_converged": float(np.mean(it > PW_MAXIT)),
               "frac_iters_gt_10": float(np.mean(it > 10)),
               "n_not_converged": int(np.sum(it > PW_MAXIT)),
               "sigma_rel_err_vs_longdouble": {"max": float(e_s.max()), "median": float(np.median(e_s))},
               "sigma_rel_err_vs_tol1e-15": {"max": float(e_s15.max()), "median": float(np.median(e_s15))},
               "lambda_abs_err_vs_longdouble": {"max": float(e_l.max()), "median": float(np.median(e_l))},
               "dsdti_rel_err_vs_longdouble": {"max": float(e_g.max()), "median": float(np.median(e_g))},
               "dsdti_rel_err_vs_tol1e-15": {"max": float(e_g15.max()), "median": float(np.median(e_g15))},
               "ns_per_pair_raw": t_raw["median"] / m * 1e9, "ns_per_pair_raw_min": t_raw["min"] / m * 1e9,
               "ns_per_pair_public": t_pub["median"] / m * 1e9,
               "energy_gradient_n480_ellipse_us": te["median"] * 1e6,
               "energy_gradient_n480_ellipse_us_min": te["min"] * 1e6,
               "energy_gradient_newton_per_solve": te["newton_per_solve"],
               "energy_gradient_failed_solves": te["failed_solves"],
               "energy_rel_diff_vs_tol1e-15": abs(e - e_ref) / abs(e_ref),
               "grad_max_abs_diff_vs_tol1e-15_over_max_grad": float(np.abs(g - g_ref).max() / np.abs(g_ref).max()),
               "per_alpha": per_alpha}
        res.append(rec)
        rows.append([fmt_tol(tol) + (" *" if rec["is_default"] else ""), f"{rec['mean_iters']:.2f}",
                     rec["max_iters"], f"{rec['frac_iters_gt_10']:.3f}", rec["n_not_converged"],
                     fmt_err(e_s.max()), fmt_err(np.median(e_s)), fmt_err(e_s15.max()),
                     fmt_err(e_l.max()), fmt_err(e_g.max()), fmt_err(np.median(e_g)), fmt_err(e_g15.max()),
                     f"{rec['ns_per_pair_raw']:.0f}", f"{rec['ns_per_pair_public']:.0f}",
                     f"{rec['energy_gradient_n480_ellipse_us']:.1f}",
                     f"{te['newton_per_solve']:.2f}", f"{te['cpu_over_wall']:.2f}",
                     fmt_err(rec["energy_rel_diff_vs_tol1e-15"]),
                     fmt_err(rec["grad_max_abs_diff_vs_tol1e-15_over_max_grad"])])
    print(f"\n4. Perram-Wertheim Newton tolerance: {m} random pairs (alpha in {list(PW_ALPHAS)}, size "
          f"ratio in {list(PW_SIZE_RATIOS)}), maxit = {PW_MAXIT}; reference = longdouble bisection\n"
          f"   ('ld'), or tol = {REF_TOL:g} ('t15'); dsdti = d sigma / d theta_i over the "
          f"{int(gmask.sum())} pairs with |dsdti| > 1e-6 sigma;\n   E+G = energy_gradient of N=480 "
          f"ellipses alpha 1.5 at phi {PHI}, dE, dG = change of energy / gradient vs tol {REF_TOL:g};\n"
          f"   iters = mean Newton updates (max, fraction > 10, number not converged in maxit); "
          f"newt/solve = the same inside energy_gradient.")
    table(["tol", "iters", "max", "it>10", "#!conv", "sig max ld", "sig med ld", "sig max t15", "lam max ld",
           "dsdti max ld", "dsdti med ld", "dsdti max t15", "ns/pair", "ns/pair pub", "E+G us",
           "newt/solve", "cpu/wall", "dE", "dG"], rows)
    d = [r for r in res if r["is_default"]][0]
    print(f"   * = default DEFAULT_PW_TOL = {DEFAULT_PW_TOL:g}: sigma max rel err "
          f"{d['sigma_rel_err_vs_longdouble']['max']:.1e}, dsdti max rel err "
          f"{d['dsdti_rel_err_vs_longdouble']['max']:.1e}, {d['mean_iters']:.2f} Newton updates/pair, "
          f"{d['ns_per_pair_raw']:.0f} ns/pair")
    # monotonicity notes (errors should not increase as tol decreases, beyond rounding noise)
    notes = []
    for key in ("sigma_rel_err_vs_longdouble", "dsdti_rel_err_vs_longdouble"):
        for a, b in zip(res, res[1:]):
            if b[key]["max"] > 1.5 * a[key]["max"] and b[key]["max"] > 1e-15:
                notes.append(f"{key} max grows from {a[key]['max']:.1e} (tol {fmt_tol(a['tol'])}) to "
                             f"{b[key]['max']:.1e} (tol {fmt_tol(b['tol'])})")
    for n_ in notes:
        print("   non-monotone: " + n_)
    return {"n_pairs": m, "maxit": PW_MAXIT, "ref_tol": REF_TOL, "alphas": list(PW_ALPHAS),
            "size_ratios": list(PW_SIZE_RATIOS), "grad_mask_pairs": int(gmask.sum()),
            "reference_check": check, "rows": res, "non_monotone": notes}


def plot_tolerance(pw, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = pw["rows"]
    floor = 1e-20
    x_tol = [r["tol"] if r["tol"] > 0 else 1e-16 for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    series = [("sigma_rel_err_vs_longdouble", "sigma", "C0"), ("dsdti_rel_err_vs_longdouble", "dsigma/dtheta_i", "C1")]
    for key, lab, col in series:
        mx = [max(r[key]["max"], floor) for r in rows]
        md = [max(r[key]["median"], floor) for r in rows]
        ax1.loglog(x_tol, mx, "o-", color=col, label=f"{lab}: max")
        ax1.loglog(x_tol, md, "s--", color=col, label=f"{lab}: median", alpha=0.7)
        t = [r["ns_per_pair_raw"] for r in rows]
        ax2.semilogy(t, mx, "o-", color=col, label=f"{lab}: max")
        ax2.semilogy(t, md, "s--", color=col, label=f"{lab}: median", alpha=0.7)
    for k, (r, xt) in enumerate(zip(rows, x_tol)):
        y = max(r["dsdti_rel_err_vs_longdouble"]["max"], floor)
        ax2.annotate(fmt_tol(r["tol"]), (r["ns_per_pair_raw"], y), textcoords="offset points",
                     xytext=(3, 6 if k % 2 else -12), fontsize=8)
        if r["is_default"]:
            for ax, xx in ((ax1, xt), (ax2, r["ns_per_pair_raw"])):
                ax.axvline(xx, color="grey", ls=":", lw=1)
    ax1.loglog(x_tol, x_tol, color="grey", lw=0.8, label="tol")
    ax1.invert_xaxis()
    ax1.set_xlabel("Newton tol (|delta lambda|; 0 plotted at 1e-16)")
    ax1.set_ylabel("relative error vs longdouble reference")
    ax1.set_title("Perram-Wertheim error vs tol (dotted: default)")
    ax2.set_xlabel("contact_distance time per pair (ns, raw f2py, median)")
    ax2.set_ylabel("relative error vs longdouble reference")
    ax2.set_title(f"error vs time, {pw['n_pairs']} random pairs")
    for ax in (ax1, ax2):
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fast smoke run (a few seconds)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the random packings and pairs")
    ap.add_argument("--samples", type=int, default=None, help="timing samples per measurement")
    ap.add_argument("--out", type=Path, default=None, help="JSON output path")
    ap.add_argument("--no-plot", action="store_true", help="skip the PNG")
    ap.add_argument("--replot", action="store_true",
                    help="only redraw the PNG from an existing JSON (--out, or the default path)")
    args = ap.parse_args(argv)

    if args.quick:
        cfg = dict(ns=[120, 480, 1920], samples=3, target=0.01, min_inner=1, relax_steps=30,
                   pw_pairs=5000, pw_target=0.005, mp_pairs=3)
    else:
        cfg = dict(ns=[120, 480, 1920, 7680], samples=11, target=0.15, min_inner=20, relax_steps=300,
                   pw_pairs=100_000, pw_target=0.05, mp_pairs=20)
    if args.samples:
        cfg["samples"] = args.samples
    cfg["seed"] = args.seed
    suffix = "_quick" if args.quick else ""
    out = args.out or RESULTS / f"core{suffix}.json"
    png = out.parent / f"pw_newton_tol{suffix}.png"
    if args.replot:
        plot_tolerance(json.loads(out.read_text())["pw_newton_tol"], png)
        print(f"wrote {png}")
        return 0

    env = environment(args)
    print(f"pyjam {env['pyjam_version']}  numpy {env['numpy_version']}  python {env['python']}")
    print(f"{env['cpu_model']} ({env['cpu_count']} cpus), {env['platform']}")
    print(f"load average {env['loadavg_start']}; {cfg['samples']} samples/measurement; "
          f"{'QUICK' if args.quick else 'full'} run")
    t_start = time.perf_counter()

    load = {}
    timings, scaling, checks = section_scaling(cfg)
    load["after_energy_gradient"] = list(os.getloadavg())
    overhead, packing = section_overhead(cfg)
    load["after_overheads"] = list(os.getloadavg())
    pw = section_tolerance(cfg)
    load["after_pw_newton_tol"] = list(os.getloadavg())

    print("\nTargets (random configurations at phi = 0.88; verdict on medians, [verdict on mins]):")
    for c in checks:
        print(f"  {verdict(c['pass'])}  {c['target']}: {c['value']:.2f}   "
              f"[min: {c['value_min']:.2f} {verdict(c['pass_min'])}]")
    if args.quick:
        print("  (quick run: N only up to 1920, few samples; not the reference numbers)")

    env["loadavg_sections"] = load
    env["wall_seconds"] = time.perf_counter() - t_start
    doc = {"environment": env, "parameters": {**cfg, "phi": PHI, "shapes": [list(s) for s in SHAPES],
                                              "tols": TOLS, "targets_us": {f"{k[0]}_{k[1]}": v for k, v in
                                                                           TARGET_US.items()},
                                              "target_linearity": TARGET_LINEAR},
           "energy_gradient": timings, "scaling": scaling,
           "targets": checks, "call_overhead": overhead, "packing_overhead": packing,
           "pw_newton_tol": pw}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1))
    print(f"\nwrote {out}")
    if not args.no_plot:
        plot_tolerance(pw, png)
        print(f"wrote {png}")
    print(f"total {env['wall_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
