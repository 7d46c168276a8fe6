"""Small independent helpers for the tests: relative errors and finite differences (plain numpy)."""

from __future__ import annotations

import numpy as np


def rel_l2(a, b) -> float:
    """Relative L2 error ``|a - b| / |b|`` (``b`` is the reference)."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.linalg.norm((a - b).ravel()) / np.linalg.norm(b.ravel()))


def remove_global_phase(a, b):
    """``a`` times the unit phase that best aligns it with ``b`` (least squares)."""
    a, b = np.asarray(a), np.asarray(b)
    c = np.vdot(a.ravel(), b.ravel())
    return a * (c / abs(c))


def central_difference(f, x: float, h: float) -> float:
    """Fourth-order central difference of a scalar function of one float (step ``h``, float64)."""
    x = float(x)
    return float((-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h))


def fd_step(x: float, rel: float = 1e-4) -> float:
    """Step for a float64 central difference: relative to ``|x|``, exactly representable offset."""
    h = rel * max(abs(float(x)), 1e-300)
    return float((x + h) - x)


def centred(n: int, d: float) -> np.ndarray:
    """Centred sample positions ``(j - n//2) d`` (docs/conventions.md), independent of the library."""
    return (np.arange(n) - n // 2) * d


def fit_components(image, dx: float, frequencies):
    """The complex amplitudes, relative to the mean, of a real retinal image at front-plane ``frequencies``
    ``(M, 2)`` (cycles/m, ``(fx, fy)``): a Hann-weighted least-squares fit of DC and ``exp(±2πi f·x)`` for every
    frequency at once, so that components closer than the window's resolution are told apart (a windowed projection
    mixes them). The retina is inverted: its sample ``(i, j)`` sees the front-plane point ``-((i - ny//2) dx,
    (j - nx//2) dx)``. Returns ``(amplitudes (M,), condition number of the normal equations)``."""
    image = np.asarray(image, float)
    f = np.asarray(frequencies, float)
    ny, nx = image.shape
    y, x = -centred(ny, dx), -centred(nx, dx)
    wy = np.sin(np.pi * (np.arange(ny) + 0.5) / ny) ** 2
    wx = np.sin(np.pi * (np.arange(nx) + 0.5) / nx) ** 2
    s = np.concatenate([np.zeros((1, 2)), f, -f])
    ey, ex = np.exp(2j * np.pi * np.outer(y, s[:, 1])), np.exp(2j * np.pi * np.outer(x, s[:, 0]))
    gram = (ey.conj().T @ (wy[:, None] * ey)) * (ex.conj().T @ (wx[:, None] * ex))  # separable window and waves
    rhs = np.sum(((ey.conj() * wy[:, None]).T @ image) * (ex.conj() * wx[:, None]).T, axis=1)
    b = np.linalg.solve(gram, rhs)
    return b[1:1 + len(f)] / b[0].real, float(np.linalg.cond(gram))


def fresnel_rect_1d(x, a: float, wavelength: float, z: float):
    """Fresnel diffraction of a slit ``|x'| <= a/2`` (unit amplitude), without ``exp(ikz)``, per axis.

    ``U(x) = (1/sqrt(2i)) [C(ξ2) - C(ξ1) + i (S(ξ2) - S(ξ1))]``, ``ξ = sqrt(2/(λz)) (±a/2 - x)``: the 2D square
    aperture's field is ``exp(ikz)`` times the product of two of these.
    """
    from scipy.special import fresnel

    s = np.sqrt(2 / (wavelength * z))
    s2, c2 = fresnel(s * (a / 2 - np.asarray(x)))
    s1, c1 = fresnel(s * (-a / 2 - np.asarray(x)))
    return ((c2 - c1) + 1j * (s2 - s1)) / np.sqrt(2j)


def plane_phase(z: float, wavelength: float):
    """``exp(i 2π z / λ)`` in float64 numpy."""
    return np.exp(2j * np.pi * np.fmod(z / wavelength, 1.0))


def triangle_spectrum_mp(vertices, fx, fy):
    """``∫_T exp(-i2π f·r) d²r`` of a 2D triangle in mpmath at the working precision (``mpmath.workdps``),
    independent of the library: the affine map of the triangle (0,0), (1,0), (1,1),
    ``G(f) = |det A| exp(-i2π f·P0) F(Aᵀf)`` with ``A = [P1 - P0, P2 - P1]``,
    ``F(p, q) = (E(p) - E(p + q)) / (i2π q)`` and ``E(g) = ∫_0^1 exp(-i2π g x) dx``: exact on the singular lines
    (``q = 0``, ``g = 0``) and without cancellation near them. ``vertices`` (3, 2) and ``fx``, ``fy``: floats or
    mpf (an mpf perturbation of a vertex is kept)."""
    import mpmath

    def mp(x):
        return x if isinstance(x, mpmath.mpf) else mpmath.mpf(float(x))

    def e(g):  # int_0^1 exp(-i2pi g x) dx
        if g == 0:
            return mpmath.mpf(1)
        c = -2j * mpmath.pi * g
        return mpmath.expm1(c) / c

    def xexp(c):  # int_0^1 x exp(c x) dx: a series for small |c|, the closed form otherwise
        if abs(c) >= 0.5:
            return mpmath.exp(c) / c - mpmath.expm1(c) / c**2
        total, term, n = mpmath.mpf(0), mpmath.mpf(1), 0
        eps = mpmath.mpf(10) ** (-mpmath.mp.dps - 5)
        while abs(term / (n + 2)) >= eps:
            total += term / (n + 2)
            n += 1
            term = term * c / n
        return total

    (x0, y0), (x1, y1), (x2, y2) = ((mp(x), mp(y)) for x, y in vertices)
    fx, fy = mp(fx), mp(fy)
    ax, ay, bx, by = x1 - x0, y1 - y0, x2 - x1, y2 - y1
    p, q = ax * fx + ay * fy, bx * fx + by * fy
    f_ref = xexp(-2j * mpmath.pi * p) if q == 0 else (e(p) - e(p + q)) / (2j * mpmath.pi * q)
    return abs(ax * by - bx * ay) * mpmath.exp(-2j * mpmath.pi * (fx * x0 + fy * y0)) * f_ref


def triangle_quadrature(m: int):
    """Barycentric points ``(K, 3)`` and weights ``(K,)`` (summing to 1) of a composite degree-4 six-point rule on
    the ``m²`` congruent sub-triangles of a triangle (plain numpy; weights times the area integrate)."""
    a = np.array([0.445948490915965, 0.091576213509771])
    wts = np.array([0.223381589678011, 0.109951743655322])
    local, w = [], []
    for ai, wi in zip(a, wts):
        for perm in ((1 - 2 * ai, ai, ai), (ai, 1 - 2 * ai, ai), (ai, ai, 1 - 2 * ai)):
            local.append(perm)
            w.append(wi)
    local, w = np.array(local), np.array(w)
    pts, weights = [], []
    for i in range(m):
        for j in range(m - i):
            tris = [((i, j), (i + 1, j), (i, j + 1))]
            if i + j + 1 < m:
                tris.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))
            for tri in tris:
                # Barycentric coordinates of the sub-triangle's corners: (1 - x - y, x, y) with x = i/m, y = j/m.
                corners = np.array([[1 - (p + q) / m, p / m, q / m] for p, q in tri])
                pts.append(local @ corners)
                weights.append(w / m**2)
    return np.concatenate(pts), np.concatenate(weights)


