"""A curved mesh (cylindrical cap) against independent references: the closed-form spectrum of its flat cells
(shared edges cancel) and a brute-force Rayleigh-Sommerfeld surface integral of its field."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import centred, rel_l2, triangle_quadrature

import wavemoire as wm

LAM = 0.5e-6
# A 30 µm x 12 µm patch (arc length across x) of a cylinder of radius 30 µm in 4 x 1 cells, i.e. 8 triangles. Each
# cell spans 0.25 rad of arc, so the two outer cells are tilted by 21.5° and the two inner ones by 7.2°.
WIDTH, HEIGHT, RADIUS, NX, NY = 30e-6, 12e-6, 30e-6, 4, 1


def cap_faces():
    faces, _, dropped = wm.face_arrays(wm.cylindrical_cap(WIDTH, HEIGHT, RADIUS, NX, NY))
    assert faces.shape == (2 * NX * NY, 3, 3) and dropped == 0
    return faces


def cap_cells():
    """The cap's flat cells from its definition (numpy): centre r0 (m), in-plane unit axes e1, e2, normal n, sides.

    Corners ``(R sin φ, y, R (cos φ - 1))`` at ``φ = s / R``: the four corners of a cell lie in one plane (a chord
    strip), a rectangle of sides ``a = 2 R sin(Δφ/2)`` (along ``e1`` in the xz plane) and ``b`` (along y).
    """
    s = np.linspace(-WIDTH / 2, WIDTH / 2, NX + 1)
    y = np.linspace(-HEIGHT / 2, HEIGHT / 2, NY + 1)
    cells = []
    for i in range(NX):
        phi0, phi1 = s[i] / RADIUS, s[i + 1] / RADIUS
        p0 = np.array([RADIUS * np.sin(phi0), 0.0, RADIUS * (np.cos(phi0) - 1)])
        p1 = np.array([RADIUS * np.sin(phi1), 0.0, RADIUS * (np.cos(phi1) - 1)])
        a = np.linalg.norm(p1 - p0)
        e1 = (p1 - p0) / a
        e2 = np.array([0.0, 1.0, 0.0])
        n = np.cross(e1, e2)
        assert n[2] > 0
        for j in range(NY):
            r0 = (p0 + p1) / 2 + np.array([0.0, (y[j] + y[j + 1]) / 2, 0.0])
            cells.append((r0, e1, e2, n, a, y[j + 1] - y[j]))
    return cells


def cells_spectrum(fx, fy):
    """Σ over cells of the tilted rectangle's closed form, lit along z with unit amplitude:

    ``H = (n̂·k / w) a b sinc(a q·e1) sinc(b q·e2) exp(-i2π q·r0)``, ``q = (u, v, w - 1/λ)``, zero where ``w`` is not
    real or ``n̂·k <= 0`` (the rotational transform of each flat cell's own 2D spectrum).
    """
    prop = fx**2 + fy**2 < 1 / LAM**2
    w = np.sqrt(np.where(prop, 1 / LAM**2 - fx**2 - fy**2, 0))
    q = np.stack([fx, fy, w - 1 / LAM], axis=-1)
    total = np.zeros(fx.shape, complex)
    for r0, e1, e2, n, a, b in cap_cells():
        nk = n[0] * fx + n[1] * fy + n[2] * w
        ok = prop & (nk > 0)
        h = a * b * np.sinc(a * (q @ e1)) * np.sinc(b * (q @ e2)) * np.exp(-2j * np.pi * (q @ r0))
        total += np.where(ok, nk / np.where(ok, w, 1) * h, 0)
    return total


def test_cap_faces_are_the_cells():
    # Set-up check: the mesh's triangles are the two halves of the chord rectangles described above.
    faces = cap_faces()
    corners = []
    for r0, e1, e2, _, a, b in cap_cells():
        corners += [r0 + sa * a / 2 * e1 + sb * b / 2 * e2 for sa in (-1, 1) for sb in (-1, 1)]
    corners = np.array(corners)
    d = np.min(np.linalg.norm(faces.reshape(-1, 1, 3) - corners[None], axis=-1), axis=1)
    assert np.max(d) <= 1e-18
    tilt = np.rad2deg(np.arccos([c[3][2] for c in cap_cells()]))
    np.testing.assert_allclose(np.sort(tilt), [7.16, 7.16, 21.49, 21.49], atol=0.01)


def test_curved_mesh_spectrum_is_the_sum_of_its_flat_cells():
    # Shared edges cancel: each cell's two triangles sum to the tilted rectangle's closed form (sinc x sinc), on a
    # grid that reaches past 1/λ (evanescent samples and n̂·k <= 0 samples included). The triangle route and the
    # closed form are both exact; float64 rounding of phases up to ~2π·30 rad leaves ~1e-13 of a b.
    faces = cap_faces()
    f = centred(64, 1 / (64 * 0.2e-6))  # ±2.5e6 cycles/m = ±1.25/λ
    FX, FY = np.meshgrid(f, f)
    got = np.asarray(wm.mesh_spectrum(jnp.asarray(faces), FX, FY, LAM))
    ref = cells_spectrum(FX, FY)
    scale = WIDTH * HEIGHT / NX
    assert np.max(np.abs(got - ref)) <= 1e-10 * scale
    assert np.max(np.abs(ref)) >= 0.5 * scale  # the comparison is not between zeros


def test_curved_mesh_field_is_the_transform_of_the_cells_spectrum():
    # The field on the periodic window is Σ_uv H exp(i2π (ux + vy + wz)) Δu Δv at u = k/(N dx), here written as
    # explicit centred DFT matrices of the closed-form spectrum (numpy): the two agree to rounding.
    n, dx, z = 128, 0.25e-6, 20e-6
    faces = cap_faces()
    got = np.asarray(wm.mesh_field(jnp.asarray(faces), (n, n), dx, LAM, z, carrier=True))
    x = centred(n, dx)
    f = centred(n, 1 / (n * dx))
    FX, FY = np.meshgrid(f, f)
    w = np.sqrt(np.maximum(1 / LAM**2 - FX**2 - FY**2, 0))
    spec = np.where(FX**2 + FY**2 < 1 / LAM**2, cells_spectrum(FX, FY) * np.exp(2j * np.pi * w * z), 0)
    e = np.exp(2j * np.pi * x[:, None] * f[None, :])  # e[j, k] = exp(i2π x_j f_k)
    ref = e @ spec @ e.T / (n * dx) ** 2
    assert rel_l2(got, ref) <= 1e-10


def rayleigh_sommerfeld(vertices, obs, m=40):
    """First Rayleigh-Sommerfeld integral from the facet's own plane (as in tests/test_facet.py):

    ``U(P) = (1/2π) ∫_T g(r) cosθ (1/R - ik) e^{ikR}/R dS = (1/iλ) ∫_T g cosθ (1 + i/(kR)) e^{ikR}/R dS``,
    ``g = exp(ikz)`` (unit amplitude, lit along +z), ``R = |P - r|``, ``cosθ = n̂·(P - r)/R`` with the facet normal
    ``n̂`` (n̂_z > 0). A composite degree-4 rule on m² sub-triangles; m = 40 puts ~0.3 µm (0.6 λ) sub-triangles on
    these facets, and m = 70 changes the measured errors below by < 1e-5 of themselves.
    """
    k = 2 * np.pi / LAM
    cross = np.cross(vertices[1] - vertices[0], vertices[2] - vertices[0])
    n = cross / np.linalg.norm(cross) * np.sign(cross[2])
    bary, weights = triangle_quadrature(m)
    pts = bary @ vertices
    g = np.exp(1j * k * pts[:, 2]) * weights * np.linalg.norm(cross) / 2
    out = np.empty(len(obs), complex)
    for s in range(0, len(obs), 128):
        d = obs[s : s + 128, None, :] - pts[None, :, :]
        r = np.sqrt(np.sum(d**2, axis=-1))
        out[s : s + 128] = np.sum(g * ((d @ n) / r) * (1 / r - 1j * k) * np.exp(1j * k * r) / r, axis=-1) / (2 * np.pi)
    return out


def mesh_vs_rayleigh_sommerfeld(windows, z=20e-6, dx=0.25e-6, half=16e-6, every=4):
    """Relative L2 error of mesh_field (carrier on) against the Rayleigh-Sommerfeld sum over the facets, on the grid
    points of the central ``2 half`` square (every ``every``-th sample) of the plane ``z``, for each window size."""
    faces = cap_faces()
    xs = centred(2 * int(round(half / dx)) + 1, dx)[::every]
    obs = np.array([[xj, yi, z] for yi in xs for xj in xs])
    # Rayleigh-Sommerfeld from a facet's plane describes its front half-space; the observation points are all
    # more than 10 µm (20 λ) in front of every facet's plane, where tests/test_facet.py finds the rotational
    # transform (waves with w > 0 only) and the surface integral agree to < 1e-3 even at 70°.
    for r0, _, _, normal, _, _ in cap_cells():
        assert np.min((obs - r0[None, :]) @ normal) >= 10e-6
    ref = sum(rayleigh_sommerfeld(tri, obs) for tri in faces)
    errors = {}
    for n in windows:
        got = np.asarray(wm.mesh_field(jnp.asarray(faces), (n, n), dx, LAM, z, carrier=True))
        x = centred(n, dx)
        idx = np.round(xs / dx).astype(int) + n // 2
        np.testing.assert_allclose(x[idx], xs, atol=1e-18)
        errors[n] = rel_l2(got[np.ix_(idx, idx)].ravel(), ref)
    return errors, ref, obs


def test_curved_mesh_field_matches_rayleigh_sommerfeld():
    # The pitch λ/2 puts the whole propagating disc (|u| <= 1/λ) on the frequency grid. The field is periodic in
    # the window (width L = N dx), so the only approximation is the wrap-around of the light that leaves the
    # window: for a tilted facet the obliquity n̂·(P - r)/R tends to sinθ, not to 0, along the observation plane,
    # so grazing light falls only as 1/R and the wrapped part of it as 1/L. (In spectral terms: the Jacobian's
    # 1/w singularity at the evanescent edge, summed on a uniform grid of step Δu = 1/L.) Measured here
    # (relative L2): 1.08e-2 (L = 128 µm), 5.6e-3 (256 µm), 2.4e-3 (512 µm), 9.1e-4 (1.024 mm): about 1/L.
    # mesh_field's docstring quotes 1.6e-3 for a 35° facet in a 1 mm window; scaled by 1/L that is 6.4e-3 at
    # 256 µm and 1.3e-2 at 128 µm, the bars below (these facets tilt less, 21.5° and 7.2°).
    errors, ref, obs = mesh_vs_rayleigh_sommerfeld((512, 1024))
    assert errors[1024] <= 6.4e-3
    assert errors[512] <= 1.3e-2
    # The error is the window's: doubling the window halves it (1/L; a model or kernel error would not fall,
    # and sqrt(Δu) would give 0.71).
    assert errors[1024] <= 0.6 * errors[512]
    # How much light reaches the edge of the 256 µm window (the reference's own field there, from the facets that
    # face each point; a facet seen from behind its plane sends the model no grazing light there): of order the
    # relative error above, i.e. the window holds the field to that level and no better.
    edge = np.array([[128e-6, y, 20e-6] for y in np.linspace(-20e-6, 20e-6, 9)]
                    + [[x, 128e-6, 20e-6] for x in np.linspace(-20e-6, 20e-6, 9)])
    border = 0
    for tri in cap_faces():
        cross = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        front = (edge - tri.mean(axis=0)[None, :]) @ cross * np.sign(cross[2]) > 0
        border = border + np.where(front, rayleigh_sommerfeld(tri, edge, m=24), 0)
    assert np.max(np.abs(border)) <= 1e-2 * np.max(np.abs(ref))  # measured 5.7e-3


@pytest.mark.slow
def test_curved_mesh_field_matches_rayleigh_sommerfeld_in_a_1mm_window():
    # The same comparison in 512 µm and 1.024 mm windows (4096² samples, ~1 min): the documented 1.6e-3 at 35°
    # in a 1 mm window bounds these facets' 9.1e-4.
    errors, _, _ = mesh_vs_rayleigh_sommerfeld((2048, 4096))
    assert errors[2048] <= 3.2e-3
    assert errors[4096] <= 1.6e-3
    assert errors[4096] <= 0.6 * errors[2048]
