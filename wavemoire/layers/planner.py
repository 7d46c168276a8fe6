"""Planning a render, in stages (:func:`plan_render`): the route, the front-plane grid, the band of pattern harmonics
kept, the window, and what a scene does not need (channels no emitter lights, layers no light crosses, zero gaps),
decided from the scene's concrete geometry before any work. The rules (docs/layers.md, "The plan"): the lattice
route for a flat periodic stack the closed form describes when the planner chooses the sampling (its pitch samples
the retinal intensity at ``LATTICE_SAMPLING f_c``), the surface route for curved or tilted layers, else the plane
route; the plane and surface routes keep harmonics to ``B`` (``Scene.band``, by default ``4 f_c``) at a pitch that
folds no product of ``n`` layers into the pupil band (``1/dx >= n B + f_c``; a band below ``f_c`` is refused, below
``2 f_c`` warned about); a window the planner chooses holds ``4`` periods of the slowest strong predicted beat (at
least 32 widths of the eye's object-side point spread), at a fast FFT length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import _checks, _memory
from .._fft import fast_length
from .._sampling import warn
from ..eye.cdfr import thin_lens
from ..eye.focus import residual_defocus
from ..eye.sampling import _report, psf_reach
from ..moire.beats import LayerSpectrum, layer_harmonics, predicted_beats
from .patterns import concrete_reciprocal
from .geometry import front_gap, stack_radii
from .flat_sizes import surface_sizes
from .plan import PanelPlan, Plan, colour_of

__all__ = ["plan_render", "band_limit", "complex_itemsize", "BAND_FACTOR", "WINDOW_PERIODS", "LATTICE_SAMPLING",
           "LATTICE_MARGIN", "DEFAULT_TILE"]

BAND_FACTOR = 4.0
"""Harmonics kept up to this multiple of the eye's coherent cutoff, by default (plane and surface routes)."""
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
DEFAULT_TILE = 1024
"""Samples a side of a tile of the tiles route by default (its margin comes on top)."""
PLANE_ROUTES = ("plane", "tiles")
"""The routes computed as the plane route (the tiles route is the plane route, one tile at a time)."""
WORK_BUDGET = 1.0e9  # bytes of work arrays per batch of partial-coherence realizations
FN = "render"


@dataclass
class _Draft:
    """What the stages of :func:`plan_render` have decided so far."""

    scene: object
    computed: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    margin: int = 0

    def __post_init__(self):
        nom = self.scene.nominal
        self.nom = nom
        self.L = nom["distance"]
        self.radii = stack_radii(self.L, np.asarray(nom["gaps"], float))
        self.D = nom["pupil_diameter"]
        self.lam = np.asarray(self.scene.wavelengths)


def complex_itemsize(scene) -> int:
    """Bytes of one complex sample of the scene's render (its dtype follows the scene's distance)."""
    return 16 if np.asarray(scene.distance).dtype == np.float64 else 8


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


def _panel_shape(scene, used, curved):
    """The one :class:`~wavemoire.mesh.panel.PanelShape` every used layer lies on, or ``None``."""
    shapes = {scene.layers[k].surface.shape for k in curved}
    if curved and len(curved) == len(used) and len(shapes) == 1 and None not in shapes:
        return shapes.pop()
    return None


def _check_lattice(fn, scene, used, curved, route="lattice") -> None:
    """Refuse a lattice route the closed form cannot give (or a curved panel's dense route, ``route='tiles'``,
    whose tiles are the closed form's local stacks)."""
    emitting = [k for k in used if scene.layers[k].emitter]
    panel = _panel_shape(scene, used, curved)
    why = ("curved layers have a lattice frequency only where they all lie on one curved_panel (the panel route "
           f"traces rays to its analytic shape); layers {curved} of {list(used)} are curved here"
           if curved and panel is None else
           f"it is for coherent scenes (got {scene.coherence!r})" if scene.coherence != "coherent" else
           "it needs two layers the light crosses" if len(used) < 2 else
           f"it takes one emitter behind transmitting layers (emitters here: {emitting})" if emitting != [used[-1]]
           else "it needs a pupil (without one every combination of harmonics reaches the retina)"
           if scene.nominal["pupil_diameter"] is None else None)
    if why:
        raise ValueError(f"{fn}: route={route!r}: {why}; use route='plane' or 'surface' (or None)")


