"""Shared fixtures. Puts tests/ on sys.path for the helper modules (oracles)."""
import os
import sys

# One BLAS thread: on a shared 2-core machine OpenBLAS threads spin against other
# work and make eigh / L-BFGS 10-90x slower (results are identical).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))

import pyjam  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def dense_packing(shape, alpha, n=30, phi=0.9, seed=1, strain=0.0):
    """A random packing with many (deep and shallow) overlaps."""
    p = pyjam.random_packing(shape, alpha, n, phi, seed)
    p.strain = strain
    return p
