"""The sampling policy shared by the kernels: refuse what would be wrong, warn what is merely coarse.

* A condition whose violation makes the result wrong (an aliased chirp over the field's support, a band limit
  that keeps almost nothing, an output window beyond the band the input resolves) raises ``ValueError`` with the
  figure and the fix, or, for traced values, an ``equinox.error_if`` run-time error. ``check=False`` skips it.
* A condition whose violation only degrades accuracy (a coarsely sampled pupil, intensity harmonics above the
  retina's Nyquist) gives a :class:`SamplingWarning` with the figure and the fix; the result is returned.

Chirp conditions are judged over the field's *support* when the field is concrete: the samples whose amplitude
exceeds ``SUPPORT_THRESHOLD`` times the peak. A field that vanishes near the window edges (a pupil in a padded
window, a beam) is then not refused for a chirp that is aliased only where the field is zero. A traced field is
judged over the whole window.
"""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np

from . import _checks

SUPPORT_THRESHOLD = 1e-4
"""Relative amplitude below which a sample counts as outside the field's support (energy 1e-8 of the peak)."""


class SamplingWarning(UserWarning):
    """A sampling choice that makes a result coarse but still meaningful; the message gives the figure and the fix."""


def warn(message: str, stacklevel: int = 3) -> None:
    """Issue a :class:`SamplingWarning`."""
    warnings.warn(message, SamplingWarning, stacklevel=stacklevel)


@jax.jit
def _support_index(u):
    """Largest ``|i - ny//2|`` and ``|j - nx//2|`` of samples above the support threshold (over all batch axes)."""
    a = jnp.abs(u)
    a = jnp.max(a.reshape((-1,) + a.shape[-2:]), axis=0)
    inside = a > SUPPORT_THRESHOLD * jnp.max(a)
    ny, nx = a.shape
    # numpy constants: it runs under ensure_compile_time_eval (support_samples), where JAX would run (and compile)
    # each operation on constants eagerly.
    iy = np.abs(np.arange(ny) - ny // 2)
    ix = np.abs(np.arange(nx) - nx // 2)
    return (jnp.max(jnp.where(jnp.any(inside, axis=1), iy, 0)), jnp.max(jnp.where(jnp.any(inside, axis=0), ix, 0)))


def support_samples(u) -> tuple[np.ndarray, bool]:
    """``(k, judged)``: the largest ``|i - ny//2|`` and ``|j - nx//2|`` (in samples) of the field's support, and
    whether the field was concrete; for a traced field the window's own half-widths ``(ny//2, nx//2)`` and False."""
    ny, nx = u.shape[-2:]
    if isinstance(u, jax.core.Tracer):
        return np.array([ny // 2, nx // 2], float), False
    with jax.ensure_compile_time_eval():
        iy, ix = (int(k) for k in _support_index(u))
    return np.array([iy, ix], float), True


def chirp_ok(extent, d, lz_abs):
    """The chirp ``exp(iπ|x|²/(λz))`` is sampled over ``|x| <= extent`` while ``2 extent d <= λ|z|`` on both axes.

    ``extent`` and ``d`` are ``(2,)`` of one dtype, ``lz_abs`` batch-shaped; returns a boolean over the batch.
    Operators and array methods only: numpy arrays (a concrete check, no program compiled) or JAX arrays alike.
    """
    need = 2 * extent * d  # (2,)
    return (need.reshape((1,) * lz_abs.ndim + (2,)) <= lz_abs[..., None]).all(axis=-1)


def check_chirp(fn: str, x, u, d, lam, z, *, what: str = "input chirp", name: str = "z"):
    """Refuse a Fresnel chirp ``exp(iπ|x|²/(λz))`` under-sampled over the field's support (wrong, not coarse).

    ``d`` is the ``(2,)`` pitch, ``lam`` and ``z`` the batch-shaped ``(..., 1, 1)`` parameters. Returns ``x`` (the
    traced check rides on it).
    """
    k, judged = support_samples(u)
    where = "the field's support" if judged else "the window"
    # Operators and array methods on numpy where the values are concrete (no program compiled), on JAX where traced.
    d, lam, z = (_checks.host(v) for v in (d, lam, z))
    lz = abs(lam * z)[..., 0, 0]
    extent = k.astype(d.dtype) * d
    ok = chirp_ok(extent, d, lz)
    need = _checks.concrete((2 * extent * d).max() / lz.min())
    figure = f"2 x_max dx / (wavelength |{name}|) = {float(need):.3g} > 1 over {where}; " if need is not None else ""
    return _checks.require(
        x,
        ok,
        f"{fn}: the {what} is under-sampled (aliased): {figure}use a larger |{name}|, a finer pitch or fewer "
        f"samples, or pass check=False if the field's own phase cancels the chirp (e.g. a lens focused at {name})",
    )


__all__ = ["SamplingWarning", "SUPPORT_THRESHOLD", "warn", "support_samples", "chirp_ok", "check_chirp"]
