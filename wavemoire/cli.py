"""Command line: ``wavemoire render [SCENE.toml] --out DIR`` renders a scene (the built-in default scene without a
file: the paper's OLED under an ITO touch panel) and writes ``retina.npz``, ``retina.png`` and ``summary.json``;
``wavemoire demo`` runs the propagation demo (closed-form checks of the propagation kernels)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ._io import check_writable

GRID_RANGE = (64, 8192)
OUTPUT_SUFFIXES = (".png",)


def _grid_size(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    lo, hi = GRID_RANGE
    if value is None or not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"grid size must be an int in [{lo}, {hi}]; got {text!r}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"seed must be an integer >= 0; got {text!r}")
    return value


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


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (and exit status 2), without the usage block."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _render(args) -> None:
    import jax

    from .layers.job import check_output_dir, run_render, summary, write_outputs
    from .layers.scene_file import default_scene, load_scene

    out = check_output_dir(args.out)
    scene = default_scene() if args.scene is None else load_scene(args.scene)
    print(scene.plan)
    retina, seconds = run_render(scene, key=jax.random.PRNGKey(args.seed))
    info = summary(scene, retina, seconds)
    paths = write_outputs(out, retina, info)
    moire = info["moire"]
    for what in ("predicted", "measured"):
        m = moire[what]
        if m is not None:
            print(f"{what} moiré: period {m['period'] * 1e3:.4g} mm, orientation {m['orientation']:.4f} rad"
                  + (f", contrast {m['contrast']:.3e}" if "contrast" in m else ""))
    print(f"rendered in {seconds:.1f} s; wrote {', '.join(str(p) for p in paths)}")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="wavemoire", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    render = sub.add_parser("render", help="render a scene (default: the OLED + ITO moiré scene) to retina.npz, "
                                           "retina.png and summary.json")
    render.add_argument("scene", nargs="?", default=None, help="scene file (TOML; see the README); default: the "
                                                               "built-in scene")
    render.add_argument("--out", default="out", help="output folder (default ./out), written atomically")
    render.add_argument("--seed", type=_seed, default=0, help="seed of the partial-coherence realizations")
    demo = sub.add_parser("demo", help="run the propagation demo (closed-form checks) and write a PNG")
    demo.add_argument("--out", default="out/demo.png", help="output PNG path (written atomically)")
    demo.add_argument("--n", type=_grid_size, default=512, help="grid size per axis (default 512)")
    args = parser.parse_args(argv)

    try:
        if args.command == "render":
            import jax

            jax.config.update("jax_enable_x64", True)  # moiré contrasts of 1e-3 over a floor of 1e-15
            _render(args)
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
