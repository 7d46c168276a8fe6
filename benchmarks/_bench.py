"""Helpers shared by the benchmark scripts: timing, markdown, the machine line, and incremental result files.

* :func:`median_times` (alternating medians) and :func:`time_jit` (compile excluded, warm-up, XLA's buffer plan);
* :func:`md_table` (markdown table lines) and :func:`machine_line` (CPU, cores, load average, versions);
* :class:`Report`: a markdown results file rewritten atomically after every row or section, so that a timeout or a
  crash keeps everything measured so far (its status line says whether the run completed), plus its plot;
* the results policy (:func:`script_args`, :func:`output_dir`): scripts write to ``benchmarks/results/local/``
  (git-ignored) unless ``--write-results`` is given, which rewrites the committed files in ``benchmarks/results/``;
* :func:`sampling_notes`: records the library's ``SamplingWarning`` s as notes of the report instead of printing them.

The scripts import this module after choosing ``jax_enable_x64``; nothing here creates a jax array at import.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import signal
import statistics
import sys
import time
import traceback
import warnings
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Callable, Iterable, Sequence

BENCH_DIR = Path(__file__).resolve().parent
COMMITTED = BENCH_DIR / "results"  # rewritten only with --write-results
LOCAL = COMMITTED / "local"  # the default; git-ignored (its own .gitignore)
MIB = 2.0**20

# The tests' independent helpers (relative errors, centred grids, quadrature, Fresnel integrals, finite differences):
# one copy of each reference, imported by the benchmarks from here.
TESTS = BENCH_DIR.parent / "tests"
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))
import helpers  # noqa: E402,F401  (re-exported for the scripts)
from helpers import centred, rel_l2  # noqa: E402,F401  (re-exported for the scripts)


def median_times(calls, repeats: int, budget_s: float, warm: list[float] | None = None) -> list[tuple[float, int, float]]:
    """Warm each call up once (unless ``warm``, their warm-up times, is given), then time them in alternation (so
    that a kernel and its baseline share the machine's momentary load) and return ``(median s, calls timed,
    spread)`` for each. Fewer than ``repeats`` rounds are made when they would take more than ``budget_s``; at
    least one."""
    if warm is None:
        warm = []
        for call in calls:
            t0 = time.perf_counter()
            call()
            warm.append(time.perf_counter() - t0)
    per_round = max(sum(warm), 1e-9)
    n = repeats if per_round * repeats <= budget_s else max(1, int(budget_s / per_round))
    times: list[list[float]] = [[] for _ in calls]
    for _ in range(n):
        for call, ts in zip(calls, times):
            t0 = time.perf_counter()
            call()
            ts.append(time.perf_counter() - t0)
    out = []
    for ts in times:
        med = statistics.median(ts)
        out.append((med, n, (max(ts) - min(ts)) / med))
    return out


@dataclass
class Timing:
    """Median wall time of one call (s), calls timed, (max - min) / median, planned peak memory (bytes), a note."""

    median_s: float | None
    repeats: int = 0
    spread: float | None = None
    peak_bytes: float | None = None
    note: str = ""


def xla_memory(compiled) -> tuple[float | None, float | None]:
    """``(temp bytes, argument + output bytes)`` of XLA's static buffer plan, ``(None, None)`` when the backend
    gives no analysis."""
    try:
        m = compiled.memory_analysis()
        return float(m.temp_size_in_bytes), float(m.argument_size_in_bytes + m.output_size_in_bytes)
    except Exception:  # some backends raise, some return None (AttributeError)
        return None, None


def xla_peak(compiled) -> float | None:
    """temp + argument + output bytes of XLA's buffer plan, or ``None``."""
    temp, rest = xla_memory(compiled)
    return None if temp is None else temp + rest


def compile_jit(fn, args):
    """``jax.jit(fn)`` lowered and compiled for ``args`` (so that compile time is excluded from the timings)."""
    import jax

    return jax.jit(fn).lower(*args).compile()


