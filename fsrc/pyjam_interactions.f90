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
!! Scratch work(2, 3n), owned by the caller: columns 1..n hold cos and sin
!! of theta; for dimers columns n+1..3n hold the monomer sites (site 2k-1
!! at r_k + d_k u_k, site 2k at r_k - d_k u_k). The pair list is over
!! particles for disks and ellipses and over monomer sites for dimers.
module pyjam_interactions
    use pyjam_kinds, only: dp
    use pyjam_contact, only: pw_coefficients, pw_maximize, pw_gradient
    use pyjam_neighbours, only: update_pairs
    use pyjam_periodic, only: wrap_point
    implicit none
    private
    public :: shape_disk, shape_dimer, shape_ellipse
    public :: system_energy, system_contacts, n_contact_reals
    public :: prepare_work, evaluate, evaluate_contacts, n_sites

    integer, parameter :: shape_disk = 0, shape_dimer = 1, shape_ellipse = 2
    !> reals per contact record: fx, fy (force on i), rx, ry (r_ij), overlap,
    !! torque on i, torque on j, pix, piy, pjx, pjy (contact point from i, j)
    integer, parameter :: n_contact_reals = 11
    !> centres farther than this many box lengths from the origin are mapped
    !! into the primary box before an evaluation (see positions_near)
    real(dp), parameter :: far_box_lengths = 2.0_dp**20

