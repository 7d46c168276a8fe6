"""Moiré measured on a rendered retina: the contrast of one frequency (traced, smooth in the scene's parameters) and
the spectral peaks (host-side). Frequencies are front-plane cycles/m: the retina's sample ``j`` sees the front-plane
point ``-x_j`` (the eye inverts and scales by ``d/L``), and a real intensity's contrast is the same at ``±f``.

Contrast at ``f``: ``C(f) = 2 |Σ w (I - Ī) exp(-i2π f·x)| / Σ w I`` with a window ``w`` and ``Ī`` the image's
``w``-weighted mean (so that the mean's leakage is not counted: a Hann window's transform is 1e-2 of its peak 4 bins
away): ``"hann"`` (separable, smooth leakage, the peak within one bin of the true frequency) or ``None``
(rectangular: exact at whole-period bins of a periodic image).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._fft import lowpass
from .._grid import coords
from .._numerics import expi
from ..color import shares as white_shares
from .._types import Array, Float
from ..layers.render import Retina
from .component import MoireComponent

__all__ = ["moire_contrast", "moire_image", "spectrum_peaks"]

WINDOWS = ("hann", None)


def _window(n, kind, dtype):
    if kind is None:
        return jnp.ones(n, dtype)
    return 0.5 - 0.5 * jnp.cos(2 * jnp.pi * jnp.arange(n, dtype=dtype) / n)  # periodic Hann, zero at sample 0


def _channels(fn, retina, channel, stack=None):
    """One channel of ``stack`` (default the retina's intensity; ``(channels, ny, nx)``), or (``None``) the white
    screen's luminance: the lit channels each relative to its own mean, weighted by its share of a D65 white's
    luminance (:func:`~wavemoire.color.luminance_shares`; one lit channel: that channel)."""
    if not isinstance(retina, Retina):
        raise ValueError(f"{fn}: retina must be a wavemoire.Retina (from render); got {type(retina).__name__}")
    stack = retina.intensity if stack is None else stack
    c = stack.shape[0]
    if channel is None:
        lit = [i for i, e in enumerate(retina.plan.emitters) if e] or list(range(c))
        if len(lit) == 1:
            return stack[lit[0]]
        shares = white_shares(fn, [retina.wavelengths[i] for i in lit])
        return sum(s * stack[i] / jnp.mean(stack[i]) for s, i in zip(shares, lit))
    if not (isinstance(channel, int) and -c <= channel < c):
        raise ValueError(f"{fn}: channel must be None (the luminance of the lit channels) or an index in [-{c}, "
                         f"{c}); got {channel!r}")
    return stack[channel]


def moire_contrast(retina: Retina, frequency, *, channel: int | None = None, window: str | None = "hann"
                   ) -> Float[Array, ""]:
    """``C(f)`` (module docstring) at front-plane ``frequency = (fx, fy)`` cycles/m; jittable and differentiable."""
    fn = "moire_contrast"
    if window not in WINDOWS:
        raise ValueError(f"{fn}: window must be one of {list(WINDOWS)}; got {window!r}")
    image = _channels(fn, retina, channel)
    f = _checks.as_array(frequency, image.dtype)
    if f.shape != (2,):
        raise ValueError(f"{fn}: frequency must be (fx, fy) cycles/m; got shape {f.shape}")
    return _contrast(image, f, _checks.as_array(retina.plan.dx, image.dtype), window)


@functools.partial(jax.jit, static_argnames="window")
def _contrast(image, f, pitch, window):
    """:func:`moire_contrast` of one image (one compiled program a shape and window, not one an operation)."""
    ny, nx = image.shape
    wy, wx = _window(ny, window, image.dtype), _window(nx, window, image.dtype)
    cd = jnp.result_type(image.dtype, jnp.complex64)
    ey = wy * expi(2 * jnp.pi * f[1] * coords(ny, pitch), cd)
    ex = wx * expi(2 * jnp.pi * f[0] * coords(nx, pitch), cd)
    weighted = ey @ image.astype(cd) @ ex
    total = wy @ image @ wx
    # Less the window's transform of the weighted mean: the mean's leakage (a Hann window's sidelobes near DC, 1e-2
    # at 4 bins) is not a component of the image. Nothing changes at whole bins, where that transform is zero.
    leak = total / (jnp.sum(wy) * jnp.sum(wx)) * jnp.sum(ey) * jnp.sum(ex)
    return 2 * jnp.abs(weighted - leak) / total


def moire_image(retina: Retina, *, channel: int | None = None, cutoff: float | None = None
                ) -> Float[Array, "ny nx"]:
    """The eye-visible moiré: the retinal intensity's low-frequency part relative to its mean, ``I_low / <I_low> - 1``,
    on the front layer's coordinates (upright: the eye's inversion undone; sample ``(i, j)`` at
    ``((i - ny//2) p, (j - nx//2) p)`` with ``p = retina.plan.dx``).

    ``cutoff`` (front-plane cycles/m; default the plan's low-frequency limit, half the finest layer's fundamental):
    frequencies below ``0.8 cutoff`` are kept, a raised cosine to zero at ``cutoff`` (the layers' own structure,
    the pixels, lies above it). At the default cutoff a lattice-route retina carries its low-frequency part filtered
    on a wider window (``Retina.low``: the panel goes on past the window, so the edges are exact); otherwise the
    window's even extension is filtered (its edges are not joined to each other, but a pattern cut by the edge
    leaves a band of about ``8 / cutoff`` at the edges that is not the panel's). Jittable and differentiable.
    """
    fn = "moire_image"
    image = _channels(fn, retina, channel)
    f_max = retina.plan.low_frequency if cutoff is None else cutoff
    if not (isinstance(f_max, int | float) and 0 < f_max < float("inf")):
        raise ValueError(f"{fn}: cutoff must be a finite number > 0 (cycles/m); got {cutoff!r}")
    if cutoff is None and retina.low is not None:
        low = _channels(fn, retina, channel, retina.low)
    else:
        low = lowpass(image, retina.plan.dx, f_max)
    # Sample j of the retina sees the front-plane point -x_j: j -> (n - j) mod n on even grids, n - 1 - j on odd.
    ny, nx = image.shape
    low = jnp.roll(low[::-1, ::-1], (1 - ny % 2, 1 - nx % 2), axis=(0, 1))
    # Relative to the low part's mean: the image's own mean holds the pixels' average over periods the window cuts.
    return low / jnp.mean(low) - 1


def spectrum_peaks(retina: Retina, *, max_frequency: float | None = None, channel: int | None = None,
                   count: int = 8) -> list[MoireComponent]:
    """The strongest local maxima of the Hann-windowed intensity spectrum below ``max_frequency`` (cycles/m; default
    the plan's low-frequency limit), excluding DC and its leakage (``|k| <= 2`` bins on both axes); host-side. Each is a
    :class:`~wavemoire.MoireComponent` at its FFT bin's frequency with its Hann-windowed contrast."""
    fn = "spectrum_peaks"
    image = np.asarray(_channels(fn, retina, channel), float)
    ny, nx = image.shape
    pitch = retina.plan.dx
    fmax = retina.plan.low_frequency if max_frequency is None else float(max_frequency)
    w = np.outer(np.asarray(_window(ny, "hann", jnp.float64)), np.asarray(_window(nx, "hann", jnp.float64)))
    spec = np.abs(np.fft.fftshift(np.fft.fft2(image * w)))
    dc = spec[ny // 2, nx // 2]
    ky, kx = np.meshgrid(np.arange(ny) - ny // 2, np.arange(nx) - nx // 2, indexing="ij")
    fy, fx = ky / (ny * pitch), kx / (nx * pitch)
    padded = np.pad(spec, 1, mode="wrap")
    neighbours = np.max([padded[1 + a:1 + a + ny, 1 + b:1 + b + nx] for a in (-1, 0, 1) for b in (-1, 0, 1)
                         if (a, b) != (0, 0)], axis=0)
    half = (ky > 0) | ((ky == 0) & (kx > 0))  # one of each ±f pair
    ok = (spec > neighbours) & half & (np.hypot(fx, fy) <= fmax) & ~((np.abs(ky) <= 2) & (np.abs(kx) <= 2))
    idx = np.argsort(-spec[ok])[:count]
    return [MoireComponent((float(fx[ok][j]), float(fy[ok][j])), float(2 * spec[ok][j] / dc)) for j in idx]
