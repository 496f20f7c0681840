"""The compress/decompress bisection of the paper's Appendix C, as a small state machine.

:class:`BandSearch` decides, from the relaxed energy per particle at the
current packing fraction, where to go next: compress while ``V/N < vtol``,
decompress while ``V/N > 2 vtol``, halve the increment at every change of
direction, stop once ``vtol <= V/N <= 2 vtol``. It knows nothing of packings
or minimizers, so it can be tested on any function V/N(phi); :func:`pyjam.jam`
drives it with real relaxations.
"""
from __future__ import annotations

import math

from ._validate import check_bool, check_positive_scalar

__all__ = ["BandSearch"]


class BandSearch:
    """Bisection of the packing fraction toward the energy band ``[vtol, 2 vtol]``.

    Parameters
    ----------
    vtol : float
        Lower edge of the band (V/N, eps).
    phi : float
        Packing fraction of the first state.
    dphi : float
        First increment.
    min_dphi : float
        Give up once the increment falls below this.
    phi_min : float
        Give up when a decompression would reach this (the overlaps do not relax).
    phi_max : float
        Give up when a compression would reach this (the box would become
        smaller than the minimum image allows; at most 1).
    accelerate : bool
        Once two jammed states are known, aim at the band's middle (V/N =
        1.5 vtol) by the harmonic scaling sqrt(V) ~ (phi - phi_J), clamped
        strictly inside the bracket.

    Attributes
    ----------
    phi : float
        Current packing fraction.
    dphi : float
        Current increment.
    direction : int
        +1 compressing, -1 decompressing, 0 before the first step.
    bracket : list
        [last unjammed phi, last jammed phi] (None until seen).
    jammed_points : list of (phi, V/N)
        Every jammed state seen (for ``accelerate``).
    message : str
        Why :meth:`advance` gave up (empty otherwise).
    """

    def __init__(self, vtol: float, phi: float, dphi: float, *, min_dphi: float, phi_min: float,
                 phi_max: float = 1.0, accelerate: bool = False) -> None:
        self.vtol = check_positive_scalar("vtol", vtol)
        self.phi = check_positive_scalar("phi", phi)
        self.dphi = check_positive_scalar("dphi", dphi)
        self.min_dphi = check_positive_scalar("min_dphi", min_dphi)
        self.phi_min = float(phi_min)
        self.phi_max = min(float(phi_max), 1.0)
        self.accelerate = check_bool("accelerate", accelerate)
        self.direction = 0
        self.bracket: list[float | None] = [None, None]
        self.jammed_points: list[tuple[float, float]] = []
        self.message = ""

    def in_band(self, v_per_n: float) -> bool:
        """``vtol <= V/N <= 2 vtol``."""
        return self.vtol <= v_per_n <= 2.0 * self.vtol

    def advance(self, v_per_n: float) -> float | None:
        """Record the relaxed ``V/N`` at ``phi`` (outside the band) and return the next phi.

        Returns None when the search must stop without reaching the band
        (``message`` says why). A state in the band that the caller did
        not accept (say, one not stopped by the force rule) counts as jammed.
        """
        v_per_n = float(v_per_n)
        phi = self.phi
        new_dir = 1 if v_per_n < self.vtol else -1
        if new_dir > 0:
            self.bracket[0] = phi
        else:
            self.bracket[1] = phi
            self.jammed_points.append((phi, v_per_n))
        if self.direction != 0 and new_dir != self.direction:
            self.dphi *= 0.5
        self.direction = new_dir
        if self.dphi < self.min_dphi:
            self.message = f"increment fell below min_dphi = {self.min_dphi:g} without reaching the band"
            return None
        target = phi + self.direction * self.dphi
        if target <= self.phi_min:
            self.message = (f"decompressed to phi = {phi:.4g} with V/N = {v_per_n:.3e} still above 2 vtol: the "
                            "overlaps do not relax (interpenetrating particles?)")
            return None
        if target >= self.phi_max:
            self.message = (f"compressed to phi = {phi:.6g} with V/N = {v_per_n:.3e} still below vtol = "
                            f"{self.vtol:.1e}: a further step would make the box smaller than the minimum "
                            f"image allows (phi < {self.phi_max:.6g})")
            return None
        if self.accelerate and len(self.jammed_points) >= 2:
            guess = self.secant_target()
            lo = self.bracket[0] if self.bracket[0] is not None else -math.inf
            hi = self.bracket[1] if self.bracket[1] is not None else math.inf
            if guess is not None and lo < guess < hi:
                target = guess
        self.phi = target
        return target

    def secant_target(self) -> float | None:
        """phi where V/N = 1.5 vtol, from the two jammed states closest to the band (None if ill-posed).

        Harmonic contacts give sqrt(V) linear in phi - phi_J just above onset.
        """
        pts = sorted(self.jammed_points, key=lambda t: t[1])[:2]
        if len(pts) < 2:
            return None
        (p1, v1), (p2, v2) = pts
        s1, s2 = math.sqrt(v1), math.sqrt(v2)
        if p1 == p2 or s1 == s2:
            return None
        slope = (s2 - s1) / (p2 - p1)
        if slope <= 0:
            return None
        return p1 + (math.sqrt(1.5 * self.vtol) - s1) / slope
