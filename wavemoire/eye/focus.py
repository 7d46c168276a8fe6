"""The eye's residual defocus: the one rule every kernel, the plan and the closed form use.

An eye of (air-equivalent) length ``d`` and focal length ``f`` looking at a plane at ``L`` leaves the retinal field
the quadratic phase ``exp(iπ W |x|²/λ)`` (object-side coordinates scaled by ``L/d``) with

``W = 1/L + 1/d - 1/f + Δ``   (dioptres; ``Δ`` an extra defocus, e.g. the eye's chromatic aberration),

zero when the eye is focused on the plane (``f = 1/(1/L + 1/d)``, :func:`~wavemoire.eye_focal_length`). Plain
arithmetic: it takes concrete floats (host-side plans) and traced arrays (kernels) alike.
"""

from __future__ import annotations

__all__ = ["residual_defocus"]


def residual_defocus(distance, eye_length, focal_length, extra=0.0):
    """``W = 1/L + 1/d - 1/f + Δ`` (module docstring)."""
    return 1 / distance + 1 / eye_length - 1 / focal_length + extra
