"""Side-by-side benchmark of pyjam against LAMMPS on the same compress/decompress protocol (issue 17, item 5).

Run from the repository root with the installed (editable) package and the optional benchmark
dependency (LAMMPS's Python wheel and the MPICH wheel it links against)::

    pip install -e ".[bench]"            # or: pip install "lammps[mpi]"
    python -P benchmarks/bench_lammps.py --quick              # N = 120, 2 seeds, ~1 minute
    python -P benchmarks/bench_lammps.py                      # N = 480, vtol 1e-16, seeds 1-5
    python -P benchmarks/bench_lammps.py --vtol 1e-12
    python -P benchmarks/bench_lammps.py --check-only         # only the energy-equivalence check

Tables go to stdout and ``benchmarks/results/lammps.md``, every run to ``lammps.json`` (a run with
non-default settings gets a suffix: ``lammps_quick``, ``lammps_vtol1e-12``, ``lammps_n240``,
``lammps_newton``, ...). Both codes run in this one process, single-threaded
(OMP_NUM_THREADS = OPENBLAS_NUM_THREADS = 1, one MPI rank, no accelerator suffix), alternating:
seed 1 pyjam, seed 1 LAMMPS, seed 2 pyjam, ... so that load from other jobs on the machine hits
both alike; the load average before and after is recorded. Medians over seeds.

The same protocol on the same disks
-----------------------------------
* Initial state: pyjam's own random state for the seed, ``random_packing("disk", 1, N, phi0, seed)``
  (the call :func:`pyjam.jam` makes; 2:1 mixture of diameters 1 and 1.4, phi0 = 0.20), written into
  LAMMPS with ``create_atoms`` (``units lj``, ``dimension 2``, ``atom_style atomic``, periodic box
  [0, L) x [0, L), unit masses, one atom type per diameter).
* Potential: ``pair_style harmonic/cut``, E = k (r_c - r)^2 for r < r_c, with r_c = sigma_ij =
  (d_i + d_j)/2 and k = eps / (2 sigma_ij^2) for every type pair, which is the paper's Eq. 1,
  V = eps/2 (1 - r/sigma)^2. Checked at start-up (:func:`check_equivalence`, also run by
  ``tests/test_bench_lammps.py``): on a random overlapping configuration (phi = 0.9) LAMMPS's total
  energy equals pyjam's to 1e-12 relative and its forces equal minus pyjam's gradient to 1e-12 of the
  largest force. ``fix enforce2d``.
* Protocol: the paper's Appendix C as :func:`pyjam.jam` implements it, driven from Python on the
  LAMMPS side by the same :class:`pyjam.band.BandSearch` (compress while V/N < vtol, decompress while
  V/N > 2 vtol, first dphi = 1e-3 halved at every reversal, stop in the band vtol <= V/N <= 2 vtol),
  with every knob (phi0, dphi, min_dphi, accelerate, early_exit, verify, verify_factor, ftol_factor,
  max_protocol_steps, the step caps) read from the same :class:`pyjam.JamOptions`, so the LAMMPS side
  follows pyjam's defaults when they change. The box is rescaled affinely between steps as pyjam does
  (``change_box all x final 0 L y final 0 L remap``: the centres scale about the origin).
* Relaxation after every step: LAMMPS ``min_style fire`` with ``minimize 0.0 ftol maxiter maxeval``:
    - force rule: pyjam stops when the largest per-particle force max_i |F_i| < ftol, with
      ftol = max(ftol_factor sqrt(vtol), 1e-14) (``JamOptions.resolved_ftol``). LAMMPS's default
      ``ftol`` tests the 2-norm of the global force vector, which grows as sqrt(N) and has a
      round-off floor ~ 3e-15 sqrt(2N); ``min_modify norm max`` makes it test max_i |F_i|^2 < ftol^2,
      exactly pyjam's rule (the z force is 0 under enforce2d). The energy criterion is off (etol = 0).
    - early exit (pyjam: stop successfully once V/N < vtol, ``early_exit=True``): ``fix halt 1 all halt
      1 v_vpn < vtol error continue`` with ``variable vpn equal c_thermo_pe/atoms``; the fix is invoked
      after every force evaluation of the minimizer and ends it at the next iteration (LAMMPS calls it
      "walltime limit reached"); ``error continue`` lets the next minimize run.
    - step cap: maxiter = pyjam's FIRE cap (``pyjam.policy.default_max_steps``, 100 N + 1e5); a capped
      relaxation is retried once from where it stopped with ten times the cap
      (``pyjam.policy.retry_max_steps``), as pyjam does; a relaxation that still fails ends the run as
      not converged.
    - the verdict is measured on the returned state, never taken from the minimizer: the largest
      per-atom force from LAMMPS's force array and V/N from its ``pe`` compute; a stop that meets
      neither rule is a failure.
    - verification: when a step lands in the band, minimize once more with ftol_v = max(verify_factor
      ftol, 1e-14) and the early exit below vtol (pyjam's ``verify``), and accept the state only if it
      stays in the band.
  FIRE parameters: pyjam's :class:`pyjam.FireParams` mapped onto ``min_modify`` (``--lammps-fire
  pyjam``, the default): timestep = dt_start, tmax = dt_max / dt_start, delaystep = n_min, dtgrow =
  f_inc, dtshrink = f_dec, alpha0 = alpha_start, alphashrink = f_alpha, integrator eulerimplicit,
  halfstepback yes; and LAMMPS's extra safeguards switched off because pyjam has none: tmin 0 (no
  floor on dt), initialdelay no, vdfmax 0 (no give-up after 2000 uphill steps), dmax = box side (no
  cap on the move per step). ``--lammps-fire lammps`` keeps LAMMPS's own FIRE defaults instead
  (dmax 0.1, delaystep 20, alpha0 0.25, tmin 0.02, initialdelay yes, vdfmax 2000), with timestep
  dt_start and tmax dt_max / dt_start.
  What still differs (the two are the same algorithm, not the same code): LAMMPS's FIRE 2.0 evaluates
  the force again after the half step back of every uphill restart and at the start of every
  minimize (pyjam reuses the last force), mixes the velocity with |v| from before the force kick, and
  takes at least one iteration per minimize (pyjam checks both rules before its first step), so its
  force-evaluation count per FIRE step is somewhat above pyjam's.
* Neighbours: ``neighbor 0.3 bin``, ``neigh_modify every 1 delay 0 check yes`` (``--skin``); pyjam's
  own Verlet-list skin is 0.3 as well.

What is reported
----------------
Per seed and code: wall time (``time.perf_counter``; LAMMPS: instance creation, setup and the protocol;
pyjam: the whole ``pyjam.jam`` call, which also includes its onset probe and contact analysis), CPU
time of the process, force evaluations (pyjam: ``jam_result.evaluations``, its onset probe's counted
apart; LAMMPS: every force computation, i.e. the "force evaluations" of every minimize read from its
log plus the two per minimize that LAMMPS leaves out of that count: the setup evaluation and the
re-evaluation after a stop other than "max iterations"), FIRE iterations,
protocol steps, phi_J, V/N, N_c after rattler removal, the isostatic count d_f N' - 1, rattlers,
converged, message. LAMMPS's final state is read back into a :class:`pyjam.Packing` (same sizes, its
box and positions), so N_c is counted by the same rule, and its energy and largest force are
recomputed by pyjam. Medians over seeds; the speed ratio is median LAMMPS wall / median pyjam wall
(also per seed); phi_J and N_c of the two codes are compared statistically (mean, standard deviation,
the difference of means with its standard error), since the two FIRE implementations take different
paths from the same start and end in different packings.

Where the time goes (``--inner-repeats``, default 5): at the jammed state of pyjam's seed-1 packing,
the cost of one FIRE step (2000 steps without a stopping rule: pyjam ``minimize(ftol=1e-300,
max_steps=2000)``, LAMMPS ``minimize 0.0 0.0 2000 20000``) and of one relaxation call that takes no
step (200 calls: pyjam ``minimize(ftol=1.0)``, its evaluation and the verdict's; LAMMPS ``minimize 0.0
1.0 0 0``, its setup with one evaluation), both with the early-exit check armed (threshold 1e-300,
never met; LAMMPS's fix halt evaluates its variable at every step), alternating between the codes,
medians; and the model
calls x call cost + FIRE iterations x step cost against the measured CPU time of each run (CPU time
here: it is steadier than wall time on a loaded machine).
"""
from __future__ import annotations

