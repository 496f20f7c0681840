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
2. The factorization is the block LDL^T of :mod:`pyjam.linalg` (no pivoting,
   ``P A P^T = L D L^T``), so the number of negative pivots is the number of
   eigenvalues below ``-mu`` (Sylvester's law of inertia) at no extra cost.
   When it is nonzero, the step uses the Gauss-Newton matrix ``J^T J``
   instead (``indefinite="gauss-newton"``, default) or ``theta`` grows until
   ``H + mu I`` is positive definite (``"shift"``). The Hessian and ``J^T J``
   are assembled by one Fortran pass into the block pattern of the contact
   graph (``EnergyModel.hessian_blocks``), whose minimum-degree order and
   symbolic analysis are kept while the contacts only open; a contact that
   closes outside the pattern makes a new pattern (``NewtonOutcome.patterns``).
3. Steps longer than ``max_step`` (largest coordinate change, units b) are
   shortened to it.
4. **Stability.** A state that meets the force rule is accepted only after
   ``H + mu_floor I`` is factorized *at that state* and has no negative pivot:
   a saddle (a force-balanced state with a negative eigenvalue) is left along
   a **negative-curvature direction**: ``v = P^T L^{-T} e_k`` of the most
   negative pivot has ``v^T A v = d_k < 0``; the energy is sampled along
   ``v`` (descent sign, twelve lengths from ``max_step`` down by factors of
   4) and the lowest point is taken if it lies clearly below the start; the
   iteration goes on. The result reports ``negative_curvature_steps`` and
   ``stable``.
5. **Fallback.** If the largest generalized force has not halved and V has
   not fallen by ``stall_decrease`` (relative) within ``stall_window``
   iterations, or the force has not halved within ``5 stall_window``
   iterations, or no step is acceptable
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

from . import linalg

from .policy import generalized_force

__all__ = ["NewtonParams", "NewtonOutcome", "relax", "MATRICES"]

#: Accepted ``NewtonParams.matrix`` values.
MATRICES = ("full", "gauss-newton")
#: Accepted ``NewtonParams.indefinite`` values.
INDEFINITE = ("gauss-newton", "shift")
_U = float(np.finfo(float).eps)
#: a negative curvature (relative to max diag H) below which no negative-curvature step is taken during
#: the iteration (the angles of near-circular ellipses are free to about this)
CURVATURE_FLOOR = 1e-9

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
        Iterations without halving the force or lowering V by ``stall_decrease`` that count as a
        stall (>= 2).
    stall_decrease : float
        The relative fall of V within ``stall_window`` iterations that counts as progress, in
        (0, 1); default 0.5 (V halved). A slide through a rearrangement lowers V by a few 1e-3 per
        window while the force stays put: 1e-3 lets Newton follow it (fewer FIRE bursts on the shear
        steps and jams of ellipses) but also crawl far from any minimum, where FIRE is cheaper
        (``benchmarks/results/newton_iteration.md`` (c)).
    fire_burst : int or None
        Largest number of FIRE steps per fallback burst (>= 1); None: ``1000 + 10 N``
        (about the cost of 40 Newton iterations at N = 480).
    max_escapes : int
        Negative-curvature steps from force-balanced saddles before giving up, and (separately)
        during the iteration (>= 0).
    check_stability : bool
        Factorize at the converged state and leave saddles (default True).
    backtrack : int
        Halvings of a step that fails the decrease test tried along the same direction (one
        evaluation each) before the damping grows (a new factorization); 0: none (>= 0).
    curvature : bool
        Where ``H + mu I`` is indefinite during the iteration and the Gauss-Newton step that
        replaces it fails too (an instability of the contact network: a rearrangement), try a
        step along the direction of negative curvature of ``H + mu I`` (the energy sampled along
        it, as when a saddle is left) before more damping.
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
    backtrack: int = 2
    curvature: bool = True
    stall_decrease: float = 0.5

    def __post_init__(self):
        if not isinstance(self.matrix, str) or self.matrix not in MATRICES:
            raise ValueError(f"matrix must be one of {MATRICES}, got {self.matrix!r}")
        for name in ("theta_start", "max_step", "mu_floor", "stall_decrease"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.mu_floor > 1e-3:
            raise ValueError(f"mu_floor must be in (0, 1e-3], got {self.mu_floor!r}")
        if not self.stall_decrease < 1.0:
            raise ValueError(f"stall_decrease must be in (0, 1), got {self.stall_decrease!r}")
        if self.indefinite not in INDEFINITE:
            raise ValueError(f"indefinite must be one of {INDEFINITE}, got {self.indefinite!r}")
        if self.rattlers not in ("gauss-newton", "hessian"):
            raise ValueError(f"rattlers must be 'gauss-newton' or 'hessian', got {self.rattlers!r}")
        if self.fire_burst is not None:
            v = self.fire_burst
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"fire_burst must be a positive integer or None, got {v!r}")
            object.__setattr__(self, "fire_burst", int(v))
        for name, lo in (("stall_window", 2), ("max_escapes", 0), ("backtrack", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("check_stability", "curvature"):
            v = getattr(self, name)
            if not isinstance(v, (bool, np.bool_)):
                raise ValueError(f"{name} must be a bool, got {v!r}")
            object.__setattr__(self, name, bool(v))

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
    backtracked_steps: int = 0     # steps accepted at a fraction of the Newton step
    patterns: int = 0              # block patterns (and symbolic factorizations) built
    stable: bool | None = None
    #: why each FIRE burst was called: dicts with "reason" ("stall": neither the force nor V halved
    #: within stall_window iterations; "no_step": every trial step of one iteration was rejected), the
    #: Newton iteration, the force and V/N there, and for "no_step" the trials that were indefinite,
    #: failed the decrease ratio, or failed the below-noise force test
    fallback_reasons: list = dataclasses.field(default_factory=list)
    fallback: str | None = None


def _generalized_max(g):
    return generalized_force(g)[2]


class _Matrices:
    """The Hessian, Gauss-Newton matrix and their factorization on a cached block pattern.

    The pattern is the contact graph (each contact's particle block; the
    diagonal blocks), built when a contact appears that it lacks (``pattern
    misses``): contacts that open keep their (then zero) blocks, so the
    pattern, its minimum-degree order and the symbolic analysis of the LDL^T
    are reused until the network gains a contact (or the pair list is
    rebuilt, which the assembly follows by itself: it looks every contact's
    block up). Why the contact graph and not the Verlet pair list: measured
    fill of L at N = 480 near jamming, ``benchmarks/results/newton_iteration.md``.
    """

    #: a new order once the fill of L per stored block exceeds this factor times the order's own
    REORDER = 1.25

    def __init__(self, model, rl, threshold):
        self.model, self.rl = model, rl
        self.threshold = threshold
        self.pattern = None
        self.ldl = None
        self.patterns = 0                 # patterns built (symbolic analyses)
        self.orders = 0                   # fill-reducing orders computed
        self._order = None
        self._fill = 0.0
        self.assemblies = 0
        self.values = None                # the last assembly (dict of energy.EnergyModel.hessian_blocks)

    def assemble(self, q, threshold=None):
        """Assemble at ``q`` (a new pattern on a miss). Returns the model's dict."""
        thr = self.threshold if threshold is None else threshold
        model = self.model
        if self.pattern is None:             # the diagonal blocks only: every contact is reported missing
            self.pattern = linalg.BlockPattern(model.n, model.nd, [], [])
        for _ in range(2):
            hb = model.hessian_blocks(q, self.rl, self.pattern, thr)
            self.assemblies += 1
            if not hb["missing"]:
                self.values = hb
                return hb
            self._build(*hb["contacts"])
        raise RuntimeError("pyjam.newton: a contact is missing from the pattern built from the contacts; "
                           "this is a bug")

    def _build(self, i, j):
        """A pattern of the contacts (i, j), in the previous order while that order keeps its fill.

        The fill of a minimum-degree order depends on the packing's geometry more than on
        which contacts exist, and a new order costs several numeric factorizations: the order
        is kept for as long as the fill of L per stored block stays within ``REORDER`` of
        what it was when the order was computed."""
        n, nd = self.model.n, self.model.nd
        if self._order is not None:
            self.pattern = linalg.BlockPattern(n, nd, i, j, perm=self._order)
            if self.pattern.nnzl <= self.REORDER * self._fill * self.pattern.nnzb:
                self._set_ldl()
                return
        self.pattern = linalg.BlockPattern(n, nd, i, j)
        self._order = self.pattern.perm.astype(np.int64) - 1
        self._fill = self.pattern.nnzl / max(self.pattern.nnzb, 1)
        self.orders += 1
        self._set_ldl()

    def _set_ldl(self):
        self.ldl = linalg.LDL(self.pattern)
        self.patterns += 1

    def factor(self, vals, shift):
        """Number of negative pivots of ``vals + shift I`` (None: a zero pivot)."""
        return self.ldl.factor(vals, shift)

    def matvec(self, vals, x):
        return self.ldl.matvec(vals, x)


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
    mats = _Matrices(model, rl, 3 if params.rattlers == "gauss-newton" and params.matrix == "full" else 0)
    out = NewtonOutcome("max_steps", "")
    e, g = model.energy_gradient(q, rl)
    out.evaluations += 1
    theta = params.theta_start
    history = []                      # (gmax, e) at the start of each Newton iteration
    escapes = 0                       # negative-curvature steps from converged saddles
    slides = 0                        # ... and during the iteration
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

    def fire_burst(gm, reason, **why):
        """A FIRE burst where Newton cannot progress; then Newton afresh. True if FIRE diverged (stop)."""
        nonlocal theta
        out.fallback_reasons.append(dict(reason=reason, iteration=out.newton_iterations, force=gm, v_per_n=e / n,
                                         **why))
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
            hb = mats.assemble(q, threshold=0)          # the exact Hessian, rattlers included
            H = hb["hx"]
            floor = params.mu_floor * max(hb["hmax"], 1e-300)
            nneg = mats.factor(H, floor)
            out.factorizations += 1
            if nneg:
                # a negative pivot of a pivot-free LDL^T at a shift this small can be round-off where
                # H is nearly singular (an unjammed state: most blocks zero): the Rayleigh quotient of
                # its direction decides
                v, _ = mats.ldl.negative_direction()
                if not float(v @ mats.matvec(H, v)) < -floor * float(v @ v):
                    nneg = 0
            if nneg == 0:
                out.stop, out.stable = "force", True
                break
            if nneg is None or escapes >= params.max_escapes:
                out.stop, out.stable = "force", False if nneg else None
                break
            escapes += 1
            if not _curvature_step(model, q, rl, e, g, H, mats, m, params, out):
                # V >= 0: a state whose whole energy is within 1e4 times its own round-off (an unjammed
                # state whose last contacts overlap by ~1e-13) is a global minimum, whatever the sign of
                # the curvature those contacts give
                out.stop, out.stable = "force", bool(e <= 1e4 * _noise(e, m))
                break
            e, g = model.energy_gradient(q, rl)
            out.evaluations += 1
            history.clear()
            continue
        if budget() <= 0:
            out.stop = "max_steps"
            break
        # stall: the force has not halved and V has not fallen by stall_decrease within the window -> a
        # FIRE burst (a slide through a rearrangement lowers V by a few 1e-3 per window while the force
        # stays put: that is progress)
        history.append((gm, e))
        w = params.stall_window
        if len(history) > w:
            g_old = min(h[0] for h in history[:-w])
            e_old = history[-w - 1][1]
            slow = gm > 0.5 * g_old and e > (1.0 - params.stall_decrease) * e_old
            # ... and however V falls, the force must halve within 5 windows (a long crawl: FIRE's turn)
            crawl = len(history) > 5 * w and gm > 0.5 * min(h[0] for h in history[:-5 * w])
            if slow or crawl:
                if fire_burst(gm, "stall"):
                    break
                continue
        # one Newton iteration
        out.newton_iterations += 1
        gv = _project(g.copy())
        gf = gv.ravel()
        gnorm = float(np.linalg.norm(gf))
        hb = mats.assemble(q)
        if params.matrix == "full":
            H, kind, scale = hb["hx"], ("R" if hb["rattlers"].any() else "N"), hb["hmax"]
        else:
            H, kind, scale = hb["gx"], "G", hb["gmax"]
        floor = params.mu_floor * max(scale, 1e-300)
        noise = _noise(e, m)
        accepted = False
        tried = {"indefinite": 0, "ratio": 0, "noise": 0}
        curved = False
        indefinite_mu = None
        for _ in range(60):
            mu = max(theta * gnorm, floor)
            nneg = mats.factor(H, mu)
            out.factorizations += 1
            if nneg and kind in "NR":
                indefinite_mu = mu             # the exact matrix is indefinite at this shift
            if nneg and kind in "NR" and params.indefinite == "gauss-newton":
                # H + mu I indefinite: the Gauss-Newton matrix J^T J (positive semi-definite; it pushes a
                # rattler out of its contacts instead of rolling it around them); same pattern
                H, kind = hb["gx"], "G"
                floor = params.mu_floor * max(hb["gmax"], 1e-300)
                out.gauss_newton_steps += 1
                continue
            if nneg is None or nneg:
                tried["indefinite"] += 1
                theta *= 16.0
                continue
            d = _project(-mats.ldl.solve(gf).reshape(n, nd))
            dmax = float(np.max(np.abs(d)))
            if dmax > params.max_step:
                d *= params.max_step / dmax
            df = d.ravel()
            gd, dhd = float(gf @ df), float(df @ mats.matvec(H, df))
            pred = -(gd + 0.5 * dhd)
            qn = q + d
            en, gn = model.energy_gradient(qn, rl)
            out.evaluations += 1
            if pred > 100.0 * noise:
                rho = (e - en) / pred
                ok = rho > 1e-4
                t = 1.0
                for _ in range(params.backtrack if not ok else 0):
                    # the full step fails the decrease test (typically: contacts that close on the way,
                    # which the model does not know): shorter steps along the same direction, which cost
                    # one evaluation each, before a more damped (and shorter) direction costs a factorization
                    t *= 0.5
                    pt = -(t * gd + 0.5 * t * t * dhd)
                    if not pt > 100.0 * noise:
                        break
                    qt = q + t * d
                    et, gt = model.energy_gradient(qt, rl)
                    out.evaluations += 1
                    if (e - et) / pt > 1e-4:
                        qn, en, gn, rho, ok = qt, et, gt, (e - et) / pt, True
                        out.backtracked_steps += 1
                        break
            else:
                rho = None
                ok = float(np.linalg.norm(_project(gn.copy()))) < (1.0 - 1e-4) * gnorm and en <= e + 100.0 * noise
            if trace is not None:
                trace.append((kind, out.newton_iterations, e / n, gm, theta, mu, nneg, pred, e - en, rho, ok,
                              float(np.max(np.abs(d)))))
            if ok:
                q[...] = qn
                e, g = en, gn                  # the line search's evaluation at the accepted point
                if rho is None or rho > 0.75:
                    theta = max(theta / 8.0, 1e-12)
                elif rho < 0.25:
                    theta *= 2.0
                accepted = True
                break
            tried["ratio" if rho is not None else "noise"] += 1
            if (kind == "G" and indefinite_mu is not None and params.curvature and not curved
                    and slides < params.max_escapes):
                # the exact matrix was indefinite (rattlers excluded: theirs are Gauss-Newton blocks) and
                # the Gauss-Newton step failed too: the network is at an instability (a rearrangement).
                # A step along the exact matrix's direction of negative curvature, if that curvature is
                # well above round-off (not the nearly free angles of alpha -> 1); at most max_escapes
                curved = True
                mats.factor(hb["hx"], indefinite_mu)
                out.factorizations += 1
                if _curvature_step(model, q, rl, e, g, hb["hx"], mats, m, params, out,
                                   min_curvature=CURVATURE_FLOOR * max(hb["hmax"], 1e-300)):
                    slides += 1
                    e, g = model.energy_gradient(q, rl)
                    out.evaluations += 1
                    history.clear()            # progress of another kind: the stall window starts anew
                    accepted = True
                    break
            theta *= 16.0
        if not accepted:               # no acceptable step from here: a FIRE burst
            if fire_burst(gm, "no_step", **tried):
                break
            continue
    out.iterations = out.newton_iterations + out.fire_iterations
    out.patterns = mats.patterns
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


def _curvature_step(model, q, rl, e, g, H, mats, m, params, out, min_curvature=0.0):
    """Step along a direction of negative curvature (from the LDL^T pivots); True if V fell clearly.

    ``min_curvature``: the direction is used only if ``v^T H v / v^T v < -min_curvature``."""
    n, nd = q.shape
    v, _ = mats.ldl.negative_direction()
    kappa = float(v @ mats.matvec(H, v))
    if not (kappa < -min_curvature * float(v @ v) and np.all(np.isfinite(v))):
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
