!> Exact second derivatives of V = (1/2) sum (1 - r/sigma)^2 Theta(1 - r/sigma)
!! in the generalized coordinates (x, y[, theta]) per particle, assembled
!! sparse (COO triplets) in the pair loop, with the mixed derivatives along
!! the affine shear and the affine compression.
!!
!! Coordinates: raw angles (rot_len = 1). Disks (x, y); dimers and ellipses
!! (x, y, theta). Every pair term depends on the particles only through the
!! pair coordinates p = (r_x, r_y, theta_i, theta_j), r = r_i - r_j the
!! minimum-image separation of the centres (disks: p = (r_x, r_y)). Each
!! pair routine returns dV/dp and d2V/dp dp; the scatter maps them to the
!! particle blocks (i,i), (j,j), (i,j), (j,i) (dr/dq_j = -1).
!!
!! Disks, and the monomer pairs of dimers: with rho the separation of the two
!! disks, rho_n = |rho|, e = rho / rho_n, h = 1 - rho_n / sigma,
!!     dV/drho = -(h / sigma) e,   d2V/drho2 = (e e^T - h I) / (sigma rho_n).
!! Dimers (rigid-body chain rule): rho = r + o_i - o_j, o = s d u(theta),
!! s = +1 (odd site) or -1, d = (a - b)/2, so d rho / d theta_i = s_i d_i u'_i,
!! d2 rho / d theta_i^2 = -o_i (and the mirror terms for j, with signs).
!!
!! Ellipses (Perram-Wertheim). F(lambda; p) = lambda (1 - lambda) r^T M^-1 r,
!! M = (1 - lambda) A + lambda B, F* = F(lambda*(p); p) with F_lambda = 0.
!! The implicit function theorem gives
!!     d2F*/dp dp' = F_pp' - F_p,lambda F_lambda,p' / F_lambda,lambda.
!! With w = M^-1 r and, for each parameter k of (p, lambda), the vector
!! z_k = dr/dk - (dM/dk) w, the quadratic form Q = r^T M^-1 r has
!!     Q_k = 2 w.dr/dk - w^T M_k w,   Q_kl = 2 z_k^T M^-1 z_l - w^T M_kl w,
!! and F = phi(lambda) Q, phi = lambda (1 - lambda). In the body frames,
!! dA/dtheta_i = eps_i S_i, d2A/dtheta_i^2 = eps_i T_i with S = u v^T + v u^T,
!! T = 2 (v v^T - u u^T), eps_i = (a_i^2 - b_i^2)/4 written (a_i - b_i)(a_i + b_i)/4
!! (exactly 0 at alpha = 1, no cancellation near it). Bilinear forms with
!! M^-1 = adj(M) / det M use adj(M) = (1 - lambda) adj(A) + lambda adj(B)
!! projected on u_i, v_i, u_j, v_j (sums of non-negative weights, as in
!! pw_coefficients) and det M from n_a ... c_ab. The curvature in lambda is
!! written sign-definite: F = min_x G, G = lambda (x - r_i)^T A^-1 (x - r_i)
!! + (1 - lambda) (x - r_j)^T B^-1 (x - r_j) is linear in lambda, so
!! F_lambda,lambda = -G_lx G_xx^-1 G_xl with G_xl = -2 w at the contact point,
!! G_xx = 2 (lambda A^-1 + (1 - lambda) B^-1) = 2 A^-1 M B^-1:
!!     F_lambda,lambda = -2 [lambda d_b w^T A w + (1 - lambda) d_a w^T B w] / det M,
!! a sum of non-positive terms (nothing cancels at alpha = 1 or 100, nor for
!! very different sizes). Finally s = sqrt(F*) = r/sigma, h = 1 - s:
!!     V_k = -h F_k / (2 s),   V_kl = F_k F_l / (4 s^3) - h F*_kl / (2 s).
!!
!! Affine paths, per pair (the paper's Eqs. 2-3 for the shear):
!!     shear:       dp/dgamma = (r_y, 0, -sin^2 theta_i, -sin^2 theta_j),
!!                  d2p/dgamma2 = (0, 0, 2 sin^3 cos theta_i, same for j);
!!     compression: r -> s r at fixed orientations, d/d ln s:
!!                  dp = d2p = (r_x, r_y, 0, 0).
!! Xi = K t (scattered like a gradient), d2E = t^T K t + dV/dp . d2p.
module pyjam_hessian
    use pyjam_kinds, only: dp
    use pyjam_contact, only: pw_coefficients, pw_maximize, pw_gradient
    use pyjam_neighbours, only: min_image
    use pyjam_interactions, only: shape_disk, shape_dimer, shape_ellipse, disk_kernel
    implicit none
    private
    public :: system_hessian, system_hessian_blocks, disk_pair_hessian, dimer_pair_hessian, ellipse_pair_hessian

contains

    !> One disk-disk (or monomer-monomer) overlap: dV/drho and d2V/drho2.
    !! The overlap decision, h and dV/drho are the energy loop's own
    !! (pyjam_interactions::disk_pair, through disk_kernel). singular: coincident centres
    !! (overlapping, no direction: left out).
    pure subroutine disk_pair_hessian(dx, dy, sig, hit, singular, gv, kv, h)
        real(dp), intent(in) :: dx, dy, sig
        logical, intent(out) :: hit, singular
        real(dp), intent(out) :: gv(2), kv(2, 2)
        real(dp), intent(out) :: h         !! overlap 1 - r/sigma
        real(dp) :: r2, r, ex, ey, c, v
        call disk_kernel(dx, dy, sig, hit, v, gv(1), gv(2), h)
        singular = .false.
        kv = 0.0_dp
        if (.not. hit) return
        r2 = dx * dx + dy * dy
        if (r2 <= 0.0_dp) then
            singular = .true.
            return
        end if
        r = sqrt(r2)
        ex = dx / r
        ey = dy / r
        c = 1.0_dp / (sig * r)
        kv(1, 1) = c * (ex * ex - h)
        kv(2, 1) = c * (ex * ey)
        kv(1, 2) = kv(2, 1)
        kv(2, 2) = c * (ey * ey - h)
    end subroutine disk_pair_hessian

    !> One monomer pair of two dimers, in the pair coordinates
    !! p = (r_x, r_y, theta_i, theta_j), r the centre separation.
    !! (mx, my): monomer separation rho = r + o_i - o_j; o_i, o_j the signed
    !! monomer offsets s d u of the two sites.
    pure subroutine dimer_pair_hessian(mx, my, oix, oiy, ojx, ojy, sig, hit, singular, gp, kp, h)
        real(dp), intent(in) :: mx, my, oix, oiy, ojx, ojy, sig
        logical, intent(out) :: hit, singular
        real(dp), intent(out) :: gp(4), kp(4, 4)
        real(dp), intent(out) :: h         !! overlap of the monomers
        real(dp) :: gv(2), kv(2, 2), jac(2, 4), kj(2, 4)
        integer :: k, l
        gp = 0.0_dp
        kp = 0.0_dp
        call disk_pair_hessian(mx, my, sig, hit, singular, gv, kv, h)
        if (.not. hit .or. singular) return
        ! d rho / dp: columns e_x, e_y, s_i d_i u'_i = (-o_iy, o_ix), -s_j d_j u'_j
        jac(:, 1) = [1.0_dp, 0.0_dp]
        jac(:, 2) = [0.0_dp, 1.0_dp]
        jac(:, 3) = [-oiy, oix]
        jac(:, 4) = [ojy, -ojx]
        do l = 1, 4
            kj(1, l) = kv(1, 1) * jac(1, l) + kv(1, 2) * jac(2, l)
            kj(2, l) = kv(2, 1) * jac(1, l) + kv(2, 2) * jac(2, l)
        end do
        do l = 1, 4
            do k = 1, 4
                kp(k, l) = jac(1, k) * kj(1, l) + jac(2, k) * kj(2, l)
            end do
            gp(l) = jac(1, l) * gv(1) + jac(2, l) * gv(2)
        end do
        ! d2 rho / d theta_i^2 = -o_i, d2 rho / d theta_j^2 = +o_j
        kp(3, 3) = kp(3, 3) - (gv(1) * oix + gv(2) * oiy)
        kp(4, 4) = kp(4, 4) + (gv(1) * ojx + gv(2) * ojy)
    end subroutine dimer_pair_hessian

    !> One ellipse pair: dV/dp and d2V/dp dp, p = (r_x, r_y, theta_i, theta_j).
    !! Same overlap decision as the energy loop (pyjam_interactions::ellipse_pair).
    !! singular: coincident centres. iters > maxit flags an unconverged PW solve.
    pure subroutine ellipse_pair_hessian(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol, maxit, &
            hit, singular, gp, kp, iters, h)
        real(dp), intent(in) :: dx, dy, ci, si, ai, bi, cj, sj, aj, bj, tol
        integer, intent(in) :: maxit
        logical, intent(out) :: hit, singular
        real(dp), intent(out) :: gp(4), kp(4, 4)
        integer, intent(out) :: iters
        real(dp), intent(out) :: h         !! overlap 1 - sqrt(F*) (1 for coincident centres)
        real(dp) :: r2, rmax, na, nb, da, db, cab, lam0, lam, fstar, fmin, proj(4)
        real(dp) :: dfdr(2), dfdti, dfdtj, wx, wy
        real(dp) :: ai2, bi2, aj2, bj2, epi, epj, om, phi, phi1, det, s
        real(dp) :: wui, wvi, wuj, wvj, z(2, 5), pz(4, 5), wt(4), gram(5, 5)
        real(dp) :: fk(4), fkl(4, 4), fkl_lam(4), fll, qk(4), qkl_lam(4)
        integer :: k, l

        hit = .false.
        singular = .false.
        gp = 0.0_dp
        kp = 0.0_dp
        iters = 0
        h = 0.0_dp
        r2 = dx * dx + dy * dy
        rmax = 0.5_dp * (ai + aj)
        if (r2 >= rmax * rmax) return
        if (r2 <= 0.0_dp) then
            hit = .true.
            singular = .true.
            h = 1.0_dp
            return
        end if
        call pw_coefficients(dx, dy, ci, si, ai, bi, cj, sj, aj, bj, &
            na, nb, da, db, cab, lam0, proj)
        fmin = 1.0_dp
        if (4.0_dp * r2 < (bi + bj)**2) fmin = 0.0_dp
        call pw_maximize(na, nb, da, db, cab, lam0, tol, maxit, fmin, lam, fstar, iters)
        if (fstar >= 1.0_dp) return
        hit = .true.
        call pw_gradient(proj, ci, si, ai, bi, cj, sj, aj, bj, da, db, cab, lam, &
            dfdr, dfdti, dfdtj, wx, wy)

        ai2 = 0.25_dp * ai * ai
        bi2 = 0.25_dp * bi * bi
        aj2 = 0.25_dp * aj * aj
        bj2 = 0.25_dp * bj * bj
        epi = 0.25_dp * (ai - bi) * (ai + bi)
        epj = 0.25_dp * (aj - bj) * (aj + bj)
        om = 1.0_dp - lam
        phi = lam * om
        phi1 = 1.0_dp - 2.0_dp * lam
        det = da * om * om + db * lam * lam + cab * lam * om
        wui = wx * ci + wy * si
        wvi = wy * ci - wx * si
        wuj = wx * cj + wy * sj
        wvj = wy * cj - wx * sj

        ! z_k = dr/dk - (dM/dk) w for k = r_x, r_y, theta_i, theta_j, lambda (lab frame)
        z(:, 1) = [1.0_dp, 0.0_dp]
        z(:, 2) = [0.0_dp, 1.0_dp]
        ! -(1 - lam) eps_i S_i w,  S_i w = (w.v_i) u_i + (w.u_i) v_i
        z(1, 3) = -om * epi * (wvi * ci - wui * si)
        z(2, 3) = -om * epi * (wvi * si + wui * ci)
        z(1, 4) = -lam * epj * (wvj * cj - wuj * sj)
        z(2, 4) = -lam * epj * (wvj * sj + wuj * cj)
        ! -(B - A) w = A w - B w
        z(1, 5) = (ai2 * wui * ci - bi2 * wvi * si) - (aj2 * wuj * cj - bj2 * wvj * sj)
        z(2, 5) = (ai2 * wui * si + bi2 * wvi * ci) - (aj2 * wuj * sj + bj2 * wvj * cj)
        ! z_k^T adj(M) z_l = sum_m wt_m (z_k . e_m)(z_l . e_m), e_m = u_i, v_i, u_j, v_j
        do k = 1, 5
            pz(1, k) = z(1, k) * ci + z(2, k) * si
            pz(2, k) = z(2, k) * ci - z(1, k) * si
            pz(3, k) = z(1, k) * cj + z(2, k) * sj
            pz(4, k) = z(2, k) * cj - z(1, k) * sj
        end do
        wt = [om * bi2, om * ai2, lam * bj2, lam * aj2]
        do l = 1, 5
            do k = 1, l
                gram(k, l) = 2.0_dp * (wt(1) * pz(1, k) * pz(1, l) + wt(2) * pz(2, k) * pz(2, l) &
                    + wt(3) * pz(3, k) * pz(3, l) + wt(4) * pz(4, k) * pz(4, l)) / det
                gram(l, k) = gram(k, l)
            end do
        end do

        ! F_k (envelope theorem: pw_gradient) and Q_k = F_k / phi
        fk = [dfdr(1), dfdr(2), dfdti, dfdtj]
        qk = [2.0_dp * wx, 2.0_dp * wy, -2.0_dp * om * epi * wui * wvi, -2.0_dp * lam * epj * wuj * wvj]
        ! F_kl = phi (2 z_k^T M^-1 z_l - w^T M_kl w); M_kl: (ti,ti) om eps_i T_i, (tj,tj) lam eps_j T_j
        fkl = phi * gram(1:4, 1:4)
        fkl(3, 3) = fkl(3, 3) - phi * om * epi * 2.0_dp * (wvi * wvi - wui * wui)
        fkl(4, 4) = fkl(4, 4) - phi * lam * epj * 2.0_dp * (wvj * wvj - wuj * wuj)
        ! F_k,lambda = phi' Q_k + phi Q_k,lambda; M_{ti,lambda} = -eps_i S_i, M_{tj,lambda} = eps_j S_j
        qkl_lam = gram(1:4, 5)
        qkl_lam(3) = qkl_lam(3) + 2.0_dp * epi * wui * wvi
        qkl_lam(4) = qkl_lam(4) - 2.0_dp * epj * wuj * wvj
        fkl_lam = phi1 * qk + phi * qkl_lam
        ! sign-definite F_lambda,lambda
        fll = -2.0_dp * (lam * db * (ai2 * wui * wui + bi2 * wvi * wvi) &
            + om * da * (aj2 * wuj * wuj + bj2 * wvj * wvj)) / det

        s = sqrt(fstar)
        h = 1.0_dp - s
        do l = 1, 4
            gp(l) = -h * fk(l) / (2.0_dp * s)
            do k = 1, 4
                kp(k, l) = fk(k) * fk(l) / (4.0_dp * s**3) &
                    - h * (fkl(k, l) - fkl_lam(k) * fkl_lam(l) / fll) / (2.0_dp * s)
            end do
        end do
        ! exact symmetry (the two triangles are the same products in another order)
        do l = 1, 4
            do k = l + 1, 4
                kp(l, k) = kp(k, l)
            end do
        end do
    end subroutine ellipse_pair_hessian

    !> Hessian (COO), Xi and d2E along the affine shear and compression, over a pair list.
    !!
    !! pairs over particles (disks, ellipses) or monomer sites (dimers), and
    !! xs, work as pyjam_interactions::prepare_evaluation left them for
    !! rot_len = 1: xs(1:2, :) the site positions the energy loop reads
    !! (particle centres, wrapped for far inputs; monomer sites for dimers),
    !! work(1:2, 1:n) cos and sin of theta (dimers, ellipses). Entries are
    !! 0-based coordinate indices nd (i - 1) + c - 1; duplicates are to be
    !! summed. nnz = entries needed; only the first maxnnz are stored.
    !! nsingular counts overlapping pairs with coincident centres (left out);
    !! nfailed counts PW solves that did not meet tol.
    subroutine system_hessian(shape, nd, n, ldx, xs, a, b, box, g, tol, maxit, npairs, pairs, &
            work, maxnnz, rows, cols, vals, nnz, xi, xi_c, e_gg, e_ss, nsingular, nfailed)
        integer, intent(in) :: shape, nd, n, ldx, maxit, npairs, maxnnz
        real(dp), intent(in) :: xs(ldx, *)   !! site positions in rows 1, 2
        real(dp), intent(in) :: a(n), b(n), box, g, tol
        integer, intent(in) :: pairs(2, npairs)
        real(dp), intent(in) :: work(2, *)
        integer, intent(inout) :: rows(maxnnz), cols(maxnnz)
        real(dp), intent(inout) :: vals(maxnnz)
        integer, intent(out) :: nnz, nsingular, nfailed
        real(dp), intent(out) :: xi(nd, n), xi_c(nd, n), e_gg, e_ss
        real(dp) :: shift, inv_box, gp(4), kp(4, 4), rx, ry, h
        real(dp) :: sg(3, 2)
        integer :: p, i, j, iters, idx(3, 2), own(2)
        logical :: hit, singular

        ! particle coordinate c of the pair's particle A (1 = i, 2 = j) is the
        ! pair coordinate idx(c, A) times sg(c, A): dr/dq_j = -1
        idx(:, 1) = [1, 2, 3]
        idx(:, 2) = [1, 2, 4]
        sg(:, 1) = [1.0_dp, 1.0_dp, 1.0_dp]
        sg(:, 2) = [-1.0_dp, -1.0_dp, 1.0_dp]
        own = 0
        shift = g * box
        inv_box = 1.0_dp / box
        nnz = 0
        nsingular = 0
        nfailed = 0
        xi = 0.0_dp
        xi_c = 0.0_dp
        e_gg = 0.0_dp
        e_ss = 0.0_dp
        do p = 1, npairs
            call pair_term(shape, n, ldx, xs, a, b, work, box, inv_box, shift, tol, maxit, &
                pairs(1, p), pairs(2, p), i, j, rx, ry, hit, singular, gp, kp, h, iters)
            if (iters > maxit) nfailed = nfailed + 1
            if (singular) nsingular = nsingular + 1
            if (.not. hit .or. singular) cycle
            if (nd == 2) then
                call add_pair(i, j, rx, ry, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp)
            else
                call add_pair(i, j, rx, ry, work(1, i), work(2, i), work(1, j), work(2, j))
            end if
        end do

    contains

        !> Scatter one pair term (gp, kp in the pair coordinates) into the
        !! COO triplets, Xi and the second derivatives along both paths.
        subroutine add_pair(i, j, rx, ry, ci, si, cj, sj)
            integer, intent(in) :: i, j
            real(dp), intent(in) :: rx, ry, ci, si, cj, sj
            real(dp) :: t(4), t2(4), tc(4), kt(4), ktc(4)
            integer :: ba, c1, k
            ! shear path and compression path in the pair coordinates
            t = [ry, 0.0_dp, -si * si, -sj * sj]
            t2 = [0.0_dp, 0.0_dp, 2.0_dp * si**3 * ci, 2.0_dp * sj**3 * cj]
            tc = [rx, ry, 0.0_dp, 0.0_dp]
            if (nd == 2) then
                t(3:4) = 0.0_dp
                t2 = 0.0_dp
            end if
            do k = 1, 4
                kt(k) = sum(kp(k, :) * t)
                ktc(k) = sum(kp(k, :) * tc)
            end do
            e_gg = e_gg + sum(t * kt) + sum(gp * t2)
            e_ss = e_ss + sum(tc * ktc) + sum(gp * tc)
            own = [i, j]
            do ba = 1, 2
                do c1 = 1, nd
                    xi(c1, own(ba)) = xi(c1, own(ba)) + sg(c1, ba) * kt(idx(c1, ba))
                    xi_c(c1, own(ba)) = xi_c(c1, own(ba)) + sg(c1, ba) * ktc(idx(c1, ba))
                end do
            end do
            ! blocks (i,i), (j,j), (i,j), (j,i)
            call put_block(1, 1)
            call put_block(2, 2)
            call put_block(1, 2)
            call put_block(2, 1)
        end subroutine add_pair

        !> COO entries of the block (own(ba), own(bb)).
        subroutine put_block(ba, bb)
            integer, intent(in) :: ba, bb
            integer :: c1, c2
            do c2 = 1, nd
                do c1 = 1, nd
                    nnz = nnz + 1
                    if (nnz <= maxnnz) then
                        rows(nnz) = nd * (own(ba) - 1) + c1 - 1
                        cols(nnz) = nd * (own(bb) - 1) + c2 - 1
                        vals(nnz) = sg(c1, ba) * sg(c2, bb) * kp(idx(c1, ba), idx(c2, bb))
                    end if
                end do
            end do
        end subroutine put_block

    end subroutine system_hessian

    !> The term of one listed pair (sites si, sj) in the pair coordinates
    !! p = (r_x, r_y, theta_i, theta_j): the particles i, j, the centre
    !! separation (rx, ry) (minimum image), hit, singular (coincident
    !! centres), dV/dp, d2V/dp2, the overlap h and the PW updates (ellipses;
    !! > maxit flags an unconverged solve). xs, work as in system_hessian.
    pure subroutine pair_term(shape, n, ldx, xs, a, b, work, box, inv_box, shift, tol, maxit, &
            si, sj, i, j, rx, ry, hit, singular, gp, kp, h, iters)
        integer, intent(in) :: shape, n, ldx, maxit, si, sj
        real(dp), intent(in) :: xs(ldx, *), a(n), b(n), work(2, *), box, inv_box, shift, tol
        integer, intent(out) :: i, j, iters
        real(dp), intent(out) :: rx, ry, gp(4), kp(4, 4), h
        logical, intent(out) :: hit, singular
        real(dp) :: dx, dy, gv(2), kv(2, 2), oix, oiy, ojx, ojy, di, dj
        dx = xs(1, si) - xs(1, sj)
        dy = xs(2, si) - xs(2, sj)
        call min_image(dx, dy, box, inv_box, shift)
        iters = 0
        gp = 0.0_dp
        kp = 0.0_dp
        select case (shape)
        case (shape_disk)
            i = si
            j = sj
            call disk_pair_hessian(dx, dy, 0.5_dp * (b(i) + b(j)), hit, singular, gv, kv, h)
            gp(1:2) = gv
            kp(1:2, 1:2) = kv
            rx = dx
            ry = dy
        case (shape_dimer)
            ! (si, sj) are monomer sites, (dx, dy) their separation
            i = (si + 1) / 2
            j = (sj + 1) / 2
            di = merge(1.0_dp, -1.0_dp, mod(si, 2) == 1) * 0.5_dp * (a(i) - b(i))
            dj = merge(1.0_dp, -1.0_dp, mod(sj, 2) == 1) * 0.5_dp * (a(j) - b(j))
            oix = di * work(1, i)
            oiy = di * work(2, i)
            ojx = dj * work(1, j)
            ojy = dj * work(2, j)
            call dimer_pair_hessian(dx, dy, oix, oiy, ojx, ojy, 0.5_dp * (b(i) + b(j)), &
                hit, singular, gp, kp, h)
            ! centre separation r = rho - o_i + o_j
            rx = dx - oix + ojx
            ry = dy - oiy + ojy
        case default
            i = si
            j = sj
            call ellipse_pair_hessian(dx, dy, work(1, i), work(2, i), a(i), b(i), &
                work(1, j), work(2, j), a(j), b(j), tol, maxit, hit, singular, gp, kp, iters, h)
            rx = dx
            ry = dy
        end select
    end subroutine pair_term

    !> The particle blocks (i, i), (j, j), (i, j) of a pair term kq (in the pair
    !! coordinates (r_x, r_y, theta_i, theta_j), r = r_i - r_j: dr/dq_j = -1),
    !! the theta rows and columns scaled by si, sj (nd = 3).
    pure subroutine particle_blocks(nd, kq, si, sj, bii, bjj, bij)
        integer, intent(in) :: nd
        real(dp), intent(in) :: kq(4, 4), si, sj
        real(dp), intent(out) :: bii(nd, nd), bjj(nd, nd), bij(nd, nd)
        bii(1:2, 1:2) = kq(1:2, 1:2)
        bjj(1:2, 1:2) = kq(1:2, 1:2)
        bij(1:2, 1:2) = -kq(1:2, 1:2)
        if (nd == 3) then
            bii(1:2, 3) = si * kq(1:2, 3)
            bii(3, 1:2) = si * kq(3, 1:2)
            bii(3, 3) = si * si * kq(3, 3)
            bjj(1:2, 3) = -sj * kq(1:2, 4)
            bjj(3, 1:2) = -sj * kq(4, 1:2)
            bjj(3, 3) = sj * sj * kq(4, 4)
            bij(1:2, 3) = sj * kq(1:2, 4)
            bij(3, 1:2) = -si * kq(3, 1:2)
            bij(3, 3) = si * sj * kq(3, 4)
        end if
    end subroutine particle_blocks

    !> Position of block row r in block column c of the pattern (ap, ai; rows
    !! sorted ascending), 0 if absent.
    pure integer function block_slot(ap, ai, r, c)
        integer, intent(in) :: ap(*), ai(*), r, c
        integer :: lo, hi, mid
        block_slot = 0
        lo = ap(c)
        hi = ap(c + 1) - 1
        do while (lo <= hi)
            mid = (lo + hi) / 2
            if (ai(mid) == r) then
                block_slot = mid
                return
            else if (ai(mid) < r) then
                lo = mid + 1
            else
                hi = mid - 1
            end if
        end do
    end function block_slot

    !> The Hessian in the minimizer's scaled coordinates (x, y[, theta l]),
    !! assembled in one pass over the pair list into a fixed block pattern
    !! (pyjam_ldl's storage: the upper block triangle of the matrix permuted
    !! by iperm, block column k holding block rows ap(k) .. ap(k+1) - 1 of ai,
    !! sorted), together with the Gauss-Newton matrix J^T J (J = dh/dq over the
    !! contacts, h > 0) on the same pattern.
    !!
    !! hx: the exact Hessian; with threshold > 0 the rattlers (particles with
    !! fewer than `threshold` contacts, recursively) take their Gauss-Newton
    !! blocks instead, decoupled from the rest (their blocks with
    !! non-rattlers are zero). gx: the Gauss-Newton matrix of every contact.
    !! Scaling: the theta coordinate of particle i is l_i theta_i, so its rows
    !! and columns are divided by rot_len(i).
    !!
    !! Pass 1 evaluates every pair (the pair kernels of system_hessian) into
    !! pk(1:16) = d2V/dp2, pk(17:20) = dV/dp, pk(21) = h, flags contacts
    !! (hitp = 1) and finds each contact's block; pass 2 scatters. nmiss > 0:
    !! that many contacts have no block in the pattern: hx, gx are not
    !! assembled (the caller builds the pattern of the contacts, hitp, and
    !! calls again). rattler(i) = 1 for rattlers. hmax, gmax: the largest
    !! |diagonal entry| of hx and gx. iwork(n + npairs): workspace.
    subroutine system_hessian_blocks(shape, nd, n, ldx, xs, rot_len, a, b, box, g, tol, maxit, &
            npairs, pairs, work, threshold, iperm, ap, ai, hx, gx, pk, hitp, slotp, iwork, &
            rattler, nmiss, nsingular, nfailed, hmax, gmax)
        integer, intent(in) :: shape, nd, n, ldx, maxit, npairs, threshold
        real(dp), intent(in) :: xs(ldx, *), rot_len(n), a(n), b(n), box, g, tol
        integer, intent(in) :: pairs(2, npairs), iperm(n), ap(n + 1), ai(*)
        real(dp), intent(in) :: work(2, *)
        real(dp), intent(inout) :: hx(nd, nd, *), gx(nd, nd, *), pk(21, npairs)
        integer, intent(inout) :: hitp(npairs), slotp(npairs), iwork(n + npairs)
        integer, intent(out) :: rattler(n), nmiss, nsingular, nfailed
        real(dp), intent(out) :: hmax, gmax
        real(dp) :: shift, inv_box, gp(4), kp(4, 4), gh(4), kg(4, 4), rx, ry, h, si, sj
        real(dp) :: hii(nd, nd), hjj(nd, nd), hij(nd, nd), gii(nd, nd), gjj(nd, nd), gij(nd, nd)
        integer :: p, i, j, iters, pi, pj, c, nnzb, k, di, dj
        logical :: hit, singular, changed

        shift = g * box
        inv_box = 1.0_dp / box
        nmiss = 0
        nsingular = 0
        nfailed = 0
        hmax = 0.0_dp
        gmax = 0.0_dp
        rattler = 0
        ! pass 1: the pair terms, the contacts and their blocks
        do p = 1, npairs
            call pair_term(shape, n, ldx, xs, a, b, work, box, inv_box, shift, tol, maxit, &
                pairs(1, p), pairs(2, p), i, j, rx, ry, hit, singular, gp, kp, h, iters)
            if (iters > maxit) nfailed = nfailed + 1
            if (singular) nsingular = nsingular + 1
            hitp(p) = 0
            slotp(p) = 0
            if (.not. hit .or. singular) cycle
            hitp(p) = 1
            do k = 1, 4
                pk(4 * k - 3:4 * k, p) = kp(:, k)
            end do
            pk(17:20, p) = gp
            pk(21, p) = h
            pi = iperm(i)
            pj = iperm(j)
            slotp(p) = block_slot(ap, ai, min(pi, pj), max(pi, pj))
            if (slotp(p) == 0) nmiss = nmiss + 1
        end do
        if (nmiss > 0) return
        ! rattlers: recursively fewer than threshold contacts (iwork(1:n) counts,
        ! iwork(n + p) = 1 while pair p is a contact between non-rattlers)
        if (threshold > 0) then
            iwork(n + 1:n + npairs) = hitp
            do
                iwork(1:n) = 0
                do p = 1, npairs
                    if (iwork(n + p) == 0) cycle
                    call owners(p, i, j)
                    iwork(i) = iwork(i) + 1
                    iwork(j) = iwork(j) + 1
                end do
                changed = .false.
                do i = 1, n
                    if (rattler(i) == 0 .and. iwork(i) < threshold) then
                        rattler(i) = 1
                        changed = .true.
                    end if
                end do
                if (.not. changed) exit
                do p = 1, npairs
                    if (iwork(n + p) == 0) cycle
                    call owners(p, i, j)
                    if (rattler(i) == 1 .or. rattler(j) == 1) iwork(n + p) = 0
                end do
            end do
        end if
        ! pass 2: scatter (hx, gx zero outside the blocks written)
        nnzb = ap(n + 1) - 1
        hx(:, :, 1:nnzb) = 0.0_dp
        gx(:, :, 1:nnzb) = 0.0_dp
        do p = 1, npairs
            if (hitp(p) == 0) cycle
            call owners(p, i, j)
            do k = 1, 4
                kp(:, k) = pk(4 * k - 3:4 * k, p)
            end do
            h = pk(21, p)
            if (h > 0.0_dp) then
                gh = pk(17:20, p) / h
            else
                gh = 0.0_dp
            end if
            do k = 1, 4
                kg(:, k) = gh * gh(k)
            end do
            si = 1.0_dp
            sj = 1.0_dp
            if (nd == 3) then
                si = 1.0_dp / rot_len(i)
                sj = 1.0_dp / rot_len(j)
            end if
            call particle_blocks(nd, kp, si, sj, hii, hjj, hij)
            call particle_blocks(nd, kg, si, sj, gii, gjj, gij)
            pi = iperm(i)
            pj = iperm(j)
            di = ap(pi + 1) - 1
            dj = ap(pj + 1) - 1
            ! diagonal blocks: the Hessian of a non-rattler, Gauss-Newton of a rattler
            if (rattler(i) == 1) then
                hx(:, :, di) = hx(:, :, di) + gii
            else
                hx(:, :, di) = hx(:, :, di) + hii
            end if
            if (rattler(j) == 1) then
                hx(:, :, dj) = hx(:, :, dj) + gjj
            else
                hx(:, :, dj) = hx(:, :, dj) + hjj
            end if
            gx(:, :, di) = gx(:, :, di) + gii
            gx(:, :, dj) = gx(:, :, dj) + gjj
            ! the block between them (i, j), or (j, i) if j comes first in the order:
            ! the Hessian's if neither is a rattler, Gauss-Newton's if both are
            k = slotp(p)
            if (pi < pj) then
                if (rattler(i) == 0 .and. rattler(j) == 0) then
                    hx(:, :, k) = hx(:, :, k) + hij
                else if (rattler(i) == 1 .and. rattler(j) == 1) then
                    hx(:, :, k) = hx(:, :, k) + gij
                end if
                gx(:, :, k) = gx(:, :, k) + gij
            else
                if (rattler(i) == 0 .and. rattler(j) == 0) then
                    hx(:, :, k) = hx(:, :, k) + transpose(hij)
                else if (rattler(i) == 1 .and. rattler(j) == 1) then
                    hx(:, :, k) = hx(:, :, k) + transpose(gij)
                end if
                gx(:, :, k) = gx(:, :, k) + transpose(gij)
            end if
        end do
        do k = 1, n
            p = ap(k + 1) - 1
            do c = 1, nd
                hmax = max(hmax, abs(hx(c, c, p)))
                gmax = max(gmax, abs(gx(c, c, p)))
            end do
        end do

    contains

        !> The particles of pair p.
        subroutine owners(p, i, j)
            integer, intent(in) :: p
            integer, intent(out) :: i, j
            if (shape == shape_dimer) then
                i = (pairs(1, p) + 1) / 2
                j = (pairs(2, p) + 1) / 2
            else
                i = pairs(1, p)
                j = pairs(2, p)
            end if
        end subroutine owners

    end subroutine system_hessian_blocks

end module pyjam_hessian
