!> Energy, gradient and contact records (pyjam_interactions::evaluate,
!! evaluate_contacts) on small systems: exact two-disk values, finite
!! differences for all shapes, Newton's third law, contacts = gradient,
!! far coordinates, NaN refused.
program test_pyjam_interactions
    use pyjam_kinds, only: dp, i8
    use pyjam_interactions, only: evaluate, evaluate_contacts, n_sites, n_work_columns, &
        shape_disk, shape_dimer, shape_ellipse, n_contact_reals
    use pyjam_status, only: err_q
    use pyjam_periodic, only: wrap_point
    use, intrinsic :: ieee_arithmetic, only: ieee_value, ieee_quiet_nan
    use testing, only: check, check_close, passed
    implicit none
    integer, parameter :: n = 12
    real(dp), parameter :: box = 6.0_dp
    real(dp) :: q2(2, 2), g2(2, 2), e, r, hh
    integer :: shape

    call check(n_sites(shape_dimer, 5) == 10 .and. n_sites(shape_ellipse, 5) == 5, 'n_sites')
    call check(n_work_columns(shape_disk, 5) == 5 .and. n_work_columns(shape_dimer, 5) == 15 &
        .and. n_work_columns(shape_ellipse, 5) == 10, 'n_work_columns')

    ! two disks of diameters 1 and 1.4 at distance 1: V = (1/2)(1 - 1/1.2)^2, across the boundary
    q2 = reshape([0.2_dp, 3.0_dp, 5.2_dp, 3.0_dp], [2, 2])
    call energy_of(shape_disk, 2, 2, q2, [1.0_dp, 1.4_dp], [1.0_dp, 1.4_dp], 0.0_dp, e, g2)
    r = 1.0_dp
    hh = 1.0_dp - r / 1.2_dp
    call check_close(e, 0.5_dp * hh * hh, 1e-15_dp, 0.0_dp, 'two disks: energy')
    ! i sits at +1 from j through the boundary: dV/dx_i = -h / sigma (moving away lowers V)
    call check_close(g2(1, 1), -hh / 1.2_dp, 1e-14_dp, 0.0_dp, 'two disks: dV/dx_i')
    call check(g2(1, 1) == -g2(1, 2) .and. g2(2, 1) == 0.0_dp, 'two disks: third law')

    do shape = shape_disk, shape_ellipse
        call check_system(shape)
    end do
    call passed('pyjam_interactions')

