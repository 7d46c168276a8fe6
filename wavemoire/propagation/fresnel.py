"""Single-FFT Fresnel transform (SFT): the Fresnel integral onto the grid of pitch ``λ z / (N dx)``.

``U2(x2) = exp(ikz)/(iλz) Q(x2) dx dy Σ U1(x1) Q(x1) exp(-i2π x1·x2/(λz))``, ``Q(x) = exp(iπ|x|²/(λz))``.
The sum is a centred DFT; the centring is folded into the chirps as phases (no fftshift passes), and ``z < 0`` uses
the conjugate DFT so one kernel serves both directions.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Complex, Float

from .. import _checks
from .._grid import batch_broadcast, centre_constant_phase, centre_phase, coords, lift, separable
from .._numerics import carrier, expi, real_dtype

__all__ = ["fresnel", "sft_pitch", "centred_dft2"]


def sft_pitch(n: int, dx, wavelength, z):
    """Output pitch ``λ |z| / (n dx)`` in metres of a length-``n`` single-FFT Fresnel transform."""
    return wavelength * jnp.abs(z) / (n * dx)


def centred_dft2(g: Complex[Array, "*b ny nx"], sign: Float[Array, "*b 1 1"]) -> Complex[Array, "*b ny nx"]:
    """Centred 2D DFT ``Σ_j g_j exp(-i2π sign (j - c)(m - c)/n)`` on both axes (``c = n//2``), ``sign = ±1``.

    The centring is folded into 1D phase factors around a plain FFT (no fftshift passes), and ``sign < 0`` is the
    conjugate transform ``conj(fft2(conj(g)))``; the factors fuse with a caller's chirps into one pass each side.
    """
    ny, nx = g.shape[-2:]
    rd = jnp.finfo(g.dtype).dtype
    nb = g.ndim - 2
    s = sign[..., 0]
    ey = expi(s * lift(centre_phase(ny, rd), nb), g.dtype)
    ex = expi(s * lift(centre_phase(nx, rd), nb), g.dtype)
    neg = sign < 0
    h = separable(g, ey, ex)
    H = jnp.fft.fft2(jnp.where(neg, jnp.conj(h), h))
    H = jnp.where(neg, jnp.conj(H), H)
    const = expi(sign * (centre_constant_phase(ny, rd) + centre_constant_phase(nx, rd)), g.dtype)
    return separable(H, ey, ex) * const


def check_chirp_sampling(fn, x, shape, d, lam, z, name="z"):
    """Refuse an input chirp ``Q(x1)`` that is under-sampled anywhere in the window: needs ``N dx² <= λ|z|``.

    ``lam`` and ``z`` are the batch-shaped ``(..., 1, 1)`` parameters.
    """
    with jax.ensure_compile_time_eval():
        lam, z = lam[..., 0, 0], z[..., 0, 0]
        need = lift(jnp.asarray(shape, d.dtype) * d**2, lam.ndim)  # (..., 2)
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
    z = _checks.require(z, lambda: z != 0, f"{fn}: z must be nonzero (m); the Fresnel transform is singular at z = 0")
    u, (lam, z) = batch_broadcast(u, lam, z)
    ny, nx = u.shape[-2:]
    nb = u.ndim - 2
    if check:
        z = check_chirp_sampling(fn, z, (ny, nx), d, lam, z)

    lz = (lam * z)[..., 0]  # (..., 1), signed
    y1, x1 = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
    dy2, dx2 = jnp.abs(lz) / (ny * d[0]), jnp.abs(lz) / (nx * d[1])
    one = jnp.ones((), rd)
    y2, x2 = lift(coords(ny, one), nb) * dy2, lift(coords(nx, one), nb) * dx2
    chirp = lambda t: expi(jnp.pi * t**2 / lz, u.dtype)  # noqa: E731
    G = centred_dft2(separable(u, chirp(y1), chirp(x1)), jnp.sign(z))
    pre = carrier(z / lam, u.dtype) * (d[0] * d[1]) / (1j * lz[..., None])
    out = separable(G, chirp(y2), chirp(x2)) * pre

    if np.ndim(dx) == 0 and ny == nx:
        return out, dx2[..., 0]
    return out, jnp.stack([dy2[..., 0], dx2[..., 0]], axis=-1)
