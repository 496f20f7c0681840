"""Helpers of the command-line tests (tests/cli/): ``run_main(argv)`` is ``cli_capture.run_cli`` (``pyjam.cli.main``
in this process: exit code, stdout, stderr); ``python -m pyjam`` in a subprocess."""
import signal
import subprocess
import sys

from cli_capture import run_cli as run_main  # noqa: E402,F401  (tests/ is on sys.path)


PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def pyjam_subprocess(args, cwd, **kw):
    """``python -m pyjam ARGS`` from a temporary directory (so that the source tree is not on sys.path)."""
    return subprocess.run([sys.executable, "-m", "pyjam", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd, **kw)


def sigint_default():
    """In the child before exec: SIGINT to its default, so Python installs its KeyboardInterrupt handler even
    when the tests run as a background job of a non-interactive shell (which starts them with SIGINT ignored)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
