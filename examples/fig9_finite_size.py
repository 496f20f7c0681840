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
per iteration or falls below 1e-12): ``pyjam.shear_run(..., method="cg",
rule="energy")`` tasks in the same store, to see whether that rule leaves
finite stress where the force rule finds the state unjammed.

All of it (jam, compress, shear runs, the onsets of the sheared states) runs
through the ensemble engine into the shared shear store (resumable).

    python -P examples/fig9_finite_size.py                       # quick: N = 48, 96, 192; 3 seeds; gamma to 0.3
    python -P examples/fig9_finite_size.py --sizes 48,96,192,240,480 --seeds 10 --gamma-max 0.5

Writes ``fig9_finite_size.png`` and ``.csv`` to ``--out``.
"""
from __future__ import annotations


import numpy as np

from pyjam import figures as F
from pyjam.ensemble import Store, call_tasks
from pyjam.measure import plastic_plateau

DPHI = 1e-3


def fig9_finite_size(runs_by_n, out, alpha, window=(0.0, 0.15), tag=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 3, figsize=(14, 4))
    rows = []
    for k, (n, rs) in enumerate(sorted(runs_by_n.items())):
        c = f"C{k}"
        g, m, _, _ = F.mean_curve(rs, "sigma_xy")
        _, mj, _, _ = F.mean_curve(rs, "sigma_xy", jammed_only=True)
        _, jam, _, _ = F.mean_curve(rs, "jammed")
        axs[0].plot(g, m, color=c, lw=1.2, label=f"N = {n}")
        axs[1].plot(g, mj, color=c, lw=1.2, label=f"N = {n}")
        axs[2].plot(g, 1 - jam, color=c, lw=1.2, label=f"N = {n}")
        ys = F.ensemble_yield_stress(rs)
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
    fig.savefig(F.tagged(out, "fig9_finite_size", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig9_finite_size", "csv", tag),
                 ["n", "alpha", "runs", f"unjammed_fraction_gamma_{window[0]:g}_{window[1]:g}", "unjammed_fraction_all",
                  "runs_ever_unjammed", "sigma_y", "sigma_y_sem", "gamma_e", "gamma_p", "slope_elastic",
                  "slope_plateau", "slope_rise", "plateau"], rows)
    return rows


def fig9_paper_rule(runs_by_n, paper_by_n, out, tag=""):
    """The same starts relaxed by CG with the paper's energy-change rule against FIRE with the force rule."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    rows = []
    for k, (n, rs) in enumerate(sorted(paper_by_n.items())):
        g, s, _, _ = F.mean_curve(rs, "sigma_xy")
        _, p, _, _ = F.mean_curve(rs, "pressure")
        _, e, _, _ = F.mean_curve(rs, "energy")
        _, c, _, _ = F.mean_curve(rs, "converged")
        axs[0].plot(g, s, color=f"C{k}", label=f"N = {n} (CG, energy rule)")
        axs[1].semilogy(g, np.maximum(p, 1e-16), color=f"C{k}", label=f"N = {n} (CG, energy rule)")
        if n in runs_by_n:
            gf, mf, _, _ = F.mean_curve(runs_by_n[n], "sigma_xy")
            _, pf, _, _ = F.mean_curve(runs_by_n[n], "pressure")
            axs[0].plot(gf, mf, color=f"C{k}", lw=0.7, ls=":", label=f"N = {n} (FIRE, force rule)")
            axs[1].semilogy(gf, np.maximum(pf, 1e-16), color=f"C{k}", lw=0.7, ls=":")
        rows += [(n, len(rs), *r) for r in zip(*F.thin(g, s, p, e / n, c))]
        print(f"  paper rule N={n}: {len(rs)} runs, mean Sigma_xy {np.mean(s[1:]):.3e}, steps with p < 100 ftol: "
              f"{np.mean(p[1:] < 1e-11):.2f}, median V/N {np.median(e[1:] / n):.2e}", flush=True)
    axs[0].set_ylabel(r"$\Sigma_{xy}$")
    axs[1].set_ylabel("pressure")
    for ax in axs:
        ax.set_xlabel(r"$\gamma$")
        ax.legend(fontsize=7)
    fig.suptitle("dimers, phi - phi_J = 1e-3: the paper's energy-change rule against the force rule (means over seeds)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(F.tagged(out, "fig9_paper_rule", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig9_paper_rule", "csv", tag),
                ["n", "runs", "gamma", "sigma_xy", "pressure", "v_per_n", "converged_fraction"], rows)
    return rows


