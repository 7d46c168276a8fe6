"""Numerical stability: float32 gradients against float64 finite differences, and stiff or extreme cases against
independent references, in float32 and float64.

What is measured
----------------
**Table 1: float32 gradients of the acceptance cases.** Every case of ``tests/test_precision.CASES`` (imported,
not copied: the cases have one home), i.e. ``L = sum w |out|^2`` of every kernel an optimiser leans on, at 1 cm to
10 m. For every parameter: the float32 directional derivative by reverse mode (``jax.grad``) and forward mode
(``jax.jvp``), the fourth-order central difference of the float64 loss (``test_precision.float32_gradients`` and
``float64_differences``, the tests' own helpers), their relative errors, and pass/fail against the acceptance
``test_precision.TOL`` = 1e-3. Then, for contrast, the asm and fresnel cases at 1 cm and 2 m **with the carrier**
``exp(i2pi z/lambda)`` (``carrier=True``, not the default; the cause that was fixed, docs/precision.md section 1),
against the same float64 differences (the intensity, hence the loss, is the same in exact arithmetic): the asm case
is rebuilt by ``test_precision.transfer_case`` with ``functools.partial(wm.asm, carrier=True)`` as its kernel, the
fresnel case by ``test_precision.sft_case(z, carrier=True)``.

**Table 2: stiff and extreme cases**, each against a reference computed here (numpy, scipy, mpmath), never by the
kernel under test. For float32 rows the inputs are rounded to float32 first and the reference is evaluated at the
rounded inputs (as float64 / mpmath numbers), so that the error is the kernel's arithmetic, not the rounding of its
inputs; where the float64 row uses the same rounded inputs it says so.

* 2a **grazing facets**: ``wm.facet_spectrum`` of ``test_precision.tilted_facet(4 um, 0, theta)`` for theta = 80,
  85, 89, 89.9 deg (tilt about x), frequencies along six directions at ``|lambda f|`` = 0 ... 0.99 (band
  interior) and 0.999 ... 1 - 1e-6 (near the evanescent edge), plus exactly 1 and 1.0001 (finiteness only), against
  a brute-force surface integral ``(n.k/w) int_T exp(-i2pi (k - c/lambda).r) dS`` (``tests/helpers.
  triangle_quadrature``, composite degree-4 rule, numpy float64, at m and 2m sub-divisions per edge, Richardson
  extrapolated with the observed order 6; its own error estimate is in the note). Value error: max |H - R| /
  max |R| over the set. Gradients: the float32 gradient of ``sum w |H/size^2|^2`` (band interior) w.r.t. vertices
  and wavelength vs float64 central differences (Table 1's helpers), and the reverse-mode Jacobian of Re H, Im H
  per sample over every sample (edge and beyond included): count of non-finite entries. Near the edge float32 is
  limited by conditioning, not by the kernel: ``w = sqrt(1 - s)/lambda`` with ``s = (lambda f)^2`` rounded to
  ~6e-8 has relative error ~6e-8 / (2 (1 - s)) (given in the note).
* 2b **singular frequencies**: ``wm.triangle_spectrum`` of two triangles (a generic one and one with an edge on
  the x axis, whose singular line ``fx = 0`` is exactly representable) exactly on and 1e-15 ... 1e-3 (relative,
  along the edge) off each of the three singular lines ``f.(P_i - P_j) = 0``, at |f| = 2e4, 2e5, 8e5 cycles/m
  (0.2 to 8 cycles across the triangle), and at f = 0. Reference: the reference-triangle closed form mapped by
  the affine theorem, ``G(f) = |det A| e^{-i2pi f.a} F(A^T f)``, ``F(p, q) = (E(p) - E(p + q)) / (i2pi q)``,
  ``E(g) = int_0^1 e^{-i2pi g x} dx`` (its exact limits on the lines), in mpmath at 50 digits (checked against 80
  digits); its vertex derivative by a central difference in mpmath at 80 digits with a 1e-25 relative step.
  Errors: max over the points of |G - R| / |R| and, for ``jax.grad`` (of Re and Im) and ``jax.jacfwd``, of
  ||dG - dR|| / ||dR|| over the six vertex coordinates. In float32, offsets below ~1e-7 do not survive the
  rounding of the frequencies (the point lands wherever float32 puts it; the reference follows it). The note gives
  the textbook symmetric quotient ``2|T| sum_i e^{a_i} / prod (a_i - a_j)`` at the same points, for contrast.
* 2c **evanescent edge**: ``wm.asm`` on 32 x 32 samples at 0.2 um with lambda = 32 dx / 12, so that a DFT frequency
  sits on 1/lambda (``tests/test_gradients.py``'s construction), z = 2 um, band limit on / off / periodic; the
  gradient of ``sum w |out|^2 + Re sum conj(t) out`` w.r.t. the field, lambda and z: non-finite count and max |grad|.
* 2d **float32 at long distances**: ``wm.asm`` and ``wm.fresnel`` of a Gaussian beam ``exp(-r^2/w0^2)``,
  ``w0 = sqrt(lambda z / pi)`` (Rayleigh range z, as ``test_precision.transfer_case``), z = 1 cm ... 100 m; asm on a
  window of 16 w0, fresnel at ``dx = sqrt(lambda z / N)`` (as ``test_precision.sft_case``; output pitch = dx), so
  every distance is the same problem in exact arithmetic. Reference: the paraxial closed form with its Gouy phase,
  ``u = exp(-r^2 / (w0^2 (1 + i z/zR))) / (1 + i z/zR)`` (no carrier, like the kernels). Errors: intensity relative
  L2, field relative L2 after removing the best global phase, and that phase (rad, in the note; the Gouy phase is
  in the reference, so it should be ~0). asm is non-paraxial: it differs from the closed form by ~lambda/(4pi z)
  in phase. Gradient column: Table 1's case at the same distance, and the 100 m case built here with
  ``test_precision.transfer_case`` / ``sft_case``.
* 2e **extreme Fresnel numbers**: a square aperture (``wm.rect_aperture``, area-weighted), side a = 1 mm, lambda =
  500 nm, at ``N_F = a^2/(lambda z)`` = 1e-2, 1, 1e2, 1e4 (z = 200 m ... 0.2 mm) with ``fresnel_transfer`` and
  ``asm`` (same grid, window 2a) and ``fresnel`` (window chosen so that its output window is about 4 (a + 2 lambda
  z / a), at least 1.25 a); reference the product of two 1D Fresnel-integral solutions
  (``tests/helpers.fresnel_rect_1d``, scipy) on the output grid; intensity relative L2. A kernel that refuses the
  grid has its message as the row's note. Errors here are discretisation, the same in float32 and float64: at
  N_F = 1 the 2a window's band limit (it keeps |u| < 2/a; a wider window lowers the error), at N_F >= 1e2 the pitch
  (the hard edge; about dx^2), and for asm at large N_F also the paraxial reference.
* 2f **cdfr**: ``test_precision.eye_case(L)`` at L = 0.3, 2, 10 m: the retinal intensity in float32 vs float64
  (relative L2; the output is captured by standing in for the module's ``wm.cdfr`` while the case is built), and
  the float32 gradient w.r.t. the distance (reverse / forward) vs the float64 central difference.

Times are wall times of each row (compilation included, the machine shared): a rough guide only.

Results go to ``stability.md`` (rewritten atomically after every row) and ``stability.png`` in
``benchmarks/results/local/`` (git-ignored), or in ``benchmarks/results/`` with ``--write-results``.

Usage::

    .venv/bin/python benchmarks/stability.py [--quick] [--parts table1 carrier grazing singular edge distance
                                             fresnel-number cdfr] [--write-results]
"""

