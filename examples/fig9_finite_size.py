"""Finite size near jamming (issue 10, item 5): is the plastic plateau of dimers at phi - phi_J = 1e-3 a property
of jammed states or of small packings unjamming under shear?

Dimers at alpha = 1.5 (``--alphas``) and phi - phi_J = 1e-3 are sheared at
several N. A state is unjammed when no contact network survives rattler
removal or its pressure is below p_min (100 ftol). For each N: the fraction
of unjammed states over the strain range, the mean stress over all states
(what a plot of raw means shows) and over jammed states only, and the
three-piece fit of the jammed-only curve (pyjam.measure.plastic_plateau).
The plateau is a property of jammed states once the unjammed fraction over
it is small and the jammed-only curve is still flat there.

``--onset`` also measures the jamming onset of the sheared configurations:
the paper's compress/decompress protocol (pyjam.jam with ``packing=``) started
from each run's last state at its own packing fraction. If sheared states
jam at phi_J(sheared) > phi_J + dphi, shear at this compression unjams them
whatever N.

``--paper-rule`` reruns the same starts with the paper's own relaxation
(Appendix C: conjugate gradient stopped when V/N changes by less than 1e-12
per iteration or falls below 1e-12) in a plain loop of
``pyjam.affine_shear`` + ``pyjam.minimize(method="cg", rule="energy")``, to
see whether that rule leaves finite stress where the force rule finds the
state unjammed.

    python -P examples/fig9_finite_size.py                       # quick: N = 48, 96, 192; 3 seeds; gamma to 0.3
    python -P examples/fig9_finite_size.py --sizes 48,96,192,240,480 --seeds 10 --gamma-max 0.5

Writes ``fig9_finite_size.png`` and ``.csv`` to ``--out``.
"""
from __future__ import annotations

import os

import numpy as np

from pyjam import shearstudy as st
from pyjam.measure import plastic_plateau

DPHI = 1e-3


