"""Same-grid propagation by a transfer function: band-limited angular spectrum and Fresnel.

Both kernels compute ``u_z = F⁻¹{ H · F{u} }`` on a 2x zero-padded grid, which makes the circular convolution
linear: the output on the original window is the exact propagation of the field in that window (up to the band
limit). ``periodic=True`` skips the padding and treats the window as one period of a periodic field.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._fft import cropped_ifft2, padded_fft2
from .._grid import batch_broadcast, fft_freqs, lift, outer, separable
from .._numerics import carrier_factor, expi, propagation_residual, real_dtype
from .._types import Array, Complex, FieldLike, Param, PitchLike

__all__ = ["asm", "fresnel_transfer"]

_WORK_ARRAYS = 4  # padded complex grids alive at once per batch element (spectrum, transfer function, FFT buffers)


def _prepare(fn, u, dx, wavelength, z, periodic):
    u = _checks.field(fn, u)
    rd = real_dtype(u)
    d = _checks.pitch(fn, dx, rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    z = _checks.finite(fn, "z", z, rd)
    u, (lam, z) = batch_broadcast(fn, u, work=(1 if periodic else 4) * _WORK_ARRAYS, wavelength=lam, z=z)
    return u, d, lam, z


def _convolve(u, multiply, periodic: bool):
    """``F⁻¹{ multiply(F{u}) }``: on the window itself (periodic) or 2x zero-padded and cropped back (linear)."""
    ny, nx = u.shape[-2:]
    if periodic:
        return jnp.fft.ifft2(multiply(jnp.fft.fft2(u)))
    return cropped_ifft2(multiply(padded_fft2(u, (2 * ny, 2 * nx))), (ny, nx))


def _check_band(fn, shape, z, zmax_fn, *args):
    """Refuse a distance at which the band limit keeps fewer than 2 frequency samples on each side of DC.

    ``zmax_fn(xp, *args)`` gives the largest allowed ``|z|`` in metres over the batch, written with the array
    module ``xp``: numpy when ``args`` are concrete (no program compiled for a check), else jax.numpy; it is
    quoted when concrete. Returns ``z`` (a traced check rides on the scalar, not on the field, so it costs no
    pass over the field).
    """
    ny, nx = shape
    zv, *av = (_checks.host(v) for v in (z, *args))  # numpy where concrete (a vmapped z or wavelength is traced)
    zmax = zmax_fn(np if all(isinstance(v, np.ndarray) for v in av) else jnp, *av)
    keeps_two = abs(zv[..., 0, 0]) < zmax  # operators: numpy where both are concrete
    zmax = _checks.concrete(zmax)
    limit = f"|z| <= {float(np.min(zmax)):.4g} m" if zmax is not None else "a shorter |z|"
    return _checks.require(
        z,
        keeps_two,
        f"{fn}: z is too far for this grid: the band limit keeps fewer than 2 frequency samples on each side of "
        f"DC (grid {ny}x{nx}, padded x2); use {limit}, a larger window, fresnel() for the far field, or "
        f"check=False",
    )


def asm(
    u: FieldLike,
    dx: PitchLike,
    wavelength: Param,
    z: Param,
    *,
    bandlimit: bool = True,
    periodic: bool = False,
    carrier: bool = False,
    check: bool = True,
) -> Complex[Array, "... ny nx"]:
    """Angular-spectrum propagation of a sampled field by a distance ``z``, output on the same grid.

    ``H(u, v) = exp(i2π z w)``, ``w = sqrt(1/λ² - u² - v²)``, evanescent components dropped. With ``bandlimit`` the
    transfer function is also cut to ``|u| < 1/(λ sqrt((2Δu z)² + 1))`` (Matsushima & Shimobaba 2009,
    ``Δu = 1/(2 N dx)``), which removes the aliased part of the sampled chirp. Only the residual phase
    ``2π z (w - 1/λ)`` is exponentiated; the plane-wave carrier ``exp(i2π z/λ)`` is a global phase, left out unless
    ``carrier=True``.

    Args:
        u: field ``(..., ny, nx)``, complex or real (promoted); leading axes are batch axes.
        dx: sample pitch in metres, a scalar or ``(dy, dx)``.
        wavelength: wavelength in metres, scalar or broadcastable to the batch axes.
        z: propagation distance in metres (negative propagates backwards), scalar or batch-broadcastable.
        bandlimit: apply the band limit (default). ``False`` is the unfiltered exact ASM.
        periodic: treat the window as one period of a periodic field: no zero padding and no band limit.
        carrier: multiply by ``exp(i2π z/λ)``. Leave it off for gradients in float32: its derivative, ``2π/λ`` per
            metre, is 1e8 times the part of ``du/dz`` that an intensity depends on (docs/precision.md).
        check: refuse a distance at which the band limit keeps fewer than 2 frequency samples per side.

    Returns:
        The field at distance ``z`` on the input grid, complex with the input's precision.
    """
    fn = "asm"
    u, d, lam, z = _prepare(fn, u, dx, wavelength, z, periodic)
    ny, nx = u.shape[-2:]
    my, mx = (ny, nx) if periodic else (2 * ny, 2 * nx)
    nb = u.ndim - 2
    limited = bandlimit and not periodic
    if limited and check:
        # 2 Δu passes while (2 λ Δu)² (1 + (2 Δu z)²) < 1, i.e. |z| < sqrt(1/(2λΔu)² - 1) / (2Δu).
        def zmax(xp, d, lam):  # du in numpy for a concrete pitch, also beside a traced wavelength
            du = (1 / (np.asarray([my, mx], d.dtype) * d)).reshape((1,) * nb + (2,))  # lifted over the batch
            return xp.min(xp.sqrt(xp.maximum(1 / (2 * lam[..., 0] * du) ** 2 - 1, 0)) / (2 * du), axis=-1)

        z = _check_band(fn, (ny, nx), z, zmax, d, lam)
    return _asm_core(u, d, lam, z, limited=limited, periodic=periodic, carrier=carrier)


@partial(jax.jit, static_argnames=("limited", "periodic", "carrier"))
def _asm_core(u, d, lam, z, *, limited: bool, periodic: bool, carrier: bool):
    """:func:`asm` on validated inputs (``lam``, ``z`` batch-shaped): one compiled program per shape."""
    ny, nx = u.shape[-2:]
    my, mx = (ny, nx) if periodic else (2 * ny, 2 * nx)
    fy, fx = fft_freqs(my, d[0]), fft_freqs(mx, d[1])
    nb = u.ndim - 2
    fy2 = lift(outer(fy**2, jnp.ones_like(fx)), nb) * lam**2  # (λ f_y)², (..., my, mx)
    fx2 = lift(outer(jnp.ones_like(fy), fx**2), nb) * lam**2
    phase, keep = propagation_residual(fy2 + fx2, z / lam)
    if limited:
        # (λ f)² (1 + (2 Δu z)²) < 1 along each axis, Δu = 1 / (padded width).
        gy = 1 + (2 * z / (my * d[0])) ** 2
        gx = 1 + (2 * z / (mx * d[1])) ** 2
        keep = keep & (fy2 * gy < 1) & (fx2 * gx < 1)
    H = jnp.where(keep, expi(phase, u.dtype), 0)
    if carrier:
        H = H * carrier_factor(z / lam, u.dtype)
    return _convolve(u, lambda U: U * H, periodic)


def fresnel_transfer(
    u: FieldLike,
    dx: PitchLike,
    wavelength: Param,
    z: Param,
    *,
    bandlimit: bool = True,
    periodic: bool = False,
    carrier: bool = False,
    check: bool = True,
) -> Complex[Array, "... ny nx"]:
    """Fresnel (paraxial) propagation by its transfer function, output on the same grid.

    ``H(u, v) = exp(ikz) exp(-iπ λ z (u² + v²))``; separable, so it costs two 1D chirps and an outer product.
    With ``bandlimit`` the chirp is cut where its local impulse-response position ``λ z u`` leaves the padded window,
    ``|u| < 1/(2 Δu λ |z|)`` (the paraxial form of the ASM band limit). The carrier ``exp(ikz)`` is left out unless
    ``carrier=True``. Arguments as for :func:`asm`.

    Returns:
        The paraxial field at distance ``z`` on the input grid.
    """
    fn = "fresnel_transfer"
    u, d, lam, z = _prepare(fn, u, dx, wavelength, z, periodic)
    ny, nx = u.shape[-2:]
    my, mx = (ny, nx) if periodic else (2 * ny, 2 * nx)
    limited = bandlimit and not periodic
    if limited and check:  # 2 Δu passes while 4 Δu² λ |z| < 1
        def zmax(xp, d, lam):
            duy, dux = 1 / (my * d[0]), 1 / (mx * d[1])
            pitch_xp = np if isinstance(d, np.ndarray) else jnp  # the pitch's part in numpy where it is concrete
            return pitch_xp.minimum(1 / (4 * duy**2), 1 / (4 * dux**2)) / lam[..., 0, 0]

        z = _check_band(fn, (ny, nx), z, zmax, d, lam)
    return _fresnel_transfer_core(u, d, lam, z, limited=limited, periodic=periodic, carrier=carrier)


@partial(jax.jit, static_argnames=("limited", "periodic", "carrier"))
def _fresnel_transfer_core(u, d, lam, z, *, limited: bool, periodic: bool, carrier: bool):
    """:func:`fresnel_transfer` on validated inputs: one compiled program per shape."""
    ny, nx = u.shape[-2:]
    my, mx = (ny, nx) if periodic else (2 * ny, 2 * nx)
    fy, fx = fft_freqs(my, d[0]), fft_freqs(mx, d[1])
    # Per-axis factors with the batch parameters' (..., 1) shape: (..., my) and (..., mx).
    nb = u.ndim - 2
    duy, dux = 1 / (my * d[0]), 1 / (mx * d[1])
    lz = (lam * z)[..., 0]
    fy, fx = lift(fy, nb), lift(fx, nb)
    hy = expi(-jnp.pi * lz * fy**2, u.dtype)
    hx = expi(-jnp.pi * lz * fx**2, u.dtype)
    if limited:
        hy = jnp.where((2 * duy * lz * fy) ** 2 < 1, hy, 0)
        hx = jnp.where((2 * dux * lz * fx) ** 2 < 1, hx, 0)
    if carrier:
        c = carrier_factor(z / lam, u.dtype)
        return _convolve(u, lambda U: separable(U, hy, hx) * c, periodic)
    return _convolve(u, lambda U: separable(U, hy, hx), periodic)
