"""Ensembles of packings: a grid of tasks, run anywhere, stored safely, resumed for free.

Define a grid, run it into a store, read the store::

    from pyjam import ensemble as ens
    tasks = ens.jam_tasks("ellipse", [1.1, 1.5], n=120, seeds="0-19")
    summary = ens.run(tasks, "onset.h5", workers=2)         # or executor="local" / a Dask address
    with ens.Store("onset.h5") as s:
        phi = [r.values["phi_J"] for r in s.records(kind="jam", status="ok", alpha=1.5)]

Rerunning the same grid skips what is stored; a ``kill -9`` loses only the
tasks in flight. Modules: :mod:`~pyjam.ensemble.task` (task and key),
:mod:`~pyjam.ensemble.kinds` (what each kind computes),
:mod:`~pyjam.ensemble.grid` (grids), :mod:`~pyjam.ensemble.store` (the
store), :mod:`~pyjam.ensemble.executors` (where tasks run),
:mod:`~pyjam.ensemble.engine` (the run loop), :mod:`~pyjam.ensemble.progress`.
"""
from .task import Task, task_key, canonical_json
from .kinds import Outcome, register_kind, get_kind, jam_outcome, shear_run_of, resolve_params, jam_protocol
from .grid import (parse_seeds, parse_floats, jam_tasks, ladder_tasks, compress_tasks, shear_tasks,
                   shear_study_tasks, call_tasks)
from .store import Store, StoreWriter, Record, StoreLockedError
from .executors import SerialExecutor, ProcessExecutor, DaskExecutor, ExecutorError, default_workers
from .engine import run, execute, RunSummary
from .progress import Progress

__all__ = ["Task", "task_key", "canonical_json", "Outcome", "register_kind", "get_kind", "jam_outcome",
           "shear_run_of", "resolve_params", "jam_protocol", "parse_seeds", "parse_floats", "jam_tasks",
           "ladder_tasks", "compress_tasks", "shear_tasks", "shear_study_tasks", "call_tasks",
           "Store", "StoreWriter", "Record", "StoreLockedError", "SerialExecutor", "ProcessExecutor",
           "DaskExecutor", "ExecutorError", "default_workers", "run", "execute", "RunSummary", "Progress"]
