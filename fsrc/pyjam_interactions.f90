!> Harmonic repulsion V = (1/2) sum (1 - r/sigma)^2 (eps = 1) for disks,
!! rigid dimers and ellipses: total energy, gradient, and contact records.
!!
!! Coordinates q(nd, n): rows 1-2 the centre (x, y); for dimers and ellipses
!! (nd = 3) row 3 holds rot_len(i) * theta_i, theta counter-clockwise from +x.
!! The gradient has the same layout: dV/dx, dV/dy, dV/dq3 = dV/dtheta / rot_len.
!! rot_len = 1 gives the raw angle; minimizers pass a length per particle to
!! balance rotational against translational stiffness.
!!
!! Shapes: 0 = disk (diameter b), 1 = dimer (two disks of diameter b whose
!! centres sit at +-(a - b)/2 u), 2 = ellipse (FULL axes a >= b).
!!
!! The pair physics of each shape is written once, in one kernel per shape
!! (`disk_pair`, `dimer_pair`, `ellipse_pair`: energy, dV/dr_ij, dV/dtheta_i,
!! dV/dtheta_j, overlap), which the energy loop and the contact records call;
!! other modules (pyjam_hessian's disk and monomer terms) call them through
!! the public out-of-line copies disk_kernel, dimer_kernel, ellipse_kernel.
!!
!! Scratch work(2, n_work_columns(shape, n)), owned by the caller (filled by
!! `prepare_work` at every evaluation):
!!   disks     columns 1..n:      centres wrapped into the box (far inputs only)
!!   dimers    columns 1..n:      cos and sin of theta
!!             columns n+1..3n:   monomer sites (site 2k-1 at r_k + d_k u_k, site
!!                                2k at r_k - d_k u_k, d_k = (a_k - b_k)/2),
!!                                from the wrapped centres for far inputs
!!   ellipses  columns 1..n:      cos and sin of theta
!!             columns n+1..2n:   centres wrapped into the box (far inputs only)
!! The pair list is over particles for disks and ellipses and over monomer
!! sites for dimers.
!!
!! Far inputs: centres farther than `far_box_lengths` box lengths from the
!! origin are mapped into the primary box (exactly, pyjam_periodic::wrap_point)
!! before the pair list and the pair loops see them, so that no separation
!! overflows and the loops may use the fast minimum image for any finite q.
module pyjam_interactions
    use pyjam_kinds, only: dp, i8
    use pyjam_contact, only: pw_coefficients, pw_maximize, pw_gradient
    use pyjam_neighbours, only: update_pairs
    use pyjam_periodic, only: wrap_point
    use pyjam_status, only: err_q
    implicit none
    private
    public :: shape_disk, shape_dimer, shape_ellipse, n_contact_reals, far_box_lengths
    public :: n_sites, n_work_columns, particles_valid, evaluate, evaluate_contacts
    public :: prepare_evaluation, disk_kernel, dimer_kernel, ellipse_kernel

    integer, parameter :: shape_disk = 0, shape_dimer = 1, shape_ellipse = 2
    !> reals per contact record: fx, fy (force on i), rx, ry (r_ij), overlap,
    !! torque on i, torque on j, pix, piy, pjx, pjy (contact point from i, j)
    integer, parameter :: n_contact_reals = 11
    !> centres farther than this many box lengths from the origin are mapped
    !! into the primary box before an evaluation
    real(dp), parameter :: far_box_lengths = 2.0_dp**20

contains

    include 'pyjam_min_image.inc'

    ! ------------------------------------------------------------------
    ! per-pair kernels: the pair physics, once per shape
    ! ------------------------------------------------------------------

    !> One disk-disk (or monomer-monomer) overlap.
    pure subroutine disk_pair(dx, dy, sig, hit, v, gx, gy, h)
        real(dp), intent(in) :: dx, dy             !! separation r_ij (minimum image)
        real(dp), intent(in) :: sig                !! contact distance (b_i + b_j)/2
        logical, intent(out) :: hit                !! r < sigma
        real(dp), intent(out) :: v, gx, gy, h      !! energy, dV/dr_ij, overlap 1 - r/sigma
        real(dp) :: r2, r, c
        r2 = dx * dx + dy * dy
        hit = r2 < sig * sig
        v = 0.0_dp
        gx = 0.0_dp
        gy = 0.0_dp
        h = 0.0_dp
        if (.not. hit) return
        r = sqrt(r2)
        h = 1.0_dp - r / sig
        v = 0.5_dp * h * h
        if (r > 0.0_dp) then
            c = -h / (sig * r)
            gx = c * dx
            gy = c * dy
        end if
    end subroutine disk_pair

    !> One monomer pair of two dimers: the disk term of the monomers and the
    !! derivatives with respect to the two orientations. The monomer of i sits
    !! at r_i + d_i u_i (d_i = +-(a_i - b_i)/2 for its two monomers), so
    !! d(monomer)/d theta_i = d_i (-sin, cos) and dV/dtheta_i = d_i u_i x dV/dr_ij;
    !! likewise for j with the opposite sign.
    pure subroutine dimer_pair(dx, dy, sig, di, ci, si, dj, cj, sj, hit, v, gx, gy, &
            dti, dtj, h)
        real(dp), intent(in) :: dx, dy             !! monomer separation (minimum image)
        real(dp), intent(in) :: sig                !! monomer contact distance
        real(dp), intent(in) :: di, ci, si         !! signed offset of i's monomer, cos, sin of theta_i
        real(dp), intent(in) :: dj, cj, sj         !! the same for j
        logical, intent(out) :: hit
        real(dp), intent(out) :: v, gx, gy         !! energy, dV/dr_ij
        real(dp), intent(out) :: dti, dtj          !! dV/dtheta_i, dV/dtheta_j
        real(dp), intent(out) :: h                 !! overlap 1 - r/sigma
        call disk_pair(dx, dy, sig, hit, v, gx, gy, h)
        dti = di * (gy * ci - gx * si)
        dtj = -(dj * (gy * cj - gx * sj))
    end subroutine dimer_pair

    !> One ellipse-ellipse overlap through the PW contact function.
    pure subroutine ellipse_pair(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol, &
            maxit, hit, v, g, gti, gtj, h, lam, wx, wy, iters)
        real(dp), intent(in) :: dx, dy             !! separation r_ij (minimum image)
        real(dp), intent(in) :: ci, si, cj, sj     !! cos, sin of theta_i, theta_j
        real(dp), intent(in) :: ai, bi, aj, bj     !! FULL axes
        real(dp), intent(in) :: tol                !! PW Newton tolerance
        integer, intent(in) :: maxit               !! PW Newton cap
        logical, intent(out) :: hit
        real(dp), intent(out) :: v, g(2)           !! energy, dV/dr_ij
        real(dp), intent(out) :: gti, gtj          !! dV/dtheta_i, dV/dtheta_j
        real(dp), intent(out) :: h                 !! overlap 1 - r/sigma
        real(dp), intent(out) :: lam, wx, wy       !! PW lambda and w = M^-1 r (contact point)
        integer, intent(out) :: iters              !! Newton updates (0: no solve)
        real(dp) :: r2, na, nb, da, db, cab, lam0, fstar, fmin, s, c, rmax
        real(dp) :: dfdr(2), dfdti, dfdtj, proj(4)

        hit = .false.
        v = 0.0_dp
        g = 0.0_dp
        gti = 0.0_dp
        gtj = 0.0_dp
        h = 0.0_dp
        lam = 0.5_dp
        wx = 0.0_dp
        wy = 0.0_dp
        iters = 0
        r2 = dx * dx + dy * dy
        rmax = 0.5_dp * (ai + aj)
        if (r2 >= rmax * rmax) return
        if (r2 <= 0.0_dp) then
            ! coincident centres: full overlap, no defined direction, no force
            hit = .true.
            h = 1.0_dp
            v = 0.5_dp
            return
        end if
        call pw_coefficients(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, &
            na, nb, da, db, cab, lam0, proj)
        fmin = 1.0_dp
        if (4.0_dp * r2 < (bi + bj)**2) fmin = 0.0_dp   ! surely overlapping
        call pw_maximize(na, nb, da, db, cab, lam0, tol, maxit, fmin, &
            lam, fstar, iters)
        if (fstar >= 1.0_dp) return
        hit = .true.
        call pw_gradient(proj, ci, si, ai, bi, cj, sj, aj, bj, da, db, cab, lam, &
            dfdr, dfdti, dfdtj, wx, wy)
        s = sqrt(fstar)
        h = 1.0_dp - s
        v = 0.5_dp * h * h
        c = -h / (2.0_dp * s)
        g = c * dfdr
        gti = c * dfdti
        gtj = c * dfdtj
    end subroutine ellipse_pair

    ! The kernels for other modules (pyjam_hessian, the unit tests): out-of-line
    ! entry points, so that the kernels themselves stay private and are inlined
    ! into the pair loops here (public, gfortran stopped inlining disk_pair and
    ! dimer_pair: disk and dimer energy loops 1.4-1.6x slower, measured).

    !> disk_pair (same arguments).
    pure subroutine disk_kernel(dx, dy, sig, hit, v, gx, gy, h)
        real(dp), intent(in) :: dx, dy, sig
        logical, intent(out) :: hit
        real(dp), intent(out) :: v, gx, gy, h
        call disk_pair(dx, dy, sig, hit, v, gx, gy, h)
    end subroutine disk_kernel

    !> dimer_pair (same arguments).
    pure subroutine dimer_kernel(dx, dy, sig, di, ci, si, dj, cj, sj, hit, v, gx, gy, &
            dti, dtj, h)
        real(dp), intent(in) :: dx, dy, sig, di, ci, si, dj, cj, sj
        logical, intent(out) :: hit
        real(dp), intent(out) :: v, gx, gy, dti, dtj, h
        call dimer_pair(dx, dy, sig, di, ci, si, dj, cj, sj, hit, v, gx, gy, dti, dtj, h)
    end subroutine dimer_kernel

    !> ellipse_pair (same arguments).
    pure subroutine ellipse_kernel(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol, &
            maxit, hit, v, g, gti, gtj, h, lam, wx, wy, iters)
        real(dp), intent(in) :: dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol
        integer, intent(in) :: maxit
        logical, intent(out) :: hit
        real(dp), intent(out) :: v, g(2), gti, gtj, h, lam, wx, wy
        integer, intent(out) :: iters
        call ellipse_pair(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol, maxit, hit, v, g, &
            gti, gtj, h, lam, wx, wy, iters)
    end subroutine ellipse_kernel

    ! ------------------------------------------------------------------
    ! loops over the pair list
    ! ------------------------------------------------------------------

    !> Total energy and gradient over a pair list of sites xs.
    !! stats(1) += Newton updates, stats(2) += PW solves, stats(3) += solves
    !! that hit maxit (ellipses only).
    pure subroutine system_energy(shape, nd, n, ldx, xs, rot_len, a, b, work, box, &
            g, tol, maxit, npairs, pairs, energy, grad, stats)
        integer, intent(in) :: shape, nd, n, ldx
        real(dp), intent(in) :: xs(ldx, *)   !! site positions in rows 1, 2
        real(dp), intent(in) :: rot_len(n), a(n), b(n), box, g, tol
        real(dp), intent(in) :: work(2, *)
        integer, intent(in) :: maxit, npairs, pairs(2, npairs)
        real(dp), intent(out) :: energy, grad(nd, n)
        integer(i8), intent(inout) :: stats(3)
        real(dp) :: dx, dy, shift, v, gx, gy, h, gr(2), dti, dtj, lam, wx, wy, inv_box
        integer :: p, i, j, si, sj, iters
        logical :: hit

        shift = g * box
        inv_box = 1.0_dp / box
        energy = 0.0_dp
        grad = 0.0_dp
        select case (shape)
        case (shape_disk)
            do p = 1, npairs
                i = pairs(1, p)
                j = pairs(2, p)
                dx = xs(1, i) - xs(1, j)
                dy = xs(2, i) - xs(2, j)
                call min_image_near(dx, dy, box, inv_box, shift)
                call disk_pair(dx, dy, 0.5_dp * (b(i) + b(j)), hit, v, gx, gy, h)
                if (.not. hit) cycle
                energy = energy + v
                call add_pair_force(grad, i, j, gx, gy)
            end do
        case (shape_dimer)
            ! pairs of monomer sites; owner i = (si + 1) / 2
            do p = 1, npairs
                si = pairs(1, p)
                sj = pairs(2, p)
                dx = xs(1, si) - xs(1, sj)
                dy = xs(2, si) - xs(2, sj)
                call min_image_near(dx, dy, box, inv_box, shift)
                i = (si + 1) / 2
                j = (sj + 1) / 2
                call dimer_pair(dx, dy, 0.5_dp * (b(i) + b(j)), monomer_offset(si, a(i), b(i)), &
                    work(1, i), work(2, i), monomer_offset(sj, a(j), b(j)), work(1, j), &
                    work(2, j), hit, v, gx, gy, dti, dtj, h)
                if (.not. hit) cycle
                energy = energy + v
                call add_pair_force(grad, i, j, gx, gy)
                grad(3, i) = grad(3, i) + dti / rot_len(i)
                grad(3, j) = grad(3, j) + dtj / rot_len(j)
            end do
        case (shape_ellipse)
            do p = 1, npairs
                i = pairs(1, p)
                j = pairs(2, p)
                dx = xs(1, i) - xs(1, j)
                dy = xs(2, i) - xs(2, j)
                call min_image_near(dx, dy, box, inv_box, shift)
                call ellipse_pair(dx, dy, work(1, i), work(2, i), a(i), b(i), &
                    work(1, j), work(2, j), a(j), b(j), tol, maxit, &
                    hit, v, gr, dti, dtj, h, lam, wx, wy, iters)
                if (iters > 0) then
                    stats(1) = stats(1) + min(iters, maxit)
                    stats(2) = stats(2) + 1
                    if (iters > maxit) stats(3) = stats(3) + 1
                end if
                if (.not. hit) cycle
                energy = energy + v
                call add_pair_force(grad, i, j, gr(1), gr(2))
                grad(3, i) = grad(3, i) + dti / rot_len(i)
                grad(3, j) = grad(3, j) + dtj / rot_len(j)
            end do
        end select
    end subroutine system_energy

    !> Translational part of a pair term: dV/dr_ij added to i, subtracted from j.
    pure subroutine add_pair_force(grad, i, j, gx, gy)
        real(dp), intent(inout) :: grad(:, :)
        integer, intent(in) :: i, j
        real(dp), intent(in) :: gx, gy
        grad(1, i) = grad(1, i) + gx
        grad(2, i) = grad(2, i) + gy
        grad(1, j) = grad(1, j) - gx
        grad(2, j) = grad(2, j) - gy
    end subroutine add_pair_force

    !> Signed offset +-(a - b)/2 of monomer site s from its dimer's centre along
    !! u: + for the odd site, - for the even one.
    pure real(dp) function monomer_offset(s, a, b)
        integer, intent(in) :: s
        real(dp), intent(in) :: a, b
        monomer_offset = merge(1.0_dp, -1.0_dp, mod(s, 2) == 1) * 0.5_dp * (a - b)
    end function monomer_offset

    !> Contact records over a pair list of sites xs (see n_contact_reals for
    !! the layout). cint(:, c) = (i, j, k_i, k_j), monomer indices 0 (+o) or
    !! 1 (-o) for dimers and -1 otherwise. Contact points are computed only if
    !! want_points; otherwise those slots are zero. Returns nc, the number of
    !! contacts found; only the first maxc are stored.
    subroutine system_contacts(shape, n, ldx, xs, a, b, work, box, g, tol, maxit, &
            npairs, pairs, want_points, maxc, nc, cint, creal)
        integer, intent(in) :: shape, n, ldx
        real(dp), intent(in) :: xs(ldx, *)   !! site positions in rows 1, 2
        real(dp), intent(in) :: a(n), b(n), box, g, tol
        real(dp), intent(in) :: work(2, *)
        integer, intent(in) :: maxit, npairs, pairs(2, npairs)
        logical, intent(in) :: want_points
        integer, intent(in) :: maxc
        integer, intent(out) :: nc
        integer, intent(inout) :: cint(4, maxc)
        real(dp), intent(inout) :: creal(n_contact_reals, maxc)
        real(dp) :: dx, dy, shift, v, gx, gy, h, gr(2), dti, dtj, lam, wx, wy
        real(dp) :: oxi, oyi, oxj, oyj, di, dj, fi, fj, inv_box, rec(n_contact_reals)
        integer :: p, si, sj, i, j, iters
        logical :: hit

        shift = g * box
        inv_box = 1.0_dp / box
        nc = 0
        do p = 1, npairs
            si = pairs(1, p)
            sj = pairs(2, p)
            dx = xs(1, si) - xs(1, sj)
            dy = xs(2, si) - xs(2, sj)
            call min_image_near(dx, dy, box, inv_box, shift)
            rec = 0.0_dp
            select case (shape)
            case (shape_disk)
                i = si
                j = sj
                call disk_pair(dx, dy, 0.5_dp * (b(i) + b(j)), hit, v, gx, gy, h)
                if (.not. hit) cycle
                rec(1:5) = [-gx, -gy, dx, dy, h]
                if (want_points) then
                    fi = b(i) / (b(i) + b(j))
                    fj = b(j) / (b(i) + b(j))
                    rec(8:11) = [-fi * dx, -fi * dy, fj * dx, fj * dy]
                end if
                call push(i, j, -1, -1)
            case (shape_dimer)
                ! (si, sj) are monomer sites, (dx, dy) their separation
                i = (si + 1) / 2
                j = (sj + 1) / 2
                di = monomer_offset(si, a(i), b(i))
                dj = monomer_offset(sj, a(j), b(j))
                call dimer_pair(dx, dy, 0.5_dp * (b(i) + b(j)), di, work(1, i), work(2, i), &
                    dj, work(1, j), work(2, j), hit, v, gx, gy, dti, dtj, h)
                if (.not. hit) cycle
                oxi = di * work(1, i)
                oyi = di * work(2, i)
                oxj = dj * work(1, j)
                oyj = dj * work(2, j)
                ! centre separation r_ij = monomer separation - (o_i - o_j)
                rec(1:7) = [-gx, -gy, dx - oxi + oxj, dy - oyi + oyj, h, -dti, -dtj]
                if (want_points) then
                    fi = b(i) / (b(i) + b(j))
                    fj = b(j) / (b(i) + b(j))
                    rec(8:11) = [oxi - fi * dx, oyi - fi * dy, oxj + fj * dx, oyj + fj * dy]
                end if
                call push(i, j, 1 - mod(si, 2), 1 - mod(sj, 2))
            case (shape_ellipse)
                i = si
                j = sj
                call ellipse_pair(dx, dy, work(1, i), work(2, i), a(i), b(i), &
                    work(1, j), work(2, j), a(j), b(j), tol, maxit, hit, v, gr, &
                    dti, dtj, h, lam, wx, wy, iters)
                if (.not. hit) cycle
                rec(1:7) = [-gr(1), -gr(2), dx, dy, h, -dti, -dtj]
                if (want_points) then
                    ! effective contact point r_i - (1 - lam) A w = r_j + lam B w
                    call apply_shape(work(1, i), work(2, i), a(i), b(i), wx, wy, &
                        rec(8), rec(9))
                    rec(8:9) = -(1.0_dp - lam) * rec(8:9)
                    call apply_shape(work(1, j), work(2, j), a(j), b(j), wx, wy, &
                        rec(10), rec(11))
                    rec(10:11) = lam * rec(10:11)
                end if
                call push(i, j, -1, -1)
            end select
        end do

    contains

        subroutine push(i, j, ki, kj)
            integer, intent(in) :: i, j, ki, kj
            nc = nc + 1
            if (nc <= maxc) then
                cint(:, nc) = [i, j, ki, kj]
                creal(:, nc) = rec
            end if
        end subroutine push

    end subroutine system_contacts

    !> y = A x with A = (a/2)^2 u u^T + (b/2)^2 v v^T.
    pure subroutine apply_shape(c, s, a, b, x, y, ox, oy)
        real(dp), intent(in) :: c, s, a, b, x, y
        real(dp), intent(out) :: ox, oy
        real(dp) :: xu, xv
        xu = x * c + y * s
        xv = y * c - x * s
        xu = 0.25_dp * a * a * xu
        xv = 0.25_dp * b * b * xv
        ox = xu * c - xv * s
        oy = xu * s + xv * c
    end subroutine apply_shape

    ! ------------------------------------------------------------------
    ! workspace and the two evaluations
    ! ------------------------------------------------------------------

    !> Number of pair-list sites: 2n for dimers, n otherwise.
    pure integer function n_sites(shape, n)
        integer, intent(in) :: shape, n
        n_sites = merge(2 * n, n, shape == shape_dimer)
    end function n_sites

    !> Columns of the scratch array work(2, :) (see the module header).
    pure integer function n_work_columns(shape, n)
        integer, intent(in) :: shape, n
        select case (shape)
        case (shape_dimer)
            n_work_columns = 3 * n
        case (shape_ellipse)
            n_work_columns = 2 * n
        case default
            n_work_columns = n
        end select
    end function n_work_columns

    !> Classify coordinates: -1 if any entry of q is NaN or infinite, 1 if a
    !! centre lies farther than far_box_lengths box lengths from the origin,
    !! 0 otherwise. Branch-free passes (vectorizable), no early exit.
    pure integer function coordinate_class(nd, n, q, box)
        integer, intent(in) :: nd, n
        real(dp), intent(in) :: q(nd, n), box
        real(dp) :: lim, big
        integer :: i
        integer(i8) :: kx, ky, kt
        ! one counter per condition: gfortran vectorizes such loops
        lim = far_box_lengths * box
        big = huge(1.0_dp)
        kx = 0
        ky = 0
        kt = 0
        do i = 1, n
            if (.not. abs(q(1, i)) <= lim) kx = kx + 1
            if (.not. abs(q(2, i)) <= lim) ky = ky + 1
        end do
        coordinate_class = 0
        if (kx + ky > 0) then
            coordinate_class = 1
            kx = 0
            ky = 0
            do i = 1, n
                if (.not. abs(q(1, i)) <= big) kx = kx + 1
                if (.not. abs(q(2, i)) <= big) ky = ky + 1
            end do
        end if
        if (nd == 3) then
            do i = 1, n
                if (.not. abs(q(3, i)) <= big) kt = kt + 1
            end do
        end if
        if (kx + ky + kt > 0) coordinate_class = -1
    end function coordinate_class

    !> True if every particle has 0 < rot_len finite, min_length <= b <= a
    !! < box / 2, and its pair-list sites an extent (b for dimer monomers, a
    !! otherwise) below box / 2 - skin (pyjam_checks::check_system). One
    !! counter per condition: gfortran vectorizes such loops, not one with
    !! .and. (branches); it lives here, not in pyjam_checks, because inlined
    !! there it was not vectorized.
    pure logical function particles_valid(shape, n, rot_len, a, b, box, skin, min_length)
        integer, intent(in) :: shape, n
        real(dp), intent(in) :: rot_len(n), a(n), b(n), box, skin, min_length
        real(dp) :: half, lim_e, big
        integer :: i
        integer(i8) :: k1, k2, k3, k4, k5, k6
        half = 0.5_dp * box
        lim_e = half - skin
        big = huge(1.0_dp)
        k1 = 0
        k2 = 0
        k3 = 0
        k4 = 0
        k5 = 0
        k6 = 0
        do i = 1, n
            if (.not. rot_len(i) > 0.0_dp) k1 = k1 + 1
            if (.not. rot_len(i) <= big) k2 = k2 + 1
            if (.not. b(i) >= min_length) k3 = k3 + 1
            if (.not. a(i) >= b(i)) k4 = k4 + 1
            if (.not. a(i) < half) k5 = k5 + 1
        end do
        if (shape == shape_dimer) then
            do i = 1, n
                if (.not. b(i) < lim_e) k6 = k6 + 1
            end do
        else
            do i = 1, n
                if (.not. a(i) < lim_e) k6 = k6 + 1
            end do
        end if
        particles_valid = k1 + k2 + k3 + k4 + k5 + k6 == 0
    end function particles_valid

    !> Fill the scratch array for coordinates q (layout in the module header).
    pure subroutine prepare_work(shape, nd, n, q, rot_len, a, b, box, g, far, work)
        integer, intent(in) :: shape, nd, n
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g
        logical, intent(in) :: far
        real(dp), intent(inout) :: work(2, *)
        real(dp) :: d, x, y, c, s
        integer :: i
        select case (shape)
        case (shape_dimer)
            do i = 1, n
                c = cos(q(3, i) / rot_len(i))
                s = sin(q(3, i) / rot_len(i))
                work(1, i) = c
                work(2, i) = s
                d = 0.5_dp * (a(i) - b(i))
                x = q(1, i)
                y = q(2, i)
                if (far) call wrap_point(q(1, i), q(2, i), box, g, x, y)
                work(1, n + 2 * i - 1) = x + d * c
                work(2, n + 2 * i - 1) = y + d * s
                work(1, n + 2 * i) = x - d * c
                work(2, n + 2 * i) = y - d * s
            end do
        case (shape_ellipse)
            do i = 1, n
                work(1, i) = cos(q(3, i) / rot_len(i))
                work(2, i) = sin(q(3, i) / rot_len(i))
            end do
            if (far) then
                do i = 1, n
                    call wrap_point(q(1, i), q(2, i), box, g, work(1, n + i), work(2, n + i))
                end do
            end if
        case default
            if (far) then
                do i = 1, n
                    call wrap_point(q(1, i), q(2, i), box, g, work(1, i), work(2, i))
                end do
            end if
        end select
    end subroutine prepare_work

    !> First work column of the site positions the loops read (0: read q).
    pure integer function site_column(shape, n, far)
        integer, intent(in) :: shape, n
        logical, intent(in) :: far
        select case (shape)
        case (shape_dimer)
            site_column = n + 1
        case (shape_ellipse)
            site_column = merge(n + 1, 0, far)
        case default
            site_column = merge(1, 0, far)
        end select
    end function site_column

    !> Everything an evaluation at q reads, made current: the coordinates
    !! classified, the scratch filled (layout in the module header) and the pair
    !! list refreshed. col = the first work column of the site positions the
    !! pair loops read (xs = work(1:2, col:)), or 0 if they read q itself.
    !! info = 1 if the pair list needs more than maxp slots (state(3) = pairs
    !! needed), err_q if q is not finite (nothing else touched). The contact
    !! records and pyjam_hessian start here, and `evaluate` writes the same
    !! steps out, so all of them see the same separations (far coordinates
    !! included: the unit tests compare each with its wrapped image). Arguments
    !! are trusted (the facade validates them).
    subroutine prepare_evaluation(shape, nd, n, q, rot_len, a, b, box, g, skin, ref, &
            g_ref, maxp, pairs, state, work, col, info)
        integer, intent(in) :: shape, nd, n, maxp
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, skin
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1)
        real(dp), intent(inout) :: work(2, n_work_columns(shape, n))
        integer, intent(inout) :: pairs(2, maxp)
        integer(i8), intent(inout) :: state(3)
        integer, intent(out) :: col, info
        integer :: cls
        col = 0
        cls = coordinate_class(nd, n, q, box)
        if (cls < 0) then
            info = err_q
            return
        end if
        call prepare_work(shape, nd, n, q, rot_len, a, b, box, g, cls == 1, work)
        col = site_column(shape, n, cls == 1)
        if (col > 0) then
            call refresh_pairs(shape, n, 2, work(1, col), a, b, box, g, skin, ref, g_ref, &
                maxp, pairs, state, info)
        else
            call refresh_pairs(shape, n, nd, q, a, b, box, g, skin, ref, g_ref, maxp, &
                pairs, state, info)
        end if
    end subroutine prepare_evaluation

    !> Scratch, pair list and energy + gradient in one go (the hot path).
    !! info = 1 if the pair list needs more than maxp slots, err_q if q is
    !! not finite (then energy = 0, grad = 0). Arguments are trusted (the
    !! facade validates them).
    subroutine evaluate(shape, nd, n, q, rot_len, a, b, box, g, skin, tol, maxit, &
            ref, g_ref, maxp, pairs, state, work, stats, energy, grad, info)
        integer, intent(in) :: shape, nd, n, maxit, maxp
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, skin, tol
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1)
        real(dp), intent(inout) :: work(2, n_work_columns(shape, n))
        integer, intent(inout) :: pairs(2, maxp)
        integer(i8), intent(inout) :: state(3), stats(3)
        real(dp), intent(out) :: energy, grad(nd, n)
        integer, intent(out) :: info
        integer :: cls, col
        ! prepare_evaluation's steps written out (the hot path): calling it cost
        ! the dimer energy about 3 % at N = 480 (benchmarks/compare_builds.py)
        cls = coordinate_class(nd, n, q, box)
        if (cls < 0) then
            energy = 0.0_dp
            grad = 0.0_dp
            info = err_q
            return
        end if
        call prepare_work(shape, nd, n, q, rot_len, a, b, box, g, cls == 1, work)
        col = site_column(shape, n, cls == 1)
        if (col > 0) then
            call refresh_pairs(shape, n, 2, work(1, col), a, b, box, g, skin, ref, g_ref, &
                maxp, pairs, state, info)
        else
            call refresh_pairs(shape, n, nd, q, a, b, box, g, skin, ref, g_ref, maxp, &
                pairs, state, info)
        end if
        if (info /= 0) then
            energy = 0.0_dp
            grad = 0.0_dp
            return
        end if
        if (col > 0) then
            call system_energy(shape, nd, n, 2, work(1, col), rot_len, a, b, work, box, &
                g, tol, maxit, int(state(1)), pairs, energy, grad, stats)
        else
            call system_energy(shape, nd, n, nd, q, rot_len, a, b, work, box, g, tol, &
                maxit, int(state(1)), pairs, energy, grad, stats)
        end if
    end subroutine evaluate

    !> Scratch, pair list and contact records in one go (info as evaluate).
    subroutine evaluate_contacts(shape, nd, n, q, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, want_points, maxc, nc, &
            cint, creal, info)
        integer, intent(in) :: shape, nd, n, maxit, maxp, maxc
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, skin, tol
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1)
        real(dp), intent(inout) :: work(2, n_work_columns(shape, n))
        integer, intent(inout) :: pairs(2, maxp)
        integer(i8), intent(inout) :: state(3)
        logical, intent(in) :: want_points
        integer, intent(out) :: nc
        integer, intent(inout) :: cint(4, maxc)
        real(dp), intent(inout) :: creal(n_contact_reals, maxc)
        integer, intent(out) :: info
        integer :: col
        nc = 0
        call prepare_evaluation(shape, nd, n, q, rot_len, a, b, box, g, skin, ref, g_ref, &
            maxp, pairs, state, work, col, info)
        if (info /= 0) return
        if (col > 0) then
            call system_contacts(shape, n, 2, work(1, col), a, b, work, box, g, tol, &
                maxit, int(state(1)), pairs, want_points, maxc, nc, cint, creal)
        else
            call system_contacts(shape, n, nd, q, a, b, work, box, g, tol, maxit, &
                int(state(1)), pairs, want_points, maxc, nc, cint, creal)
        end if
    end subroutine evaluate_contacts

    !> Keep the pair list current for the sites xs(1:2, 1:n_sites).
    subroutine refresh_pairs(shape, n, ldx, xs, a, b, box, g, skin, ref, g_ref, maxp, &
            pairs, state, info)
        integer, intent(in) :: shape, n, ldx, maxp
        real(dp), intent(in) :: xs(ldx, *), a(n), b(n), box, g, skin
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1)
        integer, intent(inout) :: pairs(2, maxp)
        integer(i8), intent(inout) :: state(3)
        integer, intent(out) :: info
        if (shape == shape_dimer) then
            call update_pairs(2 * n, ldx, xs, b, 2, box, g, skin, ref, g_ref, maxp, &
                pairs, state, info)
        else
            call update_pairs(n, ldx, xs, a, 1, box, g, skin, ref, g_ref, maxp, pairs, &
                state, info)
        end if
    end subroutine refresh_pairs

end module pyjam_interactions
