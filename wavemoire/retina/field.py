"""What the eye sees of a textured surface: the retinal field by the paper's retina-space route or by the plane route.

Both routes model each surface point's light as heading for the eye lens centre (the paper's phase regularisation,
docs/eye.md) and return the field on a centred retina grid in the orientation and phase convention of
:func:`~wavemoire.cdfr` (inverted image, plane-wave carrier left out, the retina-side chirp ``exp(iπ|x|²/(λd))``
included).

* ``route="retina"`` (paper Eq. 1-6): each vertex ``(x, y, z)`` (eye frame, lens at ``z = L``) is imaged through the
  lens centre, ``D1 = L - z``, ``D2 = 1/(P - 1/D1)`` (``P`` the eye's power at this wavelength), to
  ``(-D2 x/D1, -D2 y/D1, D2 - d)`` in retina space (depth measured from the retina, along the light). Each mapped
  facet carries its texture by the affine map through its three mapped vertices (exact at the vertices; the
  perspective across a facet is what this leaves out: ``D2/D1`` varies over a tilted facet) with the flat carrier of
  the phase regularisation and the amplitude ``-D1/D2`` (energy: the image's area is ``(D2/D1)²`` the facet's; the
  sign is CdFr's). Its polygon field at the retina plane is its angular spectrum (a facet at depth ``ζ`` is
  propagated by ``-ζ``: the defocus), band-limited by the pupil ``P(λ d f)``.
* ``route="plane"``: the surface's field on the plane ``z_p`` just in front of it (lit along the eye's axis), in the
  eye's frame (its converging phase ``exp(-iπ|x|²/(λ(L - z_p)))`` understood), then ``cdfr(converging=True)``.
  ``illumination="collimated"`` instead lights the surface by a plane wave along the eye's axis (the collimated
  transparency model; ``cdfr`` then forms its object-side chirp).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _sampling
from .._grid import coords
from .._numerics import expi, propagation_residual
from .._types import Param, PitchLike, PointLike, Shape2
from ..elements.aperture import pupil_profile
from ..eye.cdfr import cdfr
from ..eye.model import Eye
from ..facets.texture import FourierTexture, SampledTexture
from ..field import Field
from .._fft import centred_dft2
from .line_filter import LineFilter
from .spectrum import METHODS, surface_spectrum
from .surface import Surface
from .view import view_rotation

__all__ = ["retina_field", "ROUTES", "ILLUMINATIONS", "image_positions"]

ROUTES = ("retina", "plane")
ILLUMINATIONS = ("converging", "collimated")


def _eye_power(eye: Eye, lam):
    """The eye's power (dioptres) at ``lam``: 1/f minus the chromatic defocus (which CdFr adds to W)."""
    return 1 / eye.focal_length - eye.defocus(lam)


def image_positions(points, eye: Eye, distance, view_angle=(0.0, 0.0)):
    """Where the chief rays (through the lens centre) of world points ``(..., 3)`` meet the retina, ``(..., 2)`` as
    ``(y, x)`` in metres on the retina grid of :func:`retina_field`, and the points' eye-frame depth ``z'``."""
    rd = jnp.result_type(points)
    theta, phi = (jnp.asarray(a, rd) for a in view_angle)
    p = jnp.asarray(points, rd) @ view_rotation(theta, phi).T
    scale = -eye.eye_length / (distance - p[..., 2])
    return jnp.stack([p[..., 1] * scale, p[..., 0] * scale], axis=-1), p[..., 2]


def _sampled_texture(fn, surface: Surface, uv, texels: int) -> SampledTexture:
    """The texture as samples for ``"nufft"``/``"fft"``: a SampledTexture as it is (one texture over the UV plane for
    every face); a FourierTexture (or a uniform surface) sampled per face, the paper's conventional route, on
    ``texels x texels`` points over each face's own UV bounding box (concrete UVs needed): values ``(F, t, t)``,
    pitches and centres ``(F, 2)``."""
    if isinstance(surface.texture, SampledTexture):
        return surface.texture
    s = _checks.concrete(surface.uv)  # a constant surface's UVs are concrete even when retina_field is jitted
    s = None if s is None else s[surface.faces]
    if s is None:
        raise ValueError(f"{fn}: sampling the texture for method 'nufft'/'fft' needs concrete uv; pass a "
                         f"SampledTexture when the UVs are traced")
    texture = surface.texture or FourierTexture(jnp.ones(1, surface.amplitude.dtype), jnp.zeros((1, 2), s.dtype))
    return sample_per_face(texture, s, texels)


