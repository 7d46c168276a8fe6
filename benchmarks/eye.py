"""The eye model ``wm.cdfr`` (cascaded Fresnel transform): error against run time, each error measured against a
reference that does not use cdfr.

1. Unit magnification (L = d = 16.7 mm), a Gaussian object: ``cdfr`` (on a 2 mm window and on the widest one its
   object-side chirp allows) and the library's same-grid route (``asm`` x thin lens x pupil x ``asm``), in float64
   and float32, against that route (non-paraxial) and its ``fresnel_transfer`` twin (paraxial) on a fine grid.
2. A point source at 0.3 m: cdfr's in-focus point-spread function against the Airy pattern.

Methods are jitted with the field traced, compile excluded, timed in alternation (``_bench.time_jit``); errors come
from the warm-up's output. Definitions: the section texts of ``eye.md``; ``eye.png`` plots error against time.
"""

from __future__ import annotations

import math
import os
import time
from functools import partial

import jax

jax.config.update("jax_enable_x64", True)  # float64 references; float32 runs get complex64 inputs

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.special import j1, jn_zeros  # noqa: E402

import wavemoire as wm  # noqa: E402
from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
    fmt_e, fmt_spread, fmt_time, helpers, pyplot, rel_l2, run_parts, sampling_notes, save_plot, time_jit,
)

WAVELENGTH = 550e-9  # (m)
EYE_LENGTH = wm.DEFAULT_EYE_LENGTH  # d (m)

# Problem 1: unit magnification.
L1 = EYE_LENGTH  # object distance (m), = d
PUPIL1 = 0.5e-3  # (m)
WINDOW1 = 2e-3  # object window of the references, of "cdfr [2 mm]" and of the asm route (m)
W0 = 30e-6  # 1/e radius of the Gaussian amplitude (m)
OFFSET = (-12e-6, 20e-6)  # (y0, x0) of the Gaussian (m)

# Problem 2: a point source at reading distance.
L2 = 0.3  # (m)
PUPIL2 = 3e-3  # (m)
DR2 = 0.25e-6  # retina pitch (m)
RING = 4  # compare up to this dark ring of the Airy pattern
R_RING = jn_zeros(1, RING)[-1] * WAVELENGTH * EYE_LENGTH / (np.pi * PUPIL2)  # its radius on the retina (m)

PRECISIONS = {"float64": np.complex128, "float32": np.complex64}

# Eye focal lengths (m), computed once on the host (in float64) so that the jitted methods see constants.
F1, F2 = (float(wm.eye_focal_length(distance, EYE_LENGTH)) for distance in (L1, L2))

NOTE = (
    "Times are medians of up to `--repeats` calls (5; `--quick` 3) of the `jax.jit`-compiled method (field traced, "
    "compile excluded, one warm-up, `block_until_ready`); all methods at one N are timed in alternation; x = calls "
    "timed; spread = (max - min) / median. float32 = complex64 input (x64 enabled, so the float64 rows are "
    "complex128).\n\n## How to read\n\n"
    "Each row is one point of an accuracy-vs-time curve (`eye.png`): lower-left is better. `I err` is the relative "
    "L2 error of the retinal intensity, `field err` that of the complex field after removing the best global phase, "
    "`phase` (rad) that phase: every kernel runs with its default `carrier=False`, so cdfr and the asm route leave "
    "out the same exp(i2pi (L + d) / lam) and the phase is their own disagreement, not the float32 rounding of 6e4 "
    "carrier cycles. `I err (paraxial ref)` is against the paraxial (`fresnel_transfer`) reference, cdfr's physics: "
    "the non-paraxial (`asm`) one differs from it by the Fresnel approximation itself (the *model floor*), below "
    "which cdfr cannot go against it whatever N, while against the paraxial one its discretisation error shows. "
    "`pupil` is the number of samples across the pupil on the method's pupil grid: for cdfr D N dx / (lam L), set "
    "by the object window, not the pitch, so at a fixed window a larger N only refines the retina pitch (the error "
    "stays flat), while the `[widest]` series grows the window with N. Problem 2's error against the Airy pattern "
    "falls about 4x per doubling of N, with the pupil sampling."
)


