"""The dense route of the curved panel (``render_panel_tiles``): tiles at the paper's pixel scale, each seen along its
own chief ray, against the lattice route (``render_panel``) on 2 x 2 cm sub-panels and on the whole panel.

What is measured
----------------
**1. 2 x 2 cm sub-panels** of ``wavemoire/scenes/panel.toml`` (the default stack on a 330 x 220 mm ``curved_panel``
of 5 mm sag, the eye 0.3 m in front of its centre, green), float32 as a script runs, at the centre, the middle of
the long edge, the middle of the short edge and the corner. ``dense``: ``render_panel_tiles`` with its defaults
(6.25 µm, tiles of 512 with their margin and the seams' overlap, the region widened by the moiré filter's reach) into
a fresh store, then ``panel_tiles_moire`` (the moiré image at 0.1 mm); wall time of both, compile included (the
tile program compiles once per process: the first region carries it). ``tiles/s``: tiles over the rendering's
time. ``FFTs``: the time of the FFTs one tile needs (the gap's pair and the eye's pair on the tile's grid, complex64,
jitted) times the tiles: ``dense / FFTs`` is the cost of everything else (the two layers' band-limited synthesis, the
local mean, the store). ``lattice``: ``render_panel`` at the band the dense pitch carries and ``rtol`` 1e-3, the
same 0.1 mm samples. ``rel L2``: the two moiré images over the region, each minus its own mean. Goal (the issue's):
<= 2e-2.

**2. The whole panel** (``--parts full``; 52,800 x 35,200 samples at 6.25 µm plus the moiré filter's reach around it):
``render_panel_tiles`` into a store under ``benchmarks/results/local/`` (resumed if a previous run was stopped), then
``panel_tiles_moire`` at 0.1 mm and ``render_panel`` at the same band; wall time of each stage, tiles per second, the
store's size and the process's peak resident set; the two images compared on every fifth sample (0.5 mm): relative
L2 over the whole panel and over its part 10 mm or more inside the edges. Goals: <= 10 min, <= 16 GB, rel L2 <= 5e-2.
"""

from __future__ import annotations

import resource
import shutil
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import wavemoire as wm
from _bench import LOCAL, fmt_e, pyplot, run_parts, save_plot
from wavemoire.moire import panel_tiles as pt

SCENE = Path(wm.__file__).parent / "scenes" / "panel.toml"
REGIONS = ((0.0, 0.0), (0.0, 0.15), (0.09, 0.0), (0.09, 0.15))  # (v, u) of the 2 x 2 cm sub-panels, m
QUICK_REGIONS = ((0.09, 0.15),)
SIZE = 0.02
RTOL = 1e-3


def _peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def _rel(a, b) -> float:
    a, b = a - a.mean(), b - b.mean()
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _fft_seconds(shape, repeats: int = 3) -> float:
    """The FFTs one tile needs: the gap's forward and inverse, the eye's forward and inverse (complex64)."""
    x = jnp.asarray(np.random.default_rng(0).standard_normal(shape) + 0j, jnp.complex64)
    f = jax.jit(lambda a: jnp.fft.ifft2(jnp.fft.fft2(jnp.fft.ifft2(jnp.fft.fft2(a) * 1.0001)) * 0.9999))
    f(x).block_until_ready()
    t0 = time.perf_counter()
    for _ in range(repeats):
        f(x).block_until_ready()
    return (time.perf_counter() - t0) / repeats


def _compare(scene, store, report=None):
    """``(dense image, lattice image, plan, seconds: render, moiré, lattice)``."""
    plan = pt.plan_panel_tiles(scene)
    shutil.rmtree(store, ignore_errors=True)
    t0 = time.perf_counter()
    group = pt.render_panel_tiles(scene, store, progress=report is not None)
    t_render = time.perf_counter() - t0
    t0 = time.perf_counter()
    dense = pt.panel_tiles_moire(scene, group)
    t_moire = time.perf_counter() - t0
    t0 = time.perf_counter()
    lattice = wm.render_panel(scene.rebuilt(band=plan.band, rtol=RTOL), progress=False)
    t_lattice = time.perf_counter() - t0
    return dense, lattice.image, plan, (t_render, t_moire, t_lattice)


