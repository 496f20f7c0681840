"""The ``pyjam`` command line: ``jam``, ``ladder``, ``shear``, ``info``, ``show``, ``export``, ``random``.

``jam``, ``ladder`` and ``shear`` run tasks into a result store
(:mod:`pyjam.ensemble`): rerunning the same command resumes it. Results go
to stdout, progress to stderr (a bar on a terminal, plain lines otherwise,
nothing with ``-q``). Every task's parameters are checked before the first
one runs. Exit codes: 0 success, 1 some task failed (or the workers were
lost), 2 bad input, 130 interrupted (Ctrl-C), 141 broken pipe. ``pyjam``
alone prints the help.
"""
from __future__ import annotations

import argparse
import os
import re
import sys

SHAPES = ["ellipse", "dimer", "disk"]
#: A negative number, also in scientific notation (argparse's own rule misses ``-1e-3``: it takes it for an
#: option and refuses ``--dphi -1e-3`` unless written ``--dphi=-1e-3``).
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
#: Largest --dpi of ``pyjam show``: a 7-inch figure at 1000 dpi is 7000 x 7000 pixels (~200 MB to render).
MAX_DPI = 1000


# --------------------------------------------------------------------------------------------------
# Shared pieces
# --------------------------------------------------------------------------------------------------
def _positive_int(name):
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {v}")
        return v
    return parse


def _positive_seconds(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--dask-wait must be a number of seconds, got {text!r}") from None
    if not v >= 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"--dask-wait must be >= 0 (0: wait forever), got {text}")
    return v


def _add_executor_options(p):
    p.add_argument("--workers", type=_positive_int("--workers"), default=None,
                   help="worker processes, local or of --dask local (default: the usable cores)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="run on Dask: 'local' (a LocalCluster on this machine) or a scheduler address such as "
                        "tcp://host:8786 (needs pyjam[dask]; see docs/ensembles.md for SLURM)")
    p.add_argument("--dask-wait", type=_positive_seconds, default=600.0, metavar="SECONDS",
                   help="with --dask: give up after this long without any Dask worker (default 600; 0: wait "
                        "forever, e.g. for SLURM jobs still queued); finished tasks stay stored")
    p.add_argument("--serial", action="store_true", help="run in this process (debugging)")
    p.add_argument("--retry-failed", action="store_true", help="run again the tasks stored as failures")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output (results still on stdout)")


def _executor(args):
    if args.serial and (args.dask or args.workers):
        raise ValueError("--serial runs in this process: it takes neither --dask nor --workers")
    if args.dask and args.dask != "local" and args.workers:
        raise ValueError("--workers sizes local workers; a Dask scheduler at an address has its own")
    if args.serial:
        return "serial"
    if args.dask:
        return "local" if args.dask == "local" else args.dask
    return None


def _command_line():
    return " ".join(["pyjam"] + sys.argv[1:])


def _estimate(values, decimals):
    """``"mean +- sem"`` of the values (:func:`pyjam.figures.stats.mean_sem`), honest for one value or none:
    ``"0.838232 (one packing: no error bar)"``, ``"- (none)"``."""
    from .figures.stats import mean_sem
    m, sem, _, count = mean_sem(values)
    if count == 0:
        return "- (none)"
    if count == 1:
        return f"{m:.{decimals}f} (one packing: no error bar)"
    return f"{m:.{decimals}f} +- {sem:.{decimals}f}"


def _columns(values, decimals, width, sem_width):
    """Mean and sem of the values as two table cells (``-`` where undefined: no value, or only one)."""
    from .figures.stats import mean_sem
    m, sem, _, count = mean_sem(values)
    return (f"{m:{width}.{decimals}f}" if count else f"{'-':>{width}s}",
            f"{sem:{sem_width}.{decimals}f}" if count > 1 else f"{'-':>{sem_width}s}")


def _run(tasks, store, args, label, format_result, fresh=False, history=False):
    from .ensemble import Progress, run
    progress = Progress(label, format_result=format_result, quiet=args.quiet)
    return run(tasks, store, executor=_executor(args), workers=args.workers, retry_failed=args.retry_failed,
               fresh=fresh, progress=progress, history=history, command=_command_line(),
               worker_timeout=args.dask_wait or None)


