"""A 24-facet curved surface with a periodic RGB-line texture seen by the eye at 1 m (the paper's Figs. 2 and 5):
line defects, image error and run time of the three textured-facet methods, and the facet kernels' throughput.

The scene
---------
``wm.cylindrical_cap(6 mm, 4.5 mm, radius 12 mm, 3, 4)``: 3 x 4 cells, 24 facets (2 mm x 1.125 mm cells, 0.37 mm
sag), UVs in unrolled metres; the eye ``wm.Eye(3 mm pupil, focus 1 m)`` (16.7 mm long, no chromatic aberration) on
the axis at 1 m. Texture of colour channel ``c`` (R, G, B = 632, 532, 473 nm, ``wm.RGB_WAVELENGTHS``): vertical
stripes of period ``p = 300 um`` (5 um on the retina; the pupil passes periods down to ``lambda d / D`` = 3.5 /
3.0 / 2.6 um, so only the fundamental of the stripes reaches the retina, its higher harmonics only through the
facets' edge diffraction), duty 1/3, offset ``c p / 3``: a ``wm.FourierTexture`` with the harmonics ``|m| <= M``,
coefficient ``(1/3) sinc(m/3) exp(-i2pi m c/3)`` at frequency ``(m/p, 0)`` (``M`` = 6, 13 terms; quick: 6 too).
Each channel is rendered at its own wavelength with its own texture on one retina grid for all three:
128 x 128 at 1 um (half-width 64 um; ``retina_field``'s window check needs 50 um of image plus 8.6 um of blur at
632 nm; 1 um <= ``lambda d / (2D)`` = 1.32 um at 473 nm, so the intensity is not aliased).

What is measured
----------------
**1. Methods against the analytic image.** For every method and setting, ``wm.retina_field`` (route
``"retina"``) of each channel, and its intensity ``I`` against the analytic one ``I_a`` (the Fourier series
integrated exactly: the reference; the same ``M`` harmonics that the sampled methods sample, so their errors are
their own):

* ``line defect vs analytic``: ``wm.line_defect(I, ..., reference=I_a)``, the RMS deviation from ``I_a`` along
  the images of the shared edges relative to ``I_a``'s mean there, worst edge. **With ``margin=1, offset=1`` Airy
  radii** (the defaults, 8 and 2, leave no sample of this scene: the image is 75 um tall and the red Airy radius
  4.3 um, so every point is within 8 radii of the boundary and the metric refuses it);
* ``line defect, no reference``: the same without ``reference`` (edge against its two sides 1 Airy radius away).
  On this textured surface it mostly measures the stripes themselves (5 um period, the sides sit at 3-4 um):
  the analytic row is the texture's own value, a method's excess over it is the defect;
* ``rel L2 whole``: ``||I - I_a|| / ||I_a||`` over the whole grid; ``rel L2 interior``: the same over the pixels
  inside the surface's image and farther than 1 Airy radius (of that channel) from every edge's image (shared or
  boundary; the pixel count is in the notes); ``edge / interior``: the line defect vs analytic over the RMS
  deviation in the interior, both relative to the mean reference intensity there, i.e. how much worse the error is
  on the shared edges than inside the facets (about 1: no line defect beyond the method's general error);
* ``time``: one call of the ``jax.jit``-compiled ``retina_field`` of the green channel with the vertices, the UVs,
  the wavelength and the texture traced (compile excluded, one warm-up, ``block_until_ready``), timed in
  alternation with the analytic call (``_bench.median_times``), so that ``/ analytic`` shares the machine's load.
  The sampled methods sample the FourierTexture on the host, per face, over each face's UV bounding box
  (``texels x texels``): that needs concrete UVs, so ``jax.jit`` of ``retina_field`` with a FourierTexture and
  ``method="nufft"/"fft"`` is refused (the script tries it and notes the error); the timed calls therefore take
  that per-face ``SampledTexture`` (built once by the library's own ``retina.field._sampled_texture``, exactly
  what an eager call builds) as a traced input, and the host sampling time is its own column.

Rows: ``analytic`` (the reference), ``analytic`` with ``4M`` harmonics (the converged series: its deviation is the
reference's truncation error), ``analytic`` with the default line filter (a control: the filter's damage to an
exact image), ``nufft`` (eps 1e-6, 1e-9; texels 128, 256), ``fft`` (pad 2, 4, 8; texels 128, 256; linear
interpolation, ``order=1``), and ``fft`` with ``wm.LineFilter()`` (defaults ``width = 2/l_k``, ``core = 4/l_min``
in the retina-space facet's own frequencies) and two explicit settings, at texels 256 pad 2 (and the default at
pad 8). Quick: texels 128 only, eps 1e-6, pads 2 and 4, the default filter and one explicit one.

**2. Throughput of the analytic facet kernel.** ns per (facet, frequency sample) of the retina route's spectrum
(``wavemoire.retina.spectrum.surface_spectrum``, the chunked ``lax.scan`` over faces that ``retina_field`` calls,
on the 24 facets mapped to retina space and the retina grid's frequencies) for a uniform and a textured (``2M+1``
terms) surface, and of the whole ``retina_field`` call, next to arithmetic floors over the same number of elements,
timed in the same alternation: ``expi`` (the library's ``exp(i phase)``, ``_numerics.expi``) of ``a_f fx + b_f
fy`` summed over the facets (one complex exponential, two multiply-adds and an add per element), and one complex
multiply-add per element (``sum_f c_f z_f`` over a stored (F, samples) array: a memory-read floor). The textured
kernel is compared with the floors over ``F x samples x (2M+1)`` elements. Grids 128^2 and 256^2 (quick: 128^2),
complex128 and complex64 (quick: complex128).

Results go to ``curved_surface.md`` (rewritten atomically after every row) and ``curved_surface.png`` (error
against time, and the sRGB images) in ``benchmarks/results/local/`` (git-ignored), or in ``benchmarks/results/``
with ``--write-results``.

Usage::

    .venv/bin/python benchmarks/curved_surface.py [--quick] [--repeats 5] [--budget 10] [--parts methods
                                                  throughput] [--write-results]
"""

