r"""Packings for other tools: HOOMD-blue's conventions (box, positions, orientations, shapes) and freud boxes.

The array-level mapping between a pyjam packing and HOOMD-blue's description
of a 2D system, used by the GSD files (:mod:`pyjam.io.gsd`: :func:`pyjam.save_gsd`,
:func:`pyjam.load_gsd`, read by HOOMD-blue, OVITO, MDAnalysis) and by
:func:`freud_box` (the equivalent :class:`freud.box.Box`, extra ``pyjam[freud]``).

The mapping
-----------
Box and Lees-Edwards strain
    pyjam's box is the square ``[0, L)^2`` (origin at the lower-left corner);
    at accumulated strain ``gamma`` the image across the top boundary
    ``y + L`` is shifted by ``+gamma L`` in x. HOOMD's box
    ``[Lx, Ly, Lz, xy, xz, yz]`` has the lattice vectors
    ``a1 = (Lx, 0, 0)``, ``a2 = (xy Ly, Ly, 0)``: the image across the top is
    ``r + a2 = (x + xy L, y + L)``. So pyjam's packing is the HOOMD box

    .. math:: [L, L, 0, \gamma_w, 0, 0],\qquad
              \gamma_w = \gamma - \lfloor\gamma + 1/2\rfloor \in [-1/2, 1/2),

    the tilt factor ``xy`` being the strain wrapped to the range HOOMD and
    freud prefer (it differs from ``gamma`` by an integer, i.e. by a lattice
    vector ``a1``, so the images are the same; it is the ``g`` of
    :func:`pyjam.geometry.minimum_image`). ``Lz = 0`` and
    ``configuration/dimensions = 2`` mark a 2D box (HOOMD >= 3, freud).
    The unwrapped strain is stored in ``log/pyjam/strain``.
Positions
    HOOMD's box is centred on the origin; positions are shifted by
    ``-(L/2, L/2)`` and wrapped into HOOMD's (sheared) primary cell, the
    parallelogram of fractional coordinates in ``[-1/2, 1/2)``:
    ``y' = y - L/2 - n_y L``, ``x' = x - L/2 - n_y xy L - n_x L``, z = 0.
    ``particles/image = (n_x, n_y, 0)``, so HOOMD's unwrapped position
    ``r' + n_x a1 + n_y a2`` is pyjam's position minus ``(L/2, L/2)``.
Orientation
    The quaternion ``(cos(theta/2), 0, 0, sin(theta/2))`` (HOOMD order
    ``(w, x, y, z)``) of a rotation by ``theta`` about z; it maps the body
    x axis onto the major axis ``(cos theta, sin theta, 0)``.
Types and shapes
    One type per distinct size ``b``; with two sizes (the bidisperse
    mixture) they are named ``"small"`` and ``"large"``, otherwise
    ``"b=<size>"``. ``particles/type_shapes`` (HOOMD's shape specification):
    ellipses ``Ellipsoid`` with the SEMI-axes ``a = alpha b / 2`` (body x),
    ``b = b / 2`` (body y) and a thin ``c = b / 8`` (rendering only); dimers
    ``SphereUnion`` of the two monomers of diameter ``b`` at body
    ``(+-(alpha - 1) b / 2, 0, 0)``; disks ``Sphere`` of diameter ``b``.
    ``particles/diameter`` is ``b`` for disks and ellipses. Dimers get no
    diameter chunk (HOOMD's default 1): OVITO scales a mesh shape such as a
    ``SphereUnion`` by the particle radius (diameter / 2, type radius 1 when
    absent), so a diameter b would draw them at b/2 times their size; the
    monomer diameter is in the type shape and ``log/particles/pyjam/sizes``.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .packing import Packing

__all__ = [
    "angles_from_quaternions",
    "frames_of",
    "freud_box",
    "hoomd_box",
    "hoomd_positions",
    "orientation_quaternions",
    "tilt_factor",
    "type_names",
    "type_shapes",
]

#: Thickness (semi-axis c) of the ellipsoids written for ellipses, in units of b
#: (a rendering choice only: the particles are 2D).
ELLIPSOID_C = 0.125

# -- the mapping (array level) ---------------------------------------------------------------------

def tilt_factor(strain: float) -> float:
    """HOOMD / freud tilt ``xy`` of a Lees-Edwards strain: ``strain - floor(strain + 1/2)`` in [-1/2, 1/2)."""
    strain = float(strain)
    if not np.isfinite(strain):
        raise ValueError(f"strain must be finite, got {strain!r}")
    return strain - np.floor(strain + 0.5)


def hoomd_box(packing) -> np.ndarray:
    """HOOMD box ``[L, L, 0, xy, 0, 0]`` (float64) of a packing (see the module docstring)."""
    L = float(packing.box)
    return np.array([L, L, 0.0, tilt_factor(packing.strain), 0.0, 0.0])


def hoomd_positions(packing):
    """Positions in HOOMD's centred, sheared primary cell, and their image flags.

    Returns
    -------
    positions : ndarray (N, 3), float64
        ``r - (L/2, L/2)`` wrapped so that the fractional coordinates
        ``((x - xy y) / L + 1/2, y / L + 1/2)`` lie in [0, 1); z = 0.
    image : ndarray (N, 3), int32
        ``(n_x, n_y, 0)`` with ``r - (L/2, L/2) = position + n_x a1 + n_y a2``.
    """
    L = float(packing.box)
    xy = tilt_factor(packing.strain)
    r = np.asarray(packing.positions, dtype=float) - 0.5 * L
    x, y = r[:, 0].copy(), r[:, 1].copy()
    nx = np.zeros(x.shape)
    ny = np.zeros(x.shape)
    for _ in range(2):        # the second pass only fixes a coordinate rounded onto the upper edge
        ky = np.floor(y / L + 0.5)
        y -= ky * L
        x -= ky * xy * L
        kx = np.floor((x - xy * y) / L + 0.5)
        x -= kx * L
        nx += kx
        ny += ky
    pos = np.column_stack([x, y, np.zeros_like(x)])
    image = np.column_stack([nx, ny, np.zeros_like(nx)])
    if np.any(np.abs(image) > np.iinfo(np.int32).max):
        raise ValueError("positions lie more than 2^31 boxes away from the box: image flags overflow int32")
    return pos, image.astype(np.int32)


def orientation_quaternions(theta) -> np.ndarray:
    """Quaternions ``(cos(theta/2), 0, 0, sin(theta/2))``, shape (N, 4): rotations by theta about z."""
    t = np.asarray(theta, dtype=float)
    h = 0.5 * t
    return np.stack([np.cos(h), np.zeros_like(h), np.zeros_like(h), np.sin(h)], axis=-1)


def angles_from_quaternions(q) -> np.ndarray:
    """Rotation angle about z of quaternions (w, x, y, z), in (-pi, pi].

    Inverse of :func:`orientation_quaternions` modulo 2 pi (q and -q give the
    same angle). Raises ValueError for a quaternion that is not a rotation
    about z (x or y component above 1e-6 of its norm).
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternions must have shape (..., 4), got {q.shape}")
    norm = np.linalg.norm(q, axis=-1)
    if np.any(norm == 0) or np.any(np.hypot(q[..., 1], q[..., 2]) > 1e-6 * norm):
        raise ValueError("orientations are not rotations about z (2D particles need quaternions (w, 0, 0, z))")
    t = 2.0 * np.arctan2(q[..., 3], q[..., 0])
    return np.where(t > np.pi, t - 2 * np.pi, np.where(t <= -np.pi, t + 2 * np.pi, t))