from __future__ import annotations

import functools
import math
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # float64 references; float32 rows get float32 / complex64 inputs

import jax.numpy as jnp  # noqa: E402
import mpmath  # noqa: E402
import numpy as np  # noqa: E402

import wavemoire as wm  # noqa: E402
from wavemoire._grid import fft_freqs  # noqa: E402  (2c: the frequencies exactly as the kernels form them)

from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script; it puts tests/ there too)
    script_args, Report, fmt_e, helpers, output_dir, pyplot, sampling_notes, save_plot,
)

import test_precision as tp  # noqa: E402  (the acceptance cases and their gradient helpers: one home)

TOL = tp.TOL
LAM = tp.LAM
F32, F64 = np.float32, np.float64
DTYPES = {"float32": F32, "float64": F64}
HEAD2 = ["case", "dtype", "value error", "gradient error", "time (s)", "note"]


# --------------------------------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------------------------------


def r32(x):
    """``x`` rounded to float32, returned as float64 (numpy), or a Python float for a scalar."""
    a = np.asarray(x, np.float64).astype(np.float32).astype(np.float64)
    return float(a) if a.ndim == 0 else a


def cdt(rd):
    return np.complex64 if rd == F32 else np.complex128


def g8(x) -> str:
    return "-" if x is None else f"{x:.8g}"


def rel(a, b) -> float:
    return abs(a - b) / abs(b) if b != 0 else math.inf


def nonfinite(*arrays) -> tuple[int, int]:
    """(count of non-finite entries, total entries)."""
    bad = tot = 0
    for a in arrays:
        a = np.asarray(a)
        bad += int(np.sum(~np.isfinite(a)))
        tot += a.size
    return bad, tot


def short(exc: BaseException, n: int = 300) -> str:
    msg = f"{type(exc).__name__}: {exc}".replace("\n", " ").replace("|", "/")
    return msg if len(msg) <= n else msg[: n - 3] + "..."


class Printer:
    """A report table whose rows are also printed as they come."""

    def __init__(self, report: Report, title: str, headers, align=None, intro: str | None = None):
        report.section(title, *([intro] if intro else []), level=3)
        self.table = report.table(headers, align)
        self.report = report
        print(f"\n### {title}\n")
        from _bench import md_table

        print("\n".join(md_table(headers, [], align)), flush=True)

    def add(self, *cells):
        self.table.add(*cells)
        print("| " + " | ".join("-" if c is None else str(c) for c in cells) + " |", flush=True)


# --------------------------------------------------------------------------------------------------------------------
# Table 1: float32 gradients of test_precision.CASES vs float64 central differences
# --------------------------------------------------------------------------------------------------------------------

GRADS: dict[str, tuple[dict, dict, dict]] = {}  # case name -> (reverse, forward, fd)


def gradients(name, params, loss):
    """``(reverse f32, forward f32, f64 central difference)`` per parameter, cached by case name."""
    if name not in GRADS:
        rev, fwd = tp.float32_gradients(params, loss)
        fd = tp.float64_differences(params, loss)
        GRADS[name] = (rev, fwd, fd)
    return GRADS[name]


def grad_errors(name, params, loss):
    rev, fwd, fd = gradients(name, params, loss)
    return {k: (rev[k], fwd[k], fd[k], rel(rev[k], fd[k]), rel(fwd[k], fd[k])) for k in params}


def verdict(er, ef) -> str:
    ok = np.isfinite(er) and np.isfinite(ef) and er <= TOL and ef <= TOL
    return "pass" if ok else "**FAIL**"


def part_table1(report: Report, quick: bool, plot: dict) -> None:
    names = [k for k in tp.CASES if k in tp.DEFAULT] if quick else list(tp.CASES)
    report.section(
        "Table 1: float32 gradients vs float64 central differences",
        f"Every case of `tests/test_precision.CASES`{' in its default (not slow) set, --quick' if quick else ''} "
        f"({len(names)} of {len(tp.CASES)}): the float32 directional derivative of its loss along each parameter "
        "(reverse mode `jax.grad`, forward mode `jax.jvp`; the tests' `float32_gradients`), the fourth-order central "
        "difference of the float64 loss (`float64_differences`, step 1e-4 relative), their relative errors and the "
        f"verdict against the acceptance {TOL:g} (the test `test_float32_gradients_match_float64_differences`). "
        "Time: the case's wall time, compilation included.",
    )
    t = Printer(report, "Table 1a: the acceptance cases (default: no carrier)",
                ["case", "parameter", "reverse f32", "forward f32", "FD f64", "rel err reverse", "rel err forward",
                 f"pass ({TOL:g})", "time (s)"], "llrrrrrlr")
    for i, name in enumerate(names):
        report.flush(progress=f"Table 1: case {i + 1} of {len(names)} ({name})")
        params, loss = tp.CASES[name]
        t0 = time.perf_counter()
        try:
            with sampling_notes(report.note, f"Table 1 {name}"):
                errs = grad_errors(name, params, loss)
        except Exception as exc:  # a broken case must not cost the rest
            t.add(name, "-", "-", "-", "-", "-", "-", f"**error**: {short(exc)}", f"{time.perf_counter() - t0:.1f}")
            continue
        dt = time.perf_counter() - t0
        for j, (k, (r, f, d, er, ef)) in enumerate(errs.items()):
            t.add(name, k, g8(r), g8(f), g8(d), fmt_e(er), fmt_e(ef), verdict(er, ef), f"{dt:.1f}" if j == 0 else "")
            plot["t1"].append((f"{name}:{k}", er, ef, False))