from __future__ import annotations

import gc
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # complex128: the analytic image is the reference

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import wavemoire as wm  # noqa: E402
from wavemoire._grid import coords  # noqa: E402  (the retina grid's frequencies, as retina_field forms them)
from wavemoire._numerics import expi  # noqa: E402  (the floor's complex exponential)
from wavemoire.retina.field import _sampled_texture  # noqa: E402  (the host-side per-face sampling)
from wavemoire.retina.spectrum import surface_spectrum  # noqa: E402  (the retina route's spectrum)

from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
    script_args, Report, Timing, compile_jit, fmt_spread, fmt_time, md_table, median_times, output_dir, pyplot,
    sampling_notes, save_plot, time_jit,
)

# The scene
WIDTH, HEIGHT, RADIUS, CELLS = 6e-3, 4.5e-3, 12e-3, (3, 4)  # 24 facets
DISTANCE, PUPIL = 1.0, 3e-3
PERIOD = 300e-6  # stripe period on the surface (m): 5 um on the retina
DUTY = 1 / 3
N, DR = 128, 1e-6  # retina grid
CHANNELS = ("R", "G", "B")
TIMED = 1  # the green channel is timed
DEFECT = {"margin": 1.0, "offset": 1.0}  # line_defect's margin and offset (Airy radii): see the docstring


@dataclass
class Config:
    quick: bool
    harmonics: int  # M
    converged: int  # M of the converged reference
    texels: tuple[int, ...]
    eps: tuple[float, ...]
    pads: tuple[int, ...]
    filters: tuple  # (label, LineFilter) at the filter texels / pad 2
    filter_pad8: bool
    grids: tuple[int, ...]  # throughput grids
    dtypes: tuple[str, ...]


def config(quick: bool) -> Config:
    if quick:
        return Config(True, 6, 12, (128,), (1e-6,), (2, 4),
                      (("LineFilter()", wm.LineFilter()), ("width 2e4, core 5e4", wm.LineFilter(width=2e4, core=5e4))),
                      False, (128,), ("complex128",))
    return Config(False, 6, 24, (128, 256), (1e-6, 1e-9), (2, 4, 8),
                  (("LineFilter()", wm.LineFilter()), ("width 2e4, core 5e4", wm.LineFilter(width=2e4, core=5e4)),
                   ("width 1e5, core 1e5", wm.LineFilter(width=1e5, core=1e5))),
                  True, (128, 256), ("complex128", "complex64"))


# --------------------------------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------------------------------


def stripes(channel: int, harmonics: int) -> wm.FourierTexture:
    """Vertical stripes of period PERIOD, duty 1/3, offset channel * PERIOD / 3, harmonics |m| <= ``harmonics``."""
    m = np.arange(-harmonics, harmonics + 1)
    offset = channel * PERIOD / 3
    coef = DUTY * np.sinc(m * DUTY) * np.exp(-2j * np.pi * m * offset / PERIOD)
    return wm.FourierTexture(jnp.asarray(coef), jnp.asarray(np.stack([m / PERIOD, np.zeros(m.shape)], axis=-1)))


@dataclass
class Scene:
    mesh: object
    eye: wm.Eye
    surfaces: list  # per channel, textured with M harmonics
    converged: list  # per channel, 4M (quick 2M) harmonics
    wavelengths: tuple

    @property
    def base(self) -> wm.Surface:
        return self.surfaces[TIMED]


