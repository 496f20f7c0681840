r"""Helpers for testing pyjam and code built on it: reference computations and reproducible states.

Everything here is independent of the code it is meant to check where that
matters (the closed-form Hessian does not use finite differences, the contact
sets do not use the Fortran neighbour lists), and deterministic (states come
from seeds; a seed search returns the first seed that qualifies, so a test
states the property it needs instead of pinning one FIRE trajectory).

Closed-form linear response of disks and dimers
-----------------------------------------------
Pair energy :math:`V = \tfrac12 (1 - r/\sigma)^2` of a contact separation
:math:`\rho` (:math:`h = 1 - r/\sigma`, :math:`e = \rho / r`):

.. math:: \frac{\partial V}{\partial\rho} = -\frac{h}{\sigma} e,\qquad
          \frac{\partial^2 V}{\partial\rho\,\partial\rho} = \frac{e e^T}{\sigma^2}
          - \frac{h}{\sigma r}(I - e e^T).

For dimers :math:`\rho` joins monomer sites :math:`r_k = r + s\,d\,u(\theta)`
(:math:`s = +1` for monomer 0, :math:`-1` for monomer 1), so
:math:`\partial\rho/\partial\theta_i = s_i d_i u'_i` and
:math:`\partial^2\rho/\partial\theta_i^2 = -s_i d_i u_i` (rigid-body chain
rule). Along the affine shear path of the paper's Eqs. 2-3 (centres
:math:`x \to x + \gamma y`, :math:`\theta' = -\sin^2\theta`,
:math:`\theta'' = 2\sin^3\theta\cos\theta`) the same algebra gives
:math:`\Xi = \partial(\nabla V)/\partial\gamma` and :math:`d^2E/d\gamma^2`,
hence the shear modulus :math:`G = (E_{\gamma\gamma} - \Xi^T H^+ \Xi) / L^2`.
"""
from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from . import space
from .geometry import squared_distance_ratios

__all__ = ["without_rattlers", "closed_form_response", "translation_modes", "modulus_from",
           "closed_form_shear_modulus", "contact_set", "jammed_packing", "find_seed", "dense_packing"]


def without_rattlers(packing, rattler_threshold=3):
    """The same packing with the rattlers deleted (their coordinates and contacts); same box and strain."""
    keep = np.flatnonzero(~packing.contact_statistics(rattler_threshold).rattlers)
    return packing.subset(keep)


def closed_form_response(p, keep=None):
    """(H, Xi, d2E/dgamma2) in closed form for disks or dimers (rows and columns of the ``keep`` particles).

    Coordinates per particle: (x, y) for disks, (x, y, theta) for dimers, in
    particle order, as in :class:`pyjam.hessian.Hessian`. All contacts are
    summed; particles not in ``keep`` are held fixed.
    """
    if p.shape not in ("disk", "dimer"):
        raise ValueError(f"the closed form covers disks and dimers, not {p.shape!r}")
    c = p.contacts()
    dof = p.dof_per_particle
    n = p.n
    i, j = c.i, c.j
    b = np.asarray(p.sizes)
    sig = 0.5 * (b[i] + b[j])
    rij = c.rij
    if p.shape == "dimer":
        d = 0.5 * b * (p.alpha - 1.0)
        th = p.angles
        u = np.column_stack([np.cos(th), np.sin(th)])
        up = np.column_stack([-np.sin(th), np.cos(th)])
        th1 = -np.sin(th) ** 2                        # d theta / d gamma (affine rule)
        th2 = 2.0 * np.sin(th) ** 3 * np.cos(th)      # d2 theta / d gamma2
        si = np.where(c.k_i == 0, 1.0, -1.0) * d[i]
        sj = np.where(c.k_j == 0, 1.0, -1.0) * d[j]
        rho = rij + si[:, None] * u[i] - sj[:, None] * u[j]
    else:
        rho = rij.copy()
    r = np.linalg.norm(rho, axis=1)
    e = rho / r[:, None]
    h = 1.0 - r / sig
    if not np.allclose(h, c.overlap, rtol=1e-9, atol=1e-15):
        raise AssertionError("closed_form_response: the contact records' overlaps disagree with the sites")
    eye = np.eye(2)
    ee = e[:, :, None] * e[:, None, :]
    K = ee / sig[:, None, None] ** 2 - (h / (sig * r))[:, None, None] * (eye - ee)
    gv = -(h / sig)[:, None] * e                        # dV/drho
    nc = len(c)
    Ji = np.zeros((nc, 2, dof))
    Jj = np.zeros((nc, 2, dof))
    Ji[:, :, :2] = eye
    Jj[:, :, :2] = -eye
    rg = np.column_stack([rij[:, 1], np.zeros(nc)])     # d rij / d gamma (affine, Lees-Edwards)
    if p.shape == "dimer":
        Ji[:, :, 2] = si[:, None] * up[i]
        Jj[:, :, 2] = -sj[:, None] * up[j]
        rg = rg + si[:, None] * up[i] * th1[i, None] - sj[:, None] * up[j] * th1[j, None]
        rgg = (si[:, None] * (-u[i] * th1[i, None] ** 2 + up[i] * th2[i, None])
               - sj[:, None] * (-u[j] * th1[j, None] ** 2 + up[j] * th2[j, None]))
    H = np.zeros((n * dof, n * dof))
    xi = np.zeros(n * dof)
    KJi = np.einsum("kab,kbc->kac", K, Ji)
    KJj = np.einsum("kab,kbc->kac", K, Jj)
    Krg = np.einsum("kab,kb->ka", K, rg)
    e_gg = float(np.sum(rg * Krg))
    for k in range(nc):
        a, bb = dof * i[k], dof * j[k]
        H[a:a + dof, a:a + dof] += Ji[k].T @ KJi[k]
        H[bb:bb + dof, bb:bb + dof] += Jj[k].T @ KJj[k]
        H[a:a + dof, bb:bb + dof] += Ji[k].T @ KJj[k]
        H[bb:bb + dof, a:a + dof] += Jj[k].T @ KJi[k]
        xi[a:a + dof] += Ji[k].T @ Krg[k]
        xi[bb:bb + dof] += Jj[k].T @ Krg[k]
        if p.shape == "dimer":
            # d2 rho / d theta^2 and d(J)/d gamma terms, contracted with dV/drho
            H[a + 2, a + 2] += gv[k] @ (-si[k] * u[i[k]])
            H[bb + 2, bb + 2] += gv[k] @ (sj[k] * u[j[k]])
            xi[a + 2] += gv[k] @ (-si[k] * u[i[k]] * th1[i[k]])
            xi[bb + 2] += gv[k] @ (sj[k] * u[j[k]] * th1[j[k]])
    if p.shape == "dimer":
        e_gg += float(np.sum(gv * rgg))
    if keep is None:
        keep = np.arange(n)
    idx = (dof * np.asarray(keep)[:, None] + np.arange(dof)).ravel()
    return H[np.ix_(idx, idx)], xi[idx], e_gg


