"""Tests of ``pyjam.contact_distance``: the touching distance of two ellipses.

sigma_ij is the centre-to-centre distance at which ellipse i and ellipse j
touch when moved along ``rij = r_i - r_j`` at fixed orientations (FULL axes
``a >= b``, angles counter-clockwise from +x; see docs/conventions.md).

The truth comes from ``geometry_oracle``: a Minkowski-sum construction that
never uses the Perram-Wertheim function, and an implicit-function
``touching_gap`` that says whether two placed ellipses overlap.  The first
block of tests checks the oracle itself (against docs/references.md, exact cases
and mpmath); the rest holds pyjam to it.
"""

import math

import numpy as np
import pytest

from geometry_oracle import (
    contact_distance_minkowski,
    contact_distance_minkowski_many,
    contact_distance_minkowski_mp,
    minkowski_contact_point,
    touching_gap,
)

PI = math.pi

# docs/references.md, "Exact contact distances of ellipses":
# (alpha, b_i, b_j, theta_i, theta_j, psi, sigma_ij); a = alpha * b for both.
REFERENCE_TABLE = [
    (1.4, 1.0, 1.0, 0.0, 0.0, PI / 2, 1.000000000000),
    (1.4, 1.0, 1.0, 0.0, 0.0, 0.0, 1.400000000000),
    (1.4, 1.0, 1.0, 0.0, PI / 2, 0.0, 1.200000000000),
    (1.4, 1.0, 1.4, 0.3, 1.1, 0.7, 1.615048351682),
    (2.0, 1.0, 1.4, 0.3, 1.1, 0.7, 2.250390214110),
    (2.0, 1.0, 1.0, PI / 4, -PI / 4, 0.2, 1.565339128160),
    (2.0, 1.4, 1.4, 1.0, 2.0, 3.0, 1.821065566338),
    (1.2, 1.0, 1.4, -0.4, 0.9, 2.5, 1.293921476623),
]
# The table is rounded to 12 decimals: at most 5e-13 absolute, < 5e-13 relative.
REFERENCE_RTOL = 1e-12

ALPHAS = [1.0, 1.0 + 1e-12, 1.0 + 1e-9, 1.002, 1.01, 1.5, 2.0, 3.0, 10.0]
SIZE_RATIOS = [0.01, 0.03, 0.1, 0.5, 1.0, 1.4, 3.0, 10.0, 100.0]  # b_j / b_i

ORACLE_RTOL = 1e-12  # pyjam vs the Minkowski oracle
INVARIANCE_RTOL = 1e-13  # pyjam vs itself under an exact symmetry
GAP_STEP = 1e-6  # relative displacement for the overlap sign check


@pytest.fixture(scope="module")
def pj():
    """The package under test (skips the pyjam tests if it is not built)."""
    return pytest.importorskip("pyjam")


def unit(psi):
    return np.array([math.cos(psi), math.sin(psi)])


def reference_args(row, distance):
    alpha, b_i, b_j, theta_i, theta_j, psi, _ = row
    return (distance * unit(psi), theta_i, theta_j, alpha * b_i, b_i, alpha * b_j, b_j)


def relative_error(x, ref):
    return np.max(np.abs(np.asarray(x, dtype=float) - ref) / np.abs(ref))


def sigma_scalar(pj, *args, **kwargs):
    """pyjam's sigma for one pair, as a Python float (checks the 0-d shape)."""
    out = pj.contact_distance(*args, **kwargs)
    assert np.shape(out) == ()
    return float(out)


