! Fast path of the Lees-Edwards minimum image (pyjam_neighbours::min_image).
!
! Included (textually) by pyjam_neighbours and by pyjam_interactions, which
! keeps a private copy for its pair loops: without link-time optimization
! gfortran cannot inline a procedure across modules, and an out-of-line call
! per pair cost about 20 % of the dimer energy loop. (LTO was measured slower
! here.) One source, two compiled copies.
    !> min_image for |dx|, |dy| < 2^29 L (precondition, not checked): then no
    !! int() below can overflow, |dx - ny g L| < 2^29 L + 2^28 L < 2^31 L.
    !! The pair loops call this directly: they see positions within 2^20 box
    !! lengths (pyjam_interactions maps farther ones into the box first), and
    !! the guard of min_image makes it too large for gfortran to inline there
    !! (measured: a 1.7x slower disk loop).
    pure subroutine min_image_near(dx, dy, box, inv_box, shift)
        real(dp), intent(inout) :: dx, dy
        real(dp), intent(in) :: box, inv_box, shift
        real(dp) :: ny, nx, t
        ! nearest integer, half away from zero, as anint() but without the call
        ! to libm's round() that gfortran emits for anint on baseline x86-64
        t = dy * inv_box
        ny = real(int(t + sign(0.5_dp, t)), dp)
        dy = dy - ny * box
        dx = dx - ny * shift
        t = dx * inv_box
        nx = real(int(t + sign(0.5_dp, t)), dp)
        dx = dx - nx * box
    end subroutine min_image_near
