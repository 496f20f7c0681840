"""Quasistatic simple shear with Lees-Edwards boundaries (Schreck, Xu and O'Hern, Section 3).

Each step applies the affine map of Eqs. 2-3 (``x -> x + dgamma y``,
``cot theta -> cot theta + dgamma``, images across the top shifted by
``gamma L``) and relaxes the packing at fixed box and strain
(:func:`shear_step`). :func:`quasistatic_shear` yields one
:class:`~pyjam.shear.ShearRecord` per relaxed state (every measurement of
:func:`pyjam.shear.record.measure_state`); :func:`pyjam.shear_run` is made
of the same start, steps and measurements (:func:`balanced_start`,
:func:`sheared_states`), so a generator's records and a run's arrays are
equal bit for bit.
"""
from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from .._validate import check_bool, check_callable, check_finite_scalar
from ..errors import check_on_failure, report_failure
from ..minimize import minimize_with_retry, rotation_lengths
from ..packing import Packing
from ..policy import generalized_force
from .options import ShearOptions, check_minimize_options
from .record import ShearRecord, measure_state, reference_contacts

__all__ = ["quasistatic_shear", "shear_step", "ShearRecord", "check_minimize_options", "balanced_start",
           "sheared_states"]

_UNSET = object()


def _step(packing, options, copy=True):
    """The affine map by ``options.dgamma`` and one relaxation (``options`` resolved)."""
    p = packing.copy() if copy else packing
    p.affine_shear(options.dgamma)
    return minimize_with_retry(p, options.method, ftol=options.ftol, max_steps=options.max_steps, copy=False,
                               **options.minimize_options)


def shear_step(packing, dgamma=_UNSET, *, options=None, copy=True, **keywords):
    """One quasistatic shear step: the affine map by ``dgamma``, then a relaxation at fixed box and strain.

    Parameters
    ----------
    packing : Packing
        The relaxed state to step from.
    dgamma : float
        Strain increment (nonzero, finite); default ``options.dgamma``.
    options : ShearOptions, optional
        The relaxation: ``method`` (None: the shape's default,
        :func:`pyjam.policy.quasistatic_method`), ``ftol``, ``max_steps``,
        ``minimize_options`` (the other fields are measurements and not used here).
    copy : bool
        Step a copy (default; the copy starts with a fresh energy model and so a
        fresh pair list, which makes the step a function of ``packing`` alone) or
        ``packing`` itself, in place, keeping its model.
    **keywords
        ShearOptions fields by name (``method="cg"``, ``ftol=...``) and further
        :func:`pyjam.minimize` keywords (``rule="energy"``: the paper's Appendix C rule).

    Returns
    -------
    (Packing, MinimizeResult)
        The relaxed packing and the relaxation's record (``converged``, ``stop``,
        ``message``, ``evaluations``, ...). Nothing is measured: callers measure
        what they need. A relaxation that stops at its step cap is continued once
        with 10x the cap (:func:`pyjam.minimize_with_retry`), as in the jam protocol
        and the compression ladders: a state at the edge of unjamming can descend
        very slowly.
    """
    if not isinstance(packing, Packing):
        raise ValueError(f"packing must be a Packing, got {type(packing).__name__}")
    if dgamma is not _UNSET:
        dgamma = check_finite_scalar("dgamma", dgamma)
        keywords.update(dgamma=dgamma, gamma_max=abs(dgamma) if dgamma != 0 else 1.0)
    copy = check_bool("copy", copy)
    opts = ShearOptions.of(options, **keywords).resolved(packing.shape)
    return _step(packing, opts, copy)


def balanced_start(packing, options, rot_len):
    """The start of a shear run: a copy of ``packing``, first relaxed with the run's rule if its largest
    generalized force is not below ``options.ftol`` (then it moves by the residual only).

    Returns ``(start, relaxation)``; ``relaxation`` is None when the packing was balanced already.
    """
    start = packing.copy()
    _, grad = start.model().energy_gradient(start.coordinates(rot_len), rot_len)
    if generalized_force(grad)[2] < options.ftol:
        return start, None
    start, res = minimize_with_retry(start, options.method, ftol=options.ftol, max_steps=options.max_steps,
                                     **options.minimize_options)
    return start.copy(), res


def rotation_lengths_of(packing):
    """The l_i of the generalized force of a shear run (ones for disks)."""
    return rotation_lengths(packing) if packing.rotational else np.ones(packing.n)


def sheared_states(packing, reference, g0, options, rot_len, first, last):
    """Steps ``first .. last`` (1-based) from the relaxed ``packing``: yields ``(k, record, state)``.

    Each step starts from a copy of the last relaxed state (a fresh energy model and pair list,
    so that the step is a function of that state alone) and is measured once
    (:func:`pyjam.shear.record.measure_state`; ``gamma = strain - g0``).
    """
    p = packing
    for k in range(first, last + 1):
        t0 = time.perf_counter()
        q, res = _step(p, options)
        rec = measure_state(q, reference, options, gamma=q.strain - g0, rot_len=rot_len, relaxation=res, started=t0)
        yield k, rec, q
        p = q


