"""A line-defect metric: how much the images of a surface's shared edges stand out from the facets beside them.

Definition (host-side, on a retinal intensity of a surface that should look uniform): for each shared edge, take
``samples`` points along its image (the chief-ray images of its two ends, at fractions ``inset .. 1 - inset`` so the
corners where several edges meet are left out), keep those farther than ``margin`` Airy radii from the image of the
surface's outer boundary (its unshared edges: the boundary's own diffraction rings are not a line defect), and, for
each point, take the two points ``δ`` to either side of the edge's image (``δ = offset`` Airy radii ``1.22 λ d / D``;
``r_A`` = 2 retina samples without a pupil). The edge's defect is

    |mean_t (I_edge - (I_left + I_right)/2)| / mean_t ((I_left + I_right)/2),

the mean along the edge of the intensity on it against the mean of its two sides (a dark or bright line is a
consistent sign along the edge and survives the mean; a smooth variation across the edge cancels in the side mean;
ringing that oscillates along the edge averages out). The metric is the largest defect over the shared edges, 0 for
a surface without any; an edge with no point left is NaN in ``per_edge`` (and a ``ValueError`` when none is left at
all). Intensities are read by bilinear interpolation on the retina grid of
:func:`~wavemoire.retina_field`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax.scipy.ndimage import map_coordinates

from .. import _checks
from .._types import Param, PitchLike, PointLike, Real, ArrayLike
from ..eye.model import Eye
from .field import image_positions
from .surface import Surface

__all__ = ["line_defect"]


def line_defect(
    intensity: Real[ArrayLike, "ny nx"],
    surface: Surface,
    eye: Eye,
    wavelength: Param,
    distance: Param,
    dx_retina: PitchLike,
    *,
    view_angle: PointLike = (0.0, 0.0),
    offset: float = 2.0,
    margin: float = 8.0,
    samples: int = 33,
    inset: float = 0.15,
    per_edge: bool = False,
    reference: Real[ArrayLike, "ny nx"] | None = None,
) -> float | tuple[float, np.ndarray]:
    """The line-defect metric of a retinal intensity (module docstring); with ``per_edge`` also each edge's value."""
    fn = "line_defect"
    img = _checks.concrete(intensity)
    if img is None or img.ndim != 2:
        raise ValueError(f"{fn}: intensity must be a concrete (ny, nx) array (host-side metric)")
    if not isinstance(surface, Surface):
        raise ValueError(f"{fn}: surface must be a wavemoire.Surface; got {type(surface).__name__}")
    if not isinstance(eye, Eye):
        raise ValueError(f"{fn}: eye must be a wavemoire.Eye; got {type(eye).__name__}")
    samples = _checks.positive_int(fn, "samples", samples, lo=2)
    if not 0 <= inset < 0.5:
        raise ValueError(f"{fn}: inset must lie in [0, 0.5); got {inset!r}")
    for name, value in (("offset", offset), ("margin", margin)):
        if not (isinstance(value, int | float) and value >= 0 and (value > 0 or name == "margin")):
            raise ValueError(f"{fn}: {name} must be a number {'>=' if name == 'margin' else '>'} 0 (Airy radii); "
                             f"got {value!r}")
    dr = np.asarray(_checks.concrete(_checks.pitch(fn, dx_retina, np.float64, name="dx_retina")), float)
    lam = float(_checks.positive(fn, "wavelength", wavelength, np.float64))
    L = float(_checks.positive(fn, "distance", distance, np.float64))
    d = float(np.asarray(eye.eye_length))
    pupil = None if eye.pupil_diameter is None else float(np.max(np.asarray(eye.pupil_diameter)))
    airy = 1.22 * lam * d / pupil if pupil is not None else 2 * float(np.max(dr))
    delta = offset * airy

    faces, shared = surface.topology.faces, surface.topology.shared
    seen, edges = set(), []
    for f, k in zip(*np.nonzero(shared)):
        a, b = int(faces[f, k]), int(faces[f, (k + 1) % 3])
        if (min(a, b), max(a, b)) not in seen:
            seen.add((min(a, b), max(a, b)))
            edges.append((a, b))
    if not edges:
        return (0.0, np.zeros(0)) if per_edge else 0.0
    vertices = np.asarray(_checks.concrete(surface.vertices), float)
    pos, _ = image_positions(jnp.asarray(vertices[np.array(edges)]), eye, L, view_angle)  # (E, 2, 2) (y, x)
    pos = np.asarray(pos)
    t = np.linspace(inset, 1 - inset, samples)
    along = pos[:, :1] + t[None, :, None] * (pos[:, 1:] - pos[:, :1])  # (E, S, 2)
    direction = pos[:, 1] - pos[:, 0]
    normal = np.stack([direction[:, 1], -direction[:, 0]], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    ny, nx = img.shape

    def read(p):  # (…, 2) (y, x) metres -> bilinear intensity
        idx = p / dr + np.array([ny // 2, nx // 2])
        flat = idx.reshape(-1, 2).T
        return np.asarray(map_coordinates(jnp.asarray(img), [flat[0], flat[1]], order=1, mode="constant")).reshape(
            p.shape[:-1])

    # The outer boundary's image: every unshared face edge.
    outer = np.array([(int(faces[f, k]), int(faces[f, (k + 1) % 3])) for f, k in zip(*np.nonzero(~shared))])
    bpos = np.asarray(image_positions(jnp.asarray(vertices[outer]), eye, L, view_angle)[0])  # (B, 2, 2)
    a, ab = bpos[:, 0], bpos[:, 1] - bpos[:, 0]
    rel = along[:, :, None, :] - a[None, None]
    s = np.clip(np.sum(rel * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0, 1)
    gap = np.min(np.linalg.norm(rel - s[..., None] * ab, axis=-1), axis=-1)  # (E, S)
    keep = gap > margin * airy + delta

    on = read(along)
    sides = 0.5 * (read(along + delta * normal[:, None]) + read(along - delta * normal[:, None]))
    if reference is not None:
        ref = _checks.concrete(reference)
        if ref is None or ref.shape != img.shape:
            raise ValueError(f"{fn}: reference must be a concrete intensity of the same shape {img.shape}")
        base = np.asarray(map_coordinates(jnp.asarray(ref), [a_.ravel() for a_ in
                                                             (along[..., 0] / dr[0] + ny // 2,
                                                              along[..., 1] / dr[1] + nx // 2)],
                                          order=1, mode="constant")).reshape(on.shape)
    value = np.full(len(edges), np.nan)
    for e in range(len(edges)):
        k = keep[e]
        if k.any():
            if reference is None:
                value[e] = abs(np.mean(on[e, k] - sides[e, k])) / np.mean(sides[e, k])
            else:
                value[e] = np.sqrt(np.mean((on[e, k] - base[e, k]) ** 2)) / np.mean(base[e, k])
    if np.all(np.isnan(value)):
        raise ValueError(f"{fn}: no point of any shared edge's image lies {margin:g} Airy radii (+ the offset) from the "
                         f"image of the surface's outer boundary; lower margin (or use a larger surface)")
    worst = float(np.nanmax(value))
    return (worst, value) if per_edge else worst
