"""The figures' studies and what a store holds of them: the grids of tasks (Figs. 1-13) and the read-only
queries that turn a store's records into rows and runs.

Grids: :class:`ShearSpec` / :func:`shear_study` (the shear study of Figs. 7-11 and 13) and
:class:`ResponseSpec` / :func:`response_grid` (the ladders of Figs. 5-6). Their tasks come from the
grid functions of :mod:`pyjam.ensemble`, which give every task its parameters resolved (every option
with its default), so a grid made here and the same grid made by ``pyjam jam`` / ``pyjam ladder`` /
``pyjam shear`` have the same keys without this module repeating the command line's values.

Queries: :func:`jam_table`, :func:`ladder_rows`, :func:`shear_runs` read a store (never writing to it,
safe while another process writes). They read the records' parameters resolved too, so that a store
begun before keys were made from resolved parameters (2026-12) is read like a new one, and the same
computation stored under an old and a new key counts once.
"""
from __future__ import annotations

import dataclasses
import json
import math
import warnings
from typing import Any

from ..ensemble import jam_protocol, jam_tasks, ladder_tasks, parse_floats, resolve_params, shear_study_tasks
from .stats import mean_sem

__all__ = ["ShearSpec", "SHEAR_QUICK", "SHEAR_FULL", "shear_study", "ResponseSpec", "RESPONSE_QUICK",
           "RESPONSE_FULL", "series", "response_grid", "records_by_key", "resolved", "labels_of", "jam_table",
           "contact_change", "ladder_rows", "shear_runs", "by_alpha", "sheared_onset"]


# ==================================================================================================
# Grids
# ==================================================================================================
@dataclasses.dataclass(frozen=True)
class ShearSpec:
    """Sizes and ranges of the shear study (Figs. 7-11, 13).

    ``n_ellipse`` is used for ellipses and disks, ``n_dimer`` for dimers (the
    paper: 480 and 240, equal numbers of disk sites). ``chunk_steps`` steps
    of a run are stored at a time (resumable).
    """
    n_ellipse: int
    n_dimer: int
    seeds: tuple
    alphas: tuple
    dphis: tuple
    gamma_max: float
    dgamma: float = 1e-3
    method: str | None = None             # None: the shape's default (pyjam.policy.quasistatic_method)
    ftol: float = 1e-13
    chunk_steps: int = 100

    def replace(self, **kw):
        """A copy with the given fields replaced (None: kept)."""
        return dataclasses.replace(self, **{k: v for k, v in kw.items() if v is not None})

    def shear_params(self) -> dict:
        """The shear-task parameters that select this spec's runs in a store."""
        out: dict[str, Any] = {"dgamma": self.dgamma, "gamma_max": self.gamma_max, "ftol": self.ftol,
                               "chunk_steps": self.chunk_steps}
        if self.method is not None:
            out["method"] = self.method
        return out

    def label(self) -> str:
        """A one-line description of the study (sizes, seeds, dgamma) for titles."""
        return (f"ellipses N = {self.n_ellipse}, dimers N = {self.n_dimer}, {len(self.seeds)} seeds, "
                f"dgamma = {self.dgamma:g}")


#: Quick mode: small packings, few seeds, gamma to 0.5 (minutes on 2 cores).
SHEAR_QUICK = ShearSpec(n_ellipse=48, n_dimer=48, seeds=(1, 2, 3), alphas=(1.0, 1.1, 1.3, 1.5),
                        dphis=(1e-1, 1e-2, 1e-3), gamma_max=0.5)


#: The paper's study: N = 480 ellipses / 240 dimers, 7 aspect ratios, 3 compressions, gamma to 1, 10 seeds.
SHEAR_FULL = ShearSpec(n_ellipse=480, n_dimer=240, seeds=tuple(range(1, 11)),
                       alphas=(1.0, 1.05, 1.1, 1.2, 1.3, 1.4, 1.5), dphis=(1e-1, 1e-2, 1e-3), gamma_max=1.0)


