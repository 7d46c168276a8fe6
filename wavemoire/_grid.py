"""Centred sample grids, FFT frequency grids and explicit batch broadcasting.

Sample ``(i, j)`` of a centred grid sits at ``x = (j - nx//2) dx``, ``y = (i - ny//2) dy`` (docs/conventions.md). Arrays are
``(..., ny, nx)`` with batch axes leading; physical parameters broadcast over the batch axes only, and every
broadcast is written out so that ``jax_numpy_rank_promotion="raise"`` holds.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks, _memory
from ._numerics import materialize
from ._types import Array, Float, Inexact, Shaped


def coords(n: int, d: Float[Array, ""]) -> Float[Array, " n"]:
    """Centred sample positions ``(j - n//2) d`` for ``j = 0..n-1`` (same unit as ``d``)."""
    return (jnp.arange(n) - n // 2).astype(jnp.result_type(d)) * d


def fft_freqs(n: int, d: Float[Array, ""]) -> Float[Array, " n"]:
    """Frequencies of an unshifted length-``n`` DFT of samples at pitch ``d``: ``k / (n d)`` in FFT order (cycles/unit)."""
    return jnp.fft.fftfreq(n).astype(jnp.result_type(d)) / d


def batch_broadcast(
    fn: str, u: Shaped[Array, "... ny nx"], *, work: float | int = 0, **params
) -> tuple[Shaped[Array, "... ny nx"], list]:
    """Broadcast ``u`` and named per-batch parameters to one batch shape.

    ``u`` has shape ``(*b, ny, nx)``; each parameter is a scalar or an array broadcastable to the batch shape (a
    ``ValueError`` names the parameters when they are not). ``work`` is the number of grid-sized arrays of ``u``'s
    dtype the caller keeps alive per batch element: the call is refused before anything is broadcast if they cannot
    fit in memory. Returns ``u`` with the full batch shape and each parameter reshaped to ``(*batch, 1, 1)`` so it
    multiplies the grid axes without implicit rank promotion.
    """
    batch = _checks.broadcast(fn, u=u.shape[:-2], **{k: jnp.shape(p) for k, p in params.items()})
    if work:
        _memory.require_field_memory(fn, u, work, batch=batch)
    if u.shape[:-2] != batch:
        u = jnp.broadcast_to(u, batch + u.shape[-2:])
    return u, batch_params(fn, batch=batch, **params)


def batch_params(fn: str, batch: tuple[int, ...] | None = None, **params) -> list:
    """Named parameters broadcast to one batch shape (theirs, or ``batch``) and reshaped to ``(*batch, 1, 1)``.

    Concrete parameters stay concrete inside a jitted caller, so their validation still happens at trace time.
    """
    if batch is None:
        batch = _checks.broadcast(fn, **{k: jnp.shape(p) for k, p in params.items()})
    return [_batched(p, batch) for p in params.values()]


def _batched(p, batch):
    """``p`` broadcast to ``batch`` and given two unit grid axes: on the host when it is concrete and strongly typed
    (no program compiled for each parameter of an eager call)."""
    value = _checks.concrete(p)
    if value is not None and not (isinstance(p, int | float | complex) or getattr(p, "weak_type", False)):
        return _checks.put(np.broadcast_to(value, batch)[..., None, None])
    with jax.ensure_compile_time_eval():
        return jnp.broadcast_to(p, batch)[..., None, None]


def lift(a: Shaped[Array, "*grid"], nbatch: int) -> Shaped[Array, "..."]:
    """Prepend ``nbatch`` unit axes to an array so it broadcasts against ``(*batch, 1, 1)`` parameters."""
    return a.reshape((1,) * nbatch + a.shape)


def to_rank(a: Shaped[Array, "..."], batch_rank: int, core: int = 0) -> Shaped[Array, "..."]:
    """``a`` with unit axes prepended so that its batch part (all but the last ``core`` axes) has ``batch_rank``
    axes: broadcasting without copying and without implicit rank promotion."""
    return lift(a, batch_rank - (a.ndim - core))


def outer(ay: Shaped[Array, "*b ny"], ax: Shaped[Array, "*b nx"]) -> Shaped[Array, "*b ny nx"]:
    """Separable grid ``ay[..., :, None] * ax[..., None, :]``."""
    return ay[..., :, None] * ax[..., None, :]


def separable(
    u: Inexact[Array, "*b ny nx"], ay: Inexact[Array, "*#b ny"], ax: Inexact[Array, "*#b nx"]
) -> Inexact[Array, "*b ny nx"]:
    """``u * ay[..., :, None] * ax[..., None, :]`` without forming the outer product.

    The factors are materialised first (see :func:`~wavemoire._numerics.materialize`) and applied as two broadcast
    multiplies, which XLA fuses with neighbouring elementwise work into one pass over ``u``.
    """
    ay, ax = materialize(ay, ax)
    return (u * ay[..., :, None]) * ax[..., None, :]


def centre_phase(n: int, dtype) -> Float[Array, " n"]:
    """Phase ``2π c j / n`` (radians, reduced mod 2π exactly in integers) with ``c = n//2``.

    A centred DFT ``Σ_j x_j exp(-i2π (j-c)(m-c)/n)`` equals ``exp(-i2π c²/n) e_m Σ_j (x_j e_j) exp(-i2π jm/n)`` with
    ``e_j = exp(i 2π c j / n)``: modulating by this phase before and after a plain FFT replaces two fftshifts.
    """
    c = n // 2
    j = jnp.arange(n)
    return (2 * jnp.pi / n) * ((c * j) % n).astype(dtype)


def centre_constant_phase(n: int, dtype) -> Float[Array, ""]:
    """The constant ``-2π c²/n`` (radians, mod 2π) of :func:`centre_phase`'s identity."""
    c = n // 2
    return jnp.asarray(-2 * jnp.pi * ((c * c) % n) / n, dtype)