def _residual(d, wavelength) -> float:
    """The eye's residual defocus ``W`` (dioptres) at ``wavelength`` on the front plane (its chromatic part
    included), from the scene's nominal values."""
    nom, eye = d.nom, d.scene.eye
    focal = thin_lens(nom["focus_distance"], nom["eye_length"])  # floats the Eye checked: host arithmetic
    extra = float(np.asarray(eye.defocus(wavelength))) if eye.chromatic else 0.0
    return float(residual_defocus(d.L, nom["eye_length"], focal, extra))


def _fundamental(g):
    norm = np.linalg.norm(g, axis=1)
    norm = norm[norm > 0]
    return float(norm.min()) if norm.size else math.inf


def _lattice_fundamental(scene, k, radius, distance) -> float:
    """The shortest nonzero vector (cycles/m) of layer ``k``'s reciprocal lattice on the front plane (seen from
    ``radius``: scaled by ``radius / distance``)."""
    b = concrete_reciprocal(scene.layers[k].pattern) * radius / distance
    orders = np.array([(i, j) for i in range(-2, 3) for j in range(-2, 3) if (i, j) != (0, 0)])
    return float(np.min(np.linalg.norm(orders @ b.T, axis=1)))


def _layers(d: _Draft) -> None:
    """Nothing behind an opaque emitter is seen; nothing behind the last emitter is lit."""
    scene = d.scene
    used = []
    for k, layer in enumerate(scene.layers):
        used.append(k)
        if not layer.transmits:
            hidden = list(range(k + 1, len(scene.layers)))
            if hidden:
                d.skipped.append(f"layers {hidden}: behind layer {k}, an opaque emitter")
            break
    last = max(k for k in used if scene.layers[k].emitter)
    if last < used[-1]:
        d.skipped.append(f"layers {used[last + 1:]}: behind every emitter (no light crosses them)")
    d.used = used[: last + 1]
    d.n = len(d.used)


def _channels(d: _Draft) -> None:
    """Which emitters light each wavelength; the eye's cutoff at each."""
    scene = d.scene
    emitters = []
    for wl in d.lam:
        on = []
        for k in d.used:
            layer = scene.layers[k]
            if not layer.emitter:
                continue
            if getattr(layer.pattern, "channels", None) is not None:  # a colour pattern: PenTile, RGBStripe
                colour = colour_of(wl)
                if colour in layer.pattern.channels:
                    on.append((k, colour))
            else:
                on.append((k, None))
        emitters.append(tuple(on))
        if not on:
            d.skipped.append(f"channel {wl * 1e9:.1f} nm: no emitter emits {colour_of(wl)} (left as zeros, not "
                             f"computed)")
    if not any(emitters):
        raise ValueError(f"{FN}: no emitter emits at any of the scene's wavelengths "
                         f"{[round(w * 1e9, 1) for w in d.lam]} nm (the pattern's colour channels vs wavelengths)")
    d.emitters = emitters
    d.lit = [i for i, e in enumerate(emitters) if e]
    d.cut = [None if d.D is None else d.D / (2 * wl * d.L) for wl in d.lam]
    d.fc = None if d.D is None else max(d.cut[i] for i in d.lit)


def _route(d: _Draft) -> None:
    scene = d.scene
    d.curved = [k for k in d.used if scene.layers[k].surface is not None]
    d.tilted = d.nom["view_angle"][0] != 0.0
    d.route = scene.route or _auto_route(scene, d.used, d.curved, d.tilted)
    d.panel = None
    if d.route == "lattice" or (d.route == "tiles" and d.curved):  # a curved panel: its lattice or dense route
        _check_lattice(FN, scene, d.used, d.curved, d.route)
        d.panel = _panel_shape(scene, d.used, d.curved)
    if d.route in PLANE_ROUTES and (d.curved or d.tilted) and d.panel is None:
        raise ValueError(f"{FN}: route: the plane route renders flat layers facing the eye; this scene has "
                         f"{f'curved layers {d.curved}' if d.curved else 'a viewing angle'}: use route='surface' "
                         f"(or None)")


