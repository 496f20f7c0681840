r"""Compression above jamming and linear response: Hessian, shear modulus, modes.

Linear shear modulus of a relaxed packing (the non-affine response),

.. math:: G = L^{-2}\left(\frac{\partial^2 E}{\partial\gamma^2}
          - \Xi^T H^+ \Xi\right),\qquad
          H = \nabla_q^2 V,\quad \Xi = \frac{\partial \nabla_q V}{\partial \gamma},

where the strain enters through the affine simple-shear map of the paper's
Eqs. 2-3 (centres ``x -> x + gamma y``, orientations ``cot theta -> cot theta
+ gamma``, Lees-Edwards images shifted by ``gamma L``), ``H^+`` is the
pseudo-inverse on the subspace orthogonal to the zero modes (global
translations, and any mode with an eigenvalue below ``zero_tol`` times the
largest), and rattlers (recursively, fewer than 3 contacts) are removed with
all their coordinates.

How the derivatives are obtained: ``H`` and ``Xi`` are **central
differences of the analytic gradient** (one Fortran call per evaluation),
with a step much smaller than the smallest contact overlap, so that no
contact opens or closes inside the stencil (the energy is then a smooth
function there); ``d^2E/dgamma^2`` is the central difference of the
analytic ``dE/dgamma`` (the asymmetric virial plus the torque term of the
rotation rule). ``tests/test_response.py`` checks the Hessian of disks and
dimers against closed-form pair Hessians, and ``benchmarks/`` reports the
error against the step.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import shapes
from ._validate import check_int, check_positive_scalar
from .errors import check_on_failure, report_failure
from .geometry import minimum_image, squared_distance_ratios
from .minimize import METHODS, minimize
from .packing import affine_shear, rescale_to  # noqa: F401  (rescale_to: kept importable from here)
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


@dataclasses.dataclass
class Hessian:
    """Dense Hessian of the energy in the coordinates of the non-rattlers.

    Attributes
    ----------
    matrix : ndarray (M, M)
        d^2 V / dq dq, q = (x_i, y_i[, theta_i]) of the kept particles, in that order.
    xi : ndarray (M,)
        d (dV/dq) / d gamma along the affine shear.
    e_gg : float
        d^2 E / d gamma^2 along the affine shear.
    particles : ndarray of int
        Kept (non-rattler) particles.
    dof : int
        Coordinates per particle (2 disks, 3 otherwise).
    step : float
        Finite-difference step used.
    """
    matrix: np.ndarray
    xi: np.ndarray
    e_gg: float
    particles: np.ndarray
    dof: int
    step: float


def _dE_dgamma(p):
    """dE/dgamma along the affine shear path (asymmetric virial + rotation-rule torque term)."""
    c = p.contacts()
    s = -float(np.sum(c.force[:, 0] * c.rij[:, 1]))
    if p.rotational:
        g = p.gradient()
        s += float(np.sum(g[:, 2] * (-np.sin(p.angles) ** 2)))
    return s


def _without(packing, keep):
    """The packing restricted to particles ``keep`` (same box and strain)."""
    from .packing import Packing
    return Packing(packing.shape, packing.alpha, packing.positions[keep], packing.angles[keep],
                   np.asarray(packing.sizes)[keep], packing.box, packing.strain,
                   newton_tol=packing.newton_tol, newton_maxit=packing.newton_maxit, skin=packing.skin)


def _min_gap(p):
    """Smallest relative gap r/sigma - 1 over non-overlapping nearby pairs (inf if none)."""
    a, b = p.major_axes, np.asarray(p.sizes)
    i, j = np.triu_indices(p.n, 1)
    d = minimum_image(p.positions[i] - p.positions[j], p.box, p.strain)
    near = np.hypot(d[:, 0], d[:, 1]) < 0.5 * (a[i] + a[j]) + 1e-9
    i, j, d = i[near], j[near], d[near]
    ratio = np.sqrt(squared_distance_ratios(p.shape, d, p.angles[i], p.angles[j], a[i], b[i], a[j], b[j]))
    gaps = ratio[ratio >= 1.0] - 1.0
    return float(gaps.min()) if gaps.size else np.inf


def hessian(packing, *, step=None, rattler_threshold=3, include_rattlers=False):
    """Hessian, mixed strain derivative and d^2E/dgamma^2 by central differences.

    Rattlers (recursively, fewer than ``rattler_threshold`` contacts) are
    deleted from the system first, so that they neither carry coordinates nor
    touch the kept particles inside the difference stencil.

    Parameters
    ----------
    packing : Packing
        Should be at force balance (a relaxed packing) with a contact network.
    step : float, optional
        Finite-difference step for coordinates and strain. Default
        ``0.5 * min(smallest overlap, smallest gap) * smallest size``, clipped
        to [1e-9, 1e-6]: no contact opens or closes inside the stencil, and
        the rounding error (relative error of G about 4e-14 / step, e.g. 4e-6
        at a step of 1e-8) stays as small as that allows
        (benchmarks/results/response.md).
    """
    stats = packing.contact_statistics(rattler_threshold)
    keep = np.arange(packing.n) if include_rattlers else np.flatnonzero(~stats["rattlers"])
    if keep.size < 2 or stats["n_contacts"] == 0:
        raise ValueError("the packing has no contact network (every particle is a rattler): it is not jammed, "
                         "and its Hessian and shear modulus are zero")
    p = packing.copy() if include_rattlers else _without(packing, keep)
    c = p.contacts()
    if step is None:
        hmin = float(c.overlap.min()) if len(c) else 1.0
        lim = min(hmin, _min_gap(p))
        step = float(np.clip(0.5 * lim * float(np.min(p.sizes)), 1e-9, 1e-6))
    d = p.dof_per_particle
    model = p.model()
    q0 = p.coordinates()
    rl = np.ones(p.n)
    m = p.n * d
    H = np.empty((m, m))
    col = 0
    for i in range(p.n):
        for k in range(d):
            qp = q0.copy()
            qp[i, k] += step
            gp = model.energy_gradient(qp, rl)[1].ravel()
            qm = q0.copy()
            qm[i, k] -= step
            gm = model.energy_gradient(qm, rl)[1].ravel()
            H[:, col] = (gp - gm) / (2 * step)
            col += 1
    H = 0.5 * (H + H.T)
    # strain derivatives along the affine path
    sp = affine_shear(p.copy(), step)
    sm = affine_shear(p.copy(), -step)
    gp = sp.gradient()[:, :d].ravel()
    gm = sm.gradient()[:, :d].ravel()
    xi = (gp - gm) / (2 * step)
    e_gg = (_dE_dgamma(sp) - _dE_dgamma(sm)) / (2 * step)
    return Hessian(H, xi, e_gg, keep, d, step)


def _translations(nkeep, d):
    t = np.zeros((nkeep * d, 2))
    t[0::d, 0] = 1.0
    t[1::d, 1] = 1.0
    return t / math.sqrt(nkeep)


def shear_modulus(packing, method="hessian", *, zero_tol=1e-10, step=None, strain_step=1e-6, n_steps=4,
                  ftol=1e-14, return_details=False):
    """Linear shear modulus G (units eps / b^2) of a relaxed packing.

    Parameters
    ----------
    method : {"hessian", "strain"}
        "hessian": the linear-response formula of the module docstring.
        "strain": apply ``n_steps`` affine shear steps of ``strain_step`` in
        each direction with full relaxation (FIRE, ``ftol``) after each, and
        take the slope of Sigma_xy against gamma at gamma = 0 (a quadratic fit,
        i.e. the derivative extrapolated to zero strain).
    zero_tol : float
        Eigenvalues below ``zero_tol * max eigenvalue`` are zero modes (dropped
        from the pseudo-inverse together with the two global translations).
    return_details : bool
        Also return a dict (affine part, relaxation part, number of dropped
        modes, or the stress-strain points).
    """
    if method == "hessian":
        h = hessian(packing, step=step)
        L2 = packing.box ** 2
        w, v = np.linalg.eigh(h.matrix)
        t = _translations(len(h.particles), h.dof)
        # remove the exact translations first, then tiny modes
        xi = h.xi - t @ (t.T @ h.xi)
        lim = zero_tol * max(float(np.max(np.abs(w))), 1e-300)
        ok = w > lim
        proj = v[:, ok].T @ xi
        relax = float(np.sum(proj ** 2 / w[ok]))
        g = (h.e_gg - relax) / L2
        if return_details:
            return g, {"affine": h.e_gg / L2, "relaxation": relax / L2, "n_zero_modes": int((~ok).sum()),
                       "n_negative": int((w < -lim).sum()), "step": h.step, "eigenvalues": w}
        return g
    if method == "strain":
        from .shear import quasistatic_shear
        gam, sig = [0.0], [float(packing.stress()[0, 1])]
        for sgn in (1.0, -1.0):
            for rec in list(quasistatic_shear(packing, sgn * strain_step, n_steps * strain_step, ftol=ftol))[1:]:
                if not rec.converged:
                    raise RuntimeError(f"relaxation at strain {rec.gamma:g} failed to converge")
                gam.append(rec.gamma)
                sig.append(rec.sigma_xy)
        gam, sig = np.array(gam), np.array(sig)
        coef = np.polyfit(gam, sig, 2)
        g = float(coef[1])
        if return_details:
            return g, {"gamma": gam, "sigma_xy": sig, "fit": coef}
        return g
    raise ValueError(f"method must be 'hessian' or 'strain', got {method!r}")


def moments_of_inertia(packing):
    """Mass (area, unit areal density) and moment of inertia about the centre per particle.

    See :func:`pyjam.shapes.moments_of_inertia` (ellipse ``m (a^2 + b^2) / 16``,
    disk ``m b^2 / 8``, dimer: the union of its two disks, exactly).
    """
    return shapes.moments_of_inertia(packing.shape, packing.alpha, packing.sizes)


@dataclasses.dataclass
class Modes:
    """Vibrational modes: ``H e = omega^2 M e`` with M = diag(m, m, I) per kept particle.

    Attributes
    ----------
    eigenvalues : ndarray (M,)
        omega^2 in increasing order (units eps / (mass b^2)); two are ~0 (translations).
    eigenvectors : ndarray (M, M)
        Columns, M-orthonormal (e^T M e = 1), coordinates ordered as in :class:`Hessian`.
    particles : ndarray of int
        Non-rattlers.
    dof : int
    """
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    particles: np.ndarray
    dof: int

    def count_soft(self, threshold):
        """Number of modes with 0 < omega^2 < threshold (translations excluded)."""
        w = self.eigenvalues[2:]
        return int(np.sum(w < threshold))


def modes(packing, *, step=None, mass_weighted=True):
    """Eigenvalues and eigenvectors of the (mass-weighted) Hessian of the non-rattlers."""
    import scipy.linalg
    h = hessian(packing, step=step)
    if mass_weighted:
        m, inertia = moments_of_inertia(packing)
        diag = np.column_stack([m, m] + ([inertia] if h.dof == 3 else []))[h.particles].ravel()
        w, v = scipy.linalg.eigh(h.matrix, np.diag(diag))
    else:
        w, v = np.linalg.eigh(h.matrix)
    return Modes(w, v, h.particles, h.dof)
