"""`wavemoire demo` (the propagation demo) writes its PNG atomically and its checks agree with the closed forms;
the main job, `wavemoire render`, is tested in test_scene_file.py."""

import os

import numpy as np
import pytest
from skimage import io

from wavemoire.app.io import atomic_path
from wavemoire.app.cli import main


def test_demo_writes_a_png_and_its_checks_match_closed_forms(tmp_path, capsys, monkeypatch):
    import wavemoire.app.demo as demo

    results = []
    run = demo.run_demo
    monkeypatch.setattr(demo, "run_demo", lambda *a, **k: results.append(run(*a, **k)) or results[-1])
    out = tmp_path / "sub" / "demo.png"
    assert main(["demo", "--out", str(out), "--n", "256"]) == 0
    img = io.imread(out)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
    assert sorted(os.listdir(out.parent)) == ["demo.png"]  # no temporary file left behind
    assert "Airy first zero" in capsys.readouterr().out
    res = results[-1]
    zero, ref, _ = res.checks["Airy first zero"]
    assert abs(zero - ref) <= 0.1 * 2.5 * 0.6e-3 / 256  # a tenth of the sample pitch
    talbot, _, _ = res.checks["Talbot self-image (rel. L2 of intensity)"]
    assert talbot <= 1e-5  # float32


def test_demo_small_grids_that_used_to_crash(tmp_path, monkeypatch):
    # --n 64..140 crashed: the demo's lens chirp is aliased outside the pupil (where the field is zero) below 141,
    # and its fixed 4 µm pitch put the 0.5 mm aperture outside a small window. At n = 64 the Airy radius is only 1.4
    # focal-plane samples; the linearly interpolated zero crossing is still within half a sample of 1.2197 λf/D.
    import wavemoire.app.demo as demo

    results = {}
    run = demo.run_demo
    monkeypatch.setattr(demo, "run_demo", lambda n, **k: results.setdefault(n, run(n, **k)))
    for n in (64, 100):
        out = tmp_path / f"demo{n}.png"
        assert main(["demo", "--out", str(out), "--n", str(n)]) == 0 and out.exists()
    res = results[64]
    zero, ref, _ = res.checks["Airy first zero"]
    assert abs(zero - ref) <= 0.5 * 2.5 * 0.6e-3 / 64
    energy, ref_energy, _ = res.checks["energy in window after 2 cm"]
    assert abs(energy - ref_energy) <= 1e-3 * ref_energy


def test_bad_grid_size_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["demo", "--n", "12"])
    assert "grid size must be an int in [64, 8192]" in capsys.readouterr().err


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "x.txt"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert not target.exists() and os.listdir(tmp_path) == []
    np.testing.assert_equal(len(os.listdir(tmp_path)), 0)
