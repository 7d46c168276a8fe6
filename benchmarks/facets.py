"""Benchmark of textured and meshed facets: error against run time of the three textured-facet routes, and the time
and memory of ``wm.mesh_spectrum`` against its chunk size.

What is measured
----------------
**1. One textured facet: error vs time.** A triangle tilted by 35 degrees about x (UV = its in-plane coordinates,
metres, spanning about 13 x 13 um; vertices as in ``tests/test_texture.py``), lit along +z, wavelength 0.5 um. Its
texture is a smooth, decaying Fourier series in UV metres, 25 terms: ``t(s) = sum c_jk exp(i2pi (j u / P_u + k v /
P_v))``, ``|j|, |k| <= 2``, P_u = 6 um, P_v = 9 um, ``|c_jk| = 0.3^(|j| + |k|)`` with fixed pseudo-random phases
and ``c_00 = 1``. Methods:

* ``analytic``: ``wm.textured_facet_spectrum`` with the series truncated to the terms of order ``|j| + |k| <= L``:
  1 (DC only), 5, 13 and all 25 terms. A truncated series is an exact spectrum of a *different* texture, so its
  error is the missing harmonics; the 25-term row shows the route's own error (it is exact up to rounding);
* ``fft``: ``wm.sampled_facet_spectrum(method="fft", order=1)`` at pad 1, 2, 4, 8 (the conventional route: FFT of
  the zero-padded rasterised texture, interpolated linearly at the facet's UV frequencies);
* ``nufft``: ``wm.sampled_facet_spectrum(method="nufft")`` at eps 1e-6 and 1e-12 (type-2 NUFFT, jax-finufft).

The sampled routes get the 25-term texture sampled on a centred ``n x n`` grid (n = 64, 128, 256) covering 16 um,
centred at (v, u) = (0.5137, 0.5137) um (pitch 250, 125, 62.5 nm), rasterised with the default supersample 4.
(The tests centre it at 0.5 um; there sub-points fall exactly on the facet's edges and the jitted and eager
rasterisations differ, which the notes quantify; the generic centre avoids such ties.)

Errors are relative L2 over a 13 x 13 frequency set, ``|f_x|, |f_y| <= 0.6 / lambda``, against two references
computed here in plain numpy (nothing from the tests or from the library's kernels):

* **brute force**: the defining surface integral ``(n.k / w) int_T t(s(r)) exp(i2pi c.r / lambda)
  exp(-i2pi k.r) dS`` by a composite degree-4 six-point rule on ``m^2`` sub-triangles (``--quad`` m, 160 by
  default). Its own error (*reference floor*) is estimated against the same rule at 1.5 m;
* **rasterised DTFT**: the sampled routes' defining formula evaluated directly: ``(n.k / w) sqrt(det A^T A)
  exp(-i2pi q.r(s_c)) du dv sum_jk T_jk chi_jk exp(-i2pi f.(s_jk - s_c))``, ``f = A^T q``, with the coverage
  ``chi`` (fraction of the supersample^2 sub-points of a texel inside the UV triangle) re-implemented here. Against
  it a sampled method's error is its evaluation error alone (NUFFT tolerance, FFT interpolation); the error of
  the rasterised DTFT itself against the brute force is the *rasterisation floor* of each texture size, which no
  pad or eps can beat.

Timing: every method is ``jax.jit``-compiled with vertices, UVs, frequencies and texture (or coefficients and
frequencies of the series) as traced arguments, on a realistic 256 x 256 frequency grid (``--timing-grid``) over
the same band; compilation is excluded (``lower(...).compile()`` first), one warm-up call, then the median of
``--repeats`` calls, each ended by ``block_until_ready``. The methods of one texture size (all pads and eps) are
timed in alternation, as are the four analytic series. Peak memory is XLA's static buffer plan of that compiled
call (``memory_analysis()``: temp + argument + output bytes). Errors come from a separate call on the 13 x 13 set.

**2. ``wm.mesh_spectrum`` memory and time vs chunk size.** 1000 facets (``wm.curved_panel(200 um, 160 um, sag 10
um, 25 x 20 cells)``, uniform amplitude) onto a 1024 x 1024 frequency grid (pitch 1 / (1024 x 0.4 um), |f| up
to 0.625 / lambda), complex128 (float64 inputs). For chunk = 1, 8, 64 and the default (``memory_budget`` = 512
MiB; the chunk it picks is given): XLA's peak memory of the full 1000-facet call (compile only), and the time of
a jitted call, the chunk sizes timed in alternation. The full call takes 1.5-3 min per chunk size on this machine, so by default only the first
``--mesh-faces`` (64) facets are timed (compile excluded, warm-up, median of ``--mesh-repeats``) and the time is
extrapolated linearly to 1000 facets (padded to whole chunks, as the scan does); ``--mesh-faces 1000`` times the
full mesh. The naive unchunked sum is compiled but not run: ``mesh_spectrum(chunk=1000)`` (one scan step) and
``jnp.sum(vmap(facet_spectrum)(faces), 0)`` (every face on the whole grid); a configuration
whose planned peak exceeds ``--max-run-gb`` (4 GB) is not run either. "grid arrays per facet" is the temp bytes
divided by chunk x (bytes of one complex grid): what one facet of a chunk costs, to compare with the
``_memory.FACET_WORK_ARRAYS`` (6) that the default budget assumes.

How to read: in part 1 lower-left is better (``facets.png``, left). Where ``err vs rasterised DTFT`` is far below
``err vs brute force`` the method is at its rasterisation floor, and a finer pad or tighter eps only costs time.
In part 2, memory should grow linearly with the chunk and time per facet fall until the chunk amortises the
per-step work.

Results go to ``facets.md`` (tables, rewritten atomically after every group and configuration, so an interrupted
run keeps what it measured) and ``facets.png`` (plots) in ``benchmarks/results/local/`` (git-ignored), or in
``benchmarks/results/`` (the committed files) with ``--write-results``.

Usage::

    .venv/bin/python benchmarks/facets.py [--sizes 64 128 256] [--timing-grid 256] [--quad 160] [--repeats 5]
                                          [--mesh-grid 1024] [--mesh-faces 64] [--mesh-repeats 3]
                                          [--omp-threads N] [--skip-mesh] [--quick] [--write-results]

finufft (the nufft route) runs OpenMP threads, by default one per core; when another process shares the cores they
wait for each other, and the nufft times jump by tens of ms per call. The markdown records the load average and a
bare-nufft2 threads check; ``--omp-threads 1`` pins finufft to one thread for the whole run.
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

jax.config.update("jax_enable_x64", True)  # float64 / complex128 throughout (errors down to ~1e-12)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

import wavemoire as wm  # noqa: E402
from wavemoire._memory import FACET_WORK_ARRAYS  # noqa: E402
from wavemoire.facets.mesh_field import DEFAULT_MEMORY_BUDGET, _chunk_size  # noqa: E402

from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
    MIB, Report, Timing, add_output_args, centred, helpers, output_dir, pyplot, rel_l2, sampling_notes, save_plot,
    time_jit, xla_memory,
)

GB = 1e9

# Part 1: one textured facet.
LAM = 0.5e-6  # (m)
THETA = 35.0  # tilt about x (degrees)
LOCAL = np.array([[-6e-6, -5e-6], [7e-6, -4e-6], [1e-6, 8e-6]])  # in-plane (x, y) of the vertices = UV metres
LIFT = 2e-6  # z offset of the facet (m)
ILLUMINATION = (0.0, 0.0, 1.0)
PERIODS = (6e-6, 9e-6)  # (P_u, P_v) of the texture's fundamentals (m)
RHO = 0.3  # |c_jk| = RHO^(|j| + |k|)
HARMONICS = 2  # |j|, |k| <= HARMONICS: 25 terms
SERIES_ORDERS = (0, 1, 2, 4)  # analytic rows: terms with |j| + |k| <= L (1, 5, 13, 25 terms)
TEX_EXTENT = 16e-6  # side of the sampled texture (m)
# v_c = u_c (m). Not the tests' 0.5 um: with the vertices on whole micrometres that puts rasterisation sub-points
# exactly on the facet's edges, where inside/outside follows rounding that differs between jit and eager (see
# tie_check); a generic offset makes such ties impossible.
TEX_CENTER = 0.5137e-6
TEST_CENTER = 0.5e-6
SUPERSAMPLE = 4  # the library default
PADS = (1, 2, 4, 8)
EPSS = (1e-6, 1e-12)
F_MAX = 0.6  # |f_x|, |f_y| <= F_MAX / lambda

# Part 2: a 1000-facet mesh.
PANEL = dict(width=200e-6, height=160e-6, sag=10e-6, nx=25, ny=20)  # 2 x 25 x 20 = 1000 faces
HOLO_DX = 0.4e-6  # frequency pitch 1 / (N HOLO_DX)
CHUNKS = (1, 8, 64, None)  # None: the default budget
NAIVE_RUN_LIMIT_GB = 8.0  # never run a configuration planned above this


# --------------------------------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------------------------------


@dataclass
class Row1:
    """One textured-facet method at one setting."""

    method: str  # "analytic" | "fft" | "nufft" | "rasterised DTFT"
    size: int | None  # texture samples per side (sampled routes)
    param: str  # "5 terms", "pad 2", "eps 1e-06"
    terms: int | None = None
    timing: Timing | None = None
    err: float | None = None  # rel. L2 vs brute force
    err_raster: float | None = None  # rel. L2 vs the rasterised DTFT (sampled routes)
    note: str = ""


@dataclass
class Row2:
    """One mesh_spectrum configuration."""

    config: str
    chunk: int
    steps: int  # scan steps for the full mesh
    temp: float | None = None  # bytes, full mesh
    args_out: float | None = None  # argument + output bytes, full mesh
    timing: Timing | None = None  # on the timed subset
    faces_timed: int = 0
    faces_padded: int = 0  # faces the timed call evaluated (subset padded to whole chunks)
    max_diff: float | None = None  # max |H - H(chunk=1)| / max |H(chunk=1)| on the timed subset
    note: str = ""

    @property
    def peak(self) -> float | None:
        return None if self.temp is None else self.temp + self.args_out


@dataclass
class Results:
    sizes: list[int]
    timing_grid: int
    error_grid: int
    quad: int
    mesh_grid: int
    mesh_faces: int
    n_faces: int = 0
    default_chunk: int = 0
    rows1: list[Row1] = field(default_factory=list)
    rows2: list[Row2] = field(default_factory=list)
    ref_floor: float | None = None
    ref_s: float | None = None
    notes: list[str] = field(default_factory=list)
    load: list[tuple[float, float, float]] = field(default_factory=list)  # 1/5/15-min load average at start, end
    omp: str = ""


# --------------------------------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------------------------------


peak_of = xla_memory  # (temp bytes, argument + output bytes) of XLA's buffer plan
time_group = time_jit  # compile (excluded), warm up once each, then time in alternation


# --------------------------------------------------------------------------------------------------------------------
# Part 1: the textured facet
# --------------------------------------------------------------------------------------------------------------------


def tilted_facet() -> tuple[np.ndarray, np.ndarray]:
    """Vertices (3, 3) of the facet tilted by THETA about x, and their UVs (3, 2) = in-plane coordinates."""
    th = np.deg2rad(THETA)
    v = np.stack([LOCAL[:, 0], LOCAL[:, 1] * np.cos(th), LOCAL[:, 1] * np.sin(th) + LIFT], axis=-1)
    return v, LOCAL.copy()


def series() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients (25,), UV frequencies (25, 2) cycles/m and orders |j| + |k| (25,), sorted by order."""
    rng = np.random.default_rng(20240611)
    jk = sorted(((j, k) for j in range(-HARMONICS, HARMONICS + 1) for k in range(-HARMONICS, HARMONICS + 1)),
                key=lambda p: (abs(p[0]) + abs(p[1]), p))
    order = np.array([abs(j) + abs(k) for j, k in jk])
    coef = RHO**order * np.exp(2j * np.pi * rng.random(len(jk)))
    coef[0] = 1.0  # (0, 0) sorts first
    freq = np.array([[j / PERIODS[0], k / PERIODS[1]] for j, k in jk])
    return coef, freq, order