def refusal(rep: wm.EyeSampling) -> str:
    return "skipped: eye_sampling: " + "; ".join(p.split(";")[0] for p in rep.problems)


def gaussian(n: int, dx: float, dtype) -> np.ndarray:
    """The Gaussian object on a centred n x n grid of pitch dx (host array, computed in float64)."""
    x = helpers.centred(n, dx)
    y0, x0 = OFFSET
    return np.exp(-((x[None, :] - x0) ** 2 + (x[:, None] - y0) ** 2) / W0**2).astype(dtype)


def lens_route(u, dx: float, prop=wm.asm):
    """prop over L, thin lens, pupil, prop over d, all on the input grid (dtype follows ``u``)."""
    n = u.shape[-1]
    # check=False: at coarse grids the lens chirp is aliased at the window edge; that error is what is measured.
    lens = wm.thin_lens((n, n), dx, WAVELENGTH, F1, dtype=u.dtype, check=False)
    pupil = wm.circular_aperture((n, n), dx, PUPIL1, dtype=jnp.finfo(u.dtype).dtype)
    v = prop(u, dx, WAVELENGTH, L1) * lens * pupil
    return prop(v, dx, WAVELENGTH, EYE_LENGTH)


def cdfr1(u, dx: float, check: bool = True):
    return wm.cdfr(u, dx, WAVELENGTH, L1, EYE_LENGTH, F1, PUPIL1, check=check)[0]


def reference(ref_n: int, prop) -> tuple[np.ndarray, float]:
    """``lens_route`` with ``prop`` on the fine grid in float64, and the seconds of that call (compile included)."""
    dr = WINDOW1 / ref_n
    u = gaussian(ref_n, dr, np.complex128)
    t0 = time.perf_counter()
    v = jax.block_until_ready(jax.jit(lambda a: lens_route(a, dr, prop))(u))
    return np.asarray(v), time.perf_counter() - t0


def errors1(u: np.ndarray, k: int, ref: np.ndarray, par: np.ndarray) -> tuple[float, float, float, float]:
    """(intensity rel. L2 vs ref, field rel. L2 vs ref after the best global phase, that phase, intensity rel. L2
    vs the paraxial reference) on the samples that the centred grid of ``u``, pitch k dx_ref, shares with the
    reference grid: sample i of ``u`` is reference sample j = N_ref//2 + k (i - N//2), kept where 0 <= j < N_ref."""
    n, nr = u.shape[-1], ref.shape[-1]
    i = np.arange(n)
    j = nr // 2 + k * (i - n // 2)
    keep = (j >= 0) & (j < nr)
    a = u.astype(np.complex128)[np.ix_(i[keep], i[keep])]
    r, p = (x[np.ix_(j[keep], j[keep])] for x in (ref, par))
    return (rel_l2(np.abs(a) ** 2, np.abs(r) ** 2), rel_l2(helpers.remove_global_phase(a, r), r),
            float(np.angle(np.vdot(a, r))), rel_l2(np.abs(a) ** 2, np.abs(p) ** 2))


def refused_note(report, method: str, n: int, dx: float, k: int, ref, par, rep: wm.EyeSampling) -> None:
    """What ``check=False`` gives where eye_sampling refuses (untimed, float64), as a note."""
    e = errors1(np.asarray(cdfr1(gaussian(n, dx, np.complex128), dx, check=False)), k, ref, par)
    aliasing = any("aliases" in p for p in rep.problems + rep.warnings)
    report.note(f"problem 1, `{method}` N = {n} (refused by eye_sampling), run untimed with check=False in float64: "
                f"intensity rel. L2 {e[0]:.2e} vs the asm reference, {e[3]:.2e} vs the paraxial one (the Gaussian "
                "vanishes long before the window edges, where the object chirp is under-sampled"
                + ("; the aliasing criterion is about the intensity between samples, which an error taken at the "
                   "samples does not see" if aliasing else "") + ").")


