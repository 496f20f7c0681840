project('pyjam', 'c', 'fortran',
  version: '0.1.0',
  license: 'MIT',
  meson_version: '>=1.4.0',
  default_options: ['warning_level=1', 'buildtype=release', 'fortran_std=f2018'],
)

py = import('python').find_installation(pure: false)
py_dep = py.dependency()
np_dep = dependency('numpy')

# fortranobject.c/.h live in numpy/f2py/src. The directory goes to the compiler
# as a plain -I flag, not include_directories(): meson refuses an absolute
# include_directories() path inside the source tree, which is where it is when
# the venv sits in the repository (`python3 -m venv .venv`, then an editable
# install).
incdir_f2py = run_command(py,
  ['-c', 'import numpy.f2py; print(numpy.f2py.get_include())'],
  check: true).stdout().strip()
fortranobject_c = incdir_f2py / 'fortranobject.c'

# Our Fortran: warnings as errors with -Dcore_werror=true (CI). Only these
# sources get it; the f2py-generated C and Fortran wrapper are compiled in the
# extension below with the default warnings.
# (-Wno-compare-reals: the exact comparisons in the sources are deliberate: a zero
# separation, an integral counter, bit-for-bit checks in the unit tests.)
fortran_strict = get_option('core_werror') ? ['-Wextra', '-Wno-compare-reals', '-Werror'] : []
fortran_extra = get_option('native') ? ['-march=native'] : []

# Internal modules (pure numerics) and the facade; f2py parses only the facade.
fcore_src = files(
  'fsrc/pyjam_kinds.f90',
  'fsrc/pyjam_status.f90',
  'fsrc/pyjam_periodic.f90',
  'fsrc/pyjam_contact.f90',
  'fsrc/pyjam_neighbours.f90',
  'fsrc/pyjam_interactions.f90',
  'fsrc/pyjam_checks.f90',
  'fsrc/pyjam_fire.f90',
  'fsrc/pyjam_hessian.f90',
  'fsrc/pyjam_ldl.f90',
  'fsrc/pyjam_api.f90',
)
pyjam_core = static_library('pyjam_core', fcore_src,
  fortran_args: fortran_strict + fortran_extra,
  pic: true,
  install: false,
)

core_wrap = custom_target('_core_f2py',
  input: files('fsrc/pyjam_api.f90'),
  output: ['_coremodule.c', '_core-f2pywrappers2.f90'],
  command: [py, '-m', 'numpy.f2py', '@INPUT@', '-m', '_core', '--lower',
            '--build-dir', '@OUTDIR@'],
)
py.extension_module('_core',
  [core_wrap, fortranobject_c],
  link_with: pyjam_core,
  dependencies: [py_dep, np_dep],
  c_args: ['-I' + incdir_f2py, '-DNPY_NO_DEPRECATED_API=NPY_1_23_API_VERSION'],
  fortran_args: fortran_extra,
  link_language: 'fortran',
  install: true,
  subdir: 'pyjam',
)

py.install_sources([
    'pyjam/__init__.py',
    'pyjam/__main__.py',
    'pyjam/_validate.py',
    'pyjam/errors.py',
    'pyjam/geometry.py',
    'pyjam/hessian.py',
    'pyjam/packing.py',
    'pyjam/energy.py',
    'pyjam/fire.py',
    'pyjam/cli.py',
    'pyjam/minimize.py',
    'pyjam/newton.py',
    'pyjam/linalg.py',
    'pyjam/policy.py',
    'pyjam/protocol.py',
    'pyjam/interop.py',
    'pyjam/plot.py',
    'pyjam/compression.py',
    'pyjam/measure.py',
    'pyjam/space.py',
    'pyjam/shapes.py',
    'pyjam/options.py',
    'pyjam/results.py',
    'pyjam/band.py',
    'pyjam/testing.py',
    'pyjam/_core.pyi',
    'pyjam/py.typed',
  ],
  subdir: 'pyjam',
)

py.install_sources([
    'pyjam/io/__init__.py',
    'pyjam/io/atomic.py',
    'pyjam/io/encoding.py',
    'pyjam/io/files.py',
    'pyjam/io/gsd.py',
    'pyjam/io/loading.py',
    'pyjam/io/packings.py',
    'pyjam/io/shear_runs.py',
    'pyjam/io/store_format.py',
  ],
  subdir: 'pyjam/io',
)

py.install_sources([
    'pyjam/shear/__init__.py',
    'pyjam/shear/options.py',
    'pyjam/shear/record.py',
    'pyjam/shear/step.py',
    'pyjam/shear/run.py',
  ],
  subdir: 'pyjam/shear',
)

py.install_sources([
    'pyjam/figures/__init__.py',
    'pyjam/figures/study.py',
    'pyjam/figures/stats.py',
    'pyjam/figures/tables.py',
    'pyjam/figures/plotting.py',
    'pyjam/figures/scripts.py',
  ],
  subdir: 'pyjam/figures',
)

py.install_sources([
    'pyjam/ensemble/__init__.py',
    'pyjam/ensemble/task.py',
    'pyjam/ensemble/kinds.py',
    'pyjam/ensemble/grid.py',
    'pyjam/ensemble/store.py',
    'pyjam/ensemble/executors.py',
    'pyjam/ensemble/engine.py',
    'pyjam/ensemble/progress.py',
  ],
  subdir: 'pyjam/ensemble',
)

# Fortran unit tests (`meson test`): one program per module, `error stop` on
# failure; built only for `meson test`, never installed.
subdir('tests/fortran')
