r"""The periodic box: Lees-Edwards minimum image, wrapping, affine shear and rescaling.

Array-level functions in the spirit of jax-md's ``space`` and freud's ``Box``:
they take and return NumPy arrays and know nothing of packings, energies or
protocols, so every other module can use them without import cycles.

Conventions (``docs/conventions.md``)
-------------------------------------
* A square box of side ``L`` with its origin at the lower-left corner; the
  primary cell is ``[0, L)^2``.
* Lees-Edwards boundaries at accumulated strain :math:`\gamma`: the image of a
  particle across the top boundary (``y + L``) is shifted by :math:`+\gamma L`
  in x. Only :math:`\gamma` modulo 1 enters the geometry (:func:`wrap_strain`);
  callers keep :math:`\gamma` unwrapped.
* Separations are ``d = r_i - r_j``.
* A simple-shear step :math:`\delta\gamma` maps centres as
  :math:`x \to x + \delta\gamma\, y` and every axis as the affine map of the
  paper's Eqs. 2-3, :math:`\cot\theta' = \cot\theta + \delta\gamma` (on the
  branch continuous with :math:`\theta`).
* Growing every particle at fixed aspect ratio is the same as shrinking the
  box and the centres by one factor (:func:`rescale_factor`).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validate import check_finite_scalar, check_phi, check_positive_scalar

__all__ = ["Box", "wrap_strain", "minimum_image", "wrap_positions", "wrap_far_positions", "shear_positions",
           "shear_angles", "rescale_factor", "NEAR_CELLS"]

#: Centres within this many box lengths of the primary cell reach the core as they are
#: (see :func:`wrap_far_positions`).
NEAR_CELLS = 1.0


def wrap_strain(gamma: float) -> float:
    r"""Strain modulo 1 in ``[-1/2, 1/2)``: the Lees-Edwards geometry has period 1 in :math:`\gamma`."""
    gamma = float(gamma)
    return float(gamma - math.floor(gamma + 0.5))


def minimum_image(d: ArrayLike, box: float, strain: float = 0.0) -> np.ndarray:
    """Lees-Edwards minimum image of separations ``d``, shape [..., 2] (a new array).

    The same rule as the Fortran core: first the nearest image in y, whose
    crossings of the top boundary shift x by ``strain * box`` each, then the
    nearest image in x.

    Parameters
    ----------
    d : array_like, shape [..., 2]
        Separations ``r_i - r_j`` in units of length.
    box : float
        Box side L.
    strain : float
        Accumulated Lees-Edwards strain (unwrapped; only its value modulo 1 matters).
    """
    d = np.array(d, dtype=float)
    g = wrap_strain(strain)
    ny = np.round(d[..., 1] / box)
    d[..., 1] -= ny * box
    d[..., 0] -= ny * g * box
    d[..., 0] -= np.round(d[..., 0] / box) * box
    return d


def _remainder(x: np.ndarray, box: float) -> np.ndarray:
    """``x`` modulo ``box`` in ``[0, box)``: exact (``fmod``) and the identity inside the cell."""
    m = np.fmod(x, box)
    m = np.where(m < 0.0, m + box, m)
    return np.where(m >= box, m - box, m)     # m + box may round up to box


def wrap_positions(positions: ArrayLike, box: float, strain: float = 0.0) -> np.ndarray:
    """Positions mapped into the primary cell ``[0, L)^2``, Lees-Edwards aware (a new array).

    A particle at ``(x, y)`` with ``y`` in the k-th cell above the primary one
    is the image of ``(x - k * strain * L, y - k L)``; x is then taken modulo L.
    Positions already inside the cell are returned bit for bit, and positions
    any distance outside (``1e10 L`` and beyond) are wrapped without overflow
    (to the precision their magnitude leaves them).

    Parameters
    ----------
    positions : array_like, shape [N, 2]
    box : float
        Box side L.
    strain : float
        Accumulated Lees-Edwards strain (unwrapped).
    """
    pos = np.array(positions, dtype=float)
    x, y = pos[..., 0], pos[..., 1]
    y_in = _remainder(y, box)
    cells = np.round((y - y_in) / box)          # images crossed in y (exact integers)
    g = wrap_strain(strain)
    # the x shift modulo L, so that it stays small however many cells were crossed
    shift = np.fmod(cells * g, 1.0) * box
    x_in = _remainder(np.where(cells != 0.0, x - shift, x), box)
    pos[..., 0] = x_in
    pos[..., 1] = y_in
    return pos


def wrap_far_positions(positions: ArrayLike, box: float, strain: float = 0.0,
                       near: float = NEAR_CELLS) -> np.ndarray:
    """Positions with every particle farther than ``near`` box lengths from the primary cell wrapped into it.

    A particle whose x or y lies outside ``[-near L, (1 + near) L)`` is
    replaced by its image in ``[0, L)^2`` (:func:`wrap_positions`); the others
    are returned bit for bit. This is what the Fortran core receives: nearby
    centres (a minimizer's drift across the boundary) are treated exactly by its
    minimum image, so ordinary runs do not change by a bit, while coordinates
    any distance away (1e10 L) can never overflow its cell indices. Returns a
    new array, shape [N, 2].
    """
    pos = np.array(positions, dtype=float)
    lo, hi = -near * box, (1.0 + near) * box
    if pos.size and (pos.min() < lo or not pos.max() < hi):     # fast path: two reductions
        far = ~np.all((pos >= lo) & (pos < hi), axis=-1)
        pos[far] = wrap_positions(pos[far], box, strain)
    return pos


def shear_positions(positions: ArrayLike, dgamma: float) -> np.ndarray:
    r"""Affine simple shear of centres, :math:`x \to x + \delta\gamma\, y` (a new array, shape [N, 2])."""
    pos = np.array(positions, dtype=float)
    pos[..., 0] += dgamma * pos[..., 1]
    return pos


def shear_angles(angles: ArrayLike, dgamma: float) -> np.ndarray:
    r"""Orientations after an affine simple-shear step (the paper's Eq. 3; a new array).

    Every axis follows the affine map, :math:`\theta' = \operatorname{atan2}(\sin\theta,
    \cos\theta + \delta\gamma\sin\theta)`, i.e. :math:`\cot\theta' = \cot\theta + \delta\gamma`
    on the branch continuous with :math:`\theta` (the result differs from ``theta`` by
    less than pi/2, modulo the head-tail symmetry; no NaN at theta = 0 or pi/2).
    """
    th = np.asarray(angles, dtype=float)
    new = np.arctan2(np.sin(th), np.cos(th) + dgamma * np.sin(th))
    new += np.round((th - new) / np.pi) * np.pi
    return new


def rescale_factor(phi_old: float, phi: float) -> float:
    """Factor ``s = sqrt(phi_old / phi)`` that multiplies box and centres to take phi_old to phi.

    Equivalent to growing every particle at fixed aspect ratio by ``1 / s``.
    ``phi`` must lie in (0, 1).
    """
    phi = check_phi(phi)
    phi_old = check_positive_scalar("phi_old", phi_old)
    return math.sqrt(phi_old / phi)


@dataclasses.dataclass(frozen=True)
class Box:
    """A square Lees-Edwards periodic box as a value (after freud's ``Box``).

    Attributes
    ----------
    side : float
        Side L (origin at the lower-left corner).
    strain : float
        Accumulated Lees-Edwards strain gamma (unwrapped).
    """
    side: float
    strain: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "side", check_positive_scalar("side", self.side))
        object.__setattr__(self, "strain", check_finite_scalar("strain", self.strain))

    @property
    def area(self) -> float:
        """L^2."""
        return self.side * self.side

    @property
    def wrapped_strain(self) -> float:
        """The strain modulo 1 in [-1/2, 1/2) (:func:`wrap_strain`)."""
        return wrap_strain(self.strain)

    def minimum_image(self, d: ArrayLike) -> np.ndarray:
        """:func:`minimum_image` in this box."""
        return minimum_image(d, self.side, self.strain)

    def wrap(self, positions: ArrayLike) -> np.ndarray:
        """:func:`wrap_positions` in this box."""
        return wrap_positions(positions, self.side, self.strain)

    def sheared(self, dgamma: float) -> Box:
        """The box after a further strain ``dgamma``."""
        return Box(self.side, self.strain + check_finite_scalar("dgamma", dgamma))

    def scaled(self, factor: float) -> Box:
        """The box with its side multiplied by ``factor``."""
        return Box(self.side * check_positive_scalar("factor", factor), self.strain)

    def to_dict(self) -> dict:
        """``{"side": L, "strain": gamma}`` (JSON-able)."""
        return {"side": self.side, "strain": self.strain}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Box:
        """Inverse of :meth:`to_dict`."""
        return cls(d["side"], d.get("strain", 0.0))