def random_configurations(rng, alpha_i, alpha_j, ratio, n_random=12, n_special=3):
    """Pair configurations as arrays for one (aspect ratio, size ratio) cell.

    Random relative angles, plus the symmetric families: parallel,
    antiparallel (theta_j = theta_i + pi), perpendicular, and rij along the
    major or the minor axis of particle i.
    """
    b_i_choices = np.array([1.0, 1.4, 0.37])
    thetas_i, thetas_j, psis = [], [], []

    def add(ti, tj, psi):
        thetas_i.append(ti)
        thetas_j.append(tj)
        psis.append(psi)

    for _ in range(n_random):
        add(*rng.uniform(-PI, PI, 3))
    for _ in range(n_special):
        ti, psi, tj = rng.uniform(-PI, PI, 3)
        add(ti, ti, psi)  # parallel
        add(ti, ti + PI, psi)  # antiparallel
        add(ti, ti + PI / 2, psi)  # perpendicular
        add(ti, tj, ti)  # rij along i's major axis
        add(ti, tj, ti + PI)  # ... pointing the other way
        add(ti, tj, ti + PI / 2)  # rij along i's minor axis
    n = len(psis)
    b_i = rng.choice(b_i_choices, size=n)
    b_j = ratio * b_i
    distance = b_i * rng.uniform(0.1, 10.0, size=n)
    rij = distance[:, None] * np.stack([np.cos(psis), np.sin(psis)], axis=-1)
    return dict(
        rij=rij,
        theta_i=np.array(thetas_i),
        theta_j=np.array(thetas_j),
        a_i=alpha_i * b_i,
        b_i=b_i,
        a_j=alpha_j * b_j,
        b_j=b_j,
    )


def call(fn, cfg, **kwargs):
    return fn(
        cfg["rij"], cfg["theta_i"], cfg["theta_j"], cfg["a_i"], cfg["b_i"],
        cfg["a_j"], cfg["b_j"], **kwargs,
    )


def rotate(v, angle):
    c, s = math.cos(angle), math.sin(angle)
    v = np.asarray(v, dtype=float)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


# A few configurations spread over shapes and sizes, used by several tests.
MIXED_CASES = [
    # rij, theta_i, theta_j, a_i, b_i, a_j, b_j
    ((1.0, 0.3), 0.2, 1.3, 1.4, 1.0, 1.96, 1.4),
    ((-0.4, 2.0), -1.1, 0.5, 2.0, 1.0, 2.0, 1.0),
    ((0.7, -0.7), 0.9, 0.9 + PI, 3.0, 1.0, 4.2, 1.4),
    ((2.0, 1.0), 0.4, -0.6, 1.002, 1.0, 10.02, 10.0),
    ((0.1, 0.9), 2.5, 0.1, 10.0, 1.0, 1.0, 0.1),
    ((-3.0, -0.2), 0.0, PI / 2, 1.01, 1.0, 101.0, 100.0),
]


# ---------------------------------------------------------------------------
# The oracle itself
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("distance", [1.0, 3.0])
@pytest.mark.parametrize("row", REFERENCE_TABLE)
def test_oracle_reproduces_reference_table(row, distance):
    sigma = contact_distance_minkowski(*reference_args(row, distance))
    assert relative_error(sigma, row[-1]) < REFERENCE_RTOL


def test_oracle_matches_high_precision_construction():
    """The float64 oracle equals its own 40-digit mpmath version to 1e-14."""
    pytest.importorskip("mpmath")
    rng = np.random.default_rng(20240601)
    worst = 0.0
    for alpha in ALPHAS:
        for ratio in (0.01, 1.0, 100.0):
            cfg = random_configurations(rng, alpha, alpha, ratio, n_random=2, n_special=0)
            for k in range(len(cfg["b_i"])):
                args = tuple(np.asarray(v)[k] for v in cfg.values())
                exact = contact_distance_minkowski_mp(*args)
                worst = max(worst, abs(float((contact_distance_minkowski(*args) - exact) / exact)))
    assert worst < 1e-14


def test_oracle_boundary_point_lies_on_the_ray():
    """x_i(n) + x_j(n) is parallel to +u and its length is sigma."""
    rng = np.random.default_rng(7)
    for alpha in (1.002, 1.5, 3.0, 10.0):
        cfg = random_configurations(rng, alpha, alpha, 10.0, n_random=4, n_special=0)
        for k in range(len(cfg["b_i"])):
            args = tuple(np.asarray(v)[k] for v in cfg.values())
            d = minkowski_contact_point(*args)
            assert d["dot"] > 0.0
            assert abs(d["cross"]) < 1e-13 * d["dot"]
            assert relative_error(d["sigma_norm"], d["sigma_radial"]) < 1e-13


