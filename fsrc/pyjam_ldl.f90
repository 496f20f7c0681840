!> Sparse LDL^T of a symmetric matrix made of nb x nb blocks (nb = 1, 2, 3: the
!! particle blocks of the Hessian), up-looking by block rows (T. A. Davis's LDL
!! algorithm, "Algorithm 849", ACM TOMS 31 (2005), written here for blocks).
!!
!! Storage (1-based, the caller's arrays): the upper block triangle of the
!! already permuted matrix A, by block columns: column k holds the blocks
!! A(i, k), i <= k, at ap(k) .. ap(k+1) - 1, block rows ai (sorted ascending
!! for the searches of pyjam_hessian; the factorization does not need it),
!! values ax(:, :, p) = the nb x nb block with the coordinates of block row i
!! as rows. The factor is A + shift I = L D L^T with L unit block lower
!! triangular (block columns lp, li, lx; the diagonal blocks not stored) and
!! D block diagonal. Each diagonal block is factorized once more without
!! pivoting, D_k = l_k diag(d_k) l_k^T, so that A + shift I = (L l) diag(d)
!! (L l)^T is a scalar LDL^T: by Sylvester's law of inertia the number of
!! negative d is the number of negative eigenvalues of A + shift I.
!!
!! The symbolic analysis (elimination tree, column counts) depends on the
!! pattern only and is done once per pattern (ldl_symbolic); the numeric
!! factorization (ldl_numeric) reuses it for any values on that pattern.
!! No pivoting: a zero pivot (exactly singular leading block, or NaN) stops
!! the factorization with info = the block column.
module pyjam_ldl
    use pyjam_kinds, only: dp, i8
    implicit none
    private
    public :: ldl_symbolic, ldl_numeric, block_solve, block_direction, block_matvec, minimum_degree

contains

    !> Elimination tree (parent, 0 for a root) and block column pointers lp
    !! of L (lp(n + 1) - 1 blocks in all) of the pattern (ap, ai).
    !! flag, lnz: workspaces. info = -1 if a block row lies outside 1..k
    !! (not an upper triangle), else 0.
    pure subroutine ldl_symbolic(n, ap, ai, parent, lp, lnz, flag, info)
        integer, intent(in) :: n, ap(n + 1), ai(*)
        integer, intent(out) :: parent(n), lp(n + 1), lnz(n), flag(n), info
        integer :: k, p, i
        info = 0
        do k = 1, n
            parent(k) = 0
            flag(k) = k
            lnz(k) = 0
            do p = ap(k), ap(k + 1) - 1
                i = ai(p)
                if (i < 1 .or. i > k) then
                    info = -1
                    return
                end if
                do while (flag(i) /= k)
                    if (parent(i) == 0) parent(i) = k
                    lnz(i) = lnz(i) + 1
                    flag(i) = k
                    i = parent(i)
                end do
            end do
        end do
        lp(1) = 1
        do k = 1, n
            lp(k + 1) = lp(k) + lnz(k)
        end do
    end subroutine ldl_symbolic

    !> Numeric factorization A + shift I = L D L^T on the symbolic analysis
    !! (parent, lp). Returns L (li, lx: the blocks of the scalar factor L l,
    !! so that no inverse of a diagonal block is ever formed), the diagonal
    !! blocks' unit lower factors dl and pivots dpiv, and nneg = the number of
    !! pivots below -neg_tol. y (nb, nb, n), iwork (3 n): workspaces.
    !! info = k > 0: zero (or NaN) pivot in block column k (nothing after it
    !! is computed); -1 if (parent, lp) is not the analysis of this pattern
    !! (a column of L would overflow); 0 otherwise.
    pure subroutine ldl_numeric(nb, n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, &
            dl, dpiv, y, iwork, nneg, info)
        integer, intent(in) :: nb, n, ap(n + 1), ai(*), parent(n), lp(n + 1)
        real(dp), intent(in) :: ax(nb, nb, *), shift, neg_tol
        integer, intent(inout) :: li(*)
        real(dp), intent(inout) :: lx(nb, nb, *)
        real(dp), intent(out) :: dl(nb, nb, n), dpiv(nb, n)
        real(dp), intent(inout) :: y(nb, nb, n)
        integer, intent(inout) :: iwork(3 * n)
        integer, intent(out) :: nneg, info
        select case (nb)
        case (1)
            call numeric_1(n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, dl, dpiv, &
                y, iwork(1), iwork(n + 1), iwork(2 * n + 1), nneg, info)
        case (2)
            call numeric_2(n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, dl, dpiv, &
                y, iwork(1), iwork(n + 1), iwork(2 * n + 1), nneg, info)
        case default
            call numeric_3(n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, dl, dpiv, &
                y, iwork(1), iwork(n + 1), iwork(2 * n + 1), nneg, info)
        end select
    end subroutine ldl_numeric

    ! The numeric kernel, once per block size (the block size a named
    ! constant, so that the small block products are unrolled): one source,
    ! pyjam_ldl_numeric.inc, included three times.

    pure subroutine numeric_1(n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, dl, dpiv, &
            y, lnz, pattern, flag, nneg, info)
        integer, parameter :: nb = 1
        include 'pyjam_ldl_numeric.inc'
    end subroutine numeric_1

    pure subroutine numeric_2(n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, dl, dpiv, &
            y, lnz, pattern, flag, nneg, info)
        integer, parameter :: nb = 2
        include 'pyjam_ldl_numeric.inc'
    end subroutine numeric_2

    pure subroutine numeric_3(n, ap, ai, ax, shift, neg_tol, parent, lp, li, lx, dl, dpiv, &
            y, lnz, pattern, flag, nneg, info)
        integer, parameter :: nb = 3
        include 'pyjam_ldl_numeric.inc'
    end subroutine numeric_3

    !> x = (A + shift I)^-1 b from the factorization; b, x in the ORIGINAL
    !! block order: block k of the permuted matrix is block perm(k).
    !! y (nb, n): workspace.
    pure subroutine block_solve(nb, n, perm, lp, li, lx, dl, dpiv, b, x, y)
        integer, intent(in) :: nb, n, perm(n), lp(n + 1), li(*)
        real(dp), intent(in) :: lx(nb, nb, *), dl(nb, nb, n), dpiv(nb, n), b(nb, n)
        real(dp), intent(out) :: x(nb, n)
        real(dp), intent(inout) :: y(nb, n)
        integer :: k, p, r, c, c2
        real(dp) :: t
        do k = 1, n
            y(:, k) = b(:, perm(k))
        end do
        do k = 1, n                     ! (L l) z = P b
            do c = 2, nb
                y(c, k) = y(c, k) - sum(dl(c, 1:c - 1, k) * y(1:c - 1, k))
            end do
            do p = lp(k), lp(k + 1) - 1
                r = li(p)
                do c2 = 1, nb
                    t = y(c2, k)
                    do c = 1, nb
                        y(c, r) = y(c, r) - lx(c, c2, p) * t
                    end do
                end do
            end do
        end do
        y = y / dpiv
        call backward(nb, n, lp, li, lx, dl, y)
        do k = 1, n
            x(:, perm(k)) = y(:, k)
        end do
    end subroutine block_solve

    !> y <- (L l)^-T y (in place, permuted order).
    pure subroutine backward(nb, n, lp, li, lx, dl, y)
        integer, intent(in) :: nb, n, lp(n + 1), li(*)
        real(dp), intent(in) :: lx(nb, nb, *), dl(nb, nb, n)
        real(dp), intent(inout) :: y(nb, n)
        integer :: k, p, r, c, c2
        real(dp) :: t
        do k = n, 1, -1
            do p = lp(k), lp(k + 1) - 1
                r = li(p)
                do c = 1, nb
                    t = 0.0_dp
                    do c2 = 1, nb
                        t = t + lx(c2, c, p) * y(c2, r)
                    end do
                    y(c, k) = y(c, k) - t
                end do
            end do
            do c = nb - 1, 1, -1
                y(c, k) = y(c, k) - sum(dl(c + 1:nb, c, k) * y(c + 1:nb, k))
            end do
        end do
    end subroutine backward

    !> A direction of negative curvature: v = P^T (L l)^-T e_m for the most
    !! negative scalar pivot d_m, so that v^T (A + shift I) v = d_m = pivot.
    !! v in the original block order; y (nb, n) workspace. If no pivot is
    !! negative, v = 0 and pivot = the smallest one.
    pure subroutine block_direction(nb, n, perm, lp, li, lx, dl, dpiv, v, y, pivot)
        integer, intent(in) :: nb, n, perm(n), lp(n + 1), li(*)
        real(dp), intent(in) :: lx(nb, nb, *), dl(nb, nb, n), dpiv(nb, n)
        real(dp), intent(out) :: v(nb, n), pivot
        real(dp), intent(inout) :: y(nb, n)
        integer :: k, c, kmin, cmin
        kmin = 1
        cmin = 1
        pivot = huge(1.0_dp)
        do k = 1, n
            do c = 1, nb
                if (dpiv(c, k) < pivot) then
                    pivot = dpiv(c, k)
                    kmin = k
                    cmin = c
                end if
            end do
        end do
        y = 0.0_dp
        v = 0.0_dp
        if (.not. pivot < 0.0_dp) return
        y(cmin, kmin) = 1.0_dp
        call backward(nb, n, lp, li, lx, dl, y)
        do k = 1, n
            v(:, perm(k)) = y(:, k)
        end do
    end subroutine block_direction

    !> y = (A + shift I) x for the symmetric matrix stored as its upper blocks
    !! (ap, ai, ax) in the permuted order; x, y in the original block order.
    pure subroutine block_matvec(nb, n, perm, ap, ai, ax, shift, x, y)
        integer, intent(in) :: nb, n, perm(n), ap(n + 1), ai(*)
        real(dp), intent(in) :: ax(nb, nb, *), shift, x(nb, n)
        real(dp), intent(out) :: y(nb, n)
        integer :: k, p, i, ok, oi, c1, c2
        y = shift * x
        do k = 1, n
            ok = perm(k)
            do p = ap(k), ap(k + 1) - 1
                i = ai(p)
                oi = perm(i)
                do c2 = 1, nb
                    do c1 = 1, nb
                        y(c1, oi) = y(c1, oi) + ax(c1, c2, p) * x(c2, ok)
                    end do
                end do
                if (i == k) cycle
                do c2 = 1, nb
                    do c1 = 1, nb
                        y(c2, ok) = y(c2, ok) + ax(c1, c2, p) * x(c1, oi)
                    end do
                end do
            end do
        end do
    end subroutine block_matvec

    !> A minimum degree order of the graph on n nodes with the edges
    !! (edges(1, e), edges(2, e)) (1-based; loops and repeats ignored): the
    !! elimination graph kept explicitly as bit sets (bits(:, v): the
    !! uneliminated neighbours of v), each step eliminating the node of least
    !! degree (the lowest index among equals) and joining its neighbours into
    !! a clique. perm(k) = the node eliminated k-th. Time O(n^2 / 64 + fill),
    !! memory n^2 / 8 bytes (bits: the caller's, words = (n + 63) / 64 rows).
    pure subroutine minimum_degree(n, ne, edges, words, bits, deg, alive, perm)
        integer, intent(in) :: n, ne, edges(2, ne), words
        integer(i8), intent(inout) :: bits(words, n)
        integer, intent(inout) :: deg(n), alive(n)
        integer, intent(out) :: perm(n)
        integer(i8) :: nb(words)
        integer :: e, a, b, k, v, u, w, dmin, bit
        bits = 0_i8
        do e = 1, ne
            a = edges(1, e)
            b = edges(2, e)
            if (a == b) cycle
            call set_bit(bits(:, a), b)
            call set_bit(bits(:, b), a)
        end do
        do v = 1, n
            deg(v) = count_bits(bits(:, v))
            alive(v) = 1
        end do
        do k = 1, n
            v = 0
            dmin = huge(dmin)
            do u = 1, n
                if (alive(u) == 1 .and. deg(u) < dmin) then
                    dmin = deg(u)
                    v = u
                end if
            end do
            perm(k) = v
            alive(v) = 0
            nb = bits(:, v)
            ! every neighbour u of v: u's set joins v's, less u and v themselves
            do w = 1, words
                do while (nb(w) /= 0_i8)
                    bit = trailz(nb(w))
                    nb(w) = ibclr(nb(w), bit)
                    u = 64 * (w - 1) + bit + 1
                    bits(:, u) = ior(bits(:, u), bits(:, v))
                    call clear_bit(bits(:, u), u)
                    call clear_bit(bits(:, u), v)
                    deg(u) = count_bits(bits(:, u))
                end do
            end do
        end do

    contains

        pure subroutine set_bit(row, j)
            integer(i8), intent(inout) :: row(words)
            integer, intent(in) :: j
            row((j - 1) / 64 + 1) = ibset(row((j - 1) / 64 + 1), mod(j - 1, 64))
        end subroutine set_bit

        pure subroutine clear_bit(row, j)
            integer(i8), intent(inout) :: row(words)
            integer, intent(in) :: j
            row((j - 1) / 64 + 1) = ibclr(row((j - 1) / 64 + 1), mod(j - 1, 64))
        end subroutine clear_bit

        pure integer function count_bits(row)
            integer(i8), intent(in) :: row(words)
            integer :: ww
            count_bits = 0
            do ww = 1, words
                count_bits = count_bits + popcnt(row(ww))
            end do
        end function count_bits

    end subroutine minimum_degree

end module pyjam_ldl
