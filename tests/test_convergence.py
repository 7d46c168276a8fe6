"""Converged closed-form moiré by default (issue 15): the harmonics kept are chosen by what reaches the eye, and
each result carries an estimated truncation error.

The reference is a brute force written here in plain numpy: every harmonic of both layers up to a hard band of
``10 f_c`` (the layers' exact coefficients: rectangle and line sinc products, and the thin film's characteristic
matrix), every order combination inside the pupil (its soft edge ``erfc((r² - R²)/(2√2 R s))/2`` at the pupil plane, the
eye's ``pupil_edge``, or the spread of the pupil pixel ``λL/W`` of a finite patch where wider, as docs/eye.md models it), the intensity's components as the autocorrelation over all pairs of combinations, grouped by the order
difference, weighed by Barten's 2003 CSF (colour-science's formula is checked against it elsewhere).

The eyes here have a sharp pupil (``pupil_edge=0``: the library then spreads the edge over the pupil pixel of the
window only). The default soft edge passes harmonics to about 1.5 f_c, whose pairs converge in the brute force's
band only past 16 f_c (7.342 at 10 f_c, 7.390 at 16 f_c against the library's 7.396 at rtol 1e-3): more pairs than
the brute force can hold in memory here. The closed form with the soft edge is checked against the rendered retina
(tests/test_visibility.py), which carries the same pupil on its grid."""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.special import erfc

import wavemoire as wm

L, GAP, D, LAM, EYE = 0.3, 0.5e-3, 3e-3, 532e-9, 0.0167
FC = D / (2 * LAM * L)


def _film(lam=LAM, t=50e-9, n=1.9, sub=1.5, cov=1.5):
    """Amplitude transmission of a film between two media (characteristic matrix, fields ``e^{i(kz - ωt)}``)
    relative to the bare region (the cover medium over the same thickness, then the same interface), and the bare
    region's own (1)."""
    d = 2 * np.pi * n * t / lam
    m = np.array([[np.cos(d), -1j * np.sin(d) / n], [-1j * n * np.sin(d), np.cos(d)]])
    film = 2 * cov / (cov * m[0, 0] + cov * sub * m[0, 1] + m[1, 0] + sub * m[1, 1])
    bare = 2 * cov / (cov + sub) * np.exp(2j * np.pi * cov * t / lam)
    return film / bare, 1.0


def _rect_series(pitch, size, angle, band, scale=1.0):
    """Orders, front-plane frequencies and coefficients of centred rectangles ``size`` on a rectangular lattice
    ``pitch`` rotated by ``angle``, seen scaled by ``scale``, up to ``band`` (front plane)."""
    px, py = pitch
    m1 = np.arange(-int(band * px / scale) - 2, int(band * px / scale) + 3)
    m2 = np.arange(-int(band * py / scale) - 2, int(band * py / scale) + 3)
    a, b = np.meshgrid(m1, m2, indexing="ij")
    a, b = a.ravel(), b.ravel()
    c = (size[0] / px) * np.sinc(a * size[0] / px) * (size[1] / py) * np.sinc(b * size[1] / py)
    local = np.stack([a / px, b / py], axis=-1)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    g = local @ rot.T / scale
    keep = np.hypot(g[:, 0], g[:, 1]) <= band
    return np.stack([a, b], axis=-1)[keep], g[keep], c[keep].astype(complex)


