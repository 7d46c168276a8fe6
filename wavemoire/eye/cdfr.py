"""The eye as a cascaded Fresnel transform (CdFr) and its inverse / adjoint (ICdFr), docs/eye.md.

``CdFr: U1 --SFT over L--> U2 --pupil P, lens exp(-iπ|x|²/(λf))--> U2' --SFT over d--> U3`` (retina).

The three chirps that meet at the pupil plane (the first SFT's output chirp, the lens, the second SFT's input
chirp) are combined into the single residual ``exp(iπ W |x2|²/λ)`` with ``W = 1/L + 1/d - 1/f`` (+ an optional
extra defocus in dioptres, e.g. chromatic): in focus ``W = 0`` and nothing large is ever formed and cancelled.
The retina pitch is ``dx d / L`` for every wavelength, so RGB channels land on one grid; the image is inverted.

ICdFr runs the same stages backwards with conjugate chirps and conjugate DFTs. Each SFT is unitary in the physical
inner product ``Σ conj(a) b dx²`` and the pupil is real, so ICdFr is the exact inverse without a pupil and the
exact adjoint with one.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._grid import batch_broadcast, coords, lift, separable
from .._numerics import carrier_factor, expi, real_dtype
from .._types import Array, Complex, FieldLike, Float, Param, PitchLike
from ..elements.aperture import pupil_profile
from .._fft import centred_dft2
from .focus import residual_defocus
from .sampling import check_eye_sampling

__all__ = ["eye_focal_length", "cdfr", "icdfr"]


def eye_focal_length(focus_distance: Param, eye_length: Param) -> Float[Array, "..."]:
    """Focal length (m) of an eye of (air-equivalent) length ``eye_length`` (m) focused at ``focus_distance`` (m).

    ``f = 1 / (1/L + 1/d)`` (thin-lens imaging of the focus plane onto the retina).
    """
    fn = "eye_focal_length"
    rd = real_dtype(focus_distance, eye_length)
    L = _checks.positive(fn, "focus_distance", focus_distance, rd)
    d = _checks.positive(fn, "eye_length", eye_length, rd)
    return thin_lens(L, d)


def thin_lens(focus_distance, eye_length):
    """:func:`eye_focal_length` of values already checked (an :class:`~wavemoire.Eye`'s own, by its constructor
    and, traced, by the scene's limits): no check of its own to trace."""
    return 1 / (1 / focus_distance + 1 / eye_length)


def _prepare(fn, u, dx, wavelength, distance, eye_length, focal_length, pupil_diameter, defocus):
    u = _checks.field(fn, u)
    rd = real_dtype(u)
    d = _checks.pitch(fn, dx, rd, name="dx_retina" if fn == "icdfr" else "dx")
    lam = _checks.positive(fn, "wavelength", wavelength, rd)
    L = _checks.positive(fn, "distance", distance, rd)
    de = _checks.positive(fn, "eye_length", eye_length, rd)
    f = _checks.positive(fn, "focal_length", focal_length, rd)
    dw = _checks.finite(fn, "defocus", defocus, rd, unit="dioptres")
    has_pupil = pupil_diameter is not None
    pd = _checks.positive(fn, "pupil_diameter", pupil_diameter if has_pupil else 1.0, rd)
    u, (lam, L, de, f, pd, dw) = batch_broadcast(fn, u, work=4, wavelength=lam, distance=L, eye_length=de,
                                                 focal_length=f, pupil_diameter=pd, defocus=dw)
    return u, d, lam, L, de, f, (pd if has_pupil else None), dw


def _pupil_plane(u, d_pupil, lam, w_residual, pd, edge, conjugate):
    """Multiply by the pupil (if any; its edge ``edge`` m, :func:`~wavemoire.elements.aperture.pupil_profile`) and
    the residual chirp ``exp(±iπ W |x2|²/λ)`` on the pupil grid."""
    ny, nx = u.shape[-2:]
    nb = u.ndim - 2
    rd = jnp.finfo(u.dtype).dtype
    one = jnp.ones((), rd)
    dpy, dpx = d_pupil[..., 0:1], d_pupil[..., 1:2]  # (..., 1)
    y2, x2 = lift(coords(ny, one), nb) * dpy, lift(coords(nx, one), nb) * dpx
    sign = -1.0 if conjugate else 1.0
    wl = (w_residual / lam)[..., 0]  # (..., 1), 1/m²
    out = separable(u, expi(sign * jnp.pi * wl * y2**2, u.dtype), expi(sign * jnp.pi * wl * x2**2, u.dtype))
    if pd is not None:
        p = pupil_profile(y2[..., :, None], x2[..., None, :], pd / 2, edge, dpy[..., None], dpx[..., None])
        out = out * p
    return out


def cdfr(
    u: FieldLike,
    dx: PitchLike,
    wavelength: Param,
    distance: Param,
    eye_length: Param,
    focal_length: Param,
    pupil_diameter: Param | None = None,
    *,
    pupil_edge: float = 0.0,
    defocus: Param = 0.0,
    check: bool = True,
    carrier: bool = False,
    converging: bool = False,
) -> tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
    """Retinal field of an object-plane field seen by an eye (cascaded Fresnel transform).

    Args:
        u: object field ``(..., ny, nx)`` on a centred grid at distance ``distance`` in front of the eye lens.
        dx: object pitch in metres, a scalar or ``(dy, dx)``.
        wavelength: wavelength in metres (scalar or batch-broadcastable).
        distance: object-to-lens distance ``L`` in metres (> 0).
        eye_length: lens-to-retina distance ``d`` in metres (air-equivalent, > 0).
        focal_length: eye focal length ``f`` in metres (> 0); see :func:`eye_focal_length`.
        pupil_diameter: pupil diameter in metres, or ``None`` for no pupil (the whole lens-plane window).
        pupil_edge: width of the pupil's soft edge in metres (a static float >= 0; ``0``, the default here, is the
            sharp disc with area-weighted pixels; :class:`~wavemoire.Eye` passes its own, 0.2 mm by default).
        defocus: extra defocus in dioptres added to ``W = 1/L + 1/d - 1/f`` (e.g. chromatic aberration).
        check: refuse grids that would give a wrong result and warn (:class:`~wavemoire.SamplingWarning`) about
            coarse ones (see :func:`~wavemoire.eye_sampling`; the object chirp is judged over the field's support);
            ``False`` skips both.
        carrier: multiply by the plane-wave carrier ``exp(i2π (L + d)/λ)`` (a global phase; see
            :func:`~wavemoire.asm`).
        converging: ``u`` is given in the eye's frame: the converging phase ``exp(-iπ|x|²/(λL))`` towards the lens
            centre (the light of each point heading for the pupil, docs/eye.md) has been removed from it. The
            object-side chirp that this phase cancels is then not formed at all.

    Returns:
        ``(u_retina, dx_retina)`` with ``dx_retina = dx d / L`` (same form as ``dx``: scalar for a scalar pitch).
    """
    fn = "cdfr"
    u, d, lam, L, de, f, pd, dw = _prepare(fn, u, dx, wavelength, distance, eye_length, focal_length,
                                             pupil_diameter, defocus)
    ny, nx = u.shape[-2:]
    w = residual_defocus(L, de, f, dw)
    edge = _edge(fn, pupil_edge)
    if check:
        L = check_eye_sampling(fn, u, d, lam, L, w, pd, object_chirp="none" if converging else "input")
    out, d_retina = _cdfr_core(u, d, lam, L, de, w, pd, edge=edge, converging=converging, carrier=carrier)
    return out, _pitch_like(dx, d_retina, ny, nx)


def _edge(fn, pupil_edge):
    return _checks.static_float(fn, "pupil_edge", pupil_edge, low=0.0, unit="m")


@partial(jax.jit, static_argnames=("edge", "converging", "carrier"))
def _cdfr_core(u, d, lam, L, de, w, pd, *, edge: float, converging: bool, carrier: bool):
    """:func:`cdfr` on validated inputs: ``(u_retina, d_retina)`` with ``d_retina`` ``(..., 2)``."""
    ny, nx = u.shape[-2:]
    nb = u.ndim - 2
    one = jnp.ones((), jnp.finfo(u.dtype).dtype)
    shape = jnp.asarray([ny, nx], d.dtype)
    d_pupil = lift(1 / (shape * d), nb) * (lam * L)[..., 0]  # (..., 2): λL/(N dx)
    d_retina = lift(d, nb) * (de / L)[..., 0]  # (..., 2): dx d / L

    # Object plane: the SFT's input chirp exp(iπ|x1|²/(λL)) (cancelled in the eye's frame), then the centred DFT.
    if not converging:
        lL = (lam * L)[..., 0]
        y1, x1 = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
        u = separable(u, expi(jnp.pi * y1**2 / lL, u.dtype), expi(jnp.pi * x1**2 / lL, u.dtype))
    g = centred_dft2(u, 1)
    # Pupil plane: only the residual chirp W, then the second centred DFT.
    g = centred_dft2(_pupil_plane(g, d_pupil, lam, w, pd, edge, conjugate=False), 1)
    # Retina: the second SFT's output chirp exp(iπ|x3|²/(λd)) and the scale factors of both SFTs.
    ld = (lam * de)[..., 0]
    y3 = lift(coords(ny, one), nb) * d_retina[..., 0:1]
    x3 = lift(coords(nx, one), nb) * d_retina[..., 1:2]
    # dx² dx2² / ((iλL)(iλd)) with dx2 = λL/(N dx): simplified to -L/(N² d), so no factor of size 1e-20 (whose
    # square underflows float32 in the quotient's derivative) is ever formed.
    pre = -L / (ny * nx * de)
    if carrier:
        pre = pre * carrier_factor((L + de) / lam, u.dtype)
    out = separable(g, expi(jnp.pi * y3**2 / ld, u.dtype), expi(jnp.pi * x3**2 / ld, u.dtype)) * pre
    return out, d_retina


def icdfr(
    u_retina: FieldLike,
    dx_retina: PitchLike,
    wavelength: Param,
    distance: Param,
    eye_length: Param,
    focal_length: Param,
    pupil_diameter: Param | None = None,
    *,
    pupil_edge: float = 0.0,
    defocus: Param = 0.0,
    check: bool = True,
    carrier: bool = False,
    converging: bool = False,
) -> tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
    """Inverse cascaded Fresnel transform: the object-plane field whose CdFr is ``u_retina``.

    Without a pupil this is the exact inverse of :func:`cdfr`; with a pupil it is the adjoint of :func:`cdfr` in the
    physical inner product ``Σ conj(a) b dx²`` (what autodiff computes), used to build the "holographic field" of a
    layer from its retinal image. Arguments as for :func:`cdfr`, with the retina grid's pitch ``dx_retina``;
    ``converging=True`` returns the object field in the eye's frame (the converging phase towards the lens centre
    removed), the frame :func:`cdfr` takes with ``converging=True``.

    Returns:
        ``(u, dx)`` on the object plane, ``dx = dx_retina L / d``.
    """
    fn = "icdfr"
    u, d, lam, L, de, f, pd, dw = _prepare(fn, u_retina, dx_retina, wavelength, distance, eye_length,
                                             focal_length, pupil_diameter, defocus)
    ny, nx = u.shape[-2:]
    nb = u.ndim - 2
    w = residual_defocus(L, de, f, dw)
    d_object = lift(d, nb) * (L / de)[..., 0]  # (..., 2)
    edge = _edge(fn, pupil_edge)
    if check:
        L = check_eye_sampling(fn, u, d_object, lam, L, w, pd, object_chirp="none" if converging else "output")
    out = _icdfr_core(u, d, d_object, lam, L, de, w, pd, edge=edge, converging=converging, carrier=carrier)
    return out, _pitch_like(dx_retina, d_object, ny, nx)


@partial(jax.jit, static_argnames=("edge", "converging", "carrier"))
def _icdfr_core(u, d, d_object, lam, L, de, w, pd, *, edge: float, converging: bool, carrier: bool):
    """:func:`icdfr` on validated inputs."""
    ny, nx = u.shape[-2:]
    nb = u.ndim - 2
    one = jnp.ones((), jnp.finfo(u.dtype).dtype)
    shape = jnp.asarray([ny, nx], d.dtype)
    d_pupil = lift(1 / (shape * d), nb) * (lam * de)[..., 0]  # λd/(N dx_r) = λL/(N dx)

    ld = (lam * de)[..., 0]
    y3, x3 = lift(coords(ny, d[0]), nb), lift(coords(nx, d[1]), nb)
    g = separable(u, expi(-jnp.pi * y3**2 / ld, u.dtype), expi(-jnp.pi * x3**2 / ld, u.dtype))
    g = centred_dft2(g, -1)
    g = centred_dft2(_pupil_plane(g, d_pupil, lam, w, pd, edge, conjugate=True), -1)
    pre = -de / (ny * nx * L)  # dx_r² dx2² / ((-iλd)(-iλL)) with dx2 = λd/(N dx_r)
    if carrier:
        pre = pre * carrier_factor(-(L + de) / lam, u.dtype)
    out = g * pre
    if not converging:  # the object-side chirp exp(-iπ|x1|²/(λL)); left out in the eye's frame
        lL = (lam * L)[..., 0]
        y1 = lift(coords(ny, one), nb) * d_object[..., 0:1]
        x1 = lift(coords(nx, one), nb) * d_object[..., 1:2]
        out = separable(out, expi(-jnp.pi * y1**2 / lL, u.dtype), expi(-jnp.pi * x1**2 / lL, u.dtype))
    return out


def _pitch_like(dx_in, d_out, ny, nx):
    """Output pitch in the form of the input pitch: scalar for a scalar pitch on a square grid, else (..., 2)."""
    if np.ndim(dx_in) == 0 and ny == nx:
        return d_out[..., 1]
    return d_out
