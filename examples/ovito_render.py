"""OVITO as a real client of pyjam's GSD files: read them back, check what it sees, render pictures.

Three exports (:func:`pyjam.save_gsd`) are opened with OVITO's Python module
(``pip install ovito``; not a dependency of pyjam):

* ``ellipses.gsd``: 120 ellipses at alpha = 1.5 jammed (:func:`pyjam.jam`);
  OVITO builds them from the ``Ellipsoid`` type shapes (semi-axes);
* ``dimers.gsd``: 120 dimers at alpha = 1.5 jammed; ``SphereUnion`` shapes;
* ``shear.gsd``: a quasistatic shear run (ellipses relaxed at phi = 0.92,
  dgamma = 0.01 to gamma = 0.3, 31 frames with forces); the last frame is
  rendered, its cell the sheared parallelogram of the Lees-Edwards box.

For every frame OVITO reads, the script checks the simulation cell (``a2 =
(xy L, L)`` with ``xy`` the wrapped strain), positions, orientations (OVITO's
quaternions are (x, y, z, w)) and ellipsoid semi-axes against pyjam's values,
and stops with an error if they disagree beyond single precision.

Rendering is headless: ``OpenGLRenderer`` (OVITO's standard renderer, which
on Linux renders offscreen through Vulkan: Debian's ``libvulkan1`` and
``mesa-vulkan-drivers`` give the software lavapipe device) or, with
``--renderer tachyon`` or when that fails, the software ``TachyonRenderer``.

Run from the repository root (editable install)::

    python -P examples/ovito_render.py                       # GSD files and PNGs in examples/out
    python -P examples/ovito_render.py --png-dir docs/results

Writes ``ovito_ellipses.png``, ``ovito_dimers.png`` and ``ovito_sheared.png``, and
``pyjam_pictures.png``: pyjam's own drawings of the same states (force chains,
orientation and nematic colouring, the lowest vibrational mode) for comparison.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

COLORS = {"small": (0.298, 0.447, 0.690), "large": (0.867, 0.518, 0.322)}   # as pyjam.draw_packing


def make_states(n, seed):
    """A jammed ellipse packing, a jammed dimer packing and a shear run of ellipses."""
    import pyjam
    ellipses = pyjam.jam("ellipse", 1.5, n, seed, 1e-12)
    dimers = pyjam.jam("dimer", 1.5, n, seed, 1e-12)
    start = pyjam.random_packing("ellipse", 1.5, n, 0.92, seed)
    start, res = pyjam.minimize(start, ftol=1e-11)
    if not res.converged:
        raise RuntimeError(f"relaxation of the shear start did not converge: {res.message}")
    run = list(pyjam.quasistatic_shear(start, dgamma=0.01, gamma_max=0.3, ftol=1e-11, keep_packings=True))
    return ellipses, dimers, run


def check_with_ovito(path, packings):
    """What OVITO reads from ``path`` is pyjam's packing: cell, positions, orientations, shapes."""
    from ovito.io import import_file

    from pyjam.interop import hoomd_positions, tilt_factor
    pipeline = import_file(path)
    if pipeline.source.num_frames != len(packings):
        raise RuntimeError(f"{path}: OVITO sees {pipeline.source.num_frames} frames, pyjam wrote {len(packings)}")
    worst = {"cell": 0.0, "position": 0.0, "orientation": 0.0, "shape": 0.0}
    for k, p in enumerate(packings):
        data = pipeline.compute(k)
        L = p.box
        cell = np.asarray(data.cell[...])                  # columns a1, a2, a3 and the origin
        want = np.array([[L, tilt_factor(p.strain) * L], [0.0, L]])
        origin = -0.5 * (want[:, 0] + want[:, 1])          # HOOMD's box is centred on the origin
        worst["cell"] = max(worst["cell"], float(np.max(np.abs(cell[:2, :2] - want))) / L,
                            float(np.max(np.abs(cell[:2, 3] - origin))) / L)
        if not data.cell.is2D:
            raise RuntimeError(f"{path} frame {k}: OVITO does not see a 2D cell")
        pos, _ = hoomd_positions(p)
        worst["position"] = max(worst["position"], float(np.max(np.abs(data.particles.positions[...] - pos))) / L)
        if p.rotational:
            q = np.asarray(data.particles["Orientation"][...])            # (x, y, z, w)
            theta = 2.0 * np.arctan2(q[:, 2], q[:, 3])
            worst["orientation"] = max(worst["orientation"], float(np.max(np.abs(np.sin(theta - p.angles)))))
        if p.shape == "ellipse":
            semi = np.asarray(data.particles["Aspherical Shape"][...])
            b = np.asarray(p.sizes)
            want = np.column_stack([0.5 * p.alpha * b, 0.5 * b, 0.125 * b])
            worst["shape"] = max(worst["shape"], float(np.max(np.abs(semi - want) / want)))
    # single precision: relative 1e-6 for lengths, 5e-6 for angles (from float32 quaternions)
    bad = {k: v for k, v in worst.items() if v > (5e-6 if k == "orientation" else 1e-6)}
    if bad:
        raise RuntimeError(f"{path}: OVITO reads values that differ from pyjam's: {bad}")
    return worst


def _shrink_png(png):
    """Re-save with a 256-colour palette (a third of the size; the pictures have few colours)."""
    from PIL import Image
    with Image.open(png) as im:
        small = im.convert("RGB").quantize(colors=256)
    small.save(png, optimize=True)


