"""Thin-lens transmittance on a centred grid."""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _memory
from .._grid import batch_params, coords, lift, outer
from .._numerics import expi, real_dtype
from .._types import Array, Complex, Param, PitchLike, Shape2

__all__ = ["thin_lens"]


def thin_lens(
    shape: Shape2,
    dx: PitchLike,
    wavelength: Param,
    focal_length: Param,
    *,
    dtype=None,
    check: bool = True,
) -> Complex[Array, "... ny nx"]:
    """Paraxial thin lens ``exp(-iπ (x² + y²) / (λ f))`` on a centred ``(ny, nx)`` grid.

    Args:
        shape: grid ``(ny, nx)``.
        dx: pitch in metres, a scalar or ``(dy, dx)``.
        wavelength: wavelength in metres (scalar or batch array).
        focal_length: focal length in metres, nonzero; negative for a diverging lens (scalar or batch array).
        dtype: complex dtype of the result; default follows the inputs (complex64 unless an input is 64-bit).
        check: refuse a lens whose chirp is aliased at the window edge, i.e. local frequency
            ``(N dx / 2) / (λ |f|)`` above Nyquist ``1 / (2 dx)``: needs ``N dx² <= λ |f|`` on both axes. Pass
            ``False`` when the field it multiplies vanishes well inside the window.

    Returns:
        The transmittance ``(*batch, ny, nx)``, a separable outer product of two 1D chirps.
    """
    fn = "thin_lens"
    ny, nx = _checks.shape2(fn, shape)
    cd = _checks.dtype(fn, dtype, dx, wavelength, focal_length)
    rd = real_dtype(cd)
    d = _checks.pitch(fn, dx, rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    f = _checks.nonzero(fn, "focal_length", focal_length, rd)
    batch = _checks.broadcast(fn, wavelength=lam.shape, focal_length=f.shape)
    _memory.require_memory(fn, _memory.grid_bytes((ny, nx), math.prod(batch), jnp.dtype(cd).itemsize, 1),
                           f"a {ny}x{nx} lens (batch {batch})")
    if check:

        n = np.array([ny, nx], rd)
        f = _checks.require(
            f,
            lambda a=_checks.host(lam), b=_checks.host(f), p=_checks.host(d): (n * p**2 <= (a * abs(b)).min()).all(),
            f"{fn}: the lens chirp is aliased at the window edge: N dx² must be <= wavelength |focal_length| on "
            f"both axes; use a finer pitch, a longer focal length, fewer samples, or check=False if the field "
            f"vanishes near the window edges",
        )
    return _lens((ny, nx), d, lam, f, cd)


@functools.partial(jax.jit, static_argnums=(0, 4))
def _lens(shape, d, lam, f, cd):
    """:func:`thin_lens` of validated values (one compiled program a shape and dtype, not one an operation)."""
    ny, nx = shape
    lam, f = batch_params("thin_lens", wavelength=lam, focal_length=f)
    nb = lam.ndim - 2
    lf = (lam * f)[..., 0]
    y, x = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
    return outer(expi(-jnp.pi * y**2 / lf, cd), expi(-jnp.pi * x**2 / lf, cd))
