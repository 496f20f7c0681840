r"""Newton-class relaxation on the exact sparse Hessian (``pyjam.minimize(method="newton")``).

The method
----------
A regularized (Levenberg-damped) Newton iteration with negative-curvature
steps, in the scaled coordinates of :mod:`pyjam.minimize`
(``q = (x, y, l theta)``; ``H_s = D^-1 H D^-1`` with ``D = diag(1, 1, l_i)``):

1. ``(H + mu I) d = -g`` with ``mu = max(theta |g|_2, mu_floor)``, the LM
   parameter ``theta`` adapted by the ratio of the actual to the predicted
   decrease (``/8`` after a very successful step, ``x2`` after a poor one,
   ``x16`` and a new factorization after a rejected one). ``mu ~ |g|`` keeps
   the convergence quadratic at singular minima (the global translations,
   rattlers, the quartic modes of hypostatic ellipses: Li, Fukushima, Qi and
   Yamashita 2004); ``mu_floor = 1e-12 max(diag H)`` keeps the factorization
   clear of round-off in the exact zero modes. The net force and the net
   translation of every step are projected out.
2. The factorization is SuperLU's LU in symmetric mode with diagonal pivots
   (``A = P^T L D L^T P``), so the number of negative pivots is the number of
   eigenvalues below ``-mu`` (Sylvester's law of inertia) at no extra cost.
   When it is nonzero, a **negative-curvature step** is taken first: the
   direction ``v = P^T L^{-T} e_k`` of the most negative pivot has
   ``v^T A v = D_kk < 0``; the energy is sampled along ``v`` (descent sign,
   twelve lengths from ``max_step`` down by factors of 4) and the lowest
   point is taken if it lies clearly below the start. Otherwise ``theta``
   grows until ``H + mu I`` is positive definite.
3. Steps longer than ``max_step`` (largest coordinate change, units b) are
   shortened to it.
4. **Stability.** A state that meets the force rule is accepted only after
   ``H + mu_floor I`` is factorized *at that state* and has no negative pivot:
   a saddle (a force-balanced state with a negative eigenvalue) is left along
   its negative direction and the iteration goes on. The result reports
   ``negative_curvature_steps`` and ``stable``.
5. **Fallback.** If the largest generalized force has not halved and V has
   not halved within ``stall_window`` iterations, or no step is acceptable
   (floppy descents, states far from any minimum with contacts opening and
   closing at every step), FIRE takes over (``MinimizeResult.fallback =
   "fire"``) for at most ``fire_burst`` steps or until the force has fallen by
   1e-3 (or a stopping rule holds), and Newton resumes from there.

Why the stopping and acceptance rules are on forces
---------------------------------------------------
Every overlap ``h_c = 1 - r/sigma`` is computed from coordinates of order
the box, so it carries an absolute round-off of about ``u = 2.2e-16``
however small it is. ``V = 1/2 sum h_c^2`` then carries a noise of about
``u sqrt(sum h_c^2) ~ delta * 1e-16`` per contact (measured at N = 480
ellipses: ``|V(q + d) - V(q) - g.d|`` has a standard deviation of 8e-21 at
mean overlap 1e-6, 4e-18 at 5e-4, for d = 1e-12). A step that lowers the
forces from 1e-10 to 1e-14 lowers V by ``~ |g|^2 / k ~ 1e-22``: invisible.
Energy-based acceptance, and every line search that compares energies
(scipy's CG and L-BFGS-B, whose Wolfe tests therefore fail near jamming:
``pyjam.minimize`` documents their floors), cannot resolve forces below
about ``sqrt(noise * k)``. Here the energy decides only while the predicted
decrease exceeds 100 times a bound on that noise (``u (sqrt(2 V n) + V)``);
below it a step is accepted when it lowers ``|g|_2`` (the Newton direction
decreases ``|g|^2`` whenever ``H`` is nonsingular, and the gradient itself
is accurate to about ``1e-16`` per contact), and convergence is declared on
the force rule only: ``max_i max(|F_i|, |tau_i| / l_i) < ftol``, the same
generalized force as FIRE. The floor this reaches is ``~5e-15`` at N = 480
(``benchmarks/results/newton.md``).

Which matrix (measured, ``benchmarks/bench_newton.py``)
-------------------------------------------------------
``matrix="full"`` (default) uses the exact Hessian ``H = J^T J + sum h_c
d2h_c``; ``matrix="gauss-newton"`` the Gauss-Newton matrix ``J^T J``
(``J = dh/dq`` from the contact records; first derivatives only). On jammed
hypostatic ellipses Gauss-Newton stalls: their quartic modes are zero modes
of ``J^T J``, stabilized only by the stress term. On unjammed states it
converges no faster than the full Hessian with its damping (same iteration
counts to 10 %). The full Hessian is therefore the default.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .policy import generalized_force

__all__ = ["NewtonParams", "NewtonOutcome", "relax", "MATRICES"]

#: Accepted ``NewtonParams.matrix`` values.
MATRICES = ("full", "gauss-newton")
#: Accepted ``NewtonParams.indefinite`` values.
INDEFINITE = ("gauss-newton", "shift")
_U = float(np.finfo(float).eps)

@dataclasses.dataclass(frozen=True)
class NewtonParams:
    """Knobs of the Newton relaxation (all validated; error against run time in ``benchmarks/bench_newton.py``).

    Attributes
    ----------
    matrix : {"full", "gauss-newton"}
        Exact Hessian (default) or the Gauss-Newton matrix ``J^T J``.
    theta_start : float
        Initial LM parameter: ``mu = theta |g|_2`` (units 1/b). Positive.
    max_step : float
        Largest change of one coordinate per step (units b; the angle scaled by l_i). Positive.
    mu_floor : float
        Smallest shift, relative to ``max(diag H)``; also the threshold below
        which a negative eigenvalue counts as round-off. In (0, 1e-3].
    stall_window : int
        Iterations without halving the force or V that count as a stall (>= 2).
    indefinite : {"gauss-newton", "shift"}
        What a step does where ``H + mu I`` is indefinite: use the Gauss-Newton
        matrix instead (default), or raise ``mu`` until it is positive definite.
    rattlers : {"gauss-newton", "hessian"}
        The rattlers' coordinates (particles with fewer than 3 contacts, recursively) take
        Gauss-Newton steps, decoupled from the rest (default), or the exact Hessian like
        everything else. Near a rattler's contact the exact Hessian has the rolling
        curvature ``-f/r`` and a step as large as the noise of its tangential force
        allows; Gauss-Newton pushes the rattler straight out of the contact.
    fire_burst : int or None
        Largest number of FIRE steps per fallback burst (>= 1); None: ``1000 + 10 N``
        (about the cost of 40 Newton iterations at N = 480).
    max_escapes : int
        Negative-curvature steps from force-balanced saddles before giving up (>= 0).
    check_stability : bool
        Factorize at the converged state and leave saddles (default True).
    """
    matrix: str = "full"
    theta_start: float = 1.0
    max_step: float = 0.1
    mu_floor: float = 1e-12
    stall_window: int = 10
    fire_burst: int | None = None
    indefinite: str = "gauss-newton"
    rattlers: str = "gauss-newton"
    max_escapes: int = 20
    check_stability: bool = True

    def __post_init__(self):
        if not isinstance(self.matrix, str) or self.matrix not in MATRICES:
            raise ValueError(f"matrix must be one of {MATRICES}, got {self.matrix!r}")
        for name in ("theta_start", "max_step", "mu_floor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.mu_floor > 1e-3:
            raise ValueError(f"mu_floor must be in (0, 1e-3], got {self.mu_floor!r}")
        if self.indefinite not in INDEFINITE:
            raise ValueError(f"indefinite must be one of {INDEFINITE}, got {self.indefinite!r}")
        if self.rattlers not in ("gauss-newton", "hessian"):
            raise ValueError(f"rattlers must be 'gauss-newton' or 'hessian', got {self.rattlers!r}")
        if self.fire_burst is not None:
            v = self.fire_burst
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"fire_burst must be a positive integer or None, got {v!r}")
            object.__setattr__(self, "fire_burst", int(v))
        for name, lo in (("stall_window", 2), ("max_escapes", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
            object.__setattr__(self, name, int(v))
        if not isinstance(self.check_stability, (bool, np.bool_)):
            raise ValueError(f"check_stability must be a bool, got {self.check_stability!r}")
        object.__setattr__(self, "check_stability", bool(self.check_stability))

    @classmethod
    def coerce(cls, value) -> NewtonParams:
        """``None`` (defaults), a NewtonParams, or a mapping of its fields (JSON-able option dicts)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            names = {f.name for f in dataclasses.fields(cls)}
            unknown = sorted(set(value) - names)
            if unknown:
                raise ValueError(f"newton_params: unknown field(s) {', '.join(map(str, unknown))} "
                                 f"(fields: {', '.join(sorted(names))})")
            return cls(**dict(value))
        raise ValueError(f"newton_params must be a pyjam.newton.NewtonParams, a mapping or None, "
                         f"got {type(value).__name__}")


