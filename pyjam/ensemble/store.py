"""The result store: one HDF5 file of task results, safe against kills, resumable.

Layout on disk (schema: docs/file-format.md, "Result stores")::

    run.h5            the store: /tasks/<key>, one complete group per finished task
    run.h5.journal/   results written since the last merge: <key>.h5, one small file per task
    run.h5.lock       exists while a writer holds the store (fcntl.flock)

How it stays consistent (measured, see docs/file-format.md):

- HDF5 is not safe against a kill in the middle of a write to an open file,
  so no file that holds results is ever modified in place. A finished task
  is written to its own journal file under a temporary name and renamed into
  ``run.h5.journal/`` (atomic); a *merge* copies ``run.h5``, adds the
  journal entries to the copy and renames the copy over ``run.h5``, then
  deletes the merged journal files (a kill in between leaves entries that
  the next merge recognises as already merged). A ``kill -9`` at any moment
  loses at most the tasks in flight.
- One writer: the process that holds the executor takes an exclusive
  ``flock`` on ``run.h5.lock``; a second writer is refused with a message
  naming the holder. The kernel releases the lock when its holder dies, so
  a crashed writer never leaves the store stuck.
- Readers (:class:`Store`) take no lock and open files read-only with HDF5
  locking off. Since files are only ever replaced by rename, a reader sees a
  consistent snapshot (journal entries listed first, then the main file:
  an entry merged meanwhile is in the main file it then opens) and never
  disturbs the writer.
"""
from __future__ import annotations

import datetime
import fcntl
import functools
import json
import os
import platform
import shutil
import socket
import subprocess
import warnings

import numpy as np

from ..io import atomic as _atomic
from ..io.packings import (FORMAT_VERSION, STORE_FORMAT_NAME, _kind_of, _text, dumps, open_for_reading, read_packing,
                  set_attrs, write_packing)
from .task import Task, canonical_json

__all__ = ["Store", "StoreWriter", "Record", "StoreLockedError", "TaskResult", "provenance",
           "source_commit"]

JOURNAL_SUFFIX = ".journal"
LOCK_SUFFIX = ".lock"
_RESERVED = {"spec_json", "kind", "source", "status", "message", "provenance_json", "complete", "key"}


class StoreLockedError(RuntimeError):
    """Another process is writing the store."""


