"""HDF5 files of packings (h5py). The schema is documented in docs/file-format.md.

Two kinds of pyjam HDF5 file exist: *packing files* (``format = "pyjam"``),
written by :func:`save`, and *result stores* (``format = "pyjam-store"``),
written by :mod:`pyjam.ensemble`. Both store a packing as the same group,
written by :func:`write_packing` and read by :func:`read_packing` (the one
owner of that schema). :func:`load` reads either kind (from a store: the
onset packings of its successful jam tasks).

Safety:

- A file is never modified in place. :func:`save` (also with ``mode="a"``)
  writes a complete new file under a recognisable temporary name and renames
  it over the target (:mod:`pyjam.io.atomic`), so a process killed at any
  moment leaves the old file or the new one, and a reader never sees a
  half-written file.
- Files are read with HDF5's file locking off (``locking=False``): a reader
  never blocks or kills a writer, and a file that another program holds
  open is not mistaken for a corrupt one.
- :func:`load` skips a damaged packing group with a :class:`BadGroupWarning`
  naming it (``strict=True`` raises instead).
"""
from __future__ import annotations

import datetime
import errno
import json
import operator
import os
import shutil
import warnings
from typing import Any

import numpy as np

from . import atomic as _atomic

__all__ = ["save", "load", "write_packing", "read_packing", "encode_packing", "EncodedPacking", "open_for_reading",
           "file_kind", "jam_info", "set_attrs", "dumps", "BadGroupWarning", "FORMAT_NAME", "FORMAT_VERSION",
           "STORE_FORMAT_NAME"]

#: The ``format`` attribute of a pyjam packing file (docs/file-format.md).
FORMAT_NAME = "pyjam"
#: 2: the Perram-Wertheim knobs are stored as ``pw_tol`` / ``pw_maxit`` (1: ``newton_tol`` / ``newton_maxit``;
#: both are read).
FORMAT_VERSION = 2
#: ``format`` attribute of a result store (:mod:`pyjam.ensemble`).
STORE_FORMAT_NAME = "pyjam-store"
_SCALARS = ("phi_J", "z_J", "n_rattlers", "n_contacts", "v_per_n", "converged", "seed")


class BadGroupWarning(UserWarning):
    """A packing group of a file could not be read; the others were loaded."""


def _h5py():
    import h5py
    return h5py