def _finish(summary, store):
    line = (f"{store}: {summary.done} task(s) run, {summary.skipped} already stored, {summary.failed} failed"
            + (f", {len(summary.blocked)} not run (source missing or failed)" if summary.blocked else "")
            + f" ({summary.wall_time:.1f} s)")
    print(line)
    return 0 if summary.failed == 0 and not summary.blocked else 1


# --------------------------------------------------------------------------------------------------
# pyjam jam
# --------------------------------------------------------------------------------------------------
def _jam_line(many_alphas):
    def fmt(task, result):
        p, v = task.params, result.outcome.values
        head = (f"alpha {p['alpha']:g} " if many_alphas else "") + f"seed {p['seed']}"
        if not v.get("phi_J"):
            return f"{head}: FAILED: {result.outcome.message}"
        ext = v.get("phi_J_extrapolated")
        wt = result.provenance.get("wall_time") or 0.0
        return (f"{head}: phi_J = {v['phi_J']:.7f}"
                + (f" (onset V->0: {ext:.8f})" if ext is not None else "")
                + f"  z_J = {v['z_J']:.4f}  rattlers = {v['n_rattlers']}  "
                f"N_c = {v['n_contacts']} (isostatic {v['n_contacts_iso']})  V/N = {v['v_per_n']:.3e}  "
                f"steps = {v['steps']}  evals = {v['evaluations']}  {wt:.1f}s"
                + ("" if result.ok else f"  NOT CONVERGED: {result.outcome.message}"))
    return fmt


def _jam_summary(store, keys):
    """Per (shape, alpha, N, protocol) of the given jam tasks: count, phi_J and z_J mean +- sem, failures."""
    from .ensemble import Store
    from .ensemble.kinds import jam_protocol
    groups = {}
    with Store(store) as s:
        for rec in s.records(kind="jam"):
            if rec.key in keys:
                groups.setdefault((rec.params["shape"], rec.params["alpha"], rec.params["n"],
                                   jam_protocol(rec.params)), []).append(rec)
    several = len({k[3] for k in groups}) > 1
    for (shape, alpha, n, protocol), recs in sorted(groups.items()):
        ok = [r for r in recs if r.ok]
        print(f"{shape} alpha={alpha:g} N={n}" + (f" ({protocol})" if several else "")
              + f": mean over {len(ok)}: phi_J = {_estimate([r.values.get('phi_J') for r in ok], 6)}  "
              f"z_J = {_estimate([r.values.get('z_J') for r in ok], 4)}"
              + (f"  ({len(recs) - len(ok)} failed)" if len(ok) < len(recs) else ""))


def _cmd_jam(args):
    from .io.atomic import check_writable_target
    from .ensemble import jam_tasks, parse_floats, parse_seeds
    alphas = parse_floats(args.alpha, "--alpha") if args.alpha is not None else \
        [1.0 if args.shape == "disk" else 1.5]
    if args.seeds is not None:
        if args.seed is not None or args.count is not None:
            raise ValueError("give either --seeds SPEC or --seed S [--count K], not both")
        seeds = parse_seeds(args.seeds)
    else:
        first = 0 if args.seed is None else args.seed
        if first < 0:
            raise ValueError(f"--seed must be >= 0, got {first}")
        seeds = parse_seeds(range(first, first + (1 if args.count is None else args.count)))
    options = {"method": args.method}
    if args.accelerate:
        options["accelerate"] = True
    tasks = jam_tasks(args.shape, alphas, args.n, seeds, vtol=args.vtol, **options)
    if args.output is None:
        span = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
        args.output = f"pyjam-{args.shape}-a{'_'.join(f'{a:g}' for a in alphas)}-N{args.n}-s{span}.h5"
    check_writable_target(args.output, "output")
    label = f"jam {args.shape} N={args.n}"
    summary = _run(tasks, args.output, args, label, _jam_line(len(alphas) > 1), fresh=args.fresh,
                   history=args.history)
    _jam_summary(args.output, {t.key for t in tasks})
    return _finish(summary, args.output)


