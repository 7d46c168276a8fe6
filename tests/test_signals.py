"""SIGINT and SIGTERM stop a command at once (``wavemoire.app.signals``): one line on stderr, exit 130 / 143, an
existing output folder exactly as it was, no staging folder or temporary file left; a SIGKILLed run's staging folder
is removed by the next run. Each case runs the real command in a subprocess.

Two cases send the signal at a chosen moment from inside the process (a driver around the command): when JAX starts
its first compilation (``jax_log_compiles``), and after the first output file is written into the staging folder.
The slow suite SIGKILLs a write and runs again (the removal of a dead process's staging folder, tested in the
default run by tests/test_parameter_paths.py, here end to end) and sends SIGINT from outside at random moments of ``render``, ``sweep`` and ``optimize``, ten
times each."""

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from wavemoire.app.scene_file import default_scene_text

OLD = {"retina.png": b"old png", "summary.json": b'{"old": true}\n', "keep.txt": b"a file of the user's"}

DRIVER = textwrap.dedent("""
    import logging, os, signal, sys, time
    mode, sig = sys.argv[1], getattr(signal, sys.argv[2])
    if mode == "compile":  # the signal as JAX begins its first compilation
        import jax

        class Hook(logging.Handler):
            def emit(self, record):
                if record.getMessage().startswith("Compiling"):
                    os.kill(os.getpid(), sig)
        logging.getLogger("jax").addHandler(Hook())
        logging.getLogger("jax").propagate = False
        jax.config.update("jax_log_compiles", True)
    elif mode == "write":  # the signal after the first file is in the staging folder
        import wavemoire.app.render_job as job
        write_folder = job.write_folder

        def slow(out, writers):
            def first(writer):
                def run(path):
                    writer(path)
                    os.kill(os.getpid(), sig)
                    time.sleep(30)
                return run
            name = next(iter(writers))
            return write_folder(out, {**writers, name: first(writers[name])})
        job.write_folder = slow
    from wavemoire.app.cli import run
    sys.argv = ["wavemoire", *sys.argv[3:]]
    sys.exit(run())
""")


def small_scene(tmp_path) -> Path:
    """The default stack on a small window (a render of a few seconds)."""
    text = default_scene_text().replace("# [window]", "[window]\nsize_mm = [0.8, 0.8]\ndx_um = 10.0\n")
    path = tmp_path / "small.toml"
    path.write_text(text)
    return path


def existing_output(tmp_path) -> Path:
    out = tmp_path / "out"
    out.mkdir()
    for name, data in OLD.items():
        (out / name).write_bytes(data)
    return out


def leftovers(tmp_path) -> list[str]:
    """Staging folders and temporary files anywhere under ``tmp_path``."""
    return [str(p) for p in tmp_path.rglob(".*") if ".staging-" in p.name or p.name.startswith(".retina")
            or p.name.startswith(".summary")]


