!> The only module f2py sees: a thin, guarded facade over the pyjam core.
!!
!! iso_c_binding kinds are written out (f2py maps `real(dp)` to C float);
!! arrays are explicit-shape with their sizes as dummy arguments (f2py infers
!! each from its own array, and every size is checked here against the
!! others, so no wrongly sized workspace can be written past its end); no
!! derived types and no module state: every workspace (pair list, scratch)
!! belongs to the caller, so calls are re-entrant and packings can be pickled
!! and sent to other processes. Nothing here stops the process.
!!
!! Every routine validates all its arguments before touching any array and
!! returns a status in `info` (module pyjam_status; `status_message` gives the
!! text):
!!    0  success
!!    1  the pair list is too small: state(3) = pairs needed; enlarge `pairs`
!!       (reset state(1) = -1) and call again. Nothing else changed (fire:
!!       q, v and fire_state hold the point reached; call again to go on)
!!    2  (contacts) more than maxc contacts: nc = contacts found
!!   -1  shape_id not 0 (disk), 1 (dimer) or 2 (ellipse)
!!   -2  nd not 2 (disks) or 3 (dimers, ellipses)
!!   -3  n < 1
!!   -4  ref columns /= pair-list sites (2n dimers, n otherwise)
!!   -5  pairs has no column
!!   -6  work columns /= workspace_sizes' nwork (n disks, 3n dimers, 2n ellipses)
!!   -7  state: not 3 entries, or state(1) outside [-1, maxp], or state(2:3) < 0
!!   -8  stats: not 3 entries
!!   -9  maxit < 1
!!  -10  tol not positive and finite
!!  -11  box outside [2^-100, 2^100] (or NaN)
!!  -12  q contains NaN or infinite values
!!  -13  rot_len not positive and finite
!!  -14  axes: not 2^-100 <= b <= a <= 2^100
!!  -15  box not above twice the largest a
!!  -16  skin < 0, or largest site extent + skin >= box / 2
!!  -17  g not finite or |g| > 1/2
!!  -18  maxc < 0
!!  -20 .. -30  (fire) ftol, etol, max_steps, dt_max, n_min, f_inc, f_dec,
!!       alpha_start, f_alpha, fire_state, v invalid (see pyjam_status)
!!  -40 .. -44  (contact_distance) m < 0; r not finite or zero; angles not
!!       finite; axes not 0 < b <= a finite; axes of a pair spanning more
!!       than a factor 2^100 (`bad` = first offending pair)
!!  -50  (hessian_coo) rows, cols, vals hold fewer than 4 nd^2 maxp entries
!!  -51 .. -56  (hessian_blocks, ldl_*) block size, block pattern, permutation,
!!       rattler threshold, symbolic analysis, factor size invalid
!! Counters that can pass 2^31 (Newton updates, pair-list builds, FIRE steps
!! and evaluations) are 64-bit.
module pyjam_api
    use, intrinsic :: iso_c_binding, only: c_double, c_int, c_int64_t
    use pyjam_status, only: status_text, status_ok, status_contacts_full, err_n, &
        err_shape_id, err_maxit, err_tol, err_m, err_maxc, err_q, err_nnz_size, err_block_size, &
        err_pattern, err_perm, err_threshold, err_analysis, err_factor_size
    use pyjam_contact, only: pw_contact_distance
    use pyjam_interactions, only: evaluate, evaluate_contacts, n_contact_reals, &
        n_sites, n_work_columns, shape_disk, shape_ellipse, prepare_evaluation
    use pyjam_checks, only: check_system, check_fire, check_pair
    use pyjam_fire, only: fire_relax
    implicit none
    private
    public :: status_message, workspace_sizes, contact_record_size, contact_distance
    public :: energy_gradient, contacts, fire
    public :: hessian_coo   ! appended at the end (pyjam_hessian)
    public :: hessian_blocks, ldl_analyse, ldl_factor, ldl_solve, ldl_direction, ldl_matvec, ldl_order

