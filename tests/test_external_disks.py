"""pyjam against jammed bidisperse disk packings made by another code (jax-md).

Data: ``tests/data/jaxmd-jammed-disks/`` (its README.md has the provenance):
jax-md 0.2.29, float64 FIRE, compress/decompress to 1e-16 < V/N < 2e-16; the
same model as pyjam's disks (V = 1/2 sum (1 - r/sigma)^2, sigma = (d_i + d_j)/2,
2N/3 of d = 1 and N/3 of d = 1.4, scaled by ``scale``). Each file: a header
``# N <N> L <box> scale <s> phi_J <phi> V/N <v>``, a column line, then rows
``x y diameter species``.

A ``pyjam.Packing("disk", ...)`` built from each file must reproduce the
energy, the packing fraction and the contact network of the README table,
and be force balanced in pyjam's own gradient. The data ship with the tests:
a missing file is a failure, not a skip.
"""

import hashlib
from pathlib import Path

import numpy as np
import pytest

import pyjam

DATA_DIR = Path(__file__).resolve().parent / "data" / "jaxmd-jammed-disks"

# The README's table: file -> (N, phi_J, V/N, N_c, rattlers, z). Hard-coded on
# purpose, so that a change to the data files cannot silently change the oracle.
README_TABLE = {
    "jammed_N120_seed0.txt": (120, 0.840104858398, 1.490964e-16, 229, 5, 3.982609),
    "jammed_N120_seed1.txt": (120, 0.834407730103, 1.666948e-16, 225, 7, 3.982301),
    "jammed_N120_seed2.txt": (120, 0.831682159424, 1.489009e-16, 231, 4, 3.982759),
    "jammed_N120_seed3.txt": (120, 0.840582550049, 1.450031e-16, 223, 8, 3.982143),
    "jammed_N120_seed4.txt": (120, 0.837834259033, 1.409493e-16, 225, 7, 3.982301),
    "jammed_N480_seed0.txt": (480, 0.837753707886, 1.579464e-16, 931, 14, 3.995708),
    "jammed_N480_seed1.txt": (480, 0.839843177795, 1.405991e-16, 915, 22, 3.995633),
    "jammed_N480_seed2.txt": (480, 0.841840866089, 1.074819e-16, 909, 25, 3.995604),
}

# Force balance. Measured (pyjam at the time of writing): max |grad| over
# non-rattlers 7.7e-15 ... 1.2e-14, mean contact force 7.3e-9 ... 9.1e-9, so
# max residual / mean contact force = 0.87e-6 ... 1.41e-6. That is the
# double-precision floor for these data: positions are stored with ~16
# significant digits (|dx| ~ 1e-15), so each contact force (~ overlap ~ 1e-8)
# carries an error ~1e-15 and a sum of ~4 of them ~1e-14. The bounds below keep
# a margin of ~5x over the measured worst case; an unbalanced packing (a missed
# or extra contact, a wrong sigma) gives a residual of order the contact force.
MAX_RESIDUAL_OVER_MEAN_FORCE = 1e-5
MAX_RESIDUAL_ABS = 6e-14


def read_packing(path):
    with open(path) as fh:
        header = fh.readline().split()
    assert header[0] == "#"
    meta = {k: float(v) for k, v in zip(header[1::2], header[2::2])}
    rows = np.loadtxt(path, comments="#")
    return meta, rows


@pytest.fixture(scope="module", params=sorted(README_TABLE))
def external(request):
    meta, rows = read_packing(DATA_DIR / request.param)
    n = int(meta["N"])
    xy, diam = rows[:, :2], rows[:, 2]
    p = pyjam.Packing("disk", 1.0, xy, np.zeros(n), diam, meta["L"])
    return request.param, meta, rows, p, p.contact_statistics()