# --------------------------------------------------------------------------------------------------
# pyjam ladder / pyjam shear: tasks on the jam packings of a store
# --------------------------------------------------------------------------------------------------
def _sources(args):
    from .ensemble import Store
    from .io import describe, file_kind
    if file_kind(args.store) != "store":
        raise ValueError(f"{args.store} is {describe(args.store)}, not a result store: make one with "
                         "`pyjam jam -o STORE`")
    match = {k: v for k, v in (("shape", args.shape), ("alpha", args.alpha), ("n", args.n)) if v is not None}
    with Store(args.store) as s:
        recs = list(s.records(kind="jam", status="ok", **match))
    labels = {r.key: f"{r.params['shape']} alpha={r.params['alpha']:g} N={r.params['n']} seed={r.params['seed']}"
              for r in recs}
    if not labels:
        raise ValueError(f"{args.store} holds no successful jam task" + (f" with {match}" if match else ""))
    return labels, {r.key: r.values["phi_J"] for r in recs}


def _check_room(phi_j, dphis, option):
    """phi_J + dphi must stay below 1 for every source (else each task would fail on its own, exit 1)."""
    key = max(phi_j, key=phi_j.get)
    top = phi_j[key] + max(dphis)
    if not top < 1.0:
        raise ValueError(f"{option}: phi_J + dphi = {top:.6g} for the densest source (phi_J = {phi_j[key]:.6f}): a "
                         "packing fraction stays below 1")


def _add_source_filters(p):
    p.add_argument("store", help="result store made by `pyjam jam`")
    p.add_argument("--shape", choices=SHAPES, help="only the packings of this shape")
    p.add_argument("--alpha", type=float, help="only the packings of this aspect ratio")
    p.add_argument("-n", type=int, help="only the packings of this number of particles")


def _cmd_ladder(args):
    from .ensemble import ladder_tasks, parse_floats
    dphis = parse_floats(args.dphis, "--dphis")
    opts = {"ftol": args.ftol}
    if args.method is not None:                 # else compression_ladder's default (FIRE); keys stay as before
        opts["method"] = args.method
    if args.keep_packings:
        opts["keep_packings"] = True
    labels, phi_j = _sources(args)
    tasks = ladder_tasks(list(labels), dphis, **opts)
    _check_room(phi_j, dphis, "--dphis")

    def fmt(task, result):
        v = result.outcome.values
        if "G" not in v:
            return f"ladder of {labels[task.source]}: FAILED: {result.outcome.message}"
        return (f"ladder of {labels[task.source]}: {len(v['G'])} rungs, G = {v['G'][0]:.4e} ... {v['G'][-1]:.4e}, "
                f"z = {v['z'][0]:.3f} ... {v['z'][-1]:.3f}" + (f"  ({result.outcome.message})"
                                                             if result.outcome.message else ""))
    return _finish(_run(tasks, args.store, args, "ladder", fmt), args.store)


def _cmd_shear(args):
    from .ensemble import parse_floats, shear_tasks
    dphis = parse_floats(args.dphi, "--dphi")
    labels, phi_j = _sources(args)
    opts = {"ftol": args.ftol}
    if args.method is not None:                      # else the shape's default (pyjam.policy.quasistatic_method)
        opts["method"] = args.method
    if args.love:
        opts["love"] = True
    if args.snapshot_every:
        opts["snapshot_every"] = args.snapshot_every
    tasks = shear_tasks(list(labels), dgamma=args.dgamma, gamma_max=args.gamma_max, dphi=dphis,
                        chunk_steps=args.chunk_steps, **opts)
    _check_room(phi_j, dphis, "--dphi")
    where = {}                                       # task key -> (jam label, dphi)
    for t in tasks:
        if t.kind == "ladder":
            where[t.key] = (labels[t.source], t.params["dphis"][0])
    for t in tasks:
        if t.kind == "shear":
            src = t.source.split("/")[0]
            where[t.key] = where.get(src, (labels.get(src, src), 0.0))

    def fmt(task, result):
        label, dphi = where[task.key]
        v = result.outcome.values
        if task.kind == "ladder":
            return None if result.ok else f"compression of {label} to dphi {dphi:g}: FAILED: {result.outcome.message}"
        head = f"shear of {label} at dphi {dphi:g}" + (" (the onset packing)" if dphi == 0 else "")
        if "steps" not in v:
            return f"{head}: FAILED: {result.outcome.message}"
        st = v["steps"]
        return (f"{head}: {v['n_done']} steps, G = {v['modulus']:.4e}, final sigma_xy = {st['sigma_xy'][-1]:.4e}, "
                f"f_r = {st['f_r'][-1]:.3f}, unjammed fraction {v['unjammed_fraction']:.2f}"
                + ("" if result.ok else f"  ({result.outcome.message})"))
    return _finish(_run(tasks, args.store, args, "shear", fmt), args.store)


