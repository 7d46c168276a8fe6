"""A 24-facet curved surface with a periodic RGB-line texture seen by the eye at 1 m (the paper's Figs. 2 and 5):
line defects, image error and run time of the textured-facet methods (``analytic``, ``nufft``, ``fft``) against
the analytic image, and the throughput of the analytic facet kernel against arithmetic floors. The scene and the
definitions are in the results' texts (``curved_surface.md``, ``.png``).

Usage::

    .venv/bin/python benchmarks/curved_surface.py [--quick] [--repeats 5] [--budget 10]
                                                  [--parts methods throughput] [--write-results] [--out DIR]
"""

from __future__ import annotations

import gc
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)  # complex128: the analytic image is the reference

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import wavemoire as wm  # noqa: E402
from wavemoire._numerics import expi  # noqa: E402  (the floor's complex exponential)
from wavemoire.retina.field import _sampled_texture  # noqa: E402  (the host-side per-face sampling)
from wavemoire.retina.spectrum import surface_spectrum  # noqa: E402  (the retina route's spectrum)

from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
    Timing, _version, centred, compile_jit, error_text, fmt_spread, fmt_time, median_times, pyplot, rel_l2,
    run_parts, sampling_notes, save_plot, time_jit,
)

DISTANCE, PUPIL = 1.0, 3e-3
PERIOD, DUTY, HARMONICS = 300e-6, 1 / 3, 6  # the stripes on the surface; |m| <= HARMONICS
N, DR = 128, 1e-6  # retina grid
TIMED = 1  # the green channel is timed
DEFECT = {"margin": 1.0, "offset": 1.0}  # line_defect's margin and offset (Airy radii): see the notes
FILTERS = (("LineFilter()", "LF", wm.LineFilter()),  # (setting, plot label, filter); quick: the first two
           ("width 2e4, core 5e4", "LF w2e4/c5e4", wm.LineFilter(width=2e4, core=5e4)),
           ("width 1e5, core 1e5", "LF w1e5/c1e5", wm.LineFilter(width=1e5, core=1e5)))
LAMS = tuple(wm.RGB_WAVELENGTHS)
MESH = wm.cylindrical_cap(6e-3, 4.5e-3, 12e-3, 3, 4)  # 3 x 4 cells, 24 facets
EYE = wm.Eye(PUPIL, DISTANCE)
EYE_LENGTH = float(EYE.eye_length)


def surfaces(harmonics: int) -> list[wm.Surface]:
    """Per channel c, vertical stripes of period PERIOD, duty 1/3, offset c PERIOD / 3, harmonics |m| <= harmonics."""
    m = np.arange(-harmonics, harmonics + 1)
    freq = jnp.asarray(np.stack([m / PERIOD, np.zeros(m.shape)], axis=-1))
    coefs = [DUTY * np.sinc(m * DUTY) * np.exp(-2j * np.pi * m * (c * PERIOD / 3) / PERIOD) for c in range(3)]
    return [wm.Surface.from_mesh(MESH, texture=wm.FourierTexture(jnp.asarray(coef), freq)) for coef in coefs]


SURFACES = surfaces(HARMONICS)
BASE = SURFACES[TIMED]


def interior_mask(lam: float) -> np.ndarray:
    """Pixels inside the surface's image and farther than one Airy radius from every edge's image."""
    pos = np.asarray(wm.image_positions(BASE.vertices, EYE, DISTANCE)[0])  # (V, 2) as (y, x), metres
    y = centred(N, DR)
    p = np.stack(np.meshgrid(y, y, indexing="ij"), axis=-1).reshape(-1, 1, 2)
    a = pos[BASE.faces].reshape(1, -1, 2)  # every face's edge k runs from its vertex k to k + 1
    ab = pos[np.roll(BASE.faces, -1, axis=1)].reshape(1, -1, 2) - a
    side = (ab[..., 0] * (p[..., 1] - a[..., 1]) - ab[..., 1] * (p[..., 0] - a[..., 0])).reshape(-1, 3)
    inside = ((side >= 0).all(axis=1) | (side <= 0).all(axis=1)).reshape(N * N, -1).any(axis=1)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0, 1)
    gap = np.linalg.norm(p - a - t[..., None] * ab, axis=-1).min(axis=1)
    return (inside & (gap > 1.22 * lam * EYE_LENGTH / PUPIL)).reshape(N, N)  # the Airy radius


