"""Longitudinal chromatic aberration of the human eye (Thibos et al. 1992, the "chromatic eye")."""

from __future__ import annotations

from jaxtyping import Array, ArrayLike, Float

from .. import _checks
from .._numerics import real_dtype

__all__ = ["thibos_defocus"]


def thibos_defocus(wavelength: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
    """Chromatic difference of refraction ``D(λ) = 1.7312 - 0.63346 / (λ[µm] - 0.2141)`` in dioptres.

    +0.22 D at 632 nm, -0.26 D at 532 nm, -0.72 D at 473 nm (about 0 near 590 nm). Added to the residual defocus
    ``W`` of the cascaded Fresnel transform: negative (more power) at short wavelengths, so blue focuses in front of
    the retina. Valid over the visible band (the formula's pole at 214 nm is far outside it).
    """
    fn = "thibos_defocus"
    lam = _checks.positive(fn, "wavelength", wavelength, real_dtype(wavelength))
    lam = _checks.require(
        lam, lambda: (lam > 300e-9) & (lam < 1100e-9), f"{fn}: wavelength must lie in (300 nm, 1100 nm) (m)"
    )
    return 1.7312 - 0.63346 / (lam * 1e6 - 0.2141)
