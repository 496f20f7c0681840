r"""Packings for other tools: GSD files (HOOMD-blue, OVITO, MDAnalysis) and freud boxes.

GSD (``gsd`` package, extra ``pyjam[gsd]``) is HOOMD-blue's trajectory format;
:func:`save_gsd` writes one frame per packing (or per step of a shear run) in
the ``hoomd`` schema, and :func:`load_gsd` reads it back **bit for bit**.
:func:`freud_box` gives the equivalent :class:`freud.box.Box` (extra
``pyjam[freud]``).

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
Forces (``forces=True``)
    ``log/particles/net_force`` = ``(-dV/dx, -dV/dy, 0)`` and
    ``log/particles/net_torque`` = ``(0, 0, -dV/dtheta)``, float64 (the chunk
    names HOOMD's logger uses; OVITO reads them as particle properties).

Exactness
    gsd 5 writes HOOMD schema 2.0 (read by gsd >= 5, HOOMD-blue >= 7,
    OVITO >= 3.15.2). ``gsd.hoomd`` writes the schema's fields in single precision
    (``configuration/box`` always, positions and orientations unless
    ``precision="double"``, which not every reader supports), and HOOMD's
    wrapped, centred positions and quaternions could not give back pyjam's
    unwrapped positions and angles bit for bit anyway. So every frame also
    holds pyjam's own values in log chunks (float64 unless stated):
    per particle (``log/particles/...``, which OVITO loads as particle
    properties ``pyjam_positions``, ...) ``pyjam/positions`` (N, 2),
    ``pyjam/angles`` (N,), ``pyjam/sizes`` (N,); per frame (``log/...``,
    OVITO's global attributes) ``pyjam/box``, ``pyjam/strain`` (unwrapped),
    ``pyjam/alpha``, ``pyjam/shape`` (UTF-8 bytes), ``pyjam/pw_tol``,
    ``pyjam/pw_maxit`` (int64; files of pyjam 0.1 have ``newton_tol`` /
    ``newton_maxit``), ``pyjam/skin``, ``pyjam/info_json`` (the
    packing's ``info`` without its ``history``, UTF-8 JSON bytes) and, for
    shear runs, ``pyjam/record_type`` and ``pyjam/record/<field>`` for every
    :class:`~pyjam.shear.ShearRecord` field (bool as uint8, int as int64).
    :func:`load_gsd` reads these; a GSD file written by another program
    (no ``log/pyjam/`` chunks) is read from the HOOMD fields instead.
"""
from __future__ import annotations

import dataclasses
import json
import os
import tempfile

import numpy as np

__all__ = [
    "angles_from_quaternions",
    "frames_of",
    "freud_box",
    "hoomd_box",
    "hoomd_positions",
    "load_gsd",
    "orientation_quaternions",
    "save_gsd",
    "tilt_factor",
    "type_shapes",
]

#: Thickness (semi-axis c) of the ellipsoids written for ellipses, in units of b
#: (a rendering choice only: the particles are 2D).
ELLIPSOID_C = 0.125

_PYJAM = "pyjam/"


def _require_gsd():
    try:
        import gsd.hoomd
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("GSD files need the 'gsd' package: pip install 'pyjam[gsd]' (or pip install gsd)") from None
    return gsd.hoomd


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


def _type_names(distinct):
    if len(distinct) == 2:
        return ["small", "large"]
    return [f"b={b!r}" for b in distinct.tolist()]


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
    from .packing import Packing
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


def _bytes(s: str) -> np.ndarray:
    return np.frombuffer(s.encode("utf-8"), dtype=np.uint8).copy()


def _text(a) -> str:
    return np.asarray(a, dtype=np.uint8).tobytes().decode("utf-8")


