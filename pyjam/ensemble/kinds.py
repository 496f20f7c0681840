"""Task kinds: what a task of each kind computes, as a function of its parameters.

A kind is a function ``run(params, source, report) -> Outcome``:

``params``
    the task's parameters (a JSON-able dict; its canonical form is hashed
    into the task key, so everything that changes the result must be here);
``source``
    the stored :class:`~pyjam.Packing` the task starts from (``None`` for
    kinds that start from nothing, such as ``jam``);
``report``
    ``report(text)`` shows progress of a long task (may be ignored).

It must depend on nothing else (no global state, no clock, no randomness
other than seeds in ``params``): then where it runs never changes its
result. Built in:

==========  ==========================================================================
``jam``     ``pyjam.jam(shape, alpha, n, seed, **options)`` -> the onset packing and its record.
``ladder``  compress the source through ``dphis`` (:func:`pyjam.compression_ladder`); per rung G
            (:func:`pyjam.shear_modulus`, options ``shear_modulus={...}``), z, pressure, stress, energy,
            rattlers, the jammed and converged flags (optionally the packings).
``shear``   :func:`pyjam.shear_run` of the source: the whole :class:`pyjam.ShearRun` (per-step
            arrays, G, phi - phi_J, start and final packings), in chunks of ``chunk_steps``
            steps, each stored as the task's checkpoint (resumable).
``call``    any importable function ``f(packing, **kwargs) -> dict`` of scalars, arrays, strings,
            nested dicts or packings.
==========  ==========================================================================

Register more with :func:`register_kind` (the function must be importable by
the workers: a module-level function, not a lambda).

Resolved parameters. Each built-in kind has a *resolver* (:func:`resolve_params`):
it validates a task's parameters (a bad value raises ``ValueError`` naming it,
before anything runs) and returns them *resolved*: every option the kind's
function takes, with its default filled in (``resolve_jam``: every
:class:`pyjam.JamOptions` field and the packing options; ``resolve_ladder``: every
:func:`pyjam.compression_ladder` and :func:`pyjam.shear_modulus` option;
``resolve_shear``: every :class:`pyjam.shear.ShearOptions` field, ``modulus`` and
``chunk_steps``). The grid functions (:mod:`pyjam.ensemble.grid`) make their tasks
from resolved parameters, so a task key names the whole computation: a jam task
given ``vtol=1e-12`` and one relying on the default are one task, and a
default that changes changes the key. Rules that depend on the source packing
stay as rules: a shear task's ``method=None`` (the shape's method) and
``p_min=None`` (100 ftol). A *resumable* kind
(``register_kind(..., resumable=True)``) takes a fourth argument,
``checkpoint``: None, or ``{"values", "packings"}`` of the partial outcome it
returned last (``Outcome(partial=True)``), which the engine stores and hands
back until the kind returns a final outcome.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
import json
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..energy import DEFAULT_SKIN
from ..geometry import DEFAULT_PW_MAXIT, DEFAULT_PW_TOL
from ..shear.options import NAMES as SHEAR_OPTION_NAMES
from ..shear.options import ShearOptions
from ..shear.run import ShearRun, shear_run

__all__ = ["Outcome", "Kind", "register_kind", "get_kind", "KINDS", "jam_outcome", "JAM_VALUES",
           "resolve_function", "function_name", "shear_values", "shear_run_of", "shear_summary",
           "shear_task_options", "SHEAR_RUN_PARAMS",
           "SHEAR_TASK_PARAMS", "SHEAR_SCALARS", "resolve_params", "resolve_jam", "resolve_ladder",
           "resolve_shear", "resolve_call", "jam_protocol", "JAM_PACKING_OPTIONS", "RENAMED_TASK_PARAMS",
           "check_dphis", "MAX_RUNGS", "resolved_options"]


@dataclasses.dataclass
class Outcome:
    """What a task produced.

    Attributes
    ----------
    values : dict
        JSON-able results: numbers, bools, strings, None, arrays (or lists of
        numbers), nested dicts.
    packings : dict of str -> Packing
        Named packings to store (``"packing"`` for the jam task's onset state).
    ok : bool
        False for a failure (a minimization that did not converge, an
        exception); ``message`` says why. Failures are stored and counted.
    message : str
    evaluations : int or None
        Energy/gradient evaluations spent (provenance).
    partial : bool
        Not finished (a resumable kind's checkpoint): stored with status
        ``"partial"`` and handed back to the kind, which continues from it.
    """
    values: dict = dataclasses.field(default_factory=dict)
    packings: dict = dataclasses.field(default_factory=dict)
    ok: bool = True
    message: str = ""
    evaluations: int | None = None
    partial: bool = False


@dataclasses.dataclass(frozen=True)
class Kind:
    """A registered task kind: its function, whether it needs a source packing, whether it resumes, and
    its resolver (``resolve(params) -> params``: validated, defaults filled; None: parameters as given)."""
    name: str
    run: Callable[..., Any]
    needs_source: bool
    resumable: bool = False
    resolve: Callable[[dict], Mapping[str, Any]] | None = None


#: The registered task kinds by name (:func:`register_kind` adds to it).
KINDS: dict = {}


def register_kind(name: str, run, *, needs_source: bool = True, resumable: bool = False, resolve=None,
                  replace: bool = False) -> Kind:
    """Register ``run(params, source, report) -> Outcome`` as task kind ``name``.

    ``resumable=True``: ``run(params, source, report, checkpoint)`` may return
    partial outcomes (see the module docstring). ``resolve``: optional
    ``resolve(params) -> params`` that validates a task's parameters (``ValueError``)
    and fills the defaults of the kind's function (:func:`resolve_params`).
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"kind name must be an identifier, got {name!r}")
    if not callable(run):
        raise ValueError(f"run must be callable, got {run!r}")
    if resolve is not None and not callable(resolve):
        raise ValueError(f"resolve must be callable or None, got {resolve!r}")
    if name in KINDS and not replace:
        raise ValueError(f"task kind {name!r} is already registered (pass replace=True to replace it)")
    KINDS[name] = Kind(name, run, bool(needs_source), bool(resumable), resolve)
    return KINDS[name]


def resolve_params(kind: str, params: dict) -> dict:
    """The parameters of a ``kind`` task validated and resolved by the kind's resolver (a copy).

    Raises ``ValueError`` (naming the parameter) for a bad value; a kind without
    a resolver returns the parameters as given. Old parameter names
    (:data:`RENAMED_TASK_PARAMS`) are accepted and renamed.
    """
    k = get_kind(kind)
    params = dict(params)
    for old, new in RENAMED_TASK_PARAMS.get(kind, {}).items():
        if old in params:
            if new in params:
                raise ValueError(f"{kind} task: give {new} only ({old} is its old name)")
            params[new] = params.pop(old)
    return dict(k.resolve(params)) if k.resolve is not None else params


#: Task parameters renamed since stores were first written: ``{kind: {old: new}}`` (read, never written).
RENAMED_TASK_PARAMS = {"shear": {"minimize": "minimize_options"}}


def get_kind(name: str) -> Kind:
    """The registered task kind ``name`` (``ValueError`` if there is none)."""
    try:
        return KINDS[name]
    except KeyError:
        raise ValueError(f"unknown task kind {name!r}; registered: {sorted(KINDS)}") from None


# --------------------------------------------------------------------------------------------------
# jam
# --------------------------------------------------------------------------------------------------
#: The scalars of a jam record kept as a jam task's values.
JAM_VALUES = ("phi_J", "phi_J_extrapolated", "z_J", "n_rattlers", "n_rotational_rattlers", "n_contacts",
              "n_contacts_iso", "v_per_n", "converged", "message", "steps", "evaluations", "bracket")


def jam_outcome(packing) -> dict:
    """The jam record of a packing as a dict: the ONE place the ensemble reads it.

    Delegates to :func:`pyjam.io.jam_info` (``packing.jam_result.to_dict()``).
    """
    from ..io import jam_info
    return jam_info(packing)


def run_jam(params, source, report):
    from ..protocol import jam
    opts = dict(params)
    shape, alpha, n, seed = opts.pop("shape"), opts.pop("alpha"), opts.pop("n"), opts.pop("seed")

    def progress(step, phi, vpn, dphi):
        report(f"step {step} phi {phi:.7f} V/N {vpn:.2e}")
    p = jam(shape, alpha, n, seed, progress=progress, **opts)
    rec = jam_outcome(p)
    values = {k: rec.get(k) for k in JAM_VALUES}
    return Outcome(values=values, packings={"packing": p}, ok=bool(rec.get("converged")),
                   message=str(rec.get("message", "")), evaluations=rec.get("evaluations"))


#: The options of the random packing a jam task starts from, with the defaults :class:`pyjam.Packing` uses.
JAM_PACKING_OPTIONS = {"pw_tol": DEFAULT_PW_TOL, "pw_maxit": DEFAULT_PW_MAXIT, "skin": DEFAULT_SKIN}
#: What a jam task's packing is (the other parameters are its protocol).
_JAM_SYSTEM = ("shape", "alpha", "n", "seed")
#: Protocol options :func:`jam_protocol` names even at their defaults.
_JAM_PROTOCOL_ALWAYS = ("method", "vtol")


def _check_fits_box(shape, alpha, n):
    """n particles of the 2:1 mixture must fit a periodic box above twice the longest particle at phi = 1."""
    from .. import shapes
    from ..packing import bidisperse_sizes
    mix = bidisperse_sizes(3)                                  # one small, one small, one large: a third of n
    with np.errstate(over="ignore"):                           # alpha = 1e308: inf, refused below
        area = n / 3 * float(np.sum(shapes.particle_area(shape, alpha, mix)))
        lmin = shapes.minimum_box_side(shape, alpha, mix)
    if not (math.isfinite(area) and math.isfinite(lmin * lmin)):
        raise ValueError(f"alpha = {alpha:g} is too large: the particles' area does not fit a float")
    if not area > lmin * lmin:
        need = 3 * math.ceil(lmin * lmin / (area / n) / 3 + 1e-9)
        raise ValueError(f"n = {n} is too small for a periodic box at jamming: even at phi = 1 the box side "
                         f"({math.sqrt(area):.4g}) would not exceed twice the longest particle ({lmin:.4g}); "
                         f"{shape}s of alpha {alpha:g} need n >= {need}")


def resolve_jam(params) -> dict:
    """A jam task's parameters validated and resolved: ``shape, alpha, n, seed``, every
    :class:`pyjam.JamOptions` field (``ftol`` as the threshold it resolves to, ``initial`` as the
    shape's, so ``ftol_factor`` is not kept) and the packing options :data:`JAM_PACKING_OPTIONS`.

    Refuses what :func:`pyjam.jam` would refuse once the task ran (a bad alpha, n too small for the
    box, an unknown option), naming the parameter. Tasks that differ only in their seed are resolved
    once (a grid of many seeds, a store's records).
    """
    from .._validate import check_seed
    from .task import canonical_json
    p = dict(params)
    if "seed" not in p:
        raise ValueError("jam task: missing parameter 'seed'")
    seed = check_seed(p.pop("seed"), allow_generator=False)
    try:
        text = canonical_json(p)
    except ValueError:                          # e.g. FireParams in minimize_options: resolved to dicts below
        return dict(_resolve_jam(p), seed=seed)
    return dict(json.loads(_resolve_jam_text(text)), seed=seed)


@functools.lru_cache(maxsize=256)
def _resolve_jam_text(text):
    """:func:`_resolve_jam` as JSON text, memoized (a pure function of its text)."""
    from .task import canonical_json
    return canonical_json(_resolve_jam(json.loads(text)))


def _resolve_jam(p):
    """:func:`resolve_jam` of parameters without the seed."""
    from .._validate import RENAMED_KEYWORDS, check_alpha, check_int, check_n, check_positive_scalar, \
        check_shape, renamed_keywords
    from ..energy import check_size
    from ..options import JamOptions
    p = dict(p)
    missing = [k for k in ("shape", "alpha", "n") if k not in p]
    if missing:
        raise ValueError(f"jam task: missing parameter(s) {', '.join(missing)}")
    shape = check_shape(p.pop("shape"))
    alpha = check_alpha(shape, p.pop("alpha"))
    n = check_n(p.pop("n"))
    check_size(shape, n)
    _check_fits_box(shape, alpha, n)
    for k in ("progress", "packing", "options", "sizes"):
        if k in p:
            raise ValueError(f"jam option {k!r} cannot be a task parameter (give the options one by one)")
    old = {k: p.pop(k) for k in list(p) if k in RENAMED_KEYWORDS}          # newton_tol -> pw_tol, ...
    if old:
        new = renamed_keywords("jam task", old, {v: p.get(v) for v in RENAMED_KEYWORDS.values()}, stacklevel=6)
        p.update({k: v for k, v in new.items() if v is not None})
    fields = {f.name for f in dataclasses.fields(JamOptions)}
    unknown = sorted(set(p) - fields - set(JAM_PACKING_OPTIONS))
    if unknown:
        raise ValueError(f"unknown jam option(s) {unknown}; known: {sorted(fields | set(JAM_PACKING_OPTIONS))}")
    opts = JamOptions(**{k: v for k, v in p.items() if k in fields})
    out = {"shape": shape, "alpha": alpha, "n": n, **opts.to_dict()}
    out["ftol"] = opts.resolved_ftol()
    del out["ftol_factor"]
    out["initial"] = opts.initial_for(shape)
    packing = {k: p.get(k, v) for k, v in JAM_PACKING_OPTIONS.items()}
    out["pw_tol"] = check_positive_scalar("pw_tol", packing["pw_tol"])
    out["pw_maxit"] = check_int("pw_maxit", packing["pw_maxit"], minimum=1)
    out["skin"] = check_positive_scalar("skin", packing["skin"])
    return out


def jam_protocol(params: dict) -> str:
    """The jam parameters other than shape, alpha, N and seed, as ``"method=fire vtol=1e-12"``.

    The parameters are resolved first (:func:`resolve_jam`; a store's old records, keyed by the
    parameters as given, are read the same way); ``method`` and ``vtol`` are always named, every
    other option only where it differs from its default. Jams that differ in these are different
    ensembles: summaries group by ``(shape, alpha, n, jam_protocol(params))`` and never average across.
    """
    try:
        p = resolve_jam(params)
        base = resolve_jam({k: p[k] for k in _JAM_SYSTEM + _JAM_PROTOCOL_ALWAYS})
    except ValueError:                      # not resolvable (a store of an older pyjam): as given
        p, base = dict(params), {}
    missing = object()
    return " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in sorted(p.items())
                    if k not in _JAM_SYSTEM and (k in _JAM_PROTOCOL_ALWAYS or base.get(k, missing) != v))


