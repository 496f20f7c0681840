"""pyjam.ensemble.engine: running tasks into a store.

What must hold: a task's result does not depend on where it ran (in this process, in a worker process: bit
for bit); a rerun skips what is stored; failures are stored, counted and retried only when asked; a dying
worker is a stored failure; Ctrl-C stops the run; chunked tasks resume from their last checkpoint bit for bit.
"""

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

import pyjam
import pyjam.cli
from pyjam import ensemble as ens
from pyjam.io.store_format import JOURNAL_SUFFIX, LOCK_SUFFIX

from ensemble_helpers import (DISKS, content, strip_times, ctrl_c_in_a_finalizer, die, fail_always, mixed_values,  # noqa: E402
                              grid_with_ladder, same_run, small_grid)


def test_pool_equals_serial(serial_store, tmp_path):
    path = tmp_path / "pool.h5"
    s = ens.run(grid_with_ladder(), path, workers=2)
    assert s.done == 8 and s.failed == 0 and s.chunks == 2
    a, b = content(serial_store), content(path)
    assert a == b
    with ens.Store(path) as st:
        for r in st.records():
            assert r.provenance["openblas_num_threads"] == "1" and r.provenance["pid"] != os.getpid()


def test_resume_skips_completed_tasks(tmp_path):
    path = tmp_path / "r.h5"
    first = ens.run(small_grid("0-1"), path, executor="serial")
    assert (first.done, first.skipped) == (2, 0)
    before = content(path)
    again = ens.run(small_grid("0-3"), path, executor="serial")
    assert (again.done, again.skipped, again.total) == (2, 2, 4)
    after = content(path)
    assert len(after) == 4 and all(after[k] == v for k, v in before.items())


def test_failed_tasks_are_stored_counted_and_retried_only_when_asked(tmp_path, capsys):
    path = tmp_path / "f.h5"
    ok = small_grid("0")
    unconverged = ens.jam_tasks(seeds="1", max_protocol_steps=3, **DISKS)
    raising = ens.call_tasks(fail_always, ok, reason="no luck")
    s = ens.run(ok + unconverged + raising, path, executor="serial")
    assert (s.done, s.failed) == (1, 2)
    with ens.Store(path) as st:
        bad = st.record(unconverged[0].key)
        assert bad.status == "failed" and "max_protocol_steps = 3" in bad.message
        assert bad.values["converged"] is False and bad.packing_names == ["packing"]   # kept for diagnosis
        assert any("max_protocol_steps" in w for w in bad.provenance["warnings"])
        exc = st.record(raising[0].key)
        assert exc.status == "failed" and exc.message == "RuntimeError: no luck"
        assert "fail_always" in exc.provenance["traceback"]
        assert sorted(st.status().values()) == ["failed", "failed", "ok"]
    # shown and counted by `pyjam info`
    assert pyjam.cli.main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "2 failed" in out and "failures (2)" in out and "no luck" in out and "max_protocol_steps" in out
    # a rerun does not retry failures; --retry-failed does
    s2 = ens.run(ok + unconverged + raising, path, executor="serial")
    assert (s2.done, s2.failed, s2.skipped) == (0, 0, 3)
    s3 = ens.run(ok + unconverged + raising, path, executor="serial", retry_failed=True)
    assert (s3.done, s3.failed, s3.skipped) == (0, 2, 1)
    assert len(content(path)) == 3


def test_a_dying_worker_is_a_stored_failure_and_the_run_goes_on(tmp_path):
    path = tmp_path / "w.h5"
    ens.run(small_grid("0-1"), path, executor="serial")
    jam = small_grid("0-1")
    tasks = ens.call_tasks(mixed_values, jam[:1]) + ens.call_tasks(die, jam[:1]) + ens.call_tasks(mixed_values, jam[1:])
    s = ens.run(tasks, path, workers=1, max_in_flight=1)
    assert (s.done, s.failed) == (2, 1)
    with ens.Store(path) as st:
        r = st.record(tasks[1].key)
        assert r.status == "failed" and "worker failure" in r.message and "BrokenProcessPool" in r.message


