"""The compress/decompress jamming protocol (the seed's Appendix C) and compression.

Starting from random positions and orientations at ``phi0 = 0.20``, all
particles are grown or shrunk at fixed aspect ratio (implemented as an affine
rescaling of the box and the centres, which is equivalent), with an energy
minimization after every step. The packing is compressed while the relaxed
``V/N < vtol`` and decompressed while ``V/N > 2 vtol``; the increment starts
at ``dphi = 1e-3`` and halves at every change of direction; the protocol
stops when ``vtol <= V/N <= 2 vtol``.

Every step checks the minimizer's verdict. A minimization that did not
converge is retried once from where it stopped with ten times the step cap
and, if it still fails, the protocol stops and says so (``info["converged"]
= False`` and a RuntimeWarning): an unconverged state is never read as
jammed or unjammed (REFERENCE.md, lessons from established codes).
"""
from __future__ import annotations

import math
import time
import warnings

import numpy as np

from ._validate import check_alpha, check_n, check_positive_scalar, check_shape
from .minimize import METHODS, minimize
from .packing import random_packing

__all__ = ["jam", "rescale_to", "affine_shear", "DEFAULTS"]

#: Default protocol options (see :func:`jam`).
DEFAULTS = {
    "phi0": 0.20,
    "dphi": 1e-3,
    "method": "fire",
    "ftol_factor": 1e-4,
    "early_exit": True,
    "accelerate": False,
    "max_protocol_steps": 20000,
    "min_dphi": 1e-14,
    "verify": True,
    "verify_factor": 1e-2,
}


def rescale_to(packing, phi):
    """Affinely rescale box and centres (in place) so that the packing fraction is ``phi``.

    Equivalent to growing every particle at fixed aspect ratio by the factor
    ``sqrt(phi / phi_old)`` and measuring lengths in the new units.
    """
    phi_old = packing.packing_fraction()
    s = math.sqrt(phi_old / phi)
    packing.positions = packing.positions * s
    packing.box = packing.box * s
    return packing


def _ftol_for(vtol, ftol, factor):
    if ftol is not None:
        return check_positive_scalar("ftol", ftol)
    # contact forces at V/N ~ vtol are of order sqrt(vtol): resolve them to `factor`,
    # but not below the double-precision floor of the force sums.
    return max(factor * math.sqrt(vtol), 1e-14)