def part_carrier(report: Report, quick: bool, plot: dict) -> None:
    t = Printer(
        report, "Table 1b: with the carrier (not the default)",
        ["case", "parameter", "reverse f32", "forward f32", "FD f64 (no carrier)", "rel err reverse",
         "rel err forward", f"within {TOL:g}", "time (s)"], "llrrrrrlr",
        intro="The same float32 gradients with `carrier=True`, i.e. with the plane-wave carrier exp(i2pi z/lambda) "
              "that the kernels now leave out (docs/precision.md section 1), against the float64 central "
              "difference of the default case (the intensity, hence the loss, is the same in exact arithmetic). "
              "This is what float32 gradients looked like before the fix; it is not what the library does by "
              "default.")
    for z in (0.01, 2.0):
        for kernel in ("asm", "fresnel"):
            name = f"{kernel}-{z}m"
            label = f"{name} with the carrier (not the default)"
            report.flush(progress=f"Table 1b: {label}")
            t0 = time.perf_counter()
            try:
                with sampling_notes(report.note, f"Table 1b {label}"):
                    params, loss = tp.CASES[name]
                    _, _, fd = gradients(name, params, loss)
                    if kernel == "asm":
                        cp, closs = tp.transfer_case(functools.partial(wm.asm, carrier=True), z)
                    else:
                        cp, closs = tp.sft_case(z, carrier=True)
                    rev, fwd = tp.float32_gradients(cp, closs)
            except Exception as exc:
                t.add(label, "-", "-", "-", "-", "-", "-", f"**error**: {short(exc)}",
                      f"{time.perf_counter() - t0:.1f}")
                continue
            dt = time.perf_counter() - t0
            for j, k in enumerate(params):
                er, ef = rel(rev[k], fd[k]), rel(fwd[k], fd[k])
                ok = "yes" if (np.isfinite(er) and np.isfinite(ef) and max(er, ef) <= TOL) else "no"
                t.add(label, k, g8(rev[k]), g8(fwd[k]), g8(fd[k]), fmt_e(er), fmt_e(ef), ok,
                      f"{dt:.1f}" if j == 0 else "")
                plot["t1"].append((f"{name}+carrier:{k}", er, ef, True))


# --------------------------------------------------------------------------------------------------------------------
# 2a: grazing facets
# --------------------------------------------------------------------------------------------------------------------

FACET_SIZE = 4e-6  # (m): 8 wavelengths, so that the brute-force quadrature converges to ~1e-12


