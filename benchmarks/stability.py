"""Numerical stability: float32 gradients against float64 finite differences, and stiff or extreme cases against
independent references, in float32 and float64.

Table 1: the float32 gradients (reverse and forward mode) of the acceptance cases of ``tests/test_precision``
(imported: the cases and their gradient helpers have one home) against central differences of the float64 loss,
also with the carrier put back. Table 2: stiff and extreme cases against references computed here, never by the
kernel under test: grazing facets (a brute-force surface quadrature), singular lines of ``triangle_spectrum``
(mpmath), a DFT frequency on the evanescent edge (finiteness), long distances (the Gaussian beam's closed form),
extreme Fresnel numbers (Fresnel integrals), ``cdfr`` (float32 against float64). Each section of the results
(``stability.md``, ``stability.png``; ``benchmarks/results/local/`` unless ``--write-results``) gives its set-up.

Usage::

    .venv/bin/python benchmarks/stability.py [--quick] [--parts table1 carrier grazing singular edge distance
                                             fresnel-number cdfr] [--write-results]
"""

from __future__ import annotations

import contextlib
import functools
import math
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)  # float64 references; float32 rows get float32 / complex64 inputs

import jax.numpy as jnp  # noqa: E402
import mpmath  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402

import wavemoire as wm  # noqa: E402
from wavemoire._grid import fft_freqs  # noqa: E402  (2c: the frequencies exactly as the kernels form them)

from _bench import (  # noqa: E402  (benchmarks/ is on sys.path when run as a script; it puts tests/ there too)
    Report, error_text, fmt_e, helpers, pyplot, run_parts, sampling_notes, save_plot,
)

import test_precision as tp  # noqa: E402  (the acceptance cases and their gradient helpers: one home)

TOL = tp.TOL
LAM = tp.LAM
F32, F64 = np.float32, np.float64
DTYPES = {"float32": F32, "float64": F64}
COMPLEX = {F32: np.complex64, F64: np.complex128}
HEAD1 = ["case", "parameter", "reverse f32", "forward f32", "FD f64", "rel err reverse", "rel err forward",
         f"pass ({TOL:g})", "time (s)"]
HEAD2 = ["case", "dtype", "value error", "gradient error", "time (s)", "note"]
GRADS: dict[str, dict] = {}  # case name -> {parameter: (reverse f32, forward f32, FD f64, rel err rev, rel err fwd)}


def r32(x):
    """``x`` rounded to float32, returned as float64 (numpy), or a Python float for a scalar."""
    a = np.asarray(x, np.float64).astype(np.float32).astype(np.float64)
    return float(a) if a.ndim == 0 else a


def rel(a, b) -> float:
    return abs(a - b) / abs(b) if b != 0 else math.inf


def nonfinite(*arrays) -> tuple[int, int]:
    """(count of non-finite entries, total entries)."""
    arrays = [np.asarray(a) for a in arrays]
    return sum(int(np.sum(~np.isfinite(a))) for a in arrays), sum(a.size for a in arrays)


def since(t0) -> str:
    return f"{time.perf_counter() - t0:.1f}"


def verdict(*errs, words=("pass", "**FAIL**")) -> str:
    return words[0] if all(np.isfinite(e) and e <= TOL for e in errs) else words[1]


def table(report: Report, title: str, *intro: str, headers=HEAD2, align="llllrl"):
    report.section(title, *intro, level=3)
    return report.table(headers, align)


@contextlib.contextmanager
def row(t, label, dtype, gradient="-", refusals=()):
    """The work of one Table 2 row (yields its start time): an exception costs only this row and is its note; one
    of ``refusals`` (a kernel refusing the set-up) reads "refused"."""
    t0 = time.perf_counter()
    try:
        yield t0
    except refusals as exc:
        t.add(label, dtype, "refused", gradient, since(t0), f"refused: {error_text(exc)}")
    except Exception as exc:  # a broken row must not cost the rest
        t.add(label, dtype, "-", gradient, since(t0), f"**error**: {error_text(exc)}")


def errors(rev, fwd, fd) -> dict:
    return {k: (rev[k], fwd[k], d, rel(rev[k], d), rel(fwd[k], d)) for k, d in fd.items()}


def grad_errors(name, params, loss) -> dict:
    """:func:`errors` of the tests' float32 gradients against their float64 differences, cached by case name."""
    if name not in GRADS:
        GRADS[name] = errors(*tp.float32_gradients(params, loss), tp.float64_differences(params, loss))
    return GRADS[name]