@dataclasses.dataclass
class NewtonOutcome:
    """What :func:`relax` reports (``pyjam.minimize`` turns it into a MinimizeResult)."""
    stop: str
    message: str
    iterations: int = 0            # Newton iterations + FIRE steps
    evaluations: int = 0
    newton_iterations: int = 0
    factorizations: int = 0
    fire_iterations: int = 0
    fallbacks: int = 0
    negative_curvature_steps: int = 0
    gauss_newton_steps: int = 0
    stable: bool | None = None
    fallback: str | None = None


def _generalized_max(g):
    return generalized_force(g)[2]


def _coordinate_scale(n, nd, rl):
    s = np.ones((n, nd))
    if nd == 3:
        s[:, 2] = 1.0 / rl
    return s.ravel()


def _raw(q, rl):
    qr = np.array(q, dtype=float, order="C", copy=True)
    if q.shape[1] == 3:
        qr[:, 2] = q[:, 2] / rl
    return qr


def _hessian(model, q, rl, s):
    """Exact Hessian in the scaled coordinates, CSC."""
    rows, cols, vals, *_ = model.hessian_coo(_raw(q, rl))
    m = q.size
    return sp.csc_array((vals * s[rows] * s[cols], (rows, cols)), shape=(m, m))


def _gauss_newton(model, q, rl, s, c=None):
    """``J^T J`` with ``J = dh/dq`` (scaled) from the contact records.

    ``dh/dr_i = -F_ij / h``, ``dh/dtheta = -tau / h``.
    """
    n, nd = q.shape
    if c is None:
        c = model.contacts(_raw(q, rl), np.ones(n))
    keep = c["overlap"] > 0.0
    c = {k: v[keep] for k, v in c.items()}
    h = c["overlap"]
    m = q.size
    if h.size == 0:
        return sp.csc_array((m, m))
    f = c["force"] / h[:, None]
    i, j = c["i"], c["j"]
    r = np.arange(h.size)
    if nd == 2:
        rows = np.concatenate([r] * 4)
        cols = np.concatenate([2 * i, 2 * i + 1, 2 * j, 2 * j + 1])
        vals = np.concatenate([-f[:, 0], -f[:, 1], f[:, 0], f[:, 1]])
    else:
        rows = np.concatenate([r] * 6)
        cols = np.concatenate([3 * i, 3 * i + 1, 3 * i + 2, 3 * j, 3 * j + 1, 3 * j + 2])
        vals = np.concatenate([-f[:, 0], -f[:, 1], -c["torque_i"] / h, f[:, 0], f[:, 1], -c["torque_j"] / h])
    J = sp.csr_array((vals * s[cols], (rows, cols)), shape=(h.size, m))
    return (J.T @ J).tocsc()


