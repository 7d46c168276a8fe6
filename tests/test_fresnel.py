"""Fresnel kernels (transfer function, single FFT, chirp-z) against Fresnel integrals and direct sums."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import centred, fresnel_rect_1d, plane_phase, rel_l2

import wavemoire as wm


def square_field(xo, yo, a, lam, z):
    return plane_phase(z, lam) * fresnel_rect_1d(yo, a, lam, z)[:, None] * fresnel_rect_1d(xo, a, lam, z)[None, :]


def direct_fresnel(u, dy, dx, lam, z, yo, xo):
    """The Fresnel sum written out: exp(ikz)/(iλz) Σ u(x1) exp(iπ|x2 - x1|²/(λz)) dx dy, evaluated at (yo, xo)."""
    u = np.asarray(u, np.complex128)
    y1, x1 = centred(u.shape[0], dy), centred(u.shape[1], dx)
    ky = np.exp(1j * np.pi * (yo[:, None] - y1[None, :]) ** 2 / (lam * z))
    kx = np.exp(1j * np.pi * (xo[:, None] - x1[None, :]) ** 2 / (lam * z))
    return plane_phase(z, lam) / (1j * lam * z) * dx * dy * (ky @ u @ kx.T)


def test_fresnel_transfer_square_aperture():
    lam, a, n, dx, z = 500e-9, 1e-3, 1024, 4e-6, 0.2
    u = wm.rect_aperture((n, n), dx, a, dtype=jnp.float64)
    got = np.asarray(wm.fresnel_transfer(u, dx, lam, z, carrier=True))
    x = centred(n, dx)
    ref = square_field(x, x, a, lam, z)
    assert rel_l2(abs(got) ** 2, abs(ref) ** 2) <= 1e-2
    m = np.abs(x) <= 1e-3  # where the samples resolve the kernel's local frequency
    assert rel_l2(got[np.ix_(m, m)], ref[np.ix_(m, m)]) <= 1e-3


def test_sft_square_aperture():
    lam, a, n, dx, z = 500e-9, 1e-3, 1024, 5e-6, 1.0  # N dx² = 2.6e-8 <= λz = 5e-7
    u = wm.rect_aperture((n, n), dx, a, dtype=jnp.float64)
    got, dx2 = wm.fresnel(u, dx, lam, z, carrier=True)
    assert np.isclose(float(dx2), lam * z / (n * dx), rtol=1e-14)
    x2 = centred(n, float(dx2))
    ref = square_field(x2, x2, a, lam, z)
    got = np.asarray(got)
    assert rel_l2(abs(got) ** 2, abs(ref) ** 2) <= 1e-2
    m = np.abs(x2) <= 3e-3
    assert rel_l2(got[np.ix_(m, m)], ref[np.ix_(m, m)]) <= 1e-3


def test_zoom_square_aperture_magnified_view():
    # A 3 mm window at 12 µm pitch (8x finer than the SFT's) straight from the chirp-z transform.
    lam, a, n, dx, z = 500e-9, 1e-3, 512, 5e-6, 1.0
    u = wm.rect_aperture((n, n), dx, a, dtype=jnp.float64)
    got = np.asarray(wm.fresnel_zoom(u, dx, lam, z, dx_out=12e-6, shape_out=(251, 251), carrier=True))
    xo = centred(251, 12e-6)
    assert rel_l2(got, square_field(xo, xo, a, lam, z)) <= 1e-3


@pytest.mark.parametrize("z", [0.35, -0.35])
def test_sft_equals_direct_sum(z):
    rng = np.random.default_rng(1)
    ny, nx, dy, dx, lam = 48, 64, 6e-6, 5e-6, 600e-9
    u = rng.normal(size=(ny, nx)) + 1j * rng.normal(size=(ny, nx))
    got, d2 = wm.fresnel(jnp.asarray(u), (dy, dx), lam, z, carrier=True)
    d2 = np.asarray(d2)
    assert d2.shape == (2,)
    np.testing.assert_allclose(d2, [lam * abs(z) / (ny * dy), lam * abs(z) / (nx * dx)], rtol=1e-14)
    ref = direct_fresnel(u, dy, dx, lam, z, centred(ny, d2[0]), centred(nx, d2[1]))
    assert rel_l2(got, ref) <= 1e-12


@pytest.mark.parametrize("n", [64, 63])
def test_sft_round_trip(n):
    rng = np.random.default_rng(2)
    u = jnp.asarray(rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)))
    dx, lam, z = 4e-6, 532e-9, 0.05
    v, d2 = wm.fresnel(u, dx, lam, z)
    back, d3 = wm.fresnel(v, d2, lam, -z, check=False)  # the output grid is the input chirp's Nyquist limit
    assert np.isclose(float(d3), dx, rtol=1e-14)
    assert rel_l2(back, u) <= 1e-12


@pytest.mark.parametrize(
    "z, shape_out, dx_out, offset",
    [
        (0.2, (40, 56), (7e-6, 9e-6), (1.2e-4, -3.1e-4)),
        (-0.2, (33, 33), 11e-6, (0.0, 2e-4)),
        (0.5, (64, 80), 3e-6, (-5e-4, 4e-4)),
    ],
)
def test_zoom_equals_direct_evaluation(z, shape_out, dx_out, offset):
    rng = np.random.default_rng(3)
    ny, nx, dy, dx, lam = 50, 64, 5e-6, 4e-6, 633e-9
    u = rng.normal(size=(ny, nx)) + 1j * rng.normal(size=(ny, nx))
    got = wm.fresnel_zoom(jnp.asarray(u), (dy, dx), lam, z, dx_out=dx_out, shape_out=shape_out, center=offset,
                          carrier=True)
    d2 = np.broadcast_to(np.asarray(dx_out, float), (2,))
    yo = offset[0] + centred(shape_out[0], d2[0])
    xo = offset[1] + centred(shape_out[1], d2[1])
    ref = direct_fresnel(u, dy, dx, lam, z, yo, xo)
    assert got.shape == shape_out
    assert np.max(np.abs(np.asarray(got) - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_zoom_at_sft_pitch_equals_sft_float32():
    rng = np.random.default_rng(4)
    n, dx, lam, z = 128, 4e-6, 532e-9, 0.1
    u = jnp.asarray(rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)), jnp.complex64)
    v, d2 = wm.fresnel(u, dx, lam, z)
    w = wm.fresnel_zoom(u, dx, lam, z, dx_out=d2, check=False)
    assert v.dtype == w.dtype == jnp.complex64
    assert rel_l2(np.asarray(w, np.complex128), np.asarray(v, np.complex128)) <= 1e-4
