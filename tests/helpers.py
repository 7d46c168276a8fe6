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