def _rattler_coordinates(model, q, rl, nd, threshold=3):
    """Coordinate mask of the rattlers (recursively fewer than ``threshold`` contacts) and the contacts."""
    n = q.shape[0]
    c = model.contacts(_raw(q, rl), np.ones(n))
    i, j = c["i"], c["j"]
    alive = np.ones(i.size, dtype=bool)
    rattler = np.zeros(n, dtype=bool)
    while True:
        counts = np.bincount(i[alive], minlength=n) + np.bincount(j[alive], minlength=n)
        new = (~rattler) & (counts < threshold)
        if not new.any():
            break
        rattler |= new
        alive &= ~(rattler[i] | rattler[j])
    return np.repeat(rattler, nd), c


def _split_matrix(H, G, mask):
    """The exact Hessian on the non-rattlers, the Gauss-Newton matrix on the rattlers (block diagonal)."""
    Hc, Gc = H.tocoo(), G.tocoo()
    keep_h = ~(mask[Hc.row] | mask[Hc.col])
    keep_g = mask[Gc.row] & mask[Gc.col]
    rows = np.concatenate([Hc.row[keep_h], Gc.row[keep_g]])
    cols = np.concatenate([Hc.col[keep_h], Gc.col[keep_g]])
    vals = np.concatenate([Hc.data[keep_h], Gc.data[keep_g]])
    return sp.csc_array((vals, (rows, cols)), shape=H.shape)


def _factorize(A):
    """SuperLU in symmetric mode, diagonal pivots.

    Returns (lu, number of negative pivots, or None if it pivoted off the diagonal).
    """
    try:
        lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    except RuntimeError:            # exactly singular (cannot happen with mu > 0 unless NaN)
        return None, None
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return lu, None
    return lu, int(np.sum(lu.U.diagonal() < 0.0))


