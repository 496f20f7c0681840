!> Working precision for the pyjam Fortran core.
!!
!! Internal modules use `dp`; the f2py facade (pyjam_api) spells the
!! iso_c_binding kinds out, because f2py maps `real(dp)` to C float
!! (see BUILD-NOTES, section 4). Passing a c_double actual to a real(dp)
!! dummy would fail to compile if the two kinds ever differed.
module pyjam_kinds
    use, intrinsic :: iso_fortran_env, only: real64, int32
    implicit none
    private
    public :: dp, ip

    integer, parameter :: dp = real64   !! double precision reals
    integer, parameter :: ip = int32    !! default integers (indices)
end module pyjam_kinds
