"""Layered moiré scenes (issue 9): the render pipeline against direct physical propagation, moiré beat theory, the
false-moiré floor, the phase-layer limits, coherence, and gradients against finite differences."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from helpers import central_difference, rel_l2
from scenes import independent_average, stack, two_gratings

pytestmark = pytest.mark.usefixtures("release_after_each_test")


LAM = 532e-9
L = 0.3
EYE_LENGTH = wm.DEFAULT_EYE_LENGTH


# Whole periods of the green OLED lattice (162 x 174 µm, as seen on the front plane) and of the ITO (138 x 70 µm):
# 23 x 162 = 27 x 138 µm along x (twice), 35 x 174 = 87 x 70 µm along y.
WHOLE = wm.Window((35 * 174e-6, 2 * 23 * 162e-6), 6e-6, periodic=True)


def numpy_asm(u, dx, lam, z):
    """Angular spectrum with 2x zero padding, carrier exp(i2πz/λ) left out (plain numpy)."""
    ny, nx = u.shape
    pad = np.zeros((2 * ny, 2 * nx), complex)
    pad[ny // 2:ny // 2 + ny, nx // 2:nx // 2 + nx] = u
    fy, fx = np.meshgrid(np.fft.fftfreq(2 * ny, dx), np.fft.fftfreq(2 * nx, dx), indexing="ij")
    h = np.exp(2j * np.pi * z * (np.sqrt(1 / lam**2 - fx**2 - fy**2) - 1 / lam))
    out = np.fft.ifft2(np.fft.fft2(pad) * h)
    return out[ny // 2:ny // 2 + ny, nx // 2:nx // 2 + nx]


# --- Moiré of two line gratings --------------------------------------------------------------------------------


GRATINGS = [  # p1, p2 (m), θ (rad)
    (100e-6, 110e-6, 0.0),
    (100e-6, 100e-6, np.deg2rad(5.0)),
    (90e-6, 100e-6, np.deg2rad(3.0)),
    (100e-6, 105e-6, np.deg2rad(-4.0)),
    (80e-6, 84e-6, np.deg2rad(2.0)),
]


@pytest.mark.parametrize("p1,p2,theta", GRATINGS)
def test_two_gratings_moire_period_and_orientation(p1, p2, theta):
    scene = two_gratings(p1, p2, theta)
    retina = wm.render(scene)
    # Closed form, with the rear grating's perspective projection onto the front plane (pitch p2 L / R2).
    p2f = p2 * L / (L + 0.5e-3)
    period = p1 * p2f / np.sqrt(p1**2 + p2f**2 - 2 * p1 * p2f * np.cos(theta))
    k = np.array([1 / p1, 0.0]) - np.array([np.cos(theta), np.sin(theta)]) / p2f
    orientation = np.mod(np.arctan2(k[1], k[0]), np.pi)
    assert np.isclose(np.linalg.norm(k), 1 / period)
    peak = wm.spectrum_peaks(retina)[0]
    ny, nx = retina.plan.shape
    bins = np.array([1 / (nx * retina.plan.dx), 1 / (ny * retina.plan.dx)])
    measured = np.array(peak.frequency)
    # Same real beat at ±k: compare with the sign that matches.
    err = min(np.abs(measured - k), np.abs(measured + k), key=lambda e: np.max(e / bins))
    assert np.all(err <= bins * (1 + 1e-9)), (measured, k, bins)
    beat = retina.plan.beats[0]
    assert np.isclose(beat.period, period, rtol=1e-9)
    assert np.isclose(beat.orientation, orientation, atol=1e-9) or np.isclose(abs(beat.orientation - orientation),
                                                                               np.pi, atol=1e-9)


# --- The pipeline against direct physical propagation ------------------------------------------------------------


def test_two_layers_against_direct_physical_propagation():
    gap, dx, n = 0.5e-3, 8e-6, 256
    window = wm.Window((n * dx, n * dx), dx)
    ito = wm.ITOMesh((138e-6, 70e-6), angle=0.1, offset=(7e-6, -3e-6))
    film = wm.ThinFilm(50e-9, 1.9)
    oled = wm.PenTile((162e-6, 174e-6))
    scene = stack([wm.Layer(ito, film), wm.Layer(oled, emitter=True)], gap, window=window)
    retina = wm.render(scene)
    band = retina.plan.band
    R2 = L + gap

    # Direct: the emitter's physical field heads for the lens centre, crosses the gap (numpy ASM), meets the ITO's
    # transmittance, then the eye (cdfr in the plane frame, which forms the object chirp itself).
    x = (np.arange(n) - n // 2) * dx
    r2 = x[:, None] ** 2 + x[None, :] ** 2
    p2 = np.asarray(oled.rasterize((n, n), dx, band=band * L / R2))
    u2 = p2 * np.exp(-1j * np.pi * r2 / (LAM * R2))
    u1 = numpy_asm(u2, dx, LAM, gap)
    t, tb = complex(film.transmission(LAM)), complex(film.bare(LAM))
    u1 = u1 * (tb + (t - tb) * np.asarray(ito.rasterize((n, n), dx, band=band)))
    u3, _ = wm.cdfr(jnp.asarray(u1), dx, LAM, L, EYE_LENGTH, wm.eye_focal_length(L, EYE_LENGTH), 3e-3,
                    pupil_edge=scene.eye.pupil_edge)
    direct = np.abs(np.asarray(u3)) ** 2
    ours = np.asarray(retina.intensity[0])
    inner = slice(n // 4, 3 * n // 4)
    err = rel_l2(ours[inner, inner], direct[inner, inner])
    print(f"pipeline vs direct physical propagation: rel. L2 {err:.2e}")
    assert err <= 1e-3


@pytest.mark.slow  # a second brute-force chain (the two-layer one runs by default)
def test_three_layers_against_direct_physical_propagation():
    # N layers: a front ITO film, an amplitude grating 0.3 mm behind it, the emitting OLED 0.5 mm further back; the
    # direct route carries the physical converging field across both gaps (numpy ASM) and multiplies each layer.
    # (On a 2 mm window the inner half is 9.3e-4 off, on this 3 mm one 2.0e-4: what differs is the edges' reach.)
    g1, g2, dx, n = 0.3e-3, 0.5e-3, 8e-6, 384
    window = wm.Window((n * dx, n * dx), dx)
    ito, film = wm.ITOMesh((138e-6, 70e-6), angle=0.1), wm.ThinFilm(50e-9, 1.9)
    lines, oled = wm.Lines(90e-6, angle=-0.2, duty=0.4), wm.PenTile((162e-6, 174e-6))
    layers = [wm.Layer(ito, film), wm.Layer(lines, wm.Amplitude(0.5)), wm.Layer(oled, emitter=True)]
    retina = wm.render(stack(layers, [g1, g2], window=window))
    band = retina.plan.band
    R2, R3 = L + g1, L + g1 + g2
    x = (np.arange(n) - n // 2) * dx
    r2 = x[:, None] ** 2 + x[None, :] ** 2
    u = np.asarray(oled.rasterize((n, n), dx, band=band * L / R3)) * np.exp(-1j * np.pi * r2 / (LAM * R3))
    u = numpy_asm(u, dx, LAM, g2) * (1 - 0.5 * np.asarray(lines.rasterize((n, n), dx, band=band * L / R2)))
    t, tb = complex(film.transmission(LAM)), complex(film.bare(LAM))
    u = numpy_asm(u, dx, LAM, g1) * (tb + (t - tb) * np.asarray(ito.rasterize((n, n), dx, band=band)))
    u3, _ = wm.cdfr(jnp.asarray(u), dx, LAM, L, EYE_LENGTH, wm.eye_focal_length(L, EYE_LENGTH), 3e-3,
                    pupil_edge=wm.DEFAULT_PUPIL_EDGE)
    direct = np.abs(np.asarray(u3)) ** 2
    inner = slice(n // 4, 3 * n // 4)
    err = rel_l2(np.asarray(retina.intensity[0])[inner, inner], direct[inner, inner])
    print(f"three layers vs direct physical propagation: rel. L2 {err:.2e}")
    assert err <= 5e-4


# --- Phase layers ------------------------------------------------------------------------------------------------


def phase_over_oled(pupil, gap, window):
    ito = wm.Layer(wm.ITOMesh(), wm.Phase(50e-9, 1.9))
    oled = wm.Layer(seen_oled(gap), emitter=True)
    return stack([ito, oled], gap, pupil=pupil, window=window)


def test_pure_phase_layer_in_focus_without_pupil_changes_nothing():
    window = wm.Window((1.2e-3, 1.2e-3), 6e-6)
    with_phase = wm.render(phase_over_oled(None, 0.0, window)).intensity
    alone = wm.render(stack([wm.Layer(wm.PenTile(), emitter=True)], [], pupil=None, window=window,
                               band=phase_over_oled(None, 0.0, window).plan.band)).intensity
    err = rel_l2(with_phase, alone)
    print(f"phase layer, no pupil, zero gap: rel. change {err:.1e}")
    assert err <= 1e-6


def test_pure_phase_layer_makes_moire_with_a_pupil_and_a_gap():
    c = {gap: moire_bin_contrast(wm.render(phase_over_oled(3e-3, gap, WHOLE))) for gap in (0.0, 0.5e-3)}
    alone = moire_bin_contrast(wm.render(stack([wm.Layer(wm.PenTile(), emitter=True)], [],
                                                  window=WHOLE)))
    print(f"phase-only ITO (50 nm, n = 1.9 in air, 0.532 rad), 3 mm pupil: moiré contrast {c[0.5e-3]:.3e} with a "
          f"0.5 mm gap, {c[0.0]:.3e} with none; OLED alone {alone:.1e}")
    assert c[0.5e-3] > 1e-4 and alone <= 1e-8


# --- The false-moiré floor and the paper's OLED + ITO ----------------------------------------------------------


def low_frequency_content(image, pitch, fmax):
    """Largest |DFT| below fmax (cycles/m) off DC, relative to DC (rectangular window, plain numpy)."""
    spec = np.abs(np.fft.fft2(image))
    ny, nx = image.shape
    dy, dx = np.broadcast_to(pitch, (2,))
    fy, fx = np.meshgrid(np.fft.fftfreq(ny, dy), np.fft.fftfreq(nx, dx), indexing="ij")
    low = (np.hypot(fx, fy) < fmax) & ((fx != 0) | (fy != 0))
    return float(spec[low].max() / spec[0, 0])


def _box_profile_1d(n, d, period, width, mode):
    """Periodic boxes ``|x - m period| <= width/2`` on ``n`` centred samples of pitch ``d`` (plain numpy): point
    samples, or the exact fraction of each pixel covered."""
    x = (np.arange(n) - n // 2) * d
    if mode == "point":
        return (np.abs((x + period / 2) % period - period / 2) <= width / 2).astype(float)
    lo, hi = x - d / 2, x + d / 2
    m = np.arange(np.floor(lo.min() / period) - 1, np.ceil(hi.max() / period) + 2)
    a, b = m[None, :] * period - width / 2, m[None, :] * period + width / 2
    return np.sum(np.clip(np.minimum(hi[:, None], b) - np.maximum(lo[:, None], a), 0, None), axis=1) / d


def test_false_moire_floor_of_one_oled_lattice():
    # Rasterized on a window of whole periods at ~2.3 µm (the pitch does not divide the period): green boxes of 40 µm
    # on the 162 x 174 µm lattice.
    shape, pitch = (1500, 3240), (20 * 174e-6 / 1500, 46 * 162e-6 / 3240)
    fmax = 0.5 / 174e-6  # below half the lattice's smallest fundamental only DC belongs
    oled = wm.PenTile()
    ours = np.asarray(oled.rasterize(shape, pitch, band=4e4))
    spec = {"band-limited": ours}
    for mode in ("point", "area"):
        spec[mode] = np.outer(_box_profile_1d(shape[0], pitch[0], 174e-6, 40e-6, mode),
                              _box_profile_1d(shape[1], pitch[1], 162e-6, 40e-6, mode))
    floor = {k: low_frequency_content(v, pitch, fmax) for k, v in spec.items()}
    print("false-moiré floor (low-frequency content / DC): " + ", ".join(f"{k} {v:.1e}" for k, v in floor.items()))
    assert floor["band-limited"] <= 1e-8
    assert floor["point"] >= 1e-4 and floor["area"] >= 1e-6  # what the band-limited synthesis avoids
    assert abs(ours.mean() - spec["area"].mean()) <= 1e-6  # same fill fraction (40² / (162 x 174))
    # And on the retina: the eye adds nothing at low frequencies either.
    retina = wm.render(stack([wm.Layer(oled, emitter=True)], [], window=WHOLE))
    on_retina = low_frequency_content(np.asarray(retina.intensity[0]), retina.plan.dx, fmax)
    print(f"on the retina: {on_retina:.1e}")
    assert on_retina <= 1e-8


def moire_bin_contrast(retina, k=8):
    """2 |DFT| / DC at bin (0, k) of the channel-0 intensity (rectangular window; plain numpy)."""
    spec = np.abs(np.fft.fft2(np.asarray(retina.intensity[0])))
    return float(2 * spec[0, k] / spec[0, 0])


def seen_oled(gap):
    """The paper's OLED (162 x 174 µm as seen on the front plane) ``gap`` behind it: its own pitch R2 / L larger."""
    return wm.PenTile((162e-6 * (L + gap) / L, 174e-6 * (L + gap) / L))


