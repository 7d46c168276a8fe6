"""Which combinations of the layers' harmonics reach the eye: the static structure of the closed-form moiré.

The front-plane field is a sum of plane waves over combinations ``i = (i_0, ..., i_{N-1})`` of the layers' lattice
orders, at ``F(i) = Σ_k G_k(i_k)``, with amplitude bounded by ``Π_k |h_k(i_k)|``; only ``|F(i)|`` below the eye's
cutoff ``f_c = D / (2 λ L)`` (plus the spread of the pupil's soft edge) reaches the retina. Box and line coefficients
fall only like ``1/(π n)`` per axis, so pairs of high orders of two layers land in the pupil and carry moiré: no fixed
band is converged. The selection keeps instead

* the front layers' order combinations ``(i_0, ..., i_{N-2})`` whose coefficient product, times an envelope of the
  last layer's coefficients at the frequency its partner orders must have (``|F_front| - f_c``), is above a
  tolerance ``τ`` relative to the DC product;
* for each, a window of the last layer's orders around the partner ``round(-F_front · a_j)`` (lattice coordinates)
  wide enough to hold the whole pupil disc wherever the parameters move it (the window is static, its anchor is
  computed with the traced parameters: the structure does not depend on their values);
* the pairs of combinations whose bounds multiply above ``τ_p = PAIR_RATIO τ`` (the intensity's components are
  sums of such pairs), with the front-order difference ``Δ`` in one half of the order space (the other half is the
  complex conjugate).

The selection is made at a ``FINER``-times smaller tolerance and every item says whether it belongs to the reported
level (tolerance ``τ``); the difference between the two levels' results is the reported figure's estimated
truncation error (an embedded pair: the figure from the coarser level, its error from the finer). ``τ = rtol · TAU_PER_RTOL`` (``Scene.rtol``). Built host-side from the
scene's concrete values when first needed and cached by content; a scene changed by ``eqx.tree_at`` keeps it.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import partial

import equinox as eqx
import jax
import numpy as np

from .. import _checks, _memory
from ..elements.aperture import pupil_spread
from ..layers.geometry import stack_radii
from ..layers.patterns import concrete_reciprocal

__all__ = ["Selection", "selection", "TAU_PER_RTOL", "PAIR_RATIO", "FINER", "BANK_FACTOR"]

TAU_PER_RTOL = 1.0 / 30
"""Coefficient-product tolerance per unit of ``rtol`` (calibrated on the default stack: ``benchmarks/accuracy.py``)."""
PAIR_RATIO = 0.1
"""Pair tolerance over the combination tolerance."""
FINER = 2.0
"""The finer level's tolerances are this many times smaller (the error estimate)."""
BANK_FACTOR = 64.0
"""Harmonics are examined up to this multiple of the eye's cutoff (far past any kept)..."""
BANK_ORDERS = 16
"""... and at least to this order of the layers' finest fundamental: a far viewer's pupil passes only the
lowest frequencies, yet the beats it sees pair the layers' high harmonics (the default stack's strongest, the ITO's
2nd and the PenTile's 5th, at 28.6 cycles/mm each, reach a 10 m viewer's 0.28 cycles/mm pupil band)."""
MARGIN = 4.0
"""The pupil disc is widened by this many widths of its soft edge (``spectrum.eye_transfer``): the transmittance
there is below 3e-5 (2e-7 with the default 0.2 mm edge of a 3 mm pupil)."""
MAX_BANK = 400_000
"""Most harmonics of one layer examined (a huge cell lowers the bank's band, and says so)."""

_CACHE: dict = {}


class Digested:
    """Equal and hashed by ``digest`` (the scene content it was built from) and its quadrature ``nodes`` (set by a
    module constant, which a study may change): a static structure that jit caches."""

    def _key(self):
        return self.digest, getattr(self, "nodes", None)

    def __hash__(self):
        return hash(self._key())

    def __eq__(self, other):
        return type(other) is type(self) and other._key() == self._key()


