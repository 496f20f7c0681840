!> Exact periodic reductions (pyjam_periodic) for ordinary and far coordinates.
program test_pyjam_periodic
    use pyjam_kinds, only: dp
    use pyjam_periodic, only: far_image, centred_remainder, wrap_point, real_floor
    use testing, only: check, check_close, passed
    implicit none
    real(dp), parameter :: box = 6.049_dp
    real(dp) :: xs(9), x, r, dx, dy, xw, yw, xw2, yw2, g
    integer :: i

    xs = [0.0_dp, 0.5_dp * box, -0.5_dp * box, 3.7_dp, -1234.5678_dp, 1.31e10_dp, &
        1e300_dp, -1e300_dp, huge(1.0_dp)]
    do i = 1, size(xs)
        x = xs(i)
        r = centred_remainder(x, box)
        call check(r >= -0.5_dp * box .and. r < 0.5_dp * box, 'centred_remainder in [-L/2, L/2)')
        if (abs(x) < 1e6_dp) then
            ! exact remainder: x - r is a multiple of L up to the rounding of k L
            call check_close(x - r, box * anint((x - r) / box), 0.0_dp, 8 * spacing(abs(x) + box), &
                'centred_remainder = x - k L')
        end if
    end do
    ! exactness: the remainder of 7.5 L + 1/4 is the double nearest to it, computed without k L
    call check(centred_remainder(7.0_dp * box + 0.25_dp, box) == modulo(7.0_dp * box + 0.25_dp, box), &
        'centred_remainder of a positive value below L/2 is modulo()')

    call check(real_floor(-0.5_dp) == -1.0_dp .and. real_floor(2.0_dp) == 2.0_dp, 'real_floor small')
    call check(real_floor(1e300_dp) == 1e300_dp .and. real_floor(-3.0e10_dp - 0.5_dp) == -3.0e10_dp - 1.0_dp, &
        'real_floor beyond the default integer range')

    ! wrap_point: into [0, L]^2, and Lees-Edwards images wrap to the same point
    g = 0.37_dp
    call wrap_point(1.3_dp, 2.1_dp, box, g, xw, yw)
    call check(xw == 1.3_dp .and. yw == 2.1_dp, 'wrap_point leaves a point of the box alone')
    call wrap_point(1.3_dp + g * box + 2.0_dp * box, 2.1_dp + box, box, g, xw2, yw2)
    call check_close(xw2, xw, 0.0_dp, 1e-13_dp, 'wrap_point: x of the image across the top')
    call check_close(yw2, yw, 0.0_dp, 1e-13_dp, 'wrap_point: y of the image across the top')
    do i = 1, size(xs)
        call wrap_point(xs(i), -xs(i), box, g, xw, yw)
        call check(xw >= 0 .and. xw <= box .and. yw >= 0 .and. yw <= box, 'wrap_point of a far point')
    end do

    ! far_image: finite, reduced, also for separations near the overflow limit
    do i = 1, size(xs)
        dx = xs(i)
        dy = -0.5_dp * xs(i)
        call far_image(dx, dy, box, g * box)
        call check(abs(dx) <= 0.5_dp * box .and. abs(dy) <= 0.5_dp * box, 'far_image reduces')
    end do
    ! for g = 0 the far image is the exact remainder of each component
    dx = 1e300_dp
    dy = -1e300_dp
    call far_image(dx, dy, box, 0.0_dp)
    call check(dx == centred_remainder(1e300_dp, box) .and. dy == centred_remainder(-1e300_dp, box), &
        'far_image at g = 0 is exact')

    call passed('pyjam_periodic')
end program test_pyjam_periodic
