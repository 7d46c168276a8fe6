"""Command line: ``wavemoire render`` runs the main job on its built-in default scene."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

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


def check_output(path: str) -> Path:
    """Refuse an output path that cannot be written, before any work: a known suffix, a directory that exists or
    can be created, writable, and not a directory itself."""
    out = Path(path)
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise ValueError(f"--out must end in {' or '.join(OUTPUT_SUFFIXES)}; got {path!r}")
    if out.is_dir():
        raise ValueError(f"--out is a directory, not a file: {path!r}")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    try:  # probe the deepest existing folder with a temporary file (permissions alone miss read-only mounts)
        if not parent.is_dir():
            raise OSError(f"{str(parent)!r} is not a directory")
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".wavemoire-probe-")
        os.close(fd)
        os.remove(probe)
    except OSError as err:
        raise ValueError(f"--out cannot be written under {str(parent)!r}: {err}") from None
    return out


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (and exit status 2), without the usage block."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="wavemoire", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    render = sub.add_parser("render", help="run the built-in default scene and write a PNG")
    render.add_argument("--out", default="out/wavemoire.png", help="output PNG path (written atomically)")
    render.add_argument("--n", type=_grid_size, default=512, help="grid size per axis (default 512)")
    args = parser.parse_args(argv)

    try:
        if args.command == "render":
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