def refused(match: str, typed: str | None = None):
    """``pytest.raises`` for bad input: a ``ValueError`` matching ``match``. When the input also violates the
    annotation of parameter ``typed`` and the suite runs under jaxtyping's runtime checker, the checker's
    ``TypeCheckError`` comes first and is accepted instead (test_bad_input.py checks the ValueError unchecked)."""
    import os

    import pytest

    if typed is not None and os.environ.get("WAVEMOIRE_TYPECHECKED") == "1":
        from jaxtyping import TypeCheckError

        return pytest.raises((ValueError, TypeCheckError), match=rf"{match}|parameter '{typed}'")
    return pytest.raises(ValueError, match=match)


def free_port() -> int:
    """A free TCP port on the loopback interface (for a jax.distributed coordinator)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_processes(argvs, *, cwd, env_extra=None, timeout: float = 300.0) -> list[str]:
    """Start one Python process per argument list (``sys.executable`` + argv) at once, on the CPU and without the
    suite's compilation cache (processes compiling at once must not write one cache folder), wait for all, and
    assert that each exited 0; their logs."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, JAX_PLATFORMS="cpu", **(env_extra or {}))
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    procs = [subprocess.Popen([sys.executable, *map(str, argv)], env=env, cwd=cwd, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for argv in argvs]
    try:
        logs = [p.communicate(timeout=timeout)[0] for p in procs]
    finally:
        for p in procs:
            p.kill()
    for p, log in zip(procs, logs):
        assert p.returncode == 0, log[-3000:]
    return logs
