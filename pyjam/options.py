"""Options of the jamming protocol, as one frozen, validated value.

:class:`JamOptions` holds every knob of :func:`pyjam.jam` (the paper's
Appendix C plus pyjam's safeguards) with its default. It is frozen, so a
default cannot be edited by accident; make a variant with
:meth:`JamOptions.replace` (or :func:`dataclasses.replace`). Every field is
validated on construction and a bad value raises ``ValueError`` naming it.
``to_dict`` / ``from_dict`` round-trip through JSON-able values (files).
"""
from __future__ import annotations

import dataclasses
import math
import types
from collections.abc import Mapping
from typing import Any

from ._validate import check_bool, check_int, check_positive_scalar, check_shape
from .errors import check_on_failure
from .minimize import METHODS, check_minimize_options

__all__ = ["JamOptions", "INITIAL_STATES", "MAX_VTOL", "FTOL_FLOOR"]

#: Accepted values of ``JamOptions.initial`` (None: by shape).
INITIAL_STATES = ("uniform", "rsa")
#: Largest accepted ``vtol``: the band marks the onset of jamming only for small overlaps.
MAX_VTOL = 1e-3
#: Floor of every force threshold: the double-precision floor of per-particle force sums (eps / b).
FTOL_FLOOR = 1e-14
# arguments of pyjam.minimize that jam sets itself
_MINIMIZE_OWN = ("method", "ftol", "etol", "copy")