def unit_size(n: int, ref, par, repeats: int, budget: float, report, table, curves: dict) -> None:
    """Problem 1 at grid size ``n``: every method and precision timed in alternation, one row each."""
    ref_n = ref.shape[-1]
    dr = WINDOW1 / ref_n
    k_fixed = ref_n // n
    # the widest window the object-side chirp allows at a multiple k of the reference pitch: N (k dr)^2 <= lam L
    k_wide = max(1, math.floor(math.sqrt(WAVELENGTH * L1 / n) / dr * (1 + 1e-12)))
    rows, cases = [], []  # rows: (method, precision, dx, pupil samples, note, index into cases or None)
    for method, k in (("cdfr [2 mm]", k_fixed), ("cdfr [widest]", k_wide), ("asm route", k_fixed)):
        dx = k * dr
        asm = method == "asm route"
        rep = wm.eye_sampling((n, n), dx, WAVELENGTH, L1, EYE_LENGTH, F1, PUPIL1)
        pupil = PUPIL1 / dx if asm else rep.pupil_samples  # the asm route's pupil grid is the object grid
        if not asm and not rep.ok:
            refused_note(report, method, n, dx, k, ref, par, rep)
            rows += [(method, prec, dx, pupil, refusal(rep), None) for prec in PRECISIONS]
            continue
        fn = partial(lens_route, dx=dx) if asm else partial(cdfr1, dx=dx)
        note = "same grid as cdfr [2 mm]" if method == "cdfr [widest]" and k == k_fixed else ""
        for prec, dtype in PRECISIONS.items():
            rows.append((method, prec, dx, pupil, note, len(cases)))
            cases.append((fn, gaussian(n, dx, dtype), k))
    timings, outputs = time_jit([(fn, (jnp.asarray(u0),)) for fn, u0, _ in cases], repeats, budget, outputs=True)
    for method, prec, dx, pupil, note, i in rows:
        t, errs = None, (None,) * 4
        if i is not None:
            t, out, (_, u0, k) = timings[i], outputs[i], cases[i]
            assert out.dtype == u0.dtype, (method, out.dtype, u0.dtype)
            errs = errors1(out, k, ref, par)
            curves.setdefault((0, method, prec), []).append((t.median_s, errs[0], n))
            if method != "asm route":
                curves.setdefault((1, method, prec), []).append((t.median_s, errs[3], n))
        table.add(n, f"`{method}`", prec, f"{n * dx * 1e3:.3g}", f"{dx * 1e6:.4g}", f"{pupil:.0f}", fmt_time(t),
                  fmt_spread(t), None if t is None else t.repeats, fmt_e(errs[0]), fmt_e(errs[1]),
                  fmt_e(errs[2], True), fmt_e(errs[3]), note)


