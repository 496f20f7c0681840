"""Benchmarks of the jamming protocol: run time against N, error against run time, and a profile.

Run from the repository root with the installed (editable) package::

    python -P benchmarks/bench_jam.py --quick     # ~5 minutes on 2 cores
    python -P benchmarks/bench_jam.py             # default ("full"), ~25 minutes on 2 cores
    python -P benchmarks/bench_jam.py --big       # also N = 1920 in part (a) (long)
    python -P benchmarks/bench_jam.py --parts a,c --workers 2

Readable tables go to stdout; everything is saved in ``benchmarks/results/``:
``jam.json`` (every run and every aggregate), ``jam.md`` (the tables),
``jam_error_vs_time.png`` and ``jam_profile.txt`` (with ``--quick`` the names
carry a ``_quick`` suffix, like ``bench_core.py``'s ``core_quick.json``).
Runs are spread over ``--workers`` processes (default 2); every timing is
measured inside its worker (wall clock, ``time.perf_counter``, and the
worker's CPU time, ``time.process_time``, which is less sensitive to other
load on the machine; the load average at start and end is recorded).

What is measured
----------------
(a) Time to jam against N in {24, 48, 120, 240, 480} (+1920 with ``--big``)
    for disks (vtol = 1e-12 and 1e-16), dimers and ellipses (alpha = 1.5,
    vtol = 1e-12), default protocol options: median over 5 seeds (quick: 3
    seeds, N <= 240) of wall time, CPU time, energy evaluations and protocol
    steps. PASS/MISS against the targets (N = 480: disks <= 3 s at 1e-12 and
    <= 5 s at 1e-16, dimers <= 10 s, ellipses <= 40 s; median wall time) and
    our evaluation count for one N = 480 disk packing at 1e-16 next to the
    250,000-450,000 force evaluations of established codes.
(b) Error of phi_J against wall time for each minimizer (fire, cg, lbfgs) and
    each protocol knob: vtol (1e-10 ... 1e-16), ftol_factor (1e-2 ... 1e-5),
    the first increment dphi (1e-2, 1e-3, 1e-4), early_exit and accelerate,
    one knob at a time from the default (pyjam.JamOptions() with
    vtol = 1e-12, marked in the table). Systems: quick mode disks at N = 120
    (ellipses are too slow for a 5-minute budget, mostly because of CG);
    default mode ellipses alpha = 1.5 at N = 120 and disks at N = 120 and
    480 (ellipses at N = 480 are too slow for every knob and minimizer).
    Errors are measured two ways:

    * per packing, against the onset of the SAME basin, refined from the
      returned packing: ``jam(shape, alpha, n, seed, vtol=1e-16,
      packing=returned, phi0=phi_J - 1e-4, dphi=1e-5, method="fire")``
      (default ftol_factor, i.e. ftol = 1e-12 plus the protocol's
      verification at 1e-14). The returned packing is rescaled to 1e-4 below
      its phi_J, where all contacts open (with early exit nothing moves),
      then compressed in steps of 1e-5 and bisected down to the band
      V/N in [1e-16, 2e-16]. The refined state itself sits above the
      zero-pressure onset by ~sqrt(V/N) ~ 1e-8, so the onset is taken as
      the extrapolation of sqrt(V/N) linearly to zero through the refined
      state and a second state 1e-7 above it (minimized from it with FIRE,
      ftol = 1e-12; fallback: the refinement's two jammed states closest to
      the band), which gives the primary error
      column, and the plot); the error against the refined state itself is
      also tabulated (it is ~0 by construction for vtol = 1e-16 runs), and
      the refinement's own offset is reported (``ref_offset``).
    * for the mean over seeds (systematic bias), against the tightest
      tolerance that converges, vtol = 1e-16 with the default ftol_factor
      (marked [REF]), as the mean over seeds of the paired difference
      phi_J(setting, seed) - phi_J(REF, seed) with its standard error.
      (vtol = 1e-16 with ftol_factor = 1e-5 means ftol = 1e-13 and a
      verification minimization at the protocol's floor; before pyjam commit
      7ac514c that floor was 1e-15, which FIRE does not reach, and every such
      run failed. It is run, for disks only, as the extra setting
      "vtol=1e-16 + ftol_factor=1e-05".) Different settings take
      different paths from the same initial state and end in different
      packings, so this is dominated by sample-to-sample scatter unless the
      bias is larger than std(phi_J) / sqrt(seeds).

    Runs that do not converge (``jam_result.converged = False``) or raise are
    counted as failures (failure rate in the table) and left out of the error
    statistics; their time is kept in the time statistics.
(c) A cProfile of one N = 480 disk jam at vtol = 1e-16 (top 15 functions by
    cumulative time, ``jam_profile.txt``) and where the evaluations go by
    protocol phase: the fraction of energy evaluations (and of minimizer
    wall time) spent at phi < phi_J - 0.01 and within 0.01 of phi_J, from
    ``jam_result.history``; the same split is tabulated for every part (a) run.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import platform
import pstats
import subprocess
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")

# -- what is run -------------------------------------------------------------
SHAPES_A = [("disk", 1.0, 1e-12), ("disk", 1.0, 1e-16), ("dimer", 1.5, 1e-12), ("ellipse", 1.5, 1e-12)]
TARGETS = {("disk", 1e-12): 3.0, ("disk", 1e-16): 5.0, ("dimer", 1e-12): 10.0, ("ellipse", 1e-12): 40.0}
TARGET_N = 480
ESTABLISHED_EVALS = (250_000, 450_000)

KNOBS = {
    "method": ["fire", "cg", "lbfgs"],
    "vtol": [1e-10, 1e-12, 1e-14, 1e-16],
    "ftol_factor": [1e-2, 1e-3, 1e-4, 1e-5],
    "dphi": [1e-2, 1e-3, 1e-4],
    "early_exit": [True, False],
    "accelerate": [True, False],
}
TIGHTEST = {"vtol": 1e-16}
# extra settings beyond one-knob-at-a-time, run only for the listed shapes (cheap there)
EXTRA = [({"vtol": 1e-16, "ftol_factor": 1e-5}, ("disk",))]
REFINE = {"vtol": 1e-16, "below": 1e-4, "dphi": 1e-5, "method": "fire"}
EXTRAP_DPHI, EXTRAP_FTOL = 1e-7, 1e-12     # second state for the V -> 0 extrapolation of the refined onset
NEAR = 0.01                                # "within 0.01 of phi_J" for the phase split

MODES = {
    "quick": {"a_n": [24, 48, 120, 240], "a_seeds": 3, "b_systems": "disk:1:120:4"},
    "full": {"a_n": [24, 48, 120, 240, 480], "a_seeds": 5,
             "b_systems": "ellipse:1.5:120:6,disk:1:120:6,disk:1:480:3"},
}
# rough relative costs for scheduling the longest runs first
_COST = {"disk": 1.0, "dimer": 2.0, "ellipse": 8.0}
_COST_KW = {"cg": 12.0, "lbfgs": 4.0}




# -- helpers that run in the workers -------------------------------------------
def phase_split(info, near=NEAR):
    """Fractions of evaluations / minimizer time / steps at phi < phi_J - near and within near of phi_J."""
    hist = info.get("history") or []
    phij = info["phi_J"]
    ev_far = ev_near = 0
    t_far = t_near = 0.0
    s_far = s_near = 0
    for r in hist:
        ev = int(r.get("evaluations", 0))
        wt = float(r.get("wall_time", 0.0))
        if r["phi"] < phij - near:
            ev_far, t_far, s_far = ev_far + ev, t_far + wt, s_far + 1
        else:
            ev_near, t_near, s_near = ev_near + ev, t_near + wt, s_near + 1
    ev_tot = max(ev_far + ev_near, 1)
    ev_verify = sum(int((r.get("verify") or {}).get("evaluations", 0)) for r in hist)
    t_tot = t_far + t_near
    return {"evals_far": ev_far, "evals_near": ev_near, "frac_evals_near": ev_near / ev_tot,
            "time_far": t_far, "time_near": t_near, "frac_time_near": (t_near / t_tot) if t_tot > 0 else math.nan,
            "steps_far": s_far, "steps_near": s_near, "minimizer_time": t_tot, "verify_evals": ev_verify}


def extrapolated_onset(info):
    """phi where sqrt(V/N) -> 0, through the two jammed states closest to the band (None if ill-posed)."""
    vtol = info["options"]["vtol"]
    pts = [(r["phi"], r["v_per_n"]) for r in info.get("history", []) if r.get("converged") and r["v_per_n"] >= vtol]
    if len(pts) < 2:
        return None
    (p1, v1), (p2, v2) = sorted(pts, key=lambda t: t[1])[:2]
    s1, s2 = math.sqrt(v1), math.sqrt(v2)
    if p1 == p2 or s1 == s2 or (s2 - s1) / (p2 - p1) <= 0:
        return None
    return p1 - s1 * (p2 - p1) / (s2 - s1)


def _jam_kwargs(kw):
    out = {k: kw[k] for k in ("method", "ftol_factor", "dphi", "early_exit", "accelerate") if k in kw}
    return kw["vtol"], out


def _run_jam(pyjam, shape, alpha, n, seed, vtol, **kw):
    t0, c0 = time.perf_counter(), time.process_time()
    err = None
    p = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # recorded via jam_result.converged
        try:
            p = pyjam.jam(shape, alpha, n, seed, vtol, **kw)
        except Exception as exc:  # noqa: BLE001 - a crash is a recorded failure
            err = f"{type(exc).__name__}: {exc}"
    return p, err, time.perf_counter() - t0, time.process_time() - c0


def task_time(spec):
    """Part (a): one jam with default options."""
    shape, alpha, n, seed, vtol = spec["shape"], spec["alpha"], spec["n"], spec["seed"], spec["vtol"]
    import pyjam
    p, err, wall, cpu = _run_jam(pyjam, shape, alpha, n, seed, vtol)
    out = dict(spec, wall=wall, cpu=cpu, error=err, converged=False)
    if p is not None:
        i = p.jam_result.to_dict()
        out.update(converged=bool(i["converged"]), phi_J=i["phi_J"], z_J=i["z_J"], evaluations=int(i["evaluations"]),
                   steps=int(i["steps"]), protocol_time=i["wall_time"], message=i["message"], **phase_split(i))
    return out


def task_error(spec):
    """Part (b): one jam with one setting, then the same-basin refinement."""
    import pyjam
    vtol, kw = _jam_kwargs(spec["kwargs"])
    p, err, wall, cpu = _run_jam(pyjam, spec["shape"], spec["alpha"], spec["n"], spec["seed"], vtol, **kw)
    out = dict(spec, wall=wall, cpu=cpu, error=err, converged=False)
    if p is None:
        return out
    i = p.jam_result.to_dict()
    out.update(converged=bool(i["converged"]), phi_J=i["phi_J"], z_J=i["z_J"], evaluations=int(i["evaluations"]),
               steps=int(i["steps"]), message=i["message"], n_contacts=i["n_contacts"],
               n_contacts_iso=i["n_contacts_iso"])
    if not i["converged"]:
        return out
    q, rerr, rwall, _ = _run_jam(pyjam, spec["shape"], spec["alpha"], spec["n"], spec["seed"], REFINE["vtol"],
                                 packing=p, phi0=i["phi_J"] - REFINE["below"], dphi=REFINE["dphi"],
                                 method=REFINE["method"])
    out.update(ref_wall=rwall, ref_error=rerr)
    if q is not None:
        ri = q.jam_result.to_dict()
        ext = None
        if ri["converged"]:
            # one more jammed state, EXTRAP_DPHI above the refined one, minimized from it; sqrt(V/N) is linear
            # in phi just above onset, so the line through the two states gives the V -> 0 onset
            q2 = q.copy()
            pyjam.rescale_to(q2, ri["phi_J"] + EXTRAP_DPHI)
            q2, m2 = pyjam.minimize(q2, "fire", ftol=EXTRAP_FTOL)
            v1, v2 = ri["v_per_n"], m2.energy_per_particle
            if m2.converged and v2 > v1 > 0:
                s1, s2 = math.sqrt(v1), math.sqrt(v2)
                ext = ri["phi_J"] - s1 * EXTRAP_DPHI / (s2 - s1)
            else:
                ext = extrapolated_onset(ri)
        out.update(ref_converged=bool(ri["converged"]), ref_phi=ri["phi_J"], ref_steps=int(ri["steps"]),
                   ref_message=ri["message"], ref_extrap=ext,
                   ref_offset=(ri["phi_J"] - ext) if ext is not None else None,
                   err=(i["phi_J"] - ri["phi_J"]) if ri["converged"] else None,
                   err_x=(i["phi_J"] - ext) if (ri["converged"] and ext is not None) else None)
    return out


def task_profile(spec):
    """Part (c): cProfile of one jam."""
    import pyjam
    pr = cProfile.Profile()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        t0 = time.perf_counter()
        pr.enable()
        p = pyjam.jam(spec["shape"], spec["alpha"], spec["n"], spec["seed"], spec["vtol"])
        pr.disable()
        wall = time.perf_counter() - t0
    s = io.StringIO()
    st = pstats.Stats(pr, stream=s)
    st.sort_stats("cumulative").print_stats(15)
    i = p.jam_result.to_dict()
    return dict(spec, wall=wall, profile=s.getvalue(), converged=bool(i["converged"]), phi_J=i["phi_J"],
                evaluations=int(i["evaluations"]), steps=int(i["steps"]), message=i["message"], **phase_split(i))


def _dispatch(item):
    kind, spec = item
    fn = {"time": task_time, "error": task_error, "profile": task_profile}[kind]
    return kind, fn(spec)


# -- building the task lists ----------------------------------------------------
def parse_systems(text):
    out = []
    for part in text.split(","):
        if not part.strip():
            continue
        shape, alpha, n, seeds = part.split(":")
        out.append({"shape": shape, "alpha": float(alpha), "n": int(n), "seeds": int(seeds)})
    return out


def build_settings(defaults):
    """[(label, kwargs, groups, is_default)] one knob at a time from the defaults, plus the tightest."""
    base = {"vtol": 1e-12, "method": defaults["method"], "ftol_factor": defaults["ftol_factor"],
            "dphi": defaults["dphi"], "early_exit": bool(defaults["early_exit"]),
            "accelerate": bool(defaults["accelerate"])}
    settings = {}

    def key(kw):
        return tuple(sorted(kw.items()))

    settings[key(base)] = {"label": "default", "kwargs": dict(base), "groups": [], "default": True}
    for knob, values in KNOBS.items():
        for v in values:
            kw = dict(base, **{knob: v})
            k = key(kw)
            if k not in settings:
                settings[k] = {"label": f"{knob}={v:g}" if isinstance(v, float) else f"{knob}={v}",
                               "kwargs": kw, "groups": [], "default": False}
            settings[k]["groups"].append(knob)
    for kw_extra, shapes in EXTRA:
        kw = dict(base, **kw_extra)
        k = key(kw)
        if k not in settings:
            settings[k] = {"label": " + ".join(f"{a}={b:g}" for a, b in kw_extra.items()), "kwargs": kw,
                           "groups": ["combination"], "default": False, "shapes": list(shapes)}
    tight = dict(base, **TIGHTEST)
    k = key(tight)
    if k not in settings:
        settings[k] = {"label": "tightest", "kwargs": tight, "groups": [], "default": False}
    settings[k]["tightest"] = True
    settings[k]["label"] = ", ".join(f"{a}={b:g}" for a, b in TIGHTEST.items())
    return list(settings.values()), base


def _cost(kind, spec):
    if kind == "profile":
        return 1e9
    c = _COST.get(spec["shape"], 1.0) * spec["n"] ** 1.3
    if kind == "error":
        c *= _COST_KW.get(spec["kwargs"]["method"], 1.0) * (6.0 if spec["kwargs"]["dphi"] < 1e-3 else 1.0)
    return c


# -- aggregation ----------------------------------------------------------------
def _median(xs):
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.median(xs)) if xs else math.nan


def _mean_sem(xs):
    xs = np.asarray([x for x in xs if x is not None], dtype=float)
    if xs.size == 0:
        return math.nan, math.nan
    return float(xs.mean()), (float(xs.std(ddof=1) / math.sqrt(xs.size)) if xs.size > 1 else math.nan)


def aggregate_time(runs):
    rows = []
    for shape, alpha, vtol in SHAPES_A:
        for n in sorted({r["n"] for r in runs}):
            rs = [r for r in runs if r["shape"] == shape and r["vtol"] == vtol and r["n"] == n]
            if not rs:
                continue
            rows.append({"shape": shape, "alpha": alpha, "vtol": vtol, "n": n, "runs": len(rs),
                         "converged": sum(r["converged"] for r in rs),
                         "errors": [r["error"] for r in rs if r["error"]],
                         "wall_median": _median([r["wall"] for r in rs]),
                         "wall_min": float(min(r["wall"] for r in rs)),
                         "cpu_median": _median([r["cpu"] for r in rs]),
                         "evals_median": _median([r.get("evaluations") for r in rs]),
                         "steps_median": _median([r.get("steps") for r in rs]),
                         "frac_evals_near_median": _median([r.get("frac_evals_near") for r in rs]),
                         "frac_time_near_median": _median([r.get("frac_time_near") for r in rs]),
                         "frac_verify_median": _median([r["verify_evals"] / r["evaluations"] for r in rs
                                                        if r.get("evaluations")]),
                         "us_per_eval_median": _median([1e6 * r["cpu"] / r["evaluations"] for r in rs
                                                        if r.get("evaluations")]),
                         "phi_J_median": _median([r.get("phi_J") for r in rs if r["converged"]])})
    return rows


def scaling_exponents(rows):
    out = {}
    for shape, _alpha, vtol in SHAPES_A:
        rs = [r for r in rows if r["shape"] == shape and r["vtol"] == vtol and r["n"] >= 120
              and r["cpu_median"] > 0]
        if len(rs) >= 2:
            x = np.log([r["n"] for r in rs])
            out[f"{shape} vtol={vtol:g}"] = {
                "cpu": float(np.polyfit(x, np.log([r["cpu_median"] for r in rs]), 1)[0]),
                "evals": float(np.polyfit(x, np.log([r["evals_median"] for r in rs]), 1)[0]),
                "n_range": [int(min(r["n"] for r in rs)), int(max(r["n"] for r in rs))]}
    return out


def aggregate_error(runs, settings):
    rows = []
    systems = sorted({(r["shape"], r["alpha"], r["n"]) for r in runs}, key=lambda t: (t[2], t[0]))
    for shape, alpha, n in systems:
        sys_runs = [r for r in runs if (r["shape"], r["alpha"], r["n"]) == (shape, alpha, n)]
        tight = next(s for s in settings if s.get("tightest"))
        tight_phi = {r["seed"]: r["phi_J"] for r in sys_runs if r["label"] == tight["label"] and r["converged"]}
        for s in settings:
            rs = [r for r in sys_runs if r["label"] == s["label"]]
            if not rs:
                continue
            ok = [r for r in rs if r["converged"]]
            errs = [r["err"] for r in ok if r.get("err") is not None]
            errs_x = [r["err_x"] for r in ok if r.get("err_x") is not None]
            ref_fail = sum(1 for r in ok if r.get("err") is None)
            paired = [r["phi_J"] - tight_phi[r["seed"]] for r in ok if r["seed"] in tight_phi]
            bias, bias_sem = _mean_sem(paired)
            phim, phis = _mean_sem([r["phi_J"] for r in ok])
            rows.append({
                "shape": shape, "alpha": alpha, "n": n, "label": s["label"], "groups": s["groups"],
                "default": s["default"], "tightest": bool(s.get("tightest")), "kwargs": s["kwargs"],
                "runs": len(rs), "failed": len(rs) - len(ok), "failure_rate": (len(rs) - len(ok)) / len(rs),
                "failures": [(r["seed"], r.get("error") or r.get("message", "")) for r in rs if not r["converged"]],
                "wall_median": _median([r["wall"] for r in rs]), "cpu_median": _median([r["cpu"] for r in rs]),
                "evals_median": _median([r.get("evaluations") for r in rs]),
                "err_abs_median": _median([abs(e) for e in errs]), "err_abs_max": max((abs(e) for e in errs),
                                                                                      default=math.nan),
                "err_mean": _mean_sem(errs)[0], "n_err": len(errs), "ref_failed": ref_fail,
                "errx_abs_median": _median([abs(e) for e in errs_x]),
                "errx_abs_max": max((abs(e) for e in errs_x), default=math.nan),
                "errx_mean": _mean_sem(errs_x)[0],
                "ref_offset_median": _median([r.get("ref_offset") for r in ok]),
                "ref_wall_median": _median([r.get("ref_wall") for r in ok]),
                "phi_J_mean": phim, "phi_J_sem": phis,
                "bias": bias, "bias_sem": bias_sem, "n_paired": len(paired),
            })
    return rows


# -- printing / saving -------------------------------------------------------------
def fmt(x, spec):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, spec)


def table_time(rows):
    lines = ["| shape | alpha | vtol | N | ok/runs | median wall (s) | median CPU (s) | median evals | "
             "median steps | us/eval | evals within 0.01 of phi_J | evals in verification | median phi_J |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['shape']} | {r['alpha']:g} | {r['vtol']:.0e} | {r['n']} | {r['converged']}/{r['runs']} | "
                     f"{fmt(r['wall_median'], '.3f')} | {fmt(r['cpu_median'], '.3f')} | "
                     f"{fmt(r['evals_median'], '.0f')} | {fmt(r['steps_median'], '.0f')} | "
                     f"{fmt(r['us_per_eval_median'], '.1f')} | {fmt(r['frac_evals_near_median'], '.1%')} | "
                     f"{fmt(r['frac_verify_median'], '.1%')} | "
                     f"{fmt(r['phi_J_median'], '.5f')} |")
    return lines


def target_lines(rows, mode):
    out = []
    for (shape, vtol), limit in TARGETS.items():
        r = next((r for r in rows if r["shape"] == shape and r["vtol"] == vtol and r["n"] == TARGET_N), None)
        if r is None:
            out.append(f"N={TARGET_N} {shape:7s} vtol={vtol:.0e}: target <= {limit:g} s: NOT MEASURED "
                       f"({mode} mode stops at N = {max(x['n'] for x in rows)})")
            continue
        allok = r["converged"] == r["runs"]
        v_wall = "PASS" if (r["wall_median"] <= limit and allok) else "MISS"
        v_cpu = "PASS" if (r["cpu_median"] <= limit and allok) else "MISS"
        out.append(f"N={TARGET_N} {shape:7s} vtol={vtol:.0e}: median wall {r['wall_median']:.2f} s, CPU "
                   f"{r['cpu_median']:.2f} s ({r['converged']}/{r['runs']} converged), target <= {limit:g} s: "
                   f"{v_wall} (wall) / {v_cpu} (CPU)")
    return out


def table_error(rows):
    lines = ["| system | setting | failed | median wall (s) | median CPU (s) | median evals | "
             "median abs err vs onset (V->0) | max abs err | mean err | "
             "median abs err vs refined (1e-16) | mean phi_J +- sem | bias vs REF +- sem (paired) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        name = r["label"] + (" **[DEFAULT]**" if r["default"] else "") + (" [REF]" if r["tightest"] else "")
        lines.append(
            f"| {r['shape']} {r['alpha']:g} N={r['n']} | {name} | {r['failed']}/{r['runs']} | "
            f"{fmt(r['wall_median'], '.2f')} | {fmt(r['cpu_median'], '.2f')} | {fmt(r['evals_median'], '.0f')} | "
            f"{fmt(r['errx_abs_median'], '.2e')} | {fmt(r['errx_abs_max'], '.2e')} | {fmt(r['errx_mean'], '+.2e')} | "
            f"{fmt(r['err_abs_median'], '.2e')} | "
            f"{fmt(r['phi_J_mean'], '.5f')} +- {fmt(r['phi_J_sem'], '.5f')} | "
            f"{fmt(r['bias'], '+.2e')} +- {fmt(r['bias_sem'], '.1e')} (n={r['n_paired']}) |")
    return lines


def plot_error(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"method": "#d62728", "vtol": "#1f77b4", "ftol_factor": "#2ca02c", "dphi": "#9467bd",
              "early_exit": "#8c564b", "accelerate": "#e377c2", "combination": "#ff7f0e"}
    systems = sorted({(r["shape"], r["alpha"], r["n"]) for r in rows}, key=lambda t: (t[2], t[0]))
    markers = ["o", "s", "^", "D", "v"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    all_failed = []
    for si, sysk in enumerate(systems):
        m = markers[si % len(markers)]
        rs = [r for r in rows if (r["shape"], r["alpha"], r["n"]) == sysk]
        for r in rs:
            c = "k" if r["default"] else colors.get(r["groups"][0] if r["groups"] else "", "gray")
            x = r["wall_median"]
            for ax, y, ye in ((axes[0], r["errx_abs_median"], None),
                              (axes[1], abs(r["bias"]) if not math.isnan(r["bias"]) else math.nan, r["bias_sem"])):
                if math.isnan(y) or y <= 0:
                    if ax is axes[0] and r["failed"] == r["runs"]:
                        all_failed.append((x, c, r["label"]))
                    continue
                mk = "*" if r["default"] else m
                ax.errorbar([x], [y], yerr=None if ye is None or math.isnan(ye) else [[min(ye, 0.9 * y)], [ye]],
                            marker=mk, color=c, ms=11 if r["default"] else 7, mfc=c if r["default"] else "none",
                            capsize=2, ls="none")
                lab = r["label"] + (" [REF]" if r["tightest"] else "")
                if r["failed"]:
                    lab += f" ({r['failed']}/{r['runs']} failed)"
                ax.annotate(lab, (x, y), textcoords="offset points", xytext=(4, 3), fontsize=6, color=c)
        for ax in axes:
            ax.plot([], [], marker=m, color="gray", mfc="none", ls="none",
                    label=f"{sysk[0]} alpha={sysk[1]:g} N={sysk[2]}")
    for ax in axes:
        ax.set_xscale("log")
        if any(ln.get_ydata().size and np.nanmax(np.asarray(ln.get_ydata(), float)) > 0 for ln in ax.lines):
            ax.set_yscale("log")
        else:
            ax.text(0.5, 0.5, "no data (reference runs failed)", transform=ax.transAxes, ha="center")
        ax.set_xlabel("median wall time per packing (s)")
    for sysk in systems:      # noise floor of the bias: sem of phi_J over seeds (REF setting)
        ref = [r for r in rows if (r["shape"], r["alpha"], r["n"]) == sysk and r["tightest"]]
        if ref and not math.isnan(ref[0]["phi_J_sem"]):
            axes[1].axhline(ref[0]["phi_J_sem"], ls=":", lw=1, color="gray")
            axes[1].annotate(f"sem of phi_J, {sysk[0]} N={sysk[2]}", (1.0, ref[0]["phi_J_sem"]),
                             xycoords=("axes fraction", "data"), ha="right", va="bottom", fontsize=6,
                             color="gray")
    if all_failed:                          # every run of the setting failed: an x on the lower edge
        lo = axes[0].get_ylim()[0]
        for k, (x, c, lab) in enumerate(sorted(all_failed)):
            axes[0].plot([x], [lo], marker="x", color=c, ms=9, clip_on=False)
            axes[0].annotate(lab + " (all failed)", (x, lo), textcoords="offset points", xytext=(-20, 8 + 7 * k),
                             fontsize=6, color=c, arrowprops=dict(arrowstyle="-", color=c, lw=0.3))
    for g, c in colors.items():
        axes[0].plot([], [], color=c, lw=4, label=g)
    axes[0].plot([], [], marker="*", color="k", ms=11, ls="none", label="default (vtol=1e-12)")
    axes[0].set_ylabel("median |phi_J - onset of the same basin (refined, V->0)|")
    axes[1].set_ylabel("|mean over seeds of phi_J - phi_J(REF)|  (paired; bars: sem)")
    axes[0].set_title("per-packing error (x on the lower edge: every run failed)", fontsize=9)
    axes[1].set_title("systematic bias of the mean (noise floor ~ std(phi_J)/sqrt(seeds))", fontsize=9)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="upper center", ncol=6, bbox_to_anchor=(0.5, 0.0))
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def _git_commit():
    try:
        return subprocess.run(["git", "-C", HERE, "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke run, ~5 minutes on 2 cores")
    ap.add_argument("--big", action="store_true", help="also N = 1920 in part (a)")
    ap.add_argument("--parts", default="a,b,c", help="comma-separated subset of a,b,c")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=None, help="seeds for part (a)")
    ap.add_argument("--error-systems", default=None,
                    help="part (b) systems as shape:alpha:n:seeds,... (default depends on the mode)")
    ap.add_argument("--out", default=RESULTS)
    ap.add_argument("--replot", metavar="JSON", default=None,
                    help="only redraw the part (b) plot from a saved jam*.json (next to it)")
    args = ap.parse_args(argv)
    if args.replot:
        with open(args.replot) as f:
            saved = json.load(f)
        rows_b = [{k: (math.nan if v is None else v) for k, v in r.items()} for r in saved["error_table"]]
        png = os.path.join(os.path.dirname(os.path.abspath(args.replot)),
                           "jam_error_vs_time" + ("_quick" if saved["meta"]["mode"] == "quick" else "") + ".png")
        plot_error(rows_b, png)
        print(f"wrote {png}")
        return
    mode = "quick" if args.quick else "full"
    cfg = MODES[mode]
    parts = set(args.parts.split(","))
    suffix = "_quick" if args.quick else ""
    os.makedirs(args.out, exist_ok=True)
    import pyjam
    defaults = pyjam.JamOptions().to_dict()
    settings, base = build_settings(defaults)

    items = []
    a_n = list(cfg["a_n"]) + ([1920] if args.big else [])
    a_seeds = args.seeds or cfg["a_seeds"]
    if "a" in parts:
        for shape, alpha, vtol in SHAPES_A:
            for n in a_n:
                for seed in range(a_seeds):
                    items.append(("time", {"shape": shape, "alpha": alpha, "n": n, "seed": seed, "vtol": vtol}))
    systems = parse_systems(args.error_systems or cfg["b_systems"])
    if "b" in parts:
        for sy in systems:
            for s in settings:
                if "shapes" in s and sy["shape"] not in s["shapes"]:
                    continue
                for seed in range(sy["seeds"]):
                    items.append(("error", {"shape": sy["shape"], "alpha": sy["alpha"], "n": sy["n"], "seed": seed,
                                            "label": s["label"], "kwargs": s["kwargs"]}))
    if "c" in parts:
        items.append(("profile", {"shape": "disk", "alpha": 1.0, "n": 480, "seed": 0, "vtol": 1e-16}))
    items.sort(key=lambda it: -_cost(*it))

    meta = {"mode": mode, "parts": sorted(parts), "workers": args.workers, "cpu_count": os.cpu_count(),
            "loadavg_start": os.getloadavg(), "python": sys.version.split()[0], "platform": platform.platform(),
            "pyjam_version": pyjam.__version__, "git_commit": _git_commit(), "defaults": defaults,
            "default_setting": base, "tightest": TIGHTEST, "refine": REFINE, "near": NEAR,
            "command": " ".join(sys.argv), "started": time.strftime("%Y-%m-%d %H:%M:%S")}
    print(f"bench_jam ({mode}): {len(items)} runs on {args.workers} workers; load average "
          f"{meta['loadavg_start'][0]:.2f}; pyjam {pyjam.__version__} ({meta['git_commit'][:8]})", flush=True)
    t0 = time.perf_counter()
    res = {"time": [], "error": [], "profile": []}
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        futs = [ex.submit(_dispatch, it) for it in items]
        for k, f in enumerate(as_completed(futs)):
            kind, r = f.result()
            res[kind].append(r)
            tag = (f"{r['shape']} a={r['alpha']:g} N={r['n']} seed={r['seed']}"
                   + (f" vtol={r['vtol']:g}" if kind != "error" else f" [{r['label']}]"))
            status = "ok" if r.get("converged") else f"FAILED ({(r.get('error') or r.get('message', ''))[:90]})"
            extra = f" err={r['err']:+.2e}" if r.get("err") is not None else ""
            print(f"  [{k + 1:4d}/{len(items)} {time.perf_counter() - t0:6.0f}s] {kind:7s} {tag}: "
                  f"{r['wall']:.2f}s {status}{extra}", flush=True)
    elapsed = time.perf_counter() - t0
    meta["elapsed"] = elapsed
    meta["loadavg_end"] = os.getloadavg()

    md = [f"# bench_jam ({mode} mode)", "",
          f"pyjam {pyjam.__version__}, commit {meta['git_commit'][:10]}, {meta['started']}, {args.workers} workers "
          f"on {os.cpu_count()} CPUs, load average {meta['loadavg_start'][0]:.2f} at start / "
          f"{meta['loadavg_end'][0]:.2f} at end (other jobs on the machine inflate wall times), total "
          f"{elapsed:.0f} s. Generated by `{meta['command']}`.", ""]
    out = {"meta": meta, "settings": settings}

    if res["time"]:
        rows = aggregate_time(res["time"])
        scal = scaling_exponents(rows)
        tl = target_lines(rows, mode)
        out.update(time_runs=res["time"], time_table=rows, scaling=scal, targets=tl)
        tab = table_time(rows)
        print("\n(a) Time to jam against N (default options; median over seeds)")
        print("\n".join(tab))
        print("\nScaling (fit over N >= 120): " + "; ".join(
            f"{k}: CPU ~ N^{v['cpu']:.2f}, evals ~ N^{v['evals']:.2f}" for k, v in scal.items()))
        print("\nTargets:")
        print("\n".join(tl))
        md += ["## (a) Time to jam against N", "",
               f"Default protocol options, median over {a_seeds} seeds. 'evals within 0.01 of phi_J': fraction "
               "of energy evaluations spent at phi >= phi_J - 0.01.", ""] + tab + [""]
        md += ["Scaling (log-log fit over N >= 120): " + "; ".join(
            f"{k}: CPU ~ N^{v['cpu']:.2f}, evaluations ~ N^{v['evals']:.2f}" for k, v in scal.items()), ""]
        md += ["Targets (median wall time):", ""] + [f"- {x}" for x in tl] + [""]
        errs = [r for r in res["time"] if r["error"] or not r["converged"]]
        if errs:
            md += ["Failed runs:", ""] + [f"- {r['shape']} N={r['n']} seed={r['seed']} vtol={r['vtol']:g}: "
                                          f"{r['error'] or r.get('message')}" for r in errs] + [""]

    prof = res["profile"][0] if res["profile"] else None
    ev_lines = []
    r480 = [r for r in res["time"] if r["shape"] == "disk" and r["vtol"] == 1e-16 and r["n"] == 480
            and r.get("evaluations")]
    if r480:
        ev_lines.append(f"N=480 disks, vtol=1e-16: median {np.median([r['evaluations'] for r in r480]):,.0f} "
                        f"energy+force evaluations over {len(r480)} seeds (range "
                        f"{min(r['evaluations'] for r in r480):,}-{max(r['evaluations'] for r in r480):,})")
    if prof:
        ev_lines.append(f"N=480 disks, vtol=1e-16, seed 0 (profiled run): {prof['evaluations']:,} evaluations, "
                        f"{prof['steps']} protocol steps")
    if ev_lines:
        ev_lines.append(f"established codes: {ESTABLISHED_EVALS[0]:,}-{ESTABLISHED_EVALS[1]:,} force evaluations "
                        "for one such packing")
        print("\nEvaluation count against established codes:")
        print("\n".join(ev_lines))
        md += ["## Evaluations for one N = 480 disk packing at vtol = 1e-16", ""] + [f"- {x}" for x in ev_lines] + [""]
        out["evaluation_comparison"] = ev_lines

    if res["error"]:
        rows_b = aggregate_error(res["error"], settings)
        out.update(error_runs=res["error"], error_table=rows_b)
        tab = table_error(rows_b)
        print("\n(b) Error of phi_J against run time (one knob at a time from the default)")
        print("\n".join(tab))
        offs = [r.get("ref_offset") for r in res["error"] if r.get("ref_offset") is not None]
        rwall = [r.get("ref_wall") for r in res["error"] if r.get("ref_wall") is not None]
        rfail = [r for r in res["error"] if r["converged"] and r.get("err") is None]
        note = (f"Refinement (per-packing reference): vtol={REFINE['vtol']:g}, start at phi_J - {REFINE['below']:g}, "
                f"first dphi={REFINE['dphi']:g}, {REFINE['method']}, default ftol_factor; median cost "
                f"{_median(rwall):.2f} s; its own offset above the sqrt(V)->0 extrapolated onset: median "
                f"{_median(offs):.2e} (max {max(offs, default=math.nan):.2e}); refinements that failed: "
                f"{len(rfail)}")
        print(note)
        md += ["## (b) Error of phi_J against run time", "",
               "One knob at a time from the default (pyjam.JamOptions() with vtol = 1e-12, marked "
               "**[DEFAULT]**). Per-packing error: phi_J minus the onset of the same basin refined from the "
               "returned packing. Bias: mean over seeds of the paired difference to the tightest setting "
               f"({TIGHTEST}, marked [REF]). 'failed': runs with converged=False or an exception "
               "(excluded from the error columns, included in the time columns).", "", note, ""] + tab + [""]
        fails = [(r["shape"], r["n"], r["label"], f) for r in rows_b for f in r["failures"]]
        if fails:
            md += ["Failures:", ""] + [f"- {s} N={n} [{lab}] seed {f[0]}: {f[1]}" for s, n, lab, f in fails] + [""]
        png = os.path.join(args.out, f"jam_error_vs_time{suffix}.png")
        md += [f"Plot: `{os.path.basename(png)}`", ""]

    if prof:
        ptxt = os.path.join(args.out, f"jam_profile{suffix}.txt")
        head = (f"cProfile of pyjam.jam('disk', 1.0, 480, seed=0, vtol=1e-16) (default options), "
                f"{prof['wall']:.2f} s wall under the profiler, {prof['evaluations']:,} evaluations, "
                f"{prof['steps']} steps, converged={prof['converged']}, phi_J={prof['phi_J']:.8f}\n"
                f"pyjam {pyjam.__version__} commit {meta['git_commit'][:10]}\n\n"
                f"Where time goes by protocol phase (from jam_result.history):\n"
                f"  phi < phi_J - {NEAR}: {prof['steps_far']} steps, {prof['evals_far']:,} evaluations "
                f"({1 - prof['frac_evals_near']:.1%}), {prof['time_far']:.2f} s minimizer time\n"
                f"  phi >= phi_J - {NEAR}: {prof['steps_near']} steps, {prof['evals_near']:,} evaluations "
                f"({prof['frac_evals_near']:.1%}), {prof['time_near']:.2f} s minimizer time\n"
                f"  not in the history's wall_time (verification minimizations, whose evaluations the history "
                f"does count, rescaling, bookkeeping): {prof['wall'] - prof['minimizer_time']:.2f} s\n"
                f"  verification minimizations: {prof['verify_evals']:,} evaluations "
                f"({prof['verify_evals'] / max(prof['evaluations'], 1):.1%} of all)\n\n")
        with open(ptxt, "w") as f:
            f.write(head + prof["profile"])
        print("\n(c) Profile: " + head.replace("\n\n", "\n"))
        print("\n".join(prof["profile"].splitlines()[:40]))
        md += ["## (c) Profile and protocol phases", "", "```", head.strip(), "```", "",
               f"Top 15 functions by cumulative time: `{os.path.basename(ptxt)}`.", ""]
        out["profile"] = {k: v for k, v in prof.items()}
    if res["time"]:
        md += ["Phase split for every part (a) configuration: column 'evals within 0.01 of phi_J' above.", ""]

    jpath = os.path.join(args.out, f"jam{suffix}.json")
    with open(jpath, "w") as f:
        json.dump(_jsonable(compact(out)), f, separators=(",", ":"))
    mpath = os.path.join(args.out, f"jam{suffix}.md")
    with open(mpath, "w") as f:
        f.write("\n".join(md) + "\n")
    if res["error"]:
        try:
            plot_error(rows_b, png)
        except Exception as exc:  # noqa: BLE001 - the tables are already saved
            print(f"plot failed: {type(exc).__name__}: {exc}", file=sys.stderr)
    print(f"\ntotal {elapsed:.0f} s; wrote {jpath}, {mpath}" + (f", {png}" if res["error"] else ""))


_ROUND_KEYS = ("wall", "cpu", "protocol_time", "time_far", "time_near", "minimizer_time", "ref_wall",
               "frac_evals_near", "frac_time_near")


def compact(out):
    """Shrink the saved runs (commit-sized JSON): no per-run kwargs (the settings list has them), messages
    only for failures, timings to 4 significant digits."""
    for key in ("time_runs", "error_runs"):
        for r in out.get(key, []):
            r.pop("kwargs", None)
            if r.get("converged"):
                r.pop("message", None)
            if r.get("ref_converged"):
                r.pop("ref_message", None)
            for k in _ROUND_KEYS:
                if isinstance(r.get(k), float):
                    r[k] = float(f"{r[k]:.4g}")
            for k in [k for k, v in r.items() if v is None] + ["time_far", "steps_far", "steps_near"]:
                r.pop(k, None)
    for key in ("time_table", "error_table"):    # aggregates: 6 significant digits are plenty
        for r in out.get(key, []):
            for k, v in r.items():
                if isinstance(v, float) and math.isfinite(v):
                    r[k] = float(f"{v:.6g}")
    for r in out.get("error_table", []):
        r.pop("kwargs", None)
        r["failures"] = [(seed, str(msg)[:240]) for seed, msg in r.get("failures", [])]
    return out


def compact_file(path):
    """Apply :func:`compact` to a saved jam*.json in place (for files written before it existed)."""
    with open(path) as f:
        out = json.load(f)
    with open(path, "w") as f:
        json.dump(_jsonable(compact(out)), f, separators=(",", ":"))


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating, float)):
        # 12 significant digits: phi_J to 1e-12, far below every error measured here
        return None if math.isnan(float(o)) else float(f"{float(o):.12g}")
    if isinstance(o, np.bool_):
        return bool(o)
    return o


if __name__ == "__main__":
    main()
