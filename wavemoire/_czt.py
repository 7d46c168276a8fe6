"""Chirp-z (Bluestein) zoom DFT: a DFT evaluated on an output frequency grid of any pitch and centre.

``X_m = Σ_j g_j exp(-i2π x_j f_m)`` with centred ``x_j = (j - n//2) d`` and ``f_m = f_c + (m - M//2) Δf``.
With ``α = d Δf`` and ``j'm' = (j'² + m'² - (m'-j')²)/2`` the sum becomes a linear convolution with the chirp
``exp(iπ α k²)``, done by FFTs of a fast length ``L >= n + M - 1``: cost ~3 FFTs of length L per transformed line,
for any ``α`` (also negative) and any output size.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from ._fft import fast_length
from ._grid import lift
from ._numerics import expi, materialize


def zoom_dft_last(
    g: Complex[Array, "*b r n"],
    d: Float[Array, ""],
    f_center: Float[Array, "*b 1 1"],
    df: Float[Array, "*b 1 1"],
    m: int,
) -> Complex[Array, "*b r m"]:
    """Zoom DFT along the last axis of ``g``.

    Args:
        g: samples ``(*b, r, n)``, centred positions ``x_j = (j - n//2) d`` along the last axis.
        d: input pitch (e.g. metres).
        f_center: output centre frequency (cycles per unit of ``d``), batch-shaped ``(*b, 1, 1)`` or scalar.
        df: output frequency pitch, same shape rules as ``f_center``.
        m: number of output frequencies (static).

    Returns:
        ``X`` of shape ``(*b, r, m)``.
    """
    n = g.shape[-1]
    rd = jnp.finfo(g.dtype).dtype
    nb = g.ndim - 1
    length = fast_length(n + m - 1)
    alpha = d * df
    j = lift((jnp.arange(n) - n // 2).astype(rd), nb)
    mm = lift((jnp.arange(m) - m // 2).astype(rd), nb)
    # k' = m' - j' for the convolution index k_idx = m - j + (n - 1), offset by the centring of both grids.
    k = lift((jnp.arange(length) - (n - 1) + n // 2 - m // 2).astype(rd), nb)

    pre, post, b = materialize(
        expi(-2 * jnp.pi * d * f_center * j - jnp.pi * alpha * j**2, g.dtype),
        expi(-jnp.pi * alpha * mm**2, g.dtype),
        jnp.fft.fft(expi(jnp.pi * alpha * k**2, g.dtype), axis=-1),
    )
    conv = jnp.fft.ifft(jnp.fft.fft(g * pre, n=length, axis=-1) * b, axis=-1)
    return post * conv[..., n - 1 : n - 1 + m]


def zoom_dft2(
    g: Complex[Array, "*b ny nx"],
    d: Float[Array, "2"],
    f_center: tuple[Float[Array, "*b 1 1"], Float[Array, "*b 1 1"]],
    df: tuple[Float[Array, "*b 1 1"], Float[Array, "*b 1 1"]],
    shape: tuple[int, int],
) -> Complex[Array, "*b my mx"]:
    """Separable 2D zoom DFT: ``(dy, dx)`` input pitch, ``(fy_c, fx_c)`` centres, ``(dfy, dfx)`` pitches."""
    my, mx = shape
    h = zoom_dft_last(g, d[1], f_center[1], df[1], mx)
    h = zoom_dft_last(jnp.swapaxes(h, -1, -2), d[0], f_center[0], df[0], my)
    return jnp.swapaxes(h, -1, -2)