# --------------------------------------------------------------------------------------------------
# ladder
# --------------------------------------------------------------------------------------------------
def _rung_record(q):
    """(jammed, converged, message, evaluations) of a ladder rung: the one place that reads it."""
    cr = getattr(q, "compression_result", None)
    if cr is not None:
        return bool(cr.jammed), bool(cr.converged), str(cr.message), int(cr.evaluations)
    st = q.contact_statistics()
    return bool(st["n_contacts"] > 0 and q.pressure() > 0), True, "", 0


def resolved_options(func, given: dict, what="option") -> dict:
    """``given`` completed with the defaults of ``func``'s keyword parameters (what the call really used).

    An unknown name raises ``ValueError`` (``what``: how the message names it).
    """
    import inspect
    out = {}
    for name, p in inspect.signature(func).parameters.items():
        if p.default is not inspect.Parameter.empty and name not in ("progress", "keep_packings", "dphis",
                                                                      "return_details"):
            out[name] = p.default
    unknown = sorted(set(given) - set(out))
    if unknown:
        raise ValueError(f"unknown {what}(s) {unknown}; known: {sorted(out)}")
    out.update(given)
    return out


#: Most rungs of one ladder task (a ``LO:HI:PER`` typo such as ``1e-7:1e-1:1000000000`` is refused).
MAX_RUNGS = 10_000


