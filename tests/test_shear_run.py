"""shear_run / ShearRun: the physics of a quasistatic shear run, the three stresses, files and resuming."""
import dataclasses
import math
import warnings

import numpy as np
import pytest
import scipy.optimize

import pyjam
from pyjam import measure
from pyjam.geometry import minimum_image
from pyjam.shear import STEP_FIELDS


def _compressed(shape, alpha, seed, dphi=1e-2, n=24):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = pyjam.jam(shape, alpha, n, seed)
        return pyjam.compress(p, dphi)


@pytest.fixture(scope="module")
def states():
    """Relaxed packings at phi_J + 1e-2, N = 24 (seeds with a stable start, G > 0 or reversible)."""
    return {"disk": _compressed("disk", 1.0, 1), "ellipse": _compressed("ellipse", 1.5, 1),
            "dimer": _compressed("dimer", 1.5, 1)}


@pytest.fixture(scope="module")
def sheared(states):
    """Runs with Love stress to gamma = 0.03 in steps of 3e-3 (with rearrangements)."""
    return {k: pyjam.shear_run(p, 3e-3, 0.03, love=True) for k, p in states.items()}


# -- physics along a run ---------------------------------------------------------------------------

@pytest.mark.parametrize("shape", ["disk", "ellipse", "dimer"])
def test_shear_stress_is_the_strain_derivative_of_the_energy(states, shape):
    """Sigma_xy = L^-2 dV/dgamma along the relaxed path (central differences of the recorded V)."""
    dg = 1e-5
    run = pyjam.shear_run(states[shape], dg, 6 * dg, ftol=1e-14, modulus=False)
    assert run.converged.all() and np.all(run.f_r == 0)         # elastic: no contact changes
    dv = (run.energy[2:] - run.energy[:-2]) / (2 * dg) / states[shape].box ** 2
    scale = np.abs(run.sigma_xy).max()
    assert np.abs(dv - run.sigma_xy[1:-1]).max() < 1e-5 * scale   # measured 3e-8 .. 2e-7
    assert np.allclose(run.gamma, np.arange(7) * dg, rtol=0, atol=1e-18)


@pytest.mark.parametrize("shape", ["ellipse", "dimer"])
def test_lees_edwards_period_is_one_in_strain(sheared, shape):
    """The relaxed state at gamma and the same particles at gamma + 1: same energy, contacts,
    stress, and the same next steps."""
    s = sheared[shape].final
    t = s.copy()
    t.strain = s.strain + 1.0
    assert t.energy() == pytest.approx(s.energy(), rel=1e-12)
    cs, ct = s.contacts(), t.contacts()
    assert np.array_equal(measure.contact_codes(cs.i, cs.j, s.n, cs.k_i if shape == "dimer" else None,
                                                cs.k_j if shape == "dimer" else None),
                          measure.contact_codes(ct.i, ct.j, t.n, ct.k_i if shape == "dimer" else None,
                                                ct.k_j if shape == "dimer" else None))
    assert t.stress()[0, 1] == pytest.approx(s.stress()[0, 1], rel=1e-10)
    a = pyjam.shear_run(s, 3e-3, 6e-3, modulus=False)
    b = pyjam.shear_run(t, 3e-3, 6e-3, modulus=False)
    assert np.allclose(b.sigma_xy, a.sigma_xy, rtol=1e-8, atol=1e-14)
    assert np.abs(b.final.positions - a.final.positions).max() < 1e-8
    assert b.final.strain == pytest.approx(a.final.strain + 1.0, abs=1e-15)


@pytest.mark.parametrize("shape", ["disk", "ellipse", "dimer"])
def test_elastic_steps_are_reversible(states, shape):
    """+dgamma then -dgamma, three steps each, returns the start state (no contact change)."""
    p = states[shape]
    fwd = pyjam.shear_run(p, 1e-5, 3e-5, ftol=1e-14, modulus=False)
    back = pyjam.shear_run(fwd.final, -1e-5, 3e-5, ftol=1e-14, modulus=False)
    assert np.all(fwd.f_r == 0) and np.all(back.f_r == 0)
    assert abs(back.final.strain - p.strain) < 1e-18
    assert np.abs(back.final.positions - p.positions).max() < 1e-9
    if p.rotational:
        assert np.abs(back.final.angles - p.angles).max() < 1e-9
    assert back.sigma_xy[-1] == pytest.approx(fwd.sigma_xy[0], rel=1e-6)


