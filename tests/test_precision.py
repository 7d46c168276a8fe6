"""float32 gradients of intensity objectives agree with float64 central differences (1e-3 relative).

For every kernel an optimiser leans on, at the distances where it applies (1 cm, 0.3 m, 2 m, 10 m), the gradient of
``L = Σ w |out|²`` (fixed random weights ``w``) with respect to distance, wavelength, focal length, pitch and vertex
positions is computed in float32 by reverse mode (``jax.grad``) and by forward mode (``jax.jvp``), and compared with
a fourth-order central difference of the same objective evaluated in float64. The reference is independent of
autodiff; float64 itself is not trusted either (its own gradients are compared in test_gradients.py).

Each set-up scales with the Fresnel length ``sqrt(λz)`` so that every distance is an equally well sampled
problem (the kernels' sampling checks pass without warnings); docs/precision.md explains the two causes of the
float32 errors these tests guard against (the plane-wave carrier, jnp.sinc's slope near 0).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, centred

import wavemoire as wm

TOL = 1e-3  # acceptance: float32 vs float64 finite differences, relative
LAM = 500e-9
DE = wm.DEFAULT_EYE_LENGTH


def weights(shape, seed=11):
    return np.random.default_rng(seed).uniform(0.2, 1.0, size=shape)


def beam(n, dx, w0, dtype, tilt=0.15):
    """A Gaussian beam with a little off-axis shift and tilt, so that no derivative vanishes by symmetry."""
    x = centred(n, dx)
    r2 = (x[None, :] - 0.4 * w0) ** 2 + (x[:, None] + 0.2 * w0) ** 2
    u = np.exp(-r2 / w0**2 + 2j * np.pi * tilt * x[None, :] / (n * dx) * 4)
    return u.astype(dtype)  # numpy: a constant the kernels can judge (its support) even inside jit


# --- cases: (params, loss(params, real dtype)) --------------------------------------------------------------------


def transfer_case(kernel, z):
    n = 64
    w0 = math.sqrt(LAM * z / math.pi)  # Rayleigh range z: the beam grows by sqrt(2)
    dx = 8 * w0 / n
    w = weights((n, n))

    def loss(p, rd):
        cd = jnp.complex64 if rd == jnp.float32 else jnp.complex128
        u = beam(n, dx, w0, cd)
        out = kernel(u, p["dx"], p["wavelength"], p["z"])
        return jnp.sum(jnp.asarray(w, rd) * jnp.abs(out) ** 2)

    return {"z": z, "wavelength": LAM, "dx": dx}, loss


def sft_case(z, lam=LAM, zoom=False, carrier=False):
    n = 64
    dx = math.sqrt(lam * z / n)  # the whole window at the chirp's Nyquist limit; output pitch = dx
    w0 = n * dx / 10
    shape = (40, 40) if zoom else (n, n)
    w = weights(shape)

    def loss(p, rd):
        cd = jnp.complex64 if rd == jnp.float32 else jnp.complex128
        u = beam(n, dx, w0, cd)
        if zoom:
            out = wm.fresnel_zoom(u, p["dx"], p["wavelength"], p["z"], dx_out=jnp.asarray(0.6 * dx, rd),
                                  shape_out=shape, carrier=carrier)
        else:
            out = wm.fresnel(u, p["dx"], p["wavelength"], p["z"], carrier=carrier)[0]
        return jnp.sum(jnp.asarray(w, rd) * jnp.abs(out) ** 2)

    return {"z": z, "wavelength": lam, "dx": dx}, loss


def eye_case(L, inverse=False, kernel=None):
    """``kernel`` replaces cdfr / icdfr (same signature), e.g. to record the output field."""
    n, pupil = 128, 3e-3
    dx = 24 * LAM * L / (pupil * n)  # 24 samples across the pupil
    f = float(wm.eye_focal_length(1.15 * L, DE))  # focused a little behind the object
    d = dx * DE / L if inverse else dx  # icdfr starts from a retinal spot on the retina grid
    w = weights((n, n))
    kernel = kernel or (wm.icdfr if inverse else wm.cdfr)

    def loss(p, rd):
        cd = jnp.complex64 if rd == jnp.float32 else jnp.complex128
        out = kernel(beam(n, d, 6 * d, cd), p["dx"], p["wavelength"], p["distance"], jnp.asarray(DE, rd),
                     p["focal_length"], jnp.asarray(pupil, rd))[0]
        return jnp.sum(jnp.asarray(w, rd) * jnp.abs(out) ** 2)

    return {"distance": L, "wavelength": LAM, "focal_length": f, "dx": d}, loss


def tilted_facet(size, depth, theta=0.6):
    """A generic triangle of ``size`` (m), tilted by ``theta`` about x, its centroid at z = -depth."""
    base = np.array([[-0.5, -0.4, 0.0], [0.6, -0.3, 0.0], [0.1, 0.5, 0.0]]) * size
    rot = np.array([[1, 0, 0], [0, np.cos(theta), -np.sin(theta)], [0, np.sin(theta), np.cos(theta)]])
    return base @ rot.T + np.array([0.0, 0.0, -depth])


def facet_case(depth, theta=0.6):
    size = 20e-6
    f = centred(16, 0.45 / (LAM * 8))  # |f| up to 0.45/λ: steep directions included
    FX, FY = np.meshgrid(f, f)
    w = weights(FX.shape)

    def loss(p, rd):
        h = wm.facet_spectrum(p["vertices"], jnp.asarray(FX, rd), jnp.asarray(FY, rd), p["wavelength"])
        return jnp.sum(jnp.asarray(w, rd) * jnp.abs(h / size**2) ** 2)

    return {"vertices": tilted_facet(size, depth, theta), "wavelength": LAM}, loss


def triangle_case(kind):
    w = weights((24,))
    if kind == "generic":
        v = np.array([[0.0, 0.0], [10e-6, 1e-6], [3e-6, 7e-6]])
        fx = np.linspace(-3e5, 3e5, 24)
        fy = 0.7 * fx[::-1] + 1e4
    elif kind == "singular-line":  # 1e-12 (relative) off the line perpendicular to the edge (0,0)-(10,0) µm
        v = np.array([[0.0, 0.0], [10e-6, 0.0], [3e-6, 7e-6]])
        fy = np.linspace(1e4, 3e5, 24)
        fx = 1e-12 * fy
    else:  # a 1e6:1 sliver, frequencies along its short axis
        v = np.array([[0.0, 0.0], [1e-3, 0.0], [0.5e-3, 1e-9]])
        fy = np.linspace(1e3, 4e8, 24)
        fx = np.full(24, 2.3e3)

    def loss(p, rd):
        g = wm.triangle_spectrum(p["vertices"], jnp.asarray(fx, rd), jnp.asarray(fy, rd))
        e1, e2 = v[1] - v[0], v[2] - v[0]
        scale = abs(e1[0] * e2[1] - e1[1] * e2[0]) / 2  # the area: |G| <= area
        return jnp.sum(jnp.asarray(w, rd) * jnp.abs(g / scale) ** 2)

    return {"vertices": v}, loss


def mesh_case(z):
    a = 4 * math.sqrt(LAM * z)  # Fresnel number a²/(λz) = 16
    mesh = wm.cylindrical_cap(a, a, 3 * a, 2, 2)
    faces = wm.face_arrays(mesh)[0]
    n = 64
    dx = 4 * a / n
    w = weights((n, n))

    def loss(p, rd):
        out = wm.mesh_field(p["vertices"], (n, n), p["dx"], p["wavelength"], p["z"])
        return jnp.sum(jnp.asarray(w, rd) * jnp.abs(out / (a * a / (LAM * z))) ** 2)

    return {"vertices": faces, "wavelength": LAM, "z": z, "dx": dx}, loss


CASES = {}
for z in (0.01, 0.3, 2.0, 10.0):
    CASES[f"asm-{z}m"] = transfer_case(wm.asm, z)
    CASES[f"fresnel_transfer-{z}m"] = transfer_case(wm.fresnel_transfer, z)
    CASES[f"fresnel-{z}m"] = sft_case(z)
    CASES[f"fresnel_zoom-{z}m"] = sft_case(z, zoom=True)
    CASES[f"mesh_field-{z}m"] = mesh_case(z)
for L in (0.3, 2.0, 10.0):  # the eye: 1 cm is inside any eye's near point
    CASES[f"cdfr-{L}m"] = eye_case(L)
    CASES[f"icdfr-{L}m"] = eye_case(L, inverse=True)
CASES["fresnel-2.0m-1nm"] = sft_case(2.0, lam=1e-9)
# A facet's spectrum has no distance of its own (mesh_field propagates it); its vertices must be representable:
# float32 resolves positions to 1.2e-7 of their size, 1 µm at 10 m, so facets sit near the origin (1 cm below it).
CASES["facet_spectrum-depth-0.01m"] = facet_case(0.01)
CASES["facet_spectrum-grazing"] = facet_case(0.0, theta=1.45)  # 83° tilt: light leaves it almost in its plane
for kind in ("generic", "singular-line", "sliver"):
    CASES[f"triangle_spectrum-{kind}"] = triangle_case(kind)

# The default run covers every kernel at its nearest and farthest distance; the rest are marked slow.
DEFAULT = {"asm-0.01m", "asm-10.0m", "fresnel_transfer-0.01m", "fresnel_transfer-10.0m", "fresnel-0.01m",
           "fresnel-10.0m", "fresnel_zoom-0.3m", "fresnel_zoom-10.0m", "facet_spectrum-depth-0.01m",
           "facet_spectrum-grazing", "mesh_field-0.01m", "mesh_field-10.0m", "cdfr-0.3m", "cdfr-10.0m",
           "icdfr-0.3m", "icdfr-10.0m", "fresnel-2.0m-1nm", "triangle_spectrum-generic",
           "triangle_spectrum-singular-line", "triangle_spectrum-sliver"}
PARAMS = [pytest.param(k, marks=() if k in DEFAULT else pytest.mark.slow) for k in CASES]


def directions(params, seed=3):
    """A tangent per parameter: 1 for scalars; for vertex arrays a fixed random direction scaled, axis by axis, to
    the vertices' extent along that axis (so a sliver's short axis is probed on its own scale)."""
    rng = np.random.default_rng(seed)

    def tangent(v):
        v = np.asarray(v)
        extent = np.ptp(v.reshape(-1, v.shape[-1]), axis=0)
        return rng.normal(size=v.shape) * np.where(extent > 0, extent, np.max(extent)) * 1e-3

    return {k: (1.0 if np.ndim(v) == 0 else tangent(v)) for k, v in params.items()}


def as_dtype(params, rd):
    return {k: jnp.asarray(v, rd) for k, v in params.items()}


def float32_gradients(params, loss):
    """Directional derivatives of the float32 loss along each parameter's direction: (reverse, forward)."""
    p32 = as_dtype(params, jnp.float32)
    dirs = directions(params)
    grad = jax.jit(jax.grad(lambda p: loss(p, jnp.float32)))(p32)
    reverse = {k: float(jnp.sum(grad[k] * jnp.asarray(dirs[k], jnp.float32))) for k in params}
    jvp = jax.jit(lambda p, t: jax.jvp(lambda q: loss(q, jnp.float32), (p,), (t,))[1])
    forward = {}
    for k in params:
        tangent = {j: jnp.zeros_like(v) for j, v in p32.items()}
        tangent[k] = jnp.asarray(dirs[k], jnp.float32) * jnp.ones_like(p32[k])
        forward[k] = float(jvp(p32, tangent))
    return reverse, forward