def paper_stack(film=True, window=WHOLE, coherence="coherent"):
    material = wm.ThinFilm(50e-9, 1.9) if film else wm.ThinFilm(50e-9, 1.5)  # n = 1.5 film: no ITO at all
    return stack([wm.Layer(wm.ITOMesh(), material), wm.Layer(seen_oled(0.5e-3), emitter=True)], 0.5e-3,
                 window=window, coherence=coherence)


def test_paper_oled_under_ito_moire_contrast_and_its_removal():
    with_ito, without = (wm.render(paper_stack(film)) for film in (True, False))
    in_air = wm.render(stack([wm.Layer(wm.ITOMesh(), wm.Phase(50e-9, 1.9)),
                              wm.Layer(seen_oled(0.5e-3), emitter=True)], 0.5e-3, window=WHOLE))
    ny, nx = WHOLE.shape
    # The moiré |1/138 - 1/162| µm⁻¹ = 1/931.5 µm is 8 periods of this 7.452 mm window; rectangular DFT at that bin.
    k = 8
    c_ito, c_none = (moire_bin_contrast(r, k) for r in (with_ito, without))
    f = abs(1 / 138e-6 - 1 / 162e-6)
    assert np.isclose(k / (nx * WHOLE.dx), f, rtol=1e-9)
    floor = low_frequency_content(np.asarray(without.intensity[0]), WHOLE.dx, 0.5 / 174e-6)
    c_air = moire_bin_contrast(in_air, k)
    print(f"OLED + ITO, coherent, 3 mm pupil, 0.5 mm gap: moiré contrast {c_ito:.3e} at {f * 1e-3:.4f} cycles/mm "
          f"(thin film between n = 1.5 media; {c_air:.3e} for the film as a pure phase in air); without the film "
          f"{c_none:.1e} (floor {floor:.1e})")
    # Of order 1e-2: a decade around it. The thin film's amplitude part (|t|² = 95.6 %) partly cancels its phase
    # part (0.25 rad) at this focus; in air the film's phase is 0.53 rad.
    assert 1e-3 <= c_ito <= 1e-1 and 1e-3 <= c_air <= 1e-1
    assert c_none <= 1e-8 and floor <= 1e-8
    # The measured spectrum's peaks sit on the beats predicted from the reciprocal lattices, within one bin: on this
    # periodic window every beat falls on a bin, so the rectangular DFT shows each without leakage.
    spec = np.abs(np.fft.fft2(np.asarray(with_ito.intensity[0])))
    contrast = 2 * spec / spec[0, 0]
    fy, fx = np.meshgrid(np.fft.fftfreq(ny, WHOLE.dx), np.fft.fftfreq(nx, WHOLE.dx), indexing="ij")
    low = (np.hypot(fx, fy) < with_ito.plan.low_frequency) & ((fx != 0) | (fy != 0))
    measured = np.stack([fx[low & (contrast > 1e-4)], fy[low & (contrast > 1e-4)]], axis=-1)
    predicted = np.array([b.frequency for b in with_ito.plan.beats])
    bins = np.array([1 / (nx * WHOLE.dx), 1 / (ny * WHOLE.dx)])

    def distance_in_bins(a, b):  # the same real beat at ±f
        return np.minimum(np.max(np.abs(a[:, None] - b[None]) / bins, axis=-1),
                          np.max(np.abs(a[:, None] + b[None]) / bins, axis=-1))

    print(f"{len(measured)} measured peaks above 1e-4 below {with_ito.plan.low_frequency * 1e-3:.3f} cycles/mm; "
          f"{len(predicted)} predicted beats")
    assert len(measured) >= 3
    assert np.all(distance_in_bins(measured, predicted).min(axis=1) <= 1 + 1e-9)  # every peak is a predicted beat
    assert np.all(distance_in_bins(predicted[:3], measured).min(axis=1) <= 1 + 1e-9)  # the strongest beats appear