def renderer(method: str = "analytic", eye: wm.Eye = EYE, n: int = N, **opts):
    """``retina_field`` on the ``n x n`` retina grid of a surface rebuilt from traced (vertices, uv, wavelength,
    texture)."""

    def render(vertices, uv, lam, texture):
        s = wm.Surface(vertices, BASE.faces, uv=uv, texture=texture, topology=BASE.topology)
        return wm.retina_field(s, eye, lam, DISTANCE, (n, n), DR, method=method, **opts).values

    return render


def method_rows(quick: bool) -> list[tuple]:
    """``(family, method, setting, plot label, texels, options, surfaces)`` of part 1's rows."""
    m = 2 * HARMONICS if quick else 4 * HARMONICS
    all_texels = (128,) if quick else (128, 256)
    filters = FILTERS[:2] if quick else FILTERS
    top = max(all_texels)
    rows = [("analytic", "analytic", f"M = {HARMONICS} ({2 * HARMONICS + 1} terms): the reference", "", None, {},
             None),
            ("converged", "analytic", f"M = {m} ({2 * m + 1} terms): converged series", f"M = {m}", None, {},
             surfaces(m))]
    rows += [("analytic+filter", "analytic", f"{label} (control)", short, None, {"line_filter": lf}, None)
             for label, short, lf in filters]
    rows += [("nufft", "nufft", f"eps {eps:g}, texels {t}", f"{eps:g} t{t}", t, {"eps": eps}, None)
             for t in all_texels for eps in ((1e-6,) if quick else (1e-6, 1e-9))]
    rows += [("fft", "fft", f"pad {pad}, texels {t}", f"p{pad} t{t}", t, {"pad": pad}, None)
             for t in all_texels for pad in ((2, 4) if quick else (2, 4, 8))]
    rows += [("fft+filter", "fft", f"pad 2, texels {top}, {label}", f"p2 t{top} {short}", top,
              {"pad": 2, "line_filter": lf}, None) for label, short, lf in filters]
    if not quick:
        rows.append(("fft+filter", "fft", f"pad 8, texels {top}, LineFilter()", f"p8 t{top} LF", top,
                     {"pad": 8, "line_filter": wm.LineFilter()}, None))
    return rows


def triple(xs, fmt="{:.2e}") -> str:
    return " / ".join("-" if x is None else fmt.format(x) for x in xs)


