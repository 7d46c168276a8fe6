"""Kernel cost against textbook forms and against the FFTs they need, and the cost of their gradients: same-run
ratios, never absolute times to assert on.

What is measured
----------------
Every function below is wrapped in ``jax.jit`` with its physical inputs traced (vertices, frequencies,
wavelength, pitch, distances: the way a gradient-based fit calls them, so the library's value checks run as
``error_if`` at run time); compilation is excluded (``lower(...).compile()``), one warm-up call, then the
functions of one group are timed in alternation (A, B, A, B, ...; ``_bench.median_times``) so that they share the
machine's momentary load, and the median of up to ``--repeats`` calls is reported (fewer when a group would take
more than ``--budget`` s). The ratios are the result; the absolute times depend on the (shared) machine.

**1. Facet kernels vs textbook closed forms** (complex64 = float32 inputs, and complex128; x64 on):

* ``triangle_spectrum(vertices (T, 1, 3, 2), fx (1, P), fy (1, P))`` against the textbook symmetric form of the
  2D triangle's Fourier transform, ``2|T| sum_i e^{a_i} / prod_{j != i} (a_i - a_j)``, ``a_i = -i2pi f.P_i``,
  written in jnp here (three complex exponentials and two complex divisions per sample; singular wherever two
  ``f.P_i`` coincide, which the library's form is not). Random triangles (vertices uniform in +-10 um) and
  random frequencies (uniform in +-1e6 cycles/m, so ``f.P_i`` spans about +-20 cycles);
* ``facet_spectrum(vertices (F, 1, 1, 3, 3), fx, fy (1, n, n), wavelength)`` against the textbook 3D form
  ``H = a (n.k / w) 2|T| sum_i e^{a_i} / prod_{j != i} (a_i - a_j)``, ``a_i = -i2pi (k - c/lambda).P_i``,
  ``k = (u, v, w)``, ``w = sqrt(1/lambda^2 - u^2 - v^2)``, the normal (``n_z > 0``) and area per facet, zero
  where evanescent or ``n.k <= 0``; random facets (vertices in +-10 um, z in +-3 um), lambda = 0.5 um, lit along
  +z, frequencies a grid over ``|u|, |v| <= 0.6/lambda``;
* ``mesh_spectrum`` of ``curved_panel(200 um, 160 um, sag 10 um)`` (a few hundred faces) on an n x n frequency
  grid against the textbook facet form summed over the faces, in a ``lax.scan`` over chunks of the size the
  library's default memory budget picks (the same loop structure, so the ratio compares the per-facet work). The
  grid is offset from the origin by a generic fraction of its pitch: at exactly ``u = v = 0`` the panel's edges
  give coinciding ``a_i`` and the textbook form divides by zero.

Reported: ns per (triangle or facet, frequency sample), ``wm/textbook``, and the agreement: the relative L2
difference between the two, at *generic* pairs only for the first two (pairs whose three phases ``f.P_i`` are at
least ``GAP`` = 0.02 cycles apart, away from the singular lines; their share is given). For complex64 each is also
compared with the complex128 textbook form (the reference there), so that float32 rounding is told apart from a
disagreement.

**2. Propagation kernels vs their FFTs** (complex64, x64 on but float32 inputs): ``asm`` and
``fresnel_transfer`` (z = 5 mm) and ``fresnel`` (z = 1.1 N dx^2 / lambda), N x N, dx = 4 um, lambda = 532 nm, a
circular aperture (``benchmarks/propagation.py``'s field), with ``dx``, ``lambda`` and ``z`` traced, against the
bare FFTs they need, which are ``benchmarks/propagation.py``'s baselines: for ``asm`` / ``fresnel_transfer``
``fft2(u, s=(2N, 2N))``, ``ifft2`` and the crop (the textbook padded convolution without its transfer function),
for ``fresnel`` one ``fft2`` of N x N. The same kernel with ``dx`` and ``lambda`` constant (``propagation.py``'s
own table) is timed in the same alternation. Target: kernel / FFTs <= 1.3.

**3. Gradient cost**: the time of ``jax.grad`` of an intensity loss ``sum(|out|^2 W)`` (``W`` fixed random
weights, traced) against the forward loss, both jitted, for ``asm`` / ``fresnel`` w.r.t. ``(dx, lambda, z)``,
``cdfr`` w.r.t. ``(dx, lambda, L, d, f, D)`` (a Gaussian object, the eye of ``benchmarks/eye.py``'s problem 1 at
the widest object window its chirp allows), ``triangle_spectrum`` w.r.t. the vertices and ``facet_spectrum``
w.r.t. the vertices and the wavelength, at the sizes of parts 1 and 2. Target: grad / forward <= 2.5.

Results go to ``speed.md`` (rewritten atomically after every row) and ``speed.png`` (the ratios against their
targets) in ``benchmarks/results/local/`` (git-ignored), or in ``benchmarks/results/`` with ``--write-results``.

Usage::

    .venv/bin/python benchmarks/speed.py [--quick] [--repeats 5] [--budget 20] [--parts facets propagation
                                         gradients] [--write-results]
"""