def check_dphis(dphis, name="dphis") -> list:
    """Compressions phi - phi_J as a sorted list of floats: finite, in (0, 1), none repeated, at most
    :data:`MAX_RUNGS` (a packing fraction stays below 1, so phi_J + dphi < 1 needs dphi < 1)."""
    if isinstance(dphis, (int, float, np.integer, np.floating)):
        dphis = [dphis]
    try:
        out = sorted(float(d) for d in dphis)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of numbers, got {dphis!r}") from None
    if not out:
        raise ValueError(f"{name}: no values given")
    if len(out) > MAX_RUNGS:
        raise ValueError(f"{name}: {len(out)} values, more than MAX_RUNGS = {MAX_RUNGS}")
    bad = [d for d in out if not (math.isfinite(d) and 0 < d < 1)]
    if bad:
        raise ValueError(f"{name} must be in (0, 1) (phi - phi_J, and phi < 1), got {bad[0]!r}")
    rep = sorted({a for a, b in zip(out, out[1:]) if a == b})
    if rep:
        raise ValueError(f"{name}: repeated value(s) {rep[:10]}")
    return out


def _ladder_probe():
    """A small packing on which :func:`pyjam.compression_ladder` checks a ladder task's options."""
    from ..packing import random_packing
    return random_packing("disk", 1.0, 12, 0.5, 0)


