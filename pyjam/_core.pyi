"""Type stub of the compiled extension ``pyjam._core`` (f2py, built from ``fsrc/pyjam_api.f90``).

The Fortran routines are attributes of the Fortran-module object ``pyjam_api``; f2py gives them no Python
signatures, so they are typed ``Any``. Their argument conventions are documented in ``fsrc/pyjam_api.f90``
and enforced by the Python front ends (``pyjam.energy``, ``pyjam.geometry``).
"""
from typing import Any

pyjam_api: Any

def __getattr__(name: str) -> Any: ...
