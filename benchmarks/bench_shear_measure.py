"""The cost of measuring one relaxed state: pyjam.shear.record.measure_state (every route since the one
shear measurement) against the two measurements it replaced, copied here from f143565 (shear_run's
``_measure`` and quasistatic_shear's ``_record``, which evaluated the contacts three times), interleaved in
one process on one sheared state (phi_J + 1e-2, alpha 1.5; ellipses N = 480, dimers N = 240); medians of
200 repeats. Results: benchmarks/results/shear-measure.md.

    OPENBLAS_NUM_THREADS=1 python -P benchmarks/bench_shear_measure.py
"""
import statistics
import time
import warnings

import numpy as np

import pyjam
from pyjam.testing import jammed_packing
from pyjam.measure import (changed_fraction, contact_codes, is_jammed, monomer_virial_stress,
                           nematic_order, virial_stress)
from pyjam.packing import contact_network
from pyjam.policy import generalized_force
from pyjam.minimize import rotation_lengths
from pyjam.shear import ShearOptions
from pyjam.shear.record import measure_state, reference_contacts
warnings.simplefilter("ignore")

def old_measure(p, codes0, love, rattler_threshold, p_min, rot_len):     # run.py at f143565
    c = p.contacts(points=love)
    e, grad = p.model().energy_gradient(p.coordinates(), np.ones(p.n))
    scaled = grad if grad.shape[1] == 2 else np.column_stack([grad[:, :2], grad[:, 2] / rot_len])
    sv = virial_stress(c.force, c.rij, p.box)
    net = contact_network(p.n, c, p.shape, rattler_threshold)
    pressure = float(-0.5 * np.trace(sv))
    out = {"sigma_xy": float(sv[0, 1]), "pressure": pressure, "energy": float(e), "z": float(net["z"]),
           "n_contacts": int(net["n_contacts"]), "n_rattlers": int(net["n_rattlers"]),
           "f_r": changed_fraction(codes0[0], contact_codes(c.i, c.j, p.n)),
           "max_force": generalized_force(scaled)[2], "jammed": is_jammed(net["n_contacts"], pressure, p_min)}
    out["nematic"], out["director"] = nematic_order(p.angles)
    if p.shape == "dimer":
        out["sigma_xy_monomer"] = float(monomer_virial_stress(p, c)[0, 1])
        out["f_r_monomer"] = changed_fraction(codes0[1], contact_codes(c.i, c.j, p.n, c.k_i, c.k_j))
    return out

def old_record(p, keys0):                                                  # step.py at f143565
    c = p.contacts()
    keys = set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist()))
    f_r = len(keys - keys0) / len(keys) if keys else 0.0
    sig = p.stress("virial")
    return (sig[0, 1], -0.5 * np.trace(sig), p.energy_per_particle(), p.contact_number()[0], f_r, p.nematic_order())

for shape, n in (("ellipse", 480), ("dimer", 240)):
    p = pyjam.compress(jammed_packing(shape, 1.5, n, 1), 1e-2)
    q, _ = pyjam.shear.shear_step(p, 1e-3)
    rl = rotation_lengths(p)
    c = p.contacts()
    codes0 = (contact_codes(c.i, c.j, p.n),
              contact_codes(c.i, c.j, p.n, c.k_i, c.k_j) if shape == "dimer" else None)
    keys0 = set(zip(c.i.tolist(), c.j.tolist(), c.k_i.tolist(), c.k_j.tolist()))
    ref = reference_contacts(p)
    opts = ShearOptions().resolved(shape)
    t = {"run_old": [], "gen_old": [], "new": []}
    variants = (("run_old", lambda: old_measure(q, codes0, False, 3, opts.p_min, rl)),
                ("gen_old", lambda: old_record(q, keys0)),
                ("new", lambda: measure_state(q, ref, opts, gamma=1e-3, rot_len=rl)))
    for _ in range(200):
        for name, f in variants:
            t0 = time.perf_counter()
            f()
            t[name].append(time.perf_counter() - t0)
    m = {k: statistics.median(v) for k, v in t.items()}
    print(f"{shape} N={n}: median us old run measurement {1e6*m['run_old']:.0f}, old generator record "
          f"{1e6*m['gen_old']:.0f}, measure_state {1e6*m['new']:.0f}; new/old run {m['new']/m['run_old']:.3f}, "
          f"new/old generator {m['new']/m['gen_old']:.3f}")
