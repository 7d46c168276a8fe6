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
from ..color import shares as white_shares
from .selection import selection

__all__ = ["lattice_spectrum", "check_scene", "Spectrum", "Lattice", "lattice", "channel_amplitude", "gap_transfer",
           "eye_transfer"]


def check_scene(fn: str, scene) -> None:
    """Refuse, before any work, a scene the closed form does not describe."""
    _checks.scene(fn, scene)
    plan = scene.plan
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
    if plan.coherence != "coherent" and not all(scene.layers[used[-1]].pattern.active_axes):
        raise ValueError(f"{fn}: scene.layers[{used[-1]}]: the incoherent closed form integrates the emitter's "
                         f"directions over its reciprocal cell, which needs an emitter periodic along both axes (a "
                         f"pixel lattice); a line-grating emitter has none along its lines: use source='retina' or "
                         f"coherence='coherent'")


@dataclass(frozen=True)
class Spectrum:
    """The moiré components of a scene's retinal intensity (traced arrays, one entry per component slot).

    Attributes:
        component: complex coefficients relative to the mean (``2 |component|`` is the contrast): a single
            channel's, or the lit channels' weighted by their share of a white screen's luminance (each relative to
            its own mean, :func:`~wavemoire.color.luminance_shares`); ``finer``: the same from the finer selection
            (the error estimate); ``converged``: with a band override, the unbanded result of the finer selection
            (else ``None``); ``half_nodes``: the incoherent models' same from half the emitter directions per axis
            (the quadrature's error estimate; else ``None``).
        channels: ``(C, M)`` each lit channel's ``component`` (relative to its own mean).
        frequency: front-plane frequencies ``(M, 2)`` (cycles/m, the eye's frame).
        moire: ``(M,)`` whether the slot is a moiré component (two or more layers involved).
        orders: ``(M, 2N)`` the layers' orders (whole numbers as floats; traced for the last layer).
    """

    component: jax.Array
    finer: jax.Array
    converged: jax.Array | None
    half_nodes: jax.Array | None
    channels: jax.Array
    frequency: jax.Array
    moire: jax.Array
    orders: jax.Array


jax.tree_util.register_dataclass(Spectrum, data_fields=["component", "finer", "converged", "half_nodes", "channels",
                                                        "frequency", "moire", "orders"], meta_fields=[])