import os

if __name__ == "__main__":
    for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[_v] = "1"

import argparse  # noqa: E402
import ctypes  # noqa: E402
import dataclasses  # noqa: E402
import importlib.metadata  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

import pyjam  # noqa: E402
from pyjam import policy  # noqa: E402
from pyjam.band import BandSearch  # noqa: E402
from pyjam.fire import FireParams  # noqa: E402
from pyjam.packing import Packing, random_packing  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")

#: The issue's row: N = 480 disks, vtol = 1e-16, seeds 1-5; quick: N = 120, 2 seeds.
MODES = {"full": {"n": 480, "seeds": 5}, "quick": {"n": 120, "seeds": 2}}
DEFAULT_VTOL = 1e-16
#: Speed targets of issue 17 against LAMMPS on this row (ratio of median wall times).
TARGET_RATIO, GOAL_RATIO = 5.0, 10.0
#: Tolerances of the start-up equivalence check (relative energy; force difference / largest force).
EQUIV_RTOL = 1e-12
LAMMPS_MISSING = ("bench_lammps.py needs the LAMMPS Python module, an optional benchmark dependency: "
                  "pip install -e '.[bench]' (or pip install 'lammps[mpi]')")


# -- LAMMPS -----------------------------------------------------------------------------
def load_lammps():
    """The ``lammps`` module, or SystemExit with an installation hint.

    The PyPI wheel links against MPICH's ``libmpi.so.12``; the ``mpich`` wheel installs it into
    ``sys.prefix/lib``, which the dynamic loader does not search, so it is preloaded from there.
    """
    try:
        import lammps
    except ImportError as exc:
        raise SystemExit(f"{LAMMPS_MISSING} ({exc})") from None
    try:
        lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
    except OSError as exc:
        lib = os.path.join(sys.prefix, "lib", "libmpi.so.12")
        if "libmpi" not in str(exc) or not os.path.exists(lib):
            raise SystemExit(f"{LAMMPS_MISSING}: the LAMMPS library does not load ({exc}); its MPI library "
                             "comes with pip install mpich") from None
        ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
        lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
    lmp.close()
    return lammps


def lammps_versions(lammps):
    lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
    try:
        out = {"lammps_version": lmp.version(), "lammps_has_mpi": bool(lmp.has_mpi_support)}
    finally:
        lmp.close()
    for dist in ("lammps", "mpich"):
        try:
            out[f"{dist}_wheel"] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[f"{dist}_wheel"] = None
    return out


def fire_commands(fire: FireParams, box: float, style: str = "pyjam") -> list[str]:
    """``timestep`` and ``min_modify`` lines of LAMMPS's FIRE for pyjam's FIRE parameters (module docstring)."""
    tmax = fire.dt_max / fire.dt_start
    common = f"min_modify norm max integrator eulerimplicit halfstepback yes tmax {tmax!r}"
    if style == "lammps":
        return [f"timestep {fire.dt_start!r}", common]
    if style != "pyjam":
        raise ValueError(f"lammps_fire must be 'pyjam' or 'lammps', got {style!r}")
    return [f"timestep {fire.dt_start!r}",
            f"{common} tmin 0.0 delaystep {fire.n_min} dtgrow {fire.f_inc!r} dtshrink {fire.f_dec!r} "
            f"alpha0 {fire.alpha_start!r} alphashrink {fire.f_alpha!r} initialdelay no vdfmax 0 "
            f"dmax {float(box)!r}"]


_LOG_STATS = re.compile(r"Iterations, force evaluations = (\d+) (\d+)")
_LOG_STOP = re.compile(r"Stopping criterion = (.*)")
_LOG_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on")
_LOG_E0 = re.compile(r"Energy initial, next-to-last, final =\s*\n\s*(\S+)")


