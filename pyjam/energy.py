r"""System-level energy, gradient, contacts and FIRE, backed by the Fortran core.

The potential is the harmonic repulsion of O'Hern et al., PRE 68, 011306 (2003),

.. math:: V = \frac{\epsilon}{2} \sum_{\rm pairs} (1 - r_{ij}/\sigma_{ij})^2\,
          \Theta(1 - r_{ij}/\sigma_{ij}),\qquad \epsilon = 1,

between disks (``sigma = (b_i + b_j)/2``), between the monomers of distinct
rigid dimers, and between ellipses (``sigma`` from Perram-Wertheim).

:class:`EnergyModel` owns everything a repeated evaluation needs (the Verlet
pair list, its reference positions, scratch space) and is the only code that
touches it: one call is a single crossing into Fortran with no allocation
there. It holds no global state: models (and the packings that create them)
can be pickled; the workspace is rebuilt lazily after unpickling. A model is
not thread-safe (one workspace); give each thread its own.

Status codes of the core
------------------------
Every Fortran routine returns ``info`` (documented in ``fsrc/pyjam_api.f90``,
texts in ``fsrc/pyjam_status.f90``, available as :func:`status_message`):

* ``0`` success;
* ``1`` the pair list is too small: the model enlarges it and calls again
  (FIRE continues exactly where it stopped);
* ``2`` more contacts than the record arrays hold: enlarged, called again;
* negative: an invalid argument (shape id, sizes, NaN coordinates, a box too
  small, ...). The model validates its own arguments with messages naming
  them, so from user code only ``-12`` ("q contains NaN or infinite values")
  is reachable; each is raised as ``ValueError`` with the core's text.

Any other value raises ``RuntimeError`` (it can only mean a core/wrapper
mismatch): no code is ever read as "grow the list and try again" unless it
is 1 or 2.

Far coordinates: centres farther than 2^20 box lengths from the origin are
mapped into the primary box (exact remainders) before an evaluation, so any
finite coordinate gives the energy of its periodic image.
"""
from __future__ import annotations

import os
import warnings

import numpy as np

from . import _core
from ._validate import (SHAPE_ID, DeprecatedAlias, check_finite_scalar, check_int, check_positive_scalar,
                        check_shape, renamed_keywords)
from .errors import ConvergenceWarning
from .fire import FIRE_REASONS, FireParams, FireResult, FireState
from .geometry import DEFAULT_PW_MAXIT, DEFAULT_PW_TOL
from .space import wrap_strain   # re-exported: the strain modulo 1 (one definition, in pyjam.space)

__all__ = ["EnergyModel", "DEFAULT_SKIN", "wrap_strain", "status_message", "workspace_bytes",
           "check_size", "STATUS_OK", "STATUS_PAIRS_FULL", "STATUS_CONTACTS_FULL"]

_api = _core.pyjam_api
_NREC = int(_api.contact_record_size())
if _NREC != 11:  # pragma: no cover - guards the facade's literal dimension
    raise ImportError(f"pyjam._core contact record size {_NREC} != 11")

#: Default Verlet skin, in units of the small particles' minor axis.
DEFAULT_SKIN = 0.3

#: ``info`` code of the core: success (every other code but the two below is an error, fsrc/pyjam_status.f90).
STATUS_OK = 0
#: ``info`` code of the core: the pair list is full (the front end enlarges it and repeats the call).
STATUS_PAIRS_FULL = 1
#: ``info`` code of the core: the contact records are full (the front end enlarges them and repeats the call).
STATUS_CONTACTS_FULL = 2

#: Largest index or count the core's 32-bit arguments hold (sites, pairs, work columns).
_INT32_MAX = 2**31 - 1
_INT64_MAX = 2**63 - 1
#: Lengths (axes, box) the core accepts: [2^-100, 2^100].
_MIN_LENGTH, _MAX_LENGTH = 2.0**-100, 2.0**100
#: Pair-list sites and scratch columns per particle, as the core's workspace_sizes says
#: (checked at import for every shape).
_SITES_PER_PARTICLE = {"disk": 1, "dimer": 2, "ellipse": 1}
_WORK_PER_PARTICLE = {"disk": 1, "dimer": 3, "ellipse": 2}


