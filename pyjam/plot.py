"""Pictures of packings with matplotlib: particles to scale, force chains, mode fields, shear movies.

Every drawing function takes ``ax=None`` (a new figure) or an axis, draws
into it and returns the axis, as freud's ``plot`` methods do. Positions are
drawn in pyjam's primary box ``[0, L)^2`` (origin at the lower-left corner)
with the parts that cross an edge drawn again on the other side, Lees-Edwards
aware: at strain gamma the image across the top is shifted by ``gamma L``.

The collections added carry a ``gid`` (``"particles"``, ``"contacts"``,
``"forces"``, ``"displacements"``) so that scripts and tests can find them.
"""
from __future__ import annotations

import math
import os

import numpy as np

__all__ = [
    "animate_shear",
    "contact_segments",
    "dimer_outline",
    "draw_displacements",
    "draw_mode",
    "draw_packing",
    "particle_colors",
]

_COLORS = {"small": "#4c72b0", "large": "#dd8452"}
_COLOR_MODES = ("size", "contacts", "orientation", "nematic")


# -- geometry of the drawing ------------------------------------------------------------------------

def dimer_outline(b, alpha):
    """Outline of the union of a dimer's two disks (body frame, axis along +x) as one closed Path.

    Two arcs: of the monomer at ``+d`` the part outside the other one and
    back along the monomer at ``-d``, ``d = (alpha - 1) b / 2``; no inner
    arcs. At ``alpha = 1`` it is a circle, at ``alpha = 2`` a figure eight
    through the touching point.
    """
    from matplotlib.path import Path
    r = 0.5 * float(b)
    d = 0.5 * (float(alpha) - 1.0) * float(b)
    half = 180.0 - math.degrees(math.acos(min(d / r, 1.0)))     # half opening of each outer arc
    a1 = Path.arc(-half, half)                                    # monomer at +d, through angle 0
    a2 = Path.arc(180.0 - half, 180.0 + half)                     # monomer at -d, through angle 180
    v = np.concatenate([a1.vertices * r + [d, 0.0], a2.vertices * r - [d, 0.0], [[0.0, 0.0]]])
    codes = np.concatenate([a1.codes, a2.codes, [Path.CLOSEPOLY]])
    codes[len(a1.codes)] = Path.LINETO                            # join the two arcs
    return Path(v, codes)


def contact_segments(packing, c=None):
    """Line segments of the contacts as drawn in the primary box, both sides of a boundary.

    Each contact is a segment from the centre of j (for dimers: its touching
    monomer) along the minimum-image separation to i's image (monomer). A
    contact whose two particles sit on opposite sides of a periodic or
    Lees-Edwards boundary is drawn twice, once from each side, so that both
    ends show it.

    Returns
    -------
    segments : ndarray (M, 2, 2)
        ``segments[m] = [start, end]``.
    index : ndarray of int (M,)
        The contact of each segment (into ``packing.contacts()``).
    """
    if c is None:
        c = packing.contacts()
    L = packing.box
    w = packing.wrapped_positions()
    nc = len(c)
    if nc == 0:
        return np.zeros((0, 2, 2)), np.zeros(0, dtype=int)
    off_i = np.zeros((nc, 2))
    off_j = np.zeros((nc, 2))
    if packing.shape == "dimer":
        d = 0.5 * (packing.major_axes - np.asarray(packing.sizes))
        u = np.column_stack([np.cos(packing.angles), np.sin(packing.angles)]) * d[:, None]
        off_i = np.where((c.k_i == 0)[:, None], u[c.i], -u[c.i])
        off_j = np.where((c.k_j == 0)[:, None], u[c.j], -u[c.j])
    start_j = w[c.j] + off_j
    end_j = w[c.j] + c.rij + off_i
    crosses = np.any(np.abs(w[c.i] - (w[c.j] + c.rij)) > 1e-9 * L, axis=1)
    start_i = w[c.i] + off_i
    end_i = w[c.i] - c.rij + off_j
    segs = np.concatenate([np.stack([start_j, end_j], axis=1), np.stack([start_i, end_i], axis=1)[crosses]])
    index = np.concatenate([np.arange(nc), np.flatnonzero(crosses)])
    return segs, index


