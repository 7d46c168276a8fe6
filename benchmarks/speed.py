"""Kernel cost against textbook forms and against the FFTs they need, and the cost of their gradients: same-run
ratios, never absolute times to assert on. 1: the facet kernels (complex64, complex128) against textbook closed
forms written in jnp here, and their agreement; 2: the propagation kernels against the bare FFTs they need
(``benchmarks/propagation.py``'s field, distances and baselines); 3: ``jax.grad`` of an intensity loss against the
forward loss; 4: the closed-form moiré's pair sums (a correlation by discrete Fourier transforms) against the
textbook scatter of every pair's block of products, value and gradient. Each function is jitted, inputs traced, and
timed in alternation with its baseline; the definitions are in the sections of ``results/speed.md``.

Usage: ``.venv/bin/python benchmarks/speed.py [--quick] [--repeats 5] [--budget 20] [--parts ...] [--write-results]``
"""

from __future__ import annotations

import math
import sys
from collections import namedtuple

import jax

jax.config.update("jax_enable_x64", True)  # complex128 rows; the complex64 rows get float32 inputs

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import propagation  # noqa: E402  (its field, distances and FFT baselines; importing it configures nothing)
import wavemoire as wm  # noqa: E402
from _bench import (  # noqa: E402
    centred, fmt_e, fmt_spread, fmt_time, pyplot, ratio, rel_l2, run_parts, sampling_notes, save_plot, time_jit,
)
from wavemoire.facets.mesh_field import DEFAULT_MEMORY_BUDGET, _chunk_size  # noqa: E402

# output dtype -> real input dtype (complex128 first: its textbook output is the reference of the complex64 row)
DTYPES = {"complex128": np.float64, "complex64": np.float32}
GAP = 0.02  # cycles: pairs whose phases f.P_i are closer than this are left out of the agreement check
LAM_FACET = 0.5e-6  # (m)
F_MAX = 0.6  # facet frequencies |u|, |v| <= F_MAX / lambda
PANEL = dict(width=200e-6, height=160e-6, sag=10e-6)
TARGET_PROP = 1.3  # kernel / FFTs
TARGET_GRAD = 2.5  # grad / forward
# Eye for the cdfr gradient (benchmarks/eye.py problem 1): unit magnification, 0.5 mm pupil, in focus.
EYE_LAM, EYE_L, EYE_PUPIL = 550e-9, wm.DEFAULT_EYE_LENGTH, 0.5e-3

# Triangles T x samples P (a square number), facets F x an n x n grid, the panel's (nx, ny) cells (2 nx ny faces)
# and its n x n grid, part 2's N, and N of the asm / fresnel / cdfr gradients.
Sizes = namedtuple("Sizes", "triangles tri_samples facets facet_grid panel mesh_grid prop grad_n")
NORMAL = Sizes(256, 64 * 64, 64, 128, (15, 10), 256, (1024, 2048), 1024)
QUICK = Sizes(64, 32 * 32, 16, 48, (6, 5), 64, (256, 512), 256)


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


def mesh_chunk(n_faces: int, n: int, dtype) -> int:
    """Faces per scan step that ``mesh_spectrum``'s default memory budget picks for an n x n grid of ``dtype``."""
    return _chunk_size(n_faces, n * n, np.dtype(dtype).itemsize, DEFAULT_MEMORY_BUDGET)


