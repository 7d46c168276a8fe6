"""The geometric (intensity-product) moiré model: the industry's baseline, in closed form.

Geometric optics sees a stack as the product of its layers' intensity transmittances: the emitter's intensity
``|p(x)|²`` times each transmitting layer's ``|t_k(x)|²`` in front of it (each projected on the front plane, as the
render draws it: a layer at distance ``R_k`` scaled by ``L / R_k``), blurred by the eye's incoherent point spread for
the emitter's plane (its defocus ``1/R_e - 1/L`` added). No light propagates between the layers, so the phase of a
thin film and the diffraction at its edges are not seen: the model of the touch-panel industry's moiré predictions
(products of sub-pixel transmittances weighted by a visual transfer function) and of ``render(model="geometric")``.

Each layer's intensity is a Fourier series on its lattice, ``|t_k|²`` with coefficients ``τ_k(n)`` (a fill ``c`` of 0
and 1 gives ``τ = |t_bare|² δ_n0 + (|t|² - |t_bare|²) c_n`` exactly; band-limited, as the render synthesises it, the
autocorrelation of the tapered amplitude series), so the retinal intensity's component at the order combination
``m = (m_0, ..., m_{N-1})`` is

``Î(m) = Π_k τ_k(m_k) · OTF(F(m))``,   ``F(m) = Σ_k G_k(m_k)``,

``OTF`` the eye's incoherent transfer for the emitter's plane (the autocorrelation of its coherent transfer, by a
quadrature over the pupil: :func:`otf`). The combinations kept are the front layers' orders whose coefficient
product, times an envelope of the last layer's, is above the tolerance (as the wave closed form's,
:mod:`wavemoire.moire.selection`), each with a static window of the last layer's orders around the one that brings
``F`` nearest DC (the anchor follows the traced parameters), wide enough to hold the OTF's support ``2 f_c``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ..color import shares as white_shares
from ..elements.aperture import pupil_spread
from ..layers.geometry import stack_radii
from .selection import (BANK_FACTOR, BANK_ORDERS, FINER, MARGIN, TAU_PER_RTOL, Digested, _bank,
                        _finest, coefficient_envelope, partner_window)
from .spectrum import Spectrum, check_scene, eye_transfer, frame, intensity_series

__all__ = ["geometric_spectrum", "GeometricSelection", "otf", "OTF_SPACING"]

OTF_SPACING = 0.5
"""The OTF quadrature's node spacing in widths of the pupil's soft edge (the trapezoid rule's error falls like
``exp(-2π² / OTF_SPACING²)``; a half grid gives the error estimate)."""


@dataclass(frozen=True, eq=False)
class GeometricSelection(Digested):
    """The static structure of the geometric closed form: the front combinations ``combo_orders`` ``(K, N-1, 2)``
    (one of each ``±m``) with their reported-level flags ``coarse``, the last layer's window ``window`` ``(W, 2)``,
    the OTF quadrature's nodes per axis ``nodes`` and the radius of the OTF's support ``radius`` (cycles/m)."""

    combo_orders: np.ndarray
    coarse: np.ndarray
    window: np.ndarray
    nodes: int
    radius: float
    tau: float
    digest: str

    @property
    def components(self) -> int:
        return len(self.combo_orders) * len(self.window)


_CACHE: dict = {}


def geometric_selection(scene) -> GeometricSelection:
    """The scene's :class:`GeometricSelection`, built from its concrete values and cached by their digest."""
    holder = scene.closed_form
    key = "geometric" + holder.key
    if key not in _CACHE:
        if len(_CACHE) > 64:
            _CACHE.pop(next(iter(_CACHE)))
        with jax.ensure_compile_time_eval():
            _CACHE[key] = _build(holder.scene, key)
    return _CACHE[key]


def _pupil(scene):
    """``(f_c, spread)`` in cycles/m at the longest lit wavelength (the narrowest OTF), or ``None`` without a pupil."""
    plan = scene.plan
    if scene.eye.pupil_diameter is None:
        return None
    lam = max(scene.wavelengths[i] for i, e in enumerate(plan.emitters) if e)
    ll = lam * float(np.asarray(scene.distance))
    wy, wx = plan.window
    spread = float(pupil_spread(scene.eye.pupil_edge, ll / wy, ll / wx)) / ll
    return float(np.asarray(scene.eye.pupil_diameter)) / (2 * ll), spread


