!> Exact periodic reductions for coordinates far outside the box.
!!
!! The slow paths of `min_image` (pyjam_min_image.inc) and the wrapping of
!! far positions into the primary box. They live in their own module so that
!! the compiler keeps them out of line: inlined, they made `min_image` too
!! large to be inlined into the pair loops (a 1.6x slower disk loop).
!! `modulo` of two reals is an exact remainder in IEEE arithmetic (fmod), so
!! every result here is exact except where stated.
module pyjam_periodic
    use pyjam_kinds, only: dp
    implicit none
    private
    public :: far_image, centred_remainder, wrap_point, real_floor

contains

    !> min_image for separations beyond 2^29 box lengths (or NaN): dy is
    !! reduced exactly to [-L/2, L/2); the Lees-Edwards shift of dx,
    !! ny g L with ny = (dy - dy') / L, carries the rounding of ny
    !! (unavoidable: dy itself is rounded at that size); dx is then reduced
    !! exactly.
    pure subroutine far_image(dx, dy, box, shift)
        real(dp), intent(inout) :: dx, dy   !! separation, replaced by its image
        real(dp), intent(in) :: box, shift  !! L and g L
        real(dp) :: r
        r = centred_remainder(dy, box)
        dx = centred_remainder(centred_remainder(dx, box) &
            - centred_remainder((dy - r) / box * shift, box), box)
        dy = r
    end subroutine far_image

    !> x - k L in [-L/2, L/2) for the integer k that puts it there, exactly.
    elemental real(dp) function centred_remainder(x, box) result(r)
        real(dp), intent(in) :: x, box
        r = modulo(x, box)
        if (r >= 0.5_dp * box) r = r - box
    end function centred_remainder

    !> A point mapped into [0, L]^2 by the Lees-Edwards lattice: y modulo L
    !! exactly, x shifted by the strain image of the removed periods
    !! ((y - y') g, which carries the rounding of y itself), then modulo L.
    !! (A remainder just below 0 rounds up to L itself.)
    pure subroutine wrap_point(x, y, box, g, xw, yw)
        real(dp), intent(in) :: x, y, box
        real(dp), intent(in) :: g          !! wrapped strain
        real(dp), intent(out) :: xw, yw
        yw = modulo(y, box)
        xw = modulo(modulo(x, box) - modulo((y - yw) * g, box), box)
    end subroutine wrap_point

    !> floor(x) as a real: no integer conversion, so no overflow for any x.
    elemental real(dp) function real_floor(x)
        real(dp), intent(in) :: x
        real_floor = aint(x)
        if (real_floor > x) real_floor = real_floor - 1.0_dp
    end function real_floor

end module pyjam_periodic
