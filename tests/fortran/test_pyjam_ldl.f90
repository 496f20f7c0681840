!> The sparse block LDL^T (pyjam_ldl through the facade pyjam_api::ldl_*):
!! for block sizes 1, 2, 3 and random patterns and orderings, L D L^T
!! reproduces the permuted A + shift I, the inertia is that of a matrix built
!! congruent to a known diagonal, solves have a small residual, the
!! direction of the most negative pivot has v^T A v = that pivot, a numeric
!! refactorization on a kept analysis equals a fresh one bit for bit, the
!! block product equals the dense one, and the facade refuses invalid
!! patterns, permutations, block sizes and analyses and reports a zero pivot.
program test_pyjam_ldl
    use pyjam_kinds, only: dp, i8
    use pyjam_api, only: ldl_analyse, ldl_factor, ldl_solve, ldl_direction, ldl_matvec, ldl_order
    use pyjam_status, only: status_ok, err_pattern, err_perm, err_block_size, err_analysis, &
        err_factor_size
    use testing, only: check, check_close, passed
    implicit none
    integer, parameter :: n = 40
    integer :: nb, trial

    do nb = 1, 3
        do trial = 1, 4
            call check_random(nb, trial)
        end do
    end do
    do nb = 2, 3
        call check_semidefinite(nb)
    end do
    call check_refusals()
    call check_order()
    call passed('pyjam_ldl')

