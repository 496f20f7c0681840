"""Energy minimization: FIRE (whole loop in Fortran) and scipy's CG / L-BFGS.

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
``rule="energy"`` (the seed's Appendix C, for fidelity; cg/lbfgs only): stop
when ``V_{t-1}/N - V_t/N < de_tol`` or ``V_t/N < e_min`` (both 1e-12 in the
seed). An energy-change rule stops early on slow descents; the result says
which rule fired.

A minimization that ends otherwise (step cap, line-search failure) returns
``converged=False`` with the reason in ``message``; it never returns quietly.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.optimize

from . import _core
from . import newton as _newton

__all__ = ["minimize", "MinimizeResult", "rotation_lengths", "METHODS"]

METHODS = ("fire", "cg", "lbfgs", "newton")
_api = _core.pyjam_api


@dataclasses.dataclass
class MinimizeResult:
    """Outcome of :func:`minimize`.

    Attributes
    ----------
    converged : bool
        True if a stopping rule was met (``stop`` says which).
    stop : str
        "force", "energy_below", "energy_change", "max_steps", "line_search".
    message : str
    method : str
    iterations : int
        Minimizer iterations (FIRE steps, CG/L-BFGS iterations).
    evaluations : int
        Energy + gradient evaluations.
    energy_per_particle : float
        Final V / N (eps).
    max_force : float
        Final max_i |F_i| (eps / b).
    max_torque : float
        Final max_i |tau_i| (eps); 0 for disks.
    max_generalized_force : float
        The quantity the force rule tests: max(|F_i|, |tau_i| / l_i).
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
        return dataclasses.asdict(self)


