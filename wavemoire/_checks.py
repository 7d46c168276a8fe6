"""Input validation shared by the kernels: refuse bad input before tracing, with messages that name the parameter.

Concrete values (numpy arrays, Python numbers, jax arrays outside a trace) are checked on the host and raise
``ValueError``. Traced values cannot be inspected, so the same condition is attached with ``equinox.error_if``:
the jitted computation then raises at run time instead of returning garbage (docs/conventions.md). Every message starts with
the function's name and names the parameter and what is allowed.
"""

from __future__ import annotations

import functools
import math
import numbers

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


def host(x):
    """``x`` as a numpy array when its value is known now, else ``x``: a check written with operators and array
    methods (``abs(v) < np.inf``, ``(v > 0).all()``) then runs in numpy, where eager JAX would compile a small
    program for each operation and shape (a scene's constructors: about 20)."""
    value = concrete(x)
    return x if value is None else value


def primal(x):
    """``x`` with differentiation's tracers unwrapped (eager ``grad`` or ``jvp``: their value is known now)."""
    while isinstance(x, jax.core.Tracer) and hasattr(x, "primal"):
        x = x.primal
    return x


def require(x, ok, message: str):
    """Return ``x``; raise ``ValueError(message)`` if ``ok`` is concretely false anywhere, else attach ``error_if``.

    ``ok`` may be a zero-argument function; it is then evaluated under ``jax.ensure_compile_time_eval`` so that
    constants inside a jitted function (a Python float wavelength, a fixed grid) are still refused at trace time.
    """
    return require_all([(x, ok, message)])[0]


def require_all(checks) -> list:
    """``[x for x, ok, message in checks]``, each checked as :func:`require` checks it, the traced ones by one
    ``error_if`` that raises the first failing one's message. One, not one a value: each ``error_if`` walks and
    formats the Python stack while tracing and adds a callback to the program (one for each of a traced scene's
    twenty limits: the default visibility's gradient traced in 2.49 s with them, 1.49 s with one)."""
    out, traced = [], []
    for x, ok, message in checks:
        if callable(ok):
            with jax.ensure_compile_time_eval():
                ok = ok()
        ok_value = concrete(ok)
        if ok_value is None:
            traced.append((len(out), ~jnp.all(ok), message))
        elif not bool(np.all(ok_value)):
            raise ValueError(message)
        out.append(x)
    if traced:
        where = [i for i, _, _ in traced]
        bad = jnp.stack([b for _, b, _ in traced])
        checked = eqx.branched_error_if([out[i] for i in where], jnp.any(bad), jnp.argmax(bad),
                                        [m for _, _, m in traced])
        for i, x in zip(where, checked):
            out[i] = x
    return out


def as_array(x, dtype):
    """``jnp.asarray(x, dtype)`` without compiling a program for a host value: JAX converts a number or a numpy
    array (to a strong ``dtype``, or copies it) with one small compiled program for each shape and dtype, where
    ``jax.device_put`` of the value numpy made only puts it on the device. A number without ``dtype`` stays weakly
    typed (so that it does not promote a float32 computation), as ``jnp.asarray`` leaves it. Tracers, JAX arrays
    (their device kept) and sequences without ``dtype`` (whose promotion is JAX's) go through ``jnp.asarray``, also
    under a trace (``ensure_compile_time_eval``: a constant stays concrete)."""
    if not isinstance(x, jax.Array):
        if dtype is None:
            if isinstance(x, numbers.Number | np.ndarray | np.generic):
                return put(x)
        else:
            dtype = jax.dtypes.canonicalize_dtype(dtype)  # float64 is float32 where x64 is off
            try:
                with np.errstate(over="ignore"):  # as JAX casts: too large for float32 is inf (and refused as such)
                    value = np.asarray(x, dtype)
            except (TypeError, ValueError, jax.errors.TracerArrayConversionError,
                    jax.errors.ConcretizationTypeError):
                value = None  # a sequence holding tracers
            if value is not None and value.dtype != object:
                return put(value)
    with jax.ensure_compile_time_eval():
        return jnp.asarray(x, dtype)


def put(value):
    """A host value (a number, a numpy array) as a concrete JAX array, also inside a jitted caller (where
    ``jax.device_put`` alone would be traced)."""
    with jax.ensure_compile_time_eval():
        return jax.device_put(value)