@dataclasses.dataclass(frozen=True)
class JamOptions:
    """Every option of the compress/decompress jamming protocol (:func:`pyjam.jam`).

    Attributes
    ----------
    vtol : float
        Target band ``vtol <= V/N <= 2 vtol`` of the relaxed energy per
        particle (units eps), in (0, 1e-3]. The paper uses 1e-12.
    phi0 : float
        Packing fraction of the random initial state, in (0, 1) (0.20).
    dphi : float
        First packing-fraction increment, in (0, 1) (1e-3); halved at every
        change between compression and decompression.
    method : {"fire", "cg", "lbfgs", "newton"}
        Minimizer used after every step (:func:`pyjam.minimize`). "newton"
        relaxes by FIRE until the onset is near, then by Newton: measured 7.8x
        faster for ellipses (N = 480, vtol 1e-12, one seed) but 2-15x slower
        for disks (docs/newton.md), so FIRE is the default.
    ftol : float or None
        Force-rule threshold of each minimization (largest generalized force,
        eps / b). None: ``max(ftol_factor * sqrt(vtol), 1e-14)``
        (:meth:`resolved_ftol`).
    ftol_factor : float
        Contact forces at V/N ~ vtol are of order sqrt(vtol); the default force
        rule resolves them to this fraction (1e-4). Positive.
    early_exit : bool
        Stop a minimization as soon as V/N < vtol: its minimum lies below
        too, so the step is "unjammed" either way (saves most of the time
        spent on unjammed steps).
    accelerate : bool
        Once two jammed states are known, aim each step at the band with the
        harmonic scaling sqrt(V) ~ (phi - phi_J) (a secant step clamped inside
        the bracket) instead of the fixed increment.
    max_protocol_steps : int
        Cap on compress/decompress steps (>= 1).
    min_dphi : float
        Give up (not converged) once the increment falls below this; positive
        and below ``dphi``.
    verify : bool
        When a step lands in the band, minimize once more with the tighter
        force rule ``verify_factor * ftol`` and early exit below vtol: a state
        on a slow floppy descent then drops out of the band instead of being
        reported as jammed.
    verify_factor : float
        In (0, 1] (1e-2); the verification threshold is floored at 1e-14.
    initial : {"uniform", "rsa"} or None
        Initial state at phi0: independent uniform positions and orientations
        (the paper's choice) or random sequential addition without overlaps.
        None: "rsa" for dimers (uniform placement can cross two dimers in an
        interpenetrating minimum that no decompression removes), "uniform"
        otherwise (:meth:`initial_for`).
    minimize_options : mapping
        Extra keyword arguments of :func:`pyjam.minimize` (``max_steps``,
        ``rot_len``, FIRE parameters, ...); JSON-able values. Read-only.
    on_failure : {"warn", "raise"}
        A run that ends without reaching the band: :class:`pyjam.ConvergenceWarning`
        (and ``jam_result.converged = False``) or :class:`pyjam.ConvergenceError`.
    """
    vtol: float = 1e-12
    phi0: float = 0.20
    dphi: float = 1e-3
    method: str = "fire"
    ftol: float | None = None
    ftol_factor: float = 1e-4
    early_exit: bool = True
    accelerate: bool = False
    max_protocol_steps: int = 20000
    min_dphi: float = 1e-14
    verify: bool = True
    verify_factor: float = 1e-2
    initial: str | None = None
    minimize_options: Mapping = dataclasses.field(default_factory=dict, hash=False)
    on_failure: str = "warn"

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        vtol = check_positive_scalar("vtol", self.vtol)
        if vtol > MAX_VTOL:
            raise ValueError(f"vtol must be in (0, {MAX_VTOL:g}], got {vtol:g}: the band [vtol, 2 vtol] marks the "
                             "onset of jamming only while overlaps are small (the paper uses 1e-12)")
        put("vtol", vtol)
        for name in ("phi0", "dphi"):
            v = check_positive_scalar(name, getattr(self, name))
            if not v < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {v}")
            put(name, v)
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.ftol is not None:
            put("ftol", check_positive_scalar("ftol", self.ftol))
        put("ftol_factor", check_positive_scalar("ftol_factor", self.ftol_factor))
        for name in ("early_exit", "accelerate", "verify"):
            put(name, check_bool(name, getattr(self, name)))
        put("max_protocol_steps", check_int("max_protocol_steps", self.max_protocol_steps, minimum=1))
        min_dphi = check_positive_scalar("min_dphi", self.min_dphi)
        if not min_dphi < self.dphi:
            raise ValueError(f"min_dphi must be below dphi = {self.dphi:g}, got {min_dphi:g}")
        put("min_dphi", min_dphi)
        vf = check_positive_scalar("verify_factor", self.verify_factor)
        if vf > 1.0:
            raise ValueError(f"verify_factor must be in (0, 1] (the verification tightens the force rule), "
                             f"got {vf:g}")
        put("verify_factor", vf)
        if self.initial is not None and (not isinstance(self.initial, str) or self.initial not in INITIAL_STATES):
            raise ValueError(f"initial must be one of {INITIAL_STATES} or None, got {self.initial!r}")
        put("minimize_options", types.MappingProxyType(
            check_minimize_options(self.minimize_options, reserved=_MINIMIZE_OWN, owner="jam")))
        put("on_failure", check_on_failure(self.on_failure))

    # -- derived values ---------------------------------------------------------
    def resolved_ftol(self) -> float:
        """The force threshold each minimization uses (eps / b): ``ftol`` or the band-scaled default."""
        if self.ftol is not None:
            return self.ftol
        return max(self.ftol_factor * math.sqrt(self.vtol), FTOL_FLOOR)

    def verify_ftol(self) -> float:
        """The tighter threshold of the verification minimization: ``max(verify_factor * ftol, 1e-14)``."""
        return max(self.verify_factor * self.resolved_ftol(), FTOL_FLOOR)

    def initial_for(self, shape: str) -> str:
        """The initial state used for ``shape``: ``initial``, or "rsa" for dimers and "uniform" otherwise."""
        if self.initial is not None:
            return self.initial
        return "rsa" if check_shape(shape) == "dimer" else "uniform"

    def replace(self, **changes: Any) -> JamOptions:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- serialisation ------------------------------------------------------------
    def __reduce__(self) -> tuple[Any, tuple[dict]]:
        # the read-only mapping cannot be pickled itself; rebuild from the plain values
        return (JamOptions.from_dict, (self.to_dict(),))

    def to_dict(self) -> dict:
        """Every field as a JSON-able value (``minimize_options`` as a plain dict)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["minimize_options"] = dict(self.minimize_options)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> JamOptions:
        """Inverse of :meth:`to_dict`; missing fields take their defaults, unknown ones are refused."""
        if not isinstance(d, Mapping):
            raise ValueError(f"JamOptions.from_dict needs a mapping, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"unknown JamOptions field(s): {', '.join(unknown)}")
        return cls(**dict(d))
