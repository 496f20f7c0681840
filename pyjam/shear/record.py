r"""One measured relaxed state of a shear run: :class:`ShearRecord`, and :func:`measure_state`, which makes it.

Every route that shears measures its states here, once, with the definitions of
:mod:`pyjam.measure`: the generator :func:`pyjam.quasistatic_shear` yields these
records, :class:`pyjam.ShearRun`'s per-step arrays are their fields
(:data:`FIELDS`), the ensemble store and the run file keep those arrays, and a GSD
export writes one record per frame. A field therefore means one thing whichever route
made it.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from ..io.gsd import register_record_type
from ..measure import (contact_changes, contact_reference, is_jammed, love_stress, monomer_virial_stress,
                       packing_nematic_order, pressure, virial_stress)
from ..packing import contact_network
from ..policy import generalized_force

__all__ = ["ShearRecord", "FIELDS", "fields_for", "measure_state", "reference_contacts"]

#: The fields of a :class:`ShearRecord` = the per-step arrays of a :class:`pyjam.ShearRun`:
#: name -> (NumPy dtype of the run's array, when it is measured, meaning). ``when``: ``"always"``;
#: ``"love"``: only with ``love=True`` (None otherwise); ``"dimer"``: only for dimers (None otherwise).
FIELDS = {
    "gamma": ("f8", "always", "accumulated strain since the start state (unwrapped)"),
    "sigma_xy": ("f8", "always", "shear stress, virial over particle centres (Eq. 20), eps / b^2"),
    "sigma_xy_love": ("f8", "love", "shear stress, Love form with Appendix D's contact points (Eq. 21)"),
    "sigma_xy_monomer": ("f8", "dimer", "virial over monomer pairs (monomer-centre separations; not the stress)"),
    "pressure": ("f8", "always", "-trace(Sigma)/2 of the virial tensor, eps / b^2"),
    "energy": ("f8", "always", "total potential energy V, eps"),
    "energy_per_particle": ("f8", "always", "V / N, eps"),
    "z": ("f8", "always", "contact number 2 N_c / (N - N_r) after recursive rattler removal"),
    "n_contacts": ("i8", "always", "N_c after rattler removal (dimers: monomer pairs)"),
    "n_rattlers": ("i8", "always", "N_r"),
    "f_r": ("f8", "always", "fraction of the particle-pair contacts not present at gamma = 0 (NaN: no contacts)"),
    "f_r_monomer": ("f8", "always", "the same per monomer pair (ellipses, disks: the particle pair, = f_r)"),
    "nematic": ("f8", "always", "S = |<exp 2 i theta>| = <cos 2(theta - theta_0)> (NaN for disks)"),
    "director": ("f8", "always", "theta_0 = arg(<exp 2 i theta>) / 2, radians (NaN for disks)"),
    "max_force": ("f8", "always", "largest generalized force max(|F_i|, |tau_i| / l_i) after relaxation, eps / b"),
    "converged": ("?", "always", "the relaxation met its rule (a start balanced already: True)"),
    "jammed": ("?", "always", "contact network after rattler removal and pressure > p_min"),
    "evaluations": ("i8", "always", "energy + gradient evaluations of the relaxation (start: 0 if it was "
                                    "already balanced to ftol)"),
    "wall_time": ("f8", "always", "seconds for the step (affine move, relaxation, measurements)"),
    "stop": ("U", "always", "the rule that ended the relaxation (MinimizeResult.stop; '' if none ran)"),
    "message": ("U", "always", "the minimizer's message ('' if no relaxation ran)"),
}

_TYPES = {"f8": float, "i8": int, "?": bool, "U": str}


def fields_for(shape, love) -> list:
    """The names of :data:`FIELDS` measured for ``shape`` (with the Love stress if ``love``), in order."""
    return [name for name, (_, when, _) in FIELDS.items()
            if when == "always" or (when == "love" and love) or (when == "dimer" and shape == "dimer")]


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@register_record_type                  # load_gsd rebuilds the records of a GSD trajectory
@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class ShearRecord:
    """One relaxed state along a quasistatic shear run (the fields of :data:`FIELDS`).

    Attributes
    ----------
    gamma : float
        Accumulated strain since the start state (unwrapped).
    sigma_xy : float
        Shear stress Sigma_xy, virial over particle centres (Eq. 20), eps / b^2; positive
        resists positive strain.
    sigma_xy_love : float or None
        The Love form (Eq. 21); None unless the run asked for it (``love=True``).
    sigma_xy_monomer : float or None
        Dimers: the virial summed over monomer pairs (:func:`pyjam.measure.monomer_virial_stress`,
        not the stress of the packing); None for ellipses and disks.
    pressure : float
        ``-trace(Sigma) / 2`` of the virial tensor, eps / b^2.
    energy, energy_per_particle : float
        Total potential energy V (eps) and V / N.
    z : float
        Contact number ``2 N_c / (N - N_r)`` after recursive rattler removal.
    n_contacts, n_rattlers : int
        N_c (dimers: monomer pairs) and N_r.
    f_r, f_r_monomer : float
        Fraction of the contacts at gamma that were not contacts at gamma = 0, counted by
        particle pair and by monomer pair (ellipses, disks: the same); NaN when there is no
        contact (:func:`pyjam.measure.contact_changes`).
    nematic, director : float
        S and theta_0 (:func:`pyjam.measure.packing_nematic_order`); NaN for disks.
    max_force : float
        Largest generalized force after the relaxation, eps / b.
    converged : bool
        The relaxation met its stopping rule (True for a start that needed none).
    jammed : bool
        A contact network survives rattler removal and ``pressure > p_min``.
    evaluations : int
        Energy + gradient evaluations of the relaxation.
    wall_time : float
        Seconds for the step (NaN if not timed); not compared by ``==``.
    stop, message : str
        The rule that ended the relaxation and the minimizer's message
        (:class:`pyjam.MinimizeResult`); ``""`` when no relaxation ran.

    Two records are equal when every field but ``wall_time`` is, NaN matching NaN. Made with
    keywords only (``ShearRecord(gamma=..., ...)``; :meth:`from_dict`).
    """
    gamma: float
    sigma_xy: float
    sigma_xy_love: float | None = None
    sigma_xy_monomer: float | None = None
    pressure: float
    energy: float
    energy_per_particle: float
    z: float
    n_contacts: int
    n_rattlers: int
    f_r: float
    f_r_monomer: float
    nematic: float
    director: float
    max_force: float
    converged: bool
    jammed: bool
    evaluations: int
    wall_time: float
    stop: str
    message: str

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, k), getattr(other, k)) for k in FIELDS if k != "wall_time")

    __hash__ = None  # type: ignore[assignment]   # a value compared by its fields: unhashable

    def to_dict(self) -> dict:
        """``{field: value}`` (Python scalars; None for a stress not measured)."""
        return {k: getattr(self, k) for k in FIELDS}

    @classmethod
    def from_dict(cls, values) -> ShearRecord:
        """Inverse of :meth:`to_dict`; a field measured only sometimes may be missing (None).

        Values are converted to the field's type (NumPy scalars, the uint8 of a stored bool).
        ValueError names a missing field.
        """
        kw: dict[str, Any] = {}
        for name, (dtype, when, _) in FIELDS.items():
            v = values.get(name)
            if v is None:
                if when == "always":
                    raise ValueError(f"a ShearRecord needs the field {name!r}")
                kw[name] = None
                continue
            if isinstance(v, np.ndarray):
                v = v.reshape(-1)[0] if v.size == 1 else v
            if isinstance(v, bytes):
                v = v.decode("utf-8")
            kw[name] = _TYPES[dtype](v)
        return cls(**kw)


def reference_contacts(packing):
    """The contact sets at gamma = 0 that f_r compares with (:func:`pyjam.measure.contact_reference`)."""
    return contact_reference(packing.contacts(), packing.n)


def measure_state(packing, reference, options, *, gamma, rot_len, relaxation=None, started=None) -> ShearRecord:
    """Every measurement of one relaxed state: the :class:`ShearRecord` of ``packing``.

    Parameters
    ----------
    packing : Packing
        The relaxed state.
    reference : tuple
        :func:`reference_contacts` of the state at gamma = 0 (for f_r).
    options : ShearOptions
        Resolved (:meth:`ShearOptions.resolved`): ``love``, ``rattler_threshold``, ``p_min``.
    gamma : float
        Strain since the start state.
    rot_len : ndarray (N,)
        Rotation lengths l_i of the generalized force (:func:`pyjam.minimize.rotation_lengths`).
    relaxation : MinimizeResult, optional
        The relaxation that made the state (None: none ran; converged, 0 evaluations, no stop).
    started : float, optional
        ``time.perf_counter()`` at the start of the step: ``wall_time`` is the time since (NaN if None).
    """
    p = packing
    c = p.contacts(points=options.love)
    e, grad = p.model().energy_gradient(p.coordinates(), np.ones(p.n))
    scaled = grad if grad.shape[1] == 2 else np.column_stack([grad[:, :2], grad[:, 2] / rot_len])
    sv = virial_stress(c.force, c.rij, p.box)
    net = contact_network(p.n, c, p.shape, options.rattler_threshold)
    pres = pressure(sv)
    f_r, f_r_monomer = contact_changes(reference, c, p.n)
    s, director = packing_nematic_order(p)
    love = float(love_stress(c.force, c.p_i, c.p_j, p.box)[0, 1]) if options.love else None
    mono = float(monomer_virial_stress(p, c)[0, 1]) if p.shape == "dimer" else None
    if relaxation is None:
        converged, evaluations, stop, message = True, 0, "", ""
    else:
        converged, evaluations = bool(relaxation.converged), int(relaxation.evaluations)
        stop, message = str(relaxation.stop), str(relaxation.message)
    energy = float(e)
    return ShearRecord(
        gamma=float(gamma), sigma_xy=float(sv[0, 1]), sigma_xy_love=love, sigma_xy_monomer=mono, pressure=pres,
        energy=energy, energy_per_particle=energy / p.n, z=float(net["z"]), n_contacts=int(net["n_contacts"]),
        n_rattlers=int(net["n_rattlers"]), f_r=f_r, f_r_monomer=f_r_monomer, nematic=s, director=director,
        max_force=float(generalized_force(scaled)[2]), converged=converged,
        jammed=is_jammed(net["n_contacts"], pres, options.p_min), evaluations=evaluations,
        wall_time=float("nan") if started is None else time.perf_counter() - started, stop=stop, message=message)
