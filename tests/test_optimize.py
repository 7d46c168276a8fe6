"""Optimisation of the ITO (issue 10): bounded multi-start BFGS ends at a minimum of the swept landscape, lowers the
visibility, keeps every start's result code (one failing start does not end the batch); the command line."""

import json
import os

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import wavemoire as wm
from scenes import stack
from wavemoire.app import cli
from wavemoire.app import optimize_job as job
from wavemoire.optimizer.paths import parse_path

# Each test compiles its own scenes: the worker held 1.5 GB by the module's end without this.
pytestmark = pytest.mark.usefixtures("release_after_each_test")

PITCH_ANGLE = (["layers[0].pattern.pitch[0]", "layers[0].pattern.pitch[1]", "layers[0].pattern.angle"],
               [(40e-6, 200e-6), (30e-6, 150e-6), (0.0, np.pi / 4)])


# The tests here share their compiled programs (the same scene, parameter and solver settings: one compilation of
# the vmapped BFGS serves the library call, the command line and the interrupted run); conftest drops them after
# the module.
ANGLE = ["layers[0].pattern.angle"]
SETTINGS = dict(starts=3, grid=32, max_steps=30)  # the converged V ripples over the angle every ~0.03 rad
CLI_SETTINGS = ["--grid", "32", "--starts", "3", "--max-steps", "30"]


def _is_landscape_minimum(design, landscape_axes, landscape):
    """The optimum is no higher than the landscape's cells within one sweep step of it."""
    idx = [int(np.argmin(np.abs(a - x))) for a, x in zip(landscape_axes, design.value)]
    around = landscape[tuple(slice(max(0, i - 1), i + 2) for i in idx)]
    return design.visibility_after <= around.min() * (1 + 1e-9), idx


def _design_landscape(design, path, values):
    """The design's own objective (its scene, planned and selected at the optimum) over ``values`` of one path."""
    p = parse_path("test", design.scene, path, scalar=True)
    f = eqx.filter_jit(jax.vmap(lambda v, s: wm.visibility(p.set(s, v)), in_axes=(0, None)))
    return np.asarray(f(jnp.asarray(values), design.scene))


def _gratings():
    """Two gratings, the front one's angle free: the default run's optimisation (seconds to compile)."""
    return stack([wm.Layer(wm.Lines(100e-6, angle=0.1), wm.Amplitude(0.5)),
                  wm.Layer(wm.Lines(104e-6), emitter=True)])


# The same two gratings as a scene file, for the command line (which then reuses the programs compiled above).
GRATINGS_FILE = """
[viewer]
distance_mm = 300
[eye]
pupil_mm = 3
[[layer]]
pattern = { type = "Lines", pitch_um = 100, angle_rad = 0.1 }
material = { type = "Amplitude", transmission = 0.5 }
gap_mm = 0.5
[[layer]]
emitter = true
pattern = { type = "Lines", pitch_um = 104 }
"""


def _gratings_file(tmp_path):
    path = tmp_path / "gratings.toml"
    path.write_text(GRATINGS_FILE)
    return str(path)


@pytest.mark.parametrize("make", [_gratings, pytest.param(wm.default_scene, marks=pytest.mark.slow)],
                         ids=["gratings", "default"])
