"""The render plan: the front-plane grid, the band of pattern harmonics kept, the window, and what a scene does not
need (channels no emitter lights, layers no light crosses, zero gaps), decided from the scene's concrete geometry
before any work.

The rules (docs/layers.md):

* The eye passes object-side spatial frequencies up to the coherent cutoff ``f_c = D / (2 λ L)``. A layer's harmonic
  ``G`` reaches the pupil band only through a product with other layers' harmonics (the moiré beats ``G_a + G_b``),
  so harmonics are kept up to a band ``B`` (``Scene.band``, by default ``4 f_c`` at the shortest wavelength).
* The pitch makes the product of ``n`` layers (band ``n B``) fold nothing into the pupil band:
  ``1/dx >= n B + f_c``; on a given window the band is lowered to what its pitch carries. A band below ``f_c`` is
  refused (harmonics the pupil passes would be missing: wrong), below ``2 f_c`` warned about (beats of higher
  harmonics dropped: coarse).
* The window, when the planner chooses it, holds ``4`` periods of the slowest strong predicted beat (predicted
  contrast within 4x of the strongest; at least 32 widths of the eye's object-side point spread ``λ L / D``),
  rounded to a fast FFT length.
"""

from __future__ import annotations

import math
from functools import partial
from dataclasses import asdict, dataclass

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import _checks, _memory
from .._fft import fast_length
from .._sampling import warn
from ..color import RGB_WAVELENGTHS
from ..eye.sampling import _report
from .beats import Beat, LayerSpectrum, predicted_beats
from .patterns import COLOURS, PenTile

__all__ = ["Plan", "plan_render", "colour_of", "BAND_FACTOR", "WINDOW_PERIODS"]

BAND_FACTOR = 4.0
"""Harmonics kept up to this multiple of the eye's coherent cutoff, by default."""
WINDOW_PERIODS = 4
"""Periods of the strongest predicted beat in a window the planner chooses."""
MIN_WINDOW_PSF = 32
LATTICE_SAMPLING = 6.0
"""The lattice route's front-plane sampling rate, in multiples of the eye's cutoff: 1.5x the Nyquist rate of the
retinal intensity (band ``2 f_c``)."""
LATTICE_MARGIN = 8.0
"""The lattice route synthesises this many periods of the moiré filter's cutoff past every edge of the window, so
that the moiré image is filtered there without edge effects (``Retina.low``; measured in the tests: 2 % of the
default stack's moiré contrast at 7.3 periods)."""
MAX_SAMPLES = 4096
WORK_BUDGET = 1.0e9  # bytes of work arrays per batch of partial-coherence realizations


def colour_of(wavelength: float) -> str:
    """The display colour (``"red"``, ``"green"``, ``"blue"``) nearest a wavelength (m)."""
    return COLOURS[int(np.argmin(np.abs(np.asarray(RGB_WAVELENGTHS) - wavelength)))]


