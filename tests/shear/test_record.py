"""One shear measurement: ShearRecord / measure_state, the same states through every route.

Every measurement that had two definitions has one test per definition kept, on the same states
through the generator (quasistatic_shear), the run (ShearRun arrays), a shear task stored by the
ensemble engine and read back, and a GSD export read back: f_r per particle pair and per monomer
pair (NaN without contacts), energy total and per particle, the nematic order S (NaN for disks).
"""
import math
import warnings

import numpy as np
import pytest

import pyjam
from pyjam import ensemble as ens
from pyjam import measure
from pyjam.minimize import rotation_lengths
from pyjam.shear import STEP_FIELDS, ShearOptions, ShearRecord
from pyjam.shear.record import fields_for, measure_state, reference_contacts
from pyjam.testing import contact_set

DGAMMA, GAMMA_MAX = 5e-3, 0.03
SHAPES = (("disk", 1.0), ("ellipse", 1.5), ("dimer", 1.5))


@pytest.fixture(scope="module")
def routes(tmp_path_factory):
    """Per case: the records of one start state through the four routes, and the relaxed states.

    Cases: disks, ellipses and dimers at phi_J + 1e-2 (N = 12, contacts change along the run) and
    dimers expanded to half their onset's packing fraction (no contact at all). The starts are the
    stored compress (and expand) tasks' packings, so that every route shears the same bits."""
    d = tmp_path_factory.mktemp("routes")
    store = d / "routes.h5"
    jams = [t for shape, alpha in SHAPES for t in ens.jam_tasks(shape, [alpha], 12, "3")]
    sheared = ens.shear_tasks(jams, dgamma=DGAMMA, gamma_max=GAMMA_MAX, dphi=1e-2, chunk_steps=4, love=True,
                              snapshot_every=1)
    dilute = ens.call_tasks("ensemble_helpers:expanded", [jams[-1]])
    sheared += ens.shear_tasks([f"{dilute[0].key}/packing"], dgamma=DGAMMA, gamma_max=2 * DGAMMA, love=True,
                               snapshot_every=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        summary = ens.run(jams + dilute + sheared, store, executor="serial")
    assert summary.failed == 0
    out = {}
    with ens.Store(store) as s:
        for t in (t for t in sheared if t.kind == "shear"):
            rec = s.record(t.key)
            key, _, name = t.source.partition("/")
            start = s.record(key).packing(name)
            out[(start.shape, "dilute" if key == dilute[0].key else "compressed")] = (start, rec.shear_run(),
                                                                                     t.params)
    cases = {}
    for case, (start, stored, params) in out.items():
        gmax = params["gamma_max"]
        gen = list(pyjam.quasistatic_shear(start, DGAMMA, gmax, love=True, keep_packings=True))
        run = pyjam.shear_run(start, DGAMMA, gmax, love=True, snapshot_every=1)
        frames = stored.frames()
        routes = {"generator": [r for r, _ in gen], "run": run.records(), "store": stored.records()}
        try:
            import gsd  # noqa: F401
            path = pyjam.save_gsd(d / f"{case[0]}_{case[1]}.gsd", frames)
            routes["gsd"] = [r for r, _ in pyjam.load_gsd(path, records=True)]
        except ImportError:
            pass
        cases[case] = {"routes": routes, "states": [p for _, p in gen], "run": run, "stored": stored}
    return cases


CASES = [(s, "compressed") for s, _ in SHAPES] + [("dimer", "dilute")]


@pytest.mark.parametrize("case", CASES)
def test_every_route_gives_the_same_records(routes, case):
    """The generator's records, the run's arrays, the stored run's and a GSD file's: equal, field by field
    (NaN matching NaN; wall_time aside), and bit for bit in every array of the run and the stored run."""
    c = routes[case]
    if "gsd" not in c["routes"]:
        pytest.importorskip("gsd")
    ref = c["routes"]["generator"]
    assert len(ref) == len(c["run"]) == len(c["stored"])
    for name, recs in c["routes"].items():
        assert recs == ref, name
        assert all(isinstance(r, ShearRecord) for r in recs)
    for k in c["run"].steps:
        if k != "wall_time":
            a, b = c["run"].steps[k], c["stored"].steps[k]
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), k
    assert set(c["run"].steps) == set(fields_for(case[0], True))
    # a few fields by name, so that an empty route cannot pass
    assert [r.gamma for r in ref] == pytest.approx(np.arange(len(ref)) * DGAMMA, abs=1e-15)
    assert all(r.converged for r in ref) and ref[-1].stop == "force"


@pytest.mark.parametrize("case", CASES)
def test_f_r_per_particle_pair_and_per_monomer_pair(routes, case):
    """f_r = |C(gamma) minus C(0)| / |C(gamma)| with contacts counted by particle pair; f_r_monomer by
    monomer pair (ellipses, disks: the same number); both NaN without contacts. Against an all-pairs
    NumPy search of the relaxed states."""
    c = routes[case]
    start = contact_set(c["states"][0])
    pairs0 = {(i, j) for i, j, _, _ in start}
    changed = False
    for rec, p in zip(c["routes"]["generator"], c["states"]):
        now = contact_set(p)
        pairs = {(i, j) for i, j, _, _ in now}
        if case[1] == "dilute":
            assert not now and math.isnan(rec.f_r) and math.isnan(rec.f_r_monomer) and not rec.jammed
            continue
        assert rec.f_r == len(pairs - pairs0) / len(pairs)
        assert rec.f_r_monomer == len(now - start) / len(now)
        if case[0] != "dimer":
            assert rec.f_r_monomer == rec.f_r
        changed |= rec.f_r > 0
    assert changed or case[1] == "dilute"             # contacts did change along the run


