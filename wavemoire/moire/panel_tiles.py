"""The dense route of a curved panel: tiles at the pixels' scale, each seen along its own chief ray.

A region of the panel (the scene's ``Window`` in the front layer's UV, by default the whole panel) is cut into tiles
of ``tile`` samples a side at the pitch ``dx`` (6.25 µm by default: the paper's <= 6.6 µm, 16 to a 0.1 mm moiré
sample). Near its centre ``P`` a tile is the flat periodic stack seen along ``P``'s chief ray: the local distance
``|E - P|``, the angle ``(θ, φ)`` between that ray and the normal, the gaps along the normal and each layer's pattern
centred where the normal meets it (:func:`~wavemoire.moire.panel.panel_geometry`, exact on the analytic surfaces).
Its retinal intensity is rendered densely by :func:`~wavemoire.layers.tilted.tilted_intensity` (every layer
rasterized at the band the pitch carries, the gaps crossed by the angular spectrum riding on the oblique carrier, the
layers multiplied where they are, the eye's pupil in its own frame), on the tile widened by the reach of the eye's
point spread and of the light's sideways travel across the gaps, and cropped (overlap-save). The tiles go to the same
resumable zarr store as the flat panel's (:func:`~wavemoire.layers.tiles.write_tiles`: a tile flagged
done is on disk, a store of another scene or tiling is refused, processes share the tiles), each tile whole with the
overlaps its neighbours blend into, upright on the front layer's UV, and its local mean.

:func:`panel_tiles_moire` reads the store back in overlapping blocks and makes the eye-visible moiré: each tile's
intensity relative to its own local mean (:func:`~wavemoire.layers.tilted.tilted_mean`, stored with it), the tiles
cross-faded over :data:`BLEND` at their seams, filtered by the moiré filter (the raised cosine to the plan's cutoff)
of the local eye-frame frequency (to first order across a block, as :func:`~wavemoire.render_panel` weights each
component at each point), decimated to the moiré pitch.

Inside a tile the geometry is that of its centre to first order (the chief rays' Jacobian, the parallax of the
oblique ray; the carrier's angle, the pupil's projection and the defocus of the centre): the lattice route traces
every sample's ray exactly. docs/panel.md has the two compared, and the four ways of getting the seams and edges
wrong that were measured on the way.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _memory
from .._numerics import taper
from ..layers.planner import band_limit
from ..layers.tiles import TilePlan, write_tiles
from ..layers.tilted import reduced_centers, tilted_intensity, tilted_margin, tilted_mean
from ..retina.view import eye_projection
from .panel import _hits, panel_geometry

__all__ = ["PanelTiles", "plan_panel_tiles", "render_panel_tiles", "panel_tiles_moire", "DENSE_PITCH",
           "PANEL_TILE"]

DENSE_PITCH = 6.25e-6
"""The dense route's pitch by default (m): at or below the paper's 6.6 µm, a whole fraction of the 0.1 mm moiré
image's pitch."""
PANEL_TILE = 512
"""Samples a side of a dense tile by default (its margin comes on top)."""
MOIRE_BLOCK = 4096
"""Dense samples a side of a block of the moiré pass (its margin, the moiré filter's reach, comes on top)."""
FILTER_REACH = 4e-3
"""The moiré pass's margin (m): a block is filtered with this much of its neighbours around it (the raised cosine's
ringing from the block's edges has fallen below 1e-4 of the moiré there; docs/panel.md)."""
BLEND = 8e-4
"""Half the width (m) over which neighbouring tiles are cross-faded (raised cosine): each tile has its own geometry,
so the pixels' contrast steps at a hard seam, and the step's sidebands reach into the moiré band; a smooth seam keeps
them out (docs/panel.md)."""


@dataclass(frozen=True)
class PanelTiles:
    """The dense route's plan: the tiling ``tiles`` (:class:`~wavemoire.layers.tiles.TilePlan`, upright on the
    front layer's UV, centre ``(v, u)``), the ``band`` the pitch carries (cycles/m), the largest angle off the normal
    ``theta_max`` (rad), and what is computed and skipped."""

    tiles: TilePlan
    band: float
    theta_max: float
    computed: tuple[str, ...]
    skipped: tuple[str, ...]