def _build(scene, key) -> GeometricSelection:
    plan = scene.plan
    used = list(plan.layers)
    tau = scene.rtol * TAU_PER_RTOL
    fine = tau / FINER
    L = float(np.asarray(scene.distance))
    radii = stack_radii(L, np.asarray(scene.gaps, float))
    pupil = _pupil(scene)
    if pupil is None:  # every harmonic of the band-limited layers reaches the retina
        limit = scene.band if scene.band is not None else plan.band
        radius = len(used) * 1.05 * limit / min(L / r for r in radii[: len(used)])
        bank = 1.05 * limit / min(L / r for r in radii[: len(used)])
    else:
        fc, spread = pupil
        radius = 2 * (fc + MARGIN * spread)  # the OTF's support
        bank = max(BANK_FACTOR * fc, BANK_ORDERS * _finest(scene, used))
    banks = [_bank(scene, k, bank, L / radii[k]) for k in used]
    *fronts, (w_orders, w_g, w_mag) = banks
    envelope = coefficient_envelope(w_g, w_mag)

    idx = np.zeros((1, 0), int)
    bound = np.ones(1)
    freq = np.zeros((1, 2))
    for orders, g, mag in fronts:
        rel = mag / mag.max()
        keep = np.nonzero(rel >= fine)[0]
        cand = bound[:, None] * rel[None, keep]
        s, t = np.nonzero(cand >= fine)
        idx = np.concatenate([idx[s], keep[t][:, None]], axis=1)
        bound, freq = cand[s, t], freq[s] + g[keep[t]]
    bound = bound * envelope(np.hypot(freq[:, 0], freq[:, 1]) - radius)
    combo = np.stack([fronts[j][0][idx[:, j]] for j in range(len(fronts))], axis=1)  # (K, N-1, 2)
    flat = combo.reshape(len(combo), -1)
    nonzero = np.any(flat != 0, axis=1)
    first = flat[np.arange(len(flat)), np.argmax(flat != 0, axis=1)]
    keep = (bound >= fine) & (~nonzero | (first > 0))  # one of each ±m (the DC combination keeps both signs)
    combo, bound = combo[keep], bound[keep]
    order = np.argsort(-bound, kind="stable")
    combo, bound = combo[order], bound[order]

    window, _ = partner_window(scene.layers[used[-1]].pattern, L / radii[used[-1]], radius)
    if pupil is None:
        nodes = 1
    else:
        fc, spread = pupil
        nodes = 2 * math.ceil((fc + MARGIN * spread) / (OTF_SPACING * spread))
    return GeometricSelection(combo_orders=combo.astype(float), coarse=bound >= tau, window=window, nodes=nodes,
                              radius=radius, tau=tau, digest=key)


