r"""A whole quasistatic shear run as one object: :func:`shear_run` -> :class:`ShearRun`.

:func:`shear_run` takes one :func:`pyjam.shear.shear_step` at a time (the
Lees-Edwards step with the Eq. 3 rotation rule and a full relaxation, the step
underneath :func:`pyjam.quasistatic_shear`) and measures every relaxed state (:mod:`pyjam.measure`): the shear stress
three ways, pressure, energy, contact number, contact changes, nematic order,
whether the state is jammed and whether the relaxation converged.

Reproducibility. Each step starts from the last relaxed packing with a fresh
energy model (fresh Verlet pair list). The pair order, and with it the order
of the energy and force sums, then depends only on that packing and not on
when an earlier step last rebuilt the list, so a run is a function of its
start state and parameters step by step: a run interrupted (checkpoint = the
last relaxed packing and the records so far) and resumed equals an
uninterrupted one bit for bit (``tests/test_shear_run.py`` checks with ``==``).
The cost of the fresh list is one pair-list build per step
(``benchmarks/results/shear.md``).

Files. :meth:`ShearRun.to_dict` / :meth:`ShearRun.from_dict` give the run as
a flat dict of arrays and scalars; :meth:`ShearRun.save` / :meth:`ShearRun.load`
write and read it as a shear-run file through :mod:`pyjam.io.shear_runs`
(schema in ``docs/file-format.md``).
"""
from __future__ import annotations

import json
import os
import time
from typing import Any

import numpy as np

from ..errors import ConvergenceError, check_on_failure, report_failure
from ..io.shear_runs import load_shear_run, save_shear_run
from ..packing import Packing
from ..results import jamming_onset
from ..policy import generalized_force
from .options import ShearOptions
from ..measure import (changed_fraction, contact_codes, is_jammed, love_stress, monomer_virial_stress,
                      nematic_order, virial_stress, yield_stress)

__all__ = ["ShearRun", "shear_run", "STEP_FIELDS"]

#: Per-step arrays of a :class:`ShearRun`: name -> (dtype, present when, meaning).
STEP_FIELDS = {
    "gamma": ("f8", "always", "accumulated strain since the start state (unwrapped)"),
    "sigma_xy": ("f8", "always", "shear stress, virial over particle centres (Eq. 20), eps / b^2"),
    "sigma_xy_love": ("f8", "love", "shear stress, Love form with Appendix D's contact points (Eq. 21)"),
    "sigma_xy_monomer": ("f8", "dimer", "virial over monomer pairs (monomer-centre separations; not the stress)"),
    "pressure": ("f8", "always", "-trace(Sigma)/2 of the virial tensor, eps / b^2"),
    "energy": ("f8", "always", "total potential energy V, eps"),
    "z": ("f8", "always", "contact number 2 N_c / (N - N_r) after recursive rattler removal"),
    "n_contacts": ("i8", "always", "N_c after rattler removal (dimers: monomer pairs)"),
    "n_rattlers": ("i8", "always", "N_r"),
    "f_r": ("f8", "always", "fraction of the particle-pair contacts not present at gamma = 0 (NaN: no contacts)"),
    "f_r_monomer": ("f8", "dimer", "the same per monomer pair"),
    "nematic": ("f8", "always", "S = |<exp 2 i theta>| = <cos 2(theta - theta_0)> (NaN for disks)"),
    "director": ("f8", "always", "theta_0 = arg(<exp 2 i theta>) / 2, radians (NaN for disks)"),
    "max_force": ("f8", "always", "largest generalized force max(|F_i|, |tau_i| / l_i) after relaxation, eps / b"),
    "converged": ("?", "always", "the relaxation met its force rule"),
    "jammed": ("?", "always", "contact network after rattler removal and pressure > p_min"),
    "evaluations": ("i8", "always", "energy + gradient evaluations of the relaxation (start: 0 if it was "
                                    "already balanced to ftol)"),
    "wall_time": ("f8", "always", "seconds for the step (affine move, relaxation, measurements)"),
}

