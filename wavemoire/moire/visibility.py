"""``visibility``: how visible a scene's moiré is, one smooth number for gradient descent; ``moire_peaks``: the
components it weighs.

The moiré components ``m`` of the retinal intensity (two or more layers involved; a layer's own harmonics are left
out) have contrasts ``C_m`` at front-plane frequencies ``F_m``; seen from the viewing distance ``L`` they are
``u_m = |F_m| L π/180`` cycles per degree, and the eye's contrast sensitivity ``S(u)`` turns each into a multiple of
its detection threshold. The visibility pools them (Minkowski summation, ``β = 2`` by default: the energy of the
suprathreshold moiré):

``V = (Σ_m (S(u_m) C_m)^β)^(1/β)``

With Barten's CSF (absolute) ``V >= 1`` means the moiré can be seen. Contrasts come from the closed-form lattice
spectrum (``source="theory"``, :mod:`wavemoire.moire.spectrum`: exact for the coherent render of flat lattices in
general position, milliseconds, smooth; for incoherent light the expectation of the random-phase render; with
``model="geometric"`` the intensity product, :mod:`wavemoire.moire.geometric`) or are measured on the rendered retina at the same frequencies
(``source="retina"``: any scene the render takes, the ``count`` strongest components chosen by the theory when it
applies, else the predicted beats of the plan).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._numerics import safe_sqrt
from ..layers.render import MODELS
from ..layers.scene import Scene
from .component import MoireComponent
from .csf import CSFS, contrast_sensitivity, cycles_per_degree
from .iso import ISO_COUNT, iso_ratio
from .selection import selection
from .spectrum import check_scene, lattice_spectrum

__all__ = ["visibility", "moire_peaks", "SOURCES", "spectrum", "iso_judgement"]

SOURCES = ("theory", "retina")
MIN_BINS = 3
"""A component is measured on the retina when it has at least this many periods in the window along one axis."""


def _options(fn, scene, csf_name, beta, luminance, field, count):
    """Check the options; returns the scene to use (its values checked, :func:`wavemoire._checks.scene`)."""
    scene = _checks.scene(fn, scene)
    _checks.method(fn, "csf", csf_name, CSFS)
    if not (isinstance(beta, int | float) and 1 <= beta < float("inf")):
        raise ValueError(f"{fn}: beta must be a number >= 1 (the Minkowski exponent); got {beta!r}")
    for name, value in (("luminance", luminance), ("field", field)):
        if not (isinstance(value, int | float) and 0 < value < float("inf")):
            raise ValueError(f"{fn}: {name} must be a finite number > 0 ({'cd/m²' if name == 'luminance' else 'degrees'}"
                             f"); got {value!r}")
    _checks.positive_int(fn, "count", count)
    return scene


def _weights(scene, freq, csf_name, luminance, field):
    """``(cycles/degree, S)`` of front-plane frequencies ``(..., 2)``."""
    u = cycles_per_degree(safe_sqrt(jnp.sum(freq**2, axis=-1)), scene.distance)
    if csf_name == "barten-1999":
        pupil = scene.eye.pupil_diameter
        return u, contrast_sensitivity(u, csf=csf_name, luminance=luminance, field=field,
                                       pupil=None if pupil is None else 1e3 * jnp.reshape(pupil, ()))
    return u, contrast_sensitivity(u, csf=csf_name, luminance=luminance, field=field)


def _pool(x, beta):
    """``(Σ x^β)^(1/β)`` for ``x = S C >= 0`` given as ``x²``, with safe gradients at zero."""
    x2 = x
    pos = x2 > 0
    powered = jnp.where(pos, jnp.where(pos, x2, 1.0) ** (beta / 2), 0.0)
    total = jnp.sum(powered)
    ok = total > 0
    return jnp.where(ok, jnp.where(ok, total, 1.0) ** (1 / beta), 0.0)


ERROR_FACTOR = 1.0
"""Estimated truncation error = this times the difference between the reported figure and the same figure from the
selection's finer level (``FINER`` = 2 times smaller tolerances; checked in ``benchmarks/accuracy.py``)."""