def _json_default(obj):
    """What the C JSON encoder does not know: NumPy scalars and arrays, records with to_dict()."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    return repr(obj)


def _jsonable(obj):
    """``obj`` as plain JSON types (NumPy values converted; anything else unknown as its repr)."""
    return json.loads(dumps(obj))


def dumps(obj) -> str:
    """JSON text of ``obj`` (NumPy values converted; anything else unknown as its repr)."""
    return json.dumps(obj, default=_json_default)


_ATTR_TYPES: dict[np.dtype, Any] = {}   # numpy dtype -> its HDF5 type


def set_attrs(obj, values: dict):
    """Create the scalar attributes ``values`` (str, int, float, bool) on a new h5py object.

    The same HDF5 types as ``obj.attrs[k] = v`` (UTF-8 variable-length
    strings, int64, float64, bool) through h5py's low-level API, at half the
    cost per attribute; every attribute must be new.
    """
    import h5py
    from h5py import h5a, h5s, h5t
    space = h5s.create(h5s.SCALAR)
    for name, v in values.items():
        arr = np.array(v, dtype=h5py.string_dtype()) if isinstance(v, str) else np.asarray(v)
        tid = _ATTR_TYPES.get(arr.dtype)
        if tid is None:
            tid = _ATTR_TYPES[arr.dtype] = h5t.py_create(arr.dtype, logical=True)
        h5a.create(obj.id, name.encode(), tid, space).write(arr)


def _text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


# --------------------------------------------------------------------------------------------------
# The jam record of a packing: the ONE place that knows where a Packing keeps it.
# --------------------------------------------------------------------------------------------------
def jam_info(packing) -> dict:
    """The JSON-able record of how a packing was made (phi_J, z_J, converged, history, options, ...).

    ``packing.jam_result.to_dict()``; for a packing without one (e.g. read
    from a file written before the typed record existed), its ``info``.
    """
    res = getattr(packing, "jam_result", None)
    if res is not None:
        return res.to_dict()
    return dict(getattr(packing, "info", None) or {})


# --------------------------------------------------------------------------------------------------
# One packing group
# --------------------------------------------------------------------------------------------------
class EncodedPacking(dict):
    """A packing reduced to what its group holds (datasets and attributes), ready to write.

    Made by :func:`encode_packing` (e.g. on a worker, so that the JSON
    encoding of the records is not done by the single writing process).
    """


def encode_packing(packing, *, history=True, scalars=True) -> EncodedPacking:
    """The datasets and attributes of ``packing``'s group (see :func:`write_packing`)."""
    from .. import __version__
    attrs = {"shape": packing.shape, "alpha": float(packing.alpha), "n": int(packing.n), "box": float(packing.box),
             "strain": float(packing.strain), "pw_tol": float(packing.pw_tol),
             "pw_maxit": int(packing.pw_maxit), "skin": float(packing.skin), "pyjam_version": __version__,
             "packing_fraction": float(packing.packing_fraction())}
    datasets: dict[str, Any] = {"positions": np.ascontiguousarray(packing.positions),
                                "angles": np.ascontiguousarray(packing.angles),
                                "sizes": np.asarray(packing.sizes, dtype=float)}
    result = getattr(packing, "jam_result", None)
    if result is not None:
        for k in _SCALARS if scalars else ():
            v = getattr(result, k)
            if v is not None:
                attrs[k] = v
        if not history:
            result = result.without_history()
        datasets["jam_result_json"] = dumps(result.to_dict())
    compression = getattr(packing, "compression_result", None)
    if compression is not None:
        datasets["compression_result_json"] = dumps(compression.to_dict())
    info = dict(packing.info)
    if not history:                         # a record of the time before jam_result: history lived here
        info.pop("history", None)
    datasets["info_json"] = dumps(info)
    attrs["complete"] = True                # last: a group without it is an interrupted write
    return EncodedPacking(datasets=datasets, attrs=attrs)


def write_packing(g, packing, *, history=True, scalars=True):
    """Write ``packing`` (a Packing or an :class:`EncodedPacking`) into the empty h5py group ``g``.

    Schema: docs/file-format.md. ``scalars=False`` leaves out the attribute
    copies of the jam record's scalars (phi_J, z_J, ...): a result store
    keeps them in the task's values.
    """
    enc = packing if isinstance(packing, EncodedPacking) else encode_packing(packing, history=history,
                                                                             scalars=scalars)
    for name, data in enc["datasets"].items():
        g.create_dataset(name, data=data)
    set_attrs(g, enc["attrs"])


#: Former names of stored attributes (format_version 1).
_FORMER_NAMES = {"pw_tol": "newton_tol", "pw_maxit": "newton_maxit"}


def _renamed_attr(attrs, name):
    """``attrs[name]``, or its format_version-1 name (KeyError naming the new one if neither is there)."""
    if name in attrs:
        return attrs[name]
    old = _FORMER_NAMES.get(name)
    if old is not None and old in attrs:
        return attrs[old]
    raise KeyError(name)


def _read_json(g, name):
    return json.loads(_text(g[name][()]))


def read_packing(g):
    """Read the packing group ``g`` (with its ``info``, ``jam_result``, ``compression_result``).

    ``ValueError`` says what is wrong with the group.
    """
    from ..packing import Packing
    from ..results import CompressionResult, JamResult
    try:
        if not bool(g.attrs.get("complete", False)):
            raise ValueError("incomplete (interrupted write)")
        for key in ("positions", "angles", "sizes", "info_json"):
            if key not in g:
                raise ValueError(f"missing dataset {key!r}")
        info = _read_json(g, "info_json")
        jam_result = JamResult.from_dict(_read_json(g, "jam_result_json")) if "jam_result_json" in g else None
        compression = (CompressionResult.from_dict(_read_json(g, "compression_result_json"))
                       if "compression_result_json" in g else None)
        p = Packing(_text(g.attrs["shape"]), float(g.attrs["alpha"]), g["positions"][()], g["angles"][()],
                    g["sizes"][()], float(g.attrs["box"]), float(g.attrs["strain"]),
                    pw_tol=float(_renamed_attr(g.attrs, "pw_tol")), pw_maxit=int(_renamed_attr(g.attrs, "pw_maxit")),
                    skin=float(g.attrs["skin"]), info=info, jam_result=jam_result, compression_result=compression)
        if p.n != int(g.attrs["n"]):
            raise ValueError(f"n = {int(g.attrs['n'])} but positions hold {p.n}")
    except (KeyError, ValueError, TypeError, json.JSONDecodeError) as e:
        raise ValueError(str(e) or type(e).__name__) from None
    except OSError as e:                     # unreadable data inside an otherwise readable file
        raise ValueError(f"unreadable ({e})") from None
    return p


