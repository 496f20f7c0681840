!> Lees-Edwards minimum image and Verlet pair lists built with cell lists.
!!
!! Box: square, side L, origin at the lower-left corner (positions need not
!! be wrapped: every separation goes through `min_image`). Lees-Edwards: the
!! image across the top boundary (y + L) is shifted by +g L in x, where g is
!! the strain wrapped to [-1/2, 1/2] (the geometry is periodic in the strain
!! with period 1).
!!
!! Pair list: all pairs of sites i < j with |r_ij| < (e_i + e_j)/2 + skin,
!! e_i the diameter of the circle circumscribing site i. Sites are the
!! particles themselves (disks, ellipses), or the two monomers of each dimer
!! (`per = 2`: sites 2k-1 and 2k belong to dimer k and are never paired), so
!! that a dimer costs a disk-like list instead of four monomer checks per
!! pair of circumscribing circles. The list stays valid
!! while d1 + d2 + |g - g_ref| L <= skin, with d1, d2 the two largest
!! displacements since the build: no pair that was outside the list can then
!! have come within contact range (a change of strain moves images across
!! the top boundary by (g - g_ref) L).
!!
!! Cells live in the sheared (fractional) frame s = h^-1 r, h = [[L, gL],[0, L]],
!! which tiles the Lees-Edwards lattice exactly. A pair closer than r_c lies
!! in adjacent cells if the cells are at least r_c high and
!! r_c sqrt(1 + g^2) wide (in x); with fewer than 3 cells a side the search
!! falls back to all pairs, which is cheap for the small boxes concerned.
module pyjam_neighbours
    use pyjam_kinds, only: dp, i8
    use pyjam_periodic, only: far_image, real_floor
    implicit none
    private
    public :: min_image, pairs_valid, build_pairs, update_pairs

    !> separations below this many box lengths take min_image's fast path
    real(dp), parameter :: near_image = 2.0_dp**29

