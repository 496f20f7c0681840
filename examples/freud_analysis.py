"""Structure of a jammed packing with freud: radial distribution functions and hexatic order.

pyjam measures contacts, stress and moduli; freud (``pip install 'pyjam[freud]'``)
adds structural analysis on the same box through :func:`pyjam.freud_box`
(2D, Lees-Edwards strain as the tilt ``xy``) and :func:`pyjam.interop.hoomd_positions`
(points centred in freud's box):

* the partial radial distribution functions g(r) of the bidisperse mixture
  (small-small, small-large, large-large): their first peaks sit at the
  contact distances 1, 1.2 and 1.4 (the sizes are b = 1 and 1.4);
* the hexatic bond-orientational order psi_6 of each disk over its Voronoi
  neighbours (``freud.order.Hexatic``): ``|psi_6|`` per particle, drawn on the
  packing with :func:`pyjam.draw_packing`, and the global ``|<psi_6>|``.

Run from the repository root (editable install)::

    python -P examples/freud_analysis.py                    # 480 disks, seed 0 (about 3 s to jam)
    python -P examples/freud_analysis.py --n 960 --seed 2 --out /tmp

Writes ``freud_disks_N<n>.png`` to ``--out`` (default ``examples/out``) and
prints phi_J, z_J, the first-peak positions and the hexatic order.
"""
from __future__ import annotations

import argparse
import os
import time


def analyse(packing, r_max=5.0, bins=250):
    """g(r) of the three size pairs and psi_6 per particle (freud)."""
    import freud
    import numpy as np

    from pyjam.interop import freud_box, hoomd_positions
    box = freud_box(packing)
    pts, _ = hoomd_positions(packing)
    b = np.asarray(packing.sizes)
    small, large = b == b.min(), b == b.max()
    rdf = {}
    for name, a, q in (("small-small", small, small), ("small-large", small, large), ("large-large", large, large)):
        r = freud.density.RDF(bins=bins, r_max=r_max)
        same = a is q                                   # a particle is not its own neighbour
        r.compute(system=(box, pts[a]), query_points=pts[q], reset=True,
                  neighbors={"mode": "ball", "r_max": r_max, "exclude_ii": same})
        rdf[name] = (np.array(r.bin_centers), np.array(r.rdf))
    voro = freud.locality.Voronoi()
    voro.compute((box, pts))
    hexatic = freud.order.Hexatic(k=6)
    hexatic.compute(system=(box, pts), neighbors=voro.nlist)
    psi6 = np.array(hexatic.particle_order)
    return rdf, psi6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=480)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vtol", type=float, default=1e-12)
    ap.add_argument("--out", type=str, default="examples/out")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    import numpy as np

    import pyjam
    t0 = time.perf_counter()
    p = pyjam.jam("disk", 1.0, args.n, args.seed, args.vtol)
    t_jam = time.perf_counter() - t0
    rdf, psi6 = analyse(p)
    mod = np.abs(psi6)
    print(f"{args.n} disks, seed {args.seed}: phi_J = {p.info['phi_J']:.6f}  z_J = {p.info['z_J']:.4f}  "
          f"rattlers = {p.info['n_rattlers']}  (jam {t_jam:.1f} s)")
    for name, (r, g) in rdf.items():
        k = int(np.argmax(g))
        print(f"  g(r) {name:12s}: first peak at r = {r[k]:.3f}, height {g[k]:.1f}")
    print(f"  hexatic order: <|psi_6|> = {mod.mean():.3f}  |<psi_6>| = {abs(psi6.mean()):.3f}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), gridspec_kw={"width_ratios": [1.25, 1, 1]})
    ax = axes[0]
    for name, (r, g) in rdf.items():
        ax.plot(r, g, lw=1.0, label=name)
    for s in (1.0, 1.2, 1.4):
        ax.axvline(s, color="gray", lw=0.6, ls=":")
    ax.set_xlabel("r (small diameters)")
    ax.set_ylabel("g(r)")
    ax.set_xlim(0.8, 5.0)
    ax.set_title(f"partial g(r), {args.n} disks at jamming (phi_J = {p.info['phi_J']:.4f})", fontsize=10)
    ax.legend(fontsize=8)
    pyjam.draw_packing(p, axes[1], color=mod, cmap="magma", colorbar=True, linewidth=0.2, title=False)
    axes[1].set_title("|psi_6| per disk (Voronoi neighbours)", fontsize=10)
    ax = axes[2]
    b = np.asarray(p.sizes)
    for name, sel in (("small", b == b.min()), ("large", b == b.max())):
        ax.hist(mod[sel], bins=25, range=(0, 1), histtype="step", lw=1.2, density=True, label=name)
    ax.set_xlabel("|psi_6|")
    ax.set_ylabel("density")
    ax.set_title(f"<|psi_6|> = {mod.mean():.3f}, |<psi_6>| = {abs(psi6.mean()):.3f}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = os.path.join(args.out, f"freud_disks_N{args.n}.png")
    fig.savefig(png, dpi=80)
    print(f"wrote {png} ({os.path.getsize(png) / 1024:.0f} kB)")


if __name__ == "__main__":
    main()
