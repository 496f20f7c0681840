"""Quasistatic simple shear with Lees-Edwards boundaries (Schreck, Xu and O'Hern, Section 3).

Each step applies the affine map of Eqs. 2-3 (``x -> x + dgamma y``,
``cot theta -> cot theta + dgamma``, images across the top shifted by
``gamma L``) and relaxes the packing at fixed box and strain. Measured per
step: shear stress Sigma_xy (virial; the Love form on request), pressure,
energy, contact number, the fraction f_r of contacts not present at the
start (contacts identified by particle pair and, for dimers, monomer pair),
and the nematic order S.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .._validate import check_bool, check_callable, check_finite_scalar, check_int, check_positive_scalar
from ..errors import check_on_failure, report_failure
from ..io.gsd import register_record_type
from ..minimize import METHODS, minimize_with_retry
from ..minimize import check_minimize_options as _check_options
from ..policy import quasistatic_method

__all__ = ["quasistatic_shear", "shear_step", "ShearRecord", "check_minimize_options"]


@register_record_type                  # load_gsd rebuilds the records of a GSD trajectory
@dataclasses.dataclass
class ShearRecord:
    """One relaxed state along a quasistatic shear run.

    Attributes
    ----------
    gamma : float
        Accumulated strain (unwrapped).
    sigma_xy : float
        Shear stress, virial (or Love if asked), eps / b^2; positive resists positive strain.
    pressure : float
        -trace(Sigma)/2, eps / b^2.
    energy_per_particle : float
    z : float
        Contact number after rattler removal.
    f_r : float
        Fraction of the contacts at gamma that were not contacts at gamma = 0.
    nematic : float
        ``S = |<exp(2 i theta)>|``.
    converged : bool
        The relaxation met its stopping rule.
    evaluations : int
    stop : str
        Which rule ended the relaxation (:attr:`pyjam.MinimizeResult.stop`: ``"force"``,
        ``"energy_change"``, ``"max_steps"``, ...); ``""`` for the unsheared start.
    message : str
        The minimizer's message (``""`` for the start).
    """
    gamma: float
    sigma_xy: float
    pressure: float
    energy_per_particle: float
    z: float
    f_r: float
    nematic: float
    converged: bool
    evaluations: int
    stop: str = ""
    message: str = ""


def _contact_keys(p):
    c = p.contacts()
    return set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist()))


def _record(p, gamma, keys0, stress, converged, evals, stop="", message=""):
    keys = _contact_keys(p)
    f_r = len(keys - keys0) / len(keys) if keys else 0.0
    sig = p.stress(stress)
    return ShearRecord(float(gamma), float(sig[0, 1]), float(-0.5 * np.trace(sig)), p.energy_per_particle(),
                       float(p.contact_number()[0]), float(f_r), p.nematic_order(), bool(converged), int(evals),
                       str(stop), str(message))


#: Keyword arguments of :func:`pyjam.minimize` that the shear functions set themselves.
_OWN_MINIMIZE_ARGS = ("method", "ftol", "max_steps", "copy")


def check_minimize_options(options) -> dict:
    """``options`` as a dict of :func:`pyjam.minimize` keywords (:func:`pyjam.minimize.check_minimize_options`).

    ``method``, ``ftol``, ``max_steps`` and ``copy`` are the shear functions' own
    parameters and cannot be given here.
    """
    return _check_options(options, reserved=_OWN_MINIMIZE_ARGS, owner="the shear function")


def shear_step(packing, dgamma, *, method=None, ftol=1e-13, max_steps=None, copy=True, **minimize_options):
    """One quasistatic shear step: the affine map by ``dgamma``, then a relaxation at fixed box and strain.

    Parameters
    ----------
    packing : Packing
        The relaxed state to step from.
    dgamma : float
        Strain increment (nonzero, finite).
    method, ftol, max_steps, **minimize_options
        The relaxation (:func:`pyjam.minimize`), e.g. ``method="cg", rule="energy"``
        for the paper's Appendix C rule. ``method=None`` (default): the shape's
        default of :func:`quasistatic_shear` (:func:`pyjam.policy.quasistatic_method`).
    copy : bool
        Step a copy (default; the copy starts with a fresh energy model and so a
        fresh pair list, which makes the step a function of ``packing`` alone) or
        ``packing`` itself, in place, keeping its model.

    Returns
    -------
    (Packing, MinimizeResult)
        The relaxed packing and the relaxation's record (``converged``, ``stop``,
        ``message``, ``evaluations``, ...). Nothing is measured: callers measure
        what they need. A relaxation that stops at its step cap is continued once
        with 10x the cap (:func:`pyjam.minimize_with_retry`), as in the jam protocol
        and the compression ladders: a state at the edge of unjamming can descend
        very slowly.
    """
    dgamma = check_finite_scalar("dgamma", dgamma)
    if dgamma == 0:
        raise ValueError("dgamma must be finite and nonzero, got 0")
    if method is None:
        method = quasistatic_method(packing.shape)
    p = packing.copy() if copy else packing
    p.affine_shear(dgamma)
    return minimize_with_retry(p, method, ftol=ftol, max_steps=max_steps, copy=False, **minimize_options)


def quasistatic_shear(packing, dgamma=1e-3, gamma_max=1.0, *, method=None, ftol=1e-13, stress="virial",
                      max_steps=None, progress=None, keep_packings=False, on_failure="warn", include_start=True,
                      **minimize_options):
    """Shear a packing quasistatically and yield one :class:`ShearRecord` per step.

    Parameters
    ----------
    packing : Packing
        Start (usually relaxed at some phi - phi_J); it is not modified.
    dgamma : float
        Strain step, nonzero; negative shears the other way (the paper uses
        1e-3; see benchmarks for the step's effect).
    gamma_max : float
        Total strain magnitude, positive (the paper: 1).
    method, ftol, max_steps
        Relaxation after each step (:func:`pyjam.minimize`; "newton" is the
        exact-Hessian Newton iteration, with FIRE bursts where it stalls).
        ``method=None`` (default): :func:`pyjam.policy.quasistatic_method` of the
        packing's shape ("newton" for ellipses, "fire" for dimers and disks, by
        measurement).
    stress : {"virial", "love"}
        Stress definition recorded.
    progress : callable, optional
        ``progress(k, n_steps, record)`` after each step.
    keep_packings : bool
        Also yield the relaxed packing: items become ``(record, packing)``.
    on_failure : {"warn", "raise"}
        A relaxation that does not converge: a :class:`pyjam.ConvergenceWarning`
        and a record with ``converged = False`` (the run goes on, so that a long
        run is not lost), or :class:`pyjam.ConvergenceError`.
    include_start : bool
        Yield the record of the unsheared state first (default). ``False``
        yields only the sheared states (and measures nothing on the start but
        its contact set, which f_r needs).
    **minimize_options
        Further keywords of :func:`pyjam.minimize` for every relaxation, e.g.
        ``rule="energy"`` (with ``method="cg"``: the paper's Appendix C rule).
        Each record says which rule stopped its relaxation (``stop``) and the
        minimizer's ``message``.

    Yields
    ------
    ShearRecord (or (ShearRecord, Packing)), starting with the unsheared state
    (unless ``include_start=False``). See also :func:`shear_step`, one step
    without any measurement.
    """
    dgamma = check_finite_scalar("dgamma", dgamma)
    if dgamma == 0:
        raise ValueError("dgamma must be finite and nonzero, got 0")
    gamma_max = check_positive_scalar("gamma_max", gamma_max)
    if method is None:
        method = quasistatic_method(packing.shape)
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    ftol = check_positive_scalar("ftol", ftol)
    if stress not in ("virial", "love"):
        raise ValueError(f"stress must be 'virial' or 'love', got {stress!r}")
    if max_steps is not None:
        max_steps = check_int("max_steps", max_steps, minimum=1)
    check_callable("progress", progress)
    keep_packings = check_bool("keep_packings", keep_packings)
    on_failure = check_on_failure(on_failure)
    include_start = check_bool("include_start", include_start)
    minimize_options = check_minimize_options(minimize_options)
    if minimize_options.get("rule") == "energy" and method in ("fire", "newton"):
        raise ValueError(f"rule='energy' needs method='cg' or 'lbfgs' (the paper's Appendix C rule), "
                         f"got method={method!r}")
    return _shear(packing, dgamma, gamma_max, method, ftol, stress, max_steps, progress, keep_packings,
                  on_failure, include_start, minimize_options)


def _shear(packing, dgamma, gamma_max, method, ftol, stress, max_steps, progress, keep_packings, on_failure,
           include_start, minimize_options):
    p = packing.copy()
    g0 = p.strain
    keys0 = _contact_keys(p)
    if include_start:
        rec = _record(p, 0.0, keys0, stress, True, 0)
        yield (rec, p.copy()) if keep_packings else rec
    n_steps = int(round(gamma_max / abs(dgamma)))
    for k in range(1, n_steps + 1):
        p, res = shear_step(p, dgamma, method=method, ftol=ftol, max_steps=max_steps, copy=False,
                            **minimize_options)
        rec = _record(p, p.strain - g0, keys0, stress, res.converged, res.evaluations, res.stop, res.message)
        if not res.converged:
            report_failure(f"quasistatic_shear: the relaxation at gamma = {rec.gamma:g} (step {k} of {n_steps}) "
                           f"did not converge: {res.message}", on_failure)
        if progress is not None:
            progress(k, n_steps, rec)
        yield (rec, p.copy()) if keep_packings else rec
