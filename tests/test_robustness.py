"""The scene level under inputs a new user tries (issue 19's probes), as data: each bad input is refused before any
work in one line naming the key, argument or path (exit 2 on the command line), nothing written; values set after a
scene was built, concrete or traced, are refused naming their path in the scene.

The valid but demanding scenes (a viewer at 5 cm, a far defocused eye, a 5 mm ITO pitch, 50 layers, a 30° view and
a flat_rectangle surface under ``ulimit -v``) are the slow suite's: each finishes or is refused up front with the
estimate and what to change."""

import json
import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from wavemoire.app.cli import main
from wavemoire.app.scene_file import default_scene_text

WINDOW = "# [window]"

SCENE_FILES = [  # (id, (old, new) edit of the default scene file, words the one line holds)
    ("distance 1e308", ("distance_mm = 300", "distance_m = 1e308"), ["distance must be at most 1000 m"]),
    ("distance of 400 digits", ("distance_mm = 300", "distance_m = " + "9" * 400), ["'distance_m'", "finite"]),
    ("realizations 1e9", ("realizations = 16", "realizations = 1000000000"), ["realizations", "<= 65536"]),
    ("band 1e9 per mm", (WINDOW, "[window]\nband_per_mm = 1e9\n"), ["harmonic orders", "lower the band",
                                                                     "band_per_mm"]),
    ("band 1e-6 per mm", (WINDOW, "[window]\nband_per_mm = 1e-6\n"), ["keeps no harmonic of layer",
                                                                      "raise the band"]),
    ("subpixel larger than its pitch", ("green_um = [40, 40]", "green_um = [400, 40]"),
     ["green (a subpixel's box)", "no larger than the pitch"]),
    ("mesh path out of the folder", ("gap_mm = 0.5 ", 'surface = { type = "mesh", path = "../../etc/passwd" }\n'
                                                      "gap_mm = 0.5 "), ["[[layer]] 1 surface", "'path'",
                                                                          "leads out of the scene file's folder"]),
    ("negative ITO gap", ("gap_um = 20", "gap_um = -20"), ["[[layer]] 1 pattern", "gap"]),
]


def _write(tmp_path, edit):
    text = default_scene_text()
    assert edit[0] in text
    path = tmp_path / "scene.toml"
    path.write_text(text.replace(edit[0], edit[1], 1))
    return path


def _one_line(capsys, command="render"):
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"wavemoire {command}: error:"), err
    return err


@pytest.mark.parametrize("edit, words", [c[1:] for c in SCENE_FILES], ids=[c[0] for c in SCENE_FILES])
def test_bad_scene_files_are_refused_in_one_line(tmp_path, capsys, edit, words):
    path = _write(tmp_path, edit)
    out = tmp_path / "out"
    assert main(["render", str(path), "--out", str(out)]) == 2
    err = _one_line(capsys)
    for w in words:
        assert w in err, err
    assert sorted(os.listdir(tmp_path)) == ["scene.toml"]


def test_files_that_are_not_scene_files_are_refused_without_reading_them(tmp_path, capsys):
    """/dev/zero never ends and a FIFO blocks: neither is read (a regular file is required), nor one over 1 MiB."""
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * ((1 << 20) + 1))
    for path, words in (("/dev/zero", "not a regular file"), (fifo, "not a regular file"),
                        (big, "more than the 1048576 a scene file may hold")):
        assert main(["render", str(path), "--out", str(tmp_path / "out")]) == 2
        err = _one_line(capsys)
        assert str(path) in err and words in err, err
    assert not (tmp_path / "out").exists()


COMMAND_LINES = [  # (id, argv, words the one line holds)
    ("seed 2**70", ["render", "--seed", str(2**70)], ["--seed", "seed must be an int in [0, "]),
    ("empty --out", ["render", "--out", ""], ["--out must name a folder"]),
    ("sweep focus 0", ["sweep", "--param", "focus=0:0.3:3"], ["sweep: focus = 0.0", "focus_distance"]),
    ("sweep negative gap", ["sweep", "--param", "gaps[0]=-1e-3:1e-3:3"], ["gaps[0] = -0.001", "gaps must be"]),
    ("optimize pitch below its gap", ["optimize", "--param", "layers[0].pattern.pitch[0]", "--bounds", "1e-5:1e-4"],
     ["layers[0].pattern.pitch[0] = 1e-05", "gap must be smaller than the pitch"]),
    ("bounds that begin with a minus sign", ["optimize", "--param", "layers[0].pattern.nope", "--bounds",
                                             "-0.5:0.5"], ["layers[0].pattern.nope"]),
]


