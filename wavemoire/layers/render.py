"""``render``: the retinal image of a flat layered stack (paper Eq. 12-16 for N layers).

All fields live on the front plane's window (the layer nearest the eye, at distance ``L``) in the eye's frame: the
converging phase ``exp(-iπ|x|²/(λR))`` of light heading for the eye lens centre is left out, so no object-side chirp
is ever formed (docs/eye.md). A layer at distance ``R_k`` from the lens is drawn at its perspective projection
``x = X L / R_k`` (its pattern rasterized with ``scale = L / R_k``), and the field is carried from layer ``k + 1`` to
layer ``k`` across the gap ``g_k`` by Fresnel scaling: multiply by ``R_{k+1}/R_k`` and propagate (angular spectrum)
by ``g_k L² / (R_k R_{k+1})`` in front-plane coordinates. Back to front, ``M = u_1 + T_1 (u_2 + T_2 (u_3 + ...))``:
each emitter adds its field ``p`` (amplitude, heading for the lens centre) after the light from behind has crossed
its own material; each transmittance is ``t_bare + (t - t_bare) p`` (``exp(iφp)`` for a pure phase). The eye is then :func:`~wavemoire.cdfr` in its
frame (``converging=True``), at any focus and pupil. Coherence:

* ``"coherent"`` (the paper's): ``|CdFr M|²``;
* ``"partial"`` and ``"incoherent"``: each emitter sample carries a uniform random phase; the mean of
  ``|CdFr M|²`` over ``realizations`` K (a vmapped axis, batched to bound memory; ``key`` seeds it) has the
  incoherent wave image as its expectation (each emitter point radiating alone, its cone of light diffracted at the
  layers' edges; the closed forms of :mod:`wavemoire.moire.spectrum` give it exactly). The K fields are a rank-1
  phase design (:func:`_partial`): their cross terms cancel exactly between samples closer than about
  ``sqrt(K)``, so the speckle falls far faster than the ``1/sqrt(K)`` of independent realizations (on the
  default stack 12x less error at K = 64, benchmarks/models.py part 2).

``model="geometric"`` renders instead the intensity-product model of geometric optics (the industry's baseline,
:mod:`wavemoire.moire.geometric`), whatever the coherence: each emitter's geometric intensity
``(R_e/L)² p_e² Π_{k<e} |T_k|²`` convolved with the intensity PSF of its own plane (defocus ``1/R_e - 1/L`` added):
the shadow of the layers, without the diffraction of each point's light cone at their edges (right where a layer
varies little over that cone, ``D g / R`` wide: 5 µm for a 3 mm pupil 0.5 mm behind at 0.3 m).

A periodic window (``Window(periodic=True)``: a scene that repeats with it) is rendered as it is: the gaps are
propagated circularly and the eye (CdFr, a circular convolution in its frame) sees the repeating panel. Any other
window is rendered on a grid ``plan.margin`` samples wider a side (the reach of the eye's point spread with its soft
pupil edge and of the gaps' light: the linear eye), the gaps propagated with zero padding, and cropped: its image is
that of the panel around it, as a larger window's or a neighbouring tile's.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _memory
from .._fft import lowpass
from .._types import Array, Float
from ..eye.cdfr import cdfr, icdfr
from ..eye.model import Eye
from ..facets.texture import FourierTexture
from ..mesh.surfaces import flat_rectangle
from ..propagation.transfer import asm
from ..retina.field import retina_field, sample_per_face
from ..retina.surface import Surface
from .plan import Plan
from .scene import Scene

__all__ = ["Retina", "render"]

TEXELS = 256
"""Samples per axis of each face's texture for the sampled facet methods (as retina_field's default)."""


class Retina(eqx.Module):
    """A rendered retinal image.

    Attributes:
        intensity: ``(channels, ny, nx)`` retinal intensity (the image is inverted: the retina's sample ``j`` sees
            the front-plane point ``-x_j``); a channel no emitter lights is zero.
        dx: retina pitch (m).
        wavelengths: the channels (m).
        plan: the :class:`~wavemoire.Plan`: what was computed and what was left out, and why.
        low: the lattice route's low-frequency part of ``intensity`` (below ``plan.low_frequency``, as
            :func:`~wavemoire.moire_image` filters it), filtered on a window ``plan.margin`` samples wider a side so
            that its edges are those of the panel; ``None`` on the other routes.
    """

    intensity: Float[Array, "c ny nx"]
    dx: Float[Array, ""]
    wavelengths: tuple[float, ...] = eqx.field(static=True)
    plan: Plan = eqx.field(static=True)
    low: Float[Array, "c ny nx"] | None = None

    def moire(self, channel: int | None = None) -> Float[Array, "ny nx"]:
        """The eye-visible moiré relative to the mean, upright on the front layer's coordinates (pitch
        ``plan.dx``): :func:`~wavemoire.moire_image`."""
        from ..moire.measure import moire_image

        return moire_image(self, channel=channel)

    def moire_error(self) -> dict:
        """The estimated truncation error of this render's moiré from its band (:meth:`Plan.moire_error`)."""
        return self.plan.moire_error()

    def front_coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Front-plane coordinates ``(y (ny,), x (nx,))`` (m) of the points the retina's samples see (host-side;
        the image is inverted, and a tile's centre sample sees its window's centre): the axes to plot
        ``intensity`` against the panel."""
        ny, nx = self.plan.shape
        oy, ox = self.plan.center
        return (oy - (np.arange(ny) - ny // 2) * self.plan.dx, ox - (np.arange(nx) - nx // 2) * self.plan.dx)


def _pattern(scene, plan, k, channel=None):
    radius = scene.radii()[k]
    return scene.layers[k].pattern.rasterize(plan.shape, plan.dx, band=plan.band, scale=scene.distance / radius,
                                             channel=channel, center=plan.center)


def _transmittance(scene, plan, k, lam):
    return scene.layers[k].material.transmittance(_pattern(scene, plan, k), lam)


def _emitted(scene, plan, lam_index):
    """``{layer: amplitude}`` of the emitters lit at this wavelength."""
    return {k: _pattern(scene, plan, k, channel) for k, channel in plan.emitters[lam_index]}


def _front_field(scene, plan, lam, sources, phases):
    """The field ``M`` on the front plane (eye's frame), back to front."""
    R = scene.radii()
    acc = None
    layers = plan.layers
    for i in range(len(layers) - 1, -1, -1):
        k = layers[i]
        if acc is not None and i < len(layers) - 1:
            acc = acc * (R[k + 1] / R[k])
            if plan.propagate[i]:
                acc = asm(acc, plan.dx, lam, scene.front_gaps()[k], periodic=plan.periodic,
                          check=False)
        if acc is not None and scene.layers[k].transmits:
            acc = acc * _transmittance(scene, plan, k, lam)
        if k in sources:
            u = sources[k].astype(jnp.result_type(sources[k], jnp.complex64))
            if phases is not None:
                u = u * phases[k]
            acc = u if acc is None else acc + u
    return acc


def _eye(scene, plan, field, lam, extra_defocus=0.0):
    eye = scene.eye
    return cdfr(field, plan.dx, lam, scene.distance, eye.eye_length, eye.focal_length, eye.pupil_diameter,
                pupil_edge=eye.pupil_edge, defocus=eye.defocus(lam) + extra_defocus, check=False, converging=True)


def _coherent(scene, plan, lam, sources, phases=None):
    return jnp.abs(_eye(scene, plan, _front_field(scene, plan, lam, sources, phases), lam)[0]) ** 2


@functools.lru_cache(maxsize=64)
def phase_multiplier(realizations: int) -> int:
    """``q`` of the rank-1 phase design of ``K = realizations`` fields (:func:`_partial`): the one whose lattice of
    index differences ``{d : d_y + q d_x ≡ 0 (mod K)}`` has the longest shortest vector (0.85 to 1.07 ``sqrt(K)``
    samples, near-hexagonal for large ``K``), found by Lagrange-Gauss reduction of the basis ``(K, 0), (-q, 1)``
    for every ``q``."""
    k = realizations
    if k < 3:
        return 1 if k == 2 else 0
    q = np.arange(1, k, dtype=np.int64)
    a = np.stack([np.full_like(q, k), np.zeros_like(q)], -1)
    b = np.stack([-q, np.ones_like(q)], -1)
    while True:  # Gauss: keep |a| <= |b|, subtract the nearest multiple of a from b, until b is no shorter
        na, nb = np.sum(a * a, -1), np.sum(b * b, -1)
        swap = nb < na
        a, b = np.where(swap[:, None], b, a), np.where(swap[:, None], a, b)
        na = np.minimum(na, nb)
        mu = np.rint(np.sum(a * b, -1) / na).astype(np.int64)
        if not np.any(mu):
            break
        b = b - mu[:, None] * a
    return int(q[np.argmax(np.sum(a * a, -1))])


def _design_phases(key, k_total, index, sources, shape, dtype):
    """Realization ``index`` of ``k_total`` (:func:`_partial`): each source's sample ``n = (n_y, n_x)`` gets the
    phase ``2π (u_n + index (n_y + q n_x) / K)``, ``u_n`` uniform on [0, 1) (one draw for all ``K``) and ``q`` from
    :func:`phase_multiplier`. Each realization alone is an independent uniform random phase per sample."""
    q = phase_multiplier(k_total)
    cd = jnp.result_type(dtype, jnp.complex64)
    ny, nx = shape
    # Whole numbers mod K in uint32: each factor is reduced mod K first, so every product is below K² <= 2^32
    # (K <= MAX_REALIZATIONS) and none wraps.
    u32 = jnp.uint32
    line = (jnp.arange(ny, dtype=u32)[:, None] % k_total
            + (u32(q) * (jnp.arange(nx, dtype=u32) % k_total))[None, :] % k_total) % k_total
    wave = (jnp.asarray(index).astype(u32) * line % k_total).astype(dtype) / k_total
    keys = jax.random.split(key, len(sources))
    return {s: jnp.exp(2j * jnp.pi * (jax.random.uniform(kk, shape, dtype) + wave)).astype(cd)
            for s, kk in zip(sorted(sources), keys)}


def _partial(scene, plan, lam, sources, key):
    """The mean of ``K = plan.realizations`` random-phase intensities in a rank-1 design, summed ``plan.batch`` at a
    time (the sum carried: memory does not grow with the count).

    Realization ``k`` adds the plane wave ``exp(2πi k (n_y + q n_x) / K)`` to one random phase per sample ``n``
    (:func:`_design_phases`). Over the ``K`` realizations the cross term of two samples cancels exactly unless their
    index difference ``d`` has ``d_y + q d_x ≡ 0 (mod K)``: the mean is the sum, over ``K`` interleaved sub-lattices
    of samples about ``sqrt(K)`` apart, of the intensity each one makes alone. Only samples that far apart
    still interfere, randomly, so the mean is the incoherent image exactly in expectation, and its speckle falls far
    faster than the ``1/sqrt(K)`` of independent realizations once that spacing spans the eye's point spread
    (benchmarks/models.py, part 2). On a periodic window the pairs across its seam do not cancel (a strip as wide
    as the point spread)."""
    dtype = jnp.result_type(scene.distance)
    k_total = plan.realizations
    index = jnp.arange(k_total)
    b = plan.batch
    full = k_total // b * b

    def batch_sum(i):
        return jnp.sum(jax.vmap(lambda n: _coherent(scene, plan, lam, sources, _design_phases(
            key, k_total, n, sources, plan.shape, dtype)))(i), axis=0)

    total = jnp.zeros(plan.shape, dtype)
    if full:
        total, _ = jax.lax.scan(lambda s, i: (s + batch_sum(i), None), total, index[:full].reshape(full // b, b))
    if full < k_total:
        total = total + batch_sum(index[full:])
    return total / k_total


def _flip(a):
    """``a(-x)`` on a centred grid (sample ``n//2`` at zero): the eye inverts the image."""
    ny, nx = a.shape[-2:]
    return jnp.roll(a[..., ::-1, ::-1], (1 - ny % 2, 1 - nx % 2), axis=(-2, -1))


def _geometric(scene, plan, lam, sources):
    L, R = scene.distance, scene.radii()
    ny, nx = plan.shape
    total = 0.0
    cd = jnp.result_type(scene.distance, jnp.complex64)
    delta = jnp.zeros(plan.shape, cd).at[ny // 2, nx // 2].set(1.0)
    for e, amplitude in sources.items():
        intensity = (R[e] / L) ** 2 * amplitude**2
        for k in plan.layers:
            if k >= e:
                break
            if scene.layers[k].transmits:
                intensity = intensity * jnp.abs(_transmittance(scene, plan, k, lam)) ** 2
        psf = jnp.abs(_eye(scene, plan, delta, lam, 1 / R[e] - 1 / L)[0]) ** 2
        spectrum = jnp.fft.fft2(jnp.fft.ifftshift(_flip(intensity))) * jnp.fft.fft2(jnp.fft.ifftshift(psf))
        total = total + jnp.real(jnp.fft.fftshift(jnp.fft.ifft2(spectrum)))
    return total


def _layer_texture(scene, plan, k, lam, channel):
    """The layer's pattern as a Fourier texture over its surface's UVs (metres on the layer): the emitted field's
    coefficients, or the transmittance's ``t_bare δ + (t - t_bare) c`` (area mixing), tapered as rasterized."""
    nom = scene.nominal
    radius = nom["distance"] + sum(nom["gaps"][:k])
    g, c = scene.layers[k].series(plan.band * nom["distance"] / radius, lam, channel=channel)  # on the layer
    return FourierTexture(c, g)


def _surface_front_field(scene, plan, lam, lam_index):
    """The surface route: each layer's retinal image without a pupil (in focus on the layer), brought back to the
    front plane by icdfr; the stack composed there, back to front."""
    L, R = scene.distance, scene.radii()
    d = jnp.asarray(scene.eye.eye_length)
    emitting = dict(plan.emitters[lam_index])
    acc = None
    for k in reversed(plan.layers):
        layer = scene.layers[k]
        if not (layer.transmits or k in emitting):
            continue
        if acc is None and not layer.emitter:
            continue  # nothing lit behind it yet
        base = layer.surface if layer.surface is not None else Surface.from_mesh(
            flat_rectangle(plan.flat_sizes[k][1], plan.flat_sizes[k][0]))
        texture = _layer_texture(scene, plan, k, lam, emitting.get(k))
        shift = jnp.stack([jnp.zeros_like(L), jnp.zeros_like(L), L - R[k]]).astype(base.vertices.dtype)
        if scene.method != "analytic":
            # The sampled methods sample the texture over each face's UV box: from the UVs as built (concrete under
            # jit; the texture's values stay traced).
            uv = np.asarray(base.uv) if layer.surface is None else np.reshape(plan.surface_uv[k], (-1, 2))
            texture = sample_per_face(texture, uv[base.faces], TEXELS)
        surface = Surface(base.vertices + shift[None, :], base.faces, uv=base.uv, texture=texture,
                          topology=base.topology)
        eye = Eye(None, R[k], d)
        image = retina_field(surface, eye, lam, L, plan.shape, plan.retina_dx, method=scene.method,
                             line_filter=scene.line_filter, view_angle=scene.view_angle, route="plane",
                             check=False)
        u, _ = icdfr(image.values, plan.retina_dx, lam, L, d, eye.focal_length, None, check=False,
                     converging=True)
        if layer.emitter:
            acc = u if acc is None else acc + u
        else:
            acc = acc * u
    return acc


class _Grid:
    """The plan with the grid a plane-route channel is computed on: its ``shape`` (the window widened by the margin)
    and ``center`` (the plan's, or a traced one: every tile of a panel through one compiled program)."""

    def __init__(self, plan, shape, center):
        self.plan, self.shape, self.center = plan, shape, center

    def __getattr__(self, name):
        return getattr(self.plan, name)


def _run_channel(scene, plan, lam_index, key, model="wave"):
    """:func:`_channel`; under an address-space limit (``ulimit -v``) compiled first and refused, before it runs,
    where XLA's memory plan for it does not fit (:func:`wavemoire._memory.require_compiled`)."""
    traced = any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves((scene, key)))
    if traced or not _memory.address_space_limited():  # under a trace: the outer call is the one to check
        return _channel(scene, plan, lam_index, key, model=model)
    compiled = _channel.lower(scene, plan, lam_index, key, model=model).compile()
    _memory.require_compiled("render", compiled.compiled, f"the compiled render of a {plan.shape[0]}x"
                             f"{plan.shape[1]} window ({plan.route} route)",
                             _memory.SMALLER_WINDOW + " or raise the address-space limit (ulimit -v)")
    return compiled(scene, plan, lam_index, key, model=model)


@eqx.filter_jit
def _channel(scene, plan, lam_index, key, center=None, model="wave"):
    """``(intensity, low)`` of one channel: ``low`` the lattice route's moiré-band part (:class:`Retina`), else
    ``None``. ``center`` (plane route only) replaces the window's centre ``plan.center`` with a traced ``(y, x)``.
    ``model="geometric"``: the intensity-product model on the plan's grid. The channel's realizations draw from
    ``fold_in(key, lam_index)`` (``key`` None: ``PRNGKey(0)``)."""
    key = jax.random.fold_in(jax.random.PRNGKey(0) if key is None else key, lam_index)
    lam = jnp.asarray(scene.wavelengths[lam_index], jnp.result_type(scene.distance))
    if plan.route == "lattice" and model == "wave":
        from ..moire.synthesis import lattice_intensity

        wide = lattice_intensity(scene, plan, lam_index, plan.margin)
        inner = (slice(plan.margin, plan.margin + plan.shape[0]), slice(plan.margin, plan.margin + plan.shape[1]))
        return wide[inner], lowpass(wide, plan.dx, plan.low_frequency, even=False)[inner]
    # On the window widened by the plan's margin (the linear eye), cropped to the window.
    m = plan.margin
    grid = _Grid(plan, (plan.shape[0] + 2 * m, plan.shape[1] + 2 * m), plan.center if center is None else center)
    if plan.route == "surface":
        out = jnp.abs(_eye(scene, plan, _surface_front_field(scene, grid, lam, lam_index), lam)[0]) ** 2
        return out[m:m + plan.shape[0], m:m + plan.shape[1]], None
    sources = _emitted(scene, grid, lam_index)
    if model == "geometric":
        out = _geometric(scene, grid, lam, sources)
    elif plan.coherence != "coherent":
        out = _partial(scene, grid, lam, sources, key)
    else:
        out = _coherent(scene, grid, lam, sources)
    return out[m:m + plan.shape[0], m:m + plan.shape[1]], None


MODELS = ("wave", "geometric")
"""The optics of a render or a moiré figure: wave optics (the default) or the geometric intensity product."""


def render(scene: Scene, *, key: jax.Array | None = None, progress: Callable[[int], object] | None = None,
           model: str = "wave") -> Retina:
    """The retinal image of a scene (see the module docstring).

    Args:
        scene: a :class:`~wavemoire.Scene` (flat layers).
        key: a ``jax.random`` key for the partial-coherence realizations (default ``PRNGKey(0)``); unused otherwise.
        progress: optional callable ``progress(channel_index)`` called after each channel (for progress bars; do
            not pass it under ``jit``).
        model: ``"wave"`` (wave optics at the scene's coherence) or ``"geometric"`` (the intensity-product model:
            the layers' shadows blurred by the eye's incoherent point spread; module docstring).

    Returns:
        a :class:`Retina`; differentiable in every traced leaf of the scene, jittable with ``eqx.filter_jit``.
    """
    scene = _checks.scene("render", scene)
    _checks.method("render", "model", model, MODELS)
    plan = scene.plan
    if model == "geometric" and plan.route not in ("plane", "lattice"):
        raise ValueError(f"render: model='geometric' is the flat intensity product (route 'plane' or 'lattice'); "
                         f"this scene's route is {plan.route!r}")
    if plan.panel is not None:
        raise ValueError("render: scene: a curved panel has no panel-sized retina: call render_panel(scene) (the "
                         "lattice route: its moiré image, local visibility and worst spot) or render_panel_tiles("
                         "scene, out) (the dense route, tiles along their chief rays, into a store)")
    if plan.route == "tiles":
        raise ValueError("render: scene: route='tiles' renders into an on-disk store tile by tile: call "
                         "render_tiles(scene, out) (or route='plane' for a window that fits in memory)")
    channels = []
    for i in range(len(scene.wavelengths)):
        channels.append(_run_channel(scene, plan, i, key, model) if plan.emitters[i] else None)
        if progress is not None:
            progress(i)
    intensity, low, d_retina = _assemble(channels, plan.dx, scene.eye.eye_length, scene.distance, shape=plan.shape)
    return Retina(intensity, d_retina, tuple(scene.wavelengths), plan, low)


@functools.partial(jax.jit, static_argnames="shape")
def _assemble(channels, dx, eye_length, distance, *, shape):
    """The retina's channel stack (zeros where a channel is dark), its moiré-band stack (or ``None``) and its pitch
    ``dx d / L``: one compiled program, not one an operation."""
    zero = jnp.zeros(shape, next(c for c in channels if c is not None)[0].dtype)
    intensity = jnp.stack([zero if c is None else c[0] for c in channels])
    low = jnp.stack([zero if c is None else c[1] for c in channels]) if any(
        c is not None and c[1] is not None for c in channels) else None
    return intensity, low, dx * jnp.reshape(eye_length, ()) / distance