@dataclass(frozen=True)
class Plan:
    """What :func:`~wavemoire.render` computes for a scene, and what it leaves out (all SI; frequencies cycles/m on
    the front plane).

    Attributes:
        shape: front-plane (and retina) samples ``(ny, nx)``.
        pitch: front-plane sample pitch (m).
        retina_pitch: retina sample pitch ``pitch d / L`` (m).
        band: highest pattern harmonic kept (cycles/m, front plane) by the plane and surface routes; on the lattice
            route (harmonics chosen by what reaches the eye) the band the predicted beats were found in.
        cutoff: the eye's coherent cutoff ``D/(2λL)`` per wavelength (``None`` without a pupil).
        window: ``(height, width)`` of the front-plane window (m); ``window_chosen``: by the planner.
        layers: indices of the layers rendered (front to back).
        emitters: per wavelength, the ``(layer, channel)`` pairs that emit (``channel`` a colour for a PenTile,
            else ``None``); a wavelength without any is skipped.
        propagate: per gap between rendered layers, whether the field is propagated across it (not for zero gaps).
        periodic: gaps propagated circularly (a periodic window) rather than with zero padding.
        origin: ``(y, x)`` (m) of the window's centre sample on the front plane (a tile; ``(0, 0)`` on the axis).
        route: ``"lattice"``, ``"plane"`` or ``"surface"`` (see :class:`~wavemoire.Scene`).
        flat_sizes: on the surface route, per layer, the ``(height, width)`` (m) of the flat rectangle a flat layer
            is given (``None`` for a layer with its own surface).
        surface_uv: for the sampled methods, each curved layer's UVs as built (flattened; the texture is sampled
            over each face's UV box, which must be concrete), else ``None``.
        beats: the strongest predicted moiré beats (front plane), strongest first.
        low_frequency: beats below this (half the smallest layer fundamental) are moiré, not the layers' own
            structure.
        margin: samples synthesised past each edge of the window for the moiré image (lattice route; else 0).
        realizations, batch: partial-coherence realizations and how many run at once.
        computed, skipped: what is computed, and what is left out and why (one line each).
    """

    shape: tuple[int, int]
    pitch: float
    retina_pitch: float
    band: float
    cutoff: tuple[float | None, ...]
    window: tuple[float, float]
    window_chosen: bool
    layers: tuple[int, ...]
    emitters: tuple[tuple[tuple[int, str | None], ...], ...]
    propagate: tuple[bool, ...]
    periodic: bool
    origin: tuple[float, float]
    route: str
    flat_sizes: tuple[tuple[float, float] | None, ...]
    surface_uv: tuple[tuple[float, ...] | None, ...]
    beats: tuple[Beat, ...]
    low_frequency: float
    margin: int
    coherence: str
    realizations: int
    batch: int
    computed: tuple[str, ...]
    skipped: tuple[str, ...]

    def moire_error(self) -> dict:
        """What this plan's band leaves out of the moiré, from the closed form (for a coherent flat stack):
        ``{"route", "band", "visibility"`` (at the band, as the render synthesises the layers), ``"converged"`` (the
        scene's visibility to its ``rtol``), ``"error"`` (their difference, the render's estimated truncation error),
        ``"converged_error"`` (the converged figure's own estimate)``}``; on the lattice route (the closed form's
        own field) ``band`` is ``None`` and ``error`` the closed form's estimate; ``{"skipped": why}`` where the closed form
        does not describe the scene. The scene is the one the plan was made for (a scene changed since by
        ``eqx.tree_at`` shares the plan: use ``visibility(scene, band=scene.plan.band, error=True)`` for it).
        Evaluated on demand (a compiled closed form, about a second the first time)."""
        scene = getattr(self, "_scene", lambda: None)()
        if scene is None:
            raise ValueError("Plan.moire_error: the scene this plan was made for no longer exists")
        from ..moire.spectrum import check_scene
        from ..moire.visibility import visibility

        try:
            check_scene("Plan.moire_error", scene)
        except ValueError as err:
            return {"skipped": str(err)}
        if self.route == "lattice":  # the render is the closed form's field: its error is the closed form's own
            value, error = (float(x) for x in visibility(scene, error=True))
            return {"route": "lattice", "band": None, "visibility": value, "converged": value, "error": error,
                    "converged_error": error}
        banded, error = (float(x) for x in visibility(scene, band=self.band, error=True))
        converged, own = (float(x) for x in visibility(scene.rebuilt(band=None) if scene.band is not None else scene,
                                                       error=True))
        return {"route": self.route, "band": self.band, "visibility": banded, "converged": converged, "error": error,
                "converged_error": own}

    def as_dict(self) -> dict:
        """JSON-ready."""
        out = asdict(self)
        out["beats"] = [asdict(b) for b in self.beats]
        return out

    def __str__(self) -> str:
        lines = [f"front-plane grid {self.shape[0]} x {self.shape[1]} at {self.pitch * 1e6:.3f} um "
                 f"({self.window[0] * 1e3:.3f} x {self.window[1] * 1e3:.3f} mm, "
                 f"{'chosen by the planner' if self.window_chosen else 'given'}), retina pitch "
                 f"{self.retina_pitch * 1e6:.4f} um, " + ("harmonics chosen by what reaches the eye (lattice route)"
                                                          if self.route == "lattice" else
                                                          f"harmonics to {self.band * 1e-3:.3f} cycles/mm")]
        lines += [f"computed: {c}" for c in self.computed] + [f"skipped: {s}" for s in self.skipped]
        return "\n".join(lines)