# --------------------------------------------------------------------------------------------------
# Provenance
# --------------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def source_commit():
    """``git describe --always --dirty`` of the pyjam source tree, or None (e.g. an installed wheel)."""
    tree = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))    # .../pyjam
    top = os.path.dirname(tree)
    if not os.path.exists(os.path.join(top, ".git")):
        return None
    try:
        r = subprocess.run(["git", "-C", top, "describe", "--always", "--dirty", "--tags"],
                           capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() or None if r.returncode == 0 else None


def provenance() -> dict:
    """Where and with what a task runs: version, commit, host, interpreter, BLAS thread setting."""
    from .. import __version__
    return {"pyjam_version": __version__, "git_commit": source_commit(), "host": socket.gethostname(),
            "pid": os.getpid(), "python": platform.python_version(), "numpy": np.__version__,
            "openblas_num_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
            "omp_num_threads": os.environ.get("OMP_NUM_THREADS")}


class TaskResult:
    """A finished task as it travels from a worker to the store (spec, outcome, provenance)."""

    def __init__(self, spec, outcome, provenance):
        self.spec, self.outcome, self.provenance = spec, outcome, provenance

    @property
    def ok(self):
        return bool(self.outcome.ok) and not self.partial

    @property
    def partial(self):
        return bool(getattr(self.outcome, "partial", False))


# --------------------------------------------------------------------------------------------------
# Values: a dict of scalars / arrays / strings / nested dicts <-> an HDF5 group
# --------------------------------------------------------------------------------------------------
def _write_values(g, values, where="values"):
    """Arrays of numbers and bools become datasets, nested dicts groups, everything else one JSON attribute.

    (One attribute for all the scalars: an HDF5 attribute costs ~70 us to
    write, and a task's scalars are read together anyway.)
    """
    scalars = {}
    for k, v in values.items():
        if not isinstance(k, str) or not k or "/" in k:
            raise ValueError(f"{where}: keys must be non-empty strings without '/', got {k!r}")
        if isinstance(v, dict):
            _write_values(g.create_group(k), v, f"{where}[{k!r}]")
            continue
        if isinstance(v, (list, tuple)) or (isinstance(v, np.ndarray) and v.ndim >= 1):
            a = np.asarray(v)
            if a.ndim >= 1 and a.dtype.kind in "biuf":
                g.create_dataset(k, data=a)
                continue
        scalars[k] = v
    if scalars:
        set_attrs(g, {"json": dumps(scalars)})


def _read_values(g):
    import h5py
    out = json.loads(_text(g.attrs["json"])) if "json" in g.attrs else {}
    for k, item in g.items():
        out[k] = _read_values(item) if isinstance(item, h5py.Group) else item[()]
    return out


# --------------------------------------------------------------------------------------------------
# One task group
# --------------------------------------------------------------------------------------------------
def _write_task_group(g, spec, result, history=True):
    out = result.outcome
    _write_values(g.create_group("values"), out.values or {})
    pk = g.create_group("packings")
    for name, p in (out.packings or {}).items():
        write_packing(pk.create_group(name), p, history=history, scalars=False)
    status = "partial" if getattr(out, "partial", False) else ("ok" if out.ok else "failed")
    attrs = {"spec_json": canonical_json(spec), "kind": spec["kind"], "source": spec["source"] or "",
             "status": status, "message": str(out.message or "")}
    for k, v in spec["params"].items():
        if k not in _RESERVED and isinstance(v, (bool, int, float, str)):
            attrs[k] = v
    attrs["provenance_json"] = dumps(result.provenance)
    attrs["complete"] = True
    set_attrs(g, attrs)


class Record:
    """One stored task: its spec, status, values, provenance; packings on demand.

    Attributes
    ----------
    key, kind, params, source, status, message, values, provenance, packing_names
    """

    def __init__(self, key, group):
        self.key = key
        self._group = group
        a = group.attrs
        if not bool(a.get("complete", False)):
            raise ValueError("incomplete (interrupted write)")
        spec = json.loads(_text(a["spec_json"]))
        self.kind, self.params, self.source = spec["kind"], spec["params"], spec["source"]
        if Task(self.kind, self.params, self.source).key != key:
            raise ValueError("its parameters do not hash to its key")
        self.status = _text(a["status"])
        self.message = _text(a["message"])
        self.provenance = json.loads(_text(a["provenance_json"]))
        self.values = _read_values(group["values"])
        self.packing_names = sorted(group["packings"].keys())

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def partial(self) -> bool:
        """A chunked task's checkpoint (not finished)."""
        return self.status == "partial"

    def shear_run(self):
        """The :class:`pyjam.ShearRun` of a shear task (also of a partial one: the run so far)."""
        from .kinds import shear_run_of
        if self.kind != "shear":
            raise ValueError(f"task {self.key} is a {self.kind!r} task, not a shear task")
        return shear_run_of(self.values, {name: self.packing(name) for name in ("start", "final")})

    @property
    def task(self) -> Task:
        return Task(self.kind, self.params, self.source)

    def packing(self, name="packing"):
        """The stored packing ``name`` (the store must still be open)."""
        if name not in self.packing_names:
            raise ValueError(f"task {self.key} ({self.kind}) stored no packing {name!r}; it has "
                             f"{self.packing_names}")
        try:
            return read_packing(self._group["packings"][name])
        except ValueError as e:
            raise ValueError(f"task {self.key}: packing {name!r} is invalid: {e}") from None

    def __repr__(self):
        return f"Record({self.key}, {self.kind}, {self.status}, {self.params})"


# --------------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------------
def _is_store(path) -> bool:
    with open_for_reading(path) as f:
        return _kind_of(f, path) == "store"


class Store:
    """A read-only snapshot of a result store (never disturbs a running writer).

    Use as a context manager::

        with Store("run.h5") as s:
            for rec in s.records(kind="jam", status="ok"):
                print(rec.params["alpha"], rec.values["phi_J"])
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self._files = []
        self._groups = {}           # key -> h5py group (journal entries supersede the main file)
        self._bad = {}              # key -> reason
        self._open_snapshot()

    # the snapshot: journal entries first, then the main file (see the module docstring)
    def _open_snapshot(self):
        import h5py
        journal = {}
        jdir = self.path + JOURNAL_SUFFIX
        names = sorted(n for n in _listdir(jdir) if n.endswith(".h5") and not n.startswith("."))
        for name in names:
            try:
                f = h5py.File(os.path.join(jdir, name), "r", locking=False)
            except (FileNotFoundError, OSError):
                continue                       # merged meanwhile: it is in the main file opened below
            self._files.append(f)
            for key, g in f.get("tasks", {}).items():
                journal[key] = g
        try:
            if not os.path.exists(self.path) and not os.path.isdir(jdir):
                raise FileNotFoundError(2, "no such store", self.path)
            if os.path.exists(self.path):
                f = open_for_reading(self.path)
                self._files.append(f)
                if _kind_of(f, self.path) != "store":
                    raise ValueError(f"{self.path} is a pyjam packing file, not a result store")
                self._groups.update(f["tasks"].items())
        except BaseException:
            self.close()
            raise
        self._groups.update(journal)

    def close(self):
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
        return sorted(self._groups)

    def record(self, key) -> Record:
        """The stored task ``key`` (ValueError if absent or damaged)."""
        if key not in self._groups:
            raise ValueError(f"{self.path}: no task {key!r}")
        try:
            return Record(key, self._groups[key])
        except (KeyError, ValueError, TypeError, OSError, json.JSONDecodeError) as e:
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
                    out[key] = _text(g.attrs["status"])
            except (KeyError, OSError):
                pass
        return out

    def jam_packing_groups(self):
        """``(key, group)`` of the onset packings of successful jam tasks, by shape, alpha, N, seed."""
        rows = []
        for rec in self.records(kind="jam", status="ok"):
            if "packing" in rec.packing_names:
                p = rec.params
                rows.append(((p.get("shape"), p.get("alpha"), p.get("n"), p.get("seed"), rec.key),
                             rec.key, self._groups[rec.key]["packings"]["packing"]))
        rows.sort(key=lambda r: r[0])
        return [(k, g) for _, k, g in rows]

    def packings(self, kind="jam", name="packing", **params):
        """The packings ``name`` of the successful tasks of ``kind`` (with the given parameters)."""
        return [rec.packing(name) for rec in self.records(kind=kind, status="ok", **params)
                if name in rec.packing_names]

    def labels(self, rec) -> dict:
        """What a task is about, gathered along its chain of sources: the jam task's ``shape, alpha, n,
        seed`` and, for a task that starts from a one-rung ladder (a compression), its ``dphi``."""
        out, seen, r = {}, set(), rec
        chain = []
        while r is not None and r.key not in seen:
            seen.add(r.key)
            chain.append(r)
            src = (r.source or "").split("/")[0]
            try:
                r = self.record(src) if src else None
            except ValueError:
                r = None
        for r in reversed(chain):
            if r.kind == "jam":
                out.update({k: r.params.get(k) for k in ("shape", "alpha", "n", "seed")})
            elif r.kind == "ladder" and r is not rec and len(r.params.get("dphis", ())) == 1:
                out["dphi"] = r.params["dphis"][0]
        return out

    def select_packings(self, kind="jam", packing=None, task=None, shape=None, alpha=None, n=None, seeds=None):
        """Packings chosen from the store, as the frames ``pyjam export STORE`` writes.

        Parameters
        ----------
        kind : {"jam", "ladder", "shear"} or another task kind
            Which tasks (successful ones only): ``"jam"`` (default) their
            onset packings; ``"ladder"`` every stored rung (``rung_000``, ...,
            only ladders run with ``keep_packings``); ``"shear"`` the final
            state of each run.
        packing : str, optional
            Instead, this named packing of each selected task (e.g. ``"start"``
            of shear tasks, ``"rung_003"`` of ladders).
        task : str, optional
            One task by its key (any status). A shear task that kept snapshots
            (``snapshot_every``) gives its trajectory, one frame per snapshot
            with the step's record; any other task every packing it stored.
            ``kind`` and the filters are then ignored.
        shape, alpha, n, seeds
            Keep only tasks whose jam packing (at the start of their chain of
            sources) has this shape, aspect ratio, N, or a seed in ``seeds``.

        Returns
        -------
        (frames, labels): ``frames`` a list of ``(record or None, Packing)``
        for :func:`pyjam.save_gsd`; ``labels`` a list of one short text per
        frame. Ordered by shape, alpha, N, seed, dphi, then the task key and the
        packing name. ValueError if nothing matches.
        """
        if task is not None:
            rec = self.record(task)
            if rec.kind == "shear" and rec.values.get("snapshots"):
                run = rec.shear_run()
                frames = run.frames()
                return frames, [f"{task} step {int(k)}" for k in run.snapshots["step"]]
            names = rec.packing_names if packing is None else [packing]
            if not names:
                raise ValueError(f"{self.path}: task {task} ({rec.kind}, {rec.status}) stored no packing")
            return [(None, rec.packing(nm)) for nm in names], [f"{task}/{nm}" for nm in names]
        want_seeds = None if seeds is None else {int(x) for x in seeds}
        rows = []
        for rec in self.records(kind=kind, status="ok"):
            lab = self.labels(rec)
            if shape is not None and lab.get("shape") != shape:
                continue
            if alpha is not None and (lab.get("alpha") is None or float(lab["alpha"]) != float(alpha)):
                continue
            if n is not None and lab.get("n") != int(n):
                continue
            if want_seeds is not None and lab.get("seed") not in want_seeds:
                continue
            if packing is not None:
                names = [packing] if packing in rec.packing_names else []
            elif kind == "jam":
                names = [nm for nm in ("packing",) if nm in rec.packing_names]
            elif kind == "shear":
                names = [nm for nm in ("final",) if nm in rec.packing_names]
            elif kind == "ladder":
                names = [nm for nm in rec.packing_names if nm.startswith("rung_")]
            else:
                names = list(rec.packing_names)
            order = (str(lab.get("shape", "")), float(lab.get("alpha") or 0.0), int(lab.get("n") or 0),
                     int(lab.get("seed") if lab.get("seed") is not None else -1), float(lab.get("dphi", 0.0)), rec.key)
            text = " ".join(f"{k}={lab[k]:g}" if isinstance(lab[k], float) else f"{k}={lab[k]}"
                            for k in ("shape", "alpha", "n", "seed", "dphi") if lab.get(k) is not None)
            rows += [(order, nm, rec, f"{kind} {text} {nm}".strip()) for nm in names]
        if not rows:
            what = {k: v for k, v in (("shape", shape), ("alpha", alpha), ("n", n), ("seeds", seeds),
                                      ("packing", packing)) if v is not None}
            raise ValueError(f"{self.path}: no stored packing of a successful {kind!r} task"
                             + (f" with {what}" if what else ""))
        rows.sort(key=lambda r: (r[0], r[1]))
        return [(None, rec.packing(nm)) for _, nm, rec, _ in rows], [t for *_, t in rows]


def _listdir(d):
    try:
        return os.listdir(d)
    except (FileNotFoundError, NotADirectoryError):
        return []


# --------------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------------
def _acquire_lock(path):
    lockpath = path + LOCK_SUFFIX
    while True:
        fd = os.open(lockpath, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.read(fd, 512).decode(errors="replace").strip() or "unknown process"
            finally:
                os.close(fd)
            raise StoreLockedError(f"{path} is being written by another process ({holder}); only one writer "
                                   "at a time: wait for it to finish (readers such as `pyjam info` are fine)"
                                   ) from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(lockpath))
        except FileNotFoundError:
            same = False
        if not same:                       # the previous holder unlinked it while we waited: retry
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        stamp = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()} since {stamp}\n".encode())
        return fd


def _release_lock(path, fd):
    try:
        os.unlink(path + LOCK_SUFFIX)
    except OSError:
        pass
    os.close(fd)


def _write_store_header(f, command=None, journal=False):
    from .. import __version__
    f.attrs["format"] = STORE_FORMAT_NAME
    f.attrs["format_version"] = FORMAT_VERSION
    if journal:                       # a journal entry: only its task group is merged
        f.create_group("tasks")
        return
    f.attrs["pyjam_version"] = __version__
    f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    if command:
        f.attrs["command"] = command
    f.require_group("tasks")


class StoreWriter:
    """The single writer of a store (held by the process that runs the executor).

    Parameters
    ----------
    path : str or os.PathLike
        The store. Created if missing; an existing store is resumed; an
        existing file that is not a store is refused (never overwritten).
    fresh : bool
        Discard an existing store and start afresh.
    merge_every : int
        Merge the journal into the main file after this many new results.
    command : str, optional
        Recorded as the store's ``command`` attribute when it is created.

    Raises
    ------
    ValueError
        Bad path, or an existing non-store file.
    StoreLockedError
        Another process is writing the store.
    """

    def __init__(self, path, *, fresh=False, merge_every=200, history=False, command=None):
        self.path = _atomic.check_writable_target(os.fspath(path), "store")
        self.journal = self.path + JOURNAL_SUFFIX
        self.merge_every = int(merge_every)
        self.history = bool(history)
        if os.path.exists(self.path):
            try:
                is_store, why = _is_store(self.path), ""
            except ValueError as e:
                is_store, why = False, f": {e}"
            if not is_store:
                raise ValueError(f"{self.path} exists and is not a pyjam result store; refusing to overwrite it "
                                 f"(choose another output path, or remove the file yourself){why}")
        self._lock = _acquire_lock(self.path)
        try:
            if fresh:
                for name in _listdir(self.journal):
                    os.unlink(os.path.join(self.journal, name))
                if os.path.exists(self.path):
                    os.unlink(self.path)
            os.makedirs(self.journal, exist_ok=True)
            _atomic.remove_stale_temporaries(self.path)
            for name in _listdir(self.journal):      # temporaries of a crashed writer (we hold the lock)
                if name.startswith("."):
                    os.unlink(os.path.join(self.journal, name))
            if not os.path.exists(self.path):
                self._create(command)
            self.merge()
            with Store(self.path) as s:
                self._status = s.status()
        except BaseException:
            _release_lock(self.path, self._lock)
            self._lock = None
            raise
        self._pending = []

    def _create(self, command):
        import h5py
        tmp = _atomic.temporary_path(self.path)
        try:
            with h5py.File(tmp, "w") as f:
                _write_store_header(f, command)
            _atomic.replace(tmp, self.path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    # ---- queries
    def status(self, key):
        """"ok", "failed", "partial" (a chunked task's checkpoint) or None (not stored)."""
        return self._status.get(key)

    def counts(self) -> dict:
        out = {"ok": 0, "failed": 0, "partial": 0}
        for s in self._status.values():
            out[s] = out.get(s, 0) + 1
        return out

    def _read(self, key, fn):
        """``fn(Record)`` of the stored task ``key`` (its journal entry, else the main file)."""
        import h5py
        jpath = os.path.join(self.journal, key + ".h5")
        for path in (jpath, self.path):
            try:
                f = h5py.File(path, "r", locking=False)
            except (FileNotFoundError, OSError):
                continue
            with f:
                if key in f["tasks"]:
                    return fn(Record(key, f["tasks"][key]))
        raise ValueError(f"{self.path}: no task {key!r} to start from")

    def packing(self, key, name="packing"):
        """Read the packing ``name`` of the stored task ``key`` (its journal entry or the main file)."""
        def read(rec):
            if rec.status != "ok":
                raise ValueError(f"{self.path}: source task {key} " + ("failed" if rec.status == "failed" else
                                                                       "is not finished") + f": {rec.message}")
            return rec.packing(name)
        return self._read(key, read)

    def checkpoint(self, key) -> dict:
        """``{"values", "packings"}`` of the stored partial result of task ``key`` (a chunked task's checkpoint)."""
        def read(rec):
            if rec.status != "partial":
                raise ValueError(f"{self.path}: task {key} is {rec.status!r}, not a checkpoint")
            return {"values": rec.values, "packings": {n: rec.packing(n) for n in rec.packing_names}}
        return self._read(key, read)

    # ---- writing
    def write(self, result: TaskResult) -> str:
        """Store one finished task (atomically, in the journal); returns its key."""
        import h5py
        spec = result.spec
        key = Task(spec["kind"], spec["params"], spec["source"]).key
        final = os.path.join(self.journal, key + ".h5")
        tmp = os.path.join(self.journal, f".{key}.{os.getpid()}.part")
        try:
            with h5py.File(tmp, "w") as f:
                _write_store_header(f, journal=True)
                _write_task_group(f["tasks"].create_group(key), spec, result, self.history)
            os.replace(tmp, final)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        self._status[key] = "partial" if result.partial else ("ok" if result.ok else "failed")
        self._pending.append(key)
        if len(self._pending) >= self.merge_every:
            self.merge()
        return key

    def merge(self):
        """Fold the journal into the main file (copy, add, rename over, delete merged entries)."""
        import h5py
        names = sorted(n for n in _listdir(self.journal) if n.endswith(".h5") and not n.startswith("."))
        if not names:
            self._pending = []
            return 0
        tmp = _atomic.temporary_path(self.path)
        merged = []
        try:
            shutil.copyfile(self.path, tmp)
            with h5py.File(tmp, "a") as dst:
                tasks = dst["tasks"]
                for name in names:
                    src_path = os.path.join(self.journal, name)
                    try:
                        with h5py.File(src_path, "r") as src:
                            for key, g in src["tasks"].items():
                                if not bool(g.attrs.get("complete", False)):
                                    continue
                                if key in tasks:
                                    del tasks[key]            # a retried task supersedes the old record
                                src.copy(g, tasks, name=key)
                    except (OSError, KeyError) as e:         # cannot happen by construction; never lose data
                        warnings.warn(f"journal entry {src_path} unreadable, left in place: {e}", RuntimeWarning,
                                      stacklevel=2)
                        continue
                    merged.append(src_path)
            _atomic.replace(tmp, self.path, fsync=True)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for p in merged:
            os.unlink(p)
        self._pending = []
        return len(merged)

    def close(self):
        if self._lock is None:
            return
        try:
            self.merge()
            try:
                os.rmdir(self.journal)
            except OSError:
                pass
        finally:
            _release_lock(self.path, self._lock)
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