def gradient_rows(report: Report, t, data: dict, name: str, carrier: bool, compute) -> None:
    """Table 1's rows of one case, one per parameter (the case's wall time on the first), from ``compute()``, its
    :func:`errors`; an exception costs only this case."""
    label = f"{name} with the carrier (not the default)" if carrier else name
    t0 = time.perf_counter()
    try:
        with sampling_notes(report.note, f"Table 1{'b' if carrier else ''} {label}"):
            errs = compute()
    except Exception as exc:  # a broken case must not cost the rest
        t.add(label, "-", "-", "-", "-", "-", "-", f"**error**: {error_text(exc)}", since(t0))
        return
    dt = since(t0)
    for j, (k, (r, f, d, er, ef)) in enumerate(errs.items()):
        ok = verdict(er, ef, words=("yes", "no") if carrier else ("pass", "**FAIL**"))
        t.add(label, k, f"{r:.8g}", f"{f:.8g}", f"{d:.8g}", fmt_e(er), fmt_e(ef), ok, dt if j == 0 else "")
        data.setdefault("t1", []).append((f"{name}{'+carrier' if carrier else ''}:{k}", er, ef, carrier))


def part_table1(report: Report, quick: bool, data: dict) -> None:
    names = [k for k in tp.CASES if k in tp.DEFAULT] if quick else list(tp.CASES)
    report.section(
        "Table 1: float32 gradients vs float64 central differences",
        f"Every case of `tests/test_precision.CASES`{' in its default (not slow) set, --quick' if quick else ''} "
        f"({len(names)} of {len(tp.CASES)}; the loss `sum w |out|^2` of each kernel an optimiser leans on, 1 cm to "
        "10 m): the float32 directional derivative of its loss along each parameter (reverse mode `jax.grad`, "
        "forward mode `jax.jvp`; the tests' `float32_gradients`), the fourth-order central difference of the "
        "float64 loss (`float64_differences`, step 1e-4 relative), their relative errors and the verdict against "
        f"the acceptance {TOL:g} (the test `test_float32_gradients_match_float64_differences`). Time: the case's "
        "wall time, compilation included.")
    t = table(report, "Table 1a: the acceptance cases (default: no carrier)", headers=HEAD1, align="llrrrrrlr")
    for i, name in enumerate(names):
        report.flush(progress=f"Table 1: case {i + 1} of {len(names)} ({name})")
        gradient_rows(report, t, data, name, False, functools.partial(grad_errors, name, *tp.CASES[name]))


def carrier_errors(kernel: str, z: float) -> dict:
    """The float32 gradients of the case with the carrier against the float64 differences of the default case."""
    fd = {k: e[2] for k, e in grad_errors(f"{kernel}-{z}m", *tp.CASES[f"{kernel}-{z}m"]).items()}
    if kernel == "asm":
        case = tp.transfer_case(functools.partial(wm.asm, carrier=True), z)
    else:
        case = tp.sft_case(z, carrier=True)
    return errors(*tp.float32_gradients(*case), fd)


def part_carrier(report: Report, quick: bool, data: dict) -> None:
    t = table(report, "Table 1b: with the carrier (not the default)",
              "The same float32 gradients with `carrier=True` (`transfer_case(partial(wm.asm, carrier=True), z)`, "
              "`sft_case(z, carrier=True)`), i.e. with the plane-wave carrier exp(i2pi z/lambda) that the kernels "
              "now leave out (docs/precision.md section 1), against the float64 central difference of the default "
              "case (the intensity, hence the loss, is the same in exact arithmetic). This is what float32 "
              "gradients looked like before the fix; it is not what the library does by default.",
              headers=HEAD1[:4] + ["FD f64 (no carrier)"] + HEAD1[5:7] + [f"within {TOL:g}", "time (s)"],
              align="llrrrrrlr")
    for z in (0.01, 2.0):
        for kernel in ("asm", "fresnel"):
            report.flush(progress=f"Table 1b: {kernel}-{z}m with the carrier (not the default)")
            gradient_rows(report, t, data, f"{kernel}-{z}m", True, functools.partial(carrier_errors, kernel, z))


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


def facet_richardson(v, fx, fy, lam, ms):
    """:func:`facet_reference` at m and 2m sub-divisions Richardson extrapolated (order 6), and the finer rule's
    error estimate (relative to the largest value)."""
    i1, i2 = (facet_reference(v, fx, fy, lam, m) for m in ms)
    ref = i2 + (i2 - i1) / 63
    return ref, float(np.max(np.abs(i2 - i1)) / 63 / np.max(np.abs(ref)))


