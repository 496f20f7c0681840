"""pyjam.io.files: the kinds of file, the read rule and the replace rule (issue 16, defects 1, 5, 7).

Rule: no writer replaces a file it cannot identify as its own kind. ``pyjam.save``, ``ShearRun.save``,
``pyjam.save_gsd`` and ``pyjam export`` write a new name, an empty file or a file of their own kind;
anything else is a ValueError naming the path and what it is (``overwrite=True`` forces it).
"""
import os
import warnings

import pytest

import pyjam
import pyjam.cli
from pyjam import ensemble as ens
from pyjam.io.files import check_replaceable, describe, file_kind

from cli_capture import run_cli  # noqa: E402  (tests/ is on sys.path)

OWN = {"packings": "packings.h5", "shear-run": "run.h5", "gsd": "p.gsd"}
WHAT = {"store.h5": "a pyjam result store", "packings.h5": "a pyjam packing file", "run.h5": "a pyjam shear-run file",
        "p.gsd": "a GSD file", "foreign.h5": "an HDF5 file of another program", "notes.txt": "a text file",
        "blob.bin": "a file of another kind"}


def _needs_gsd(kind):
    if kind == "gsd":
        pytest.importorskip("gsd")


def test_file_kind_knows_every_kind_and_describe_says_what_a_file_is(victims):
    pytest.importorskip("gsd")
    assert {name: file_kind(victims[name]) for name in ("store.h5", "packings.h5", "run.h5", "p.gsd")} == \
        {"store.h5": "store", "packings.h5": "packings", "run.h5": "shear-run", "p.gsd": "gsd"}
    with pytest.raises(ValueError, match="not a pyjam file"):
        file_kind(victims["foreign.h5"])
    with pytest.raises(ValueError, match="not an HDF5 file .a text file"):
        file_kind(victims["notes.txt"])
    with pytest.raises(FileNotFoundError):
        file_kind(victims["notes.txt"].parent / "missing.h5")
    for name, what in WHAT.items():
        assert describe(victims[name]).startswith(what), name
    empty = victims["notes.txt"].parent / "empty"
    empty.write_bytes(b"")
    assert describe(empty) == "an empty file" and describe(empty.parent) == "a directory"


@pytest.mark.parametrize("kind", ["packings", "shear-run", "gsd"])
def test_no_writer_replaces_a_file_of_another_kind(victims, writers, kind):
    """Defect 1: save / ShearRun.save / save_gsd replaced a store, a foreign HDF5 file or a text file silently."""
    _needs_gsd(kind)
    write = writers[kind]
    for name, path in victims.items():
        if name == OWN[kind]:
            continue
        before = path.read_bytes()
        with pytest.raises(ValueError) as exc:
            write(path)
        msg = str(exc.value)
        assert str(path) in msg and WHAT[name] in msg and "overwrite=True" in msg, msg
        assert path.read_bytes() == before
    if "store.h5" in victims:
        with pytest.raises(ValueError, match="to replace it; a store is otherwise replaced only by its own writer, "
                                             "with fresh=True / --fresh"):
            write(victims["store.h5"])
    # its own kind, an empty file, a new name: written
    own = victims[OWN[kind]]
    write(own)
    assert file_kind(own) == kind and sorted(os.listdir(own.parent)) == sorted(victims)
    empty = own.parent / "empty.out"
    empty.write_bytes(b"")
    write(empty)
    assert file_kind(empty) == kind
    assert write(own.parent / "new.out") == str(own.parent / "new.out")
    # forced: overwrite=True replaces any regular file
    write(victims["notes.txt"], overwrite=True)
    assert file_kind(victims["notes.txt"]) == kind


def test_append_mode_writes_into_packing_files_only(victims, originals):
    for name in ("run.h5", "store.h5"):
        before = victims[name].read_bytes()
        with pytest.raises(ValueError, match="appends to packing files only"):
            pyjam.save(victims[name], [originals["packing"]], mode="a")
        assert victims[name].read_bytes() == before
    pyjam.save(victims["packings.h5"], [originals["packing"]], mode="a")
    assert len(pyjam.load(victims["packings.h5"])) == 2


def test_check_replaceable_names_the_path_and_offers_the_hint(victims):
    with pytest.raises(ValueError, match=r"notes.txt exists and is a text file; refusing to replace it with a GSD "
                                         r"file \(choose another path, or remove it yourself to replace it\)"):
        check_replaceable(victims["notes.txt"], "gsd", hint="remove it yourself")
    assert check_replaceable(victims["run.h5"], "shear-run") == str(victims["run.h5"])


