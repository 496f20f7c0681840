"""Helpers of the command-line tests (tests/cli/): run ``pyjam.cli.main`` in-process with captured output, or
``python -m pyjam`` in a subprocess."""
import io as _io
import signal
import subprocess
import sys

import pytest

from pyjam.cli import main


PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_main(argv):
    """main(argv) with stdout and stderr captured: (rc, stdout, stderr)."""
    mp = pytest.MonkeyPatch()
    out, err = _io.StringIO(), _io.StringIO()
    mp.setattr(sys, "stdout", out)
    mp.setattr(sys, "stderr", err)
    try:
        rc = main(argv)
    finally:
        mp.undo()
    return rc, out.getvalue(), err.getvalue()


def pyjam_subprocess(args, cwd, **kw):
    """``python -m pyjam ARGS`` from a temporary directory (so that the source tree is not on sys.path)."""
    return subprocess.run([sys.executable, "-m", "pyjam", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd, **kw)


def sigint_default():
    """In the child before exec: SIGINT to its default, so Python installs its KeyboardInterrupt handler even
    when the tests run as a background job of a non-interactive shell (which starts them with SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