def facet_samples(quick: bool) -> dict:
    """``{"interior" | "edge" | "beyond": (fx, fy)}`` at |lambda f| = r along the directions phi."""
    phis = (-90, 0, 90) if quick else (-90, -60, 0, 30, 90, 200)
    radii = {"interior": (0.0, 0.25, 0.5, 0.75, 0.9, 0.99), "edge": (0.999, 0.9999, 1 - 1e-5, 1 - 1e-6),
             "beyond": (1.0, 1.0001)}
    out = {}
    for group, rs in radii.items():
        pts = [(r, math.radians(phi)) for phi in phis for r in rs if r != 0 or phi == phis[0]]
        fx, fy = (np.array([r * trig(phi) / LAM for r, phi in pts]) for trig in (math.cos, math.sin))
        out[group] = (r32(fx), r32(fy))  # float32-representable: both dtypes see these
    return out


def part_grazing(report: Report, quick: bool, data: dict) -> None:
    tilts = (85.0, 89.9) if quick else (80.0, 85.0, 89.0, 89.9)
    ms = (64, 128) if quick else (128, 256)
    t = table(report, "Table 2a: grazing facets (`facet_spectrum`)",
              f"`tilted_facet({FACET_SIZE * 1e6:g} um, depth 0, theta)` (tilted about x), lambda = {LAM * 1e9:g} "
              f"nm, lit along +z, frequencies along {3 if quick else 6} directions. Frequencies, vertices and "
              "wavelength are float32-representable (rounded once), so one reference serves both dtypes: (n.k/w) "
              f"int_T exp(-i2pi (k - z/lambda).r) dS by `helpers.triangle_quadrature` with m = {ms[0]} and {ms[1]} "
              "sub-divisions per edge, Richardson extrapolated (order 6). Value error = max |H - R| / max |R| over "
              "the set. 'interior': |lambda f| <= 0.99; 'edge': 0.999 <= |lambda f| <= 1 - 1e-6. Gradient error: of "
              "sum w |H/size^2|^2 (interior), as in Table 1; the reverse-mode Jacobian's finiteness also covers "
              "|lambda f| = 1 and 1.0001 (H must be finite there; beyond the edge exactly 0). Near the edge float32 "
              "is limited by conditioning, not by the kernel: w = sqrt(1 - s)/lambda with s = (lambda f)^2 rounded "
              "to ~6e-8 has relative error ~6e-8 / (2 (1 - s)) (the note).")
    groups = facet_samples(quick)
    fxb, fyb = groups["beyond"]
    fxi, fyi = groups["interior"]
    wi = tp.weights(fxi.shape, seed=5)
    lam = r32(LAM)

    def loss(p, rd):
        h = wm.facet_spectrum(p["vertices"], jnp.asarray(fxi, rd), jnp.asarray(fyi, rd), p["wavelength"])
        return jnp.sum(jnp.asarray(wi, rd) * jnp.abs(h / FACET_SIZE**2) ** 2)

    def re_im(v, lam, fx, fy):
        h = wm.facet_spectrum(v, fx, fy, lam)
        return jnp.concatenate([jnp.real(h), jnp.imag(h)])

    value = jax.jit(wm.facet_spectrum)
    jac = jax.jit(jax.jacrev(re_im, argnums=(0, 1)))
    for theta in tilts:
        v = r32(tp.tilted_facet(FACET_SIZE, 0.0, math.radians(theta)))
        report.flush(progress=f"Table 2a: theta = {theta:g} deg")
        t0 = time.perf_counter()
        try:
            refs = {g: facet_richardson(v, *groups[g], lam, ms) for g in ("interior", "edge")}
        except Exception as exc:
            t.add(f"theta = {theta:g} deg", "-", "-", "-", since(t0), f"**error** (reference): {error_text(exc)}")
            continue
        t_ref = time.perf_counter() - t0
        try:
            with sampling_notes(report.note, f"2a theta={theta:g}"):
                ge = grad_errors(f"grazing-{theta:g}", {"vertices": v, "wavelength": lam}, loss)
            gtxt = ", ".join(f"{k}: rev {fmt_e(e[3])} / fwd {fmt_e(e[4])}" for k, e in ge.items())
        except Exception as exc:
            gtxt = f"error: {error_text(exc, 120)}"
        for name, rd in DTYPES.items():
            t1 = time.perf_counter()  # the edge row's time includes the interior row's
            for g in ("interior", "edge"):
                fx, fy = groups[g]
                R, ref_err = refs[g]
                with row(t, f"theta = {theta:g} deg, {g}", name):
                    vr, lr = jnp.asarray(v, rd), jnp.asarray(lam, rd)
                    h = np.asarray(value(vr, jnp.asarray(fx, rd), jnp.asarray(fy, rd), lr))
                    hb = np.asarray(value(vr, jnp.asarray(fxb, rd), jnp.asarray(fyb, rd), lr))
                    bad, tot = nonfinite(*jac(vr, lr, jnp.asarray(np.concatenate([fx, fxb]), rd),
                                              jnp.asarray(np.concatenate([fy, fyb]), rd)))
                    big = np.abs(R) > 1e-3 * np.max(np.abs(R))
                    per = fmt_e(float(np.max(np.abs(h - R)[big] / np.abs(R[big]))))
                    fin = f"finite: {'yes' if bad == 0 else 'no'} ({bad} of {tot} Jacobian entries non-finite)"
                    if g == "interior":
                        gradient = (gtxt + "; " if rd == F32 else "") + fin
                        note = (f"per-sample rel. err (|R| > 1e-3 max) {per}; quadrature error ~{fmt_e(ref_err)} "
                                "(finer rule, before extrapolation)")
                    else:
                        s = (lam * fx) ** 2 + (lam * fy) ** 2
                        cond = float(np.max(np.finfo(rd).eps * s / (2 * np.maximum(1 - s, 1e-300))))
                        gradient = fin + " (edge and |lambda f| = 1, 1.0001)"
                        note = (f"per-sample rel. err {per}; conditioning of w: eps s / (2(1 - s)) up to "
                                f"{fmt_e(cond)}; quadrature error ~{fmt_e(ref_err)}; at |lambda f| = 1, 1.0001: "
                                f"max |H| / max |R| = {fmt_e(float(np.max(np.abs(hb)) / np.max(np.abs(R))))}")
                    dt = time.perf_counter() - t1 + (t_ref if (rd == F32 and g == "interior") else 0)
                    t.add(f"theta = {theta:g} deg, {g}", name, fmt_e(float(np.max(np.abs(h - R)) / np.max(np.abs(R)))),
                          gradient, f"{dt:.1f}", f"{len(fx)} samples; {note}; values non-finite: {nonfinite(h, hb)[0]}")


