"""Sampling diagnostics of the cascaded Fresnel transform (DESIGN §3.2), as a report and as a check.

With an object grid of N samples at pitch dx, a distance L, an eye length d and pupil diameter D:

* pupil-plane pitch ``dx2 = λL/(N dx)``; samples across the pupil ``D/dx2 = D N dx/(λL)`` (want >= 16);
* the residual defocus chirp ``exp(iπW|x2|²/λ)`` is sampled at the pupil edge while ``|W| <= λ/(D dx2)``
  (without a pupil, at the window edge: ``|W| <= λ/(N dx2²)``);
* the object-side SFT chirp ``exp(iπ|x1|²/(λL))`` is sampled while ``N dx² <= λL``;
* the intensity is alias-free while ``dx <= λL/(2D)`` (the pupil passes object frequencies up to ``D/(2λL)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks
from .._grid import lift

MIN_PUPIL_SAMPLES = 16


@dataclass(frozen=True)
class EyeSampling:
    """What a CdFr grid can carry (SI units; dioptres for W), worst case over axes and batch."""

    pupil_samples: float | None  # samples across the pupil (None without a pupil)
    defocus: float  # |W| of the problem, dioptres
    defocus_limit: float  # largest |W| the pupil-plane grid carries, dioptres
    object_chirp_ratio: float  # N dx² / (λ L): must be <= 1
    alias_free_pitch: float | None  # largest object pitch with alias-free intensity, m (None without a pupil)
    pitch: float  # the object pitch (largest axis), m
    problems: tuple[str, ...] = field(default=())

    @property
    def ok(self) -> bool:
        return not self.problems

    def __str__(self) -> str:
        lines = [
            f"pupil samples       {self.pupil_samples if self.pupil_samples is None else round(self.pupil_samples, 1)}"
            f" (want >= {MIN_PUPIL_SAMPLES})",
            f"defocus |W|         {self.defocus:.4g} D (grid carries <= {self.defocus_limit:.4g} D)",
            f"object chirp        N dx²/(λL) = {self.object_chirp_ratio:.3g} (must be <= 1)",
            f"alias-free pitch    {self.alias_free_pitch if self.alias_free_pitch is None else f'{self.alias_free_pitch:.4g} m'}"
            f" (pitch {self.pitch:.4g} m)",
        ]
        return "\n".join(lines + [f"PROBLEM: {p}" for p in self.problems])


def _report(shape, d, lam, L, de, w, pd) -> EyeSampling:
    """Host-side report from concrete numpy values; ``d`` is (..., 2), the rest broadcast over the batch."""
    n = np.asarray(shape, float)
    d = np.asarray(d, float).reshape(-1, 2)
    lam, L, w = (np.asarray(a, float).reshape(-1, 1) for a in (lam, L, w))
    dp = lam * L / (n * d)  # pupil-plane pitch (batch, 2)
    problems = []
    ratio = float(np.max(n * d**2 / (lam * L)))
    if ratio > 1:
        dmax = float(np.min(np.sqrt(lam * L / n)))
        problems.append(
            f"the object-side chirp is under-sampled: N dx²/(λL) = {ratio:.3g} > 1; use a pitch <= {dmax:.4g} m "
            f"(or fewer samples), or check=False if the object vanishes near the window edges"
        )
    wabs = float(np.max(np.abs(w)))
    if pd is None:
        limit = float(np.min(lam / (n * dp**2)))
        samples = alias = None
        if wabs > limit:
            nmin = int(np.max(np.ceil(np.abs(w) * lam * L**2 / d**2)))
            problems.append(
                f"residual defocus |W| = {wabs:.4g} D exceeds the {limit:.4g} D the lens-plane window carries; "
                f"use N >= {nmin} samples per axis"
            )
    else:
        D = np.asarray(pd, float).reshape(-1, 1)
        limit = float(np.min(lam / (D * dp)))
        samples = float(np.min(D / dp))
        alias = float(np.min(lam * L / (2 * D)))
        if samples < MIN_PUPIL_SAMPLES:
            nmin = int(np.max(np.ceil(MIN_PUPIL_SAMPLES * lam * L / (D * d))))
            problems.append(
                f"the pupil is under-sampled: {samples:.1f} samples across it, need >= {MIN_PUPIL_SAMPLES}; "
                f"use N >= {nmin} samples per axis (a wider object window N dx)"
            )
        if wabs > limit:
            nmin = int(np.max(np.ceil(np.abs(w) * D * L / d)))
            problems.append(
                f"residual defocus |W| = {wabs:.4g} D exceeds the {limit:.4g} D the pupil-plane grid carries; "
                f"use N >= {nmin} samples per axis"
            )
        if float(np.max(d)) > alias:
            problems.append(
                f"the object pitch {float(np.max(d)):.4g} m aliases the intensity the pupil passes; "
                f"use a pitch <= {alias:.4g} m"
            )
    return EyeSampling(samples, wabs, limit, ratio, alias, float(np.max(d)), tuple(problems))


def eye_sampling(shape, dx, wavelength, distance, eye_length, focal_length, pupil_diameter=None, defocus=0.0):
    """Sampling report of a CdFr problem (host-side; all values concrete, SI units).

    Args:
        shape: object grid ``(ny, nx)``.
        dx: object pitch in metres, scalar or ``(dy, dx)``.
        wavelength, distance, eye_length, focal_length: metres (scalars or arrays, worst case reported).
        pupil_diameter: metres, or ``None``.
        defocus: extra dioptres added to ``W = 1/L + 1/d - 1/f``.

    Returns:
        :class:`EyeSampling`; ``.ok`` is False when a result would be wrong, ``.problems`` says how to fix it.
    """
    ny, nx = _checks.shape2("eye_sampling", shape)
    d = np.broadcast_to(np.asarray(dx, float), (2,))
    lam, L, de, f = (np.asarray(a, float) for a in (wavelength, distance, eye_length, focal_length))
    w = 1 / L + 1 / de - 1 / f + np.asarray(defocus, float)
    return _report((ny, nx), d, lam, L, de, w, pupil_diameter)


def check_eye_sampling(fn, shape, d, lam, L, de, w, pd):
    """Refuse a CdFr grid that under-samples the problem (``ValueError`` when concrete, ``error_if`` when traced).

    ``d`` is the object pitch, ``(2,)`` or batch-shaped ``(..., 2)``; the other parameters are ``(..., 1, 1)``.
    Returns ``L`` (the traced check rides on the distance, not on the field).
    """
    ny, nx = shape
    values = [_checks.concrete(a) for a in (d, lam, L, de, w)] + [None if pd is None else _checks.concrete(pd)]
    if all(v is not None for v in values[:5]) and (pd is None or values[5] is not None):
        report = _report((ny, nx), *values[:5], values[5] if pd is not None else None)
        if not report.ok:
            raise ValueError(f"{fn}: " + "; ".join(report.problems) + " (pass check=False to skip this check)")
        return L
    with jax.ensure_compile_time_eval():
        n = jnp.asarray([ny, nx], jnp.result_type(d))
        dd = d if d.ndim > 1 else lift(d, lam.ndim - 2)
        lam1, L1, w1 = lam[..., 0], L[..., 0], jnp.abs(w[..., 0])  # (..., 1)
        dp = lam1 * L1 / (n * dd)
        ok = jnp.all(n * dd**2 <= lam1 * L1)
        if pd is None:
            ok = ok & jnp.all(w1 <= lam1 / (n * dp**2))
        else:
            D = pd[..., 0]
            ok = ok & jnp.all(D / dp >= MIN_PUPIL_SAMPLES) & jnp.all(w1 <= lam1 / (D * dp))
            ok = ok & jnp.all(dd <= lam1 * L1 / (2 * D))
    return _checks.require(
        L, ok, f"{fn}: the grid under-samples the eye (pupil samples, residual defocus, object chirp or intensity "
        f"aliasing); call wavemoire.eye_sampling(...) for the numbers, or pass check=False"
    )


__all__ = ["EyeSampling", "eye_sampling", "check_eye_sampling", "MIN_PUPIL_SAMPLES"]
