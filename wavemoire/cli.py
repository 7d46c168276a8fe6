"""Command line: ``wavemoire render`` runs the main job on its built-in default scene."""

from __future__ import annotations

import argparse
import sys
import time


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 64 or value > 8192:
        raise argparse.ArgumentTypeError(f"grid size must be an int in [64, 8192]; got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="wavemoire", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    render = sub.add_parser("render", help="run the built-in default scene and write a PNG")
    render.add_argument("--out", default="out/wavemoire.png", help="output PNG path (written atomically)")
    render.add_argument("--n", type=_positive_int, default=512, help="grid size per axis (default 512)")
    args = parser.parse_args(argv)

    if args.command == "render":
        from .demo import write_demo

        t0 = time.perf_counter()
        res = write_demo(args.out, n=args.n)
        print(res.summary())
        print(f"wrote {args.out} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
