"""Sampling diagnostics of the cascaded Fresnel transform (docs/eye.md), as a report and as a check.

With an object grid of N samples at pitch dx, a distance L, an eye length d and pupil diameter D:

* pupil-plane pitch ``dx2 = λL/(N dx)``; samples across the pupil ``D/dx2 = D N dx/(λL)``. Below
  ``MIN_PUPIL_SAMPLES`` (16) the pupil edge is coarse (a :class:`~wavemoire.SamplingWarning`); below
  ``HARD_PUPIL_SAMPLES`` (4) the Airy core spans a quarter of the retina window and wraps around (refused);
* the residual defocus chirp ``exp(iπW|x2|²/λ)`` is sampled at the pupil edge while ``|W| <= λ/(D dx2)``
  (without a pupil, at the window edge: ``|W| <= λ/(N dx2²)``); beyond, it aliases (refused);
* the object-side SFT chirp ``exp(iπ|x1|²/(λL))`` is sampled over the object's support while
  ``2 x_max dx <= λL`` (``x_max`` the farthest sample above 1e-4 of the peak; ``N dx/2`` for the whole window,
  i.e. ``N dx² <= λL``); beyond, it aliases (refused);
* the intensity is alias-free while ``dx <= λL/(2D)`` (the pupil passes object frequencies up to ``D/(2λL)``, the
  intensity up to twice that); beyond, intensity harmonics fold back (a warning: the field itself is right).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .. import _checks, _sampling
from .._grid import lift
from .._numerics import real_dtype
from .._types import Param, PitchLike, Real, ArrayLike, Shape2
from .focus import residual_defocus

MIN_PUPIL_SAMPLES = 16
HARD_PUPIL_SAMPLES = 4
PSF_REACH = 0.75
"""With a soft pupil edge ``s`` (m), the eye's point spread is negligible past ``PSF_REACH λL/s`` from its centre: a
window's image differs from the infinite panel's by about ``exp(-21 x)`` (relative L2) at a margin of ``x λL/s``
(``benchmarks/results/layers.md``, part 3), 1e-7 at this reach."""


def psf_reach(wavelength: float, distance: float, pupil_diameter: float | None, pupil_edge: float,
              defocus: float = 0.0) -> float | None:
    """Object-side radius (m) past which the eye's coherent point spread is negligible (host-side floats):
    ``PSF_REACH λL/s`` for the soft edge ``s = pupil_edge``, plus the geometric blur ``(D/2) L |W|`` of a residual
    defocus ``W`` (dioptres). ``None`` where it does not fall off: a sharp pupil (``pupil_edge = 0``) spreads as
    ``r^-3/2`` in amplitude; without a pupil the eye passes the whole grid."""
    if pupil_diameter is None or pupil_edge == 0:
        return None
    return PSF_REACH * wavelength * distance / pupil_edge + pupil_diameter / 2 * distance * abs(defocus)


@dataclass(frozen=True)
class EyeSampling:
    """What a CdFr grid can carry (SI units; dioptres for W), worst case over axes and batch.

    ``problems`` make a result wrong (the kernels refuse them); ``warnings`` only make it coarse.
    """

    pupil_samples: float | None  # samples across the pupil (None without a pupil)
    defocus: float  # |W| of the problem, dioptres
    defocus_limit: float  # largest |W| the pupil-plane grid carries, dioptres
    object_chirp_ratio: float  # 2 x_max dx / (λ L): must be <= 1
    alias_free_dx: float | None  # largest object pitch with alias-free intensity, m (None without a pupil)
    dx: float  # the object pitch (largest axis), m
    problems: tuple[str, ...] = field(default=())
    warnings: tuple[str, ...] = field(default=())

    @property
    def ok(self) -> bool:
        """True when nothing would be wrong (warnings allowed)."""
        return not self.problems

    def __str__(self) -> str:
        samples = "none (no pupil)" if self.pupil_samples is None else f"{self.pupil_samples:.1f}"
        alias = "none (no pupil)" if self.alias_free_dx is None else f"{self.alias_free_dx:.4g} m"
        lines = [
            f"pupil samples       {samples} (want >= {MIN_PUPIL_SAMPLES}, need >= {HARD_PUPIL_SAMPLES})",
            f"defocus |W|         {self.defocus:.4g} D (grid carries <= {self.defocus_limit:.4g} D)",
            f"object chirp        2 x_max dx/(λL) = {self.object_chirp_ratio:.3g} (must be <= 1)",
            f"alias-free pitch    {alias} (dx {self.dx:.4g} m)",
        ]
        return "\n".join(lines + [f"PROBLEM: {p}" for p in self.problems] + [f"WARNING: {w}" for w in self.warnings])


def _figures(n, d, lam, L, pd, ext):
    """The eye's sampling figures, one formula for concrete (numpy) and traced (jax.numpy) values: the object
    chirp's ratio ``2 x_max dx/(λL)`` (must be <= 1), the largest residual defocus the pupil-plane grid (pitch
    ``λL/(N dx)``) carries (dioptres) and the samples across the pupil (``None`` without one). Arguments broadcast:
    ``n``, ``d``, ``ext`` over the two axes, the rest over the batch."""
    dp = lam * L / (n * d)
    chirp = 2 * ext * d / (lam * L)
    if pd is None:
        return chirp, lam / (n * dp**2), None
    return chirp, lam / (pd * dp), pd / dp


def _report(shape, d, lam, L, w, pd, extent=None, object_chirp="input") -> EyeSampling:
    """Host-side report from concrete numpy values; ``d`` is (..., 2), the rest broadcast over the batch.

    ``extent`` is the object's support half-widths (m), default the window's. ``object_chirp`` says where the
    object-side chirp is formed: "input" (CdFr: an aliased chirp is wrong), "output" (ICdFr: a warning, since output
    samples of a chirp are right and the field is only under-sampled as a function) or "none" (the eye's frame).
    """
    n = np.asarray(shape, float)
    d = np.asarray(d, float).reshape(-1, 2)
    lam, L, w = (np.asarray(a, float).reshape(-1, 1) for a in (lam, L, w))
    ext = np.floor(n / 2) * d if extent is None else np.asarray(extent, float).reshape(-1, 2)
    D = None if pd is None else np.asarray(pd, float).reshape(-1, 1)
    chirp, carried, across = _figures(n, d, lam, L, D, ext)  # (batch, 2) each
    problems, warnings = [], []
    ratio = float(np.max(chirp))
    if ratio > 1 and object_chirp != "none":
        dmax = float(np.min(lam * L / (2 * ext)))
        (warnings if object_chirp == "output" else problems).append(
            f"the object-side chirp is under-sampled: 2 x_max dx/(λL) = {ratio:.3g} > 1; use a pitch <= "
            f"{dmax:.4g} m (or a smaller object), or check=False if the object's own phase cancels the chirp"
        )
    wabs = float(np.max(np.abs(w)))
    limit = float(np.min(carried))
    if pd is None:
        samples = alias = None
        if wabs > limit:
            nmin = int(np.max(np.ceil(np.abs(w) * lam * L**2 / d**2)))
            problems.append(
                f"residual defocus |W| = {wabs:.4g} D exceeds the {limit:.4g} D the lens-plane window carries; "
                f"use N >= {nmin} samples per axis"
            )
    else:
        samples = float(np.min(across))
        alias = float(np.min(lam * L / (2 * D)))
        for need, bucket, why in ((HARD_PUPIL_SAMPLES, problems, "the Airy core would wrap around the window"),
                                  (MIN_PUPIL_SAMPLES, warnings, "the pupil edge is coarse")):
            if samples < need:
                nmin = int(np.max(np.ceil(need * lam * L / (D * d))))
                bucket.append(
                    f"the pupil is under-sampled: {samples:.1f} samples across it, "
                    f"{'need' if bucket is problems else 'want'} >= {need} ({why}); use N >= {nmin} samples per "
                    f"axis (a wider object window N dx)"
                )
                break
        if wabs > limit:
            nmin = int(np.max(np.ceil(np.abs(w) * D * L / d)))
            problems.append(
                f"residual defocus |W| = {wabs:.4g} D exceeds the {limit:.4g} D the pupil-plane grid carries; "
                f"use N >= {nmin} samples per axis"
            )
        if float(np.max(d)) > alias:
            warnings.append(
                f"the object pitch {float(np.max(d)):.4g} m aliases the intensity the pupil passes (harmonics "
                f"fold back on the retina grid); use a pitch <= {alias:.4g} m"
            )
    return EyeSampling(samples, wabs, limit, ratio, alias, float(np.max(d)), tuple(problems), tuple(warnings))


def eye_sampling(
    shape: Shape2,
    dx: PitchLike,
    wavelength: Param,
    distance: Param,
    eye_length: Param,
    focal_length: Param,
    pupil_diameter: Param | None = None,
    defocus: Param = 0.0,
    *,
    extent: Real[ArrayLike, "2"] | None = None,
) -> EyeSampling:
    """Sampling report of a CdFr problem (host-side; all values concrete, SI units).

    Args:
        shape: object grid ``(ny, nx)``.
        dx: object pitch in metres, scalar or ``(dy, dx)``.
        wavelength, distance, eye_length, focal_length: metres, > 0 (scalars or arrays, worst case reported).
        pupil_diameter: metres (> 0), or ``None``.
        defocus: extra dioptres added to ``W = 1/L + 1/d - 1/f``.
        extent: half-widths ``(y, x)`` in metres of the object's support, if smaller than the window.

    Returns:
        :class:`EyeSampling`; ``.ok`` is False when a result would be wrong, ``.problems`` says how to fix it and
        ``.warnings`` what only makes it coarse.
    """
    fn = "eye_sampling"
    ny, nx = _checks.shape2(fn, shape)
    rd = real_dtype(dx, wavelength, distance, eye_length, focal_length)
    values = [_checks.concrete(_checks.pitch(fn, dx, rd))]
    for name, x in (("wavelength", wavelength), ("distance", distance), ("eye_length", eye_length),
                    ("focal_length", focal_length)):
        values.append(_checks.concrete(_checks.positive(fn, name, x, rd)))
    pd = None if pupil_diameter is None else _checks.concrete(_checks.positive(fn, "pupil_diameter",
                                                                                pupil_diameter, rd))
    dw = _checks.concrete(_checks.finite(fn, "defocus", defocus, rd, unit="dioptres"))
    ext = None if extent is None else _checks.concrete(_checks.pair(fn, "extent", extent, rd))
    if any(v is None for v in values + [dw]) or (pupil_diameter is not None and pd is None):
        raise ValueError(f"{fn}: every argument must be concrete (a host-side report); got a traced value")
    if ext is not None and np.any(ext < 0):
        raise ValueError(f"{fn}: extent must be >= 0 (m); got {ext.tolist()}")
    d, lam, L, de, f = values
    _checks.broadcast(fn, wavelength=lam.shape, distance=L.shape, eye_length=de.shape, focal_length=f.shape,
                      defocus=dw.shape, **({} if pd is None else {"pupil_diameter": pd.shape}))
    w = residual_defocus(L, de, f, dw)
    return _report((ny, nx), d, lam, L, w, pd, ext)


def check_eye_sampling(fn, u, d, lam, L, w, pd, *, object_chirp="input"):
    """Refuse a CdFr grid that would give a wrong result, warn about one that gives a coarse result.

    ``u`` is the kernel's input field (its support is judged when it is concrete and the chirp is on the input);
    ``d`` the object pitch, ``(2,)`` or batch-shaped ``(..., 2)``; the other parameters are ``(..., 1, 1)``.
    A ``ValueError`` (or ``SamplingWarning``) when the parameters are concrete, an ``error_if`` on ``L`` for the
    conditions that make a result wrong when they are traced. Returns ``L``.
    """
    ny, nx = u.shape[-2:]
    k, judged = _sampling.support_samples(u) if object_chirp == "input" else (None, False)
    values = [_checks.concrete(a) for a in (d, lam, L, w)]
    extent = k * values[0] if judged and values[0] is not None else None
    pdv = None if pd is None else _checks.concrete(pd)
    if all(v is not None for v in values) and (pd is None or pdv is not None):
        report = _report((ny, nx), *values, pdv, extent, object_chirp)
        if not report.ok:
            raise ValueError(f"{fn}: " + "; ".join(report.problems) + " (pass check=False to skip this check)")
        for message in report.warnings:
            _sampling.warn(f"{fn}: {message}", stacklevel=4)
        return L
    with jax.ensure_compile_time_eval():
        n = jnp.asarray([ny, nx], jnp.result_type(d))
        dd = d if d.ndim > 1 else lift(d, lam.ndim - 2)
        lam1, L1, w1 = lam[..., 0], L[..., 0], jnp.abs(w[..., 0])  # (..., 1)
        ext = (jnp.floor(n / 2) if k is None else jnp.asarray(k, dd.dtype)) * dd
        chirp, carried, across = _figures(n, dd, lam1, L1, None if pd is None else pd[..., 0], ext)
        ok = jnp.all(chirp <= 1) if object_chirp == "input" else jnp.asarray(True)
        ok = ok & jnp.all(w1 <= carried)
        if across is not None:
            ok = ok & jnp.all(across >= HARD_PUPIL_SAMPLES)
    return _checks.require(
        L, ok, f"{fn}: the grid under-samples the eye (pupil samples, residual defocus or object chirp); call "
        f"wavemoire.eye_sampling(...) for the numbers, or pass check=False"
    )


__all__ = ["psf_reach", "EyeSampling", "eye_sampling", "check_eye_sampling", "MIN_PUPIL_SAMPLES",
           "HARD_PUPIL_SAMPLES"]
