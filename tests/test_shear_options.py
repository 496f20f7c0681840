"""ShearOptions: every shear parameter validated once, in one place."""
import pickle

import pytest

import pyjam
from pyjam.shear import MAX_SHEAR_STEPS, ShearOptions


def test_defaults_are_the_papers_and_resolve_by_shape():
    o = ShearOptions()
    assert (o.dgamma, o.gamma_max, o.n_planned) == (1e-3, 1.0, 1000)
    assert o.resolved("ellipse").method == "newton" and o.resolved("dimer").method == "fire"
    assert o.resolved("disk").p_min == 100 * o.ftol
    assert ShearOptions(method="cg").resolved("ellipse").method == "cg"


def test_params_round_trip_and_pickle():
    o = ShearOptions(dgamma=-2e-3, gamma_max=0.5, method="cg", love=True, minimize_options={"rule": "energy"})
    p = o.params()
    assert p["n_planned"] == 250 and p["minimize_options"] == {"rule": "energy"}
    assert ShearOptions.from_params(p) == o
    assert pickle.loads(pickle.dumps(o)) == o


@pytest.mark.parametrize("kwargs, name", [
    (dict(dgamma=0.0), "dgamma"), (dict(dgamma=float("nan")), "dgamma"), (dict(gamma_max=-1.0), "gamma_max"),
    (dict(gamma_max=1e-5), "half a step"), (dict(method="bogus"), "method"), (dict(ftol=0.0), "ftol"),
    (dict(max_steps=0), "max_steps"), (dict(love="yes"), "love"), (dict(rattler_threshold=-1), "rattler_threshold"),
    (dict(p_min=-1.0), "p_min"), (dict(snapshot_every=0), "snapshot_every"),
    (dict(minimize_options={"ftol": 1.0}), "'ftol' is a parameter"),
    (dict(method="fire", minimize_options={"rule": "energy"}), "method='cg'"),
])
def test_bad_values_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ShearOptions(**kwargs)


@pytest.mark.parametrize("kwargs", [dict(dgamma=1e-12), dict(gamma_max=1e9), dict(dgamma=1e-9, gamma_max=1.0)])
def test_a_run_of_billions_of_steps_is_refused_before_it_starts(kwargs):
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        ShearOptions(**kwargs)
    p = pyjam.random_packing("disk", 1.0, 12, 0.5, 1)
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        pyjam.shear_run(p, **kwargs)
    assert ShearOptions(dgamma=1e-3, gamma_max=1e-3 * MAX_SHEAR_STEPS).n_planned == MAX_SHEAR_STEPS
