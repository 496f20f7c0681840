!> FIRE (pyjam_fire): relaxes two overlapping disks, and a run interrupted by
!! a step cap or by a full pair list continues bit for bit like one run.
program test_pyjam_fire
    use pyjam_kinds, only: dp, i8
    use pyjam_fire, only: fire_relax, fire_converged, fire_max_steps
    use testing, only: check, passed
    implicit none
    integer, parameter :: n = 30
    real(dp), parameter :: box = 5.0_dp
    real(dp) :: q2(2, 2), v2(2, 2), q(2, n), v(2, n), q_one(2, n), v_one(2, n), u(2, n)
    real(dp) :: b(n), fs(3), fs_one(3), e, fmax
    integer(i8) :: steps, nevals, steps_one
    integer :: reason, info, k, seed, grown

    ! two overlapping disks relax apart (V -> 0): the force rule is met
    q2 = reshape([1.0_dp, 1.0_dp, 1.5_dp, 1.2_dp], [2, 2])
    v2 = 0.0_dp
    fs = [0.05_dp, 0.1_dp, 0.0_dp]
    call run(2, q2, v2, [1.0_dp, 1.0_dp], fs, 100000_i8, 1000, e, fmax, steps, nevals, reason, info)
    call check(info == 0 .and. reason == fire_converged, 'two disks: converged')
    call check(fmax < 1e-12_dp .and. e < 1e-24_dp, 'two disks: no force, no energy left')
    call check(hypot(q2(1, 1) - q2(1, 2), q2(2, 1) - q2(2, 2)) >= 1.0_dp, 'two disks: apart')

    ! 30 disks at phi ~ 0.9, from the first random start (of 30 tried) whose pair list,
    ! starting with one slot and grown to exactly the pairs needed, overflows again
    ! after the first build: in pieces of 37 steps on that list ...
    b = merge(1.0_dp, 1.4_dp, mod([(k, k = 1, n)], 3) /= 0)
    do seed = 1, 30
        call random_seed(put=[(seed + 3 * k, k = 1, 64)])
        call random_number(u)
        q = u * box
        v = 0.0_dp
        fs = [0.05_dp, 0.1_dp, 0.0_dp]
        call pieces(q, v, fs, reason, grown)
        if (grown >= 2) exit
    end do
    call check(grown >= 2, 'a start whose pair list overflows mid-run')
    call check(reason == fire_converged, 'pieces: converged')
    ! ... against one run on a list that never overflows
    q_one = u * box
    v_one = 0.0_dp
    fs_one = [0.05_dp, 0.1_dp, 0.0_dp]
    call run(n, q_one, v_one, b, fs_one, 100000_i8, 5000, e, fmax, steps_one, nevals, reason, info)
    call check(info == 0 .and. reason == fire_converged .and. steps_one > 50, 'one run: converged')
    call check(all(q == q_one) .and. all(v == v_one) .and. all(fs == fs_one), &
        'pieces and pair-list overflows: bit for bit the one run')

    call passed('pyjam_fire')

contains

    subroutine pieces(q, v, fs, reason, grown)
        real(dp), intent(inout) :: q(2, n), v(2, n), fs(3)
        integer, intent(out) :: reason, grown
        real(dp) :: ref(2, n), g_ref(1), work(2, n), rl(n), e, fmax
        integer, allocatable :: pairs(:, :)
        integer(i8) :: state(3), stats(3), steps, nevals
        integer :: info, k
        allocate(pairs(2, 1))
        state = [-1_i8, 0_i8, 0_i8]
        stats = 0
        rl = 1.0_dp
        grown = 0
        do k = 1, 100000
            call fire_relax(0, 2, n, q, v, rl, b, b, box, 0.0_dp, 0.3_dp, 1e-10_dp, 60, ref, g_ref, &
                size(pairs, 2), pairs, state, work, stats, 1e-12_dp, 0.0_dp, 37_i8, 0.5_dp, 5_i8, &
                1.1_dp, 0.5_dp, 0.1_dp, 0.99_dp, fs, e, fmax, steps, nevals, reason, info)
            if (info == 1) then
                deallocate(pairs)
                allocate(pairs(2, state(3)))
                state(1) = -1
                grown = grown + 1
            else if (reason /= fire_max_steps) then
                exit
            end if
        end do
    end subroutine pieces

    !> fire_relax with a fresh pair list of maxp slots (an overflow returns info = 1).
    subroutine run(m, q, v, b, fs, max_steps, maxp, e, fmax, steps, nevals, reason, info)
        integer, intent(in) :: m, maxp
        real(dp), intent(inout) :: q(2, m), v(2, m), fs(3)
        real(dp), intent(in) :: b(m)
        integer(i8), intent(in) :: max_steps
        real(dp), intent(out) :: e, fmax
        integer(i8), intent(out) :: steps, nevals
        integer, intent(out) :: reason, info
        real(dp) :: ref(2, m), g_ref(1), work(2, m), rl(m)
        integer :: pairs(2, maxp)
        integer(i8) :: state(3), stats(3)
        state = [-1_i8, 0_i8, 0_i8]
        stats = 0
        rl = 1.0_dp
        call fire_relax(0, 2, m, q, v, rl, b, b, box, 0.0_dp, 0.3_dp, 1e-10_dp, 60, ref, g_ref, &
            maxp, pairs, state, work, stats, 1e-12_dp, 0.0_dp, max_steps, 0.5_dp, 5_i8, 1.1_dp, &
            0.5_dp, 0.1_dp, 0.99_dp, fs, e, fmax, steps, nevals, reason, info)
    end subroutine run

end program test_pyjam_fire
