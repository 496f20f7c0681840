"""The typed values of the jamming protocol: JamOptions, JamResult, CompressionResult, BandSearch.

BandSearch is checked on a synthetic energy landscape, ``V/N = c (phi - phi_c)^2``
above ``phi_c`` and 0 below (harmonic contacts near onset), where the
Appendix C rules can be followed by hand.
"""
import dataclasses
import json
import math
import pickle

import numpy as np
import pytest

import pyjam
from pyjam import BandSearch, CompressionResult, JamOptions, JamResult
from pyjam.testing import jammed_packing


# --------------------------------------------------------------------------
# JamOptions
# --------------------------------------------------------------------------

def test_defaults_are_the_papers_protocol_and_frozen():
    o = JamOptions()
    assert (o.vtol, o.phi0, o.dphi, o.method) == (1e-12, 0.20, 1e-3, "fire")
    assert o.resolved_ftol() == 1e-4 * math.sqrt(1e-12)
    assert o.verify_ftol() == max(1e-2 * o.resolved_ftol(), 1e-14)
    assert o.initial_for("dimer") == "rsa" and o.initial_for("ellipse") == "uniform"
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.vtol = 1e-16
    with pytest.raises(TypeError):
        o.minimize_options["max_steps"] = 10
    assert JamOptions(ftol=3e-9).resolved_ftol() == 3e-9
    assert JamOptions(vtol=1e-24).resolved_ftol() == 1e-14          # the double-precision floor


def test_replace_validates_and_every_field_is_documented():
    o = JamOptions()
    assert o.replace(vtol=1e-16).vtol == 1e-16
    with pytest.raises(ValueError, match="vtol"):
        o.replace(vtol=-1.0)
    doc = JamOptions.__doc__
    for f in dataclasses.fields(JamOptions):
        assert f"    {f.name} :" in doc, f.name


def test_options_round_trip_through_json_and_pickle():
    o = JamOptions(vtol=1e-14, accelerate=True, minimize_options={"max_steps": 5000, "rot_len": "auto"},
                   on_failure="raise", initial="rsa")
    d = json.loads(json.dumps(o.to_dict()))
    assert JamOptions.from_dict(d) == o
    assert pickle.loads(pickle.dumps(o)) == o
    assert hash(o) == hash(JamOptions.from_dict(d))
    with pytest.raises(ValueError, match="unknown JamOptions field"):
        JamOptions.from_dict(dict(d, frobnicate=1))


def test_minimize_options_must_be_minimize_keywords():
    assert dict(JamOptions(minimize_options={"dt_max": 0.2}).minimize_options) == {"dt_max": 0.2}
    for bad in ({"nope": 1}, {"method": "cg"}, {"etol": 1.0}, {"max_steps": object()}):
        with pytest.raises(ValueError, match="minimize_options"):
            JamOptions(minimize_options=bad)


def test_a_minimize_option_reaches_the_minimizer():
    """max_steps in minimize_options caps every minimization (one retry at 10x, then a reported failure)."""
    with pytest.warns(pyjam.ConvergenceWarning, match="did not converge"):
        p = pyjam.jam("disk", 1.0, 24, 1, minimize_options={"max_steps": 2})
    assert not p.jam_result.converged and p.jam_result.history[0]["iterations"] == 22


# --------------------------------------------------------------------------
# JamResult
# --------------------------------------------------------------------------

def test_jam_result_round_trips_through_json():
    p = jammed_packing("dimer", 1.5, 24, 2)
    r = p.jam_result
    text = json.dumps(r.to_dict())                  # only JSON-able values
    back = JamResult.from_dict(json.loads(text))
    assert back == r
    assert back.options == r.options and back.history == r.history
    assert isinstance(back.bracket, tuple) and isinstance(back.rattlers, tuple)
    # without the history (compact files)
    small = r.without_history()
    assert small.history is None
    d = small.to_dict()
    d.pop("history")
    assert JamResult.from_dict(d) == small
    assert pickle.loads(pickle.dumps(r)) == r


def test_jam_result_from_dict_refuses_unknown_and_missing_fields():
    d = jammed_packing("disk", 1.0, 24, 1).jam_result.to_dict()
    with pytest.raises(ValueError, match="unknown JamResult field"):
        JamResult.from_dict(dict(d, colour="red"))
    d.pop("phi_J")
    with pytest.raises(ValueError, match="missing field.*phi_J"):
        JamResult.from_dict(d)
    with pytest.raises(ValueError, match="mapping"):
        JamResult.from_dict([1, 2])


def test_jam_result_agrees_with_the_packing():
    p = jammed_packing("ellipse", 1.5, 24, 1)
    r = p.jam_result
    s = p.contact_statistics()
    assert (r.n_contacts, r.n_rattlers, r.n_contacts_iso, r.z_J) == (s.n_contacts, s.n_rattlers,
                                                                      s.n_contacts_iso, s.z)
    assert list(r.rattlers) == np.flatnonzero(s.rattlers).tolist()
    assert r.n_prime == p.n - r.n_rattlers and r.vtol == 1e-12
    assert r.phi_J == p.packing_fraction()
    assert r.v_per_n == pytest.approx(p.energy_per_particle(), rel=1e-9)
    # a copy shares the frozen record; a subset (different particles) carries none
    assert p.copy().jam_result is r and p.subset([0, 1, 2]).jam_result is None