class LammpsDisks:
    """A LAMMPS instance holding a 2D periodic system of harmonic disks, set up from a pyjam Packing.

    Parameters
    ----------
    lammps : module
        From :func:`load_lammps`.
    packing : pyjam.Packing
        Disks (positions, sizes, box); LAMMPS gets one atom type per distinct diameter.
    fire : FireParams
        FIRE parameters mapped by :func:`fire_commands` (``fire_style``).
    skin : float
        Neighbour-list skin.
    log : bool
        Write LAMMPS's log to a temporary file (read by :meth:`log_stats` for the force-evaluation counts).
    """

    def __init__(self, lammps, packing, *, fire=None, fire_style="pyjam", skin=0.3, log=True):
        if packing.shape != "disk":
            raise ValueError(f"LammpsDisks takes disks, got shape {packing.shape!r}")
        self.n = packing.n
        self.sizes = np.array(packing.sizes, dtype=float)
        self.area = float(np.sum(np.pi * self.sizes ** 2 / 4.0))
        self.minimum_box_side = float(packing.minimum_box_side)
        self.fire = FireParams() if fire is None else fire
        self._tmp = tempfile.mkdtemp(prefix="pyjam-bench-lammps-")
        self.logfile = os.path.join(self._tmp, "log.lammps") if log else None
        self.lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", self.logfile or "none", "-nocite"])
        self._style = lammps.LMP_STYLE_GLOBAL, lammps.LMP_TYPE_SCALAR
        self.commands = []
        self._halt = None
        self.box = float(packing.box)
        diam = np.unique(self.sizes)
        types = np.searchsorted(diam, self.sizes) + 1
        L = self.box
        self._run([
            "units lj", "dimension 2", "atom_style atomic", "boundary p p p",
            f"region box block 0 {L!r} 0 {L!r} -0.5 0.5", f"create_box {len(diam)} box"])
        x = np.zeros((self.n, 3))
        x[:, :2] = np.mod(packing.positions, L)
        created = self.lmp.create_atoms(self.n, list(range(1, self.n + 1)), types.tolist(), x.ravel().tolist())
        if created != self.n:
            raise RuntimeError(f"LAMMPS created {created} of {self.n} atoms")
        self.commands.append(f"create_atoms: {self.n} atoms from the pyjam packing (ids 1..N in pyjam's order)")
        cmds = ["mass * 1.0", "pair_style harmonic/cut"]
        for i in range(len(diam)):
            for j in range(i, len(diam)):
                sigma = float(0.5 * (diam[i] + diam[j]))
                cmds.append(f"pair_coeff {i + 1} {j + 1} {1.0 / (2.0 * sigma * sigma)!r} {sigma!r}")
        cmds += [f"neighbor {float(skin)!r} bin", "neigh_modify every 1 delay 0 check yes", "fix 2d all enforce2d",
                 "thermo_style custom step pe", "thermo_modify norm no", "thermo 0",
                 "variable vpn equal c_thermo_pe/atoms", "min_style fire"]
        cmds += fire_commands(self.fire, L, fire_style)
        self._run(cmds)
        self.evaluations_log = []

    def _run(self, cmds):
        for c in cmds:
            self.lmp.command(c)
            self.commands.append(c)

    def close(self):
        self.lmp.close()
        shutil.rmtree(self._tmp, ignore_errors=True)

    # -- state ------------------------------------------------------------------------
    def phi(self) -> float:
        return self.area / self.box ** 2

    def rescale_to(self, phi):
        """Affine rescaling of box and centres (about the origin) to packing fraction ``phi``."""
        L = math.sqrt(self.area / phi)
        self.lmp.command(f"change_box all x final 0 {L!r} y final 0 {L!r} remap units box")
        self.box = L

    def positions(self) -> np.ndarray:
        """Centres in pyjam's particle order (atom id - 1)."""
        x = self.lmp.numpy.extract_atom("x")[:self.n, :2]
        ids = self.lmp.numpy.extract_atom("id")[:self.n]
        out = np.empty((self.n, 2))
        out[ids - 1] = x
        return out

    def forces(self) -> np.ndarray:
        f = self.lmp.numpy.extract_atom("f")[:self.n, :2]
        ids = self.lmp.numpy.extract_atom("id")[:self.n]
        out = np.empty((self.n, 2))
        out[ids - 1] = f
        return out

    def energy(self) -> float:
        """Total energy at the last force evaluation (LAMMPS's ``pe`` compute)."""
        return float(self.lmp.extract_compute("thermo_pe", *self._style))

    def evaluate(self):
        """(energy, forces) of the current state (``run 0``)."""
        self.lmp.command("run 0")
        return float(self.lmp.get_thermo("pe")), self.forces()

    def to_packing(self) -> Packing:
        return Packing("disk", 1.0, np.mod(self.positions(), self.box), np.zeros(self.n), self.sizes, self.box)

    # -- relaxation -------------------------------------------------------------------
    def _set_halt(self, etol):
        if etol == self._halt:
            return
        if self._halt is not None:
            self._run(["unfix halt"])
        if etol is not None:
            self._run([f"fix halt all halt 1 v_vpn < {float(etol)!r} error continue message no"])
        self._halt = etol

    def relax(self, ftol, etol, max_steps):
        """One ``minimize``; the verdict measured on the returned state (module docstring)."""
        self._set_halt(etol)
        t0 = time.perf_counter()
        step0 = self.lmp.extract_global("ntimestep")
        self.lmp.command(f"minimize 0.0 {float(ftol)!r} {int(max_steps)} {10 * int(max_steps)}")
        iters = self.lmp.extract_global("ntimestep") - step0
        if self.lmp.extract_global("dt") != self.fire.dt_start:      # LAMMPS restores it after a minimize
            self.lmp.command(f"timestep {self.fire.dt_start!r}")
        vpn = self.energy() / self.n
        f = self.forces()
        fmax = float(np.sqrt(np.max(np.sum(f * f, axis=1))))
        if fmax < ftol:
            stop = "force"
        elif etol is not None and vpn < etol:
            stop = "energy_below"
        elif iters >= max_steps:
            stop = "max_steps"
        else:
            stop = "other"
        return {"stop": stop, "converged": stop in ("force", "energy_below"), "iterations": int(iters),
                "v_per_n": vpn, "max_force": fmax, "wall_time": time.perf_counter() - t0}

    def relax_with_retry(self, ftol, etol, max_steps, retry_steps):
        r = self.relax(ftol, etol, max_steps)
        r["minimizations"] = 1
        if r["converged"]:
            return r
        r2 = self.relax(ftol, etol, retry_steps)
        r2["iterations"] += r["iterations"]
        r2["wall_time"] += r["wall_time"]
        r2["minimizations"] = 2
        r2["retried"] = True
        return r2

    def log_stats(self):
        """Per minimize, in order: (iterations, force evaluations, stopping criterion, loop time) from the log."""
        if self.logfile is None:
            return []
        self.lmp.flush_buffers()
        with open(self.logfile) as fh:
            text = fh.read()
        stats = [tuple(map(int, m)) for m in _LOG_STATS.findall(text)]
        stops = _LOG_STOP.findall(text)
        # "run 0" prints a loop time but no minimization stats: keep the minimizations' loop times only
        blocks = re.split(r"(?=Loop time of )", text)[1:]
        loops = [float(_LOG_LOOP.search(b).group(1)) for b in blocks if "Minimization stats" in b]
        # LAMMPS's own count (Min::neval) leaves out the setup evaluation of every minimize and, after a stop
        # other than "max iterations", the re-evaluation of Min::run; both are counted here (checked with a
        # fix external callback: 0 iterations -> 1 call, neval 0; 115 iterations ended by ftol -> 119, neval 117)
        e0 = [float(x) for x in _LOG_E0.findall(text)]
        return [{"iterations": it, "lammps_evaluations": ev, "stop": st.strip(), "loop_time": lt,
                 "evaluations": ev + 1 + (st.strip() != "max iterations"), "energy_initial": e}
                for (it, ev), st, lt, e in zip(stats, stops, loops, e0)]


