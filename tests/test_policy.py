"""The minimizer policy (pyjam.policy): one step-cap rule, one convergence measure, one method table."""
import numpy as np
import pytest

import pyjam
from pyjam import policy


@pytest.mark.parametrize("method, n, cap", [("fire", 480, 148000), ("newton", 30, 103000), ("cg", 480, 19600),
                                            ("lbfgs", 30, 10600)])
def test_default_caps_and_the_retry_cap_is_ten_times_the_first(method, n, cap):
    assert policy.default_max_steps(method, n) == cap
    assert policy.retry_max_steps(method, n) == 10 * cap
    assert policy.retry_max_steps(method, n, max_steps=7) == 70


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "10", 2**63])
def test_step_caps_are_positive_integers_below_2_63(bad):
    with pytest.raises(ValueError, match="max_steps"):
        policy.check_max_steps(bad, "fire", 10)


def test_generalized_force_is_the_force_rule_of_every_minimizer(rng):
    g = rng.normal(size=(7, 3))
    rl = rng.uniform(0.1, 0.5, size=7)
    f, t, gm = policy.generalized_force(g, rl)
    assert f == np.sqrt(np.max(g[:, 0] ** 2 + g[:, 1] ** 2))
    assert t == np.max(np.abs(g[:, 2]) * rl)
    assert gm == max(f, np.max(np.abs(g[:, 2])))
    assert policy.generalized_force(g[:, :2]) == (f, 0.0, f)
    assert policy.generalized_force(np.zeros((0, 3))) == (0.0, 0.0, 0.0)


def test_packing_and_minimizer_report_the_same_generalized_force():
    p = pyjam.random_packing("ellipse", 1.5, 30, 0.9, 3)
    q, res = pyjam.minimize(p, ftol=1e-3, max_steps=20)
    assert res.max_generalized_force == q.max_generalized_force()


def test_quasistatic_methods_by_shape():
    assert policy.quasistatic_method("ellipse") == "newton"
    assert policy.quasistatic_method("dimer") == policy.quasistatic_method("disk") == "fire"
    with pytest.raises(ValueError, match="shape"):
        policy.quasistatic_method("square")


def test_one_validator_of_minimize_options():
    from pyjam.minimize import check_minimize_options
    fp = pyjam.FireParams(dt_max=0.3)
    out = check_minimize_options({"rot_len": np.float64(1.0), "fire_params": fp}, reserved=("ftol",), owner="x")
    assert out == {"fire_params": pyjam.FireParams.coerce(out["fire_params"]).__dict__, "rot_len": 1.0}
    assert pyjam.FireParams.coerce(out["fire_params"]) == fp
    assert list(out) == sorted(out)
    with pytest.raises(ValueError, match="'ftol' is a parameter of x itself"):
        check_minimize_options({"ftol": 1.0}, reserved=("ftol",), owner="x")
    with pytest.raises(ValueError, match="unknown minimize option 'tol'"):
        check_minimize_options({"tol": 1.0}, reserved=(), owner="x")
    with pytest.raises(ValueError, match="JSON-able"):
        check_minimize_options({"rot_len": float("nan")}, reserved=(), owner="x")


def test_fire_params_travel_as_mappings():
    assert pyjam.FireParams.coerce({"dt_max": 0.2}) == pyjam.FireParams(dt_max=0.2)
    assert pyjam.FireParams.coerce(None) == pyjam.FireParams()
    with pytest.raises(ValueError, match="unknown field"):
        pyjam.FireParams.coerce({"dtmax": 0.2})
    with pytest.raises(ValueError, match="fire_params"):
        pyjam.FireParams.coerce(0.2)
    opts = pyjam.JamOptions(minimize_options={"fire_params": {"dt_max": 0.3}})
    assert dict(opts.minimize_options) == {"fire_params": {"dt_max": 0.3}}
    p = pyjam.jam("disk", 1.0, 24, 1, options=opts)
    assert p.jam_result.converged
