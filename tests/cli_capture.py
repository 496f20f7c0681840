"""``run_cli(argv)``: ``pyjam.cli.main(argv)`` in this process, returning (exit code, stdout, stderr)."""
import io
import sys

import pytest

import pyjam.cli


def run_cli(argv):
    mp = pytest.MonkeyPatch()
    out, err = io.StringIO(), io.StringIO()
    mp.setattr(sys, "stdout", out)
    mp.setattr(sys, "stderr", err)
    try:
        rc = pyjam.cli.main(argv)
    finally:
        mp.undo()
    return rc, out.getvalue(), err.getvalue()
