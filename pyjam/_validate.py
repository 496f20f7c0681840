"""Input checks shared by every public entry point.

Each raises ``ValueError`` naming the offending parameter, so that a bad
input never reaches the Fortran core (where it would give a silent wrong
number or a crash).
"""
from __future__ import annotations

import math

import numpy as np

SHAPES = ("ellipse", "dimer", "disk")
SHAPE_ID = {"disk": 0, "dimer": 1, "ellipse": 2}


def check_shape(shape) -> str:
    if not isinstance(shape, str) or shape not in SHAPES:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    return shape


def check_alpha(shape: str, alpha) -> float:
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be a real number, got {alpha!r}") from None
    if not math.isfinite(a):
        raise ValueError(f"alpha must be finite, got {alpha!r}")
    if a < 1.0:
        raise ValueError(f"alpha must be >= 1 (alpha = a/b, major over minor axis), got {a}")
    if shape == "dimer" and a > 2.0:
        raise ValueError(f"alpha must be <= 2 for dimers (at 2 the disks just touch), got {a}")
    if shape == "disk" and a != 1.0:
        raise ValueError(f"alpha must be 1 for disks, got {a}; use shape='ellipse' or 'dimer'")
    return a


def check_positive_scalar(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def check_finite_scalar(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def as_array(name: str, value, shape: tuple, *, positive: bool = False) -> np.ndarray:
    """Float64 C-contiguous copy of ``value`` with the given shape.

    ``shape`` entries of ``None`` match any length.
    """
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array") from None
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
