!> Perram-Wertheim contact function of two ellipses in 2D.
!!
!! With semi-axis shape matrices
!!     A = (a_i/2)^2 u_i u_i^T + (b_i/2)^2 v_i v_i^T   (u = major axis, v = J u)
!! and B likewise for particle j, the contact function is
!!     F(lambda) = lambda (1 - lambda) r^T M(lambda)^-1 r,
!!     M(lambda) = (1 - lambda) A + lambda B,          0 < lambda < 1,
!! strictly concave in lambda. Its maximum F* = max F gives
!!     r / sigma_ij = sqrt(F*)
!! (Perram and Wertheim, J. Comput. Phys. 58, 409 (1985); Eqs. 8-11 of Schreck,
!! Xu and O'Hern, "A comparison of jamming behavior in systems composed of
!! dimer- and ellipse-shaped particles", rewritten). In 2D
!!     F = N / D,  N = lambda (1 - lambda) n(lambda),
!!     n(lambda) = r^T adj(M) r = (1 - lambda) n_a + lambda n_b   (linear),
!!     D(lambda) = det M = (1 - lambda)^2 d_a + lambda^2 d_b
!!                 + lambda (1 - lambda) c_ab                       (quadratic),
!! so dF/dlambda = 0 is the quartic P = N' D - N D' = 0, solved here by a
!! safeguarded Newton iteration that keeps a bracket [lo, hi] of the root
!! (P > 0 left of it, P < 0 right of it) and bisects whenever a Newton step
!! would leave the bracket. It can never leave (0, 1) nor diverge.
!!
!! Accuracy: every coefficient (n_a, n_b, d_a, d_b, c_ab) is a sum of
!! non-negative terms written in the particles' body frames, so none of them
!! suffers cancellation, for alpha = 1 exactly as for alpha = 100; and P, P'
!! and F are evaluated from N, D and their derivatives at lambda directly,
!! never through expanded monomial coefficients. No quantity is 0/0 at
!! alpha = 1 (the paper's chi and beta are not used).
!!
!! Convergence criterion: the iteration stops when the Newton update of
!! lambda is at most `tol` in absolute value (lambda is in (0, 1)); such a
!! step is accepted even when it is below one ulp of lambda or touches the
!! bracket (bisecting then would move away from a root already found), or
!! after `maxit` updates (then `iters = maxit + 1` flags it). With tol = 0
!! the criterion can only be met by P == 0 exactly: use tol > 0. Newton converges
!! quadratically, so the remaining error is of order tol^2 * |P''/P'|;
!! sigma depends on lambda only to second order and the gradient to first.
module pyjam_contact
    use pyjam_kinds, only: dp
    implicit none
    private
    public :: pw_coefficients, pw_maximize, pw_gradient, pw_contact_distance

contains

    !> Body-frame coefficients of the PW function for separation r = r_i - r_j.
    pure subroutine pw_coefficients(rx, ry, ci, si, ai, bi, cj, sj, aj, bj, &
            na, nb, da, db, cab, lam0, proj)
        real(dp), intent(in) :: rx, ry            !! separation r_i - r_j
        real(dp), intent(in) :: ci, si, cj, sj    !! cos and sin of theta_i, theta_j
        real(dp), intent(in) :: ai, bi, aj, bj    !! FULL major and minor axes
        real(dp), intent(out) :: na, nb           !! r^T adj(A) r, r^T adj(B) r
        real(dp), intent(out) :: da, db           !! det A, det B
        real(dp), intent(out) :: cab              !! tr(adj(A) B)
        real(dp), intent(out) :: lam0             !! starting guess for lambda
        real(dp), intent(out) :: proj(4)          !! r.u_i, r.v_i, r.u_j, r.v_j (for pw_gradient)
        real(dp) :: ai2, bi2, aj2, bj2, rui, rvi, ruj, rvj, cd2, sd2, hi, hj

        ai2 = 0.25_dp * ai * ai
        bi2 = 0.25_dp * bi * bi
        aj2 = 0.25_dp * aj * aj
        bj2 = 0.25_dp * bj * bj
        rui = rx * ci + ry * si
        rvi = ry * ci - rx * si
        ruj = rx * cj + ry * sj
        rvj = ry * cj - rx * sj
        na = bi2 * rui * rui + ai2 * rvi * rvi
        nb = bj2 * ruj * ruj + aj2 * rvj * rvj
        da = ai2 * bi2
        db = aj2 * bj2
        cd2 = (ci * cj + si * sj)**2
        sd2 = (si * cj - ci * sj)**2
        cab = bi2 * (aj2 * cd2 + bj2 * sd2) + ai2 * (aj2 * sd2 + bj2 * cd2)
        ! support functions along r: the exact optimum for two disks
        hi = sqrt(ai2 * rui * rui + bi2 * rvi * rvi)
        hj = sqrt(aj2 * ruj * ruj + bj2 * rvj * rvj)
        if (hi + hj > 0.0_dp) then
            lam0 = hi / (hi + hj)
        else
            lam0 = 0.5_dp
        end if
        proj = [rui, rvi, ruj, rvj]
    end subroutine pw_coefficients

    !> Maximize F(lambda) by safeguarded Newton on P = N'D - ND'.
    !!
    !! If `fmin > 0` and already F(lam0) >= fmin, the routine returns at once
    !! with `fstar` = F(lam0) (a lower bound on max F, so max F >= fmin too)
    !! and `iters = 0`. The energy loop uses fmin = 1: such a pair is surely
    !! not overlapping (r >= sigma), decided after one evaluation.
    pure subroutine pw_maximize(na, nb, da, db, cab, lam0, tol, maxit, fmin, &
            lam, fstar, iters)
        real(dp), intent(in) :: na, nb, da, db, cab   !! from pw_coefficients
        real(dp), intent(in) :: lam0                  !! starting point in (0, 1)
        real(dp), intent(in) :: tol                   !! |delta lambda| criterion
        integer, intent(in) :: maxit                  !! maximum Newton updates
        real(dp), intent(in) :: fmin                  !! early-rejection level (<= 0: none)
        real(dp), intent(out) :: lam                  !! optimal lambda
        real(dp), intent(out) :: fstar                !! max F = (r / sigma)^2
        integer, intent(out) :: iters                 !! updates used
        real(dp) :: lo, hi, p, dp_, nl, dn, d, d1, d2, w, n0, n1, n2, step
        real(dp) :: lnew
        integer :: k
        logical :: converged

        lo = 0.0_dp
        hi = 1.0_dp
        lam = lam0
        dn = nb - na
        d2 = 2.0_dp * (da + db - cab)
        iters = 0
        converged = .false.
        do k = 1, maxit + 1
            w = lam * (1.0_dp - lam)
            nl = (1.0_dp - lam) * na + lam * nb
            n0 = w * nl
            n1 = (1.0_dp - 2.0_dp * lam) * nl + w * dn
            n2 = -2.0_dp * nl + 2.0_dp * (1.0_dp - 2.0_dp * lam) * dn
            d = da * (1.0_dp - lam)**2 + db * lam * lam + cab * w
            d1 = -2.0_dp * da * (1.0_dp - lam) + 2.0_dp * db * lam &
                + cab * (1.0_dp - 2.0_dp * lam)
            p = n1 * d - n0 * d1
            if (k == 1 .and. fmin > 0.0_dp) then
                ! F(lam0) is a lower bound on max F: if it already reaches
                ! fmin the pair is surely apart (r >= sigma for fmin = 1)
                if (n0 >= fmin * d) then
                    fstar = n0 / d
                    return
                end if
            end if
            if (k > maxit) exit
            dp_ = n2 * d - n0 * d2
            if (p > 0.0_dp) then
                lo = lam
            else if (p < 0.0_dp) then
                hi = lam
            else
                converged = .true.
                exit
            end if
            lnew = -1.0_dp
            if (dp_ < 0.0_dp) then
                step = -p / dp_
                lnew = lam + step
                if (abs(step) <= tol) then
                    ! converged: accept the step unless it is below one ulp of
                    ! lam or outside the bracket (then lam is already as close)
                    if (lnew > lo .and. lnew < hi) lam = lnew
                    iters = k
                    converged = .true.
                    exit
                end if
            end if
            if (.not. (lnew > lo .and. lnew < hi)) lnew = 0.5_dp * (lo + hi)
            iters = k
            if (abs(lnew - lam) <= tol) then
                lam = lnew
                converged = .true.
                exit
            end if
            lam = lnew
        end do
        if (.not. converged) iters = maxit + 1
        w = lam * (1.0_dp - lam)
        d = da * (1.0_dp - lam)**2 + db * lam * lam + cab * w
        fstar = w * ((1.0_dp - lam) * na + lam * nb) / d
    end subroutine pw_maximize

    !> Partial derivatives of F at fixed lambda (envelope theorem), and the
    !! vector w = M^-1 r that also locates the contact point:
    !! the effective contact point of Appendix D of Schreck et al. is
    !! r_i - (1 - lambda) A w, equivalently r_j + lambda B w.
    pure subroutine pw_gradient(proj, ci, si, ai, bi, cj, sj, aj, bj, da, db, cab, &
            lam, dfdr, dfdti, dfdtj, wx, wy)
        real(dp), intent(in) :: proj(4)       !! r.u_i, r.v_i, r.u_j, r.v_j from pw_coefficients
        real(dp), intent(in) :: ci, si, ai, bi, cj, sj, aj, bj
        real(dp), intent(in) :: da, db, cab   !! from pw_coefficients
        real(dp), intent(in) :: lam
        real(dp), intent(out) :: dfdr(2)      !! dF/d r (r = r_i - r_j)
        real(dp), intent(out) :: dfdti, dfdtj !! dF/d theta_i, dF/d theta_j
        real(dp), intent(out) :: wx, wy       !! w = M^-1 r
        real(dp) :: ai2, bi2, aj2, bj2, d, om, wui, wvi, wuj, wvj, ll

        ai2 = 0.25_dp * ai * ai
        bi2 = 0.25_dp * bi * bi
        aj2 = 0.25_dp * aj * aj
        bj2 = 0.25_dp * bj * bj
        om = 1.0_dp - lam
        d = da * om * om + db * lam * lam + cab * lam * om
        ! adj(M) r = (1-lam) [bi2 (r.u_i) u_i + ai2 (r.v_i) v_i] + lam [same for j]
        wx = (om * (bi2 * proj(1) * ci - ai2 * proj(2) * si) &
            + lam * (bj2 * proj(3) * cj - aj2 * proj(4) * sj)) / d
        wy = (om * (bi2 * proj(1) * si + ai2 * proj(2) * ci) &
            + lam * (bj2 * proj(3) * sj + aj2 * proj(4) * cj)) / d
        ll = lam * om
        dfdr(1) = 2.0_dp * ll * wx
        dfdr(2) = 2.0_dp * ll * wy
        wui = wx * ci + wy * si
        wvi = wy * ci - wx * si
        wuj = wx * cj + wy * sj
        wvj = wy * cj - wx * sj
        dfdti = -2.0_dp * ll * om * (ai2 - bi2) * wui * wvi
        dfdtj = -2.0_dp * ll * lam * (aj2 - bj2) * wuj * wvj
    end subroutine pw_gradient

    !> Contact distance sigma of one pair with its derivatives, for any scale.
    !!
    !! The PW function is invariant under a common scaling of the axes and
    !! depends on r only through its direction and length, so the solve runs
    !! on the axes scaled by 2^-e (e = exponent of the longest axis) and on r
    !! scaled by 2^-f (f = exponent of its largest component). Scaling by a
    !! power of two is exact: for every pair whose intermediate quantities
    !! neither overflow nor underflow unscaled, the result is bit for bit the
    !! unscaled one; other pairs (lengths of 1e-200 or 1e200) are solved as
    !! accurately as pairs of lengths near 1. Requires finite r /= 0,
    !! 0 < b <= a and a_max / b_min <= 2^100 (see pyjam_api::contact_distance).
    pure subroutine pw_contact_distance(rx, ry, ti, tj, ai, bi, aj, bj, tol, maxit, &
            sigma, lam, iters, dsdr, dsdti, dsdtj)
        real(dp), intent(in) :: rx, ry            !! separation r_i - r_j (nonzero)
        real(dp), intent(in) :: ti, tj            !! orientations (radians)
        real(dp), intent(in) :: ai, bi, aj, bj    !! FULL axes
        real(dp), intent(in) :: tol               !! |delta lambda| criterion
        integer, intent(in) :: maxit              !! maximum Newton updates
        real(dp), intent(out) :: sigma, lam       !! contact distance, optimal lambda
        integer, intent(out) :: iters             !! updates used (maxit + 1: not converged)
        real(dp), intent(out) :: dsdr(2)          !! d sigma / d r
        real(dp), intent(out) :: dsdti, dsdtj     !! d sigma / d theta_i, d sigma / d theta_j
        real(dp) :: na, nb, da, db, cab, lam0, fstar, ci, si, cj, sj, rr, s, c
        real(dp) :: dfdr(2), dfdti, dfdtj, wx, wy, proj(4), r(2), sai, sbi, saj, sbj
        integer :: e, f
        e = exponent(max(ai, aj))
        f = exponent(max(abs(rx), abs(ry)))
        sai = scale(ai, -e)
        sbi = scale(bi, -e)
        saj = scale(aj, -e)
        sbj = scale(bj, -e)
        r = [scale(rx, -f), scale(ry, -f)]
        ci = cos(ti)
        si = sin(ti)
        cj = cos(tj)
        sj = sin(tj)
        call pw_coefficients(r(1), r(2), ci, si, sai, sbi, cj, sj, saj, sbj, &
            na, nb, da, db, cab, lam0, proj)
        call pw_maximize(na, nb, da, db, cab, lam0, tol, maxit, 0.0_dp, lam, fstar, iters)
        call pw_gradient(proj, ci, si, sai, sbi, cj, sj, saj, sbj, da, db, cab, lam, &
            dfdr, dfdti, dfdtj, wx, wy)
        rr = sqrt(r(1)**2 + r(2)**2)
        s = sqrt(fstar)
        ! scaled sigma = |r| / sqrt(F):  d sigma = d|r| / s - |r| dF / (2 s^3)
        c = -rr / (2.0_dp * s**3)
        ! unscaled: sigma = 2^e sigma~(2^-f r): d/dr gains 2^(e-f), d/dtheta 2^e
        sigma = scale(rr / s, e)
        dsdr = scale(r / (rr * s) + c * dfdr, e - f)
        dsdti = scale(c * dfdti, e)
        dsdtj = scale(c * dfdtj, e)
    end subroutine pw_contact_distance

end module pyjam_contact