contains

    subroutine energy_of(shp, nd, m, q, a, b, g, energy, grad, info_out)
        integer, intent(in) :: shp, nd, m
        real(dp), intent(in) :: q(nd, m), a(m), b(m), g
        real(dp), intent(out) :: energy, grad(nd, m)
        integer, intent(out), optional :: info_out
        real(dp) :: ref(2, 2 * m), g_ref(1), work(2, 3 * m), rl(m)
        integer :: pairs(2, 400), info
        integer(i8) :: state(3), stats(3)
        state = [-1_i8, 0_i8, 0_i8]
        stats = 0
        rl = 1.0_dp
        call evaluate(shp, nd, m, q, rl, a, b, box, g, 0.3_dp, 1e-12_dp, 60, ref, g_ref, 400, &
            pairs, state, work, stats, energy, grad, info)
        if (present(info_out)) then
            info_out = info
        else
            call check(info == 0, 'evaluate succeeds')
        end if
    end subroutine energy_of

    !> A dense random system of one shape: FD gradient, third law, contacts, far copy.
    subroutine check_system(shp)
        integer, intent(in) :: shp
        integer :: nd, i, k, info, nc, c
        real(dp) :: q(3, n), a(n), b(n), u(3, n), e0, ep, em, grad(3, n), gfd, gmax, g
        real(dp) :: qf(3, n), ef, gradf(3, n), acc(3, n), ref(2, 2 * n), g_ref(1), work(2, 3 * n)
        real(dp) :: creal(n_contact_reals, 200), rl(n)
        integer :: cint(4, 200), pairs(2, 400)
        integer(i8) :: state(3)
        character(len=8) :: name
        name = merge('disk    ', merge('dimer   ', 'ellipse ', shp == shape_dimer), shp == shape_disk)
        nd = merge(2, 3, shp == shape_disk)
        g = 0.29_dp
        call random_seed(put=[(777 + 13 * k + shp, k = 1, 64)])
        call random_number(u)
        b = merge(1.0_dp, 1.4_dp, mod([(i, i = 1, n)], 3) /= 0)
        a = merge(b, 1.5_dp * b, shp == shape_disk)
        q(1:2, :) = u(1:2, :) * box
        q(3, :) = u(3, :) * 6.0_dp
        call energy_of(shp, nd, n, q(1:nd, :), a, b, g, e0, grad(1:nd, :))
        call check(e0 > 0.05_dp, trim(name) // ': dense test system')
        gmax = maxval(abs(grad(1:nd, :)))
        do i = 1, n
            do k = 1, nd
                qf(1:nd, :) = q(1:nd, :)
                qf(k, i) = q(k, i) + 1e-6_dp
                call energy_of(shp, nd, n, qf(1:nd, :), a, b, g, ep, gradf(1:nd, :))
                qf(k, i) = q(k, i) - 1e-6_dp
                call energy_of(shp, nd, n, qf(1:nd, :), a, b, g, em, gradf(1:nd, :))
                gfd = (ep - em) / 2e-6_dp
                call check_close(grad(k, i), gfd, 0.0_dp, 1e-7_dp * gmax, trim(name) // ': gradient = FD')
            end do
        end do
        call check_close(sum(grad(1, :)), 0.0_dp, 0.0_dp, 1e-13_dp * sum(abs(grad(1, :))), &
            trim(name) // ': sum of x forces')
        call check_close(sum(grad(2, :)), 0.0_dp, 0.0_dp, 1e-13_dp * sum(abs(grad(2, :))), &
            trim(name) // ': sum of y forces')
        ! far coordinates give the energy of the wrapped configuration
        qf(1:nd, :) = q(1:nd, :)
        qf(1, :) = q(1, :) + 3.0e9_dp * box
        qf(2, :) = q(2, :) - 7.0e10_dp * box
        call energy_of(shp, nd, n, qf(1:nd, :), a, b, g, ef, gradf(1:nd, :))
        do i = 1, n
            call wrap_point(qf(1, i), qf(2, i), box, g, acc(1, i), acc(2, i))
        end do
        qf(1:2, :) = acc(1:2, :)
        call energy_of(shp, nd, n, qf(1:nd, :), a, b, g, ep, acc(1:nd, :))
        call check(ef == ep .and. all(gradf(1:nd, :) == acc(1:nd, :)), &
            trim(name) // ': far copy = its wrapped copy')
        ! the contact records reproduce the gradient
        state = [-1_i8, 0_i8, 0_i8]
        rl = 1.0_dp
        call evaluate_contacts(shp, nd, n, q(1:nd, :), rl, a, b, box, g, 0.3_dp, 1e-12_dp, 60, &
            ref, g_ref, 400, pairs, state, work, .true., 200, nc, cint, creal, info)
        call check(info == 0 .and. nc > 0 .and. nc <= 200, trim(name) // ': contacts')
        acc = 0.0_dp
        do c = 1, nc
            acc(1:2, cint(1, c)) = acc(1:2, cint(1, c)) - creal(1:2, c)
            acc(1:2, cint(2, c)) = acc(1:2, cint(2, c)) + creal(1:2, c)
            acc(3, cint(1, c)) = acc(3, cint(1, c)) - creal(6, c)
            acc(3, cint(2, c)) = acc(3, cint(2, c)) - creal(7, c)
        end do
        do i = 1, n
            do k = 1, nd
                call check_close(acc(k, i), grad(k, i), 0.0_dp, 1e-12_dp * gmax, &
                    trim(name) // ': contacts sum to the gradient')
            end do
        end do
        ! NaN coordinates are refused
        qf(1:nd, :) = q(1:nd, :)
        qf(nd, 5) = ieee_value(1.0_dp, ieee_quiet_nan)
        call energy_of(shp, nd, n, qf(1:nd, :), a, b, g, ef, gradf(1:nd, :), info)
        call check(info == err_q .and. ef == 0.0_dp, trim(name) // ': NaN refused')
    end subroutine check_system

end program test_pyjam_interactions
