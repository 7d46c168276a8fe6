"""Real displays: the incoherent wave closed form against the random-phase render's exact expectation and its
average, the geometric (intensity-product) closed form against the shadow render, the metal mesh and RGB stripe's
series against brute-force rasters, the white screen's luminance weighting and its gradients, and the ISO 9241-303
limit against the standard's curve as written here."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from wavemoire.layers import render as R
from wavemoire.moire.geometric import geometric_spectrum
from wavemoire.moire.spectrum import lattice_spectrum

from helpers import central_difference
from scenes import independent_average, stack

# Each test compiles its own scenes: the worker held 1.9 GB by the module's end without this.
pytestmark = pytest.mark.usefixtures("release_after_each_test")

L = 0.3


def periodic_stack(coherence, *, w=1.2e-3, dx=8e-6, gap=0.5e-3, k=4, front=None):
    """ITO over a green PenTile on a periodic window: 11 x 13 ITO cells and 9 x 10 PenTile pixels, the rear layer
    scaled so that it projects to whole periods. Coprime counts whose products (99 and 130 periods) lie past the
    render's intensity band (2 x 37.6 cycles/mm, 90 periods): no two order combinations merge on one bin. The
    grid's Nyquist (62.5 cycles/mm) keeps the render's products of band-limited layers from aliasing into the
    pupil's band."""
    s = (L + gap) / L
    ito = front if front is not None else wm.Layer(wm.ITOMesh((w / 11, w / 13), gap=20e-6), wm.Amplitude(0.5))
    oled = wm.Layer(wm.PenTile((w / 9 * s, w / 10 * s)), emitter=True)
    return wm.Scene([ito, oled], gap, wm.Eye(3e-3, L), L, coherence=coherence, realizations=k,
                    window=wm.Window((w, w), dx, periodic=True))


def strongest(spec, count=6):
    c = np.asarray(2 * np.abs(spec.component)) * np.asarray(spec.moire)
    top = np.argsort(-c)[:count]
    return c[top], np.asarray(spec.frequency)[top]


def measured(retina, freqs):
    return np.array([float(wm.moire_contrast(retina, jnp.asarray(f), window=None)) for f in freqs])


# --- ISO 9241-303 -------------------------------------------------------------------------------------------------


def iso_curve(u):
    """The standard's limit as written: 0.07 from 0.5 to 7 cycles/degree, rising linearly to 1.0 at 12."""
    return 0.07 if u <= 7 else min(1.0, 0.07 + (u - 7) * (1.0 - 0.07) / 5)


@pytest.mark.parametrize("contrast, u, passes", [(0.10, 3.0, False), (0.05, 3.0, True), (0.5, 10.0, True),
                                                 (0.07, 0.5, True), (0.08, 7.0, False), (0.9, 11.5, True),
                                                 (0.99, 12.5, True)])
def test_iso_limit_follows_the_standard(contrast, u, passes):
    assert abs(float(wm.iso_limit(u)) - iso_curve(u)) <= 1e-12
    component = wm.MoireComponent((1.0, 0.0), contrast, cycles_per_degree=u)
    assert component.iso_pass is passes
    assert abs(component.iso_margin - (iso_curve(u) - contrast)) <= 1e-12
    assert component.as_dict()["iso_pass"] is passes


def test_iso_csf_pools_the_ratios_to_the_limit():
    """``csf="iso"``: each component weighed by 1/limit, so a large β gives the worst ratio of moire_peaks."""
    scene = wm.default_scene()
    peaks = wm.moire_peaks(scene, csf="iso", count=8)
    ratios = [p.contrast / iso_curve(p.cycles_per_degree) for p in peaks]
    assert abs(peaks[0].visibility - max(ratios)) <= 1e-9 * max(ratios)
    v = float(wm.visibility(scene, csf="iso", beta=200.0))
    assert max(ratios) <= v * (1 + 1e-9) and v <= max(ratios) * 1.05
    judged = wm.iso_judgement(scene)
    assert judged["pass"] is all(r <= 1 for r in ratios) and abs(judged["worst_ratio"] - max(ratios)) <= 1e-9


# --- The incoherent wave closed form ------------------------------------------------------------------------------