def test_compression_result_round_trip():
    c = CompressionResult(1e-3, 0.84, True, True, "", 120)
    assert CompressionResult.from_dict(json.loads(json.dumps(c.to_dict()))) == c


# --------------------------------------------------------------------------
# BandSearch on a synthetic landscape
# --------------------------------------------------------------------------

PHI_C, C = 0.8412345678, 3.0


def v_of(phi):
    return C * (phi - PHI_C) ** 2 if phi > PHI_C else 0.0


def drive(search, limit=10000):
    """Run the search on v_of: (phi in the band or None, phis visited)."""
    seen = [search.phi]
    for _ in range(limit):
        v = v_of(search.phi)
        if search.in_band(v):
            return search.phi, seen
        if search.advance(v) is None:
            return None, seen
        seen.append(search.phi)
    raise AssertionError("no decision")


@pytest.mark.parametrize("vtol", [1e-12, 1e-16])
def test_band_search_follows_appendix_c(vtol):
    s = BandSearch(vtol, 0.2, 1e-3, min_dphi=1e-16, phi_min=0.1)
    phi, seen = drive(s)
    assert phi is not None and s.in_band(v_of(phi))
    # the band sits sqrt(vtol / C) .. sqrt(2 vtol / C) above phi_c
    assert math.sqrt(vtol / C) * (1 - 1e-6) <= phi - PHI_C <= math.sqrt(2 * vtol / C) * (1 + 1e-6)
    lo, hi = s.bracket
    assert v_of(lo) < vtol and v_of(hi) > 2 * vtol and lo < phi < hi
    # increments: 1e-3 while compressing from 0.2, halved at each reversal
    steps = np.diff(seen)
    assert np.allclose(steps[:100], 1e-3, rtol=1e-9)
    mags = np.abs(steps)
    reversals = np.flatnonzero(np.sign(steps[1:]) != np.sign(steps[:-1])) + 1
    assert len(reversals) > 5
    for k in range(1, len(steps)):
        ratio = mags[k] / mags[k - 1]
        assert ratio == pytest.approx(0.5 if k in reversals else 1.0, rel=1e-6)


def test_band_search_accelerated_reaches_the_band_in_fewer_steps():
    plain = BandSearch(1e-12, 0.8, 1e-3, min_dphi=1e-16, phi_min=0.1)
    fast = BandSearch(1e-12, 0.8, 1e-3, min_dphi=1e-16, phi_min=0.1, accelerate=True)
    p1, s1 = drive(plain)
    p2, s2 = drive(fast)
    assert p1 is not None and p2 is not None
    assert len(s2) < len(s1)
    assert fast.bracket[0] < p2 < fast.bracket[1]


def test_band_search_gives_up_with_a_reason():
    s = BandSearch(1e-12, 0.2, 1e-3, min_dphi=1e-5, phi_min=0.1)
    assert drive(s)[0] is None and "min_dphi" in s.message
    s = BandSearch(1e-12, 0.2, 1e-3, min_dphi=1e-16, phi_min=0.1995)
    assert s.advance(1.0) is None and "overlaps do not relax" in s.message     # decompression below phi_min
    s = BandSearch(1e-12, 0.80, 0.05, min_dphi=1e-9, phi_min=0.1, phi_max=0.9)
    assert s.advance(0.0) == pytest.approx(0.85)
    assert s.advance(0.0) is None and "minimum image" in s.message
    for kw, name in (({"vtol": 0.0}, "vtol"), ({"dphi": -1.0}, "dphi"), ({"min_dphi": float("nan")}, "min_dphi")):
        args = dict(vtol=1e-12, phi=0.2, dphi=1e-3, min_dphi=1e-14, phi_min=0.1)
        args.update(kw)
        with pytest.raises(ValueError, match=name):
            BandSearch(args.pop("vtol"), args.pop("phi"), args.pop("dphi"), **args)


# --------------------------------------------------------------------------
# pyjam.testing helpers
# --------------------------------------------------------------------------

def test_find_seed_returns_the_first_qualifying_seed():
    from pyjam.testing import find_seed
    made = []

    def make(seed):
        made.append(seed)
        return seed * seed

    assert find_seed(make, lambda v: v > 10, seeds=range(1, 9)) == (4, 16)
    assert made == [1, 2, 3, 4]
    with pytest.raises(LookupError, match="none of 3 seeds"):
        find_seed(make, lambda v: v < 0, seeds=[1, 2, 3])


def test_contact_set_agrees_with_the_core_records():
    from pyjam.testing import contact_set
    for shape, alpha in (("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.5)):
        p = pyjam.random_packing(shape, alpha, 60, 0.85, 3)
        p.strain = 0.31
        c = p.contacts()
        assert contact_set(p) == set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist()))
