"""Tests of ``pyjam.minimize``: FIRE (Fortran) and scipy's CG / L-BFGS-B.

Every test starts from a small random packing with many overlaps
(phi = 0.86-0.9, N = 36), so that the minimum has V > 0 (jammed) unless said
otherwise. What is checked:

* the result is self-consistent and honest: ``converged`` only when a stopping
  rule really holds (re-measured independently from ``Packing.gradient``),
  otherwise a named stop reason and a message; energy never increases;
* a converged state is a local minimum (random tiny perturbations raise V);
* the ``etol``, ``max_steps``, ``rule="energy"`` and ``rot_len`` options;
* input validation, ``copy``, and bit-for-bit reproducibility.

Force tolerances: FIRE reaches the default ``ftol = 1e-12`` on these states.
The scipy methods line-search on the energy, whose rounding (eps_mach * V,
about 1e-18 here at V/N ~ 1e-4) limits the resolvable force to about 1e-9;
they are asked for ``ftol = 1e-8`` where convergence is required, and the
strict 1e-12 is used to check that failing to reach it is *reported*.
"""

import dataclasses

import numpy as np
import pytest

import pyjam
import pyjam.fire
from pyjam.minimize import METHODS, rotation_lengths

N = 36
# (shape, alpha, phi, seed): all jammed after minimization (V/N > 1e-6)
CASES = {
    "disk": ("disk", 1.0, 0.88, 1),
    "dimer": ("dimer", 1.5, 0.90, 1),
    "ellipse": ("ellipse", 1.5, 0.90, 1),
}
FTOL_REACHABLE = {"fire": 1e-12, "cg": 1e-8, "lbfgs": 1e-8, "newton": 1e-12}
FIELDS = {"converged", "stop", "message", "method", "iterations", "evaluations", "energy_per_particle",
          "max_force", "max_torque", "max_generalized_force", "wall_time", "newton_iterations", "fallback",
          "negative_curvature_steps", "stable"}
STOPS_OK = {"force", "energy_below", "energy_change"}
STOPS_FAIL = {"max_steps", "line_search"}


def start(shape_key):
    shape, alpha, phi, seed = CASES[shape_key]
    return pyjam.random_packing(shape, alpha, N, phi, seed)


_cache = {}


def run(shape_key, method, **kw):
    """Minimize the start packing of ``shape_key`` once per argument set (shared by tests)."""
    key = (shape_key, method, tuple(sorted(kw.items())))
    if key not in _cache:
        p0 = start(shape_key)
        q, r = pyjam.minimize(p0, method, **kw)
        _cache[key] = (p0, q, r)
    return _cache[key]


def independent_measures(q, rot_len="auto"):
    """max |F|, max |tau|, max(|F|, |tau|/l) from the packing's own (unscaled) gradient."""
    g = q.gradient()
    f = float(np.hypot(g[:, 0], g[:, 1]).max())
    if not q.rotational:
        return f, 0.0, f
    tau = np.abs(g[:, 2])
    rl = rotation_lengths(q, rot_len)
    return f, float(tau.max()), max(f, float((tau / rl).max()))


