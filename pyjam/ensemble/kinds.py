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
the workers: a module-level function, not a lambda). A *resumable* kind
(``register_kind(..., resumable=True)``) takes a fourth argument,
``checkpoint``: None, or ``{"values", "packings"}`` of the partial outcome it
returned last (``Outcome(partial=True)``), which the engine stores and hands
back until the kind returns a final outcome.
"""
from __future__ import annotations

import dataclasses
import importlib
import math

import numpy as np

__all__ = ["Outcome", "Kind", "register_kind", "get_kind", "KINDS", "jam_outcome", "JAM_VALUES",
           "resolve_function", "function_name", "shear_values", "shear_run_of", "SHEAR_RUN_PARAMS",
           "SHEAR_TASK_PARAMS", "SHEAR_SCALARS"]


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
    """A registered task kind: its function, whether it needs a source packing, whether it resumes."""
    name: str
    run: object
    needs_source: bool
    resumable: bool = False


#: The registered task kinds by name (:func:`register_kind` adds to it).
KINDS: dict = {}


def register_kind(name: str, run, *, needs_source: bool = True, resumable: bool = False,
                  replace: bool = False) -> Kind:
    """Register ``run(params, source, report) -> Outcome`` as task kind ``name``.

    ``resumable=True``: ``run(params, source, report, checkpoint)`` may return
    partial outcomes (see the module docstring).
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"kind name must be an identifier, got {name!r}")
    if not callable(run):
        raise ValueError(f"run must be callable, got {run!r}")
    if name in KINDS and not replace:
        raise ValueError(f"task kind {name!r} is already registered (pass replace=True to replace it)")
    KINDS[name] = Kind(name, run, bool(needs_source), bool(resumable))
    return KINDS[name]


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


def resolved_options(func, given: dict) -> dict:
    """``given`` completed with the defaults of ``func``'s keyword parameters (what the call really used)."""
    import inspect
    out = {}
    for name, p in inspect.signature(func).parameters.items():
        if p.default is not inspect.Parameter.empty and name not in ("progress", "keep_packings", "dphis",
                                                                      "return_details"):
            out[name] = p.default
    out.update(given)
    return out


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
#: Parameters of a shear task that are :func:`pyjam.shear_run` keywords.
SHEAR_RUN_PARAMS = ("dgamma", "gamma_max", "method", "ftol", "max_steps", "love", "rattler_threshold", "p_min",
                    "snapshot_every", "modulus")
#: Further parameters of a shear task: ``minimize`` (a dict of :func:`pyjam.minimize` keywords for every
#: relaxation, e.g. ``{"rule": "energy"}``) and ``chunk_steps`` (strain steps per stored checkpoint).
SHEAR_TASK_PARAMS = SHEAR_RUN_PARAMS + ("minimize", "chunk_steps")
#: Scalars of a stored shear run (besides ``steps``, ``snapshots`` and ``params_json``).
SHEAR_SCALARS = ("modulus", "phi", "phi_j", "dphi", "n_done", "n_planned", "complete", "unjammed_fraction",
                 "n_unconverged", "pyjam_version", "wall_time")


def shear_values(run) -> tuple:
    """``(values, packings)`` of a :class:`pyjam.ShearRun` as a shear task stores them.

    ``values``: ``steps`` (a dict of the per-step arrays), ``snapshots`` (if
    kept), ``params_json`` (the run's parameters as JSON text, authoritative),
    and the scalars :data:`SHEAR_SCALARS`; ``packings``: ``start`` and ``final``.
    :func:`shear_run_of` inverts it exactly.
    """
    import json
    values = {"steps": {k: np.array(v) for k, v in run.steps.items()},
              "params_json": json.dumps(run.params, sort_keys=True),
              "modulus": run.modulus, "phi": run.phi, "phi_j": run.phi_j, "dphi": run.dphi, "n_done": run.n_done,
              "n_planned": int(run.params["n_planned"]), "complete": bool(run.complete),
              "unjammed_fraction": run.unjammed_fraction,
              "n_unconverged": int(np.count_nonzero(~run.steps["converged"])),
              "pyjam_version": run.pyjam_version, "wall_time": float(np.sum(run.steps["wall_time"]))}
    if run.snapshots:
        values["snapshots"] = {k: np.array(v) for k, v in run.snapshots.items()}
    return values, {"start": run.start, "final": run.final}


def shear_run_of(values, packings):
    """The :class:`pyjam.ShearRun` of a stored shear task (its ``values`` and ``packings``: start, final)."""
    import json

    from ..shear.run import STEP_FIELDS, ShearRun
    try:
        params = json.loads(values["params_json"])
        steps = {k: np.asarray(v).astype(STEP_FIELDS[k][0], copy=False) for k, v in values["steps"].items()}
        snaps = values.get("snapshots")
        return ShearRun(params, packings["start"], packings["final"], steps, modulus=values["modulus"],
                        phi_j=values["phi_j"], pyjam_version=values["pyjam_version"],
                        snapshots={k: np.asarray(v) for k, v in snaps.items()} if snaps else None)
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
    from ..shear.run import shear_run
    opts = dict(params)
    chunk = opts.pop("chunk_steps", None)
    minimize_options = dict(opts.pop("minimize", None) or {})
    unknown = sorted(set(opts) - set(SHEAR_RUN_PARAMS))
    if unknown:
        raise ValueError(f"unknown shear task parameter(s) {unknown}; known: {sorted(SHEAR_TASK_PARAMS)}")

    def progress(k, n, row):
        if k % 25 == 0:
            report(f"step {k}/{n} gamma {row['gamma']:.4f} sigma_xy {row['sigma_xy']:.3e}")
    if checkpoint is None:
        run = shear_run(source, n_steps=chunk, progress=progress, **opts, **minimize_options)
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


register_kind("jam", run_jam, needs_source=False)
register_kind("ladder", run_ladder)
register_kind("shear", run_shear, resumable=True)
register_kind("call", run_call)