TRIANGLES = {
    "generic": np.array([[-2.1e-6, -1.3e-6], [7.9e-6, 0.4e-6], [1.2e-6, 6.1e-6]]),
    "x-axis edge": np.array([[0.0, 0.0], [10e-6, 0.0], [3e-6, 7e-6]]),
}
OFFSETS = (0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-3)
RHOS = (2e4, 2e5, 8e5)  # |f| (cycles/m)


def mp_reference(v, fx, fy):
    """(value at 50 digits, |value(50) - value(80)| relative, vertex derivative (3, 2) complex at 80 digits) of
    ``helpers.triangle_spectrum_mp``."""
    G = helpers.triangle_spectrum_mp
    with mpmath.workdps(50):
        g50 = G(v, fx, fy)
    with mpmath.workdps(80):
        g80 = G(v, fx, fy)
        vm = [[mpmath.mpf(float(c)) for c in row] for row in v]
        h = mpmath.mpf(10) ** -25 * mpmath.mpf(float(np.max(np.abs(v))))
        d = np.zeros((3, 2), np.complex128)
        for k, c in np.ndindex(3, 2):
            vp, vn = [row[:] for row in vm], [row[:] for row in vm]
            vp[k][c] += h
            vn[k][c] -= h
            d[k, c] = complex((G(vp, fx, fy) - G(vn, fx, fy)) / (2 * h))
        diff = abs(g50 - g80)
    return complex(g50), float(diff / abs(g80)) if g80 != 0 else float(diff), d


def textbook_quotient(v, fx, fy, rd):
    """The symmetric quotient ``2|T| sum_i e^{a_i} / prod_{j != i} (a_i - a_j)`` in numpy at dtype ``rd``."""
    v = np.asarray(v, rd)
    e1, e2 = v[1] - v[0], v[2] - v[0]
    area2 = np.abs(e1[0] * e2[1] - e1[1] * e2[0])
    a = (-2j * np.pi * (rd(fx) * v[:, 0] + rd(fy) * v[:, 1])).astype(COMPLEX[rd])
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
                    pts.append(("exactly on a line" if off == 0 else f"{off:g} off a line", v, f[0], f[1]))
        pts.append(("f = 0", v, 0.0, 0.0))
    return pts