# --------------------------------------------------------------------------------------------------
# pyjam info
# --------------------------------------------------------------------------------------------------
def _info_packings(path):
    from . import io
    packings = io.load(path)
    print(f"{path}: {len(packings)} packing(s)")
    for k, p in enumerate(packings):
        i = io.jam_info(p)
        extra = ""
        if "phi_J" in i:
            extra = (f" phi_J={i['phi_J']:.7f} z_J={i.get('z_J', float('nan')):.4f} "
                     f"rattlers={i.get('n_rattlers')} seed={i.get('seed')} converged={i.get('converged')}")
        print(f"  [{k}] {p.shape} alpha={p.alpha:g} N={p.n} L={p.box:.6f} strain={p.strain:g} "
              f"phi={p.packing_fraction():.7f}{extra}")
    return 0


def _info_store(path, list_tasks=False):
    from .ensemble import Store
    from .ensemble.kinds import jam_protocol
    with Store(path) as s:
        recs = list(s.records())
        damaged = s.damaged
    kinds = {}
    for r in recs:
        kinds.setdefault(r.kind, []).append(r)
    n_failed = sum(r.status == "failed" for r in recs)
    n_partial = sum(r.partial for r in recs)
    print(f"{path}: result store, {len(recs)} task(s)" + ", ".join([""] + [f"{k} {len(v)}" for k, v in
                                                                         sorted(kinds.items())])
          + f"; {n_failed} failed" + (f"; {n_partial} unfinished (checkpointed)" if n_partial else "")
          + (f"; {len(damaged)} damaged" if damaged else ""))
    jams = {}
    for r in kinds.get("jam", []):
        jams.setdefault((r.params["shape"], r.params["alpha"], r.params["n"], jam_protocol(r.params)), []).append(r)
    if jams:
        print(f"  {'shape':8s} {'alpha':>6s} {'N':>5s} {'ok':>5s} {'failed':>6s} {'phi_J':>10s} {'+- sem':>9s} "
              f"{'z_J':>7s} {'+- sem':>7s}  protocol")
    for (shape, alpha, n, protocol), rs in sorted(jams.items()):    # other jam parameters: separate rows
        ok = [r for r in rs if r.ok]
        phi, phi_e = _columns([r.values.get("phi_J") for r in ok], 6, 10, 9)
        z, z_e = _columns([r.values.get("z_J") for r in ok], 4, 7, 7)
        print(f"  {shape:8s} {alpha:6g} {n:5d} {len(ok):5d} {len(rs) - len(ok):6d} {phi} {phi_e} {z} {z_e}  "
              f"{protocol}")
    for kind in sorted(k for k in kinds if k != "jam"):
        rs = kinds[kind]
        part = [r for r in rs if r.partial]
        print(f"  {kind}: {sum(r.ok for r in rs)} ok, {sum(r.status == 'failed' for r in rs)} failed"
              + (f", {len(part)} unfinished" + (f" ({sum(r.values.get('n_done', 0) for r in part)} of "
                                                f"{sum(r.values.get('n_planned', 0) for r in part)} steps done)"
                                                if kind == "shear" else "") if part else ""))
    failed = [r for r in recs if r.status == "failed"]
    if failed:
        print(f"  failures ({len(failed)}):")
        for r in failed[:20]:
            print(f"    {r.key} {r.task.label()}: {r.message}")
        if len(failed) > 20:
            print(f"    ... and {len(failed) - 20} more (pyjam info --tasks)")
    for key, why in sorted(damaged.items()):
        print(f"  damaged: {key}: {why}")
    if list_tasks:
        for r in recs:
            wt = r.provenance.get("wall_time")
            print(f"  {r.key} {r.status:6s} {r.task.label()}" + (f" {wt:.1f}s" if wt else ""))
    return 0


def _info_shear_run(path):
    from .shear import ShearRun
    run = ShearRun.load(path)
    prm, st = run.params, run.steps
    print(f"{path}: shear run, {run.shape} alpha={run.alpha:g} N={run.n}, dphi={run.dphi:.3g} "
          f"(phi={run.phi:.7f}, phi_J={run.phi_j:.7f}), {run.n_done} of {prm['n_planned']} steps of "
          f"dgamma={prm['dgamma']:g}" + ("" if run.complete else " (unfinished: resume with shear_run(resume=...))"))
    print(f"  method={prm['method']} ftol={prm['ftol']:g}  G={run.modulus:.4e}  final gamma={st['gamma'][-1]:.4f} "
          f"sigma_xy={st['sigma_xy'][-1]:.4e}  unjammed fraction {run.unjammed_fraction:.2f}, "
          f"{int((~st['converged']).sum())} unconverged, pyjam {run.pyjam_version}")
    return 0