def textbook_mesh(faces, fx, fy, lam):
    """``sum_f textbook_facet(face f)`` on the grid, in a ``lax.scan`` over the chunks ``mesh_spectrum`` uses (padding
    faces repeat face 0 with amplitude 0, as it does): the same loop, so the ratio compares the per-facet work."""
    cd = jnp.result_type(faces.dtype, 1j)
    n_faces, chunk = faces.shape[0], mesh_chunk(faces.shape[0], fx.shape[-1], cd)
    steps = -(-n_faces // chunk)
    pad = steps * chunk - n_faces
    v = jnp.concatenate([faces, jnp.broadcast_to(faces[:1], (pad, 3, 3))]).reshape(steps, chunk, 1, 1, 3, 3)
    amp = jnp.concatenate([jnp.ones(n_faces, faces.dtype), jnp.zeros(pad, faces.dtype)]).reshape(steps, chunk, 1, 1)

    def step(total, block):
        vb, ab = block
        return total + jnp.sum(textbook_facet(vb, fx[None], fy[None], lam, ab), axis=0), None

    return jax.lax.scan(step, jnp.zeros(fx.shape, cd), (v, amp))[0]


def triangle_inputs(s: Sizes):
    """Host float64 arrays: vertices (T, 1, 3, 2), fx, fy (1, P), and the phases t (T, P, 3) in cycles."""
    rng = np.random.default_rng(1)
    v = rng.uniform(-10e-6, 10e-6, (s.triangles, 1, 3, 2))
    fx, fy = (rng.uniform(-1e6, 1e6, (1, s.tri_samples)) for _ in range(2))
    return v, fx, fy, fx[..., None] * v[..., 0] + fy[..., None] * v[..., 1]


def facet_inputs(s: Sizes):
    """Host float64 arrays: vertices (F, 1, 1, 3, 3), fx, fy (1, n, n), and the phases t (F, n, n, 3) in cycles."""
    rng = np.random.default_rng(2)
    v = np.concatenate([rng.uniform(-10e-6, 10e-6, (s.facets, 1, 1, 3, 2)),
                        rng.uniform(-3e-6, 3e-6, (s.facets, 1, 1, 3, 1))], axis=-1)
    f = np.linspace(-F_MAX, F_MAX, s.facet_grid) / LAM_FACET
    fx, fy = (a[None] for a in np.meshgrid(f, f))
    q = np.stack([fx, fy, np.sqrt(1 / LAM_FACET**2 - fx**2 - fy**2) - 1 / LAM_FACET], axis=-1)
    return v, fx, fy, np.sum(q[..., None, :] * v, axis=-1)


def generic(t: np.ndarray) -> np.ndarray:
    """Pairs whose three phases are at least GAP cycles apart (away from the textbook form's singular lines)."""
    return np.min(np.abs(t[..., [0, 1, 0]] - t[..., [1, 2, 2]]), axis=-1) >= GAP


def masked_rel_l2(a, b, mask) -> float:
    """The tests' relative L2 over the samples where ``mask`` holds, in complex128."""
    return rel_l2(np.asarray(a, np.complex128)[mask], np.asarray(b, np.complex128)[mask])


def cast(rd, *arrays):
    return tuple(jnp.asarray(a, rd) for a in arrays)


def bold(x: float | None, target: float) -> str:
    return "-" if x is None else (f"**{x:.2f}**" if x > target else f"{x:.2f}")


def part_facets(args, repeats, budget, report, data):
    s = QUICK if args.quick else NORMAL
    report.section(
        "1. Facet kernels vs textbook closed forms",
        "Textbook forms (jnp): the 2D triangle's `2|T| sum_i e^{a_i} / prod_{j != i} (a_i - a_j)`, `a_i = -i2pi "
        "f.P_i` (singular where two `f.P_i` coincide), for random triangles (vertices in +-10 um) and frequencies "
        "(in +-1e6 cycles/m); the facet's `(n.k / w)` times it with `a_i = -i2pi (k - c/lambda).P_i` (0 where "
        f"evanescent or n.k <= 0), random facets (z in +-3 um, lambda = {LAM_FACET * 1e6:g} um, lit along +z) on "
        f"|u|, |v| <= {F_MAX:g}/lambda; the mesh (`curved_panel(200 um, 160 um, sag 10 um)`): their sum scanned over "
        "the library's default chunks, on a grid offset from u = v = 0 (where the panel's edges make it divide by 0).",
        "",
        "`wm/textbook` is the library kernel's time over the textbook form's (both jitted, inputs traced, timed in "
        "alternation); ns per pair = time / (triangles or facets x frequency samples). Agreement: relative L2 "
        f"difference at the generic pairs (all three phases at least {GAP} cycles apart; their share in "
        "`generic`) for the single kernels, over the whole (offset) grid for the mesh, leaving out any sample "
        "where the textbook form is not finite; `vs c128 ref` compares a complex64 result with the complex128 "
        "textbook form. The library's form is also exact on and near the singular lines, where the textbook one "
        "is not (not measured here beyond the count of non-finite textbook samples).")
    table = report.table(["kernel", "dtype", "batch x samples", "wm (ms)", "spread", "textbook (ms)", "spread", "x",
                          "wm ns/pair", "textbook ns/pair", "wm/textbook", "wm vs textbook", "wm vs c128 ref",
                          "textbook vs c128 ref", "generic"], "llrrrrrrrrrrrrr")
    faces = wm.face_arrays(wm.curved_panel(**PANEL, nx=s.panel[0], ny=s.panel[1]))[0]
    n, d = s.mesh_grid, 1 / (s.mesh_grid * 0.4e-6)  # the pitch of a 0.4 um hologram grid (facets.py, part 2)
    mx, my = np.meshgrid(centred(n, d) + 0.3137 * d, centred(n, d) + 0.2718 * d)  # no sample at u = v = 0
    tv, tfx, tfy, t_tri = triangle_inputs(s)
    fv, ffx, ffy, t_fac = facet_inputs(s)
    cases = [  # (kernel, size, pairs, library, textbook, host inputs, generic mask or None)
        ("triangle_spectrum", f"{s.triangles} x {s.tri_samples}", s.triangles * s.tri_samples,
         lambda v, a, b: wm.triangle_spectrum(v, a, b), textbook_triangle, (tv, tfx, tfy), generic(t_tri)),
        ("facet_spectrum", f"{s.facets} x {s.facet_grid}^2", s.facets * s.facet_grid**2,
         lambda v, a, b, c: wm.facet_spectrum(v, a, b, c), textbook_facet, (fv, ffx, ffy, LAM_FACET), generic(t_fac)),
        ("mesh_spectrum", f"{len(faces)} faces x {n}^2", len(faces) * n * n,
         lambda v, a, b, c: wm.mesh_spectrum(v, a, b, c), textbook_mesh, (faces, mx, my, LAM_FACET), None)]
    for name, size, pairs, lib, tb, host, mask in cases:
        for dtype, rd in DTYPES.items():
            label = f"{name} [chunk {mesh_chunk(len(faces), n, dtype)}]" if name == "mesh_spectrum" else name
            with sampling_notes(report.note, f"{label} {dtype}"):
                (tl, tt), (ol, ot) = time_jit([(lib, cast(rd, *host)), (tb, cast(rd, *host))], repeats, budget,
                                              outputs=True)
            assert ol.dtype == np.dtype(dtype), (name, ol.dtype, dtype)
            if dtype == "complex128":
                ref = ot  # the complex64 row's reference
            finite = np.isfinite(ot)
            m = finite if mask is None else (mask & finite)
            bad = int(np.sum(~finite))  # the textbook form divided by (nearly) zero there
            share = (f"{100 * np.mean(m):.1f}%" if mask is not None else "all") + (
                f"; {bad} textbook samples non-finite, left out" if bad else "")
            r = ratio(tl, tt)
            c64 = dtype == "complex64"
            table.add(f"`{label}`", dtype, size, fmt_time(tl), fmt_spread(tl), fmt_time(tt), fmt_spread(tt),
                      tl.repeats, f"{tl.median_s / pairs * 1e9:.1f}", f"{tt.median_s / pairs * 1e9:.1f}", f"{r:.2f}",
                      fmt_e(masked_rel_l2(ol, ot, m)), fmt_e(masked_rel_l2(ol, ref, m) if c64 else None),
                      fmt_e(masked_rel_l2(ot, ref, m) if c64 else None), share)
            data.setdefault("rows", []).append((f"{name} {dtype}", "wm / textbook", r, None))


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


def part_propagation(args, repeats, budget, report, data):
    report.section(
        "2. Propagation kernels vs their FFTs",
        f"complex64; `benchmarks/propagation.py`'s field (circular aperture, dx = {propagation.DX * 1e6:g} um, "
        f"lambda = {propagation.WAVELENGTH * 1e9:g} nm) and distances (z = {propagation.Z_SAME_GRID * 1e3:g} mm "
        "for `asm` / `fresnel_transfer`, 1.1 N dx^2 / lambda for `fresnel`). `traced`: dx, lambda and z traced; "
        "`constant`: dx and lambda Python constants, z traced (`propagation.py`'s own table). Baselines are "
        "`propagation.py`'s: `fft2(u, s=(2N, 2N))` + `ifft2` + crop for `asm` / `fresnel_transfer`, one `fft2` "
        f"for `fresnel`. The three are timed in alternation. Target kernel / FFTs <= {TARGET_PROP} (above: bold).")
    table = report.table(["kernel", "N", "traced (ms)", "spread", "constant (ms)", "spread", "FFT baseline",
                          "FFTs (ms)", "spread", "x", "traced/FFTs", "constant/FFTs"], "lrrrrrlrrrrr")
    for n in (QUICK if args.quick else NORMAL).prop:
        for name, (fn, zf, base) in PROP.items():
            bfn, bargs = propagation.baseline_case(base, n)
            u, dx, lam, z = prop_args(n, zf)
            with sampling_notes(report.note, f"{name} N={n}"):
                tk, tc, tb = time_jit([(fn, (u, dx, lam, z)), (propagation.KERNELS[name][0], (u, z)),
                                       (bfn, tuple(jnp.asarray(a) for a in bargs))], repeats, budget)
            r, rc = ratio(tk, tb), ratio(tc, tb)
            table.add(f"`{name}`", n, fmt_time(tk), fmt_spread(tk), fmt_time(tc), fmt_spread(tc), base,
                      fmt_time(tb), fmt_spread(tb), tk.repeats, bold(r, TARGET_PROP), bold(rc, TARGET_PROP))
            data.setdefault("rows", []).append((f"{name} N={n}", "kernel / FFTs", r, TARGET_PROP))


def part_gradients(args, repeats, budget, report, data):
    report.section(
        "3. Gradient cost",
        "`grad/forward`: the time of `jax.grad` of the loss `sum(|out|^2 W)` (W fixed random weights, an argument) "
        "w.r.t. the listed inputs over the time of the forward loss, both jitted with every input traced, timed "
        f"in alternation. Target <= {TARGET_GRAD} (above: bold). The asm / fresnel fields are part 2's, the "
        "triangle and facet batches part 1's; cdfr: a Gaussian object (1/e radius 30 um) seen by the eye of "
        "`eye.py`'s problem 1 (L = d = 16.7 mm, lambda = 550 nm, pupil 0.5 mm, in focus) at the widest window "
        "the object chirp allows (0.99 sqrt(lambda L / N) pitch).")
    table = report.table(["kernel", "dtype", "size", "w.r.t.", "forward (ms)", "spread", "grad (ms)", "spread",
                          "x", "grad/forward"], "llllrrrrrr")
    s = QUICK if args.quick else NORMAL
    n = s.grad_n
    cases = [(name, "complex64", f"N={n}", PROP[name][0], prop_args(n, PROP[name][1]), (1, 2, 3), "dx, lambda, z")
             for name in ("asm", "fresnel")]  # (kernel, dtype, size, function -> complex output, args, argnums, w.r.t.)
    focal = float(wm.eye_focal_length(EYE_L, EYE_L))
    dx = 0.99 * math.sqrt(EYE_LAM * EYE_L / n)  # the widest window the object chirp allows
    x = centred(n, dx)
    obj = np.exp(-((x[None, :] - 20e-6) ** 2 + (x[:, None] + 12e-6) ** 2) / (30e-6) ** 2).astype(np.complex64)
    cases.append(("cdfr", "complex64", f"N={n}", lambda u, dx, lam, L, de, f, D: wm.cdfr(u, dx, lam, L, de, f, D)[0],
                  (jnp.asarray(obj),) + cast(np.float32, dx, EYE_LAM, EYE_L, EYE_L, focal, EYE_PUPIL),
                  (1, 2, 3, 4, 5, 6), "dx, lambda, L, d, f, D"))
    tv, tfx, tfy, _ = triangle_inputs(s)
    fv, ffx, ffy, _ = facet_inputs(s)
    for dtype, rd in DTYPES.items():
        cases.append(("triangle_spectrum", dtype, f"{s.triangles} x {s.tri_samples}",
                      lambda v, a, b: wm.triangle_spectrum(v, a, b), cast(rd, tv, tfx, tfy), (0,), "vertices"))
        cases.append(("facet_spectrum", dtype, f"{s.facets} x {s.facet_grid}^2",
                      lambda v, a, b, c: wm.facet_spectrum(v, a, b, c), cast(rd, fv, ffx, ffy, LAM_FACET), (0, 3),
                      "vertices, lambda"))
    rng = np.random.default_rng(3)
    for name, dtype, size, fn, fargs, argnums, wrt in cases:
        weights = jnp.asarray(rng.uniform(0.5, 1.5, jax.eval_shape(fn, *fargs).shape), DTYPES[dtype])

        def loss(*a, fn=fn):
            out = fn(*a[:-1])
            return jnp.sum((out.real**2 + out.imag**2) * a[-1])

        full = tuple(fargs) + (weights,)
        with sampling_notes(report.note, f"{name} {dtype} gradient"):
            tf, tg = time_jit([(loss, full), (jax.grad(loss, argnums=argnums), full)], repeats, budget)
        table.add(f"`{name}`", dtype, size, wrt, fmt_time(tf), fmt_spread(tf), fmt_time(tg), fmt_spread(tg),
                  tf.repeats, bold(ratio(tg, tf), TARGET_GRAD))
        data.setdefault("rows", []).append((f"{name} {dtype}", "grad / forward", ratio(tg, tf), TARGET_GRAD))


def plot(data, path) -> None:
    """Horizontal bars of every ratio, one panel per kind, with the targets."""
    rows = data.get("rows", [])  # (label, kind, ratio, target)
    kinds = list(dict.fromkeys(k for _, k, _, _ in rows))
    if not kinds:
        return
    plt = pyplot()
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.2 * len(kinds), 0.32 * max(len(rows), 8) + 1.5))
    for ax, kind in zip(np.atleast_1d(axes), kinds):
        sel = [(label, r, target) for label, k, r, target in rows if k == kind and r is not None]
        y = np.arange(len(sel))
        ax.barh(y, [r for _, r, _ in sel], color=["C3" if t is not None and r > t else "C0" for _, r, t in sel])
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


