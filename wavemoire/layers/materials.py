"""Materials of a layer's patterned regions: their complex transmission at each wavelength (normal incidence).

* :class:`Amplitude`: a given transmission (real or complex, wavelength-independent).
* :class:`Phase`: a transparent film of ``thickness`` and ``index`` in a medium of index ``surround``:
  ``t = exp(i2π (n - n_s) thickness / λ)`` (50 nm of n = 1.9 in air: 0.447 / 0.532 / 0.598 rad at 632 / 532 /
  473 nm, checked in tests); a layer of it has the transmittance ``exp(i φ p(x))`` (its thickness follows the fill
  fraction ``p``), so it stays a pure phase object.
* :class:`ThinFilm`: the same film between a cover and a substrate, with its multiple reflections, by the
  characteristic (Abelès) matrix ``[[cos δ, -i sin δ / n], [-i n sin δ, cos δ]]``, ``δ = 2π n d / λ`` (the sign that
  goes with this library's ``exp(+i k z)`` propagation): ``t = 2 n_c / (n_c m11 + n_c n_s m12 + m21 + n_s m22)``,
  referred to the bare region, where the cover medium fills the film's thickness (``t_bare = 2 n_c / (n_c + n_s)
  exp(i 2π n_c d / λ)``), so a zero thickness, or a film of the cover's index on a matched substrate, gives ``t = 1``.
  50 nm of n = 1.9 between n = 1.5 media: ``|t|² = 96.4 / 95.6 / 95.1 %`` at 632 / 532 / 473 nm (ITO is not a pure
  phase object) and a phase of about ``2π (1.9 - 1.5) 50 nm / λ``.

Each is an equinox pytree whose parameters are traced leaves; ``material.transmission(λ)`` is the complex ``t`` of the
patterned region and ``material.bare(λ)`` that of the unpatterned region (1 for all three: the reference).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .. import _checks
from .._numerics import expi
from .._types import AmplitudeLike, Array, Float, Inexact, Param

__all__ = ["Material", "Amplitude", "Phase", "ThinFilm"]


class Material(eqx.Module):
    """A patterned region's optical response (see the module docstring)."""

    def transmission(self, wavelength: Param) -> Inexact[Array, "..."]:
        raise NotImplementedError

    def bare(self, wavelength: Param) -> Inexact[Array, "..."]:
        """Transmission of the unpatterned region: 1 (the reference)."""
        t = self.transmission(wavelength)
        return jnp.ones_like(t)

    def transmittance(self, fill: Float[Array, "ny nx"], wavelength: Param) -> Inexact[Array, "ny nx"]:
        """The layer's transmittance where the material fills a fraction ``fill`` of each point:
        ``t_bare + (t - t_bare) fill`` (area mixing)."""
        t, tb = self.transmission(wavelength), self.bare(wavelength)
        return tb + (t - tb) * fill


class Amplitude(Material):
    """A given (complex) transmission."""

    value: Inexact[Array, ""]

    def __init__(self, transmission: AmplitudeLike):
        fn = "Amplitude"
        t = _checks.amplitude(fn, "transmission", transmission, jnp.result_type(complex))
        self.value = _checks.scalar(fn, "transmission", t)

    def transmission(self, wavelength: Param) -> Inexact[Array, "..."]:
        lam = jnp.asarray(wavelength)
        return jnp.broadcast_to(self.value, lam.shape).astype(jnp.result_type(self.value, lam, jnp.complex64))


class Phase(Material):
    """A film of ``thickness`` (m) and ``index`` in a medium of index ``surround``: a pure phase."""

    thickness: Array
    index: Array
    surround: Array

    def __init__(self, thickness: Param, index: Param, surround: Param = 1.0):
        fn = "Phase"
        rd = jnp.result_type(float)
        self.thickness = _checks.positive(fn, "thickness", thickness, rd)
        self.index = _checks.positive(fn, "index", index, rd, unit="1")
        self.surround = _checks.positive(fn, "surround", surround, rd, unit="1")

    def phase(self, wavelength: Param) -> Float[Array, "..."]:
        """``2π (n - n_s) thickness / λ`` (rad)."""
        lam = jnp.asarray(wavelength, self.thickness.dtype)
        return 2 * jnp.pi * (self.index - self.surround) * self.thickness / lam

    def transmission(self, wavelength: Param) -> Inexact[Array, "..."]:
        lam = jnp.asarray(wavelength, self.thickness.dtype)
        return expi(self.phase(lam), jnp.result_type(lam, jnp.complex64))

    def transmittance(self, fill: Float[Array, "ny nx"], wavelength: Param) -> Inexact[Array, "ny nx"]:
        """``exp(i φ fill)``: the film's optical path follows its local fill, so a pure phase layer stays one
        (``|t| = 1`` at every point, also across the band-limited edges where area mixing would dim it)."""
        phi = self.phase(wavelength)
        return expi(phi * fill, jnp.result_type(fill.dtype, phi.dtype, jnp.complex64))


class ThinFilm(Material):
    """A film of ``thickness`` (m) and ``index`` between a ``cover`` and a ``substrate`` (indices), with its multiple
    reflections (characteristic matrix), referred to the bare cover-substrate interface."""

    thickness: Array
    index: Array
    substrate: Array
    cover: Array

    def __init__(self, thickness: Param, index: Param, substrate: Param = 1.5, cover: Param = 1.5):
        fn = "ThinFilm"
        rd = jnp.result_type(float)
        self.thickness = _checks.positive(fn, "thickness", thickness, rd)
        self.index = _checks.positive(fn, "index", index, rd, unit="1")
        self.substrate = _checks.positive(fn, "substrate", substrate, rd, unit="1")
        self.cover = _checks.positive(fn, "cover", cover, rd, unit="1")

    def transmission(self, wavelength: Param) -> Inexact[Array, "..."]:
        lam = jnp.asarray(wavelength, self.thickness.dtype)
        cd = jnp.result_type(lam, jnp.complex64)
        n, nc, ns = self.index, self.cover, self.substrate
        delta = 2 * jnp.pi * n * self.thickness / lam
        cos, sin = jnp.cos(delta).astype(cd), jnp.sin(delta).astype(cd)
        m11, m12, m21, m22 = cos, -1j * sin / n, -1j * n * sin, cos
        t_film = 2 * nc / (nc * m11 + nc * ns * m12 + m21 + ns * m22)
        # The bare region: the cover medium over the film's thickness, then the same interface.
        t_bare = 2 * nc / (nc + ns) * expi(2 * jnp.pi * nc * self.thickness / lam, cd)
        return (t_film / t_bare).astype(cd)
