"""ITO optimisation on the converged closed form: the landscape over the ITO angle and pitch, the optimisation of
the paper's ITO on it against a dense sweep of the same box, and sweeps against a loop.

What is measured
----------------
**1. Optimisation.** ``wavemoire.optimize`` from the paper's ITO (138 x 70 µm, 0°) over px in [40, 200] µm, py in
[30, 150] µm and the angle in [0, 45°], 8 starts, at the library's default (harmonics chosen by what reaches the
eye, ``rtol = 1e-2``); the optimum re-evaluated at ``rtol = 1e-4``; its optimality residual, active bounds and why
it stopped; the lowest cell of a dense 16³ sweep of the same box (cell centres), which the optimum must not exceed.

**2. Landscape.** The default scene's visibility over the ITO angle (0-45°) and its pitch along x, at the optimum's
pitch along y, and over the angle alone at 0.05° steps (smoothness), by ``wavemoire.sweep``.

**3. Sweeps.** 32 viewing angles by ``sweep`` (one compiled, vmapped program) against a Python loop of jitted
``visibility`` calls (one compiled program called 32 times), and per evaluation; the same sweep with 1, 2, 4, 8
evaluations at once and with the chunk vmapped whole (32), which sets ``sweep.CPU_BATCH``.

The closed form's error against time is ``benchmarks/accuracy.py``.
"""

from __future__ import annotations

import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import wavemoire as wm  # noqa: E402
from _bench import (  # noqa: E402
    fmt_e, pyplot, run_parts, save_plot,
)

PARAMS = ["layers[0].pattern.pitch[0]", "layers[0].pattern.pitch[1]", "layers[0].pattern.angle"]
BOUNDS = [(40e-6, 200e-6), (30e-6, 150e-6), (0.0, np.pi / 4)]


def part_landscape(args, repeats, budget, report, data):
    report.section("2. The landscape over the ITO angle and pitch")
    scene = wm.default_scene()
    angles = np.radians(np.linspace(0.0, 45.0, 46))
    pxs = np.linspace(40e-6, 200e-6, 41)
    py = data.get("optimum", [None, 30.1e-6])[1]
    scene_py = eqx.tree_at(lambda s: s.layers[0].pattern.pitch, scene, jnp.asarray([138e-6, py]))
    t0 = time.perf_counter()
    land = wm.sweep(scene_py, **{"layers[0].pattern.pitch[0]": pxs, "layers[0].pattern.angle": angles})
    t_land = time.perf_counter() - t0
    fine = np.radians(np.arange(0.0, 45.0001, 0.05))
    t0 = time.perf_counter()
    line = wm.sweep(scene, **{"layers[0].pattern.angle": fine})
    t_line = time.perf_counter() - t0
    second = np.abs(np.diff(line, 2))
    report.text(f"px x angle landscape at py = {py * 1e6:.1f} µm: {land.size} evaluations in {t_land:.1f} s "
                f"({t_land / land.size * 1e3:.1f} ms each), V from {land.min():.4f} to {land.max():.3f}; angle alone "
                f"(138 x 70 µm) at 0.05° steps: {fine.size} evaluations in {t_line:.1f} s, V from {line.min():.3f} "
                f"to {line.max():.3f}, largest second difference {second.max():.2e} (smooth: "
                f"{second.max() / np.ptp(line):.2e} of the range).")
    data["landscape"] = (pxs, angles, land, py)
    data["line"] = (fine, line)