def random_phase_expectation(scene):
    """The random-phase render's expectation on a periodic window: the sum over emitter samples of each one's
    coherent image, weighted by its intensity (linearity: independent phases do not interfere), computed point by
    point with the render's own propagation and eye."""
    plan = scene.plan
    lam = jnp.asarray(532e-9)
    (k, p), = R._emitted(scene, plan, 0).items()
    ny, nx = plan.shape

    @jax.jit
    def images(idx):
        def one(i):
            point = jnp.zeros(ny * nx, jnp.complex128).at[i].set(1.0).reshape(ny, nx)
            return R._coherent(scene, plan, lam, {k: point * p})
        return jnp.sum(jax.vmap(one)(idx), axis=0)

    total = sum(images(jnp.arange(b, min(b + 480, ny * nx))) for b in range(0, ny * nx, 480))
    return wm.Retina(total[None], jnp.asarray(1.0), (532e-9,), plan)


@pytest.mark.slow  # 22,500 coherent renders, 40 s
def test_incoherent_closed_form_equals_the_expectation_of_the_random_phase_render():
    """At the render's band, 0.5 mm gap, 3 mm pupil (the ITO's edges diffract each point's cone): the closed form
    equals the random-phase render's exact expectation."""
    scene = periodic_stack("partial")
    spec = lattice_spectrum(periodic_stack("incoherent"), band=scene.plan.band)
    contrast, freqs = strongest(spec)
    brute = measured(random_phase_expectation(scene), freqs)
    print("closed form", contrast, "\nexpectation", brute)
    np.testing.assert_allclose(contrast, brute, rtol=1e-5)
    coherent = strongest(lattice_spectrum(periodic_stack("coherent"), band=scene.plan.band))[0]
    assert np.max(np.abs(coherent - contrast) / contrast) > 1e-3  # a different image


def rms_error(intensity, plan, contrast, freqs):
    """The RMS relative error of an intensity's contrasts (on ``plan``'s window) at ``freqs`` against ``contrast``."""
    retina = wm.Retina(jnp.asarray(intensity)[None], jnp.asarray(plan.dx), (532e-9,), plan)
    return float(np.sqrt(np.mean((measured(retina, freqs) / contrast - 1) ** 2)))


@pytest.mark.slow  # 1,632 realizations: 20 s
def test_independent_realizations_tend_to_the_incoherent_closed_form_as_one_over_sqrt_k():
    """Per-component RMS error of the textbook average (independent realizations) against the closed form, the mean
    over 3 seeds: 16x the realizations, about 4x less error."""
    spec = lattice_spectrum(periodic_stack("incoherent"), band=periodic_stack("incoherent").plan.band)
    contrast, freqs = strongest(spec)
    one = periodic_stack("partial", k=1)
    errors = {k: float(np.mean([rms_error(independent_average(one, jax.random.PRNGKey(seed), k), one.plan, contrast,
                                          freqs)
                                for seed in range(3)])) for k in (16, 256)}
    print(f"independent realizations vs incoherent closed form: {errors}")
    assert 2.0 <= errors[16] / errors[256] <= 8.0
    assert errors[256] <= 0.12


def test_the_render_s_phase_design_is_far_closer_to_the_expectation_than_independent_realizations():
    """``realizations=256``: the rank-1 design (cross terms cancel between samples closer than about 16) is within
    1.5 % of the closed form on exact bins, several times closer than 256 independent realizations (the means
    over two seeds)."""
    inc = periodic_stack("incoherent")
    contrast, freqs = strongest(lattice_spectrum(inc, band=inc.plan.band))
    one = periodic_stack("partial", k=1)
    design, independent = [], []
    for seed in (0, 1):
        design.append(rms_error(wm.render(periodic_stack("partial", k=256), key=jax.random.PRNGKey(seed)).intensity[0],
                                one.plan, contrast, freqs))
        independent.append(rms_error(independent_average(one, jax.random.PRNGKey(seed), 256), one.plan, contrast,
                                     freqs))
    print(f"design {design}, independent {independent}")
    assert max(design) <= 0.015
    assert np.mean(design) <= np.mean(independent) / 3


