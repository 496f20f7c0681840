r"""Single-particle facts of the three shapes: degrees of freedom, sites, areas, inertia, lengths.

Array-level functions (NumPy in, NumPy out) that know nothing of boxes or
packings. Conventions (``docs/conventions.md``): axes are FULL lengths, ``b``
the minor axis and ``a = alpha * b`` the major axis; ``theta`` is the angle of
the major axis from +x, counter-clockwise, ``u = (cos theta, sin theta)``.

* ``"ellipse"``: semi-axes ``a/2`` and ``b/2``; ``alpha >= 1``.
* ``"dimer"``: two fused disks of diameter ``b`` (the "sites" or monomers)
  with centres at ``r + d u`` (monomer 0) and ``r - d u`` (monomer 1),
  ``d = b (alpha - 1) / 2``, so that the total length is ``a``; ``1 <= alpha <= 2``.
* ``"disk"``: diameter ``b``; ``alpha = 1``; no rotational degree of freedom.

Masses are areas (unit areal density).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._validate import SHAPES, as_array, check_alpha, check_shape

__all__ = ["SHAPES", "dof", "sites_per_particle", "monomer_offsets", "site_positions", "particle_area",
           "moments_of_inertia", "rotation_lengths", "circumscribed_length", "minimum_box_side",
           "ROTATION_LENGTH_FLOOR"]

#: Floor of the rotation length l_i, in units of b_i (see :func:`rotation_lengths`).
ROTATION_LENGTH_FLOOR = 0.02


def _sizes(b: ArrayLike, name: str = "b") -> np.ndarray:
    """Minor axes as a float array (any shape), positive and finite."""
    arr = np.asarray(b)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be real and positive, got {b!r}")
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive and finite, got {b!r}")
    return arr


def dof(shape: str) -> int:
    """Degrees of freedom per particle d_f: 2 for disks, 3 for ellipses and dimers."""
    return 2 if check_shape(shape) == "disk" else 3


def sites_per_particle(shape: str) -> int:
    """Interaction sites per particle: 2 monomers for a dimer, 1 otherwise."""
    return 2 if check_shape(shape) == "dimer" else 1


def monomer_offsets(shape: str, alpha: float, b: ArrayLike) -> np.ndarray:
    """Distance ``d`` of each site from the particle centre along ``u``, same shape as ``b``.

    Dimers: ``d = b (alpha - 1) / 2`` (monomer 0 at ``+d u``, monomer 1 at ``-d u``);
    ellipses and disks: 0 (one site at the centre).
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    b = _sizes(b)
    if shape != "dimer":
        return np.zeros_like(b)
    return 0.5 * b * (alpha - 1.0)


