"""Fixtures of the command-line tests: two small stores made by ``pyjam jam`` (computed once for tests/cli/)."""

import pytest

from cli_helpers import run_main  # noqa: E402  (tests/ is on sys.path)


@pytest.fixture(scope="package")
def jam_file(tmp_path_factory):
    """`pyjam jam --shape disk -n 24 --seed 1 --count 2 -o FILE --quiet`: (path, rc, stdout, stderr)."""
    path = tmp_path_factory.mktemp("cli") / "disks.h5"
    rc, out, err = run_main(["jam", "--shape", "disk", "-n", "24", "--seed", "1", "--count", "2",
                             "-o", str(path), "--quiet"])
    return path, rc, out, err


@pytest.fixture(scope="package")
def disk_file(tmp_path_factory):
    """The same with an explicit ``--alpha 1`` (input for the ``info`` and ``show`` tests)."""
    path = tmp_path_factory.mktemp("cli") / "disks-a1.h5"
    rc, out, err = run_main(["jam", "--shape", "disk", "--alpha", "1", "-n", "24", "--seed", "1", "--count", "2",
                             "-o", str(path), "--quiet"])
    assert rc == 0, out + err
    return path
