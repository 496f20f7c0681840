"""Packing files (HDF5, ``format = "pyjam"``) and the packing group every pyjam HDF5 file shares.

Schema: docs/file-format.md. A packing is kept as one *packing group*,
written by :func:`write_packing` and read by :func:`read_packing` (the one
owner of that schema), in packing files (:func:`save`) and in result stores
(:mod:`pyjam.io.store_format`). :func:`pyjam.io.load` reads either kind.

Safety:

- :func:`save` writes through the one atomic path (:mod:`pyjam.io.atomic`,
  also with ``mode="a"``: a copy of the old file plus the new packings), and
  replaces only a packing file (:func:`pyjam.io.files.check_replaceable`).
- Each group carries a checksum of its datasets and attributes: a value
  changed after writing makes the group damaged (refused, named in a
  :class:`BadGroupWarning`), never a silently different packing. Groups
  written before the checksum existed are read unchecked.
- A damaged packing group is skipped with a :class:`BadGroupWarning` naming
  it (``strict=True`` raises instead).
"""
from __future__ import annotations

import datetime
import json
import operator
import os
import shutil
import warnings
from typing import Any

import numpy as np

from . import atomic
from .encoding import attr_value, checksum, dumps, set_attrs, text
from .files import FORMAT_NAME, FORMAT_VERSION, KINDS, PACKINGS, check_replaceable, damaged_as_value_error, \
    error_text, kind_of, open_for_reading

__all__ = ["save", "write_packing", "read_packing", "encode_packing", "EncodedPacking", "jam_info",
           "BadGroupWarning", "read_groups", "packing_file_groups"]

_SCALARS = ("phi_J", "z_J", "n_rattlers", "n_contacts", "v_per_n", "converged", "seed")
#: The attributes of a packing group its checksum covers (with every dataset of the group).
_CHECKED_ATTRS = ("shape", "alpha", "n", "box", "strain", "pw_tol", "pw_maxit", "skin")


class BadGroupWarning(UserWarning):
    """A packing group (or a result store's task group) could not be read; the others were loaded."""


def _h5py():
    import h5py
    return h5py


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


def _group_checksum(datasets: dict, attrs: dict) -> str:
    """The checksum of a packing group: every dataset and the attributes :data:`_CHECKED_ATTRS`."""
    entries = {f"d/{k}": v for k, v in datasets.items()}
    entries.update({f"a/{k}": attrs[k] for k in _CHECKED_ATTRS})
    return checksum(entries)


def encode_packing(packing, *, history=True, scalars=True) -> EncodedPacking:
    """The datasets and attributes of ``packing``'s group (see :func:`write_packing`)."""
    from .. import __version__
    attrs = {"shape": packing.shape, "alpha": float(packing.alpha), "n": int(packing.n), "box": float(packing.box),
             "strain": float(packing.strain), "pw_tol": float(packing.pw_tol),
             "pw_maxit": int(packing.pw_maxit), "skin": float(packing.skin), "pyjam_version": __version__,
             "packing_fraction": float(packing.packing_fraction())}
    datasets: dict[str, Any] = {"positions": np.ascontiguousarray(packing.positions, dtype=float),
                                "angles": np.ascontiguousarray(packing.angles, dtype=float),
                                "sizes": np.ascontiguousarray(packing.sizes, dtype=float)}
    result = getattr(packing, "jam_result", None)
    if result is not None:
        for k in _SCALARS if scalars else ():
            v = attr_value(getattr(result, k))
            if v is not None:                # a copy for browsing; one HDF5 cannot hold (seed >= 2^63) is left out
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
    attrs["checksum"] = _group_checksum(datasets, attrs)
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


