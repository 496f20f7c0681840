"""Small-N physics regression of the jamming protocol ``pyjam.jam`` (Schreck, Xu and O'Hern, Appendix C).

Oracles (docs/references.md, "Isostatic counting"): a jammed packing at positive
pressure in a periodic 2D box has at least ``N_c = d_f N' - 1`` contacts among
its ``N'`` non-rattlers (dimers: minus the rotational rattlers ``N_u``). Disks
reach it exactly, ``N_c = 2 (N' - 1) + 1``, so ``z_J = 4 - 2/N'``; dimers are
isostatic; ellipses are hypostatic (``N_c < 3 N' - 1``, ``z_J`` clearly below 6).
pyjam reports ``jam_result.n_contacts_iso = d_f N' - 1 - N_u`` (the "+1" of positive
pressure is already in it: ``2 (N' - 1) + 1 = 2 N' - 1``).
"""

import math
import warnings

import numpy as np
import pytest

import pyjam
from pyjam.minimize import rotation_lengths
from pyjam.options import JamOptions

N = 48
VTOL = 1e-12
_cache = {}


def jammed(shape, alpha, n, seed, **kw):
    """jam(...) once per argument set, with the warnings it emitted."""
    key = (shape, alpha, n, seed, tuple(sorted(kw.items())))
    if key not in _cache:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            p = pyjam.jam(shape, alpha, n, seed, kw.pop("vtol", VTOL), **kw)
        _cache[key] = (p, [x for x in w if issubclass(x.category, RuntimeWarning)])
    return _cache[key]


def check_onset(p, vtol):
    """Converged, in the target band, force balanced, and jam_result consistent with the packing."""
    i = p.jam_result
    assert i.converged is True, i.message
    assert vtol <= i.v_per_n <= 2 * vtol
    # the returned packing is the one in the band (re-measured, not copied from history)
    v = p.energy_per_particle()
    assert vtol <= v <= 2 * vtol
    assert v == pytest.approx(i.v_per_n, rel=1e-9)
    assert i.phi_J == pytest.approx(p.packing_fraction(), rel=1e-15)
    # force balance at the tolerance the protocol used
    ftol = i.ftol
    g = p.gradient()
    assert np.hypot(g[:, 0], g[:, 1]).max() < ftol * (1 + 1e-6)
    if p.rotational:  # generalized force of the scaled rotation: |tau_i| / l_i
        assert np.max(np.abs(g[:, 2]) / rotation_lengths(p)) < ftol * (1 + 1e-6)
    # every step's minimization converged (never trust an unconverged state)
    assert all(rec["converged"] for rec in i.history)
    stats = p.contact_statistics()
    assert stats["n_contacts"] == i.n_contacts
    assert stats["n_rattlers"] == i.n_rattlers
    assert stats["n_contacts_iso"] == i.n_contacts_iso
    assert stats["z"] == i.z_J
    nprime = p.n - i.n_rattlers
    assert nprime > 0
    assert i.z_J == pytest.approx(2 * i.n_contacts / nprime, rel=1e-15)
    assert i.n_contacts_iso == p.dof_per_particle * nprime - 1 - i.n_rotational_rattlers
    return nprime


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_disks_isostatic_exactly(seed):
    p, warns = jammed("disk", 1.0, N, seed)
    nprime = check_onset(p, VTOL)
    i = p.jam_result
    assert not warns
    assert i.n_rotational_rattlers == 0
    assert i.n_contacts == 2 * (nprime - 1) + 1
    assert i.n_contacts == i.n_contacts_iso
    assert i.z_J == pytest.approx(4.0 - 2.0 / nprime, rel=1e-14)
    assert 0.80 <= i.phi_J <= 0.86


@pytest.mark.parametrize("n, seed", [(24, 1), (48, 1)])
def test_disks_vtol_1e16(n, seed):
    """The band of the LAMMPS and jax-md runs of docs/references.md: still exactly isostatic."""
    p, warns = jammed("disk", 1.0, n, seed, vtol=1e-16)
    nprime = check_onset(p, 1e-16)
    assert not warns
    assert p.jam_result.options.vtol == 1e-16
    assert p.jam_result.n_contacts == 2 * (nprime - 1) + 1
    assert 0.80 <= p.jam_result.phi_J <= 0.87
    # ftol follows the band: 1e-4 sqrt(vtol), floored at 1e-14
    assert p.jam_result.ftol == max(1e-4 * math.sqrt(1e-16), 1e-14)
    if n == N:
        # the same seed at vtol = 1e-12 sits a little above: phi - phi_J ~ sqrt(V/N)
        p12, _ = jammed("disk", 1.0, N, seed)
        assert 0.0 < p12.jam_result.phi_J - p.jam_result.phi_J < 1e-4


