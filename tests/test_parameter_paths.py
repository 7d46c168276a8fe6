"""Values that enter a built scene by a parameter path (``sweep`` axes, ``optimize`` bounds, ``--param``,
``--bounds``) are set with ``eqx.tree_at``, which runs no constructor: they are checked against the constructors'
own limits before any work, the path and the value named with the constructor's reason. Cases as data.

Also the predicted beats' pair of layers, recorded as the beats are made (no search), against a plain-numpy search
of the layers' harmonics."""

import os
from pathlib import Path

import numpy as np
import pytest

import wavemoire as wm

REFUSED = [  # (path, values, the constructor's reason)
    ("layers[0].pattern.gap", [1e-5, 2e-4], "ITOMesh: gap must be smaller than the pitch"),
    ("layers[0].pattern.pitch[0]", [1e-5, 1e-4], "ITOMesh: gap must be smaller than the pitch"),
    ("layers[0].pattern.pitch[1]", [-7e-5, 7e-5], "ITOMesh: pitch"),
    ("gaps[0]", [-1e-3, 1e-3], "Scene: gaps must be finite and >= 0"),
    ("distance", [0.0, 0.3], "Scene: distance must be finite and > 0"),
    ("eye.pupil_diameter", [0.0, 3e-3], "Eye: pupil_diameter must be finite and > 0"),
    ("focus", [-0.3, 0.3], "Eye: focus_distance"),
    ("theta", [0.1, 2.0], "Scene: view_angle θ must lie in [0, π/2)"),
    ("layers[0].material.index", [0.0, 1.9], "ThinFilm: index"),
]


@pytest.fixture(scope="module")
def scene():
    return wm.default_scene()


@pytest.mark.parametrize("path, values, reason", REFUSED, ids=[c[0] for c in REFUSED])
def test_sweep_refuses_what_the_constructors_refuse(scene, path, values, reason):
    with pytest.raises(ValueError) as err:
        wm.sweep(scene, **{path: np.array(values)})
    message = str(err.value)
    assert message.startswith(f"sweep: {path} = ") and reason in message, message


@pytest.mark.parametrize("path, values, reason", [c for c in REFUSED if c[0] != "theta"],
                         ids=[c[0] for c in REFUSED if c[0] != "theta"])
def test_optimize_refuses_bounds_the_constructors_refuse(scene, path, values, reason):
    with pytest.raises(ValueError) as err:
        wm.optimize(scene, [path], [tuple(values)])
    message = str(err.value)
    assert message.startswith(f"optimize: {path} = ") and reason in message, message


def test_values_inside_the_limits_are_accepted(scene):
    """The check refuses nothing the constructors accept: a valid sweep runs (two values, the closed form)."""
    out = wm.sweep(scene, **{"layers[0].pattern.gap": np.array([1e-5, 3e-5])})
    assert np.shape(out) == (2,) and np.all(np.isfinite(np.asarray(out)))


def test_predicted_beats_name_the_pair_that_makes_them():
    """Three layers (two gratings in front of an emitting grating): each predicted beat's recorded pair of layers
    has harmonics that sum to its frequency, and no other pair's product of coefficients is larger."""
    from wavemoire.moire.beats import LayerSpectrum, predicted_beats

    rng = np.random.default_rng(3)

    def grating(period, angle, orders=4):
        k = np.arange(-orders, orders + 1)
        direction = np.array([np.cos(angle), np.sin(angle)])
        g = k[:, None] * direction[None] / period
        h = rng.uniform(0.2, 1.0, len(k)) * np.exp(1j * rng.uniform(0, 2 * np.pi, len(k)))
        h[orders] = 1.0
        return g, h

    layers = []
    for (period, angle), z, emitter in zip([(100e-6, 0.0), (104e-6, 0.05), (97e-6, -0.04)], [0.0, 3e-4, 6e-4],
                                           [False, False, True]):
        g, h = grating(period, angle)
        layers.append(LayerSpectrum(g, h, emitter, z, 1.0))
    beats = predicted_beats(layers, 532e-9, 2e3, pupil_cutoff=1e4)
    assert beats
    for beat in beats:
        f = np.asarray(beat.frequency)
        best, pair = -1.0, None
        for a in range(3):
            for b in range(a + 1, 3):
                d = layers[a].g[:, None] + layers[b].g[None] - f
                hit = np.linalg.norm(d, axis=-1) <= 1e-6 * np.linalg.norm(f)
                if np.any(hit):
                    w = np.max(np.abs(layers[a].h[:, None] * layers[b].h[None])[hit])
                    if w > best:
                        best, pair = w, (a, b)
        assert tuple(beat.layers) == pair


