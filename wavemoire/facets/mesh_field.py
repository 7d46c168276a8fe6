"""Angular spectrum and plane field of a whole triangle mesh: the sum of its facets, in bounded memory.

The faces are processed in chunks by ``lax.scan`` (one compiled body, reused), so the peak memory is that of one
chunk of facet spectra on the frequency grid, whatever the number of faces; the chunk size follows a memory budget.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _memory
from .._grid import coords
from .._numerics import carrier_factor, complex_dtype, expi, propagation_residual
from .._types import AmplitudeLike, Array, Complex, PitchLike, Real, ArrayLike, Scalar, Shape2, Vector3
from .._fft import centred_dft2
from .facet import check_frequencies, facet_spectrum_core, fourier_terms, illumination_direction
from .texture import FourierTexture

__all__ = ["mesh_spectrum", "mesh_field", "sum_over_faces", "DEFAULT_MEMORY_BUDGET"]


def _amplitude(fn, amplitude, cd, n):
    """Per-face complex amplitudes ``(n,)`` from one value for all or one per face."""
    a = _checks.amplitude(fn, "amplitude", amplitude, cd)
    if a.shape not in ((), (n,)):
        raise ValueError(f"{fn}: amplitude must be a scalar or one per face ({n},); got shape {a.shape}")
    return jnp.broadcast_to(a, (n,))

DEFAULT_MEMORY_BUDGET = 512 * 2**20  # bytes of facet-spectrum work arrays per chunk


def _chunk_size(n_faces: int, n_freq: int, itemsize: int, budget: int) -> int:
    return int(max(1, min(n_faces, budget // max(1, _memory.FACET_WORK_ARRAYS * n_freq * itemsize))))


def _check_chunking(fn, chunk, memory_budget):
    _checks.positive_int(fn, "chunk", chunk, allow_none=True)
    _checks.positive_int(fn, "memory_budget", memory_budget)


def mesh_spectrum(
    faces: Real[ArrayLike, "F 3 3"],
    fx: Real[ArrayLike, "*grid"],
    fy: Real[ArrayLike, "*grid"],
    wavelength: Scalar,
    *,
    amplitude: AmplitudeLike = 1.0,
    illumination: Vector3 = (0.0, 0.0, 1.0),
    uv: Real[ArrayLike, "F 3 2"] | None = None,
    texture: FourierTexture | None = None,
    chunk: int | None = None,
    memory_budget: int = DEFAULT_MEMORY_BUDGET,
) -> Complex[Array, "*grid"]:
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
    _check_chunking(fn, chunk, memory_budget)
    v = _checks.triangles(fn, faces, 3, name="faces")
    if v.ndim != 3:
        raise ValueError(f"{fn}: faces must have shape (F, 3, 3) (triangles; F faces); got {tuple(v.shape)}")
    n_faces = v.shape[0]
    cd = complex_dtype(v, fx, fy, wavelength, amplitude)
    rd = jnp.finfo(cd).dtype
    v = _checks.triangles(fn, v.astype(rd), 3, name="faces", nondegenerate=True)
    lam = _checks.positive(fn, "wavelength", _checks.scalar(fn, "wavelength", wavelength, " (vmap over wavelengths)"),
                           rd)
    fx, fy = check_frequencies(fn, fx, fy, rd)
    if fx.shape != fy.shape:
        raise ValueError(f"{fn}: fx and fy must have the same shape; got {fx.shape} and {fy.shape}")
    amp = _amplitude(fn, amplitude, cd, n_faces)
    c = illumination_direction(fn, illumination, rd)

    textured = texture is not None
    if textured:
        if uv is None:
            raise ValueError(f"{fn}: a texture needs the faces' uv coordinates (F, 3, 2)")
        if np.shape(uv) != (n_faces, 3, 2):
            raise ValueError(f"{fn}: uv must have shape ({n_faces}, 3, 2); got {tuple(np.shape(uv))}")
        s_uv = _checks.triangles(fn, uv, 2, name="uv", nondegenerate=True).astype(rd)
        if not isinstance(texture, FourierTexture):
            raise ValueError(f"{fn}: texture must be a FourierTexture (the analytic route); got "
                             f"{type(texture).__name__}")
        cm, gm = fourier_terms(fn, texture.coefficients, texture.frequencies, cd)
    else:
        s_uv = _checks.put(np.zeros((n_faces, 3, 2), rd))
    n_terms = cm.shape[0] if textured else 1
    itemsize = jnp.dtype(cd).itemsize
    k = chunk or _chunk_size(n_faces, fx.size * n_terms, itemsize, memory_budget)
    _memory.require_memory(fn, _memory.facet_bytes(fx.size, n_terms, min(k, n_faces), itemsize),
                           f"{n_faces} faces x {n_terms} texture terms on a {fx.shape} frequency grid "
                           f"(chunk {min(k, n_faces)})")
    terms = (gm, cm) if textured else None
    return _summed(v, amp, s_uv, c, fx, fy, lam, terms, chunk=int(k), dtype=jnp.dtype(cd))


@partial(jax.jit, static_argnames=("chunk", "dtype"))
def _summed(v, amp, s_uv, c, fx, fy, lam, terms, *, chunk, dtype):
    """:func:`mesh_spectrum` of validated faces (``terms``: a texture's ``(gm, cm)`` or ``None``), one compiled
    program for its shapes."""
    textured = terms is not None
    nb = fx.ndim
    fxb, fyb = fx[None], fy[None]  # (1, *grid)
    lamb = jnp.broadcast_to(lam, (1,) * (nb + 1))
    cb = c.reshape((1,) * (nb + 1) + (3,))

    def per_face(block):
        vb = block["vertices"].reshape((-1,) + (1,) * nb + (3, 3))
        ab = block["amplitude"].reshape((-1,) + (1,) * nb)
        if textured:
            sb = block["uv"].reshape((-1,) + (1,) * nb + (3, 2))
            return facet_spectrum_core(vb, cb, fxb, fyb, lamb, ab, sb, *terms)
        return facet_spectrum_core(vb, cb, fxb, fyb, lamb, ab)

    return sum_over_faces(per_face, {"vertices": v, "amplitude": amp, "uv": s_uv}, fx.shape, dtype, chunk)


def sum_over_faces(per_face, faces: dict, shape: tuple[int, ...], dtype, chunk: int):
    """``Σ_f per_face(faces[f])`` over faces in chunks of ``chunk`` (one ``lax.scan`` body, reused).

    ``faces`` maps names to per-face arrays ``(F, ...)`` and must hold an ``"amplitude"``; ``per_face`` takes the
    same dict with ``(chunk, ...)`` arrays and returns ``(chunk, *shape)`` spectra. The last chunk is padded by
    repeating face 0 with amplitude 0 (a valid face contributing nothing), so the peak memory is that of one chunk,
    also under reverse-mode differentiation (the scan body is checkpointed).
    """
    n_faces = faces["amplitude"].shape[0]
    k = int(min(chunk, n_faces))
    n_steps = -(-n_faces // k)
    pad = n_steps * k - n_faces

    def padded(name, a):
        fill = jnp.zeros_like(a[:1]) if name == "amplitude" else a[:1]
        a = jnp.concatenate([a, jnp.broadcast_to(fill, (pad,) + a.shape[1:])]) if pad else a
        return a.reshape((n_steps, k) + a.shape[1:])

    blocks = {name: padded(name, a) for name, a in faces.items()}

    # Rematerialised under differentiation: the reverse pass keeps only each step's running total and recomputes a
    # chunk's work arrays, so a gradient's memory is that of one chunk too (not one per chunk).
    @partial(jax.checkpoint, prevent_cse=False)
    def step(total, block):
        return total + jnp.sum(per_face(block), axis=0), None

    total, _ = jax.lax.scan(step, jnp.zeros(shape, dtype), blocks)
    return total


def mesh_field(
    faces: Real[ArrayLike, "F 3 3"],
    shape: Shape2,
    dx: PitchLike,
    wavelength: Scalar,
    z: Scalar,
    *,
    amplitude: AmplitudeLike = 1.0,
    illumination: Vector3 = (0.0, 0.0, 1.0),
    uv: Real[ArrayLike, "F 3 2"] | None = None,
    texture: FourierTexture | None = None,
    chunk: int | None = None,
    memory_budget: int = DEFAULT_MEMORY_BUDGET,
    carrier: bool = False,
) -> Complex[Array, "ny nx"]:
    """Field of a mesh at the plane ``z`` on a centred ``shape`` grid of pitch ``dx`` (m).

    ``U(x, y, z) = ∫∫ H exp(i2π(ux + vy + wz)) du dv`` with ``H`` from :func:`mesh_spectrum` sampled at
    ``Δu = 1/(N dx)``: the result is periodic in the window, so the window must hold the field (grazing light
    wraps around otherwise); ``z`` must lie above the mesh. Only propagating waves are kept. For steep facets the
    Jacobian ``n̂·k / w`` has an integrable ``1/w`` singularity at the evanescent edge, which this uniform-grid sum
    resolves only as ``sqrt(Δu)`` (tests/test_facet.py measured 1.6e-3 at 35° with a 1 mm window; a polar
    ``(w, φ)`` quadrature, ``du dv = w dw dφ``, is exact there). The carrier ``exp(i2π z/λ)`` is left out unless
    ``carrier=True`` (a global phase; see :func:`~wavemoire.asm`). Other arguments as for :func:`mesh_spectrum`.
    """
    fn = "mesh_field"
    ny, nx = _checks.shape2(fn, shape)
    _check_chunking(fn, chunk, memory_budget)
    v = _checks.triangles(fn, faces, 3, name="faces")
    cd = complex_dtype(v, wavelength, z, amplitude)
    rd = jnp.finfo(cd).dtype
    d = _checks.pitch(fn, dx, rd)
    lam = _checks.positive(fn, "wavelength", _checks.scalar(fn, "wavelength", wavelength, " (vmap over wavelengths)"),
                           rd)
    z = _checks.finite(fn, "z", _checks.scalar(fn, "z", z, " (vmap over distances)"), rd)
    v = v.astype(rd)
    top = _checks.host(v)[..., 2].max()
    z = _checks.require(z, lambda h=_checks.host(z): h > top, f"{fn}: z must lie above the mesh (z > max vertex z = "
                        f"{_checks.describe(top)} m); got {_checks.describe(z)}")
    # The frequency grids, the spectrum and its transform: 2 real + 3 complex grids besides mesh_spectrum's chunk.
    _memory.require_memory(fn, _memory.grid_bytes((ny, nx), 1, jnp.dtype(cd).itemsize, 4),
                           f"a {ny}x{nx} field")
    FX, FY = _frequency_grid(d, (ny, nx))
    H = mesh_spectrum(v, FX, FY, lam, amplitude=amplitude, illumination=illumination, uv=uv, texture=texture,
                      chunk=chunk, memory_budget=memory_budget)
    return _propagated(H, FX, FY, lam, z, d, carrier=carrier, cd=jnp.dtype(cd))


@partial(jax.jit, static_argnames="shape")
def _frequency_grid(d, shape):
    """:func:`mesh_field`'s centred frequency grids ``(FX, FY)`` (cycles/m) of a ``shape`` grid of pitch ``d``."""
    ny, nx = shape
    fy = coords(ny, 1 / (ny * d[0]))
    fx = coords(nx, 1 / (nx * d[1]))
    return jnp.broadcast_to(fx[None, :], (ny, nx)), jnp.broadcast_to(fy[:, None], (ny, nx))


@partial(jax.jit, static_argnames=("carrier", "cd"))
def _propagated(H, FX, FY, lam, z, d, *, carrier, cd):
    """:func:`mesh_field`'s spectrum ``H`` propagated by ``z`` and transformed to the plane (one program)."""
    ny, nx = H.shape
    phase, ok = propagation_residual(lam**2 * (FX**2 + FY**2), z / lam)
    H = jnp.where(ok, H * expi(phase, cd), 0)
    if carrier:
        H = H * carrier_factor(z / lam, cd)
    area = 1 / (ny * d[0] * nx * d[1])  # Δu Δv
    return centred_dft2(H, -1) * area