def _info_gsd(path):
    from .io import load_gsd
    frames = load_gsd(path)
    kinds = sorted({f"{p.shape} alpha={p.alpha:g} N={p.n}" for p in frames})
    print(f"{path}: GSD file, {len(frames)} frame(s): " + ", ".join(kinds))
    return 0


def _cmd_info(args):
    from .io import file_kind
    kind = file_kind(args.file)
    if kind == "store":
        return _info_store(args.file, args.tasks)
    if kind == "shear-run":
        return _info_shear_run(args.file)
    if kind == "gsd":
        return _info_gsd(args.file)
    return _info_packings(args.file)


# --------------------------------------------------------------------------------------------------
# pyjam show / random
# --------------------------------------------------------------------------------------------------
def _show_target(args):
    """The file ``pyjam show`` writes: ``-o`` (``.png`` added when it has no suffix, as matplotlib does; a
    directory is refused) or ``FILE-INDEX.png``."""
    out = args.output or os.path.splitext(args.file)[0] + f"-{args.index}.png"
    if os.path.isdir(out):
        raise ValueError(f"-o {out} is a directory: give a file name, e.g. {os.path.join(out, 'packing.png')}")
    if not os.path.splitext(out)[1]:
        out += ".png"
    return out


def _cmd_show(args):
    if not 1 <= args.dpi <= MAX_DPI:
        raise ValueError(f"--dpi must be between 1 and {MAX_DPI} (a 7-inch figure at {MAX_DPI} dpi is "
                         f"{7 * MAX_DPI} x {7 * MAX_DPI} pixels), got {args.dpi}")
    out = _show_target(args)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import io, plot
    p = io.load(args.file, index=args.index)
    fig, ax = plt.subplots(figsize=(7, 7))
    plot.draw_packing(p, ax, contacts=args.contacts, forces=args.forces, color=args.color,
                      colorbar=args.color != "size")
    try:
        fig.savefig(out, dpi=args.dpi, bbox_inches="tight")
    finally:
        plt.close(fig)
    print(f"wrote {out}")
    return 0


def _cmd_export(args):
    import os

    from . import io
    from .io import save_gsd
    out = args.output or os.path.splitext(args.file)[0] + ".gsd"
    if os.path.exists(out) and os.path.exists(args.file) and os.path.samefile(out, args.file):
        raise ValueError(f"the output {out} is the input file {args.file}: choose another -o")
    io.check_replaceable(out, "gsd", what="output", hint="remove it yourself")     # before any reading
    selecting = any(v is not None for v in (args.kind, args.packing, args.task, args.shape, args.alpha, args.n,
                                            args.seeds))
    if io.file_kind(args.file) == "store":
        from .ensemble import Store, parse_seeds
        seeds = parse_seeds(args.seeds) if args.seeds is not None else None
        with Store(args.file) as st:
            frames, _ = st.select_packings(kind=args.kind or "jam", packing=args.packing, task=args.task,
                                           shape=args.shape, alpha=args.alpha, n=args.n, seeds=seeds)
    elif selecting:
        raise ValueError(f"{args.file} is a packing file: --kind, --packing, --task, --shape, --alpha, -n and "
                         "--seeds select from a result store")
    else:
        frames = io.load(args.file)
    try:
        save_gsd(out, frames, forces=args.forces)
    except ImportError as e:
        print(f"pyjam: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({len(frames)} frame(s))")
    return 0


def _cmd_random(args):
    from . import random_packing
    p = random_packing(args.shape, args.alpha, args.n, args.phi, args.seed)
    z, nr = p.contact_number()
    print(f"{p.shape} alpha={p.alpha} N={p.n} phi={p.packing_fraction():.6f} "
          f"V/N={p.energy_per_particle():.6e} z={z:.4f} rattlers={nr}")
    return 0


