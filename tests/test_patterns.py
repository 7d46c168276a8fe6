"""Patterns, materials, layers and the render plan (issue 9): lattice Fourier series against closed forms and
brute-force integrals, band-limited rasterization, material transmissions against the characteristic matrix written
here, the plan's choices and refusals, bad input."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from helpers import central_difference
from scenes import stack

# --- Lattice Fourier series ---------------------------------------------------------------------------------------


def box_series(g, centres, size, area):
    """Fourier coefficients of axis-aligned boxes (closed form: products of sincs), plain numpy."""
    gx, gy = g[:, 0], g[:, 1]
    out = 0
    for cx, cy in centres:
        out = out + size[0] * size[1] * np.sinc(gx * size[0]) * np.sinc(gy * size[1]) * np.exp(
            -2j * np.pi * (gx * cx + gy * cy))
    return out / area


def test_pentile_series_is_the_box_closed_form():
    px, py = 162e-6, 174e-6
    pat = wm.PenTile((px, py), channels=("red", "green", "blue"))
    g, c = (np.asarray(a) for a in pat.harmonics(3e4))
    greens = [(0, 0), (px, 0), (0, py), (px, py)]
    reds = [(px / 2, py / 2), (1.5 * px, 1.5 * py)]
    blues = [(1.5 * px, py / 2), (px / 2, 1.5 * py)]
    area = 4 * px * py
    ref = (box_series(g, greens, (40e-6, 40e-6), area) + box_series(g, reds, (50e-6, 50e-6), area)
           + box_series(g, blues, (60e-6, 60e-6), area))
    assert len(g) > 100 and np.max(np.abs(c - ref)) <= 1e-12
    # The reciprocal lattice of the RGBG period (2 px, 2 py): every harmonic an integer combination.
    orders = g * np.array([2 * px, 2 * py])
    np.testing.assert_allclose(orders, np.round(orders), atol=1e-9)
    # Green alone repeats at the logical pitch.
    gg, cg = (np.asarray(a) for a in wm.PenTile((px, py)).harmonics(3e4))
    np.testing.assert_allclose(cg, box_series(gg, [(0, 0)], (40e-6, 40e-6), px * py), atol=1e-12)


def test_rotation_and_offset_of_a_pattern():
    angle, offset = 0.3, np.array([7e-6, -11e-6])
    base = wm.ITOMesh(angle=0.0)
    moved = wm.ITOMesh(angle=angle, offset=tuple(offset))
    g0, c0 = (np.asarray(a) for a in base.harmonics(3e4))
    g1, c1 = (np.asarray(a) for a in moved.harmonics(3e4))
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    np.testing.assert_allclose(g1, g0 @ rot.T, atol=1e-6)  # the lattice turns with the pattern
    np.testing.assert_allclose(c1, c0 * np.exp(-2j * np.pi * g1 @ offset), atol=1e-12)


def brute_coefficient(inside, cell, g, n=600):
    """(1/|cell|) ∫_cell p(r) exp(-i2π G·r) dr by the midpoint rule over the parallelogram cell (plain numpy)."""
    s = (np.arange(n) + 0.5) / n
    u, v = np.meshgrid(s, s, indexing="ij")
    r = u[..., None] * cell[:, 0] + v[..., None] * cell[:, 1]
    p = inside(r[..., 0], r[..., 1])
    return np.mean(p[None] * np.exp(-2j * np.pi * (g[:, 0, None, None] * r[..., 0] + g[:, 1, None, None] * r[..., 1])),
                   axis=(1, 2))


def test_diamond_ito_series_against_a_brute_force_integral():
    px, py, gap = 138e-6, 70e-6, 20e-6
    pat = wm.ITOMesh((px, py), kind="diamond", gap=gap)
    g, c = (np.asarray(a) for a in pat.harmonics(2.5e4))
    cell = np.asarray(pat.lattice())
    shrink = 1 - (gap / 2) * np.hypot(2 / px, 2 / py)

    def inside(x, y):  # rhombi on the centred lattice, each shrunk by gap/2 along its edge normals (periodic)
        total = 0
        for i in (-1, 0, 1, 2):
            for j in (-1, 0, 1, 2):
                cx, cy = i * cell[:, 0] + j * cell[:, 1]
                total = total + (np.abs(x - cx) / (px / 2) + np.abs(y - cy) / (py / 2) <= shrink)
        return total.astype(float)

    pick = np.argsort(np.linalg.norm(g, axis=1))[:12]
    ref = brute_coefficient(inside, cell, g[pick])
    print(f"diamond ITO: max |c - brute force| {np.max(np.abs(c[pick] - ref)):.1e}")
    assert np.max(np.abs(c[pick] - ref)) <= 2e-3 * abs(c[pick][0])
    fill = shrink**2  # a rhombus of diagonals px shrink, py shrink fills shrink² of its cell
    assert abs(c[np.argmin(np.linalg.norm(g, axis=1))] - fill) <= 1e-12


def test_lines_series_and_rasterized_profile():
    pitch, duty, offset = 50e-6, 0.3, 4e-6
    pat = wm.Lines(pitch, offset=offset, duty=duty)
    g, c = (np.asarray(a) for a in pat.harmonics(1e5))
    m = np.round(g[:, 0] * pitch)
    np.testing.assert_allclose(c, duty * np.sinc(m * duty) * np.exp(-2j * np.pi * m * offset / pitch), atol=1e-14)
    # On a window of whole periods the band-limited raster's DFT holds exactly the tapered harmonics.
    n, dx = 400, 2.5e-6  # 20 periods
    band = 1.5e5
    img = np.asarray(pat.rasterize((8, n), dx, band=band))
    spec = np.fft.fft(img[0]) / n
    k = np.round(np.fft.fftfreq(n, dx) * pitch).astype(int)
    f = np.abs(np.fft.fftfreq(n, dx))
    t = np.clip((f / band - 0.8) / 0.2, 0, 1)
    expected = duty * np.sinc(k * duty) * np.exp(-2j * np.pi * k * (offset / pitch)) * 0.5 * (1 + np.cos(np.pi * t))
    expected[np.abs(np.fft.fftfreq(n, dx) * pitch - k) > 1e-9] = 0  # only lattice frequencies
    # the raster's x = 0 sits at sample n//2: shift the reference by that phase
    expected = expected * np.exp(-2j * np.pi * np.fft.fftfreq(n) * (n // 2))
    assert np.max(np.abs(spec - expected)) <= 1e-13
    np.testing.assert_allclose(img, img[:1].repeat(8, 0), atol=1e-14)  # lines along y at angle 0


def test_rasterize_is_smooth_in_its_parameters_and_jits():
    base = wm.ITOMesh((138e-6, 70e-6), angle=0.1)  # built concrete, then traced (the set of harmonics is fixed)

    @jax.jit
    def total(angle, pitch):
        pat = eqx.tree_at(lambda p: (p.angle, p.pitch), base, (jnp.asarray(angle), jnp.stack([pitch, 70e-6])))
        return jnp.sum(pat.rasterize((64, 64), 4e-6) ** 2)

    g = jax.jit(jax.grad(total, argnums=(0, 1)))(0.1, 138e-6)
    fd = [central_difference(lambda a: float(total(a, 138e-6)), 0.1, 1e-5),
          central_difference(lambda p: float(total(0.1, p)), 138e-6, 1e-9)]
    np.testing.assert_allclose(g, fd, rtol=1e-5)
    with pytest.raises(ValueError, match="build patterns from concrete values"):
        jax.jit(lambda p: wm.Lines(p))(1e-4)
    pattern = wm.PenTile()
    a = eqx.filter_jit(lambda p: p.rasterize((32, 48), 5e-6))(pattern)
    np.testing.assert_allclose(a, pattern.rasterize((32, 48), 5e-6), atol=1e-13)


# --- Materials ---------------------------------------------------------------------------------------------------


def abeles_t(d, n, lam, n_cover, n_sub):
    """Transmission amplitude of a film by the characteristic matrix (Born & Wolf), exp(+ikz) convention, plain."""
    delta = 2 * np.pi * n * d / lam
    m = np.array([[np.cos(delta), -1j * np.sin(delta) / n], [-1j * n * np.sin(delta), np.cos(delta)]])
    return 2 * n_cover / (n_cover * m[0, 0] + n_cover * n_sub * m[0, 1] + m[1, 0] + n_sub * m[1, 1])


def test_thin_film_and_phase_materials():
    film = wm.ThinFilm(50e-9, 1.9)
    for lam, t2 in ((632e-9, 0.964), (532e-9, 0.956), (473e-9, 0.951)):
        t = complex(film.transmission(lam))
        assert abs(abs(t) ** 2 - t2) <= 6e-4, (lam, abs(t) ** 2)
        # against the characteristic matrix written here, referred to the bare region (the cover over the film)
        ref = abeles_t(50e-9, 1.9, lam, 1.5, 1.5) / (abeles_t(50e-9, 1.5, lam, 1.5, 1.5))
        assert abs(t - ref) <= 1e-12
    assert abs(complex(wm.ThinFilm(80e-9, 1.5).transmission(550e-9)) - 1) <= 1e-12  # no film at all
    for lam, phi in ((632e-9, 0.447), (532e-9, 0.532), (473e-9, 0.598)):
        t = complex(wm.Phase(50e-9, 1.9).transmission(lam))
        assert abs(abs(t) - 1) <= 1e-14 and abs(np.angle(t) - phi) <= 1e-3
    fill = jnp.linspace(0, 1, 11)[None]
    assert np.allclose(np.abs(wm.Phase(50e-9, 1.9).transmittance(fill, 532e-9)), 1, atol=1e-14)
    mixed = wm.Amplitude(0.25).transmittance(fill, 532e-9)
    np.testing.assert_allclose(mixed, 1 - 0.75 * fill, atol=1e-15)


# --- The plan -----------------------------------------------------------------------------------------------------


def test_plan_leaves_out_what_the_scene_does_not_need():
    oled = wm.Layer(wm.PenTile(channels=("green",)), emitter=True)  # opaque backplane
    hidden = wm.Layer(wm.Lines(80e-6), wm.Amplitude(0.5))
    scene = stack([wm.Layer(wm.ITOMesh(), wm.ThinFilm(50e-9, 1.9)), oled, hidden], [0.0, 1e-3],
                     wavelengths=wm.RGB_WAVELENGTHS, route="plane")
    plan = scene.plan
    assert plan.layers == (0, 1)
    text = "\n".join(plan.skipped)
    assert "layers [2]: behind layer 1, an opaque emitter" in text
    assert "channel 632.0 nm" in text and "channel 473.0 nm" in text and "channel 532.0 nm" not in text
    assert "gap 0: zero, no propagation" in text and plan.propagate == (False,)
    retina = wm.render(scene)
    assert retina.intensity.shape[0] == 3
    assert float(jnp.max(retina.intensity[0])) == 0 == float(jnp.max(retina.intensity[2]))
    assert float(jnp.min(retina.intensity[1])) >= 0 and float(jnp.max(retina.intensity[1])) > 0
    # A transmitting layer behind every emitter is not rendered either (no light crosses it).
    lit = stack([wm.Layer(wm.Lines(90e-6), emitter=True, material=wm.Amplitude(1.0)), hidden], 1e-3)
    assert lit.plan.layers == (0,) and any("behind every emitter" in s for s in lit.plan.skipped)


def test_plan_refuses_wrong_sampling_and_warns_about_coarse():
    layers = [wm.Layer(wm.ITOMesh(), wm.ThinFilm(50e-9, 1.9)), wm.Layer(wm.PenTile(), emitter=True)]
    with pytest.raises(ValueError, match="window.dx .* too coarse .* use a pitch <="):
        stack(layers, 5e-4, window=wm.Window((2e-3, 2e-3), 60e-6))
    with pytest.warns(wm.SamplingWarning, match="keeps pattern harmonics only to"):
        stack(layers, 5e-4, window=wm.Window((2e-3, 2e-3), 25e-6))
    with pytest.raises(ValueError, match="band .* is more than the window's dx"):
        stack(layers, 5e-4, window=wm.Window((2e-3, 2e-3), 10e-6), band=1e5)
    with pytest.raises(ValueError, match="window: a scene without a pupil"):
        wm.Scene(layers, 5e-4, wm.Eye(None, 0.3), 0.3)
    with pytest.raises(ValueError, match="needs about .* GB"):
        stack(layers, 5e-4, window=wm.Window((0.3, 0.3), 5e-6))
    with pytest.raises(ValueError, match="no emitter emits at any"):
        stack([wm.Layer(wm.PenTile(channels=("red",)), emitter=True)], [])
    # The lattice route on a given grid: a pitch that undersamples the retinal intensity warns; a scene the closed
    # form does not describe is refused, naming the route.
    with pytest.warns(wm.SamplingWarning, match="below its Nyquist rate"):
        stack(layers, 5e-4, window=wm.Window((2e-3, 2e-3), 60e-6), route="lattice")
    with pytest.raises(ValueError, match="route='lattice': it is for coherent scenes"):
        stack(layers, 5e-4, coherence="partial", route="lattice")
    with pytest.raises(ValueError, match="route='lattice': it needs a pupil"):
        wm.Scene(layers, 5e-4, wm.Eye(None, 0.3), 0.3, window=wm.Window((2e-3, 2e-3), 5e-6), route="lattice")
    with pytest.raises(ValueError, match="route='lattice': it takes one emitter"):
        stack([wm.Layer(wm.Lines(90e-6), wm.Amplitude(1.0), emitter=True), layers[1]], 5e-4,
                 route="lattice")


def test_chosen_window_holds_whole_beat_periods_and_resolves_the_pupil():
    scene = wm.default_scene()
    plan = scene.plan
    slow = max(b.period for b in plan.beats if b.contrast >= 0.25 * plan.beats[0].contrast)
    assert plan.window_chosen and plan.window[0] >= 4 * slow
    fc = 3e-3 / (2 * 532e-9 * 0.3)
    # The default (lattice) route samples the retinal intensity (band 2 f_c) at 1.5x its Nyquist rate, with a
    # margin of 8 periods of the moiré filter's cutoff for the moiré image.
    assert plan.route == "lattice" and np.isclose(1 / plan.dx, 6 * fc)
    assert plan.margin * plan.dx >= 8 / plan.low_frequency > (plan.margin - 1) * plan.dx
    # The plane route keeps harmonics to 4 f_c, its pitch folds no product of two layers into the pupil, and the
    # eye's transform on its grid is sampled as it needs.
    plan = scene.rebuilt(route="plane").plan
    assert np.isclose(plan.band, 4 * fc) and np.isclose(1 / plan.dx, 2 * plan.band + fc)
    report = wm.eye_sampling(plan.shape, plan.dx, 532e-9, 0.3, wm.DEFAULT_EYE_LENGTH,
                             wm.eye_focal_length(0.3, wm.DEFAULT_EYE_LENGTH), 3e-3)
    assert report.pupil_samples >= 16 and plan.dx <= report.alias_free_dx


@pytest.mark.parametrize("make,match", [
    (lambda: wm.Lines(-1e-6), "Lines: pitch"),
    (lambda: wm.Lines(1e-4, duty=1.5), "duty must lie in"),
    (lambda: wm.PenTile(channels=("cyan",)), "channels must be distinct names"),
    (lambda: wm.ITOMesh(kind="hex"), "kind"),
    (lambda: wm.ITOMesh(gap=200e-6), "gap must be smaller than the pitch"),
    (lambda: wm.Phase(-5e-9, 1.9), "Phase: thickness"),
    (lambda: wm.ThinFilm(50e-9, float("nan")), "ThinFilm: index"),
    (lambda: wm.Layer("lines"), "pattern must be a wavemoire pattern"),
    (lambda: wm.Layer(wm.Lines(1e-4), surface=object()), r"surface must be None \(flat\), a wavemoire.Surface"),
    (lambda: stack([wm.Layer(wm.Lines(1e-4), wm.Amplitude(0.5))], []), "at least one layer must emit"),
    (lambda: stack([wm.Layer(wm.Lines(1e-4), emitter=True)] * 2, [1e-3, 1e-3]),
     "one distance per pair"),
    (lambda: stack([wm.Layer(wm.Lines(1e-4), emitter=True)], [], coherence="laser"), "coherence"),
    (lambda: stack([wm.Layer(wm.Lines(1e-4), emitter=True)], [], wavelengths=(2e-6,)),
     "wavelengths must be"),
    (lambda: wm.Window((1e-3, -1e-3), 1e-5), "Window: size"),
])
def test_bad_layer_input_names_the_parameter(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_moire_contrast_of_a_known_cosine():
    # An emitter whose pattern is a cosine (a 50 % duty grating's fundamental passes a sharp pupil whole, its
    # harmonics not at all).
    scene = wm.Scene([wm.Layer(wm.Lines(400e-6), emitter=True)], [], wm.Eye(1e-3, 0.3, pupil_edge=0.0), 0.3,
                     window=wm.Window((3.2e-3, 3.2e-3), 10e-6, periodic=True), band=4e3)
    retina = wm.render(scene)
    # p = 1/2 + (2/π) cos: intensity 1/4 + (2/π) cos + ..., contrast at 1/p = 2 (2/π)(1/2) / (1/4 + 2/π²)
    c = float(wm.moire_contrast(retina, (1 / 400e-6, 0.0), window=None))
    expected = 2 * (2 / np.pi) * 0.5 / (0.25 + 2 / np.pi**2)
    assert abs(c - expected) <= 1e-9
    peaks = wm.spectrum_peaks(retina, max_frequency=3e3)
    assert abs(peaks[0].period - 400e-6) <= 1e-12 and abs(peaks[0].orientation) <= 1e-12