def facet_reference(v, fx, fy, lam, m, chunk_points=3_000_000):
    """``(n.k/w) int_T exp(-i2pi (k - z/lambda).r) dS`` by the composite quadrature with ``m`` sub-divisions per
    edge (numpy float64); zero where evanescent or ``n.k <= 0``. ``v`` (3, 3), ``fx``, ``fy`` (P,)."""
    bary, wts = helpers.triangle_quadrature(m)
    e1, e2 = v[1] - v[0], v[2] - v[0]
    cr = np.cross(e1, e2)
    area = np.linalg.norm(cr) / 2
    n = cr / np.linalg.norm(cr)
    if n[2] < 0:
        n = -n
    centroid = v.mean(axis=0)
    pts = bary @ (v - centroid)  # (K, 3), relative to the centroid
    s = (lam * fx) ** 2 + (lam * fy) ** 2
    prop = s < 1
    w = np.where(prop, np.sqrt(np.where(prop, 1 - s, 1.0)) / lam, 0.0)
    nk = n[0] * fx + n[1] * fy + n[2] * w
    ok = prop & (nk > 0)
    q = np.stack([fx, fy, w - 1 / lam], axis=-1)  # (P, 3); w - 1/lambda naive: |r| ~ um, so ~1e-15 cycles lost
    out = np.zeros(len(fx), np.complex128)
    step = max(1, chunk_points // len(pts))
    for i in range(0, len(fx), step):
        sl = slice(i, i + step)
        ph = 2 * np.pi * (pts @ q[sl].T)  # (K, p)
        integral = area * (wts @ (np.cos(ph) - 1j * np.sin(ph)))
        integral *= np.exp(-2j * np.pi * (q[sl] @ centroid))
        out[sl] = np.where(ok[sl], nk[sl] / np.where(ok[sl], w[sl], 1.0) * integral, 0)
    return out


def facet_samples(quick: bool):
    interior = (0.0, 0.25, 0.5, 0.75, 0.9, 0.99)
    edge = (0.999, 0.9999, 1 - 1e-5, 1 - 1e-6)
    beyond = (1.0, 1.0001)
    phis = (-90, 0, 90) if quick else (-90, -60, 0, 30, 90, 200)
    groups = {}
    for gname, radii in (("interior", interior), ("edge", edge), ("beyond", beyond)):
        fx, fy = [], []
        for phi in phis:
            for r in radii:
                if r == 0 and phi != phis[0]:
                    continue
                fx.append(r * math.cos(math.radians(phi)) / LAM)
                fy.append(r * math.sin(math.radians(phi)) / LAM)
        groups[gname] = (r32(np.array(fx)), r32(np.array(fy)))  # float32-representable: both dtypes see these
    return groups


def part_grazing(report: Report, quick: bool, plot: dict) -> None:
    tilts = (85.0, 89.9) if quick else (80.0, 85.0, 89.0, 89.9)
    ms = (64, 128) if quick else (128, 256)
    t = Printer(
        report, "Table 2a: grazing facets (`facet_spectrum`)", HEAD2, "llllrl",
        intro=f"`tilted_facet({FACET_SIZE * 1e6:g} um, depth 0, theta)`, lambda = {LAM * 1e9:g} nm, lit along +z. "
              "Frequencies, vertices and wavelength are float32-representable (rounded once), so one reference "
              f"serves both dtypes: the quadrature of m = {ms[0]} and {ms[1]} sub-divisions per edge, Richardson "
              "extrapolated (order 6). Value error = max |H - R| / max |R| over the set. 'interior': |lambda f| <= "
              "0.99; 'edge': 0.999 <= |lambda f| <= 1 - 1e-6; the Jacobian finiteness also covers |lambda f| = 1 "
              "and 1.0001 (H must be finite there; beyond the edge exactly 0).")
    groups = facet_samples(quick)
    lam = r32(LAM)

    def parts(v, lam, fx, fy):
        h = wm.facet_spectrum(v, fx, fy, lam)
        return jnp.concatenate([jnp.real(h), jnp.imag(h)])

    value = jax.jit(lambda v, fx, fy, lam: wm.facet_spectrum(v, fx, fy, lam))
    jac = jax.jit(jax.jacrev(parts, argnums=(0, 1)))
    for theta in tilts:
        v = r32(tp.tilted_facet(FACET_SIZE, 0.0, math.radians(theta)))
        report.flush(progress=f"Table 2a: theta = {theta:g} deg")
        t0 = time.perf_counter()
        try:
            ref = {}
            ref_err = {}
            for g in ("interior", "edge"):
                fx, fy = groups[g]
                i1, i2 = (facet_reference(v, fx, fy, lam, m) for m in ms)
                ref[g] = i2 + (i2 - i1) / 63
                ref_err[g] = float(np.max(np.abs(i2 - i1)) / 63 / np.max(np.abs(ref[g])))
            t_ref = time.perf_counter() - t0
        except Exception as exc:
            t.add(f"theta = {theta:g} deg", "-", "-", "-", f"{time.perf_counter() - t0:.1f}",
                  f"**error** (reference): {short(exc)}")
            continue
        # float32 gradient of the interior loss vs float64 differences (Table 1's helpers)
        fxi, fyi = groups["interior"]
        wi = tp.weights(fxi.shape, seed=5)

        def loss(p, rd, fxi=fxi, fyi=fyi, wi=wi):
            h = wm.facet_spectrum(p["vertices"], jnp.asarray(fxi, rd), jnp.asarray(fyi, rd), p["wavelength"])
            return jnp.sum(jnp.asarray(wi, rd) * jnp.abs(h / FACET_SIZE**2) ** 2)

        try:
            with sampling_notes(report.note, f"2a theta={theta:g}"):
                ge = grad_errors(f"grazing-{theta:g}", {"vertices": v, "wavelength": lam}, loss)
            gtxt = ", ".join(f"{k}: rev {fmt_e(e[3])} / fwd {fmt_e(e[4])}" for k, e in ge.items())
        except Exception as exc:
            ge, gtxt = None, f"error: {short(exc, 120)}"
        for name, rd in DTYPES.items():
            t1 = time.perf_counter()
            for g in ("interior", "edge"):
                fx, fy = groups[g]
                fxb, fyb = groups["beyond"]
                fxa, fya = np.concatenate([fx, fxb]), np.concatenate([fy, fyb])
                try:
                    args = (jnp.asarray(v, rd), jnp.asarray(fx, rd), jnp.asarray(fy, rd), jnp.asarray(lam, rd))
                    h = np.asarray(value(*args))
                    R = ref[g]
                    err = float(np.max(np.abs(h - R)) / np.max(np.abs(R)))
                    big = np.abs(R) > 1e-3 * np.max(np.abs(R))
                    per = float(np.max(np.abs(h - R)[big] / np.abs(R[big])))
                    jv, jl = jac(jnp.asarray(v, rd), jnp.asarray(lam, rd), jnp.asarray(fxa, rd),
                                 jnp.asarray(fya, rd))
                    bad, tot = nonfinite(jv, jl)
                    hb = np.asarray(value(args[0], jnp.asarray(fxb, rd), jnp.asarray(fyb, rd), args[3]))
                    badv, _ = nonfinite(h, hb)
                    fin = f"finite: {'yes' if bad == 0 else 'no'} ({bad} of {tot} Jacobian entries non-finite)"
                    s = (lam * fx) ** 2 + (lam * fy) ** 2
                    if g == "interior":
                        gradient = (gtxt + "; " if rd == F32 else "") + fin
                        note = (f"{len(fx)} samples; per-sample rel. err (|R| > 1e-3 max) {fmt_e(per)}; "
                                f"quadrature error ~{fmt_e(ref_err[g])} (finer rule, before extrapolation); values "
                                f"non-finite: {badv}")
                    else:
                        cond = float(np.max(np.finfo(rd).eps * s / (2 * np.maximum(1 - s, 1e-300))))
                        gradient = fin + " (edge and |lambda f| = 1, 1.0001)"
                        note = (f"{len(fx)} samples; per-sample rel. err {fmt_e(per)}; conditioning of w: "
                                f"eps s / (2(1 - s)) up to {fmt_e(cond)}; quadrature error ~{fmt_e(ref_err[g])}; "
                                f"at |lambda f| = 1, 1.0001: max |H| / max |R| = "
                                f"{fmt_e(float(np.max(np.abs(hb)) / np.max(np.abs(R))))}; values non-finite: {badv}")
                    dt = time.perf_counter() - t1 + (t_ref if (rd == F32 and g == "interior") else 0)
                    t.add(f"theta = {theta:g} deg, {g}", name, fmt_e(err), gradient, f"{dt:.1f}", note)
                    plot["t2a"].append((theta, g, name, err))
                except Exception as exc:
                    t.add(f"theta = {theta:g} deg, {g}", name, "-", "-", f"{time.perf_counter() - t1:.1f}",
                          f"**error**: {short(exc)}")


# --------------------------------------------------------------------------------------------------------------------
# 2b: singular frequencies of triangle_spectrum (mpmath reference)
# --------------------------------------------------------------------------------------------------------------------

TRIANGLES = {
    "generic": np.array([[-2.1e-6, -1.3e-6], [7.9e-6, 0.4e-6], [1.2e-6, 6.1e-6]]),
    "x-axis edge": np.array([[0.0, 0.0], [10e-6, 0.0], [3e-6, 7e-6]]),
}
OFFSETS = (0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3)
RHOS = (2e4, 2e5, 8e5)  # |f| (cycles/m)


def _mp_E(g):
    """``int_0^1 exp(-i2pi g x) dx`` (exact at g = 0, no cancellation near it)."""
    if g == 0:
        return mpmath.mpf(1)
    c = -2j * mpmath.pi * g
    return mpmath.expm1(c) / c


def _mp_xexp(c):
    """``int_0^1 x exp(c x) dx``: a series for small |c|, the closed form otherwise."""
    if abs(c) < 0.5:
        total, term, n = mpmath.mpf(0), mpmath.mpf(1), 0
        eps = mpmath.mpf(10) ** (-mpmath.mp.dps - 5)
        while True:
            add = term / (n + 2)
            total += add
            if abs(add) < eps:
                return total
            n += 1
            term = term * c / n
    return mpmath.exp(c) / c - mpmath.expm1(c) / c**2


def _mp_F(p, q):
    """The reference triangle (0,0), (1,0), (1,1): ``F(p, q) = (E(p) - E(p + q)) / (i2pi q)``, limits at q = 0."""
    if q == 0:
        return _mp_xexp(-2j * mpmath.pi * p)
    return (_mp_E(p) - _mp_E(p + q)) / (2j * mpmath.pi * q)


def mp_triangle(v, fx, fy):
    """``G(f) = |det A| exp(-i2pi f.a) F(A^T f)`` for ``r = a + A r_ref`` (affine theorem), in mpmath; ``v`` a 3 x 2
    list of mpf, ``fx``, ``fy`` mpf."""
    (x0, y0), (x1, y1), (x2, y2) = v
    ax, ay, bx, by = x1 - x0, y1 - y0, x2 - x1, y2 - y1  # A's columns: P1 - P0 and P2 - P1
    det = abs(ax * by - bx * ay)
    return det * mpmath.exp(-2j * mpmath.pi * (fx * x0 + fy * y0)) * _mp_F(ax * fx + ay * fy, bx * fx + by * fy)


def mp_reference(v, fx, fy):
    """(value at 50 digits, |value(50) - value(80)|, vertex derivative (3, 2) complex at 80 digits)."""
    with mpmath.workdps(50):
        vm = [[mpmath.mpf(float(c)) for c in row] for row in v]
        g50 = mp_triangle(vm, mpmath.mpf(float(fx)), mpmath.mpf(float(fy)))
    with mpmath.workdps(80):
        vm = [[mpmath.mpf(float(c)) for c in row] for row in v]
        fxm, fym = mpmath.mpf(float(fx)), mpmath.mpf(float(fy))
        g80 = mp_triangle(vm, fxm, fym)
        h = mpmath.mpf(10) ** -25 * mpmath.mpf(float(np.max(np.abs(v))))
        d = np.zeros((3, 2), np.complex128)
        for k in range(3):
            for c in range(2):
                vp = [row[:] for row in vm]
                vn = [row[:] for row in vm]
                vp[k][c] += h
                vn[k][c] -= h
                d[k, c] = complex((mp_triangle(vp, fxm, fym) - mp_triangle(vn, fxm, fym)) / (2 * h))
        diff = abs(g50 - g80)
    return complex(g50), float(diff / abs(g80)) if g80 != 0 else float(diff), d


def textbook_quotient(v, fx, fy, rd):
    """The symmetric quotient ``2|T| sum_i e^{a_i} / prod_{j != i} (a_i - a_j)`` in numpy at dtype ``rd``."""
    v = np.asarray(v, rd)
    e1, e2 = v[1] - v[0], v[2] - v[0]
    area2 = np.abs(e1[0] * e2[1] - e1[1] * e2[0])
    a = (-2j * np.pi * (rd(fx) * v[:, 0] + rd(fy) * v[:, 1])).astype(cdt(rd))
    with np.errstate(all="ignore"):
        s = sum(np.exp(a[i]) / np.prod([a[i] - a[j] for j in range(3) if j != i]) for i in range(3))
        return complex(area2 * s)


def singular_points():
    """``[(group label, vertices (3, 2), fx, fy)]`` in float64."""
    pts = []
    for tname, v in TRIANGLES.items():
        for i, j in ((0, 1), (1, 2), (2, 0)):
            e = v[j] - v[i]
            eh = e / np.linalg.norm(e)
            dh = np.array([-eh[1], eh[0]])  # perpendicular to the edge: f.(P_j - P_i) = 0 on the line
            if tname == "x-axis edge" and (i, j) == (0, 1):
                dh, eh = np.array([0.0, 1.0]), np.array([1.0, 0.0])  # exactly fx = 0
            for off in OFFSETS:
                for rho in RHOS:
                    f = rho * (dh + off * eh)
                    label = "exactly on a line" if off == 0 else f"{off:g} off a line"
                    pts.append((label, v, f[0], f[1]))
        pts.append(("f = 0", v, 0.0, 0.0))
    return pts


def part_singular(report: Report, quick: bool, plot: dict) -> None:
    t = Printer(
        report, "Table 2b: singular frequencies (`triangle_spectrum`)", HEAD2, "llllrl",
        intro="Points exactly on and off (relative, along the edge) each singular line of two triangles (a generic "
              f"one and one with an edge on the x axis), |f| = {', '.join(f'{r:g}' for r in RHOS)} cycles/m, and "
              "f = 0; reference: the reference-triangle closed form mapped by the affine theorem in mpmath (50 "
              "digits; its vertex derivative by an 80-digit central difference). Value error: max |G - R| / |R|; "
              "gradient error: max ||dG - dR|| / ||dR|| over the 6 vertex coordinates, for `jax.grad` (Re and Im) "
              "and `jax.jacfwd`.")
    pts = singular_points()
    if quick:
        pts = [p for p in pts if p[0] in ("exactly on a line", "1e-15 off a line", "1e-09 off a line",
                                          "0.001 off a line", "f = 0")]
    G = lambda v, a, b: wm.triangle_spectrum(v, a, b)  # noqa: E731
    val = jax.jit(jax.vmap(G))

    def rev_one(v, a, b):
        return (jax.grad(lambda v: jnp.real(G(v, a, b)))(v)
                + 1j * jax.grad(lambda v: jnp.imag(G(v, a, b)))(v))

    rev = jax.jit(jax.vmap(rev_one))
    fwd = jax.jit(jax.vmap(jax.jacfwd(G)))
    labels = list(dict.fromkeys(p[0] for p in pts))
    for name, rd in DTYPES.items():
        report.flush(progress=f"Table 2b: {name}")
        t0 = time.perf_counter()
        try:
            V = np.stack([np.asarray(p[1], rd) for p in pts])
            FX = np.array([p[2] for p in pts], rd)
            FY = np.array([p[3] for p in pts], rd)
            with sampling_notes(report.note, f"2b {name}"):
                g = np.asarray(val(jnp.asarray(V), jnp.asarray(FX), jnp.asarray(FY)))
                gr = np.asarray(rev(jnp.asarray(V), jnp.asarray(FX), jnp.asarray(FY)))
                gf = np.asarray(fwd(jnp.asarray(V), jnp.asarray(FX), jnp.asarray(FY)))
            t_jax = time.perf_counter() - t0
            refs = [mp_reference(V[i].astype(F64), float(FX[i]), float(FY[i])) for i in range(len(pts))]
            t_all = time.perf_counter() - t0
        except Exception as exc:
            t.add("all points", name, "-", "-", f"{time.perf_counter() - t0:.1f}", f"**error**: {short(exc)}")
            continue
        for label in labels:
            idx = [i for i, p in enumerate(pts) if p[0] == label]
            ve = max(rel(g[i], refs[i][0]) for i in idx)
            re_ = max(np.linalg.norm(gr[i] - refs[i][2]) / np.linalg.norm(refs[i][2]) for i in idx)
            fe = max(np.linalg.norm(gf[i] - refs[i][2]) / np.linalg.norm(refs[i][2]) for i in idx)
            mp_chk = max(refs[i][1] for i in idx)
            tb = [rel(textbook_quotient(V[i], FX[i], FY[i], rd), refs[i][0]) for i in idx]
            tb_fin = [x for x in tb if np.isfinite(x)]
            tb_txt = fmt_e(max(tb_fin)) if tb_fin else "-"
            if len(tb_fin) < len(tb):
                tb_txt += f", non-finite at {len(tb) - len(tb_fin)} of {len(tb)} points"
            bad, _ = nonfinite(g[idx], gr[idx], gf[idx])
            note = (f"{len(idx)} points; textbook quotient ({name}): max rel err {tb_txt}; "
                    f"mpmath 50 vs 80 digits {fmt_e(mp_chk)}; non-finite outputs: {bad}")
            t.add(label, name, fmt_e(ve), f"grad {fmt_e(re_)} / jacfwd {fmt_e(fe)}",
                  f"{t_all:.1f} (all {name} rows)" if label == labels[0] else "", note)
            plot["t2b"].append((label, name, ve, max(re_, fe)))
        report.note(f"2b {name}: jax (compile included) {t_jax:.1f} s, mpmath references {t_all - t_jax:.1f} s.")


# --------------------------------------------------------------------------------------------------------------------
# 2c: a DFT sample exactly on the evanescent edge
# --------------------------------------------------------------------------------------------------------------------


def part_edge(report: Report, quick: bool, plot: dict) -> None:
    n, dx = 32, 0.2e-6
    lam = n * dx / 12  # frequency index 12 of 32 (24 of the padded 64) sits on 1/lambda
    z = 2e-6
    t = Printer(
        report, "Table 2c: a DFT frequency exactly on the evanescent edge (`asm`)", HEAD2, "llllrl",
        intro=f"{n} x {n} samples at {dx * 1e6:g} um, lambda = {n}dx/12 = {lam * 1e9:.4g} nm (the DFT frequency "
              f"12/(N dx), 24/(2N dx) on the padded grid, is 1/lambda), z = {z * 1e6:g} um; a Gaussian-enveloped "
              "random complex field. Gradient of `sum w |out|^2 + Re sum conj(t) out` w.r.t. the field, lambda and "
              "z (reverse mode). No reference: finiteness and the largest |gradient|. Where a dtype rounds the "
              "edge sample's (lambda f)^2 to just below 1 (the note), that sample propagates and dw/dlambda ~ 1/w "
              "makes |dL/dlambda| much larger than where it is exactly evanescent: each is the derivative of its "
              "own rounded problem; the loss itself is not differentiable at the edge.")
    rng = np.random.default_rng(0)
    x = helpers.centred(n, dx)
    env = np.exp(-(x[None, :] ** 2 + x[:, None] ** 2) / (n * dx / 5) ** 2)
    u0 = env * (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)))
    w = rng.uniform(size=(n, n))
    tt = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    variants = {"bandlimit on": {}, "bandlimit off": {"bandlimit": False}, "periodic": {"periodic": True}}
    for vname, kw in variants.items():
        for name, rd in DTYPES.items():
            t0 = time.perf_counter()
            try:
                cd = cdt(rd)
                m = n if kw.get("periodic") else 2 * n
                # (lambda f)^2 as the kernel forms it: fft_freqs(m, dx)^2 lambda^2, in the row's dtype
                f = fft_freqs(m, jnp.asarray(dx, rd))
                s = np.asarray(f**2 * jnp.asarray(lam, rd) ** 2).astype(F64)
                closest = float(np.min(np.abs(1 - s)))
                side = "inside the band" if np.any((s < 1) & (np.abs(1 - s) == closest)) else "on/beyond the edge"
                W, T = jnp.asarray(w, rd), jnp.asarray(tt, cd)

                def loss(u, lam_, z_, kw=kw, W=W, T=T):
                    out = wm.asm(u, dx, lam_, z_, **kw)
                    return jnp.sum(W * jnp.abs(out) ** 2) + jnp.real(jnp.sum(jnp.conj(T) * out))

                with sampling_notes(report.note, f"2c {vname} {name}"):
                    val = float(loss(jnp.asarray(u0, cd), rd(lam), rd(z)))
                    gu, gl, gz = jax.grad(loss, argnums=(0, 1, 2))(jnp.asarray(u0, cd), jnp.asarray(lam, rd),
                                                                   jnp.asarray(z, rd))
                bad, tot = nonfinite(gu, gl, gz)
                gmax = max(float(np.max(np.abs(np.asarray(gu)))), abs(float(gl)), abs(float(gz)))
                t.add(f"{vname}", name, f"finite: {'yes' if np.isfinite(val) else 'no'}",
                      f"finite: {'yes' if bad == 0 else 'no'} ({bad} of {tot} non-finite); max |grad| {gmax:.3g}",
                      f"{time.perf_counter() - t0:.1f}",
                      f"|dL/dlambda| {abs(float(gl)):.3g}, |dL/dz| {abs(float(gz)):.3g}, max |dL/du| "
                      f"{float(np.max(np.abs(np.asarray(gu)))):.3g}; the sample nearest the edge, as the kernel forms "
                      f"(lambda f)^2 in {name}: |1 - (lambda f)^2| = {closest:.2g} ({side})")
            except Exception as exc:
                t.add(vname, name, "-", "-", f"{time.perf_counter() - t0:.1f}", f"**error**: {short(exc)}")


