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

``jam``     ``pyjam.jam(shape, alpha, n, seed, **options)`` -> the onset packing and its record.
``ladder``  compress the source through ``dphis`` (:func:`pyjam.compression_ladder`); per rung G
            (:func:`pyjam.shear_modulus`, options ``shear_modulus={...}``), z, pressure, stress, energy,
            rattlers, the jammed and converged flags (optionally the packings).
``shear``   quasistatic shear of the source (optionally first compressed by ``dphi``); per step
            the :class:`pyjam.ShearRecord` fields.
``call``    any importable function ``f(packing, **kwargs) -> dict`` of scalars, arrays, strings,
            nested dicts or packings.

Register more with :func:`register_kind` (the function must be importable by
the workers: a module-level function, not a lambda).
"""
from __future__ import annotations

import dataclasses
import importlib
import math

import numpy as np

__all__ = ["Outcome", "Kind", "register_kind", "get_kind", "KINDS", "jam_outcome", "JAM_VALUES",
           "resolve_function", "function_name"]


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
    """
    values: dict = dataclasses.field(default_factory=dict)
    packings: dict = dataclasses.field(default_factory=dict)
    ok: bool = True
    message: str = ""
    evaluations: int | None = None


@dataclasses.dataclass(frozen=True)
class Kind:
    """A registered task kind: its function and whether it needs a source packing."""
    name: str
    run: object
    needs_source: bool


KINDS: dict = {}


def register_kind(name: str, run, *, needs_source: bool = True, replace: bool = False) -> Kind:
    """Register ``run(params, source, report) -> Outcome`` as task kind ``name``."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"kind name must be an identifier, got {name!r}")
    if not callable(run):
        raise ValueError(f"run must be callable, got {run!r}")
    if name in KINDS and not replace:
        raise ValueError(f"task kind {name!r} is already registered (pass replace=True to replace it)")
    KINDS[name] = Kind(name, run, bool(needs_source))
    return KINDS[name]


def get_kind(name: str) -> Kind:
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
    from ..response import compression_ladder, shear_modulus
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
# shear
# --------------------------------------------------------------------------------------------------
_SHEAR_FIELDS = ("gamma", "sigma_xy", "pressure", "energy_per_particle", "z", "f_r", "nematic", "converged",
                 "evaluations")


def run_shear(params, source, report):
    """Quasistatic shear of ``source`` (first compressed to phi_J + ``dphi`` when ``dphi > 0``)."""
    from ..response import compress, compression_ladder
    from ..shear import quasistatic_shear
    opts = dict(params)
    dphi = float(opts.pop("dphi", 0.0))
    keep_final = bool(opts.pop("keep_final", False))
    compress_opts = opts.pop("compress", {}) or {}
    p = source
    if dphi > 0:
        p = compress(source, dphi, **compress_opts)
        _, converged, message, _ = _rung_record(p)
        if not converged:
            return Outcome(ok=False, message=f"the compression to dphi = {dphi:g} before shearing failed: {message}")
    cols = {k: [] for k in _SHEAR_FIELDS}
    last = None
    n_steps = int(round(float(opts.get("gamma_max", 1.0)) / abs(float(opts.get("dgamma", 1e-3)))))
    for k, item in enumerate(quasistatic_shear(p, keep_packings=keep_final, **opts)):
        rec, last = item if keep_final else (item, None)
        for f in _SHEAR_FIELDS:
            cols[f].append(getattr(rec, f))
        if k % 50 == 0:
            report(f"step {k}/{n_steps} gamma {rec.gamma:.4f} sigma_xy {rec.sigma_xy:.3e}")
    values = {k: np.asarray(v) for k, v in cols.items()}
    values["phi"] = float(p.packing_fraction())
    values["options"] = resolved_options(quasistatic_shear, opts)
    if values["options"].get("method") is None:      # the shape's default (pyjam.newton.quasistatic_method)
        from ..newton import quasistatic_method
        values["options"]["method"] = quasistatic_method(p.shape)
    if dphi > 0:
        values["options"]["compress"] = resolved_options(compression_ladder, compress_opts)   # compress() calls it
    bad = np.flatnonzero(~values["converged"])
    ok = bad.size == 0
    msg = "" if ok else (f"{bad.size} of {values['converged'].size - 1} relaxations did not converge "
                         f"(first at gamma = {values['gamma'][bad[0]]:g})")
    return Outcome(values=values, packings={"final": last} if keep_final else {}, ok=ok, message=msg,
                   evaluations=int(values["evaluations"].sum()))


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
register_kind("shear", run_shear)
register_kind("call", run_call)