def status_message(code: int) -> str:
    """Text of a status code of the core ("unknown status code" for others)."""
    return bytes(_api.status_message(int(code))).decode("ascii").strip()


def _raise_for_status(info: int, what: str):
    """Raise for a status the caller does not handle (never returns for info != 0)."""
    info = int(info)
    text = status_message(info)
    if text == "unknown status code" or info > 0:
        raise RuntimeError(f"pyjam core ({what}) returned status {info}: {text}; this is a bug")
    raise ValueError(f"{text} (pyjam core status {info} in {what})")


def _sizes(shape: str, n: int):
    nsites, nwork, nstate, nstats, nrec, info = _api.workspace_sizes(SHAPE_ID[shape], n)
    if info != 0:
        _raise_for_status(info, "workspace_sizes")
    return int(nsites), int(nwork), int(nstate), int(nstats)


for _shape in SHAPE_ID:  # the memory estimates below must describe the core's layout
    if _sizes(_shape, 7)[:2] != (7 * _SITES_PER_PARTICLE[_shape], 7 * _WORK_PER_PARTICLE[_shape]):
        raise ImportError(f"pyjam._core workspace layout for {_shape}s differs from pyjam/energy.py")


def _pair_estimate(shape, a, b, box):
    """Initial pair-list capacity: 1.5 x the expected pairs within e + skin, plus slack."""
    sites = 2 * len(a) if shape == "dimer" else len(a)
    ext = float(np.mean(b if shape == "dimer" else a)) + DEFAULT_SKIN
    density = sites / box**2
    return int(1.5 * 0.5 * sites * np.pi * ext**2 * density) + 4 * sites + 64


def workspace_bytes(shape: str, n: int, pairs: int | None = None) -> int:
    """Bytes the core needs for ``n`` particles: pair list, its reference
    positions, scratch, contact records, FIRE (velocities, gradient) and
    the coordinate arrays the Python side passes (a few copies of q).

    ``pairs`` is the pair-list capacity; by default 6 per site, more than a
    jammed packing of any of the shapes lists (2.8-3.6 per site at N = 480,
    phi = 0.88, with the default skin).
    """
    shape = check_shape(shape)
    n = int(n)
    sites = _SITES_PER_PARTICLE[shape] * n
    nd = 2 if shape == "disk" else 3
    nwork = _WORK_PER_PARTICLE[shape] * n
    pairs = 6 * sites if pairs is None else int(pairs)
    maxc = 3 * n + 64
    # pairs (2 int32), ref and work (2 doubles per column), about six copies of
    # q (Packing, coordinates, gradient, FIRE velocities and gradient, a start
    # copy), sizes and axes, contact records (4 int32 + 11 doubles)
    return int(8 * pairs + 16 * sites + 16 * nwork + 6 * 8 * nd * n + 8 * 3 * n
               + (4 * 4 + 8 * 11) * maxc)


