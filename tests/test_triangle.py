"""Triangle spectra against a 40-digit evaluation of the closed form (``helpers.triangle_spectrum_mp``), sinc
products, and finite differences."""

import jax
import jax.numpy as jnp
import mpmath
import numpy as np
import pytest

from helpers import central_difference, refused, triangle_spectrum_mp

import wavemoire as wm


def area2d(v):
    e1, e2 = v[1] - v[0], v[2] - v[0]
    return abs(e1[0] * e2[1] - e1[1] * e2[0]) / 2


def frequencies(vertices, rng, n_random=200):
    """Random frequencies plus points on and 1e-9 (relative) off each edge's singular line."""
    v = np.asarray(vertices)
    scale = 1 / np.sqrt(area2d(v))
    f = list(rng.normal(size=(n_random, 2)) * 3 * scale)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        e = v[j] - v[i]
        perp = np.array([-e[1], e[0]]) / np.linalg.norm(e)  # f·(P_j - P_i) = 0 along this direction
        along = e / np.linalg.norm(e)
        for s in (0.7, 2.3, -4.1):
            base = s * scale * perp
            f += [base, base + 1e-9 * scale * along, base - 1e-9 * scale * along]
    f += [np.zeros(2), np.array([1e-9, -2e-9]) * scale]
    return np.array(f)


TRIANGLES = [
    np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]),
    np.array([[1e-6, 2e-6], [41e-6, -3e-6], [12e-6, 35e-6]]),  # metre-scale values of a real facet
    np.array([[0.3, -0.2], [0.35, 0.9], [-1.2, 0.1]]),
]


@pytest.mark.parametrize("k", range(len(TRIANGLES)))
@pytest.mark.parametrize("dtype, tol", [(np.float64, 1e-9), (np.float32, 1e-4)])
def test_against_high_precision_closed_form(k, dtype, tol):
    v = TRIANGLES[k]
    f = frequencies(v, np.random.default_rng(k))
    area = area2d(v)
    got = np.asarray(wm.triangle_spectrum(jnp.asarray(v, dtype), jnp.asarray(f[:, 0], dtype), jnp.asarray(f[:, 1], dtype)))
    assert got.dtype == (np.complex128 if dtype == np.float64 else np.complex64)
    # float32 inputs are rounded: the reference uses the same rounded vertices and frequencies.
    with mpmath.workdps(40):
        ref = np.array([complex(triangle_spectrum_mp(v.astype(dtype), fx, fy)) for fx, fy in f.astype(dtype)])
    assert np.max(np.abs(got - ref)) / area <= tol
    assert abs(got[-2] - area) <= tol * area  # G(0) = area


def test_two_triangles_tile_a_rectangle():
    a, b, x0, y0 = 3e-6, 2e-6, 1e-6, -0.5e-6
    corners = np.array([[x0, y0], [x0 + a, y0], [x0 + a, y0 + b], [x0, y0 + b]])
    rng = np.random.default_rng(3)
    fx, fy = rng.normal(size=64) / a * 2, rng.normal(size=64) / b * 2
    fx[:4], fy[:4] = 0.0, [0.0, 1 / b, 1e-9 / b, 3 / b]  # include the singular axes
    t1 = wm.triangle_spectrum(jnp.asarray(corners[[0, 1, 2]]), fx, fy)
    t2 = wm.triangle_spectrum(jnp.asarray(corners[[0, 2, 3]]), fx, fy)
    rect = a * b * np.sinc(a * fx) * np.sinc(b * fy) * np.exp(-1j * np.pi * (fx * (2 * x0 + a) + fy * (2 * y0 + b)))
    assert np.max(np.abs(np.asarray(t1 + t2) - rect)) <= 1e-12 * a * b


def test_vertex_order_does_not_matter():
    v = TRIANGLES[2]
    f = frequencies(v, np.random.default_rng(9), n_random=20)
    base = wm.triangle_spectrum(jnp.asarray(v), f[:, 0], f[:, 1])
    for perm in ([1, 2, 0], [2, 1, 0], [0, 2, 1]):
        np.testing.assert_allclose(wm.triangle_spectrum(jnp.asarray(v[perm]), f[:, 0], f[:, 1]), base, atol=1e-12)