@pytest.mark.parametrize("seed", [1, 2])
def test_dimers_isostatic(seed):
    p, warns = jammed("dimer", 1.5, N, seed)
    nprime = check_onset(p, VTOL)
    i = p.jam_result
    assert not warns
    nu = i.n_rotational_rattlers
    assert i.n_contacts_iso == 3 * nprime - 1 - nu
    assert i.n_contacts >= i.n_contacts_iso
    # z_J within the finite-size isostatic value 6 - (2 + 2 N_u) / N'
    assert abs(i.z_J - 6.0) <= (2.0 + 2.0 * nu) / nprime + 1e-12
    assert 0.83 <= i.phi_J <= 0.91


@pytest.mark.parametrize("seed", [1, 2])
def test_ellipses_hypostatic(seed):
    p, warns = jammed("ellipse", 1.5, N, seed)
    nprime = check_onset(p, VTOL)
    i = p.jam_result
    assert not warns
    assert i.n_rotational_rattlers == 0
    assert i.n_contacts_iso == 3 * nprime - 1
    assert i.n_contacts < i.n_contacts_iso
    assert 4.0 < i.z_J < 5.8
    # phi_J of ellipses near alpha = 1.5 lies well above the disks' ~0.84, below 0.9069
    assert 0.85 <= i.phi_J <= 0.9069


def test_jam_result_contents_and_protocol_rules():
    p, _ = jammed("disk", 1.0, N, 1)
    i = p.jam_result
    assert isinstance(i, pyjam.JamResult)
    assert p.info == {}                       # info is the user's: jam writes nothing there
    assert (i.shape, i.alpha, i.n, i.seed) == ("disk", 1.0, N, 1)
    assert i.initial == "uniform"
    opts = i.options
    assert isinstance(opts, JamOptions)
    assert opts == JamOptions()               # every default, vtol included
    assert opts.vtol == VTOL and opts.method == "fire"
    assert i.ftol == opts.resolved_ftol() == 1e-4 * math.sqrt(VTOL)
    assert opts.phi0 == 0.20 and opts.dphi == 1e-3
    # the protocol's wall time covers every minimization it ran
    assert i.wall_time >= sum(r["wall_time"] for r in i.history) > 0.0
    hist = i.history
    assert isinstance(hist, tuple) and len(hist) == i.steps >= 2
    assert all("phi" in r and "v_per_n" in r for r in hist)
    assert hist[0]["phi"] == pytest.approx(0.20, rel=1e-14)
    assert hist[-1]["v_per_n"] == i.v_per_n
    assert hist[-1]["phi"] == pytest.approx(i.phi_J, rel=1e-13)
    assert i.evaluations == sum(r["evaluations"] for r in hist)
    # Appendix C, step by step: compress while V/N < vtol, decompress while V/N > 2 vtol,
    # halve dphi at every change of direction, first dphi = 1e-3
    direction = 0
    dphi = 1e-3
    for a, b in zip(hist[:-1], hist[1:]):
        assert not (VTOL <= a["v_per_n"] <= 2 * VTOL)
        new = 1 if a["v_per_n"] < VTOL else -1
        if direction != 0 and new != direction:
            dphi *= 0.5
        direction = new
        assert b["dphi"] == dphi
        assert b["phi"] == a["phi"] + direction * dphi
    assert dphi < 1e-3 / 2**5  # it did bracket and refine
    # bracket = last unjammed and last jammed packing fractions, around phi_J
    lo, hi = i.bracket
    assert lo < i.phi_J < hi
    v_at = {r["phi"]: r["v_per_n"] for r in hist}
    assert v_at[lo] < VTOL and v_at[hi] > 2 * VTOL