@dataclass(frozen=True, eq=False)
class Selection(Digested):
    """The static structure (numpy) of a scene's closed-form moiré (module docstring).

    Attributes:
        front: per front layer, its unique orders ``(K_k, 2)``.
        combo: ``(K, N-1)`` indices into ``front``: the kept front combinations; ``combo_orders`` ``(K, N-1, 2)``.
        combo_coarse: ``(K,)`` in the reported level (the rest only in the finer one).
        window: ``(W, 2)`` offsets of the last layer's orders around each combination's partner.
        pair_s, pair_t: ``(Q,)`` the combinations of each pair; ``pair_delta`` ``(Q,)`` index of its order
            difference in ``deltas`` ``(U, N-1, 2)``; ``pair_coarse`` ``(Q,)`` in the reported level.
        delta_layers: ``(U,)`` how many front layers the difference involves.
        half: ``(2,)`` half-size of the box of the last layer's order differences per ``Δ``.
        tau: the combination tolerance; ``bank``: the highest frequency examined (cycles/m); ``radius``: the
            pupil disc's radius with its margin (cycles/m, layer frame).
        nodes: the incoherent quadrature's emitter directions per reciprocal axis (``(1, 1)``: coherent light).
    """

    front: tuple
    combo: np.ndarray
    combo_orders: np.ndarray
    combo_coarse: np.ndarray
    window: np.ndarray
    pair_s: np.ndarray
    pair_t: np.ndarray
    pair_delta: np.ndarray
    pair_coarse: np.ndarray
    deltas: np.ndarray
    delta_layers: np.ndarray
    half: tuple[int, int]
    tau: float
    bank: float
    radius: float
    digest: str
    nodes: tuple[int, int] = (1, 1)

    @property
    def box(self) -> tuple[int, int]:
        """Shape of one ``Δ``'s box of last-layer order differences, ``2 half + 1`` a side."""
        return 2 * self.half[0] + 1, 2 * self.half[1] + 1

    @property
    def components(self) -> int:
        """Size of the component array: ``U`` differences times the box of last-layer differences."""
        return len(self.deltas) * math.prod(self.box)

    def work_bytes(self, itemsize: int = 16) -> float:
        """Peak bytes of one evaluation (:func:`wavemoire._memory.lattice_bytes`)."""
        return _memory.lattice_bytes(len(self.pair_s), math.prod(self.box), self.components, len(self.combo),
                                     len(self.window), itemsize)

    def describe(self) -> str:
        return (f"{len(self.combo)} front combinations x {len(self.window)} partner orders, {len(self.pair_s)} "
                f"pairs, tolerance {self.tau:.2g}, harmonics examined to {self.bank * 1e-3:.4g} cycles/mm")


def selection(scene) -> Selection:
    """The scene's :class:`Selection` (built from its concrete values on first use, then cached)."""
    holder = scene.closed_form
    if holder.value is None:
        key = holder.key
        if key not in _CACHE:
            if len(_CACHE) > 64:
                _CACHE.pop(next(iter(_CACHE)))
            with jax.ensure_compile_time_eval():  # host-side work on concrete values, even inside a trace
                _CACHE[key] = _build([holder.scene, *holder.variants], key)
        holder.value = _CACHE[key]
    return holder.value


class Holder:
    """A scene's lazily built selection, kept in a static field (hashed by the scene's content).

    ``variants``: concrete scenes of the same structure whose parameters a sweep or an optimisation will visit
    (:func:`~wavemoire.optimizer.sweep.widen`): the selection then keeps what any of them needs (each
    coefficient bound the largest over them, the pupil disc the widest)."""

    def __init__(self, scene, variants=()):
        self.scene = scene
        self.variants = tuple(variants)
        h = hashlib.sha256(scene.digest().encode())
        for v in self.variants:
            h.update(v.digest().encode())
        h.update(repr((NODE_SPACING, MIN_NODES, MAX_NODES)).encode())  # the incoherent quadrature's settings
        self.key = h.hexdigest()
        self.value = None

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return isinstance(other, Holder) and other.key == self.key

    def __repr__(self):
        return f"Holder({self.key[:12]})"


def _bank(scene, k, band, scale):
    """Layer ``k``'s orders ``(K, 2)``, front-plane frequencies (layer frame, nominal lattice) and the largest
    coefficient magnitude over the lit channels, up to ``band`` (cycles/m)."""
    layer = scene.layers[k]
    pattern = layer.pattern
    orders = pattern._orders(band * scale)
    if len(orders) > MAX_BANK:
        raise ValueError("bank")
    mags = 0.0
    for i, emitters in enumerate(scene.plan.emitters):
        if not emitters:
            continue
        channel = dict(emitters).get(k) if layer.emitter else None
        h = _layer_coefficients(layer, _checks.as_array(orders, float), _checks.as_array(scene.wavelengths[i], float),
                                channel, _checks.as_array(scale, float))
        mags = np.maximum(mags, np.abs(np.asarray(h)))
    a = np.asarray(pattern.nominal, float).reshape(2, 2)
    g = orders @ np.linalg.inv(a) / scale  # G = B n, B = inv(a).T; on the front plane / scale
    return orders, g, mags


