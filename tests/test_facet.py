"""3D facet spectra: the field they give at a plane against a brute-force Rayleigh-Sommerfeld surface integral."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import rel_l2, triangle_quadrature, refused

import wavemoire as wm

LAM = 0.5e-6


def tilted_triangle(theta_deg, size=10e-6):
    """A triangle about the origin in the plane tilted by theta about the x axis (metres)."""
    local = np.array([[-0.5, -0.35], [0.55, -0.3], [0.05, 0.6]]) * size
    th = np.deg2rad(theta_deg)
    return np.stack([local[:, 0], local[:, 1] * np.cos(th), local[:, 1] * np.sin(th)], axis=-1)


def gauss_points(vertices, m):
    """Quadrature points (m) and weights (m²) on a 3D triangle."""
    bary, w = triangle_quadrature(m)
    area = np.linalg.norm(np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])) / 2
    return bary @ vertices, w * area


def rayleigh_sommerfeld(vertices, obs, illumination, m=90):
    """U(r) = (1/2π) ∫ g(r') cosθ (1/R - ik) e^{ikR}/R dS', g = exp(i2π ĉ·r'/λ), cosθ = n̂·(r - r')/R."""
    k = 2 * np.pi / LAM
    c = np.asarray(illumination, float) / np.linalg.norm(illumination)
    n = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
    n = n / np.linalg.norm(n) * np.sign(n[2])
    pts, w = gauss_points(vertices, m)
    g = np.exp(1j * k * pts @ c) * w
    out = np.empty(len(obs), complex)
    step = 32  # observation points at a time: with 48600 quadrature nodes, about 150 MB of temporaries
    for s in range(0, len(obs), step):
        d = obs[s : s + step, None, :] - pts[None, :, :]
        r = np.sqrt(np.sum(d**2, axis=-1))
        cos = (d @ n) / r
        out[s : s + step] = np.sum(g * cos * (1 / r - 1j * k) * np.exp(1j * k * r) / r, axis=-1) / (2 * np.pi)
    return out


def plane_field(tri, obs, illumination, nw=300, nphi=800):
    """Field of ``facet_spectrum`` at points ``obs`` (m): ∫∫ H exp(i2π(ux + vy + wz)) du dv in polar variables.

    With ``u + iv = ρ e^{iφ}``, ``ρ = sqrt(1/λ² - w²)``: ``du dv = w dw dφ`` cancels the Jacobian's integrable
    ``1/w`` singularity at the evanescent edge, which a uniform (u, v) grid (an FFT) resolves only as sqrt(Δu)
    (1.6e-3 at 35° even with a 1 mm window). Gauss-Legendre in w, trapezoid (spectral) in φ; no periodic window.
    """
    xg, wg = np.polynomial.legendre.leggauss(nw)
    w = (xg + 1) / (2 * LAM)
    weight_w = wg / (2 * LAM)
    phi = np.arange(nphi) * 2 * np.pi / nphi
    rho = np.sqrt(np.maximum(1 / LAM**2 - w**2, 0))
    u, v = rho[:, None] * np.cos(phi)[None, :], rho[:, None] * np.sin(phi)[None, :]
    H = np.asarray(wm.facet_spectrum(jnp.asarray(tri), u, v, LAM, illumination=illumination))
    amp = jnp.asarray(H * (w * weight_w)[:, None] * (2 * np.pi / nphi))
    u, v, ww = jnp.asarray(u), jnp.asarray(v), jnp.asarray(np.broadcast_to(w[:, None], u.shape))
    at = jax.jit(lambda p: jnp.sum(amp * jnp.exp(2j * jnp.pi * (u * p[0] + v * p[1] + ww * p[2]))))
    return np.asarray(jax.lax.map(at, jnp.asarray(obs)))


@pytest.mark.parametrize("theta, illumination", [(0, (0, 0, 1)), (35, (0, 0, 1)), (70, (0, 0, 1)),
                                                 (35, (np.sin(0.2), 0, np.cos(0.2)))])
def test_field_at_a_plane_matches_rayleigh_sommerfeld(theta, illumination):
    zp = 40e-6
    # Observation points: a 17 x 17 grid (2 µm apart) over the central 32 µm of the plane z = 40 µm, where the
    # facet's light is.
    x = np.linspace(-16e-6, 16e-6, 17)
    obs = np.array([[xj, yi, zp] for yi in x for xj in x])
    tri = tilted_triangle(theta)
    # Rayleigh-Sommerfeld from the facet's plane describes the half-space in front of that plane, and near that
    # plane it holds light grazing along it that the rotational transform (waves with w > 0 only) does not carry:
    # compare 10 µm (20 λ) or more in front of it. At 70° the plane cuts z = 40 µm at y = 14.6 µm; within 2 µm of
    # it the two models differ by 2.7e-3, beyond 10 µm by 9e-4.
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    normal = normal / np.linalg.norm(normal) * np.sign(normal[2])
    front = obs @ normal > 10e-6
    ref = rayleigh_sommerfeld(tri, obs[front], illumination)
    got = plane_field(tri, obs[front], illumination)
    assert rel_l2(got, ref) <= 2e-3


def test_edge_on_facet_is_finite_and_dark_on_axis():
    tri = np.array([[0.0, -3e-6, -3e-6], [0.0, 4e-6, -1e-6], [0.0, 0.0, 5e-6]])  # in the plane x = 0
    n_hat, area = wm.facet_normal(jnp.asarray(tri))
    np.testing.assert_allclose(np.asarray(n_hat), [1.0, 0.0, 0.0], atol=1e-15)  # tie rule: n_x > 0
    f = np.linspace(-1.5e6, 1.5e6, 31)
    H = np.asarray(wm.facet_spectrum(jnp.asarray(tri), f[None, :], f[:, None], LAM))
    assert np.all(np.isfinite(H))
    assert abs(H[15, 15]) == 0.0  # u = v = 0: J = n·k / w = n_z = 0
    assert np.max(np.abs(H)) > 0  # it radiates sideways


def test_vertex_order_and_orientation_do_not_matter():
    tri = tilted_triangle(35)
    f = np.linspace(-1e6, 1e6, 17)
    base = wm.facet_spectrum(jnp.asarray(tri), f[None, :], f[:, None], LAM)
    for perm in ([1, 2, 0], [2, 1, 0]):  # a cyclic shift and a reversal (flips the winding)
        other = wm.facet_spectrum(jnp.asarray(tri[perm]), f[None, :], f[:, None], LAM)
        assert np.max(np.abs(np.asarray(other - base))) <= 1e-12 * np.max(np.abs(np.asarray(base)))


def test_flat_facet_equals_triangle_spectrum_times_jacobian():
    # A facet in the plane z = z0 lit along z: H = exp(-i2π (w - 1/λ) z0) (w/w) G_2D(u, v).
    tri2 = np.array([[0.0, 0.0], [8e-6, 1e-6], [2e-6, 7e-6]])
    z0 = 3e-6
    tri3 = np.concatenate([tri2, np.full((3, 1), z0)], axis=1)
    f = np.linspace(-1.2e6, 1.2e6, 25)
    u, v = f[None, :], f[:, None]
    H = np.asarray(wm.facet_spectrum(jnp.asarray(tri3), u, v, LAM))
    G = np.asarray(wm.triangle_spectrum(jnp.asarray(tri2), u, v))
    w = np.sqrt(np.maximum(1 / LAM**2 - u**2 - v**2, 0))
    ref = np.where(u**2 + v**2 < 1 / LAM**2, G * np.exp(-2j * np.pi * (w - 1 / LAM) * z0), 0)
    np.testing.assert_allclose(H, ref, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("theta", [0, 35, 70])
def test_remapped_local_triangle_spectrum_is_the_facet_spectrum(theta):
    # The rotational transform of the facet's own 2D triangle spectrum (in its frame) is the facet spectrum.
    tri = tilted_triangle(theta) + np.array([1e-6, -2e-6, 3e-6])
    frame = wm.facet_frames(jnp.asarray(tri))
    local = np.stack([(tri - np.asarray(frame.origin)) @ np.asarray(frame.e1),
                      (tri - np.asarray(frame.origin)) @ np.asarray(frame.e2)], axis=-1)
    f = np.linspace(-1.5e6, 1.5e6, 21)
    fx, fy = np.meshgrid(f, f)
    got = wm.remap_spectrum(lambda a, b: wm.triangle_spectrum(jnp.asarray(local), a, b), frame, fx, fy, LAM)
    ref = wm.facet_spectrum(jnp.asarray(tri), fx, fy, LAM)
    assert np.max(np.abs(np.asarray(got - ref))) <= 1e-12 * np.max(np.abs(np.asarray(ref)))
    # The paper's form of the Jacobian: cosθ + sinθ (α cosφ + β sinφ) / γ equals n·k / w.
    th, ph = float(frame.theta), float(frame.phi)
    assert np.isclose(th, np.deg2rad(theta), atol=1e-12)
    a, b = LAM * fx, LAM * fy
    g = np.sqrt(np.maximum(1 - a**2 - b**2, 1e-300))
    n = np.asarray(frame.normal)
    nk_over_w = (n[0] * a + n[1] * b + n[2] * g) / g
    np.testing.assert_allclose(np.cos(th) + np.sin(th) * (a * np.cos(ph) + b * np.sin(ph)) / g, nk_over_w, atol=1e-12)


def test_frames_follow_the_uv_axes():
    mesh = wm.curved_panel(0.02, 0.01, 1e-3, 4, 2)
    faces, uv, _ = wm.face_arrays(mesh)
    frame = jax.vmap(wm.facet_frames)(jnp.asarray(faces), jnp.asarray(uv))
    e1, e2, n = (np.asarray(a) for a in (frame.e1, frame.e2, frame.normal))
    np.testing.assert_allclose(np.sum(e1 * n, -1), 0, atol=1e-12)
    np.testing.assert_allclose(np.cross(e1, e2), n, atol=1e-12)
    assert np.all(np.abs(e1[:, 1]) < 1e-12)  # the u axis of a panel bent about y has no y component


def test_illumination_is_validated():
    tri = jnp.asarray(tilted_triangle(35))
    with pytest.raises(ValueError, match=r"facet_spectrum: illumination must be a finite nonzero vector"):
        wm.facet_spectrum(tri, 0.0, 0.0, LAM, illumination=(0.0, 0.0, 0.0))
    with refused(r"mesh_spectrum: illumination must be a 3-vector", "illumination"):
        wm.mesh_spectrum(tri[None], jnp.zeros((2, 2)), jnp.zeros((2, 2)), LAM, illumination=(0.0, 1.0))
    # A direction is normalised: (0, 0, 2) is the same as (0, 0, 1).
    f = np.linspace(-1e6, 1e6, 5)
    np.testing.assert_allclose(wm.facet_spectrum(tri, f, f, LAM, illumination=(0.0, 0.0, 2.0)),
                               wm.facet_spectrum(tri, f, f, LAM), atol=1e-18)