def check_result(p0, q, r, method, ftol, etol=None, rule="force", rot_len="auto"):
    """Fields present, types right, verdict consistent with the numbers, V non-increasing."""
    assert {f.name for f in dataclasses.fields(r)} == FIELDS
    assert set(r.as_dict()) == FIELDS
    assert r.method == method
    assert isinstance(r.converged, bool)
    assert isinstance(r.iterations, int) and isinstance(r.evaluations, int)
    assert r.iterations >= 1
    assert r.evaluations >= r.iterations
    assert r.wall_time >= 0.0
    assert isinstance(r.message, str) and r.message
    # energy: non-increasing from start to end, and the reported V/N is the packing's
    e0, e1 = p0.energy(), q.energy()
    assert e1 <= e0
    assert np.isfinite(e1)
    assert r.energy_per_particle == pytest.approx(e1 / q.n, rel=1e-10, abs=1e-300)
    # forces re-measured from the packing's own gradient
    f, tau, gen = independent_measures(q, rot_len)
    assert r.max_force == pytest.approx(f, rel=1e-3, abs=1e-15)
    assert r.max_torque == pytest.approx(tau, rel=1e-3, abs=1e-15)
    assert r.max_generalized_force == pytest.approx(gen, rel=1e-3, abs=1e-15)
    if not q.rotational:
        assert r.max_torque == 0.0
    # the verdict
    if r.converged:
        assert r.stop in STOPS_OK
        if r.stop == "force":
            assert rule == "force"
            assert r.max_generalized_force < ftol
        elif r.stop == "energy_below":
            assert etol is not None and r.energy_per_particle < etol
        else:
            assert rule == "energy"
    else:
        assert r.stop in STOPS_FAIL
        # a failure must be visible in the numbers too: no rule holds
        if rule == "force":
            assert r.max_generalized_force >= ftol
        if etol is not None:
            assert r.energy_per_particle >= etol


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape_key", list(CASES))
def test_result_consistent_and_converged(shape_key, method):
    ftol = FTOL_REACHABLE[method]
    p0, q, r = run(shape_key, method, ftol=ftol)
    check_result(p0, q, r, method, ftol)
    assert r.converged, r.message
    assert r.stop == "force"
    # these are jammed states: the minimum keeps a finite energy
    assert r.energy_per_particle > 1e-7
    assert p0.energy_per_particle() > r.energy_per_particle


@pytest.mark.parametrize("method", ["cg", "lbfgs"])
def test_unreachable_ftol_is_reported_not_hidden(method):
    """At V/N ~ 5e-4 a line search on the energy cannot resolve forces of 1e-12.

    Whatever happens, the verdict must match the residual force: either it
    really got below 1e-12, or converged is False with a reason and the
    residual force in the message (never trust an unconverged state: check the stop reason).
    """
    p0, q, r = run("disk", method, ftol=1e-12)
    check_result(p0, q, r, method, 1e-12)
    if not r.converged:
        assert r.stop in STOPS_FAIL
        assert r.max_generalized_force >= 1e-12
        assert "force" in r.message


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape_key", list(CASES))
def test_converged_state_is_local_minimum(shape_key, method):
    p0, q, r = run(shape_key, method, ftol=FTOL_REACHABLE[method])
    assert r.converged and r.stop == "force", r.message
    e_min = q.energy()
    rng = np.random.default_rng(7)
    for _ in range(4):
        pert = q.copy()
        # 1e-5 displacement per coordinate: second-order rise ~ N * 1e-10 dwarfs the
        # first-order term |g| * 1e-5 * sqrt(3N) < 1e-12 and the rounding of V (~1e-18)
        pert.positions = q.positions + 1e-5 * rng.standard_normal(q.positions.shape)
        if q.rotational:
            pert.angles = q.angles + 1e-5 * rng.standard_normal(q.n)
        assert pert.energy() > e_min


def test_local_minimum_check_can_fail():
    """The same perturbation check on the unrelaxed start: a step down the gradient lowers V."""
    p0 = start("ellipse")
    g = p0.gradient()
    step = p0.copy()
    step.positions = p0.positions - 1e-5 * g[:, :2]
    step.angles = p0.angles - 1e-5 * g[:, 2]
    assert step.energy() < p0.energy()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape, alpha", [("disk", 1.0), ("ellipse", 1.5)])
def test_etol_stops_unjammed_state(shape, alpha, method):
    # phi = 0.80 is below jamming for both: the minimum is V = 0
    p0 = pyjam.random_packing(shape, alpha, N, 0.80, 3)
    assert p0.energy_per_particle() > 1e-3
    etol = 1e-10
    q, r = pyjam.minimize(p0, method, etol=etol)
    check_result(p0, q, r, method, 1e-12, etol=etol)
    assert r.converged, r.message
    assert r.stop == "energy_below"
    assert 0.0 <= r.energy_per_particle < etol
    assert q.energy_per_particle() < etol


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape_key", list(CASES))
def test_max_steps_is_reported(shape_key, method):
    p0, q, r = run(shape_key, method, max_steps=3)
    assert r.converged is False
    assert r.stop == "max_steps"
    assert "force" in r.message  # the residual force is named
    assert r.iterations <= 3
    assert r.max_generalized_force >= 1e-12
    check_result(p0, q, r, method, 1e-12)


