"""``MoireComponent``: one moiré component of a retinal intensity, the record that the plan's predicted beats,
:func:`~wavemoire.spectrum_peaks` (measured on a render) and :func:`~wavemoire.moire_peaks` (the closed form) all
return. Its period and orientation are derived from its frequency here and nowhere else, its ISO 9241-303 judgement from its
contrast and angular frequency."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

__all__ = ["MoireComponent"]


@dataclass(frozen=True)
class MoireComponent:
    """A moiré component: front-plane frequency ``(fx, fy)`` (cycles/m, the eye's frame) and its retinal contrast
    (the amplitude of ``cos(2π f·x)`` relative to the mean intensity). What is known depends on who made it; an
    unknown field is ``None``.

    Attributes:
        frequency: ``(fx, fy)`` cycles/m on the front plane; one of each ``±f`` pair is listed.
        contrast: retinal contrast (predicted to first order by the plan, measured on a render by
            :func:`~wavemoire.spectrum_peaks`, exact in the closed form's model by :func:`~wavemoire.moire_peaks`).
        cycles_per_degree: angular frequency seen by the eye.
        weight: the contrast sensitivity ``S`` at ``cycles_per_degree`` (:mod:`wavemoire.moire.csf`).
        orders: per rendered layer, the lattice orders ``(m1, m2)`` that make the component.
        layers: the pair of layers whose harmonics make it (the plan's first-order prediction).
        error: the contrast's estimated truncation error.
        channel_contrast: for several lit channels, each one's contrast (relative to its own mean), in the scene's
            order of wavelengths; ``contrast`` is then the white screen's luminance contrast.
    """

    frequency: tuple[float, float]
    contrast: float
    cycles_per_degree: float | None = None
    weight: float | None = None
    orders: tuple[tuple[int, int], ...] | None = None
    layers: tuple[int, int] | None = None
    error: float | None = None
    channel_contrast: tuple[float, ...] | None = None

    @property
    def period(self) -> float:
        """``1/|f|`` (m); infinite at DC."""
        norm = math.hypot(*self.frequency)
        return 1 / norm if norm > 0 else math.inf

    @property
    def orientation(self) -> float:
        """Direction of the wave vector (rad, in ``[0, π)``)."""
        return math.atan2(self.frequency[1], self.frequency[0]) % math.pi

    @property
    def visibility(self) -> float | None:
        """``weight × contrast`` (multiples of the detection threshold for Barten's CSF); ``None`` without a weight."""
        return None if self.weight is None else self.weight * self.contrast

    @property
    def iso_limit(self) -> float | None:
        """The ISO 9241-303 limit of a moiré's fundamental contrast at ``cycles_per_degree``
        (:func:`~wavemoire.moire.iso.iso_limit`); ``None`` without it."""
        if self.cycles_per_degree is None:
            return None
        from .iso import iso_limit

        return float(iso_limit(self.cycles_per_degree))

    @property
    def iso_margin(self) -> float | None:
        """``iso_limit - contrast``: positive passes, by that much contrast."""
        limit = self.iso_limit
        return None if limit is None else limit - self.contrast

    @property
    def iso_pass(self) -> bool | None:
        """Whether the contrast is within the ISO 9241-303 limit."""
        margin = self.iso_margin
        return None if margin is None else bool(margin >= 0)

    def as_dict(self) -> dict:
        """JSON-ready: the known fields and the derived period, orientation and visibility (lists for tuples)."""
        out = {"period": self.period, "orientation": self.orientation}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if isinstance(value, tuple):
                value = [list(v) if isinstance(v, tuple) else v for v in value]
            out[f.name] = value
        if self.weight is not None:
            out["visibility"] = self.visibility
        if self.cycles_per_degree is not None:
            out.update(iso_limit=self.iso_limit, iso_margin=self.iso_margin, iso_pass=self.iso_pass)
        return out
