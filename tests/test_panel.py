"""The panel-wide lattice route (a whole curved panel's moiré): its geometry against closed forms and plain numpy,
its image against the closed form's plane waves on a flat panel, its reported interpolation error against a
finer-noded run, its refusals, and the command line on a panel scene.

The dense reference (the surface route on a patch of the curved panel, seen along its own chief ray) is in
``test_panel_patch_equals_the_lattice_route`` (slow)."""

import json
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from wavemoire.app.scene_file import load_scene
from wavemoire.moire import panel as panel_module
from wavemoire.moire.spectrum import lattice_spectrum

from helpers import rel_l2

PANEL = Path(wm.__file__).parent / "scenes" / "panel.toml"
pytestmark = pytest.mark.usefixtures("release_after_each_test")  # each test compiles its own panels


def _panel_scene(sag=5e-3, **changes):
    scene = load_scene(PANEL)
    if sag != 5e-3:
        layers = [wm.Layer(l.pattern, l.material, emitter=l.emitter, surface=wm.curved_panel(0.33, 0.22, sag))
                  for l in scene.layers]
        scene = scene.rebuilt(layers=layers)
    return scene.rebuilt(**changes) if changes else scene


def test_panel_shape_against_quadrature_and_its_own_surface():
    shape = wm.PanelShape(0.33, 0.22, 5e-3)
    k = shape.k
    # Arc length: the closed form against a plain trapezoid of sqrt(1 + z'(x)²).
    x = np.linspace(0, 0.165, 200001)
    ds = np.sqrt(1 + (2 * k * x) ** 2)
    arc = np.concatenate([[0], np.cumsum((ds[1:] + ds[:-1]) / 2 * np.diff(x))])
    np.testing.assert_allclose(shape.arc(x[::20000]), arc[::20000], rtol=0, atol=1e-12)
    assert shape.uv_size == (0.22, pytest.approx(2 * arc[-1], abs=1e-12))
    # The inverse, points on the surface, and the frame (tangent = finite-difference derivative, unit normal).
    u = np.linspace(-0.16, 0.16, 17)
    np.testing.assert_allclose(shape.arc(shape.x_of(u)), u, atol=1e-15)
    p = shape.point(u, 0.05, depth=5e-4)
    np.testing.assert_allclose(p[:, 2], -k * p[:, 0] ** 2 - 5e-4, atol=1e-16)
    e_u, e_v, n = shape.frame(p)
    h = 1e-6
    fd = (shape.point(u + h, 0.05) - shape.point(u - h, 0.05)) / (2 * h)
    np.testing.assert_allclose(e_u, fd, atol=1e-8)  # unit speed in u: the UV are arc lengths
    for a, b in ((e_u, e_v), (e_u, n), (e_v, n)):
        np.testing.assert_allclose(np.sum(a * b, axis=-1), 0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1, atol=1e-15)
    # Ray hits: on the ray and on the surface, the nearer of the two roots; exact as the sag goes to zero.
    eye = np.array([0.02, -0.01, 0.3])
    d = shape.point(u, 0.05) - eye
    hit = shape.intersect(eye, d, depth=5e-4)
    np.testing.assert_allclose(hit[:, 2], -k * hit[:, 0] ** 2 - 5e-4, atol=1e-15)
    off_ray = np.linalg.norm(np.cross(hit - eye, d), axis=-1) / np.linalg.norm(d, axis=-1)
    np.testing.assert_allclose(off_ray, 0, atol=1e-16)
    t = np.sum((hit - eye) * d, axis=-1) / np.sum(d * d, axis=-1)
    assert np.all((t > 1) & (t < 1.01))  # just behind the front layer, not the far root
    flat = wm.PanelShape(0.33, 0.22, 0.0)
    d = flat.point(u, 0.05) - eye  # to z = 0: the plane 0.5 mm behind is met at 0.3005 / 0.3 of it
    np.testing.assert_allclose(flat.intersect(eye, d, 5e-4), eye + d * (0.3005 / 0.3), atol=1e-16)


def test_curved_panel_mesh_lies_on_its_shape():
    mesh = wm.curved_panel(0.33, 0.22, 5e-3, nx=16, ny=2)
    shape = mesh.metadata["wavemoire_shape"]
    assert shape == wm.PanelShape(0.33, 0.22, 5e-3)
    np.testing.assert_allclose(mesh.vertices[:, 2], -shape.k * mesh.vertices[:, 0] ** 2, atol=1e-16)
    assert wm.Surface.from_mesh(mesh).shape == shape


@pytest.mark.parametrize("sag, center", [pytest.param(0.0, (1e-3, -2e-3), marks=pytest.mark.slow),  # flat: 12 s
                                         (5e-3, (0.05, 0.12))])
