"""Textured and meshed facets: the error against run time of the textured-facet routes (analytic, FFT, NUFFT) on one
tilted facet, against a brute-force surface integral and the exact DTFT of the rasterised texture (plain numpy), and
the planned peak memory and time of ``wm.mesh_spectrum`` of a 1000-facet panel against its chunk size; notes on
rasterisation ties (jit against eager) and finufft's threads. The definitions are in ``results/facets.md``.

Usage: ``.venv/bin/python benchmarks/facets.py [--quick] [--parts facet threads mesh] [--write-results]``;
``OMP_NUM_THREADS=1`` pins finufft to one thread (its default: one per core).
"""

from __future__ import annotations

import os
import sys
import time
from collections import namedtuple

import jax

jax.config.update("jax_enable_x64", True)  # float64 / complex128 throughout (errors down to ~1e-12)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import wavemoire as wm  # noqa: E402
from wavemoire._memory import FACET_WORK_ARRAYS  # noqa: E402
from wavemoire.facets.mesh_field import DEFAULT_MEMORY_BUDGET, _chunk_size  # noqa: E402

from _bench import (  # noqa: E402
    MIB, centred, compile_jit, error_text, fmt_e, fmt_mib, fmt_spread, fmt_time, helpers, pyplot, rel_l2,
    run_parts, sampling_notes, save_plot, time_jit, xla_memory,
)


# Texture sizes n (n x n), frequencies per side of part 1's timing and error grids, brute-force sub-triangles per
# side, frequencies per side of part 2.
Sizes = namedtuple("Sizes", "textures timing_grid error_grid quad mesh_grid")
NORMAL = Sizes((64, 128, 256), 256, 13, 160, 1024)
QUICK = Sizes((64, 128), 64, 9, 80, 256)
GB = 1e9

# Part 1: one textured facet, tilted by THETA about x; its UVs are its in-plane coordinates (m).
LAM = 0.5e-6  # (m)
THETA = np.deg2rad(35.0)
UV = np.array([[-6e-6, -5e-6], [7e-6, -4e-6], [1e-6, 8e-6]])
VERTICES = np.stack([UV[:, 0], UV[:, 1] * np.cos(THETA), UV[:, 1] * np.sin(THETA) + 2e-6], axis=-1)
CROSS = np.cross(VERTICES[1] - VERTICES[0], VERTICES[2] - VERTICES[0])
NORMAL_VEC = CROSS / np.linalg.norm(CROSS) * np.sign(CROSS[2])
ILLUMINATION = (0.0, 0.0, 1.0)  # a unit vector
PERIODS = (6e-6, 9e-6)  # (P_u, P_v) of the texture's fundamentals (m)
RHO = 0.3  # |c_jk| = RHO^(|j| + |k|)
HARMONICS = 2  # |j|, |k| <= HARMONICS: 25 terms
SERIES_ORDERS = (0, 1, 2, 4)  # analytic rows: terms with |j| + |k| <= L (1, 5, 13, 25 terms)
TEX_EXTENT = 16e-6  # side of the sampled texture (m)
# v_c = u_c (m). Not the tests' 0.5 um: with the vertices on whole micrometres that puts rasterisation sub-points
# exactly on the facet's edges, where inside/outside follows rounding that differs between jit and eager (part 1's
# tie check); a generic offset makes such ties impossible.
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
MESH_FACES = 64  # facets timed: the full call takes 1.5-3 min per chunk size
MESH_REPEATS = 3  # at most, per configuration
MESH_BUDGET = 150.0  # s of timed calls
RUN_LIMIT = 4 * GB  # no configuration planned above this is run


# The texture's series, sorted by order |j| + |k|: coefficients, UV frequencies (cycles/m) and orders.
JK = sorted(((j, k) for j in range(-HARMONICS, HARMONICS + 1) for k in range(-HARMONICS, HARMONICS + 1)),
            key=lambda p: (abs(p[0]) + abs(p[1]), p))
