"""How pyjam puts values into files: JSON text, HDF5 attributes, decoded text, checksums.

The pieces every file kind shares (:mod:`pyjam.io.packings`, :mod:`pyjam.io.store_format`,
:mod:`pyjam.io.shear_runs`, :mod:`pyjam.io.gsd`):

- :func:`dumps` / :func:`jsonable`: JSON of records holding NumPy values;
- :func:`set_attrs` / :func:`attr_value`: scalar HDF5 attributes, refusing what HDF5 cannot hold
  exactly (an integer beyond int64) instead of failing deep inside h5py;
- :func:`text`: an HDF5 string (bytes or str) as str;
- :func:`checksum`: the SHA-256 of named values, computed alike from what a writer writes and
  from what a reader reads back, so that a value changed after writing is detected.
"""
from __future__ import annotations

import hashlib
import json
import struct
from typing import Any

import numpy as np

__all__ = ["dumps", "jsonable", "json_default", "text", "attr_value", "set_attrs", "checksum", "CHECKSUM_PREFIX",
           "INT64"]

#: The range of the HDF5 integer attributes pyjam writes.
INT64 = (-(2 ** 63), 2 ** 63 - 1)


def json_default(obj):
    """What the C JSON encoder does not know: NumPy scalars and arrays, records with ``to_dict()``;
    anything else as its repr."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    return repr(obj)


def dumps(obj, **kwargs) -> str:
    """JSON text of ``obj`` (:func:`json_default` for NumPy values and records); ``kwargs`` go to json.dumps."""
    return json.dumps(obj, default=json_default, **kwargs)


def jsonable(obj):
    """``obj`` as plain JSON types (NumPy values converted; anything else unknown as its repr)."""
    return json.loads(dumps(obj))


def text(v) -> str:
    """An HDF5 string as ``str`` (h5py gives ``bytes`` or ``str`` depending on how it was stored)."""
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    return v.decode() if isinstance(v, (bytes, np.bytes_)) else str(v)


def attr_value(v):
    """``v`` as a scalar HDF5 attribute value (str, int, float, bool), or None if it cannot be one exactly.

    An integer outside int64 (e.g. a seed >= 2^63) has no HDF5 integer type: None.
    """
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        v = int(v)
        return v if INT64[0] <= v <= INT64[1] else None
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, str):
        return v
    return None


_ATTR_TYPES: dict[np.dtype, Any] = {}   # numpy dtype -> its HDF5 type


def set_attrs(obj, values: dict):
    """Create the scalar attributes ``values`` (str, int, float, bool) on a new h5py object.

    The same HDF5 types as ``obj.attrs[k] = v`` (UTF-8 variable-length
    strings, int64, float64, bool) through h5py's low-level API, at half the
    cost per attribute; every attribute must be new. A value that is not such
    a scalar (see :func:`attr_value`) is a ValueError naming it.
    """
    import h5py
    from h5py import h5a, h5s, h5t
    space = h5s.create(h5s.SCALAR)
    for name, v in values.items():
        a = attr_value(v)
        if a is None:
            raise ValueError(f"attribute {name!r} = {v!r} cannot be stored as an HDF5 scalar "
                             f"(str, bool, float, or an int in [-2^63, 2^63))")
        arr = np.array(a, dtype=h5py.string_dtype()) if isinstance(a, str) else np.asarray(a)
        tid = _ATTR_TYPES.get(arr.dtype)
        if tid is None:
            tid = _ATTR_TYPES[arr.dtype] = h5t.py_create(arr.dtype, logical=True)
        h5a.create(obj.id, name.encode(), tid, space).write(arr)


# --------------------------------------------------------------------------------------------------
# Checksums
# --------------------------------------------------------------------------------------------------
#: Prefix of a stored checksum: the algorithm.
CHECKSUM_PREFIX = "sha256:"


def _canonical(v) -> bytes:
    """The bytes a value is hashed as: the same for a value written and the value h5py reads back."""
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    if isinstance(v, (bytes, np.bytes_)):
        v = bytes(v).decode()
    if isinstance(v, str):
        return b"s" + v.encode()
    if isinstance(v, (bool, np.bool_)):
        return b"b1" if v else b"b0"
    if isinstance(v, (int, np.integer)):
        return b"i" + str(int(v)).encode()
    if isinstance(v, (float, np.floating)):
        return b"f" + float(v).hex().encode()
    a = np.ascontiguousarray(v)
    if a.dtype.kind not in "biufS":
        raise ValueError(f"cannot checksum a value of type {type(v).__name__} / dtype {a.dtype}")
    a = a.astype(a.dtype.newbyteorder("<"), copy=False)
    return b"a" + a.dtype.str.encode() + repr(a.shape).encode() + a.tobytes()


def checksum(entries: dict) -> str:
    """``"sha256:<hex>"`` of the named values ``entries`` (order-independent).

    Values: str (or bytes, hashed as their UTF-8 text), bool, int, float (by
    their exact bits) and arrays of numbers or bools (dtype, shape and bytes).
    A reader recomputes it from what it read and compares (see
    docs/file-format.md, "Checksums").
    """
    h = hashlib.sha256()
    if not all(isinstance(name, str) for name in entries):
        raise ValueError(f"checksum entries must be named by str, got {sorted(map(repr, entries))}")
    for name in sorted(entries):
        blob = _canonical(entries[name])
        key = name.encode()
        h.update(struct.pack("<Q", len(key)) + key + struct.pack("<Q", len(blob)) + blob)
    return CHECKSUM_PREFIX + h.hexdigest()
