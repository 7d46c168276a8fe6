"""Bad input is refused before tracing with a ValueError that names the parameter and what is allowed."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from helpers import refused

import wavemoire as wm

U = jnp.ones((32, 32), jnp.complex128)


def calls(u=U, dx=2e-6, lam=500e-9, z=1e-3):
    return {
        "asm": lambda: wm.asm(u, dx, lam, z),
        "fresnel_transfer": lambda: wm.fresnel_transfer(u, dx, lam, z),
        "fresnel": lambda: wm.fresnel(u, dx, lam, z * 100),
        "fresnel_zoom": lambda: wm.fresnel_zoom(u, dx, lam, z * 100, dx_out=dx),
    }


@pytest.mark.parametrize("name", list(calls()))
@pytest.mark.parametrize(
    "bad, match",
    [
        ({"u": U.at[3, 4].set(jnp.nan)}, r"u must be finite"),
        ({"u": U.at[0, 0].set(jnp.inf)}, r"u must be finite"),
        ({"lam": 0.0}, r"wavelength must be finite and > 0"),
        ({"lam": -5e-7}, r"wavelength must be finite and > 0"),
        ({"lam": jnp.nan}, r"wavelength must be finite and > 0"),
        ({"dx": 0.0}, r"dx must be finite and > 0"),
        ({"dx": (1e-6, -1e-6)}, r"dx must be finite and > 0"),
        ({"dx": (1e-6, 1e-6, 1e-6)}, r"dx must be a scalar or a pair"),  # also violates dx's annotation
        ({"u": jnp.ones(32)}, r"u must have at least 2 axes"),  # also violates u's annotation
        ({"u": jnp.ones((0, 4))}, r"u must not have an empty axis"),
        ({"z": np.inf}, r"z must be finite"),
    ],
)
def test_bad_input_raises_value_error(name, bad, match):
    typed = {"dx": "dx", "u": "u"}.get(next(iter(bad))) if "must be a scalar or a pair" in match or "2 axes" in match \
        else None
    with refused(f"{name}: {match}", typed):
        calls(**bad)[name]()


@pytest.mark.parametrize("kernel", [wm.asm, wm.fresnel_transfer])
def test_grid_too_small_for_the_distance(kernel):
    # 32 samples of 2 µm: beyond |z| ~ N² dx²/λ the band limit keeps almost nothing.
    with pytest.raises(ValueError, match=r"z is too far for this grid.*\|z\| <= "):
        kernel(U, 2e-6, 500e-9, 0.5)
    kernel(U, 2e-6, 500e-9, 1e-3)  # a distance the grid can carry is accepted


def test_sft_refuses_an_undersampled_chirp():
    with pytest.raises(ValueError, match=r"fresnel: the input chirp is under-sampled \(aliased\): 2 x_max dx / \(wavelength \|z\|\) = 2.56 > 1"):
        wm.fresnel(U, 2e-6, 500e-9, 1e-4)
    wm.fresnel(U, 2e-6, 500e-9, 1e-4, check=False)  # explicit opt-out
    with pytest.raises(ValueError, match=r"fresnel: z must be nonzero"):
        wm.fresnel(U, 2e-6, 500e-9, 0.0)


def test_zoom_refuses_a_window_beyond_the_band():
    # λ|z|/(2 dx) = 12.5 mm here; a window reaching 20 mm would show aliased copies.
    with pytest.raises(ValueError, match=r"fresnel_zoom: the output window .* reaches beyond"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=1e-3, shape_out=(40, 40))
    with pytest.raises(ValueError, match=r"fresnel_zoom: shape_out must be a pair of positive ints"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=1e-6, shape_out=(0, 4))
    with refused(r"fresnel_zoom: offset must be a pair", "offset"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=1e-6, offset=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match=r"fresnel_zoom: dx_out must be finite and > 0"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=-1e-6)


def test_elements_validate():
    with pytest.raises(ValueError, match=r"thin_lens: focal_length must be nonzero"):
        wm.thin_lens((8, 8), 1e-6, 5e-7, 0.0)
    with refused(r"thin_lens: shape must be a pair of positive ints", None):
        wm.thin_lens((8, -1), 1e-6, 5e-7, 0.1)
    with pytest.raises(ValueError, match=r"circular_aperture: diameter must be finite and > 0"):
        wm.circular_aperture((8, 8), 1e-6, -1e-6)
    with pytest.raises(ValueError, match=r"rect_aperture: size must be finite and > 0"):
        wm.rect_aperture((8, 8), 1e-6, (1e-6, 0.0))
    with refused(r"circular_aperture: center must be a pair", "center"):
        wm.circular_aperture((8, 8), 1e-6, 1e-6, center=(0.0,))
    with pytest.raises(ValueError, match=r"thin_lens: dtype must be complex64 or complex128"):
        wm.thin_lens((8, 8), 1e-6, 5e-7, 0.1, dtype=jnp.float32)


def test_traced_bad_values_raise_at_run_time():
    # Inside jit the values are unknown while tracing; the check is carried into the computation.
    f = jax.jit(lambda lam: wm.asm(U, 2e-6, lam, 1e-3))
    with pytest.raises(jax.errors.JaxRuntimeError, match=r"asm: wavelength must be finite and > 0"):
        jax.block_until_ready(f(-1.0))
    assert np.all(np.isfinite(np.asarray(f(5e-7))))
    g = eqx.filter_jit(lambda z: wm.asm(U, 2e-6, 5e-7, z))
    with pytest.raises((eqx.EquinoxRuntimeError, jax.errors.JaxRuntimeError), match=r"asm: z is too far for this"):
        jax.block_until_ready(g(jnp.asarray(0.5)))


def test_constants_inside_jit_are_refused_at_trace_time():
    # A Python-float wavelength or distance captured by a jitted function is known while tracing: ValueError.
    with pytest.raises(ValueError, match=r"asm: wavelength must be finite and > 0"):
        jax.jit(lambda u: wm.asm(u, 2e-6, -5e-7, 1e-3))(U)
    with pytest.raises(ValueError, match=r"fresnel: the input chirp is under-sampled"):
        jax.jit(lambda u: wm.fresnel(u, 2e-6, 5e-7, 1e-4))(U)
    with pytest.raises(ValueError, match=r"asm: u must be finite"):
        bad = U.at[1, 1].set(jnp.nan)
        jax.jit(lambda z: wm.asm(bad, 2e-6, 5e-7, z))(1e-3)


def test_thin_lens_refuses_an_aliased_chirp():
    # 64 samples of 10 µm: N dx² = 6.4e-9 > λ f = 5e-7 x 1e-3.
    with pytest.raises(ValueError, match=r"thin_lens: the lens chirp is aliased at the window edge"):
        wm.thin_lens((64, 64), 10e-6, 5e-7, 1e-3)
    wm.thin_lens((64, 64), 10e-6, 5e-7, 1e-3, check=False)  # explicit opt-out
    wm.thin_lens((64, 64), 10e-6, 5e-7, 0.1)  # a lens the grid can carry
