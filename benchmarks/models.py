"""Real displays: coherent wave optics, incoherent wave optics and the geometric (intensity-product) model side by
side, the incoherent closed form against the random-phase render, and the ISO 9241-303 judgement and optimisation.

What is measured
----------------
**1. Three models on three stacks** (the defaults a user gets: ``rtol = 1e-2``, a 3 mm pupil at 0.3 m focused on
the front layer): the paper's ITO film over a green PenTile (0.5 mm), an opaque 5 µm metal mesh (100 µm, 30°)
over a white PenTile (0.2 mm) and the same mesh over a white RGB stripe (150 µm, 0.2 mm). Per model: the
visibility with its estimated error, the time of one evaluation (jitted, compile excluded), the strongest
component and the ISO 9241-303 worst ratio (contrast over the limit at its cycles/degree; <= 1 passes).

**2. The random-phase average against the incoherent closed form**: the per-component RMS relative error of a
K-realization average (the six most visible moiré components) against the incoherent closed form at the render's
band, the mean over the seeds, for two estimators of the same expectation: *independent* realizations (the mean of K
one-realization renders, the textbook average, whose error falls like ``1/sqrt(K)``) and the *render* itself
(``realizations=K``: the rank-1 phase design of ``render._partial``, whose cross terms cancel between samples
closer than about ``sqrt(K)``). Two windows: a periodic one (exact bins: the render's contrasts are its exact
Fourier coefficients) and the default stack (the paper's ITO film over a green PenTile, 0.5 mm) on a non-periodic
9.6 mm window at 8 µm, where the components are fitted jointly (``tests/helpers.fit_components``: its 4.7 mm beat
puts components 0.21 cycles/mm apart, half a bin of a 2.4 mm window) against the converged closed form (rtol 1e-3).
The note gives the fit's own floor (the coherent render against the coherent closed form through the same fit) and
the default rtol's closed form against the converged one. Times: one average, compile included.

**3. The incoherent quadrature: error against time**: the emitter directions' spacing in widths of the pupil's
soft edge (``selection.NODE_SPACING``; the default 1.0) on the paper's stack, incoherent: V, its error against a
spacing of 0.125, the embedded estimate (the half grid) and the time of one evaluation.

**4. Where wave optics changes the answer**: the 5 µm metal mesh over a green PenTile and the paper's ITO film,
incoherent, at gaps from 0 to 1 mm: the wave and geometric visibilities and their ratio.

**5. ISO optimisation**: a 10 µm metal mesh (170 µm) 0.2 mm over a white PenTile, incoherent, a 2 mm pupil (a bright
white screen's), rtol 0.05; ``optimize`` of its angle in [0°, 45°] with ``objective="iso"``: the landscape of the
smooth worst ratio, the optimum and its exact ISO judgement.
"""

from __future__ import annotations

import math
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import wavemoire as wm  # noqa: E402
from _bench import helpers, run_parts  # noqa: E402
from scenes import independent_average  # noqa: E402
from wavemoire.moire import selection as selection_module  # noqa: E402
from wavemoire.moire.spectrum import lattice_spectrum  # noqa: E402
from wavemoire.moire.visibility import _weights  # noqa: E402

L = 0.3
WHITE = (632e-9, 532e-9, 473e-9)


def ito_stack(coherence="coherent"):
    ito = wm.Layer(wm.ITOMesh((138e-6, 70e-6)), wm.ThinFilm(50e-9, 1.9))
    return wm.Scene([ito, wm.Layer(wm.PenTile(), emitter=True)], 0.5e-3, wm.Eye(3e-3, L), L, coherence=coherence)