def rotation_lengths(packing, rot_len="auto") -> np.ndarray:
    """Length l_i per particle that scales the rotational coordinate."""
    n = packing.n
    if isinstance(rot_len, str):
        if rot_len != "auto":
            raise ValueError(f"rot_len must be 'auto', a positive number or an array, got {rot_len!r}")
        b = packing.sizes
        return 0.5 * np.maximum(packing.major_axes - b, 0.02 * b)
    arr = np.broadcast_to(np.asarray(rot_len, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError("rot_len must be positive and finite")
    return arr


def _final_measures(packing, model, q, rl):
    e, g = model.energy_gradient(q, rl)
    fmag = np.sqrt(g[:, 0] ** 2 + g[:, 1] ** 2)
    fmax = float(fmag.max()) if fmag.size else 0.0
    if g.shape[1] == 3:
        tq = np.abs(g[:, 2])
        return e, fmax, float((tq * rl).max()), float(max(fmax, tq.max()))
    return e, fmax, 0.0, fmax


def minimize(packing, method="fire", *, ftol=1e-12, etol=None, rule="force", max_steps=None,
             rot_len="auto", de_tol=1e-12, e_min=1e-12, dt_start=0.05, dt_max=0.5, newton_params=None,
             copy=True):
    """Minimize the energy of a packing at fixed box and strain.

    Parameters
    ----------
    packing : Packing
    method : {"fire", "cg", "lbfgs", "newton"}
        FIRE in Fortran, scipy.optimize's nonlinear CG / L-BFGS-B, or the
        regularized Newton iteration on the exact sparse Hessian
        (:mod:`pyjam.newton`; falls back to FIRE where it stalls and says so).
    ftol : float
        Force rule threshold on the largest generalized force (eps / b).
    etol : float, optional
        Stop successfully once V/N < etol.
    rule : {"force", "energy"}
        See the module docstring.
    max_steps : int, optional
        Iteration cap (default 100 N + 10^5 for FIRE, 20 N + 10^4 otherwise).
    rot_len : "auto", float or array
        Length scaling of the rotational coordinate.
    de_tol, e_min : float
        The seed's energy rule parameters (per particle), ``rule="energy"``.
    dt_start, dt_max : float
        FIRE time steps (unit masses in the scaled coordinates).
    newton_params : pyjam.newton.NewtonParams or mapping, optional
        Knobs of ``method="newton"`` (defaults: :class:`pyjam.newton.NewtonParams`).
    copy : bool
        Work on a copy (default) or update ``packing`` in place.

    Returns
    -------
    (Packing, MinimizeResult)
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if rule not in ("force", "energy"):
        raise ValueError(f"rule must be 'force' or 'energy', got {rule!r}")
    if rule == "energy" and method in ("fire", "newton"):
        raise ValueError("rule='energy' (the seed's energy-change rule) is available for method 'cg' or 'lbfgs'")
    if not (np.isfinite(ftol) and ftol > 0):
        raise ValueError(f"ftol must be positive, got {ftol!r}")
    if etol is not None and not (np.isfinite(etol) and etol > 0):
        raise ValueError(f"etol must be positive, got {etol!r}")
    nparams = _newton.NewtonParams.coerce(newton_params)
    p = packing.copy() if copy else packing
    n = p.n
    if max_steps is None:
        max_steps = 100 * n + 100000 if method in ("fire", "newton") else 20 * n + 10000
    rl = rotation_lengths(p, rot_len) if p.rotational else np.ones(n)
    model = p.model()
    q = np.ascontiguousarray(p.coordinates(rl))
    t0 = time.perf_counter()
    extra = {}
    if method == "fire":
        res = _fire(model, q, rl, ftol, etol or 0.0, int(max_steps), dt_start, dt_max)
    elif method == "newton":
        def fire(x, tol, et, steps):
            return _fire(model, x, rl, tol, et or 0.0, int(steps), dt_start, dt_max)
        o = _newton.relax(model, q, rl, ftol=float(ftol), etol=etol, max_steps=int(max_steps), params=nparams,
                          fire=fire)
        res = (o.stop, o.iterations, o.evaluations, o.message)
        extra = {"newton_iterations": o.newton_iterations, "fallback": o.fallback,
                 "negative_curvature_steps": o.negative_curvature_steps, "stable": o.stable}
    else:
        res = _scipy(model, q, rl, method, ftol, etol, rule, int(max_steps), de_tol, e_min)
    p.set_coordinates(q, rl)
    e, fmax, tmax, gmax = _final_measures(p, model, q, rl)
    stop, iters, evals, message = res
    converged = stop in ("force", "energy_below", "energy_change")
    if stop == "force" and not gmax < ftol:  # pragma: no cover - defensive
        converged, stop, message = False, "force_check", f"final generalized force {gmax:.3e} >= ftol {ftol:.3e}"
    result = MinimizeResult(converged, stop, message, method, iters, evals + 1, e / n, fmax, tmax, gmax,
                            time.perf_counter() - t0, **extra)
    return p, result


def _fire(model, q, rl, ftol, etol, max_steps, dt_start, dt_max):
    v = np.zeros_like(q)
    steps_total = evals_total = 0
    while True:
        e, fmax, steps, nevals, info = _api.fire(
            model.shape_id, q.T, v.T, rl, model.a, model.b, model.box, model.g, model.skin,
            model.newton_tol, model.newton_maxit, model._ref.T, model._gref, model._pairs.T,
            model._state, model._work.T, model.stats, float(ftol), float(etol),
            int(max_steps - steps_total), float(dt_start), float(dt_max))
        steps_total += int(steps)
        evals_total += int(nevals)
        if info == 3:
            model._grow_pairs()
            continue
        break
    if info == 0:
        return "force", steps_total, evals_total, f"max generalized force {fmax:.3e} < ftol {ftol:.3e}"
    if info == 1:
        return "energy_below", steps_total, evals_total, f"V/N = {e / q.shape[0]:.3e} < etol {etol:.3e}"
    return "max_steps", steps_total, evals_total, (
        f"FIRE reached max_steps = {max_steps} with max generalized force {fmax:.3e} >= ftol {ftol:.3e}")


def _scipy(model, q, rl, method, ftol, etol, rule, max_steps, de_tol, e_min):
    n, nd = q.shape
    state = {"evals": 0, "iters": 0, "stop": None, "x": None, "e": None, "g": None, "prev": None}

    def fun(x):
        e, g = model.energy_gradient(x.reshape(n, nd), rl)
        state["evals"] += 1
        state["x"], state["e"], state["g"] = x.copy(), e, g
        return e, np.ravel(g).copy()

    def callback(intermediate_result):
        state["iters"] += 1
        x = intermediate_result.x
        if state["x"] is not None and np.array_equal(x, state["x"]):
            e, g = state["e"], state["g"]
        else:
            e, g = fun(x)
        state["best"] = x.copy()
        if etol is not None and e / n < etol:
            state["stop"] = "energy_below"
            raise StopIteration
        if rule == "force":
            fm = np.sqrt(g[:, 0] ** 2 + g[:, 1] ** 2).max()
            if nd == 3:
                fm = max(fm, np.abs(g[:, 2]).max())
            if fm < ftol:
                state["stop"] = "force"
                raise StopIteration
        else:
            prev = state["prev"]
            state["prev"] = e / n
            if e / n < e_min or (prev is not None and prev - e / n < de_tol):
                state["stop"] = "energy_change"
                raise StopIteration

    x0 = q.ravel().copy()
    # scipy's own gradient tests use the max component; ours (per particle
    # magnitude) is stricter, so scipy's is set just below and ours decides.
    if method == "cg":
        opts = {"gtol": ftol / np.sqrt(2.0), "norm": np.inf, "maxiter": max_steps}
        sm = "CG"
    else:
        opts = {"gtol": ftol / np.sqrt(2.0), "ftol": 0.0, "maxiter": max_steps, "maxfun": 10 * max_steps,
                "maxls": 40}
        sm = "L-BFGS-B"
    r = scipy.optimize.minimize(fun, x0, jac=True, method=sm, callback=callback, options=opts)
    x = r.x if state["stop"] is None else state.get("best", r.x)
    q[...] = x.reshape(n, nd)
    if state["stop"] is not None:
        return state["stop"], state["iters"], state["evals"], f"stopped by rule {state['stop']}"
    # scipy finished by itself: trust only our force criterion
    e, g = model.energy_gradient(q, rl)
    fm = np.sqrt(g[:, 0] ** 2 + g[:, 1] ** 2).max()
    if nd == 3:
        fm = max(fm, np.abs(g[:, 2]).max())
    if etol is not None and e / n < etol:
        return "energy_below", int(r.nit), state["evals"], f"V/N below etol; scipy: {r.message}"
    if rule == "force" and fm < ftol:
        return "force", int(r.nit), state["evals"], f"max generalized force {fm:.3e} < ftol; scipy: {r.message}"
    why = "max_steps" if int(r.nit) >= max_steps else "line_search"
    return why, int(r.nit), state["evals"], (
        f"scipy {sm} stopped without meeting the rule ({r.message}); max generalized force {fm:.3e}")
