"""The on-disk encoding of a result store: header, task groups, values, journal entries; the snapshot reader.

Schema: docs/file-format.md, "Result stores". Layout::

    run.h5            the store: /tasks/<key>, one complete group per finished task
    run.h5.journal/   results written since the last merge: <key>.h5, one small file per task
    run.h5.lock       exists while a writer holds the store

This module owns what the files hold and how a reader sees them
(:class:`StoreSnapshot`: the journal entries first, then the main file, a
consistent view while a writer works). The writer's logic (the lock, when
to journal, the merge) is :class:`pyjam.ensemble.StoreWriter`, which writes
through :func:`create_store`, :func:`write_journal_entry` and
:func:`write_task_group`.

Checks on reading: a task group must be complete, its ``spec_json`` must
hash to its key (:func:`key_of`), and its ``checksum`` (of the spec, status,
message and values; packing groups carry their own) must match what is read.
A group failing any of these is *damaged*: named, never used.
"""
from __future__ import annotations

import datetime
import hashlib
import json
import os
import warnings

import numpy as np

from . import atomic
from .encoding import attr_value, checksum, dumps, set_attrs, text
from .files import (HDF5_ERRORS, STORE, STORE_FORMAT_NAME, STORE_FORMAT_VERSION, damaged_as_value_error, describe,
                    error_text, kind_of, open_for_reading)
from .packings import BadGroupWarning, read_groups, read_packing, write_packing

__all__ = ["JOURNAL_SUFFIX", "LOCK_SUFFIX", "KEY_LENGTH", "key_of", "write_header", "create_store",
           "write_values", "read_values", "write_task_group", "write_journal_entry", "journal_entries",
           "TaskGroup", "StoreSnapshot", "read_jam_packings", "STORE_FORMAT_NAME", "STORE_FORMAT_VERSION"]

#: The store's journal directory is the store's path with this suffix (one file per task not yet merged).
JOURNAL_SUFFIX = ".journal"
#: The single writer's lock file is the store's path with this suffix.
LOCK_SUFFIX = ".lock"
#: Hex digits of SHA-256 kept in a key (80 bits: no collision in any feasible store).
KEY_LENGTH = 20
_RESERVED = {"spec_json", "kind", "source", "status", "message", "provenance_json", "complete", "key", "checksum"}


def key_of(spec_json: str) -> str:
    """A task's key: the first :data:`KEY_LENGTH` hex digits of the SHA-256 of its canonical spec JSON text."""
    return hashlib.sha256(spec_json.encode()).hexdigest()[:KEY_LENGTH]


# --------------------------------------------------------------------------------------------------
# Header
# --------------------------------------------------------------------------------------------------
def write_header(f, *, command=None, journal=False):
    """The root attributes of a store (or, ``journal=True``, of a journal entry) and its ``/tasks`` group."""
    from .. import __version__
    f.attrs["format"] = STORE_FORMAT_NAME
    f.attrs["format_version"] = STORE_FORMAT_VERSION
    if journal:                       # a journal entry: only its task group is merged
        f.create_group("tasks")
        return
    f.attrs["pyjam_version"] = __version__
    f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    if command:
        f.attrs["command"] = command
    f.require_group("tasks")


def create_store(path, command=None):
    """Create the empty store file ``path`` (through the atomic path; the caller holds the store's lock)."""
    import h5py
    with atomic.replacing(path) as tmp:
        with h5py.File(tmp, "w") as f:
            write_header(f, command=command)


