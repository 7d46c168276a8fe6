"""The moiré components of a scene's retinal intensity, in closed form over the layers' reciprocal lattices.

Every layer is a Fourier series on its lattice: harmonic ``i = (i1, i2)`` (integer orders) at front-plane frequency
``G_k(i) = B_k i`` with coefficient ``h_k(i)`` (the band-limited transmittance or emitted field the render
synthesises, :meth:`~wavemoire.Layer.series`). Light from the emitter at the back crosses the gaps and the layers in
front of it, so the front-plane field is a sum of plane waves, one per combination ``i = (i_0, ..., i_{N-1})`` of
harmonics, at ``F(i) = Σ_k G_k(i_k)`` with amplitude

``A(i) = Π_k h_k(i_k) Π_{k<N-1} H(Σ_{j>k} G_j(i_j); z_k) P(F(i))``

(``H`` the angular-spectrum transfer across gap ``k`` in front-plane coordinates, ``z_k = g_k L²/(R_k R_{k+1})`` as
the render carries it; ``P`` the eye's coherent transfer: the pupil ``|F| <= D/(2λL)`` and the residual defocus phase
``exp(iπ W λ L² |F|²)``). The retinal intensity is ``|Σ A e^{i2πF·x}|²`` (inverted and scaled), so its Fourier
coefficient at the order difference ``m`` is the autocorrelation

``Î(m) = Σ_i A(i + m) conj(A(i))``   at   ``F(m) = Σ_k G_k(m_k)``,

summed over the pairs of combinations that reach the pupil (:mod:`wavemoire.moire.selection`: the harmonics kept
are chosen by what reaches the eye and by the size of their coefficients, not by a band; the tolerance follows
``Scene.rtol``). For lattices in general position
(incommensurate: no two order combinations at the same frequency) this is the coherent retinal intensity's spectrum
(with ``Scene(band=...)``: of the band-limited render, harmonics tapered as the render synthesises them); commensurate designs (one lattice a rational multiple of another) merge
components that are counted apart here. ``m`` with two or more nonzero layers ``m_k`` are the moiré; a single
nonzero ``m_k`` is a layer's own structure (excluded from the visibility).

The structure is static and the values smooth, so it is a function for gradient descent: the pupil's edge is soft
(the eye's ``pupil_edge``, or the window's pupil pixel where that is wider: a component crossing the pupil fades in,
as in the render, instead of jumping; :func:`eye_transfer`); the last layer's partner orders are re-anchored with the traced
parameters inside a window that always holds the whole pupil disc (an order leaves the window only where its
amplitude is zero). Each result comes with a second one from a finer selection; their difference is the reported
figure's estimated truncation error.

A viewing angle ``(θ, φ)`` is taken to first order in the geometry: each layer's lattice is foreshortened into the
eye's frame (the orthographic projection at the window's centre), the light crosses the gaps obliquely (the carrier
``sin θ / λ`` in the transfer function) and the perspective scale uses the distances along the line of sight.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._numerics import direction_cosine_root, expi, safe_sqrt, taper
from ..elements.aperture import pupil_spread, soft_disc
from ..eye.focus import residual_defocus
from ..layers.geometry import front_gap, stack_radii
from ..retina.view import eye_projection
from .selection import selection

__all__ = ["lattice_spectrum", "check_scene", "Spectrum", "Lattice", "lattice", "channel_amplitude", "gap_transfer",
           "eye_transfer"]


def check_scene(fn: str, scene) -> None:
    """Refuse, before any work, a scene the closed form does not describe."""
    _checks.scene(fn, scene)
    plan = scene.plan
    if plan.coherence != "coherent":
        raise ValueError(f"{fn}: scene.coherence: the closed-form moiré spectrum is for coherent scenes (the "
                         f"paper's model); got {plan.coherence!r}: measure the render instead (source='retina')")
    used = plan.layers
    if len(used) < 2:
        raise ValueError(f"{fn}: scene.layers: moiré needs two layers the light crosses; this scene renders "
                         f"{len(used)}")
    emitting = [k for k in used if scene.layers[k].emitter]
    if emitting != [used[-1]]:
        raise ValueError(f"{fn}: scene.layers: the closed form takes one emitter behind transmitting layers (a display "
                         f"under its cover layers); emitters here: {emitting} of layers {list(used)}: use "
                         f"source='retina'")
    curved = [k for k in used if scene.layers[k].surface is not None]
    if curved:
        panel = " (a curved panel: render_panel(scene) gives its local visibility map)" if plan.panel else ""
        raise ValueError(f"{fn}: scene.layers {curved}: curved layers have no single lattice frequency{panel}; use "
                         f"source='retina'")


@dataclass(frozen=True)
class Spectrum:
    """The moiré components of a scene's retinal intensity (traced arrays, one entry per component slot).

    Attributes:
        component: complex coefficients relative to the mean (``2 |component|`` is the contrast), summed over the lit
            channels; ``finer``: the same from the finer selection (the error estimate); ``converged``: with a band
            override, the unbanded result of the finer selection (else ``None``).
        frequency: front-plane frequencies ``(M, 2)`` (cycles/m, the eye's frame).
        moire: ``(M,)`` whether the slot is a moiré component (two or more layers involved).
        orders: ``(M, 2N)`` the layers' orders (whole numbers as floats; traced for the last layer).
    """

    component: jax.Array
    finer: jax.Array
    converged: jax.Array | None
    frequency: jax.Array
    moire: jax.Array
    orders: jax.Array


jax.tree_util.register_dataclass(Spectrum, data_fields=["component", "finer", "converged", "frequency", "moire",
                                                        "orders"], meta_fields=[])


def lattice_spectrum(scene, *, fn: str = "visibility", band: float | None = None) -> Spectrum:
    """The moiré components of the scene's coherent retinal intensity (module docstring), as a :class:`Spectrum`;
    ``band`` (cycles/m) overrides ``scene.band`` (e.g. the render's, to see what its band leaves out)."""
    check_scene(fn, scene)
    lat = lattice(scene)
    sel = lat.sel
    # A band override tapers the harmonics as the render does; without a pupil the render's band is the model.
    band = band if band is not None else scene.band
    band = band if band is not None else (scene.plan.band if scene.eye.pupil_diameter is None else None)
    variants = [False] + ([True] if band is not None else [])
    sums = {v: [0.0, 0.0, 0.0, 0.0] for v in variants}  # reported, finer components; reported, finer DC
    pair_index = _pair_index(sel, lat.anchor, lat.f_delta, lat.anchor_of)
    extra_offset = jnp.asarray(np.where(sel.pair_coarse, 0, sel.components).astype(np.int32))[:, None, None]
    coarse_combos = jnp.asarray(sel.combo_coarse)
    for i in lat.channels:
        amps = channel_amplitude(scene, lat, i, [band if banded else None for banded in variants])
        for banded, amp in zip(variants, amps):
            prod = amp[sel.pair_s][:, :, None] * jnp.conj(amp[sel.pair_t])[:, None, :]  # (Q, W, W)
            # One scatter for both levels: the pairs only in the finer level go to a second half.
            both = jnp.zeros(2 * sel.components, lat.cd).at[pair_index + extra_offset].add(prod)
            reported = both[: sel.components]
            finer = reported + both[sel.components:]
            power = jnp.real(amp) ** 2 + jnp.imag(amp) ** 2  # smooth at amp = 0 (|z| is not)
            acc = sums[banded]
            acc[0], acc[1] = acc[0] + reported, acc[1] + finer
            acc[2] = acc[2] + jnp.sum(jnp.where(coarse_combos[:, None], power, 0))
            acc[3] = acc[3] + jnp.sum(power)

    frequency, moire, orders = _components(sel, lat.f_delta, lat.anchor_of, lat.recip_w, lat.projection, lat.rd)
    reported = sums[False][0] / sums[False][2]
    finer = sums[False][1] / sums[False][3]
    if band is None:
        return Spectrum(reported, finer, None, frequency, moire, orders)
    return Spectrum(sums[True][0] / sums[True][2], sums[True][1] / sums[True][3], finer, frequency, moire, orders)


@dataclass(frozen=True)
class Lattice:
    """The plane-wave components of a scene's front-plane field (traced geometry shared by every channel): the
    selection ``sel``, the front combinations' frequencies ``f_front`` ``(K, 2)`` and per layer ``front_g``, the
    last layer's partner orders ``partner`` ``(K, W, 2)`` and frequencies ``g_last``, their sums ``total`` (layer
    frame; ``total @ projection.T`` in the eye's), the order differences' ``f_delta`` ``(U, 2)``, the lit
    ``channels`` and the constants of the geometry."""

    sel: object
    used: list
    rd: object
    cd: object
    radii: jax.Array
    projection: jax.Array
    window: tuple
    recip_w: jax.Array
    scale_w: jax.Array
    front_g: list
    f_front: jax.Array
    f_delta: jax.Array
    anchor: jax.Array
    partner: jax.Array
    g_last: jax.Array
    total: jax.Array
    channels: tuple
    anchor_of: object


def lattice(scene) -> Lattice:
    """The scene's :class:`Lattice` (its :func:`~wavemoire.moire.selection.selection` with the traced geometry)."""
    sel = selection(scene)
    plan = scene.plan
    used = list(plan.layers)
    n = len(used)
    rd = jnp.result_type(scene.distance)
    cd = jnp.result_type(rd, jnp.complex64)
    L = scene.distance
    theta, phi = scene.view_angle[0], scene.view_angle[1]
    radii = stack_radii(L, scene.gaps, jnp.cos(theta))  # along the line of sight
    projection = eye_projection(theta, phi)  # layer frame -> eye frame
    last = scene.layers[used[-1]]
    scale_w = L / radii[n - 1]
    lattice_w = last.pattern.lattice() * scale_w  # the last layer's lattice vectors on the front plane (columns)
    recip_w = last.pattern.reciprocal() / scale_w
    active = jnp.asarray(np.array(last.pattern.active_axes, float), rd)
    window = jnp.asarray(sel.window, rd)

    def anchor_of(f_front):
        return jax.lax.stop_gradient(jnp.round(-(f_front @ lattice_w)) * active[None])

    # Front-plane frequencies (layer frame) of every front combination and of every order difference.
    front_g = [None] * (n - 1)
    f_front = jnp.zeros((len(sel.combo), 2), rd)
    f_delta = jnp.zeros((len(sel.deltas), 2), rd)
    for j in range(n - 1):
        pattern = scene.layers[used[j]].pattern
        b = pattern.reciprocal() / (L / radii[j])
        front_g[j] = jnp.asarray(sel.front[j], rd)[sel.combo[:, j]] @ b.T
        f_front = f_front + front_g[j]
        f_delta = f_delta + jnp.asarray(sel.deltas[:, j], rd) @ b.T
    anchor = anchor_of(f_front)  # (K, 2)
    partner = anchor[:, None, :] + window[None]  # (K, W, 2) the last layer's orders
    g_last = partner @ recip_w.T
    total = f_front[:, None] + g_last  # (K, W, 2) layer frame
    channels = tuple(i for i, emitters in enumerate(plan.emitters) if emitters)
    return Lattice(sel=sel, used=used, rd=rd, cd=cd, radii=radii, projection=projection,
                   window=tuple(plan.window), recip_w=recip_w, scale_w=scale_w, front_g=front_g, f_front=f_front,
                   f_delta=f_delta, anchor=anchor, partner=partner, g_last=g_last, total=total, channels=channels,
                   anchor_of=anchor_of)


def channel_amplitude(scene, lat: Lattice, i: int, bands=(None,)) -> list[jax.Array]:
    """``A`` ``(K, W)`` of every plane-wave component of the front-plane field at wavelength ``i`` (module
    docstring), one per entry of ``bands``: the layers' coefficients (evaluated once; tapered at the band where it is
    not ``None``), the gaps' transfer and the eye's."""
    sel, used, rd, cd = lat.sel, lat.used, lat.rd, lat.cd
    n = len(used)
    L = scene.distance
    lam = jnp.asarray(scene.wavelengths[i], rd)
    last = scene.layers[used[-1]]
    channel = dict(scene.plan.emitters[i]).get(used[-1])
    coefficients = []
    for j in range(n - 1):
        layer = scene.layers[used[j]]
        orders = jnp.asarray(sel.front[j], rd)
        _, h = layer.coefficients(orders, lam, scale=L / lat.radii[j])
        coefficients.append(h[sel.combo[:, j]][:, None].astype(cd))
    _, h_last = last.coefficients(jnp.reshape(lat.partner, (-1, 2)), lam, channel=channel, scale=lat.scale_w)
    coefficients.append(jnp.reshape(h_last, (-1, len(sel.window))).astype(cd))
    return [_amplitude(scene, used, coefficients, lat.front_g, lat.g_last, lat.total, lat.projection, lam,
                       lat.radii, scene.view_angle[0], scene.view_angle[1], lat.window, cd, band) for band in bands]


def _box(sel):
    return 2 * sel.half[0] + 1, 2 * sel.half[1] + 1


def _pair_index(sel, anchor, f_delta, anchor_of):
    """Component slot of every pair's ``(W, W)`` block of partner-order pairs: the order difference ``Δ`` and the
    last layer's ``c_s - c_t`` relative to ``Δ``'s own anchor."""
    n0, n1 = _box(sel)
    shift = anchor[sel.pair_s] - anchor[sel.pair_t] - anchor_of(f_delta)[sel.pair_delta]  # (Q, 2), in {-1, 0, 1}
    shift = jnp.clip(shift, -1, 1)
    w = np.asarray(sel.window)
    rel = (w[:, None, :] - w[None, :, :])[None] + shift[:, None, None, :]  # (Q, W, W, 2)
    slot = (rel[..., 0] + sel.half[0]) * n1 + rel[..., 1] + sel.half[1]
    return (jnp.asarray(sel.pair_delta)[:, None, None] * (n0 * n1) + slot).astype(jnp.int32)


def _components(sel, f_delta, anchor_of, recip_w, projection, rd):
    """Frequencies (eye frame), moiré flags and orders of every component slot."""
    n0, n1 = _box(sel)
    r = np.stack(np.meshgrid(np.arange(n0) - sel.half[0], np.arange(n1) - sel.half[1], indexing="ij"),
                 axis=-1).reshape(-1, 2)
    last = anchor_of(f_delta)[:, None, :] + jnp.asarray(r, rd)[None]  # (U, R, 2)
    freq = (f_delta[:, None, :] + last @ recip_w.T) @ projection.T
    involved = jnp.asarray(sel.delta_layers)[:, None] + jnp.any(last != 0, axis=-1)
    u = len(sel.deltas)
    front = jnp.broadcast_to(jnp.asarray(sel.deltas.reshape(u, 1, -1), rd), (u, n0 * n1, sel.deltas[0].size))
    orders = jnp.concatenate([front, last], axis=-1)
    return (jnp.reshape(freq, (-1, 2)), jnp.reshape(involved >= 2, (-1,)),
            jnp.reshape(orders, (u * n0 * n1, -1)))


def gap_transfer(behind, carrier, root0, lam, z, cd):
    """The angular-spectrum transfer across a gap ``z`` (front-plane coordinates) of components ``behind`` (cycles/m,
    layer frame) riding on the oblique carrier ``carrier`` (``root0 = cos θ``), relative to the carrier's own:
    ``2π z (w(s0 + G) - w(s0))`` written as ``-2π (z/λ) λ² (2 s0·G + |G|²) / (sqrt(1 - λ²|s0 + G|²) + cos θ)``, so the
    large phase ``k z`` is never formed and subtracted (float32 keeps its accuracy; docs/precision.md); evanescent
    components do not reach the front (0)."""
    lead = lam**2 * jnp.sum(behind * (2 * carrier + behind), axis=-1)
    root, propagating = direction_cosine_root(lam**2 * jnp.sum((carrier + behind) ** 2, axis=-1))
    phase = -2 * jnp.pi * (z / lam) * lead / (root + root0)
    return jnp.where(propagating, expi(phase, cd), 0)


def eye_transfer(scene, f2, lam, window, cd):
    """The eye's coherent transfer at front-plane ``|F|² = f2`` (eye frame): the pupil at ``x2 = λ L F`` with its
    soft edge (:func:`~wavemoire.elements.aperture.soft_disc`), and the residual defocus phase ``π W λ L² |F|²``.

    The edge is the eye's ``pupil_edge``, or the pupil pixel of a window ``window`` (m, ``(Wy, Wx)`` or a scalar)
    where that is wider, as :func:`~wavemoire.elements.aperture.pupil_spread` sets it on the render's pupil grid
    (pitch ``λL/W``)."""
    L = scene.distance
    eye = scene.eye
    ll = lam * L
    out = expi(jnp.pi * _residual_defocus(scene, lam) * ll * L * f2, cd)
    if eye.pupil_diameter is None:
        return out
    wy, wx = np.broadcast_to(np.asarray(window, float), (2,))
    spread = pupil_spread(eye.pupil_edge, ll / wy, ll / wx)
    return out * soft_disc(ll**2 * f2, jnp.reshape(eye.pupil_diameter, ()) / 2, spread)


def _residual_defocus(scene, lam):
    eye = scene.eye
    return residual_defocus(scene.distance, jnp.reshape(eye.eye_length, ()), jnp.reshape(eye.focal_length, ()),
                            jnp.reshape(eye.defocus(lam), ()))


def _amplitude(scene, used, coefficients, front_g, g_last, total, projection, lam, radii, theta, phi, window, cd,
               band):
    """``A`` of every front combination and partner order ``(K, W)`` (module docstring)."""
    n = len(used)
    L = scene.distance
    amp = 1.0
    for j, h in enumerate(coefficients):
        if band is not None:
            g = g_last if j == n - 1 else front_g[j][:, None]
            h = h * taper(safe_sqrt(jnp.sum(g**2, axis=-1)), band)
        amp = amp * h
    # The light heads for the eye: a carrier s0 = sin θ / λ along the azimuth in the layer frame.
    carrier = jnp.reshape(jnp.sin(theta) / lam * jnp.stack([jnp.cos(phi), jnp.sin(phi)]), (1, 1, 2))
    root0 = jnp.cos(theta)  # sqrt(1 - λ² |s0|²)
    behind = g_last
    for j in range(n - 1, 0, -1):
        if j < n - 1:
            behind = behind + front_g[j][:, None]
        k = used[j - 1]
        z = front_gap(scene.gaps[k], radii[j - 1], radii[j], L)
        amp = amp * gap_transfer(behind, carrier, root0, lam, z, cd)
    f2 = jnp.sum((total @ projection.T) ** 2, axis=-1)
    return (amp * eye_transfer(scene, f2, lam, window, cd)).astype(cd)