# -- the equivalence check ----------------------------------------------------------------
def check_equivalence(lammps, n=120, seed=7, phi=0.9, rtol=EQUIV_RTOL):
    """LAMMPS's energy and forces of a random overlapping configuration against pyjam's (Eq. 1).

    Returns a dict (energies, relative energy difference, force difference relative to the largest
    force, the number of overlapping pairs); raises AssertionError beyond ``rtol``.
    """
    p = random_packing("disk", 1.0, n, phi, seed)
    sim = LammpsDisks(lammps, p, log=False)
    try:
        e_l, f_l = sim.evaluate()
    finally:
        sim.close()
    e_p = p.energy()
    g = p.gradient()[:, :2]
    de = abs(e_l - e_p) / abs(e_p)
    df = float(np.max(np.abs(f_l + g)) / np.max(np.abs(g)))
    out = {"n": n, "seed": seed, "phi": phi, "pairs": len(p.contacts()), "energy_lammps": e_l, "energy_pyjam": e_p,
           "energy_rel_diff": de, "force_rel_diff": df, "rtol": rtol}
    if not (de <= rtol and df <= rtol):
        raise AssertionError(f"LAMMPS harmonic/cut does not reproduce pyjam's Eq. 1: {out}")
    return out


# -- the two protocols ----------------------------------------------------------------------
def jam_options(vtol, method=None):
    """pyjam's JamOptions for the row (the default method unless ``method`` is given)."""
    opts = pyjam.JamOptions(vtol=vtol)
    return opts if method is None else opts.replace(method=method)


def fire_params(opts):
    """The FireParams pyjam's relaxations use under ``opts`` (``minimize_options``: fire_params, dt_start, dt_max)."""
    mo = opts.minimize_options
    fp = FireParams.coerce(mo.get("fire_params"))
    over = {k: mo[k] for k in ("dt_start", "dt_max") if mo.get(k) is not None}
    return dataclasses.replace(fp, **over) if over else fp


def initial_packing(n, seed, opts):
    """The random initial state pyjam.jam starts from for this seed (disks)."""
    return random_packing("disk", 1.0, n, opts.phi0, seed, overlap_free=opts.initial_for("disk") == "rsa")


def lammps_jam(lammps, n, seed, opts, *, fire_style="pyjam", skin=0.3):
    """The compress/decompress protocol of :func:`pyjam.jam`, relaxed by LAMMPS (module docstring)."""
    t0, c0 = time.perf_counter(), time.process_time()
    p0 = initial_packing(n, seed, opts)
    fire = fire_params(opts)
    sim = LammpsDisks(lammps, p0, fire=fire, fire_style=fire_style, skin=skin)
    setup_wall = time.perf_counter() - t0
    try:
        ftol = opts.resolved_ftol()
        etol = opts.vtol if opts.early_exit else None
        caps = (policy.check_max_steps(opts.minimize_options.get("max_steps"), "fire", n),
                policy.retry_max_steps("fire", n, opts.minimize_options.get("max_steps")))
        search = BandSearch(opts.vtol, sim.phi(), opts.dphi, min_dphi=opts.min_dphi, phi_min=0.5 * opts.phi0,
                            phi_max=sim.area / sim.minimum_box_side ** 2, accelerate=opts.accelerate)
        history, converged, message = [], False, ""
        n_min = iters = retries = verifies = 0
        for step in range(opts.max_protocol_steps):
            phi = search.phi
            r = sim.relax_with_retry(ftol, etol, *caps)
            n_min += r["minimizations"]
            iters += r["iterations"]
            retries += bool(r.get("retried"))
            vpn = r["v_per_n"]
            rec = {"step": step, "phi": phi, "v_per_n": vpn, "dphi": search.dphi, "stop": r["stop"],
                   "iterations": r["iterations"], "max_force": r["max_force"]}
            history.append(rec)
            if not r["converged"]:
                message = (f"minimization did not converge at step {step} (phi = {phi:.10f}): stop {r['stop']}, "
                           f"max force {r['max_force']:.3e}, V/N {vpn:.3e}")
                break
            if search.in_band(vpn) and r["stop"] == "force" and opts.verify:
                rv = sim.relax_with_retry(opts.verify_ftol(), opts.vtol, *caps)
                n_min += rv["minimizations"]
                iters += rv["iterations"]
                verifies += 1
                rec["verify"] = {"stop": rv["stop"], "v_per_n": rv["v_per_n"], "iterations": rv["iterations"]}
                if not rv["converged"]:
                    message = f"verification minimization did not converge at step {step} (phi = {phi:.10f})"
                    break
                vpn = rec["v_per_n"] = rv["v_per_n"]
            if search.in_band(vpn) and r["stop"] == "force":
                converged = True
                message = f"V/N = {vpn:.3e} in [{opts.vtol:.1e}, {2 * opts.vtol:.1e}] after {step + 1} steps"
                break
            target = search.advance(vpn)
            if target is None:
                message = search.message
                break
            sim.rescale_to(target)
        else:
            message = f"reached max_protocol_steps = {opts.max_protocol_steps} without reaching the band"
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        # -- analysis (not timed): the state read back into pyjam ---------------------------------
        q = sim.to_packing()
        log = sim.log_stats()
        e_lammps = sim.energy()
    finally:
        sim.close()
    stats = q.contact_statistics()
    e_pyjam = q.energy()
    e0_pyjam = p0.energy()          # the same initial state: LAMMPS's first energy against pyjam's
    e0_lammps = log[0]["energy_initial"] if log else math.nan
    out = {"code": "lammps", "seed": seed, "n": n, "wall": wall, "cpu": cpu, "setup_wall": setup_wall,
           "converged": converged, "message": message, "steps": len(history), "minimizations": n_min,
           "iterations": iters, "retries": retries, "verifications": verifies,
           "evaluations": sum(s["evaluations"] for s in log) if len(log) == n_min else None,
           "lammps_reported_evaluations": sum(s["lammps_evaluations"] for s in log),
           "initial_energy_rel_diff": abs(e0_lammps - e0_pyjam) / e0_pyjam,
           "log_minimizations": len(log), "lammps_loop_time": sum(s["loop_time"] for s in log),
           "lammps_stops": _count(s["stop"] for s in log),
           "phi_J": q.packing_fraction(), "v_per_n": history[-1]["v_per_n"] if history else math.nan,
           "v_per_n_pyjam": e_pyjam / n, "energy_rel_diff": abs(e_lammps - e_pyjam) / e_pyjam if e_pyjam else None,
           "max_force_pyjam": float(q.max_generalized_force()), "bracket": list(search.bracket),
           **_contact_fields(stats)}
    if out["evaluations"] is None:
        out["message"] += f" (log has {len(log)} minimizations, expected {n_min}: no evaluation count)"
    return out