contains

    include 'pyjam_min_image.inc'

    !> One disk-disk (or monomer-monomer) overlap.
    pure subroutine disk_pair(dx, dy, sig, hit, v, gx, gy, h)
        real(dp), intent(in) :: dx, dy, sig
        logical, intent(out) :: hit
        real(dp), intent(out) :: v, gx, gy, h   !! energy, dV/dr_ij, overlap 1 - r/sigma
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

    !> One ellipse-ellipse overlap through the PW contact function.
    pure subroutine ellipse_pair(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol, &
            maxit, hit, v, g, gti, gtj, h, lam, wx, wy, iters)
        real(dp), intent(in) :: dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol
        integer, intent(in) :: maxit
        logical, intent(out) :: hit
        real(dp), intent(out) :: v, g(2), gti, gtj, h, lam, wx, wy
        integer, intent(out) :: iters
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

    !> Total energy and gradient over a pair list.
    !! stats(1) += Newton updates, stats(2) += PW solves, stats(3) += solves
    !! that hit maxit (ellipses only).
    pure subroutine system_energy(shape, nd, n, ldx, xs, rot_len, a, b, box, g, &
            tol, maxit, npairs, pairs, work, energy, grad, stats)
        integer, intent(in) :: shape, nd, n, ldx
        real(dp), intent(in) :: xs(ldx, *)   !! site positions in rows 1, 2
        real(dp), intent(in) :: rot_len(n), a(n), b(n), box, g, tol
        integer, intent(in) :: maxit, npairs, pairs(2, npairs)
        real(dp), intent(in) :: work(2, 3 * n)
        real(dp), intent(out) :: energy, grad(nd, n)
        integer, intent(inout) :: stats(3)
        real(dp) :: dx, dy, shift, v, gx, gy, h, sig, ox(2), oy(2), gr(2), gti, gtj
        real(dp) :: lam, wx, wy, di, dj, inv_box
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
            ! pairs of monomer sites; owner i = (si + 1) / 2, sign + for odd sites
            do p = 1, npairs
                si = pairs(1, p)
                sj = pairs(2, p)
                dx = xs(1, si) - xs(1, sj)
                dy = xs(2, si) - xs(2, sj)
                call min_image_near(dx, dy, box, inv_box, shift)
                i = (si + 1) / 2
                j = (sj + 1) / 2
                call disk_pair(dx, dy, 0.5_dp * (b(i) + b(j)), hit, v, gx, gy, h)
                if (.not. hit) cycle
                energy = energy + v
                call add_pair_force(grad, i, j, gx, gy)
                ! site offset o = +-d u; d o / d theta = +-d (-sin, cos)
                di = site_sign(si) * 0.5_dp * (a(i) - b(i))
                dj = site_sign(sj) * 0.5_dp * (a(j) - b(j))
                grad(3, i) = grad(3, i) + di * (gy * work(1, i) - gx * work(2, i)) / rot_len(i)
                grad(3, j) = grad(3, j) - dj * (gy * work(1, j) - gx * work(2, j)) / rot_len(j)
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
                    hit, v, gr, gti, gtj, h, lam, wx, wy, iters)
                if (iters > 0) then
                    stats(1) = stats(1) + min(iters, maxit)
                    stats(2) = stats(2) + 1
                    if (iters > maxit) stats(3) = stats(3) + 1
                end if
                if (.not. hit) cycle
                energy = energy + v
                call add_pair_force(grad, i, j, gr(1), gr(2))
                grad(3, i) = grad(3, i) + gti / rot_len(i)
                grad(3, j) = grad(3, j) + gtj / rot_len(j)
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

    !> +1 for the monomer at +d u (odd site), -1 for the one at -d u.
    pure real(dp) function site_sign(s)
        integer, intent(in) :: s
        site_sign = merge(1.0_dp, -1.0_dp, mod(s, 2) == 1)
    end function site_sign

    !> Number of pair-list sites: 2n for dimers, n otherwise.
    pure integer function n_sites(shape, n)
        integer, intent(in) :: shape, n
        n_sites = merge(2 * n, n, shape == shape_dimer)
    end function n_sites

    !> True if every centre lies within `far_box_lengths` box lengths of the
    !! origin. Beyond that the evaluation maps positions into the primary box
    !! first (see prepare_work), so that no separation can overflow and the
    !! cell list and the minimum image agree exactly for any finite input.
    pure logical function positions_near(nd, n, q, box)
        integer, intent(in) :: nd, n
        real(dp), intent(in) :: q(nd, n), box
        real(dp) :: lim
        integer :: i
        logical :: ok
        lim = far_box_lengths * box
        ok = .true.
        do i = 1, n
            ok = ok .and. abs(q(1, i)) <= lim .and. abs(q(2, i)) <= lim
        end do
        positions_near = ok
    end function positions_near

    !> Fill the scratch array for coordinates q: cos and sin of theta
    !! (columns 1..n, not for disks); the site positions the pair loops read
    !! (columns n+1..3n for the 2n monomers of dimers, from the wrapped
    !! centres if `far`; columns n+1..2n for the wrapped centres of far disks
    !! and ellipses, which otherwise read q directly).
    pure subroutine prepare_work(shape, nd, n, q, rot_len, a, b, box, g, far, work)
        integer, intent(in) :: shape, nd, n
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g
        logical, intent(in) :: far
        real(dp), intent(inout) :: work(2, 3 * n)
        real(dp) :: d, x, y
        integer :: i
        if (shape /= shape_disk) then
            do i = 1, n
                work(1, i) = cos(q(3, i) / rot_len(i))
                work(2, i) = sin(q(3, i) / rot_len(i))
            end do
        end if
        if (shape == shape_dimer) then
            do i = 1, n
                d = 0.5_dp * (a(i) - b(i))
                x = q(1, i)
                y = q(2, i)
                if (far) call wrap_point(q(1, i), q(2, i), box, g, x, y)
                work(1, n + 2 * i - 1) = x + d * work(1, i)
                work(2, n + 2 * i - 1) = y + d * work(2, i)
                work(1, n + 2 * i) = x - d * work(1, i)
                work(2, n + 2 * i) = y - d * work(2, i)
            end do
        else if (far) then
            do i = 1, n
                call wrap_point(q(1, i), q(2, i), box, g, work(1, n + i), work(2, n + i))
            end do
        end if
    end subroutine prepare_work

    !> Keep the pair list current for the sites xs(1:2, 1:ns).
    subroutine refresh_pairs(shape, n, ldx, xs, a, b, box, g, skin, ref, g_ref, maxp, &
            pairs, state, info)
        integer, intent(in) :: shape, n, ldx, maxp
        real(dp), intent(in) :: xs(ldx, *), a(n), b(n), box, g, skin
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1)
        integer, intent(inout) :: pairs(2, maxp), state(3)
        integer, intent(out) :: info
        if (shape == shape_dimer) then
            call update_pairs(2 * n, ldx, xs, b, 2, box, g, skin, ref, &
                g_ref, maxp, pairs, state, info)
        else
            call update_pairs(n, ldx, xs, a, 1, box, g, skin, ref, g_ref, maxp, pairs, &
                state, info)
        end if
    end subroutine refresh_pairs

    !> Scratch, pair list and energy + gradient in one go (the hot path).
    !! info = 1 if the pair list needs more than maxp slots.
    subroutine evaluate(shape, nd, n, q, rot_len, a, b, box, g, skin, tol, maxit, &
            ref, g_ref, maxp, pairs, state, work, stats, energy, grad, info)
        integer, intent(in) :: shape, nd, n, maxit, maxp
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, skin, tol
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1), work(2, 3 * n)
        integer, intent(inout) :: pairs(2, maxp), state(3), stats(3)
        real(dp), intent(out) :: energy, grad(nd, n)
        integer, intent(out) :: info
        logical :: far
        far = .not. positions_near(nd, n, q, box)
        call prepare_work(shape, nd, n, q, rot_len, a, b, box, g, far, work)
        if (shape == shape_dimer .or. far) then
            call refresh_pairs(shape, n, 2, work(1, n + 1), a, b, box, g, skin, ref, &
                g_ref, maxp, pairs, state, info)
        else
            call refresh_pairs(shape, n, nd, q, a, b, box, g, skin, ref, g_ref, maxp, &
                pairs, state, info)
        end if
        if (info /= 0) then
            energy = 0.0_dp
            grad = 0.0_dp
            return
        end if
        if (shape == shape_dimer .or. far) then
            call system_energy(shape, nd, n, 2, work(1, n + 1), rot_len, a, b, box, g, &
                tol, maxit, state(1), pairs, work, energy, grad, stats)
        else
            call system_energy(shape, nd, n, nd, q, rot_len, a, b, box, g, tol, maxit, &
                state(1), pairs, work, energy, grad, stats)
        end if
    end subroutine evaluate

    !> Scratch, pair list and contact records in one go.
    subroutine evaluate_contacts(shape, nd, n, q, rot_len, a, b, box, g, skin, tol, &
            maxit, ref, g_ref, maxp, pairs, state, work, want_points, maxc, nc, &
            cint, creal, info)
        integer, intent(in) :: shape, nd, n, maxit, maxp, maxc
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, skin, tol
        real(dp), intent(inout) :: ref(2, n_sites(shape, n)), g_ref(1), work(2, 3 * n)
        integer, intent(inout) :: pairs(2, maxp), state(3)
        logical, intent(in) :: want_points
        integer, intent(out) :: nc
        integer, intent(inout) :: cint(4, maxc)
        real(dp), intent(inout) :: creal(n_contact_reals, maxc)
        integer, intent(out) :: info
        logical :: far
        nc = 0
        far = .not. positions_near(nd, n, q, box)
        call prepare_work(shape, nd, n, q, rot_len, a, b, box, g, far, work)
        if (shape == shape_dimer .or. far) then
            call refresh_pairs(shape, n, 2, work(1, n + 1), a, b, box, g, skin, ref, &
                g_ref, maxp, pairs, state, info)
            if (info /= 0) return
            call system_contacts(shape, nd, n, 2, work(1, n + 1), rot_len, a, b, box, &
                g, tol, maxit, state(1), pairs, work, want_points, maxc, nc, cint, creal)
        else
            call refresh_pairs(shape, n, nd, q, a, b, box, g, skin, ref, g_ref, maxp, &
                pairs, state, info)
            if (info /= 0) return
            call system_contacts(shape, nd, n, nd, q, rot_len, a, b, box, g, tol, &
                maxit, state(1), pairs, work, want_points, maxc, nc, cint, creal)
        end if
    end subroutine evaluate_contacts

    !> Contact records over a pair list (see n_contact_reals for the layout).
    !! cint(:, c) = (i, j, k_i, k_j), monomer indices 0 (+d u) or 1 (-d u) for
    !! dimers and -1 otherwise. Contact points are computed only if
    !! want_points; otherwise those slots are zero. Returns nc, the number of
    !! contacts found; only the first maxc are stored.
    subroutine system_contacts(shape, nd, n, ldx, xs, rot_len, a, b, box, g, &
            tol, maxit, npairs, pairs, work, want_points, maxc, nc, cint, creal)
        integer, intent(in) :: shape, nd, n, ldx
        real(dp), intent(in) :: xs(ldx, *)   !! site positions in rows 1, 2
        real(dp), intent(in) :: rot_len(n), a(n), b(n), box, g, tol
        integer, intent(in) :: maxit, npairs, pairs(2, npairs)
        real(dp), intent(in) :: work(2, 3 * n)
        logical, intent(in) :: want_points
        integer, intent(in) :: maxc
        integer, intent(out) :: nc
        integer, intent(inout) :: cint(4, maxc)
        real(dp), intent(inout) :: creal(n_contact_reals, maxc)
        real(dp) :: dx, dy, shift, v, gx, gy, h, sig, ci, si, cj, sj
        real(dp) :: oxi, oyi, oxj, oyj, gr(2), gti, gtj, lam, wx, wy, mx, my, fi, fj
        real(dp) :: rec(n_contact_reals), inv_box
        integer :: p, i, j, iters
        logical :: hit

        shift = g * box
        inv_box = 1.0_dp / box
        nc = 0
        do p = 1, npairs
            i = pairs(1, p)
            j = pairs(2, p)
            dx = xs(1, i) - xs(1, j)
            dy = xs(2, i) - xs(2, j)
            call min_image_near(dx, dy, box, inv_box, shift)
            select case (shape)
            case (shape_disk)
                sig = 0.5_dp * (b(i) + b(j))
                call disk_pair(dx, dy, sig, hit, v, gx, gy, h)
                if (.not. hit) cycle
                rec = 0.0_dp
                rec(1:5) = [-gx, -gy, dx, dy, h]
                if (want_points) then
                    fi = b(i) / (b(i) + b(j))
                    fj = b(j) / (b(i) + b(j))
                    rec(8:11) = [-fi * dx, -fi * dy, fj * dx, fj * dy]
                end if
                call push(i, j, -1, -1, rec)
            case (shape_dimer)
                ! (i, j) are monomer sites here; (dx, dy) their separation
                mx = dx
                my = dy
                sig = 0.5_dp * (b((i + 1) / 2) + b((j + 1) / 2))
                call disk_pair(mx, my, sig, hit, v, gx, gy, h)
                if (.not. hit) cycle
                call dimer_record(i, j)
            case (shape_ellipse)
                ci = work(1, i)      ! cos, sin from prepare_work
                si = work(2, i)
                cj = work(1, j)
                sj = work(2, j)
                call ellipse_pair(dx, dy, ci, si, a(i), b(i), cj, sj, a(j), b(j), &
                    tol, maxit, hit, v, gr, gti, gtj, h, lam, wx, wy, iters)
                if (.not. hit) cycle
                rec = 0.0_dp
                rec(1:7) = [-gr(1), -gr(2), dx, dy, h, -gti, -gtj]
                if (want_points) then
                    ! effective contact point r_i - (1 - lam) A w = r_j + lam B w
                    call apply_shape(ci, si, a(i), b(i), wx, wy, rec(8), rec(9))
                    rec(8:9) = -(1.0_dp - lam) * rec(8:9)
                    call apply_shape(cj, sj, a(j), b(j), wx, wy, rec(10), rec(11))
                    rec(10:11) = lam * rec(10:11)
                end if
                call push(i, j, -1, -1, rec)
            end select
        end do

    contains

        !> Contact record of the overlapping monomer sites si, sj.
        subroutine dimer_record(si, sj)
            integer, intent(in) :: si, sj
            integer :: oi, oj
            real(dp) :: di, dj
            oi = (si + 1) / 2
            oj = (sj + 1) / 2
            di = site_sign(si) * 0.5_dp * (a(oi) - b(oi))
            dj = site_sign(sj) * 0.5_dp * (a(oj) - b(oj))
            oxi = di * work(1, oi)
            oyi = di * work(2, oi)
            oxj = dj * work(1, oj)
            oyj = dj * work(2, oj)
            fi = b(oi) / (b(oi) + b(oj))
            fj = b(oj) / (b(oi) + b(oj))
            rec = 0.0_dp
            ! centre separation r_ij = monomer separation - (o_i - o_j)
            rec(1:5) = [-gx, -gy, mx - oxi + oxj, my - oyi + oyj, h]
            rec(6) = -(gy * oxi - gx * oyi)
            rec(7) = gy * oxj - gx * oyj
            if (want_points) then
                rec(8) = oxi - fi * mx
                rec(9) = oyi - fi * my
                rec(10) = oxj + fj * mx
                rec(11) = oyj + fj * my
            end if
            call push(oi, oj, 1 - mod(si, 2), 1 - mod(sj, 2), rec)
        end subroutine dimer_record

        subroutine push(i, j, ki, kj, rec)
            integer, intent(in) :: i, j, ki, kj
            real(dp), intent(in) :: rec(n_contact_reals)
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

end module pyjam_interactions