def test_image_is_the_local_closed_form_plane_waves(sag, center):
    """Near a point ``P``, the image is the closed form's moiré of the flat stack seen along ``P``'s chief ray: the
    plane waves ``2 Re Σ w(|F|) c e^{i2π (F·(s - P) + Σ_l G_l(m_l)·Q_l)}`` (frequencies brought from the eye's frame
    onto the front layer by the closed form's first-order projection, each layer's lattice phase at the foot ``Q_l``
    of the normal, the moiré filter's raised cosine ``w``), summed here in numpy. The route traces every sample's
    phases through the surfaces instead. On axis on a flat panel, and 26° off the normal on the curved one."""
    import equinox as eqx

    from wavemoire.moire.spectrum import lattice

    size, dx = 2e-3, 20e-6
    scene = _panel_scene(sag=sag, window=wm.Window((size, size), dx, center=center))
    result = wm.render_panel(scene, progress=False)
    pp = scene.plan.panel
    geo = panel_module.panel_geometry(pp.shape, pp.eye, pp.depths, np.array([center[1], center[0]]))
    local = eqx.tree_at(lambda s: (s.distance, s.view_angle, s.gaps), pp.local,
                        (jnp.asarray(geo.distance), jnp.asarray(geo.view_angle), jnp.asarray(geo.gaps)))
    closed = eqx.filter_jit(lambda s: (lambda p: (p.frequency, p.component, p.orders))(lattice_spectrum(s)))
    eye_freq, comp, orders = (np.asarray(x) for x in closed(local))  # compiled: eager keeps every intermediate
    projection = np.asarray(lattice(local).projection)
    freq = eye_freq @ np.linalg.inv(projection).T  # the eye's frame -> the front layer's plane
    orders = np.rint(orders).astype(int)
    cut = local.plan.low_frequency
    f = np.hypot(eye_freq[:, 0], eye_freq[:, 1])
    w = 0.5 * (1 + np.cos(np.pi * np.clip((f - 0.8 * cut) / (0.2 * cut), 0, 1)))
    keep = np.nonzero((f < cut) & np.any(orders != 0, axis=1) & (np.abs(comp) * w > 1e-7))[0]
    recips = [np.asarray(local.layers[k].pattern.reciprocal()) for k in local.plan.layers]
    feet = geo.feet
    offset = np.array([sum(recips[l] @ orders[j].reshape(2, 2)[l] @ feet[l] for l in range(2)) for j in keep])
    v, u = result.coordinates()
    vv, uu = np.meshgrid(v - center[0], u - center[1], indexing="ij")
    waves = np.exp(2j * np.pi * (uu[..., None] * freq[keep, 0] + vv[..., None] * freq[keep, 1] + offset))
    ref = 2 * np.real(waves @ (comp[keep] * w[keep]))
    err = rel_l2(result.image, ref)
    theta = math.degrees(result.worst["view_angle"][0])
    print(f"sag {sag * 1e3:g} mm, {theta:.3g} deg off the normal: rel. L2 {err:.2e} against {len(keep)} plane waves")
    assert err < 5e-3, err  # the closed form's first-order perspective over 2 mm; float32 image
    assert result.image.dtype == np.float32
    assert (theta < 1) if sag == 0 else (25 < theta < 27)


@pytest.mark.slow  # 16x the nodes of a 24 x 40 mm region: 35 s (the default run checks the error is reported small)
def test_interpolation_error_is_what_finer_nodes_change():
    """The reported interpolation error bounds the image's change when the nodes are four times denser (the
    converged reference), off the panel's axis where the local view changes fastest (its edge, 27° off)."""
    window = wm.Window((24e-3, 40e-3), 0.1e-3, center=(0.08, 0.14))
    scene = _panel_scene(window=window)
    result = wm.render_panel(scene, progress=False)
    fine = wm.render_panel(scene, spacing=panel_module.NODE_SPACING / 4, progress=False)
    assert fine.visibility.shape[1] > 3 * result.visibility.shape[1] - 3
    err = rel_l2(result.image, fine.image)
    print(f"nodes {result.visibility.shape} against {fine.visibility.shape}: image rel. L2 {err:.2e}, reported "
          f"interpolation error {result.interpolation_error:.2e}")
    assert err <= 3 * result.interpolation_error + 1e-5
    assert 0 < result.interpolation_error < 1e-2
    # The local view: the chief ray's angle to the normal at the worst node, from the eye's position.
    shape, eye = wm.PanelShape(0.33, 0.22, 5e-3), np.array([0.0, 0.0, 0.3])
    p = shape.point(*result.worst["uv"])
    n = shape.frame(p)[2]
    ray = (eye - p) / np.linalg.norm(eye - p)
    assert result.worst["view_angle"][0] == pytest.approx(math.acos(ray @ n), abs=1e-9)
    assert result.worst["distance"] == pytest.approx(np.linalg.norm(eye - p), rel=1e-12)