def test_oracle_disks_and_symmetric_configurations():
    rng = np.random.default_rng(11)
    for _ in range(20):
        b_i, b_j = rng.uniform(0.05, 20.0, 2)
        rij, ti, tj = rng.normal(size=2), *rng.uniform(-PI, PI, 2)
        assert relative_error(
            contact_distance_minkowski(rij, ti, tj, b_i, b_i, b_j, b_j), 0.5 * (b_i + b_j)
        ) < 1e-15
        alpha = rng.uniform(1.0, 5.0)
        a_i, a_j = alpha * b_i, alpha * b_j
        t = rng.uniform(-PI, PI)
        assert relative_error(  # side by side
            contact_distance_minkowski(unit(t + PI / 2), t, t, a_i, b_i, a_j, b_j),
            0.5 * (b_i + b_j),
        ) < 1e-14
        assert relative_error(  # tip to tip
            contact_distance_minkowski(unit(t), t, t + PI, a_i, b_i, a_j, b_j),
            0.5 * (a_i + a_j),
        ) < 1e-14
        assert relative_error(  # T: tip of i against the side of j
            contact_distance_minkowski(unit(t), t, t + PI / 2, a_i, b_i, a_j, b_j),
            0.5 * (a_i + b_j),
        ) < 1e-14


@pytest.mark.parametrize("case", MIXED_CASES)
def test_oracle_agrees_with_touching_gap(case):
    """At sigma the ellipses touch; slightly closer they overlap, farther they don't."""
    sigma = contact_distance_minkowski(*case)
    below = touching_gap(*case, sigma * (1 - GAP_STEP))
    above = touching_gap(*case, sigma * (1 + GAP_STEP))
    at = touching_gap(*case, sigma)
    assert below < 0.0 < above
    # The gap is linear in s near contact, so |gap(sigma)| << gap(sigma +- 1e-6 sigma)
    # means sigma is right to much better than 1e-9 relative.
    assert abs(at) < 1e-3 * min(-below, above)


def test_oracle_invariances():
    rng = np.random.default_rng(3)
    for _ in range(10):
        rij = rng.normal(size=2)
        ti, tj, angle = rng.uniform(-PI, PI, 3)
        b_i, b_j = rng.uniform(0.2, 5.0, 2)
        a_i, a_j = rng.uniform(1.0, 4.0) * b_i, rng.uniform(1.0, 4.0) * b_j
        ref = contact_distance_minkowski(rij, ti, tj, a_i, b_i, a_j, b_j)
        for other in (
            contact_distance_minkowski(-rij, ti, tj, a_i, b_i, a_j, b_j),
            contact_distance_minkowski(7.3 * rij, ti, tj, a_i, b_i, a_j, b_j),
            contact_distance_minkowski(rij, ti + PI, tj - PI, a_i, b_i, a_j, b_j),
            contact_distance_minkowski(-rij, tj, ti, a_j, b_j, a_i, b_i),
            contact_distance_minkowski(rotate(rij, angle), ti + angle, tj + angle, a_i, b_i, a_j, b_j),
        ):
            assert relative_error(other, ref) < 1e-14


def test_oracle_many_broadcasts():
    rij = np.random.default_rng(5).normal(size=(4, 3, 2))
    out = contact_distance_minkowski_many(rij, 0.3, np.array([0.0, 1.0, 2.0]), 2.0, 1.0, 2.8, 1.4)
    assert out.shape == (4, 3)
    assert out[2, 1] == contact_distance_minkowski(rij[2, 1], 0.3, 1.0, 2.0, 1.0, 2.8, 1.4)