ORDER = np.array([abs(j) + abs(k) for j, k in JK])
COEF = RHO**ORDER * np.exp(2j * np.pi * np.random.default_rng(20240611).random(len(JK)))
COEF[0] = 1.0  # (0, 0) sorts first
FREQ = np.array([[j / PERIODS[0], k / PERIODS[1]] for j, k in JK])


def texture_at(s: np.ndarray) -> np.ndarray:
    """t(s) at UV points ``(..., 2)`` (u, v)."""
    return np.exp(2j * np.pi * s @ FREQ.T) @ COEF


def sampled_texture(n: int, centre: float = TEX_CENTER) -> tuple[np.ndarray, float]:
    """The texture on the centred n x n grid (row along v, column along u), and its pitch (m)."""
    d = TEX_EXTENT / n
    u, v = np.meshgrid(centred(n, d) + centre, centred(n, d) + centre)
    return texture_at(np.stack([u, v], -1)), d


def wave_vectors(fx: np.ndarray, fy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k = (u, v, w) for each frequency (P, 3) (all propagating here) and the obliquity n.k / w, 0 where n.k <= 0."""
    w = np.sqrt(1 / LAM**2 - fx**2 - fy**2)
    k = np.stack([fx, fy, w], -1)
    return k, np.maximum(k @ NORMAL_VEC, 0) / w


def brute_force(fx, fy, m: int) -> np.ndarray:
    """(n.k / w) int_T t(s(r)) exp(i2pi c.r / lambda) exp(-i2pi k.r) dS by quadrature, at flat fx, fy (numpy)."""
    bary, wq = helpers.triangle_quadrature(m)
    area = np.linalg.norm(CROSS) / 2
    r, s = bary @ VERTICES, bary @ UV
    g = texture_at(s) * np.exp(2j * np.pi * r @ np.array(ILLUMINATION) / LAM) * wq * area
    k, obliquity = wave_vectors(fx, fy)
    out = np.empty(fx.shape, complex)
    for i in range(0, fx.size, 8):  # (8, K) phase blocks: bounded memory
        out[i:i + 8] = np.exp(-2j * np.pi * (k[i:i + 8] @ r.T)) @ g
    return obliquity * out


def coverage(n: int, d: float) -> np.ndarray:
    """Fraction of the SUPERSAMPLE^2 sub-points of each texel inside the UV triangle (numpy re-implementation of the
    rasterisation that ``sampled_facet_spectrum`` documents), (n, n), row along v."""
    k = SUPERSAMPLE
    sub = (np.arange(k) + 0.5) / k - 0.5
    pts = (centred(n, d)[:, None] + sub[None, :] * d).reshape(-1) + TEX_CENTER
    pu, pv = pts[None, :], pts[:, None]  # columns along u, rows along v
    sides = [(b[0] - a[0]) * (pv - a[1]) - (b[1] - a[1]) * (pu - a[0]) for a, b in zip(UV, np.roll(UV, -1, 0))]
    inside = np.all([x >= 0 for x in sides], axis=0) | np.all([x <= 0 for x in sides], axis=0)
    return inside.reshape(n, k, n, k).mean(axis=(1, 3))


def rasterised_dtft(fx, fy, tex: np.ndarray, d: float) -> np.ndarray:
    """The sampled routes' defining sum evaluated directly (numpy, float64), at flat fx, fy."""
    e = np.stack([VERTICES[1] - VERTICES[0], VERTICES[2] - VERTICES[0]], -1)  # (3, 2)
    a = e @ np.linalg.inv(np.stack([UV[1] - UV[0], UV[2] - UV[0]], -1))  # UV -> 3D Jacobian
    k, obliquity = wave_vectors(fx, fy)
    q = k - np.array(ILLUMINATION) / LAM
    f_uv = q @ a  # (P, 2)
    r_c = VERTICES[0] + a @ (np.array([TEX_CENTER, TEX_CENTER]) - UV[0])
    x = centred(tex.shape[0], d)  # s - s_c along each axis
    ev = np.exp(-2j * np.pi * f_uv[:, 1:2] * x[None, :])  # (P, n) along v (rows)
    eu = np.exp(-2j * np.pi * f_uv[:, 0:1] * x[None, :])  # (P, n) along u (columns)
    dtft = np.einsum("pj,jk,pk->p", ev, tex * coverage(tex.shape[0], d), eu)
    return obliquity * np.sqrt(np.linalg.det(a.T @ a)) * d * d * np.exp(-2j * np.pi * (q @ r_c)) * dtft


def sampled_fn(d: float, method: str, centre: float = TEX_CENTER, **kw):
    return lambda v, s, fx, fy, t: wm.sampled_facet_spectrum(v, s, fx, fy, LAM, t, d, (centre, centre),
                                                             method=method, supersample=SUPERSAMPLE,
                                                             illumination=ILLUMINATION, **kw)


def part_facet(args, repeats, budget, report, data):
    s = data["sizes"] = QUICK if args.quick else NORMAL
    fe, ft = (np.linspace(-F_MAX, F_MAX, m) / LAM for m in (s.error_grid, s.timing_grid))
    ex, ey = (a.ravel() for a in np.meshgrid(fe, fe))
    geo_t = tuple(jnp.asarray(a) for a in (VERTICES, UV, *np.meshgrid(ft, ft)))
    geo_e = tuple(jnp.asarray(a) for a in (VERTICES, UV, ex, ey))
    t0 = time.perf_counter()
    ref = brute_force(ex, ey, s.quad)
    ref_s = time.perf_counter() - t0
    fine_m = int(np.ceil(1.5 * s.quad))
    floor = data["ref_floor"] = rel_l2(ref, brute_force(ex, ey, fine_m))
    corners = ", ".join(f"({u * 1e6:g}, {v * 1e6:g})" for u, v in UV)
    report.section(
        "1. One textured facet: error vs time",
        f"Facet tilted {np.rad2deg(THETA):g} deg about x (UV = in-plane coordinates, vertices ({corners}) um), lambda "
        f"= {LAM * 1e9:g} nm, lit along +z. Texture: {len(COEF)}-term Fourier series in UV, |j|, |k| <= {HARMONICS} "
        f"harmonics of P_u = {PERIODS[0] * 1e6:g} um, P_v = {PERIODS[1] * 1e6:g} um, |c_jk| = {RHO:g}^(|j|+|k|) "
        f"(fixed pseudo-random phases, c_00 = 1). Sampled textures: n x n over {TEX_EXTENT * 1e6:g} um centred at "
        f"u = v = {TEX_CENTER * 1e6:g} um (not the tests' {TEST_CENTER * 1e6:g} um: see the ties in the notes), "
        f"supersample {SUPERSAMPLE}. Errors over {s.error_grid} x {s.error_grid} frequencies, |f_x|, |f_y| <= "
        f"{F_MAX:g}/lambda; timing on {s.timing_grid} x {s.timing_grid} frequencies over the same band. Brute force: "
        f"m = {s.quad} ({6 * s.quad**2:,} points, {ref_s:.1f} s); **reference floor** (vs m = {fine_m}): "
        f"{fmt_e(floor)}.",
        "",
        "`analytic`: `textured_facet_spectrum` of the series truncated to |j| + |k| <= L; `fft`: "
        "`sampled_facet_spectrum(method=\"fft\", order=1)` (linear interpolation of the padded FFT); `nufft`: its "
        "type-2 NUFFT. Brute force: the tests' six-point rule on m^2 sub-triangles; rasterised DTFT: the sampled "
        f"routes' defining sum over the texels, weighted by their coverage. Inputs traced; up to {repeats} calls.")
    table = report.table(["method", "texture n", "setting", "time (ms)", "spread", "x", "peak (MiB)",
                          "err vs brute force", "err vs raster", "note"], "lrlrrrrrrl")
    rows = data["facet"] = []

    def add(method, n, param, t, err, err_raster=None, note=""):
        table.add(f"`{method}`", n, param, fmt_time(t), fmt_spread(t), None if t is None else t.repeats,
                  None if t is None else fmt_mib(t.peak_bytes), fmt_e(err), fmt_e(err_raster), note)
        rows.append(dict(method=method, size=n, param=param, time=None if t is None else t.median_s, err=err))

    def measure(n, cases, raster=None):
        """Time ``cases`` (method, setting, note, fn, extra args) in alternation, then their errors."""
        timings = time_jit([(fn, geo_t + extra) for *_, fn, extra in cases], repeats, budget)
        for (method, param, note, fn, extra), t in zip(cases, timings):
            got = np.asarray(jax.jit(fn)(*geo_e, *extra))
            add(method, n, param, t, rel_l2(got, ref), None if raster is None else rel_l2(got, raster), note)

    with sampling_notes(report.note, "part 1"):
        # Rasterisation ties: at the tests' texture centre some sub-points lie exactly on the facet's edges.
        diffs = []
        for centre in (TEST_CENTER, TEX_CENTER):
            tex, d = sampled_texture(s.textures[0], centre)
            fn = sampled_fn(d, "nufft", centre, eps=1e-12)
            tie_args = geo_e + (jnp.asarray(tex),)
            diffs.append(rel_l2(np.asarray(jax.jit(fn)(*tie_args)), np.asarray(fn(*tie_args))))
        report.note(
            f"rasterisation ties: at texture n = {s.textures[0]} centred at {TEST_CENTER * 1e6:g} um (the tests' "
            f"layout), the jitted and the eager `sampled_facet_spectrum` (nufft, eps 1e-12) differ by {diffs[0]:.1e} "
            "(rel. L2 on the error set): a sub-point exactly on an edge is classified by the sign of a cross product "
            "that is exactly 0, rounded differently by the two programs. At the benchmark's centre "
            f"({TEX_CENTER * 1e6:g} um) they differ by {diffs[1]:.1e}.")
        analytic = lambda v, u, a, b, c, g: wm.textured_facet_spectrum(  # noqa: E731
            v, u, a, b, LAM, c, g, illumination=ILLUMINATION)
        cases = []
        for top in SERIES_ORDERS:
            m = int(np.sum(ORDER <= top))
            note = "DC only" if m == 1 else ("full series" if m == len(COEF) else f"|j|+|k| <= {top}")
            cases.append(("analytic", f"{m} terms", note, analytic, (jnp.asarray(COEF[:m]), jnp.asarray(FREQ[:m]))))
        measure(None, cases)
        for n in s.textures:
            report.flush(progress=f"part 1: texture n = {n}")
            tex, d = sampled_texture(n)
            raster = rasterised_dtft(ex, ey, tex, d)
            add("rasterised DTFT", n, "numpy, exact sum", None, rel_l2(raster, ref),
                note="rasterisation floor (untimed)")
            tex = (jnp.asarray(tex),)
            cases = [("fft", f"pad {pad}", "", sampled_fn(d, "fft", pad=pad, order=1), tex) for pad in PADS]
            cases += [("nufft", f"eps {eps:.0e}", "", sampled_fn(d, "nufft", eps=eps), tex) for eps in EPSS]
            measure(n, cases, raster)


def part_threads(args, repeats, budget, report, data):
    """How much of the nufft rows' time is finufft's OpenMP threads waiting for each other under load."""
    from jax_finufft import nufft2
    from jax_finufft.options import Opts

    s = QUICK if args.quick else NORMAL
    n, p = max(s.textures), s.timing_grid**2
    rng = np.random.default_rng(1)
    g = jnp.asarray(rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n)))
    x, y = (jnp.asarray(rng.uniform(-np.pi, np.pi, p)) for _ in range(2))
    fns = [(lambda a, b, c: nufft2(a, b, c, eps=1e-12)),
           (lambda a, b, c: nufft2(a, b, c, eps=1e-12, opts=Opts(nthreads=1)))]
    t_default, t_one = time_jit([(fn, (g, x, y)) for fn in fns], 2 * repeats, budget)
    report.note(
        f"finufft threads: a bare `jax_finufft.nufft2` ({n}^2 modes, {p:,} points, eps 1e-12) takes "
        f"{t_default.median_s * 1e3:.1f} ms (spread {fmt_spread(t_default)}) with finufft's default threads "
        f"(OMP_NUM_THREADS {os.environ.get('OMP_NUM_THREADS', 'unset')}) and {t_one.median_s * 1e3:.1f} ms (spread "
        f"{fmt_spread(t_one)}) with nthreads=1, timed in alternation. `sampled_facet_spectrum` forwards `nufft_opts` "
        "(default: finufft's); under load its threads can wait ~50 ms per call for a descheduled peer.", flush=True)