def resolve_ladder(params) -> dict:
    """A ladder task's parameters validated and resolved: ``dphis`` (:func:`check_dphis`), every option of
    :func:`pyjam.compression_ladder` with its default, ``keep_packings``, and ``shear_modulus`` (every
    option of :func:`pyjam.shear_modulus` with its default).

    The option values are checked by ``compression_ladder`` itself, called on a small probe packing
    (it checks its arguments before it computes anything; the ladder it returns is not started).
    """
    from .._validate import check_bool, check_finite_scalar
    from ..compression import compression_ladder
    from ..hessian import shear_modulus
    p = dict(params)
    if "dphis" not in p:
        raise ValueError("ladder task: missing parameter 'dphis'")
    dphis = check_dphis(p.pop("dphis"))
    keep = check_bool("keep_packings", p.pop("keep_packings", False))
    g = p.pop("shear_modulus", None) or {}
    if not isinstance(g, dict):
        raise ValueError(f"shear_modulus must be a dict of pyjam.shear_modulus options, got {g!r}")
    opts = resolved_options(compression_ladder, p, "ladder option")
    g_opts = resolved_options(shear_modulus, g, "shear_modulus option")
    if opts["phi_j"] is not None:                  # the reference onset: checked here, not against the probe's phi
        phi_j = check_finite_scalar("phi_j", opts["phi_j"])
        if not 0 < phi_j < 1:
            raise ValueError(f"phi_j must be in (0, 1), got {phi_j!r}")
        opts["phi_j"] = phi_j
    compression_ladder(_ladder_probe(), [1e-3], **dict(opts, phi_j=None))
    return {"dphis": dphis, **opts, "keep_packings": keep, "shear_modulus": g_opts}


