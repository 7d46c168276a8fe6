"""``Scene``: a stack of layers in front of an eye, with its wavelengths, coherence and window."""

from __future__ import annotations

import copy
import hashlib
import weakref

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._types import Param, PointLike
from ..eye.model import Eye
from ..retina.line_filter import LineFilter
from ..retina.spectrum import METHODS
from .layer import Layer
from .geometry import front_gap, stack_radii

__all__ = ["Scene", "Window", "COHERENCE", "ROUTES"]

COHERENCE = ("coherent", "partial", "incoherent")
ROUTES = ("lattice", "plane", "surface", "tiles")
MAX_DISTANCE = 1e3
"""The farthest viewer (m): at 1 km a 3 mm pupil resolves 0.2 m."""
MAX_REALIZATIONS = 65536
"""The most partial-coherence realizations a scene averages (each costs a coherent render)."""


class _Frozen(dict):
    """A dict that hashes (static pytree metadata must)."""

    def __hash__(self):
        return hash(tuple(sorted(self.items())))


class Window(eqx.Module):
    """The front-plane window: ``size = (height, width)`` (m) sampled at ``dx`` (m), centred on the eye's axis.

    ``center = (y, x)`` (m) places the window off the eye's axis: a tile of a larger panel (the tile's retina lies
    at ``-center d / L``). The eye's frame is shift-invariant, so a periodic tile is exactly the same region of a
    larger periodic window; a non-periodic tile differs from a larger window by the coherent point spread's slow
    tails (2.5-4.9 % in the inner half of 1-2 mm tiles, ``benchmarks/results/layers.md``), which a pupil edge of
    fixed width with overlapping tiles will remove (the full-panel work).

    ``periodic=True`` says the scene repeats with the window (every layer, as projected on the front plane, holds
    whole periods of it; the planner warns where one does not): the gaps are then propagated circularly, so the
    image is exactly periodic. By default the window is a piece of a larger panel and the gaps are propagated with
    zero padding (linear), the edges darkening over the light's spread across the gap.
    """

    size: tuple[float, float] = eqx.field(static=True)
    dx: float = eqx.field(static=True)
    periodic: bool = eqx.field(static=True)
    center: tuple[float, float] = eqx.field(static=True)

    @_checks.renamed("Window", pitch="dx")
    def __init__(self, size: PointLike, dx: float, *, periodic: bool = False, center: PointLike = (0.0, 0.0)):
        fn = "Window"
        s = np.asarray(_checks.concrete(_checks.pair(fn, "size", size, np.float64)), float)
        if np.any(s <= 0):
            raise ValueError(f"{fn}: size must be > 0 (m); got {s.tolist()}")
        p = _checks.concrete(_checks.positive(fn, "dx", dx, np.float64))
        if p is None or np.ndim(p) != 0:
            raise ValueError(f"{fn}: dx must be one concrete number (m); got {dx!r}")
        if not isinstance(periodic, bool):
            raise ValueError(f"{fn}: periodic must be True or False; got {periodic!r}")
        self.size = (float(s[0]), float(s[1]))
        self.dx = float(p)
        self.periodic = periodic
        c = _checks.concrete(_checks.pair(fn, "center", center, np.float64))
        if c is None or not np.all(np.isfinite(c)):
            raise ValueError(f"{fn}: center must be two finite numbers (y, x) in metres; got {center!r}")
        self.center = (float(c[0]), float(c[1]))

    @property
    def shape(self) -> tuple[int, int]:
        """Samples ``(ny, nx)``: the size over ``dx``, rounded (at least 2)."""
        return tuple(int(max(2, round(s / self.dx))) for s in self.size)


