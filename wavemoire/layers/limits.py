"""The physical limits of a built scene's values, checked where a value may have skipped its constructor.

A value enters a scene through a constructor (which checks it), or later: ``eqx.tree_at``, a parameter path of
``sweep`` / ``optimize`` (checked before the work, :func:`~wavemoire.optimizer.paths.check_values`), or a traced
value under ``jit`` / ``grad`` / ``vmap`` that no constructor saw. :func:`checked_values` is the entry points' check
of these (``render``, ``visibility``, ``moire_peaks``, through :func:`wavemoire._checks.scene`): a concrete value
outside its limit is refused at once, a traced one gets an ``error_if`` that raises at run time; either message
names the value's path in the scene (``layers[0].pattern.gap``), as a user would set it, not a kernel's argument.

``_limits()`` holds each module's limits (the physical ones: a negative gap, a zero pupil, a film of index 0 give
numbers without meaning or NaN; a pattern's angle and offset need only be finite); the constructors also check
shapes and types.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .. import _checks

# Each limit ``ok(v, pitch)`` (``pitch``: the module's own, for the limits relative to it) is written with operators
# and array methods only, so that it runs on numpy arrays for concrete values (the usual case: every un-jitted call
# of visibility checks its scene, and numpy does it in microseconds) and on JAX arrays for traced ones.


def _positive(v, pitch):
    return v > 0


def _nonnegative(v, pitch):
    return v >= 0


def _finite(v, pitch):
    return abs(v) < np.inf


def _duty(v, pitch):
    return (v > 0) & (v <= 1)


def _within_pitch(v, pitch):  # a PenTile subpixel box inside its logical pixel
    return (v > 0) & (v <= pitch * (1 + 1e-9))  # a box filling its pixel, to rounding


def _within_third(v, pitch):  # an RGB-stripe subpixel box inside its third of the pixel
    return (v > 0) & (v <= pitch * np.array([1 / 3, 1.0]) * (1 + 1e-9))


def _line(v, pitch):  # a metal line narrower than half its spacing
    return (v > 0) & (v < pitch.min() / 2)


def _below_pitch(v, pitch):  # the electrodes' gap narrower than their pitch
    return (v >= 0) & (v < pitch.min())


def _distance(v, pitch):
    from .scene import MAX_DISTANCE

    return (v > 0) & (v <= MAX_DISTANCE)


def _theta(v, pitch):
    return (v[0] >= 0) & (v[0] < np.pi / 2) & (abs(v[1]) < np.inf)


_POSITIVE = (_positive, "> 0")


def _limits():
    from ..eye.model import Eye
    from .materials import Phase, ThinFilm
    from .patterns import ITOMesh, Lines, MetalMesh, PenTile, RGBStripe
    from .scene import Scene

    box = (_within_pitch, "> 0 and no larger than the pitch (a subpixel inside its pixel)")
    placed = {"angle": (_finite, "finite (rad)"), "offset": (_finite, "finite (m)")}
    return {
        Scene: {"gaps": (_nonnegative, ">= 0 (m)"), "distance": (_distance, "> 0 and at most 1 km (m)"),
                "view_angle": (_theta, "θ in [0, π/2) rad and φ finite")},
        Eye: {"pupil_diameter": (_positive, "> 0 (m)"), "focus_distance": (_positive, "> 0 (m)"),
              "eye_length": (_positive, "> 0 (m)")},
        Lines: {"pitch": (_positive, "> 0 (m)"), "duty": (_duty, "in (0, 1]"), **placed},
        PenTile: {"pitch": (_positive, "> 0 (m)"), "green": box, "red": box, "blue": box, **placed},
        ITOMesh: {"pitch": (_positive, "> 0 (m)"), "gap": (_below_pitch, ">= 0 and smaller than the pitch (m)"),
                  **placed},
        MetalMesh: {"pitch": (_positive, "> 0 (m)"), "linewidth": (_line, "> 0 and under half the pitch (m)"),
                    **placed},
        RGBStripe: {"pitch": (_positive, "> 0 (m)"), "green": (_within_third, box[1]), "red": (_within_third, box[1]),
                    "blue": (_within_third, box[1]), **placed},
        ThinFilm: {"thickness": (_nonnegative, ">= 0 (m)"), "index": _POSITIVE, "substrate": _POSITIVE,
                   "cover": _POSITIVE},
        Phase: {"thickness": (_nonnegative, ">= 0 (m)"), "index": _POSITIVE, "surround": _POSITIVE},
    }


def _modules(scene):
    """``(path, module, getter)`` of the scene and each module in it whose values have limits."""
    yield "", scene, lambda s: s
    yield "eye.", scene.eye, lambda s: s.eye
    for i, layer in enumerate(scene.layers):
        yield f"layers[{i}].pattern.", layer.pattern, lambda s, i=i: s.layers[i].pattern
        if layer.material is not None:
            yield f"layers[{i}].material.", layer.material, lambda s, i=i: s.layers[i].material


def checked_values(fn: str, scene):
    """``scene`` with every value inside its limits (``_limits()``): a concrete value outside them raises a
    ``ValueError`` naming its path; traced values are returned with an ``error_if`` naming theirs (the run raises
    where one is outside). Concrete scenes come back unchanged."""
    limits = _limits()
    getters, checks = [], []
    for prefix, module, get in _modules(scene):
        pitch = getattr(module, "pitch", None)
        known_pitch = None if pitch is None else _checks.concrete(_checks.primal(pitch))
        for name, (ok, rule) in limits.get(type(module), {}).items():
            value = getattr(module, name)
            if value is None:
                continue
            message = (f"{fn}: {prefix}{name} must be {rule}; got {{}} (a value set after the scene was built skips "
                       f"its constructor's checks)")
            known = _checks.concrete(_checks.primal(value))
            if known is not None and (pitch is None or known_pitch is not None):  # known now (eager grad too)
                if not np.all(ok(known, known_pitch) & (abs(known) < np.inf)):
                    raise ValueError(message.format(_checks.describe(known)))
                continue
            getters.append(lambda s, get=get, name=name: getattr(get(s), name))
            checks.append((value, lambda v=value, ok=ok, pitch=pitch: jnp.all(ok(v, pitch) & (jnp.abs(v) < jnp.inf)),
                           message.format(_checks.describe(value))))
    values = _checks.require_all(checks)  # the traced ones by one run-time check
    changed = [(g, v) for g, v, (value, _, _) in zip(getters, values, checks) if v is not value]
    if not changed:
        return scene
    import equinox as eqx

    return eqx.tree_at(lambda s: [g(s) for g, _ in changed], scene, [v for _, v in changed])


__all__ = ["checked_values"]
