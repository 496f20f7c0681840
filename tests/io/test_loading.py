"""pyjam.io.loading: ``pyjam.load`` of a packing file or a result store (read through io's own store reader)."""
import numpy as np
import pytest

import pyjam
from pyjam import ensemble as ens


def test_store_is_read_by_load(tmp_path):
    """load() of a result store gives the onset packings of its successful jam tasks."""
    from pyjam import ensemble as ens
    tasks = ens.jam_tasks("disk", [1.0], 24, [2, 1])
    ens.run(tasks, tmp_path / "s.h5", executor="serial")
    back = pyjam.load(tmp_path / "s.h5")
    assert [p.jam_result.seed for p in back] == [1, 2]            # ordered by seed
    direct = pyjam.jam("disk", 1.0, 24, 1, 1e-12)
    np.testing.assert_array_equal(back[0].positions, direct.positions)
    assert pyjam.io.file_kind(tmp_path / "s.h5") == "store"


def test_load_names_the_reader_of_other_kinds(victims):
    with pytest.raises(ValueError, match="shear-run file, not a packing file nor a result store: read it with "
                                         "pyjam.ShearRun.load"):
        pyjam.load(victims["run.h5"])
    if "p.gsd" in victims:
        with pytest.raises(ValueError, match="GSD file, .* read it with pyjam.load_gsd"):
            pyjam.load(victims["p.gsd"])
    with pytest.raises(ValueError, match="not a pyjam file"):
        pyjam.load(victims["foreign.h5"])
    with pytest.raises(FileNotFoundError, match="no such file"):
        pyjam.load(victims["run.h5"].parent / "missing.h5")


def test_load_reads_a_store_being_written_with_its_journal(tmp_path):
    path = tmp_path / "s.h5"
    tasks = ens.jam_tasks("disk", [1.0], 24, [0])
    ens.run(tasks, path, executor="serial")
    (ref,) = pyjam.load(path)
    w = ens.StoreWriter(path, merge_every=100)
    try:
        ens.run(ens.jam_tasks("disk", [1.0], 24, [1]), w, executor="serial")    # into the journal, not merged
        back = pyjam.load(path)
        assert [p.jam_result.seed for p in back] == [0, 1]
        np.testing.assert_array_equal(back[0].positions, ref.positions)
    finally:
        w.close()