def _diamond_series(pitch, gap, band):
    """The ITO diamond mesh: rhombi (diagonals px, py, edges moved gap/2 inwards) on the centred lattice
    (px/2, ±py/2); coefficients by a fine numerical quadrature of the cell (independent of the triangle spectra)."""
    px, py = pitch
    shrink = 1 - (gap / 2) * np.sqrt((2 / px) ** 2 + (2 / py) ** 2)
    hx, hy = px / 2 * shrink, py / 2 * shrink
    a = np.array([[px / 2, px / 2], [py / 2, -py / 2]])  # columns
    b = np.linalg.inv(a).T
    n = int(band * np.hypot(px, py)) + 3
    i, j = np.meshgrid(np.arange(-n, n + 1), np.arange(-n, n + 1), indexing="ij")
    orders = np.stack([i.ravel(), j.ravel()], axis=-1)
    g = orders @ b.T
    keep = np.hypot(g[:, 0], g[:, 1]) <= band
    orders, g = orders[keep], g[keep]
    # The rhombus |x|/hx + |y|/hy <= 1: ∫ e^{-i2π(ux+vy)} = product form in the rotated coordinates s = x/hx + y/hy,
    # t = x/hx - y/hy (|s|, |t| <= 1, Jacobian hx hy / 2).
    u, v = g[:, 0] * hx, g[:, 1] * hy
    fs, ft = (u + v) / 2, (u - v) / 2
    c = (hx * hy / 2) * 4 * np.sinc(2 * fs) * np.sinc(2 * ft) / abs(np.linalg.det(a))
    return orders, g, c.astype(complex)


def _lines_series(pitch, angle, duty, band, scale=1.0):
    m = np.arange(-int(band * pitch / scale) - 1, int(band * pitch / scale) + 2)
    g = (m / pitch)[:, None] * np.array([np.cos(angle), np.sin(angle)])[None] / scale
    keep = np.hypot(g[:, 0], g[:, 1]) <= band
    return np.stack([m, 0 * m], axis=-1)[keep], g[keep], (duty * np.sinc(m * duty)).astype(complex)[keep]


def _barten(u, lum=100.0, x0=10.0):
    u = np.asarray(u, float)
    num = 5200 * np.exp(-0.0016 * u**2 * (1 + 100 / lum) ** 0.08)
    with np.errstate(divide="ignore"):
        den = np.sqrt((1 + 144 / x0**2 + 0.64 * u**2) * (63 / lum**0.83 + 1 / (1 - np.exp(-0.02 * u**2))))
    return np.where(u > 0, num / den, 0.0)


def _plane_waves(front, back, window, theta=0.0, edge=0.0):
    """The front-plane field's plane waves of a flat two-layer stack that reach the eye: amplitudes (with the gap's
    transfer and the pupil), eye-frame frequencies ``(P, 2)`` and the layers' orders ``(P, 4)``. ``front`` is
    (orders, G, coefficients) of the transmittance, ``back`` of the emitted field (front plane, the layer frame);
    ``theta`` a viewing angle in the x-z plane (first order, as the library models it); ``window`` ``(Wy, Wx)``."""
    o0, g0, h0 = front
    o1, g1, h1 = back
    pixel = math.sqrt((LAM * L) ** 2 * (1 / window[0] ** 2 + 1 / window[1] ** 2) / 24)
    spread = max(edge, pixel)  # pupil plane, m
    sigma = spread / (LAM * L)  # the same in front-plane frequency
    cos_t = math.cos(theta)
    r0, r1 = L, L + GAP / cos_t
    z = GAP * L**2 / (r0 * r1)
    s0 = np.array([math.sin(theta) / LAM, 0.0])
    radius = (FC + 8 * sigma) / cos_t
    f_total = g0[:, None, :] + g1[None, :, :]
    f_eye = f_total * np.array([1 / cos_t, 1.0])
    f = np.hypot(f_eye[..., 0], f_eye[..., 1])
    i, j = np.nonzero(np.hypot(f_total[..., 0], f_total[..., 1]) <= radius)
    lead = LAM**2 * np.sum(g1[j] * (2 * s0 + g1[j]), axis=-1)
    root = np.sqrt(1 - LAM**2 * np.sum((s0 + g1[j]) ** 2, axis=-1))
    phase = -2 * np.pi * (z / LAM) * lead / (root + cos_t)
    w0 = 1 / L + 1 / EYE - (1 / L + 1 / EYE)  # in focus on the front layer
    fij = f[i, j]
    r2 = (LAM * L * fij) ** 2  # at the pupil plane
    amp = (h0[i] * h1[j] * np.exp(1j * phase) * 0.5 * erfc((r2 - (D / 2) ** 2) / (2 * np.sqrt(2) * (D / 2) * spread))
           * np.exp(1j * np.pi * w0 * LAM * L**2 * fij**2))
    return amp, f_eye[i, j], np.concatenate([o0[i], o1[j]], axis=1).astype(np.int64)