def _pooled(component, moire, s, beta):
    contrast2 = 4 * (jnp.real(component) ** 2 + jnp.imag(component) ** 2)
    return _pool(jnp.where(moire, s**2 * contrast2, 0.0), beta)


def closed_form_model(scene, model: str) -> str:
    """The closed form that computes ``model`` for this scene: ``"geometric"`` for the geometric model and for
    wave optics of layers in contact (:func:`in_contact`, the same image), else ``"wave"``. The jitted programs
    take this one, so that both models of a scene in contact share one compiled program."""
    return "geometric" if model == "geometric" or in_contact(scene) else "wave"


def _components(scene, closed_form: str) -> int:
    """How many moiré components the scene's closed form (``closed_form_model``'s answer) holds."""
    if closed_form == "geometric":
        from .geometric import geometric_selection

        return geometric_selection(scene).components
    return selection(scene).components


def spectrum(scene, model: str = "wave", band=None, fn: str = "visibility"):
    """The scene's closed-form moiré :class:`~wavemoire.moire.spectrum.Spectrum` under ``model``: ``"wave"``
    (:func:`~wavemoire.moire.spectrum.lattice_spectrum`, at the scene's coherence) or ``"geometric"``
    (:func:`~wavemoire.moire.geometric.geometric_spectrum`)."""
    if closed_form_model(scene, model) == "geometric":
        from .geometric import geometric_spectrum

        return geometric_spectrum(scene, fn=fn, band=band)
    return lattice_spectrum(scene, fn=fn, band=band)


def in_contact(scene) -> bool:
    """Incoherent (or partial) light through layers all in contact with the emitter (every gap zero as built): each
    point's light crosses the layers where it is emitted, so wave optics makes exactly the intensity product with
    the pupil's OTF, the geometric closed form (exact: the wave form's sum over pairs of harmonics would converge
    only like the tail of a sharp edge's series, ``1/N``). Static: from the gaps the scene was built with."""
    return scene.plan.coherence != "coherent" and all(g == 0 for g in scene.nominal["gaps"])


@eqx.filter_jit
def _theory(scene, csf_name, beta, luminance, field, band=None, model="wave"):
    spec = spectrum(scene, model, band)
    _, s = _weights(scene, spec.frequency, csf_name, luminance, field)
    value = _pooled(spec.component, spec.moire, s, beta)
    error = ERROR_FACTOR * jnp.abs(value - _pooled(spec.finer, spec.moire, s, beta))
    if spec.converged is not None:  # a band override: what the band leaves out, against the finer level
        error = jnp.abs(value - _pooled(spec.converged, spec.moire, s, beta))
    if spec.half_nodes is not None:  # the quadrature over the emitter's directions (or the OTF's)
        error = error + jnp.abs(value - _pooled(spec.half_nodes, spec.moire, s, beta))
    return value, error


def _measured_frequencies(fn, scene, count, csf_name, luminance, field, model="wave"):
    """The ``count`` components weighed on the retina: the theory's strongest weighted ones (traced frequencies,
    the selection fixed by the scene as built), or the plan's predicted beats (fixed)."""
    try:
        check_scene(fn, scene)
    except ValueError:
        beats = scene.plan.beats[:count]
        if not beats:
            raise ValueError(f"{fn}: scene: the plan predicts no moiré beats to measure") from None
        return jnp.asarray(np.array([b.frequency for b in beats]), jnp.result_type(scene.distance))
    return _peak_arrays(scene, csf_name, float(luminance), float(field), int(count),
                        closed_form_model(scene, model))[1]