def _negative_direction(lu, m):
    """``v`` with ``v^T A v = D_kk < 0`` for the most negative pivot (A = Pc L D L^T Pc^T)."""
    k = int(np.argmin(lu.U.diagonal()))
    e = np.zeros(m)
    e[k] = 1.0
    w = spla.spsolve_triangular(lu.L.T.tocsr(), e, lower=False, unit_diagonal=True)
    # scipy: Pr A Pc = L U with Pc = csc((1, (arange, perm_c))), so (Pc w)_i = w[perm_c[i]]
    return w[lu.perm_c]


def _project(d):
    d[:, :2] -= d[:, :2].mean(axis=0)
    return d


def _noise(e, m):
    """Bound on the round-off of V (each overlap +-u): u (sqrt(2 V m) + V)."""
    return _U * (math.sqrt(2.0 * max(e, 0.0) * m) + e)


def relax(model, q, rl, *, ftol, etol, max_steps, params, fire, trace=None):
    """Relax ``q`` (scaled coordinates, (N, nd), modified in place) by regularized Newton.

    Parameters
    ----------
    model : pyjam.energy.EnergyModel
    q : ndarray (N, nd)
    rl : ndarray (N,)
        Rotation lengths.
    ftol, etol, max_steps
        As in :func:`pyjam.minimize`; ``max_steps`` caps Newton iterations plus FIRE steps.
    params : NewtonParams
    fire : callable
        ``fire(q, ftol, etol, max_steps) -> (stop, steps, evaluations, message)``: FIRE in place.

    Returns
    -------
    NewtonOutcome
    """
    n, nd = q.shape
    m = q.size
    s = _coordinate_scale(n, nd, rl)
    eye = sp.eye_array(m, format="csc")
    out = NewtonOutcome("max_steps", "")
    e, g = model.energy_gradient(q, rl)
    out.evaluations += 1
    theta = params.theta_start
    history = []                      # (gmax, e) at the start of each Newton iteration
    escapes = 0
    burst = params.fire_burst or 1000 + 10 * n

    def budget():
        return max_steps - out.newton_iterations - out.fire_iterations

    def run_fire(tol, steps_max):
        nonlocal e, g
        out.fallback = "fire"
        out.fallbacks += 1
        stop, steps, evals, msg = fire(q, tol, etol, max(1, min(steps_max, budget())))
        if trace is not None:
            trace.append(("F", out.newton_iterations, tol, stop, steps))
        out.fire_iterations += int(steps)
        out.evaluations += int(evals)
        e, g = model.energy_gradient(q, rl)
        out.evaluations += 1
        return stop, msg

    def fire_burst(gm):
        """A FIRE burst where Newton cannot progress; then Newton afresh. True if FIRE diverged (stop)."""
        nonlocal theta
        stop, msg = run_fire(max(ftol, 1e-3 * gm), burst)
        history.clear()
        theta = params.theta_start
        if stop == "diverged":
            out.stop, out.message = stop, msg
            return True
        return False

    while True:
        gm = _generalized_max(g)
        if etol is not None and e / n < etol:
            out.stop = "energy_below"
            out.message = f"V/N = {e / n:.3e} < etol {etol:.3e}"
            break
        if gm < ftol:
            if not params.check_stability:
                out.stop = "force"
                break
            H = _hessian(model, q, rl, s)
            floor = params.mu_floor * max(float(np.max(np.abs(H.diagonal()))), 1e-300)
            lu, nneg = _factorize((H + floor * eye).tocsc())
            out.factorizations += 1
            if nneg == 0:
                out.stop, out.stable = "force", True
                break
            if lu is None or nneg is None or escapes >= params.max_escapes:
                out.stop, out.stable = "force", False if nneg else None
                break
            escapes += 1
            if not _curvature_step(model, q, rl, e, g, H, lu, m, params, out):
                out.stop, out.stable = "force", False
                break
            e, g = model.energy_gradient(q, rl)
            out.evaluations += 1
            history.clear()
            continue
        if budget() <= 0:
            out.stop = "max_steps"
            break
        # stall: neither the force nor V halved within the window -> a FIRE burst
        history.append((gm, e))
        w = params.stall_window
        if len(history) > w:
            g_old = min(h[0] for h in history[:-w])
            e_old = history[-w - 1][1]
            if gm > 0.5 * g_old and e > 0.5 * e_old:
                if fire_burst(gm):
                    break
                continue
        # one Newton iteration
        out.newton_iterations += 1
        gv = _project(g.copy())
        gf = gv.ravel()
        gnorm = float(np.linalg.norm(gf))
        if params.matrix == "full":
            H, kind = _hessian(model, q, rl, s), "N"
            if params.rattlers == "gauss-newton":
                mask, contacts = _rattler_coordinates(model, q, rl, nd)
                if mask.any():
                    H = _split_matrix(H, _gauss_newton(model, q, rl, s, contacts), mask)
                    kind = "R"
        else:
            H, kind = _gauss_newton(model, q, rl, s), "G"
        scale = max(float(np.max(np.abs(H.diagonal()))), 1e-300)
        floor = params.mu_floor * scale
        noise = _noise(e, m)
        accepted = False
        for _ in range(60):
            mu = max(theta * gnorm, floor)
            lu, nneg = _factorize((H + mu * eye).tocsc())
            out.factorizations += 1
            if nneg and kind in "NR" and params.indefinite == "gauss-newton":
                # H + mu I indefinite: the Gauss-Newton matrix J^T J (positive semi-definite; it pushes a
                # rattler out of its contacts instead of rolling it around them)
                H, kind = _gauss_newton(model, q, rl, s), "G"
                scale = max(float(np.max(np.abs(H.diagonal()))), 1e-300)
                floor = params.mu_floor * scale
                out.gauss_newton_steps += 1
                continue
            if lu is None or nneg or nneg is None:
                theta *= 16.0
                continue
            d = _project(-lu.solve(gf).reshape(n, nd))
            dmax = float(np.max(np.abs(d)))
            if dmax > params.max_step:
                d *= params.max_step / dmax
            df = d.ravel()
            pred = -(float(gf @ df) + 0.5 * float(df @ (H @ df)))
            qn = q + d
            en, gn = model.energy_gradient(qn, rl)
            out.evaluations += 1
            if pred > 100.0 * noise:
                rho = (e - en) / pred
                ok = rho > 1e-4
            else:
                rho = None
                ok = float(np.linalg.norm(_project(gn.copy()))) < (1.0 - 1e-4) * gnorm and en <= e + 100.0 * noise
            if trace is not None:
                trace.append((kind, out.newton_iterations, e / n, gm, theta, mu, nneg, pred, e - en, rho, ok,
                              float(np.max(np.abs(d)))))
            if ok:
                q[...] = qn
                if rho is None or rho > 0.75:
                    theta = max(theta / 8.0, 1e-12)
                elif rho < 0.25:
                    theta *= 2.0
                accepted = True
                break
            theta *= 16.0
        if not accepted:               # no acceptable step from here: a FIRE burst
            if fire_burst(gm):
                break
            continue
        e, g = model.energy_gradient(q, rl)
        out.evaluations += 1
    out.iterations = out.newton_iterations + out.fire_iterations
    gm = _generalized_max(g)
    if not out.message:
        if out.stop == "force":
            out.message = f"max generalized force {gm:.3e} < ftol {ftol:.3e}"
        elif out.stop == "max_steps":
            out.message = (f"Newton reached max_steps = {max_steps} (Newton iterations + FIRE steps) with max "
                           f"generalized force {gm:.3e} >= ftol {ftol:.3e}")
    notes = [f"{out.newton_iterations} Newton iterations ({out.factorizations} factorizations, "
             f"{out.gauss_newton_steps} on the Gauss-Newton matrix)"]
    if out.negative_curvature_steps:
        notes.append(f"{out.negative_curvature_steps} negative-curvature step(s) (an unstable state was left)")
    if out.fallback:
        notes.append(f"FIRE fallback: {out.fallbacks} burst(s), {out.fire_iterations} steps (Newton stalled)")
    if out.stable is False:
        notes.append("the state is a SADDLE: the Hessian has a negative eigenvalue that no step along it could "
                     "lower the energy for")
    out.message = f"{out.message}; " + "; ".join(notes)
    return out


def _curvature_step(model, q, rl, e, g, H, lu, m, params, out):
    """Step along a direction of negative curvature (from the LDL^T pivots); True if V fell clearly."""
    n, nd = q.shape
    v = _negative_direction(lu, m)
    kappa = float(v @ (H @ v))
    if not (kappa < 0.0 and np.all(np.isfinite(v))):
        return False
    v = _project(v.reshape(n, nd).copy())
    vmax = float(np.max(np.abs(v)))
    if vmax == 0.0:
        return False
    v /= vmax
    if float(np.sum(g * v)) > 0.0:
        v = -v
    noise = _noise(e, m)
    best_e, best_q = e - 100.0 * noise, None
    t = params.max_step
    for _ in range(12):
        qn = q + t * v
        en, _ = model.energy_gradient(qn, rl)
        out.evaluations += 1
        if en < best_e:
            best_e, best_q = en, qn
        t *= 0.25
    if best_q is None:
        return False
    q[...] = best_q
    out.negative_curvature_steps += 1
    return True
