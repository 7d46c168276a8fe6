"""The FFT helpers: the centred 2D DFT every transform uses, zero-padded 2D FFTs for linear convolution, a smooth
low-pass, and fast FFT lengths.

A linear convolution of an ``(ny, nx)`` field by an impulse response shorter than the window is exact on a
``(2ny, 2nx)`` circular grid when the field sits in the corner ``[:ny, :nx]``: no centring shifts are needed.

Pruning (transforming only the non-zero input rows and the kept output rows, 3/4 of the flops) was measured and
dropped: on XLA's CPU backend a transform along a non-minor axis costs two transposes, and the pruned pair was
no faster than one native multi-axis ``fft2`` + ``ifft2`` at N >= 2048 (benchmarks/propagation.py).
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Complex, Float

from ._grid import centre_constant_phase, centre_phase, lift, separable
from ._numerics import expi, taper


def padded_fft2(u: Complex[Array, "... ny nx"], shape: tuple[int, int]) -> Complex[Array, "... my mx"]:
    """``fft2`` of ``u`` zero-padded at the end to ``shape = (my, mx)`` (``my >= ny``, ``mx >= nx``)."""
    return jnp.fft.fft2(u, s=shape)


def cropped_ifft2(U: Complex[Array, "... my mx"], shape: tuple[int, int]) -> Complex[Array, "... ny nx"]:
    """``ifft2(U)[..., :ny, :nx]`` for ``shape = (ny, nx)``."""
    ny, nx = shape
    return jnp.fft.ifft2(U)[..., :ny, :nx]


def fast_length(n: int) -> int:
    """Smallest length ``>= n`` whose prime factors are 2, 3, 5 and 7 (fast for every FFT library)."""
    m = max(int(n), 1)
    while True:
        k = m
        for p in (2, 3, 5, 7):
            while k % p == 0:
                k //= p
        if k == 1:
            return m
        m += 1


def lowpass(image: Float[Array, "ny nx"], pitch: float, cutoff: float, *, even: bool = True
            ) -> Float[Array, "ny nx"]:
    """``image`` with frequencies below ``0.8 cutoff`` kept and a raised cosine to zero at ``cutoff`` (cycles per
    unit of ``pitch``). ``even``: filter the even extension (mirrored copies, as a cosine transform does), for a
    window that is a piece of something larger (its edges are not joined to each other); else circularly."""
    ny, nx = image.shape
    work = image
    if even:
        work = jnp.concatenate([image, image[::-1]], axis=0)
        work = jnp.concatenate([work, work[:, ::-1]], axis=1)
    my, mx = work.shape
    fy = jnp.fft.fftfreq(my, pitch).astype(image.dtype)
    fx = jnp.fft.rfftfreq(mx, pitch).astype(image.dtype)
    f = jnp.sqrt(fy[:, None] ** 2 + fx[None, :] ** 2)
    return jnp.fft.irfft2(jnp.fft.rfft2(work) * taper(f, cutoff), s=(my, mx))[:ny, :nx]


def centred_dft2(g: Complex[Array, "*b ny nx"], sign: int | Float[Array, "*#b 1 1"]) -> Complex[Array, "*b ny nx"]:
    """Centred 2D DFT ``Σ_j g_j exp(-i2π sign (j - c)(m - c)/n)`` on both axes (``c = n//2``), ``sign = ±1``.

    The centring is folded into 1D phase factors around a plain FFT (no fftshift passes). ``sign`` is a Python
    ``+1`` / ``-1`` (one direction, fixed while tracing; ``-1`` is the unnormalised inverse FFT) or a batch-shaped
    array of signs, for which ``sign < 0`` selects the conjugate transform ``conj(fft2(conj(g)))`` element by
    element; the factors fuse with a caller's chirps into one pass each side.
    """
    ny, nx = g.shape[-2:]
    rd = jnp.finfo(g.dtype).dtype
    nb = g.ndim - 2
    s = sign if isinstance(sign, int) else sign[..., 0]
    ey = expi(s * lift(centre_phase(ny, rd), nb), g.dtype)
    ex = expi(s * lift(centre_phase(nx, rd), nb), g.dtype)
    h = separable(g, ey, ex)
    if isinstance(sign, int):
        H = jnp.fft.fft2(h) if sign > 0 else jnp.fft.ifft2(h) * (ny * nx)
    else:
        neg = sign < 0
        H = jnp.fft.fft2(jnp.where(neg, jnp.conj(h), h))
        H = jnp.where(neg, jnp.conj(H), H)
    const = expi(sign * (centre_constant_phase(ny, rd) + centre_constant_phase(nx, rd)), g.dtype)
    return separable(H, ey, ex) * const
