"""Error against run time at the pipeline level: the closed-form moiré and the render, against converged float64
references.

What is measured
----------------
**1. The closed form** (``visibility``, ``moire_peaks``) on three scenes: the default stack (PenTile OLED under the
paper's ITO), two line gratings 3° apart, and the default stack seen at 15°. Rows: the scene's tolerance ``rtol``
(the harmonics kept follow it) from 0.1 to 1e-3; the reference is the same closed form at ``rtol = 1e-4`` (its
convergence against the brute force at 10 f_c is a test, ``tests/test_convergence.py``). Columns: V, its estimated
error (``visibility(..., error=True)``), the actual error, the largest relative error of the five strongest
components' contrasts, the time of one evaluation and of the value with its gradient (jitted, compile excluded,
medians, alternated with the baseline). The baseline in the same run: the dense evaluation the library used before
(every order combination to a fixed band of 4 f_c, one zero-padded FFT over the order axes;
``benchmarks/_dense_moire.py``), and its error at 4 and 6 f_c.

**2. The render** (default stack): the plane route over the band (2-6 f_c) on the grid of a reference render at
8 f_c (its pitch, half the planner's window: the retina image's relative L2 error against it), over the band at the
planner's pitch for it (the planner's window), and over the window (1/2 and 2x the planner's); the lattice route
(the default: the plane waves the closed form selects, synthesised on the planner's window) over ``rtol``; for
every row the largest
relative error of the five strongest moiré contrasts measured on the retina (Hann window) and of the visibility
measured on it (``source="retina"``), both against the converged closed form (``rtol = 1e-4``). Partial coherence: the default stack with K = 4, 16, 64 random-phase realizations, the retina's
relative L2 error against K = 256.

The Pareto table lists, per scene and quantity, the settings no other setting beats in both error and time.
"""

from __future__ import annotations

import math
import sys

import jax

jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import _dense_moire  # noqa: E402
import wavemoire as wm  # noqa: E402
from _bench import fmt_e, fmt_time, pyplot, rel_l2, run_parts, save_plot, time_jit  # noqa: E402

RTOLS = (1e-1, 3e-2, 1e-2, 3e-3, 1e-3)
REFERENCE_RTOL = 1e-4


def _scenes():
    base = wm.default_scene()
    eye = base.eye
    lines = wm.Scene([wm.Layer(wm.Lines(100e-6, angle=math.radians(3), duty=0.3), wm.Amplitude(0.5)),
                      wm.Layer(wm.Lines(104e-6, duty=0.4), emitter=True)], 0.5e-3, eye, 0.3)
    tilted = wm.Scene(base.layers, base.gaps, eye, base.distance, view_angle=(math.radians(15), 0.0))
    return {"default stack": base, "two gratings at 3°": lines, "default stack at 15°": tilted}


def _with(scene, **changes):
    return scene.rebuilt(**changes)


def _timed(fns, scene, repeats, budget):
    params, static = eqx.partition(scene, eqx.is_inexact_array)
    return time_jit([(lambda p, f=f: f(eqx.combine(p, static)), (params,)) for f in fns], repeats, budget)


def _components(scene, reference_peaks):
    """Largest relative error of the reference's strongest contrasts, matched by frequency (up to ±)."""
    peaks = wm.moire_peaks(scene, count=12)
    worst = 0.0
    for ref in reference_peaks:
        f = np.array(ref.frequency)
        match = [p for p in peaks if min(np.hypot(*(np.array(p.frequency) - f)),
                                         np.hypot(*(np.array(p.frequency) + f))) < 1e-6 * np.hypot(*f) + 1.0]
        worst = max(worst, abs(match[0].contrast - ref.contrast) / ref.contrast if match else 1.0)
    return worst