def lattice_spectrum(scene, *, fn: str = "visibility", band: float | None = None) -> Spectrum:
    """The moiré components of the scene's retinal intensity (module docstring), as a :class:`Spectrum`; ``band``
    (cycles/m) overrides ``scene.band`` (e.g. the render's, to see what its band leaves out). Coherent scenes: the
    autocorrelation of the front-plane field's plane waves; incoherent (and partial: its expectation) ones: the
    same integrated over the directions the emitter's points radiate in (:func:`emitter_directions`)."""
    check_scene(fn, scene)
    lat = lattice(scene)
    sel = lat.sel
    # A band override tapers the harmonics as the render does; without a pupil the render's band is the model.
    band = band if band is not None else scene.band
    band = band if band is not None else (scene.plan.band if scene.eye.pupil_diameter is None else None)
    variants = [False] + ([True] if band is not None else [])
    bands = [band if banded else None for banded in variants]
    shares = white_shares(fn, [scene.wavelengths[i] for i in lat.channels])
    if sel.nodes == (1, 1):
        sums = _sums(scene, lat, bands)
        half = None
    else:
        u, even = emitter_directions(sel.nodes, lat.rd)

        @jax.checkpoint  # reverse mode recomputes each direction's pair products instead of storing them all
        def step(carry, x):
            total, subset = carry
            s = _sums(scene, lattice(scene, tilt=x[0]), bands)
            return (jax.tree.map(jnp.add, total, s), jax.tree.map(lambda a, b: a + x[1] * b, subset, s)), None

        zero = jax.tree.map(jnp.zeros_like, jax.eval_shape(lambda: _sums(scene, lattice(scene, tilt=u[0]), bands)))
        (sums, half), _ = jax.lax.scan(step, (zero, zero), (u, even))

    frequency, moire, orders = _components(sel, lat.f_delta, lat.anchor_of, lat.recip_w, lat.projection, lat.rd)
    if sel.nodes != (1, 1):
        # The emitter's intensity harmonic at each component's last-layer order; the mean intensity exactly: each
        # combination's light, integrated over the emitter's directions, fills the pupil alike (the DC
        # combination's, ``q``), so the mean is that times the layers' mean intensities (Parseval) and not only
        # the kept combinations' (light diffracted to high orders by sharp edges still reaches the eye from other
        # points of the emitter).
        last = scene.layers[lat.used[-1]]
        zero = jnp.zeros((1, 2), lat.rd)
        for v, b in enumerate(bands):
            for c, i in enumerate(lat.channels):
                lam = jnp.asarray(scene.wavelengths[i], lat.rd)
                channel = dict(scene.plan.emitters[i]).get(lat.used[-1])
                rho = intensity_series(last, jnp.concatenate([orders[:, -2:], zero]), lam, channel, lat.scale_w, b,
                                       lat.rd, lat.cd)
                mean, h0 = rho[-1], 1.0  # the mean intensity; the undiffracted combination's coefficients
                for j in range(len(lat.used) - 1):
                    layer = scene.layers[lat.used[j]]
                    scale = scene.distance / lat.radii[j]
                    mean = mean * intensity_series(layer, zero, lam, None, scale, b, lat.rd, lat.cd)[0]
                    _, h = layer.coefficients(zero, lam, scale=scale)
                    h0 = h0 * (jnp.real(h[0]) ** 2 + jnp.imag(h[0]) ** 2)
                for acc in (sums, half):
                    r = acc[v][c]
                    dc = jnp.real(mean) * r[4] / h0
                    acc[v][c] = [r[0] * rho[:-1], r[1] * rho[:-1], dc, dc]

    def combine(v, i):  # (luminance-weighted component, per-channel components) of variant v, sum i
        per = jnp.stack([v[c][i] / v[c][2 + i] for c in range(len(shares))])
        return jnp.tensordot(jnp.asarray(shares, lat.rd), per, axes=1), per

    top = len(variants) - 1  # the band's variant where there is one
    reported, per = combine(sums[top], 0)
    finer = combine(sums[top], 1)[0]
    converged = combine(sums[0], 1)[0] if band is not None else None
    coarse = combine(half[top], 0)[0] if half is not None else None
    return Spectrum(reported, finer, converged, coarse, per, frequency, moire, orders)


