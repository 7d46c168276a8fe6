"""Sweeps (issue 10): one compiled program for a batch equal to a Python loop, sharded over 4 host devices equal to
one device, and two processes on loopback (jax.distributed, gloo) equal to one process; the optimizer's starts and
result codes."""

import functools
import json
import os
import textwrap
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from wavemoire.optimizer.paths import parse_path
from wavemoire.optimizer import sweep as sweep_module
from helpers import free_port, run_processes
from scenes import two_gratings

pytestmark = pytest.mark.usefixtures("release_after_each_test")

ROOT = Path(__file__).resolve().parents[1]
THETA = np.radians(np.linspace(0.0, 30.0, 32))
PHI = 0.3


@pytest.mark.slow  # 30 s; the sharded sweep below checks the values against one device in the default run
def test_a_sweep_of_32_viewing_angles_compiles_once_and_equals_a_loop():
    scene = wm.default_scene()
    angles = np.stack([THETA, np.full_like(THETA, PHI)], axis=-1)
    with pytest.MonkeyPatch.context() as mp:  # four chunks, one program: the evaluation is traced once
        mp.setattr(sweep_module, "_quantity", eqx.debug.assert_max_traces(sweep_module._quantity, max_traces=1))
        v, info = wm.sweep(scene, view_angle=angles, chunk=8, info=True)
    assert info.chunks == 4
    assert v.shape == (32,)
    # The loop evaluates the scene as the sweep prepares it (one selection of harmonics serving every angle) ...
    same = sweep_module.widen(scene, [(parse_path("test", scene, "view_angle"), angles)])
    loop = np.array([float(wm.visibility(eqx.tree_at(lambda s: s.view_angle, same, jnp.asarray([t, PHI]))))
                     for t in THETA])
    np.testing.assert_allclose(v, loop, rtol=1e-6)
    # ... and the scene's own selection, made at θ = 0, agrees within its tolerance.
    plain = np.array([float(wm.visibility(eqx.tree_at(lambda s: s.view_angle, scene, jnp.asarray([t, PHI]))))
                      for t in THETA[::8]])
    np.testing.assert_allclose(v[::8], plain, rtol=scene.rtol)
    assert np.ptp(v) > 0.01 * np.mean(v)  # the viewing angle matters
    # Axes combine as an outer product, their shapes leading; θ alone keeps the scene's azimuth.
    focus = np.array([0.25, 0.3])
    grid = wm.sweep(scene, view_angle=THETA[:3], focus=focus)
    assert grid.shape == (3, 2)
    ref = float(wm.visibility(eqx.tree_at(lambda s: (s.view_angle, s.eye.focus_distance), scene,
                                          (jnp.asarray([THETA[2], 0.0]), jnp.asarray(0.25)))))
    assert abs(grid[2, 0] - ref) <= scene.rtol * ref
    peaks = wm.sweep(scene, quantity="peaks", focus=focus)
    assert peaks["frequency"].shape == (2, 8, 2) and peaks["visibility"].shape == (2, 8)
    same = sweep_module.widen(scene, [(parse_path("test", scene, "focus"), focus)])
    listed = wm.moire_peaks(eqx.tree_at(lambda s: s.eye.focus_distance, same, jnp.asarray(0.25)))
    np.testing.assert_allclose(peaks["visibility"][0], [p.visibility for p in listed], rtol=1e-6)


def test_a_retina_sweep_over_a_parameter():
    scene = wm.Scene([wm.Layer(wm.Lines(100e-6), wm.Amplitude(0.5)), wm.Layer(wm.Lines(104e-6), emitter=True)],
                     0.5e-3, wm.Eye(3e-3, 0.3), 0.3, window=wm.Window((1e-3, 2e-3), 10e-6))
    offsets = np.array([0.0, 10e-6, 25e-6])
    images = wm.sweep(scene, quantity="retina", **{"layers[0].pattern.offset": offsets})
    assert images.shape == (3, 1) + scene.plan.shape
    one = wm.render(eqx.tree_at(lambda s: s.layers[0].pattern.offset, scene, jnp.asarray(25e-6))).intensity
    np.testing.assert_allclose(images[2], np.asarray(one), rtol=1e-9, atol=1e-12 * float(one.max()))