def part_mesh(args, repeats, budget, report, data):
    faces = wm.face_arrays(wm.curved_panel(**PANEL))[0]
    n_faces, n, n_sub = len(faces), (QUICK if args.quick else NORMAL).mesh_grid, min(MESH_FACES, len(faces))
    fx, fy = (jnp.asarray(a) for a in np.meshgrid(centred(n, 1 / (n * HOLO_DX)), centred(n, 1 / (n * HOLO_DX))))
    grid_bytes = n * n * 16  # one complex128 grid
    default_chunk = _chunk_size(n_faces, n * n, 16, DEFAULT_MEMORY_BUDGET)
    repeats = min(repeats, MESH_REPEATS)
    data["mesh_title"] = f"{n_faces} facets onto {n}^2"
    report.section(
        f"2. `mesh_spectrum`: {n_faces} facets onto {n} x {n} frequencies",
        f"`curved_panel({PANEL['width'] * 1e6:g} um, {PANEL['height'] * 1e6:g} um, sag {PANEL['sag'] * 1e6:g} um, "
        f"{PANEL['nx']} x {PANEL['ny']} cells)`, complex128, frequency pitch 1 / ({n} x {HOLO_DX * 1e6:g} um). "
        f"Memory: the full {n_faces}-facet call (compile only). Time: the first {n_sub} facets (padded to whole "
        f"chunks), up to {repeats} calls per chunk size in alternation, extrapolated linearly to {n_faces} (also "
        f"padded). The default budget picks chunk {default_chunk}. One complex grid = {grid_bytes / MIB:.0f} MiB; "
        "`max diff` = max |H - H(chunk=1)| / max |H(chunk=1)| on the timed facets. The naive sums are compiled "
        f"only; nothing planned above {RUN_LIMIT / GB:.0f} GB is run.")
    table = report.table(["configuration", "chunk", "steps", "temp (MiB)", "args+out (MiB)", "peak (MiB)",
                          "grid arrays / facet", "timed faces", "time (s)", "x", "ms / facet",
                          "ns / (facet x sample)", "est. full (s)", "max diff", "note"], "l" + "r" * 13 + "l")

    def spectrum(chunk):
        return lambda v, a, b: wm.mesh_spectrum(v, a, b, LAM, chunk=chunk)

    # The plainest way to write it: every face against the whole grid, then the sum (compile only). vmap, not
    # broadcasting faces[:, None, None]: facet_spectrum checks the vertices after broadcasting them to the full
    # (faces x grid) shape under ensure_compile_time_eval, which materialises a float64 constant of that shape on
    # the host at trace time (8.4 GB here); under vmap that constant is one grid (8 MiB).
    naive = lambda v, a, b: jnp.sum(jax.vmap(lambda t: wm.facet_spectrum(t, a, b, LAM))(v), axis=0)  # noqa: E731
    configs = [(f"chunk={c}" if c else f"default budget ({DEFAULT_MEMORY_BUDGET / MIB:.0f} MiB)", c or default_chunk,
                spectrum(c)) for c in CHUNKS]
    configs += [(f"naive: chunk={n_faces} (one step)", n_faces, spectrum(n_faces)),
                ("naive: jnp.sum(vmap(facet_spectrum)(faces), 0)", n_faces, naive)]
    full, sub = jnp.asarray(faces), jnp.asarray(faces[:n_sub])
    rows = data["mesh"] = []
    with sampling_notes(report.note, "part 2"):
        for name, chunk, fn in configs:
            report.flush(progress=f"part 2: compiling {name}")
            try:
                temp, rest = xla_memory(compile_jit(fn, (full, fx, fy)))
            except Exception as exc:  # report, do not fail the benchmark
                report.note(f"part 2: `{name}` did not compile: {error_text(exc)}")
                continue
            peak = None if temp is None else temp + rest
            note = "compile only" if fn is naive else ""
            if peak is not None and peak > RUN_LIMIT:
                note = f"not run: planned peak {peak / GB:.1f} GB > {RUN_LIMIT / GB:.0f} GB"
            elif chunk > n_sub and not note:
                note = f"not timed: chunk > the {n_sub} timed faces (padding)"
            rows.append(dict(config=name, chunk=chunk, fn=fn, temp=temp, rest=rest, peak=peak, note=note, timing=None))
        # The chunked programs on the subset, timed in alternation (same momentary load for all of them); the
        # first, chunk=1, is the reference of max diff.
        timed = [r for r in rows if not r["note"]]
        report.flush(progress=f"part 2: timing {len(timed)} programs on {n_sub} faces")
        timings, outs = time_jit([(r["fn"], (sub, fx, fy)) for r in timed], repeats, MESH_BUDGET, outputs=True)
        for r, t, out in zip(timed, timings, outs):
            r.update(timing=t, max_diff=float(np.max(np.abs(out - outs[0])) / np.max(np.abs(outs[0]))))
    del outs
    for r in rows:
        t, cells, steps = r["timing"], (None,) * 7, -(-n_faces // r["chunk"])
        if t is not None:
            padded = -(-n_sub // r["chunk"]) * r["chunk"]
            per = r["ms_per_facet"] = t.median_s / padded * 1e3
            cells = (f"{n_sub} ({padded})", f"{t.median_s:.2f}", t.repeats, f"{per:.1f}", f"{per / (n * n) * 1e6:.1f}",
                     f"{per * steps * r['chunk'] / 1e3:.0f}", fmt_e(r["max_diff"]))
        arrays = None if r["temp"] is None else f"{r['temp'] / (r['chunk'] * grid_bytes):.2f}"
        table.add(r["config"], r["chunk"], steps, fmt_mib(r["temp"]), fmt_mib(r["rest"]), fmt_mib(r["peak"]), arrays,
                  *cells, r["note"])
    report.note(f"part 2: grid arrays per facet = temp / (chunk x {grid_bytes / MIB:.0f} MiB); the default budget "
                f"assumes {FACET_WORK_ARRAYS} per facet, hence its chunk of {default_chunk} for this grid.")


def plot(data, path) -> None:
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(15, 5.6), gridspec_kw=dict(width_ratios=[1.5, 1]))
    rows = data.get("facet", [])

    def draw(method, sel, label, colour, marker, ls, annotate):
        pts = [(r["time"], max(r["err"], 1e-17), annotate(r)) for r in rows if r["method"] == method and sel(r)]
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=marker, ls=ls, color=colour, label=label)
        for t, e, s in pts:
            ax.annotate(s, (t, e), textcoords="offset points", xytext=(4, 3), fontsize=6, color=colour)

    if rows:
        s = data["sizes"]
        for i, n in enumerate(s.textures):
            draw("fft", lambda r: r["size"] == n, f"fft (order 1), n={n}", f"C{i}", "o", "-",
                 lambda r: r["param"].split()[1])
            floor = [r["err"] for r in rows if r["method"] == "rasterised DTFT" and r["size"] == n]
            if floor:
                ax.axhline(floor[0], color=f"C{i}", ls=":", lw=1, label=f"rasterisation floor, n={n}")
        for i, eps in enumerate(EPSS):
            draw("nufft", lambda r: r["param"] == f"eps {eps:.0e}", f"nufft eps={eps:.0e}", "k", "s^"[i % 2], "--",
                 lambda r: str(r["size"]))
        draw("analytic", lambda r: True, "analytic (terms)", "C3", "D", "-", lambda r: r["param"].split()[0])
        ax.axhline(data["ref_floor"], color="grey", ls="-.", lw=1, label="brute-force reference floor")
        ax.set(xscale="log", yscale="log",
               xlabel=f"median time per call (s), jitted, {s.timing_grid}x{s.timing_grid} frequencies",
               ylabel=f"relative L2 error vs brute force ({s.error_grid}x{s.error_grid} frequencies)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"1. textured facet ({np.rad2deg(THETA):g} deg tilt): labels = pad (fft), n (nufft), terms "
                 "(analytic)", fontsize=9)

    mesh = [r for r in data.get("mesh", []) if r["peak"] is not None]
    x = np.arange(len(mesh))
    bx.bar(x, [r["peak"] / GB for r in mesh], color=["C0" if r["timing"] else "C7" for r in mesh])
    bx.set(yscale="log", ylabel="XLA planned peak (GB), full mesh")
    bx.set_xticks(x, [r["config"].replace(" (one step)", "").replace(
        "naive: jnp.sum(vmap(facet_spectrum)(faces), 0)", "naive vmap sum") for r in mesh], rotation=25, ha="right",
        fontsize=7)
    for xi, r in zip(x, mesh):
        bx.annotate(f"{r['peak'] / GB:.2g} GB", (xi, r["peak"] / GB), ha="center", va="bottom", fontsize=7)
    tx = bx.twinx()
    timed = [(xi, r["ms_per_facet"]) for xi, r in zip(x, mesh) if r["timing"]]
    if timed:
        tx.plot([p[0] for p in timed], [p[1] for p in timed], "o", ms=8, color="C1")
        tx.set_ylim(0, 1.2 * max(p[1] for p in timed))
    tx.set_ylabel("ms per facet (timed subset, dots)", color="C1")
    bx.set_title(f"2. mesh_spectrum: {data.get('mesh_title', 'not run')} (grey: not run)", fontsize=9)
    fig.suptitle(f"wavemoire facets, JAX {jax.default_backend()} ({os.cpu_count()} CPUs), complex128")
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


