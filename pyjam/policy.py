"""The minimizer policy: step caps, the convergence measure, and which method relaxes what.

Every relaxation in pyjam (:func:`pyjam.minimize`, the jam protocol, the
compression ladders, the shear steps) takes its step caps, its measure of
force balance and its per-shape method from here, so that each rule is
written once.

Step caps
    :func:`default_max_steps` is the first attempt's cap of a method;
    :func:`retry_max_steps` the cap of the one retry that
    :func:`pyjam.minimize_with_retry` makes from where a capped attempt
    stopped: ten times the first attempt's cap, for every method and every
    caller (the jam protocol, the ladders and the shear steps).
Force balance
    :func:`generalized_force` reduces a gradient in the scaled coordinates
    ``q = (x, y, l theta)`` to ``max_i |F_i|``, ``max_i |tau_i|`` and the
    largest generalized force ``max_i max(|F_i|, |tau_i| / l_i)`` that the
    force rule of every minimizer tests (units eps / b).
Methods
    :data:`QUASISTATIC_METHODS` names the default relaxation of one
    quasistatic shear step per shape, chosen by measurement
    (``benchmarks/results/newton.md`` part (c)).
"""
from __future__ import annotations

import numpy as np

from ._validate import check_int

__all__ = ["default_max_steps", "retry_max_steps", "RETRY_FACTOR", "generalized_force", "QUASISTATIC_METHODS",
           "quasistatic_method", "MAX_STEPS_LIMIT"]

#: The retry's cap is this many times the first attempt's.
RETRY_FACTOR = 10
#: Largest step cap the Fortran FIRE loop's 64-bit counter holds.
MAX_STEPS_LIMIT = 2**63 - 1

#: Default relaxation of one quasistatic shear step, by shape (measured: benchmarks/results/newton.md (c)).
QUASISTATIC_METHODS = {"ellipse": "newton", "dimer": "fire", "disk": "fire"}


def default_max_steps(method: str, n: int) -> int:
    """First attempt's iteration cap of ``method`` for ``n`` particles.

    ``100 n + 10^5`` for FIRE and Newton (FIRE steps; Newton iterations plus the
    FIRE steps of its fallbacks), ``20 n + 10^4`` for scipy's CG and L-BFGS-B
    (iterations, each with a line search).
    """
    n = check_int("n", n, minimum=1)
    return 100 * n + 100000 if method in ("fire", "newton") else 20 * n + 10000


def check_max_steps(max_steps, method: str, n: int) -> int:
    """``max_steps`` validated (a positive integer below 2^63), or the method's default if None."""
    if max_steps is None:
        return default_max_steps(method, n)
    max_steps = check_int("max_steps", max_steps, minimum=1)
    if max_steps > MAX_STEPS_LIMIT:
        raise ValueError(f"max_steps = {max_steps} does not fit the core's 64-bit step counter")
    return max_steps


def retry_max_steps(method: str, n: int, max_steps=None) -> int:
    """Cap of the one retry after a capped attempt: :data:`RETRY_FACTOR` x the first attempt's cap.

    ``max_steps`` is the first attempt's cap (None: :func:`default_max_steps`).
    """
    return min(RETRY_FACTOR * check_max_steps(max_steps, method, n), MAX_STEPS_LIMIT)


def generalized_force(gradient, rot_len=None):
    """``(max |F_i|, max |tau_i|, max generalized force)`` of a gradient in the scaled coordinates.

    Parameters
    ----------
    gradient : ndarray, shape (N, 2) or (N, 3)
        ``dV/dx, dV/dy`` (and ``dV/dtheta / l_i``) per particle: the gradient
        in the scaled coordinates ``q = (x, y, l theta)`` of
        :mod:`pyjam.minimize` (a raw ``dV/dtheta`` must be divided by ``l_i``
        first).
    rot_len : ndarray, shape (N,), optional
        The rotation lengths ``l_i``; needed only for the torque
        ``|tau_i| = l_i |g_i3|`` (NaN without them).

    Returns
    -------
    (float, float, float)
        The largest force ``|F_i|`` (eps / b), the largest torque ``|tau_i|`` (eps; 0 for
        two columns) and ``max_i max(|F_i|, |tau_i| / l_i)`` (eps / b): the
        quantity every force rule tests.
    """
    g = np.asarray(gradient, dtype=float)
    if g.shape[0] == 0:
        return 0.0, 0.0, 0.0
    fmax = float(np.sqrt(np.max(g[:, 0] ** 2 + g[:, 1] ** 2)))
    if g.shape[1] < 3:
        return fmax, 0.0, fmax
    t = np.abs(g[:, 2])
    tmax = float((t * rot_len).max()) if rot_len is not None else float("nan")
    return fmax, tmax, max(fmax, float(t.max()))


def quasistatic_method(shape) -> str:
    """The default relaxation method of a quasistatic shear step for ``shape`` (:data:`QUASISTATIC_METHODS`)."""
    try:
        return QUASISTATIC_METHODS[shape]
    except (KeyError, TypeError):
        raise ValueError(f"shape must be one of {tuple(QUASISTATIC_METHODS)}, got {shape!r}") from None
