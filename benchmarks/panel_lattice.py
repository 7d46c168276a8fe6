"""The paper's curved panel by the lattice route (``render_panel``): the whole 33 x 22 cm panel's moiré in one call,
its convergence in the node spacing, and its agreement with the dense surface route on patches of the curved panel.

What is measured
----------------
**1. The whole panel** (float32, as ``render_panel`` runs in a script that leaves JAX's default).
``wavemoire/scenes/panel.toml`` as shipped (the default stack on a 330 x 220 mm
``curved_panel`` of 5 mm sag, the eye 0.3 m in front of its centre, green), ``render_panel`` with its defaults (the
moiré image at 0.1 mm, the local closed form at nodes <= 8 mm apart): wall time of the first call (compile
included, as a user runs it) and of a second one, the nodes and components, the reported errors (the splines'
interpolation error at the node cells' centres, the closed form's truncation), the worst spot, and the process's
peak resident set. Goal: <= 60 s.

**2. Node spacing.** The same panel with nodes half as far apart (``NODE_SPACING / 2``): the relative L2 change of
the image (the converged reference for the default's interpolation) beside the default's reported interpolation
error, and the time.

**3. The command line**: the whole ``wavemoire render`` process on the panel scene, in
float64 as the command line computes (parts 1, 2 and 4 run in float32, JAX's default in a script).

**4. Lattice route against the dense surface route.** ``panel_patch`` cuts each layer's surface to a region of the
curved panel (with the reach of the eye's point spread, of the gaps' light and of the moiré filter around it),
expressed in the tangent frame at its centre, and renders it by the surface route (analytic facet spectra) as the
eye sees it along the region's chief ray, at 11.8 µm with every harmonic the pitch carries for two layers
(``band_limit``). ``render_panel`` is run at the same band and ``rtol`` 1e-3 (``Scene.band``: the closed
form's harmonics tapered as the dense render's), on a 20 µm grid over the region's UV, interpolated to the UV each
dense sample sees. ``rel L2``: the two moiré images over the region, each relative to its own mean over the region
(the dense patch ends past the region, so its mean differs). ``band's share``: the relative L2 change of the
lattice route's image when the band is lifted (what the dense render's pitch cannot hold).
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

import numpy as np

import wavemoire as wm
from _bench import fmt_e, pyplot, run_parts, save_plot
from wavemoire.moire import panel as panel_module

SCENE = Path(wm.__file__).parent / "scenes" / "panel.toml"
DX = 11.8e-6  # the surface route's time grows as the samples times the harmonics: at 6.6 µm, 16 min for 2 mm
RTOL = 1e-3  # the lattice route's closed form tightened, so that its own truncation does not weigh in
PATCHES = ((0.0, 0.0, 2e-3), (0.05, 0.12, 1e-3))  # (v, u, size) of the regions, m
QUICK_PATCHES = ((0.0, 0.0, 0.5e-3),)


def _peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def part_panel(args, repeats, budget, report, data):
    report.section("1. The whole panel")
    scene = wm.load_scene(SCENE)
    if args.quick:
        scene = scene.rebuilt(window=wm.Window((0.06, 0.1), 2e-4, center=(0.05, 0.1)))
    t0 = time.perf_counter()
    result = wm.render_panel(scene, progress=False)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    wm.render_panel(scene, progress=False)
    second = time.perf_counter() - t0
    w = result.worst
    report.text(f"{result.image.shape[0]} x {result.image.shape[1]} samples at {result.pitch * 1e3:.3g} mm; "
                f"{result.visibility.shape[0]} x {result.visibility.shape[1]} nodes; {len(result.components)} "
                f"moiré components. Wall time {first:.1f} s with its compile, {second:.1f} s again. Errors: "
                f"interpolation {fmt_e(result.interpolation_error)}, closed-form truncation "
                f"{fmt_e(result.closed_form_error)}. Worst spot: local visibility {w['visibility']:.3g} "
                f"± {w['error']:.2g} at UV ({w['uv'][0] * 1e3:.4g}, {w['uv'][1] * 1e3:.4g}) mm, "
                f"{np.degrees(w['view_angle'][0]):.3g}° off its normal; visibility {result.visibility.min():.3g} to "
                f"{result.visibility.max():.3g} (mean {result.visibility.mean():.3g}). Peak RSS "
                f"{_peak_rss_gb():.2f} GB.")
    report.text("Stages: " + "; ".join(result.computed) + ".")
    data["panel"] = result


def part_cli(args, repeats, budget, report, data):
    report.section("3. The command line")
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        command = [sys.executable, "-c", "import sys; from wavemoire.app.cli import main; sys.exit(main(sys.argv[1:]))",
                   "render", str(SCENE), "--out", str(Path(tmp) / "out")]
        t0 = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        elapsed = time.perf_counter() - t0
    lines = [line for line in done.stdout.splitlines() if line.startswith(("worst spot", "errors"))]
    report.text(f"`wavemoire render wavemoire/scenes/panel.toml --out DIR` (float64, as the command line runs): "
                f"{elapsed:.1f} s for the whole process (Python and JAX start, the plan, the render, the figures and "
                f"the files). It printed: " + " ".join(lines))


def part_nodes(args, repeats, budget, report, data):
    report.section("2. Node spacing")
    scene = wm.load_scene(SCENE)
    if args.quick:
        scene = scene.rebuilt(window=wm.Window((0.06, 0.1), 2e-4, center=(0.05, 0.1)))
    base = data.get("panel") or wm.render_panel(scene, progress=False)
    table = report.table(["node spacing (mm)", "nodes", "time (s)", "reported interpolation error",
                          "image rel L2 vs the finest"], "rrrrr")
    spacing = panel_module.NODE_SPACING
    t0 = time.perf_counter()
    fine = wm.render_panel(scene, spacing=spacing / 2, progress=False)
    t_fine = time.perf_counter() - t0
    err = float(np.linalg.norm(base.image - fine.image) / np.linalg.norm(fine.image))
    table.add(f"{spacing * 1e3:g}", "x".join(map(str, base.visibility.shape)), f"{base.seconds:.1f}",
              fmt_e(base.interpolation_error), fmt_e(err))
    table.add(f"{spacing * 1e3 / 2:g}", "x".join(map(str, fine.visibility.shape)), f"{t_fine:.1f}",
              fmt_e(fine.interpolation_error), "(reference)")


def patch_agreement(scene, center, size, dx=DX):
    """``(rel L2 of the two moiré images over the region, band's share, dense seconds, lattice seconds, images)``."""
    from scipy.interpolate import RegularGridInterpolator

    t0 = time.perf_counter()
    patch, uv, inner = wm.panel_patch(scene, center, (size, size), dx)
    ret = wm.render(patch)
    one = 1 + np.asarray(ret.moire(), float)[inner]
    dense = one / one.mean() - 1
    t_dense = time.perf_counter() - t0
    sub = uv[inner]
    lo, hi = sub.reshape(-1, 2).min(0), sub.reshape(-1, 2).max(0)
    box, mid = hi - lo + 4 * 20e-6, (hi + lo) / 2
    region = wm.Window((box[1], box[0]), 20e-6, center=(mid[1], mid[0]))
    t0 = time.perf_counter()
    banded = wm.render_panel(scene.rebuilt(window=region, band=patch.band, rtol=RTOL), progress=False)
    t_lattice = time.perf_counter() - t0
    full = wm.render_panel(scene.rebuilt(window=region, rtol=RTOL), progress=False)
    share = float(np.linalg.norm(banded.image - full.image) / np.linalg.norm(full.image))
    f = RegularGridInterpolator(banded.coordinates(), banded.image.astype(float))
    one = 1 + f(np.stack([sub[..., 1], sub[..., 0]], axis=-1))
    lattice = one / one.mean() - 1
    err = float(np.linalg.norm(dense - lattice) / np.linalg.norm(lattice))
    return err, share, t_dense, t_lattice, (dense, lattice, patch, sub)


def part_patches(args, repeats, budget, report, data):
    report.section("4. Lattice route against the dense surface route")
    scene = wm.load_scene(SCENE)
    table = report.table(["region centre (v, u) (mm)", "size (mm)", "view angle θ (°)", "dense samples",
                          "band (c/mm)", "dense (s)", "lattice (s)", "rel L2", "band's share"], "lrrrrrrrr")
    data["patches"] = []
    for k, (v, u, size) in enumerate(QUICK_PATCHES if args.quick else PATCHES):
        err, share, t_dense, t_lattice, (dense, lattice, patch, uv) = patch_agreement(scene, (v, u), size)
        table.add(f"({v * 1e3:g}, {u * 1e3:g})", f"{size * 1e3:g}", f"{np.degrees(patch.view_angle[0]):.3g}",
                  f"{patch.plan.shape[0]} x {patch.plan.shape[1]}", f"{patch.band / 1e3:.3g}", f"{t_dense:.0f}",
                  f"{t_lattice:.1f}", fmt_e(err), fmt_e(share))
        data["patches"].append(((v, u, size), dense, lattice))
    report.note(f"peak RSS of the benchmark process: {_peak_rss_gb():.2f} GB", flush=True)


def plot(data, path):
    plt = pyplot()
    patches = data.get("patches", [])
    panel = data.get("panel")
    rows = 1 + len(patches)
    fig, axes = plt.subplots(rows, 2, figsize=(10, 3.6 * rows), squeeze=False)
    if panel is not None:
        v, u = panel.coordinates()
        ext = [u[0] * 1e3, u[-1] * 1e3, v[0] * 1e3, v[-1] * 1e3]
        lim = float(np.percentile(np.abs(panel.image), 99.5)) * 100
        im = axes[0, 0].imshow(panel.image * 100, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim)
        fig.colorbar(im, ax=axes[0, 0], label="moiré (%)")
        axes[0, 0].set_title("the panel's moiré (lattice route)", fontsize=9)
        nu, nv = panel.node_uv[0, :, 0] * 1e3, panel.node_uv[:, 0, 1] * 1e3
        im = axes[0, 1].pcolormesh(nu, nv, panel.visibility, shading="gouraud", cmap="magma")
        fig.colorbar(im, ax=axes[0, 1], label="local visibility")
        axes[0, 1].set_aspect("equal")
        axes[0, 1].set_title("local visibility", fontsize=9)
    for r, ((v, u, size), dense, lattice) in enumerate(patches, start=1):
        lim = float(np.abs(lattice).max()) * 100
        for c, (img, name) in enumerate(((dense, "dense (surface route)"), (lattice, "lattice route"))):
            im = axes[r, c].imshow(img * 100, origin="lower", cmap="RdBu_r", vmin=-lim, vmax=lim)
            fig.colorbar(im, ax=axes[r, c], label="moiré (%)")
            axes[r, c].set_title(f"{name}: {size * 1e3:g} mm at ({v * 1e3:g}, {u * 1e3:g}) mm", fontsize=9)
    fig.tight_layout()
    save_plot(fig, path, dpi=90)


PARTS = {"panel": part_panel, "nodes": part_nodes, "cli": part_cli, "patches": part_patches}


def main(argv=None) -> None:
    run_parts(__doc__, "panel_lattice", "The curved panel by the lattice route", PARTS, plot,
              "Wall times of whole calls on a shared 2-core machine; see the docstring of "
              "`benchmarks/panel_lattice.py` for the definitions.",
              quick_help="a 6 x 10 cm region and one 1 mm patch", budget=(10.0, 5.0), argv=argv)


if __name__ == "__main__":
    sys.exit(main())
