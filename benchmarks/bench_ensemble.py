"""The ensemble engine's targets (issue 9), measured in one run.

    OPENBLAS_NUM_THREADS=1 python -P benchmarks/bench_ensemble.py [--quick] [--out benchmarks/results]

1. Throughput: the same N = 120 jams with 1 and with 2 local workers (whole
   runs, pool start-up included; the two orders alternate), as a ratio.
2. The engine's own cost per task: a serial run's wall time minus the time
   spent inside the tasks, per task, relative to one jam (median of repeats),
   with and without the protocol history.
3. ``kill -9`` of ``pyjam jam`` at random moments, then the same command:
   every task present, each bit-identical to an uninterrupted run.
4. A reader polling the store (every packing read) during a run: errors,
   polls, whether the run was disturbed.
5. Dask ``LocalCluster`` against the process pool: identical stores.

Writes ``ensemble.md`` (and ``ensemble_quick.md``) in ``--out``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import pyjam
from pyjam import ensemble as ens


def strip_times(obj):
    if isinstance(obj, dict):
        return {k: strip_times(v) for k, v in obj.items() if k != "wall_time"}
    if isinstance(obj, list):
        return [strip_times(v) for v in obj]
    return obj


def _bytes(values):
    """Values as comparable bytes: arrays bit for bit (with dtype), nested dicts recursively, the rest as JSON."""
    out = {}
    for k, v in sorted(values.items()):
        if isinstance(v, dict):
            out[k] = _bytes(v)
        elif isinstance(v, np.ndarray):
            out[k] = (v.tobytes(), v.dtype.str, v.shape)
        else:
            out[k] = json.dumps(v)
    return out


def content(path):
    """Everything a store holds except provenance (timings, host), as bytes."""
    out = {}
    with ens.Store(path) as s:
        for r in s.records():
            vals = _bytes(r.values)
            packs = {}
            for name in r.packing_names:
                p = r.packing(name)
                packs[name] = (p.positions.tobytes(), p.angles.tobytes(), p.box, p.strain,
                               json.dumps(strip_times(pyjam.io.jam_info(p)), sort_keys=True))
            out[r.key] = (r.status, r.message, vals, packs)
    return out


_RAW = """
import sys, pyjam
for s in sys.argv[3:]:
    pyjam.jam(sys.argv[1], float(sys.argv[2]), 120, int(s))
