"""Grids of tasks: jam over (shape, alpha, seed), ladder / shear / a function over stored packings.

A figure script is "define the grid, run it into a store, plot from the
store"::

    from pyjam import ensemble as ens
    jams = ens.jam_tasks(["ellipse", "dimer"], [1.1, 1.5, 2.0], n=480, seeds=range(100))
    ens.run(jams, "fig1.h5")
    ens.run(ens.ladder_tasks(jams, dphis=[1e-6, 1e-4, 1e-2]), "fig1.h5")

(A ladder task may also be run together with the jam task it starts from:
it waits for it.)
"""
from __future__ import annotations

import re

from .._validate import check_alpha, check_n, check_positive_scalar, check_shape
from .kinds import function_name, get_kind
from .task import Task

__all__ = ["parse_seeds", "parse_floats", "jam_tasks", "ladder_tasks", "compress_tasks", "shear_tasks",
           "shear_study_tasks", "call_tasks", "source_keys"]

_RANGE = re.compile(r"^\s*(\d+)\s*-\s*(\d+)\s*$")
_INT = re.compile(r"^\s*(\d+)\s*$")


def parse_seeds(spec) -> list:
    """Seeds from a spec: ``"0-99"`` (inclusive), ``"0,3,7"``, ``"0-9,20-29"``, ``"5"``, or an iterable of ints.

    Raises ValueError (naming the bad part) for negative numbers, reversed
    ranges, junk or duplicates; the result keeps the order given.
    """
    if isinstance(spec, int) and not isinstance(spec, bool):
        spec = [spec]
    if isinstance(spec, str):
        if not spec.strip():
            raise ValueError("seeds: empty spec (use e.g. '0-99' or '0,3,7')")
        out: list[int] = []
        for part in spec.split(","):
            m = _RANGE.match(part)
            if m:
                lo, hi = int(m[1]), int(m[2])
                if hi < lo:
                    raise ValueError(f"seeds: range {part.strip()!r} is reversed (use '{hi}-{lo}')")
                out.extend(range(lo, hi + 1))
                continue
            m = _INT.match(part)
            if not m:
                raise ValueError(f"seeds: {part.strip()!r} is not a non-negative integer or a range like '0-99'")
            out.append(int(m[1]))
    else:
        out = []
        for s in spec:
            if isinstance(s, bool) or not float(s).is_integer() or int(s) < 0:
                raise ValueError(f"seeds must be non-negative integers, got {s!r}")
            out.append(int(s))
    if not out:
        raise ValueError("seeds: no seeds given")
    dup = sorted({s for s in out if out.count(s) > 1})
    if dup:
        raise ValueError(f"seeds: repeated seed(s) {dup[:10]}")
    return out


def parse_floats(spec, name="values") -> list:
    """``"1.1,1.5,2"`` -> [1.1, 1.5, 2.0] (also ``"LO:HI:PER_DECADE"`` -> a log-spaced list)."""
    import math

    import numpy as np
    if not isinstance(spec, str):
        return [float(v) for v in spec]
    spec = spec.strip()
    if spec.count(":") == 2:
        lo, hi, per = spec.split(":")
        try:
            lo, hi, per = float(lo), float(hi), int(per)
        except ValueError:
            raise ValueError(f"{name}: {spec!r} is not LO:HI:PER_DECADE (e.g. 1e-7:1e-1:4)") from None
        if not (0 < lo < hi) or per < 1:
            raise ValueError(f"{name}: need 0 < LO < HI and PER_DECADE >= 1, got {spec!r}")
        k = int(round(per * math.log10(hi / lo)))
        return [float(v) for v in np.logspace(math.log10(lo), math.log10(hi), k + 1)]
    out = []
    for part in spec.split(","):
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"{name}: {part.strip()!r} is not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"{name}: {part.strip()!r} is not finite")
        out.append(v)
    if not out:
        raise ValueError(f"{name}: no values given")
    return out


def jam_tasks(shapes, alphas, n, seeds, *, vtol=1e-12, **options) -> list:
    """Jam tasks for every shape x alpha x seed (``pyjam.jam(shape, alpha, n, seed, vtol, **options)``).

    ``shapes`` is a shape or a list (disks take only alpha = 1; alpha = 1 for
    an ellipse or a dimer is a different system, with a free rotation, and is
    kept). Every parameter is checked here, before anything runs. ``options`` are :func:`pyjam.jam` keywords; they
    and ``vtol`` enter the task key (the stored packing records every option
    jam used, defaults included).
    """
    shapes = [shapes] if isinstance(shapes, str) else list(shapes)
    alphas = [alphas] if isinstance(alphas, (int, float)) else list(alphas)
    seeds = parse_seeds(seeds)
    n = check_n(n)
    vtol = check_positive_scalar("vtol", vtol)
    _check_jam_options(vtol, options)
    out = []
    for shape in shapes:
        shape = check_shape(shape)
        for alpha in alphas:
            alpha = check_alpha(shape, alpha)
            for seed in seeds:
                out.append(Task("jam", {"shape": shape, "alpha": alpha, "n": n, "seed": seed, "vtol": vtol,
                                        **options}))
    if not out:
        raise ValueError("no jam tasks: give at least one shape and one alpha")
    return out


