"""Quasistatic simple shear with Lees-Edwards boundaries (the seed's Section 3).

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

from .minimize import minimize
from .protocol import affine_shear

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


def quasistatic_shear(packing, dgamma=1e-3, gamma_max=1.0, *, method="fire", ftol=1e-13, stress="virial",
                      max_steps=None, progress=None, keep_packings=False):
    """Shear a packing quasistatically and yield one :class:`ShearRecord` per step.

    Parameters
    ----------
    packing : Packing
        Start (usually relaxed at some phi - phi_J); it is not modified.
    dgamma : float
        Strain step (the seed uses 1e-3; see benchmarks for the step's effect).
    gamma_max : float
        Total strain (the seed: 1).
    method, ftol, max_steps
        Relaxation after each step (:func:`pyjam.minimize`).
    stress : {"virial", "love"}
        Stress definition recorded.
    progress : callable, optional
        ``progress(k, n_steps, record)`` after each step.
    keep_packings : bool
        Also yield the relaxed packing: items become ``(record, packing)``.

    Yields
    ------
    ShearRecord (or (ShearRecord, Packing)), starting with the unsheared state.
    A relaxation that does not converge is reported in ``record.converged``
    (the run goes on, so that a long run is not lost, but the record says so).
    """
    dgamma = float(dgamma)
    if not np.isfinite(dgamma) or dgamma == 0:
        raise ValueError(f"dgamma must be finite and nonzero, got {dgamma!r}")
    if not np.isfinite(gamma_max) or gamma_max <= 0:
        raise ValueError(f"gamma_max must be positive, got {gamma_max!r}")
    if stress not in ("virial", "love"):
        raise ValueError(f"stress must be 'virial' or 'love', got {stress!r}")
    p = packing.copy()
    g0 = p.strain
    keys0 = _contact_keys(p)
    rec = _record(p, 0.0, keys0, stress, True, 0)
    yield (rec, p.copy()) if keep_packings else rec
    n_steps = int(round(gamma_max / abs(dgamma)))
    for k in range(1, n_steps + 1):
        affine_shear(p, dgamma)
        p, res = minimize(p, method, ftol=ftol, max_steps=max_steps, copy=False)
        rec = _record(p, p.strain - g0, keys0, stress, res.converged, res.evaluations)
        if progress is not None:
            progress(k, n_steps, rec)
        yield (rec, p.copy()) if keep_packings else rec
