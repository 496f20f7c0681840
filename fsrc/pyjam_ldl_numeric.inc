! Body of pyjam_ldl's numeric_<nb> (nb a named constant of the including
! routine): the up-looking block LDL^T of pyjam_ldl::ldl_numeric.
        integer, intent(in) :: n, ap(n + 1), ai(*), parent(n), lp(n + 1)
        real(dp), intent(in) :: ax(nb, nb, *), shift, neg_tol
        integer, intent(inout) :: li(*)
        real(dp), intent(inout) :: lx(nb, nb, *)
        real(dp), intent(out) :: dl(nb, nb, n), dpiv(nb, n)
        real(dp), intent(inout) :: y(nb, nb, n)
        integer, intent(inout) :: lnz(n), pattern(n), flag(n)
        integer, intent(out) :: nneg, info
        real(dp) :: dk(nb, nb), w(nb, nb), lki(nb, nb), s
        integer :: k, p, i, r, top, len, t, pend, c, j

        nneg = 0
        info = 0
        y = 0.0_dp
        dl = 0.0_dp
        dpiv = 0.0_dp
        do k = 1, n
            ! the pattern of block row k of L: the elimination-tree paths from
            ! the nonzero blocks of column k of A (descendants before ancestors)
            top = n + 1
            flag(k) = k
            lnz(k) = 0
            do p = ap(k), ap(k + 1) - 1
                i = ai(p)
                y(:, :, i) = y(:, :, i) + ax(:, :, p)
                len = 0
                do while (flag(i) /= k)
                    len = len + 1
                    pattern(len) = i
                    flag(i) = k
                    i = parent(i)
                    if (i == 0) then        ! k is no ancestor: not this pattern's tree
                        info = -1
                        return
                    end if
                end do
                do while (len > 0)
                    top = top - 1
                    pattern(top) = pattern(len)
                    len = len - 1
                end do
            end do
            dk = y(:, :, k)
            y(:, :, k) = 0.0_dp
            do c = 1, nb
                dk(c, c) = dk(c, c) + shift
            end do
            ! sparse triangular solve, in the scalar factor's arithmetic: Z_i = l_i^-1 W_i
            ! with W_i = A_ik - sum_j L_ij W_j; the stored block L_ki = Z_i^T diag(1/d_i)
            ! is the scalar factor's (L l), so no inverse of a diagonal block is formed
            do t = top, n
                i = pattern(t)
                w = y(:, :, i)
                y(:, :, i) = 0.0_dp
                do c = 1, nb
                    do j = 1, c - 1
                        w(c, :) = w(c, :) - dl(c, j, i) * w(j, :)
                    end do
                end do
                pend = lp(i) + lnz(i) - 1
                if (pend + 1 >= lp(i + 1)) then
                    info = -1
                    return
                end if
                do p = lp(i), pend
                    r = li(p)
                    y(:, :, r) = y(:, :, r) - matmul(lx(:, :, p), w)
                end do
                do c = 1, nb
                    lki(:, c) = w(c, :) / dpiv(c, i)
                end do
                dk = dk - matmul(lki, w)
                li(pend + 1) = k
                lx(:, :, pend + 1) = lki
                lnz(i) = lnz(i) + 1
            end do
            ! D_k = l diag(d) l^T, no pivoting, from the symmetrized block
            do c = 1, nb
                dl(c, c, k) = 1.0_dp
                s = dk(c, c)
                do j = 1, c - 1
                    s = s - dl(c, j, k)**2 * dpiv(j, k)
                end do
                dpiv(c, k) = s
                if (.not. (abs(s) > 0.0_dp .and. abs(s) <= huge(s))) then
                    info = k
                    return
                end if
                if (s < -neg_tol) nneg = nneg + 1
                do r = c + 1, nb
                    s = 0.5_dp * (dk(r, c) + dk(c, r))
                    do j = 1, c - 1
                        s = s - dl(r, j, k) * dl(c, j, k) * dpiv(j, k)
                    end do
                    dl(r, c, k) = s / dpiv(c, k)
                end do
            end do
        end do