def texture_at(s: np.ndarray, coef: np.ndarray, freq: np.ndarray) -> np.ndarray:
    """t(s) at UV points ``(..., 2)`` (u, v)."""
    return np.exp(2j * np.pi * s @ freq.T) @ coef


def sampled_texture(n: int, coef, freq) -> tuple[np.ndarray, float]:
    """The texture on the centred n x n grid (row along v, column along u), and its pitch (m)."""
    d = TEX_EXTENT / n
    c = centred(n, d) + TEX_CENTER
    u, v = np.meshgrid(c, c)
    return texture_at(np.stack([u, v], -1), coef, freq), d


def wave_vectors(fx: np.ndarray, fy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k = (u, v, w) for each frequency (P, 3) and w (P,) (all propagating here)."""
    w = np.sqrt(1 / LAM**2 - fx**2 - fy**2)
    return np.stack([fx, fy, w], -1), w


def normal(vertices: np.ndarray) -> np.ndarray:
    n = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
    return n / np.linalg.norm(n) * np.sign(n[2])


def brute_force(vertices, uv, fx, fy, coef, freq, m: int) -> np.ndarray:
    """(n.k / w) int_T t(s(r)) exp(i2pi c.r / lambda) exp(-i2pi k.r) dS by quadrature, at flat fx, fy (numpy)."""
    bary, wq = helpers.triangle_quadrature(m)
    area = np.linalg.norm(np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])) / 2
    r, s = bary @ vertices, bary @ uv
    c = np.asarray(ILLUMINATION, float) / np.linalg.norm(ILLUMINATION)
    g = texture_at(s, coef, freq) * np.exp(2j * np.pi * r @ c / LAM) * wq * area
    k, w = wave_vectors(fx, fy)
    n = normal(vertices)
    nk = k @ n
    out = np.empty(fx.shape, complex)
    for i in range(0, fx.size, 8):  # (8, K) phase blocks: bounded memory
        out[i:i + 8] = np.exp(-2j * np.pi * (k[i:i + 8] @ r.T)) @ g
    return np.where(nk > 0, nk / w * out, 0)


def coverage(s_uv: np.ndarray, n: int, d: float) -> np.ndarray:
    """Fraction of the SUPERSAMPLE^2 sub-points of each texel inside the UV triangle (numpy re-implementation of the
    rasterisation that ``sampled_facet_spectrum`` documents), (n, n), row along v."""
    k = SUPERSAMPLE
    sub = (np.arange(k) + 0.5) / k - 0.5
    pts = (centred(n, d)[:, None] + sub[None, :] * d).reshape(-1) + TEX_CENTER
    pu, pv = pts[None, :], pts[:, None]  # columns along u, rows along v
    sides = []
    for a, b in ((s_uv[0], s_uv[1]), (s_uv[1], s_uv[2]), (s_uv[2], s_uv[0])):
        sides.append((b[0] - a[0]) * (pv - a[1]) - (b[1] - a[1]) * (pu - a[0]))
    inside = np.all([x >= 0 for x in sides], axis=0) | np.all([x <= 0 for x in sides], axis=0)
    return inside.reshape(n, k, n, k).mean(axis=(1, 3))


def rasterised_dtft(vertices, uv, fx, fy, tex: np.ndarray, d: float) -> np.ndarray:
    """The sampled routes' defining sum evaluated directly (numpy, float64), at flat fx, fy."""
    n = tex.shape[0]
    e = np.stack([vertices[1] - vertices[0], vertices[2] - vertices[0]], -1)  # (3, 2)
    mm = np.stack([uv[1] - uv[0], uv[2] - uv[0]], -1)  # (2, 2)
    a = e @ np.linalg.inv(mm)  # UV -> 3D Jacobian
    scale = np.sqrt(np.linalg.det(a.T @ a))
    c = np.asarray(ILLUMINATION, float) / np.linalg.norm(ILLUMINATION)
    k, w = wave_vectors(fx, fy)
    q = k - c / LAM
    f_uv = q @ a  # (P, 2)
    r_c = vertices[0] + a @ (np.array([TEX_CENTER, TEX_CENTER]) - uv[0])
    g = tex * coverage(uv, n, d)
    x = centred(n, d)  # s - s_c along each axis
    ev = np.exp(-2j * np.pi * f_uv[:, 1:2] * x[None, :])  # (P, n) along v (rows)
    eu = np.exp(-2j * np.pi * f_uv[:, 0:1] * x[None, :])  # (P, n) along u (columns)
    dtft = np.einsum("pj,jk,pk->p", ev, g, eu)
    nk = k @ normal(vertices)
    h = nk / w * scale * d * d * np.exp(-2j * np.pi * (q @ r_c)) * dtft
    return np.where(nk > 0, h, 0)


def analytic_fn():
    return lambda v, s, fx, fy, c, g: wm.textured_facet_spectrum(v, s, fx, fy, LAM, c, g,
                                                                 illumination=ILLUMINATION)


def sampled_fn(d: float, method: str, **kw):
    return lambda v, s, fx, fy, t: wm.sampled_facet_spectrum(v, s, fx, fy, LAM, t, d, (TEX_CENTER, TEX_CENTER),
                                                             method=method, supersample=SUPERSAMPLE,
                                                             illumination=ILLUMINATION, **kw)


def tie_check(res: Results, n: int) -> None:
    """With the tests' texture centre (0.5 um) some rasterisation sub-points lie exactly on the facet's edges: compare
    the jitted and eager ``sampled_facet_spectrum`` (nufft, eps 1e-12) there, and at the benchmark's centre."""
    vertices, uv = tilted_facet()
    coef, freq, _ = series()
    fe = np.linspace(-F_MAX, F_MAX, res.error_grid) / LAM
    ex, ey = (a.ravel() for a in np.meshgrid(fe, fe))
    diffs = []
    for centre in (TEST_CENTER, TEX_CENTER):
        d = TEX_EXTENT / n
        c = centred(n, d) + centre
        u, v = np.meshgrid(c, c)
        tex = texture_at(np.stack([u, v], -1), coef, freq)
        fn = lambda vv, s, a, b, t, centre=centre: wm.sampled_facet_spectrum(  # noqa: E731
            vv, s, a, b, LAM, t, d, (centre, centre), method="nufft", eps=1e-12)
        args = (jnp.asarray(vertices), jnp.asarray(uv), jnp.asarray(ex), jnp.asarray(ey), jnp.asarray(tex))
        diffs.append(rel_l2(np.asarray(jax.jit(fn)(*args)), np.asarray(fn(*args))))
    res.notes.append(
        f"rasterisation ties: at texture n = {n} centred at {TEST_CENTER * 1e6:g} um (the tests' layout), the jitted "
        f"and the eager `sampled_facet_spectrum` (nufft, eps 1e-12) differ by {diffs[0]:.1e} (rel. L2 on the error "
        f"set): sub-points exactly on an edge are classified by the sign of a cross product that is exactly 0, and "
        f"its rounding differs between the jitted and the eager program. At the benchmark's centre "
        f"({TEX_CENTER * 1e6:g} um) they differ by {diffs[1]:.1e}.")


def threads_check(res: Results, repeats: int, budget_s: float) -> None:
    """Bare ``jax_finufft.nufft2`` (the nufft route's transform) with finufft's default threads against
    ``nthreads=1``, timed in alternation: how much of the nufft rows' time is OpenMP waiting under load."""
    from jax_finufft import nufft2
    from jax_finufft.options import Opts

    n, p = max(res.sizes), res.timing_grid**2
    rng = np.random.default_rng(1)
    g = jnp.asarray(rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n)))
    x, y = (jnp.asarray(rng.uniform(-np.pi, np.pi, p)) for _ in range(2))
    fns = [(lambda a, b, c: nufft2(a, b, c, eps=1e-12)),
           (lambda a, b, c: nufft2(a, b, c, eps=1e-12, opts=Opts(nthreads=1)))]
    t_default, t_one = time_group([(fn, (g, x, y)) for fn in fns], 2 * repeats, budget_s)
    res.notes.append(
        f"finufft threads: a bare `jax_finufft.nufft2` ({n}^2 modes, {p:,} points, eps 1e-12) takes "
        f"{t_default.median_s * 1e3:.1f} ms (spread {100 * t_default.spread:.0f}%) with finufft's default threads "
        f"(OMP_NUM_THREADS {res.omp}) and {t_one.median_s * 1e3:.1f} ms (spread {100 * t_one.spread:.0f}%) with "
        "nthreads=1, timed in alternation. `sampled_facet_spectrum` passes no finufft options, so it gets the "
        "default; on a loaded machine its OpenMP threads can wait ~50 ms per call for a descheduled peer.")
    tqdm.write(res.notes[-1])