def test_initial_modulus_is_the_hessian_route(states, sheared):
    for shape, run in sheared.items():
        assert run.modulus == pyjam.shear_modulus(states[shape])
        assert run.dphi == pytest.approx(1e-2, rel=1e-9)
        assert run.phi_j == states[shape].compression_result.phi_J_reference


def test_records_agree_with_the_packing_methods(sheared):
    for shape, run in sheared.items():
        f = run.final
        assert run.sigma_xy[-1] == f.stress()[0, 1]
        assert run.pressure[-1] == pytest.approx(f.pressure(), rel=1e-14)
        assert run.energy[-1] == pytest.approx(f.energy(), rel=1e-14)
        z, nr = f.contact_number()
        assert (run.z[-1], run.n_rattlers[-1]) == (z, nr)
        if shape == "disk":
            assert np.isnan(run.nematic).all()
        else:
            assert run.nematic[-1] == pytest.approx(f.nematic_order(), rel=1e-13)
        assert run.jammed.all() and run.converged.all()
        assert np.all(run.max_force < run.params["ftol"])
        assert np.all(run.evaluations[1:] > 0) and run.evaluations[0] == 0


# -- stress three ways ------------------------------------------------------------------------------

@pytest.mark.parametrize("shape", ["disk", "ellipse", "dimer"])
def test_love_equals_virial_on_sheared_states(sheared, shape):
    run = sheared[shape]
    assert run.f_r.max() > 0 or shape == "ellipse"                  # states that rearranged
    scale = np.abs(run.sigma_xy).max()
    assert np.abs(run.sigma_xy_love - run.sigma_xy).max() < 1e-12 * scale


def _touching_point(rij, th_i, th_j, a_i, b_i, a_j, b_j):
    """Contact point of two ellipses moved along r_ij until they just touch (the paper's Fig. 12a),
    from the support functions: r_i - r_j = A n / sqrt(n.A n) + B n / sqrt(n.B n) for the common
    normal n. Returns (sigma, vector from centre i to the point, vector from centre j)."""
    def shape_matrix(th, a, b):
        c, s = math.cos(th), math.sin(th)
        rot = np.array([[c, -s], [s, c]])
        return rot @ np.diag([(a / 2) ** 2, (b / 2) ** 2]) @ rot.T
    A, B = shape_matrix(th_i, a_i, b_i), shape_matrix(th_j, a_j, b_j)
    rhat = np.asarray(rij) / np.linalg.norm(rij)

    def h(phi):
        n = np.array([math.cos(phi), math.sin(phi)])
        return A @ n / math.sqrt(n @ A @ n) + B @ n / math.sqrt(n @ B @ n)

    def cross(phi):
        v = h(phi)
        return v[0] * rhat[1] - v[1] * rhat[0]
    grid = np.linspace(0, 2 * np.pi, 721)
    vals = [cross(x) for x in grid]
    for x0, x1, v0, v1 in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if v0 * v1 <= 0 and h(0.5 * (x0 + x1)) @ rhat > 0:
            phi = scipy.optimize.brentq(cross, x0, x1, xtol=1e-15, rtol=1e-15)
            n = np.array([math.cos(phi), math.sin(phi)])
            return np.linalg.norm(h(phi)), -A @ n / math.sqrt(n @ A @ n), B @ n / math.sqrt(n @ B @ n)
    raise AssertionError("no touching configuration found")