_UNSET = object()
_CHECKED = ("dgamma", "method", "ftol", "max_steps", "love", "rattler_threshold", "p_min", "snapshot_every",
            "minimize_options")


def _fields_for(shape, love):
    out = []
    for name, (_, when, _) in STEP_FIELDS.items():
        if when == "always" or (when == "love" and love) or (when == "dimer" and shape == "dimer"):
            out.append(name)
    return out


# -- packings <-> flat dicts ----------------------------------------------------------------------

def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return repr(obj)


def _packing_dict(p, prefix):
    info = {k: v for k, v in p.info.items() if k != "history"}
    jr = getattr(p, "jam_result", None)
    cr = getattr(p, "compression_result", None)
    return {
        f"{prefix}/jam_result_json": "null" if jr is None else json.dumps(jr.without_history().to_dict(),
                                                                         default=_json_default),
        f"{prefix}/compression_result_json": "null" if cr is None else json.dumps(cr.to_dict(), default=_json_default),
        f"{prefix}/positions": np.array(p.positions, dtype=float),
        f"{prefix}/angles": np.array(p.angles, dtype=float),
        f"{prefix}/sizes": np.array(p.sizes, dtype=float),
        f"{prefix}/shape": p.shape, f"{prefix}/alpha": float(p.alpha), f"{prefix}/box": float(p.box),
        f"{prefix}/strain": float(p.strain), f"{prefix}/pw_tol": float(p.pw_tol),
        f"{prefix}/pw_maxit": int(p.pw_maxit), f"{prefix}/skin": float(p.skin),
        f"{prefix}/info_json": json.dumps(info, default=_json_default),
    }


def _renamed(d, prefix, name, former):
    """``d[prefix/name]``, or the entry's name before version 2 (``newton_tol`` / ``newton_maxit``)."""
    key = f"{prefix}/{name}"
    return d[key] if key in d else d[f"{prefix}/{former}"]


def _packing_from(d, prefix):
    from ..packing import Packing
    from ..results import CompressionResult, JamResult
    try:
        jr = json.loads(str(d.get(f"{prefix}/jam_result_json", "null")))
        cr = json.loads(str(d.get(f"{prefix}/compression_result_json", "null")))
        return Packing(str(d[f"{prefix}/shape"]), float(d[f"{prefix}/alpha"]), np.asarray(d[f"{prefix}/positions"]),
                       np.asarray(d[f"{prefix}/angles"]), np.asarray(d[f"{prefix}/sizes"]),
                       float(d[f"{prefix}/box"]), float(d[f"{prefix}/strain"]),
                       pw_tol=float(_renamed(d, prefix, "pw_tol", "newton_tol")),
                       pw_maxit=int(_renamed(d, prefix, "pw_maxit", "newton_maxit")),
                       skin=float(d[f"{prefix}/skin"]), info=json.loads(str(d[f"{prefix}/info_json"])),
                       jam_result=None if jr is None else JamResult.from_dict(jr),
                       compression_result=None if cr is None else CompressionResult.from_dict(cr))
    except KeyError as e:
        raise ValueError(f"shear-run data lack the entry {e.args[0]!r}") from None


# -- the run ----------------------------------------------------------------------------------------