def band_limit(pitch: float, layers: int, cutoff: float | None) -> float:
    """The highest band (cycles/m) a grid of ``pitch`` (m) carries for ``layers`` layers without folding their
    products into the pupil band ``cutoff`` (cycles/m; ``None``: no pupil, nothing may fold)."""
    nf = max(layers, 2)
    nyquist = 0.5 / pitch
    return nyquist / nf if cutoff is None else min(nyquist, (1.0 / pitch - cutoff) / nf)


def _sampling(d: _Draft) -> None:
    """The band of harmonics kept and the pitch (refused where wrong, warned about where coarse)."""
    scene, fc, n, D = d.scene, d.fc, d.n, d.D
    nf = max(n, 2)
    if scene.window is None:
        if D is None:
            raise ValueError(f"{FN}: window: a scene without a pupil (eye.pupil_diameter=None) passes every "
                             f"frequency, so the planner cannot choose the sampling; give Scene(window=Window(...))")
        d.band = scene.band if scene.band is not None else BAND_FACTOR * fc
        d.dx = 1.0 / (LATTICE_SAMPLING * fc if d.route == "lattice" else nf * d.band + fc)
        return
    pitch = d.dx = scene.window.dx
    if d.route == "lattice":
        d.band = scene.band if scene.band is not None else BAND_FACTOR * fc
        if 1.0 / pitch < 4 * fc:
            warn(f"{FN}: window.dx {pitch:.4g} m samples the retinal intensity (band 2x the eye's cutoff "
                 f"{fc:.4g} cycles/m) below its Nyquist rate: the samples are exact, the images and the measured "
                 f"moiré alias; a pitch <= {1 / (4 * fc):.4g} m does not", stacklevel=4)
        return
    bmax = band_limit(pitch, n, None if D is None else fc)
    if scene.band is not None and scene.band > bmax * (1 + 1e-9):
        raise ValueError(f"{FN}: band {scene.band:.4g} cycles/m is more than the window's dx {pitch:.4g} m "
                         f"carries for {n} layers without folding their products into the pupil band "
                         f"(<= {bmax:.4g}); lower band or the pitch")
    band = d.band = scene.band if scene.band is not None else (bmax if D is None else min(BAND_FACTOR * fc, bmax))
    if D is not None and band < fc and scene.band is None:
        need = 1.0 / ((nf + 1) * fc)
        raise ValueError(f"{FN}: window.dx {pitch:.4g} m is too coarse for {n} layers: the harmonics kept "
                         f"({band:.4g} cycles/m) stop below the eye's cutoff {fc:.4g} cycles/m, so light the "
                         f"pupil passes would be missing; use a pitch <= {need:.4g} m")
    if D is not None and scene.band is not None and band < fc:
        warn(f"{FN}: band {band:.4g} cycles/m is below the eye's cutoff {fc:.4g} cycles/m: pattern harmonics the "
             f"pupil passes are left out, as asked", stacklevel=4)
    elif D is not None and scene.band is None and band < 2 * fc:
        warn(f"{FN}: window.dx {pitch:.4g} m keeps pattern harmonics only to {band / fc:.2f}x the eye's "
             f"cutoff (beats of higher harmonics are dropped); a pitch <= {1 / (nf * 2 * fc + fc):.4g} m keeps "
             f"2x", stacklevel=4)