def test_every_listed_file_is_present_and_unchanged():
    assert (DATA_DIR / "README.md").is_file()
    assert sorted(f.name for f in DATA_DIR.glob("*.txt")) == sorted(README_TABLE)
    sums = dict(reversed(line.split()) for line in (DATA_DIR / "SHA256SUMS").read_text().splitlines())
    assert sorted(sums) == sorted(README_TABLE)
    for name, digest in sums.items():
        assert hashlib.sha256((DATA_DIR / name).read_bytes()).hexdigest() == digest, name


def test_file_matches_readme_and_mixture(external):
    name, meta, rows, p, _ = external
    n, phi, vn, *_ = README_TABLE[name]
    assert meta["N"] == n and rows.shape == (n, 4)
    np.testing.assert_allclose(meta["phi_J"], phi, rtol=0, atol=5e-13)   # table: 12 decimals
    np.testing.assert_allclose(meta["V/N"], vn, rtol=5e-7)             # table: 7 digits
    species = rows[:, 3].astype(int)
    assert np.sum(species == 0) == 2 * n // 3 and np.sum(species == 1) == n // 3
    np.testing.assert_allclose(rows[species == 0, 2], meta["scale"], rtol=1e-15)
    np.testing.assert_allclose(rows[species == 1, 2], 1.4 * meta["scale"], rtol=1e-15)


def test_energy_per_particle(external):
    name, meta, _, p, _ = external
    # V/N ~ 1e-16 is a sum of squared overlaps ~1e-8: relative 1e-6 is far
    # above its rounding (~1e-15 / 1e-8 = 1e-7 per overlap, averaged down)
    np.testing.assert_allclose(p.energy_per_particle(), meta["V/N"], rtol=1e-6)
    assert 1e-16 < p.energy_per_particle() < 2e-16        # inside the protocol's band


def test_packing_fraction(external):
    name, meta, _, p, _ = external
    np.testing.assert_allclose(p.packing_fraction(), meta["phi_J"], rtol=1e-10)
    np.testing.assert_allclose(p.packing_fraction(), README_TABLE[name][1], rtol=1e-11)


def test_contact_network(external):
    name, _, _, p, s = external
    n, _, _, n_c, n_r, z = README_TABLE[name]
    assert s["n_contacts"] == n_c
    assert s["n_rattlers"] == n_r
    np.testing.assert_allclose(s["z"], z, rtol=0, atol=5e-7)              # table: 6 decimals
    np.testing.assert_allclose(s["z"], 2 * n_c / (n - n_r), rtol=1e-15)
    # isostatic (docs/references.md): N_c = 2 (N' - 1) + 1 = d_f N' - 1, the minimum at positive pressure
    n_prime = n - n_r
    assert s["n_contacts"] == 2 * (n_prime - 1) + 1
    assert s["n_contacts"] == s["n_contacts_iso"]
    assert s["n_rotational_rattlers"] == 0
    # every contact involving a rattler was removed with it
    c = p.contacts()
    alive = ~(s["rattlers"][c.i] | s["rattlers"][c.j])
    assert int(alive.sum()) == n_c


def test_force_balance(external):
    name, _, _, p, s = external
    c = p.contacts()
    alive = ~(s["rattlers"][c.i] | s["rattlers"][c.j])
    mean_force = float(np.mean(np.linalg.norm(c.force[alive], axis=1)))
    residual = np.linalg.norm(p.gradient()[:, :2], axis=1)
    worst = float(np.max(residual[~s["rattlers"]]))
    assert 1e-9 < mean_force < 1e-7          # overlaps ~1e-8, as V/N ~ 1e-16 implies
    assert worst < MAX_RESIDUAL_ABS, (worst, mean_force)
    assert worst / mean_force < MAX_RESIDUAL_OVER_MEAN_FORCE, (worst, mean_force)
    # the rattlers of these packings touch nothing: no force on them either
    assert np.all(residual[s["rattlers"]] <= MAX_RESIDUAL_ABS)
    # positive pressure: a jammed, compressed packing
    assert p.pressure() > 0.0
