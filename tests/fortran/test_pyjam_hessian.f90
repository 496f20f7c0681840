!> The exact Hessian (pyjam_hessian through the facade pyjam_api::hessian_coo):
!! its pair kernels decide overlaps and gradients as the energy kernels do,
!! the assembled Hessian is the central difference of the gradient (all
!! shapes, Lees-Edwards strain), exactly symmetric, the Hessian of far
!! coordinates is that of their wrapped image bit for bit, and the facade
!! refuses the old work layout, short buffers and NaN coordinates. The block
!! assembly (hessian_blocks) equals the COO Hessian in the scaled coordinates
!! in any block order, flags the contacts a pattern lacks, gives a positive
!! semi-definite Gauss-Newton matrix, splits off the rattlers, and refuses
!! invalid patterns, permutations and thresholds.
program test_pyjam_hessian
    use pyjam_kinds, only: dp, i8
    use pyjam_interactions, only: evaluate, n_sites, n_work_columns, shape_disk, shape_dimer, &
        shape_ellipse, disk_kernel, dimer_kernel, ellipse_kernel
    use pyjam_hessian, only: disk_pair_hessian, dimer_pair_hessian, ellipse_pair_hessian
    use pyjam_api, only: hessian_coo, hessian_blocks
    use pyjam_status, only: status_ok, err_work_size, err_nnz_size, err_q, err_pattern, err_perm, &
        err_threshold
    use pyjam_periodic, only: wrap_point
    use, intrinsic :: ieee_arithmetic, only: ieee_value, ieee_quiet_nan
    use testing, only: check, check_close, passed
    implicit none
    integer, parameter :: n = 12, maxp = 400
    real(dp), parameter :: box = 6.0_dp, gam = 0.29_dp
    integer :: shape

    call kernels_agree()
    do shape = shape_disk, shape_ellipse
        call check_system(shape)
    end do
    call passed('pyjam_hessian')

