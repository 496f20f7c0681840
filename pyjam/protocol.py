"""The compress/decompress jamming protocol (Schreck, Xu and O'Hern, Appendix C).

Starting from random positions and orientations at ``phi0 = 0.20``, all
particles are grown or shrunk at fixed aspect ratio (implemented as an affine
rescaling of the box and the centres, which is equivalent), with an energy
minimization after every step. The packing is compressed while the relaxed
``V/N < vtol`` and decompressed while ``V/N > 2 vtol``; the increment starts
at ``dphi = 1e-3`` and halves at every change of direction; the protocol
stops when ``vtol <= V/N <= 2 vtol`` (:class:`pyjam.band.BandSearch`).

Every step checks the minimizer's verdict. A minimization that did not
converge is retried once from where it stopped with ten times the step cap
(:func:`pyjam.policy.retry_max_steps`) and, if it still fails, the protocol stops and says so
(``jam_result.converged = False`` and a :class:`pyjam.ConvergenceWarning`, or
a :class:`pyjam.ConvergenceError` with ``on_failure="raise"``): an
unconverged state is never read as jammed or unjammed.

The options are one frozen :class:`pyjam.options.JamOptions`; the outcome is a
:class:`pyjam.results.JamResult` attached to the returned packing as
``packing.jam_result``.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import shapes
from ._validate import RENAMED_KEYWORDS, check_alpha, check_callable, check_n, check_seed, check_shape, renamed_keywords
from .band import BandSearch
from .energy import check_size
from .errors import report_failure
from .minimize import minimize, minimize_with_retry
from .options import JamOptions
from .packing import Packing, affine_shear, bidisperse_sizes, random_packing, rescale_to
from .results import JamResult

__all__ = ["jam", "rescale_to", "affine_shear", "JamOptions", "JamResult"]

_OPTION_NAMES = frozenset(f.name for f in dataclasses.fields(JamOptions))
_PACKING_OPTION_NAMES = frozenset(("pw_tol", "pw_maxit", "skin"))
#: Compression of the probe behind ``phi_J_extrapolated``.
ONSET_PROBE_DPHI = 1e-6
#: ``method="newton"``: steps are relaxed by FIRE (early exit) until the onset is near, i.e. until a
#: jammed state has been seen or a FIRE relaxation needed this many evaluations; from then on by
#: Newton (``benchmarks/bench_newton.py``: far below onset one FIRE relaxation costs ~80 evaluations,
#: 2 ms at N = 480, less than one Newton iteration). Near onset Newton measured slower than FIRE too
#: (disks N = 480, vtol 1e-16, seeds 1-3: 2-15x; every Newton step changes the contact network there; ellipses
#: N = 480, vtol 1e-12: 7.8x faster, one seed), so
#: ``method="newton"`` is an opt-in, not the default (docs/newton.md).
NEWTON_SWITCH_EVALUATIONS = 2000


def _split_options(options, vtol, kwargs):
    """JamOptions from ``options`` (or the defaults) with ``vtol`` and option keywords applied."""
    unknown = sorted(set(kwargs) - _OPTION_NAMES - _PACKING_OPTION_NAMES)
    if unknown:
        raise TypeError(f"jam() got unexpected keyword argument(s) {', '.join(map(repr, unknown))}; options are "
                        f"{', '.join(sorted(_OPTION_NAMES))}, packing options "
                        f"{', '.join(sorted(_PACKING_OPTION_NAMES))}")
    changes = {k: v for k, v in kwargs.items() if k in _OPTION_NAMES}
    if vtol is not None:
        changes["vtol"] = vtol
    if options is None:
        return JamOptions(**changes)
    if not isinstance(options, JamOptions):
        raise ValueError(f"options must be a JamOptions, got {type(options).__name__}")
    return options.replace(**changes) if changes else options


def _minimal_n(shape, alpha, sizes):
    """Smallest multiple of 3 whose 2:1 mixture fits a box above twice the longest particle at phi = 1."""
    mean_area = float(np.mean(shapes.particle_area(shape, alpha, sizes)))
    lmin = shapes.minimum_box_side(shape, alpha, sizes)
    return 3 * math.ceil(lmin * lmin / mean_area / 3.0 + 1e-9)


def _start(shape, alpha, n, seed, sizes, packing, opts, packing_options):
    """(initial packing at phi0, shape, alpha, n, seed, initial)."""
    if packing is None:
        shape = check_shape(shape)
        alpha = check_alpha(shape, alpha)
        n = check_n(n, sizes_given=sizes is not None)
        check_size(shape, n)   # before the size mixture is allocated (n = 3e9 fails here, at once)
        seed = check_seed(seed, allow_generator=False)
        mix = bidisperse_sizes(n) if sizes is None else sizes
        area = float(np.sum(shapes.particle_area(shape, alpha, mix)))
        lmin = shapes.minimum_box_side(shape, alpha, mix)
        if not area > lmin * lmin:
            hint = f"; the 2:1 mixture needs n >= {_minimal_n(shape, alpha, mix)}" if sizes is None else ""
            raise ValueError(f"n = {n} is too small for a periodic box at jamming: even at phi = 1 the box side "
                             f"({math.sqrt(area):.4g}) would not exceed twice the longest particle ({lmin:.4g}), "
                             f"as the minimum-image convention needs{hint}")
        initial = opts.initial_for(shape)
        p = random_packing(shape, alpha, n, opts.phi0, seed, sizes=sizes, overlap_free=initial == "rsa",
                           **packing_options)
        return p, shape, alpha, n, seed, initial
    if not isinstance(packing, Packing):
        raise ValueError(f"packing must be a Packing, got {type(packing).__name__}")
    for name, given, own in (("shape", shape, packing.shape), ("alpha", alpha, packing.alpha),
                             ("n", n, packing.n)):
        if given is not None and given != own:
            raise ValueError(f"{name} = {given!r} does not match the given packing's {name} {own!r}: jam(packing=P) "
                             f"takes shape, alpha and n from P (pass None or the same values)")
    if sizes is not None:
        raise ValueError("sizes cannot be combined with packing=: the given packing's sizes are used")
    if packing_options:
        raise ValueError(f"{', '.join(sorted(packing_options))} cannot be combined with packing=: set them on the "
                         "given packing")
    if opts.initial is not None:
        raise ValueError("initial cannot be combined with packing=: the given packing is the initial state")
    seed = None if seed is None else check_seed(seed, allow_generator=False)
    p = packing.copy()
    p.jam_result = None
    p.compression_result = None
    p.rescale_to(opts.phi0)
    return p, packing.shape, packing.alpha, packing.n, seed, "given"


def jam(shape: str | None, alpha: float | None, n: int | None, seed: int | None, vtol: float | None = None, *,
        options: JamOptions | None = None, sizes: ArrayLike | None = None, packing: Packing | None = None,
        progress: Callable[[int, float, float, float], object] | None = None, **kwargs: Any) -> Packing:
    """Generate a static packing at jamming onset.

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    alpha : float
        Aspect ratio.
    n : int
        Number of particles (divisible by 3 unless ``sizes`` is given).
    seed : int
        Non-negative seed of the random initial state; fixes the run bit for bit.
    vtol : float, optional
        Target band ``vtol <= V/N <= 2 vtol`` (default 1e-12, the paper's value;
        shorthand for ``options.vtol``).
    options : JamOptions, optional
        All protocol options (:class:`pyjam.options.JamOptions`; every field is
        documented there). Default ``JamOptions()``.
    sizes : array_like, optional
        Minor axes (default: the 2:1 mixture of 1 and 1.4).
    packing : Packing, optional
        Start from this packing (rescaled to ``phi0``) instead of a random one.
        Its shape, alpha and n are used: ``shape``, ``alpha``, ``n`` must be
        None or equal to them, and ``seed`` may be None (it is only recorded).
    progress : callable, optional
        Called as ``progress(step, phi, v_per_n, dphi)`` after every step.
    **kwargs
        Any :class:`JamOptions` field (``phi0``, ``dphi``, ``method``, ``ftol``,
        ``ftol_factor``, ``early_exit``, ``accelerate``, ``max_protocol_steps``,
        ``min_dphi``, ``verify``, ``verify_factor``, ``initial``,
        ``minimize_options``, ``on_failure``), overriding ``options``; and the
        :class:`Packing` options ``pw_tol``, ``pw_maxit``, ``skin`` of a
        new random packing.

    Returns
    -------
    Packing
        At jamming onset, with ``packing.jam_result`` a :class:`pyjam.results.JamResult`
        (phi_J, phi_J_extrapolated, z_J, contact counts, rattlers, converged,
        message, bracket, history, options, ...). A run that does not reach the
        band is reported according to ``on_failure``.
    """
    old = {k: kwargs.pop(k) for k in list(kwargs) if k in RENAMED_KEYWORDS}
    if old:
        kwargs.update({k: v for k, v in renamed_keywords("jam", old, {k: kwargs.get(k) for k in ("pw_tol", "pw_maxit")})
                       .items() if v is not None})
    opts = _split_options(options, vtol, kwargs)
    packing_options = {k: v for k, v in kwargs.items() if k in _PACKING_OPTION_NAMES}
    check_callable("progress", progress)
    p, shape, alpha, n, seed, initial = _start(shape, alpha, n, seed, sizes, packing, opts, packing_options)
    ftol = opts.resolved_ftol()
    mopts = dict(opts.minimize_options)
    etol = opts.vtol if opts.early_exit else None
    t_start = time.perf_counter()
    history: list[dict[str, Any]] = []
    total_evals = 0
    area = p.packing_fraction() * p.box ** 2
    search = BandSearch(opts.vtol, p.packing_fraction(), opts.dphi, min_dphi=opts.min_dphi,
                        phi_min=0.5 * opts.phi0, phi_max=area / p.minimum_box_side ** 2,
                        accelerate=opts.accelerate)
    converged, message = False, ""
    near_onset = opts.method != "newton"
    for step in range(opts.max_protocol_steps):
        phi = search.phi
        method = opts.method if near_onset else "fire"
        p, res = _relax(p, method, ftol, etol, mopts)
        total_evals += res.evaluations
        vpn = res.energy_per_particle
        rec = {"step": step, "phi": phi, "v_per_n": vpn, "dphi": search.dphi, "iterations": res.iterations,
               "evaluations": res.evaluations, "max_force": res.max_generalized_force,
               "stop": res.stop, "converged": res.converged, "wall_time": res.wall_time, "method": method}
        if method == "newton":
            rec["newton_iterations"] = res.newton_iterations
            rec["fallback"] = res.fallback
        near_onset = near_onset or search.bracket[1] is not None or res.evaluations >= NEWTON_SWITCH_EVALUATIONS \
            or vpn > 2.0 * opts.vtol
        history.append(rec)
        if progress is not None:
            progress(step, phi, vpn, search.dphi)
        if not res.converged:
            message = (f"minimization did not converge at step {step} (phi = {phi:.10f}): {res.message}; "
                       "the state is neither jammed nor unjammed")
            break
        if search.in_band(vpn) and res.stop == "force" and opts.verify:
            ftol_v = opts.verify_ftol()
            p, res_v = _relax(p, method, ftol_v, opts.vtol, mopts)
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
        if search.in_band(vpn) and res.stop == "force":
            converged = True
            message = f"V/N = {vpn:.3e} in [{opts.vtol:.1e}, {2 * opts.vtol:.1e}] after {step + 1} steps"
            break
        target = search.advance(vpn)
        if target is None:
            message = search.message
            break
        p.rescale_to(target)
    else:
        message = f"reached max_protocol_steps = {opts.max_protocol_steps} without reaching the band"
    if not converged:
        report_failure(f"jam(shape={shape!r}, alpha={alpha}, n={n}, seed={seed}): {message}", opts.on_failure)
    onset = _extrapolated_onset(p, history[-1]["v_per_n"], opts.method, ftol, mopts) if converged else None
    stats = p.contact_statistics()
    p.jam_result = JamResult(
        shape=shape, alpha=alpha, n=n, seed=seed, phi_J=p.packing_fraction(),
        phi_J_extrapolated=None if onset is None else onset["phi_J_extrapolated"],
        z_J=stats.z, n_contacts=stats.n_contacts, n_contacts_iso=stats.n_contacts_iso,
        n_rattlers=stats.n_rattlers, n_rotational_rattlers=stats.n_rotational_rattlers,
        rattlers=tuple(np.flatnonzero(stats.rattlers).tolist()), v_per_n=history[-1]["v_per_n"],
        converged=converged, message=message, bracket=tuple(search.bracket), steps=len(history),
        evaluations=total_evals, wall_time=time.perf_counter() - t_start, ftol=ftol, initial=initial,
        options=opts, onset_probe=None if onset is None else {k: v for k, v in onset.items()
                                                              if k != "phi_J_extrapolated"},
        history=tuple(history))
    return p


def _extrapolated_onset(p, vpn, method, ftol, mopts, dphi=ONSET_PROBE_DPHI):
    """Zero-energy onset of the final basin from the harmonic scaling sqrt(V) ~ (phi - phi_J).

    A copy of the band state is compressed by ``dphi`` and relaxed (same
    basin: the step is far smaller than the contact overlaps' scale of
    change); the line through the two ``(phi, sqrt(V/N))`` points meets zero
    at the onset. Returns None if the probe does not behave (not converged,
    energy not increasing, or an onset outside [phi - 1e-4, phi]).
    """
    phi = p.packing_fraction()
    q = p.copy()
    try:
        q.rescale_to(phi + dphi)
    except ValueError:          # no room left in the box for the probe
        return None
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
    # a relaxation stopped at its step cap is continued once from where it stopped with
    # pyjam.policy.retry_max_steps (10 x the first cap), as everywhere else
    return minimize_with_retry(p, method, ftol=ftol, etol=etol, copy=False, **mopts)