def test_ellipse_contact_point_is_appendix_D_on_a_sheared_state(sheared):
    """p'_ij = p_ij r_ij / sigma_ij: the just-touching contact point scaled into the overlap;
    both particles' effective points coincide, so Love = virial exactly."""
    f = sheared["ellipse"].final
    assert abs(f.strain) > 0.02
    c = f.contacts(points=True)
    a = f.major_axes
    for k in range(len(c)):
        i, j = c.i[k], c.j[k]
        sig, pt_i, pt_j = _touching_point(c.rij[k], f.angles[i], f.angles[j], a[i], f.sizes[i], a[j], f.sizes[j])
        r = np.linalg.norm(c.rij[k])
        assert 1 - r / sig == pytest.approx(c.overlap[k], rel=1e-9)
        assert np.allclose(c.p_i[k], pt_i * r / sig, rtol=0, atol=1e-11)
        assert np.allclose(c.p_j[k], pt_j * r / sig, rtol=0, atol=1e-11)
        assert np.allclose(c.p_i[k] - c.p_j[k], -c.rij[k], rtol=0, atol=1e-13)


def test_monomer_virial_of_a_compressed_diagonal_chain():
    """Four dimers tip to tip along the diagonal of the box, closing through the periodic images:
    every contact carries f = (1 - m/sigma)/sigma along u = (1, 1)/sqrt 2, centre separation R and
    monomer separation m = R - 2d. Exactly: Sigma_xy = -n f R / (2 L^2), and the monomer-pair
    virial lies n f d / L^2 above it (the compressed rigid bonds it leaves out)."""
    n, alpha, R = 4, 1.5, 1.45
    d = 0.5 * (alpha - 1.0)
    L = n * R / math.sqrt(2)
    centres = np.array([[0.3 + k * R / math.sqrt(2), 0.1 + k * R / math.sqrt(2)] for k in range(n)])
    p = pyjam.Packing("dimer", alpha, centres, np.full(n, np.pi / 4), np.ones(n), L)
    c = p.contacts()
    m = R - 2 * d
    f = (1 - m) / 1.0
    assert len(c) == n and np.allclose(np.hypot(*c.force.T), f, rtol=1e-13)
    assert np.abs(p.gradient()).max() < 1e-14                        # a static state
    sv = p.stress()
    sm = measure.monomer_virial_stress(p)
    assert sv[0, 1] == pytest.approx(-n * f * R / (2 * L ** 2), rel=1e-13)
    assert sm[0, 1] - sv[0, 1] == pytest.approx(n * f * d / L ** 2, rel=1e-12)
    assert sm[0, 0] - sv[0, 0] == pytest.approx(n * f * d / L ** 2, rel=1e-12)
    assert np.allclose(measure.bond_tension_stress(p), sm - sv, rtol=1e-12, atol=0)
    # the packing's own hook gives the same tensor
    assert np.array_equal(p.stress("monomer_virial"), sm)
    assert p.stress("monomer_virial")[0, 1] == pytest.approx(-n * f * R / (2 * L ** 2) + n * f * d / L ** 2,
                                                             rel=1e-12)


@pytest.mark.parametrize("shape, alpha", [("ellipse", 1.5), ("disk", 1.0)])
def test_monomer_virial_stress_is_refused_for_other_shapes(shape, alpha):
    p = pyjam.random_packing(shape, alpha, 12, 0.8, 0)
    with pytest.raises(ValueError, match="dimers only.*" + shape):
        p.stress("monomer_virial")
    with pytest.raises(ValueError, match="monomer_virial"):
        p.stress("centres")