def visibility(scene: Scene, *, csf: str = "barten", beta: float = 2.0, luminance: float = 100.0, field: float = 10.0,
               source: str = "theory", count: int = 16, key=None, error: bool = False, band: float | None = None,
               model: str = "wave"):
    """The CSF-weighted visibility ``V`` of a scene's moiré (module docstring); a scalar, differentiable in every
    traced leaf of the scene (pattern pitch, angle, offset, gaps, distance, the eye's focus, the viewing angle).

    Args:
        scene: a :class:`~wavemoire.Scene`.
        csf: ``"barten"`` (Barten 2003, absolute, the default), ``"barten-1999"`` (his physical model, for the
            scene eye's pupil) or ``"mannos-sakrison"`` (relative).
        beta: Minkowski pooling exponent (>= 1; 2: energy; large: the most visible component).
        luminance: mean luminance of the display (cd/m², Barten's CSFs).
        field: angular size of the display region watched (degrees, Barten's CSFs).
        source: ``"theory"`` (the closed-form lattice spectrum of flat scenes, coherent or incoherent: fast and smooth) or
            ``"retina"`` (render the scene and measure the ``count`` strongest components on it).
        count: components measured for ``source="retina"``.
        key: the partial-coherence key for ``source="retina"``.
        error: also return the estimated truncation error of ``V`` (``source="theory"``): ``(V, error)``. The
            harmonics kept follow ``scene.rtol``; with ``Scene(band=...)`` the error includes what the band leaves
            out, and a :class:`~wavemoire.SamplingWarning` says when it exceeds ``rtol``.
        band: evaluate at this band instead (cycles/m, ``source="theory"``): harmonics tapered as the render
            synthesises them, e.g. ``scene.plan.band`` for the moiré the render shows; the error is then what the
            band leaves out (no warning).
        model: ``"wave"`` (wave optics at the scene's coherence: coherent, or incoherent in closed form, a partial
            scene's expectation) or ``"geometric"`` (the intensity-product model, :mod:`wavemoire.moire.geometric`).

    Jit with ``eqx.filter_jit``; the frequencies weighed move with the traced parameters (the set of components is
    fixed when the scene is built).
    """
    fn = "visibility"
    scene = _options(fn, scene, csf, beta, luminance, field, count)
    _checks.method(fn, "source", source, SOURCES)
    if not isinstance(error, bool):
        raise ValueError(f"{fn}: error must be True or False; got {error!r}")
    if band is not None and not (isinstance(band, int | float) and 0 < band < float("inf")):
        raise ValueError(f"{fn}: band must be None or a finite number > 0 (cycles/m); got {band!r}")
    _checks.method(fn, "model", model, MODELS)
    if source == "theory":
        check_scene(fn, scene)
        value, estimate = _theory(scene, csf, float(beta), float(luminance), float(field),
                                  None if band is None else float(band), closed_form_model(scene, model))
        if band is None:
            _warn_band(fn, scene, value, estimate)
        _warn_empty(fn, scene, value)
        return (value, estimate) if error else value
    if band is not None:
        raise ValueError(f"{fn}: band is for source='theory' (the render's band is the scene's)")
    if error:
        raise ValueError(f"{fn}: error=True is for source='theory' (the retina's measurement error is its "
                         f"sampling: docs/visibility.md)")
    from .measure import moire_contrast
    from ..layers.render import render

    freq = _measured_frequencies(fn, scene, count, csf, luminance, field, model)
    # A component within the Hann window's main lobe around DC (under 2 bins along both axes: fewer than 2
    # periods in the window) cannot be measured: it is faded out between 2 and 3 bins (C¹), with a warning.
    height, width = scene.plan.window
    bins = jnp.maximum(jnp.abs(freq[:, 0]) * width, jnp.abs(freq[:, 1]) * height)
    t = jnp.clip(bins - MIN_BINS + 1, 0.0, 1.0)
    measurable = t * t * (3 - 2 * t)
    concrete = _checks.concrete(bins)
    if concrete is not None and np.any(concrete < MIN_BINS):
        from .._sampling import warn

        short = sorted(float(1 / np.hypot(*np.asarray(f))) for f, b in zip(np.asarray(freq), concrete)
                       if b < MIN_BINS)
        warn(f"{fn}: source='retina': {len(short)} of the {len(concrete)} components weighed have fewer than "
             f"{MIN_BINS} periods in the {height * 1e3:.3g} x {width * 1e3:.3g} mm window (periods "
             f"{', '.join(f'{p * 1e3:.3g}' for p in short[:4])} mm) and are left out; a window of "
             f"{MIN_BINS * max(short) * 1e3:.3g} mm measures them", stacklevel=2)
    retina = render(scene, key=key, model=model)
    contrast = jax.vmap(lambda f: moire_contrast(retina, f))(freq)
    _, s = _weights(scene, freq, csf, luminance, field)
    return _pool((measurable * s * contrast) ** 2, float(beta))