def time_jit(fns_args, repeats: int, budget_s: float, *, outputs: bool = False):
    """Time jitted functions, given as ``[(fn, args), ...]``, in alternation.

    Each is compiled first (excluded), called once as a warm-up (its output kept as a host array when ``outputs``),
    then :func:`median_times` times them in alternation; ``block_until_ready`` ends every call. Returns the
    :class:`Timing` s (``peak_bytes`` = XLA's buffer plan), and the warm-up outputs if ``outputs``."""
    import jax
    import numpy as np

    compiled = [(compile_jit(fn, args), args) for fn, args in fns_args]
    warm, outs = [], []
    for c, args in compiled:
        t0 = time.perf_counter()
        out = jax.block_until_ready(c(*args))
        warm.append(time.perf_counter() - t0)
        if outputs:
            outs.append(jax.tree_util.tree_map(np.asarray, out))
        del out
    calls = [(lambda c=c, args=args: jax.block_until_ready(c(*args))) for c, args in compiled]
    stats = median_times(calls, repeats, budget_s, warm)
    timings = [Timing(med, n, sp, xla_peak(c)) for (c, _), (med, n, sp) in zip(compiled, stats)]
    return (timings, outs) if outputs else timings


def ratio(a: Timing | None, b: Timing | None) -> float | None:
    """``a / b`` of two medians, ``None`` when either is missing."""
    if a is None or b is None or a.median_s is None or b.median_s is None or b.median_s <= 0:
        return None
    return a.median_s / b.median_s


def fmt_ratio(a: Timing | None, b: Timing | None) -> str:
    """:func:`ratio` to two decimals, ``-`` when missing."""
    r = ratio(a, b)
    return "-" if r is None else f"{r:.2f}"


def md_table(headers: Sequence[str], rows: Iterable[Sequence[object]], align: str | None = None) -> list[str]:
    """Lines of a markdown table; ``align`` has one letter per column, ``l`` or ``r`` (default: all left)."""
    headers = list(headers)
    align = align or "l" * len(headers)
    if len(align) != len(headers):
        raise ValueError(f"md_table: {len(headers)} headers but align {align!r}")
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|"]
    for row in rows:
        cells = ["-" if c is None else str(c) for c in row]
        if len(cells) != len(headers):
            raise ValueError(f"md_table: a row has {len(cells)} cells for {len(headers)} headers: {cells}")
        out.append("| " + " | ".join(cells) + " |")
    return out


def fmt_time(t: Timing | float | None, unit: str = "ms") -> str:
    """A median in ms (or ``unit`` = "s" / "us"), 3 significant figures; ``-`` when missing."""
    s = t.median_s if isinstance(t, Timing) else t
    if s is None:
        return "-"
    x = s * {"s": 1, "ms": 1e3, "us": 1e6}[unit]
    return f"{x:.3g}" if x < 100 else f"{x:.0f}"


def fmt_spread(t: Timing | None) -> str:
    return "-" if t is None or t.spread is None else f"{100 * t.spread:.0f}%"


def fmt_mib(b: float | None) -> str:
    if b is None:
        return "n/a"
    x = b / MIB
    return f"{x:.1f}" if x < 10 else f"{x:,.0f}"


def fmt_e(x: float | None, signed: bool = False) -> str:
    if x is None:
        return "-"
    return f"{x:+.1e}" if signed else f"{x:.2e}"


def error_text(exc: BaseException, n: int = 300) -> str:
    """An exception as one table-safe line of at most ``n`` characters: ``"Type: message"``."""
    msg = f"{type(exc).__name__}: {exc}".replace("\n", " ").replace("|", "/")
    return msg if len(msg) <= n else msg[: n - 3] + "..."


