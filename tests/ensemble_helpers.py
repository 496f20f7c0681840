"""User functions for the ensemble tests: importable by name in worker processes (tests/ is on sys.path)."""
import json
import os

import numpy as np

import pyjam
import pyjam.cli
from pyjam import ensemble as ens


def mixed_values(packing):
    """Every kind of value a store keeps."""
    return {"x": 1.5, "k": 7, "flag": True, "name": "disk", "none": None, "arr": np.arange(4.0),
            "ints": [1, 2, 3], "bools": np.array([True, False]), "mat": np.eye(2), "words": ["a", "b"],
            "nested": {"y": -2.0, "deep": {"z": [0.5]}}, "same": packing}


def fail_always(packing, reason="boom"):
    raise RuntimeError(reason)


def die(packing):
    """Kill the worker process running this task."""
    os._exit(3)


class _InterruptOnCollection:
    """An object whose finalizer receives Ctrl-C: Python prints "Exception ignored" and drops the exception."""

    def __del__(self):
        import signal
        signal.raise_signal(signal.SIGINT)


def ctrl_c_in_a_finalizer(packing):
    """A task during which the user's Ctrl-C lands inside a __del__ (where Python swallows KeyboardInterrupt)."""
    obj = _InterruptOnCollection()
    del obj
    return {"n": packing.n}

# -- shared by the tests of tests/ensemble/ --------------------------------------------------------------------
DISKS = dict(shapes="disk", alphas=[1.0], n=24)


def small_grid(seeds="0-3"):
    return ens.jam_tasks(seeds=seeds, **DISKS)


def strip_times(obj):
    """A jam record without its timing fields (the only part of a result that may differ between runs)."""
    if isinstance(obj, dict):
        return {k: strip_times(v) for k, v in obj.items() if k != "wall_time"}
    if isinstance(obj, list):
        return [strip_times(v) for v in obj]
    return obj


def values_bytes(values):
    """Values as comparable bytes: arrays bit for bit (with dtype), nested dicts recursively, the rest as JSON.

    Timings (``wall_time``: a shear run's per-step seconds and their sum) are left out.
    """
    out = {}
    for k, v in sorted(values.items()):
        if k == "wall_time":
            continue
        if isinstance(v, dict):
            out[k] = values_bytes(v)
        elif isinstance(v, np.ndarray):
            out[k] = (v.tobytes(), v.dtype.str, v.shape)
        else:
            out[k] = json.dumps(v)
    return out


def content(path):
    """Everything a store holds except provenance: {key: (status, message, values, packings)} as bytes."""
    out = {}
    with ens.Store(path) as s:
        for r in s.records():
            vals = values_bytes(r.values)
            packs = {}
            for name in r.packing_names:
                p = r.packing(name)
                packs[name] = (p.positions.tobytes(), p.angles.tobytes(), np.asarray(p.sizes).tobytes(), p.box,
                               p.strain, json.dumps(strip_times(pyjam.io.jam_info(p)), sort_keys=True))
            out[r.key] = (r.status, r.message, vals, packs)
    return out


def same_run(a, b):
    """Two ShearRuns equal bit for bit, apart from the per-step wall times."""
    assert set(a.steps) == set(b.steps)
    for k in a.steps:
        if k != "wall_time":
            assert a.steps[k].dtype == b.steps[k].dtype and a.steps[k].tobytes() == b.steps[k].tobytes(), k
    for which in ("start", "final"):
        pa, pb = getattr(a, which), getattr(b, which)
        assert pa.positions.tobytes() == pb.positions.tobytes() and pa.angles.tobytes() == pb.angles.tobytes()
        assert (pa.strain, pa.box) == (pb.strain, pb.box)
    assert a.params == b.params and a.modulus == b.modulus and a.phi_j == b.phi_j
    assert (a.snapshots is None) == (b.snapshots is None)
    for k in (a.snapshots or {}):
        assert a.snapshots[k].tobytes() == b.snapshots[k].tobytes()


def talk(params, source, report):
    """A task kind that reports one progress line and returns it (to follow the progress channel)."""
    import time

    from pyjam.ensemble import Outcome
    report(f"hello from pid {os.getpid()}")
    time.sleep(0.3)                    # the line travels through a queue's feeder thread: let it arrive first
    return Outcome(values={"pid": os.getpid()})


def grid_with_ladder():
    jam = ens.jam_tasks(["disk", "dimer"], [1.0], 24, "0") + ens.jam_tasks("ellipse", [1.5], 24, "0")
    return (jam + ens.ladder_tasks(jam, [1e-4, 1e-2])
            + ens.shear_tasks(jam[2:], dgamma=2e-3, gamma_max=0.02, dphi=1e-2, chunk_steps=4, love=True))