def _available_bytes():
    """Memory available to this process now (Linux MemAvailable), or None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_size(shape: str, n, pairs: int | None = None) -> int:
    """Refuse (ValueError naming n) a system the core cannot hold; else return its bytes.

    Checks the 32-bit limits of the core's indices (sites, work columns, pair
    list) and the estimate of :func:`workspace_bytes` against the memory
    available now, before anything is allocated. Call it before building
    large arrays (``pyjam.jam(n=3e9)`` would otherwise allocate until the
    system's OOM killer stops it).
    """
    shape = check_shape(shape)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ValueError(f"n must be an integer, got {n!r}")
    n = int(n)
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    sites = _SITES_PER_PARTICLE[shape] * n
    cols = _WORK_PER_PARTICLE[shape] * n
    npairs = 6 * sites if pairs is None else int(pairs)
    if max(sites, cols) > _INT32_MAX or npairs > _INT32_MAX:
        raise ValueError(f"n = {n} {shape}s is too large for the core: its pair list and scratch are "
                         f"indexed by 32-bit integers (at most {_INT32_MAX} sites, work columns and "
                         f"listed pairs; this needs {max(sites, cols)} and about {npairs})")
    need = workspace_bytes(shape, n, npairs)
    avail = _available_bytes()
    if avail is not None and need > avail:
        raise ValueError(f"n = {n} {shape}s needs about {need / 2**30:.3g} GiB for the core's workspace "
                         f"(pair list, scratch, contacts, FIRE), more than the {avail / 2**30:.3g} GiB "
                         f"of memory available")
    return need


class EnergyModel:
    """Energy and gradient of N particles of one shape in a Lees-Edwards box.

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    a, b : ndarray, shape (N,)
        FULL major and minor axes (dimers: total length and monomer diameter;
        disks: a = b = diameter), ``0 < b <= a``.
    box : float
        Side L of the square periodic box (origin at the lower-left corner).
    strain : float
        Accumulated Lees-Edwards strain gamma (unwrapped; only gamma mod 1
        enters the geometry).
    pw_tol, pw_maxit : float, int
        Knobs of the Perram-Wertheim contact solve (ellipses only): stop the
        Newton iteration on lambda once its update is below ``pw_tol``, after at
        most ``pw_maxit`` updates. (``newton_tol`` / ``newton_maxit``, their
        former names, are accepted with a DeprecationWarning.)
    skin : float
        Verlet-list skin (>= 0). Reduced automatically if the box is small; a
        box smaller than twice the largest particle is refused.
    pair_capacity : int, optional
        Initial capacity of the pair list (by default an estimate from the
        density).
    pair_margin : float
        When a build needs more pairs than the capacity, the list grows to
        ``(1 + pair_margin)`` times the pairs needed, plus 64. 0 grows to
        exactly the pairs needed, so that every later build with more pairs
        overflows again (which the FIRE loop must survive unchanged).

    Raises
    ------
    ValueError
        Naming the parameter, for invalid input, and naming n for a system
        that cannot fit in memory (see :func:`check_size`).
    """

    def __init__(self, shape, a, b, box, strain=0.0, *, pw_tol=None, pw_maxit=None, skin=DEFAULT_SKIN,
                 pair_capacity=None, pair_margin=0.25, **deprecated):
        if deprecated:
            given = renamed_keywords("EnergyModel", deprecated, {"pw_tol": pw_tol, "pw_maxit": pw_maxit})
            pw_tol, pw_maxit = given["pw_tol"], given["pw_maxit"]
        self.shape = check_shape(shape)
        self.shape_id = SHAPE_ID[shape]
        self.nd = 2 if shape == "disk" else 3
        self.a = self._axes("a", a)
        self.n = self.a.shape[0]
        self.b = self._axes("b", b, self.n)
        if not np.all(self.a >= self.b):
            raise ValueError("a must be >= b (a is the FULL major axis, b the minor)")
        self.pw_tol = check_positive_scalar("pw_tol", DEFAULT_PW_TOL if pw_tol is None else pw_tol)
        self.pw_maxit = check_int("pw_maxit", DEFAULT_PW_MAXIT if pw_maxit is None else pw_maxit, minimum=1)
        if self.pw_maxit > _INT32_MAX:
            raise ValueError(f"pw_maxit must lie in [1, 2^31 - 1], got {self.pw_maxit}")
        skin = check_finite_scalar("skin", skin)
        if skin < 0:
            raise ValueError(f"skin must be >= 0, got {skin!r}")
        self._skin_request = skin
        self._box = None
        self.box = box
        self.strain = strain
        self.n_sites, self._nwork, self._nstate, self._nstats = _sizes(self.shape, self.n)
        if pair_capacity is None:
            pair_capacity = _pair_estimate(self.shape, self.a, self.b, self._box)
        check_size(self.shape, self.n, self._capacity("pair_capacity", pair_capacity))
        self.pair_margin = check_finite_scalar("pair_margin", pair_margin)
        if not 0 <= self.pair_margin <= 10:
            raise ValueError(f"pair_margin must lie in [0, 10], got {pair_margin!r}")
        #: number of times the pair list was enlarged
        self.pair_list_growths = 0
        self._alloc(pair_capacity)

    newton_tol = DeprecatedAlias("pw_tol")
    newton_maxit = DeprecatedAlias("pw_maxit")

    @staticmethod
    def _axes(name, value, n=None):
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a real array") from None
        if arr.ndim != 1 or arr.shape[0] < 1 or (n is not None and arr.shape[0] != n):
            raise ValueError(f"{name} must have shape ({'N' if n is None else n},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or infinite values")
        if not np.all((arr >= _MIN_LENGTH) & (arr <= _MAX_LENGTH)):
            raise ValueError(f"{name} must be positive, within [2^-100, 2^100]")
        return np.ascontiguousarray(arr)

    @staticmethod
    def _capacity(name, value):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        value = int(value)
        if not 1 <= value <= _INT32_MAX:
            raise ValueError(f"{name} must lie in [1, 2^31 - 1], got {value}")
        return value

    # -- state -----------------------------------------------------------
    @property
    def box(self) -> float:
        """Box side L (settable; checked positive and within the core's length range)."""
        return self._box

    @box.setter
    def box(self, value):
        value = check_positive_scalar("box", value)
        if value > _MAX_LENGTH:
            raise ValueError(f"box must be at most 2^100, got {value!r}")
        emax = float(np.max(self.a))
        if not emax < 0.5 * value:
            raise ValueError(
                f"box = {value:.6g} is too small for the minimum-image convention: it must exceed "
                f"twice the largest particle length ({2 * emax:.6g})")
        if value != self._box:
            self._box = value
            # keep r_c = e_max + skin below L/2 so that every pair has one image
            self.skin = min(self._skin_request, 0.999 * (0.5 * value - emax))
            self.invalidate()

    @property
    def strain(self) -> float:
        """Accumulated Lees-Edwards strain gamma (settable; unwrapped)."""
        return self._strain

    @strain.setter
    def strain(self, value):
        self._strain = check_finite_scalar("strain", value)
        self.g = wrap_strain(self._strain)

    def invalidate(self):
        """Force a rebuild of the pair list at the next call."""
        if hasattr(self, "_state"):
            self._state[0] = -1

    @property
    def pair_capacity(self) -> int:
        """Capacity of the pair list (grown automatically when a build needs more)."""
        return self._maxp

    @pair_capacity.setter
    def pair_capacity(self, value):
        value = self._capacity("pair_capacity", value)
        check_size(self.shape, self.n, value)
        self._pairs = np.zeros((value, 2), dtype=np.int32)
        self._maxp = value
        self._state[0] = -1

    def _alloc(self, maxp):
        self._maxp = int(maxp)
        self._ref = np.zeros((self.n_sites, 2))
        self._gref = np.zeros(1)
        self._pairs = np.zeros((self._maxp, 2), dtype=np.int32)
        self._state = np.array([-1, 0, 0], dtype=np.int64)
        self._work = np.zeros((self._nwork, 2))
        self._maxc = 3 * self.n + 64
        #: accumulated PW Newton updates, PW solves, solves that hit pw_maxit (ellipses)
        self.stats = np.zeros(3, dtype=np.int64)

    def __getstate__(self):
        d = self.__dict__.copy()
        for k in ("_ref", "_gref", "_pairs", "_state", "_work", "_hb_work"):
            d.pop(k, None)
        return d

    def __setstate__(self, d):
        self.__dict__.update(d)
        self._alloc(self._maxp)

    @property
    def n_builds(self) -> int:
        """Number of pair-list builds so far."""
        return int(self._state[1])

    @property
    def n_pairs(self) -> int:
        """Current number of listed pairs (-1 if the list is stale)."""
        return int(self._state[0])

    def _grow_pairs(self):
        """Enlarge the pair list to (1 + pair_margin) x the pairs the last build needed (+ 64)."""
        need = int(self._state[2])
        new = int((1.0 + self.pair_margin) * need) + (64 if self.pair_margin > 0 else 0)
        if need > _INT32_MAX:
            raise ValueError(f"the configuration needs {need} listed pairs, more than the core's limit "
                             f"of 2^31 - 1: are the particles piled on top of each other?")
        new = min(new, _INT32_MAX)
        avail = _available_bytes()
        if avail is not None and 8 * (new - self._maxp) > avail:
            raise ValueError(f"the configuration needs {need} listed pairs ({8 * new / 2**30:.3g} GiB), "
                             f"more than the {avail / 2**30:.3g} GiB of memory available: are the "
                             f"particles piled on top of each other?")
        self._pairs = np.zeros((new, 2), dtype=np.int32)
        self._maxp = new
        self._state[0] = -1
        self.pair_list_growths += 1

    def _check_q(self, q, rot_len, name="q"):
        if not (isinstance(q, np.ndarray) and q.shape == (self.n, self.nd)):
            raise ValueError(f"{name} must be an array of shape ({self.n}, {self.nd}), "
                             f"got {getattr(q, 'shape', type(q))}")
        if not (isinstance(rot_len, np.ndarray) and rot_len.shape == (self.n,)):
            raise ValueError(f"rot_len must be an array of shape ({self.n},), "
                             f"got {getattr(rot_len, 'shape', type(rot_len))}")

    def _args(self, q, rot_len):
        return (self.shape_id, q.T, rot_len, self.a, self.b, self._box, self.g, self.skin,
                self.pw_tol, self.pw_maxit, self._ref.T, self._gref, self._pairs.T,
                self._state, self._work.T)

    # -- evaluation ------------------------------------------------------
    def energy_gradient(self, q, rot_len):
        """Total energy and gradient.

        Parameters
        ----------
        q : ndarray, shape (N, nd), float64 (C-contiguous avoids a copy)
            ``x, y`` (and for nd = 3, ``rot_len * theta``) per particle.
        rot_len : ndarray, shape (N,)
            Length per particle that scales the angle (1 for raw angles).

        Returns
        -------
        energy : float
        grad : ndarray, shape (N, nd)
            ``dV/dx, dV/dy`` and ``dV/dtheta / rot_len``.
        """
        self._check_q(q, rot_len)
        for _ in range(3):
            e, grad, info = _api.energy_gradient(*self._args(q, rot_len), self.stats)
            if info == STATUS_OK:
                return float(e), grad.T
            if info != STATUS_PAIRS_FULL:
                _raise_for_status(info, "energy_gradient")
            self._grow_pairs()
        raise RuntimeError("pyjam core: the pair list still overflowed after enlarging it; this is a bug")

    def contacts(self, q, rot_len, points=False):
        """Contact records: dict of arrays (see :meth:`pyjam.Packing.contacts`)."""
        self._check_q(q, rot_len)
        for _ in range(6):
            nc, cint, creal, info = _api.contacts(*self._args(q, rot_len), int(bool(points)), self._maxc)
            if info == STATUS_OK:
                break
            if info == STATUS_PAIRS_FULL:
                self._grow_pairs()
            elif info == STATUS_CONTACTS_FULL:
                self._maxc = int(1.25 * nc) + 64
            else:
                _raise_for_status(info, "contacts")
        else:
            raise RuntimeError("pyjam core: contact records still overflowed after enlarging; this is a bug")
        cint = cint[:, :nc]
        creal = creal[:, :nc]
        out = {
            "i": cint[0] - 1, "j": cint[1] - 1, "k_i": cint[2].copy(), "k_j": cint[3].copy(),
            "force": np.ascontiguousarray(creal[0:2].T),
            "rij": np.ascontiguousarray(creal[2:4].T),
            "overlap": creal[4].copy(),
            "torque_i": creal[5].copy(), "torque_j": creal[6].copy(),
        }
        if points:
            out["p_i"] = np.ascontiguousarray(creal[7:9].T)
            out["p_j"] = np.ascontiguousarray(creal[9:11].T)
        return out

    def fire(self, q, rot_len, params: FireParams, state: FireState, *, ftol, etol=0.0,
             max_steps) -> FireResult:
        """FIRE minimization of ``q`` in place, the whole loop in Fortran.

        Parameters
        ----------
        q : ndarray, shape (N, nd), C-contiguous float64
            Generalized coordinates (as :meth:`energy_gradient`); updated in place.
        rot_len : ndarray, shape (N,)
        params : FireParams
        state : FireState
            Velocities, dt, alpha, n_pos; updated in place, so a later call
            continues the same run. A pair-list overflow inside the loop is
            handled here without touching the state: the trajectory is the
            same whatever the list's initial capacity.
        ftol : float
            Stop when the largest generalized force ``max(|F_i|, |f3_i|) < ftol``.
        etol : float
            Also stop once V/N < etol (0: never).
        max_steps : int
            Cap on FIRE steps in this call (0 <= max_steps < 2^63).

        Returns
        -------
        FireResult
        """
        self._check_q(q, rot_len)
        v = state.velocities
        for name, arr in (("q", q), ("state.velocities", v)):
            if not (isinstance(arr, np.ndarray) and arr.dtype == np.float64 and arr.flags.c_contiguous
                    and arr.shape == (self.n, self.nd)):
                raise ValueError(f"{name} must be a C-contiguous float64 array of shape ({self.n}, {self.nd}) "
                                 "(it is updated in place)")
        if not isinstance(params, FireParams):
            raise ValueError(f"params must be a FireParams, got {type(params).__name__}")
        ftol = check_positive_scalar("ftol", ftol)
        etol = check_finite_scalar("etol", etol)
        if etol < 0:
            raise ValueError(f"etol must be >= 0, got {etol!r}")
        if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)):
            raise ValueError(f"max_steps must be an integer, got {max_steps!r}")
        max_steps = int(max_steps)
        if not 0 <= max_steps <= _INT64_MAX:
            raise ValueError(f"max_steps must lie in [0, 2^63 - 1], got {max_steps}")
        fstate = np.array([state.dt, state.alpha, state.n_pos], dtype=np.float64)
        steps = evals = 0
        while True:
            args = self._args(q, rot_len)
            e, fmax, k, ne, reason, info = _api.fire(
                *args[:2], v.T, *args[2:], self.stats,
                ftol, etol, max_steps - steps, params.dt_max, params.n_min, params.f_inc, params.f_dec,
                params.alpha_start, params.f_alpha, fstate)
            steps += int(k)
            evals += int(ne)
            state.dt, state.alpha, state.n_pos = float(fstate[0]), float(fstate[1]), int(fstate[2])
            if info == STATUS_PAIRS_FULL:
                self._grow_pairs()
                continue
            if info != STATUS_OK:
                _raise_for_status(info, "fire")
            break
        if not 0 <= reason < len(FIRE_REASONS):
            raise RuntimeError(f"pyjam core (fire) returned stopping reason {reason}; this is a bug")
        return FireResult(FIRE_REASONS[reason], steps, evals, float(e), float(fmax))

    def hessian_coo(self, q):
        """Exact Hessian (COO triplets) and affine strain derivatives, raw angles (rot_len = 1).

        One Fortran call (``pyjam_api.hessian_coo``) makes the scratch and the
        pair list current for ``q`` exactly as :meth:`energy_gradient` does (the
        Hessian sees the separations of the gradient, far coordinates
        included), then assembles the pair blocks (``pyjam_hessian``); nothing
        runs in Python per pair. A full pair list is enlarged and the call
        repeated, as for the energy.

        Parameters
        ----------
        q : ndarray, shape (N, nd), float64
            ``x, y`` (and for nd = 3 the raw angle ``theta``) per particle.

        Returns
        -------
        rows, cols : ndarray of int32
            0-based coordinate indices ``nd * i + c`` (c = 0, 1 for x, y; 2 for theta).
            Duplicates are to be summed (``scipy.sparse.coo_array(...).tocsr()`` does).
        vals : ndarray of float64
            ``d2V / dq_row dq_col`` (units eps / b^2, eps / b, eps).
        xi : ndarray, shape (N * nd,)
            ``d (grad_q V) / d gamma`` along the affine shear of the paper's Eqs. 2-3.
        xi_c : ndarray, shape (N * nd,)
            ``d (grad_q V) / d ln s`` along the affine compression ``r -> s r`` at
            fixed orientations (s < 1 compresses).
        e_gg, e_ss : float
            ``d2E / d gamma^2`` and ``d2E / d (ln s)^2`` along the same paths.

        Raises
        ------
        ValueError
            For a ``q`` of the wrong shape or with NaN/infinite entries, for
            overlapping pairs with coincident centres (the Hessian is undefined
            there), and for a system whose Hessian buffers would exceed the
            core's 32-bit entry count.
        """
        q = np.ascontiguousarray(q, dtype=np.float64)
        if q.shape != (self.n, self.nd):
            raise ValueError(f"q must have shape ({self.n}, {self.nd}), got {q.shape}")
        for _ in range(3):
            # room for every listed pair overlapping: 4 blocks of nd x nd per pair
            maxnnz = 4 * self.nd ** 2 * self._maxp
            if maxnnz > _INT32_MAX:
                raise ValueError(f"n = {self.n} {self.shape}s: the Hessian buffers ({maxnnz} entries for "
                                 f"{self._maxp} listed pairs) exceed the core's 32-bit limit")
            rows = np.empty(maxnnz, dtype=np.int32)
            cols = np.empty(maxnnz, dtype=np.int32)
            vals = np.empty(maxnnz)
            nnz, xi, xi_c, e_gg, e_ss, nsing, nfail, info = _api.hessian_coo(
                self.shape_id, q.T, self.a, self.b, self._box, self.g, self.skin, self.pw_tol,
                self.pw_maxit, self._ref.T, self._gref, self._pairs.T, self._state, self._work.T,
                rows, cols, vals)
            if info == STATUS_OK:
                break
            if info != STATUS_PAIRS_FULL:
                _raise_for_status(info, "hessian_coo")
            self._grow_pairs()
        else:
            raise RuntimeError("pyjam core: the pair list still overflowed after enlarging it; this is a bug")
        if nsing:
            raise ValueError(f"hessian_coo: {nsing} overlapping pair(s) with coincident centres: the Hessian "
                             f"is undefined there")
        if nfail:
            warnings.warn(f"hessian_coo: {nfail} Perram-Wertheim solve(s) did not meet pw_tol = "
                          f"{self.pw_tol:g} in {self.pw_maxit} updates", ConvergenceWarning, stacklevel=2)
        return (rows[:nnz], cols[:nnz], vals[:nnz], xi.T.ravel(), xi_c.T.ravel(), float(e_gg), float(e_ss))

    def hessian_blocks(self, q, rot_len, pattern, threshold=0):
        """Hessian and Gauss-Newton matrix in the scaled coordinates, on a fixed block pattern.

        One Fortran call (``pyjam_api.hessian_blocks``): the scratch and the pair
        list made current for ``q`` exactly as :meth:`energy_gradient` does, every
        listed pair evaluated once (the pair kernels of :meth:`hessian_coo`) and
        scattered into the blocks of ``pattern`` (a :class:`pyjam.linalg.BlockPattern`
        of ``n`` blocks of ``nd``): no Python per pair, no sparse conversion.

        Parameters
        ----------
        q, rot_len : ndarray
            As :meth:`energy_gradient` (``q[:, 2] = rot_len * theta``); the matrices
            are ``d2V / dq dq`` in these coordinates (the theta rows and columns
            divided by ``rot_len``).
        pattern : pyjam.linalg.BlockPattern
        threshold : int
            Rattlers (recursively fewer contacts than this) take their Gauss-Newton
            blocks in ``hx``, decoupled from the rest; 0: none.

        Returns
        -------
        dict
            ``hx``, ``gx``: the values on the pattern (Fortran-ordered ``(nd, nd,
            nnzb)``; the model's workspace: overwritten by the next call), ``hmax``,
            ``gmax`` (largest ``|diagonal|``), ``rattlers`` (bool (N,)), ``missing``
            (contacts without a block in ``pattern``: then ``hx``, ``gx`` are not
            assembled, and ``contacts`` = ``(i, j)`` of every contact, 0-based
            particle indices, to build a pattern from).
        """
        self._check_q(q, rot_len)
        if pattern.n != self.n or pattern.nb != self.nd:
            raise ValueError(f"pattern must have {self.n} blocks of {self.nd}, got {pattern.n} of {pattern.nb}")
        ws = self.__dict__.setdefault("_hb_work", {})
        if ws.get("pattern") is not pattern:
            ws["pattern"] = pattern
            ws["hx"], ws["gx"] = pattern.zeros(), pattern.zeros()
        for _ in range(3):
            if ws.get("maxp") != self._maxp:
                ws["maxp"] = self._maxp
                ws["pk"] = np.zeros((21, self._maxp), order="F")
                ws["hitp"] = np.zeros(self._maxp, dtype=np.int32)
                ws["slotp"] = np.zeros(self._maxp, dtype=np.int32)
                ws["iwork"] = np.zeros(self.n + self._maxp, dtype=np.int32)
            rattler, npairs, nmiss, nsing, nfail, hmax, gmax, info = _api.hessian_blocks(
                self.shape_id, q.T, rot_len, self.a, self.b, self._box, self.g, self.skin, self.pw_tol,
                self.pw_maxit, self._ref.T, self._gref, self._pairs.T, self._state, self._work.T,
                int(threshold), pattern.iperm, pattern.ap, pattern.ai, ws["hx"], ws["gx"], ws["pk"], ws["hitp"],
                ws["slotp"], ws["iwork"])
            if info == STATUS_OK:
                break
            if info != STATUS_PAIRS_FULL:
                _raise_for_status(info, "hessian_blocks")
            self._grow_pairs()
        else:
            raise RuntimeError("pyjam core: the pair list still overflowed after enlarging it; this is a bug")
        if nsing:
            raise ValueError(f"hessian_blocks: {nsing} overlapping pair(s) with coincident centres: the Hessian "
                             f"is undefined there")
        if nfail:
            warnings.warn(f"hessian_blocks: {nfail} Perram-Wertheim solve(s) did not meet pw_tol = "
                          f"{self.pw_tol:g} in {self.pw_maxit} updates", ConvergenceWarning, stacklevel=2)
        out = {"hx": ws["hx"], "gx": ws["gx"], "hmax": float(hmax), "gmax": float(gmax),
               "rattlers": rattler.astype(bool), "missing": int(nmiss), "contacts": None}
        if nmiss:
            hit = self._pairs[:npairs][ws["hitp"][:npairs] == 1].astype(np.int64)
            if self.shape == "dimer":
                hit = (hit + 1) // 2
            out["contacts"] = (hit[:, 0] - 1, hit[:, 1] - 1)
        return out