def scene(cfg: Config) -> Scene:
    mesh = wm.cylindrical_cap(WIDTH, HEIGHT, RADIUS, *CELLS)
    eye = wm.Eye(PUPIL, DISTANCE)
    surfaces = [wm.Surface.from_mesh(mesh, texture=stripes(c, cfg.harmonics)) for c in range(3)]
    converged = [wm.Surface.from_mesh(mesh, texture=stripes(c, cfg.converged)) for c in range(3)]
    return Scene(mesh, eye, surfaces, converged, tuple(wm.RGB_WAVELENGTHS))


def airy(lam: float, eye: wm.Eye) -> float:
    return 1.22 * lam * float(eye.eye_length) / PUPIL


def interior_mask(sc: Scene, lam: float) -> np.ndarray:
    """Pixels inside the surface's image and farther than one Airy radius from every edge's image."""
    s = sc.base
    pos = np.asarray(wm.image_positions(s.vertices, sc.eye, DISTANCE)[0])  # (V, 2) as (y, x), metres
    y = np.asarray(coords(N, DR))
    py, px = np.meshgrid(y, y, indexing="ij")
    p = np.stack([py, px], axis=-1).reshape(-1, 2)
    inside = np.zeros(len(p), bool)
    edges = set()
    for face in s.faces:
        a, b, c = pos[face]

        def side(u, v):
            return (v[0] - u[0]) * (p[:, 1] - u[1]) - (v[1] - u[1]) * (p[:, 0] - u[0])

        d1, d2, d3 = side(a, b), side(b, c), side(c, a)
        inside |= ((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0))
        for k in range(3):
            i, j = int(face[k]), int(face[(k + 1) % 3])
            edges.add((min(i, j), max(i, j)))
    gap = np.full(len(p), np.inf)
    for i, j in edges:
        a, ab = pos[i], pos[j] - pos[i]
        t = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
        gap = np.minimum(gap, np.linalg.norm(p - a - t[:, None] * ab, axis=-1))
    return (inside & (gap > airy(lam, sc.eye))).reshape(N, N)


# --------------------------------------------------------------------------------------------------------------------
# Part 1: methods against the analytic image
# --------------------------------------------------------------------------------------------------------------------


@dataclass
class Row:
    family: str  # analytic / converged / nufft / fft / fft+filter / analytic+filter
    label: str
    texels: int | None
    defect: list = field(default_factory=list)  # per channel
    rel: list = field(default_factory=list)
    time: Timing | None = None


def renderer(method: str, sc: Scene, **opts):
    """``retina_field`` of a surface rebuilt from traced (vertices, uv, wavelength, texture)."""
    base = sc.base

    def render(vertices, uv, lam, texture):
        s = wm.Surface(vertices, base.faces, uv=uv, texture=texture, topology=base.topology)
        return wm.retina_field(s, sc.eye, lam, DISTANCE, (N, N), DR, method=method, **opts).values

    return render


def short(label: str) -> str:
    """A short plot label of a row's setting."""
    out = label.split(":")[0].replace("texels ", "t").replace("pad ", "p").replace("eps ", "")
    out = out.replace(", LineFilter()", " LF").replace("LineFilter()", "LF").replace(" (control)", "")
    out = out.replace("width ", "LF w").replace(", core ", "/c").replace(", LF", " LF").replace(", ", " ")
    return out.split(" (")[0]


def triple(xs, fmt="{:.2e}") -> str:
    return " / ".join("-" if x is None else fmt.format(x) for x in xs)


