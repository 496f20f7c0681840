"""The parameters of a quasistatic shear run, as one frozen, validated value: :class:`ShearOptions`.

Every entry point that shears (:func:`pyjam.shear_run`, :func:`pyjam.quasistatic_shear`,
the ensemble's shear tasks, ``pyjam shear``) validates its parameters here, once,
and names them as here. :meth:`ShearOptions.resolved` fills the shape-dependent
defaults (the relaxation method, the jammed-pressure threshold); :meth:`ShearOptions.params`
gives the plain dict that runs, files and task keys store.
"""
from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping

from .._validate import check_bool, check_finite_scalar, check_int, check_positive_scalar
from ..minimize import METHODS, check_minimize_options
from ..policy import check_max_steps, quasistatic_method

__all__ = ["ShearOptions", "MAX_SHEAR_STEPS", "OWN_MINIMIZE_ARGS"]

#: Most strain steps one run may plan (``round(gamma_max / |dgamma|)``): 10^7 steps are days of
#: computing even for small packings; a larger count is almost surely a typo in dgamma or gamma_max.
MAX_SHEAR_STEPS = 10**7
#: Keyword arguments of :func:`pyjam.minimize` that a shear run sets itself.
OWN_MINIMIZE_ARGS = ("method", "ftol", "max_steps", "copy")


@dataclasses.dataclass(frozen=True)
class ShearOptions:
    """Every parameter of a quasistatic shear run.

    Attributes
    ----------
    dgamma : float
        Strain step, finite and nonzero (the paper: 1e-3); negative shears the other way.
    gamma_max : float
        Total strain magnitude, positive (the paper: 1); the run has
        ``n_planned = round(gamma_max / |dgamma|)`` steps, 1 to :data:`MAX_SHEAR_STEPS`.
    method : str or None
        Relaxation of every step (:func:`pyjam.minimize`); None: the shape's default
        (:func:`pyjam.policy.quasistatic_method`), filled by :meth:`resolved`.
    ftol : float
        Force rule of every relaxation: largest generalized force below ``ftol`` (eps / b).
    max_steps : int or None
        Iteration cap of each relaxation (None: :func:`pyjam.policy.default_max_steps`).
    love : bool
        Also measure the Love stress (contact points are computed only then).
    rattler_threshold : int
        Rattler rule for the contact number and the jammed test (>= 0).
    p_min : float or None
        Pressure above which a state with a contact network counts as jammed; None:
        ``100 * ftol`` (filled by :meth:`resolved`).
    snapshot_every : int or None
        Keep the coordinates of every k-th relaxed state.
    minimize_options : mapping
        Further keywords of :func:`pyjam.minimize` (e.g. ``{"rule": "energy"}`` with
        ``method="cg"``, the paper's Appendix C rule); JSON-able; read-only.
    """
    dgamma: float = 1e-3
    gamma_max: float = 1.0
    method: str | None = None
    ftol: float = 1e-13
    max_steps: int | None = None
    love: bool = False
    rattler_threshold: int = 3
    p_min: float | None = None
    snapshot_every: int | None = None
    minimize_options: Mapping = dataclasses.field(default_factory=dict, hash=False)

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        dgamma = check_finite_scalar("dgamma", self.dgamma)
        if dgamma == 0:
            raise ValueError("dgamma must be finite and nonzero, got 0")
        put("dgamma", dgamma)
        gamma_max = check_positive_scalar("gamma_max", self.gamma_max)
        put("gamma_max", gamma_max)
        steps = gamma_max / abs(dgamma)
        if not steps >= 0.5:
            raise ValueError(f"gamma_max = {gamma_max!r} is less than half a step |dgamma| = {abs(dgamma)!r}")
        if not steps < MAX_SHEAR_STEPS + 0.5:
            raise ValueError(f"gamma_max = {gamma_max:g} with dgamma = {dgamma:g} plans {steps:.3g} strain steps, more "
                             f"than MAX_SHEAR_STEPS = {MAX_SHEAR_STEPS:g} (is dgamma or gamma_max mistyped?)")
        if self.method is not None and (not isinstance(self.method, str) or self.method not in METHODS):
            raise ValueError(f"method must be one of {METHODS} or None, got {self.method!r}")
        put("ftol", check_positive_scalar("ftol", self.ftol))
        if self.max_steps is not None:
            put("max_steps", check_max_steps(self.max_steps, "fire", 1))
        put("love", check_bool("love", self.love))
        put("rattler_threshold", check_int("rattler_threshold", self.rattler_threshold, minimum=0))
        if self.p_min is not None:
            p_min = check_finite_scalar("p_min", self.p_min)
            if p_min < 0:
                raise ValueError(f"p_min must be non-negative and finite, got {self.p_min!r}")
            put("p_min", p_min)
        if self.snapshot_every is not None:
            put("snapshot_every", check_int("snapshot_every", self.snapshot_every, minimum=1))
        mopts = check_minimize_options(self.minimize_options, reserved=OWN_MINIMIZE_ARGS,
                                       owner="the shear function")
        if mopts.get("rule") == "energy" and self.method in ("fire", "newton"):
            raise ValueError(f"rule='energy' needs method='cg' or 'lbfgs' (the paper's Appendix C rule), "
                             f"got method={self.method!r}")
        put("minimize_options", types.MappingProxyType(mopts))

    @property
    def n_planned(self) -> int:
        """Strain steps of the run: ``round(gamma_max / |dgamma|)``."""
        return int(round(self.gamma_max / abs(self.dgamma)))

    def replace(self, **changes) -> ShearOptions:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def resolved(self, shape) -> ShearOptions:
        """The options with the shape's defaults filled: ``method`` and ``p_min``.

        ``rule='energy'`` with the shape's default method (FIRE or Newton) is refused here.
        """
        method = quasistatic_method(shape) if self.method is None else self.method
        p_min = 100.0 * self.ftol if self.p_min is None else self.p_min
        return self.replace(method=method, p_min=p_min)

    def params(self) -> dict:
        """The plain dict a run, its file and its task key store (``n_planned`` included).

        Keys: ``dgamma``, ``gamma_max``, ``n_planned``, ``method``, ``ftol``, ``max_steps``, ``love``,
        ``rattler_threshold``, ``p_min``, ``snapshot_every``, ``minimize_options``.
        """
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["minimize_options"] = dict(self.minimize_options)
        d["n_planned"] = self.n_planned
        return d

    @classmethod
    def from_params(cls, params) -> ShearOptions:
        """Inverse of :meth:`params` (``n_planned`` is derived, so it is ignored)."""
        if not isinstance(params, Mapping):
            raise ValueError(f"shear parameters must be a mapping, got {type(params).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(params) - names - {"n_planned"})
        if unknown:
            raise ValueError(f"unknown shear option(s): {', '.join(map(str, unknown))} "
                             f"(options: {', '.join(sorted(names))})")
        return cls(**{k: v for k, v in params.items() if k in names})

    def __reduce__(self):
        return (ShearOptions.from_params, (self.params(),))
