"""Field: the pytree between stages. Its bookkeeping (pitch, path, frame) against the kernels' own conventions and
closed forms; jit, vmap and grad see through it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import centred, plane_phase, rel_l2

import wavemoire as wm

LAM = 532e-9
DE = wm.DEFAULT_EYE_LENGTH


def spot(n=128, dx=4e-6, w=40e-6):
    x = centred(n, dx)
    return np.exp(-((x[None, :] - 2 * dx) ** 2 + x[:, None] ** 2) / w**2).astype(complex)


def test_propagate_tracks_the_carrier_in_the_path():
    u, dx, z1, z2 = spot(), 4e-6, 3e-3, 5e-3
    f = wm.Field(u, dx, LAM).propagate(z1).propagate(z2)
    assert float(f.path) == pytest.approx(z1 + z2, rel=1e-15)
    # Two steps without the carrier, then the carrier of the whole path: the one-step field with its carrier
    # (the angular spectrum composes exactly; exp(i2π z/λ) is plane_phase, computed independently here).
    direct = wm.asm(u, dx, LAM, z1 + z2)
    assert rel_l2(f.values, direct) <= 1e-6
    np.testing.assert_allclose(np.asarray(f.physical()), np.asarray(direct) * plane_phase(z1 + z2, LAM), atol=1e-6)
    # Parseval: propagation conserves the power of a field that stays in the window.
    assert float(f.power()) == pytest.approx(float(wm.Field(u, dx, LAM).power()), rel=1e-6)


def test_single_fft_propagation_gives_the_fresnel_pitch():
    n, dx, z = 128, 10e-6, 0.3
    f = wm.Field(spot(n, dx, 80e-6), dx, LAM).propagate(z, method="fresnel")
    np.testing.assert_allclose(np.asarray(f.dx), [LAM * z / (n * dx)] * 2, rtol=1e-12)
    y, x = f.coords()
    assert float(x[1] - x[0]) == pytest.approx(LAM * z / (n * dx), rel=1e-12)


def test_the_eye_through_fields_equals_the_kernels_and_the_eye_frame_round_trip():
    n, L = 128, 0.3
    dx = 24 * LAM * L / (3e-3 * n)
    eye = wm.Eye(3e-3, 0.33, DE)
    u = spot(n, dx, 6 * dx)
    retina = eye.image(wm.Field(u, dx, LAM), L)
    ref, d_r = wm.cdfr(u, dx, LAM, L, DE, eye.focal_length, 3e-3, pupil_edge=eye.pupil_edge)
    assert rel_l2(retina.values, ref) <= 1e-12
    np.testing.assert_allclose(np.asarray(retina.dx), [float(d_r)] * 2, rtol=1e-12)
    assert float(retina.path) == pytest.approx(L + DE, rel=1e-14)
    # Back to the object plane in the eye's frame, then imaged again: the eye-frame field (converging phase
    # removed) gives the same retina as the plane-frame one, and its physical field carries the phase back.
    no_pupil = wm.Eye(None, L, DE)  # in focus: no residual chirp for the lens-plane window to carry
    r0 = no_pupil.image(wm.Field(u, dx, LAM), L)
    back = no_pupil.invert(r0, L, converging=True)
    assert back.frame == "eye" and float(back.radius) == pytest.approx(L)
    assert rel_l2(back.physical() * plane_phase(-float(back.path), LAM), u) <= 1e-9  # inverse without a pupil
    again = no_pupil.image(back)
    assert rel_l2(again.values, r0.values) <= 1e-9


def test_field_is_a_pytree_for_jit_vmap_and_grad():
    u, dx = spot(64), 4e-6
    zs = jnp.asarray([1e-3, 2e-3, 4e-3])
    batched = jax.jit(jax.vmap(lambda z: wm.Field(u, dx, LAM).propagate(z).intensity))(zs)
    for i, z in enumerate(zs):
        assert rel_l2(batched[i], np.abs(np.asarray(wm.asm(u, dx, LAM, z))) ** 2) <= 1e-9
    w = jnp.asarray(np.random.default_rng(0).uniform(size=u.shape))

    def loss(z):
        return jnp.sum(w * wm.Field(u, dx, LAM).propagate(z).intensity)

    g = jax.grad(loss)(2e-3)
    fd = (loss(2e-3 + 1e-8) - loss(2e-3 - 1e-8)) / 2e-8
    assert abs(float(g) - float(fd)) <= 1e-5 * abs(float(fd))
