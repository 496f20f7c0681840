"""Single-particle and pair geometry: areas and the ellipse contact distance.

Conventions (docs/conventions.md): axes are FULL lengths, ``b`` the minor
axis and ``a = alpha * b`` the major axis; ``theta`` is the angle of the major
axis from +x, counter-clockwise; ``rij = r_i - r_j``.
"""
from __future__ import annotations

from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from . import shapes as _shapes
from . import space as _space
from ._validate import SHAPES, check_int, check_positive_scalar
from .errors import check_on_failure, report_failure

__all__ = ["contact_distance", "particle_area", "minimum_image", "squared_distance_ratios", "SHAPES",
           "DEFAULT_PW_TOL", "DEFAULT_PW_MAXIT", "MAX_LENGTH_RATIO"]

#: Default convergence criterion of the Perram-Wertheim solve (a bracketed Newton
#: iteration on lambda): stop when the last update of lambda is below this
#: (error against time: benchmarks/results/core.json).
DEFAULT_PW_TOL = 1e-10
#: Default cap on the Perram-Wertheim solve's Newton updates.
DEFAULT_PW_MAXIT = 60
#: Largest accepted ratio of a major axis to the smaller minor axis of a pair,
#: the core's limit (pyjam_checks::check_pair): within it, every product of the
#: scaled Perram-Wertheim solve (up to eighth powers) stays a normal number.
MAX_LENGTH_RATIO = 2.0**100

_api = _core.pyjam_api


def particle_area(shape: str, alpha: float, b: ArrayLike) -> float | np.ndarray:
    """Area of one particle (units of b^2); see :func:`pyjam.shapes.particle_area`."""
    return _shapes.particle_area(shape, alpha, b)


def _real_array(name: str, value: ArrayLike) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):   # ragged or unconvertible input
        raise ValueError(f"{name} must be a real array") from None
    if arr.dtype.kind not in "iuf":
        what = {"c": "complex", "b": "boolean"}.get(arr.dtype.kind, f"dtype {arr.dtype}")
        raise ValueError(f"{name} must be real, got {what} input")
    return arr.astype(float)


def _broadcast_pair_args(rij: ArrayLike, theta_i: ArrayLike, theta_j: ArrayLike, a_i: ArrayLike, b_i: ArrayLike,
                         a_j: ArrayLike, b_j: ArrayLike) -> tuple[np.ndarray, tuple[int, ...], list[np.ndarray]]:
    r = _real_array("rij", rij)
    if r.ndim < 1 or r.shape[-1] != 2:
        raise ValueError(f"rij must have shape (..., 2), got {r.shape}")
    batch = r.shape[:-1]
    names = ("theta_i", "theta_j", "a_i", "b_i", "a_j", "b_j")
    vals = []
    for name, v in zip(names, (theta_i, theta_j, a_i, b_i, a_j, b_j)):
        arr = _real_array(name, v)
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
    # sigma is homogeneous in the axes: only their ratios must stay representable
    small = np.minimum(bi, bj)
    for name, a in (("a_i", ai), ("a_j", aj)):
        bad = a / MAX_LENGTH_RATIO > small
        if np.any(bad):
            k = np.unravel_index(int(np.argmax(bad)), batch) if batch else ()
            raise ValueError(f"{name} = {a[k]:.3g} is more than 2^100 times the smaller minor axis "
                             f"({small[k]:.3g}): the axes of a pair must lie within a factor 2^100 of each other "
                             "for the contact function to be evaluated in double precision")
    return r, batch, vals


@overload
def contact_distance(rij: ArrayLike, theta_i: ArrayLike, theta_j: ArrayLike, a_i: ArrayLike, b_i: ArrayLike,
                     a_j: ArrayLike, b_j: ArrayLike, *, tol: float = ..., maxit: int = ...,
                     return_derivatives: Literal[False] = ..., on_failure: str = ...) -> np.ndarray: ...
