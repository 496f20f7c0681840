"""Energy minimization: FIRE (whole loop in Fortran), regularized Newton on the exact sparse
Hessian (:mod:`pyjam.newton`) and scipy's CG / L-BFGS.

All methods work on the flat vector of generalized coordinates
``q = (x_1, y_1, l_1 theta_1, x_2, ...)`` (disks: no angle). The rotational
coordinate is scaled by a length ``l_i`` per particle so that rotations and
translations have comparable stiffness: a torque arises from a lever of
order ``(a_i - b_i)/2`` (the monomer offset of a dimer, the eccentricity of
an ellipse), so the default ``rot_len="auto"`` uses
``l_i = max(a_i - b_i, 0.02 b_i) / 2``. Near-circular ellipses
(``alpha = 1.002``) then no longer have nearly free, badly conditioned
rotations (FIRE, N = 36, phi = 0.86: 504-759 steps against 13749 with the
raw angle). The floor matters as alpha -> 1: with ``l = (a - b)/2`` alone the
rotational coordinate becomes infinitely stiff at finite overlap and FIRE
stalls (alpha = 1.00001: no convergence in 10^5 steps); with the floor
alpha = 1 + 1e-7 converges in about 1.2e4 steps. ``rot_len=1`` gives the
raw angle.

Stopping rules
--------------
``rule="force"`` (default): converged when the largest generalized force,
``max_i max(|F_i|, |tau_i| / l_i)`` (units eps / b), is below ``ftol``.
``etol`` (optional, any rule): also stop, *successfully*, as soon as
``V/N < etol``: the minimum then lies below ``etol`` too, which is all the
jamming protocol needs to decide "unjammed".
``rule="energy"`` (Appendix C of Schreck, Xu and O'Hern, "A comparison of jamming
behavior in systems composed of dimer- and ellipse-shaped particles", for
fidelity; cg/lbfgs only): stop when ``V_{t-1}/N - V_t/N < de_tol`` or
``V_t/N < e_min`` (both 1e-12 in that paper). An energy-change rule stops
early on slow descents; the result says which rule fired.

A minimization that ends otherwise (step cap, line-search failure) returns
``converged=False`` with the reason in ``message``; it never returns quietly.

scipy's CG and L-BFGS
---------------------
Near jamming each overlap carries an absolute round-off of ~1e-16, so V has a
noise of ~``u sqrt(2 V m)`` (``pyjam.newton``); a step that lowers the force
from 1e-10 to 1e-12 lowers V by far less, and scipy's line searches, which
compare function values, stop there ("ABNORMAL" / "precision loss").
``objective="trapezoid"`` (default) hands scipy instead the energy integrated
from the gradient along the path, ``f(x) = f_a + (x - x_a).(g_a + g(x)) / 2``
from the last accepted iterate ``x_a`` (exact for a quadratic; its round-off is
``u |f|``, not V's), measured from 0 at the start. When a line search still
fails (``f`` has grown to where ``u |f|`` hides the decrease), scipy is
restarted from there with ``f = 0`` again, as long as each restart halves the
force (at most 30 restarts; the message counts them). Floors (largest
generalized force reached with ``ftol = 1e-16``, 2e4 iterations; N = 120,
seed 1, jammed at vtol 1e-12, compressed by dphi and pre-relaxed by FIRE to
1e-6; ``benchmarks/bench_newton.py`` part (f)):

=====================  ================  ===============  ===============
dphi = 1e-6 / 1e-3     ellipse 1.5       dimer 1.5        disk
=====================  ================  ===============  ===============
CG, V itself           2.8e-11/6.7e-10   2.6e-10/4.3e-9   1.6e-11/8.1e-10
CG, trapezoid          1.7e-12*/7.2e-15  1.3e-14/1.2e-14  5.5e-15/5.6e-15
L-BFGS-B, V itself     2.2e-11/1.2e-9    1.0e-10/2.3e-9   2.2e-11/2.3e-10
L-BFGS-B, trapezoid    2.6e-15/4.0e-15   5.2e-15/7.6e-15  2.7e-15/2.8e-15
newton                 3.8e-15/2.6e-15   6.1e-15/4.7e-15  3.1e-15/3.8e-15
=====================  ================  ===============  ===============

(* CG hit the 2e4-iteration cap, still descending: the quartic modes of
hypostatic ellipses.) With the trapezoid objective L-BFGS-B reaches the same
floor as Newton (the gradient's own round-off); ``objective="energy"`` keeps
the plain behaviour. The energy rule (``rule="energy"``) tests V itself.
"""
from __future__ import annotations

