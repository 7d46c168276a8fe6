"""``Layer``: a patterned, semi-transparent (or emitting) layer of a display stack."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import trimesh

from ..retina.surface import Surface
from .materials import Amplitude, Material
from .patterns import Pattern

__all__ = ["Layer"]


class Layer(eqx.Module):
    """One layer of a stack.

    The pattern's fill fraction ``p(x)`` says where the material is: the layer's transmittance is
    ``t_bare + (t_material - t_bare) p(x)`` at each wavelength. An emitter (``emitter=True``) instead sends light
    where the pattern is (field amplitude ``p(x)``; its light heads for the eye lens centre, docs/layers.md) and, if it
    has a material, transmits the light of the layers behind it like any other layer; an emitter without a material is
    treated as opaque to what lies behind it (an OLED panel's own backplane).

    Attributes:
        pattern: a :class:`~wavemoire.Lines`, :class:`~wavemoire.PenTile`, :class:`~wavemoire.RGBStripe`,
            :class:`~wavemoire.ITOMesh` or :class:`~wavemoire.MetalMesh`.
        material: the patterned regions' :class:`~wavemoire.Amplitude`, :class:`~wavemoire.Phase` or
            :class:`~wavemoire.ThinFilm`; ``None``: opaque where the pattern is (``Amplitude(0)``), or, for an
            emitter, nothing transmitted.
        emitter: whether the layer emits (static).
        surface: ``None`` (a flat layer, perpendicular to the eye's axis at zero viewing angle), or the layer's
            :class:`~wavemoire.Surface` (or a ``trimesh.Trimesh`` with UVs in metres), near ``z = 0`` and facing
            ``+z`` as :func:`~wavemoire.retina_field` takes it; the scene places it at its distance. The pattern lies
            on it through its UVs (the surface's own texture is not used). Traced: its vertices can be optimised.
    """

    pattern: Pattern
    material: Material | None
    emitter: bool = eqx.field(static=True)
    surface: Surface | None

    def __init__(self, pattern: object, material: object = None, *, emitter: bool = False,
                 surface: object = None):
        fn = "Layer"
        if not isinstance(pattern, Pattern):
            raise ValueError(f"{fn}: pattern must be a wavemoire pattern (Lines, PenTile, RGBStripe, ITOMesh, MetalMesh); got "
                             f"{type(pattern).__name__}")
        if material is not None and not isinstance(material, Material):
            raise ValueError(f"{fn}: material must be Amplitude, Phase, ThinFilm or None; got {type(material).__name__}")
        if not isinstance(emitter, bool):
            raise ValueError(f"{fn}: emitter must be True or False; got {emitter!r}")
        if isinstance(surface, trimesh.Trimesh):
            surface = Surface.from_mesh(surface)
        if surface is not None and not isinstance(surface, Surface):
            raise ValueError(f"{fn}: surface must be None (flat), a wavemoire.Surface or a trimesh.Trimesh; got "
                             f"{type(surface).__name__}")
        if surface is not None and surface.uv is None:
            raise ValueError(f"{fn}: surface: the pattern lies on the surface through its UVs, and this one has none; "
                             f"build it with wavemoire.mesh (flat_rectangle, cylindrical_cap, curved_panel) or give uv=")
        self.pattern = pattern
        self.material = Amplitude(0.0) if (material is None and not emitter) else material
        self.emitter = emitter
        self.surface = surface

    def series(self, band: float, wavelength, *, channel: str | None = None, scale=1.0):
        """The layer's band-limited Fourier series ``(G, h)`` (the pattern's, :meth:`Pattern.band_limited`): the
        emitted field's coefficients (``channel`` for a multi-colour emitter), or the transmittance's
        ``t_bare δ_G0 + (t - t_bare) c_G`` (area mixing; to first order for a :class:`~wavemoire.Phase`)."""
        g, c = self.pattern.band_limited(band, scale=scale, channel=channel if self.emitter else None)
        dc = jnp.arange(g.shape[0]) == jnp.argmin(jnp.sum(g**2, axis=-1))
        return g, self._mixed(c, dc, wavelength)

    def coefficients(self, orders, wavelength, *, channel: str | None = None, scale=1.0):
        """The layer's series at integer lattice orders ``(K, 2)`` (static or traced), unbanded: ``(G / scale, h)``
        with ``h`` mixed as in :meth:`series` (the DC where the orders are ``(0, 0)``)."""
        g, c = self.pattern.coefficients(orders, channel=channel if self.emitter else None)
        return g / scale, self._mixed(c, jnp.all(orders == 0, axis=-1), wavelength)

    def _mixed(self, c, dc, wavelength):
        """The emitted field's coefficients ``c``, or the transmittance's ``t_bare δ + (t - t_bare) c`` (``dc``
        marks the DC harmonic)."""
        if self.emitter:
            return c
        t, tb = self.material.transmission(wavelength), self.material.bare(wavelength)
        return (t - tb) * c + jnp.where(dc, tb, 0)

    @property
    def transmits(self) -> bool:
        """Whether light from behind passes the layer."""
        return self.material is not None
