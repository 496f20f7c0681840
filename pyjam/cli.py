"""The ``pyjam`` command line: ``pyjam jam``, ``pyjam info``, ``pyjam show``."""
from __future__ import annotations

import argparse
import sys
import time


class Progress:
    """A one-line text progress bar on stderr (silent when ``quiet``)."""

    def __init__(self, total, label, quiet=False, stream=None):
        self.total, self.label, self.quiet = total, label, quiet
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, done, detail="", force=False):
        if self.quiet:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.2:
            return
        self.last = now
        width = 24
        frac = done / self.total if self.total else 1.0
        bar = "#" * int(width * frac) + "-" * (width - int(width * frac))
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} {now - self.t0:7.1f}s {detail}\033[K")
        self.stream.flush()

    def close(self):
        if not self.quiet:
            self.stream.write("\n")
            self.stream.flush()


def _cmd_jam(args):
    from . import io
    from .protocol import jam
    out = args.output or f"pyjam-{args.shape}-a{args.alpha:g}-N{args.n}-s{args.seed}.h5"
    bar = Progress(args.count, f"jam {args.shape} a={args.alpha:g} N={args.n}", quiet=args.quiet)
    packings = []
    for k in range(args.count):
        seed = args.seed + k

        def progress(step, phi, vpn, dphi, k=k):
            bar.update(k, f"seed {seed} step {step} phi {phi:.7f} V/N {vpn:.2e}")
        p = jam(args.shape, args.alpha, args.n, seed, args.vtol, method=args.method, accelerate=args.accelerate,
                progress=progress)
        packings.append(p)
        io.save(out, [p], mode="w" if k == 0 else "a",
                attrs={"command": " ".join(sys.argv)} if k == 0 else None, history=not args.no_history)
        bar.update(k + 1, force=True)
        r = p.jam_result
        ext = r.phi_J_extrapolated
        line = (f"seed {seed}: phi_J = {r.phi_J:.7f}"
                + (f" (onset V->0: {ext:.8f})" if ext is not None else "")
                + f"  z_J = {r.z_J:.4f}  rattlers = {r.n_rattlers}  "
                f"N_c = {r.n_contacts} (isostatic {r.n_contacts_iso})  V/N = {r.v_per_n:.3e}  "
                f"steps = {r.steps}  evals = {r.evaluations}  {r.wall_time:.1f}s"
                + ("" if r.converged else f"  NOT CONVERGED: {r.message}"))
        if args.quiet:
            print(line)
        else:
            bar.stream.write("\r" + line + "\033[K\n")
    bar.close()
    if args.count > 1:
        import numpy as np
        phis = np.array([p.jam_result.phi_J for p in packings])
        zs = np.array([p.jam_result.z_J for p in packings])
        print(f"mean over {args.count}: phi_J = {phis.mean():.6f} +- {phis.std(ddof=1):.6f}  "
              f"z_J = {zs.mean():.4f} +- {zs.std(ddof=1):.4f}")
    print(f"wrote {out}")
    return 0 if all(p.jam_result.converged for p in packings) else 1


def _cmd_info(args):
    from . import io
    packings = io.load(args.file)
    print(f"{args.file}: {len(packings)} packing(s)")
    for k, p in enumerate(packings):
        r = p.jam_result
        extra = ""
        if r is not None:
            extra = (f" phi_J={r.phi_J:.7f} z_J={r.z_J:.4f} "
                     f"rattlers={r.n_rattlers} seed={r.seed} converged={r.converged}")
        print(f"  [{k}] {p.shape} alpha={p.alpha:g} N={p.n} L={p.box:.6f} strain={p.strain:g} "
              f"phi={p.packing_fraction():.7f}{extra}")
    return 0


def _cmd_show(args):
    import os

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import io, plot
    p = io.load(args.file, index=args.index)
    fig, ax = plt.subplots(figsize=(7, 7))
    plot.draw_packing(p, ax, contacts=args.contacts, forces=args.forces, color=args.color,
                      colorbar=args.color != "size")
    out = args.output or os.path.splitext(args.file)[0] + f"-{args.index}.png"
    fig.savefig(out, dpi=args.dpi, bbox_inches="tight")
    print(f"wrote {out}")
    return 0


def _cmd_export(args):
    import os

    from . import io
    from .interop import save_gsd
    out = args.output or os.path.splitext(args.file)[0] + ".gsd"
    packings = io.load(args.file)
    try:
        save_gsd(out, packings, forces=args.forces)
    except ImportError as e:
        print(f"pyjam: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({len(packings)} frame(s))")
    return 0


def _cmd_random(args):
    from . import random_packing
    p = random_packing(args.shape, args.alpha, args.n, args.phi, args.seed)
    z, nr = p.contact_number()
    print(f"{p.shape} alpha={p.alpha} N={p.n} phi={p.packing_fraction():.6f} "
          f"V/N={p.energy_per_particle():.6e} z={z:.4f} rattlers={nr}")
    return 0


def build_parser():
    from . import __version__
    ap = argparse.ArgumentParser(prog="pyjam", description="Jammed packings of 2D ellipses, dimers and disks.")
    ap.add_argument("--version", action="version", version=f"pyjam {__version__}")
    sub = ap.add_subparsers(dest="cmd")
    j = sub.add_parser("jam", help="generate packings at jamming onset (default: 120 ellipses, alpha 1.5)")
    j.add_argument("--shape", default="ellipse", choices=["ellipse", "dimer", "disk"])
    j.add_argument("--alpha", type=float, default=None, help="aspect ratio (default 1.5; 1 for disks)")
    j.add_argument("-n", type=int, default=120)
    j.add_argument("--seed", type=int, default=0, help="seed of the first packing")
    j.add_argument("--count", type=int, default=1, help="number of packings (seeds seed, seed+1, ...)")
    j.add_argument("--vtol", type=float, default=1e-12, help="target band vtol <= V/N <= 2 vtol")
    j.add_argument("--method", default="fire", choices=["fire", "cg", "lbfgs"])
    j.add_argument("--accelerate", action="store_true", help="secant steps toward the band")
    j.add_argument("-o", "--output", help="HDF5 file to write")
    j.add_argument("--no-history", action="store_true", help="do not store the per-step protocol history")
    j.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    j.set_defaults(func=_cmd_jam)
    i = sub.add_parser("info", help="summarize a pyjam HDF5 file")
    i.add_argument("file")
    i.set_defaults(func=_cmd_info)
    s = sub.add_parser("show", help="draw a packing to scale")
    s.add_argument("file")
    s.add_argument("--index", type=int, default=0)
    s.add_argument("--contacts", action="store_true", help="draw the contact network")
    s.add_argument("--forces", action="store_true", help="draw force chains (line width proportional to the force)")
    s.add_argument("--color", default="size", choices=["size", "contacts", "orientation", "nematic"],
                   help="colour particles by size, contact number, orientation (theta mod pi) or nematic "
                        "alignment cos 2(theta - theta_0)")
    s.add_argument("--dpi", type=int, default=150)
    s.add_argument("-o", "--output")
    s.set_defaults(func=_cmd_show)
    e = sub.add_parser("export", help="write a pyjam HDF5 file as a GSD trajectory (HOOMD-blue, OVITO, freud), "
                                      "one frame per packing")
    e.add_argument("file")
    e.add_argument("-o", "--output", help="GSD file to write (default: FILE with the suffix .gsd)")
    e.add_argument("--forces", action="store_true", help="also write net force and torque per particle")
    e.set_defaults(func=_cmd_export)
    r = sub.add_parser("random", help="a random packing: print its energy, phi and z")
    r.add_argument("--shape", default="ellipse", choices=["ellipse", "dimer", "disk"])
    r.add_argument("--alpha", type=float, default=None, help="aspect ratio (default 1.5; 1 for disks)")
    r.add_argument("-n", type=int, default=120)
    r.add_argument("--phi", type=float, default=0.88)
    r.add_argument("--seed", type=int, default=0)
    r.set_defaults(func=_cmd_random)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:
        argv = ["jam"]
    args = ap.parse_args(argv)
    if getattr(args, "alpha", 0) is None:
        args.alpha = 1.0 if args.shape == "disk" else 1.5
    if args.cmd is None:
        ap.print_help()
        return 0
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as e:
        print(f"pyjam: error: {e}", file=sys.stderr)
        return 2