def _layer_harmonics(scene, k, band, wavelength, channel, radius, distance):
    """Concrete front-plane harmonics ``(G (K, 2), coefficients (K,))`` of layer ``k``'s transmittance (or emitted
    field) at ``wavelength``, as rendered: a pattern at distance ``R`` appears on the front plane scaled by ``L/R``."""
    g, c = _series(scene.layers[k], float(band), float(wavelength), channel, float(distance / radius))
    return np.asarray(g), np.asarray(c)


@partial(eqx.filter_jit, donate="none")
def _series(layer, band, wavelength, channel, scale):
    # One compiled program per layer shape: eager, its dozen small operations would each compile (about 1 s per new
    # scene at construction).
    return layer.series(band, wavelength, channel=channel, scale=scale)


def _projected_extent(vertices, radius_shift, L, view_angle):
    """Largest |x|, |y| (front-plane metres) of the chief-ray projection of vertices placed ``radius_shift`` behind
    the front layer, seen from ``L`` at ``view_angle`` (host-side)."""
    from ..retina.view import view_rotation

    rot = np.asarray(view_rotation(jnp.asarray(view_angle[0]), jnp.asarray(view_angle[1])))
    v = np.asarray(vertices, float) - np.array([0.0, 0.0, radius_shift])
    v = v @ rot.T
    depth = L - v[:, 2]
    if np.any(depth <= 0):
        return None
    return np.max(np.abs(v[:, 1]) * L / depth), np.max(np.abs(v[:, 0]) * L / depth)


def _surface_sizes(fn, scene, used, window, radii, L):
    """Flat rectangles for the flat layers of a surface-route scene (98 % of the window as seen, shrunk until their
    image fits when tilted), and a check that every curved layer's image fits in the window."""
    from ..mesh.surfaces import flat_rectangle

    half = np.array(window) / 2
    sizes = []
    for k, layer in enumerate(scene.layers):
        if k not in used:
            sizes.append(None)
            continue
        if layer.surface is not None:
            vertices = _checks.concrete(layer.surface.vertices)
            if vertices is None:
                raise ValueError(f"{fn}: layer {k}: build the surface from concrete values")
            extent = _projected_extent(vertices, radii[k] - L, L, scene.nominal["view_angle"])
            if extent is None or np.any(np.array(extent) > half):
                raise ValueError(f"{fn}: layer {k}: the surface's image (half-widths "
                                 f"{'behind the eye' if extent is None else np.round(extent, 6).tolist()} m on the "
                                 f"front plane) does not fit in the window (half-widths {half.tolist()} m): give a "
                                 f"larger Window")
            sizes.append(None)
            continue
        size = 0.98 * np.array(window) * radii[k] / L
        for _ in range(20):
            mesh = flat_rectangle(size[1], size[0])
            extent = _projected_extent(mesh.vertices, radii[k] - L, L, scene.nominal["view_angle"])
            if extent is not None and np.all(np.array(extent) <= 0.98 * half):
                break
            size = size * 0.98 * np.min(half / np.maximum(np.array(extent), 1e-30)) if extent else size / 2
        sizes.append((float(size[0]), float(size[1])))
    return tuple(sizes)


def _auto_route(scene, used, curved, tilted) -> str:
    """The route a scene gets by default: the surface route for curved or tilted layers; the lattice route where the
    closed form describes the stack (coherent, one emitter behind transmitting layers, a pupil) and the sampling is
    left to the planner (no band, no window given: a given grid is the plane route's); else the plane route."""
    if curved or tilted:
        return "surface"
    emitting = [k for k in used if scene.layers[k].emitter]
    lattice = (scene.coherence == "coherent" and len(used) >= 2 and emitting == [used[-1]]
               and scene.nominal["pupil_diameter"] is not None and scene.band is None and scene.window is None)
    return "lattice" if lattice else "plane"


