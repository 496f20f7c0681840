!> Minimal checks for the Fortran unit tests: print, and `error stop` (a
!! non-zero exit status for `meson test`) at the first failure.
module testing
    use pyjam_kinds, only: dp
    implicit none
    private
    public :: check, check_close, passed

    integer :: n_checks = 0

contains

    subroutine check(ok, what)
        logical, intent(in) :: ok
        character(len=*), intent(in) :: what
        n_checks = n_checks + 1
        if (.not. ok) then
            print '(a)', 'FAILED: ' // what
            error stop 1
        end if
    end subroutine check

    !> |actual - expected| <= atol + rtol |expected| (false for NaN).
    subroutine check_close(actual, expected, rtol, atol, what)
        real(dp), intent(in) :: actual, expected, rtol, atol
        character(len=*), intent(in) :: what
        n_checks = n_checks + 1
        if (.not. abs(actual - expected) <= atol + rtol * abs(expected)) then
            print '(a, 2es25.16)', 'FAILED: ' // what // ': got, expected ', actual, expected
            error stop 1
        end if
    end subroutine check_close

    subroutine passed(name)
        character(len=*), intent(in) :: name
        print '(a, i0, a)', name // ': ', n_checks, ' checks passed'
    end subroutine passed

end module testing