def part_optimize(args, repeats, budget, report, data):
    report.section("1. Optimising the paper's ITO")
    base = wm.default_scene()
    t0 = time.perf_counter()
    design = wm.optimize(base, PARAMS, BOUNDS, starts=8)
    total = time.perf_counter() - t0
    table = report.table(["start", "px0 µm", "py0 µm", "angle0 °", "px µm", "py µm", "angle °", "V", "BFGS steps",
                          "BFGS result", "optimality", "polish"], "rrrrrrrrrlrl")
    scale = np.array([1e6, 1e6, 180 / np.pi])
    for i in range(len(design.starts["visibility"])):
        x0, x = design.starts["x0"][i] * scale, design.starts["x"][i] * scale
        table.add(i, *(f"{a:.2f}" for a in x0), *(f"{a:.2f}" for a in x), f"{design.starts['visibility'][i]:.4f}",
                  int(design.starts["steps"][i]), design.starts["result"][i],
                  fmt_e(design.starts["optimality"][i]), design.starts["stopped"][i], flush=False)
    tight = [s.reselected(rtol=1e-4) for s in (base, design.scene)]  # the same plan (window), 100x tighter
    v_tight = [float(wm.visibility(s)) for s in tight]
    n = 16
    axes = [lo + (np.arange(n) + 0.5) / n * (hi - lo) for lo, hi in BOUNDS]
    t1 = time.perf_counter()
    dense = wm.sweep(base, **dict(zip(PARAMS, axes)))
    t_dense = time.perf_counter() - t1
    cell = np.unravel_index(np.argmin(dense), dense.shape)
    active = ", ".join(f"{p} at its {side} bound" for p, side in design.active) or "none"
    report.text(f"V {design.visibility_before:.4f} -> {design.visibility_after:.4f} ({design.improvement:.1f}x lower) "
                f"at px = {design.value[0] * 1e6:.2f} µm, py = {design.value[1] * 1e6:.2f} µm, angle = "
                f"{np.degrees(design.value[2]):.2f}° (best start {design.best}); optimality residual "
                f"{design.optimality:.1e} ({design.stopped}); active bounds: {active}. Coarse sweep "
                f"{design.seconds['sweep']:.1f} s, BFGS {design.seconds['refine']:.1f} s, polish "
                f"{design.seconds['polish']:.1f} s, {total:.1f} s in all.")
    report.text(f"Re-evaluated at rtol 1e-4: V {v_tight[0]:.4f} -> {v_tight[1]:.4f} (the optimum's value "
                f"{abs(v_tight[1] - design.visibility_after) / v_tight[1]:.1e} from the reported one). Dense 16³ sweep "
                f"of the box ({dense.size} cells, {t_dense:.1f} s): lowest cell {dense.min():.4f} at px = "
                f"{axes[0][cell[0]] * 1e6:.1f} µm, py = {axes[1][cell[1]] * 1e6:.1f} µm, angle = "
                f"{np.degrees(axes[2][cell[2]]):.2f}°: the optimum is "
                f"{'at or below' if design.visibility_after <= dense.min() else 'ABOVE'} it.")
    data["optimum"] = design.value
    data["design"] = design
    data["retina"] = [np.asarray(wm.render(s).intensity[0]) for s in (base, design.scene)]