@partial(eqx.filter_jit, donate="none")
def _layer_coefficients(layer, orders, wavelength, channel, scale):
    # One compiled program per layer structure and number of orders, the wavelength and scale traced: eager, the
    # series' small operations would each compile (about 60 programs, 1 s, for the default scene's selection).
    return layer.coefficients(orders, wavelength, channel=channel, scale=scale)[1]


def _geometry(scene):
    """``(L, radii, radius, band)`` of one scene: distances to the layers, the pupil disc's radius in the layer
    frame (with its margin) and the bank's band (cycles/m)."""
    plan = scene.plan
    used = list(plan.layers)
    values = {"distance": scene.distance, "gaps": scene.gaps, "pupil": scene.eye.pupil_diameter,
              "theta": _checks.host(scene.view_angle)[0]}
    v = {k: None if x is None else np.asarray(x, float) for k, x in values.items()}
    L = float(v["distance"])
    radii = stack_radii(L, v["gaps"])
    lam = min(scene.wavelengths[i] for i, e in enumerate(plan.emitters) if e)
    theta = float(v["theta"])
    if v["pupil"] is None:  # every combination of the band-limited harmonics reaches the retina
        limit = scene.band if scene.band is not None else plan.band
        band = 1.05 * limit / min(L / r for r in radii[: len(used)])
        return L, radii, len(used) * band / math.cos(theta), band
    fc = float(v["pupil"]) / (2 * lam * L)
    wy, wx = plan.window
    spread = float(pupil_spread(scene.eye.pupil_edge, lam * L / wy, lam * L / wx)) / (lam * L)  # cycles/m
    return L, radii, (fc + MARGIN * spread) / math.cos(theta), max(BANK_FACTOR * fc, BANK_ORDERS * _finest(scene, used))


def _finest(scene, used) -> float:
    """The longest reciprocal lattice vector (cycles/m) of the layers ``used``: what a bank reaches at the least."""
    return max(float(np.max(np.linalg.norm(concrete_reciprocal(scene.layers[k].pattern), axis=0))) for k in used)