# --------------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------------
def _missing(path):
    return FileNotFoundError(errno.ENOENT, "no such file", path)


def open_for_reading(path):
    """``h5py.File(path, "r")`` with HDF5 file locking off, with clear errors.

    Raises FileNotFoundError (naming the path) or ValueError (not HDF5 / unreadable).
    """
    h5py = _h5py()
    path = os.fspath(path)
    if not os.path.exists(path):
        raise _missing(path)
    if os.path.isdir(path):
        raise ValueError(f"{path} is a directory, not a pyjam file")
    if not h5py.is_hdf5(path):
        raise ValueError(f"{path} is not an HDF5 file (corrupt, truncated or of another format)")
    try:
        return h5py.File(path, "r", locking=False)
    except OSError as e:
        msg = str(e)
        if "lock" in msg.lower():
            raise ValueError(f"{path} is locked by another process (HDF5 file lock): {e}") from None
        raise ValueError(f"{path} cannot be read as HDF5 (corrupt or truncated): {e}") from None


def _kind_of(f, path):
    fmt = f.attrs.get("format")
    fmt = None if fmt is None else _text(fmt)
    if fmt == STORE_FORMAT_NAME:
        kind = "store"
    elif fmt == FORMAT_NAME and "packings" in f:
        kind = "packings"
    else:
        raise ValueError(f"{path} is an HDF5 file but not a pyjam file (no format='pyjam' attribute "
                         f"and 'packings' group, nor a format='{STORE_FORMAT_NAME}' result store)")
    ver = int(f.attrs.get("format_version", -1))
    if ver > FORMAT_VERSION or ver < 1:
        raise ValueError(f"{path}: unsupported pyjam format_version {ver} (this pyjam reads <= "
                         f"{FORMAT_VERSION})")
    return kind


def file_kind(path) -> str:
    """``"packings"`` (a :func:`save` file) or ``"store"`` (a result store); ValueError otherwise."""
    path = os.fspath(path)
    with open_for_reading(path) as f:
        return _kind_of(f, path)


def _write_header(f, attrs):
    from .. import __version__
    f.attrs["format"] = FORMAT_NAME
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["pyjam_version"] = __version__
    f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    for k, v in (attrs or {}).items():
        f.attrs[k] = v if isinstance(v, (str, int, float, bool)) else dumps(v)