def _frame(gsd_hoomd, packing, record, step, forces):
    from .io.packings import _jsonable
    p = packing
    f = gsd_hoomd.Frame()
    f.configuration.step = int(step)
    f.configuration.dimensions = 2
    f.configuration.box = hoomd_box(p)
    sizes = np.asarray(p.sizes, dtype=float)
    distinct, typeid = np.unique(sizes, return_inverse=True)
    pos, image = hoomd_positions(p)
    f.particles.N = p.n
    f.particles.types = _type_names(distinct)
    f.particles.typeid = typeid.astype(np.uint32)
    f.particles.type_shapes = type_shapes(p.shape, p.alpha, distinct)
    f.particles.position = pos
    f.particles.image = image
    f.particles.orientation = orientation_quaternions(p.angles)
    if p.shape != "dimer":
        f.particles.diameter = sizes
    log = {
        "pyjam/shape": _bytes(p.shape),
        "pyjam/alpha": np.array([p.alpha], dtype=np.float64),
        "particles/pyjam/positions": np.ascontiguousarray(p.positions, dtype=np.float64),
        "particles/pyjam/angles": np.ascontiguousarray(p.angles, dtype=np.float64),
        "particles/pyjam/sizes": np.ascontiguousarray(sizes, dtype=np.float64),
        "pyjam/box": np.array([p.box], dtype=np.float64),
        "pyjam/strain": np.array([p.strain], dtype=np.float64),
        "pyjam/pw_tol": np.array([p.pw_tol], dtype=np.float64),
        "pyjam/pw_maxit": np.array([p.pw_maxit], dtype=np.int64),
        "pyjam/skin": np.array([p.skin], dtype=np.float64),
        "pyjam/info_json": _bytes(json.dumps(_jsonable({k: v for k, v in p.info.items() if k != "history"}))),
    }
    if record is not None:
        if not dataclasses.is_dataclass(record):
            raise ValueError(f"a shear-run record must be a dataclass such as ShearRecord, got "
                             f"{type(record).__name__}")
        log["pyjam/record_type"] = _bytes(type(record).__name__)
        for fld in dataclasses.fields(record):
            v = getattr(record, fld.name)
            if isinstance(v, (bool, np.bool_)):
                a = np.array([v], dtype=np.uint8)
            elif isinstance(v, (int, np.integer)):
                a = np.array([v], dtype=np.int64)
            elif isinstance(v, (float, np.floating)):
                a = np.array([v], dtype=np.float64)
            elif isinstance(v, str):
                log[f"pyjam/record_text/{fld.name}"] = _bytes(v + "\0")    # never empty; NUL-terminated
                continue
            else:
                raise ValueError(f"record field {fld.name!r} of {type(record).__name__} is a "
                                 f"{type(v).__name__}: only bool, int, float and str fields can be stored")
            log[f"pyjam/record/{fld.name}"] = a
    if forces:
        g = p.gradient()
        log["particles/net_force"] = np.column_stack([-g[:, 0], -g[:, 1], np.zeros(p.n)])
        log["particles/net_torque"] = np.column_stack([np.zeros(p.n), np.zeros(p.n), -g[:, 2]])
    f.log = log
    return f


def _check_output(path):
    path = os.fspath(path)
    if os.path.isdir(path):
        raise ValueError(f"path {path!r} is a directory, not a file name")
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise ValueError(f"cannot write {path!r}: directory {d!r} does not exist")
    return path, d