from __future__ import annotations

import gc
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)  # complex128 rows; the complex64 rows get float32 inputs

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import wavemoire as wm  # noqa: E402
from wavemoire.facets.mesh_field import DEFAULT_MEMORY_BUDGET, _chunk_size  # noqa: E402

import propagation  # noqa: E402  (its field, distances and FFT baselines; importing it configures nothing)
from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
    script_args, Report, fmt_e, fmt_spread, fmt_time, output_dir, pyplot, ratio, rel_l2, sampling_notes,
    save_plot, time_jit,
)

DTYPES = {"complex128": np.float64, "complex64": np.float32}  # output dtype -> real input dtype (complex128
# first: its textbook output is the reference of the complex64 row)
GAP = 0.02  # cycles: pairs whose phases f.P_i are closer than this are left out of the agreement check
LAM_FACET = 0.5e-6  # (m)
F_MAX = 0.6  # facet frequencies |u|, |v| <= F_MAX / lambda
PANEL = dict(width=200e-6, height=160e-6, sag=10e-6)
TARGET_PROP = 1.3  # kernel / FFTs
TARGET_GRAD = 2.5  # grad / forward

# Eye for the cdfr gradient (benchmarks/eye.py problem 1): unit magnification, 0.5 mm pupil, in focus.
EYE_LAM, EYE_L, EYE_PUPIL = 550e-9, wm.DEFAULT_EYE_LENGTH, 0.5e-3


@dataclass
class Sizes:
    triangles: int  # T
    tri_samples: int  # P (a square number: sqrt(P) x sqrt(P) random frequencies, flattened)
    facets: int  # F
    facet_grid: int  # n (n x n)
    panel: tuple[int, int]  # (nx, ny) cells of the curved panel: 2 nx ny faces
    mesh_grid: int
    prop: tuple[int, ...]  # N for part 2
    grad_n: int  # N for the asm / fresnel / cdfr gradients


NORMAL = Sizes(256, 64 * 64, 64, 128, (15, 10), 256, (1024, 2048), 1024)
QUICK = Sizes(64, 32 * 32, 16, 48, (6, 5), 64, (256, 512), 256)


# --------------------------------------------------------------------------------------------------------------------
# Textbook forms (jnp)
# --------------------------------------------------------------------------------------------------------------------


def textbook_divided_difference(t):
    """``sum_i e^{a_i} / prod_{j != i} (a_i - a_j)``, ``a_i = -i2pi t_i`` (``t`` (..., 3) in cycles)."""
    a = (-2j * jnp.pi) * t
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    return (jnp.exp(a1) / ((a1 - a2) * (a1 - a3)) + jnp.exp(a2) / ((a2 - a1) * (a2 - a3))
            + jnp.exp(a3) / ((a3 - a1) * (a3 - a2)))


def textbook_triangle(v, fx, fy):
    """Fourier transform of a 2D triangle's indicator, ``2|T| exp[a_1, a_2, a_3]`` by the quotient formula."""
    e1, e2 = v[..., 1, :] - v[..., 0, :], v[..., 2, :] - v[..., 0, :]
    area = 0.5 * jnp.abs(e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0])
    t = fx[..., None] * v[..., 0] + fy[..., None] * v[..., 1]
    return 2 * area * textbook_divided_difference(t)


