"""ShearOptions: every shear parameter validated once, in one place."""
import dataclasses
import pickle

import pytest

import pyjam
import pyjam.testing
from pyjam import ensemble as ens
from pyjam.cli import main
from pyjam.ensemble import kinds
from pyjam.shear import MAX_SHEAR_STEPS, ShearOptions
from pyjam.shear.options import NAMES, PARAMS, split_keywords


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
def test_a_run_of_billions_of_steps_is_refused_before_it_starts(kwargs, tmp_path):
    """Every entry point that shears takes its parameters through ShearOptions, so each refuses the
    10^9-10^12-step runs (the generator at the call, before a step; the tasks before any task runs)."""
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        ShearOptions(**kwargs)
    p = pyjam.random_packing("disk", 1.0, 12, 0.5, 1)
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        pyjam.shear_run(p, **kwargs)
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        pyjam.quasistatic_shear(p, **kwargs)                       # no next(): refused at the call
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        pyjam.quasistatic_shear(p, options=ShearOptions(), **kwargs)
    jam = ens.jam_tasks("disk", [1.0], 12, "1")
    with pytest.raises(ValueError, match="MAX_SHEAR_STEPS"):
        ens.shear_tasks(jam, **kwargs)
    assert ShearOptions(dgamma=1e-3, gamma_max=1e-3 * MAX_SHEAR_STEPS).n_planned == MAX_SHEAR_STEPS


def test_the_command_line_refuses_them_with_exit_2(tmp_path, capsys):
    """`pyjam shear --gamma-max 1e9` / `--dgamma 1e-12`: exit 2 and the reason, nothing computed."""
    store = tmp_path / "s.h5"
    assert main(["jam", "--shape", "disk", "-n", "12", "--seed", "1", "-o", str(store), "-q", "--serial"]) == 0
    capsys.readouterr()
    for args in (["--gamma-max", "1e9"], ["--dgamma", "1e-12"]):
        assert main(["shear", str(store), "--serial", "-q", *args]) == 2
        assert "MAX_SHEAR_STEPS" in capsys.readouterr().err
    with ens.Store(store) as s:
        assert [r.kind for r in s.records()] == ["jam"]


def test_one_list_of_parameter_names():
    """The names of ShearOptions' fields are the shear parameters of every route: the run's stored params,
    the ensemble's shear tasks, the keyword arguments of shear_run and quasistatic_shear."""
    assert NAMES == tuple(f.name for f in dataclasses.fields(ShearOptions))
    assert set(ShearOptions().params()) == set(NAMES) | {"n_planned"} == set(PARAMS)
    assert set(kinds.SHEAR_RUN_PARAMS) == set(NAMES) | {"modulus"}
    assert set(kinds.SHEAR_TASK_PARAMS) == set(NAMES) | {"modulus", "chunk_steps"}
    resolved = kinds.resolve_params("shear", {"ftol": 1e-12})
    assert set(resolved) == set(kinds.SHEAR_TASK_PARAMS) and resolved["ftol"] == 1e-12
    assert split_keywords({"ftol": 1e-12, "rule": "energy"}) == {"ftol": 1e-12, "minimize_options": {"rule": "energy"}}
    with pytest.raises(ValueError, match="minimize_options"):
        split_keywords({"minimize_options": {"rule": "energy"}, "rot_len": 1.0})
    o = ShearOptions.of(ShearOptions(dgamma=2e-3), ftol=1e-12)
    assert (o.dgamma, o.ftol) == (2e-3, 1e-12)
    with pytest.raises(ValueError, match="options must be a ShearOptions"):
        ShearOptions.of({"dgamma": 1e-3})


def test_an_options_object_drives_every_route():
    """shear_run(options=...) and quasistatic_shear(options=...) equal their keyword forms; on resuming,
    an options object that differs from the run's is refused like a keyword."""
    p = pyjam.compress(pyjam.testing.jammed_packing("disk", 1.0, 12, 1), 1e-2)
    opts = ShearOptions(dgamma=2e-3, gamma_max=4e-3, ftol=1e-12, love=True)
    a = pyjam.shear_run(p, options=opts, modulus=False)
    b = pyjam.shear_run(p, 2e-3, 4e-3, ftol=1e-12, love=True, modulus=False)
    assert a.params == b.params == opts.resolved("disk").params() and a.records() == b.records()
    assert list(pyjam.quasistatic_shear(p, options=opts)) == a.records()
    with pytest.raises(ValueError, match="ftol"):
        pyjam.shear_run(resume=a, options=opts.replace(ftol=1e-13))
    assert pyjam.shear_run(resume=a, options=opts.replace(gamma_max=6e-3)).n_done == 3