def test_panel_refusals():
    scene = _panel_scene()
    with pytest.raises(ValueError, match="render: scene: a curved panel has no panel-sized retina: call render_panel"):
        wm.render(scene)
    with pytest.raises(ValueError, match=r"window: the region 40 mm at 160 mm passes the panel's width \(u\)"):
        _panel_scene(window=wm.Window((10e-3, 40e-3), 1e-4, center=(0.0, 0.16)))
    cap = wm.spherical_cap(0.01, 0.5)
    layers = [wm.Layer(l.pattern, l.material, emitter=l.emitter, surface=cap) for l in scene.layers]
    with pytest.raises(ValueError, match="lie on one curved_panel"):
        scene.rebuilt(layers=layers)
    with pytest.raises(ValueError, match="render_panel"):
        wm.visibility(scene)
    with pytest.raises(ValueError, match=r"the panel's 220000x330000 moiré image \(window.dx 1e-06 m over 220 x 330 "
                                         r"mm; a coarser dx or a smaller region fits\) needs about 8[0-9][0-9] GB"):
        _panel_scene(window=wm.Window((0.22, 0.33), 1e-6))
    coarse = _panel_scene(window=wm.Window((10e-3, 10e-3), 0.2e-3))
    with pytest.raises(ValueError, match=r"cutoff 3000 cycles/m is above the image's Nyquist frequency 2500"):
        wm.render_panel(coarse, cutoff=3e3)
    with pytest.raises(ValueError, match=r"cutoff 3000 cycles/m is above the moiré's limit 2878 cycles/m"):
        wm.render_panel(_panel_scene(window=wm.Window((10e-3, 10e-3), 50e-6)), cutoff=3e3)
    assert scene.plan.dx == pytest.approx(1e-4)  # the whole panel: Nyquist 5 cycles/mm above the moiré's limit
    with pytest.raises(ValueError, match="not a panel"):
        wm.render_panel(wm.default_scene().rebuilt(route="lattice"))


def test_cli_renders_a_panel_region(tmp_path):
    from wavemoire.app.cli import main

    text = Path(PANEL).read_text().replace("# [window]", "[window]").replace("# size_mm = [20.0, 20.0]",
                                                                         "size_mm = [16.0, 24.0]")
    text = text.replace("# dx_um = 100.0", "dx_um = 200.0").replace("# center_mm = [0.0, 150.0]",
                                                                    "center_mm = [-90.0, 140.0]")
    path = tmp_path / "panel.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["render", str(path), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(("moire.npz", "moire.png", "visibility.png",
                                                            "summary.json"))
    info = json.loads((out / "summary.json").read_text())
    assert info["image_shape"] == [80, 120] and info["route"] == "lattice (panel)"
    assert any("above the image's Nyquist frequency at its 0.2 mm pitch" in line for line in info["skipped"])
    u, v = info["worst"]["uv"]
    assert 0.128 - 1e-9 <= u <= 0.152 + 1e-9 and -0.098 - 1e-9 <= v <= -0.082 + 1e-9  # a node of the region
    with np.load(out / "moire.npz") as data:
        assert np.all(np.isfinite(data["moire"])) and data["visibility"].shape == tuple(info["nodes"])


@pytest.mark.slow
def test_panel_patch_equals_the_lattice_route():
    """The dense reference near normal incidence: a 2 mm region at the curved panel's centre rendered by the surface
    route (its surfaces cut out with their margins, seen along the region's chief ray, at 11.8 µm with every harmonic
    the pitch carries) against the lattice route at the same band, each relative to its mean over the region.
    Measured 1.5e-2 (4.5e-2 over 1 mm, a region smaller than the strong beats' periods: what is left there is the
    patch's own edges, docs/panel.md). About 5 minutes."""
    from scipy.interpolate import RegularGridInterpolator

    scene = _panel_scene()
    patch, uv, inner = wm.panel_patch(scene, (0.0, 0.0), (2e-3, 2e-3), 11.8e-6)
    assert patch.plan.route == "surface" and patch.band == pytest.approx(37.67e3, rel=1e-3)
    one = 1 + np.asarray(wm.render(patch).moire(), float)[inner]
    dense = one / one.mean() - 1
    sub = uv[inner]
    lo, hi = sub.reshape(-1, 2).min(0), sub.reshape(-1, 2).max(0)
    box, mid = hi - lo + 80e-6, (hi + lo) / 2
    region = scene.rebuilt(window=wm.Window((box[1], box[0]), 20e-6, center=(mid[1], mid[0])), band=patch.band,
                           rtol=1e-3)
    lattice = wm.render_panel(region, progress=False)
    one = 1 + RegularGridInterpolator(lattice.coordinates(), lattice.image.astype(float))(sub[..., ::-1])
    err = rel_l2(dense, one / one.mean() - 1)
    print(f"dense patch against the lattice route: rel. L2 {err:.2e}")
    assert err < 2e-2