def sample_per_face(texture: FourierTexture, face_uv: np.ndarray, texels: int) -> SampledTexture:
    """A FourierTexture sampled on ``texels x texels`` points over each face's UV bounding box (``face_uv`` concrete,
    ``(F, 3, 2)``; the texture's coefficients may be traced): the paper's conventional per-facet sampling."""
    s = np.asarray(face_uv, float)
    lo, hi = s.min(axis=1), s.max(axis=1)  # (F, 2) as (u, v)
    pitch = (hi - lo) / (texels - 1)
    samples = [texture.sample((texels, texels), (float(p[1]), float(p[0])),
                              (float((a[1] + b[1]) / 2), float((a[0] + b[0]) / 2))) for a, b, p in zip(lo, hi, pitch)]
    return SampledTexture(jnp.stack([t.values for t in samples]), jnp.stack([t.dx for t in samples]),
                          jnp.stack([t.center for t in samples]))


def _validate(fn, surface, eye, method, route, illumination, line_filter, texels):
    if not isinstance(surface, Surface):
        raise ValueError(f"{fn}: surface must be a wavemoire.Surface (Surface.from_mesh(mesh)); got "
                         f"{type(surface).__name__}")
    if not isinstance(eye, Eye):
        raise ValueError(f"{fn}: eye must be a wavemoire.Eye; got {type(eye).__name__}")
    _checks.method(fn, "method", method, METHODS)
    _checks.method(fn, "route", route, ROUTES)
    _checks.method(fn, "illumination", illumination, ILLUMINATIONS)
    if illumination == "collimated" and route == "retina":
        raise ValueError(f"{fn}: illumination='collimated' needs route='plane' (the retina route is built on the "
                         f"converging model)")
    if line_filter is not None and not isinstance(line_filter, LineFilter):
        raise ValueError(f"{fn}: line_filter must be a wavemoire.LineFilter or None; got {type(line_filter).__name__}")
    texture = surface.texture
    if method == "analytic" and isinstance(texture, SampledTexture):
        raise ValueError(f"{fn}: method 'analytic' needs a FourierTexture (or no texture); this surface carries a "
                         f"SampledTexture: use method='nufft' or 'fft'")
    _checks.positive_int(fn, "texels", texels, lo=2)


