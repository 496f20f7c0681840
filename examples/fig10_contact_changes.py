"""Fig. 10 of the paper: the fraction f_r of contacts at strain gamma that were not contacts at gamma = 0,
with the nematic order S(gamma) the paper describes in the text.

f_r counts contacts by particle pair (solid); for dimers also by monomer pair
(dashed); averaged over the jammed states only (an unjammed state keeps only
residual overlaps of the relaxation's tolerance, whose contact set means
nothing). ``S = <cos 2(theta - theta_0)> = |<exp 2 i theta>|``, theta_0 the mean
director. Means over seeds at phi - phi_J = 1e-3 (``--dphi`` for others); the
paper's caption does not state the compression, its text ties f_r to the
plastic regime of dimers at 1e-3.

    python -P examples/fig10_contact_changes.py           # quick (shared store)
    python -P examples/fig10_contact_changes.py --full

Writes ``fig10_contact_changes.png`` and ``.csv`` to ``--out``.
"""
from __future__ import annotations


from pyjam import figures as F
from pyjam.ensemble import Store


def fig10(runs, spec, out, dphi, tag=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    rows = []
    for col, shape, name in zip((0, 1), ("ellipse", "dimer"), ("(a) ellipses", "(b) dimers")):
        for alpha, rs in F.by_alpha(runs, shape, dphi):
            if alpha == 1.0:
                continue                     # the paper's Fig. 10 starts at alpha = 1.05
            c = F.color(alpha)
            g, fr, _, _ = F.mean_curve(rs, "f_r", jammed_only=True)
            _, s, _, _ = F.mean_curve(rs, "nematic")
            axs[0, col].plot(g, fr, color=c, lw=1.2, label=f"{alpha:g}")
            if shape == "dimer":
                _, frm, _, _ = F.mean_curve(rs, "f_r_monomer", jammed_only=True)
                axs[0, col].plot(g, frm, color=c, lw=0.8, ls="--")
            else:
                frm = fr * float("nan")
            axs[1, col].plot(g, s, color=c, lw=1.2)
            rows += [(shape, alpha, len(rs), gi, a, b, si) for gi, a, b, si in zip(*F.thin(g, fr, frm, s))]
        axs[0, col].set_title(name)
        F.legend_or_note(axs[0, col], title=r"$\alpha$", fontsize=8)
        axs[1, col].set_xlabel(r"$\gamma$")
    axs[0, 0].set_ylabel(r"$f_r$")
    axs[1, 0].set_ylabel(r"nematic order $S$")
    fig.suptitle(rf"$\phi - \phi_J = {dphi:g}$; {spec.label()}; dashed: per monomer pair", fontsize=9)
    fig.tight_layout()
    fig.savefig(F.tagged(out, "fig10_contact_changes", "png", tag), dpi=90)
    plt.close(fig)
    F.write_csv(F.tagged(out, "fig10_contact_changes", "csv", tag),
                 ["shape", "alpha", "runs", "gamma", "f_r_pair", "f_r_monomer", "nematic_S"], rows)
    return rows


def main(argv=None):
    ap = F.figure_parser(__doc__, "shear")
    F.add_shear_args(ap)
    ap.add_argument("--dphi", type=float, default=1e-3)
    args = F.finish_args(ap.parse_args(argv))
    spec = F.shear_spec(args)

    F.run_into(F.shear_study(spec, dphis=(args.dphi,)), args, "fig10 shear runs")
    with Store(args.store) as s:
        runs, counts = F.shear_runs(s, spec, dphi=args.dphi)
    rows = fig10(runs, spec, args.out, args.dphi, tag=args.tag)
    last = {}
    for r in rows:
        last[(r[0], r[1])] = r
    for (shape, alpha), r in sorted(last.items()):
        print(f"{shape:7s} alpha={alpha:<5g} at gamma = {r[3]:.3g}: f_r = {r[4]:.3f}"
              + (f" (monomer pairs {r[5]:.3f})" if shape == "dimer" else "") + f", S = {r[6]:.3f}")
    print(f"runs: {counts}; wrote {F.out_path(args, 'fig10_contact_changes', 'png')} and its CSV")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