# --------------------------------------------------------------------------------------------------------------------
# 2d: float32 at long distances (Gaussian beam, closed form)
# --------------------------------------------------------------------------------------------------------------------


def gaussian_beam(x, y, w0, lam, z):
    """Paraxial Gaussian beam with Gouy phase, no carrier: ``exp(-r^2/(w0^2 (1 + iz/zR))) / (1 + iz/zR)``."""
    zr = math.pi * w0**2 / lam
    qf = 1 + 1j * z / zr
    return np.exp(-(x[None, :] ** 2 + y[:, None] ** 2) / (w0**2 * qf)) / qf


def part_distance(report: Report, quick: bool, plot: dict) -> None:
    zs = (0.01, 2.0, 100.0) if quick else (0.01, 0.3, 2.0, 10.0, 100.0)
    n = 128 if quick else 256
    t = Printer(
        report, "Table 2d: long distances (`asm`, `fresnel`, Gaussian beam)", HEAD2, "llllrl",
        intro=f"{n} x {n} samples, lambda = {LAM * 1e9:g} nm, w0 = sqrt(lambda z / pi); asm on a window of 16 w0, "
              "fresnel at dx = sqrt(lambda z / N). Parameters rounded to float32 for both dtypes, the reference "
              "(paraxial closed form with Gouy phase) at the rounded values. Value error: intensity relative L2 / "
              "field relative L2 after removing the best global phase; the note gives that phase (rad). Gradient "
              "error: max over the parameters of the float32 (reverse, forward) vs float64-difference error of the "
              "same kernel's acceptance case at this distance (Table 1; at 100 m built here by "
              "`test_precision.transfer_case` / `sft_case`).")
    for kernel in ("asm", "fresnel"):
        for z in zs:
            w0 = math.sqrt(LAM * z / math.pi)
            dx = r32(16 * w0 / n if kernel == "asm" else math.sqrt(LAM * z / n))
            lam, zz = r32(LAM), r32(z)
            x = helpers.centred(n, dx)
            u0 = np.exp(-(x[None, :] ** 2 + x[:, None] ** 2) / w0**2)
            # gradient column
            cname = f"{kernel}-{z}m"
            gtxt = "-"
            try:
                if cname in tp.CASES and cname in GRADS:
                    ge = grad_errors(cname, *tp.CASES[cname])
                elif z == 100.0:
                    case = tp.transfer_case(wm.asm, z) if kernel == "asm" else tp.sft_case(z)
                    with sampling_notes(report.note, f"2d {cname} gradient"):
                        ge = grad_errors(cname, *case)
                else:
                    ge = None
                if ge is not None:
                    worst = max(max(e[3], e[4]) for e in ge.values())
                    gtxt = f"{fmt_e(worst)} ({'pass' if worst <= TOL else '**FAIL**'})"
                else:
                    gtxt = "in Table 1 (not run here)" if cname in tp.CASES else "-"
            except Exception as exc:
                gtxt = f"error: {short(exc, 120)}"
            for name, rd in DTYPES.items():
                t0 = time.perf_counter()
                try:
                    with sampling_notes(report.note, f"2d {kernel} z={z:g} {name}"):
                        uc = jnp.asarray(u0, cdt(rd))
                        if kernel == "asm":
                            out = np.asarray(wm.asm(uc, rd(dx), rd(lam), rd(zz)))
                            xo = x
                        else:
                            o, dxo = wm.fresnel(uc, rd(dx), rd(lam), rd(zz))
                            out = np.asarray(o)
                            xo = helpers.centred(n, lam * zz / (n * dx))
                    ref = gaussian_beam(xo, xo, w0, lam, zz)
                    ie = helpers.rel_l2(np.abs(out) ** 2, np.abs(ref) ** 2)
                    aligned = helpers.remove_global_phase(out, ref)
                    fe = helpers.rel_l2(aligned, ref)
                    phase = float(np.angle(np.vdot(out.ravel(), ref.ravel())))
                    bad, _ = nonfinite(out)
                    t.add(f"{kernel}, z = {z:g} m", name, f"{fmt_e(ie)} / {fmt_e(fe)}", gtxt if rd == F32 else "",
                          f"{time.perf_counter() - t0:.1f}",
                          f"global phase {phase:+.2e} rad; z/lambda = {zz / lam:.3g}; non-finite: {bad}")
                    plot["t2d"].append((kernel, name, z, ie, fe))
                except Exception as exc:
                    t.add(f"{kernel}, z = {z:g} m", name, "-", gtxt if rd == F32 else "",
                          f"{time.perf_counter() - t0:.1f}", f"**error**: {short(exc)}")


