"""Shared fixtures. Puts tests/ on sys.path for the helper modules (oracles)."""
import os
import sys

import numpy as np
import pytest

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