# ---------------------------------------------------------------------------
# pyjam.contact_distance: values
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("distance", [1.0, 3.0])
@pytest.mark.parametrize("row", REFERENCE_TABLE)
def test_reference_table(pj, row, distance):
    sigma = sigma_scalar(pj, *reference_args(row, distance))
    assert relative_error(sigma, row[-1]) < REFERENCE_RTOL, (sigma, row[-1])


@pytest.mark.parametrize("ratio", SIZE_RATIOS)
@pytest.mark.parametrize("alpha", ALPHAS)
def test_random_configurations_match_minkowski_oracle(pj, alpha, ratio):
    seed = 1000 + ALPHAS.index(alpha) * 100 + SIZE_RATIOS.index(ratio)
    cfg = random_configurations(np.random.default_rng(seed), alpha, alpha, ratio)
    sigma = call(pj.contact_distance, cfg)
    expected = call(contact_distance_minkowski_many, cfg)
    assert sigma.shape == expected.shape
    np.testing.assert_allclose(sigma, expected, rtol=ORACLE_RTOL, atol=0.0)


def test_unequal_aspect_ratios_match_minkowski_oracle(pj):
    """The API takes a_i, a_j independently: mixed shapes must work too."""
    rng = np.random.default_rng(99)
    for alpha_i, alpha_j in [(1.0, 3.0), (10.0, 1.002), (1.5, 2.0), (1.0 + 1e-9, 10.0)]:
        for ratio in (0.01, 1.0, 7.0, 100.0):
            cfg = random_configurations(rng, alpha_i, alpha_j, ratio, n_random=6, n_special=1)
            np.testing.assert_allclose(
                call(pj.contact_distance, cfg), call(contact_distance_minkowski_many, cfg),
                rtol=ORACLE_RTOL, atol=0.0,
            )


def test_disks_give_mean_diameter(pj):
    """alpha = 1 exactly: two disks touch at (b_i + b_j)/2, whatever the angles."""
    rng = np.random.default_rng(21)
    n = 200
    b_i = rng.uniform(0.05, 5.0, n)
    b_j = b_i * np.exp(rng.uniform(math.log(0.01), math.log(100.0), n))
    rij = rng.normal(size=(n, 2)) * rng.uniform(0.1, 10.0, (n, 1))
    ti, tj = rng.uniform(-PI, PI, (2, n))
    sigma = pj.contact_distance(rij, ti, tj, b_i, b_i, b_j, b_j)
    np.testing.assert_allclose(sigma, 0.5 * (b_i + b_j), rtol=1e-15, atol=0.0)


@pytest.mark.parametrize("alpha", [1.0 + 1e-9, 1.002, 1.4, 2.0, 10.0])
def test_side_by_side_tip_to_tip_and_T(pj, alpha):
    rng = np.random.default_rng(int(alpha * 1000))
    for ratio in (0.01, 1.0, 1.4, 100.0):
        b_i = 1.0
        b_j = ratio * b_i
        a_i, a_j = alpha * b_i, alpha * b_j
        for t in (0.0, *rng.uniform(-PI, PI, 3)):
            # parallel, rij along the minor axes: the sides touch
            side = sigma_scalar(pj, 2.0 * unit(t + PI / 2), t, t, a_i, b_i, a_j, b_j)
            assert relative_error(side, 0.5 * (b_i + b_j)) < 1e-14
            # collinear (head-tail symmetric, so theta_j = t + pi is the same), tips touch
            tip = sigma_scalar(pj, 2.0 * unit(t), t, t + PI, a_i, b_i, a_j, b_j)
            assert relative_error(tip, 0.5 * (a_i + a_j)) < 1e-14
            # T: the tip of i against the side of j
            tee = sigma_scalar(pj, 2.0 * unit(t), t, t + PI / 2, a_i, b_i, a_j, b_j)
            assert relative_error(tee, 0.5 * (a_i + b_j)) < 1e-14


