"""Viewing geometry: the eye on a sphere around the surface, and the eye's frame.

The surface sits near z = 0 facing +z. The eye lens centre is at ``distance (sinθ cosφ, sinθ sinφ, cosθ)`` and looks
at the origin; ``view_angle = (θ, φ)`` (radians) is the paper's observation angle. The eye's frame is the world
rotated about the axis ``(-sinφ, cosφ, 0)`` by ``-θ``: the lens centre lands on ``+z'`` at ``(0, 0, distance)``, and
at ``θ = 0`` the frame is the world's (any ``φ``). Smooth in ``θ`` and ``φ`` (they are traced and differentiated).
"""

from __future__ import annotations

import jax.numpy as jnp

from .._types import Array, Float

__all__ = ["view_rotation", "eye_position"]


def _rz(a):
    c, s = jnp.cos(a), jnp.sin(a)
    z, o = jnp.zeros_like(a), jnp.ones_like(a)
    return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])])


def _ry(a):
    c, s = jnp.cos(a), jnp.sin(a)
    z, o = jnp.zeros_like(a), jnp.ones_like(a)
    return jnp.stack([jnp.stack([c, z, s]), jnp.stack([z, o, z]), jnp.stack([-s, z, c])])


def view_rotation(theta: Float[Array, ""], phi: Float[Array, ""]) -> Float[Array, "3 3"]:
    """The rotation ``R`` taking world coordinates to the eye's frame (``R @ eye_direction = ẑ``)."""
    to_eye = _rz(phi) @ _ry(theta) @ _rz(-phi)  # takes ẑ to the eye's direction
    return to_eye.T


def eye_projection(theta: Float[Array, ""], phi: Float[Array, ""]) -> Float[Array, "2 2"]:
    """``P`` taking a layer-frame frequency to the eye's frame (``F_eye = P G``), to first order at ``(θ, φ)``: the
    inverse transpose of the rotation's in-plane block."""
    return jnp.linalg.inv(view_rotation(theta, phi)[:2, :2]).T


def eye_position(distance: Float[Array, ""], theta: Float[Array, ""], phi: Float[Array, ""]) -> Float[Array, "3"]:
    """The eye lens centre in world coordinates (m)."""
    return distance * jnp.stack([jnp.sin(theta) * jnp.cos(phi), jnp.sin(theta) * jnp.sin(phi), jnp.cos(theta)])