def jam(shape, alpha, n, seed, vtol=1e-12, *, phi0=DEFAULTS["phi0"], dphi=DEFAULTS["dphi"],
        method=DEFAULTS["method"], ftol=None, ftol_factor=DEFAULTS["ftol_factor"],
        early_exit=DEFAULTS["early_exit"], accelerate=DEFAULTS["accelerate"],
        max_protocol_steps=DEFAULTS["max_protocol_steps"], min_dphi=DEFAULTS["min_dphi"],
        verify=DEFAULTS["verify"], verify_factor=DEFAULTS["verify_factor"], initial=None, sizes=None, packing=None,
        progress=None, minimize_options=None, **packing_options):
    """Generate a static packing at jamming onset.

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    alpha : float
        Aspect ratio.
    n : int
        Number of particles (divisible by 3 unless ``sizes`` is given).
    seed : int
        Seed of the random initial state; fixes the run bit for bit.
    vtol : float
        Target band ``vtol <= V/N <= 2 vtol`` (the seed uses 1e-12; 1e-16 also works).
    phi0 : float
        Initial packing fraction (0.20).
    dphi : float
        First packing-fraction increment (1e-3); halved at every change of direction.
    method : {"fire", "cg", "lbfgs"}
        Minimizer used at every step.
    ftol : float, optional
        Force-rule threshold of each minimization (max generalized force,
        eps / b). Default ``max(ftol_factor * sqrt(vtol), 1e-14)``.
    early_exit : bool
        Stop a minimization as soon as V/N < vtol (its minimum lies below
        too, so the step is "unjammed" either way); saves most of the time
        spent on unjammed steps.
    accelerate : bool
        Once two jammed states are known, aim each step at the band using
        the harmonic scaling ``sqrt(V) ~ (phi - phi_J)`` (a secant step,
        clamped inside the current bracket) instead of the fixed increment.
    max_protocol_steps : int
        Cap on compress/decompress steps.
    min_dphi : float
        Give up (not converged) once the increment falls below this.
    verify : bool
        When a step lands in the band, minimize once more with
        ``verify_factor * ftol`` (floored at 1e-14, the double-precision floor of
        per-particle force sums) and early exit below
        ``vtol``. A state on a slow floppy descent (seen for disks at
        vtol = 1e-16: one contact short of isostatic, the energy still
        decaying) then drops below the band and the protocol goes on
        compressing instead of reporting a false jammed state.
    initial : {"uniform", "rsa"}, optional
        Initial state at phi0: independent uniform positions and orientations
        (the seed's choice; default for disks and ellipses) or random
        sequential addition without overlaps (default for dimers, which
        otherwise can start crossed on top of each other in an
        interpenetrating local minimum that survives any decompression).
    sizes : array_like, optional
        Minor axes (default: the 2:1 mixture of 1 and 1.4).
    packing : Packing, optional
        Start from this packing instead of a random one (``seed`` is then
        only recorded).
    progress : callable, optional
        Called as ``progress(step, phi, v_per_n, dphi)`` after every step.
    minimize_options : dict, optional
        Extra options for :func:`pyjam.minimize`.
    **packing_options
        Passed to :class:`Packing` (newton_tol, skin).

    Returns
    -------
    Packing
        At jamming onset, with ``info`` holding ``phi_J`` (the packing
        fraction of the returned state in the band, the seed's definition),
        ``phi_J_extrapolated`` (the zero-energy onset of the same basin from
        sqrt(V) ~ (phi - phi_J), one probe compression of 1e-6; about
        1.5 sqrt(vtol) below ``phi_J``: 2e-6 at vtol = 1e-12), ``z_J``,
        ``n_rattlers``, ``n_contacts``, ``converged``, ``message``,
        ``bracket`` (the last unjammed and jammed phi), ``history`` (one
        record per step) and ``options``.
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    n = check_n(n, sizes_given=sizes is not None or packing is not None)
    vtol = check_positive_scalar("vtol", vtol)
    phi0 = check_positive_scalar("phi0", phi0)
    if not phi0 < 1:
        raise ValueError(f"phi0 must be in (0, 1), got {phi0}")
    dphi = check_positive_scalar("dphi", dphi)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    ftol_used = _ftol_for(vtol, ftol, ftol_factor)
    options = {
        "vtol": vtol, "phi0": phi0, "dphi": dphi, "method": method, "ftol": ftol_used,
        "early_exit": bool(early_exit), "accelerate": bool(accelerate),
        "max_protocol_steps": int(max_protocol_steps), "min_dphi": float(min_dphi),
        "verify": bool(verify), "verify_factor": float(verify_factor),
        "minimize_options": dict(minimize_options or {}), "seed": seed,
    }
    if initial is None:
        initial = "rsa" if shape == "dimer" else "uniform"
    if initial not in ("uniform", "rsa"):
        raise ValueError(f"initial must be 'uniform' or 'rsa', got {initial!r}")
    options["initial"] = initial if packing is None else "given"
    if packing is None:
        p = random_packing(shape, alpha, n, phi0, seed, sizes=sizes, overlap_free=initial == "rsa",
                           **packing_options)
    else:
        p = packing.copy()
        rescale_to(p, phi0)
    options.update({"newton_tol": p.newton_tol, "newton_maxit": p.newton_maxit, "skin": p.skin})
    mopts = dict(minimize_options or {})
    t_start = time.perf_counter()
    history = []
    total_evals = 0
    phi = p.packing_fraction()
    step_dphi = dphi
    direction = 0
    phi_lo, phi_hi = None, None           # last unjammed / last jammed packing fractions
    jammed_pts = []                       # (phi, V/N) of jammed states, for `accelerate`
    converged, message = False, ""
    for step in range(int(max_protocol_steps)):
        p, res = _relax(p, method, ftol_used, vtol if early_exit else None, mopts)
        total_evals += res.evaluations
        vpn = res.energy_per_particle
        rec = {"step": step, "phi": phi, "v_per_n": vpn, "dphi": step_dphi, "iterations": res.iterations,
               "evaluations": res.evaluations, "max_force": res.max_generalized_force,
               "stop": res.stop, "converged": res.converged, "wall_time": res.wall_time}
        history.append(rec)
        if progress is not None:
            progress(step, phi, vpn, step_dphi)
        if not res.converged:
            message = (f"minimization did not converge at step {step} (phi = {phi:.10f}): {res.message}; "
                       "the state is neither jammed nor unjammed")
            break
        if vtol <= vpn <= 2.0 * vtol and res.stop == "force" and verify:
            ftol_v = max(verify_factor * ftol_used, 1e-14)
            p, res_v = _relax(p, method, ftol_v, vtol, mopts)
            total_evals += res_v.evaluations
            rec["verify"] = {"ftol": ftol_v, "stop": res_v.stop, "v_per_n": res_v.energy_per_particle,
                             "evaluations": res_v.evaluations, "converged": res_v.converged}
            if not res_v.converged:
                message = (f"verification minimization did not converge at step {step} (phi = {phi:.10f}): "
                           f"{res_v.message}")
                break
            vpn = res_v.energy_per_particle
            rec["v_per_n"] = vpn
            rec["evaluations"] += res_v.evaluations
            rec["wall_time"] += res_v.wall_time
        if vtol <= vpn <= 2.0 * vtol and res.stop == "force":
            converged, message = True, f"V/N = {vpn:.3e} in [{vtol:.1e}, {2 * vtol:.1e}] after {step + 1} steps"
            break
        new_dir = 1 if vpn < vtol else -1
        if new_dir > 0:
            phi_lo = phi
        else:
            phi_hi = phi
            jammed_pts.append((phi, vpn))
        if direction != 0 and new_dir != direction:
            step_dphi *= 0.5
        direction = new_dir
        if step_dphi < min_dphi:
            message = f"increment fell below min_dphi = {min_dphi:g} without reaching the band"
            break
        target = phi + direction * step_dphi
        if target <= 0.5 * phi0:
            message = (f"decompressed to phi = {phi:.4g} with V/N = {vpn:.3e} still above 2 vtol: the "
                       "overlaps do not relax (interpenetrating particles?)")
            break
        if accelerate and len(jammed_pts) >= 2:
            guess = _secant_target(jammed_pts, vtol)
            lo = phi_lo if phi_lo is not None else -np.inf
            hi = phi_hi if phi_hi is not None else np.inf
            if guess is not None and lo < guess < hi:
                target = guess
        phi = target
        rescale_to(p, phi)
    else:
        message = f"reached max_protocol_steps = {max_protocol_steps} without reaching the band"
    if not converged:
        warnings.warn(f"jam(shape={shape!r}, alpha={alpha}, n={n}, seed={seed}): {message}", RuntimeWarning,
                      stacklevel=2)
    onset = _extrapolated_onset(p, history[-1]["v_per_n"], method, ftol_used, mopts) if converged else None
    stats = p.contact_statistics()
    p.info.update({
        "phi_J": p.packing_fraction(), "z_J": stats["z"], "n_rattlers": stats["n_rattlers"],
        "n_contacts": stats["n_contacts"], "n_contacts_iso": stats["n_contacts_iso"],
        "n_rotational_rattlers": stats["n_rotational_rattlers"], "v_per_n": history[-1]["v_per_n"],
        "converged": converged, "message": message,
        "bracket": [phi_lo, phi_hi], "steps": len(history),
        "phi_J_extrapolated": None if onset is None else onset["phi_J_extrapolated"],
        "onset_probe": onset, "evaluations": total_evals,
        "wall_time": time.perf_counter() - t_start, "history": history, "options": options,
        "shape": shape, "alpha": alpha, "seed": seed,
    })
    return p


def _extrapolated_onset(p, vpn, method, ftol, mopts, dphi=1e-6):
    """Zero-energy onset of the final basin from the harmonic scaling sqrt(V) ~ (phi - phi_J).

    A copy of the band state is compressed by ``dphi`` and relaxed (same
    basin: the step is far smaller than the contact overlaps' scale of
    change); the line through the two ``(phi, sqrt(V/N))`` points meets zero
    at the onset. Returns None if the probe does not behave (not converged,
    energy not increasing, or an onset outside [phi - 1e-4, phi]).
    """
    phi = p.packing_fraction()
    q = p.copy()
    rescale_to(q, phi + dphi)
    q, res = minimize(q, method, ftol=ftol, copy=False, **mopts)
    if not res.converged or not res.energy_per_particle > vpn:
        return None
    s1, s2 = math.sqrt(vpn), math.sqrt(res.energy_per_particle)
    onset = phi - s1 * dphi / (s2 - s1)
    if not (phi - 1e-4 <= onset <= phi):
        return None
    return {"phi_J_extrapolated": onset, "probe_dphi": dphi, "probe_v_per_n": res.energy_per_particle,
            "probe_evaluations": res.evaluations}


def _relax(p, method, ftol, etol, mopts):
    q, res = minimize(p, method, ftol=ftol, etol=etol, copy=False, **mopts)
    if res.converged:
        return q, res
    # one retry from where it stopped, with a larger step cap
    cap = 10 * (mopts.get("max_steps") or (100 * p.n + 100000))
    opts = dict(mopts, max_steps=cap)
    q, res2 = minimize(q, method, ftol=ftol, etol=etol, copy=False, **opts)
    res2.evaluations += res.evaluations
    res2.iterations += res.iterations
    return q, res2


def _secant_target(jammed_pts, vtol):
    """phi where V/N = 1.5 vtol, from the two jammed states closest to the band.

    Harmonic contacts give sqrt(V) linear in phi - phi_J just above onset.
    """
    pts = sorted(jammed_pts, key=lambda t: t[1])[:2]
    (p1, v1), (p2, v2) = pts
    s1, s2 = math.sqrt(v1), math.sqrt(v2)
    if p1 == p2 or s1 == s2:
        return None
    slope = (s2 - s1) / (p2 - p1)
    if slope <= 0:
        return None
    return p1 + (math.sqrt(1.5 * vtol) - s1) / slope


def affine_shear(packing, dgamma):
    """Apply one affine simple-shear step in place (the seed's Eqs. 2 and 3).

    ``x_i -> x_i + dgamma * y_i``, the Lees-Edwards strain ``gamma -> gamma +
    dgamma``, and every orientation follows the affine map of its axis,
    ``theta -> atan2(sin theta, cos theta + dgamma sin theta)`` (``cot theta' =
    cot theta + dgamma`` on the branch continuous with theta; no NaN at
    theta = 0 or pi/2).
    """
    dgamma = float(dgamma)
    if not math.isfinite(dgamma):
        raise ValueError(f"dgamma must be finite, got {dgamma!r}")
    pos = packing.positions.copy()
    pos[:, 0] += dgamma * pos[:, 1]
    packing.positions = pos
    if packing.rotational:
        th = packing.angles
        # keep theta continuous: the branch of atan2 nearest the old angle
        new = np.arctan2(np.sin(th), np.cos(th) + dgamma * np.sin(th))
        new += np.round((th - new) / np.pi) * np.pi
        packing.angles = new
    packing.strain = packing.strain + dgamma
    return packing