def save_gsd(path, packings_or_run, *, forces=False, precision="single"):
    """Write packings (or a shear run) as a GSD trajectory in HOOMD's schema, one frame each.

    Parameters
    ----------
    path : str or os.PathLike
        The file; it is replaced atomically (written under a temporary name,
        then renamed).
    packings_or_run : Packing, or iterable of Packing or of (record, Packing)
        One frame per packing, in order: a list of packings (e.g.
        :func:`pyjam.load` of an HDF5 file), or a shear run as the
        ``(ShearRecord, Packing)`` pairs of ``quasistatic_shear(...,
        keep_packings=True)``; the records' fields go into
        ``log/pyjam/record/<field>`` (scalar logs, which OVITO shows as
        global attributes). ``configuration/step`` is the frame index.
    forces : bool
        Also write each particle's net force and torque (one energy
        evaluation per frame).
    precision : {"single", "double"}
        Float precision of HOOMD's own fields (gsd's ``precision``; the box is
        single precision in either case). pyjam's exact float64 copy
        (``log/pyjam/``) is written in any case.

    Returns
    -------
    str : the path written.

    See the module docstring for the box, tilt, position, orientation and
    shape mapping.
    """
    gsd_hoomd = _require_gsd()
    if precision not in ("single", "double"):
        raise ValueError(f"precision must be 'single' or 'double', got {precision!r}")
    frames = frames_of(packings_or_run)
    path, d = _check_output(path)
    for k, (_, p) in enumerate(frames):
        if not (np.all(np.isfinite(p.positions)) and np.all(np.isfinite(p.angles))):
            raise ValueError(f"packings_or_run[{k}] has NaN or infinite positions or angles")
    built = [_frame(gsd_hoomd, p, rec, k, bool(forces)) for k, (rec, p) in enumerate(frames)]
    fd, tmp = tempfile.mkstemp(prefix=".pyjam-", suffix=".gsd.part", dir=d)
    os.close(fd)
    try:
        with gsd_hoomd.open(tmp, mode="w", precision=precision) as traj:
            for f in built:
                traj.append(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _record_from_log(log):
    from .shear.step import ShearRecord
    if "pyjam/record_type" not in log:
        return None
    name = _text(log["pyjam/record_type"])
    prefix = "pyjam/record/"
    tprefix = "pyjam/record_text/"
    values = {k[len(prefix):]: np.asarray(v)[0] for k, v in log.items() if k.startswith(prefix)}
    values.update({k[len(tprefix):]: _text(v).rstrip("\0") for k, v in log.items() if k.startswith(tprefix)})
    if name == "ShearRecord":
        kw = {}
        for fld in dataclasses.fields(ShearRecord):
            if fld.name not in values:
                if fld.default is dataclasses.MISSING:
                    raise ValueError(f"the GSD log lacks the ShearRecord field {fld.name!r}")
                continue                     # a file written before the field existed
            v = values[fld.name]
            if fld.type in ("str", str):
                kw[fld.name] = str(v)
            else:
                kw[fld.name] = bool(v) if fld.type in ("bool", bool) else (int(v) if fld.type in ("int", int)
                                                                           else float(v))
        return ShearRecord(**kw)
    return {k: v if isinstance(v, str) else v.item() for k, v in values.items()}


def _packing_from_pyjam_log(log):
    from .packing import Packing
    info = json.loads(_text(log["pyjam/info_json"])) if "pyjam/info_json" in log else {}
    return Packing(_text(log["pyjam/shape"]), float(log["pyjam/alpha"][0]), np.array(log["particles/pyjam/positions"]),
                   np.array(log["particles/pyjam/angles"]), np.array(log["particles/pyjam/sizes"]),
                   float(log["pyjam/box"][0]),
                   float(log["pyjam/strain"][0]), pw_tol=float(_logged(log, "pw_tol", "newton_tol")),
                   pw_maxit=int(_logged(log, "pw_maxit", "newton_maxit")), skin=float(log["pyjam/skin"][0]), info=info)


def _logged(log, name, former):
    """The logged value ``pyjam/<name>``, or under its pyjam-0.1 name ``pyjam/<former>``."""
    key = f"pyjam/{name}" if f"pyjam/{name}" in log else f"pyjam/{former}"
    return log[key][0]


def _packing_from_hoomd(frame):
    """A Packing from HOOMD's own fields (a file written by another program)."""
    from .packing import Packing
    box = np.asarray(frame.configuration.box, dtype=float)
    L, Ly, Lz, xy = box[0], box[1], box[2], box[3]
    if int(frame.configuration.dimensions) != 2 or Lz != 0.0:
        raise ValueError(f"not a 2D box (dimensions = {frame.configuration.dimensions}, Lz = {Lz})")
    if L != Ly:
        raise ValueError(f"pyjam boxes are square, got Lx = {L} and Ly = {Ly}")
    if box[4] != 0 or box[5] != 0:
        raise ValueError(f"xz and yz tilts must be zero in 2D, got {box[4]}, {box[5]}")
    shapes = frame.particles.type_shapes
    kinds = {s.get("type") for s in shapes}
    if len(kinds) != 1 or not kinds <= {"Ellipsoid", "SphereUnion", "Sphere"}:
        raise ValueError(f"type_shapes must all be one of Ellipsoid, SphereUnion (two spheres) or "
                         f"Sphere, got {sorted(map(str, kinds))}")
    kind = kinds.pop()
    sizes_t, alpha_t, offset_t = [], [], []     # per type: b, alpha, angle of the long body axis
    for s in shapes:
        if kind == "Ellipsoid":
            ax, by = float(s["a"]), float(s["b"])
            sizes_t.append(2 * min(ax, by))
            alpha_t.append(max(ax, by) / min(ax, by))
            offset_t.append(0.5 * np.pi if by > ax else 0.0)
        elif kind == "SphereUnion":
            c, dm = np.asarray(s["centers"], dtype=float), np.asarray(s["diameters"], dtype=float)
            if c.shape != (2, 3) or dm.shape != (2,) or dm[0] != dm[1]:
                raise ValueError("a SphereUnion must be two equal spheres (a dimer)")
            if np.linalg.norm(c[0] + c[1]) > 1e-6 * dm[0] or abs(c[0, 2] - c[1, 2]) > 1e-6 * dm[0]:
                raise ValueError("a dimer's two spheres must sit symmetrically about the body origin in the "
                                 "xy plane")
            dc = c[0] - c[1]
            sizes_t.append(float(dm[0]))
            alpha_t.append(1.0 + float(np.hypot(dc[0], dc[1])) / float(dm[0]))
            offset_t.append(float(np.arctan2(dc[1], dc[0])))
        else:
            sizes_t.append(float(s["diameter"]))
            alpha_t.append(1.0)
            offset_t.append(0.0)
    alpha = float(np.mean(alpha_t))
    if not np.allclose(alpha_t, alpha, rtol=1e-6, atol=0):
        raise ValueError(f"the types have different aspect ratios {alpha_t}")
    shape = {"Ellipsoid": "ellipse", "SphereUnion": "dimer", "Sphere": "disk"}[kind]
    typeid = np.asarray(frame.particles.typeid, dtype=int)
    sizes = np.asarray(sizes_t, dtype=float)[typeid]
    pos = np.asarray(frame.particles.position, dtype=float)
    image = np.asarray(frame.particles.image, dtype=float)
    x = pos[:, 0] + image[:, 0] * L + image[:, 1] * xy * L + 0.5 * L
    y = pos[:, 1] + image[:, 1] * L + 0.5 * L
    if shape == "disk":
        theta = np.zeros(len(x))
    else:
        theta = angles_from_quaternions(frame.particles.orientation) + np.asarray(offset_t)[typeid]
    return Packing(shape, alpha, np.column_stack([x, y]), theta, sizes, float(L), float(xy))


def load_gsd(path, *, records=False):
    """Read packings from a GSD file (one per frame).

    Frames written by :func:`save_gsd` come back bit for bit (positions,
    angles, sizes, box, unwrapped strain, Perram-Wertheim knobs and ``info``
    without ``history``) from their ``log/pyjam/`` chunks. Other 2D HOOMD
    files (square box, ``Ellipsoid``, two-sphere ``SphereUnion`` or
    ``Sphere`` type shapes) are read from HOOMD's fields, at their precision,
    with the strain set to the tilt factor.

    Parameters
    ----------
    path : str or os.PathLike
    records : bool
        Return ``(record, Packing)`` pairs (the :class:`~pyjam.shear.ShearRecord`
        stored with a shear run, or None) instead of Packings, so that
        ``save_gsd(p2, load_gsd(p1, records=True))`` writes the same run.

    Returns
    -------
    list of Packing, or of (record, Packing) with ``records``.
    """
    gsd_hoomd = _require_gsd()
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    try:
        traj = gsd_hoomd.open(path, mode="r")
    except (RuntimeError, OSError) as e:
        raise ValueError(f"{path} cannot be read as a HOOMD GSD file: {e}") from None
    out = []
    with traj:
        for k in range(len(traj)):
            frame = traj[k]
            where = f"{path} frame {k}"
            try:
                if "particles/pyjam/positions" in frame.log:
                    p = _packing_from_pyjam_log(frame.log)
                else:
                    p = _packing_from_hoomd(frame)
                rec = _record_from_log(frame.log)
            except (KeyError, TypeError, json.JSONDecodeError, UnicodeDecodeError) as e:
                raise ValueError(f"{where} is invalid: {e!r}") from None
            except ValueError as e:
                raise ValueError(f"{where}: {e}") from None
            out.append((rec, p) if records else p)
    return out
