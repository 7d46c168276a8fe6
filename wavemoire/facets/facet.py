"""Angular spectrum of a uniform planar triangle in 3D (docs/facets.md, paper Eq. 7-9).

A facet whose field on its own plane is ``a exp(i2π ĉ·r/λ)`` (amplitude ``a``, unit illumination direction ``ĉ``)
has the global angular spectrum

    H(u, v) = a (n̂·k / w) ∫_T exp(-i2π (k - ĉ/λ)·r) dS,     k = (u, v, w),  w = sqrt(1/λ² - u² - v²),

and the field at a plane ``z`` is ``∫∫ H exp(i2π(ux + vy + wz)) du dv``. ``n̂·k / w`` is the Jacobian of the
rotational transformation of the angular spectrum; ``H = 0`` where ``w`` is not real or ``n̂·k <= 0`` (waves that
would leave the facet backwards). The surface integral is the symmetric divided-difference form of
:mod:`~wavemoire.facets.triangle`; the component ``k_z - ĉ_z/λ`` is formed from the residual ``w - 1/λ`` so
that nothing of size ``z/λ`` is subtracted.

Normal rule: ``n̂`` is the unit normal with ``n̂_z > 0``; for a facet exactly edge-on to the hologram plane
(``n̂_z = 0``) the normal with ``n̂_y > 0`` is taken, and if ``n̂_y = 0`` too, ``n̂_x > 0``. Vertex order therefore
never matters.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._grid import to_rank
from .._numerics import complex_dtype, safe_div, safe_sqrt
from .._types import AmplitudeLike, Array, ArrayLike, Float, Inexact, Real, Vector3
from .triangle import exp_divided_difference

__all__ = ["facet_normal", "facet_spectrum", "textured_facet_spectrum", "FacetFrame", "facet_frames", "remap_spectrum"]


def facet_normal(vertices: Real[ArrayLike, "*b 3 3"]) -> tuple[Float[Array, "*b 3"], Float[Array, "*b"]]:
    """Unit normal (module rule: ``n̂_z > 0``, ties broken by ``n̂_y``, then ``n̂_x``) and area (m²) of 3D triangles."""
    return _normal(_checks.as_array(vertices, None))


@jax.jit
def _normal(vertices):
    """:func:`facet_normal` (one compiled program a shape and dtype, not one an operation)."""
    e1 = vertices[..., 1, :] - vertices[..., 0, :]
    e2 = vertices[..., 2, :] - vertices[..., 0, :]
    c = jnp.cross(e1, e2)
    norm = safe_sqrt(jnp.sum(c**2, axis=-1))
    n = c / jnp.where(norm > 0, norm, 1.0)[..., None]
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    flip = (nz < 0) | ((nz == 0) & ((ny < 0) | ((ny == 0) & (nx < 0))))  # tie rule for edge-on facets
    return jnp.where(flip[..., None], -n, n), norm / 2


def illumination_direction(fn: str, illumination, rd, batched: bool = False) -> Float[Array, "*b 3"]:
    """The unit illumination direction ``ĉ``: a finite nonzero 3-vector (``(..., 3)`` if ``batched``), normalised."""
    c = _checks.real(fn, "illumination", illumination, rd, unit="direction")
    if (c.shape[-1:] != (3,)) if batched else (c.shape != (3,)):
        raise ValueError(f"{fn}: illumination must be a 3-vector{' (..., 3)' if batched else ''}; got shape {c.shape}")
    c = _checks.require(c, lambda h=_checks.host(c): (abs(h) < np.inf).all() & ((h**2).sum(axis=-1) > 0).all(),
                        f"{fn}: illumination must be a finite nonzero vector; got {_checks.describe(c)}")
    h = _checks.concrete(c)
    if h is not None:  # normalised on the host: no program compiled
        return _checks.put((h / np.sqrt((h**2).sum(axis=-1, keepdims=True))).astype(h.dtype))
    return c / jnp.sqrt(jnp.sum(c**2, axis=-1, keepdims=True))


def check_frequencies(fn: str, fx, fy, rd):
    """Validated frequency arrays ``fx``, ``fy`` (cycles/m), finite, cast to ``rd``."""
    return (_checks.finite(fn, "fx", fx, rd, unit="cycles/m"), _checks.finite(fn, "fy", fy, rd, unit="cycles/m"))


def wave_components(fx, fy, lam, c):
    """``(qx, qy, qz, w, propagating)``: the components of ``q = k - ĉ/λ`` in cycles/m, with ``k_z - ĉ_z/λ`` from the
    residual ``w - 1/λ = -(u² + v²) λ / (1 + λw)`` (no cancellation), ``w`` (0 where evanescent) and the mask."""
    s = (lam * fx) ** 2 + (lam * fy) ** 2  # squared direction sine
    propagating = s < 1
    root = safe_sqrt(1 - s, propagating)  # λ w
    qz = -s / (lam * (1 + root)) + (1 - c[..., 2]) / lam
    return fx - c[..., 0] / lam, fy - c[..., 1] / lam, qz, root / lam, propagating


def wave_vectors(fx, fy, lam, c):
    """``(q, w, propagating)`` with ``q`` stacked ``(..., 3)`` (see :func:`wave_components`)."""
    qx, qy, qz, w, propagating = wave_components(fx, fy, lam, c)
    return jnp.stack(jnp.broadcast_arrays(qx, qy, qz), axis=-1), w, propagating


def jacobian(n, fx, fy, w, propagating):
    """``(J, ok)``: the rotational-transform Jacobian ``n̂·k / w`` and where it applies (``w`` real, ``n̂·k > 0``)."""
    nk = n[..., 0] * fx + n[..., 1] * fy + n[..., 2] * w
    ok = propagating & (nk > 0)
    return safe_div(nk, jnp.where(ok, w, 0.0)), ok


def facet_spectrum(
    vertices: Real[ArrayLike, "... 3 3"],
    fx: Real[ArrayLike, "..."],
    fy: Real[ArrayLike, "..."],
    wavelength: Real[ArrayLike, "..."],
    *,
    amplitude: AmplitudeLike = 1.0,
    illumination: Real[ArrayLike, "... 3"] | Vector3 = (0.0, 0.0, 1.0),
) -> Inexact[Array, "..."]:
    """Global angular spectrum ``H(u, v)`` (m²) of a uniform planar triangle in 3D.

    Args:
        vertices: ``(..., 3, 3)`` vertex positions ``(x, y, z)`` in metres, any order.
        fx, fy: global spatial frequencies ``u, v`` in cycles/m.
        wavelength: metres.
        amplitude: complex amplitude ``a`` of the facet's field (dimensionless).
        illumination: unit vector ``ĉ`` of the illumination direction (normalised here), batch axes leading.

    The vertex batch shape, ``fx``, ``fy``, ``wavelength`` and ``amplitude`` broadcast together (equal ranks).

    Returns:
        Complex ``H`` of the broadcast shape; zero for evanescent ``(u, v)`` and where ``n̂·k <= 0``.
    """
    fn = "facet_spectrum"
    v = _checks.triangles(fn, vertices, 3, nondegenerate=True)
    cd = complex_dtype(v, fx, fy, wavelength, amplitude)
    rd = jnp.finfo(cd).dtype
    v = v.astype(rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    c = illumination_direction(fn, illumination, rd, batched=True)
    fx, fy = check_frequencies(fn, fx, fy, rd)
    amp = _checks.amplitude(fn, "amplitude", amplitude, cd)
    rank = len(_checks.broadcast(fn, vertices=v.shape[:-2], illumination=c.shape[:-1], fx=fx.shape, fy=fy.shape,
                                 wavelength=lam.shape, amplitude=amp.shape))
    v, c = to_rank(v, rank, 2), to_rank(c, rank, 1)
    fx, fy, lam, amp = (to_rank(a, rank) for a in (fx, fy, lam, amp))
    return facet_spectrum_core(v, c, fx, fy, lam, amp)


@jax.jit
def facet_spectrum_core(v, c, fx, fy, lam, amp, s_uv=None, gm=None, cm=None):
    """:func:`facet_spectrum` on validated same-dtype inputs of equal ranks (no checks; for kernels that loop).

    Per-facet quantities (normal, area, amplitude) are formed on the vertices' own batch shape and only the phases
    and the Jacobian per frequency sample. With ``s_uv`` (..., 3, 2), ``gm`` (M, 2) and ``cm`` (M,) the facet
    carries the Fourier-series texture of :func:`textured_facet_spectrum`.
    """
    cd = amp.dtype
    n, area = facet_normal(v)
    weight = amp * (2 * area)  # per facet
    qx, qy, qz, w, propagating = wave_components(fx, fy, lam, c)
    # Phases relative to the facet's centroid (their differences keep every digit in float32 however far the facet
    # is from the origin); the centroid's own phase q·P_c enters the one shared exponential. Each vertex's phase is
    # its own array (a minor axis of 3 is slow on XLA's CPU backend, above all in the reverse pass).
    centroid = jnp.mean(v, axis=-2)
    rel = v - centroid[..., None, :]  # per facet
    t = [qx * rel[..., i, 0] + qy * rel[..., i, 1] + qz * rel[..., i, 2] for i in range(3)]  # cycles
    tc = qx * centroid[..., 0] + qy * centroid[..., 1] + qz * centroid[..., 2]
    if gm is None:
        integral = exp_divided_difference(*t, cd, tc)
    else:
        s_c = jnp.mean(s_uv, axis=-2)
        shift = jnp.einsum("...id,md->...im", s_uv - s_c[..., None, :], gm)  # (..., 3, M): g_m · (s_i - s_c)
        offset = tc[..., None] - jnp.einsum("...d,md->...m", s_c, gm)
        terms = exp_divided_difference(*(t[i][..., None] - shift[..., i, :] for i in range(3)), cd, offset)
        integral = jnp.einsum("...m,m->...", terms, cm)
    jac, ok = jacobian(n, fx, fy, w, propagating)
    return jnp.where(ok, (weight * jac) * integral, 0)


def textured_facet_spectrum(
    vertices: Real[ArrayLike, "... 3 3"],
    uv: Real[ArrayLike, "... 3 2"],
    fx: Real[ArrayLike, "..."],
    fy: Real[ArrayLike, "..."],
    wavelength: Real[ArrayLike, "..."],
    coefficients: AmplitudeLike,
    frequencies: Real[ArrayLike, "M 2"],
    *,
    amplitude: AmplitudeLike = 1.0,
    illumination: Vector3 = (0.0, 0.0, 1.0),
) -> Inexact[Array, "..."]:
    """Angular spectrum of a facet textured by a Fourier series in UV coordinates (the analytic route).

    The facet's field is ``a t(s(r)) exp(i2π ĉ·r/λ)`` with the texture ``t(s) = Σ_m c_m exp(i2π g_m·s)`` over the
    UV coordinates ``s`` (metres of the unrolled surface), mapped affinely from the vertices' ``uv``. Then

        H = a (n̂·k / w) Σ_m c_m ∫_T exp(-i2π (q·r - g_m·s(r))) dS = a J 2|T| Σ_m c_m exp[a_i^m],

    ``a_i^m = -i2π (q·P_i - g_m·s_i)``: shifted analytic triangle spectra, exact, with no rasterisation, so
    neighbouring facets with a continuous texture cancel their shared edges exactly (no line defect).

    Args:
        vertices: ``(..., 3, 3)`` positions (m); uv: ``(..., 3, 2)`` texture coordinates of the vertices (m).
        fx, fy, wavelength, amplitude, illumination: as for :func:`facet_spectrum`.
        coefficients: ``(M,)`` complex Fourier coefficients ``c_m``; frequencies: ``(M, 2)`` ``g_m`` in cycles/m.
    """
    fn = "textured_facet_spectrum"
    v = _checks.triangles(fn, vertices, 3, nondegenerate=True)
    s_uv = _checks.triangles(fn, uv, 2, name="uv", nondegenerate=True)
    cd = complex_dtype(v, s_uv, fx, fy, wavelength, amplitude, coefficients, frequencies)
    rd = jnp.finfo(cd).dtype
    v, s_uv = v.astype(rd), s_uv.astype(rd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    cm, gm = fourier_terms(fn, coefficients, frequencies, cd)
    c = illumination_direction(fn, illumination, rd)
    fx, fy = check_frequencies(fn, fx, fy, rd)
    amp = _checks.amplitude(fn, "amplitude", amplitude, cd)
    rank = len(_checks.broadcast(fn, vertices=v.shape[:-2], uv=s_uv.shape[:-2], fx=fx.shape, fy=fy.shape,
                                 wavelength=lam.shape, amplitude=amp.shape))
    v, s_uv, c = to_rank(v, rank, 2), to_rank(s_uv, rank, 2), to_rank(c, rank, 1)
    fx, fy, lam, amp = (to_rank(a, rank) for a in (fx, fy, lam, amp))
    return facet_spectrum_core(v, c, fx, fy, lam, amp, s_uv, gm, cm)


def fourier_terms(fn: str, coefficients, frequencies, cd):
    """Validated Fourier-series terms: coefficients ``(M,)`` (complex, finite), frequencies ``(M, 2)`` (cycles/m)."""
    cm = _checks.amplitude(fn, "coefficients", coefficients, cd)
    gm = _checks.finite(fn, "frequencies", frequencies, jnp.finfo(cd).dtype, unit="cycles/m")
    if cm.ndim != 1 or gm.shape != (cm.shape[0], 2):
        raise ValueError(f"{fn}: coefficients must be (M,) and frequencies (M, 2) cycles/m; got {cm.shape} and "
                         f"{gm.shape}")
    return cm, gm


class FacetFrame(NamedTuple):
    """Local frame of facets (paper Eq. 3): origin (centroid, m), in-plane unit axes ``e1``, ``e2``, unit normal
    ``normal`` (``n_z >= 0`` rule above, ``e1 x e2 = normal``), tilt ``theta = arccos(n_z)`` and azimuth
    ``phi = atan2(n_y, n_x)`` (radians). Shapes ``(..., 3)`` and ``(...)``."""

    origin: Float[Array, "... 3"]
    e1: Float[Array, "... 3"]
    e2: Float[Array, "... 3"]
    normal: Float[Array, "... 3"]
    theta: Float[Array, "..."]
    phi: Float[Array, "..."]


def facet_frames(vertices: Real[ArrayLike, "... 3 3"], uv: Real[ArrayLike, "... 3 2"] | None = None) -> FacetFrame:
    """Frames of triangles: ``e1`` along the first edge, or along the UV ``u`` axis when ``uv`` is given."""
    fn = "facet_frames"
    v = _checks.triangles(fn, vertices, 3, nondegenerate=True)
    n, _ = facet_normal(v)
    if uv is None:
        along = v[..., 1, :] - v[..., 0, :]
    else:
        s = _checks.triangles(fn, uv, 2, name="uv", nondegenerate=True).astype(v.dtype)
        e = jnp.stack([v[..., 1, :] - v[..., 0, :], v[..., 2, :] - v[..., 0, :]], axis=-1)  # (..., 3, 2)
        m = jnp.stack([s[..., 1, :] - s[..., 0, :], s[..., 2, :] - s[..., 0, :]], axis=-1)  # (..., 2, 2)
        along = (e @ jnp.linalg.inv(m))[..., 0]  # dr/du
    along = along - jnp.sum(along * n, axis=-1, keepdims=True) * n
    e1 = along / jnp.sqrt(jnp.sum(along**2, axis=-1, keepdims=True))
    e2 = jnp.cross(n, e1)
    theta = jnp.arccos(jnp.clip(n[..., 2], -1.0, 1.0))
    phi = jnp.arctan2(n[..., 1], n[..., 0])
    return FacetFrame(jnp.mean(v, axis=-2), e1, e2, n, theta, phi)


def remap_spectrum(
    local_spectrum: Callable[[Array, Array], ArrayLike],
    frame: FacetFrame,
    fx: Real[ArrayLike, "..."],
    fy: Real[ArrayLike, "..."],
    wavelength: Real[ArrayLike, "..."],
    *,
    illumination: Vector3 = (0.0, 0.0, 1.0),
) -> Inexact[Array, "..."]:
    """Rotational transformation of an angular spectrum: a facet's local spectrum onto global frequencies.

    One frame at a time (vmap over facets).

    ``local_spectrum(û, v̂)`` is the 2D Fourier transform ``Ĝ`` (m², cycles/m arguments) of the facet's field in
    its own frame, ``g(x̂, ŷ)`` with ``r = origin + x̂ e1 + ŷ e2`` (illumination phase removed). Then

        H(u, v) = Ĝ(e1·q, e2·q) exp(-i2π q·origin) (n̂·k / w),   q = k - ĉ/λ,

    zero where ``w`` is not real or ``n̂·k <= 0``. With the paper's angles the Jacobian reads
    ``n̂·k / w = cosθ + sinθ (α cosφ + β sinφ) / γ``, ``(α, β, γ) = λ (u, v, w)``.
    """
    fn = "remap_spectrum"
    cd = complex_dtype(frame.origin, fx, fy, wavelength)
    rd = jnp.finfo(cd).dtype
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    c = illumination_direction(fn, illumination, rd)
    fx, fy = check_frequencies(fn, fx, fy, rd)
    q, w, propagating = wave_vectors(fx, fy, lam, c)
    if frame.origin.shape != (3,):
        raise ValueError(f"{fn}: one frame at a time (vmap over facets); got origin shape {frame.origin.shape}")
    e1, e2, n, r0 = (jnp.asarray(a, rd) for a in (frame.e1, frame.e2, frame.normal, frame.origin))
    g = jnp.asarray(local_spectrum(q @ e1, q @ e2), cd)
    jac, ok = jacobian(n, fx, fy, w, propagating)
    phase = jnp.exp(-2j * jnp.pi * (q @ r0)).astype(cd)
    return jnp.where(ok, g * phase * jac, 0)
