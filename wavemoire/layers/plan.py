"""The render plan: what :func:`~wavemoire.render` computes for a scene and what it leaves out, as a record (made by
:func:`~wavemoire.layers.planner.plan_render` when the scene is built)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..color import RGB_WAVELENGTHS
from ..moire.component import MoireComponent
from .patterns import COLOURS

__all__ = ["Plan", "PanelPlan", "colour_of"]


def colour_of(wavelength: float) -> str:
    """The display colour (``"red"``, ``"green"``, ``"blue"``) nearest a wavelength (m)."""
    return COLOURS[int(np.argmin(np.abs(np.asarray(RGB_WAVELENGTHS) - wavelength)))]


@dataclass(frozen=True)
class PanelPlan:
    """The lattice route of a whole curved panel (:mod:`wavemoire.moire.panel`), all SI in the front layer's frame.

    Attributes:
        shape: the layers' :class:`~wavemoire.mesh.panel.PanelShape`; ``depths`` each layer's distance behind the
            front along z (the gaps summed); ``eye`` the eye lens centre ``(x, y, z)``.
        local: the flat stack seen at each node (the scene's layers without their surfaces; its closed-form
            selection serves the nodes' range of distances, angles and gaps).
        uv_size: the panel's ``(height, width)`` unrolled; ``pitch``, ``image_shape`` and ``center`` ``(v, u)`` the
            moiré image's sampling and region; ``nodes`` ``(Ny, Nx)`` and ``spacing`` the closed form's nodes over
            the region.
    """

    shape: object
    depths: tuple[float, ...]
    eye: tuple[float, float, float]
    local: object
    uv_size: tuple[float, float]
    pitch: float
    image_shape: tuple[int, int]
    center: tuple[float, float]
    nodes: tuple[int, int]
    node_box: tuple[float, float, float, float]
    spacing: float

    def as_dict(self) -> dict:
        return {"shape": asdict(self.shape), "depths": list(self.depths), "eye": list(self.eye),
                "uv_size": list(self.uv_size), "pitch": self.pitch, "image_shape": list(self.image_shape),
                "center": list(self.center), "nodes": list(self.nodes), "spacing": self.spacing}


@dataclass(frozen=True)
class Plan:
    """What :func:`~wavemoire.render` computes for a scene, and what it leaves out (all SI; frequencies cycles/m on
    the front plane).

    Attributes:
        shape: front-plane (and retina) samples ``(ny, nx)``.
        dx: front-plane sample pitch (m).
        retina_dx: retina sample pitch ``dx d / L`` (m).
        band: highest pattern harmonic kept (cycles/m, front plane) by the plane and surface routes; on the lattice
            route (harmonics chosen by what reaches the eye) the band the predicted beats were found in.
        cutoff: the eye's coherent cutoff ``D/(2λL)`` per wavelength (``None`` without a pupil).
        window: ``(height, width)`` of the front-plane window (m); ``window_chosen``: by the planner.
        layers: indices of the layers rendered (front to back).
        emitters: per wavelength, the ``(layer, channel)`` pairs that emit (``channel`` a colour for a PenTile,
            else ``None``); a wavelength without any is skipped.
        propagate: per gap between rendered layers, whether the field is propagated across it (not for zero gaps).
        periodic: gaps propagated circularly (a periodic window) rather than with zero padding.
        center: ``(y, x)`` (m) of the window's centre sample on the front plane (a tile; ``(0, 0)`` on the axis).
        route: ``"lattice"``, ``"plane"`` or ``"surface"`` (see :class:`~wavemoire.Scene`).
        flat_sizes: on the surface route, per layer, the ``(height, width)`` (m) of the flat rectangle a flat layer
            is given (``None`` for a layer with its own surface).
        surface_uv: for the sampled methods, each curved layer's UVs as built (flattened; the texture is sampled
            over each face's UV box, which must be concrete), else ``None``.
        beats: the strongest predicted moiré beats (front plane), strongest first.
        low_frequency: beats below this (half the smallest layer fundamental) are moiré, not the layers' own
            structure.
        margin: samples synthesised past each edge of the window and cropped: on the lattice route for the moiré
            image's filter; on the plane route (a non-periodic window, a soft pupil) for the linear eye; else 0.
        realizations, batch: partial-coherence realizations and how many run at once.
        computed, skipped: what is computed, and what is left out and why (one line each).
        panel: on the lattice route of a curved panel (:func:`~wavemoire.render_panel`), its :class:`PanelPlan`;
            else ``None``.
    """

    shape: tuple[int, int]
    dx: float
    retina_dx: float
    band: float
    cutoff: tuple[float | None, ...]
    window: tuple[float, float]
    window_chosen: bool
    layers: tuple[int, ...]
    emitters: tuple[tuple[tuple[int, str | None], ...], ...]
    propagate: tuple[bool, ...]
    periodic: bool
    center: tuple[float, float]
    route: str
    flat_sizes: tuple[tuple[float, float] | None, ...]
    surface_uv: tuple[tuple[float, ...] | None, ...]
    beats: tuple[MoireComponent, ...]
    low_frequency: float
    margin: int
    coherence: str
    realizations: int
    batch: int
    computed: tuple[str, ...]
    skipped: tuple[str, ...]
    panel: "PanelPlan | None" = None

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
        out["beats"] = [b.as_dict() for b in self.beats]
        out["panel"] = None if self.panel is None else self.panel.as_dict()
        return out

    def __str__(self) -> str:
        lines = [f"front-plane grid {self.shape[0]} x {self.shape[1]} at {self.dx * 1e6:.3f} um "
                 f"({self.window[0] * 1e3:.3f} x {self.window[1] * 1e3:.3f} mm, "
                 f"{'chosen by the planner' if self.window_chosen else 'given'}), retina pitch "
                 f"{self.retina_dx * 1e6:.4f} um, " + ("harmonics chosen by what reaches the eye (lattice route)"
                                                          if self.route == "lattice" else
                                                          f"harmonics to {self.band * 1e-3:.3f} cycles/mm")]
        lines += [f"computed: {c}" for c in self.computed] + [f"skipped: {s}" for s in self.skipped]
        return "\n".join(lines)
