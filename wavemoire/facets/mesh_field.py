"""Angular spectrum and plane field of a whole triangle mesh: the sum of its facets, in bounded memory.

The faces are processed in chunks by ``lax.scan`` (one compiled body, reused), so the peak memory is that of one
chunk of facet spectra on the frequency grid, whatever the number of faces; the chunk size follows a memory budget.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Complex, Float, Inexact

from .. import _checks
from .._grid import coords
from .._numerics import carrier, complex_dtype, expi, propagation_residual
from ..propagation.fresnel import centred_dft2
from .facet import facet_normal, facet_spectrum_core, illumination_direction
from .texture import FourierTexture
from .triangle import _vertices

__all__ = ["mesh_spectrum", "mesh_field", "DEFAULT_MEMORY_BUDGET"]

DEFAULT_MEMORY_BUDGET = 512 * 2**20  # bytes of facet-spectrum work arrays per chunk
_WORK_ARRAYS = 6  # complex grid-sized work arrays per facet (benchmarks/facets.py measured 2.5 to 4.6)


def _chunk_size(n_faces: int, n_freq: int, itemsize: int, budget: int) -> int:
    return int(max(1, min(n_faces, budget // max(1, _WORK_ARRAYS * n_freq * itemsize))))


def mesh_spectrum(
    faces: Float[ArrayLike, "F 3 3"],
    fx: Float[ArrayLike, "ny nx"],
    fy: Float[ArrayLike, "ny nx"],
    wavelength: Float[ArrayLike, ""],
    *,
    amplitude: Inexact[ArrayLike, " F"] = 1.0,
    illumination: Float[ArrayLike, "3"] = (0.0, 0.0, 1.0),
    uv: Float[ArrayLike, "F 3 2"] | None = None,
    texture: FourierTexture | None = None,
    chunk: int | None = None,
    memory_budget: int = DEFAULT_MEMORY_BUDGET,
) -> Complex[Array, "ny nx"]:
    """Global angular spectrum ``Σ_f H_f(u, v)`` (m²) of uniform triangular faces (see :func:`facet_spectrum`).

    Args:
        faces: ``(F, 3, 3)`` vertex positions per face, metres (e.g. from :func:`~wavemoire.face_arrays`).
        fx, fy: frequency grids (cycles/m), same shape.
        wavelength: metres.
        amplitude: complex amplitude per face ``(F,)`` or one for all.
        illumination: unit illumination direction (3,).
        uv, texture: per-face UV coordinates ``(F, 3, 2)`` (m) and a :class:`FourierTexture` over UV: each face
            carries the texture, analytically (shared edges of a continuous texture cancel exactly).
        chunk: faces per scan step; default from ``memory_budget`` (bytes).

    Returns:
        The summed spectrum on the frequency grid, complex with the inputs' precision.
    """
    fn = "mesh_spectrum"
    v = _vertices(fn, faces, 3, name="faces")
    if v.ndim != 3:
        raise ValueError(f"{fn}: faces must have shape (F, 3, 3) (triangles; F faces); got {tuple(v.shape)}")
    n_faces = v.shape[0]
    cd = complex_dtype(v, fx, fy, wavelength, amplitude)
    rd = jnp.finfo(cd).dtype
    v = v.astype(rd)
    v = _checks.require(v, lambda: facet_normal(v)[1] > 0,
                        f"{fn}: faces must not have zero area (drop them with face_arrays(drop_degenerate=True))")
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    if lam.ndim:
        raise ValueError(f"{fn}: wavelength must be a scalar (vmap over wavelengths); got shape {lam.shape}")
    fx, fy = jnp.asarray(fx, rd), jnp.asarray(fy, rd)
    if fx.shape != fy.shape:
        raise ValueError(f"{fn}: fx and fy must have the same shape; got {fx.shape} and {fy.shape}")
    amp = jnp.broadcast_to(jnp.asarray(amplitude, cd), (n_faces,))
    c = illumination_direction(fn, illumination, rd)

    textured = texture is not None
    if textured:
        if uv is None:
            raise ValueError(f"{fn}: a texture needs the faces' uv coordinates (F, 3, 2)")
        s_uv = _vertices(fn, uv, 2, name="uv").astype(rd)
        if s_uv.shape != (n_faces, 3, 2):
            raise ValueError(f"{fn}: uv must have shape ({n_faces}, 3, 2); got {tuple(s_uv.shape)}")
        cm = jnp.asarray(texture.coefficients, cd)
        gm = jnp.asarray(texture.frequencies, rd)
    else:
        s_uv = jnp.zeros((n_faces, 3, 2), rd)
    n_terms = cm.shape[0] if textured else 1
    k = chunk or _chunk_size(n_faces, fx.size * n_terms, jnp.dtype(cd).itemsize, memory_budget)
    if int(k) != k or k < 1:
        raise ValueError(f"{fn}: chunk must be a positive int; got {chunk!r}")
    n_steps = -(-n_faces // k)
    pad = n_steps * k - n_faces
    # Padding faces repeat face 0 with amplitude 0 (a valid triangle contributing nothing).
    v = jnp.concatenate([v, jnp.broadcast_to(v[:1], (pad, 3, 3))]).reshape(n_steps, k, 3, 3)
    amp = jnp.concatenate([amp, jnp.zeros((pad,), cd)]).reshape(n_steps, k)
    s_uv = jnp.concatenate([s_uv, jnp.broadcast_to(s_uv[:1], (pad, 3, 2))]).reshape(n_steps, k, 3, 2)
    nb = fx.ndim
    fxb, fyb = fx[None], fy[None]  # (1, *grid)
    lamb = jnp.broadcast_to(lam, (1,) * (nb + 1))
    cb = c.reshape((1,) * (nb + 1) + (3,))

    def step(total, block):
        vb, ab, sb = block
        vb = vb.reshape((k,) + (1,) * nb + (3, 3))
        ab = ab.reshape((k,) + (1,) * nb)
        if textured:
            sb = sb.reshape((k,) + (1,) * nb + (3, 2))
            h = facet_spectrum_core(vb, cb, fxb, fyb, lamb, ab, sb, gm, cm)
        else:
            h = facet_spectrum_core(vb, cb, fxb, fyb, lamb, ab)
        return total + jnp.sum(h, axis=0), None

    total, _ = jax.lax.scan(step, jnp.zeros(fx.shape, cd), (v, amp, s_uv))
    return total


def mesh_field(
    faces: Float[ArrayLike, "F 3 3"],
    shape: tuple[int, int],
    dx: float | Float[ArrayLike, "2"],
    wavelength: Float[ArrayLike, ""],
    z: Float[ArrayLike, ""],
    *,
    amplitude: Inexact[ArrayLike, " F"] = 1.0,
    illumination: Float[ArrayLike, "3"] = (0.0, 0.0, 1.0),
    uv: Float[ArrayLike, "F 3 2"] | None = None,
    texture: FourierTexture | None = None,
    chunk: int | None = None,
    memory_budget: int = DEFAULT_MEMORY_BUDGET,
) -> Complex[Array, "ny nx"]:
    """Field of a mesh at the plane ``z`` on a centred ``shape`` grid of pitch ``dx`` (m).

    ``U(x, y, z) = ∫∫ H exp(i2π(ux + vy + wz)) du dv`` with ``H`` from :func:`mesh_spectrum` sampled at
    ``Δu = 1/(N dx)``: the result is periodic in the window, so the window must hold the field (grazing light
    wraps around otherwise); ``z`` must lie above the mesh. Only propagating waves are kept. For steep facets the
    Jacobian ``n̂·k / w`` has an integrable ``1/w`` singularity at the evanescent edge, which this uniform-grid sum
    resolves only as ``sqrt(Δu)`` (tests/test_facet.py measured 1.6e-3 at 35° with a 1 mm window; a polar
    ``(w, φ)`` quadrature, ``du dv = w dw dφ``, is exact there).
    """
    fn = "mesh_field"
    ny, nx = _checks.shape2(fn, shape)
    cd = complex_dtype(faces, wavelength, z, amplitude)
    rd = jnp.finfo(cd).dtype
    d = _checks.pitch(fn, dx, rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    z = _checks.finite(fn, "z", z, rd)
    fy = coords(ny, 1 / (ny * d[0]))
    fx = coords(nx, 1 / (nx * d[1]))
    FX, FY = jnp.broadcast_to(fx[None, :], (ny, nx)), jnp.broadcast_to(fy[:, None], (ny, nx))
    H = mesh_spectrum(faces, FX, FY, lam, amplitude=amplitude, illumination=illumination, uv=uv, texture=texture,
                      chunk=chunk, memory_budget=memory_budget)
    phase, ok = propagation_residual(lam**2 * (FX**2 + FY**2), z / lam)
    H = jnp.where(ok, H * expi(phase, cd), 0) * carrier(z / lam, cd)
    area = 1 / (ny * d[0] * nx * d[1])  # Δu Δv
    minus = -jnp.ones((1, 1), rd)
    return centred_dft2(H, minus) * area
