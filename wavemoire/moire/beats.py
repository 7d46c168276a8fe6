"""Moiré beats predicted from the layers' reciprocal lattices (Amidror), with the optics of the stack to first order:
the low frequencies that two layers make together and neither makes alone, and the retinal contrast of each.

Each layer's harmonics ``(G, h)`` are taken as they appear on the front plane (a layer at distance ``R`` from the
eye lens, projected towards it: ``G R / L``); ``h`` are the transmittance's coefficients (``t_bare + (t - t_bare)
c``) or the emitted field's. A pair of layers ``a`` (in front) and ``b`` makes field components at ``F = G_a + G_b``:

``A(F) = h_a h_b H(G_b; z_ab) H(F; z_a) P(F) × (the other layers' and the source's mean)``

with ``H(f; z) = exp(i2π z (sqrt(1/λ² - f²) - 1/λ))`` the propagation across the gaps between (front-plane
distances ``z``) and ``P`` the eye's coherent transfer (the pupil ``|F| <= D/(2λL)`` and the residual defocus phase
``exp(iπ W λ L² |F|²)``). Beating against the mean field ``M_0`` it gives the retinal intensity component
``I(F) = A(F) conj(M_0) + M_0 conj(A(-F))`` and the contrast ``2 |I(F)| / |M_0|²``: first order in the layers'
modulation, and it keeps what makes a phase layer visible (the propagation and defocus phases turn phase into
intensity) and what makes it invisible in focus (the two terms cancel). The render is exact; this ranks and
explains its peaks.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import equinox as eqx
import numpy as np

from .component import MoireComponent

__all__ = ["LayerSpectrum", "predicted_beats", "layer_harmonics"]


@dataclass(frozen=True)
class LayerSpectrum:
    """One layer's front-plane harmonics (``g`` (K, 2) cycles/m, ``h`` (K,) complex), whether it emits, its
    front-plane propagation distance to the front layer ``z`` (m) and its amplitude scale ``R/L``."""

    g: np.ndarray
    h: np.ndarray
    emitter: bool
    z: float
    scale: float

    @property
    def dc(self) -> complex:
        return complex(self.h[np.argmin(np.linalg.norm(self.g, axis=1))])


def _propagator(f, z, wavelength):
    f2 = np.sum(np.asarray(f) ** 2, axis=-1)
    return np.exp(2j * np.pi * z * (np.sqrt(np.maximum(1 / wavelength**2 - f2, 0)) - 1 / wavelength))


def predicted_beats(layers: list[LayerSpectrum], wavelength: float, cutoff: float, *, pupil_cutoff=None,
                    defocus_phase: float = 0.0, limit: int = 16) -> list[MoireComponent]:
    """The strongest beats (their first-order contrast and the pair of layers) below ``cutoff`` (cycles/m) between every pair of layers (module docstring).

    ``pupil_cutoff``: the eye's coherent cutoff (cycles/m, ``None``: no pupil); ``defocus_phase``: ``π W λ L²``
    (rad m², the eye's residual defocus phase per squared frequency). Frequencies a single layer has are left out.
    """
    n = len(layers)
    # The mean field on the front plane (back to front), and the mean each layer's light passes.
    m0, source = 0j, [None] * n
    for k in range(n - 1, -1, -1):
        lay = layers[k]
        m0 = lay.scale * lay.dc if lay.emitter else m0 * lay.dc
        source[k] = m0
    if abs(m0) == 0:
        return []

    def eye(f):
        p = np.exp(1j * defocus_phase * np.sum(f**2, axis=-1))
        if pupil_cutoff is not None:
            p = p * (np.linalg.norm(f, axis=-1) <= pupil_cutoff)
        return p

    singles = np.concatenate([lay.g for lay in layers])
    found, pairs = {}, {}  # per beat: its amplitude; the pair of layers whose harmonics make it most strongly
    for a in range(n):
        if layers[a].emitter:
            continue  # two emitters beat in the intensity (G_a - G_b), not through a product: not modelled here
        for b in range(a + 1, n):
            la, lb = layers[a], layers[b]
            ka, kb = np.linalg.norm(la.g, axis=1) > 0, np.linalg.norm(lb.g, axis=1) > 0
            ga, ha, gb, hb = la.g[ka], la.h[ka], lb.g[kb], lb.h[kb]
            f = (ga[:, None, :] + gb[None, :, :]).reshape(-1, 2)
            norm = np.linalg.norm(f, axis=1)
            ok = (norm > 0) & (norm < cutoff)
            if not np.any(ok):
                continue
            ia, ib = np.nonzero(ok.reshape(len(ga), len(gb)))
            f = f[ok]
            # b's harmonic carries b's own light (an emitter) or the mean light from behind (a transmittance);
            # the transmittances between and in front multiply their means.
            rest = lb.scale if lb.emitter else (source[b + 1] if b + 1 < n else 0.0)
            for k in [*range(a), *range(a + 1, b)]:
                if not layers[k].emitter:
                    rest *= layers[k].dc
            amp = (ha[ia] * hb[ib] * _propagator(gb[ib], lb.z - la.z, wavelength)
                   * _propagator(f, la.z, wavelength) * eye(f) * rest)
            weight = np.abs(ha[ia] * hb[ib])
            for fi, ai, wi in zip(f, amp, weight):
                key = tuple(np.round(fi, 6))
                found[key] = found.get(key, 0) + ai
                if wi > pairs.get(key, (-1.0, None))[0]:
                    pairs[key] = (wi, (a, b))
    out = []
    for key, a_plus in found.items():
        a_minus = found.get(tuple(np.round(-np.asarray(key), 6)), 0)
        f = np.asarray(key)
        if np.min(np.linalg.norm(singles - f, axis=1)) <= 1e-9 * np.linalg.norm(f):
            continue  # a harmonic of one layer alone
        if f[1] < 0 or (f[1] == 0 and f[0] < 0):
            continue  # one of each ±F
        contrast = 2 * abs(a_plus * np.conj(m0) + m0 * np.conj(a_minus)) / abs(m0) ** 2
        out.append((float(contrast), f, pairs[key][1]))
    # The pair of layers: recorded as the beats were made (the largest product of coefficients), not searched for.
    return [MoireComponent((float(f[0]), float(f[1])), c, layers=pair)
            for c, f, pair in sorted(out, key=lambda b: -b[0])[:limit]]


def layer_harmonics(scene, k, band, wavelength, channel, radius, distance):
    """Concrete front-plane harmonics ``(G (K, 2), coefficients (K,))`` of layer ``k``'s transmittance (or emitted
    field) at ``wavelength``, as rendered: a pattern at distance ``R`` appears on the front plane scaled by ``L/R``."""
    g, c = _series(scene.layers[k], float(band), float(wavelength), channel, float(distance / radius))
    return np.asarray(g), np.asarray(c)


@partial(eqx.filter_jit, donate="none")
def _series(layer, band, wavelength, channel, scale):
    # One compiled program per layer shape: eager, its dozen small operations would each compile (about 1 s per new
    # scene at construction).
    return layer.series(band, wavelength, channel=channel, scale=scale)