def describe(x) -> str:
    """A short description of a value for an error message: the value itself when small and concrete."""
    value = concrete(x)
    if value is None:
        return "a traced value (checked at run time)"
    if value.size <= 4:
        if value.dtype.kind == "f":  # 6 digits: 162e-6 reads 0.000162, not 0.00016199999999999998
            value = np.array([float(f"{x:.6g}") for x in value.ravel()]).reshape(value.shape)
        return repr(value.tolist())
    return f"an array of shape {value.shape}"


def numeric_kind(x):
    """The numpy dtype kind of ``x`` ('b', 'i', 'u', 'f', 'c'), or None when it is not numeric."""
    if isinstance(x, (str, bytes)):
        return None
    try:
        if hasattr(x, "dtype") or isinstance(x, numbers.Number):
            dt = jnp.result_type(x)
        else:  # a sequence: of numbers or arrays (its kind found by numpy, no program compiled), or of tracers
            try:
                dt = np.asarray(x).dtype
            except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
                dt = jnp.asarray(x).dtype
    except (TypeError, ValueError):
        return None
    return np.dtype(dt).kind if np.dtype(dt).kind in "biufc" else None


def real(fn: str, name: str, x, dtype, unit: str = "m"):
    """``x`` as a real array of ``dtype``: ints and floats pass; strings, bools, complex and objects are refused."""
    kind = numeric_kind(x)
    if kind not in ("i", "u", "f"):
        what = "bool" if kind == "b" else "complex" if kind == "c" else type(x).__name__
        raise ValueError(f"{fn}: {name} must be a real number or array ({unit}); got {what}")
    return as_array(x, dtype)


def amplitude(fn: str, name: str, x, dtype):
    """A finite complex (or real) amplitude cast to the complex ``dtype``; bools and non-numbers are refused."""
    kind = numeric_kind(x)
    if kind not in ("i", "u", "f", "c"):
        what = "bool" if kind == "b" else type(x).__name__
        raise ValueError(f"{fn}: {name} must be a (complex) number or array; got {what}")
    a = as_array(x, dtype)
    return require(a, lambda v=host(a): abs(v) < np.inf, f"{fn}: {name} must be finite; got {describe(a)}")


def positive(fn: str, name: str, x, dtype, unit: str = "m"):
    """A finite, strictly positive physical quantity (scalar or batch array) cast to ``dtype``."""
    x = real(fn, name, x, dtype, unit)
    return require(
        x,
        lambda v=host(x): (abs(v) < np.inf) & (v > 0),
        f"{fn}: {name} must be finite and > 0 ({unit}); got {describe(x)}",
    )


def finite(fn: str, name: str, x, dtype, unit: str = "m"):
    """A finite physical quantity of any sign (scalar or batch array) cast to ``dtype``."""
    x = real(fn, name, x, dtype, unit)
    return require(x, lambda v=host(x): abs(v) < np.inf, f"{fn}: {name} must be finite ({unit}); got {describe(x)}")


def nonzero(fn: str, name: str, x, dtype, unit: str = "m", why: str = ""):
    """A finite, nonzero physical quantity of any sign."""
    x = finite(fn, name, x, dtype, unit)
    return require(x, lambda v=host(x): v != 0, f"{fn}: {name} must be nonzero ({unit}){why}; got {describe(x)}")


def scalar(fn: str, name: str, x, hint: str = ""):
    """Refuse a non-scalar ``x`` (a parameter that is not a batch axis of this function)."""
    if np.ndim(x) != 0:
        raise ValueError(f"{fn}: {name} must be a scalar{hint}; got shape {np.shape(x)}")
    return x


def pair(fn: str, name: str, x, dtype, unit: str = "m", batched: bool = False):
    """A real pair ``(y, x)`` (or a batch ``(..., 2)`` if ``batched``), finite."""
    p = real(fn, name, x, dtype, unit)
    if (p.shape[-1:] != (2,)) if batched else (p.shape != (2,)):
        raise ValueError(f"{fn}: {name} must be a pair (y, x) in {unit}{' (or a batch (..., 2))' if batched else ''}; "
                         f"got shape {p.shape}")
    return require(p, lambda v=host(p): abs(v) < np.inf, f"{fn}: {name} must be finite ({unit}); got {describe(p)}")


