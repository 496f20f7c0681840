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

import math
import re
import warnings

from .kinds import MAX_RUNGS, check_dphis, function_name, get_kind, resolve_params
from .task import Task

__all__ = ["parse_seeds", "parse_floats", "jam_tasks", "ladder_tasks", "compress_tasks", "shear_tasks",
           "shear_study_tasks", "call_tasks", "source_keys", "MAX_SEEDS", "MAX_VALUES"]

_RANGE = re.compile(r"^\s*(\d+)\s*-\s*(\d+)\s*$")
_INT = re.compile(r"^\s*(\d+)\s*$")

#: Most seeds one spec may give. A study has hundreds of seeds per point; a larger count is almost surely a
#: typo (``0-1000000000``), and the list of a billion seeds alone would fill the memory before anything ran.
MAX_SEEDS = 100_000
#: Most values of one :func:`parse_floats` spec (as many as the rungs of one ladder).
MAX_VALUES = MAX_RUNGS


def _too_many(count, spec):
    return ValueError(f"seeds: {spec!r} gives {count:,} seeds, more than MAX_SEEDS = {MAX_SEEDS:,} "
                      "(a typo? a study has hundreds of seeds per point)")


def _repeated(intervals) -> list:
    """The seeds that two of the inclusive intervals ``[(lo, hi), ...]`` share (at most 10)."""
    out: list[int] = []
    spans = sorted(intervals)
    reach = -1                                     # largest hi so far
    for lo, hi in spans:
        if lo <= reach:
            out.extend(range(lo, min(hi, reach) + 1)[:10 - len(out)])
            if len(out) >= 10:
                break
        reach = max(reach, hi)
    return sorted(set(out))


def parse_seeds(spec) -> list:
    """Seeds from a spec: ``"0-99"`` (inclusive), ``"0,3,7"``, ``"0-9,20-29"``, ``"5"``, or an iterable of ints.

    Raises ValueError (naming the bad part) for negative numbers, reversed
    ranges, junk, duplicates, and specs of more than :data:`MAX_SEEDS`
    seeds; a range is counted (and checked for overlaps) before it is
    expanded, so ``"0-1000000000"`` is refused at once. The result keeps
    the order given.
    """
    if isinstance(spec, int) and not isinstance(spec, bool):
        spec = [spec]
    if isinstance(spec, str):
        if not spec.strip():
            raise ValueError("seeds: empty spec (use e.g. '0-99' or '0,3,7')")
        intervals = []
        for part in spec.split(","):
            m = _RANGE.match(part) or _INT.match(part)
            if not m:
                raise ValueError(f"seeds: {part.strip()!r} is not a non-negative integer or a range like '0-99'")
            lo, hi = int(m[1]), int(m[m.re.groups])
            if hi < lo:
                raise ValueError(f"seeds: range {part.strip()!r} is reversed (use '{hi}-{lo}')")
            intervals.append((lo, hi))
        count = sum(hi - lo + 1 for lo, hi in intervals)
        if count > MAX_SEEDS:
            raise _too_many(count, spec)
        dup = _repeated(intervals)
        if dup:
            raise ValueError(f"seeds: repeated seed(s) {dup}")
        return [s for lo, hi in intervals for s in range(lo, hi + 1)]
    if hasattr(spec, "__len__") and len(spec) > MAX_SEEDS:
        raise _too_many(len(spec), f"{type(spec).__name__} of {len(spec):,}")
    out, seen, dup = [], set(), []
    for s in spec:
        if isinstance(s, bool) or not float(s).is_integer() or int(s) < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
        s = int(s)
        if s in seen:
            dup.append(s)
        seen.add(s)
        out.append(s)
        if len(out) > MAX_SEEDS:
            raise _too_many(f"more than {MAX_SEEDS:,}", "the seeds given")
    if not out:
        raise ValueError("seeds: no seeds given")
    if dup:
        raise ValueError(f"seeds: repeated seed(s) {sorted(set(dup))[:10]}")
    return out


def parse_floats(spec, name="values") -> list:
    """``"1.1,1.5,2"`` -> [1.1, 1.5, 2.0] (also ``"LO:HI:PER_DECADE"`` -> a log-spaced list).

    At most :data:`MAX_VALUES` values: ``1e-7:1e-1:1000000000`` is refused before anything is allocated.
    """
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
        if not (0 < lo < hi < math.inf) or per < 1:
            raise ValueError(f"{name}: need 0 < LO < HI and PER_DECADE >= 1, got {spec!r}")
        k = int(round(per * math.log10(hi / lo)))
        if k + 1 > MAX_VALUES:
            raise ValueError(f"{name}: {spec!r} gives {k + 1:,} values, more than MAX_VALUES = {MAX_VALUES:,}")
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
    if len(out) > MAX_VALUES:
        raise ValueError(f"{name}: {len(out):,} values, more than MAX_VALUES = {MAX_VALUES:,}")
    return out