def test_optimising_the_angle_ends_at_the_landscape_minimum(make):
    """The optimum (polished on the scene planned at it) is the minimum of its own objective over a fine sweep of
    the angle; the library's sweep of the starting scene (one selection for the whole range, made to rtol 1e-2 of
    the starting scene's V, so about 2.4x coarser relative to these V, 2.4x lower on the default stack) agrees
    within 5 %. The default stack's case (the paper's ITO over PenTile) is slow: the notebook optimize_ito.ipynb
    checks the same on it in the default run (two parameters, the optimum no higher than a swept landscape)."""
    scene = make()
    design = wm.optimize(scene, ANGLE, [(0.0, 0.8)], **SETTINGS)
    fine = np.linspace(0.0, 0.8, 81)  # the swept landscape, 10 mrad steps
    landscape = _design_landscape(design, ANGLE[0], fine)
    assert wm.sweep(scene, **{ANGLE[0]: fine}).min() == pytest.approx(landscape.min(), rel=5e-2)
    ok, idx = _is_landscape_minimum(design, [fine], landscape)
    print(f"angle {design.value[0]:.5f} rad: V {design.visibility_before:.4f} -> {design.visibility_after:.4f}; "
          f"fine landscape min {landscape.min():.4f} at {fine[np.argmin(landscape)]:.4f}; starts "
          f"{design.starts['result']}")
    assert ok
    # The global minimum of the fine sweep, up to the tolerance that ranks nearly equal minima (the converged V
    # ripples: minima 0.03 rad apart within 0.2 % of each other; the coarse stage ranks them at the starting
    # scene's rtol).
    assert design.visibility_after <= landscape.min() * (1 + scene.rtol)
    assert design.visibility_after < design.visibility_before
    assert design.trajectory.shape[1] == 1 and np.all((design.trajectory >= 0) & (design.trajectory <= 0.8))
    # It says why it stopped: its optimality residual is at most 1e-3, or it sits on a bound with the gradient
    # pushing outwards; the summary carries both.
    assert design.stopped == "optimal" and design.optimality <= 1e-3
    for name, side in design.active:
        assert name == ANGLE[0] and design.value[0] == (0.0 if side == "lower" else 0.8)
    summary = design.summary()
    assert summary["optimality"] == design.optimality and summary["stopped"] == "optimal"
    assert len(summary["starts"]["optimality"]) == len(summary["starts"]["result"])
    # The optimum scene holds the optimum, and its visibility is the one reported.
    assert abs(float(design.scene.layers[0].pattern.angle) - design.value[0]) <= 1e-12
    assert abs(float(wm.visibility(design.scene)) - design.visibility_after) <= 1e-9 * design.visibility_after


def test_a_start_that_fails_does_not_end_the_batch():
    """Two BFGS steps cannot converge: every start reports `nonlinear_max_steps_reached` (throw=False), none
    raises, and the best of them is still returned (two gratings: the result codes do not depend on the stack)."""
    design = wm.optimize(_gratings(), ANGLE, [(0.0, 0.8)], starts=2, grid=8, max_steps=2)
    assert set(design.starts["result"]) == {"nonlinear_max_steps_reached"}
    assert design.visibility_after == np.min(design.starts["visibility"])


def test_an_optimum_whose_own_selection_does_not_fit_is_reselected_coarser_with_a_warning(monkeypatch):
    """The optimum's own selection at the tolerance scaled to its value is refused for memory (every selection
    tighter than the starting scene's is made to look too large): optimize relaxes it to the scene's rtol, says so
    with the figure, and still reports the visibility of the scene it returns."""
    from wavemoire.moire import selection as selection_module

    scene = _gratings()
    start_tau = scene.rtol * selection_module.TAU_PER_RTOL
    real = selection_module.Selection.work_bytes
    monkeypatch.setattr(selection_module, "_CACHE", {})
    monkeypatch.setattr(selection_module.Selection, "work_bytes",
                        lambda self, itemsize=16: 1e30 if self.tau < 0.999 * start_tau else real(self, itemsize))
    with pytest.warns(UserWarning, match="does not fit.*made at rtol"):
        # Bounds of their own: a compiled program of another test would not build (nor check) a selection.
        design = wm.optimize(scene, ANGLE, [(0.0, 0.7)], starts=2, grid=8, max_steps=2)
    assert design.visibility_after < design.visibility_before  # the scaled tolerance was tighter than rtol
    assert design.scene.rtol == scene.rtol
    assert abs(float(wm.visibility(design.scene)) - design.visibility_after) <= 1e-9 * design.visibility_after