import dataclasses
import inspect
import json
import time
from collections.abc import Mapping

import numpy as np
import scipy.optimize

from . import newton as _newton
from . import policy, shapes
from .fire import FireParams, FireState

__all__ = ["minimize", "minimize_with_retry", "MinimizeResult", "rotation_lengths", "METHODS", "FireParams",
           "check_minimize_options"]


@dataclasses.dataclass
class MinimizeResult:
    """Outcome of :func:`minimize`.

    Attributes
    ----------
    converged : bool
        True if a stopping rule was met (``stop`` says which).
    stop : str
        Converged: "force", "energy_below", "energy_change". Not converged:
        "max_steps", "line_search", "diverged" (FIRE; the starting
        configuration is returned), "force_check" / "energy_check" (the
        minimizer claimed the rule but the returned packing does not meet it).
    message : str
    method : str
    iterations : int
        Minimizer iterations (FIRE steps, CG/L-BFGS iterations).
    evaluations : int
        Energy + gradient evaluations.
    energy_per_particle : float
        Final V / N (eps).
    max_force : float
        Final ``max_i |F_i|`` (eps / b).
    max_torque : float
        Final ``max_i |tau_i|`` (eps); 0 for disks.
    max_generalized_force : float
        The quantity the force rule tests: ``max(|F_i|, |tau_i| / l_i)``.
    wall_time : float
        Seconds.
    newton_iterations : int
        ``method="newton"``: Newton iterations (``iterations`` adds the FIRE steps of a fallback); 0 otherwise.
    fallback : str or None
        ``"fire"`` if Newton stalled and FIRE took over for part of the run (``message`` says how much).
    negative_curvature_steps : int
        ``method="newton"``: steps taken along a negative eigen-direction (unstable states left).
    stable : bool or None
        ``method="newton"``: the returned state's Hessian (shifted by ``mu_floor``) has no negative
        pivot (True), has one that could not be used (False), or was not checked (None).
    """
    converged: bool
    stop: str
    message: str
    method: str
    iterations: int
    evaluations: int
    energy_per_particle: float
    max_force: float
    max_torque: float
    max_generalized_force: float
    wall_time: float
    newton_iterations: int = 0
    fallback: str | None = None
    negative_curvature_steps: int = 0
    stable: bool | None = None

    def as_dict(self) -> dict:
        """Every field as a plain dict."""
        return dataclasses.asdict(self)


