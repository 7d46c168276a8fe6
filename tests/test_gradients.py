"""Gradients of the propagation kernels: finite everywhere and equal to finite differences (float64)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, centred, fd_step

import wavemoire as wm
from wavemoire._numerics import propagation_residual, safe_div, safe_sqrt


def field(n, dx, lam, seed=0):
    rng = np.random.default_rng(seed)
    x = centred(n, dx)
    env = np.exp(-(x[None, :] ** 2 + x[:, None] ** 2) / (n * dx / 5) ** 2)
    return jnp.asarray(env * (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))))


def loss_factory(kernel, u, dx, **kw):
    """A real loss that sees both the intensity and the phase of the output (including the carrier)."""
    rng = np.random.default_rng(7)
    shape = kw.get("shape_out", u.shape)
    w = jnp.asarray(rng.uniform(size=shape))
    t = jnp.asarray(rng.normal(size=shape) + 1j * rng.normal(size=shape))

    def loss(u, lam, z):
        out = kernel(u, dx, lam, z, carrier=True, **kw)
        out = out[0] if isinstance(out, tuple) else out
        return jnp.sum(w * jnp.abs(out) ** 2) + jnp.real(jnp.sum(jnp.conj(t) * out))

    return loss


CASES = [
    # kernel, n, dx, wavelength, z, kwargs
    ("asm", wm.asm, 32, 2e-6, 500e-9, 2e-4, {}),
    ("asm-unfiltered", wm.asm, 32, 2e-6, 500e-9, 2e-4, {"bandlimit": False}),
    # 0.2 µm pitch: the DFT band reaches past 1/λ, so the grid contains the evanescent edge.
    ("asm-evanescent-edge", wm.asm, 32, 0.2e-6, 500e-9, 3e-6, {"bandlimit": False}),
    ("asm-evanescent-edge-bl", wm.asm, 32, 0.2e-6, 500e-9, 3e-6, {}),
    ("asm-periodic", wm.asm, 32, 0.2e-6, 500e-9, 3e-6, {"periodic": True}),
    ("fresnel_transfer", wm.fresnel_transfer, 32, 2e-6, 500e-9, 2e-4, {}),
    ("fresnel", wm.fresnel, 32, 2e-6, 500e-9, 1e-3, {}),
    ("fresnel_zoom", wm.fresnel_zoom, 32, 2e-6, 500e-9, 1e-3, {"dx_out": 5e-6, "shape_out": (24, 20)}),
]


@pytest.mark.parametrize("name, kernel, n, dx, lam, z, kw", CASES, ids=[c[0] for c in CASES])
def test_gradients_match_finite_differences(name, kernel, n, dx, lam, z, kw):
    u = field(n, dx, lam)
    loss = loss_factory(kernel, u, dx, **kw)
    g_u, g_lam, g_z = jax.grad(loss, argnums=(0, 1, 2))(u, jnp.float64(lam), jnp.float64(z))
    assert np.all(np.isfinite(np.asarray(g_u))) and np.isfinite(g_lam) and np.isfinite(g_z)

    # Steps small enough that k·h << 1 for the carrier exp(ikz), kz·h/λ << 1 for the wavelength, and that the
    # samples next to the evanescent edge (1 - s ~ 3e-3 here) stay in the regime where the 4th-order rule holds.
    hz = fd_step(z, 1e-7)
    hl = fd_step(lam, 1e-7)
    fd_z = central_difference(lambda s: loss(u, lam, s), z, hz)
    fd_l = central_difference(lambda s: loss(u, s, z), lam, hl)
    assert abs(float(g_z) - fd_z) <= 1e-4 * abs(fd_z)
    assert abs(float(g_lam) - fd_l) <= 1e-4 * abs(fd_l)

    # Input field: directional derivative along a random complex direction. JAX's gradient of a real loss with
    # respect to u = a + ib is ∂L/∂a - i ∂L/∂b, so the directional derivative is Re(sum(g v)).
    v = field(n, dx, lam, seed=3)
    fd_u = central_difference(lambda e: loss(u + e * v, lam, z), 0.0, 1e-4)
    jvp = float(jnp.real(jnp.sum(g_u * v)))
    assert abs(jvp - fd_u) <= 1e-4 * abs(fd_u)


def test_gradient_finite_with_a_sample_exactly_on_the_evanescent_edge():
    # λ = 2 dx n / k puts the DFT frequency k/(n dx) exactly at 1/λ.
    n, dx = 32, 0.2e-6
    lam = n * dx / 12  # frequency index 12 of 32 sits on the edge
    u = field(n, dx, lam)
    for kw in ({"bandlimit": False, "periodic": True}, {"bandlimit": False}):
        loss = loss_factory(wm.asm, u, dx, **kw)
        grads = jax.grad(loss, argnums=(0, 1, 2))(u, jnp.float64(lam), jnp.float64(2e-6))
        assert all(np.all(np.isfinite(np.asarray(g))) for g in grads)


def test_safe_helpers_have_finite_gradients_at_their_singular_points():
    assert jax.grad(lambda x: safe_sqrt(x))(0.0) == 0.0
    assert np.isfinite(jax.grad(lambda x: safe_sqrt(x))(-1.0))
    assert jax.grad(lambda d: safe_div(1.0, d))(0.0) == 0.0
    phase_grad = jax.grad(lambda s: propagation_residual(s, 1e3)[0])
    for s in (0.0, 0.5, 1.0, 1.5):
        assert np.isfinite(phase_grad(s))


def test_residual_phase_equals_the_plain_formula_in_float64():
    # Independent check of the residual form against 2π z (w - 1/λ), where the plain formula is accurate.
    lam, z = 600e-9, 1e-4
    f = np.linspace(0, 0.99 / lam, 101)
    plain = 2 * np.pi * z * (np.sqrt(1 / lam**2 - f**2) - 1 / lam)
    got, ok = propagation_residual(jnp.asarray((lam * f) ** 2), z / lam)
    assert np.all(np.asarray(ok))
    np.testing.assert_allclose(np.asarray(got), plain, rtol=1e-9, atol=1e-12)
