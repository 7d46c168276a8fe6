"""The stack seen from the eye: the distances to the layers and the gaps as the light converging on the eye carries
them on the front plane (docs/layers.md). One home for both rules; plain arithmetic on numpy (host-side plans) or
jax arrays (traced)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["stack_radii", "front_gap"]


def stack_radii(distance, gaps, cos_theta=1.0):
    """Distance (m) from the eye lens to each layer, front to back: ``R_0 = L``, ``R_k = L + Σ_{j<k} g_j / cos θ``
    (along a line of sight at ``θ``; ``cos θ = 1`` facing the eye)."""
    xp = jnp if any(isinstance(x, jax.Array) for x in (distance, gaps, cos_theta)) else np
    gaps = xp.asarray(gaps)
    return distance + xp.concatenate([xp.zeros((1,), gaps.dtype), xp.cumsum(gaps)]) / cos_theta


def front_gap(gap, r_front, r_back, distance):
    """A gap ``g`` between layers at ``r_front`` and ``r_back`` from the eye as the render carries it in front-plane
    coordinates: ``g L² / (R R')`` (Fresnel scaling of light converging on the eye; coordinates scaled by ``s`` scale
    distances by ``s²``)."""
    return gap * distance**2 / (r_front * r_back)
