"""The ``Eye`` pytree: a thin object around the CdFr kernels that carries the eye's parameters."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._numerics import real_dtype
from .._types import Array, Complex, FieldLike, Float, Param, PitchLike, Shape2
from ..field import Field
from .cdfr import cdfr, icdfr, thin_lens
from .chromatic import thibos_defocus
from .sampling import EyeSampling, eye_sampling

__all__ = ["Eye", "DEFAULT_EYE_LENGTH", "DEFAULT_PUPIL_EDGE"]

DEFAULT_EYE_LENGTH = 16.7e-3
"""Air-equivalent lens-to-retina distance (m): about 22.3 mm of vitreous at n = 1.336."""

DEFAULT_PUPIL_EDGE = 0.2e-3
"""Width (m) of the pupil's soft edge (docs/eye.md, "The pupil's edge"): the point spread then falls off fast enough
that a window's image does not depend on the panel past a margin of about ``0.7 λL / edge`` (0.6 mm at 0.3 m in
green), which is what makes tiles and non-periodic windows exact; the default stack's visibility moves by 1.8 %
against a pixel-wide edge (``benchmarks/results/layers.md``)."""


class Eye(eqx.Module):
    """A viewer's eye: pupil, length, accommodation and (optionally) longitudinal chromatic aberration.

    Attributes:
        pupil_diameter: pupil diameter in metres (2-4 mm in daylight), or ``None`` for no pupil.
        focus_distance: distance in metres at which the eye is focused (accommodation).
        eye_length: air-equivalent lens-to-retina distance in metres (default 16.7 mm).
        chromatic: add the Thibos (1992) chromatic defocus to each wavelength (static).
        pupil_edge: width of the pupil's soft edge in metres (static; default :data:`DEFAULT_PUPIL_EDGE`): the
            transmittance ``erfc((r² - R²) / (2√2 R edge)) / 2``; ``0`` is the sharp disc (area-weighted pixels).

    Array attributes are traced leaves, so an ``Eye`` can be vmapped over focus or pupil and differentiated.
    """

    pupil_diameter: Float[Array, "*p"] | None
    focus_distance: Float[Array, "*f"]
    eye_length: Float[Array, "*e"]
    chromatic: bool = eqx.field(static=True)
    pupil_edge: float = eqx.field(static=True)

    def __init__(
        self,
        pupil_diameter: Param | None,
        focus_distance: Param,
        eye_length: Param = DEFAULT_EYE_LENGTH,
        chromatic: bool = False,
        pupil_edge: float = DEFAULT_PUPIL_EDGE,
    ):
        fn = "Eye"
        rd = real_dtype(pupil_diameter, focus_distance, eye_length)
        self.pupil_diameter = (None if pupil_diameter is None
                               else _checks.positive(fn, "pupil_diameter", pupil_diameter, rd))
        self.focus_distance = _checks.positive(fn, "focus_distance", focus_distance, rd)
        self.eye_length = _checks.positive(fn, "eye_length", eye_length, rd)
        if not isinstance(chromatic, bool):
            raise ValueError(f"{fn}: chromatic must be True or False; got {chromatic!r}")
        self.chromatic = chromatic
        self.pupil_edge = _checks.static_float(fn, "pupil_edge", pupil_edge, low=0.0)

    @property
    def focal_length(self) -> Float[Array, "..."]:
        """``1 / (1/L_focus + 1/d)`` in metres."""
        return thin_lens(self.focus_distance, self.eye_length)

    def defocus(self, wavelength: Param) -> Float[Array, "..."]:
        """Extra dioptres at ``wavelength``: the Thibos chromatic defocus, or 0 without chromatic aberration."""
        if self.chromatic:
            return thibos_defocus(wavelength)
        return jnp.zeros_like(jnp.asarray(wavelength))

    def image(
        self,
        u: Field | FieldLike,
        dx: PitchLike | None = None,
        wavelength: Param | None = None,
        distance: Param | None = None,
        *,
        check: bool = True,
        carrier: bool = False,
    ) -> Field | tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
        """What the eye sees of an object-plane field at ``distance`` (m) in front of its lens (:func:`cdfr`).

        Given a :class:`~wavemoire.Field`, call ``image(field, distance)`` (``dx`` and ``wavelength`` come from it;
        an ``"eye"``-frame field brings its own distance, ``field.radius``) and get the retinal ``Field`` (pitch
        ``dx d / L``, path grown by ``L + d``, carrier left out). Given arrays, call ``image(u, dx, wavelength,
        distance)`` and get ``(u_retina, dx_retina)``.
        """
        if isinstance(u, Field):
            field, distance = self._field_call("Eye.image", u, dx, wavelength, distance, carrier)
            values = field.on_axis("Eye.image", "the eye")
            out, d_r = cdfr(values, field.dx, field.wavelength, distance, self.eye_length, self.focal_length,
                            self.pupil_diameter, pupil_edge=self.pupil_edge, defocus=self.defocus(field.wavelength),
                            check=check, converging=field.frame == "eye")
            return Field(out, d_r, field.wavelength, path=field.path + distance + self.eye_length)
        return cdfr(u, dx, wavelength, distance, self.eye_length, self.focal_length, self.pupil_diameter,
                    pupil_edge=self.pupil_edge, defocus=self.defocus(wavelength), check=check, carrier=carrier)

    def invert(
        self,
        u_retina: Field | FieldLike,
        dx_retina: PitchLike | None = None,
        wavelength: Param | None = None,
        distance: Param | None = None,
        *,
        check: bool = True,
        carrier: bool = False,
        converging: bool = False,
    ) -> Field | tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
        """Object-plane field at ``distance`` of a retinal field (inverse without a pupil, adjoint with one; see
        :func:`icdfr`). With a retinal :class:`~wavemoire.Field` call ``invert(field, distance)``; with
        ``converging=True`` the result is in the ``"eye"`` frame (``radius = distance``). With arrays, as
        :func:`icdfr`."""
        if isinstance(u_retina, Field):
            field, distance = self._field_call("Eye.invert", u_retina, dx_retina, wavelength, distance, carrier)
            if field.frame != "plane":
                raise ValueError("Eye.invert: the retinal field must be in the 'plane' frame")
            values = field.on_axis("Eye.invert", "the eye")
            out, d_o = icdfr(values, field.dx, field.wavelength, distance, self.eye_length, self.focal_length,
                             self.pupil_diameter, pupil_edge=self.pupil_edge,
                             defocus=self.defocus(field.wavelength), check=check, converging=converging)
            return Field(out, d_o, field.wavelength, path=field.path - distance - self.eye_length,
                         frame="eye" if converging else "plane", radius=distance if converging else None)
        return icdfr(u_retina, dx_retina, wavelength, distance, self.eye_length, self.focal_length,
                     self.pupil_diameter, pupil_edge=self.pupil_edge, defocus=self.defocus(wavelength), check=check,
                     carrier=carrier, converging=converging)

    def _field_call(self, fn, field, dx, wavelength, distance, carrier):
        """Validate a ``Field`` call: ``(field, distance)``; the pitch and wavelength come from the field."""
        if carrier:
            raise ValueError(f"{fn}: a Field keeps the carrier in Field.path (Field.physical() restores it); do not "
                             f"pass carrier=True")
        if dx is not None and distance is None and wavelength is None:
            distance, dx = dx, None  # image(field, distance) passes the distance second
        if dx is not None or wavelength is not None:
            raise ValueError(f"{fn}: with a Field, pass only the distance (the pitch and wavelength are the field's)")
        if field.frame == "eye":
            if distance is not None:
                raise ValueError(f"{fn}: an 'eye'-frame field is imaged at its own distance (field.radius); do not "
                                 f"pass distance")
            distance = field.radius
        elif distance is None:
            raise ValueError(f"{fn}: distance (m) is required")
        if field.dx.ndim != 1:
            raise ValueError(f"{fn}: the field must have one pitch (2,) for its batch; got {field.dx.shape}")
        return field, distance

    def sampling(self, shape: Shape2, dx: PitchLike, wavelength: Param, distance: Param) -> EyeSampling:
        """Sampling report for imaging a ``shape`` grid of pitch ``dx`` at ``distance`` (host-side)."""
        return eye_sampling(shape, dx, wavelength, distance, np.asarray(self.eye_length),
                            np.asarray(self.focal_length), None if self.pupil_diameter is None
                            else np.asarray(self.pupil_diameter), np.asarray(self.defocus(wavelength)))
