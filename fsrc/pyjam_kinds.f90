!> Working precision for the pyjam Fortran core.
!!
!! Internal modules use `dp` and `i8`; the f2py facade (pyjam_api) spells the
!! iso_c_binding kinds out, because f2py maps `real(dp)` to C float (it reads
!! the kind name, not its value). Passing a c_double actual to a real(dp)
!! dummy would fail to compile if the two kinds ever differed.
module pyjam_kinds
    use, intrinsic :: iso_fortran_env, only: real64, int64
    implicit none
    private
    public :: dp, i8

    integer, parameter :: dp = real64   !! double precision reals
    integer, parameter :: i8 = int64    !! counters that can pass 2^31 (Newton updates, FIRE steps)
end module pyjam_kinds
