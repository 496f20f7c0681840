r"""GSD files (HOOMD-blue's trajectory format): :func:`save_gsd`, :func:`load_gsd`.

GSD (``gsd`` package, extra ``pyjam[gsd]``) is read by HOOMD-blue, OVITO,
MDAnalysis and freud. :func:`save_gsd` writes one frame per packing (or per
step of a shear run) in the ``hoomd`` schema, through pyjam's one atomic
write path, and :func:`load_gsd` reads it back **bit for bit**. The box,
position, orientation, type and shape mapping is :mod:`pyjam.interop`'s
(docs/file-format.md, "GSD files", lists every chunk).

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
import errno
import json
import os

import numpy as np

from ..interop import (angles_from_quaternions, frames_of, hoomd_box, hoomd_positions, orientation_quaternions,
                       type_names, type_shapes)
from ..packing import Packing
from . import atomic
from .encoding import jsonable
from .files import GSD, check_replaceable

__all__ = ["save_gsd", "load_gsd", "register_record_type"]

#: Record types :func:`load_gsd` rebuilds, by class name (:func:`register_record_type`).
_RECORD_TYPES: dict = {}


def _require_gsd():
    try:
        import gsd.hoomd
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("GSD files need the 'gsd' package: pip install 'pyjam[gsd]' (or pip install gsd)") from None
    return gsd.hoomd


def _bytes(s: str) -> np.ndarray:
    return np.frombuffer(s.encode("utf-8"), dtype=np.uint8).copy()


def _text(a) -> str:
    return np.asarray(a, dtype=np.uint8).tobytes().decode("utf-8")


def _frame(gsd_hoomd, packing, record, step, forces):
    p = packing
    f = gsd_hoomd.Frame()
    f.configuration.step = int(step)
    f.configuration.dimensions = 2
    f.configuration.box = hoomd_box(p)
    sizes = np.asarray(p.sizes, dtype=float)
    distinct, typeid = np.unique(sizes, return_inverse=True)
    pos, image = hoomd_positions(p)
    f.particles.N = p.n
    f.particles.types = type_names(distinct)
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
        "pyjam/info_json": _bytes(json.dumps(jsonable({k: v for k, v in p.info.items() if k != "history"}))),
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


def save_gsd(path, packings_or_run, *, forces=False, precision="single", overwrite=False):
    """Write packings (or a shear run) as a GSD trajectory in HOOMD's schema, one frame each.

    Parameters
    ----------
    path : str or os.PathLike
        The file, written through the one atomic path (a temporary name, then
        a rename). A symlink is followed. Only a new name, an empty file or a
        GSD file is replaced; any other existing file (a pyjam HDF5 file, a
        text file, ...) is refused with a ValueError unless ``overwrite=True``;
        directories, devices and FIFOs always.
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
    overwrite : bool
        Replace an existing regular file of any kind.

    Returns
    -------
    str : the path written (symlinks resolved).

    See the module docstring for the box, tilt, position, orientation and
    shape mapping.
    """
    gsd_hoomd = _require_gsd()
    if precision not in ("single", "double"):
        raise ValueError(f"precision must be 'single' or 'double', got {precision!r}")
    frames = frames_of(packings_or_run)
    real = check_replaceable(path, GSD, overwrite=overwrite)
    for k, (_, p) in enumerate(frames):
        if not (np.all(np.isfinite(p.positions)) and np.all(np.isfinite(p.angles))):
            raise ValueError(f"packings_or_run[{k}] has NaN or infinite positions or angles")
    built = [_frame(gsd_hoomd, p, rec, k, bool(forces)) for k, (rec, p) in enumerate(frames)]
    with atomic.replacing(real) as tmp:
        with gsd_hoomd.open(tmp, mode="w", precision=precision) as traj:
            for f in built:
                traj.append(f)
    return real


def register_record_type(cls):
    """Let :func:`load_gsd` rebuild records of the dataclass ``cls`` (by its name); returns ``cls``.

    :func:`save_gsd` writes any dataclass record of bool, int, float and str
    fields with its class name; reading gives back an instance of the class
    registered under that name (e.g. :class:`pyjam.ShearRecord`, registered
    by :mod:`pyjam.shear`), or a dict of the fields for a name not registered.
    """
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise ValueError(f"a record type must be a dataclass, got {cls!r}")
    _RECORD_TYPES[cls.__name__] = cls
    return cls


def _record_from_log(log):
    if "pyjam/record_type" not in log:
        return None
    name = _text(log["pyjam/record_type"])
    prefix = "pyjam/record/"
    tprefix = "pyjam/record_text/"
    values = {k[len(prefix):]: np.asarray(v)[0] for k, v in log.items() if k.startswith(prefix)}
    values.update({k[len(tprefix):]: _text(v).rstrip("\0") for k, v in log.items() if k.startswith(tprefix)})
    cls = _RECORD_TYPES.get(name)
    if cls is not None:
        kw = {}
        for fld in dataclasses.fields(cls):
            if fld.name not in values:
                if fld.default is dataclasses.MISSING:
                    raise ValueError(f"the GSD log lacks the {name} field {fld.name!r}")
                continue                     # a file written before the field existed
            v = values[fld.name]
            if fld.type in ("str", str):
                kw[fld.name] = str(v)
            else:
                kw[fld.name] = bool(v) if fld.type in ("bool", bool) else (int(v) if fld.type in ("int", int)
                                                                           else float(v))
        return cls(**kw)
    return {k: v if isinstance(v, str) else v.item() for k, v in values.items()}


def _packing_from_pyjam_log(log):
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
        raise FileNotFoundError(errno.ENOENT, "no such file", path)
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