def translation_modes(n_particles, dof):
    """The two orthonormal global translations, shape [n_particles * dof, 2]."""
    t = np.zeros((n_particles * dof, 2))
    t[0::dof, 0] = 1.0
    t[1::dof, 1] = 1.0
    return t / math.sqrt(n_particles)


def modulus_from(H, xi, e_gg, box, dof, zero_tol=1e-9):
    """G = (e_gg - Xi^T H^+ Xi) / L^2 with the translations and (near-)zero modes dropped."""
    t = translation_modes(H.shape[0] // dof, dof)
    xi = xi - t @ (t.T @ xi)
    w, v = np.linalg.eigh(H)
    ok = w > zero_tol * np.abs(w).max()
    return (e_gg - float(np.sum((v[:, ok].T @ xi) ** 2 / w[ok]))) / box ** 2


def closed_form_shear_modulus(p):
    """Linear shear modulus of a relaxed disk or dimer packing from the closed form (rattlers removed)."""
    q = without_rattlers(p)
    H, xi, e_gg = closed_form_response(q)
    return modulus_from(H, xi, e_gg, q.box, q.dof_per_particle)


def contact_set(p):
    """Contacts by brute force in NumPy: the set of ``(i, j, k_i, k_j)`` with ``i < j``.

    Every pair at its Lees-Edwards minimum image (:func:`pyjam.space.minimum_image`)
    is tested with :func:`pyjam.geometry.squared_distance_ratios` (dimers:
    each monomer pair, ``k`` = 0 for the site at ``+d u``; others ``k = -1``).
    Independent of the core's neighbour lists and contact records.
    """
    i, j = np.triu_indices(p.n, 1)
    d = space.minimum_image(p.positions[i] - p.positions[j], p.box, p.strain)
    a, b = p.major_axes, np.asarray(p.sizes)
    near = np.hypot(d[:, 0], d[:, 1]) < 0.5 * (a[i] + a[j])
    i, j, d = i[near], j[near], d[near]
    ratios = squared_distance_ratios(p.shape, d, p.angles[i], p.angles[j], a[i], b[i], a[j], b[j])
    out = set()
    for col in range(ratios.shape[1]):
        hit = ratios[:, col] < 1.0
        if p.shape == "dimer":
            ki, kj = divmod(col, 2)      # columns: (+,+), (+,-), (-,+), (-,-)
        else:
            ki = kj = -1
        out |= {(int(x), int(y), ki, kj) for x, y in zip(i[hit], j[hit])}
    return out


_JAMMED: dict[tuple, Any] = {}   # key -> Packing


def jammed_packing(shape, alpha, n, seed, vtol=1e-12, **kwargs):
    """A converged :func:`pyjam.jam` packing, computed once per argument set (a copy each call).

    Raises AssertionError if the run does not converge or warns.
    """
    from .protocol import jam
    key = (shape, float(alpha), int(n), int(seed), float(vtol), tuple(sorted(kwargs.items())))
    if key not in _JAMMED:
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            p = jam(shape, alpha, n, seed, vtol, **kwargs)
        if p.jam_result is None or not p.jam_result.converged:
            raise AssertionError("no jam_result" if p.jam_result is None else p.jam_result.message)
        _JAMMED[key] = p
    return _JAMMED[key].copy()


def find_seed(make, predicate, seeds=range(1, 41)):
    """The first seed whose state has a property: ``(seed, make(seed))`` with ``predicate(make(seed))`` true.

    Parameters
    ----------
    make : callable
        ``make(seed)`` builds a state (deterministically).
    predicate : callable
        ``predicate(state)`` -> bool.
    seeds : iterable of int
        Searched in order.

    Raises
    ------
    LookupError
        No seed qualifies (the message lists how many were tried).
    """
    tried = 0
    for seed in seeds:
        tried += 1
        state = make(seed)
        if predicate(state):
            return seed, state
    raise LookupError(f"find_seed: none of {tried} seeds gave a state with the property asked for")


def dense_packing(shape, alpha, n=30, phi=0.9, seed=1, strain=0.0):
    """A random packing with many deep and shallow overlaps (``random_packing`` at a high phi)."""
    from .packing import random_packing
    p = random_packing(shape, alpha, n, phi, seed)
    p.strain = strain
    return p