@pytest.mark.parametrize("method", ["cg", "lbfgs"])
def test_energy_rule_with_scipy_methods(method):
    p0, q, r = run("disk", method, rule="energy")
    check_result(p0, q, r, method, 1e-12, rule="energy")
    assert r.converged
    assert r.stop == "energy_change"
    assert q.energy() < p0.energy()


def test_energy_rule_refused_with_fire():
    with pytest.raises(ValueError, match="rule"):
        pyjam.minimize(start("disk"), "fire", rule="energy")


@pytest.mark.parametrize("kwargs, match", [
    ({"method": "sgd"}, "method"),
    ({"method": "FIRE"}, "method"),
    ({"method": "fire", "ftol": 0.0}, "ftol"),
    ({"method": "fire", "ftol": -1e-12}, "ftol"),
    ({"method": "cg", "ftol": float("nan")}, "ftol"),
    ({"method": "lbfgs", "ftol": float("inf")}, "ftol"),
    ({"method": "fire", "etol": 0.0}, "etol"),
    ({"method": "fire", "etol": -1.0}, "etol"),
    ({"method": "fire", "rule": "gradient"}, "rule"),
    ({"method": "fire", "rot_len": "none"}, "rot_len"),
    ({"method": "fire", "rot_len": 0.0}, "rot_len"),
    ({"method": "fire", "rot_len": -1.0}, "rot_len"),
    # issue 7, defect 3: accepted before (NaN positions, a negative cap)
    ({"method": "fire", "dt_start": float("nan")}, "dt_start"),
    ({"method": "fire", "dt_start": -0.1}, "dt_start"),
    ({"method": "fire", "dt_max": float("inf")}, "dt_max"),
    ({"method": "fire", "dt_start": 1.0, "dt_max": 0.5}, "dt_max"),
    ({"method": "fire", "max_steps": -5}, "max_steps"),
    ({"method": "fire", "max_steps": 0}, "max_steps"),
    ({"method": "cg", "max_steps": -1}, "max_steps"),
    ({"method": "fire", "max_steps": 2.5}, "max_steps"),
    ({"method": "fire", "max_steps": 2**63}, "max_steps"),
    ({"method": "lbfgs", "de_tol": float("nan")}, "de_tol"),
    ({"method": "fire", "fire_params": {"dt_begin": 0.1}}, "fire_params"),
])
def test_invalid_arguments(kwargs, match):
    p = start("ellipse")
    kwargs = dict(kwargs)
    method = kwargs.pop("method")
    with pytest.raises(ValueError, match=match):
        pyjam.minimize(p, method, **kwargs)


@pytest.mark.parametrize("rot_len", ["auto", 1.0])
def test_rotation_scaling_near_circular_ellipses(rot_len):
    """alpha = 1.002: nearly free rotations. Both scalings converge (FIRE, ftol 1e-12)."""
    p0 = pyjam.random_packing("ellipse", 1.002, N, 0.86, 1)
    q, r = pyjam.minimize(p0, "fire", rot_len=rot_len)
    check_result(p0, q, r, "fire", 1e-12, rot_len=rot_len)
    assert r.converged, r.message
    assert r.stop == "force"
    assert r.energy_per_particle > 1e-7
    # the force rule on the scaled coordinate: |tau_i| < ftol * l_i
    g = q.gradient()
    rl = rotation_lengths(q, rot_len)
    assert np.all(np.abs(g[:, 2]) < 1e-12 * rl * (1 + 1e-3))
    print(f"\nalpha=1.002 N={N} rot_len={rot_len!r}: {r.iterations} FIRE steps, V/N={r.energy_per_particle:.6e}")