def _version(dist: str, module=None) -> str:
    try:
        return version(dist)
    except PackageNotFoundError:
        return getattr(module, "__version__", "?") if module is not None else "?"


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def cores() -> str:
    """"N logical CPUs (M usable)": the machine's and this process's affinity set."""
    n = os.cpu_count()
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = n
    return f"{n} logical CPUs" + (f" ({usable} usable)" if usable != n else "")


def load_average() -> str:
    try:
        return "/".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def machine_line(extra: Sequence[str] = ()) -> str:
    """CPU, cores, load average (1/5/15 min, now), and the versions of Python, jax (backend), numpy, wavemoire and
    of anything in ``extra`` (strings such as ``"scipy 1.17"``)."""
    import jax
    import numpy as np

    import wavemoire as wm

    versions = [f"Python {platform.python_version()}", f"jax {jax.__version__} ({jax.default_backend()})",
                f"numpy {np.__version__}", f"wavemoire {wm.__version__}", *extra]
    return f"{cpu_name()}, {cores()}, load average {load_average()} (1/5/15 min); " + ", ".join(versions)


def script_args(doc: str, parts, quick_help: str, budget: tuple[float, float] | None,
                repeats: bool) -> argparse.ArgumentParser:
    """The scripts' common command line: ``--quick`` (``quick_help``), ``--repeats`` and ``--budget`` (timed calls
    and seconds per group; ``budget = (normal, quick)`` defaults, ``None`` for scripts that time nothing),
    ``--parts`` (the keys of ``parts``), ``--write-results`` and ``--out``."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=quick_help)
    if repeats:
        ap.add_argument("--repeats", type=int, default=None, help="timed calls per function (default 5, quick 3)")
    if budget is not None:
        ap.add_argument("--budget", type=float, default=None,
                        help=f"max seconds of timed calls per group (default {budget[0]:g}, quick {budget[1]:g})")
    ap.add_argument("--parts", nargs="+", choices=list(parts), default=list(parts), help="which parts to run")
    ap.add_argument("--write-results", action="store_true",
                    help=f"rewrite the committed files in {COMMITTED.relative_to(BENCH_DIR.parent)}/ "
                         f"(default: {LOCAL.relative_to(BENCH_DIR.parent)}/, git-ignored)")
    ap.add_argument("--out", type=Path, default=None,
                    help="results directory (instead of the two above; the committed one still needs "
                         "--write-results)")
    return ap


def run_parts(doc: str, name: str, title: str, parts: dict, plot, note, *, quick_help: str,
              budget: tuple[float, float] | None = (20.0, 5.0), repeats: bool = True, machine: Sequence[str] = (),
              redraw: bool = False, argv=None) -> None:
    """``main()`` of a script made of parts: parse :func:`script_args` (``budget`` and ``repeats`` as there), then
    run each chosen part as ``parts[part](args, repeats, budget_s, report, data)`` into one :class:`Report` (its
    machine line extended by ``machine``; ``note``, a string or ``note(args, repeats, budget_s)``, first; the plot
    from ``plot(data, path)``, redrawn between parts with ``redraw``; ``plot=None``: none)."""
    args = script_args(doc, parts, quick_help, budget=budget, repeats=repeats).parse_args(argv)
    count = getattr(args, "repeats", None) or (3 if args.quick else 5)
    seconds = getattr(args, "budget", None) or (budget and budget[int(args.quick)])
    data: dict = {}
    report = Report(output_dir(args), name, title, plot=None if plot is None else lambda path: plot(data, path),
                    machine=machine, argv=argv)
    report.text(note(args, count, seconds) if callable(note) else note, flush=False)
    report.run(args.parts, lambda part: parts[part](args, count, seconds, report, data), plot=redraw)
    print(f"\nwrote {report.written()}")


def output_dir(args: argparse.Namespace) -> Path:
    """Where this run writes: ``--out``, else the committed directory with ``--write-results``, else the local one.

    Writing into the committed directory without ``--write-results`` is refused."""
    out = COMMITTED if args.write_results else LOCAL
    if args.out is not None:
        out = Path(args.out)
        if out.resolve() == COMMITTED.resolve() and not args.write_results:
            raise SystemExit(f"{out} holds the committed results: pass --write-results to rewrite them")
    out.mkdir(parents=True, exist_ok=True)
    return out


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_plot(fig, path: Path, **kwargs) -> None:
    """``fig.savefig`` atomically (``wavemoire.app.io.save_figure``), then close the figure."""
    from wavemoire.app.io import save_figure

    try:
        save_figure(fig, path, **kwargs)
    finally:
        pyplot().close(fig)


class Table:
    """A markdown table inside a :class:`Report`; every :meth:`add` rewrites the report's file."""

    def __init__(self, report: "Report", headers: Sequence[str], align: str | None):
        self.report, self.headers, self.align = report, list(headers), align
        self.rows: list[list[object]] = []

    def add(self, *cells, flush: bool = True) -> None:
        """Append a row, print it (progress on stdout) and rewrite the report's file."""
        self.rows.append(list(cells))
        if len(self.rows) == 1:
            print("\n" + "\n".join(md_table(self.headers, [], self.align)), flush=True)
        print(md_table(self.headers, [cells], self.align)[-1], flush=True)
        if flush:
            self.report.flush()

    def render(self) -> str:
        return "\n".join(md_table(self.headers, self.rows, self.align)) if self.rows else "(no rows yet)"