def part_singular(report: Report, quick: bool, data: dict) -> None:
    t = table(report, "Table 2b: singular frequencies (`triangle_spectrum`)",
              "Points exactly on and off (relative, along the edge) each singular line f.(P_i - P_j) = 0 of two "
              "triangles (a generic one and one with an edge on the x axis: fx = 0 exactly), |f| = "
              f"{', '.join(f'{r:g}' for r in RHOS)} cycles/m, and f = 0; reference: the reference-triangle closed "
              "form G(f) = |det A| e^{-i2pi f.a} F(A^T f), F(p, q) = (E(p) - E(p + q)) / (i2pi q), E(g) = int_0^1 "
              "e^{-i2pi g x} dx, in mpmath (50 digits; its vertex derivative by an 80-digit central difference). "
              "Value error: max |G - R| / |R|; gradient error: max ||dG - dR|| / ||dR|| over the 6 vertex "
              "coordinates, for `jax.grad` (Re and Im) and `jax.jacfwd`. In float32, offsets below ~1e-7 do not "
              "survive the rounding of the frequencies (the reference follows). The note gives the textbook "
              "quotient 2|T| sum_i e^{a_i} / prod (a_i - a_j) at the same points, for contrast.")
    pts = singular_points()
    if quick:
        pts = [p for p in pts if p[0] in ("exactly on a line", "1e-15 off a line", "1e-09 off a line",
                                          "0.001 off a line", "f = 0")]
    G = wm.triangle_spectrum

    def rev_one(v, a, b):
        return jax.grad(lambda v: jnp.real(G(v, a, b)))(v) + 1j * jax.grad(lambda v: jnp.imag(G(v, a, b)))(v)

    calls = [jax.jit(jax.vmap(f)) for f in (G, rev_one, jax.jacfwd(G))]
    labels = list(dict.fromkeys(p[0] for p in pts))
    for name, rd in DTYPES.items():
        report.flush(progress=f"Table 2b: {name}")
        with row(t, "all points", name) as t0:
            V = np.stack([np.asarray(p[1], rd) for p in pts])
            FX = np.array([p[2] for p in pts], rd)
            FY = np.array([p[3] for p in pts], rd)
            with sampling_notes(report.note, f"2b {name}"):
                g, gr, gf = (np.asarray(c(jnp.asarray(V), jnp.asarray(FX), jnp.asarray(FY))) for c in calls)
            t_jax = time.perf_counter() - t0
            refs = [mp_reference(V[i].astype(F64), float(FX[i]), float(FY[i])) for i in range(len(pts))]
            t_all = time.perf_counter() - t0
            for label in labels:
                idx = [i for i, p in enumerate(pts) if p[0] == label]
                ve = max(rel(g[i], refs[i][0]) for i in idx)
                re_, fe = (max(np.linalg.norm(d[i] - refs[i][2]) / np.linalg.norm(refs[i][2]) for i in idx)
                           for d in (gr, gf))
                tb = [rel(textbook_quotient(V[i], FX[i], FY[i], rd), refs[i][0]) for i in idx]
                tb_fin = [x for x in tb if np.isfinite(x)]
                tb_txt = fmt_e(max(tb_fin)) if tb_fin else "-"
                if len(tb_fin) < len(tb):
                    tb_txt += f", non-finite at {len(tb) - len(tb_fin)} of {len(tb)} points"
                t.add(label, name, fmt_e(ve), f"grad {fmt_e(re_)} / jacfwd {fmt_e(fe)}",
                      f"{t_all:.1f} (all {name} rows)" if label == labels[0] else "",
                      f"{len(idx)} points; textbook quotient ({name}): max rel err {tb_txt}; mpmath 50 vs 80 "
                      f"digits {fmt_e(max(refs[i][1] for i in idx))}; non-finite outputs: "
                      f"{nonfinite(g[idx], gr[idx], gf[idx])[0]}")
                data.setdefault("t2b", []).append((label, name, ve, max(re_, fe)))
            report.note(f"2b {name}: jax (compile included) {t_jax:.1f} s, mpmath references {t_all - t_jax:.1f} s.")


