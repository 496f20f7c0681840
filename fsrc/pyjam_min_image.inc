! Fast path of the Lees-Edwards minimum image (pyjam_neighbours::min_image).
!
! Included (textually) by pyjam_neighbours and by pyjam_interactions, which
! keeps a private copy for its pair loops: without link-time optimization
! gfortran cannot inline a procedure across modules, and an out-of-line call
! per pair cost about 20 % of the dimer energy loop. (LTO was measured slower
! here.) One source, two compiled copies.
    !> min_image for |dx|, |dy| < 2^29 L (precondition, not checked): then
    !! |dx - ny g L| < 2^29 L + 2^28 L < 2^30 L, well inside the range of the
    !! rounding trick below.
    !! The pair loops call this directly: they see positions within 2^20 box
    !! lengths (pyjam_interactions maps farther ones into the box first), and
    !! the guard of min_image makes it too large for gfortran to inline there
    !! (measured: a 1.7x slower disk loop).
    pure subroutine min_image_near(dx, dy, box, inv_box, shift)
        real(dp), intent(inout) :: dx, dy
        real(dp), intent(in) :: box, inv_box, shift
        ! nearest integer by the 1.5 * 2^52 trick: for |t| < 2^51, t + c rounds t
        ! to an integer (ties to even) and subtracting c again is exact. Cheaper
        ! than anint() (a libm call on baseline x86-64) and than int() and back.
        real(dp), parameter :: c = 1.5_dp * 2.0_dp**52
        real(dp) :: ny, nx
        ny = (dy * inv_box + c) - c
        dy = dy - ny * box
        dx = dx - ny * shift
        nx = (dx * inv_box + c) - c
        dx = dx - nx * box
    end subroutine min_image_near
