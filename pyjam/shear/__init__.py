"""Quasistatic simple shear (Schreck, Xu and O'Hern, Section 3).

One measurement: :class:`ShearRecord` is the measured relaxed state (the fields of
:data:`STEP_FIELDS`, made by :func:`pyjam.shear.record.measure_state` with the
definitions of :mod:`pyjam.measure`); :class:`ShearOptions` every parameter.
:func:`shear_step` is one Lees-Edwards step with the rotation rule of Eq. 3 and a
full relaxation; :func:`quasistatic_shear` yields one ShearRecord per relaxed state;
:func:`shear_run` makes a whole, resumable :class:`ShearRun` of the same states,
whose per-step arrays are the ShearRecord fields.
"""
from .options import MAX_SHEAR_STEPS, ShearOptions, check_minimize_options
from .record import FIELDS as STEP_FIELDS
from .record import ShearRecord
from .step import quasistatic_shear, shear_step
from .run import ShearRun, shear_run

__all__ = ["ShearOptions", "MAX_SHEAR_STEPS", "shear_step", "quasistatic_shear", "ShearRecord",
           "check_minimize_options", "shear_run", "ShearRun", "STEP_FIELDS"]