def render(path, png, frame, renderer, size):
    """Render one frame from the top, particles coloured like pyjam's own pictures."""
    from ovito.io import import_file
    from ovito.modifiers import EditTypesModifier
    from ovito.vis import OpenGLRenderer, TachyonRenderer, Viewport
    pipeline = import_file(path)
    mod = EditTypesModifier()
    pipeline.modifiers.append(mod)
    for name, rgb in COLORS.items():
        mod.edit_type(name, color=rgb)
    pipeline.add_to_scene()
    try:
        cell_vis = pipeline.compute(frame).cell.vis
        cell_vis.line_width = 0.05
        cell_vis.rendering_color = (0.0, 0.0, 0.0)
        vp = Viewport(type=Viewport.Type.Top)
        vp.zoom_all(size=size)
        vp.fov *= 1.06                                    # a margin for particles sticking out of the cell
        kinds = [renderer] + (["tachyon"] if renderer != "tachyon" else [])
        for kind in kinds:
            try:
                r = OpenGLRenderer() if kind == "opengl" else TachyonRenderer(ambient_occlusion=False)
                vp.render_image(size=size, filename=png, frame=frame, renderer=r, background=(1.0, 1.0, 1.0))
                _shrink_png(png)
                return kind
            except (RuntimeError, OSError) as e:  # a renderer that cannot work here: say so, try the next
                print(f"  renderer {kind!r} failed: {e}")
        raise RuntimeError(f"no OVITO renderer worked for {png}")
    finally:
        pipeline.remove_from_scene()


def pyjam_pictures(ellipses, dimers, run, png):
    """pyjam's own drawings of the same states (plot.py), for comparison with OVITO's."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import pyjam
    fig, axes = plt.subplots(2, 2, figsize=(11, 11))
    pyjam.draw_packing(dimers, axes[0, 0], forces=True, linewidth=0.2)
    axes[0, 0].set_title("jammed dimers: force chains (width proportional to |F|)", fontsize=10)
    pyjam.draw_packing(ellipses, axes[0, 1], color="orientation", colorbar=True, linewidth=0.2)
    axes[0, 1].set_title("jammed ellipses: theta mod pi", fontsize=10)
    rec, sheared = run[-1]
    pyjam.draw_packing(sheared, axes[1, 0], color="nematic", colorbar=True, forces=True, linewidth=0.2)
    axes[1, 0].set_title(f"sheared to gamma = {rec.gamma:.2f}: nematic alignment (S = {rec.nematic:.3f}),\n"
                         "force chains", fontsize=10)
    modes = pyjam.modes(ellipses)
    k = int(np.argmax(modes.eigenvalues > 1e-8 * modes.eigenvalues.max()))     # lowest nonzero mode
    pyjam.draw_mode(ellipses, modes, k, axes[1, 1], length=1.5, linewidth=0.2)
    axes[1, 1].set_title(f"jammed ellipses: mode {k}, omega^2 = {modes.eigenvalues[k]:.3g}\n"
                         "(arrows: translation, colour: rotation)", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=60)
    plt.close(fig)
    _shrink_png(png)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=120)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="examples/out", help="directory of the GSD files")
    ap.add_argument("--png-dir", default=None, help="directory of the pictures (default: --out)")
    ap.add_argument("--renderer", default="opengl", choices=["opengl", "tachyon"])
    ap.add_argument("--size", type=int, default=520, help="picture side in pixels")
    args = ap.parse_args(argv)
    png_dir = args.png_dir or args.out
    os.makedirs(args.out, exist_ok=True)
    os.makedirs(png_dir, exist_ok=True)
    import ovito

    import pyjam
    print(f"OVITO {'.'.join(map(str, ovito.version))}")
    t0 = time.perf_counter()
    ellipses, dimers, run = make_states(args.n, args.seed)
    print(f"states made in {time.perf_counter() - t0:.1f} s: ellipses phi_J = {ellipses.info['phi_J']:.5f}, "
          f"dimers phi_J = {dimers.info['phi_J']:.5f}, shear run of {len(run)} states to gamma = "
          f"{run[-1][0].gamma:.2f} (Sigma_xy = {run[-1][0].sigma_xy:.2e}, S = {run[-1][0].nematic:.3f})")
    jobs = [("ellipses", [ellipses], "ovito_ellipses.png", 0),
            ("dimers", [dimers], "ovito_dimers.png", 0),
            ("shear", run, "ovito_sheared.png", len(run) - 1)]
    for name, frames, png_name, frame in jobs:
        gsd_path = pyjam.save_gsd(os.path.join(args.out, f"{name}.gsd"), frames, forces=True)
        packings = [f[1] if isinstance(f, tuple) else f for f in frames]
        worst = check_with_ovito(gsd_path, packings)
        png = os.path.join(png_dir, png_name)
        t1 = time.perf_counter()
        used = render(gsd_path, png, frame, args.renderer, (args.size, args.size))
        print(f"{gsd_path}: {len(packings)} frame(s); OVITO agrees with pyjam to "
              + ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
              + f"; rendered frame {frame} with {used} in {time.perf_counter() - t1:.1f} s -> {png} "
              f"({os.path.getsize(png) / 1024:.0f} kB)")
    png = os.path.join(png_dir, "pyjam_pictures.png")
    pyjam_pictures(ellipses, dimers, run, png)
    print(f"pyjam's own pictures of the same states -> {png} ({os.path.getsize(png) / 1024:.0f} kB)")


if __name__ == "__main__":
    main()
