"""Fresnel propagation onto an output window of free pitch, size and offset (chirp-z / Bluestein).

The Fresnel integral ``U2(x2) = exp(ikz)/(iλz) Q(x2) ∫ U1(x1) Q(x1) exp(-i2π x1·x2/(λz)) dx1`` (``Q`` as in
:func:`~wavemoire.fresnel`) evaluated by the zoom DFT at ``x2 = offset + (m - M//2) dx_out``: a magnified or shifted
view of the single-FFT result, at about the cost of a 2x padded FFT pair, without padding to the SFT's pitch.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Complex, Float

from .. import _checks
from .._czt import zoom_dft2
from .._grid import batch_broadcast, coords, lift, separable
from .._numerics import carrier, expi, real_dtype
from .fresnel import check_chirp_sampling

__all__ = ["fresnel_zoom"]


def fresnel_zoom(
    u: Complex[ArrayLike, "... ny nx"],
    dx: float | Float[ArrayLike, "2"],
    wavelength: Float[ArrayLike, "..."],
    z: Float[ArrayLike, "..."],
    *,
    dx_out: float | Float[ArrayLike, "2"],
    shape_out: tuple[int, int] | None = None,
    offset: Float[ArrayLike, "2"] = (0.0, 0.0),
    check: bool = True,
) -> Complex[Array, "... my mx"]:
    """Fresnel transform of a sampled field onto a chosen output window (chirp-z transform).

    Args:
        u: complex field ``(..., ny, nx)`` on a centred grid of pitch ``dx``.
        dx: input pitch in metres, a scalar or ``(dy, dx)``.
        wavelength: wavelength in metres (scalar or batch-broadcastable).
        z: distance in metres, nonzero (negative propagates backwards).
        dx_out: output pitch in metres, a scalar or ``(dy, dx)``.
        shape_out: output grid ``(my, mx)``; default the input's.
        offset: ``(y0, x0)`` in metres: the position of the output grid's centre sample ``(my//2, mx//2)``.
        check: refuse an under-sampled input chirp (``N dx² > λ|z|``) and an output window that reaches beyond the
            input sampling's band ``|x2| <= λ|z| / (2 dx)`` (where the sampled integral repeats itself).

    Returns:
        The field on the output grid, with the input's precision.
    """
    fn = "fresnel_zoom"
    u = _checks.field(fn, u)
    rd = real_dtype(u)
    d = _checks.pitch(fn, dx, rd)
    d2 = _checks.pitch(fn, dx_out, rd, name="dx_out")
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    z = _checks.finite(fn, "z", z, rd)
    z = _checks.require(z, lambda: z != 0, f"{fn}: z must be nonzero (m); the Fresnel transform is singular at z = 0")
    off = jnp.asarray(offset, rd)
    if off.shape != (2,):
        raise ValueError(f"{fn}: offset must be a pair (y0, x0) in metres; got shape {off.shape}")
    off = _checks.finite(fn, "offset", off, rd)
    ny, nx = u.shape[-2:]
    my, mx = (ny, nx) if shape_out is None else _checks.shape2(fn, shape_out, "shape_out")
    u, (lam, z) = batch_broadcast(u, lam, z)
    nb = u.ndim - 2
    with jax.ensure_compile_time_eval():
        lz = lam * z  # (..., 1, 1), signed

    if check:
        z = check_chirp_sampling(fn, z, (ny, nx), d, lam, z)
        def inside_band():
            half = jnp.abs(off) + jnp.asarray([my // 2, mx // 2], rd) * d2  # farthest output sample per axis
            return jnp.all(lift(half, nb) <= jnp.abs(lz[..., 0]) / (2 * d))  # band (..., 2)

        z = _checks.require(
            z,
            inside_band,
            f"{fn}: the output window (offset, shape_out, dx_out) reaches beyond |x2| <= wavelength |z| / (2 dx), "
            f"the band that the input sampling resolves; shrink dx_out or shape_out, move offset, or refine dx",
        )

    one = jnp.ones((), rd)
    y1, x1 = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
    y2 = off[0] + lift(coords(my, one), nb) * d2[0]
    x2 = off[1] + lift(coords(mx, one), nb) * d2[1]
    lz1 = lz[..., 0]
    chirp = lambda t: expi(jnp.pi * t**2 / lz1, u.dtype)  # noqa: E731
    g = separable(u, chirp(y1), chirp(x1))
    G = zoom_dft2(g, d, (off[0] / lz, off[1] / lz), (d2[0] / lz, d2[1] / lz), (my, mx))
    pre = carrier(z / lam, u.dtype) * (d[0] * d[1]) / (1j * lz)
    return separable(G, chirp(y2), chirp(x2)) * pre