def site_positions(shape: str, alpha: float, positions: ArrayLike, angles: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Site centres, shape [N, k, 2] with k = :func:`sites_per_particle` (k = 1: the centres)."""
    shape = check_shape(shape)
    pos = as_array("positions", positions, (None, 2))
    n = pos.shape[0]
    th = as_array("angles", angles, (n,))
    b = as_array("b", np.broadcast_to(np.asarray(b, dtype=float), (n,)), (n,), positive=True)
    if shape != "dimer":
        return pos[:, None, :].copy()
    d = monomer_offsets(shape, alpha, b)
    u = np.column_stack([np.cos(th), np.sin(th)]) * d[:, None]
    return np.stack([pos + u, pos - u], axis=1)


def particle_area(shape: str, alpha: float, b: ArrayLike) -> float | np.ndarray:
    """Area of one particle (units of b^2).

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    alpha : float
        Aspect ratio a/b (>= 1; <= 2 for dimers; 1 for disks).
    b : float or array_like
        Minor axis (FULL length; the monomer diameter for dimers), positive.

    Returns
    -------
    float or ndarray (the shape of ``b``)
        Ellipse ``pi a b / 4``; dimer: two disks of diameter b at centre
        distance ``(alpha - 1) b`` minus their lens,
        ``(pi b^2 / 2) [1 - (arccos(alpha - 1) - (alpha - 1) sqrt(alpha (2 - alpha))) / pi]``;
        disk ``pi b^2 / 4``.
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    b = _sizes(b)
    if shape == "dimer":
        x = alpha - 1.0
        lens = (np.arccos(x) - x * np.sqrt(alpha * (2.0 - alpha))) / np.pi
        out = 0.5 * np.pi * b * b * (1.0 - lens)
    else:
        out = 0.25 * np.pi * alpha * b * b
    return out[()] if out.ndim == 0 else out


def _segment(radius: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Circular segment of a disk of ``radius`` beyond a chord at distance ``h`` from its centre.

    Returns (area, polar moment about the disk centre, centroid distance from the centre).
    """
    t0 = np.arccos(np.clip(h / radius, -1.0, 1.0))
    area = radius ** 2 * (t0 - np.sin(t0) * np.cos(t0))
    # polar moment in polar coordinates, r from h / cos(phi) to R, |phi| < t0
    tan = np.tan(t0)
    moment = 0.5 * radius ** 4 * t0 - 0.5 * h ** 4 * (tan + tan ** 3 / 3.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = np.where(area > 0.0, (2.0 / 3.0) * radius ** 3 * np.sin(t0) ** 3 / area, radius)
    return area, moment, centroid


def moments_of_inertia(shape: str, alpha: float, b: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    r"""Mass (area, unit areal density) and moment of inertia about the centre of each particle.

    Ellipse: :math:`m (a^2 + b^2)/16` (semi-axes a/2, b/2); disk :math:`m b^2/8`.
    Dimer: exactly, the union of two disks of radius :math:`R = b/2` at :math:`\pm d`
    from the centre, i.e. two disks :math:`2\pi R^2 (R^2/2 + d^2)` minus the lens they
    share (two circular segments, each beyond the chord at distance d from its
    disk's centre); at alpha = 1 one disk, at alpha = 2 two tangent disks.

    Returns
    -------
    (mass, inertia) : ndarrays of the shape of ``b`` (units b^2 and b^4).
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    b = _sizes(b)
    mass = np.asarray(particle_area(shape, alpha, b), dtype=float)
    a = alpha * b
    if shape == "ellipse":
        inertia = mass * (a * a + b * b) / 16.0
    elif shape == "dimer":
        r = 0.5 * b
        d = 0.5 * b * (alpha - 1.0)
        seg_area, seg_moment, centroid = _segment(r, d)
        # the segment's polar moment about the dimer centre (parallel-axis theorem twice)
        seg_about_centre = seg_moment - 2.0 * seg_area * centroid * d + seg_area * d * d
        inertia = 2.0 * np.pi * r * r * (0.5 * r * r + d * d) - 2.0 * seg_about_centre
    else:
        inertia = mass * b * b / 8.0
    return mass, inertia


def rotation_lengths(shape: str, alpha: float, b: ArrayLike) -> np.ndarray:
    """Length ``l_i = max(a_i - b_i, 0.02 b_i) / 2`` that scales each particle's rotational coordinate.

    The torque on a particle arises from a lever of order ``(a - b) / 2`` (the
    monomer offset of a dimer, the eccentricity of an ellipse), so ``(x, y,
    l theta)`` gives rotations and translations comparable stiffness; the floor
    keeps near-circular particles regular as alpha -> 1. The generalized force
    of a particle is ``max(|F_i|, |tau_i| / l_i)`` (units eps / b). Disks have
    no rotational coordinate (the value is then never used).
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    b = _sizes(b)
    return 0.5 * np.maximum(alpha * b - b, ROTATION_LENGTH_FLOOR * b)


def circumscribed_length(shape: str, alpha: float, b: ArrayLike) -> np.ndarray:
    """Longest chord of each particle (diameter of its circumscribed circle): ``a = alpha b``."""
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    return alpha * _sizes(b)


def minimum_box_side(shape: str, alpha: float, b: ArrayLike) -> float:
    """Twice the longest particle length: the box must exceed it for the minimum-image convention."""
    return 2.0 * float(np.max(circumscribed_length(shape, alpha, b)))