def read_packing(g):
    """Read the packing group ``g`` (with its ``info``, ``jam_result``, ``compression_result``).

    ``ValueError`` says what is wrong with the group (incomplete, a dataset
    missing, a checksum that does not match its data, invalid values, damaged).
    """
    from ..packing import Packing
    from ..results import CompressionResult, JamResult
    try:
        a = g.attrs
        if not bool(a.get("complete", False)):
            raise ValueError("incomplete (interrupted write)")
        for key in ("positions", "angles", "sizes", "info_json"):
            if key not in g:
                raise ValueError(f"missing dataset {key!r}")
        datasets = {name: g[name][()] for name in g.keys()}
        for name, v in datasets.items():
            if name.endswith("_json"):
                datasets[name] = text(v)
        attrs = {k: _renamed_attr(a, k) for k in _CHECKED_ATTRS}
        attrs["shape"] = text(attrs["shape"])
        if "checksum" in a:                 # groups written before pyjam stored checksums have none
            stored = text(a["checksum"])
            if _group_checksum(datasets, attrs) != stored:
                raise ValueError("its data do not match their checksum (changed after writing, or damaged): "
                                 "refusing to load a packing that is not the one written")
        info = json.loads(datasets["info_json"])
        jr = datasets.get("jam_result_json")
        cr = datasets.get("compression_result_json")
        p = Packing(attrs["shape"], float(attrs["alpha"]), datasets["positions"], datasets["angles"],
                    datasets["sizes"], float(attrs["box"]), float(attrs["strain"]), pw_tol=float(attrs["pw_tol"]),
                    pw_maxit=int(attrs["pw_maxit"]), skin=float(attrs["skin"]), info=info,
                    jam_result=None if jr is None else JamResult.from_dict(json.loads(jr)),
                    compression_result=None if cr is None else CompressionResult.from_dict(json.loads(cr)))
        if p.n != int(attrs["n"]):
            raise ValueError(f"n = {int(attrs['n'])} but positions hold {p.n}")
    except (KeyError, ValueError, TypeError, json.JSONDecodeError) as e:
        raise ValueError(error_text(e)) from None
    except (OSError, RuntimeError) as e:     # unreadable data inside an otherwise readable file
        raise ValueError(f"unreadable ({e})") from None
    return p


# --------------------------------------------------------------------------------------------------
# Packing files
# --------------------------------------------------------------------------------------------------
def _write_header(f, attrs):
    from .. import __version__
    f.attrs["format"] = FORMAT_NAME
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["pyjam_version"] = __version__
    f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    for k, v in (attrs or {}).items():
        f.attrs[k] = v if isinstance(v, (str, float, bool)) or attr_value(v) is not None else dumps(v)


def save(path, packings, *, mode="w", attrs=None, history=True, overwrite=False):
    """Write packings to an HDF5 packing file.

    Parameters
    ----------
    path : str or os.PathLike
        The file. A symlink is followed (its target is written). Only a new
        name, an empty file or a pyjam packing file is replaced; any other
        existing file (a result store, a shear-run file, an HDF5 file of
        another program, a text file, ...) is refused with a ValueError, unless
        ``overwrite=True``. Directories, devices and FIFOs are always refused.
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
    overwrite : bool
        With ``mode="w"``: replace an existing regular file of any kind (a
        result store too: its results are lost).

    Returns
    -------
    str : the path written (symlinks resolved).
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
    if mode == "a":
        real = atomic.check_writable_target(path, "file")
        append = os.path.exists(real) and os.path.getsize(real) > 0
        if append:
            with open_for_reading(real) as f:
                kind = kind_of(f, os.fspath(path))
            if kind != PACKINGS:
                raise ValueError(f"{os.fspath(path)} is {KINDS[kind][2]}, not a packing file: save(mode='a') appends "
                                 "to packing files only (a store is written by pyjam.ensemble)")
    else:
        real = check_replaceable(path, PACKINGS, overwrite=overwrite)
        append = False
    try:
        with atomic.replacing(real) as tmp:
            if append:
                shutil.copyfile(real, tmp)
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
    except OSError as e:
        raise OSError(e.errno, f"cannot write {real}: {e.strerror or e}") from e
    return real


def _next_index(root):
    idx = [int(k) for k in root.keys() if k.isdigit()]
    return max(idx) + 1 if idx else 0


def packing_file_groups(f, path):
    """``[(name, group), ...]`` of the packing groups of the open packing file ``f``, in order."""
    with damaged_as_value_error(path):
        root = f["packings"]
        return [(name, root[name]) for name in sorted(k for k in root.keys() if k.isdigit())]


def read_groups(path, groups, index=None, strict=False, stacklevel=3):
    """The packings of ``groups`` (``[(name, group)]``): all, or the one at ``index``.

    A damaged group raises with ``index`` or ``strict`` (naming it), else it is
    skipped with one :class:`BadGroupWarning` naming every damaged group.
    """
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
                      stacklevel=stacklevel)
    return out


def check_index(index):
    """``index`` as an int (or None); ValueError if it is not an integer."""
    if index is None:
        return None
    if isinstance(index, bool):
        raise ValueError(f"index must be an integer, got {index!r}")
    try:
        return operator.index(index)
    except TypeError:
        raise ValueError(f"index must be an integer, got {index!r}") from None
