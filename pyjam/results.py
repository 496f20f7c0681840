"""Typed results: the contact network of a packing, a jamming run, a compression rung.

* :class:`ContactStatistics` — what :meth:`pyjam.Packing.contact_statistics`
  returns (rattlers removed recursively, z, the isostatic count).
* :class:`JamResult` — the record of one :func:`pyjam.jam` run, attached to
  the returned packing as ``packing.jam_result``.
* :class:`CompressionResult` — the record of one rung of
  :func:`pyjam.compression_ladder`, attached as ``packing.compression_result``.

All are frozen dataclasses. ``JamResult`` and ``CompressionResult`` convert to
and from JSON-able dicts (``to_dict`` / ``from_dict``), which is how files
store them. ``packing.info`` stays a plain dict for the user's own metadata.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from .options import JamOptions

__all__ = ["jamming_onset", "ContactStatistics", "JamResult", "CompressionResult"]


def _strict_from_dict(cls: type, d: Mapping[str, Any], *, optional: tuple[str, ...] = ()) -> dict[str, Any]:
    """Build ``cls`` from a mapping with exactly its fields (those in ``optional`` may be missing)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{cls.__name__}.from_dict needs a mapping, got {type(d).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(d) - set(names))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s): {', '.join(unknown)}")
    missing = [k for k in names if k not in d and k not in optional]
    if missing:
        raise ValueError(f"{cls.__name__}.from_dict: missing field(s) {', '.join(missing)}")
    return {k: d[k] for k in names if k in d}


@dataclasses.dataclass(frozen=True, eq=False)
class ContactStatistics(Mapping):
    """The contact network of a packing after recursive rattler removal.

    Rattlers are particles with fewer than ``rattler_threshold`` contacts (for
    dimers each overlapping monomer pair counts), removed recursively together
    with their contacts. Item access (``stats["z"]``) works as for a dict.

    Attributes
    ----------
    n : int
        Particles N.
    rattler_threshold : int
    n_contacts : int
        N_c, contacts left after rattler removal.
    n_rattlers : int
        N_r.
    rattlers : ndarray of bool, shape [N]
        Rattler mask.
    z : float
        ``2 N_c / (N - N_r)`` (0 if every particle is a rattler).
    dof : int
        d_f: 2 for disks, 3 for ellipses and dimers.
    z_iso : float
        ``2 d_f``.
    n_contacts_iso : int
        ``d_f N' - 1 - N_u``, N' = N - N_r: the minimal count of a jammed
        packing at positive pressure in a periodic box.
    n_rotational_rattlers : int
        N_u: dimers whose surviving contacts all sit on one monomer (0 for other shapes).
    rotational_rattlers : ndarray of bool, shape [N]
    """
    n: int
    rattler_threshold: int
    n_contacts: int
    n_rattlers: int
    rattlers: np.ndarray
    z: float
    dof: int
    z_iso: float
    n_contacts_iso: int
    n_rotational_rattlers: int
    rotational_rattlers: np.ndarray

    # Mapping interface (transitional: old callers index the former dict)
    def __getitem__(self, key: str) -> Any:
        if not isinstance(key, str) or key not in self._names():
            raise KeyError(key)
        return getattr(self, key)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())

    @classmethod
    def _names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @property
    def n_prime(self) -> int:
        """N' = N - N_r, the non-rattlers."""
        return self.n - self.n_rattlers

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ContactStatistics):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # equal by value, mutable masks: unhashable

    def to_dict(self) -> dict:
        """JSON-able dict; the masks become sorted lists of particle indices."""
        d = {k: getattr(self, k) for k in self._names()}
        d["rattlers"] = np.flatnonzero(self.rattlers).tolist()
        d["rotational_rattlers"] = np.flatnonzero(self.rotational_rattlers).tolist()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ContactStatistics:
        """Inverse of :meth:`to_dict` (the index lists become masks again)."""
        kw = _strict_from_dict(cls, d)
        for k in ("rattlers", "rotational_rattlers"):
            mask = np.zeros(int(kw["n"]), dtype=bool)
            mask[np.asarray(kw[k], dtype=int)] = True
            kw[k] = mask
        return cls(**kw)


def _float_or_none(x: float | None) -> float | None:
    return None if x is None else float(x)


