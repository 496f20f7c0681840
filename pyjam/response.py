r"""Compression above jamming; linear response (Hessian, shear modulus, modes) re-exported.

``hessian``, ``shear_modulus``, ``modes``, ``Hessian``, ``Modes`` and
``moments_of_inertia`` live in :mod:`pyjam.hessian` (the exact sparse Hessian
and its sparse solves); they are imported here so that ``pyjam.response``
keeps its names.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from .hessian import (  # noqa: F401  (re-exported: this module keeps its names)
    Hessian,
    Modes,
    _translations,
    hessian,
    modes,
    moments_of_inertia,
    shear_modulus,
)
from .minimize import minimize
from .protocol import affine_shear, rescale_to  # noqa: F401  (affine_shear: re-exported, tests use it)

__all__ = ["compress", "compression_ladder", "hessian", "shear_modulus", "modes", "Hessian", "Modes",
           "default_dphis", "moments_of_inertia"]


def default_dphis(lo=1e-7, hi=1e-1, per_decade=4):
    """Log-spaced compressions ``phi - phi_J`` from ``lo`` to ``hi``."""
    k = int(round(per_decade * math.log10(hi / lo)))
    return np.logspace(math.log10(lo), math.log10(hi), k + 1)


def _phi_j(packing, phi_j):
    if phi_j is not None:
        return float(phi_j)
    return float(packing.info.get("phi_J", packing.packing_fraction()))


def _relax_tight(p, method, ftol, max_steps):
    q, res = minimize(p, method, ftol=ftol, max_steps=max_steps, copy=False)
    if not res.converged:
        raise RuntimeError(f"minimization after compression did not converge: {res.message}")
    return q, res


def compression_ladder(packing, dphis=None, *, phi_j=None, method="fire", ftol=1e-13, max_ratio=2.0,
                       max_steps=None):
    """Yield ``(dphi, Packing)`` at ``phi_J + dphi`` for increasing ``dphi``.

    Each rung starts from the previous one: the packing is compressed in
    steps that multiply the excess ``phi - phi_J`` by at most ``max_ratio``,
    with a full minimization (force rule, ``ftol``) after every step, as the
    seed's Section 3 prescribes. Earlier steps are never redone. A rung whose
    relaxed state has no contact network (it unjammed: this happens in small
    systems) carries ``info["jammed"] = False`` and emits a RuntimeWarning.

    Parameters
    ----------
    packing : Packing
        A packing at (or near) jamming onset; ``info["phi_J"]`` is the reference
        unless ``phi_j`` is given.
    dphis : sequence of float, optional
        Target compressions (default :func:`default_dphis`: 1e-7 ... 1e-1, 4 per decade).
    """
    phi0 = _phi_j(packing, phi_j)
    if dphis is None:
        dphis = default_dphis()
    dphis = np.sort(np.asarray(dphis, dtype=float))
    if np.any(dphis <= 0) or not np.all(np.isfinite(dphis)):
        raise ValueError("dphis must be positive and finite")
    p = packing.copy()
    current = p.packing_fraction() - phi0
    for target in dphis:
        if target + phi0 >= 1.0:
            raise ValueError(f"dphi = {target} takes phi past 1")
        while current < target * (1 - 1e-12):
            nxt = target if current <= 0 else min(target, current * max_ratio)
            if current <= 0 and target > 1e-7:
                nxt = min(target, 1e-7)
            rescale_to(p, phi0 + nxt)
            p, _ = _relax_tight(p, method, ftol, max_steps)
            current = nxt
        q = p.copy()
        q.info["phi_J_reference"] = phi0
        q.info["dphi"] = float(target)
        st = q.contact_statistics()
        q.info["jammed"] = bool(st["n_contacts"] > 0 and q.pressure() > 0)
        if not q.info["jammed"]:
            warnings.warn(f"compression_ladder: the packing unjammed at dphi = {target:g} (no contact network "
                          f"after relaxation); this rung is not a jammed state", RuntimeWarning, stacklevel=2)
        yield float(target), q


def compress(packing, dphi, **kwargs):
    """Packing at ``phi_J + dphi`` from a jammed packing (see :func:`compression_ladder`)."""
    out = None
    for _, q in compression_ladder(packing, [dphi], **kwargs):
        out = q
    return out