def part_methods(cfg: Config, sc: Scene, repeats: int, budget: float, report: Report, data: dict) -> None:
    eye = sc.eye
    lams = sc.wavelengths
    report.section(
        "1. Methods against the analytic image",
        "Each row: `retina_field` of the three channels (R / G / B in each cell: "
        f"{', '.join(f'{lam * 1e9:.0f}' for lam in lams)} "
        f"nm, each with its own texture), against the analytic image of the same texture ({2 * cfg.harmonics + 1} "
        "harmonics). Line defect: `wm.line_defect(..., margin=1, offset=1)` with `reference` = the analytic image "
        "(RMS deviation along the shared edges' images over the reference's mean there, worst of the shared edges) "
        "and without (edge against its sides: on stripes, mostly the texture itself; compare with the analytic "
        "row). rel L2: over the whole 128 x 128 grid and over the interior (inside the image, > 1 Airy radius from "
        "every edge's image). edge / interior: line defect vs analytic over the interior's RMS deviation (both "
        "relative to the reference's mean): > 1 means the error concentrates on the shared edges. Time: one jitted "
        "call for the green channel (vertices, uv, wavelength, texture traced; compile excluded), timed in "
        "alternation with the analytic call; ns/pair = time / (24 facets x 128^2 samples). `sampling`: the host-side "
        "per-face sampling of the FourierTexture that an eager `nufft`/`fft` call does first (not in `time`: see "
        "the notes).",
    )
    headers = ["method", "setting", "line defect vs analytic", "rel L2 whole", "rel L2 interior", "edge / interior",
               "line defect, no reference", "time (ms)", "spread", "x", "/ analytic", "ns/pair", "sampling (ms)"]
    table = report.table(headers, "llllllllrrrrr")
    print("\n" + "\n".join(md_table(headers, [], "llllllllrrrrr")), flush=True)

    masks = [interior_mask(sc, lam) for lam in lams]
    report.note("Interior mask (inside the image, > 1 Airy radius from every edge's image): "
                + " / ".join(f"{int(m.sum())} px" for m in masks) + " of 128^2 (R / G / B).")

    # The reference renders, eager with check=True: the window and aliasing checks run on the real grid.
    refs = []
    with sampling_notes(report.note, "analytic reference (eager, check=True)"):
        for s, lam in zip(sc.surfaces, lams):
            refs.append(np.abs(np.asarray(wm.retina_field(s, eye, lam, DISTANCE, (N, N), DR).values)) ** 2)
    data["refs"] = refs

    def args_of(c, texture=None, surface=None):
        s = surface or sc.surfaces[c]
        return (s.vertices, s.uv, jnp.asarray(lams[c]), s.texture if texture is None else texture)

    # The analytic call, compiled once: every row's time is in alternation with it.
    ana = compile_jit(renderer("analytic", sc), args_of(TIMED))
    t0 = time.perf_counter()
    jax.block_until_ready(ana(*args_of(TIMED)))
    ana_warm = time.perf_counter() - t0
    ana_call = lambda: jax.block_until_ready(ana(*args_of(TIMED)))  # noqa: E731

    report.note("`line_defect` with its default margin (8 Airy radii from the image of the outer boundary) keeps no "
                "point of any shared edge on this scene (the facets' images are only ~25 um across) and refuses it, "
                "hence margin=1, offset=1 throughout.")

    # The sampled textures, per (channel, texels), as the eager call builds them; the host time of the green one.
    sampled, sampling_ms = {}, {}
    for texels in cfg.texels:
        for c, s in enumerate(sc.surfaces):
            t0 = time.perf_counter()
            sampled[c, texels] = _sampled_texture("retina_field", s, s.face_uv(), texels)
            jax.block_until_ready(sampled[c, texels].values)
            if c == TIMED:
                sampling_ms[texels] = (time.perf_counter() - t0) * 1e3

    # Does jit of a sampled method with the FourierTexture work? (the UVs a closure constant: the kindest case)
    uv_const = np.asarray(sc.base.uv)

    def fft_fourier(vertices, lam, texture):
        s = wm.Surface(vertices, sc.base.faces, uv=uv_const, texture=texture, topology=sc.base.topology)
        return wm.retina_field(s, eye, lam, DISTANCE, (N, N), DR, method="fft", pad=2).values

    try:
        compile_jit(fft_fourier, (sc.base.vertices, jnp.asarray(lams[TIMED]), sc.base.texture))
        report.note("`jax.jit` of `retina_field(method='fft')` with a FourierTexture compiled (the sampling is then "
                    "part of the compiled call); the timed rows still take the precomputed SampledTexture.")
    except Exception as exc:  # noqa: BLE001
        msg = f"{type(exc).__name__}: {exc}".splitlines()[0]
        report.note(f"`jax.jit` of `retina_field(method='nufft'/'fft')` with the FourierTexture fails: \"{msg}\" "
                    f"(tried with only the vertices, the wavelength and the texture traced and the UVs a numpy "
                    f"constant: the UVs are still indexed per face inside the trace, so they are not concrete there). "
                    f"The "
                    f"timed nufft/fft rows take the per-face SampledTexture precomputed on the host "
                    f"(`retina.field._sampled_texture`, identical to what an eager call builds) as a traced input; "
                    f"its host time is the `sampling` column.")

    rows = []
    rows.append(("analytic", "analytic", f"M = {cfg.harmonics} ({2 * cfg.harmonics + 1} terms): the reference", None,
                 {}, None))
    rows.append(("converged", "analytic", f"M = {cfg.converged} ({2 * cfg.converged + 1} terms): converged series",
                 None, {}, "converged"))
    for label, lf in cfg.filters:
        rows.append(("analytic+filter", "analytic", f"{label} (control)", None, {"line_filter": lf}, None))
    for texels in cfg.texels:
        for eps in cfg.eps:
            rows.append(("nufft", "nufft", f"eps {eps:g}, texels {texels}", texels, {"eps": eps}, None))
    for texels in cfg.texels:
        for pad in cfg.pads:
            rows.append(("fft", "fft", f"pad {pad}, texels {texels}", texels, {"pad": pad}, None))
    ft = max(cfg.texels)
    for label, lf in cfg.filters:
        rows.append(("fft+filter", "fft", f"pad 2, texels {ft}, {label}", ft, {"pad": 2, "line_filter": lf}, None))
    if cfg.filter_pad8:
        rows.append(("fft+filter", "fft", f"pad 8, texels {ft}, LineFilter()", ft,
                     {"pad": 8, "line_filter": wm.LineFilter()}, None))

    data["rows"], data["images"] = [], {}
    for i, (family, method, label, texels, opts, which) in enumerate(rows):
        report.flush(progress=f"part 1: row {i + 1} of {len(rows)} ({method}, {label})")
        gc.collect()
        t_row = time.perf_counter()
        try:
            fn = renderer(method, sc, **opts)
            if which == "converged":
                cargs = [args_of(c, surface=sc.converged[c]) for c in range(3)]
            elif texels is not None:
                cargs = [args_of(c, texture=sampled[c, texels]) for c in range(3)]
            else:
                cargs = [args_of(c) for c in range(3)]
            with sampling_notes(report.note, f"{method} {label}"):
                reuse = method == "analytic" and not opts and which is None
                compiled = ana if reuse else compile_jit(fn, cargs[TIMED])
                images, warm = [], 0.0
                for c in range(3):
                    t0 = time.perf_counter()
                    out = jax.block_until_ready(compiled(*cargs[c]))
                    if c == TIMED:
                        warm = time.perf_counter() - t0
                    images.append(np.abs(np.asarray(out)) ** 2)
                call = lambda compiled=compiled, a=cargs[TIMED]: jax.block_until_ready(compiled(*a))  # noqa: E731
                (tm, n, sp), (ta, _, _) = median_times([call, ana_call], repeats, budget, [warm, ana_warm])
            timing = Timing(tm, n, sp)
            defect, defect_free, rel_all, rel_in, ratio_ei = [], [], [], [], []
            for c in range(3):
                I, R, m = images[c], refs[c], masks[c]
                s, lam = sc.surfaces[c], lams[c]
                d = wm.line_defect(I, s, eye, lam, DISTANCE, DR, reference=R, **DEFECT)
                defect.append(d)
                defect_free.append(wm.line_defect(I, s, eye, lam, DISTANCE, DR, **DEFECT))
                rel_all.append(float(np.linalg.norm(I - R) / np.linalg.norm(R)))
                rel_in.append(float(np.linalg.norm((I - R)[m]) / np.linalg.norm(R[m])))
                rms_in = float(np.sqrt(np.mean((I - R)[m] ** 2)) / np.mean(R[m]))
                ratio_ei.append(d / rms_in if rms_in > 0 else None)
            is_ref = family == "analytic"
            table.add(f"`{method}`", label, triple(defect), triple(rel_all), triple(rel_in),
                      "-" if is_ref else triple(ratio_ei, "{:.2g}"), triple(defect_free),
                      fmt_time(timing), fmt_spread(timing), n, f"{tm / ta:.2f}",
                      f"{tm / (24 * N * N) * 1e9:.1f}", "-" if texels is None else f"{sampling_ms[texels]:.0f}")
            print(f"| `{method}` | {label} | {triple(defect)} | {triple(rel_all)} | {triple(rel_in)} | "
                  f"{'-' if is_ref else triple(ratio_ei, '{:.2g}')} | {triple(defect_free)} | {fmt_time(timing)} | "
                  f"{fmt_spread(timing)} | {n} | {tm / ta:.2f} | {tm / (24 * N * N) * 1e9:.1f} | "
                  f"{'-' if texels is None else f'{sampling_ms[texels]:.0f}'} |  ({time.perf_counter() - t_row:.0f} s)",
                  flush=True)
            data["rows"].append(dict(family=family, label=f"{method} {label}", short=short(label), texels=texels,
                                     time=tm, speed=tm / ta, defect=max(defect), rel=max(rel_all),
                                     interior=max(rel_in)))
            if family in ("analytic", "nufft", "fft", "fft+filter"):
                data["images"].setdefault(family, (f"{method} {label}", images))
                if family == "fft" and "pad 2" in label and texels == max(cfg.texels):
                    data["images"]["fft"] = (f"{method} {label}", images)
                if family == "nufft" and texels == max(cfg.texels):
                    data["images"]["nufft"] = (f"{method} {label}", images)
        except Exception as exc:  # a failing method must not cost the rest
            msg = f"{type(exc).__name__}: {exc}".replace("\n", " ").replace("|", "/")[:300]
            table.add(f"`{method}`", label, f"**failed**: {msg}", *["-"] * (len(headers) - 3))
            print(f"| `{method}` | {label} | **failed**: {msg} |", flush=True)
        report.flush(plot=True)