def pyjam_jam(n, seed, opts):
    """(jammed packing, record) of one ``pyjam.jam`` run."""
    t0, c0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # recorded via jam_result.converged
        p = pyjam.jam("disk", 1.0, n, seed, options=opts)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    r = p.jam_result
    hist = r.history or ()
    probe = r.onset_probe or {}
    return p, {"code": "pyjam", "seed": seed, "n": n, "wall": wall, "cpu": cpu, "protocol_wall": r.wall_time,
            "converged": bool(r.converged), "message": r.message, "steps": int(r.steps),
            "evaluations": int(r.evaluations), "iterations": int(sum(h.get("iterations", 0) for h in hist)),
            "probe_evaluations": probe.get("probe_evaluations"), "methods": _count(h.get("method") for h in hist),
            # relaxation calls: one per step, one per verification, the onset probe (retries are not recorded)
            "minimizations": len(hist) + sum("verify" in h for h in hist) + (1 if r.onset_probe else 0),
            "minimizer_wall": float(sum(h.get("wall_time", 0.0) for h in hist)),
            "phi_J": float(r.phi_J), "phi_J_extrapolated": r.phi_J_extrapolated, "v_per_n": float(r.v_per_n),
            "max_force_pyjam": float(p.max_generalized_force()), "bracket": list(r.bracket),
            **_contact_fields(p.contact_statistics())}


def _contact_fields(stats):
    return {"n_contacts": int(stats.n_contacts), "n_contacts_iso": int(stats.n_contacts_iso),
            "n_rattlers": int(stats.n_rattlers), "z": float(stats.z),
            "isostatic": int(stats.n_contacts) == int(stats.n_contacts_iso)}


def _count(items):
    out = {}
    for x in items:
        out[str(x)] = out.get(str(x), 0) + 1
    return out


def inner_loop(lammps, packing, *, fire=None, steps=2000, calls=200, repeats=5, fire_style="pyjam", skin=0.3):
    """CPU seconds per FIRE step and per relaxation call that takes no step, both codes, at ``packing`` (medians).

    Module docstring ("Where the time goes"); the repeats alternate between the codes.
    """
    fire = FireParams() if fire is None else fire
    sim = LammpsDisks(lammps, packing, fire=fire, fire_style=fire_style, skin=skin, log=False)
    res = {k: [] for k in ("pyjam_step", "lammps_step", "pyjam_call", "lammps_call")}
    try:
        sim._set_halt(1e-300)     # the early-exit check costs LAMMPS a variable evaluation per step: keep it
        sim.lmp.command("minimize 0.0 1.0 0 0")          # warm-up (first setup)
        for _ in range(repeats):
            q = packing.copy()
            t = time.process_time()
            _, m = pyjam.minimize(q, "fire", ftol=1e-300, etol=1e-300, max_steps=steps, fire_params=fire,
                                  copy=False)
            res["pyjam_step"].append((time.process_time() - t) / m.iterations)
            step0 = sim.lmp.extract_global("ntimestep")
            t = time.process_time()
            sim.lmp.command(f"minimize 0.0 0.0 {steps} {10 * steps}")
            dt = time.process_time() - t
            res["lammps_step"].append(dt / (sim.lmp.extract_global("ntimestep") - step0))
            q = packing.copy()
            t = time.process_time()
            for _ in range(calls):
                pyjam.minimize(q, "fire", ftol=1.0, etol=1e-300, fire_params=fire, copy=False)
            res["pyjam_call"].append((time.process_time() - t) / calls)
            t = time.process_time()
            for _ in range(calls):
                sim.lmp.command("minimize 0.0 1.0 0 0")
            res["lammps_call"].append((time.process_time() - t) / calls)
    finally:
        sim.close()
    out = {k: _median(v) for k, v in res.items()}
    out.update(steps=steps, calls=calls, repeats=repeats, samples=res,
               contacts=len(packing.contacts()), phi=packing.packing_fraction())
    return out


def time_model(runs, inner):
    """Per run: relaxation calls x call cost + FIRE iterations x step cost (CPU s), and its share of the run's CPU."""
    rows = []
    for r in runs:
        if r["code"] not in ("pyjam", "lammps") or not r.get("iterations") or not math.isfinite(r["cpu"]):
            continue
        calls = r.get("minimizations")
        if calls is None:
            continue
        t_call, t_step = inner[f"{r['code']}_call"], inner[f"{r['code']}_step"]
        model = calls * t_call + r["iterations"] * t_step
        rows.append({"code": r["code"], "seed": r["seed"], "calls": calls, "iterations": r["iterations"],
                     "calls_s": calls * t_call, "steps_s": r["iterations"] * t_step, "model_s": model,
                     "cpu": r["cpu"], "model_fraction": model / r["cpu"]})
    return rows


# -- aggregation and reports ------------------------------------------------------------------
def _median(xs):
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.median(xs)) if xs else math.nan


def summarize(runs):
    """Medians per code, the speed ratios and the statistical comparison of phi_J and N_c."""
    out = {}
    for code in ("pyjam", "lammps"):
        rs = [r for r in runs if r["code"] == code]
        ok = [r for r in rs if r["converged"]]
        phis = np.array([r["phi_J"] for r in ok])
        out[code] = {"runs": len(rs), "converged": len(ok),
                     **{f"median_{k}": _median([r.get(k) for r in rs])
                        for k in ("wall", "cpu", "evaluations", "iterations", "steps")},
                     "us_per_evaluation": _median([1e6 * r["wall"] / r["evaluations"] for r in rs
                                                   if r.get("evaluations")]),
                     "phi_J_mean": float(phis.mean()) if len(phis) else math.nan,
                     "phi_J_std": float(phis.std(ddof=1)) if len(phis) > 1 else math.nan,
                     "n_contacts_median": _median([r["n_contacts"] for r in ok]),
                     "isostatic": sum(r["isostatic"] for r in ok)}
    pj, lm = out["pyjam"], out["lammps"]
    seeds = sorted({r["seed"] for r in runs})
    per_seed = []
    for s in seeds:
        a = [r for r in runs if r["seed"] == s and r["code"] == "pyjam"]
        b = [r for r in runs if r["seed"] == s and r["code"] == "lammps"]
        if a and b:
            per_seed.append(b[0]["wall"] / a[0]["wall"])
    out["ratio_of_medians"] = lm["median_wall"] / pj["median_wall"]
    out["ratio_cpu_of_medians"] = lm["median_cpu"] / pj["median_cpu"]
    walls = {c: [r["wall"] for r in runs if r["code"] == c] for c in ("pyjam", "lammps")}
    out["ratio_of_totals"] = float(np.sum(walls["lammps"]) / np.sum(walls["pyjam"]))
    out["median_per_seed_ratio"] = _median(per_seed)
    out["per_seed_ratios"] = per_seed
    out["evaluation_ratio"] = lm["median_evaluations"] / pj["median_evaluations"]
    e0 = [r["initial_energy_rel_diff"] for r in runs if r.get("initial_energy_rel_diff") is not None]
    out["initial_energy_max_rel_diff"] = max(e0) if e0 else math.nan
    n_a, n_b = pj["converged"], lm["converged"]
    if n_a > 1 and n_b > 1:
        diff = lm["phi_J_mean"] - pj["phi_J_mean"]
        se = math.sqrt(lm["phi_J_std"] ** 2 / n_b + pj["phi_J_std"] ** 2 / n_a)
        out["phi_J_diff"], out["phi_J_diff_se"] = diff, se
    return out