def _beats(d: _Draft) -> None:
    """The layers' harmonics on the front plane (first lit wavelength), the low-frequency limit and the beats."""
    scene, nom, L, radii = d.scene, d.nom, d.L, d.radii
    wl0 = float(d.lam[d.lit[0]])
    colour0 = dict(d.emitters[d.lit[0]])
    harmonics = [layer_harmonics(scene, k, d.band, wl0, colour0.get(k), radii[k], L) for k in d.used]
    for (g, _), k in zip(harmonics, d.used):
        if scene.band is not None and _fundamental(g) == math.inf:
            raise ValueError(f"{FN}: band {scene.band * 1e-3:.4g} cycles/mm keeps no harmonic of layer {k} (its "
                             f"lattice's fundamental is {_lattice_fundamental(scene, k, radii[k], L) * 1e-3:.4g} "
                             f"cycles/mm on the front plane): the layer would be a uniform sheet; raise the band "
                             f"above it or leave it out (band_per_mm in a scene file's [window])")
    # Half the finest layer's fundamental; a layer none of whose harmonics lies in the band (a far viewer: its
    # pixels far past the pupil, their beats still reach it) by its lattice's shortest reciprocal vector.
    d.low = 0.5 * min(_fundamental(g) if _fundamental(g) < math.inf else _lattice_fundamental(scene, k, radii[k], L)
                      for (g, _), k in zip(harmonics, d.used))
    beat_cut = d.low if d.fc is None else min(d.low, d.fc)
    z_front = np.concatenate([[0.0], np.cumsum([front_gap(nom["gaps"][k], radii[k], radii[k + 1], L)
                                                  for k in d.used[:-1]])])
    spectra = [LayerSpectrum(g, c, scene.layers[k].emitter, float(z), float(radii[k] / L))
               for (g, c), k, z in zip(harmonics, d.used, z_front)]
    w0 = _residual(d, wl0)
    d.beats = (tuple(predicted_beats(spectra, wl0, beat_cut, pupil_cutoff=d.cut[d.lit[0]],
                                     defocus_phase=np.pi * w0 * wl0 * L**2, limit=16))
               if d.n > 1 and math.isfinite(beat_cut) else ())


def _window(d: _Draft) -> None:
    """The grid's shape (chosen to hold the slowest strong beat, or given), periodicity and centre."""
    scene, pitch, beats = d.scene, d.dx, d.beats
    if scene.window is None:
        psf = float(d.lam[d.lit[0]]) * d.L / d.D
        # The slowest of the strong beats (predicted contrast within 4x of the strongest's).
        slow = max((b for b in beats if b.contrast >= 0.25 * beats[0].contrast), key=lambda b: b.period,
                   default=None)
        size = max(WINDOW_PERIODS * slow.period if slow else 0.0, MIN_WINDOW_PSF * psf)
        samples = fast_length(int(math.ceil(size / pitch)))
        samples += samples % 2
        if samples > MAX_SAMPLES:
            samples = MAX_SAMPLES
            warn(f"{FN}: the window the planner wants ({size * 1e3:.3g} mm) needs more than {MAX_SAMPLES} samples "
                 f"per axis; it is capped at {MAX_SAMPLES * pitch * 1e3:.3g} mm (give a Window to choose)",
                 stacklevel=4)
        d.shape = (samples, samples)
        why = (f"{WINDOW_PERIODS} periods of the slowest strong beat ({slow.period * 1e3:.4g} mm)"
               if slow and size > MIN_WINDOW_PSF * psf else f"{MIN_WINDOW_PSF} widths of the eye's object-side PSF")
        d.computed.append(f"window chosen by the planner: {samples * pitch * 1e3:.4g} mm square, holding {why}")
    else:
        d.shape = scene.window.shape
    window = d.window = (d.shape[0] * pitch, d.shape[1] * pitch)
    d.periodic = scene.window is not None and scene.window.periodic
    if d.periodic:
        for k in d.used:
            a = np.asarray(scene.layers[k].pattern.nominal, float).reshape(2, 2) * (d.L / d.radii[k])
            periods = np.linalg.solve(a, np.array([[window[1], 0.0], [0.0, window[0]]]))
            if np.max(np.abs(periods - np.round(periods))) > 1e-6:
                warn(f"{FN}: window.periodic: layer {k}'s lattice, projected on the front plane, does not tile the "
                     f"{window[0] * 1e3:.4g} x {window[1] * 1e3:.4g} mm window ({np.round(periods, 3).tolist()} "
                     f"periods): it wraps with a seam at the window's edges", stacklevel=4)
        d.computed.append("periodic window: gaps propagated circularly")
    d.center = (0.0, 0.0) if scene.window is None else scene.window.center
    if d.route == "surface" and d.center != (0.0, 0.0):
        raise ValueError(f"{FN}: window.center: the surface route renders windows on the eye's axis; tiles "
                         f"(an off-axis center) are for flat stacks (route='plane')")
    if d.center != (0.0, 0.0):
        d.computed.append(f"a tile centred at ({d.center[0] * 1e3:.4g}, {d.center[1] * 1e3:.4g}) mm on the front "
                          f"plane")