def test_workers_dying_before_any_result_stop_the_run_and_store_nothing(tmp_path):
    path = tmp_path / "w.h5"
    jam = small_grid("0")
    ens.run(jam, path, executor="serial")
    with pytest.raises(RuntimeError, match="died before finishing any task"):
        ens.run(ens.call_tasks(die, jam), path, workers=1)
    with ens.Store(path) as st:
        assert len(st) == 1


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")   # the swallowed Ctrl-C itself
def test_a_ctrl_c_swallowed_in_a_finalizer_still_stops_the_run(tmp_path):
    """Ctrl-C landing in a __del__ is dropped by Python ("Exception ignored"); the run must still stop at its
    next turn with KeyboardInterrupt, not run to the end and report success."""
    path = tmp_path / "c.h5"
    jam = small_grid("0")
    ens.run(jam, path, executor="serial")
    calls = ens.call_tasks(ctrl_c_in_a_finalizer, jam) + ens.call_tasks(mixed_values, jam)
    # Python's own handler, also when this process was started with SIGINT ignored (a background job of a
    # non-interactive shell inherits SIG_IGN, and Python then installs no handler)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            ens.run(calls, path, executor="serial")
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler     # the run restored it
    finally:
        signal.signal(signal.SIGINT, previous)
    with ens.Store(path) as st:                  # the interrupted run kept what finished, and stopped there
        assert len(st) <= 2


class _CtrlCAfterFirstResult:
    """Progress that receives Ctrl-C (in the main thread, inside the run loop) when the first task is done."""

    def start(self, total, already):
        pass

    def detail(self, task, text):
        pass

    def task_done(self, task, result):
        signal.raise_signal(signal.SIGINT)

    def close(self, summary):
        pass


def test_ctrl_c_while_workers_run_surfaces_at_the_loop_not_where_it_landed(tmp_path):
    """With worker processes, the handler only records Ctrl-C; the loop raises it at its own turn, so no code
    that happened to be running (a weakref callback of h5py, seen in CI) prints 'Exception ignored'."""
    path = tmp_path / "w.h5"
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            ens.run(small_grid("0-5"), path, workers=1, progress=_CtrlCAfterFirstResult())
    finally:
        signal.signal(signal.SIGINT, previous)
    assert info.traceback[-1].name == "check"              # raised by the loop's check, not in task_done
    with ens.Store(path) as st:
        assert 1 <= len(st) < 6                              # stopped early, finished tasks kept


def test_a_script_without_a_main_guard_is_told_why_its_workers_die(tmp_path):
    """Spawned workers re-import the script; without `if __name__ == "__main__":` each one starts its own
    run while bootstrapping and dies. The error must say so instead of only naming the broken pool."""
    script = tmp_path / "unguarded.py"
    script.write_text("from pyjam import ensemble\n"
                      f"ensemble.run(ensemble.jam_tasks('disk', [1.0], 12, [0, 1]), {str(tmp_path / 's.h5')!r}, "
                      "workers=1, progress=False)\n")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, env=env,
                          timeout=300)
    assert proc.returncode != 0
    assert "died before finishing any task" in proc.stderr
    assert '__name__ == "__main__"' in proc.stderr


def test_dependents_of_a_failed_source_are_not_run(tmp_path):
    path = tmp_path / "d.h5"
    bad = ens.jam_tasks(seeds="1", max_protocol_steps=3, **DISKS)
    s = ens.run(bad + ens.ladder_tasks(bad, [1e-3]), path, executor="serial")
    assert s.failed == 1 and s.done == 0 and len(s.blocked) == 1
    s = ens.run(ens.ladder_tasks(["0" * 20], [1e-3]), path, executor="serial")
    assert len(s.blocked) == 1