def part_methods(args, repeats, budget, report, data):
    report.section(
        "1. Methods against the analytic image",
        "Each row: `retina_field` of the three channels (R / G / B in each cell: 632, 532, 473 nm, each with its own "
        f"texture) against the analytic image of the same {2 * HARMONICS + 1} harmonics, those the sampled methods "
        "sample. Controls: the converged series (the reference's truncation error) and the analytic method with line "
        "filters (their damage to an exact image). `fft` interpolates linearly; `wm.LineFilter()` defaults to width "
        "= 2/l_k, core = 4/l_min in the retina-space facet's frequencies. Line defect: `wm.line_defect(..., margin=1, "
        "offset=1)` with `reference` = the analytic image (RMS deviation along the shared edges' images over the "
        "reference's mean there, worst edge) and without (edge against its sides: on stripes mostly the texture "
        "itself; compare with the analytic row). rel L2: over the 128 x 128 grid and over the interior (inside the "
        "image, > 1 Airy radius from every edge's image). edge / interior: line defect vs analytic over the "
        "interior's RMS deviation (both relative to the reference's mean): > 1 means the error concentrates on the "
        "shared edges. Time: one jitted call for the green channel (vertices, uv, wavelength, texture traced; "
        "compile excluded), alternated with the analytic call; ns/pair = time / (24 facets x 128^2 samples). "
        "`sampling`: the host-side per-face sampling of the FourierTexture that an eager `nufft`/`fft` call does "
        "first (not in `time`: see the notes).",
    )
    table = report.table(["method", "setting", "line defect vs analytic", "rel L2 whole", "rel L2 interior",
                          "edge / interior", "line defect, no reference", "time (ms)", "spread", "x", "/ analytic",
                          "ns/pair", "sampling (ms)"], "llllllllrrrrr")
    masks = [interior_mask(lam) for lam in LAMS]
    report.note("Interior mask (inside the image, > 1 Airy radius from every edge's image): "
                + " / ".join(f"{int(m.sum())} px" for m in masks) + " of 128^2 (R / G / B).")
    report.note("`line_defect` with its default margin (8 Airy radii from the image of the outer boundary) keeps no "
                "point of any shared edge on this scene (the facets' images are only ~25 um across) and refuses it, "
                "hence margin=1, offset=1 throughout.")
    # The reference renders, eager with check=True: the window and aliasing checks run on the real grid.
    with sampling_notes(report.note, "analytic reference (eager, check=True)"):
        refs = [np.abs(np.asarray(wm.retina_field(s, EYE, lam, DISTANCE, (N, N), DR).values)) ** 2
                for s, lam in zip(SURFACES, LAMS)]
    data["refs"], data["rows"], data["images"] = refs, [], {}
    rows = method_rows(args.quick)
    top = max(r[4] or 0 for r in rows)
    # The per-face SampledTextures per (channel, texels), as an eager call builds them; the green one's host time.
    sampled, sampling_ms = {}, {}
    for texels in sorted({r[4] for r in rows} - {None}):
        for c, s in enumerate(SURFACES):
            t0 = time.perf_counter()
            sampled[c, texels] = jax.block_until_ready(_sampled_texture("retina_field", s, s.face_uv(), texels))
            if c == TIMED:
                sampling_ms[texels] = (time.perf_counter() - t0) * 1e3
    # Does jit of a sampled method with the FourierTexture work? (the UVs a numpy constant: the kindest case)
    uv = np.asarray(BASE.uv)
    try:
        compile_jit(lambda v, lam, tex: renderer("fft", pad=2)(v, uv, lam, tex),
                    (BASE.vertices, jnp.asarray(LAMS[TIMED]), BASE.texture))
        report.note("`jax.jit` of `retina_field(method='fft')` with a FourierTexture compiled (the sampling is then "
                    "part of the compiled call); the timed rows still take the precomputed SampledTexture.")
    except Exception as exc:  # noqa: BLE001
        report.note(f"`jax.jit` of `retina_field(method='fft')` with a FourierTexture fails even with numpy UVs: "
                    f"\"{error_text(exc)}\"; the timed rows take the per-face SampledTexture "
                    "(`retina.field._sampled_texture`, what an eager call builds) as a traced input.")

    def args_of(c, texels=None, own=None):
        s = (own or SURFACES)[c]
        return (s.vertices, s.uv, jnp.asarray(LAMS[c]), s.texture if texels is None else sampled[c, texels])

    ana = compile_jit(renderer("analytic"), args_of(TIMED))  # compiled once: every row is timed against it
    for i, (family, method, label, short, texels, opts, own) in enumerate(rows):
        report.flush(progress=f"part 1: row {i + 1} of {len(rows)} ({method}, {label})")
        gc.collect()
        try:
            cargs = [args_of(c, texels, own) for c in range(3)]
            with sampling_notes(report.note, f"{method} {label}"):
                compiled = ana if family == "analytic" else compile_jit(renderer(method, **opts), cargs[TIMED])
                images = [np.abs(np.asarray(compiled(*a))) ** 2 for a in cargs]
                (tm, n, sp), (ta, _, _) = median_times([lambda: jax.block_until_ready(compiled(*cargs[TIMED])),
                                                        lambda: jax.block_until_ready(ana(*args_of(TIMED)))],
                                                       repeats, budget)
            defect, free, ratio_ei = [], [], []
            for I, R, m, s, lam in zip(images, refs, masks, SURFACES, LAMS):
                defect.append(wm.line_defect(I, s, EYE, lam, DISTANCE, DR, reference=R, **DEFECT))
                free.append(wm.line_defect(I, s, EYE, lam, DISTANCE, DR, **DEFECT))
                rms_in = float(np.sqrt(np.mean((I - R)[m] ** 2)) / np.mean(R[m]))
                ratio_ei.append(defect[-1] / rms_in if rms_in > 0 else None)
            rel_all = [rel_l2(I, R) for I, R in zip(images, refs)]
            timing = Timing(tm, n, sp)
            table.add(f"`{method}`", label, triple(defect), triple(rel_all),
                      triple(rel_l2(I[m], R[m]) for I, R, m in zip(images, refs, masks)),
                      "-" if family == "analytic" else triple(ratio_ei, "{:.2g}"), triple(free), fmt_time(timing),
                      fmt_spread(timing), n, f"{tm / ta:.2f}", f"{tm / (24 * N * N) * 1e9:.1f}",
                      "-" if texels is None else f"{sampling_ms[texels]:.0f}")
            data["rows"].append(dict(family=family, short=short, texels=texels, time=tm, speed=tm / ta,
                                     defect=max(defect), rel=max(rel_all)))
            # The images shown: the reference, the first filtered fft row, nufft and fft (pad 2) at the most texels.
            if family in ("analytic", "nufft", "fft", "fft+filter"):
                data["images"].setdefault(family, (f"{method} {label}", images))
                if texels == top and (family == "nufft" or family == "fft" and label.startswith("pad 2")):
                    data["images"][family] = (f"{method} {label}", images)
        except Exception as exc:  # a failing method must not cost the rest
            table.add(f"`{method}`", label, f"**failed**: {error_text(exc)}", *["-"] * 10)
        report.flush(plot=True)