# --------------------------------------------------------------------------------------------------------------------
# Part 2: throughput of the analytic facet kernel
# --------------------------------------------------------------------------------------------------------------------


def retina_space(sc: Scene, rd) -> np.ndarray:
    """The 24 facets mapped to retina space roughly as the retina route maps them (lateral magnification -d/L,
    depth by its square): the kernels' cost does not depend on the values, only their realism."""
    v = np.asarray(sc.base.face_vertices(), float)
    m = float(sc.eye.eye_length) / DISTANCE
    return np.stack([-m * v[..., 0], -m * v[..., 1], m**2 * v[..., 2]], axis=-1).astype(rd)


def throughput_cases(cfg: Config, sc: Scene, n: int, dtype: str, rng):
    """``[(name, elements, function, host args)]`` of part 2 on an ``n x n`` grid in ``dtype``."""
    terms = 2 * cfg.harmonics + 1
    F = sc.base.faces.shape[0]
    lam = np.float64(sc.wavelengths[TIMED])
    rd = np.float64 if dtype == "complex128" else np.float32
    cd = np.dtype(dtype)
    v = retina_space(sc, rd)
    uv = np.asarray(sc.base.face_uv(), rd)
    tex = sc.base.texture
    coef, freq = np.asarray(tex.coefficients).astype(cd), np.asarray(tex.frequencies, rd)
    amp = np.ones(F, cd)
    shared = sc.base.topology.shared
    f = np.asarray(coords(n, 1 / (n * DR)), rd)
    FX, FY = np.broadcast_to(f[None, :], (n, n)).copy(), np.broadcast_to(f[:, None], (n, n)).copy()
    zhat = np.asarray([0.0, 0.0, 1.0], rd)

    def uniform(v, FX, FY, lam, amp):
        return surface_spectrum(v, None, amp, shared, None, "analytic", FX, FY, lam, zhat, None)

    def textured(v, uv, FX, FY, lam, amp, coef, freq):
        return surface_spectrum(v, uv, amp, shared, wm.FourierTexture(coef, freq), "analytic", FX, FY, lam,
                                zhat, None)

    base = sc.base
    # An Eye in the same dtype: a float64 Eye promotes a float32 surface's retina_field to complex128.
    eye = wm.Eye(rd(PUPIL), rd(DISTANCE), rd(float(sc.eye.eye_length)))

    def whole(vertices, uv, lam, coef, freq):
        s = wm.Surface(vertices, base.faces, uv=uv, texture=wm.FourierTexture(coef, freq),
                       topology=base.topology)
        return wm.retina_field(s, eye, lam, DISTANCE, (n, n), DR).values

    def whole_uniform(vertices, lam):
        s = wm.Surface(vertices, base.faces, topology=base.topology)
        return wm.retina_field(s, eye, lam, DISTANCE, (n, n), DR).values

    def floor_expi(a, b, fx, fy):  # the facets on the minor axis: XLA fuses the reduction (no stored array)
        phase = (2 * np.pi) * (fx[:, None] * a[None, :] + fy[:, None] * b[None, :])
        return jnp.sum(expi(phase, cd), axis=1)

    def floor_cmadd(c, z):
        return jnp.einsum("f,fk->k", c, z)

    samples = n * n
    ab = [rng.uniform(-20e-6, 20e-6, k).astype(rd) for k in (F, F)]
    abk = [rng.uniform(-20e-6, 20e-6, F * terms).astype(rd) for _ in range(2)]
    fxf, fyf = FX.reshape(-1), FY.reshape(-1)
    c1, ck = rng.normal(size=F).astype(cd), rng.normal(size=F * terms).astype(cd)
    z1 = (rng.normal(size=(F, samples)) + 1j * rng.normal(size=(F, samples))).astype(cd)
    zk = (rng.normal(size=(F * terms, samples)) + 1j * rng.normal(size=(F * terms, samples))).astype(cd)
    wv = np.asarray(base.vertices, rd)
    wuv = np.asarray(base.uv, rd)
    lam_r = rd(lam)
    cases = [
        ("surface_spectrum uniform", F * samples, uniform, (v, FX, FY, lam_r, amp)),
        ("surface_spectrum textured", F * samples * terms, textured, (v, uv, FX, FY, lam_r, amp, coef, freq)),
        ("retina_field uniform", F * samples, whole_uniform, (wv, lam_r)),
        ("retina_field textured", F * samples * terms, whole, (wv, wuv, lam_r, coef, freq)),
        ("floor expi", F * samples, floor_expi, (*ab, fxf, fyf)),
        ("floor expi x terms", F * samples * terms, floor_expi, (*abk, fxf, fyf)),
        ("floor cmadd", F * samples, floor_cmadd, (c1, z1)),
        ("floor cmadd x terms", F * samples * terms, floor_cmadd, (ck, zk)),
    ]
    return cases


