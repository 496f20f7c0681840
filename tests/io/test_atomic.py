"""pyjam.io.atomic: the one write path (temporary + rename), its targets and its stale temporaries.

Every writer (packing file, store journal and merge, shear-run file, GSD) writes through it: a kill -9 at
any moment leaves the old or the new file and at most a recognisable temporary, which the next write to
the same target (for a store: the next writer to open it) removes. Only regular files are written, through
symlinks to the real file (issue 16, defects 2 and 3).
"""
import os
import stat
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import pyjam
import pyjam.cli
from pyjam import ensemble as ens
from pyjam.io import atomic
from pyjam.io.files import file_kind
from pyjam.io.store_format import JOURNAL_SUFFIX, LOCK_SUFFIX

from cli_capture import run_cli  # noqa: E402  (tests/ is on sys.path)


def test_replacing_renames_on_success_and_leaves_the_target_on_failure(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic.replacing(str(path)) as tmp:
            with open(tmp, "w") as f:
                f.write("half")
            assert atomic.is_temporary(os.path.basename(tmp)) and os.path.dirname(tmp) == str(tmp_path)
            raise RuntimeError("killed")
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["f.txt"]
    with atomic.replacing(str(path)) as tmp:
        with open(tmp, "w") as f:
            f.write("new")
    assert path.read_text() == "new" and os.listdir(tmp_path) == ["f.txt"]
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o666 & ~_umask()


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def test_stale_temporaries_of_dead_writers_only_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    mine = atomic.temporary_path(tmp_path / "a.h5")
    stale = os.path.basename(mine).replace(f"-{os.getpid()}-", f"-{dead}-")
    other = stale.replace(".a.h5.", ".b.h5.")
    for name in (os.path.basename(mine), stale, other, ".not-ours.part"):
        (tmp_path / name).write_bytes(b"x")
    assert atomic.remove_stale_temporaries(tmp_path / "a.h5") == [stale]        # not ours (alive), not b.h5's
    assert atomic.remove_stale_temporaries_in(tmp_path) == [other]
    assert sorted(os.listdir(tmp_path)) == sorted([os.path.basename(mine), ".not-ours.part"])


def _writers(originals):
    p, run = originals["packing"], originals["run"]
    out = {"packings": lambda path: pyjam.save(path, [p]), "shear-run": lambda path: run.save(path),
           "store": lambda path: ens.StoreWriter(path).close(),
           "export": lambda path: _export(originals, path)}
    try:
        import gsd  # noqa: F401
        out["gsd"] = lambda path: pyjam.save_gsd(path, [p])
    except ImportError:
        pass
    return out


def _export(originals, path):
    src = os.path.join(os.path.dirname(path), "src-packings.h5")
    if not os.path.exists(src):
        pyjam.save(src, [originals["packing"]])
    rc, out, err = run_cli(["export", src, "-o", str(path)])
    if rc == 2:
        raise ValueError(err)
    assert rc == 0, err


@pytest.mark.parametrize("kind", ["packings", "shear-run", "gsd", "store", "export"])
def test_non_regular_targets_are_refused(tmp_path, originals, kind):
    """Defect 2: as root, pyjam.save("/dev/null") renamed a temporary over the device node."""
    write = _writers(originals).get(kind) or pytest.skip("needs gsd")
    if kind == "export":
        pytest.importorskip("gsd")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    targets = [(fifo, stat.S_ISFIFO, "FIFO")]
    (tmp_path / "adir").mkdir()
    targets.append((tmp_path / "adir", stat.S_ISDIR, "directory"))
    if os.geteuid() == 0:                                 # the defect: root may replace a device node
        dev = tmp_path / "null"
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        targets.append((dev, stat.S_ISCHR, "character device"))
    for target, is_kind, what in targets:
        with pytest.raises(ValueError, match=what):
            write(target)
        assert is_kind(os.stat(target).st_mode)
        link = tmp_path / f"link-to-{target.name}"
        link.symlink_to(target)
        with pytest.raises(ValueError, match=what):
            write(link)
        assert link.is_symlink() and is_kind(os.stat(target).st_mode)
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".part") or n.endswith(LOCK_SUFFIX)]


@pytest.mark.parametrize("kind", ["packings", "shear-run", "gsd", "store"])
def test_a_writer_through_a_symlink_writes_the_real_file_and_keeps_the_link(tmp_path, originals, kind):
    """Defect 3: the atomic rename replaced a symlink with a copy (a store was forked, bypassing its lock)."""
    write = _writers(originals).get(kind) or pytest.skip("needs gsd")
    real = tmp_path / "data" / "real.out"
    real.parent.mkdir()
    write(real)
    before = os.stat(real).st_ino
    link = tmp_path / "link.out"
    link.symlink_to(os.path.relpath(real, tmp_path))
    write(link)
    assert link.is_symlink() and os.readlink(link) == os.path.relpath(real, tmp_path)
    assert os.stat(real).st_ino != before or kind == "store"          # rewritten in place of the target
    assert file_kind(real) == {"export": "gsd"}.get(kind, kind)
    assert os.listdir(tmp_path) == sorted(["data", "link.out"]) or sorted(os.listdir(tmp_path)) == ["data",
                                                                                                   "link.out"]
    assert not [n for n in os.listdir(real.parent) if n.startswith("link")]      # the lock etc. are the real file's