def _status(argv) -> int:
    """``main``'s exit status, argparse's refusals (``SystemExit``) included."""
    try:
        return main(argv)
    except SystemExit as stop:
        return stop.code


@pytest.mark.parametrize("argv, words", [c[1:] for c in COMMAND_LINES], ids=[c[0] for c in COMMAND_LINES])
def test_bad_command_lines_are_refused_in_one_line(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    assert _status(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(f"wavemoire {argv[0]}: error:"), err
    for w in words:
        assert w in err, err
    assert os.listdir(tmp_path) == []


@pytest.fixture(scope="module")
def scene():
    return wm.default_scene()


API = [  # (id, call, words of the ValueError)
    ("a billion peaks", lambda s: wm.moire_peaks(s, count=10**9), ["moire_peaks: count must be at most"]),
    ("negative rtol", lambda s: s.rebuilt(rtol=-1.0), ["rtol"]),
    ("a concrete negative gap set after building", lambda s: wm.visibility(eqx.tree_at(
        lambda t: t.gaps, s, jnp.array([-1e-3]))), ["visibility: gaps must be >= 0"]),
    ("a concrete zero film index set after building", lambda s: wm.visibility(eqx.tree_at(
        lambda t: t.layers[0].material.index, s, jnp.array(0.0))), ["visibility: layers[0].material.index must be"]),
]


@pytest.mark.parametrize("call, words", [c[1:] for c in API], ids=[c[0] for c in API])
def test_the_python_api_refuses_in_one_message(scene, call, words):
    with pytest.raises(ValueError) as err:
        call(scene)
    message = str(err.value)
    assert "\n" not in message
    for w in words:
        assert w in message, message


UNTYPED = {  # calls whose arguments break an annotation: what a user gets without the suite's runtime type checker
    "wm.render('default')": "render: scene must be a wavemoire.Scene; got str; load a scene file with "
                            "wavemoire.load_scene(path), or take wavemoire.default_scene()",
    "wm.render(None)": "render: scene must be a wavemoire.Scene; got NoneType",
    "wm.PenTile(channels=None)": "PenTile: channels must be distinct names among ['red', 'green', 'blue']; got None",
}


def test_calls_that_break_an_annotation_get_a_value_error_naming_the_argument():
    script = "import json, wavemoire as wm\nout = {}\n" + "".join(
        f"try:\n    {call}\nexcept ValueError as err:\n    out[{call!r}] = str(err)\n" for call in UNTYPED) + \
        "print(json.dumps(out))"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == UNTYPED, proc.stderr[-2000:]


TRACED = [  # (path, the non-physical value, what the message names)
    ("gaps", lambda s: s.gaps, jnp.array([-1e-3]), "visibility: gaps must be >= 0 (m)"),
    ("distance", lambda s: s.distance, jnp.array(-0.3), "visibility: distance must be > 0"),
    ("film index", lambda s: s.layers[0].material.index, jnp.array(0.0),
     "visibility: layers[0].material.index must be > 0"),
    ("pupil", lambda s: s.eye.pupil_diameter, jnp.array(0.0), "visibility: eye.pupil_diameter must be > 0"),
    ("pattern angle", lambda s: s.layers[0].pattern.angle, jnp.array(jnp.nan),
     "visibility: layers[0].pattern.angle must be finite"),
]


@pytest.mark.parametrize("get, value, words", [c[1:] for c in TRACED], ids=[c[0] for c in TRACED])
def test_a_traced_nonphysical_value_raises_at_run_time_naming_it(scene, get, value, words):
    """``grad`` of the visibility through a parameter no constructor saw: the run raises naming the parameter (it
    returned -6724 at a negative gap, NaN at distance -0.3 or a film index 0)."""
    def v(x):
        return wm.visibility(eqx.tree_at(get, scene, x))

    grad = eqx.filter_jit(jax.grad(v))
    assert np.all(np.isfinite(np.asarray(grad(get(scene)))))  # the check passes valid values
    with pytest.raises(eqx.EquinoxRuntimeError) as err:  # under jit (eqx.filter_jit: its errors are readable): at run time
        jax.block_until_ready(grad(value))
    assert words in str(err.value) and "a traced value (checked at run time)" in str(err.value), str(err.value)
    with pytest.raises(ValueError) as err:  # eagerly: the value is known when the check is traced
        jax.grad(v)(value)
    assert words in str(err.value) and "got " + repr(np.asarray(value).tolist()) in str(err.value), str(err.value)


def test_one_run_time_check_of_a_traced_scene_names_the_value_that_failed(scene):
    """A scene traced whole (every value a tracer) has its limits checked by one run-time check, not one a value:
    its message names the value outside its limit wherever it is in the scene, and the first (in the scene's
    order: the scene's own values, the eye's, each layer's) where several are."""
    run = eqx.filter_jit(wm.visibility)
    assert np.isfinite(float(run(scene)))
    index, distance = TRACED[2], TRACED[1]
    for cases, words in (([index], index[3]), ([distance], distance[3]), ([index, distance], distance[3])):
        bad = eqx.tree_at(lambda s: [get(s) for _, get, _, _ in cases], scene, [value for _, _, value, _ in cases])
        with pytest.raises(eqx.EquinoxRuntimeError) as err:
            jax.block_until_ready(run(bad))
        assert words in str(err.value), str(err.value)
        others = [c[3] for c in TRACED if c[3] != words]
        assert not any(w in str(err.value) for w in others), str(err.value)


def test_the_command_line_prints_one_line_for_an_unexpected_error(tmp_path, capsys, monkeypatch):
    """Never a traceback: an error the code did not foresee is one line naming its type, exit 1."""
    import wavemoire.app.cli as cli

    def broken(args):
        raise OverflowError("math range error")

    monkeypatch.setattr(cli, "_render", broken)
    monkeypatch.delenv("WAVEMOIRE_TRACEBACK", raising=False)
    assert main(["render", "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert err == ("wavemoire render: internal error: OverflowError: math range error; please report it "
                   "(WAVEMOIRE_TRACEBACK=1 shows the traceback)")


def test_a_stack_whose_beats_all_miss_the_pupil_says_so():
    """Crossed gratings of 10 and 10.5 µm: every combination of two layers' orders (m/p1, n/p2) on orthogonal axes
    is at least 95 cycles/mm from DC, ten times the 3 mm pupil's 9.4 cycles/mm cutoff at 0.3 m: V is exactly 0, and
    a warning says that nothing reaches the pupil (it said nothing)."""
    layers = [wm.Layer(wm.Lines(10e-6), wm.Amplitude(0.0)), wm.Layer(wm.Lines(10.5e-6, np.pi / 2), emitter=True)]
    scene = wm.Scene(layers, [0.5e-3], wm.Eye(3e-3, 0.3), 0.3)
    assert 1 / 10.5e-6 > 10 * 3e-3 / (2 * 532e-9 * 0.3)
    with pytest.warns(wm.SamplingWarning, match="no moiré component of this stack reaches the pupil"):
        value = wm.visibility(scene)
    assert float(value) == 0.0


# --- valid but demanding scenes (slow) ------------------------------------------------------------------------

def _layers50() -> str:
    """49 ITO films 10 µm apart, their pitches and angles all different, over a PenTile."""
    text = default_scene_text()
    head, oled = text[:text.index("[[layer]]")], text[text.rindex("[[layer]]"):]
    films = "".join(f'[[layer]]\npattern = {{ type = "ITOMesh", pitch_um = [{138 + i}, 70], angle_deg = {0.5 * i}, '
                    f'gap_um = 20 }}\nmaterial = {{ type = "ThinFilm", thickness_nm = 50, index = 1.9 }}\n'
                    f"gap_mm = 0.01\n" for i in range(49))
    return head + films + oled


def _edited(*edits):
    text = default_scene_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new, 1)
    return text


VALID = [  # (id, scene text, ulimit -v in kB or None, what a refusal must say (None: it must finish))
    ("viewer at 5 cm", _edited(("distance_mm = 300", "distance_mm = 50"), ("focus_mm = 300", "focus_mm = 50")),
     None, None),
    ("viewer at 10 m focused at 0.3 m", _edited(("distance_mm = 300", "distance_mm = 10000")), None, None),
    ("50 layers", _layers50(), None, ["needs about", "GB", "fewer layers"]),
    ("30 degrees under ulimit -v 8G", _edited(("distance_mm = 300", "distance_mm = 300\nview_angle_deg = [30, 0]")),
     8_000_000, ["needs about", "GB", "ulimit -v"]),
    ("flat_rectangle under ulimit -v 8G", _edited(("gap_mm = 0.5 ", 'surface = { type = "flat_rectangle", '
                                                                    'width_mm = 2, height_mm = 2 }\ngap_mm = 0.5 ')),
     8_000_000, ["needs about", "GB", "ulimit -v"]),
]


def _strict_json(text):
    def refuse(constant):
        raise AssertionError(f"summary.json holds {constant}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.slow
@pytest.mark.parametrize("text, ulimit, refusal", [c[1:] for c in VALID], ids=[c[0] for c in VALID])
def test_valid_scenes_finish_or_are_refused_up_front(tmp_path, text, ulimit, refusal):
    """No abort, no traceback, no hang: a finished render (its summary.json strict JSON), or a one-line refusal with
    the estimate and what to change (under ``ulimit -v``: the compiled render's memory plan, checked before it
    runs; it aborted with std::bad_alloc)."""
    scene = tmp_path / "scene.toml"
    scene.write_text(text)
    command = f"{sys.executable} -m wavemoire render {scene} --out {tmp_path / 'out'}"
    if ulimit is not None:
        command = f"ulimit -v {ulimit} && {command}"
    proc = subprocess.run(["bash", "-c", command], capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert "Traceback" not in proc.stderr and "bad_alloc" not in proc.stderr, proc.stderr[-3000:]
    if proc.returncode == 0:
        assert refusal is None or ulimit is not None, proc.stdout[-2000:]
        summary = _strict_json((tmp_path / "out" / "summary.json").read_text())
        assert summary["scene"]
    else:
        assert refusal is not None and proc.returncode == 2, proc.stderr[-3000:]
        line = [x for x in proc.stderr.splitlines() if x.startswith("wavemoire render:")]
        assert len(line) == 1 and all(w in line[0] for w in refusal), proc.stderr[-3000:]
        assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_5_mm_ito_pitch_is_planned(tmp_path):
    """The 5 mm pitch stalled the scene's construction for 49 s (a search of both lattices per beat); the beats now
    come from lattice arithmetic (4.4 s here). The planned window holds the slowest strong beat's periods, capped at
    4096 samples with a warning. Its render (lattice route, the 72.6 mm window widened by the moiré filter's reach)
    takes 6.7 min and 12.6 GB here (benchmarks/results/robustness.md): too long for a test."""
    path = tmp_path / "scene.toml"
    path.write_text(_edited(("pitch_um = [138, 70]", "pitch_um = [5000, 5000]")))
    with pytest.warns(wm.SamplingWarning, match="capped"):
        scene = wm.load_scene(path)
    assert scene.plan.route == "lattice" and scene.plan.beats and scene.plan.shape == (4096, 4096)


def test_no_output_holds_nan_or_infinity(tmp_path):
    """An array that is not finite is refused naming it before anything is written (a render's), or written as 0
    beside a boolean mask (a sweep's failed case: one bad case does not end a sweep)."""
    from wavemoire.app.io import npz_writer, write_folder

    bad = {"intensity": np.array([1.0, np.nan, np.inf]), "dx": 1e-5}
    with pytest.raises(ValueError, match="retina.npz: intensity holds 2 values that are not finite"):
        write_folder(tmp_path / "out", {"retina.npz": npz_writer(bad, "retina.npz")})
    assert os.listdir(tmp_path) == []
    write_folder(tmp_path / "out", {"sweep.npz": npz_writer(bad, "sweep.npz", failed_as_mask=True)})
    with np.load(tmp_path / "out" / "sweep.npz") as data:
        assert np.all(np.isfinite(data["intensity"])) and data["intensity"].tolist() == [1.0, 0.0, 0.0]
        assert data["intensity_failed"].tolist() == [False, True, True]


def test_the_lattice_synthesis_estimates_its_memory_before_it_allocates(scene, monkeypatch):
    """The lattice route's phase tables grow with its plane waves times the samples (a 5 mm ITO pitch: 2e4 waves on
    13,120 samples a side, 12.6 GB); they are estimated while the render is traced, and refused with what to
    change. The closed form's own selection is built (and checked) first, then the limit lowered to 1 MB."""
    from wavemoire.moire.selection import selection

    selection(scene)
    monkeypatch.setenv("WAVEMOIRE_MEMORY_LIMIT", "1e6")
    with pytest.raises(ValueError, match=r"render: the lattice route's \d+ plane waves on \d+ x \d+ samples .* "
                                         r"give a smaller window"):
        wm.render(scene)
