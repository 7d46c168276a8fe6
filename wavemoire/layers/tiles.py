"""Tiles: a flat panel rendered window by window into an on-disk store, resumable, spread over processes.

A panel too large for one grid (the paper's 33 x 22 cm at 6.6 µm is 50,000 x 33,333 samples) is cut into tiles of
``tile`` samples a side. Each tile is a plane-route window at its own centre, rendered with the margin of the linear
eye (``plan.margin``: the reach of the eye's point spread and of the gaps' light) and cropped, so the tiles are the
same samples as one window over the whole panel (overlap-save; ``tests/test_tiles.py``). Every tile runs through one
compiled program: the tile's centre is a traced argument.

The retinal intensity of the lit channels goes to a zarr array ``intensity`` ``(channels, ny, nx)`` (float32, one
chunk a tile), in the retina's orientation (sample ``(i, j)`` of the panel's window as :func:`~wavemoire.render`
lays it out: inverted). A tile's flag in ``done`` is set only after its chunk is written, so an interrupted run
resumes at the first tile not done and the finished store is the same bytes as an uninterrupted run's. The store's
attributes hold the scene's digest (:meth:`~wavemoire.Scene.digest`) and the tiling: a store made for another scene
or tiling is refused, not resumed into. With several processes (``jax.distributed``) each renders the tiles
``i ≡ process_index (mod process_count)`` into the same store; within a process, consecutive tiles go to its local
devices in turn, dispatched together.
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
from .planner import DEFAULT_TILE, complex_itemsize
from .render import _channel
from .scene import Scene, Window

__all__ = ["TilePlan", "plan_tiles", "render_tiles"]

STORE_VERSION = 1


@dataclass(frozen=True)
class TilePlan:
    """How a panel is tiled (all SI; front-plane metres).

    Attributes:
        shape: the panel's samples ``(ny, nx)``; ``dx`` its pitch; ``center`` its centre ``(y, x)``.
        tile: samples a side of each tile ``(ty, tx)``; ``counts`` tiles per axis (the last row and column may
            reach past the panel: only their inner part is kept).
        channels: indices of the scene's wavelengths stored (the lit ones; the others are left out).
        margin: samples each tile is widened by a side (the linear eye).
        tile_bytes: the planner's estimate of one tile's work arrays; ``store_bytes`` of the stored intensity.
        digest: the scene's digest (the store's identity).
        upright: the samples laid out upright (row ``i`` at ``center + (i - ny//2) dx``: a curved panel's front-layer
            UV, :mod:`wavemoire.moire.panel_tiles`) instead of inverted as the retina sees them.
        overlap: samples each tile keeps past its core a side, to be blended with its neighbours' (a curved panel's
            tiles, each with its own geometry); the store then holds each tile whole: ``intensity`` ``(C, tiles
            down, tiles across, ty + 2 overlap, tx + 2 overlap)``.
    """

    shape: tuple[int, int]
    dx: float
    center: tuple[float, float]
    tile: tuple[int, int]
    counts: tuple[int, int]
    channels: tuple[int, ...]
    margin: int
    tile_bytes: float
    store_bytes: float
    digest: str
    upright: bool = False
    overlap: int = 0

    @property
    def count(self) -> int:
        return self.counts[0] * self.counts[1]

    def tile_center(self, index: int) -> tuple[float, float]:
        """Front-plane centre ``(y, x)`` of tile ``index`` (row-major): the point its centre sample sees. The retina
        is inverted, so panel sample ``j`` sees ``c - (j - n//2) dx`` and the tile starting at sample ``r t``
        is centred at ``c - (r t + t//2 - n//2) dx`` (``+`` where the store is ``upright``)."""
        r, q = divmod(index, self.counts[1])
        (ny, nx), (ty, tx) = self.shape, self.tile
        sign = 1.0 if self.upright else -1.0
        return (self.center[0] + sign * (r * ty + ty // 2 - ny // 2) * self.dx,
                self.center[1] + sign * (q * tx + tx // 2 - nx // 2) * self.dx)

    def slot(self, index: int) -> tuple[slice, slice]:
        """The panel samples ``(rows, columns)`` tile ``index`` fills (the tile's own samples from 0)."""
        r, q = divmod(index, self.counts[1])
        (ny, nx), (ty, tx) = self.shape, self.tile
        return slice(r * ty, min((r + 1) * ty, ny)), slice(q * tx, min((q + 1) * tx, nx))

    def attrs(self) -> dict:
        """The store's identity: what a resumed run must match."""
        return {"version": STORE_VERSION, "digest": self.digest, "shape": list(self.shape), "tile": list(self.tile),
                "dx": self.dx, "center": list(self.center), "channels": list(self.channels),
                **({"upright": True} if self.upright else {}), **({"overlap": self.overlap} if self.overlap else {})}

    def __str__(self) -> str:
        return (f"{self.shape[0]} x {self.shape[1]} samples at {self.dx * 1e6:.3g} um "
                f"({self.shape[0] * self.dx * 1e3:.4g} x {self.shape[1] * self.dx * 1e3:.4g} mm) in "
                f"{self.counts[0]} x {self.counts[1]} tiles of {self.tile[0]} x {self.tile[1]} (+{self.margin} a "
                f"side); {len(self.channels)} channel(s) stored, {_memory._gb(self.store_bytes)} GB on disk; "
                f"{_memory._gb(self.tile_bytes)} GB of work arrays per tile")


def _tile_scene(fn, scene: Scene, tile) -> Scene:
    """The scene of one tile: the panel's scene on a ``tile`` window at the panel's centre, with the panel's band."""
    plan = scene.plan
    if plan.panel is not None:
        raise ValueError(f"{fn}: scene: a curved panel's tiles are each seen along their own chief ray: call "
                         f"render_panel_tiles(scene, out)")
    if plan.route not in ("tiles", "plane"):
        raise ValueError(f"{fn}: scene: tiles are plane-route windows of a flat stack (this scene's route is "
                         f"{plan.route!r}); build it with route='tiles' (or 'plane') and a Window")
    if plan.periodic:
        raise ValueError(f"{fn}: scene: a periodic window repeats itself; tiles are for a panel (periodic=False)")
    if plan.margin == 0:
        raise ValueError(f"{fn}: scene: its eye is circular on a window (a sharp pupil, eye.pupil_edge=0, or no "
                         f"pupil), so tiles would not be the same samples as the whole panel; give the eye a soft "
                         f"pupil edge")
    window = Window((tile[0] * plan.dx, tile[1] * plan.dx), plan.dx, center=plan.center)
    return scene.rebuilt(window=window, band=plan.band, route="plane")


def plan_tiles(scene: Scene, tile: int | tuple[int, int] | None = None) -> TilePlan:
    """Plan the tiles of a tiles-route (or plane-route) ``scene`` (its ``Window`` is the panel): refused before any
    work where a tile's work arrays do not fit in memory (``_memory``), or the stack cannot be tiled exactly."""
    return _plan("render_tiles", scene, tile)[0]


def _plan(fn, scene, tile) -> tuple[TilePlan, Scene]:
    """``(tiling, the scene of one tile)``: the tile's scene is planned once, for both."""
    _checks.scene(fn, scene)
    plan = scene.plan
    ny, nx = plan.shape
    if tile is None:
        tile = (min(ny, DEFAULT_TILE), min(nx, DEFAULT_TILE))
    elif isinstance(tile, int) and not isinstance(tile, bool):
        tile = (tile, tile)
    ty, tx = _checks.shape2(fn, tile, name="tile")
    if ty % 2 or tx % 2:
        raise ValueError(f"{fn}: tile must be even samples a side (a centred grid); got {tile!r}")
    tiled = _tile_scene(fn, scene, (min(ty, ny + ny % 2), min(tx, nx + nx % 2)))
    tp = tiled.plan
    lit = tuple(i for i, e in enumerate(plan.emitters) if e)
    item = np.dtype(np.float32).itemsize
    return TilePlan(shape=(ny, nx), dx=plan.dx, center=tuple(plan.center), tile=tp.shape,
                    counts=(math.ceil(ny / tp.shape[0]), math.ceil(nx / tp.shape[1])), channels=lit,
                    margin=tp.margin, tile_bytes=_memory.render_bytes(tp.shape, len(tp.layers),
                                                                      complex_itemsize(scene), tp.route, tp.margin),
                    store_bytes=float(len(lit)) * ny * nx * item, digest=scene.digest()), tiled


@eqx.filter_jit
def _tile_intensity(scene, plan, channels, center):
    """The stored channels of one tile ``(C, ty, tx)``: the plane route at the traced ``center``."""
    key = jax.random.PRNGKey(0)
    return jnp.stack([_channel(scene, plan, i, key, center)[0] for i in channels])


def _open_store(fn, out, tp: TilePlan, resume: bool):
    """The zarr group at ``out``, created for ``tp`` or reopened when it was made for the same scene and tiling."""
    import zarr

    attrs = tp.attrs()
    if os.path.exists(out):
        try:
            group = zarr.open_group(out, mode="r+")
            theirs = dict(group.attrs.get("wavemoire_tiles", {}))
        except Exception as err:  # not a store this module made
            raise ValueError(f"{fn}: out: {out!r} exists and is not a tiled render's store ({err}); choose another "
                             f"path") from None
        if theirs != attrs:
            differs = sorted(k for k in set(attrs) | set(theirs) if attrs.get(k) != theirs.get(k))
            raise ValueError(f"{fn}: out: the store at {out!r} was made for a different "
                             f"{'scene' if 'digest' in differs else 'tiling'} ({', '.join(differs)} differ); it is "
                             f"not resumed into: remove it or choose another path")
        if not resume:
            raise ValueError(f"{fn}: out: {out!r} holds a store of this render; pass resume=True to finish it")
        return group
    parent = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(parent):
        raise ValueError(f"{fn}: out: the folder {parent!r} does not exist")
    _memory.require_disk(fn, tp.store_bytes, parent, f"the store ({len(tp.channels)} channel(s) of {tp.shape[0]} x "
                         f"{tp.shape[1]} float32)")
    group = zarr.open_group(out, mode="w-")
    if tp.overlap:  # each tile whole, with the overlaps its neighbours blend into
        whole = tuple(t + 2 * tp.overlap for t in tp.tile)
        group.create_array("intensity", shape=(len(tp.channels),) + tp.counts + whole,
                           chunks=(len(tp.channels), 1, 1) + whole, dtype="float32", fill_value=0.0)
    else:
        group.create_array("intensity", shape=(len(tp.channels),) + tp.shape, chunks=(1,) + tp.tile,
                           dtype="float32", fill_value=0.0)
    if tp.upright:  # a curved panel's tiles: each tile's local mean (its flat stack's), per channel
        group.create_array("mean", shape=(len(tp.channels),) + tp.counts, chunks=(len(tp.channels), 1, 1),
                           dtype="float64", fill_value=0.0)
    group.create_array("done", shape=tp.counts, chunks=(1, 1), dtype="bool", fill_value=False)
    group.attrs["wavemoire_tiles"] = attrs
    return group


def render_tiles(scene: Scene, out: str | os.PathLike, *, tile: int | tuple[int, int] | None = None,
                 resume: bool = True, progress: bool = True, stop_after: int | None = None):
    """Render a flat panel tile by tile into a zarr store at ``out`` (module docstring); returns the store's zarr
    group (``group["intensity"]``, ``group["done"]``).

    Args:
        scene: a :class:`~wavemoire.Scene` with ``route="tiles"`` (or ``"plane"``) whose ``Window`` (size, pitch,
            centre) is the panel; its eye needs a soft pupil edge (the linear eye).
        out: the store's path (a folder). An existing store of the same scene and tiling is resumed (tiles done are
            skipped); one of another scene or tiling is refused.
        tile: samples a side of a tile (even; default up to :data:`DEFAULT_TILE`).
        resume: finish an existing store of this render (default); ``False`` refuses one.
        progress: a progress bar with the time left (tqdm).
        stop_after: render at most this many tiles in this call (then return: a checkpoint, e.g. to spread a long
            run over sessions).
    """
    fn = "render_tiles"
    tp, tiled = _plan(fn, scene, tile)
    rd = np.asarray(scene.distance).dtype

    def dispatch(index, device, on):
        return _tile_intensity(on, tiled.plan, tp.channels, jax.device_put(jnp.asarray(tp.tile_center(index), rd),
                                                                          device))

    return write_tiles(fn, tp, out, tiled, dispatch, resume=resume, progress=progress, stop_after=stop_after)


def write_tiles(fn: str, tp: TilePlan, out, scene, dispatch, *, resume: bool, progress: bool,
                stop_after: int | None):
    """The tiles of ``tp`` not yet done into the store at ``out`` (made or resumed, :func:`_open_store`), this
    process's share of them (``i ≡ process_index (mod process_count)``), each local device in turn:
    ``dispatch(index, device, scene_on_device)`` starts a tile's ``(C, ty, tx)`` intensity (asynchronously; with
    its ``(C,)`` local mean as a pair where the store keeps one); the tiles are written in order, each flagged done
    after its chunk. Returns the store's zarr group."""
    if stop_after is not None:
        stop_after = _checks.positive_int(fn, "stop_after", stop_after, lo=0)
    rank, size = jax.process_index(), jax.process_count()
    if size > 1:  # one process makes (or checks) the store, then the others open it
        from jax.experimental import multihost_utils

        if rank == 0:
            _open_store(fn, os.fspath(out), tp, resume)
        multihost_utils.sync_global_devices(f"wavemoire.{fn}: store ready")
    group = _open_store(fn, os.fspath(out), tp, resume=True if size > 1 else resume)
    intensity, done = group["intensity"], group["done"]
    flags = np.asarray(done[...]).ravel()
    todo = [i for i in range(tp.count) if i % size == rank and not flags[i]]
    if stop_after is not None:
        todo = todo[:stop_after]
    bar = None
    if progress and todo:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc=f"{fn}: tiles", unit="tile")
    devices = jax.local_devices()
    scenes = [jax.device_put(scene, device) for device in devices]  # one copy of the scene per local device
    try:
        for start in range(0, len(todo), len(devices)):
            batch = todo[start:start + len(devices)]
            # Dispatch one tile to each local device (asynchronous), then write them in order.
            results = [dispatch(i, device, on) for i, on, device in zip(batch, scenes, devices)]
            for i, values in zip(batch, results):
                if isinstance(values, tuple):
                    values, means = values
                    group["mean"][(slice(None),) + divmod(i, tp.counts[1])] = np.asarray(means, np.float64)
                if tp.overlap:
                    intensity[(slice(None),) + divmod(i, tp.counts[1])] = np.asarray(values, np.float32)
                else:
                    rows, cols = tp.slot(i)
                    block = np.asarray(values, np.float32)[:, : rows.stop - rows.start, : cols.stop - cols.start]
                    intensity[:, rows, cols] = block
                done[divmod(i, tp.counts[1])] = True  # after the chunk: a tile flagged done is on disk
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    if size > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(f"wavemoire.{fn}: tiles written")
    return group