def run_ladder(params, source, report):
    """Compress ``source`` through ``params["dphis"]``; G, z, p, stress, energy per rung."""
    from ..compression import compression_ladder
    from ..hessian import shear_modulus
    opts = dict(params)
    dphis = opts.pop("dphis")
    keep = bool(opts.pop("keep_packings", False))
    g_opts = dict(opts.pop("shear_modulus", {}) or {})
    cols = {k: [] for k in ("dphi", "phi", "G", "z", "n_rattlers", "n_contacts", "pressure",
                            "energy_per_particle", "jammed", "converged", "evaluations")}
    stress, packings, problems = [], {}, []
    for k, (dphi, q) in enumerate(compression_ladder(source, dphis, **opts)):
        jammed, converged, message, evals = _rung_record(q)
        g = math.nan
        if jammed:
            try:
                g = float(shear_modulus(q, **g_opts))
            except ValueError:            # no contact network after all
                jammed = False
        st = q.contact_statistics()
        cols["dphi"].append(dphi)
        cols["phi"].append(q.packing_fraction())
        cols["G"].append(g)
        cols["z"].append(float(st["z"]))
        cols["n_rattlers"].append(int(st["n_rattlers"]))
        cols["n_contacts"].append(int(st["n_contacts"]))
        cols["pressure"].append(float(q.pressure()))
        cols["energy_per_particle"].append(float(q.energy_per_particle()))
        cols["jammed"].append(bool(jammed))
        cols["converged"].append(bool(converged))
        cols["evaluations"].append(evals)
        stress.append(np.asarray(q.stress(), dtype=float))
        if message:
            problems.append(message)
        if keep:
            packings[f"rung_{k:03d}"] = q
        report(f"rung {k + 1}/{len(dphis)} dphi {dphi:.1e} G {g:.3e}")
    values = {k: np.asarray(v) for k, v in cols.items()}
    values["stress"] = np.asarray(stress).reshape(-1, 2, 2)
    values["phi_J_reference"] = float(jam_outcome(source).get("phi_J", source.packing_fraction()))
    values["options"] = dict(resolved_options(compression_ladder, opts),
                             shear_modulus=resolved_options(shear_modulus, g_opts))
    ok = bool(values["converged"].all()) and len(values["dphi"]) == len(dphis)
    n_unjammed = int(np.sum(~values["jammed"] & values["converged"]))
    message = "; ".join(problems[:3]) if not ok else (f"{n_unjammed} rung(s) unjammed" if n_unjammed else "")
    return Outcome(values=values, packings=packings, ok=ok, message=message,
                   evaluations=int(values["evaluations"].sum()))