def rotation_lengths(packing, rot_len="auto") -> np.ndarray:
    """Length l_i per particle that scales the rotational coordinate.

    ``"auto"``: :func:`pyjam.shapes.rotation_lengths` (``max(a - b, 0.02 b) / 2``);
    a number or an array: those lengths (positive, finite).
    """
    n = packing.n
    if isinstance(rot_len, str):
        if rot_len != "auto":
            raise ValueError(f"rot_len must be 'auto', a positive number or an array, got {rot_len!r}")
        return shapes.rotation_lengths(packing.shape, packing.alpha, packing.sizes)
    arr = np.broadcast_to(np.asarray(rot_len, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError("rot_len must be positive and finite")
    return arr


#: FireParams() made once (frozen, validated): the protocols call minimize thousands of times.
_DEFAULT_FIRE = FireParams()


@dataclasses.dataclass(frozen=True)
class _Run:
    """What a method's runner needs besides the model, q and rot_len."""
    method: str
    ftol: float
    etol: float | None
    rule: str
    max_steps: int
    de_tol: float
    e_min: float
    fire: FireParams
    newton: _newton.NewtonParams | None = None
    objective: str = "trapezoid"


def _measure(model, q, rl):
    """V, max |F|, max |tau|, max generalized force of coordinates q."""
    e, g = model.energy_gradient(q, rl)
    return (e, *policy.generalized_force(g, rl))


def minimize(packing, method="fire", *, ftol=1e-12, etol=None, rule="force", max_steps=None,
             rot_len="auto", de_tol=1e-12, e_min=1e-12, dt_start=None, dt_max=None, fire_params=None,
             newton_params=None, objective="trapezoid", copy=True):
    """Minimize the energy of a packing at fixed box and strain.

    Parameters
    ----------
    packing : Packing
    method : {"fire", "cg", "lbfgs", "newton"}
        FIRE in Fortran, scipy.optimize's nonlinear CG / L-BFGS-B, or the
        regularized Newton iteration of :mod:`pyjam.newton`.
    ftol : float
        Force rule threshold on the largest generalized force (eps / b).
    etol : float, optional
        Stop successfully once V/N < etol.
    rule : {"force", "energy"}
        See the module docstring.
    max_steps : int, optional
        Iteration cap, a positive integer (default 100 N + 10^5 for FIRE,
        20 N + 10^4 otherwise).
    rot_len : "auto", float or array
        Length scaling of the rotational coordinate.
    de_tol, e_min : float
        The energy rule's parameters (per particle), ``rule="energy"``.
    dt_start, dt_max : float, optional
        FIRE time steps (unit masses in the scaled coordinates); shortcuts
        that override the same fields of ``fire_params``.
    fire_params : FireParams or mapping, optional
        All FIRE parameters (default :class:`pyjam.fire.FireParams()`, or a
        mapping of its fields); also those of the FIRE fallback of
        ``method="newton"``.
    newton_params : pyjam.newton.NewtonParams or mapping, optional
        Knobs of ``method="newton"`` (defaults: :class:`pyjam.newton.NewtonParams`).
    objective : {"trapezoid", "energy"}
        What ``method="cg"`` / ``"lbfgs"`` hand to scipy as the function value:
        the energy integrated from the gradient along the path (default; see
        the module docstring) or V itself (scipy's line searches then stop at
        V's round-off, forces ~1e-11 ... 1e-9 near jamming).
    copy : bool
        Work on a copy (default) or update ``packing`` in place.

    Returns
    -------
    (Packing, MinimizeResult)
        The verdict is measured on the returned packing: its largest
        generalized force (or V/N for ``etol``) is recomputed from its own
        coordinates, whatever the minimizer reported.
    """
    if method not in _RUNNERS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if rule not in ("force", "energy"):
        raise ValueError(f"rule must be 'force' or 'energy', got {rule!r}")
    if rule == "energy" and method in ("fire", "newton"):
        raise ValueError("rule='energy' (the energy-change rule of Schreck et al.) is available for method "
                         "'cg' or 'lbfgs'")
    if not (np.isfinite(ftol) and ftol > 0):
        raise ValueError(f"ftol must be positive, got {ftol!r}")
    if etol is not None and not (np.isfinite(etol) and etol > 0):
        raise ValueError(f"etol must be positive, got {etol!r}")
    if objective not in ("trapezoid", "energy"):
        raise ValueError(f"objective must be 'trapezoid' or 'energy', got {objective!r}")
    for name, val in (("de_tol", de_tol), ("e_min", e_min)):
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be positive and finite, got {val!r}")
    fp = _DEFAULT_FIRE if fire_params is None else FireParams.coerce(fire_params)
    over = {k: v for k, v in (("dt_start", dt_start), ("dt_max", dt_max)) if v is not None}
    if over:
        fp = dataclasses.replace(fp, **over)    # validated by FireParams
    p = packing.copy() if copy else packing
    n = p.n
    run = _Run(method, float(ftol), None if etol is None else float(etol), rule,
               policy.check_max_steps(max_steps, method, n), float(de_tol), float(e_min), fp,
               _newton.NewtonParams.coerce(newton_params), objective)
    rl = rotation_lengths(p, rot_len) if p.rotational else np.ones(n)
    model = p.model()
    q = np.ascontiguousarray(p.coordinates(rl), dtype=np.float64)
    q_start = q.copy()
    t0 = time.perf_counter()
    stop, iters, evals, message, *extra = _RUNNERS[method](model, q, rl, run)
    extra = extra[0] if extra else {}
    if stop == "diverged":
        q[...] = q_start    # never hand back NaN coordinates
    p.set_coordinates(q, rl)
    # the verdict, measured on what is returned
    e, fmax, tmax, gmax = _measure(model, np.ascontiguousarray(p.coordinates(rl)), rl)
    converged = stop in ("force", "energy_below", "energy_change")
    if stop == "force" and not gmax < ftol:
        converged, stop = False, "force_check"
        message = f"the returned packing has max generalized force {gmax:.3e} >= ftol {ftol:.3e} ({message})"
    elif stop == "energy_below" and not e / n < etol:
        converged, stop = False, "energy_check"
        message = f"the returned packing has V/N = {e / n:.3e} >= etol {etol:.3e} ({message})"
    result = MinimizeResult(converged, stop, message, method, iters, evals + 1, e / n, fmax, tmax, gmax,
                            time.perf_counter() - t0, **extra)
    return p, result


def minimize_with_retry(packing, method="fire", *, retry_max_steps=None, **options):
    """:func:`minimize`, and if it does not converge, once more from where it stopped with a 10x larger step cap.

    The jam protocol, the compression ladders and the shear step relax through this. Near an
    instability (a rearrangement under compression or shear, a state at the edge of unjamming) a
    relaxation can need far more steps than the default cap: 571,596 FIRE steps for 240 dimers at
    alpha = 1.01 on one ladder rung (cap 124,000); one step of 480 disks sheared at
    phi - phi_J = 1e-3 stopped at the cap of 148,000 with a largest force of 3.8e-12. A relaxation that
    converges at the first attempt is exactly :func:`minimize`'s.

    Parameters
    ----------
    packing, method, **options
        As :func:`minimize` (``max_steps`` is the first attempt's cap).
    retry_max_steps : int, optional
        The retry's cap (default :func:`pyjam.policy.retry_max_steps`: 10 x the first attempt's cap,
        ``max_steps`` or the method's default).

    Returns
    -------
    (Packing, MinimizeResult)
        The retry's result when there was one, with ``iterations``, ``evaluations``,
        ``newton_iterations`` and ``wall_time`` of both attempts; its ``message`` says it was a retry.
    """
    p, res = minimize(packing, method, **options)
    if res.converged:
        return p, res
    cap = retry_max_steps if retry_max_steps is not None else \
        policy.retry_max_steps(method, packing.n, options.get("max_steps"))
    q, res2 = minimize(p, method, **dict(options, max_steps=cap, copy=False))
    res2.iterations += res.iterations
    res2.evaluations += res.evaluations
    res2.newton_iterations += res.newton_iterations
    res2.wall_time += res.wall_time
    res2.message = f"{res2.message} (retry with a step cap of {cap} after: {res.message})"
    return q, res2


def _run_fire(model, q, rl, run):
    state = FireState.start(run.fire, q.shape)
    r = model.fire(q, rl, run.fire, state, ftol=run.ftol, etol=run.etol or 0.0, max_steps=run.max_steps)
    if r.reason == "force":
        msg = f"max generalized force {r.max_generalized_force:.3e} < ftol {run.ftol:.3e}"
    elif r.reason == "energy_below":
        msg = f"V/N = {r.energy / q.shape[0]:.3e} < etol {run.etol:.3e}"
    elif r.reason == "max_steps":
        msg = (f"FIRE reached max_steps = {run.max_steps} with max generalized force "
               f"{r.max_generalized_force:.3e} >= ftol {run.ftol:.3e}")
    else:
        msg = (f"FIRE diverged after {r.steps} steps (coordinates became NaN or infinite; dt_max = "
               f"{run.fire.dt_max:g} is too large?); the starting configuration is returned")
    return r.reason, r.steps, r.evaluations, msg


def _run_newton(model, q, rl, run):
    def fire(x, tol, etol, steps):
        return _run_fire(model, x, rl, dataclasses.replace(run, ftol=float(tol), etol=etol, max_steps=int(steps)))

    o = _newton.relax(model, q, rl, ftol=run.ftol, etol=run.etol, max_steps=run.max_steps, params=run.newton,
                      fire=fire)
    extra = {"newton_iterations": o.newton_iterations, "fallback": o.fallback,
             "negative_curvature_steps": o.negative_curvature_steps, "stable": o.stable}
    return o.stop, o.iterations, o.evaluations, o.message, extra


def _run_scipy(model, q, rl, run):
    n, nd = q.shape
    method, ftol, etol, rule, max_steps = run.method, run.ftol, run.etol, run.rule, run.max_steps
    state = {"evals": 0, "iters": 0, "stop": None, "x": None, "e": None, "g": None, "f": None, "prev": None}
    # The objective handed to scipy (module docstring, "scipy's CG and L-BFGS"): with
    # run.objective == "trapezoid" the energy integrated from the gradient along the path,
    # f(x) = f_a + (x - x_a).(g_a + g(x)) / 2 from the last accepted iterate x_a, which scipy's
    # line searches can resolve where V's own round-off (~ u sqrt(2 V m)) hides the decrease.
    anchor = {"x": None, "f": None, "g": None}
    trapezoid = run.objective == "trapezoid"

    def fun(x):
        e, g = model.energy_gradient(x.reshape(n, nd), rl)
        state["evals"] += 1
        gf = np.ravel(g).copy()
        if not trapezoid:
            f = e
        else:
            f = anchor["f"] + 0.5 * float((x - anchor["x"]) @ (anchor["g"] + gf))
        state["x"], state["e"], state["g"], state["f"] = x.copy(), e, g, f
        return f, gf

    def callback(intermediate_result):
        state["iters"] += 1
        x = intermediate_result.x
        if state["x"] is not None and np.array_equal(x, state["x"]):
            e, g = state["e"], state["g"]
        else:
            fun(x)
            e, g = state["e"], state["g"]
        if trapezoid:
            anchor["x"], anchor["f"], anchor["g"] = x.copy(), state["f"], np.ravel(g).copy()
        state["best"] = x.copy()
        if etol is not None and e / n < etol:
            state["stop"] = "energy_below"
            raise StopIteration
        if rule == "force":
            if gmax(g) < ftol:
                state["stop"] = "force"
                raise StopIteration
        else:
            prev = state["prev"]
            state["prev"] = e / n
            if e / n < run.e_min or (prev is not None and prev - e / n < run.de_tol):
                state["stop"] = "energy_change"
                raise StopIteration

    def gmax(g):
        return policy.generalized_force(g)[2]

    # scipy's own gradient tests use the max component; ours (per particle
    # magnitude) is stricter, so scipy's is set just below and ours decides.
    sm = "CG" if method == "cg" else "L-BFGS-B"
    x = q.ravel().copy()
    restarts, nit, r = 0, 0, None
    f_best = gmax(model.energy_gradient(q, rl)[1])
    while True:
        left = max_steps - nit
        if method == "cg":
            opts = {"gtol": ftol / np.sqrt(2.0), "norm": np.inf, "maxiter": left}
        else:
            opts = {"gtol": ftol / np.sqrt(2.0), "ftol": 0.0, "maxiter": left, "maxfun": 10 * left, "maxls": 40}
        if trapezoid:        # each (re)start measures the energy from 0 at its starting point
            anchor["x"], anchor["f"] = x.copy(), 0.0
            anchor["g"] = np.ravel(model.energy_gradient(x.reshape(n, nd), rl)[1]).copy()
            state["evals"] += 1
        r = scipy.optimize.minimize(fun, x, jac=True, method=sm, callback=callback, options=opts)
        nit += int(r.nit)
        x = r.x if state["stop"] is None else state.get("best", r.x)
        if state["stop"] is not None or not trapezoid or nit >= max_steps:
            break
        # a line search that failed at the objective's round-off (u |f|, f measured from the
        # restart point) restarts from here with f = 0, as long as each restart gains 2x in force
        fm = gmax(model.energy_gradient(x.reshape(n, nd), rl)[1])
        if not fm < 0.5 * f_best or restarts >= _SCIPY_RESTARTS or fm < ftol:
            break
        f_best = fm
        restarts += 1
    q[...] = x.reshape(n, nd)
    note = f" ({restarts} restart(s) of the trapezoid objective)" if restarts else ""
    if state["stop"] is not None:
        return state["stop"], state["iters"], state["evals"], f"stopped by rule {state['stop']}{note}"
    # scipy finished by itself: trust only our force criterion
    e, g = model.energy_gradient(q, rl)
    fm = gmax(g)
    if etol is not None and e / n < etol:
        return "energy_below", nit, state["evals"], f"V/N below etol; scipy: {r.message}{note}"
    if rule == "force" and fm < ftol:
        return "force", nit, state["evals"], f"max generalized force {fm:.3e} < ftol; scipy: {r.message}{note}"
    why = "max_steps" if nit >= max_steps else "line_search"
    return why, nit, state["evals"], (
        f"scipy {sm} stopped without meeting the rule ({r.message}); max generalized force {fm:.3e}{note}")


def check_minimize_options(options, *, reserved, owner) -> dict:
    """The one validator of option dicts that a caller passes on to :func:`minimize`.

    Parameters
    ----------
    options : mapping or None
        Keyword arguments of :func:`minimize` (``max_steps``, ``rot_len``,
        ``fire_params``, ``newton_params``, ``rule``, ...).
    reserved : iterable of str
        Keywords the caller sets itself (e.g. ``method`` and ``ftol``); giving
        one is a ValueError.
    owner : str
        The caller's name, for the messages ("jam", "the shear functions").

    Returns
    -------
    dict
        Sorted by keyword, every value JSON-able (NumPy values as Python ones,
        :class:`FireParams` / :class:`pyjam.newton.NewtonParams` as dicts of their
        fields, which :func:`minimize` accepts), so that the options can be
        stored in files and task keys and compared when a run is resumed.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"minimize_options must be a mapping of pyjam.minimize keyword arguments, got {options!r}")
    reserved = set(reserved) | {"packing"}
    known = set(inspect.signature(minimize).parameters) - reserved
    out = {}
    for key in sorted(options, key=str):
        if key in reserved:
            raise ValueError(f"minimize_options: {key!r} is a parameter of {owner} itself")
        if key not in known:
            raise ValueError(f"minimize_options: unknown minimize option {key!r}; known: {', '.join(sorted(known))}")
        value = options[key]
        if isinstance(value, (FireParams, _newton.NewtonParams)):
            value = dataclasses.asdict(value)
        elif hasattr(value, "tolist"):
            value = value.tolist()
        try:
            value = json.loads(json.dumps(value, allow_nan=False))
        except (TypeError, ValueError):
            raise ValueError(f"minimize_options[{key!r}] = {value!r}: values must be JSON-able (finite numbers, "
                             "strings, booleans, None, lists, dicts)") from None
        out[key] = value
    return out


#: Restarts of scipy's CG / L-BFGS-B with the trapezoid objective re-zeroed (each must halve the force).
_SCIPY_RESTARTS = 30


#: One runner per method: runner(model, q, rot_len, run) -> (stop, iterations,
#: evaluations, message), updating q in place. A new method adds an entry.
_RUNNERS = {"fire": _run_fire, "cg": _run_scipy, "lbfgs": _run_scipy, "newton": _run_newton}
#: The accepted values of ``method``.
METHODS = tuple(_RUNNERS)