def _brute_force(front, back, window, theta=0.0, count=5):
    """Visibility and the strongest components' contrasts of a flat two-layer stack (module docstring), from
    :func:`_plane_waves`."""
    amp, fe, orders = _plane_waves(front, back, window, theta)
    # Order differences m = o_s - o_t encoded linearly, most significant axis first (|m_a| < K/2): the code of a
    # difference is the difference of the codes, and its sign is the sign of m's first nonzero axis.
    k = np.int64(4096)
    enc0 = orders[:, 0] * k + orders[:, 1]
    enc1 = orders[:, 2] * k + orders[:, 3]
    key = ((enc0 * k * k + enc1)[:, None] - (enc0 * k * k + enc1)[None, :]).ravel()
    moire = ((enc0[:, None] != enc0[None, :]) & (enc1[:, None] != enc1[None, :])).ravel() & (key > 0)
    where = np.nonzero(moire)[0]
    prod = (amp[:, None] * amp[None, :].conj()).ravel()[where]
    unique, first, inverse = np.unique(key[where], return_index=True, return_inverse=True)
    comp = np.zeros(len(unique), complex)
    np.add.at(comp, inverse.ravel(), prod)
    s_idx, t_idx = np.divmod(where[first], len(amp))
    fu = fe[s_idx] - fe[t_idx]
    contrast = 2 * np.abs(comp) / np.sum(np.abs(amp) ** 2)
    s = _barten(np.hypot(fu[:, 0], fu[:, 1]) * L * np.pi / 180)
    top = np.argsort(-s * contrast)[:count]
    return float(np.sqrt(np.sum((s * contrast) ** 2))), contrast[top], fu[top]


def _ito_scene(angle=0.0, kind="rect", view=0.0):
    eye = wm.Eye(D, L, eye_length=EYE, pupil_edge=0.0)  # the module docstring: why the sharp pupil
    ito = wm.Layer(wm.ITOMesh((138e-6, 70e-6), angle=angle, kind=kind, gap=20e-6),
                   wm.ThinFilm(50e-9, 1.9, substrate=1.5, cover=1.5))
    oled = wm.Layer(wm.PenTile((162e-6, 174e-6), channels=("green",), green=(40e-6, 40e-6)), emitter=True)
    return wm.Scene([ito, oled], GAP, eye, L, view_angle=(view, 0.0))


def _ito_reference(scene, angle=0.0, kind="rect", view=0.0, count=5, waves=False):
    band = 10 * FC / math.cos(view)
    t, tb = _film()
    if kind == "rect":
        o0, g0, c0 = _rect_series((138e-6, 70e-6), (118e-6, 50e-6), angle, band)
    else:
        o0, g0, c0 = _diamond_series((138e-6, 70e-6), 20e-6, band)
    h0 = (t - tb) * c0 + np.where(np.all(o0 == 0, axis=1), tb, 0)
    scale = L / (L + GAP / math.cos(view))
    back = _rect_series((162e-6, 174e-6), (40e-6, 40e-6), 0.0, band, scale)
    if waves:
        return _plane_waves((o0, g0, h0), back, scene.plan.window, theta=view)
    return _brute_force((o0, g0, h0), back, scene.plan.window, theta=view, count=count)


def _check(scene, reference, rtol=1e-2):
    v_ref, c_ref, f_ref = reference
    v, err = (float(x) for x in wm.visibility(scene, error=True))
    actual = abs(v - v_ref)
    print(f"V {v:.4f} (estimated error {err:.2g}), brute force {v_ref:.4f}")
    assert actual <= rtol * v_ref, (v, v_ref)
    peaks = wm.moire_peaks(scene, count=8)
    for c, f in zip(c_ref, f_ref):
        # The same component (frequency up to ±) among the library's strongest (near-ties may swap ranks).
        match = [p for p in peaks if min(np.hypot(*(np.array(p.frequency) - f)),
                                         np.hypot(*(np.array(p.frequency) + f))) < 1e-6 * np.hypot(*f) + 1.0]
        assert match, (f, [p.frequency for p in peaks])
        assert abs(match[0].contrast - c) <= 2e-2 * c, (match[0].contrast, c)
    return v, err, actual


