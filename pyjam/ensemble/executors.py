"""Where tasks run: in-process, local worker processes, or a Dask cluster.

Every executor offers the same three operations to the engine:
``submit(fn, *args) -> future``, ``next_done(timeout) -> future or None`` and
``close(cancel)``, and optionally ``poll() -> notice or None``, which the engine
calls at every turn of its loop (it delivers progress lines, and a Dask
executor checks that the cluster still has workers). The progress channel is
passed, never shared: an executor made with ``report=callable(key, text)``
calls ``fn(*args, report=channel)``, where the channel ends in ``report`` in
the process that holds the store (at once for the serial executor, through a
queue drained by ``poll`` for worker processes; Dask workers get none). Workers run with one BLAS / OpenMP thread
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
           "THREAD_ENV", "ExecutorError", "DASK_WORKER_TIMEOUT", "DASK_CONNECT_TIMEOUT"]

#: Environment every worker starts with.
THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
#: Seconds a Dask executor waits while its cluster has no worker before it gives up (None: forever).
DASK_WORKER_TIMEOUT = 600.0
#: Seconds to wait for a Dask scheduler's port to answer before the connection is refused as unreachable.
DASK_CONNECT_TIMEOUT = 10.0


class ExecutorError(RuntimeError):
    """The executor cannot run the tasks (its workers died or left); the store keeps what finished."""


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
    """Run each task at submission, in this process (``report``: its progress lines, delivered at once)."""

    name = "serial"
    workers = 1

    def __init__(self, report=None):
        super().__init__()
        self._report = report

    def submit(self, fn, *args):
        """Run ``fn(*args)`` now; return a finished future."""
        fut = concurrent.futures.Future()
        try:
            fut.set_result(fn(*args, report=self._report))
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


#: The progress queue of THIS worker process, handed to it by its pool's initializer (None in the parent,
#: which never sets it: the parent's end of the channel is the executor's ``poll``).
_worker_queue = None


def _worker_init(detail_queue, parent):
    global _worker_queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the parent's to handle
    _die_with_parent(parent)
    for k, v in THREAD_ENV.items():
        os.environ[k] = v
    _worker_queue = detail_queue


def _send(key, text):
    """A worker's end of the progress channel (best effort: a full or closed queue drops the line)."""
    try:
        _worker_queue.put_nowait((key, text))
    except Exception:  # noqa: BLE001 - progress is best effort
        pass