class Scene(eqx.Module):
    """Layers front (nearest the eye) to back, the gaps between neighbours, the eye and its distance.

    Attributes:
        layers: the :class:`~wavemoire.Layer` s, front to back (at least one emitter).
        gaps: ``(N - 1)`` distances (m) between neighbouring layers (traced).
        eye: the :class:`~wavemoire.Eye` (its focus, pupil, chromatic aberration).
        distance: from the eye lens to the front layer (m, traced).
        wavelengths: the channels (m); 632 / 532 / 473 nm are red / green / blue (static).
        coherence: ``"coherent"`` (the paper's), ``"partial"`` or ``"incoherent"`` (each emitter point
            radiating alone: the render averages ``realizations`` random-phase emitter fields, whose expectation
            the closed forms give exactly; see docs/layers.md). Static.
        realizations: emitter realizations averaged for ``"partial"`` (static).
        window: a :class:`Window`, or ``None`` for the planner to choose it.
        band: the highest pattern harmonic kept on the front plane (cycles/m), or ``None`` for the planner's choice
            (4x the eye's object-side cutoff ``D/(2λL)``).
        view_angle: ``(θ, φ)`` (rad): the eye at polar angle ``θ`` about the front layer's centre, azimuth ``φ``
            (traced; as :func:`~wavemoire.retina_field`).
        route: ``"lattice"`` (flat periodic layers: the retinal image synthesised from the plane waves that reach the
            eye, harmonics chosen by the closed form to ``rtol``: converged, an infinite panel, no window edges;
            :mod:`wavemoire.moire.synthesis`), ``"plane"`` (flat layers facing the eye, band-limited to ``band``: each
            carried across its gap by angular-spectrum propagation, the eye on the window's grid), ``"surface"`` (each
            layer's retinal image, :func:`~wavemoire.retina_field`, brought back to the front plane by
            :func:`~wavemoire.icdfr`: the paper's composition, for curved or tilted layers), ``"tiles"`` (the plane
            route on a window too large for one grid: :func:`~wavemoire.render_tiles` renders it tile by tile into an
            on-disk store; the planner checks the memory of one tile), or ``None``: the surface
            route for curved or tilted layers, the lattice route where the closed form describes the stack (coherent,
            one emitter behind transmitting layers, a pupil) and the planner chooses the sampling (no ``band`` and no
            ``window`` given: a given grid is the plane route's), else the plane route. Static.
        method, line_filter: the surface route's facet method (``"analytic"``, ``"nufft"``, ``"fft"``) and
            line-defect filter (static).
        rtol: the relative accuracy asked of the closed-form moiré (:func:`~wavemoire.visibility`,
            :func:`~wavemoire.moire_peaks`): the harmonics kept are chosen by what reaches the eye until the estimated
            truncation error is about this (default ``1e-2``; static).
        plan: the :class:`~wavemoire.Plan` of its render, made when the scene is built (from the values it is
            built with: a scene changed later by ``eqx.tree_at`` keeps its grid and band, so that it jits, vmaps and
            differentiates with one plan). Sampling that would be wrong is refused here, before any work.
    """

    layers: tuple[Layer, ...]
    gaps: jnp.ndarray
    eye: Eye
    distance: jnp.ndarray
    wavelengths: tuple[float, ...] = eqx.field(static=True)
    coherence: str = eqx.field(static=True)
    realizations: int = eqx.field(static=True)
    window: Window | None = eqx.field(static=True)
    band: float | None = eqx.field(static=True)
    view_angle: jnp.ndarray
    route: str | None = eqx.field(static=True)
    method: str = eqx.field(static=True)
    line_filter: LineFilter | None = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    nominal: dict = eqx.field(static=True)
    plan: object = eqx.field(static=True)
    closed_form: object = eqx.field(static=True)

    def __init__(self, layers, gaps: Param | tuple | list, eye: Eye, distance: Param, wavelengths=(532e-9,),
                 coherence: str = "coherent", realizations: int = 16, window: Window | None = None,
                 band: float | None = None, *, view_angle: PointLike = (0.0, 0.0), route: str | None = None,
                 method: str = "analytic", line_filter: LineFilter | None = None, rtol: float = 1e-2):
        fields = Scene.checked("Scene", layers=layers, gaps=gaps, eye=eye, distance=distance,
                               wavelengths=wavelengths, coherence=coherence, realizations=realizations,
                               window=window, band=band, view_angle=view_angle, route=route, method=method,
                               line_filter=line_filter, rtol=rtol)
        for name, value in fields.items():
            setattr(self, name, value)
        fn = "Scene"
        self.nominal = self._nominal(fn)
        from .planner import plan_render

        self.plan = plan_render(self)
        object.__setattr__(self.plan, "_scene", weakref.ref(self))  # for Plan.moire_error (not a field)
        self.closed_form = None
        self.closed_form = self._holder()

    @staticmethod
    def checked(fn: str, *, layers, gaps, eye, distance, wavelengths, coherence, realizations, window, band,
                view_angle, route, method, line_filter, rtol) -> dict:
        """The constructor's checks of its arguments (a ``ValueError`` naming the argument and what is allowed),
        returning the fields as the scene keeps them: also how a value set into a built scene by a parameter path is
        checked (:func:`~wavemoire.optimizer.paths.check_values`), without planning it again."""
        out = {}
        layers = tuple(layers) if not isinstance(layers, Layer) else (layers,)
        if not layers or any(not isinstance(layer, Layer) for layer in layers):
            raise ValueError(f"{fn}: layers must be a non-empty sequence of wavemoire.Layer, front to back")
        if not any(layer.emitter for layer in layers):
            raise ValueError(f"{fn}: layers: at least one layer must emit (Layer(..., emitter=True)): nothing lights "
                             f"the stack")
        rd = jnp.result_type(float)
        g = _checks.real(fn, "gaps", gaps, rd)
        g = jnp.atleast_1d(g) if g.ndim == 0 and len(layers) == 2 else g
        if g.shape != (len(layers) - 1,):
            raise ValueError(f"{fn}: gaps must hold one distance per pair of neighbouring layers ({len(layers) - 1} "
                             f"for {len(layers)} layers, m); got shape {g.shape}")
        g = _checks.require(g, lambda v=_checks.host(g): ((abs(v) < np.inf) & (v >= 0)).all(),
                            f"{fn}: gaps must be finite and >= 0 (m); got {_checks.describe(g)}")
        if not isinstance(eye, Eye):
            raise ValueError(f"{fn}: eye must be a wavemoire.Eye; got {type(eye).__name__}")
        lam = np.atleast_1d(np.asarray(_checks.concrete(_checks.positive(fn, "wavelengths", wavelengths, rd)), float))
        if lam.ndim != 1 or not np.all((lam >= 300e-9) & (lam <= 1100e-9)):
            raise ValueError(f"{fn}: wavelengths must be a sequence of wavelengths in [300 nm, 1100 nm] (m); got "
                             f"{np.asarray(wavelengths).tolist()}")
        _checks.method(fn, "coherence", coherence, COHERENCE)
        _checks.positive_int(fn, "realizations", realizations)
        if realizations > MAX_REALIZATIONS:
            raise ValueError(f"{fn}: realizations must be <= {MAX_REALIZATIONS} (each costs a coherent render; "
                             f"the closed forms of visibility and moire_peaks give the incoherent moiré exactly); got "
                             f"{realizations!r}")
        if window is not None and not isinstance(window, Window):
            raise ValueError(f"{fn}: window must be a wavemoire.Window or None; got {type(window).__name__}")
        if band is not None and not (isinstance(band, int | float) and 0 < band < float("inf")):
            raise ValueError(f"{fn}: band must be None or a finite number > 0 (cycles/m); got {band!r}")
        out["layers"] = layers
        out["gaps"] = g
        out["eye"] = eye
        d = _checks.scalar(fn, "distance", _checks.positive(fn, "distance", distance, rd))
        out["distance"] = _checks.require(d, lambda v=_checks.host(d): v <= MAX_DISTANCE,
                                          f"{fn}: distance must be at most {MAX_DISTANCE:g} m (farther, a pupil "
                                          f"resolves nothing of a display); got {_checks.describe(d)}")
        out["wavelengths"] = tuple(float(x) for x in lam)
        out["coherence"] = coherence
        out["realizations"] = int(realizations)
        out["window"] = window
        out["band"] = None if band is None else float(band)
        angles = _checks.pair(fn, "view_angle", view_angle, rd, unit="rad")
        out["view_angle"] = _checks.require(angles, lambda v=_checks.host(angles): (v[0] >= 0) & (v[0] < np.pi / 2),
                                            f"{fn}: view_angle θ must lie in [0, π/2) rad; got "
                                            f"{_checks.describe(angles)}")
        if route is not None:
            _checks.method(fn, "route", route, ROUTES)
        out["route"] = route
        out["method"] = _checks.method(fn, "method", method, METHODS)
        if line_filter is not None and not isinstance(line_filter, LineFilter):
            raise ValueError(f"{fn}: line_filter must be a wavemoire.LineFilter or None; got "
                             f"{type(line_filter).__name__}")
        out["line_filter"] = line_filter
        if not (isinstance(rtol, int | float) and not isinstance(rtol, bool) and 1e-8 <= rtol <= 0.5):
            raise ValueError(f"{fn}: rtol must be a number in [1e-8, 0.5] (the relative accuracy of the closed-form "
                             f"moiré); got {rtol!r}")
        out["rtol"] = float(rtol)
        return out

    def _holder(self, variants=()):
        from ..moire.selection import Holder

        return Holder(self, variants)

    def rebuilt(self, **changes) -> "Scene":
        """A new scene from this one's current (concrete) values and choices, with ``changes`` (constructor
        arguments) applied: planned and selected anew for its own parameters (e.g. an optimum found by changing
        leaves with ``eqx.tree_at``, whose plan was made for the starting values)."""
        args = dict(layers=self.layers, gaps=self.gaps, eye=self.eye, distance=self.distance,
                    wavelengths=self.wavelengths, coherence=self.coherence, realizations=self.realizations,
                    window=self.window, band=self.band, view_angle=self.view_angle, route=self.route,
                    method=self.method, line_filter=self.line_filter, rtol=self.rtol)
        unknown = sorted(set(changes) - set(args))
        if unknown:
            raise ValueError(f"Scene.rebuilt: unknown arguments {unknown}; allowed: {sorted(args)}")
        args.update(changes)
        return Scene(**args)

    def reselected(self, variants=(), *, rtol: float | None = None) -> "Scene":
        """This scene (concrete) with its closed-form selection made anew from its values (after its patterns were
        widened by :meth:`~wavemoire.layers.patterns.Pattern.covering`, or at an optimum), to serve also the
        concrete ``variants`` (scenes of the same structure whose parameters a sweep or an optimisation will visit),
        to ``rtol`` if given. The plan (grid, band, window) is kept."""
        out = copy.copy(self)
        if rtol is not None:
            if not (isinstance(rtol, int | float) and 1e-8 <= rtol <= 0.5):
                raise ValueError(f"Scene.reselected: rtol must be a number in [1e-8, 0.5]; got {rtol!r}")
            object.__setattr__(out, "rtol", float(rtol))
        object.__setattr__(out, "closed_form", None)
        object.__setattr__(out, "closed_form", out._holder(variants))
        return out

    def _nominal(self, fn) -> dict:
        """The geometry the scene was built with (concrete), from which the render is planned: the plan (grid,
        band, window) must not depend on traced values, so that a scene jits, vmaps and differentiates with one
        plan."""
        values = {"distance": self.distance, "gaps": self.gaps, "eye_length": self.eye.eye_length,
                  "focus_distance": self.eye.focus_distance, "view_angle": self.view_angle}
        if self.eye.pupil_diameter is not None:
            values["pupil_diameter"] = self.eye.pupil_diameter
        out = {}
        for name, value in values.items():
            v = _checks.concrete(value)
            if v is None:
                raise ValueError(f"{fn}: {name}: build scenes from concrete values (outside jit), then trace them: "
                                 f"the render is planned from the values the scene is built with")
            if name not in ("gaps", "view_angle") and np.ndim(v) != 0:
                raise ValueError(f"{fn}: eye.{name} must be one number for a scene (vmap over scenes instead); got "
                                 f"shape {np.shape(v)}")
            out[name] = tuple(float(x) for x in np.ravel(v)) if name in ("gaps", "view_angle") else float(v)
        out.setdefault("pupil_diameter", None)
        return _Frozen(out)

    def digest(self) -> str:
        """A hex digest of everything the scene computes from: its concrete leaves and static choices (host-side;
        the key of the closed form's cached selection and of a tiled render's store)."""
        h = hashlib.sha256()
        for leaf in jax.tree_util.tree_leaves(self):
            h.update(np.asarray(leaf).tobytes())
        h.update(repr((self.nominal, self.eye.pupil_edge, self.eye.chromatic, self.plan.window, self.plan.center,
                       self.plan.dx, self.plan.layers,
                       self.plan.emitters, self.wavelengths, self.band, self.rtol, self.coherence, self.realizations,
                       [(type(layer.pattern).__name__, layer.pattern.nominal, getattr(layer.pattern, "channels", None),
                         getattr(layer.pattern, "kind", None), layer.emitter, type(layer.material).__name__)
                        for layer in self.layers])).encode())
        return h.hexdigest()

    def radii(self) -> jnp.ndarray:
        """Distance (m) from the eye lens to each layer, front to back."""
        return stack_radii(self.distance, self.gaps)

    def front_gaps(self) -> jnp.ndarray:
        """Each gap as the render carries it on the front plane, ``g_k L² / (R_k R_{k+1})`` (m)."""
        r = self.radii()
        return front_gap(self.gaps, r[:-1], r[1:], self.distance)