# --------------------------------------------------------------------------------------------------------------------
# 2e: extreme Fresnel numbers (square aperture, Fresnel integrals)
# --------------------------------------------------------------------------------------------------------------------

APERTURE = 1e-3  # side (m)


def part_fresnel_number(report: Report, quick: bool, plot: dict) -> None:
    n = 256 if quick else 512
    nfs = (1e-2, 1.0, 1e2, 1e4)
    a = APERTURE
    t = Printer(
        report, "Table 2e: extreme Fresnel numbers (square aperture)", HEAD2, "llllrl",
        intro=f"Side a = {a * 1e3:g} mm, lambda = {LAM * 1e9:g} nm, {n} x {n} samples; `fresnel_transfer` and `asm` "
              "on a window of 2a, `fresnel` on a window chosen so that its output window is about 4 (a + 2 lambda "
              "z/a) (at least 1.25 a). Reference: the product of two 1D Fresnel-integral solutions (scipy), on the "
              "kernel's output grid. Value error: intensity relative L2. A refusal's message is the note. The "
              "errors are discretisation (equal in both dtypes): the band limit of the 2a window at N_F = 1, the "
              "pitch (hard edge) at large N_F.")
    for nf in nfs:
        z = a * a / (LAM * nf)
        for kernel in ("fresnel_transfer", "asm", "fresnel"):
            if kernel == "fresnel":
                window = max(1.25 * a, n * LAM * z / (4 * (a + 2 * LAM * z / a)))
            else:
                window = 2 * a
            dx = window / n
            x = helpers.centred(n, dx)
            for name, rd in DTYPES.items():
                t0 = time.perf_counter()
                label = f"N_F = {nf:g} (z = {z:.3g} m), {kernel}"
                try:
                    ap = np.asarray(wm.rect_aperture((n, n), dx, a))
                    uc = jnp.asarray(ap, cdt(rd))
                    with sampling_notes(report.note, f"2e {label} {name}"):
                        if kernel == "fresnel":
                            o, dxo = wm.fresnel(uc, rd(dx), rd(LAM), rd(z))
                            xo = helpers.centred(n, float(LAM * z / (n * dx)))
                        else:
                            o = getattr(wm, kernel)(uc, rd(dx), rd(LAM), rd(z))
                            xo = x
                        out = np.asarray(o)
                    u1 = helpers.fresnel_rect_1d(xo, a, LAM, z)
                    ref = u1[:, None] * u1[None, :]
                    ie = helpers.rel_l2(np.abs(out) ** 2, np.abs(ref) ** 2)
                    bad, _ = nonfinite(out)
                    band = ""
                    if kernel != "fresnel":  # the band limit (docs/sampling.md), as a fraction of Nyquist 1/(2dx)
                        du = 1 / (2 * n * dx)
                        ulim = (1 / (LAM * math.sqrt((2 * du * z) ** 2 + 1)) if kernel == "asm"
                                else 1 / (2 * du * LAM * z))
                        band = f"; band limit |u| < {min(ulim * 2 * dx, 1):.3g} of Nyquist ({ulim / du:.3g} du)"
                    t.add(label, name, fmt_e(ie), "-", f"{time.perf_counter() - t0:.1f}",
                          f"dx = a/{a / dx:.3g}, output pitch = a/{a / (xo[1] - xo[0]):.3g}{band}; non-finite: {bad}")
                    plot["t2e"].append((kernel, name, nf, ie))
                except ValueError as exc:
                    t.add(label, name, "refused", "-", f"{time.perf_counter() - t0:.1f}", f"refused: {short(exc)}")
                except Exception as exc:
                    t.add(label, name, "-", "-", f"{time.perf_counter() - t0:.1f}", f"**error**: {short(exc)}")


