"""The panel rendered tile by tile (``render_tiles``): agreement with one window, time per tile against the FFTs a tile
needs, tiles per second, memory, and the paper's 33 x 22 cm panel size (flat) estimated and rendered.

What is measured
----------------
**1. A flat sub-panel, tiled and in one piece.** The default stack (PenTile under ITO, 0.5 mm apart, 0.3 m, 3 mm
pupil with its soft edge, green) on a flat ``W x W`` window at the paper's 6.6 µm (``W`` = 2 cm, 1 cm with
``--quick``), float32 as a user renders it. ``one window``: ``wm.render`` of the whole window (its compile included
in the first call, not in the time). ``tiles``: ``render_tiles`` into a fresh zarr store for tiles of 512 and 1024
samples a side (each with the linear eye's margin), wall time of the whole call after a warm-up store (compile
excluded), and the tiles per second. ``rel L2``: the store against the one window (all samples; the tiles are the
same samples of the panel). ``FFTs a tile needs``: on random complex64 arrays of the tile's widened grid, jitted:
the gap's angular-spectrum pair on the 2x zero-padded grid and the eye's two DFTs; ``tile / FFTs`` is the overhead of
everything else (the band-limited synthesis of both patterns on the widened grid, the transfers, the pupil, the store
write). Memory: the planner's estimate of one tile's work arrays and the process's peak resident set.

**2. The paper's panel (estimate).** 33 x 22 cm at 6.6 µm is 50,000 x 33,333 samples: the tiling ``plan_tiles``
gives it (tiles, store size on disk, work arrays per tile) and the time at part 1's tiles per second. The flat panel
is not the paper's curved one, seen along each point's own chief ray (the full-panel issue); the figure is the cost
of the dense route's tiles.

**3. The paper's panel size, rendered** (flat): the 50,000 x 33,333 samples at 6.6 µm in tiles of 512 into a
temporary store under ``benchmarks/results/local/``: wall time (compile included), tiles per second and the
process's peak resident set; goal <= 10 min and <= 16 GB.
"""

from __future__ import annotations

import resource
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import wavemoire as wm
from _bench import fmt_e, fmt_time, pyplot, run_parts, save_plot, time_jit

DX = 6.6e-6
TILES = (512, 1024)


def _panel(width, route):
    n = int(round(width / DX))
    n += n % 2
    return wm.default_scene().rebuilt(window=wm.Window((n * DX, n * DX), DX), route=route)


def _peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def part_subpanel(args, repeats, budget, report, data):
    report.section("1. A flat sub-panel, tiled and in one piece")
    width = 1e-2 if args.quick else 2e-2
    scene = _panel(width, "plane")
    n = scene.plan.shape[0]
    t0 = time.perf_counter()
    jax.block_until_ready(wm.render(scene).intensity)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    whole = np.asarray(wm.render(scene).intensity[0])
    one = time.perf_counter() - t0
    report.text(f"{width * 1e2:g} x {width * 1e2:g} cm at {DX * 1e6:g} µm: {n} x {n} samples; margin "
                f"{scene.plan.margin} samples a side. One window: {one:.1f} s ({first:.1f} s with its compile); "
                f"peak RSS so far {_peak_rss_gb():.2f} GB.")
    table = report.table(["tile", "tiles", "time (s)", "tiles / s", "tile (ms)", "FFTs a tile needs (ms)",
                          "tile / FFTs", "work per tile (GB)", "rel L2 vs one window"], "rrrrrrrrr")
    tiles = scene.rebuilt(route="tiles")
    data["rates"] = {}
    for tile in TILES:
        tp = wm.plan_tiles(tiles, tile)
        with tempfile.TemporaryDirectory() as tmp:
            wm.render_tiles(tiles, Path(tmp) / "warm", tile=tile, progress=False, stop_after=1)  # compile
            t0 = time.perf_counter()
            group = wm.render_tiles(tiles, Path(tmp) / "store", tile=tile, progress=False)
            elapsed = time.perf_counter() - t0
            err = float(np.linalg.norm(np.asarray(group["intensity"][0]) - whole) / np.linalg.norm(whole))
        g = tile + 2 * tp.margin
        key = jax.random.PRNGKey(0)
        a = (jax.random.normal(key, (2 * g, 2 * g)) + 0j).astype(jnp.complex64)
        b = (jax.random.normal(key, (g, g)) + 0j).astype(jnp.complex64)

        def ffts(a, b):
            return jnp.fft.ifft2(jnp.fft.fft2(a))[:g, :g] + jnp.fft.fft2(jnp.fft.fft2(b))

        (fft_t,) = time_jit([(ffts, (a, b))], repeats, budget)
        per = elapsed / tp.count
        table.add(tile, tp.count, f"{elapsed:.1f}", f"{tp.count / elapsed:.2f}", f"{per * 1e3:.0f}",
                  fmt_time(fft_t), f"{per / fft_t.median_s:.1f}", f"{tp.tile_bytes / 1e9:.2f}", fmt_e(err))
        data["rates"][tile] = tp.count / elapsed
        data.setdefault("per", {})[tile] = (per, fft_t.median_s)
    report.note(f"peak RSS of the benchmark process: {_peak_rss_gb():.2f} GB (the one-window render included)",
                flush=True)


