"""HDF5 files of packings (h5py). The schema is documented in docs/file-format.md.

Writing is safe against interruption: :func:`save` writes a new file under
a temporary name and renames it into place; with ``mode="a"`` each packing
is written into a temporary group that is renamed only when complete, and
:func:`load` never returns a group that is not marked complete.
"""
from __future__ import annotations

import datetime
import json
import os
import tempfile

import numpy as np

__all__ = ["save", "load", "FORMAT_NAME", "FORMAT_VERSION"]

FORMAT_NAME = "pyjam"
FORMAT_VERSION = 1
_SCALARS = ("phi_J", "z_J", "n_rattlers", "n_contacts", "v_per_n", "converged", "seed")


def _h5py():
    import h5py
    return h5py


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if obj is None or isinstance(obj, (str, int, float, bool)):
        return obj
    return repr(obj)


def _read_json(g, name):
    raw = g[name][()]
    return json.loads(raw.decode() if isinstance(raw, bytes) else raw)


def _write_group(g, packing, history=True):
    from . import __version__
    g.create_dataset("positions", data=packing.positions)
    g.create_dataset("angles", data=packing.angles)
    g.create_dataset("sizes", data=np.asarray(packing.sizes))
    g.attrs["shape"] = packing.shape
    g.attrs["alpha"] = packing.alpha
    g.attrs["n"] = packing.n
    g.attrs["box"] = packing.box
    g.attrs["strain"] = packing.strain
    g.attrs["newton_tol"] = packing.newton_tol
    g.attrs["newton_maxit"] = packing.newton_maxit
    g.attrs["skin"] = packing.skin
    g.attrs["pyjam_version"] = __version__
    g.attrs["packing_fraction"] = packing.packing_fraction()
    result = packing.jam_result
    if result is not None:
        for k in _SCALARS:
            v = getattr(result, k)
            if v is not None:
                g.attrs[k] = v
        if not history:
            result = result.without_history()
        g.create_dataset("jam_result_json", data=json.dumps(result.to_dict()))
    if packing.compression_result is not None:
        g.create_dataset("compression_result_json", data=json.dumps(packing.compression_result.to_dict()))
    g.create_dataset("info_json", data=json.dumps(_jsonable(packing.info)))
    g.attrs["complete"] = True


def save(path, packings, *, mode="w", attrs=None, history=True):
    """Write packings to an HDF5 file.

    Parameters
    ----------
    path : str or os.PathLike
    packings : Packing or sequence of Packing
    mode : {"w", "a"}
        "w" replaces the file (atomically: written under a temporary name,
        then renamed); "a" appends to an existing pyjam file (or creates it).
    attrs : dict, optional
        Extra file-level attributes (e.g. the command that made the file).
    history : bool
        Keep the protocol's per-step history of ``packing.jam_result`` (about
        100 kB per packing); ``False`` drops it for large ensembles.
    """
    from . import __version__
    from .packing import Packing
    h5py = _h5py()
    if isinstance(packings, Packing):
        packings = [packings]
    packings = list(packings)
    for k, p in enumerate(packings):
        if not isinstance(p, Packing):
            raise ValueError(f"packings[{k}] is not a Packing: {type(p).__name__}")
    if mode not in ("w", "a"):
        raise ValueError(f"mode must be 'w' or 'a', got {mode!r}")
    path = os.fspath(path)
    if mode == "a" and os.path.exists(path):
        _check_file(path)
        with h5py.File(path, "a") as f:
            root = f.require_group("packings")
            start = _next_index(root)
            for k, p in enumerate(packings):
                tmp = f"_incomplete_{start + k:06d}"
                if tmp in root:
                    del root[tmp]
                _write_group(root.create_group(tmp), p, history)
                root.move(tmp, f"{start + k:06d}")
        return path
    d = os.path.dirname(os.path.abspath(path))
    fd, tmpname = tempfile.mkstemp(prefix=".pyjam-", suffix=".h5.part", dir=d)
    os.close(fd)
    try:
        with h5py.File(tmpname, "w") as f:
            f.attrs["format"] = FORMAT_NAME
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["pyjam_version"] = __version__
            f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
            for k, v in (attrs or {}).items():
                f.attrs[k] = v if isinstance(v, (str, int, float, bool)) else json.dumps(_jsonable(v))
            root = f.create_group("packings")
            for k, p in enumerate(packings):
                _write_group(root.create_group(f"{k:06d}"), p, history)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmpname, 0o666 & ~umask)      # mkstemp creates 0600; give the usual mode
        os.replace(tmpname, path)
    finally:
        if os.path.exists(tmpname):
            os.unlink(tmpname)
    return path


