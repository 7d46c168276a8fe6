"""A flat panel rendered tile by tile (``wavemoire/layers/tiles.py``): the tiles are the samples of one window over
the whole panel (overlap-save with the linear eye), an interrupted or killed run resumes to the same bytes, a store
of another scene is refused, and two processes on loopback (jax.distributed) write the one-process store."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import wavemoire as wm
from helpers import free_port, rel_l2, run_processes
from wavemoire.layers.tiles import plan_tiles, render_tiles

ROOT = Path(__file__).resolve().parents[1]
DX = 8e-6


def panel(n, center=(1e-3, -2e-3), route="plane", **changes):
    """The default stack (PenTile under ITO, 0.5 mm apart) on an ``n x n`` window at 8 µm off the axis."""
    return wm.default_scene().rebuilt(window=wm.Window((n * DX, n * DX), DX, center=center), route=route,
                                      **changes)


def _chunks(path):
    """Every file of a store, relative path -> bytes."""
    out = {}
    for folder, _, files in os.walk(path):
        for name in files:
            full = os.path.join(folder, name)
            out[os.path.relpath(full, path)] = Path(full).read_bytes()
    return out


def test_tiles_are_the_samples_of_one_window_over_the_panel(tmp_path):
    # 4 x 4 tiles of 64 samples (the last row and column cut at the panel's edge: 250 = 3 x 64 + 58) against one
    # render of the 2 mm window: the same samples, edges included, to float32 rounding.
    scene = panel(250)
    whole = np.asarray(wm.render(scene).intensity)
    tp = plan_tiles(scene, 64)
    assert tp.counts == (4, 4) and tp.channels == (0,)
    group = render_tiles(scene, tmp_path / "store", tile=64, progress=False)
    tiled = np.asarray(group["intensity"][...])
    assert tiled.shape == (1, 250, 250) and bool(np.all(group["done"][...]))
    err = rel_l2(tiled[0], whole[0])
    print(f"tiled (4 x 4) against one window: rel. L2 {err:.1e}")
    assert err <= 1e-5


@pytest.mark.slow  # a 2 x 2 cm window in one piece: 2500^2 samples and its margin, about 1 GB of work arrays
def test_a_two_centimetre_panel_tiled_equals_one_window(tmp_path):
    n = 2500
    scene = panel(n, center=(0.0, 0.0))
    whole = np.asarray(wm.render(scene).intensity[0])
    group = render_tiles(scene, tmp_path / "store", tile=500, progress=False)
    tiled = np.asarray(group["intensity"][0])
    m = scene.plan.margin
    err = rel_l2(tiled[m:-m, m:-m], whole[m:-m, m:-m])
    print(f"2 x 2 cm, 5 x 5 tiles against one window: rel. L2 {err:.1e} away from the outer edge, "
          f"{rel_l2(tiled, whole):.1e} in all")
    assert err <= 1e-4


def test_an_interrupted_run_resumes_to_the_same_bytes(tmp_path):
    scene = panel(192)
    render_tiles(scene, tmp_path / "whole", tile=64, progress=False)
    part = render_tiles(scene, tmp_path / "resumed", tile=64, progress=False, stop_after=4)
    assert int(np.sum(part["done"][...])) == 4
    with pytest.raises(ValueError, match="resume=True"):
        render_tiles(scene, tmp_path / "resumed", tile=64, progress=False, resume=False)
    render_tiles(scene, tmp_path / "resumed", tile=64, progress=False)
    assert _chunks(tmp_path / "resumed") == _chunks(tmp_path / "whole")


KILLED = textwrap.dedent("""
    import sys
    import jax
    jax.config.update("jax_enable_x64", True)  # as the suite (conftest.py): the same scene, so the same store
    sys.path.insert(0, "tests")
    from test_tiles import panel
    from wavemoire.layers.tiles import render_tiles
    render_tiles(panel(256), sys.argv[1], tile=32, progress=False)
