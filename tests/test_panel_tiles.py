"""The dense route of a curved panel (tiles along their chief rays) and its kernel, the tilted flat stack rendered on
a grid: the kernel against the closed form's plane waves summed in numpy at 25° off axis, its local mean against
the closed form's, its gradient against finite differences (float64 and float32); the chief-ray maps against the
flat panel's homothety; the seams' weights as a partition of unity; the tiles against the lattice route off axis;
a stopped and resumed store against an uninterrupted one, and a store of another scene refused; the command line.

The tiles against the lattice route off axis: a 4 mm region at the corner in notebooks/panel.ipynb (the default
run), the acceptance's 2 x 2 cm sub-panel there in ``test_two_centimetre_sub_panel_equals_the_lattice_route`` (slow),
and four sub-panels and the whole panel in ``benchmarks/panel_dense.py``."""

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from wavemoire.app.scene_file import load_scene
from wavemoire.layers.tilted import tilted_intensity, tilted_mean
from wavemoire.moire import panel_tiles as pt
from wavemoire.moire.spectrum import lattice_spectrum
from wavemoire.retina.view import view_rotation

PANEL = Path(wm.__file__).parent / "scenes" / "panel.toml"
pytestmark = pytest.mark.usefixtures("release_after_each_test")
DX = 6.25e-6


def _taper(f, band):
    t = np.clip((f / band - 0.8) / 0.2, 0.0, 1.0)
    return 0.5 * (1 + np.cos(np.pi * t))