def _check_jam_options(vtol, options):
    """Unknown option names and bad values fail here, not once per task on the workers."""
    from ..options import JamOptions
    from ..protocol import _OPTION_NAMES, _PACKING_OPTION_NAMES
    for k in options:
        if k in ("progress", "packing", "options", "sizes"):
            raise ValueError(f"jam option {k!r} cannot be a task parameter (give the options one by one)")
        if k not in _OPTION_NAMES | _PACKING_OPTION_NAMES:
            raise ValueError(f"unknown jam option {k!r}; known: {sorted(_OPTION_NAMES | _PACKING_OPTION_NAMES)}")
    JamOptions(vtol=vtol, **{k: v for k, v in options.items() if k in _OPTION_NAMES})    # checks every value


def source_keys(sources, kind="jam"):
    """Task keys from Tasks, keys, or a :class:`~pyjam.ensemble.Store` (its successful tasks of ``kind``)."""
    from .store import Store
    if isinstance(sources, Store):
        return [r.key for r in sources.records(kind=kind, status="ok")]
    out = []
    for s in sources:
        out.append(s.key if isinstance(s, Task) else str(s))
    return out


def ladder_tasks(sources, dphis, **options) -> list:
    """One ladder task per source: compress through ``dphis`` (:func:`pyjam.compression_ladder`).

    ``options``: ``method``, ``ftol``, ``max_ratio``, ``max_steps`` (the
    ladder), ``shear_modulus`` (a dict of :func:`pyjam.shear_modulus` options), ``keep_packings`` (store each
    rung's packing as ``rung_NNN``, to shear it later).
    """
    dphis = sorted(float(d) for d in dphis)
    if not dphis or dphis[0] <= 0:
        raise ValueError(f"dphis must be positive, got {dphis}")
    return [Task("ladder", {"dphis": dphis, **options}, key) for key in source_keys(sources)]


def compress_tasks(sources, dphis, **options) -> list:
    """One task per source and ``dphi``: the source compressed to phi_J + dphi (:func:`pyjam.compress`).

    This is a one-rung ladder task (``ladder_tasks(source, [dphi],
    keep_packings=True)``), so each compressed state comes straight from the
    onset, independent of which other dphis were asked for, and its G, z and
    pressure are stored with it; its packing is ``KEY/rung_000``. ``options``
    as :func:`ladder_tasks`.
    """
    dphis = [float(d) for d in ([dphis] if isinstance(dphis, (int, float)) else dphis)]
    if not dphis or min(dphis) <= 0:
        raise ValueError(f"dphis must be positive, got {dphis}")
    options = dict(options, keep_packings=True)
    return [Task("ladder", {"dphis": [d], **options}, key) for d in dphis for key in source_keys(sources)]


def _shear_source(s):
    """A shear task's source: a Task (a ladder task: its last rung), a key, or ``KEY/NAME``."""
    if isinstance(s, Task):
        if s.kind == "ladder":
            if not s.params.get("keep_packings"):
                raise ValueError("a ladder task shears from its rung packings: make it with keep_packings=True "
                                 "(or use compress_tasks)")
            return f"{s.key}/rung_{len(s.params['dphis']) - 1:03d}"
        return s.key
    return str(s)


def _check_shear_options(options):
    """Validate a shear task's parameters before any task runs (:class:`pyjam.shear.ShearOptions`)."""
    from ..shear.options import ShearOptions
    from .kinds import SHEAR_TASK_PARAMS
    unknown = sorted(set(options) - set(SHEAR_TASK_PARAMS))
    if unknown:
        raise ValueError(f"unknown shear option(s) {unknown}; known: {sorted(SHEAR_TASK_PARAMS)}")
    run_options = {k: v for k, v in options.items() if k not in ("minimize", "chunk_steps", "modulus")}
    ShearOptions(**run_options, minimize_options=options.get("minimize") or {})
    chunk = options.get("chunk_steps")
    if chunk is not None and (isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1):
        raise ValueError(f"chunk_steps must be a positive integer or None, got {chunk!r}")


