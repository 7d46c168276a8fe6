"""Moiré visibility and ITO optimisation: the closed-form visibility against the rendered retina (error against run
time), the landscape over the ITO angle and pitch, the optimisation of the paper's ITO on it, and sweeps against a
loop.

What is measured
----------------
**1. Accuracy against time.** The reference for the closed-form lattice spectrum (``source="theory"``) is the
render: the same scene rendered and its moiré components measured on the retina (``source="retina"``, the 16
components the theory ranks highest, Hann window). Rows: the theory at bands of 2-7x the eye's cutoff (the
harmonics kept; its own convergence against 8x), and the retina measurement on windows of 1/4, 1/2 and the whole
window the planner chooses (leakage between neighbouring components falls with the window). Times: jitted calls,
compile excluded, medians (``_bench.time_jit``); the value and, for the theory, value + gradient.

**2. Landscape.** The default scene's visibility over the ITO angle (0-45°) and its pitch along x, at the optimum's
pitch along y, and over the angle alone at 0.05° steps (smoothness), by ``wavemoire.sweep``.

**3. Optimisation.** ``wavemoire.optimize`` from the paper's ITO (138 x 70 µm, 0°) over px in [40, 200] µm, py in
[30, 150] µm and the angle in [0, 45°], 8 starts, at the default band (4 f_c) and at 6 f_c (converged); then the
landscape around the optimum (9 cells a side at a quarter of the coarse step, the optimum on the centre cell), of
which it must be a minimum within one step; each optimum is evaluated with more harmonics too.

**4. Sweeps.** 32 viewing angles by ``sweep`` (one compiled, vmapped program) against a Python loop of jitted
``visibility`` calls (one compiled program called 32 times), and per evaluation.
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
    Report, fmt_e, fmt_time, output_dir, pyplot, save_plot, script_args, time_jit,
)

PARAMS = ["layers[0].pattern.pitch[0]", "layers[0].pattern.pitch[1]", "layers[0].pattern.angle"]
BOUNDS = [(40e-6, 200e-6), (30e-6, 150e-6), (0.0, np.pi / 4)]


def _timed(fns, scene, repeats, budget):
    """Median times of functions of the scene, its traced leaves as the jitted argument."""
    params, static = eqx.partition(scene, eqx.is_inexact_array)
    return time_jit([(lambda p, f=f: f(eqx.combine(p, static)), (params,)) for f in fns], repeats, budget)


def _theory_timing(scene, repeats, budget):
    return _timed([wm.visibility, eqx.filter_value_and_grad(lambda s: wm.visibility(s))], scene, repeats,
                  budget)


def part_accuracy(args, repeats, budget, report, data):
    report.section("1. The closed-form visibility against the rendered retina")
    base = wm.default_scene()
    plan = base.plan
    fc = plan.cutoff[0]
    ref = float(wm.visibility(wm.Scene(base.layers, base.gaps, base.eye, base.distance, band=8 * fc)))
    table = report.table(["method", "setting", "visibility", "rel. to reference", "time", "time with gradient"],
                         "llrrrr")
    rows = []
    for factor in (2, 3, 4, 5, 6, 7):
        scene = wm.Scene(base.layers, base.gaps, base.eye, base.distance, band=factor * fc)
        v = float(wm.visibility(scene))
        t, tg = _theory_timing(scene, repeats, budget)
        table.add("theory", f"band {factor} f_c", f"{v:.5f}", fmt_e(abs(v - ref) / ref), fmt_time(t.median_s),
                  fmt_time(tg.median_s))
        rows.append(("theory", factor, abs(v - ref) / ref, t.median_s))
    theory4 = float(wm.visibility(base))
    for fraction in (0.25, 0.5, 1.0):
        n = int(round(plan.shape[0] * fraction))
        scene = wm.Scene(base.layers, base.gaps, base.eye, base.distance,
                         window=wm.Window((n * plan.pitch, n * plan.pitch), plan.pitch))
        v = float(wm.visibility(scene, source="retina"))
        (t,) = _timed([lambda s: wm.visibility(s, source="retina")], scene, max(1, repeats // 2), budget)
        table.add("retina", f"window {n * plan.pitch * 1e3:.2f} mm ({n}²)", f"{v:.5f}",
                  fmt_e(abs(v - theory4) / theory4) + " vs theory", fmt_time(t.median_s), "")
        rows.append(("retina", n * plan.pitch, abs(v - theory4) / theory4, t.median_s))
    report.note(f"reference: the theory at band 8 f_c, V = {ref:.5f}; the retina rows are compared with the theory "
                f"at the default band (4 f_c, V = {theory4:.5f}), the band the render also keeps. The 4.7 mm "
                f"beat has fewer than 3 periods in the two smaller windows: it is faded out of the retina's measure there "
                f"(a SamplingWarning), which is most of their difference.")
    data["accuracy"] = rows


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


def _optimise(report, scene, label):
    t0 = time.perf_counter()
    design = wm.optimize(scene, PARAMS, BOUNDS, starts=8)
    total = time.perf_counter() - t0
    report.text(f"**{label}**")
    table = report.table(["start", "px0 µm", "py0 µm", "angle0 °", "px µm", "py µm", "angle °", "V", "steps",
                          "result"], "rrrrrrrrrl")
    scale = np.array([1e6, 1e6, 180 / np.pi])
    for i in range(len(design.starts["visibility"])):
        x0, x = design.starts["x0"][i] * scale, design.starts["x"][i] * scale
        table.add(i, *(f"{a:.2f}" for a in x0), *(f"{a:.2f}" for a in x), f"{design.starts['visibility'][i]:.4f}",
                  int(design.starts["steps"][i]), design.starts["result"][i], flush=False)
    # The swept landscape around the optimum: cells at a quarter of the coarse sweep's step, 9 a side, the optimum
    # on the centre cell.
    steps = [(hi - lo) / 32 for lo, hi in BOUNDS]
    axes = [np.clip(x + s * np.arange(-4, 5), lo, hi) for x, s, (lo, hi) in zip(design.value, steps, BOUNDS)]
    landscape = wm.sweep(design.scene, **dict(zip(PARAMS, axes)))
    around = landscape[3:6, 3:6, 3:6]
    ok = design.visibility_after <= around.min() * (1 + 1e-9)
    report.text(f"V {design.visibility_before:.4f} -> {design.visibility_after:.4f} ({design.improvement:.1f}x lower) "
                f"at px = {design.value[0] * 1e6:.2f} µm, py = {design.value[1] * 1e6:.2f} µm, angle = "
                f"{np.degrees(design.value[2]):.2f}° (best start {design.best}); coarse sweep "
                f"{design.seconds['sweep']:.1f} s, refinement {design.seconds['refine']:.1f} s, {total:.1f} s in all. "
                f"Landscape around it (9³ cells, steps {', '.join(f'{s * c:.2f}' for s, c in zip(steps, scale))}): "
                f"minimum {landscape.min():.4f}; the optimum is {'a' if ok else 'NOT a'} minimum within one step "
                f"(lowest neighbour {around.min():.4f}).")
    return design


def part_optimize(args, repeats, budget, report, data):
    report.section("3. Optimising the paper's ITO")
    base = wm.default_scene()
    fc = base.plan.cutoff[0]

    def banded(s, factor):
        return wm.Scene(s.layers, s.gaps, s.eye, s.distance, band=factor * fc)

    quick = _optimise(report, base, "At the default band (harmonics to 4 f_c, as the render):")
    v6 = [float(wm.visibility(banded(s, 6))) for s in (base, quick.scene)]
    report.text(f"The same two designs with harmonics to 6 f_c (converged to 0.2 %, part 1): V {v6[0]:.4f} -> "
                f"{v6[1]:.4f} ({v6[0] / v6[1]:.1f}x lower): at 4 f_c the optimiser exploits the truncation (small "
                f"pitches push the ITO's harmonics above the band).")
    design = _optimise(report, banded(base, 6), "With harmonics to 6 f_c (converged):")
    v8 = [float(wm.visibility(banded(s, 8))) for s in (base, design.scene)]
    report.text(f"Checked with harmonics to 8 f_c: V {v8[0]:.4f} -> {v8[1]:.4f} ({v8[0] / v8[1]:.1f}x lower).")
    data["optimum"] = design.value
    data["design"] = design
    data["retina"] = [np.asarray(wm.render(s).intensity[0]) for s in (banded(base, 6), design.scene)]


def part_sweep(args, repeats, budget, report, data):
    report.section("4. A sweep of 32 viewing angles against a loop")
    scene = wm.default_scene()
    theta = np.radians(np.linspace(0, 30, 32))
    wm.sweep(scene, view_angle=theta)  # compile
    t0 = time.perf_counter()
    v = wm.sweep(scene, view_angle=theta)
    t_sweep = time.perf_counter() - t0
    one = eqx.filter_jit(lambda s, a: wm.visibility(eqx.tree_at(lambda q: q.view_angle, s, a)))
    one(scene, jnp.asarray([0.0, 0.0])).block_until_ready()
    t0 = time.perf_counter()
    loop = np.array([float(one(scene, jnp.asarray([t, 0.0]))) for t in theta])
    t_loop = time.perf_counter() - t0
    report.text(f"sweep {t_sweep * 1e3:.0f} ms ({t_sweep / 32 * 1e3:.1f} ms per angle), loop of jitted calls "
                f"{t_loop * 1e3:.0f} ms: ratio {t_sweep / t_loop:.2f}; largest difference "
                f"{np.max(np.abs(v - loop) / loop):.1e} (relative).")


PARTS = {"accuracy": part_accuracy, "optimize": part_optimize, "landscape": part_landscape, "sweep": part_sweep}
# (the landscape is drawn at the optimum's pitch along y: "optimize" runs before it)


def plot(data, path):
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(15, 9))
    ax = axes[0, 0]
    for method, marker in (("theory", "o-"), ("retina", "s-")):
        rows = [r for r in data.get("accuracy", []) if r[0] == method]
        if rows:
            ax.loglog([r[3] for r in rows], [max(r[2], 1e-16) for r in rows], marker, label=method)
    ax.set_xlabel("time per evaluation (s)")
    ax.set_ylabel("relative error of V")
    ax.set_title("visibility: error against time")
    ax.legend()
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
    ap = script_args(__doc__, PARTS, "3 repeats", budget=(10.0, 3.0))
    args = ap.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    budget = args.budget or (3.0 if args.quick else 10.0)
    data: dict = {}
    report = Report(output_dir(args), "optimize_ito", "Moiré visibility and ITO optimisation",
                    plot=lambda p: plot(data, p), argv=argv)
    report.text("Times: medians, compile excluded, on a shared 2-core machine; see the docstring of "
                "`benchmarks/optimize_ito.py` for the definitions.", flush=False)
    with report:
        for i, part in enumerate(args.parts):
            report.flush(progress=f"{i} of {len(args.parts)} parts done, now {part}")
            PARTS[part](args, repeats, budget, report, data)
        report.progress = f"parts: {', '.join(args.parts)}"
    print(f"\nwrote {report.written()}")


if __name__ == "__main__":
    sys.exit(main())
