"""Input checks shared by every public entry point.

Each raises ``ValueError`` naming the offending parameter, so that a bad
input never reaches the Fortran core (where it would give a silent wrong
number or a crash).
"""
from __future__ import annotations

import math
import warnings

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


#: Keyword arguments renamed in 0.2: the Perram-Wertheim solve's knobs were called
#: ``newton_tol``/``newton_maxit``, which read as the Newton *minimizer*'s.
RENAMED_KEYWORDS = {"newton_tol": "pw_tol", "newton_maxit": "pw_maxit"}


def renamed_keywords(where: str, old: dict, new: dict, *, stacklevel: int = 3) -> dict:
    """Accept the old names of :data:`RENAMED_KEYWORDS` for one release, with a DeprecationWarning.

    ``old`` holds the keyword arguments a function received besides its own
    (its ``**kwargs``); ``new`` maps the new names to the values given for
    them (``None`` when not given). Returns ``new`` updated with the old
    names' values. An unknown keyword raises ``TypeError`` as Python would; an
    old and a new name given together raise ``ValueError``.
    """
    out = dict(new)
    for key, value in old.items():
        if key not in RENAMED_KEYWORDS:
            raise TypeError(f"{where}() got an unexpected keyword argument {key!r}")
        name = RENAMED_KEYWORDS[key]
        if out.get(name) is not None:
            raise ValueError(f"{where}: give {name} only ({key} is its deprecated name)")
        warnings.warn(f"{where}: {key!r} is deprecated and will be removed in the next release; use {name!r} "
                      "(the Perram-Wertheim contact solve's knob, not the Newton minimizer's)",
                      DeprecationWarning, stacklevel=stacklevel)
        out[name] = value
    return out


class DeprecatedAlias:
    """Class attribute under a former name that reads and writes the new one, with a DeprecationWarning."""

    def __init__(self, new: str):
        self.new = new

    def __set_name__(self, owner, name):
        self.old = name
        self.owner = owner.__name__

    def _warn(self):
        warnings.warn(f"{self.owner}.{self.old} is deprecated and will be removed in the next release; use "
                      f"{self.owner}.{self.new}", DeprecationWarning, stacklevel=3)

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        self._warn()
        return getattr(obj, self.new)

    def __set__(self, obj, value):
        self._warn()
        setattr(obj, self.new, value)
