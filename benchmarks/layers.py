"""Layered moiré scenes: the render of the default scene against the FFTs it needs, its memory, and coherent /
partial (K = 4, 16, 64) renders and the geometric model (``render(model="geometric")``, formerly
``coherence="incoherent"``), with the partial average's error against it.

What is measured
----------------
**1. The default scene on the plane route** (``wm.default_scene().rebuilt(route="plane")``: the paper's OLED under
ITO at 0.3 m, the window the planner chooses for the plane route; the default lattice route is measured in
``accuracy.py``). ``render``: one call of ``eqx.filter_jit(lambda s: wm.render(s).intensity)`` (compile
excluded, warm-up, ``block_until_ready``) with every scene leaf traced. ``FFTs``: the transforms that render cannot
avoid, on random arrays of the same sizes, jitted: the gap's angular-spectrum pair on the 2x zero-padded grid
(``fft2`` + ``ifft2`` of ``2N x 2N``) and the eye's two centred DFTs (two ``fft2`` of ``N x N``). ``render / FFTs``
is the overhead of everything else (the band-limited synthesis of both patterns, the transfer functions, the
pupil). Also: the rasterization of each layer alone, the plan (host-side, at ``Scene`` construction), XLA's buffer
plan (temp + arguments + outputs) against the planner's estimate, and the first (compiling) call.

**2. Coherence.** One scene rendered coherent, partial with K = 4, 16, 64 realizations, and by the geometric model
(``render(model="geometric")``: the intensity product blurred by the eye's incoherent PSF, what
``coherence="incoherent"`` rendered before the incoherent wave model existed); time of each (``render / coherent``) and
the partial average's relative L2 error against the geometric image, the mean over ``seeds`` keys (the coherent image
is compared in shape, each image over its mean: the random-phase model puts only the fraction of the light the pupil
collects from a source radiating over the grid's whole angular band on the retina, the coherent one all of it). Two
scenes: ``zero gap`` (an amplitude grating directly on an emitting grating: the geometric image is then the exact
incoherent one, so the error is the average's own statistics: independent realizations would fall like
``1/sqrt(K)``, the render's rank-1 phase design falls faster) and ``0.5 mm gap``
(the default OLED + ITO stack on a 1.2 mm window: the geometric model leaves out the light cone's diffraction at
the ITO's edges, so the error falls to that floor; ``benchmarks/models.py`` measures the average
against the exact incoherent closed form instead). The fitted slope of
``log error`` against ``log K`` is reported (``-0.5`` for ``1/sqrt(K)``).

**3. Windows: a tile against a window twice as large.** The default stack on the plane route, non-periodic windows
of width ``W`` (dx = 8 µm, one band for both) and ``2W`` on the same axis; ``rel L2`` of the small window's retina
(its inner half, and all of it) against the same samples of the large one. ``render``: the library with its default
soft pupil edge (0.2 mm), whose plane route renders a non-periodic window with the margin of the linear eye
(``plan.margin``), and with a sharp pupil (``pupil_edge=0``: no margin, the eye circular on the window). The other
rows take the library's front-plane field ``M`` of both windows and image it in plain numpy, ``|IFFT(FFT(M) P)|²``
in focus with ``P`` the pupil of radius ``R = D/2`` at the pupil plane (``r = λ L |f|``): sharp, or with an edge of
width ``s``, on the window (circular) or on a 2x zero-padded grid (linear); the large window always padded. Two
edge profiles: ``erfc((r - R) / (√2 s)) / 2`` ("erfc in r") and the library's ``erfc((r² - R²) / (2√2 R s)) / 2``
("erfc in r²"). The first is a cone at ``r = 0``, which gives the point spread ``r⁻³`` tails once ``s`` nears
``R``; the second is smooth everywhere.

**4. The pupil edge and the visibility.** The default scene's visibility (lattice route, the closed form with its
estimated error) for ``pupil_edge`` = 0 (the sharp disc; the closed form spreads its edge over the pupil pixel of the
19 mm window), 0.05, 0.1, 0.2 (the default) and 0.4 mm, and the first call's time (selection and compile included).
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
    fmt_e, fmt_mib, fmt_spread, fmt_time, pyplot, rel_l2, run_parts, save_plot, time_jit,
)

KS = (4, 16, 64)


def intensity_of(scene, key=None, model="wave"):
    return wm.render(scene, key=key, model=model).intensity


def part_default(args, repeats, budget, report, data):
    report.section("1. The default scene against the FFTs it needs")
    t0 = time.perf_counter()
    scene = wm.default_scene().rebuilt(route="plane")
    plan_s = time.perf_counter() - t0
    plan = scene.plan
    ny, nx = plan.shape
    report.text(f"Plan ({plan_s * 1e3:.0f} ms on the host, at `Scene` construction):", "", "```", str(plan), "```")
    params, static = eqx.partition(scene, eqx.is_inexact_array)

    def render_fn(p):
        return intensity_of(eqx.combine(p, static))

    key = jax.random.PRNGKey(0)
    a = jax.random.normal(key, (2 * ny, 2 * nx)) + 0j
    b = jax.random.normal(key, (ny, nx)) + 0j

    def ffts(a, b):
        pair = jnp.fft.ifft2(jnp.fft.fft2(a))
        return pair[:ny, :nx] + jnp.fft.fft2(jnp.fft.fft2(b))

    ito, oled = scene.layers

    def raster(p, which):
        s = eqx.combine(p, static)
        return s.layers[which].pattern.rasterize(plan.shape, plan.dx, band=plan.band)

    t0 = time.perf_counter()
    jax.block_until_ready(jax.jit(render_fn)(params))
    first = time.perf_counter() - t0
    timings = time_jit([(render_fn, (params,)), (ffts, (a, b)), (lambda p: raster(p, 0), (params,)),
                        (lambda p: raster(p, 1), (params,))], repeats, budget)
    render_t, fft_t, ito_t, oled_t = timings
    table = report.table(["call", "time", "spread", "x", "/ FFTs", "XLA peak MiB"], "lrrrrr")
    for name, t in (("render (default scene, plane route)", render_t), ("FFTs it needs", fft_t), ("rasterize ITO", ito_t),
                    ("rasterize OLED", oled_t)):
        table.add(name, fmt_time(t), fmt_spread(t), t.repeats, f"{t.median_s / fft_t.median_s:.2f}",
                  fmt_mib(t.peak_bytes))
    estimate = 16.0 * ny * nx * (14 + 3 * len(plan.layers))
    report.note(f"grid {ny} x {nx}; the first render call (compile included) took {first:.1f} s; the planner's "
                f"memory estimate {estimate / 2**20:.0f} MiB against XLA's plan {fmt_mib(render_t.peak_bytes)} MiB",
                flush=True)
    data["default"] = {"render": render_t.median_s, "ffts": fft_t.median_s}


def coherence_scenes():
    zero = [wm.Layer(wm.Lines(60e-6), wm.Amplitude(0.3)), wm.Layer(wm.Lines(64e-6, angle=0.05), emitter=True)]
    stack = [wm.Layer(wm.ITOMesh(), wm.ThinFilm(50e-9, 1.9)), wm.Layer(wm.PenTile(), emitter=True)]
    eye = wm.Eye(3e-3, 0.3)
    window = wm.Window((1.2e-3, 1.2e-3), 8e-6)
    return {"zero gap": (zero, 0.0, window, eye), "0.5 mm gap": (stack, 0.5e-3, window, eye)}


def part_coherence(args, repeats, budget, report, data):
    report.section("2. Coherent, partial (K realizations) and the geometric model (formerly coherence='incoherent')")
    seeds = 2 if args.quick else 4
    table = report.table(["scene", "coherence", "time", "/ coherent", "rel L2 vs geometric (mean over seeds)",
                          "spread over seeds"], "llrrrr")
    data["coherence"] = {}
    for name, (layers, gap, window, eye) in coherence_scenes().items():
        scenes = {"coherent": wm.Scene(layers, gap, eye, 0.3, window=window),
                  "geometric": wm.Scene(layers, gap, eye, 0.3, window=window)}
        for k in KS:
            scenes[f"partial K={k}"] = wm.Scene(layers, gap, eye, 0.3, window=window, coherence="partial",
                                                realizations=k)
        fns = []
        for label, s in scenes.items():
            p, st = eqx.partition(s, eqx.is_inexact_array)
            model = "geometric" if label == "geometric" else "wave"
            fns.append((lambda p, key, st=st, model=model: intensity_of(eqx.combine(p, st), key, model),
                        (p, jax.random.PRNGKey(1))))
        timings, outs = time_jit(fns, repeats, budget, outputs=True)
        ref = outs[1]
        errors = {}
        for (label, s), t, out in zip(scenes.items(), timings, outs):
            err = spread = None
            if label.startswith("partial"):
                fn, (p, _) = fns[list(scenes).index(label)]
                errs = [float(np.linalg.norm(np.asarray(fn(p, jax.random.PRNGKey(10 + i))) - ref) / np.linalg.norm(ref))
                        for i in range(seeds)]
                err, spread = float(np.mean(errs)), (max(errs) - min(errs)) / float(np.mean(errs))
                errors[int(label.split("=")[1])] = err
            elif label == "coherent":  # a different image: compared in shape (each over its mean)
                err = float(np.linalg.norm(out / out.mean() - ref / ref.mean()) / np.linalg.norm(ref / ref.mean()))
            table.add(name, label, fmt_time(t), f"{t.median_s / timings[0].median_s:.2f}", fmt_e(err),
                      "" if spread is None else f"{spread:.2f}")
        ks = np.array(sorted(errors))
        slope = float(np.polyfit(np.log(ks), np.log([errors[k] for k in ks]), 1)[0])
        report.note(f"{name}: partial error vs K slope {slope:.3f} (independent realizations: -0.5); errors "
                    + ", ".join(f"K={k}: {errors[k]:.3e}" for k in ks), flush=True)
        data["coherence"][name] = errors


WINDOWS = (1.024e-3, 1.536e-3, 2.048e-3)


def _inner(a):
    n = a.shape[-1]
    return a[..., n // 4: n - n // 4, n // 4: n - n // 4]


def _numpy_eye(m, dx, radius, ll, edge, pad, squared):
    """``|IFFT(FFT(M) P)|²`` cropped to the window; ``M`` zero-padded ``pad`` times; ``P`` of radius ``radius`` at the
    pupil plane (``r = ll |f|``), its edge profile in ``r²`` when ``squared``."""
    from scipy.special import erfc

    n = m.shape[-1]
    size = n * pad
    o = (size - n) // 2
    field = np.zeros((size, size), complex)
    field[o:o + n, o:o + n] = m
    f = np.fft.fftfreq(size, dx)
    r = ll * np.hypot(f[:, None], f[None, :])
    if edge == 0:
        pupil = (r <= radius).astype(float)
    elif squared:
        pupil = 0.5 * erfc((r**2 - radius**2) / (2 * radius * np.sqrt(2) * edge))
    else:
        pupil = 0.5 * erfc((r - radius) / (np.sqrt(2) * edge))
    return (np.abs(np.fft.ifft2(np.fft.fft2(field) * pupil)) ** 2)[o:o + n, o:o + n]


EDGES = (0.05e-3, 0.1e-3, 0.2e-3, 0.4e-3)


def _with_edge(scene, edge, **changes):
    eye = scene.eye
    return scene.rebuilt(eye=wm.Eye(eye.pupil_diameter, eye.focus_distance, eye.eye_length, pupil_edge=edge),
                         **changes)


def part_windows(args, repeats, budget, report, data):
    from wavemoire.layers import render as render_module

    report.section("3. Windows: a tile against a window twice as large")
    base = wm.default_scene()
    lit = next(i for i, e in enumerate(base.plan.emitters) if e)  # the channel the stack lights (green)
    dx = 8e-6
    table = report.table(["W (mm)", "N", "eye", "pupil edge", "rel L2, inner half vs 2W", "rel L2, window vs 2W"],
                         "rrllrr")
    widths = WINDOWS[:1] if args.quick else WINDOWS
    fronts = {}
    for edge in (base.eye.pupil_edge, 0.0):
        for w in widths:
            small = _with_edge(base, edge, window=wm.Window((w, w), dx), route="plane")
            large = _with_edge(base, edge, window=wm.Window((2 * w, 2 * w), dx), route="plane",
                               band=small.plan.band)
            n, big = small.plan.shape[0], large.plan.shape[0]
            o = (big - n) // 2
            a = np.asarray(intensity_of(small)[lit])
            b = np.asarray(intensity_of(large)[lit])[o:o + n, o:o + n]
            how = (f"render, linear ({small.plan.margin} samples a side)" if small.plan.margin else
                   "render, circular")
            table.add(f"{w * 1e3:.3f}", n, how, f"{edge * 1e3:g} mm" if edge else "sharp (library's disc)",
                      fmt_e(rel_l2(_inner(a), _inner(b))), fmt_e(rel_l2(a, b)))
            if edge == 0:
                fronts[w] = (small, large, n, o)
    w = widths[len(widths) // 2]  # the numpy eyes on the middle width
    small, large, n, o = fronts[w]
    lam = float(base.wavelengths[lit])
    radius, ll = float(base.eye.pupil_diameter) / 2, lam * float(base.distance)
    m = [np.asarray(render_module._front_field(s, s.plan, jnp.asarray(lam), render_module._emitted(s, s.plan, lit),
                                               None)) for s in (small, large)]
    for edge in (0.0,) + EDGES:
        for squared in (False, True) if edge else (False,):
            label = "sharp" if edge == 0 else f"{edge * 1e3:g} mm, erfc in {'r²' if squared else 'r'}"
            ref = _numpy_eye(m[1], dx, radius, ll, edge, 2, squared)[o:o + n, o:o + n]
            for pad, eye in ((1, "numpy, circular"), (2, "numpy, 2x padded")):
                img = _numpy_eye(m[0], dx, radius, ll, edge, pad, squared)
                table.add(f"{w * 1e3:.3f}", n, eye, label, fmt_e(rel_l2(_inner(img), _inner(ref))), "")


def part_edge(args, repeats, budget, report, data):
    report.section("4. The pupil edge and the visibility")
    base = wm.default_scene()
    table = report.table(["pupil edge", "V", "estimated error", "first call (s)"], "lrrr")
    for edge in (0.0,) + EDGES:
        scene = _with_edge(base, edge)
        start = time.perf_counter()
        value, error = (float(x) for x in wm.visibility(scene, error=True))
        elapsed = time.perf_counter() - start
        default = " (default)" if edge == base.eye.pupil_edge else ""
        table.add(f"{edge * 1e3:g} mm{default}" if edge else "sharp (pixel of the window)", f"{value:.4f}",
                  f"{error:.2g}", fmt_time(elapsed, "s"))


def plot(data, path):
    if "coherence" not in data:
        return
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for name, errors in data["coherence"].items():
        ks = np.array(sorted(errors))
        ax.loglog(ks, [errors[k] for k in ks], "o-", label=name)
    ks = np.array(KS, float)
    first = next(iter(data["coherence"].values()))
    ax.loglog(ks, first[KS[0]] * np.sqrt(KS[0] / ks), "k--", label="1/sqrt(K)")
    ax.set_xlabel("realizations K")
    ax.set_ylabel("rel. L2 of partial vs incoherent")
    ax.legend()
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


PARTS = {"default": part_default, "coherence": part_coherence, "windows": part_windows, "edge": part_edge}


def main(argv=None) -> None:
    run_parts(__doc__, "layers", "Layered moiré scenes: render against its FFTs, memory, coherence", PARTS, plot,
              "Times: medians of up to the given repeats, timed in alternation (`_bench.time_jit`), compile "
              "excluded; spread = (max - min) / median, on a shared 2-core machine: compare ratios. See the "
              "docstring of `benchmarks/layers.py` for the definitions.",
              quick_help="2 seeds, 3 repeats", budget=(20.0, 5.0), argv=argv)


if __name__ == "__main__":
    sys.exit(main())