def test_the_phase_design_cancels_exactly_the_cross_terms_it_promises():
    """Over the K realizations, the mean of ``exp(i(φ_n - φ_m))`` is zero unless ``d = n - m`` has
    ``d_y + q d_x ≡ 0 (mod K)``, where it has modulus 1; the shortest surviving difference is the longest any
    multiplier gives (a brute-force search over every ``q``), about ``sqrt(K)``; the phases are uniform."""
    shape = (12, 10)
    for k in (16, 50, 64):
        q = R.phase_multiplier(k)
        phases = np.stack([np.asarray(R._design_phases(jax.random.PRNGKey(7), k, i, {1: None}, shape,
                                                        jnp.float64)[1]).ravel() for i in range(k)])
        mean = phases.T @ phases.conj() / k  # (n, m): the mean over k of exp(i(φ_n - φ_m))
        iy, ix = np.divmod(np.arange(shape[0] * shape[1]), shape[1])
        dy, dx = iy[:, None] - iy[None, :], ix[:, None] - ix[None, :]
        survives = (dy + q * dx) % k == 0
        np.testing.assert_allclose(np.abs(mean[survives]), 1.0, atol=1e-12)
        assert np.max(np.abs(mean[~survives])) <= 1e-12

        def shortest(q):
            d = np.array([(y, x) for y in range(-k, k + 1) for x in range(0, k + 1) if (y, x) != (0, 0)
                          and (y + q * x) % k == 0])
            return np.min(np.hypot(*d.T))

        assert shortest(q) >= 0.84 * np.sqrt(k)  # 0.85-1.07 sqrt(K) for K = 4 to 65,536
        assert shortest(q) >= max(shortest(p) for p in range(1, k)) - 1e-12
        assert abs(np.mean(phases)) <= 0.1  # uniform phases: the mean of exp(iφ) vanishes


def test_the_phase_design_s_whole_numbers_are_exact_on_a_wide_grid():
    """K = 50,000 (not a power of two, so a product that wrapped at 2^32 would be wrong mod K) on a 1 x 300,000
    grid, where ``q n_x`` alone passes 2^32: realization ``i`` over realization 0 is ``exp(2πi i (n_y + q n_x) / K)``
    with the whole numbers taken in numpy's int64."""
    k, shape = 50_000, (1, 300_000)
    q = R.phase_multiplier(k)
    assert q * (shape[1] - 1) > 2**32
    base = np.asarray(R._design_phases(jax.random.PRNGKey(3), k, 0, {1: None}, shape, jnp.float64)[1])
    n = np.arange(shape[1], dtype=np.int64)
    for i in (1, 12_345, k - 1):
        got = np.asarray(R._design_phases(jax.random.PRNGKey(3), k, i, {1: None}, shape, jnp.float64)[1]) / base
        want = np.exp(2j * np.pi * ((i * ((q * n) % k)) % k) / k)
        assert np.max(np.abs(got - want[None])) <= 1e-9


def test_partial_visibility_is_the_incoherent_expectation():
    """A partial scene's closed form is its expectation, the incoherent one; its embedded errors are small."""
    inc, part = periodic_stack("incoherent"), periodic_stack("partial")
    v, e = (float(x) for x in wm.visibility(inc, error=True))
    assert abs(float(wm.visibility(part)) - v) <= 1e-12 * v
    assert 0 < e <= 0.02 * v


# --- The geometric model ------------------------------------------------------------------------------------------


def test_geometric_closed_form_equals_the_shadow_render_on_exact_bins():
    scene = periodic_stack("coherent", gap=0.3e-3)
    contrast, freqs = strongest(geometric_spectrum(scene, band=scene.plan.band))
    shadow = measured(wm.render(scene, model="geometric"), freqs)
    print("geometric", contrast, "\nshadow render", shadow)
    np.testing.assert_allclose(contrast, shadow, rtol=1e-6)


def test_geometric_model_cannot_see_a_phase_film():
    """A pure phase layer has |t|² = 1: the intensity product has no moiré, while wave optics does."""
    ito = wm.Layer(wm.ITOMesh(), wm.Phase(100e-9, 1.9))
    scene = stack([ito, wm.Layer(wm.PenTile(), emitter=True)], 0.5e-3)
    with pytest.warns(wm.SamplingWarning, match="nothing of the moiré is imaged"):
        assert float(wm.visibility(scene, model="geometric")) == 0.0
    assert float(wm.visibility(scene)) > 0.1