# --------------------------------------------------------------------------------------------------
# kill -9 of every writer at random moments
# --------------------------------------------------------------------------------------------------
_PRELUDE = """
import sys
import numpy as np
import pyjam
path = sys.argv[1]
p = pyjam.random_packing("ellipse", 1.5, 1500, 0.85, 1)
"""

_LOOPS = {
    "packings": """
print("ready", flush=True)
k = 0
while True:
    p.info = {"version": k}
    pyjam.save(path, [p] * 6, history=False)
    print("saved", k, flush=True)
    k += 1
""",
    "shear-run": """
q, _ = pyjam.minimize(pyjam.random_packing("disk", 1.0, 12, 0.9, 0), ftol=1e-10)
run = pyjam.shear_run(q, 0.01, 0.01, modulus=False, ftol=1e-10, snapshot_every=1)
m = 400
run.snapshots = {"step": np.arange(m), "strain": np.zeros(m), "positions": np.zeros((m, 1500, 2)),
                 "angles": np.zeros((m, 1500))}
print("ready", flush=True)
k = 0
while True:
    run.params["minimize_options"] = {"version": k}
    run.save(path)
    print("saved", k, flush=True)
    k += 1
""",
    "gsd": """
frames = [p] * 8
print("ready", flush=True)
k = 0
while True:
    p.info = {"version": k}
    pyjam.save_gsd(path, frames)
    print("saved", k, flush=True)
    k += 1
""",
    "store": """
from pyjam.ensemble import StoreWriter, Task
from pyjam.ensemble.kinds import Outcome
from pyjam.ensemble.store import TaskResult
from pyjam.io import encode_packing

enc = encode_packing(p, history=False, scalars=False)
w = StoreWriter(path, merge_every=1)            # every write: a journal entry, then a merge
print("ready", flush=True)
k = sum(w.counts().values())                    # resumed: continue after the tasks stored
while True:
    t = Task("note", {"k": k}, None)
    w.write(TaskResult(t.spec(), Outcome(values={"k": k, "x": np.arange(2000.0)}, packings={"p": enc}), {}))
    print("saved", k, flush=True)
    k += 1
""",
}


def _temporaries(d):
    out = []
    for root, _, names in os.walk(d):
        out += [os.path.join(root, n) for n in names if n.endswith(".part")]
    return out


def _check_intact(kind, path, done):
    """The file under the real name is a complete version: the old or the new one."""
    if kind == "packings":
        ps = pyjam.load(path, strict=True)
        assert len(ps) == 6 and len({p.info["version"] for p in ps}) == 1
        assert ps[0].info["version"] in (done - 1, done)
    elif kind == "shear-run":
        run = pyjam.ShearRun.load(path)
        assert run.params["minimize_options"]["version"] in (done - 1, done)
    elif kind == "gsd":
        frames = pyjam.load_gsd(path)
        assert len(frames) == 8 and frames[0].info["version"] in (done - 1, done)
    else:
        with ens.Store(path) as s:
            recs = list(s.records())
            assert not s.damaged, s.damaged
            ks = sorted(r.values["k"] for r in recs)
            assert ks == list(range(len(ks))) and len(ks) in (done, done + 1)
            for r in recs:
                r.packing("p")


@pytest.mark.parametrize("kind", ["packings", "shear-run", "gsd", "store"])
def test_a_kill_at_any_moment_leaves_the_old_or_the_new_file_and_no_temporary_after_the_next_write(
        tmp_path, kind, originals):
    if kind == "gsd":
        pytest.importorskip("gsd")
    path = tmp_path / "target.out"
    script = textwrap.dedent(_PRELUDE) + textwrap.dedent(_LOOPS[kind])
    rng = np.random.default_rng({"packings": 1, "shear-run": 2, "gsd": 3, "store": 4}[kind])
    left, kills = 0, 0
    for _ in range(8):
        proc = subprocess.Popen([sys.executable, "-c", script, str(path)], stdout=subprocess.PIPE, text=True,
                                cwd=tmp_path)
        try:
            assert proc.stdout.readline().strip() == "ready"
            assert proc.stdout.readline().startswith("saved")       # one write done: time the next one
            t0 = time.monotonic()
            line = proc.stdout.readline()
            assert line.startswith("saved")
            one = time.monotonic() - t0
            done = int(line.split()[1]) + 1
            time.sleep(rng.uniform(0.0, 1.0) * one)           # a random moment of a write (by pace, not clock)
        finally:
            proc.kill()
            proc.wait()
        rest = proc.stdout.read().split()
        done += rest.count("saved")
        proc.stdout.close()
        kills += 1
        temps = _temporaries(tmp_path)
        left += bool(temps)
        for t in temps:                                        # recognisably the temporary of the target
            name = os.path.basename(t)
            assert atomic.is_temporary(name) and (name.startswith(".target.out.") or
                                                  os.path.dirname(t).endswith(JOURNAL_SUFFIX)), t
        _check_intact(kind, path, done)                        # (a store: as a reader sees it meanwhile)
        if left >= 2 and kills >= 3:
            break
    assert left > 0, "no kill landed inside a write: the test exercised nothing"
    # the next write (for a store: the next writer to open it) leaves no temporary
    if kind == "store":
        with ens.StoreWriter(path):
            pass
        _check_intact(kind, path, done)
        assert sorted(os.listdir(tmp_path)) == ["target.out"]
    else:
        _writers(originals)[kind](path)
        assert sorted(os.listdir(tmp_path)) == ["target.out"]