@pytest.mark.parametrize("angle", [0.0, math.radians(20)])
def test_default_stack_visibility_is_converged_with_an_honest_error(angle):
    """The paper's ITO over the PenTile OLED, and the ITO rotated by 20°: V within 1e-2 of the brute force at a
    band of 10 f_c, the five strongest components' contrasts within 2e-2, and the estimated error within a factor
    3 of the actual one."""
    scene = _ito_scene(angle)
    v, err, actual = _check(scene, _ito_reference(scene, angle))
    assert actual / 3 <= err <= 3 * actual + 1e-3 * v, (err, actual)


def test_an_ito_diamond_mesh_is_converged():
    scene = _ito_scene(kind="diamond")
    _check(scene, _ito_reference(scene, kind="diamond"))


def test_the_default_stack_at_a_15_degree_view_is_converged():
    view = math.radians(15)
    scene = _ito_scene(view=view)
    _check(scene, _ito_reference(scene, view=view))


def test_two_line_gratings_are_converged():
    """Amplitude gratings of 100 and 104 µm pitch, 3° apart, the front one half-transmitting."""
    eye = wm.Eye(D, L, eye_length=EYE, pupil_edge=0.0)
    front = wm.Layer(wm.Lines(100e-6, angle=math.radians(3), duty=0.3), wm.Amplitude(0.5))
    back = wm.Layer(wm.Lines(104e-6, duty=0.4), emitter=True)
    scene = wm.Scene([front, back], GAP, eye, L)
    band = 10 * FC
    o0, g0, c0 = _lines_series(100e-6, math.radians(3), 0.3, band)
    h0 = (0.5 - 1.0) * c0 + np.where(o0[:, 0] == 0, 1.0, 0)
    ref = _brute_force((o0, g0, h0), _lines_series(104e-6, 0.0, 0.4, band, L / (L + GAP)), scene.plan.window)
    _check(scene, ref)


def test_a_band_override_reports_what_it_leaves_out_and_warns():
    """``band=4 f_c`` (the old default) leaves V about 40 % low; its estimated error says so, with a
    SamplingWarning, and the converged default is within its own estimate."""
    base = _ito_scene()
    banded = wm.Scene(base.layers, base.gaps, base.eye, base.distance, band=4 * FC)
    with pytest.warns(wm.SamplingWarning, match="exceeds rtol"):
        v4, e4 = (float(x) for x in wm.visibility(banded, error=True))
    v, _ = (float(x) for x in wm.visibility(base, error=True))
    assert 0.3 < (v - v4) / v < 0.5
    assert abs(v - v4) / 2 <= e4 <= 2 * abs(v - v4)
    # The plane route's plan says the same of its own band (4 f_c by default; its window, so its pupil-edge spread
    # 1/W, is its own).
    plane = base.rebuilt(route="plane")
    v = float(wm.visibility(plane))
    report = plane.plan.moire_error()
    assert report["band"] == pytest.approx(4 * FC, rel=1e-9)
    assert report["visibility"] == pytest.approx(v4, rel=1e-9) and report["converged"] == pytest.approx(v, rel=1e-9)
    assert report["error"] == pytest.approx(e4, rel=1e-9)


def test_the_estimate_shrinks_with_rtol_and_a_traced_scene_keeps_its_selection():
    base = _ito_scene()
    errors = []
    for rtol in (3e-2, 1e-2, 3e-3):
        scene = wm.Scene(base.layers, base.gaps, base.eye, base.distance, rtol=rtol)
        errors.append(float(wm.visibility(scene, error=True)[1]))
    assert errors[0] > errors[1] > errors[2]
    # jit over a changed pitch: one compiled program, values equal to eager.
    f = eqx.filter_jit(lambda s, p: wm.visibility(eqx.tree_at(lambda q: q.layers[0].pattern.pitch, s, p)))
    p = jnp.asarray([120e-6, 80e-6])
    assert float(f(base, p)) == pytest.approx(float(wm.visibility(eqx.tree_at(
        lambda q: q.layers[0].pattern.pitch, base, p))), rel=1e-10)


