!> Status codes of the core (the `info` argument of every pyjam_api routine).
!!
!!   0   success
!!   1   the pair list is too small: state(3) holds the number of pairs
!!       needed; enlarge `pairs` and call again (nothing else changed)
!!   2   more than maxc contacts: nc holds how many; enlarge and call again
!!  < 0  an invalid argument, named by `status_text`; nothing was computed
!!
!! Negative codes are a last line of defence: the Python layer validates its
!! input with messages naming the user's parameter, and treats any negative
!! code as a bug report (see pyjam/energy.py).
module pyjam_status
    implicit none
    private
    public :: status_text

    integer, parameter, public :: status_ok = 0
    integer, parameter, public :: status_pairs_full = 1
    integer, parameter, public :: status_contacts_full = 2

    integer, parameter, public :: err_shape_id = -1
    integer, parameter, public :: err_nd = -2
    integer, parameter, public :: err_n = -3
    integer, parameter, public :: err_ref_size = -4
    integer, parameter, public :: err_pairs_size = -5
    integer, parameter, public :: err_work_size = -6
    integer, parameter, public :: err_state = -7
    integer, parameter, public :: err_stats_size = -8
    integer, parameter, public :: err_maxit = -9
    integer, parameter, public :: err_tol = -10
    integer, parameter, public :: err_box = -11
    integer, parameter, public :: err_q = -12
    integer, parameter, public :: err_rot_len = -13
    integer, parameter, public :: err_axes = -14
    integer, parameter, public :: err_box_small = -15
    integer, parameter, public :: err_skin = -16
    integer, parameter, public :: err_strain = -17
    integer, parameter, public :: err_maxc = -18
    integer, parameter, public :: err_ftol = -20
    integer, parameter, public :: err_etol = -21
    integer, parameter, public :: err_max_steps = -22
    integer, parameter, public :: err_dt_max = -23
    integer, parameter, public :: err_n_min = -24
    integer, parameter, public :: err_f_inc = -25
    integer, parameter, public :: err_f_dec = -26
    integer, parameter, public :: err_alpha_start = -27
    integer, parameter, public :: err_f_alpha = -28
    integer, parameter, public :: err_fire_state = -29
    integer, parameter, public :: err_velocity = -30
    integer, parameter, public :: err_m = -40
    integer, parameter, public :: err_separation = -41
    integer, parameter, public :: err_angles = -42
    integer, parameter, public :: err_pair_axes = -43
    integer, parameter, public :: err_axis_span = -44
    integer, parameter, public :: err_nnz_size = -50
    integer, parameter, public :: err_block_size = -51
    integer, parameter, public :: err_pattern = -52
    integer, parameter, public :: err_perm = -53
    integer, parameter, public :: err_threshold = -54
    integer, parameter, public :: err_analysis = -55
    integer, parameter, public :: err_factor_size = -56

contains

    !> Message for a status code ("unknown status code" for any other).
    pure function status_text(code) result(text)
        integer, intent(in) :: code
        character(len=96) :: text
        select case (code)
        case (status_ok)
            text = "success"
        case (status_pairs_full)
            text = "the pair list is too small (state(3) = pairs needed)"
        case (status_contacts_full)
            text = "more contacts than maxc (nc = contacts found)"
        case (err_shape_id)
            text = "shape_id must be 0 (disk), 1 (dimer) or 2 (ellipse)"
        case (err_nd)
            text = "nd must be 2 for disks and 3 for dimers and ellipses"
        case (err_n)
            text = "n must be at least 1"
        case (err_ref_size)
            text = "ref must have one column per pair-list site (2n for dimers, n otherwise)"
        case (err_pairs_size)
            text = "pairs must have at least one column"
        case (err_work_size)
            text = "work has the wrong number of columns (see workspace_sizes)"
        case (err_state)
            text = "state must have 3 entries with -1 <= state(1) <= maxp, state(2:3) >= 0"
        case (err_stats_size)
            text = "stats must have 3 entries"
        case (err_maxit)
            text = "maxit must be >= 1"
        case (err_tol)
            text = "tol must be positive and finite"
        case (err_box)
            text = "box must be finite and within [2^-100, 2^100]"
        case (err_q)
            text = "q contains NaN or infinite values"
        case (err_rot_len)
            text = "rot_len must be positive and finite"
        case (err_axes)
            text = "axes must be finite with 2^-100 <= b <= a <= 2^100"
        case (err_box_small)
            text = "box must exceed twice the largest particle length a"
        case (err_skin)
            text = "skin must be >= 0 with largest site extent + skin < box / 2"
        case (err_strain)
            text = "g (wrapped strain) must be finite with |g| <= 1/2"
        case (err_maxc)
            text = "maxc must be >= 0"
        case (err_ftol)
            text = "ftol must be positive and finite"
        case (err_etol)
            text = "etol must be finite and >= 0 (0: no energy rule)"
        case (err_max_steps)
            text = "max_steps must be >= 0"
        case (err_dt_max)
            text = "dt_max must be positive and finite"
        case (err_n_min)
            text = "n_min must be >= 0"
        case (err_f_inc)
            text = "f_inc must be finite and >= 1"
        case (err_f_dec)
            text = "f_dec must lie in (0, 1)"
        case (err_alpha_start)
            text = "alpha_start must lie in [0, 1]"
        case (err_f_alpha)
            text = "f_alpha must lie in (0, 1]"
        case (err_fire_state)
            text = "FIRE state: need 0 < dt <= dt_max, 0 <= alpha <= 1, n_pos >= 0 (an integer)"
        case (err_velocity)
            text = "v contains NaN or infinite values"
        case (err_m)
            text = "m must be >= 0"
        case (err_separation)
            text = "r must be finite and nonzero"
        case (err_angles)
            text = "ti, tj must be finite"
        case (err_pair_axes)
            text = "axes must be finite with 0 < b <= a"
        case (err_axis_span)
            text = "the axes of a pair must lie within a factor 2^100 of each other"
        case (err_nnz_size)
            text = "rows, cols and vals must hold 4 nd^2 maxp entries (hessian_coo)"
        case (err_block_size)
            text = "the block size nb must be 1, 2 or 3 (nd for the Hessian)"
        case (err_pattern)
            text = "invalid block pattern (ap from 1 to nnzb + 1; rows ascending in 1..k, the diagonal last)"
        case (err_perm)
            text = "perm and iperm must be inverse permutations of 1..n"
        case (err_threshold)
            text = "the rattler threshold must be >= 0"
        case (err_analysis)
            text = "the symbolic analysis (parent, lp, li) does not belong to this pattern"
        case (err_factor_size)
            text = "li, lx must hold lp(n + 1) - 1 blocks (nnzl), with lp(1) = 1 and lp nondecreasing"
        case default
            text = "unknown status code"
        end select
    end function status_text

end module pyjam_status