# --------------------------------------------------------------------------------------------------
# Values: a dict of scalars / arrays / strings / nested dicts <-> an HDF5 group
# --------------------------------------------------------------------------------------------------
def write_values(g, values, where="values") -> dict:
    """Write ``values`` into the empty group ``g``; return the flat entries written (for the checksum).

    Arrays of numbers, bools and byte strings become datasets, nested dicts groups,
    everything else one JSON attribute ``json`` per group. (One attribute for
    all the scalars: an HDF5 attribute costs ~70 us to write, and a task's
    scalars are read together anyway.)
    """
    scalars, entries = {}, {}
    for k, v in values.items():
        if not isinstance(k, str) or not k or "/" in k:
            raise ValueError(f"{where}: keys must be non-empty strings without '/', got {k!r}")
        if isinstance(v, dict):
            sub = write_values(g.create_group(k), v, f"{where}[{k!r}]")
            entries.update({f"{k}/{name}": e for name, e in sub.items()})
            continue
        if isinstance(v, (list, tuple)) or (isinstance(v, np.ndarray) and v.ndim >= 1):
            a = np.asarray(v)
            if a.ndim >= 1 and a.dtype.kind in "biufS":
                g.create_dataset(k, data=a)
                entries[k] = a
                continue
        scalars[k] = v
    if scalars:
        js = dumps(scalars)
        set_attrs(g, {"json": js})
        entries[".json"] = js
    return entries


def _read_values(g):
    import h5py
    entries = {}
    out = {}
    if "json" in g.attrs:
        js = text(g.attrs["json"])
        entries[".json"] = js
        out = json.loads(js)
    for k, item in g.items():
        if isinstance(item, h5py.Group):
            out[k], sub = _read_values(item)
            entries.update({f"{k}/{name}": e for name, e in sub.items()})
        else:
            out[k] = entries[k] = item[()]
    return out, entries


def read_values(g) -> dict:
    """The values written by :func:`write_values` (numeric lists come back as arrays)."""
    return _read_values(g)[0]


def _task_checksum(spec_json, status, message, entries):
    return checksum({"spec_json": spec_json, "status": status, "message": message,
                     **{f"values/{k}": v for k, v in entries.items()}})


# --------------------------------------------------------------------------------------------------
# One task group
# --------------------------------------------------------------------------------------------------
def write_task_group(g, *, spec_json, spec, status, message, values, packings, provenance, history=True):
    """Write one finished task into the empty group ``g`` (``complete = True`` last).

    ``spec_json`` is the canonical JSON of ``spec = {"kind", "params",
    "source"}`` (its hash is the key); ``packings`` maps names to Packings or
    :class:`pyjam.io.EncodedPacking`.
    """
    entries = write_values(g.create_group("values"), values or {})
    pk = g.create_group("packings")
    for name, p in (packings or {}).items():
        write_packing(pk.create_group(name), p, history=history, scalars=False)
    attrs = {"spec_json": spec_json, "kind": spec["kind"], "source": spec["source"] or "", "status": status,
             "message": str(message or "")}
    for k, v in spec["params"].items():
        v = attr_value(v) if isinstance(v, (bool, int, float, str)) else None
        if k not in _RESERVED and v is not None:     # copies for h5ls; spec_json is authoritative
            attrs[k] = v
    attrs["provenance_json"] = dumps(provenance)
    attrs["checksum"] = _task_checksum(spec_json, status, attrs["message"], entries)
    attrs["complete"] = True
    set_attrs(g, attrs)


def write_journal_entry(journal, key, **task) -> str:
    """Write one task as the journal entry ``<journal>/<key>.h5`` (atomically); return its path.

    ``task``: the keywords of :func:`write_task_group`.
    """
    import h5py
    final = os.path.join(os.fspath(journal), key + ".h5")
    with atomic.replacing(final) as tmp:
        with h5py.File(tmp, "w") as f:
            write_header(f, journal=True)
            write_task_group(f["tasks"].create_group(key), **task)
    return final


def journal_entries(journal) -> list:
    """The names of the complete journal entries in the directory ``journal`` (sorted; temporaries left out)."""
    try:
        names = os.listdir(journal)
    except (FileNotFoundError, NotADirectoryError):
        return []
    return sorted(n for n in names if n.endswith(".h5") and not n.startswith("."))


