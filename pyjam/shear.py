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

from ._validate import check_bool, check_callable, check_finite_scalar, check_int, check_positive_scalar
from .errors import check_on_failure, report_failure
from .minimize import METHODS, minimize
from .newton import quasistatic_method

__all__ = ["quasistatic_shear", "ShearRecord"]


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
        S = |<exp(2 i theta)>|.
    converged : bool
        The relaxation met its force rule.
    evaluations : int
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


def _contact_keys(p):
    c = p.contacts()
    return set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist()))


def _record(p, gamma, keys0, stress, converged, evals):
    keys = _contact_keys(p)
    f_r = len(keys - keys0) / len(keys) if keys else 0.0
    sig = p.stress(stress)
    return ShearRecord(float(gamma), float(sig[0, 1]), float(-0.5 * np.trace(sig)), p.energy_per_particle(),
                       float(p.contact_number()[0]), float(f_r), p.nematic_order(), bool(converged), int(evals))


def quasistatic_shear(packing, dgamma=1e-3, gamma_max=1.0, *, method=None, ftol=1e-13, stress="virial",
                      max_steps=None, progress=None, keep_packings=False, on_failure="warn"):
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
        ``method=None`` (default): :func:`pyjam.newton.quasistatic_method` of the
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

    Yields
    ------
    ShearRecord (or (ShearRecord, Packing)), starting with the unsheared state.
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
    return _shear(packing, dgamma, gamma_max, method, ftol, stress, max_steps, progress, keep_packings,
                  on_failure)


def _shear(packing, dgamma, gamma_max, method, ftol, stress, max_steps, progress, keep_packings, on_failure):
    p = packing.copy()
    g0 = p.strain
    keys0 = _contact_keys(p)
    rec = _record(p, 0.0, keys0, stress, True, 0)
    yield (rec, p.copy()) if keep_packings else rec
    n_steps = int(round(gamma_max / abs(dgamma)))
    for k in range(1, n_steps + 1):
        p.affine_shear(dgamma)
        p, res = minimize(p, method, ftol=ftol, max_steps=max_steps, copy=False)
        rec = _record(p, p.strain - g0, keys0, stress, res.converged, res.evaluations)
        if not res.converged:
            report_failure(f"quasistatic_shear: the relaxation at gamma = {rec.gamma:g} (step {k} of {n_steps}) "
                           f"did not converge: {res.message}", on_failure)
        if progress is not None:
            progress(k, n_steps, rec)
        yield (rec, p.copy()) if keep_packings else rec
