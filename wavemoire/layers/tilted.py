"""The dense intensity of a flat periodic stack seen at a viewing angle, the layers multiplied where they are.

This is the closed form's model of a tilted stack (:mod:`wavemoire.moire.spectrum`) computed on a grid instead of
over the layers' harmonics: every field lives in the front layer's own frame (upright: row ``i`` at ``y = c_y +
(i - ny//2) dx``), a layer at distance ``R_k`` along the line of sight is rasterized at its perspective scale
``L / R_k`` about its own centre (the point under the front grid's centre), the field heading for the eye rides on the
carrier ``s0 = sin θ / λ`` along the azimuth and crosses each gap by the angular spectrum relative to that carrier
(:func:`~wavemoire.moire.spectrum.gap_transfer`: the oblique crossing, the parallax and the harmonics' dephasing),
and the eye's coherent transfer (:func:`~wavemoire.moire.spectrum.eye_transfer`: its pupil and residual defocus) is
applied to each frequency projected into the eye's frame. The retinal intensity is returned on the front layer's grid
(the point each retinal sample sees), not inverted and not foreshortened.

Nothing here is composed on a frontal plane (the surface route's, and the paper's, composition, which dephases the
harmonics off axis: docs/panel.md). The grid is circular: a caller renders a window wider than what it keeps by the
reach of the eye's point spread and of the light's sideways travel across the gaps (:func:`tilted_margin`).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .._grid import coords
from .._numerics import direction_cosine_root, expi, safe_sqrt, taper
from .._types import Array, Float
from ..eye.cdfr import eye_focal_length
from ..eye.focus import residual_defocus
from ..eye.sampling import psf_reach
from ..moire.spectrum import eye_transfer, gap_transfer
from ..retina.view import eye_projection
from .geometry import front_gap, stack_radii

__all__ = ["tilted_intensity", "tilted_mean", "tilted_margin", "reduced_centers"]

STRETCH = 1.01
"""The pattern harmonics taken up to ``STRETCH x band`` (a superset, the taper at the front-plane frequency zeroing
the extra): a layer's map to the front plane stretches its frequencies by less than 1 %."""


def tilted_margin(scene, dx: float, band: float, distances, theta_max: float, depth: float) -> int:
    """Samples a side (host-side) by which a tilted window of flat stack ``scene`` must be widened, for the local
    distances ``distances`` (m) it is seen from and angles up to ``theta_max`` (rad) off its normal: the reach of the
    eye's coherent point spread (its soft pupil edge and the largest residual defocus) plus the sideways travel of the
    steepest light (the carrier at ``theta_max`` plus the band's harmonics of every layer) across the stack's
    ``depth`` (m, front to back)."""
    nom, eye = scene.nominal, scene.eye
    lams = [float(scene.wavelengths[i]) for i, e in enumerate(scene.plan.emitters) if e]
    d = float(nom["eye_length"])
    focal = float(eye_focal_length(nom["focus_distance"], d))
    distances = np.ravel(np.asarray(distances, float))
    w = max(float(np.max(np.abs(residual_defocus(distances, d, focal, float(np.asarray(eye.defocus(x)))))))
            for x in lams)
    lam = max(lams)
    pupil = None if eye.pupil_diameter is None else float(nom["pupil_diameter"])
    reach = psf_reach(lam, float(distances.max()), pupil, eye.pupil_edge, w)
    if reach is None:
        raise ValueError("tilted_margin: scene.eye: the eye needs a pupil with a soft edge (pupil_edge > 0), so that "
                         "its point spread ends and a window can be cut from the panel")
    sine = min(math.sin(theta_max) + lam * band * len(scene.plan.layers), 0.95)
    return int(math.ceil((reach + depth * sine / math.sqrt(1 - sine**2)) / dx))


def _harmonics(layer, band, lam, channel, jac, center):
    """The layer's series seen on the front plane through the linear map ``jac`` (front-plane offset -> pattern
    coordinates) about ``center`` (pattern coordinates): ``(J^T G, h e^{i2π G·c})`` tapered to ``band`` at the
    front-plane frequency, the transmittance mixed as :meth:`~wavemoire.Layer.series` mixes it."""
    g, c = layer.pattern.harmonics(band * STRETCH, channel if layer.emitter else None)
    front = g @ jac  # rows G^T J = (J^T G)^T
    c = c * taper(safe_sqrt(jnp.sum(front**2, axis=-1)), band) * expi(2 * jnp.pi * (g @ center), c.dtype)
    return front, layer._mixed(c, jnp.sum(g**2, axis=-1) == 0, lam)