class TaskGroup:
    """One stored task, decoded and checked: its spec, status, values, provenance; packings on demand.

    Attributes
    ----------
    key, kind, params, source, status, message, values, provenance, packing_names

    Raises ValueError (naming what is wrong) for a damaged group.
    """

    def __init__(self, key, group):
        self.key = key
        self._group = group
        try:
            a = group.attrs
            if not bool(a.get("complete", False)):
                raise ValueError("incomplete (interrupted write)")
            spec_json = text(a["spec_json"])
            if key_of(spec_json) != key:
                raise ValueError("its parameters do not hash to its key")
            spec = json.loads(spec_json)
            self.kind, self.params, self.source = spec["kind"], spec["params"], spec["source"]
            self.status = text(a["status"])
            self.message = text(a["message"])
            self.provenance = json.loads(text(a["provenance_json"]))
            self.values, entries = _read_values(group["values"])
            if "checksum" in a and _task_checksum(spec_json, self.status, self.message, entries) != text(
                    a["checksum"]):
                raise ValueError("its values do not match their checksum (changed after writing, or damaged)")
            self.packing_names = sorted(group["packings"].keys())
        except (KeyError, ValueError, TypeError, json.JSONDecodeError) as e:
            raise ValueError(error_text(e)) from None
        except (OSError, RuntimeError) as e:
            raise ValueError(f"unreadable (HDF5: {e})") from None

    @property
    def ok(self) -> bool:
        """The task succeeded (``status == "ok"``)."""
        return self.status == "ok"

    @property
    def partial(self) -> bool:
        """A chunked task's checkpoint (not finished)."""
        return self.status == "partial"

    def packing_group(self, name="packing"):
        """The h5py group of the stored packing ``name``."""
        if name not in self.packing_names:
            raise ValueError(f"task {self.key} ({self.kind}) stored no packing {name!r}; it has "
                             f"{self.packing_names}")
        try:
            return self._group["packings"][name]
        except HDF5_ERRORS as e:
            raise ValueError(f"task {self.key}: packing {name!r} is unreadable (HDF5: {e})") from None

    def packing(self, name="packing"):
        """The stored packing ``name`` (the file must still be open)."""
        g = self.packing_group(name)
        try:
            return read_packing(g)
        except ValueError as e:
            raise ValueError(f"task {self.key}: packing {name!r} is invalid: {e}") from None

    def __repr__(self):
        return f"{type(self).__name__}({self.key}, {self.kind}, {self.status}, {self.params})"


