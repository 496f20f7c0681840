r"""Compression above jamming; linear response (Hessian, shear modulus, modes) re-exported.

``hessian``, ``shear_modulus``, ``modes``, ``Hessian``, ``Modes`` and
``moments_of_inertia`` live in :mod:`pyjam.hessian` (the exact sparse Hessian
and its sparse solves); they are imported here so that ``pyjam.response``
keeps its names.
"""
from __future__ import annotations

import math

import numpy as np

from ._validate import check_int, check_positive_scalar
from .errors import check_on_failure, report_failure
from .hessian import (  # noqa: F401  (re-exported: this module keeps its names)
    Hessian,
    Modes,
    _translations,
    hessian,
    modes,
    moments_of_inertia,
    shear_modulus,
)
from .minimize import METHODS, minimize
from .packing import affine_shear, rescale_to  # noqa: F401  (kept importable from here)
from .results import CompressionResult

__all__ = ["compress", "compression_ladder", "hessian", "shear_modulus", "modes", "Hessian", "Modes",
           "default_dphis", "moments_of_inertia"]


def default_dphis(lo=1e-7, hi=1e-1, per_decade=4):
    """Log-spaced compressions ``phi - phi_J`` from ``lo`` to ``hi``."""
    lo = check_positive_scalar("lo", lo)
    hi = check_positive_scalar("hi", hi)
    if not hi > lo:
        raise ValueError(f"hi must exceed lo, got lo = {lo:g}, hi = {hi:g}")
    per_decade = check_positive_scalar("per_decade", per_decade)
    k = int(round(per_decade * math.log10(hi / lo)))
    return np.logspace(math.log10(lo), math.log10(hi), k + 1)


def _phi_j(packing, phi_j):
    if phi_j is not None:
        return check_positive_scalar("phi_j", phi_j)
    if packing.jam_result is not None:
        return float(packing.jam_result.phi_J)
    return float(packing.packing_fraction())


def compression_ladder(packing, dphis=None, *, phi_j=None, method="fire", ftol=1e-13, max_ratio=2.0,
                       max_steps=None, on_failure="warn"):
    """Yield ``(dphi, Packing)`` at ``phi_J + dphi`` for increasing ``dphi``.

    Each rung starts from the previous one: the packing is compressed in
    steps that multiply the excess ``phi - phi_J`` by at most ``max_ratio``,
    with a full minimization (force rule, ``ftol``) after every step, as
    Schreck, Xu and O'Hern's Section 3 prescribes. Earlier steps are never
    redone. Every rung carries ``packing.compression_result`` (a
    :class:`pyjam.results.CompressionResult`: ``dphi``, ``phi_J_reference``,
    ``jammed``, ``converged``, ``message``) and keeps the ``jam_result`` of
    the onset it descends from.

    Failures follow ``on_failure`` (:mod:`pyjam.errors`): a rung whose relaxed
    state has no contact network at positive pressure (it unjammed: this
    happens in small systems) is yielded with ``jammed = False`` after a
    :class:`pyjam.ConvergenceWarning`, and the ladder goes on (it may jam
    again); a minimization that does not converge is yielded with
    ``converged = False`` after a warning and ends the ladder. With
    ``on_failure="raise"`` both raise :class:`pyjam.ConvergenceError` instead.

    Parameters
    ----------
    packing : Packing
        A packing at (or near) jamming onset; ``packing.jam_result.phi_J`` is the
        reference unless ``phi_j`` is given (then its packing fraction).
    dphis : sequence of float, optional
        Target compressions, positive (default :func:`default_dphis`: 1e-7 ... 1e-1, 4 per decade).
    phi_j : float, optional
        Reference packing fraction.
    method, ftol, max_steps
        Relaxation after every step (:func:`pyjam.minimize`).
    max_ratio : float
        Largest factor by which one step multiplies the excess (> 1).
    on_failure : {"warn", "raise"}
    """
    phi0 = _phi_j(packing, phi_j)
    if dphis is None:
        dphis = default_dphis()
    try:
        dphis = np.sort(np.asarray(dphis, dtype=float).ravel())
    except (TypeError, ValueError):
        raise ValueError(f"dphis must be a sequence of positive numbers, got {dphis!r}") from None
    if dphis.size == 0 or np.any(dphis <= 0) or not np.all(np.isfinite(dphis)):
        raise ValueError("dphis must be a non-empty sequence of positive, finite numbers")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    ftol = check_positive_scalar("ftol", ftol)
    max_ratio = check_positive_scalar("max_ratio", max_ratio)
    if not max_ratio > 1.0:
        raise ValueError(f"max_ratio must exceed 1 (each step multiplies the excess phi - phi_J by at most "
                         f"max_ratio), got {max_ratio:g}")
    if max_steps is not None:
        max_steps = check_int("max_steps", max_steps, minimum=1)
    on_failure = check_on_failure(on_failure)
    phi_top = phi0 + float(dphis[-1])
    phi_max = min(1.0, packing.packing_fraction() * (packing.box / packing.minimum_box_side) ** 2)
    if not phi_top < phi_max:
        raise ValueError(f"dphis: phi_J + dphi = {phi_top:.6g} is beyond what the packing allows "
                         f"(phi < {phi_max:.6g}: below 1 and with a box above twice the longest particle)")
    return _ladder(packing, dphis, phi0, method, ftol, max_ratio, max_steps, on_failure)


def _ladder(packing, dphis, phi0, method, ftol, max_ratio, max_steps, on_failure):
    p = packing.copy()
    p.compression_result = None
    current = p.packing_fraction() - phi0
    for target in dphis:
        converged, message, evals = True, "", 0
        while current < target * (1 - 1e-12):
            nxt = target if current <= 0 else min(target, current * max_ratio)
            if current <= 0 and target > 1e-7:
                nxt = min(target, 1e-7)
            p.rescale_to(phi0 + nxt)
            p, res = minimize(p, method, ftol=ftol, max_steps=max_steps, copy=False)
            evals += res.evaluations
            current = nxt
            if not res.converged:
                converged = False
                message = (f"the minimization after compressing to dphi = {nxt:g} did not converge "
                           f"({res.message}); the ladder stops here")
                break
        q = p.copy()
        jammed = converged and q.contact_statistics().n_contacts > 0 and q.pressure() > 0
        if converged and not jammed:
            message = (f"the packing unjammed at dphi = {target:g} (no contact network at positive pressure "
                       "after relaxation); this rung is not a jammed state")
        q.compression_result = CompressionResult(float(target), phi0, bool(jammed), converged, message, evals)
        if message:
            report_failure(f"compression_ladder: {message}", on_failure)
        yield float(target), q
        if not converged:
            return


def compress(packing, dphi, **kwargs):
    """Packing at ``phi_J + dphi`` from a jammed packing (see :func:`compression_ladder`)."""
    out = None
    for _, q in compression_ladder(packing, [dphi], **kwargs):
        out = q
    return out