""")


def test_a_killed_run_resumes_to_the_same_bytes(tmp_path):
    # SIGKILL while tiles are being written (after the first few are flagged done), then resume here.
    scene = panel(256)
    script = tmp_path / "killed.py"
    script.write_text(KILLED)
    store = tmp_path / "killed"
    log = tmp_path / "killed.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, str(script), str(store)], cwd=ROOT, stdout=out,
                                stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            done = store / "done" / "c"
            if done.exists() and sum(len(files) for _, _, files in os.walk(done)) >= 3:
                break
            time.sleep(0.05)
        assert proc.poll() is None, log.read_text()[-3000:]
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        proc.kill()
    import zarr

    flags = np.asarray(zarr.open_group(store, mode="r")["done"][...])
    print(f"killed with {int(flags.sum())} of {flags.size} tiles done")
    assert 0 < flags.sum() < flags.size
    render_tiles(scene, store, tile=32, progress=False)
    render_tiles(scene, tmp_path / "whole", tile=32, progress=False)
    assert _chunks(store) == _chunks(tmp_path / "whole")


def test_a_store_of_another_scene_or_tiling_is_refused(tmp_path):
    scene = panel(128)
    render_tiles(scene, tmp_path / "store", tile=64, progress=False)
    moved = panel(128, center=(1e-3, -1.9e-3))
    with pytest.raises(ValueError, match="made for a different scene"):
        render_tiles(moved, tmp_path / "store", tile=64, progress=False)
    with pytest.raises(ValueError, match="made for a different tiling"):
        render_tiles(scene, tmp_path / "store", tile=32, progress=False)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("not a store")
    with pytest.raises(ValueError, match="not a tiled render's store"):
        render_tiles(scene, tmp_path / "other", tile=64, progress=False)


def test_scenes_that_cannot_be_tiled_exactly_are_refused(tmp_path):
    sharp = wm.default_scene()
    sharp = sharp.rebuilt(eye=wm.Eye(sharp.eye.pupil_diameter, sharp.eye.focus_distance, pupil_edge=0.0),
                          window=wm.Window((128 * DX, 128 * DX), DX), route="plane")
    with pytest.raises(ValueError, match="pupil_edge"):
        plan_tiles(sharp, 64)
    with pytest.warns(wm.SamplingWarning, match="does not tile"):
        periodic = wm.default_scene().rebuilt(window=wm.Window((128 * DX, 128 * DX), DX, periodic=True),
                                              route="plane")
    with pytest.raises(ValueError, match="periodic"):
        plan_tiles(periodic, 64)
    with pytest.raises(ValueError, match="route"):
        plan_tiles(wm.default_scene(), 64)
    with pytest.raises(ValueError, match="tile must be even"):
        plan_tiles(panel(128), 63)
    # A 40 x 40 cm panel at 8 µm (50,000^2 samples): the tiles route plans it one tile at a time, but a tile of
    # 30,000^2 does not fit in memory, and an 8 m panel (10^6 samples a side, 4000 GB) not on this disk.
    big = panel(50_000, route="tiles")
    assert plan_tiles(big).counts == (49, 49)
    with pytest.raises(ValueError, match="a 30000x30000 render of 2 layers needs about .* GB, more than"):
        plan_tiles(big, 30_000)
    with pytest.raises(ValueError, match=r"the store \(1 channel\(s\) of 1000000 x 1000000 float32\) needs "
                                         r"about 4000 GB on disk"):
        render_tiles(panel(1_000_000, route="tiles"), tmp_path / "huge", progress=False)
    with pytest.raises(ValueError, match="render_tiles"):
        wm.render(panel(128, route="tiles"))
    assert not os.listdir(tmp_path)  # nothing written


LOOPBACK = textwrap.dedent("""
    import sys
    import jax
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize("127.0.0.1:{port}", num_processes=2, process_id=int(sys.argv[1]))
    sys.path.insert(0, "tests")
    from test_tiles import panel
    from wavemoire.layers.tiles import render_tiles
    render_tiles(panel(192), sys.argv[2], tile=64, progress=False)
""")


@pytest.mark.slow  # two more interpreters and a gloo handshake
def test_two_processes_on_loopback_write_the_one_process_store(tmp_path):
    script = tmp_path / "loopback.py"
    script.write_text(LOOPBACK.format(port=free_port()))
    store = tmp_path / "two"
    run_processes([[script, i, store] for i in range(2)], cwd=ROOT)
    render_tiles(panel(192), tmp_path / "one", tile=64, progress=False)
    assert _chunks(store) == _chunks(tmp_path / "one")
    print(json.dumps({"tiles": 9, "processes": 2}))