def throughput_cases(n: int, dtype: str, rng):
    """``[(name, elements, function, host args)]`` of part 2 on an ``n x n`` grid in ``dtype``."""
    terms, F, samples = 2 * HARMONICS + 1, BASE.faces.shape[0], n * n
    rd, cd = (np.float64 if dtype == "complex128" else np.float32), np.dtype(dtype)
    lam, amp, zhat = rd(LAMS[TIMED]), np.ones(F, cd), np.asarray([0.0, 0.0, 1.0], rd)
    tex = wm.FourierTexture(np.asarray(BASE.texture.coefficients).astype(cd), np.asarray(BASE.texture.frequencies, rd))
    f = np.asarray(centred(n, 1 / (n * DR)), rd)  # the retina grid's frequencies
    FX, FY = np.meshgrid(f, f)
    # An Eye in the same dtype: a float64 Eye promotes a float32 surface's retina_field to complex128.
    whole = renderer(eye=wm.Eye(rd(PUPIL), rd(DISTANCE), rd(EYE_LENGTH)), n=n)
    # The facets mapped to retina space roughly as the retina route maps them (lateral magnification -d/L, depth by
    # its square): the kernels' cost does not depend on the values, only their realism.
    v, mag = np.asarray(BASE.face_vertices(), float), EYE_LENGTH / DISTANCE
    v = np.stack([-mag * v[..., 0], -mag * v[..., 1], mag**2 * v[..., 2]], axis=-1).astype(rd)

    def spectrum(v, uv, FX, FY, lam, amp, texture):
        return surface_spectrum(v, uv, amp, BASE.topology.shared, texture, "analytic", FX, FY, lam, zhat, None)

    def floor_expi(a, b, fx, fy):  # the facets on the minor axis: XLA fuses the reduction (no stored array)
        phase = (2 * np.pi) * (fx[:, None] * a[None, :] + fy[:, None] * b[None, :])
        return jnp.sum(expi(phase, cd), axis=1)

    def floor_cmadd(c, z):
        return jnp.einsum("f,fk->k", c, z)

    ab = [rng.uniform(-20e-6, 20e-6, F * k).astype(rd) for k in (1, 1, terms, terms)]
    c = [rng.normal(size=F * k).astype(cd) for k in (1, terms)]
    z = [(rng.normal(size=(F * k, samples)) + 1j * rng.normal(size=(F * k, samples))).astype(cd) for k in (1, terms)]
    fxy, uv = (FX.reshape(-1), FY.reshape(-1)), np.asarray(BASE.face_uv(), rd)
    wv, wuv = np.asarray(BASE.vertices, rd), np.asarray(BASE.uv, rd)
    one, many = F * samples, F * samples * terms
    return [("surface_spectrum uniform", one, spectrum, (v, None, FX, FY, lam, amp, None)),
            ("surface_spectrum textured", many, spectrum, (v, uv, FX, FY, lam, amp, tex)),
            ("retina_field uniform", one, whole, (wv, None, lam, None)),
            ("retina_field textured", many, whole, (wv, wuv, lam, tex)),
            ("floor expi", one, floor_expi, (ab[0], ab[1], *fxy)),
            ("floor expi x terms", many, floor_expi, (ab[2], ab[3], *fxy)),
            ("floor cmadd", one, floor_cmadd, (c[0], z[0])),
            ("floor cmadd x terms", many, floor_cmadd, (c[1], z[1]))]


