"""``wavemoire render`` on a curved panel (a lattice-route scene whose layers lie on one ``curved_panel``): the
panel-wide moiré image, the map of the local visibility and the worst spot (:func:`~wavemoire.render_panel`),
written as ``moire.npz``, ``moire.png``, ``visibility.png`` and ``summary.json`` into a folder, atomically (as
:mod:`wavemoire.app.render_job` writes a window's render)."""

from __future__ import annotations

import numpy as np

from ..moire.panel import PanelMoire, render_panel
from .io import json_text, npz_writer, write_folder
from .scene_file import scene_dict

__all__ = ["PANEL_OUTPUTS", "run_panel", "panel_summary", "write_panel_outputs", "DENSE_OUTPUTS", "run_dense",
           "dense_summary", "write_dense_outputs"]

PANEL_OUTPUTS = ("moire.npz", "moire.png", "visibility.png", "summary.json")


def run_panel(scene, *, progress: bool = True) -> PanelMoire:
    """The panel's :class:`~wavemoire.PanelMoire` (the stages' times printed with ``progress``)."""
    return render_panel(scene, progress=progress)


def panel_summary(scene, result: PanelMoire) -> dict:
    """JSON-ready: the scene as loaded (SI), the plan, and the result's figures (:meth:`PanelMoire.summary`)."""
    return {"scene": scene_dict(scene), "plan": scene.plan.as_dict(), **result.summary(),
            "units": "SI: metres, radians; UV in unrolled metres on the front layer from the panel's centre; "
                     "visibility in multiples of the detection threshold (Barten 2003 CSF, 100 cd/m², 10°)"}


def _extent(v, u, pitch):
    return [(u[0] - pitch / 2) * 1e3, (u[-1] + pitch / 2) * 1e3, (v[0] - pitch / 2) * 1e3, (v[-1] + pitch / 2) * 1e3]