def particle_colors(packing, color):
    """Per-particle values and colormap settings for ``color`` (see :func:`draw_packing`).

    Returns ``(values, cmap, norm, label)``; ``values`` is None for ``"size"``.
    """
    import matplotlib.colors as mcolors
    n = packing.n
    if isinstance(color, str):
        if color not in _COLOR_MODES:
            raise ValueError(f"color must be one of {_COLOR_MODES} or an array of N values, got {color!r}")
        if color == "size":
            return None, None, None, None
        if color == "contacts":
            c = packing.contacts()
            z = np.bincount(c.i, minlength=n) + np.bincount(c.j, minlength=n)
            zmax = max(int(z.max()), 1)
            norm = mcolors.BoundaryNorm(np.arange(-0.5, zmax + 1.5), 256)
            return z.astype(float), "viridis", norm, "contacts per particle"
        if not packing.rotational:
            raise ValueError(f"color={color!r} needs orientations: disks have none")
        th = np.asarray(packing.angles, dtype=float)
        if color == "orientation":
            return np.mod(th, np.pi), "twilight", mcolors.Normalize(0.0, np.pi), "theta mod pi (rad)"
        director = 0.5 * np.angle(np.mean(np.exp(2j * th)))
        return (np.cos(2.0 * (th - director)), "coolwarm", mcolors.Normalize(-1.0, 1.0),
                "cos 2(theta - theta_0)")
    values = np.asarray(color, dtype=float)
    if values.shape != (n,):
        raise ValueError(f"color as an array must have shape (N,) = ({n},), got {values.shape}")
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    return values, "viridis", mcolors.Normalize(lo, hi if hi > lo else lo + 1.0), None


def _particle_patches(packing, images):
    """Patches of every particle (and its images crossing the box edges): (patches, particle index)."""
    from matplotlib.patches import Circle, Ellipse, PathPatch
    from matplotlib.transforms import Affine2D
    L = packing.box
    shift = (packing.strain % 1.0) * L
    pos = packing.wrapped_positions()
    b = np.asarray(packing.sizes, dtype=float)
    a = packing.major_axes
    offsets = [(0.0, 0.0)]
    if images:
        offsets = [(dx * L + dy * shift, dy * L) for dy in (-1, 0, 1) for dx in (-2, -1, 0, 1, 2)]
    outlines = {}
    patches, owner = [], []
    for i in range(packing.n):
        r = 0.5 * a[i]
        th = float(packing.angles[i])
        for ox, oy in offsets:
            x, y = pos[i, 0] + ox, pos[i, 1] + oy
            if x + r < 0 or x - r > L or y + r < 0 or y - r > L:
                continue
            if packing.shape == "ellipse":
                patch = Ellipse((x, y), a[i], b[i], angle=math.degrees(th))   # matplotlib wants degrees
            elif packing.shape == "dimer":
                if b[i] not in outlines:
                    outlines[b[i]] = dimer_outline(b[i], packing.alpha)
                path = outlines[b[i]].transformed(Affine2D().rotate(th).translate(x, y))   # radians
                patch = PathPatch(path)
            else:
                patch = Circle((x, y), 0.5 * b[i])
            patches.append(patch)
            owner.append(i)
    return patches, np.asarray(owner, dtype=int)


# -- pictures -----------------------------------------------------------------------------------------

