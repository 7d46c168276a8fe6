"""A patch of a curved panel seen along its own chief ray: the dense route's view of one region of a panel.

A region of a :func:`~wavemoire.curved_panel` stack (a lattice-route panel scene, :mod:`wavemoire.moire.panel`) is
rendered by the surface route as the eye sees it: the layers' surfaces cut to the region (and the reach of the
eye's point spread and of the gaps' light around it), expressed in the frame of the front layer's tangent plane at
the region's centre ``P``, the eye at the local viewing angle and distance of ``P``. Nothing is paraxial about the
panel as a whole: only the patch, a few degrees wide, is one eye transform. :func:`panel_patch` returns the patch's
scene and the front-layer UV that each sample of its retinal image sees (for comparing with, or stitching into,
the panel's UV images).
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from .. import _checks
from ..eye.sampling import psf_reach
from ..mesh.surfaces import grid_surface
from ..moire.panel import panel_geometry
from .layer import Layer
from .planner import band_limit
from .scene import Scene, Window

__all__ = ["panel_patch"]

PATCH_CELLS = 1e-3
"""Largest mesh cell (m) of a patch's surfaces (the chord of the curve over a cell departs from it by
``k cell² / 8``: 23 nm at the default panel's curvature, 1/20 of a wavelength)."""


EDGE_PERIODS = 16
"""The margin past the eye's reach, in periods of the moiré filter's cutoff (module docstring)."""


def _rotation(theta, phi):
    """numpy's :func:`~wavemoire.retina.view.view_rotation` (local frame -> the eye's)."""
    import jax.numpy as jnp

    from ..retina.view import view_rotation

    return np.asarray(view_rotation(jnp.asarray(theta, float), jnp.asarray(phi, float)))


def panel_patch(scene: Scene, center, size, dx: float, *, method: str = "analytic", band: float | None = None):
    """The surface-route scene of the panel region centred at front-layer UV ``center`` ``(v, u)`` (m) of ``size``
    ``(height, width)`` (m), sampled at ``dx`` (m, on the plane through ``P`` facing the eye); the UV
    ``(ny, nx, 2)`` (``(u, v)``) of the front-layer point each sample of its upright moiré image
    (:func:`~wavemoire.moire_image`) sees; and the slices of the samples within the region (the window holds the
    surfaces' whole image, which the surface route needs: past the region the surfaces end). Module docstring."""
    fn = "panel_patch"
    pp = _checks.scene(fn, scene).plan.panel
    if pp is None:
        raise ValueError(f"{fn}: scene: a lattice-route panel scene (layers on one curved_panel)")
    shape = pp.shape
    def two(name, value, low):  # host-side numbers (no JAX array: float32 sessions too)
        if np.shape(value) != (2,):
            raise ValueError(f"{fn}: {name} must be a pair (v, u) of numbers (m); got {value!r}")
        return np.array([_checks.static_float(fn, name, float(x), low=low) for x in value])

    c = two("center", center, -math.inf)
    s = two("size", size, 1e-9)
    geo = panel_geometry(shape, pp.eye, pp.depths, np.array([c[1], c[0]]))
    L = float(geo.distance)
    theta, phi = (float(x) for x in geo.view_angle)
    p = shape.point(c[1], c[0])
    e_u, e_v, n = shape.frame(p)
    to_local = np.stack([e_u, e_v, n])  # rows: world -> the tangent frame at P
    # The surfaces reach past the window by the eye's point spread and the light's spread across the gaps.
    local = pp.local
    lam = max(local.wavelengths)
    reach = psf_reach(lam, L, local.nominal["pupil_diameter"], local.eye.pupil_edge, 0.0) or 0.0
    depth = pp.depths[-1]
    # ... and past the eye's reach by twice the band a cut pattern spoils in the moiré filter (moire_image:
    # 8 / cutoff): its ringing from the surfaces' ends falls as the distance squared, to ~0.5 % of the default
    # stack's moiré at the region (2 % at 8 / cutoff).
    pad = 2 * reach + depth * math.tan(theta) + EDGE_PERIODS / local.plan.low_frequency + 4 * dx
    half_v, half_u = s[0] / 2 / math.cos(theta) + pad, s[1] / 2 / math.cos(theta) + pad
    uv_lo = np.array([c[1] - half_u, c[0] - half_v])
    uv_hi = np.array([c[1] + half_u, c[0] + half_v])
    if np.any(np.abs(uv_lo) > np.array(pp.uv_size[::-1]) / 2) or np.any(np.abs(uv_hi) > np.array(pp.uv_size[::-1]) / 2):
        raise ValueError(f"{fn}: the region with its margin ({2 * half_v * 1e3:.3g} x {2 * half_u * 1e3:.3g} mm) "
                         f"passes the panel's edge")
    cells_u = int(max(1, math.ceil(2 * half_u / PATCH_CELLS)))
    cells_v = 1  # the panel bends about y only: a cell's chord along v is exact
    layers = []
    for k, layer in enumerate(scene.layers):
        if k not in scene.plan.layers:
            layers.append(Layer(layer.pattern, layer.material, emitter=layer.emitter))
            continue
        d_k = pp.depths[scene.plan.layers.index(k)]

        def xyz(du, dv, d_k=d_k):
            world = shape.point(c[1] + du, c[0] + dv, d_k)
            # In the tangent frame, lifted by the layer's depth: the scene moves layer k back by its gaps.
            return tuple(((world - p) @ to_local.T + np.array([0.0, 0.0, d_k])).T)

        mesh = grid_surface(lambda du, dv: xyz(du, dv), 2 * half_u, 2 * half_v, cells_u, cells_v,
                            uv=lambda du, dv: (shape.arc(shape.x_of(c[1] + du)), c[0] + dv))
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False, visual=mesh.visual)
        layers.append(Layer(layer.pattern, layer.material, emitter=layer.emitter, surface=mesh))
    # The window holds the surfaces' whole image (the surface route's rule); the region asked for is its centre.
    extent = 2 * max(half_u, half_v) + 2 * depth * math.tan(theta) + 8 * dx
    window = Window((extent, extent), float(dx))
    if band is None:  # all the harmonics the pitch carries (the strong beats pair high ones: the ITO's 6th, ...)
        fc = local.nominal["pupil_diameter"] / (2 * min(local.wavelengths) * L)
        band = band_limit(dx, len(scene.plan.layers), fc)
    patch = scene.rebuilt(layers=layers, gaps=np.asarray(scene.gaps), distance=L, view_angle=(theta, phi),
                          window=window, route="surface", method=method, band=band)
    # The UV each upright sample sees: the eye-frame point ((i - ny//2) dx, (j - nx//2) dx) on the plane through P,
    # along the ray from the eye lens centre, on the front layer.
    ny, nx = patch.plan.shape
    yy, xx = np.meshgrid((np.arange(ny) - ny // 2) * dx, (np.arange(nx) - nx // 2) * dx, indexing="ij")
    rot = _rotation(theta, phi)  # tangent frame -> eye frame
    eye_frame = np.stack([xx, yy, np.zeros_like(xx)], axis=-1)
    world = p + (eye_frame @ rot) @ to_local  # eye frame -> tangent frame -> world
    eye = np.asarray(pp.eye)
    hit = shape.intersect(eye, world - eye)
    my, mx = (int(math.ceil(n / 2 - r / (2 * dx))) for n, r in zip((ny, nx), s))
    return patch, shape.uv(hit), (slice(my, ny - my), slice(mx, nx - mx))
