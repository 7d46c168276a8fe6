"""Fourier transform of a triangle's indicator, stable on and near the singular lines (docs/facets.md).

For a flat triangle with vertices ``P_i`` (in 2D, or in 3D for a surface integral) and a frequency vector ``q``,

    ∫_T exp(-i2π q·r) dS = 2|T| exp[a_1, a_2, a_3],   a_i = -i2π q·P_i,

the second divided difference of ``exp`` at the three ``a_i`` times twice the area: symmetric in the vertices (no
local frame, no vertex order) and equal to ``|T|`` at ``q = 0``. The textbook quotient formula is singular wherever
two ``q·P_i`` coincide (the lines perpendicular to the edges). Here, with ``t_i = q·P_i`` in cycles,

* first differences are ``exp[a_i, a_j] = exp(-iπ(t_i + t_j)) sinc(t_i - t_j)`` (no division by a small gap);
* the second difference divides by the largest of the three gaps only, the middle point chosen accordingly;
* when all three ``t_i`` lie within ``1e-3`` cycles a Taylor series about the midpoint ``m`` of the first pair
  is used instead: ``exp[a] = e^{a_m} (1/2 + h_1/6 + h_2/24 + h_3/120 + h_4/720)``, ``h_k`` the complete homogeneous
  polynomials of the deviations ``δ_i = a_i - a_m`` (truncation below 1e-13 relative at the threshold); both
  branches share the exponential ``e^{a_m}``;
* phases are taken relative to the triangle's centroid, whose own phase enters only that shared exponential, so
  the differences keep every digit wherever the triangle sits.

Both branches are evaluated under the double-where pattern, so values and gradients are finite everywhere; no
``==`` test on floating-point values is made.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from .. import _checks
from .._grid import to_rank
from .._numerics import complex_dtype, expi, materialize_when_differentiated, sinc
from .._types import Array, ArrayLike, Float, Inexact, Real

TAYLOR_GAP = 1e-3  # cycles: below this largest gap the series is used


def exp_divided_difference(
    t1: Float[Array, "*b"], t2: Float[Array, "*b"], t3: Float[Array, "*b"], dtype,
    offset: Float[Array, "*#b"] | None = None,
) -> Inexact[Array, "*b"]:
    """``exp[a_1, a_2, a_3]`` for ``a_i = -i2π (t_i + offset)`` (cycles).

    Args:
        t1, t2, t3: real phases in cycles of the three points, best relative to the triangle's centroid (small, so
            that their differences keep every digit). Three arrays rather than one ``(..., 3)``: XLA's CPU backend
            handles a minor axis of 3 badly, most of all in the reverse pass (the gradient cost 11x the forward
            instead of 6x).
        dtype: complex dtype of the result.
        offset: a common phase (cycles) of the three points, e.g. ``q·centroid``; it enters only the one shared
            exponential, so a large offset costs phase accuracy but never the accuracy of the differences.

    Returns:
        The second divided difference, complex, shape ``(...)``. It is ``1/2`` when all ``t_i`` are equal.

    Both branches share one complex exponential, ``e^{a_m}`` at the midpoint ``m`` of the first pair, and the
    arithmetic is real wherever the factors are purely real or imaginary: the divided-difference branch divides by
    the imaginary ``a_lo - a_hi`` as a real scale and a quarter turn, the series is assembled from real power sums.
    """
    # Under differentiation the phases are computed once into buffers. XLA otherwise re-derives them, and the choice
    # of the largest gap below, inside each fusion that needs them; where two gaps tie to the last bit (a frequency on
    # a singular line) fusions that round the phases differently (contracted multiply-adds) choose differently, and
    # a batched forward mode then paired the value of one choice with the tangent of another (jacfwd of a lattice
    # spectrum 15 % off, jvp and reverse mode right; tests/test_triangle.py). A plain call fuses the choice once.
    t1, t2, t3 = materialize_when_differentiated(t1, t2, t3)
    g12, g23, g13 = jnp.abs(t1 - t2), jnp.abs(t2 - t3), jnp.abs(t1 - t3)
    # The ends of the largest gap and the middle point, chosen without comparing floats for equality.
    use12 = (g12 >= g23) & (g12 >= g13)
    use23 = ~use12 & (g23 >= g13)
    lo = jnp.where(use12, t1, jnp.where(use23, t2, t1))
    hi = jnp.where(use12, t2, jnp.where(use23, t3, t3))
    mid = jnp.where(use12, t3, jnp.where(use23, t1, t2))
    gap = lo - hi
    far = jnp.abs(gap) > TAYLOR_GAP
    m0 = (lo + mid) / 2
    c = jnp.zeros_like(m0) if offset is None else offset
    e0 = expi(-2 * jnp.pi * (m0 + c), dtype)  # e^{a_m}, shared by both branches
    e1 = expi(-jnp.pi * (mid + hi) - 2 * jnp.pi * c, dtype)
    # Under differentiation these four are computed once into buffers: XLA would otherwise recompute their cosines
    # and sines in each fusion of the reverse pass (the gradient cost 7x the forward instead of 4x).
    e0, e1, sa, sb = materialize_when_differentiated(e0, e1, sinc(lo - mid), sinc(mid - hi))

    # Divided-difference branch: (exp[lo, mid] - exp[mid, hi]) / (a_lo - a_hi), exp[x, y] = e^{-iπ(x+y)} sinc(x - y).
    diff = e0 * sa - e1 * sb
    scale = 1 / (2 * jnp.pi * jnp.where(far, gap, jnp.ones_like(gap)))  # 1/(a_lo - a_hi) = i scale
    dd = lax.complex(-jnp.imag(diff) * scale, jnp.real(diff) * scale)

    # Series about m: e^{a_m} Σ_n h_{n-2}(δ)/n!, δ_i = a_i - a_m = -i2π s_i; with P_k = (2π)^k Σ s_i^k the power
    # sums are p1 = -i P1, p2 = -P2, p3 = i P3, p4 = P4, and h_0..h_4 (complete homogeneous) are real or imaginary.
    # (Power sums from the three slices: a size-3 reduction over the last axis is slow on XLA's CPU backend.)
    s1, s2, s3 = (jnp.where(far, jnp.zeros_like(m0), ti - m0) for ti in (t1, t2, t3))
    P1, P2, P3, P4 = ((2 * jnp.pi) ** k * (s1**k + s2**k + s3**k) for k in (1, 2, 3, 4))
    h2 = -(P1**2 + P2) / 2
    h3 = (P1**3 + 3 * P1 * P2 + 2 * P3) / 6  # h_3 = i h3
    h4 = (P1**4 + 6 * P1**2 * P2 + 3 * P2**2 + 8 * P1 * P3 + 6 * P4) / 24
    series = lax.complex(0.5 + h2 / 24 + h4 / 720, -P1 / 6 + h3 / 120).astype(dtype)
    return jnp.where(far, dd, e0 * series)


def triangle_area(vertices: Float[Array, "*b 3 d"]) -> Float[Array, "*b"]:
    """Area (m²) of 2D or 3D triangles, ``|e1 x e2| / 2``."""
    e1 = vertices[..., 1, :] - vertices[..., 0, :]
    e2 = vertices[..., 2, :] - vertices[..., 0, :]
    if vertices.shape[-1] == 2:
        return jnp.abs(e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]) / 2
    cross = jnp.cross(e1, e2)
    return jnp.sqrt(jnp.sum(cross**2, axis=-1)) / 2


def triangle_spectrum(
    vertices: Real[ArrayLike, "... 3 2"], fx: Real[ArrayLike, "..."], fy: Real[ArrayLike, "..."]
) -> Inexact[Array, "..."]:
    """Fourier transform ``G(f) = ∫_T exp(-i2π (fx x + fy y)) dx dy`` of a 2D triangle's indicator.

    Args:
        vertices: ``(..., 3, 2)`` vertex coordinates ``(x, y)`` in metres, any order.
        fx, fy: frequencies in cycles/m; ``fx``, ``fy`` and the vertices' batch shape broadcast together
            (with equal ranks, as ``jax_numpy_rank_promotion="raise"`` wants).

    Returns:
        Complex spectrum in m², of the broadcast shape; precision follows the inputs. ``G(0)`` is the area.
        Stable on and near the singular lines (module docstring); finite gradients everywhere. A zero-area
        triangle has a zero spectrum.
    """
    fn = "triangle_spectrum"
    v = _checks.triangles(fn, vertices, 2)
    cd = complex_dtype(v, fx, fy)
    rd = jnp.finfo(cd).dtype
    v = v.astype(rd)
    fx = _checks.finite(fn, "fx", fx, rd, unit="cycles/m")
    fy = _checks.finite(fn, "fy", fy, rd, unit="cycles/m")
    rank = len(_checks.broadcast(fn, vertices=v.shape[:-2], fx=fx.shape, fy=fy.shape))
    return _triangle_core(to_rank(v, rank, 2), to_rank(fx, rank), to_rank(fy, rank))


@jax.jit
def _triangle_core(v, fx, fy):
    """:func:`triangle_spectrum` on validated inputs of equal ranks (one compiled program per shape)."""
    cd = complex_dtype(v)
    # Per-triangle quantities stay on the vertices' batch shape; only the phases are formed per frequency sample.
    area2 = 2 * triangle_area(v)
    centroid = jnp.mean(v, axis=-2)
    rel = v - centroid[..., None, :]
    t = [fx * rel[..., i, 0] + fy * rel[..., i, 1] for i in range(3)]  # cycles, relative to the centroid
    return area2 * exp_divided_difference(*t, cd, fx * centroid[..., 0] + fy * centroid[..., 1])
