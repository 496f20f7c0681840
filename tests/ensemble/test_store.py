"""The result store as the engine uses it (pyjam.ensemble.store, docs/file-format.md).

What must hold: a store survives ``kill -9`` at any moment and the same command then completes it with
results identical to an uninterrupted run; one writer at a time, by a lock that dies with its holder;
readers never disturb the writer nor see a partial result; a file that is not a store is never overwritten.
"""

import json
import os
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

import pyjam
import pyjam.cli
from pyjam import ensemble as ens
from pyjam.ensemble.store import JOURNAL_SUFFIX, LOCK_SUFFIX

from cli_helpers import run_main  # noqa: E402  (tests/ is on sys.path)
from ensemble_helpers import (content, mixed_values,  # noqa: E402
                              small_grid, strip_times)


def test_schema_round_trip(tmp_path):
    path = tmp_path / "s.h5"
    jam = small_grid("1")
    calls = ens.call_tasks(mixed_values, jam)
    summary = ens.run(jam + calls, path, executor="serial")          # the call waits for its source
    assert (summary.done, summary.failed, summary.skipped) == (2, 0, 0)
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "pyjam-store" and int(f.attrs["format_version"]) == 2
        g = f["tasks"][jam[0].key]
        assert g.attrs["kind"] == "jam" and g.attrs["status"] == "ok" and bool(g.attrs["complete"])
        assert json.loads(g.attrs["spec_json"]) == jam[0].spec()
        assert (g.attrs["shape"], g.attrs["alpha"], g.attrs["n"], g.attrs["seed"]) == ("disk", 1.0, 24, 1)
        assert "positions" in g["packings/packing"] and "phi_J" in json.loads(g["values"].attrs["json"])
    assert not os.path.exists(str(path) + JOURNAL_SUFFIX) and not os.path.exists(str(path) + LOCK_SUFFIX)
    direct = pyjam.jam("disk", 1.0, 24, 1, 1e-12)
    with ens.Store(path) as s:
        r = s.record(jam[0].key)
        assert r.ok and r.kind == "jam" and r.params == jam[0].params and r.source is None
        assert r.values["phi_J"] == direct.jam_result.phi_J and r.values["converged"] is True
        assert tuple(r.values["bracket"].tolist()) == direct.jam_result.bracket   # numeric lists come back as arrays
        p = r.packing()
        np.testing.assert_array_equal(p.positions, direct.positions)
        assert p.energy() == direct.energy()
        prov = r.provenance
        assert prov["pyjam_version"] == pyjam.__version__ and prov["host"] and prov["wall_time"] > 0
        assert prov["evaluations"] == direct.jam_result.evaluations
        assert "git_commit" in prov and prov["python"] and prov["started"]
        c = s.record(calls[0].key)
        assert c.source == jam[0].key and c.params["function"].endswith(":mixed_values")
        v = c.values
        assert (v["x"], v["k"], v["flag"], v["name"], v["none"]) == (1.5, 7, True, "disk", None)
        assert type(v["k"]) is int and type(v["flag"]) is bool
        np.testing.assert_array_equal(v["arr"], np.arange(4.0))
        np.testing.assert_array_equal(v["ints"], [1, 2, 3])
        np.testing.assert_array_equal(v["bools"], [True, False])
        np.testing.assert_array_equal(v["mat"], np.eye(2))
        assert v["words"] == ["a", "b"] and v["nested"]["y"] == -2.0
        np.testing.assert_array_equal(v["nested"]["deep"]["z"], [0.5])
        np.testing.assert_array_equal(c.packing("same").positions, direct.positions)
        assert pyjam.load(path)[0].jam_result.phi_J == direct.jam_result.phi_J