def retina_field(
    surface: Surface,
    eye: Eye,
    wavelength: Param,
    distance: Param,
    shape: Shape2,
    dx_retina: PitchLike,
    *,
    method: str = "analytic",
    line_filter: LineFilter | None = None,
    view_angle: PointLike = (0.0, 0.0),
    route: str = "retina",
    illumination: str = "converging",
    texels: int = 256,
    chunk: int | None = None,
    check: bool = True,
    **options,
) -> Field:
    """The retinal field of a textured surface seen by ``eye`` (module docstring for the two routes).

    Args:
        surface: the :class:`~wavemoire.Surface` (near z = 0, facing +z).
        eye: the :class:`~wavemoire.Eye` (pupil, focus, length, chromatic aberration).
        wavelength: metres (a scalar; vmap over wavelengths).
        distance: metres from the origin to the eye lens centre, which looks at the origin.
        shape: retina grid ``(ny, nx)``; dx_retina: its pitch (m), a scalar or ``(dy, dx)``.
        method: ``"analytic"`` (uniform or Fourier-series textures, exact), ``"nufft"`` or ``"fft"`` (sampled
            textures; ``"fft"`` is the paper's conventional route and makes line defects). Static.
        line_filter: a :class:`~wavemoire.LineFilter` to remove the shared edges' spectral branches, or None. A
            surface without shared edges is left alone.
        view_angle: ``(θ, φ)`` (rad): the eye at polar angle ``θ`` in ``[0, π/2)`` and azimuth ``φ``.
        route: ``"retina"`` (paper Eq. 1-6) or ``"plane"`` (planar field, then :func:`~wavemoire.cdfr`). Static.
        illumination: ``"converging"`` (each point's light heads for the lens centre; the default) or
            ``"collimated"`` (plane route only).
        texels: samples per axis when a FourierTexture (or a uniform surface) is sampled for ``"nufft"``/``"fft"``.
        chunk: faces per scan step (default: from a 512 MiB budget).
        check: refuse grids and geometry that would give a wrong result, warn about coarse ones.
        options: for the sampled methods, :func:`~wavemoire.sampled_facet_spectrum`'s (``eps``, ``pad``, ``order``,
            ``supersample``, ...).

    Returns:
        A :class:`~wavemoire.Field` on the retina grid (``path = distance + eye_length``).
    """
    fn = "retina_field"
    _validate(fn, surface, eye, method, route, illumination, line_filter, texels)
    ny, nx = _checks.shape2(fn, shape)
    v_world = surface.face_vertices()
    rd = v_world.dtype
    cd = jnp.result_type(rd, jnp.complex64)
    eye = jax.tree_util.tree_map(lambda a: jnp.asarray(a, rd), eye)  # precision follows the surface
    dr = _checks.pitch(fn, dx_retina, rd, name="dx_retina")
    lam = _checks.positive(fn, "wavelength", _checks.scalar(fn, "wavelength", wavelength, " (vmap over wavelengths)"),
                           rd)
    L = _checks.positive(fn, "distance", _checks.scalar(fn, "distance", distance), rd)
    angles = _checks.pair(fn, "view_angle", view_angle, rd, unit="rad")
    angles = _checks.require(angles, lambda: (angles[0] >= 0) & (angles[0] < jnp.pi / 2),
                             f"{fn}: view_angle θ must lie in [0, π/2) rad: at θ >= 90° the eye is behind (or in the "
                             f"plane of) the surface; got {_checks.describe(angles)}")
    theta, phi = angles[0], angles[1]
    rot = view_rotation(theta, phi)
    v = v_world @ rot.T  # eye frame: the lens centre at (0, 0, L)
    if check:
        L = _check_geometry(fn, surface, eye, v, lam, L, dr, (ny, nx), theta, phi)
    d = jnp.asarray(eye.eye_length, rd)
    shared = surface.topology.shared
    uv = surface.face_uv()
    if method != "analytic" and uv is None:
        uv = v_world[..., :2]  # an untextured surface sampled as a uniform texture over its own (x, y)
    texture = surface.texture if method == "analytic" else _sampled_texture(fn, surface, uv, texels)
    amp = surface.face_amplitude().astype(cd)
    zhat = jnp.asarray([0.0, 0.0, 1.0], rd)
    if route == "retina":
        out = _retina_route(v, uv, amp, shared, texture, method, eye, lam, L, d, dr, (ny, nx), line_filter, chunk,
                            zhat, options)
        return Field(out, dr, lam, path=L + d)
    # The plane route: the field on z_p just in front of the surface, then the eye.
    zp = jnp.max(v[..., 2]) + 2 * lam
    Lp = L - zp
    dxo = dr * Lp / d
    fy, fx = coords(ny, 1 / (ny * dxo[0])), coords(nx, 1 / (nx * dxo[1]))
    FX, FY = jnp.broadcast_to(fx[None, :], (ny, nx)), jnp.broadcast_to(fy[:, None], (ny, nx))
    H = surface_spectrum(v, uv, amp, shared, texture, method, FX, FY, lam, zhat, line_filter, chunk, **options)
    phase, ok = propagation_residual(lam**2 * (FX**2 + FY**2), zp / lam)
    H = jnp.where(ok, H * expi(phase, cd), 0)
    u_plane = centred_dft2(H, -1) * (1 / (ny * dxo[0] * nx * dxo[1]))
    out, _ = cdfr(u_plane, dxo, lam, Lp, d, eye.focal_length, eye.pupil_diameter, pupil_edge=eye.pupil_edge,
                  defocus=eye.defocus(lam), check=check, converging=illumination == "converging")
    return Field(out, dr, lam, path=L + d)