def part_throughput(cfg: Config, sc: Scene, repeats: int, budget: float, report: Report, data: dict) -> None:
    report.section(
        "2. Throughput of the analytic facet kernel",
        "ns per (facet, frequency sample) of the retina route's spectrum (`retina.spectrum.surface_spectrum`: the "
        "chunked `lax.scan` over the 24 faces that `retina_field` calls, the faces mapped to retina space, the "
        f"retina grid's frequencies), uniform and textured ({2 * cfg.harmonics + 1} terms, per term: ns / (facet x "
        "sample x terms)), and of the whole `retina_field` call (spectrum, pupil, DFT, chirp), against floors over "
        "the same element counts, all jitted with the inputs traced and timed in alternation: `expi` = "
        "`sum_f expi(2pi (a_f fx + b_f fy))` (one complex exponential of a formed phase per element), `cmadd` = "
        "`sum_f c_f z_f` over a stored complex (F, samples) array (one complex multiply-add per element, read "
        "from memory). The textured kernel's floors are over F x samples x terms elements. `/ expi`, `/ cmadd`: "
        "the kernel's ns per element over the floor's.",
    )
    headers = ["kernel", "dtype", "grid", "elements", "time (ms)", "spread", "x", "ns/element", "floor expi (ns)",
               "floor cmadd (ns)", "/ expi", "/ cmadd"]
    table = report.table(headers, "lllrrrrrrrrr")
    print("\n" + "\n".join(md_table(headers, [], "lllrrrrrrrrr")), flush=True)
    rng = np.random.default_rng(7)
    data["throughput"] = []
    for n in cfg.grids:
        for dtype in cfg.dtypes:
            report.flush(progress=f"part 2: {n}^2, {dtype}")
            gc.collect()
            cases = throughput_cases(cfg, sc, n, dtype, rng)
            for name, _, fn, args in cases:
                out = jax.eval_shape(fn, *(jnp.asarray(x) for x in args)).dtype
                if out != np.dtype(dtype):
                    report.note(f"part 2: `{name}` in {dtype} returns {out}", flush=True)
            with sampling_notes(report.note, f"throughput {n}^2 {dtype}"):
                timings = time_jit([(fn, tuple(jnp.asarray(a) for a in args)) for _, _, fn, args in cases],
                                   repeats, budget)
            sizes = [(name, el) for name, el, _, _ in cases]
            del cases  # the stored floor arrays
            per = {name: t.median_s / el * 1e9 for (name, el), t in zip(sizes, timings)}
            for (name, el), t in zip(sizes, timings):
                if name.startswith("floor"):
                    continue
                k = " x terms" if "textured" in name else ""
                fe, fc = per["floor expi" + k], per["floor cmadd" + k]
                table.add(f"`{name}`", dtype, f"{n}^2", f"{el:,}", fmt_time(t), fmt_spread(t), t.repeats,
                          f"{per[name]:.2f}", f"{fe:.2f}", f"{fc:.2f}", f"{per[name] / fe:.1f}",
                          f"{per[name] / fc:.1f}")
                print(f"| `{name}` | {dtype} | {n}^2 | {el:,} | {fmt_time(t)} | {fmt_spread(t)} | {t.repeats} | "
                      f"{per[name]:.2f} | {fe:.2f} | {fc:.2f} | {per[name] / fe:.1f} | {per[name] / fc:.1f} |",
                      flush=True)
                data["throughput"].append((f"{name} {dtype} {n}^2", per[name] / fe, per[name] / fc))