def test_monomer_virial_excess_is_the_bond_stress_on_sheared_dimers(sheared):
    """Sigma_monomer - Sigma = -(1/L^2) sym sum_c F (x) (o_i - o_j) always; at force and torque balance it
    is the stress of the rigid bonds, -(2/L^2) sum_i d_i (F_i^(0).u_i) u_i (x) u_i."""
    run = sheared["dimer"]
    f = run.final
    sm, sv = measure.monomer_virial_stress(f), f.stress()
    assert run.sigma_xy_monomer[-1] == sm[0, 1]
    c = f.contacts()
    d = 0.5 * (f.major_axes - f.sizes)
    oi = np.array([(1 if k == 0 else -1) * d[i] * np.array([math.cos(f.angles[i]), math.sin(f.angles[i])])
                   for i, k in zip(c.i, c.k_i)])
    oj = np.array([(1 if k == 0 else -1) * d[j] * np.array([math.cos(f.angles[j]), math.sin(f.angles[j])])
                   for j, k in zip(c.j, c.k_j)])
    t = np.einsum("ka,kb->ab", c.force, oi - oj)
    assert np.allclose(sm - sv, -0.5 * (t + t.T) / f.box ** 2, rtol=1e-12, atol=1e-18)
    bond = measure.bond_tension_stress(f)
    assert np.allclose(sm - sv, bond, rtol=1e-8, atol=1e-9 * np.abs(sv).max())
    assert abs(sm[0, 1] - sv[0, 1]) > 1e-3 * abs(sv[0, 1])             # the difference is real
    # off balance (a random overlapping state) the bond formula no longer holds
    q = pyjam.random_packing("dimer", 1.5, 24, 0.9, 3)
    diff = measure.monomer_virial_stress(q) - q.stress()
    assert not np.allclose(diff, measure.bond_tension_stress(q), rtol=1e-3)
    with pytest.raises(ValueError, match="dimers"):
        measure.monomer_virial_stress(sheared["ellipse"].final)


def test_a_run_without_love_computes_no_contact_points(states, monkeypatch):
    calls = []
    orig = pyjam.Packing.contacts

    def spy(self, points=False):
        calls.append(points)
        return orig(self, points)
    monkeypatch.setattr(pyjam.Packing, "contacts", spy)
    run = pyjam.shear_run(states["ellipse"], 1e-3, 2e-3, modulus=False)
    assert calls and not any(calls)
    assert not hasattr(run, "sigma_xy_love")
    calls.clear()
    pyjam.shear_run(states["ellipse"], 1e-3, 2e-3, modulus=False, love=True)
    assert any(calls)


# -- contacts and order against independent computations --------------------------------------------

def _brute_monomer_contacts(p):
    """All overlapping monomer pairs (i < j, k_i, k_j) by direct numpy distances."""
    d = 0.5 * (p.major_axes - p.sizes)
    u = np.column_stack([np.cos(p.angles), np.sin(p.angles)])
    out = set()
    for i in range(p.n):
        for j in range(i + 1, p.n):
            for ki in (0, 1):
                for kj in (0, 1):
                    si, sj = (1 if ki == 0 else -1) * d[i], (1 if kj == 0 else -1) * d[j]
                    sep = minimum_image(p.positions[i] + si * u[i] - p.positions[j] - sj * u[j], p.box, p.strain)
                    if np.hypot(*sep) < 0.5 * (p.sizes[i] + p.sizes[j]):
                        out.add((i, j, ki, kj))
    return out


def test_f_r_against_a_brute_force_contact_list(sheared):
    run = sheared["dimer"]
    c0 = _brute_monomer_contacts(run.start)
    c1 = _brute_monomer_contacts(run.final)
    pairs0 = {(i, j) for i, j, _, _ in c0}
    pairs1 = {(i, j) for i, j, _, _ in c1}
    assert run.f_r[-1] == pytest.approx(len(pairs1 - pairs0) / len(pairs1), rel=1e-15)
    assert run.f_r_monomer[-1] == pytest.approx(len(c1 - c0) / len(c1), rel=1e-15)
    assert run.f_r[-1] > 0


def test_f_r_of_ellipses_against_contact_distance(sheared):
    run = sheared["ellipse"]

    def pairs(p):
        i, j = np.triu_indices(p.n, 1)
        d = minimum_image(p.positions[i] - p.positions[j], p.box, p.strain)
        sig = pyjam.contact_distance(d, p.angles[i], p.angles[j], p.major_axes[i], p.sizes[i], p.major_axes[j],
                                     p.sizes[j])
        hit = np.hypot(d[:, 0], d[:, 1]) < sig
        return set(zip(i[hit].tolist(), j[hit].tolist()))
    p0, p1 = pairs(run.start), pairs(run.final)
    assert run.f_r[-1] == pytest.approx(len(p1 - p0) / len(p1), rel=1e-15)