def shear_study(spec, shapes=("ellipse", "dimer"), alphas=None, dphis=None, jam=None, **options) -> list:
    """The tasks of (part of) a shear study: jam -> compress to phi_J + dphi -> shear_run.

    Dimer runs record the Love stress too (Fig. 13). ``options``: further
    :func:`pyjam.ensemble.shear_tasks` options (e.g. ``minimize_options={"rule": "energy"}``);
    ``jam``: jam options (default: none, ``pyjam jam``'s defaults). The tasks are those of
    ``pyjam jam`` and ``pyjam shear`` (``--love`` for dimers) with the same values: the same keys.
    """
    return shear_study_tasks(list(shapes), list(alphas or spec.alphas), {"ellipse": spec.n_ellipse,
                                                                       "dimer": spec.n_dimer},
                             list(spec.seeds), list(dphis or spec.dphis), jam=jam,
                             **dict(spec.shear_params(), **options))


@dataclasses.dataclass(frozen=True)
class ResponseSpec:
    """The linear-response study (Figs. 5 and 6): jam, then one compression ladder per packing.

    The tasks are those of the command line (``pyjam jam --seeds 0-K ... -o STORE``, then
    ``pyjam ladder STORE --dphis LO:HI:PER``) with its defaults, seeds ``0 .. seeds - 1``; so a
    script and the command line share (and resume) one store. ``dphi = (lo, hi, per_decade)`` gives the rungs exactly as
    :func:`pyjam.ensemble.parse_floats` does ``"LO:HI:PER"``. ``fit``: the window of the power-law
    fits (both G and z - z_J; the scaling window [1e-3, 1e-2] by default, issue 8).
    """
    n_ellipse: int
    n_dimer: int
    seeds: int
    alphas_ellipse: tuple
    alphas_dimer: tuple
    dphi: tuple = (1e-5, 1e-1, 2)          # lo, hi, points per decade
    fit: tuple = (1e-3, 1e-2)              # fit window of G and of z - z_J

    def replace(self, **kw):
        """A copy with the given fields replaced (None: kept)."""
        return dataclasses.replace(self, **{k: v for k, v in kw.items() if v is not None})

    def dphis(self) -> list:
        """The compressions of the ladder: ``dphi = (lo, hi, per decade)`` spelled out."""
        lo, hi, per = self.dphi
        return parse_floats(f"{lo!r}:{hi!r}:{int(per)}")


_ALPHAS = (1.0, 1.002, 1.01, 1.05, 1.1, 1.5, 2.0)


#: Quick mode: N = 48, 8 seeds, 7 aspect ratios, dphi 1e-5 ... 1e-1 at 2 per decade (about 2 min on 2 cores).
RESPONSE_QUICK = ResponseSpec(48, 48, 8, _ALPHAS, _ALPHAS)


#: The paper's sizes: ellipses N = 480, dimers N = 240, 100 seeds, dphi 1e-7 ... 1e-1 at 4 per decade
#: (the default rungs of ``pyjam ladder``).
RESPONSE_FULL = ResponseSpec(480, 240, 100, _ALPHAS, _ALPHAS, dphi=(1e-7, 1e-1, 4))


def series(spec) -> list:
    """``[(shape, alpha, N)]`` of a response spec; alpha = 1 of either family is one disk series (ellipse N)."""
    out = []
    if 1.0 in spec.alphas_ellipse or 1.0 in spec.alphas_dimer:
        out.append(("disk", 1.0, spec.n_ellipse))
    out += [("ellipse", a, spec.n_ellipse) for a in spec.alphas_ellipse if a != 1.0]
    out += [("dimer", a, spec.n_dimer) for a in spec.alphas_dimer if a != 1.0]
    return out