def mesh_stack(coherence="coherent", rear="pentile", gap=0.2e-3, white=True, pitch=100e-6, angle=30.0, width=5e-6,
               rtol=1e-2, pupil=3e-3):
    mesh = wm.Layer(wm.MetalMesh((pitch, pitch), angle=math.radians(angle), linewidth=width))
    channels = ("red", "green", "blue") if white else ("green",)
    pattern = wm.PenTile(channels=channels) if rear == "pentile" else wm.RGBStripe(channels=channels)
    return wm.Scene([mesh, wm.Layer(pattern, emitter=True)], gap, wm.Eye(pupil, L), L,
                    wavelengths=WHITE if white else (532e-9,), coherence=coherence, rtol=rtol)


def timed(f, repeats=3):
    f()
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(f())
        best = min(best, time.perf_counter() - t)
    return best


def models(args, repeats, budget, report, data):
    table = report.table(["stack", "model", "V", "error", "time (s)", "strongest: period (mm), c/deg, contrast",
                          "ISO worst ratio", "ISO"], "llrrrlrl")
    stacks = [("ITO film over green PenTile, 0.5 mm", ito_stack),
              ("5 µm metal mesh over white PenTile, 0.2 mm", lambda c: mesh_stack(c)),
              ("5 µm metal mesh over white RGB stripe, 0.2 mm", lambda c: mesh_stack(c, rear="stripe"))]
    data["models"] = {}
    for name, make in stacks:
        for label, coherence, model in (("wave, coherent", "coherent", "wave"),
                                        ("wave, incoherent", "incoherent", "wave"),
                                        ("geometric", "incoherent", "geometric")):
            scene = make(coherence)
            v, e = (float(x) for x in wm.visibility(scene, error=True, model=model))
            seconds = timed(lambda: wm.visibility(scene, model=model), 1 if args.quick else 3)
            peak = wm.moire_peaks(scene, count=1, model=model)[0]
            iso = wm.iso_judgement(scene, model=model)
            data["models"][(name, label)] = v
            table.add(name, label, f"{v:.4g}", f"{e:.2g}", f"{seconds:.3g}",
                      f"{peak.period * 1e3:.3g}, {peak.cycles_per_degree:.3g}, {peak.contrast:.3g}",
                      f"{iso['worst_ratio']:.3g}", "pass" if iso["pass"] else "FAIL")


def periodic_stack(coherence, k=4):
    w, gap = 1.2e-3, 0.5e-3
    s = (L + gap) / L
    ito = wm.Layer(wm.ITOMesh((w / 11, w / 13), gap=20e-6), wm.Amplitude(0.5))
    oled = wm.Layer(wm.PenTile((w / 9 * s, w / 10 * s)), emitter=True)
    return wm.Scene([ito, oled], gap, wm.Eye(3e-3, L), L, coherence=coherence, realizations=k,
                    window=wm.Window((w, w), 8e-6, periodic=True))


WIDE = 9.6e-3  # two periods of the default stack's 4.7 mm beat: its components 0.21 cycles/mm apart are 2 bins apart


def window_stack(coherence, k=4, rtol=1e-2):
    ito = wm.Layer(wm.ITOMesh((138e-6, 70e-6)), wm.ThinFilm(50e-9, 1.9))
    return wm.Scene([ito, wm.Layer(wm.PenTile(), emitter=True)], 0.5e-3, wm.Eye(3e-3, L), L, coherence=coherence,
                    realizations=k, window=wm.Window((WIDE, WIDE), 8e-6), route="plane", rtol=rtol)


def _nearest(spec, frequencies):
    """The indices of ``spec``'s components nearest to each of ``frequencies``."""
    f = np.asarray(spec.frequency)
    return np.array([int(np.argmin(np.sum((f - x) ** 2, 1))) for x in frequencies])


def _fitted(intensity, spec, picks):
    """The complex amplitudes (relative to the mean) of ``spec``'s components ``picks`` in a retinal intensity on the
    wide window: every component of ``spec`` above 1e-4 fitted at once (``tests/helpers.fit_components``)."""
    fitted = np.nonzero(np.abs(np.asarray(spec.component)) > 1e-4)[0]
    if not np.all(np.isin(picks, fitted)):
        raise ValueError("_fitted: a picked component is below the fit's 1e-4")
    amplitudes = helpers.fit_components(np.asarray(intensity), 8e-6, np.asarray(spec.frequency)[fitted])[0]
    return amplitudes[np.searchsorted(fitted, picks)]


