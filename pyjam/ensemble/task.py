"""A task: a kind, its parameters and (optionally) the stored result it starts from.

A task's result is a deterministic function of ``(kind, params, source)``
alone, so the three together name the result: :attr:`Task.key` is a hash of
their canonical JSON (sorted keys, floats written with ``repr``, so a value
round-trips exactly). Two tasks with equal parameters have equal keys on
every machine and in every run, which is what makes a store resumable. The
grid functions (:mod:`pyjam.ensemble.grid`) give a task its parameters
*resolved* (every option with its default, :func:`pyjam.ensemble.kinds.resolve_params`),
so the key names the whole computation; a Task made by hand hashes what it is given.
"""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from ..io.store_format import key_of

__all__ = ["Task", "canonical", "canonical_json", "task_key"]


def canonical(value, where="params"):
    """``value`` as plain JSON types: dict (str keys), list, str, int, float, bool, None.

    NumPy scalars and arrays become Python numbers and lists; tuples become
    lists. NaN and infinities are refused (JSON has none, and a parameter
    that is not a number is a mistake).
    """
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ValueError(f"{where}: keys must be strings, got {k!r}")
            out[k] = canonical(v, f"{where}[{k!r}]")
        return out
    if isinstance(value, (list, tuple)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return canonical(value.tolist(), where)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{where} must be finite, got {v!r}")
        return v
    if value is None or isinstance(value, str):
        return value
    raise ValueError(f"{where}: a task parameter must be JSON-able (numbers, strings, lists, dicts), "
                     f"got {type(value).__name__}")


def canonical_json(value) -> str:
    """Canonical JSON text: sorted keys, no spaces, shortest round-trip floats."""
    return json.dumps(canonical(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def task_key(kind: str, params: dict, source) -> str:
    """The stable key of a task: :func:`pyjam.io.store_format.key_of` of its canonical JSON (SHA-256, 20 hex digits)."""
    return _key_of_canonical(kind, canonical(params), source)


def _key_of_canonical(kind, params, source):
    """:func:`task_key` of parameters already canonical (:func:`canonical`): their JSON text is hashed as is."""
    return key_of(json.dumps({"kind": kind, "params": params, "source": source}, sort_keys=True,
                             separators=(",", ":"), allow_nan=False))


@dataclasses.dataclass(frozen=True)
class Task:
    """One unit of work of an ensemble.

    Attributes
    ----------
    kind : str
        A registered task kind (:func:`pyjam.ensemble.register_kind`):
        ``"jam"``, ``"ladder"``, ``"shear"``, ``"call"`` or a user's.
    params : dict
        Every parameter that determines the result (JSON-able).
    source : str or None
        The stored packing this task starts from: ``"KEY"`` (the packing
        named ``"packing"`` of task KEY, e.g. a jam task's onset state) or
        ``"KEY/NAME"`` (its packing NAME, e.g. ``"KEY/rung_003"`` of a ladder
        that kept its packings).
    """
    kind: str
    params: dict
    source: str | None = None

    def __post_init__(self):
        if not isinstance(self.kind, str) or not self.kind:
            raise ValueError(f"kind must be a non-empty string, got {self.kind!r}")
        if self.source is not None and not isinstance(self.source, str):
            raise ValueError(f"source must be a task key (str) or None, got {self.source!r}")
        object.__setattr__(self, "params", canonical(dict(self.params)))
        object.__setattr__(self, "_key", _key_of_canonical(self.kind, self.params, self.source))

    @property
    def key(self) -> str:
        """:func:`task_key` of the task (computed once: a Task is frozen)."""
        return self._key  # type: ignore[attr-defined]  # set in __post_init__ (frozen)

    def spec(self) -> dict:
        """``{"kind", "params", "source"}``: what the key hashes and the store records."""
        return {"kind": self.kind, "params": self.params, "source": self.source}

    def label(self) -> str:
        """A short human-readable description (for progress lines)."""
        p = self.params
        if self.kind == "jam":
            return f"jam {p.get('shape')} alpha={p.get('alpha'):g} N={p.get('n')} seed={p.get('seed')}"
        src = f" of {self.source[:8]}" if self.source else ""
        return f"{self.kind}{src}"

    def __hash__(self):
        return hash(self.key)