def part_throughput(args, repeats, budget, report, data):
    report.section(
        "2. Throughput of the analytic facet kernel",
        "ns per (facet, frequency sample) of the retina route's spectrum (`retina.spectrum.surface_spectrum`, the "
        "chunked `lax.scan` over the faces that `retina_field` calls, on the 24 faces mapped to retina space and the "
        f"retina grid's frequencies), uniform and textured ({2 * HARMONICS + 1} terms: ns / (facet x sample x term)), "
        "and of the whole `retina_field` call (spectrum, pupil, DFT, chirp), against floors over the same element "
        "counts, all jitted with the inputs traced and timed in alternation: `expi` = `sum_f expi(2pi (a_f fx + b_f "
        "fy))` (one complex exponential of a formed phase per element), `cmadd` = `sum_f c_f z_f` over a stored "
        "complex (F, samples) array (one complex multiply-add per element, read from memory); the textured kernel's "
        "floors are over F x samples x terms elements. `/ expi`, `/ cmadd`: the kernel's ns per element over the "
        "floor's.",
    )
    table = report.table(["kernel", "dtype", "grid", "elements", "time (ms)", "spread", "x", "ns/element",
                          "floor expi (ns)", "floor cmadd (ns)", "/ expi", "/ cmadd"], "lllrrrrrrrrr")
    rng = np.random.default_rng(7)
    for n in (128,) if args.quick else (128, 256):
        for dtype in ("complex128",) if args.quick else ("complex128", "complex64"):
            report.flush(progress=f"part 2: {n}^2, {dtype}")
            gc.collect()
            cases = [(name, el, fn, jax.tree_util.tree_map(jnp.asarray, fn_args))
                     for name, el, fn, fn_args in throughput_cases(n, dtype, rng)]
            for name, _, fn, fn_args in cases:
                if (out := jax.eval_shape(fn, *fn_args).dtype) != np.dtype(dtype):
                    report.note(f"part 2: `{name}` in {dtype} returns {out}", flush=True)
            with sampling_notes(report.note, f"throughput {n}^2 {dtype}"):
                timings = time_jit([(fn, fn_args) for _, _, fn, fn_args in cases], repeats, budget)
            per = {name: t.median_s / el * 1e9 for (name, el, _, _), t in zip(cases, timings)}
            for (name, el, _, _), t in zip(cases, timings):
                if name.startswith("floor"):  # the floors are columns of the kernels' rows
                    continue
                k = " x terms" if "textured" in name else ""
                fe, fc = per["floor expi" + k], per["floor cmadd" + k]
                table.add(f"`{name}`", dtype, f"{n}^2", f"{el:,}", fmt_time(t), fmt_spread(t), t.repeats,
                          f"{per[name]:.2f}", f"{fe:.2f}", f"{fc:.2f}", f"{per[name] / fe:.1f}",
                          f"{per[name] / fc:.1f}")
            del cases  # the stored floor arrays


