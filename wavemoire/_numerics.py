"""The numerical helpers every kernel shares (one home for each).

All of them are pure, jittable and safe to differentiate: singular points are handled with the double-where
pattern ``where(ok, f(where(ok, x, safe)), fallback)`` so that neither the value nor the gradient is NaN
(docs/conventions.md).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float, Inexact

__all__ = [
    "complex_dtype",
    "real_dtype",
    "safe_sqrt",
    "safe_div",
    "direction_cosine_root",
    "propagation_residual",
    "carrier_factor",
    "sinc",
    "expi",
    "materialize",
    "materialize_when_differentiated",
    "taper",
]


def complex_dtype(*xs) -> jnp.dtype:
    """Complex dtype that the inputs ask for: complex64, or complex128 when x64 is on and an input is 64-bit.

    Python numbers (also inside tuples and lists) are weak: beside an array they take its precision; on their own
    they take JAX's default float (float64 with x64 on), as ``jnp.asarray(0.1)`` does.
    """
    flat = []

    def gather(x):
        if isinstance(x, (tuple, list)):
            for item in x:
                gather(item)
        elif x is not None and not isinstance(x, (str, bytes)):  # non-numbers are refused by the validators
            flat.append(x)

    for x in xs:
        gather(x)
    return jnp.result_type(jnp.result_type(*flat) if flat else float, jnp.complex64)


def real_dtype(*xs) -> jnp.dtype:
    """Real counterpart of :func:`complex_dtype`."""
    return jnp.finfo(complex_dtype(*xs)).dtype


def safe_sqrt(x: Float[ArrayLike, "..."], ok: Bool[ArrayLike, "..."] | None = None, fallback=0.0) -> Float[Array, "..."]:
    """``sqrt(x)`` where ``ok`` (default ``x > 0``), ``fallback`` elsewhere; value and gradient finite everywhere."""
    x = jnp.asarray(x)
    if ok is None:
        ok = x > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, jnp.ones_like(x))), fallback)


def safe_div(num: Inexact[ArrayLike, "..."], den: Inexact[ArrayLike, "..."], fallback=0.0) -> Inexact[Array, "..."]:
    """``num / den`` where ``den != 0``, ``fallback`` elsewhere; value and gradient finite everywhere."""
    num, den = jnp.asarray(num), jnp.asarray(den)
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, jnp.ones_like(den)), fallback)


def direction_cosine_root(s: Float[ArrayLike, "..."]) -> tuple[Float[Array, "..."], Bool[Array, "..."]]:
    """``(sqrt(1 - s), propagating)`` for ``s = (λu)² + (λv)²``; 0 on and beyond the evanescent edge ``s >= 1``.

    ``sqrt(1 - s)`` is the direction cosine ``λw`` of a plane wave; its derivative is infinite at the edge, so the
    edge itself counts as evanescent and the gradient there is zero rather than NaN.
    """
    propagating = s < 1
    return safe_sqrt(1 - s, propagating), propagating


def propagation_residual(
    s: Float[ArrayLike, "..."], z_over_wavelength: Float[ArrayLike, "..."]
) -> tuple[Float[Array, "..."], Bool[Array, "..."]]:
    """Residual propagation phase ``2π z (w - 1/λ)`` in radians, and the propagating mask.

    Written as ``-2π (z/λ) s / (1 + sqrt(1 - s))`` with ``s = λ²(u² + v²)``: the large phase ``k z`` is never formed
    and subtracted, so float32 keeps its accuracy at metre distances (docs/conventions.md). Zero where evanescent.
    """
    root, propagating = direction_cosine_root(jnp.asarray(s))
    phase = -2 * jnp.pi * z_over_wavelength * s / (1 + root)
    return jnp.where(propagating, phase, 0.0), propagating


def carrier_factor(z_over_wavelength: Float[ArrayLike, "..."], dtype) -> Inexact[Array, "..."]:
    """Global plane-wave phase ``exp(i k z) = exp(i2π z/λ)``, with the whole cycles removed before the exponential.

    The fractional part is exact to the precision of ``z/λ`` itself: float64 carries it to ~1e-9 rad at 10 m, float32
    only to ~1 rad at metre distances, which is the reason kernels keep it separate from the residual.

    Kernels leave it out unless asked (``carrier=True``): it is a global phase that no intensity sees, and its
    derivative ``2π/λ`` per metre (1.3e7 rad/m at 500 nm) would swamp the part of a float32 tangent that an intensity
    objective depends on (``d|u|²/dz`` cancels it only in exact arithmetic; docs/precision.md).
    """
    frac = z_over_wavelength - jnp.round(z_over_wavelength)
    return expi(2 * jnp.pi * frac, dtype)


def materialize(*xs):
    """Return ``xs`` unchanged, but computed once into buffers before any consumer uses them.

    XLA fuses cheap-looking producers into their consumers: a 1D chirp ``exp(iπx²/(λz))`` broadcast over a 2D field
    is then re-evaluated (cos and sin) for every element, which costs 3x the multiply itself on the CPU. A
    conditional is never fused, so passing the factors through one (with a predicate XLA cannot fold) makes them
    plain buffers. Transparent to jit, vmap (the predicate is unbatched) and autodiff.
    """
    pred = jax.lax.optimization_barrier(jnp.asarray(True))
    out = jax.lax.cond(pred, lambda *a: a, lambda *a: tuple(jnp.zeros_like(v) for v in a), *xs)
    return out if len(xs) > 1 else out[0]


SINC_SERIES_BELOW = 0.1
"""``|x|`` below which :func:`sinc` uses its Maclaurin series (truncation < 1e-16 relative)."""


def sinc(x: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
    """``sin(πx)/(πx)`` (1 at 0), accurate in value and derivative at every ``x`` in float32 and float64.

    ``jnp.sinc`` differentiates the quotient, whose derivative ``(πx cos πx - sin πx)/(πx²)`` cancels catastrophically
    near 0: in float32 ``jax.grad(jnp.sinc)(1e-5)`` is -6.1e-3 (exact -3.3e-5). Below ``|x| < 0.1`` this uses the
    series ``1 - y/3! + y²/5! - ... + y⁵/11!``, ``y = (πx)²``, and its own series for the slope (double-where, so
    neither branch leaks NaN or cancellation into the other); relative error of value and slope <= 3e-6 in float32,
    1e-13 in float64. The slope is a custom JVP formed with the value (one cosine more, kept as the residual of
    reverse mode instead of re-evaluated by it).
    """
    return _sinc(jnp.asarray(x))


def _sinc_parts(x):
    small = jnp.abs(x) < SINC_SERIES_BELOW
    y = jnp.where(small, (jnp.pi * x) ** 2, jnp.zeros_like(x))
    xs = jnp.where(small, jnp.ones_like(x), x)
    return small, y, xs


@jax.custom_jvp
def _sinc(x):
    small, y, xs = _sinc_parts(x)
    series = 1 - y / 6 * (1 - y / 20 * (1 - y / 42 * (1 - y / 72 * (1 - y / 110))))
    return jnp.where(small, series, jnp.sin(jnp.pi * xs) / (jnp.pi * xs))


@_sinc.defjvp
def _sinc_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    value = _sinc(x)
    small, y, xs = _sinc_parts(x)
    # d/dx: -(π² x / 3)(1 - y/10 + y²/280 - y³/15120 + y⁴/1330560) below the threshold, (cos πx - sinc x)/x above.
    series = -(jnp.pi**2 * x / 3) * (1 - y / 10 * (1 - y / 28 * (1 - y / 54 * (1 - y / 88))))
    slope = jnp.where(small, series, (jnp.cos(jnp.pi * xs) - value) / xs)
    return value, slope * dx


@jax.custom_jvp
def materialize_when_differentiated(*xs):
    """Return ``xs`` unchanged; under differentiation, computed once into buffers (:func:`materialize`).

    In a reverse pass XLA otherwise recomputes costly elementwise producers (cosines, sines) in every fusion of the
    backward pass that needs them; a plain forward call keeps its single fused loop.
    """
    return xs if len(xs) > 1 else xs[0]


@materialize_when_differentiated.defjvp
def _materialize_when_differentiated_jvp(primals, tangents):
    out = materialize(*primals)
    return (out, tangents) if len(primals) > 1 else (out, tangents[0])


def expi(phase: Float[ArrayLike, "..."], dtype) -> Inexact[Array, "..."]:
    """``exp(i phase)`` as the complex ``dtype``, built from cos and sin of the real phase.

    Its derivative ``i exp(i phase) dphase`` reuses the value (a custom JVP): JAX's own rules for cos and sin would
    evaluate sin and cos again, and in reverse mode XLA then recomputes them in every fusion of the backward pass
    (the gradient of a triangle spectrum cost 10-19x its forward because of it).
    """
    return _expi(jnp.asarray(phase, jnp.finfo(dtype).dtype), jnp.dtype(dtype))


@partial(jax.custom_jvp, nondiff_argnums=(1,))
def _expi(phase, dtype):
    return lax.complex(jnp.cos(phase), jnp.sin(phase)).astype(dtype)


@_expi.defjvp
def _expi_jvp(dtype, primals, tangents):
    (phase,), (dphase,) = primals, tangents
    e = _expi(phase, dtype)
    return e, e * lax.complex(jnp.zeros_like(dphase), dphase).astype(dtype)


def taper(f, band):
    """Smooth band-limit weight: 1 below ``0.8 band``, 0 above ``band``, a raised cosine between (C¹)."""
    t = jnp.clip((f / band - 0.8) / 0.2, 0.0, 1.0)
    return 0.5 * (1 + jnp.cos(jnp.pi * t))
