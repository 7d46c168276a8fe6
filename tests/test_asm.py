"""Angular-spectrum propagation against closed forms, identities and float32/float64 cross-checks."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import centred, fresnel_rect_1d, plane_phase, rel_l2, remove_global_phase

import wavemoire as wm


def gaussian_beam(x, y, z, w0, wavelength):
    """Paraxial Gaussian beam (e^{+ikz} convention): w(z), R(z) and the Gouy phase, written out."""
    k = 2 * np.pi / wavelength
    zr = np.pi * w0**2 / wavelength
    w = w0 * np.sqrt(1 + (z / zr) ** 2)
    inv_r = z / (z**2 + zr**2)  # 1/R(z), finite at z = 0
    gouy = np.arctan(z / zr)
    r2 = x[None, :] ** 2 + y[:, None] ** 2
    return (w0 / w) * np.exp(-r2 / w**2) * np.exp(1j * (k * r2 * inv_r / 2 - gouy)) * plane_phase(z, wavelength)


@pytest.mark.parametrize("ratio", [0.1, 1.0, 10.0])
def test_gaussian_beam_closed_form(ratio):
    lam, w0, n, dx = 500e-9, 100e-6, 512, 20e-6
    x = centred(n, dx)
    zr = np.pi * w0**2 / lam
    u0 = gaussian_beam(x, x, 0.0, w0, lam)
    z = ratio * zr
    got = wm.asm(jnp.asarray(u0), dx, lam, z, carrier=True)
    assert got.dtype == jnp.complex128
    assert rel_l2(got, gaussian_beam(x, x, z, w0, lam)) <= 1e-4


def square_aperture_field(x, a, lam, z):
    return plane_phase(z, lam) * fresnel_rect_1d(x, a, lam, z)[:, None] * fresnel_rect_1d(x, a, lam, z)[None, :]


def test_square_aperture_fresnel_integrals():
    # Fresnel number 0.5 aperture at 1 m: the Fresnel approximation errs by < 2e-4 rad inside the 16 mm window.
    lam, a, n, dx, z = 500e-9, 1e-3, 2048, 8e-6, 1.0
    u = wm.rect_aperture((n, n), dx, a, dtype=jnp.float64)
    got = np.asarray(wm.asm(u, dx, lam, z, carrier=True))
    x = centred(n, dx)
    ref = square_aperture_field(x, a, lam, z)
    assert rel_l2(abs(got) ** 2, abs(ref) ** 2) <= 1e-2
    # Complex field where the samples resolve the kernel (local frequency <= 1/4 of Nyquist).
    m = np.abs(x) <= 3e-3
    assert rel_l2(got[np.ix_(m, m)], ref[np.ix_(m, m)]) <= 1e-3


def grating(n, period_samples, depth=0.5):
    j = np.arange(n)
    return (1 + depth * np.cos(2 * np.pi * j / period_samples))[None, :] * np.ones((n, 1))


@pytest.mark.parametrize("half", [False, True])
def test_talbot_self_image(half):
    lam, period, n = 500e-9, 20e-6, 256
    dx = period / 16
    zt = lam / (1 - np.sqrt(1 - lam**2 / period**2))  # exact Talbot distance of a cosine grating
    u = jnp.asarray(grating(n, 16), jnp.complex128)
    out = wm.asm(u, dx, lam, zt / 2 if half else zt, periodic=True)
    expected = np.abs(np.roll(np.asarray(u), 8, axis=-1) if half else np.asarray(u)) ** 2
    assert rel_l2(abs(out) ** 2, expected) <= 1e-6


def test_parseval_unfiltered_float32():
    rng = np.random.default_rng(0)
    n, dx, lam = 256, 1e-6, 500e-9  # every DFT frequency propagates: sqrt(2)/(2 dx) < 1/λ
    u = jnp.asarray(rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)), jnp.complex64)
    out = wm.asm(u, dx, lam, 3e-4, bandlimit=False, periodic=True)
    assert out.dtype == jnp.complex64
    e_in, e_out = float(jnp.sum(jnp.abs(u) ** 2)), float(jnp.sum(jnp.abs(out) ** 2))
    assert abs(e_out - e_in) / e_in <= 1e-6
    # Zero-padded (linear) propagation of a beam that stays inside the window conserves energy too.
    x = centred(n, 4e-6)
    g = jnp.asarray(gaussian_beam(x, x, 0.0, 60e-6, lam), jnp.complex64)
    out = wm.asm(g, 4e-6, lam, 5e-3, bandlimit=False)
    e_in, e_out = float(jnp.sum(jnp.abs(g) ** 2)), float(jnp.sum(jnp.abs(out) ** 2))
    assert abs(e_out - e_in) / e_in <= 1e-6


@pytest.mark.parametrize("dtype, tol", [(jnp.complex128, 1e-10), (jnp.complex64, 2e-5)])
@pytest.mark.parametrize("periodic", [False, True])
def test_round_trip_identity(dtype, tol, periodic):
    n, dx, lam, z = 256, 4e-6, 532e-9, 1e-2
    x = centred(n, dx)
    # A tilted, diverging Gaussian: complex, spectrally compact, and 5 beam radii inside the window after 1 cm.
    u = gaussian_beam(x, x, 0.0, 80e-6, lam) * np.exp(2j * np.pi * (3e3 * x[None, :] + 2e7 * x[:, None] ** 2))
    u = jnp.asarray(u, dtype)
    back = wm.asm(wm.asm(u, dx, lam, z, periodic=periodic), dx, lam, -z, periodic=periodic)
    assert back.dtype == dtype
    assert rel_l2(back, u) <= tol


def test_float32_at_two_metres_matches_float64():
    n, dx, lam, z = 1024, 4e-6, 532e-9, 2.0
    u = wm.circular_aperture((n, n), dx, 1.5e-3, dtype=jnp.float64) * np.exp(
        2j * np.pi * 2e3 * centred(n, dx)[None, :]
    )
    ref = np.asarray(wm.asm(jnp.asarray(u, jnp.complex128), dx, lam, z))
    got = wm.asm(jnp.asarray(u, jnp.complex64), jnp.float32(dx), jnp.float32(lam), jnp.float32(z))
    assert got.dtype == jnp.complex64
    assert rel_l2(remove_global_phase(np.asarray(got, np.complex128), ref), ref) <= 1e-3


def test_asm_equals_fresnel_transfer_paraxially():
    # A smooth, narrow-band field: both kernels must agree to the paraxial error (λ f)^4 k z / 8 ~ 1e-7.
    n, dx, lam, z = 256, 10e-6, 633e-9, 0.05
    x = centred(n, dx)
    u = jnp.asarray(gaussian_beam(x, x, 0.0, 200e-6, lam))
    assert rel_l2(wm.asm(u, dx, lam, z), wm.fresnel_transfer(u, dx, lam, z)) <= 1e-5