@pytest.mark.parametrize("case", MIXED_CASES)
def test_touching_gap_changes_sign_at_sigma(pj, case):
    """Moved a relative 1e-6 closer the ellipses overlap, 1e-6 farther they are apart."""
    sigma = sigma_scalar(pj, *case)
    below = touching_gap(*case, sigma * (1 - GAP_STEP))
    above = touching_gap(*case, sigma * (1 + GAP_STEP))
    assert below < 0.0 < above, (sigma, below, above)
    assert abs(touching_gap(*case, sigma)) < 1e-3 * min(-below, above)


# ---------------------------------------------------------------------------
# pyjam.contact_distance: symmetries
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def symmetry_cases():
    rng = np.random.default_rng(31)
    cases = []
    for alpha in (1.0, 1.002, 1.5, 3.0, 10.0):
        for ratio in (0.01, 1.0, 1.4, 100.0):
            cases.append(random_configurations(rng, alpha, alpha, ratio, n_random=5, n_special=1))
    return {k: np.concatenate([c[k] for c in cases]) for k in cases[0]}


def test_depends_only_on_direction_of_rij(pj, symmetry_cases):
    cfg = symmetry_cases
    ref = call(pj.contact_distance, cfg)
    for factor in (-1.0, 1e-3, 0.37, 8.0, 1e3, -250.0):
        other = call(pj.contact_distance, dict(cfg, rij=factor * cfg["rij"]))
        np.testing.assert_allclose(other, ref, rtol=INVARIANCE_RTOL, atol=0.0,
                                   err_msg=f"rij -> {factor} * rij")


def test_head_tail_symmetry(pj, symmetry_cases):
    cfg = symmetry_cases
    ref = call(pj.contact_distance, cfg)
    for shift_i, shift_j in [(PI, 0.0), (0.0, PI), (-PI, PI), (2 * PI, -3 * PI)]:
        other = call(pj.contact_distance, dict(cfg, theta_i=cfg["theta_i"] + shift_i,
                                               theta_j=cfg["theta_j"] + shift_j))
        np.testing.assert_allclose(other, ref, rtol=INVARIANCE_RTOL, atol=0.0,
                                   err_msg=f"theta_i + {shift_i}, theta_j + {shift_j}")


def test_exchange_of_particles(pj, symmetry_cases):
    """sigma_ij(rij) = sigma_ji(rji): swapping labels reverses rij."""
    c = symmetry_cases
    ref = call(pj.contact_distance, c)
    swapped = pj.contact_distance(-c["rij"], c["theta_j"], c["theta_i"],
                                  c["a_j"], c["b_j"], c["a_i"], c["b_i"])
    np.testing.assert_allclose(swapped, ref, rtol=INVARIANCE_RTOL, atol=0.0)


def test_rotation_of_everything(pj, symmetry_cases):
    c = symmetry_cases
    ref = call(pj.contact_distance, c)
    for angle in (0.1, PI / 2, 2.0, -2.9):
        rotated = call(pj.contact_distance, dict(c, rij=rotate(c["rij"], angle),
                                                 theta_i=c["theta_i"] + angle,
                                                 theta_j=c["theta_j"] + angle))
        np.testing.assert_allclose(rotated, ref, rtol=INVARIANCE_RTOL, atol=0.0,
                                   err_msg=f"rotation by {angle}")


# ---------------------------------------------------------------------------
# pyjam.contact_distance: derivatives
# ---------------------------------------------------------------------------

FD_STEP = 1e-6  # relative to |rij| for positions, radians for angles
FD_RTOL = 1e-7  # relative to the derivative's natural scale (sigma/|rij| or sigma)


@pytest.fixture(scope="module")
def derivative_cases():
    rng = np.random.default_rng(41)
    cases = []
    for alpha in (1.002, 1.5, 2.0, 3.0):
        for ratio in (1.0, 1.4, 10.0, 0.1):
            cases.append(random_configurations(rng, alpha, alpha, ratio, n_random=6, n_special=1))
    return {k: np.concatenate([c[k] for c in cases]) for k in cases[0]}