# --- Coherence ---------------------------------------------------------------------------------------------------


def test_partial_coherence_tends_to_the_geometric_image_at_zero_gap():
    """At zero gap incoherent light makes the intensity product (the geometric model) exactly: independent
    random-phase realizations tend to it as 1/sqrt(K) (the render's own average, a phase design that converges
    faster: tests/test_models.py)."""
    window = wm.Window((1.024e-3, 1.024e-3), 8e-6)
    front = wm.Layer(wm.Lines(60e-6), wm.Amplitude(0.3))

    def scene(coherence, k=1):
        return stack([front, wm.Layer(wm.Lines(64e-6, angle=0.05), emitter=True)], 0.0, window=window,
                        coherence=coherence, realizations=k)

    reference = np.asarray(wm.render(scene("coherent"), model="geometric").intensity[0])
    errors = {k: rel_l2(independent_average(scene("partial"), jax.random.PRNGKey(3), k), reference) for k in (4, 64)}
    print(f"independent realizations vs incoherent: {errors}")
    # 1/sqrt(K): 16x more realizations, 4x less error (statistically; allow 2.5-6.5)
    assert 2.5 <= errors[4] / errors[64] <= 6.5
    coherent = np.asarray(wm.render(scene("coherent")).intensity[0])
    assert rel_l2(coherent, reference) > 3 * errors[64]  # the coherent image is a different one