def test_shear_task_stores_the_whole_shear_run(tmp_path):
    """jam -> compress -> shear_run as three tasks; the stored run is shear_run's own, chunk by chunk."""
    path = tmp_path / "sh.h5"
    jam = ens.jam_tasks("dimer", [1.5], 24, "1")
    tasks = jam + ens.shear_tasks(jam, dgamma=1e-3, gamma_max=0.014, dphi=1e-2, chunk_steps=4, love=True,
                                  snapshot_every=5)
    assert [t.kind for t in tasks] == ["jam", "ladder", "shear"]
    assert tasks[1].params == ens.resolve_params("ladder", {"dphis": [1e-2], "keep_packings": True})
    assert tasks[2].source == tasks[1].key + "/rung_000"
    s = ens.run(tasks, path, executor="serial")
    assert (s.done, s.failed, s.chunks) == (3, 0, 3)           # 14 steps: chunks of 4, 4, 4 stored, then the end
    with ens.Store(path) as st:
        rec = st.record(tasks[2].key)
        start = st.record(tasks[1].key).packing("rung_000")
        assert rec.ok and rec.packing_names == ["final", "start"]
        assert rec.values["n_done"] == 14 and rec.values["complete"] is True and rec.values["modulus"] > 0
        assert sorted(rec.values["steps"]) == sorted(["gamma", "sigma_xy", "sigma_xy_love", "sigma_xy_monomer",
                                                      "pressure", "energy", "z", "n_contacts", "n_rattlers", "f_r",
                                                      "f_r_monomer", "nematic", "director", "max_force", "converged",
                                                      "jammed", "evaluations", "wall_time"])
        run = rec.shear_run()
    direct = pyjam.shear_run(start, 1e-3, 0.014, love=True, snapshot_every=5)
    same_run(run, direct)
    assert list(run.snapshots["step"]) == [0, 5, 10]
    with h5py.File(path, "r") as f:                            # browsable without pyjam
        g = f["tasks"][tasks[2].key]
        assert g["values/steps/sigma_xy"].shape == (15,) and g.attrs["status"] == "ok"
        assert json.loads(json.loads(g["values"].attrs["json"])["params_json"])["dgamma"] == 1e-3


def test_shear_run_with_unconverged_relaxations_is_a_stored_failure(tmp_path):
    path = tmp_path / "f.h5"
    jam = ens.jam_tasks("ellipse", [1.5], 24, "1")
    tasks = jam + ens.shear_tasks(jam, dgamma=1e-2, gamma_max=0.03, dphi=1e-2, max_steps=3, modulus=False,
                                   method="fire")      # FIRE: 3 steps, 30 on the retry, cannot relax one
    s = ens.run(tasks, path, executor="serial")
    assert (s.done, s.failed) == (2, 1)
    with ens.Store(path) as st:
        rec = st.record(tasks[-1].key)
        assert rec.status == "failed" and "3 of 3 relaxations did not converge" in rec.message
        run = rec.shear_run()                                  # kept for diagnosis
        assert run.complete and not run.converged[1:].any()


_SHEAR_RUNNER = """
import sys
from pyjam import ensemble as ens
jam = ens.jam_tasks("dimer", [1.5], 12, "1")
tasks = jam + ens.shear_tasks(jam, dgamma=1e-3, gamma_max=1.0, dphi=1e-2, chunk_steps=100, snapshot_every=250)
print("start", tasks[-1].key, flush=True)
s = ens.run(tasks, sys.argv[1], executor="serial")
print("done", s.done, s.chunks, s.failed, flush=True)
"""


def _shear_progress(path, key):
    """Steps done by the stored shear task ``key`` (0 if none is stored)."""
    if not os.path.exists(path) and not os.path.isdir(str(path) + JOURNAL_SUFFIX):
        return 0
    with ens.Store(path) as s:
        return s.record(key).values["n_done"] if key in s else 0


