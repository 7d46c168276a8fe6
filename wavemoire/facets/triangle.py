"""Fourier transform of a triangle's indicator, stable on and near the singular lines (DESIGN §3.3).

For a flat triangle with vertices ``P_i`` (in 2D, or in 3D for a surface integral) and a frequency vector ``q``,

    ∫_T exp(-i2π q·r) dS = 2|T| exp[a_1, a_2, a_3],   a_i = -i2π q·P_i,

the second divided difference of ``exp`` at the three ``a_i`` times twice the area: symmetric in the vertices (no
local frame, no vertex order) and equal to ``|T|`` at ``q = 0``. The textbook quotient formula is singular wherever
two ``q·P_i`` coincide (the lines perpendicular to the edges). Here, with ``t_i = q·P_i`` in cycles,

* first differences are ``exp[a_i, a_j] = exp(-iπ(t_i + t_j)) sinc(t_i - t_j)`` (no division by a small gap);
* the second difference divides by the largest of the three gaps only, the middle point chosen accordingly;
* when all three ``t_i`` lie within ``1e-3`` cycles a Taylor series about their mean ``c`` is used instead:
  ``exp[a] = e^c (1/2 + h_2/24 + h_3/120 + h_4/720)``, ``h_k`` the complete homogeneous polynomials of the
  deviations ``δ_i = a_i - c`` (truncation below 1e-12 relative at the threshold).

Both branches are evaluated under the double-where pattern, so values and gradients are finite everywhere; no
``==`` test on floating-point values is made.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float, Inexact

from .. import _checks
from .._numerics import complex_dtype, expi, real_dtype

TAYLOR_GAP = 1e-3  # cycles: below this largest gap the series is used


def exp_divided_difference(t: Float[Array, "... 3"], dtype) -> Inexact[Array, "..."]:
    """``exp[a_1, a_2, a_3]`` for ``a_i = -i2π t_i`` (``t`` in cycles, last axis the three points).

    Args:
        t: ``(..., 3)`` real phases in cycles.
        dtype: complex dtype of the result.

    Returns:
        The second divided difference, complex, shape ``(...)``. It is ``1/2`` when all ``t_i`` are equal.
    """
    t1, t2, t3 = t[..., 0], t[..., 1], t[..., 2]
    g12, g23, g13 = jnp.abs(t1 - t2), jnp.abs(t2 - t3), jnp.abs(t1 - t3)
    # The ends of the largest gap and the middle point, chosen without comparing floats for equality.
    use12 = (g12 >= g23) & (g12 >= g13)
    use23 = ~use12 & (g23 >= g13)
    lo = jnp.where(use12, t1, jnp.where(use23, t2, t1))
    hi = jnp.where(use12, t2, jnp.where(use23, t3, t3))
    mid = jnp.where(use12, t3, jnp.where(use23, t1, t2))
    gap = jnp.abs(hi - lo)
    far = gap > TAYLOR_GAP

    # Divided-difference branch: (exp[lo, mid] - exp[mid, hi]) / (a_lo - a_hi), a = -i2π t.
    safe_gap_den = jnp.where(far, lo - hi, jnp.ones_like(gap))
    d1 = expi(-jnp.pi * (lo + mid), dtype) * jnp.sinc(lo - mid)
    d2 = expi(-jnp.pi * (mid + hi), dtype) * jnp.sinc(mid - hi)
    dd = (d1 - d2) / (-2j * jnp.pi * safe_gap_den)

    # Taylor branch about the mean: e^c Σ_n h_{n-2}(δ)/n!, δ_i = a_i - c (Σ δ = 0).
    c = (t1 + t2 + t3) / 3
    small = jnp.where(far[..., None], jnp.zeros_like(t), t - c[..., None])
    delta = -2j * jnp.pi * small.astype(dtype)
    p2 = jnp.sum(delta**2, axis=-1)
    p3 = jnp.sum(delta**3, axis=-1)
    p4 = jnp.sum(delta**4, axis=-1)
    # h2 = p2/2, h3 = p3/3, h4 = p2²/8 + p4/4 for power sums of zero-mean points.
    series = 0.5 + p2 / 48 + p3 / 360 + (p2**2 / 8 + p4 / 4) / 720
    taylor = expi(-2 * jnp.pi * c, dtype) * series
    return jnp.where(far, dd, taylor)


def _vertices(fn: str, vertices, ndim: int, name: str = "vertices"):
    """Validated ``(..., 3, ndim)`` triangle vertices: the right shape and finite (metres)."""
    v = jnp.asarray(vertices) if not hasattr(vertices, "shape") else vertices
    if v.ndim < 2 or v.shape[-2:] != (3, ndim):
        raise ValueError(f"{fn}: {name} must have shape (..., 3, {ndim}) (triangles of {ndim}D points, metres); "
                         f"got {tuple(v.shape)}")
    rd = real_dtype(v)
    with jax.ensure_compile_time_eval():
        v = jnp.asarray(v, rd)
    v = _checks.require(v, lambda: jnp.isfinite(v), f"{fn}: {name} must be finite (metres)")
    return v


def triangle_area(vertices: Float[Array, "... 3 d"]) -> Float[Array, "..."]:
    """Area (m²) of 2D or 3D triangles, ``|e1 x e2| / 2``."""
    e1 = vertices[..., 1, :] - vertices[..., 0, :]
    e2 = vertices[..., 2, :] - vertices[..., 0, :]
    if vertices.shape[-1] == 2:
        return jnp.abs(e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]) / 2
    cross = jnp.cross(e1, e2)
    return jnp.sqrt(jnp.sum(cross**2, axis=-1)) / 2


def triangle_spectrum(
    vertices: Float[Array, "... 3 2"], fx: Float[Array, "..."], fy: Float[Array, "..."]
) -> Inexact[Array, "..."]:
    """Fourier transform ``G(f) = ∫_T exp(-i2π (fx x + fy y)) dx dy`` of a 2D triangle's indicator.

    Args:
        vertices: ``(..., 3, 2)`` vertex coordinates ``(x, y)`` in metres, any order.
        fx, fy: frequencies in cycles/m; ``fx``, ``fy`` and the vertices' batch shape broadcast together
            (with equal ranks, as ``jax_numpy_rank_promotion="raise"`` wants).

    Returns:
        Complex spectrum in m², of the broadcast shape; precision follows the inputs. ``G(0)`` is the area.
        Stable on and near the singular lines (module docstring); finite gradients everywhere.
    """
    fn = "triangle_spectrum"
    v = _vertices(fn, vertices, 2)
    cd = complex_dtype(v, fx, fy)
    rd = jnp.finfo(cd).dtype
    v = v.astype(rd)
    fx, fy = jnp.asarray(fx, rd), jnp.asarray(fy, rd)
    shape = jnp.broadcast_shapes(v.shape[:-2], jnp.shape(fx), jnp.shape(fy))
    v = jnp.broadcast_to(v, shape + (3, 2))
    fx, fy = jnp.broadcast_to(fx, shape), jnp.broadcast_to(fy, shape)
    t = fx[..., None] * v[..., 0] + fy[..., None] * v[..., 1]  # (..., 3) cycles
    return 2 * triangle_area(v) * exp_divided_difference(t, cd)
