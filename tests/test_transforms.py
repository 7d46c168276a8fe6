"""jit, vmap and batching: transformed kernels equal plain Python loops; sweeps compile once."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import centred, rel_l2

import wavemoire as wm


def beam(n=64, dx=4e-6, dtype=jnp.complex128):
    x = centred(n, dx)
    env = np.exp(-(x[None, :] ** 2 + (x[:, None] - 2e-5) ** 2) / (50e-6) ** 2)
    return jnp.asarray(env * np.exp(2j * np.pi * 4e3 * x[None, :]), dtype)


KERNELS = {
    "asm": lambda u, lam, z: wm.asm(u, 4e-6, lam, z),
    "fresnel_transfer": lambda u, lam, z: wm.fresnel_transfer(u, 4e-6, lam, z),
    "fresnel": lambda u, lam, z: wm.fresnel(u, 4e-6, lam, z)[0],
    "fresnel_zoom": lambda u, lam, z: wm.fresnel_zoom(u, 4e-6, lam, z, dx_out=3e-6, shape_out=(40, 48)),
}
LAMS = jnp.asarray([473e-9, 532e-9, 632e-9])
ZS = jnp.asarray([0.004, 0.01, 0.02, -0.03])


@pytest.mark.parametrize("name", KERNELS)
@pytest.mark.parametrize("dtype", [jnp.complex64, jnp.complex128])
def test_vmap_over_wavelength_and_distance_equals_loop(name, dtype):
    f, u = KERNELS[name], beam(dtype=dtype)
    by_lam = jax.vmap(f, in_axes=(None, 0, None))(u, LAMS, 0.01)
    by_z = jax.vmap(f, in_axes=(None, None, 0))(u, 532e-9, ZS)
    single = jax.jit(f)  # the loop calls one compiled kernel per value (eager dispatch is slow, not different)
    for i, lam in enumerate(LAMS):
        assert rel_l2(by_lam[i], single(u, lam, 0.01)) <= 1e-6
    for i, z in enumerate(ZS):
        assert rel_l2(by_z[i], single(u, 532e-9, z)) <= 1e-6
    # Batch axes as array arguments (no vmap) give the same answer as vmap.
    if name != "fresnel_zoom":
        assert rel_l2(f(jnp.broadcast_to(u, (3,) + u.shape), LAMS, 0.01), by_lam) <= 1e-6
        assert rel_l2(f(u, 532e-9, ZS), by_z) <= 1e-6


@pytest.mark.parametrize("name", KERNELS)
def test_jit_equals_eager(name):
    f, u = KERNELS[name], beam()
    assert rel_l2(jax.jit(f)(u, 532e-9, 0.015), f(u, 532e-9, 0.015)) <= 1e-12


@pytest.mark.parametrize("name", KERNELS)
def test_sweep_of_16_distances_compiles_once(name):
    def kernel(u, z):
        return KERNELS[name](u, 532e-9, z)

    f = jax.jit(eqx.debug.assert_max_traces(kernel, max_traces=1))
    u = beam()
    outs = [f(u, z) for z in np.linspace(0.005, 0.05, 16)]
    assert all(np.all(np.isfinite(np.asarray(o))) for o in outs)
    # The same sweep as one vmapped call traces once too.
    jax.jit(jax.vmap(eqx.debug.assert_max_traces(kernel, max_traces=1), in_axes=(None, 0)))(
        u, jnp.linspace(0.005, 0.05, 16))


def test_batched_field_and_parameters_broadcast():
    u = jnp.stack([beam(), 2 * beam()])  # (2, n, n)
    out = wm.asm(u, 4e-6, 532e-9, jnp.asarray([0.01, 0.02]))
    assert rel_l2(out[1], 2 * wm.asm(beam(), 4e-6, 532e-9, 0.02)) <= 1e-12
    v, d2 = wm.fresnel(u, 4e-6, jnp.asarray([500e-9, 600e-9]), 0.05)
    np.testing.assert_allclose(np.asarray(d2), np.asarray([500e-9, 600e-9]) * 0.05 / (64 * 4e-6), rtol=1e-14)
