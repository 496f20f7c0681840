!> Minimum image and Verlet lists (pyjam_neighbours): fast and far paths,
!! the cell list against all pairs, validity and overflow of the list.
program test_pyjam_neighbours
    use pyjam_kinds, only: dp, i8
    use pyjam_neighbours, only: min_image, pairs_valid, build_pairs, update_pairs
    use, intrinsic :: ieee_arithmetic, only: ieee_value, ieee_quiet_nan
    use testing, only: check, check_close, passed
    implicit none
    integer, parameter :: n = 400
    real(dp) :: box, g, dx, dy, ex, ey, pos(2, n), ext(n), ref(2, n), g_ref(1)
    real(dp) :: u(2)
    integer :: k, maxp, info
    integer(i8) :: np, state(3)
    integer, allocatable :: pairs(:, :)

    box = 23.0_dp
    g = 0.37_dp
    ! --- min_image -------------------------------------------------------
    call random_seed(put=[(12345 + 7 * k, k = 1, 64)])
    do k = 1, 1000
        call random_number(u)
        dx = (u(1) - 0.5_dp) * 6.0_dp * box
        dy = (u(2) - 0.5_dp) * 6.0_dp * box
        ex = dx
        ey = dy
        call min_image(ex, ey, box, 1.0_dp / box, g * box)
        call check(abs(ex) <= 0.5_dp * box .and. abs(ey) <= 0.5_dp * box, 'min_image reduces')
        ! an image of the same separation: (dx + g L + m L, dy + L)
        dx = dx + g * box + 3.0_dp * box
        dy = dy + box
        call min_image(dx, dy, box, 1.0_dp / box, g * box)
        call check_close(dx, ex, 0.0_dp, 1e-12_dp, 'min_image: Lees-Edwards image, x')
        call check_close(dy, ey, 0.0_dp, 1e-12_dp, 'min_image: Lees-Edwards image, y')
    end do
    ! far path (beyond 2^29 L) and the boundary between the paths
    do k = -3, 3
        dx = 2.0_dp**29 * box + k * spacing(2.0_dp**29 * box)
        dy = 0.25_dp
        call min_image(dx, dy, box, 1.0_dp / box, 0.0_dp)
        call check(abs(dx) <= 0.5_dp * box .and. dy == 0.25_dp, 'min_image near 2^29 L')
    end do
    dx = 1e300_dp
    dy = -1e300_dp
    call min_image(dx, dy, box, 1.0_dp / box, g * box)
    call check(abs(dx) <= 0.5_dp * box .and. abs(dy) <= 0.5_dp * box, 'min_image of 1e300')
    dx = ieee_nan()
    dy = 1.0_dp
    call min_image(dx, dy, box, 1.0_dp / box, g * box)
    call check(dx /= dx, 'min_image of NaN is NaN (no crash)')

    ! --- build_pairs against all pairs ------------------------------------
    call random_number(pos)
    pos = pos * box
    ext = 1.0_dp
    ext(1:n:3) = 1.4_dp
    call compare_with_all_pairs(n, pos, 0.3_dp, 'random positions')
    ! the same positions moved by many box lengths: the same pairs
    call compare_with_all_pairs(n, pos + 1.0e6_dp * box, 0.3_dp, 'positions 1e6 L away')
    ! a small box (fewer than 3 cells: the all-pairs fallback)
    box = 4.5_dp
    call compare_with_all_pairs(20, pos(:, 1:20) * (4.5_dp / 23.0_dp), 0.2_dp, 'small box')
    box = 23.0_dp
    ! far coordinates (the old cell index overflowed at 2^31 L): no crash, all pairs found
    call compare_with_all_pairs(n, pos + 1.0e12_dp, 0.3_dp, 'positions near 1e12')

    ! --- update_pairs: overflow, validity ----------------------------------
    maxp = 5
    allocate(pairs(2, maxp))
    state = [-1_i8, 0_i8, 0_i8]
    call update_pairs(n, 2, pos, ext, 1, box, g, 0.3_dp, ref, g_ref, maxp, pairs, state, info)
    call check(info == 1 .and. state(1) == -1 .and. state(3) > maxp, 'update_pairs reports a full list')
    np = state(3)
    deallocate(pairs)
    maxp = int(np)
    allocate(pairs(2, maxp))
    call update_pairs(n, 2, pos, ext, 1, box, g, 0.3_dp, ref, g_ref, maxp, pairs, state, info)
    call check(info == 0 .and. state(1) == np .and. state(2) == 2, 'update_pairs builds when it fits')
    call check(pairs_valid(n, 2, pos, ref, box, g, g_ref(1), 0.3_dp), 'fresh list valid')
    pos(1, 7) = pos(1, 7) + 0.2_dp
    call check(pairs_valid(n, 2, pos, ref, box, g, g_ref(1), 0.3_dp), 'one move within the skin')
    pos(2, 9) = pos(2, 9) + 0.2_dp
    call check(.not. pairs_valid(n, 2, pos, ref, box, g, g_ref(1), 0.3_dp), 'two moves beyond the skin')
    pos(2, 9) = pos(2, 9) - 0.2_dp
    call check(.not. pairs_valid(n, 2, pos, ref, box, g + 0.02_dp, g_ref(1), 0.3_dp), &
        'a strain change beyond the skin')
    ref(1, 3) = ieee_nan()
    call check(.not. pairs_valid(n, 2, pos, ref, box, g, g_ref(1), 0.3_dp), 'a NaN reference is invalid')

    call passed('pyjam_neighbours')

contains

    real(dp) function ieee_nan()
        ieee_nan = ieee_value(1.0_dp, ieee_quiet_nan)
    end function ieee_nan

    !> The cell-list build finds exactly the pairs within (e_i + e_j)/2 + skin.
    subroutine compare_with_all_pairs(np_, p, skin, what)
        integer, intent(in) :: np_
        real(dp), intent(in) :: p(2, np_), skin
        character(len=*), intent(in) :: what
        integer, allocatable :: list(:, :)
        logical :: found(np_, np_)
        integer :: i, j, m, cnt
        integer(i8) :: npairs
        real(dp) :: sx, sy, cut
        allocate(list(2, 20 * np_))
        call build_pairs(np_, 2, p, ext(1:np_), 1, box, g, skin, 20 * np_, npairs, list)
        call check(npairs <= 20 * np_, what // ': list fits')
        found = .false.
        do m = 1, int(npairs)
            call check(list(1, m) < list(2, m), what // ': i < j')
            call check(.not. found(list(1, m), list(2, m)), what // ': no duplicates')
            found(list(1, m), list(2, m)) = .true.
        end do
        cnt = 0
        do i = 1, np_ - 1
            do j = i + 1, np_
                sx = p(1, i) - p(1, j)
                sy = p(2, i) - p(2, j)
                call min_image(sx, sy, box, 1.0_dp / box, g * box)
                cut = 0.5_dp * (ext(i) + ext(j)) + skin
                if (sx * sx + sy * sy < cut * cut) then
                    cnt = cnt + 1
                    call check(found(i, j), what // ': a pair within the cut-off is listed')
                end if
            end do
        end do
        call check(cnt == npairs .and. cnt > 0, what // ': as many pairs as all-pairs finds')
    end subroutine compare_with_all_pairs

end program test_pyjam_neighbours