def _route_parts(d: _Draft) -> None:
    """What each route computes; the surface route's flat rectangles and UVs."""
    scene, used = d.scene, d.used
    d.flat_sizes = tuple(None for _ in scene.layers)
    d.surface_uv = tuple(None for _ in scene.layers)
    if d.route == "lattice":
        d.computed.append(f"lattice route: the retinal image synthesised from the plane waves that reach the eye, "
                          f"harmonics chosen by the closed form to rtol {scene.rtol:g} (Plan.moire_error: its "
                          f"estimated error)")
        d.skipped.append("the eye's transform and the gaps' propagation on a grid: each plane wave's transfer is "
                         "applied exactly (lattice route)")
        d.skipped.append("window edges: the lattice route images an infinite panel (no wrap-around)")
        d.skipped.append("line-defect filter: flat layers have no facet edges")
        return
    if d.route != "surface":
        d.skipped.append("line-defect filter: flat layers have no facet edges")
        return
    if scene.coherence != "coherent":
        raise ValueError(f"{FN}: coherence: the surface route (curved or tilted layers) renders coherently, the "
                         f"paper's model; {scene.coherence!r} is for flat stacks (route='plane')")
    for k in used:
        if scene.layers[k].emitter and scene.layers[k].transmits and k != used[-1]:
            raise ValueError(f"{FN}: layer {k}: an emitter that also transmits the light behind it is rendered "
                             f"by the plane route only")
    d.flat_sizes = surface_sizes(FN, scene, used, d.window, d.radii, d.L)
    if scene.method != "analytic":
        d.surface_uv = tuple(None if layer.surface is None else tuple(float(x) for x in np.ravel(
            _checks.concrete(layer.surface.uv))) for layer in scene.layers)
    d.computed.append(f"surface route: each layer's retinal image (retina_field, method {scene.method!r}, no "
                      f"pupil) brought to the front plane by icdfr and multiplied there (the paper's Eq. 12-16)")
    if scene.method == "analytic":
        d.skipped.append("line-defect filter: analytic facets make no line defects")
    elif scene.line_filter is None:
        d.skipped.append(f"line-defect filter: not requested (method {scene.method!r} makes line defects at "
                         f"shared edges)")
    else:
        d.computed.append("line-defect filter on every layer's surface")


def _eye(d: _Draft) -> None:
    """The eye's sampling on the grid it runs on (the window, widened by the linear eye's margin; in its own frame:
    no object-side chirp is formed); the lattice route forms no eye transform."""
    if d.route == "lattice":
        return
    for i in d.lit:
        wl = float(d.lam[i])
        w = _residual(d, wl)
        grid = (d.shape[0] + 2 * d.margin, d.shape[1] + 2 * d.margin)  # the eye runs on the widened grid
        rep = _report(grid, np.array([d.dx, d.dx]), wl, d.L, w, d.D, None, "none")
        if not rep.ok:
            raise ValueError(f"{FN}: the eye at {wl * 1e9:.1f} nm on this window: " + "; ".join(rep.problems))
        for message in rep.warnings:
            warn(f"{FN}: the eye at {wl * 1e9:.1f} nm: {message}", stacklevel=4)


