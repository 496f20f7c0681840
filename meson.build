project('pyjam', 'c', 'fortran',
  version: '0.1.0',
  meson_version: '>=1.4.0',
  default_options: ['warning_level=1', 'buildtype=release', 'fortran_std=f2018'],
)

py = import('python').find_installation(pure: false)
py_dep = py.dependency()
np_dep = dependency('numpy')

incdir_f2py = run_command(py,
  ['-c', 'import numpy.f2py; print(numpy.f2py.get_include())'],
  check: true).stdout().strip()
inc_f2py = include_directories(incdir_f2py)
fortranobject_c = incdir_f2py / 'fortranobject.c'

# Internal modules (pure numerics) and the facade; f2py parses only the facade.
fcore_src = files(
  'fsrc/pyjam_kinds.f90',
  'fsrc/pyjam_contact.f90',
  'fsrc/pyjam_neighbours.f90',
  'fsrc/pyjam_interactions.f90',
  'fsrc/pyjam_fire.f90',
  'fsrc/pyjam_hessian.f90',
  'fsrc/pyjam_api.f90',
)
core_wrap = custom_target('_core_f2py',
  input: files('fsrc/pyjam_api.f90'),
  output: ['_coremodule.c', '_core-f2pywrappers2.f90'],
  command: [py, '-m', 'numpy.f2py', '@INPUT@', '-m', '_core', '--lower',
            '--build-dir', '@OUTDIR@'],
)
fortran_extra = get_option('native') ? ['-march=native'] : []
py.extension_module('_core',
  [fcore_src, core_wrap, fortranobject_c],
  include_directories: inc_f2py,
  dependencies: [py_dep, np_dep],
  c_args: ['-DNPY_NO_DEPRECATED_API=NPY_1_23_API_VERSION'],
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
    'pyjam/cli.py',
    'pyjam/minimize.py',
    'pyjam/protocol.py',
    'pyjam/io.py',
    'pyjam/interop.py',
    'pyjam/plot.py',
    'pyjam/response.py',
    'pyjam/shear.py',
    'pyjam/shearrun.py',
    'pyjam/measure.py',
    'pyjam/shearstudy.py',
    'pyjam/space.py',
    'pyjam/shapes.py',
    'pyjam/options.py',
    'pyjam/results.py',
    'pyjam/band.py',
    'pyjam/testing.py',
    'pyjam/_atomic.py',
  ],
  subdir: 'pyjam',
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
