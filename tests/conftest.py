"""Shared configuration. Puts tests/ on sys.path for the helper modules (oracles).

Reusable helpers (reference computations, seed searches, cached jammed states)
live in the installed module :mod:`pyjam.testing`.
"""
import os
import sys

# One BLAS thread: on a shared 2-core machine OpenBLAS threads spin against other
# work and make eigh / L-BFGS 10-90x slower (results are identical).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))


def pytest_configure(config):
    """Every skip is listed with its reason in the summary (``-rs``): none may pass unnoticed."""
    chars = config.option.reportchars or ""
    if "s" not in chars and "a" not in chars and "A" not in chars:
        config.option.reportchars = chars + "s"


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
