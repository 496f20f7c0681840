"""Single-particle and pair geometry: areas and the ellipse contact distance.

Conventions (docs/conventions.md): axes are FULL lengths, ``b`` the minor
axis and ``a = alpha * b`` the major axis; ``theta`` is the angle of the major
axis from +x, counter-clockwise; ``rij = r_i - r_j``.
"""
from __future__ import annotations

import warnings

import numpy as np

from . import _core
from ._validate import SHAPES, check_alpha, check_shape

__all__ = ["contact_distance", "particle_area", "minimum_image", "squared_distance_ratios", "SHAPES",
           "DEFAULT_NEWTON_TOL", "DEFAULT_NEWTON_MAXIT"]

#: Default convergence criterion of the Perram-Wertheim Newton iteration:
#: stop when the last update of lambda is below this (see benchmarks/).
DEFAULT_NEWTON_TOL = 1e-10
#: Default cap on Newton updates; the bracketed iteration needs about 3-6.
DEFAULT_NEWTON_MAXIT = 60

_api = _core.pyjam_api


def particle_area(shape: str, alpha: float, b) -> np.ndarray:
    """Area of one particle.

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    alpha : float
        Aspect ratio a/b (>= 1; <= 2 for dimers; 1 for disks).
    b : float or array_like
        Minor axis (FULL length; the monomer diameter for dimers).

    Returns
    -------
    ndarray or float
        Ellipse ``pi a b / 4``; dimer: two disks of diameter b at centre
        distance ``(alpha - 1) b`` minus their lens,
        ``(pi b^2 / 2) [1 - (arccos(alpha - 1) - (alpha - 1) sqrt(alpha (2 - alpha))) / pi]``;
        disk ``pi b^2 / 4``. Units of b^2.
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    b = np.asarray(b, dtype=float)
    if shape == "dimer":
        x = alpha - 1.0
        lens = (np.arccos(x) - x * np.sqrt(alpha * (2.0 - alpha))) / np.pi
        return 0.5 * np.pi * b * b * (1.0 - lens)
    return 0.25 * np.pi * alpha * b * b


def _broadcast_pair_args(rij, theta_i, theta_j, a_i, b_i, a_j, b_j):
    r = np.asarray(rij, dtype=float)
    if r.ndim < 1 or r.shape[-1] != 2:
        raise ValueError(f"rij must have shape (..., 2), got {r.shape}")
    batch = r.shape[:-1]
    names = ("theta_i", "theta_j", "a_i", "b_i", "a_j", "b_j")
    vals = []
    for name, v in zip(names, (theta_i, theta_j, a_i, b_i, a_j, b_j)):
        arr = np.asarray(v, dtype=float)
        try:
            arr = np.broadcast_to(arr, batch)
        except ValueError:
            raise ValueError(f"{name} of shape {arr.shape} does not broadcast against "
                             f"rij.shape[:-1] = {batch}") from None
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or infinite values")
        vals.append(arr)
    if not np.all(np.isfinite(r)):
        raise ValueError("rij contains NaN or infinite values")
    if np.any(np.all(r == 0.0, axis=-1)):   # not r.r == 0: that under/overflows for tiny/huge r
        raise ValueError("rij must be nonzero: the contact distance along a zero separation is undefined")
    ti, tj, ai, bi, aj, bj = vals
    for name, b in (("b_i", bi), ("b_j", bj)):
        if np.any(b <= 0.0):
            raise ValueError(f"{name} must be positive")
    if np.any(ai < bi):
        raise ValueError("a_i must be >= b_i (a is the FULL major axis, b the minor)")
    if np.any(aj < bj):
        raise ValueError("a_j must be >= b_j (a is the FULL major axis, b the minor)")
    return r, batch, vals


def contact_distance(rij, theta_i, theta_j, a_i, b_i, a_j, b_j, *,
                     tol: float = DEFAULT_NEWTON_TOL, maxit: int = DEFAULT_NEWTON_MAXIT,
                     return_derivatives: bool = False):
    r"""Contact distance :math:`\sigma_{ij}` of two ellipses (Perram-Wertheim).

    The centre-to-centre distance at which ellipses i and j touch when moved
    along ``rij`` with their orientations fixed:
    :math:`r_{ij}/\sigma_{ij} = \sqrt{\max_\lambda F(\lambda)}` with
    :math:`F = \lambda(1-\lambda)\, r^T[(1-\lambda)A + \lambda B]^{-1} r`
    (Perram & Wertheim, J. Comp. Phys. 58, 409 (1985); the seed's Eqs. 8-11).
    The maximum is found by a bracketed Newton iteration in Fortran; the
    whole batch is one call.

    Parameters
    ----------
    rij : array_like, shape (..., 2)
        Separation ``r_i - r_j`` (nonzero). Only its direction matters.
    theta_i, theta_j : array_like
        Orientations (radians, major axis from +x, counter-clockwise),
        broadcast against ``rij.shape[:-1]``.
    a_i, b_i, a_j, b_j : array_like
        FULL major and minor axes (``a >= b > 0``), broadcast likewise.
    tol : float, optional
        Newton stops when the last update of lambda is at most ``tol`` (> 0).
    maxit : int, optional
        Cap on Newton updates (>= 1); exceeding it emits a RuntimeWarning.
    return_derivatives : bool, optional
        Also return ``dsigma/drij`` (..., 2), ``dsigma/dtheta_i`` and
        ``dsigma/dtheta_j`` (...).

    Returns
    -------
    sigma : ndarray, shape rij.shape[:-1]
        Contact distance, in the units of the axes.
    """
    r, batch, (ti, tj, ai, bi, aj, bj) = _broadcast_pair_args(rij, theta_i, theta_j, a_i, b_i, a_j, b_j)
    m = int(np.prod(batch, dtype=np.int64))
    if m == 0:
        empty = np.zeros(batch)
        return (empty, np.zeros(batch + (2,)), empty.copy(), empty.copy()) if return_derivatives else empty
    flat = lambda x: np.ascontiguousarray(x.reshape(m))  # noqa: E731
    if not (isinstance(maxit, (int, np.integer)) and not isinstance(maxit, bool) and 1 <= maxit < 2**31):
        raise ValueError(f"maxit must be a positive integer, got {maxit!r}")
    if not (np.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be positive and finite, got {tol!r}")
    sigma, lam, iters, dsdr, dsdti, dsdtj, bad, info = _api.contact_distance(
        np.ascontiguousarray(r.reshape(m, 2)).T, flat(ti), flat(tj), flat(ai), flat(bi), flat(aj), flat(bj),
        float(tol), int(maxit))
    if info != 0:   # the core's checks (e.g. axes a_i = 1e300 against b_i = 1)
        text = bytes(_api.status_message(int(info))).decode("ascii").strip()
        raise ValueError(f"contact_distance: {text} (pair {np.unravel_index(bad - 1, batch)})" if bad > 0
                         else f"contact_distance: {text}")
    if np.any(iters > maxit):
        warnings.warn(f"Perram-Wertheim Newton iteration did not reach tol={tol} within maxit={maxit} "
                      f"for {int(np.sum(iters > maxit))} of {m} pairs", RuntimeWarning, stacklevel=2)
    sigma = sigma.reshape(batch)
    if not return_derivatives:
        return sigma
    return sigma, dsdr.T.reshape(batch + (2,)), dsdti.reshape(batch), dsdtj.reshape(batch)


def minimum_image(d, box, strain=0.0):
    """Lees-Edwards minimum image of separations ``d`` (..., 2), as in the Fortran core.

    The image across the top boundary is shifted by ``+strain * box`` in x
    (only the strain modulo 1 matters). Returns a new array.
    """
    d = np.array(d, dtype=float)
    g = strain - np.floor(strain + 0.5)
    ny = np.round(d[..., 1] / box)
    d[..., 1] -= ny * box
    d[..., 0] -= ny * g * box
    d[..., 0] -= np.round(d[..., 0] / box) * box
    return d


def squared_distance_ratios(shape, d, theta_i, theta_j, a_i, b_i, a_j, b_j):
    """``(r / sigma)^2`` for pairs at minimum-image separations ``d`` (m, 2).

    Values below 1 overlap. Returns shape (m, 1) for disks and ellipses and
    (m, 4) for dimers (each monomer pair). A slow NumPy path for
    configuration-level checks (random sequential addition, finite-difference
    steps), not for the energy loop.
    """
    d = np.asarray(d, dtype=float)
    r2 = np.sum(d * d, axis=1)
    if shape == "ellipse":
        out = np.zeros(r2.shape)
        ok = r2 > 0
        if np.any(ok):
            sig = contact_distance(d[ok], np.broadcast_to(theta_i, r2.shape)[ok],
                                   np.broadcast_to(theta_j, r2.shape)[ok], np.broadcast_to(a_i, r2.shape)[ok],
                                   np.broadcast_to(b_i, r2.shape)[ok], np.broadcast_to(a_j, r2.shape)[ok],
                                   np.broadcast_to(b_j, r2.shape)[ok])
            out[ok] = r2[ok] / sig ** 2
        return out[:, None]
    sig2 = (0.5 * (np.asarray(b_i) + np.asarray(b_j))) ** 2
    if shape == "disk":
        return (r2 / sig2)[:, None]
    ui = np.column_stack([np.cos(theta_i), np.sin(theta_i)]) * (0.5 * (a_i - b_i))[..., None]
    uj = np.column_stack([np.cos(theta_j), np.sin(theta_j)]) * (0.5 * (a_j - b_j))[..., None]
    cols = []
    for si in (1.0, -1.0):
        for sj in (1.0, -1.0):
            m = d + si * ui - sj * uj
            cols.append(np.sum(m * m, axis=1) / sig2)
    return np.column_stack(cols)
