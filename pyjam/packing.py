"""The :class:`Packing` value type and random initial configurations.

A packing is N particles of one shape and aspect ratio in a square periodic
box of side ``box`` (origin at the lower-left corner; positions need not be
wrapped: any farther than one box length from it are wrapped into it,
Lees-Edwards aware, before the Fortran core sees them) under an accumulated
Lees-Edwards strain ``strain``. Sizes are FULL
minor axes ``b_i`` (monomer diameters for dimers); the major axis is
``a_i = alpha * b_i``. Units: length = minor axis of the small particles,
energy = eps.
"""
from __future__ import annotations

import copy
import dataclasses

import numpy as np

from . import shapes, space
from ._validate import (DeprecatedAlias, as_array, check_alpha, check_bool, check_finite_scalar, check_int,
                        check_n, check_phi, check_positive_scalar, check_seed, check_shape, renamed_keywords)
from .energy import DEFAULT_SKIN, EnergyModel, check_size
from .geometry import DEFAULT_PW_MAXIT, DEFAULT_PW_TOL, squared_distance_ratios
from .policy import generalized_force
from .results import CompressionResult, ContactStatistics, JamResult

__all__ = ["Packing", "Contacts", "random_packing", "bidisperse_sizes", "rescale_to", "affine_shear",
           "contact_network", "SMALL", "LARGE"]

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
        (the paper's Appendix D), present only when asked for.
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
    pw_tol, pw_maxit : optional
        Knobs of the Perram-Wertheim contact solve (ellipses; see
        :class:`pyjam.energy.EnergyModel`). Their former names ``newton_tol`` /
        ``newton_maxit`` are accepted with a DeprecationWarning.
    skin : float, optional
        Verlet-list skin.
    info : dict, optional
        Free-form metadata of the user's own (pyjam writes nothing there).
    jam_result : JamResult, optional
        The record of the jamming run that made this packing (set by :func:`pyjam.jam`).
    compression_result : CompressionResult, optional
        The record of the compression rung that made it (set by :func:`pyjam.compression_ladder`).
    """

    newton_tol = DeprecatedAlias("pw_tol")
    newton_maxit = DeprecatedAlias("pw_maxit")

    def __init__(self, shape, alpha, positions, angles, sizes, box, strain=0.0, *, pw_tol=None, pw_maxit=None,
                 skin=DEFAULT_SKIN, info=None, jam_result=None, compression_result=None, **deprecated):
        if deprecated:
            given = renamed_keywords("Packing", deprecated, {"pw_tol": pw_tol, "pw_maxit": pw_maxit})
            pw_tol, pw_maxit = given["pw_tol"], given["pw_maxit"]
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
        self.pw_tol = check_positive_scalar("pw_tol", DEFAULT_PW_TOL if pw_tol is None else pw_tol)
        self.pw_maxit = check_int("pw_maxit", DEFAULT_PW_MAXIT if pw_maxit is None else pw_maxit, minimum=1)
        self.skin = check_positive_scalar("skin", skin)
        if info is not None and not isinstance(info, dict):
            raise ValueError(f"info must be a dict, got {type(info).__name__}")
        self.info = dict(info) if info else {}
        self.jam_result = jam_result
        self.compression_result = compression_result
        self._model = None
        self._check_box(self._box)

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
        self._check_box(value)
        if self._model is not None:
            self._model.box = value
        self._box = value

    def _check_box(self, value):
        lmin = self.minimum_box_side
        if not value > lmin:
            raise ValueError(f"box = {value:.6g} is too small: it must exceed twice the largest "
                             f"particle length ({lmin:.6g}) for the minimum-image convention")

    @property
    def minimum_box_side(self) -> float:
        """Twice the longest particle length: the box side must exceed it."""
        return shapes.minimum_box_side(self.shape, self.alpha, self._sizes)

    @property
    def jam_result(self) -> JamResult | None:
        """The :class:`~pyjam.results.JamResult` of the run that made this packing, or None."""
        return self._jam_result

    @jam_result.setter
    def jam_result(self, value):
        if value is not None and not isinstance(value, JamResult):
            raise ValueError(f"jam_result must be a JamResult or None, got {type(value).__name__}")
        self._jam_result = value

    @property
    def compression_result(self) -> CompressionResult | None:
        """The :class:`~pyjam.results.CompressionResult` of the rung that made this packing, or None."""
        return self._compression_result

    @compression_result.setter
    def compression_result(self, value):
        if value is not None and not isinstance(value, CompressionResult):
            raise ValueError(f"compression_result must be a CompressionResult or None, got {type(value).__name__}")
        self._compression_result = value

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
        return shapes.dof(self.shape)

    def model(self) -> EnergyModel:
        """The :class:`~pyjam.energy.EnergyModel` (created on first use)."""
        if self._model is None:
            self._model = EnergyModel(self.shape, self.major_axes, self._sizes, self._box, self._strain,
                                      pw_tol=self.pw_tol, pw_maxit=self.pw_maxit,
                                      skin=self.skin)
        return self._model

    def coordinates(self, rot_len=None) -> np.ndarray:
        """Generalized coordinates q, shape (N, d_f): x, y (and rot_len * theta).

        Centres farther than one box length from the primary cell are wrapped
        into it (Lees-Edwards aware, :func:`pyjam.space.wrap_far_positions`);
        nearer ones, including every position inside the box, are returned bit
        for bit. The Fortran core therefore never sees coordinates far outside
        the box: this is the one place where positions enter the core.

        Raises ValueError if positions or angles were set to NaN / inf after
        construction (the attributes are plain arrays).
        """
        for name in ("positions", "angles"):
            kind = np.asarray(getattr(self, name)).dtype.kind
            if kind not in "iuf":
                raise ValueError(f"{name} must be a real array, got dtype kind {kind!r} (set after construction)")
        if not (np.all(np.isfinite(self.positions)) and np.all(np.isfinite(self.angles))):
            raise ValueError("positions or angles contain NaN or infinite values")
        n = self._sizes.shape[0]
        if self.positions.shape != (n, 2) or self.angles.shape != (n,):
            raise ValueError(f"positions must stay (N, 2) and angles (N,), got {self.positions.shape} "
                             f"and {self.angles.shape}")
        pos = space.wrap_far_positions(self.positions, self._box, self._strain)
        if not self.rotational:
            return pos
        rl = 1.0 if rot_len is None else rot_len
        return np.column_stack([pos, self.angles * rl])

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
        return float(np.sum(shapes.particle_area(self.shape, self.alpha, self._sizes)) / self._box**2)

    def rotation_lengths(self) -> np.ndarray:
        """Lengths l_i of the scaled rotational coordinate (:func:`pyjam.shapes.rotation_lengths`)."""
        return shapes.rotation_lengths(self.shape, self.alpha, self._sizes)

    # -- force balance -----------------------------------------------------------
    def max_generalized_force(self) -> float:
        """Largest generalized force ``max_i max(|F_i|, |tau_i| / l_i)`` (units eps / b).

        The quantity the minimizers' force rule tests (``l_i`` from
        :meth:`rotation_lengths`; disks: ``max_i |F_i|``). A packing relaxed by
        :func:`pyjam.minimize` with ``ftol`` has a value below ``ftol``.
        """
        g = self.gradient()
        if not self.rotational:
            return generalized_force(g[:, :2])[2]
        rl = self.rotation_lengths()
        return generalized_force(np.column_stack([g[:, :2], g[:, 2] / rl]), rl)[2]

    def mean_contact_force(self) -> float:
        """Mean magnitude of the contact forces ``|F_ij|`` (eps / b); 0 without contacts."""
        c = self.contacts()
        return float(np.mean(np.hypot(c.force[:, 0], c.force[:, 1]))) if len(c) else 0.0

    def is_force_balanced(self, rtol: float = 1e-3) -> bool:
        """Is the packing at force and torque balance (a relaxed state)?

        True when :meth:`max_generalized_force` is at most ``rtol`` times
        :meth:`mean_contact_force` (or exactly zero: a packing without
        overlaps). Measured ratios (N = 48, all shapes): about 1e-6 for
        :func:`pyjam.jam` output, 3e-10 after :func:`pyjam.compress`, 4-10 for
        an unrelaxed random configuration at phi = 0.9. Linear response
        (Hessian, shear modulus) is meaningful only at force balance.
        """
        rtol = check_positive_scalar("rtol", rtol)
        fmax = self.max_generalized_force()
        if fmax == 0.0:
            return True
        return fmax <= rtol * self.mean_contact_force()

    # -- transformations ------------------------------------------------------------
    def rescale_to(self, phi) -> Packing:
        """Affinely rescale box and centres (in place) so that the packing fraction is ``phi``.

        Equivalent to growing every particle at fixed aspect ratio by
        ``sqrt(phi / phi_old)`` and measuring lengths in the new units. ``phi``
        must lie in (0, 1) and leave the box larger than twice the longest
        particle; a refused value leaves the packing unchanged.
        """
        phi = check_phi(phi)
        s = space.rescale_factor(self.packing_fraction(), phi)
        new_box = self._box * s
        if not new_box > self.minimum_box_side:
            phi_max = self.packing_fraction() * (self._box / self.minimum_box_side) ** 2
            raise ValueError(f"phi = {phi:.6g} is too high for this packing: the box would be {new_box:.6g}, not "
                             f"above twice the longest particle ({self.minimum_box_side:.6g}); phi must stay "
                             f"below {phi_max:.6g} (use more particles)")
        self.positions = self.positions * s
        self.box = new_box
        return self

    def affine_shear(self, dgamma) -> Packing:
        """Apply one affine simple-shear step in place (the paper's Eqs. 2 and 3).

        ``x_i -> x_i + dgamma * y_i``, the Lees-Edwards strain ``gamma -> gamma +
        dgamma``, and every orientation follows the affine map of its axis,
        ``cot theta' = cot theta + dgamma`` (:func:`pyjam.space.shear_angles`).
        """
        dgamma = check_finite_scalar("dgamma", dgamma)
        self.positions = space.shear_positions(self.positions, dgamma)
        if self.rotational:
            self.angles = space.shear_angles(self.angles, dgamma)
        self.strain = self._strain + dgamma
        return self

    # -- contacts and their statistics --------------------------------------
    def contacts(self, points: bool = False) -> Contacts:
        """All overlapping pairs with forces; contact points only if ``points``."""
        m = self.model()
        rec = m.contacts(self.coordinates(), np.ones(self.n), points=points)
        return Contacts(**rec)

    def contact_statistics(self, rattler_threshold: int = 3) -> ContactStatistics:
        """Contact network after recursive rattler removal.

        Rattlers are particles with fewer than ``rattler_threshold`` contacts
        (each overlapping monomer pair of dimers counts), removed recursively
        with their contacts.

        Returns
        -------
        ContactStatistics
            ``n_contacts`` (N_c after removal), ``n_rattlers`` (N_r),
            ``rattlers`` (bool mask), ``z`` = 2 N_c / (N - N_r),
            ``dof`` (d_f), ``z_iso`` = 2 d_f, ``n_contacts_iso`` = d_f N' - 1 - N_u
            (the minimal count at positive pressure in a periodic box),
            ``n_rotational_rattlers`` N_u (dimers whose contacts all sit on one
            monomer; 0 for other shapes) and ``rotational_rattlers`` (mask).
            Item access (``stats["z"]``) works as for the former dict.
        """
        c = self.contacts()
        return contact_network(self.n, c, self.shape, rattler_threshold)

    def contact_number(self, rattler_threshold: int = 3):
        """(z, n_rattlers) with z = 2 N_c / (N - N_r) after recursive rattler removal."""
        s = self.contact_statistics(rattler_threshold)
        return s.z, s.n_rattlers

    # -- stress --------------------------------------------------------------
    def stress(self, kind: str = "virial") -> np.ndarray:
        r"""Stress tensor (2, 2), energy per area (eps / b^2); ``stress[0, 1]`` = Sigma_xy.

        ``kind="virial"``: :math:`\Sigma_{\alpha\beta} = -\frac{1}{2L^2}\sum_{\rm pairs}
        (F_{ij,\alpha} r_{ij,\beta} + F_{ij,\beta} r_{ij,\alpha})`, F_ij the force on i
        from j; positive Sigma_xy resists positive strain, compression gives a
        negative trace (pressure = -trace / 2).
        ``kind="love"``: the same with the branch vectors replaced by the vectors
        to the effective contact point (the paper's Eq. 21 and Appendix D):
        :math:`\frac{1}{2L^2}\sum_{i,j}(F_{ij,\alpha} p_{ij,\beta} + F_{ij,\beta} p_{ij,\alpha})`.
        Because both particles of a contact use the same point, p_ij - p_ji = -r_ij,
        and the two forms agree to rounding for every shape (tests check it).
        ``kind="monomer_virial"`` (dimers only): the virial summed over monomer
        pairs with the monomer-centre separations as branch vectors
        (:func:`pyjam.measure.monomer_virial_stress`). It leaves out the stress
        carried by the rigid bond inside each dimer, so it is not the stress of
        the packing; it is most likely what the paper plotted as "virial" in
        its Fig. 13 (docs/shear.md).
        """
        if kind == "monomer_virial":
            if self.shape != "dimer":
                raise ValueError(f"kind='monomer_virial' is defined for dimers only, got shape={self.shape!r}")
            from .measure import monomer_virial_stress
            return monomer_virial_stress(self)
        if kind == "virial":
            c = self.contacts(points=False)
            t = -np.einsum("ka,kb->ab", c.force, c.rij)
        elif kind == "love":
            c = self.contacts(points=True)
            assert c.p_i is not None and c.p_j is not None   # points=True fills them
            t = np.einsum("ka,kb->ab", c.force, c.p_i) - np.einsum("ka,kb->ab", c.force, c.p_j)
        else:
            raise ValueError(f"kind must be 'virial', 'love' or 'monomer_virial', got {kind!r}")
        t /= self._box**2
        return 0.5 * (t + t.T)

    def pressure(self) -> float:
        """Pressure -trace(Sigma)/2 (positive for a compressed packing), eps / b^2."""
        return float(-0.5 * np.trace(self.stress()))

    def nematic_order(self) -> float:
        """``S = |mean exp(2 i theta)|`` (0 for isotropic, 1 for aligned; 0 for disks)."""
        if not self.rotational:
            return 0.0
        return float(np.abs(np.mean(np.exp(2j * self.angles))))

    # -- misc ------------------------------------------------------------------
    def copy(self) -> Packing:
        """Deep copy (shares no arrays and no workspace; the frozen result records are shared)."""
        p = Packing(self.shape, self.alpha, self.positions.copy(), self.angles.copy(), self._sizes.copy(),
                    self._box, self._strain, pw_tol=self.pw_tol, pw_maxit=self.pw_maxit,
                    skin=self.skin, info=copy.deepcopy(self.info), jam_result=self._jam_result,
                    compression_result=self._compression_result)
        return p

    def subset(self, keep) -> Packing:
        """The packing restricted to particles ``keep`` (indices or a mask; same box and strain).

        Metadata (``info`` and the result records) is not carried over.
        """
        keep = np.arange(self.n)[np.asarray(keep)]
        return Packing(self.shape, self.alpha, self.positions[keep], self.angles[keep], self._sizes[keep],
                       self._box, self._strain, pw_tol=self.pw_tol, pw_maxit=self.pw_maxit,
                       skin=self.skin)

    def wrapped_positions(self) -> np.ndarray:
        """Positions mapped into the primary box [0, L)^2 (Lees-Edwards aware; :func:`pyjam.space.wrap_positions`)."""
        return space.wrap_positions(self.positions, self._box, self._strain)

    def __getstate__(self):
        d = self.__dict__.copy()
        d["_model"] = None
        return d

    def __repr__(self):
        return (f"Packing(shape={self.shape!r}, alpha={self.alpha!r}, n={self.n}, box={self._box:.6g}, "
                f"strain={self._strain!r}, phi={self.packing_fraction():.6f})")


def contact_network(n: int, c: Contacts, shape: str, rattler_threshold: int = 3) -> ContactStatistics:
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
    dof = shapes.dof(shape)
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
    return ContactStatistics(
        n=int(n), rattler_threshold=int(rattler_threshold), n_contacts=nc, n_rattlers=nr, rattlers=rattler,
        z=z, dof=dof, z_iso=2.0 * dof, n_contacts_iso=max(dof * nprime - 1 - nu, 0) if nprime > 0 else 0,
        n_rotational_rattlers=nu, rotational_rattlers=rot)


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
        A non-negative integer (or a Generator, which is consumed); fixes the
        configuration bit for bit.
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
        Passed to :class:`Packing` (pw_tol, skin, ...).
    """
    shape = check_shape(shape)
    alpha = check_alpha(shape, alpha)
    n = check_n(n, sizes_given=sizes is not None)
    check_size(shape, n)   # before anything of size n is allocated (n = 3e9 fails here, at once)
    phi = check_phi(phi)
    seed = check_seed(seed)
    overlap_free = check_bool("overlap_free", overlap_free)
    max_attempts = check_int("max_attempts", max_attempts, minimum=1)
    if sizes is None:
        sizes = bidisperse_sizes(n)
    else:
        sizes = as_array("sizes", sizes, (n,), positive=True)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    area = float(np.sum(shapes.particle_area(shape, alpha, sizes)))
    box = np.sqrt(area / phi)
    lmin = shapes.minimum_box_side(shape, alpha, sizes)
    if not box > lmin:
        raise ValueError(f"n = {n} particles at phi = {phi:g} give a box of side {box:.6g}, not above twice the "
                         f"longest particle ({lmin:.6g}) as the minimum image needs: use more particles or a "
                         "lower phi")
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
    d = space.minimum_image(x[None, :] - pos, box)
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


def rescale_to(packing, phi):
    """Rescale ``packing`` in place to packing fraction ``phi``; see :meth:`Packing.rescale_to`."""
    return packing.rescale_to(phi)


def affine_shear(packing, dgamma):
    """Apply one affine simple-shear step to ``packing`` in place; see :meth:`Packing.affine_shear`."""
    return packing.affine_shear(dgamma)