def draw_packing(packing, ax=None, *, color="size", cmap=None, norm=None, colorbar=False, contacts=False,
                 forces=False, force_width=4.0, images=True, edgecolor="k", linewidth=0.4, face_alpha=0.9,
                 title=True):
    """Draw every particle as its true outline in the primary box.

    Ellipses are ellipses, dimers the outline of their two fused disks (one
    path each, no inner arcs), disks circles. With ``images`` the parts of
    particles that cross the box edges are drawn again on the opposite side
    (Lees-Edwards images at nonzero strain).

    Parameters
    ----------
    packing : Packing
    ax : matplotlib.axes.Axes, optional
        Drawn into; a new 6 x 6 inch figure if None.
    color : {"size", "contacts", "orientation", "nematic"} or array_like (N,)
        Face colours: the two sizes (small, large); the number of contacts
        of each particle (each overlapping monomer pair of dimers counts,
        rattlers included); the orientation theta mod pi on a cyclic
        colormap (``twilight``); the nematic alignment
        ``cos 2(theta - theta_0)`` with the director theta_0 (``coolwarm``,
        -1 perpendicular to +1 parallel); or one value per particle (NaN
        drawn grey).
    cmap, norm : optional
        Override the colormap and normalization of a colour-mapped ``color``.
    colorbar : bool
        Add a colorbar for a colour-mapped ``color``.
    contacts : bool
        Draw the contact network as thin lines between centres (monomer
        centres for dimers); a contact across a boundary is drawn on both
        sides.
    forces : bool
        Draw force chains: the contact lines with width proportional to the
        contact force magnitude (the largest ``force_width`` points wide).
    images : bool
        Also draw the periodic images of particles crossing the edges.
    edgecolor, linewidth, face_alpha : optional
        Outline colour and width (points) and face opacity of the particles.
    title : bool
        Set a title with N, shape, alpha and phi.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PatchCollection

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    L = packing.box
    values, cmap0, norm0, label = particle_colors(packing, color)
    patches, owner = _particle_patches(packing, images)
    pc = PatchCollection(patches, edgecolor=edgecolor, linewidth=linewidth, alpha=face_alpha)
    if values is None:
        b = np.asarray(packing.sizes)
        small = b <= np.min(b) * (1 + 1e-12)
        pc.set_facecolor([_COLORS["small"] if small[i] else _COLORS["large"] for i in owner])
    else:
        cm = cmap if cmap is not None else cmap0
        cm = (matplotlib.colormaps[cm] if isinstance(cm, str) else cm).with_extremes(bad="lightgrey")
        pc.set_cmap(cm)
        pc.set_norm(norm if norm is not None else norm0)
        pc.set_array(np.ma.masked_invalid(values[owner]))
    pc.set_gid("particles")
    ax.add_collection(pc)
    if colorbar and values is not None:
        cb = ax.figure.colorbar(pc, ax=ax, label=label, shrink=0.8)
        if isinstance(color, str) and color == "contacts" and norm is None:
            cb.set_ticks(np.arange(0, int(norm0.boundaries[-1] + 0.5)))
    if contacts or forces:
        c = packing.contacts()
        segs, idx = contact_segments(packing, c)
        if forces:
            f = np.hypot(c.force[:, 0], c.force[:, 1])
            fmax = float(f.max()) if len(f) else 1.0
            widths = force_width * f[idx] / (fmax if fmax > 0 else 1.0)
            lc = LineCollection(segs, colors="#3b0f0f", linewidths=widths, capstyle="round")
            lc.set_gid("forces")
        else:
            lc = LineCollection(segs, colors="crimson", linewidths=0.8)
            lc.set_gid("contacts")
        ax.add_collection(lc)
    ax.plot([0, L, L, 0, 0], [0, 0, L, L, 0], "k-", lw=0.8)
    ax.set_xlim(0, L)
    ax.set_ylim(0, L)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        phi = packing.packing_fraction()
        ax.set_title(f"{packing.n} {packing.shape}s, alpha = {packing.alpha:g}, phi = {phi:.4f}")
    return ax


def draw_displacements(packing, displacement, particles=None, ax=None, *, length=1.0, rotation=True,
                       arrow_color="k", **draw_kwargs):
    """Quiver plot of a displacement field on the packing (e.g. a vibrational mode).

    Parameters
    ----------
    packing : Packing
    displacement : array_like, shape (M, 2) or (M, 3)
        ``(dx, dy[, dtheta])`` of the particles ``particles``.
    particles : array_like of int (M,), optional
        Their indices in ``packing`` (default: all, M = N). Modes of
        :func:`pyjam.modes` cover the non-rattlers (``Modes.particles``).
    length : float
        Length of the longest arrow, in units of the small particles' minor
        axis (all arrows to one scale).
    rotation : bool
        With a third column, colour each listed particle by its ``dtheta``
        (diverging colormap centred on 0; particles not listed grey).
        Otherwise the particles are drawn faintly by size.
    arrow_color : colour of the arrows.
    **draw_kwargs
        Passed to :func:`draw_packing`.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.colors as mcolors
    u = np.asarray(displacement, dtype=float)
    if u.ndim != 2 or u.shape[1] not in (2, 3):
        raise ValueError(f"displacement must have shape (M, 2) or (M, 3), got {u.shape}")
    if particles is None:
        idx = np.arange(packing.n)
    else:
        idx = np.asarray(particles)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
            raise ValueError("particles must be a 1D array of integer particle indices")
        if idx.size and (idx.min() < 0 or idx.max() >= packing.n):
            raise ValueError(f"particles must be indices in [0, {packing.n}), got {idx.min()}..{idx.max()}")
    if u.shape[0] != idx.size:
        raise ValueError(f"displacement has {u.shape[0]} rows but particles lists {idx.size}")
    if not np.all(np.isfinite(u)):
        raise ValueError("displacement contains NaN or infinite values")
    if length <= 0 or not np.isfinite(length):
        raise ValueError(f"length must be positive, got {length!r}")
    if rotation and u.shape[1] == 3 and "color" not in draw_kwargs:
        vals = np.full(packing.n, np.nan)
        vals[idx] = u[:, 2]
        m = float(np.max(np.abs(u[:, 2]))) or 1.0
        draw_kwargs.update(color=vals, cmap="PuOr", norm=mcolors.Normalize(-m, m))
    else:
        draw_kwargs.setdefault("face_alpha", 0.35)
    ax = draw_packing(packing, ax, **draw_kwargs)
    xy = packing.wrapped_positions()[idx]
    umax = float(np.max(np.hypot(u[:, 0], u[:, 1]))) if idx.size else 0.0
    unit = float(np.min(packing.sizes)) * length
    q = ax.quiver(xy[:, 0], xy[:, 1], u[:, 0], u[:, 1], angles="xy", scale_units="xy",
                  scale=(umax / unit) if umax > 0 else 1.0, color=arrow_color, width=0.004, zorder=3)
    q.set_gid("displacements")
    return ax