class Report:
    """A markdown results file that is rewritten, atomically, whenever something is added to it.

    The document is a header (title, the command, the status, the machine line) then blocks: strings, tables
    (:meth:`table`) or callables returning markdown (for scripts that render their own tables from a results
    object: call :meth:`flush` after every row). Use it as a context manager: the status says *complete* at a
    normal exit and *incomplete* (with the reason) after an exception, Ctrl-C or SIGTERM (a timeout's signal,
    turned into ``SystemExit`` while the report is open); the file and the plot are written in every case.

    ``plot(path)``, if given, draws ``<name>.png``; it runs at :meth:`close` and at :meth:`flush` ``(plot=True)``.
    """

    def __init__(self, out_dir: Path, name: str, title: str, *, plot: Callable[[Path], None] | None = None,
                 machine: Sequence[str] = (), argv: Sequence[str] | None = None):
        self.path = Path(out_dir) / f"{name}.md"
        self.plot_path = Path(out_dir) / f"{name}.png"
        self.title, self.plot_fn, self.extra = title, plot, list(machine)
        self.script = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else f"{name}.py"
        self.argv = list(sys.argv[1:] if argv is None else argv)
        self.started = time.strftime("%Y-%m-%d %H:%M")
        self.t0 = time.perf_counter()
        self.machine = machine_line(self.extra)  # the load average at the start
        self.blocks: list[object] = []
        self.notes: list[str] = []  # rendered last, under "Notes"
        self.status = "running"
        self.progress = ""
        self._old_term = None

    # -- content ------------------------------------------------------------------------------------------------------

    def text(self, *lines: str, flush: bool = True) -> None:
        self.blocks.append("\n".join(lines))
        if flush:
            self.flush()

    def section(self, title: str, *lines: str, level: int = 2) -> None:
        self.blocks.append("#" * level + " " + title + ("\n\n" + "\n".join(lines) if lines else ""))
        self.flush()

    def table(self, headers: Sequence[str], align: str | None = None) -> Table:
        t = Table(self, headers, align)
        self.blocks.append(t)
        return t

    def body(self, render: Callable[[], str]) -> None:
        """A block rendered anew at every flush (a script's own markdown of its results object)."""
        self.blocks.append(render)

    def note(self, text: str, flush: bool = False) -> None:
        if text not in self.notes:
            self.notes.append(text)
        if flush:
            self.flush()

    # -- output -------------------------------------------------------------------------------------------------------

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def render(self) -> str:
        cmd = " ".join(["benchmarks/" + self.script] + self.argv)
        if self.status == "complete":
            status = f"complete in {self.elapsed():.0f} s"
        elif self.status == "running":
            status = (f"**incomplete**: in progress, {self.elapsed():.0f} s in"
                      + (f" ({self.progress})" if self.progress else "")
                      + "; the file is rewritten after every row, a finished run says \"complete\"")
        else:
            status = f"**incomplete**: {self.status} after {self.elapsed():.0f} s" + (
                f" ({self.progress})" if self.progress else "")
        out = [f"# {self.title}", "", f"Generated by `{cmd}` on {self.started}; status: {status}.", "",
               f"Machine (at the start): {self.machine}. Load average at the last update: {load_average()}.", ""]
        for b in self.blocks:
            if callable(b) and not isinstance(b, Table):
                try:
                    text = b()
                except Exception as exc:  # a partial results object must not lose the file
                    text = f"(rendering failed: {type(exc).__name__}: {exc})"
            else:
                text = b.render() if isinstance(b, Table) else str(b)
            out += [text.rstrip("\n"), ""]
        if self.notes:
            out += ["## Notes", ""] + [f"- {n}" for n in self.notes] + [""]
        return "\n".join(out)

    def flush(self, *, progress: str | None = None, plot: bool = False) -> None:
        if progress is not None:
            self.progress = progress
        from wavemoire.app.io import save_text

        save_text(self.render(), self.path)
        if plot:
            self.draw()

    def draw(self) -> None:
        if self.plot_fn is None:
            return
        try:
            self.plot_fn(self.plot_path)
        except Exception as exc:  # a plot must not cost the tables
            print(f"{self.script}: plot failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            traceback.print_exc()

    def close(self, status: str = "complete") -> None:
        self.status = status
        self.flush(plot=True)

    def run(self, names: Sequence[str], call: Callable[[str], None], *, plot: bool = False) -> None:
        """Run the named parts in order (``call(name)``) inside this report: the status line says which part is
        under way before each (and the plot is redrawn between parts with ``plot``), and which ran at the end."""
        with self:
            for i, name in enumerate(names):
                self.flush(progress=f"{i} of {len(names)} parts done, now {name}", plot=plot and i > 0)
                call(name)
            self.progress = f"parts: {', '.join(names)}"

    def written(self) -> str:
        return str(self.path) + (f" and {self.plot_path}" if self.plot_fn is not None else "")

    def __enter__(self) -> "Report":
        def on_term(signum, frame):
            raise SystemExit(128 + signum)

        try:
            self._old_term = signal.signal(signal.SIGTERM, on_term)
        except ValueError:  # not the main thread
            self._old_term = None
        self.flush()
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        if self._old_term is not None:
            signal.signal(signal.SIGTERM, self._old_term)
        if kind is None:
            self.close("complete")
        else:
            why = {KeyboardInterrupt: "interrupted (Ctrl-C)"}.get(kind)
            if why is None and kind is SystemExit:
                why = f"stopped (SystemExit {exc.code}: SIGTERM or timeout)" if exc.code else "stopped (SystemExit)"
            self.close(why or f"stopped by {kind.__name__}: {exc}")
            print(f"partial results written to {self.written()}", file=sys.stderr)
        return False


@contextlib.contextmanager
def sampling_notes(sink: Callable[[str], None] | list, where: str):
    """Record the library's ``SamplingWarning`` s raised inside (at trace or call time) as ``"where: message"``
    notes, passed to ``sink`` (a callable, e.g. ``Report.note``, or a list, deduplicated); other warnings are shown
    as usual."""
    import wavemoire as wm

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", wm.SamplingWarning)
        yield
    for w in caught:
        if issubclass(w.category, wm.SamplingWarning):
            text = f"{where}: SamplingWarning: {w.message}"
            if callable(sink):
                sink(text)
            elif text not in sink:
                sink.append(text)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
