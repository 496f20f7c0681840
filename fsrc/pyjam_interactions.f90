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
module pyjam_interactions
    use pyjam_kinds, only: dp
    use pyjam_contact, only: pw_coefficients, pw_maximize, pw_gradient
    use pyjam_neighbours, only: min_image
    implicit none
    private
    public :: shape_disk, shape_dimer, shape_ellipse
    public :: system_energy, system_contacts, n_contact_reals

    integer, parameter :: shape_disk = 0, shape_dimer = 1, shape_ellipse = 2
    !> reals per contact record: fx, fy (force on i), rx, ry (r_ij), overlap,
    !! torque on i, torque on j, pix, piy, pjx, pjy (contact point from i, j)
    integer, parameter :: n_contact_reals = 11

contains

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
        real(dp) :: dfdr(2), dfdti, dfdtj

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
            na, nb, da, db, cab, lam0)
        fmin = 1.0_dp
        if (4.0_dp * r2 < (bi + bj)**2) fmin = 0.0_dp   ! surely overlapping
        call pw_maximize(na, nb, da, db, cab, lam0, tol, maxit, fmin, &
            lam, fstar, iters)
        if (fstar >= 1.0_dp) return
        hit = .true.
        call pw_gradient(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, lam, &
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
    pure subroutine system_energy(shape, nd, n, q, rot_len, a, b, box, g, &
            tol, maxit, npairs, pairs, work, energy, grad, stats)
        integer, intent(in) :: shape, nd, n
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, tol
        integer, intent(in) :: maxit, npairs, pairs(2, npairs)
        real(dp), intent(inout) :: work(2, n)
        real(dp), intent(out) :: energy, grad(nd, n)
        integer, intent(inout) :: stats(3)
        real(dp) :: dx, dy, shift, v, gx, gy, h, sig, ox(2), oy(2), gr(2), gti, gtj
        real(dp) :: lam, wx, wy, di, dj, mx, my
        integer :: p, i, j, ki, kj, iters
        logical :: hit

        shift = g * box
        energy = 0.0_dp
        grad = 0.0_dp
        if (shape /= shape_disk) then
            do i = 1, n
                work(1, i) = cos(q(3, i) / rot_len(i))
                work(2, i) = sin(q(3, i) / rot_len(i))
            end do
        end if
        select case (shape)
        case (shape_disk)
            do p = 1, npairs
                i = pairs(1, p)
                j = pairs(2, p)
                dx = q(1, i) - q(1, j)
                dy = q(2, i) - q(2, j)
                call min_image(dx, dy, box, shift)
                call disk_pair(dx, dy, 0.5_dp * (b(i) + b(j)), hit, v, gx, gy, h)
                if (.not. hit) cycle
                energy = energy + v
                grad(1, i) = grad(1, i) + gx
                grad(2, i) = grad(2, i) + gy
                grad(1, j) = grad(1, j) - gx
                grad(2, j) = grad(2, j) - gy
            end do
        case (shape_dimer)
            do p = 1, npairs
                i = pairs(1, p)
                j = pairs(2, p)
                dx = q(1, i) - q(1, j)
                dy = q(2, i) - q(2, j)
                call min_image(dx, dy, box, shift)
                if (4.0_dp * (dx * dx + dy * dy) >= (a(i) + a(j))**2) cycle
                sig = 0.5_dp * (b(i) + b(j))
                di = 0.5_dp * (a(i) - b(i))
                dj = 0.5_dp * (a(j) - b(j))
                ! monomer offsets: k = 1 at +d u, k = 2 at -d u
                ox(1) = di * work(1, i)
                oy(1) = di * work(2, i)
                ox(2) = dj * work(1, j)
                oy(2) = dj * work(2, j)
                do ki = 1, 2
                    do kj = 1, 2
                        mx = dx + sgn(ki) * ox(1) - sgn(kj) * ox(2)
                        my = dy + sgn(ki) * oy(1) - sgn(kj) * oy(2)
                        call disk_pair(mx, my, sig, hit, v, gx, gy, h)
                        if (.not. hit) cycle
                        energy = energy + v
                        grad(1, i) = grad(1, i) + gx
                        grad(2, i) = grad(2, i) + gy
                        grad(1, j) = grad(1, j) - gx
                        grad(2, j) = grad(2, j) - gy
                        ! d r_k / d theta_i = s_i d_i (-sin, cos)
                        grad(3, i) = grad(3, i) + sgn(ki) * (gy * ox(1) - gx * oy(1)) / rot_len(i)
                        grad(3, j) = grad(3, j) - sgn(kj) * (gy * ox(2) - gx * oy(2)) / rot_len(j)
                    end do
                end do
            end do
        case (shape_ellipse)
            do p = 1, npairs
                i = pairs(1, p)
                j = pairs(2, p)
                dx = q(1, i) - q(1, j)
                dy = q(2, i) - q(2, j)
                call min_image(dx, dy, box, shift)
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
                grad(1, i) = grad(1, i) + gr(1)
                grad(2, i) = grad(2, i) + gr(2)
                grad(1, j) = grad(1, j) - gr(1)
                grad(2, j) = grad(2, j) - gr(2)
                grad(3, i) = grad(3, i) + gti / rot_len(i)
                grad(3, j) = grad(3, j) + gtj / rot_len(j)
            end do
        end select
    end subroutine system_energy

    pure real(dp) function sgn(k)
        integer, intent(in) :: k
        sgn = merge(1.0_dp, -1.0_dp, k == 1)
    end function sgn

    !> Contact records over a pair list (see n_contact_reals for the layout).
    !! cint(:, c) = (i, j, k_i, k_j), monomer indices 0 (+d u) or 1 (-d u) for
    !! dimers and -1 otherwise. Contact points are computed only if
    !! want_points; otherwise those slots are zero. Returns nc, the number of
    !! contacts found; only the first maxc are stored.
    subroutine system_contacts(shape, nd, n, q, rot_len, a, b, box, g, &
            tol, maxit, npairs, pairs, want_points, maxc, nc, cint, creal)
        integer, intent(in) :: shape, nd, n
        real(dp), intent(in) :: q(nd, n), rot_len(n), a(n), b(n), box, g, tol
        integer, intent(in) :: maxit, npairs, pairs(2, npairs)
        logical, intent(in) :: want_points
        integer, intent(in) :: maxc
        integer, intent(out) :: nc
        integer, intent(inout) :: cint(4, maxc)
        real(dp), intent(inout) :: creal(n_contact_reals, maxc)
        real(dp) :: dx, dy, shift, v, gx, gy, h, sig, ci, si, cj, sj, di, dj
        real(dp) :: ox(2), oy(2), gr(2), gti, gtj, lam, wx, wy, mx, my, fi, fj
        real(dp) :: rec(n_contact_reals)
        integer :: p, i, j, ki, kj, iters
        logical :: hit

        shift = g * box
        nc = 0
        do p = 1, npairs
            i = pairs(1, p)
            j = pairs(2, p)
            dx = q(1, i) - q(1, j)
            dy = q(2, i) - q(2, j)
            call min_image(dx, dy, box, shift)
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
                if (4.0_dp * (dx * dx + dy * dy) >= (a(i) + a(j))**2) cycle
                sig = 0.5_dp * (b(i) + b(j))
                di = 0.5_dp * (a(i) - b(i))
                dj = 0.5_dp * (a(j) - b(j))
                ci = cos(q(3, i) / rot_len(i))
                si = sin(q(3, i) / rot_len(i))
                cj = cos(q(3, j) / rot_len(j))
                sj = sin(q(3, j) / rot_len(j))
                ox = [di * ci, dj * cj]
                oy = [di * si, dj * sj]
                fi = b(i) / (b(i) + b(j))
                fj = b(j) / (b(i) + b(j))
                do ki = 1, 2
                    do kj = 1, 2
                        mx = dx + sgn(ki) * ox(1) - sgn(kj) * ox(2)
                        my = dy + sgn(ki) * oy(1) - sgn(kj) * oy(2)
                        call disk_pair(mx, my, sig, hit, v, gx, gy, h)
                        if (.not. hit) cycle
                        rec = 0.0_dp
                        rec(1:5) = [-gx, -gy, dx, dy, h]
                        rec(6) = -sgn(ki) * (gy * ox(1) - gx * oy(1))
                        rec(7) = sgn(kj) * (gy * ox(2) - gx * oy(2))
                        if (want_points) then
                            rec(8) = sgn(ki) * ox(1) - fi * mx
                            rec(9) = sgn(ki) * oy(1) - fi * my
                            rec(10) = sgn(kj) * ox(2) + fj * mx
                            rec(11) = sgn(kj) * oy(2) + fj * my
                        end if
                        call push(i, j, ki - 1, kj - 1, rec)
                    end do
                end do
            case (shape_ellipse)
                ci = cos(q(3, i) / rot_len(i))
                si = sin(q(3, i) / rot_len(i))
                cj = cos(q(3, j) / rot_len(j))
                sj = sin(q(3, j) / rot_len(j))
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