contains

    !> A = T E T^T: T unit lower triangular with random sparse blocks, E
    !! diagonal with `nneg` negative entries (so A has exactly nneg negative
    !! eigenvalues), in a random symmetric order of the blocks.
    subroutine make_matrix(nb, seed, nneg, a)
        integer, intent(in) :: nb, seed, nneg
        real(dp), intent(out) :: a(nb * n, nb * n)
        real(dp) :: t(nb * n, nb * n), e(nb * n), u(3)
        integer :: i, j, k, m, r, c
        m = nb * n
        call random_seed(put=[(seed + 7 * k, k = 1, 64)])
        t = 0.0_dp
        do i = 1, m
            t(i, i) = 1.0_dp
        end do
        do j = 1, n
            do k = 1, 2                      ! two random blocks below the diagonal per column
                call random_number(u)
                i = j + 1 + int(u(1) * real(n - j, dp))
                if (i > n) cycle
                do c = 1, nb
                    do r = 1, nb
                        call random_number(u)
                        t(nb * (i - 1) + r, nb * (j - 1) + c) = 2.0_dp * u(1) - 1.0_dp
                    end do
                end do
            end do
        end do
        do i = 1, m
            call random_number(u)
            e(i) = 0.5_dp + u(1)
        end do
        do k = 1, nneg
            call random_number(u)
            i = 1 + int(u(1) * real(m, dp))
            i = min(i, m)
            do while (e(i) < 0.0_dp)
                i = mod(i, m) + 1
            end do
            e(i) = -e(i)
        end do
        do j = 1, m
            do i = 1, m
                a(i, j) = sum(t(i, :) * e * t(j, :))
            end do
        end do
        a = 0.5_dp * (a + transpose(a))
    end subroutine make_matrix

    !> A random permutation perm (position -> block) and its inverse.
    subroutine random_perm(perm, iperm)
        integer, intent(out) :: perm(n), iperm(n)
        real(dp) :: u
        integer :: k, j, tmp
        perm = [(k, k = 1, n)]
        do k = n, 2, -1
            call random_number(u)
            j = 1 + int(u * real(k, dp))
            j = min(j, k)
            tmp = perm(k)
            perm(k) = perm(j)
            perm(j) = tmp
        end do
        do k = 1, n
            iperm(perm(k)) = k
        end do
    end subroutine random_perm

    !> The upper block pattern of the permuted dense matrix (blocks with any
    !! nonzero, the diagonal always) and its values.
    subroutine to_blocks(nb, a, perm, ap, ai, ax, nnzb)
        integer, intent(in) :: nb, perm(n)
        real(dp), intent(in) :: a(nb * n, nb * n)
        integer, intent(out) :: ap(n + 1), ai(n * n), nnzb
        real(dp), intent(out) :: ax(nb, nb, n * n)
        integer :: i, k, oi, ok
        nnzb = 0
        ap(1) = 1
        do k = 1, n
            ok = perm(k)
            do i = 1, k
                oi = perm(i)
                if (i == k .or. any(a(nb * (oi - 1) + 1:nb * oi, nb * (ok - 1) + 1:nb * ok) /= 0.0_dp)) then
                    nnzb = nnzb + 1
                    ai(nnzb) = i
                    ax(:, :, nnzb) = a(nb * (oi - 1) + 1:nb * oi, nb * (ok - 1) + 1:nb * ok)
                end if
            end do
            ap(k + 1) = nnzb + 1
        end do
    end subroutine to_blocks

    subroutine check_random(nb, trial)
        integer, intent(in) :: nb, trial
        real(dp), allocatable :: a(:, :), a2(:, :), ax(:, :, :), ax2(:, :, :), lx(:, :, :), lx2(:, :, :)
        real(dp), allocatable :: dl(:, :, :), dpiv(:, :), y(:, :, :), lfull(:, :), ap_(:, :)
        real(dp), allocatable :: dl2(:, :, :), dpiv2(:, :)
        real(dp) :: b(nb, n), x(nb, n), r(nb, n), v(nb, n), av(nb, n), yv(nb, n), pivot, shift, amax
        integer :: perm(n), iperm(n), ap(n + 1), parent(n), lp(n + 1), iwork(3 * n), nnzb, nnzl
        integer, allocatable :: ai(:), li(:), li2(:)
        integer :: nneg, zpiv, info, want, m, k, p, i, c, oi, ok
        character(len=16) :: tag
        write (tag, '(a, i0, a, i0)') 'nb ', nb, ' trial ', trial
        m = nb * n
        allocate(a(m, m), a2(m, m), ax(nb, nb, n * n), ax2(nb, nb, n * n), ai(n * n))
        want = merge(0, 3 * trial - 2, trial == 1)
        call make_matrix(nb, 100 * nb + trial, want, a)
        call random_perm(perm, iperm)
        call to_blocks(nb, a, perm, ap, ai, ax, nnzb)
        call check(nnzb > n .and. nnzb < n * (n + 1) / 2, trim(tag) // ': a sparse test matrix')
        call ldl_analyse(n, ap, nnzb, ai(1:nnzb), parent, lp, iwork(1:2 * n), info)
        call check(info == status_ok, trim(tag) // ': analysed')
        nnzl = lp(n + 1) - 1
        allocate(li(max(nnzl, 1)), lx(nb, nb, max(nnzl, 1)), dl(nb, nb, n), dpiv(nb, n), &
            y(nb, nb, n), li2(max(nnzl, 1)), lx2(nb, nb, max(nnzl, 1)), dl2(nb, nb, n), dpiv2(nb, n))
        shift = 0.0_dp
        if (trial == 4) shift = 0.25_dp
        call ldl_factor(nb, n, ap, nnzb, ai(1:nnzb), ax(:, :, 1:nnzb), shift, 0.0_dp, parent, lp, nnzl, &
            li(1:nnzl), lx(:, :, 1:nnzl), dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == status_ok .and. zpiv == 0, trim(tag) // ': factorized')
        if (trial /= 4) call check(nneg == want, trim(tag) // ': inertia = that of the congruent diagonal')
        ! L D L^T (scalar: L l diag(d) l^T L^T) = P (A + shift I) P^T
        allocate(lfull(m, m), ap_(m, m))
        lfull = 0.0_dp
        do k = 1, n
            lfull(nb * (k - 1) + 1:nb * k, nb * (k - 1) + 1:nb * k) = dl(:, :, k)
            do p = lp(k), lp(k + 1) - 1
                i = li(p)
                lfull(nb * (i - 1) + 1:nb * i, nb * (k - 1) + 1:nb * k) = lx(:, :, p)
            end do
        end do
        do k = 1, n
            ok = perm(k)
            do i = 1, n
                oi = perm(i)
                ap_(nb * (i - 1) + 1:nb * i, nb * (k - 1) + 1:nb * k) = &
                    a(nb * (oi - 1) + 1:nb * oi, nb * (ok - 1) + 1:nb * ok)
            end do
        end do
        do c = 1, m
            ap_(c, c) = ap_(c, c) + shift
        end do
        amax = maxval(abs(a))
        do c = 1, m
            do i = 1, m
                r(1, 1) = sum(lfull(i, :) * reshape(dpiv, [m]) * lfull(c, :))
                call check_close(r(1, 1), ap_(i, c), 0.0_dp, 1e-11_dp * amax, trim(tag) // ': L D L^T = P A P^T')
            end do
        end do
        ! solve and the block product
        call random_number(b)
        call ldl_solve(nb, n, perm, lp, nnzl, li(1:nnzl), lx(:, :, 1:nnzl), dl, dpiv, b, x, yv, info)
        call check(info == status_ok, trim(tag) // ': solved')
        call ldl_matvec(nb, n, perm, ap, nnzb, ai(1:nnzb), ax(:, :, 1:nnzb), shift, x, r, info)
        call check(info == status_ok, trim(tag) // ': product')
        call check(maxval(abs(r - b)) < 1e-9_dp * maxval(abs(b)) * amax * maxval(abs(x)) + 1e-9_dp, &
            trim(tag) // ': (A + shift I) x = b')
        do c = 1, m
            a2(c, 1) = sum((a(c, :) + merge(shift, 0.0_dp, [(i, i = 1, m)] == c)) * reshape(x, [m]))
        end do
        call check(maxval(abs(reshape(r, [m]) - a2(:, 1))) < 1e-12_dp * amax * maxval(abs(x)), &
            trim(tag) // ': block product = dense product')
        ! negative curvature: v^T A v = the most negative pivot
        call ldl_direction(nb, n, perm, lp, nnzl, li(1:nnzl), lx(:, :, 1:nnzl), dl, dpiv, v, yv, pivot, info)
        call check(info == status_ok .and. pivot == minval(dpiv), trim(tag) // ': direction computed')
        if (nneg > 0) then
            call ldl_matvec(nb, n, perm, ap, nnzb, ai(1:nnzb), ax(:, :, 1:nnzb), shift, v, av, info)
            call check(pivot < 0.0_dp, trim(tag) // ': a negative pivot')
            call check_close(sum(v * av), pivot, 1e-9_dp, 0.0_dp, trim(tag) // ': v^T A v = pivot')
        else
            call check(all(v == 0.0_dp), trim(tag) // ': no negative pivot, v = 0')
        end if
        ! new values on the same pattern: refactorization on the kept analysis = fresh
        ax2(:, :, 1:nnzb) = 1.5_dp * ax(:, :, 1:nnzb)
        do k = 1, n
            p = ap(k + 1) - 1
            do c = 1, nb
                ax2(c, c, p) = ax2(c, c, p) + 0.125_dp
            end do
        end do
        call ldl_factor(nb, n, ap, nnzb, ai(1:nnzb), ax2(:, :, 1:nnzb), shift, 0.0_dp, parent, lp, nnzl, &
            li(1:nnzl), lx(:, :, 1:nnzl), dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == status_ok .and. zpiv == 0, trim(tag) // ': refactorized')
        parent = -7
        lp = -7
        call ldl_analyse(n, ap, nnzb, ai(1:nnzb), parent, lp, iwork(1:2 * n), info)
        call ldl_factor(nb, n, ap, nnzb, ai(1:nnzb), ax2(:, :, 1:nnzb), shift, 0.0_dp, parent, lp, nnzl, &
            li2(1:nnzl), lx2(:, :, 1:nnzl), dl2, dpiv2, y, iwork, k, zpiv, info)
        call check(info == status_ok .and. k == nneg, trim(tag) // ': fresh factorization')
        call check(all(li2(1:nnzl) == li(1:nnzl)) .and. all(lx2(:, :, 1:nnzl) == lx(:, :, 1:nnzl)) &
            .and. all(dpiv2 == dpiv) .and. all(dl2 == dl), &
            trim(tag) // ': refactorization = fresh factorization, bit for bit')
    end subroutine check_random

    !> A = J^T J + 1e-12 max(diag) I, J of rank far below n nb (an unjammed
    !! packing's Hessian: a few contacts, most blocks zero): positive definite,
    !! so no pivot may come out negative (a kernel that inverts the diagonal
    !! blocks explicitly gave negative pivots of -1e-5 here).
    subroutine check_semidefinite(nb)
        integer, intent(in) :: nb
        real(dp) :: a(nb * n, nb * n), jrow(nb * n), u(2 * nb + 2), shift, lx(nb, nb, n * n)
        real(dp) :: ax(nb, nb, n * n), dl(nb, nb, n), dpiv(nb, n), y(nb, nb, n)
        integer :: perm(n), iperm(n), ap(n + 1), ai(n * n), parent(n), lp(n + 1), iwork(3 * n), li(n * n)
        integer :: nnzb, k, i, j, c, info, nneg, zpiv
        call random_seed(put=[(3 + 5 * k + nb, k = 1, 64)])
        a = 0.0_dp
        do k = 1, n / 4                   ! n/4 contacts between random blocks
            call random_number(u)
            i = min(n, 1 + int(u(1) * n))
            j = min(n, 1 + int(u(2) * n))
            if (i == j) cycle
            jrow = 0.0_dp
            do c = 1, nb
                jrow(nb * (i - 1) + c) = u(2 + c) - 0.5_dp
                jrow(nb * (j - 1) + c) = -(u(2 + c) - 0.5_dp)
            end do
            do c = 1, nb * n
                a(:, c) = a(:, c) + jrow * jrow(c)
            end do
        end do
        shift = 1e-12_dp * maxval([(a(c, c), c = 1, nb * n)])
        call random_perm(perm, iperm)
        call to_blocks(nb, a, perm, ap, ai, ax, nnzb)
        call ldl_analyse(n, ap, nnzb, ai(1:nnzb), parent, lp, iwork(1:2 * n), info)
        call ldl_factor(nb, n, ap, nnzb, ai(1:nnzb), ax(:, :, 1:nnzb), shift, 0.0_dp, parent, lp, &
            lp(n + 1) - 1, li(1:lp(n + 1) - 1), lx(:, :, 1:lp(n + 1) - 1), dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == status_ok .and. zpiv == 0, 'semi-definite: factorized')
        call check(nneg == 0 .and. minval(dpiv) > 0.0_dp, 'semi-definite + shift: no negative pivot')
    end subroutine check_semidefinite

    !> The minimum degree order: a permutation; a star's leaves go first and
    !! its centre last; a path is eliminated from an end without fill; edges
    !! outside 1..n and a wrong bit-set size are refused.
    subroutine check_order()
        integer, parameter :: m = 70                   ! more than 64: two words per bit set
        integer :: edges(2, m - 1), perm(m), iwork(2 * m), info, k
        integer(i8) :: bits(2, m)
        logical :: seen(m)
        edges(1, :) = 5
        edges(2, :) = [(k, k = 1, 4), (k, k = 6, m)]
        call ldl_order(m, m - 1, edges, 2, bits, iwork, perm, info)
        seen = .false.
        do k = 1, m
            if (perm(k) >= 1 .and. perm(k) <= m) seen(perm(k)) = .true.
        end do
        call check(info == status_ok .and. all(seen), 'order: a permutation')
        call check(perm(m) == 5 .or. perm(m - 1) == 5, 'order: the star''s centre among the last two')
        edges(1, :) = [(k, k = 1, m - 1)]
        edges(2, :) = [(k, k = 2, m)]
        call ldl_order(m, m - 1, edges, 2, bits, iwork, perm, info)
        call check(info == status_ok .and. perm(1) == 1 .and. perm(2) == 2, 'order: a path from its end')
        edges(2, 3) = m + 1
        call ldl_order(m, m - 1, edges, 2, bits, iwork, perm, info)
        call check(info == err_perm, 'order: an edge outside 1..n refused')
        edges(2, 3) = 4
        call ldl_order(m, m - 1, edges, 1, bits(1:1, :), iwork, perm, info)
        call check(info == err_perm, 'order: a wrong number of words refused')
    end subroutine check_order

    subroutine check_refusals()
        integer, parameter :: nb = 2
        real(dp) :: ax(nb, nb, 3), dl(nb, nb, n), dpiv(nb, n), y(nb, nb, n)
        real(dp) :: lx(nb, nb, 1), b(nb, n), x(nb, n), yv(nb, n)
        integer :: ap(n + 1), ai(n + 1), parent(n), lp(n + 1), iwork(3 * n), perm(n), li(1)
        integer :: info, nneg, zpiv, k
        real(dp), allocatable :: axd(:, :, :), ax4(:, :, :), dl4(:, :, :), dpiv4(:, :)
        real(dp), allocatable :: y4(:, :, :), lx4(:, :, :)
        ! a diagonal pattern (every column holds its diagonal block only)
        ap = [(k, k = 1, n + 1)]
        ai(1:n) = [(k, k = 1, n)]
        perm = [(k, k = 1, n)]
        call ldl_analyse(n, ap, n, ai(1:n), parent, lp, iwork(1:2 * n), info)
        call check(info == status_ok .and. lp(n + 1) == 1 .and. all(parent == 0), 'diagonal pattern analysed')
        allocate(axd(nb, nb, n))
        axd = 0.0_dp
        do k = 1, n
            axd(1, 1, k) = 1.0_dp
            axd(2, 2, k) = real(k, dp)
        end do
        axd(2, 2, 7) = 0.0_dp
        call ldl_factor(nb, n, ap, n, ai(1:n), axd, 0.0_dp, 0.0_dp, parent, lp, 0, li(1:0), lx(:, :, 1:0), &
            dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == status_ok .and. zpiv == 7, 'a zero pivot is reported with its block column')
        axd(2, 2, 7) = -2.0_dp
        call ldl_factor(nb, n, ap, n, ai(1:n), axd, 0.0_dp, 0.0_dp, parent, lp, 0, li(1:0), lx(:, :, 1:0), &
            dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == status_ok .and. zpiv == 0 .and. nneg == 1, 'one negative pivot counted')
        call ldl_factor(nb, n, ap, n, ai(1:n), axd, 0.0_dp, 3.0_dp, parent, lp, 0, li(1:0), lx(:, :, 1:0), &
            dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == status_ok .and. nneg == 0, 'pivots above -neg_tol are not counted')
        ! invalid patterns: a row below the diagonal, the diagonal missing, rows not ascending
        ai(3) = 4
        call ldl_analyse(n, ap, n, ai(1:n), parent, lp, iwork(1:2 * n), info)
        call check(info == err_pattern, 'a block below the diagonal refused')
        ai(3) = 3
        ap(n + 1) = n
        call ldl_analyse(n, ap, n, ai(1:n), parent, lp, iwork(1:2 * n), info)
        call check(info == err_pattern, 'ap(n + 1) /= nnzb + 1 refused')
        ap = [(k, k = 1, n + 1)]
        ap(3:n + 1) = ap(3:n + 1) + 1
        ai(1:n + 1) = [1, 2, 2, (k, k = 3, n)]
        call ldl_analyse(n, ap, n + 1, ai(1:n + 1), parent, lp, iwork(1:2 * n), info)
        call check(info == err_pattern, 'a repeated block row refused')
        ! block size, analysis, factor size, permutation
        ap = [(k, k = 1, n + 1)]
        ai(1:n) = [(k, k = 1, n)]
        allocate(ax4(4, 4, n), dl4(4, 4, n), dpiv4(4, n), y4(4, 4, n), lx4(4, 4, 1))
        ax4 = 1.0_dp
        call ldl_factor(4, n, ap, n, ai(1:n), ax4, 0.0_dp, 0.0_dp, parent, lp, 0, li(1:0), lx4(:, :, 1:0), &
            dl4, dpiv4, y4, iwork, nneg, zpiv, info)
        call check(info == err_block_size, 'block size 4 refused')
        parent(5) = 3
        call ldl_factor(nb, n, ap, n, ai(1:n), axd, 0.0_dp, 0.0_dp, parent, lp, 0, li(1:0), lx(:, :, 1:0), &
            dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == err_analysis, 'an elimination tree pointing down refused')
        parent = 0
        lp(n + 1) = 2
        call ldl_factor(nb, n, ap, n, ai(1:n), axd, 0.0_dp, 0.0_dp, parent, lp, 0, li(1:0), lx(:, :, 1:0), &
            dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == err_factor_size, 'a factor smaller than lp(n + 1) - 1 blocks refused')
        ! an analysis of another pattern: the factor would overflow a column of L
        ap(1:3) = [1, 2, 4]
        ap(4:n + 1) = [(k + 1, k = 4, n + 1)]
        ai(1:n + 1) = [1, 1, 2, (k, k = 3, n)]
        ax = 0.0_dp
        lp = 1
        call ldl_factor(nb, n, ap, n + 1, ai(1:n + 1), axd, 0.0_dp, 0.0_dp, parent, lp, 0, li(1:0), &
            lx(:, :, 1:0), dl, dpiv, y, iwork, nneg, zpiv, info)
        call check(info == err_analysis, 'the analysis of another pattern refused')
        lp = 1
        perm(4) = n + 1
        b = 1.0_dp
        call ldl_solve(nb, n, perm, lp, 0, li(1:0), lx(:, :, 1:0), dl, dpiv, b, x, yv, info)
        call check(info == err_perm .and. all(x == 0.0_dp), 'a permutation out of range refused')
    end subroutine check_refusals

end program test_pyjam_ldl