@pytest.mark.parametrize("alpha", [1.00001, 1.0000001])
def test_near_circular_limit_continuous_with_disks(alpha):
    """alpha -> 1: ellipses must relax like circles (docs/conventions.md: alpha = 1 is a regular limit).

    Below jamming (phi = 0.79) alpha = 1 exactly reaches V/N < 1e-12 in ~560 FIRE
    steps; so does alpha = 1 + 1e-7 with rot_len = 1. The default rot_len="auto"
    must not turn this into a failure.
    """
    kw = dict(ftol=1e-10, etol=1e-12)
    circ = pyjam.random_packing("ellipse", 1.0, 24, 0.79, 1)
    _, r1 = pyjam.minimize(circ, "fire", **kw)
    assert r1.converged and r1.stop == "energy_below"
    p0 = pyjam.random_packing("ellipse", alpha, 24, 0.79, 1)
    _, r_raw = pyjam.minimize(p0, "fire", rot_len=1.0, **kw)
    assert r_raw.converged and r_raw.stop == "energy_below"
    q, r = pyjam.minimize(p0, "fire", **kw)
    check_result(p0, q, r, "fire", 1e-10, etol=1e-12)
    assert r.converged, r.message
    assert r.stop == "energy_below"


def test_rotation_lengths_auto():
    p = pyjam.random_packing("ellipse", 1.5, N, 0.5, 0)
    np.testing.assert_allclose(rotation_lengths(p), 0.25 * p.sizes, rtol=1e-15)
    p = pyjam.random_packing("dimer", 1.8, N, 0.5, 0)
    np.testing.assert_allclose(rotation_lengths(p), 0.4 * p.sizes, rtol=1e-15)
    np.testing.assert_array_equal(rotation_lengths(p, 2.0), np.full(N, 2.0))
    # one definition: the minimizer's lengths are pyjam.shapes' (the floor 0.02 b near alpha = 1)
    p = pyjam.random_packing("ellipse", 1.0 + 1e-9, N, 0.5, 0)
    np.testing.assert_array_equal(rotation_lengths(p), pyjam.shapes.rotation_lengths("ellipse", 1.0 + 1e-9, p.sizes))
    np.testing.assert_allclose(rotation_lengths(p), 0.01 * p.sizes, rtol=1e-15)


@pytest.mark.parametrize("method", METHODS)
def test_copy_semantics(method):
    p = start("disk")
    pos0, ang0, box0 = p.positions.copy(), p.angles.copy(), p.box
    e0 = p.energy()
    ftol = FTOL_REACHABLE[method]
    q, r = pyjam.minimize(p, method, ftol=ftol, copy=True)
    assert q is not p
    np.testing.assert_array_equal(p.positions, pos0)
    np.testing.assert_array_equal(p.angles, ang0)
    assert p.box == box0 and p.energy() == e0
    q2, r2 = pyjam.minimize(p, method, ftol=ftol, copy=False)
    assert q2 is p
    assert not np.array_equal(p.positions, pos0)
    assert p.energy() < e0
    # in place and on a copy: the same result
    np.testing.assert_array_equal(p.positions, q.positions)
    np.testing.assert_array_equal(p.angles, q.angles)
    assert r2.iterations == r.iterations


@pytest.mark.parametrize("method", METHODS)
def test_reproducible_bit_for_bit(method):
    ftol = FTOL_REACHABLE[method]
    _, q1, r1 = run("dimer", method, ftol=ftol)
    q2, r2 = pyjam.minimize(start("dimer"), method, ftol=ftol)
    np.testing.assert_array_equal(q1.positions, q2.positions)
    np.testing.assert_array_equal(q1.angles, q2.angles)
    assert q1.energy() == q2.energy()
    assert (r1.iterations, r1.evaluations, r1.stop) == (r2.iterations, r2.evaluations, r2.stop)