# --------------------------------------------------------------------------------------------------------------------
# 2f: cdfr in float32 vs float64, and its distance gradient
# --------------------------------------------------------------------------------------------------------------------


def part_cdfr(report: Report, quick: bool, plot: dict) -> None:
    Ls = (0.3, 10.0) if quick else (0.3, 2.0, 10.0)
    t = Printer(
        report, "Table 2f: `cdfr` in float32 vs float64", HEAD2, "llllrl",
        intro="`test_precision.eye_case(L)` (128 x 128, 3 mm pupil, focused at 1.15 L). Value error: retinal "
              "intensity relative L2, float32 against float64 (the same case, parameters cast). Gradient error: "
              "the float32 derivative of the case's loss w.r.t. the distance, reverse / forward, vs the float64 "
              "central difference.")
    for L in Ls:
        name = f"cdfr-{L}m"
        t0 = time.perf_counter()
        try:
            captured = {}

            def spy(*args, **kw):
                out = wm.cdfr(*args, **kw)
                captured["out"] = out
                return out

            params, loss = tp.eye_case(L, kernel=spy)
            outs = {}
            with sampling_notes(report.note, f"2f {name}"):
                for dn, rd in (("float32", jnp.float32), ("float64", jnp.float64)):
                    loss(tp.as_dtype(params, rd), rd)
                    outs[dn] = np.asarray(captured["out"][0])
                ge = grad_errors(name, *tp.CASES[name])
            ie = helpers.rel_l2(np.abs(outs["float32"]) ** 2, np.abs(outs["float64"]) ** 2)
            r, f, d, er, ef = ge["distance"]
            others = ", ".join(f"{k} {fmt_e(max(e[3], e[4]))}" for k, e in ge.items() if k != "distance")
            fin = all(np.isfinite([r, f]))
            t.add(f"cdfr, L = {L:g} m", "float32", fmt_e(ie),
                  f"{fmt_e(er)} / {fmt_e(ef)} ({'pass' if max(er, ef) <= TOL else '**FAIL**'})",
                  f"{time.perf_counter() - t0:.1f}",
                  f"d loss/d distance: f32 rev {g8(r)}, fwd {g8(f)}, f64 FD {g8(d)}; finite: {'yes' if fin else 'no'}; "
                  f"other parameters (worst of rev/fwd): {others}; dtypes of outputs "
                  f"{outs['float32'].dtype}/{outs['float64'].dtype}")
            plot["t2f"].append((L, ie, er, ef))
        except Exception as exc:
            t.add(f"cdfr, L = {L:g} m", "float32", "-", "-", f"{time.perf_counter() - t0:.1f}",
                  f"**error**: {short(exc)}")


