"""The surface route's flat layers: the flat rectangle each is given (as seen, inside the window), and the check that
every curved layer's image fits the window (host-side, at planning)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .. import _checks

__all__ = ["surface_sizes"]


def _projected_extent(vertices, radius_shift, L, view_angle):
    """Largest |x|, |y| (front-plane metres) of the chief-ray projection of vertices placed ``radius_shift`` behind
    the front layer, seen from ``L`` at ``view_angle`` (host-side)."""
    from ..retina.view import view_rotation

    rot = np.asarray(view_rotation(jnp.asarray(view_angle[0]), jnp.asarray(view_angle[1])))
    v = np.asarray(vertices, float) - np.array([0.0, 0.0, radius_shift])
    v = v @ rot.T
    depth = L - v[:, 2]
    if np.any(depth <= 0):
        return None
    return np.max(np.abs(v[:, 1]) * L / depth), np.max(np.abs(v[:, 0]) * L / depth)


def surface_sizes(fn, scene, used, window, radii, L):
    """Flat rectangles for the flat layers of a surface-route scene (98 % of the window as seen, shrunk until their
    image fits when tilted), and a check that every curved layer's image fits in the window."""
    from ..mesh.surfaces import flat_rectangle

    half = np.array(window) / 2
    sizes = []
    for k, layer in enumerate(scene.layers):
        if k not in used:
            sizes.append(None)
            continue
        if layer.surface is not None:
            vertices = _checks.concrete(layer.surface.vertices)
            if vertices is None:
                raise ValueError(f"{fn}: layer {k}: build the surface from concrete values")
            extent = _projected_extent(vertices, radii[k] - L, L, scene.nominal["view_angle"])
            if extent is None or np.any(np.array(extent) > half):
                raise ValueError(f"{fn}: layer {k}: the surface's image (half-widths "
                                 f"{'behind the eye' if extent is None else np.round(extent, 6).tolist()} m on the "
                                 f"front plane) does not fit in the window (half-widths {half.tolist()} m): give a "
                                 f"larger Window")
            sizes.append(None)
            continue
        size = 0.98 * np.array(window) * radii[k] / L
        for _ in range(20):
            mesh = flat_rectangle(size[1], size[0])
            extent = _projected_extent(mesh.vertices, radii[k] - L, L, scene.nominal["view_angle"])
            if extent is not None and np.all(np.array(extent) <= 0.98 * half):
                break
            size = size * 0.98 * np.min(half / np.maximum(np.array(extent), 1e-30)) if extent else size / 2
        sizes.append((float(size[0]), float(size[1])))
    return tuple(sizes)
