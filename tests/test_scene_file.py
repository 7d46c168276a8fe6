"""Scene files (TOML) and `wavemoire render`: the default scene, unit suffixes, one-line errors naming the key, the
three outputs written atomically, and the moiré the summary predicts against the closed form."""

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

import wavemoire as wm
from wavemoire.app.cli import main
from wavemoire.app import render_job as job
from wavemoire.app.scene_file import SceneFileError, default_scene_text, scene_dict

ROOT = Path(__file__).resolve().parents[1]

GRATINGS = """
[viewer]
distance_mm = 300
[eye]
pupil_mm = 3
[[layer]]
pattern = {{ type = "Lines", pitch_um = {p1} }}
material = {{ type = "Amplitude", transmission = 0.0 }}
gap_mm = 0.5
[[layer]]
emitter = true
pattern = {{ type = "Lines", pitch_um = {p2}, angle_deg = {theta} }}
"""


def same(a, b) -> bool:
    """Two JSON-like values equal, numbers to 1e-12 relative (unit conversions round)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return bool(np.isclose(a, b, rtol=1e-12, atol=0))
    return a == b


def write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_default_scene_is_the_papers_stack():
    scene = wm.default_scene()
    ito, oled = scene.layers
    np.testing.assert_allclose(ito.pattern.pitch, [138e-6, 70e-6], rtol=1e-12)
    np.testing.assert_allclose(oled.pattern.pitch, [162e-6, 174e-6], rtol=1e-12)
    assert oled.emitter and oled.pattern.channels == ("green",) and not ito.emitter
    assert isinstance(ito.material, wm.ThinFilm)
    np.testing.assert_allclose([ito.material.thickness, ito.material.index], [50e-9, 1.9], rtol=1e-12)
    np.testing.assert_allclose(scene.gaps, [0.5e-3], rtol=1e-12)
    np.testing.assert_allclose([scene.distance, scene.eye.pupil_diameter, scene.eye.focus_distance],
                               [0.3, 3e-3, 0.3], rtol=1e-12)
    assert scene.wavelengths == (532e-9,)


def test_readme_shows_the_default_scene_file():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", readme, flags=re.S)
    assert blocks and blocks[0] == default_scene_text()


def test_unit_suffixes_mean_the_same_as_si(tmp_path):
    a = wm.load_scene(write(tmp_path, GRATINGS.format(p1=100, p2=110, theta=30), "a.toml"))
    si = GRATINGS.format(p1=100, p2=110, theta=30).replace("distance_mm = 300", "distance = 0.3").replace(
        "pupil_mm = 3", "pupil = 0.003").replace(
        "pitch_um = 100", "pitch = 1e-4").replace("gap_mm = 0.5", "gap_um = 500").replace(
        "angle_deg = 30", f"angle = {np.pi / 6!r}")
    b = wm.load_scene(write(tmp_path, si, "b.toml"))
    assert same(scene_dict(a), scene_dict(b))
    assert np.isclose(b.layers[1].pattern.angle, np.pi / 6) and np.isclose(a.layers[0].pattern.pitch, 1e-4)


BAD = [  # (edit of the default scene, the words the one-line message must hold)
    (("pitch_um = [138, 70]", "pich_um = [138, 70]"), ["[[layer]] 1 pattern", "unknown key 'pich_um'", "pitch"]),
    (("distance_mm = 300", "distance_mm = \"far\""), ["[viewer]", "'distance_mm' must be a number", "string"]),
    (("pupil_mm = 3.0", "pupil_mm = [3.0]"), ["[eye]", "'pupil_mm' must be a number"]),
    (("emitter = true", "emitter = 1"), ["[[layer]] 2", "'emitter' must be true or false"]),
    (("gap_mm = 0.5", "gap_mm = nan"), ["[[layer]] 1", "'gap_mm' must be finite"]),
    (("thickness_nm = 50", "thickness_nm = inf"), ["[[layer]] 1 material", "'thickness_nm' must be finite"]),
    (("gap_mm = 0.5", "gap_mm = -0.5"), ["[[layer]] 1", "'gap_mm' must be >= 0"]),
    (("wavelengths_nm = [532]", "wavelengths_nm = []"), ["[light]", "'wavelengths_nm' must be a non-empty array"]),
    (("coherence = \"coherent\"", "coherence = \"laser\""), ["[light]", "'coherence' must be one of"]),
    (("realizations = 16", "realizations = 0"), ["[light]", "'realizations' must be an integer >= 1"]),
    (("type = \"ThinFilm\"", "type = \"Glass\""), ["[[layer]] 1 material", "'type' must be one of"]),
    (("[viewer]\ndistance_mm = 300", "[viewer]"), ["[viewer]", "missing required key 'distance'"]),
    (("gap_mm = 0.5", ""), ["[[layer]] 1", "missing required key 'gap'"]),
    (("channels = [\"green\"]", "channels = [\"cyan\"]"), ["[[layer]] 2 pattern", "'channels'"]),
    (("[light]", "[lights]"), ["[lights]", "unknown section"]),
    (("angle_deg = 0.0,", "angle_deg = 0.0, angle = 0.1,"), ["[[layer]] 1 pattern", "'angle' is given twice"]),
    (("# [window]", "[window]\nsize_mm = [2.0, 2.0]\npitch_um = 10.0\n#"), ["[window]", "'pitch_um': the key is now 'dx_um'"]),
]


@pytest.mark.parametrize("edit,words", BAD, ids=[w[1] for _, w in BAD])
def test_bad_scene_files_are_refused_naming_the_key(tmp_path, edit, words):
    text = default_scene_text()
    assert edit[0] in text
    path = write(tmp_path, text.replace(edit[0], edit[1], 1))
    with pytest.raises(SceneFileError) as err:
        wm.load_scene(path)
    message = str(err.value)
    assert "\n" not in message and message.startswith(str(path))
    for w in words:
        assert w in message, message


def test_missing_layers_and_unreadable_files_are_refused(tmp_path):
    text = default_scene_text()
    no_layers = text[:text.index("[[layer]]")]
    with pytest.raises(SceneFileError, match=r"\[\[layer\]\]: missing"):
        wm.load_scene(write(tmp_path, no_layers))
    with pytest.raises(SceneFileError, match="not valid TOML"):
        wm.load_scene(write(tmp_path, "[viewer\n"))
    with pytest.raises(SceneFileError, match="cannot be read"):
        wm.load_scene(tmp_path / "absent.toml")
    only_transmitting = text.replace("emitter = true\n", "")
    with pytest.raises(SceneFileError, match="at least one layer must emit"):
        wm.load_scene(write(tmp_path, only_transmitting))


# --- wavemoire render -----------------------------------------------------------------------------------------


def test_render_without_arguments_writes_the_three_files(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["render"]) == 0
    out = tmp_path / "out"
    assert sorted(os.listdir(out)) == sorted(job.OUTPUTS)  # and no temporary file beside them
    assert sorted(os.listdir(tmp_path)) == ["out"]
    data = np.load(out / "retina.npz")
    scene = wm.default_scene()
    ny, nx = scene.plan.shape
    assert data["intensity"].shape == (1, ny, nx) and np.all(data["intensity"] >= 0)
    np.testing.assert_allclose(data["dx"], scene.plan.dx * wm.DEFAULT_EYE_LENGTH / 0.3, rtol=1e-12)
    np.testing.assert_allclose(data["wavelengths"], [532e-9])
    info = json.loads((out / "summary.json").read_text())
    assert info["scene"] == json.loads(json.dumps(scene_dict(scene)))
    assert info["plan"]["shape"] == [ny, nx] and info["seconds"] > 0
    # The visibility with its error, as the library gives it; the render's band leaves V lower.
    v, e = (float(x) for x in wm.visibility(scene, error=True))
    report = info["visibility"]
    assert report["visibility"] == pytest.approx(v, rel=1e-9) and report["error"] == pytest.approx(e, rel=1e-6)
    assert 0 < report["error"] <= scene.rtol * v and len(report["components"]) == job.COMPONENTS
    # The default render is the lattice route: the closed form's own field, converged (not a band).
    assert report["render"]["route"] == "lattice" and report["render"]["band"] is None
    assert report["render"]["visibility"] == pytest.approx(v, rel=1e-6)
    assert data["moire"].shape == (ny, nx) and abs(float(np.mean(data["moire"]))) < 1e-2
    predicted, measured = info["moire"]["predicted"], info["moire"]["measured"]
    bin_ = 1 / (nx * scene.plan.dx)
    assert abs(1 / predicted["period"] - 1 / measured["period"]) <= bin_ * (1 + 1e-9)
    from skimage import io

    png = io.imread(out / "retina.png")
    assert png.shape == (ny, nx) and png.dtype == np.uint8 and png.max() == 255
    # Upright: the retina inverts, the PNG undoes it (columns reversed; row 0 is +y, as the retina's row 0 sees).
    expected = np.round(255 * np.clip(data["intensity"][0][:, ::-1] / data["intensity"].max(), 0, 1))
    np.testing.assert_array_equal(png, expected.astype(np.uint8))
    assert "measured moiré" in capsys.readouterr().out


@pytest.mark.parametrize("p1,p2,theta", [(100, 110, 0.0), (100, 100, 5.0)])
def test_summary_predicts_the_two_grating_moire(tmp_path, p1, p2, theta):
    path = write(tmp_path, GRATINGS.format(p1=p1, p2=p2, theta=theta))
    assert main(["render", str(path), "--out", str(tmp_path / "r")]) == 0
    info = json.loads((tmp_path / "r" / "summary.json").read_text())
    p1, p2f, th = p1 * 1e-6, p2 * 1e-6 * 0.3 / 0.3005, np.deg2rad(theta)  # the rear grating as projected
    period = p1 * p2f / np.sqrt(p1**2 + p2f**2 - 2 * p1 * p2f * np.cos(th))
    assert np.isclose(info["moire"]["predicted"]["period"], period, rtol=1e-9)
    nx = info["plan"]["shape"][1]
    bin_ = 1 / (nx * info["plan"]["dx"])
    assert abs(1 / info["moire"]["measured"]["period"] - 1 / period) <= np.sqrt(2) * bin_
    # The eye-visible moiré image: its dominant period (the peak of its Hann-windowed spectrum, zero-padded 16x)
    # is the closed-form period within 2 %, and the closed form's strongest component says the same.
    data = np.load(tmp_path / "r" / "retina.npz")
    moire, pitch = data["moire"], float(data["moire_dx"])
    ny, nx = moire.shape
    w = np.outer(np.hanning(ny), np.hanning(nx))
    spec = np.abs(np.fft.fft2(moire * w, s=(16 * ny, 16 * nx)))
    ky, kx = np.meshgrid(np.fft.fftfreq(16 * ny) * 16 * ny, np.fft.fftfreq(16 * nx) * 16 * nx, indexing="ij")
    spec[(np.abs(ky) < 32) & (np.abs(kx) < 32)] = 0  # DC and its leakage (2 bins)
    i, j = np.unravel_index(np.argmax(spec), spec.shape)
    measured = 1 / np.hypot(ky[i, j] / (16 * ny * pitch), kx[i, j] / (16 * nx * pitch))
    assert abs(measured - period) <= 0.02 * period, (measured, period)
    assert abs(info["visibility"]["components"][0]["period"] - period) <= 1e-9 * period
    assert (tmp_path / "r" / "moire.png").is_file()


@pytest.mark.parametrize("edit,key", [
    (("pitch_um = [138, 70]", "pich_um = [138, 70]"), "pich_um"),
    (("distance_mm = 300", "distance_mm = \"far\""), "distance_mm"),
    (("gap_mm = 0.5", "gap_mm = nan"), "gap_mm"),
    (("[[layer]]                  # front", "[[nolayer]]                  # front"), "[nolayer]"),
])
def test_render_refuses_bad_scene_files_in_one_line_and_writes_nothing(tmp_path, capsys, edit, key):
    path = write(tmp_path, default_scene_text().replace(edit[0], edit[1], 1))
    out = tmp_path / "never"
    assert main(["render", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and key in err and err.startswith("wavemoire render: error:")
    assert not out.exists() and sorted(os.listdir(tmp_path)) == ["scene.toml"]


def test_render_refuses_a_missing_layer_section(tmp_path, capsys):
    text = default_scene_text()
    path = write(tmp_path, text[:text.index("[[layer]]")])
    assert main(["render", str(path), "--out", str(tmp_path / "x")]) == 2
    assert "[[layer]]" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_render_refuses_an_output_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("keep")
    assert main(["render", "--out", str(target)]) == 2
    assert "--out must be a folder" in capsys.readouterr().err and target.read_text() == "keep"


def test_an_interrupted_write_leaves_no_partial_output(tmp_path, monkeypatch):
    scene = wm.Scene([wm.Layer(wm.Lines(100e-6), wm.Amplitude(0.5)), wm.Layer(wm.Lines(104e-6), emitter=True)],
                     0.5e-3, wm.Eye(3e-3, 0.3), 0.3)
    retina, seconds = job.run_render(scene, progress=False)
    info = job.summary(scene, retina, seconds)

    def fail(*args, **kwargs):
        raise KeyboardInterrupt

    from skimage import io

    monkeypatch.setattr(io, "imsave", fail)  # the second of the three files
    with pytest.raises(KeyboardInterrupt):
        job.write_outputs(tmp_path / "new", retina, info)
    assert os.listdir(tmp_path) == []  # the new folder never appeared, its staging folder is gone
    existing = tmp_path / "old"
    existing.mkdir()
    (existing / "retina.npz").write_bytes(b"previous")
    with pytest.raises(KeyboardInterrupt):
        job.write_outputs(existing, retina, info)
    assert sorted(os.listdir(existing)) == ["retina.npz"]  # no temporary file left, nothing replaced
    assert (existing / "retina.npz").read_bytes() == b"previous"
    monkeypatch.undo()
    job.write_outputs(existing, retina, info)
    assert sorted(os.listdir(existing)) == sorted(job.OUTPUTS)


def test_curved_tilted_scene_from_a_file(tmp_path):
    import trimesh

    mesh = wm.curved_panel(2e-3, 2e-3, 20e-6, 4, 1)
    mesh.export(tmp_path / "panel.obj")
    text = """