# --------------------------------------------------------------------------------------------------------------------
# Plot
# --------------------------------------------------------------------------------------------------------------------


def plot(data: dict, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(17, max(5.5, 0.11 * len(data["t1"]) + 1.5)))
    ax = axes[0]
    rows = data["t1"]
    if rows:
        y = np.arange(len(rows))
        er = np.array([max(r[1], 1e-17) for r in rows])
        ef = np.array([max(r[2], 1e-17) for r in rows])
        col = ["C3" if r[3] else "C0" for r in rows]
        ax.scatter(er, y, c=col, marker="o", s=12, label="reverse")
        ax.scatter(ef, y, c=col, marker="x", s=12, label="forward")
        ax.axvline(TOL, color="k", ls="--", lw=1, label=f"acceptance {TOL:g}")
        ax.set_xscale("log")
        ax.set_yticks(y, [r[0] for r in rows], fontsize=6)
        ax.set_ylim(len(rows) - 0.5, -0.5)  # first row on top
        ax.set_xlabel("relative error vs float64 FD")
        ax.set_title("Table 1: float32 gradients (red: with the carrier)", fontsize=9)
        ax.legend(fontsize=7)
    ax = axes[1]
    for kernel, mk in (("asm", "o"), ("fresnel", "s")):
        for dn, ls in (("float32", "-"), ("float64", ":")):
            pts = sorted((z, ie) for k, d, z, ie, _ in data["t2d"] if k == kernel and d == dn)
            if pts:
                ax.plot([p[0] for p in pts], [max(p[1], 1e-17) for p in pts], ls, marker=mk,
                        label=f"{kernel} {dn}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("z (m)")
    ax.set_ylabel("intensity relative L2 vs closed form")
    ax.set_title("Table 2d: Gaussian beam at long distances", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    ax = axes[2]
    labels = list(dict.fromkeys(r[0] for r in data["t2b"]))
    for dn, mk, colour in (("float32", "o", "C0"), ("float64", "s", "C1")):
        vals = {r[0]: r for r in data["t2b"] if r[1] == dn}
        xs = [i for i, lab in enumerate(labels) if lab in vals]
        ax.plot(xs, [max(vals[labels[i]][2], 1e-17) for i in xs], mk + "-", color=colour, label=f"value {dn}")
        ax.plot(xs, [max(vals[labels[i]][3], 1e-17) for i in xs], mk + "--", color=colour, mfc="none",
                label=f"gradient {dn}")
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("max relative error vs mpmath")
    ax.set_title("Table 2b: triangle_spectrum near its singular lines", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    fig.suptitle(f"wavemoire numerical stability, JAX {jax.default_backend()}")
    fig.tight_layout()
    save_plot(fig, path, dpi=120)


# --------------------------------------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------------------------------------

PARTS = {"table1": part_table1, "carrier": part_carrier, "grazing": part_grazing, "singular": part_singular,
         "edge": part_edge, "distance": part_distance, "fresnel-number": part_fresnel_number, "cdfr": part_cdfr}


def main(argv=None) -> None:
    ap = script_args(__doc__, PARTS, "fewer cases: Table 1 on test_precision's default set, fewer tilts, offsets, distances, "
                         "smaller grids", budget=None, repeats=False)
    args = ap.parse_args(argv)

    import scipy

    data: dict = {"t1": [], "t2a": [], "t2b": [], "t2d": [], "t2e": [], "t2f": []}
    report = Report(output_dir(args), "stability", "Numerical stability: float32 gradients and stiff cases",
                    plot=lambda p: plot(data, p),
                    machine=[f"scipy {scipy.__version__}", f"mpmath {mpmath.__version__}"], argv=argv)
    report.text(
        "float32 gradients of the acceptance cases against float64 central differences (Table 1), and stiff or "
        "extreme cases against references computed in the script with numpy, scipy and mpmath (Table 2). See the "
        "docstring of `benchmarks/stability.py` for the exact set-ups. Errors are relative unless said otherwise; "
        "times are wall times including compilation, on a shared machine.", flush=False)
    with report:
        table2 = False
        for i, part in enumerate(args.parts):
            if part not in ("table1", "carrier") and not table2:
                table2 = True
                report.section("Table 2: stiff and extreme cases",
                               "Each row: case, dtype, value error against the reference, gradient error (or "
                               "finiteness where there is no reference), wall time, note.")
            report.flush(progress=f"{i} of {len(args.parts)} parts done, now {part}", plot=i > 0)
            PARTS[part](report, args.quick, data)
        report.progress = f"parts: {', '.join(args.parts)}"
    print(f"\nwrote {report.written()}")


if __name__ == "__main__":
    sys.exit(main())
