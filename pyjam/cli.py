"""The ``pyjam`` command line (placeholder until the jamming protocol lands)."""
import argparse
import sys


def main(argv=None) -> int:
    from . import __version__, random_packing
    ap = argparse.ArgumentParser(prog="pyjam", description="Jammed packings of 2D ellipses, dimers and disks.")
    ap.add_argument("--version", action="version", version=f"pyjam {__version__}")
    sub = ap.add_subparsers(dest="cmd")
    r = sub.add_parser("random", help="build a random packing and print its energy, phi and z")
    r.add_argument("--shape", default="ellipse", choices=["ellipse", "dimer", "disk"])
    r.add_argument("--alpha", type=float, default=1.5)
    r.add_argument("-n", type=int, default=120)
    r.add_argument("--phi", type=float, default=0.88)
    r.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.cmd == "random":
        try:
            p = random_packing(args.shape, args.alpha, args.n, args.phi, args.seed)
        except ValueError as e:
            print(f"pyjam: error: {e}", file=sys.stderr)
            return 2
        z, nr = p.contact_number()
        print(f"{p.shape} alpha={p.alpha} N={p.n} phi={p.packing_fraction():.6f} "
              f"V/N={p.energy_per_particle():.6e} z={z:.4f} rattlers={nr}")
        return 0
    ap.print_help()
    return 0
