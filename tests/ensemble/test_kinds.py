"""pyjam.ensemble.kinds: what a task of each kind computes, and how its parameters are resolved."""

import pytest

import pyjam
from pyjam import ensemble as ens
from pyjam.ensemble import kinds


def test_a_jam_task_resolves_to_every_option_jam_uses():
    p = kinds.resolve_jam({"shape": "dimer", "alpha": 1.5, "n": 12, "seed": 3})
    fields = {f for f in pyjam.JamOptions.__dataclass_fields__} - {"ftol_factor"}
    assert set(p) == {"shape", "alpha", "n", "seed", "pw_tol", "pw_maxit", "skin"} | fields
    assert (p["initial"], p["ftol"], p["vtol"], p["method"]) == ("rsa", 1e-10, 1e-12, "fire")   # dimers: rsa
    assert p == kinds.resolve_jam(p)                                                           # a fixed point
    # the resolved parameters make the same packing as the defaults
    q = kinds.run_jam({**p, "n": 12}, None, lambda text: None).packings["packing"]
    assert q.positions.tobytes() == pyjam.jam("dimer", 1.5, 12, 3).positions.tobytes()


def test_jam_protocol_names_what_differs_from_the_defaults():
    base = {"shape": "disk", "alpha": 1.0, "n": 12, "seed": 0}
    assert kinds.jam_protocol(base) == "method=fire vtol=1e-12"
    assert kinds.jam_protocol(kinds.resolve_jam(base)) == "method=fire vtol=1e-12"
    assert kinds.jam_protocol(dict(base, vtol=1e-10, accelerate=True)) == "accelerate=True method=fire vtol=1e-10"
    assert kinds.jam_protocol(dict(base, ftol=1e-10)) == "method=fire vtol=1e-12"     # the default rule's value
    assert kinds.jam_protocol(dict(base, gone=1)) == "gone=1"                        # an old store's option: as given


def test_resolvers_are_registered_with_their_kinds():
    for name in ("jam", "ladder", "shear", "call"):
        assert ens.get_kind(name).resolve is not None
    ens.register_kind("plain", lambda p, s, r: ens.Outcome(), needs_source=False, replace=True)
    assert ens.resolve_params("plain", {"x": 1}) == {"x": 1}                          # no resolver: as given
    with pytest.raises(ValueError, match="resolve must be callable"):
        ens.register_kind("bad", lambda p, s, r: None, resolve=3)
    with pytest.raises(ValueError, match="unknown task kind"):
        ens.resolve_params("nope", {})


def test_ladder_and_shear_resolution():
    lad = kinds.resolve_ladder({"dphis": [1e-2, 1e-3]})
    assert lad["dphis"] == [1e-3, 1e-2] and lad["method"] == "fire" and lad["shear_modulus"]["method"] == "hessian"
    assert kinds.resolve_ladder(lad) == lad
    sh = kinds.resolve_shear({})
    assert sh["method"] is None and sh["p_min"] is None and sh["modulus"] is True and sh["chunk_steps"] is None
    assert "n_planned" not in sh and kinds.resolve_shear(sh) == sh
    with pytest.raises(ValueError, match="chunk_steps"):
        kinds.resolve_shear({"chunk_steps": 0})
    call = kinds.resolve_call({"function": "os.path:join", "kwargs": {}})
    assert call == {"function": "os.path:join", "kwargs": {}}
    with pytest.raises(ValueError, match="cannot import"):
        kinds.resolve_call({"function": "no.such:thing"})