def _in_worker(fn, args):
    """Run ``fn(*args)`` in a worker process with the worker's end of the progress channel."""
    return fn(*args, report=_send)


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
    report : callable, optional
        ``report(key, text)``: receives the progress lines of the running tasks, delivered by :meth:`poll`.
    """

    name = "processes"

    def __init__(self, workers=None, report=None):
        super().__init__()
        self._report = report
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
        return self._track(self._pool.submit(_in_worker, fn, args))

    def poll(self):
        """Deliver the progress lines sent by running tasks since the last call to ``report``."""
        while True:
            try:
                key, text = self.detail_queue.get_nowait()
            except (queue.Empty, OSError, ValueError):
                return None
            if self._report is not None:
                self._report(key, text)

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


def _check_reachable(address, timeout):
    """Refuse at once a scheduler address whose TCP port refuses connections (Dask itself retries for its
    whole connect timeout before it says so) or does not answer within ``timeout`` seconds."""
    import socket
    from urllib.parse import urlsplit
    text = address if "://" in address else "tcp://" + address
    url = urlsplit(text)
    if url.scheme not in ("tcp", "tls"):
        return                                         # ucx://, inproc://: Dask's own connection says
    try:
        host, port = url.hostname, url.port
    except ValueError:
        raise ValueError(f"cannot connect to the Dask scheduler at {address!r}: not a host:port address") from None
    if not host or port is None:
        raise ValueError(f"cannot connect to the Dask scheduler at {address!r}: give host and port, "
                         "e.g. tcp://host:8786")
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except ConnectionRefusedError:
        raise ValueError(f"cannot connect to the Dask scheduler at {address!r}: connection refused (is a "
                         "`dask scheduler` running there, on that port?)") from None
    except TimeoutError:
        raise ValueError(f"cannot connect to the Dask scheduler at {address!r}: no answer within {timeout:g} s") \
            from None
    except OSError as e:
        raise ValueError(f"cannot connect to the Dask scheduler at {address!r}: {e}") from None


class DaskExecutor(_Callbacks):
    """Tasks on a Dask cluster.

    Parameters
    ----------
    client : dask.distributed.Client, str or None
        A connected client; a scheduler address (``"tcp://host:8786"``: a port that refuses connections
        is reported at once); or ``"local"`` / None for a new ``LocalCluster`` of ``workers`` single-
        threaded worker processes on this machine.
    workers : int, optional
        Size of the new ``LocalCluster`` (default :func:`default_workers`).
    report : callable, optional
        Accepted for the common interface; Dask workers send no progress lines.
    worker_timeout : float or None
        While the cluster has no worker (the last one died or left, or none has joined yet), every
        turn of the engine's loop gets a notice (:meth:`poll`), and after ``worker_timeout`` seconds
        (default :data:`DASK_WORKER_TIMEOUT`) :class:`ExecutorError` stops the run; None waits forever
        (e.g. for SLURM jobs still in the queue).

    Dask's nanny starts every worker with ``OMP/MKL/OPENBLAS_NUM_THREADS=1``
    (its ``distributed.nanny.pre-spawn-environ`` default); the provenance of
    each task records what the worker had.
    """

    name = "dask"

    def __init__(self, client=None, workers=None, report=None, worker_timeout=DASK_WORKER_TIMEOUT):
        super().__init__()
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise ValueError("the Dask executor needs dask.distributed: pip install 'pyjam[dask]'") from None
        if worker_timeout is not None and not worker_timeout > 0:
            raise ValueError(f"worker_timeout must be positive or None, got {worker_timeout!r}")
        self.worker_timeout = worker_timeout
        self._own = []
        if client is None or client == "local":
            n = default_workers() if workers is None else int(workers)
            if n < 1:
                raise ValueError(f"workers must be >= 1, got {workers!r}")
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
            self._own = [client, cluster]
        elif isinstance(client, str):
            _check_reachable(client, DASK_CONNECT_TIMEOUT)
            try:
                client = Client(client, timeout="30s")
            except OSError as e:
                raise ValueError(f"cannot connect to the Dask scheduler at {client!r}: {e}") from None
            self._own = [client]
        self.client = client
        self.workers = max(1, self._threads())
        self._checked = self._without_since = None

    def _threads(self):
        return sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values())

    def submit(self, fn, *args):
        """Submit ``fn(*args)`` to the Dask client (``pure=False``); return its future."""
        return self._track(self.client.submit(fn, *args, pure=False))

    def poll(self, now=None):
        """Check (every 2 s) that the cluster has a worker: a notice while it has none, and
        :class:`ExecutorError` once it has had none for ``worker_timeout`` seconds."""
        import time
        now = time.monotonic() if now is None else now
        if self._checked is not None and now - self._checked < 2.0:
            return self._notice(now)
        self._checked = now
        try:
            threads = self._threads()
        except Exception:  # noqa: BLE001 - the scheduler is unreachable: as good as no worker
            threads = 0
        if threads > 0:
            self._without_since = None
            return None
        if self._without_since is None:
            self._without_since = now
        if self.worker_timeout is not None and now - self._without_since >= self.worker_timeout:
            raise ExecutorError(f"the Dask cluster has had no worker for {now - self._without_since:.0f} s (the last "
                                "one died or left; worker_timeout = "
                                f"{self.worker_timeout:g} s); the tasks finished so far are stored: rerun the same "
                                "command once workers are back")
        return self._notice(now)

    def _notice(self, now):
        if self._without_since is None:
            return None
        wait = now - self._without_since
        limit = "" if self.worker_timeout is None else f" (giving up after {self.worker_timeout:g} s)"
        return f"waiting: the Dask cluster has no worker (for {wait:.0f} s){limit}"

    def close(self, cancel=False):
        """Close the client and cluster this executor made or connected to (not a Client object it was given)."""
        for obj in self._own:
            try:
                obj.close()
            except Exception:  # noqa: BLE001
                pass


def make_executor(executor=None, *, workers=None, report=None, worker_timeout=DASK_WORKER_TIMEOUT):
    """An executor from a name or object: None / "processes", "serial", "dask" / "local", a Client, an address.

    ``report(key, text)``: where the running tasks' progress lines go (an executor object keeps its own);
    ``worker_timeout``: of a Dask executor made here (:class:`DaskExecutor`).
    """
    if executor is None or executor == "processes":
        return ProcessExecutor(workers, report=report)
    if executor == "serial":
        return SerialExecutor(report=report)
    if isinstance(executor, str):
        return DaskExecutor(None if executor in ("dask", "local") else executor, workers, report=report,
                            worker_timeout=worker_timeout)
    if hasattr(executor, "submit") and hasattr(executor, "next_done"):
        return executor
    if type(executor).__name__ == "Client":
        return DaskExecutor(executor, report=report, worker_timeout=worker_timeout)
    raise ValueError(f"executor must be 'processes', 'serial', 'dask', 'local', a scheduler address, a "
                     f"dask.distributed.Client or an executor object, got {executor!r}")