# --------------------------------------------------------------------------------------------------------------------
# Plot
# --------------------------------------------------------------------------------------------------------------------

STYLE = {"analytic": ("k", "*"), "converged": ("grey", "*"), "analytic+filter": ("C4", "P"), "nufft": ("C0", "o"),
         "fft": ("C1", "s"), "fft+filter": ("C3", "^")}


def plot(data: dict, wavelengths, path: Path) -> None:
    rows = data.get("rows") or []
    if not rows:
        return
    plt = pyplot()
    images = data.get("images", {})
    order = [k for k in ("analytic", "nufft", "fft", "fft+filter") if k in images]
    fig = plt.figure(figsize=(13, 11.5))
    gs = fig.add_gridspec(3, max(len(order), 2), height_ratios=[1.25, 1, 1])
    half = max(len(order), 2) // 2
    axes = [fig.add_subplot(gs[0, :half]), fig.add_subplot(gs[0, half:])]
    floor = 1e-7
    for ax, key, ylabel in ((axes[0], "defect", "line defect vs analytic (worst of R, G, B)"),
                            (axes[1], "rel", "relative L2 of the intensity vs analytic (worst of R, G, B)")):
        seen = set()
        for r in rows:
            if r["family"] == "analytic":
                continue
            colour, marker = STYLE[r["family"]]
            filled = r["texels"] is None or r["texels"] >= 256
            lab = r["family"] if r["family"] not in seen else None
            seen.add(r["family"])
            ax.plot(r["speed"], max(r[key], floor), marker, color=colour, mfc=colour if filled else "none",
                    ms=8, ls="none", label=lab)
            ax.annotate(r["short"], (r["speed"], max(r[key], floor)), fontsize=6, xytext=(3, 3),
                        textcoords="offset points")
        ana = [r for r in rows if r["family"] == "analytic"]
        if ana:
            ax.axvline(1.0, color="k", ls=":", lw=1,
                       label=f"analytic, the reference ({ana[0]['time'] * 1e3:.0f} ms in its own row)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("time of one jitted retina_field call (green) / the analytic call's, timed in alternation")
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_title("open markers: texels 128, filled: 256", fontsize=8)
    for j, key in enumerate(order):
        label, imgs = images[key]
        ax = fig.add_subplot(gs[1, j])
        ax.imshow(wm.srgb(np.stack(imgs), wavelengths), extent=[-N / 2 * DR * 1e6, N / 2 * DR * 1e6] * 2,
                  origin="lower")
        ax.set_title(f"sRGB: {label}", fontsize=8)
        ax.tick_params(labelsize=6)
        # Green channel: the analytic intensity itself, then each method's deviation from it (same scale).
        ax = fig.add_subplot(gs[2, j])
        ref = data["refs"][TIMED]
        extent = [-N / 2 * DR * 1e6, N / 2 * DR * 1e6] * 2
        if key == "analytic":
            im = ax.imshow(ref / ref.max(), extent=extent, origin="lower", cmap="gray")
            ax.set_title("green intensity / max (analytic)", fontsize=8)
        else:
            scale = 0.3 * ref.max()
            im = ax.imshow((imgs[TIMED] - ref) / ref.max(), extent=extent, origin="lower", cmap="RdBu_r",
                           vmin=-scale / ref.max(), vmax=scale / ref.max())
            ax.set_title("green: (I - I_analytic) / max I_analytic", fontsize=8)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02).ax.tick_params(labelsize=6)
        ax.set_xlabel("retina x (um)", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.suptitle(f"24-facet curved surface with RGB stripes at {DISTANCE:g} m: error against time "
                 f"(JAX {jax.default_backend()}, complex128)", fontsize=10)
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


# --------------------------------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------------------------------

PARTS = {"methods": part_methods, "throughput": part_throughput}


def main(argv=None) -> None:
    ap = script_args(__doc__, PARTS, "fewer settings (texels 128, eps 1e-6, pads 2 4, two filters, converged M = 12), "
                         "throughput at 128^2 complex128 only, 3 repeats", budget=(10.0, 3.0))
    args = ap.parse_args(argv)
    cfg = config(args.quick)
    repeats = args.repeats or (3 if args.quick else 5)
    budget = args.budget or (3.0 if args.quick else 10.0)

    import jax_finufft
    from _bench import _version  # its version in the machine line

    sc = scene(cfg)
    data: dict = {}
    report = Report(output_dir(args), "curved_surface",
                    "Curved textured surface seen by the eye: line defects, error and time of the facet methods",
                    plot=lambda p: plot(data, sc.wavelengths, p),
                    machine=[f"jax-finufft {_version('jax-finufft', jax_finufft)}"], argv=argv)
    red = airy(sc.wavelengths[0], sc.eye)
    report.text(
        f"Scene: `wm.cylindrical_cap({WIDTH * 1e3:g} mm, {HEIGHT * 1e3:g} mm, radius {RADIUS * 1e3:g} mm, "
        f"{CELLS[0]}, {CELLS[1]})` ({sc.base.faces.shape[0]} facets, {sc.base.topology.n_shared} shared edges), "
        f"`wm.Eye({PUPIL * 1e3:g} mm, focus {DISTANCE:g} m)` on the axis at {DISTANCE:g} m, route `retina`. Texture "
        f"per channel c = R, G, B ({', '.join(f'{l * 1e9:.0f}' for l in sc.wavelengths)} nm): vertical stripes, "
        f"period {PERIOD * 1e6:g} um ({PERIOD * float(sc.eye.eye_length) / DISTANCE * 1e6:.2g} um on the retina), "
        f"duty 1/3, offset c p/3, `FourierTexture` with |m| <= {cfg.harmonics}. Retina grid {N} x {N} at "
        f"{DR * 1e6:g} um for all channels (image {WIDTH * float(sc.eye.eye_length) / DISTANCE * 1e6:.0f} x "
        f"{HEIGHT * float(sc.eye.eye_length) / DISTANCE * 1e6:.0f} um; Airy radius {red * 1e6:.1f} um at 632 nm, "
        f"{airy(sc.wavelengths[2], sc.eye) * 1e6:.1f} um at 473 nm). complex128 throughout part 1. Times: medians "
        f"of up to {repeats} calls (x = calls timed; fewer when a group would exceed {budget:g} s), spread = "
        f"(max - min) / median, on a shared 2-core machine: compare ratios, not absolute times. See the docstring "
        f"of `benchmarks/curved_surface.py` for the definitions.", flush=False)
    report.run(args.parts, lambda part: PARTS[part](cfg, sc, repeats, budget, report, data), plot=True)
    print(f"\nwrote {report.written()}")


if __name__ == "__main__":
    sys.exit(main())
