"""Shear-run files (HDF5, ``format = "pyjam-shear-run"``): a :class:`pyjam.ShearRun` as its flat dict.

The run's content is ``ShearRun.to_dict()``, a flat dict whose keys are
HDF5 paths (``"steps/gamma"``, ``"start/positions"``, ``"params/json"``, ...;
schema in docs/file-format.md, "Shear-run files"). :func:`save_shear_run`
writes such a dict, :func:`load_shear_run` reads it back (``ShearRun.from_dict``
turns it into the run); :meth:`pyjam.ShearRun.save` / :meth:`~pyjam.ShearRun.load`
are these two calls. This module knows nothing of runs, only of the dict:
arrays of one or more dimensions become datasets, strings longer than 4096
characters datasets (beyond HDF5's compact attribute storage), every other
value (str, int, float, bool) an attribute of its group.

The file carries a checksum of every entry (root attribute ``checksum``),
computed from the entries as they read back: a value changed after writing
is refused on loading. Files written before the checksum existed load
unchecked.
"""
from __future__ import annotations

import datetime
import os

import numpy as np

from . import atomic
from .encoding import attr_value, checksum, text
from .files import (KINDS, SHEAR_RUN, SHEAR_RUN_FORMAT_NAME, SHEAR_RUN_FORMAT_VERSION, check_replaceable,
                    check_version, damaged_as_value_error, format_of, open_for_reading)

__all__ = ["save_shear_run", "load_shear_run", "SHEAR_RUN_FORMAT_NAME", "SHEAR_RUN_FORMAT_VERSION"]

#: Strings longer than this become datasets (HDF5's compact attribute storage holds 64 kB per object).
_LONG_TEXT = 4096


def _scalar(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _read_entries(f) -> dict:
    import h5py
    d = {}

    def visit(name, obj):
        if not isinstance(name, str):
            raise ValueError(f"a damaged object name {name!r}")
        for k, v in obj.attrs.items():
            d[f"{name}/{k}"] = _scalar(v)
        if isinstance(obj, h5py.Dataset):
            d[name] = _scalar(obj[()])
    f.visititems(visit)
    return d


def _write_entries(f, entries):
    for key, v in entries.items():
        group, _, name = key.rpartition("/")
        if not name:
            raise ValueError(f"shear-run entry {key!r}: empty name")
        g = f.require_group(group) if group else f
        if isinstance(v, (list, tuple)):
            v = np.asarray(v)
        if isinstance(v, np.ndarray) and v.ndim >= 1:
            if v.dtype.kind not in "biuf":
                raise ValueError(f"shear-run entry {key!r}: an array of {v.dtype} cannot be stored")
            g.create_dataset(name, data=v)
        elif isinstance(v, str) and len(v) > _LONG_TEXT:
            g.create_dataset(name, data=v)
        else:
            a = attr_value(v.item() if isinstance(v, np.ndarray) else v)
            if a is None:
                raise ValueError(f"shear-run entry {key!r} = {v!r}: only str, bool, float, int (within int64) "
                                 "and arrays of numbers can be stored")
            g.attrs[name] = a


def save_shear_run(path, entries: dict, *, pyjam_version, overwrite=False) -> str:
    """Write a shear run's flat dict (``ShearRun.to_dict()``) as a shear-run file; return the path written.

    Through the one atomic path (:func:`pyjam.io.atomic.replacing`). Only a new
    name, an empty file or a shear-run file is replaced (symlinks are
    followed); anything else is a ValueError naming it, unless
    ``overwrite=True`` (:func:`pyjam.io.files.check_replaceable`).
    """
    import h5py
    real = check_replaceable(path, SHEAR_RUN, overwrite=overwrite)
    with atomic.replacing(real) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = SHEAR_RUN_FORMAT_NAME
            f.attrs["format_version"] = SHEAR_RUN_FORMAT_VERSION
            f.attrs["pyjam_version"] = str(pyjam_version)
            f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
            _write_entries(f, entries)
            f.attrs["checksum"] = checksum(_read_entries(f))     # of what a reader will read
    return real


def load_shear_run(path) -> dict:
    """The flat dict of the shear-run file ``path`` (for ``ShearRun.from_dict``).

    Raises FileNotFoundError, or ValueError for a file that is not a
    shear-run file (naming what it is), of a newer format_version, damaged,
    or whose entries do not match their checksum.
    """
    path = os.fspath(path)
    with open_for_reading(path) as f:
        kind, fmt, ver = format_of(f, path)
        if kind != SHEAR_RUN:
            what = KINDS[kind][2] if kind is not None else f"an HDF5 file with format {fmt!r}"
            raise ValueError(f"{path} is not a pyjam shear-run file (it is {what})")
        check_version(kind, ver, path)
        with damaged_as_value_error(path):
            try:
                d = _read_entries(f)
            except (ValueError, TypeError) as e:
                raise ValueError(f"{path} is damaged: {e}") from None
            stored = text(f.attrs["checksum"]) if "checksum" in f.attrs else None
    if stored is not None and checksum(d) != stored:
        raise ValueError(f"{path}: the shear-run data do not match their checksum (changed after writing, or "
                         "damaged): refusing to load a run that is not the one written")
    return d
