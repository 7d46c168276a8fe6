"""Contrast sensitivity functions of the human eye: sensitivity ``S(u)`` (1 / threshold modulation) at ``u``
cycles per degree, smooth and differentiable.

* ``"barten"`` (the default): Barten's closed formula (Barten 2003, Proc. SPIE 5294, "Formula for the contrast
  sensitivity of the human eye") for a luminance ``L`` (cd/m²) over a field of ``X0`` degrees:

  ``S(u) = 5200 exp(-0.0016 u² (1 + 100/L)^0.08) / sqrt((1 + 144/X0² + 0.64 u²) (63/L^0.83 + 1/(1 - exp(-0.02 u²))))``

  Absolute: ``S C > 1`` is above threshold. It summarises his physical model for the pupil the luminance gives.
* ``"barten-1999"``: the physical model itself (Barten 1999, *Contrast sensitivity of the human eye and its effects
  on image quality*, with the 2003 constants), for a given pupil:

  ``S(u) = M_opt(u) / k / sqrt((2/T) (1/X0² + 1/Xmax² + u²/Nmax²) (1/(η p E) + Φ0 / (1 - exp(-(u/u0)²))))``

  with the optical MTF ``M_opt = exp(-2π² σ² u²)``, ``σ = sqrt(σ0² + (C_ab d)²)`` (d the pupil diameter in mm) and the
  retinal illuminance ``E = (π d²/4) L (1 - (d/9.7)² + (d/12.4)⁴)`` trolands (Stiles-Crawford corrected). The formula
  above lies within 9 % of it over 0.5-24 cycles/degree at 100 cd/m² and 10° (for Barten's pupil, 4.1 mm).
* ``"mannos-sakrison"``: ``A(u) = 2.6 (0.0192 + 0.114 u) exp(-(0.114 u)^1.1)`` (Mannos & Sakrison 1974), relative
  (peak near 1 at 8 cycles/degree).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp

from .. import _checks
from .._numerics import safe_sqrt
from .._types import Array, Float, Param
from .iso import iso_limit

__all__ = ["CSFS", "contrast_sensitivity", "barten", "barten_1999", "mannos_sakrison", "barten_pupil",
           "cycles_per_degree"]

CSFS = ("barten", "barten-1999", "mannos-sakrison", "iso")

# Barten (2003) constants.
K = 3.0  # signal-to-noise ratio for detection
T = 0.1  # integration time (s)
X_MAX = 12.0  # maximum integration area (degrees)
N_MAX = 15.0  # maximum number of cycles integrated
ETA = 0.03  # quantum efficiency
P_PHOTON = 1.2274e6  # photon conversion factor (photons / (s deg² Td)) for white light
PHI_0 = 3e-8  # neural noise spectral density (s deg²)
U_0 = 7.0  # lateral-inhibition spatial frequency (cycles/degree)
SIGMA_0 = 0.5 / 60  # (degrees)
C_AB = 0.08 / 60  # (degrees / mm)


def cycles_per_degree(frequency: Param, distance: Param) -> Float[Array, "..."]:
    """Angular frequency (cycles/degree) of ``frequency`` cycles/m seen from ``distance`` m (one degree spans
    ``distance π/180`` near the line of sight)."""
    return jnp.asarray(frequency) * distance * (math.pi / 180)


def barten_pupil(luminance, field):
    """Barten's pupil diameter (mm) for a ``luminance`` (cd/m²) over a ``field`` (degrees):
    ``5 - 3 tanh(0.4 log10(L X0² / 40²))``."""
    return 5 - 3 * jnp.tanh(0.4 * jnp.log10(luminance * field**2 / 40**2))


def barten_1999(u: Param, *, luminance=100.0, field=10.0, pupil=None) -> Float[Array, "..."]:
    """Barten's physical model (module docstring) at ``u`` cycles/degree; ``pupil`` in mm (default Barten's
    for the luminance and field). ``S(0) = 0``, smoothly (the lateral-inhibition term)."""
    u = jnp.asarray(u)
    d = barten_pupil(luminance, field) if pupil is None else pupil
    sigma2 = SIGMA_0**2 + (C_AB * d) ** 2
    m_opt = jnp.exp(-2 * math.pi**2 * sigma2 * u**2)
    e = math.pi * d**2 / 4 * luminance * (1 - (d / 9.7) ** 2 + (d / 12.4) ** 4)
    # 1 / (1 - exp(-x²)) -> inf at u = 0 (S -> 0): write S with the inverse so that u = 0 is finite and smooth.
    x2 = (u / U_0) ** 2
    inhibition = -jnp.expm1(-x2)  # 1 - exp(-x²) >= 0
    spatial = (2 / T) * (1 / field**2 + 1 / X_MAX**2 + u**2 / N_MAX**2)
    noise = inhibition / (ETA * P_PHOTON * e) + PHI_0
    return m_opt / K * safe_sqrt(inhibition / (spatial * noise))


def barten(u: Param, *, luminance=100.0, field=10.0) -> Float[Array, "..."]:
    """Barten's 2003 formula (module docstring) at ``u`` cycles/degree. ``S(0) = 0``, smoothly."""
    u = jnp.asarray(u)
    inhibition = -jnp.expm1(-0.02 * u**2)  # 1 - exp(-0.02 u²): 1/inhibition -> inf at u = 0, so it is multiplied out
    top = 5200 * jnp.exp(-0.0016 * u**2 * (1 + 100 / luminance) ** 0.08)
    spatial = 1 + 144 / field**2 + 0.64 * u**2
    return top * safe_sqrt(inhibition / (spatial * (63 / luminance**0.83 * inhibition + 1)))


def mannos_sakrison(u: Param) -> Float[Array, "..."]:
    """Mannos-Sakrison relative sensitivity at ``u`` cycles/degree (module docstring; ``A(0) = 0.05``)."""
    a = 0.114 * jnp.asarray(u)
    # a**1.1 has an infinite derivative at a = 0: a safe power.
    pos = a > 0
    power = jnp.where(pos, jnp.where(pos, a, 1.0) ** 1.1, 0.0)
    return 2.6 * (0.0192 + a) * jnp.exp(-power)


def contrast_sensitivity(u: Param, *, csf: str = "barten", luminance=100.0, field=10.0,
                         pupil=None) -> Float[Array, "..."]:
    """The eye's contrast sensitivity at ``u`` cycles/degree (module docstring): ``csf="barten"`` (Barten 2003,
    absolute, for a ``luminance`` in cd/m² over a ``field`` in degrees), ``"barten-1999"`` (his physical model;
    ``pupil`` in mm, or ``None`` for his pupil of the luminance) or ``"mannos-sakrison"`` (relative); ``"iso"``: the inverse of the ISO 9241-303 moiré limit
    (:func:`~wavemoire.moire.iso.iso_limit`: ``S C <= 1`` passes)."""
    if csf not in CSFS:
        raise ValueError(f"contrast_sensitivity: csf must be one of {list(CSFS)}; got {csf!r}")
    return _sensitivity(_checks.as_array(u, None), luminance, field, pupil, csf=csf)


@functools.partial(jax.jit, static_argnames="csf")
def _sensitivity(u, luminance, field, pupil, *, csf):
    """:func:`contrast_sensitivity` (one compiled program a model, shape and dtype: eagerly, each of a model's
    operations would compile one)."""
    if csf == "barten":
        return barten(u, luminance=luminance, field=field)
    if csf == "barten-1999":
        return barten_1999(u, luminance=luminance, field=field, pupil=pupil)
    if csf == "iso":
        return 1 / iso_limit(u)
    return mannos_sakrison(u)