# --------------------------------------------------------------------------------------------------
# shear: pyjam.shear_run, chunked and resumable
# --------------------------------------------------------------------------------------------------
#: Parameters of a shear task that are :func:`pyjam.shear_run` keywords: the fields of
#: :class:`pyjam.ShearOptions` (:data:`pyjam.shear.options.NAMES`, the one list) and ``modulus``.
SHEAR_RUN_PARAMS = SHEAR_OPTION_NAMES + ("modulus",)
#: Every parameter of a shear task: :data:`SHEAR_RUN_PARAMS` and ``chunk_steps`` (strain steps per stored
#: checkpoint). ``minimize_options`` (a dict of :func:`pyjam.minimize` keywords for every relaxation, e.g.
#: ``{"rule": "energy"}``) was called ``minimize`` in stores before 2026-12, still read.
SHEAR_TASK_PARAMS = SHEAR_RUN_PARAMS + ("chunk_steps",)
#: Scalars of a stored shear run, ``values["summary"]`` (:meth:`pyjam.ShearRun.to_dict`'s ``summary/``).
SHEAR_SCALARS = ("modulus", "phi", "phi_j", "dphi", "n_done", "n_planned", "complete", "unjammed_fraction",
                 "n_unconverged", "wall_time", "pyjam_version")


def shear_task_options(params) -> tuple:
    """``(ShearOptions, modulus, chunk_steps)`` of a shear task's parameters, validated and resolved
    (:func:`resolve_shear`; ValueError names an unknown or bad parameter; the old name ``minimize`` is read)."""
    p = resolve_params("shear", params)
    chunk, modulus = p.pop("chunk_steps"), p.pop("modulus")
    return ShearOptions(**p), modulus, chunk


def _nested(flat) -> dict:
    out: dict[str, Any] = {}
    for key, v in flat.items():
        *groups, name = key.split("/")
        d = out
        for g in groups:
            d = d.setdefault(g, {})
        d[name] = v
    return out