contains

    !> Random pairs: the Hessian kernels' overlap decision and first derivatives
    !! are those of the energy kernels (same hit, same dV/dp to rounding).
    subroutine kernels_agree()
        real(dp) :: u(8), dx, dy, ai, bi, aj, bj, ti, tj, di, dj, v, gx, gy, h, g2(2), gti, gtj
        real(dp) :: lam, wx, wy, gv(2), kv(2, 2), gp(4), kp(4, 4), oix, oiy, ojx, ojy, big, h2
        integer :: k, it, it2, hits
        logical :: hit, hit2, sing
        call random_seed(put=[(4242 + 11 * k, k = 1, 64)])
        hits = 0
        do k = 1, 3000
            call random_number(u)
            dx = 3.0_dp * (u(1) - 0.5_dp)
            dy = 3.0_dp * (u(2) - 0.5_dp)
            bi = 0.5_dp + u(3)
            bj = 0.5_dp + u(4)
            ai = bi * (1.0_dp + 2.0_dp * u(5))
            aj = bj * (1.0_dp + 2.0_dp * u(6))
            ti = 6.0_dp * u(7)
            tj = 6.0_dp * u(8)
            ! disks (and monomers)
            call disk_kernel(dx, dy, 0.5_dp * (bi + bj), hit, v, gx, gy, h)
            call disk_pair_hessian(dx, dy, 0.5_dp * (bi + bj), hit2, sing, gv, kv, h2)
            call check(hit .eqv. hit2 .and. .not. sing, 'disk kernels: same overlap decision')
            call check(gv(1) == gx .and. gv(2) == gy, 'disk kernels: the same dV/dr')
            call check(h2 == h, 'disk kernels: the same overlap h')
            ! dimer monomer pairs: offsets +-(a - b)/2 along u
            di = merge(0.5_dp, -0.5_dp, u(1) > 0.5_dp) * (min(ai, 2.0_dp * bi) - bi)
            dj = merge(0.5_dp, -0.5_dp, u(2) > 0.5_dp) * (min(aj, 2.0_dp * bj) - bj)
            call dimer_kernel(dx, dy, 0.5_dp * (bi + bj), di, cos(ti), sin(ti), dj, cos(tj), sin(tj), &
                hit, v, gx, gy, gti, gtj, h)
            oix = di * cos(ti)
            oiy = di * sin(ti)
            ojx = dj * cos(tj)
            ojy = dj * sin(tj)
            call dimer_pair_hessian(dx, dy, oix, oiy, ojx, ojy, 0.5_dp * (bi + bj), hit2, sing, gp, kp, h2)
            call check(hit .eqv. hit2, 'dimer kernels: same overlap decision')
            big = 1e-14_dp * (abs(gx) + abs(gy)) * (abs(di) + abs(dj) + 1.0_dp)
            call check(gp(1) == gx .and. gp(2) == gy, 'dimer kernels: the same dV/dr')
            call check_close(gp(3), gti, 0.0_dp, big, 'dimer kernels: dV/dtheta_i')
            call check_close(gp(4), gtj, 0.0_dp, big, 'dimer kernels: dV/dtheta_j')
            ! ellipses
            call ellipse_kernel(dx, dy, cos(ti), sin(ti), ai, bi, cos(tj), sin(tj), aj, bj, 1e-12_dp, 60, &
                hit, v, g2, gti, gtj, h, lam, wx, wy, it)
            call ellipse_pair_hessian(dx, dy, cos(ti), sin(ti), ai, bi, cos(tj), sin(tj), aj, bj, &
                1e-12_dp, 60, hit2, sing, gp, kp, it2, h2)
            call check(hit .eqv. hit2 .and. it == it2, 'ellipse kernels: same overlap decision')
            call check(.not. hit .or. h2 == h, 'ellipse kernels: the same overlap h')
            if (hit) hits = hits + 1
            big = 1e-13_dp * max(abs(g2(1)), abs(g2(2)), abs(gti), abs(gtj))
            call check_close(gp(1), g2(1), 0.0_dp, big, 'ellipse kernels: dV/dr_x')
            call check_close(gp(2), g2(2), 0.0_dp, big, 'ellipse kernels: dV/dr_y')
            call check_close(gp(3), gti, 0.0_dp, big, 'ellipse kernels: dV/dtheta_i')
            call check_close(gp(4), gtj, 0.0_dp, big, 'ellipse kernels: dV/dtheta_j')
        end do
        call check(hits > 300 .and. hits < 2700, 'kernels: overlapping and separate pairs sampled')
    end subroutine kernels_agree

    !> Workspace of the facade, fresh: (ref, g_ref, pairs, state, work).
    subroutine hessian_of(shp, nd, q, a, b, g, nnz, h, xi, xi_c, e_gg, e_ss, info, nwork_in, maxnnz_in)
        integer, intent(in) :: shp, nd
        real(dp), intent(in) :: q(nd, n), a(n), b(n), g
        integer, intent(out) :: nnz, info
        real(dp), intent(out) :: h(nd * n, nd * n), xi(nd, n), xi_c(nd, n), e_gg, e_ss
        integer, intent(in), optional :: nwork_in, maxnnz_in
        real(dp), allocatable :: ref(:, :), work(:, :), vals(:)
        integer, allocatable :: rows(:), cols(:)
        real(dp) :: g_ref(1)
        integer :: pairs(2, maxp), nwork, maxnnz, nsing, nfail, k
        integer(i8) :: state(3)
        nwork = n_work_columns(shp, n)
        if (present(nwork_in)) nwork = nwork_in
        maxnnz = 4 * nd * nd * maxp
        if (present(maxnnz_in)) maxnnz = maxnnz_in
        allocate(ref(2, n_sites(shp, n)), work(2, nwork), rows(maxnnz), cols(maxnnz), vals(maxnnz))
        state = [-1_i8, 0_i8, 0_i8]
        call hessian_coo(shp, nd, n, q, a, b, box, g, 0.3_dp, 1e-12_dp, 60, size(ref, 2), ref, &
            g_ref, maxp, pairs, 3, state, nwork, work, maxnnz, rows, cols, vals, nnz, xi, xi_c, &
            e_gg, e_ss, nsing, nfail, info)
        h = 0.0_dp
        if (info /= status_ok) return
        call check(nsing == 0 .and. nfail == 0, 'no singular pair, every PW solve converged')
        do k = 1, nnz
            h(rows(k) + 1, cols(k) + 1) = h(rows(k) + 1, cols(k) + 1) + vals(k)
        end do
    end subroutine hessian_of

    subroutine gradient_of(shp, nd, q, a, b, g, grad)
        integer, intent(in) :: shp, nd
        real(dp), intent(in) :: q(nd, n), a(n), b(n), g
        real(dp), intent(out) :: grad(nd, n)
        real(dp) :: ref(2, 2 * n), g_ref(1), work(2, 3 * n), rl(n), e
        integer :: pairs(2, maxp), info
        integer(i8) :: state(3), stats(3)
        state = [-1_i8, 0_i8, 0_i8]
        stats = 0
        rl = 1.0_dp
        call evaluate(shp, nd, n, q, rl, a, b, box, g, 0.3_dp, 1e-12_dp, 60, ref, g_ref, maxp, &
            pairs, state, work, stats, e, grad, info)
        call check(info == 0, 'evaluate succeeds')
    end subroutine gradient_of

    subroutine check_system(shp)
        integer, intent(in) :: shp
        integer :: nd, i, k, m, nnz, nnzf, info
        real(dp) :: q(3, n), a(n), b(n), u(3, n), qf(3, n), hmax, step
        real(dp) :: gp(3, n), gm(3, n), xi(3, n), xi_c(3, n), e_gg, e_ss
        real(dp) :: xif(3, n), xif_c(3, n), e_ggf, e_ssf
        real(dp), allocatable :: h(:, :), hf(:, :)
        character(len=8) :: name
        name = merge('disk    ', merge('dimer   ', 'ellipse ', shp == shape_dimer), shp == shape_disk)
        nd = merge(2, 3, shp == shape_disk)
        m = nd * n
        allocate(h(m, m), hf(m, m))
        call random_seed(put=[(991 + 17 * k + shp, k = 1, 64)])
        call random_number(u)
        b = merge(1.0_dp, 1.4_dp, mod([(i, i = 1, n)], 3) /= 0)
        a = merge(b, 1.5_dp * b, shp == shape_disk)
        q(1:2, :) = u(1:2, :) * box
        q(3, :) = u(3, :) * 6.0_dp
        call hessian_of(shp, nd, q(1:nd, :), a, b, gam, nnz, h, xi(1:nd, :), xi_c(1:nd, :), e_gg, e_ss, info)
        call check(info == status_ok .and. nnz > 0, trim(name) // ': Hessian computed')
        hmax = maxval(abs(h))
        call check(hmax > 0.1_dp, trim(name) // ': dense test system')
        if (shp == shape_dimer) then
            ! a monomer block J^T K J is symmetric only to rounding (its two triangles are
            ! different sums); disk and ellipse blocks are symmetric by construction
            call check(maxval(abs(h - transpose(h))) <= 1e-15_dp * hmax, trim(name) // ': symmetric')
        else
            call check(all(h == transpose(h)), trim(name) // ': exactly symmetric')
        end if
        ! central differences of the gradient, column by column
        step = 1e-6_dp
        do i = 1, n
            do k = 1, nd
                qf(1:nd, :) = q(1:nd, :)
                qf(k, i) = q(k, i) + step
                call gradient_of(shp, nd, qf(1:nd, :), a, b, gam, gp(1:nd, :))
                qf(k, i) = q(k, i) - step
                call gradient_of(shp, nd, qf(1:nd, :), a, b, gam, gm(1:nd, :))
                hf(:, nd * (i - 1) + k) = reshape((gp(1:nd, :) - gm(1:nd, :)) / (2.0_dp * step), [m])
            end do
        end do
        call check(maxval(abs(h - hf)) <= 1e-6_dp * hmax, trim(name) // ': Hessian = FD of the gradient')
        call check_blocks(shp, nd, q(1:nd, :), a, b, h, trim(name))
        ! far coordinates: the Hessian of the wrapped image, bit for bit
        qf(1:nd, :) = q(1:nd, :)
        qf(1, :) = q(1, :) + 3.0e9_dp * box
        qf(2, :) = q(2, :) - 7.0e10_dp * box
        call hessian_of(shp, nd, qf(1:nd, :), a, b, gam, nnzf, hf, xif(1:nd, :), xif_c(1:nd, :), &
            e_ggf, e_ssf, info)
        call check(info == status_ok, trim(name) // ': far copy computed')
        do i = 1, n
            call wrap_point(qf(1, i), qf(2, i), box, gam, u(1, i), u(2, i))
        end do
        qf(1:2, :) = u(1:2, :)
        call hessian_of(shp, nd, qf(1:nd, :), a, b, gam, nnz, h, xi(1:nd, :), xi_c(1:nd, :), e_gg, e_ss, info)
        call check(info == status_ok .and. nnz == nnzf .and. all(h == hf) .and. e_gg == e_ggf &
            .and. e_ss == e_ssf .and. all(xi(1:nd, :) == xif(1:nd, :)) &
            .and. all(xi_c(1:nd, :) == xif_c(1:nd, :)), trim(name) // ': far copy = its wrapped copy')
        ! the facade refuses the old work(2, 3n) layout (disks, ellipses), short buffers, NaN
        if (shp /= shape_dimer) then
            call hessian_of(shp, nd, q(1:nd, :), a, b, gam, nnz, h, xi(1:nd, :), xi_c(1:nd, :), e_gg, &
                e_ss, info, nwork_in=3 * n)
            call check(info == err_work_size .and. nnz == 0, trim(name) // ': work(2, 3n) refused')
        end if
        call hessian_of(shp, nd, q(1:nd, :), a, b, gam, nnz, h, xi(1:nd, :), xi_c(1:nd, :), e_gg, e_ss, &
            info, maxnnz_in=4 * nd * nd * maxp - 1)
        call check(info == err_nnz_size .and. nnz == 0 .and. all(xi(1:nd, :) == 0.0_dp), &
            trim(name) // ': short COO buffers refused')
        qf(1:nd, :) = q(1:nd, :)
        qf(nd, 5) = ieee_value(1.0_dp, ieee_quiet_nan)
        call hessian_of(shp, nd, qf(1:nd, :), a, b, gam, nnz, h, xi(1:nd, :), xi_c(1:nd, :), e_gg, e_ss, info)
        call check(info == err_q .and. nnz == 0 .and. e_gg == 0.0_dp, trim(name) // ': NaN refused')
    end subroutine check_system

    !> hessian_blocks at q (raw angles; the facade gets l theta with random l)
    !! against the dense COO Hessian h of the same state.
    subroutine check_blocks(shp, nd, q, a, b, h, name)
        integer, intent(in) :: shp, nd
        real(dp), intent(in) :: q(nd, n), a(n), b(n), h(nd * n, nd * n)
        character(len=*), intent(in) :: name
        real(dp), allocatable :: ref(:, :), work(:, :), hx(:, :, :), gx(:, :, :), pk(:, :), dense(:, :)
        real(dp), allocatable :: gdense(:, :)
        real(dp) :: g_ref(1), rl(n), qs(nd, n), u(n), sc(nd * n), hmax, gmax, x(nd * n), hbig
        integer :: pairs(2, maxp), perm(n), iperm(n), ap(n + 1), ai(n * n), hitp(maxp), slotp(maxp)
        integer :: iwork(n + maxp), rattler(n), npairs, nmiss, nsing, nfail, info, nnzb, k, i, j, p
        integer(i8) :: state(3)
        logical :: lst(n, n)
        allocate(ref(2, n_sites(shp, n)), work(2, n_work_columns(shp, n)), hx(nd, nd, n * n), &
            gx(nd, nd, n * n), pk(21, maxp), dense(nd * n, nd * n), gdense(nd * n, nd * n))
        call random_number(u)
        rl = 0.5_dp + 1.5_dp * u
        qs = q
        sc = 1.0_dp
        if (nd == 3) then
            qs(3, :) = rl * q(3, :)
            sc(3::3) = 1.0_dp / rl
        end if
        ! a random block order
        perm = [(k, k = 1, n)]
        do k = n, 2, -1
            call random_number(u(1))
            j = min(k, 1 + int(u(1) * real(k, dp)))
            i = perm(k)
            perm(k) = perm(j)
            perm(j) = i
        end do
        do k = 1, n
            iperm(perm(k)) = k
        end do
        ! first the diagonal pattern: every contact is missing
        state = [-1_i8, 0_i8, 0_i8]
        ap = [(k, k = 1, n + 1)]
        ai(1:n) = [(k, k = 1, n)]
        call hessian_blocks(shp, nd, n, qs, rl, a, b, box, gam, 0.3_dp, 1e-12_dp, 60, size(ref, 2), ref, &
            g_ref, maxp, pairs, 3, state, size(work, 2), work, 0, iperm, ap, n, ai(1:n), hx(:, :, 1:n), &
            gx(:, :, 1:n), pk, hitp, slotp, iwork, rattler, npairs, nmiss, nsing, nfail, hmax, gmax, info)
        call check(info == status_ok .and. nmiss > 0 .and. nmiss == count(hitp(1:npairs) == 1), &
            name // ': blocks: the contacts missing from a diagonal pattern are counted')
        ! the pattern of every listed pair (a superset of the contacts)
        lst = .false.
        do p = 1, npairs
            i = pairs(1, p)
            j = pairs(2, p)
            if (shp == shape_dimer) then
                i = (i + 1) / 2
                j = (j + 1) / 2
            end if
            lst(i, j) = .true.
            lst(j, i) = .true.
        end do
        nnzb = 0
        ap(1) = 1
        do k = 1, n
            do i = 1, k
                if (i == k .or. lst(perm(i), perm(k))) then
                    nnzb = nnzb + 1
                    ai(nnzb) = i
                end if
            end do
            ap(k + 1) = nnzb + 1
        end do
        call hessian_blocks(shp, nd, n, qs, rl, a, b, box, gam, 0.3_dp, 1e-12_dp, 60, size(ref, 2), ref, &
            g_ref, maxp, pairs, 3, state, size(work, 2), work, 0, iperm, ap, nnzb, ai(1:nnzb), &
            hx(:, :, 1:nnzb), gx(:, :, 1:nnzb), pk, hitp, slotp, iwork, rattler, npairs, nmiss, nsing, &
            nfail, hmax, gmax, info)
        call check(info == status_ok .and. nmiss == 0 .and. all(rattler == 0), name // ': blocks assembled')
        call to_dense(nd, perm, ap, ai, hx, dense)
        call to_dense(nd, perm, ap, ai, gx, gdense)
        hbig = maxval(abs(h))
        do j = 1, nd * n
            do i = 1, nd * n
                call check_close(dense(i, j), sc(i) * sc(j) * h(i, j), 0.0_dp, 1e-14_dp * hbig, &
                    name // ': block Hessian = COO Hessian, scaled')
            end do
        end do
        call check(hmax == maxval([(abs(dense(i, i)), i = 1, nd * n)]), name // ': hmax = max |diag|')
        call check(gmax == maxval([(abs(gdense(i, i)), i = 1, nd * n)]), name // ': gmax = max |diag|')
        do k = 1, 20
            call random_number(x)
            x = x - 0.5_dp
            call check(sum(x * matmul(gdense, x)) >= -1e-14_dp * gmax * sum(x * x), &
                name // ': Gauss-Newton matrix positive semi-definite')
        end do
        ! rattlers: with an absurd threshold every particle is one; its blocks are Gauss-Newton's
        call hessian_blocks(shp, nd, n, qs, rl, a, b, box, gam, 0.3_dp, 1e-12_dp, 60, size(ref, 2), ref, &
            g_ref, maxp, pairs, 3, state, size(work, 2), work, 1000, iperm, ap, nnzb, ai(1:nnzb), &
            hx(:, :, 1:nnzb), gx(:, :, 1:nnzb), pk, hitp, slotp, iwork, rattler, npairs, nmiss, nsing, &
            nfail, hmax, gmax, info)
        call check(info == status_ok .and. all(rattler == 1), name // ': all rattlers')
        call to_dense(nd, perm, ap, ai, hx, dense)
        call check(all(dense == gdense), name // ': rattlers take the Gauss-Newton blocks')
        ! refusals
        call hessian_blocks(shp, nd, n, qs, rl, a, b, box, gam, 0.3_dp, 1e-12_dp, 60, size(ref, 2), ref, &
            g_ref, maxp, pairs, 3, state, size(work, 2), work, -1, iperm, ap, nnzb, ai(1:nnzb), &
            hx(:, :, 1:nnzb), gx(:, :, 1:nnzb), pk, hitp, slotp, iwork, rattler, npairs, nmiss, nsing, &
            nfail, hmax, gmax, info)
        call check(info == err_threshold, name // ': a negative threshold refused')
        iperm(2) = iperm(1)
        call hessian_blocks(shp, nd, n, qs, rl, a, b, box, gam, 0.3_dp, 1e-12_dp, 60, size(ref, 2), ref, &
            g_ref, maxp, pairs, 3, state, size(work, 2), work, 0, iperm, ap, nnzb, ai(1:nnzb), &
            hx(:, :, 1:nnzb), gx(:, :, 1:nnzb), pk, hitp, slotp, iwork, rattler, npairs, nmiss, nsing, &
            nfail, hmax, gmax, info)
        call check(info == err_perm, name // ': a repeated block in iperm refused')
        iperm(2) = iperm(perm(2))
        do k = 1, n
            iperm(perm(k)) = k
        end do
        ai(1) = 2
        call hessian_blocks(shp, nd, n, qs, rl, a, b, box, gam, 0.3_dp, 1e-12_dp, 60, size(ref, 2), ref, &
            g_ref, maxp, pairs, 3, state, size(work, 2), work, 0, iperm, ap, nnzb, ai(1:nnzb), &
            hx(:, :, 1:nnzb), gx(:, :, 1:nnzb), pk, hitp, slotp, iwork, rattler, npairs, nmiss, nsing, &
            nfail, hmax, gmax, info)
        call check(info == err_pattern, name // ': an invalid pattern refused')

    end subroutine check_blocks

    !> The dense symmetric matrix of a block pattern (ap, ai, x) permuted by perm.
    subroutine to_dense(nd, perm, ap, ai, x, d)
        integer, intent(in) :: nd, perm(n), ap(n + 1), ai(*)
        real(dp), intent(in) :: x(nd, nd, *)
        real(dp), intent(out) :: d(nd * n, nd * n)
        integer :: kk, pp, oi, ok, c1, c2
        d = 0.0_dp
        do kk = 1, n
            ok = perm(kk)
            do pp = ap(kk), ap(kk + 1) - 1
                oi = perm(ai(pp))
                do c2 = 1, nd
                    do c1 = 1, nd
                        d(nd * (oi - 1) + c1, nd * (ok - 1) + c2) = x(c1, c2, pp)
                        d(nd * (ok - 1) + c2, nd * (oi - 1) + c1) = x(c1, c2, pp)
                    end do
                end do
            end do
        end do
    end subroutine to_dense

end program test_pyjam_hessian