@pytest.mark.slow  # 22,500 coherent renders, 40 s
def test_wave_optics_of_layers_in_contact_is_the_intensity_product():
    """Zero gap, incoherent light: the random-phase render's exact expectation (wave optics, point by point) equals
    the geometric closed form, the intensity product with the pupil's OTF (an opaque 6 µm metal mesh on the
    emitter, periodic window, the render's band)."""
    w = 1.2e-3
    mesh = wm.Layer(wm.MetalMesh((w / 11, w / 13), linewidth=6e-6))
    scene = periodic_stack("partial", gap=0.0, front=mesh)
    contrast, freqs = strongest(geometric_spectrum(scene, band=scene.plan.band))
    brute = measured(random_phase_expectation(scene), freqs)
    print("geometric", contrast, "\nwave expectation", brute)
    np.testing.assert_allclose(contrast, brute, rtol=1e-5)


def test_metal_mesh_on_a_pentile_at_zero_gap_agrees_between_wave_and_geometric_optics():
    """Opaque 5 µm lines, 100 µm pitch at 30°, directly on the emitter, in focus, incoherent light: wave optics in
    contact is the intensity product with the pupil's OTF (the identity the slow test above checks against the
    random-phase render's brute-force expectation, 1e-5), so the wave model computes it by the geometric closed form:
    the same strongest components, contrasts and visibility, from one compiled program."""
    mesh = wm.Layer(wm.MetalMesh((100e-6, 100e-6), angle=np.radians(30), linewidth=5e-6))
    scene = stack([mesh, wm.Layer(wm.PenTile(), emitter=True)], 0.0, coherence="incoherent")
    geometric = {p.orders: p.contrast for p in wm.moire_peaks(scene, count=5, model="geometric")}
    for p in wm.moire_peaks(scene, count=5):
        assert abs(geometric[p.orders] - p.contrast) <= 1e-12 * p.contrast
    v_wave, v_geo = float(wm.visibility(scene)), float(wm.visibility(scene, model="geometric"))
    assert abs(v_wave - v_geo) <= 1e-12 * v_geo and v_geo > 1


# --- Metal mesh and RGB stripe: their series against rasters in plain numpy --------------------------------------


def raster_coefficients(inside, a, orders, n=1024):
    """Fourier coefficients of a fill over its unit cell (columns of ``a``), by sampling the cell on an n x n grid
    of its lattice coordinates: the mean of fill x exp(-i2π (m u1 + n u2))."""
    u = (np.arange(n) + 0.5) / n
    u1, u2 = np.meshgrid(u, u, indexing="ij")
    x = a[0, 0] * u1 + a[0, 1] * u2
    y = a[1, 0] * u1 + a[1, 1] * u2
    fill = inside(x, y).astype(float)
    return np.array([np.mean(fill * np.exp(-2j * np.pi * (m * u1 + k * u2))) for m, k in orders])


def _lines(x, y, a, width):
    """Within ``width/2`` of a line of either family (along a1 through lattice points, along a2)."""
    b = np.linalg.inv(a)  # lattice coordinates
    u1, u2 = b[0, 0] * x + b[0, 1] * y, b[1, 0] * x + b[1, 1] * y
    area = abs(np.linalg.det(a))
    d1 = np.abs(u1 - np.round(u1)) * area / np.linalg.norm(a[:, 1])  # distance to the lines along a2
    d2 = np.abs(u2 - np.round(u2)) * area / np.linalg.norm(a[:, 0])
    return (d1 <= width / 2) | (d2 <= width / 2)


@pytest.mark.parametrize("kind", ["square", "diamond"])
def test_metal_mesh_series_matches_a_raster(kind):
    mesh = wm.MetalMesh((100e-6, 80e-6), linewidth=6e-6, kind=kind)
    a = np.asarray(mesh.lattice())
    orders = [(0, 0), (1, 0), (0, 1), (1, 1), (2, -1), (3, 0), (0, 5)]
    _, c = mesh.coefficients(jnp.asarray(orders, float))
    ref = raster_coefficients(lambda x, y: _lines(x, y, a, 6e-6), a, orders, n=2000)
    np.testing.assert_allclose(np.asarray(c), ref, atol=2e-4)


