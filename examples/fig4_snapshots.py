"""Fig. 4 of the paper: snapshots of static packings of dimers and ellipses at jamming onset.

Grid: two jam tasks, dimers and ellipses of the same N, aspect ratio and seed
(V/N in [vtol, 2 vtol]), run into a result store through the ensemble engine
(resumable), then drawn side by side to scale from the store with
:func:`pyjam.draw_packing` (small and large particles coloured differently;
``--contacts`` adds the contact network).

    python -P examples/fig4_snapshots.py                  # quick: N = 120 (~20 s)
    python -P examples/fig4_snapshots.py --full           # N = 240 (the paper's Fig. 4)
    python -P examples/fig4_snapshots.py --n 240 --alpha 1.5 --seed 3 --contacts

Writes ``fig4_snapshots.png`` to ``--out`` (default ``examples/out``) and prints
phi_J and z_J of both packings.
"""
from __future__ import annotations

import os

from pyjam import figures as F
from pyjam.ensemble import Store, jam_tasks


def fig4(packings, path, contacts=False):
    """The packings side by side, to scale, with their onset values in the titles."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import pyjam
    fig, axes = plt.subplots(1, len(packings), figsize=(6 * len(packings), 6.3))
    for ax, p in zip(axes, packings):
        pyjam.draw_packing(p, ax, contacts=contacts)
        r = p.jam_result
        ax.set_title(f"{p.shape}s, alpha = {p.alpha:g}, N = {p.n}\nphi_J = {r.phi_J:.4f}, z_J = {r.z_J:.3f}, "
                     f"N_r = {r.n_rattlers}" + ("" if r.converged else "  (NOT converged)"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    ap = F.figure_parser(__doc__, "fig4")
    ap.add_argument("--n", type=int, default=None, help="particles (default 120, --full 240)")
    ap.add_argument("--alpha", type=float, default=1.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vtol", type=float, default=1e-12)
    ap.add_argument("--contacts", action="store_true", help="draw the contact network")
    args = F.finish_args(ap.parse_args(argv))
    n = args.n if args.n is not None else (240 if args.full else 120)
    tasks = jam_tasks(["dimer", "ellipse"], [args.alpha], n, [args.seed], vtol=args.vtol)
    F.run_into(tasks, args, f"fig4 N={n}")
    with Store(args.store) as s:
        missing = [t.label() for t in tasks if t.key not in s]
        if missing:
            raise SystemExit(f"{args.store} lacks: {', '.join(missing)}")
        packings = [s.record(t.key).packing() for t in tasks]
    png = os.path.join(args.out, "fig4_snapshots.png")
    fig4(packings, png, args.contacts)
    print(f"Static packings at jamming onset, alpha = {args.alpha:g}, N = {n}, seed = {args.seed}, "
          f"vtol = {args.vtol:g}")
    print(f"{'shape':8s} {'phi_J':>9s} {'z_J':>7s} {'N_c':>5s} {'N_c,iso':>7s} {'N_r':>4s} {'N_u':>4s} "
          f"{'V/N':>9s} {'conv':>5s} {'steps':>6s}")
    for p in packings:
        r = p.jam_result
        print(f"{p.shape:8s} {r.phi_J:9.5f} {r.z_J:7.3f} {r.n_contacts:5d} {r.n_contacts_iso:7d} "
              f"{r.n_rattlers:4d} {r.n_rotational_rattlers:4d} {r.v_per_n:9.2e} {str(r.converged):>5s} {r.steps:6d}")
    print(f"wrote {png}")
    return packings


if __name__ == "__main__":
    main()
