r"""A whole quasistatic shear run as one object: :func:`shear_run` -> :class:`ShearRun`.

:func:`shear_run` shears a packing one step at a time (the Lees-Edwards step
with the Eq. 3 rotation rule and a full relaxation) and measures every relaxed
state: the same start, steps and measurements as the generator
:func:`pyjam.quasistatic_shear` (:func:`pyjam.shear.step.sheared_states`,
:func:`pyjam.shear.record.measure_state`), kept as one array per field of
:class:`~pyjam.shear.ShearRecord`, with checkpoints, snapshots, resuming and
the start state's modulus.

Reproducibility. Each step starts from the last relaxed packing with a fresh
energy model (fresh Verlet pair list). The pair order, and with it the order
of the energy and force sums, then depends only on that packing and not on
when an earlier step last rebuilt the list, so a run is a function of its
start state and parameters step by step: a run interrupted (checkpoint = the
last relaxed packing and the records so far) and resumed equals an
uninterrupted one bit for bit (``tests/shear/test_run.py`` checks with ``==``).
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

from .._validate import check_bool, check_int
from ..errors import ConvergenceError, check_on_failure, report_failure
from ..io.shear_runs import load_shear_run, save_shear_run
from ..measure import yield_stress
from ..packing import Packing
from ..results import jamming_onset
from .options import ShearOptions, split_keywords
from .record import FIELDS, ShearRecord, fields_for, measure_state, reference_contacts
from .step import balanced_start, rotation_lengths_of, sheared_states, with_wall_time

__all__ = ["ShearRun", "shear_run", "STEP_FIELDS"]

#: Per-step arrays of a :class:`ShearRun`: the fields of :class:`~pyjam.shear.ShearRecord`
#: (:data:`pyjam.shear.record.FIELDS`): name -> (dtype, present when, meaning).
STEP_FIELDS = FIELDS

_UNSET = object()
_TEXT = tuple(k for k, (dtype, _, _) in FIELDS.items() if dtype == "U")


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

    Per-step arrays (one entry per relaxed state, the start state first) are the
    fields of :class:`~pyjam.shear.ShearRecord` (:data:`STEP_FIELDS`), as attributes
    (``run.sigma_xy``) and in the dict ``steps``: ``gamma``, ``sigma_xy``,
    ``sigma_xy_love`` (only if the run was made with ``love=True``),
    ``sigma_xy_monomer`` (dimers only), ``pressure``, ``energy``,
    ``energy_per_particle``, ``z``, ``n_contacts``, ``n_rattlers``, ``f_r``,
    ``f_r_monomer``, ``nematic``, ``director``, ``max_force``, ``converged``,
    ``jammed``, ``evaluations``, ``wall_time``, ``stop``, ``message``.
    :meth:`record` gives step k as a ShearRecord, equal to the one
    :func:`pyjam.quasistatic_shear` yields for that state.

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

    def record(self, k) -> ShearRecord:
        """Step ``k`` (0: the start) as a :class:`~pyjam.shear.ShearRecord` (None for a field not recorded)."""
        k = int(k)
        if not -len(self) <= k < len(self):
            raise IndexError(f"step {k} out of range for a run of {len(self)} records")
        return ShearRecord.from_dict({name: self.steps[name][k] for name in self.steps})

    def records(self) -> list:
        """Every step as a :class:`~pyjam.shear.ShearRecord`, the start first."""
        return [self.record(k) for k in range(len(self))]

    def frames(self):
        """The snapshots as ``[(ShearRecord, Packing), ...]`` for :func:`pyjam.save_gsd` and
        :func:`pyjam.animate_shear` (ValueError if the run kept none: ``snapshot_every``)."""
        if not self.snapshots:
            raise ValueError("this run kept no snapshots: make it with shear_run(..., snapshot_every=k)")
        s0 = self.start
        out = []
        for k, strain, pos, ang in zip(self.snapshots["step"], self.snapshots["strain"], self.snapshots["positions"],
                                       self.snapshots["angles"]):
            p = Packing(s0.shape, s0.alpha, pos, ang, s0.sizes.copy(), s0.box, float(strain),
                        pw_tol=s0.pw_tol, pw_maxit=s0.pw_maxit, skin=s0.skin)
            out.append((self.record(k), p))
        return out

    def __repr__(self):
        return (f"ShearRun(shape={self.shape!r}, alpha={self.alpha!r}, n={self.n}, dphi={self.dphi:.3g}, "
                f"dgamma={self.params['dgamma']!r}, steps={self.n_done}/{self.params['n_planned']}, "
                f"unconverged={int(np.count_nonzero(~self.steps['converged']))}, "
                f"unjammed={int(np.count_nonzero(~self.steps['jammed']))})")

    # -- dicts and files ------------------------------------------------------------------------
    def to_dict(self, *, packings=True) -> dict:
        """THE serialization of a run: a flat dict whose keys are the HDF5 paths of the run file.

        ``"steps/<field>"`` arrays (``stop`` and ``message`` as UTF-8 byte strings, dtype ``S``),
        ``"snapshots/<name>"`` arrays, ``"params/json"`` (authoritative) and one browsing copy per
        parameter, ``"summary/<name>"`` scalars, and the ``"start/..."`` and ``"final/..."`` packing
        entries (``packings=False`` leaves these out: the ensemble store keeps the two packings as
        packings, :func:`pyjam.ensemble.kinds.shear_values`). See docs/shear.md. Arrays are copies.
        """
        d: dict[str, Any] = {}
        for k, v in self.steps.items():
            d[f"steps/{k}"] = (np.array([x.encode("utf-8") for x in v.tolist()], dtype="S") if k in _TEXT
                               else np.array(v))
        for k, v in (self.snapshots or {}).items():
            d[f"snapshots/{k}"] = np.array(v)
        d["params/json"] = json.dumps(self.params)
        for k, v in self.params.items():
            d[f"params/{k}"] = "none" if v is None else (json.dumps(v, sort_keys=True) if isinstance(v, dict) else v)
        if packings:
            d.update(_packing_dict(self.start, "start"))
            d.update(_packing_dict(self.final, "final"))
        d.update({"summary/modulus": self.modulus, "summary/phi": self.phi, "summary/phi_j": self.phi_j,
                  "summary/dphi": self.dphi, "summary/n_done": self.n_done,
                  "summary/n_planned": int(self.params["n_planned"]), "summary/complete": self.complete,
                  "summary/unjammed_fraction": self.unjammed_fraction,
                  "summary/n_unconverged": int(np.count_nonzero(~self.steps["converged"])),
                  "summary/wall_time": float(np.sum(self.steps["wall_time"])),
                  "summary/pyjam_version": self.pyjam_version})
        return d

    @classmethod
    def from_dict(cls, d, *, start=None, final=None) -> ShearRun:
        """Inverse of :meth:`to_dict` (extra keys are ignored); ``start``, ``final``: the packings, if
        the dict was made with ``packings=False``.

        Data of format 1 and 2 (before every step carried every :class:`~pyjam.shear.ShearRecord`
        field) are completed: ``energy_per_particle = energy / N`` (as computed now),
        ``f_r_monomer = f_r`` for ellipses and disks (the monomer pair is the particle pair),
        ``stop`` and ``message`` empty (not recorded then).
        """
        try:
            params = json.loads(str(d["params/json"]))
        except KeyError:
            raise ValueError("shear-run data lack 'params/json'") from None
        steps = {k[len("steps/"):]: np.asarray(v) for k, v in d.items() if k.startswith("steps/")}
        for name in steps:
            if name not in STEP_FIELDS:
                raise ValueError(f"unknown per-step field {name!r}")
            if name in _TEXT:
                steps[name] = np.array([x.decode("utf-8") if isinstance(x, bytes) else str(x)
                                        for x in steps[name].reshape(-1).tolist()], dtype=str)
            else:
                steps[name] = steps[name].astype(STEP_FIELDS[name][0], copy=False)
        if "gamma" not in steps:
            raise ValueError("shear-run data lack 'steps/gamma'")
        start = _packing_from(d, "start") if start is None else start
        final = _packing_from(d, "final") if final is None else final
        _complete_steps(steps, start)
        missing = [k for k in fields_for(start.shape, bool(params.get("love"))) if k not in steps]
        if missing:
            raise ValueError(f"shear-run data lack the per-step field(s) {', '.join(missing)}")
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


def _complete_steps(steps, start):
    """Fill the fields that runs of format 1 and 2 did not store (see :meth:`ShearRun.from_dict`)."""
    n = steps["gamma"].shape[0]
    if "energy_per_particle" not in steps and "energy" in steps:
        steps["energy_per_particle"] = steps["energy"] / start.n
    if "f_r_monomer" not in steps and "f_r" in steps and start.shape != "dimer":
        steps["f_r_monomer"] = steps["f_r"].copy()
    for name in _TEXT:
        if name not in steps:
            steps[name] = np.full(n, "", dtype=str)


def _phi_j_of(packing, phi_j):
    onset = jamming_onset(packing, phi_j)
    return float("nan") if onset is None else onset


def shear_run(packing=None, dgamma=_UNSET, gamma_max=_UNSET, *, options=None, modulus=True, phi_j=None, n_steps=None,
              checkpoint=None, checkpoint_every=100, resume=None, on_failure="warn", progress=None,
              **keywords) -> ShearRun:
    r"""Shear a packing quasistatically and measure every relaxed state; see :class:`ShearRun`.

    Parameters
    ----------
    packing : Packing
        Start state, relaxed (e.g. from :func:`pyjam.compress`); not modified.
        If its largest generalized force is not below ``ftol`` it is first
        relaxed with the run's method and ``ftol`` (``run.start`` is then that
        relaxed state, ``evaluations[0] > 0``), so that every recorded state
        meets the same force rule. May be omitted when resuming.
    dgamma, gamma_max : float
        Strain step (default 1e-3, the paper's; negative shears the other way) and
        total strain (default 1.0): ``round(gamma_max / |dgamma|)`` steps, at most
        :data:`pyjam.shear.MAX_SHEAR_STEPS`.
    options : ShearOptions, optional
        Every shear parameter (:class:`pyjam.ShearOptions`: ``method`` (default the
        shape's, :func:`pyjam.policy.quasistatic_method`), ``ftol`` (1e-13),
        ``max_steps``, ``love`` (also record ``sigma_xy_love``; a run that does not ask
        computes no contact points), ``rattler_threshold`` (3), ``p_min`` (default
        ``100 * ftol``), ``snapshot_every`` (keep every k-th state for :meth:`ShearRun.frames`),
        ``minimize_options``). ``run.params`` records them resolved (``ShearOptions.params()``).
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
        ``progress(k, n_planned, record)`` after step k (the step's :class:`~pyjam.shear.ShearRecord`).
    **keywords
        :class:`~pyjam.ShearOptions` fields by name (``method="cg"``, ``love=True``; they
        override ``options``) and further keywords of :func:`pyjam.minimize` for every
        relaxation (the start's included), e.g. ``method="cg", rule="energy"`` for the
        paper's Appendix C rule. Values must be numbers, strings, bools or None (they are
        stored in ``run.params["minimize_options"]`` and checked when resuming).

    Returns
    -------
    ShearRun
    """
    check_on_failure(on_failure)
    modulus = check_bool("modulus", modulus)
    given = split_keywords(keywords)
    for name, value in (("dgamma", dgamma), ("gamma_max", gamma_max)):
        if value is not _UNSET:
            given[name] = value
    if options is not None:
        if not isinstance(options, ShearOptions):
            raise ValueError(f"options must be a ShearOptions, got {type(options).__name__}")
        given = dict(options.params(), **given)
        given.pop("n_planned")
    run = _resume_source(resume, checkpoint)
    if run is not None:
        run = _resumed(run, packing, given)
    else:
        if packing is None:
            raise ValueError("packing is required (or resume= a run to continue)")
        if not isinstance(packing, Packing):
            raise ValueError(f"packing must be a Packing, got {type(packing).__name__}")
        opts = ShearOptions(**given).resolved(packing.shape)
        run = _start_run(packing, opts, modulus, phi_j, on_failure)
    return _advance(run, n_steps, checkpoint, checkpoint_every, on_failure, progress)


def _resumed(run, packing, given):
    """``run`` to continue, with ``gamma_max`` extended if given; ValueError if another given parameter differs."""
    params = dict(run.params)
    stored = ShearOptions.from_params(params)
    for k, v in given.items():
        if k == "gamma_max":
            continue
        if stored.replace(**{k: v}).resolved(run.shape).params()[k] != params[k]:
            raise ValueError(f"{k} = {v!r} differs from the resumed run's {params[k]!r}")
    if packing is not None and not _same_start(packing, run):
        raise ValueError("packing differs from the resumed run's start state")
    if "gamma_max" in given:
        gm = ShearOptions(dgamma=params["dgamma"], gamma_max=given["gamma_max"]).gamma_max
        n_new = int(round(gm / abs(params["dgamma"])))
        if n_new < run.n_done:
            raise ValueError(f"gamma_max = {gm!r} is below the strain already done ({run.n_done} steps)")
        params["gamma_max"], params["n_planned"] = gm, n_new
    return ShearRun(params, run.start, run.final, run.steps, modulus=run.modulus, phi_j=run.phi_j,
                    pyjam_version=run.pyjam_version, snapshots=run.snapshots)


def _same_start(packing, run):
    s = run.start
    if (packing.shape, packing.n, packing.alpha, packing.box) != (s.shape, s.n, s.alpha, s.box):
        return False
    if run.steps["evaluations"][0] > 0:     # the start was relaxed to the run's ftol: it moved by the residual
        return bool(np.allclose(packing.positions, s.positions, rtol=0, atol=1e-6))
    return bool(np.array_equal(packing.positions, s.positions) and np.array_equal(packing.angles, s.angles))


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


def _start_run(packing, opts, modulus, phi_j, on_failure):
    """The run of its start state alone: balanced (:func:`pyjam.shear.step.balanced_start`), measured, G."""
    from ..hessian import shear_modulus
    t0 = time.perf_counter()
    rl = rotation_lengths_of(packing)
    start, res = balanced_start(packing, opts, rl)
    rec = measure_state(start.copy(), reference_contacts(start), opts, gamma=0.0, rot_len=rl, relaxation=res)
    g = float("nan")
    if modulus and rec.jammed:
        # an unjammed start (no contact network or zero pressure) has no linear response: G stays NaN
        g = float(shear_modulus(start, on_failure=on_failure))
    rec = with_wall_time(rec, time.perf_counter() - t0)
    steps = {k: np.array([getattr(rec, k)], dtype=STEP_FIELDS[k][0]) for k in fields_for(start.shape, opts.love)}
    snaps = None
    if opts.snapshot_every:
        snaps = {"step": np.array([0]), "strain": np.array([start.strain]), "positions": start.positions[None].copy(),
                 "angles": start.angles[None].copy()}
    return ShearRun(opts.params(), start, start.copy(), steps, modulus=g, phi_j=_phi_j_of(packing, phi_j),
                    snapshots=snaps)


def _advance(run, n_steps, checkpoint, checkpoint_every, on_failure, progress):
    prm = run.params
    opts = ShearOptions.from_params(prm).resolved(run.shape)
    if n_steps is not None:
        n_steps = check_int("n_steps", n_steps, minimum=0)
    every = check_int("checkpoint_every", checkpoint_every, minimum=1)
    names = list(run.steps)
    cols = {k: list(v.tolist()) for k, v in run.steps.items()}
    snaps = {k: list(v) for k, v in run.snapshots.items()} if run.snapshots else None
    snap_every = prm.get("snapshot_every")
    p = run.final
    reference = reference_contacts(run.start)
    rl = rotation_lengths_of(run.start)
    last = prm["n_planned"] if n_steps is None else min(prm["n_planned"], run.n_done + n_steps)
    failures = []
    if run.n_done == 0 and not run.steps["converged"][0]:
        failures.append((0, 0.0, float(run.steps["max_force"][0]), int(run.steps["evaluations"][0]),
                         f"{run.steps['stop'][0]}: {run.steps['message'][0]}"))

    def snapshot():
        steps = {k: np.array(cols[k], dtype=STEP_FIELDS[k][0]) for k in names}
        sn = None if snaps is None else {k: np.array(v) for k, v in snaps.items()}
        return ShearRun(prm, run.start, p, steps, modulus=run.modulus, phi_j=run.phi_j,
                        pyjam_version=run.pyjam_version, snapshots=sn)

    committed = (run.n_done, p)
    try:
        # one step at a time from the last relaxed packing, each with a fresh model and pair list
        for k, rec, q in sheared_states(p, reference, run.start.strain, opts, rl, run.n_done + 1, last):
            for name in names:
                cols[name].append(getattr(rec, name))
            committed = (k, q)          # one assignment: consistent if interrupted anywhere
            p = q
            if snaps is not None and k % snap_every == 0:
                for key, v in (("step", k), ("strain", q.strain), ("positions", q.positions.copy()),
                               ("angles", q.angles.copy())):
                    snaps[key].append(v)
            if not rec.converged:
                failures.append((k, rec.gamma, rec.max_force, rec.evaluations, f"{rec.stop}: {rec.message}"))
                if on_failure == "raise":
                    if checkpoint is not None:
                        snapshot().save(checkpoint)
                    raise ConvergenceError(_failure_message(run, failures))
            if progress is not None:
                progress(k, prm["n_planned"], rec)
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
            + (f"; {why}" if why.strip(": ") else "") + "); see run.converged")