def test_a_1000_step_shear_run_killed_half_way_resumes_from_its_last_chunk(tmp_path):
    """kill -9 after half of a 1000-step run is stored, then the same command: the run goes on from its
    last stored chunk and ends bit-identical to an uninterrupted run (and to shear_run in one call)."""
    ref = tmp_path / "ref.h5"
    p = subprocess.Popen([sys.executable, "-c", _SHEAR_RUNNER, str(ref)], stdout=subprocess.PIPE, text=True,
                         cwd=tmp_path)
    out = p.communicate(timeout=600)[0].split()
    key = out[1]
    assert out[-4:] == ["done", "3", "9", "0"]                   # jam, compress, shear; 9 checkpoints on the way
    path = tmp_path / "killed.h5"
    rng = np.random.default_rng(1000)
    p = subprocess.Popen([sys.executable, "-c", _SHEAR_RUNNER, str(path)], stdout=subprocess.PIPE, text=True,
                         cwd=tmp_path)
    assert p.stdout.readline().split() == ["start", key]
    seen = []                                                   # (time, steps stored) as the checkpoints arrive
    while p.poll() is None and (not seen or seen[-1][1] < 500):
        time.sleep(0.005)
        k = _shear_progress(path, key)
        if not seen or k > seen[-1][1]:
            seen.append((time.monotonic(), k))
    per_chunk = (seen[-1][0] - seen[1][0]) / max((seen[-1][1] - seen[1][1]) / 100, 1)
    time.sleep(rng.uniform(0.0, 1.0) * per_chunk)              # a random moment of the next chunk
    p.kill()
    p.wait()
    with ens.Store(path) as s:
        rec = s.record(key)
        assert rec.partial and 500 <= rec.values["n_done"] < 1000 and rec.values["n_done"] % 100 == 0
        assert s.status()[key] == "partial" and list(s.records(kind="shear", status="ok")) == []
        half = rec.shear_run()
    assert not half.complete and len(half) == half.n_done + 1
    p = subprocess.Popen([sys.executable, "-c", _SHEAR_RUNNER, str(path)], stdout=subprocess.PIPE, text=True,
                         cwd=tmp_path)
    out = p.communicate(timeout=600)[0].split()
    assert p.returncode == 0 and out[-4:-2] == ["done", "1"]     # only the shear task was left
    assert content(path) == content(ref)
    with ens.Store(path) as s:
        run = s.record(key).shear_run()
        start = s.record(s.record(key).source.split("/")[0]).packing("rung_000")
    assert run.complete and run.n_done == 1000
    same_run(run, pyjam.shear_run(start, 1e-3, 1.0, snapshot_every=250))
    for k in half.steps:                                        # the stored half is the head of the whole run
        if k != "wall_time":
            assert half.steps[k].tobytes() == run.steps[k][:len(half)].tobytes()


def test_every_task_is_checked_before_the_first_runs_and_no_store_is_made(tmp_path, monkeypatch):
    """A bad parameter of a task made by hand fails at once, naming the task, before any task ran or the
    store was created (it used to run the good tasks and store the bad one as a failure)."""
    started = []
    monkeypatch.setattr(pyjam.protocol, "jam", lambda *a, **k: started.append(a))     # what a jam task calls
    good = small_grid("0-1")
    bad = ens.Task("jam", {"shape": "ellipse", "alpha": 1e9, "n": 12, "seed": 0})
    path = tmp_path / "s.h5"
    with pytest.raises(ValueError, match=r"task jam ellipse alpha=1e\+09 N=12 seed=0: n = 12 is too small"):
        ens.run(good + [bad], path, executor="serial")
    with pytest.raises(ValueError, match="unknown shear option"):
        ens.run([ens.Task("shear", {"stress": "love"}, good[0].key)], path, executor="serial")
    assert started == [] and not path.exists()


def test_old_parameter_names_still_run(tmp_path):
    """A shear task stored before the rename (`minimize`) runs and resumes as `minimize_options`."""
    jam = ens.jam_tasks("dimer", [1.5], 12, "1")
    comp = ens.compress_tasks(jam, [1e-2])
    old = ens.Task("shear", {"dgamma": 1e-3, "gamma_max": 0.003, "chunk_steps": 2, "method": "cg",
                             "minimize": {"rule": "energy"}}, comp[0].key + "/rung_000")
    s = ens.run(jam + comp + [old], tmp_path / "o.h5", executor="serial")
    assert s.failed == 0 and s.chunks == 1
    with ens.Store(tmp_path / "o.h5") as st:
        run = st.record(old.key).shear_run()
    assert run.complete and run.params["minimize_options"] == {"rule": "energy"} and run.params["method"] == "cg"