def _lines(d: _Draft) -> None:
    """What is computed, what is not: gaps, coherence, pupil, chromatic defocus, each layer."""
    scene, nom, route = d.scene, d.nom, d.route
    d.propagate = tuple(nom["gaps"][k] > 0 and route in PLANE_ROUTES for k in d.used[:-1])
    for k, p in zip(d.used[:-1], d.propagate):
        if p:
            d.computed.append(f"gap {k} ({nom['gaps'][k] * 1e3:.4g} mm): angular-spectrum propagation in the eye's "
                              f"frame (perspective scale {d.radii[k] / d.radii[k + 1]:.6f})")
        elif route in PLANE_ROUTES:
            d.skipped.append(f"gap {k}: zero, no propagation")
    if scene.coherence == "incoherent":
        d.computed.append(f"incoherent: the render averages {scene.realizations} random-phase emitter "
                          f"realizations in a rank-1 phase design (cross terms cancel between samples closer than "
                          f"about sqrt(realizations)); visibility and moire_peaks give the incoherent image's moiré "
                          f"exactly, in closed form")
    elif scene.coherence == "partial":
        d.computed.append(f"partial coherence: {scene.realizations} random-phase emitter realizations averaged "
                          f"(visibility and moire_peaks give their expectation, the incoherent closed form)")
    else:
        d.skipped.append("random-phase realizations (coherent: one field)")
    if d.D is None:
        d.skipped.append("pupil: none (every frequency on the grid passes)")
    elif route != "lattice":
        d.computed.append(f"harmonics to {d.band / d.fc:.3g}x the eye's cutoff in the render; the closed-form moiré "
                          f"keeps what reaches the eye, to rtol {scene.rtol:g} (Plan.moire_error: what this band "
                          f"leaves out)")
    if not scene.eye.chromatic:
        d.skipped.append("chromatic defocus: eye.chromatic is False")
    for k in d.used:
        layer = scene.layers[k]
        role = "emits" if layer.emitter else "transmits"
        if route == "lattice":
            d.computed.append(f"layer {k}: {type(layer.pattern).__name__} {role}, its lattice series (the orders "
                              f"the closed form selects)")
            continue
        how = ("band-limited synthesis" if route in PLANE_ROUTES else
               "a Fourier texture on its " + ("surface" if layer.surface is not None else "flat rectangle"))
        d.computed.append(f"layer {k}: {type(layer.pattern).__name__} {role}, harmonics to {d.band * 1e-3:.4g} "
                          f"cycles/mm ({how})")


def _linear_eye(d: _Draft) -> None:
    """The linear eye's margin (plane, tiles and surface routes): a non-periodic window is rendered on a grid widened
    by the reach of the eye's point spread and of the gaps' light, then cropped, so that its image is that of the
    panel (no wrap-around)."""
    scene = d.scene
    if d.route == "lattice" or d.periodic:
        return
    lam = float(max(d.lam[i] for i in d.lit))
    w = max(abs(_residual(d, d.lam[i])) for i in d.lit)
    reach = psf_reach(lam, d.L, d.D, scene.eye.pupil_edge, w)
    if reach is None:
        why = "without a pupil" if d.D is None else "with a sharp pupil (eye.pupil_edge=0) its tails fall as r^-3/2"
        d.skipped.append(f"linear eye: the eye is a circular convolution on the window ({why}); the image wraps "
                         f"around at its edges")
        return
    # The gaps' light spreads sideways on the plane route (angular spectrum, up to the steepest light the grid
    # carries); the surface route composes the layers' images at the front plane, with no propagation.
    sine = min(lam / (2 * d.dx), 0.9)
    depth = sum(front_gap(d.nom["gaps"][k], d.radii[k], d.radii[k + 1], d.L) for k in d.used[:-1])
    spread = depth * sine / math.sqrt(1 - sine**2) if d.route != "surface" else 0.0
    d.margin = int(math.ceil((reach + spread) / d.dx))
    d.computed.append(f"linear eye: the window rendered {d.margin} samples ({d.margin * d.dx * 1e3:.3g} mm) wider a "
                      f"side, the reach of the eye's point spread (soft pupil edge {scene.eye.pupil_edge * 1e3:g} mm) "
                      f"and of the gaps' light, and cropped: the image is the panel's, without wrap-around")


