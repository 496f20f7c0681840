!> Argument checks of the f2py facade (pyjam_api): every routine returns a
!! status code of pyjam_status (0 if all is well), never stops.
!!
!! The checks cost O(n) per call (a few comparisons per particle); the FIRE
!! loop checks once per call, not per step.
module pyjam_checks
    use pyjam_kinds, only: dp, i8
    use pyjam_status
    use pyjam_interactions, only: shape_disk, shape_dimer, shape_ellipse, n_sites, &
        n_work_columns, particles_valid
    implicit none
    private
    public :: check_system, check_fire, check_pair, min_length, max_length

    !> lengths (axes, box) must lie in [min_length, max_length]: then every
    !! product in the PW solve (up to eighth powers) stays a normal number
    real(dp), parameter :: min_length = 2.0_dp**(-100), max_length = 2.0_dp**100

contains

    !> Shape, sizes and physical parameters of one system evaluation.
    !! The per-particle conditions are tested in one branch-free pass
    !! (vectorizable); only a failure looks for which one failed.
    pure subroutine check_system(shape_id, nd, n, rot_len, a, b, box, g, skin, tol, &
            maxit, nref, maxp, nstate, state, nwork, nstats, info)
        integer, intent(in) :: shape_id, nd, n, maxit, nref, maxp, nstate, nwork, nstats
        real(dp), intent(in) :: rot_len(n), a(n), b(n), box, g, skin, tol
        integer(i8), intent(in) :: state(nstate)
        integer, intent(out) :: info
        info = status_ok
        if (shape_id /= shape_disk .and. shape_id /= shape_dimer &
                .and. shape_id /= shape_ellipse) then
            info = err_shape_id
        else if (nd /= merge(2, 3, shape_id == shape_disk)) then
            info = err_nd
        else if (n < 1) then
            info = err_n
        else if (nref /= n_sites(shape_id, n)) then
            info = err_ref_size
        else if (maxp < 1) then
            info = err_pairs_size
        else if (nwork /= n_work_columns(shape_id, n)) then
            info = err_work_size
        else if (nstate /= 3) then
            info = err_state
        else if (state(1) < -1 .or. state(1) > maxp .or. state(2) < 0 .or. state(3) < 0) then
            info = err_state
        else if (nstats /= 3) then
            info = err_stats_size
        else if (maxit < 1) then
            info = err_maxit
        else if (.not. (tol > 0.0_dp .and. tol <= huge(tol))) then
            info = err_tol
        else if (.not. (box >= min_length .and. box <= max_length)) then
            info = err_box
        else if (.not. (skin >= 0.0_dp .and. skin < 0.5_dp * box)) then
            info = err_skin
        else if (.not. abs(g) <= 0.5_dp) then
            info = err_strain
        else if (.not. particles_valid(shape_id, n, rot_len, a, b, box, skin, min_length)) then
            info = particle_error()
        end if

    contains


        !> Which per-particle condition failed (slow; only after a failure).
        pure integer function particle_error()
            real(dp) :: ext
            if (.not. all(rot_len > 0.0_dp .and. rot_len <= huge(1.0_dp))) then
                particle_error = err_rot_len
            else if (.not. all(b >= min_length .and. a >= b .and. a <= max_length)) then
                particle_error = err_axes
            else if (.not. maxval(a) < 0.5_dp * box) then
                particle_error = err_box_small
            else
                ext = merge(maxval(b), maxval(a), shape_id == shape_dimer)
                particle_error = err_skin
                if (ext + skin < 0.5_dp * box) particle_error = err_axes   ! not reached
            end if
        end function particle_error

    end subroutine check_system

    !> FIRE stopping rules, parameters, state and velocities.
    pure subroutine check_fire(nd, n, v, ftol, etol, max_steps, dt_max, n_min, f_inc, &
            f_dec, alpha_start, f_alpha, fire_state, info)
        integer, intent(in) :: nd, n
        real(dp), intent(in) :: v(nd, n), ftol, etol, dt_max, f_inc, f_dec
        real(dp), intent(in) :: alpha_start, f_alpha, fire_state(3)
        integer(i8), intent(in) :: max_steps, n_min
        integer, intent(out) :: info
        real(dp) :: big
        big = huge(1.0_dp)
        info = status_ok
        if (.not. (ftol > 0.0_dp .and. ftol <= big)) then
            info = err_ftol
        else if (.not. (etol >= 0.0_dp .and. etol <= big)) then
            info = err_etol
        else if (max_steps < 0) then
            info = err_max_steps
        else if (.not. (dt_max > 0.0_dp .and. dt_max <= big)) then
            info = err_dt_max
        else if (n_min < 0) then
            info = err_n_min
        else if (.not. (f_inc >= 1.0_dp .and. f_inc <= big)) then
            info = err_f_inc
        else if (.not. (f_dec > 0.0_dp .and. f_dec < 1.0_dp)) then
            info = err_f_dec
        else if (.not. (alpha_start >= 0.0_dp .and. alpha_start <= 1.0_dp)) then
            info = err_alpha_start
        else if (.not. (f_alpha > 0.0_dp .and. f_alpha <= 1.0_dp)) then
            info = err_f_alpha
        else if (.not. (fire_state(1) > 0.0_dp .and. fire_state(1) <= dt_max &
                .and. fire_state(2) >= 0.0_dp .and. fire_state(2) <= 1.0_dp &
                .and. fire_state(3) >= 0.0_dp .and. fire_state(3) <= 2.0_dp**53 &
                .and. fire_state(3) == aint(fire_state(3)))) then
            info = err_fire_state
        else if (.not. all(abs(v) <= big)) then
            info = err_velocity
        end if
    end subroutine check_fire

    !> One pair of contact_distance.
    pure subroutine check_pair(rx, ry, ti, tj, ai, bi, aj, bj, info)
        real(dp), intent(in) :: rx, ry, ti, tj, ai, bi, aj, bj
        integer, intent(out) :: info
        real(dp) :: big
        big = huge(1.0_dp)
        info = status_ok
        if (.not. (abs(rx) <= big .and. abs(ry) <= big) .or. (rx == 0.0_dp .and. ry == 0.0_dp)) then
            info = err_separation
        else if (.not. (abs(ti) <= big .and. abs(tj) <= big)) then
            info = err_angles
        else if (.not. (bi > 0.0_dp .and. ai >= bi .and. ai <= big &
                .and. bj > 0.0_dp .and. aj >= bj .and. aj <= big)) then
            info = err_pair_axes
        else if (.not. max(ai, aj) <= scale(min(bi, bj), 100)) then
            info = err_axis_span
        end if
    end subroutine check_pair

end module pyjam_checks
