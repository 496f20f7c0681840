"""The :class:`Packing` value type and random initial configurations.

A packing is N particles of one shape and aspect ratio in a square periodic
box of side ``box`` (origin at the lower-left corner; positions need not be
wrapped) under an accumulated Lees-Edwards strain ``strain``. Sizes are FULL
minor axes ``b_i`` (monomer diameters for dimers); the major axis is
``a_i = alpha * b_i``. Units: length = minor axis of the small particles,
energy = eps.
"""
from __future__ import annotations

import copy
import dataclasses

import numpy as np

from ._validate import (as_array, check_alpha, check_finite_scalar, check_n, check_phi,
                        check_positive_scalar, check_shape)
from .energy import DEFAULT_SKIN, EnergyModel
from .geometry import (DEFAULT_NEWTON_MAXIT, DEFAULT_NEWTON_TOL, minimum_image, particle_area,
                       squared_distance_ratios)

__all__ = ["Packing", "Contacts", "random_packing", "bidisperse_sizes",
           "SMALL", "LARGE"]

#: Minor axes of the bidisperse mixture (2N/3 small, N/3 large).
SMALL, LARGE = 1.0, 1.4


def bidisperse_sizes(n: int) -> np.ndarray:
    """Minor axes of the 2:1 mixture: ``2n/3`` particles of b = 1 then ``n/3`` of b = 1.4."""
    n = check_n(n)
    return np.concatenate([np.full(2 * n // 3, SMALL), np.full(n // 3, LARGE)])


@dataclasses.dataclass
class Contacts:
    """Contacts of a packing (overlapping pairs; for dimers, monomer pairs).

    Attributes
    ----------
    i, j : ndarray of int, shape (Nc,)
        Particle indices (0-based, i < j).
    k_i, k_j : ndarray of int, shape (Nc,)
        Monomer of i and j (0: at +d u, 1: at -d u) for dimers, -1 otherwise.
    force : ndarray, shape (Nc, 2)
        Force on i from j (minus the gradient with respect to r_i), units eps/b.
    rij : ndarray, shape (Nc, 2)
        Minimum-image centre separation r_i - r_j.
    overlap : ndarray, shape (Nc,)
        1 - r/sigma (for dimers of the monomer pair), in (0, 1].
    torque_i, torque_j : ndarray, shape (Nc,)
        Torques on i and j from this contact (minus dV/dtheta), units eps.
    p_i, p_j : ndarray, shape (Nc, 2) or None
        Vectors from the centres of i and j to the effective contact point
        (the seed's Appendix D), present only when asked for.
    """
    i: np.ndarray
    j: np.ndarray
    k_i: np.ndarray
    k_j: np.ndarray
    force: np.ndarray
    rij: np.ndarray
    overlap: np.ndarray
    torque_i: np.ndarray
    torque_j: np.ndarray
    p_i: np.ndarray | None = None
    p_j: np.ndarray | None = None

    def __len__(self):
        return int(self.i.shape[0])


class Packing:
    """N particles of one shape in a square Lees-Edwards periodic box.

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    alpha : float
        Aspect ratio a/b: >= 1; <= 2 for dimers; exactly 1 for disks.
    positions : array_like, shape (N, 2)
        Centres (x, y); the box origin is its lower-left corner.
    angles : array_like, shape (N,)
        Orientations theta of the major axes (radians, counter-clockwise from +x).
        Ignored (kept as given) for disks.
    sizes : array_like, shape (N,)
        FULL minor axes b_i (dimers: monomer diameters).
    box : float
        Box side L.
    strain : float, optional
        Accumulated Lees-Edwards strain gamma (unwrapped).
    newton_tol, newton_maxit : optional
        Perram-Wertheim Newton knobs (ellipses).
    skin : float, optional
        Verlet-list skin.
    info : dict, optional
        Free-form metadata (the jamming protocol stores phi_J, z_J, history...).
    """

    def __init__(self, shape, alpha, positions, angles, sizes, box, strain=0.0, *,
                 newton_tol=DEFAULT_NEWTON_TOL, newton_maxit=DEFAULT_NEWTON_MAXIT,
                 skin=DEFAULT_SKIN, info=None):
        self.shape = check_shape(shape)
        self.alpha = check_alpha(self.shape, alpha)
        self.positions = as_array("positions", positions, (None, 2))
        n = self.positions.shape[0]
        if n < 2:
            raise ValueError(f"positions must hold at least 2 particles, got {n}")
        self.angles = as_array("angles", angles, (n,))
        sizes = as_array("sizes", sizes, (n,), positive=True)
        sizes.setflags(write=False)
        self._sizes = sizes
        self._box = check_positive_scalar("box", box)
        self._strain = check_finite_scalar("strain", strain)
        self.newton_tol = check_positive_scalar("newton_tol", newton_tol)
        self.newton_maxit = int(newton_maxit)
        if self.newton_maxit < 1:
            raise ValueError(f"newton_maxit must be >= 1, got {newton_maxit}")
        self.skin = check_positive_scalar("skin", skin)
        self.info = dict(info) if info else {}
        self._model = None
        amax = self.alpha * float(np.max(sizes))
        if not amax < 0.5 * self._box:
            raise ValueError(f"box = {self._box:.6g} is too small: it must exceed twice the largest "
                             f"particle length ({2 * amax:.6g}) for the minimum-image convention")

    # -- basic properties --------------------------------------------------
    @property
    def n(self) -> int:
        """Number of particles."""
        return self.positions.shape[0]

    @property
    def sizes(self) -> np.ndarray:
        """FULL minor axes b_i (read-only)."""
        return self._sizes

    @property
    def major_axes(self) -> np.ndarray:
        """FULL major axes a_i = alpha b_i (dimers: total length)."""
        return self.alpha * self._sizes

    @property
    def box(self) -> float:
        """Box side L."""
        return self._box

    @box.setter
    def box(self, value):
        value = check_positive_scalar("box", value)
        amax = self.alpha * float(np.max(self._sizes))
        if not amax < 0.5 * value:
            raise ValueError(f"box = {value:.6g} is too small: it must exceed twice the largest "
                             f"particle length ({2 * amax:.6g}) for the minimum-image convention")
        if self._model is not None:
            self._model.box = value
        self._box = value

    @property
    def strain(self) -> float:
        """Accumulated Lees-Edwards strain gamma (unwrapped)."""
        return self._strain

    @strain.setter
    def strain(self, value):
        self._strain = check_finite_scalar("strain", value)
        if self._model is not None:
            self._model.strain = self._strain

    @property
    def rotational(self) -> bool:
        """Whether orientations are degrees of freedom (False for disks)."""
        return self.shape != "disk"

    @property
    def dof_per_particle(self) -> int:
        """Degrees of freedom per particle d_f: 2 for disks, 3 otherwise."""
        return 3 if self.rotational else 2

    def model(self) -> EnergyModel:
        """The :class:`~pyjam.energy.EnergyModel` (created on first use)."""
        if self._model is None:
            self._model = EnergyModel(self.shape, self.major_axes, self._sizes, self._box, self._strain,
                                      newton_tol=self.newton_tol, newton_maxit=self.newton_maxit,
                                      skin=self.skin)
        return self._model

    def coordinates(self, rot_len=None) -> np.ndarray:
        """Generalized coordinates q, shape (N, d_f): x, y (and rot_len * theta).

        Raises ValueError if positions or angles were set to NaN / inf after
        construction (the attributes are plain arrays).
        """
        if not (np.all(np.isfinite(self.positions)) and np.all(np.isfinite(self.angles))):
            raise ValueError("positions or angles contain NaN or infinite values")
        n = self._sizes.shape[0]
        if self.positions.shape != (n, 2) or self.angles.shape != (n,):
            raise ValueError(f"positions must stay (N, 2) and angles (N,), got {self.positions.shape} "
                             f"and {self.angles.shape}")
        if not self.rotational:
            return self.positions.copy()
        rl = 1.0 if rot_len is None else rot_len
        return np.column_stack([self.positions, self.angles * rl])

    def set_coordinates(self, q, rot_len=None):
        """Inverse of :meth:`coordinates`."""
        q = np.asarray(q, dtype=float).reshape(self.n, self.dof_per_particle)
        self.positions = np.ascontiguousarray(q[:, :2])
        if self.rotational:
            rl = 1.0 if rot_len is None else rot_len
            self.angles = np.ascontiguousarray(q[:, 2] / rl)

    def _eval(self):
        m = self.model()
        return m.energy_gradient(self.coordinates(), np.ones(self.n))

    # -- energy ------------------------------------------------------------
    def energy(self) -> float:
        """Total potential energy V (units eps)."""
        return self._eval()[0]

    def energy_per_particle(self) -> float:
        """V / N."""
        return self.energy() / self.n

    def gradient(self) -> np.ndarray:
        """Gradient, shape (N, 3): dV/dx, dV/dy, dV/dtheta (zero column for disks)."""
        _, g = self._eval()
        if self.rotational:
            return np.ascontiguousarray(g)
        return np.column_stack([g, np.zeros(self.n)])

    def packing_fraction(self) -> float:
        """Sum of particle areas over the box area (dimers without double counting)."""
        return float(np.sum(particle_area(self.shape, self.alpha, self._sizes)) / self._box**2)

    # -- contacts and their statistics --------------------------------------
    def contacts(self, points: bool = False) -> Contacts:
        """All overlapping pairs with forces; contact points only if ``points``."""
        m = self.model()
        rec = m.contacts(self.coordinates(), np.ones(self.n), points=points)
        return Contacts(**rec)

    def contact_statistics(self, rattler_threshold: int = 3) -> dict:
        """Contact network after recursive rattler removal.

        Rattlers are particles with fewer than ``rattler_threshold`` contacts
        (each overlapping monomer pair of dimers counts), removed recursively
        with their contacts.

        Returns
        -------
        dict with keys
            ``n_contacts`` (N_c after removal), ``n_rattlers`` (N_r),
            ``rattlers`` (bool mask), ``z`` = 2 N_c / (N - N_r),
            ``dof`` (d_f), ``z_iso`` = 2 d_f, ``n_contacts_iso`` = d_f N' - 1 - N_u
            (the minimal count at positive pressure in a periodic box),
            ``n_rotational_rattlers`` N_u (dimers whose contacts all sit on one
            monomer; 0 for other shapes) and ``rotational_rattlers`` (mask).
        """
        c = self.contacts()
        return contact_network(self.n, c, self.shape, rattler_threshold)

    def contact_number(self, rattler_threshold: int = 3):
        """(z, n_rattlers) with z = 2 N_c / (N - N_r) after recursive rattler removal."""
        s = self.contact_statistics(rattler_threshold)
        return s["z"], s["n_rattlers"]

    # -- stress --------------------------------------------------------------
    def stress(self, kind: str = "virial") -> np.ndarray:
        r"""Stress tensor (2, 2), energy per area (eps / b^2); ``stress[0, 1]`` = Sigma_xy.

        ``kind="virial"``: :math:`\Sigma_{\alpha\beta} = -\frac{1}{2L^2}\sum_{\rm pairs}
        (F_{ij,\alpha} r_{ij,\beta} + F_{ij,\beta} r_{ij,\alpha})`, F_ij the force on i
        from j; positive Sigma_xy resists positive strain, compression gives a
        negative trace (pressure = -trace / 2).
        ``kind="love"``: the same with the branch vectors replaced by the vectors
        to the effective contact point (the seed's Eq. 21 and Appendix D):
        :math:`\frac{1}{2L^2}\sum_{i,j}(F_{ij,\alpha} p_{ij,\beta} + F_{ij,\beta} p_{ij,\alpha})`.
        Because both particles of a contact use the same point, p_ij - p_ji = -r_ij,
        and the two forms agree to rounding for every shape (tests check it).
        """
        if kind == "virial":
            c = self.contacts(points=False)
            t = -np.einsum("ka,kb->ab", c.force, c.rij)
        elif kind == "love":
            c = self.contacts(points=True)
            t = np.einsum("ka,kb->ab", c.force, c.p_i) - np.einsum("ka,kb->ab", c.force, c.p_j)
        else:
            raise ValueError(f"kind must be 'virial' or 'love', got {kind!r}")
        t /= self._box**2
        return 0.5 * (t + t.T)

    def pressure(self) -> float:
        """Pressure -trace(Sigma)/2 (positive for a compressed packing), eps / b^2."""
        return float(-0.5 * np.trace(self.stress()))

    def nematic_order(self) -> float:
        """S = |mean exp(2 i theta)| (0 for isotropic, 1 for aligned; 0 for disks)."""
        if not self.rotational:
            return 0.0
        return float(np.abs(np.mean(np.exp(2j * self.angles))))

    # -- misc ------------------------------------------------------------------
    def copy(self) -> Packing:
        """Deep copy (shares no arrays and no workspace)."""
        p = Packing(self.shape, self.alpha, self.positions.copy(), self.angles.copy(), self._sizes.copy(),
                    self._box, self._strain, newton_tol=self.newton_tol, newton_maxit=self.newton_maxit,
                    skin=self.skin, info=copy.deepcopy(self.info))
        return p

    def wrapped_positions(self) -> np.ndarray:
        """Positions mapped into the primary box [0, L)^2 (Lees-Edwards aware)."""
        x = self.positions[:, 0].copy()
        y = self.positions[:, 1].copy()
        ny = np.floor(y / self._box)
        y -= ny * self._box
        x -= ny * (self._strain % 1.0) * self._box
        x -= np.floor(x / self._box) * self._box
        return np.column_stack([x, y])

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_model"] = None
        return d

    def __repr__(self):
        return (f"Packing(shape={self.shape!r}, alpha={self.alpha!r}, n={self.n}, box={self._box:.6g}, "
                f"strain={self._strain!r}, phi={self.packing_fraction():.6f})")


def contact_network(n: int, c: Contacts, shape: str, rattler_threshold: int = 3) -> dict:
    """Rattler removal and contact counting on a contact list (see Packing.contact_statistics)."""
    if isinstance(rattler_threshold, bool) or int(rattler_threshold) != rattler_threshold or rattler_threshold < 0:
        raise ValueError(f"rattler_threshold must be a non-negative integer, got {rattler_threshold!r}")
    i, j = c.i, c.j
    alive_c = np.ones(len(c), dtype=bool)
    rattler = np.zeros(n, dtype=bool)
    while True:
        counts = np.bincount(i[alive_c], minlength=n) + np.bincount(j[alive_c], minlength=n)
        new = (~rattler) & (counts < rattler_threshold)
        if not new.any():
            break
        rattler |= new
        alive_c &= ~(rattler[i] | rattler[j])
    nr = int(rattler.sum())
    nc = int(alive_c.sum())
    dof = 2 if shape == "disk" else 3
    rot = np.zeros(n, dtype=bool)
    if shape == "dimer":
        # monomer usage per particle among the surviving contacts
        used = np.zeros((n, 2), dtype=bool)
        used[i[alive_c], c.k_i[alive_c]] = True
        used[j[alive_c], c.k_j[alive_c]] = True
        rot = (~rattler) & (used.sum(axis=1) == 1)
    nu = int(rot.sum())
    nprime = n - nr
    z = 2.0 * nc / nprime if nprime > 0 else 0.0
    return {
        "n_contacts": nc, "n_rattlers": nr, "rattlers": rattler, "z": z, "dof": dof,
        "z_iso": 2.0 * dof, "n_contacts_iso": max(dof * nprime - 1 - nu, 0) if nprime > 0 else 0,
        "n_rotational_rattlers": nu, "rotational_rattlers": rot,
    }


def random_packing(shape, alpha, n, phi, seed, *, sizes=None, overlap_free=False, max_attempts=100000,
                   **kwargs) -> Packing:
    """Uniformly random positions and orientations at packing fraction ``phi``.

    Parameters
    ----------
    shape : {"ellipse", "dimer", "disk"}
    alpha : float
    n : int
        Number of particles; divisible by 3 unless ``sizes`` is given.
    phi : float
        Packing fraction in (0, 1); sets the box side.
    seed : int or numpy.random.Generator
        Fixes the configuration bit for bit.
    sizes : array_like, optional
        Minor axes; default the 2:1 mixture of b = 1 and b = 1.4.
    overlap_free : bool
        Random sequential addition instead of independent uniform placement:
        trial positions and orientations are uniform, but a trial that
        overlaps an earlier particle is redrawn (large particles are placed
        first). Needed for dimers: independent placement can put two dimers
        crossed on top of each other, an interpenetrating local minimum that
        no decompression removes (the overlap geometry is scale invariant).
    max_attempts : int
        Trials per particle before giving up (ValueError) with ``overlap_free``.
    **kwargs
        Passed to :class:`Packing` (newton_tol, skin, ...).
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    n = check_n(n, sizes_given=sizes is not None)
    phi = check_phi(phi)
    if sizes is None:
        sizes = bidisperse_sizes(n)
    else:
        sizes = as_array("sizes", sizes, (n,), positive=True)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    area = float(np.sum(particle_area(shape, alpha, sizes)))
    box = np.sqrt(area / phi)
    if overlap_free:
        positions, angles = _sequential_addition(shape, alpha, sizes, box, rng, max_attempts)
    else:
        positions = rng.uniform(0.0, box, size=(n, 2))
        angles = rng.uniform(0.0, np.pi, size=n) if shape != "disk" else np.zeros(n)
    return Packing(shape, alpha, positions, angles, sizes, box, 0.0, **kwargs)


def _overlaps_any(shape, alpha, x, th, b, pos, ang, sz, box):
    """Does a particle at (x, th, b) overlap any of (pos, ang, sz)? (strain 0)."""
    if pos.shape[0] == 0:
        return False
    d = minimum_image(x[None, :] - pos, box)
    a, aa = alpha * b, alpha * sz
    near = np.sum(d * d, axis=1) < (0.5 * (a + aa)) ** 2
    if not near.any():
        return False
    k = int(near.sum())
    ratios = squared_distance_ratios(shape, d[near], np.full(k, th), ang[near], np.full(k, a), np.full(k, b),
                                     aa[near], sz[near])
    return bool(np.any(ratios < 1.0))


def _sequential_addition(shape, alpha, sizes, box, rng, max_attempts):
    """Random sequential addition: uniform trial positions and orientations,
    each accepted only if it overlaps no particle placed before."""
    n = sizes.shape[0]
    order = np.argsort(-sizes, kind="stable")       # large particles first
    pos = np.zeros((n, 2))
    ang = np.zeros(n)
    placed = []
    for i in order:
        for _ in range(int(max_attempts)):
            x = rng.uniform(0.0, box, size=2)
            th = rng.uniform(0.0, np.pi) if shape != "disk" else 0.0
            idx = np.array(placed, dtype=int)
            if not _overlaps_any(shape, alpha, x, th, sizes[i], pos[idx], ang[idx], sizes[idx], box):
                break
        else:
            raise ValueError(f"phi too high for overlap-free random sequential addition: no place found for "
                             f"particle {i} in {max_attempts} attempts")
        pos[i], ang[i] = x, th
        placed.append(i)
    return pos, ang
