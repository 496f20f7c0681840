"""FIRE's parameters, state and outcome (the loop itself runs in Fortran).

FIRE (Bitzek, Koskinen, Gahler, Moseler, Gumbsch, PRL 97, 170201 (2006)),
with the FIRE 2.0 half step back on an uphill step (Guenole et al.,
Comput. Mater. Sci. 175, 109584 (2020)), in the generalized coordinates of
:mod:`pyjam.minimize` with unit masses. One step, with F = -dV/dq and
P = F . v:

* P > 0: ``n_pos += 1``; once ``n_pos > n_min``: ``dt = min(f_inc dt, dt_max)``,
  ``alpha *= f_alpha``;
* P <= 0: ``n_pos = 0``, ``dt *= f_dec``, ``alpha = alpha_start``,
  ``q -= dt v / 2``, ``v = 0``;
* then ``v += dt F``, ``v = (1 - alpha) v + alpha |v| F / |F|``, ``q += dt v``.

Parameter names follow jax-md's ``minimize.fire_descent``; the defaults are
Bitzek et al.'s (n_min = 5, f_inc = 1.1, f_dec = 0.5, alpha_start = 0.1,
f_alpha = 0.99) with the time steps this code has always used.
:class:`FireState` holds everything that evolves, so a minimization that is
interrupted (the Fortran loop returns to enlarge the pair list) continues
exactly where it stopped.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["FireParams", "FireState", "FireResult", "FIRE_REASONS"]

#: Stopping reasons of the Fortran loop, by its ``reason`` code.
FIRE_REASONS = ("force", "energy_below", "max_steps", "diverged")


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


@dataclasses.dataclass(frozen=True)
class FireParams:
    """FIRE parameters (time in the units of the scaled coordinates, unit masses).

    Attributes
    ----------
    dt_start : float
        Initial time step (> 0).
    dt_max : float
        Largest time step (>= dt_start).
    n_min : int
        Downhill steps before dt may grow (>= 0).
    f_inc : float
        Growth factor of dt (>= 1).
    f_dec : float
        Shrink factor of dt on an uphill step, in (0, 1).
    alpha_start : float
        Mixing parameter after an uphill step, in [0, 1].
    f_alpha : float
        Decay factor of the mixing while downhill, in (0, 1].
    """
    dt_start: float = 0.05
    dt_max: float = 0.5
    n_min: int = 5
    f_inc: float = 1.1
    f_dec: float = 0.5
    alpha_start: float = 0.1
    f_alpha: float = 0.99

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        for name in ("dt_start", "dt_max", "f_inc", "f_dec", "alpha_start", "f_alpha"):
            set_(name, _real(name, getattr(self, name)))
        if isinstance(self.n_min, bool) or not isinstance(self.n_min, (int, np.integer)):
            raise ValueError(f"n_min must be an integer, got {self.n_min!r}")
        set_("n_min", int(self.n_min))
        if not self.dt_start > 0:
            raise ValueError(f"dt_start must be positive, got {self.dt_start!r}")
        if not self.dt_max >= self.dt_start:
            raise ValueError(f"dt_max must be >= dt_start = {self.dt_start!r}, got {self.dt_max!r}")
        if not 0 <= self.n_min < 2**63:
            raise ValueError(f"n_min must be >= 0, got {self.n_min!r}")
        if not self.f_inc >= 1:
            raise ValueError(f"f_inc must be >= 1, got {self.f_inc!r}")
        if not 0 < self.f_dec < 1:
            raise ValueError(f"f_dec must lie in (0, 1), got {self.f_dec!r}")
        if not 0 <= self.alpha_start <= 1:
            raise ValueError(f"alpha_start must lie in [0, 1], got {self.alpha_start!r}")
        if not 0 < self.f_alpha <= 1:
            raise ValueError(f"f_alpha must lie in (0, 1], got {self.f_alpha!r}")

    @classmethod
    def coerce(cls, value: FireParams | Mapping[str, Any] | None) -> FireParams:
        """``None`` (defaults), a FireParams, or a mapping of its fields (JSON-able option dicts)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            names = {f.name for f in dataclasses.fields(cls)}
            unknown = sorted(map(str, set(value) - names))
            if unknown:
                raise ValueError(f"fire_params: unknown field(s) {', '.join(unknown)} "
                                 f"(fields: {', '.join(sorted(names))})")
            return cls(**dict(value))
        raise ValueError(f"fire_params must be a pyjam.FireParams, a mapping of its fields or None, "
                         f"got {type(value).__name__}")


@dataclasses.dataclass
class FireState:
    """What FIRE carries from step to step; updated in place by the loop.

    Attributes
    ----------
    velocities : ndarray, shape (N, d_f)
        Velocities of the generalized coordinates (C-contiguous float64).
    dt : float
        Current time step.
    alpha : float
        Current mixing parameter.
    n_pos : int
        Consecutive downhill steps so far.
    """
    velocities: np.ndarray
    dt: float
    alpha: float
    n_pos: int = 0

    @classmethod
    def start(cls, params: FireParams, shape: tuple[int, ...]) -> FireState:
        """The state at rest: zero velocities, dt_start, alpha_start."""
        return cls(np.zeros(shape), params.dt_start, params.alpha_start, 0)


@dataclasses.dataclass(frozen=True)
class FireResult:
    """Outcome of one :meth:`pyjam.energy.EnergyModel.fire` call.

    Attributes
    ----------
    reason : str
        One of :data:`FIRE_REASONS`: "force" (max generalized force < ftol),
        "energy_below" (V/N < etol), "max_steps", "diverged" (coordinates
        became NaN or infinite).
    steps, evaluations : int
        FIRE steps and energy evaluations.
    energy : float
        V at the last evaluation (eps).
    max_generalized_force : float
        At the last evaluation, as computed in the loop (eps / b).
    """
    reason: str
    steps: int
    evaluations: int
    energy: float
    max_generalized_force: float