def test_nematic_order_of_the_run(sheared):
    run = sheared["ellipse"]
    th = run.final.angles
    u = np.column_stack([np.cos(th), np.sin(th)])
    q = 2 * u.T @ u / th.size - np.eye(2)
    assert run.nematic[-1] == pytest.approx(np.linalg.eigvalsh(q)[-1], rel=1e-12)
    assert np.cos(2 * (th - run.director[-1])).mean() == pytest.approx(run.nematic[-1], rel=1e-12)


# -- unjammed states ----------------------------------------------------------------------------------

def test_an_unjammed_start_is_flagged_and_has_no_yield_stress():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = pyjam.jam("dimer", 1.2, 24, 2)
    pyjam.rescale_to(p, p.jam_result.phi_J - 5e-3)
    p, res = pyjam.minimize(p, ftol=1e-13)
    assert res.converged
    run = pyjam.shear_run(p, 2e-3, 0.04)
    assert math.isnan(run.modulus)
    assert not run.jammed.any() and run.unjammed_fraction == 1.0
    assert np.abs(run.sigma_xy).max() < 1e-10 and np.all(run.pressure < run.params["p_min"])
    with pytest.raises(ValueError, match="too few jammed"):
        run.yield_stress()


# -- files, dicts, resuming ------------------------------------------------------------------------------

def _assert_same_run(a, b):
    assert set(a.steps) == set(b.steps)
    for k in a.steps:
        if k != "wall_time":
            assert a.steps[k].dtype == b.steps[k].dtype, k
            assert (a.steps[k] == b.steps[k]).all(), k
    for which in ("start", "final"):
        pa, pb = getattr(a, which), getattr(b, which)
        assert (pa.positions == pb.positions).all() and (pa.angles == pb.angles).all()
        assert pa.strain == pb.strain and pa.box == pb.box
    assert a.params == b.params and a.modulus == b.modulus and a.phi_j == b.phi_j
    assert (a.snapshots is None) == (b.snapshots is None)
    for k in (a.snapshots or {}):
        assert (a.snapshots[k] == b.snapshots[k]).all(), k


def test_save_load_and_dict_round_trip(sheared, tmp_path):
    for run in sheared.values():
        path = run.save(tmp_path / f"{run.shape}.h5")
        back = pyjam.ShearRun.load(path)
        for k in run.steps:
            assert np.array_equal(run.steps[k], back.steps[k], equal_nan=True), k
        assert back.params == run.params and back.complete
        # the packings' info survives, without the jamming protocol's per-step history
        assert back.final.info == {k: v for k, v in run.final.info.items() if k != "history"}
        again = pyjam.ShearRun.from_dict(run.to_dict())
        for k in run.steps:
            assert np.array_equal(run.steps[k], again.steps[k], equal_nan=True), k
    import h5py
    with h5py.File(tmp_path / "x.h5", "w") as f:
        f.attrs["format"] = "something else"
    with pytest.raises(ValueError, match="not a pyjam shear-run file"):
        pyjam.ShearRun.load(tmp_path / "x.h5")


def test_resumed_run_equals_uninterrupted_bit_for_bit(states, tmp_path):
    p = states["dimer"]
    full = pyjam.shear_run(p, 4e-3, 0.04, love=True, snapshot_every=2)
    # chunks through the plain-dict form (the ensemble store) and through a file
    part = pyjam.shear_run(p, 4e-3, 0.04, love=True, snapshot_every=2, n_steps=3)
    assert not part.complete and part.n_done == 3
    part = pyjam.shear_run(resume=pyjam.ShearRun.from_dict(part.to_dict()), n_steps=4)
    part.save(tmp_path / "part.h5")
    done = pyjam.shear_run(resume=tmp_path / "part.h5")
    assert done.complete
    _assert_same_run(full, done)