@overload
def contact_distance(rij: ArrayLike, theta_i: ArrayLike, theta_j: ArrayLike, a_i: ArrayLike, b_i: ArrayLike,
                     a_j: ArrayLike, b_j: ArrayLike, *, tol: float = ..., maxit: int = ...,
                     return_derivatives: Literal[True], on_failure: str = ...
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...
def contact_distance(rij: ArrayLike, theta_i: ArrayLike, theta_j: ArrayLike, a_i: ArrayLike, b_i: ArrayLike,
                     a_j: ArrayLike, b_j: ArrayLike, *,
                     tol: float = DEFAULT_PW_TOL, maxit: int = DEFAULT_PW_MAXIT,
                     return_derivatives: bool = False,
                     on_failure: str = "warn") -> np.ndarray | tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Contact distance :math:`\sigma_{ij}` of two ellipses (Perram-Wertheim).

    The centre-to-centre distance at which ellipses i and j touch when moved
    along ``rij`` with their orientations fixed:
    :math:`r_{ij}/\sigma_{ij} = \sqrt{\max_\lambda F(\lambda)}` with
    :math:`F = \lambda(1-\lambda)\, r^T[(1-\lambda)A + \lambda B]^{-1} r`
    (Perram & Wertheim, J. Comp. Phys. 58, 409 (1985); the paper's Eqs. 8-11).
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
        FULL major and minor axes (``a >= b > 0``), broadcast likewise. Any
        absolute scale is accepted (sigma is homogeneous in the axes); a major
        axis more than ``MAX_LENGTH_RATIO`` (2^100) times the smaller minor axis
        is refused.
    tol : float, optional
        Newton stops when the last update of lambda is at most ``tol`` (> 0).
    maxit : int, optional
        Cap on Newton updates (>= 1); a pair that exceeds it is reported
        according to ``on_failure``.
    return_derivatives : bool, optional
        Also return ``dsigma/drij`` (..., 2), ``dsigma/dtheta_i`` and
        ``dsigma/dtheta_j`` (...).
    on_failure : {"warn", "raise"}
        A pair whose Newton iteration hits ``maxit``: :class:`pyjam.ConvergenceWarning`
        or :class:`pyjam.ConvergenceError` (:mod:`pyjam.errors`).

    Returns
    -------
    sigma : ndarray, shape rij.shape[:-1]
        Contact distance, in the units of the axes.
    """
    tol = check_positive_scalar("tol", tol)
    maxit = check_int("maxit", maxit, minimum=1)
    if maxit >= 2**31:
        raise ValueError(f"maxit must be below 2^31, got {maxit}")
    on_failure = check_on_failure(on_failure)
    r, batch, (ti, tj, ai, bi, aj, bj) = _broadcast_pair_args(rij, theta_i, theta_j, a_i, b_i, a_j, b_j)
    m = int(np.prod(batch, dtype=np.int64))
    if m == 0:
        empty = np.zeros(batch)
        return (empty, np.zeros(batch + (2,)), empty.copy(), empty.copy()) if return_derivatives else empty
    # the core solves on lengths and separations scaled by exact powers of two
    # (pyjam_contact::pw_contact_distance): any absolute scale is representable
    flat = lambda x: np.ascontiguousarray(x.reshape(m))  # noqa: E731
    sigma, lam, iters, dsdr, dsdti, dsdtj, bad, info = _api.contact_distance(
        np.ascontiguousarray(r.reshape(m, 2)).T, flat(ti), flat(tj), flat(ai), flat(bi), flat(aj), flat(bj),
        tol, maxit)
    if info != 0:   # the core's own checks; the ones above make this a bug report
        text = bytes(_api.status_message(int(info))).decode("ascii").strip()
        raise ValueError(f"contact_distance: {text} (pair {np.unravel_index(bad - 1, batch)})" if bad > 0
                         else f"contact_distance: {text}")
    if np.any(iters > maxit):
        report_failure(f"contact_distance: Perram-Wertheim Newton iteration did not reach tol={tol} within "
                       f"maxit={maxit} for {int(np.sum(iters > maxit))} of {m} pairs", on_failure)
    sigma = sigma.reshape(batch)
    if not return_derivatives:
        return sigma
    return sigma, dsdr.T.reshape(batch + (2,)), dsdti.reshape(batch), dsdtj.reshape(batch)


def minimum_image(d: ArrayLike, box: float, strain: float = 0.0) -> np.ndarray:
    """Lees-Edwards minimum image of separations ``d`` (..., 2); see :func:`pyjam.space.minimum_image`."""
    return _space.minimum_image(d, box, strain)


def squared_distance_ratios(shape: str, d: ArrayLike, theta_i: np.ndarray, theta_j: np.ndarray, a_i: np.ndarray,
                            b_i: np.ndarray, a_j: np.ndarray, b_j: np.ndarray) -> np.ndarray:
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
