"""Fixtures of the ensemble tests: one small grid (jams, ladders, a chunked shear task) run serially, the
reference every executor must reproduce bit for bit."""

import pytest

from pyjam import ensemble as ens

from ensemble_helpers import grid_with_ladder  # noqa: E402  (tests/ is on sys.path)


@pytest.fixture(scope="package")
def serial_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("serial") / "serial.h5"
    s = ens.run(grid_with_ladder(), path, executor="serial")
    assert s.done == 8 and s.failed == 0 and s.chunks == 2
    return path
