"""The result store: one HDF5 file of task results, safe against kills, resumable.

This module is the store's logic (the single writer's lock, the journal, the
merge, queries); what the files hold and how a reader sees them is
:mod:`pyjam.io.store_format`, and every file is written through
:mod:`pyjam.io.atomic`. Layout on disk (schema: docs/file-format.md, "Result stores")::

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
import errno
import fcntl
import functools
import os
import platform
import shutil
import socket
import subprocess
import warnings

import numpy as np

from ..io import atomic
from ..io.files import HDF5_ERRORS, STORE, describe, file_kind, open_for_reading
from ..io.store_format import (JOURNAL_SUFFIX, LOCK_SUFFIX, StoreSnapshot, TaskGroup, create_store,
                               journal_entries, write_journal_entry)
from .task import Task, canonical_json

__all__ = ["Store", "StoreWriter", "Record", "StoreLockedError", "StoreWriteError", "TaskResult", "provenance",
           "source_commit"]


class StoreLockedError(RuntimeError):
    """Another writer (another process, or another StoreWriter of this one) holds the store."""


class StoreWriteError(OSError):
    """Writing the store failed (e.g. the disk is full); what was stored before is intact (the message says where)."""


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
        """The task finished successfully (not a failure, not a partial checkpoint)."""
        return bool(self.outcome.ok) and not self.partial

    @property
    def partial(self):
        """The outcome is a checkpoint of a resumable task, not its end."""
        return bool(getattr(self.outcome, "partial", False))


# --------------------------------------------------------------------------------------------------
# Reading (the on-disk encoding and the snapshot rule are pyjam.io.store_format's)
# --------------------------------------------------------------------------------------------------
class Record(TaskGroup):
    """One stored task: its spec, status, values, provenance; packings on demand.

    Attributes
    ----------
    key, kind, params, source, status, message, values, provenance, packing_names
    """

    def shear_run(self):
        """The :class:`pyjam.ShearRun` of a shear task (also of a partial one: the run so far)."""
        from .kinds import shear_run_of
        if self.kind != "shear":
            raise ValueError(f"task {self.key} is a {self.kind!r} task, not a shear task")
        return shear_run_of(self.values, {name: self.packing(name) for name in ("start", "final")})

    @property
    def task(self) -> Task:
        """The :class:`Task` that made this record (kind, params, source)."""
        return Task(self.kind, self.params, self.source)


class Store(StoreSnapshot):
    """A read-only snapshot of a result store (never disturbs a running writer).

    Use as a context manager::

        with Store("run.h5") as s:
            for rec in s.records(kind="jam", status="ok"):
                print(rec.params["alpha"], rec.values["phi_J"])

    The snapshot rule, :meth:`record`, :meth:`records`, :meth:`status` and
    :attr:`damaged` are :class:`pyjam.io.store_format.StoreSnapshot`'s; a record
    is a :class:`Record`.
    """

    group_type = Record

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
            if holder.startswith(f"pid {os.getpid()} on {socket.gethostname()} "):
                raise StoreLockedError(f"{path} is already held by this process ({holder}): another StoreWriter of "
                                       "it is open; close that one first (only one writer at a time)") from None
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


def _write_failed(path, doing, e, keep):
    """The StoreWriteError for a failed write: what failed, and that nothing stored before is lost."""
    why = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
    full = " (the disk is full?)" if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT,
                                                                           errno.EFBIG) else ""
    err = StoreWriteError(f"cannot {doing} {path}: {why}{full}. Nothing is lost: {keep}; free space and rerun "
                          "the same command to resume")
    err.errno = getattr(e, "errno", None) or errno.EIO
    return err


class StoreWriter:
    """The single writer of a store (held by the process that runs the executor).

    Parameters
    ----------
    path : str or os.PathLike
        The store. Created if missing; an existing store is resumed; an
        existing file that is not a store is refused (never overwritten). A
        symlink is followed: the real file is locked and written (the link
        stays a link).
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
        Another writer holds the store.
    StoreWriteError
        Writing failed (e.g. the disk is full); what was stored is intact.
    """

    def __init__(self, path, *, fresh=False, merge_every=200, history=False, command=None):
        self.path = atomic.check_writable_target(os.fspath(path), "store")      # symlinks resolved
        self.journal = self.path + JOURNAL_SUFFIX
        self.merge_every = int(merge_every)
        self.history = bool(history)
        self._lock = None
        if os.path.exists(self.path) and os.path.getsize(self.path) > 0:
            try:
                is_store, why = file_kind(self.path) == STORE, f": it is {describe(self.path)}"
            except ValueError as e:
                is_store, why = False, f": {e}"
            if not is_store:
                raise ValueError(f"{self.path} exists and is not a pyjam result store; refusing to overwrite it "
                                 f"(choose another output path, or remove the file yourself){why}")
        self._lock = _acquire_lock(self.path)
        try:
            if fresh:
                for name in os.listdir(self.journal) if os.path.isdir(self.journal) else ():
                    os.unlink(os.path.join(self.journal, name))
                if os.path.exists(self.path):
                    os.unlink(self.path)
            os.makedirs(self.journal, exist_ok=True)
            atomic.remove_stale_temporaries(self.path)
            for name in os.listdir(self.journal):     # temporaries of a crashed writer (we hold the lock)
                if name.startswith("."):
                    os.unlink(os.path.join(self.journal, name))
            if not os.path.exists(self.path) or os.path.getsize(self.path) == 0:
                try:
                    create_store(self.path, command)
                except (OSError, RuntimeError) as e:
                    raise _write_failed(self.path, "create the store", e, "nothing was stored yet") from None
            self.merge()
            with Store(self.path) as s:
                self._status = s.status()
        except BaseException:
            _release_lock(self.path, self._lock)
            self._lock = None
            raise
        self._pending = []

    # ---- queries
    def status(self, key):
        """"ok", "failed", "partial" (a chunked task's checkpoint) or None (not stored)."""
        return self._status.get(key)

    def counts(self) -> dict:
        """Stored tasks by status: ``{"ok": n, "failed": n, "partial": n}``."""
        out = {"ok": 0, "failed": 0, "partial": 0}
        for s in self._status.values():
            out[s] = out.get(s, 0) + 1
        return out

    def _read(self, key, fn):
        """``fn(Record)`` of the stored task ``key`` (its journal entry, else the main file)."""
        jpath = os.path.join(self.journal, key + ".h5")
        for path in (jpath, self.path):
            try:
                f = open_for_reading(path)
            except (FileNotFoundError, ValueError):
                continue
            with f:
                try:
                    g = f["tasks"][key] if key in f["tasks"] else None
                except HDF5_ERRORS as e:
                    raise ValueError(f"{path}: task group {key!r} is unreadable (HDF5: {e})") from None
                if g is not None:
                    try:
                        rec = Record(key, g)
                    except ValueError as e:
                        raise ValueError(f"{path}: task group {key!r} is damaged: {e}") from None
                    return fn(rec)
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
        """Store one finished task (atomically, as a journal entry); returns its key."""
        spec = result.spec
        task = Task(spec["kind"], spec["params"], spec["source"])
        key = task.key
        out = result.outcome
        status = "partial" if result.partial else ("ok" if out.ok else "failed")
        try:
            write_journal_entry(self.journal, key, spec_json=canonical_json(task.spec()), spec=task.spec(),
                                status=status, message=out.message, values=out.values, packings=out.packings,
                                provenance=result.provenance, history=self.history)
        except (OSError, RuntimeError) as e:
            raise _write_failed(self.path, f"store the result of task {key} in", e,
                                f"the tasks stored before are in {self.path} and {self.journal}/; this one is "
                                "run again") from None
        self._status[key] = status
        self._pending.append(key)
        if len(self._pending) >= self.merge_every:
            self.merge()
        return key

    def merge(self):
        """Fold the journal into the main file (copy, add, rename over, delete merged entries).

        A failure (e.g. a full disk) raises :class:`StoreWriteError` and leaves
        the main file and the journal as they were (nothing is lost).
        """
        import h5py
        names = journal_entries(self.journal)
        if not names:
            self._pending = []
            return 0
        merged = []
        try:
            with atomic.replacing(self.path, fsync=True) as tmp:
                shutil.copyfile(self.path, tmp)
                with h5py.File(tmp, "a") as dst:
                    tasks = dst["tasks"]
                    for name in names:
                        src_path = os.path.join(self.journal, name)
                        try:
                            with open_for_reading(src_path) as src:
                                for key, g in src["tasks"].items():
                                    if not bool(g.attrs.get("complete", False)):
                                        continue
                                    if key in tasks:
                                        del tasks[key]            # a retried task supersedes the old record
                                    src.copy(g, tasks, name=key)
                        except (ValueError, KeyError, RuntimeError) as e:   # cannot happen by construction
                            warnings.warn(f"journal entry {src_path} unreadable, left in place: {e}",
                                          RuntimeWarning, stacklevel=2)
                            continue
                        merged.append(src_path)
        except (OSError, RuntimeError) as e:
            raise _write_failed(self.path, "merge the journal into", e,
                                f"{self.path} is unchanged and the {len(names)} new result(s) stay in "
                                f"{self.journal}/ (readers see them there; the next writer merges them)") from None
        for p in merged:
            os.unlink(p)
        self._pending = []
        return len(merged)

    def close(self):
        """Merge the journal into the store and release the writer's lock (again: nothing)."""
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