"""


def _raw(shape, alpha, seed_lists):
    """Wall time of plain pyjam.jam loops, one process per seed list, all at once (no engine)."""
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", _RAW, shape, str(alpha), *map(str, seeds)])
             for seeds in seed_lists]
    for p in procs:
        p.wait()
    return time.perf_counter() - t0


def throughput(tmp, shape, alpha, count, repeats):
    """Engine with 1 and 2 workers, and plain jam loops in 1 and 2 processes, interleaved (the load of other
    jobs on the machine drifts: only measurements taken side by side compare)."""
    tasks = ens.jam_tasks(shape, [alpha], 120, range(count))
    seeds = list(range(count))
    times = {1: [], 2: []}
    raw = {1: [], 2: []}
    busy = {1: [], 2: []}
    stores = {}
    for rep in range(repeats):
        for w in ((1, 2) if rep % 2 == 0 else (2, 1)):
            path = os.path.join(tmp, f"tp{w}-{rep}.h5")
            t0 = time.perf_counter()
            s = ens.run(tasks, path, workers=w)
            times[w].append(time.perf_counter() - t0)
            assert s.done == count, s
            stores[w] = path
            with ens.Store(path) as st:          # fraction of the run the workers spent inside tasks
                busy[w].append(sum(r.provenance["wall_time"] for r in st.records()) / (w * times[w][-1]))
            raw[w].append(_raw(shape, alpha, [seeds] if w == 1 else [seeds[0::2], seeds[1::2]]))
    same = content(stores[1]) == content(stores[2])
    t1, t2 = statistics.median(times[1]), statistics.median(times[2])
    r1, r2 = statistics.median(raw[1]), statistics.median(raw[2])
    return {"shape": shape, "alpha": alpha, "jams": count, "t1": times[1], "t2": times[2],
            "speedup": t1 / t2, "identical": same, "busy1": busy[1], "busy2": busy[2], "raw1": r1, "raw2": r2,
            "load": os.getloadavg()[0]}


def engine_cost(tmp, shape, alpha, count, repeats, history):
    """Per task: (a) serial run's wall time outside the tasks; (b) CPU time of the writing process in a
    2-worker run (what the one process that holds the store spends per task); (c) the encoding of the
    results on the workers. Each relative to the mean time of one jam; medians over repeats."""
    rows = []
    for rep in range(repeats):
        tasks = ens.jam_tasks(shape, [alpha], 120, range(count))
        path = os.path.join(tmp, f"cost-{shape}-{history}-{rep}.h5")
        t0 = time.perf_counter()
        ens.run(tasks, path, executor="serial", history=history)
        total = time.perf_counter() - t0
        with ens.Store(path) as s:
            recs = list(s.records())
            inside = sum(r.provenance["wall_time"] for r in recs)
        path2 = os.path.join(tmp, f"cost2-{shape}-{history}-{rep}.h5")
        c0 = time.process_time()
        ens.run(tasks, path2, workers=2, history=history)
        main_cpu = time.process_time() - c0
        with ens.Store(path2) as s:
            recs2 = list(s.records())
            enc = sum(r.provenance["encode_time"] for r in recs2)
            inside2 = sum(r.provenance["wall_time"] for r in recs2)
        rows.append(((total - inside) / count, inside / count, main_cpu / count, enc / count, inside2 / count))
    med = [statistics.median(r[i] for r in rows) for i in range(5)]
    return {"shape": shape, "history": history, "serial_ms": med[0] * 1e3, "jam_s": med[1],
            "serial_fraction": med[0] / med[1], "writer_cpu_ms": med[2] * 1e3, "writer_fraction": med[2] / med[4],
            "encode_ms": med[3] * 1e3, "size_per_task_kB": os.path.getsize(path) / count / 1e3}


def cli(args, cwd, **kw):
    return subprocess.Popen([sys.executable, "-m", "pyjam", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def kill_and_resume(tmp, seeds, kills, rng):
    args = ["jam", "--shape", "disk", "-n", "120", "--seeds", seeds, "--workers", "2", "-q"]
    t0 = time.perf_counter()
    p = cli(args + ["-o", "ref.h5"], tmp)
    p.communicate()
    t_full = time.perf_counter() - t0
    present = []
    for _ in range(kills):
        p = cli(args + ["-o", "killed.h5"], tmp)
        time.sleep(rng.uniform(0.2, max(1.0, t_full / 4)))     # several kills before the work is done
        p.kill()
        p.wait()
        path = os.path.join(tmp, "killed.h5")
        present.append(len(content(path)) if os.path.exists(path) else 0)
    p = cli(args + ["-o", "killed.h5"], tmp)
    p.communicate()
    a, b = content(os.path.join(tmp, "ref.h5")), content(os.path.join(tmp, "killed.h5"))
    leftovers = [n for n in os.listdir(tmp) if n.startswith("killed.h5.") or n.startswith(".killed")]
    return {"t_full": t_full, "present_after_kills": present, "final_tasks": len(b), "expected": len(a),
            "identical": a == b, "rc": p.returncode, "leftovers": leftovers}


def reader_during_run(tmp, seeds):
    path = os.path.join(tmp, "busy.h5")
    p = cli(["jam", "--shape", "disk", "-n", "120", "--seeds", seeds, "--workers", "2", "-q", "-o", "busy.h5"], tmp)
    polls, errors, seen = 0, [], []
    while p.poll() is None:
        try:
            if os.path.exists(path):
                with ens.Store(path) as s:
                    recs = list(s.records())
                    for r in recs:
                        r.packing()
                    if s.damaged:
                        errors.append(s.damaged)
                    seen.append(len(recs))
                polls += 1
        except Exception as e:  # noqa: BLE001 - counted
            errors.append(repr(e))
    out, err = p.communicate()
    return {"polls": polls, "errors": errors, "rc": p.returncode, "monotone": seen == sorted(seen),
            "final": len(content(path))}


def dask_vs_pool(tmp):
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        return {"skipped": "dask.distributed not installed"}
    jam = ens.jam_tasks(["disk", "dimer"], [1.0], 48, range(2))
    tasks = jam + ens.ladder_tasks(jam, [1e-4, 1e-2])
    a, b = os.path.join(tmp, "pool.h5"), os.path.join(tmp, "dask.h5")
    ens.run(tasks, a, workers=2)
    t0 = time.perf_counter()
    ens.run(tasks, b, executor="local", workers=2)
    return {"identical": content(a) == content(b), "tasks": len(tasks), "dask_wall": time.perf_counter() - t0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke run, not the targets)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results"))
    ap.add_argument("--parts", default="12345", help="which of the parts 1-5 to run (default all); a subset "
                    "writes ensemble_parts<P>.md, e.g. --parts 1 on a quiet machine for the throughput alone")
    a = ap.parse_args(argv)
    parts = set(a.parts)
    rng = np.random.default_rng(9)
    lines = [f"# Ensemble engine (issue 9 targets){' - quick' if a.quick else ''}", "",
             f"`python benchmarks/bench_ensemble.py{' --quick' if a.quick else ''}"
             f"{'' if parts == set('12345') else ' --parts ' + a.parts}`, pyjam {pyjam.__version__}, "
             f"{ens.default_workers()} usable cores, load average at start {os.getloadavg()[0]:.2f}", ""]
    with tempfile.TemporaryDirectory() as tmp:
        if "1" in parts:
            tp = throughput(tmp, "ellipse", 1.5, 12, 2) if not a.quick else throughput(tmp, "disk", 1.0, 8, 1)
            lines += ["## 1. Throughput, 1 vs 2 local workers",
                      f"{tp['jams']} jams, {tp['shape']} alpha {tp['alpha']} N = 120: 1 worker "
                      f"{', '.join(f'{t:.1f}' for t in tp['t1'])} s; "
                      f"2 workers {', '.join(f'{t:.1f}' for t in tp['t2'])} s; "
                      f"**speed-up {tp['speedup']:.2f}x** (target >= 1.8); results identical: {tp['identical']}; "
                      f"workers busy inside tasks {', '.join(f'{b:.0%}' for b in tp['busy1'])} (1 worker), "
                      f"{', '.join(f'{b:.0%}' for b in tp['busy2'])} (2 workers) of the run; "
                      f"load average after: {tp['load']:.2f}. Without the engine (plain jam loops in 1 and in 2 "
                      f"processes, interleaved with the engine's runs) the machine gave {tp['raw1'] / tp['raw2']:.2f}x "
                      f"(medians {tp['raw1']:.1f} s vs {tp['raw2']:.1f} s): the engine reached "
                      f"{tp['speedup'] / (tp['raw1'] / tp['raw2']):.0%} of that.",
                      ""]
            print(lines[-2], flush=True)
        if "2" in parts:
            lines += ["## 2. Engine cost per task (median of 3 repeats)",
                      "serial: wall time outside the tasks in a serial run (everything: encoding, writing, merging); "
                      "writer CPU: CPU time of the process holding the store in a 2-worker run; encode: the JSON/array "
                      "encoding of a result, done on the workers.", "",
                      "| jams | history | one jam | serial | fraction | writer CPU | fraction | encode (workers) | "
                      "store per task |", "|---|---|---|---|---|---|---|---|---|"]
            for shape, alpha, count in ((("disk", 1.0, 8),) if a.quick else (("disk", 1.0, 16), ("dimer", 1.5, 8))):
                for hist in (True, False):
                    c = engine_cost(tmp, shape, alpha, count, 1 if a.quick else 3, hist)
                    lines.append(f"| {count} x {shape} N = 120 | {hist} | {c['jam_s']:.3f} s | "
                                 f"{c['serial_ms']:.2f} ms | "
                                 f"**{100 * c['serial_fraction']:.2f} %** | {c['writer_cpu_ms']:.2f} ms | "
                                 f"**{100 * c['writer_fraction']:.2f} %** | {c['encode_ms']:.2f} ms | "
                                 f"{c['size_per_task_kB']:.0f} kB |")
                    print(lines[-1], flush=True)
            lines.append("")
        if "3" in parts:
            k = kill_and_resume(tmp, "0-7" if a.quick else "0-23", 3 if a.quick else 8, rng)
            lines += ["## 3. kill -9 at random moments, then the same command",
                      f"`pyjam jam --shape disk -n 120 --seeds ... --workers 2`, uninterrupted {k['t_full']:.1f} s; "
                      f"tasks in the store after each kill: {k['present_after_kills']}; after the final run "
                      f"{k['final_tasks']}/{k['expected']}, **identical to the uninterrupted run: {k['identical']}**, "
                      f"exit {k['rc']}, leftover files: {k['leftovers'] or 'none'}", ""]
            print(lines[-2], flush=True)
        if "4" in parts:
            r = reader_during_run(tmp, "0-7" if a.quick else "0-23")
            lines += ["## 4. A reader polling during a run",
                      f"{r['polls']} polls (every task and packing read each time), errors: {r['errors'] or 'none'}, "
                      f"counts monotone: {r['monotone']}, writer exit {r['rc']}, final tasks {r['final']}", ""]
            print(lines[-2], flush=True)
        if "5" in parts:
            d = dask_vs_pool(tmp)
            lines += ["## 5. Dask LocalCluster vs process pool", json.dumps(d), ""]
            print(lines[-2], flush=True)
    os.makedirs(a.out, exist_ok=True)
    name = "ensemble" + ("" if parts == set("12345") else "_parts" + "".join(sorted(parts)))
    out = os.path.join(a.out, name + ("_quick.md" if a.quick else ".md"))
    with open(out, "w") as f:
        f.write("\n".join(lines))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
