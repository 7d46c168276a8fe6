"""The summed angular spectrum of a surface's facets by one of the three textured-facet methods, with the optional
line-defect filter, in bounded memory (chunks of faces through one ``lax.scan`` body)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..facets.facet import facet_spectrum_core, wave_components
from ..facets.mesh_field import DEFAULT_MEMORY_BUDGET, _chunk_size, sum_over_faces
from ..facets.texture import FourierTexture, SampledTexture, sampled_facet_spectrum
from .line_filter import LineFilter, line_filter_mask

__all__ = ["surface_spectrum", "METHODS"]

METHODS = ("analytic", "nufft", "fft")
_SAMPLED_CHUNK = 4  # faces per scan step for the sampled routes (each rasterises the texture)


def surface_spectrum(
    vertices,
    uv,
    amplitude,
    shared,
    texture: FourierTexture | SampledTexture | None,
    method: str,
    fx,
    fy,
    wavelength,
    illumination,
    line_filter: LineFilter | None,
    chunk: int | None = None,
    **options,
):
    """``Σ_f H_f(fx, fy)`` of the faces ``vertices (F, 3, 3)`` (UVs ``(F, 3, 2)`` or None, amplitudes ``(F,)``,
    shared-edge flags ``(F, 3)``), all validated by the caller; ``fx, fy`` a 2D grid (cycles/m)."""
    cd = amplitude.dtype
    rd = jnp.finfo(cd).dtype
    n_faces = vertices.shape[0]
    grid = fx.shape
    nb = len(grid)
    c = jnp.asarray(illumination, rd)
    filtered = line_filter is not None and bool(shared.any())
    lam = jnp.asarray(wavelength, rd)
    faces = {"vertices": vertices, "amplitude": amplitude, "shared": jnp.asarray(shared, rd)}
    if uv is not None:
        faces["uv"] = uv

    def mask(block, vb):
        if not filtered:
            return 1.0
        qx, qy, qz, _, _ = wave_components(fx[None], fy[None], lam, c.reshape((1,) * (nb + 1) + (3,)))
        return line_filter_mask(line_filter, vb, block["shared"].reshape((-1,) + (1,) * nb + (3,)), (qx, qy, qz))

    if method == "analytic":
        fourier = isinstance(texture, FourierTexture)
        terms = texture.coefficients.shape[0] if fourier else 1
        k = chunk or _chunk_size(n_faces, fx.size * terms, jnp.dtype(cd).itemsize, DEFAULT_MEMORY_BUDGET)
        cb = c.reshape((1,) * (nb + 1) + (3,))
        lamb = jnp.broadcast_to(lam, (1,) * (nb + 1))

        def per_face(block):
            vb = block["vertices"].reshape((-1,) + (1,) * nb + (3, 3))
            ab = block["amplitude"].reshape((-1,) + (1,) * nb)
            if fourier:
                sb = block["uv"].reshape((-1,) + (1,) * nb + (3, 2))
                h = facet_spectrum_core(vb, cb, fx[None], fy[None], lamb, ab, sb,
                                        jnp.asarray(texture.frequencies, rd), jnp.asarray(texture.coefficients, cd))
            else:
                h = facet_spectrum_core(vb, cb, fx[None], fy[None], lamb, ab)
            return h * mask(block, vb)

        return sum_over_faces(per_face, faces, grid, cd, k)

    per_face_texture = texture.values.ndim == 3
    if per_face_texture:
        faces.update(values=texture.values, dx=texture.dx, center=texture.center)

    def one(x):
        t = (x["values"], x["dx"], x["center"]) if per_face_texture else (texture.values, texture.dx,
                                                                             texture.center)
        return sampled_facet_spectrum(x["vertices"], x["uv"], fx, fy, lam, *t, method=method,
                                      amplitude=x["amplitude"], illumination=c, **options)

    def per_face(block):
        # One face after the other (lax.map): jax-finufft's batching rule does not run under this JAX (it refers to
        # batching.not_mapped), and a loop keeps the rasterised texture of one face at a time.
        h = jax.lax.map(one, {k: v for k, v in block.items() if k != "shared"})
        return h * mask(block, block["vertices"].reshape((-1,) + (1,) * nb + (3, 3)))

    return sum_over_faces(per_face, faces, grid, cd, chunk or _SAMPLED_CHUNK)