def test_reproducible_bit_for_bit():
    for shape, alpha, n in [("disk", 1.0, N), ("dimer", 1.5, 24)]:
        p1, _ = jammed(shape, alpha, n, 1)
        p2 = pyjam.jam(shape, alpha, n, 1, VTOL)
        np.testing.assert_array_equal(p1.positions, p2.positions)
        np.testing.assert_array_equal(p1.angles, p2.angles)
        assert p1.box == p2.box
        assert p1.jam_result.phi_J == p2.jam_result.phi_J
        assert p1.jam_result.steps == p2.jam_result.steps
        assert [r["v_per_n"] for r in p1.jam_result.history] == [r["v_per_n"] for r in p2.jam_result.history]
    # and a different seed is a different packing
    assert jammed("disk", 1.0, N, 2)[0].jam_result.phi_J != jammed("disk", 1.0, N, 1)[0].jam_result.phi_J


@pytest.mark.parametrize("shape, alpha", [("ellipse", 1.002), ("dimer", 2.0)])
def test_stiff_cases_converge(shape, alpha):
    """Near-circular ellipses (nearly free rotations) and touching-disk dimers."""
    p, warns = jammed(shape, alpha, 24, 1)
    i = p.jam_result
    if not i.converged:
        # failure must be loud: a message and a RuntimeWarning
        assert i.message
        assert warns
    assert i.converged, i.message
    assert not warns
    nprime = check_onset(p, VTOL)
    if shape == "ellipse":
        assert i.n_contacts < i.n_contacts_iso
    else:
        assert i.n_contacts >= i.n_contacts_iso
    assert nprime >= 20


@pytest.mark.parametrize("seed", [1, 2])
def test_accelerate_same_onset(seed):
    plain, _ = jammed("disk", 1.0, N, seed)
    fast, warns = jammed("disk", 1.0, N, seed, accelerate=True)
    assert not warns
    check_onset(fast, VTOL)
    assert fast.jam_result.options.accelerate is True
    assert abs(fast.jam_result.phi_J - plain.jam_result.phi_J) < 1e-5
    assert fast.jam_result.n_contacts == plain.jam_result.n_contacts
    print(f"\ndisk N={N} seed {seed}: steps plain {plain.jam_result.steps} accelerated {fast.jam_result.steps}, "
          f"phi_J {plain.jam_result.phi_J:.9f} vs {fast.jam_result.phi_J:.9f}")