def _region(pp):
    """The dense region: the moiré image's, widened by the moiré filter's reach a side (whole moiré samples), so that
    the filter has the panel around every sample it keeps (the surfaces go on past the panel's edges, as the lattice
    route's phases do)."""
    pad = math.ceil(FILTER_REACH / pp.pitch - 1e-9)
    size = ((pp.image_shape[0] + 2 * pad) * pp.pitch, (pp.image_shape[1] + 2 * pad) * pp.pitch)
    return pp.center, size, pad


def plan_panel_tiles(scene, *, dx: float | None = None, tile: int | None = None) -> PanelTiles:
    """Plan the dense tiles of a panel scene (a lattice- or tiles-route scene on one curved_panel, as
    :func:`~wavemoire.render_panel` takes; its ``Window`` the region): refused before any work where a tile does not
    fit in memory or the pitch cannot carry the pixels."""
    return _plan("plan_panel_tiles", scene, dx, tile)


def _plan(fn, scene, dx, tile) -> PanelTiles:
    plan = _checks.scene(fn, scene).plan
    pp = plan.panel
    if pp is None:
        raise ValueError(f"{fn}: scene: not a panel (its plan's route is {plan.route!r}); build the layers on "
                         f"curved_panel surfaces with route='lattice' or 'tiles' (flat panels: render_tiles)")
    dx = DENSE_PITCH if dx is None else _checks.static_float(fn, "dx", dx, low=1e-8, unit="m")
    step = pp.pitch / dx
    if abs(step - round(step)) > 1e-6 * step:
        raise ValueError(f"{fn}: dx {dx:.4g} m must divide the moiré image's pitch {pp.pitch:.4g} m (its samples are "
                         f"every {step:.4g}th dense sample): e.g. {pp.pitch / math.ceil(step - 1e-9):.4g} m")
    tile = PANEL_TILE if tile is None else _checks.positive_int(fn, "tile", tile, lo=2)
    if tile % 2:
        raise ValueError(f"{fn}: tile must be even samples a side (a centred grid); got {tile}")
    local = pp.local
    (cv, cu), size, _ = _region(pp)
    ny, nx = (int(round(s / dx)) for s in size)
    # The region's geometry at its corners, edges and centre: the largest angle and the range of distances.
    vs, us = np.linspace(cv - size[0] / 2, cv + size[0] / 2, 5), np.linspace(cu - size[1] / 2, cu + size[1] / 2, 5)
    geo = panel_geometry(pp.shape, pp.eye, pp.depths, np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2))
    theta_max = float(geo.view_angle[:, 0].max())
    lit = tuple(i for i, e in enumerate(local.plan.emitters) if e)
    lam_min = min(float(local.wavelengths[i]) for i in lit)
    D = float(local.nominal["pupil_diameter"]) if local.eye.pupil_diameter is not None else None
    if D is None:
        raise ValueError(f"{fn}: scene.eye: the dense route needs a pupil (its soft edge ends each tile's reach)")
    fc = D / (2 * lam_min * float(geo.distance.min())) / math.cos(theta_max)  # the pupil band, layer frame
    n_layers = len(local.plan.layers)
    band = band_limit(dx, n_layers, fc)
    skipped = []
    if scene.band is not None and scene.band < band:
        band = float(scene.band)
    elif scene.band is None:
        skipped.append(f"harmonics above {band * 1e-3:.3g} cycles/mm (the band a {dx * 1e6:.3g} µm grid carries for "
                       f"{n_layers} layers without folding their products into the pupil; the lattice route "
                       f"at Scene(band={band:.4g}) is the same truncation)")
    if band <= fc:
        raise ValueError(f"{fn}: dx {dx:.4g} m carries harmonics to {band:.4g} cycles/m only, not past the eye's "
                         f"pupil band {fc:.4g} cycles/m: a pitch <= {1 / (3 * fc):.3g} m does")
    margin = tilted_margin(local, dx, band, geo.distance, theta_max, float(pp.depths[-1]))
    overlap = int(math.ceil(BLEND / dx))
    work = tile + 2 * (margin + overlap)
    tile_bytes = _memory.grid_bytes((work, work), 1, 16, 10 + 3 * n_layers)
    _memory.require_memory(fn, tile_bytes, f"a {work}x{work} dense tile of {n_layers} layers (a smaller tile fits)")
    counts = (math.ceil(ny / tile), math.ceil(nx / tile))
    store_bytes = 4.0 * len(lit) * counts[0] * counts[1] * (tile + 2 * overlap) ** 2
    digest = scene.digest()
    tp = TilePlan(shape=(ny, nx), dx=dx, center=(float(cv), float(cu)), tile=(tile, tile),
                  counts=counts, channels=lit, margin=margin, tile_bytes=tile_bytes, store_bytes=store_bytes,
                  digest=digest, upright=True, overlap=overlap)
    computed = (f"dense route: {ny} x {nx} samples at {dx * 1e6:.3g} µm ({size[0] * 1e3:.4g} x {size[1] * 1e3:.4g} "
                f"mm of the front layer's UV) in {tp.counts[0]} x {tp.counts[1]} tiles of {tile} (+{margin} margin and "
                f"{overlap} overlap a side), "
                f"each the local flat stack seen along its centre's chief ray (up to {math.degrees(theta_max):.3g} "
                f"deg off the normal), harmonics to {band * 1e-3:.3g} cycles/mm",)
    skipped.append("the retinal image as one picture (the panel has no single eye transform: each tile is the point "
                   "its samples see on the front layer, upright)")
    return PanelTiles(tp, float(band), theta_max, computed, tuple(skipped))