def part_unit(args, repeats, budget, report, data):
    ref_n = 1024 if args.quick else 4096
    with sampling_notes(report.note, f"references N={ref_n}"):
        (ref, ref_s), (par, par_s) = (reference(ref_n, prop) for prop in (wm.asm, wm.fresnel_transfer))
    data["floor"] = rel_l2(np.abs(par) ** 2, np.abs(ref) ** 2)
    report.section(
        "1. Unit magnification (L = d = 16.7 mm), Gaussian object",
        f"lambda = {WAVELENGTH * 1e9:g} nm, pupil {PUPIL1 * 1e3:g} mm, in focus; Gaussian amplitude "
        f"exp(-|x - x0|^2 / w^2), w = {W0 * 1e6:g} um, x0 = (y, x) = ({OFFSET[0] * 1e6:g}, {OFFSET[1] * 1e6:g}) um. "
        f"References: float64, window {WINDOW1 * 1e3:g} mm, N_ref = {ref_n} (pitch {WINDOW1 / ref_n * 1e6:.4g} um); "
        f"one call each, compile included: asm route {ref_s:.1f} s, fresnel_transfer route {par_s:.1f} s. **Model "
        f"floor** (intensity rel. L2, paraxial vs non-paraxial reference): {fmt_e(data['floor'])}. The `asm route` "
        "rows are the reference's own convergence (about 4-5x per doubling of N), so the reference's error lies well "
        "below their smallest value.",
        "",
        "Methods, in float64 and float32: `cdfr [2 mm]` (dx = 2 mm / N; the N `eye_sampling` refuses are not run, "
        "their untimed `check=False` errors are in the notes), `cdfr [widest]` (the widest window the object-side "
        "chirp allows, N dx^2 <= lam L, at dx = k dx_ref, k = floor(sqrt(lam L / N) / dx_ref)) and the `asm route` "
        "at dx = 2 mm / N. Errors are on the samples a method's grid shares with the reference's (a wider window is "
        "cropped to it: it holds all but ~2e-7 of the retinal energy).",
    )
    table = report.table(["N", "method", "precision", "window (mm)", "dx (um)", "pupil", "time (ms)", "spread", "x",
                          "I err", "field err", "phase (rad)", "I err (paraxial ref)", "note"], "rll" + "r" * 10 + "l")
    for n in (128, 256, 512) if args.quick else (128, 256, 512, 1024, 2048):
        with sampling_notes(report.note, f"problem 1 N={n}"):
            unit_size(n, ref, par, repeats, budget, report, table, data.setdefault("curves", {}))


def airy_size(n: int, repeats: int, budget: float, table, curves: dict) -> None:
    """Problem 2 at grid size ``n``: both precisions timed in alternation, one row each."""
    dx = DR2 * L2 / EYE_LENGTH
    rep = wm.eye_sampling((n, n), dx, WAVELENGTH, L2, EYE_LENGTH, F2, PUPIL2)
    window, pupil = f"{n * DR2 * 1e6:.0f}", f"{rep.pupil_samples:.1f}"
    if not rep.ok:
        for prec in PRECISIONS:
            table.add(n, prec, window, pupil, *(None,) * 6, refusal(rep))
        return
    c = n // 2
    point = np.zeros((n, n))
    point[c, c] = 1
    inputs = [point.astype(dtype) for dtype in PRECISIONS.values()]
    fn = lambda u: wm.cdfr(u, dx, WAVELENGTH, L2, EYE_LENGTH, F2, PUPIL2)[0]  # noqa: E731
    timings, outputs = time_jit([(fn, (jnp.asarray(u),)) for u in inputs], repeats, budget, outputs=True)
    x = helpers.centred(n, DR2)
    r = np.hypot(x[None, :], x[:, None])
    v = np.maximum(np.pi * PUPIL2 * r / (WAVELENGTH * EYE_LENGTH), 1e-300)
    ref = np.where(r > 0, (2 * j1(v) / v) ** 2, 1.0)  # the Airy pattern
    line = np.abs(x) <= R_RING
    peak = (dx**2 * np.pi * PUPIL2**2 / (4 * WAVELENGTH**2 * L2 * EYE_LENGTH)) ** 2
    for prec, u, t, out in zip(PRECISIONS, inputs, timings, outputs):
        assert out.dtype == u.dtype, (out.dtype, u.dtype)
        intensity = np.abs(out.astype(np.complex128)) ** 2
        norm = intensity / intensity[c, c]
        profile = float(max(np.max(np.abs(norm[c] - ref[c])[line]), np.max(np.abs(norm[:, c] - ref[:, c])[line])))
        disc = float(np.max(np.abs(norm - ref)[r <= R_RING]))
        table.add(n, prec, window, pupil, fmt_time(t), fmt_spread(t), t.repeats, fmt_e(profile), fmt_e(disc),
                  fmt_e(float(intensity[c, c] / peak - 1), True), "")
        curves.setdefault((2, "cdfr", prec), []).append((t.median_s, profile, n))