def float64_differences(params, loss, rel=1e-4):
    """Fourth-order central differences of the float64 loss along each parameter's direction."""
    f64 = jax.jit(lambda p: loss(p, jnp.float64))
    base = as_dtype(params, jnp.float64)
    dirs = directions(params)
    out = {}
    for k, v in params.items():
        step = rel * (abs(v) if np.ndim(v) == 0 else 1.0)
        d = jnp.asarray(dirs[k], jnp.float64)

        def along(e, k=k, d=d):
            p = dict(base)
            p[k] = base[k] + e * d
            return float(f64(p))

        out[k] = central_difference(along, 0.0, step)
    return out


@pytest.mark.parametrize("name", PARAMS)
def test_float32_gradients_match_float64_differences(name):
    params, loss = CASES[name]
    reverse, forward = float32_gradients(params, loss)
    fd = float64_differences(params, loss)
    for k in params:
        assert np.isfinite(reverse[k]) and np.isfinite(forward[k]), (k, reverse[k], forward[k])
        scale = abs(fd[k])
        assert abs(reverse[k] - fd[k]) <= TOL * scale, (name, k, "reverse", reverse[k], fd[k])
        assert abs(forward[k] - fd[k]) <= TOL * scale, (name, k, "forward", forward[k], fd[k])