def test_interrupted_run_resumes_from_its_checkpoint(states, tmp_path):
    p = states["dimer"]
    full = pyjam.shear_run(p, 4e-3, 0.04, snapshot_every=3)
    ck = tmp_path / "ck.h5"

    def stop_at_5(k, n, row):
        if k == 5:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        pyjam.shear_run(p, 4e-3, 0.04, snapshot_every=3, checkpoint=ck, checkpoint_every=4, progress=stop_at_5)
    saved = pyjam.ShearRun.load(ck)
    assert saved.n_done == 5 and list(saved.snapshots["step"]) == [0, 3]
    done = pyjam.shear_run(p, checkpoint=ck, resume=True)
    _assert_same_run(full, done)
    # gamma_max may grow on resume: the extension equals a longer run
    longer = pyjam.shear_run(resume=done, gamma_max=0.048)
    _assert_same_run(pyjam.shear_run(p, 4e-3, 0.048, snapshot_every=3), longer)


def test_snapshots_feed_gsd_export(states, tmp_path):
    run = pyjam.shear_run(states["ellipse"], 2e-3, 0.008, snapshot_every=2, modulus=False)
    frames = run.frames()
    assert [f[0].gamma for f in frames] == list(run.gamma[::2])
    rec, last = frames[-1]
    assert (last.positions == run.final.positions).all() and last.strain == run.final.strain
    assert rec.sigma_xy == run.sigma_xy[-1] and last.energy() == pytest.approx(run.energy[-1], rel=1e-13)
    pytest.importorskip("gsd")
    pyjam.save_gsd(tmp_path / "run.gsd", frames)
    back = pyjam.load_gsd(tmp_path / "run.gsd", records=True)
    assert len(back) == len(frames)
    assert back[-1][1].strain == pytest.approx(run.final.strain) and back[-1][0].sigma_xy == rec.sigma_xy
    with pytest.raises(ValueError, match="snapshot_every"):
        pyjam.shear_run(states["ellipse"], 2e-3, 0.002, modulus=False).frames()


def test_resume_refuses_changed_parameters(sheared):
    run = sheared["dimer"]
    with pytest.raises(ValueError, match="dgamma"):
        pyjam.shear_run(resume=run, dgamma=1e-4)
    with pytest.raises(ValueError, match="ftol"):
        pyjam.shear_run(resume=run, ftol=1e-12)
    with pytest.raises(ValueError, match="packing differs"):
        pyjam.shear_run(sheared["dimer"].final, resume=run)
    assert pyjam.shear_run(resume=run, dgamma=3e-3).n_done == run.n_done


# -- failures and bad input ---------------------------------------------------------------------------

def test_unconverged_steps_are_recorded_and_reported_once(states, tmp_path):
    p = states["ellipse"]
    # FIRE capped at 3 steps (30 on the retry) cannot relax a step of 1e-2 (Newton would, in 30 iterations)
    with pytest.warns(pyjam.ConvergenceWarning, match="3 relaxation") as rec:
        run = pyjam.shear_run(p, 1e-2, 0.03, method="fire", max_steps=3, modulus=False)
    assert len([w for w in rec if issubclass(w.category, pyjam.ConvergenceWarning)]) == 1
    assert not run.converged[1:].any() and np.all(run.max_force[1:] >= run.params["ftol"])
    with pytest.raises(pyjam.ConvergenceError, match="first at step 1"):
        pyjam.shear_run(p, 1e-2, 0.03, method="fire", max_steps=3, modulus=False, on_failure="raise",
                        checkpoint=tmp_path / "f.h5")
    assert pyjam.ShearRun.load(tmp_path / "f.h5").n_done == 1


@pytest.mark.parametrize("kw,name", [({"dgamma": 0.0}, "dgamma"), ({"dgamma": float("nan")}, "dgamma"),
                                     ({"gamma_max": -1.0}, "gamma_max"), ({"gamma_max": 1e-5}, "gamma_max"),
                                     ({"method": "newtonish"}, "method"), ({"ftol": 0.0}, "ftol"),
                                     ({"max_steps": 0}, "max_steps"), ({"rattler_threshold": -1}, "rattler"),
                                     ({"p_min": -1.0}, "p_min"), ({"on_failure": "ignore"}, "on_failure"),
                                     ({"n_steps": -2}, "n_steps"), ({"checkpoint_every": 0}, "checkpoint_every"),
                                     ({"snapshot_every": 0}, "snapshot_every")])
