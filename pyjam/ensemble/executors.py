"""Where tasks run: in-process, local worker processes, or a Dask cluster.

Every executor offers the same three operations to the engine:
``submit(fn, *args) -> future``, ``next_done(timeout) -> future or None`` and
``close(cancel)``. Workers run with one BLAS / OpenMP thread
(``OPENBLAS_NUM_THREADS = OMP_NUM_THREADS = MKL_NUM_THREADS = 1``, set before
the worker starts: a multi-threaded BLAS may sum in a different order, and
``k`` workers on ``k`` cores want one thread each) and ignore Ctrl-C (the
process that holds the store handles it and stops them).

- :class:`SerialExecutor`: in the calling process (debugging, tests).
- :class:`ProcessExecutor`: ``concurrent.futures.ProcessPoolExecutor``
  with the ``spawn`` start method (fresh interpreters: no state inherited
  from the parent). Default workers = usable cores.
- :class:`DaskExecutor`: a ``dask.distributed.Client`` (a ``LocalCluster``
  or a scheduler address; the optional extra ``pyjam[dask]``).
"""
from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import queue
import signal

__all__ = ["SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor", "default_workers",
           "THREAD_ENV"]

#: Environment every worker starts with.
THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def default_workers() -> int:
    """Cores this process may use (``os.sched_getaffinity`` where available)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class _Callbacks:
    """Futures report completion into a queue; the engine takes them one at a time."""

    def __init__(self):
        self._done = queue.Queue()

    def _track(self, fut):
        fut.add_done_callback(self._done.put)
        return fut

    def next_done(self, timeout=None):
        try:
            return self._done.get(timeout=timeout)
        except queue.Empty:
            return None


class SerialExecutor(_Callbacks):
    """Run each task at submission, in this process."""

    name = "serial"
    workers = 1

    def submit(self, fn, *args):
        """Run ``fn(*args)`` now; return a finished future."""
        fut = concurrent.futures.Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as e:  # noqa: BLE001 - delivered through the future like the others
            fut.set_exception(e)
        return self._track(fut)

    def close(self, cancel=False):
        """Nothing to release."""
        pass


def _die_with_parent(parent):
    """End this worker when the process that holds the store dies (e.g. ``kill -9``).

    Without this the pool's workers outlive a killed parent forever (they
    hold both ends of the task queue, so they never see it close). Linux: the
    kernel sends SIGKILL (``PR_SET_PDEATHSIG``); elsewhere, and as a backstop,
    a thread polls the parent pid once a second.
    """
    import threading
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)           # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:                           # died before prctl took effect
        os._exit(1)

    def watch():
        import time
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)
    threading.Thread(target=watch, name="pyjam-parent-watch", daemon=True).start()


def _worker_init(detail_queue, parent):
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the parent's to handle
    _die_with_parent(parent)
    for k, v in THREAD_ENV.items():
        os.environ[k] = v
    from . import engine
    engine._DETAIL_QUEUE = detail_queue


def _main_is_importable() -> bool:
    """Whether a spawned worker can re-import ``__main__`` (not so for a script read from stdin)."""
    import sys
    main = sys.modules.get("__main__")
    if getattr(getattr(main, "__spec__", None), "name", None):
        return True
    path = getattr(main, "__file__", None)
    return path is None or os.path.isfile(path)


class ProcessExecutor(_Callbacks):
    """Local worker processes (``concurrent.futures.ProcessPoolExecutor``, spawn).

    (``fork`` when ``__main__`` cannot be re-imported by a spawned worker:
    a script read from stdin.)

    Parameters
    ----------
    workers : int, optional
        Number of worker processes (default :func:`default_workers`).
    """

    name = "processes"

    def __init__(self, workers=None):
        super().__init__()
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers!r}")
        ctx = multiprocessing.get_context("spawn" if _main_is_importable() else "fork")
        self.detail_queue = ctx.Queue()
        # spawned workers inherit os.environ at start (they start on demand): set it for the pool's life
        self._saved_env = {k: os.environ.get(k) for k in THREAD_ENV}
        os.environ.update(THREAD_ENV)
        self._pool = concurrent.futures.ProcessPoolExecutor(self.workers, mp_context=ctx,
                                                            initializer=_worker_init,
                                                            initargs=(self.detail_queue, os.getpid()))

    def submit(self, fn, *args):
        """Submit ``fn(*args)`` to the process pool; return its future."""
        return self._track(self._pool.submit(fn, *args))

    def details(self):
        """Progress lines sent by running tasks since the last call: [(key, text)]."""
        out = []
        while True:
            try:
                out.append(self.detail_queue.get_nowait())
            except (queue.Empty, OSError, ValueError):
                return out

    def close(self, cancel=False):
        """Shut the pool down; ``cancel=True`` also terminates the running tasks."""
        if cancel:
            procs = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:                 # stop the running tasks now, not when they finish
                try:
                    p.terminate()
                except Exception:  # noqa: BLE001 - already gone
                    pass
            for p in procs:
                p.join(5)
        else:
            self._pool.shutdown(wait=True)
        try:
            self.detail_queue.close()
            self.detail_queue.join_thread()
        except Exception:  # noqa: BLE001
            pass
        for k, v in self._saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class DaskExecutor(_Callbacks):
    """Tasks on a Dask cluster.

    Parameters
    ----------
    client : dask.distributed.Client, str or None
        A connected client; a scheduler address (``"tcp://host:8786"``); or
        ``"local"`` / None for a new ``LocalCluster`` of ``workers`` single-
        threaded worker processes on this machine.
    workers : int, optional
        Size of the new ``LocalCluster`` (default :func:`default_workers`).

    Dask's nanny starts every worker with ``OMP/MKL/OPENBLAS_NUM_THREADS=1``
    (its ``distributed.nanny.pre-spawn-environ`` default); the provenance of
    each task records what the worker had.
    """

    name = "dask"

    def __init__(self, client=None, workers=None):
        super().__init__()
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ValueError("the Dask executor needs dask.distributed: pip install 'pyjam[dask]'") from None
        self._own = []
        if client is None or client == "local":
            n = default_workers() if workers is None else int(workers)
            if n < 1:
                raise ValueError(f"workers must be >= 1, got {workers!r}")
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
            self._own = [client, cluster]
        elif isinstance(client, str):
            try:
                client = Client(client, timeout="30s")
            except OSError as e:
                raise ValueError(f"cannot connect to the Dask scheduler at {client!r}: {e}") from None
            self._own = [client]
        self.client = client
        self.workers = max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))

    def submit(self, fn, *args):
        """Submit ``fn(*args)`` to the Dask client (``pure=False``); return its future."""
        return self._track(self.client.submit(fn, *args, pure=False))

    def close(self, cancel=False):
        """Close the client and cluster this executor made or connected to (not a Client object it was given)."""
        for obj in self._own:
            try:
                obj.close()
            except Exception:  # noqa: BLE001
                pass


def make_executor(executor=None, *, workers=None):
    """An executor from a name or object: None / "processes", "serial", "dask" / "local", a Client, an address."""
    if executor is None or executor == "processes":
        return ProcessExecutor(workers)
    if executor == "serial":
        return SerialExecutor()
    if isinstance(executor, str):
        return DaskExecutor(None if executor in ("dask", "local") else executor, workers)
    if hasattr(executor, "submit") and hasattr(executor, "next_done"):
        return executor
    if type(executor).__name__ == "Client":
        return DaskExecutor(executor)
    raise ValueError(f"executor must be 'processes', 'serial', 'dask', 'local', a scheduler address, a "
                     f"dask.distributed.Client or an executor object, got {executor!r}")
