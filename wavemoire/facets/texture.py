"""Facets textured by a sampled texture: the FFT route (paper's "conventional") and the NUFFT route.

The texture ``T`` is sampled on a centred UV grid (pitch ``(Δv, Δu)`` m, centre ``s_c``) and rasterised onto the
facet's UV triangle (``χ`` = fraction of ``supersample²`` sub-points of each texel inside the triangle). With the
affine map ``r(s) = P_0 + A (s - s_0)`` from UV to 3D (``A`` the 3x2 Jacobian fixed by the vertices and their UVs)

    H(u, v) = a (n̂·k / w) sqrt(det AᵀA) exp(-i2π q·r(s_c)) Δu Δv Σ_jk T_jk χ_jk exp(-i2π f·(s_jk - s_c)),

with ``q = k - ĉ/λ`` and the UV frequency ``f = Aᵀ q`` (the rotational transformation of the angular spectrum).
The sum is the DTFT of the rasterised texture at ``f``:

* ``"nufft"``: evaluated exactly at each ``f`` by a type-2 NUFFT (jax-finufft) to tolerance ``eps``;
* ``"fft"``: an FFT of the texture zero-padded ``pad`` times, interpolated at ``f`` (``order`` 0, 1 or 3: nearest,
  linear or Keys' cubic convolution), the
  paper's conventional route, whose interpolation error is what the benchmark measures.

Rasterisation is piecewise constant in the vertices, so gradients flow through the texture values and the
spectrum's geometry (``A``, ``q``, the Jacobian) but not through the coverage ``χ``. For an exact, rasterisation-free
spectrum use the Fourier-series route, :func:`~wavemoire.textured_facet_spectrum`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.ndimage import map_coordinates

from .. import _checks
from .._grid import coords
from .._numerics import complex_dtype
from .._types import AmplitudeLike, Array, ArrayLike, Complex, Float, Inexact, Num, PitchLike, PointLike, Real, \
    Scalar, Shape2, Vector3
from .facet import (check_frequencies, facet_normal, illumination_direction, jacobian, textured_facet_spectrum,
                    wave_vectors)

__all__ = ["sampled_facet_spectrum", "textured_facet", "FourierTexture", "SampledTexture", "METHODS",
           "TEXTURE_METHODS"]

METHODS = ("nufft", "fft")


def _uv_map(v, s):
    """Jacobian ``A`` (3x2, m per m) of the affine map UV -> 3D of one facet, and its area factor sqrt(det AᵀA)."""
    e = jnp.stack([v[1] - v[0], v[2] - v[0]], axis=-1)  # (3, 2)
    m = jnp.stack([s[1] - s[0], s[2] - s[0]], axis=-1)  # (2, 2)
    a = e @ jnp.linalg.inv(m)
    return a, jnp.sqrt(jnp.linalg.det(a.T @ a))


def _coverage(s, shape, pitch, center, supersample):
    """Fraction of each texel inside the UV triangle ``s`` (3, 2), by ``supersample²`` point tests per texel."""
    ny, nx = shape
    k = supersample
    sub = (jnp.arange(k) + 0.5) / k - 0.5
    ys = (coords(ny, pitch[0])[:, None] + sub[None, :] * pitch[0]).reshape(-1) + center[0]
    xs = (coords(nx, pitch[1])[:, None] + sub[None, :] * pitch[1]).reshape(-1) + center[1]
    py, px = ys[:, None], xs[None, :]

    def side(a, b):  # sign of the cross product (b - a) x (p - a)
        return (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])

    # UV points are (u, v) = (x, y): vertex i is s[i] = (u_i, v_i).
    d1, d2, d3 = side(s[0], s[1]), side(s[1], s[2]), side(s[2], s[0])
    inside = ((d1 >= 0) & (d2 >= 0) & (d3 >= 0)) | ((d1 <= 0) & (d2 <= 0) & (d3 <= 0))
    return inside.reshape(ny, k, nx, k).mean(axis=(1, 3))


@_checks.renamed("sampled_facet_spectrum", texture_pitch="texture_dx")
def sampled_facet_spectrum(
    vertices: Real[ArrayLike, "3 3"],
    uv: Real[ArrayLike, "3 2"],
    fx: Real[ArrayLike, "..."],
    fy: Real[ArrayLike, "..."],
    wavelength: Scalar,
    texture: Num[ArrayLike, "ty tx"],
    texture_dx: PitchLike,
    texture_center: PointLike = (0.0, 0.0),
    *,
    method: str = "nufft",
    eps: float | int = 1e-9,
    pad: int = 2,
    order: int = 1,
    supersample: int = 4,
    nufft_opts=None,
    amplitude: AmplitudeLike = 1.0,
    illumination: Vector3 = (0.0, 0.0, 1.0),
) -> Complex[Array, "..."]:
    """Angular spectrum (m²) of one facet carrying a sampled texture (module docstring for the formula).

    Args:
        vertices: ``(3, 3)`` positions (m); uv: ``(3, 2)`` their texture coordinates ``(u, v)`` (m).
        fx, fy: global frequencies (cycles/m), same shape.
        wavelength: metres.
        texture: ``(ty, tx)`` complex samples, row index along v, column along u.
        texture_dx: the sample pitch ``(Δv, Δu)`` or a scalar (m); texture_center: ``(v_c, u_c)`` of sample ``(ty//2, tx//2)`` (m).
        method: ``"nufft"`` or ``"fft"`` (static).
        eps: NUFFT tolerance. pad, order: FFT zero-padding factor and interpolation order (0 nearest, 1 linear,
            3 Keys' cubic convolution, a = -1/2).
        supersample: rasterisation sub-points per texel side. A sub-point exactly on an edge counts as inside
            (ties can round differently under jit; avoid texture grids that put sub-points on the facet's edges).
        nufft_opts: ``jax_finufft.options.Opts`` passed to the NUFFT (e.g. thread count under load).
        amplitude, illumination: as for :func:`facet_spectrum`.
    """
    fn = "sampled_facet_spectrum"
    _checks.method(fn, "method", method, METHODS)
    v = _checks.triangles(fn, vertices, 3, nondegenerate=True)
    s_uv = _checks.triangles(fn, uv, 2, name="uv", nondegenerate=True)
    if v.shape != (3, 3) or s_uv.shape != (3, 2):
        raise ValueError(f"{fn}: one facet at a time: vertices (3, 3) and uv (3, 2); got {v.shape}, {s_uv.shape} "
                         f"(vmap over facets)")
    t = _checks.field(fn, texture, name="texture")
    if t.ndim != 2 or min(t.shape) < 2:
        raise ValueError(f"{fn}: texture must be a 2D array (ty, tx) with at least 2 samples per axis; got {t.shape}")
    cd = complex_dtype(v, s_uv, fx, fy, wavelength, t, amplitude)
    rd = jnp.finfo(cd).dtype
    v, s_uv, t = v.astype(rd), s_uv.astype(rd), t.astype(cd)
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    d = _checks.pitch(fn, texture_dx, rd, name="texture_dx")
    sc = _checks.pair(fn, "texture_center", texture_center, rd)
    pad = _checks.positive_int(fn, "pad", pad)
    supersample = _checks.positive_int(fn, "supersample", supersample)
    if isinstance(order, bool) or order not in (0, 1, 3):
        raise ValueError(f"{fn}: order must be 0, 1 or 3 (nearest, linear or cubic interpolation); got {order!r}")
    if not (isinstance(eps, float | int) and 1e-15 <= eps < 1):
        raise ValueError(f"{fn}: eps (the NUFFT tolerance) must be a number in [1e-15, 1); got {eps!r}")
    c = illumination_direction(fn, illumination, rd)
    fx, fy = check_frequencies(fn, fx, fy, rd)
    amp = _checks.scalar(fn, "amplitude", _checks.amplitude(fn, "amplitude", amplitude, cd))

    n, _ = facet_normal(v)
    a_map, scale = _uv_map(v, s_uv)
    q, w, propagating = wave_vectors(fx, fy, lam, c)
    f_uv = q @ a_map  # (..., 2): (f_u, f_v), cycles/m
    # 3D point of the texture grid's centre sample; the phase q·r there carries the facet's position.
    uv_c = jnp.stack([sc[1], sc[0]])
    r_c = v[0] + a_map @ (uv_c - s_uv[0])
    phase = jnp.exp(-2j * jnp.pi * (q @ r_c)).astype(cd)

    g = t * _coverage(s_uv, t.shape, d, sc, int(supersample)).astype(rd)
    if method == "nufft":
        from jax_finufft import nufft2

        ang_v = jnp.mod(2 * jnp.pi * f_uv[..., 1] * d[0] + jnp.pi, 2 * jnp.pi) - jnp.pi
        ang_u = jnp.mod(2 * jnp.pi * f_uv[..., 0] * d[1] + jnp.pi, 2 * jnp.pi) - jnp.pi
        # jax-finufft's own derivative rules broadcast with implicit rank promotion; allow it inside its call only.
        with jax.numpy_rank_promotion("allow"):
            flat = nufft2(g, ang_v.reshape(-1), ang_u.reshape(-1), eps=eps, opts=nufft_opts)
        dtft = flat.reshape(fx.shape)
    else:
        ty, tx = t.shape
        my, mx = int(pad) * ty, int(pad) * tx
        # DFT of the centred samples zero-padded to (my, mx), the centre sample moved to index 0: bin k is the
        # DTFT at f = k / (m d) (FFT order, periodic), interpolated at the facet's UV frequencies.
        g_shift = jnp.roll(jnp.pad(g, ((0, my - ty), (0, mx - tx))), (-(ty // 2), -(tx // 2)), axis=(0, 1))
        spec = jnp.fft.fft2(g_shift)
        iy = f_uv[..., 1] * d[0] * my
        ix = f_uv[..., 0] * d[1] * mx
        if order == 3:
            dtft = cubic_wrap(spec, iy, ix).astype(cd)
        else:
            re = map_coordinates(spec.real, [iy, ix], order=order, mode="wrap")
            im = map_coordinates(spec.imag, [iy, ix], order=order, mode="wrap")
            dtft = (re + 1j * im).astype(cd)
    jac, ok = jacobian(n, fx, fy, w, propagating)
    return jnp.where(ok, amp * jac * scale * d[0] * d[1] * phase * dtft, 0)


def _keys(t):
    """Keys' cubic convolution weights (a = -1/2) of the four samples at offsets -1, 0, 1, 2 from ``floor(x)``."""
    return ((-0.5 * t + 1.0) * t - 0.5) * t, (1.5 * t - 2.5) * t * t + 1.0, ((-1.5 * t + 2.0) * t + 0.5) * t, \
        (0.5 * t - 0.5) * t * t


def cubic_wrap(grid, iy, ix):
    """``grid (my, mx)`` interpolated at fractional indices ``(iy, ix)`` by separable cubic convolution, periodic."""
    my, mx = grid.shape
    y0, x0 = jnp.floor(iy), jnp.floor(ix)
    wy, wx = _keys(iy - y0), _keys(ix - x0)
    y0, x0 = y0.astype(jnp.int32), x0.astype(jnp.int32)
    out = 0
    for a in range(4):
        rows = jnp.mod(y0 + a - 1, my)
        for b in range(4):
            out = out + (wy[a] * wx[b]) * grid[rows, jnp.mod(x0 + b - 1, mx)]
    return out


class FourierTexture(NamedTuple):
    """A texture ``t(s) = Σ_m c_m exp(i2π g_m·s)`` over UV metres ``s = (u, v)``: coefficients ``(M,)`` complex,
    frequencies ``(M, 2)`` in cycles/m (``(g_u, g_v)``)."""

    coefficients: Inexact[Array, " M"]
    frequencies: Float[Array, "M 2"]

    def __call__(self, s: Real[ArrayLike, "... 2"]) -> Complex[Array, "..."]:
        """Texture values at UV points ``(..., 2)`` (m)."""
        s = jnp.asarray(s)
        return jnp.exp(2j * jnp.pi * (s @ jnp.asarray(self.frequencies).T)) @ jnp.asarray(self.coefficients)

    @_checks.renamed("FourierTexture.sample", pitch="dx")
    def sample(self, shape: Shape2, dx: PitchLike, center: PointLike = (0.0, 0.0)) -> SampledTexture:
        """Point samples on a centred UV grid: row index along v, column along u (see :class:`SampledTexture`)."""
        ty, tx = _checks.shape2("FourierTexture.sample", shape)
        d = jnp.broadcast_to(jnp.asarray(dx, float), (2,))
        cv, cu = center
        v = coords(ty, d[0]) + cv
        u = coords(tx, d[1]) + cu
        grid = jnp.stack(jnp.broadcast_arrays(u[None, :], v[:, None]), axis=-1)
        return SampledTexture(self(grid), d, jnp.asarray([cv, cu], float))


class SampledTexture(NamedTuple):
    """Texture samples ``(ty, tx)`` (row along v, column along u), sample pitch ``dx = (Δv, Δu)`` m, and the UV position
    ``(v_c, u_c)`` m of sample ``(ty//2, tx//2)``."""

    values: Inexact[Array, "ty tx"]
    dx: Float[Array, "2"]
    center: Float[Array, "2"]


TEXTURE_METHODS = ("analytic",) + METHODS


def textured_facet(
    vertices: Real[ArrayLike, "3 3"],
    uv: Real[ArrayLike, "3 2"],
    fx: Real[ArrayLike, "..."],
    fy: Real[ArrayLike, "..."],
    wavelength: Scalar,
    texture: FourierTexture | SampledTexture,
    *,
    method: str = "analytic",
    texels: int = 256,
    **options,
) -> Complex[Array, "..."]:
    """One interface to the three textured-facet routes, chosen by the static ``method``.

    * ``"analytic"``: ``texture`` a :class:`FourierTexture`; exact (:func:`textured_facet_spectrum`).
    * ``"nufft"`` / ``"fft"``: a :class:`SampledTexture`, or a :class:`FourierTexture` sampled here on
      ``texels x texels`` points over the facet's UV bounding box (concrete ``uv`` needed);
      :func:`sampled_facet_spectrum` with ``options`` (``eps``, ``pad``, ``order``, ``supersample``, ...).
    """
    fn = "textured_facet"
    _checks.method(fn, "method", method, TEXTURE_METHODS)
    if method == "analytic":
        if not isinstance(texture, FourierTexture):
            raise ValueError(f"{fn}: method 'analytic' needs a FourierTexture; got {type(texture).__name__}")
        return textured_facet_spectrum(vertices, uv, fx, fy, wavelength, texture.coefficients,
                                       texture.frequencies, **options)
    if isinstance(texture, FourierTexture):
        s = _checks.concrete(uv)
        if s is None:
            raise ValueError(f"{fn}: sampling a FourierTexture needs concrete uv; pass a SampledTexture when tracing")
        lo, hi = s.min(axis=0), s.max(axis=0)  # (u, v)
        pitch = (hi - lo) / (texels - 1)
        texture = texture.sample((texels, texels), (pitch[1], pitch[0]), ((lo[1] + hi[1]) / 2, (lo[0] + hi[0]) / 2))
    if not isinstance(texture, SampledTexture):
        raise ValueError(f"{fn}: texture must be a FourierTexture or a SampledTexture; got {type(texture).__name__}")
    return sampled_facet_spectrum(vertices, uv, fx, fy, wavelength, texture.values, texture.dx, texture.center,
                                  method=method, **options)
