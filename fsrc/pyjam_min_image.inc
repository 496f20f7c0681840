! Minimum-image separation under Lees-Edwards boundary conditions.
!
! Included (textually) by pyjam_neighbours, which exports it, and by
! pyjam_interactions, which keeps a private copy: without link-time
! optimization gfortran cannot inline a procedure across modules, and an
! out-of-line call per pair cost about 20 % of the dimer energy loop.
! (LTO was measured slower here.) One source, two compiled copies.
    !> Minimum-image separation under Lees-Edwards boundary conditions.
    pure subroutine min_image(dx, dy, box, inv_box, shift)
        real(dp), intent(inout) :: dx, dy   !! separation, replaced by its minimum image
        real(dp), intent(in) :: box         !! box side L
        real(dp), intent(in) :: inv_box     !! 1 / L (a multiply is cheaper than a divide)
        real(dp), intent(in) :: shift       !! g L, g the wrapped strain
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
    end subroutine min_image