def test_a_store_made_for_a_run_that_cannot_start_is_removed(tmp_path):
    """An executor that fails before any task ran (here: an unreachable Dask scheduler) leaves no empty store
    behind; a store that existed is kept as it was."""
    pytest.importorskip("dask.distributed")
    import socket
    with socket.socket() as s:                     # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = tmp_path / "new.h5"
    with pytest.raises(ValueError, match="connection refused"):
        ens.run(small_grid("0"), path, executor=f"tcp://127.0.0.1:{port}")
    assert os.listdir(tmp_path) == []
    ens.run(small_grid("0"), path, executor="serial")
    before = content(path)
    with pytest.raises(ValueError, match="connection refused"):
        ens.run(small_grid("1"), path, executor=f"tcp://127.0.0.1:{port}")
    assert content(path) == before and sorted(os.listdir(tmp_path)) == ["new.h5"]


def test_progress_lines_of_worker_processes_reach_the_progress(tmp_path):
    """The progress channel is passed to the workers (no module-level queue shared by engine and executors)."""
    from ensemble_helpers import talk
    ens.register_kind("talk", talk, needs_source=False, replace=True)
    seen = []

    class Record:
        def start(self, total, already):
            pass

        def detail(self, task, text):
            seen.append((task.key, text))

        def task_done(self, task, result):
            pass

        def close(self, summary):
            pass
    tasks = [ens.Task("talk", {"i": i}) for i in range(3)]
    s = ens.run(tasks, tmp_path / "t.h5", workers=1, progress=Record())
    assert s.done == 3
    with ens.Store(tmp_path / "t.h5") as st:
        [pid] = {st.record(t.key).values["pid"] for t in tasks}          # one worker ran them all
    assert pid != os.getpid()
    assert sorted(seen) == sorted((t.key, f"hello from pid {pid}") for t in tasks)
    seen.clear()
    ens.run(tasks, tmp_path / "s.h5", executor="serial", progress=Record())
    assert sorted(seen) == sorted((t.key, f"hello from pid {os.getpid()}") for t in tasks)