class ShearRun:
    """One quasistatic shear run: per-step arrays, the start and final packings, parameters.

    Per-step arrays (one entry per relaxed state, the start state first) are
    attributes named as in :data:`STEP_FIELDS`: ``gamma``, ``sigma_xy``,
    ``sigma_xy_love`` (only if the run was made with ``love=True``),
    ``sigma_xy_monomer`` and ``f_r_monomer`` (dimers only), ``pressure``,
    ``energy``, ``z``, ``n_contacts``, ``n_rattlers``, ``f_r``, ``nematic``,
    ``director``, ``max_force``, ``converged``, ``jammed``, ``evaluations``,
    ``wall_time``. ``steps`` holds them as a dict.

    Attributes
    ----------
    params : dict
        ``dgamma``, ``gamma_max``, ``n_planned``, ``method``, ``ftol``, ``max_steps``, ``love``,
        ``rattler_threshold``, ``p_min``, ``snapshot_every``, ``minimize_options`` (the further
        :func:`pyjam.minimize` keywords of every relaxation, e.g. ``{"rule": "energy"}``).
    start, final : Packing
        The start state and the last relaxed state (the checkpoint).
    snapshots : dict or None
        With ``snapshot_every=k``: ``step`` (M,), ``strain`` (M,), ``positions`` (M, N, 2), ``angles`` (M, N)
        of every k-th relaxed state (the start included); :meth:`frames` turns them into packings.
    modulus : float
        Linear shear modulus G of the start state (Hessian route, :func:`pyjam.shear_modulus`);
        NaN if not computed or the start is not jammed.
    phi, phi_j, dphi : float
        Packing fraction of the start, the jamming onset it was compressed from (NaN if
        unknown) and ``phi - phi_j``.
    pyjam_version : str
        Version that made the run (of the first chunk, if resumed).
    """

    def __init__(self, params, start, final, steps, *, modulus=float("nan"), phi_j=float("nan"),
                 pyjam_version=None, snapshots=None):
        from .. import __version__
        self.params = dict(params)
        self.params.setdefault("snapshot_every", None)
        self.params.setdefault("minimize_options", {})
        self.snapshots = None if snapshots is None else {k: np.asarray(v) for k, v in snapshots.items()}
        self.start = start
        self.final = final
        self.steps = {k: np.asarray(v) for k, v in steps.items()}
        self.modulus = float(modulus)
        self.phi = float(start.packing_fraction())
        self.phi_j = float(phi_j)
        self.dphi = self.phi - self.phi_j
        self.pyjam_version = __version__ if pyjam_version is None else str(pyjam_version)
        n = {v.shape for v in self.steps.values()}
        if len(n) != 1 or len(next(iter(n))) != 1:
            raise ValueError(f"per-step arrays must be 1-D of one length, got shapes {sorted(n)}")

    def __getattr__(self, name):
        steps = self.__dict__.get("steps")
        if steps is not None and name in STEP_FIELDS:
            if name in steps:
                return steps[name]
            why = "love=True" if STEP_FIELDS[name][1] == "love" else "a dimer packing"
            raise AttributeError(f"this run has no {name!r} (recorded only for {why})")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __len__(self):
        return int(self.steps["gamma"].shape[0])

    @property
    def n_done(self) -> int:
        """Strain steps done (``len(run) - 1``)."""
        return len(self) - 1

    @property
    def complete(self) -> bool:
        """All ``params["n_planned"]`` steps are done."""
        return self.n_done >= int(self.params["n_planned"])

    @property
    def shape(self) -> str:
        """Shape of the particles (of the start packing)."""
        return self.start.shape

    @property
    def alpha(self) -> float:
        """Aspect ratio (of the start packing)."""
        return self.start.alpha

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.start.n

    @property
    def unjammed_fraction(self) -> float:
        """Fraction of the states (start included) that are not jammed."""
        return float(np.mean(~self.steps["jammed"]))

    def yield_stress(self, stress="sigma_xy", **kwargs):
        """:func:`pyjam.measure.yield_stress` of this run, leaving the unjammed states out."""
        return yield_stress(self.steps["gamma"], self.steps[stress], self.steps["jammed"], **kwargs)

    def frames(self):
        """The snapshots as ``[(ShearRecord, Packing), ...]`` for :func:`pyjam.save_gsd` and
        :func:`pyjam.animate_shear` (ValueError if the run kept none: ``snapshot_every``)."""
        from ..packing import Packing
        from .step import ShearRecord
        if not self.snapshots:
            raise ValueError("this run kept no snapshots: make it with shear_run(..., snapshot_every=k)")
        s0, st = self.start, self.steps
        out = []
        for k, strain, pos, ang in zip(self.snapshots["step"], self.snapshots["strain"], self.snapshots["positions"],
                                       self.snapshots["angles"]):
            k = int(k)
            p = Packing(s0.shape, s0.alpha, pos, ang, s0.sizes.copy(), s0.box, float(strain),
                        pw_tol=s0.pw_tol, pw_maxit=s0.pw_maxit, skin=s0.skin)
            rec = ShearRecord(float(st["gamma"][k]), float(st["sigma_xy"][k]), float(st["pressure"][k]),
                              float(st["energy"][k]) / s0.n, float(st["z"][k]), float(st["f_r"][k]),
                              float(st["nematic"][k]), bool(st["converged"][k]), int(st["evaluations"][k]))
            out.append((rec, p))
        return out

    def __repr__(self):
        return (f"ShearRun(shape={self.shape!r}, alpha={self.alpha!r}, n={self.n}, dphi={self.dphi:.3g}, "
                f"dgamma={self.params['dgamma']!r}, steps={self.n_done}/{self.params['n_planned']}, "
                f"unconverged={int(np.count_nonzero(~self.steps['converged']))}, "
                f"unjammed={int(np.count_nonzero(~self.steps['jammed']))})")

    # -- dicts and files ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Flat dict: ``"steps/<field>"`` arrays, ``"start/..."`` and ``"final/..."`` packing entries,
        ``"params/json"`` and ``"summary/..."`` scalars (see docs/shear.md). Arrays are copies."""
        d: dict[str, Any] = {f"steps/{k}": np.array(v) for k, v in self.steps.items()}
        for k, v in (self.snapshots or {}).items():
            d[f"snapshots/{k}"] = np.array(v)
        d["params/json"] = json.dumps(self.params)
        for k, v in self.params.items():
            d[f"params/{k}"] = "none" if v is None else (json.dumps(v, sort_keys=True) if isinstance(v, dict) else v)
        d.update(_packing_dict(self.start, "start"))
        d.update(_packing_dict(self.final, "final"))
        d.update({"summary/modulus": self.modulus, "summary/phi": self.phi, "summary/phi_j": self.phi_j,
                  "summary/dphi": self.dphi, "summary/n_done": self.n_done, "summary/complete": self.complete,
                  "summary/unjammed_fraction": self.unjammed_fraction,
                  "summary/n_unconverged": int(np.count_nonzero(~self.steps["converged"])),
                  "summary/pyjam_version": self.pyjam_version})
        return d

    @classmethod
    def from_dict(cls, d) -> ShearRun:
        """Inverse of :meth:`to_dict` (extra keys are ignored)."""
        try:
            params = json.loads(str(d["params/json"]))
        except KeyError:
            raise ValueError("shear-run data lack 'params/json'") from None
        steps = {k[len("steps/"):]: np.asarray(v) for k, v in d.items() if k.startswith("steps/")}
        for name in steps:
            if name not in STEP_FIELDS:
                raise ValueError(f"unknown per-step field {name!r}")
            steps[name] = steps[name].astype(STEP_FIELDS[name][0], copy=False)
        if "gamma" not in steps:
            raise ValueError("shear-run data lack 'steps/gamma'")
        start, final = _packing_from(d, "start"), _packing_from(d, "final")
        snaps = {k[len("snapshots/"):]: np.asarray(v) for k, v in d.items() if k.startswith("snapshots/")}
        return cls(params, start, final, steps, modulus=float(d.get("summary/modulus", np.nan)),
                   phi_j=float(d.get("summary/phi_j", np.nan)), pyjam_version=d.get("summary/pyjam_version"),
                   snapshots=snaps or None)

    def save(self, path, *, overwrite=False):
        """Write the run to a shear-run file (HDF5, docs/file-format.md); returns the path written.

        Through :func:`pyjam.io.save_shear_run`: atomically, and only over a
        new name, an empty file or a shear-run file (symlinks followed); any
        other existing file is a ValueError unless ``overwrite=True``.
        """
        return save_shear_run(path, self.to_dict(), pyjam_version=self.pyjam_version, overwrite=overwrite)

    @classmethod
    def load(cls, path) -> ShearRun:
        """Read a run written by :meth:`save`; ValueError for a foreign, newer, damaged or altered file."""
        d = load_shear_run(path)
        try:
            return cls.from_dict(d)
        except (ValueError, TypeError, json.JSONDecodeError) as e:
            raise ValueError(f"{os.fspath(path)}: invalid shear-run data: {e}") from None


# -- measuring one relaxed state ---------------------------------------------------------------------

def _measure(p, codes0, love, rattler_threshold, p_min, rot_len):
    from ..packing import contact_network
    c = p.contacts(points=love)
    e, grad = p.model().energy_gradient(p.coordinates(), np.ones(p.n))
    scaled = grad if grad.shape[1] == 2 else np.column_stack([grad[:, :2], grad[:, 2] / rot_len])
    sv = virial_stress(c.force, c.rij, p.box)
    net = contact_network(p.n, c, p.shape, rattler_threshold)
    pressure = float(-0.5 * np.trace(sv))
    out = {"sigma_xy": float(sv[0, 1]), "pressure": pressure, "energy": float(e), "z": float(net["z"]),
           "n_contacts": int(net["n_contacts"]), "n_rattlers": int(net["n_rattlers"]),
           "f_r": changed_fraction(codes0[0], contact_codes(c.i, c.j, p.n)),
           "max_force": generalized_force(scaled)[2],
           "jammed": is_jammed(net["n_contacts"], pressure, p_min)}
    if p.rotational:
        out["nematic"], out["director"] = nematic_order(p.angles)
    else:
        out["nematic"] = out["director"] = float("nan")
    if love:
        out["sigma_xy_love"] = float(love_stress(c.force, c.p_i, c.p_j, p.box)[0, 1])
    if p.shape == "dimer":
        out["sigma_xy_monomer"] = float(monomer_virial_stress(p, c)[0, 1])
        out["f_r_monomer"] = changed_fraction(codes0[1], contact_codes(c.i, c.j, p.n, c.k_i, c.k_j))
    return out


def _codes0(p):
    c = p.contacts()
    mono = contact_codes(c.i, c.j, p.n, c.k_i, c.k_j) if p.shape == "dimer" else None
    return contact_codes(c.i, c.j, p.n), mono


def _phi_j_of(packing, phi_j):
    onset = jamming_onset(packing, phi_j)
    return float("nan") if onset is None else onset


def shear_run(packing=None, dgamma=_UNSET, gamma_max=_UNSET, *, method=_UNSET, ftol=_UNSET, max_steps=_UNSET,
              love=_UNSET, rattler_threshold=_UNSET, p_min=_UNSET, snapshot_every=_UNSET, modulus=True, phi_j=None,
              n_steps=None,
              checkpoint=None, checkpoint_every=100, resume=None, on_failure="warn", progress=None,
              **minimize_options) -> ShearRun:
    r"""Shear a packing quasistatically and measure every relaxed state; see :class:`ShearRun`.

    Parameters
    ----------
    packing : Packing
        Start state, relaxed (e.g. from :func:`pyjam.compress`); not modified.
        If its largest generalized force is not below ``ftol`` it is first
        relaxed with the run's method and ``ftol`` (``run.start`` is then that
        relaxed state, ``evaluations[0] > 0``), so that every recorded state
        meets the same force rule. May be omitted when resuming.
    dgamma : float
        Strain step (default 1e-3, the paper's); negative shears the other way.
    gamma_max : float
        Total strain (default 1.0, the paper's); ``round(gamma_max / |dgamma|)`` steps.
    method : str
        Relaxation method of :func:`pyjam.minimize`; any method ``minimize``
        accepts. Default: :func:`pyjam.policy.quasistatic_method` of the
        packing's shape ("newton" for ellipses, 5x faster than FIRE per step at
        N = 480 with the same stresses; "fire" for dimers, where Newton is
        slower, and disks). ``run.params["method"]`` records the one used.
    ftol : float
        Force rule of every relaxation: largest generalized force below ``ftol``
        (eps / b; default 1e-13).
    max_steps : int, optional
        Iteration cap of each relaxation (``minimize``'s default if None).
    love : bool
        Also record the Love stress ``sigma_xy_love``. Off by default: a run that
        does not ask for it computes no contact points.
    rattler_threshold : int
        Rattler rule for ``z`` and ``jammed`` (default 3).
    p_min : float, optional
        Pressure above which a state with a contact network counts as jammed;
        default ``100 * ftol`` (the residual pressure of an unjammed state relaxed
        to ``ftol`` is of order ``ftol``).
    snapshot_every : int, optional
        Keep the positions and angles of every k-th relaxed state (and the
        start) in ``run.snapshots``; ``run.frames()`` gives them to
        :func:`pyjam.save_gsd` or :func:`pyjam.animate_shear`.
    modulus : bool
        Compute the start state's G by the Hessian route (:func:`pyjam.shear_modulus`).
    phi_j : float, optional
        Jamming onset of the start (default :func:`pyjam.results.jamming_onset`: the
        packing's compression or jam record; NaN if unknown).
    n_steps : int, optional
        Do at most this many strain steps in this call (the run is then
        incomplete, ``run.complete`` False, and can be resumed).
    checkpoint : path, optional
        HDF5 file to save the run to every ``checkpoint_every`` steps, at the end,
        and when the run is interrupted (an exception, e.g. KeyboardInterrupt,
        between steps keeps every completed step).
    resume : ShearRun, path or True, optional
        Continue this run (``True``: the ``checkpoint`` file if it exists, else
        start afresh). Parameters are taken from the run; passing a different
        value for one of them is a ValueError, except ``gamma_max``, which may
        grow (the run is extended). The result equals an uninterrupted run bit
        for bit (except ``wall_time``).
    on_failure : {"warn", "raise"}
        A relaxation that does not converge is recorded (``converged`` False) and
        the run goes on; the failures of this call are reported once at its end
        through :func:`pyjam.errors.report_failure` (``"warn"``), or the run
        stops at the first one with :class:`~pyjam.ConvergenceError` after
        saving the checkpoint (``"raise"``).
    progress : callable, optional
        ``progress(k, n_planned, row)`` after step k, ``row`` the dict of that step's values.
    **minimize_options
        Further keywords of :func:`pyjam.minimize` for every relaxation (the start's
        included), e.g. ``method="cg", rule="energy"`` for the paper's Appendix C rule.
        Values must be numbers, strings, bools or None (they are stored in
        ``run.params["minimize_options"]`` and checked when resuming).

    Returns
    -------
    ShearRun
    """
    check_on_failure(on_failure)
    given = {"dgamma": dgamma, "gamma_max": gamma_max, "method": method, "ftol": ftol, "max_steps": max_steps,
             "love": love, "rattler_threshold": rattler_threshold, "p_min": p_min, "snapshot_every": snapshot_every,
             "minimize_options": minimize_options if minimize_options else _UNSET}
    run = _resume_source(resume, checkpoint)
    if run is not None:
        params = dict(run.params)
        for k in _CHECKED:
            v = given[k]
            if v is not _UNSET and _normalized(k, v, params) != params[k]:
                raise ValueError(f"{k} = {v!r} differs from the resumed run's {params[k]!r}")
        if packing is not None and not _same_start(packing, run):
            raise ValueError("packing differs from the resumed run's start state")
        if gamma_max is not _UNSET:
            gm = ShearOptions(dgamma=params["dgamma"], gamma_max=gamma_max).gamma_max
            n_new = int(round(gm / abs(params["dgamma"])))
            if n_new < run.n_done:
                raise ValueError(f"gamma_max = {gm!r} is below the strain already done ({run.n_done} steps)")
            params["gamma_max"], params["n_planned"] = gm, n_new
        run = ShearRun(params, run.start, run.final, run.steps, modulus=run.modulus, phi_j=run.phi_j,
                       pyjam_version=run.pyjam_version, snapshots=run.snapshots)
    else:
        if packing is None:
            raise ValueError("packing is required (or resume= a run to continue)")
        if not isinstance(packing, Packing):
            raise ValueError(f"packing must be a Packing, got {type(packing).__name__}")
        params = _new_params(given, packing.shape)
        run = _start_run(packing, params, modulus, phi_j, on_failure)
    return _advance(run, n_steps, checkpoint, checkpoint_every, on_failure, progress)


def _same_start(packing, run):
    s = run.start
    if (packing.shape, packing.n, packing.alpha, packing.box) != (s.shape, s.n, s.alpha, s.box):
        return False
    if run.steps["evaluations"][0] > 0:     # the start was relaxed to the run's ftol: it moved by the residual
        return bool(np.allclose(packing.positions, s.positions, rtol=0, atol=1e-6))
    return bool(np.array_equal(packing.positions, s.positions) and np.array_equal(packing.angles, s.angles))


def _normalized(k, v, params):
    """The value ``v`` given for parameter ``k`` on resuming, as the run stores it (validated)."""
    if k == "minimize_options":
        return dict(ShearOptions(minimize_options=v, method=params["method"]).minimize_options)
    if k in ("p_min", "max_steps") and v is None:
        return v if k == "max_steps" else 100.0 * params["ftol"]
    return getattr(ShearOptions(**{k: v}), k)


def _new_params(given, shape):
    """The run's stored parameters from the arguments given (validated by :class:`ShearOptions`)."""
    g = {k: v for k, v in given.items() if v is not _UNSET}
    opts = ShearOptions(**g).resolved(shape)
    d = opts.params()
    order = ("dgamma", "gamma_max", "n_planned", "method", "ftol", "max_steps", "love", "rattler_threshold", "p_min",
             "snapshot_every", "minimize_options")
    return {k: d[k] for k in order}


def _resume_source(resume, checkpoint):
    if resume is None or resume is False:
        return None
    if isinstance(resume, ShearRun):
        return resume
    if resume is True:
        if checkpoint is None:
            raise ValueError("resume=True needs a checkpoint path")
        return ShearRun.load(checkpoint) if os.path.exists(os.fspath(checkpoint)) else None
    if isinstance(resume, (str, os.PathLike)):
        return ShearRun.load(resume)
    raise ValueError(f"resume must be a ShearRun, a path or True, got {type(resume).__name__}")


def _start_run(packing, params, modulus, phi_j, on_failure):
    from ..minimize import rotation_lengths
    from ..packing import Packing
    if not isinstance(packing, Packing):
        raise ValueError(f"packing must be a Packing, got {type(packing).__name__}")
    from ..minimize import minimize_with_retry
    t0 = time.perf_counter()
    start = packing.copy()
    rl = rotation_lengths(start) if start.rotational else np.ones(start.n)
    evals, converged = 0, True
    _, grad = start.model().energy_gradient(start.coordinates(rl), rl)
    if generalized_force(grad)[2] >= params["ftol"]:
        # hold the start state to the run's own force rule (it moves only by the residual)
        start, res = minimize_with_retry(start, params["method"], ftol=params["ftol"], max_steps=params["max_steps"],
                                         **params["minimize_options"])
        evals, converged = int(res.evaluations), bool(res.converged)
        start = start.copy()
    row = _measure(start.copy(), _codes0(start), params["love"], params["rattler_threshold"], params["p_min"], rl)
    row.update(gamma=0.0, evaluations=evals, converged=converged)
    g = float("nan")
    if modulus and row["jammed"]:
        # an unjammed start (no contact network or zero pressure) has no linear response: G stays NaN
        from ..hessian import shear_modulus
        g = float(shear_modulus(start, on_failure=on_failure))
    row["wall_time"] = time.perf_counter() - t0
    names = _fields_for(start.shape, params["love"])
    steps = {k: np.array([row[k]], dtype=STEP_FIELDS[k][0]) for k in names}
    snaps = None
    if params["snapshot_every"]:
        snaps = {"step": np.array([0]), "strain": np.array([start.strain]), "positions": start.positions[None].copy(),
                 "angles": start.angles[None].copy()}
    return ShearRun(params, start, start.copy(), steps, modulus=g, phi_j=_phi_j_of(packing, phi_j), snapshots=snaps)


def _advance(run, n_steps, checkpoint, checkpoint_every, on_failure, progress):
    from ..minimize import rotation_lengths
    from .step import shear_step
    prm = run.params
    mopts = prm.get("minimize_options") or {}
    if n_steps is not None and (isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 0):
        raise ValueError(f"n_steps must be a non-negative integer or None, got {n_steps!r}")
    every = int(checkpoint_every)
    if every < 1:
        raise ValueError(f"checkpoint_every must be >= 1, got {checkpoint_every!r}")
    names = list(run.steps)
    cols = {k: list(v.tolist()) for k, v in run.steps.items()}
    snaps = {k: list(v) for k, v in run.snapshots.items()} if run.snapshots else None
    snap_every = prm.get("snapshot_every")
    p = run.final
    codes0 = _codes0(run.start)
    g0 = run.start.strain
    rl = rotation_lengths(p) if p.rotational else np.ones(p.n)
    last = prm["n_planned"] if n_steps is None else min(prm["n_planned"], run.n_done + int(n_steps))
    failures = []
    if run.n_done == 0 and not run.steps["converged"][0]:
        failures.append((0, 0.0, float(run.steps["max_force"][0]), int(run.steps["evaluations"][0]), ""))

    def snapshot():
        steps = {k: np.array(cols[k], dtype=STEP_FIELDS[k][0]) for k in names}
        sn = None if snaps is None else {k: np.array(v) for k, v in snaps.items()}
        return ShearRun(prm, run.start, p, steps, modulus=run.modulus, phi_j=run.phi_j,
                        pyjam_version=run.pyjam_version, snapshots=sn)

    k = run.n_done
    committed = (k, p)
    try:
        while k < last:
            k += 1
            t0 = time.perf_counter()
            # one step from (a copy of) the last relaxed packing: a fresh model and pair list
            q, res = shear_step(p, prm["dgamma"], method=prm["method"], ftol=prm["ftol"], max_steps=prm["max_steps"],
                                **mopts)
            row = _measure(q, codes0, prm["love"], prm["rattler_threshold"], prm["p_min"], rl)
            row.update(gamma=q.strain - g0, converged=bool(res.converged), evaluations=int(res.evaluations),
                       wall_time=time.perf_counter() - t0)
            for name in names:
                cols[name].append(row[name])
            committed = (k, q)          # one assignment: consistent if interrupted anywhere
            p = q
            if snaps is not None and k % snap_every == 0:
                for key, v in (("step", k), ("strain", q.strain), ("positions", q.positions.copy()),
                               ("angles", q.angles.copy())):
                    snaps[key].append(v)
            if not row["converged"]:
                failures.append((k, row["gamma"], row["max_force"], row["evaluations"], f"{res.stop}: {res.message}"))
                if on_failure == "raise":
                    if checkpoint is not None:
                        snapshot().save(checkpoint)
                    raise ConvergenceError(_failure_message(run, failures))
            if progress is not None:
                progress(k, prm["n_planned"], row)
            if checkpoint is not None and (k % every == 0 or k == last):
                snapshot().save(checkpoint)
    except ConvergenceError:
        raise
    except BaseException:
        # keep every completed step: the checkpoint is consistent between steps
        if checkpoint is not None:
            k, p = committed
            for c in cols.values():
                del c[k + 1:]
            if snaps is not None:
                keep = sum(1 for s in snaps["step"] if s <= k)
                n_full = min(len(v) for v in snaps.values())
                keep = min(keep, n_full)
                for v in snaps.values():
                    del v[keep:]
            snapshot().save(checkpoint)
        raise
    out = snapshot()
    if checkpoint is not None and run.n_done == last:     # nothing done in this call: still write it
        out.save(checkpoint)
    if failures:
        report_failure(_failure_message(run, failures), on_failure, stacklevel=3)
    return out


def _failure_message(run, failures):
    k, g, f, ev, why = failures[0]
    prm = run.params
    extra = "".join(f", {k}={v!r}" for k, v in (prm.get("minimize_options") or {}).items())
    return (f"shear_run(shape={run.shape!r}, alpha={run.alpha}, n={run.n}, dgamma={prm['dgamma']!r}, "
            f"method={prm['method']!r}, ftol={prm['ftol']!r}{extra}): {len(failures)} relaxation(s) did not converge, "
            f"first at step {k} (gamma = {g:.6g}: max generalized force {f:.3e} after {ev} evaluations"
            + (f"; {why}" if why else "") + "); see run.converged")