def part_regions(args, repeats, budget, report, data):
    report.section("1. 2 x 2 cm sub-panels")
    scene = wm.load_scene(SCENE)
    table = report.table(["region centre (v, u) (mm)", "θ max (°)", "dense samples", "tiles", "band (c/mm)",
                          "dense (s)", "tiles/s", "dense / FFTs", "moiré pass (s)", "lattice (s)", "rel L2"],
                         "lrrrrrrrrrr")
    data["regions"] = []
    store = LOCAL / "panel_dense_region.zarr"
    for v, u in QUICK_REGIONS if args.quick else REGIONS:
        region = scene.rebuilt(window=wm.Window((SIZE, SIZE), 1e-4, center=(v, u)))
        dense, lattice, plan, (t_render, t_moire, t_lattice) = _compare(region, store)
        tp = plan.tiles
        work = tuple(t + 2 * (tp.margin + tp.overlap) for t in tp.tile)
        ffts = _fft_seconds(work) * tp.count
        err = _rel(dense.astype(float), lattice.astype(float))
        table.add(f"({v * 1e3:g}, {u * 1e3:g})", f"{np.degrees(plan.theta_max):.3g}",
                  f"{tp.shape[0]} x {tp.shape[1]}", f"{tp.counts[0]} x {tp.counts[1]}", f"{plan.band / 1e3:.3g}",
                  f"{t_render:.1f}", f"{tp.count / t_render:.2f}", f"{t_render / ffts:.1f}", f"{t_moire:.1f}",
                  f"{t_lattice:.1f}", fmt_e(err))
        data["regions"].append(((v, u), dense, lattice, err))
    shutil.rmtree(store, ignore_errors=True)
    report.note(f"peak RSS of the benchmark process: {_peak_rss_gb():.2f} GB", flush=True)


def part_full(args, repeats, budget, report, data):
    report.section("2. The whole panel")
    scene = wm.load_scene(SCENE)
    plan = pt.plan_panel_tiles(scene)
    tp = plan.tiles
    store = LOCAL / "panel_dense_full.zarr"
    report.text(f"Tiling: {tp}; " + "; ".join(plan.computed) + ".")
    t0 = time.perf_counter()
    group = pt.render_panel_tiles(scene, store)
    t_render = time.perf_counter() - t0
    t0 = time.perf_counter()
    dense = pt.panel_tiles_moire(scene, group)
    t_moire = time.perf_counter() - t0
    t0 = time.perf_counter()
    lattice = wm.render_panel(scene.rebuilt(band=plan.band, rtol=RTOL), progress=False).image
    t_lattice = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in store.rglob("*") if f.is_file())
    a, b = dense[::5, ::5].astype(float), lattice[::5, ::5].astype(float)
    inner = (slice(20, -20), slice(20, -20))  # 10 mm at 0.5 mm
    report.text(f"Dense route: {t_render / 60:.1f} min for {tp.count} tiles ({tp.count / t_render:.2f} tiles/s; "
                f"in this call: a resumed store counts only the tiles it rendered), moiré pass {t_moire / 60:.1f} "
                f"min, store {size / 1e9:.1f} GB on disk, peak RSS {_peak_rss_gb():.2f} GB. Lattice route at the "
                f"same band: {t_lattice:.0f} s. Agreement at 0.5 mm: rel L2 {fmt_e(_rel(a, b))} over the whole "
                f"panel, {fmt_e(_rel(a[inner], b[inner]))} 10 mm or more inside its edges.")
    data["full"] = (dense, lattice)


def plot(data, path):
    plt = pyplot()
    rows = data.get("regions", [])
    if not rows and "full" not in data:
        return
    n = len(rows) + (1 if "full" in data else 0)
    fig, axes = plt.subplots(n, 3, figsize=(11, 3.2 * n), squeeze=False)
    for ax, ((v, u), dense, lattice, err) in zip(axes, rows):
        lim = float(np.percentile(np.abs(lattice), 99.5)) * 100
        ext = [(u - SIZE / 2) * 1e3, (u + SIZE / 2) * 1e3, (v - SIZE / 2) * 1e3, (v + SIZE / 2) * 1e3]
        for a, img, title in ((ax[0], dense, "dense route (tiles)"), (ax[1], lattice, "lattice route"),
                              (ax[2], dense - dense.mean() - lattice + lattice.mean(), f"difference (rel L2 "
                                                                                       f"{err:.2g})")):
            a.imshow(img * 100, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim)
            a.set_title(f"({v * 1e3:g}, {u * 1e3:g}) mm: {title}", fontsize=8)
            a.set_xlabel("u (mm)")
            a.set_ylabel("v (mm)")
    if "full" in data:
        dense, lattice = data["full"]
        ax = axes[-1]
        lim = float(np.percentile(np.abs(lattice), 99.5)) * 100
        for a, img, title in ((ax[0], dense, "whole panel, dense"), (ax[1], lattice, "whole panel, lattice"),
                              (ax[2], dense - lattice, "difference")):
            a.imshow(img[::5, ::5] * 100, origin="lower", cmap="RdBu_r", vmin=-lim, vmax=lim)
            a.set_title(title, fontsize=8)
    fig.tight_layout()
    save_plot(fig, path)


if __name__ == "__main__":
    run_parts(__doc__, "panel_dense", "The curved panel's dense route against its lattice route",
              {"regions": part_regions, "full": part_full}, plot,
              "The moiré images of the dense route (tiles at 6.25 µm along their chief rays) and the lattice route "
              "(the local closed form, phases traced through the surfaces) of `wavemoire/scenes/panel.toml`.",
              quick_help="one sub-panel (the corner)", budget=None, repeats=False)