def _build(scenes, key) -> Selection:
    scene = scenes[0]
    plan = scene.plan
    used = list(plan.layers)
    tau = scene.rtol * TAU_PER_RTOL
    geometry = [_geometry(s) for s in scenes]
    L, radii, _, band = geometry[0]
    radius = max(g[2] for g in geometry)
    for _ in range(12):
        try:
            banks = []
            for k in used:
                orders, g, mag = _bank(scene, k, band, L / radii[k])
                for other, (Lo, ro, _, _) in zip(scenes[1:], geometry[1:]):
                    mag = np.maximum(mag, _bank(other, k, band, Lo / ro[k])[2])
                banks.append((orders, g, mag))
            break
        except ValueError:
            band /= 2
    *fronts, (w_orders, w_g, w_mag) = banks
    last = scene.layers[used[-1]].pattern

    envelope = coefficient_envelope(w_g, w_mag)

    # Front combinations, pruned layer by layer with the remaining layers' bound 1.
    fine = tau / FINER
    incoherent = plan.coherence != "coherent"
    # Nothing below the combinations' own bound can pass below (incoherent: below the pairs' bound).
    level = PAIR_RATIO * fine if incoherent else fine
    idx = np.zeros((1, 0), int)
    bound = np.ones(1)
    freq = np.zeros((1, 2))
    for layer, (orders, g, mag) in enumerate(fronts):
        rel = mag / mag.max()
        keep = np.nonzero(rel >= level * 1e-3)[0]
        _require_combinations(layer, len(fronts), len(bound), len(keep))
        cand = bound[:, None] * rel[None, keep]
        s, t = np.nonzero(cand >= level)
        idx = np.concatenate([idx[s], keep[t][:, None]], axis=1)
        bound = cand[s, t]
        freq = freq[s] + g[keep[t]]
    if incoherent:
        # Every combination finds emitter directions that reach the pupil; a pair's moiré is bounded by the
        # emitter intensity's harmonic at their frequencies' difference, so a combination's strongest pair is with
        # itself (bound²) or with the undiffracted light (bound times that harmonic at its own frequency).
        own = bound
        bound = own * np.maximum(own, envelope(np.hypot(freq[:, 0], freq[:, 1]) - 2 * radius))
        keep = bound >= PAIR_RATIO * fine
        own = own[keep]
    else:
        bound = bound * envelope(np.hypot(freq[:, 0], freq[:, 1]) - radius)
        keep = bound >= fine
    idx, bound, freq = idx[keep], bound[keep], freq[keep]
    order = np.argsort(-bound, kind="stable")
    idx, bound, freq = idx[order], bound[order], freq[order]
    front = []
    combo = np.zeros_like(idx)
    for j, (orders, _, _) in enumerate(fronts):
        unique, inverse = np.unique(idx[:, j], return_inverse=True)
        front.append(orders[unique].astype(float))
        combo[:, j] = inverse.ravel()
    combo_orders = np.stack([front[j][combo[:, j]] for j in range(len(fronts))], axis=1).astype(int)
    coarse = bound >= (PAIR_RATIO * tau if incoherent else tau)

    # The window is around the anchor rounded from the (tilted) frequency: the residual holds either way.
    window, b = partner_window(last, L / radii[used[-1]], radius)
    active = np.array(last.active_axes)

    # Pairs of combinations.
    if incoherent:
        own = own[order]
        _require_combinations(len(fronts) - 1, len(fronts), len(own), len(own))
        diff = np.hypot(freq[:, None, 0] - freq[None, :, 0], freq[:, None, 1] - freq[None, :, 1])
        pair_bound = own[:, None] * own[None, :] * envelope(diff - 2 * radius)
        del diff
    else:
        pair_bound = bound[:, None] * bound[None, :]
    s, t = np.nonzero(pair_bound >= PAIR_RATIO * fine)
    delta = (combo_orders[s] - combo_orders[t]).reshape(len(s), -1)
    nonzero = np.any(delta != 0, axis=1)
    first = np.argmax(delta != 0, axis=1)
    positive = delta[np.arange(len(delta)), first] > 0
    keep = nonzero & positive
    s, t, delta = s[keep], t[keep], delta[keep]
    pair_coarse = coarse[s] & coarse[t] & (pair_bound[s, t] >= PAIR_RATIO * tau)
    del pair_bound
    deltas, pair_delta = np.unique(delta, axis=0, return_inverse=True)
    deltas = deltas.reshape(len(deltas), len(fronts), 2)
    layers = np.sum(np.any(deltas != 0, axis=2), axis=1)
    span = window.max(axis=0) - window.min(axis=0) if len(window) else np.zeros(2)
    half = tuple(int(x) + (1 if active[j] else 0) for j, x in enumerate(span))
    sel = Selection(front=tuple(front), combo=combo, combo_orders=combo_orders, combo_coarse=coarse,
                    window=window, pair_s=s, pair_t=t, pair_delta=pair_delta.ravel(), pair_coarse=pair_coarse,
                    deltas=deltas, delta_layers=layers, half=half, tau=tau, bank=band, radius=radius, digest=key,
                    nodes=_nodes(scene, b) if incoherent else (1, 1))
    require_fit("visibility", sel.work_bytes(), f"the closed-form moiré ({sel.describe()})",
                "raise rtol (fewer harmonic pairs), or " + PLANE_ROUTE)
    return sel


def coefficient_envelope(g, mag):
    """``envelope(f)``: the largest of a layer's coefficient magnitudes ``mag`` (relative to the largest) at or
    above the frequency ``f`` (its harmonics at ``g`` ``(K, 2)``, cycles/m): a bound for a partner that must lie at
    least ``f`` from DC."""
    f = np.hypot(g[:, 0], g[:, 1])
    srt = np.argsort(f)
    f_sorted, env_sorted = f[srt], np.maximum.accumulate(mag[srt][::-1])[::-1] / mag.max()

    def envelope(x):
        i = np.minimum(np.searchsorted(f_sorted, np.maximum(x, 0.0)), len(f_sorted) - 1)
        return env_sorted[i]

    return envelope