def textbook_pair_sums(sel, lat):
    """The closed form's pair sums as first written: every pair's ``(W, W)`` block of products ``A_s(w1)
    conj(A_t(w2))`` scattered into its component slot, ``Δ``'s box at ``w1 - w2`` plus the anchors' offset (the
    pairs only in the finer level into a second half)."""
    n0, n1 = 2 * sel.half[0] + 1, 2 * sel.half[1] + 1
    shift = lat.anchor[sel.pair_s] - lat.anchor[sel.pair_t] - lat.anchor_of(lat.f_delta)[sel.pair_delta]
    w = np.asarray(sel.window)
    rel = (w[:, None, :] - w[None, :, :])[None] + shift[:, None, None, :]  # (Q, W, W, 2)
    slot = (rel[..., 0] + sel.half[0]) * n1 + rel[..., 1] + sel.half[1]
    index = (jnp.asarray(sel.pair_delta)[:, None, None] * (n0 * n1) + slot).astype(jnp.int32)
    index = index + jnp.asarray(np.where(sel.pair_coarse, 0, sel.components).astype(np.int32))[:, None, None]

    def sums(amp):
        prod = amp[sel.pair_s][:, :, None] * jnp.conj(amp[sel.pair_t])[:, None, :]
        return jnp.zeros(2 * sel.components, amp.dtype).at[index].add(prod)

    return sums