def part_edge(report: Report, quick: bool, data: dict) -> None:
    n, dx = 32, 0.2e-6
    lam = n * dx / 12  # frequency index 12 of 32 (24 of the padded 64) sits on 1/lambda
    z = 2e-6
    t = table(report, "Table 2c: a DFT frequency exactly on the evanescent edge (`asm`)",
              f"{n} x {n} samples at {dx * 1e6:g} um, lambda = {n}dx/12 = {lam * 1e9:.4g} nm (the DFT frequency "
              f"12/(N dx), 24/(2N dx) on the padded grid, is 1/lambda, as in tests/test_gradients.py), z = "
              f"{z * 1e6:g} um; a Gaussian-enveloped random complex field. Gradient of `sum w |out|^2 + Re sum "
              "conj(t) out` w.r.t. the field, lambda and z (reverse mode). No reference: finiteness and the largest "
              "|gradient|. Where a dtype rounds the edge sample's (lambda f)^2 to just below 1 (the note), that "
              "sample propagates and dw/dlambda ~ 1/w makes |dL/dlambda| much larger than where it is exactly "
              "evanescent: each is the derivative of its own rounded problem; the loss itself is not "
              "differentiable at the edge.")
    rng = np.random.default_rng(0)
    x = helpers.centred(n, dx)
    env = np.exp(-(x[None, :] ** 2 + x[:, None] ** 2) / (n * dx / 5) ** 2)
    u0 = env * (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)))
    w = rng.uniform(size=(n, n))
    tt = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    variants = {"bandlimit on": {}, "bandlimit off": {"bandlimit": False}, "periodic": {"periodic": True}}
    for vname, kw in variants.items():
        for name, rd in DTYPES.items():
            with row(t, vname, name) as t0:
                cd = COMPLEX[rd]
                # (lambda f)^2 as the kernel forms it: fft_freqs(m, dx)^2 lambda^2, in the row's dtype
                f = fft_freqs(n if kw.get("periodic") else 2 * n, jnp.asarray(dx, rd))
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
                gu_max = float(np.max(np.abs(np.asarray(gu))))
                t.add(vname, name, f"finite: {'yes' if np.isfinite(val) else 'no'}",
                      f"finite: {'yes' if bad == 0 else 'no'} ({bad} of {tot} non-finite); max |grad| "
                      f"{max(gu_max, abs(float(gl)), abs(float(gz))):.3g}", since(t0),
                      f"|dL/dlambda| {abs(float(gl)):.3g}, |dL/dz| {abs(float(gz)):.3g}, max |dL/du| {gu_max:.3g}; "
                      f"the sample nearest the edge, as the kernel forms (lambda f)^2 in {name}: |1 - (lambda f)^2| "
                      f"= {closest:.2g} ({side})")


def gaussian_beam(x, y, w0, lam, z):
    """Paraxial Gaussian beam with Gouy phase, no carrier: ``exp(-r^2/(w0^2 (1 + iz/zR))) / (1 + iz/zR)``."""
    zr = math.pi * w0**2 / lam
    qf = 1 + 1j * z / zr
    return np.exp(-(x[None, :] ** 2 + y[:, None] ** 2) / (w0**2 * qf)) / qf


def distance_gradient(report: Report, kernel: str, z: float) -> str:
    """2d's gradient column: the worst error of Table 1's case at this distance (at 100 m built here)."""
    name = f"{kernel}-{z}m"
    try:
        if name in GRADS:
            errs = GRADS[name]
        elif z == 100.0:
            with sampling_notes(report.note, f"2d {name} gradient"):
                errs = grad_errors(name, *(tp.transfer_case(wm.asm, z) if kernel == "asm" else tp.sft_case(z)))
        else:
            return "in Table 1 (not run here)" if name in tp.CASES else "-"
    except Exception as exc:
        return f"error: {error_text(exc, 120)}"
    worst = max(max(e[3], e[4]) for e in errs.values())
    return f"{fmt_e(worst)} ({verdict(worst)})"


def propagate(kernel: str, u, dx, lam, z, rd):
    """``kernel``'s output at real dtype ``rd`` (numpy) and its sample positions."""
    n = u.shape[0]
    uc = jnp.asarray(u, COMPLEX[rd])
    if kernel == "fresnel":
        return np.asarray(wm.fresnel(uc, rd(dx), rd(lam), rd(z))[0]), helpers.centred(n, lam * z / (n * dx))
    return np.asarray(getattr(wm, kernel)(uc, rd(dx), rd(lam), rd(z))), helpers.centred(n, dx)


def part_distance(report: Report, quick: bool, data: dict) -> None:
    n = 128 if quick else 256
    t = table(report, "Table 2d: long distances (`asm`, `fresnel`, Gaussian beam)",
              f"{n} x {n} samples, lambda = {LAM * 1e9:g} nm, w0 = sqrt(lambda z / pi); asm on a window of 16 w0, "
              "fresnel at dx = sqrt(lambda z / N): the same problem at every distance. Parameters rounded to "
              "float32 for both dtypes, the reference (paraxial closed form with Gouy phase, no carrier: "
              "exp(-r^2 / (w0^2 (1 + i z/zR))) / (1 + i z/zR)) at the rounded values. Value error: intensity "
              "relative L2 / field relative L2 after removing the best global phase; the note gives that phase "
              "(rad; asm, non-paraxial, differs by ~lambda/(4pi z)). Gradient error: max over the parameters of "
              "the float32 (reverse, forward) vs float64-difference error of the same kernel's acceptance case at "
              "this distance (Table 1; at 100 m built here by `test_precision.transfer_case` / `sft_case`).")
    for kernel in ("asm", "fresnel"):
        for z in (0.01, 2.0, 100.0) if quick else (0.01, 0.3, 2.0, 10.0, 100.0):
            w0 = math.sqrt(LAM * z / math.pi)
            dx = r32(16 * w0 / n if kernel == "asm" else math.sqrt(LAM * z / n))
            lam, zz = r32(LAM), r32(z)
            x = helpers.centred(n, dx)
            u0 = np.exp(-(x[None, :] ** 2 + x[:, None] ** 2) / w0**2)
            gtxt = distance_gradient(report, kernel, z)
            for name, rd in DTYPES.items():
                gradient = gtxt if rd == F32 else ""
                with row(t, f"{kernel}, z = {z:g} m", name, gradient) as t0:
                    with sampling_notes(report.note, f"2d {kernel} z={z:g} {name}"):
                        out, xo = propagate(kernel, u0, dx, lam, zz, rd)
                    ref = gaussian_beam(xo, xo, w0, lam, zz)
                    ie = helpers.rel_l2(np.abs(out) ** 2, np.abs(ref) ** 2)
                    fe = helpers.rel_l2(helpers.remove_global_phase(out, ref), ref)
                    phase = float(np.angle(np.vdot(out.ravel(), ref.ravel())))
                    t.add(f"{kernel}, z = {z:g} m", name, f"{fmt_e(ie)} / {fmt_e(fe)}", gradient, since(t0),
                          f"global phase {phase:+.2e} rad; z/lambda = {zz / lam:.3g}; non-finite: {nonfinite(out)[0]}")
                    data.setdefault("t2d", []).append((kernel, name, z, ie))


