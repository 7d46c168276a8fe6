"""Retinal intensities at a few wavelengths to an sRGB image, by the CIE colorimetry of the ``colour`` library.

Mapping (``srgb``): each channel ``k`` is light of wavelength ``λ_k``; its tristimulus values are its intensity times
the CIE 1931 2° colour-matching functions at ``λ_k`` (``colour.MSDS_CMFS``), summed over channels to ``XYZ`` per
pixel; ``XYZ`` is scaled so that the brightest pixel's ``Y`` is ``white`` (1 by default: the brightest point is
displayed at full luminance), converted to linear sRGB (``colour.XYZ_to_sRGB``, D65), clipped to ``[0, 1]`` (the
monochromatic primaries of a display lie outside the sRGB gamut), encoded with the sRGB transfer function
(``colour.cctf_encoding``) and quantised to uint8. With ``balance=True`` the channels are first weighted so that
equal intensities in every channel give the D65 white point (a display's white balance).
"""

from __future__ import annotations

import numpy as np

from . import _checks
from ._types import ArrayLike, Real

__all__ = ["srgb", "RGB_WAVELENGTHS"]

RGB_WAVELENGTHS = (632e-9, 532e-9, 473e-9)
"""The red, green and blue wavelengths (m) used by default."""


def srgb(
    intensity: Real[ArrayLike, "c ny nx"],
    wavelengths: Real[ArrayLike, " c"] | tuple = RGB_WAVELENGTHS,
    *,
    white: float = 1.0,
    balance: bool = True,
) -> np.ndarray:
    """An sRGB image ``(ny, nx, 3)`` uint8 of intensities ``(channels, ny, nx)`` at ``wavelengths`` (m)."""
    import colour

    fn = "srgb"
    i = _checks.concrete(intensity)
    if i is None or i.ndim != 3:
        raise ValueError(f"{fn}: intensity must be a concrete (channels, ny, nx) array; got "
                         f"{'a traced value' if i is None else i.shape}")
    lam = np.atleast_1d(np.asarray(wavelengths, float))
    if lam.shape != (i.shape[0],):
        raise ValueError(f"{fn}: wavelengths must give one wavelength per channel ({i.shape[0]}); got {lam.shape}")
    if not np.all((lam >= 360e-9) & (lam <= 830e-9)):
        raise ValueError(f"{fn}: wavelengths must lie in the visible band [360 nm, 830 nm]; got {lam.tolist()}")
    if not np.all(np.isfinite(i)) or np.any(i < 0):
        raise ValueError(f"{fn}: intensity must be finite and >= 0")
    if not (isinstance(white, int | float) and white > 0):
        raise ValueError(f"{fn}: white must be a number > 0; got {white!r}")
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    xyz_per_channel = np.asarray(cmfs[lam * 1e9])  # (c, 3)
    weights = np.ones(len(lam))
    if balance:  # equal channel intensities -> D65 white: solve Σ w_k xyz_k ∝ XYZ(D65)
        d65 = colour.xy_to_XYZ(colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])
        w, *_ = np.linalg.lstsq(xyz_per_channel.T, d65, rcond=None)
        weights = np.where(w > 0, w, 0.0)
    xyz = np.einsum("c,chw,cj->hwj", weights, i, xyz_per_channel)
    peak = float(np.max(xyz[..., 1]))
    xyz = xyz * (white / peak) if peak > 0 else xyz
    rgb = np.clip(colour.XYZ_to_sRGB(xyz), 0.0, 1.0)
    return np.round(colour.cctf_encoding(rgb, function="sRGB") * 255).astype(np.uint8)