def draw_mode(packing, modes, index, ax=None, **kwargs):
    """:func:`draw_displacements` of eigenvector ``index`` of a :class:`~pyjam.hessian.Modes`.

    ``modes`` needs ``eigenvectors`` (M, k) (columns, coordinates
    ``(x, y[, theta])`` per particle), ``particles`` and ``dof``, as
    :func:`pyjam.modes` returns; ``eigenvalues`` (if present) go into the title.
    """
    vecs = np.asarray(modes.eigenvectors)
    k = vecs.shape[1]
    if isinstance(index, bool) or int(index) != index or not -k <= int(index) < k:
        raise ValueError(f"index must be an integer in [{-k}, {k}), got {index!r}")
    index = int(index)
    dof = int(modes.dof)
    u = vecs[:, index].reshape(-1, dof)
    ax = draw_displacements(packing, u, np.asarray(modes.particles), ax, **kwargs)
    w = getattr(modes, "eigenvalues", None)
    if w is not None and kwargs.get("title", True):
        ax.set_title(f"mode {index % k}: omega^2 = {float(np.asarray(w)[index]):.4g}")
    return ax


def animate_shear(frames, path=None, *, fps=8, dpi=80, size=5.0, **draw_kwargs):
    """A movie of a shear run: one :func:`draw_packing` per state.

    Parameters
    ----------
    frames : iterable of Packing or of (record, Packing)
        E.g. ``quasistatic_shear(p, ..., keep_packings=True)`` (consumed into
        a list) or a list of packings (see :func:`pyjam.interop.frames_of`).
        A record with ``gamma`` and ``sigma_xy`` goes into the title.
    path : str or os.PathLike, optional
        Write the movie: ``.gif`` through Pillow, ``.mp4`` through ffmpeg
        (ValueError if ffmpeg is not on the PATH).
    fps, dpi, size : frames per second, resolution, figure size in inches.
    **draw_kwargs : passed to :func:`draw_packing` (``forces=True``, ``color=...``).

    Returns
    -------
    matplotlib.animation.FuncAnimation
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation

    from .interop import frames_of
    items = frames_of(frames)
    writer = None
    if path is not None:
        path = os.fspath(path)
        ext = os.path.splitext(path)[1].lower()
        if ext == ".gif":
            writer = animation.PillowWriter(fps=fps)
        elif ext == ".mp4":
            if not animation.writers.is_available("ffmpeg"):
                raise ValueError(f"writing {path!r} needs ffmpeg on the PATH (not found): write a .gif instead")
            writer = animation.FFMpegWriter(fps=fps)
        else:
            raise ValueError(f"path must end in .gif or .mp4, got {path!r}")
        d = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(d):
            raise ValueError(f"cannot write {path!r}: directory {d!r} does not exist")
    fig, ax = plt.subplots(figsize=(size, size))
    draw_kwargs.setdefault("title", False)

    def update(k):
        rec, p = items[k]
        ax.clear()
        draw_packing(p, ax, **draw_kwargs)
        if rec is not None and hasattr(rec, "gamma"):
            text = f"gamma = {rec.gamma:.4f}"
            if hasattr(rec, "sigma_xy"):
                text += f"   Sigma_xy = {rec.sigma_xy:.3e}"
        else:
            text = f"strain = {p.strain:.4f}"
        ax.set_title(f"{p.n} {p.shape}s, alpha = {p.alpha:g}: {text}", fontsize=9)
        return ax.collections

    anim = animation.FuncAnimation(fig, update, frames=len(items), interval=1000.0 / fps, blit=False,
                                   cache_frame_data=False)
    if writer is not None:
        anim.save(path, writer=writer, dpi=dpi)
        plt.close(fig)
    return anim
