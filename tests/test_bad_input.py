"""Bad input is refused with a ValueError that names the parameter, before any heavy work.

Each case is a call and the message it must raise. Cases marked with a parameter name pass a value that also
violates that parameter's annotation: under jaxtyping's runtime checker (how the suite runs) the checker refuses
them first with a TypeCheckError naming the parameter, so ``test_annotation_violations_are_value_errors_unchecked``
runs those cases again in a fresh interpreter without the checker, where the library's own ValueError must come.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import trimesh
from helpers import refused

import wavemoire as wm

HERE = Path(__file__).parent
U = np.ones((32, 32), np.complex128)
TRI3 = np.array([[0.0, 0.0, 0.0], [10e-6, 0.0, 0.0], [0.0, 10e-6, 1e-6]])
UV = np.array([[0.0, 0.0], [10e-6, 0.0], [0.0, 10e-6]])
GRID = np.zeros((4, 4))
DE = wm.DEFAULT_EYE_LENGTH


def faces():
    return wm.face_arrays(wm.flat_rectangle(1e-3, 1e-3, 2, 2))[0]


def mesh_file(tmp: Path, name: str, text: bytes) -> str:
    path = tmp / name
    path.write_bytes(text)
    return str(path)


def cdfr(**kw):
    args = dict(u=U, dx=5e-6, wavelength=550e-9, distance=0.3, eye_length=DE, focal_length=0.0157,
                pupil_diameter=None)
    args.update(kw)
    u = args.pop("u")
    return wm.cdfr(u, args.pop("dx"), **args, check=False)


# (id, call(tmp_path), regex, parameter whose annotation the input violates or None)
CASES = [
    # --- silent NaN or nonsense before ---
    ("facet-nan-fx", lambda t: wm.facet_spectrum(TRI3, np.nan, 0.0, 5e-7), r"facet_spectrum: fx must be finite", None),
    ("facet-inf-fy", lambda t: wm.facet_spectrum(TRI3, 0.0, np.inf, 5e-7), r"facet_spectrum: fy must be finite", None),
    ("facet-nan-amplitude", lambda t: wm.facet_spectrum(TRI3, 0.0, 0.0, 5e-7, amplitude=np.nan),
     r"facet_spectrum: amplitude must be finite", None),
    ("facet-nan-illumination", lambda t: wm.facet_spectrum(TRI3, 0.0, 0.0, 5e-7, illumination=(0.0, np.nan, 1.0)),
     r"facet_spectrum: illumination must be a finite nonzero vector", None),
    ("triangle-nan-fx", lambda t: wm.triangle_spectrum(UV, np.nan, 0.0), r"triangle_spectrum: fx must be finite", None),
    ("mesh-nan-fx", lambda t: wm.mesh_spectrum(faces(), GRID * np.nan, GRID, 5e-7), r"mesh_spectrum: fx must be finite",
     None),
    # A collinear facet of area 7.5e-25 m² (1 µm edges): zero area relative to its edges.
    ("facet-collinear", lambda t: wm.facet_spectrum(np.array([[0, 0, 0], [1e-6, 1e-6, 0], [2e-6, 2e-6 + 1.5e-18, 0.0]]),
                                                   0.0, 0.0, 5e-7),
     r"facet_spectrum: vertices must not form degenerate \(zero-area or collinear\) triangles", None),
    ("texture-collinear-uv", lambda t: wm.textured_facet_spectrum(TRI3, np.array([[0, 0], [1e-6, 1e-6], [2e-6, 2e-6]]),
                                                                 0.0, 0.0, 5e-7, np.ones(1), np.zeros((1, 2))),
     r"textured_facet_spectrum: uv must not form degenerate", None),
    ("mesh-degenerate-face", lambda t: wm.mesh_spectrum(np.concatenate([faces(), np.zeros((1, 3, 3))]), GRID, GRID,
                                                        5e-7),
     r"mesh_spectrum: faces must not form degenerate", None),
    ("mesh-field-z-below", lambda t: wm.mesh_field(faces() + [0, 0, 1e-3], (8, 8), 1e-4, 5e-7, 5e-4),
     r"mesh_field: z must lie above the mesh \(z > max vertex z = 0.001 m\)", None),
    ("mesh-field-z-grid", lambda t: wm.mesh_field(faces(), (64, 64), 1e-4, 5e-7, np.full((64, 64), 0.1)),
     r"mesh_field: z must be a scalar \(vmap over distances\); got shape \(64, 64\)", "z"),
    ("mesh-field-wavelength-array", lambda t: wm.mesh_field(faces(), (8, 8), 1e-4, np.array([5e-7, 6e-7]), 0.1),
     r"mesh_field: wavelength must be a scalar", "wavelength"),
    ("mesh-chunk-zero", lambda t: wm.mesh_spectrum(faces(), GRID, GRID, 5e-7, chunk=0),
     r"mesh_spectrum: chunk must be an int >= 1", None),
    ("mesh-budget-negative", lambda t: wm.mesh_spectrum(faces(), GRID, GRID, 5e-7, memory_budget=-1),
     r"mesh_spectrum: memory_budget must be an int >= 1", None),
    ("mesh-amplitude-shape", lambda t: wm.mesh_spectrum(faces(), GRID, GRID, 5e-7, amplitude=np.ones(3)),
     r"mesh_spectrum: amplitude must be a scalar or one per face \(8,\)", None),
    ("mesh-texture-without-uv", lambda t: wm.mesh_spectrum(faces(), GRID, GRID, 5e-7,
                                                           texture=wm.FourierTexture(jnp.ones(1), jnp.zeros((1, 2)))),
     r"mesh_spectrum: a texture needs the faces' uv coordinates", None),
    ("bool-vertices", lambda t: wm.facet_spectrum(np.ones((3, 3), bool), 0.0, 0.0, 5e-7),
     r"facet_spectrum: vertices must be a real array \(\.\.\., 3, 3\) in metres; got bool", "vertices"),
    ("complex-vertices", lambda t: wm.triangle_spectrum(UV.astype(complex), 0.0, 0.0),
     r"triangle_spectrum: vertices must be a real array .* got complex", "vertices"),
    ("texture-nan-coefficients", lambda t: wm.textured_facet_spectrum(TRI3, UV, 0.0, 0.0, 5e-7, np.array([np.nan]),
                                                                     np.zeros((1, 2))),
     r"textured_facet_spectrum: coefficients must be finite", None),
    ("texture-eps-zero", lambda t: wm.sampled_facet_spectrum(TRI3, UV, 0.0, 0.0, 5e-7, np.ones((4, 4)), 1e-6, eps=0.0),
     r"sampled_facet_spectrum: eps \(the NUFFT tolerance\) must be a number in \[1e-15, 1\)", None),
    ("texture-pad-zero", lambda t: wm.sampled_facet_spectrum(TRI3, UV, 0.0, 0.0, 5e-7, np.ones((4, 4)), 1e-6,
                                                             method="fft", pad=0),
     r"sampled_facet_spectrum: pad must be an int >= 1", None),
    ("texture-method", lambda t: wm.textured_facet(TRI3, UV, 0.0, 0.0, 5e-7, wm.FourierTexture(jnp.ones(1),
                                                                                            jnp.zeros((1, 2))),
                                                   method="magic"),
     r"textured_facet: method must be one of \['analytic', 'fft', 'nufft'\]", None),
    # --- foreign errors before: raw JAX broadcasting, TypeErrors, trimesh internals ---
    ("asm-broadcast", lambda t: wm.asm(np.ones((3, 8, 8)), 1e-6, np.array([5e-7, 6e-7]), 1e-4),
     r"asm: the batch shapes do not broadcast together: u \(3,\), wavelength \(2,\), z \(\)", None),
    ("cdfr-broadcast", lambda t: cdfr(u=np.ones((2, 32, 32)), distance=np.array([0.3, 0.4, 0.5])),
     r"cdfr: the batch shapes do not broadcast together: u \(2,\), wavelength \(\), distance \(3,\)", None),
    ("facet-broadcast", lambda t: wm.facet_spectrum(np.stack([TRI3, TRI3]), np.zeros(3), np.zeros(3), 5e-7),
     r"facet_spectrum: the batch shapes do not broadcast together: vertices \(2,\)", None),
    ("asm-string-wavelength", lambda t: wm.asm(U, 1e-6, "500nm", 1e-3),
     r"asm: wavelength must be a real number or array \(m\); got str", "wavelength"),
    ("asm-string-dx", lambda t: wm.asm(U, "1um", 5e-7, 1e-3), r"asm: dx must be a real number or array \(m\); got str",
     "dx"),
    ("asm-string-field", lambda t: wm.asm("field", 1e-6, 5e-7, 1e-3),
     r"asm: u must be a numeric array \(\.\.\., ny, nx\), real or complex; got str", "u"),
    ("asm-complex-z", lambda t: wm.asm(U, 1e-6, 5e-7, 1e-3 + 1j),
     r"asm: z must be a real number or array \(m\); got complex", "z"),
    ("asm-bool-field", lambda t: wm.asm(np.ones((8, 8), bool), 1e-6, 5e-7, 1e-3),
     r"asm: u must be a numeric array .* got bool", "u"),
    ("fresnel-none-z", lambda t: wm.fresnel(U, 1e-6, 5e-7, None), r"fresnel: z must be a real number or array", "z"),
    ("zoom-shape-float", lambda t: wm.fresnel_zoom(U, 1e-6, 5e-7, 0.1, dx_out=1e-6, shape_out=(2.5, 4)),
     r"fresnel_zoom: shape_out must be a pair of positive ints", "shape_out"),
    ("load-missing", lambda t: wm.load_mesh(t / "missing.obj"), r"load_mesh: no such file: .*missing\.obj", None),
    ("load-random-bytes", lambda t: wm.load_mesh(mesh_file(t, "noise.obj", bytes(range(256)) * 8)),
     r"load_mesh: (cannot read .*noise\.obj as a OBJ mesh|.*noise\.obj' holds no triangle mesh)", None),
    ("load-random-bytes-stl", lambda t: wm.load_mesh(mesh_file(t, "noise.stl", bytes(range(256)) * 8)),
     r"load_mesh: (cannot read .*noise\.stl as a STL mesh|.*holds no triangle mesh)", None),
    ("load-bad-face-index", lambda t: wm.load_mesh(mesh_file(t, "bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")),
     r"load_mesh: (face indices must lie in \[0, 2\]|cannot read .*bad\.obj)", None),
    ("load-unknown-suffix", lambda t: wm.load_mesh(mesh_file(t, "mesh.xyz", b"0 0 0\n")),
     r"load_mesh: unknown mesh format '\.xyz'", None),
    ("face-arrays-ndarray", lambda t: wm.face_arrays(np.zeros((4, 3))),
     r"face_arrays: mesh must be a trimesh\.Trimesh .* got ndarray", "mesh"),
    ("face-arrays-bad-index", lambda t: wm.face_arrays(trimesh.Trimesh(np.eye(3), [[0, 1, 5]], process=False)),
     r"face_arrays: face indices must lie in \[0, 2\]", None),
    # --- memory guard: refused with the estimate before any work ---
    ("mesh-field-40000", lambda t: wm.mesh_field(faces(), (40000, 40000), 1e-6, 5e-7, 0.1),
     r"mesh_field: .* needs about [0-9.]+ GB, more than the [0-9.]+ GB available on this machine", None),
    ("asm-huge-batch", lambda t: wm.asm(U, 1e-6, np.linspace(4e-7, 7e-7, 200000), 1e-4),
     r"asm: a 32x32 grid \(batch \(200000,\), 16 work arrays\) needs about [0-9.]+ GB", None),
    ("aperture-huge", lambda t: wm.circular_aperture((200000, 200000), 1e-6, 1e-3),
     r"circular_aperture: a 200000x200000 grid .* needs about [0-9.]+ GB", None),
    ("lens-huge", lambda t: wm.thin_lens((200000, 200000), 1e-6, 5e-7, 1.0, check=False),
     r"thin_lens: a 200000x200000 lens .* needs about [0-9.]+ GB", None),
    # --- the eye, Field, elements, meshes ---
    ("eye-negative-pupil", lambda t: wm.Eye(-3e-3, 0.3), r"Eye: pupil_diameter must be finite and > 0", None),
    ("eye-chromatic-string", lambda t: wm.Eye(3e-3, 0.3, chromatic="yes"), r"Eye: chromatic must be True or False",
     "chromatic"),
    ("eye-nan-focus", lambda t: wm.Eye(3e-3, np.nan), r"Eye: focus_distance must be finite and > 0", None),
    ("icdfr-negative-distance", lambda t: wm.icdfr(U, 1e-6, 5e-7, -0.3, DE, 0.0157),
     r"icdfr: distance must be finite and > 0", None),
    ("thibos-range", lambda t: wm.thibos_defocus(2e-6), r"thibos_defocus: wavelength must lie in \(300 nm, 1100 nm\)",
     None),
    ("field-1d", lambda t: wm.Field(np.ones(8), 1e-6, 5e-7), r"Field: values must have at least 2 axes", "values"),
    ("field-eye-without-radius", lambda t: wm.Field(U, 1e-6, 5e-7, frame="eye"),
     r"Field: radius \(m\) is given exactly for the 'eye' frame", None),
    ("field-frame", lambda t: wm.Field(U, 1e-6, 5e-7, frame="spherical"),
     r"Field: frame must be one of \['eye', 'plane'\]", None),
    ("field-method", lambda t: wm.Field(U, 1e-6, 5e-7).propagate(1e-3, method="rayleigh"),
     r"Field.propagate: method must be one of", None),
    ("field-carrier", lambda t: wm.Field(U, 1e-6, 5e-7).propagate(1e-3, carrier=True),
     r"Field.propagate: the carrier is tracked in Field.path", None),
    ("field-zoom-off-axis", lambda t: wm.Field(U, 1e-6, 5e-7, center=(1e-3, 0.0)).propagate(0.1, method="fresnel"),
     r"Field.propagate: fresnel needs a window centred on the axis \(center \(0, 0\)\)", None),
    ("aperture-dtype", lambda t: wm.circular_aperture((8, 8), 1e-6, 4e-6, dtype=int),
     r"circular_aperture: dtype must be float32 or float64", None),
    ("rect-size-string", lambda t: wm.rect_aperture((8, 8), 1e-6, "4um"),
     r"rect_aperture: size must be a real number or array \(m\); got str", "size"),
    ("cap-zero-cells", lambda t: wm.cylindrical_cap(1e-3, 1e-3, 1e-2, 0, 2), r"cylindrical_cap: nx must be an int >= 1",
     None),
    ("cap-string-width", lambda t: wm.cylindrical_cap("1mm", 1e-3, 1e-2, 2, 2),
     r"cylindrical_cap: width must be a finite number \(m\); got '1mm'", "width"),
    ("panel-nan-sag", lambda t: wm.curved_panel(0.3, 0.2, np.nan, 4, 4), r"curved_panel: sag must be a finite number",
     None),
    ("face-arrays-min-area", lambda t: wm.face_arrays(wm.flat_rectangle(1e-3, 1e-3), min_area=-1.0),
     r"face_arrays: min_area must be a number >= 0", None),
    ("sft-pitch-n", lambda t: wm.sft_pitch(0, 1e-6, 5e-7, 0.1), r"sft_pitch: n must be an int >= 1", None),
]
IDS = [c[0] for c in CASES]


def checked_error_types():
    from jaxtyping import TypeCheckError

    return TypeCheckError


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_bad_input_is_refused(case, tmp_path):
    _, call, match, typed = case
    if typed is not None and os.environ.get("WAVEMOIRE_TYPECHECKED") == "1":
        # The runtime checker sees the violated annotation first; it must name the parameter.
        with pytest.raises((ValueError, checked_error_types())) as err:
            call(tmp_path)
        if not isinstance(err.value, ValueError):
            assert f"parameter '{typed}'" in str(err.value) or typed in str(err.value)
        return
    with pytest.raises(ValueError, match=match):
        call(tmp_path)


def run_unchecked(names: list[str], tmp: str) -> dict[str, str]:
    """Run the named cases (no runtime checker in this interpreter) and return a verdict per case."""
    import re

    verdicts = {}
    for name, call, match, _ in CASES:
        if name not in names:
            continue
        try:
            call(Path(tmp))
            verdicts[name] = "no error"
        except ValueError as err:
            verdicts[name] = "ok" if re.search(match, str(err)) else f"wrong message: {err}"
        except Exception as err:  # noqa: BLE001 - the point is to report foreign errors
            verdicts[name] = f"{type(err).__name__}: {err}"
    return verdicts


def test_annotation_violations_are_value_errors_unchecked(tmp_path):
    names = [c[0] for c in CASES if c[3] is not None]
    code = ("import json, sys; sys.path.insert(0, sys.argv[1]); import test_bad_input as t; "
            "print(json.dumps(t.run_unchecked(json.loads(sys.argv[2]), sys.argv[3])))")
    env = dict(os.environ, JAX_ENABLE_X64="1", WAVEMOIRE_TYPECHECKED="0")
    out = subprocess.run([sys.executable, "-c", code, str(HERE), json.dumps(names), str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    verdicts = json.loads(out.stdout.strip().splitlines()[-1])
    assert verdicts == {n: "ok" for n in names}


def test_cli_bad_input_is_one_line_and_exits_nonzero(tmp_path, capsys):
    """Each refusal is one line on stderr and exit status 2, before any work; the first as a real process
    (``python -m wavemoire``), the others through the same ``main`` in this one (a process each costs seconds of
    start-up)."""
    from wavemoire.app.cli import main

    cases = [
        (["demo", "--n", "abc"], "grid size must be an int in [64, 8192]"),
        (["demo", "--out", str(tmp_path / "x.jpg")], "--out must end in .png"),
        (["demo", "--out", "/proc/wavemoire/x.png"], "--out cannot be written under '/proc'"),
        (["demo", "--out", str(tmp_path)], "--out must end in .png"),
        (["render", "--out", "/proc/wavemoire/out"], "--out cannot be written under '/proc'"),
        (["render", "--seed", "-1", "--out", str(tmp_path / "o")], "seed must be an int in [0, "),
    ]
    (args, match), rest = cases[0], cases[1:]
    out = subprocess.run([sys.executable, "-m", "wavemoire", *args], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, (args, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and match in lines[0], (args, out.stderr)
    assert out.stdout == ""
    for args, match in rest:
        try:
            code = main(args)
        except SystemExit as stop:  # argparse's own refusals
            code = stop.code
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and match in lines[0], (args, captured.err)
        assert captured.out == ""
    assert os.listdir(tmp_path) == []  # refused before any work: nothing written


# Refusals that need more than one call (traced values checked at run time, batches, dtypes).
U = jnp.ones((32, 32), jnp.complex128)


def calls(u=U, dx=2e-6, lam=500e-9, z=1e-3):
    return {
        "asm": lambda: wm.asm(u, dx, lam, z),
        "fresnel_transfer": lambda: wm.fresnel_transfer(u, dx, lam, z),
        "fresnel": lambda: wm.fresnel(u, dx, lam, z * 100),
        "fresnel_zoom": lambda: wm.fresnel_zoom(u, dx, lam, z * 100, dx_out=dx),
    }


@pytest.mark.parametrize("name", list(calls()))
@pytest.mark.parametrize(
    "bad, match",
    [
        ({"u": U.at[3, 4].set(jnp.nan)}, r"u must be finite"),
        ({"u": U.at[0, 0].set(jnp.inf)}, r"u must be finite"),
        ({"lam": 0.0}, r"wavelength must be finite and > 0"),
        ({"lam": -5e-7}, r"wavelength must be finite and > 0"),
        ({"lam": jnp.nan}, r"wavelength must be finite and > 0"),
        ({"dx": 0.0}, r"dx must be finite and > 0"),
        ({"dx": (1e-6, -1e-6)}, r"dx must be finite and > 0"),
        ({"dx": (1e-6, 1e-6, 1e-6)}, r"dx must be a scalar or a pair"),  # also violates dx's annotation
        ({"u": jnp.ones(32)}, r"u must have at least 2 axes"),  # also violates u's annotation
        ({"u": jnp.ones((0, 4))}, r"u must not have an empty axis"),
        ({"z": np.inf}, r"z must be finite"),
    ],
)
def test_bad_input_raises_value_error(name, bad, match):
    typed = {"dx": "dx", "u": "u"}.get(next(iter(bad))) if "must be a scalar or a pair" in match or "2 axes" in match \
        else None
    with refused(f"{name}: {match}", typed):
        calls(**bad)[name]()


@pytest.mark.parametrize("kernel", [wm.asm, wm.fresnel_transfer])
def test_grid_too_small_for_the_distance(kernel):
    # 32 samples of 2 µm: beyond |z| ~ N² dx²/λ the band limit keeps almost nothing.
    with pytest.raises(ValueError, match=r"z is too far for this grid.*\|z\| <= "):
        kernel(U, 2e-6, 500e-9, 0.5)
    kernel(U, 2e-6, 500e-9, 1e-3)  # a distance the grid can carry is accepted


def test_sft_refuses_an_undersampled_chirp():
    with pytest.raises(ValueError, match=r"fresnel: the input chirp is under-sampled \(aliased\): 2 x_max dx / \(wavelength \|z\|\) = 2.56 > 1"):
        wm.fresnel(U, 2e-6, 500e-9, 1e-4)
    wm.fresnel(U, 2e-6, 500e-9, 1e-4, check=False)  # explicit opt-out
    with pytest.raises(ValueError, match=r"fresnel: z must be nonzero"):
        wm.fresnel(U, 2e-6, 500e-9, 0.0)


def test_zoom_refuses_a_window_beyond_the_band():
    # λ|z|/(2 dx) = 12.5 mm here; a window reaching 20 mm would show aliased copies.
    with pytest.raises(ValueError, match=r"fresnel_zoom: the output window .* reaches beyond"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=1e-3, shape_out=(40, 40))
    with pytest.raises(ValueError, match=r"fresnel_zoom: shape_out must be a pair of positive ints"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=1e-6, shape_out=(0, 4))
    with refused(r"fresnel_zoom: center must be a pair", "center"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=1e-6, center=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match=r"fresnel_zoom: dx_out must be finite and > 0"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=-1e-6)


def test_elements_validate():
    with pytest.raises(ValueError, match=r"thin_lens: focal_length must be nonzero"):
        wm.thin_lens((8, 8), 1e-6, 5e-7, 0.0)
    with refused(r"thin_lens: shape must be a pair of positive ints", None):
        wm.thin_lens((8, -1), 1e-6, 5e-7, 0.1)
    with pytest.raises(ValueError, match=r"circular_aperture: diameter must be finite and > 0"):
        wm.circular_aperture((8, 8), 1e-6, -1e-6)
    with pytest.raises(ValueError, match=r"rect_aperture: size must be finite and > 0"):
        wm.rect_aperture((8, 8), 1e-6, (1e-6, 0.0))
    with refused(r"circular_aperture: center must be a pair", "center"):
        wm.circular_aperture((8, 8), 1e-6, 1e-6, center=(0.0,))
    with pytest.raises(ValueError, match=r"thin_lens: dtype must be complex64 or complex128"):
        wm.thin_lens((8, 8), 1e-6, 5e-7, 0.1, dtype=jnp.float32)


def test_traced_bad_values_raise_at_run_time():
    # Inside jit the values are unknown while tracing; the check is carried into the computation.
    f = jax.jit(lambda lam: wm.asm(U, 2e-6, lam, 1e-3))
    with pytest.raises(jax.errors.JaxRuntimeError, match=r"asm: wavelength must be finite and > 0"):
        jax.block_until_ready(f(-1.0))
    assert np.all(np.isfinite(np.asarray(f(5e-7))))
    g = eqx.filter_jit(lambda z: wm.asm(U, 2e-6, 5e-7, z))
    with pytest.raises((eqx.EquinoxRuntimeError, jax.errors.JaxRuntimeError), match=r"asm: z is too far for this"):
        jax.block_until_ready(g(jnp.asarray(0.5)))


def test_constants_inside_jit_are_refused_at_trace_time():
    # A Python-float wavelength or distance captured by a jitted function is known while tracing: ValueError.
    with pytest.raises(ValueError, match=r"asm: wavelength must be finite and > 0"):
        jax.jit(lambda u: wm.asm(u, 2e-6, -5e-7, 1e-3))(U)
    with pytest.raises(ValueError, match=r"fresnel: the input chirp is under-sampled"):
        jax.jit(lambda u: wm.fresnel(u, 2e-6, 5e-7, 1e-4))(U)
    with pytest.raises(ValueError, match=r"asm: u must be finite"):
        bad = U.at[1, 1].set(jnp.nan)
        jax.jit(lambda z: wm.asm(bad, 2e-6, 5e-7, z))(1e-3)


def test_thin_lens_refuses_an_aliased_chirp():
    # 64 samples of 10 µm: N dx² = 6.4e-9 > λ f = 5e-7 x 1e-3.
    with pytest.raises(ValueError, match=r"thin_lens: the lens chirp is aliased at the window edge"):
        wm.thin_lens((64, 64), 10e-6, 5e-7, 1e-3)
    wm.thin_lens((64, 64), 10e-6, 5e-7, 1e-3, check=False)  # explicit opt-out
    wm.thin_lens((64, 64), 10e-6, 5e-7, 0.1)  # a lens the grid can carry


def test_renamed_keywords_are_refused_naming_the_new_one():
    """One name per concept (docs/conventions.md): the keywords these replaced are refused, naming the new one."""
    with pytest.raises(TypeError, match="Field: keyword 'pitch' is now 'dx'"):
        wm.Field(U, pitch=1e-6, wavelength=5e-7)
    with pytest.raises(TypeError, match="Field: keyword 'origin' is now 'center'"):
        wm.Field(U, 1e-6, 5e-7, origin=(0.0, 0.0))
    with pytest.raises(TypeError, match="Window: keyword 'pitch' is now 'dx'"):
        wm.Window((1e-3, 1e-3), pitch=1e-5)
    with pytest.raises(TypeError, match="fresnel_zoom: keyword 'offset' is now 'center'"):
        wm.fresnel_zoom(U, 2e-6, 500e-9, 0.1, dx_out=1e-6, offset=(0.0, 0.0))
    with pytest.raises(TypeError, match="Pattern.rasterize: keyword 'origin' is now 'center'"):
        wm.Lines(1e-4).rasterize((8, 8), 1e-5, origin=(0.0, 0.0))
    with pytest.raises(TypeError, match="sampled_facet_spectrum: keyword 'texture_pitch' is now 'texture_dx'"):
        wm.sampled_facet_spectrum(TRI3, UV, 0.0, 0.0, 5e-7, GRID, texture_pitch=1e-6)
    with pytest.raises(TypeError, match="FourierTexture.sample: keyword 'pitch' is now 'dx'"):
        wm.FourierTexture([1.0], [[0.0, 0.0]]).sample((4, 4), pitch=1e-6)
    with pytest.raises(AttributeError, match="wavemoire.MoirePeak is now wavemoire.MoireComponent"):
        wm.MoirePeak
