"""The Hessian's block assembly (``EnergyModel.hessian_blocks``, one Fortran pass into a fixed pattern).

What is checked, for every shape and alpha in {1, 1 + 1e-9, 1.002, 1.5, 2 (dimers)}:

* the assembled exact Hessian equals the COO Hessian (``hessian_coo``, itself checked against
  central differences of the gradient in ``test_hessian.py``), in the minimizer's scaled
  coordinates (theta rows and columns divided by the rotation length), in any block order;
* the Gauss-Newton matrix equals ``J^T J`` built independently here from the contact records
  (``dh/dr_i = -F_ij / h``, ``dh/dtheta = -tau / h``);
* with the rattler threshold, the rattlers' blocks are Gauss-Newton's and decoupled from the rest
  (the rule of the Python split the Fortran replaced, written out here);
* a contact the pattern lacks is reported (nothing assembled) and the pattern of the reported
  contacts then holds every contact.
"""
import numpy as np
import pytest
import scipy.sparse as sp

import pyjam
from pyjam.linalg import BlockPattern
from pyjam.testing import dense_packing

SHAPES = [("disk", 1.0), ("ellipse", 1.0), ("ellipse", 1.0 + 1e-9), ("ellipse", 1.002), ("ellipse", 1.5),
          ("dimer", 1.0 + 1e-9), ("dimer", 1.002), ("dimer", 1.5), ("dimer", 2.0)]


def coo_hessian(model, q_raw):
    rows, cols, vals, *_ = model.hessian_coo(q_raw)
    m = q_raw.size
    return sp.coo_array((vals, (rows, cols)), shape=(m, m)).toarray()


def scaled_state(p, seed=0):
    """Raw coordinates, the minimizer's scaled coordinates for random rotation lengths, and the scale."""
    rng = np.random.default_rng(seed)
    q_raw = np.ascontiguousarray(p.coordinates())
    rl = 0.5 + 1.5 * rng.random(p.n)
    q = q_raw.copy()
    s = np.ones(q.shape)
    if p.rotational:
        q[:, 2] = rl * q_raw[:, 2]
        s[:, 2] = 1.0 / rl
    return q_raw, q, rl, s.ravel()


def reference_gauss_newton(model, q, rl, s):
    """J^T J over the contacts with h > 0, from the contact records (scaled coordinates)."""
    n, nd = q.shape
    raw = q.copy()
    if nd == 3:
        raw[:, 2] = q[:, 2] / rl
    c = model.contacts(raw, np.ones(n))
    keep = c["overlap"] > 0.0
    h = c["overlap"][keep]
    f = c["force"][keep] / h[:, None]
    i, j = c["i"][keep], c["j"][keep]
    J = np.zeros((h.size, q.size))
    r = np.arange(h.size)
    np.add.at(J, (r, nd * i), -f[:, 0])
    np.add.at(J, (r, nd * i + 1), -f[:, 1])
    np.add.at(J, (r, nd * j), f[:, 0])
    np.add.at(J, (r, nd * j + 1), f[:, 1])
    if nd == 3:
        np.add.at(J, (r, nd * i + 2), -c["torque_i"][keep] / h)
        np.add.at(J, (r, nd * j + 2), -c["torque_j"][keep] / h)
    J *= s[None, :]
    return J.T @ J, c


def pattern_of_contacts(model, q, rl, nd, perm=None):
    c = model.contacts(q, rl)
    return BlockPattern(model.n, nd, c["i"], c["j"], perm=perm)


@pytest.mark.parametrize("shape, alpha", SHAPES)
def test_block_hessian_equals_the_coo_hessian_and_gauss_newton_equals_jtj(shape, alpha):
    p = dense_packing(shape, alpha, n=30, phi=0.9, seed=3, strain=0.17)
    model = p.model()
    q_raw, q, rl, s = scaled_state(p)
    nd = p.dof_per_particle
    H = coo_hessian(model, q_raw) * s[:, None] * s[None, :]
    assert np.max(np.abs(H)) > 0.1
    for perm in (None, np.random.default_rng(1).permutation(p.n)):
        pattern = pattern_of_contacts(model, q, rl, nd, perm)
        hb = model.hessian_blocks(q, rl, pattern, 0)
        assert hb["missing"] == 0 and not hb["rattlers"].any()
        Hb = pattern.to_sparse(hb["hx"]).toarray()
        scale = np.max(np.abs(H))
        np.testing.assert_allclose(Hb, H, rtol=0, atol=1e-14 * scale)
        assert hb["hmax"] == np.max(np.abs(np.diag(Hb)))
        G, _ = reference_gauss_newton(model, q, rl, s)
        Gb = pattern.to_sparse(hb["gx"]).toarray()
        np.testing.assert_allclose(Gb, G, rtol=0, atol=1e-13 * np.max(np.abs(G)))
        assert hb["gmax"] == np.max(np.abs(np.diag(Gb)))


