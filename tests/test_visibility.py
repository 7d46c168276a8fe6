"""Moiré visibility (issue 10): the contrast sensitivity against colour-science's Barten model, the closed-form
lattice spectrum against the render, gradients against finite differences (float64 and float32, reverse and
forward), smoothness, and the visibility-vs-angle minima against beat-frequency theory."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from helpers import central_difference

pytestmark = pytest.mark.usefixtures("release_after_each_test")


L = 0.3


# --- The contrast sensitivity ----------------------------------------------------------------------------------


@pytest.mark.parametrize("luminance, field, pupil", [(100.0, 10.0, 3.0), (20.0, 4.0, 4.5), (300.0, 60.0, 2.0)])
def test_barten_csf_matches_colour_science(luminance, field, pupil):
    import colour

    u = np.array([0.25, 0.5, 1, 2, 4, 8, 16, 32, 50])
    sigma = colour.contrast.sigma_Barten1999(0.5 / 60, 0.08 / 60, pupil)
    e = colour.contrast.retinal_illuminance_Barten1999(luminance, pupil)
    ref = colour.contrast.contrast_sensitivity_function_Barten1999(u, sigma=sigma, X_0=field, E=e)
    mine = np.asarray(wm.contrast_sensitivity(u, csf="barten-1999", luminance=luminance, field=field, pupil=pupil))
    np.testing.assert_allclose(mine, ref, rtol=1e-12)
    # Barten's own pupil for the luminance and field.
    d = colour.contrast.pupil_diameter_Barten1999(luminance, field)
    ref = colour.contrast.contrast_sensitivity_function_Barten1999(
        u, sigma=colour.contrast.sigma_Barten1999(0.5 / 60, 0.08 / 60, d), X_0=field,
        E=colour.contrast.retinal_illuminance_Barten1999(luminance, d))
    np.testing.assert_allclose(np.asarray(wm.contrast_sensitivity(u, csf="barten-1999", luminance=luminance,
                                                                  field=field)), ref, rtol=1e-12)


def test_bartens_2003_formula_summarises_his_model():
    """The default CSF (Barten's 2003 closed formula) against his physical model (colour-science's Barten 1999,
    for the pupil the luminance gives) at 100 cd/m² over 10°: within 9 % from 0.5 to 24 cycles/degree, where the
    moiré that matters lies; the peak between 3 and 4 cycles/degree, near 650."""
    import colour

    u = np.linspace(0.5, 24, 48)
    d = colour.contrast.pupil_diameter_Barten1999(100.0, 10.0)
    model = colour.contrast.contrast_sensitivity_function_Barten1999(
        u, sigma=colour.contrast.sigma_Barten1999(0.5 / 60, 0.08 / 60, d), X_0=10.0,
        E=colour.contrast.retinal_illuminance_Barten1999(100.0, d))
    formula = np.asarray(wm.contrast_sensitivity(u))
    assert np.max(np.abs(formula / model - 1)) < 0.09
    fine = np.linspace(0.5, 10, 400)
    s = np.asarray(wm.contrast_sensitivity(fine))
    assert 3 < fine[np.argmax(s)] < 4 and 600 < s.max() < 700
    assert float(wm.contrast_sensitivity(0.0)) == 0.0 and np.isfinite(float(jax.grad(wm.contrast_sensitivity)(0.0)))


def test_mannos_sakrison_peaks_near_8_cycles_per_degree():
    u = np.linspace(0.1, 60, 6000)
    a = np.asarray(wm.contrast_sensitivity(u, csf="mannos-sakrison"))
    assert 7.5 < u[np.argmax(a)] < 8.5 and abs(a.max() - 1.0) < 0.02  # the published peak: ~1 at 8 c/deg
    g = jax.grad(lambda x: wm.contrast_sensitivity(x, csf="mannos-sakrison"))(0.0)
    assert np.isfinite(float(g))


# --- The lattice spectrum against the render -------------------------------------------------------------------


def test_lattice_spectrum_equals_the_render_of_two_gratings_on_a_periodic_window():
    """No pupil, amplitude grating over an emitting grating 0.2 mm behind, whole periods of a periodic window: the
    render's rectangular-window contrast at every moiré order is the closed form's (exact bins)."""
    w = 2.4e-3
    p1, p2_front = w / 23, w / 19  # whole periods; 23 and 19 share no factor (no merged orders in the band)
    gap = 0.2e-3
    p2 = p2_front * (L + gap) / L  # the rear grating as it projects on the front plane
    scene = wm.Scene([wm.Layer(wm.Lines(p1, duty=0.4), wm.Amplitude(0.3)),
                      wm.Layer(wm.Lines(p2, duty=0.5), emitter=True)], gap, wm.Eye(None, L), L,
                     window=wm.Window((w, w), 4e-6, periodic=True))  # the lines repeat along y too
    retina = wm.render(scene)
    peaks = wm.moire_peaks(scene, count=6)
    for peak in peaks:
        m, n = peak.orders[0][0], peak.orders[1][0]
        f = m / p1 + n / p2_front
        assert abs(abs(peak.frequency[0]) - abs(f)) <= 1e-9 * abs(f)
        measured = float(wm.moire_contrast(retina, jnp.asarray(peak.frequency), window=None))
        print(f"orders {m}, {n}: {peak.period * 1e3:.4f} mm, theory {peak.contrast:.6e}, render {measured:.6e}")
        assert abs(peak.contrast - measured) <= 1e-6 * peak.contrast + 1e-12


def test_lattice_spectrum_agrees_with_the_rendered_default_scene():
    """The paper's OLED under the ITO (pupil, thin film, 0.5 mm): the strongest components' contrasts and the
    visibility from the closed form and from the rendered retina (Hann-windowed, 19 mm window): the default
    (lattice) render against the converged closed form."""
    default = wm.default_scene()
    assert default.plan.route == "lattice"
    retina = wm.render(default)
    for peak in wm.moire_peaks(default, count=10):
        measured = float(wm.moire_contrast(retina, jnp.asarray(peak.frequency)))
        assert abs(peak.contrast - measured) <= 0.05 * peak.contrast, (peak.contrast, measured)
    v, v_retina = float(wm.visibility(default)), float(wm.visibility(default, source="retina", count=16))
    assert abs(v - v_retina) <= 0.03 * v, (v, v_retina)
    # A layer's own harmonics are not moiré: the ITO alone (over a flat emitter) has none.
    flat = eqx.tree_at(lambda s: s.layers[1].pattern.green, default, jnp.asarray([162e-6, 174e-6]))
    assert float(wm.visibility(flat)) <= 1e-6 * v


@pytest.mark.slow
def test_the_plane_route_render_agrees_with_the_closed_form_at_its_band():
    """The plane route's render of the paper's stack (1600² samples, harmonics to 4x the eye's cutoff) against the
    closed form at the same band (an override, which warns that it leaves V ~40 % low): the strongest contrasts
    within 10 %, V within 6 %. Slow: the default route's agreement is the test above, and in the default run the
    plane route's render is checked against direct propagation in plain numpy (test_layers.py) and against the
    closed form on a periodic window of two gratings (below)."""
    default = wm.default_scene()
    plane = default.rebuilt(route="plane")
    retina = wm.render(plane)
    scene = wm.Scene(default.layers, default.gaps, default.eye, default.distance, band=plane.plan.band, rtol=1e-3)
    peaks = wm.moire_peaks(scene, count=6)
    for peak in peaks:
        measured = float(wm.moire_contrast(retina, jnp.asarray(peak.frequency)))
        print(f"{peak.period * 1e3:.3f} mm, {peak.cycles_per_degree:.2f} c/deg: theory {peak.contrast:.4e}, "
              f"render {measured:.4e}")
        assert abs(peak.contrast - measured) <= 0.1 * peak.contrast
    with pytest.warns(wm.SamplingWarning, match="exceeds rtol"):  # the band leaves V ~40 % low
        v_theory = float(wm.visibility(scene))
    v_retina = float(wm.visibility(scene, source="retina", count=16))
    print(f"visibility: theory {v_theory:.4f}, retina {v_retina:.4f}")
    assert abs(v_theory - v_retina) <= 0.06 * v_theory
    assert v_theory > 1  # the paper's stack shows moiré (above Barten's threshold)


# --- Gradients -------------------------------------------------------------------------------------------------


PARAMS = ("px", "py", "angle", "ox", "oy")


def _design(scene, x):
    pitch = jnp.stack([x[0], x[1]])
    scene = eqx.tree_at(lambda s: s.layers[0].pattern.pitch, scene, pitch.astype(scene.distance.dtype))
    scene = eqx.tree_at(lambda s: s.layers[0].pattern.angle, scene, x[2].astype(scene.distance.dtype))
    return eqx.tree_at(lambda s: s.layers[0].pattern.offset, scene, jnp.stack([x[3], x[4]]).astype(
        scene.distance.dtype))


def test_visibility_gradients_agree_with_finite_differences_at_three_designs():
    """d V / d (px, py, angle, offset) by reverse mode (and forward mode for the pitch) against 4th-order central
    differences, float64, at 3 random designs; the float32 gradient against the same differences."""
    scene = wm.default_scene()
    scene = eqx.tree_at(lambda s: s.layers[0].pattern, scene, scene.layers[0].pattern.covering([190e-6, 100e-6]))
    value = eqx.filter_jit(lambda s, x: wm.visibility(_design(s, x)))
    grad = eqx.filter_jit(jax.grad(lambda x, s: wm.visibility(_design(s, x))))
    rng = np.random.default_rng(10)
    steps = np.array([2e-9, 2e-9, 2e-5, 2e-8, 2e-8])
    scene32 = jax.tree_util.tree_map(lambda a: a.astype(jnp.float32) if eqx.is_inexact_array(a) else a, scene)
    for trial in range(3):
        x = np.array([rng.uniform(110e-6, 180e-6), rng.uniform(50e-6, 95e-6), rng.uniform(-0.4, 0.4),
                      rng.uniform(-30e-6, 30e-6), rng.uniform(-30e-6, 30e-6)])
        g = np.asarray(grad(jnp.asarray(x), scene))
        v = float(value(scene, jnp.asarray(x)))
        for i, name in enumerate(PARAMS):
            def f(t, i=i):
                y = x.copy()
                y[i] = t
                return float(value(scene, jnp.asarray(y)))

            fd = central_difference(f, x[i], steps[i])
            if name in ("ox", "oy"):
                # A translation of one infinite lattice only moves the moiré: V does not depend on the offset.
                scale = v / 100e-6
                print(f"design {trial}: dV/d{name} {g[i]:.3e} (FD {fd:.3e}) vs V/pitch {scale:.3e}")
                assert abs(g[i]) <= 1e-6 * scale and abs(fd) <= 1e-6 * scale
            else:
                print(f"design {trial}: V {v:.4f}, dV/d{name} {g[i]:.6e} (FD {fd:.6e})")
                assert abs(g[i] - fd) <= 1e-3 * abs(fd)
        if trial < 2:
            _, jvp = jax.jvp(lambda p: value(scene, jnp.asarray(x).at[0].set(p)), (x[0],), (1.0,))
            fd0 = central_difference(lambda t: float(value(scene, jnp.asarray(x).at[0].set(t))), x[0], steps[0])
            assert abs(float(jvp) - fd0) <= 1e-3 * abs(fd0)
            g32 = np.asarray(grad(jnp.asarray(x, jnp.float32), scene32))
            fd = [central_difference(lambda t, i=i: float(value(scene, jnp.asarray(x).at[i].set(t))), x[i],
                                     steps[i]) for i in range(3)]
            print(f"float32 gradient {g32[:3]} vs float64 FD {fd}")
            np.testing.assert_allclose(g32[:3], fd, rtol=1e-3)


def test_forward_and_reverse_mode_are_the_same_derivative_of_the_visibility():
    """jacfwd and grad of V over (px, angle) of the default stack at px = 89 µm, angle = 13.5°: the two modes are
    exact derivatives of one function, so they agree to rounding, and both match the central difference. (Forward
    mode was 0.5-1.3 % off here, some components' tangents wholly wrong, while reverse mode was right: the triangle
    kernel's choice of its largest phase gap, made again in several fusions, differed on a singular line;
    tests/test_triangle.py.)"""
    scene = wm.default_scene()

    def v(x, s):
        s = eqx.tree_at(lambda t: t.layers[0].pattern.pitch, s, s.layers[0].pattern.pitch.at[0].set(x[0]))
        return wm.visibility(eqx.tree_at(lambda t: t.layers[0].pattern.angle, s, x[1]))

    x = jnp.asarray([89e-6, 0.3 * np.pi / 4])
    reverse = np.asarray(eqx.filter_jit(jax.grad(v))(x, scene))
    forward = np.asarray(eqx.filter_jit(jax.jacfwd(v))(x, scene))
    value = eqx.filter_jit(v)
    fd = [central_difference(lambda t, i=i: float(value(x.at[i].set(t), scene)), float(x[i]), h)
          for i, h in enumerate((2e-10, 2e-6))]
    print(f"dV/d(px, angle): reverse {reverse}, forward {forward}, FD {fd}")
    np.testing.assert_allclose(forward, reverse, rtol=1e-9)
    np.testing.assert_allclose(reverse, fd, rtol=1e-6)


def test_visibility_is_smooth_on_a_fine_grid_of_angles():
    """Second differences of V over the ITO angle fall as h² (C²): halving the step divides them by ~4, at 3
    angles; the landscape's slope from differences matches the gradient."""
    scene = wm.default_scene()
    value = eqx.filter_jit(lambda s, a: wm.visibility(eqx.tree_at(lambda t: t.layers[0].pattern.angle, s, a)))
    slope = eqx.filter_jit(jax.grad(lambda a, s: wm.visibility(eqx.tree_at(lambda t: t.layers[0].pattern.angle,
                                                                             s, a))))
    for a0 in np.radians([3.0, 11.0, 27.0]):
        second = []
        for h in (2e-3, 1e-3):
            v = [float(value(scene, jnp.asarray(a0 + k * h))) for k in (-1, 0, 1)]
            second.append(abs(v[2] - 2 * v[1] + v[0]))
        ratio = second[0] / second[1]
        d = (float(value(scene, jnp.asarray(a0 + 1e-5))) - float(value(scene, jnp.asarray(a0 - 1e-5)))) / 2e-5
        print(f"angle {np.degrees(a0):.1f} deg: second differences ratio {ratio:.3f}, slope {d:.5f} vs "
              f"{float(slope(jnp.asarray(a0), scene)):.5f}")
        assert 3.6 < ratio < 4.4
        assert abs(float(slope(jnp.asarray(a0), scene)) - d) <= 1e-4 * max(abs(d), 1e-3)


def _first_order_visibility(alpha, scene, orders=6):
    """Beat-frequency theory in plain numpy for the default stack with its ITO rotated by ``alpha``: every beat
    ``F = G_ITO(m) + G_OLED(n)`` below the pupil's cutoff (closed-form reciprocal lattices, the OLED as projected on
    the front plane), its first-order contrast from the closed-form rectangle coefficients (the beat against the
    mean field, the OLED harmonic carried across the gap), weighted by Barten's CSF (colour-science) and pooled."""
    import colour

    lam, gap, pupil = 532e-9, 0.5e-3, 3e-3
    px, py, g = 138e-6, 70e-6, 20e-6
    s = L / (L + gap)
    ox, oy, box = 162e-6 * s, 174e-6 * s, 40e-6 * s
    t = complex(np.asarray(scene.layers[0].material.transmission(lam)))
    m1, m2, n1, n2 = np.meshgrid(*(np.arange(-orders, orders + 1),) * 2, *(np.arange(-8, 9),) * 2, indexing="ij")
    c, si = np.cos(alpha), np.sin(alpha)
    fx = c * m1 / px - si * m2 / py + n1 / ox
    fy = si * m1 / px + c * m2 / py + n2 / oy
    f = np.hypot(fx, fy)
    fill_i, fill_o = (px - g) * (py - g) / (px * py), box**2 / (ox * oy)
    ci = fill_i * np.sinc(m1 * (px - g) / px) * np.sinc(m2 * (py - g) / py)
    co = fill_o * np.sinc(n1 * box / ox) * np.sinc(n2 * box / oy)
    h = np.exp(-1j * np.pi * lam * gap * ((n1 / ox) ** 2 + (n2 / oy) ** 2))  # the OLED harmonic across the gap
    m0 = (1 + (t - 1) * fill_i) * fill_o
    a = (t - 1) * ci * co
    intensity = a * h * np.conj(m0) + m0 * np.conj(a * np.conj(h))  # the beats at +F and -F, against the mean
    contrast = 2 * np.abs(intensity) / abs(m0) ** 2
    keep = (f < pupil / (2 * lam * L)) & ~((m1 == 0) & (m2 == 0)) & ~((n1 == 0) & (n2 == 0))
    u = f[keep] * L * np.pi / 180
    d = 3.0
    sens = colour.contrast.contrast_sensitivity_function_Barten1999(
        u, sigma=colour.contrast.sigma_Barten1999(0.5 / 60, 0.08 / 60, d), X_0=10.0,
        E=colour.contrast.retinal_illuminance_Barten1999(100.0, d))
    return float(np.sqrt(np.sum((sens * contrast[keep]) ** 2) / 2))


def test_visibility_minima_over_angle_are_where_the_beats_leave_the_csf_band():
    """The default stack with its ITO rotated: beat-frequency theory (plain numpy, first order) puts the minima of
    the CSF-weighted beats at 0° (by symmetry), ~15° and ~40°, where the strong beats move to frequencies the eye
    is least sensitive to, with a maximum between. The library's landscape has a local minimum within 2° of each
    of the 3 (its exact spectrum adds finer structure: the OLED sidebands the first order leaves out). The eye has
    the theory's sharp pupil: with the default soft edge (0.2 mm) the landscape is smoother and its second minimum
    a broad one at 19.5°, away from the first order's 15°."""
    base = wm.default_scene()
    scene = base.rebuilt(eye=wm.Eye(base.eye.pupil_diameter, base.eye.focus_distance, pupil_edge=0.0))
    alphas = np.radians(np.arange(-10.0, 45.01, 0.5))
    v = wm.sweep(scene, **{"layers[0].pattern.angle": alphas})
    theory = np.array([_first_order_visibility(a, scene) for a in alphas])

    def minima(x):
        return [i for i in range(1, len(x) - 1) if x[i] < x[i - 1] and x[i] < x[i + 1]]

    predicted, found = minima(theory), minima(v)
    print("theory minima (deg):", np.degrees(alphas[predicted]).tolist(), "library minima (deg):",
          np.degrees(alphas[found]).tolist())
    assert len(predicted) == 3
    for i in predicted:
        nearest = min(found, key=lambda j: abs(j - i))
        print(f"theory minimum {np.degrees(alphas[i]):.1f} deg (V1 {theory[i]:.3f}); library minimum "
              f"{np.degrees(alphas[nearest]):.1f} deg (V {v[nearest]:.3f})")
        assert abs(alphas[nearest] - alphas[i]) <= np.radians(2.0)
    # Both put the worst angle between the two nonzero minima (the strong beats cross the CSF's peak there).
    inner = (alphas > alphas[predicted[1]]) & (alphas < alphas[predicted[2]])
    assert abs(alphas[inner][np.argmax(v[inner])] - alphas[inner][np.argmax(theory[inner])]) <= np.radians(2.0)