contains

    !> The text of a status code ("unknown status code" for any other value).
    subroutine status_message(code, text)
        integer(c_int), intent(in) :: code
        character(len=96), intent(out) :: text
        text = status_text(code)
    end subroutine status_message

    !> Workspace sizes for n particles of one shape: pair-list sites (columns
    !! of ref), columns of work, entries of state and stats, reals per contact
    !! record. info -1 / -3 for an invalid shape_id / n.
    subroutine workspace_sizes(shape_id, n, nsites, nwork, nstate, nstats, nrec, info)
        integer(c_int), intent(in) :: shape_id, n
        integer(c_int), intent(out) :: nsites, nwork, nstate, nstats, nrec, info
        nsites = 0
        nwork = 0
        nstate = 3
        nstats = 3
        nrec = n_contact_reals
        info = status_ok
        if (shape_id < shape_disk .or. shape_id > shape_ellipse) then
            info = err_shape_id
        else if (n < 1) then
            info = err_n
        else
            nsites = n_sites(shape_id, n)
            nwork = n_work_columns(shape_id, n)
        end if
    end subroutine workspace_sizes

    !> Number of reals in one contact record.
    subroutine contact_record_size(nrec)
        integer(c_int), intent(out) :: nrec
        nrec = n_contact_reals
    end subroutine contact_record_size

    !> Ellipse contact distances sigma for m separations r = r_i - r_j (nonzero),
    !! with d sigma / d r, d sigma / d theta_i, d sigma / d theta_j, any scale
    !! of the lengths (pyjam_contact::pw_contact_distance).
    !! iters(k) > maxit flags a solve that did not meet tol. On info < 0
    !! nothing is computed (outputs zero) and bad = the first offending pair
    !! (0 if the offence is tol, maxit or m).
    subroutine contact_distance(m, r, ti, tj, ai, bi, aj, bj, tol, maxit, &
            sigma, lam, iters, dsdr, dsdti, dsdtj, bad, info)
        integer(c_int), intent(in) :: m, maxit
        real(c_double), intent(in) :: r(2, m), ti(m), tj(m), ai(m), bi(m), aj(m), bj(m)
        real(c_double), intent(in) :: tol
        real(c_double), intent(out) :: sigma(m), lam(m), dsdr(2, m), dsdti(m), dsdtj(m)
        integer(c_int), intent(out) :: iters(m), bad, info
        integer :: k
        sigma = 0.0_c_double
        lam = 0.0_c_double
        dsdr = 0.0_c_double
        dsdti = 0.0_c_double
        dsdtj = 0.0_c_double
        iters = 0
        bad = 0
        info = status_ok
        if (m < 0) then
            info = err_m
        else if (maxit < 1) then
            info = err_maxit
        else if (.not. (tol > 0.0_c_double .and. tol <= huge(tol))) then
            info = err_tol
        end if
        if (info /= status_ok) return
        do k = 1, m
            call check_pair(r(1, k), r(2, k), ti(k), tj(k), ai(k), bi(k), aj(k), bj(k), info)
            if (info /= status_ok) then
                bad = k
                return
            end if
        end do
        do k = 1, m
            call pw_contact_distance(r(1, k), r(2, k), ti(k), tj(k), ai(k), bi(k), &
                aj(k), bj(k), tol, maxit, sigma(k), lam(k), iters(k), dsdr(:, k), &
                dsdti(k), dsdtj(k))
        end do
    end subroutine contact_distance

    !> Energy and gradient of a whole packing, keeping the caller's Verlet list.
    !!
    !! shape_id: 0 disk, 1 dimer, 2 ellipse; q(nd, n) as in pyjam_interactions;
    !! a, b FULL axes (dimers: a = total length, b = monomer diameter);
    !! box = L; g = strain wrapped to [-1/2, 1/2]; skin = Verlet skin;
    !! tol, maxit: PW Newton knobs. ref(2, nref), g_ref, pairs(2, maxp),
    !! state(3): the Verlet list over its sites (pyjam_neighbours::update_pairs);
    !! work(2, nwork) scratch (sizes from workspace_sizes).
    !! stats(1:3) accumulate Newton updates, PW solves, failed solves.
    subroutine energy_gradient(shape_id, nd, n, q, rot_len, a, b, box, g, skin, &
            tol, maxit, nref, ref, g_ref, maxp, pairs, nstate, state, nwork, work, &
            nstats, stats, energy, grad, info)
        integer(c_int), intent(in) :: shape_id, nd, n, maxit, nref, maxp, nstate
        integer(c_int), intent(in) :: nwork, nstats
        real(c_double), intent(in) :: q(nd, n), rot_len(n), a(n), b(n)
        real(c_double), intent(in) :: box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, nref), g_ref(1), work(2, nwork)
        integer(c_int), intent(inout) :: pairs(2, maxp)
        integer(c_int64_t), intent(inout) :: state(nstate), stats(nstats)
        real(c_double), intent(out) :: energy, grad(nd, n)
        integer(c_int), intent(out) :: info
        call check_system(shape_id, nd, n, rot_len, a, b, box, g, skin, tol, maxit, &
            nref, maxp, nstate, state, nwork, nstats, info)
        if (info /= status_ok) then
            energy = 0.0_c_double
            grad = 0.0_c_double
            return
        end if
        call evaluate(shape_id, nd, n, q, rot_len, a, b, box, g, skin, tol, maxit, &
            ref, g_ref, maxp, pairs, state, work, stats, energy, grad, info)
    end subroutine energy_gradient

    !> Contact records (see pyjam_interactions::system_contacts); arguments
    !! as energy_gradient. cint(4, maxc), creal(11, maxc) (11 = n_contact_reals);
    !! nc = contacts found (info 2 if nc > maxc: only maxc were stored).
    subroutine contacts(shape_id, nd, n, q, rot_len, a, b, box, g, skin, tol, &
            maxit, nref, ref, g_ref, maxp, pairs, nstate, state, nwork, work, &
            want_points, maxc, nc, cint, creal, info)
        integer(c_int), intent(in) :: shape_id, nd, n, maxit, nref, maxp, nstate, nwork
        integer(c_int), intent(in) :: want_points, maxc
        real(c_double), intent(in) :: q(nd, n), rot_len(n), a(n), b(n)
        real(c_double), intent(in) :: box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, nref), g_ref(1), work(2, nwork)
        integer(c_int), intent(inout) :: pairs(2, maxp)
        integer(c_int64_t), intent(inout) :: state(nstate)
        integer(c_int), intent(out) :: nc, cint(4, maxc)
        real(c_double), intent(out) :: creal(11, maxc)
        integer(c_int), intent(out) :: info
        nc = 0
        cint = 0
        creal = 0.0_c_double
        if (maxc < 0) then
            info = err_maxc
            return
        end if
        call check_system(shape_id, nd, n, rot_len, a, b, box, g, skin, tol, maxit, &
            nref, maxp, nstate, state, nwork, 3, info)
        if (info /= status_ok) return
        call evaluate_contacts(shape_id, nd, n, q, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, want_points /= 0, maxc, nc, &
            cint, creal, info)
        if (info == status_ok .and. nc > maxc) info = status_contacts_full
    end subroutine contacts

    !> FIRE minimization in place (pyjam_fire::fire_relax has the rules).
    !!
    !! Arguments as energy_gradient, plus: v(nd, n) velocities (inout);
    !! ftol, etol (0: no energy rule), max_steps (steps allowed in this call);
    !! the FIRE parameters dt_max, n_min, f_inc, f_dec, alpha_start, f_alpha;
    !! fire_state = (dt, alpha, n_pos) (inout; start from (dt_start,
    !! alpha_start, 0)). Returns the energy and max generalized force at the
    !! last evaluation, the steps and evaluations of this call, and reason:
    !! 0 force rule met, 1 V/N < etol, 2 max_steps reached, 3 diverged
    !! (coordinates became NaN or infinite). info as above: 1 = enlarge the
    !! pair list and call again to continue exactly where this call stopped.
    subroutine fire(shape_id, nd, n, q, v, rot_len, a, b, box, g, skin, tol, &
            maxit, nref, ref, g_ref, maxp, pairs, nstate, state, nwork, work, nstats, &
            stats, ftol, etol, max_steps, dt_max, n_min, f_inc, f_dec, alpha_start, &
            f_alpha, fire_state, energy, fmax, steps, nevals, reason, info)
        !f2py threadsafe
        integer(c_int), intent(in) :: shape_id, nd, n, maxit, nref, maxp, nstate
        integer(c_int), intent(in) :: nwork, nstats
        real(c_double), intent(inout) :: q(nd, n), v(nd, n)
        real(c_double), intent(in) :: rot_len(n), a(n), b(n), box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, nref), g_ref(1), work(2, nwork)
        integer(c_int), intent(inout) :: pairs(2, maxp)
        integer(c_int64_t), intent(inout) :: state(nstate), stats(nstats)
        real(c_double), intent(in) :: ftol, etol, dt_max, f_inc, f_dec, alpha_start
        real(c_double), intent(in) :: f_alpha
        integer(c_int64_t), intent(in) :: max_steps, n_min
        real(c_double), intent(inout) :: fire_state(3)
        real(c_double), intent(out) :: energy, fmax
        integer(c_int64_t), intent(out) :: steps, nevals
        integer(c_int), intent(out) :: reason, info
        energy = 0.0_c_double
        fmax = huge(1.0_c_double)
        steps = 0
        nevals = 0
        reason = -1
        call check_system(shape_id, nd, n, rot_len, a, b, box, g, skin, tol, maxit, &
            nref, maxp, nstate, state, nwork, nstats, info)
        if (info /= status_ok) return
        call check_fire(nd, n, v, ftol, etol, max_steps, dt_max, n_min, f_inc, f_dec, &
            alpha_start, f_alpha, fire_state, info)
        if (info /= status_ok) return
        if (.not. all(abs(q) <= huge(1.0_c_double))) then
            info = err_q
            return
        end if
        call fire_relax(shape_id, nd, n, q, v, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, stats, ftol, etol, &
            max_steps, dt_max, n_min, f_inc, f_dec, alpha_start, f_alpha, &
            fire_state, energy, fmax, steps, nevals, reason, info)
    end subroutine fire

    !> Exact sparse Hessian of the energy in (x, y[, theta]) per particle (raw
    !! angles), as COO triplets, with the mixed derivatives along the affine
    !! shear (Xi, d2E/dgamma2) and the affine compression r -> s r at fixed
    !! orientations (Xi_c = d grad V / d ln s, E_ss = d2E / d(ln s)^2); see
    !! pyjam_hessian for the derivation.
    !!
    !! Arguments as energy_gradient, without rot_len (the Hessian is in the raw
    !! angles: rot_len = 1) and stats. The scratch and the pair list are made
    !! current for q exactly as energy_gradient does
    !! (pyjam_interactions::prepare_evaluation: cos/sin, monomer sites, centres
    !! of far inputs wrapped into the box), so the Hessian sees the separations
    !! of the gradient. rows, cols (0-based coordinate indices nd (i - 1) + c - 1)
    !! and vals are the caller's arrays of maxnnz >= 4 nd^2 maxp entries (room
    !! for every listed pair overlapping); duplicates are to be summed.
    !! nnz: the entries written. nsingular: overlapping pairs with coincident
    !! centres, left out (their Hessian is undefined); nfailed: PW solves that
    !! did not meet tol.
    !! info as energy_gradient (0; 1 = enlarge the pair list and call again;
    !! negative = an invalid argument, see the header), and -50 for too small
    !! rows/cols/vals. On info /= 0 nothing is computed (outputs zero).
    subroutine hessian_coo(shape_id, nd, n, q, a, b, box, g, skin, tol, maxit, nref, ref, &
            g_ref, maxp, pairs, nstate, state, nwork, work, maxnnz, rows, cols, vals, nnz, &
            xi, xi_c, e_gg, e_ss, nsingular, nfailed, info)
        use pyjam_hessian, only: system_hessian
        integer(c_int), intent(in) :: shape_id, nd, n, maxit, nref, maxp, nstate, nwork
        integer(c_int), intent(in) :: maxnnz
        real(c_double), intent(in) :: q(nd, n), a(n), b(n), box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, nref), g_ref(1), work(2, nwork)
        integer(c_int), intent(inout) :: pairs(2, maxp)
        integer(c_int64_t), intent(inout) :: state(nstate)
        integer(c_int), intent(inout) :: rows(maxnnz), cols(maxnnz)
        real(c_double), intent(inout) :: vals(maxnnz)
        integer(c_int), intent(out) :: nnz, nsingular, nfailed, info
        real(c_double), intent(out) :: xi(nd, n), xi_c(nd, n), e_gg, e_ss
        real(c_double), allocatable :: unit_len(:)
        integer :: col
        nnz = 0
        nsingular = 0
        nfailed = 0
        xi = 0.0_c_double
        xi_c = 0.0_c_double
        e_gg = 0.0_c_double
        e_ss = 0.0_c_double
        allocate(unit_len(max(n, 0)), source=1.0_c_double)
        call check_system(shape_id, nd, n, unit_len, a, b, box, g, skin, tol, maxit, &
            nref, maxp, nstate, state, nwork, 3, info)
        if (info /= status_ok) return
        if (int(maxnnz, c_int64_t) < 4_c_int64_t * nd * nd * maxp) then
            info = err_nnz_size
            return
        end if
        call prepare_evaluation(shape_id, nd, n, q, unit_len, a, b, box, g, skin, ref, &
            g_ref, maxp, pairs, state, work, col, info)
        if (info /= status_ok) return
        if (col > 0) then
            call system_hessian(shape_id, nd, n, 2, work(1, col), a, b, box, g, tol, maxit, &
                int(state(1)), pairs, work, maxnnz, rows, cols, vals, nnz, xi, xi_c, &
                e_gg, e_ss, nsingular, nfailed)
        else
            call system_hessian(shape_id, nd, n, nd, q, a, b, box, g, tol, maxit, &
                int(state(1)), pairs, work, maxnnz, rows, cols, vals, nnz, xi, xi_c, &
                e_gg, e_ss, nsingular, nfailed)
        end if
    end subroutine hessian_coo

    !> The Hessian in the minimizer's scaled coordinates (q as energy_gradient,
    !! with rot_len) and the Gauss-Newton matrix, assembled into a fixed block
    !! pattern in one pass over the pair list (pyjam_hessian::system_hessian_blocks
    !! has the rules; the pattern is pyjam_ldl's storage of the matrix
    !! permuted by iperm: block k of the permuted matrix is particle perm(k),
    !! iperm(perm(k)) = k; every column holds its diagonal block, last).
    !!
    !! Arguments as energy_gradient, plus: threshold (rattlers: fewer
    !! contacts, recursively; 0 = none), iperm(n), ap(n + 1), ai(nnzb);
    !! outputs hx, gx (nd, nd, nnzb), pk(21, maxp) and hitp(maxp) (pair terms
    !! and contact flags of the first npairs listed pairs), slotp(maxp),
    !! iwork(n + maxp) (workspaces), rattler(n), npairs (listed pairs),
    !! nmiss (contacts without a block: then hx, gx are not assembled; build
    !! the pattern of the flagged contacts and call again), nsingular,
    !! nfailed (as hessian_coo), hmax, gmax (largest |diagonal| of hx, gx).
    !! info as energy_gradient, -52 / -53 / -54 for an invalid pattern,
    !! permutation or threshold.
    subroutine hessian_blocks(shape_id, nd, n, q, rot_len, a, b, box, g, skin, tol, maxit, &
            nref, ref, g_ref, maxp, pairs, nstate, state, nwork, work, threshold, iperm, ap, &
            nnzb, ai, hx, gx, pk, hitp, slotp, iwork, rattler, npairs, nmiss, nsingular, &
            nfailed, hmax, gmax, info)
        use pyjam_hessian, only: system_hessian_blocks
        integer(c_int), intent(in) :: shape_id, nd, n, maxit, nref, maxp, nstate, nwork
        integer(c_int), intent(in) :: threshold, nnzb
        real(c_double), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, skin, tol
        real(c_double), intent(inout) :: ref(2, nref), g_ref(1), work(2, nwork)
        integer(c_int), intent(inout) :: pairs(2, maxp)
        integer(c_int64_t), intent(inout) :: state(nstate)
        integer(c_int), intent(in) :: iperm(n), ap(n + 1), ai(nnzb)
        real(c_double), intent(inout) :: hx(nd, nd, nnzb), gx(nd, nd, nnzb), pk(21, maxp)
        integer(c_int), intent(inout) :: hitp(maxp), slotp(maxp), iwork(n + maxp)
        integer(c_int), intent(out) :: rattler(n), npairs, nmiss, nsingular, nfailed, info
        real(c_double), intent(out) :: hmax, gmax
        integer :: col
        rattler = 0
        npairs = 0
        nmiss = 0
        nsingular = 0
        nfailed = 0
        hmax = 0.0_c_double
        gmax = 0.0_c_double
        call check_system(shape_id, nd, n, rot_len, a, b, box, g, skin, tol, maxit, &
            nref, maxp, nstate, state, nwork, 3, info)
        if (info /= status_ok) return
        if (threshold < 0) then
            info = err_threshold
            return
        end if
        call check_pattern(n, ap, nnzb, ai, info)
        if (info /= status_ok) return
        call check_inverse(n, iperm, iwork, info)
        if (info /= status_ok) return
        call prepare_evaluation(shape_id, nd, n, q, rot_len, a, b, box, g, skin, ref, &
            g_ref, maxp, pairs, state, work, col, info)
        if (info /= status_ok) return
        npairs = int(state(1), c_int)
        if (col > 0) then
            call system_hessian_blocks(shape_id, nd, n, 2, work(1, col), rot_len, a, b, box, g, &
                tol, maxit, npairs, pairs, work, threshold, iperm, ap, ai, hx, gx, pk, hitp, &
                slotp, iwork, rattler, nmiss, nsingular, nfailed, hmax, gmax)
        else
            call system_hessian_blocks(shape_id, nd, n, nd, q, rot_len, a, b, box, g, tol, &
                maxit, npairs, pairs, work, threshold, iperm, ap, ai, hx, gx, pk, hitp, &
                slotp, iwork, rattler, nmiss, nsingular, nfailed, hmax, gmax)
        end if
    end subroutine hessian_blocks

    !> Symbolic analysis of a block pattern (pyjam_ldl::ldl_symbolic): the
    !! elimination tree parent(n) and the column pointers lp(n + 1) of L
    !! (nnzl = lp(n + 1) - 1 blocks). iwork(2 n): workspace. info -52 for an
    !! invalid pattern (see hessian_blocks).
    subroutine ldl_analyse(n, ap, nnzb, ai, parent, lp, iwork, info)
        use pyjam_ldl, only: ldl_symbolic
        integer(c_int), intent(in) :: n, nnzb, ap(n + 1), ai(nnzb)
        integer(c_int), intent(out) :: parent(n), lp(n + 1), info
        integer(c_int), intent(inout) :: iwork(2 * n)
        parent = 0
        lp = 1
        call check_pattern(n, ap, nnzb, ai, info)
        if (info /= status_ok) return
        call ldl_symbolic(n, ap, ai, parent, lp, iwork(1), iwork(n + 1), info)
        if (info /= status_ok) info = err_pattern
    end subroutine ldl_analyse

    !> Numeric block LDL^T of A + shift I (pyjam_ldl::ldl_numeric) on the
    !! analysis (parent, lp) of the pattern (ap, ai): L (li, lx), the diagonal
    !! blocks' factors dl and pivots dpiv; nneg = pivots below
    !! -neg_tol (the inertia); zpivot = the block column of a zero or NaN
    !! pivot (0 if none; then nothing after it is valid). li, lx hold at
    !! least lp(n + 1) - 1 blocks (nnzl). y(nb, nb, n),
    !! iwork(3 n): workspaces. info -51, -52, -55, -56 for an invalid block
    !! size, pattern, analysis or factor size.
    subroutine ldl_factor(nb, n, ap, nnzb, ai, ax, shift, neg_tol, parent, lp, nnzl, li, lx, &
            dl, dpiv, y, iwork, nneg, zpivot, info)
        use pyjam_ldl, only: ldl_numeric
        integer(c_int), intent(in) :: nb, n, nnzb, nnzl, ap(n + 1), ai(nnzb), parent(n), lp(n + 1)
        real(c_double), intent(in) :: ax(nb, nb, nnzb), shift, neg_tol
        integer(c_int), intent(inout) :: li(nnzl), iwork(3 * n)
        real(c_double), intent(inout) :: lx(nb, nb, nnzl), y(nb, nb, n)
        real(c_double), intent(inout) :: dl(nb, nb, n), dpiv(nb, n)
        integer(c_int), intent(out) :: nneg, zpivot, info
        integer :: k
        nneg = 0
        zpivot = 0
        dl = 0.0_c_double
        dpiv = 0.0_c_double
        info = status_ok
        if (nb < 1 .or. nb > 3) then
            info = err_block_size
            return
        end if
        call check_pattern(n, ap, nnzb, ai, info)
        if (info /= status_ok) return
        call check_factor_size(n, lp, nnzl, info)
        if (info /= status_ok) return
        do k = 1, n
            if (parent(k) /= 0 .and. (parent(k) <= k .or. parent(k) > n)) then
                info = err_analysis
                return
            end if
        end do
        call ldl_numeric(nb, n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, dl, dpiv, &
            y, iwork, nneg, zpivot)
        if (zpivot < 0) then
            zpivot = 0
            info = err_analysis
        end if
    end subroutine ldl_factor

    !> x = (A + shift I)^-1 b from ldl_factor; b, x (nb, n) in the original
    !! block order (block k of the permuted matrix is perm(k)). y(nb, n):
    !! workspace. info -51, -53, -55, -56 as ldl_factor.
    subroutine ldl_solve(nb, n, perm, lp, nnzl, li, lx, dl, dpiv, b, x, y, info)
        use pyjam_ldl, only: block_solve
        integer(c_int), intent(in) :: nb, n, nnzl, perm(n), lp(n + 1), li(nnzl)
        real(c_double), intent(in) :: lx(nb, nb, nnzl), dl(nb, nb, n), dpiv(nb, n), b(nb, n)
        real(c_double), intent(out) :: x(nb, n)
        real(c_double), intent(inout) :: y(nb, n)
        integer(c_int), intent(out) :: info
        x = 0.0_c_double
        call check_factor(nb, n, perm, lp, nnzl, li, info)
        if (info /= status_ok) return
        call block_solve(nb, n, perm, lp, li, lx, dl, dpiv, b, x, y)
    end subroutine ldl_solve

    !> A direction of negative curvature from ldl_factor
    !! (pyjam_ldl::block_direction): v^T (A + shift I) v = pivot, the most
    !! negative scalar pivot (v = 0 if none is negative; pivot = the smallest).
    !! y(nb, n): workspace. info as ldl_solve.
    subroutine ldl_direction(nb, n, perm, lp, nnzl, li, lx, dl, dpiv, v, y, pivot, info)
        use pyjam_ldl, only: block_direction
        integer(c_int), intent(in) :: nb, n, nnzl, perm(n), lp(n + 1), li(nnzl)
        real(c_double), intent(in) :: lx(nb, nb, nnzl), dl(nb, nb, n), dpiv(nb, n)
        real(c_double), intent(out) :: v(nb, n), pivot
        real(c_double), intent(inout) :: y(nb, n)
        integer(c_int), intent(out) :: info
        v = 0.0_c_double
        pivot = 0.0_c_double
        call check_factor(nb, n, perm, lp, nnzl, li, info)
        if (info /= status_ok) return
        call block_direction(nb, n, perm, lp, li, lx, dl, dpiv, v, y, pivot)
    end subroutine ldl_direction

    !> y = (A + shift I) x for the block pattern (ap, ai, ax) of the matrix
    !! permuted by perm (pyjam_ldl::block_matvec); x, y in the original order.
    subroutine ldl_matvec(nb, n, perm, ap, nnzb, ai, ax, shift, x, y, info)
        use pyjam_ldl, only: block_matvec
        integer(c_int), intent(in) :: nb, n, nnzb, perm(n), ap(n + 1), ai(nnzb)
        real(c_double), intent(in) :: ax(nb, nb, nnzb), shift, x(nb, n)
        real(c_double), intent(out) :: y(nb, n)
        integer(c_int), intent(out) :: info
        integer :: k
        y = 0.0_c_double
        info = status_ok
        if (nb < 1 .or. nb > 3) then
            info = err_block_size
            return
        end if
        call check_pattern(n, ap, nnzb, ai, info)
        if (info /= status_ok) return
        do k = 1, n
            if (perm(k) < 1 .or. perm(k) > n) then
                info = err_perm
                return
            end if
        end do
        call block_matvec(nb, n, perm, ap, ai, ax, shift, x, y)
    end subroutine ldl_matvec

    !> A minimum degree order of the graph on n nodes with the edges (1-based)
    !! (pyjam_ldl::minimum_degree): perm(k) = the node eliminated k-th.
    !! bits(words, n) with words = (n + 63) / 64, iwork(2 n): workspaces.
    !! info -53 for an edge outside 1..n or the wrong number of words.
    subroutine ldl_order(n, ne, edges, words, bits, iwork, perm, info)
        use pyjam_ldl, only: minimum_degree
        integer(c_int), intent(in) :: n, ne, words, edges(2, ne)
        integer(c_int64_t), intent(inout) :: bits(words, n)
        integer(c_int), intent(inout) :: iwork(2 * n)
        integer(c_int), intent(out) :: perm(n), info
        perm = 0
        info = err_perm
        if (n < 1 .or. words /= (n + 63) / 64) return
        if (ne > 0) then
            if (any(edges < 1 .or. edges > n)) return
        end if
        info = status_ok
        call minimum_degree(n, ne, edges, words, bits, iwork(1), iwork(n + 1), perm)
    end subroutine ldl_order

    !> A valid block pattern: ap(1) = 1, nondecreasing, ap(n + 1) = nnzb + 1;
    !! in column k the rows strictly ascending within 1..k, the last one k.
    pure subroutine check_pattern(n, ap, nnzb, ai, info)
        integer(c_int), intent(in) :: n, nnzb, ap(n + 1), ai(nnzb)
        integer(c_int), intent(out) :: info
        integer :: k, p
        info = err_pattern
        if (n < 1 .or. ap(1) /= 1 .or. ap(n + 1) /= nnzb + 1) return
        do k = 1, n
            if (ap(k + 1) <= ap(k)) return
            if (ai(ap(k + 1) - 1) /= k .or. ai(ap(k)) < 1) return
            do p = ap(k) + 1, ap(k + 1) - 1
                if (ai(p) <= ai(p - 1)) return
            end do
        end do
        info = status_ok
    end subroutine check_pattern

    !> iperm a permutation of 1..n (flag: workspace of n entries).
    pure subroutine check_inverse(n, iperm, flag, info)
        integer(c_int), intent(in) :: n, iperm(n)
        integer(c_int), intent(inout) :: flag(*)
        integer(c_int), intent(out) :: info
        integer :: k
        info = err_perm
        flag(1:n) = 0
        do k = 1, n
            if (iperm(k) < 1 .or. iperm(k) > n) return
            if (flag(iperm(k)) /= 0) return
            flag(iperm(k)) = 1
        end do
        info = status_ok
    end subroutine check_inverse

    !> lp(1) = 1, nondecreasing, lp(n + 1) - 1 <= nnzl (li, lx hold L).
    pure subroutine check_factor_size(n, lp, nnzl, info)
        integer(c_int), intent(in) :: n, lp(n + 1), nnzl
        integer(c_int), intent(out) :: info
        integer :: k
        info = err_factor_size
        if (n < 1 .or. lp(1) /= 1 .or. lp(n + 1) - 1 > nnzl) return
        do k = 1, n
            if (lp(k + 1) < lp(k)) return
        end do
        info = status_ok
    end subroutine check_factor_size

    !> The factor's indices in range (block size, perm, lp, li).
    pure subroutine check_factor(nb, n, perm, lp, nnzl, li, info)
        integer(c_int), intent(in) :: nb, n, nnzl, perm(n), lp(n + 1), li(nnzl)
        integer(c_int), intent(out) :: info
        integer :: k
        if (nb < 1 .or. nb > 3) then
            info = err_block_size
            return
        end if
        call check_factor_size(n, lp, nnzl, info)
        if (info /= status_ok) return
        do k = 1, n
            if (perm(k) < 1 .or. perm(k) > n) then
                info = err_perm
                return
            end if
        end do
        if (lp(n + 1) > 1) then
            if (any(li(1:lp(n + 1) - 1) < 1 .or. li(1:lp(n + 1) - 1) > n)) info = err_analysis
        end if
    end subroutine check_factor

end module pyjam_api