def test_rgb_stripe_series_matches_a_raster():
    stripe = wm.RGBStripe((150e-6, 120e-6), red=(40e-6, 100e-6), green=(45e-6, 110e-6), blue=(30e-6, 90e-6))
    a = np.asarray(stripe.lattice())
    orders = [(0, 0), (1, 0), (2, 0), (3, 0), (1, 1), (0, 2)]
    for colour, size, at in (("red", (40e-6, 100e-6), -50e-6), ("blue", (30e-6, 90e-6), 50e-6)):
        _, c = stripe.coefficients(jnp.asarray(orders, float), channel=colour)

        def inside(x, y, size=size, at=at):
            dx = (x - at + 75e-6) % 150e-6 - 75e-6
            dy = (y + 60e-6) % 120e-6 - 60e-6
            return (np.abs(dx) <= size[0] / 2) & (np.abs(dy) <= size[1] / 2)

        np.testing.assert_allclose(np.asarray(c), raster_coefficients(inside, a, orders, n=1200), atol=2e-4)


def test_metal_mesh_and_rgb_stripe_in_a_scene_file(tmp_path):
    path = tmp_path / "mesh.toml"
    path.write_text("""
[viewer]
distance = 0.3
[eye]
pupil_mm = 3
focus = 0.3
[light]
coherence = "incoherent"
wavelengths_nm = [632, 532, 473]
[[layer]]
pattern = { type = "MetalMesh", pitch_um = [100, 100], angle_deg = 30, linewidth_um = 5, kind = "diamond" }
gap_mm = 0.2
[[layer]]
emitter = true
pattern = { type = "RGBStripe", pitch_um = [150, 150] }
""")
    scene = wm.load_scene(path)
    mesh, stripe = scene.layers[0].pattern, scene.layers[1].pattern
    assert isinstance(mesh, wm.MetalMesh) and mesh.kind == "diamond" and abs(float(mesh.linewidth) - 5e-6) < 1e-18
    assert isinstance(stripe, wm.RGBStripe) and stripe.channels == ("red", "green", "blue")
    assert [c for _, c in (e[0] for e in scene.plan.emitters)] == ["red", "green", "blue"]


def test_metal_mesh_refuses_lines_wider_than_their_spacing():
    with pytest.raises(ValueError, match="linewidth"):
        wm.MetalMesh((10e-6, 10e-6), linewidth=12e-6)


# --- A white screen -----------------------------------------------------------------------------------------------