contains

    !> Minimum-image separation under Lees-Edwards boundary conditions.
    !!
    !! Correct for every finite (dx, dy): separations within 2^29 box lengths
    !! take the fast path (min_image_near); farther ones are reduced with
    !! exact remainders (pyjam_periodic::far_image, out of line). On return
    !! |dx|, |dy| <= L/2.
    pure subroutine min_image(dx, dy, box, inv_box, shift)
        real(dp), intent(inout) :: dx, dy   !! separation, replaced by its minimum image
        real(dp), intent(in) :: box         !! box side L
        real(dp), intent(in) :: inv_box     !! 1 / L (a multiply is cheaper than a divide)
        real(dp), intent(in) :: shift       !! g L, g the wrapped strain, |g| <= 1/2
        ! NaN fails the test and takes the far path too (no int() of NaN)
        if (abs(dx) * inv_box < near_image .and. abs(dy) * inv_box < near_image) then
            call min_image_near(dx, dy, box, inv_box, shift)
        else
            call far_image(dx, dy, box, shift)
        end if
    end subroutine min_image

    include 'pyjam_min_image.inc'

    !> True if a pair list built at (ref, g_ref) is still valid at (pos, g).
    !! A NaN or overflowing displacement (a corrupted ref) counts as invalid.
    pure logical function pairs_valid(n, nd, pos, ref, box, g, g_ref, skin)
        integer, intent(in) :: n, nd
        real(dp), intent(in) :: pos(nd, n), ref(2, n)
        real(dp), intent(in) :: box, g, g_ref, skin
        real(dp) :: d2, m1, m2
        integer :: i
        m1 = 0.0_dp
        m2 = 0.0_dp
        pairs_valid = .false.
        do i = 1, n
            d2 = (pos(1, i) - ref(1, i))**2 + (pos(2, i) - ref(2, i))**2
            if (d2 > m2) then
                if (d2 > m1) then
                    m2 = m1
                    m1 = d2
                else
                    m2 = d2
                end if
            else if (.not. d2 <= m2) then
                return              ! NaN
            end if
        end do
        pairs_valid = sqrt(m1) + sqrt(m2) + abs(g - g_ref) * box <= skin
    end function pairs_valid

    !> Build the pair list. On return `npairs` is the number of pairs found
    !! (a 64-bit count: a pathological configuration can need more than 2^31);
    !! if it exceeds `maxp`, only the first `maxp` were stored and the caller
    !! must enlarge the list and build again.
    subroutine build_pairs(n, nd, pos, ext, per, box, g, skin, maxp, npairs, pairs)
        integer, intent(in) :: n, nd
        real(dp), intent(in) :: pos(nd, n)   !! site positions in rows 1, 2
        real(dp), intent(in) :: ext(:)       !! circumscribed diameter per owner
        integer, intent(in) :: per           !! sites per owner: 1, or 2 (dimer monomers)
        real(dp), intent(in) :: box, g, skin
        integer, intent(in) :: maxp
        integer(i8), intent(out) :: npairs
        integer, intent(inout) :: pairs(2, maxp)
        real(dp) :: rc, shift, emax
        integer :: ncx, ncy

        emax = maxval(ext)
        rc = emax + skin
        shift = g * box
        ncy = int(box / rc)
        ncx = int(box / (rc * sqrt(1.0_dp + g * g)))
        npairs = 0
        if (ncx < 3 .or. ncy < 3) then
            call all_pairs()
        else
            call cell_pairs()
        end if

    contains

        subroutine consider(i, j)
            integer, intent(in) :: i, j
            real(dp) :: dx, dy, cut
            integer :: oi, oj
            oi = (i - 1) / per + 1
            oj = (j - 1) / per + 1
            if (oi == oj) return          ! two monomers of one dimer
            dx = pos(1, i) - pos(1, j)
            dy = pos(2, i) - pos(2, j)
            call min_image(dx, dy, box, 1.0_dp / box, shift)
            cut = 0.5_dp * (ext(oi) + ext(oj)) + skin
            if (dx * dx + dy * dy < cut * cut) then
                npairs = npairs + 1
                if (npairs <= maxp) then
                    pairs(1, npairs) = min(i, j)
                    pairs(2, npairs) = max(i, j)
                end if
            end if
        end subroutine consider

        subroutine all_pairs()
            integer :: i, j
            do i = 1, n - 1
                do j = i + 1, n
                    call consider(i, j)
                end do
            end do
        end subroutine all_pairs

        subroutine cell_pairs()
            integer, allocatable :: head(:), next(:)
            integer :: i, j, ix, iy, jx, jy, kx, ky, c
            real(dp) :: sx, sy
            allocate(head(ncx * ncy), next(n))
            head = 0
            do i = n, 1, -1
                sy = pos(2, i) / box
                sx = (pos(1, i) - g * pos(2, i)) / box
                ! fractional parts with a REAL floor: floor() returns a default
                ! integer, which overflows for |s| > 2^31 (a crash, issue 7)
                sy = sy - real_floor(sy)
                sx = sx - real_floor(sx)
                ! clamped, so that no input (not even NaN) indexes outside head
                ix = max(0, min(int(sx * ncx), ncx - 1))
                iy = max(0, min(int(sy * ncy), ncy - 1))
                c = 1 + ix + ncx * iy
                next(i) = head(c)
                head(c) = i
            end do
            do iy = 0, ncy - 1
                do ix = 0, ncx - 1
                    i = head(1 + ix + ncx * iy)
                    do while (i > 0)
                        do ky = -1, 1
                            jy = modulo(iy + ky, ncy)
                            do kx = -1, 1
                                jx = modulo(ix + kx, ncx)
                                j = head(1 + jx + ncx * jy)
                                do while (j > 0)
                                    if (j > i) call consider(i, j)
                                    j = next(j)
                                end do
                            end do
                        end do
                        i = next(i)
                    end do
                end do
            end do
            deallocate(head, next)
        end subroutine cell_pairs

    end subroutine build_pairs

    !> Keep a Verlet list current: rebuild when invalid or stale.
    !!
    !! state(1) = number of pairs (-1: must rebuild), state(2) = builds so
    !! far, state(3) = pairs needed at the last build; g_ref(1) = wrapped
    !! strain at the last build; ref = positions at the last build.
    !! info = 1 if the list needs more than maxp slots (state(3) says how
    !! many; the list is left invalid).
    subroutine update_pairs(n, nd, pos, ext, per, box, g, skin, ref, g_ref, maxp, &
            pairs, state, info)
        integer, intent(in) :: n, nd, maxp, per
        real(dp), intent(in) :: pos(nd, n), ext(:), box, g, skin
        real(dp), intent(inout) :: ref(2, n), g_ref(1)
        integer, intent(inout) :: pairs(2, maxp)
        integer(i8), intent(inout) :: state(3)
        integer, intent(out) :: info
        integer(i8) :: np
        info = 0
        if (state(1) >= 0) then
            if (pairs_valid(n, nd, pos, ref, box, g, g_ref(1), skin)) return
        end if
        call build_pairs(n, nd, pos, ext, per, box, g, skin, maxp, np, pairs)
        state(2) = state(2) + 1
        state(3) = np
        if (np > maxp) then
            state(1) = -1
            info = 1
            return
        end if
        state(1) = np
        ref(1:2, :) = pos(1:2, :)
        g_ref(1) = g
    end subroutine update_pairs

end module pyjam_neighbours
