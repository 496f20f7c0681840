"""Per-call time of energy + gradient: the installed core against another build, in one run.

Timings on a shared machine drift by tens of percent; a ratio of two builds
measured in alternating short samples does not. This loads a second build of
``pyjam._core`` (same facade signature, e.g. a variant built with
``meson setup /tmp/variant && ninja -C /tmp/variant``) next to the installed
one and times raw f2py ``energy_gradient`` calls of both on the same
configurations (a random one and a relaxed one per shape), alternating
samples and measuring process CPU time (insensitive to descheduling)::

    python benchmarks/compare_builds.py /tmp/variant/_core.cpython-311-x86_64-linux-gnu.so
    python benchmarks/compare_builds.py OTHER.so --n 480 --rounds 61 --shapes dimer

Prints, per shape and configuration, the median times and the median (and
quartiles) of the per-round ratio other / installed, and whether the two
builds give bit-identical energies and gradients.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import time
import types
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_core  # noqa: E402  (relax)
import pyjam  # noqa: E402

ALPHA = {"disk": 1.0, "dimer": 1.5, "ellipse": 1.5}


def load_core(path):
    """The f2py module of another build, under a private package name."""
    pkg = "pyjam_other_build"
    sys.modules.setdefault(pkg, types.ModuleType(pkg)).__path__ = []
    spec = importlib.util.spec_from_file_location(pkg + "._core", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.pyjam_api


def cpu_time_per_call(fn, inner):
    t0 = time.process_time()
    for _ in range(inner):
        fn()
    return (time.process_time() - t0) / inner


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", help="path of the other build's _core*.so")
    ap.add_argument("--n", type=int, default=480)
    ap.add_argument("--phi", type=float, default=0.88)
    ap.add_argument("--rounds", type=int, default=41)
    ap.add_argument("--shapes", default="disk,dimer,ellipse")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    other = load_core(args.other)
    print(f"installed: {pyjam._core.__file__}\nother:     {args.other}\n")
    for shape in args.shapes.split(","):
        for state in ("random", "relaxed"):
            p = pyjam.random_packing(shape, ALPHA[shape], args.n, args.phi, args.seed)
            rl = np.ones(args.n)
            q = np.ascontiguousarray(p.coordinates())
            m = p.model()
            if state == "relaxed":
                q, _ = bench_core.relax(m, q, rl, 300)
            mine, theirs = p.copy().model(), p.copy().model()
            mine.energy_gradient(q, rl)
            theirs.energy_gradient(q, rl)
            a = (*mine._args(q, rl), mine.stats)
            b = (*theirs._args(q, rl), theirs.stats)
            installed = lambda a=a: pyjam._core.pyjam_api.energy_gradient(*a)  # noqa: E731
            variant = lambda b=b: other.energy_gradient(*b)  # noqa: E731
            e0, g0, i0 = installed()
            e1, g1, i1 = variant()
            assert i0 == 0 and i1 == 0, (i0, i1)
            same = e0 == e1 and np.array_equal(g0, g1)
            inner = max(5, int(0.02 / cpu_time_per_call(installed, 20)))
            for _ in range(3):
                cpu_time_per_call(installed, inner)
                cpu_time_per_call(variant, inner)
            ti, tv, ratio = [], [], []
            for k in range(args.rounds):
                order = (installed, variant) if k % 2 else (variant, installed)
                t = {fn: cpu_time_per_call(fn, inner) for fn in order}
                ti.append(t[installed])
                tv.append(t[variant])
                ratio.append(t[variant] / t[installed])
            print(f"{shape:8s} {state:8s} N={args.n}: installed {np.median(ti) * 1e6:7.2f} us, other "
                  f"{np.median(tv) * 1e6:7.2f} us; other/installed median {np.median(ratio):.3f} "
                  f"[{np.percentile(ratio, 25):.3f}, {np.percentile(ratio, 75):.3f}]; "
                  f"{'bit-identical' if same else 'results differ'}", flush=True)


if __name__ == "__main__":
    main()