def test_luminance_shares_mix_to_d65_white():
    """The shares over each channel's luminance (CIE ȳ) are the balance weights: with them the channels' XYZ
    sum to the D65 chromaticity (0.3127, 0.3290)."""
    import colour

    lam = np.array([632e-9, 532e-9, 473e-9])
    shares = np.array(wm.luminance_shares(lam))
    assert abs(shares.sum() - 1) <= 1e-12
    xyz = np.asarray(colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"][lam * 1e9])
    mix = (shares / xyz[:, 1]) @ xyz
    np.testing.assert_allclose(mix[:2] / mix.sum(), (0.3127, 0.3290), atol=2e-4)


def white_stack(pitch, angle, pupil=2e-3, rtol=0.03):
    """The paper's stack with all PenTile colours on, incoherent (a 2 mm pupil and rtol 0.03 keep the test short)."""
    ito = wm.Layer(wm.ITOMesh((pitch, 70e-6), angle=angle), wm.ThinFilm(50e-9, 1.9))
    oled = wm.Layer(wm.PenTile(channels=("red", "green", "blue")), emitter=True)
    return stack([ito, oled], 0.5e-3, pupil=pupil, wavelengths=(632e-9, 532e-9, 473e-9), coherence="incoherent",
                 rtol=rtol)


@pytest.mark.slow  # 45 s: three channels of the incoherent closed form, 16 directions each
def test_white_pentile_luminance_visibility_and_its_gradients():
    """All three colours lit, incoherent: the luminance moiré weighs each channel's own components by its share of
    white; d V / d (ITO pitch, angle) equals central differences (float64, 1e-4)."""
    scene = white_stack(138e-6, 0.0)
    peaks = wm.moire_peaks(scene, count=4)
    shares = wm.luminance_shares(scene.wavelengths)
    for p in peaks:
        assert p.channel_contrast is not None and len(p.channel_contrast) == 3
        assert p.contrast <= sum(s * c for s, c in zip(shares, p.channel_contrast)) * (1 + 1e-9)

    def v(x):
        s = eqx_set(scene, x)
        return wm.visibility(s)

    x0 = jnp.asarray([138e-6, 0.02])
    grad = np.asarray(jax.grad(lambda x: v(x))(x0))
    fd = [central_difference(lambda t, i=i: float(v(x0.at[i].set(t))), float(x0[i]), h)
          for i, h in enumerate((1e-10, 1e-5))]
    print("grad", grad, "fd", fd)
    np.testing.assert_allclose(grad, fd, rtol=1e-4)


def eqx_set(scene, x):
    import equinox as eqx

    pattern = scene.layers[0].pattern
    return eqx.tree_at(lambda s: (s.layers[0].pattern.pitch, s.layers[0].pattern.angle), scene,
                       (pattern.pitch.at[0].set(x[0]), x[1]))


WHITE_FILE = """
[viewer]
distance = 0.3
[eye]
pupil_mm = 2
[light]
coherence = "incoherent"
wavelengths_nm = [632, 532, 473]
realizations = 4
[window]
size_mm = [0.8, 0.8]
dx_um = 8
[render]
rtol = 0.03
[[layer]]
pattern = { type = "ITOMesh", pitch_um = [138, 70] }
material = { type = "ThinFilm", thickness_nm = 50, index = 1.9 }
gap_mm = 0.5
[[layer]]
emitter = true
pattern = { type = "PenTile", channels = ["red", "green", "blue"] }
"""


def _render_command(tmp_path, capsys, text, model, channels):
    import json

    from wavemoire.app.cli import main

    path = tmp_path / "scene.toml"
    path.write_text(text)
    out = tmp_path / model
    assert main(["render", str(path), "--model", model, "--out", str(out)]) == 0
    report = json.loads((out / "summary.json").read_text())["visibility"]
    assert report["model"] == model and report["coherence"] == "incoherent"
    worst = max(c["contrast"] / c["iso_limit"] for c in report["iso"]["components"])
    assert abs(report["iso"]["worst_ratio"] - worst) <= 1e-12 * worst
    assert report["iso"]["pass"] is all(c["contrast"] <= c["iso_limit"] for c in report["iso"]["components"])
    assert len(report["components"][0].get("channel_contrast", [None])) == channels
    assert (out / "moire.png").stat().st_size > 0 and (out / "retina.png").stat().st_size > 0
    assert "ISO 9241-303:" in capsys.readouterr().out


def test_render_command_on_an_incoherent_scene_with_the_geometric_model(tmp_path, capsys):
    """``wavemoire render --model geometric``: the summary names the model and carries the ISO judgement (its worst
    ratio that of its components against their limits); the images are written."""
    green = WHITE_FILE.replace("[632, 532, 473]", "[532]").replace('["red", "green", "blue"]', '["green"]')
    _render_command(tmp_path, capsys, green, "geometric", 1)


@pytest.mark.slow  # 45 s: the white incoherent closed form, banded (the render's) and converged
def test_render_command_on_a_white_incoherent_scene(tmp_path, capsys):
    """The wave model on a white incoherent scene: each component's three channels, the sRGB images."""
    _render_command(tmp_path, capsys, WHITE_FILE, "wave", 3)


@pytest.mark.slow  # a few minutes: the white incoherent closed form over a landscape, then BFGS
def test_optimize_iso_finds_a_metal_mesh_angle_that_passes():
    """A 10 µm metal mesh (170 µm) 0.2 mm over a white PenTile, incoherent, a 2 mm pupil (a bright screen's), fails
    ISO 9241-303 at 0°; optimising its angle for the worst ISO ratio finds one that passes (the judgement of the
    optimum is exact, from moire_peaks with the standard's limit; the landscape is the smooth maximum)."""
    mesh = wm.Layer(wm.MetalMesh((170e-6, 170e-6), linewidth=10e-6))
    oled = wm.Layer(wm.PenTile(channels=("red", "green", "blue")), emitter=True)
    scene = stack([mesh, oled], 0.2e-3, pupil=2e-3, wavelengths=(632e-9, 532e-9, 473e-9), coherence="incoherent",
                  rtol=0.05)
    assert not wm.iso_judgement(scene)["pass"]
    design = wm.optimize(scene, ["layers[0].pattern.angle"], [(0.0, np.radians(45))], objective="iso", grid=6,
                         starts=1, max_steps=6, progress=False)
    print(np.degrees(design.value), design.iso["worst_ratio"], design.landscape["visibility"])
    assert design.objective == "iso" and design.iso["pass"] and design.iso["worst_ratio"] < 1
    assert design.visibility_after <= float(np.min(design.landscape["visibility"])) * (1 + 1e-6)
