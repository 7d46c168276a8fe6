"""Benchmark of the eye model (``wm.cdfr``, the cascaded Fresnel transform): error against run time, each error
measured against a reference that does not use cdfr.

What is measured
----------------
Two problems. For each one, every method/precision gets an (error, median time) point per grid size N.

**1. Unit magnification, Gaussian object** (object at L = d = ``wm.DEFAULT_EYE_LENGTH`` = 16.7 mm, so the object
and the retina share one grid; wavelength 550 nm, pupil 0.5 mm, eye focused at L, f = ``eye_focal_length(L, d)``).
Object: the Gaussian amplitude ``exp(-|x - x0|^2 / w^2)``, w = 30 um (1/e radius of the amplitude), centred at
x0 = (y, x) = (-12, +20) um. Its image is inverted and blurred by the pupil (Airy radius 22 um, comparable to w).

* **non-paraxial reference**: ``asm(u, dx, lam, L)`` x ``thin_lens(f)`` x ``circular_aperture(D)`` then
  ``asm(., dx, lam, d)``, float64, on a fine grid: window 2 mm, N_ref = ``--ref-n`` (4096: pitch 0.49 um, 2048
  samples across the pupil). It is non-paraxial in both propagations, cdfr is paraxial throughout, so the two
  differ by the Fresnel approximation itself (about 1e-4 in intensity here): that is the floor cdfr converges to.
* **paraxial reference**: the same route with ``fresnel_transfer`` instead of ``asm``, same fine grid, float64.
  Same physics as cdfr but a different algorithm (transfer functions on one grid vs two single-FFT transforms),
  so cdfr's discretisation error shows up against it.
* methods, in float64 and float32 (complex64 input; x64 stays enabled for the references):

  - ``cdfr [2 mm]``: object window fixed at 2 mm, dx = 2 mm / N. Its pupil-plane pitch is lam L / (N dx), the
    same for every N (109 samples across the pupil), so N only refines the object/retina pitch. N for which
    ``eye_sampling`` reports a problem are not run (the table says why); their untimed ``check=False`` error is
    given in the notes;
  - ``cdfr [widest]``: the widest window the object-side chirp allows (N dx^2 <= lam L) at a pitch that is a
    multiple of the reference pitch: dx = k dx_ref, k = floor(sqrt(lam L / N) / dx_ref). The window, hence the
    pupil sampling, grows with N (and all N pass ``eye_sampling``);
  - ``asm route``: the reference route itself at N with dx = 2 mm / N (the same-grid peer inside the library).

* errors, on the samples the method's grid shares with the reference grid (pitch k dx_ref, so the reference is
  subsampled by k; a wider window is cropped to the reference window, which holds all but ~2e-7 of the retinal
  energy): relative L2 of the retinal intensity against each reference; relative L2 of the complex field against
  the non-paraxial reference after removing the best global phase, and that global phase (rad). Every kernel
  runs with its default ``carrier=False``: cdfr leaves out exp(i2pi (L + d) / lam) and each asm its exp(i2pi z /
  lam), the same factor, so the phase is the methods' own disagreement (with the carriers, float32 could not carry
  (L + d) / lam = 6e4 cycles to better than ~1e-3 cycle).

**2. Realistic viewing, point source** (L = 0.3 m, pupil 3 mm, in focus). The object is one sample of amplitude 1
at the grid centre at object pitch dr L / d, so the retina pitch is dr = 0.25 um; N in ``--airy-sizes``. Closed
form: the Airy pattern ``[2 J1(v)/v]^2``, v = pi D r / (lam d). Error: the largest absolute difference between the
retinal intensity normalised to its centre value and the Airy pattern, along the central row and column
("profile"), for r up to the 4th dark ring (13.0 um); also over the whole disc of that radius ("2D"), and the
relative error of the absolute peak intensity against (dx^2 pi D^2 / (4 lam^2 L d))^2. The asm route cannot do
this problem (one grid would need the 3 mm pupil and the 0.25 um retina pitch).

Timing: every method is wrapped in ``jax.jit`` with the field as the traced argument (the optical parameters are
constants, so ``cdfr``'s sampling check runs at trace time); compilation is excluded (``lower(...).compile()``
first), one warm-up call is made, then the median of ``--repeats`` calls is reported, each ended by
``block_until_ready``. All methods at one N are timed in alternation (A, B, C, A, B, C, ...) so that they see the
same momentary load of the machine. Errors are computed on the host from the warm-up call's output.

Results go to ``eye.md`` (tables, rewritten atomically after every N, so an interrupted run keeps what it
measured) and ``eye.png`` (log-log error vs time) in ``benchmarks/results/local/`` (git-ignored), or in
``benchmarks/results/`` (the committed files) with ``--write-results``. ``SamplingWarning`` s (issued when the
jitted methods are traced) are recorded in the notes.

Usage::

    .venv/bin/python benchmarks/eye.py [--sizes 128 256 512 1024 2048] [--airy-sizes 256 512 1024 2048]
                                       [--ref-n 4096] [--repeats 5] [--quick] [--write-results]
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # float64 references; float32 runs get complex64 inputs

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from scipy.special import j1, jn_zeros  # noqa: E402
from tqdm import tqdm  # noqa: E402

import wavemoire as wm  # noqa: E402

from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
    Report, Timing, add_output_args, output_dir, pyplot, rel_l2, sampling_notes, save_plot, time_jit,
)

WAVELENGTH = 550e-9  # (m)
EYE_LENGTH = wm.DEFAULT_EYE_LENGTH  # d (m)

# Problem 1: unit magnification.
L1 = EYE_LENGTH  # object distance (m), = d
PUPIL1 = 0.5e-3  # (m)
WINDOW1 = 2e-3  # object window of the reference, of "cdfr [2 mm]" and of the asm route (m)
W0 = 30e-6  # 1/e radius of the Gaussian amplitude (m)
OFFSET = (-12e-6, 20e-6)  # (y0, x0) of the Gaussian (m)

# Problem 2: a point source at reading distance.
L2 = 0.3  # (m)
PUPIL2 = 3e-3  # (m)
DR2 = 0.25e-6  # retina pitch (m)
DARK_RINGS = jn_zeros(1, 4)  # zeros of J1: the Airy dark rings in v
RING = 4  # compare up to this dark ring

PRECISIONS = {"float64": np.complex128, "float32": np.complex64}


# Eye focal lengths (m), computed once on the host (in float64) so that the jitted methods see constants.
FOCAL = {L1: float(wm.eye_focal_length(L1, EYE_LENGTH)), L2: float(wm.eye_focal_length(L2, EYE_LENGTH))}


def focal(distance: float) -> float:
    return FOCAL[distance]


# --------------------------------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------------------------------


@dataclass
class Row1:
    """One (method, precision, N) point of problem 1."""

    method: str
    precision: str
    n: int
    dx: float
    window: float
    pupil_samples: float
    timing: Timing | None = None
    i_err: float | None = None  # intensity rel. L2 vs the non-paraxial reference
    f_err: float | None = None  # field rel. L2 vs the non-paraxial reference, global phase removed
    phase: float | None = None  # that global phase (rad)
    i_err_par: float | None = None  # intensity rel. L2 vs the paraxial reference
    note: str = ""


@dataclass
class Row2:
    """One (precision, N) point of problem 2."""

    precision: str
    n: int
    pupil_samples: float
    timing: Timing | None = None
    profile_err: float | None = None
    disc_err: float | None = None
    peak_err: float | None = None
    note: str = ""


@dataclass
class Results:
    sizes: list[int]
    airy_sizes: list[int]
    ref_n: int
    rows1: list[Row1] = field(default_factory=list)
    rows2: list[Row2] = field(default_factory=list)
    ref_s: dict[str, float] = field(default_factory=dict)  # reference -> seconds (one call, compile included)
    model_floor: float | None = None  # intensity rel. L2 between the paraxial and non-paraxial references
    notes: list[str] = field(default_factory=list)


def time_jax(fns_args, repeats: int, budget_s: float) -> tuple[list[Timing], list[np.ndarray]]:
    """``_bench.time_jit`` keeping each method's warm-up output (a host array) for its error."""
    return time_jit(fns_args, repeats, budget_s, outputs=True)