def textbook_facet(v, fx, fy, lam, amp=1.0):
    """Angular spectrum of a uniform 3D triangle lit along +z: ``a (n.k / w) 2|T| exp[a_i]``,
    ``a_i = -i2pi (k - z/lambda).P_i``, zero where evanescent or ``n.k <= 0``."""
    e1, e2 = v[..., 1, :] - v[..., 0, :], v[..., 2, :] - v[..., 0, :]
    cr = jnp.cross(e1, e2)
    norm = jnp.sqrt(jnp.sum(cr**2, axis=-1))
    n = cr / norm[..., None]
    n = jnp.where(n[..., 2:3] < 0, -n, n)
    w2 = 1 / lam**2 - fx**2 - fy**2
    prop = w2 > 0
    w = jnp.sqrt(jnp.where(prop, w2, 1 / lam**2))
    q = jnp.stack(jnp.broadcast_arrays(fx, fy, w - 1 / lam), axis=-1)  # k - c/lambda, c = (0, 0, 1)
    t = jnp.sum(q[..., None, :] * v, axis=-1)
    nk = n[..., 0] * fx + n[..., 1] * fy + n[..., 2] * w
    ok = prop & (nk > 0)
    return jnp.where(ok, amp * (nk / w) * norm * textbook_divided_difference(t), 0)  # norm = 2|T|


