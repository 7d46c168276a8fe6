"""The scene level under a new user's inputs (issue 19's probes): each case run as a user runs it, the real
``wavemoire`` command in a fresh process, one at a time.

What is measured
----------------
**1. Refusals**: scene files and command lines the library must refuse in one line naming the key, before any work.
For each: the exit status (2 expected), the wall time of the whole process (Python and JAX start-up included, about
2-3 s here), its peak resident set, and the one line it printed.

**2. Valid but demanding scenes** (``--parts valid``): a viewer at 5 cm, a far defocused eye, a 5 mm ITO pitch, 50
layers, a 30° view and a flat_rectangle surface under ``ulimit -v 8G``: each must finish (exit 0, its summary.json
strict JSON) or be refused up front (exit 2, the estimate and what to change). Same columns; the 5 mm pitch alone
takes minutes (``--quick`` leaves it out).

No graph: the figures are the table.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _bench import run_parts

DEFAULT = (Path(__file__).resolve().parents[1] / "wavemoire" / "scenes" / "default.toml").read_text()

PEAK = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); sys.exit(r.returncode)")


def edited(*edits) -> str:
    text = DEFAULT
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text


def layers50() -> str:
    head, oled = DEFAULT[:DEFAULT.index("[[layer]]")], DEFAULT[DEFAULT.rindex("[[layer]]"):]
    films = "".join(f'[[layer]]\npattern = {{ type = "ITOMesh", pitch_um = [{138 + i}, 70], angle_deg = {0.5 * i}, '
                    f'gap_um = 20 }}\nmaterial = {{ type = "ThinFilm", thickness_nm = 50, index = 1.9 }}\n'
                    f"gap_mm = 0.01\n" for i in range(49))
    return head + films + oled


WINDOW = "# [window]"
REFUSED = [  # (case, scene text or None for the default, extra arguments)
    ("distance_m = 1e308", edited(("distance_mm = 300", "distance_m = 1e308")), []),
    ("a 400-digit distance", edited(("distance_mm = 300", "distance_m = " + "9" * 400)), []),
    ("realizations = 1e9", edited(('coherence = "coherent"', 'coherence = "partial"'),
                                  ("realizations = 16", "realizations = 1000000000")), []),
    ("band_per_mm = 1e9", edited((WINDOW, "[window]\nband_per_mm = 1e9\n")), []),
    ("band_per_mm = 1e-6", edited((WINDOW, "[window]\nband_per_mm = 1e-6\n")), []),
    ("PenTile green 400 µm over a 162 µm pitch", edited(("green_um = [40, 40]", "green_um = [400, 400]")), []),
    ("mesh path ../../etc/passwd", edited(("gap_mm = 0.5 ", 'surface = { type = "mesh", path = "../../etc/passwd" }\n'
                                                          "gap_mm = 0.5 ")), []),
    ("render /dev/zero", "/dev/zero", []),
    ("render a FIFO", "fifo", []),
    ("--seed 2**70", None, ["--seed", str(2**70)]),
    ("--out ''", None, ["--out", ""]),
]
VALID = [  # (case, scene text, ulimit -v (kB) or None)
    ("viewer at 5 cm", edited(("distance_mm = 300", "distance_mm = 50"), ("focus_mm = 300", "focus_mm = 50")), None),
    ("viewer at 10 m focused at 0.3 m", edited(("distance_mm = 300", "distance_mm = 10000")), None),
    ("viewer at 10 m focused at 10 m", edited(("distance_mm = 300", "distance_mm = 10000"),
                                              ("focus_mm = 300", "focus_mm = 10000")), None),
    ("50 layers", layers50(), None),
    ("30° view, ulimit -v 8G", edited(("distance_mm = 300", "distance_mm = 300\nview_angle_deg = [30, 0]")),
     8_000_000),
    ("flat_rectangle surface, ulimit -v 8G", edited(("gap_mm = 0.5 ", 'surface = { type = "flat_rectangle", '
                                                                     'width_mm = 2, height_mm = 2 }\ngap_mm = 0.5 ')),
     8_000_000),
    ("ITO pitch 5 mm", edited(("pitch_um = [138, 70]", "pitch_um = [5000, 5000]")), None),
]


def run_case(folder: Path, scene, extra, ulimit=None) -> tuple:
    """Run ``wavemoire render`` on ``scene`` (a TOML text, a path, ``"fifo"`` or None); ``(exit, seconds, peak RSS
    GB, the line that says what happened, summary.json strict)``."""
    out = folder / "out"
    shutil.rmtree(out, ignore_errors=True)
    argv = ["render"]
    if scene == "fifo":
        path = folder / "scene.fifo"
        if not path.exists():
            os.mkfifo(path)
        argv.append(str(path))
    elif scene is not None and scene.startswith("/"):
        argv.append(scene)
    elif scene is not None:
        (folder / "scene.toml").write_text(scene)
        argv.append(str(folder / "scene.toml"))
    argv += ["--out", str(out)] + list(extra) if "--out" not in extra else list(extra)
    command = [sys.executable, "-c", PEAK, sys.executable, "-m", "wavemoire", *argv]
    if ulimit is not None:
        command = ["bash", "-c", f"ulimit -v {ulimit} && exec \"$@\"", "bash", *command]
    t0 = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True, timeout=1800, cwd=folder)
    seconds = time.perf_counter() - t0
    err = proc.stderr.strip().splitlines()
    peak = int(err[-1]) * 1024 / 1e9 if err and err[-1].isdigit() else float("nan")
    said = [x for x in err if x.startswith("wavemoire")] or [x for x in proc.stdout.splitlines()
                                                             if x.startswith(("rendered", "lattice route refused"))]
    strict = ""
    if proc.returncode == 0 and (out / "summary.json").exists():
        def refuse(constant):
            raise ValueError(constant)

        try:
            json.loads((out / "summary.json").read_text(), parse_constant=refuse)
            strict = "yes"
        except ValueError as bad:
            strict = f"no ({bad})"
    traceback = "Traceback" in proc.stderr or "bad_alloc" in proc.stderr
    said = " / ".join(x if len(x) <= 240 else x[:237] + "..." for x in said)
    return proc.returncode, seconds, peak, said + (" [TRACEBACK]" if traceback else ""), strict


def _part(cases, with_limit):
    def part(args, repeats, budget, report, data):
        table = report.table(["case", "exit", "s", "peak RSS (GB)", "summary.json strict", "what it said"],
                             "lrrrll")
        with tempfile.TemporaryDirectory() as tmp:
            for case in cases:
                if args.quick and case[0] == "ITO pitch 5 mm":
                    continue
                name, scene = case[0], case[1]
                extra, ulimit = (case[2], None) if not with_limit else ([], case[2])
                rc, seconds, peak, said, strict = run_case(Path(tmp), scene, extra, ulimit)
                table.add(name, rc, f"{seconds:.1f}", f"{peak:.2f}", strict or "-", said.replace("|", "/"))
    return part


if __name__ == "__main__":
    run_parts(__doc__, "robustness", "The scene level under a new user's inputs",
              {"refused": _part(REFUSED, False), "valid": _part(VALID, True)}, None,
              "Each case is the real `wavemoire render` command in a fresh process (start-up included), one at a "
              "time with nothing else running.", quick_help="leave out the 5 mm pitch (minutes)", budget=None,
              repeats=False)