def test_the_carrier_is_what_broke_float32_gradients():
    # With carrier=True the same float32 gradient is dominated by rounding of the 2π/λ phase slope (the reason the
    # kernels leave it out); without it, it matches. Both objectives are the same intensity in exact arithmetic.
    params, _ = CASES["asm-0.01m"]
    n = 64
    z, dx = params["z"], params["dx"]
    w0 = math.sqrt(LAM * z / math.pi)
    w = jnp.asarray(weights((n, n)), jnp.float32)
    u = beam(n, dx, w0, jnp.complex64)

    def loss(z, carrier):
        return jnp.sum(w * jnp.abs(wm.asm(u, dx, LAM, z, carrier=carrier)) ** 2)

    g_without = float(jax.grad(loss)(jnp.float32(z), False))
    g_with = float(jax.grad(loss)(jnp.float32(z), True))
    u64 = beam(n, dx, w0, jnp.complex128)
    fd = central_difference(lambda s: float(jnp.sum(np.asarray(w, float) * jnp.abs(wm.asm(u64, dx, LAM, s)) ** 2)),
                            z, 1e-4 * z)
    assert abs(g_without - fd) <= TOL * abs(fd)
    assert abs(g_with - fd) > 10 * TOL * abs(fd)  # what the issue measured: the carrier's slope swamps the result