def fig9_finite_size(runs_by_n, out, alpha, window=(0.0, 0.15)):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 3, figsize=(14, 4))
    rows = []
    for k, (n, rs) in enumerate(sorted(runs_by_n.items())):
        c = f"C{k}"
        g, m, _, _ = st.mean_curve(rs, "sigma_xy")
        _, mj, _, _ = st.mean_curve(rs, "sigma_xy", jammed_only=True)
        _, jam, _, _ = st.mean_curve(rs, "jammed")
        axs[0].plot(g, m, color=c, lw=1.2, label=f"N = {n}")
        axs[1].plot(g, mj, color=c, lw=1.2, label=f"N = {n}")
        axs[2].plot(g, 1 - jam, color=c, lw=1.2, label=f"N = {n}")
        ys = st.ensemble_yield_stress(rs)
        ok = np.isfinite(mj)
        try:
            pp = plastic_plateau(g[ok], mj[ok], ys["value"] if np.isfinite(ys["value"]) else None)
        except ValueError:
            pp = None
        w = (g >= window[0]) & (g <= window[1])
        unj_w = float(1 - np.mean(jam[w]))
        ever = sum(bool((~r.jammed).any()) for r in rs)
        rows.append((n, alpha, len(rs), unj_w, float(1 - np.mean(jam)), ever, ys["value"], ys["stderr"],
                     np.nan if pp is None else pp.gamma_e, np.nan if pp is None else pp.gamma_p,
                     np.nan if pp is None else pp.slopes[0], np.nan if pp is None else pp.slopes[1],
                     np.nan if pp is None else pp.slopes[2], bool(pp is not None and pp.plateau)))
    axs[0].set_title("mean over all states", fontsize=9)
    axs[1].set_title("mean over jammed states", fontsize=9)
    axs[2].set_title("fraction of runs unjammed", fontsize=9)
    for ax in axs:
        ax.set_xlabel(r"$\gamma$")
        ax.legend(fontsize=8)
    axs[0].set_ylabel(r"$\Sigma_{xy}$ ($\epsilon/b^2$)")
    fig.suptitle(rf"dimers $\alpha$ = {alpha:g}, $\phi - \phi_J$ = {DPHI:g}", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig9_finite_size.png"), dpi=90)
    st.write_csv(os.path.join(out, "fig9_finite_size.csv"),
                 ["n", "alpha", "runs", f"unjammed_fraction_gamma_{window[0]:g}_{window[1]:g}", "unjammed_fraction_all",
                  "runs_ever_unjammed", "sigma_y", "sigma_y_sem", "gamma_e", "gamma_p", "slope_elastic",
                  "slope_plateau", "slope_rise", "plateau"], rows)
    return rows


def _seed(run):
    jr = run.start.jam_result
    return 0 if jr is None or jr.seed is None else int(jr.seed)


def sheared_onsets(runs_by_n):
    """phi_J of each run's last configuration minus the phi_J of its start (the isotropic onset)."""
    import warnings

    import pyjam
    rows = []
    for n, rs in sorted(runs_by_n.items()):
        for r in rs:
            f = r.final
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                q = pyjam.jam(f.shape, f.alpha, f.n, _seed(r), packing=f, phi0=f.packing_fraction())
            ok = bool(q.jam_result.converged)
            pj = q.jam_result.phi_J if ok else np.nan
            rows.append((n, _seed(r), r.phi_j, float(r.final.strain), pj, pj - r.phi_j, bool(r.jammed[-1])))
            print(f"  N={n} seed={rows[-1][1]}: phi_J(start) {r.phi_j:.5f}, phi_J(sheared to gamma "
                  f"{rows[-1][3]:.2f}) {rows[-1][4]:.5f}, difference {rows[-1][5]:+.5f}", flush=True)
    return rows


def paper_rule_runs(runs_by_n, gamma_max, out):
    """Shear the same starts with CG and the paper's energy-change rule; returns {n: [(gamma, sigma, p, v), ...]}."""
    import warnings

    import pyjam
    res = {}
    for n, rs in sorted(runs_by_n.items()):
        for r in rs:
            p = r.start.copy()
            rows = [(0.0, float(p.stress()[0, 1]), p.pressure(), p.energy_per_particle(), True)]
            for _ in range(int(round(gamma_max / 1e-3))):
                pyjam.affine_shear(p, 1e-3)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    p, m = pyjam.minimize(p, "cg", rule="energy", copy=False)
                sig = p.stress()
                rows.append((p.strain - r.start.strain, float(sig[0, 1]), float(-0.5 * np.trace(sig)),
                             m.energy_per_particle, bool(m.converged)))
            res.setdefault(n, []).append(np.array(rows, dtype=float))
            a = res[n][-1]
            print(f"  paper rule N={n} seed={_seed(r)}: mean Sigma_xy {a[1:, 1].mean():.3e}, "
                  f"steps with p < 100 ftol: {np.mean(a[1:, 2] < 1e-11):.2f}, median V/N {np.median(a[1:, 3]):.2e}",
                  flush=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    rows = []
    for k, (n, arrs) in enumerate(sorted(res.items())):
        m = min(len(x) for x in arrs)
        a = np.stack([x[:m] for x in arrs]).mean(axis=0)
        axs[0].plot(a[:, 0], a[:, 1], color=f"C{k}", label=f"N = {n} (CG, energy rule)")
        g, mf, _, _ = st.mean_curve(runs_by_n[n], "sigma_xy")
        axs[0].plot(g, mf, color=f"C{k}", lw=0.7, ls=":", label=f"N = {n} (FIRE, force rule)")
        axs[1].semilogy(a[:, 0], np.maximum(a[:, 2], 1e-16), color=f"C{k}", label=f"N = {n} (CG, energy rule)")
        _, pf, _, _ = st.mean_curve(runs_by_n[n], "pressure")
        axs[1].semilogy(g, np.maximum(pf, 1e-16), color=f"C{k}", lw=0.7, ls=":")
        rows += [(n, len(arrs)) + tuple(r) for r in a[::st.CSV_EVERY]]
    axs[0].set_ylabel(r"$\Sigma_{xy}$")
    axs[1].set_ylabel("pressure")
    for ax in axs:
        ax.set_xlabel(r"$\gamma$")
        ax.legend(fontsize=7)
    fig.suptitle("dimers, phi - phi_J = 1e-3: the paper's energy-change rule against the force rule (means over seeds)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "fig9_paper_rule.png"), dpi=90)
    st.write_csv(os.path.join(out, "fig9_paper_rule.csv"),
                 ["n", "runs", "gamma", "sigma_xy", "pressure", "v_per_n", "converged_fraction"], rows)
    return res


def main(argv=None):
    def extra(ap):
        ap.add_argument("--sizes", type=str, default="48,96,192")
        ap.add_argument("--onset", action="store_true", help="jamming onset of the sheared states")
        ap.add_argument("--paper-rule", action="store_true", help="also shear with CG and the paper's energy rule")
    spec, a = st.parse_args(__doc__, argv, extra)
    sizes = [int(x) for x in a.sizes.split(",")]
    if a.gamma_max is None:
        spec = spec.replace(gamma_max=0.3)
    alpha = spec.alphas[-1] if a.alphas else 1.5
    runs_by_n = {}
    for n in sizes:
        tasks = st.tasks_for(spec.replace(n_dimer=n), shapes=("dimer",), alphas=(alpha,), dphis=(DPHI,))
        st.compute(a.store, tasks, a.workers)
        for rs in st.load_runs(a.store, tasks).values():
            runs_by_n[n] = rs
    rows = fig9_finite_size(runs_by_n, a.out, alpha)
    print("N     runs  unjammed(0-0.15)  unjammed(all)  ever  Sigma^y      gamma_e  gamma_p  slopes (e, plateau, rise)")
    for r in rows:
        print(f"{r[0]:<5d} {r[2]:3d}   {r[3]:.3f}             {r[4]:.3f}          {r[5]:2d}    {r[6]:.3e}   "
              f"{r[8]:.4f}   {r[9]:.4f}   {r[10]:.2e} {r[11]:+.2e} {r[12]:.2e}  plateau={r[13]}")
    if a.paper_rule:
        paper_rule_runs(runs_by_n, spec.gamma_max, a.out)
    if a.onset:
        orows = sheared_onsets(runs_by_n)
        st.write_csv(os.path.join(a.out, "fig9_sheared_onset.csv"),
                     ["n", "seed", "phi_J_start", "gamma_end", "phi_J_sheared", "difference", "jammed_at_end"], orows)
        for n in sizes:
            d = [r[5] for r in orows if r[0] == n and np.isfinite(r[5])]
            if d:
                print(f"N={n}: phi_J(sheared) - phi_J(start) = {np.mean(d):+.5f} +- "
                      f"{np.std(d, ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float('nan'):.5f} ({len(d)} runs)")
    print(f"wrote {a.out}/fig9_finite_size.png, .csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
