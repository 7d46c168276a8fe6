"""``Layer``: a patterned, semi-transparent (or emitting) layer of a display stack."""

from __future__ import annotations

import equinox as eqx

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
        pattern: a :class:`~wavemoire.Lines`, :class:`~wavemoire.PenTile` or :class:`~wavemoire.ITOMesh`.
        material: the patterned regions' :class:`~wavemoire.Amplitude`, :class:`~wavemoire.Phase` or
            :class:`~wavemoire.ThinFilm`; ``None``: opaque where the pattern is (``Amplitude(0)``), or, for an
            emitter, nothing transmitted.
        emitter: whether the layer emits (static).
        surface: ``None`` (a flat layer); curved layers are rendered by the curved-surface pipeline (not yet part of
            ``render``).
    """

    pattern: Pattern
    material: Material | None
    emitter: bool = eqx.field(static=True)
    surface: object = eqx.field(static=True)

    def __init__(self, pattern: object, material: object = None, *, emitter: bool = False,
                 surface: object = None):
        fn = "Layer"
        if not isinstance(pattern, Pattern):
            raise ValueError(f"{fn}: pattern must be a wavemoire pattern (Lines, PenTile, ITOMesh); got "
                             f"{type(pattern).__name__}")
        if material is not None and not isinstance(material, Material):
            raise ValueError(f"{fn}: material must be Amplitude, Phase, ThinFilm or None; got {type(material).__name__}")
        if not isinstance(emitter, bool):
            raise ValueError(f"{fn}: emitter must be True or False; got {emitter!r}")
        if surface is not None:
            raise ValueError(f"{fn}: surface: curved layers are not part of render yet (the flat stack is); pass "
                             f"surface=None, and use retina_field for a curved textured surface")
        self.pattern = pattern
        self.material = Amplitude(0.0) if (material is None and not emitter) else material
        self.emitter = emitter
        self.surface = surface

    @property
    def transmits(self) -> bool:
        """Whether light from behind passes the layer."""
        return self.material is not None