def central_differences(sigma_fn, cfg):
    """Central differences of sigma in rij_x, rij_y, theta_i, theta_j."""
    dist = np.linalg.norm(cfg["rij"], axis=-1)
    h_r = FD_STEP * dist
    grads = []
    for axis in (0, 1):
        e = np.zeros_like(cfg["rij"])
        e[..., axis] = h_r
        plus = call(sigma_fn, dict(cfg, rij=cfg["rij"] + e))
        minus = call(sigma_fn, dict(cfg, rij=cfg["rij"] - e))
        grads.append((plus - minus) / (2 * h_r))
    d_rij = np.stack(grads, axis=-1)
    d_t = []
    for key in ("theta_i", "theta_j"):
        plus = call(sigma_fn, dict(cfg, **{key: cfg[key] + FD_STEP}))
        minus = call(sigma_fn, dict(cfg, **{key: cfg[key] - FD_STEP}))
        d_t.append((plus - minus) / (2 * FD_STEP))
    return d_rij, d_t[0], d_t[1]


def assert_close_to_scale(actual, expected, scale, what):
    err = np.abs(actual - expected)
    bound = FD_RTOL * (np.abs(expected) + scale)
    worst = np.max(err / (np.abs(expected) + scale))
    assert np.all(err <= bound), f"{what}: worst scaled error {worst:.2e} > {FD_RTOL:.0e}"


def test_derivatives_match_finite_differences(pj, derivative_cases):
    cfg = derivative_cases
    sigma, d_rij, d_ti, d_tj = call(pj.contact_distance, cfg, return_derivatives=True)
    np.testing.assert_allclose(sigma, call(pj.contact_distance, cfg), rtol=1e-15, atol=0.0)
    dist = np.linalg.norm(cfg["rij"], axis=-1)
    pos_scale = (sigma / dist)[:, None]
    for name, fn in [("pyjam", pj.contact_distance), ("oracle", contact_distance_minkowski_many)]:
        fd_rij, fd_ti, fd_tj = central_differences(fn, cfg)
        assert_close_to_scale(d_rij, fd_rij, pos_scale, f"dsigma/drij vs FD of {name}")
        assert_close_to_scale(d_ti, fd_ti, sigma, f"dsigma/dtheta_i vs FD of {name}")
        assert_close_to_scale(d_tj, fd_tj, sigma, f"dsigma/dtheta_j vs FD of {name}")


def test_derivatives_obey_scale_and_rotation_invariance(pj, derivative_cases):
    """sigma(c rij) = sigma(rij)  =>  rij . dsigma/drij = 0;
    rotating rij, theta_i, theta_j together  =>  (z x rij) . dsigma/drij
    + dsigma/dtheta_i + dsigma/dtheta_j = 0.  Both hold at any lambda in PW."""
    cfg = derivative_cases
    sigma, d_rij, d_ti, d_tj = call(pj.contact_distance, cfg, return_derivatives=True)
    r = cfg["rij"]
    radial = np.sum(r * d_rij, axis=-1)
    torque = -r[..., 1] * d_rij[..., 0] + r[..., 0] * d_rij[..., 1] + d_ti + d_tj
    np.testing.assert_allclose(radial / sigma, 0.0, atol=1e-12)
    np.testing.assert_allclose(torque / sigma, 0.0, atol=1e-12)


def test_disks_have_zero_angle_derivatives(pj):
    rng = np.random.default_rng(51)
    n = 50
    b_i, b_j = rng.uniform(0.1, 10.0, (2, n))
    rij = rng.normal(size=(n, 2))
    ti, tj = rng.uniform(-PI, PI, (2, n))
    sigma, d_rij, d_ti, d_tj = pj.contact_distance(rij, ti, tj, b_i, b_i, b_j, b_j,
                                                   return_derivatives=True)
    assert np.all(d_ti == 0.0)
    assert np.all(d_tj == 0.0)
    # sigma is constant for disks, so its gradient in rij vanishes up to rounding
    dist = np.linalg.norm(rij, axis=-1)
    np.testing.assert_allclose(d_rij * (dist / sigma)[:, None], 0.0, atol=1e-14)


# ---------------------------------------------------------------------------
# pyjam.contact_distance: shapes and broadcasting
# ---------------------------------------------------------------------------