def _jacobians(scene, radii, maps):
    """Each planned layer's map from front-plane offsets to its pattern coordinates: ``maps`` where given, else
    the flat stack's perspective ``(R_k / L) I``."""
    if maps is not None:
        return maps
    eye2 = jnp.eye(2, dtype=radii.dtype)
    return [radii[j] / scene.distance * eye2 for j in range(len(scene.plan.layers))]


def _stack(scene, lam_index, maps):
    """What both kernels start from: the planned layers, the dtypes, the distance, the angle, the wavelength, the
    radii along the line of sight, each layer's map, the carrier ``(1, 2)``, the projection into the eye's frame and the
    lit emitters."""
    rd = jnp.result_type(scene.distance)
    L = scene.distance
    theta, phi = scene.view_angle[0], scene.view_angle[1]
    lam = jnp.asarray(scene.wavelengths[lam_index], rd)
    radii = stack_radii(L, scene.gaps, jnp.cos(theta))
    carrier = jnp.reshape(jnp.sin(theta) / lam * jnp.stack([jnp.cos(phi), jnp.sin(phi)]), (1, 2))
    return (list(scene.plan.layers), rd, jnp.result_type(rd, jnp.complex64), L, theta, lam, radii,
            _jacobians(scene, radii, maps), carrier, eye_projection(theta, phi), dict(scene.plan.emitters[lam_index]))


def _fill(front, c, shape, dx):
    """``Re Σ c e^{i2π F·x}`` on the centred grid (separable: two phase tables and a matrix product)."""
    rd = front.dtype
    y, x = coords(shape[0], jnp.asarray(dx, rd)), coords(shape[1], jnp.asarray(dx, rd))
    ey = expi(2 * jnp.pi * front[:, 1][:, None] * y[None, :], c.dtype)
    ex = expi(2 * jnp.pi * front[:, 0][:, None] * x[None, :], c.dtype)
    return (ey * c[:, None]).T @ ex


def tilted_intensity(scene, lam_index: int, shape: tuple[int, int], dx: float, band: float,
                     centers: Float[Array, "n 2"], window, maps=None) -> Float[Array, "ny nx"]:
    """The retinal intensity (one wavelength) of the flat stack ``scene`` (its traced ``distance``, ``view_angle``
    ``(θ, φ)`` about the layers' normal and ``gaps``) on a circular grid of ``shape`` samples of pitch ``dx`` (m) in
    the front layer's frame (module docstring). Jittable (``shape``, ``dx``, ``band``, ``lam_index`` and ``window``
    static).

    Args:
        scene: a :class:`~wavemoire.Scene` of flat layers (its planned layers; one emitter at the back).
        lam_index: the wavelength.
        band: the harmonics kept (cycles/m on each layer's front-plane projection, tapered as rasterized).
        centers: ``(N, 2)`` the point ``(u, v)`` (m) of each planned layer (front to back) under the grid's centre,
            in the layer's own pattern coordinates (reduce it modulo the layer's lattice to keep float32 phases
            small).
        window: the window ``(Wy, Wx)`` (m) whose pupil pixel softens the pupil edge as the closed form's
            (:func:`~wavemoire.moire.spectrum.eye_transfer`).
        maps: ``(N, 2, 2)`` each layer's map from the front grid's offsets to its pattern coordinates (a curved
            panel's chief rays, to first order about the centre: :mod:`wavemoire.moire.panel_tiles`); default the
            flat stack's perspective ``(R_k / L) I``.
    """
    used, rd, cd, L, theta, lam, radii, jacs, carrier, projection, emitting = _stack(scene, lam_index, maps)
    ny, nx = shape
    fy = jnp.fft.fftfreq(ny, dx).astype(rd)
    fx = jnp.fft.fftfreq(nx, dx).astype(rd)
    grid = jnp.stack(jnp.broadcast_arrays(fx[None, :], fy[:, None]), axis=-1)  # (ny, nx, 2) as (fx, fy)
    carrier = carrier[None]
    acc = None
    for j in range(len(used) - 1, -1, -1):
        k = used[j]
        layer = scene.layers[k]
        if acc is not None:
            z = front_gap(scene.gaps[used[j]], radii[j], radii[j + 1], L)
            acc = acc * (radii[j + 1] / radii[j])
            acc = jnp.fft.ifft2(jnp.fft.fft2(acc) * gap_transfer(grid, carrier, jnp.cos(theta), lam, z, cd))
        if not (layer.transmits or k in emitting):
            continue
        if acc is None and k not in emitting:
            continue  # nothing lit behind it yet
        front, c = _harmonics(layer, band, lam, emitting.get(k), jacs[j], centers[j])
        if not layer.emitter:  # the transmittance's own series (area mixing, as the closed form's)
            acc = acc * _fill(front, c, shape, dx)
        elif k in emitting:
            fill = jnp.real(_fill(front, c, shape, dx)).astype(cd)
            acc = fill if acc is None else acc + fill
    f2 = jnp.sum((grid @ projection.T) ** 2, axis=-1)
    u = jnp.fft.ifft2(jnp.fft.fft2(acc) * eye_transfer(scene, f2, lam, window, cd))
    return jnp.real(u) ** 2 + jnp.imag(u) ** 2


