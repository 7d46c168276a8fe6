"""Gradients of the facet, texture, element and mesh kernels against finite differences (float64).

Each check takes a real loss that sees the output's intensity and its phase, a random direction ``d`` in one
argument (complex arguments get a complex direction) and compares three numbers: the reverse-mode directional
derivative ``Re Σ grad · d`` (JAX's gradient of a real loss in ``z = a + ib`` is ``∂L/∂a - i ∂L/∂b``), the
forward-mode ``jax.jvp`` along ``d``, and the fourth-order central difference of ``e -> L(x + e d)`` (float64).

Steps: each step moves the argument so little that the phases it drives change by ~1e-4 to 1e-2 rad. The
fourth-order truncation error is then ~(phase step)⁴ <~ 1e-8 relative and the rounding error
~1e-16 |L| / (h |L'|) <~ 1e-11, so the relative bar 1e-6 leaves a factor >= 100 over both; a loss quadratic in an
argument (amplitudes, coefficients, texture values) is differenced exactly.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, centred

import wavemoire as wm

LAM = 0.5e-6
TOL = 1e-6  # see the module docstring


def check_derivatives(loss, args, cases, tol=TOL):
    """Check ``loss(args)`` (``args`` a dict of arrays) along ``cases = {name: (direction, step)}``.

    One compiled loss, one compiled gradient and one compiled JVP serve all the cases. Returns
    ``{name: (reverse error, forward error)}`` (relative to the central difference) and asserts both <= ``tol``.
    """
    args = {k: jnp.asarray(v) for k, v in args.items()}
    value = jax.jit(loss)
    errors = {}
    grads = jax.jit(jax.grad(loss))(args)
    jvp = jax.jit(lambda p, t: jax.jvp(loss, (p,), (t,))[1])
    for name, (direction, h) in cases.items():
        x = args[name]
        d = jnp.broadcast_to(jnp.asarray(direction, x.dtype), x.shape)
        fd = central_difference(lambda e: float(value({**args, name: x + e * d})), 0.0, h)
        rev = float(jnp.real(jnp.sum(grads[name] * d)))
        fwd = float(jvp(args, {k: (d if k == name else jnp.zeros_like(v)) for k, v in args.items()}))
        assert np.isfinite(fd) and fd != 0.0, name
        errors[name] = (abs(rev - fd) / abs(fd), abs(fwd - fd) / abs(fd))
        assert errors[name][0] <= tol, (name, rev, fd, errors[name])
        assert errors[name][1] <= tol, (name, fwd, fd, errors[name])
    return errors


def spectrum_loss(shape, scale, seed=7):
    """``H -> Σ w |H/s|² + Re Σ conj(t) H/s`` with fixed random ``w >= 0``, complex ``t`` and a scale ``s``."""
    rng = np.random.default_rng(seed)
    w = jnp.asarray(rng.uniform(size=shape))
    t = jnp.asarray(rng.normal(size=shape) + 1j * rng.normal(size=shape))

    def loss(h):
        h = h / scale
        return jnp.sum(w * jnp.abs(h) ** 2) + jnp.real(jnp.sum(jnp.conj(t) * h))

    return loss


def frequency_grid(n, reach):
    """A (n, n) frequency grid over ±reach/λ (cycles/m)."""
    f = np.linspace(-reach, reach, n) / LAM
    return tuple(jnp.asarray(g) for g in np.meshgrid(f, f))


# --- (a) textured facet, analytic Fourier-series route ------------------------------------------------------------


def test_textured_facet_spectrum_gradients():
    th = np.deg2rad(30)
    uv = np.array([[-6e-6, -5e-6], [7e-6, -4e-6], [1e-6, 8e-6]])  # UV metres = the facet's in-plane coordinates
    vertices = np.stack([uv[:, 0], uv[:, 1] * np.cos(th), uv[:, 1] * np.sin(th) + 2e-6], axis=-1)
    coef = np.array([1.0, 0.25, 0.25, 0.1j, -0.1j])
    freq = np.array([[0.0, 0.0], [1 / 6e-6, 0.0], [-1 / 6e-6, 0.0], [0.0, 1 / 9e-6], [0.0, -1 / 9e-6]])
    fx, fy = frequency_grid(9, 0.6)
    out = spectrum_loss(fx.shape, 80e-12)  # the facet's area is 80 µm²: H / area is O(1)

    def loss(p):
        return out(wm.textured_facet_spectrum(p["vertices"], p["uv"], fx, fy, p["wavelength"], p["coefficients"],
                                              p["frequencies"], illumination=(0.1, 0.0, 1.0)))

    rng = np.random.default_rng(1)
    args = dict(vertices=vertices, uv=uv, coefficients=coef.astype(complex), frequencies=freq,
                wavelength=jnp.float64(LAM))
    # Vertices and UVs: 1 µm-scale directions, steps of 1 nm (λ/500). Frequencies: 1e4 cycles/m directions, steps
    # of 100 cycles/m (a phase of 2π·100·1e-5 = 6e-3 rad across the facet). Coefficients: the loss is quadratic in
    # them. Wavelength: a step of 1e-5 λ (the phase 2π |r| Δλ/λ² across the facet is ~1e-3 rad).
    check_derivatives(loss, args, {
        "vertices": (rng.normal(size=(3, 3)) * 1e-6, 1e-3),
        "uv": (rng.normal(size=(3, 2)) * 1e-6, 1e-3),
        "coefficients": (rng.normal(size=5) + 1j * rng.normal(size=5), 1e-2),
        "frequencies": (rng.normal(size=(5, 2)) * 1e4, 1e-2),
        "wavelength": (1.0, 1e-5 * LAM),
    })


# --- (b) textured facet, sampled texture through the NUFFT ---------------------------------------------------------

N_TEX, D_TEX, C_TEX = 64, 0.25e-6, (0.37e-6, -0.21e-6)  # texels, pitch (m), centre (v_c, u_c) of the texture
SUPERSAMPLE = 4  # the default


def subpoint_lattice():
    """Rasterisation sub-points of the texture grid (numpy): u_i = U0 + i δ, v_j = V0 + j δ, δ = pitch/supersample."""
    delta = D_TEX / SUPERSAMPLE
    start = -(N_TEX // 2) * D_TEX + (0.5 / SUPERSAMPLE - 0.5) * D_TEX
    return C_TEX[1] + start, C_TEX[0] + start, delta  # U0, V0, δ


def sampled_setup():
    """A smooth random complex texture, and a facet whose UV triangle keeps every sub-point away from its edges.

    The UV corners sit half a sub-point step off the lattice, at (20, 20), (120, 20), (20, 220) steps, so the edges
    are v = const, u = const and 2u + v = const, and every sub-point is at least δ/(2√5) = 14 nm from every edge
    line. The 3D facet is that triangle tilted by 30° about x (its UVs are its in-plane metres).
    """
    rng = np.random.default_rng(5)
    v, u = np.meshgrid(centred(N_TEX, D_TEX) + C_TEX[0], centred(N_TEX, D_TEX) + C_TEX[1], indexing="ij")
    tex = np.exp(2j * np.pi * (u / 6e-6 + 0.3 * np.sin(2 * np.pi * v / 9e-6))) * (1 + 0.2 * rng.normal(size=u.shape))
    u0, v0, delta = subpoint_lattice()
    steps = np.array([[20.5, 20.5], [120.5, 20.5], [20.5, 220.5]])
    uv = np.array([u0, v0]) + steps * delta
    th = np.deg2rad(30)
    local = uv - uv.mean(axis=0)
    vertices = np.stack([local[:, 0], local[:, 1] * np.cos(th), local[:, 1] * np.sin(th) + 2e-6], axis=-1)
    return tex, uv, vertices


def test_sampled_facet_spectrum_nufft_gradients():
    tex, uv, vertices = sampled_setup()
    fx, fy = frequency_grid(7, 0.6)
    out = spectrum_loss(fx.shape, 40e-12)  # the facet's area is 39 µm²

    def loss(p):
        # eps = 1e-13: the forward NUFFT and the NUFFTs of its derivative rules are each accurate to ~1e-13;
        # divided by the smallest relative loss change of a step below (~1e-4) that is 1e-9, under the bar.
        return out(wm.sampled_facet_spectrum(p["vertices"], p["uv"], fx, fy, p["wavelength"], p["texture"], D_TEX,
                                             C_TEX, method="nufft", eps=1e-13, supersample=SUPERSAMPLE))

    rng = np.random.default_rng(2)
    # UVs: the coverage χ is piecewise constant in them (no gradient flows through it, by design), so the
    # difference must move no rasterisation sub-point across an edge; then both sides see the geometry alone.
    # side(a, b, p) = (b - a) x (p - a) changes under vertex moves of at most δ by at most 2δ(|p - a| + |b - a|):
    # check in numpy that the stencil's largest move keeps that under a quarter of every sub-point's |side|.
    duv, h_uv = rng.normal(size=(3, 2)) * 1e-6, 2e-5  # vertex moves up to 2h|duv| ~ 1e-10 m, against 14 nm
    u0, v0, delta = subpoint_lattice()
    lattice = np.arange(N_TEX * SUPERSAMPLE) * delta
    p = np.stack(np.meshgrid(u0 + lattice, v0 + lattice), axis=-1).reshape(-1, 2)  # (u, v)
    move = 2 * h_uv * np.max(np.linalg.norm(duv, axis=-1))
    for i in range(3):
        a, b = uv[i], uv[(i + 1) % 3]
        side = (b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0])
        bound = 2 * move * (np.linalg.norm(p - a, axis=-1) + np.linalg.norm(b - a))
        assert np.all(np.abs(side) >= 4 * bound)
    args = dict(vertices=vertices, uv=uv, texture=tex, wavelength=jnp.float64(LAM))
    check_derivatives(loss, args, {
        # Texture values: the spectrum is linear in them (the loss quadratic), so any step is exact.
        "texture": (rng.normal(size=tex.shape) + 1j * rng.normal(size=tex.shape), 1e-2),
        # Wavelength: it moves the NUFFT's points (f_uv = Aᵀ q), not the rasterisation.
        "wavelength": (1.0, 1e-5 * LAM),
        # 3D vertices: rasterisation is done in UV, so they enter only the geometry (A, n̂, q·r_c), smoothly.
        "vertices": (rng.normal(size=(3, 3)) * 1e-6, 1e-3),
        "uv": (duv, h_uv),
    })


# --- (c) elements --------------------------------------------------------------------------------------------------


def real_loss(shape, seed=11):
    """``t -> Σ w t² + Σ c t`` (real transmittances) with fixed random ``w >= 0`` and ``c``."""
    rng = np.random.default_rng(seed)
    w, c = jnp.asarray(rng.uniform(size=shape)), jnp.asarray(rng.normal(size=shape))
    return lambda t: jnp.sum(w * t**2) + jnp.sum(c * t)


def test_circular_aperture_gradients():
    n, dx = 64, 1e-6
    out = real_loss((n, n))
    rng = np.random.default_rng(3)
    # The edge coverage is piecewise quadratic in the signed distance (C¹): a 4th-order difference with a pixel's
    # piece boundary inside its ±2h stencil errs by ~h/dx of that pixel's derivative. Steps of 1e-11 m (1e-5 dx)
    # make that 1e-5 of one of the ~70 edge pixels, ~1e-7 of the total; rounding ~1e-16·1e3/(1e-11·1e8) ~ 1e-10.
    check_derivatives(lambda p: out(wm.circular_aperture((n, n), dx, p["diameter"], center=p["center"])),
                      dict(diameter=jnp.float64(23.4e-6), center=np.array([0.13e-6, -0.31e-6])),
                      {"diameter": (1.0, 1e-11), "center": (rng.normal(size=2), 1e-11)})


def test_rect_aperture_gradients():
    n, dx = 64, 1e-6
    out = real_loss((n, n))
    rng = np.random.default_rng(4)
    # Edges at y = 9.95, -7.35 µm and x = 4.2, -5.6 µm (the square: ±5.65 µm about the centre): all >= 0.1 µm from
    # the pixel boundaries (half-integer µm), so the exact pixel overlaps are linear in every argument over the
    # stencil (steps <~ 3e-11 m): the loss is quadratic there and the difference exact up to rounding (~1e-10).
    check_derivatives(
        lambda p: out(wm.rect_aperture((n, n), dx, p["size"], center=p["center"])
                      + wm.rect_aperture((n, n), dx, p["side"], center=p["center"])),
        dict(size=np.array([17.3e-6, 9.8e-6]), side=jnp.float64(11.3e-6), center=np.array([1.3e-6, -0.7e-6])),
        {"size": (rng.normal(size=2), 1e-11), "side": (1.0, 1e-11), "center": (rng.normal(size=2), 1e-11)})


def test_thin_lens_gradients():
    n, dx, f0 = 64, 2e-6, 1e-3  # N dx² = 2.6e-10 <= λ |f| = 5e-10: the chirp is sampled
    rng = np.random.default_rng(6)
    w = jnp.asarray(rng.uniform(size=(n, n)))
    c = jnp.asarray(rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n)))

    def loss(p):  # |t|² = 1 carries no information: weight the real part too
        t = wm.thin_lens((n, n), dx, p["wavelength"], p["focal"]) + wm.thin_lens((n, n), dx, p["wavelength"],
                                                                                p["diverging"])
        return jnp.real(jnp.sum(jnp.conj(c) * t)) + jnp.sum(w * jnp.real(t) ** 2)

    # The phase π r²/(λ f) reaches 26 rad at the corner: relative steps of 1e-6 move it by 2.6e-5 rad.
    check_derivatives(loss, dict(wavelength=jnp.float64(LAM), focal=jnp.float64(f0), diverging=jnp.float64(-f0)),
                      {"focal": (1.0, 1e-6 * f0), "diverging": (1.0, 1e-6 * f0), "wavelength": (1.0, 1e-6 * LAM)})


# --- (d) meshes ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["spectrum", "field"])
def test_mesh_gradients(kind):
    faces = wm.face_arrays(wm.cylindrical_cap(24e-6, 10e-6, 30e-6, 4, 1))[0]  # 8 faces tilted by 5.7° and 17°
    rng = np.random.default_rng(9)
    amp = np.exp(2j * np.pi * rng.uniform(size=faces.shape[0])) * rng.uniform(0.5, 1.0, size=faces.shape[0])
    if kind == "spectrum":
        fx, fy = frequency_grid(12, 0.8)  # corners evanescent; no sample within 0.068 (in s = λ²(u² + v²)) of 1
        out = spectrum_loss(fx.shape, 30e-12)  # each face has ~1.5e-11 m² of area

        def loss(p):  # chunk 3: the 8 faces in 3 scan steps, the last one padded
            return out(wm.mesh_spectrum(p["faces"], fx, fy, p["wavelength"], amplitude=p["amplitude"], chunk=3))
    else:
        # A pitch just under λ/2 puts the whole propagating disc on the grid, but no sample within 3.6e-3 (in s)
        # of the evanescent edge s = 1: there the Jacobian n̂·k/w and the phase w z are singular in λ, and at
        # dx = λ/2 exactly, samples sit on the edge, where the loss is not even continuous in λ.
        n, dx, z = 64, 0.2475e-6, 10e-6
        out = spectrum_loss((n, n), 1.0)

        def loss(p):
            return out(wm.mesh_field(p["faces"], (n, n), dx, p["wavelength"], z, amplitude=p["amplitude"], chunk=3,
                                     carrier=True))

    # A 1 µm-scale random direction of all 72 vertex coordinates, steps of 0.2 nm: the phases move by <~0.01 rad
    # (with 1 nm steps the field's truncation error was 7e-7, falling as h⁴ to 8.6e-10 at 0.2 nm). The
    # amplitudes enter linearly (the loss is quadratic in them). Wavelength steps of 1e-6 λ: with the carrier at
    # z = 10 µm (20 cycles) the phase moves by 1.3e-4 rad, and s by 2e-6, far from the 3.6e-3 to the edge.
    check_derivatives(loss, dict(faces=faces, amplitude=amp, wavelength=jnp.float64(LAM)), {
        "faces": (rng.normal(size=faces.shape) * 1e-6, 2e-4),
        "amplitude": (rng.normal(size=amp.shape) + 1j * rng.normal(size=amp.shape), 1e-2),
        "wavelength": (1.0, 1e-6 * LAM),
    })