def otf(scene, frequency, lam, nodes: int, extra_defocus, cd):
    """``(OTF, half)``: the eye's incoherent transfer at front-plane ``frequency`` ``(..., 2)`` (eye frame) for a
    plane with residual defocus ``extra_defocus`` (dioptres) beyond the eye's: ``Σ_ν P(ν + F/2) P*(ν - F/2) /
    Σ_ν |P(ν)|²`` over a ``nodes x nodes`` grid covering the pupil disc (the trapezoid rule, spectrally accurate for
    the soft edge), and the same from the half grid (the error estimate). Without a pupil it is 1 (no blur but
    the defocus, which a sharp-focus geometric model leaves out)."""
    if scene.eye.pupil_diameter is None:
        one = jnp.ones(frequency.shape[:-1], frequency.dtype)
        return one, one
    rd = frequency.dtype
    edge = (jnp.reshape(scene.eye.pupil_diameter, ()) / 2 + MARGIN * jnp.reshape(scene.eye.pupil_edge, ()))
    reach = edge / (lam * scene.distance)  # cycles/m: the disc with its soft edge
    k = (np.arange(nodes) - nodes / 2 + 0.5) / (nodes / 2)  # (-1, 1), symmetric
    # The pupil is radial, so the product at -ν is the conjugate of that at ν: the half grid of ν's first
    # coordinate > 0 (rows i >= nodes/2) gives the real sum over the whole grid at half the work, each node standing
    # for itself and its mirror (n-1-i, n-1-j), of both parities the other: the even-even grid is its i + j even.
    i, j = np.meshgrid(np.arange(nodes // 2, nodes), np.arange(nodes), indexing="ij")
    nu = jnp.asarray(np.stack([k[i], k[j]], axis=-1).reshape(-1, 2), rd) * reach  # (Q/2, 2)
    even = jnp.asarray(((i + j) % 2 == 0).reshape(-1), rd)

    def pupil(f):
        return eye_transfer(scene, jnp.sum(f**2, axis=-1), lam, scene.plan.window, cd, extra_defocus)

    norm = jnp.abs(pupil(nu)) ** 2
    flat = jnp.reshape(frequency, (-1, 2))

    def one(f):
        prod = jnp.real(pupil(nu + f[None] / 2) * jnp.conj(pupil(nu - f[None] / 2)))
        return jnp.stack([jnp.sum(prod), jnp.sum(even * prod)])

    out = jax.lax.map(one, flat, batch_size=64)
    full = out[:, 0] / jnp.sum(norm)
    half = out[:, 1] / jnp.sum(even * norm)
    shape = frequency.shape[:-1]
    return jnp.reshape(full, shape), jnp.reshape(half, shape)


def geometric_spectrum(scene, *, fn: str = "visibility", band: float | None = None) -> Spectrum:
    """The moiré components of the scene's intensity-product model (module docstring) as a
    :class:`~wavemoire.moire.spectrum.Spectrum` (``finer``: a finer selection; ``half_nodes``: the OTF from half
    its quadrature nodes); ``band`` (cycles/m) tapers the layers as the render synthesises them."""
    check_scene(fn, scene)
    sel = geometric_selection(scene)
    plan = scene.plan
    used, n, rd, cd, L, radii, projection = frame(scene)
    band = band if band is not None else scene.band
    band = band if band is not None else (plan.band if scene.eye.pupil_diameter is None else None)
    last = scene.layers[used[-1]]
    scale_w = L / radii[n - 1]
    lattice_w = last.pattern.lattice() * scale_w
    recip_w = last.pattern.reciprocal() / scale_w
    active = jnp.asarray(np.array(last.pattern.active_axes, float), rd)
    K, W = len(sel.combo_orders), len(sel.window)

    f_front = jnp.zeros((K, 2), rd)
    front_orders = jnp.asarray(sel.combo_orders, rd)
    for j in range(n - 1):
        b = scene.layers[used[j]].pattern.reciprocal() / (L / radii[j])
        f_front = f_front + front_orders[:, j] @ b.T
    anchor = jax.lax.stop_gradient(jnp.round(-(f_front @ lattice_w)) * active[None])
    partner = anchor[:, None, :] + jnp.asarray(sel.window, rd)[None]  # (K, W, 2)
    freq = (f_front[:, None] + partner @ recip_w.T) @ projection.T  # (K, W, 2) eye frame
    orders = jnp.concatenate([jnp.broadcast_to(front_orders.reshape(K, 1, -1), (K, W, 2 * (n - 1))), partner],
                             axis=-1)
    involved = jnp.sum(jnp.any(front_orders != 0, axis=-1), axis=-1)[:, None] + jnp.any(partner != 0, axis=-1)
    moire = jnp.reshape(involved >= 2, (-1,))
    coarse = jnp.asarray(np.repeat(sel.coarse, W))
    channels = tuple(i for i, emitters in enumerate(plan.emitters) if emitters)
    shares = white_shares(fn, [scene.wavelengths[i] for i in channels])
    extra = 1 / radii[n - 1] - 1 / L  # the emitter's plane, as the render's geometric path focuses it
    variants = [None] + ([band] if band is not None else [])
    result = {}
    for v in variants:
        per, per_half = [], []
        for i in channels:
            lam = jnp.asarray(scene.wavelengths[i], rd)
            channel = dict(plan.emitters[i]).get(used[-1])
            amp = jnp.ones((K, W), cd)
            for j in range(n - 1):
                layer = scene.layers[used[j]]
                if not layer.transmits:
                    continue
                tau = intensity_series(layer, front_orders[:, j], lam, None, L / radii[j], v, rd, cd)
                dc = intensity_series(layer, jnp.zeros((1, 2), rd), lam, None, L / radii[j], v, rd, cd)[0]
                amp = amp * (tau / dc)[:, None]
            rho = intensity_series(last, jnp.reshape(partner, (-1, 2)), lam, channel, scale_w, v, rd, cd)
            rho0 = intensity_series(last, jnp.zeros((1, 2), rd), lam, channel, scale_w, v, rd, cd)[0]
            amp = amp * jnp.reshape(rho / rho0, (K, W))
            transfer, half = otf(scene, freq, lam, sel.nodes, extra, cd)
            per.append(jnp.reshape(amp * transfer, (-1,)))
            per_half.append(jnp.reshape(amp * half, (-1,)))
        result[v] = (jnp.stack(per), jnp.stack(per_half))
    w = jnp.asarray(shares, rd)
    top = variants[-1]
    per, per_half = result[top]
    reported_per = jnp.where(coarse[None], per, 0)
    component = jnp.tensordot(w, reported_per, axes=1)
    finer = jnp.tensordot(w, per, axes=1)
    half = jnp.tensordot(w, jnp.where(coarse[None], per_half, 0), axes=1)
    converged = jnp.tensordot(w, result[None][0], axes=1) if band is not None else None
    return Spectrum(component, finer, converged, half, reported_per, jnp.reshape(freq, (-1, 2)), moire,
                    jnp.reshape(orders, (K * W, -1)))