def panel_figures(result: PanelMoire):
    """The moiré image (percent of the mean, the worst node marked) and the visibility map, two figures."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v, u = result.coordinates()
    limit = max(float(np.percentile(np.abs(result.image), 99.5)) * 100, 1e-12)
    wu, wv = (x * 1e3 for x in result.worst["uv"])
    moire, ax = plt.subplots(figsize=(8.0, 5.2))
    im = ax.imshow(result.image * 100, origin="lower", extent=_extent(v, u, result.pitch), cmap="RdBu_r",
                   vmin=-limit, vmax=limit, interpolation="antialiased")
    moire.colorbar(im, ax=ax, label="moiré: intensity relative to the mean (%)")
    ax.plot([wu], [wv], "k+", ms=12, mew=1.5, clip_on=False)
    ext = _extent(v, u, result.pitch)
    ax.set_xlim(ext[:2])  # the marker at a corner must not widen the axes
    ax.set_ylim(ext[2:])
    ax.set_xlabel("u on the front layer (mm, unrolled)")
    ax.set_ylabel("v on the front layer (mm)")
    ax.set_title(f"panel moiré (lattice route, {result.pitch * 1e3:.3g} mm); worst local visibility "
                 f"{result.worst['visibility']:.3g} at + ", fontsize=9)
    moire.tight_layout()
    vis, ax = plt.subplots(figsize=(8.0, 5.2))
    nu, nv = result.node_uv[0, :, 0], result.node_uv[:, 0, 1]
    im = ax.pcolormesh(nu * 1e3, nv * 1e3, result.visibility, shading="gouraud", cmap="magma")
    vis.colorbar(im, ax=ax, label="local visibility (multiples of the detection threshold)")
    ax.plot([wu], [wv], "c+", ms=12, mew=1.5, clip_on=False)
    ax.set_xlim(nu[0] * 1e3, nu[-1] * 1e3)
    ax.set_ylim(nv[0] * 1e3, nv[-1] * 1e3)
    ax.set_aspect("equal")
    ax.set_xlabel("u on the front layer (mm, unrolled)")
    ax.set_ylabel("v on the front layer (mm)")
    ax.set_title(f"local visibility along each chief ray: {result.visibility.min():.3g} to "
                 f"{result.visibility.max():.3g} (± {result.visibility_error.max():.2g})", fontsize=9)
    vis.tight_layout()
    return moire, vis


def write_panel_outputs(out, result: PanelMoire, info: dict):
    """Write :data:`PANEL_OUTPUTS` into the folder ``out``, atomically (:func:`wavemoire.app.io.write_folder`)."""
    import matplotlib.pyplot as plt

    figures = panel_figures(result)

    v, u = result.coordinates()
    npz = npz_writer(dict(moire=result.image, pitch=result.pitch, v=v, u=u, visibility=result.visibility,
                          visibility_error=result.visibility_error, node_uv=result.node_uv,
                          components=result.components), "moire.npz")

    def png(fig):
        def write(path):
            fig.savefig(path, format="png", dpi=110)
        return write

    try:
        return write_folder(out, {"moire.npz": npz, "moire.png": png(figures[0]), "visibility.png": png(figures[1]),
                                  "summary.json": lambda path: path.write_text(json_text(info))})
    finally:
        for fig in figures:
            plt.close(fig)


DENSE_OUTPUTS = ("moire.npz", "moire.png", "summary.json")


def run_dense(scene, store, *, dx: float | None = None, progress: bool = True):
    """The dense route of a panel scene at pitch ``dx`` (:func:`~wavemoire.render_panel_tiles` into the zarr
    ``store``, resumed if it holds a stopped run of this scene, then :func:`~wavemoire.panel_tiles_moire`):
    ``(image, seconds)``."""
    import time

    from ..moire.panel_tiles import panel_tiles_moire, render_panel_tiles

    t0 = time.perf_counter()
    group = render_panel_tiles(scene, store, dx=dx, progress=progress)
    image = panel_tiles_moire(scene, group, dx=dx)
    return image, time.perf_counter() - t0


def dense_summary(scene, image, plan, seconds: float, store) -> dict:
    """JSON-ready: the scene, the tiling, what was computed and skipped, the moiré's contrast figures."""
    pp = scene.plan.panel
    return {"scene": scene_dict(scene), "route": "tiles (dense, curved panel)", "store": str(store),
            "tiling": str(plan.tiles), "band": plan.band, "theta_max": plan.theta_max,
            "image_shape": list(image.shape), "pitch": pp.pitch, "center": list(pp.center),
            "moire_rms": float(np.std(image)), "moire_peak": float(np.max(np.abs(image))), "seconds": seconds,
            "computed": list(plan.computed), "skipped": list(plan.skipped),
            "units": "SI: metres, radians; UV in unrolled metres on the front layer from the panel's centre; the "
                     "moire relative to each tile's local mean"}


def write_dense_outputs(out, scene, image, info: dict):
    """Write :data:`DENSE_OUTPUTS` into the folder ``out``, atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pp = scene.plan.panel
    ny, nx = image.shape
    v = pp.center[0] + (np.arange(ny) - ny // 2) * pp.pitch
    u = pp.center[1] + (np.arange(nx) - nx // 2) * pp.pitch
    fig, ax = plt.subplots(figsize=(8.0, 5.2))
    limit = max(float(np.percentile(np.abs(image), 99.5)) * 100, 1e-12)
    im = ax.imshow(image * 100, origin="lower", extent=_extent(v, u, pp.pitch), cmap="RdBu_r", vmin=-limit,
                   vmax=limit, interpolation="antialiased")
    fig.colorbar(im, ax=ax, label="moiré: intensity relative to the local mean (%)")
    ax.set_xlabel("u on the front layer (mm, unrolled)")
    ax.set_ylabel("v on the front layer (mm)")
    ax.set_title(f"panel moiré (dense route, {info['band'] * 1e-3:.3g} cycles/mm harmonics, "
                 f"{pp.pitch * 1e3:.3g} mm image)", fontsize=9)
    fig.tight_layout()

    npz = npz_writer(dict(moire=image, pitch=pp.pitch, v=v, u=u), "moire.npz")

    try:
        return write_folder(out, {"moire.npz": npz,
                                  "moire.png": lambda path: fig.savefig(path, format="png", dpi=110),
                                  "summary.json": lambda path: path.write_text(json_text(info))})
    finally:
        plt.close(fig)
