!> The only module f2py sees: a thin facade over the pyjam core.
!!
!! iso_c_binding kinds are written out (f2py maps `real(dp)` to C float);
!! arrays are explicit-shape with their sizes as leading arguments; no
!! derived types and no module state: every workspace (pair list, cos/sin
!! cache) belongs to the caller, so calls are re-entrant and packings can be
!! pickled and sent to other processes. Errors return in `info`; nothing
!! here stops the process.
module pyjam_api
    use, intrinsic :: iso_c_binding, only: c_double, c_int
    use pyjam_contact, only: pw_coefficients, pw_maximize, pw_gradient
    use pyjam_interactions, only: evaluate, evaluate_contacts, n_contact_reals
    use pyjam_fire, only: fire_relax
    implicit none
    private
    public :: contact_distance, energy_gradient, contacts, contact_record_size, fire

contains

    !> Number of reals in one contact record.
    subroutine contact_record_size(nrec)
        integer(c_int), intent(out) :: nrec
        nrec = n_contact_reals
    end subroutine contact_record_size

    !> Ellipse contact distances sigma for m separations r = r_i - r_j (nonzero),
    !! with d sigma / d r, d sigma / d theta_i, d sigma / d theta_j.
    !! iters(k) > maxit flags a solve that did not meet tol.
    subroutine contact_distance(m, r, ti, tj, ai, bi, aj, bj, tol, maxit, &
            sigma, lam, iters, dsdr, dsdti, dsdtj)
        integer(c_int), intent(in) :: m, maxit
        real(c_double), intent(in) :: r(2, m), ti(m), tj(m), ai(m), bi(m), aj(m), bj(m)
        real(c_double), intent(in) :: tol
        real(c_double), intent(out) :: sigma(m), lam(m), dsdr(2, m), dsdti(m), dsdtj(m)
        integer(c_int), intent(out) :: iters(m)
        real(c_double) :: na, nb, da, db, cab, lam0, fstar, ci, si, cj, sj, rr, s
        real(c_double) :: dfdr(2), dfdti, dfdtj, wx, wy, c, proj(4)
        integer :: k, it
        do k = 1, m
            ci = cos(ti(k))
            si = sin(ti(k))
            cj = cos(tj(k))
            sj = sin(tj(k))
            call pw_coefficients(r(1, k), r(2, k), ci, si, ai(k), bi(k), cj, sj, &
                aj(k), bj(k), na, nb, da, db, cab, lam0, proj)
            call pw_maximize(na, nb, da, db, cab, lam0, tol, maxit, 0.0_c_double, &
                lam(k), fstar, it)
            iters(k) = it
            call pw_gradient(proj, ci, si, ai(k), bi(k), cj, sj, aj(k), bj(k), da, db, &
                cab, lam(k), dfdr, dfdti, dfdtj, wx, wy)
            rr = sqrt(r(1, k)**2 + r(2, k)**2)
            s = sqrt(fstar)
            sigma(k) = rr / s
            ! sigma = |r| / sqrt(F):  d sigma = d|r| / s - |r| dF / (2 s^3)
            c = -rr / (2.0_c_double * s**3)
            dsdr(:, k) = r(:, k) / (rr * s) + c * dfdr
            dsdti(k) = c * dfdti
            dsdtj(k) = c * dfdtj
        end do
    end subroutine contact_distance

    !> Energy and gradient of a whole packing, keeping the caller's Verlet list.
    !!
    !! shape_id: 0 disk, 1 dimer, 2 ellipse; q(nd, n) as in pyjam_interactions;
    !! a, b FULL axes (dimers: a = total length, b = monomer diameter);
    !! box = L; g = strain wrapped to [-1/2, 1/2]; skin = Verlet skin;
    !! tol, maxit: PW Newton knobs. ref(2, ns), g_ref, pairs, state: the list
    !! over ns sites (ns = 2n for dimers, n otherwise; see
    !! pyjam_neighbours::update_pairs); work(2, 3n) scratch.
    !! stats(1:3) accumulate Newton updates, PW solves, failed solves.
    !! info: 0 ok, 1 pair list too small (state(3) = pairs needed).
    subroutine energy_gradient(shape_id, nd, n, ns, q, rot_len, a, b, box, g, skin, &
            tol, maxit, ref, g_ref, maxp, pairs, state, work, stats, energy, &
            grad, info)
        integer(c_int), intent(in) :: shape_id, nd, n, ns, maxit, maxp
        real(c_double), intent(in) :: q(nd, n), rot_len(n), a(n), b(n)
        real(c_double), intent(in) :: box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, ns), g_ref(1), work(2, 3 * n)
        integer(c_int), intent(inout) :: pairs(2, maxp), state(3), stats(3)
        real(c_double), intent(out) :: energy, grad(nd, n)
        integer(c_int), intent(out) :: info
        call evaluate(shape_id, nd, n, q, rot_len, a, b, box, g, skin, tol, maxit, &
            ref, g_ref, maxp, pairs, state, work, stats, energy, grad, info)
    end subroutine energy_gradient

    !> Contact records (see pyjam_interactions::system_contacts).
    !! info: 0 ok, 1 pair list too small, 2 more than maxc contacts (nc says
    !! how many).
    subroutine contacts(shape_id, nd, n, ns, q, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, want_points, maxc, nc, &
            cint, creal, info)
        integer(c_int), intent(in) :: shape_id, nd, n, ns, maxit, maxp, want_points, maxc
        real(c_double), intent(in) :: q(nd, n), rot_len(n), a(n), b(n)
        real(c_double), intent(in) :: box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, ns), g_ref(1), work(2, 3 * n)
        integer(c_int), intent(inout) :: pairs(2, maxp), state(3)
        integer(c_int), intent(out) :: nc, cint(4, maxc)
        real(c_double), intent(out) :: creal(11, maxc)   ! 11 = n_contact_reals
        integer(c_int), intent(out) :: info
        cint = 0
        creal = 0.0_c_double
        call evaluate_contacts(shape_id, nd, n, q, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, want_points /= 0, maxc, nc, &
            cint, creal, info)
        if (info == 0 .and. nc > maxc) info = 2
    end subroutine contacts

    !> FIRE minimization in place (see pyjam_fire::fire_relax for the rules).
    !! q and v are updated in place; info 0 converged (force), 1 energy
    !! below etol, 2 step cap, 3 pair list too small (state(3) = pairs needed).
    subroutine fire(shape_id, nd, n, ns, q, v, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, stats, ftol, etol, &
            max_steps, dt_start, dt_max, energy, fmax, steps, nevals, info)
        integer(c_int), intent(in) :: shape_id, nd, n, ns, maxit, maxp, max_steps
        real(c_double), intent(inout) :: q(nd, n), v(nd, n)
        real(c_double), intent(in) :: rot_len(n), a(n), b(n), box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, ns), g_ref(1), work(2, 3 * n)
        integer(c_int), intent(inout) :: pairs(2, maxp), state(3), stats(3)
        real(c_double), intent(in) :: ftol, etol, dt_start, dt_max
        real(c_double), intent(out) :: energy, fmax
        integer(c_int), intent(out) :: steps, nevals, info
        call fire_relax(shape_id, nd, n, q, v, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, stats, ftol, etol, &
            max_steps, dt_start, dt_max, energy, fmax, steps, nevals, info)
    end subroutine fire

end module pyjam_api
