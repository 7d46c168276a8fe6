"""Textured surfaces seen by the eye: the retina-space route against the plane route, the direct kernel composition and
a brute-force Rayleigh-Sommerfeld + lens + Fresnel reference; line defects; gradients; compile-once sweeps; bad input."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, centred, rel_l2, triangle_quadrature

import wavemoire as wm

LAM, L, DE, D = 550e-9, 0.3, wm.DEFAULT_EYE_LENGTH, 3e-3
TEXTURE = wm.FourierTexture(jnp.asarray([1.0, 0.3, 0.25j]), jnp.asarray([[0.0, 0.0], [1 / 150e-6, 0.0],
                                                                          [0.0, 1 / 100e-6]]))


def intensity(field):
    return np.abs(np.asarray(field.values)) ** 2


@pytest.mark.parametrize("cells, n_faces", [((1, 1), 2), ((4, 4), 32)])
def test_flat_textured_rectangle_routes_agree_with_the_kernel_composition(cells, n_faces):
    mesh = wm.flat_rectangle(1.2e-3, 0.8e-3, *cells)
    surface = wm.Surface.from_mesh(mesh, texture=TEXTURE)
    assert surface.faces.shape == (n_faces, 3)
    eye = wm.Eye(D, L, DE)  # in focus
    n, dr = 128, 1e-6
    retina = wm.retina_field(surface, eye, LAM, L, (n, n), dr, route="retina")
    plane = wm.retina_field(surface, eye, LAM, L, (n, n), dr, route="plane")
    # The direct composition: the mesh's field on a plane just above it (lit along +z), the chirp converging on the
    # lens centre, then the eye's cascaded Fresnel transform with its object-side chirp.
    faces, uv, _ = wm.face_arrays(mesh)
    zp = 2 * LAM
    dx = dr * (L - zp) / DE
    u = wm.mesh_field(faces, (n, n), dx, LAM, zp, uv=uv, texture=TEXTURE)
    x = centred(n, dx)
    u = np.asarray(u) * np.exp(-1j * np.pi * (x[None, :] ** 2 + x[:, None] ** 2) / (LAM * (L - zp)))
    direct, d_r = wm.cdfr(u, dx, LAM, L - zp, DE, eye.focal_length, D, pupil_edge=eye.pupil_edge)
    assert float(d_r) == pytest.approx(dr, rel=1e-12)
    ref = np.abs(np.asarray(direct)) ** 2
    assert rel_l2(intensity(retina), ref) <= 1e-2
    assert rel_l2(intensity(plane), ref) <= 1e-2
    assert rel_l2(intensity(retina), intensity(plane)) <= 1e-2
    # Both routes also agree in phase (cdfr's convention), not only in intensity.
    assert rel_l2(retina.values, plane.values) <= 1e-2


def brute_force_retina(vertices, focus, n, dr, m=24, npup=64):
    """Retinal field of a uniform facet by direct sums (numpy): each facet point's light converging on the lens centre
    (amplitude 1, phase -k|r - e|), Rayleigh-Sommerfeld (first kind, obliquity along the facet's normal) to the pupil
    plane, the lens exp(-ik|ρ|²/(2f)) and a hard pupil, then a direct Fresnel sum to the retina at distance d."""
    k = 2 * np.pi / LAM
    f = 1 / (1 / focus + 1 / DE)
    bary, w = triangle_quadrature(m)
    area = np.linalg.norm(np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])) / 2
    pts, w = bary @ vertices, w * area
    e = np.array([0.0, 0.0, L])
    nrm = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
    nrm = nrm / np.linalg.norm(nrm) * np.sign(nrm[2])
    g = np.exp(-1j * k * np.linalg.norm(pts - e, axis=1)) * w
    dp = D / npup * 1.05
    xp = centred(npup, dp)
    px, py = np.meshgrid(xp, xp)
    inside = px**2 + py**2 <= (D / 2) ** 2
    p = np.stack([px[inside], py[inside], np.full(int(inside.sum()), L)], -1)
    d = p[:, None, :] - pts[None]
    r = np.linalg.norm(d, axis=-1)
    up = np.sum(g * (d @ nrm / r) * (1 / r - 1j * k) * np.exp(1j * k * r) / r, axis=1) / (2 * np.pi)
    up = up * np.exp(-1j * k * (p[:, 0] ** 2 + p[:, 1] ** 2) / (2 * f)) * dp * dp
    xr = centred(n, dr)
    yy, xx = np.meshgrid(xr, xr, indexing="ij")
    out = np.zeros(n * n, complex)
    ys, xs = yy.ravel(), xx.ravel()
    for s in range(0, n * n, 2048):
        d2 = (xs[s:s + 2048, None] - p[None, :, 0]) ** 2 + (ys[s:s + 2048, None] - p[None, :, 1]) ** 2
        out[s:s + 2048] = np.sum(up * np.exp(1j * k * d2 / (2 * DE)), axis=1) / (1j * LAM * DE)
    return out.reshape(n, n)


@pytest.mark.slow  # a brute-force sum over the facet (the default run keeps the routes-vs-composition checks)
def test_tilted_facet_seen_defocused_matches_a_brute_force_sum():
    th = np.deg2rad(30)
    local = np.array([[-0.5, -0.35], [0.55, -0.3], [0.05, 0.6]]) * 0.5e-3
    vertices = np.stack([local[:, 0], local[:, 1] * np.cos(th), local[:, 1] * np.sin(th)], -1)
    surface = wm.Surface(vertices, np.array([[0, 1, 2]]))
    eye = wm.Eye(D, 2 * L, DE)  # focused at twice the distance: 1.67 D of defocus
    n, dr = 96, 1.5e-6
    ref = np.abs(brute_force_retina(vertices, 2 * L, n, dr)) ** 2
    errors = {route: rel_l2(intensity(wm.retina_field(surface, eye, LAM, L, (n, n), dr, route=route)), ref)
              for route in ("retina", "plane")}
    # The perspective the retina route leaves out: the affine map through the mapped vertices against the true
    # chief-ray image of points inside the facet (here at most a few nm on the retina, far below the 3.7 µm Airy
    # radius, so the route's error is its paraxial defocus model, measured above).
    f_eff = 1 / (1 / (2 * L) + 1 / DE)
    bary, _ = triangle_quadrature(6)
    pts = bary @ vertices

    def image(p):
        d1 = L - p[..., 2]
        d2 = 1 / (1 / f_eff - 1 / d1)
        return -(d2 / d1)[..., None] * p[..., :2]

    perspective = float(np.max(np.linalg.norm(bary @ image(vertices) - image(pts), axis=-1)))
    print(f"retina route {errors['retina']:.3e}, plane route {errors['plane']:.3e}, perspective {perspective:.2e} m")
    assert errors["retina"] <= 5e-2
    assert errors["plane"] <= 5e-2
    assert perspective <= 0.01 * 1.22 * LAM * DE / D


def test_analytic_facets_make_no_line_defect_and_fft_facets_do():
    eye = wm.Eye(D, L, DE)
    n, dr = 128, 1.5e-6
    # A flat uniform 8-facet square whose image exactly tiles the (periodic) retina window: an unbounded uniform
    # surface, so any structure on a shared edge's image is a defect (check=False: the tiling is deliberate).
    size = n * dr * L / DE
    flat = wm.Surface.from_mesh(wm.flat_rectangle(size, size, 2, 2))
    image = intensity(wm.retina_field(flat, eye, LAM, L, (n, n), dr, check=False))
    assert np.std(image) / np.mean(image) <= 1e-9  # uniform: the 8 facets' shared edges cancel exactly
    assert wm.line_defect(image, flat, eye, LAM, L, dr) <= 1e-6
    fft = intensity(wm.retina_field(flat, eye, LAM, L, (n, n), dr, method="fft", check=False))
    defect = wm.line_defect(fft, flat, eye, LAM, L, dr)
    print(f"flat 8 facets: fft line defect {defect:.3e}")
    assert defect >= 1e-3  # the conventional route's defect is there, and the metric sees it
    # The curved 8-facet surface (paper Fig. 3), against its analytic image.
    cap = wm.Surface.from_mesh(wm.cylindrical_cap(2e-3, 2e-3, 4e-3, 2, 2))
    n, dr = 192, 1e-6
    exact = intensity(wm.retina_field(cap, eye, LAM, L, (n, n), dr))
    values = {m: wm.line_defect(intensity(wm.retina_field(cap, eye, LAM, L, (n, n), dr, method=m)), cap, eye, LAM,
                                L, dr, reference=exact) for m in ("fft", "nufft")}
    print(f"curved 8 facets: line defect against the analytic image: {values}")
    assert values["fft"] >= 10 * values["nufft"]  # the FFT route's interpolation puts it there; the NUFFT's does not


def curved_surface():
    return wm.Surface.from_mesh(wm.cylindrical_cap(1.2e-3, 0.9e-3, 3e-3, 3, 4), texture=TEXTURE)  # 24 facets


def test_gradients_with_respect_to_vertices_and_view_angle_match_finite_differences():
    surface = curved_surface()
    assert surface.faces.shape[0] == 24
    eye = wm.Eye(D, L, DE)
    n, dr = 64, 1.5e-6
    w = jnp.asarray(np.random.default_rng(2).uniform(size=(n, n)))
    rng = np.random.default_rng(5)
    dv = jnp.asarray(rng.normal(size=surface.vertices.shape) * 1e-6)

    def loss(vertices, angle):
        s = wm.Surface(vertices, surface.faces, uv=surface.uv, texture=surface.texture, topology=surface.topology)
        f = wm.retina_field(s, eye, LAM, L, (n, n), dr, view_angle=(angle, 0.4), check=False)
        return jnp.sum(w * jnp.abs(f.values) ** 2)

    v0, a0 = surface.vertices, 0.1
    value = jax.jit(loss)
    gv, ga = jax.jit(jax.grad(loss, argnums=(0, 1)))(v0, a0)
    assert np.all(np.isfinite(np.asarray(gv))) and np.isfinite(float(ga))
    h = 1e-3  # along dv (1 µm scale) and 1e-3 * 1 mrad in angle
    fd_v = central_difference(lambda e: float(value(v0 + e * dv, a0)), 0.0, h)
    fd_a = central_difference(lambda a: float(value(v0, a)), a0, 1e-6)
    assert abs(float(jnp.sum(gv * dv)) - float(fd_v)) <= 1e-4 * abs(float(fd_v))
    assert abs(float(ga) - float(fd_a)) <= 1e-4 * abs(float(fd_a))


def test_sweep_over_viewing_angles_compiles_once_and_equals_a_loop():
    surface = curved_surface()
    eye = wm.Eye(D, L, DE)
    n, dr = 64, 1.5e-6

    def seen(theta):
        return jnp.abs(wm.retina_field(surface, eye, LAM, L, (n, n), dr, view_angle=(theta, 0.0), check=False).values)

    angles = jnp.deg2rad(jnp.asarray([6.0, 12.0, 18.0, 24.0]))
    batched = jax.jit(jax.vmap(eqx.debug.assert_max_traces(seen, max_traces=1)))(angles)
    single = jax.jit(eqx.debug.assert_max_traces(seen, max_traces=1))
    for i, a in enumerate(angles):
        assert rel_l2(batched[i] ** 2, single(a) ** 2) <= 1e-6
    # The image moves as the view turns: the angles give different retinal images.
    assert rel_l2(batched[0], batched[3]) > 1e-2


@pytest.mark.parametrize("case, match", [
    ("texture-without-uv", r"Surface\.from_mesh: a texture needs UVs"),
    ("method-mismatch", r"retina_field: method 'analytic' needs a FourierTexture"),
    ("behind", r"retina_field: view_angle θ must lie in \[0, π/2\) rad"),
    ("inside", r"retina_field: distance: the eye lens centre .* is inside the surface's bounding sphere"),
    ("window", r"retina_field: shape, dx_retina: the retina window .* does not hold the surface's image"),
])
def test_bad_input(case, match):
    import trimesh

    eye = wm.Eye(D, L, DE)
    cap = wm.cylindrical_cap(1.2e-3, 0.9e-3, 3e-3, 3, 4)
    with pytest.raises(ValueError, match=match):
        if case == "texture-without-uv":
            wm.Surface.from_mesh(trimesh.Trimesh(cap.vertices, cap.faces, process=False), texture=TEXTURE)
        surface = wm.Surface.from_mesh(cap, texture=TEXTURE)
        if case == "method-mismatch":
            sampled = TEXTURE.sample((8, 8), 1e-5)
            wm.retina_field(wm.Surface.from_mesh(cap, texture=sampled), eye, LAM, L, (64, 64), 1.5e-6)
        angle = (np.pi / 2, 0.0) if case == "behind" else (0.0, 0.0)
        distance = 0.4e-3 if case == "inside" else L  # the cap is 1.5 mm across
        n = 16 if case == "window" else 128
        wm.retina_field(surface, eye, LAM, distance, (n, n), 1.5e-6, view_angle=angle)


def test_srgb_maps_equal_channels_to_white_and_each_wavelength_to_its_hue():
    ones = np.ones((3, 2, 2))
    assert np.all(wm.srgb(ones) == 255)  # white balance: equal intensities are D65 white at full luminance
    assert np.all(wm.srgb(np.zeros((3, 2, 2))) == 0)
    for k, hue in enumerate((0, 1, 2)):  # 632 nm is red, 532 nm green, 473 nm has the most blue
        one = np.zeros((3, 2, 2))
        one[k] = 1.0
        rgb = wm.srgb(one)[0, 0].astype(int)
        assert np.argmax(rgb) == hue or (k == 2 and rgb[2] == 255)
    half = wm.srgb(np.concatenate([np.full((3, 1, 1), 1.0), np.full((3, 1, 1), 0.2)], axis=1))
    assert np.all(half[1, 0] < half[0, 0])  # darker intensity, darker pixel (monotonic encoding)
