!> FIRE energy minimization (Bitzek, Koskinen, Gahler, Moseler, Gumbsch,
!! PRL 97, 170201 (2006)), with the whole loop in Fortran.
!!
!! Unit masses in the generalized coordinates q (rows 1-2 positions, row 3
!! rot_len * theta), semi-implicit Euler steps, and the FIRE 2.0 correction
!! of Guenole et al., Comput. Mater. Sci. 175, 109584 (2020): on an uphill
!! step (P = F.v <= 0) the coordinates step back by dt/2 before the
!! velocities are zeroed. Parameters (names as in jax-md): dt_max, n_min,
!! f_inc, f_dec, alpha_start, f_alpha; the time step grows once more than
!! n_min consecutive steps went downhill.
!!
!! The FIRE state (velocities v, time step dt, mixing alpha, downhill count
!! n_pos) lives in the caller's arrays and is updated in place, so a call
!! interrupted by a pair-list overflow continues, after the caller enlarged
!! the list, exactly where it stopped: the trajectory does not depend on the
!! size of the list.
!!
!! Stopping rules, checked after every force evaluation (`reason`):
!!   0  max_i max(|F_i|, |f3_i|) < ftol (generalized force: force and
!!      torque / rot_len, units eps / b), i.e. mechanical equilibrium;
!!   1  V / N < etol (etol > 0 only): the minimum is then known to lie below
!!      etol, which is all a compress/decompress decision needs;
!!   2  max_steps steps taken without either (NOT converged);
!!   3  the coordinates became NaN or infinite (diverged; NOT converged).
!! info = 1: the pair list overflowed (state(3) = pairs needed): enlarge it
!! and call again with the same q, v, fire_state and the remaining steps.
module pyjam_fire
    use pyjam_kinds, only: dp, i8
    use pyjam_interactions, only: evaluate, n_sites, n_work_columns
    use pyjam_status, only: err_q
    implicit none
    private
    public :: fire_relax

    integer, parameter, public :: fire_converged = 0, fire_energy_below = 1
    integer, parameter, public :: fire_max_steps = 2, fire_diverged = 3

contains

    subroutine fire_relax(shape, nd, n, q, v, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, stats, ftol, etol, &
            max_steps, dt_max, n_min, f_inc, f_dec, alpha_start, f_alpha, &
            fire_state, energy, fmax, steps, nevals, reason, info)
        integer, intent(in) :: shape, nd, n, maxit, maxp
        real(dp), intent(inout) :: q(nd, n), v(nd, n)
        real(dp), intent(in) :: rot_len(n), a(n), b(n), box, g, skin, tol
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1)
        real(dp), intent(inout) :: work(2, n_work_columns(shape, n))
        integer, intent(inout) :: pairs(2, maxp)
        integer(i8), intent(inout) :: state(3), stats(3)
        real(dp), intent(in) :: ftol, etol            !! force and energy rules
        integer(i8), intent(in) :: max_steps          !! steps allowed in this call
        real(dp), intent(in) :: dt_max, f_inc, f_dec, alpha_start, f_alpha
        integer(i8), intent(in) :: n_min
        real(dp), intent(inout) :: fire_state(3)      !! dt, alpha, n_pos
        real(dp), intent(out) :: energy, fmax         !! at the last evaluation
        integer(i8), intent(out) :: steps, nevals     !! in this call
        integer, intent(out) :: reason, info          !! reason: the stopping rule, see above
        real(dp), allocatable :: grad(:, :)
        real(dp) :: dt, alpha, p, vnorm, fnorm
        integer(i8) :: n_pos

        allocate(grad(nd, n))
        dt = fire_state(1)
        alpha = fire_state(2)
        n_pos = int(fire_state(3), i8)
        steps = 0
        nevals = 0
        reason = -1
        call evaluate_step()
        do while (info == 0 .and. reason < 0)
            if (fmax < ftol) then
                reason = fire_converged
            else if (etol > 0.0_dp .and. energy < etol * n) then
                reason = fire_energy_below
            else if (steps >= max_steps) then
                reason = fire_max_steps
            else
                call fire_step()
                call evaluate_step()
            end if
        end do
        fire_state = [dt, alpha, real(n_pos, dp)]

    contains

        !> One step: mixing and time-step control from P = F.v, then the move.
        subroutine fire_step()
            steps = steps + 1
            ! grad holds dV/dq; the force is -grad
            p = -sum(grad * v)
            if (p > 0.0_dp) then
                n_pos = n_pos + 1
                if (n_pos > n_min) then
                    dt = min(dt * f_inc, dt_max)
                    alpha = alpha * f_alpha
                end if
            else
                n_pos = 0
                dt = dt * f_dec
                alpha = alpha_start
                q = q - 0.5_dp * dt * v
                v = 0.0_dp
            end if
            v = v - dt * grad
            vnorm = sqrt(sum(v * v))
            fnorm = sqrt(sum(grad * grad))
            if (fnorm > 0.0_dp) v = (1.0_dp - alpha) * v - alpha * (vnorm / fnorm) * grad
            q = q + dt * v
        end subroutine fire_step

        subroutine evaluate_step()
            integer :: i
            call evaluate(shape, nd, n, q, rot_len, a, b, box, g, skin, tol, maxit, &
                ref, g_ref, maxp, pairs, state, work, stats, energy, grad, info)
            if (info == err_q) then
                info = 0
                reason = fire_diverged
            end if
            if (info /= 0 .or. reason >= 0) then
                fmax = huge(1.0_dp)
                return
            end if
            nevals = nevals + 1
            fmax = 0.0_dp
            do i = 1, n
                fmax = max(fmax, sqrt(grad(1, i)**2 + grad(2, i)**2))
                if (nd == 3) fmax = max(fmax, abs(grad(3, i)))
            end do
        end subroutine evaluate_step

    end subroutine fire_relax

end module pyjam_fire