def type_names(distinct):
    """HOOMD type names of the distinct sizes (ascending): ``"small"``, ``"large"`` for two, else ``"b=<size>"``."""
    if len(distinct) == 2:
        return ["small", "large"]
    return [f"b={b!r}" for b in np.asarray(distinct).tolist()]


def type_shapes(shape: str, alpha: float, sizes):
    """HOOMD ``type_shapes`` for the distinct sizes (ascending), see the module docstring."""
    out = []
    for b in np.asarray(sizes, dtype=float).tolist():
        if shape == "ellipse":
            out.append({"type": "Ellipsoid", "a": 0.5 * alpha * b, "b": 0.5 * b, "c": ELLIPSOID_C * b})
        elif shape == "dimer":
            d = 0.5 * (alpha - 1.0) * b
            out.append({"type": "SphereUnion", "centers": [[d, 0.0, 0.0], [-d, 0.0, 0.0]], "diameters": [b, b]})
        else:
            out.append({"type": "Sphere", "diameter": b})
    return out


def freud_box(packing):
    """The :class:`freud.box.Box` of a packing: 2D, ``Lx = Ly = L``, ``xy`` = :func:`tilt_factor` (strain).

    freud's boxes are centred on the origin like HOOMD's: use
    :func:`hoomd_positions` for the points. freud's neighbour queries then
    see pyjam's Lees-Edwards images (``box.wrap`` of a separation is a lattice
    image of :func:`pyjam.geometry.minimum_image`, the same vector at contact
    range). Note that freud keeps the box and the points in single precision.
    """
    try:
        import freud
    except ImportError:  # pragma: no cover
        raise ImportError("freud_box needs freud: pip install 'pyjam[freud]' (or pip install freud-analysis)") from None
    L = float(packing.box)
    return freud.box.Box(Lx=L, Ly=L, Lz=0.0, xy=tilt_factor(packing.strain), xz=0.0, yz=0.0, is2D=True)


# -- frames -----------------------------------------------------------------------------------------

def frames_of(packings_or_run):
    """``[(record or None, Packing), ...]`` from a Packing, a sequence of Packings, or of
    ``(record, Packing)`` pairs (what ``quasistatic_shear(..., keep_packings=True)`` yields;
    any iterable of either works, e.g. a list of them or a shear-run object that iterates so).
    """
    if isinstance(packings_or_run, Packing):
        return [(None, packings_or_run)]
    try:
        items = list(packings_or_run)
    except TypeError:
        raise ValueError(f"packings_or_run must be a Packing or an iterable of Packings or (record, Packing) "
                         f"pairs, got {type(packings_or_run).__name__}") from None
    out = []
    for k, item in enumerate(items):
        if isinstance(item, Packing):
            out.append((None, item))
        elif isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[1], Packing):
            out.append((item[0], item[1]))
        else:
            hint = (" (quasistatic_shear yields records only: pass keep_packings=True)"
                    if dataclasses.is_dataclass(item) else "")
            raise ValueError(f"packings_or_run[{k}] is neither a Packing nor a (record, Packing) pair: "
                             f"{type(item).__name__}{hint}")
    if not out:
        raise ValueError("packings_or_run is empty: nothing to write")
    return out