def response_grid(spec) -> list:
    """Jam tasks (seeds 0 .. seeds - 1) and one ladder per packing through ``spec.dphis()``.

    The same tasks (and keys) as ``pyjam jam`` / ``pyjam ladder`` with their defaults.
    """
    jams = []
    for shape, alpha, n in series(spec):
        jams += jam_tasks(shape, [alpha], n, range(spec.seeds))
    return jams + ladder_tasks(jams, spec.dphis())


# ==================================================================================================
# Reading a store (read-only; never disturbs a writer)
# ==================================================================================================
def records_by_key(store) -> dict:
    """``{key: Record}`` of every readable task of an open :class:`pyjam.ensemble.Store`."""
    return {r.key: r for r in store.records()}


def resolved(rec) -> dict:
    """A record's parameters resolved (:func:`pyjam.ensemble.resolve_params`: every option with its
    default), whatever the key they were stored under; as stored if they no longer resolve (an option an
    older pyjam had)."""
    try:
        return resolve_params(rec.kind, rec.params)
    except ValueError:
        return dict(rec.params)


def labels_of(recs, rec) -> dict:
    """The parameters that say what a task is about, gathered along its chain of sources.

    A jam task gives ``shape, alpha, n, seed``; a one-rung ladder (a
    compression) gives ``dphi``; the task's own parameters (:func:`resolved`, scalars only) come last.
    """
    chain = []
    r = rec
    while r is not None:
        chain.append(r)
        r = recs.get(r.source.split("/")[0]) if r.source else None
    out = {}
    for r in reversed(chain):
        if r.kind == "jam":
            out.update({k: r.params[k] for k in ("shape", "alpha", "n", "seed")})
        elif r.kind == "ladder" and len(r.params["dphis"]) == 1 and r is not rec:
            out["dphi"] = r.params["dphis"][0]
        elif r is rec:
            out.update({k: v for k, v in resolved(r).items() if isinstance(v, (int, float, str, bool))})
    return out


def _matches(labels, match):
    return all(labels.get(k) == v for k, v in match.items() if v is not None)


def jam_table(store, **match) -> list:
    """One row per (shape, alpha, N) of the jam tasks: the ensemble at jamming onset (Fig. 1).

    Columns: ``shape, alpha, n, count`` (converged packings), ``failed``,
    ``phi_J_mean, phi_J_sem, phi_J_std``, ``z_J_mean, z_J_sem, z_J_std``,
    ``Nc_over_Nc_iso_mean, Nc_over_Nc_iso_sem`` (contacts after rattler removal
    over the isostatic count, per packing), ``rattlers_mean``, ``N_u_mean``
    (rotational rattlers), ``seeds`` (sorted), ``wall_time_mean`` (s per jam),
    ``protocol`` (the other jam parameters, e.g. ``method=fire vtol=1e-12``: jams
    made with different parameters are different rows, never averaged together).
    Reads the task values only (no packing), so it is quick on a large store. A seed stored twice with
    the same protocol (under an old and a new key: the same computation) counts once.
    """
    groups: dict[tuple, list] = {}
    seen: set[tuple] = set()
    for r in sorted(store.records(kind="jam"), key=lambda rec: rec.key):
        if not _matches(resolved(r), match):
            continue
        protocol = jam_protocol(r.params)
        ident = (r.params["shape"], float(r.params["alpha"]), int(r.params["n"]), protocol)
        if ident + (int(r.params["seed"]),) in seen:
            continue
        seen.add(ident + (int(r.params["seed"]),))
        groups.setdefault(ident, []).append(r)
    rows = []
    for (shape, alpha, n, protocol), rs in sorted(groups.items()):
        ok = [r for r in rs if r.ok]
        v = [r.values for r in ok]
        phi = mean_sem(x["phi_J"] for x in v)
        z = mean_sem(x["z_J"] for x in v)
        nc = mean_sem(x["n_contacts"] / x["n_contacts_iso"] for x in v if x.get("n_contacts_iso"))
        rows.append({"shape": shape, "alpha": alpha, "n": n, "count": len(ok),
                     "failed": sum(r.status == "failed" for r in rs),
                     "phi_J_mean": phi[0], "phi_J_sem": phi[1], "phi_J_std": phi[2],
                     "z_J_mean": z[0], "z_J_sem": z[1], "z_J_std": z[2],
                     "z_iso": 4.0 if shape == "disk" else 6.0,
                     "Nc_over_Nc_iso_mean": nc[0], "Nc_over_Nc_iso_sem": nc[1],
                     "rattlers_mean": mean_sem(x["n_rattlers"] for x in v)[0],
                     "N_u_mean": mean_sem(x.get("n_rotational_rattlers") for x in v)[0] if shape != "disk"
                     else math.nan,
                     "seeds": sorted(int(r.params["seed"]) for r in ok),
                     "wall_time_mean": mean_sem(r.provenance.get("wall_time") for r in ok)[0],
                     "protocol": protocol})
    return rows


