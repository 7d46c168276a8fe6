"""Thin lens and apertures: Airy focus, exact areas, smoothness of area-weighted edges."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, centred, rel_l2
from scipy.special import j1

import wavemoire as wm


def test_lens_focus_is_airy():
    lam, diam, f, n, dx = 500e-9, 1e-3, 50e-3, 1024, 2e-6
    pupil = wm.circular_aperture((n, n), dx, diam, dtype=jnp.float64)
    lens = wm.thin_lens((n, n), dx, jnp.float64(lam), f)
    focus = wm.asm(pupil * lens, dx, lam, f)
    row = np.abs(np.asarray(focus)[n // 2, n // 2 :]) ** 2
    row = row / row[0]
    r = np.arange(row.size) * dx
    # First zero: the first local minimum of the sampled profile is within one sample of 1.22 λ f / D.
    first_min = next(i for i in range(1, row.size - 1) if row[i] <= row[i - 1] and row[i] <= row[i + 1])
    assert abs(first_min * dx - 1.22 * lam * f / diam) <= dx
    v = np.pi * diam * r / (lam * f)
    airy = np.ones_like(v)
    airy[1:] = (2 * j1(v[1:]) / v[1:]) ** 2
    k = r <= 4 * 1.22 * lam * f / diam  # out to the fourth ring
    np.testing.assert_allclose(row[k], airy[k], atol=1e-3)


def test_thin_lens_phase_closed_form():
    lam, f, dx = 633e-9, 0.2, 3e-6
    t = np.asarray(wm.thin_lens((5, 6), (2 * dx, dx), jnp.float64(lam), f))
    y, x = centred(5, 2 * dx), centred(6, dx)
    ref = np.exp(-1j * np.pi * (x[None, :] ** 2 + y[:, None] ** 2) / (lam * f))
    np.testing.assert_allclose(t, ref, rtol=0, atol=1e-14)


@pytest.mark.parametrize("center", [(0.0, 0.0), (1.3e-6, -0.7e-6)])
def test_rect_aperture_exact_area(center):
    n, dx = 64, 1e-6
    size = (17.3e-6, 9.8e-6)
    t = wm.rect_aperture((n, n), dx, size, center=center, dtype=jnp.float64)
    assert np.isclose(float(jnp.sum(t)) * dx * dx, size[0] * size[1], rtol=1e-12)
    assert float(jnp.min(t)) >= 0 and float(jnp.max(t)) <= 1


@pytest.mark.parametrize("diameter", [5.1e-6, 10.3e-6, 31.7e-6, 200e-6])
@pytest.mark.parametrize("center", [(0.0, 0.0), (0.21e-6, -0.37e-6), (0.5e-6, 0.5e-6)])
def test_circular_aperture_area(diameter, center):
    n, dx = 256, 1e-6
    t = wm.circular_aperture((n, n), dx, diameter, center=center, dtype=jnp.float64)
    area = float(jnp.sum(t)) * dx * dx
    exact = np.pi * diameter**2 / 4
    # The plain tangent-half-plane rule over-counts by (dx/D)²/3; the sagitta-corrected rule must beat it by 3x
    # even at 5 pixels across, and reach 1e-6 for a 200-pixel pupil.
    assert abs(area - exact) / exact <= 0.1 * (dx / diameter) ** 2
    if diameter >= 2e-4:
        assert abs(area - exact) / exact <= 1e-6


def test_circular_aperture_is_smooth_in_diameter_and_centre():
    """Area-weighted edges make the transmittance continuous: small parameter steps give small changes and the
    gradient agrees with finite differences (point sampling would give zero gradient and jumps)."""
    n, dx = 64, 1e-6

    def total(d, cx):
        return jnp.sum(wm.circular_aperture((n, n), dx, d, center=(0.1e-6, cx), dtype=jnp.float64) ** 2)

    d0, c0 = 23.4e-6, 0.3e-6
    g = jax.grad(total, argnums=(0, 1))(d0, c0)
    h = 1e-10
    fd_d = central_difference(lambda d: float(total(d, c0)), d0, h)
    fd_c = central_difference(lambda c: float(total(d0, c)), c0, h)
    assert np.isfinite(g[0]) and np.isfinite(g[1])
    assert abs(g[0] - fd_d) <= 1e-5 * abs(fd_d)
    assert abs(g[1] - fd_c) <= 1e-5 * max(abs(fd_c), abs(fd_d))
    # The circle's own area derivative π D / 2 is what the transmittance sum tracks (to the sagitta error).
    dsum = jax.grad(lambda d: jnp.sum(wm.circular_aperture((n, n), dx, d, dtype=jnp.float64)))(d0)
    assert abs(float(dsum) * dx * dx - np.pi * d0 / 2) <= 0.05 * np.pi * d0 / 2


def test_aperture_gradient_finite_at_the_centre_pixel():
    # A pixel exactly at the circle's centre (r = 0) must not give a NaN gradient.
    g = jax.grad(lambda c: jnp.sum(wm.circular_aperture((9, 9), 1e-6, 2.5e-6, center=(c, 0.0), dtype=jnp.float64)))
    assert np.isfinite(float(g(0.0)))


def test_batched_parameters():
    lam = jnp.asarray([473e-9, 532e-9, 632e-9])
    lens = wm.thin_lens((8, 8), 1e-6, lam, 0.1)
    assert lens.shape == (3, 8, 8)
    for i in range(3):
        assert rel_l2(lens[i], wm.thin_lens((8, 8), 1e-6, lam[i], 0.1)) <= 1e-15
    pupils = wm.circular_aperture((16, 16), 1e-6, jnp.asarray([4e-6, 8e-6]))
    assert pupils.shape == (2, 16, 16)
    rel = wm.rect_aperture((16, 16), 1e-6, jnp.asarray([[4e-6, 6e-6], [8e-6, 2e-6]]))
    assert rel.shape == (2, 16, 16)