def _rel(a, b):
    a, b = a - a.mean(), b - b.mean()
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.mark.slow  # a 1536² dense grid against a plain-numpy sum of the components: 15 s (the default run compares the
# dense route with the lattice route off-axis in notebooks/panel.ipynb, and checks this stack's gradient below)
def test_tilted_stack_is_the_closed_form_off_axis():
    """25° off the normal (azimuth 17°): the dense kernel's low-passed intensity over the central 2 mm of a 9.6 mm
    grid against the closed form's components summed in plain numpy at their layer-frame frequencies, and its
    local mean (tilted_mean) against the least-squares DC of the grid's intensity under that sum."""
    theta, phi, n, band = 0.44, 0.3, 1536, 71e3
    scene = wm.default_scene().rebuilt(view_angle=(theta, phi), band=band, route="lattice", rtol=1e-2)
    spec = lattice_spectrum(scene, band=band)
    cut = scene.plan.low_frequency
    comp, freq, orders = (np.asarray(x) for x in (spec.component, spec.frequency, spec.orders))
    keep = (np.hypot(freq[:, 0], freq[:, 1]) < cut) & np.any(np.rint(orders) != 0, axis=1)
    rot = np.asarray(view_rotation(jnp.asarray(theta), jnp.asarray(phi)))[:2, :2]
    projection = np.linalg.inv(rot).T
    g_layer = freq[keep] @ np.linalg.inv(projection).T  # the eye-frame frequencies back in the layers' frame
    coef = comp[keep] * _taper(np.hypot(freq[keep, 0], freq[keep, 1]), cut)
    lit = next(i for i, e in enumerate(scene.plan.emitters) if e)
    window = scene.plan.window
    image = np.asarray(jax.jit(lambda s: tilted_intensity(s, lit, (n, n), DX, band, jnp.zeros((2, 2)), window))(
        scene))
    f = np.fft.fftfreq(n, DX)
    grid = np.stack(np.broadcast_arrays(f[None, :], f[:, None]), axis=-1) @ projection.T
    low = np.real(np.fft.ifft2(np.fft.fft2(image) * _taper(np.hypot(grid[..., 0], grid[..., 1]), cut)))
    h = int(1e-3 / DX)
    x = (np.arange(-h, h)) * DX
    X, Y = np.meshgrid(x, x)
    synth = 2 * np.real(np.einsum("c,cyx->yx", coef, np.exp(2j * np.pi * (g_layer[:, 0, None, None] * X
                                                                          + g_layer[:, 1, None, None] * Y))))
    dense = low[n // 2 - h:n // 2 + h, n // 2 - h:n // 2 + h]
    dc = np.sum(dense * (1 + synth)) / np.sum((1 + synth) ** 2)
    err = np.linalg.norm(dense / dc - 1 - synth) / np.linalg.norm(synth)
    print(f"relative L2 {err:.3g}")
    assert err < 2e-2
    assert float(tilted_mean(scene, lit, band, window)) == pytest.approx(dc, rel=1e-4)


def test_tilted_stack_gradient_matches_finite_differences():
    """d/d(gap, θ) of a weighted sum of the kernel's intensity: reverse and forward mode against central finite
    differences in float64; float32's reverse mode against the float64 differences."""
    scene = wm.default_scene().rebuilt(view_angle=(0.3, 0.2), band=20e3, route="lattice")
    lit = next(i for i, e in enumerate(scene.plan.emitters) if e)
    n, dx = 128, 12e-6
    probe = np.cos(np.arange(n) * 0.3)[:, None] * np.sin(np.arange(n) * 0.2 + 0.5)[None, :]

    def loss(params, dtype):
        gap, theta = params[0], params[1]
        s = jax.tree_util.tree_map(lambda a: a.astype(dtype) if eqx.is_inexact_array(a) else a, scene)
        s = eqx.tree_at(lambda s: (s.gaps, s.view_angle), s, (jnp.reshape(gap, (1,)),
                                                              jnp.stack([theta, jnp.asarray(0.2, dtype)])))
        out = tilted_intensity(s, lit, (n, n), dx, 20e3, jnp.zeros((2, 2), dtype), scene.plan.window)
        return jnp.sum(out * jnp.asarray(probe, dtype)) / tilted_mean(s, lit, 20e3, scene.plan.window)

    loss = jax.jit(loss, static_argnums=1)
    p64 = jnp.array([5e-4, 0.3])
    grad = np.asarray(jax.grad(loss)(p64, jnp.float64))
    fwd = np.asarray(jax.jacfwd(loss)(p64, jnp.float64))
    steps = np.array([1e-7, 1e-5])
    fd = np.array([(loss(p64 + s * e, jnp.float64) - loss(p64 - s * e, jnp.float64)) / (2 * s)
                   for s, e in zip(steps, np.eye(2))])
    np.testing.assert_allclose(grad, fd, rtol=1e-5)
    np.testing.assert_allclose(fwd, fd, rtol=1e-5)
    g32 = np.asarray(jax.grad(loss)(p64.astype(jnp.float32), jnp.float32))
    np.testing.assert_allclose(g32, fd, rtol=2e-2)


def test_chief_ray_maps_of_a_flat_panel_are_the_homothety():
    """On a flat panel the chief rays from the eye map the front layer onto the one behind by the homothety about
    the eye's foot, ratio (h + g) / h (h the eye's distance to the front plane), wherever the point is."""
    layers = [wm.Layer(l.pattern, l.material, emitter=l.emitter, surface=wm.curved_panel(0.33, 0.22, 1e-9))
              for l in load_scene(PANEL).layers]
    scene = load_scene(PANEL).rebuilt(layers=layers)
    pp = scene.plan.panel
    for uv in ([0.0, 0.0], [0.15, 0.09], [-0.1, 0.05]):
        maps = pt.chief_ray_maps(pp, np.array(uv))
        np.testing.assert_allclose(maps[0], np.eye(2), atol=1e-9)
        np.testing.assert_allclose(maps[1], (0.3 + 5e-4) / 0.3 * np.eye(2), atol=1e-7)


def test_seam_weights_are_a_partition_of_unity():
    counts, tile, overlap = 5, 64, 16
    total = sum(pt._weights(counts * tile, counts, tile, overlap, r, 0) for r in range(counts))
    np.testing.assert_allclose(total, 1.0, atol=1e-15)
    w = pt._weights(counts * tile, counts, tile, overlap, 2, 0)
    assert np.all(w[:2 * tile - overlap] == 0) and np.all(w[2 * tile + overlap:3 * tile - overlap] == 1)


def _region(v_mm, u_mm, size_mm):
    return load_scene(PANEL).rebuilt(window=wm.Window((size_mm * 1e-3, size_mm * 1e-3), 1e-4,
                                                      center=(v_mm * 1e-3, u_mm * 1e-3)))


def test_stopped_and_resumed_store_is_the_uninterrupted_one(tmp_path):
    region, dx = _region(50, 100, 1), 12.5e-6  # 4 x 4 tiles of 256
    whole = pt.render_panel_tiles(region, tmp_path / "whole", dx=dx, tile=256, progress=False)
    part = pt.render_panel_tiles(region, tmp_path / "part", dx=dx, tile=256, progress=False, stop_after=3)
    assert int(np.sum(part["done"][...])) == 3
    with pytest.raises(ValueError, match="not finished"):
        pt.panel_tiles_moire(region, part, dx=dx, tile=256)
    part = pt.render_panel_tiles(region, tmp_path / "part", dx=dx, tile=256, progress=False)
    for name in ("intensity", "mean", "done"):
        assert np.array_equal(np.asarray(whole[name][...]), np.asarray(part[name][...]))
    other = _region(50, 101, 1)
    with pytest.raises(ValueError, match="different scene"):
        pt.render_panel_tiles(other, tmp_path / "whole", dx=dx, tile=256, progress=False)


def test_refusals():
    with pytest.raises(ValueError, match="not a panel"):
        pt.plan_panel_tiles(wm.default_scene())
    with pytest.raises(ValueError, match="tile must be even"):
        pt.plan_panel_tiles(_region(0, 0, 4), tile=511)
    with pytest.raises(ValueError, match="pupil band"):
        pt.plan_panel_tiles(_region(0, 0, 4), dx=50e-6)
    with pytest.raises(ValueError, match="must divide the moiré image's pitch"):
        pt.plan_panel_tiles(_region(0, 0, 4), dx=6.6e-6)


def test_cli_dense_route(tmp_path, capsys):
    """``wavemoire render panel.toml --dense V,U,SIZE,DX``: the store beside the outputs, the moiré files, and a
    second run resumes the finished store (nothing rendered again, the same image); refusals exit 2 with one line and
    write nothing."""
    import json

    from wavemoire.app.cli import main

    out = tmp_path / "out"
    assert main(["render", str(PANEL), "--dense", "50,100,1,12.5", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["route"].startswith("tiles") and (tmp_path / "out.zarr").is_dir()
    first = np.load(out / "moire.npz")["moire"]
    assert first.shape == (10, 10) and (out / "moire.png").stat().st_size > 0
    assert main(["render", str(PANEL), "--dense", "50,100,1,12.5", "--out", str(out)]) == 0
    assert np.array_equal(np.load(out / "moire.npz")["moire"], first)
    capsys.readouterr()
    bad = tmp_path / "bad"
    assert main(["render", "--dense", "0,0,1,10", "--out", str(bad)]) == 2  # the default scene is not a panel
    assert "--dense renders a panel densely" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["render", str(PANEL), "--dense", "0,0,1", "--out", str(bad)])
    assert exit_.value.code == 2 and "expected 'panel' or V_MM,U_MM,SIZE_MM,DX_UM" in capsys.readouterr().err
    assert main(["render", str(PANEL), "--dense", "0,170,10,10", "--out", str(bad)]) == 2
    assert "passes the panel's width" in capsys.readouterr().err
    assert main(["render", str(PANEL), "--dense", "0,0,1,6.6", "--out", str(bad)]) == 2
    assert "must divide" in capsys.readouterr().err
    assert not bad.exists() and not (tmp_path / "bad.zarr").exists()


@pytest.mark.slow
def test_two_centimetre_sub_panel_equals_the_lattice_route(tmp_path):
    """The acceptance's 2 x 2 cm curved sub-panel at the corner (90, 150) mm: tiles = lattice route to 2e-2."""
    region = _region(90, 150, 20)
    group = pt.render_panel_tiles(region, tmp_path / "store", progress=False)
    dense = pt.panel_tiles_moire(region, group)
    band = pt.plan_panel_tiles(region).band
    lattice = wm.render_panel(region.rebuilt(band=band, rtol=1e-3), progress=False).image
    assert _rel(dense.astype(float), lattice.astype(float)) < 2e-2


def test_a_panel_scene_on_the_tiles_route(tmp_path):
    """``[render] route = "tiles"`` on a panel scene plans its dense route: ``render`` and the flat tiles refuse it
    naming render_panel_tiles, and ``wavemoire render`` runs it (the store beside the outputs)."""
    import json

    from wavemoire.app.cli import main

    text = PANEL.read_text().replace('route = "lattice"', 'route = "tiles"')
    text = text.replace("# [window]", "[window]").replace("# size_mm = [20.0, 20.0]", "size_mm = [1.0, 1.0]")
    text = text.replace("# dx_um = 100.0", "dx_um = 100.0").replace("# center_mm = [0.0, 150.0]",
                                                                    "center_mm = [50.0, 100.0]")
    scene_file = tmp_path / "panel_tiles.toml"
    scene_file.write_text(text)
    scene = load_scene(scene_file)
    assert scene.plan.route == "tiles" and scene.plan.panel is not None
    with pytest.raises(ValueError, match="render_panel_tiles"):
        wm.render(scene)
    with pytest.raises(ValueError, match="render_panel_tiles"):
        wm.render_tiles(scene, tmp_path / "flat")
    assert main(["render", str(scene_file), "--out", str(tmp_path / "out")]) == 0
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["route"].startswith("tiles")
    assert (tmp_path / "out.zarr").is_dir()
