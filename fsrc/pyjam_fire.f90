!> FIRE energy minimization (Bitzek, Koskinen, Gahler, Moseler, Gumbsch,
!! PRL 97, 170201 (2006)), with the whole loop in Fortran.
!!
!! Unit masses in the generalized coordinates q (rows 1-2 positions, row 3
!! rot_len * theta), semi-implicit Euler steps, and the FIRE 2.0 correction
!! of Guenole et al., Comput. Mater. Sci. 175, 109584 (2020): on an uphill
!! step (P = F.v <= 0) the coordinates step back by dt/2 before the
!! velocities are zeroed.
!!
!! Stopping rules, checked after every force evaluation:
!!   info = 0  max_i max(|F_i|, |f3_i|) < ftol (generalized force: force and
!!             torque / rot_len, units eps / b), i.e. mechanical equilibrium;
!!   info = 1  V / N < etol (etol > 0 only): the minimum is then known to lie
!!             below etol, which is all a compress/decompress decision needs;
!!   info = 2  max_steps reached without either (NOT converged);
!!   info = 3  the pair list overflowed (caller enlarges it and calls again;
!!             q holds the current coordinates, v the velocities).
module pyjam_fire
    use pyjam_kinds, only: dp
    use pyjam_interactions, only: evaluate, n_sites
    implicit none
    private
    public :: fire_relax

contains

    subroutine fire_relax(shape, nd, n, q, v, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, stats, ftol, etol, &
            max_steps, dt_start, dt_max, energy, fmax, steps, nevals, info)
        integer, intent(in) :: shape, nd, n, maxit, maxp, max_steps
        real(dp), intent(inout) :: q(nd, n), v(nd, n)
        real(dp), intent(in) :: rot_len(n), a(n), b(n), box, g, skin, tol
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1), work(2, 3 * n)
        integer, intent(inout) :: pairs(2, maxp), state(3), stats(3)
        real(dp), intent(in) :: ftol, etol, dt_start, dt_max
        real(dp), intent(out) :: energy, fmax
        integer, intent(out) :: steps, nevals, info
        real(dp), parameter :: f_inc = 1.1_dp, f_dec = 0.5_dp, alpha_start = 0.1_dp
        real(dp), parameter :: f_alpha = 0.99_dp
        integer, parameter :: n_delay = 5
        real(dp), allocatable :: grad(:, :)
        real(dp) :: dt, alpha, p, vnorm, fnorm
        integer :: n_pos

        allocate(grad(nd, n))
        dt = dt_start
        alpha = alpha_start
        n_pos = 0
        steps = 0
        nevals = 0
        call evaluate_step()
        if (info /= 0) return
        do
            if (fmax < ftol) then
                info = 0
                exit
            end if
            if (etol > 0.0_dp .and. energy < etol * n) then
                info = 1
                exit
            end if
            if (steps >= max_steps) then
                info = 2
                exit
            end if
            steps = steps + 1
            ! grad holds dV/dq; the force is -grad
            p = -sum(grad * v)
            if (p > 0.0_dp) then
                n_pos = n_pos + 1
                if (n_pos > n_delay) then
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
            call evaluate_step()
            if (info /= 0) return
        end do

    contains

        subroutine evaluate_step()
            integer :: i
            call evaluate(shape, nd, n, q, rot_len, a, b, box, g, skin, tol, maxit, &
                ref, g_ref, maxp, pairs, state, work, stats, energy, grad, info)
            if (info /= 0) then
                info = 3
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