# --- Gradients ---------------------------------------------------------------------------------------------------

GRAD_WINDOW = wm.Window((1.0e-3, 2.0e-3), 8e-6)
FREQ = (1 / 138e-6 - 1 / 162e-6, 0.0)


def contrast_of(pitch_x, angle, offset_x, dtype=jnp.float64, route="plane"):
    ito = wm.ITOMesh((pitch_x, 70e-6), angle=angle, offset=(offset_x, 0.0))
    scene = stack([wm.Layer(ito, wm.ThinFilm(50e-9, 1.9)), wm.Layer(wm.PenTile(), emitter=True)], 0.5e-3,
                  window=GRAD_WINDOW, route=route)
    if dtype == jnp.float32:
        scene = jax.tree_util.tree_map(lambda a: a.astype(jnp.float32) if eqx.is_inexact_array(a) else a, scene)
    return scene


def _contrast(scene):
    return wm.moire_contrast(wm.render(scene), jnp.asarray(FREQ, scene.distance.dtype))


# The lattice route's case takes 35 s (the closed form's selection, compiled in float64 and float32, forward and
# reverse); the closed form's own gradients are checked by default (tests/test_visibility.py).
@pytest.mark.parametrize("route", ["plane", pytest.param("lattice", marks=pytest.mark.slow)])
def test_moire_contrast_gradients_agree_with_finite_differences_in_float64_and_float32(route):
    base = [138e-6, 0.02, 11e-6]
    scene = contrast_of(*base, route=route)
    grad = eqx.filter_jit(eqx.filter_grad(_contrast))(scene)  # one reverse pass for every leaf
    pattern = grad.layers[0].pattern
    analytic = {"pitch": float(pattern.pitch[0]), "angle": float(pattern.angle), "offset": float(pattern.offset[0])}
    # The finite differences move one traced leaf of the same scene (its plan, made from the values it was built
    # with, stays: the function the gradient differentiates, compiled once).
    leaves = {"pitch": lambda s: s.layers[0].pattern.pitch, "angle": lambda s: s.layers[0].pattern.angle,
              "offset": lambda s: s.layers[0].pattern.offset}
    jitted = eqx.filter_jit(_contrast)
    for index, (name, step) in enumerate((("pitch", 1e-9), ("angle", 1e-5), ("offset", 1e-8))):
        def f(v, name=name):
            value = jnp.asarray(v) if name == "angle" else leaves[name](scene).at[0].set(v)
            return float(jitted(eqx.tree_at(leaves[name], scene, value)))

        fd = central_difference(f, base[index], step)
        print(f"d contrast / d {name}: {analytic[name]:.6e} (FD {fd:.6e})")
        assert np.isfinite(analytic[name]) and abs(analytic[name] - fd) <= 1e-4 * abs(fd)
        if name == "pitch":
            fd_pitch = fd
    # Forward mode agrees (the pitch).
    tangent = jax.tree_util.tree_map(jnp.zeros_like, eqx.filter(scene, eqx.is_inexact_array))
    tangent = eqx.tree_at(lambda s: s.layers[0].pattern.pitch, tangent, jnp.asarray([1.0, 0.0]))
    _, jvp = eqx.filter_jit(lambda s, t: eqx.filter_jvp(_contrast, (s,), (t,)))(scene, tangent)
    assert abs(float(jvp) - fd_pitch) <= 1e-4 * abs(fd_pitch)
    # float32: the reverse-mode gradient against the float64 finite difference.
    g32 = eqx.filter_jit(eqx.filter_grad(_contrast))(contrast_of(*base, dtype=jnp.float32, route=route))
    g32 = g32.layers[0].pattern.pitch[0]
    print(f"float32 d contrast / d pitch {float(g32):.5e} vs float64 FD {fd_pitch:.5e}")
    assert abs(float(g32) - fd_pitch) <= 1e-3 * abs(fd_pitch)