def pair_scenes():
    """(name, scene) of part 4: the default scene, and benchmarks/models.py's stacks under incoherent light."""
    import models  # benchmarks/models.py: its stacks
    return [("default scene (coherent)", wm.default_scene()),
            ("ITO film over green PenTile, incoherent", models.ito_stack("incoherent")),
            ("5 um metal mesh over white PenTile, incoherent", models.mesh_stack("incoherent")),
            ("periodic ITO over PenTile, incoherent", models.periodic_stack("incoherent"))]


def part_pairs(args, repeats, budget, report, data):
    from wavemoire.moire.spectrum import _pair_correlation, channel_amplitude, lattice

    report.section(
        "4. The closed form's pair sums vs the textbook scatter",
        "The closed-form moiré (`wavemoire/moire/spectrum.py`) sums, for every pair of front combinations (Q) and "
        "every pair of the last layer's partner orders (W x W), the product `A_s conj(A_t)` into a component slot. "
        "Textbook: the `(Q, W, W)` products scattered into the slots. Library (`_pair_correlation`): the same sums "
        "as a correlation over the last layer's orders on the box of order differences (R slots a difference), by "
        "discrete Fourier transforms: `Q x R` products, a sorted segment sum, one inverse FFT a difference. Inputs: "
        "the untilted lattice's amplitudes of the scene's first lit channel (incoherent scenes evaluate this once "
        "per emitter direction: 36-48 times an evaluation), traced; the gradient is `jax.grad` of `sum(|out|^2 W)`. "
        "Agreement: the largest difference over the largest sum.")
    table = report.table(["scene", "Q pairs", "W", "R", "wm (ms)", "textbook (ms)", "x", "wm/textbook",
                          "wm grad (ms)", "textbook grad (ms)", "grad wm/textbook", "difference"], "lrrrrrrrrrrr")
    rng = np.random.default_rng(4)
    for name, scene in pair_scenes():
        lat = lattice(scene)
        sel = lat.sel
        amp = channel_amplitude(scene, lat, lat.channels[0])[0]
        lib, tb = _pair_correlation(sel, lat), textbook_pair_sums(sel, lat)
        weights = jnp.asarray(rng.uniform(0.5, 1.5, 2 * sel.components))

        def loss(a, w, fn):
            out = fn(a)
            return jnp.sum((out.real**2 + out.imag**2) * w)

        with sampling_notes(report.note, name):
            (tl, tt), (ol, ot) = time_jit([(lib, (amp,)), (tb, (amp,))], repeats, budget, outputs=True)
            gl, gt = time_jit([(jax.grad(lambda a, w: loss(a, w, lib)), (amp, weights)),
                               (jax.grad(lambda a, w: loss(a, w, tb)), (amp, weights))], repeats, budget)
        r, rg = ratio(tl, tt), ratio(gl, gt)
        box = (2 * sel.half[0] + 1) * (2 * sel.half[1] + 1)
        table.add(name, len(sel.pair_s), len(sel.window), box, fmt_time(tl), fmt_time(tt), tl.repeats, f"{r:.2f}",
                  fmt_time(gl), fmt_time(gt), f"{rg:.2f}", fmt_e(np.max(np.abs(ol - ot)) / np.max(np.abs(ot))))
        data.setdefault("rows", []).append((f"pairs: {name}", "wm / textbook", r, None))
        data["rows"].append((f"pairs grad: {name}", "wm / textbook", rg, None))


PARTS = {"facets": part_facets, "propagation": part_propagation, "gradients": part_gradients, "pairs": part_pairs}


def main(argv=None) -> None:
    run_parts(__doc__, "speed", "Kernel cost against textbook forms: same-run ratios", PARTS, plot,
              "Every function is jitted with its physical inputs traced, compile excluded, one warm-up, then the "
              "functions of a group are timed in alternation; medians of up to 5 calls (3 with `--quick`, or "
              "`--repeats`; x = calls timed), fewer when a group would exceed 20 s (5 s with `--quick`, or "
              "`--budget`); spread = (max - min) / median. Only the ratios are meant to be compared: the machine is "
              "shared, so absolute times vary from run to run. The exact forms are in the sections below.",
              quick_help="small sizes (64 triangles x 1024 samples, 16 facets x 48^2, 60 faces x 64^2, N = 256 512, "
                         "gradients at N = 256) and 3 repeats", budget=(20.0, 5.0), argv=argv)


if __name__ == "__main__":
    sys.exit(main())