def contact_change(z, z_j):
    """z - z_J; a difference below 1e-9 is round-off of two equal contact numbers (both are multiples of
    2 / N', computed along different paths) and is returned as exactly 0 (else a mean of such zeros is a
    positive 1e-17 that a log plot draws)."""
    dz = z - z_j
    return 0.0 if abs(dz) < 1e-9 else dz


def ladder_rows(store, dphis=None, min_rungs=1, **match) -> list:
    """One row per rung of the ladder tasks of jam packings, with the packing's onset values.

    ``dphis``: only ladders through exactly these compressions; ``min_rungs``:
    only ladders of at least that many rungs (2 leaves out the one-rung
    compressions of a shear study). ``match``: jam parameters (``shape``,
    ``alpha``, ``n``, ...). Columns: ``shape, alpha, n, seed, dphi, phi, phi_J,
    z_J, z, dz`` (``z - z_J``), ``G``, ``pressure, energy_per_particle,
    n_rattlers, jammed, valid``. ``valid``: this rung and every earlier one
    jammed and converged (a rung that unjammed on compression and everything
    after it no longer belongs to phi_J). A *failed* ladder (one whose
    relaxation did not converge at some rung; it stops there) contributes its
    rungs before the failure; the rungs it never reached are missing. The same ladder of the same jam
    stored twice (under an old and a new key) counts once.
    """
    recs = records_by_key(store)
    want = None if dphis is None else [float(d) for d in dphis]
    rows, seen = [], set()
    for r in sorted(recs.values(), key=lambda rec: rec.key):
        if r.kind != "ladder" or r.status not in ("ok", "failed") or len(r.params["dphis"]) < min_rungs \
                or (want is not None and r.params["dphis"] != want):
            continue
        src = recs.get((r.source or "").split("/")[0])
        if src is None or src.kind != "jam" or not _matches(src.params, match):
            continue
        v, onset = r.values, src.values
        if "dphi" not in v or "phi_J" not in onset:          # a ladder that failed before its first rung
            continue
        ident = json.dumps([resolved(src), resolved(r)], sort_keys=True)
        if ident in seen:
            continue
        seen.add(ident)
        good = True
        for k in range(len(v["dphi"])):
            good = good and bool(v["jammed"][k]) and bool(v["converged"][k])
            rows.append({"shape": src.params["shape"], "alpha": float(src.params["alpha"]), "n": src.params["n"],
                         "seed": src.params["seed"], "dphi": float(v["dphi"][k]), "phi": float(v["phi"][k]),
                         "phi_J": onset["phi_J"], "z_J": onset["z_J"], "z": float(v["z"][k]),
                         "dz": contact_change(float(v["z"][k]), onset["z_J"]), "G": float(v["G"][k]),
                         "pressure": float(v["pressure"][k]), "energy_per_particle": float(v["energy_per_particle"][k]),
                         "n_rattlers": int(v["n_rattlers"][k]), "jammed": bool(v["jammed"][k]), "valid": good,
                         "ladder_ok": r.ok})
    rows.sort(key=lambda x: (x["shape"], x["alpha"], x["n"], x["seed"], x["dphi"]))
    return rows