def _fmt(x, spec):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, spec)


def tables(runs, summary):
    lines = ["| seed | code | wall s | CPU s | evaluations | FIRE iterations | steps | phi_J | V/N | N_c | "
             "N_c,iso | rattlers | converged |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        lines.append(f"| {r['seed']} | {r['code']} | {r['wall']:.2f} | {r['cpu']:.2f} | "
                     f"{_fmt(r.get('evaluations'), ',')} | {_fmt(r.get('iterations'), ',')} | {r['steps']} | "
                     f"{r['phi_J']:.6f} | {r['v_per_n']:.3e} | {r['n_contacts']} | {r['n_contacts_iso']} | "
                     f"{r['n_rattlers']} | {'yes' if r['converged'] else 'NO'} |")
    summ = ["| code | converged | median wall s | median CPU s | median evaluations | us / evaluation | "
            "median steps | phi_J mean +- std | median N_c | N_c = N_c,iso |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for code in ("pyjam", "lammps"):
        s = summary[code]
        summ.append(f"| {code} | {s['converged']}/{s['runs']} | {s['median_wall']:.2f} | {s['median_cpu']:.2f} | "
                    f"{_fmt(s['median_evaluations'], ',.0f')} | {_fmt(s['us_per_evaluation'], '.1f')} | "
                    f"{_fmt(s['median_steps'], '.0f')} | {_fmt(s['phi_J_mean'], '.5f')} +- "
                    f"{_fmt(s['phi_J_std'], '.5f')} | {_fmt(s['n_contacts_median'], '.0f')} | "
                    f"{s['isostatic']}/{s['converged']} |")
    return lines, summ


def verdict_lines(summary, n, vtol, full_row):
    r = summary["ratio_of_medians"]
    speed = f"pyjam is {r:.2f}x faster than LAMMPS" if r >= 1 else f"pyjam is {1 / r:.2f}x SLOWER than LAMMPS"
    out = [f"{speed} (ratio {r:.2f} = median wall LAMMPS / median wall pyjam; CPU: "
           f"{summary['ratio_cpu_of_medians']:.2f}x; median of the per-seed ratios "
           f"{summary['median_per_seed_ratio']:.2f}x; total time of all seeds {summary['ratio_of_totals']:.2f}x; "
           "per seed: "
           + ", ".join(f"{x:.2f}" for x in summary["per_seed_ratios"]) + ")",
           f"force evaluations LAMMPS / pyjam: {summary['evaluation_ratio']:.2f}x (medians); time per evaluation "
           f"(whole wall time / evaluations): pyjam {summary['pyjam']['us_per_evaluation']:.1f} us, LAMMPS "
           f"{summary['lammps']['us_per_evaluation']:.1f} us"]
    out.append(f"the same initial state in both codes: LAMMPS's first energy (its log, 15 digits) equals pyjam's "
               f"V at phi0 to {summary['initial_energy_max_rel_diff']:.1e} relative (largest over seeds)")
    if "phi_J_diff" in summary:
        d, se = summary["phi_J_diff"], summary["phi_J_diff_se"]
        out.append(f"phi_J(LAMMPS) - phi_J(pyjam), means: {d:+.5f} +- {se:.5f} (standard error; "
                   f"{abs(d) / se if se > 0 else math.inf:.1f} sigma): "
                   + ("consistent" if abs(d) <= 3 * se else "NOT consistent") + " within 3 standard errors")
    if full_row:
        out.append(f"issue 17 target (N = 480, vtol = 1e-16): pyjam >= {TARGET_RATIO:g}x faster than LAMMPS: "
                   + ("PASS" if r >= TARGET_RATIO else "MISS") + f"; goal beyond the issue {GOAL_RATIO:g}x: "
                   + ("PASS" if r >= GOAL_RATIO else "MISS"))
    else:
        out.append(f"(not the issue's row N = 480, vtol = 1e-16: N = {n}, vtol = {vtol:g}; no target applies)")
    return out


def inner_lines(inner, model, jammed):
    """Markdown lines of the "where the time goes" part (empty without a measurement)."""
    if inner is None:
        return []
    us = {k: 1e6 * inner[k] for k in ("pyjam_step", "lammps_step", "pyjam_call", "lammps_call")}
    out = ["## Where the time goes", "",
           f"At pyjam's jammed seed-{jammed.jam_result.seed} state (phi = {inner['phi']:.6f}, {inner['contacts']} "
           f"contacts), CPU time, medians of {inner['repeats']} alternating repeats: one FIRE step "
           f"({inner['steps']} steps without a stopping rule) and one relaxation call that takes no step "
           f"({inner['calls']} calls; pyjam: `minimize(ftol=1.0)`, LAMMPS: `minimize 0.0 1.0 0 0`).", "",
           "| code | us per FIRE step | us per call |", "|---|---|---|",
           f"| pyjam | {us['pyjam_step']:.1f} | {us['pyjam_call']:.1f} |",
           f"| lammps | {us['lammps_step']:.1f} | {us['lammps_call']:.1f} |",
           f"| LAMMPS / pyjam | {inner['lammps_step'] / inner['pyjam_step']:.2f} | "
           f"{inner['lammps_call'] / inner['pyjam_call']:.2f} |", ""]
    if model:
        out += ["Model of each run: relaxation calls x call cost + FIRE iterations x step cost (the step cost at "
                "the jammed state; fewer contacts in the approach make it an upper bound there).", "",
                "| seed | code | calls | FIRE iterations | calls s | steps s | model s | CPU s | model / CPU |",
                "|---|---|---|---|---|---|---|---|---|"]
        out += [f"| {m['seed']} | {m['code']} | {m['calls']} | {m['iterations']:,} | {m['calls_s']:.2f} | "
                f"{m['steps_s']:.2f} | {m['model_s']:.2f} | {m['cpu']:.2f} | {m['model_fraction']:.2f} |"
                for m in model]
    return out


def _git_commit():
    try:
        return subprocess.run(["git", "-C", HERE, "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except Exception:  # noqa: BLE001
        return ""


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, (np.floating, float)):
        return None if not math.isfinite(float(o)) else float(f"{float(o):.12g}")
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def output_stem(args, mode):
    stem = "lammps"
    if mode == "quick":
        stem += "_quick"
    if args.n is not None and args.n != MODES[mode]["n"]:
        stem += f"_n{args.n}"
    if args.vtol != DEFAULT_VTOL:
        stem += f"_vtol{args.vtol:g}"
    if args.method is not None:
        stem += f"_{args.method}"
    if args.lammps_fire != "pyjam":
        stem += f"_fire-{args.lammps_fire}"
    if args.skin != 0.3:
        stem += f"_skin{args.skin:g}"
    return stem


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=None, help="disks (default 480; --quick 120)")
    ap.add_argument("--seeds", type=int, default=None, help="seeds 1..S (default 5; --quick 2)")
    ap.add_argument("--vtol", type=float, default=DEFAULT_VTOL, help="band vtol <= V/N <= 2 vtol (default 1e-16)")
    ap.add_argument("--quick", action="store_true", help="N = 120, 2 seeds")
    ap.add_argument("--method", default=None,
                    help="pyjam's relaxation method (default: pyjam's default, JamOptions().method)")
    ap.add_argument("--lammps-fire", choices=("pyjam", "lammps"), default="pyjam",
                    help="LAMMPS FIRE parameters: pyjam's mapped (default) or LAMMPS's own defaults")
    ap.add_argument("--skin", type=float, default=0.3, help="LAMMPS neighbour skin (default 0.3)")
    ap.add_argument("--out", default=RESULTS, help="output directory (default benchmarks/results)")
    ap.add_argument("--inner-repeats", type=int, default=5,
                    help="repeats of the FIRE-step / call-cost measurement (0: skip it)")
    ap.add_argument("--check-only", action="store_true", help="only the LAMMPS energy-equivalence check")
    args = ap.parse_args(argv)
    mode = "quick" if args.quick else "full"
    n = args.n if args.n is not None else MODES[mode]["n"]
    n_seeds = args.seeds if args.seeds is not None else MODES[mode]["seeds"]
    if n_seeds < 1:
        ap.error(f"--seeds must be >= 1, got {n_seeds}")
    if not (math.isfinite(args.skin) and args.skin > 0):
        ap.error(f"--skin must be positive, got {args.skin}")
    if args.inner_repeats < 0:
        ap.error(f"--inner-repeats must be >= 0, got {args.inner_repeats}")
    try:
        opts = jam_options(args.vtol, args.method)      # validates vtol and method
        initial_packing(n, 1, opts)                     # validates n (a multiple of 3, large enough)
    except ValueError as exc:
        ap.error(str(exc))
    lammps = load_lammps()
    equiv = check_equivalence(lammps)
    print(f"equivalence check (N = {equiv['n']}, phi = {equiv['phi']}, {equiv['pairs']} overlapping pairs): "
          f"energy rel. diff {equiv['energy_rel_diff']:.2e}, force diff / max force {equiv['force_rel_diff']:.2e} "
          f"(<= {equiv['rtol']:g}): ok", flush=True)
    if args.check_only:
        return
    seeds = list(range(1, n_seeds + 1))
    full_row = n == 480 and args.vtol == 1e-16
    meta = {"command": " ".join(["python", "-P"] + [os.path.relpath(sys.argv[0])] + sys.argv[1:])
            if argv is None else "main(" + repr(argv) + ")",
            "mode": mode, "n": n, "seeds": seeds, "vtol": args.vtol, "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "loadavg_start": list(os.getloadavg()), "cpu_count": os.cpu_count(),
            "threads": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
            "python": sys.version.split()[0], "platform": platform.platform(), "numpy": np.__version__,
            "pyjam_version": pyjam.__version__, "git_commit": _git_commit(), **lammps_versions(lammps),
            "jam_options": opts.to_dict(), "ftol": opts.resolved_ftol(), "verify_ftol": opts.verify_ftol(),
            "pyjam_method": opts.method, "pyjam_default_method": pyjam.JamOptions().method,
            "fire_params": dataclasses.asdict(fire_params(opts)),
            "lammps_fire": args.lammps_fire, "skin": args.skin, "equivalence_check": equiv,
            "order": "alternating: for each seed pyjam then LAMMPS, in one process"}
    print(f"bench_lammps: N = {n}, vtol = {args.vtol:g}, seeds {seeds[0]}..{seeds[-1]}, pyjam method "
          f"{opts.method!r}, ftol {opts.resolved_ftol():.1e}; load average {meta['loadavg_start'][0]:.2f}; pyjam "
          f"{pyjam.__version__} ({meta['git_commit'][:8]}), LAMMPS {meta['lammps_version']}", flush=True)
    runs, jammed = [], None
    t_all = time.perf_counter()
    for seed in seeds:
        for code in ("pyjam", "lammps"):
            try:
                if code == "pyjam":
                    p, r = pyjam_jam(n, seed, opts)
                    if jammed is None and r["converged"]:
                        jammed = p
                else:
                    r = lammps_jam(lammps, n, seed, opts, fire_style=args.lammps_fire, skin=args.skin)
            except Exception as exc:  # noqa: BLE001 - a crash is a recorded failure
                r = {"code": code, "seed": seed, "n": n, "wall": math.nan, "cpu": math.nan, "converged": False,
                     "message": f"{type(exc).__name__}: {exc}", "steps": 0, "phi_J": math.nan, "v_per_n": math.nan,
                     "n_contacts": 0, "n_contacts_iso": 0, "n_rattlers": 0, "z": math.nan, "isostatic": False}
            runs.append(r)
            print(f"  seed {seed} {code:6s}: {r['wall']:7.2f} s wall, {r['cpu']:7.2f} s CPU, "
                  f"{_fmt(r.get('evaluations'), ','):>9s} evaluations, {r['steps']} steps, phi_J {r['phi_J']:.6f}, "
                  f"N_c {r['n_contacts']} (iso {r['n_contacts_iso']}), "
                  + ("ok" if r["converged"] else f"NOT CONVERGED: {r['message']}"), flush=True)
    inner, model = None, []
    if args.inner_repeats > 0 and jammed is not None:
        inner = inner_loop(lammps, jammed, fire=fire_params(opts), repeats=args.inner_repeats,
                           fire_style=args.lammps_fire, skin=args.skin)
        model = time_model(runs, inner)
    meta["elapsed"] = time.perf_counter() - t_all
    meta["loadavg_end"] = list(os.getloadavg())
    commands = _lammps_commands(lammps, n, opts, args)
    summary = summarize(runs)
    run_tab, sum_tab = tables(runs, summary)
    verdict = verdict_lines(summary, n, args.vtol, full_row)
    inner_md = inner_lines(inner, model, jammed)
    print("\n".join([""] + sum_tab + [""] + verdict + [""] + inner_md))

    stem = output_stem(args, mode)
    os.makedirs(args.out, exist_ok=True)
    md = [f"# bench_lammps: pyjam against LAMMPS on the same jamming protocol ({mode} mode)", "",
          f"Generated by `{meta['command']}` on {meta['started']} ({meta['elapsed']:.0f} s); pyjam "
          f"{pyjam.__version__}, commit {meta['git_commit'][:10]}; LAMMPS {meta['lammps_version']} (PyPI wheel "
          f"{meta['lammps_wheel']}, MPICH wheel {meta['mpich_wheel']}); Python {meta['python']}, numpy "
          f"{meta['numpy']}; {meta['platform']}, {meta['cpu_count']} CPUs shared with other jobs, load average "
          f"{meta['loadavg_start'][0]:.2f} at start / {meta['loadavg_end'][0]:.2f} at end. Single thread each "
          "(OMP_NUM_THREADS = OPENBLAS_NUM_THREADS = 1, one MPI rank), alternating per seed in one process, so the "
          "ratio is meaningful under load even when the absolute times are not; the issue's measure is the ratio "
          "of median wall times, the CPU-time ratio (time.process_time) is the steadier one under load. Rerun: "
          "`pip install -e '.[bench]'`, then the command above.", "",
          f"Row: N = {n} bidisperse disks (2:1, diameters 1 and 1.4), vtol = {args.vtol:g} (band [vtol, 2 vtol]), "
          f"seeds {seeds[0]}-{seeds[-1]}, phi0 = {opts.phi0:g}, first dphi = {opts.dphi:g}, force rule max_i |F_i| "
          f"< ftol = {opts.resolved_ftol():.1e}, early exit below vtol: {opts.early_exit}, verification at "
          f"{opts.verify_ftol():.1e}: {opts.verify}. pyjam method: {opts.method!r} (pyjam's default: "
          f"{meta['pyjam_default_method']!r}). LAMMPS: the same protocol driven by pyjam.band.BandSearch, "
          f"min_style fire with pyjam's FIRE parameters mapped ({args.lammps_fire}), min_modify norm max, "
          f"fix halt for the early exit, skin {args.skin:g}; the mapping and what still differs: the docstring of "
          "benchmarks/bench_lammps.py.", "",
          f"Equivalence check at start-up (harmonic/cut with k = eps / (2 sigma^2) against Eq. 1; random "
          f"overlapping configuration, N = {equiv['n']}, phi = {equiv['phi']}, {equiv['pairs']} pairs): energy "
          f"relative difference {equiv['energy_rel_diff']:.1e}, largest force difference / largest force "
          f"{equiv['force_rel_diff']:.1e} (bound {equiv['rtol']:g}).", "",
          "## Result", ""] + [f"- {x}" for x in verdict] + ["", "## Medians over seeds", ""] + sum_tab + \
         ["", "## Every run (in the order run)", ""] + run_tab + ["",
          "Wall: pyjam, the whole `pyjam.jam` call (its onset probe, "
          f"{_median([r.get('probe_evaluations') for r in runs if r['code'] == 'pyjam']):.0f} evaluations "
          "(median) not in its evaluation count, and its contact analysis included); LAMMPS, instance creation "
          "(median " + _fmt(_median([r.get('setup_wall') for r in runs if r['code'] == 'lammps']), '.3f')
          + " s), setup and the protocol, with LAMMPS's own loop time (sum of its minimize loop times) a median "
          + _fmt(_median([r.get('lammps_loop_time') / r['wall'] for r in runs
                          if r['code'] == 'lammps' and r.get('lammps_loop_time')]), '.0%')
          + " of it (the rest: minimize setup, Python driver, change_box). Evaluations: pyjam's "
          "`jam_result.evaluations`; LAMMPS's, every force computation (its log's 'force evaluations' of every "
          "minimize plus the setup evaluation and the re-evaluation after an early stop, which that count leaves "
          "out). N_c: contacts after recursive rattler removal, counted by pyjam on both final states "
          "(LAMMPS's read back into a pyjam Packing); N_c,iso = 2 N' - 1.", ""]
    md += inner_md + [""]
    fails = [r for r in runs if not r["converged"]]
    if fails:
        md += ["Failed runs:", ""] + [f"- seed {r['seed']} {r['code']}: {r['message']}" for r in fails] + [""]
    md += ["LAMMPS input (per seed; the atoms come from pyjam's initial state):", "", "```"] + commands + ["```", ""]
    out = {"meta": meta, "summary": summary, "verdict": verdict, "runs": runs, "inner_loop": inner,
           "time_model": model, "lammps_commands": commands}
    jpath = os.path.join(args.out, f"{stem}.json")
    mpath = os.path.join(args.out, f"{stem}.md")
    with open(jpath, "w") as f:
        json.dump(_jsonable(out), f, indent=1)
        f.write("\n")
    with open(mpath, "w") as f:
        f.write("\n".join(md) + "\n")
    print(f"\ntotal {meta['elapsed']:.0f} s; wrote {jpath}, {mpath}")


def _lammps_commands(lammps, n, opts, args):
    """The input LAMMPS runs for this row (from a throw-away instance), with the per-step commands."""
    p0 = initial_packing(n, 1, opts)
    sim = LammpsDisks(lammps, p0, fire=fire_params(opts),
                      fire_style=args.lammps_fire, skin=args.skin, log=False)
    try:
        sim._set_halt(opts.vtol if opts.early_exit else None)
        cmds = list(sim.commands)
    finally:
        sim.close()
    cap = policy.check_max_steps(opts.minimize_options.get("max_steps"), "fire", n)
    return cmds + ["# every protocol step (L from BandSearch's phi):",
                   "change_box all x final 0 L y final 0 L remap units box",
                   f"minimize 0.0 {opts.resolved_ftol()!r} {cap} {10 * cap}",
                   f"# verification in the band: minimize 0.0 {opts.verify_ftol()!r} {cap} {10 * cap}",
                   f"# a capped minimize is repeated once with maxiter {policy.retry_max_steps('fire', n)}"]


if __name__ == "__main__":
    main()