def test_optimize_refusals():
    scene = wm.default_scene()
    for params, bounds, words in [
        (["layers[0].pattern.pitch"], [(1e-5, 2e-5)], "holds 2 numbers"),
        (["layers[0].pattern.angel"], [(0, 1)], "angel"),
        (["layers[0].pattern.angle"], [(1.0, 0.5)], "lo < hi"),
        (["layers[0].pattern.angle"], [(0, 1), (0, 2)], "one \\(lo, hi\\) per parameter"),
        ([], [], "at least one"),
    ]:
        with pytest.raises(ValueError, match=words):
            wm.optimize(scene, params, bounds)


@pytest.mark.slow
def test_the_readme_optimisation_reaches_the_constrained_optimum_of_the_converged_visibility():
    """The README's optimisation (px 40-200 µm, py 30-150 µm, angle 0-45°, 8 starts) at the converged default: the
    optimum is no higher than the lowest cell of a dense 16³ sweep of the same box, its visibility re-evaluated
    with a 100x tighter tolerance is within 2e-2 of what the design reports, its optimality residual is at most
    1e-3, and where the lowest cell lies on (the cell next to) a bound, the optimum is on that bound."""
    scene = wm.default_scene()
    params, bounds = PITCH_ANGLE
    design = wm.optimize(scene, params, bounds, starts=8)
    print(f"V {design.visibility_before:.4f} -> {design.visibility_after:.4f} ({design.improvement:.1f}x) at "
          f"{design.value}; optimality {design.optimality:.2e} ({design.stopped}), active {design.active}; BFGS "
          f"{design.starts['result']}")
    n = 16
    axes = [lo + (np.arange(n) + 0.5) / n * (hi - lo) for lo, hi in bounds]
    dense = wm.sweep(scene, **dict(zip(params, axes)))
    print(f"dense 16^3 sweep: lowest {dense.min():.4f} at cell {np.unravel_index(np.argmin(dense), dense.shape)}")
    assert design.visibility_after <= dense.min()
    tight = design.scene.reselected(rtol=1e-4)  # the same plan (window), 100x tighter
    assert abs(float(wm.visibility(tight)) - design.visibility_after) <= 2e-2 * design.visibility_after
    assert design.optimality <= 1e-3 and design.stopped == "optimal"
    # Where the dense sweep's lowest cell lies next to a bound, the bound face there is no lower than the optimum
    # (the design's own objective): an optimum that belongs on the bound is on it.
    cell = np.unravel_index(np.argmin(dense), dense.shape)
    for i, (name, (lo, hi)) in enumerate(zip(params, bounds)):
        if cell[i] in (0, n - 1):
            face = lo if cell[i] == 0 else hi
            on_face = float(wm.visibility(parse_path("test", design.scene, name, scalar=True).set(design.scene, face)))
            print(f"{name} = {face:g} (bound face next to the lowest cell): V {on_face:.4f}")
            assert design.visibility_after <= on_face * (1 + 1e-9) or (name, "lower" if face == lo else "upper") \
                in design.active


# --- The command line ------------------------------------------------------------------------------------------


