"""Command line: ``wavemoire render [SCENE.toml] --out DIR`` renders a scene (the built-in default scene without a
file: the paper's OLED under an ITO touch panel) and writes ``retina.npz``, ``retina.png`` and ``summary.json``;
``wavemoire sweep`` evaluates the moiré visibility over viewing angles, focus and parameters; ``wavemoire optimize``
finds the parameters that make the moiré least visible; ``wavemoire demo`` runs the propagation demo (closed-form
checks of the propagation kernels)."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import time
from pathlib import Path

from .io import check_writable

GRID_RANGE = (64, 8192)
OUTPUT_SUFFIXES = (".png",)


def _integer(what: str, lo: int, hi: int | None = None):
    """An argparse type: an integer in ``[lo, hi]`` (``hi=None``: no upper limit), refused in one line naming
    ``what``."""
    allowed = f"an int in [{lo}, {hi}]" if hi is not None else f"an integer >= {lo}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{what}must be {allowed}; got {text!r}")
        return value

    return parse


_grid_size = _integer("grid size ", *GRID_RANGE)
_seed = _integer("seed ", 0, 2**63 - 1)
_count = _integer("", 1)


def check_output(path: str) -> Path:
    """Refuse an output path that cannot be written, before any work: a known suffix, a directory that exists or
    can be created, writable, and not a directory itself."""
    out = Path(path)
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise ValueError(f"--out must end in {' or '.join(OUTPUT_SUFFIXES)}; got {path!r}")
    if out.is_dir():
        raise ValueError(f"--out is a directory, not a file: {path!r}")
    check_writable(out.parent)
    return out


def _dense(text: str):
    """``panel`` (the scene's window, or the whole panel, at the default pitch) or ``V_MM,U_MM,SIZE_MM,DX_UM``: a
    region of a panel (its centre in the front layer's UV, its size) and the dense render's pitch."""
    if text == "panel":
        return text
    parts = text.split(",")
    try:
        values = [float(x) for x in parts]
    except ValueError:
        values = []
    if len(values) != 4 or not all(math.isfinite(x) for x in values) or values[2] <= 0 or values[3] <= 0:
        raise argparse.ArgumentTypeError(f"expected 'panel' or V_MM,U_MM,SIZE_MM,DX_UM (finite; size and pitch "
                                         f"> 0); got {text!r}")
    v, u, size, dx = values
    return (v * 1e-3, u * 1e-3), size * 1e-3, dx * 1e-6


def _range(text: str):
    from .optimize_job import parse_range

    try:
        return parse_range("range", text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("range: ")) from None


def _param_range(text: str):
    path, sep, rest = text.partition("=")
    if not sep or not path.strip():
        raise argparse.ArgumentTypeError(f"expected PATH=START:STOP:COUNT; got {text!r}")
    return path.strip(), _range(rest)


def _bounds(text: str):
    from .optimize_job import parse_bounds

    try:
        return parse_bounds("bounds", text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("bounds: ")) from None


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    return value


VALUE_OPTIONS = ("--bounds", "--angles", "--focus", "--param", "--azimuth", "--dense")


def _negative_values(argv: list[str]) -> list[str]:
    """``--bounds -0.5:0.5`` as ``--bounds=-0.5:0.5``: argparse reads a value that starts with a minus sign (and is
    not a plain negative number) as an option."""
    out = []
    i = 0
    while i < len(argv):
        if argv[i] in VALUE_OPTIONS and i + 1 < len(argv) and re.match(r"-[\d.]", argv[i + 1]):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            out.append(argv[i])
            i += 1
    return out


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (and exit status 2), without the usage block."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _render(args) -> None:
    import jax

    from ..moire.selection import ClosedFormTooLarge
    from .render_job import check_output_dir, run_render, summary, write_outputs
    from .scene_file import default_scene, load_scene

    out = check_output_dir(args.out)
    scene = default_scene() if args.scene is None else load_scene(args.scene)
    if args.dense is None and scene.plan.panel is not None and scene.plan.route == "tiles":
        args.dense = "panel"  # a panel scene on the tiles route: its dense route
    if args.dense is not None:
        if scene.plan.panel is None:
            raise ValueError("--dense renders a panel densely (a lattice-route scene on one curved_panel); this "
                             "scene is not one: leave --dense out")
        return _render_dense(scene, out, args)
    print(scene.plan)
    if scene.plan.panel is not None:
        return _render_panel(scene, out)
    try:
        retina, seconds = run_render(scene, key=jax.random.PRNGKey(args.seed), model=args.model)
    except ClosedFormTooLarge as err:
        if scene.route is not None or scene.window is not None:
            raise
        print(f"lattice route refused: {err}; rendering on the plane route instead")
        scene = scene.rebuilt(route="plane")
        print(scene.plan)
        retina, seconds = run_render(scene, key=jax.random.PRNGKey(args.seed), model=args.model)
    info = summary(scene, retina, seconds, args.model)
    paths = write_outputs(out, retina, info)
    moire = info["moire"]
    for what in ("predicted", "measured"):
        m = moire[what]
        if m is not None:
            print(f"{what} moiré: period {m['period'] * 1e3:.4g} mm, orientation {m['orientation']:.4f} rad"
                  + (f", contrast {m['contrast']:.3e}" if "contrast" in m else ""))
    report = info["visibility"]
    if "skipped" in report:
        print(f"visibility: not computed ({report['skipped']})")
    else:
        print(f"visibility {report['visibility']:.4g} ± {report['error']:.2g} (multiples of the detection threshold; "
              f"rtol {report['rtol']:g}); " + (f"the render ({report['render']['route']} route) is the same field"
                                                 if report["render"]["band"] is None else
                                                 f"the render's band gives {report['render']['visibility']:.4g}"))
        iso = report["iso"]
        print(f"ISO 9241-303: {'pass' if iso['pass'] else 'FAIL'} (worst component at {iso['worst_ratio']:.3g} of "
              f"the limit: contrast {iso['components'][0]['contrast']:.3g} at "
              f"{iso['components'][0]['cycles_per_degree']:.3g} cycles/degree)")
        for c in report["components"]:
            print(f"  moiré component: period {c['period'] * 1e3:.4g} mm, orientation {c['orientation']:.4f} rad, "
                  f"{c['cycles_per_degree']:.3g} c/deg, contrast {c['contrast']:.3e} ± {c['error']:.1e}, "
                  f"{c['visibility']:.3g} thresholds")
    print(f"rendered in {seconds:.1f} s; wrote {', '.join(str(p) for p in paths)}")


def _render_dense(scene, out, args) -> None:
    import wavemoire as wm

    from ..moire.panel_tiles import plan_panel_tiles
    from .panel_job import dense_summary, run_dense, write_dense_outputs

    if args.dense != "panel":
        center, size, dx = args.dense
        scene = scene.rebuilt(window=wm.Window((size, size), scene.plan.panel.pitch, center=center))
    else:
        dx = None
    store = Path(args.store) if args.store is not None else out.with_name(out.name + ".zarr")
    plan = plan_panel_tiles(scene, dx=dx)  # refused here, before any work, if it cannot be done
    print(scene.plan)
    print(f"dense route: {plan.tiles}; into {store} (resumed if it holds a stopped run of this scene)")
    image, seconds = run_dense(scene, store, dx=dx)
    info = dense_summary(scene, image, plan, seconds, store)
    paths = write_dense_outputs(out, scene, image, info)
    print(f"moiré (dense route): rms {info['moire_rms']:.3e}, peak {info['moire_peak']:.3e} of the local mean over "
          f"{image.shape[0]} x {image.shape[1]} samples at {scene.plan.panel.pitch * 1e3:.3g} mm")
    print(f"rendered in {seconds:.1f} s; wrote {', '.join(str(p) for p in paths)}")


def _render_panel(scene, out) -> None:
    from .panel_job import panel_summary, run_panel, write_panel_outputs

    result = run_panel(scene)
    info = panel_summary(scene, result)
    paths = write_panel_outputs(out, result, info)
    w = result.worst
    print(f"worst spot: local visibility {w['visibility']:.4g} ± {w['error']:.2g} at UV ({w['uv'][0] * 1e3:.4g}, "
          f"{w['uv'][1] * 1e3:.4g}) mm, seen {math.degrees(w['view_angle'][0]):.3g}° off its normal from "
          f"{w['distance'] * 1e3:.4g} mm; visibility {result.visibility.min():.3g} to {result.visibility.max():.3g} "
          f"over the {'panel' if scene.window is None else 'region'}")
    print(f"errors: interpolation {result.interpolation_error:.2g}, closed-form truncation "
          f"{result.closed_form_error:.2g} (relative L2 of the moiré components)")
    print(f"rendered in {result.seconds:.1f} s; wrote {', '.join(str(p) for p in paths)}")


def _load(args):
    from .render_job import check_output_dir
    from .scene_file import default_scene, load_scene

    check_output_dir(args.out)
    return default_scene() if args.scene is None else load_scene(args.scene)


def _sweep(args) -> None:
    import numpy as np

    from .optimize_job import run_sweep

    axes = {}
    if args.angles is not None:
        theta = np.radians(args.angles)
        if np.any((theta < 0) | (theta >= np.pi / 2)):
            raise ValueError(f"--angles: viewing angles must lie in [0, 90) degrees; got {args.angles.min():g} .. "
                             f"{args.angles.max():g}")
        axes["view_angle"] = np.stack([theta, np.full_like(theta, np.radians(args.azimuth))], axis=-1)
    if args.focus is not None:
        if np.any(args.focus <= 0):
            raise ValueError("--focus: focus distances must be > 0 (m)")
        axes["focus"] = args.focus
    for path, values in args.param or []:
        if path in axes:
            raise ValueError(f"--param: {path!r} is given twice")
        axes[path] = values
    if not axes:
        raise ValueError("give at least one axis: --angles, --focus or --param PATH=START:STOP:COUNT")
    scene = _load(args)
    from ..optimizer.paths import parse_path

    for path in axes:
        if path != "view_angle":
            try:
                parse_path("--param", scene, path)
            except ValueError as err:
                raise ValueError(str(err)) from None
    paths, summary = run_sweep(scene, axes, args.out, quantity=args.quantity)
    print(f"visibility {summary['visibility_min']:.4g} .. {summary['visibility_max']:.4g} over "
          f"{' x '.join(str(len(v)) for v in axes.values())} ({', '.join(axes)}); min at {summary['at_min']}")
    print(f"swept in {summary['seconds']:.1f} s on {len(summary['devices'])} device(s); wrote "
          f"{', '.join(str(p) for p in paths)}")


def _optimize(args) -> None:
    from .optimize_job import run_optimize
    from ..optimizer.paths import parse_path

    params, bounds = args.param or [], args.bounds or []
    if not params:
        raise ValueError("--param: name at least one parameter to optimise (e.g. --param 'layers[0].pattern.angle' "
                         "--bounds 0:0.8)")
    if len(bounds) != len(params):
        raise ValueError(f"--bounds: give one LO:HI per --param ({len(params)} parameters, {len(bounds)} bounds)")
    scene = _load(args)
    for path in params:
        parse_path("--param", scene, path, scalar=True)
    paths, design = run_optimize(scene, params, bounds, args.out, starts=args.starts, grid=args.grid,
                                 max_steps=args.max_steps, render_images=not args.no_images)
    print(f"visibility {design.visibility_before:.4g} -> {design.visibility_after:.4g} "
          f"({design.improvement:.3g}x lower) at " + ", ".join(f"{p} = {v:.6g}" for p, v in zip(design.params,
                                                                                                 design.value)))
    print(f"starts: {', '.join(design.starts['result'])}; wrote {', '.join(str(p) for p in paths)}")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="wavemoire", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    render = sub.add_parser("render", help="render a scene (default: the OLED + ITO moiré scene) to retina.npz, "
                                           "retina.png and summary.json")
    render.add_argument("scene", nargs="?", default=None, help="scene file (TOML; see the README); default: the "
                                                               "built-in scene")
    render.add_argument("--out", default="out", help="output folder (default ./out), written atomically")
    render.add_argument("--seed", type=_seed, default=0, help="seed of the partial-coherence realizations")
    render.add_argument("--model", choices=("wave", "geometric"), default="wave",
                        help="the optics: wave (default) or geometric (the intensity product of the layers' "
                             "transmittances, the industry's baseline)")
    render.add_argument("--dense", type=_dense, metavar="panel|V_MM,U_MM,SIZE_MM,DX_UM", default=None,
                        help="a panel scene: render it densely (tiles at the pixels' scale, each seen along its "
                             "chief ray, into a resumable zarr store) instead of by the lattice route: 'panel' for "
                             "the scene's window or the whole panel at 6.25 µm, or the region centred at front-layer "
                             "UV (v, u) mm, SIZE mm across, at DX µm (DX divides 100)")
    render.add_argument("--store", default=None, help="the dense route's zarr store (default: the output folder's "
                                                      "name + .zarr beside it); a stopped run resumes")
    sw = sub.add_parser("sweep", help="moiré visibility over viewing angles, focus and scene parameters "
                                      "(sweep.npz, sweep.png, summary.json)")
    sw.add_argument("scene", nargs="?", default=None, help="scene file (TOML); default: the built-in scene")
    sw.add_argument("--angles", type=_range, metavar="START:STOP:COUNT", help="viewing angles θ (degrees)")
    sw.add_argument("--azimuth", type=_number, default=0.0, help="viewing azimuth φ (degrees, default 0)")
    sw.add_argument("--focus", type=_range, metavar="START:STOP:COUNT", help="eye focus distances (m)")
    sw.add_argument("--param", type=_param_range, action="append", metavar="PATH=START:STOP:COUNT",
                    help="a scene parameter (SI), e.g. 'layers[0].pattern.angle=0:0.5:11'; repeatable")
    sw.add_argument("--quantity", choices=("visibility", "peaks"), default="visibility")
    sw.add_argument("--out", default="out/sweep", help="output folder (default ./out/sweep), written atomically")
    op = sub.add_parser("optimize", help="the parameters that make the moiré least visible (design.npz, "
                                         "optimize.png, summary.json)")
    op.add_argument("scene", nargs="?", default=None, help="scene file (TOML); default: the built-in scene")
    op.add_argument("--param", action="append", metavar="PATH", help="a parameter with one number, e.g. "
                                                                     "'layers[0].pattern.pitch[0]'; repeatable")
    op.add_argument("--bounds", type=_bounds, action="append", metavar="LO:HI", help="its bounds (SI), one per "
                                                                                     "--param")
    op.add_argument("--starts", type=_count, default=8, help="starting points refined together (default 8)")
    op.add_argument("--grid", type=_count, default=None, help="cells per parameter of the coarse sweep")
    op.add_argument("--max-steps", type=_count, default=64, help="BFGS steps per start (default 64)")
    op.add_argument("--no-images", action="store_true", help="skip the retinal images before and after")
    op.add_argument("--out", default="out/optimize", help="output folder (default ./out/optimize), written "
                                                          "atomically")
    demo = sub.add_parser("demo", help="run the propagation demo (closed-form checks) and write a PNG")
    demo.add_argument("--out", default="out/demo.png", help="output PNG path (written atomically)")
    demo.add_argument("--n", type=_grid_size, default=512, help="grid size per axis (default 512)")
    args = parser.parse_args(_negative_values(sys.argv[1:] if argv is None else list(argv)))

    try:
        if args.command in ("render", "sweep", "optimize"):
            import jax

            jax.config.update("jax_enable_x64", True)  # moiré contrasts of 1e-3 over a floor of 1e-15
            {"render": _render, "sweep": _sweep, "optimize": _optimize}[args.command](args)
        elif args.command == "demo":
            out = check_output(args.out)
            from .demo import write_demo

            t0 = time.perf_counter()
            res = write_demo(out, n=args.n)
            print(res.summary())
            print(f"wrote {out} in {time.perf_counter() - t0:.1f} s")
    except ValueError as err:  # bad input: one line, non-zero exit
        print(f"wavemoire {args.command}: error: {err}", file=sys.stderr)
        return 2
    except Exception as err:  # never a traceback on the command line; one line, with the way to see it
        if os.environ.get("WAVEMOIRE_TRACEBACK"):
            raise
        text = str(err).strip().splitlines()[0] if str(err).strip() else ""
        if type(err).__name__ == "EquinoxRuntimeError":  # a run-time check of a traced value (its message names it)
            print(f"wavemoire {args.command}: error: {text}", file=sys.stderr)
            return 2
        what = ("out of memory: the estimate before the work was too low; please report it" if
                isinstance(err, MemoryError) else f"internal error: {type(err).__name__}: {text}; please report it")
        print(f"wavemoire {args.command}: {what} (WAVEMOIRE_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return 1
    return 0


def run() -> int:
    """The ``wavemoire`` command: :func:`main` with SIGINT and SIGTERM stopping it at once, in one line, exit 130 /
    143 (:mod:`wavemoire.app.signals`: installed by the package's first line for the command, and here for a
    caller of ``run``; not in :func:`main`, which tests call in-process)."""
    from . import signals

    signals.install(next((a for a in sys.argv[1:2] if a in signals.COMMANDS), ""))
    return main()


if __name__ == "__main__":
    sys.exit(run())
