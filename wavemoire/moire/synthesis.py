"""The lattice route of :func:`~wavemoire.render`: the retinal image synthesised from the plane waves that reach the
eye, with the harmonics the closed form selects (converged to ``Scene.rtol``), not a band.

A flat stack of periodic layers sends the eye a sum of plane waves, one per combination of the layers' lattice
orders (:mod:`wavemoire.moire.spectrum`): ``M(x) = Σ_i A(i) e^{i2π F(i)·x}`` with ``A`` the layers' coefficients
times the gaps' and the eye's coherent transfer. The eye images the front-plane point ``-x_j`` on retina sample ``j``
with the magnification ``d / L``, so the retinal intensity is ``(L/d)² |M(o - (j - n/2) Δ)|²`` (``o`` the window's
centre, ``Δ`` the front-plane pitch), evaluated exactly at every sample as a separable sum: two ``(n, C)`` tables
of phases and one matrix product, ``C`` the components of the reported level (a few thousand for the default stack).

Nothing is band-limited but by the pupil, so no harmonic the eye passes is missing, and the image is that of an
infinite panel: no window edge and no wrap-around. The pupil's soft edge is the closed form's, so the image's moiré
components are the closed form's reported ones and the closed form's finer level is the image's error estimate
(:meth:`~wavemoire.Plan.moire_error`).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .. import _memory
from .._grid import coords
from .._numerics import expi
from .._types import Array, Float
from .selection import require_fit
from .spectrum import channel_amplitude, lattice

__all__ = ["lattice_intensity"]


def lattice_intensity(scene, plan, i: int, pad: int = 0) -> Float[Array, "my mx"]:
    """The retinal intensity of wavelength ``i`` on the plan's grid (module docstring), widened by ``pad`` samples on
    every side (``(ny + 2 pad, nx + 2 pad)``: the panel goes on past the window)."""
    lat = lattice(scene)
    keep = np.nonzero(lat.sel.combo_coarse)[0]  # the reported level, as the closed form's figures
    (amp,) = channel_amplitude(scene, lat, i)
    amp = amp[keep].reshape(-1)
    freq = jnp.reshape(lat.total[keep] @ lat.projection.T, (-1, 2))  # (C, 2) eye frame, (fx, fy)
    rd, cd = lat.rd, lat.cd
    ny, nx = (n + 2 * pad for n in plan.shape)
    itemsize = jnp.dtype(cd).itemsize
    # A near viewer's thousands of plane waves: refused as a closed form too large, the plane route renders it.
    require_fit("render", float(itemsize) * ((ny + nx) * amp.shape[0] + 2 * ny * nx),
                f"the lattice route's {amp.shape[0]} plane waves on {ny} x {nx} samples (the window widened by {pad} "
                f"a side for the moiré filter; two phase tables, the field and its intensity)",
                _memory.SMALLER_WINDOW + " or raise rtol (fewer plane waves)")
    oy, ox = plan.center
    # The window's centre as one phase per component, the offsets from it in the tables (float32 keeps the small
    # phases accurate).
    amp = amp * expi(2 * jnp.pi * (freq[:, 0] * ox + freq[:, 1] * oy), cd)
    pitch = jnp.asarray(plan.dx, rd)
    y, x = -coords(ny, pitch), -coords(nx, pitch)
    ey = expi(2 * jnp.pi * y[:, None] * freq[None, :, 1], cd) * amp[None]
    ex = expi(2 * jnp.pi * x[:, None] * freq[None, :, 0], cd)
    field = ey @ ex.T
    gain = (scene.distance / jnp.reshape(scene.eye.eye_length, ())) ** 2
    return gain * (jnp.real(field) ** 2 + jnp.imag(field) ** 2)