def test_bad_parameters_are_named(states, kw, name):
    args = {"dgamma": 1e-3, "gamma_max": 2e-3, **kw}
    with pytest.raises(ValueError, match=name):
        pyjam.shear_run(states["disk"], **args)


def test_missing_packing_and_field_errors(sheared):
    with pytest.raises(ValueError, match="packing is required"):
        pyjam.shear_run()
    with pytest.raises(AttributeError, match="love=True"):
        _ = pyjam.shear_run(sheared["disk"].start, 1e-3, 1e-3, modulus=False).sigma_xy_love
    with pytest.raises(AttributeError, match="dimer"):
        _ = sheared["ellipse"].f_r_monomer
    assert set(STEP_FIELDS) >= set(sheared["dimer"].steps)


# -- the relaxation's options, and no work twice ----------------------------------------------------

def test_paper_rule_run_equals_the_loop_by_hand(states, tmp_path):
    """shear_run(method="cg", rule="energy") is the plain loop affine_shear + minimize(cg, rule="energy")."""
    p = states["dimer"]
    run = pyjam.shear_run(p, 1e-3, 4e-3, method="cg", rule="energy")
    assert run.params["minimize_options"] == {"rule": "energy"} and run.converged.all()
    q = run.start.copy()
    for k in range(1, 5):
        q = q.copy()
        pyjam.affine_shear(q, 1e-3)
        q, m = pyjam.minimize(q, "cg", ftol=1e-13, rule="energy", copy=False)
        assert run.sigma_xy[k] == q.stress()[0, 1] and run.evaluations[k] == m.evaluations
    # kept in files and checked on resume
    run.save(tmp_path / "r.h5")
    back = pyjam.ShearRun.load(tmp_path / "r.h5")
    assert back.params["minimize_options"] == {"rule": "energy"}
    more = pyjam.shear_run(resume=back, gamma_max=6e-3)
    _assert_same_run(pyjam.shear_run(p, 1e-3, 6e-3, method="cg", rule="energy"), more)
    with pytest.raises(ValueError, match="minimize_options"):
        pyjam.shear_run(resume=back, rule="force")
    with pytest.raises(ValueError, match="unknown minimize option"):
        pyjam.shear_run(p, 1e-3, 4e-3, rules="energy")
    with pytest.raises(ValueError, match="JSON-able"):
        pyjam.shear_run(p, 1e-3, 4e-3, rot_len=object())
    # parameter objects travel as dicts of their fields (stored, compared on resume)
    fp = pyjam.FireParams(dt_max=0.4)
    r = pyjam.shear_run(p, 1e-3, 2e-3, method="fire", fire_params=fp)
    assert r.params["minimize_options"] == {"fire_params": dataclasses.asdict(fp)}
    with pytest.raises(ValueError, match="method='cg'"):
        pyjam.shear_run(p, 1e-3, 4e-3, rule="energy")


def test_a_step_evaluates_the_contacts_once(states, monkeypatch):
    """Each step measures its relaxed state once (no second record of the step's start)."""
    calls = []
    orig = pyjam.Packing.contacts

    def spy(self, points=False):
        calls.append(points)
        return orig(self, points)
    monkeypatch.setattr(pyjam.Packing, "contacts", spy)
    pyjam.shear_run(states["dimer"], 1e-3, 1e-3, modulus=False)
    start = len(calls)
    pyjam.shear_run(states["dimer"], 1e-3, 4e-3, modulus=False)
    assert len(calls) - 2 * start == 3                 # three more steps, one contact evaluation each


def test_the_failure_report_names_the_minimizer_stop(states):
    with pytest.warns(pyjam.ConvergenceWarning, match="max_steps"):
        pyjam.shear_run(states["ellipse"], 1e-2, 0.01, method="fire", max_steps=3, modulus=False)
