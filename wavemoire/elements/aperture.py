"""Apertures with area-weighted edges: each sample holds the fraction of its pixel that the aperture covers.

Point-sampled apertures jump by whole pixels as the size or position changes, so their fields (and gradients) are
staircases. Area weighting makes the transmittance continuous and piecewise smooth in diameter, size and centre:
a rectangle's coverage is exact (product of 1D overlaps); a circle's uses the exact coverage of the pixel by the
tangent half-plane at the nearest edge point, moved inwards by the pixel-averaged sagitta. The plain tangent rule
over-counts the area by ``(dx/D)²/3``; the corrected rule's residual is below ``0.1 (dx/D)²`` even at 5 pixels
across and about 1e-7 at 200 (tests/test_elements.py).
"""

from __future__ import annotations

import functools
import math
import numbers

import jax
import jax.numpy as jnp
import jax.scipy.special

from .. import _checks, _memory
from .._grid import batch_params, coords, lift
from .._numerics import real_dtype, safe_div, safe_sqrt
from .._types import Array, Float, Param, PitchLike, PointLike, Shape2, Pair

__all__ = ["circular_aperture", "rect_aperture"]


def _real_dtype(fn, dtype, *inputs):
    if dtype is None:
        return real_dtype(*inputs)
    try:
        dt = jnp.dtype(dtype)
    except TypeError:
        dt = None
    if dt is None or not jnp.issubdtype(dt, jnp.floating):
        raise ValueError(f"{fn}: dtype must be float32 or float64; got {dtype!r}")
    return jnp.result_type(dt)


def _guard(fn, shape, batch_shape, rd):
    """Refuse a transmittance grid (and its two coordinate grids) that cannot fit in memory."""
    _memory.require_memory(fn, _memory.grid_bytes(shape, math.prod(batch_shape), jnp.dtype(rd).itemsize, 4),
                           f"a {shape[0]}x{shape[1]} grid (batch {tuple(batch_shape)})")


def _grid(fn, shape, dx, dtype, *inputs):
    """The validated grid of an aperture: ``(ny, nx)``, its real dtype and pitch ``(dy, dx)``."""
    ny, nx = _checks.shape2(fn, shape)
    rd = _real_dtype(fn, dtype, dx, *inputs)
    return (ny, nx), rd, _checks.pitch(fn, dx, rd)


def _axes(shape, d, nb):
    """Sample positions ``y (ny, 1)`` and ``x (1, nx)``, lifted over ``nb`` batch axes."""
    return lift(coords(shape[0], d[0])[:, None], nb), lift(coords(shape[1], d[1])[None, :], nb)


def _overlap(x: Float[Array, "..."], pitch, lo, hi) -> Float[Array, "..."]:
    """Fraction of the pixel ``[x - pitch/2, x + pitch/2]`` inside ``[lo, hi]``."""
    inside = jnp.minimum(x + pitch / 2, hi) - jnp.maximum(x - pitch / 2, lo)
    return jnp.clip(inside / pitch, 0, 1)


def rect_aperture(
    shape: Shape2,
    dx: PitchLike,
    size: Param | Pair,
    *,
    center: PointLike = (0.0, 0.0),
    dtype=None,
) -> Float[Array, "... ny nx"]:
    """Axis-aligned rectangular aperture with exact pixel-area coverage.

    Args:
        shape: grid ``(ny, nx)`` (centred, docs/conventions.md).
        dx: pitch in metres, a scalar or ``(dy, dx)``.
        size: full side lengths ``(height, width)`` in metres, or one side for a square; batch axes lead.
        center: ``(y0, x0)`` in metres; batch axes lead.
        dtype: real dtype of the result; default follows the inputs.

    Returns:
        Transmittance in ``[0, 1]``, shape ``(*batch, ny, nx)``.
    """
    fn = "rect_aperture"
    (ny, nx), rd, d = _grid(fn, shape, dx, dtype, size, center)
    s = _checks.real(fn, "size", size, rd)
    s = jnp.stack([s, s], axis=-1) if s.ndim == 0 else s
    if s.shape[-1:] != (2,):
        raise ValueError(f"{fn}: size must be a side length or a pair (height, width) in metres; got shape {s.shape}")
    s = _checks.positive(fn, "size", s, rd)
    c = _checks.pair(fn, "center", center, rd, batched=True)
    _guard(fn, (ny, nx), _checks.broadcast(fn, size=s.shape[:-1], center=c.shape[:-1]), rd)
    return _rect_core((ny, nx), d, s, c)


@functools.partial(jax.jit, static_argnames="shape")
def _rect_core(shape, d, s, c):
    """:func:`rect_aperture` of validated sizes and centres (one compiled program a shape)."""
    hy, hx, cy, cx = batch_params("rect_aperture", size_y=s[..., 0], size_x=s[..., 1], center_y=c[..., 0],
                                  center_x=c[..., 1])
    y, x = _axes(shape, d, hy.ndim - 2)
    return _overlap(y, d[0], cy - hy / 2, cy + hy / 2) * _overlap(x, d[1], cx - hx / 2, cx + hx / 2)