def _warn_empty(fn, scene, value):
    """Warn (once per scene) where no moiré component reaches the pupil (``V`` exactly 0): it is then the answer,
    and a user should know it is not a small number but nothing at all."""
    v = _checks.concrete(value)
    holder = scene.closed_form
    if v is None or float(v) != 0.0 or getattr(holder, "warned_empty", False):
        return
    holder.warned_empty = True
    sel = selection(scene)
    from .._sampling import warn

    warn(f"{fn}: no moiré component of this stack reaches the pupil (every beat of two layers' harmonics, examined "
         f"to {sel.bank * 1e-3:.4g} cycles/mm, lies past the eye's cutoff or below rtol {scene.rtol:g}): the "
         f"visibility is 0 because nothing of the moiré is imaged", stacklevel=3)


def _warn_band(fn, scene, value, estimate):
    """With a band override, warn (once per scene) where its estimated error exceeds ``rtol``."""
    if scene.band is None:
        return
    v, e = _checks.concrete(value), _checks.concrete(estimate)
    holder = scene.closed_form
    if v is None or e is None or getattr(holder, "warned", False) or not float(e) > scene.rtol * float(v):
        return
    holder.warned = True
    from .._sampling import warn

    relative = f" ({float(e) / float(v):.2g} relative)" if float(v) > 0 else ""
    warn(f"{fn}: band {scene.band:.4g} cycles/m: estimated error {float(e):.3g} of V = {float(v):.4g}{relative} "
         f"exceeds rtol {scene.rtol:g}; leave band=None for the harmonics that reach the eye", stacklevel=3)


@eqx.filter_jit
def _peak_arrays(scene, csf_name, luminance, field, count, model="wave"):
    spec = spectrum(scene, model)
    u, s = _weights(scene, spec.frequency, csf_name, luminance, field)
    contrast = jnp.where(spec.moire, 2 * jnp.abs(spec.component), 0.0)
    error = ERROR_FACTOR * 2 * jnp.abs(spec.component - spec.finer)
    if spec.converged is not None:
        error = 2 * jnp.abs(spec.component - spec.converged)
    if spec.half_nodes is not None:
        error = error + 2 * jnp.abs(spec.component - spec.half_nodes)
    top = jax.lax.top_k(s * contrast, count)[1]
    worst = jax.lax.top_k(iso_ratio(contrast, u), min(ISO_COUNT, contrast.shape[0]))[1]  # the ISO judgement's
    return (top, spec.frequency[top], u[top], contrast[top], s[top], error[top], spec.orders[top],
            2 * jnp.abs(spec.channels[:, top]), spec.frequency[worst], u[worst], contrast[worst])