def assert_stopped(proc, tmp_path, out, signum):
    lines = proc.stderr.strip().splitlines()
    name = signal.Signals(signum).name
    assert proc.returncode == 128 + signum, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "Segmentation" not in proc.stderr, proc.stderr[-2000:]
    ours = [line for line in lines if line.startswith("wavemoire")]
    assert ours == [f"wavemoire render: stopped by {name}; nothing was written (an existing output is as it was)"], \
        proc.stderr[-2000:]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == OLD
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("mode, sig", [("compile", signal.SIGINT), ("write", signal.SIGTERM)])
def test_a_signal_stops_the_command_in_one_line_leaving_the_output(tmp_path, mode, sig):
    scene, out = small_scene(tmp_path), existing_output(tmp_path)
    proc = subprocess.run([sys.executable, "-c", DRIVER, mode, signal.Signals(sig).name, "render", str(scene),
                           "--out", str(out)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert_stopped(proc, tmp_path, out, sig)


LATE = textwrap.dedent("""
    import atexit, sys, time
    def late():  # registered before the guard, so run after its exit callback: the last moments of the process
        print("finished", flush=True)
        time.sleep(1.0)
    atexit.register(late)
    from wavemoire.app import signals
    signals.install("render")
    sys.exit(3)
""")


def test_a_signal_after_the_command_has_finished_leaves_its_exit_status(tmp_path):
    """SIGINT in the last moments of a complete run (Python's finalization puts back the default action of a
    handled signal: it killed a finished sweep with status -2) changes nothing: the status is the command's own
    and nothing is printed."""
    proc = subprocess.Popen([sys.executable, "-c", LATE], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    assert proc.stdout.readline().strip() == "finished"
    for _ in range(40):  # across the last second of the callback and the interpreter's teardown after it
        if proc.poll() is not None:
            break
        proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 3, err[-2000:]
    assert "stopped by" not in err and "Traceback" not in err, err[-2000:]


@pytest.mark.slow
def test_a_killed_runs_staging_folder_is_removed_by_the_next_run(tmp_path):
    """SIGKILL in the write (no chance to clean up) leaves a staging folder; the next run removes it and writes the
    output whole."""
    scene, out = small_scene(tmp_path), existing_output(tmp_path)
    driver = DRIVER.replace("os.kill(os.getpid(), sig)", "os.kill(os.getpid(), signal.SIGKILL)")
    proc = subprocess.run([sys.executable, "-c", driver, "write", "SIGINT", "render", str(scene), "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == -signal.SIGKILL
    assert len([p for p in out.glob(".out.staging-*")]) == 1  # what SIGKILL leaves
    assert {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")} == OLD
    proc = subprocess.run([sys.executable, "-m", "wavemoire", "render", str(scene), "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert leftovers(tmp_path) == []
    assert json.loads((out / "summary.json").read_text())["scene"]
    assert (out / "keep.txt").read_bytes() == OLD["keep.txt"]


COMMANDS = {
    "render": lambda scene, out: ["render", str(scene), "--out", str(out)],
    "sweep": lambda scene, out: ["sweep", str(scene), "--angles", "0:20:6", "--out", str(out)],
    "optimize": lambda scene, out: ["optimize", str(scene), "--param", "layers[0].pattern.angle", "--bounds",
                                    "0:0.3", "--grid", "6", "--starts", "2", "--max-steps", "8", "--out", str(out)],
}


@pytest.mark.slow
@pytest.mark.parametrize("command", list(COMMANDS))
def test_sigint_at_random_moments_always_stops_cleanly(tmp_path, command):
    """Ten SIGINTs from outside at random moments of a run (uniform over its undisturbed duration): each run stops
    at once with 130 and the old folder, or had already finished (0) with the new one whole; never a segfault, a
    traceback or a partial file."""
    scene = small_scene(tmp_path)
    argv = [sys.executable, "-m", "wavemoire", *COMMANDS[command](scene, tmp_path / "probe")]
    t0 = time.perf_counter()
    subprocess.run(argv, capture_output=True, timeout=600, check=True, cwd=tmp_path)
    duration = time.perf_counter() - t0
    rng = random.Random(19)
    stopped = 0
    for trial in range(10):
        out = tmp_path / f"out{trial}"
        out.mkdir()
        (out / "keep.txt").write_bytes(OLD["keep.txt"])
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        proc = subprocess.Popen([*argv[:-1], str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=tmp_path)
        time.sleep(rng.uniform(0.2, 0.9 * duration))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode in (0, 130), err[-2000:]
        assert "Traceback" not in err and "Segmentation" not in err, err[-2000:]
        last = err.strip().splitlines()[-1] if err.strip() else ""
        if proc.returncode == 130 and "nothing was written" in last:  # stopped before the write: the old folder
            stopped += 1
            assert last.startswith(f"wavemoire {command}: stopped by SIGINT"), err[-2000:]
            assert {p.name: p.read_bytes() for p in out.iterdir()} == before
        else:  # finished, or stopped after its outputs were renamed into place: the new folder, whole
            assert proc.returncode == 0 or last == (f"wavemoire {command}: stopped by SIGINT; {out} written whole "
                                                    f"before it"), err[-2000:]
            assert json.loads((out / "summary.json").read_text())
        assert leftovers(tmp_path) == []
    assert stopped >= 5  # most moments fall inside the run
