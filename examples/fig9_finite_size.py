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
    fig.savefig(os.path.join(out, "fig9_finite_size.png"), dpi=110)
    st.write_csv(os.path.join(out, "fig9_finite_size.csv"),
                 ["n", "alpha", "runs", f"unjammed_fraction_gamma_{window[0]:g}_{window[1]:g}", "unjammed_fraction_all",
                  "runs_ever_unjammed", "sigma_y", "sigma_y_sem", "gamma_e", "gamma_p", "slope_elastic",
                  "slope_plateau", "slope_rise", "plateau"], rows)
    return rows


def main(argv=None):
    def extra(ap):
        ap.add_argument("--sizes", type=str, default="48,96,192")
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
    print(f"wrote {a.out}/fig9_finite_size.png, .csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