def test_sweep_refusals():
    scene = wm.default_scene()
    cases = [
        (dict(view_angle=np.array([0.1, 2.0])), "view_angle"),
        (dict(**{"layers[0].pattern.pich": np.ones(3)}), "pich"),
        (dict(**{"layers[0].pattern.pitch": np.ones(3)}), "shape (N, 2)"),
        (dict(focus=np.array([])), "focus"),
        (dict(), "at least one axis"),
    ]
    for kwargs, words in cases:
        with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
            wm.sweep(scene, **kwargs)
    with pytest.raises(ValueError, match="quantity"):
        wm.sweep(scene, quantity="colour", focus=np.array([0.3]))
    with pytest.raises(ValueError, match="route='surface'"):
        wm.sweep(scene.rebuilt(route="plane"), quantity="retina", view_angle=np.array([0.1]))


# --- Devices and hosts -----------------------------------------------------------------------------------------


SCRIPT = textwrap.dedent("""
    import json, os, sys
    import numpy as np
    import jax
    jax.config.update("jax_enable_x64", True)
    if {processes} > 1:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
        jax.distributed.initialize("127.0.0.1:{port}", num_processes={processes}, process_id=int(sys.argv[1]))
    import wavemoire as wm
    sys.path.insert(0, "tests")
    from scenes import two_gratings
    theta = np.radians(np.linspace(0.0, 30.0, 32))
    angles = np.stack([theta, np.full_like(theta, {phi})], axis=-1)
    v, info = wm.sweep(two_gratings(*{gratings}), view_angle=angles, chunk=8, info=True)
    out = {{"v": v.tolist(), "devices": list(info.devices), "shards": [list(s) for s in info.shard_devices],
           "processes": info.processes, "local": jax.local_device_count()}}
    with open(sys.argv[2], "w") as fh:
        json.dump(out, fh)
""")


def _run(tmp_path, devices, processes):
    port = free_port() if processes > 1 else 0
    script = tmp_path / "sweep_script.py"
    script.write_text(SCRIPT.format(processes=processes, port=port, phi=PHI, gratings=GRATINGS))
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={devices}".strip()
    run_processes([[script, i, tmp_path / f"out{i}.json"] for i in range(processes)], cwd=ROOT,
                  env_extra={"XLA_FLAGS": flags}, timeout=240)
    return [json.loads((tmp_path / f"out{i}.json").read_text()) for i in range(processes)]


GRATINGS = (100e-6, 104e-6, 0.05)
"""``scenes.two_gratings`` of the engine tests: what is tested is the sharding and gathering, so the scene that
compiles fastest."""


@functools.cache
def _reference():
    angles = np.stack([THETA, np.full_like(THETA, PHI)], axis=-1)
    return wm.sweep(two_gratings(*GRATINGS), view_angle=angles, chunk=8)


def test_the_sharded_sweep_on_four_devices_equals_one_device(tmp_path):
    (out,) = _run(tmp_path, devices=4, processes=1)
    assert out["devices"] == [0, 1, 2, 3]
    assert all(shard == [0, 1, 2, 3] for shard in out["shards"])  # every chunk's result lies on the 4 devices
    np.testing.assert_allclose(out["v"], _reference(), rtol=1e-6)


@pytest.mark.slow  # two more interpreters and a gloo handshake; the sharded engine is the test above's
def test_two_processes_on_loopback_gather_the_one_process_sweep(tmp_path):
    outs = _run(tmp_path, devices=2, processes=2)
    ref = _reference()
    for out in outs:
        assert out["processes"] == 2 and out["local"] == 2 and len(out["devices"]) == 4
        assert all(len(shard) == 4 for shard in out["shards"])  # each chunk spans both hosts' devices
        np.testing.assert_allclose(out["v"], ref, rtol=1e-6)