def test_broadcast_scalar_parameters_over_rij_batch(pj):
    rng = np.random.default_rng(61)
    rij = rng.normal(size=(5, 3, 2))
    args = (0.4, -1.2, 2.8, 1.4, 3.92, 1.96)  # theta_i, theta_j, a_i, b_i, a_j, b_j
    sigma = pj.contact_distance(rij, *args)
    assert sigma.shape == (5, 3)
    one_by_one = np.array([[sigma_scalar(pj, rij[i, j], *args) for j in range(3)]
                           for i in range(5)])
    np.testing.assert_allclose(sigma, one_by_one, rtol=1e-15, atol=0.0)
    np.testing.assert_allclose(sigma, contact_distance_minkowski_many(rij, *args),
                               rtol=ORACLE_RTOL, atol=0.0)


def test_broadcast_array_parameters(pj):
    rng = np.random.default_rng(62)
    rij = rng.normal(size=(5, 3, 2))
    theta_i = rng.uniform(-PI, PI, 3)  # broadcasts along the last batch axis
    theta_j = rng.uniform(-PI, PI, (5, 1))
    b_j = np.array([[0.5], [1.0], [1.4], [3.0], [10.0]])
    a_j = 2.0 * b_j
    sigma, d_rij, d_ti, d_tj = pj.contact_distance(rij, theta_i, theta_j, 1.5, 1.0, a_j, b_j,
                                                   return_derivatives=True)
    assert sigma.shape == (5, 3)
    assert d_rij.shape == (5, 3, 2)
    assert d_ti.shape == (5, 3)
    assert d_tj.shape == (5, 3)
    for i in range(5):
        for j in range(3):
            s, dr, dti, dtj = pj.contact_distance(rij[i, j], theta_i[j], theta_j[i, 0], 1.5, 1.0,
                                                  a_j[i, 0], b_j[i, 0], return_derivatives=True)
            np.testing.assert_allclose(sigma[i, j], s, rtol=1e-15, atol=0.0)
            np.testing.assert_allclose(d_rij[i, j], dr, rtol=1e-15, atol=1e-15 * s)
            np.testing.assert_allclose([d_ti[i, j], d_tj[i, j]], [dti, dtj],
                                       rtol=1e-15, atol=1e-15 * s)
    np.testing.assert_allclose(
        sigma, contact_distance_minkowski_many(rij, theta_i, theta_j, 1.5, 1.0, a_j, b_j),
        rtol=ORACLE_RTOL, atol=0.0,
    )


# ---------------------------------------------------------------------------
# pyjam.contact_distance: invalid input
# ---------------------------------------------------------------------------

VALID = dict(rij=np.array([1.0, 0.2]), theta_i=0.3, theta_j=1.1,
             a_i=1.4, b_i=1.0, a_j=1.96, b_j=1.4)


@pytest.mark.parametrize("change, name", [
    (dict(a_i=0.9), "a_i"),  # a_i < b_i
    (dict(a_j=1.0), "a_j"),  # a_j < b_j
    (dict(b_j=0.0), "b_j"),
    (dict(b_j=-1.0), "b_j"),
    (dict(b_i=0.0), "b_i"),
    (dict(a_i=np.nan), "a_i"),
    (dict(theta_i=np.nan), "theta_i"),
    (dict(rij=np.array([np.nan, 1.0])), "rij"),
    (dict(rij=np.array([0.0, 0.0])), "rij"),
    (dict(rij=np.array([[1.0, 0.0], [0.0, 0.0]])), "rij"),  # one zero separation in a batch
    (dict(rij=np.array([1.0, 0.0, 0.0])), "rij"),  # wrong last dimension
    (dict(rij=np.ones((4, 3))), "rij"),
])
def test_invalid_input_names_the_parameter(pj, change, name):
    args = dict(VALID, **change)
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        pj.contact_distance(args.pop("rij"), *args.values())


