"""Meshes: surfaces with UVs, per-face arrays, and the mesh spectrum / field (sums of facets, chunked)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh
from helpers import centred, rel_l2, refused

import wavemoire as wm

LAM = 0.5e-6


def rectangle_spectrum(a, b, fx, fy):
    """Closed form of a centred a x b rectangle: a b sinc(a fx) sinc(b fy)."""
    return a * b * np.sinc(a * fx) * np.sinc(b * fy)


@pytest.mark.parametrize("cells, n_faces", [((1, 1), 2), ((4, 4), 32)])
def test_flat_mesh_equals_the_rectangle(cells, n_faces):
    a, b = 12e-6, 8e-6
    mesh = wm.flat_rectangle(a, b, *cells)
    faces, uv, dropped = wm.face_arrays(mesh)
    assert faces.shape == (n_faces, 3, 3) and uv.shape == (n_faces, 3, 2) and dropped == 0
    f = centred(64, 1 / (64 * 0.4e-6))  # reaches 1.25/λ: evanescent samples included
    FX, FY = np.meshgrid(f, f)
    H = np.asarray(wm.mesh_spectrum(jnp.asarray(faces), FX, FY, LAM))
    prop = FX**2 + FY**2 < 1 / LAM**2
    ref = np.where(prop, rectangle_spectrum(a, b, FX, FY), 0)  # flat, lit along z: J = 1, no z phase
    assert np.max(np.abs(H - ref)) <= 1e-10 * a * b


def test_chunking_does_not_change_the_sum():
    mesh = wm.cylindrical_cap(20e-6, 16e-6, 60e-6, 5, 4)
    faces = jnp.asarray(wm.face_arrays(mesh)[0])
    f = centred(32, 1 / (32 * 1e-6))
    FX, FY = np.meshgrid(f, f)
    amp = jnp.asarray(np.exp(1j * np.arange(faces.shape[0])))
    one = wm.mesh_spectrum(faces, FX, FY, LAM, amplitude=amp, chunk=faces.shape[0])
    for chunk in (1, 7):
        assert rel_l2(wm.mesh_spectrum(faces, FX, FY, LAM, amplitude=amp, chunk=chunk), one) <= 1e-12


def test_vmap_over_a_rigid_rotation_compiles_once():
    faces = jnp.asarray(wm.face_arrays(wm.spherical_cap(16e-6, 40e-6, 3))[0])
    f = centred(24, 1 / (24 * 1e-6))
    FX, FY = (jnp.asarray(g) for g in np.meshgrid(f, f))

    def rotated(angle):
        c, s = jnp.cos(angle), jnp.sin(angle)
        rot = jnp.asarray([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]) * c
        rot = rot.at[0, 0].set(c).at[0, 2].set(s).at[2, 0].set(-s).at[2, 2].set(c).at[1, 1].set(1.0)  # about y
        return wm.mesh_spectrum(faces @ rot.T, FX, FY, LAM)

    angles = jnp.linspace(0.0, 0.3, 5)
    batched = jax.jit(jax.vmap(eqx.debug.assert_max_traces(rotated, max_traces=1)))(angles)
    single = jax.jit(eqx.debug.assert_max_traces(rotated, max_traces=1))
    for i, ang in enumerate(angles):
        assert rel_l2(batched[i], single(ang)) <= 1e-6


def test_mesh_field_of_a_flat_mesh_equals_asm_of_the_aperture():
    # A flat 4x4-cell rectangle at z = 0: its field at z is the angular spectrum of the rectangle's indicator.
    n, dx, z = 128, 0.5e-6, 20e-6
    a, b = 12e-6, 8e-6
    faces = jnp.asarray(wm.face_arrays(wm.flat_rectangle(a, b, 4, 4))[0])
    got = wm.mesh_field(faces, (n, n), dx, LAM, z, carrier=True)
    f = centred(n, 1 / (n * dx))
    FX, FY = np.meshgrid(f, f)
    spec = rectangle_spectrum(a, b, FX, FY)
    kz = np.sqrt(np.maximum(1 / LAM**2 - FX**2 - FY**2, 0))
    spec = np.where(FX**2 + FY**2 < 1 / LAM**2, spec * np.exp(2j * np.pi * kz * z), 0)
    ref = np.fft.fftshift(np.fft.ifft2(np.fft.ifftshift(spec))) * n * n / (n * dx) ** 2
    assert rel_l2(got, ref) <= 1e-10


def test_surfaces_face_the_viewer_and_carry_uvs():
    for mesh in (wm.flat_rectangle(1e-3, 2e-3, 3, 2), wm.cylindrical_cap(4e-3, 2e-3, 10e-3, 8, 2),
                 wm.spherical_cap(3e-3, 10e-3, 6), wm.curved_panel(0.33, 0.22, 2e-3, 16, 8)):
        faces, uv, _ = wm.face_arrays(mesh)
        normals, areas = wm.facet_normal(jnp.asarray(faces))
        assert np.all(np.asarray(mesh.face_normals)[:, 2] > 0)  # trimesh's winding gives normals towards +z
        # The kernels' normal rule (n_z > 0) agrees with the outward normals of a surface facing +z, and the areas
        # with trimesh's (both from independent cross products).
        np.testing.assert_allclose(np.asarray(normals), np.asarray(mesh.face_normals), atol=1e-12)
        np.testing.assert_allclose(np.asarray(areas), np.asarray(mesh.area_faces), rtol=1e-12)
        assert uv is not None and np.all(np.isfinite(uv))
    # The cylinder cap's area is its arc width times its height (to the chord error of 8 segments).
    cap = wm.cylindrical_cap(4e-3, 2e-3, 10e-3, 64, 2)
    assert abs(cap.area - 4e-3 * 2e-3) <= 1e-4 * 8e-6
    # The curved panel's u coordinate is the unrolled arc length: the UV span equals the true arc.
    panel = wm.curved_panel(0.33, 0.22, 2e-3, 64, 4)
    x = np.linspace(-0.165, 0.165, 200001)
    zz = -4 * 2e-3 / 0.33**2 * x**2
    arc = np.sum(np.hypot(np.diff(x), np.diff(zz)))
    u = np.asarray(panel.visual.uv)[:, 0]
    assert abs((u.max() - u.min()) - arc) <= 1e-9


def test_degenerate_faces_are_refused_or_dropped(tmp_path):
    mesh = wm.flat_rectangle(1e-5, 1e-5, 2, 2)
    verts = np.asarray(mesh.vertices).copy()
    faces = np.asarray(mesh.faces).copy()
    faces = np.vstack([faces, [[0, 0, 1]], [[2, 2, 2]]])  # two zero-area faces
    bad = trimesh.Trimesh(verts, faces, process=False)
    with pytest.raises(ValueError, match=r"face_arrays: 2 faces have zero area or collinear vertices"):
        wm.face_arrays(bad)
    kept, _, dropped = wm.face_arrays(bad, drop_degenerate=True)
    assert dropped == 2 and kept.shape[0] == 8
    with pytest.raises(ValueError, match=r"mesh_spectrum: faces must not form degenerate \(zero-area or collinear\) triangles"):
        wm.mesh_spectrum(jnp.asarray(np.asarray(verts)[faces]), np.zeros((2, 2)), np.zeros((2, 2)), LAM)
    with refused(r"mesh_spectrum: faces must have shape \(\.\.\., 3, 3\)", "faces"):
        wm.mesh_spectrum(jnp.ones((4, 4, 3)), np.zeros((2, 2)), np.zeros((2, 2)), LAM)
    with pytest.raises(ValueError, match=r"mesh_spectrum: faces must be finite"):
        wm.mesh_spectrum(jnp.full((1, 3, 3), jnp.nan), np.zeros((2, 2)), np.zeros((2, 2)), LAM)
    with pytest.raises(ValueError, match=r"mesh_spectrum: wavelength must be finite and > 0"):
        wm.mesh_spectrum(jnp.asarray(kept), np.zeros((2, 2)), np.zeros((2, 2)), -1.0)



@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl"])
def test_load_mesh_round_trips_obj_ply_stl(tmp_path, suffix):
    # A curved cap written by trimesh and read back: the same triangles, to the precision of the format (trimesh's
    # OBJ text keeps 8 decimals, i.e. 5e-9 m; PLY and STL store float32, 2e-10 m here), in the same order.
    mesh = wm.cylindrical_cap(4e-3, 2e-3, 10e-3, 6, 3)
    path = tmp_path / f"cap{suffix}"
    mesh.export(path)
    again = wm.load_mesh(path)
    f0, uv0, _ = wm.face_arrays(mesh)
    f1, uv1, _ = wm.face_arrays(again)
    assert f1.shape == f0.shape
    np.testing.assert_allclose(f1, f0, rtol=0, atol=5.1e-9)
    if suffix == ".obj":
        assert uv1 is not None
        np.testing.assert_allclose(uv1, uv0, rtol=0, atol=5.1e-9)


def test_textured_flat_mesh_has_no_line_defects():
    # 32 facets carrying one continuous Fourier texture sum to the textured rectangle's closed form.
    a, b = 12e-6, 8e-6
    faces, uv, _ = wm.face_arrays(wm.flat_rectangle(a, b, 4, 4))
    coef = np.array([1.0, 0.3, 0.3, 0.2j])
    freq = np.array([[0.0, 0.0], [1 / 3e-6, 0.0], [-1 / 3e-6, 0.0], [0.0, 1 / 2.5e-6]])
    f = centred(64, 1 / (64 * 0.4e-6))
    FX, FY = np.meshgrid(f, f)
    H = np.asarray(wm.mesh_spectrum(jnp.asarray(faces), FX, FY, LAM, uv=jnp.asarray(uv),
                                    texture=wm.FourierTexture(jnp.asarray(coef), jnp.asarray(freq)), chunk=5))
    ref = sum(cm * rectangle_spectrum(a, b, FX - g[0], FY - g[1]) for cm, g in zip(coef, freq))
    ref = np.where(FX**2 + FY**2 < 1 / LAM**2, ref, 0)
    assert np.max(np.abs(H - ref)) <= 1e-10 * a * b
