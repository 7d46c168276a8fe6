"""Textured facets, analytic route: against brute-force quadrature, and exact shared-edge cancellation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import centred, triangle_quadrature

import wavemoire as wm

LAM = 0.5e-6
# A smooth texture in UV metres: mean 1, two cosines of 6 µm and 9 µm period (a few cycles across a facet).
COEF = np.array([1.0, 0.25, 0.25, 0.1j, -0.1j])
FREQ = np.array([[0.0, 0.0], [1 / 6e-6, 0.0], [-1 / 6e-6, 0.0], [0.0, 1 / 9e-6], [0.0, -1 / 9e-6]])


def texture(s):
    return np.sum(COEF[None, :] * np.exp(2j * np.pi * s @ FREQ.T), axis=-1)


def brute_force(vertices, uv, fx, fy, illumination, m=120):
    """a (n·k / w) ∫_T t(s(r)) exp(i2π ĉ·r/λ) exp(-i2π k·r) dS by quadrature (numpy)."""
    bary, w = triangle_quadrature(m)
    area = np.linalg.norm(np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])) / 2
    r, s = bary @ vertices, bary @ uv
    c = np.asarray(illumination, float) / np.linalg.norm(illumination)
    n = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
    n = n / np.linalg.norm(n) * np.sign(n[2])
    g = texture(s) * np.exp(2j * np.pi * r @ c / LAM) * w * area
    out = np.zeros(fx.shape, complex)
    for idx in np.ndindex(fx.shape):
        kz = np.sqrt(1 / LAM**2 - fx[idx] ** 2 - fy[idx] ** 2)
        k = np.array([fx[idx], fy[idx], kz])
        out[idx] = (n @ k / kz) * np.sum(g * np.exp(-2j * np.pi * r @ k)) if n @ k > 0 else 0
    return out


@pytest.mark.parametrize("theta, illumination", [(35, (0, 0, 1)), (50, (0.1, 0.0, 1.0))])
def test_analytic_texture_matches_brute_force(theta, illumination):
    th = np.deg2rad(theta)
    local = np.array([[-6e-6, -5e-6], [7e-6, -4e-6], [1e-6, 8e-6]])  # (x̂, ŷ) in the facet plane = UV metres
    vertices = np.stack([local[:, 0], local[:, 1] * np.cos(th), local[:, 1] * np.sin(th) + 2e-6], axis=-1)
    f = np.linspace(-0.6, 0.6, 9) / LAM
    fx, fy = np.meshgrid(f, f)
    got = np.asarray(wm.textured_facet_spectrum(jnp.asarray(vertices), jnp.asarray(local), fx, fy, LAM,
                                                COEF, FREQ, illumination=illumination))
    ref = brute_force(vertices, local, fx, fy, illumination)
    assert np.linalg.norm(got - ref) / np.linalg.norm(ref) <= 2e-3
    assert np.max(np.abs(got - ref)) <= 1e-6 * np.max(np.abs(ref))  # in fact far better than the bar


def test_shared_edges_cancel_exactly():
    # Two facets with a continuous texture tiling a rectangle: the sum is the textured rectangle's closed form,
    # Σ c_m a b sinc(a (fx - g_mx)) sinc(b (fy - g_my)), with no line defect along the diagonal.
    a, b = 12e-6, 8e-6
    mesh = wm.flat_rectangle(a, b, 1, 1)
    faces, uv, _ = wm.face_arrays(mesh)
    f = centred(48, 1 / (48 * 0.5e-6))
    fx, fy = np.meshgrid(f, f)
    total = sum(np.asarray(wm.textured_facet_spectrum(jnp.asarray(faces[i]), jnp.asarray(uv[i]), fx, fy, LAM,
                                                      COEF, FREQ)) for i in range(2))
    ref = sum(cm * a * b * np.sinc(a * (fx - g[0])) * np.sinc(b * (fy - g[1])) for cm, g in zip(COEF, FREQ))
    ref = np.where(fx**2 + fy**2 < 1 / LAM**2, ref, 0)
    assert np.max(np.abs(total - ref)) <= 1e-10 * a * b


def test_uniform_texture_is_the_uniform_facet_and_gradients_are_finite():
    th = np.deg2rad(20)
    local = np.array([[0.0, 0.0], [9e-6, 1e-6], [2e-6, 7e-6]])
    vertices = np.stack([local[:, 0], local[:, 1] * np.cos(th), local[:, 1] * np.sin(th)], axis=-1)
    f = np.linspace(-1.2e6, 1.2e6, 7)
    fx, fy = np.meshgrid(f, f)
    uniform = wm.facet_spectrum(jnp.asarray(vertices), fx, fy, LAM)
    textured = wm.textured_facet_spectrum(jnp.asarray(vertices), jnp.asarray(local), fx, fy, LAM, jnp.ones(1),
                                          jnp.zeros((1, 2)))
    np.testing.assert_allclose(np.asarray(textured), np.asarray(uniform), atol=1e-12 * float(jnp.max(jnp.abs(uniform))))
    g = jax.grad(lambda v: jnp.sum(jnp.abs(wm.textured_facet_spectrum(v, jnp.asarray(local), fx, fy, LAM, COEF,
                                                                      FREQ)) ** 2))(jnp.asarray(vertices))
    assert np.all(np.isfinite(np.asarray(g)))


def sampled_texture(n, extent=16e-6, center=0.5e-6):
    d = extent / n
    c = centred(n, d) + center
    u, v = np.meshgrid(c, c)
    return texture(np.stack([u, v], -1).reshape(-1, 2)).reshape(n, n), d


def tilted_textured_facet(theta=35):
    th = np.deg2rad(theta)
    local = np.array([[-6e-6, -5e-6], [7e-6, -4e-6], [1e-6, 8e-6]])
    vertices = np.stack([local[:, 0], local[:, 1] * np.cos(th), local[:, 1] * np.sin(th) + 2e-6], axis=-1)
    return vertices, local


def test_nufft_route_matches_brute_force():
    vertices, local = tilted_textured_facet()
    f = np.linspace(-0.6, 0.6, 9) / LAM
    fx, fy = np.meshgrid(f, f)
    ref = brute_force(vertices, local, fx, fy, (0, 0, 1))
    tex, d = sampled_texture(256)
    got = np.asarray(wm.sampled_facet_spectrum(jnp.asarray(vertices), jnp.asarray(local), fx, fy, LAM, tex, d,
                                               (0.5e-6, 0.5e-6), method="nufft", eps=1e-10))
    assert np.linalg.norm(got - ref) / np.linalg.norm(ref) <= 2e-3  # measured 4.6e-4 (rasterisation-limited)


def test_fft_route_error_falls_with_padding():
    vertices, local = tilted_textured_facet()
    f = np.linspace(-0.6, 0.6, 9) / LAM
    fx, fy = np.meshgrid(f, f)
    ref = brute_force(vertices, local, fx, fy, (0, 0, 1))
    tex, d = sampled_texture(256)
    err = {}
    for pad in (2, 8):
        got = np.asarray(wm.sampled_facet_spectrum(jnp.asarray(vertices), jnp.asarray(local), fx, fy, LAM, tex, d,
                                                   (0.5e-6, 0.5e-6), method="fft", pad=pad))
        err[pad] = np.linalg.norm(got - ref) / np.linalg.norm(ref)
    assert err[8] < err[2] and err[8] <= 5e-3  # linear interpolation of the padded FFT (measured 1.5e-3)


def test_cubic_interpolation_of_the_fft_route():
    # Keys' cubic convolution is exact for quadratics and third-order accurate: on samples of a smooth periodic
    # function it beats linear interpolation by orders of magnitude.
    from wavemoire.facets.texture import cubic_wrap

    m = 64
    j = np.arange(m)
    grid = np.exp(2j * np.pi * (3 * j[:, None] + 2 * j[None, :]) / m) + 0.5 * np.cos(2 * np.pi * j[:, None] / m)
    rng = np.random.default_rng(0)
    iy, ix = rng.uniform(0, m, 200), rng.uniform(0, m, 200)
    exact = np.exp(2j * np.pi * (3 * iy + 2 * ix) / m) + 0.5 * np.cos(2 * np.pi * iy / m)
    cubic = np.asarray(cubic_wrap(jnp.asarray(grid), jnp.asarray(iy), jnp.asarray(ix)))
    assert np.max(np.abs(cubic - exact)) <= 2e-3
    # On a facet: against the exact DTFT of the same rasterised texture (the NUFFT route), cubic at pad 4 is closer
    # than linear at pad 4.
    vertices, local = tilted_textured_facet()
    f = np.linspace(-0.6, 0.6, 9) / LAM
    fx, fy = np.meshgrid(f, f)
    tex, d = sampled_texture(128)
    args = (jnp.asarray(vertices), jnp.asarray(local), fx, fy, LAM, tex, d, (0.5e-6, 0.5e-6))
    exact = np.asarray(wm.sampled_facet_spectrum(*args, method="nufft", eps=1e-12))
    err = {order: np.linalg.norm(np.asarray(wm.sampled_facet_spectrum(*args, method="fft", pad=4, order=order))
                                 - exact) / np.linalg.norm(exact) for order in (1, 3)}
    assert err[3] <= 0.2 * err[1]


def test_sampled_texture_bad_input():
    vertices, local = tilted_textured_facet()
    tex, d = sampled_texture(16)
    with pytest.raises(ValueError, match=r"sampled_facet_spectrum: method must be one of"):
        wm.sampled_facet_spectrum(jnp.asarray(vertices), jnp.asarray(local), 0.0, 0.0, LAM, tex, d, method="spline")
    with pytest.raises(ValueError, match=r"sampled_facet_spectrum: order must be 0, 1 or 3"):
        wm.sampled_facet_spectrum(jnp.asarray(vertices), jnp.asarray(local), 0.0, 0.0, LAM, tex, d, method="fft",
                                  order=2)
    with pytest.raises(ValueError, match=r"sampled_facet_spectrum: texture_dx must be finite and > 0"):
        wm.sampled_facet_spectrum(jnp.asarray(vertices), jnp.asarray(local), 0.0, 0.0, LAM, tex, -d)


def test_one_interface_three_methods_agree():
    vertices, local = tilted_textured_facet()
    tex = wm.FourierTexture(jnp.asarray(COEF), jnp.asarray(FREQ))
    f = np.linspace(-0.5, 0.5, 7) / LAM
    fx, fy = np.meshgrid(f, f)
    analytic = np.asarray(wm.textured_facet(jnp.asarray(vertices), local, fx, fy, LAM, tex, method="analytic"))
    nufft = np.asarray(wm.textured_facet(jnp.asarray(vertices), local, fx, fy, LAM, tex, method="nufft", texels=256))
    fft = np.asarray(wm.textured_facet(jnp.asarray(vertices), local, fx, fy, LAM, tex, method="fft", texels=256,
                                       pad=8))
    scale = np.linalg.norm(analytic)
    assert np.linalg.norm(nufft - analytic) / scale <= 2e-3
    assert np.linalg.norm(fft - analytic) / scale <= 5e-3
    np.testing.assert_allclose(np.asarray(tex(local)), texture(local), atol=1e-12)  # the texture's own values
    with pytest.raises(ValueError, match=r"textured_facet: method must be one of"):
        wm.textured_facet(jnp.asarray(vertices), local, fx, fy, LAM, tex, method="cubic")