def reduced_centers(patterns, points: np.ndarray) -> np.ndarray:
    """``points`` ``(N, 2)`` (host-side, float64, each layer's ``(u, v)``) moved by whole lattice vectors of each
    layer's pattern into its cell around the origin: the same raster, small coordinates."""
    out = np.array(points, float)
    for j, pattern in enumerate(patterns):
        a = np.asarray(pattern.lattice(), float)
        out[j] = out[j] - a @ np.round(np.linalg.solve(a, out[j]))
    return out


MEAN_COMBINATIONS = 20_000_000
"""The most combinations of harmonics :func:`tilted_mean` sums (a stack of many fine layers is refused)."""


def tilted_mean(scene, lam_index: int, band: float, window, maps=None) -> Float[Array, ""]:
    """The mean of :func:`tilted_intensity` over the infinite panel (same arguments; the centres do not matter):
    for lattices in general position (no two combinations at one frequency) the cross terms average out and the mean
    is ``Σ |Π_k h_k|²`` over every combination of the layers' harmonics (the band's, tapered as rasterized) whose
    light crosses every gap (not evanescent) times the eye's intensity transfer ``|P(F)|²`` at its eye-frame
    frequency: the local mean that makes the dense tiles' intensity relative, as the closed form's components are."""
    used, rd, cd, L, theta, lam, radii, jacs, carrier, projection, emitting = _stack(scene, lam_index, maps)
    freq = power = None
    for j in range(len(used) - 1, -1, -1):
        k = used[j]
        layer = scene.layers[k]
        if freq is not None:
            power = power * (radii[j + 1] / radii[j]) ** 2
            power = jnp.where(direction_cosine_root(lam**2 * jnp.sum((carrier + freq) ** 2, axis=-1))[1], power, 0)
        if not (layer.transmits or k in emitting):
            continue
        if k in emitting and freq is not None:
            raise ValueError("tilted_mean: scene.layers: one emitter, at the back (the closed form's stack)")
        g, h = _harmonics(layer, band, lam, emitting.get(k), jacs[j], jnp.zeros(2, rd))
        p = jnp.real(h) ** 2 + jnp.imag(h) ** 2
        if freq is None:
            freq, power = g, p
            continue
        if freq.shape[0] * g.shape[0] > MEAN_COMBINATIONS:
            raise ValueError(f"tilted_mean: scene.layers: {freq.shape[0] * g.shape[0]:,} combinations of harmonics "
                             f"(at most {MEAN_COMBINATIONS:,}): a coarser band or fewer layers")
        freq = jnp.reshape(freq[:, None] + g[None], (-1, 2))
        power = jnp.reshape(power[:, None] * p[None], (-1,))
    q = eye_transfer(scene, jnp.sum((freq @ projection.T) ** 2, axis=-1), lam, window, cd)
    return jnp.sum(power * (jnp.real(q) ** 2 + jnp.imag(q) ** 2))