def partial(args, repeats, budget, report, data):
    table = report.table(["window", "estimator", "K", "RMS relative error", "seeds", "x sqrt(K)",
                          "render time (s)"], "llrrlrr")
    data["partial"] = {}
    quick = args.quick
    cases = (("periodic 1.2 mm (exact bins)", periodic_stack, 4, (4, 16, 64, 256, 1024, 4096),
              (4, 16, 64, 256, 1024)),
             ("default stack, 9.6 mm (fitted)", window_stack, 2, (1, 4, 16, 64), (4, 16, 64, 256)))
    for name, make, seeds, ks_independent, ks_design in cases:
        if quick:
            seeds, ks_independent, ks_design = 1, ks_independent[:3], ks_design[:2]
        exact = make is periodic_stack
        # The reference: the incoherent closed form at the render's band, converged (rtol 1e-3 on the wide window;
        # the default 1e-2 is reported beside it: its own error, within its estimate).
        inc = make("incoherent") if exact else window_stack("incoherent", rtol=1e-3)
        spec = lattice_spectrum(inc, band=inc.plan.band)
        comp = np.asarray(spec.component)
        c = 2 * np.abs(comp) * np.asarray(spec.moire)
        _, weight = _weights(inc, spec.frequency, "barten", 100.0, 10.0)
        f = np.asarray(spec.frequency)
        top = np.argsort(-(c * np.asarray(weight)))[:6]
        if exact:  # whole bins: the render's contrasts are its exact Fourier coefficients
            def measure(intensity, top=top, f=f):
                retina = wm.Retina(intensity[None], jnp.asarray(inc.plan.dx), (532e-9,), inc.plan)
                return np.array([float(wm.moire_contrast(retina, jnp.asarray(x), window=None)) for x in f[top]])
        else:
            def measure(intensity, spec=spec, top=top):
                return 2 * np.abs(_fitted(intensity, spec, top))

            coherent = window_stack("coherent", rtol=1e-3)
            cspec = lattice_spectrum(coherent, band=coherent.plan.band)
            ctop = _nearest(cspec, f[top])  # the same components, coherent
            got = np.abs(_fitted(wm.render(coherent).intensity[0], cspec, ctop))
            floor = float(np.sqrt(np.mean((got / np.abs(np.asarray(cspec.component)[ctop]) - 1) ** 2)))
            default = lattice_spectrum(window_stack("incoherent"), band=inc.plan.band)
            own = 2 * np.abs(np.asarray(default.component)[_nearest(default, f[top])]) / c[top] - 1
            report.note(f"{name}: the fit's floor, the coherent render against the coherent closed form through the "
                        f"same fit: RMS {floor:.2g} on the same six components. The default rtol's (1e-2) "
                        f"closed form against the converged reference on these components: "
                        f"{', '.join(f'{x:+.3f}' for x in own)} (its own truncation, within its estimate).",
                        flush=True)
        one, batch = make("partial", 1), 64 if exact else 4
        rows = {}
        for k in ks_independent:
            for seed in range(seeds):
                t = time.perf_counter()
                mean = np.asarray(independent_average(one, jax.random.PRNGKey(1000 * k + seed), k, batch))
                rows.setdefault(("independent", k), []).append((measure(mean), time.perf_counter() - t))
        for k in ks_design:
            for seed in range(seeds):
                t = time.perf_counter()
                retina = wm.render(make("partial", k), key=jax.random.PRNGKey(seed))
                retina.intensity.block_until_ready()
                rows.setdefault(("render (rank-1 design)", k), []).append(
                    (measure(retina.intensity[0]), time.perf_counter() - t))
        for (estimator, k), runs in rows.items():
            errs = [float(np.sqrt(np.mean((m / c[top] - 1) ** 2))) for m, _ in runs]
            mean = float(np.mean(errs))
            data["partial"].setdefault(f"{name}, {estimator}", []).append((k, mean))
            table.add(name, estimator, k, f"{mean:.3g}", ", ".join(f"{e:.2g}" for e in errs),
                      f"{mean * math.sqrt(k):.3g}", f"{np.mean([t for _, t in runs]):.3g}")