# --------------------------------------------------------------------------
# FIRE's state survives a pair-list regrowth (issue 7): the trajectory must not
# depend on the capacity of the pair list
# --------------------------------------------------------------------------

def fire_with_capacity(shape_key, seed, capacity, margin):
    shape, alpha, phi, _ = CASES[shape_key]
    p = pyjam.random_packing(shape, alpha, N, phi, seed)
    m = p.model()
    m.pair_margin = margin
    m.pair_capacity = capacity
    q, r = pyjam.minimize(p, "fire", copy=False)
    return q, r, m.pair_list_growths


@pytest.mark.parametrize("shape_key", list(CASES))
def test_fire_trajectory_independent_of_pair_list_capacity(shape_key):
    """A one-slot list grown to exactly the pairs needed overflows at the first build and
    again whenever a later build needs more (the first seed where that happens mid-run is
    used): bit-identical to a list that never overflows."""
    for seed in range(1, 30):
        q1, r1, grown = fire_with_capacity(shape_key, seed, 1, 0.0)
        if grown >= 2:  # at least one regrowth in the middle of the run
            break
    else:
        pytest.fail("no start regrew its pair list mid-run")
    q2, r2, grown_big = fire_with_capacity(shape_key, seed, 200 * N, 0.25)
    assert grown_big == 0
    np.testing.assert_array_equal(q1.positions, q2.positions)
    np.testing.assert_array_equal(q1.angles, q2.angles)
    assert (r1.iterations, r1.evaluations, r1.stop) == (r2.iterations, r2.evaluations, r2.stop)
    # the verdict is the packing's own: re-measured on the returned state
    assert r1.converged and r1.stop == "force"
    f, tau, gen = independent_measures(q1)
    assert gen < 1e-12
    assert r1.max_generalized_force == pytest.approx(gen, rel=1e-3)



@pytest.mark.parametrize("field, value", [
    ("dt_start", float("nan")), ("dt_start", 0.0), ("dt_max", 0.01), ("n_min", -1), ("n_min", 2.0),
    ("f_inc", 0.9), ("f_dec", 1.0), ("f_dec", 0.0), ("alpha_start", 1.1), ("f_alpha", 0.0),
    ("f_alpha", "x"), ("f_inc", True),
])
def test_fire_params_are_validated_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        pyjam.fire.FireParams(**{field: value})


def test_fire_params_defaults_are_bitzek_and_guenole():
    fp = pyjam.fire.FireParams()
    assert (fp.dt_start, fp.dt_max, fp.n_min, fp.f_inc, fp.f_dec, fp.alpha_start, fp.f_alpha) == (
        0.05, 0.5, 5, 1.1, 0.5, 0.1, 0.99)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fp.dt_max = 1.0


def test_fire_params_change_the_run_and_dt_shortcuts_agree():
    _, q1, r1 = run("ellipse", "fire")
    q2, r2 = pyjam.minimize(start("ellipse"), "fire", fire_params=pyjam.fire.FireParams(dt_max=0.5))
    np.testing.assert_array_equal(q1.positions, q2.positions)
    q3, r3 = pyjam.minimize(start("ellipse"), "fire", fire_params=pyjam.fire.FireParams(f_alpha=0.9, n_min=2))
    q4, r4 = pyjam.minimize(start("ellipse"), "fire", dt_max=0.2)
    q5, r5 = pyjam.minimize(start("ellipse"), "fire", fire_params=pyjam.fire.FireParams(dt_max=0.2))
    for r in (r3, r4):
        assert r.converged and r.iterations != r1.iterations
    np.testing.assert_array_equal(q4.positions, q5.positions)


def test_huge_max_steps_fits_the_64_bit_counter():
    """max_steps beyond a C int (100 N + 1e5 for N = 3e7) is accepted; FIRE stops on force."""
    _, q, r = run("disk", "fire", max_steps=3 * 10**9 + 100000)
    assert r.converged and r.stop == "force"