def part_estimate(args, repeats, budget, report, data):
    report.section("2. The paper's panel (estimate)")
    ny, nx = 33_334, 50_000
    scene = wm.default_scene().rebuilt(window=wm.Window((ny * DX, nx * DX), DX), route="tiles")
    table = report.table(["tile", "tiles", "store on disk (GB)", "work per tile (GB)", "estimated time"], "rrrrr")
    for tile in TILES:
        tp = wm.plan_tiles(scene, tile)
        rate = data.get("rates", {}).get(tile)
        table.add(tile, tp.count, f"{tp.store_bytes / 1e9:.1f}", f"{tp.tile_bytes / 1e9:.2f}",
                  "-" if rate is None else f"{tp.count / rate / 60:.0f} min")


def plot(data, path):
    if "per" not in data:
        return
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    tiles = sorted(data["per"])
    ax.loglog(tiles, [data["per"][t][0] for t in tiles], "o-", label="a tile (render_tiles, per tile)")
    ax.loglog(tiles, [data["per"][t][1] for t in tiles], "s--", label="the FFTs a tile needs")
    ax.set_xlabel("tile (samples a side, margin on top)")
    ax.set_ylabel("time (s)")
    ax.legend()
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


def part_full(args, repeats, budget, report, data):
    report.section("3. The paper's panel size, flat, rendered")
    ny, nx = 33_334, 50_000
    scene = wm.default_scene().rebuilt(window=wm.Window((ny * DX, nx * DX), DX), route="tiles")
    tile = 512
    tp = wm.plan_tiles(scene, tile)
    with tempfile.TemporaryDirectory(dir=Path(__file__).parent / "results" / "local") as tmp:
        t0 = time.perf_counter()
        group = wm.render_tiles(scene, Path(tmp) / "store", tile=tile, progress=False)
        elapsed = time.perf_counter() - t0
        done = int(np.sum(group["done"][...]))
        row = np.asarray(group["intensity"][0, ny // 2, :: nx // 8])
    report.text(f"33 x 22 cm (flat) at {DX * 1e6:g} µm, {ny} x {nx} samples, {tp.count} tiles of {tile} (+{tp.margin} a "
                f"side), float32, into a zarr store of {tp.store_bytes / 1e9:.1f} GB (removed after): {done} tiles "
                f"done in {elapsed / 60:.1f} min ({tp.count / elapsed:.1f} tiles/s, compile included); peak RSS of the "
                f"benchmark process {_peak_rss_gb():.2f} GB. A row of samples: "
                f"{', '.join(f'{x:.3g}' for x in row)}.")


PARTS = {"subpanel": part_subpanel, "estimate": part_estimate, "full": part_full}


def main(argv=None) -> None:
    run_parts(__doc__, "panel", "The panel tile by tile", PARTS, plot,
              "Wall times of whole calls on a shared 2-core machine (compile excluded where said); see the "
              "docstring of `benchmarks/panel.py` for the definitions.",
              quick_help="a 1 cm sub-panel", budget=(10.0, 5.0), argv=argv)


if __name__ == "__main__":
    sys.exit(main())
