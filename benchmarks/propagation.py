"""Benchmark of the wavemoire propagation kernels against the bare FFTs they need and against peer libraries.

What is measured
----------------
For each grid size N (complex64, x64 off; a circular aperture of diameter N dx / 3 at dx = 4 um, wavelength
532 nm):

* **wavemoire kernels**, each wrapped in ``jax.jit`` with the field and ``z`` as traced arguments. Compilation is
  excluded (``lower(...).compile()`` first), one warm-up call is made, then the median of ``--repeats`` calls is
  reported, each ended by ``block_until_ready``. Distances: ``asm`` / ``fresnel_transfer`` at z = 5 mm;
  ``fresnel`` / ``fresnel_zoom`` at z = 1.1 N dx^2 / wavelength (inside their chirp-sampling limit).
  ``fresnel_zoom`` maps onto an N x N window of pitch dx. The ``[periodic]`` rows are ``asm`` and
  ``fresnel_transfer`` with ``periodic=True`` (no padding), the like-for-like match of the unpadded peers.
* **the bare FFTs each kernel needs**, jitted and timed the same way, on inputs given as arguments:

  - ``asm``, ``fresnel_transfer``: ``fft2(u, s=(2N, 2N))`` (zero padding inside the call), ``ifft2`` and the crop
    back to N x N, from the same N x N field as the kernel: the textbook padded convolution without its transfer
    function, which is exactly the transform pair the kernels run (``wavemoire/_fft.py``), so the ratio is the
    cost of the transfer function, the checks and the multiply;
  - ``fresnel``: one ``fft2`` of N x N;
  - ``fresnel_zoom`` (chirp-z / Bluestein): ``fft`` + ``ifft`` along the last axis of an (N, L) array, then of an
    (M, L) array, with M = N and L the smallest 2,3,5,7-smooth integer >= N + M - 1;
  - the ``[periodic]`` rows: ``fft2`` then ``ifft2`` of N x N.

  Each kernel is timed in alternation with its baseline (kernel, FFTs, kernel, FFTs, ...), so that both see the
  same momentary load of the machine.
* **ratio kernel / FFTs**: how much the kernel costs on top of its transforms (transfer function, chirps,
  checks, transposes, pads). 1.0 means "as fast as its FFTs"; rows above 1.3 are flagged as anomalies.
* **peak memory** of every jitted function from XLA's static buffer plan
  (``compile().memory_analysis()``: temp + output + argument bytes). For the numpy peers: ``tracemalloc`` peak
  during one (untimed) call plus the input field's bytes; buffers that numpy's FFT allocates outside Python's
  allocator may be missed, so peer memory is a lower bound.
* **peers** (optional: imported inside ``try``; the script runs without them), on the same field, timed as the
  median of wall-clock calls after a warm-up (set-up excluded):

  - LightPipes ``Forvard``: Fresnel transfer function on the unpadded N x N grid (periodic), matched with
    ``fresnel_transfer[periodic]``;
  - LightPipes ``Fresnel``: convolution with the pixel-integrated Fresnel kernel on a 2N x 2N grid, matched with
    ``fresnel_transfer``;
  - diffractsim ``MonochromaticField.propagate`` (numpy backend): angular spectrum on the unpadded grid without a
    band limit, matched with ``asm[periodic]``.

  Peers run in complex128, their default (LightPipes' complex64 option is slower, it mixes dtypes in place;
  diffractsim's numpy backend is float64 throughout). A peer whose predicted (or warm-up) time at a size exceeds
  ``--peer-limit`` seconds is skipped there. ``wm/peer`` < 1 means wavemoire is faster.
* **agreement**: once, at N = 512, each peer's intensity is compared with its matched wavemoire kernel (relative
  L2 of the intensity, and of the complex field after removing the best global phase) so that the timings
  compare the same computation.

Results go to ``propagation.md`` (tables, rewritten atomically after every case, so an interrupted run keeps what
it measured) and ``propagation.png`` (log-log time vs N) in ``benchmarks/results/local/`` (git-ignored), or in
``benchmarks/results/`` (the committed files) with ``--write-results``. ``SamplingWarning`` s are recorded in the
notes.

Usage::

    .venv/bin/python benchmarks/propagation.py [--sizes 1024 2048 4096] [--repeats 5] [--quick] [--write-results]
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
import tracemalloc
from dataclasses import dataclass, field
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

import wavemoire as wm
from wavemoire._fft import fast_length

# benchmarks/ is on sys.path when run as a script (and for speed.py, which imports this module: nothing here
# configures jax or creates an array at import; main() turns x64 off)
from _bench import (
    Report, Timing, add_output_args, fmt_mib, median_times, output_dir, pyplot, rel_l2, sampling_notes, save_plot,
    time_jit,
)

# Optional peers, imported by load_peers() (from main, so that speed.py can import this module cheaply); the
# benchmark runs, and says so, without them.
lp = ds = None


def load_peers() -> None:
    global lp, ds
    try:
        import LightPipes as lp
    except Exception:  # pragma: no cover - depends on the environment
        lp = None
    try:
        import diffractsim as ds
    except Exception:  # pragma: no cover
        ds = None

DX = 4e-6  # input pitch (m)
WAVELENGTH = 532e-9  # (m)
Z_SAME_GRID = 5e-3  # asm / fresnel_transfer distance (m)
AGREEMENT_N = 512  # grid of the one-off peer agreement check
ANOMALY_RATIO = 1.3  # kernel / FFTs above this is reported as an anomaly


def z_fresnel(n: int) -> float:
    """Distance (m) for the single-FFT / zoom Fresnel kernels: 10 % beyond the chirp-sampling limit N dx^2 / lambda."""
    return 1.1 * n * DX**2 / WAVELENGTH


def aperture(n: int) -> np.ndarray:
    """The test field: a circular aperture of diameter N dx / 3 (area-weighted edges), complex64, host array."""
    return np.asarray(wm.circular_aperture((n, n), DX, n * DX / 3), dtype=np.complex64)


# --------------------------------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------------------------------


@dataclass
class Results:
    sizes: list[int]
    kernels: dict[str, dict[int, Timing]] = field(default_factory=dict)  # kernel -> N -> timing
    baselines: dict[str, dict[int, Timing]] = field(default_factory=dict)  # kernel -> N -> its baseline's timing
    peers: dict[str, dict[int, Timing]] = field(default_factory=dict)  # peer -> N -> timing
    agreement: list[tuple[str, str, float, float, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------------------------------------------------
# Timing helpers (the jitted timer is _bench.time_jit)
# --------------------------------------------------------------------------------------------------------------------


def numpy_peak(call, extra_bytes: int) -> float:
    """``tracemalloc`` peak (bytes) during one call, plus ``extra_bytes`` (the input already allocated)."""
    gc.collect()
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        call()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return float(peak + extra_bytes)


# --------------------------------------------------------------------------------------------------------------------
# wavemoire kernels and their bare FFTs
# --------------------------------------------------------------------------------------------------------------------

# name -> (function of (u, z), distance for size n, baseline name). dx and the wavelength are static constants.
# (benchmarks/speed.py times the same kernels with dx and the wavelength traced too, against these baselines.)
KERNELS = {
    "asm": (lambda u, z: wm.asm(u, DX, WAVELENGTH, z), lambda n: Z_SAME_GRID, "fft2+ifft2 (2N)^2"),
    "fresnel_transfer": (
        lambda u, z: wm.fresnel_transfer(u, DX, WAVELENGTH, z),
        lambda n: Z_SAME_GRID,
        "fft2+ifft2 (2N)^2",
    ),
    "fresnel": (lambda u, z: wm.fresnel(u, DX, WAVELENGTH, z), z_fresnel, "fft2 N^2"),
    "fresnel_zoom": (lambda u, z: wm.fresnel_zoom(u, DX, WAVELENGTH, z, dx_out=DX), z_fresnel, "Bluestein 1D FFTs"),
    "asm[periodic]": (
        lambda u, z: wm.asm(u, DX, WAVELENGTH, z, periodic=True),
        lambda n: Z_SAME_GRID,
        "fft2+ifft2 N^2",
    ),
    "fresnel_transfer[periodic]": (
        lambda u, z: wm.fresnel_transfer(u, DX, WAVELENGTH, z, periodic=True),
        lambda n: Z_SAME_GRID,
        "fft2+ifft2 N^2",
    ),
}


def _fft_pair(a):
    return jnp.fft.ifft2(jnp.fft.fft2(a))


def _padded_fft_pair(a):
    # The textbook linear convolution's transforms: zero-pad to (2N)^2 inside fft2, inverse, crop back to N^2.
    n, m = a.shape[-2:]
    return jnp.fft.ifft2(jnp.fft.fft2(a, s=(2 * n, 2 * m)))[..., :n, :m]


def _bluestein_ffts(a, b):
    # What the separable chirp-z needs: fft + ifft along the last axis of (N, L), then of (M, L).
    return jnp.fft.ifft(jnp.fft.fft(a, axis=-1), axis=-1), jnp.fft.ifft(jnp.fft.fft(b, axis=-1), axis=-1)


def baseline_case(name: str, n: int):
    """(function, host arguments) of a bare-FFT baseline at size ``n``; inputs are random so nothing is trivial."""
    rng = np.random.default_rng(0)

    def rand(shape):
        return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)).astype(np.complex64)

    if name == "fft2+ifft2 (2N)^2":
        return _padded_fft_pair, (aperture(n),)
    if name == "fft2 N^2":
        return jnp.fft.fft2, (aperture(n),)
    if name == "fft2+ifft2 N^2":
        return _fft_pair, (aperture(n),)
    if name == "Bluestein 1D FFTs":
        m = n
        length = fast_length(n + m - 1)
        return _bluestein_ffts, (rand((n, length)), rand((m, length)))
    raise KeyError(name)


# --------------------------------------------------------------------------------------------------------------------
# Peers (numpy)
# --------------------------------------------------------------------------------------------------------------------

# peer -> (matched wavemoire kernel, description)
PEERS = {
    "LightPipes Forvard": ("fresnel_transfer[periodic]", "Fresnel transfer fn, N^2, periodic"),
    "LightPipes Fresnel": ("fresnel_transfer", "Fresnel convolution, (2N)^2"),
    "diffractsim ASM": ("asm[periodic]", "angular spectrum, N^2, no band limit"),
}


def available_peers() -> list[str]:
    names = []
    if lp is not None:
        names += ["LightPipes Forvard", "LightPipes Fresnel"]
    if ds is not None:
        names += ["diffractsim ASM"]
    return names


def peer_propagator(name: str, u0: np.ndarray, z: float):
    """A zero-argument call that propagates ``u0`` by ``z`` with the peer (set-up done here, outside the call),
    and a function that returns the last output field as a numpy array."""
    n = u0.shape[0]
    if name.startswith("LightPipes"):
        F = lp.Begin(n * DX, WAVELENGTH, n)  # complex128, pitch size / N, centred like wavemoire
        F.field = u0.astype(np.complex128)
        prop = lp.Forvard if name.endswith("Forvard") else lp.Fresnel
        box = {}

        def call():
            box["out"] = prop(F, z)  # returns a new Field; F is not modified

        return call, lambda: np.asarray(box["out"].field)
    if name == "diffractsim ASM":
        # Only the numpy ("CPU") backend; propagate() replaces sim.E, so each call restarts from the input.
        ds.set_backend("CPU")
        sim = ds.MonochromaticField(WAVELENGTH, n * DX, n * DX, n, n)
        e0 = u0.astype(np.complex128)

        def call():
            sim.E = e0
            sim.propagate(z)

        return call, lambda: np.asarray(sim.E)
    raise KeyError(name)


# --------------------------------------------------------------------------------------------------------------------
# Agreement check
# --------------------------------------------------------------------------------------------------------------------


def field_rel_l2(peer: np.ndarray, ref: np.ndarray) -> float:
    """Relative L2 of the complex field after multiplying ``peer`` by the best global phase (removes carriers)."""
    inner = np.vdot(peer, ref)
    phase = inner / abs(inner) if abs(inner) > 0 else 1.0
    return rel_l2(peer * phase, ref)


def agreement(results: Results) -> None:
    n = AGREEMENT_N
    u0 = aperture(n)
    for peer in available_peers():
        kernel = PEERS[peer][0]
        fn = KERNELS[kernel][0]
        ref = np.asarray(jax.jit(fn)(jnp.asarray(u0), jnp.float32(Z_SAME_GRID)), np.complex128)
        try:
            call, out = peer_propagator(peer, u0, Z_SAME_GRID)
            call()
            got = out()
        except Exception as e:  # a broken optional peer must not stop the benchmark
            results.notes.append(f"{peer}: agreement check failed ({type(e).__name__}: {e}).")
            continue
        i_err = rel_l2(np.abs(got) ** 2, np.abs(ref) ** 2)
        f_err = field_rel_l2(got, ref)
        f_conj = field_rel_l2(np.conj(got), ref)
        note = ""
        if f_conj < 0.5 * f_err:
            note = f"conjugate convention (field error with conj: {f_conj:.2e})"
        results.agreement.append((peer, kernel, i_err, f_err, note))


# --------------------------------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------------------------------


def run(sizes: list[int], repeats: int, budget_s: float, peer_limit_s: float, report: Report, res: Results) -> None:
    peers = available_peers()
    if lp is None:
        res.notes.append("LightPipes is not installed: its rows are missing.")
    if ds is None:
        res.notes.append("diffractsim is not installed: its rows are missing.")

    # One flat list of cases so that tqdm shows the whole run. A kernel case also times its baseline.
    cases = [("agreement", None, AGREEMENT_N)] if peers else []
    for n in sizes:
        cases += [("kernel", k, n) for k in KERNELS]
        cases += [("peer", p, n) for p in peers]

    last_peer: dict[str, tuple[int, float]] = {}  # peer -> (N, median s) at the previous size, for the skip rule
    bar = tqdm(cases, desc="cases", unit="case", file=sys.stderr)
    for i, (kind, name, n) in enumerate(bar):
        bar.set_postfix_str(f"{kind} {name or ''} N={n}")
        gc.collect()
        report.flush(progress=f"{i} of {len(cases)} cases done, now {kind} {name or ''} N={n}".replace("  ", " "),
                     plot=i > 0 and cases[i - 1][0] != "agreement" and cases[i - 1][2] != n)  # after each size
        if kind == "agreement":
            with sampling_notes(report.note, f"agreement N={n}"):
                agreement(res)
            continue
        if kind == "kernel":
            fn, zf, base = KERNELS[name]
            bfn, bargs = baseline_case(base, n)
            with sampling_notes(report.note, f"`{name}` N={n}"):
                t, bt = time_jit(
                    [(fn, (jnp.asarray(aperture(n)), jnp.float32(zf(n)))),
                     (bfn, tuple(jnp.asarray(a) for a in bargs))],
                    repeats,
                    budget_s,
                )
            res.kernels.setdefault(name, {})[n] = t
            res.baselines.setdefault(name, {})[n] = bt
        else:  # peer
            t = time_peer(name, n, repeats, budget_s, peer_limit_s, last_peer.get(name))
            res.peers.setdefault(name, {})[n] = t
            if t.median_s is not None:
                last_peer[name] = (n, t.median_s)
        desc = f"{t.median_s * 1e3:10.1f} ms" if t.median_s is not None else "   skipped   "
        tqdm.write(f"N={n:5d}  {kind:8s} {name:28s} {desc}  x{t.repeats}  {fmt_mib(t.peak_bytes)} MiB  {t.note}")
        if kind == "kernel":
            tqdm.write(
                f"N={n:5d}  {'FFTs':8s} {base:28s} {bt.median_s * 1e3:10.1f} ms  x{bt.repeats}  "
                f"{fmt_mib(bt.peak_bytes)} MiB  kernel/FFTs = {t.median_s / bt.median_s:.2f}"
            )
    report.progress = f"all {len(cases)} cases"


def time_peer(name, n, repeats, budget_s, limit_s, previous) -> Timing:
    """Time one peer at size ``n``; skip it when the N log N extrapolation from the previous size exceeds the limit."""
    if previous is not None:
        n0, t0 = previous
        predicted = t0 * (n / n0) ** 2 * np.log2(n) / np.log2(n0)
        if predicted > limit_s:
            return Timing(None, note=f"skipped: predicted {predicted:.0f} s > {limit_s:.0f} s")
    u0 = aperture(n)
    try:
        call, _ = peer_propagator(name, u0, Z_SAME_GRID)
        t0 = time.perf_counter()
        call()  # warm-up, also the test of the time limit
        warm = time.perf_counter() - t0
        if warm > limit_s:
            return Timing(warm, 1, note=f"one call only: {warm:.0f} s > {limit_s:.0f} s")
        ((median, k, spread),) = median_times([call], repeats, budget_s, warm=[warm])
        peak = numpy_peak(call, u0.astype(np.complex128).nbytes)
    except MemoryError:
        return Timing(None, note="skipped: out of memory")
    except Exception as e:  # a broken optional peer must not stop the benchmark
        return Timing(None, note=f"failed: {type(e).__name__}: {e}")
    return Timing(median, k, spread, peak)


# --------------------------------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------------------------------


def fmt_ms(t: Timing | None) -> str:
    return "-" if t is None or t.median_s is None else f"{t.median_s * 1e3:.1f}"


def fmt_spread(t: Timing | None) -> str:
    return "-" if t is None or t.spread is None else f"{100 * t.spread:.0f}%"


def fmt_ratio(a: Timing | None, b: Timing | None) -> str:
    if a is None or b is None or a.median_s is None or b.median_s is None:
        return "-"
    return f"{a.median_s / b.median_s:.2f}"


def peer_versions() -> list[str]:
    peers = []
    if lp is not None:
        peers.append(f"LightPipes {getattr(lp, '__version__', '?')}")
    if ds is not None:
        try:
            from importlib.metadata import version

            peers.append(f"diffractsim {version('diffractsim')}")
        except Exception:
            peers.append("diffractsim")
    return [f"peers: {', '.join(peers)}" if peers else "peers: none installed"]


def markdown(res: Results, repeats: int) -> str:
    """The body of propagation.md (the header comes from the Report); cases not yet measured are left out."""
    out = [
        f"Field: circular aperture of diameter N dx / 3, dx = {DX * 1e6:g} um, wavelength = {WAVELENGTH * 1e9:g} nm, "
        f"complex64 (x64 off). z = {Z_SAME_GRID * 1e3:g} mm for `asm` / `fresnel_transfer` (and the peers); "
        "z = 1.1 N dx^2 / wavelength for `fresnel` / `fresnel_zoom` (output N x N at pitch dx). Times are medians of "
        f"up to {repeats} calls after a warm-up, compile excluded, `block_until_ready`; x = calls timed (fewer when "
        "a case would exceed its time budget); spread = (max - min) / median. Each kernel and its FFT baseline are "
        "timed in alternation, so their ratio is steadier than either time on this shared machine.",
        "",
        "## wavemoire kernels vs the bare FFTs they need",
        "",
        "`kernel/FFTs` is the kernel's time over its FFTs' time (both jitted). For `asm` and `fresnel_transfer` the "
        "baseline is the textbook padded convolution's transforms, `fft2(u, s=(2N, 2N))`, `ifft2` and the crop to "
        "N x N, from the same N x N field (the transform pair the kernels run), so the ratio is the cost of the "
        f"transfer function, the checks and the multiply. Ratios above {ANOMALY_RATIO} are marked **bold**. "
        "Memory: XLA's buffer plan (temp + output + argument), MiB.",
        "",
        "| N | kernel | time (ms) | spread | x | FFT baseline | FFTs (ms) | kernel/FFTs | kernel MiB | FFTs MiB |",
        "|---:|---|---:|---:|---:|---|---:|---:|---:|---:|",
    ]
    anomalies = []
    for n in res.sizes:
        for k, (_, _, b) in KERNELS.items():
            kt, bt = res.kernels.get(k, {}).get(n), res.baselines.get(k, {}).get(n)
            if kt is None and bt is None:
                continue  # not measured (yet)
            ratio = fmt_ratio(kt, bt)
            if ratio != "-" and float(ratio) > ANOMALY_RATIO:
                anomalies.append(f"- N={n} `{k}`: {ratio}x its FFTs ({fmt_ms(kt)} ms vs {fmt_ms(bt)} ms).")
                ratio = f"**{ratio}**"
            out.append(
                f"| {n} | `{k}` | {fmt_ms(kt)} | {fmt_spread(kt)} | {kt.repeats if kt else '-'} | {b} | {fmt_ms(bt)} | "
                f"{ratio} | "
                f"{fmt_mib(kt.peak_bytes if kt else None)} | {fmt_mib(bt.peak_bytes if bt else None)} |"
            )
    out += ["", f"### Anomalies (kernel/FFTs > {ANOMALY_RATIO})", ""]
    out += anomalies or ["None."]

    out += ["", "## Peers", ""]
    if not res.peers:
        out += ["No peer library is installed (LightPipes, diffractsim are optional)."]
    else:
        out += [
            "Peers run in numpy complex128 (their default) at z = 5 mm on the same field; set-up excluded. "
            "`wm/peer` < 1 means wavemoire is faster; `matched` is the wavemoire kernel doing the same computation, "
            "`padded` the default wavemoire kernel of the same physics (2x zero padding, band limit). Peer memory: "
            "tracemalloc peak of one call + the input field (a lower bound: FFT scratch outside Python's allocator "
            "is not seen).",
            "",
            "| N | peer | what | time (ms) | x | matched wm kernel | wm (ms) | wm/peer | padded wm/peer | peer MiB "
            "| wm MiB | note |",
            "|---:|---|---|---:|---:|---|---:|---:|---:|---:|---:|---|",
        ]
        for n in res.sizes:
            for p, per_n in res.peers.items():
                pt = per_n.get(n)
                if pt is None:
                    continue
                kernel, what = PEERS[p]
                kt = res.kernels.get(kernel, {}).get(n)
                padded = kernel.replace("[periodic]", "")
                pad_ratio = fmt_ratio(res.kernels.get(padded, {}).get(n), pt) if padded != kernel else "(same)"
                out.append(
                    f"| {n} | {p} | {what} | {fmt_ms(pt)} | {pt.repeats if pt and pt.repeats else '-'} | `{kernel}` | "
                    f"{fmt_ms(kt)} | {fmt_ratio(kt, pt)} | {pad_ratio} | {fmt_mib(pt.peak_bytes if pt else None)} | "
                    f"{fmt_mib(kt.peak_bytes if kt else None)} | {pt.note if pt else ''} |"
                )
        out += [
            "",
            f"### Agreement with wavemoire (N = {AGREEMENT_N}, z = {Z_SAME_GRID * 1e3:g} mm)",
            "",
            "Relative L2 of the intensity, and of the complex field after removing the best global phase.",
            "",
            "| peer | wm kernel | intensity rel. L2 | field rel. L2 | note |",
            "|---|---|---:|---:|---|",
        ]
        for peer, kernel, i_err, f_err, note in res.agreement:
            out.append(f"| {peer} | `{kernel}` | {i_err:.2e} | {f_err:.2e} | {note} |")
    return "\n".join(out) + "\n"


def plot(res: Results, path: Path) -> None:
    plt = pyplot()
    import matplotlib.ticker

    def series(d: dict[int, Timing]):
        pts = [(n, t.median_s) for n, t in sorted(d.items()) if t.median_s is not None]
        return [p[0] for p in pts], [p[1] for p in pts]

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), sharey=True)
    colours = dict(zip(KERNELS, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for k, (_, _, b) in KERNELS.items():
        ax1.plot(*series(res.kernels.get(k, {})), "o-", color=colours[k], label=k)
    users: dict[str, list[str]] = {}  # baseline name -> kernels timed with it (a shared baseline is plotted once,
    for k, (_, _, b) in KERNELS.items():  # in the colour of its first kernel)
        users.setdefault(b, []).append(k)
    for b, ks in users.items():
        ax1.plot(
            *series(res.baselines.get(ks[0], {})), "s--", color=colours[ks[0]], alpha=0.7,
            label=f"FFTs {b} (for {', '.join(ks)})",
        )
    ax1.set_title("wavemoire kernels (solid) and their bare FFTs (dashed)")
    for p, d in res.peers.items():
        kernel = PEERS[p][0]
        ax2.plot(*series(d), "^:", label=p, lw=2)
        ax2.plot(*series(res.kernels.get(kernel, {})), "o-", color=colours[kernel], alpha=0.6, label=f"wm {kernel}")
    ax2.set_title("peers (dotted) vs matched wavemoire kernels")
    for ax in (ax1, ax2):
        ax.set_xscale("log", base=2)
        ax.set_xticks(res.sizes, [str(n) for n in res.sizes])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        ax.set_yscale("log")
        ax.set_xlabel("N (grid N x N)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    ax1.set_ylabel("median time (s)")
    fig.suptitle(f"propagation, complex64 JAX CPU ({os.cpu_count()} CPUs) vs numpy peers")
    fig.tight_layout()
    save_plot(fig, path, dpi=110)


def main(argv=None) -> None:
    jax.config.update("jax_enable_x64", False)  # complex64 / float32 throughout, as documented above
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 2048, 4096], help="grid sizes N")
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per case (median reported)")
    ap.add_argument("--quick", action="store_true", help="smoke test: N = 256 512, 2 repeats")
    ap.add_argument("--budget", type=float, default=30.0, help="max seconds of timed calls per case (fewer repeats)")
    ap.add_argument("--peer-limit", type=float, default=60.0, help="skip a peer at a size it needs more s for")
    add_output_args(ap)
    args = ap.parse_args(argv)
    if args.quick:
        args.sizes, args.repeats = [256, 512], 2

    load_peers()
    res = Results(sizes=args.sizes)
    report = Report(output_dir(args), "propagation", "Propagation benchmark", plot=lambda p: plot(res, p),
                    machine=peer_versions(), argv=argv)
    res.notes = report.notes  # one list: the notes are in every rewrite of the file
    report.body(lambda: markdown(res, args.repeats))
    with report:
        run(args.sizes, args.repeats, args.budget, args.peer_limit, report, res)
    print(report.render())
    print(f"wrote {report.written()}")


if __name__ == "__main__":
    main()