def partner_window(pattern, scale: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """``(window (W, 2), b)``: the static offsets of a last layer's orders around an anchor rounded to the nearest
    order (a residual of up to half a cell) whose frequency can lie within ``radius`` (cycles/m) of DC, and the
    layer's front-plane reciprocal vectors ``b`` (columns; the pattern seen at ``scale``)."""
    a = np.asarray(pattern.nominal, float).reshape(2, 2)
    b = np.linalg.inv(a).T / scale
    active = np.array(pattern.active_axes)
    corners = np.array([[u, v] for u in (-0.5, 0.5) for v in (-0.5, 0.5)]) * active
    residual = np.max(np.hypot(*(corners @ b.T).T))
    reach = [int(math.ceil((radius + residual) * np.linalg.norm(a[:, j]) * scale)) + 1 if active[j] else 0
             for j in range(2)]
    grid = np.stack(np.meshgrid(np.arange(-reach[0], reach[0] + 1), np.arange(-reach[1], reach[1] + 1),
                                indexing="ij"), axis=-1).reshape(-1, 2)
    return grid[np.hypot(*(grid @ b.T).T) <= radius + residual].astype(float), b


NODE_SPACING = 1.0
"""The incoherent quadrature's spacing of emitter directions, in widths of the pupil's soft edge (its erfc spread in
cycles/m): the trapezoid rule's error then falls like ``exp(-2π² / NODE_SPACING²)`` (``benchmarks/models.py``)."""
MIN_NODES = 4
"""At least this many directions per axis (the half grid of the error estimate has half)."""
MAX_NODES = 64


def _nodes(scene, b) -> tuple[int, int]:
    """Emitter directions per reciprocal axis of the last layer (front-plane vectors ``b``, columns) for the
    incoherent quadrature: the cell's extent along each axis over ``NODE_SPACING`` widths of the pupil's soft edge
    at the longest lit wavelength (the narrowest in cycles/m), even, between ``MIN_NODES`` and ``MAX_NODES``."""
    plan = scene.plan
    pupil = scene.eye.pupil_diameter
    if pupil is None:
        return (MIN_NODES, MIN_NODES)
    lam = max(scene.wavelengths[i] for i, e in enumerate(plan.emitters) if e)
    ll = lam * float(np.asarray(scene.distance))
    wy, wx = plan.window
    spread = float(pupil_spread(scene.eye.pupil_edge, ll / wy, ll / wx)) / ll  # cycles/m
    extent = np.linalg.norm(b, axis=0)  # the cell's width along each reciprocal axis
    n = [int(min(MAX_NODES, max(MIN_NODES, 2 * math.ceil(e / (2 * NODE_SPACING * spread))))) for e in extent]
    return (n[0], n[1])


PLANE_ROUTE = ("render on the plane route (route='plane'; route = \"plane\" in a scene file's [render]), which "
               "needs no closed form")
"""What a refusal of the closed form offers instead (the command line takes it by itself)."""

COMBINATION_BYTES = 48
"""Host bytes per candidate combination while the front layers' combinations are pruned (their bound, the indices
kept and their frequencies)."""


def _require_combinations(layer: int, layers: int, combinations: int, orders: int) -> None:
    """Refuse, before numpy allocates them, the candidate combinations of ``combinations`` kept so far with the next
    front layer's ``orders`` (a stack of many layers multiplies them layer by layer)."""
    require_fit("visibility", COMBINATION_BYTES * float(combinations) * orders,
                f"the closed form's {float(combinations) * orders:.3g} candidate combinations of the first "
                f"{layer + 1} of {layers} front layers' harmonics", "raise rtol (fewer combinations), or " + PLANE_ROUTE)


class ClosedFormTooLarge(ValueError):
    """The closed form of a scene, or its field synthesised on the lattice route's grid, does not fit in memory (a
    near viewer's wide pupil band: thousands of harmonic pairs, or of plane waves on a wide grid); the plane route
    renders the scene without it."""


def require_fit(fn: str, nbytes: float, what: str, change: str) -> None:
    """:func:`wavemoire._memory.require_memory`, refusing with :class:`ClosedFormTooLarge` (the command line then
    takes the plane route)."""
    try:
        _memory.require_memory(fn, nbytes, what, change)
    except ValueError as err:
        raise ClosedFormTooLarge(str(err)) from None