# --------------------------------------------------------------------------------------------------------------------
# Problem 1: unit magnification, Gaussian object
# --------------------------------------------------------------------------------------------------------------------


def gaussian(n: int, dx: float, dtype) -> np.ndarray:
    """The Gaussian object on a centred n x n grid of pitch dx (host array, computed in float64)."""
    x = (np.arange(n) - n // 2) * dx
    y0, x0 = OFFSET
    return np.exp(-((x[None, :] - x0) ** 2 + (x[:, None] - y0) ** 2) / W0**2).astype(dtype)


def lens_route(u, dx: float, prop=wm.asm):
    """prop over L, thin lens, pupil, prop over d, all on the input grid (dtype follows ``u``)."""
    n = u.shape[-1]
    # check=False: at coarse grids the lens chirp is aliased at the window edge; that error is what is measured.
    lens = wm.thin_lens((n, n), dx, WAVELENGTH, focal(L1), dtype=u.dtype, check=False)
    pupil = wm.circular_aperture((n, n), dx, PUPIL1, dtype=jnp.finfo(u.dtype).dtype)
    v = prop(u, dx, WAVELENGTH, L1) * lens * pupil
    return prop(v, dx, WAVELENGTH, EYE_LENGTH)


def cdfr1(dx: float):
    return lambda u: wm.cdfr(u, dx, WAVELENGTH, L1, EYE_LENGTH, focal(L1), PUPIL1)[0]


def sampling1(n: int, dx: float) -> wm.EyeSampling:
    return wm.eye_sampling((n, n), dx, WAVELENGTH, L1, EYE_LENGTH, focal(L1), PUPIL1)


def common(u: np.ndarray, k: int, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The samples that a centred grid of pitch k dx_ref (``u``) shares with the reference grid: both as arrays.

    Sample i of ``u`` sits at (i - N//2) k dx_ref, reference sample j at (j - N_ref//2) dx_ref, so
    j = N_ref//2 + k (i - N//2); only the i with 0 <= j < N_ref are kept (a wider window is cropped)."""
    n, nr = u.shape[-1], ref.shape[-1]
    i = np.arange(n)
    j = nr // 2 + k * (i - n // 2)
    keep = (j >= 0) & (j < nr)
    i, j = i[keep], j[keep]
    return u[np.ix_(i, i)], ref[np.ix_(j, j)]


def errors1(u: np.ndarray, k: int, ref: np.ndarray, par: np.ndarray) -> tuple[float, float, float, float]:
    """(intensity rel. L2 vs ref, field rel. L2 vs ref after the best global phase, that phase, intensity rel. L2
    vs the paraxial reference)."""
    u = u.astype(np.complex128)
    a, r = common(u, k, ref)
    _, p = common(u, k, par)
    inner = np.vdot(a, r)
    phase = inner / abs(inner) if abs(inner) > 0 else 1.0
    return (
        rel_l2(np.abs(a) ** 2, np.abs(r) ** 2),
        rel_l2(a * phase, r),
        float(np.angle(phase)),
        rel_l2(np.abs(a) ** 2, np.abs(p) ** 2),
    )


def references(ref_n: int, res: Results) -> tuple[np.ndarray, np.ndarray]:
    """The non-paraxial (asm) and paraxial (fresnel_transfer) references on the fine grid, float64, host arrays."""
    dr = WINDOW1 / ref_n
    u = gaussian(ref_n, dr, np.complex128)
    out = []
    for name, prop in (("asm", wm.asm), ("fresnel_transfer", wm.fresnel_transfer)):
        t0 = time.perf_counter()
        v = jax.block_until_ready(jax.jit(lambda a, prop=prop: lens_route(a, dr, prop))(u))
        res.ref_s[name] = time.perf_counter() - t0
        out.append(np.asarray(v))
        del v
        gc.collect()
    return out[0], out[1]


def widest_k(n: int, dr: float) -> int:
    """Largest k with N (k dr)^2 <= lam L: the widest window the object-side chirp allows at a pitch k dr."""
    return max(1, math.floor(math.sqrt(WAVELENGTH * L1 / n) / dr * (1 + 1e-12)))


def problem1(n: int, ref, par, ref_n: int, repeats: int, budget_s: float, res: Results) -> None:
    dr = WINDOW1 / ref_n
    if ref_n % n:
        res.notes.append(f"problem 1: N = {n} skipped: the reference size {ref_n} is not a multiple of it.")
        return
    k_fixed, k_wide = ref_n // n, widest_k(n, dr)
    grids = {"cdfr [2 mm]": k_fixed, "cdfr [widest]": k_wide, "asm route": k_fixed}
    cases = []  # (row, fn, input, k)
    for method, k in grids.items():
        dx = k * dr
        rep = sampling1(n, dx)
        if method.startswith("cdfr"):
            tqdm.write(f"N={n:5d}  {method}: window {n * dx * 1e3:.3f} mm, dx {dx * 1e6:.3f} um; eye_sampling:")
            tqdm.write("    " + str(rep).replace("\n", "\n    "))
        for prec, dtype in PRECISIONS.items():
            row = Row1(method, prec, n, dx, n * dx, rep.pupil_samples)
            res.rows1.append(row)
            if method.startswith("cdfr") and not rep.ok:
                row.note = "skipped: eye_sampling: " + "; ".join(p.split(";")[0] for p in rep.problems)
                if prec == "float64":  # what check=False would have given (untimed)
                    u = np.asarray(wm.cdfr(gaussian(n, dx, dtype), dx, WAVELENGTH, L1, EYE_LENGTH, focal(L1),
                                           PUPIL1, check=False)[0])
                    e = errors1(u, k, ref, par)
                    res.notes.append(
                        f"problem 1, `{method}` N = {n} (refused by eye_sampling), run untimed with check=False in "
                        f"float64: intensity rel. L2 {e[0]:.2e} vs the asm reference, {e[3]:.2e} vs the paraxial one "
                        "(the Gaussian vanishes long before the window edges, where the object chirp is "
                        "under-sampled"
                        + (
                            "; the aliasing criterion is about the intensity between samples, which an error "
                            "taken at the samples does not see"
                            if any("aliases" in p for p in rep.problems + rep.warnings)
                            else ""
                        )
                        + ")."
                    )
                continue
            if method == "cdfr [widest]" and k == k_fixed:
                row.note = "same grid as cdfr [2 mm]"
            fn = cdfr1(dx) if method.startswith("cdfr") else (lambda u, dx=dx: lens_route(u, dx))
            cases.append((row, fn, gaussian(n, dx, dtype), k))
    timings, outputs = time_jax([(fn, (jnp.asarray(u0),)) for _, fn, u0, _ in cases], repeats, budget_s)
    for (row, _, u0, k), t, out in zip(cases, timings, outputs):
        assert out.dtype == u0.dtype, (row.method, out.dtype, u0.dtype)
        row.timing = t
        row.i_err, row.f_err, row.phase, row.i_err_par = errors1(out, k, ref, par)
        tqdm.write(
            f"N={n:5d}  {row.method:14s} {row.precision}  {t.median_s * 1e3:9.2f} ms x{t.repeats}  "
            f"I err {row.i_err:.2e} (paraxial ref {row.i_err_par:.2e})  field err {row.f_err:.2e}  "
            f"phase {row.phase:+.1e} rad"
        )


# --------------------------------------------------------------------------------------------------------------------
# Problem 2: point source, Airy pattern
# --------------------------------------------------------------------------------------------------------------------


def airy(v: np.ndarray) -> np.ndarray:
    out = np.ones_like(v)
    nz = v > 0
    out[nz] = (2 * j1(v[nz]) / v[nz]) ** 2
    return out


def problem2(n: int, repeats: int, budget_s: float, res: Results) -> None:
    dx = DR2 * L2 / EYE_LENGTH
    f = focal(L2)
    rep = wm.eye_sampling((n, n), dx, WAVELENGTH, L2, EYE_LENGTH, f, PUPIL2)
    tqdm.write(f"N={n:5d}  point source: object pitch {dx * 1e6:.3f} um, retina window {n * DR2 * 1e6:.0f} um; "
               "eye_sampling:")
    tqdm.write("    " + str(rep).replace("\n", "\n    "))
    rows = [Row2(prec, n, rep.pupil_samples) for prec in PRECISIONS]
    res.rows2 += rows
    if not rep.ok:
        for row in rows:
            row.note = "skipped: eye_sampling: " + "; ".join(p.split(";")[0] for p in rep.problems)
        return
    if n * DR2 / 2 < DARK_RINGS[RING - 1] * WAVELENGTH * EYE_LENGTH / (np.pi * PUPIL2):
        for row in rows:
            row.note = f"skipped: the retina window does not reach dark ring {RING}"
        return
    fn = lambda u: wm.cdfr(u, dx, WAVELENGTH, L2, EYE_LENGTH, f, PUPIL2)[0]  # noqa: E731
    inputs = []
    for dtype in PRECISIONS.values():
        u = np.zeros((n, n), dtype)
        u[n // 2, n // 2] = 1
        inputs.append(u)
    timings, outputs = time_jax([(fn, (jnp.asarray(u),)) for u in inputs], repeats, budget_s)

    x = (np.arange(n) - n // 2) * DR2
    r = np.hypot(x[None, :], x[:, None])
    ref = airy(np.pi * PUPIL2 * r / (WAVELENGTH * EYE_LENGTH))
    r_max = DARK_RINGS[RING - 1] * WAVELENGTH * EYE_LENGTH / (np.pi * PUPIL2)
    disc = r <= r_max
    line = np.abs(x) <= r_max
    c = n // 2
    peak = (dx**2 * np.pi * PUPIL2**2 / (4 * WAVELENGTH**2 * L2 * EYE_LENGTH)) ** 2
    for row, u, t, out in zip(rows, inputs, timings, outputs):
        assert out.dtype == u.dtype, (out.dtype, u.dtype)
        intensity = np.abs(out.astype(np.complex128)) ** 2
        norm = intensity / intensity[c, c]
        row.timing = t
        row_err = np.max(np.abs(norm[c] - ref[c])[line])
        col_err = np.max(np.abs(norm[:, c] - ref[:, c])[line])
        row.profile_err = float(max(row_err, col_err))
        row.disc_err = float(np.max(np.abs(norm - ref)[disc]))
        row.peak_err = float(intensity[c, c] / peak - 1)
        tqdm.write(
            f"N={n:5d}  point source   {row.precision}  {t.median_s * 1e3:9.2f} ms x{t.repeats}  "
            f"profile err {row.profile_err:.2e}  2D {row.disc_err:.2e}  peak {row.peak_err:+.1e}"
        )


# --------------------------------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------------------------------


def run(res: Results, repeats: int, budget_s: float, report: Report) -> None:
    """All cases in order; the report is rewritten before each (with the previous one's rows) and at the end."""
    cases = ([("references", res.ref_n)] + [("problem 1", n) for n in res.sizes]
             + [("problem 2", n) for n in res.airy_sizes])
    ref = par = None
    bar = tqdm(cases, desc="cases", unit="case", file=sys.stderr)
    for i, (kind, n) in enumerate(bar):
        bar.set_postfix_str(f"{kind} N={n}")
        gc.collect()
        report.flush(progress=f"{i} of {len(cases)} cases done, now {kind} N={n}", plot=i > 1)
        with sampling_notes(report.note, f"{kind} N={n}"):
            if kind == "references":
                ref, par = references(res.ref_n, res)
                res.model_floor = rel_l2(np.abs(par) ** 2, np.abs(ref) ** 2)
                tqdm.write(
                    f"references at N_ref={res.ref_n}: asm {res.ref_s['asm']:.1f} s, fresnel_transfer "
                    f"{res.ref_s['fresnel_transfer']:.1f} s (compile included); paraxial vs non-paraxial intensity "
                    f"rel. L2 {res.model_floor:.2e}"
                )
            elif kind == "problem 1":
                problem1(n, ref, par, res.ref_n, repeats, budget_s, res)
            else:
                problem2(n, repeats, budget_s, res)
    report.progress = f"all {len(cases)} cases"


# --------------------------------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------------------------------


def fmt_ms(t: Timing | None) -> str:
    if t is None or t.median_s is None:
        return "-"
    ms = t.median_s * 1e3
    return f"{ms:.2f}" if ms < 10 else f"{ms:.1f}"


def fmt_e(x: float | None, signed: bool = False) -> str:
    if x is None:
        return "-"
    return f"{x:+.1e}" if signed else f"{x:.2e}"


def markdown(res: Results, repeats: int) -> str:
    """The body of eye.md (the header comes from the Report); problems not yet run have no rows."""
    dr = WINDOW1 / res.ref_n
    r_max = DARK_RINGS[RING - 1] * WAVELENGTH * EYE_LENGTH / (np.pi * PUPIL2)
    out = [
        "Times are medians of up to "
        f"{repeats} calls of the `jax.jit`-compiled method (field traced, compile excluded, one warm-up, "
        "`block_until_ready`); all methods at one N are timed in alternation; x = calls timed; spread = "
        "(max - min) / median. float32 = complex64 input (x64 enabled, so the float64 rows are complex128).",
        "",
        "## How to read",
        "",
        "Each row is one point of an accuracy-vs-time curve (`eye.png`): lower-left is better. Problem 1 compares "
        "`cdfr` with the library's same-grid route (`asm` x thin lens x pupil x `asm`) against that route run on a "
        "fine float64 grid. `I err` is the relative L2 error of the retinal intensity, `field err` that of the "
        "complex field after removing the best global phase (`phase`, rad, is that phase; every kernel runs with its "
        "default `carrier=False`, so cdfr and the asm route leave out the same exp(i2pi (L + d) / lam) and the "
        "phase is their own disagreement, not the float32 rounding of 6e4 carrier cycles). "
        "`I err (paraxial ref)` is against the "
        "same route with `fresnel_transfer`, i.e. the same paraxial physics as cdfr: the non-paraxial reference "
        "differs from it by the Fresnel approximation itself (the *model floor*, given below), so against the "
        "non-paraxial reference cdfr cannot go below that floor whatever N, while against the paraxial reference "
        "its remaining discretisation error is visible. `pupil` is the number of samples across the pupil on the "
        "method's pupil grid: for cdfr it is D N dx / (lam L), i.e. set by the object window, not by the pitch, so "
        "at a fixed window a larger N only refines the retina pitch (and the error stays flat), while the "
        "`[widest]` series grows the window with N. Problem 2 compares cdfr's in-focus point-spread function with "
        "the Airy pattern; its error falls about 4x per doubling of N, with the pupil sampling.",
        "",
        "## 1. Unit magnification (L = d = 16.7 mm), Gaussian object",
        "",
        f"lambda = {WAVELENGTH * 1e9:g} nm, pupil {PUPIL1 * 1e3:g} mm, in focus; Gaussian amplitude, 1/e radius "
        f"{W0 * 1e6:g} um, centred at (y, x) = ({OFFSET[0] * 1e6:g}, {OFFSET[1] * 1e6:g}) um. References: float64, "
        f"window {WINDOW1 * 1e3:g} mm, N_ref = {res.ref_n} (pitch {dr * 1e6:.4g} um); one call each, compile "
        f"included: asm route {res.ref_s.get('asm', float('nan')):.1f} s, fresnel_transfer route "
        f"{res.ref_s.get('fresnel_transfer', float('nan')):.1f} s. **Model floor** (intensity rel. L2, paraxial vs "
        f"non-paraxial reference): {fmt_e(res.model_floor)}. The `asm route` rows are the reference's own "
        "convergence (about 4-5x per doubling of N), so the reference's error lies well below their smallest value.",
        "",
        "| N | method | precision | window (mm) | dx (um) | pupil | time (ms) | spread | x | I err | field err | "
        "phase (rad) | I err (paraxial ref) | note |",
        "|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for row in res.rows1:
        pupil = D_over(row)
        t = row.timing
        out.append(
            f"| {row.n} | `{row.method}` | {row.precision} | {row.window * 1e3:.3g} | {row.dx * 1e6:.4g} | {pupil} | "
            f"{fmt_ms(t)} | {'-' if t is None else f'{100 * t.spread:.0f}%'} | {'-' if t is None else t.repeats} | "
            f"{fmt_e(row.i_err)} | {fmt_e(row.f_err)} | {fmt_e(row.phase, True)} | {fmt_e(row.i_err_par)} | "
            f"{row.note} |"
        )
    out += [
        "",
        f"## 2. Point source at L = {L2:g} m, pupil {PUPIL2 * 1e3:g} mm, in focus: Airy pattern",
        "",
        f"Retina pitch {DR2 * 1e6:g} um (object pitch {DR2 * L2 / EYE_LENGTH * 1e6:.4g} um); errors are the max "
        f"|I/I(0) - [2 J1(v)/v]^2| for r <= {r_max * 1e6:.2f} um (dark ring {RING}): along the central row and "
        "column (`profile`) and over the disc (`2D`); `peak` is the relative error of the absolute centre "
        "intensity against (dx^2 pi D^2 / (4 lam^2 L d))^2.",
        "",
        "| N | precision | retina window (um) | pupil | time (ms) | spread | x | profile err | 2D err | peak | note |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for row in res.rows2:
        t = row.timing
        out.append(
            f"| {row.n} | {row.precision} | {row.n * DR2 * 1e6:.0f} | {row.pupil_samples:.1f} | {fmt_ms(t)} | "
            f"{'-' if t is None else f'{100 * t.spread:.0f}%'} | {'-' if t is None else t.repeats} | "
            f"{fmt_e(row.profile_err)} | {fmt_e(row.disc_err)} | {fmt_e(row.peak_err, True)} | {row.note} |"
        )
    return "\n".join(out) + "\n"


def D_over(row: Row1) -> str:
    """Samples across the pupil on the method's pupil-plane grid (the asm route's pupil grid is the object grid)."""
    if row.method == "asm route":
        return f"{PUPIL1 / row.dx:.0f}"
    return f"{row.pupil_samples:.0f}"


def plot(res: Results, path: Path) -> None:
    plt = pyplot()
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 3, figsize=(17, 5.4))
    colours = {"cdfr [2 mm]": "C0", "cdfr [widest]": "C2", "asm route": "C3"}
    markers = {"cdfr [2 mm]": "o", "cdfr [widest]": "s", "asm route": "^"}
    styles = {"float64": "-", "float32": "--"}

    def draw(ax, pts, label, colour, marker, style):
        pts = [(t, max(e, 1e-17), n) for t, e, n in pts if t is not None and e is not None]
        if not pts:
            return
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=marker, ls=style, color=colour, label=label,
                mfc="none" if style == "--" else colour)
        for t, e, n in pts:
            ax.annotate(str(n), (t, e), textcoords="offset points", xytext=(4, 3), fontsize=6, color=colour)

    for ax, key, title in (
        (axes[0], "i_err", "1. unit magnification: vs non-paraxial (asm) reference"),
        (axes[1], "i_err_par", "1. unit magnification: vs paraxial (fresnel_transfer) reference"),
    ):
        for method in colours:
            if key == "i_err_par" and method == "asm route":
                continue
            for prec in PRECISIONS:
                rows = [r for r in res.rows1 if r.method == method and r.precision == prec]
                draw(ax, [(r.timing.median_s if r.timing else None, getattr(r, key), r.n) for r in rows],
                     f"{method} {prec}", colours[method], markers[method], styles[prec])
        if key == "i_err" and res.model_floor is not None:
            ax.axhline(res.model_floor, color="k", ls=":", lw=1, label="model floor (paraxial vs non-paraxial ref)")
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("retinal intensity, relative L2")
    for prec in PRECISIONS:
        rows = [r for r in res.rows2 if r.precision == prec]
        draw(axes[2], [(r.timing.median_s if r.timing else None, r.profile_err, r.n) for r in rows],
             f"cdfr {prec}", "C0", "o", styles[prec])
    axes[2].set_title(f"2. point source at {L2:g} m: vs Airy pattern (to dark ring {RING})", fontsize=9)
    axes[2].set_ylabel("max |I/I(0) - Airy| on the profile")
    for ax in axes:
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


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[128, 256, 512, 1024, 2048], help="problem 1 grid sizes")
    ap.add_argument("--airy-sizes", type=int, nargs="+", default=[256, 512, 1024, 2048], help="problem 2 grid sizes")
    ap.add_argument("--ref-n", type=int, default=4096, help="problem 1 reference grid size (window 2 mm)")
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per case (median reported)")
    ap.add_argument("--budget", type=float, default=20.0, help="max seconds of timed calls per N (fewer repeats)")
    ap.add_argument("--quick", action="store_true", help="smoke test: N = 128 256 512, N_ref = 1024, 2 repeats")
    add_output_args(ap)
    args = ap.parse_args(argv)
    if args.quick:
        args.sizes, args.airy_sizes, args.ref_n, args.repeats = [128, 256, 512], [256, 512], 1024, 2

    import scipy

    res = Results(sizes=args.sizes, airy_sizes=args.airy_sizes, ref_n=args.ref_n)
    report = Report(output_dir(args), "eye", "Eye (cascaded Fresnel transform) benchmark: error vs time",
                    plot=lambda p: plot(res, p), machine=[f"scipy {scipy.__version__}"], argv=argv)
    res.notes = report.notes  # one list: the notes are in every rewrite of the file
    report.body(lambda: markdown(res, args.repeats))
    with report:
        run(res, args.repeats, args.budget, report)
    print(report.render())
    print(f"wrote {report.written()}")


if __name__ == "__main__":
    main()
