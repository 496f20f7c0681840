"""Writes the files of this directory with pyjam at commit f143565 (shear-run format 2, the store's shear
values before they were ShearRun.to_dict, the GSD ShearRecord before it carried every field).

    git checkout f143565 -- pyjam && python -P tests/data/shear-format-2/make.py && git checkout HEAD -- pyjam
"""
import os
import warnings

import pyjam
from pyjam import ensemble as ens

HERE = os.path.dirname(os.path.abspath(__file__))
warnings.simplefilter("ignore")
jam = ens.jam_tasks("dimer", [1.5], 12, "3")
tasks = jam + ens.shear_tasks(jam, dgamma=5e-3, gamma_max=0.02, dphi=1e-2, chunk_steps=2, love=True, snapshot_every=2)
store = os.path.join(HERE, "store.h5")
ens.run(tasks, store, executor="serial")
with ens.Store(store) as s:
    start = s.record(tasks[1].key).packing("rung_000")
    stored = s.record(tasks[2].key).shear_run()
stored.save(os.path.join(HERE, "run.h5"))
disks = pyjam.compress(pyjam.jam("disk", 1.0, 12, 3), 1e-2)
pyjam.shear_run(disks, 5e-3, 0.02, snapshot_every=2).save(os.path.join(HERE, "disk-run.h5"))
pyjam.save_gsd(os.path.join(HERE, "generator.gsd"),
               list(pyjam.quasistatic_shear(start, 5e-3, 0.02, keep_packings=True)))
print(stored, start.n)
