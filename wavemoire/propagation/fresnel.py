"""Single-FFT Fresnel transform (SFT): the Fresnel integral onto the grid of pitch ``λ z / (N dx)``.

``U2(x2) = exp(ikz)/(iλz) Q(x2) dx dy Σ U1(x1) Q(x1) exp(-i2π x1·x2/(λz))``, ``Q(x) = exp(iπ|x|²/(λz))``.
The sum is a centred DFT; the centring is folded into the chirps as phases (no fftshift passes), and ``z < 0`` uses
the conjugate DFT so one kernel serves both directions.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Complex, Float

from .. import _checks
from .._grid import batch_broadcast, centre_constant_phase, centre_phase, coords, lift, outer
from .._numerics import carrier, expi, real_dtype

__all__ = ["fresnel", "sft_pitch"]


def sft_pitch(n: int, dx, wavelength, z):
    """Output pitch ``λ |z| / (n dx)`` in metres of a length-``n`` single-FFT Fresnel transform."""
    return wavelength * jnp.abs(z) / (n * dx)


def check_chirp_sampling(fn, x, shape, d, lam, z, name="z"):
    """Refuse an input chirp ``Q(x1)`` that is under-sampled anywhere in the window: needs ``N dx² <= λ|z|``."""
    n = jnp.asarray(shape, d.dtype)
    need = lift(n * d**2, lam.ndim)  # (..., 2)
    ok = jnp.all(need <= (lam * jnp.abs(z))[..., None], axis=-1)
    zmin = _checks.concrete(jnp.max(need / lam[..., None], axis=-1))
    limit = f"|z| >= {float(np.max(zmin)):.4g} m" if zmin is not None else "a larger |z|"
    return _checks.require(
        x,
        ok,
        f"{fn}: the input chirp is under-sampled: N dx² must be <= wavelength |z| on both axes; use {limit}, "
        f"a finer pitch, fewer samples, or pass check=False if the field is zero near the window edges",
    )


def fresnel(
    u: Complex[ArrayLike, "... ny nx"],
    dx: float | Float[ArrayLike, "2"],
    wavelength: Float[ArrayLike, "..."],
    z: Float[ArrayLike, "..."],
    *,
    check: bool = True,
) -> tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
    """Single-FFT Fresnel transform of a sampled field over a distance ``z``.

    Args:
        u: complex field ``(..., ny, nx)`` on a centred grid.
        dx: input pitch in metres, a scalar or ``(dy, dx)``.
        wavelength: wavelength in metres (scalar or batch-broadcastable).
        z: distance in metres, nonzero; ``z < 0`` propagates backwards.
        check: refuse an under-sampled input chirp (``N dx² > λ|z|``). Pass ``False`` when the field vanishes near
            the window edges, where the criterion is only sufficient.

    Returns:
        ``(u_z, dx_z)``: the field on the centred output grid and its pitch ``λ|z|/(N dx)`` in metres, a scalar when
        ``dx`` is a scalar and the grid square, else ``(..., 2)`` ordered ``(dy, dx)``.
    """
    fn = "fresnel"
    u = _checks.field(fn, u)
    rd = real_dtype(u)
    d = _checks.pitch(fn, dx, rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    z = _checks.finite(fn, "z", z, rd)
    z = _checks.require(z, z != 0, f"{fn}: z must be nonzero (m); the Fresnel transform is singular at z = 0")
    u, (lam, z) = batch_broadcast(u, lam, z)
    ny, nx = u.shape[-2:]
    nb = u.ndim - 2
    if check:
        u = check_chirp_sampling(fn, u, (ny, nx), d, lam[..., 0, 0], z[..., 0, 0])

    lz = (lam * z)[..., 0]  # (..., 1), signed
    y1, x1 = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
    dy2, dx2 = jnp.abs(lz) / (ny * d[0]), jnp.abs(lz) / (nx * d[1])
    one = jnp.ones((), rd)
    y2, x2 = lift(coords(ny, one), nb) * dy2, lift(coords(nx, one), nb) * dx2
    cy, cx = lift(centre_phase(ny, rd), nb), lift(centre_phase(nx, rd), nb)
    sign = jnp.sign(lz)  # the DFT kernel is exp(-i2π sign x1 x2 / (λ|z|))

    # Input: field times chirp, with the centring phase of the (conjugated for z < 0) DFT folded in.
    q1 = outer(expi(jnp.pi * y1**2 / lz + sign * cy, u.dtype), expi(jnp.pi * x1**2 / lz + sign * cx, u.dtype))
    g = u * q1
    neg = z < 0
    g = jnp.where(neg, jnp.conj(g), g)
    G = jnp.fft.fft2(g)
    G = jnp.where(neg, jnp.conj(G), G)

    const = (centre_constant_phase(ny, rd) + centre_constant_phase(nx, rd)) * sign[..., None]
    q2 = outer(expi(jnp.pi * y2**2 / lz + sign * cy, u.dtype), expi(jnp.pi * x2**2 / lz + sign * cx, u.dtype))
    pre = carrier(z / lam, u.dtype) * expi(const, u.dtype) * (d[0] * d[1]) / (1j * lz[..., None])
    out = pre * q2 * G

    if np.ndim(dx) == 0 and ny == nx:
        return out, dx2[..., 0]
    return out, jnp.stack([dy2[..., 0], dx2[..., 0]], axis=-1)