def part_fresnel_number(report: Report, quick: bool, data: dict) -> None:
    n = 256 if quick else 512
    a = 1e-3  # the aperture's side (m)
    t = table(report, "Table 2e: extreme Fresnel numbers (square aperture)",
              f"Side a = {a * 1e3:g} mm (`rect_aperture`), lambda = {LAM * 1e9:g} nm, {n} x {n} samples, N_F = "
              "a^2/(lambda z); `fresnel_transfer` and `asm` on a window of 2a, `fresnel` on a window chosen so that "
              "its output window is about 4 (a + 2 lambda z/a) (at least 1.25 a). Reference: the product of two 1D "
              "Fresnel-integral solutions (scipy), on the kernel's output grid. Value error: intensity relative "
              "L2. A refusal's message is the note. The errors are discretisation (equal in both dtypes): the band "
              "limit of the 2a window at N_F = 1, the pitch (hard edge) at large N_F (for asm also the paraxial "
              "reference).")
    for nf in (1e-2, 1.0, 1e2, 1e4):
        z = a * a / (LAM * nf)
        for kernel in ("fresnel_transfer", "asm", "fresnel"):
            if kernel == "fresnel":
                window = max(1.25 * a, n * LAM * z / (4 * (a + 2 * LAM * z / a)))
            else:
                window = 2 * a
            dx = window / n
            label = f"N_F = {nf:g} (z = {z:.3g} m), {kernel}"
            for name, rd in DTYPES.items():
                with row(t, label, name, refusals=ValueError) as t0:
                    aperture = np.asarray(wm.rect_aperture((n, n), dx, a))
                    with sampling_notes(report.note, f"2e {label} {name}"):
                        out, xo = propagate(kernel, aperture, dx, LAM, z, rd)
                    u1 = helpers.fresnel_rect_1d(xo, a, LAM, z)
                    ie = helpers.rel_l2(np.abs(out) ** 2, np.abs(u1[:, None] * u1[None, :]) ** 2)
                    band = ""
                    if kernel != "fresnel":  # the band limit (docs/sampling.md), as a fraction of Nyquist 1/(2dx)
                        du = 1 / (2 * n * dx)
                        ulim = (1 / (LAM * math.sqrt((2 * du * z) ** 2 + 1)) if kernel == "asm"
                                else 1 / (2 * du * LAM * z))
                        band = f"; band limit |u| < {min(ulim * 2 * dx, 1):.3g} of Nyquist ({ulim / du:.3g} du)"
                    t.add(label, name, fmt_e(ie), "-", since(t0), f"dx = a/{a / dx:.3g}, output pitch = "
                          f"a/{a / (xo[1] - xo[0]):.3g}{band}; non-finite: {nonfinite(out)[0]}")