def emitter_directions(nodes: tuple[int, int], dtype) -> tuple[jax.Array, jax.Array]:
    """The emitter's plane-wave directions of the incoherent quadrature: ``u`` ``(n0 n1, 2)`` in the emitter's
    reciprocal-lattice coordinates, a uniform ``n0 x n1`` grid of its cell (the integrand, summed over the emitter's
    orders, is periodic on the reciprocal lattice: the trapezoid rule, spectrally accurate once the grid resolves the
    pupil's soft edge), and ``even`` ``(n0 n1,)``: 1 on the half grid (every other node per axis), whose sum is the
    embedded error estimate."""
    n0, n1 = nodes
    i, j = np.meshgrid(np.arange(n0), np.arange(n1), indexing="ij")
    u = np.stack([(i - n0 // 2) / n0, (j - n1 // 2) / n1], axis=-1).reshape(-1, 2)
    even = (((i - n0 // 2) % 2 == 0) & ((j - n1 // 2) % 2 == 0)).reshape(-1)
    return jnp.asarray(u, dtype), jnp.asarray(even, dtype)


def intensity_series(layer, orders, lam, channel, scale, band, rd, cd):
    """``τ`` at ``orders`` ``(M, 2)`` (static or traced): the Fourier coefficients of a layer's intensity
    transmittance ``|t|²`` (or an emitter's intensity ``|p|²``) at wavelength ``lam``. A fill of 0 and 1 is its own
    square, so ``τ = |t_bare|² δ_n0 + (|t|² - |t_bare|²) c_n`` (an emitter's ``ρ = c``) exactly; band-limited
    (``band``, cycles/m, the layer seen at ``scale`` on the front plane), the autocorrelation of its tapered
    amplitude series, as the render synthesises and squares it."""
    zero = jnp.all(orders == 0, axis=-1)
    if band is None:
        _, c = layer.pattern.coefficients(orders, channel=channel if layer.emitter else None)
        if layer.emitter:
            return c.astype(cd)
        t, tb = layer.material.transmission(lam), layer.material.bare(lam)
        t2, tb2 = jnp.abs(t) ** 2, jnp.abs(tb) ** 2
        return ((t2 - tb2) * c + jnp.where(zero, tb2, 0)).astype(cd)

    def tapered(o):
        g, h = layer.coefficients(o, lam, channel=channel, scale=scale)
        return (h * taper(safe_sqrt(jnp.sum(g**2, axis=-1)), band)).astype(cd)

    # Σ_a h(a) conj(h(a - n)) over the band's static orders: the harmonics on their order grid, autocorrelated by
    # FFT on a grid of 4 A + 1 a side (no wrap-around), read at the (whole-number) orders asked for.
    a = np.asarray(layer.pattern.band_orders(band, scale=scale), int)
    reach = np.max(np.abs(a), axis=0)
    size = tuple(int(4 * r + 1) for r in reach)
    grid = jnp.zeros(size, cd).at[a[:, 0] % size[0], a[:, 1] % size[1]].set(tapered(jnp.asarray(a, rd)))
    spectrum = jnp.fft.fft2(grid)
    corr = jnp.fft.ifft2(spectrum * jnp.conj(spectrum))
    n = jax.lax.stop_gradient(jnp.round(orders)).astype(jnp.int32)
    inside = jnp.all(jnp.abs(n) <= 2 * jnp.asarray(reach)[None], axis=-1)
    return jnp.where(inside, corr[n[:, 0] % size[0], n[:, 1] % size[1]], 0).astype(cd)


def _sums(scene, lat, bands) -> list:
    """Per variant (band), per lit channel: ``[reported, finer, reported DC, finer DC]`` (unnormalised); for
    incoherent light also the undiffracted combination's power (``[.., p0]``)."""
    sel = lat.sel
    zero = np.nonzero(~np.any(sel.combo_orders.reshape(len(sel.combo), -1) != 0, axis=1))[0]

    def dc_power(power, i, band):
        return [] if sel.nodes == (1, 1) else [jnp.sum(power[zero[0]])]

    correlate = _pair_correlation(sel, lat)
    coarse_combos = jnp.asarray(sel.combo_coarse)
    out = [[] for _ in bands]
    for i in lat.channels:
        amps = channel_amplitude(scene, lat, i, bands)
        for v, amp in enumerate(amps):
            both = correlate(amp)  # the pairs only in the finer level in a second half
            reported = both[: sel.components]
            power = jnp.real(amp) ** 2 + jnp.imag(amp) ** 2  # smooth at amp = 0 (|z| is not)
            out[v].append([reported, reported + both[sel.components:],
                           jnp.sum(jnp.where(coarse_combos[:, None], power, 0)), jnp.sum(power)]
                          + dc_power(power, i, bands[v]))
    return out


@dataclass(frozen=True)
class Lattice:
    """The plane-wave components of a scene's front-plane field (traced geometry shared by every channel): the
    selection ``sel``, the front combinations' frequencies ``f_front`` ``(K, 2)`` and per layer ``front_g``, the
    last layer's partner orders ``partner`` ``(K, W, 2)`` and frequencies ``g_last``, their sums ``total`` (layer
    frame; ``total @ projection.T`` in the eye's), the order differences' ``f_delta`` ``(U, 2)``, the lit
    ``channels``, the emitter's tilt ``shift`` (cycles/m; zero for coherent light) and the constants of the
    geometry."""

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
    shift: jax.Array


def frame(scene):
    """``(used, n, rd, cd, L, radii, projection)``: the rendered layers and their count, the real and complex dtypes,
    the viewing distance, the layers' distances along the line of sight and the projection of the layer frame into
    the eye's (traced)."""
    used = list(scene.plan.layers)
    rd = jnp.result_type(scene.distance)
    theta, phi = scene.view_angle[0], scene.view_angle[1]
    radii = stack_radii(scene.distance, scene.gaps, jnp.cos(theta))
    return (used, len(used), rd, jnp.result_type(rd, jnp.complex64), scene.distance, radii,
            eye_projection(theta, phi))


def lattice(scene, tilt=None) -> Lattice:
    """The scene's :class:`Lattice` (its :func:`~wavemoire.moire.selection.selection` with the traced geometry);
    ``tilt`` ``(2,)``: the emitter's light leaves it tilted by ``tilt`` in its reciprocal-lattice coordinates (the
    incoherent quadrature's direction, :func:`emitter_directions`): every component's frequency is shifted by it and
    the last layer's partners re-anchored around the shifted frequencies."""
    sel = selection(scene)
    plan = scene.plan
    used, n, rd, cd, L, radii, projection = frame(scene)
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
    shift = jnp.zeros(2, rd) if tilt is None else jnp.asarray(tilt, rd) @ recip_w.T  # cycles/m, layer frame
    anchor = anchor_of(f_front + shift[None])  # (K, 2)
    partner = anchor[:, None, :] + window[None]  # (K, W, 2) the last layer's orders
    g_last = partner @ recip_w.T
    total = f_front[:, None] + g_last + shift[None, None]  # (K, W, 2) layer frame: the frequencies arriving at the eye
    channels = tuple(i for i, emitters in enumerate(plan.emitters) if emitters)
    return Lattice(sel=sel, used=used, rd=rd, cd=cd, radii=radii, projection=projection,
                   window=tuple(plan.window), recip_w=recip_w, scale_w=scale_w, front_g=front_g, f_front=f_front,
                   f_delta=f_delta, anchor=anchor, partner=partner, g_last=g_last, total=total, channels=channels,
                   anchor_of=anchor_of, shift=shift)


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
    if sel.nodes == (1, 1):
        _, h_last = last.coefficients(jnp.reshape(lat.partner, (-1, 2)), lam, channel=channel, scale=lat.scale_w)
        coefficients.append(jnp.reshape(h_last, (-1, len(sel.window))).astype(cd))
    else:  # incoherent: every direction carries the emitter's light; its intensity enters per component
        coefficients.append(jnp.ones(lat.partner.shape[:2], cd))
    return [_amplitude(scene, used, coefficients, lat.front_g, lat.g_last, lat.total, lat.projection, lam,
                       lat.radii, scene.view_angle[0], scene.view_angle[1], lat.window, cd, band, lat.shift,
                       sel.nodes != (1, 1)) for band in bands]


def _pair_correlation(sel, lat):
    """``amp (K, W) -> (2 C,)``: every pair's ``Σ A_s(w1) conj(A_t(w2))`` summed into its component slots, the pairs
    of the reported level in the first ``C`` (:attr:`Selection.components`) and the rest in the second.

    A pair's products land in the box of its order difference ``Δ`` at the last layer's order difference
    ``(c_s + w1) - (c_t + w2)`` (``c`` the combinations' anchors) relative to ``Δ``'s own anchor: a cross-correlation
    over the last layer's orders. The box (``2 half + 1`` a side) holds every such difference (``|w1 - w2|`` up to
    the window's span, the anchors' offset one order), so on its periodic grid nothing wraps and the correlation is
    exact as a product of discrete Fourier transforms: each combination's amplitudes are transformed once (a
    ``(W, R)`` matrix, its anchor a phase), the pairs' products are summed per ``Δ`` (``Q x R`` products, ``R`` the
    box's size, instead of ``Q x W²``) and each ``Δ``'s sum is transformed back. The anchors' phases are unit roots
    taken from a table by their whole-number orders, exactly."""
    n0, n1 = sel.box
    u = len(sel.deltas)
    k = np.stack(np.meshgrid(np.arange(n0) / n0, np.arange(n1) / n1, indexing="ij"), axis=-1).reshape(-1, 2)
    dft = jnp.asarray(np.exp(-2j * np.pi * (np.asarray(sel.window, float) @ k.T)), lat.cd)  # (W, R)
    # The pairs sorted by their slot block (Δ, or Δ of the finer level), a static order.
    block = np.where(sel.pair_coarse, sel.pair_delta, u + sel.pair_delta)
    order = np.argsort(block, kind="stable")
    s, t, block = sel.pair_s[order], sel.pair_t[order], jnp.asarray(block[order])

    def turns(orders):  # (M, R): exp(-2πi k·a) at whole-number orders a (M, 2), unit roots of the box by table
        a = jax.lax.stop_gradient(jnp.round(orders)).astype(jnp.int32)
        roots = [jnp.asarray(np.exp(-2j * np.pi * np.arange(m) / m), lat.cd)[
            (a[:, j, None] * jnp.arange(m, dtype=jnp.int32)[None]) % m] for j, m in enumerate((n0, n1))]
        return jnp.reshape(roots[0][:, :, None] * roots[1][:, None, :], (len(orders), n0 * n1))

    start = turns(lat.anchor)  # (K, R) each combination's partner orders start at its anchor
    corner = turns(jnp.asarray(sel.half, lat.rd)[None] - lat.anchor_of(lat.f_delta))  # (U, R) slot 0 of Δ's box
    corner = jnp.concatenate([corner, corner])

    def correlate(amp):
        f = (amp @ dft) * start
        summed = jax.ops.segment_sum(f[s] * jnp.conj(f[t]), block, num_segments=2 * u, indices_are_sorted=True)
        return jnp.reshape(jnp.fft.ifft2(jnp.reshape(summed * corner, (2 * u, n0, n1))), (-1,))

    return correlate


def _components(sel, f_delta, anchor_of, recip_w, projection, rd):
    """Frequencies (eye frame), moiré flags and orders of every component slot."""
    n0, n1 = sel.box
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


def eye_transfer(scene, f2, lam, window, cd, extra_defocus=0.0):
    """The eye's coherent transfer at front-plane ``|F|² = f2`` (eye frame): the pupil at ``x2 = λ L F`` with its
    soft edge (:func:`~wavemoire.elements.aperture.soft_disc`), and the residual defocus phase ``π W λ L² |F|²``.

    The edge is the eye's ``pupil_edge``, or the pupil pixel of a window ``window`` (m, ``(Wy, Wx)`` or a scalar)
    where that is wider, as :func:`~wavemoire.elements.aperture.pupil_spread` sets it on the render's pupil grid
    (pitch ``λL/W``). ``extra_defocus`` (dioptres) is added to the eye's: a plane other than the front one (the
    geometric model's emitter plane)."""
    L = scene.distance
    eye = scene.eye
    ll = lam * L
    out = expi(jnp.pi * _residual_defocus(scene, lam, extra_defocus) * ll * L * f2, cd)
    if eye.pupil_diameter is None:
        return out
    wy, wx = np.broadcast_to(np.asarray(window, float), (2,))
    spread = pupil_spread(eye.pupil_edge, ll / wy, ll / wx)
    return out * soft_disc(ll**2 * f2, jnp.reshape(eye.pupil_diameter, ()) / 2, spread)


def _residual_defocus(scene, lam, extra=0.0):
    eye = scene.eye
    return residual_defocus(scene.distance, jnp.reshape(eye.eye_length, ()), jnp.reshape(eye.focal_length, ()),
                            jnp.reshape(eye.defocus(lam), ()) + extra)


def _amplitude(scene, used, coefficients, front_g, g_last, total, projection, lam, radii, theta, phi, window, cd,
               band, shift, incoherent):
    """``A`` of every front combination and partner order ``(K, W)`` (module docstring)."""
    n = len(used)
    L = scene.distance
    amp = 1.0
    for j, h in enumerate(coefficients):
        if band is not None and not (incoherent and j == n - 1):  # incoherent: the band is in the intensity
            g = g_last if j == n - 1 else front_g[j][:, None]
            h = h * taper(safe_sqrt(jnp.sum(g**2, axis=-1)), band)
        amp = amp * h
    # The light heads for the eye: a carrier s0 = sin θ / λ along the azimuth in the layer frame (and the emitter's
    # tilt of the incoherent quadrature).
    carrier = jnp.reshape(jnp.sin(theta) / lam * jnp.stack([jnp.cos(phi), jnp.sin(phi)]) + shift, (1, 1, 2))
    root0 = direction_cosine_root(lam**2 * jnp.sum(carrier**2))[0]  # sqrt(1 - λ² |s0|²): cos θ untilted
    behind = g_last
    for j in range(n - 1, 0, -1):
        if j < n - 1:
            behind = behind + front_g[j][:, None]
        k = used[j - 1]
        z = front_gap(scene.gaps[k], radii[j - 1], radii[j], L)
        amp = amp * gap_transfer(behind, carrier, root0, lam, z, cd)
    f2 = jnp.sum((total @ projection.T) ** 2, axis=-1)
    return (amp * eye_transfer(scene, f2, lam, window, cd)).astype(cd)
