"""``PanelShape``: the analytic surface of :func:`~wavemoire.curved_panel`, for the panel-wide lattice route.

The panel is ``z = -k x²`` with ``k = 4 sag / width²`` (bent about y, apex at the origin, facing +z), its UVs the
unrolled metres ``(u, v) = (arc(x), y)`` with ``arc`` the arc length from ``x = 0``. A layer behind it lies on the
same surface translated by ``-depth`` along z (as the scene places layers: each gap along the axis of the front
layer's centre). Host-side numpy in float64: these are the exact ray-surface intersections and UV maps that the
moiré phases of a whole panel are computed from (:mod:`wavemoire.moire.panel`), to a small fraction of a pattern
period over 0.33 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PanelShape"]


@dataclass(frozen=True)
class PanelShape:
    """A :func:`~wavemoire.curved_panel`'s analytic shape: ``width`` (x), ``height`` (y) and ``sag`` (m) of the
    apex above the edges ``x = ±width/2``."""

    width: float
    height: float
    sag: float

    @property
    def k(self) -> float:
        """The curvature coefficient ``k`` of ``z = -k x²`` (1/m)."""
        return 4 * self.sag / self.width**2

    @property
    def uv_size(self) -> tuple[float, float]:
        """The unrolled panel ``(height, width)`` in UV metres (the arc length of its width)."""
        return self.height, 2 * float(self.arc(self.width / 2))

    def arc(self, x):
        """The arc length (m) along the surface from ``x = 0`` to ``x``."""
        x, k = np.asarray(x, float), self.k
        if k == 0:
            return x
        return 0.5 * (x * np.sqrt(1 + 4 * k**2 * x**2) + np.arcsinh(2 * k * x) / (2 * k))

    def x_of(self, u):
        """The inverse of :meth:`arc`: ``x`` at arc length ``u`` (Newton's method from ``x = u``; the slope is
        gentle, so a few steps reach float64's precision)."""
        u, k = np.asarray(u, float), self.k
        x = u.copy()
        if k == 0:
            return x
        for _ in range(8):
            x = x - (self.arc(x) - u) / np.sqrt(1 + 4 * k**2 * x**2)
        return x

    def point(self, u, v, depth: float = 0.0):
        """Points ``(..., 3)`` of the surface translated by ``-depth`` along z at UV ``(u, v)``."""
        x = self.x_of(u)
        v = np.broadcast_to(np.asarray(v, float), x.shape)
        return np.stack([x, v, -self.k * x**2 - depth], axis=-1)

    def uv(self, points):
        """The UV ``(..., 2)`` of points on (a translate along z of) the surface."""
        p = np.asarray(points, float)
        return np.stack([self.arc(p[..., 0]), p[..., 1]], axis=-1)

    def frame(self, points):
        """The local frame at surface points: tangents along u and v and the normal, ``(e_u, e_v, n)`` each
        ``(..., 3)`` (orthonormal, the normal facing +z)."""
        x = np.asarray(points, float)[..., 0]
        s = 2 * self.k * x  # -dz/dx
        norm = np.sqrt(1 + s**2)
        zero, one = np.zeros_like(x), np.ones_like(x)
        e_u = np.stack([one, zero, -s], axis=-1) / norm[..., None]
        e_v = np.stack([zero, one, zero], axis=-1)
        n = np.stack([s, zero, one], axis=-1) / norm[..., None]
        return e_u, e_v, n

    def intersect(self, origin, direction, depth: float = 0.0):
        """The points where rays ``origin + t direction`` (``(..., 3)``, ``t > 0``) first meet the surface translated
        by ``-depth``: the root of ``k d_x² t² + (d_z + 2k o_x d_x) t + (o_z + k o_x² + depth) = 0`` nearest the
        origin, in the form that stays exact as ``k -> 0``."""
        o, d = np.broadcast_arrays(np.asarray(origin, float), np.asarray(direction, float))
        k = self.k
        a = k * d[..., 0] ** 2
        b = d[..., 2] + 2 * k * o[..., 0] * d[..., 0]
        c = o[..., 2] + k * o[..., 0] ** 2 + depth
        disc = b**2 - 4 * a * c
        if np.any(disc < 0):
            raise ValueError("PanelShape.intersect: a ray misses the panel (it passes beside its curve)")
        q = -0.5 * (b + np.copysign(np.sqrt(disc), b))
        t = c / q  # the small root (the other is q / a, far behind the panel)
        return o + t[..., None] * d