def _memory_check(d: _Draft) -> None:
    """The work arrays of one channel per realization (_memory.render_bytes), refused before any work if they do
    not fit; the realizations batched to a budget."""
    scene = d.scene
    if d.route == "lattice":
        d.margin = int(math.ceil(LATTICE_MARGIN / (d.low * d.dx)))
        d.computed.append(f"the moiré image filtered on the window widened by {d.margin} samples a side (the panel "
                          f"goes on past it: no edge effects)")
    # The tiles route renders one tile at a time (render_tiles checks the tiling it is given, and the disk).
    shape = tuple(min(n, DEFAULT_TILE) for n in d.shape) if d.route == "tiles" else d.shape
    per = _memory.render_bytes(shape, d.n, complex_itemsize(scene), d.route, d.margin)
    d.batch = 1
    if scene.coherence != "coherent":
        d.batch = int(max(1, min(scene.realizations, WORK_BUDGET // per)))
    what = f"a {shape[0]}x{shape[1]} {'tile' if d.route == 'tiles' else 'render'} of {d.n} layers"
    _memory.require_memory(FN, per * d.batch, what + (f" ({d.batch} realizations at once)" if d.batch > 1 else ""),
                           _memory.SMALLER_WINDOW + (", fewer realizations at once" if d.batch > 1 else "")
                           + (" or fewer layers" if d.n > 8 else ""))
    if d.route == "tiles":
        d.computed.append(f"tiles route: the window rendered as tiles of up to {shape[0]} x {shape[1]} samples "
                          f"(render_tiles: into an on-disk store, resumable)")


PANEL_VARIANTS = 3
"""Nodes a side of the grid of panel points whose local stacks the closed-form selection is made to serve (the
corners, edges and centre of the region)."""


def _panel(d: _Draft) -> Plan:
    """The lattice route of a whole curved panel (:mod:`wavemoire.moire.panel`): the region and pitch of its moiré
    image, the closed form's nodes, and the flat stack seen at each node (its selection made to serve their range)."""
    import equinox as eqx

    import jax.numpy as jnp

    from ..moire.panel import NODE_SPACING, PANEL_PITCH, node_grid, panel_geometry
    from ..retina.view import eye_position
    from .layer import Layer

    scene, nom, shape = d.scene, d.nom, d.panel
    theta, phi = nom["view_angle"]
    eye = tuple(float(x) for x in eye_position(*(jnp.asarray(x, float) for x in (d.L, theta, phi))))
    depths = tuple(float(x) for x in np.concatenate([[0.0], np.cumsum(nom["gaps"])])[list(d.used)])
    uv_size = shape.uv_size
    window = scene.window
    if window is None:
        pitch, size, center = PANEL_PITCH, uv_size, (0.0, 0.0)  # finer below, if the moiré's limit needs it
    else:
        pitch, size, center = window.dx, window.size, window.center
        for axis, name in ((0, "height (v)"), (1, "width (u)")):
            if abs(center[axis]) + size[axis] / 2 > uv_size[axis] / 2 * (1 + 1e-9):
                raise ValueError(f"{FN}: window: the region {size[axis] * 1e3:.4g} mm at {center[axis] * 1e3:.4g} mm "
                                 f"passes the panel's {name} {uv_size[axis] * 1e3:.4g} mm (the window is the moiré "
                                 f"image's region in the front layer's UV)")
    image_shape = tuple(int(max(2, round(s / pitch))) for s in size)

    def memory_check():  # the image, its float64 coordinates and a row block's phases (3 images' worth)
        _memory.require_memory(FN, 3 * 4.0 * image_shape[0] * image_shape[1],
                               f"the panel's {image_shape[0]}x{image_shape[1]} moiré image (window.dx "
                               f"{pitch:.3g} m over {size[0] * 1e3:.4g} x {size[1] * 1e3:.4g} mm; a coarser dx or a "
                               f"smaller region fits)")

    memory_check()  # before the local stack's closed form is selected
    half = [size[0] / 2, size[1] / 2]
    box = (center[0] - half[0], center[0] + half[0], center[1] - half[1], center[1] + half[1])
    nodes, spacing = node_grid(box, NODE_SPACING)
    flat = [Layer(layer.pattern, layer.material, emitter=layer.emitter) for layer in scene.layers]
    # The scene's band (if any) tapers the harmonics as a dense render at that band does (to compare with one).
    local = scene.rebuilt(layers=flat, view_angle=(0.0, 0.0), window=None, route="lattice" if scene.band else None)
    if local.plan.route != "lattice":
        raise ValueError(f"{FN}: route='lattice': the panel's flat stack is not one the closed form describes")
    # The selection serves the local stacks at the region's corners, edges and centre.
    vs = np.linspace(box[0], box[1], PANEL_VARIANTS)
    us = np.linspace(box[2], box[3], PANEL_VARIANTS)
    geo = panel_geometry(shape, eye, depths, np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2))
    rd = np.asarray(local.distance).dtype
    variants = [eqx.tree_at(lambda s: (s.distance, s.view_angle, s.gaps), local,
                            (np.asarray(L, rd), np.asarray(a, rd), np.asarray(g, rd)))
                for L, a, g in zip(geo.distance, geo.view_angle, geo.gaps)]
    local = local.reselected(variants)
    if window is None:  # the image's Nyquist frequency at the moiré filter's cutoff, in whole micrometres
        pitch = min(pitch, math.floor(0.5 / local.plan.low_frequency * 1e6 + 1e-6) * 1e-6)
        image_shape = tuple(int(max(2, round(s / pitch))) for s in size)
    theta_max = float(np.degrees(geo.view_angle[:, 0].max()))
    memory_check()
    computed = (["tiles route: the panel rendered densely by render_panel_tiles (tiles at the pixels' scale, each "
                 "the local flat stack seen along its chief ray); render_panel gives the lattice route's image"]
                if d.route == "tiles" else [])
    computed += [f"lattice route over a curved panel ({shape.width * 1e3:.4g} x {shape.height * 1e3:.4g} mm, sag "
                f"{shape.sag * 1e3:.4g} mm): the local closed form at {nodes[0]} x {nodes[1]} nodes "
                f"({spacing * 1e3:.3g} mm apart), each seen along its chief ray (up to {theta_max:.3g} deg off the "
                f"normal at the region's corners and edges), interpolated; the moiré phases traced through the "
                f"surfaces at every sample",
                f"moiré image {image_shape[0]} x {image_shape[1]} at {pitch * 1e3:.3g} mm "
                f"({size[0] * 1e3:.4g} x {size[1] * 1e3:.4g} mm of the front layer's UV)"]
    skipped = ["the retinal intensity at the pixels' scale (no panel-sized field: the moiré image, the local "
               "visibility and the worst spot only)"] + list(d.skipped)
    pp = PanelPlan(shape=shape, depths=depths, eye=eye, local=local, uv_size=uv_size, pitch=float(pitch),
                   image_shape=image_shape, center=(float(center[0]), float(center[1])), nodes=nodes, node_box=box,
                   spacing=float(spacing))
    lp = local.plan
    return Plan(shape=image_shape, dx=float(pitch), retina_dx=float(pitch * d.nom["eye_length"] / d.L),
                band=lp.band, cutoff=lp.cutoff, window=tuple(float(s) for s in size), window_chosen=window is None,
                layers=tuple(d.used), emitters=tuple(d.emitters), propagate=(), periodic=False, route=d.route,
                center=pp.center, flat_sizes=tuple(None for _ in scene.layers),
                surface_uv=tuple(None for _ in scene.layers), beats=lp.beats, low_frequency=lp.low_frequency,
                margin=0, coherence=scene.coherence, realizations=1, batch=1, computed=tuple(computed),
                skipped=tuple(skipped), panel=pp)


def plan_render(scene) -> Plan:
    """Plan the render of a scene (host-side, from the values the scene was built with); see the module docstring.

    Raises ``ValueError`` for a plan that would give a wrong result (or not fit in memory) and warns
    (:class:`~wavemoire.SamplingWarning`) about a coarse one.
    """
    d = _Draft(scene)
    for stage in (_layers, _channels, _route):
        stage(d)
    if d.panel is not None:
        return _panel(d)
    for stage in (_sampling, _beats, _window, _route_parts, _linear_eye, _eye, _lines, _memory_check):
        stage(d)
    return Plan(shape=tuple(int(s) for s in d.shape), dx=float(d.dx),
                retina_dx=float(d.dx * d.nom["eye_length"] / d.L), band=float(d.band), cutoff=tuple(d.cut),
                window=d.window, window_chosen=scene.window is None, layers=tuple(d.used),
                emitters=tuple(d.emitters), propagate=d.propagate, periodic=d.periodic, route=d.route,
                center=d.center, flat_sizes=d.flat_sizes, surface_uv=d.surface_uv, beats=d.beats,
                low_frequency=float(d.low), margin=d.margin, coherence=scene.coherence,
                realizations=scene.realizations if scene.coherence != "coherent" else 1, batch=d.batch,
                computed=tuple(d.computed), skipped=tuple(d.skipped))
