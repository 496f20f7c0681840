"""pyjam.ensemble.executors: where tasks run (serial, local processes, Dask) never changes their results."""

import pytest

from pyjam import ensemble as ens

from ensemble_helpers import content, grid_with_ladder, small_grid  # noqa: E402  (tests/ is on sys.path)


def test_dask_local_cluster_equals_serial(serial_store, tmp_path):
    pytest.importorskip("dask.distributed")
    path = tmp_path / "dask.h5"
    s = ens.run(grid_with_ladder(), path, executor="local", workers=2)
    assert s.done == 8 and s.failed == 0 and s.chunks == 2
    assert content(path) == content(serial_store)


def _closed_port():
    import socket
    with socket.socket() as s:                     # bound, never listening: connections are refused
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_refused_scheduler_port_is_reported_at_once(monkeypatch):
    """Dask's Client retries a refused port for its whole 30 s timeout; the executor asks the port first."""
    dd = pytest.importorskip("dask.distributed")
    port = _closed_port()

    def never(*a, **k):
        raise AssertionError("Client() was tried on a port that refuses connections")
    monkeypatch.setattr(dd, "Client", never)
    with pytest.raises(ValueError, match=f"tcp://127.0.0.1:{port}'.*connection refused"):
        ens.DaskExecutor(f"tcp://127.0.0.1:{port}")
    with pytest.raises(ValueError, match="give host and port"):
        ens.DaskExecutor("tcp://127.0.0.1")


class _LoseTheWorker:
    """Progress that closes the cluster's only worker when the first task is done, and records the details."""

    def __init__(self, cluster):
        self.cluster, self.details = cluster, []

    def start(self, total, already):
        pass

    def detail(self, task, text):
        self.details.append(text)

    def task_done(self, task, result):
        if self.cluster.workers:
            self.cluster.scale(0)

    def close(self, summary):
        pass


def test_losing_the_only_dask_worker_stops_the_run_with_a_message(tmp_path):
    """The tasks in flight wait for a worker that never comes: the run said nothing and waited forever.
    Now the progress says it waits, and after worker_timeout the run stops (the finished task is stored)."""
    dd = pytest.importorskip("dask.distributed")
    cluster = dd.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None)
    client = dd.Client(cluster)
    try:
        progress = _LoseTheWorker(cluster)
        ex = ens.DaskExecutor(client, worker_timeout=3.0)
        with pytest.raises(ens.ExecutorError, match="has had no worker for [0-9]+ s"):
            ens.run(small_grid("0-3"), tmp_path / "d.h5", executor=ex, max_in_flight=2, progress=progress)
    finally:
        client.close()
        cluster.close()
    assert any(t.startswith("waiting: the Dask cluster has no worker") and "giving up after 3 s" in t
               for t in progress.details)
    with ens.Store(tmp_path / "d.h5") as s:
        assert 1 <= len(s) < 4 and all(r.ok for r in s.records())


def test_the_worker_check_without_a_timeout_only_reports():
    class NoWorkers:
        def scheduler_info(self):
            return {"workers": {}}
    ex = ens.DaskExecutor.__new__(ens.DaskExecutor)         # the check alone, on a cluster that has no worker
    ex.client, ex.worker_timeout, ex._checked, ex._without_since = NoWorkers(), None, None, None
    assert ex.poll(now=0.0) == "waiting: the Dask cluster has no worker (for 0 s)"
    assert ex.poll(now=1e6).startswith("waiting: the Dask cluster has no worker (for 1000000 s)")
    ex.worker_timeout = 10.0
    with pytest.raises(ens.ExecutorError):
        ex.poll(now=2e6)