def part_sweep(args, repeats, budget, report, data):
    report.section("4. A sweep of 32 viewing angles against a loop")
    scene = wm.default_scene()
    theta = np.radians(np.linspace(0, 30, 32))
    wm.sweep(scene, view_angle=theta)  # compile
    t0 = time.perf_counter()
    v = wm.sweep(scene, view_angle=theta)
    t_sweep = time.perf_counter() - t0
    # The loop evaluates the same function: the scene as the sweep prepares it (one selection for the 32 angles).
    from wavemoire.optimizer.paths import parse_path
    from wavemoire.optimizer.sweep import widen

    angles = np.stack([theta, np.zeros_like(theta)], axis=-1)
    same = widen(scene, [(parse_path("sweep", scene, "view_angle"), angles)])
    one = eqx.filter_jit(lambda s, a: wm.visibility(eqx.tree_at(lambda q: q.view_angle, s, a)))
    one(same, jnp.asarray([0.0, 0.0])).block_until_ready()
    t0 = time.perf_counter()
    loop = np.array([float(one(same, jnp.asarray([t, 0.0]))) for t in theta])
    t_loop = time.perf_counter() - t0
    report.text(f"sweep {t_sweep * 1e3:.0f} ms ({t_sweep / 32 * 1e3:.1f} ms per angle), loop of jitted calls "
                f"{t_loop * 1e3:.0f} ms: ratio {t_sweep / t_loop:.2f}; largest difference "
                f"{np.max(np.abs(v - loop) / loop):.1e} (relative).")
    # How many evaluations a CPU should run at once (sweep.CPU_BATCH): the same sweep mapped b at a time (b = 32: the
    # chunk vmapped whole) and the loop, each compiled once, then timed in alternation; medians.
    from wavemoire.optimizer import sweep as sweep_module

    default, sizes = sweep_module.CPU_BATCH, (1, 2, 4, 8, 32)
    times = {"loop": []}
    try:
        for b in sizes:
            sweep_module.CPU_BATCH = b
            wm.sweep(scene, view_angle=theta)  # compile
        for _ in range(max(3, repeats)):
            for b in sizes:
                sweep_module.CPU_BATCH = b
                t0 = time.perf_counter()
                wm.sweep(scene, view_angle=theta)
                times.setdefault(b, []).append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            [float(one(same, jnp.asarray([t, 0.0]))) for t in theta]
            times["loop"].append(time.perf_counter() - t0)
    finally:
        sweep_module.CPU_BATCH = default
    t_loop = float(np.median(times["loop"]))
    report.text(f"The same sweep by how many evaluations run at once, timed in alternation with the loop "
                f"({len(times['loop'])} calls each, medians; the loop {t_loop * 1e3:.0f} ms):")
    table = report.table(["evaluations at once", "sweep (ms)", "per angle (ms)", "/ loop of jitted calls"], "rrrr")
    for b in sizes:
        t = float(np.median(times[b]))
        label = f"{b} (CPU_BATCH, the default)" if b == default else (f"{b} (vmapped whole)" if b == 32 else str(b))
        table.add(label, f"{t * 1e3:.0f}", f"{t / 32 * 1e3:.2f}", f"{t / t_loop:.2f}")


PARTS = {"optimize": part_optimize, "landscape": part_landscape, "sweep": part_sweep}
# (the landscape is drawn at the optimum's pitch along y: "optimize" runs before it)


def plot(data, path):
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 9))
    axes[0, 0].set_axis_off()
    if "landscape" in data:
        pxs, angles, land, py = data["landscape"]
        ax = axes[0, 1]
        mesh = ax.pcolormesh(np.degrees(angles), pxs * 1e6, np.log10(land), shading="nearest")
        fig.colorbar(mesh, ax=ax, label="log10 V")
        if "design" in data:
            tr = data["design"].trajectory
            ax.plot(np.degrees(tr[:, 2]), tr[:, 0] * 1e6, "r.-", label="best start (py moves too)")
            ax.legend(fontsize=8)
        ax.set_xlabel("ITO angle (°)")
        ax.set_ylabel("ITO px (µm)")
        ax.set_title(f"visibility at py = {py * 1e6:.1f} µm")
    if "line" in data:
        fine, line = data["line"]
        ax = axes[0, 2]
        ax.semilogy(np.degrees(fine), line)
        ax.set_xlabel("ITO angle (°), 0.05° steps")
        ax.set_ylabel("V")
        ax.set_title("138 x 70 µm ITO: V over its angle")
    if "design" in data:
        d = data["design"]
        ax = axes[1, 0]
        ax.bar(range(len(d.starts["visibility"])), d.starts["visibility"],
               color=["C2" if r == "successful" else "C3" for r in d.starts["result"]])
        ax.axhline(d.visibility_before, color="k", ls="--", label="before")
        ax.set_yscale("log")
        ax.set_xlabel("start")
        ax.set_ylabel("V after refinement")
        ax.set_title("starts (green: successful)")
        ax.legend()
    for ax, img, title in zip(axes[1, 1:], data.get("retina", []), ("retina before", "retina after")):
        ax.imshow(img[::-1, ::-1], cmap="gray")
        ax.set_title(title)
        ax.set_axis_off()
    fig.tight_layout()
    save_plot(fig, path, dpi=90)


def main(argv=None) -> None:
    run_parts(__doc__, "optimize_ito", "ITO optimisation on the converged closed form", PARTS, plot,
              "Times: medians, compile excluded, on a shared 2-core machine; see the docstring of "
              "`benchmarks/optimize_ito.py` for the definitions.",
              quick_help="3 repeats", budget=(10.0, 3.0), argv=argv)


if __name__ == "__main__":
    sys.exit(main())
