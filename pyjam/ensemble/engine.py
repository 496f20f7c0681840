"""Run a list of tasks on an executor into a store: the ensemble engine.

:func:`run` skips the tasks the store already holds (failed ones too unless
``retry_failed``), submits the rest to the executor (a bounded number in
flight, so memory stays bounded), and writes each result to the store as it
arrives. A task whose ``source`` is another task of the same run waits for
it. A worker that raises or dies produces a stored failure, not a lost task.

Chunked tasks: a resumable kind (e.g. ``shear``) returns a *partial* outcome
after each chunk of its work; the engine stores it at once as the task's
checkpoint (status ``"partial"``, superseding the previous one) and submits
the task again with that checkpoint, until the kind returns a final outcome.
A run that is killed resumes each such task from its last stored chunk, and
since a chunk is a deterministic function of the checkpoint it starts from,
the final result equals that of an uninterrupted run.

:func:`execute` is what runs on a worker: the task's kind function wrapped
with timing, captured warnings, exception capture and provenance.
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import datetime
import os
import signal
import threading
import time
import traceback
import warnings

from ..io import encode_packing
from .executors import DASK_WORKER_TIMEOUT, ExecutorError, make_executor
from .kinds import Outcome, get_kind, resolve_params
from .store import StoreWriter, TaskResult, provenance
from .task import Task

__all__ = ["run", "execute", "RunSummary"]

_DETAIL_INTERVAL = 1.0         # seconds between two progress lines of one task


def execute(run_fn, spec, source, history=True, checkpoint=None, resumable=False, *, report=None):
    """Run one task (on a worker) and return its :class:`~pyjam.ensemble.store.TaskResult`.

    ``resumable``: call ``run_fn(params, source, report, checkpoint)`` (a
    resumable kind; ``checkpoint`` is None or the task's last partial outcome
    as ``{"values", "packings"}``). ``report``: the progress channel the
    executor passes, ``report(key, text)`` (None: progress lines are dropped);
    the kind sees ``report(text)``, at most one line per second.

    The packings of the outcome are encoded here (:func:`pyjam.io.encode_packing`,
    with or without the protocol ``history``), so that the JSON encoding of
    their records happens on the workers, not in the one process that writes.
    """
    key = Task(spec["kind"], spec["params"], spec["source"]).key
    last = [0.0]

    def detail(text):
        now = time.monotonic()
        if now - last[0] < _DETAIL_INTERVAL:
            return
        last[0] = now
        if report is not None:
            report(key, text)

    started = datetime.datetime.now(datetime.timezone.utc).isoformat()
    t0 = time.perf_counter()
    tb = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = (run_fn(spec["params"], source, detail, checkpoint) if resumable
                   else run_fn(spec["params"], source, detail))
            if not isinstance(out, Outcome):
                raise TypeError(f"task kind {spec['kind']!r} returned {type(out).__name__}, not an Outcome")
        except Exception as e:  # noqa: BLE001 - a failed task is recorded, never lost
            tb = traceback.format_exc()
            out = Outcome(ok=False, message=f"{type(e).__name__}: {e}")
    t_task = time.perf_counter() - t0
    try:
        out = dataclasses.replace(out, packings={name: encode_packing(p, history=history, scalars=False)
                                                 for name, p in (out.packings or {}).items()})
    except Exception as e:  # noqa: BLE001 - e.g. a user function returning something odd
        tb = traceback.format_exc()
        out = Outcome(ok=False, message=f"cannot encode the packings of the result: {type(e).__name__}: {e}")
    t_encode = time.perf_counter() - t0 - t_task
    prov = provenance()
    prov.update({"started": started, "wall_time": t_task, "encode_time": t_encode,
                 "evaluations": out.evaluations,
                 "warnings": sorted({f"{w.category.__name__}: {w.message}" for w in caught})[:20]})
    if tb is not None:
        prov["traceback"] = tb
    return TaskResult(spec, out, prov)


def _worker_failure(spec, exc):
    prov = provenance()
    prov.update({"started": None, "wall_time": None, "evaluations": None, "warnings": [],
                 "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))})
    msg = f"worker failure ({type(exc).__name__}: {exc})"
    return TaskResult(spec, Outcome(ok=False, message=msg), prov)


@dataclasses.dataclass
class RunSummary:
    """What :func:`run` did.

    Attributes
    ----------
    total : int
        Distinct tasks asked for.
    skipped : int
        Already in the store (not run again).
    done, failed : int
        Run now: stored as ok / as failures.
    chunks : int
        Partial results (checkpoints of chunked tasks) stored on the way.
    blocked : list of str
        Keys not run because their source is missing from the store or failed.
    wall_time : float
        Seconds.
    interrupted : bool
    """
    total: int = 0
    skipped: int = 0
    done: int = 0
    failed: int = 0
    chunks: int = 0
    blocked: list = dataclasses.field(default_factory=list)
    wall_time: float = 0.0
    interrupted: bool = False


class _NullProgress:
    def start(self, total, already):
        pass

    def detail(self, task, text):
        pass

    def task_done(self, task, result):
        pass

    def close(self, summary):
        pass


def run(tasks, store, *, executor=None, workers=None, retry_failed=False, fresh=False, progress=None,
        history=False, max_in_flight=None, command=None, merge_every=200, worker_timeout=DASK_WORKER_TIMEOUT):
    """Run ``tasks`` into ``store`` and return a :class:`RunSummary`.

    Parameters
    ----------
    tasks : iterable of Task
    store : str, os.PathLike or StoreWriter
        The result store (created if missing, resumed if it exists).
    executor : None, "processes", "serial", "dask", "local", address, dask Client or executor
        Where tasks run (default: local processes, ``workers`` of them).
    workers : int, optional
        Worker processes (default: usable cores).
    retry_failed : bool
        Run again the tasks stored as failures.
    fresh : bool
        Discard an existing store first.
    progress : object, optional
        Receives ``start(total, already)``, ``detail(task, text)``,
        ``task_done(task, result)``, ``close(summary)``
        (:class:`pyjam.ensemble.progress.Progress` for a terminal).
    history : bool
        Keep the jam protocol's per-step history in stored packings (off by
        default: it is ~150 kB per packing, 10x the rest, and its JSON
        encoding costs a few % of an N = 120 disk jam).
    max_in_flight : int, optional
        Tasks submitted at once (default 2 x workers).
    worker_timeout : float or None
        A Dask executor made here (``"local"``, an address, a Client) gives up with
        :class:`~pyjam.ensemble.executors.ExecutorError` once its cluster has had no worker
        for this many seconds (default 600; None: wait forever, e.g. for queued SLURM jobs).
        Meanwhile the running tasks' progress says it is waiting.

    Every task's parameters are checked by its kind's resolver before anything runs (a bad
    value raises ValueError naming the task). A store this call creates is removed again if
    the run stops before anything was written (e.g. an unreachable Dask scheduler).
    """
    t_start = time.perf_counter()
    tasks = _distinct(tasks)
    progress = progress or _NullProgress()
    summary = RunSummary(total=len(tasks))
    own_writer = not isinstance(store, StoreWriter)
    # validate everything before any computing starts (a bad kind or parameter, a bad path, a locked store)
    _check_tasks(tasks)
    created = own_writer and (fresh or not os.path.exists(os.fspath(store)))
    writer = StoreWriter(store, fresh=fresh, history=history, command=command, merge_every=merge_every) \
        if own_writer else store
    wrote = aborted = False
    ex = None
    ctrl_c = _CtrlC()
    try:
        ctrl_c.install()
        todo = []
        for t in tasks:
            st = writer.status(t.key)             # "partial": a chunked task continues from its checkpoint
            if st == "ok" or (st == "failed" and not retry_failed):
                summary.skipped += 1
            else:
                todo.append(t)
        keys_todo = {t.key for t in todo}
        ready, waiting = [], {}
        for t in todo:
            kind = get_kind(t.kind)
            if kind.needs_source and t.source is None:
                raise ValueError(f"task kind {t.kind!r} needs a source packing (Task(..., source=KEY))")
            src = source_key(t.source)
            if src is None or writer.status(src) == "ok":
                ready.append(t)
            elif src in keys_todo:
                waiting.setdefault(src, []).append(t)
            else:
                summary.blocked.append(t.key)
        progress.start(summary.total, summary.skipped)
        ctrl_c.check()
        if not ready and not waiting:
            return summary
        by_key = {t.key: t for t in todo}

        def report(key, text):                  # the progress channel of the running tasks
            if key in by_key:
                progress.detail(by_key[key], text)

        ex = make_executor(executor, workers=workers, report=report, worker_timeout=worker_timeout)
        ctrl_c.raise_now = ex.name == "serial"
        limit = max_in_flight or 2 * ex.workers
        in_flight = {}
        results_from_pool = 0
        ready.reverse()                     # pop() from the end keeps the caller's order
        while ready or in_flight:
            while ready and len(in_flight) < limit:
                t = ready.pop()
                kind = get_kind(t.kind)
                src = writer.packing(*_split_source(t.source)) if t.source is not None else None
                ckpt = writer.checkpoint(t.key) if kind.resumable and writer.status(t.key) == "partial" else None
                args = (execute, kind.run, t.spec(), src, history, ckpt, kind.resumable)
                try:
                    fut = ex.submit(*args)
                except concurrent.futures.BrokenExecutor:
                    # a worker died (its tasks in flight are stored as failures): start a fresh pool
                    ex.close(cancel=True)
                    ex = make_executor(executor, workers=workers, report=report, worker_timeout=worker_timeout)
                    results_from_pool = 0
                    fut = ex.submit(*args)
                in_flight[fut] = t
            fut = ex.next_done(timeout=0.5)
            ctrl_c.check()
            notice = ex.poll() if hasattr(ex, "poll") else None
            if notice:
                for t in in_flight.values():
                    progress.detail(t, notice)
            if fut is None:
                continue
            t = in_flight.pop(fut)
            try:
                res = fut.result()
                results_from_pool += 1
            except concurrent.futures.BrokenExecutor as e:
                if results_from_pool == 0:
                    # the workers die before finishing anything: the environment, not a task (say so, store nothing)
                    raise ExecutorError(f"the worker processes died before finishing any task ({e}); tasks in flight: "
                                       + ", ".join(x.label() for x in [t, *in_flight.values()])
                                       + " (run with executor='serial' / --serial to see the error; a script that "
                                         "runs workers must call pyjam.ensemble.run under "
                                         "`if __name__ == \"__main__\":`, since every worker re-imports it)") from None
                res = _worker_failure(t.spec(), e)
            except Exception as e:  # noqa: BLE001 - an unpicklable result, a lost Dask worker: a stored failure
                res = _worker_failure(t.spec(), e)
            writer.write(res)
            wrote = True
            if res.partial:                 # a chunk of a resumable task: stored; continue it next
                summary.chunks += 1
                progress.detail(t, f"checkpoint stored: {res.outcome.message}")
                ready.append(t)
                continue
            if res.ok:
                summary.done += 1
                for dep in reversed(waiting.pop(t.key, [])):
                    ready.append(dep)
            else:
                summary.failed += 1
                summary.blocked += [d.key for d in waiting.pop(t.key, [])]
            progress.task_done(t, res)
        for deps in waiting.values():
            summary.blocked += [d.key for d in deps]
    except BaseException as e:             # Ctrl-C, or the store failed (disk full): stop the workers now
        aborted = True
        summary.interrupted = isinstance(e, KeyboardInterrupt)
        if ex is not None:
            ex.close(cancel=True)
            ex = None
        raise
    finally:
        ctrl_c.restore()
        if ex is not None:
            ex.close()
        if own_writer:
            writer.close()
            if created and not wrote and aborted:
                _discard_empty(writer.path)   # e.g. the Dask scheduler was unreachable: leave no empty store
        summary.wall_time = time.perf_counter() - t_start
        progress.close(summary)
    return summary


def _check_tasks(tasks):
    """Every task's kind is registered and its parameters pass the kind's resolver (ValueError naming the task).

    Tasks of equal kind and parameters are checked once (e.g. the ladders of many sources).
    """
    from .task import canonical_json
    seen = set()
    for t in tasks:
        kind = get_kind(t.kind)
        if kind.resolve is None:
            continue
        text = canonical_json([t.kind, t.params])
        if text in seen:
            continue
        seen.add(text)
        try:
            resolve_params(t.kind, t.params)
        except ValueError as e:
            raise ValueError(f"task {t.label()}: {e}") from None


def _discard_empty(path):
    """Remove a store this run created and wrote nothing into (it holds no task)."""
    from .store import Store
    try:
        with Store(path) as s:
            empty = len(s) == 0
        if empty:
            os.unlink(path)
    except (OSError, ValueError):
        pass


class _CtrlC:
    """Ctrl-C that cannot be lost.

    Python raises KeyboardInterrupt wherever the main thread happens to be; if that is a
    ``__del__`` or a weakref callback (h5py and numpy run some while the loop works), the
    exception is printed as "Exception ignored" and swallowed, and the run would go on to
    the end and exit 0 (reproduced by a test; seen in CI inside a weakref callback of h5py).
    While a run is in progress the SIGINT handler records the signal, and the run loop
    re-raises it at its next turn (at most 0.5 s later). While worker processes (or Dask)
    run the tasks the handler only records it: the main thread just waits and writes, and
    the interrupt surfaces at one known point, without "Exception ignored" noise from
    wherever the signal landed. With the serial executor (tasks in this thread) it also
    raises at once, so that a long task stops promptly. Installed only in the main thread
    and only over Python's default handler (a user's own handler, Jupyter's, Dask's are
    left alone).
    """

    def __init__(self):
        self.seen = False
        self.raise_now = True        # False while worker processes run the tasks: the loop raises at its turn
        self._previous = None

    def _handler(self, signum, frame):
        self.seen = True
        if self.raise_now:
            raise KeyboardInterrupt

    def install(self):
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._handler)

    def check(self):
        if self.seen:
            raise KeyboardInterrupt

    def restore(self):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


def _distinct(tasks):
    seen, out = set(), []
    for t in tasks:
        if not isinstance(t, Task):
            raise ValueError(f"tasks must be Task objects, got {type(t).__name__}")
        if t.key not in seen:
            seen.add(t.key)
            out.append(t)
    return out


def _split_source(source):
    key, _, name = source.partition("/")
    return key, name or "packing"


def source_key(source):
    """The task key of a ``source`` ("KEY" or "KEY/packing_name"), or None."""
    return None if source is None else _split_source(source)[0]