@dataclasses.dataclass(frozen=True)
class JamResult:
    """The record of one jamming run (:func:`pyjam.jam`), kept as ``packing.jam_result``.

    Attributes
    ----------
    shape : str
    alpha : float
    n : int
    seed : int or None
        Seed of the random initial state (None if the run started from a given packing without one).
    phi_J : float
        Packing fraction of the returned state, the one in the band (the paper's definition).
    phi_J_extrapolated : float or None
        Zero-energy onset of the same basin from sqrt(V) ~ (phi - phi_J), one
        probe compression of 1e-6 (about 1.5 sqrt(vtol) below ``phi_J``); None
        if the run did not converge or the probe misbehaved.
    z_J : float
        Contact number ``2 N_c / (N - N_r)`` of the returned state.
    n_contacts, n_contacts_iso, n_rattlers, n_rotational_rattlers : int
        N_c, the isostatic count ``d_f N' - 1 - N_u``, N_r and N_u (see :class:`ContactStatistics`).
    rattlers : tuple of int
        Indices of the rattlers.
    v_per_n : float
        Relaxed V/N of the returned state (eps).
    converged : bool
        The band was reached with every minimization converged.
    message : str
        Why the run stopped.
    bracket : (float or None, float or None)
        Last unjammed and last jammed packing fractions of the search.
    steps : int
        Compress/decompress steps (one minimization each, plus verifications).
    evaluations : int
        Energy + gradient evaluations of all minimizations (the probe excluded).
    wall_time : float
        Seconds.
    ftol : float
        Force threshold every minimization used (eps / b).
    initial : {"uniform", "rsa", "given"}
        How the initial state was made ("given": ``jam(packing=...)``).
    options : JamOptions
    onset_probe : dict or None
        The probe behind ``phi_J_extrapolated``: ``probe_dphi``, ``probe_v_per_n``, ``probe_evaluations``.
    history : tuple of dict or None
        One record per step: ``step``, ``phi``, ``v_per_n``, ``dphi`` (the current
        increment), ``iterations``, ``evaluations``, ``max_force`` (largest
        generalized force), ``stop``, ``converged``, ``wall_time``, and
        ``verify`` (a dict) for steps that were verified. None if not kept.
    """
    shape: str
    alpha: float
    n: int
    seed: int | None
    phi_J: float
    phi_J_extrapolated: float | None
    z_J: float
    n_contacts: int
    n_contacts_iso: int
    n_rattlers: int
    n_rotational_rattlers: int
    rattlers: tuple
    v_per_n: float
    converged: bool
    message: str
    bracket: tuple
    steps: int
    evaluations: int
    wall_time: float
    ftol: float
    initial: str
    options: JamOptions
    onset_probe: dict | None = None
    history: tuple | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "rattlers", tuple(int(i) for i in self.rattlers))
        object.__setattr__(self, "bracket", tuple(_float_or_none(x) for x in self.bracket))
        if len(self.bracket) != 2:
            raise ValueError(f"bracket must hold two values, got {self.bracket!r}")
        if self.history is not None:
            object.__setattr__(self, "history", tuple(dict(r) for r in self.history))
        if not isinstance(self.options, JamOptions):
            raise ValueError(f"options must be a JamOptions, got {type(self.options).__name__}")

    @property
    def n_prime(self) -> int:
        """N' = N - N_r."""
        return self.n - self.n_rattlers

    @property
    def vtol(self) -> float:
        """The band's lower edge (``options.vtol``)."""
        return self.options.vtol

    def without_history(self) -> JamResult:
        """The same record with ``history = None`` (for compact files)."""
        return dataclasses.replace(self, history=None)

    def to_dict(self) -> dict:
        """Every field as JSON-able values (``options`` via :meth:`JamOptions.to_dict`)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["options"] = self.options.to_dict()
        d["rattlers"] = list(self.rattlers)
        d["bracket"] = list(self.bracket)
        d["history"] = None if self.history is None else [dict(r) for r in self.history]
        d["onset_probe"] = None if self.onset_probe is None else dict(self.onset_probe)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> JamResult:
        """Inverse of :meth:`to_dict` (``history`` and ``onset_probe`` may be missing)."""
        kw = _strict_from_dict(cls, d, optional=("history", "onset_probe"))
        opts = kw["options"]
        kw["options"] = opts if isinstance(opts, JamOptions) else JamOptions.from_dict(opts)
        for k in ("n", "n_contacts", "n_contacts_iso", "n_rattlers", "n_rotational_rattlers", "steps",
                  "evaluations"):
            kw[k] = int(kw[k])
        for k in ("alpha", "phi_J", "z_J", "v_per_n", "wall_time", "ftol"):
            kw[k] = float(kw[k])
        kw["phi_J_extrapolated"] = _float_or_none(kw["phi_J_extrapolated"])
        kw["converged"] = bool(kw["converged"])
        kw["seed"] = None if kw["seed"] is None else int(kw["seed"])
        return cls(**kw)


@dataclasses.dataclass(frozen=True)
class CompressionResult:
    """One rung of :func:`pyjam.compression_ladder`, kept as ``packing.compression_result``.

    Attributes
    ----------
    dphi : float
        Target excess ``phi - phi_J_reference``.
    phi_J_reference : float
        The onset the ladder started from.
    jammed : bool
        The relaxed rung has a contact network at positive pressure.
    converged : bool
        Every minimization on the way to this rung met its force rule.
    message : str
        Empty, or what went wrong.
    evaluations : int
        Energy + gradient evaluations since the previous rung.
    quasistatic : bool or None
        ``method="newton"`` (predictor-corrector): True if every step from the start of the
        ladder to this rung followed one continuous branch (no instability, no unjamming);
        None for the other methods (not tracked).
    contact_events : tuple of dict
        Contacts that opened or closed on the way from the previous rung, each
        ``{"dphi_lo", "dphi_hi", "kind" ("opened" | "closed"), "i", "j", "k_i", "k_j"}``:
        the change happened for an excess in ``(dphi_lo, dphi_hi]``.
    branch_end : dict or None
        Where the quasistatic branch ended, if it did before this rung (and after the
        previous one): ``{"dphi_lo", "dphi_hi", "reason", "detail"}`` with reason
        "unstable" (an eigenvalue of the Hessian crossed zero: the relaxation left a
        saddle along a negative-curvature direction), "jump" (the relaxed state moved
        far from the branch's prediction: a rearrangement), or "unjammed" (no contact
        network at positive pressure).
    substeps : int
        Predictor-corrector steps since the previous rung.
    """
    dphi: float
    phi_J_reference: float
    jammed: bool
    converged: bool
    message: str = ""
    evaluations: int = 0
    quasistatic: bool | None = None
    contact_events: tuple = ()
    branch_end: dict | None = None
    substeps: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "contact_events", tuple(dict(e) for e in self.contact_events))
        if self.branch_end is not None:
            object.__setattr__(self, "branch_end", dict(self.branch_end))

    def to_dict(self) -> dict:
        """Every field as JSON-able values."""
        d = dataclasses.asdict(self)
        d["contact_events"] = [dict(e) for e in self.contact_events]
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CompressionResult:
        """Inverse of :meth:`to_dict` (the fields added later may be missing)."""
        return cls(**_strict_from_dict(cls, d, optional=("message", "evaluations", "quasistatic", "contact_events",
                                                         "branch_end", "substeps")))


def jamming_onset(packing: Any, phi_j: float | None = None) -> float | None:
    """The jamming onset phi_J that a packing descends from, by the one rule every caller uses.

    In order: ``phi_j`` if given (positive and finite); the reference of the
    compression rung that made the packing (``compression_result.phi_J_reference``);
    the phi_J of its jamming run (``jam_result.phi_J``); the ``"phi_J_reference"`` or
    ``"phi_J"`` entry of its ``info`` (files written before the typed records);
    else None (unknown). :func:`pyjam.compress` then takes the packing as its own
    onset; a shear run records NaN.
    """
    if phi_j is not None:
        v = float(phi_j) if not isinstance(phi_j, bool) else float("nan")
        if not (v > 0 and v < float("inf")):
            raise ValueError(f"phi_j must be positive and finite, got {phi_j!r}")
        return v
    cr = getattr(packing, "compression_result", None)
    if cr is not None:
        return float(cr.phi_J_reference)
    jr = getattr(packing, "jam_result", None)
    if jr is not None:
        return float(jr.phi_J)
    info = getattr(packing, "info", None) or {}
    for key in ("phi_J_reference", "phi_J"):
        x = info.get(key)
        if x is not None:
            return float(x)
    return None