@pytest.mark.parametrize("shape, alpha", [("disk", 1.0), ("ellipse", 1.002), ("dimer", 1.5)])
def test_rattlers_take_decoupled_gauss_newton_blocks(shape, alpha):
    p = dense_packing(shape, alpha, n=42, phi=0.62, seed=2)          # sparse contacts: many rattlers
    model = p.model()
    q_raw, q, rl, s = scaled_state(p)
    nd = p.dof_per_particle
    pattern = pattern_of_contacts(model, q, rl, nd)
    hb = model.hessian_blocks(q, rl, pattern, 3)
    H = coo_hessian(model, q_raw) * s[:, None] * s[None, :]
    G, c = reference_gauss_newton(model, q, rl, s)
    # the rattlers: recursively fewer than 3 contacts
    i, j = c["i"], c["j"]
    alive = np.ones(i.size, dtype=bool)
    rattler = np.zeros(p.n, dtype=bool)
    while True:
        counts = np.bincount(i[alive], minlength=p.n) + np.bincount(j[alive], minlength=p.n)
        new = (~rattler) & (counts < 3)
        if not new.any():
            break
        rattler |= new
        alive &= ~(rattler[i] | rattler[j])
    assert rattler.any() and not rattler.all()
    np.testing.assert_array_equal(hb["rattlers"], rattler)
    mask = np.repeat(rattler, nd)
    want = np.where(~mask[:, None] & ~mask[None, :], H, 0.0) + np.where(mask[:, None] & mask[None, :], G, 0.0)
    Hb = pattern.to_sparse(hb["hx"]).toarray()
    np.testing.assert_allclose(Hb, want, rtol=0, atol=1e-13 * np.max(np.abs(H)))


def test_missing_contacts_are_reported_and_the_new_pattern_holds_them():
    p = dense_packing("ellipse", 1.5, n=30, phi=0.85, seed=4)
    model = p.model()
    _, q, rl, _ = scaled_state(p)
    empty = BlockPattern(p.n, 3, [], [])
    hb = model.hessian_blocks(q, rl, empty, 0)
    c = model.contacts(q, rl)
    assert hb["missing"] == len(c["i"]) > 0
    i, j = hb["contacts"]
    assert set(zip(np.minimum(i, j), np.maximum(i, j))) == set(zip(np.minimum(c["i"], c["j"]),
                                                                   np.maximum(c["i"], c["j"])))
    full = BlockPattern(p.n, 3, i, j)
    assert model.hessian_blocks(q, rl, full, 0)["missing"] == 0


def test_hessian_blocks_validates_its_pattern():
    p = dense_packing("disk", 1.0, n=21, phi=0.85, seed=1)
    model = p.model()
    q = np.ascontiguousarray(p.coordinates())
    with pytest.raises(ValueError, match="pattern must have 21 blocks of 2"):
        model.hessian_blocks(q, np.ones(p.n), BlockPattern(p.n, 3, [], []))
    with pytest.raises(ValueError, match="rot_len"):
        model.hessian_blocks(q, np.ones(p.n + 1), BlockPattern(p.n, 2, [], []))


def test_the_block_hessian_of_a_relaxed_packing_is_its_hessian():
    """On a relaxed jammed packing (the states Newton works on): blocks = COO, positive semi-definite."""
    p = pyjam.testing.jammed_packing("ellipse", 1.5, 42, 1)
    model = p.model()
    q_raw, q, rl, s = scaled_state(p)
    pattern = pattern_of_contacts(model, q, rl, 3)
    hb = model.hessian_blocks(q, rl, pattern, 0)
    H = coo_hessian(model, q_raw) * s[:, None] * s[None, :]
    Hb = pattern.to_sparse(hb["hx"]).toarray()
    np.testing.assert_allclose(Hb, H, rtol=0, atol=1e-14 * np.max(np.abs(H)))
    assert np.linalg.eigvalsh(Hb)[0] > -1e-10 * hb["hmax"]