def peak_arrays(scene: Scene, *, csf: str = "barten", luminance: float = 100.0, field: float = 10.0, count: int = 8,
                model: str = "wave"):
    """The ``count`` most visible moiré components as arrays (traced; for sweeps): ``{"frequency" (count, 2),
    "cycles_per_degree", "contrast", "weight", "visibility", "error", "orders" (count, 2N), "iso_ratio" (the
    contrast over the ISO 9241-303 limit), "channel_contrast" (channels, count): each lit channel's own}``."""
    fn = "moire_peaks"
    scene = _options(fn, scene, csf, 2.0, luminance, field, count)
    _checks.method(fn, "model", model, MODELS)
    check_scene(fn, scene)
    model = closed_form_model(scene, model)
    components = _components(scene, model)
    if count > components:
        raise ValueError(f"{fn}: count must be at most the {components} moiré components the closed form holds for "
                         f"this scene; got {count}")
    top, freq, u, contrast, s, error, orders, per, f_iso, u_iso, c_iso = _peak_arrays(
        scene, csf, float(luminance), float(field), int(count), model)
    return {"frequency": freq, "cycles_per_degree": u, "contrast": contrast, "weight": s, "visibility": s * contrast,
            "error": error, "orders": orders, "iso_ratio": iso_ratio(contrast, u), "channel_contrast": per,
            "iso_worst": {"frequency": f_iso, "cycles_per_degree": u_iso, "contrast": c_iso}}


def moire_peaks(scene: Scene, *, csf: str = "barten", luminance: float = 100.0, field: float = 10.0,
                count: int = 8, model: str = "wave") -> list[MoireComponent]:
    """The ``count`` moiré components that :func:`visibility` weighs most (host-side), most visible first; each
    with its ISO 9241-303 judgement (``iso_limit``, ``iso_pass``) and, for several lit channels, each one's contrast
    (``channel_contrast``; ``contrast`` is the white screen's luminance contrast)."""
    arrays = peak_arrays(scene, csf=csf, luminance=luminance, field=field, count=count, model=model)
    out = []
    lit = [scene.wavelengths[i] for i, e in enumerate(scene.plan.emitters) if e]
    for j in range(count):
        o = np.rint(np.asarray(arrays["orders"][j])).astype(int)
        per = tuple(float(x) for x in np.asarray(arrays["channel_contrast"][:, j])) if len(lit) > 1 else None
        out.append(MoireComponent(tuple(float(x) for x in arrays["frequency"][j]), float(arrays["contrast"][j]),
                                  float(arrays["cycles_per_degree"][j]), float(arrays["weight"][j]),
                                  tuple((int(o[2 * i]), int(o[2 * i + 1])) for i in range(len(o) // 2)),
                                  error=float(arrays["error"][j]), channel_contrast=per))
    return out


def iso_judgement(scene: Scene, *, count: int = 8, model: str = "wave") -> dict:
    """The scene's moiré against ISO 9241-303 (host-side; :mod:`wavemoire.moire.iso`): the ``ISO_COUNT``
    components with the largest ratio of contrast to the standard's limit at their angular frequency, the worst
    ratio, its margin (limit - contrast) and whether every component passes. JSON-ready. It shares the compiled
    program of ``moire_peaks(scene, count=count, model=model)`` (whose ``count`` components it does not need)."""
    fn = "iso_judgement"
    scene = _checks.scene(fn, scene)
    check_scene(fn, scene)
    _checks.positive_int(fn, "count", count)
    count = min(count, _components(scene, closed_form_model(scene, model)))
    worst = peak_arrays(scene, count=count, model=model)["iso_worst"]
    rows = []
    for f, u, c in zip(np.asarray(worst["frequency"]), np.asarray(worst["cycles_per_degree"]),
                       np.asarray(worst["contrast"])):
        p = MoireComponent((float(f[0]), float(f[1])), float(c), cycles_per_degree=float(u))
        rows.append({"period": p.period, "orientation": p.orientation, "cycles_per_degree": p.cycles_per_degree,
                     "contrast": p.contrast, "iso_limit": p.iso_limit, "ratio": p.contrast / p.iso_limit,
                     "pass": p.iso_pass})
    return {"standard": "ISO 9241-303: moiré fundamental contrast <= 0.07 from 0.5 to 7 cycles/degree, rising "
                        "linearly to 1 at 12 cycles/degree",
            "model": model, "worst_ratio": rows[0]["ratio"], "worst_margin": rows[0]["iso_limit"] - rows[0]["contrast"],
            "pass": bool(all(r["pass"] for r in rows)), "components": rows}