def circular_aperture(
    shape: Shape2,
    dx: PitchLike,
    diameter: Param,
    *,
    center: PointLike = (0.0, 0.0),
    dtype=None,
) -> Float[Array, "... ny nx"]:
    """Circular aperture (pupil) with area-weighted edge pixels.

    Each pixel's value is the exact area fraction of the pixel on the inner side of the circle's tangent line at
    the edge point nearest the pixel centre: the CDF of the sum of the pixel's two projected half-widths along the
    normal, a piecewise quadratic in the signed distance ``R - r`` (C¹, so gradients in the diameter and centre are
    continuous).

    Args:
        shape: grid ``(ny, nx)``.
        dx: pitch in metres, a scalar or ``(dy, dx)``.
        diameter: diameter in metres (scalar or batch array).
        center: ``(y0, x0)`` in metres; batch axes lead.
        dtype: real dtype of the result; default follows the inputs.

    Returns:
        Transmittance in ``[0, 1]``, shape ``(*batch, ny, nx)``.
    """
    fn = "circular_aperture"
    (ny, nx), rd, d = _grid(fn, shape, dx, dtype, diameter, center)
    diam = _checks.positive(fn, "diameter", diameter, rd)
    c = _checks.pair(fn, "center", center, rd, batched=True)
    _guard(fn, (ny, nx), _checks.broadcast(fn, diameter=diam.shape, center=c.shape[:-1]), rd)
    return _circle_core((ny, nx), d, diam, c)


@functools.partial(jax.jit, static_argnames="shape")
def _circle_core(shape, d, diam, c):
    """:func:`circular_aperture` of validated diameters and centres (one compiled program a shape: eagerly, the
    coverage's thirty operations would each compile one)."""
    radius, cy, cx = batch_params("circular_aperture", radius=diam / 2, center_y=c[..., 0], center_x=c[..., 1])
    y, x = _axes(shape, d, radius.ndim - 2)
    return circle_coverage(y - cy, x - cx, radius, d[0], d[1])


def circle_coverage(y, x, radius, dy, dx):
    """Area fraction of the pixels centred at ``(y, x)`` (relative to the circle's centre) inside a circle.

    All arguments broadcast (metres); kernels that build pupils on wavelength-dependent grids call this directly.
    """
    r2 = y**2 + x**2
    r = safe_sqrt(r2)
    # Projected pixel extents along the radial normal (the pixel at the exact centre takes the x axis).
    p = jnp.where(r2 > 0, safe_div(jnp.abs(x), r), 1.0) * dx
    q = jnp.where(r2 > 0, safe_div(jnp.abs(y), r), 0.0) * dy
    a, b = jnp.maximum(p, q), jnp.minimum(p, q)
    # Curvature: the circle lies a distance t²/(2R) inside its tangent at a tangential offset t; averaged over the
    # pixel (tangential variance (q_t² + p_t²)/12 with the roles of the axes swapped) this removes the area bias
    # (dx/D)²/3 of the plain tangent rule.
    p_t = jnp.where(r2 > 0, safe_div(jnp.abs(y), r), 0.0) * dx
    q_t = jnp.where(r2 > 0, safe_div(jnp.abs(x), r), 1.0) * dy
    sagitta = (p_t**2 + q_t**2) / (24 * radius)
    return _box_sum_cdf(radius - r - sagitta, a, b)


def pupil_profile(y, x, radius, edge: float, dy, dx):
    """The eye's pupil transmittance at pupil-plane samples ``(y, x)`` (metres from its centre), the one home of its
    edge: the sharp disc's pixel coverage (:func:`circle_coverage`) for ``edge = 0``, else the soft disc
    :func:`soft_disc` with the spread :func:`pupil_spread`. ``edge`` is a static float (metres)."""
    if edge == 0:
        return circle_coverage(y, x, radius, dy, dx)
    return soft_disc(y**2 + x**2, radius, pupil_spread(edge, dy, dx))


def pupil_spread(edge, dy, dx):
    """The soft edge's width on a pupil grid of pitch ``(dy, dx)``: ``edge``, or the pixel's own spread
    ``sqrt((dy² + dx²) / 24)`` (a box's standard deviation, averaged over the two axes) where that is wider, so that
    an edge the grid does not resolve is the pixel-wide edge of a sampled disc rather than a staircase. A resolved
    edge is the same on every grid: a periodic tile's pupil is that of a larger periodic window."""
    if all(isinstance(v, numbers.Real) for v in (edge, dy, dx)):  # a plan's floats: no program compiled
        return max(edge, math.sqrt((dy**2 + dx**2) / 24))
    return jnp.maximum(edge, jnp.sqrt((dy**2 + dx**2) / 24))


def soft_disc(r2, radius, spread):
    """The soft pupil ``erfc((r² - R²) / (2√2 R s)) / 2`` at ``r² = r2`` (``s = spread``). Near ``r = R`` it is an
    error-function step of width ``s`` in ``r``; written in ``r²`` it is smooth at the centre (an edge written in
    ``r`` is a cone there, whose point spread decays only as ``r⁻³``: docs/eye.md)."""
    return 0.5 * jax.scipy.special.erfc((r2 - radius**2) / (2 * math.sqrt(2) * radius * spread))


def _box_sum_cdf(s, a, b):
    """``P(U_a + U_b <= s)`` for independent ``U_a ~ U(-a/2, a/2)``, ``U_b ~ U(-b/2, b/2)``, ``a >= b >= 0``, ``a > 0``.

    Linear for ``|s| <= (a-b)/2``, quadratic tails ``t²/(2ab)`` with ``t = (a+b)/2 - |s|`` up to ``|s| = (a+b)/2``;
    written without cancellation so that ``b -> 0`` (axis-aligned normals) is exact.
    """
    t = (a + b) / 2 - jnp.abs(s)
    tail = safe_div(jnp.maximum(t, 0) ** 2, 2 * a * b)  # only used where t < b, i.e. b > 0
    linear = 0.5 + s / a
    upper = jnp.where(s > 0, 1 - tail, tail)
    return jnp.where(jnp.abs(s) <= (a - b) / 2, linear, jnp.where(t > 0, upper, jnp.where(s > 0, 1.0, 0.0)))