def jam_tasks(shapes, alphas, n, seeds, *, vtol=None, **options) -> list:
    """Jam tasks for every shape x alpha x seed (``pyjam.jam(shape, alpha, n, seed, vtol, **options)``).

    ``shapes`` is a shape or a list (disks take only alpha = 1; alpha = 1 for
    an ellipse or a dimer is a different system, with a free rotation, and is
    kept). ``vtol``: None for :class:`pyjam.JamOptions`' default (1e-12);
    ``options`` are :func:`pyjam.jam` keywords. Every parameter is checked
    here, before anything runs, and the tasks hold them resolved
    (:func:`pyjam.ensemble.kinds.resolve_jam`: every option with its default),
    so that equal computations have equal keys however they were asked for.
    """
    shapes = [shapes] if isinstance(shapes, str) else list(shapes)
    alphas = [alphas] if isinstance(alphas, (int, float)) else list(alphas)
    seeds = parse_seeds(seeds)
    given = dict(options, **({} if vtol is None else {"vtol": vtol}))
    out = []
    for shape in shapes:
        for alpha in alphas:
            base = resolve_params("jam", {"shape": shape, "alpha": alpha, "n": n, "seed": seeds[0], **given})
            out += [Task("jam", dict(base, seed=seed)) for seed in seeds]
    if not out:
        raise ValueError("no jam tasks: give at least one shape and one alpha")
    return out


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

    ``options``: ``method``, ``ftol``, ``max_ratio``, ``max_steps``, ``resolution``, ``on_failure``,
    ``phi_j`` (the ladder), ``shear_modulus`` (a dict of :func:`pyjam.shear_modulus` options),
    ``keep_packings`` (store each rung's packing as ``rung_NNN``, to shear it later). Checked here and
    held resolved (:func:`pyjam.ensemble.kinds.resolve_ladder`).
    """
    params = resolve_params("ladder", {"dphis": dphis, **options})
    return [Task("ladder", params, key) for key in source_keys(sources)]


def compress_tasks(sources, dphis, **options) -> list:
    """One task per source and ``dphi``: the source compressed to phi_J + dphi (:func:`pyjam.compress`).

    This is a one-rung ladder task (``ladder_tasks(source, [dphi],
    keep_packings=True)``), so each compressed state comes straight from the
    onset, independent of which other dphis were asked for, and its G, z and
    pressure are stored with it; its packing is ``KEY/rung_000``. ``options``
    as :func:`ladder_tasks`.
    """
    dphis = check_dphis(dphis)
    params = [resolve_params("ladder", {**options, "dphis": [d], "keep_packings": True}) for d in dphis]
    keys = source_keys(sources)
    return [Task("ladder", p, key) for p in params for key in keys]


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


def shear_tasks(sources, *, dgamma=None, gamma_max=None, dphi=0.0, chunk_steps=100, **options) -> list:
    """One :func:`pyjam.shear_run` task per source (the whole :class:`pyjam.ShearRun` is stored).

    Parameters
    ----------
    sources : Tasks, keys (``"KEY"`` or ``"KEY/NAME"``) or a Store
        What to shear: a jam task's onset packing, a ladder / compress task's
        (last) rung, any stored packing.
    dgamma, gamma_max : float, optional
        Strain step and total strain (None: :class:`pyjam.shear.ShearOptions`' defaults, 1e-3 and 1).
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
        ``modulus``) and ``minimize_options`` (a dict of further :func:`pyjam.minimize`
        keywords, e.g. ``{"rule": "energy"}``; the old name ``minimize`` is accepted with a
        DeprecationWarning). Every parameter is checked here (:class:`pyjam.shear.ShearOptions`)
        and held resolved (:func:`pyjam.ensemble.kinds.resolve_shear`).
    """
    dphis = [dphi] if isinstance(dphi, (int, float)) else list(dphi)
    bad = [d for d in dphis if not (isinstance(d, (int, float)) and math.isfinite(d) and d >= 0)]
    if bad or not dphis:
        raise ValueError(f"dphi must be >= 0 (0: shear the sources as stored), got {dphi!r}")
    if "minimize" in options:
        warnings.warn("shear_tasks: 'minimize' is deprecated; use 'minimize_options'", DeprecationWarning,
                      stacklevel=2)
    given = dict(options, chunk_steps=chunk_steps, **{k: v for k, v in (("dgamma", dgamma), ("gamma_max", gamma_max))
                                                     if v is not None})
    params = resolve_params("shear", given)
    if isinstance(sources, Task) or isinstance(sources, str):
        sources = [sources]
    if not isinstance(sources, (list, tuple)):
        sources = source_keys(sources)
    compress_to = [d for d in dphis if d > 0]
    compress = {d: compress_tasks(list(sources), [d]) for d in compress_to}
    out = []
    for d in dphis:
        starts = compress[d] if d > 0 else list(sources)
        out += [Task("shear", params, _shear_source(s)) for s in starts]
    return [t for d in compress_to for t in compress[d]] + out


def shear_study_tasks(shapes, alphas, n, seeds, dphis, *, dgamma=None, gamma_max=None, love="dimer",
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
            out += jams + comp + shear_tasks(comp, dgamma=dgamma, gamma_max=gamma_max, love=with_love, **options)
    return out


def call_tasks(function, sources, kind="call", **kwargs) -> list:
    """One task per source: ``function(packing, **kwargs)`` (an importable function) -> dict of results."""
    get_kind(kind)
    params = resolve_params(kind, {"function": function_name(function), "kwargs": kwargs})
    return [Task(kind, params, key) for key in source_keys(sources)]