PARTS = {"facet": part_facet, "threads": part_threads, "mesh": part_mesh}


def main(argv=None) -> None:
    import jax_finufft

    run_parts(__doc__, "facets", "Facets benchmark: textured-facet error vs time, mesh_spectrum memory vs chunk",
              PARTS, plot,
              f"jax-finufft {getattr(jax_finufft, '__version__', '?')}; OMP_NUM_THREADS "
              f"{os.environ.get('OMP_NUM_THREADS', 'unset')} (finufft's OpenMP threads; XLA has its own pool). A load "
              "average above ~1 means another process shares the 2 cores: it inflates the times, finufft's most (its "
              "threads wait for each other at every barrier; see the notes). float64 / complex128 throughout. Times: "
              "medians of `jax.jit`-compiled calls (compile excluded, one warm-up, `block_until_ready`), a group's "
              "methods timed in alternation; x = calls timed; spread = (max - min) / median. Peak = XLA's buffer "
              "plan (`memory_analysis()`: temp + argument + output).\n\n## How to read\n\n"
              "Part 1: each row is an (error, time) point of `facets.png` (left): lower-left is better. `err` is "
              "against the brute-force integral of the true texture; `err vs raster`, against the exact DTFT of the "
              "same rasterised texture, is a sampled method's evaluation error alone: far below `err`, the method "
              "sits on its texture size's rasterisation floor (the `rasterised DTFT` row), and tighter settings buy "
              "nothing. A truncated analytic series is the exact spectrum of a smoother texture: its error is the "
              "missing harmonics. Part 2: memory should grow linearly with the chunk (faces per `lax.scan` step), "
              "the time per facet fall until the chunk amortises the per-step work.",
              quick_help="smoke test: n = 64 128, 64^2 timing grid, 9^2 errors, m = 80, 64 facets on 256^2",
              budget=(15.0, 15.0), argv=argv)


if __name__ == "__main__":
    sys.exit(main())
