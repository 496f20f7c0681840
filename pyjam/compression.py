r"""Compression above jamming: :func:`compress` and :func:`compression_ladder`.

From a packing at jamming onset to packings at ``phi_J + dphi`` on the
quasistatic branch (the paper's Section 3: successive small compressions, each
followed by a full minimization). Linear response at a rung (Hessian, shear
modulus, modes) is :mod:`pyjam.hessian`.
"""
from __future__ import annotations

import math

import numpy as np

from ._validate import check_int, check_positive_scalar
from .errors import check_on_failure, report_failure
from .minimize import METHODS, minimize, minimize_with_retry
from .results import CompressionResult, jamming_onset

__all__ = ["compress", "compression_ladder", "default_dphis"]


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
    onset = jamming_onset(packing, phi_j)
    return float(packing.packing_fraction()) if onset is None else onset


def compression_ladder(packing, dphis=None, *, phi_j=None, method="fire", ftol=1e-13, max_ratio=2.0,
                       max_steps=None, on_failure="warn", resolution=0.05):
    """Yield ``(dphi, Packing)`` at ``phi_J + dphi`` for increasing ``dphi``.

    Each rung starts from the previous one: the packing is compressed in
    steps that multiply the excess ``phi - phi_J`` by at most ``max_ratio``,
    with a full minimization (force rule, ``ftol``) after every step, as
    Schreck, Xu and O'Hern's Section 3 prescribes. Earlier steps are never
    redone.

    With ``method="newton"`` (opt-in; the default stays "fire", see the issue note) the ladder follows the quasistatic
    branch: every step is a **predictor** (the affine compression plus the
    Hessian's linear non-affine response, ``H dq = -Xi_c d ln s``, solved by
    sparse LDL^T) and a **corrector** (``pyjam.minimize(method="newton")``).
    When the contact network changes within a step (a contact opens or
    closes), the step is halved until it is below ``resolution`` times the
    excess, so every change is located (``compression_result.contact_events``)
    and a rung is the state quasistatic compression reaches. Where the branch
    ends (an eigenvalue of the Hessian crosses zero and the relaxation leaves
    along a negative-curvature direction, the relaxed state jumps away from
    the prediction, or the packing unjams) is reported in
    ``compression_result.branch_end``; rungs after it have
    ``quasistatic = False``. Every rung carries ``packing.compression_result`` (a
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
        A packing at (or near) jamming onset. The reference phi_J is
        :func:`pyjam.results.jamming_onset` (``phi_j`` if given, else the
        packing's compression or jam record); a packing without one is taken as
        its own onset.
    dphis : sequence of float, optional
        Target compressions, positive (default :func:`default_dphis`: 1e-7 ... 1e-1, 4 per decade).
    phi_j : float, optional
        Reference packing fraction.
    method, ftol, max_steps
        Relaxation after every step (:func:`pyjam.minimize`).
    max_ratio : float
        Largest factor by which one step multiplies the excess (> 1).
    on_failure : {"warn", "raise"}
    resolution : float
        ``method="newton"``: a step in which the contact network changes is halved until it is
        at most ``resolution`` times the excess phi - phi_J (in (0, 1); default 0.05, the "5 %
        steps" of a fine quasistatic path).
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
    resolution = check_positive_scalar("resolution", resolution)
    if not resolution < 1.0:
        raise ValueError(f"resolution must be in (0, 1), got {resolution:g}")
    phi_top = phi0 + float(dphis[-1])
    phi_max = min(1.0, packing.packing_fraction() * (packing.box / packing.minimum_box_side) ** 2)
    if not phi_top < phi_max:
        raise ValueError(f"dphis: phi_J + dphi = {phi_top:.6g} is beyond what the packing allows "
                         f"(phi < {phi_max:.6g}: below 1 and with a box above twice the longest particle)")
    if method == "newton":
        return _branch_ladder(packing, dphis, phi0, ftol, max_ratio, max_steps, on_failure, resolution)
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
            # one retry from where it stopped with 10x the cap: near an instability of the branch a rung
            # can need far more (571,596 FIRE steps for 240 dimers at alpha = 1.01, cap 124,000)
            p, res = minimize_with_retry(p, method, ftol=ftol, max_steps=max_steps, copy=False)
            evals += res.evaluations
            current = nxt
            if not res.converged:
                converged = False
                message = (f"the minimization after compressing to dphi = {nxt:g} did not converge, also "
                           f"after a retry with 10x the step cap ({res.message}); the ladder stops here")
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


# --------------------------------------------------------------------------
# predictor-corrector ladder along the quasistatic branch
# --------------------------------------------------------------------------

def _contact_keys(p):
    c = p.contacts()
    return set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist()))


def _predict(p, phi_new):
    """Affine compression of ``p`` (in place) to ``phi_new`` plus the linear non-affine response.

    ``H dq = -Xi_c d ln s`` (raw coordinates; every particle, the zero modes regularized by a shift
    of 1e-12 max diag H; the net translation removed). Returns ``max |dq|`` (0 if H is not positive
    definite: then only the affine part is applied).
    """
    from .linalg import factorize
    model = p.model()
    q = p.coordinates()
    rows, cols, vals, _, xi_c, _, _ = model.hessian_coo(q)
    m = q.size
    dlns = 0.5 * math.log(p.packing_fraction() / phi_new)
    p.rescale_to(phi_new)
    if vals.size == 0:
        return 0.0
    import scipy.sparse as sp
    H = sp.csc_array((vals, (rows, cols)), shape=(m, m))
    floor = 1e-12 * float(np.max(np.abs(H.diagonal())))
    lu = factorize(H, block=q.shape[1], shift=floor)
    if lu.n_negative != 0:
        return 0.0
    dq = (-lu.solve(xi_c * dlns)).reshape(q.shape)
    dq[:, :2] -= dq[:, :2].mean(axis=0)
    p.positions = p.positions + dq[:, :2]
    if p.rotational:
        p.angles = p.angles + dq[:, 2]
    return float(np.max(np.abs(dq)))


class _Tally:
    def __init__(self):
        self.evaluations = 0
        self.substeps = 0
        self.events = []
        self.branch_end = None
        self.failure = None


def _branch_step(p, phi0, a, b, ftol, max_steps, resolution, tally, keys0):
    """From the relaxed ``p`` at excess ``a`` to ``b``: predictor + corrector, halved where the network changes."""
    trial = p.copy()
    dq = _predict(trial, phi0 + b)
    pred = trial.coordinates()
    trial, res = minimize_with_retry(trial, "newton", ftol=ftol, max_steps=max_steps, copy=False)
    tally.substeps += 1
    tally.evaluations += res.evaluations
    if not res.converged:
        tally.failure = (f"the Newton corrector after compressing to dphi = {b:g} did not converge, also "
                         f"after a retry with 10x the step cap ({res.message}); the ladder stops here")
        return trial, keys0
    keys1 = _contact_keys(trial)
    unstable = res.negative_curvature_steps > 0 or res.stable is False
    if keys1 == keys0 and not unstable:
        return trial, keys1
    if b - a > resolution * b and keys0:      # (no refinement between unjammed states)
        mid = 0.5 * (a + b)
        pm, km = _branch_step(p, phi0, a, mid, ftol, max_steps, resolution, tally, keys0)
        if tally.failure is not None:
            return pm, km
        return _branch_step(pm, phi0, mid, b, ftol, max_steps, resolution, tally, km)
    for kind, pairs in (("opened", keys0 - keys1), ("closed", keys1 - keys0)):
        for (i, j, ki, kj) in sorted(pairs):
            tally.events.append({"dphi_lo": float(a), "dphi_hi": float(b), "kind": kind, "i": int(i), "j": int(j),
                                 "k_i": int(ki), "k_j": int(kj)})
    if tally.branch_end is None:
        correction = float(np.max(np.abs(trial.coordinates() - pred)))
        if not keys1 or not trial.pressure() > 0:
            tally.branch_end = {"dphi_lo": float(a), "dphi_hi": float(b), "reason": "unjammed",
                                "detail": f"no contact network at positive pressure after dphi = {b:g} "
                                          f"({len(keys0 - keys1)} contacts opened)"}
        elif unstable:
            tally.branch_end = {"dphi_lo": float(a), "dphi_hi": float(b), "reason": "unstable",
                                "detail": f"an eigenvalue of the Hessian crossed zero: the relaxation took "
                                          f"{res.negative_curvature_steps} negative-curvature step(s); "
                                          f"{len(keys0 - keys1)} contact(s) opened, {len(keys1 - keys0)} closed"}
        elif correction > 10.0 * dq + 1e-9:
            tally.branch_end = {"dphi_lo": float(a), "dphi_hi": float(b), "reason": "jump",
                                "detail": f"the relaxed state lies {correction:.3g} from the branch's prediction "
                                          f"(predicted non-affine step {dq:.3g}): a rearrangement"}
    return trial, keys1


def _branch_ladder(packing, dphis, phi0, ftol, max_ratio, max_steps, on_failure, resolution):
    p = packing.copy()
    p.compression_result = None
    current = p.packing_fraction() - phi0
    p, res = minimize(p, "newton", ftol=ftol, max_steps=max_steps, copy=False)
    keys = _contact_keys(p)
    on_branch = res.converged
    for target in dphis:
        tally = _Tally()
        tally.evaluations += res.evaluations if res is not None else 0
        res = None
        while current < target * (1 - 1e-12) and tally.failure is None:
            nxt = target if current <= 0 else min(target, current * max_ratio)
            if current <= 0 and target > 1e-7:
                nxt = min(target, 1e-7)
            p, keys = _branch_step(p, phi0, max(current, 0.0), nxt, ftol, max_steps, resolution, tally, keys)
            current = nxt
        converged = tally.failure is None
        message = tally.failure or ""
        if tally.branch_end is not None:
            on_branch = False
        q = p.copy()
        jammed = converged and q.contact_statistics().n_contacts > 0 and q.pressure() > 0
        if converged and not jammed:
            message = (f"the packing unjammed at dphi = {target:g} (no contact network at positive pressure "
                       "after relaxation); this rung is not a jammed state")
            if tally.branch_end is not None and tally.branch_end["reason"] == "unjammed":
                message += (f"; the quasistatic branch ended between dphi = {tally.branch_end['dphi_lo']:.4g} and "
                            f"{tally.branch_end['dphi_hi']:.4g}")
        q.compression_result = CompressionResult(float(target), phi0, bool(jammed), converged, message,
                                                 tally.evaluations, bool(on_branch), tuple(tally.events),
                                                 tally.branch_end, tally.substeps)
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
