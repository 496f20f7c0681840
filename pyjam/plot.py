"""Drawing packings to scale with matplotlib (``ax=None`` in, axis out)."""
from __future__ import annotations

import numpy as np

__all__ = ["draw_packing"]

_COLORS = {"small": "#4c72b0", "large": "#dd8452"}


def draw_packing(packing, ax=None, *, contacts=False, images=True, edgecolor="k", linewidth=0.4):
    """Draw every particle as its true outline in the primary box.

    Ellipses are ellipses, dimers two fused disks, disks circles; the two
    sizes are coloured differently. With ``images`` the parts of particles
    that cross the box edges are drawn again on the opposite side (Lees-
    Edwards images at nonzero strain). With ``contacts`` the contact network
    is drawn as lines between centres (rattlers' contacts included).

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle, Ellipse

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    L = packing.box
    shift = (packing.strain % 1.0) * L
    pos = packing.wrapped_positions()
    b = np.asarray(packing.sizes)
    a = packing.major_axes
    small = b <= np.min(b) * (1 + 1e-12)
    patches, colors = [], []
    offsets = [(0.0, 0.0)]
    if images:
        offsets = [(dx * L + dy * shift, dy * L) for dy in (-1, 0, 1) for dx in (-2, -1, 0, 1, 2)]
    for i in range(packing.n):
        col = _COLORS["small"] if small[i] else _COLORS["large"]
        for ox, oy in offsets:
            x, y = pos[i, 0] + ox, pos[i, 1] + oy
            r = 0.5 * a[i]
            if x + r < 0 or x - r > L or y + r < 0 or y - r > L:
                continue
            th = packing.angles[i]
            if packing.shape == "ellipse":
                patches.append(Ellipse((x, y), a[i], b[i], angle=np.degrees(th)))
                colors.append(col)
            elif packing.shape == "dimer":
                d = 0.5 * (a[i] - b[i])
                for s in (1.0, -1.0):
                    patches.append(Circle((x + s * d * np.cos(th), y + s * d * np.sin(th)), 0.5 * b[i]))
                    colors.append(col)
            else:
                patches.append(Circle((x, y), 0.5 * b[i]))
                colors.append(col)
    pc = PatchCollection(patches, facecolor=colors, edgecolor=edgecolor, linewidth=linewidth, alpha=0.9)
    ax.add_collection(pc)
    if contacts:
        c = packing.contacts()
        segs = [[pos[j], pos[j] + c.rij[k]] for k, j in enumerate(c.j)]
        ax.add_collection(LineCollection(segs, colors="crimson", linewidths=0.8))
    ax.plot([0, L, L, 0, 0], [0, 0, L, L, 0], "k-", lw=0.8)
    ax.set_xlim(0, L)
    ax.set_ylim(0, L)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    phi = packing.packing_fraction()
    ax.set_title(f"{packing.n} {packing.shape}s, alpha = {packing.alpha:g}, phi = {phi:.4f}")
    return ax