# --------------------------------------------------------------------------------------------------
# Reading: a snapshot of the journal and the main file
# --------------------------------------------------------------------------------------------------
class StoreSnapshot:
    """A read-only snapshot of a result store (never disturbs a running writer).

    The journal entries are listed and opened first, then the main file: an
    entry merged meanwhile is in the main file opened after it, and since
    files are only ever replaced by rename, an open file never changes. A
    journal entry supersedes a main-file group of the same key. A symlink to
    a store is followed (its journal is the real file's).

    Raises FileNotFoundError (no store) or ValueError (not a store, damaged).
    """

    #: The type :meth:`record` returns (a subclass may add methods).
    group_type = TaskGroup

    def __init__(self, path):
        self.path = os.fspath(path)
        self._real = os.path.realpath(self.path)
        self._files = []
        self._groups = {}           # key -> h5py group (journal entries supersede the main file)
        self._bad = {}              # key -> reason
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    def _open(self):
        journal = {}
        jdir = self._real + JOURNAL_SUFFIX
        for name in journal_entries(jdir):
            key = name[:-len(".h5")]
            try:
                f = open_for_reading(os.path.join(jdir, name))
            except FileNotFoundError:
                continue                       # merged meanwhile: it is in the main file opened below
            except ValueError as e:
                self._bad[key] = f"journal entry unreadable: {e}"
                continue
            self._files.append(f)
            try:
                self._collect(f, os.path.join(jdir, name), journal)
            except ValueError as e:
                self._bad[key] = f"journal entry unreadable: {e}"
        if not os.path.exists(self._real) and not os.path.isdir(jdir):
            raise FileNotFoundError(2, "no such store", self.path)
        if os.path.exists(self._real):
            f = open_for_reading(self._real)
            self._files.append(f)
            kind = kind_of(f, self.path)
            if kind != STORE:
                raise ValueError(f"{self.path} is {describe(self._real)}, not a result store")
            self._collect(f, self.path, self._groups)
        for key in journal:
            self._bad.pop(key, None)
        self._groups.update(journal)

    def _collect(self, f, where, into):
        with damaged_as_value_error(where):
            tasks = f["tasks"]
            keys = list(tasks.keys())
        for key in keys:
            if not isinstance(key, str):           # a damaged name (h5py gives the raw bytes)
                self._bad[repr(key)] = "unreadable (a damaged group name)"
                continue
            try:
                into[key] = tasks[key]
            except HDF5_ERRORS as e:
                self._bad[key] = f"unreadable (HDF5: {e})"

    def close(self):
        """Close the files this snapshot holds open."""
        for f in self._files:
            try:
                f.close()
            except Exception:  # noqa: BLE001 - closing a file that is gone
                pass
        self._files = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __len__(self):
        return len(self._groups)

    def __contains__(self, key):
        return key in self._groups

    def keys(self):
        """The keys of the stored tasks, sorted."""
        return sorted(self._groups)

    def record(self, key):
        """The stored task ``key`` (a :attr:`group_type`; ValueError if absent or damaged)."""
        if key not in self._groups:
            if key in self._bad:
                raise ValueError(f"{self.path}: task group {key!r} is damaged: {self._bad[key]}")
            raise ValueError(f"{self.path}: no task {key!r}")
        try:
            return self.group_type(key, self._groups[key])
        except ValueError as e:
            raise ValueError(f"{self.path}: task group {key!r} is damaged: {e}") from None

    def records(self, kind=None, status=None, **params):
        """Iterate over stored tasks, optionally of one kind / status / with given parameter values.

        Damaged groups are skipped and listed in :attr:`damaged`.
        """
        for key in self.keys():
            try:
                rec = self.record(key)
            except ValueError as e:
                self._bad[key] = str(e)
                continue
            if kind is not None and rec.kind != kind:
                continue
            if status is not None and rec.status != status:
                continue
            if any(rec.params.get(k) != v for k, v in params.items()):
                continue
            yield rec

    @property
    def damaged(self) -> dict:
        """Keys of damaged task groups met so far, with the reason."""
        return dict(self._bad)

    def status(self) -> dict:
        """``{key: "ok" | "failed" | "partial"}`` of every readable task group."""
        out = {}
        for key, g in self._groups.items():
            try:
                if bool(g.attrs.get("complete", False)):
                    out[key] = text(g.attrs["status"])
            except HDF5_ERRORS:
                pass
        return out

    def jam_packing_groups(self):
        """``(key, group)`` of the onset packings of successful jam tasks, by shape, alpha, N, seed."""
        rows = []
        for rec in self.records(kind="jam", status="ok"):
            if "packing" in rec.packing_names:
                p = rec.params
                try:
                    g = rec.packing_group("packing")
                except ValueError as e:
                    self._bad[rec.key] = str(e)
                    continue
                rows.append(((p.get("shape"), p.get("alpha"), p.get("n"), p.get("seed"), rec.key), rec.key, g))
        rows.sort(key=lambda r: r[0])
        return [(k, g) for _, k, g in rows]


def read_jam_packings(path, index=None, strict=False, stacklevel=2):
    """The onset packings of the successful jam tasks of the store ``path`` (what :func:`pyjam.load` returns)."""
    with StoreSnapshot(path) as snap:
        groups = snap.jam_packing_groups()
        if snap.damaged:
            bad = "; ".join(f"{k!r} ({why})" for k, why in sorted(snap.damaged.items()))
            if strict:
                raise ValueError(f"{path}: damaged task group(s): {bad}")
            warnings.warn(f"{path}: skipped {len(snap.damaged)} damaged task group(s): {bad}", BadGroupWarning,
                          stacklevel=stacklevel)
        return read_groups(path, groups, index, strict, stacklevel=stacklevel + 1)
