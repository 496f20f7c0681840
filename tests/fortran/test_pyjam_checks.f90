!> Argument checks of the facade (pyjam_checks) and their status texts.
program test_pyjam_checks
    use pyjam_kinds, only: dp, i8
    use pyjam_status
    use pyjam_checks, only: check_system, check_fire, check_pair
    use, intrinsic :: ieee_arithmetic, only: ieee_value, ieee_quiet_nan
    use testing, only: check, passed
    implicit none
    integer, parameter :: n = 4
    real(dp) :: rl(n), a(n), b(n), nan, v(3, n)
    integer(i8) :: state(3)
    integer :: info, code

    nan = ieee_value(1.0_dp, ieee_quiet_nan)
    rl = 1.0_dp
    b = 1.0_dp
    a = 1.5_dp
    state = [-1_i8, 0_i8, 0_i8]
    call sys(2, 3, info)
    call check(info == status_ok, 'valid ellipse system')
    call sys(7, 3, info)
    call check(info == err_shape_id, 'shape_id 7')
    call sys(0, 3, info)
    call check(info == err_nd, 'disks with nd = 3')
    call check_system(2, 3, n, rl, a, b, 10.0_dp, 0.0_dp, 0.3_dp, 1e-10_dp, 60, n + 1, 10, 3, &
        state, 2 * n, 3, info)
    call check(info == err_ref_size, 'ref of n + 1 columns')
    call check_system(1, 3, n, rl, a, b, 10.0_dp, 0.0_dp, 0.3_dp, 1e-10_dp, 60, 2 * n, 10, 3, &
        state, 2 * n, 3, info)
    call check(info == err_work_size, 'dimer work of 2n columns (needs 3n)')
    state(1) = 11
    call sys(2, 3, info)
    call check(info == err_state, 'state(1) beyond maxp')
    state(1) = -1
    a(3) = 0.5_dp
    call sys(2, 3, info)
    call check(info == err_axes, 'a < b')
    a(3) = 1.5_dp
    rl(2) = nan
    call sys(2, 3, info)
    call check(info == err_rot_len, 'rot_len NaN')
    rl(2) = 1.0_dp
    call check_system(2, 3, n, rl, a, b, 2.9_dp, 0.0_dp, 0.3_dp, 1e-10_dp, 60, n, 10, 3, &
        state, 2 * n, 3, info)
    call check(info == err_box_small, 'box below 2 a')
    call check_system(2, 3, n, rl, a, b, 3.2_dp, 0.0_dp, 0.3_dp, 1e-10_dp, 60, n, 10, 3, &
        state, 2 * n, 3, info)
    call check(info == err_skin, 'a + skin beyond L/2')
    call check_system(2, 3, n, rl, a, b, 10.0_dp, 0.6_dp, 0.3_dp, 1e-10_dp, 60, n, 10, 3, &
        state, 2 * n, 3, info)
    call check(info == err_strain, '|g| > 1/2')

    v = 0.0_dp
    call check_fire(3, n, v, 1e-12_dp, 0.0_dp, 10_i8, 0.5_dp, 5_i8, 1.1_dp, 0.5_dp, 0.1_dp, &
        0.99_dp, [0.05_dp, 0.1_dp, 0.0_dp], info)
    call check(info == status_ok, 'valid FIRE arguments')
    call check_fire(3, n, v, 1e-12_dp, 0.0_dp, -1_i8, 0.5_dp, 5_i8, 1.1_dp, 0.5_dp, 0.1_dp, &
        0.99_dp, [0.05_dp, 0.1_dp, 0.0_dp], info)
    call check(info == err_max_steps, 'negative max_steps')
    call check_fire(3, n, v, 1e-12_dp, 0.0_dp, 10_i8, 0.5_dp, 5_i8, 1.1_dp, 0.5_dp, 0.1_dp, &
        0.99_dp, [nan, 0.1_dp, 0.0_dp], info)
    call check(info == err_fire_state, 'dt = NaN')
    v(2, 2) = nan
    call check_fire(3, n, v, 1e-12_dp, 0.0_dp, 10_i8, 0.5_dp, 5_i8, 1.1_dp, 0.5_dp, 0.1_dp, &
        0.99_dp, [0.05_dp, 0.1_dp, 0.0_dp], info)
    call check(info == err_velocity, 'NaN velocity')

    call check_pair(1.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 1.5_dp, 1.0_dp, 1.5_dp, 1.0_dp, info)
    call check(info == status_ok, 'valid pair')
    call check_pair(0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 1.5_dp, 1.0_dp, 1.5_dp, 1.0_dp, info)
    call check(info == err_separation, 'r = 0')
    call check_pair(1.0_dp, 0.0_dp, nan, 0.0_dp, 1.5_dp, 1.0_dp, 1.5_dp, 1.0_dp, info)
    call check(info == err_angles, 'theta NaN')
    call check_pair(1.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 1e300_dp, 1.0_dp, 1.5_dp, 1.0_dp, info)
    call check(info == err_axis_span, 'a_i = 1e300 against b = 1')
    call check_pair(1.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 1e300_dp, 1e300_dp, 2e300_dp, 1e300_dp, info)
    call check(info == status_ok, 'a pair of size 1e300 is fine')

    do code = -44, 2
        if (code == -19 .or. (code <= -31 .and. code >= -39)) then
            call check(status_text(code) == 'unknown status code', 'no text for an unused code')
        else
            call check(status_text(code) /= 'unknown status code', 'every code has a text')
        end if
    end do

    call passed('pyjam_checks')

contains

    subroutine sys(shape_id, nd, info_out)
        integer, intent(in) :: shape_id, nd
        integer, intent(out) :: info_out
        call check_system(shape_id, nd, n, rl, a, b, 10.0_dp, 0.0_dp, 0.3_dp, 1e-10_dp, 60, n, 10, 3, &
            state, 2 * n, 3, info_out)
    end subroutine sys

end program test_pyjam_checks