def shear_runs(store, spec=None, **match):
    """``({(shape, alpha, n, dphi): [ShearRun, ...]}, counts)`` of the finished shear runs of a store.

    ``spec`` (a :class:`ShearSpec`) selects its runs (dgamma, gamma_max,
    method, ftol, chunk_steps; ``spec.method = None``: only the runs made
    with the shape's default method, not those with an explicit one); ``match``: further labels (``shape``,
    ``alpha``, ``n``, ``dphi``, ``seed``, ``method``, ...). Runs longer than
    ``spec.gamma_max`` are not included (they are other tasks). ``counts``:
    ``{"ok", "failed", "unfinished"}`` over the selected runs; runs whose
    relaxations did not all converge are failed tasks and are left out. The same run stored under
    two keys (the same resolved parameters along its chain of sources, apart from ``love``: e.g. a store
    begun before task keys were made from resolved parameters) counts once.
    """
    recs = records_by_key(store)
    want = dict(spec.shear_params() if spec is not None else {}, **match)
    out, counts = {}, {"ok": 0, "failed": 0, "unfinished": 0}
    seen = set()
    for r in sorted(recs.values(), key=lambda rec: rec.key):
        if r.kind != "shear":
            continue
        lab = labels_of(recs, r)
        if not _matches(lab, want):
            continue
        if spec is not None and "method" not in match and lab.get("method") != spec.method:
            continue                     # spec.method None: the runs with the shape's default method only
        if r.status != "ok":
            counts["failed" if r.status == "failed" else "unfinished"] += 1
            continue
        ident = _chain_ident(recs, r)
        if ident in seen:
            continue
        seen.add(ident)
        counts["ok"] += 1
        run = r.shear_run()
        run.seed = lab.get("seed")
        out.setdefault((lab.get("shape", run.shape), float(lab.get("alpha", run.alpha)), int(lab.get("n", run.n)),
                        float(lab.get("dphi", math.nan))), []).append(run)
    for v in out.values():
        v.sort(key=lambda run: -1 if run.seed is None else run.seed)
    return out, counts


def _chain_ident(recs, rec):
    """What a shear run computed: the resolved parameters of it and of every task along its chain of sources
    (with their packing names), ``love`` left out (it adds a column, not another run)."""
    chain, r, name = [], rec, None
    while r is not None:
        params = resolved(r)
        if r is rec:
            params.pop("love", None)
        chain.append((r.kind, params, name))
        src, _, name = (r.source or "").partition("/")
        r = recs.get(src) if src else None
    return json.dumps(chain, sort_keys=True)


def by_alpha(runs, shape, dphi) -> list:
    """``[(alpha, [ShearRun, ...]), ...]`` sorted by alpha, for one shape (disks count as alpha = 1 of both)."""
    out = [(alpha, rs) for (s, alpha, _, d), rs in runs.items() if d == dphi and (s == shape or s == "disk")]
    return sorted(out, key=lambda t: t[0])


# ==================================================================================================
# Task functions (importable by workers: ``pyjam.ensemble.call_tasks``)
# ==================================================================================================
def sheared_onset(packing, seed=0):
    """Jamming onset of a (sheared) configuration: :func:`pyjam.jam` started from it at its own phi.

    Returns ``phi_J``, ``z_J``, ``converged``, ``strain`` (of the configuration).
    """
    from ..protocol import jam
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q = jam(packing.shape, packing.alpha, packing.n, int(seed), packing=packing, phi0=packing.packing_fraction())
    r = q.jam_result
    return {"phi_J": float(r.phi_J), "z_J": float(r.z_J), "converged": bool(r.converged),
            "strain": float(packing.strain)}