def part_closed_form(args, repeats, budget, report, data):
    report.section("1. The closed form: error against time")
    table = report.table(["scene", "method", "V", "estimated error", "actual error", "components (5)", "time",
                          "with gradient"], "llrrrrrr")
    rows = []
    for name, scene in _scenes().items():
        reference = _with(scene, rtol=REFERENCE_RTOL)
        v_ref = float(wm.visibility(reference))
        peaks_ref = wm.moire_peaks(reference, count=5)
        fc = float(scene.plan.cutoff[0])
        dense = lambda s, band=4 * fc: _dense_moire.visibility(s, band)  # noqa: E731
        for rtol in RTOLS:
            s = _with(scene, rtol=rtol)
            v, e = (float(x) for x in wm.visibility(s, error=True))
            t, tg, t4 = _timed([wm.visibility, eqx.filter_value_and_grad(lambda q: wm.visibility(q)), dense], s,
                               repeats, budget)
            comp = _components(s, peaks_ref)
            table.add(name, f"rtol {rtol:g}" + (" (default)" if rtol == 1e-2 else ""), f"{v:.5f}", fmt_e(e / v_ref),
                      fmt_e(abs(v - v_ref) / v_ref), fmt_e(comp), fmt_time(t.median_s), fmt_time(tg.median_s))
            rows.append(dict(scene=name, method=f"rtol {rtol:g}", rtol=rtol, error=abs(v - v_ref) / v_ref,
                             estimate=e / v_ref, components=comp, time=t.median_s, grad=tg.median_s,
                             dense4=t4.median_s))
        for factor in (4, 6):
            (t,) = _timed([lambda q, b=factor * fc: _dense_moire.visibility(q, b)], scene, repeats, budget)
            v = float(_dense_moire.visibility(scene, factor * fc))
            table.add(name, f"dense, band {factor} f_c (before)", f"{v:.5f}", "", fmt_e(abs(v - v_ref) / v_ref), "",
                      fmt_time(t.median_s), "")
            rows.append(dict(scene=name, method=f"dense {factor} f_c", rtol=None, error=abs(v - v_ref) / v_ref,
                             estimate=None, components=None, time=t.median_s, grad=None, dense4=None))
        report.note(f"{name}: reference V = {v_ref:.6f} (rtol {REFERENCE_RTOL:g})")
    speed = report.table(["scene", "default (rtol 1e-2) / dense 4 f_c, same run", "gradient / value"], "lrr")
    for name in _scenes():
        r = next(r for r in rows if r["scene"] == name and r["rtol"] == 1e-2)
        speed.add(name, f"{r['time'] / r['dense4']:.2f}", f"{r['grad'] / r['time']:.2f}")
    data["closed_form"] = rows


def _retina_error(a, b):
    return rel_l2(np.asarray(a.intensity[0]), np.asarray(b.intensity[0]))