def _upright(plan):
    """Front-plane coordinates (y, x) of the samples of an upright image on the plan's grid (m)."""
    ny, nx = plan.shape
    return (np.arange(ny) - ny // 2) * plan.dx, (np.arange(nx) - nx // 2) * plan.dx


def test_the_default_render_is_the_converged_field_with_exact_edges():
    """The default render (the lattice route) against the brute force's plane waves to 10 f_c: the retinal
    intensity at 200 samples (retina sample j sees the front-plane point -x_j, magnified d/L), and the moiré image
    everywhere, its edges included, against the brute force's low-frequency pairs (the infinite panel's moiré)."""
    scene = _ito_scene()
    plan = scene.plan
    assert plan.route == "lattice" and plan.margin > 0
    retina = wm.render(scene)
    amp, fe, _ = _ito_reference(scene, waves=True)
    rng = np.random.default_rng(0)
    ny, nx = plan.shape
    iy, ix = rng.integers(0, ny, 200), rng.integers(0, nx, 200)
    y, x = -(iy - ny // 2) * plan.dx, -(ix - nx // 2) * plan.dx
    field = np.exp(2j * np.pi * (np.outer(x, fe[:, 0]) + np.outer(y, fe[:, 1]))) @ amp
    expected = (L / EYE) ** 2 * np.abs(field) ** 2
    got = np.asarray(retina.intensity[0], float)[iy, ix]
    assert np.linalg.norm(got - expected) <= 1e-2 * np.linalg.norm(expected)

    # The moiré: pairs of plane waves closer than the cutoff, tapered as the filter does, relative to the mean.
    cutoff = plan.low_frequency
    d = fe[:, None, :] - fe[None, :, :]
    s, t = np.nonzero(np.hypot(d[..., 0], d[..., 1]) < cutoff)
    df = d[s, t]
    r = np.clip((np.hypot(df[:, 0], df[:, 1]) / cutoff - 0.8) / 0.2, 0, 1)
    weight = amp[s] * amp[t].conj() * 0.5 * (1 + np.cos(np.pi * r))
    # Pairs at the same frequency summed first (to 1e-3 cycles/m); every third sample of the image, edges included.
    df, inverse = np.unique(np.round(df, 3), axis=0, return_inverse=True)
    weight = np.bincount(inverse.ravel(), weight.real, len(df)) + 1j * np.bincount(inverse.ravel(), weight.imag, len(df))
    rows, cols = np.r_[0: ny: 3, ny - 1], np.r_[0: nx: 3, nx - 1]
    yy, xx = (c[i] for c, i in zip(_upright(plan), (rows, cols)))
    low = np.real((np.exp(2j * np.pi * np.outer(yy, df[:, 1])) * weight) @ np.exp(2j * np.pi * np.outer(df[:, 0], xx)))
    expected = low / np.sum(np.abs(amp) ** 2) - 1
    residual = np.asarray(retina.moire(), float)[np.ix_(rows, cols)] - expected
    # The image holds every component below the cutoff, unweighted by the eye's CSF: its weak ones (the beat's 4th
    # harmonic at 835 cycles/m) converge more slowly than V in both computations (8.7 % rms here).
    assert np.std(residual) <= 0.12 * np.std(expected)
    assert np.max(np.abs(residual)) <= 0.15 * np.max(np.abs(expected))
    # No edge effect: the outer tenth of the image is as good as its inside.
    b = len(rows) // 10
    edge = np.ones(residual.shape, bool)
    edge[b:-b, b:-b] = False
    assert np.sqrt(np.mean(residual[edge] ** 2)) <= 1.25 * np.sqrt(np.mean(residual[~edge] ** 2))