def quadrature(args, repeats, budget, report, data):
    table = report.table(["NODE_SPACING", "directions", "V", "error vs 0.125", "embedded estimate", "time (s)"],
                         "rrrrrr")
    saved = selection_module.NODE_SPACING
    rows = []
    try:
        for spacing in (0.125, 2.0, 1.0, 0.5, 0.25):
            selection_module.NODE_SPACING = spacing
            selection_module._CACHE.clear()
            scene = ito_stack("incoherent")
            v, e = (float(x) for x in wm.visibility(scene, error=True))
            seconds = timed(lambda: wm.visibility(scene), 1 if args.quick else 3)
            n = selection_module.selection(scene).nodes
            rows.append((spacing, n, v, e, seconds))
    finally:
        selection_module.NODE_SPACING = saved
        selection_module._CACHE.clear()
    reference = rows[0][2]
    data["quadrature"] = rows
    for spacing, n, v, e, seconds in rows[1:]:
        table.add(f"{spacing:g}" + (" (default)" if spacing == saved else ""), f"{n[0]} x {n[1]}", f"{v:.6g}",
                  f"{abs(v - reference):.2g}", f"{e:.2g}", f"{seconds:.3g}")


def gaps(args, repeats, budget, report, data):
    table = report.table(["stack", "gap (mm)", "V wave, incoherent", "V geometric", "wave / geometric"], "lrrrr")
    data["gaps"] = {}
    for name, make in (("5 µm metal mesh over green PenTile",
                        lambda g: mesh_stack("incoherent", gap=g, white=False)),
                       ("ITO film over green PenTile", None)):
        for gap in (0.0, 0.02e-3, 0.1e-3, 0.5e-3, 1.0e-3):
            if make is None:
                ito = wm.Layer(wm.ITOMesh((138e-6, 70e-6)), wm.ThinFilm(50e-9, 1.9))
                scene = wm.Scene([ito, wm.Layer(wm.PenTile(), emitter=True)], gap, wm.Eye(3e-3, L), L,
                                 coherence="incoherent")
            else:
                scene = make(gap)
            vw, vg = float(wm.visibility(scene)), float(wm.visibility(scene, model="geometric"))
            data["gaps"].setdefault(name, []).append((gap, vw, vg))
            table.add(name, f"{gap * 1e3:g}", f"{vw:.4g}", f"{vg:.4g}", f"{vw / vg:.3g}" if vg > 0 else "-")