def _flat(nested, prefix="") -> dict:
    out: dict[str, Any] = {}
    for k, v in nested.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}/"))
        else:
            out[f"{prefix}{k}"] = v
    return out


def shear_values(run) -> tuple:
    """``(values, packings)`` of a :class:`pyjam.ShearRun` as a shear task stores them.

    ``values``: :meth:`pyjam.ShearRun.to_dict` without the packings (``packings=False``), its
    ``"a/b"`` keys as nested dicts (``values["steps"]["sigma_xy"]``, ``values["summary"]["n_done"]``,
    ``values["params"]["json"]``): the run file's serialization, not another one. ``packings``:
    ``start`` and ``final``. :func:`shear_run_of` inverts it exactly.
    """
    return _nested(run.to_dict(packings=False)), {"start": run.start, "final": run.final}


def _legacy_dict(values) -> dict:
    """The :meth:`pyjam.ShearRun.to_dict` entries of a shear task stored before the store kept that dict
    (``steps``, ``snapshots``, ``params_json`` and the scalars at the top level)."""
    d = {f"steps/{k}": v for k, v in values["steps"].items()}
    d.update({f"snapshots/{k}": v for k, v in (values.get("snapshots") or {}).items()})
    d["params/json"] = values["params_json"]
    d.update({f"summary/{k}": values[k] for k in SHEAR_SCALARS if k in values})
    return d


def shear_summary(values) -> dict:
    """The scalars :data:`SHEAR_SCALARS` of a stored shear task's ``values`` (either layout)."""
    src = values["summary"] if isinstance(values.get("summary"), dict) else values
    return {k: src[k] for k in SHEAR_SCALARS if k in src}


def shear_run_of(values, packings):
    """The :class:`pyjam.ShearRun` of a stored shear task (its ``values`` and ``packings``: start, final):
    :meth:`pyjam.ShearRun.from_dict` of the values (also those stored by pyjam before the store kept
    the run's own dict)."""
    try:
        d = _legacy_dict(values) if "params_json" in values else _flat(values)
        return ShearRun.from_dict(d, start=packings["start"], final=packings["final"])
    except KeyError as e:
        raise ValueError(f"not a stored shear run: no {e.args[0]!r}") from None


def run_shear(params, source, report, checkpoint=None):
    """:func:`pyjam.shear_run` of ``source``, ``chunk_steps`` strain steps per call.

    Without ``checkpoint`` the run starts from ``source``; with one (the values
    and packings of this task's last stored chunk) it continues that run
    (``shear_run(resume=...)``), which gives the uninterrupted run bit for bit.
    An incomplete run comes back as a *partial* outcome (the engine stores it
    as the task's checkpoint and calls again); the complete run is ``ok``, or
    ``failed`` if any relaxation did not meet its rule (the run is stored
    either way).
    """
    options, modulus, chunk = shear_task_options(params)

    def progress(k, n, record):
        if k % 25 == 0:
            report(f"step {k}/{n} gamma {record.gamma:.4f} sigma_xy {record.sigma_xy:.3e}")
    if checkpoint is None:
        run = shear_run(source, options=options, modulus=modulus, n_steps=chunk, progress=progress)
    else:
        run = shear_run(resume=shear_run_of(checkpoint["values"], checkpoint["packings"]), n_steps=chunk,
                        progress=progress)
    values, packings = shear_values(run)
    evals = int(np.sum(run.steps["evaluations"]))
    if not run.complete:
        return Outcome(values=values, packings=packings, partial=True, evaluations=evals,
                       message=f"{run.n_done} of {run.params['n_planned']} steps")
    bad = np.flatnonzero(~run.steps["converged"])
    msg = "" if bad.size == 0 else (f"{bad.size} of {run.n_done} relaxations did not converge "
                                    f"(first at gamma = {run.steps['gamma'][bad[0]]:g})")
    return Outcome(values=values, packings=packings, ok=bad.size == 0, message=msg, evaluations=evals)


