"""The paper's line-defect filter (Fig. 4): remove each shared edge's spectral branch from a facet's spectrum.

A triangle's spectrum is singular (decays only as ``1/|f|``) along the line through its carrier perpendicular to each
edge, ``f·t̂_k = 0`` in the facet's own frequency coordinates (straight there, curved once remapped to global
frequencies). Where two facets share an edge, their two branches cancel exactly for a continuous field; a facet
spectrum computed by FFT interpolation does not cancel, and the residue is a dark or bright line along the edge's image
(a "line defect"). The filter multiplies each facet's spectrum by

    M(f) = Π_k [1 - s_k B_k(f) (1 - C(f))],   B_k = w(f·t̂_k / σ_k),   C = w(|f| / ρ),   w(x) = exp(-x⁸/2),

``s_k = 1`` for shared edges only, ``f`` the in-plane part of ``q = k - ĉ/λ`` (cycles/m), ``σ_k = width_k / 2`` and
``ρ`` the core radius: a smooth band around each shared-edge branch is removed, except in the low-frequency core that
carries the facet's mean brightness. The flat-topped window ``w`` (0.99 at 0.7, 0.61 at 1, 0.01 at 1.3) keeps the band
and the core sharp yet smooth, so the spectrum stays differentiable in the vertices.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .._types import Array, Float

__all__ = ["LineFilter", "line_filter_mask"]


class LineFilter(eqx.Module):
    """The line-defect filter's band width and core radius.

    Attributes:
        width: full width (cycles/m) of the band removed around each shared-edge branch, or ``None`` for the default
            ``2 / ℓ_k`` (``ℓ_k`` the edge's length: the main lobe of the edge's sinc along its own direction).
        core: radius (cycles/m) of the low-frequency core kept whole, or ``None`` for the default ``4 / ℓ_min``
            (``ℓ_min`` the facet's shortest edge: the facet's own main lobe and its first side lobes).

    The defaults scale with the facets, so they serve the paper's surfaces (mm facets at 0.3-1 m) and any other.
    """

    width: float | None = None
    core: float | None = None

    def __check_init__(self):
        for name in ("width", "core"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, int | float) and value > 0 and value < float("inf")):
                raise ValueError(f"LineFilter: {name} must be None (the default) or a finite number > 0 (cycles/m); "
                                 f"got {value!r}")


def line_filter_mask(
    line_filter: LineFilter,
    vertices: Float[Array, "*b 3 3"],
    shared: Float[Array, "*b 3"],
    q: tuple[Float[Array, "*g"], Float[Array, "*g"], Float[Array, "*g"]],
) -> Float[Array, "*s"]:
    """``M(f)`` of every facet at every frequency sample (shapes broadcast; ``shared`` 1.0 for a shared edge)."""
    qx, qy, qz = q
    edges = [vertices[..., (k + 1) % 3, :] - vertices[..., k, :] for k in range(3)]
    lengths = [jnp.sqrt(jnp.sum(e**2, axis=-1)) for e in edges]
    normal = jnp.cross(edges[0], -edges[2])
    normal = normal / jnp.sqrt(jnp.sum(normal**2, axis=-1, keepdims=True))
    nq = qx * normal[..., 0] + qy * normal[..., 1] + qz * normal[..., 2]
    # In-plane |f|² = |q|² - (n̂·q)².
    f2 = jnp.maximum(qx**2 + qy**2 + qz**2 - nq**2, 0.0)
    shortest = jnp.minimum(jnp.minimum(lengths[0], lengths[1]), lengths[2])
    rho = 4 / shortest if line_filter.core is None else jnp.asarray(line_filter.core, qx.dtype)
    keep_core = jnp.exp(-0.5 * (f2 / rho**2) ** 4)
    mask = 1.0
    for k in range(3):
        t = edges[k] / lengths[k][..., None]
        along = qx * t[..., 0] + qy * t[..., 1] + qz * t[..., 2]  # f·t̂_k
        sigma = (1 / lengths[k] if line_filter.width is None else jnp.asarray(line_filter.width, qx.dtype) / 2)
        band = jnp.exp(-0.5 * (along / sigma) ** 8)
        mask = mask * (1 - shared[..., k] * band * (1 - keep_core))
    return mask