def test_json_outputs_never_hold_nan_or_infinity():
    """A summary holding NaN or an infinity is refused naming the key (nothing is written, the folder's files go
    together); a sweep's failed cases are written as null."""
    import json

    from wavemoire.app.io import json_text

    with pytest.raises(ValueError, match=r"summary.json: moire.components\[1\].period is inf, not a finite number"):
        json_text({"moire": {"components": [{"period": 1.0}, {"period": float("inf")}]}})
    assert json.loads(json_text({"starts": [1.0, float("nan")]}, failed_as_null=True)) == {"starts": [1.0, None]}


def test_a_far_viewer_is_planned(tmp_path):
    """The viewer at 10 m, focused there: every layer's pixels lie past the pupil (the band holds no harmonic of
    either), yet the scene renders, its summary is JSON and its moiré is there (it was V = 0: the closed form
    examined harmonics only to 64x the pupil's cutoff) (the moiré limit from the lattices themselves: half the
    PenTile's fundamental 1 / 174 µm seen on the front plane, as at 0.3 m)."""
    import json

    from wavemoire.app.cli import main

    text = (Path(wm.__file__).parent / "scenes" / "default.toml").read_text()
    text = text.replace("distance_mm = 300", "distance_mm = 10000").replace("focus_mm = 300", "focus_mm = 10000")
    scene_file = tmp_path / "far.toml"
    scene_file.write_text(text)
    scene = wm.load_scene(scene_file)
    assert scene.plan.low_frequency == pytest.approx(0.5 / 174e-6 * (10 + 5e-4) / 10, rel=1e-6)
    assert main(["render", str(scene_file), "--out", str(tmp_path / "out")]) == 0
    json.loads((tmp_path / "out" / "summary.json").read_text())  # strict JSON: no Infinity, no NaN
    # The beats still reach its pupil (0.28 cycles/mm): the two layers' high harmonics pair below it. The strongest
    # is the near viewer's beat moved by the perspective (the rear layer's scale L/R), a contrast of the same order.
    far = max(wm.moire_peaks(scene, count=4), key=lambda c: c.contrast)
    near = max(wm.moire_peaks(wm.default_scene(), count=4), key=lambda c: c.contrast)
    assert float(wm.visibility(scene)) > 0
    assert 0.5 * near.contrast < far.contrast < 1.5 * near.contrast


def test_a_killed_runs_staging_folder_is_removed_by_the_next_run(tmp_path):
    """A staging folder whose process is gone (SIGKILL mid-write) is removed by the next write; one of a live
    process is left alone; the output is written whole."""
    import subprocess
    import sys

    from wavemoire.app.io import write_folder

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".out.staging-{int(dead.stdout)}-abc123"
    stale.mkdir()
    (stale / "retina.npz").write_bytes(b"partial")
    live = tmp_path / f".out.staging-{os.getppid()}-xyz789"
    live.mkdir()
    write_folder(tmp_path / "out", {"a.txt": lambda p: p.write_text("done\n")})
    assert not stale.exists() and live.exists()
    assert (tmp_path / "out" / "a.txt").read_text() == "done\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["out", live.name])
