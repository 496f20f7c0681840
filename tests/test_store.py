"""The single writer of a result store (pyjam.ensemble.StoreWriter): never overwrites, one writer, safe failures.

The on-disk encoding is tested in tests/io/test_store_format.py; kills and resumes of whole runs in
tests/test_ensemble.py; a kill at any moment of a journal write or a merge in tests/io/test_atomic.py.
"""
import errno
import os
import resource
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

import pyjam
import pyjam.cli
from pyjam import ensemble as ens
from pyjam.ensemble.kinds import Outcome
from pyjam.ensemble.store import StoreWriteError, TaskResult
from pyjam.io.store_format import JOURNAL_SUFFIX, LOCK_SUFFIX

from cli_capture import run_cli  # noqa: E402  (tests/ is on sys.path)


def small_grid(seeds="0-3"):
    return ens.jam_tasks("disk", [1.0], 24, seeds)


def _note(k):
    t = ens.Task("note", {"k": k}, None)
    return t, TaskResult(t.spec(), Outcome(values={"k": k}), {})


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
    assert s.done == 1 and len(ens.Store(path)) == 1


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
        rc, out, err = run_cli(["jam", "--shape", "disk", "-n", "24", "-o", str(path), "--serial", "-q"])
        assert rc == 2 and "being written by another process" in err
        with ens.Store(path) as s:               # a reader is welcome meanwhile
            assert len(s) == 0
    finally:
        holder.kill()                              # crash: no cleanup runs
        holder.wait()
    assert os.path.exists(str(path) + LOCK_SUFFIX)  # left behind, but not held by anybody
    assert ens.run(small_grid("0"), path, executor="serial").done == 1
    assert not os.path.exists(str(path) + LOCK_SUFFIX)


def test_a_second_writer_in_the_same_process_is_told_so(tmp_path):
    """Defect 7: a second StoreWriter in the same process blamed "another process (pid <own pid>)"."""
    path = tmp_path / "s.h5"
    with ens.StoreWriter(path):
        with pytest.raises(ens.StoreLockedError, match=f"already held by this process \\(pid {os.getpid()} .*"
                                                         "another StoreWriter of it is open"):
            ens.StoreWriter(path)
    with ens.StoreWriter(path):                            # released on close
        pass


def test_a_writer_through_a_symlink_takes_the_real_stores_lock(tmp_path):
    """Defect 3: `pyjam jam -o Llink.h5` while another writer held L.h5 was not refused (and forked the store)."""
    real = tmp_path / "L.h5"
    link = tmp_path / "Llink.h5"
    link.symlink_to(real.name)
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(real)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(ens.StoreLockedError, match=f"pid {holder.pid}"):
            ens.StoreWriter(link)
        rc, out, err = run_cli(["jam", "--shape", "disk", "-n", "24", "-o", str(link), "--serial", "-q"])
        assert rc == 2 and "being written by another process" in err
    finally:
        holder.communicate("\n", timeout=60)
    assert ens.run(small_grid("0"), link, executor="serial").done == 1
    assert link.is_symlink() and len(ens.Store(real)) == 1
    assert sorted(os.listdir(tmp_path)) == ["L.h5", "Llink.h5"]


def test_a_truncated_store_is_refused_and_left_untouched(tmp_path):
    path = tmp_path / "s.h5"
    ens.run(small_grid("0-1"), path, executor="serial")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    for fresh in (False, True):
        with pytest.raises(ValueError, match="truncated") as exc:
            ens.StoreWriter(path, fresh=fresh)
        assert "locked" not in str(exc.value)
        rc, out, err = run_cli(["jam", "--shape", "disk", "-n", "24", "-o", str(path), "--serial", "-q"]
                            + (["--fresh"] if fresh else []))
        assert rc == 2 and "truncated" in err and "not a pyjam result store; refusing to overwrite" in err
    assert path.read_bytes() == data[: len(data) // 2] and os.listdir(tmp_path) == ["s.h5"]


def test_a_failed_merge_loses_nothing_and_says_so(tmp_path, monkeypatch):
    """Defect 5: disk full ended in a raw OSError traceback from merge (nothing was lost, but it said nothing)."""
    path = tmp_path / "s.h5"
    w = ens.StoreWriter(path, merge_every=100)
    w.write(_note(0)[1])
    w.merge()
    before = path.read_bytes()
    keys = [w.write(_note(k)[1]) for k in (1, 2)]

    def full(src, dst):
        with open(dst, "wb") as f:
            f.write(b"x" * 100)
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr("pyjam.ensemble.store.shutil.copyfile", full)
    with pytest.raises(StoreWriteError) as exc:
        w.merge()
    msg = str(exc.value)
    assert "cannot merge the journal into" in msg and "No space left on device (the disk is full?)" in msg
    assert "Nothing is lost" in msg and "2 new result(s) stay in" in msg and "rerun the same command" in msg
    assert exc.value.errno == errno.ENOSPC
    assert path.read_bytes() == before                     # the main file as it was, no temporary left
    assert sorted(os.listdir(tmp_path)) == sorted(["s.h5", "s.h5" + JOURNAL_SUFFIX, "s.h5" + LOCK_SUFFIX])
    with ens.Store(path) as s:                             # the new results are in the journal
        assert all(k in s for k in keys) and len(s) == 3
    monkeypatch.undo()
    w.close()
    with ens.Store(path) as s:
        assert len(s) == 3 and not os.path.exists(str(path) + JOURNAL_SUFFIX)


def _file_size_limit(limit):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)      # a write beyond the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_full_disk_during_a_run_exits_cleanly_and_the_rerun_finishes(tmp_path):
    """The CLI under a file-size limit (a disk that fills up): a message, exit 1, no traceback, nothing lost."""
    path = tmp_path / "s.h5"
    jam = ["jam", "--shape", "disk", "-n", "24", "-o", str(path), "--serial", "-q", "--seeds"]
    assert run_cli(jam + ["0-3"])[0] == 0
    size = path.stat().st_size
    argv = [sys.executable, "-m", "pyjam"] + jam + ["0-5"]
    p = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, preexec_fn=_file_size_limit(size - 1))
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr and "pyjam: error: cannot merge the journal into" in p.stderr, p.stderr
    assert "Nothing is lost" in p.stderr
    assert path.stat().st_size == size
    with ens.Store(path) as s:
        assert len(s) == 6 and not s.damaged              # the two new results wait in the journal
    p = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "0 task(s) run, 6 already stored" in p.stdout
    assert sorted(os.listdir(tmp_path)) == ["s.h5"]
    with h5py.File(path, "r", locking=False) as f:
        assert len(f["tasks"]) == 6