def part_airy(args, repeats, budget, report, data):
    report.section(
        f"2. Point source at L = {L2:g} m, pupil {PUPIL2 * 1e3:g} mm, in focus: Airy pattern",
        f"The object is one sample of amplitude 1 at the grid centre, at pitch {DR2 * L2 / EYE_LENGTH * 1e6:.4g} um "
        f"(retina pitch {DR2 * 1e6:g} um). Errors are the max |I/I(0) - [2 J1(v)/v]^2|, v = pi D r / (lam d) "
        f"(scipy {scipy.__version__}'s J1), for r <= {R_RING * 1e6:.2f} um (dark ring {RING}): along the central row "
        "and column (`profile`) and over the disc (`2D`); `peak` is the relative error of the absolute centre "
        "intensity against (dx^2 pi D^2 / (4 lam^2 L d))^2. The asm route cannot do this problem (one grid would "
        "need the 3 mm pupil and the 0.25 um retina pitch).",
    )
    table = report.table(["N", "precision", "retina window (um)", "pupil", "time (ms)", "spread", "x", "profile err",
                          "2D err", "peak", "note"], "rl" + "r" * 8 + "l")
    for n in (256, 512) if args.quick else (256, 512, 1024, 2048):
        with sampling_notes(report.note, f"problem 2 N={n}"):
            airy_size(n, repeats, budget, table, data.setdefault("curves", {}))


def plot(data, path) -> None:
    plt = pyplot()
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 3, figsize=(17, 5.4))
    looks = {"cdfr [2 mm]": ("C0", "o"), "cdfr [widest]": ("C2", "s"), "asm route": ("C3", "^"), "cdfr": ("C0", "o")}
    curves = data.get("curves", {})
    # (panel, method, precision): the legend in the order of `looks`, float64 first
    for panel, method, prec in sorted(curves, key=lambda c: (c[0], list(looks).index(c[1]), c[2] != "float64")):
        colour, marker = looks[method]
        pts = [(t, max(e, 1e-17), n) for t, e, n in curves[panel, method, prec]]
        ax = axes[panel]
        dashed = prec == "float32"
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=marker, ls="--" if dashed else "-", color=colour,
                label=f"{method} {prec}", mfc="none" if dashed else colour)
        for t, e, n in pts:
            ax.annotate(str(n), (t, e), textcoords="offset points", xytext=(4, 3), fontsize=6, color=colour)
    if "floor" in data:
        axes[0].axhline(data["floor"], color="k", ls=":", lw=1, label="model floor (paraxial vs non-paraxial ref)")
    titles = ["1. unit magnification: vs non-paraxial (asm) reference",
              "1. unit magnification: vs paraxial (fresnel_transfer) reference",
              f"2. point source at {L2:g} m: vs Airy pattern (to dark ring {RING})"]
    ylabels = ["retinal intensity, relative L2"] * 2 + ["max |I/I(0) - Airy| on the profile"]
    for ax, title, ylabel in zip(axes, titles, ylabels):
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(ylabel)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xlabel("median time per call (s), jitted")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"wm.cdfr error vs time (labels: N), JAX {jax.default_backend()} ({os.cpu_count()} CPUs); "
                 "solid float64, dashed float32")
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


PARTS = {"unit": part_unit, "airy": part_airy}


def main(argv=None) -> None:
    run_parts(__doc__, "eye", "Eye (cascaded Fresnel transform) benchmark: error vs time", PARTS, plot, NOTE,
              quick_help="smoke test: N = 128 256 512 (point source 256 512), N_ref = 1024",
              budget=(20.0, 20.0), argv=argv)


if __name__ == "__main__":
    main()
