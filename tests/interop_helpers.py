"""Helpers of the GSD and HOOMD-mapping tests (tests/test_interop.py, tests/io/test_gsd.py)."""
import numpy as np

import pyjam


def unwrapped_packing(shape, alpha, strain, n=12, phi=0.7, seed=3, unwrap=True):
    """A random packing with unwrapped positions (shifted by lattice vectors of the sheared box)."""
    p = pyjam.random_packing(shape, alpha, n, phi, seed)
    p.strain = strain
    if unwrap:
        rng = np.random.default_rng(seed)
        kx = rng.integers(-3, 4, p.n)
        ky = rng.integers(-3, 4, p.n)
        p.positions = p.positions + np.column_stack([kx * p.box + ky * strain * p.box, ky * p.box])
    p.info = {"seed": seed, "note": "test", "nested": {"a": [1, 2.5]}}
    return p


def assert_same_packing(q, p):
    assert q.shape == p.shape and q.alpha == p.alpha
    assert q.positions.dtype == np.float64 and q.positions.tobytes() == p.positions.tobytes()
    assert q.angles.tobytes() == p.angles.tobytes()
    assert np.asarray(q.sizes).tobytes() == np.asarray(p.sizes).tobytes()
    assert q.box == p.box and q.strain == p.strain
    assert (q.pw_tol, q.pw_maxit, q.skin) == (p.pw_tol, p.pw_maxit, p.skin)
    assert q.info == {k: v for k, v in p.info.items() if k != "history"}