def test_sweep_command_on_the_default_scene(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert cli.main(["sweep", "--angles", "0:20:5", "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == sorted(job.SWEEP_OUTPUTS)
    summary = json.loads((out / "summary.json").read_text())
    data = np.load(out / "sweep.npz")
    scene = wm.default_scene()
    ref = [float(wm.visibility(eqx.tree_at(lambda s: s.view_angle, scene, jnp.asarray([t, 0.0]))))
           for t in np.radians(np.linspace(0, 20, 5))]
    # The sweep keeps one selection of harmonics for all its scenes (the union of theirs): the components the others
    # add lie at the soft pupil's edge, so the values agree to 3e-5, far inside the estimated error (1.7e-3).
    np.testing.assert_allclose(data["visibility"], ref, rtol=1e-4)
    assert summary["visibility_min"] == pytest.approx(min(ref), rel=1e-4)
    assert "visibility" in capsys.readouterr().out
    # A parameter axis and focus, two axes: a 2D landscape.
    out2 = tmp_path / "grid"
    assert cli.main(["sweep", "--focus", "0.25:0.35:3", "--param", "layers[0].pattern.angle=0:0.2:4",
                     "--out", str(out2)]) == 0
    assert np.load(out2 / "sweep.npz")["visibility"].shape == (3, 4)


def test_optimize_command_on_a_scene_file(tmp_path, capsys):
    """``wavemoire optimize SCENE``: the three outputs, a lower visibility, and a design that an independent
    evaluation (a selection made at it, a 10x tighter tolerance) confirms within 2e-2; the optimum on its bound is
    reported as active."""
    out = tmp_path / "opt"
    scene_file = _gratings_file(tmp_path)
    assert cli.main(["optimize", scene_file, "--param", "layers[0].pattern.angle", "--bounds", "0:0.8",
                     *CLI_SETTINGS, "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == sorted(job.OPTIMIZE_OUTPUTS)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["visibility_after"] < summary["visibility_before"]
    optimum = eqx.tree_at(lambda s: s.layers[0].pattern.angle, wm.load_scene(scene_file),
                          jnp.asarray(summary["value"][0])).reselected(rtol=1e-3)
    check = float(wm.visibility(optimum))
    assert check == pytest.approx(summary["visibility_after"], rel=2e-2)
    # The error estimate is reported (zero here: every harmonic of the two gratings that reaches the eye is kept).
    assert summary["optimality"] <= 1e-3 and summary["stopped"] == "optimal" and summary["visibility_error"] >= 0
    # V falls to the bound 0.8 rad (the gratings' landscape test): the summary says the bound is active.
    assert summary["active_bounds"] == [["layers[0].pattern.angle", "upper"]]
    assert "x lower" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["sweep", "--angles", "0:10:0"], "--angles"),
    (["sweep", "--angles", "a:10:3"], "--angles"),
    (["sweep", "--param", "layers[0].pattern.pich=0:1:3"], "pich"),
    (["sweep", "--param", "layers[0].pattern.angle"], "--param"),
    (["sweep"], "at least one axis"),
    (["optimize", "--param", "layers[0].pattern.angle", "--bounds", "0.8:0"], "--bounds"),
    (["optimize", "--param", "layers[0].pattern.angle", "--bounds", "x:1"], "--bounds"),
    (["optimize", "--param", "layers[9].pattern.angle", "--bounds", "0:1"], "layers"),
    (["optimize", "--param", "layers[0].pattern.angle"], "--bounds"),
    (["optimize", "--param", "layers[0].pattern.angle", "--bounds", "0:1", "--starts", "zero"], "--starts"),
])
def test_bad_arguments_exit_non_zero_in_one_line_and_write_nothing(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    try:
        code = cli.main(argv + ["--out", str(out)])
    except SystemExit as stop:  # argparse's own refusals
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert not out.exists() and os.listdir(tmp_path) == []


def test_an_interrupted_run_leaves_no_partial_output(tmp_path, monkeypatch):
    import matplotlib.figure

    def fail(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", fail)  # the second of the three files
    scene_dir = tmp_path / "scene"
    scene_dir.mkdir()
    scene_file = _gratings_file(scene_dir)
    for argv, name in ((["sweep", "--angles", "0:10:5"], "sweep"),
                       (["optimize", scene_file, "--param", "layers[0].pattern.angle", "--bounds", "0:0.8",
                         *CLI_SETTINGS, "--no-images"], "opt")):
        with pytest.raises(KeyboardInterrupt):
            cli.main(argv + ["--out", str(tmp_path / name)])
        assert sorted(os.listdir(tmp_path)) == ["scene"]  # no folder, no staging folder
    existing = tmp_path / "old"
    existing.mkdir()
    (existing / "summary.json").write_text("previous")
    with pytest.raises(KeyboardInterrupt):
        cli.main(["sweep", "--angles", "0:10:5", "--out", str(existing)])
    assert os.listdir(existing) == ["summary.json"] and (existing / "summary.json").read_text() == "previous"


def test_projected_newton_ends_on_the_bound_where_the_constrained_minimum_lies():
    """A convex quadratic whose unconstrained minimum lies outside the box: the constrained minimum (a brute-force
    grid in numpy, then its KKT conditions) is on the face y0 = 1; the polish ends there, with a residual below
    1e-3 and that bound active, with the exact Hessian given and with its default (central differences of the
    gradient). An interior minimum is found with no bound active."""
    from wavemoire.optimizer.optimize import projected_newton

    a = np.array([[2.0, 0.6], [0.6, 1.0]])
    centre = np.array([1.4, 0.3])

    def value(y):
        d = np.asarray(y) - centre
        return 1.0 + d @ a @ d

    def model(y):
        d = np.asarray(y) - centre
        return 1.0 + d @ a @ d, 2 * a @ d

    g = np.linspace(0, 1, 2001)
    yy = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1)
    d = yy - centre
    grid = 1.0 + np.einsum("...i,ij,...j->...", d, a, d)
    ref = yy[np.unravel_index(np.argmin(grid), grid.shape)]
    for hessian in (lambda y: 2 * a, None):
        y, v, residual, active, iterates, stopped = projected_newton(model, value, np.array([0.2, 0.9]),
                                                                     hessian=hessian)
        assert stopped == "optimal" and residual <= 1e-3
        assert y[0] == 1.0 and list(active) == [1, 0]
        assert np.all(np.abs(y - ref) <= 1e-3) and v <= grid.min() + 1e-12
        grad = 2 * a @ (y - centre)
        assert grad[0] < 0 and abs(grad[1]) <= 1e-3 * v  # KKT: pushing out of the upper face, stationary along it
    inner = np.array([0.4, 0.7])
    y, v, residual, active, _, stopped = projected_newton(
        lambda q: (1.0 + (q - inner) @ a @ (q - inner), 2 * a @ (q - inner)),
        lambda q: 1.0 + (q - inner) @ a @ (q - inner), np.array([0.9, 0.1]))
    assert stopped == "optimal" and np.allclose(y, inner, atol=1e-9) and not np.any(active)


def test_the_polish_s_difference_hessian_is_the_analytic_hessian_inside_and_on_a_bound():
    """``f = exp(y0 + 2 y1) + sin(3 y0) y1²`` on the unit box: the central differences of its exact gradient (with
    the step the polish uses in float64, eps^(1/3)) against the Hessian written out by hand, inside the box
    (error O(step²)) and on a bound (one-sided, O(step)); the gradient is called 2 d times."""
    from wavemoire.optimizer.optimize import difference_hessian

    calls = []

    def gradient(y):
        calls.append(1)
        e = np.exp(y[0] + 2 * y[1])
        return np.array([e + 3 * np.cos(3 * y[0]) * y[1] ** 2, 2 * e + 2 * np.sin(3 * y[0]) * y[1]])

    def exact(y):
        e = np.exp(y[0] + 2 * y[1])
        off = 2 * e + 6 * np.cos(3 * y[0]) * y[1]
        return np.array([[e - 9 * np.sin(3 * y[0]) * y[1] ** 2, off], [off, 4 * e + 2 * np.sin(3 * y[0])]])

    step = np.finfo(np.float64).eps ** (1 / 3)
    for y, tol in ((np.array([0.3, 0.6]), 1e-8), (np.array([1.0, 0.0]), 1e-4)):
        calls.clear()
        h = difference_hessian(gradient, y, step)
        assert len(calls) == 4 and np.array_equal(h, h.T)
        np.testing.assert_allclose(h, exact(y), rtol=tol, atol=tol * np.abs(exact(y)).max())