def _retina_route(v, uv, amp, shared, texture, method, eye, lam, L, d, dr, shape, line_filter, chunk, zhat, options):
    ny, nx = shape
    D1 = L - v[..., 2]  # (F, 3)
    D2 = 1 / (_eye_power(eye, lam) - 1 / D1)
    m = D2 / D1
    mapped = jnp.stack([-m * v[..., 0], -m * v[..., 1], D2 - d], axis=-1)
    amp = amp * (-1 / jnp.mean(m, axis=-1))
    fy, fx = coords(ny, 1 / (ny * dr[0])), coords(nx, 1 / (nx * dr[1]))
    FX, FY = jnp.broadcast_to(fx[None, :], (ny, nx)), jnp.broadcast_to(fy[:, None], (ny, nx))
    H = surface_spectrum(mapped, uv, amp, shared, texture, method, FX, FY, lam, zhat, line_filter, chunk, **options)
    if eye.pupil_diameter is not None:
        ld = lam * d
        H = H * pupil_profile(ld * FY, ld * FX, eye.pupil_diameter / 2, eye.pupil_edge, ld / (ny * dr[0]),
                              ld / (nx * dr[1]))
    out = centred_dft2(H, -1) * (1 / (ny * dr[0] * nx * dr[1]))
    y, x = coords(ny, dr[0]), coords(nx, dr[1])
    return out * expi(jnp.pi * y[:, None] ** 2 / (lam * d), out.dtype) * expi(jnp.pi * x[None, :] ** 2 / (lam * d),
                                                                                out.dtype)


def _check_geometry(fn, surface, eye, v, lam, L, dr, shape, theta, phi):
    """Refuse an eye inside the surface's bounding sphere and a retina window that does not hold the image; refuse
    a retina pitch that aliases the field the pupil passes, warn when it aliases only the intensity."""
    ny, nx = shape
    values = [_checks.concrete(a) for a in (v, lam, L, dr, eye.eye_length, eye.focal_length)]
    centre, radius = (_checks.concrete(a) for a in surface.bounding_sphere())
    if any(a is None for a in values) or centre is None:
        return L
    v, lam, L_, dr, d, f = values
    rot = np.asarray(view_rotation(jnp.asarray(theta), jnp.asarray(phi)))
    eye_world = rot.T @ np.array([0.0, 0.0, float(L_)])
    gap = float(np.linalg.norm(eye_world - centre))
    if gap <= float(radius):
        raise ValueError(f"{fn}: distance: the eye lens centre ({gap:.4g} m from the surface's centre) is inside the "
                         f"surface's bounding sphere (radius {float(radius):.4g} m); place it farther than "
                         f"{float(radius) + float(np.linalg.norm(centre)):.4g} m")
    # The image of every vertex by its chief ray, plus the defocus blur (D |W| d / 2) and two Airy radii.
    depth = L_ - v[..., 2]
    image = np.abs(v[..., :2]) * d / depth[..., None]
    pupil = None if eye.pupil_diameter is None else float(np.max(np.asarray(eye.pupil_diameter)))
    if pupil is not None:
        power = float(np.max(1 / f - np.asarray(eye.defocus(lam))))
        w = np.abs(1 / depth + 1 / d - power)
        blur = pupil * float(np.max(w)) * d / 2 + 2 * 1.22 * float(lam) * d / pupil
    else:
        blur = 0.0
    need = np.array([image[..., 1].max(), image[..., 0].max()]) + blur  # (y, x)
    have = np.array([(ny // 2) * dr[0], (nx // 2) * dr[1]])
    if np.any(need > have):
        scale = float(np.max(need / have))
        raise ValueError(f"{fn}: shape, dx_retina: the retina window (half-widths {have[0]:.4g} x {have[1]:.4g} m) "
                         f"does not hold the surface's image (half-widths {need[0]:.4g} x {need[1]:.4g} m with the "
                         f"blur); use about {scale:.2f}x the samples ({math.ceil(ny * scale)} x "
                         f"{math.ceil(nx * scale)}) or a coarser dx_retina")
    if pupil is not None:
        band = pupil / (2 * float(lam) * d)  # highest frequency the pupil passes to the retina (cycles/m)
        nyquist = 1 / (2 * float(np.max(dr)))
        if band > nyquist:
            raise ValueError(f"{fn}: dx_retina {float(np.max(dr)):.4g} m aliases the field the pupil passes "
                             f"(it needs <= λd/D = {float(lam) * d / pupil:.4g} m)")
        if 2 * band > nyquist:
            _sampling.warn(f"{fn}: dx_retina {float(np.max(dr)):.4g} m aliases the retinal intensity (harmonics up to "
                           f"D/(λd) fold back); use dx_retina <= λd/(2D) = {float(lam) * d / (2 * pupil):.4g} m",
                           stacklevel=4)
    return L

