"""Moiré beats predicted from the layers' reciprocal lattices (Amidror): the low frequencies that two layers make
together and neither makes alone.

A transmittance layer of harmonics ``(G_a, c_a)`` over an emitter of harmonics ``(G_b, e_b)`` gives the front-plane
field ``Σ c_a e_b exp(i2π (G_a + G_b)·x)``; its intensity beats at ``G_a + G_b`` against the mean field ``c_0 e_0``
with amplitude ``2 |c_0 e_0 c_a e_b|`` (first order in the beat). Each layer's harmonics are taken as they appear on
the front plane (a layer at distance ``R`` from the eye lens projected towards it: ``G R / L``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Beat", "predicted_beats"]


@dataclass(frozen=True)
class Beat:
    """A predicted moiré beat: frequency ``(fx, fy)`` (cycles/m, front plane), its period (m) and orientation (rad,
    of the beat's wave vector, in [0, π)), its first-order intensity amplitude relative to the mean intensity, and
    the two layers and harmonic orders that make it."""

    frequency: tuple[float, float]
    period: float
    orientation: float
    amplitude: float
    layers: tuple[int, int]


def predicted_beats(harmonics, cutoff: float, *, limit: int = 8) -> list[Beat]:
    """The strongest beats below ``cutoff`` (cycles/m) between every pair of layers.

    ``harmonics``: per layer, ``(frequencies (K, 2) front-plane cycles/m, coefficients (K,))`` (numpy, concrete).
    Frequencies that a single layer has (its own harmonics) are left out; so are beats of the zero order.
    """
    singles = np.concatenate([np.asarray(g) for g, _ in harmonics])
    out = []
    for a in range(len(harmonics)):
        ga, ca = (np.asarray(x) for x in harmonics[a])
        c0a = ca[np.argmin(np.linalg.norm(ga, axis=1))]
        for b in range(a + 1, len(harmonics)):
            gb, cb = (np.asarray(x) for x in harmonics[b])
            c0b = cb[np.argmin(np.linalg.norm(gb, axis=1))]
            keep_a = np.linalg.norm(ga, axis=1) > 0
            keep_b = np.linalg.norm(gb, axis=1) > 0
            f = ga[keep_a][:, None, :] + gb[keep_b][None, :, :]
            amp = 2 * np.abs(c0a * c0b * ca[keep_a][:, None] * cb[keep_b][None, :]) / max(abs(c0a * c0b) ** 2, 1e-300)
            f, amp = f.reshape(-1, 2), amp.ravel()
            norm = np.linalg.norm(f, axis=1)
            ok = (norm > 0) & (norm < cutoff)
            # Not a harmonic of either layer alone (to within a relative 1e-9).
            if singles.size:
                d = np.min(np.linalg.norm(f[ok][:, None, :] - singles[None], axis=-1), axis=1)
                ok_idx = np.nonzero(ok)[0][d > 1e-9 * np.maximum(norm[ok], 1.0)]
            else:
                ok_idx = np.nonzero(ok)[0]
            for i in ok_idx:
                fx, fy = f[i]
                angle = float(np.mod(np.arctan2(fy, fx), np.pi))
                out.append(Beat((float(fx), float(fy)), float(1 / norm[i]), angle, float(amp[i]), (a, b)))
    # Merge ±f (the same real beat) and sort by amplitude.
    merged = {}
    for beat in out:
        key = (round(beat.period, 12), round(beat.orientation, 9))
        if key not in merged or merged[key].amplitude < beat.amplitude:
            merged[key] = beat
    return sorted(merged.values(), key=lambda b: -b.amplitude)[:limit]