def textbook_mesh(faces, fx, fy, lam, chunk: int):
    """``sum_f textbook_facet(face f)`` on the grid, in a ``lax.scan`` over chunks of ``chunk`` faces (padding faces
    repeat face 0 with amplitude 0, as ``mesh_spectrum`` does)."""
    n_faces = faces.shape[0]
    steps = -(-n_faces // chunk)
    pad = steps * chunk - n_faces
    v = jnp.concatenate([faces, jnp.broadcast_to(faces[:1], (pad, 3, 3))]).reshape(steps, chunk, 1, 1, 3, 3)
    amp = jnp.concatenate([jnp.ones(n_faces, faces.dtype), jnp.zeros(pad, faces.dtype)]).reshape(steps, chunk, 1, 1)
    cd = jnp.result_type(faces.dtype, 1j)

    def step(total, block):
        vb, ab = block
        return total + jnp.sum(textbook_facet(vb, fx[None], fy[None], lam, ab), axis=0), None

    total, _ = jax.lax.scan(step, jnp.zeros(fx.shape, cd), (v, amp))
    return total


# --------------------------------------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------------------------------------


def triangle_inputs(s: Sizes):
    """Host float64 arrays: vertices (T, 1, 3, 2), fx, fy (1, P), and the phases t (T, P, 3) in cycles."""
    rng = np.random.default_rng(1)
    v = rng.uniform(-10e-6, 10e-6, (s.triangles, 1, 3, 2))
    fx, fy = (rng.uniform(-1e6, 1e6, (1, s.tri_samples)) for _ in range(2))
    t = fx[..., None] * v[..., 0] + fy[..., None] * v[..., 1]
    return v, fx, fy, t


def facet_inputs(s: Sizes):
    """Host float64 arrays: vertices (F, 1, 1, 3, 3), fx, fy (1, n, n), and the phases t (F, n, n, 3) in cycles."""
    rng = np.random.default_rng(2)
    v = np.concatenate([rng.uniform(-10e-6, 10e-6, (s.facets, 1, 1, 3, 2)),
                        rng.uniform(-3e-6, 3e-6, (s.facets, 1, 1, 3, 1))], axis=-1)
    f = np.linspace(-F_MAX, F_MAX, s.facet_grid) / LAM_FACET
    fx, fy = (a[None] for a in np.meshgrid(f, f))
    w = np.sqrt(1 / LAM_FACET**2 - fx**2 - fy**2)
    q = np.stack([fx, fy, w - 1 / LAM_FACET], axis=-1)
    t = np.sum(q[..., None, :] * v, axis=-1)
    return v, fx, fy, t


def generic(t: np.ndarray) -> np.ndarray:
    """Pairs whose three phases are at least GAP cycles apart (away from the textbook form's singular lines)."""
    g = np.minimum(np.minimum(np.abs(t[..., 0] - t[..., 1]), np.abs(t[..., 1] - t[..., 2])),
                   np.abs(t[..., 0] - t[..., 2]))
    return g >= GAP


def masked_rel_l2(a, b, mask=None) -> float:
    """The tests' relative L2 over the samples where ``mask`` holds (all without one)."""
    a, b = np.asarray(a, np.complex128), np.asarray(b, np.complex128)
    if mask is not None:
        a, b = a[np.broadcast_to(mask, a.shape)], b[np.broadcast_to(mask, b.shape)]
    return rel_l2(a, b)


def cast(rd, *arrays):
    return tuple(jnp.asarray(a, rd) for a in arrays)


def bold(x: float | None, target: float) -> str:
    if x is None:
        return "-"
    return f"**{x:.2f}**" if x > target else f"{x:.2f}"


# --------------------------------------------------------------------------------------------------------------------
# Part 1: facet kernels vs textbook forms
# --------------------------------------------------------------------------------------------------------------------


def part_facets(s: Sizes, repeats: int, budget: float, report: Report, rows: list) -> None:
    report.section(
        "1. Facet kernels vs textbook closed forms",
        "`wm/textbook` is the library kernel's time over the textbook form's (both jitted, inputs traced, timed in "
        "alternation); ns per pair = time / (triangles or facets x frequency samples). Agreement: relative L2 "
        f"difference at the generic pairs (all three phases at least {GAP} cycles apart; their share in "
        "`generic`) for the single kernels, over the whole (offset) grid for the mesh, leaving out any sample "
        "where the textbook form is not finite; `vs c128 ref` compares a complex64 result with the complex128 "
        "textbook form. The library's form is also exact on and near the singular lines, where the textbook one "
        "is not (not measured here beyond the count of non-finite textbook samples).",
    )
    table = report.table(
        ["kernel", "dtype", "batch x samples", "wm (ms)", "spread", "textbook (ms)", "spread", "x", "wm ns/pair",
         "textbook ns/pair", "wm/textbook", "wm vs textbook", "wm vs c128 ref", "textbook vs c128 ref",
         "generic"],
        "llrrrrrrrrrrrrr",
    )

    cases = []
    v, fx, fy, t = triangle_inputs(s)
    cases.append(("triangle_spectrum", f"{s.triangles} x {s.tri_samples}", s.triangles * s.tri_samples,
                  lambda v, a, b: wm.triangle_spectrum(v, a, b), textbook_triangle, (v, fx, fy), generic(t)))
    v, fx, fy, t = facet_inputs(s)
    lam = np.float64(LAM_FACET)
    cases.append(("facet_spectrum", f"{s.facets} x {s.facet_grid}^2", s.facets * s.facet_grid**2,
                  lambda v, a, b, c: wm.facet_spectrum(v, a, b, c), textbook_facet, (v, fx, fy, lam), generic(t)))

    faces, _, _ = wm.face_arrays(wm.curved_panel(**PANEL, nx=s.panel[0], ny=s.panel[1]))
    n = s.mesh_grid
    d = 1 / (n * 0.4e-6)  # frequency pitch of a 0.4 um hologram grid (as benchmarks/facets.py part 2)
    f = (np.arange(n) - n // 2) * d
    mx, my = np.meshgrid(f + 0.3137 * d, f + 0.2718 * d)  # generic offset: no sample at u = v = 0
    for dtype, rd in DTYPES.items():
        chunk = _chunk_size(len(faces), n * n, np.dtype(dtype).itemsize, DEFAULT_MEMORY_BUDGET)
        cases.append((f"mesh_spectrum [chunk {chunk}]", f"{len(faces)} faces x {n}^2", len(faces) * n * n,
                      lambda v, a, b, c: wm.mesh_spectrum(v, a, b, c),
                      (lambda v, a, b, c, chunk=chunk: textbook_mesh(v, a, b, c, chunk)),
                      (faces, mx, my, np.float64(LAM_FACET)), None, dtype))

    ref_cache: dict[str, np.ndarray] = {}
    for case in cases:
        name, size, pairs, lib, tb, host, mask = case[:7]
        dtypes = [case[7]] if len(case) > 7 else list(DTYPES)
        for dtype in dtypes:
            rd = DTYPES[dtype]
            gc.collect()
            args = cast(rd, *host)
            with sampling_notes(report.note, f"{name} {dtype}"):
                (tl, tt), (ol, ot) = time_jit([(lib, args), (tb, args)], repeats, budget, outputs=True)
            assert ol.dtype == np.dtype(dtype), (name, ol.dtype, dtype)
            key = name.split(" ")[0]
            if dtype == "complex128":
                ref_cache[key] = ot
                ref = ot
            else:
                ref = ref_cache.get(key)
                if ref is None:  # the complex128 textbook form, one untimed call
                    ref = np.asarray(jax.jit(tb)(*cast(np.float64, *host)))
                    ref_cache[key] = ref
            finite = np.isfinite(ot)
            m = finite if mask is None else (mask & finite)
            agree = masked_rel_l2(ol, ot, m)
            vs_ref = (None, None) if dtype == "complex128" else (masked_rel_l2(ol, ref, m), masked_rel_l2(ot, ref, m))
            r = ratio(tl, tt)
            bad = int(np.sum(~finite))  # the textbook form divided by (nearly) zero there
            share = (f"{100 * np.mean(m):.1f}%" if mask is not None else "all") + (
                f"; {bad} textbook samples non-finite, left out" if bad else "")
            table.add(f"`{name}`", dtype, size, fmt_time(tl), fmt_spread(tl), fmt_time(tt), fmt_spread(tt),
                      tl.repeats, f"{tl.median_s / pairs * 1e9:.1f}", f"{tt.median_s / pairs * 1e9:.1f}",
                      f"{r:.2f}", fmt_e(agree), fmt_e(vs_ref[0]), fmt_e(vs_ref[1]), share)
            rows.append((f"{name.split(' ')[0]} {dtype}", "wm / textbook", r, None))
            print(f"{name:28s} {dtype:10s} {size:>22s}  wm {tl.median_s * 1e3:9.2f} ms  textbook "
                  f"{tt.median_s * 1e3:9.2f} ms  ({tl.median_s / pairs * 1e9:6.1f} vs {tt.median_s / pairs * 1e9:6.1f}"
                  f" ns/pair)  wm/textbook {r:.2f}  agree {agree:.1e}", flush=True)


# --------------------------------------------------------------------------------------------------------------------
# Part 2: propagation kernels vs their FFTs
# --------------------------------------------------------------------------------------------------------------------

# name -> (kernel of (u, dx, lambda, z), distance for N, propagation.py's baseline name)
PROP = {
    "asm": (lambda u, dx, lam, z: wm.asm(u, dx, lam, z), lambda n: propagation.Z_SAME_GRID, "fft2+ifft2 (2N)^2"),
    "fresnel_transfer": (lambda u, dx, lam, z: wm.fresnel_transfer(u, dx, lam, z), lambda n: propagation.Z_SAME_GRID,
                         "fft2+ifft2 (2N)^2"),
    "fresnel": (lambda u, dx, lam, z: wm.fresnel(u, dx, lam, z)[0], propagation.z_fresnel, "fft2 N^2"),
}


def prop_args(n: int, zf):
    f32 = np.float32
    return (jnp.asarray(propagation.aperture(n)), jnp.asarray(f32(propagation.DX)),
            jnp.asarray(f32(propagation.WAVELENGTH)), jnp.asarray(f32(zf(n))))


def part_propagation(s: Sizes, repeats: int, budget: float, report: Report, rows: list) -> None:
    report.section(
        "2. Propagation kernels vs their FFTs",
        f"complex64; `benchmarks/propagation.py`'s field (circular aperture, dx = {propagation.DX * 1e6:g} um, "
        f"lambda = {propagation.WAVELENGTH * 1e9:g} nm) and distances. `traced`: dx, lambda and z traced; "
        "`constant`: dx and lambda Python constants, z traced (`propagation.py`'s own table). Baselines are "
        "`propagation.py`'s: `fft2(u, s=(2N, 2N))` + `ifft2` + crop for `asm` / `fresnel_transfer`, one `fft2` "
        f"for `fresnel`. The three are timed in alternation. Target kernel / FFTs <= {TARGET_PROP} (above: bold).",
    )
    table = report.table(
        ["kernel", "N", "traced (ms)", "spread", "constant (ms)", "spread", "FFT baseline", "FFTs (ms)", "spread",
         "x", "traced/FFTs", "constant/FFTs"],
        "lrrrrrlrrrrr",
    )
    for n in s.prop:
        for name, (fn, zf, base) in PROP.items():
            gc.collect()
            const = propagation.KERNELS[name][0]
            bfn, bargs = propagation.baseline_case(base, n)
            u, dx, lam, z = prop_args(n, zf)
            with sampling_notes(report.note, f"{name} N={n}"):
                tk, tc, tb = time_jit([(fn, (u, dx, lam, z)), (const, (u, z)),
                                       (bfn, tuple(jnp.asarray(a) for a in bargs))], repeats, budget)
            r, rc = ratio(tk, tb), ratio(tc, tb)
            table.add(f"`{name}`", n, fmt_time(tk), fmt_spread(tk), fmt_time(tc), fmt_spread(tc), base,
                      fmt_time(tb), fmt_spread(tb), tk.repeats, bold(r, TARGET_PROP), bold(rc, TARGET_PROP))
            rows.append((f"{name} N={n}", "kernel / FFTs", r, TARGET_PROP))
            print(f"{name:18s} N={n:5d}  traced {tk.median_s * 1e3:8.1f} ms  constant {tc.median_s * 1e3:8.1f} ms  "
                  f"FFTs {tb.median_s * 1e3:8.1f} ms  traced/FFTs {r:.2f}  constant/FFTs {rc:.2f}", flush=True)


# --------------------------------------------------------------------------------------------------------------------
# Part 3: gradient cost
# --------------------------------------------------------------------------------------------------------------------


def gaussian(n: int, dx: float) -> np.ndarray:
    x = (np.arange(n) - n // 2) * dx
    return np.exp(-((x[None, :] - 20e-6) ** 2 + (x[:, None] + 12e-6) ** 2) / (30e-6) ** 2).astype(np.complex64)


def grad_cases(s: Sizes):
    """(name, dtype, size label, function of the args -> complex output, host args, argnums, w.r.t. label)."""
    f32 = np.float32
    n = s.grad_n
    out = []
    for name in ("asm", "fresnel"):
        fn, zf, _ = PROP[name]
        u, dx, lam, z = prop_args(n, zf)
        out.append((name, "complex64", f"N={n}", fn, (u, dx, lam, z), (1, 2, 3), "dx, lambda, z"))
    f = float(wm.eye_focal_length(EYE_L, EYE_L))
    dx = 0.99 * math.sqrt(EYE_LAM * EYE_L / n)  # the widest window the object chirp allows
    cd = lambda u, dx, lam, L, de, f, D: wm.cdfr(u, dx, lam, L, de, f, D)[0]  # noqa: E731
    out.append(("cdfr", "complex64", f"N={n}", cd,
                (jnp.asarray(gaussian(n, dx)),) + tuple(jnp.asarray(f32(x)) for x in
                                                         (dx, EYE_LAM, EYE_L, EYE_L, f, EYE_PUPIL)),
                (1, 2, 3, 4, 5, 6), "dx, lambda, L, d, f, D"))
    tv, tfx, tfy, _ = triangle_inputs(s)
    fv, ffx, ffy, _ = facet_inputs(s)
    for dtype, rd in DTYPES.items():
        out.append(("triangle_spectrum", dtype, f"{s.triangles} x {s.tri_samples}",
                    lambda v, a, b: wm.triangle_spectrum(v, a, b), cast(rd, tv, tfx, tfy), (0,), "vertices"))
        out.append(("facet_spectrum", dtype, f"{s.facets} x {s.facet_grid}^2",
                    lambda v, a, b, c: wm.facet_spectrum(v, a, b, c), cast(rd, fv, ffx, ffy, LAM_FACET), (0, 3),
                    "vertices, lambda"))
    return out


def part_gradients(s: Sizes, repeats: int, budget: float, report: Report, rows: list) -> None:
    report.section(
        "3. Gradient cost",
        "`grad/forward`: the time of `jax.grad` of the loss `sum(|out|^2 W)` (W fixed random weights, an argument) "
        "w.r.t. the listed inputs over the time of the forward loss, both jitted with every input traced, timed "
        f"in alternation. Target <= {TARGET_GRAD} (above: bold). The asm / fresnel fields are part 2's, the "
        "triangle and facet batches part 1's; cdfr: a Gaussian object (1/e radius 30 um) seen by the eye of "
        "`eye.py`'s problem 1 (L = d = 16.7 mm, lambda = 550 nm, pupil 0.5 mm, in focus) at the widest window "
        "the object chirp allows (0.99 sqrt(lambda L / N) pitch).",
    )
    table = report.table(["kernel", "dtype", "size", "w.r.t.", "forward (ms)", "spread", "grad (ms)", "spread",
                          "x", "grad/forward"], "llllrrrrrr")
    rng = np.random.default_rng(3)
    for name, dtype, size, fn, args, argnums, wrt in grad_cases(s):
        gc.collect()
        shape = jax.eval_shape(fn, *args).shape
        weights = jnp.asarray(rng.uniform(0.5, 1.5, shape), DTYPES[dtype])

        def loss(*a, fn=fn):
            *a, wt = a
            out = fn(*a)
            return jnp.sum((out.real**2 + out.imag**2) * wt)

        grad = jax.grad(loss, argnums=argnums)
        full = tuple(args) + (weights,)
        with sampling_notes(report.note, f"{name} {dtype} gradient"):
            tf, tg = time_jit([(loss, full), (grad, full)], repeats, budget)
        r = ratio(tg, tf)
        table.add(f"`{name}`", dtype, size, wrt, fmt_time(tf), fmt_spread(tf), fmt_time(tg), fmt_spread(tg),
                  tf.repeats, bold(r, TARGET_GRAD))
        rows.append((f"{name} {dtype}", "grad / forward", r, TARGET_GRAD))
        print(f"{name:18s} {dtype:10s} {size:>16s}  forward {tf.median_s * 1e3:8.2f} ms  grad "
              f"{tg.median_s * 1e3:8.2f} ms  grad/forward {r:.2f}", flush=True)


# --------------------------------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------------------------------


def plot(rows: list, path: Path) -> None:
    """Horizontal bars of every ratio, one panel per kind, with the targets."""
    plt = pyplot()
    kinds = list(dict.fromkeys(k for _, k, _, _ in rows))
    if not kinds:
        return
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.2 * len(kinds), 0.32 * max(len(rows), 8) + 1.5))
    axes = np.atleast_1d(axes)
    for ax, kind in zip(axes, kinds):
        sel = [(label, r, target) for label, k, r, target in rows if k == kind and r is not None]
        y = np.arange(len(sel))
        colours = ["C3" if target is not None and r > target else "C0" for _, r, target in sel]
        ax.barh(y, [r for _, r, _ in sel], color=colours)
        ax.set_yticks(y, [label for label, _, _ in sel], fontsize=7)
        ax.invert_yaxis()
        targets = {t for _, _, t in sel if t is not None}
        for t in targets:
            ax.axvline(t, color="k", ls="--", lw=1, label=f"target {t}")
        ax.axvline(1, color="grey", ls=":", lw=1)
        ax.set_xlabel(kind)
        ax.grid(True, axis="x", alpha=0.3)
        if targets:
            ax.legend(fontsize=7)
    fig.suptitle(f"wavemoire kernel cost ratios, same-run medians, JAX {jax.default_backend()}")
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


PARTS = {"facets": part_facets, "propagation": part_propagation, "gradients": part_gradients}


def main(argv=None) -> None:
    ap = script_args(__doc__, PARTS, "small sizes (64 triangles x 1024 samples, 16 facets x 48^2, 60 faces x 64^2, N = 256 512, "
                         "gradients at N = 256) and 3 repeats", budget=(20.0, 5.0))
    args = ap.parse_args(argv)
    sizes = QUICK if args.quick else NORMAL
    repeats = args.repeats or (3 if args.quick else 5)
    budget = args.budget or (5.0 if args.quick else 20.0)

    rows: list = []  # (label, kind, ratio, target) for the plot
    report = Report(output_dir(args), "speed", "Kernel cost against textbook forms: same-run ratios",
                    plot=lambda p: plot(rows, p), argv=argv)
    report.text(
        "Every function is jitted with its physical inputs traced, compile excluded, one warm-up, then the "
        f"functions of a group are timed in alternation; medians of up to {repeats} calls (x = calls timed; "
        f"fewer when a group would exceed {budget:g} s); spread = (max - min) / median. Only the ratios are meant "
        "to be compared: the machine is shared, so absolute times vary from run to run. See the docstring of "
        "`benchmarks/speed.py` for the exact forms.", flush=False)
    report.run(args.parts, lambda part: PARTS[part](sizes, repeats, budget, report, rows), plot=True)
    print(report.render())
    print(f"wrote {report.written()}")


if __name__ == "__main__":
    sys.exit(main())