def test_diverging_fire_returns_the_start_not_nan():
    """An absurd dt_max blows the coordinates up: reported, and the start is handed back."""
    p0 = start("disk")
    q, r = pyjam.minimize(p0, "fire", dt_start=1e200, dt_max=1e300, max_steps=50)
    assert not r.converged and r.stop == "diverged"
    assert "diverged" in r.message
    np.testing.assert_array_equal(q.positions, p0.positions)
    assert np.isfinite(r.energy_per_particle)


def test_energy_model_fire_state_continues_a_run():
    """Two calls of EnergyModel.fire with the state carried over = one call (bit for bit)."""
    p = start("dimer")
    rl = rotation_lengths(p)
    fp = pyjam.fire.FireParams()
    q1 = np.ascontiguousarray(p.coordinates(rl))
    s1 = pyjam.fire.FireState.start(fp, q1.shape)
    r1 = p.model().fire(q1, rl, fp, s1, ftol=1e-12, max_steps=500)
    q2 = np.ascontiguousarray(p.coordinates(rl))
    m2 = p.copy().model()
    s2 = pyjam.fire.FireState.start(fp, q2.shape)
    a = m2.fire(q2, rl, fp, s2, ftol=1e-12, max_steps=123)
    assert a.reason == "max_steps" and a.steps == 123
    b = m2.fire(q2, rl, fp, s2, ftol=1e-12, max_steps=500 - 123)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(s1.velocities, s2.velocities)
    assert (s1.dt, s1.alpha, s1.n_pos) == (s2.dt, s2.alpha, s2.n_pos)
    assert r1.steps == a.steps + b.steps and r1.reason == b.reason


# -- one retry with a larger step cap (the jam protocol, the ladders and the shear step relax through it) --
@pytest.mark.parametrize("method", ["fire", "newton"])
@pytest.mark.parametrize("shape_key", list(CASES))
def test_retry_is_minimize_itself_when_the_first_attempt_converges(shape_key, method):
    p0, q, r = run(shape_key, method, ftol=FTOL_REACHABLE[method])
    q2, r2 = pyjam.minimize_with_retry(p0, method, ftol=FTOL_REACHABLE[method])
    assert r.converged and r2.converged
    assert np.array_equal(q2.coordinates(), q.coordinates())
    assert (r2.iterations, r2.evaluations, r2.message) == (r.iterations, r.evaluations, r.message)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape_key", list(CASES))
def test_retry_continues_a_relaxation_stopped_at_its_cap(shape_key, method):
    """Stopped at max_steps, the relaxation continues from where it stopped with 10x the cap; its
    record counts both attempts and says it was retried; a cap too small even for that is reported."""
    ftol = FTOL_REACHABLE[method]
    p0, _, full = run(shape_key, method, ftol=ftol)
    assert full.converged
    cap = max(full.iterations // 4, 1)                   # one attempt is not enough, ten times it is
    p1, short = pyjam.minimize(p0, method, ftol=ftol, max_steps=cap)
    assert not short.converged and short.stop == "max_steps"
    q, r = pyjam.minimize_with_retry(p0, method, ftol=ftol, max_steps=cap)
    assert r.converged, r.message
    check_result(p0, q, r, method, ftol)
    assert "retry with a step cap of " + str(10 * cap) in r.message
    # the same as a second minimize from where the first stopped (in place: the same model and pair list)
    q_by_hand, r_by_hand = pyjam.minimize(p1, method, ftol=ftol, max_steps=10 * cap, copy=False)
    assert np.array_equal(q.coordinates(), q_by_hand.coordinates())
    assert r.evaluations == short.evaluations + r_by_hand.evaluations
    assert r.iterations == short.iterations + r_by_hand.iterations
    assert r.newton_iterations == short.newton_iterations + r_by_hand.newton_iterations
    # an explicit retry cap, too small: the failure is reported, never hidden
    _, r3 = pyjam.minimize_with_retry(p0, method, ftol=ftol, max_steps=1, retry_max_steps=2)
    assert not r3.converged and r3.stop == "max_steps"
    assert "retry with a step cap of 2" in r3.message
    assert r3.iterations <= 3
