"""Benchmarks of the exact sparse Hessian (issue 8, items 1-2): accuracy, speed, scaling, G.

Run from the repository root with the installed (editable) package::

    python -P benchmarks/bench_hessian.py            # about 15-25 min (jamming runs included)
    python -P benchmarks/bench_hessian.py --quick    # fewer repeats, no N = 7680

Tables go to stdout and ``benchmarks/results/hessian.md`` (``hessian_quick.md``),
every number to the ``.json`` beside it. Timings are medians over repeats of wall
time, with the load average at start and end; speed ratios are taken in one run.
One BLAS thread (the machine is shared).

States (cached as HDF5 in ``--cache``, default pyjam-bench-hessian-v2 in the system's temporary directory, through
``pyjam.save`` / ``pyjam.load``; delete the directory to regenerate):

* ``pyjam.jam("ellipse", 1.5, 480, seed)`` and ``pyjam.jam("dimer", 1.5, 240, seed)``
  (vtol = 1e-12), compressed along one ladder to dphi = 1e-7, 1e-6, 1e-3
  (``pyjam.compression_ladder``, FIRE, ftol 1e-13 after every step).
* N = 7680 ellipses alpha = 1.5 (and N = 1920 for the scaling): a random packing
  (``pyjam.random_packing``) at phi = phi_J(N = 480 state) + 0.01, relaxed by FIRE
  to max force 1e-12. No jamming run: a random start relaxed above onset is an
  over-compressed jammed state, which is all the cost measurement needs.

What is measured
----------------
(a) N = 480 ellipses, dphi = 1e-3: ``hessian(method="analytic")`` against
    ``hessian(method="fd")`` (the earlier finite differences, default step rule):
    max |H_a - H_fd| / max |H|, the same for Xi, E_gg and the compression pair, and
    the wall-time ratio (both in this run).
(b) Cost against N (ellipses alpha = 1.5): ``EnergyModel.hessian_coo`` alone,
    ``hessian()`` (rattler removal, checks, CSR assembly) and ``shear_modulus()``
    (Hessian + sparse LU + solve) at N = 480, 1920, 7680.
(c) G by the Hessian (sparse solve) against the strain route (quasistatic shear,
    +-4 relaxed steps, quadratic fit of Sigma_xy) at dphi = 1e-7 and 1e-6 for the
    N = 480 ellipses and N = 240 dimers, with the strain steps and ftol listed.
(d) Rattlers: delete (the default) or keep. G with the rattlers deleted (sparse,
    pinned) against the full system's Hessian with every particle and contact kept
    (dense pseudo-inverse, modes below 1e-10 of the largest dropped), the number of
    zero modes each way, and their times; ladder states, plus N = 480 disks (random
    start at phi = 0.845 relaxed by FIRE to 1e-13), which have more rattlers.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time

if __name__ == "__main__":
    for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

import pyjam  # noqa: E402
from pyjam.minimize import minimize  # noqa: E402

Hm = sys.modules["pyjam.hessian"]
HERE = os.path.dirname(os.path.abspath(__file__))


def median_time(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, float(np.median(ts)), float(np.min(ts))


def rel_max(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --------------------------------------------------------------------------
# states
# --------------------------------------------------------------------------

def cached(cache, name, make):
    path = os.path.join(cache, name + ".h5")
    if os.path.exists(path):
        return pyjam.load(path)
    t0 = time.perf_counter()
    ps = make()
    dt = time.perf_counter() - t0
    for p in ps:
        p.info["bench_generation_seconds"] = dt
    os.makedirs(cache, exist_ok=True)
    pyjam.save(path, ps, attrs={"made_by": "benchmarks/bench_hessian.py", "seconds": dt})
    print(f"  made {name} in {dt:.1f} s", flush=True)
    return pyjam.load(path)


def ladder_states(cache, shape, alpha, n, seed, dphis=(1e-7, 1e-6, 1e-3)):
    def make():
        p = pyjam.jam(shape, alpha, n, seed)
        return [p] + [q for _, q in pyjam.compression_ladder(p, list(dphis))]
    ps = cached(cache, f"{shape}_{alpha}_{n}_seed{seed}_ladder", make)
    return ps[0], {float(q.compression_result.dphi): q for q in ps[1:]}


def large_state(cache, n, phi, seed=1, shape="ellipse", alpha=1.5, ftol=1e-12):
    def make():
        p = pyjam.random_packing(shape, alpha, n, phi, seed)
        q, res = minimize(p, "fire", ftol=ftol, max_steps=10 ** 6)
        q.info["relax_converged"] = bool(res.converged)
        q.info["relax_message"] = res.message
        return [q]
    return cached(cache, f"{shape}_{alpha}_{n}_phi{phi:.6f}_seed{seed}_fire{ftol:g}", make)[0]


# --------------------------------------------------------------------------
# (a) analytic against finite differences
# --------------------------------------------------------------------------

def part_a(q, repeats):
    ha, ta, ta_min = median_time(lambda: pyjam.hessian(q), repeats)
    hf, tf, tf_min = median_time(lambda: pyjam.hessian(q, "fd"), max(2, repeats // 3))
    Ha, Hf = ha.matrix.toarray(), hf.matrix.toarray()
    st = q.contact_statistics()
    return {"n": q.n, "dphi": q.compression_result.dphi, "coordinates": ha.n_coordinates,
            "n_rattlers": st["n_rattlers"],
            "h_min": float(q.contacts().overlap.min()), "fd_step": hf.step,
            "H_rel_max": rel_max(Ha, Hf), "xi_rel_max": rel_max(ha.xi, hf.xi),
            "e_gg_rel": abs(ha.e_gg / hf.e_gg - 1), "xi_c_rel_max": rel_max(ha.xi_compression, hf.xi_compression),
            "e_ss_rel": abs(ha.e_ss / hf.e_ss - 1), "asymmetry_fd": float(np.max(np.abs(Hf - Hf.T))),
            "t_analytic": ta, "t_analytic_min": ta_min, "t_fd": tf, "t_fd_min": tf_min, "speedup": tf / ta,
            "nnz": int(ha.matrix.nnz)}


# --------------------------------------------------------------------------
# (b) cost against N
# --------------------------------------------------------------------------

def part_b(states, repeats):
    out = []
    for q in states:
        model, x = q.model(), q.coordinates()
        _, t_coo, _ = median_time(lambda: model.hessian_coo(x), repeats)
        _, t_e, _ = median_time(lambda: model.energy_gradient(x, np.ones(q.n)), repeats)
        h, t_h, _ = median_time(lambda: pyjam.hessian(q), repeats)
        (g, det), t_g, _ = median_time(lambda: pyjam.shear_modulus(q, return_details=True, dense_limit=0),
                                       max(1, repeats // 2))
        m, t_m, _ = median_time(lambda: pyjam.modes(q, 10, dense_limit=0), max(1, repeats // 3))
        st = q.contact_statistics()
        out.append({"n": q.n, "phi": q.packing_fraction(), "coordinates": h.n_coordinates, "nnz": int(h.matrix.nnz),
                    "t_modes_10": t_m, "lowest_omega2": [float(w) for w in m.eigenvalues],
                    "n_contacts": st["n_contacts"], "n_rattlers": st["n_rattlers"],
                    "t_energy": t_e, "t_hessian_coo": t_coo, "t_hessian": t_h, "t_shear_modulus": t_g, "G": g,
                    "n_zero_modes": det["n_zero_modes"], "n_negative": det["n_negative"],
                    "lowest_eigenvalues": [float(w) for w in det["eigenvalues"][:8]],
                    "made_in_seconds": q.info.get("bench_generation_seconds"),
                    "relax_converged": q.info.get("relax_converged")})
        print(f"  (b) N={q.n}: hessian_coo {t_coo:.4f}s, hessian {t_h:.4f}s, shear_modulus {t_g:.3f}s, "
              f"modes(k=10) {t_m:.3f}s", flush=True)
    return out


# --------------------------------------------------------------------------
# (c) G by both routes near onset
# --------------------------------------------------------------------------

def _pins_now(p):
    """Zero modes to hold in a Newton step, from the current contact network: x, y of particle 0,
    theta of each rotational rattler (dimers), theta of everything at alpha = 1."""
    pins = [0, 1]
    d = p.dof_per_particle
    if d == 3:
        st = p.contact_statistics()
        pins += [d * int(k) + 2 for k in np.flatnonzero(st["rotational_rattlers"])]
        if p.alpha == 1.0:
            pins += list(range(2, d * p.n, d))
    return np.unique(pins)


def newton_relax(p, maxit=8):
    """Relax in place by plain Newton steps on the exact Hessian, the zero modes (``_pins_now``,
    re-evaluated every step: a step may close a contact) held. Near a minimum Newton converges
    quadratically to the force floor; the iterate with the smallest largest force is kept (the
    first step may raise it: a FIRE state at max force 1e-13 can sit 1e-9 ... 1e-6 from the
    minimum along a soft mode). Returns that largest |dV/dq| (forces; torques in eps)."""
    import scipy.sparse as sp
    model, rl = p.model(), np.ones(p.n)
    x = p.coordinates()
    m = x.size
    best_x, best_f, stale = x, float(np.max(np.abs(model.energy_gradient(x, rl)[1]))), 0
    for _ in range(maxit):
        p.set_coordinates(x)
        free = np.setdiff1d(np.arange(m), _pins_now(p))
        g = model.energy_gradient(x, rl)[1].ravel()
        rows, cols, vals, *_ = model.hessian_coo(x)
        H = sp.coo_array((vals, (rows, cols)), shape=(m, m)).tocsr()
        dx = np.zeros(m)
        dx[free] = -Hm._factorize(H[free][:, free]).solve(g[free])
        x = x + dx.reshape(x.shape)
        f = float(np.max(np.abs(model.energy_gradient(x, rl)[1])))
        if f < best_f:
            best_x, best_f, stale = x, f, 0
        else:
            stale += 1
            if stale >= 2:
                break
    p.set_coordinates(best_x)
    return best_f


def strain_route_newton(q, strain_step, n_steps=4):
    """G from Sigma_xy(gamma) of states relaxed by newton_relax after each affine step (+-n_steps),
    quadratic fit at 0, on the packing with its rattlers deleted (as the Hessian route sees it);
    also whether the contact network stayed that of the polished start, and that start."""
    def keys(p):
        c = p.contacts()
        return set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist()))

    p0 = q.subset(~q.contact_statistics().rattlers)
    f0 = newton_relax(p0)
    k0 = keys(p0)
    gam, sig, fmaxes, same = [0.0], [float(p0.stress()[0, 1])], [f0], True
    for sgn in (1.0, -1.0):
        p = p0.copy()
        for k in range(1, n_steps + 1):
            p.affine_shear(sgn * strain_step)
            fmaxes.append(newton_relax(p))
            same &= keys(p) == k0
            gam.append(sgn * k * strain_step)
            sig.append(float(p.stress()[0, 1]))
    coef = np.polyfit(gam, sig, 2)
    return float(coef[1]), max(fmaxes), bool(same), p0


def part_c(label, q, strain_steps, fire_step):
    st = q.contact_statistics()
    c = q.contacts()
    (g_h, det), t_h, _ = median_time(lambda: pyjam.shear_modulus(q, return_details=True), 3)
    dphi = q.compression_result.dphi
    rec = {"state": label, "n": q.n, "dphi": dphi, "h_min": float(c.overlap.min()),
           "h_median": float(np.median(c.overlap)), "n_rattlers": st["n_rattlers"],
           "n_rotational_rattlers": st["n_rotational_rattlers"], "G_hessian": g_h, "t_hessian": t_h,
           "n_zero_modes": det["n_zero_modes"], "n_negative": det["n_negative"], "strain": []}
    for ss in strain_steps:
        t0 = time.perf_counter()
        g_s, fm, same, p0 = strain_route_newton(q, ss)
        if "G_hessian_polished" not in rec:
            # the Hessian route on the Newton-polished start of the Newton strain route
            rec["G_hessian_polished"] = pyjam.shear_modulus(p0)
            rec["contacts_polished_minus_ladder"] = len(p0.contacts()) - len(q.subset(~st.rattlers).contacts())
        rec["strain"].append({"route": "Newton", "strain_step": ss, "ftol": fm, "G": g_s,
                              "rel_diff": abs(g_s / rec["G_hessian_polished"] - 1), "same_contacts": same,
                              "t": time.perf_counter() - t0})
        print(f"  (c) {label} dphi={dphi:g} Newton strain_step={ss:g}: G_h={rec['G_hessian_polished']:.6g} "
              f"G_s={g_s:.6g} rel {rec['strain'][-1]['rel_diff']:.2e} (max force {fm:.1e}, same contacts {same})",
              flush=True)
    if fire_step:
        t0 = time.perf_counter()
        try:
            g_s = pyjam.shear_modulus(q, "strain", strain_step=fire_step, ftol=1e-14)
        except RuntimeError as exc:
            g_s = math.nan
            print(f"    FIRE strain route: {exc}", flush=True)
        rec["strain"].append({"route": "FIRE", "strain_step": fire_step, "ftol": 1e-14, "G": g_s,
                              "rel_diff": abs(g_s / g_h - 1), "same_contacts": None,
                              "t": time.perf_counter() - t0})
        print(f"  (c) {label} dphi={dphi:g} FIRE strain_step={fire_step:g}: G_h={g_h:.6g} G_s={g_s:.6g} "
              f"rel {abs(g_s / g_h - 1):.2e}", flush=True)
    return rec


# --------------------------------------------------------------------------
# (d) rattlers: delete or keep
# --------------------------------------------------------------------------

def g_keep_all_dense(q, zero_tol=1e-10):
    """Every particle and contact kept: dense pseudo-inverse over the modes above zero_tol."""
    h = pyjam.hessian(q, include_rattlers=True)
    H = h.matrix.toarray()
    t = Hm._translations(len(h.particles), h.dof)
    xi = h.xi - t @ (t.T @ h.xi)
    w, v = np.linalg.eigh(H)
    ok = w > zero_tol * np.max(np.abs(w))
    return (h.e_gg - float(np.sum((v[:, ok].T @ xi) ** 2 / w[ok]))) / q.box ** 2, int((~ok).sum())


def part_d(states):
    out = []
    for label, q in states:
        st = q.contact_statistics()
        g_del, t_del, _ = median_time(lambda: pyjam.shear_modulus(q), 3)
        nz_del = pyjam.shear_modulus(q, return_details=True)[1]["n_zero_modes"]
        (g_all, nz_all), t_all, _ = median_time(lambda: g_keep_all_dense(q), 1)
        out.append({"state": label, "n": q.n, "n_rattlers": st["n_rattlers"],
                    "n_rotational_rattlers": st["n_rotational_rattlers"],
                    "G_deleted": g_del, "zero_modes_deleted": nz_del, "t_deleted": t_del,
                    "G_kept_dense": g_all, "zero_modes_kept": nz_all, "t_kept_dense": t_all,
                    "rel_diff": abs(g_all / g_del - 1)})
        print(f"  (d) {label}: N_r={st['n_rattlers']} G del {g_del:.6g} keep {g_all:.6g}", flush=True)
    return out


# --------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------

def fmt_md(res):
    a = res["a"]
    L = [f"# pyjam exact sparse Hessian benchmark ({res['mode']})", "",
         f"{res['date']}, {res['platform']}, load average {res['load_start']} -> {res['load_end']}; "
         f"command `{res['command']}`; medians of repeats (wall time).", "",
         "## (a) N = 480 ellipses alpha = 1.5, dphi = 1e-3: analytic vs finite differences", "",
         f"{a['coordinates']} coordinates ({a['n_rattlers']} rattlers deleted), nnz = {a['nnz']}, "
         f"smallest overlap {a['h_min']:.2e}, FD step {a['fd_step']:.2e}.", "",
         "| quantity | max relative difference |", "|---|---|",
         f"| H (of max abs H) | {a['H_rel_max']:.2e} |", f"| Xi | {a['xi_rel_max']:.2e} |",
         f"| d2E/dgamma2 | {a['e_gg_rel']:.2e} |", f"| Xi_compression | {a['xi_c_rel_max']:.2e} |",
         f"| d2E/d(ln s)^2 | {a['e_ss_rel']:.2e} |", "",
         f"Time: analytic `hessian()` {1e3 * a['t_analytic']:.2f} ms, finite differences "
         f"{1e3 * a['t_fd']:.0f} ms: **{a['speedup']:.0f}x** (same run).", "",
         "## (b) cost against N (ellipses alpha = 1.5)", "",
         "| N | phi | coords | nnz | N_c | energy+grad | hessian_coo | hessian() | shear_modulus() | "
         "modes(k=10, shift-invert) | G | zero modes | negative |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["b"]:
        L.append(f"| {r['n']} | {r['phi']:.4f} | {r['coordinates']} | {r['nnz']} | {r['n_contacts']} | "
                 f"{1e3 * r['t_energy']:.2f} ms | {1e3 * r['t_hessian_coo']:.2f} ms | {1e3 * r['t_hessian']:.1f} ms | "
                 f"{r['t_shear_modulus']:.3f} s | {r['t_modes_10']:.3f} s | {r['G']:.5g} | {r['n_zero_modes']} | "
                 f"{r['n_negative']} |")
    L += ["", "N = 480: the ladder state of (a). "]
    for r in res["b"]:
        if r.get("relax_converged") is not None:
            L[-1] += (f"N = {r['n']}: random packing at phi = {r['phi']:.4f} relaxed by FIRE (ftol 1e-12, "
                      f"converged: {r['relax_converged']}) in {r['made_in_seconds']:.1f} s. ")
    L += ["", "## (c) G: Hessian route vs strain route near onset", "",
          "Strain route: +-4 affine steps, each relaxed, quadratic fit of Sigma_xy at 0. 'FIRE': "
          "`shear_modulus(q, 'strain', strain_step, ftol=1e-14)` against G of the ladder state; 'Newton': each "
          "state relaxed by plain Newton steps on the exact Hessian, zero modes held (this script's "
          "`newton_relax`), rattlers deleted, to the largest force listed, against G of the Newton-polished "
          "start. 'same contacts': the contact network did not change along the path.", "",
          "| state | dphi | h_min | h_median | N_u | G (Hessian) | route | strain_step | max force | G (strain) | "
          "rel. diff | same contacts | t strain |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["c"]:
        for s in r["strain"]:
            gh = r["G_hessian_polished"] if s["route"] == "Newton" else r["G_hessian"]
            L.append(f"| {r['state']} | {r['dphi']:g} | {r['h_min']:.1e} | {r['h_median']:.1e} | "
                     f"{r['n_rotational_rattlers']} | {gh:.7g} | {s['route']} | {s['strain_step']:g} | "
                     f"{s['ftol']:.1e} | {s['G']:.7g} | {s['rel_diff']:.1e} | {s['same_contacts']} | {s['t']:.1f} s |")
    L += ["", "## (d) rattlers: deleted (sparse, pinned) vs kept (dense pseudo-inverse)", "",
          "| state | N | N_r | N_u | G deleted | zero modes | t | G kept | zero modes | t | rel. diff |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["d"]:
        L.append(f"| {r['state']} | {r['n']} | {r['n_rattlers']} | {r['n_rotational_rattlers']} | "
                 f"{r['G_deleted']:.6g} | {r['zero_modes_deleted']} | {r['t_deleted']:.3f} s | "
                 f"{r['G_kept_dense']:.6g} | {r['zero_modes_kept']} | {r['t_kept_dense']:.2f} s | "
                 f"{r['rel_diff']:.1e} |")
    L.append("")
    return "\n".join(L)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no N = 7680")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cache", default=os.path.join(tempfile.gettempdir(), "pyjam-bench-hessian-v2"))
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    args = ap.parse_args()
    repeats = args.repeats or (3 if args.quick else 9)
    res = {"mode": "quick" if args.quick else "full", "date": time.strftime("%Y-%m-%d %H:%M"),
           "platform": platform.platform(), "python": sys.version.split()[0], "numpy": np.__version__,
           "load_start": os.getloadavg()[0], "command": "python -P benchmarks/bench_hessian.py"
           + (" --quick" if args.quick else ""), "seed": args.seed}
    print("states ...", flush=True)
    ell_j, ell = ladder_states(args.cache, "ellipse", 1.5, 480, args.seed)
    dim_j, dim = ladder_states(args.cache, "dimer", 1.5, 240, args.seed)
    phi_big = ell_j.jam_result.phi_J + 0.01
    sizes = [480, 1920] + ([] if args.quick else [7680])
    big = [ell[1e-3]] + [large_state(args.cache, n, phi_big, args.seed) for n in sizes[1:]]
    res["states"] = {"ellipse_480_phi_J": ell_j.jam_result.phi_J, "dimer_240_phi_J": dim_j.jam_result.phi_J,
                     "phi_large": phi_big}
    print("(a) ...", flush=True)
    res["a"] = part_a(ell[1e-3], repeats)
    print(f"  (a) H rel {res['a']['H_rel_max']:.2e}, speedup {res['a']['speedup']:.0f}x", flush=True)
    print("(b) ...", flush=True)
    res["b"] = part_b(big, repeats)
    print("(c) ...", flush=True)
    res["c"] = []
    for label, lad in (("ellipse 1.5 N=480", ell), ("dimer 1.5 N=240", dim)):
        for dphi in (1e-7, 1e-6):
            res["c"].append(part_c(label, lad[dphi], [1e-8, 1e-9, 1e-10], None if args.quick else 1e-9))
    print("(d) ...", flush=True)
    d_states = [(f"{lab} dphi={k:g}", lad[k]) for lab, lad in (("ellipse 1.5 N=480", ell), ("dimer 1.5 N=240", dim))
                for k in (1e-6, 1e-3)]
    d_states.append(("disk N=480 (random, phi 0.845, FIRE 1e-13)",
                     large_state(args.cache, 480, 0.845, args.seed, "disk", 1.0, 1e-13)))
    res["d"] = part_d(d_states)
    res["load_end"] = os.getloadavg()[0]
    os.makedirs(args.out, exist_ok=True)
    stem = "hessian_quick" if args.quick else "hessian"
    md = fmt_md(res)
    with open(os.path.join(args.out, stem + ".md"), "w") as f:
        f.write(md)
    with open(os.path.join(args.out, stem + ".json"), "w") as f:
        json.dump(res, f, indent=1, default=float)
    print(md)


if __name__ == "__main__":
    main()