@eqx.filter_jit
def _tile(local, channels, shape, dx, band, window, margin, distance, view_angle, gaps, centers, maps):
    s = eqx.tree_at(lambda s: (s.distance, s.view_angle, s.gaps), local, (distance, view_angle, gaps))
    out = [tilted_intensity(s, i, shape, dx, band, centers, window, maps) for i in channels]
    means = jnp.stack([tilted_mean(s, i, band, window, maps) for i in channels])
    return jnp.stack([o[margin:shape[0] - margin, margin:shape[1] - margin] for o in out]), means


JACOBIAN_STEP = 1e-4
"""The UV step (m) of the central differences that give each layer's chief-ray map about a tile's centre."""


def chief_ray_maps(pp, uv) -> np.ndarray:
    """``(N, 2, 2)``: each layer's Jacobian ``∂s_l / ∂u`` at front-layer UV ``uv`` of the point its chief ray meets
    (:func:`~wavemoire.moire.panel._hits`, exact on the surfaces; central differences of :data:`JACOBIAN_STEP`):
    the map from a tile's front-plane offsets to each layer's pattern coordinates, the perspective and the curvature
    (the normal turning under the tile changes the parallax across it) to first order."""
    h = JACOBIAN_STEP
    steps = np.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]])
    hits = _hits(pp.shape, pp.eye, pp.depths, np.asarray(uv, float)[None] + steps)  # (N, 4, 2)
    return np.stack([(hits[:, 0] - hits[:, 1]) / (2 * h), (hits[:, 2] - hits[:, 3]) / (2 * h)], axis=-1)


def render_panel_tiles(scene, out: str | os.PathLike, *, dx: float | None = None, tile: int | None = None,
                       resume: bool = True, progress: bool = True, stop_after: int | None = None):
    """The dense route of a curved panel (module docstring) into a zarr store at ``out``; returns the store's zarr
    group: ``intensity`` ``(C, tiles down, tiles across, ty + 2 overlap, tx + 2 overlap)`` float32 (each tile whole,
    upright on the front layer's UV; :func:`blended` assembles a region), ``mean`` ``(C, tiles down, tiles across)``
    each tile's local mean, ``done``.

    Args:
        scene: a panel scene (as :func:`~wavemoire.render_panel` takes; its ``Window`` is the region, by default the
            whole panel).
        out: the store (a folder); an existing store of the same scene and tiling is resumed, another refused.
        dx: the dense pitch (m, default :data:`DENSE_PITCH`); tile: samples a side (even, default
            :data:`PANEL_TILE`).
        resume, progress, stop_after: as :func:`~wavemoire.render_tiles`'s.
    """
    fn = "render_panel_tiles"
    pt = _plan(fn, scene, dx, tile)
    tp = pt.tiles
    pp = scene.plan.panel
    local = pp.local
    rd = np.asarray(local.distance).dtype
    patterns = [local.layers[k].pattern for k in local.plan.layers]
    shape = (tp.tile[0] + 2 * (tp.margin + tp.overlap), tp.tile[1] + 2 * (tp.margin + tp.overlap))
    window = tuple(float(w) for w in np.broadcast_to(local.plan.window, (2,)))

    def dispatch(index, device, on):
        v, u = tp.tile_center(index)
        geo = panel_geometry(pp.shape, pp.eye, pp.depths, np.array([u, v]))
        centers = reduced_centers(patterns, geo.feet)
        args = (geo.distance, geo.view_angle, geo.gaps, centers, chief_ray_maps(pp, np.array([u, v])))
        args = [jax.device_put(jnp.asarray(a, rd), device) for a in args]
        return _tile(on, tp.channels, shape, tp.dx, pt.band, window, tp.margin, *args)

    return write_tiles(fn, tp, out, local, dispatch, resume=resume, progress=progress, stop_after=stop_after)


