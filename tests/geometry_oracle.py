"""Independent geometric oracles for the contact distance of two ellipses.

Nothing here uses the Perram-Wertheim function or its parameter lambda; the
oracles are built from elementary convex geometry so that they can check
``pyjam.contact_distance`` without sharing its derivation.

Conventions (``docs/conventions.md``): ``a`` and ``b`` are the FULL
major and minor axes (semi-axes ``a/2``, ``b/2``), ``theta`` is the angle of
the major axis from +x, counter-clockwise, and ``rij = r_i - r_j``.

Minkowski-sum construction
--------------------------
Ellipse ``i`` (centre at the origin) touches ellipse ``j`` whose centre is at
``-s u`` (``u = rij/|rij|``) exactly when ``s u`` lies on the boundary of the
Minkowski sum ``K = E_i (+) (-E_j) = E_i (+) E_j`` (ellipses are centrally
symmetric).  With the semi-axis shape matrix
``A = R(theta) diag((a/2)^2, (b/2)^2) R(theta)^T`` an ellipse has

* support function ``h(n) = sqrt(n^T A n)``,
* boundary point with outward unit normal ``n``: ``x(n) = A n / h(n)``,

and support functions and boundary points add under Minkowski sums:
``h_K = h_i + h_j``, ``x_K(n) = x_i(n) + x_j(n)``.  Work in the frame where
``u = (1, 0)`` and write ``n = (cos phi, sin phi)``.  The boundary point of
``K`` on the ray ``+u`` is ``x_K(phi*)`` where ``phi*`` is the unique root of
``y_K(phi) = 0`` in ``(-pi/2, pi/2)`` (there ``x_K . u > 0``; on the other
half-circle lies the root for ``-u``).  The contact distance is
``sigma = |x_K(phi*)|``.

For the numerics we use the equivalent radial-function form

    sigma = min over phi in (-pi/2, pi/2) of (h_i(phi) + h_j(phi)) / cos(phi),

(every point ``s u`` of ``K`` satisfies ``s cos(phi) <= h_K(phi)``, with
equality at the normal of the boundary point), whose minimiser is ``phi*``.
Because it is *stationary* at ``phi*`` an error ``d`` in the root costs only
``O(d^2)`` in sigma, so the float64 result is accurate to a few ulp.

Touching gap
------------
``touching_gap`` is a second, cruder but fully independent check: place
``r_i = 0`` and ``r_j(s) = -s u`` and return the minimum over the boundary of
``j`` of the implicit function of ``i``, ``x^T A_i^{-1} x - 1``.  It is zero
when the ellipses touch, negative when they overlap slightly, positive when
they are apart.  (For ``s`` far below sigma and a ``j`` that swallows ``i``
the boundary of ``j`` may leave ``i`` again; use it only near contact.)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

__all__ = [
    "contact_distance_minkowski",
    "contact_distance_minkowski_many",
    "contact_distance_minkowski_mp",
    "minkowski_contact_point",
    "touching_gap",
]

_N_SAMPLES = 721  # phi grid on [-pi/2, pi/2] (0.25 degree spacing)


def _check_inputs(rij, theta_i, theta_j, a_i, b_i, a_j, b_j):
    rij = np.asarray(rij, dtype=float)
    if rij.shape != (2,):
        raise ValueError(f"rij must have shape (2,), got {rij.shape}")
    values = dict(theta_i=theta_i, theta_j=theta_j, a_i=a_i, b_i=b_i, a_j=a_j, b_j=b_j)
    values = {k: float(v) for k, v in values.items()}
    if not np.all(np.isfinite(rij)) or not np.any(rij != 0.0):
        raise ValueError(f"rij must be finite and nonzero, got {rij}")
    for k, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"{k} must be finite, got {v}")
    for k in ("b_i", "b_j"):
        if values[k] <= 0.0:
            raise ValueError(f"{k} must be positive, got {values[k]}")
    if values["a_i"] < values["b_i"]:
        raise ValueError("a_i must be >= b_i (a is the major axis)")
    if values["a_j"] < values["b_j"]:
        raise ValueError("a_j must be >= b_j (a is the major axis)")
    return rij, values


def _ellipse_support(phi, theta, p, q):
    """Support function h and boundary point (x, y) of one ellipse.

    ``p = (a/2)^2``, ``q = (b/2)^2``; ``phi`` the direction of the normal and
    ``theta`` the major-axis angle, both in the working frame.
    """
    c = np.cos(phi - theta)
    s = np.sin(phi - theta)
    h = np.sqrt(p * c * c + q * s * s)
    # A n in the body frame is (p c, q s); rotate back by theta.
    ct, st = math.cos(theta), math.sin(theta)
    x = (ct * p * c - st * q * s) / h
    y = (st * p * c + ct * q * s) / h
    return h, x, y


def _minkowski_parts(rij, theta_i, theta_j, a_i, b_i, a_j, b_j):
    """Frame rotation and the functions of phi used by the Minkowski oracle."""
    psi = math.atan2(rij[1], rij[0])
    # Scale lengths by the larger minor axis: sigma is homogeneous of degree 1.
    scale = max(b_i, b_j)
    ti, tj = theta_i - psi, theta_j - psi
    pi_, qi = (0.5 * a_i / scale) ** 2, (0.5 * b_i / scale) ** 2
    pj, qj = (0.5 * a_j / scale) ** 2, (0.5 * b_j / scale) ** 2

    def boundary(phi):
        hi, xi, yi = _ellipse_support(phi, ti, pi_, qi)
        hj, xj, yj = _ellipse_support(phi, tj, pj, qj)
        return hi + hj, xi + xj, yi + yj

    return psi, scale, boundary


def _find_root_phi(boundary):
    """The normal angle phi* in (-pi/2, pi/2) whose boundary point lies on +u."""
    half = 0.5 * math.pi
    phis = np.linspace(-half, half, _N_SAMPLES)
    _, xs, ys = boundary(phis)
    # y(-pi/2) < 0 < y(pi/2) always (x.n = h > 0); the Gauss map of a smooth
    # strictly convex body is monotone, so there is exactly one sign change.
    ys[0], ys[-1] = -1.0, 1.0
    exact = np.flatnonzero((ys == 0.0) & (xs > 0.0))
    if exact.size:
        return float(phis[exact[0]])
    k = np.flatnonzero((ys[:-1] < 0.0) & (ys[1:] > 0.0))
    if k.size != 1:  # pragma: no cover - would mean a non-convex sum
        raise RuntimeError(f"expected one bracket, found {k.size}")
    lo, hi = float(phis[k[0]]), float(phis[k[0] + 1])

    def f(phi):
        return float(boundary(phi)[2])

    return brentq(f, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)


def minkowski_contact_point(rij, theta_i, theta_j, a_i, b_i, a_j, b_j):
    """Details of the Minkowski construction, for tests of the oracle itself.

    Returns a dict with ``phi`` (normal angle of the contact in the lab frame),
    ``sigma_radial`` (the stationary form ``(h_i + h_j)/cos``), ``sigma_norm``
    (``|x_i(n) + x_j(n)|``), ``cross`` and ``dot`` (``x x u`` and ``x . u``,
    lengths in the units of the input).
    """
    rij, v = _check_inputs(rij, theta_i, theta_j, a_i, b_i, a_j, b_j)
    psi, scale, boundary = _minkowski_parts(rij, **v)
    phi = _find_root_phi(boundary)
    h, x, y = boundary(phi)
    return dict(
        phi=phi + psi,
        sigma_radial=scale * float(h) / math.cos(phi),
        sigma_norm=scale * math.hypot(float(x), float(y)),
        cross=scale * float(y),
        dot=scale * float(x),
    )


def contact_distance_minkowski(rij, theta_i, theta_j, a_i, b_i, a_j, b_j) -> float:
    """Contact distance sigma_ij of two ellipses from the Minkowski sum.

    Parameters
    ----------
    rij : sequence of 2 floats
        ``r_i - r_j``; only its direction matters.
    theta_i, theta_j : float
        Major-axis angles (counter-clockwise from +x).
    a_i, b_i, a_j, b_j : float
        FULL major and minor axes.

    Returns
    -------
    float
        The centre distance along ``rij`` at which the ellipses touch.
    """
    rij, v = _check_inputs(rij, theta_i, theta_j, a_i, b_i, a_j, b_j)
    psi, scale, boundary = _minkowski_parts(rij, **v)
    phi = _find_root_phi(boundary)
    h, _, _ = boundary(phi)
    return scale * float(h) / math.cos(phi)


def contact_distance_minkowski_many(rij, theta_i, theta_j, a_i, b_i, a_j, b_j):
    """Element-by-element ``contact_distance_minkowski`` over broadcast arrays.

    ``rij`` has shape ``[..., 2]``; the other arguments broadcast against
    ``rij.shape[:-1]``.  Returns an array of that shape.
    """
    rij = np.asarray(rij, dtype=float)
    if rij.ndim < 1 or rij.shape[-1] != 2:
        raise ValueError(f"rij must have shape (..., 2), got {rij.shape}")
    rx, ry, ti, tj, ai, bi, aj, bj = np.broadcast_arrays(
        rij[..., 0], rij[..., 1], theta_i, theta_j, a_i, b_i, a_j, b_j
    )
    out = np.empty(rx.shape)
    for idx in np.ndindex(rx.shape):
        out[idx] = contact_distance_minkowski(
            (rx[idx], ry[idx]), ti[idx], tj[idx], ai[idx], bi[idx], aj[idx], bj[idx]
        )
    return out


def contact_distance_minkowski_mp(rij, theta_i, theta_j, a_i, b_i, a_j, b_j, dps=40):
    """The same construction in mpmath arithmetic with ``dps`` digits.

    Used only to measure the accuracy of the float64 oracle; needs mpmath.
    Returns an ``mpmath.mpf``.
    """
    import mpmath as mp

    rij, v = _check_inputs(rij, theta_i, theta_j, a_i, b_i, a_j, b_j)
    with mp.workdps(dps):
        psi = mp.atan2(mp.mpf(rij[1]), mp.mpf(rij[0]))
        ti, tj = mp.mpf(v["theta_i"]) - psi, mp.mpf(v["theta_j"]) - psi
        pi_, qi = (mp.mpf(v["a_i"]) / 2) ** 2, (mp.mpf(v["b_i"]) / 2) ** 2
        pj, qj = (mp.mpf(v["a_j"]) / 2) ** 2, (mp.mpf(v["b_j"]) / 2) ** 2

        def part(phi, t, p, q):
            c, s = mp.cos(phi - t), mp.sin(phi - t)
            h = mp.sqrt(p * c * c + q * s * s)
            return h, (mp.sin(t) * p * c + mp.cos(t) * q * s) / h

        def y(phi):
            return part(phi, ti, pi_, qi)[1] + part(phi, tj, pj, qj)[1]

        # Bracket from the float64 root, then bisection-safe Anderson steps.
        _, _, boundary = _minkowski_parts(rij, **v)
        phi0 = _find_root_phi(boundary)
        width = mp.mpf("1e-6")
        lo, hi = mp.mpf(phi0) - width, mp.mpf(phi0) + width
        if not (y(lo) < 0 < y(hi)):
            lo, hi = -mp.pi / 2, mp.pi / 2
        phi = mp.findroot(y, (lo, hi), solver="anderson")
        h = part(phi, ti, pi_, qi)[0] + part(phi, tj, pj, qj)[0]
        return h / mp.cos(phi)


def touching_gap(rij, theta_i, theta_j, a_i, b_i, a_j, b_j, s):
    """Minimum of ellipse i's implicit function over ellipse j's boundary.

    Ellipse ``i`` sits at the origin, ellipse ``j`` at ``r_j(s) = -s u`` with
    ``u = rij/|rij|`` (so that ``r_i - r_j = s u``).  Returns
    ``min_t g(x_j(t))`` with ``g(x) = x^T A_i^{-1} x - 1`` in units where
    ``g`` is dimensionless: 0 at contact (``s = sigma``), < 0 for a slight
    overlap (``s`` a little below sigma), > 0 for separated ellipses.
    The boundary of ``j`` is sampled at 720 points and the best local minima
    are refined with a bounded Brent search.
    """
    rij, v = _check_inputs(rij, theta_i, theta_j, a_i, b_i, a_j, b_j)
    u = rij / math.hypot(rij[0], rij[1])
    ci, si = math.cos(v["theta_i"]), math.sin(v["theta_i"])
    cj, sj = math.cos(v["theta_j"]), math.sin(v["theta_j"])
    ha_i, hb_i = 0.5 * v["a_i"], 0.5 * v["b_i"]
    ha_j, hb_j = 0.5 * v["a_j"], 0.5 * v["b_j"]
    # Centre of j expressed in i's body frame, and j's axes in that frame.
    cx, cy = -s * u[0], -s * u[1]
    ccx, ccy = ci * cx + si * cy, -si * cx + ci * cy
    dc, ds = ci * cj + si * sj, ci * sj - si * cj  # cos, sin of theta_j - theta_i

    def g(t):
        ex, ey = ha_j * np.cos(t), hb_j * np.sin(t)
        px = ccx + dc * ex - ds * ey
        py = ccy + ds * ex + dc * ey
        return (px / ha_i) ** 2 + (py / hb_i) ** 2 - 1.0

    n = 720
    ts = np.arange(n) * (2.0 * math.pi / n)
    gs = g(ts)
    dt = 2.0 * math.pi / n
    # Local minima of the periodic sample, best first (at most 4 refined).
    is_min = (gs <= np.roll(gs, 1)) & (gs <= np.roll(gs, -1))
    cands = np.flatnonzero(is_min)
    cands = cands[np.argsort(gs[cands])][:4]
    best = float(gs.min())
    for k in cands:
        res = minimize_scalar(
            lambda t: float(g(t)),
            bounds=(ts[k] - dt, ts[k] + dt),
            method="bounded",
            options=dict(xatol=1e-13, maxiter=500),
        )
        best = min(best, float(res.fun))
    return best
