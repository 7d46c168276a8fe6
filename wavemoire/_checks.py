"""Input validation shared by the kernels: refuse bad input before tracing, with messages that name the parameter.

Concrete values (numpy arrays, Python numbers, jax arrays outside a trace) are checked on the host and raise
``ValueError``. Traced values cannot be inspected, so the same condition is attached with ``equinox.error_if``:
the jitted computation then raises at run time instead of returning garbage (DESIGN §2).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._numerics import complex_dtype, real_dtype


def concrete(x) -> np.ndarray | None:
    """``x`` as a numpy array when its value is known now, ``None`` when it is a tracer."""
    if isinstance(x, jax.core.Tracer):
        return None
    try:
        return np.asarray(x)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return None


def require(x, ok, message: str):
    """Return ``x``; raise ``ValueError(message)`` if ``ok`` is concretely false anywhere, else attach ``error_if``.

    ``ok`` may be a zero-argument function; it is then evaluated under ``jax.ensure_compile_time_eval`` so that
    constants inside a jitted function (a Python float wavelength, a fixed grid) are still refused at trace time.
    """
    if callable(ok):
        with jax.ensure_compile_time_eval():
            ok = ok()
    ok_value = concrete(ok)
    if ok_value is not None:
        if not bool(np.all(ok_value)):
            raise ValueError(message)
        return x
    return eqx.error_if(x, ~jnp.all(ok), message)


def _describe(x) -> str:
    value = concrete(x)
    if value is None:
        return "a traced value (checked at run time)"
    if value.size <= 4:
        return repr(value.tolist())
    return f"an array of shape {value.shape}"


def field(fn: str, u, name: str = "u", min_ndim: int = 2):
    """A complex field ``(..., ny, nx)``: at least ``min_ndim`` axes, none empty, all values finite.

    Finiteness is checked when the field is concrete (an eager call). A traced field is not scanned: that would add
    a full pass (and a copy) to every jitted kernel call, and a NaN field gives a visibly NaN result anyway.
    """
    if not hasattr(u, "shape"):
        u = jnp.asarray(u)
    if len(u.shape) < min_ndim:
        raise ValueError(f"{fn}: {name} must have at least {min_ndim} axes (..., ny, nx); got shape {tuple(u.shape)}")
    if any(n == 0 for n in u.shape):
        raise ValueError(f"{fn}: {name} must not have an empty axis; got shape {tuple(u.shape)}")
    dtype = jnp.result_type(u)
    if not jnp.issubdtype(dtype, jnp.number):
        raise ValueError(f"{fn}: {name} must be numeric; got dtype {dtype}")
    if not isinstance(u, jax.core.Tracer):
        with jax.ensure_compile_time_eval():  # a constant captured by a jitted caller is still concrete
            finite_everywhere = bool(jnp.all(jnp.isfinite(u)))
        if not finite_everywhere:
            raise ValueError(f"{fn}: {name} must be finite everywhere (found NaN or inf)")
    return jnp.asarray(u, complex_dtype(u))


def positive(fn: str, name: str, x, dtype, unit: str = "m"):
    """A finite, strictly positive physical quantity (scalar or batch array) cast to ``dtype``."""
    with jax.ensure_compile_time_eval():
        x = jnp.asarray(x, dtype)
    return require(
        x,
        lambda: jnp.isfinite(x) & (x > 0),
        f"{fn}: {name} must be finite and > 0 ({unit}); got {_describe(x)}",
    )


def finite(fn: str, name: str, x, dtype, unit: str = "m"):
    """A finite physical quantity of any sign (scalar or batch array) cast to ``dtype``."""
    with jax.ensure_compile_time_eval():
        x = jnp.asarray(x, dtype)
    return require(x, lambda: jnp.isfinite(x), f"{fn}: {name} must be finite ({unit}); got {_describe(x)}")


def pitch(fn: str, dx, dtype, name: str = "dx"):
    """Sample pitch as a ``(dy, dx)`` array in metres; a scalar means square pixels."""
    with jax.ensure_compile_time_eval():
        d = jnp.asarray(dx, dtype)
        if d.shape == ():
            d = jnp.stack([d, d])
    if d.shape != (2,):
        raise ValueError(f"{fn}: {name} must be a scalar or a pair (dy, dx) in metres; got shape {d.shape}")
    return positive(fn, name, d, dtype)


def shape2(fn: str, shape, name: str = "shape") -> tuple[int, int]:
    """A grid shape ``(ny, nx)`` of positive Python ints."""
    try:
        ny, nx = (int(n) for n in shape)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: {name} must be a pair of positive ints (ny, nx); got {shape!r}") from None
    if ny <= 0 or nx <= 0 or (ny, nx) != tuple(shape):
        raise ValueError(f"{fn}: {name} must be a pair of positive ints (ny, nx); got {shape!r}")
    return ny, nx


def dtype(fn: str, dtype, *inputs):
    """The complex dtype of a constructed array: ``dtype`` if given (must be complex), else what the inputs ask for."""
    if dtype is None:
        return complex_dtype(*inputs)
    dt = jnp.dtype(dtype)
    if not jnp.issubdtype(dt, jnp.complexfloating):
        raise ValueError(f"{fn}: dtype must be complex64 or complex128; got {dt}")
    return jnp.result_type(dt)  # complex128 becomes complex64 when x64 is off


def method(fn: str, name: str, value, allowed) -> str:
    """A static choice among ``allowed`` names."""
    if value not in allowed:
        raise ValueError(f"{fn}: {name} must be one of {sorted(allowed)}; got {value!r}")
    return value


__all__ = ["concrete", "require", "field", "positive", "finite", "pitch", "shape2", "method", "dtype", "real_dtype"]