MOIRE_ARRAYS = 12
"""Block-sized float64 arrays the moiré pass holds at once (the block, its spectrum, the frequencies, the filter's
five weights, the filtered images)."""
FILTER_STEP = 2e-3
"""The UV step (m) of the central differences of the moiré filter's change across a block."""


def _filter(pp, grid, u, v, cutoff):
    """The moiré filter's raised cosine of the eye-frame frequency seen at front-layer UV ``(u, v)`` of the layer
    frame's frequencies ``grid`` ``(..., 2)``."""
    theta, phi = panel_geometry(pp.shape, pp.eye, pp.depths, np.array([u, v])).view_angle
    projection = np.asarray(eye_projection(jnp.asarray(theta), jnp.asarray(phi)))
    f = grid @ projection.T
    return np.asarray(taper(np.hypot(f[..., 0], f[..., 1]), cutoff))


def _weights(n: int, count: int, tile: int, overlap: int, index: int, start: int) -> np.ndarray:
    """The blend weight of tile ``index`` (of ``count`` along an axis) at the ``n`` samples from ``start``: 1 over its
    core, a raised cosine across each seam with a neighbour (``2 overlap`` wide, the neighbours' summing to 1), 0
    past."""
    s = np.arange(start, start + n) + 0.5
    w = np.ones(n)
    lo, hi = index * tile, (index + 1) * tile
    if index > 0:
        w *= np.sin(0.5 * np.pi * np.clip((s - lo) / (2 * overlap) + 0.5, 0.0, 1.0)) ** 2
    else:
        w *= s >= lo
    if index < count - 1:
        w *= np.cos(0.5 * np.pi * np.clip((s - hi) / (2 * overlap) + 0.5, 0.0, 1.0)) ** 2
    return w