def save(path, packings, *, mode="w", attrs=None, history=True):
    """Write packings to an HDF5 file.

    Parameters
    ----------
    path : str or os.PathLike
    packings : Packing or sequence of Packing
    mode : {"w", "a"}
        "w" replaces the file; "a" appends to an existing pyjam packing file
        (or creates it). Either way a complete new file is written under a
        temporary name and renamed into place (for "a": a copy of the old
        file plus the new packings), so an interrupted save never leaves a
        half-written file under ``path`` and readers are never disturbed.
    attrs : dict, optional
        Extra file-level attributes (e.g. the command that made the file).
    history : bool
        Keep the protocol's per-step history of ``packing.jam_result`` (about
        100 kB per packing); ``False`` drops it for large ensembles.
    """
    from ..packing import Packing
    h5py = _h5py()
    if isinstance(packings, Packing):
        packings = [packings]
    packings = list(packings)
    for k, p in enumerate(packings):
        if not isinstance(p, Packing):
            raise ValueError(f"packings[{k}] is not a Packing: {type(p).__name__}")
    if mode not in ("w", "a"):
        raise ValueError(f"mode must be 'w' or 'a', got {mode!r}")
    path = _atomic.check_writable_target(os.fspath(path), "file")
    append = mode == "a" and os.path.exists(path)
    if append:
        with open_for_reading(path) as f:
            if _kind_of(f, path) != "packings":
                raise ValueError(f"{path} is a pyjam result store, not a packing file: save(mode='a') does not "
                                 "write into stores (use pyjam.ensemble)")
    _atomic.remove_stale_temporaries(path)
    tmp = _atomic.temporary_path(path)
    try:
        if append:
            shutil.copyfile(path, tmp)
        with h5py.File(tmp, "a" if append else "w") as f:
            if append:
                root = f["packings"]
                start = _next_index(root)
            else:
                _write_header(f, attrs)
                root = f.create_group("packings")
                start = 0
            for k, p in enumerate(packings):
                write_packing(root.create_group(f"{start + k:06d}"), p, history=history)
        _atomic.replace(tmp, path)
    except OSError as e:
        raise OSError(e.errno, f"cannot write {path}: {e.strerror or e}") from e
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _next_index(root):
    idx = [int(k) for k in root.keys() if k.isdigit()]
    return max(idx) + 1 if idx else 0


def _check_index(index):
    if index is None:
        return None
    if isinstance(index, bool):
        raise ValueError(f"index must be an integer, got {index!r}")
    try:
        return operator.index(index)
    except TypeError:
        raise ValueError(f"index must be an integer, got {index!r}") from None


def load(path, *, index=None, strict=False):
    """Read packings from a pyjam HDF5 file (a packing file or a result store).

    Parameters
    ----------
    path : str or os.PathLike
    index : int, optional
        Return only this packing (0-based) instead of the list.
    strict : bool
        Raise on the first damaged packing group instead of skipping it with
        a :class:`BadGroupWarning` that names every damaged group.

    Returns
    -------
    list of Packing (or one Packing with ``index``), each with its ``info``,
    ``jam_result`` and ``compression_result`` restored. From a result store: the
    packings of its successful jam tasks, ordered by shape, alpha, N, seed.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not an HDF5 file, not a pyjam file, an index out of range or not an
        integer, the requested packing damaged, or (``strict``) any damaged
        packing (the message names the file and the group).
    """
    path = os.fspath(path)
    index = _check_index(index)
    with open_for_reading(path) as f:
        kind = _kind_of(f, path)
        if kind == "packings":
            root = f["packings"]
            names = sorted(k for k in root.keys() if k.isdigit())
            groups = [(name, root[name]) for name in names]
            return _read_groups(path, groups, index, strict)
    from ..ensemble.store import Store
    with Store(path) as store:
        groups = store.jam_packing_groups()
        if store.damaged:
            bad = "; ".join(f"{k!r} ({why})" for k, why in sorted(store.damaged.items()))
            if strict:
                raise ValueError(f"{path}: damaged task group(s): {bad}")
            warnings.warn(f"{path}: skipped {len(store.damaged)} damaged task group(s): {bad}", BadGroupWarning,
                          stacklevel=2)
        return _read_groups(path, groups, index, strict)


def _read_groups(path, groups, index, strict):
    if index is not None:
        if not 0 <= index < len(groups):
            raise ValueError(f"index {index} out of range: {path} holds {len(groups)} packings")
        name, g = groups[index]
        try:
            return read_packing(g)
        except ValueError as e:
            raise ValueError(f"{path}: packing group {name!r} is invalid: {e}") from None
    out, bad = [], []
    for name, g in groups:
        try:
            out.append(read_packing(g))
        except ValueError as e:
            if strict:
                raise ValueError(f"{path}: packing group {name!r} is invalid: {e}") from None
            bad.append(f"{name!r} ({e})")
    if bad:
        warnings.warn(f"{path}: skipped {len(bad)} damaged packing group(s) of {len(groups)}: "
                      + "; ".join(bad) + " (load(..., strict=True) raises instead)", BadGroupWarning,
                      stacklevel=3)
    return out
