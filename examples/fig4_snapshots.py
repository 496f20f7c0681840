"""Snapshots of static packings of dimers and ellipses at jamming onset (the paper's Fig. 4).

One packing of dimers and one of ellipses (same N, aspect ratio and seed),
each at V/N in [vtol, 2 vtol] from :func:`pyjam.jam`, drawn side by side to
scale with :func:`pyjam.draw_packing` (small and large particles coloured
differently; with ``--contacts`` the contact network is drawn as lines
between centres). The two packings are made in parallel (``--workers``).

Run from the repository root (editable install)::

    python -P examples/fig4_snapshots.py                  # quick: N = 120
    python -P examples/fig4_snapshots.py --full           # N = 240 (the paper's Fig. 4)
    python -P examples/fig4_snapshots.py --n 240 --alpha 1.5 --seed 3 --contacts

Writes ``fig4_snapshots.png`` (and ``fig4_packings.h5``) to ``--out``
(default ``examples/out``) and prints phi_J and z_J of both packings.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor




def _jam_task(task):
    shape, alpha, n, seed, vtol = task
    import pyjam
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # reported from jam_result.converged below
        return pyjam.jam(shape, alpha, n, seed, vtol)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--full", action="store_true", help="N = 240 as in the paper's Fig. 4")
    ap.add_argument("--n", type=int, default=None, help="particles (default 120, --full 240)")
    ap.add_argument("--alpha", type=float, default=1.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vtol", type=float, default=1e-12)
    ap.add_argument("--contacts", action="store_true", help="draw the contact network")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=str, default="examples/out")
    args = ap.parse_args(argv)
    n = args.n if args.n is not None else (240 if args.full else 120)
    os.makedirs(args.out, exist_ok=True)
    import pyjam

    tasks = [(shape, args.alpha, n, args.seed, args.vtol) for shape in ("dimer", "ellipse")]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        packings = list(ex.map(_jam_task, tasks))
    elapsed = time.perf_counter() - t0

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 6.3))
    for ax, p in zip(axes, packings):
        pyjam.draw_packing(p, ax, contacts=args.contacts)
        r = p.jam_result
        ax.set_title(f"{p.shape}s, alpha = {p.alpha:g}, N = {p.n}\n"
                     f"phi_J = {r.phi_J:.4f}, z_J = {r.z_J:.3f}, N_r = {r.n_rattlers}"
                     + ("" if r.converged else "  (NOT converged)"), fontsize=10)
    fig.tight_layout()
    png = os.path.join(args.out, "fig4_snapshots.png")
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
    h5 = os.path.join(args.out, "fig4_packings.h5")
    pyjam.save(h5, packings, attrs={"command": " ".join(sys.argv), "script": "examples/fig4_snapshots.py"})

    print(f"Static packings at jamming onset, alpha = {args.alpha:g}, N = {n}, seed = {args.seed}, "
          f"vtol = {args.vtol:g}")
    print(f"{'shape':8s} {'phi_J':>9s} {'z_J':>7s} {'N_c':>5s} {'N_c,iso':>7s} {'N_r':>4s} {'N_u':>4s} "
          f"{'V/N':>9s} {'conv':>5s} {'steps':>6s} {'time':>7s}")
    for p in packings:
        r = p.jam_result
        print(f"{p.shape:8s} {r.phi_J:9.5f} {r.z_J:7.3f} {r.n_contacts:5d} {r.n_contacts_iso:7d} "
              f"{r.n_rattlers:4d} {r.n_rotational_rattlers:4d} {r.v_per_n:9.2e} "
              f"{str(r.converged):>5s} {r.steps:6d} {r.wall_time:6.1f}s")
    print(f"({elapsed:.1f} s on {args.workers} workers) wrote {png}, {h5}")
    return packings


if __name__ == "__main__":
    main()