def test_gradients_finite_on_singular_lines_and_match_fd():
    v0 = TRIANGLES[0]
    f = frequencies(v0, np.random.default_rng(4), n_random=3)
    w = np.random.default_rng(5).normal(size=len(f))

    def loss(v):
        g = wm.triangle_spectrum(v, jnp.asarray(f[:, 0]), jnp.asarray(f[:, 1]))
        return jnp.sum(w * (jnp.real(g) + 0.7 * jnp.imag(g)))

    grad = np.asarray(jax.grad(loss)(jnp.asarray(v0)))
    assert np.all(np.isfinite(grad))
    for i in range(3):
        for j in range(2):
            e = np.zeros_like(v0)
            e[i, j] = 1.0
            fd = central_difference(lambda t: float(loss(jnp.asarray(v0 + t * e))), 0.0, 1e-6)
            assert abs(grad[i, j] - fd) <= 1e-6 * max(abs(fd), 1.0)
    # Exactly on a singular line and at f = 0 the gradient stays finite too.
    g0 = jax.grad(lambda v: jnp.real(wm.triangle_spectrum(v, 0.0, 0.0)))(jnp.asarray(v0))
    g1 = jax.grad(lambda v: jnp.abs(wm.triangle_spectrum(v, 0.0, 1.3)))(jnp.asarray(v0))
    assert np.all(np.isfinite(np.asarray(g0))) and np.all(np.isfinite(np.asarray(g1)))
    np.testing.assert_allclose(np.asarray(g0), [[-0.5, 0.0], [0.5, -0.5], [0.0, 0.5]], atol=1e-12)  # d(area)/dP


def test_forward_mode_on_a_singular_line_where_two_gaps_tie():
    """A rectangle's fan triangle at a frequency on its singular line, both computed from two parameters inside one
    jitted function: there two of the three phase gaps tie to the last bit. ``jacfwd`` (the tangents batched) equals
    ``jvp`` one direction at a time and the central difference. (Before the phases were computed once into buffers,
    XLA re-derived the choice of the largest gap in several fusions, rounding differently: the tangent then followed
    another choice than the value, 15 % off here, while ``jvp`` alone was right.)"""
    # The ITO cell's second fan triangle and its (3, 0) harmonic as the pattern forms them at px = 89 µm, angle 0.2
    # (fy is the rotation's rounding residue), to first order in (px, angle) about that point.
    x0 = np.array([89e-6, 0.2])

    @jax.jit
    def spectrum(x):
        dp = x[0] - x0[0]
        a = 34.5e-6 + dp / 2
        b = jnp.full_like(a, 25e-6)
        vertices = jnp.stack([jnp.stack([-a, -b]), jnp.stack([a, b]), jnp.stack([-a, b])])
        fx = 3.3707865168539334e4 - 3.7874005807347566e8 * dp + 1.3569500749521142e-13 * (x[1] - x0[1])
        fy = -2.0525529622862936e-12 + 1.6021422715247029e-08 * dp
        return wm.triangle_spectrum(vertices, fx, fy)

    x = jnp.asarray(x0)
    batched = np.asarray(jax.jacfwd(spectrum)(x))
    single = [complex(jax.jvp(spectrum, (x,), (jnp.eye(2)[i],))[1]) for i in range(2)]
    fd = sum(unit * central_difference(lambda p, part=part: part(spectrum(x.at[0].set(p))), x0[0], 1e-10)
             for unit, part in ((1, jnp.real), (1j, jnp.imag)))
    print(f"d G / d pitch: jacfwd {batched[0]:.6e}, jvp {single[0]:.6e}, FD {fd:.6e}")
    np.testing.assert_allclose(batched, single, rtol=1e-9, atol=1e-12 * abs(single[0]))
    assert abs(single[0] - fd) <= 1e-6 * abs(fd)


def test_bad_vertices():
    with refused(r"triangle_spectrum: vertices must have shape \(\.\.\., 3, 2\)", "vertices"):
        wm.triangle_spectrum(jnp.ones((4, 2)), 0.0, 0.0)
    with pytest.raises(ValueError, match=r"triangle_spectrum: vertices must be finite"):
        wm.triangle_spectrum(jnp.asarray([[0.0, 0.0], [1.0, jnp.nan], [0.0, 1.0]]), 0.0, 0.0)
