"""One failure policy for every long computation in pyjam.

A relaxation that does not meet its stopping rule, a jamming protocol that
never reaches its band, a ladder rung that unjams, a shear step that does not
converge: pyjam never returns such a result quietly. Every function that can
fail this way takes ``on_failure`` and reports through :func:`report_failure`:

``on_failure="warn"`` (the default)
    emit a :class:`ConvergenceWarning` (a ``RuntimeWarning``) naming the call
    and the reason, and return the result, whose own record (``converged``,
    ``message``, ...) says what happened;
``on_failure="raise"``
    raise :class:`ConvergenceError` (a ``RuntimeError``) instead.

Use ``warnings.simplefilter("error", pyjam.ConvergenceWarning)`` to turn every
warning into an exception globally, or ``"ignore"`` to silence them when the
records are inspected anyway (large ensembles).
"""
from __future__ import annotations

import warnings

__all__ = ["ConvergenceWarning", "ConvergenceError", "ON_FAILURE", "check_on_failure", "report_failure"]

#: Accepted values of every ``on_failure`` parameter.
ON_FAILURE = ("warn", "raise")


class ConvergenceWarning(RuntimeWarning):
    """A computation ended without meeting its convergence criterion; its result says why."""


class ConvergenceError(RuntimeError):
    """Raised instead of :class:`ConvergenceWarning` when ``on_failure="raise"``."""


def check_on_failure(on_failure: object) -> str:
    """Validate an ``on_failure`` argument (``"warn"`` or ``"raise"``)."""
    if not isinstance(on_failure, str) or on_failure not in ON_FAILURE:
        raise ValueError(f"on_failure must be one of {ON_FAILURE}, got {on_failure!r}")
    return on_failure


def report_failure(message: str, on_failure: str = "warn", *, stacklevel: int = 3) -> None:
    """Report a failed computation according to ``on_failure``.

    Parameters
    ----------
    message : str
        What failed and why; it should name the call (``"jam(shape='dimer', ...): ..."``).
    on_failure : {"warn", "raise"}
    stacklevel : int
        Passed to :func:`warnings.warn`; the default points at the caller of
        the function that calls ``report_failure``.
    """
    if check_on_failure(on_failure) == "raise":
        raise ConvergenceError(message)
    warnings.warn(message, ConvergenceWarning, stacklevel=stacklevel)