def test_export_never_replaces_its_input_nor_a_file_of_another_kind(victims):
    """Defect 1: `pyjam export run.h5 -o run.h5` overwrote its own input store (exit 0, "wrote run.h5")."""
    pytest.importorskip("gsd")
    store, packings = victims["store.h5"], victims["packings.h5"]
    for src in (store, packings):
        before = src.read_bytes()
        rc, out, err = run_cli(["export", str(src), "-o", str(src)])
        assert rc == 2 and "is the input file" in err and src.read_bytes() == before, err
    link = store.parent / "alias.h5"
    link.symlink_to(store.name)
    rc, out, err = run_cli(["export", str(link), "-o", str(store)])
    assert rc == 2 and "is the input file" in err
    for name in ("run.h5", "notes.txt", "foreign.h5", "store.h5"):
        before = victims[name].read_bytes()
        rc, out, err = run_cli(["export", str(packings), "-o", str(victims[name])])
        assert rc == 2 and WHAT[name] in err and victims[name].read_bytes() == before, err
    rc, out, err = run_cli(["export", str(store), "-o", str(victims["p.gsd"])])      # a GSD file: replaced
    assert rc == 0 and len(pyjam.load_gsd(victims["p.gsd"])) == 2


def test_truncated_files_are_called_truncated_at_every_offset(victims):
    """Defect 7: a truncated store was reported as "locked by another process" (HDF5's 'sblock' has 'lock')."""
    data = victims["store.h5"].read_bytes()
    cut = victims["store.h5"].parent / "cut.h5"
    for n in range(1, len(data), max(1, len(data) // 23)):
        cut.write_bytes(data[:n])
        for read in (lambda: ens.Store(cut), lambda: pyjam.load(cut), lambda: file_kind(cut)):
            with pytest.raises(ValueError) as exc:
                read()
            msg = str(exc.value)
            assert "locked" not in msg and ("truncated" in msg or "not an HDF5 file" in msg), (n, msg)
        rc, out, err = run_cli(["info", str(cut)])
        assert rc == 2 and "truncated" in err or "not an HDF5 file" in err
        assert cut.read_bytes() == data[:n]               # left untouched


def _flip(data, off):
    d = bytearray(data)
    for k in range(off, min(off + 8, len(d))):
        d[k] ^= 0xFF
    return bytes(d)


@pytest.mark.parametrize("name", ["store.h5", "packings.h5", "run.h5"])
def test_a_damaged_file_is_a_value_error_everywhere(victims, name):
    """Defect 5: a store with a damaged B-tree made `pyjam info`, pyjam.load and Store raise RuntimeError (or
    KeyError, OSError) instead of the documented ValueError. Every reader, at damage spread over the file."""
    data = victims[name].read_bytes()
    path = victims[name].parent / "damaged.h5"
    readers = {"store.h5": (lambda: pyjam.load(path), lambda: list(ens.Store(path).records())),
               "packings.h5": (lambda: pyjam.load(path),),
               "run.h5": (lambda: pyjam.ShearRun.load(path),)}[name]
    bad, seen = [], 0
    for off in range(0, len(data), len(data) // 100 | 1):       # 100 places spread over the file
        path.write_bytes(_flip(data, off))
        for read in readers:
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")            # damaged groups skipped with a warning: fine
                    read()
                seen += any(issubclass(w.category, pyjam.io.BadGroupWarning) for w in caught)
            except ValueError:
                seen += 1
            except Exception as e:  # noqa: BLE001 - what the test is about
                bad.append((off, repr(e)))
        if off % 4 == 0:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rc, out, err = run_cli(["info", str(path)])
            if rc not in (0, 2) or "Traceback" in err:
                bad.append((off, "info", rc, err[-200:]))
    assert not bad, bad[:5]
    assert seen > 20                                       # the damage was seen (refused, or a group skipped)


def test_info_describes_every_kind(victims, capsys):
    """Defect 7: `pyjam info` on a ShearRun.save file said "not a pyjam file"."""
    rc, out, err = run_cli(["info", str(victims["run.h5"])])
    assert rc == 0, err
    assert "shear run, disk alpha=1 N=12" in out and "3 of 3 steps of dgamma=0.01" in out and "G=" in out
    if "p.gsd" in victims:
        rc, out, err = run_cli(["info", str(victims["p.gsd"])])
        assert rc == 0 and "GSD file, 1 frame(s): disk alpha=1 N=12" in out, err
    rc, out, err = run_cli(["info", str(victims["notes.txt"])])
    assert rc == 2 and "not an HDF5 file (a text file" in err
    with pytest.raises(ValueError, match="is a pyjam shear-run file, not a packing file nor a result store: read it "
                                         "with pyjam.ShearRun.load"):
        pyjam.load(victims["run.h5"])


@pytest.mark.parametrize("stage", ["is_hdf5", "open"])
def test_a_file_that_vanishes_while_it_is_opened_is_missing_not_damaged(tmp_path, monkeypatch, stage):
    """A store's journal entry can be merged away between a reader's listing and its open: FileNotFoundError."""
    import h5py

    from pyjam.io import files
    path = tmp_path / "gone.h5"
    pyjam.save(path, [pyjam.random_packing("disk", 1.0, 12, 0.5, 1)])
    real_is_hdf5, real_file = h5py.is_hdf5, h5py.File

    def vanish_then(fn):
        def wrapped(*args, **kwargs):
            os.unlink(path)
            return fn(*args, **kwargs)
        return wrapped

    if stage == "is_hdf5":
        monkeypatch.setattr(h5py, "is_hdf5", vanish_then(real_is_hdf5))
    else:
        monkeypatch.setattr(h5py, "File", vanish_then(real_file))
    with pytest.raises(FileNotFoundError):
        files.open_for_reading(path)