# --------------------------------------------------------------------------------------------------
# The parser
# --------------------------------------------------------------------------------------------------
def build_parser():
    from . import __version__
    ap = argparse.ArgumentParser(prog="pyjam", description="Jammed packings of 2D ellipses, dimers and disks.")
    ap.add_argument("--version", action="version", version=f"pyjam {__version__}")
    sub = ap.add_subparsers(dest="cmd")
    j = sub.add_parser("jam", help="packings at jamming onset into a result store (default: 120 ellipses, "
                                   "alpha 1.5); rerun to resume")
    j.add_argument("--shape", default="ellipse", choices=SHAPES)
    j.add_argument("--alpha", default=None, help="aspect ratio(s), comma-separated (default 1.5; 1 for disks)")
    j.add_argument("-n", type=int, default=120, help="number of particles (divisible by 3; default 120)")
    j.add_argument("--seeds", metavar="SPEC", help="seeds: a range '0-99', a list '0,3,7' or both '0-9,20'")
    j.add_argument("--seed", type=int, default=None, help="seed of the first packing (default 0)")
    j.add_argument("--count", type=_positive_int("--count"), default=None,
                   help="number of packings (seeds seed, seed+1, ...; default 1)")
    j.add_argument("--vtol", type=float, default=1e-12, help="target band vtol <= V/N <= 2 vtol")
    j.add_argument("--method", default="fire", choices=["fire", "newton", "cg", "lbfgs"],
                   help="relaxation method of the protocol (default fire)")
    j.add_argument("--accelerate", action="store_true", help="secant steps toward the band")
    j.add_argument("-o", "--output", help="result store to write or resume (default pyjam-SHAPE-aALPHA-NN-sSEEDS.h5)")
    j.add_argument("--fresh", action="store_true", help="discard an existing store of that name and start afresh")
    hist = j.add_mutually_exclusive_group()
    hist.add_argument("--history", action="store_true",
                      help="also store the per-step protocol history (~150 kB per packing)")
    hist.add_argument("--no-history", action="store_true", help="do not store it (the default)")
    _add_executor_options(j)
    j.set_defaults(func=_cmd_jam)
    la = sub.add_parser("ladder", help="compress the jam packings of a store through dphis: G, z, p per rung")
    _add_source_filters(la)
    la.add_argument("--dphis", default="1e-7:1e-1:4",
                    help="compressions phi - phi_J: a list '1e-6,1e-4' or LO:HI:PER_DECADE (default 1e-7:1e-1:4)")
    la.add_argument("--ftol", type=float, default=1e-13, help="force tolerance of each relaxation")
    la.add_argument("--method", default=None, choices=["fire", "newton", "cg", "lbfgs"],
                    help="relaxation of each rung (default: compression_ladder's, fire; newton follows the "
                         "quasistatic branch with predictor-corrector steps, docs/newton.md)")
    la.add_argument("--keep-packings", action="store_true", help="store every rung's packing (for shearing)")
    _add_executor_options(la)
    la.set_defaults(func=_cmd_ladder)
    sh = sub.add_parser("shear", help="quasistatic shear runs (pyjam.shear_run) of the jam packings of a store, "
                                      "first compressed to phi_J + dphi; resumable chunk by chunk")
    _add_source_filters(sh)
    sh.add_argument("--dphi", default="0",
                    help="compression(s) phi - phi_J before shearing, comma-separated (default 0: shear the onset "
                         "packings as stored, at phi_J; the paper shears at 1e-1,1e-2,1e-3)")
    sh.add_argument("--dgamma", type=float, default=1e-3, help="strain step (default 1e-3)")
    sh.add_argument("--gamma-max", type=float, default=1.0, help="total strain (default 1)")
    sh.add_argument("--ftol", type=float, default=1e-13, help="force tolerance of each relaxation")
    sh.add_argument("--method", default=None,
                    help="relaxation method of pyjam.minimize (default: the shape's, "
                         "pyjam.policy.quasistatic_method: newton for ellipses, fire for dimers and disks)")
    sh.add_argument("--love", action="store_true", help="also record the Love stress")
    sh.add_argument("--snapshot-every", type=_positive_int("--snapshot-every"), default=None,
                    help="keep every k-th relaxed configuration (for `pyjam export --task KEY`)")
    sh.add_argument("--chunk-steps", type=_positive_int("--chunk-steps"), default=100,
                    help="strain steps between two stored checkpoints of a run (default 100; part of the task key)")
    _add_executor_options(sh)
    sh.set_defaults(func=_cmd_shear)
    i = sub.add_parser("info", help="summarize a pyjam file or result store")
    i.add_argument("file")
    i.add_argument("--tasks", action="store_true", help="list every task of a store")
    i.set_defaults(func=_cmd_info)
    s = sub.add_parser("show", help="draw a packing to scale")
    s.add_argument("file")
    s.add_argument("--index", type=int, default=0,
                   help="which packing of the file to draw (default 0, the first; `pyjam info FILE` lists them)")
    s.add_argument("--contacts", action="store_true", help="draw the contact network")
    s.add_argument("--forces", action="store_true", help="draw force chains (line width proportional to the force)")
    s.add_argument("--color", default="size", choices=["size", "contacts", "orientation", "nematic"],
                   help="colour particles by size, contact number, orientation (theta mod pi) or nematic "
                        "alignment cos 2(theta - theta_0)")
    s.add_argument("--dpi", type=int, default=150, help=f"resolution (default 150; at most {MAX_DPI})")
    s.add_argument("-o", "--output", help="PNG (or PDF, SVG, by suffix) to write (default FILE-INDEX.png; no "
                                          "suffix: .png is added)")
    s.set_defaults(func=_cmd_show)
    e = sub.add_parser("export", help="write a pyjam HDF5 file or result store as a GSD trajectory (HOOMD-blue, "
                                      "OVITO, freud), one frame per packing",
                       description="One frame per packing. A packing file: every packing in it. A result store: "
                                   "by default the onset packings of its successful jam tasks, ordered by shape, "
                                   "alpha, N, seed; the options below select others (docs/ensembles.md).")
    e.add_argument("file", help="a packing file (pyjam.save) or a result store (pyjam jam -o)")
    e.add_argument("-o", "--output", help="GSD file to write (default: FILE with the suffix .gsd)")
    e.add_argument("--forces", action="store_true", help="also write net force and torque per particle")
    e.add_argument("--kind", help="store: tasks of this kind (jam: onset packings [default]; ladder: every kept "
                                  "rung; shear: the final states)")
    e.add_argument("--packing", help="store: this named packing of each task (e.g. start, final, rung_003)")
    e.add_argument("--task", help="store: one task by key (a shear task with snapshots: its trajectory)")
    e.add_argument("--shape", choices=SHAPES, help="store: only packings of this shape")
    e.add_argument("--alpha", type=float, help="store: only this aspect ratio")
    e.add_argument("-n", type=int, help="store: only this number of particles")
    e.add_argument("--seeds", metavar="SPEC", help="store: only these seeds ('0-9', '0,3,7')")
    e.set_defaults(func=_cmd_export)
    r = sub.add_parser("random", help="a random packing: print its energy, phi and z")
    r.add_argument("--shape", default="ellipse", choices=SHAPES)
    r.add_argument("--alpha", type=float, default=None, help="aspect ratio (default 1.5; 1 for disks)")
    r.add_argument("-n", type=int, default=120, help="number of particles (divisible by 3; default 120)")
    r.add_argument("--phi", type=float, default=0.88)
    r.add_argument("--seed", type=int, default=0)
    r.set_defaults(func=_cmd_random)
    for parser in (ap, *sub.choices.values()):
        parser._negative_number_matcher = _NEGATIVE_NUMBER        # --dphi -1e-3 is a value, not an option
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = ap.parse_args(argv)
    if args.cmd is None:                 # bare `pyjam`: say what there is (it used to run a default jam)
        ap.print_help()
        return 0
    if args.cmd == "random" and args.alpha is None:
        args.alpha = 1.0 if args.shape == "disk" else 1.5
    from .ensemble import ExecutorError, StoreLockedError
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, StoreLockedError) as e:
        print(f"pyjam: error: {e}", file=sys.stderr)
        return 2
    except ExecutorError as e:           # the workers died or left: what finished is stored
        print(f"pyjam: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        out = getattr(args, "output", None) or getattr(args, "store", None)
        print("\npyjam: interrupted" + (f"; finished tasks are in {out}: rerun the same command to resume"
                                        if out else ""), file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`pyjam info F | head -1`): stop quietly, as other tools do
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):
            pass
        return 141
    except OSError as e:                   # e.g. a full disk (a store says what is kept and how to resume)
        print(f"pyjam: error: {e}", file=sys.stderr)
        return 1
