"""Zero-padded 2D FFTs that skip the transforms of known-zero rows and of discarded output rows.

A linear convolution of an ``(ny, nx)`` field by an impulse response shorter than the window is exact on a
``(2ny, 2nx)`` circular grid when the field sits in the corner ``[:ny, :nx]``: no centring shifts are needed. Half of
the rows of the padded input are zero and half of the output rows are thrown away, so transforming the axes one at a
time, pruned, does 3/4 of the work of a full padded ``fft2`` + ``ifft2``.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Complex


def padded_fft2(u: Complex[Array, "... ny nx"], shape: tuple[int, int]) -> Complex[Array, "... my mx"]:
    """``fft2`` of ``u`` zero-padded at the end to ``shape = (my, mx)`` (``my >= ny``, ``mx >= nx``)."""
    my, mx = shape
    return jnp.fft.fft(jnp.fft.fft(u, n=mx, axis=-1), n=my, axis=-2)


def cropped_ifft2(U: Complex[Array, "... my mx"], shape: tuple[int, int]) -> Complex[Array, "... ny nx"]:
    """``ifft2(U)[..., :ny, :nx]`` for ``shape = (ny, nx)``, transforming only the rows that are kept."""
    ny, nx = shape
    return jnp.fft.ifft(jnp.fft.ifft(U, axis=-2)[..., :ny, :], axis=-1)[..., :nx]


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
