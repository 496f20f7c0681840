"""Input checks shared by every public entry point.

Each raises ``ValueError`` naming the offending parameter, so that a bad
input never reaches the Fortran core (where it would give a silent wrong
number or a crash).
"""
from __future__ import annotations

import math

import numpy as np

#: The three particle shapes: the accepted values of every ``shape`` parameter.
SHAPES = ("ellipse", "dimer", "disk")
SHAPE_ID = {"disk": 0, "dimer": 1, "ellipse": 2}


def check_shape(shape) -> str:
    if not isinstance(shape, str) or shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    return shape


def check_alpha(shape: str, alpha) -> float:
    a = _real("alpha", alpha)
    if not math.isfinite(a):
        raise ValueError(f"alpha must be finite, got {alpha!r}")
    if a < 1.0:
        raise ValueError(f"alpha must be >= 1 (alpha = a/b, major over minor axis), got {a}")
    if shape == "dimer" and a > 2.0:
        raise ValueError(f"alpha must be <= 2 for dimers (at 2 the disks just touch), got {a}")
    if shape == "disk" and a != 1.0:
        raise ValueError(f"alpha must be 1 for disks, got {a}; use shape='ellipse' or 'dimer'")
    return a


def _real(name: str, value) -> float:
    """``value`` as a Python float if it is a real number (not bool, str or complex)."""
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None


def check_positive_scalar(name: str, value) -> float:
    v = _real(name, value)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def check_finite_scalar(name: str, value) -> float:
    v = _real(name, value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def check_int(name: str, value, minimum: int | None = None) -> int:
    """An integer (Python or NumPy, not bool) at least ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v}")
    return v


def check_bool(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_seed(seed, *, allow_generator: bool = True):
    """A reproducible seed: a non-negative integer (or a ``numpy.random.Generator``).

    Returns the seed as a Python int, or the Generator itself.
    """
    if allow_generator and isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or int(seed) < 0:
        want = "a non-negative integer" + (" or a numpy.random.Generator" if allow_generator else "")
        raise ValueError(f"seed must be {want} (it fixes the run bit for bit), got {seed!r}")
    return int(seed)


def check_callable(name: str, value):
    if value is not None and not callable(value):
        raise ValueError(f"{name} must be callable or None, got {value!r}")
    return value


def as_array(name: str, value, shape: tuple, *, positive: bool = False) -> np.ndarray:
    """Float64 C-contiguous copy of ``value`` with the given shape.

    ``shape`` entries of ``None`` match any length. Complex, boolean and
    non-numeric input is refused (a complex array would otherwise lose its
    imaginary part silently).
    """
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real numeric array of shape {shape}") from None
    if raw.dtype.kind not in "iuf":
        if raw.dtype.kind == "O":
            try:
                raw = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a real numeric array") from None
        else:
            what = {"c": "complex", "b": "boolean"}.get(raw.dtype.kind, f"of dtype {raw.dtype}")
            raise ValueError(f"{name} must be a real numeric array, got a {what} array")
    arr = np.array(raw, dtype=np.float64, copy=True)
    if arr.ndim != len(shape) or any(s is not None and s != t for s, t in zip(shape, arr.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    if positive and np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive")
    return np.ascontiguousarray(arr)


def check_n(n, sizes_given: bool = False) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ValueError(f"n must be an integer, got {n!r}")
    n = int(n)
    if n < 3:
        raise ValueError(f"n must be at least 3, got {n}")
    if n % 3 != 0 and not sizes_given:
        raise ValueError(
            f"n must be divisible by 3 for the 2:1 bidisperse mixture (2n/3 small, n/3 large), "
            f"got n = {n}; pass sizes explicitly for other mixtures"
        )
    return n


def check_phi(phi) -> float:
    p = check_finite_scalar("phi", phi)
    if not 0.0 < p < 1.0:
        raise ValueError(f"phi must be in (0, 1), got {p}")
    return p