[viewer]
distance_mm = 500
view_angle_deg = [12, 0]
[eye]
pupil_mm = 3
[render]
method = "fft"
line_filter = true
[window]
size_mm = [2.4, 2.4]
dx_um = 10
[[layer]]
pattern = { type = "Lines", pitch_um = 100 }
material = { type = "Amplitude", transmission = [0.0, 0.5] }
surface = { type = "curved_panel", width_mm = 2, height_mm = 2, sag_um = 20, nx = 4 }
gap_mm = 0.5
[[layer]]
emitter = true
pattern = { type = "Lines", pitch_um = 110 }
surface = { type = "mesh", path = "panel.obj" }
"""
    scene = wm.load_scene(write(tmp_path, text))
    assert isinstance(scene.layers[0].surface, wm.Surface) and isinstance(scene.layers[1].surface, wm.Surface)
    np.testing.assert_allclose(scene.view_angle, [np.deg2rad(12), 0.0], rtol=1e-12)
    np.testing.assert_allclose(scene.layers[1].surface.vertices, np.asarray(trimesh.load(tmp_path / "panel.obj",
                                                                                          process=False).vertices))
    assert complex(scene.layers[0].material.value) == 0.5j
    assert scene.plan.route == "surface" and scene.method == "fft" and isinstance(scene.line_filter, wm.LineFilter)
    for edit, words in ((("type = \"mesh\", path = \"panel.obj\"", "type = \"mesh\", path = \"absent.obj\""),
                         ["[[layer]] 2 surface"]),
                        (("sag_um = 20, nx = 4", "sag_um = 20, nx = 0"), ["'nx' must be an integer >= 1"]),
                        (("method = \"fft\"", "method = \"exact\""), ["[render]", "'method' must be one of"])):
        with pytest.raises(SceneFileError) as err:
            wm.load_scene(write(tmp_path, text.replace(*edit)))
        assert all(w in str(err.value) for w in words), str(err.value)