# ---------------------------------------------------------------------------
# pyjam.contact_distance: refused up front (issue 7, defect 3)
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, name", [
    (dict(tol=0.0), "tol"), (dict(tol=-1e-10), "tol"), (dict(tol=float("nan")), "tol"), (dict(tol="abc"), "tol"),
    (dict(maxit=0), "maxit"), (dict(maxit=-3), "maxit"), (dict(maxit=2.5), "maxit"), (dict(maxit=True), "maxit"),
    (dict(on_failure="ignore"), "on_failure"),
])
def test_invalid_newton_knobs_are_refused(pj, kwargs, name):
    """tol <= 0, NaN and maxit <= 0 used to run (maxit = 0: sigma off by 3e-4) with only a warning."""
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        pj.contact_distance(VALID["rij"], *list(VALID.values())[1:], **kwargs)


@pytest.mark.parametrize("change, name", [
    (dict(a_i=1e300), "a_i"),                   # used to give NaN silently
    (dict(a_j=1e60, b_j=1.0), "a_j"),
    (dict(a_i=1e55, b_i=1e5), "a_i"),           # 1e50 x the smaller minor axis b_j = 1.4
])
def test_unrepresentable_axis_ratios_are_refused(pj, change, name):
    args = dict(VALID, **change)
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        pj.contact_distance(args.pop("rij"), *args.values())


def test_any_absolute_scale_is_exact(pj):
    """sigma is homogeneous in the axes and independent of |rij|: powers of two scale exactly, and
    scales of 1e+-300 (which used to give NaN) agree with the unit scale to rounding."""
    rng = np.random.default_rng(71)
    rij = rng.normal(size=(50, 2))
    ti, tj = rng.uniform(-PI, PI, (2, 50))
    b_i = rng.uniform(0.5, 2.0, 50)
    b_j = b_i * rng.uniform(0.1, 10.0, 50)
    a_i, a_j = b_i * rng.uniform(1.0, 5.0, 50), b_j * rng.uniform(1.0, 5.0, 50)
    ref, dr, dti, dtj = pj.contact_distance(rij, ti, tj, a_i, b_i, a_j, b_j, return_derivatives=True)
    for k in (-400, -40, 1, 37, 400):      # dsigma/drij scales as 2^(2k)
        s = 2.0 ** k
        out = pj.contact_distance(rij * 2.0 ** -k, ti, tj, a_i * s, b_i * s, a_j * s, b_j * s,
                                  return_derivatives=True)
        np.testing.assert_array_equal(out[0], ref * s)
        np.testing.assert_array_equal(out[1], dr * s * 2.0 ** k)
        np.testing.assert_array_equal(out[2], dti * s)
        np.testing.assert_array_equal(out[3], dtj * s)
    for s in (1e-300, 1e300):
        np.testing.assert_allclose(pj.contact_distance(rij * 1e200, ti, tj, a_i * s, b_i * s, a_j * s, b_j * s),
                                   ref * s, rtol=1e-15)   # the inputs * s carry one rounding each


@pytest.mark.parametrize("name", ["rij", "theta_i", "a_i", "b_j"])
def test_complex_and_boolean_input_is_refused(pj, name):
    """A complex array used to lose its imaginary part without a word."""
    for bad in (np.asarray(VALID[name]) + 0j, np.asarray(VALID[name]) > 0):
        args = dict(VALID, **{name: bad})
        with pytest.raises(ValueError, match=rf"\b{name}\b"):
            pj.contact_distance(args.pop("rij"), *args.values())


def test_newton_cap_follows_the_failure_policy(pj):
    """maxit = 1 cannot converge: a ConvergenceWarning (a RuntimeWarning) or a ConvergenceError."""
    with pytest.warns(pj.ConvergenceWarning, match="maxit=1"):
        pj.contact_distance(VALID["rij"], *list(VALID.values())[1:], maxit=1)
    with pytest.raises(pj.ConvergenceError, match="maxit=1"):
        pj.contact_distance(VALID["rij"], *list(VALID.values())[1:], maxit=1, on_failure="raise")
