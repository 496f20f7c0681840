r"""The measurements of the paper's Section 4 on sheared packings, as array-level functions.

Everything here takes plain arrays (a stress-strain curve, a contact list, the
orientations) and returns numbers or small result records, so that the same
definitions serve a single :class:`~pyjam.shear.ShearRun`, an ensemble
store, or synthetic test curves. ``docs/shear.md`` states every definition
with its parameters; the docstrings below are the reference.

Stress (units eps / b^2, ``Sigma_xy > 0`` resists positive strain)
    :func:`virial_stress` (Eq. 20, branch vectors between particle centres),
    :func:`love_stress` (Eq. 21, vectors to the effective contact point of
    Appendix D) and, for dimers, :func:`monomer_virial_stress` (branch vectors
    between *monomer* centres, which ignores the rigid-body constraint; most
    likely the paper's "virial" of Fig. 13),
    :func:`pressure` of a stress tensor, and :func:`mirrored_love_stress`
    (dimers: the Love sum with Appendix D's printed offset ``d (cos theta, -sin theta)``,
    whose xy part equals the monomer-pair sum at force and torque balance).
Contacts and order
    :func:`contact_codes`, :func:`contact_reference` and :func:`contact_changes`
    (f_r per particle pair and per monomer pair; :func:`changed_fraction`),
    :func:`nematic_order` of angles and :func:`packing_nematic_order` (NaN for disks).
Stress-strain curves
    :func:`yield_stress` (plateau window + batch-means error),
    :func:`combine_runs`, :func:`scaled_curve`, :func:`secant_modulus`
    (G_int), :func:`plastic_plateau` (gamma_p), :func:`stress_drops`.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "virial_stress", "love_stress", "pressure", "monomer_offsets", "monomer_virial_stress",
    "monomer_virial_from_contacts", "bond_tension_stress", "mirrored_love_stress", "contact_codes",
    "contact_reference", "contact_changes", "changed_fraction", "nematic_order", "packing_nematic_order", "is_jammed",
    "YieldStress", "yield_stress", "combine_runs", "scaled_curve", "secant_modulus",
    "PlasticPlateau", "plastic_plateau", "StressDrops", "stress_drops", "batch_means_error",
]


def _sym(t):
    return 0.5 * (t + t.T)


# -- stress ---------------------------------------------------------------------------------------

def virial_stress(force, rij, box) -> np.ndarray:
    r"""Virial stress tensor (Eq. 20), shape (2, 2).

    .. math:: \Sigma^V_{\alpha\beta} = -\frac{1}{2L^2}\sum_c
              (F_{c,\alpha} r_{c,\beta} + F_{c,\beta} r_{c,\alpha})

    over contacts c (for dimers: overlapping monomer pairs), ``F_c`` the force
    on particle i from j and ``r_c = r_i - r_j`` the minimum-image separation
    of the particle CENTRES. At force and torque balance this is the stress of
    a rigid-particle packing (``Sigma_xy = L^-2 dV/dgamma``).
    """
    force = np.asarray(force, dtype=float).reshape(-1, 2)
    rij = np.asarray(rij, dtype=float).reshape(-1, 2)
    return _sym(-np.einsum("ka,kb->ab", force, rij) / float(box) ** 2)


def love_stress(force, p_i, p_j, box) -> np.ndarray:
    r"""Love stress tensor (Eq. 21), shape (2, 2).

    .. math:: \Sigma^L_{\alpha\beta} = \frac{1}{2L^2}\sum_{i \ne j}
              (F_{ij,\alpha} p_{ij,\beta} + F_{ij,\beta} p_{ij,\alpha})

    with ``p_ij`` the vector from the centre of i to the contact point; each
    contact enters twice (``F_ji = -F_ij``), i.e. with ``p_i - p_j``. pyjam's
    contact point is one point shared by both particles (Appendix D's
    ``p'_ij = p_ij r_ij / sigma_ij`` for ellipses, the point dividing the
    monomer separation in the ratio of the diameters for disks and dimers),
    so ``p_i - p_j = -r_ij`` and this equals :func:`virial_stress`.
    """
    force = np.asarray(force, dtype=float).reshape(-1, 2)
    d = np.asarray(p_i, dtype=float).reshape(-1, 2) - np.asarray(p_j, dtype=float).reshape(-1, 2)
    return _sym(np.einsum("ka,kb->ab", force, d) / float(box) ** 2)


def pressure(stress) -> float:
    """Pressure ``-trace(Sigma) / 2`` of a (2, 2) stress tensor (positive for a compressed packing), eps / b^2."""
    return float(-0.5 * np.trace(np.asarray(stress, dtype=float)))


def monomer_offsets(angles, k, d) -> np.ndarray:
    """Vectors from dimer centres to monomer ``k`` (0: ``+d u``, 1: ``-d u``), shape (M, 2).

    ``u = (cos theta, sin theta)`` (counter-clockwise angle), ``d = b (alpha - 1) / 2``.
    """
    angles = np.asarray(angles, dtype=float)
    sign = np.where(np.asarray(k) == 0, 1.0, -1.0) * np.asarray(d, dtype=float)
    return np.column_stack([sign * np.cos(angles), sign * np.sin(angles)])


def monomer_virial_from_contacts(force, rij, offset_i, offset_j, box) -> np.ndarray:
    r"""Virial over monomer pairs: Eq. 20 with the MONOMER separations ``r_c + o_i - o_j``.

    ``offset_i``, ``offset_j``: monomer offsets (:func:`monomer_offsets`) of the
    two monomers of each contact. The excess over the (correct) centre virial is
    exactly

    .. math:: \Sigma^{M} - \Sigma^{V} = -\frac{1}{L^2}\,{\rm sym}\sum_c F_c \otimes (o_{i,c} - o_{j,c}),

    which at force and torque balance is :func:`bond_tension_stress`.
    """
    m = np.asarray(rij, dtype=float) + np.asarray(offset_i, dtype=float) - np.asarray(offset_j, dtype=float)
    return virial_stress(force, m, box)


def monomer_virial_stress(packing, contacts=None) -> np.ndarray:
    """Monomer-pair virial stress tensor (2, 2) of a dimer packing.

    The paper's Eq. 20 summed over overlapping monomer pairs with the
    monomer-centre separations as branch vectors. It ignores that the two
    monomers of a dimer are rigidly bound: the constraint force inside each
    dimer carries stress that this sum leaves out (see
    :func:`bond_tension_stress`). Not the stress of the packing; kept because
    it is most likely what the paper plotted as "virial" in Fig. 13.

    Parameters
    ----------
    packing : Packing
        ``shape == "dimer"``.
    contacts : Contacts, optional
        ``packing.contacts()`` if already computed.
    """
    if packing.shape != "dimer":
        raise ValueError(f"packing must be of dimers for the monomer-pair virial, got shape={packing.shape!r}")
    c = packing.contacts() if contacts is None else contacts
    d = 0.5 * (packing.major_axes - np.asarray(packing.sizes))
    oi = monomer_offsets(packing.angles[c.i], c.k_i, d[c.i])
    oj = monomer_offsets(packing.angles[c.j], c.k_j, d[c.j])
    return monomer_virial_from_contacts(c.force, c.rij, oi, oj, packing.box)


def bond_tension_stress(packing, contacts=None) -> np.ndarray:
    r"""Stress of the rigid intra-dimer bonds that the monomer-pair virial omits, (2, 2).

    With ``F_i^(0)`` the total contact force on monomer 0 (at ``+d_i u_i``) of
    dimer i, force balance gives ``F_i^(1) = -F_i^(0)`` and torque balance
    ``F_i^(0) || u_i``, so

    .. math:: \Sigma^{M} - \Sigma^{V} = -\frac{2}{L^2}\sum_i d_i\,(F^{(0)}_i\cdot u_i)\;u_i \otimes u_i.

    ``F^(0) . u > 0``: the contacts push the two monomers apart (the bond is
    under tension); ``< 0``: they squeeze it along its axis. Equal to
    ``monomer_virial_stress - virial`` only at force and torque balance.
    """
    if packing.shape != "dimer":
        raise ValueError(f"packing must be of dimers, got shape={packing.shape!r}")
    c = packing.contacts() if contacts is None else contacts
    f0 = np.zeros((packing.n, 2))
    # force on i is +F on its monomer k_i; on j it is -F on monomer k_j
    np.add.at(f0, c.i[c.k_i == 0], c.force[c.k_i == 0])
    np.add.at(f0, c.j[c.k_j == 0], -c.force[c.k_j == 0])
    u = np.column_stack([np.cos(packing.angles), np.sin(packing.angles)])
    d = 0.5 * (packing.major_axes - np.asarray(packing.sizes))
    t = np.sum(f0 * u, axis=1)
    return -2.0 * np.einsum("i,ia,ib->ab", d * t, u, u) / packing.box ** 2


def mirrored_love_stress(packing, contacts=None) -> np.ndarray:
    r"""Love sum of a dimer packing with Appendix D's printed monomer offset ``d (cos theta, -sin theta)``, (2, 2).

    The Love form (Eq. 21, :func:`love_stress`) with the vector from the centre of dimer i
    to the contact point of monomer k built from the MIRRORED offset
    ``o~ = s_k d_i (cos theta_i, -sin theta_i)`` (``s_0 = +1``, ``s_1 = -1``; the true offset
    is ``o = s_k d_i (cos theta_i, sin theta_i)``, :func:`monomer_offsets`): ``p~_i = o~_i - lambda_i m_c``,
    ``m_c = r_c + o_i - o_j`` the monomer separation, ``lambda_i = b_i / (b_i + b_j)``. Then

    .. math:: \Sigma^{\tilde L} = \Sigma^{M} + \frac{1}{L^2}\,{\rm sym}\sum_c F_c \otimes
              (\tilde o_{i,c} - \tilde o_{j,c}),

    and at force and torque balance the sum is ``sum_i 2 d_i f_i u_i (x) u~_i`` (``F_i^(0) = f_i u_i``,
    :func:`bond_tension_stress`), whose symmetric xy part vanishes (``u_x u~_y + u_y u~_x = 0``): the
    xy component equals the monomer-pair sum :func:`monomer_virial_stress` exactly there (the
    diagonal ones do not). Derivation: docs/shear.md. Not the stress of the packing: one
    reading of the paper's Fig. 13 "virial".
    """
    if packing.shape != "dimer":
        raise ValueError(f"packing must be of dimers for the mirrored Love sum, got shape={packing.shape!r}")
    c = packing.contacts() if contacts is None else contacts
    d = 0.5 * (packing.major_axes - np.asarray(packing.sizes))
    th = np.asarray(packing.angles, dtype=float)
    oi = monomer_offsets(th[c.i], c.k_i, d[c.i])
    oj = monomer_offsets(th[c.j], c.k_j, d[c.j])
    mi = monomer_offsets(-th[c.i], c.k_i, d[c.i])          # (cos, -sin): the offset mirrored about x
    mj = monomer_offsets(-th[c.j], c.k_j, d[c.j])
    m = np.asarray(c.rij, dtype=float) + oi - oj
    b = np.asarray(packing.sizes, dtype=float)
    lam_i = (b[c.i] / (b[c.i] + b[c.j]))[:, None]
    return love_stress(c.force, mi - lam_i * m, mj + (1.0 - lam_i) * m, packing.box)


# -- contacts, order -------------------------------------------------------------------------------

def contact_codes(i, j, n, k_i=None, k_j=None) -> np.ndarray:
    """Sorted unique integer codes of contacts: per particle pair, or per monomer pair if ``k_i, k_j``.

    A particle-pair code is ``i n + j`` (``i < j``); a monomer-pair code is
    ``4 (i n + j) + 2 k_i + k_j``. Several monomer contacts of one dimer pair
    give one particle-pair code.
    """
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    code = lo * int(n) + hi
    if k_i is not None:
        ki = np.asarray(k_i, dtype=np.int64)
        kj = np.asarray(k_j, dtype=np.int64)
        if np.any((ki < 0) | (ki > 1) | (kj < 0) | (kj > 1)):
            raise ValueError("k_i and k_j must be monomer indices 0 or 1 (dimers only)")
        swap = i > j
        a = np.where(swap, kj, ki)
        b = np.where(swap, ki, kj)
        code = 4 * code + 2 * a + b
    return np.unique(code)


def changed_fraction(codes0, codes) -> float:
    """f_r: the fraction of the contacts ``codes`` (at strain gamma) absent from ``codes0`` (gamma = 0).

    ``|C(gamma) \\ C(0)| / |C(gamma)|`` over unique contact codes
    (:func:`contact_codes`). NaN when there is no contact at gamma: the fraction
    of an empty set is undefined, and a 0 would read as "no contact changed"
    and pull ensemble means of f_r toward 0 with every state that lost its
    network (the averages of :func:`pyjam.figures.mean_curve` skip NaN).
    """
    codes = np.asarray(codes)
    if codes.size == 0:
        return float("nan")
    return float(np.count_nonzero(~np.isin(codes, codes0)) / codes.size)


def contact_reference(contacts, n) -> tuple:
    """The contact sets f_r compares with: ``(particle-pair codes, monomer-pair codes)`` (:func:`contact_codes`).

    ``contacts``: anything with integer arrays ``i``, ``j``, ``k_i``, ``k_j`` (a
    :class:`pyjam.packing.Contacts`; ``k = -1`` marks a particle without monomers). For
    ellipses and disks the monomer pair IS the particle pair: the second entry is the first.
    """
    pairs = contact_codes(contacts.i, contacts.j, n)
    k_i, k_j = np.asarray(contacts.k_i), np.asarray(contacts.k_j)
    if np.all(k_i < 0) and np.all(k_j < 0):          # no monomers (or no contact)
        return pairs, pairs
    return pairs, contact_codes(contacts.i, contacts.j, n, k_i, k_j)


def contact_changes(reference, contacts, n) -> tuple:
    """``(f_r, f_r_monomer)``: :func:`changed_fraction` of the contacts against ``reference``.

    ``reference``: :func:`contact_reference` of the state at gamma = 0; ``contacts`` those at
    gamma. f_r counts particle pairs (several monomer contacts of one dimer pair are one), f_r_monomer
    monomer pairs (for ellipses and disks the same number). Both NaN when there is no contact.
    """
    now = contact_reference(contacts, n)
    f_r = changed_fraction(reference[0], now[0])
    if now[1] is now[0] and reference[1] is reference[0]:          # no monomers: one count
        return f_r, f_r
    return f_r, changed_fraction(reference[1], now[1])


def packing_nematic_order(packing) -> tuple:
    """``(S, theta_0)`` of a packing (:func:`nematic_order` of its angles); ``(nan, nan)`` for disks.

    A disk has no orientation (its angle is a dummy 0), so neither S nor the director
    is defined: NaN, not 0 (0 would read as "isotropic", 1 as "aligned"). ``packing``:
    anything with ``rotational`` (bool) and ``angles``.
    """
    if not packing.rotational:
        return float("nan"), float("nan")
    return nematic_order(packing.angles)


def nematic_order(angles):
    """Nematic order ``S = <cos 2 (theta - theta_0)>`` and the director ``theta_0``.

    ``theta_0`` is the mean orientation of the head-tail symmetric axes,
    ``theta_0 = arg(<exp 2 i theta>) / 2``, which maximises the average; then
    ``S = |<exp 2 i theta>|`` (0: isotropic, 1: aligned). Returns ``(S, theta_0)``
    with ``theta_0`` in (-pi/2, pi/2].
    """
    th = np.asarray(angles, dtype=float)
    if th.size == 0:
        raise ValueError("angles must not be empty")
    m = np.mean(np.exp(2j * th))
    return float(np.abs(m)), float(0.5 * np.angle(m))


def is_jammed(n_contacts, pressure, p_min) -> bool:
    """Jammed: a contact network survives rattler removal and the pressure exceeds ``p_min``.

    ``p_min`` separates a positive pressure from the residual of a relaxation
    stopped at force tolerance ``ftol`` (an unjammed state keeps overlaps of
    order ``ftol b^2`` and a pressure of a few ``ftol``).
    """
    return bool(int(n_contacts) > 0 and float(pressure) > float(p_min))


# -- stress-strain curves ---------------------------------------------------------------------------

def batch_means_error(x, n_blocks=8):
    """Mean and standard error of correlated data by batch means.

    ``x`` (in order) is split into ``n_blocks`` contiguous blocks of nearly
    equal size; the error is ``std(block means, ddof=1) / sqrt(n_blocks)``.
    Valid when a block is much longer than the correlation length of ``x``.
    Returns ``(mean, stderr, block_means)``.
    """
    x = np.asarray(x, dtype=float)
    n_blocks = int(n_blocks)
    if n_blocks < 2:
        raise ValueError(f"n_blocks must be >= 2, got {n_blocks}")
    if x.size < n_blocks:
        raise ValueError(f"need at least n_blocks = {n_blocks} points, got {x.size}")
    blocks = np.array([b.mean() for b in np.array_split(x, n_blocks)])
    return float(x.mean()), float(blocks.std(ddof=1) / math.sqrt(n_blocks)), blocks


@dataclasses.dataclass
class YieldStress:
    """Plateau estimate of the yield stress of one stress-strain curve (see :func:`yield_stress`).

    Attributes
    ----------
    value, stderr : float
        Mean stress over the jammed points of the window and its batch-means error (eps / b^2).
    window : tuple of float
        ``(gamma_lo, gamma_hi)`` of the window.
    fraction : float
        Fraction of the strain range the window covers.
    n_points : int
        Jammed points used.
    n_unjammed : int
        Points of the window left out because they were not jammed.
    trend, trend_stderr : float
        Slope of the block means against strain in the window (eps / b^2 per unit strain) and its error.
    plateau : bool
        True if the trend is not significant (``|trend| <= z trend_stderr``); False means the
        stress still trends in the window: the run is too short for Sigma^y.
    message : str
        Empty for an estimate. A curve with too few jammed points in its last part (a run near
        jamming that is unjammed most of the time, or a short run) has no plateau estimate:
        ``value``, ``stderr``, ``trend`` and ``trend_stderr`` are NaN, ``plateau`` False, and
        ``message`` says how many points there were and how many are needed.
    """
    value: float
    stderr: float
    window: tuple
    fraction: float
    n_points: int
    n_unjammed: int
    trend: float
    trend_stderr: float
    plateau: bool
    message: str = ""

    @property
    def defined(self) -> bool:
        """The curve has a plateau estimate (``message`` is empty, ``value`` finite)."""
        return not self.message


def _trend(block_gamma, block_means):
    k = block_means.size
    x = block_gamma - block_gamma.mean()
    sxx = float(np.sum(x * x))
    if sxx == 0.0 or k < 3:
        return 0.0, float("inf")
    slope = float(np.sum(x * (block_means - block_means.mean())) / sxx)
    resid = block_means - block_means.mean() - slope * x
    s2 = float(np.sum(resid * resid) / (k - 2))
    return slope, math.sqrt(s2 / sxx)


def _mser_start(y, lo, hi):
    """Index d in [lo, hi] minimising the marginal standard error sum_{k>=d} (y_k - mean_d)^2 / (m - d)^2."""
    m = y.size
    best, arg = np.inf, lo
    # suffix sums give every candidate in O(m)
    c1 = np.cumsum(y[::-1])[::-1]
    c2 = np.cumsum((y * y)[::-1])[::-1]
    for d in range(lo, hi + 1):
        cnt = m - d
        ss = c2[d] - c1[d] * c1[d] / cnt
        v = ss / (cnt * cnt)
        if v < best:
            best, arg = v, d
    return arg


def yield_stress(gamma, sigma, jammed=None, *, max_fraction=0.5, min_fraction=0.25, batch=5, n_blocks=8, z=2.0):
    r"""Yield stress ``Sigma^y = Sigma_xy(gamma -> infinity)`` of one curve: plateau mean and error.

    Window rule (where the stress has stopped trending). The window ends at
    the end of the run and starts between ``max_fraction`` and
    ``min_fraction`` of the strain range before it (the last half to the
    last quarter by default). Within that range its start is the truncation
    point of the MSER rule (White 1997, "marginal standard error rule", on
    means of ``batch`` consecutive jammed points): the start ``d`` that
    minimises ``sum_{k >= d} (y_k - mean_d)^2 / (m - d)^2``, which cuts off a
    remaining transient (a rise still going on at the window's start) and
    keeps as much plateau as possible otherwise.

    Estimate: the mean of the window's jammed points; error: batch means
    over ``n_blocks`` contiguous blocks (:func:`batch_means_error`), valid
    when a block (62 steps for 1000 steps at the defaults) is much longer
    than the correlation length of the stress (the strain between stress
    drops, 10-50 steps in the paper's runs). Trend check: a straight line
    through the block means against their mean strain; ``plateau = False``
    when its slope is significant, ``|slope| > z * stderr(slope)`` (the run
    is too short for Sigma^y). Average over independent runs with
    :func:`combine_runs`.

    Unjammed points (``jammed`` False: no contact network or zero pressure)
    are left out of the mean, the blocks, the truncation and the trend, and
    counted in ``n_unjammed``. With fewer than ``max(2 n_blocks, 3 batch)``
    jammed points in the last ``max_fraction`` of the run there is no estimate:
    the result has ``value = NaN`` and a ``message`` saying so (``defined`` False),
    which :func:`combine_runs` skips; bad input raises ValueError.
    """
    gamma = np.asarray(gamma, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    if gamma.shape != sigma.shape or gamma.ndim != 1:
        raise ValueError(f"gamma and sigma must be 1-D of equal length, got {gamma.shape} and {sigma.shape}")
    ok = np.ones(gamma.shape, dtype=bool) if jammed is None else np.asarray(jammed, dtype=bool)
    if ok.shape != gamma.shape:
        raise ValueError(f"jammed must have the shape of gamma {gamma.shape}, got {ok.shape}")
    if not 0 < min_fraction <= max_fraction <= 1:
        raise ValueError(f"need 0 < min_fraction <= max_fraction <= 1, got {min_fraction!r}, {max_fraction!r}")
    batch, n_blocks = int(batch), int(n_blocks)
    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    g0, g1 = float(gamma.min()), float(gamma.max())
    span = g1 - g0
    outer = gamma >= g1 - max_fraction * span
    use = outer & ok & np.isfinite(sigma)
    idx = np.flatnonzero(use)
    if idx.size < max(2 * n_blocks, 3 * batch):
        n_out = int(np.count_nonzero(outer & ~ok))
        nan = float("nan")
        return YieldStress(nan, nan, (float(g1 - max_fraction * span), g1), float(max_fraction), int(idx.size),
                           n_out, nan, nan, False,
                           f"too few jammed points for a plateau estimate: {idx.size} in the last {max_fraction:g} "
                           f"of the run (need >= {max(2 * n_blocks, 3 * batch)}; {n_out} unjammed there)")
    # batches aligned with the end of the run
    m = idx.size // batch
    first = idx.size - m * batch
    y = sigma[idx[first:]].reshape(m, batch).mean(axis=1)
    gb = gamma[idx[first:]].reshape(m, batch)[:, 0]
    latest = g1 - min_fraction * span
    hi = int(np.searchsorted(gb, latest, side="right")) - 1
    hi = min(max(hi, 0), m - max(2, -(-2 * n_blocks // batch)))
    d = _mser_start(y, 0, max(hi, 0))
    start = first + d * batch if d > 0 else 0
    sel = idx[start:]
    lo = float(gamma[sel[0]]) if d > 0 else float(g1 - max_fraction * span)
    mean, err, blocks = batch_means_error(sigma[sel], n_blocks)
    bg = np.array([b.mean() for b in np.array_split(gamma[sel], n_blocks)])
    slope, slope_err = _trend(bg, blocks)
    win = outer & (gamma >= lo)
    return YieldStress(mean, err, (lo, g1), (g1 - lo) / span if span > 0 else 1.0, int(sel.size),
                       int(np.count_nonzero(win & ~ok)), slope, slope_err, bool(abs(slope) <= z * slope_err))


def combine_runs(values):
    """Ensemble mean and standard error over independent runs: ``(mean, std(ddof=1)/sqrt(n), n)``.

    ``values``: per-run numbers (e.g. ``YieldStress.value``); NaNs are skipped.
    With one run the error is NaN.
    """
    v = np.asarray([float(getattr(x, "value", x)) for x in values], dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan"), 0
    err = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else float("nan")
    return float(v.mean()), err, int(v.size)


def scaled_curve(gamma, sigma, modulus, sigma_y):
    """The paper's Fig. 8 axes: ``(gamma G / Sigma^y, Sigma_xy / Sigma^y)``."""
    sigma_y = float(sigma_y)
    if not np.isfinite(sigma_y) or sigma_y == 0:
        raise ValueError(f"sigma_y must be finite and nonzero, got {sigma_y!r}")
    return np.asarray(gamma, dtype=float) * float(modulus) / sigma_y, np.asarray(sigma, dtype=float) / sigma_y


def secant_modulus(gamma, sigma, sigma_y):
    r"""G_int: the mean slope of the stress-strain curve from its start up to the yield stress.

    ``gamma_y`` is the first strain at which ``sigma`` reaches ``sigma_y``
    (linear interpolation between the two steps around the crossing), and

    .. math:: G_{\rm int} = \frac{\Sigma^y - \Sigma_{xy}(\gamma_0)}{\gamma_y - \gamma_0},

    the average of ``dSigma/dgamma`` over ``Sigma_xy < Sigma^y``. On the scaled
    curve of Fig. 8, ``G_int / G`` is the mean slope between the origin and
    the first point where ``Sigma / Sigma^y = 1`` (exactly so when the
    residual stress ``Sigma_xy(gamma_0)`` is zero). Use it on ensemble-mean
    curves (a noisy single curve crosses early). Returns ``(G_int, gamma_y)``;
    ``(nan, nan)`` if the curve never reaches ``sigma_y`` or starts at or above it.
    """
    gamma = np.asarray(gamma, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    above = np.flatnonzero(sigma >= sigma_y)
    if above.size == 0 or not np.isfinite(sigma_y):
        return float("nan"), float("nan")
    k = int(above[0])
    if k == 0:                      # starts at or above sigma_y: no loading branch
        return float("nan"), float("nan")
    s0, s1 = sigma[k - 1], sigma[k]
    gy = gamma[k - 1] + (sigma_y - s0) / (s1 - s0) * (gamma[k] - gamma[k - 1])
    return float((sigma_y - sigma[0]) / (gy - gamma[0])), float(gy)


@dataclasses.dataclass
class PlasticPlateau:
    """Three-piece fit of a stress-strain curve (see :func:`plastic_plateau`).

    Attributes
    ----------
    gamma_p : float
        End of the plastic plateau (second breakpoint); NaN when ``plateau`` is False.
    gamma_e : float
        End of the linear (elastic) rise (first breakpoint).
    breakpoints : tuple of float
        ``(gamma_e, gamma_p)`` of the best fit, also when it is not a plateau.
    slopes : tuple of float
        Slopes of the three pieces (eps / b^2 per unit strain).
    sigma_plateau : float
        Fitted stress at gamma_e.
    fit_end : float
        Upper end of the fitted range (the first strain at which the curve reaches ``sigma_y``).
    plateau : bool
        ``slopes[1] < flat * min(slopes[0], slopes[2])``: the middle piece is flat next to both.
    rms : float
        Root-mean-square residual of the fit.
    """
    gamma_p: float
    gamma_e: float
    breakpoints: tuple
    slopes: tuple
    sigma_plateau: float
    fit_end: float
    plateau: bool
    rms: float


def plastic_plateau(gamma, sigma, sigma_y=None, *, flat=0.2, n_candidates=120, min_piece=3):
    r"""gamma_p, the end of the plastic plateau (dimers at phi - phi_J = 1e-3, the paper's Fig. 9b).

    Operational definition: over ``gamma_0 <= gamma <= gamma_y`` (``gamma_y``
    the first strain at which the curve reaches ``sigma_y``; the whole curve
    if ``sigma_y`` is None) the curve is fitted by least squares with a
    continuous function of three straight pieces with breakpoints
    ``gamma_e < gamma_p`` (searched over ``n_candidates`` strains each, every
    piece spanning at least ``min_piece`` points):

    .. math:: \Sigma(\gamma) \approx c + s_1 \gamma + (s_2 - s_1)(\gamma - \gamma_e)_+
              + (s_3 - s_2)(\gamma - \gamma_p)_+ .

    The curve has a plastic plateau when the middle slope is small next to
    both others, ``s_2 < flat * min(s_1, s_3)``; then ``gamma_p`` is the
    second breakpoint (the strain where the stress starts its second rise
    toward the yield stress) and ``gamma_e`` the end of the linear response.
    Apply to ensemble-mean curves of jammed states.
    """
    gamma = np.asarray(gamma, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    if gamma.shape != sigma.shape or gamma.ndim != 1:
        raise ValueError(f"gamma and sigma must be 1-D of equal length, got {gamma.shape} and {sigma.shape}")
    keep = np.isfinite(sigma)
    gamma, sigma = gamma[keep], sigma[keep]
    end = gamma.size
    if sigma_y is not None:
        above = np.flatnonzero(sigma >= sigma_y)
        if above.size:
            end = int(above[0]) + 1
    g, s = gamma[:end], sigma[:end]
    m = int(min_piece)
    if g.size < 3 * m + 1:
        raise ValueError(f"too few points for a three-piece fit: {g.size} (need >= {3 * m + 1})")
    cand = np.unique(np.linspace(m, g.size - 1 - m, int(n_candidates)).round().astype(int))
    best = (np.inf, None, None, None)
    base = np.column_stack([np.ones_like(g), g])
    for a in cand:
        bs = cand[cand >= a + m]
        if bs.size == 0:
            continue
        h1 = np.maximum(g - g[a], 0.0)
        # design matrices for all second breakpoints at once: (nb, npts, 4)
        h2 = np.maximum(g[None, :] - g[bs][:, None], 0.0)
        X = np.empty((bs.size, g.size, 4))
        X[:, :, 0:2] = base
        X[:, :, 2] = h1
        X[:, :, 3] = h2
        XtX = np.einsum("kni,knj->kij", X, X)
        Xty = np.einsum("kni,n->ki", X, s)
        try:
            coef = np.linalg.solve(XtX, Xty[..., None])[..., 0]
        except np.linalg.LinAlgError:
            continue
        res = s[None, :] - np.einsum("kni,ki->kn", X, coef)
        sse = np.einsum("kn,kn->k", res, res)
        k = int(np.argmin(sse))
        if sse[k] < best[0]:
            best = (float(sse[k]), int(a), int(bs[k]), coef[k])
    sse, a, b, c = best
    if a is None:
        raise ValueError("no valid three-piece fit")
    s1, s2, s3 = c[1], c[1] + c[2], c[1] + c[2] + c[3]
    is_flat = bool(s2 < flat * min(s1, s3))
    ge, gp = float(g[a]), float(g[b])
    return PlasticPlateau(gp if is_flat else float("nan"), ge, (ge, gp), (float(s1), float(s2), float(s3)),
                          float(c[0] + c[1] * ge), float(g[-1]), is_flat, math.sqrt(sse / g.size))


@dataclasses.dataclass
class StressDrops:
    """Stress drops of one curve (see :func:`stress_drops`).

    Attributes
    ----------
    sizes : ndarray
        Size of each drop, ``Sigma(before) - Sigma(after) > 0`` (eps / b^2).
    start, stop : ndarray of int
        Index of the last point before and the first point after each drop (``stop - start`` steps).
    noise : float
        The noise scale used (robust spread of the step increments, unless given).
    threshold : float
        Absolute size threshold (``factor * noise``, floored).
    strain_range : float
        Strain covered by the jammed increments examined (for rates per unit strain).
    """
    sizes: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    noise: float
    threshold: float
    strain_range: float

    @property
    def count(self) -> int:
        """Number of stress drops."""
        return int(self.sizes.size)

    @property
    def rate(self) -> float:
        """Drops per unit strain."""
        return self.count / self.strain_range if self.strain_range > 0 else float("nan")


def stress_drops(sigma, gamma=None, jammed=None, *, factor=5.0, noise=None):
    r"""Count and size the drops of ``Sigma_xy`` between successive steps.

    A drop is a maximal run of consecutive negative increments ``Delta_k =
    Sigma_k - Sigma_{k-1}`` (both points jammed); its size is the total
    decrease over the run. Drops smaller than ``factor * noise`` are
    discarded. ``noise`` defaults to the robust spread of the increments,
    ``1.4826 * median(|Delta - median(Delta)|)`` (for a loading curve the
    increments are ``G dgamma`` plus fluctuations, drops are rare outliers),
    floored at ``1e-12 * max|Sigma|`` so that an exactly linear curve has no
    drops of rounding size.
    """
    sigma = np.asarray(sigma, dtype=float)
    n = sigma.size
    gamma = np.arange(n, dtype=float) if gamma is None else np.asarray(gamma, dtype=float)
    ok = np.ones(n, dtype=bool) if jammed is None else np.asarray(jammed, dtype=bool)
    if gamma.shape != sigma.shape or ok.shape != sigma.shape:
        raise ValueError("sigma, gamma and jammed must have equal shapes")
    if n < 2:
        return StressDrops(np.zeros(0), np.zeros(0, int), np.zeros(0, int), float("nan"), float("nan"), 0.0)
    delta = np.diff(sigma)
    valid = ok[1:] & ok[:-1] & np.isfinite(delta)
    if noise is None:
        dv = delta[valid]
        noise = 1.4826 * float(np.median(np.abs(dv - np.median(dv)))) if dv.size else 0.0
    scale = float(np.max(np.abs(sigma[np.isfinite(sigma)]))) if np.any(np.isfinite(sigma)) else 0.0
    thr = max(float(factor) * float(noise), 1e-12 * scale)
    neg = valid & (delta < 0)
    sizes, start, stop = [], [], []
    k = 0
    while k < delta.size:
        if neg[k]:
            m = k
            while m + 1 < delta.size and neg[m + 1]:
                m += 1
            size = -float(np.sum(delta[k:m + 1]))
            if size > thr:
                sizes.append(size)
                start.append(k)
                stop.append(m + 1)
            k = m + 1
        else:
            k += 1
    srange = float(np.sum(np.abs(np.diff(gamma))[valid]))
    return StressDrops(np.array(sizes), np.array(start, dtype=int), np.array(stop, dtype=int), float(noise), thr,
                       srange)