def part1(res: Results, repeats: int, budget_s: float, report: Report) -> None:
    vertices, uv = tilted_facet()
    coef, freq, order = series()
    fe = np.linspace(-F_MAX, F_MAX, res.error_grid) / LAM
    ex, ey = (a.ravel() for a in np.meshgrid(fe, fe))
    ft = np.linspace(-F_MAX, F_MAX, res.timing_grid) / LAM
    tx, ty = np.meshgrid(ft, ft)

    t0 = time.perf_counter()
    ref = brute_force(vertices, uv, ex, ey, coef, freq, res.quad)
    res.ref_s = time.perf_counter() - t0
    fine = brute_force(vertices, uv, ex, ey, coef, freq, math.ceil(1.5 * res.quad))
    res.ref_floor = rel_l2(ref, fine)
    tie_check(res, res.sizes[0])
    tqdm.write(res.notes[-1])
    tqdm.write(f"brute force: m={res.quad} ({res.ref_s:.1f} s); floor vs m={math.ceil(1.5 * res.quad)}: "
               f"{res.ref_floor:.2e}")

    geo_t = (jnp.asarray(vertices), jnp.asarray(uv), jnp.asarray(tx), jnp.asarray(ty))
    geo_e = (jnp.asarray(vertices), jnp.asarray(uv), jnp.asarray(ex), jnp.asarray(ey))
    groups = [("analytic", None)] + [("sampled", n) for n in res.sizes]
    bar = tqdm(groups, desc="part 1", unit="group", file=sys.stderr)
    for i, (kind, n) in enumerate(bar):
        bar.set_postfix_str(kind if n is None else f"texture {n}")
        gc.collect()
        report.flush(progress=f"part 1: {i} of {len(groups)} groups done, now {kind}" + (f" n={n}" if n else ""))
        cases = []  # (row, fn, timing args, error args)
        if kind == "analytic":
            for L in SERIES_ORDERS:
                m = int(np.sum(order <= L))
                cs = (jnp.asarray(coef[:m]), jnp.asarray(freq[:m]))
                row = Row1("analytic", None, f"{m} terms", terms=m,
                           note="DC only" if m == 1 else ("full series" if m == len(coef) else f"|j|+|k| <= {L}"))
                cases.append((row, analytic_fn(), geo_t + cs, geo_e + cs))
        else:
            tex, d = sampled_texture(n, coef, freq)
            raster = rasterised_dtft(vertices, uv, ex, ey, tex, d)
            res.rows1.append(Row1("rasterised DTFT", n, "numpy, exact sum", err=rel_l2(raster, ref),
                                  note="rasterisation floor (untimed)"))
            t = (jnp.asarray(tex),)
            for pad in PADS:
                cases.append((Row1("fft", n, f"pad {pad}"), sampled_fn(d, "fft", pad=pad, order=1), geo_t + t,
                              geo_e + t))
            for eps in EPSS:
                cases.append((Row1("nufft", n, f"eps {eps:.0e}"), sampled_fn(d, "nufft", eps=eps), geo_t + t,
                              geo_e + t))
        timings = time_group([(fn, ta) for _, fn, ta, _ in cases], repeats, budget_s)
        for (row, fn, _, ea), tm in zip(cases, timings):
            got = np.asarray(jax.jit(fn)(*ea))
            row.timing = tm
            row.err = rel_l2(got, ref)
            if kind == "sampled":
                row.err_raster = rel_l2(got, raster)
            res.rows1.append(row)
            tqdm.write(f"{row.method:>8s} {'' if n is None else n:>4} {row.param:>10s}  "
                       f"{tm.median_s * 1e3:9.2f} ms x{tm.repeats}  peak {tm.peak_bytes / MIB:8.1f} MiB  "
                       f"err {row.err:.2e}" + ("" if row.err_raster is None else f"  vs raster {row.err_raster:.2e}"))