def pitch(fn: str, dx, dtype, name: str = "dx"):
    """Sample pitch as a ``(dy, dx)`` array in metres; a scalar means square pixels."""
    d = real(fn, name, dx, dtype)
    if d.shape == ():
        if concrete(d) is not None and not d.weak_type:
            d = put(np.stack([host(d)] * 2))  # on the host: no program compiled (as_array)
        else:
            with jax.ensure_compile_time_eval():
                d = jnp.stack([d, d])
    if d.shape != (2,):
        raise ValueError(f"{fn}: {name} must be a scalar or a pair (dy, dx) in metres; got shape {d.shape}")
    return positive(fn, name, d, dtype)


def static_float(fn: str, name: str, value, low: float = 0.0, high: float = math.inf, unit: str = "m") -> float:
    """A Python (or numpy) real number in ``[low, high)``, returned as a float: a static setting, not a traced one."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not low <= value < high:
        bounds = f">= {low:g}" if high == math.inf else f"in [{low:g}, {high:g})"
        raise ValueError(f"{fn}: {name} must be a number {bounds} ({unit}); got {value!r}")
    return float(value)


def shape2(fn: str, shape, name: str = "shape") -> tuple[int, int]:
    """A grid shape ``(ny, nx)`` of positive Python ints."""
    try:
        ny, nx = (int(n) for n in shape)
        exact = (ny, nx) == tuple(shape) and not any(isinstance(n, bool) for n in shape)
    except (TypeError, ValueError):
        exact = False
    if not exact or ny <= 0 or nx <= 0:
        raise ValueError(f"{fn}: {name} must be a pair of positive ints (ny, nx); got {shape!r}")
    return ny, nx


def positive_int(fn: str, name: str, value, lo: int = 1, allow_none: bool = False):
    """A Python int ``>= lo`` (or ``None`` when allowed)."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < lo:
        raise ValueError(f"{fn}: {name} must be an int >= {lo}{' or None' if allow_none else ''}; got {value!r}")
    return int(value)


def field(fn: str, u, name: str = "u", min_ndim: int = 2):
    """A field ``(..., ny, nx)``, real or complex: at least ``min_ndim`` axes, none empty, all values finite.

    Finiteness is checked when the field is concrete (an eager call). A traced field is not scanned: that would add
    a full pass (and a copy) to every jitted kernel call, and a NaN field gives a visibly NaN result anyway.
    """
    kind = numeric_kind(u)
    if kind not in ("i", "u", "f", "c"):
        what = "bool" if kind == "b" else type(u).__name__
        raise ValueError(f"{fn}: {name} must be a numeric array (..., ny, nx), real or complex; got {what}")
    if not hasattr(u, "shape"):
        u = jnp.asarray(u)
    if len(u.shape) < min_ndim:
        raise ValueError(f"{fn}: {name} must have at least {min_ndim} axes (..., ny, nx); got shape {tuple(u.shape)}")
    if any(n == 0 for n in u.shape):
        raise ValueError(f"{fn}: {name} must not have an empty axis; got shape {tuple(u.shape)}")
    if not isinstance(u, jax.core.Tracer):
        with jax.ensure_compile_time_eval():  # a constant captured by a jitted caller is still concrete
            finite_everywhere = bool(_all_finite(u))
        if not finite_everywhere:
            raise ValueError(f"{fn}: {name} must be finite everywhere (found NaN or inf)")
        return as_array(u, complex_dtype(u))  # a numpy field stays concrete inside jit (its support can be judged)
    return jnp.asarray(u, complex_dtype(u))


@jax.jit
def _all_finite(u):
    """Whether every value of ``u`` is finite (one compiled program a shape, not one an operation)."""
    return jnp.all(jnp.isfinite(u))


DEGENERATE_TOLERANCE = 1e4
"""A triangle is degenerate when twice its area is below this many machine epsilons times its longest edge²: its
normal (a cross product of edges rounded to eps |e|) could not be formed to better than 1e-4."""


