"""The ``Eye`` pytree: a thin object around the CdFr kernels that carries the eye's parameters."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Complex, Float

from .cdfr import cdfr, eye_focal_length, icdfr
from .chromatic import thibos_defocus
from .sampling import EyeSampling, eye_sampling

__all__ = ["Eye", "DEFAULT_EYE_LENGTH"]

DEFAULT_EYE_LENGTH = 16.7e-3
"""Air-equivalent lens-to-retina distance (m): about 22.3 mm of vitreous at n = 1.336."""


class Eye(eqx.Module):
    """A viewer's eye: pupil, length, accommodation and (optionally) longitudinal chromatic aberration.

    Attributes:
        pupil_diameter: pupil diameter in metres (2-4 mm in daylight), or ``None`` for no pupil.
        focus_distance: distance in metres at which the eye is focused (accommodation).
        eye_length: air-equivalent lens-to-retina distance in metres (default 16.7 mm).
        chromatic: add the Thibos (1992) chromatic defocus to each wavelength (static).

    Array attributes are traced leaves, so an ``Eye`` can be vmapped over focus or pupil and differentiated.
    """

    pupil_diameter: Float[Array, "..."] | None
    focus_distance: Float[Array, "..."]
    eye_length: Float[Array, "..."]
    chromatic: bool = eqx.field(static=True)

    def __init__(self, pupil_diameter, focus_distance, eye_length=DEFAULT_EYE_LENGTH, chromatic=False):
        self.pupil_diameter = None if pupil_diameter is None else jnp.asarray(pupil_diameter)
        self.focus_distance = jnp.asarray(focus_distance)
        self.eye_length = jnp.asarray(eye_length)
        self.chromatic = bool(chromatic)

    @property
    def focal_length(self) -> Float[Array, "..."]:
        """``1 / (1/L_focus + 1/d)`` in metres."""
        return eye_focal_length(self.focus_distance, self.eye_length)

    def defocus(self, wavelength: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
        """Extra dioptres at ``wavelength``: the Thibos chromatic defocus, or 0 without chromatic aberration."""
        if self.chromatic:
            return thibos_defocus(wavelength)
        return jnp.zeros_like(jnp.asarray(wavelength))

    def image(
        self, u: Complex[ArrayLike, "... ny nx"], dx, wavelength, distance, *, check: bool = True
    ) -> tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
        """Retinal field ``(u_retina, dx_retina)`` of an object-plane field at ``distance`` (m), see :func:`cdfr`."""
        return cdfr(u, dx, wavelength, distance, self.eye_length, self.focal_length, self.pupil_diameter,
                    defocus=self.defocus(wavelength), check=check)

    def invert(
        self, u_retina: Complex[ArrayLike, "... ny nx"], dx_retina, wavelength, distance, *, check: bool = True
    ) -> tuple[Complex[Array, "... ny nx"], Float[Array, "..."]]:
        """Object-plane field of a retinal field (inverse without a pupil, adjoint with one), see :func:`icdfr`."""
        return icdfr(u_retina, dx_retina, wavelength, distance, self.eye_length, self.focal_length,
                     self.pupil_diameter, defocus=self.defocus(wavelength), check=check)

    def sampling(self, shape, dx, wavelength, distance) -> EyeSampling:
        """Sampling report for imaging a ``shape`` grid of pitch ``dx`` at ``distance`` (host-side)."""
        return eye_sampling(shape, dx, wavelength, distance, np.asarray(self.eye_length),
                            np.asarray(self.focal_length), None if self.pupil_diameter is None
                            else np.asarray(self.pupil_diameter), np.asarray(self.defocus(wavelength)))
