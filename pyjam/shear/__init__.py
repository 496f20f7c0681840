"""Quasistatic simple shear (Schreck, Xu and O'Hern, Section 3).

:func:`shear_step` is one Lees-Edwards step with the rotation rule of Eq. 3 and
a full relaxation; :func:`quasistatic_shear` yields one :class:`ShearRecord`
per relaxed state; :func:`shear_run` makes a whole, resumable
:class:`ShearRun` with every measurement of the paper's Section 4.
"""
from .options import MAX_SHEAR_STEPS, ShearOptions
from .step import ShearRecord, check_minimize_options, quasistatic_shear, shear_step
from .run import STEP_FIELDS, ShearRun, shear_run

__all__ = ["ShearOptions", "MAX_SHEAR_STEPS", "shear_step", "quasistatic_shear", "ShearRecord",
           "check_minimize_options", "shear_run", "ShearRun", "STEP_FIELDS"]