def shear_tasks(sources, *, dgamma=1e-3, gamma_max=1.0, dphi=0.0, chunk_steps=100, **options) -> list:
    """One :func:`pyjam.shear_run` task per source (the whole :class:`pyjam.ShearRun` is stored).

    Parameters
    ----------
    sources : Tasks, keys (``"KEY"`` or ``"KEY/NAME"``) or a Store
        What to shear: a jam task's onset packing, a ladder / compress task's
        (last) rung, any stored packing.
    dgamma, gamma_max : float
        Strain step and total strain.
    dphi : float or list of float
        0: shear the sources as stored. > 0: compress each source to
        phi_J + dphi first; the returned list then holds those
        :func:`compress_tasks` too (before the shear tasks that wait for them).
    chunk_steps : int or None
        Strain steps per chunk: after each chunk the run so far is stored as
        the task's checkpoint, from which an interrupted run continues (bit
        for bit). Part of the task's key. None: one chunk.
    **options
        :func:`pyjam.shear_run` keywords (``method``, ``ftol``, ``max_steps``,
        ``love``, ``rattler_threshold``, ``p_min``, ``snapshot_every``,
        ``modulus``) and ``minimize`` (a dict of further :func:`pyjam.minimize`
        keywords, e.g. ``{"rule": "energy"}``).
    """
    dphis = [float(d) for d in ([dphi] if isinstance(dphi, (int, float)) else dphi)]
    if any(d < 0 for d in dphis):
        raise ValueError(f"dphi must be >= 0, got {dphi}")
    params = {"dgamma": float(dgamma), "gamma_max": float(gamma_max), "chunk_steps": chunk_steps, **options}
    _check_shear_options(params)
    if isinstance(sources, Task) or isinstance(sources, str):
        sources = [sources]
    if not isinstance(sources, (list, tuple)):
        sources = source_keys(sources)
    out, compress = [], []
    for d in dphis:
        starts = list(sources)
        if d > 0:
            c = compress_tasks(starts, [d])
            compress += c
            starts = c
        out += [Task("shear", params, _shear_source(s)) for s in starts]
    return compress + out


def shear_study_tasks(shapes, alphas, n, seeds, dphis, *, dgamma=1e-3, gamma_max=1.0, love="dimer",
                      compress=None, jam=None, **options) -> list:
    """The paper's shear study as one grid: jam -> compress to each phi_J + dphi -> shear.

    Parameters
    ----------
    shapes : str or list
        ``"ellipse"``, ``"dimer"``; ``alpha = 1`` is run once, as disks.
    alphas : list of float
    n : int or dict
        Particles; a dict ``{"ellipse": 480, "dimer": 240}`` per shape (disks take
        the ellipses' N, or ``n["disk"]``).
    seeds : seed spec (:func:`parse_seeds`)
    dphis : list of float
        Compressions phi - phi_J; each from the onset (:func:`compress_tasks`).
    dgamma, gamma_max, **options
        The shear runs (:func:`shear_tasks`).
    love : "dimer", bool
        Record the Love stress: for dimers only (default, Fig. 13), always or never.
    compress, jam : dict, optional
        Options of the compress (ladder) and jam tasks.

    Returns
    -------
    list of Task: the jam, compress and shear tasks (the engine runs each after its source).
    """
    from .._validate import check_shape
    shapes = [shapes] if isinstance(shapes, str) else list(shapes)
    alphas = [alphas] if isinstance(alphas, (int, float)) else list(alphas)
    out, seen = [], set()
    for shape in shapes:
        for alpha in alphas:
            s = "disk" if float(alpha) == 1.0 else check_shape(shape)
            if (s, float(alpha)) in seen:
                continue
            seen.add((s, float(alpha)))
            size = n.get(s, n.get("ellipse")) if isinstance(n, dict) else n
            jams = jam_tasks(s, [alpha], size, seeds, **(jam or {}))
            with_love = (s == "dimer") if love == "dimer" else bool(love)
            comp = compress_tasks(jams, dphis, **(compress or {}))
            # love only when asked, as `pyjam shear --love` does: the same runs have the same keys
            out += jams + comp + shear_tasks(comp, dgamma=dgamma, gamma_max=gamma_max,
                                             **({"love": True} if with_love else {}), **options)
    return out


def call_tasks(function, sources, kind="call", **kwargs) -> list:
    """One task per source: ``function(packing, **kwargs)`` (an importable function) -> dict of results."""
    get_kind(kind)
    name = function_name(function)
    return [Task(kind, {"function": name, "kwargs": kwargs}, key) for key in source_keys(sources)]