def part_render(args, repeats, budget, report, data):
    report.section("2. The render: error against time")
    import warnings

    base = wm.default_scene()
    fc = float(base.plan.cutoff[0])
    converged = float(wm.visibility(_with(base, rtol=REFERENCE_RTOL)))
    peaks = wm.moire_peaks(_with(base, rtol=REFERENCE_RTOL), count=5)
    fine_pitch = 1.0 / (2 * 8 * fc + fc)
    size = base.plan.window
    grid = wm.Window((size[0] / 2, size[1] / 2), fine_pitch)  # half the planner's window: 1.5k² samples
    ref = wm.render(_with(base, window=grid, band=8 * fc))
    table = report.table(["setting", "samples", "retina L2 vs 8 f_c", "contrasts (5) vs converged",
                          "V (retina) vs converged", "time"], "lrrrrr")
    rows = []

    def row(label, scene, compare_image):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", wm.SamplingWarning)
            (t,) = _timed([lambda s: wm.render(s).intensity], scene, max(1, repeats // 2), budget)
            retina = wm.render(scene)
            v = float(wm.visibility(scene, source="retina"))
        worst = max(abs(float(wm.moire_contrast(retina, jnp.asarray(p.frequency))) - p.contrast) / p.contrast
                    for p in peaks)
        image = _retina_error(retina, ref) if compare_image else None
        table.add(label, f"{scene.plan.shape[0]}x{scene.plan.shape[1]}", fmt_e(image), fmt_e(worst),
                  fmt_e(abs(v - converged) / converged), fmt_time(t.median_s))
        rows.append(dict(setting=label, image=image, components=worst, visibility=abs(v - converged) / converged,
                         time=t.median_s))

    for factor in (2, 3, 4, 6):
        row(f"band {factor} f_c, reference grid", _with(base, window=grid, band=factor * fc), True)
    plane = _with(base, route="plane")
    for factor in (3, 4, 6):
        row(f"plane route, band {factor} f_c, its own pitch" + (" (the former default)" if factor == 4 else ""),
            _with(base, band=factor * fc), False)
    for scale in (0.5, 2.0):
        w = wm.Window((size[0] * scale, size[1] * scale), plane.plan.dx)
        row(f"plane route, window x{scale:g}, band 4 f_c", _with(base, window=w), False)
    for rtol in (3e-2, 1e-2, 3e-3):
        row(f"lattice route, rtol {rtol:g}" + (" (default)" if rtol == 1e-2 else ""), _with(base, rtol=rtol), False)
    timing = {r["setting"]: r["time"] for r in rows}
    lattice = timing["lattice route, rtol 0.01 (default)"]
    former = timing["plane route, band 4 f_c, its own pitch (the former default)"]
    report.note(f"the default render (lattice route, converged to rtol 1e-2) takes {lattice / former:.2f}x the former "
                f"default (plane route at 4 f_c) in this run")
    data["render_ratio"] = lattice / former
    report.note(f"image reference: band 8 f_c at {fine_pitch * 1e6:.2f} µm on half the planner's window; contrasts and V "
                f"against the converged closed form (V = {converged:.5f})")
    # Partial coherence: the average over K realizations against K = 256 (same window).
    small = wm.Window((size[0] / 2, size[1] / 2), base.plan.dx)
    partial = {k: _with(base, window=small, coherence="partial", realizations=k) for k in (4, 16, 64, 256)}
    key = jax.random.PRNGKey(0)
    ref_k = wm.render(partial[256], key=key)
    ktable = report.table(["realizations K", "retina L2 vs K = 256", "time"], "rrr")
    for k in (4, 16, 64):
        (t,) = _timed([lambda s: wm.render(s, key=key).intensity], partial[k], 1, budget)
        err = _retina_error(wm.render(partial[k], key=jax.random.PRNGKey(1)), ref_k)
        ktable.add(k, fmt_e(err), fmt_time(t.median_s))
        rows.append(dict(setting=f"partial K = {k}", image=err, components=None, visibility=None, time=t.median_s))
    data["render"] = rows


def _pareto(points):
    """Indices of the points no other point beats in both error and time."""
    out = []
    for i, (e, t) in enumerate(points):
        if not any((e2 <= e and t2 <= t) and (e2 < e or t2 < t) for j, (e2, t2) in enumerate(points) if j != i):
            out.append(i)
    return out


def part_pareto(args, repeats, budget, report, data):
    report.section("3. Pareto front (error against time)")
    table = report.table(["scene / quantity", "setting", "error", "time"], "llrr")
    for name in _scenes():
        rows = [r for r in data.get("closed_form", []) if r["scene"] == name]
        for i in _pareto([(r["error"], r["time"]) for r in rows]):
            table.add(f"{name}: V (closed form)", rows[i]["method"], fmt_e(rows[i]["error"]),
                      fmt_time(rows[i]["time"]))
    rows = [r for r in data.get("render", []) if r["visibility"] is not None]
    for i in _pareto([(r["components"], r["time"]) for r in rows]):
        table.add("default stack: contrasts (render)", rows[i]["setting"], fmt_e(rows[i]["components"]),
                  fmt_time(rows[i]["time"]))


PARTS = {"closed_form": part_closed_form, "render": part_render, "pareto": part_pareto}


def plot(data, path):
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    ax = axes[0]
    for k, name in enumerate(_scenes()):
        rows = [r for r in data.get("closed_form", []) if r["scene"] == name and r["rtol"] is not None]
        if rows:
            ax.loglog([r["time"] for r in rows], [max(r["error"], 1e-12) for r in rows], "o-", color=f"C{k}",
                      label=f"{name}: actual")
            ax.loglog([r["time"] for r in rows], [max(r["estimate"], 1e-12) for r in rows], "x:", color=f"C{k}",
                      label=f"{name}: estimated")
            d = [r for r in rows if r["rtol"] == 1e-2][0]
            ax.annotate("default", (d["time"], max(d["error"], 1e-12)), fontsize=8)
        dense = [r for r in data.get("closed_form", []) if r["scene"] == name and r["rtol"] is None]
        if dense:
            ax.loglog([r["time"] for r in dense], [r["error"] for r in dense], "s", color=f"C{k}", mfc="none")
    ax.set_xlabel("time per evaluation (s)")
    ax.set_ylabel("relative error of V")
    ax.set_title("closed form (squares: the dense 4 / 6 f_c baseline)")
    ax.legend(fontsize=7)
    ax = axes[1]
    rows = [r for r in data.get("render", []) if r["components"] is not None]
    if rows:
        ax.loglog([r["time"] for r in rows], [max(r["components"], 1e-12) for r in rows], "o")
        for r in rows:
            ax.annotate(r["setting"], (r["time"], max(r["components"], 1e-12)), fontsize=6)
    ax.set_xlabel("time per render (s)")
    ax.set_ylabel("largest relative error of the 5 strongest contrasts")
    ax.set_title("render of the default stack vs the converged closed form")
    fig.tight_layout()
    save_plot(fig, path, dpi=90)


def main(argv=None) -> None:
    run_parts(__doc__, "accuracy", "Error against run time at the pipeline level", PARTS, plot,
              "Times: medians, compile excluded, on a shared 2-core machine; definitions in the docstring of "
              "`benchmarks/accuracy.py`.",
              quick_help="3 repeats", budget=(10.0, 3.0), argv=argv)


if __name__ == "__main__":
    sys.exit(main())
