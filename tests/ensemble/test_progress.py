"""pyjam.ensemble.progress: plain lines in a log, a bar on a terminal, results on stdout."""

import io as _io

import pytest

from pyjam import ensemble as ens

from ensemble_helpers import (small_grid)


def test_progress_when_not_a_terminal_is_plain_lines(tmp_path):
    err, out = _io.StringIO(), _io.StringIO()
    prog = ens.Progress("jam", stream=err, out=out, format_result=lambda t, r: f"result {t.params['seed']}",
                        detail_every=0.0)
    ens.run(small_grid("0-2"), tmp_path / "p.h5", executor="serial", progress=prog)
    text = err.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert lines[0] == "jam: 3 task(s), 0 already in the store, 3 to run"
    done = [ln for ln in lines if ln.startswith("[")]
    assert [ln.split("]")[0] for ln in done] == ["[1/3", "[2/3", "[3/3"]
    assert all("tasks/min" in ln and "ETA" in ln for ln in done)
    assert any(ln.startswith("  ... jam disk") and "phi" in ln for ln in lines)    # per-task detail
    assert out.getvalue().splitlines() == ["result 0", "result 1", "result 2"]


def test_progress_on_a_terminal_uses_a_bar(tmp_path):
    pytest.importorskip("tqdm")
    err, out = _io.StringIO(), _io.StringIO()
    prog = ens.Progress("jam", stream=err, out=out, tty=True)
    ens.run(small_grid("0-1"), tmp_path / "p.h5", executor="serial", progress=prog)
    assert "\r" in err.getvalue() and "2/2" in err.getvalue()