def test_engine_and_executors_do_not_import_each_other():
    import ast
    import pathlib
    here = pathlib.Path(ens.__file__).parent
    for name, other in (("executors", "engine"), ("engine", "executors")):
        tree = ast.parse((here / f"{name}.py").read_text())
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        imported |= {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
        if name == "executors":
            assert not any(m and other in m for m in imported), imported
    assert not hasattr(ens.engine, "_DETAIL_QUEUE")


# --------------------------------------------------------------------------------------------------
# kill -9 at random moments, readers during a run (the store's schema and writer: tests/io/, tests/test_store.py)
# --------------------------------------------------------------------------------------------------
def test_history_only_when_asked(tmp_path):
    direct = pyjam.jam("disk", 1.0, 24, 0, 1e-12)
    ens.run(small_grid("0"), tmp_path / "a.h5", executor="serial")
    ens.run(small_grid("0"), tmp_path / "b.h5", executor="serial", history=True)
    a, b = pyjam.load(tmp_path / "a.h5")[0], pyjam.load(tmp_path / "b.h5")[0]
    assert a.jam_result.history is None and a.jam_result.steps == direct.jam_result.steps
    assert strip_times(list(b.jam_result.history)) == strip_times(list(direct.jam_result.history))


_RUNNER = """
import sys
from pyjam import ensemble as ens
tasks = ens.jam_tasks("disk", [1.0], 24, sys.argv[2])
tasks += ens.ladder_tasks(tasks[::3], [1e-3])
print("start", flush=True)
s = ens.run(tasks, sys.argv[1], executor=sys.argv[3], workers=2, merge_every=3)
print("done", s.done, s.skipped, s.failed, flush=True)
"""


def _runner(path, seeds, executor="serial"):
    return subprocess.Popen([sys.executable, "-c", _RUNNER, str(path), seeds, executor], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=os.path.dirname(path))


def _check_readable(path):
    """Every task visible to a reader reads completely."""
    if not os.path.exists(path):
        return 0
    with ens.Store(path) as s:
        recs = list(s.records())
        assert not s.damaged, s.damaged
        for r in recs:
            for name in r.packing_names:
                r.packing(name)
    return len(recs)


def _stored(path):
    """How many tasks a reader sees in the store now."""
    if not os.path.exists(path) and not os.path.isdir(str(path) + JOURNAL_SUFFIX):
        return 0
    with ens.Store(path) as s:
        return len(s.status())


def _kill_after_progress(p, path, target, rng):
    """``kill -9`` the runner at a random moment after the store holds ``target`` tasks.

    The moment is chosen relative to the run's observed pace, not to the clock: wait (polling the
    store) until ``target`` tasks are stored, then a random fraction of the time one task took so
    far, so that the kill lands anywhere inside the next task (or its write) on a fast or a loaded
    machine alike. Returns whether the runner was still running when killed.
    """
    t_start = time.monotonic()
    arrivals = []                                   # (time, count) whenever the count grew
    count = _stored(path)
    while p.poll() is None and count < target:
        time.sleep(0.005)
        c = _stored(path)
        if c > count:
            arrivals.append((time.monotonic(), c))
        count = c
    if len(arrivals) >= 2:                          # the pace of this run, start-up excluded
        per_task = (arrivals[-1][0] - arrivals[0][0]) / (arrivals[-1][1] - arrivals[0][1])
    else:                                           # one task so far: its time, start-up included (an overestimate)
        per_task = (arrivals[-1][0] if arrivals else time.monotonic()) - t_start
        per_task /= max(count, 1)
    time.sleep(rng.uniform(0.0, 1.0) * per_task)
    alive = p.poll() is None
    p.kill()
    p.wait()
    return alive


def test_kill_9_at_random_moments_then_resume_gives_the_uninterrupted_result(tmp_path):
    seeds = "0-11"                                   # 12 jams and 4 ladders
    ref = tmp_path / "ref.h5"
    p = _runner(ref, seeds)
    assert p.communicate(timeout=300)[0].split()[-3:] == ["16", "0", "0"]
    path = tmp_path / "killed.h5"
    rng = np.random.default_rng(20261216)
    seen, alive = [0], []
    for _ in range(4):
        p = _runner(path, seeds)
        assert p.stdout.readline().strip() == "start"
        alive.append(_kill_after_progress(p, path, seen[-1] + int(rng.integers(2, 4)), rng))
        seen.append(_check_readable(path))            # never a damaged or partial task
    assert seen == sorted(seen) and seen[-1] < 16, seen     # progress between kills, work left at the end
    assert any(alive), "no kill landed while the runner was working: the test exercised nothing"
    p = _runner(path, seeds)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert content(path) == content(ref)
    names = os.listdir(tmp_path)
    assert not [n for n in names if n.endswith(".part") or n.endswith(JOURNAL_SUFFIX) or n.endswith(LOCK_SUFFIX)]


def test_reader_polling_during_a_run_never_stops_it_nor_sees_a_partial_task(tmp_path):
    path = tmp_path / "busy.h5"
    p = _runner(path, "0-14", "processes")
    assert p.stdout.readline().strip() == "start"
    counts = []
    while p.poll() is None:
        counts.append(_check_readable(path))
        with h5py.File(path, "r") if path.exists() else _null():   # a plain h5py reader, with HDF5 locking
            pass
    out, err = p.communicate()
    assert p.returncode == 0, err
    assert out.split()[-3:] == ["20", "0", "0"]
    assert len(counts) > 3 and counts == sorted(counts)
    assert _check_readable(path) == 20


class _null:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False
