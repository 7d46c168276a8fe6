"""The ISO 9241-303 moiré limit: the largest fundamental contrast of a moiré component the standard accepts at its
angular frequency.

ISO 9241-303 (ergonomics of electronic visual displays) limits moiré by its fundamental contrast (the modulation of
the component, ``2 |I(m)| / I(0)`` here) as a function of its angular frequency ``u`` (cycles/degree, at the design
viewing distance): at most ``0.07`` from 0.5 to 7 cycles/degree, where the eye is most sensitive, the allowance
rising to ``1.0`` (any contrast) at 12 cycles/degree. The rise is taken linear in ``u`` between its two corners;
below 0.5 cycles/degree (beats longer than 2° of view: a few centimetres at 0.3 m) the 0.07 limit is kept, a
conservative extension where the standard is silent.

It is a threshold curve like a contrast sensitivity's inverse: ``contrast / iso_limit(u)`` is the component's ratio to
the limit (``<= 1`` passes). As ``csf="iso"`` the visibility pools these ratios, so that ``optimize(objective="iso")``
minimises a smooth maximum of them (Minkowski ``β = ISO_BETA``) and reports the exact worst ratio.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .. import _checks
from .._types import Array, Float, Param

__all__ = ["iso_limit", "iso_ratio", "ISO_FLOOR", "ISO_CORNERS", "ISO_BETA", "ISO_COUNT"]

ISO_FLOOR = 0.07
"""The limit of a moiré's fundamental contrast from 0.5 to 7 cycles/degree."""
ISO_CORNERS = (7.0, 12.0)
"""Cycles/degree where the allowance starts to rise and where it reaches 1 (any contrast)."""
ISO_BETA = 16.0
"""The Minkowski exponent of the smooth maximum that ``optimize(objective="iso")`` minimises: at most
``M^(1/16)`` above the worst ratio of ``M`` components (1.14x for 8), and exact where one component dominates."""


ISO_COUNT = 8
"""Components with the largest ratios that the ISO judgement lists (``iso_judgement``, ``summary.json``)."""


def iso_limit(u: Param) -> Float[Array, "..."]:
    """The largest fundamental contrast ISO 9241-303 allows at ``u`` cycles/degree (module docstring)."""
    return _limit(_checks.as_array(u, None))


@jax.jit
def _limit(u):
    """:func:`iso_limit` (one compiled program a shape and dtype, not one an operation)."""
    lo, hi = ISO_CORNERS
    t = jnp.clip((u - lo) / (hi - lo), 0.0, 1.0)
    return ISO_FLOOR + (1.0 - ISO_FLOOR) * t


def iso_ratio(contrast: Param, u: Param) -> Float[Array, "..."]:
    """``contrast / iso_limit(u)``: at most 1 passes."""
    return jnp.asarray(contrast) / iso_limit(u)