def iso(args, repeats, budget, report, data):
    scene = mesh_stack("incoherent", pitch=170e-6, angle=0.0, width=10e-6, rtol=0.05, pupil=2e-3)
    before = wm.iso_judgement(scene)
    t = time.perf_counter()
    design = wm.optimize(scene, ["layers[0].pattern.angle"], [(0.0, math.radians(45))], objective="iso",
                         grid=8 if args.quick else 12, starts=1, max_steps=8 if args.quick else 12, progress=False)
    seconds = time.perf_counter() - t
    data["iso"] = design
    table = report.table(["design", "angle (°)", "smooth worst ratio", "worst ratio", "worst component (c/deg, "
                          "contrast, limit)", "ISO"], "lrrrll")
    for label, angle, smooth, judged in (("start", 0.0, design.visibility_before, before),
                                         ("optimum", math.degrees(float(design.value[0])), design.visibility_after,
                                          design.iso)):
        c = judged["components"][0]
        table.add(label, f"{angle:.3g}", f"{smooth:.3g}", f"{judged['worst_ratio']:.3g}",
                  f"{c['cycles_per_degree']:.3g}, {c['contrast']:.3g}, {c['iso_limit']:.3g}",
                  "pass" if judged["pass"] else "FAIL")
    report.note(f"ISO optimisation: {seconds:.0f} s in all (sweep {design.seconds['sweep']:.0f} s over "
                f"{len(design.landscape['axes'][0])} angles, refine {design.seconds['refine']:.0f} s, polish "
                f"{design.seconds['polish']:.0f} s); the landscape is in the plot.", flush=True)
    lands = report.table(["angle (°)"] + [f"{math.degrees(a):.3g}" for a in design.landscape["axes"][0]])
    lands.add("smooth worst ratio", *[f"{x:.3g}" for x in np.asarray(design.landscape["visibility"])])


def plot(data, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [k for k in ("partial", "quadrature", "gaps", "iso") if data.get(k)]  # the parts this run measured
    if not panels:
        return
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.4), squeeze=False)
    axes = dict(zip(panels, axes[0]))
    ax = axes.get("partial")
    for name, rows in data.get("partial", {}).items():  # noqa: B007
        k, e = np.array(rows).T
        ax.loglog(k, e, "o-", label=name)
    if data.get("partial"):
        k = np.array([4, 1024])
        first = next(iter(data["partial"].values()))
        ax.loglog(k, first[0][1] * np.sqrt(k[0] / k), "k:", label="1/sqrt(K)")
    if ax is not None:
        ax.set_xlabel("random-phase realizations K")
        ax.set_ylabel("RMS relative error vs the incoherent closed form")
        ax.legend(fontsize=8)
    ax = axes.get("quadrature")
    if ax is not None:  # error against time: each spacing's V against the finest one's
        rows = data["quadrature"]
        reference = rows[0][2]
        t = [r[4] for r in rows[1:]]
        err = [max(abs(r[2] - reference), 1e-16) for r in rows[1:]]
        ax.loglog(t, err, "o-")
        for r, x, y in zip(rows[1:], t, err):
            ax.annotate(f"{r[1][0]}x{r[1][1]}", (x, y), fontsize=8)
        ax.set_xlabel("one evaluation (s)")
        ax.set_ylabel("|V - V(spacing 0.125)| (emitter directions)")
    ax = axes.get("gaps")
    for name, rows in data.get("gaps", {}).items():
        g, vw, vg = np.array(rows).T
        ax.plot(g * 1e3, vw / vg, "o-", label=name)
    if ax is not None:
        ax.axhline(1, color="k", lw=0.5)
        ax.set_xlabel("gap (mm)")
        ax.set_ylabel("V wave (incoherent) / V geometric")
        ax.legend(fontsize=8)
    ax = axes.get("iso")
    design = data.get("iso")
    if design is not None:
        a = np.degrees(design.landscape["axes"][0])
        ax.plot(a, np.asarray(design.landscape["visibility"]), "o-", label="landscape (smooth worst ratio)")
        ax.plot(np.degrees(design.value[0]), design.visibility_after, "r*", ms=12, label="optimum")
        ax.axhline(1, color="k", lw=0.5, label="ISO 9241-303 limit")
        ax.set_xlabel("metal mesh angle (°)")
        ax.set_ylabel("contrast / ISO limit")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    run_parts(__doc__, "models", "Real displays: wave (coherent, incoherent) and geometric models, ISO 9241-303",
              {"models": models, "partial": partial, "quadrature": quadrature, "gaps": gaps, "iso": iso}, plot,
              "Each figure with the defaults a user gets unless the row says otherwise.",
              quick_help="fewer realizations and a coarser ISO landscape", budget=None, repeats=False)
