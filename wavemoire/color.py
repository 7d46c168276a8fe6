"""Retinal intensities at a few wavelengths to an sRGB image, by the CIE colorimetry of the ``colour`` library.

Mapping (``srgb``): each channel ``k`` is light of wavelength ``λ_k``; its tristimulus values are its intensity times
the CIE 1931 2° colour-matching functions at ``λ_k`` (``colour.MSDS_CMFS``), summed over channels to ``XYZ`` per
pixel; ``XYZ`` is scaled so that the brightest pixel's ``Y`` is ``white`` (1 by default: the brightest point is
displayed at full luminance), converted to linear sRGB (``colour.XYZ_to_sRGB``, D65), clipped to ``[0, 1]`` (the
monochromatic primaries of a display lie outside the sRGB gamut), encoded with the sRGB transfer function
(``colour.cctf_encoding``) and quantised to uint8. With ``balance=True`` the channels are first weighted so that
equal intensities in every channel give the D65 white point (a display's white balance).

The luminance of a white screen (``luminance_shares``): the channels mixed to D65 white, each channel's share of the
white's luminance ``Y`` (the CIE photopic efficiency ``V(λ) = ȳ(λ)`` times its balance weight). A white display's
luminance image is then ``Y(x) = Σ_k s_k I_k(x) / Ī_k``, each channel relative to its own mean: the moiré a viewer sees
on a white screen, whatever the channels' rendered scales. At 632 / 532 / 473 nm the shares are 0.270 / 0.633 /
0.096 (the sRGB primaries' 0.213 / 0.715 / 0.072: these monochromatic primaries are more saturated).
"""

from __future__ import annotations

import numpy as np

from . import _checks
from ._types import ArrayLike, Real

__all__ = ["srgb", "RGB_WAVELENGTHS", "luminance_shares"]

RGB_WAVELENGTHS = (632e-9, 532e-9, 473e-9)
"""The red, green and blue wavelengths (m) used by default."""


def _balance(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(weights (c,), xyz (c, 3))``: the CIE 1931 tristimulus values of unit intensity at each wavelength, and the
    weights (>= 0) that mix equal intensities to D65 white (least squares for fewer than three channels)."""
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    xyz = np.asarray(cmfs[lam * 1e9]).reshape(len(lam), 3)
    d65 = colour.xy_to_XYZ(colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])
    w, *_ = np.linalg.lstsq(xyz.T, d65, rcond=None)
    return np.where(w > 0, w, 0.0), xyz


def luminance_shares(wavelengths) -> tuple[float, ...]:
    """Each channel's share of a white screen's luminance (module docstring; sums to 1). One channel: ``(1.0,)``."""
    return shares("luminance_shares", wavelengths)


def shares(fn: str, wavelengths) -> tuple[float, ...]:
    """:func:`luminance_shares`, its errors naming the caller ``fn``."""
    lam = np.atleast_1d(np.asarray(wavelengths, float))
    if len(lam) == 1:
        return (1.0,)
    if not np.all((lam >= 360e-9) & (lam <= 830e-9)):
        raise ValueError(f"{fn}: scene.wavelengths: a multi-channel scene's luminance weighs each channel by the CIE "
                         f"photopic efficiency, defined in [360 nm, 830 nm]; got {lam.tolist()}")
    w, xyz = _balance(lam)
    y = w * xyz[:, 1]
    if not np.sum(y) > 0:
        raise ValueError(f"{fn}: scene.wavelengths {lam.tolist()} mix to no white luminance")
    return tuple(float(v) for v in y / np.sum(y))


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
    w, xyz_per_channel = _balance(lam)
    weights = w if balance else np.ones(len(lam))  # balanced: equal channel intensities give D65 white
    xyz = np.einsum("c,chw,cj->hwj", weights, i, xyz_per_channel)
    peak = float(np.max(xyz[..., 1]))
    xyz = xyz * (white / peak) if peak > 0 else xyz
    rgb = np.clip(colour.XYZ_to_sRGB(xyz), 0.0, 1.0)
    return np.round(colour.cctf_encoding(rgb, function="sRGB") * 255).astype(np.uint8)
