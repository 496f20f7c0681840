"""pyjam.io.store_format: a result store's on-disk encoding and its snapshot reader (docs/file-format.md).

The writer's logic (lock, journal, merge) is tested in tests/test_store.py, the engine in tests/test_ensemble.py.
"""
import json
import os

import h5py
import numpy as np
import pytest

import pyjam
import pyjam.cli
from pyjam import ensemble as ens
from pyjam.ensemble.kinds import Outcome
from pyjam.ensemble.store import TaskResult
from pyjam.io.store_format import JOURNAL_SUFFIX, LOCK_SUFFIX, StoreSnapshot, key_of

from ensemble_helpers import mixed_values  # noqa: E402  (tests/ is on sys.path)


def small_grid(seeds="0-3"):
    return ens.jam_tasks("disk", [1.0], 24, seeds)


def _result(kind, params, values=None, packings=None, status="ok"):
    t = ens.Task(kind, params, None)
    return t, TaskResult(t.spec(), Outcome(values=values or {}, packings=packings or {}, ok=status == "ok"), {})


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


def test_the_key_is_the_hash_of_the_stored_spec_text():
    t = ens.Task("jam", {"shape": "disk", "alpha": 1.0, "n": 24, "seed": 3}, None)
    assert key_of(ens.canonical_json(t.spec())) == t.key == ens.task_key(t.kind, t.params, t.source)


def test_changed_values_are_detected_by_the_task_checksum(tmp_path):
    """Defect 4 (stores): a value changed after writing is a damaged task, not a silent wrong number."""
    path = tmp_path / "s.h5"
    tasks = small_grid("0-1")
    ens.run(tasks, path, executor="serial")
    with h5py.File(path, "a") as f:
        v = f["tasks"][tasks[0].key]["values"]
        js = json.loads(v.attrs["json"])
        js["phi_J"] *= 1 + 1e-12
        v.attrs["json"] = json.dumps(js)
        f["tasks"][tasks[1].key]["packings/packing/positions"][0, 0] += 1e-12
    with ens.Store(path) as s:
        with pytest.raises(ValueError, match="values do not match their checksum"):
            s.record(tasks[0].key)
        with pytest.raises(ValueError, match="do not match their checksum"):
            s.record(tasks[1].key).packing()
    with pytest.warns(pyjam.io.BadGroupWarning, match="checksum"):
        assert pyjam.load(path) == []


def test_groups_without_checksums_still_load(tmp_path):
    """Stores written before the checksums existed are read unchecked."""
    path = tmp_path / "s.h5"
    tasks = small_grid("0")
    ens.run(tasks, path, executor="serial")
    before = pyjam.load(path)[0]
    with h5py.File(path, "a") as f:
        g = f["tasks"][tasks[0].key]
        del g.attrs["checksum"]
        del g["packings/packing"].attrs["checksum"]
    (p,) = pyjam.load(path, strict=True)
    assert p.positions.tobytes() == before.positions.tobytes() and p.energy() == before.energy()


def test_integers_beyond_int64_are_stored_exactly(tmp_path):
    """Defect 5: a seed >= 2^64 crashed the store's writer (TypeError, after the jam ran)."""
    path = tmp_path / "s.h5"
    big = 2 ** 64 + 5
    p = pyjam.random_packing("disk", 1.0, 12, 0.5, 0)
    t, res = _result("note", {"seed": big, "n": 12, "neg": -(2 ** 70)}, values={"seed": big, "list": [big, 1]},
                     packings={"p": p})
    with ens.StoreWriter(path) as w:
        w.write(res)
    with ens.Store(path) as s:
        r = s.record(t.key)
        assert r.params["seed"] == big and r.values["seed"] == big and r.values["list"] == [big, 1]
        assert r.packing("p").positions.tobytes() == p.positions.tobytes()
    with h5py.File(path, "r") as f:
        a = f["tasks"][t.key].attrs
        assert "seed" not in a and "neg" not in a and int(a["n"]) == 12     # browsing copies: only what fits


def test_a_snapshot_through_a_symlink_sees_the_journal_of_the_real_store(tmp_path):
    path = tmp_path / "real.h5"
    link = tmp_path / "link.h5"
    link.symlink_to("real.h5")
    t, res = _result("note", {"k": 1}, values={"x": 1.5})
    w = ens.StoreWriter(path, merge_every=100)
    try:
        w.write(res)                                     # in the journal only
        assert os.listdir(str(path) + JOURNAL_SUFFIX) == [t.key + ".h5"]
        with StoreSnapshot(link) as s:
            assert s.record(t.key).values == {"x": 1.5}
    finally:
        w.close()
    assert not os.path.exists(str(path) + LOCK_SUFFIX)


def test_a_damaged_journal_entry_is_named(tmp_path):
    path = tmp_path / "s.h5"
    t, res = _result("note", {"k": 1}, values={"x": 1.5})
    w = ens.StoreWriter(path, merge_every=100)
    try:
        entry = w.journal + f"/{t.key}.h5"
        w.write(res)
        data = open(entry, "rb").read()
        with open(entry, "wb") as f:
            f.write(data[: len(data) // 2])
        with ens.Store(path) as s:
            assert t.key not in s and "journal entry unreadable" in s.damaged[t.key]
            assert "truncated" in s.damaged[t.key]
    finally:
        with pytest.warns(RuntimeWarning, match="unreadable, left in place"):
            w.close()