def _check_lattice(fn, scene, used, curved) -> None:
    """Refuse a lattice route the closed form cannot give."""
    emitting = [k for k in used if scene.layers[k].emitter]
    why = ("curved layers have no single lattice frequency" if curved else
           f"it is for coherent scenes (got {scene.coherence!r})" if scene.coherence != "coherent" else
           "it needs two layers the light crosses" if len(used) < 2 else
           f"it takes one emitter behind transmitting layers (emitters here: {emitting})" if emitting != [used[-1]]
           else "it needs a pupil (without one every combination of harmonics reaches the retina)"
           if scene.nominal["pupil_diameter"] is None else None)
    if why:
        raise ValueError(f"{fn}: route='lattice': {why}; use route='plane' or 'surface' (or None)")


def _fundamental(g):
    norm = np.linalg.norm(g, axis=1)
    norm = norm[norm > 0]
    return float(norm.min()) if norm.size else math.inf


def plan_render(scene) -> Plan:
    """Plan the render of a scene (host-side, from the values the scene was built with); see the module docstring.

    Raises ``ValueError`` for a plan that would give a wrong result (or not fit in memory) and warns
    (:class:`~wavemoire.SamplingWarning`) about a coarse one.
    """
    fn = "render"
    nom = scene.nominal
    L = nom["distance"]
    radii = L + np.concatenate([[0.0], np.cumsum(nom["gaps"])])
    D = nom["pupil_diameter"]
    lam = np.asarray(scene.wavelengths)
    computed, skipped = [], []

    # Layers: nothing behind an opaque emitter is seen; nothing behind the last emitter is lit.
    used = []
    for k, layer in enumerate(scene.layers):
        used.append(k)
        if not layer.transmits:
            hidden = list(range(k + 1, len(scene.layers)))
            if hidden:
                skipped.append(f"layers {hidden}: behind layer {k}, an opaque emitter")
            break
    last = max(k for k in used if scene.layers[k].emitter)
    if last < used[-1]:
        skipped.append(f"layers {used[last + 1:]}: behind every emitter (no light crosses them)")
    used = used[: last + 1]

    # Channels: which emitters light each wavelength.
    emitters = []
    for wl in lam:
        on = []
        for k in used:
            layer = scene.layers[k]
            if not layer.emitter:
                continue
            if isinstance(layer.pattern, PenTile):
                colour = colour_of(wl)
                if colour in layer.pattern.channels:
                    on.append((k, colour))
            else:
                on.append((k, None))
        emitters.append(tuple(on))
        if not on:
            skipped.append(f"channel {wl * 1e9:.1f} nm: no emitter emits {colour_of(wl)} (left as zeros, not "
                           f"computed)")
    if not any(emitters):
        raise ValueError(f"{fn}: no emitter emits at any of the scene's wavelengths "
                         f"{[round(w * 1e9, 1) for w in lam]} nm (PenTile channels vs wavelengths)")
    lit = [i for i, e in enumerate(emitters) if e]

    n = len(used)
    cut = [None if D is None else D / (2 * wl * L) for wl in lam]
    fc = None if D is None else max(cut[i] for i in lit)
    nf = max(n, 2)
    curved = [k for k in used if scene.layers[k].surface is not None]
    tilted = nom["view_angle"][0] != 0.0
    route = scene.route or _auto_route(scene, used, curved, tilted)
    if route == "lattice":
        _check_lattice(fn, scene, used, curved)
    if scene.window is None:
        if D is None:
            raise ValueError(f"{fn}: window: a scene without a pupil (eye.pupil_diameter=None) passes every "
                             f"frequency, so the planner cannot choose the sampling; give Scene(window=Window(...))")
        band = scene.band if scene.band is not None else BAND_FACTOR * fc
        pitch = 1.0 / (LATTICE_SAMPLING * fc if route == "lattice" else nf * band + fc)
    elif route == "lattice":
        pitch = scene.window.pitch
        band = scene.band if scene.band is not None else BAND_FACTOR * fc
        if 1.0 / pitch < 4 * fc:
            warn(f"{fn}: window.pitch {pitch:.4g} m samples the retinal intensity (band 2x the eye's cutoff "
                 f"{fc:.4g} cycles/m) below its Nyquist rate: the samples are exact, the images and the measured "
                 f"moiré alias; a pitch <= {1 / (4 * fc):.4g} m does not", stacklevel=3)
    else:
        pitch = scene.window.pitch
        nyquist = 0.5 / pitch
        bmax = nyquist / nf if D is None else min(nyquist, (1.0 / pitch - fc) / nf)
        if scene.band is not None and scene.band > bmax * (1 + 1e-9):
            raise ValueError(f"{fn}: band {scene.band:.4g} cycles/m is more than the window pitch {pitch:.4g} m "
                             f"carries for {n} layers without folding their products into the pupil band "
                             f"(<= {bmax:.4g}); lower band or the pitch")
        band = scene.band if scene.band is not None else (bmax if D is None else min(BAND_FACTOR * fc, bmax))
        if D is not None and band < fc and scene.band is None:
            need = 1.0 / ((nf + 1) * fc)
            raise ValueError(f"{fn}: window.pitch {pitch:.4g} m is too coarse for {n} layers: the harmonics kept "
                             f"({band:.4g} cycles/m) stop below the eye's cutoff {fc:.4g} cycles/m, so light the "
                             f"pupil passes would be missing; use a pitch <= {need:.4g} m")
        if D is not None and scene.band is not None and band < fc:
            warn(f"{fn}: band {band:.4g} cycles/m is below the eye's cutoff {fc:.4g} cycles/m: pattern harmonics the "
                 f"pupil passes are left out, as asked", stacklevel=3)
        elif D is not None and scene.band is None and band < 2 * fc:
            warn(f"{fn}: window.pitch {pitch:.4g} m keeps pattern harmonics only to {band / fc:.2f}x the eye's "
                 f"cutoff (beats of higher harmonics are dropped); a pitch <= {1 / (nf * 2 * fc + fc):.4g} m keeps "
                 f"2x", stacklevel=3)

    # Harmonics on the front plane (first lit wavelength), the beats they make, and the window.
    wl0 = float(lam[lit[0]])
    colour0 = dict(emitters[lit[0]])
    harmonics = [_layer_harmonics(scene, k, band, wl0, colour0.get(k), radii[k], L) for k in used]
    low = 0.5 * min(_fundamental(g) for g, _ in harmonics)
    beat_cut = low if fc is None else min(low, fc)
    z_front = np.concatenate([[0.0], np.cumsum([nom["gaps"][k] * L**2 / (radii[k] * radii[k + 1])
                                                  for k in used[:-1]])])
    spectra = [LayerSpectrum(g, c, scene.layers[k].emitter, float(z), float(radii[k] / L))
               for (g, c), k, z in zip(harmonics, used, z_front)]
    focal = 1.0 / (1.0 / nom["focus_distance"] + 1.0 / nom["eye_length"])
    w0 = 1 / L + 1 / nom["eye_length"] - 1 / focal + float(np.asarray(scene.eye.defocus(wl0)))
    beats = (tuple(predicted_beats(spectra, wl0, beat_cut, pupil_cutoff=cut[lit[0]],
                                   defocus_phase=np.pi * w0 * wl0 * L**2, limit=16))
             if n > 1 and math.isfinite(beat_cut) else ())
    if scene.window is None:
        psf = wl0 * L / D
        # The slowest of the strong beats (predicted contrast within 4x of the strongest's).
        slow = max((b for b in beats if b.amplitude >= 0.25 * beats[0].amplitude), key=lambda b: b.period,
                   default=None)
        size = max(WINDOW_PERIODS * slow.period if slow else 0.0, MIN_WINDOW_PSF * psf)
        samples = fast_length(int(math.ceil(size / pitch)))
        samples += samples % 2
        if samples > MAX_SAMPLES:
            samples = MAX_SAMPLES
            warn(f"{fn}: the window the planner wants ({size * 1e3:.3g} mm) needs more than {MAX_SAMPLES} samples "
                 f"per axis; it is capped at {MAX_SAMPLES * pitch * 1e3:.3g} mm (give a Window to choose)",
                 stacklevel=3)
        shape = (samples, samples)
        why = (f"{WINDOW_PERIODS} periods of the slowest strong beat ({slow.period * 1e3:.4g} mm)"
               if slow and size > MIN_WINDOW_PSF * psf else f"{MIN_WINDOW_PSF} widths of the eye's object-side PSF")
        computed.append(f"window chosen by the planner: {shape[0] * pitch * 1e3:.4g} mm square, holding {why}")
    else:
        shape = scene.window.shape
    window = (shape[0] * pitch, shape[1] * pitch)
    periodic = scene.window is not None and scene.window.periodic
    if periodic:
        for k in used:
            a = np.asarray(scene.layers[k].pattern.nominal, float).reshape(2, 2) * (L / radii[k])
            periods = np.linalg.solve(a, np.array([[window[1], 0.0], [0.0, window[0]]]))
            if np.max(np.abs(periods - np.round(periods))) > 1e-6:
                warn(f"{fn}: window.periodic: layer {k}'s lattice, projected on the front plane, does not tile the "
                     f"{window[0] * 1e3:.4g} x {window[1] * 1e3:.4g} mm window ({np.round(periods, 3).tolist()} "
                     f"periods): it wraps with a seam at the window's edges", stacklevel=3)
        computed.append("periodic window: gaps propagated circularly")

    flat_sizes = tuple(None for _ in scene.layers)
    surface_uv = tuple(None for _ in scene.layers)
    if route == "plane" and (curved or tilted):
        raise ValueError(f"{fn}: route: the plane route renders flat layers facing the eye; this scene has "
                         f"{f'curved layers {curved}' if curved else 'a viewing angle'}: use route='surface' (or None)")
    origin = (0.0, 0.0) if scene.window is None else scene.window.center
    if route == "surface" and origin != (0.0, 0.0):
        raise ValueError(f"{fn}: window.center: the surface route renders windows on the eye's axis; tiles "
                         f"(an off-axis center) are for flat stacks (route='plane')")
    if origin != (0.0, 0.0):
        computed.append(f"a tile centred at ({origin[0] * 1e3:.4g}, {origin[1] * 1e3:.4g}) mm on the front plane")
    if route == "lattice":
        computed.append(f"lattice route: the retinal image synthesised from the plane waves that reach the eye, "
                        f"harmonics chosen by the closed form to rtol {scene.rtol:g} (Plan.moire_error: its "
                        f"estimated error)")
        skipped.append("the eye's transform and the gaps' propagation on a grid: each plane wave's transfer is "
                       "applied exactly (lattice route)")
        skipped.append("window edges: the lattice route images an infinite panel (no wrap-around)")
        skipped.append("line-defect filter: flat layers have no facet edges")
    elif route == "surface":
        if scene.coherence != "coherent":
            raise ValueError(f"{fn}: coherence: the surface route (curved or tilted layers) renders coherently, the "
                             f"paper's model; {scene.coherence!r} is for flat stacks (route='plane')")
        for k in used:
            if scene.layers[k].emitter and scene.layers[k].transmits and k != used[-1]:
                raise ValueError(f"{fn}: layer {k}: an emitter that also transmits the light behind it is rendered "
                                 f"by the plane route only")
        flat_sizes = _surface_sizes(fn, scene, used, window, radii, L)
        if scene.method != "analytic":
            surface_uv = tuple(None if layer.surface is None else tuple(float(x) for x in np.ravel(
                _checks.concrete(layer.surface.uv))) for layer in scene.layers)
        computed.append(f"surface route: each layer's retinal image (retina_field, method {scene.method!r}, no "
                        f"pupil) brought to the front plane by icdfr and multiplied there (the paper's Eq. 12-16)")
        if scene.method == "analytic":
            skipped.append("line-defect filter: analytic facets make no line defects")
        elif scene.line_filter is None:
            skipped.append(f"line-defect filter: not requested (method {scene.method!r} makes line defects at "
                           f"shared edges)")
        else:
            computed.append("line-defect filter on every layer's surface")
    else:
        skipped.append("line-defect filter: flat layers have no facet edges")

    # The eye's sampling on this grid (in its own frame: no object-side chirp is formed).
    for i in lit if route != "lattice" else ():
        wl = float(lam[i])
        f = 1.0 / (1.0 / nom["focus_distance"] + 1.0 / nom["eye_length"])
        dw = float(np.asarray(scene.eye.defocus(wl)))
        rep = _report(shape, np.array([pitch, pitch]), wl, L, 1 / L + 1 / nom["eye_length"] - 1 / f + dw, D,
                      None, "none")
        if not rep.ok:
            raise ValueError(f"{fn}: the eye at {wl * 1e9:.1f} nm on this window: " + "; ".join(rep.problems))
        for message in rep.warnings:
            warn(f"{fn}: the eye at {wl * 1e9:.1f} nm: {message}", stacklevel=3)

    # What is computed, what is not.
    propagate = tuple(nom["gaps"][k] > 0 and route == "plane" for k in used[:-1])
    for k, p in zip(used[:-1], propagate):
        if p:
            computed.append(f"gap {k} ({nom['gaps'][k] * 1e3:.4g} mm): angular-spectrum propagation in the eye's "
                            f"frame (perspective scale {radii[k] / radii[k + 1]:.6f})")
        elif scene.coherence != "incoherent" and route == "plane":
            skipped.append(f"gap {k}: zero, no propagation")
    if scene.coherence == "incoherent":
        computed.append("incoherent: geometric intensity through the layers' |t|^2, blurred by each emitter "
                        "plane's intensity PSF (no field propagation across gaps)")
        skipped.append("field propagation across gaps and random-phase realizations (incoherent path)")
    elif scene.coherence == "partial":
        computed.append(f"partial coherence: {scene.realizations} random-phase emitter realizations averaged")
    else:
        skipped.append("random-phase realizations (coherent: one field)")
    if D is None:
        skipped.append("pupil: none (every frequency on the grid passes)")
    elif route != "lattice":
        computed.append(f"harmonics to {band / fc:.3g}x the eye's cutoff in the render; the closed-form moiré keeps "
                        f"what reaches the eye, to rtol {scene.rtol:g} (Plan.moire_error: what this band leaves out)")
    if not scene.eye.chromatic:
        skipped.append("chromatic defocus: eye.chromatic is False")
    for k in used:
        layer = scene.layers[k]
        role = "emits" if layer.emitter else "transmits"
        if route == "lattice":
            computed.append(f"layer {k}: {type(layer.pattern).__name__} {role}, its lattice series (the orders the "
                            f"closed form selects)")
            continue
        how = ("band-limited synthesis" if route == "plane" else
               "a Fourier texture on its " + ("surface" if layer.surface is not None else "flat rectangle"))
        computed.append(f"layer {k}: {type(layer.pattern).__name__} {role}, harmonics to {band * 1e-3:.4g} "
                        f"cycles/mm ({how})")

    # Memory: the work arrays of one channel (complex, (6 + 3 layers) grids, asm's 4x padded pair) per realization.
    itemsize = 16 if np.asarray(scene.distance).dtype == np.float64 else 8
    margin = int(math.ceil(LATTICE_MARGIN / (low * pitch))) if route == "lattice" else 0
    if margin:
        computed.append(f"the moiré image filtered on the window widened by {margin} samples a side (the panel "
                        f"goes on past it: no edge effects)")
    work = (shape[0] + 2 * margin, shape[1] + 2 * margin)
    per = _memory.grid_bytes(work, 1, itemsize, 6 if route == "lattice" else 14 + 3 * n)
    batch = 1
    if scene.coherence == "partial":
        batch = int(max(1, min(scene.realizations, WORK_BUDGET // per)))
    _memory.require_memory(fn, per * batch, f"a {shape[0]}x{shape[1]} render of {n} layers"
                           + (f" ({batch} realizations at once)" if batch > 1 else ""))
    return Plan(shape=tuple(int(s) for s in shape), pitch=float(pitch), retina_pitch=float(pitch * nom["eye_length"]
                / L), band=float(band), cutoff=tuple(cut), window=window, window_chosen=scene.window is None,
                layers=tuple(used), emitters=tuple(emitters), propagate=propagate, periodic=periodic, route=route,
                origin=origin, flat_sizes=flat_sizes, surface_uv=surface_uv, beats=beats,
                low_frequency=float(low), margin=margin, coherence=scene.coherence, realizations=scene.realizations
                if scene.coherence == "partial" else 1, batch=batch, computed=tuple(computed),
                skipped=tuple(skipped))
