"""pyjam: jammed packings of frictionless 2D ellipses, rigid dimers and disks.

The numerical core (contact distances, energy, forces and torques, neighbour
lists, FIRE) is modern Fortran wrapped with f2py (``pyjam._core``); the
protocols and measurements are Python. Conventions (full axes, counter-
clockwise angles, Lees-Edwards sign, stress sign) are those of
``docs/conventions.md``.
"""
try:
    from . import _core  # noqa: F401  (compiled extension; absent in the source tree)
except ImportError as exc:  # pragma: no cover - depends on how pyjam was installed
    raise ImportError(
        "pyjam's compiled core (pyjam._core) could not be imported. If you are "
        "running from the source tree, Python imported the un-built 'pyjam/' "
        "directory: install the package (`python -m pip install .`) and run "
        "from elsewhere, or with `python -P` / the `pytest` console script, or "
        "use an editable install (see README)."
    ) from exc

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("pyjam")
except PackageNotFoundError:  # pragma: no cover
    __version__ = "0+unknown"

from .errors import ConvergenceWarning, ConvergenceError
from . import space, shapes
from .space import Box
from .geometry import contact_distance, particle_area, SHAPES
from .options import JamOptions
from .results import JamResult, ContactStatistics, CompressionResult
from .packing import Packing, Contacts, random_packing, bidisperse_sizes, rescale_to, affine_shear
from .fire import FireParams
from .minimize import minimize, minimize_with_retry, MinimizeResult
from .band import BandSearch
from .protocol import jam
from .compression import compress, compression_ladder
from .hessian import hessian, shear_modulus, modes
from .shear import quasistatic_shear, ShearRecord, shear_run, ShearRun, ShearOptions
from . import measure
from .io import save, load, save_gsd, load_gsd
from .interop import freud_box
from .plot import draw_packing, draw_displacements, draw_mode, animate_shear

__all__ = [
    "__version__",
    "ConvergenceWarning",
    "ConvergenceError",
    "space",
    "shapes",
    "Box",
    "JamOptions",
    "JamResult",
    "ContactStatistics",
    "CompressionResult",
    "BandSearch",
    "contact_distance",
    "particle_area",
    "SHAPES",
    "Packing",
    "Contacts",
    "minimize",
    "minimize_with_retry",
    "MinimizeResult",
    "FireParams",
    "jam",
    "rescale_to",
    "affine_shear",
    "compress",
    "compression_ladder",
    "hessian",
    "shear_modulus",
    "modes",
    "quasistatic_shear",
    "ShearRecord",
    "shear_run",
    "ShearRun",
    "ShearOptions",
    "measure",
    "save",
    "load",
    "save_gsd",
    "load_gsd",
    "freud_box",
    "draw_packing",
    "draw_displacements",
    "draw_mode",
    "animate_shear",
    "random_packing",
    "bidisperse_sizes",
]