def triangles(fn: str, v, ndim: int, name: str = "vertices", *, nondegenerate: bool = False):
    """Validated ``(..., 3, ndim)`` triangle vertices (metres): real, the right shape, finite, and (if asked) not
    degenerate, judged relative to the edge lengths: ``2|T| > 1e4 eps max|e|²`` (eps of the dtype), so a collinear
    triple is refused at any scale, while slivers up to ~4e11:1 in float64 (~800:1 in float32) pass."""
    kind = numeric_kind(v)
    if kind not in ("i", "u", "f"):
        what = "bool" if kind == "b" else "complex" if kind == "c" else type(v).__name__
        raise ValueError(f"{fn}: {name} must be a real array (..., 3, {ndim}) in metres; got {what}")
    shape = tuple(np.shape(v)) if not hasattr(v, "shape") else tuple(v.shape)
    if len(shape) < 2 or shape[-2:] != (3, ndim):
        raise ValueError(f"{fn}: {name} must have shape (..., 3, {ndim}) (triangles of {ndim}D points, metres); "
                         f"got {shape}")
    v = as_array(v, real_dtype(v))
    v = require(v, lambda h=host(v): abs(h) < np.inf, f"{fn}: {name} must be finite (metres)")
    if nondegenerate:
        def ok():
            e1, e2, e3 = v[..., 1, :] - v[..., 0, :], v[..., 2, :] - v[..., 0, :], v[..., 2, :] - v[..., 1, :]
            if ndim == 2:
                twice_area = jnp.abs(e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0])
            else:
                twice_area = jnp.sqrt(jnp.sum(jnp.cross(e1, e2) ** 2, axis=-1))
            longest = jnp.max(jnp.stack([jnp.sum(e**2, axis=-1) for e in (e1, e2, e3)]), axis=0)
            return twice_area > DEGENERATE_TOLERANCE * jnp.finfo(v.dtype).eps * longest

        v = require(v, ok, f"{fn}: {name} must not form degenerate (zero-area or collinear) triangles")
    return v


def broadcast(fn: str, **shapes) -> tuple[int, ...]:
    """``jnp.broadcast_shapes`` of named shapes, refusing incompatible ones with their names and shapes."""
    try:
        return tuple(jnp.broadcast_shapes(*shapes.values()))
    except ValueError:
        listed = ", ".join(f"{k} {tuple(v)}" for k, v in shapes.items())
        raise ValueError(f"{fn}: the batch shapes do not broadcast together: {listed}") from None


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
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{fn}: {name} must be one of {sorted(allowed)}; got {value!r}")
    return value


NAMES = {
    "dx": "the sample pitch of a grid is 'dx' everywhere ('pitch' is a pattern's period)",
    "center": "the position of a grid's centre sample (or a shape's centre) is 'center' everywhere ('offset' "
              "shifts a pattern's lattice)",
}
"""Why each name was chosen, by concept (``texture_dx`` is a ``dx``)."""


def renamed(fn: str, **old_to_new):
    """Decorator refusing the keywords a public function had before the names were made one per concept
    (docs/conventions.md), with a message that names the new keyword."""

    def wrap(f):
        @functools.wraps(f)
        def checked(*args, **kwargs):
            for old, new in old_to_new.items():
                if old in kwargs:
                    raise TypeError(f"{fn}: keyword {old!r} is now {new!r}: {NAMES[new.rsplit('_', 1)[-1]]}")
            return f(*args, **kwargs)

        return checked

    return wrap


def scene(fn: str, value):
    """The one check of a scene argument (``render``, ``visibility``, ``moire_peaks``, ``sweep``, ``optimize``): a
    :class:`~wavemoire.Scene`, with a hint for the things users pass instead (a scene file's path or name), its
    values inside their limits (:func:`wavemoire.layers.limits.checked_values`: the scene to use, traced values with
    their run-time checks)."""
    from .layers.scene import Scene

    if isinstance(value, Scene):
        from .layers.limits import checked_values

        return checked_values(fn, value)  # values set after it was built, traced ones at run time
    hint = ""
    if isinstance(value, str) or hasattr(value, "__fspath__"):
        hint = "; load a scene file with wavemoire.load_scene(path), or take wavemoire.default_scene()"
    raise ValueError(f"{fn}: scene must be a wavemoire.Scene; got {type(value).__name__}{hint}")


__all__ = ["renamed", "scene", "concrete", "primal", "require", "describe", "numeric_kind", "real", "amplitude", "field", "positive", "finite", "nonzero", "scalar", "pair",
           "pitch", "shape2", "positive_int", "triangles", "broadcast", "method", "dtype", "real_dtype"]
