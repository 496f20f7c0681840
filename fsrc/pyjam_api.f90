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
    public :: hessian_coo   ! appended at the end (pyjam_hessian)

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

    !> Exact sparse Hessian of the energy in (x, y[, theta]) per particle (raw
    !! angles), as COO triplets, with the mixed derivatives along the affine
    !! shear (Xi, d2E/dgamma2) and the affine compression r -> s r at fixed
    !! orientations (Xi_c = d grad V / d ln s, E_ss = d2E / d(ln s)^2); see
    !! pyjam_hessian for the derivation.
    !!
    !! Inputs as for energy_gradient, after a call that left pairs(:, 1:npairs)
    !! (npairs = state(1)) and work current for q with rot_len = 1. rows, cols
    !! (0-based coordinate indices nd (i - 1) + c - 1) and vals are the
    !! caller's arrays of size maxnnz; duplicates are to be summed. nnz: the
    !! number of entries (all stored if nnz <= maxnnz). nsingular: overlapping
    !! pairs with coincident centres, left out (their Hessian is undefined);
    !! nfailed: PW solves that did not meet tol.
    !! info: 0 ok; 1 maxnnz too small (nnz entries needed; xi, xi_c, e_gg,
    !! e_ss are complete); negative for bad input, nothing computed:
    !! -1 shape_id not 0, 1, 2; -2 nd does not match the shape (2 for disks,
    !! 3 otherwise); -3 sizes (n < 2, npairs outside [0, maxp], maxnnz < 0);
    !! -4 a pair index outside [1, ns] (ns = 2n for dimers) or a pair within
    !! one particle; -5 a non-finite q, a, b, box or g; -6 bad geometry
    !! (box <= 0, b <= 0 or a < b); -7 bad PW knobs (tol <= 0, maxit < 1).
    subroutine hessian_coo(shape_id, nd, n, q, a, b, box, g, tol, maxit, npairs, maxp, pairs, &
            work, maxnnz, rows, cols, vals, nnz, xi, xi_c, e_gg, e_ss, nsingular, nfailed, info)
        use pyjam_hessian, only: system_hessian
        integer(c_int), intent(in) :: shape_id, nd, n, maxit, npairs, maxp, maxnnz
        real(c_double), intent(in) :: q(nd, n), a(n), b(n), box, g, tol
        integer(c_int), intent(in) :: pairs(2, maxp)
        real(c_double), intent(in) :: work(2, 3 * n)
        integer(c_int), intent(inout) :: rows(maxnnz), cols(maxnnz)
        real(c_double), intent(inout) :: vals(maxnnz)
        integer(c_int), intent(out) :: nnz, nsingular, nfailed, info
        real(c_double), intent(out) :: xi(nd, n), xi_c(nd, n), e_gg, e_ss
        integer :: ns, p, i, j
        nnz = 0
        nsingular = 0
        nfailed = 0
        xi = 0.0_c_double
        xi_c = 0.0_c_double
        e_gg = 0.0_c_double
        e_ss = 0.0_c_double
        info = 0
        if (shape_id < 0 .or. shape_id > 2) then
            info = -1
        else if (nd /= merge(2, 3, shape_id == 0)) then
            info = -2
        else if (n < 2 .or. npairs < 0 .or. npairs > maxp .or. maxnnz < 0) then
            info = -3
        end if
        if (info /= 0) return
        ns = merge(2 * n, n, shape_id == 1)
        do p = 1, npairs
            i = pairs(1, p)
            j = pairs(2, p)
            if (i < 1 .or. i > ns .or. j < 1 .or. j > ns) then
                info = -4
            else if (shape_id == 1) then
                if ((i + 1) / 2 == (j + 1) / 2) info = -4
            else if (i == j) then
                info = -4
            end if
            if (info /= 0) return
        end do
        if (.not. (all(abs(q) <= huge(q)) .and. all(abs(a) <= huge(a)) .and. all(abs(b) <= huge(b)) &
                .and. abs(box) <= huge(box) .and. abs(g) <= huge(g))) then
            info = -5
        else if (box <= 0.0_c_double .or. any(b <= 0.0_c_double) .or. any(a < b)) then
            info = -6
        else if (.not. (tol > 0.0_c_double) .or. maxit < 1) then
            info = -7
        end if
        if (info /= 0) return
        call system_hessian(shape_id, nd, n, q, a, b, box, g, tol, maxit, npairs, &
            pairs, work, maxnnz, rows, cols, vals, nnz, xi, xi_c, e_gg, e_ss, &
            nsingular, nfailed)
        if (nnz > maxnnz) info = 1
    end subroutine hessian_coo

end module pyjam_api