# --------------------------------------------------------------------------------------------------------------------
# Part 2: mesh_spectrum memory and time
# --------------------------------------------------------------------------------------------------------------------


def part2(res: Results, repeats: int, budget_s: float, max_run_gb: float, report: Report) -> None:
    faces, _, dropped = wm.face_arrays(wm.curved_panel(**PANEL))
    res.n_faces = len(faces)
    if dropped:
        res.notes.append(f"part 2: face_arrays dropped {dropped} faces")
    n = res.mesh_grid
    f = centred(n, 1 / (n * HOLO_DX))
    fx, fy = (jnp.asarray(a) for a in np.meshgrid(f, f))
    grid_bytes = n * n * np.dtype(np.complex128).itemsize
    res.default_chunk = _chunk_size(res.n_faces, n * n, 16, DEFAULT_MEMORY_BUDGET)
    full = jnp.asarray(faces)
    n_sub = min(res.mesh_faces, res.n_faces)
    sub = jnp.asarray(faces[:n_sub])

    def spectrum(chunk):
        return lambda v, a, b: wm.mesh_spectrum(v, a, b, LAM, chunk=chunk)

    configs = [(f"chunk={c}" if c else f"default budget ({DEFAULT_MEMORY_BUDGET / MIB:.0f} MiB)", c) for c in CHUNKS]
    configs.append((f"naive: chunk={res.n_faces} (one step)", res.n_faces))
    run_limit = min(max_run_gb, NAIVE_RUN_LIMIT_GB) * GB
    to_time: dict[int, Row2] = {}  # resolved chunk -> the row whose program is timed
    bar = tqdm(configs, desc="part 2 (compile)", unit="config", file=sys.stderr)
    for i, (name, chunk) in enumerate(bar):
        bar.set_postfix_str(name)
        gc.collect()
        report.flush(progress=f"part 2: compiling {i + 1} of {len(configs)} configurations, {name}")
        k = chunk or res.default_chunk
        row = Row2(name, k, -(-res.n_faces // k))
        res.rows2.append(row)
        t0 = time.perf_counter()
        compiled = jax.jit(spectrum(chunk)).lower(full, fx, fy).compile()
        row.temp, row.args_out = peak_of(compiled)
        del compiled
        tqdm.write(f"{name}: compiled in {time.perf_counter() - t0:.1f} s; planned peak "
                   + ("-" if row.peak is None else f"{row.peak / MIB:.0f} MiB"))
        if row.peak is not None and row.peak > run_limit:
            row.note = f"not run: planned peak {row.peak / GB:.1f} GB > {run_limit / GB:.0f} GB"
        elif k > n_sub:
            row.note = f"not timed: chunk > the {n_sub} timed faces (padding)"
        elif k in to_time:
            row.note = f"same program as `{to_time[k].config}` (timing shared)"
        else:
            to_time[k] = row

    # The chunked programs on the subset, timed in alternation (same momentary load for all of them).
    rows = list(to_time.values())
    tqdm.write(f"part 2: timing {len(rows)} programs on {n_sub} faces in alternation ...")
    report.flush(progress=f"part 2: timing {len(rows)} programs on {n_sub} faces")
    timings = time_group([(spectrum(r.chunk), (sub, fx, fy)) for r in rows], repeats, budget_s)
    base = None
    for r, tm in zip(rows, timings):
        out = np.asarray(jax.jit(spectrum(r.chunk))(sub, fx, fy))
        if base is None:
            base = out
        r.max_diff = float(np.max(np.abs(out - base)) / np.max(np.abs(base)))
        del out
        r.timing, r.faces_timed, r.faces_padded = tm, n_sub, -(-n_sub // r.chunk) * r.chunk
        tqdm.write(f"{r.config}: {n_sub} faces {tm.median_s:.2f} s x{tm.repeats} -> "
                   f"{tm.median_s / r.faces_padded * 1e3:.1f} ms/facet, extrapolated {per_full(r, res.n_faces):.0f} s "
                   f"for {res.n_faces}")
    for r in res.rows2:
        if r.timing is None and r.chunk in to_time and to_time[r.chunk] is not r:
            src = to_time[r.chunk]
            r.timing, r.faces_timed, r.faces_padded, r.max_diff = (src.timing, src.faces_timed, src.faces_padded,
                                                                   src.max_diff)

    # The plainest way to write it: every face against the whole grid, then the sum (compile only). vmap, not
    # broadcasting faces[:, None, None]: facet_spectrum checks the vertices after broadcasting them to the full
    # (faces x grid) shape under ensure_compile_time_eval, which materialises a float64 constant of that shape on
    # the host at trace time (8.4 GB here); under vmap that constant is one grid (8 MiB).
    naive = jax.jit(lambda v, a, b: jnp.sum(jax.vmap(lambda t: wm.facet_spectrum(t, a, b, LAM))(v), axis=0))
    try:
        c = naive.lower(full, fx, fy).compile()
        temp, rest = peak_of(c)
        row = Row2("naive: jnp.sum(vmap(facet_spectrum)(faces), 0)", res.n_faces, 1, temp, rest)
        row.note = (f"not run: planned peak {row.peak / GB:.1f} GB > {run_limit / GB:.0f} GB"
                    if row.peak and row.peak > run_limit else "compile only")
        res.rows2.append(row)
        del c
    except Exception as exc:  # noqa: BLE001 - report, do not fail the benchmark
        res.notes.append(f"part 2: the vmap naive sum did not compile: {type(exc).__name__}: {exc}")
    res.notes.append(
        f"part 2: grid arrays per facet = temp / (chunk x {grid_bytes / MIB:.0f} MiB); the default budget assumes "
        f"{FACET_WORK_ARRAYS} per facet, hence its chunk of {res.default_chunk} for this grid.")


def per_full(row: Row2, n_faces: int) -> float:
    """Seconds for the full mesh, extrapolated from the timed subset (padded faces counted, as the scan does)."""
    per_face = row.timing.median_s / row.faces_padded
    return per_face * (-(-n_faces // row.chunk) * row.chunk)


# --------------------------------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------------------------------


def fmt_ms(t: Timing | None) -> str:
    if t is None or t.median_s is None:
        return "-"
    ms = t.median_s * 1e3
    return f"{ms:.3f}" if ms < 1 else (f"{ms:.2f}" if ms < 10 else f"{ms:.1f}")


def fmt_e(x: float | None) -> str:
    return "-" if x is None else f"{x:.2e}"


def fmt_mib(x: float | None) -> str:
    if x is None:
        return "-"
    x /= MIB
    return f"{x:.1f}" if x < 100 else f"{x:,.0f}"


def finufft_version() -> str:
    import jax_finufft  # noqa: F401 - version only (after --omp-threads has set OMP_NUM_THREADS)

    return f"jax-finufft {getattr(sys.modules['jax_finufft'], '__version__', '?')}"


def markdown(res: Results, repeats: int, mesh_repeats: int) -> str:
    """The body of facets.md (the header comes from the Report); groups not yet run have no rows."""
    coef, _, _ = series()
    out = [
        f"OMP_NUM_THREADS {res.omp} (finufft's OpenMP threads; XLA has its own pool). Load average (1/5/15 min) at "
        "start " + " and at end ".join("/".join(f"{x:.2f}" for x in la) for la in res.load)
        + ": above ~1 another process shares the 2 cores, which inflates the times, most of all finufft's "
        "(its OpenMP threads wait for each other at every barrier; see the notes).",
        "",
        "float64 / complex128 throughout (x64). Times are medians of up to "
        f"{repeats} (part 1) / {mesh_repeats} (part 2) calls of the `jax.jit`-compiled function (compile excluded, "
        "one warm-up, `block_until_ready`); the methods of one group are timed in alternation; x = calls timed; "
        "spread = (max - min) / median. Peak = XLA's buffer plan (`memory_analysis()`: temp + argument + output).",
        "",
        "## How to read",
        "",
        "Part 1: each row is an (error, time) point of `facets.png` (left): lower-left is better. `err` is the "
        "relative L2 error against the brute-force surface integral of the true (25-term) texture; for the "
        "sampled routes `err vs raster` is against the exact DTFT of the same rasterised texture, i.e. the "
        "method's evaluation error alone. When `err vs raster` is well below `err`, the method sits on the "
        "rasterisation floor of its texture size (the `rasterised DTFT` row) and tighter settings buy nothing. "
        "Truncated analytic series are exact spectra of a smoother texture: their error is the energy of the "
        "missing harmonics. Part 2: planned peak memory and time per facet of `mesh_spectrum` against the chunk "
        "(faces per `lax.scan` step).",
        "",
        "## 1. One textured facet: error vs time",
        "",
        f"Facet tilted {THETA:g} deg about x (UV = in-plane coordinates, vertices ({', '.join(f'({u * 1e6:g}, {v * 1e6:g})' for u, v in LOCAL)}) um), "
        f"lambda = {LAM * 1e9:g} nm, lit along +z. Texture: {len(coef)}-term Fourier series in UV, |j|, |k| <= "
        f"{HARMONICS} harmonics of P_u = {PERIODS[0] * 1e6:g} um, P_v = {PERIODS[1] * 1e6:g} um, |c_jk| = "
        f"{RHO:g}^(|j|+|k|). Sampled textures: n x n over {TEX_EXTENT * 1e6:g} um, supersample {SUPERSAMPLE}. "
        f"Errors over {res.error_grid} x {res.error_grid} frequencies, |f_x|, |f_y| <= {F_MAX:g}/lambda; timing on "
        f"{res.timing_grid} x {res.timing_grid} frequencies over the same band. Brute force: m = {res.quad} "
        f"({6 * res.quad**2:,} points, {res.ref_s or float('nan'):.1f} s); **reference floor** (vs m = "
        f"{math.ceil(1.5 * res.quad)}): "
        f"{fmt_e(res.ref_floor)}.",
        "",
        "| method | texture n | setting | time (ms) | spread | x | peak (MiB) | err vs brute force | err vs raster | "
        "note |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in res.rows1:
        t = r.timing
        out.append(
            f"| `{r.method}` | {'-' if r.size is None else r.size} | {r.param} | {fmt_ms(t)} | "
            f"{'-' if t is None else f'{100 * t.spread:.0f}%'} | {'-' if t is None else t.repeats} | "
            f"{'-' if t is None else fmt_mib(t.peak_bytes)} | {fmt_e(r.err)} | {fmt_e(r.err_raster)} | {r.note} |"
        )
    n = res.mesh_grid
    grid_bytes = n * n * 16
    if not res.rows2:
        return "\n".join(out + ["", "## 2. `mesh_spectrum`", "", "Not run (yet, or `--skip-mesh`)."]) + "\n"
    out += [
        "",
        f"## 2. `mesh_spectrum`: {res.n_faces} facets onto {n} x {n} frequencies",
        "",
        f"`curved_panel({PANEL['width'] * 1e6:g} um, {PANEL['height'] * 1e6:g} um, sag {PANEL['sag'] * 1e6:g} um, "
        f"{PANEL['nx']} x {PANEL['ny']} cells)`, complex128, frequency pitch 1 / ({n} x {HOLO_DX * 1e6:g} um). "
        f"Memory: the full {res.n_faces}-facet call (compile only). Time: the first {res.mesh_faces} facets "
        f"(padded to whole chunks), extrapolated linearly to {res.n_faces} (also padded to whole chunks). The "
        f"default budget picks chunk {res.default_chunk}. One complex grid = {grid_bytes / MIB:.0f} MiB; "
        f"`max diff` = max |H - H(chunk=1)| / max |H(chunk=1)| on the timed facets.",
        "",
        "| configuration | chunk | steps | temp (MiB) | args+out (MiB) | peak (MiB) | grid arrays / facet | "
        "timed faces | time (s) | x | ms / facet | ns / (facet x sample) | est. full (s) | max diff | note |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in res.rows2:
        t = r.timing
        if t is not None:
            per = t.median_s / r.faces_padded
            cols = (f"{r.faces_timed} ({r.faces_padded})", f"{t.median_s:.2f}", str(t.repeats), f"{per * 1e3:.1f}",
                    f"{per / (n * n) * 1e9:.1f}", f"{per_full(r, res.n_faces):.0f}", fmt_e(r.max_diff))
        else:
            cols = ("-",) * 7
        arrays = "-" if r.temp is None else f"{r.temp / (r.chunk * grid_bytes):.2f}"
        out.append(f"| {r.config} | {r.chunk} | {r.steps} | {fmt_mib(r.temp)} | {fmt_mib(r.args_out)} | "
                   f"{fmt_mib(r.peak)} | {arrays} | " + " | ".join(cols) + f" | {r.note} |")
    return "\n".join(out) + "\n"


def plot(res: Results, path: Path) -> None:
    plt = pyplot()

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(15, 5.6), gridspec_kw=dict(width_ratios=[1.5, 1]))
    colours = {n: f"C{i}" for i, n in enumerate(res.sizes)}

    def draw(rows, label, colour, marker, ls, annotate):
        pts = [(r.timing.median_s, max(r.err, 1e-17), annotate(r)) for r in rows if r.timing and r.err is not None]
        if not pts:
            return
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=marker, ls=ls, color=colour, label=label)
        for t, e, s in pts:
            ax.annotate(s, (t, e), textcoords="offset points", xytext=(4, 3), fontsize=6, color=colour)

    for n in res.sizes:
        draw([r for r in res.rows1 if r.method == "fft" and r.size == n], f"fft (order 1), n={n}", colours[n], "o",
             "-", lambda r: r.param.split()[1])
        floor = [r.err for r in res.rows1 if r.method == "rasterised DTFT" and r.size == n]
        if floor:
            ax.axhline(floor[0], color=colours[n], ls=":", lw=1, label=f"rasterisation floor, n={n}")
    for i, eps in enumerate(EPSS):
        draw([r for r in res.rows1 if r.method == "nufft" and r.param == f"eps {eps:.0e}"], f"nufft eps={eps:.0e}",
             "k", "s^"[i % 2], "--", lambda r: str(r.size))
    draw([r for r in res.rows1 if r.method == "analytic"], "analytic (terms)", "C3", "D", "-",
         lambda r: str(r.terms))
    if res.ref_floor is not None:
        ax.axhline(res.ref_floor, color="grey", ls="-.", lw=1, label="brute-force reference floor")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"median time per call (s), jitted, {res.timing_grid}x{res.timing_grid} frequencies")
    ax.set_ylabel(f"relative L2 error vs brute force ({res.error_grid}x{res.error_grid} frequencies)")
    ax.set_title(f"1. textured facet ({THETA:g} deg tilt): labels = pad (fft), n (nufft), terms (analytic)",
                 fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)

    rows = [r for r in res.rows2 if r.peak is not None]
    labels = [r.config.replace(" (one step)", "").replace("naive: jnp.sum(vmap(facet_spectrum)(faces), 0)",
                                                          "naive vmap sum") for r in rows]
    x = np.arange(len(rows))
    bx.bar(x, [r.peak / GB for r in rows], color=["C0" if r.timing else "C7" for r in rows])
    bx.set_yscale("log")
    bx.set_ylabel("XLA planned peak (GB), full mesh")
    bx.set_xticks(x, labels, rotation=25, ha="right", fontsize=7)
    for xi, r in zip(x, rows):
        bx.annotate(f"{r.peak / GB:.2g} GB", (xi, r.peak / GB), ha="center", va="bottom", fontsize=7)
    tx = bx.twinx()
    timed = [(xi, r.timing.median_s / r.faces_padded * 1e3) for xi, r in zip(x, rows) if r.timing]
    if timed:
        tx.plot([p[0] for p in timed], [p[1] for p in timed], "o", ms=8, color="C1")
        tx.set_ylim(0, 1.2 * max(p[1] for p in timed))
    tx.set_ylabel("ms per facet (timed subset, dots)", color="C1")
    bx.set_title(f"2. mesh_spectrum: {res.n_faces} facets onto {res.mesh_grid}^2 (grey: not run)", fontsize=9)
    fig.suptitle(f"wavemoire facets, JAX {jax.default_backend()} ({os.cpu_count()} CPUs), complex128")
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256], help="sampled texture sizes")
    ap.add_argument("--timing-grid", type=int, default=256, help="frequencies per side for part 1 timing")
    ap.add_argument("--error-grid", type=int, default=13, help="frequencies per side for part 1 errors")
    ap.add_argument("--quad", type=int, default=160, help="brute-force sub-triangles per side")
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per method, part 1")
    ap.add_argument("--budget", type=float, default=15.0, help="max seconds of timed calls per group")
    ap.add_argument("--mesh-grid", type=int, default=1024, help="frequencies per side for part 2")
    ap.add_argument("--mesh-faces", type=int, default=64, help="facets timed in part 2 (1000: the full mesh)")
    ap.add_argument("--mesh-repeats", type=int, default=3, help="timed calls per configuration, part 2")
    ap.add_argument("--mesh-budget", type=float, default=150.0, help="max seconds of timed calls, part 2")
    ap.add_argument("--max-run-gb", type=float, default=4.0, help="do not run part-2 configurations planned above")
    ap.add_argument("--omp-threads", type=int, default=0,
                    help="set OMP_NUM_THREADS (finufft's threads) before jax-finufft loads; 0: leave the environment")
    ap.add_argument("--skip-mesh", action="store_true", help="part 1 only")
    ap.add_argument("--quick", action="store_true",
                    help="smoke test: n = 64 128, 64^2 timing grid, 9^2 errors, m = 80, 64 facets on 256^2")
    add_output_args(ap)
    args = ap.parse_args(argv)
    if args.quick:
        args.sizes, args.timing_grid, args.error_grid, args.quad = [64, 128], 64, 9, 80
        args.repeats, args.mesh_grid, args.mesh_faces, args.mesh_repeats = 2, 256, 64, 2
    if args.omp_threads:
        if "jax_finufft" in sys.modules:
            print("warning: jax_finufft already loaded, --omp-threads has no effect", file=sys.stderr)
        os.environ["OMP_NUM_THREADS"] = str(args.omp_threads)

    res = Results(args.sizes, args.timing_grid, args.error_grid, args.quad, args.mesh_grid, args.mesh_faces)
    res.omp = os.environ.get("OMP_NUM_THREADS", "unset")
    res.load.append(os.getloadavg())
    report = Report(output_dir(args), "facets",
                    "Facets benchmark: textured-facet error vs time, mesh_spectrum memory vs chunk",
                    plot=lambda p: plot(res, p), machine=[finufft_version()], argv=argv)
    res.notes = report.notes  # one list: the notes are in every rewrite of the file
    report.body(lambda: markdown(res, args.repeats, args.mesh_repeats))
    with report:
        with sampling_notes(report.note, "part 1"):
            part1(res, args.repeats, args.budget, report)
        threads_check(res, args.repeats, args.budget)
        report.flush(progress="part 1 and the threads check done", plot=True)
        if not args.skip_mesh:
            with sampling_notes(report.note, "part 2"):
                part2(res, args.mesh_repeats, args.mesh_budget, args.max_run_gb, report)
        res.load.append(os.getloadavg())
        report.progress = "all parts"
    print(report.render())
    print(f"wrote {report.written()}")


if __name__ == "__main__":
    main()