@pytest.mark.parametrize("args, kwargs, match", [
    (("disk", 1.0, 25, 1), {}, r"\bn\b"),
    (("ellipse", 0.9, 24, 1), {}, "alpha"),
    (("dimer", 2.5, 24, 1), {}, "alpha"),
    (("disk", 1.5, 24, 1), {}, "alpha"),
    (("square", 1.0, 24, 1), {}, "shape"),
    (("disk", 1.0, 24, 1), {"vtol": 0.0}, "vtol"),
    (("disk", 1.0, 24, 1), {"vtol": -1e-12}, "vtol"),
    (("disk", 1.0, 24, 1), {"vtol": float("nan")}, "vtol"),
    (("disk", 1.0, 24, 1), {"method": "sgd"}, "method"),
    (("disk", 1.0, 24, 1), {"dphi": 0.0}, "dphi"),
    (("disk", 1.0, 24, 1), {"phi0": 1.2}, "phi0"),
])
def test_invalid_arguments(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        pyjam.jam(*args, **kwargs)


@pytest.mark.parametrize("shape, alpha", [("disk", 1.0), ("dimer", 1.5), ("ellipse", 1.7)])
def test_rescale_to(shape, alpha):
    p = pyjam.random_packing(shape, alpha, 36, 0.85, 4)
    e_before = p.energy()  # builds the model and its neighbour list first
    pos, ang, box, sizes = p.positions.copy(), p.angles.copy(), p.box, p.sizes.copy()
    out = pyjam.rescale_to(p, 0.9)
    assert out is p
    assert p.packing_fraction() == pytest.approx(0.9, rel=1e-14)
    s = p.box / box
    assert s == pytest.approx(math.sqrt(0.85 / 0.9), rel=1e-14)
    np.testing.assert_allclose(p.positions, pos * s, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(p.angles, ang)
    np.testing.assert_array_equal(p.sizes, sizes)
    # the cached model follows the new box: same energy as a fresh packing
    fresh = pyjam.Packing(shape, alpha, p.positions, p.angles, p.sizes, p.box)
    assert p.energy() == pytest.approx(fresh.energy(), rel=1e-12)
    assert p.energy() > e_before
    pyjam.rescale_to(p, 0.85)
    assert p.packing_fraction() == pytest.approx(0.85, rel=1e-14)
    np.testing.assert_allclose(p.positions, pos, rtol=1e-14, atol=0)


def test_dimers_at_alpha_2_start_overlap_free_and_jam():
    """Uniform placement can cross two dimers on top of each other (a scale-invariant
    interpenetrating minimum); the default random sequential addition avoids it."""
    p0 = pyjam.random_packing("dimer", 2.0, 48, 0.2, 0, overlap_free=True)
    assert p0.energy() == 0.0
    p = pyjam.jam("dimer", 2.0, 48, 0, 1e-12)
    assert p.jam_result.converged, p.jam_result.message
    assert p.jam_result.initial == "rsa" and p.jam_result.options.initial is None
    assert 0.78 < p.jam_result.phi_J < 0.86


def test_interpenetrated_start_is_reported_not_crashed():
    with pytest.warns(RuntimeWarning, match="interpenetrating"):
        p = pyjam.jam("dimer", 2.0, 48, 0, 1e-12, initial="uniform")
    assert not p.jam_result.converged
    assert "interpenetrating" in p.jam_result.message


def test_extrapolated_onset_matches_a_tight_refinement_of_the_same_basin():
    """phi_J_extrapolated (sqrt(V) -> 0 from one probe) at vtol = 1e-12 is the onset that a
    much tighter protocol (vtol = 1e-16) finds from the returned packing itself."""
    p = pyjam.jam("disk", 1.0, 48, 1, 1e-12)
    ext = p.jam_result.phi_J_extrapolated
    assert ext is not None
    assert 0 < p.jam_result.phi_J - ext < 1e-5          # the band state sits ~1.5 sqrt(vtol) above
    r = pyjam.jam("disk", 1.0, 48, 1, 1e-16, packing=p, phi0=ext - 2e-6, dphi=1e-6)
    assert r.jam_result.converged
    assert abs(r.jam_result.phi_J_extrapolated - ext) < 1e-8
    assert abs(r.jam_result.phi_J - ext) < 1e-7


# --------------------------------------------------------------------------
# issue 7: arguments refused by name, a given packing, one failure policy
# --------------------------------------------------------------------------

@pytest.mark.parametrize("phi", [float("nan"), float("inf"), -0.5, 0.0, 1.0, 2.0, "a", None])
def test_rescale_to_refuses_bad_phi_and_leaves_the_packing_alone(phi):
    """NaN used to leave NaN positions behind, -0.5 and 0 gave raw math errors, 2.0 gave phi = 2."""
    p = pyjam.random_packing("disk", 1.0, 30, 0.5, 1)
    pos, box = p.positions.copy(), p.box
    with pytest.raises(ValueError, match="phi"):
        pyjam.rescale_to(p, phi)
    np.testing.assert_array_equal(p.positions, pos)
    assert p.box == box


def test_rescale_to_refuses_a_box_below_the_minimum_image_bound():
    p = pyjam.random_packing("ellipse", 2.0, 6, 0.3, 1, sizes=np.ones(6))
    with pytest.raises(ValueError, match=r"phi = 0.99 is too high"):
        p.rescale_to(0.99)
    assert p.packing_fraction() == pytest.approx(0.3, rel=1e-14)


BAD_JAM_ARGUMENTS = [
    ({"max_protocol_steps": 0}, "max_protocol_steps"),      # used to raise a raw IndexError
    ({"max_protocol_steps": -1}, "max_protocol_steps"),
    ({"max_protocol_steps": 2.5}, "max_protocol_steps"),
    ({"ftol_factor": -1.0}, "ftol_factor"),                  # used to be accepted
    ({"ftol_factor": "abc"}, "ftol_factor"),
    ({"min_dphi": float("nan")}, "min_dphi"),                # used to be accepted
    ({"min_dphi": 0.0}, "min_dphi"),
    ({"min_dphi": 2e-3}, "min_dphi"),                        # not below dphi
    ({"verify_factor": float("nan")}, "verify_factor"),      # used to say "ftol must be positive"
    ({"verify_factor": 0.0}, "verify_factor"),
    ({"verify_factor": 2.0}, "verify_factor"),
    ({"ftol": "abc"}, "ftol"),
    ({"ftol": -1e-10}, "ftol"),
    ({"vtol": 10.0}, "vtol"),                                # used to say "box too small"
    ({"vtol": "1e-12"}, "vtol"),
    ({"phi0": "a"}, "phi0"),
    ({"dphi": 1.5}, "dphi"),
    ({"early_exit": "yes"}, "early_exit"),
    ({"verify": 1}, "verify"),
    ({"initial": "grid"}, "initial"),
    ({"minimize_options": {"frobnicate": 1}}, "minimize_options"),
    ({"minimize_options": {"ftol": 1e-3}}, "minimize_options"),
    ({"minimize_options": [1, 2]}, "minimize_options"),
    ({"on_failure": "ignore"}, "on_failure"),
    ({"progress": 3}, "progress"),
    ({"options": {"vtol": 1e-12}}, "options"),
]


@pytest.mark.parametrize("kwargs, name", BAD_JAM_ARGUMENTS)
def test_jam_refuses_bad_options_by_name(kwargs, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        pyjam.jam("disk", 1.0, 24, 1, **kwargs)


@pytest.mark.parametrize("seed", [-1, 1.5, "x", None, True])
def test_jam_refuses_bad_seeds_by_name(seed):
    with pytest.raises(ValueError, match="seed"):
        pyjam.jam("disk", 1.0, 24, seed)


@pytest.mark.parametrize("shape, alpha, n", [("disk", 1.0, 3), ("disk", 1.0, 6), ("ellipse", 3.0, 9)])
def test_jam_refuses_too_few_particles_by_name(shape, alpha, n):
    """n = 3 used to say 'box too small'; the message names n and the smallest n that fits."""
    with pytest.raises(ValueError, match=r"n = \d+ is too small.*needs n >= \d+"):
        pyjam.jam(shape, alpha, n, 1)


def test_jam_unknown_keyword_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="frobnicate"):
        pyjam.jam("disk", 1.0, 24, 1, frobnicate=3)


def test_jam_from_a_given_packing_takes_its_shape_alpha_and_n():
    """jam(..., packing=P) used to record the ignored shape and alpha (48 disks as 'ellipse, alpha 1.7')."""
    disks48 = pyjam.random_packing("disk", 1.0, 48, 0.3, 5)
    for shape, alpha, n, name in (("ellipse", 1.7, 48, "shape"), ("disk", 1.7, 48, "alpha"),
                                  ("disk", 1.0, 24, r"\bn\b")):
        with pytest.raises(ValueError, match=name):
            pyjam.jam(shape, alpha, n, 1, packing=disks48)
    for kwargs, name in (({"sizes": np.ones(48)}, "sizes"), ({"skin": 0.2}, "skin"), ({"initial": "rsa"}, "initial"),
                         ({"seed": -2}, "seed")):
        kw = dict(kwargs)
        seed = kw.pop("seed", None)
        with pytest.raises(ValueError, match=name):
            pyjam.jam(None, None, None, seed, packing=disks48, **kw)
    with pytest.raises(ValueError, match="packing"):
        pyjam.jam(None, None, None, None, packing="not a packing")
    p = pyjam.jam(None, None, None, None, packing=disks48)
    r = p.jam_result
    assert (r.shape, r.alpha, r.n, r.seed, r.initial) == ("disk", 1.0, 48, None, "given")
    assert r.converged, r.message
    q = pyjam.jam("disk", 1.0, 48, 11, packing=disks48)       # matching values are accepted; seed recorded
    assert q.jam_result.seed == 11
    np.testing.assert_array_equal(q.positions, p.positions)


def test_jam_failure_policy():
    """One step cannot reach the band: a ConvergenceWarning (a RuntimeWarning) and converged = False,
    or a ConvergenceError with on_failure='raise'."""
    with pytest.warns(pyjam.ConvergenceWarning, match="max_protocol_steps = 1"):
        p = pyjam.jam("disk", 1.0, 24, 1, max_protocol_steps=1)
    r = p.jam_result
    assert not r.converged and r.steps == 1 and r.phi_J_extrapolated is None
    assert "max_protocol_steps = 1" in r.message
    with pytest.raises(pyjam.ConvergenceError, match="max_protocol_steps = 1"):
        pyjam.jam("disk", 1.0, 24, 1, max_protocol_steps=1, on_failure="raise")
    opts = pyjam.JamOptions(max_protocol_steps=1, on_failure="raise")
    with pytest.raises(pyjam.ConvergenceError):
        pyjam.jam("disk", 1.0, 24, 1, options=opts)
    # keywords override the options object
    with pytest.warns(pyjam.ConvergenceWarning):
        pyjam.jam("disk", 1.0, 24, 1, options=opts, on_failure="warn")