@pytest.mark.parametrize("case", CASES)
def test_energy_total_and_per_particle(routes, case):
    """energy = V (Packing.energy), energy_per_particle = V / N exactly."""
    c = routes[case]
    for rec, p in zip(c["routes"]["generator"], c["states"]):
        assert rec.energy_per_particle == rec.energy / p.n
        assert rec.energy == pytest.approx(p.energy(), rel=1e-13, abs=1e-300)
        assert rec.energy_per_particle == pytest.approx(p.energy_per_particle(), rel=1e-13, abs=1e-300)
    if case[1] == "dilute":
        assert all(r.energy == 0.0 for r in c["routes"]["generator"])
    else:
        assert all(r.energy > 0 for r in c["routes"]["generator"])


@pytest.mark.parametrize("case", CASES)
def test_nematic_order_and_director(routes, case):
    """S = largest eigenvalue of Q = <2 u u - 1>, theta_0 its director; NaN for disks (no orientation)."""
    c = routes[case]
    for rec, p in zip(c["routes"]["generator"], c["states"]):
        if case[0] == "disk":
            assert math.isnan(rec.nematic) and math.isnan(rec.director)
            continue
        u = np.column_stack([np.cos(p.angles), np.sin(p.angles)])
        q = 2 * u.T @ u / p.n - np.eye(2)
        assert rec.nematic == pytest.approx(np.linalg.eigvalsh(q)[-1], rel=1e-12)
        assert np.cos(2 * (p.angles - rec.director)).mean() == pytest.approx(rec.nematic, rel=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_the_stresses_of_a_record(routes, case):
    """sigma_xy: the centre virial; sigma_xy_love: the Love form (asked for here), equal to it; sigma_xy_monomer:
    dimers only, the monomer-pair sum."""
    c = routes[case]
    for rec, p in zip(c["routes"]["generator"], c["states"]):
        assert rec.sigma_xy == p.stress()[0, 1]
        assert rec.pressure == pytest.approx(p.pressure(), rel=1e-14, abs=1e-300)
        assert rec.sigma_xy_love == pytest.approx(rec.sigma_xy, rel=1e-10, abs=1e-16)
        if case[0] == "dimer":
            assert rec.sigma_xy_monomer == measure.monomer_virial_stress(p)[0, 1]
        else:
            assert rec.sigma_xy_monomer is None


def test_a_record_without_the_optional_stresses(routes):
    """Without love=True no Love stress is measured (None in the record, no array in the run, no GSD chunk)."""
    start = routes[("ellipse", "compressed")]["states"][0]
    rec = next(iter(pyjam.quasistatic_shear(start, DGAMMA, DGAMMA)))
    assert rec.sigma_xy_love is None and rec.sigma_xy_monomer is None
    run = pyjam.shear_run(start, DGAMMA, DGAMMA, modulus=False)
    assert run.record(0) == rec and "sigma_xy_love" not in run.steps


def test_record_dict_round_trip_and_equality():
    rec = ShearRecord(gamma=0.1, sigma_xy=1e-3, sigma_xy_love=None, sigma_xy_monomer=None, pressure=1e-2,
                      energy=2.0, energy_per_particle=0.5, z=4.1, n_contacts=8, n_rattlers=0, f_r=float("nan"),
                      f_r_monomer=float("nan"), nematic=float("nan"), director=float("nan"), max_force=1e-14,
                      converged=True, jammed=False, evaluations=12, wall_time=0.5, stop="force", message="ok")
    d = rec.to_dict()
    assert list(d) == list(STEP_FIELDS)
    back = ShearRecord.from_dict({k: np.array([v]) if isinstance(v, float) else v for k, v in d.items()})
    assert back == rec and type(back.n_contacts) is int and type(back.converged) is bool
    assert rec == ShearRecord.from_dict(dict(d, wall_time=9.0))            # wall_time is not compared
    assert rec != ShearRecord.from_dict(dict(d, f_r=0.0))                  # NaN is not 0
    with pytest.raises(ValueError, match="'energy'"):
        ShearRecord.from_dict({k: v for k, v in d.items() if k != "energy"})
    with pytest.raises(TypeError):
        hash(rec)


def test_measure_state_is_the_run_of_one_state(routes):
    """measure_state of a start with nothing to relax is the first record of a run (and of the generator)."""
    c = routes[("dimer", "compressed")]
    p = c["run"].start
    opts = ShearOptions(love=True).resolved("dimer")
    rec = measure_state(p.copy(), reference_contacts(p), opts, gamma=0.0, rot_len=rotation_lengths(p))
    assert rec == c["run"].record(0) and math.isnan(rec.wall_time)
    assert rec.f_r == 0.0 and rec.f_r_monomer == 0.0 and (rec.stop, rec.message, rec.evaluations) == ("", "", 0)
