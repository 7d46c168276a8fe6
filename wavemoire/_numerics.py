"""The numerical helpers every kernel shares (one home for each).

All of them are pure, jittable and safe to differentiate: singular points are handled with the double-where
pattern ``where(ok, f(where(ok, x, safe)), fallback)`` so that neither the value nor the gradient is NaN
(DESIGN §2).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, Bool, Float, Inexact

__all__ = [
    "complex_dtype",
    "real_dtype",
    "safe_sqrt",
    "safe_div",
    "direction_cosine_root",
    "propagation_residual",
    "carrier",
    "expi",
]


def complex_dtype(*xs) -> jnp.dtype:
    """Complex dtype that the inputs ask for: complex64, or complex128 when x64 is on and an input is 64-bit.

    Python numbers (also inside tuples and lists) are weak and do not raise the precision.
    """
    flat = []
    for x in xs:
        if isinstance(x, (tuple, list)):
            flat.extend(x)
        elif x is not None:
            flat.append(x)
    return jnp.result_type(*flat, jnp.complex64)


def real_dtype(*xs) -> jnp.dtype:
    """Real counterpart of :func:`complex_dtype`."""
    return jnp.finfo(complex_dtype(*xs)).dtype


def safe_sqrt(x: Float[Array, "..."], ok: Bool[Array, "..."] | None = None, fallback=0.0) -> Float[Array, "..."]:
    """``sqrt(x)`` where ``ok`` (default ``x > 0``), ``fallback`` elsewhere; value and gradient finite everywhere."""
    if ok is None:
        ok = x > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, jnp.ones_like(x))), fallback)


def safe_div(num: Inexact[Array, "..."], den: Inexact[Array, "..."], fallback=0.0) -> Inexact[Array, "..."]:
    """``num / den`` where ``den != 0``, ``fallback`` elsewhere; value and gradient finite everywhere."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, jnp.ones_like(den)), fallback)


def direction_cosine_root(s: Float[Array, "..."]) -> tuple[Float[Array, "..."], Bool[Array, "..."]]:
    """``(sqrt(1 - s), propagating)`` for ``s = (λu)² + (λv)²``; 0 on and beyond the evanescent edge ``s >= 1``.

    ``sqrt(1 - s)`` is the direction cosine ``λw`` of a plane wave; its derivative is infinite at the edge, so the
    edge itself counts as evanescent and the gradient there is zero rather than NaN.
    """
    propagating = s < 1
    return safe_sqrt(1 - s, propagating), propagating


def propagation_residual(
    s: Float[Array, "..."], z_over_wavelength: Float[Array, "..."]
) -> tuple[Float[Array, "..."], Bool[Array, "..."]]:
    """Residual propagation phase ``2π z (w - 1/λ)`` in radians, and the propagating mask.

    Written as ``-2π (z/λ) s / (1 + sqrt(1 - s))`` with ``s = λ²(u² + v²)``: the large phase ``k z`` is never formed
    and subtracted, so float32 keeps its accuracy at metre distances (DESIGN §2). Zero where evanescent.
    """
    root, propagating = direction_cosine_root(s)
    phase = -2 * jnp.pi * z_over_wavelength * s / (1 + root)
    return jnp.where(propagating, phase, 0.0), propagating


def carrier(z_over_wavelength: Float[Array, "..."], dtype) -> Inexact[Array, "..."]:
    """Global plane-wave phase ``exp(i k z) = exp(i2π z/λ)``, with the whole cycles removed before the exponential.

    The fractional part is exact to the precision of ``z/λ`` itself: float64 carries it to ~1e-9 rad at 10 m, float32
    only to ~1 rad at metre distances, which is the reason kernels keep it separate from the residual.
    """
    frac = z_over_wavelength - jnp.round(z_over_wavelength)
    return expi(2 * jnp.pi * frac, dtype)


def expi(phase: Float[Array, "..."], dtype) -> Inexact[Array, "..."]:
    """``exp(i phase)`` as the complex ``dtype``, built from cos and sin of the real phase."""
    phase = jnp.asarray(phase, jnp.finfo(dtype).dtype)
    return lax.complex(jnp.cos(phase), jnp.sin(phase))
