"""User functions for the ensemble tests: importable by name in worker processes (tests/ is on sys.path)."""
import os

import numpy as np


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


def expanded(packing, factor=0.5):
    """The packing rescaled to ``factor`` times its packing fraction: no particle touches another."""
    q = packing.copy()
    q.rescale_to(factor * q.packing_fraction())
    return {"packing": q}