def onset_tasks(store, spec, sizes):
    """One task per finished run of ``spec``: the jamming onset of its last state (pyjam.figures.sheared_onset)."""
    recs = F.records_by_key(store)
    tasks = []
    for r in recs.values():
        if r.kind == "shear" and r.ok:
            lab = F.labels_of(recs, r)
            if (all(lab.get(k) == v for k, v in spec.shear_params().items()) and lab.get("dphi") == DPHI
                    and lab.get("n") in sizes):
                tasks += call_tasks(F.sheared_onset, [f"{r.key}/final"], seed=lab["seed"])
    return tasks


def onset_rows(store):
    """(n, seed, phi_J(start), gamma at the end, phi_J(sheared), difference, jammed at the end) per onset task."""
    recs = F.records_by_key(store)
    rows = []
    for r in recs.values():
        if r.kind != "call" or not r.params["function"].endswith(":sheared_onset"):
            continue
        shear = recs[r.source.split("/")[0]]
        lab = F.labels_of(recs, shear)
        if lab.get("dphi") != DPHI:
            continue
        run_v = shear.values
        pj = r.values["phi_J"] if r.values["converged"] else np.nan
        rows.append((lab["n"], lab["seed"], run_v["phi_j"], r.values["strain"] - shear.packing("start").strain, pj,
                     pj - run_v["phi_j"], bool(run_v["steps"]["jammed"][-1])))
    return sorted(rows)


def main(argv=None):
    ap = F.figure_parser(__doc__, "shear")
    F.add_shear_args(ap)
    ap.add_argument("--sizes", type=str, default="48,96,192", help="comma-separated N of the dimers")
    ap.add_argument("--onset", action="store_true", help="jamming onset of the sheared states")
    ap.add_argument("--paper-rule", action="store_true", help="also shear with CG and the paper's energy rule")
    args = F.finish_args(ap.parse_args(argv))
    spec = F.shear_spec(args, gamma_max=0.3)
    sizes = [int(x) for x in args.sizes.split(",")]
    alpha = spec.alphas[-1] if args.alphas else 1.5
    paper = spec.replace(method="cg")
    tasks = []
    for n in sizes:
        tasks += F.shear_study(spec.replace(n_dimer=n), shapes=("dimer",), alphas=(alpha,), dphis=(DPHI,))
        if args.paper_rule:
            tasks += F.shear_study(paper.replace(n_dimer=n), shapes=("dimer",), alphas=(alpha,), dphis=(DPHI,),
                                   minimize_options={"rule": "energy"})
    F.run_into(tasks, args, "fig9 finite size")
    if args.onset and not args.plot_only:
        with Store(args.store) as s:
            onsets = onset_tasks(s, spec, sizes)
        F.run_into(onsets, args, "fig9 sheared onsets")
    with Store(args.store) as s:
        runs, counts = F.shear_runs(s, spec, shape="dimer", alpha=alpha, dphi=DPHI)
        runs_by_n = {n: rs for (_, _, n, _), rs in runs.items() if n in sizes}
        prs, _ = F.shear_runs(s, paper, shape="dimer", alpha=alpha, dphi=DPHI)
        paper_by_n = {n: rs for (_, _, n, _), rs in prs.items() if n in sizes}
        orows = onset_rows(s) if args.onset else []
    rows = fig9_finite_size(runs_by_n, args.out, alpha, tag=args.tag)
    print("N     runs  unjammed(0-0.15)  unjammed(all)  ever  Sigma^y      gamma_e  gamma_p  slopes (e, plateau, rise)")
    for r in rows:
        print(f"{r[0]:<5d} {r[2]:3d}   {r[3]:.3f}             {r[4]:.3f}          {r[5]:2d}    {r[6]:.3e}   "
              f"{r[8]:.4f}   {r[9]:.4f}   {r[10]:.2e} {r[11]:+.2e} {r[12]:.2e}  plateau={r[13]}")
    if args.paper_rule and paper_by_n:
        fig9_paper_rule(runs_by_n, paper_by_n, args.out, tag=args.tag)
    if args.onset:
        F.write_csv(F.out_path(args, "fig9_sheared_onset", "csv"),
                    ["n", "seed", "phi_J_start", "gamma_end", "phi_J_sheared", "difference", "jammed_at_end"], orows)
        for n in sizes:
            d = [r[5] for r in orows if r[0] == n and np.isfinite(r[5])]
            if d:
                print(f"N={n}: phi_J(sheared) - phi_J(start) = {np.mean(d):+.5f} +- "
                      f"{np.std(d, ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float('nan'):.5f} ({len(d)} runs)")
    print(f"runs: {counts}; wrote {F.out_path(args, 'fig9_finite_size', 'png')} and its CSV")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
