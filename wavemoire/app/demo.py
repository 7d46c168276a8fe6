"""The propagation demo behind `wavemoire demo` (the main job, `wavemoire render`, renders scenes: layers/job.py).

Three small computations, each checked against a closed form and timed:

* Fresnel diffraction of a square aperture at four distances (``asm``, vmapped over distance), energy check;
* focus of a thin lens behind a circular pupil (``thin_lens`` + ``asm``): the Airy pattern's first zero;
* the Talbot carpet of a cosine grating (periodic ``asm``, vmapped over 96 distances): self-image error.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .io import save_figure
from ..elements.aperture import circular_aperture, rect_aperture
from ..elements.lens import thin_lens
from ..propagation.transfer import asm


@dataclass
class DemoResult:
    """Numbers the demo measured (SI units) and the figure it drew."""

    checks: dict[str, tuple[float, float, str]] = field(default_factory=dict)  # name -> (value, reference, unit)
    timings: dict[str, float] = field(default_factory=dict)  # name -> seconds (jit compile included)
    figure: object = None

    def summary(self) -> str:
        lines = [f"wavemoire propagation demo (float32, {jax.default_backend()})"]
        lines.append(f"{'check':<44}{'value':>14}{'closed form':>14}{'rel. err':>11}")
        for name, (value, ref, unit) in self.checks.items():
            err = abs(value - ref) / abs(ref) if ref else abs(value)
            lines.append(f"{name + ' [' + unit + ']':<44}{value:>14.6g}{ref:>14.6g}{err:>11.2e}")
        lines.append("timings: " + ", ".join(f"{k} {v:.2f} s" for k, v in self.timings.items()))
        return "\n".join(lines)


def _airy(v: np.ndarray) -> np.ndarray:
    """[2 J1(v)/v]² with J1 from its integral (1/π)∫₀^π cos(τ - v sin τ) dτ (no scipy needed)."""
    tau = np.linspace(0, np.pi, 2001)
    j1 = np.trapezoid(np.cos(tau[None, :] - v[:, None] * np.sin(tau[None, :])), tau, axis=1) / np.pi
    out = np.ones_like(v)
    nz = v > 0
    out[nz] = (2 * j1[nz] / v[nz]) ** 2
    return out


def _timed(result: DemoResult, name: str, fn, *args):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    result.timings[name] = time.perf_counter() - t0
    return out


def run_demo(n: int = 512, wavelength: float = 532e-9) -> DemoResult:
    """Run the three computations on ``n x n`` grids and draw the figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = DemoResult()
    lam = jnp.float32(wavelength)

    # 1. Square aperture: Fresnel diffraction at four distances in one vmapped call.
    dx, a = 2.048e-3 / n, 0.5e-3  # a 2 mm window at every n (4 µm at the default 512): the aperture always fits
    u = rect_aperture((n, n), dx, a).astype(jnp.complex64)
    zs = jnp.asarray([0.02, 0.05, 0.1, 0.2], jnp.float32)
    fields = _timed(res, "square aperture x4", jax.jit(jax.vmap(lambda z: asm(u, dx, lam, z))), zs)
    e0 = float(jnp.sum(jnp.abs(u) ** 2))
    e1 = float(jnp.sum(jnp.abs(fields[0]) ** 2))
    res.checks["energy in window after 2 cm"] = (e1 * dx * dx, e0 * dx * dx, "m^2")

    # 2. Thin lens focus behind a 0.6 mm pupil: Airy first zero at (j_1,1 / π) λ f / D = 1.2197 λ f / D.
    diam, f = 0.6e-3, 30e-3
    dl = 2.5 * diam / n  # the window holds the pupil 2.5 times
    pupil = circular_aperture((n, n), dl, diam)
    # The lens chirp is only needed inside the pupil, where it is sampled for n >= 57 (local frequency D/(2λf) below
    # Nyquist n/(5D)); near the window edge, where it aliases for n < 141, the pupil is zero: check=False.
    lens = thin_lens((n, n), dl, lam, f, check=False)
    focus = _timed(res, "lens focus", jax.jit(lambda p: asm(p * lens, dl, lam, f)), pupil)
    row = np.asarray(focus)[n // 2, n // 2 :]
    prof = np.abs(row) ** 2 / np.abs(row[0]) ** 2
    # The field's real part (phase referred to the centre) changes sign at each zero: interpolate the crossing.
    amp = np.real(row * np.conj(row[0]))
    i0 = int(np.argmax(amp <= 0))
    zero = (i0 - 1 + amp[i0 - 1] / (amp[i0 - 1] - amp[i0])) * dl
    res.checks["Airy first zero"] = (zero, 3.8317059702075125 / np.pi * wavelength * f / diam, "m")

    # 3. Talbot carpet of a cosine grating (periodic window, 96 distances).
    period, ns = 32e-6, 32
    dg = period / ns
    xg = np.arange(8 * ns)
    grating = jnp.asarray(np.broadcast_to(1 + 0.6 * np.cos(2 * np.pi * xg / ns), (8, 8 * ns)), jnp.complex64)
    zt = wavelength / (1 - np.sqrt(1 - wavelength**2 / period**2))
    zc = jnp.linspace(0, zt, 96, dtype=jnp.float32)
    carpet = _timed(
        res, "Talbot carpet x96", jax.jit(jax.vmap(lambda z: asm(grating, dg, lam, z, periodic=True))), zc
    )
    i_t, i_0 = np.abs(np.asarray(carpet[-1, 0])) ** 2, np.abs(np.asarray(grating[0])) ** 2
    res.checks["Talbot self-image (rel. L2 of intensity)"] = (
        float(np.linalg.norm(i_t - i_0) / np.linalg.norm(i_0)),
        0.0,
        "1",
    )

    fig, axes = plt.subplots(2, 4, figsize=(16, 8), layout="constrained")
    ext = np.array([-n / 2, n / 2, -n / 2, n / 2]) * dx * 1e3
    for k in range(4):
        ax = axes[0, k]
        ax.imshow(np.abs(np.asarray(fields[k])) ** 2, extent=ext, cmap="inferno")
        ax.set_title(f"square {a * 1e3:.1f} mm, z = {float(zs[k]) * 100:.0f} cm")
        ax.set_xlabel("x [mm]")
    axes[0, 0].set_ylabel("y [mm]")
    r = np.arange(prof.size) * dl
    ax = axes[1, 0]
    ax.semilogy(r * 1e6, prof, ".", ms=3, label="thin lens + asm")
    ax.semilogy(r * 1e6, _airy(np.pi * diam * r / (wavelength * f)), lw=1, label=r"$[2J_1(v)/v]^2$")
    ax.set_xlim(0, 150)
    ax.set_ylim(1e-5, 1.2)
    ax.set_xlabel("r [µm]")
    ax.set_title("focus: Airy pattern")
    ax.legend()
    ax = axes[1, 1]
    h = min(64, n // 2)  # the central crop (the whole grid when it is smaller)
    ax.imshow(np.log10(np.abs(np.asarray(focus)) ** 2 + 1e-12)[n // 2 - h : n // 2 + h, n // 2 - h : n // 2 + h],
              cmap="magma", vmin=float(np.log10(np.max(np.abs(np.asarray(focus)) ** 2))) - 5)
    ax.set_title("focus, log intensity")
    ax.axis("off")
    ax = axes[1, 2]
    ax.imshow(np.abs(np.asarray(carpet[:, 0, : 2 * ns])) ** 2, aspect="auto", cmap="viridis",
              extent=[0, 2 * period * 1e6, float(zt) * 1e3, 0])
    ax.set_xlabel("x [µm]")
    ax.set_ylabel("z [mm]")
    ax.set_title("Talbot carpet (one Talbot length)")
    ax = axes[1, 3]
    ax.axis("off")
    text = [f"{k}:\n  {v:.5g} {u} (closed form {r:.5g})" for k, (v, r, u) in res.checks.items()]
    text += [f"{k}: {t:.2f} s" for k, t in res.timings.items()]
    ax.text(0, 1, "\n".join(text), family="monospace", fontsize=8, va="top")
    res.figure = fig
    return res


def write_demo(path, n: int = 512) -> DemoResult:
    """Run the demo and write its figure to ``path`` atomically."""
    import matplotlib.pyplot as plt

    res = run_demo(n)
    save_figure(res.figure, path, dpi=110)
    plt.close(res.figure)
    return res