@functools.lru_cache(maxsize=16)
def _default_of(func, name):
    """The default of ``func``'s keyword parameter ``name``."""
    import inspect
    return inspect.signature(func).parameters[name].default


def resolve_shear(params) -> dict:
    """A shear task's parameters validated and resolved: every :class:`pyjam.shear.ShearOptions` field
    (``method=None`` and ``p_min=None`` stay the rules they name: the source's shape's method, 100 ftol),
    ``modulus`` (:func:`pyjam.shear_run`'s default) and ``chunk_steps`` (None: the whole run in one chunk).
    """
    from .._validate import check_bool, check_int
    p = dict(params)
    chunk = p.pop("chunk_steps", None)
    if chunk is not None:
        chunk = check_int("chunk_steps", chunk, minimum=1)
    modulus = check_bool("modulus", p.pop("modulus", _default_of(shear_run, "modulus")))
    unknown = sorted(set(p) - set(SHEAR_OPTION_NAMES))
    if unknown:
        raise ValueError(f"unknown shear option(s) {unknown}; known: {sorted(SHEAR_TASK_PARAMS)}")
    out = ShearOptions(**p).params()
    del out["n_planned"]                                      # derived from dgamma and gamma_max
    out.update(modulus=modulus, chunk_steps=chunk)
    return out


def resolve_call(params) -> dict:
    """A call task's parameters: ``function`` (an importable ``"module:qualname"``) and ``kwargs`` as given."""
    p = dict(params)
    unknown = sorted(set(p) - {"function", "kwargs"})
    if unknown or "function" not in p:
        raise ValueError(f"a call task has the parameters function and kwargs, got {sorted(params)}")
    resolve_function(p["function"])
    kwargs = p.get("kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"kwargs must be a dict, got {kwargs!r}")
    return {"function": p["function"], "kwargs": kwargs}


# --------------------------------------------------------------------------------------------------
# call: any importable function of a packing
# --------------------------------------------------------------------------------------------------
def function_name(func) -> str:
    """``"module:qualname"`` of an importable function (ValueError otherwise)."""
    if isinstance(func, str):
        resolve_function(func)
        return func
    mod, qual = getattr(func, "__module__", None), getattr(func, "__qualname__", None)
    if not mod or not qual or "<" in qual:
        raise ValueError(f"{func!r} is not an importable function (a lambda or a nested function?): "
                         "define it at module level so that worker processes can import it")
    name = f"{mod}:{qual}"
    if mod != "__main__" and resolve_function(name) is not func:
        raise ValueError(f"{name} does not resolve to {func!r}")
    return name


def resolve_function(name: str):
    """The object named ``"module:qualname"``."""
    if not isinstance(name, str) or ":" not in name:
        raise ValueError(f"function must be given as 'module:qualname', got {name!r}")
    mod, qual = name.split(":", 1)
    try:
        obj = importlib.import_module(mod)
        for part in qual.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"cannot import function {name!r}: {e}") from None
    if not callable(obj):
        raise ValueError(f"{name!r} is not callable")
    return obj


def run_call(params, source, report):
    """``f(source, **kwargs)`` for ``params = {"function": "module:qualname", "kwargs": {...}}``."""
    from ..packing import Packing
    f = resolve_function(params["function"])
    out = f(source, **dict(params.get("kwargs") or {}))
    if isinstance(out, Outcome):
        return out
    if not isinstance(out, dict):
        raise TypeError(f"{params['function']} returned {type(out).__name__}, expected a dict")
    values = {k: v for k, v in out.items() if not isinstance(v, Packing)}
    packings = {k: v for k, v in out.items() if isinstance(v, Packing)}
    return Outcome(values=values, packings=packings)


register_kind("jam", run_jam, needs_source=False, resolve=resolve_jam)
register_kind("ladder", run_ladder, resolve=resolve_ladder)
register_kind("shear", run_shear, resumable=True, resolve=resolve_shear)
register_kind("call", run_call, resolve=resolve_call)