def plot(data, path):
    if not data.get("rows"):
        return
    rows = [r for r in data["rows"] if r["family"] != "analytic"]
    plt = pyplot()
    style = {"converged": ("grey", "*"), "analytic+filter": ("C4", "P"), "nufft": ("C0", "o"), "fft": ("C1", "s"),
             "fft+filter": ("C3", "^")}
    images, ref = data["images"], data["refs"][TIMED]
    order = [k for k in ("analytic", "nufft", "fft", "fft+filter") if k in images]
    cols = max(len(order), 2)
    fig = plt.figure(figsize=(13, 11.5))
    gs = fig.add_gridspec(3, cols, height_ratios=[1.25, 1, 1])
    ana = [r["time"] for r in data["rows"] if r["family"] == "analytic"]
    for key, ylabel, where in (("defect", "line defect vs analytic (worst of R, G, B)", gs[0, : cols // 2]),
                               ("rel", "relative L2 of the intensity vs analytic (worst of R, G, B)",
                                gs[0, cols // 2:])):
        ax = fig.add_subplot(where)
        for i, r in enumerate(rows):
            colour, marker = style[r["family"]]
            filled = r["texels"] is None or r["texels"] >= 256
            first = all(q["family"] != r["family"] for q in rows[:i])
            y = max(r[key], 1e-7)
            ax.plot(r["speed"], y, marker, color=colour, mfc=colour if filled else "none", ms=8, ls="none",
                    label=r["family"] if first else None)
            ax.annotate(r["short"], (r["speed"], y), fontsize=6, xytext=(3, 3), textcoords="offset points")
        if ana:
            ax.axvline(1.0, color="k", ls=":", lw=1,
                       label=f"analytic, the reference ({ana[0] * 1e3:.0f} ms in its own row)")
        ax.set(xscale="log", yscale="log",
               xlabel="time of one jitted retina_field call (green) / the analytic call's, timed in alternation")
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.axes[0].set_title("open markers: texels 128, filled: 256", fontsize=8)
    extent = [-N / 2 * DR * 1e6, N / 2 * DR * 1e6] * 2
    for j, key in enumerate(order):
        label, imgs = images[key]
        top, bottom = fig.add_subplot(gs[1, j]), fig.add_subplot(gs[2, j])
        top.imshow(wm.srgb(np.stack(imgs), LAMS), extent=extent, origin="lower")
        top.set_title(f"sRGB: {label}", fontsize=8)
        # Green channel: the analytic intensity itself, then each method's deviation from it (same scale).
        if key == "analytic":
            im = bottom.imshow(ref / ref.max(), extent=extent, origin="lower", cmap="gray")
            bottom.set_title("green intensity / max (analytic)", fontsize=8)
        else:
            im = bottom.imshow((imgs[TIMED] - ref) / ref.max(), extent=extent, origin="lower", cmap="RdBu_r",
                               vmin=-0.3, vmax=0.3)
            bottom.set_title("green: (I - I_analytic) / max I_analytic", fontsize=8)
        fig.colorbar(im, ax=bottom, fraction=0.046, pad=0.02).ax.tick_params(labelsize=6)
        bottom.set_xlabel("retina x (um)", fontsize=7)
        for ax in (top, bottom):
            ax.tick_params(labelsize=6)
    fig.suptitle(f"24-facet curved surface with RGB stripes at {DISTANCE:g} m: error against time "
                 f"(JAX {jax.default_backend()}, complex128)", fontsize=10)
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


PARTS = {"methods": part_methods, "throughput": part_throughput}


def note(args, repeats: int, budget: float) -> str:
    um_per_lam = [lam * EYE_LENGTH / PUPIL * 1e6 for lam in LAMS]  # lambda d / D in um
    return (
        f"Scene: `wm.cylindrical_cap(6 mm, 4.5 mm, radius 12 mm, 3, 4)` ({BASE.faces.shape[0]} facets, "
        f"{BASE.topology.n_shared} shared edges), `wm.Eye(3 mm, focus 1 m)` on the axis at 1 m, route `retina`. "
        "Texture per channel c = R, G, B (632, 532, 473 nm): vertical stripes, period 300 um (5 um on the retina), "
        f"duty 1/3, offset c p/3, `FourierTexture` with |m| <= {HARMONICS} (coefficients (1/3) sinc(m/3) "
        "exp(-i2pi m c/3) at frequencies (m/p, 0)). The pupil passes retinal periods down to lambda d / D = "
        f"{' / '.join(f'{x:.1f}' for x in um_per_lam)} um (d the eye's length): only the stripes' fundamental "
        "reaches the retina, their harmonics only through the facets' edge diffraction. Retina grid "
        f"{N} x {N} at 1 um for all channels (image 100 x 75 um; Airy radius {1.22 * um_per_lam[0]:.1f} um at 632 "
        f"nm, {1.22 * um_per_lam[2]:.1f} um at 473 nm; 1 um <= lambda d / (2D) = {um_per_lam[2] / 2:.3g} um at 473 "
        f"nm: the intensity is not aliased). complex128 throughout part 1. Times: medians of up to {repeats} calls "
        f"(x = calls timed; fewer when a group would exceed {budget:g} s), spread = (max - min) / median, on a "
        "shared 2-core machine: compare ratios, not absolute times. Each part's text gives its definitions.")


def main(argv=None) -> None:
    import jax_finufft

    run_parts(__doc__, "curved_surface",
              "Curved textured surface seen by the eye: line defects, error and time of the facet methods", PARTS,
              plot, note, quick_help="fewer settings (texels 128, eps 1e-6, pads 2 4, two filters, converged M = 12), "
              "throughput at 128^2 complex128 only, 3 repeats", budget=(10.0, 3.0),
              machine=[f"jax-finufft {_version('jax-finufft', jax_finufft)}"], redraw=True, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
