!> Perram-Wertheim contact distance (pyjam_contact): exact cases, derivatives
!! by central differences, exact scale invariance, the convergence flag.
program test_pyjam_contact
    use pyjam_kinds, only: dp
    use pyjam_contact, only: pw_contact_distance, pw_coefficients, pw_maximize
    use testing, only: check, check_close, passed
    implicit none
    real(dp), parameter :: pi = acos(-1.0_dp), tol = 1e-10_dp
    real(dp) :: s, lam, dsdr(2), dti, dtj, s2, lam2, dsdr2(2), dti2, dtj2, h, sp, sm
    real(dp) :: r(2), na, nb, da, db, cab, lam0, proj(4), fstar
    integer :: it, it2, k, e

    ! two disks (a = b): sigma = (b_i + b_j) / 2 in every direction
    call pw_contact_distance(0.3_dp, -1.1_dp, 0.4_dp, 2.0_dp, 1.0_dp, 1.0_dp, 1.4_dp, 1.4_dp, &
        tol, 60, s, lam, it, dsdr, dti, dtj)
    call check_close(s, 1.2_dp, 1e-15_dp, 0.0_dp, 'disks: (b_i + b_j)/2')
    call check(abs(dti) < 1e-15_dp .and. abs(dtj) < 1e-15_dp, 'disks: no angular dependence')
    ! equal ellipses a = 2, b = 1, both along x: sigma = a along x, b along y
    call pw_contact_distance(1.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 2.0_dp, 1.0_dp, 2.0_dp, 1.0_dp, &
        tol, 60, s, lam, it, dsdr, dti, dtj)
    call check_close(s, 2.0_dp, 1e-14_dp, 0.0_dp, 'parallel ellipses, tip to tip')
    call pw_contact_distance(0.0_dp, 3.0_dp, 0.0_dp, 0.0_dp, 2.0_dp, 1.0_dp, 2.0_dp, 1.0_dp, &
        tol, 60, s, lam, it, dsdr, dti, dtj)
    call check_close(s, 1.0_dp, 1e-14_dp, 0.0_dp, 'parallel ellipses, side by side')
    ! crossed (T-shape along x): (a_i + b_j) / 2
    call pw_contact_distance(-5.0_dp, 0.0_dp, 0.0_dp, 0.5_dp * pi, 3.0_dp, 1.0_dp, 2.0_dp, 1.4_dp, &
        tol, 60, s, lam, it, dsdr, dti, dtj)
    call check_close(s, 0.5_dp * (3.0_dp + 1.4_dp), 1e-14_dp, 0.0_dp, 'crossed ellipses')

    ! derivatives by central differences, a generic pair
    r = [1.3_dp, 0.4_dp]
    call pw_contact_distance(r(1), r(2), 0.1_dp, 0.7_dp, 1.5_dp, 1.0_dp, 2.1_dp, 1.4_dp, &
        tol, 60, s, lam, it, dsdr, dti, dtj)
    call check(it >= 1 .and. it <= 60, 'converged')
    h = 1e-6_dp
    sp = sigma_at(r + [h, 0.0_dp], 0.1_dp, 0.7_dp)
    sm = sigma_at(r - [h, 0.0_dp], 0.1_dp, 0.7_dp)
    call check_close(dsdr(1), (sp - sm) / (2 * h), 0.0_dp, 1e-8_dp, 'd sigma / d r_x')
    sp = sigma_at(r + [0.0_dp, h], 0.1_dp, 0.7_dp)
    sm = sigma_at(r - [0.0_dp, h], 0.1_dp, 0.7_dp)
    call check_close(dsdr(2), (sp - sm) / (2 * h), 0.0_dp, 1e-8_dp, 'd sigma / d r_y')
    call check_close(dti, (sigma_at(r, 0.1_dp + h, 0.7_dp) - sigma_at(r, 0.1_dp - h, 0.7_dp)) / (2 * h), &
        0.0_dp, 1e-8_dp, 'd sigma / d theta_i')
    call check_close(dtj, (sigma_at(r, 0.1_dp, 0.7_dp + h) - sigma_at(r, 0.1_dp, 0.7_dp - h)) / (2 * h), &
        0.0_dp, 1e-8_dp, 'd sigma / d theta_j')

    ! scaling lengths by 2^e and r by 2^(e + 7), exact powers of two: bit for bit, even
    ! far outside [1e-30, 1e30] (sigma depends on r only through its direction, so
    ! d sigma / d r scales as 1 / |r|)
    do k = -3, 3
        e = 300 * k / 3
        call pw_contact_distance(scale(r(1), e + 7), scale(r(2), e + 7), 0.1_dp, 0.7_dp, scale(1.5_dp, e), &
            scale(1.0_dp, e), scale(2.1_dp, e), scale(1.4_dp, e), tol, 60, s2, lam2, it2, dsdr2, dti2, dtj2)
        call check(s2 == scale(s, e) .and. lam2 == lam .and. it2 == it, 'sigma scales exactly')
        call check(all(dsdr2 == scale(dsdr, -7)) .and. dti2 == scale(dti, e) .and. dtj2 == scale(dtj, e), &
            'derivatives scale exactly')
    end do

    ! the convergence flag: maxit = 1 on a pair that needs more -> iters = maxit + 1
    call pw_coefficients(1.0_dp, 2.0_dp, cos(0.3_dp), sin(0.3_dp), 5.0_dp, 1.0_dp, cos(1.4_dp), &
        sin(1.4_dp), 3.0_dp, 1.0_dp, na, nb, da, db, cab, lam0, proj)
    call pw_maximize(na, nb, da, db, cab, lam0, 1e-14_dp, 1, 0.0_dp, lam, fstar, it)
    call check(it == 2, 'maxit reached is flagged as maxit + 1')
    call pw_maximize(na, nb, da, db, cab, lam0, 1e-14_dp, 60, 0.0_dp, lam2, fstar, it2)
    call check(it2 >= 2 .and. it2 <= 60, 'the same pair converges with maxit = 60')

    call passed('pyjam_contact')

contains

    real(dp) function sigma_at(rr, ti, tj)
        real(dp), intent(in) :: rr(2), ti, tj
        real(dp) :: l, d(2), a, b
        integer :: n_
        call pw_contact_distance(rr(1), rr(2), ti, tj, 1.5_dp, 1.0_dp, 2.1_dp, 1.4_dp, 1e-14_dp, 60, &
            sigma_at, l, n_, d, a, b)
    end function sigma_at

end program test_pyjam_contact