def test_history_only_when_asked(tmp_path):
    direct = pyjam.jam("disk", 1.0, 24, 0, 1e-12)
    ens.run(small_grid("0"), tmp_path / "a.h5", executor="serial")
    ens.run(small_grid("0"), tmp_path / "b.h5", executor="serial", history=True)
    a, b = pyjam.load(tmp_path / "a.h5")[0], pyjam.load(tmp_path / "b.h5")[0]
    assert a.jam_result.history is None and a.jam_result.steps == direct.jam_result.steps
    assert strip_times(list(b.jam_result.history)) == strip_times(list(direct.jam_result.history))


def test_a_damaged_task_group_is_named_not_fatal(tmp_path, capsys):
    path = tmp_path / "s.h5"
    tasks = small_grid("0-2")
    ens.run(tasks, path, executor="serial")
    with h5py.File(path, "a") as f:                      # damage one task by hand
        del f["tasks"][tasks[1].key]["packings/packing/positions"]
        f["tasks"][tasks[2].key].attrs["spec_json"] = json.dumps({"kind": "jam", "params": {}, "source": None})
    with pytest.warns(pyjam.io.BadGroupWarning) as rec:
        back = pyjam.load(path)
    text = " ".join(str(w.message) for w in rec)
    assert tasks[1].key in text and "positions" in text and tasks[2].key in text and tasks[0].key not in text
    assert len(back) == 1
    with pytest.raises(ValueError, match="do not hash to its key"):
        pyjam.load(path, strict=True)
    assert pyjam.cli.main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"damaged: {tasks[2].key}" in out and "do not hash to its key" in out


def test_foreign_file_is_never_overwritten(tmp_path):
    text = tmp_path / "notes.h5"
    text.write_bytes(b"my thesis, do not delete\n" * 100)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["data"] = np.arange(5)
    packing_file = tmp_path / "packings.h5"
    pyjam.save(packing_file, pyjam.random_packing("disk", 1.0, 24, 0.5, 0))
    for path in (text, foreign, packing_file):
        before = path.read_bytes()
        for fresh in (False, True):
            with pytest.raises(ValueError, match="not a pyjam result store; refusing to overwrite"):
                ens.run(small_grid("0"), path, executor="serial", fresh=fresh)
        assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["foreign.h5", "notes.h5", "packings.h5"]


def test_fresh_starts_over(tmp_path):
    path = tmp_path / "s.h5"
    ens.run(small_grid("0-1"), path, executor="serial")
    s = ens.run(small_grid("0"), path, executor="serial", fresh=True)
    assert s.done == 1 and len(content(path)) == 1


def test_output_path_checked_before_computing(tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(pyjam.protocol, "jam", lambda *a, **k: started.append(a))     # what a jam task calls
    for bad, match in ((tmp_path, "is a directory"), (tmp_path / "missing" / "s.h5", "does not exist")):
        with pytest.raises(ValueError, match=match):
            ens.run(ens.jam_tasks("ellipse", [1.5], 480, "0-99"), bad, executor="serial")
    assert started == []                          # refused before any task ran


_HOLDER = """
import sys
from pyjam.ensemble import StoreWriter
w = StoreWriter(sys.argv[1])
print("locked", flush=True)
sys.stdin.readline()
"""


def test_second_writer_refused_and_crashed_writer_leaves_no_stale_lock(tmp_path):
    path = tmp_path / "s.h5"
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(path)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, cwd=tmp_path)   # not the source tree
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(ens.StoreLockedError, match=f"being written by another process \\(pid {holder.pid}"):
            ens.run(small_grid("0"), path, executor="serial")
        rc, out, err = run_main(["jam", "--shape", "disk", "-n", "24", "-o", str(path), "--serial", "-q"])
        assert rc == 2 and "being written by another process" in err
        with ens.Store(path) as s:               # a reader is welcome meanwhile
            assert len(s) == 0
    finally:
        holder.kill()                              # crash: no cleanup runs
        holder.wait()
    assert os.path.exists(str(path) + LOCK_SUFFIX)  # left behind, but not held by anybody
    assert ens.run(small_grid("0"), path, executor="serial").done == 1
    assert not os.path.exists(str(path) + LOCK_SUFFIX)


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