def _deprecated_stress(keywords):
    if "stress" not in keywords:
        return
    stress = keywords.pop("stress")
    if stress not in ("virial", "love"):
        raise ValueError(f"stress must be 'virial' or 'love', got {stress!r}")
    warnings.warn("quasistatic_shear: stress= is deprecated: every record has sigma_xy (the virial) and, with "
                  "love=True, sigma_xy_love (the Love form)", DeprecationWarning, stacklevel=3)
    if stress == "love":
        keywords.setdefault("love", True)


def quasistatic_shear(packing, dgamma=_UNSET, gamma_max=_UNSET, *, options=None, progress=None, keep_packings=False,
                      on_failure="warn", include_start=True, **keywords):
    """Shear a packing quasistatically and yield one :class:`ShearRecord` per relaxed state.

    The same states and measurements as :func:`pyjam.shear_run` (whose per-step
    arrays are these records' fields), one at a time and without files.

    Parameters
    ----------
    packing : Packing
        Start (usually relaxed at some phi - phi_J); it is not modified. If its
        largest generalized force is not below ``ftol`` it is first relaxed with
        the run's rule (the first record is that state; ``evaluations > 0``).
    dgamma, gamma_max : float
        Strain step (nonzero; negative shears the other way) and total strain
        (:class:`ShearOptions`; default 1e-3 and 1, the paper's).
    options : ShearOptions, optional
        Every shear parameter (``method``, ``ftol``, ``max_steps``, ``love``,
        ``rattler_threshold``, ``p_min``, ``minimize_options``; ``snapshot_every``
        is :func:`pyjam.shear_run`'s: here use ``keep_packings``).
    progress : callable, optional
        ``progress(k, n_steps, record)`` after each step.
    keep_packings : bool
        Also yield the relaxed packing: items become ``(record, packing)``.
    on_failure : {"warn", "raise"}
        A relaxation that does not converge: a :class:`pyjam.ConvergenceWarning`
        and a record with ``converged = False`` (the run goes on, so that a long
        run is not lost), or :class:`pyjam.ConvergenceError`.
    include_start : bool
        Yield the record of the unsheared state first (default).
    **keywords
        :class:`ShearOptions` fields by name (they override ``options``) and further
        keywords of :func:`pyjam.minimize` for every relaxation, e.g. ``method="cg",
        rule="energy"`` (the paper's Appendix C rule). ``stress=`` is deprecated
        (every record has ``sigma_xy``, the virial, and with ``love=True`` ``sigma_xy_love``).

    Yields
    ------
    ShearRecord (or (ShearRecord, Packing)), starting with the unsheared state
    (unless ``include_start=False``). See also :func:`shear_step`, one step
    without any measurement.
    """
    if not isinstance(packing, Packing):
        raise ValueError(f"packing must be a Packing, got {type(packing).__name__}")
    _deprecated_stress(keywords)
    for name, value in (("dgamma", dgamma), ("gamma_max", gamma_max)):
        if value is not _UNSET:
            keywords[name] = value
    opts = ShearOptions.of(options, **keywords).resolved(packing.shape)
    check_callable("progress", progress)
    keep_packings = check_bool("keep_packings", keep_packings)
    on_failure = check_on_failure(on_failure)
    include_start = check_bool("include_start", include_start)
    return _shear(packing, opts, progress, keep_packings, on_failure, include_start)


def _shear(packing, opts, progress, keep_packings, on_failure, include_start):
    rl = rotation_lengths_of(packing)
    t0 = time.perf_counter()
    start, res = balanced_start(packing, opts, rl)
    reference = reference_contacts(start)
    n_steps = opts.n_planned
    if res is not None and not res.converged:
        report_failure(f"quasistatic_shear: the relaxation of the start state did not converge: {res.message}",
                       on_failure)
    if include_start:
        rec = measure_state(start.copy(), reference, opts, gamma=0.0, rot_len=rl, relaxation=res, started=t0)
        yield (rec, start.copy()) if keep_packings else rec
    for k, rec, q in sheared_states(start, reference, start.strain, opts, rl, 1, n_steps):
        if not rec.converged:
            report_failure(f"quasistatic_shear: the relaxation at gamma = {rec.gamma:g} (step {k} of {n_steps}) "
                           f"did not converge: {rec.message}", on_failure)
        if progress is not None:
            progress(k, n_steps, rec)
        yield (rec, q.copy()) if keep_packings else rec


def with_wall_time(record, seconds) -> ShearRecord:
    """``record`` with ``wall_time`` replaced."""
    return dataclasses.replace(record, wall_time=float(seconds))
