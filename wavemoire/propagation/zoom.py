"""Fresnel propagation onto an output window of free pitch, size and centre (chirp-z / Bluestein).

The Fresnel integral ``U2(x2) = exp(ikz)/(iλz) Q(x2) ∫ U1(x1) Q(x1) exp(-i2π x1·x2/(λz)) dx1`` (``Q`` as in
:func:`~wavemoire.fresnel`) evaluated by the zoom DFT at ``x2 = center + (m - M//2) dx_out``: a magnified or shifted
view of the single-FFT result, at about the cost of a 2x padded FFT pair, without padding to the SFT's pitch.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _sampling
from .._czt import zoom_dft2
from .._fft import fast_length
from .._grid import batch_broadcast, coords, lift, separable
from .._numerics import carrier_factor, expi, real_dtype
from .._types import Array, Complex, FieldLike, Param, PitchLike, PointLike, Shape2

__all__ = ["fresnel_zoom"]


@_checks.renamed("fresnel_zoom", offset="center")
def fresnel_zoom(
    u: FieldLike,
    dx: PitchLike,
    wavelength: Param,
    z: Param,
    *,
    dx_out: PitchLike,
    shape_out: Shape2 | None = None,
    center: PointLike = (0.0, 0.0),
    check: bool = True,
    carrier: bool = False,
) -> Complex[Array, "... my mx"]:
    """Fresnel transform of a sampled field onto a chosen output window (chirp-z transform).

    Args:
        u: complex field ``(..., ny, nx)`` on a centred grid of pitch ``dx``.
        dx: input pitch in metres, a scalar or ``(dy, dx)``.
        wavelength: wavelength in metres (scalar or batch-broadcastable).
        z: distance in metres, nonzero (negative propagates backwards).
        dx_out: output pitch in metres, a scalar or ``(dy, dx)``.
        shape_out: output grid ``(my, mx)``; default the input's.
        center: ``(y0, x0)`` in metres: the position of the output grid's centre sample ``(my//2, mx//2)``.
        check: refuse an input chirp aliased over the field's support (as :func:`~wavemoire.fresnel`) and an output
            window that reaches beyond the input sampling's band ``|x2| <= λ|z| / (2 dx)`` (where the sampled
            integral repeats itself).
        carrier: multiply by the plane-wave carrier ``exp(i2π z/λ)`` (a global phase; see :func:`~wavemoire.asm`).

    Returns:
        The field on the output grid, with the input's precision.
    """
    fn = "fresnel_zoom"
    u = _checks.field(fn, u)
    rd = real_dtype(u)
    d = _checks.pitch(fn, dx, rd)
    d2 = _checks.pitch(fn, dx_out, rd, name="dx_out")
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    z = _checks.nonzero(fn, "z", z, rd, why="; the Fresnel transform is singular at z = 0")
    off = _checks.pair(fn, "center", center, rd)
    ny, nx = u.shape[-2:]
    my, mx = (ny, nx) if shape_out is None else _checks.shape2(fn, shape_out, "shape_out")
    # Two chirp-z passes: FFTs of length L >= n + m - 1 along each axis, with the field, its transposes and chirps.
    ly, lx = fast_length(ny + my - 1), fast_length(nx + mx - 1)
    u, (lam, z) = batch_broadcast(fn, u, work=3 * max(ly * nx, my * lx) / (ny * nx) + 2, wavelength=lam, z=z)
    nb = u.ndim - 2

    if check:
        z = _sampling.check_chirp(fn, z, u, d, lam, z)
        half_count = np.array([my // 2, mx // 2], rd)

        def inside_band(o=_checks.host(off), p=_checks.host(d), p2=_checks.host(d2),
                        lz=_checks.host(lam) * _checks.host(z)):
            # Operators and array methods: numpy for concrete values (no program compiled), JAX for traced ones.
            half = abs(o) + half_count * p2  # farthest output sample per axis
            return (half.reshape((1,) * nb + (2,)) <= abs(lz[..., 0]) / (2 * p)).all()  # band (..., 2)

        z = _checks.require(
            z,
            inside_band,
            f"{fn}: the output window (center, shape_out, dx_out) reaches beyond |x2| <= wavelength |z| / (2 dx), "
            f"the band that the input sampling resolves; shrink dx_out or shape_out, move center, or refine dx",
        )

    return _zoom_core(u, d, d2, off, lam, z, shape_out=(my, mx), carrier=carrier)


@partial(jax.jit, static_argnames=("shape_out", "carrier"))
def _zoom_core(u, d, d2, off, lam, z, *, shape_out: tuple[int, int], carrier: bool):
    """:func:`fresnel_zoom` on validated inputs."""
    ny, nx = u.shape[-2:]
    my, mx = shape_out
    nb = u.ndim - 2
    lz = lam * z
    one = jnp.ones((), jnp.finfo(u.dtype).dtype)
    y1, x1 = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
    y2 = off[0] + lift(coords(my, one), nb) * d2[0]
    x2 = off[1] + lift(coords(mx, one), nb) * d2[1]
    lz1 = lz[..., 0]
    chirp = lambda t: expi(jnp.pi * t**2 / lz1, u.dtype)  # noqa: E731
    g = separable(u, chirp(y1), chirp(x1))
    G = zoom_dft2(g, d, (off[0] / lz, off[1] / lz), (d2[0] / lz, d2[1] / lz), (my, mx))
    pre = (d[0] * d[1]) / (1j * lz)
    if carrier:
        pre = pre * carrier_factor(z / lam, u.dtype)
    return separable(G, chirp(y2), chirp(x2)) * pre
