# One test program per Fortran module; each stops with `error stop` (non-zero
# exit) at the first failed check and prints what it checked otherwise.
foreach name : ['periodic', 'neighbours', 'contact', 'interactions', 'checks', 'fire', 'hessian', 'ldl']
  exe = executable('test_pyjam_' + name, 'test_pyjam_' + name + '.f90',
    'testing.f90',
    link_with: pyjam_core,
    fortran_args: fortran_strict + fortran_extra,
    build_by_default: false,
    install: false,
  )
  test(name, exe, suite: 'fortran', timeout: 120)
endforeach