def part_cdfr(report: Report, quick: bool, data: dict) -> None:
    t = table(report, "Table 2f: `cdfr` in float32 vs float64",
              "`test_precision.eye_case(L)` (128 x 128, 3 mm pupil, focused at 1.15 L). Value error: retinal "
              "intensity relative L2, float32 against float64 (the same case, parameters cast; the output recorded "
              "by a stand-in for `wm.cdfr`). Gradient error: the float32 derivative of the case's loss w.r.t. the "
              "distance, reverse / forward, vs the float64 central difference.")
    for L in (0.3, 10.0) if quick else (0.3, 2.0, 10.0):
        name = f"cdfr-{L}m"
        captured = {}

        def spy(*args, **kw):
            captured["out"] = wm.cdfr(*args, **kw)
            return captured["out"]

        with row(t, f"cdfr, L = {L:g} m", "float32") as t0:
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
            t.add(f"cdfr, L = {L:g} m", "float32", fmt_e(ie), f"{fmt_e(er)} / {fmt_e(ef)} ({verdict(er, ef)})",
                  since(t0), f"d loss/d distance: f32 rev {r:.8g}, fwd {f:.8g}, f64 FD {d:.8g}; finite: "
                  f"{'yes' if all(np.isfinite([r, f])) else 'no'}; other parameters (worst of rev/fwd): {others}; "
                  f"dtypes of outputs {outs['float32'].dtype}/{outs['float64'].dtype}")


def plot(data: dict, path) -> None:
    plt = pyplot()
    rows = data.get("t1", [])
    fig, axes = plt.subplots(1, 3, figsize=(17, max(5.5, 0.11 * len(rows) + 1.5)))
    ax = axes[0]
    if rows:
        y = np.arange(len(rows))
        colours = ["C3" if r[3] else "C0" for r in rows]
        ax.scatter([max(r[1], 1e-17) for r in rows], y, c=colours, marker="o", s=12, label="reverse")
        ax.scatter([max(r[2], 1e-17) for r in rows], y, c=colours, marker="x", s=12, label="forward")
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
            pts = sorted((z, ie) for k, d, z, ie in data.get("t2d", []) if k == kernel and d == dn)
            if pts:
                ax.plot([p[0] for p in pts], [max(p[1], 1e-17) for p in pts], ls, marker=mk, label=f"{kernel} {dn}")
    ax.set_xscale("log")
    ax.set_xlabel("z (m)")
    ax.set_ylabel("intensity relative L2 vs closed form")
    ax.set_title("Table 2d: Gaussian beam at long distances", fontsize=9)
    ax = axes[2]
    labels = list(dict.fromkeys(r[0] for r in data.get("t2b", [])))
    for dn, mk, colour in (("float32", "o", "C0"), ("float64", "s", "C1")):
        vals = {r[0]: r for r in data.get("t2b", []) if r[1] == dn}
        xs = [i for i, lab in enumerate(labels) if lab in vals]
        ax.plot(xs, [max(vals[labels[i]][2], 1e-17) for i in xs], mk + "-", color=colour, label=f"value {dn}")
        ax.plot(xs, [max(vals[labels[i]][3], 1e-17) for i in xs], mk + "--", color=colour, mfc="none",
                label=f"gradient {dn}")
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("max relative error vs mpmath")
    ax.set_title("Table 2b: triangle_spectrum near its singular lines", fontsize=9)
    for ax in axes[1:]:
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"wavemoire numerical stability, JAX {jax.default_backend()}")
    fig.tight_layout()
    save_plot(fig, path, dpi=120)


PARTS = {"table1": part_table1, "carrier": part_carrier, "grazing": part_grazing, "singular": part_singular,
         "edge": part_edge, "distance": part_distance, "fresnel-number": part_fresnel_number, "cdfr": part_cdfr}


NOTE = ("float32 gradients of the acceptance cases against float64 central differences (Table 1), and stiff or "
        "extreme cases against references computed in the script with numpy, scipy and mpmath (Table 2); each "
        "section gives its set-up. Errors are relative unless said otherwise; times are wall times including "
        "compilation, on a shared machine: a rough guide only.")
TABLE2 = ("Each row: case, dtype, value error against the reference (never the kernel under test), gradient error "
          "(or finiteness where there is no reference), wall time, note. For float32 rows the inputs are rounded to "
          "float32 first and the reference is evaluated at the rounded inputs, so that the error is the kernel's "
          "arithmetic, not the rounding of its inputs; where the float64 row uses the same rounded inputs the "
          "section says so.")


def part(name):
    """``PARTS[name]`` as a part of ``run_parts``; Table 2's heading comes before its first part."""
    def run(args, repeats, budget, report, data):
        if name not in ("table1", "carrier") and "table2" not in data:
            data["table2"] = True
            report.section("Table 2: stiff and extreme cases", TABLE2)
        PARTS[name](report, args.quick, data)

    return run


def main(argv=None) -> None:
    run_parts(__doc__, "stability", "Numerical stability: float32 gradients and stiff cases",
              {name: part(name) for name in PARTS}, plot, NOTE,
              quick_help="fewer cases: Table 1 on test_precision's default set, fewer tilts, offsets, distances, "
              "smaller grids", budget=None, repeats=False,
              machine=[f"scipy {scipy.__version__}", f"mpmath {mpmath.__version__}"], redraw=True, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