@pytest.mark.parametrize("route", ["plane", "lattice"])
def test_render_jits_once_and_vmaps_over_focus(route):
    scene = contrast_of(138e-6, 0.0, 0.0, route=route)
    eager = _contrast(scene)

    @eqx.filter_jit
    @eqx.debug.assert_max_traces(max_traces=1)
    def jitted(s):
        return _contrast(s)

    assert abs(float(jitted(scene)) - float(eager)) <= 1e-12
    moved = eqx.tree_at(lambda s: s.layers[0].pattern.offset, scene, jnp.asarray([5e-6, 0.0]))
    jitted(moved)  # no retrace for new values
    focus = jnp.asarray([0.25, 0.3, 0.35])
    batched = eqx.filter_jit(jax.vmap(lambda fd: _contrast(eqx.tree_at(lambda s: s.eye.focus_distance, scene, fd))))(
        focus)
    loop = [float(jitted(eqx.tree_at(lambda s: s.eye.focus_distance, scene, fd))) for fd in focus]  # no retrace
    np.testing.assert_allclose(np.asarray(batched), loop, rtol=1e-10)


# --- The surface route (the paper's composition: each layer's retinal image back on the front plane) ------------


def test_surface_route_on_flat_layers_agrees_with_the_plane_route():
    window = wm.Window((1.5e-3, 1.5e-3), 8e-6)
    layers = [wm.Layer(wm.ITOMesh(angle=0.05), wm.ThinFilm(50e-9, 1.9)), wm.Layer(wm.PenTile(), emitter=True)]
    plane = wm.render(stack(layers, 0.5e-3, window=window))
    surface = wm.render(stack(layers, 0.5e-3, window=window, route="surface"))
    assert surface.plan.route == "surface" and plane.plan.route == "plane"
    n = window.shape[0]
    inner = slice(n // 4, 3 * n // 4)
    err = rel_l2(surface.intensity[0, inner, inner], plane.intensity[0, inner, inner])
    print(f"surface route (retina_field + icdfr per layer) vs plane route (asm across the gap): rel. L2 {err:.1e}")
    assert err <= 2e-3


def refined_peak(retina, guess, span, count=41):
    """The frequency (along x) maximising the Hann-windowed contrast near a guess (a fine scan, then a parabola)."""
    fx = guess + np.linspace(-span, span, count)
    c = np.array([float(wm.moire_contrast(retina, (f, 0.0))) for f in fx])
    i = int(np.clip(np.argmax(c), 1, count - 2))
    a, b, cc = c[i - 1], c[i], c[i + 1]
    return fx[i] + 0.5 * (a - cc) / (a - 2 * b + cc) * (fx[1] - fx[0])


def test_tilted_stack_foreshortens_the_moire():
    p1, p2, gap, theta = 100e-6, 110e-6, 0.5e-3, np.deg2rad(30.0)
    layers = [wm.Layer(wm.Lines(p1), wm.Amplitude(0.0)), wm.Layer(wm.Lines(p2), emitter=True)]
    window = wm.Window((1.2e-3, 6e-3), 10e-6)
    retina = wm.render(stack(layers, gap, window=window, view_angle=(theta, 0.0)))
    assert retina.plan.route == "surface"
    # Closed form at the window's centre: both gratings foreshortened (pitch p cos θ as seen), the rear one also
    # shrunk by its perspective (its centre L + g cos θ from the eye).
    f1 = 1 / (p1 * np.cos(theta))
    f2 = 1 / (p2 * np.cos(theta)) * (L + gap * np.cos(theta)) / L
    expected = f1 - f2
    untilted = 1 / p1 - 1 / p2 * (L + gap) / L
    measured = refined_peak(retina, expected, 0.25 * expected)
    print(f"tilted 30°: moiré {measured * 1e-3:.4f} cycles/mm, closed form {expected * 1e-3:.4f} "
          f"(untilted {untilted * 1e-3:.4f})")
    assert abs(measured - expected) <= 0.01 * expected
    assert abs(untilted - expected) >= 0.1 * expected  # the test tells the two apart


def _curved_stack():
    window = wm.Window((0.96e-3, 0.96e-3), 8e-6)
    layers = [wm.Layer(wm.ITOMesh(), wm.ThinFilm(50e-9, 1.9)),
              wm.Layer(wm.Lines(162e-6), emitter=True, surface=wm.cylindrical_cap(0.7e-3, 0.7e-3, 5e-3, 6, 1))]
    return layers, window


def test_a_surface_route_window_is_the_same_region_of_a_window_twice_as_large():
    # An emitting grating on a 0.7 mm cylindrical cap (a finite object, inside both windows) on the surface route,
    # imaged on a 0.96 mm and a 1.92 mm window at 8 µm: with the linear eye's margin the small window's image is the
    # large one's same region, edges included.
    cap = wm.cylindrical_cap(0.7e-3, 0.7e-3, 5e-3, 6, 1)
    layers = [wm.Layer(wm.Lines(162e-6), emitter=True, surface=cap)]
    dx, n = 8e-6, 120
    small = wm.render(stack(layers, [], window=wm.Window((n * dx, n * dx), dx)))
    large = wm.render(stack(layers, [], window=wm.Window((2 * n * dx, 2 * n * dx), dx)))
    assert small.plan.route == "surface" and small.plan.margin > 0 and small.plan.band == large.plan.band
    err = rel_l2(small.intensity, np.asarray(large.intensity)[:, n // 2: n // 2 + n, n // 2: n // 2 + n])
    print(f"surface route: a 0.96 mm window against the same region of a 1.92 mm one: rel. L2 {err:.1e}")
    assert err <= 1e-5


@pytest.mark.slow
def test_surface_route_gradient_with_respect_to_the_viewing_angle():
    layers, window = _curved_stack()
    scene = stack(layers, 0.5e-3, window=window, view_angle=(0.1, 0.3))

    def contrast(s):
        return wm.moire_contrast(wm.render(s), jnp.asarray(FREQ))

    g = eqx.filter_grad(contrast)(scene)
    fd = central_difference(lambda t: float(contrast(eqx.tree_at(lambda s: s.view_angle, scene,
                                                                jnp.asarray([t, 0.3])))), 0.1, 1e-5)
    print(f"d contrast / d view angle θ: {float(g.view_angle[0]):.6e} (FD {fd:.6e})")
    assert abs(float(g.view_angle[0]) - fd) <= 1e-4 * abs(fd)


def test_surface_route_refusals():
    layers, window = _curved_stack()
    with pytest.raises(ValueError, match="route: the plane route renders flat layers"):
        stack(layers, 0.5e-3, window=window, route="plane")
    with pytest.raises(ValueError, match="the surface route .* renders coherently"):
        stack(layers, 0.5e-3, window=window, coherence="partial")
    with pytest.raises(ValueError, match="does not fit in the window"):
        stack(layers, 0.5e-3, window=wm.Window((0.5e-3, 0.5e-3), 4e-6))
    with pytest.raises(ValueError, match="window.center: the surface route renders windows on the eye's axis"):
        stack(layers, 0.5e-3, window=wm.Window((0.96e-3, 0.96e-3), 8e-6, center=(0.0, 1e-4)))


def test_a_window_is_the_same_region_of_a_window_twice_as_large():
    # The default stack (PenTile under ITO, 0.5 mm apart) on non-periodic windows of 1 mm and 2 mm at 8 µm: with the
    # soft pupil edge the plane route renders each with the margin of the linear eye, so the small window's image
    # is the large one's same region, edges included (a sharp pupil's circular eye: 2.5 % on the inner half).
    # Float32, as a user renders it.
    base = wm.default_scene()
    dx, n = 8e-6, 128
    small = base.rebuilt(window=wm.Window((n * dx, n * dx), dx), route="plane")
    large = base.rebuilt(window=wm.Window((2 * n * dx, 2 * n * dx), dx), route="plane", band=small.plan.band)
    assert small.plan.margin > 0
    a = np.asarray(wm.render(small).intensity)
    b = np.asarray(wm.render(large).intensity)[:, n // 2: n // 2 + n, n // 2: n // 2 + n]
    err = rel_l2(a, b)
    print(f"a 1 mm window against the same region of a 2 mm one: rel. L2 {err:.1e}")
    assert err <= 1e-5


def test_a_tile_is_the_same_region_of_a_larger_window():
    # A periodic scene (gratings of 100 µm and, as projected, 125 µm: their harmonics on multiples of 2 cycles/mm,
    # none within a pupil-grid cell of the 9.4 cycles/mm cutoff): a 1 mm tile centred off the axis and a 2 mm
    # window, both periodic, see the same image: the tile's sample (i, j) sees the front-plane point
    # (center_y - y_i, center_x - x_j) (the eye inverts about its axis).
    dx, n, m = 10e-6, 200, 100
    rear = 125e-6 * (L + 0.5e-3) / L
    layers = [wm.Layer(wm.Lines(100e-6), wm.Amplitude(0.2)), wm.Layer(wm.Lines(rear), emitter=True)]
    big = wm.render(stack(layers, 0.5e-3, window=wm.Window((n * dx, n * dx), dx, periodic=True)))
    cy, cx = 30, 17  # samples
    tile = wm.render(stack(layers, 0.5e-3, band=big.plan.band,
                              window=wm.Window((m * dx, m * dx), dx, periodic=True, center=(cy * dx, cx * dx))))
    i = (np.arange(m) - m // 2 - cy) % n + n // 2 - n  # big-window index of the same front-plane point
    j = (np.arange(m) - m // 2 - cx) % n + n // 2 - n
    theirs = np.asarray(big.intensity[0])[np.ix_(i % n, j % n)]
    err = rel_l2(tile.intensity[0], theirs)
    print(f"a periodic tile off the axis against one larger window: rel. L2 {err:.1e}")
    assert err <= 1e-10
    # The lattice route images the infinite panel (no wrap-around): a window moved off the axis sees the same
    # points as one on it where they overlap (tile sample (a, b) is on-axis sample (a - cy, b - cx)). The same window
    # size, so the same pupil-edge spread over 1/W.
    lattice = dict(route="lattice", band=None)
    axis = wm.render(stack(layers, 0.5e-3, window=wm.Window((n * dx, n * dx), dx), **lattice))
    moved = wm.render(stack(layers, 0.5e-3, **lattice,
                               window=wm.Window((n * dx, n * dx), dx, center=(cy * dx, cx * dx))))
    err = rel_l2(moved.intensity[0, cy:, cx:], axis.intensity[0, : n - cy, : n - cx])
    assert err <= 1e-5, err  # float32 phases
    ty, tx = tile.front_coordinates()
    by, bx = big.front_coordinates()
    np.testing.assert_allclose([ty[m // 2], tx[m // 2]], [cy * dx, cx * dx], atol=1e-15)
    np.testing.assert_allclose([by[i[m // 2] % n], bx[j[m // 2] % n]], [cy * dx, cx * dx], atol=1e-12)
