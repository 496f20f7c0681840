"""pyjam.ensemble.task: a task and its key (canonical, from resolved parameters)."""

import numpy as np
import pytest

from pyjam import ensemble as ens


def test_task_key_is_canonical():
    a = ens.Task("jam", {"shape": "disk", "alpha": 1.0, "n": 24, "seed": 3})
    b = ens.Task("jam", {"seed": np.int64(3), "n": 24, "alpha": np.float64(1.0), "shape": "disk"})
    assert a.key == b.key and len(a.key) == 20
    assert ens.Task("jam", dict(a.params, seed=4)).key != a.key
    assert ens.Task("jam", dict(a.params, alpha=1.0 + 2 ** -52)).key != a.key     # floats round-trip exactly
    assert ens.Task("ladder", {"dphis": [1e-3]}, a.key).key != ens.Task("ladder", {"dphis": [1e-3]}, b.key + "/x").key
    with pytest.raises(ValueError, match="finite"):
        ens.Task("jam", {"alpha": float("nan")})
    with pytest.raises(ValueError, match="JSON-able"):
        ens.Task("jam", {"f": object()})


def test_a_key_names_the_resolved_computation():
    """The grid functions resolve every parameter: a value given explicitly and the same value by default make
    one task (before, `vtol=1e-12` given and omitted, or method="fire" given and omitted, were two keys)."""
    a = ens.jam_tasks("disk", [1.0], 24, "0-2")
    b = ens.jam_tasks("disk", [1.0], 24, "0-2", vtol=1e-12, method="fire", max_protocol_steps=20000, initial="uniform")
    assert [t.key for t in a] == [t.key for t in b]
    assert ens.jam_tasks("disk", [1.0], 24, "0", vtol=1e-10)[0].key != a[0].key
    assert a[0].params["ftol"] == 1e-10 and "ftol_factor" not in a[0].params        # the threshold jam uses
    # ftol given as the value the default rule gives: the same computation, the same key
    assert ens.jam_tasks("disk", [1.0], 24, "0", ftol=1e-10)[0].key == a[0].key
    ladders = [ens.ladder_tasks(a, [1e-3, 1e-2]), ens.ladder_tasks(a, [1e-2, 1e-3], ftol=1e-13, method="fire"),
               ens.ladder_tasks(a, [1e-3, 1e-2], shear_modulus={"method": "hessian"}, keep_packings=False)]
    assert [t.key for t in ladders[0]] == [t.key for t in ladders[1]] == [t.key for t in ladders[2]]
    shears = [ens.shear_tasks(a, dphi=1e-2),
              ens.shear_tasks(a, dphi=1e-2, dgamma=1e-3, gamma_max=1.0, love=False, ftol=1e-13, modulus=True,
                              rattler_threshold=3, minimize_options={}, chunk_steps=100)]
    assert [t.key for t in shears[0]] == [t.key for t in shears[1]]
    assert ens.shear_tasks(a, dphi=1e-2, love=True)[-1].key != shears[0][-1].key


def test_the_key_is_computed_once_and_is_task_key():
    t = ens.jam_tasks("disk", [1.0], 24, "0")[0]
    assert t.key == ens.task_key(t.kind, t.params, t.source) == ens.Task(t.kind, dict(t.params)).key
    assert hash(t) == hash(t.key)