def blended(group, tp: TilePlan, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
    """The dense intensity relative to its local mean, the lit channels together (``Σ_c I_c / Σ_c Ī_c`` of each
    tile), over dense samples ``rows`` x ``cols`` (``(start, stop)``, upright), the tiles cross-faded at their seams
    (:data:`BLEND`)."""
    (r0, r1), (c0, c1) = rows, cols
    o = tp.overlap
    (ty, tx), (cy, cx) = tp.tile, tp.counts
    data, mean = group["intensity"], np.asarray(group["mean"][...], float).sum(axis=0)
    out = np.zeros((r1 - r0, c1 - c0))
    for r in range(max(0, (r0 - o) // ty), min(cy, (r1 - 1 + o) // ty + 1)):
        a0, a1 = max(r0, r * ty - o), min(r1, (r + 1) * ty + o)
        if a1 <= a0:
            continue
        wr = _weights(a1 - a0, cy, ty, o, r, a0)
        for q in range(max(0, (c0 - o) // tx), min(cx, (c1 - 1 + o) // tx + 1)):
            b0, b1 = max(c0, q * tx - o), min(c1, (q + 1) * tx + o)
            if b1 <= b0:
                continue
            wc = _weights(b1 - b0, cx, tx, o, q, b0)
            block = np.asarray(data[:, r, q, a0 - r * ty + o:a1 - r * ty + o, b0 - q * tx + o:b1 - q * tx + o],
                               float).sum(axis=0)
            out[a0 - r0:a1 - r0, b0 - c0:b1 - c0] += wr[:, None] * wc[None, :] * block / mean[r, q]
    return out


def panel_tiles_moire(scene, group, *, dx: float | None = None, tile: int | None = None,
                      pitch: float | None = None, cutoff: float | None = None) -> np.ndarray:
    """The eye-visible moiré ``I_low / Ī - 1`` ``(ny, nx)`` (float32, the lit channels summed, upright on the front
    layer's UV at ``pitch``, default the panel plan's) of a finished dense store (module docstring), read in
    overlapping blocks; ``cutoff`` as :func:`~wavemoire.render_panel`'s (default the plan's moiré limit)."""
    fn = "panel_tiles_moire"
    pt = _plan(fn, scene, dx, tile)
    tp = pt.tiles
    pp = scene.plan.panel
    if dict(group.attrs.get("wavemoire_tiles", {})) != tp.attrs():
        raise ValueError(f"{fn}: group: the store was made for another scene or tiling")
    if not bool(np.all(group["done"][...])):
        raise ValueError(f"{fn}: group: the store is not finished (render_panel_tiles resumes it)")
    pitch = pp.pitch if pitch is None else _checks.static_float(fn, "pitch", pitch, low=1e-7, unit="m")
    step = int(round(pitch / tp.dx))
    if abs(step * tp.dx - pitch) > 1e-6 * pitch:
        raise ValueError(f"{fn}: pitch {pitch:.4g} m is not a whole number of the dense pitch {tp.dx:.4g} m")
    cutoff = pp.local.plan.low_frequency if cutoff is None else cutoff
    if cutoff > 0.5 / pitch * (1 + 1e-9):
        cutoff = 0.5 / pitch
    _, _, pad = _region(pp)
    ny, nx = pp.image_shape  # the moiré image's samples; the store holds `pad` more a side (at the plan's pitch)
    first = int(round(pad * pp.pitch / tp.dx))  # the dense sample of the image's first
    reach = int(FILTER_REACH / tp.dx)  # the region's pad holds it
    if (ny * pp.pitch / pitch) % 1 > 1e-6:
        raise ValueError(f"{fn}: pitch {pitch:.4g} m does not divide the region ({ny * pp.pitch:.4g} m)")
    ny, nx = (int(round(n * pp.pitch / pitch)) for n in (ny, nx))
    block = max(1, MOIRE_BLOCK // step)  # moiré samples a side of a block
    side = block * step + 2 * reach
    _memory.require_memory(fn, MOIRE_ARRAYS * 8.0 * side * side, f"a {side}x{side} block of the moiré pass")
    out = np.zeros((ny, nx))
    for r0 in range(0, ny, block):
        for c0 in range(0, nx, block):
            r1, c1 = min(r0 + block, ny), min(c0 + block, nx)
            # The block's dense samples with `reach` of the panel around them.
            d_r0, d_c0 = first + r0 * step - reach, first + c0 * step - reach
            rows = (d_r0, first + (r1 - 1) * step + 1 + reach)
            cols = (d_c0, first + (c1 - 1) * step + 1 + reach)
            work = blended(group, tp, rows, cols)
            # The moiré filter of the local eye-frame frequency: its value at the block's centre and its change
            # with the position across the block, to first order (a space-variant filter, as render_panel applies
            # it to each component at each point).
            v = pp.center[0] + ((r0 + r1 - 1) / 2 - ny // 2) * pitch
            u = pp.center[1] + ((c0 + c1 - 1) / 2 - nx // 2) * pitch
            fy = np.fft.fftfreq(work.shape[0], tp.dx)
            fx = np.fft.rfftfreq(work.shape[1], tp.dx)
            grid = np.stack(np.broadcast_arrays(fx[None, :], fy[:, None]), axis=-1)
            spectrum = np.fft.rfft2(work)

            def filtered(weight):
                return np.fft.irfft2(spectrum * weight, s=work.shape)[reach::step, reach::step][: r1 - r0, : c1 - c0]

            h = FILTER_STEP
            w = [_filter(pp, grid, u + du, v + dv, cutoff) for du, dv in ((0, 0), (h, 0), (-h, 0), (0, h), (0, -h))]
            dv_out = (np.arange(r0, r1) - (r0 + r1 - 1) / 2) * pitch
            du_out = (np.arange(c0, c1) - (c0 + c1 - 1) / 2) * pitch
            low = (filtered(w[0]) + du_out[None, :] * filtered((w[1] - w[2]) / (2 * h))
                   + dv_out[:, None] * filtered((w[3] - w[4]) / (2 * h)))
            out[r0:r1, c0:c1] = low
    return (out - 1).astype(np.float32)