def _next_index(root):
    idx = [int(k) for k in root.keys() if k.isdigit()]
    return max(idx) + 1 if idx else 0


def _check_file(path):
    h5py = _h5py()
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    if not h5py.is_hdf5(path):
        raise ValueError(f"{path} is not an HDF5 file (corrupt, truncated or of another format)")
    try:
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format")
            if isinstance(fmt, bytes):
                fmt = fmt.decode()
            if fmt != FORMAT_NAME or "packings" not in f:
                raise ValueError(f"{path} is an HDF5 file but not a pyjam file (no format='pyjam' attribute "
                                 f"and 'packings' group)")
            ver = int(f.attrs.get("format_version", -1))
            if ver > FORMAT_VERSION or ver < 1:
                raise ValueError(f"{path}: unsupported pyjam format_version {ver} (this pyjam reads <= "
                                 f"{FORMAT_VERSION})")
    except OSError as e:
        raise ValueError(f"{path} cannot be read as HDF5 (corrupt or truncated): {e}") from None


def load(path, *, index=None):
    """Read packings from a pyjam HDF5 file.

    Parameters
    ----------
    path : str or os.PathLike
    index : int, optional
        Return only this packing (0-based) instead of the list.

    Returns
    -------
    list of Packing (or one Packing with ``index``), each with its ``info``,
    ``jam_result`` and ``compression_result`` restored.

    Raises
    ------
    ValueError
        Not an HDF5 file, not a pyjam file, or a packing that is incomplete
        or inconsistent (the message names the group).
    """
    from .packing import Packing
    from .results import CompressionResult, JamResult
    h5py = _h5py()
    path = os.fspath(path)
    _check_file(path)
    out = []
    try:
        with h5py.File(path, "r") as f:
            root = f["packings"]
            names = sorted(k for k in root.keys() if k.isdigit())
            if index is not None:
                if not 0 <= int(index) < len(names):
                    raise ValueError(f"index {index} out of range: {path} holds {len(names)} packings")
                names = [names[int(index)]]
            for name in names:
                g = root[name]
                try:
                    if not bool(g.attrs.get("complete", False)):
                        raise ValueError("incomplete (interrupted write)")
                    for key in ("positions", "angles", "sizes", "info_json"):
                        if key not in g:
                            raise ValueError(f"missing dataset {key!r}")
                    info = _read_json(g, "info_json")
                    jam_result = compression_result = None
                    if "jam_result_json" in g:
                        jam_result = JamResult.from_dict(_read_json(g, "jam_result_json"))
                    if "compression_result_json" in g:
                        compression_result = CompressionResult.from_dict(_read_json(g, "compression_result_json"))
                    shape = g.attrs["shape"]
                    shape = shape.decode() if isinstance(shape, bytes) else str(shape)
                    p = Packing(shape, float(g.attrs["alpha"]), g["positions"][()], g["angles"][()],
                                g["sizes"][()], float(g.attrs["box"]), float(g.attrs["strain"]),
                                newton_tol=float(g.attrs["newton_tol"]),
                                newton_maxit=int(g.attrs["newton_maxit"]), skin=float(g.attrs["skin"]),
                                info=info, jam_result=jam_result, compression_result=compression_result)
                    if p.n != int(g.attrs["n"]):
                        raise ValueError(f"n = {int(g.attrs['n'])} but positions hold {p.n}")
                except (KeyError, ValueError, TypeError, json.JSONDecodeError) as e:
                    raise ValueError(f"{path}: packing group {name!r} is invalid: {e}") from None
                out.append(p)
    except OSError as e:
        raise ValueError(f"{path} cannot be read (corrupt or truncated): {e}") from None
    return out[0] if index is not None else out
