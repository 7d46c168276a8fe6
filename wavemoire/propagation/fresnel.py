"""Single-FFT Fresnel transform (SFT): the Fresnel integral onto the grid of pitch ``λ z / (N dx)``.

``U2(x2) = exp(ikz)/(iλz) Q(x2) dx dy Σ U1(x1) Q(x1) exp(-i2π x1·x2/(λz))``, ``Q(x) = exp(iπ|x|²/(λz))``.
The sum is a centred DFT; the centring is folded into the chirps as phases (no fftshift passes), and ``z < 0`` uses
the conjugate DFT so one kernel serves both directions.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _sampling
from .._fft import centred_dft2
from .._grid import batch_broadcast, coords, lift, separable
from .._numerics import carrier_factor, expi, real_dtype
from .._types import Array, Complex, FieldLike, Float, Param, PitchLike

__all__ = ["fresnel", "sft_pitch", "direction"]


def sft_pitch(n: int, dx: PitchLike, wavelength: Param, z: Param) -> Float[Array, "..."]:
    """Output pitch ``λ |z| / (n dx)`` in metres of a length-``n`` single-FFT Fresnel transform (``dx`` a scalar or
    ``(dy, dx)``; the result then ``(..., 2)``)."""
    fn = "sft_pitch"
    n = _checks.positive_int(fn, "n", n)
    rd = real_dtype(dx, wavelength, z)
    d = _checks.real(fn, "dx", dx, rd)
    d = _checks.positive(fn, "dx", d, rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    z = _checks.finite(fn, "z", z, rd)
    if d.ndim:
        return (lam * jnp.abs(z))[..., None] / (n * d)
    return lam * jnp.abs(z) / (n * d)


def fresnel(
    u: FieldLike,
    dx: PitchLike,
    wavelength: Param,
    z: Param,
    *,
    check: bool = True,
    carrier: bool = False,
) -> tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
    """Single-FFT Fresnel transform of a sampled field over a distance ``z``.

    Args:
        u: field ``(..., ny, nx)`` on a centred grid, complex or real.
        dx: input pitch in metres, a scalar or ``(dy, dx)``.
        wavelength: wavelength in metres (scalar or batch-broadcastable).
        z: distance in metres, nonzero; ``z < 0`` propagates backwards.
        check: refuse an input chirp ``exp(iπ|x|²/(λz))`` that is aliased over the field's support (the samples
            above 1e-4 of the peak amplitude, or the window when the field is traced): ``2 x_max dx <= λ|z|``.
            Pass ``False`` when the field's own phase cancels the chirp (a lens focused at ``z``).
        carrier: multiply by the plane-wave carrier ``exp(i2π z/λ)`` (a global phase; see :func:`~wavemoire.asm`).

    Returns:
        ``(u_z, dx_z)``: the field on the centred output grid and its pitch ``λ|z|/(N dx)`` in metres, a scalar when
        ``dx`` is a scalar and the grid square, else ``(..., 2)`` ordered ``(dy, dx)``.
    """
    fn = "fresnel"
    u = _checks.field(fn, u)
    rd = real_dtype(u)
    d = _checks.pitch(fn, dx, rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    z = _checks.nonzero(fn, "z", z, rd, why="; the Fresnel transform is singular at z = 0")
    u, (lam, z) = batch_broadcast(fn, u, work=4, wavelength=lam, z=z)
    if check:
        z = _sampling.check_chirp(fn, z, u, d, lam, z)
    out, dy2, dx2 = _fresnel_core(u, d, lam, z, carrier=carrier, direction=direction(z))
    if np.ndim(dx) == 0 and u.shape[-2] == u.shape[-1]:
        return out, dx2[..., 0, 0]
    return out, jnp.stack([dy2[..., 0, 0], dx2[..., 0, 0]], axis=-1)


def direction(z) -> int:
    """``+1`` or ``-1`` when every distance is concretely of that sign (one DFT direction, fixed while tracing),
    ``0`` when it is traced or mixed (both directions selected per batch element)."""
    value = _checks.concrete(z)
    if value is None:
        return 0
    return 1 if np.all(value > 0) else -1 if np.all(value < 0) else 0


@partial(jax.jit, static_argnames=("carrier", "direction"))
def _fresnel_core(u, d, lam, z, *, carrier: bool, direction: int):
    """:func:`fresnel` on validated inputs: ``(out, dy2, dx2)``, the pitches batch-shaped ``(..., 1, 1)``."""
    ny, nx = u.shape[-2:]
    nb = u.ndim - 2
    rd = jnp.finfo(u.dtype).dtype
    lz = (lam * z)[..., 0]  # (..., 1), signed
    y1, x1 = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
    dy2, dx2 = jnp.abs(lz) / (ny * d[0]), jnp.abs(lz) / (nx * d[1])
    one = jnp.ones((), rd)
    y2, x2 = lift(coords(ny, one), nb) * dy2, lift(coords(nx, one), nb) * dx2
    chirp = lambda t: expi(jnp.pi * t**2 / lz, u.dtype)  # noqa: E731
    G = centred_dft2(separable(u, chirp(y1), chirp(x1)), direction if direction else jnp.sign(z))
    pre = (d[0] * d[1]) / (1j * lz[..., None])
    if carrier:
        pre = pre * carrier_factor(z / lam, u.dtype)
    out = separable(G, chirp(y2), chirp(x2)) * pre.astype(u.dtype)
    return out, dy2[..., None], dx2[..., None]
